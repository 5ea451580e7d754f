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
    "solver.energy.verlet",
    "solver.energy.variable-h-order",
    "isph.ppe.manufactured",
    "isph.projection",
    "isph.hydrostatic-tank.at-rest",
    "isph.hydrostatic-tank.extended",
    "isph.dam-break.release-pressure",
];

/// The fast mutation profile of the production directories (`just mutants-sample`,
/// `just mutants-diff`): a selection of the verification cases that still runs every production
/// function of src/{kernel, ops, pairs, physics, integrate, sim, boundary, geometry, implicit}
/// at reduced cost (about 67 s of cases in the test build, 43 s on 2 workers) — the kernel cases, the operators on lattices
/// (not the plane-wave sweeps), the catenary geometry, the neighbour search against brute force,
/// the conservation cases, the leapfrog energy order, the printed-against-correct cases, the
/// implicit lattice cases, still tank and the dam break's volume cases (the volume correction,
/// shifting and the density-invariant source act there), and the high-speed impact with every
/// wall model. With the library's unit tests (`boundary::`, `geometry::`,
/// `kernel::`, `pairs::`, `implicit::`) it is what a mutant must fail.
pub const MUTATION_PROFILE: &[&str] = &[
    "kernel.",
    "ops.divergence",
    "ops.gradient",
    "ops.laplacian",
    "ops.plane-wave.laplacian-naive",
    "ops.pair-antisymmetry",
    "catenary.",
    "neighbours.brute-force",
    "neighbours.degenerate",
    "solver.momentum",
    "solver.angular-momentum",
    "solver.energy.leapfrog-order",
    "solver.energy.variable-h-order",
    "solver.energy.printed-d2",
    "solver.viscosity",
    "solver.density-diffusion.hydrostatic-rate",
    "solver.density-diffusion.volume-sum",
    "isph.ppe",
    "isph.projection",
    "isph.hydrostatic-tank.at-rest",
    "isph.dam-break.release-pressure",
    "isph.dam-break.volume",
    "boundary.high-speed-impact",
    "boundary.lennard-jones",
    "validation.buchner.isph",
];

#[test]
#[ignore = "the mutation profile (just mutants-sample); its cases run in the tests above"]
fn mutation_profile() {
    let filters: Vec<String> = MUTATION_PROFILE.iter().map(|s| s.to_string()).collect();
    let cases = select(all_cases().unwrap_or_else(|e| panic!("{e}")), &filters)
        .unwrap_or_else(|e| panic!("{e}"));
    run_until_first_failure(&cases);
}

/// Runs the cases on as many workers as the machine has cores (each case is small and mostly
/// sequential), the costliest first, and stops handing out cases once one has failed: a mutant
/// is caught by its first failing case, so a caught mutant costs less than a full run. The
/// verdict does not depend on the order: any failure fails the test.
fn run_until_first_failure(cases: &[Case]) {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Mutex;
    use verisph::verify::run_case;
    // The heavy cases first (measured in a debug build: the catenary wall energies ≈ 13 s,
    // the energy orders and the high-speed impact 5–8 s), so that no worker is left with one
    // long case at the end.
    let heavy = |c: &Case| {
        let n = &c.name;
        !(n.starts_with("catenary.wall.")
            || n.starts_with("solver.energy.")
            || n.starts_with("boundary.high-speed-impact")
            || n.starts_with("boundary.lennard-jones")
            || n.starts_with("isph.dam-break"))
    };
    let mut order: Vec<&Case> = cases.iter().collect();
    order.sort_by_key(|c| heavy(c));
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let failures = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "{} ({workers} workers, stopping at the first failure)",
        table_header()
    );
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                if failed.load(Ordering::SeqCst) {
                    break;
                }
                let Some(c) = order.get(next.fetch_add(1, Ordering::SeqCst)) else {
                    break;
                };
                let r = run_case(c, false);
                println!("{}", format_row(&r));
                if !r.passed {
                    failed.store(true, Ordering::SeqCst);
                    failures.lock().unwrap().push(format_row(&r));
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The cases of the Verlet scheme and its fused pass (`cargo mutants --in-diff` of that
/// change, verification/mutants/2026-12-22-verlet.md).
const VERLET_CASES: &[&str] = &[
    "solver.momentum.verlet",
    "solver.energy.verlet",
    "validation.buchner.verlet",
];

#[test]
#[ignore = "the mutation selection of the Verlet scheme; its cases run in the tests above"]
fn verlet_cases() {
    let filters: Vec<String> = VERLET_CASES.iter().map(|s| s.to_string()).collect();
    let cases = select(all_cases().unwrap_or_else(|e| panic!("{e}")), &filters)
        .unwrap_or_else(|e| panic!("{e}"));
    run_until_first_failure(&cases);
}

#[test]
#[ignore = "the mutation-test selection (just mutants); its cases run in the tests above"]
fn pair_layer_cases() {
    let filters: Vec<String> = PAIR_LAYER_CASES.iter().map(|s| s.to_string()).collect();
    let cases = select(all_cases().unwrap_or_else(|e| panic!("{e}")), &filters)
        .unwrap_or_else(|e| panic!("{e}"));
    run(&cases);
}
