//! `cargo test` runs the same verification cases as `verisph verify` (one test per case file),
//! printing the table; a test fails when any of its cases fails.

use verisph::verify::{format_row, parse_case_file, run_cases, table_header, CASE_FILES};

use verisph::verify::{all_cases, select, Case};

fn run_file(name: &str) {
    let (file, text) = CASE_FILES
        .iter()
        .find(|(f, _)| f.ends_with(name))
        .expect("case file is embedded");
    let cases = parse_case_file(file, text).unwrap_or_else(|e| panic!("{e}"));
    assert!(!cases.is_empty(), "{file} has no cases");
    run(&cases);
}

fn run(cases: &[Case]) {
    println!("{}", table_header());
    let report = run_cases(cases, false, |r| println!("{}", format_row(r)));
    let failed: Vec<String> = report
        .cases
        .iter()
        .filter(|r| !r.passed)
        .map(format_row)
        .collect();
    assert!(
        failed.is_empty(),
        "{} case(s) failed:\n{}",
        failed.len(),
        failed.join("\n")
    );
}

#[test]
fn kernel_cases() {
    run_file("kernels.toml");
}

#[test]
fn neighbour_cases() {
    run_file("neighbours.toml");
}

#[test]
fn operator_cases() {
    run_file("operators.toml");
}

#[test]
fn solver_cases() {
    run_file("solver.toml");
}

#[test]
fn catenary_cases() {
    run_file("catenary.toml");
}

#[test]
fn boundary_cases() {
    run_file("boundary.toml");
}

#[test]
fn implicit_cases() {
    run_file("isph.toml");
}

/// The cases that exercise the pair layer (`src/pairs/terms.rs`) and the PPE
/// (`src/implicit/ppe.rs`) in a few seconds: the selection `just mutants` runs against every
/// mutant of those files (cargo-mutants). Ignored in the plain suite, where the same cases run
/// in their files' tests above.
pub const PAIR_LAYER_CASES: &[&str] = &[
    "kernel.lattice-sum",
    "ops.gradient.linear",
    "ops.divergence",
    "ops.laplacian.cleary-monaghan",
    "ops.gradient.jittered-floor",
    "ops.pair-antisymmetry",
    "solver.momentum",
    "solver.angular-momentum",
    "solver.energy.leapfrog-order",
    "solver.energy.variable-h-order",
    "isph.ppe.manufactured",
    "isph.projection",
    "isph.hydrostatic-tank.at-rest",
    "isph.dam-break.release-pressure",
];

#[test]
#[ignore = "the mutation-test selection (just mutants); its cases run in the tests above"]
fn pair_layer_cases() {
    let filters: Vec<String> = PAIR_LAYER_CASES.iter().map(|s| s.to_string()).collect();
    let cases = select(all_cases().unwrap_or_else(|e| panic!("{e}")), &filters)
        .unwrap_or_else(|e| panic!("{e}"));
    run(&cases);
}
