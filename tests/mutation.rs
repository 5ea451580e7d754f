//! Mutation proof: plant the errors the verification suite exists to catch and show that the
//! corresponding case fails. A check that cannot fail is a defect.

use verisph::exact::q;
use verisph::kernel::{CubicSpline, KernelName, QuinticSpline, RadialKernel, WendlandC2};
use verisph::ops::ClearyMonaghan;
use verisph::verify::kernels::{check_continuity, check_normalisation, check_published};
use verisph::verify::operators::check_cm_quadratic;
use verisph::verify::{parse_case_file, run_case};

#[test]
fn correct_kernels_pass_the_exact_checks() {
    let shape = CubicSpline.exact_shape(2).unwrap();
    assert!(check_normalisation(&shape, 2, CubicSpline.sigma(2)).passed);
    assert!(check_continuity(&shape, 2).passed);
}

#[test]
fn wrong_normalisation_constant_fails() {
    for dim in 1..=3 {
        let shape = CubicSpline.exact_shape(dim).unwrap();
        // A constant off in the fourth digit, and the 2D constant used in 3D.
        let o = check_normalisation(&shape, dim, CubicSpline.sigma(dim) * (1.0 + 1e-4));
        assert!(!o.passed, "dim {dim}: {}", o.detail);
        let o = check_normalisation(&shape, dim, CubicSpline.sigma(1 + dim % 3));
        assert!(!o.passed, "dim {dim}: {}", o.detail);
    }
    // The widely copied quintic 3D constant 3/(359π) is 0.28 % off: the exact check tells it apart.
    let shape = QuinticSpline.exact_shape(3).unwrap();
    let copied = 3.0 / (359.0 * std::f64::consts::PI);
    let o = check_normalisation(&shape, 3, copied);
    assert!(!o.passed && o.measured > 2e-3, "{}", o.detail);
    // And the published-table case fails when it is not told that entry is misprinted.
    let o = check_published(&shape, 3, &QuinticSpline.published(3), &[]);
    assert!(!o.passed, "{}", o.detail);
}

#[test]
fn wrong_breakpoint_coefficient_fails() {
    // Cubic spline: perturb the constant term of the outer piece (2 − q)³/6 = 4/3 − 2q + q² − q³/6.
    let mut shape = CubicSpline.exact_shape(2).unwrap();
    *shape.pieces[1].poly.coeff_mut(0) += q(1, 1000);
    let o = check_continuity(&shape, 2);
    assert!(!o.passed && o.measured < 0.0, "{}", o.detail);
    let o = check_normalisation(&shape, 2, CubicSpline.sigma(2));
    assert!(!o.passed, "{}", o.detail);
    // Cubic spline: a wrong q³ coefficient in the inner piece keeps W continuous at q = 1 only
    // if compensated; here it breaks C¹.
    let mut shape = CubicSpline.exact_shape(1).unwrap();
    *shape.pieces[0].poly.coeff_mut(3) = q(1, 3);
    assert!(!check_continuity(&shape, 2).passed);
    // Wendland C2: the 2D polynomial used in 1D is a kernel, but not the 1D C2 function with
    // σ = 5/8.
    let shape = WendlandC2.exact_shape(2).unwrap();
    assert!(!check_normalisation(&shape, 1, WendlandC2.sigma(1)).passed);
}

#[test]
fn missing_factor_two_fails() {
    // The printed (4.42) held to the correct Laplacian fails; the correct one held to one half fails.
    let o = check_cm_quadratic(
        KernelName::CubicSpline,
        2,
        1.3,
        ClearyMonaghan::Printed,
        1.0,
    )
    .unwrap();
    assert!(!o.passed, "{}", o.detail);
    let o = check_cm_quadratic(
        KernelName::CubicSpline,
        2,
        1.3,
        ClearyMonaghan::Correct,
        0.5,
    )
    .unwrap();
    assert!(!o.passed, "{}", o.detail);
    let o = check_cm_quadratic(
        KernelName::CubicSpline,
        2,
        1.3,
        ClearyMonaghan::Correct,
        1.0,
    )
    .unwrap();
    assert!(o.passed, "{}", o.detail);
}

#[test]
fn printed_divergence_sign_fails_against_plus_d() {
    let text = r#"
[[case]]
name = "mutant.divergence"
check = "ops-divergence-identity"
kernels = ["cubic-spline"]
dims = [2]
quantity = "printed (4.36) held to +d"
reference = "mutation"
bound = "derived"
why = "must fail"
[case.params]
form = "printed"
expect_per_dimension = 1.0
h_dx = 1.3
"#;
    let cases = parse_case_file("mutant.toml", text).unwrap();
    let r = run_case(&cases[0], false);
    assert!(!r.passed, "{}", r.detail);
}

#[test]
fn bad_case_files_are_rejected_with_file_and_field() {
    let e = parse_case_file("bad.toml", "[[case]]\nname = 1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml") && e.contains("line"), "{e}");
    let text = r#"
[[case]]
name = "x"
check = "no-such-check"
quantity = "q"
reference = "r"
bound = 0
why = "w"
"#;
    let e = parse_case_file("bad.toml", text).unwrap_err().to_string();
    assert!(
        e.contains("no-such-check") && e.contains("known checks"),
        "{e}"
    );
    let text = r#"
[[case]]
name = "x"
check = "kernel-symmetry"
kernels = ["cubic"]
quantity = "q"
reference = "r"
bound = 0
why = "w"
"#;
    let e = parse_case_file("bad.toml", text).unwrap_err().to_string();
    assert!(e.contains("cubic-spline"), "{e}");
}
