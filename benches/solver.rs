//! The 2D dam break (n² = 2, Lennard-Jones box, cubic spline h = 1.3dx, leapfrog) at about
//! 1e4, 1e5 and 1e6 fluid particles, on 1 and 2 threads. One iteration is one time step;
//! divan's `items/s` is particle-steps per second. Run with `just bench`.

use divan::counter::ItemsCount;
use divan::Bencher;
use verisph::scene::Scene;
use verisph::sim::Simulation;

const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

fn main() {
    divan::main();
}

fn sim(n: usize) -> Simulation {
    // The column is 0.1 × 0.2 m: n particles at dx = √(0.02/n).
    let dx = (0.02 / n as f64).sqrt();
    let (scene, _) = Scene::load("dam-break", &[format!("particles.dx={dx}")]).expect("scene");
    let mut s = Simulation::new(scene).expect("set-up");
    s.ensure_rates().expect("rates");
    s
}

fn steps(bencher: Bencher, n: usize, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut s = pool.install(|| sim(n));
    let count = s.parts.len();
    bencher
        .counter(ItemsCount::new(count))
        .bench_local(|| pool.install(|| s.step(f64::INFINITY).expect("step")));
}

#[divan::bench(args = SIZES, sample_count = 5, sample_size = 2)]
fn dam_break_step_1_thread(bencher: Bencher, n: usize) {
    steps(bencher, n, 1);
}

#[divan::bench(args = SIZES, sample_count = 5, sample_size = 2)]
fn dam_break_step_2_threads(bencher: Bencher, n: usize) {
    steps(bencher, n, 2);
}
