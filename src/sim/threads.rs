//! How many threads a run uses. Rayon's parallel loops cost a hand-off between threads per
//! loop (a wake-up, a steal, a wait), a few microseconds each and several loops per step. Below
//! [`SERIAL_BELOW`] particles that hand-off costs more than the second thread gains, and when
//! other work shares the cores (`cargo test`, a study's runs side by side) the idle workers'
//! spinning takes their time: a 242-particle catenary run took 0.49 ms/step on two threads
//! (1.6 ms/step with `RAYON_NUM_THREADS=1`, whose one worker still takes every loop from the
//! calling thread), half of its CPU time in the kernel's `futex` and `sched_yield`. So a small
//! run goes whole onto a pool of one thread, where every parallel loop runs in place: one
//! hand-off for the run.
//!
//! The result does not depend on it: every parallel loop writes each particle's slot on its own
//! and reduces in fixed chunks, so a run is bitwise the same on one or two threads (tested in
//! `tests/solver.rs` and `tests/robustness.rs`).

/// Runs with fewer particles (fluid and wall) step on one thread. Measured on this project's
/// 2-core machine (release build, the benchmark dam break `benches/scenes/dambreak-val2d.toml`
/// from the command line, 2026-12-21), M particle-steps/s on one thread against two: 0.68 / 0.28
/// at 464 particles, 0.54 / 0.37 at 1 306, 0.66 / 0.45 at 3 549, 0.61 / 0.58 at 6 000 and
/// 0.62 / 0.60 at 11 005 (a tie), 0.65 / 0.82 at 21 404, 0.70 / 1.23 at 103 262 (README,
/// "Threads").
pub const SERIAL_BELOW: usize = 5_000;

/// Run `f`, the whole of a run of `n` particles, on a pool of its own: of one thread when the
/// run is small (or when only one thread is available), else of as many threads as the global
/// pool has. A run already inside a pool (a study's runs in parallel, a test's own pool) stays
/// there.
///
/// The run goes onto a worker of its pool even when it is parallel, so that each parallel loop
/// of a step is split by that worker (the other one steals half) instead of being injected from
/// the calling thread, which would sleep until the loop is done and be woken again: two thread
/// switches per loop, several loops per step (measured in the README's *Threads*).
pub fn for_particles<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    let threads = if n < SERIAL_BELOW {
        1
    } else {
        rayon::current_num_threads()
    };
    match rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|_| "verisph-run".into())
        .stack_size(8 << 20) // as the main thread's: the run moves off it
        .build()
    {
        Ok(pool) => pool.install(f),
        // No thread to be had: the calling thread runs it, through the global pool.
        Err(_) => f(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// A run below the threshold sees one thread; at the threshold as many as the global pool;
    /// either way it runs on a worker of its pool (its loops split there, not injected from
    /// the calling thread); a run already inside a pool keeps that pool's threads.
    #[test]
    fn a_small_run_goes_onto_one_thread_and_a_large_one_stays_parallel() {
        pool(2).install(|| {
            // Inside a two-thread pool: never moved.
            assert_eq!(for_particles(10, rayon::current_num_threads), 2);
        });
        let global = rayon::current_num_threads();
        assert_eq!(
            for_particles(SERIAL_BELOW - 1, rayon::current_num_threads),
            1
        );
        assert_eq!(
            for_particles(SERIAL_BELOW, rayon::current_num_threads),
            global
        );
        for n in [10, SERIAL_BELOW] {
            assert!(for_particles(n, || rayon::current_thread_index().is_some()));
        }
        println!(
            "below {SERIAL_BELOW} particles: 1 thread; at it: {global} (the global pool's count)"
        );
    }
}
