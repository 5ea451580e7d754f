//! Implicit-mode benchmark: time per step split into assembly, solve and the rest, for the
//! direct (sparse LU), the iterative (BiCGSTAB + Jacobi) and the lagged-LU (BiCGSTAB
//! preconditioned by an earlier step's LU factors) solver, at 1e4 and 1e5 particles
//! (the dam break in a box, n² = 2, a = 0.1 m, ghost walls, default implicit settings; two
//! warm-up steps after the release are not timed, so the flow is moving and the iterative
//! solver's warm start does not see a still fluid). Not a divan bench: one step of the implicit
//! mode at 1e5 particles takes seconds, so each configuration runs a few steps and prints the
//! split from the solver's own timers. `cargo bench --bench isph`; `VERISPH_BENCH_SOLVER=NAME`
//! runs one solver only, `VERISPH_BENCH_BIG=1` only the 1e5 size.

use verisph::scene::Scene;
use verisph::sim::Simulation;

fn main() {
    println!(
        "| particles | solver | steps | ms/step | assembly | solve | rest | iterations/solve | factorisations |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    // 2a²/dx² fluid particles: 1e4 and 1e5.
    for (dx, steps) in [(0.001414, 20u64), (0.000447, 8)] {
        for solver in ["lu", "bicgstab", "lagged-lu"] {
            if let Ok(only) = std::env::var("VERISPH_BENCH_SOLVER") {
                if only != solver {
                    continue;
                }
            }
            if std::env::var("VERISPH_BENCH_BIG").is_ok() && dx > 0.001 {
                continue;
            }
            let sets = vec![
                "integrator.scheme=\"isph\"".to_string(),
                "boundary.model=\"ghost\"".to_string(),
                "boundary.lennard-jones=".to_string(),
                "physics.negative_pressure=\"clamp\"".to_string(),
                format!("particles.dx={dx}"),
                format!("integrator.isph.solver=\"{solver}\""),
            ];
            let (scene, _) = Scene::load("dam-break", &sets).expect("scene");
            let mut sim = Simulation::new(scene).expect("simulation");
            for _ in 0..2 {
                sim.step(1.0).expect("warm-up step");
            }
            let before = sim.isph.as_ref().expect("isph").stats.clone();
            let t0 = std::time::Instant::now();
            for _ in 0..steps {
                sim.step(1.0).expect("step");
            }
            let wall = t0.elapsed().as_secs_f64();
            let st = &sim.isph.as_ref().expect("isph").stats;
            let ms = |s: f64| 1e3 * s / steps as f64;
            println!(
                "| {} | {solver} | {steps} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} | {} |",
                sim.parts.n_fluid,
                ms(wall),
                ms(st.assembly_seconds - before.assembly_seconds),
                ms(st.solve_seconds - before.solve_seconds),
                ms(st.other_seconds - before.other_seconds),
                (st.iterations - before.iterations) as f64
                    / (st.solves - before.solves).max(1) as f64,
                st.factorisations - before.factorisations
            );
        }
    }
}
