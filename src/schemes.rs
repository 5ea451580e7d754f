//! `verisph compare SCENE`: one scene run with each explicit scheme (weakly compressible:
//! forward Euler, symplectic Euler, leapfrog, DualSPHysics' Verlet) and the implicit mode
//! (ISPH) at the same resolution, one table (wall time, steps, mean Δt,
//! accuracy against the scene's reference, energy drift, pressure noise, density error) as
//! Markdown and CSV, and the time series side by side (`schemes.png`).
//!
//! The five runs share the walls: the scene's model when the implicit mode supports it
//! (none, dynamic, ghost, ferrari, catenary), otherwise `dynamic` for all five (said in the
//! table). Negative pressures are clamped in the implicit run (README, *Implicit mode*).

use crate::error::{Error, Result};
use crate::scene::{BoundaryModel, ModelChoice, NegativePressure, Scene, Scheme, Source};
use crate::sim::{run, RunOptions, RunSummary};
use std::path::Path;

#[derive(Clone, Debug, serde::Serialize)]
pub struct SchemeRow {
    pub scheme: String,
    pub status: String,
    pub wall_seconds: f64,
    pub steps: u64,
    pub mean_dt: f64,
    /// What `accuracy` measures (front error or hydrostatic error), or "—".
    pub accuracy_kind: String,
    pub accuracy: Option<f64>,
    /// (E_kin + E_pot + E_dissipated)(end) / (same)(0) − 1: the mechanical energy budget (the
    /// Tait internal energy is left out: the implicit mode has none).
    pub energy_drift: f64,
    pub pressure_noise: f64,
    /// WCSPH: max density_error_max over the run; ISPH: max interior volume change.
    pub density_error: f64,
    #[serde(skip)]
    pub series: Vec<[f64; 4]>,
}

fn mech(r: &crate::diagnostics::Row) -> f64 {
    r.kinetic_energy + r.potential_energy + r.dissipated_energy
}

/// Run the five schemes on the loaded scene `base` (checked against its `source`), each a copy
/// with its integrator set through the typed API.
pub fn compare(
    base: &Scene,
    source: &Source,
    until: Option<f64>,
    each: &mut dyn FnMut(&SchemeRow),
) -> Result<(Vec<SchemeRow>, String)> {
    let supported = crate::boundary::registry::spec(base.boundary.model())
        .caps
        .implicit
        .is_some();
    let mut common = base.clone();
    let walls = if supported {
        base.boundary_name().to_string()
    } else {
        common.boundary.choice = ModelChoice::of(BoundaryModel::Dynamic);
        format!(
            "dynamic (the scene's {} is not supported by the implicit mode)",
            base.boundary_name()
        )
    };
    // Every variant is validated before the first run: a setting the implicit mode refuses
    // stops the comparison at once, not after the explicit runs.
    let mut variants = Vec::new();
    for (label, scheme) in [
        ("forward-euler", Scheme::ForwardEuler),
        ("symplectic-euler", Scheme::SymplecticEuler),
        ("leapfrog", Scheme::Leapfrog),
        ("verlet", Scheme::Verlet),
        ("isph", Scheme::Isph),
    ] {
        let mut scene = common.clone();
        scene.integrator = common.integrator.switched(scheme);
        if scheme == Scheme::Isph {
            scene.physics.negative_pressure = NegativePressure::Clamp;
        }
        scene.validate(source).map_err(|e| Error::Setting {
            field: format!("the {label} variant"),
            reason: e.to_string(),
        })?;
        variants.push((label, scene));
    }
    let mut rows = Vec::new();
    for (label, scene) in variants {
        let row = match run(
            scene.clone(),
            &RunOptions {
                until,
                ..Default::default()
            },
        ) {
            Ok(s) => finished(label, &scene, &s)?,
            Err(Error::Unstable(r)) => failed(
                label,
                format!("unstable at t = {:.4} s ({})", r.t, r.quantity),
                r.step,
            ),
            Err(Error::Solver(m)) => failed(label, format!("solver failed: {m}"), 0),
            Err(e) => return Err(e),
        };
        each(&row);
        rows.push(row);
    }
    Ok((rows, walls))
}

/// The row of a run that stopped: its status and the steps it took, no figures.
fn failed(label: &str, status: String, steps: u64) -> SchemeRow {
    SchemeRow {
        scheme: label.into(),
        status,
        wall_seconds: f64::NAN,
        steps,
        mean_dt: f64::NAN,
        accuracy_kind: "—".into(),
        accuracy: None,
        energy_drift: f64::NAN,
        pressure_noise: f64::NAN,
        density_error: f64::NAN,
        series: Vec::new(),
    }
}

fn finished(label: &str, scene: &Scene, s: &RunSummary) -> Result<SchemeRow> {
    let t_end = s.rows.last().map(|r| r.t).unwrap_or(0.0);
    let height = scene
        .blocks
        .iter()
        .map(|b| b.hi[1] - b.lo[1])
        .fold(0.0, f64::max);
    let (kind, acc) = match (
        scene.reference_number("a"),
        scene.reference_number("n2"),
        scene.reference_number("depth"),
    ) {
        (Some(_), Some(_), _) => (
            "front vs Martin & Moyce (max rel.)",
            crate::reference::scene_front_error(
                scene,
                &s.rows,
                crate::reference::martin_moyce_file(scene),
            )?,
        ),
        (_, _, Some(depth)) => (
            "hydrostatic max |P − ρ0g(H−y)|/ρ0gH",
            Some(crate::reference::hydrostatic_error(scene, &s.final_state, depth).0),
        ),
        _ => ("—", None),
    };
    let e0 = mech(&s.rows[0]);
    let e1 = s.rows.last().map(mech).unwrap_or(e0);
    let mg = s.rows[0].mass * scene.gravity_magnitude().max(1e-12) * height.max(1e-12);
    let density_error = match &s.isph {
        Some(st) => st.max_volume_change,
        None => s
            .rows
            .iter()
            .map(|r| r.density_error_max)
            .fold(0.0, f64::max),
    };
    Ok(SchemeRow {
        scheme: label.into(),
        status: "finished".into(),
        wall_seconds: s.wall_seconds,
        steps: s.steps,
        mean_dt: t_end / s.steps.max(1) as f64,
        accuracy_kind: kind.into(),
        accuracy: acc,
        energy_drift: (e1 - e0) / e0.abs().max(1e-300),
        pressure_noise: crate::compare::wall_noise(scene, s, height),
        density_error,
        series: s
            .rows
            .iter()
            .map(|r| [r.t, mech(r) / e0, r.kinetic_energy / mg, r.front_x])
            .collect(),
    })
}

fn f(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:.3}")
    }
}

pub fn markdown(scene: &str, walls: &str, rows: &[SchemeRow]) -> String {
    let mut s = format!(
        "# Schemes on `{scene}` (walls: {walls})\n\n| scheme | status | wall time | steps | mean Δt | accuracy | energy drift | pressure noise (/ρ0gH) | density error / volume change |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scheme,
            r.status,
            crate::study::fmt_seconds(r.wall_seconds),
            r.steps,
            if r.mean_dt.is_finite() {
                format!("{:.2e} s", r.mean_dt)
            } else {
                "—".into()
            },
            r.accuracy
                .map(|a| if a.is_finite() {
                    format!("{} ({})", crate::study::fmt_percent(a), r.accuracy_kind)
                } else {
                    format!(
                        "— ({}: the run ends before the reference window T ∈ [1, 3])",
                        r.accuracy_kind
                    )
                })
                .unwrap_or_else(|| "—".into()),
            crate::study::fmt_percent(r.energy_drift),
            f(r.pressure_noise),
            crate::study::fmt_percent(r.density_error),
        ));
    }
    s.push_str("\nEnergy drift: (E_kin + E_pot + E_dissipated) at the end over its start, minus 1. Pressure noise: RMS of p_i − mean p of its neighbours within 2h of a wall at the end, over ρ0gH. Density error: WCSPH, max |ρ − ρ0|/ρ0 over interior particles; ISPH, the largest change of the interior's mean specific volume.\n");
    s
}

pub fn csv(rows: &[SchemeRow]) -> String {
    let mut s = String::from("scheme,status,wall_seconds,steps,mean_dt,accuracy_kind,accuracy,energy_drift,pressure_noise,density_error\n");
    for r in rows {
        s.push_str(&format!(
            "{},\"{}\",{},{},{},\"{}\",{},{},{},{}\n",
            r.scheme,
            r.status,
            r.wall_seconds,
            r.steps,
            r.mean_dt,
            r.accuracy_kind,
            r.accuracy.map(|a| a.to_string()).unwrap_or_default(),
            r.energy_drift,
            r.pressure_noise,
            r.density_error
        ));
    }
    s
}

pub fn write(dir: &Path, scene: &Scene, walls: &str, rows: &[SchemeRow]) -> Result<()> {
    let front = crate::reference::front_reference_points(scene)?;
    let scene = scene.name.as_str();
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        path: dir.display().to_string(),
        source: e,
    })?;
    crate::output::write_atomic(
        &dir.join("schemes.md"),
        markdown(scene, walls, rows).as_bytes(),
    )?;
    crate::output::write_atomic(&dir.join("schemes.csv"), csv(rows).as_bytes())?;
    let series: Vec<(String, &[[f64; 4]])> = rows
        .iter()
        .map(|r| (r.scheme.clone(), r.series.as_slice()))
        .collect();
    crate::plot::time_series(
        &dir.join("schemes.png"),
        "Mechanical energy",
        &series,
        front,
    )
}
