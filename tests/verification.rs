//! `cargo test` runs the same verification cases as `verisph verify` (one test per case file),
//! printing the table; a test fails when any of its cases fails.

use verisph::verify::{format_row, parse_case_file, run_cases, table_header, CASE_FILES};

use verisph::verify::Case;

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

#[test]
fn stability_cases() {
    run_file("stability.toml");
}

#[test]
fn validation_cases() {
    run_file("validation.toml");
}

/// Every case file in `verification/` is embedded (`CASE_FILES`, what `verisph verify` runs) and
/// has its test above: a new file that is not wired in fails here.
#[test]
fn every_case_file_runs_under_cargo_test() {
    let me = include_str!("verification.rs");
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/verification");
    let mut on_disk = Vec::new();
    for entry in std::fs::read_dir(dir).expect("verification/ exists") {
        let path = entry.expect("a directory entry").path();
        if path.extension().and_then(|e| e.to_str()) == Some("toml") {
            on_disk.push(path.file_name().unwrap().to_string_lossy().to_string());
        }
    }
    on_disk.sort();
    println!("case files: {}", on_disk.join(", "));
    assert!(on_disk.len() >= 7, "{on_disk:?}");
    for name in &on_disk {
        let embedded = format!("verification/{name}");
        assert!(
            CASE_FILES.iter().any(|(f, _)| *f == embedded),
            "{embedded} is not in verify::CASE_FILES: `verisph verify` does not run it"
        );
        let call = format!("run_file(\"{name}\")");
        assert!(
            me.contains(&call),
            "{embedded} has no test in tests/verification.rs: `cargo test` does not run it"
        );
    }
    for (f, _) in CASE_FILES {
        let name = f.trim_start_matches("verification/");
        assert!(
            on_disk.iter().any(|n| n == name),
            "{f} is embedded but not on disk"
        );
    }
}

// The mutation selections (the mutation profile, the pair layer's and the Verlet scheme's
// cases) are the library's unit tests `verify::profile::tests`: a mutant then builds the crate
// once.
