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

/// The cases that read the scene's sensors (`src/probes.rs`: the probes' Shepard interpolation,
/// the gauges' fluid-fraction scan and the figures read off a probe's series): the gauges'
/// residual column height in both modes, the dam break's wall-pressure noise and the implicit
/// Buchner figures at P1. With the unit tests of `probes` and `output` (the recording's point
/// clouds decoded back) it is what a mutant of the sensors must fail
/// (verification/mutants/2026-12-25-sensors.md).
pub const SENSOR_CASES: &[&str] = &[
    "solver.dam-break.residual-height",
    "isph.dam-break.residual-height",
    "solver.density-diffusion.wall-noise",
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
/// sequential), the cheap ones first, and stops handing out cases once one has failed: a mutant
/// is caught by its first failing case, so a caught mutant costs less than a full run. The
/// verdict does not depend on the order: any failure fails the test.
///
/// Cheap first because most mutants that the profile catches fail a cheap case (a kernel, an
/// operator on a lattice): measured 2026-12-23 on four mutants of `Lucy::w`, the heavy-first
/// order reached the failing `kernel.f64-matches-exact` case after 46 s of the profile's 84 s.
/// The heavy cases go last, where they still share the workers (the longest, the leapfrog
/// energy order, takes 11 s of the whole 84 s), so a full pass ends at about the same time.
pub fn run_until_first_failure(cases: &[Case]) -> Vec<String> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Mutex;
    let order = cheap_first(cases);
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

/// The cases that take seconds each in the mutants profile (measured 2026-12-23, sums by
/// family: the solver energy orders 43 s, the catenary wall energies 31 s, the Buchner runs
/// 26 s, the wall-model impacts 17 s, the implicit dam break 13 s, of 168 s in all).
fn is_heavy(name: &str) -> bool {
    [
        "catenary.wall.",
        "solver.energy.",
        "boundary.high-speed-impact",
        "boundary.lennard-jones",
        "isph.dam-break",
        "validation.",
    ]
    .iter()
    .any(|p| name.starts_with(p))
}

/// The cases in the order the runner hands them out: the cheap ones, then the heavy ones, each
/// in the order given.
fn cheap_first(cases: &[Case]) -> Vec<&Case> {
    let mut order: Vec<&Case> = cases.iter().collect();
    order.sort_by_key(|c| is_heavy(&c.name));
    order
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
    #[ignore = "the mutation selection of the sensors (just mutants-sensors); its cases run in tests/verification.rs"]
    fn sensor_cases() {
        must_pass(SENSOR_CASES);
    }

    #[test]
    #[ignore = "the mutation selection of the pair layer (just mutants)"]
    fn pair_layer_cases() {
        must_pass(PAIR_LAYER_CASES);
    }

    /// The profile hands out its cheap cases first: the kernel cases lead and every heavy case
    /// comes after every cheap one.
    #[test]
    fn the_profile_runs_its_cheap_cases_first() {
        let filters: Vec<String> = MUTATION_PROFILE.iter().map(|s| s.to_string()).collect();
        let cases = super::super::select(super::super::all_cases().unwrap(), &filters).unwrap();
        let order = cheap_first(&cases);
        let heavy: Vec<bool> = order.iter().map(|c| is_heavy(&c.name)).collect();
        let first_heavy = heavy
            .iter()
            .position(|&h| h)
            .expect("the profile has heavy cases");
        println!(
            "{} cases, {} cheap first; the first: {}",
            order.len(),
            first_heavy,
            order[0].name
        );
        assert!(order[0].name.starts_with("kernel."), "{}", order[0].name);
        assert!(
            heavy[first_heavy..].iter().all(|&h| h),
            "a cheap case after a heavy one"
        );
        assert!(first_heavy > order.len() / 2, "most cases are cheap");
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
