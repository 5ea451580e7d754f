//! insta snapshot of the exact kernel table (σ_d derived in rationals, smoothness order): a
//! reviewed record that changes only when a kernel's definition does.

use verisph::kernel::{KernelName, RadialKernel};
use verisph::verify::kernels::{exact_sigma, smoothness_order};
use verisph::with_kernel;

#[test]
fn exact_kernel_table() {
    let mut out = String::new();
    for k in KernelName::ALL {
        for dim in 1..=3 {
            let shape = with_kernel!(k, kk => kk.exact_shape(dim));
            if let Some(s) = shape {
                let (c, p) = exact_sigma(&s, dim);
                let sigma = if p == 0 {
                    format!("{c}")
                } else {
                    format!("{}/({}π)", c.numer(), c.denom())
                };
                out.push_str(&format!(
                    "{:<15} {dim}D  σ = {sigma:<12} C^{}  second moment ∫q²w dV / ∫w dV = {}\n",
                    k.as_str(),
                    smoothness_order(&s).map(|o| o as i64).unwrap_or(-1),
                    s.moment(dim + 1) / s.moment(dim - 1)
                ));
            }
        }
    }
    insta::assert_snapshot!(out);
}

/// Short deterministic runs of the built-in scenes (coarsened), rounded summary metrics at the
/// output times. A change in any physics term, integrator or set-up shows here for review.
#[test]
fn reference_trajectories() {
    let runs: &[(&str, &[&str])] = &[
        (
            "dam-break",
            &["particles.dx=0.005", "time.end=0.05", "output.every=0.01"],
        ),
        (
            "dam-break-dynamic",
            &["particles.dx=0.005", "time.end=0.05", "output.every=0.01"],
        ),
        (
            "hydrostatic-tank",
            &["particles.dx=0.025", "time.end=0.1", "output.every=0.025"],
        ),
        (
            "still-water",
            &["particles.dx=0.025", "time.end=0.1", "output.every=0.025"],
        ),
        // The implicit mode (defaults: corrected Laplacian, shifting, volume correction).
        (
            "dam-break-isph",
            &[
                "particles.dx=0.005",
                "time.end=0.05",
                "output.every=0.01",
                "integrator.scheme=\"isph\"",
                "boundary.model=\"dynamic\"",
                "boundary.lennard-jones=",
                "physics.negative_pressure=\"clamp\"",
            ],
        ),
        ("taylor-green", &["time.end=0.1", "output.every=0.025"]),
        ("rotating-patch", &["time.end=0.1", "output.every=0.025"]),
        ("free-patch", &["time.end=0.1", "output.every=0.025"]),
        (
            "elliptical-drop",
            &["particles.dx=0.05", "time.end=0.002", "output.every=0.0005"],
        ),
    ];
    // A value below 1e-12 that is not exactly 0 is round-off (the rotating patch's centroid,
    // 0 by symmetry, is ~1e-17 m): its digits change with the order of a sum, not with the
    // physics, so it is printed as such.
    let g = |x: f64| {
        if x != 0.0 && x.abs() < 1e-12 {
            "round-off".to_string()
        } else {
            format!("{x:.5e}")
        }
    };
    for (name, sets) in runs {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        // A label ending in "-isph" runs its scene in implicit mode.
        let scene_name = name.strip_suffix("-isph").unwrap_or(name);
        let (scene, _) = verisph::scene::Scene::load(scene_name, &sets).unwrap();
        let s = verisph::sim::run(scene, &verisph::sim::RunOptions::default()).unwrap();
        let mut out = format!(
            "{name} {sets:?}: {} fluid, {} wall particles, {} steps\n",
            s.n_fluid, s.n_wall, s.steps
        );
        out.push_str("t | E_kin | E_total | E_dissipated | p_max | max|v| | front_x | centroid_y | density_error\n");
        for r in &s.rows {
            out.push_str(&format!(
                "{} | {} | {} | {} | {} | {} | {} | {} | {}\n",
                g(r.t),
                g(r.kinetic_energy),
                g(r.total_energy),
                g(r.dissipated_energy),
                g(r.pressure_max),
                g(r.speed_max),
                g(r.front_x),
                g(r.centroid_y),
                g(r.density_error_max)
            ));
        }
        if let Some(st) = &s.isph {
            out.push_str(&format!(
                "implicit: {} solves, interior volume change {}, all fluid {}, max shift {} h, {} put back\n",
                st.solves,
                g(st.max_volume_change),
                g(st.max_total_volume_change),
                g(st.max_shift),
                st.reflected
            ));
        }
        insta::assert_snapshot!(format!("trajectory_{}", name.replace('-', "_")), out);
    }
}
