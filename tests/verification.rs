//! `cargo test` runs the same verification cases as `verisph verify` (one test per case file),
//! printing the table; a test fails when any of its cases fails.

use verisph::verify::{format_row, parse_case_file, run_cases, table_header, CASE_FILES};

fn run_file(name: &str) {
    let (file, text) = CASE_FILES
        .iter()
        .find(|(f, _)| f.ends_with(name))
        .expect("case file is embedded");
    let cases = parse_case_file(file, text).unwrap_or_else(|e| panic!("{e}"));
    assert!(!cases.is_empty(), "{file} has no cases");
    println!("{}", table_header());
    let report = run_cases(&cases, false, |r| println!("{}", format_row(r)));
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
