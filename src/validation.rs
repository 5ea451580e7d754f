//! Validation against experiments that a user runs from the command line: the Buchner 2002 dam
//! break's wall pressure (`verisph buchner`).

use crate::error::{Error, Result};
use crate::probes::{wall_figures, WallFigures};
use crate::scene::Scene;
use crate::sim::{run, RunOptions};
use std::path::Path;

/// The run's wall-probe figures and the experiment's (PySPH's digitisation), in T = t√(g/H) and
/// p/(ρ0 g H), and the plot written.
pub struct BuchnerReport {
    pub sph: WallFigures,
    pub experiment: WallFigures,
    pub plot: std::path::PathBuf,
    pub n_fluid: usize,
    pub steps: u64,
}

/// Run a Buchner scene (its probe `wall`, its `reference.height` H) into `out`, and plot the
/// probe's pressure against the three digitisations of the experiment
/// (`probe_vs_experiment.png`). The figures use the plateau window T ∈ [3, 5.5] and the impact
/// threshold 0.2 ρ0gH.
pub fn buchner(scene: Scene, out: &Path) -> Result<BuchnerReport> {
    let h = scene
        .reference_number("height")
        .ok_or(Error::NoSceneReference { key: "height" })?;
    let g = scene.gravity_magnitude();
    let (ts, ps) = ((g / h).sqrt(), scene.fluid.rho0 * g * h);
    let opts = RunOptions {
        out_dir: Some(out.to_path_buf()),
        ..Default::default()
    };
    let s = run(scene, &opts)?;
    let rows = s
        .series
        .probes
        .iter()
        .find(|(p, _)| p.name == "wall")
        .map(|(_, r)| r.clone())
        .ok_or(Error::CaseField {
            key: "probe",
            value: "wall".into(),
            expected: "a [[probe]] named \"wall\" in the scene",
        })?;
    let sph = wall_figures(&rows, ts, ps, [3.0, 5.5], 0.2);
    let exp = crate::reference::buchner_pressure()?;
    let as_samples: Vec<crate::probes::ProbeSample> = exp[0]
        .1
        .iter()
        .map(|&(t, p)| crate::probes::ProbeSample {
            t,
            pressure: p,
            ..Default::default()
        })
        .collect();
    let experiment = wall_figures(&as_samples, 1.0, 1.0, [3.0, 5.5], 0.2);
    let plot = out.join("probe_vs_experiment.png");
    let line: Vec<(f64, f64)> = rows.iter().map(|r| (r.t * ts, r.pressure / ps)).collect();
    crate::plot::panels(
        &plot,
        &[crate::plot::Panel {
            title: "Buchner 2002: wall pressure at (5.366H, 0.2H)",
            x_label: "t √(g/H)",
            y_label: "p / (ρ0 g H)",
            series: vec![("SPH probe".to_string(), line)],
            points: exp,
        }],
    )?;
    Ok(BuchnerReport {
        sph,
        experiment,
        plot,
        n_fluid: s.n_fluid,
        steps: s.steps,
    })
}
