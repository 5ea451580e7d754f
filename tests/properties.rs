//! Property tests (quickcheck): the cell-grid search against brute force on arbitrary
//! configurations, and the antisymmetry of ∇_i W_ij.

use quickcheck::TestResult;
use verisph::kernel::{CubicSpline, Kernel, QuinticSpline, WendlandC2};
use verisph::neighbours::{brute_force, find_neighbours, sorted_lists, Domain};

fn to_unit(v: f64) -> f64 {
    if v.is_finite() {
        v.abs().fract()
    } else {
        0.5
    }
}

#[quickcheck_macros::quickcheck]
fn grid_equals_brute_force_bounded(pts: Vec<(f64, f64)>, r: u8, snap: bool) -> TestResult {
    let domain = Domain::bounded([0.0, 0.0], [2.0, 1.0]);
    let radius = 0.02 + r as f64 / 255.0;
    // Optionally snap coordinates to multiples of the radius: particles on cell faces.
    let pos: Vec<[f64; 2]> = pts
        .iter()
        .map(|&(a, b)| {
            let mut x = [2.0 * to_unit(a), to_unit(b)];
            if snap {
                x = x.map(|v| (v / radius).round() * radius);
                x = [x[0].min(2.0), x[1].min(1.0)];
            }
            x
        })
        .collect();
    let fast = sorted_lists(&find_neighbours(&domain, radius, &pos).unwrap());
    TestResult::from_bool(fast == brute_force(&domain, radius, &pos))
}

#[quickcheck_macros::quickcheck]
fn grid_equals_brute_force_periodic(pts: Vec<(f64, f64, f64)>, r: u8) -> TestResult {
    let domain = Domain::periodic([0.0; 3], [1.0, 1.5, 1.0]);
    let radius = 0.02 + 0.3 * r as f64 / 255.0;
    let pos: Vec<[f64; 3]> = pts
        .iter()
        .map(|&(a, b, c)| [to_unit(a), 1.5 * to_unit(b), to_unit(c)])
        .collect();
    let fast = sorted_lists(&find_neighbours(&domain, radius, &pos).unwrap());
    TestResult::from_bool(fast == brute_force(&domain, radius, &pos))
}

#[quickcheck_macros::quickcheck]
fn gradient_is_antisymmetric(x: f64, y: f64, hh: u8) -> TestResult {
    if !(x.is_finite() && y.is_finite()) {
        return TestResult::discard();
    }
    let (x, y) = (x % 3.0, y % 3.0);
    let h = 0.2 + hh as f64 / 100.0;
    let r = (x * x + y * y).sqrt();
    let ok = |g1: [f64; 2], g2: [f64; 2]| g1[0] == -g2[0] && g1[1] == -g2[1];
    TestResult::from_bool(
        ok(
            CubicSpline.grad(&[x, y], r, h),
            CubicSpline.grad(&[-x, -y], r, h),
        ) && ok(
            QuinticSpline.grad(&[x, y], r, h),
            QuinticSpline.grad(&[-x, -y], r, h),
        ) && ok(
            WendlandC2.grad(&[x, y], r, h),
            WendlandC2.grad(&[-x, -y], r, h),
        ),
    )
}
