//! Allocations in the step loop (issue 11), counted by the library's counting allocator
//! installed in this test binary. The wall forces that every step evaluates for every fluid
//! particle (Lennard-Jones, Monaghan–Kos, Monaghan 2005) must allocate nothing: a buffer per
//! rayon job (`for_each_init(Vec::new, …)`, what they had) allocates at every evaluation. The
//! whole explicit step allocates nothing either, its list rebuilds and cell sorts included;
//! the implicit step allocates only inside faer's LU factorisation.

use verisph::alloc_stats::{allocations, reallocations, requested_bytes, CountingAlloc};
use verisph::scene::Scene;
use verisph::sim::state::Simulation;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn sim(sets: &[&str]) -> Simulation {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let (scene, _) = Scene::load("dam-break", &sets).unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    for _ in 0..5 {
        sim.step(1.0).unwrap();
    }
    sim
}

/// One test (the counter is process-wide: tests on parallel threads would count each other's).
#[test]
fn the_step_loop_allocations() {
    // On a worker of a pool of its own, as `verisph run` steps (see below). From outside a
    // pool the wall forces' loops went to the global pool's injection queue, which allocates a
    // block per 63 jobs: whether a block boundary fell inside the counted evaluations depended
    // on how many parallel loops the set-up had run before (it did once the step had fewer).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(wall_forces_allocate_nothing);
    allocations_per_explicit_step_are_the_neighbour_searchs();
    pool.install(implicit_step_allocations);
}

fn wall_forces_allocate_nothing() {
    for model in ["lennard-jones", "monaghan-kos", "monaghan-2005"] {
        let set = format!("boundary.model=\"{model}\"");
        let s = sim(&["particles.dx=0.005", &set, "boundary.lennard-jones="]);
        let mut accel = vec![[0.0; 2]; s.parts.len()];
        // Warm the rayon pool's own structures (its job deques grow once, at a moment that
        // depends on how the work was split: a one-time allocation that is not the force's).
        for _ in 0..10 {
            s.boundary.add_forces(&s.parts, &mut accel);
        }
        let before = allocations().unwrap();
        for _ in 0..10 {
            s.boundary.add_forces(&s.parts, &mut accel);
        }
        let n = allocations().unwrap() - before;
        println!("{model}: {n} allocations in 10 force evaluations");
        assert_eq!(n, 0, "{model}: the wall force allocates");
    }
}

fn allocations_per_explicit_step_are_the_neighbour_searchs() {
    for threads in [1, 2] {
        // As `verisph run` steps (`sim::threads::for_particles`): on a worker of the run's own
        // pool. Called from outside a pool, every parallel loop is injected into the global
        // pool, whose injection queue allocates a block per 63 jobs (a few loops per step).
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            for scheme in ["symplectic-euler", "verlet"] {
                explicit_step_allocations(scheme, threads);
            }
        });
    }
}

/// The Verlet scheme allocates its v^(n−1), ρ^(n−1) once, at its first step (in `sim`'s five
/// warm-up steps), and nothing per step after. The Verlet list's rebuilds (on displacement) and
/// the cell sorts (every 10 steps here) reuse the buffers they keep ([`verisph::neighbours::
/// NeighbourSearch`], the sort's scratch): once a first round of them has grown the buffers,
/// 60 further steps with several rebuilds and sorts allocate nothing. A buffer may still grow
/// when the list holds more pairs than ever before (a doubling, so O(log n) times in a run): the
/// warm-up runs 60 steps so that the window starts after the first sort and rebuilds.
fn explicit_step_allocations(scheme: &str, threads: usize) {
    let set = format!("integrator.scheme=\"{scheme}\"");
    let mut s = sim(&["particles.dx=0.005", &set, "particles.reorder=10"]);
    for _ in 0..55 {
        s.step(1.0).unwrap();
    }
    let (builds, sorts) = (s.phases.neighbour_builds, s.phases.reorders);
    let before = allocations().unwrap();
    let steps = 60;
    for _ in 0..steps {
        s.step(1.0).unwrap();
    }
    let n = allocations().unwrap() - before;
    let (builds, sorts) = (
        s.phases.neighbour_builds - builds,
        s.phases.reorders - sorts,
    );
    println!(
        "dam break, {scheme}, Lennard-Jones walls, 800 particles, {threads} thread(s): {n} allocations in {steps} steps with {builds} list builds and {sorts} cell sorts"
    );
    // A rebuild with fresh buffers made about 11 allocations (the grid's four tables, a count
    // and an index list per chunk, their joined list), a sort about 26 (a copy per permuted
    // array): either one per window fails.
    assert!(builds >= 2 && sorts >= 5, "{builds} builds, {sorts} sorts");
    assert_eq!(n, 0, "{scheme}: {n} allocations in {steps} steps");
}

/// The implicit step makes no fresh allocation, except inside faer's LU factorisation: the
/// mirror images, the matrix rows and the matrix itself (assembled into kept storage), the
/// per-particle vectors of the projection and the shifting, and the solvers' right sides,
/// iterates, preconditioners and scratch are all kept between steps. What remains are
/// reallocations of those kept buffers when a step needs more than any step before (the
/// unknowns, the pairs and the grid grow as the column spreads; each growth at least doubles
/// the capacity, so they are O(log n) over a run, not per step; nothing in the step shrinks a
/// kept buffer, and one taken and rebuilt would be a fresh allocation). So BiCGSTAB and CG (ghost and
/// dynamic walls) make 0 fresh allocations in 10 steps, and `lu` and `lagged-lu` make fresh
/// ones only in the steps that factorise: at most `PER_FACTORISATION` for each (faer's
/// symbolic and numeric factorisation, a fixed set of vectors per factorisation: 15 to 16 at
/// 200 to 1 916 particles when first measured, 2026-12-24; a per-particle allocation would add
/// hundreds). Before 2026-12-24 a step made 114 to 249 allocations.
fn implicit_step_allocations() {
    const PER_FACTORISATION: f64 = 64.0;
    for (solver, wall) in [
        ("bicgstab", "ghost"),
        ("bicgstab", "dynamic"),
        ("cg", "ghost"),
        ("lu", "ghost"),
        ("lagged-lu", "ghost"),
        ("lagged-lu", "dynamic"),
    ] {
        for dx in ["0.01", "0.005"] {
            let mut sets = vec![
                "integrator.scheme=\"isph\"".to_string(),
                format!("boundary.model=\"{wall}\""),
                "boundary.lennard-jones=".into(),
                "physics.negative_pressure=\"clamp\"".into(),
                format!("particles.dx={dx}"),
                format!("integrator.isph.solver=\"{solver}\""),
            ];
            if solver == "cg" {
                sets.push("integrator.isph.laplacian=\"cleary-monaghan\"".into());
            }
            let mut s = sim(&sets.iter().map(|s| s.as_str()).collect::<Vec<_>>());
            let stats = |s: &Simulation| s.isph.as_ref().unwrap().stats.clone();
            let f0 = stats(&s).factorisations;
            let (a0, r0, b0) = (
                allocations().unwrap(),
                reallocations().unwrap(),
                requested_bytes().unwrap(),
            );
            let steps = 10;
            for _ in 0..steps {
                s.step(1.0).unwrap();
            }
            let grown = reallocations().unwrap() - r0;
            let fresh = allocations().unwrap() - a0 - grown;
            let bytes = (requested_bytes().unwrap() - b0) as f64 / steps as f64;
            let st = stats(&s);
            let factorisations = st.factorisations - f0;
            let n = s.parts.len();
            println!(
                "implicit dam break, {solver}, {wall} walls, {n} particles: {fresh} fresh allocations and {grown} buffers grown in {steps} steps, {factorisations} LU factorisations, {:.3} MB requested per step",
                bytes / 1e6,
            );
            if factorisations == 0 {
                assert_eq!(fresh, 0, "{solver}, {wall}, {n} particles");
            } else {
                let per = fresh as f64 / factorisations as f64;
                assert!(
                    per <= PER_FACTORISATION,
                    "{solver}, {wall}, {n} particles: {per:.1} allocations per factorisation"
                );
            }
            if solver != "lu" && (solver != "lagged-lu" || dx == "0.005") {
                // The premise of each line: the iterative solvers never factorise, and the
                // lagged factors are reused over most of the window.
                assert!(
                    factorisations < steps / 2,
                    "{solver}: {factorisations} factorisations"
                );
            }
        }
    }
}
