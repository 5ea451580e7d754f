//! The explicit step on DualSPHysics' CaseDambreakVal2D set-up (`benches/scenes/dambreak-val2d.toml`:
//! Wendland C2, h = √2 dx, the Verlet scheme, one layer of dynamic wall particles, α = 0.02, Fourtakas
//! density diffusion δ = 0.1, c0 = 20 √(g·2 m)) with the column's dx chosen for about 1e4, 1e5 and
//! 1e6 fluid particles, on 1 and 2 threads. One iteration is one time step; divan's `items/s`
//! is particle-steps per second (fluid + wall). After each benchmark the time per phase of the
//! steps it ran and the peak heap per particle of the set-up and steps are printed (stderr).
//! Run with `just bench`.

use divan::counter::ItemsCount;
use divan::Bencher;
use verisph::alloc_stats::{peak_bytes, reset_peak, CountingAlloc};
use verisph::scene::Scene;
use verisph::sim::Simulation;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

fn main() {
    divan::main();
}

fn sim(n: usize) -> Simulation {
    // The column is 1 × 2 m: n particles at dx = √(2/n).
    let dx = (2.0 / n as f64).sqrt();
    let (scene, _) = Scene::load(
        "benches/scenes/dambreak-val2d.toml",
        &[format!("particles.dx={dx}")],
    )
    .expect("scene");
    let mut s = Simulation::new(scene).expect("set-up");
    s.ensure_rates().expect("rates");
    s
}

fn steps(bencher: Bencher, n: usize, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    reset_peak();
    let mut s = pool.install(|| sim(n));
    let count = s.parts.len();
    s.phases = Default::default();
    bencher
        .counter(ItemsCount::new(count))
        .bench_local(|| pool.install(|| s.step(f64::INFINITY).expect("step")));
    let peak = peak_bytes().unwrap_or(0);
    eprintln!(
        "dam break {} fluid + {} wall, {threads} thread(s): {}; peak heap {:.0} bytes/particle",
        s.parts.n_fluid,
        count - s.parts.n_fluid,
        s.phases.summary(),
        peak as f64 / count as f64
    );
}

#[divan::bench(args = SIZES, sample_count = 5, sample_size = 4)]
fn dam_break_step_1_thread(bencher: Bencher, n: usize) {
    steps(bencher, n, 1);
}

#[divan::bench(args = SIZES, sample_count = 5, sample_size = 4)]
fn dam_break_step_2_threads(bencher: Bencher, n: usize) {
    steps(bencher, n, 2);
}
