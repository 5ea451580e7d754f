//! The case selections that mutation testing runs against a mutant (cargo-mutants; `just
//! mutants`, `just mutants-sample`, `just mutants-diff`), and their runner.
//!
//! They run as the library's own unit tests (`verify::profile::tests`, ignored in the plain
//! suite, where the same cases run from `tests/verification.rs`), so that a mutant's build is
//! one compilation of the crate (its test build) and one link, not the library twice (plain and
//! test) plus the CLI and an integration-test binary.

use super::{format_row, run_case, table_header, Case};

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
/// at reduced cost (about 100 s on 2 workers in the test build) — the kernel cases, the
/// operators on lattices (not the plane-wave sweeps), the catenary geometry, the neighbour
/// search against brute force, the conservation cases, the leapfrog and Verlet energy orders,
/// the printed-against-correct cases, the implicit lattice cases, still tank and the dam
/// break's volume cases (the volume correction, shifting and the density-invariant source act
/// there), the high-speed impact with every wall model and the implicit Buchner run. With every
/// unit test of the library it is what a mutant must fail.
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
    "solver.energy.verlet",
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

/// The cases of the Verlet scheme and its fused pass (`cargo mutants --in-diff` of that
/// change, verification/mutants/2026-12-22-verlet.md).
pub const VERLET_CASES: &[&str] = &[
    "solver.momentum.verlet",
    "solver.energy.verlet",
    "validation.buchner.verlet",
];

/// Runs the cases on as many workers as the machine has cores (each case is small and mostly
/// sequential), the costliest first, and stops handing out cases once one has failed: a mutant
/// is caught by its first failing case, so a caught mutant costs less than a full run. The
/// verdict does not depend on the order: any failure fails the test.
pub fn run_until_first_failure(cases: &[Case]) -> Vec<String> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Mutex;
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
                    failures
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push(format_row(&r));
                }
            });
        }
    });
    // A worker that panicked poisons the lock; the rows it holds are still the failures.
    failures.into_inner().unwrap_or_else(|p| p.into_inner())
}

/// Select `filters` from every embedded case and run them until the first failure; the
/// failed rows (empty when every case passed).
pub fn run_selection(filters: &[&str]) -> crate::error::Result<Vec<String>> {
    let filters: Vec<String> = filters.iter().map(|s| s.to_string()).collect();
    let cases = super::select(super::all_cases()?, &filters)?;
    Ok(run_until_first_failure(&cases))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn must_pass(filters: &[&str]) {
        let failures = run_selection(filters).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            failures.is_empty(),
            "{} case(s) failed:\n{}",
            failures.len(),
            failures.join("\n")
        );
    }

    #[test]
    #[ignore = "the mutation profile (just mutants-sample); its cases run in tests/verification.rs"]
    fn mutation_profile() {
        must_pass(MUTATION_PROFILE);
    }

    #[test]
    #[ignore = "the mutation selection of the Verlet scheme; its cases run in tests/verification.rs"]
    fn verlet_cases() {
        must_pass(VERLET_CASES);
    }

    #[test]
    #[ignore = "the mutation selection of the pair layer (just mutants)"]
    fn pair_layer_cases() {
        must_pass(PAIR_LAYER_CASES);
    }

    /// A runner that stops at the first failure still reports it: a case that cannot pass (an
    /// unknown check) comes back as a failed row.
    #[test]
    fn the_runner_reports_a_failed_case() {
        let mut cases = super::super::select(
            super::super::all_cases().unwrap(),
            &["kernel.normalisation.exact".to_string()],
        )
        .unwrap();
        cases.truncate(2);
        cases[1].spec.check = "no-such-check".into();
        let failures = run_until_first_failure(&cases);
        println!("{failures:?}");
        assert_eq!(failures.len(), 1, "{failures:?}");
        assert!(failures[0].contains("FAIL"), "{}", failures[0]);
    }
}
