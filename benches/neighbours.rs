//! Neighbour search and summation density on a jittered 2D lattice (cubic spline, h = 1.3 dx,
//! about 21 neighbours per particle) at 1e4, 1e5 and 1e6 particles, on 1 and 2 threads.
//! divan reports particles per second (`items/s`). Run with `just bench`.

use divan::counter::ItemsCount;
use divan::Bencher;
use verisph::kernel::{CubicSpline, Kernel};
use verisph::lattice::{jitter, regular, Rng};
use verisph::neighbours::{find_neighbours, Domain};
use verisph::ops::Sph;

const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

fn main() {
    divan::main();
}

struct Setup {
    domain: Domain<2>,
    pos: Vec<[f64; 2]>,
    h: f64,
}

fn setup(n: usize) -> Setup {
    let side = (n as f64).sqrt().round() as usize;
    let dx = 1.0 / side as f64;
    let mut pos = regular([0.0, 0.0], [side, side], dx);
    jitter(&mut pos, 0.1 * dx, &mut Rng::new(1));
    Setup {
        domain: Domain::bounded([-dx, -dx], [1.0 + dx, 1.0 + dx]),
        pos,
        h: 1.3 * dx,
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn search(bencher: Bencher, n: usize, threads: usize) {
    let s = setup(n);
    let p = pool(threads);
    let radius = Kernel::<2>::support_radius(&CubicSpline, s.h);
    bencher
        .counter(ItemsCount::new(s.pos.len()))
        .bench(|| p.install(|| find_neighbours(&s.domain, radius, &s.pos).expect("search")));
}

fn density(bencher: Bencher, n: usize, threads: usize) {
    let s = setup(n);
    let p = pool(threads);
    let radius = Kernel::<2>::support_radius(&CubicSpline, s.h);
    let nl = find_neighbours(&s.domain, radius, &s.pos).expect("search");
    let mass = vec![1.0; s.pos.len()];
    let sph = Sph {
        kernel: CubicSpline,
        h: s.h,
        domain: &s.domain,
        positions: &s.pos,
        neighbours: &nl,
    };
    bencher
        .counter(ItemsCount::new(s.pos.len()))
        .bench(|| p.install(|| sph.density(&mass)));
}

#[divan::bench(args = SIZES, sample_count = 10)]
fn neighbour_search_1_thread(bencher: Bencher, n: usize) {
    search(bencher, n, 1);
}

#[divan::bench(args = SIZES, sample_count = 10)]
fn neighbour_search_2_threads(bencher: Bencher, n: usize) {
    search(bencher, n, 2);
}

#[divan::bench(args = SIZES, sample_count = 10)]
fn summation_density_1_thread(bencher: Bencher, n: usize) {
    density(bencher, n, 1);
}

#[divan::bench(args = SIZES, sample_count = 10)]
fn summation_density_2_threads(bencher: Bencher, n: usize) {
    density(bencher, n, 2);
}
