//! Solver checks: conservation (linear and angular momentum, energy with the dissipated part
//! counted, the order of the energy drift per integrator), and analytic and experimental
//! validation (hydrostatic tank, Taylor–Green, elliptical drop, Martin & Moyce dam break).
//! Each check runs a built-in scene with the overrides its case file lists.

use super::{Check, Ctx, Outcome};
use crate::diagnostics::Row;
use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::sim::{run, RunOptions, RunSummary};

pub const CHECKS: &[(&str, Check)] = &[
    ("solver-momentum", momentum),
    ("solver-angular-momentum", angular_momentum),
    ("solver-energy-order", energy_order),
    ("solver-hydrostatic", hydrostatic),
    ("solver-taylor-green", taylor_green),
    ("solver-elliptical-drop", elliptical_drop),
    ("solver-dam-break-front", dam_break_front),
    ("solver-dam-break-height", dam_break_height),
    ("boundary-penetration", penetration),
    ("boundary-still-water", still_water),
    ("printed-against-correct", printed_against_correct),
    ("density-diffusion", density_diffusion),
    ("wall-noise", wall_noise),
    ("buchner-p1", buchner_p1),
];

pub(super) fn sets(ctx: &Ctx, key: &str) -> Vec<String> {
    let pick = |t: &toml::Table| -> Option<Vec<String>> {
        t.get(key).and_then(|v| v.as_array()).map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect()
        })
    };
    let mut out = pick(&ctx.case.spec.params).unwrap_or_default();
    if ctx.full {
        out.extend(pick(&ctx.case.spec.full).unwrap_or_default());
    }
    out
}

/// Run the case's scene with its `set` overrides plus `extra`.
pub fn run_case_scene(ctx: &Ctx, extra: &[String]) -> Result<(Scene, RunSummary)> {
    let mut all = sets(ctx, "set");
    all.extend(extra.iter().cloned());
    let (scene, _) = Scene::load(ctx.str("scene")?, &all)?;
    let s = run(scene.clone(), &RunOptions::default())?;
    Ok((scene, s))
}

fn max_drift(rows: &[Row], f: impl Fn(&Row) -> f64) -> f64 {
    let f0 = f(&rows[0]);
    rows.iter().map(|r| (f(r) - f0).abs()).fold(0.0, f64::max)
}

fn momentum(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let scale = s.rows.iter().map(|r| r.momentum_scale).fold(0.0, f64::max);
    let drift =
        max_drift(&s.rows, |r| r.momentum_x).max(max_drift(&s.rows, |r| r.momentum_y)) / scale;
    let detail = format!(
        "max |P(t) − P(0)| / max Σm|v| over {} steps, {} particles",
        s.steps, s.n_fluid
    );
    let active = Active::of(&scene, &s);
    conservation_outcome(
        ctx,
        drift,
        detail,
        "the printed form must NOT conserve it",
        &active,
    )
}

fn angular_momentum(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let scale = s.rows.iter().map(|r| r.angular_scale).fold(0.0, f64::max);
    let drift = max_drift(&s.rows, |r| r.angular_momentum) / scale;
    let detail = format!(
        "max |L(t) − L(0)| / max Σm|r×v| over {} steps, {} particles",
        s.steps, s.n_fluid
    );
    let active = Active::of(&scene, &s);
    conservation_outcome(ctx, drift, detail, "a non-central term must show", &active)
}

/// What a conservation case credits: the pressure and, where the scene enables it, the
/// artificial viscosity must have acted (a conservation law over terms that were zero tests
/// nothing), and the dissipated energy must never decrease.
pub(crate) struct Active {
    /// max |P| over the run.
    pub pressure: f64,
    /// A viscosity (artificial or laminar) is on in the scene.
    pub viscosity_on: bool,
    /// The dissipated energy at the end.
    pub dissipated: f64,
    /// The largest decrease of the dissipated energy from one row to the next.
    pub dissipated_drop: f64,
}

impl Active {
    pub fn of(scene: &Scene, s: &RunSummary) -> Active {
        let pressure = s
            .rows
            .iter()
            .map(|r| r.pressure_max.abs().max(r.pressure_min.abs()))
            .fold(0.0, f64::max);
        let dissipated_drop = s
            .rows
            .windows(2)
            .map(|w| w[0].dissipated_energy - w[1].dissipated_energy)
            .fold(0.0, f64::max);
        Active {
            pressure,
            viscosity_on: scene
                .physics
                .artificial_viscosity
                .as_ref()
                .is_some_and(|a| a.alpha > 0.0 || a.beta > 0.0)
                || scene
                    .physics
                    .laminar_viscosity
                    .as_ref()
                    .is_some_and(|l| l.nu > 0.0),
            dissipated: s.rows.last().map(|r| r.dissipated_energy).unwrap_or(0.0),
            dissipated_drop,
        }
    }

    /// Why the credited terms did not all act, if they did not.
    pub(crate) fn missing(&self) -> Option<String> {
        // Round-off of the accumulated dissipation: a relative 1e-12 of its size.
        let drop_limit = 1e-12 * self.dissipated.abs().max(f64::MIN_POSITIVE);
        if !(self.pressure.is_finite() && self.dissipated.is_finite()) {
            Some(format!(
                "the ledger is not finite (max|P| = {}, dissipated energy {})",
                self.pressure, self.dissipated
            ))
        } else if self.pressure == 0.0 {
            Some("the pressure was 0 throughout: the pressure term never acted".into())
        } else if self.viscosity_on && self.dissipated < 0.0 {
            Some(format!(
                "the viscosity fed {:.3e} J in (anti-dissipation)",
                -self.dissipated
            ))
        } else if self.viscosity_on && self.dissipated == 0.0 {
            Some("the viscosity dissipated nothing: it never acted".into())
        } else if self.dissipated_drop > drop_limit {
            Some(format!(
                "the dissipated energy decreased by {:.3e} between two rows (anti-dissipation)",
                self.dissipated_drop
            ))
        } else {
            None
        }
    }

    pub(crate) fn describe(&self) -> String {
        format!(
            "terms active: max|P| = {:.3e} Pa, dissipated energy {:.3e} J{}",
            self.pressure,
            self.dissipated,
            if self.viscosity_on {
                " (viscosity on)"
            } else {
                ""
            }
        )
    }
}

/// `expect = "conserved"`: drift ≤ bound, with the credited terms active; otherwise the drift
/// must reach the bound.
fn conservation_outcome(
    ctx: &Ctx,
    drift: f64,
    detail: String,
    broken: &str,
    active: &Active,
) -> Result<Outcome> {
    let detail = format!("{detail}; {}", active.describe());
    Ok(match ctx.str("expect")? {
        "conserved" => {
            let mut o = Outcome::at_most(drift, ctx.bound()?, detail);
            if let Some(why) = active.missing() {
                o.passed = false;
                o.detail = format!("{}; FAILS: {why}", o.detail);
            }
            o
        }
        _ => Outcome::at_least(drift, ctx.bound()?, format!("{detail}; {broken}")),
    })
}

fn energy_order(ctx: &Ctx) -> Result<Outcome> {
    let dts = ctx.f64_list("dt")?;
    let range = ctx.f64_list("order")?;
    let mut drifts = Vec::new();
    let mut notes = Vec::new();
    // The ledger balances only over terms that act: each run must show them (a viscosity
    // that dissipated nothing, or fed energy in, would still balance).
    let mut missing = None;
    let mut active = String::new();
    for dt in &dts {
        let (scene, s) = run_case_scene(ctx, &[format!("time.dt={dt}")])?;
        let scale = s.rows.iter().map(|r| r.kinetic_energy).fold(0.0, f64::max);
        let d = max_drift(&s.rows, |r| r.total_energy) / scale;
        notes.push(format!("dt={dt:e}: {d:.3e}"));
        drifts.push(d);
        let a = Active::of(&scene, &s);
        active = a.describe();
        if missing.is_none() {
            missing = a.missing().map(|m| format!("dt={dt:e}: {m}"));
        }
    }
    let n = dts.len();
    let order = ((drifts[n - 2] / drifts[n - 1]).ln() / (dts[n - 2] / dts[n - 1]).ln()
        + (drifts[0] / drifts[1]).ln() / (dts[0] / dts[1]).ln())
        / 2.0;
    let ok = order >= range[0] && order <= range[1] && missing.is_none();
    Ok(Outcome {
        measured: order,
        bound: range[1],
        passed: ok,
        detail: format!(
            "max |E(t) − E(0)| / max E_kin: {}; observed order {order:.3}, required [{}, {}]; {active} (smallest dt){}",
            notes.join(", "),
            range[0],
            range[1],
            missing.map(|m| format!("; FAILS: {m}")).unwrap_or_default()
        ),
    })
}

fn hydrostatic(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let depth = scene
        .reference_number("depth")
        .ok_or(Error::NoSceneReference { key: "depth" })?;
    let (worst, rms, n) = crate::reference::hydrostatic_error(&scene, &s.final_state, depth);
    let ke = s.rows.last().map(|r| r.kinetic_energy).unwrap_or(0.0);
    Ok(Outcome::at_most(
        worst,
        ctx.bound()?,
        format!("max |P − ρ0 g (H − y)| / ρ0 g H over {n} particles below H − 2h at t = {}: rms {rms:.3e}; residual E_kin {ke:.3e} J", s.rows.last().map(|r| r.t).unwrap_or(0.0)),
    ))
}

fn taylor_green(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let expected = crate::reference::taylor_green_rate(&scene);
    let fit = ctx.f64_list("fit")?;
    let rate_in = |t0: f64, t1: f64| crate::reference::decay_rate(&s.rows, t0, t1);
    let rate = rate_in(fit[0], fit[1]);
    let t_end = s.rows.last().map(|r| r.t).unwrap_or(0.0);
    let late = rate_in(fit[1], t_end);
    let rel = (rate - expected) / expected;
    let bound = ctx.bound()?;
    // The later phase has no two-sided bound (the disorder-driven excess decay of standard
    // WCSPH, Adami, Hu & Adams 2013, depends on the particle noise, not on a known error), but
    // it is one-sided: disorder adds dissipation, so a later rate below the viscous rate by
    // more than the early window's bound means the viscous term weakened as the flow evolved.
    let late_rel = (late - expected) / expected;
    let late_ok = late_rel >= -bound;
    let mut o = Outcome::at_most(
        rel.abs(),
        bound,
        format!(
            "velocity decay rate {rate:.5} 1/s (E_kin fit, t in [{}, {}]) against 8π²ν/L² = {expected:.5}: relative {rel:+.4}; later, t in [{}, {t_end}]: {late:.4} 1/s ({:+.1} %, standard WCSPH's disorder-driven decay; required ≥ {:+.0} %{})",
            fit[0],
            fit[1],
            fit[1],
            100.0 * late_rel,
            -100.0 * bound,
            if late_ok { "" } else { ": FAILS, the later decay is slower than viscous" }
        ),
    );
    o.passed &= late_ok;
    Ok(o)
}

fn elliptical_drop(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let (scene0, _) = Scene::load(&scene.name, &sets(ctx, "set"))?;
    let e = crate::reference::elliptical_error(&scene0, &s)?;
    Ok(Outcome::at_most(
        e.relative.abs(),
        ctx.bound()?,
        format!(
            "t = {}: max y = {:.5} against y0/a(t) = {:.5}/{:.6} = {:.5} (semi-major axis of the continuum drop 1/a = {:.5}); relative {:+.4}",
            e.t, e.y_end, e.y0, e.a, e.expected, 1.0 / e.a, e.relative
        ),
    ))
}

fn dam_break_front(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = shared_run(ctx.str("scene")?, &sets(ctx, "set"))?;
    front_outcome(ctx, &scene, &s)
}

/// The residual column height of Martin & Moyce's collapse as the scene's `[[gauge]]` reads it
/// (the free-surface height on a vertical line near the back wall, [`crate::probes::sample_gauge`]
/// in the run itself), against their Table 6: H = h/(n²a) against τ = t√(g/a), the SPH time
/// shifted by `time_shift` (in τ), interpolated linearly between the gauge's samples at each
/// tabulated τ in `window`. The figure is the largest |H_SPH − H_exp|/H_exp. The run is the
/// front case's (the same scene and overrides share one run).
fn dam_break_height(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = shared_run(ctx.str("scene")?, &sets(ctx, "set"))?;
    let a = scene
        .reference_number("a")
        .ok_or(Error::NoSceneReference { key: "a" })?;
    let n2 = scene.reference_number("n2").unwrap_or(1.0);
    let ts = (scene.gravity_magnitude() / a).sqrt();
    let gauge = ctx.str("gauge")?;
    let rows = s.series.gauge(gauge)?;
    let shift = ctx.f64("time_shift")?;
    let sph: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| {
            (
                r.t * ts + shift,
                if r.wet { r.height / (n2 * a) } else { 0.0 },
            )
        })
        .collect();
    let data = crate::reference::reference_data(ctx.str("reference_file")?)?;
    let window = ctx.f64_list("window")?;
    let height = crate::reference::series_error(&sph, &data, [window[0], window[1]]);
    let notes = point_notes(&height.points, "τ", "not covered", 3);
    let at = rows.first().map_or(f64::NAN, |r| r.x);
    Ok(Outcome::at_most(
        height.worst,
        ctx.bound()?,
        format!(
            "gauge {gauge} at x = {at:.4} m, {} samples: max |H_SPH − H_exp| / H_exp for τ in [{}, {}], SPH time shifted by {shift} (SPH/experiment: {})",
            rows.len(),
            window[0],
            window[1],
            notes
        ),
    ))
}

/// The compared points of a reference series, `name=t: sph/experiment` (the SPH value with
/// `digits` decimals, `missing` where the run did not cover the time), joined by commas.
fn point_notes(points: &[(f64, f64, f64)], name: &str, missing: &str, digits: usize) -> String {
    points
        .iter()
        .map(|(t, sph, exp)| {
            if sph.is_nan() {
                format!("{name}={t}: {missing}/{exp:.2}")
            } else {
                format!("{name}={t}: {sph:.digits$}/{exp:.2}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The Martin & Moyce front check on a finished run.
pub fn front_outcome(ctx: &Ctx, scene: &Scene, s: &RunSummary) -> Result<Outcome> {
    let a = scene
        .reference_number("a")
        .ok_or(Error::NoSceneReference { key: "a" })?;
    let n2 = scene.reference_number("n2").unwrap_or(1.0);
    let g = scene.gravity_magnitude();
    let data = crate::reference::reference_data(ctx.str("reference_file")?)?;
    let window = ctx.f64_list("window")?;
    let shift = ctx.f64("time_shift")?;
    let front =
        crate::reference::front_error(&s.rows, a, n2, g, &data, [window[0], window[1]], shift);
    let worst = front.worst;
    let notes = point_notes(&front.points, "T", "not reached", 2);
    Ok(Outcome::at_most(
        worst,
        ctx.bound()?,
        format!("max |Z_SPH − Z_exp| / Z_exp for T in [{}, {}], SPH time shifted by {shift} (SPH/experiment: {})", window[0], window[1], notes),
    ))
}

/// The models a boundary case promises (its `promise` list).
fn promised_models(ctx: &Ctx) -> Vec<String> {
    match ctx.case.spec.params.get("promise") {
        Some(toml::Value::Array(a)) => a
            .iter()
            .filter_map(|v| v.as_str().map(String::from))
            .collect(),
        _ => Vec::new(),
    }
}

fn penetration(ctx: &Ctx) -> Result<Outcome> {
    let scene = ctx.str("scene")?;
    let promise = promised_models(ctx);
    let until = ctx.f64("until").ok();
    let (base, source) = Scene::load(scene, &sets(ctx, "set"))?;
    let rows = crate::compare::compare_boundaries(&base, &source, until, &mut |_| {})?;
    let mut bad = 0;
    let mut notes = Vec::new();
    for r in &rows {
        let promised = promise.contains(&r.model);
        if promised && (r.penetrations > 0 || r.status != "finished") {
            bad += r.penetrations.max(1);
        }
        notes.push(format!(
            "{}: {} ({}){}",
            r.model,
            r.penetrations,
            r.status,
            if promised { " [promised 0]" } else { "" }
        ));
    }
    for (m, why) in crate::compare::not_applicable(base.boundary.geometry) {
        notes.push(format!("{m}: not applicable ({why})"));
    }
    Ok(Outcome::exactly(
        bad as f64,
        0.0,
        format!(
            "fluid particles that ever crossed a wall, per model: {}",
            notes.join("; ")
        ),
    ))
}

/// Still water with every applicable model: the rms hydrostatic-pressure error after settling
/// must stay within the bound for the models the case promises; every model's spurious kinetic
/// energy and pressure error is reported in one table.
fn still_water(ctx: &Ctx) -> Result<Outcome> {
    let scene = ctx.str("scene")?;
    let promise = promised_models(ctx);
    let (base, source) = Scene::load(scene, &sets(ctx, "set"))?;
    let rows = crate::compare::compare_boundaries(&base, &source, None, &mut |_| {})?;
    let mut worst: f64 = 0.0;
    let mut notes = Vec::new();
    for r in &rows {
        let promised = promise.contains(&r.model);
        let e = r.pressure_error.unwrap_or(f64::INFINITY);
        if promised {
            worst = worst.max(if r.status == "finished" {
                e
            } else {
                f64::INFINITY
            });
        }
        notes.push(format!(
            "{}: pressure rms {}, E_kin/(MgH) {}{}",
            r.model,
            r.pressure_error
                .map(|v| format!("{v:.2e}"))
                .unwrap_or_else(|| r.status.clone()),
            r.spurious_ke
                .map(|v| format!("{v:.2e}"))
                .unwrap_or_else(|| "—".into()),
            if promised { " [promised]" } else { "" }
        ));
    }
    Ok(Outcome::at_most(
        worst,
        ctx.bound()?,
        format!(
            "worst promised rms |P − ρ0g(H − y)|/ρ0gH after settling; per model: {}",
            notes.join("; ")
        ),
    ))
}

/// `compare = "breaks"` (`model` and `printed_model` name the two walls, switched on the
/// scene through the typed API): the correct wall must hold the run (it finishes, no fluid
/// particle crosses) and the printed one must break it: the guard stops it with an instability
/// report, or particles cross. Which of the two, where and when, is printed.
fn printed_breaks(ctx: &Ctx) -> Result<Outcome> {
    let mut all = sets(ctx, "set");
    all.push("guard.stop_on_crossing=false".to_string());
    let (base, _) = Scene::load(ctx.str("scene")?, &all)?;
    let with_model = |key: &'static str| -> Result<(String, Scene)> {
        let name = ctx.str(key)?;
        let spec = crate::boundary::registry::by_name(name)
            .ok_or_else(|| Error::UnknownModel(name.to_string()))?;
        let mut scene = base.clone();
        scene.boundary.choice = base.boundary.choice.switched(spec.model);
        Ok((name.to_string(), scene))
    };
    let (correct, scene_c) = with_model("model")?;
    let (printed, scene_p) = with_model("printed_model")?;
    let c = run(scene_c, &RunOptions::default())?;
    let (broke, how) = match run(scene_p, &RunOptions::default()) {
        Ok(p) if p.penetrations > 0 => (
            true,
            format!("{} fluid particles crossed a wall", p.penetrations),
        ),
        Ok(p) => (
            false,
            format!("finished ({} steps) with no crossing", p.steps),
        ),
        Err(Error::Unstable(i)) => (
            true,
            format!(
                "stopped at step {}, t = {:.4} s: {} = {} ({})",
                i.step, i.t, i.quantity, i.value, i.cause
            ),
        ),
        Err(e) => return Err(e),
    };
    let held = c.penetrations == 0;
    Ok(Outcome {
        measured: if broke { 1.0 } else { 0.0 },
        bound: 1.0,
        passed: held && broke,
        detail: format!(
            "{correct}: finished, {} crossings over {} steps, {} fluid particles (must be 0); {printed}: {how} (must break)",
            c.penetrations, c.steps, c.n_fluid
        ),
    })
}

/// A printed variant against the correct form on the same scene, both run here (the correct
/// run is the calibration, so the bound is a ratio, not an absolute figure):
/// - `compare = "energy"`: the total-energy drift max|E(t) − E(0)| / max E_kin (kinetic,
///   internal, potential and dissipated) of the printed run must be at least `factor` times the
///   correct run's (whose drift is the time-stepping error, O(Δt²));
/// - `compare = "dissipation"`: the correct run must dissipate (E_dissipated > 0) and the
///   printed one must generate energy (E_dissipated < 0): measured E_diss,printed / E_diss,correct;
/// - `compare = "crossings"`: in counting mode, the correct run lets no fluid particle
///   through its walls and the printed one lets at least one: measured, the printed count.
/// - `compare = "breaks"`: the correct wall holds the run and the printed one breaks it
///   ([`printed_breaks`]).
fn printed_against_correct(ctx: &Ctx) -> Result<Outcome> {
    let printed = sets(ctx, "printed");
    let quantity = ctx.str("compare")?;
    let counting = vec!["guard.stop_on_crossing=false".to_string()];
    let extra: &[String] = if quantity == "crossings" {
        &counting
    } else {
        &[]
    };
    if quantity == "breaks" {
        return printed_breaks(ctx);
    }
    let (scene_c, c) = run_case_scene(ctx, extra)?;
    let mut with = printed.clone();
    with.extend(extra.iter().cloned());
    let (_, p) = run_case_scene(ctx, &with)?;
    let drift = |s: &RunSummary| {
        let scale = s.rows.iter().map(|r| r.kinetic_energy).fold(0.0, f64::max);
        max_drift(&s.rows, |r| r.total_energy) / scale
    };
    let dissipated = |s: &RunSummary| s.rows.last().map(|r| r.dissipated_energy).unwrap_or(0.0);
    let what = format!("printed ({})", printed.join(", "));
    Ok(match quantity {
        "energy" => {
            let factor = ctx.f64("factor")?;
            let (dc, dp) = (drift(&c), drift(&p));
            let active = Active::of(&scene_c, &c);
            let mut o = Outcome::at_least(
                dp / dc,
                factor,
                format!("energy drift / max E_kin: correct {dc:.3e}, {what} {dp:.3e} (ratio {:.3e}, {} and {} steps); {}", dp / dc, c.steps, p.steps, active.describe()),
            );
            if let Some(why) = active.missing() {
                o.passed = false;
                o.detail = format!("{}; FAILS: {why}", o.detail);
            }
            o
        }
        "dissipation" => {
            let (ec, ep) = (dissipated(&c), dissipated(&p));
            Outcome {
                measured: ep / ec,
                bound: 0.0,
                passed: ec > 0.0 && ep < 0.0,
                detail: format!("dissipated energy at the end: correct {ec:.4e} J (must be > 0), {what} {ep:.4e} J (must be < 0: the printed sign feeds energy in)"),
            }
        }
        "crossings" => {
            let (nc, np) = (c.penetrations, p.penetrations);
            Outcome {
                measured: np as f64,
                bound: 1.0,
                passed: nc == 0 && np >= 1,
                detail: format!("fluid particles that crossed a wall: correct {nc} (must be 0), {what} {np} (must be ≥ 1), {} fluid particles", c.n_fluid),
            }
        }
        other => {
            return Err(Error::CaseField {
                key: "compare",
                value: other.to_string(),
                expected: "\"energy\", \"dissipation\", \"crossings\" or \"breaks\"",
            })
        }
    })
}

/// The density-diffusion term of the continuity equation, evaluated by the solver's own
/// continuity pass (`Simulation::continuity_fn`) on the scene's initial state at rest, so that
/// dρ/dt is the diffusion term alone:
/// - `measure = "hydrostatic-rate"`: on the hydrostatic initial state, max_i |dρ_i/dt| of
///   `model` relative to Molteni & Colagrossi's, which diffuses the hydrostatic gradient where
///   the support is truncated (free surface, walls);
/// - `measure = "volume-sum"`: with the densities perturbed by 1 % and the positions jittered by
///   ±dx/10 (deterministic), |Σ_i V_i dρ_i/dt| / Σ_i V_i |dρ_i/dt| over the fluid: 0 to
///   round-off for a pairwise antisymmetric ψ_ij (the term is the divergence of a flux).
fn density_diffusion(ctx: &Ctx) -> Result<Outcome> {
    use crate::scene::{DensityDiffusionModel as M, DensityDiffusionSpec};
    let (base, _) = Scene::load(ctx.str("scene")?, &sets(ctx, "set"))?;
    let model = match ctx.str("model")? {
        "molteni-colagrossi" => M::MolteniColagrossi,
        "antuono" => M::Antuono,
        "fourtakas" => M::Fourtakas,
        other => {
            return Err(Error::CaseField {
                key: "model",
                value: other.to_string(),
                expected: "\"molteni-colagrossi\", \"antuono\" or \"fourtakas\"",
            })
        }
    };
    let measure = ctx.str("measure")?;
    let rates = |m: M, perturb: bool| -> Result<(Vec<f64>, crate::particles::Particles<2>)> {
        let mut scene = base.clone();
        scene.physics.density_diffusion = Some(DensityDiffusionSpec {
            model: m,
            delta: 0.1,
        });
        let mut sim = crate::sim::Simulation::new(scene)?;
        if perturb {
            let dx = sim.params.dx;
            for i in 0..sim.parts.n_fluid {
                // A fixed pseudo-random sequence (golden-ratio hashing): no rand dependency.
                let u = |k: u64| ((i as u64 * 2654435761 + k * 40503) % 1000) as f64 / 1000.0 - 0.5;
                sim.parts.density[i] *= 1.0 + 0.02 * u(1);
                sim.parts.position[i][0] += 0.2 * dx * u(2);
                sim.parts.position[i][1] += 0.2 * dx * u(3);
            }
        }
        sim.ensure_rates()?;
        (sim.continuity_fn)(&mut sim, None);
        let n = sim.parts.n_fluid;
        Ok((sim.rates.drho[..n].to_vec(), sim.parts.clone()))
    };
    let max_at = |d: &[f64], parts: &crate::particles::Particles<2>| {
        let (k, v) =
            d.iter().enumerate().fold(
                (0, 0.0f64),
                |a, (k, x)| if x.abs() > a.1 { (k, x.abs()) } else { a },
            );
        (v, parts.position[k])
    };
    match measure {
        "hydrostatic-rate" => {
            let (d, parts) = rates(model, false)?;
            let (dmc, parts_mc) = rates(M::MolteniColagrossi, false)?;
            let (worst, at) = max_at(&d, &parts);
            let (worst_mc, at_mc) = max_at(&dmc, &parts_mc);
            Ok(Outcome::at_most(
                worst / worst_mc,
                ctx.bound()?,
                format!(
                    "on the hydrostatic state at rest, max |dρ/dt| of {}: {worst:.3e} kg/m³/s at ({:.4}, {:.4}); Molteni–Colagrossi's: {worst_mc:.3e} at ({:.4}, {:.4}); ratio {:.3e}",
                    ctx.str("model")?,
                    at[0],
                    at[1],
                    at_mc[0],
                    at_mc[1],
                    worst / worst_mc
                ),
            ))
        }
        "volume-sum" => {
            let (d, parts) = rates(model, true)?;
            let n = parts.n_fluid;
            let vol = |i: usize| parts.mass[i] / parts.density[i];
            let net: f64 = (0..n).map(|i| vol(i) * d[i]).sum();
            let gross: f64 = (0..n).map(|i| vol(i) * d[i].abs()).sum();
            Ok(Outcome::at_most(
                net.abs() / gross,
                ctx.bound()?,
                format!(
                    "|Σ V dρ/dt| = {:.3e} against Σ V |dρ/dt| = {gross:.3e} m³·kg/m³/s over {n} fluid particles (densities ±1 %, positions ±dx/10)",
                    net.abs()
                ),
            ))
        }
        "tank-drift" => {
            let depth = base
                .reference_number("depth")
                .ok_or(Error::NoSceneReference { key: "depth" })?;
            let mut with = base.clone();
            with.physics.density_diffusion = Some(DensityDiffusionSpec { model, delta: 0.1 });
            let plain = run(base.clone(), &RunOptions::default())?;
            let diffused = run(with.clone(), &RunOptions::default())?;
            let (e0, rms0, _) =
                crate::reference::hydrostatic_error(&base, &plain.final_state, depth);
            let (e1, rms1, n) =
                crate::reference::hydrostatic_error(&with, &diffused.final_state, depth);
            let ke = |s: &RunSummary| s.rows.last().map(|r| r.kinetic_energy).unwrap_or(0.0);
            Ok(Outcome::at_least(
                e1 / e0,
                ctx.bound()?,
                format!(
                    "max |P − ρ0 g (H − y)| / ρ0 g H over {n} particles after the run: with {} {e1:.3e} (rms {rms1:.3e}, E_kin {:.3e} J), without diffusion {e0:.3e} (rms {rms0:.3e}, E_kin {:.3e} J)",
                    ctx.str("model")?,
                    ke(&diffused),
                    ke(&plain)
                ),
            ))
        }
        other => Err(Error::CaseField {
            key: "measure",
            value: other.to_string(),
            expected: "\"hydrostatic-rate\", \"volume-sum\" or \"tank-drift\"",
        }),
    }
}

/// The wall-pressure noise of a dam break's probe ([`crate::probes::wall_figures`], window
/// T = t√(g/H) in `window`) with the scene's density diffusion, against the same run without
/// it: measured, the ratio with/without, which must be at most `bound`.
fn wall_noise(ctx: &Ctx) -> Result<Outcome> {
    let (with, _) = Scene::load(ctx.str("scene")?, &sets(ctx, "set"))?;
    if with.physics.density_diffusion.is_none() {
        return Err(Error::CaseField {
            key: "scene",
            value: with.name.clone(),
            expected: "a scene with physics.density_diffusion",
        });
    }
    let probe = ctx.str("probe")?;
    let window = ctx.f64_list("window")?;
    let h = with
        .reference_number("height")
        .ok_or(Error::NoSceneReference { key: "height" })?;
    let g = with.gravity_magnitude();
    let mut without = with.clone();
    without.physics.density_diffusion = None;
    let figures = |scene: Scene| -> Result<crate::probes::WallFigures> {
        let s = run(scene, &RunOptions::default())?;
        let rows = s.series.probe(probe)?;
        Ok(crate::probes::wall_figures(
            rows,
            (g / h).sqrt(),
            with.fluid.rho0 * g * h,
            [window[0], window[1]],
            0.2,
        ))
    };
    let on = figures(with.clone())?;
    let off = figures(without)?;
    let describe = |f: &crate::probes::WallFigures| {
        format!(
            "impact T = {:.2}, plateau {:.3}, noise {:.3}, P from {:.2} to {:.2} ρ0gH, fluid fraction {:.2}",
            f.impact, f.plateau, f.noise, f.p_min, f.p_max, f.fraction
        )
    };
    Ok(Outcome::at_most(
        on.noise / off.noise,
        ctx.bound()?,
        format!(
            "probe {probe}, T in [{}, {}]: with diffusion {}; without {}",
            window[0],
            window[1],
            describe(&on),
            describe(&off)
        ),
    ))
}

/// One run per scene and overrides, kept for the other cases that read it (the Buchner cases
/// read the same run for four figures). Each run has a slot of its own: a second caller of the
/// same run waits for it, and different runs (an ensemble's members, another case's) go on side
/// by side. A failed run is not kept: the next caller runs it again and gets its error.
fn shared_run(name: &str, sets: &[String]) -> Result<(Scene, std::sync::Arc<RunSummary>)> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Slot = Arc<Mutex<Option<(Scene, Arc<RunSummary>)>>>;
    static RUNS: OnceLock<Mutex<HashMap<String, Slot>>> = OnceLock::new();
    let key = format!("{name}\u{1f}{}", sets.join("\u{1f}"));
    let slot = RUNS
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .entry(key)
        .or_default()
        .clone();
    let mut kept = slot.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((scene, s)) = kept.as_ref() {
        return Ok((scene.clone(), s.clone()));
    }
    let (scene, _) = Scene::load(name, sets)?;
    let s = Arc::new(run(scene.clone(), &RunOptions::default())?);
    *kept = Some((scene.clone(), s.clone()));
    Ok((scene, s))
}

/// The runs of an ensemble's members, each on a thread of its own (each run then steps on a
/// pool of its own, [`crate::sim::threads::for_particles`]), in member order: the members are
/// independent runs, each deterministic, so running them side by side changes no bit of any.
fn member_runs(
    name: &str,
    base: &[String],
    cfl: f64,
    members: usize,
) -> Result<Vec<std::sync::Arc<RunSummary>>> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..members)
            .map(|m| scope.spawn(move || shared_run(name, &member_sets(base, cfl, m)).map(|r| r.1)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// The median of a non-empty list (the mean of the middle two for an even count).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The relative step of the Courant coefficient between the members of a Buchner ensemble:
/// member k runs at time.cfl × (1 + k·1e-9). A perturbation far below the method's error (the
/// step's O(Δt²) truncation) and far above round-off, so that each member is another draw of
/// the round-off that the flow after the impact amplifies (a change at 1e-16 of the Fourtakas
/// term moved the H/60 secondary peak from 1.639 to 1.332, 2026-12-24).
pub const ENSEMBLE_CFL_STEP: f64 = 1e-9;

/// The overrides of ensemble member `m`: the case's own, and for m > 0 the Courant coefficient
/// `cfl` × (1 + m·[`ENSEMBLE_CFL_STEP`]).
fn member_sets(base: &[String], cfl: f64, m: usize) -> Vec<String> {
    let mut set = base.to_vec();
    if m > 0 {
        set.push(format!(
            "time.cfl={}",
            cfl * (1.0 + m as f64 * ENSEMBLE_CFL_STEP)
        ));
    }
    set
}

/// A validation figure of the Buchner 2002 dam break at the experiment's sensor P1 (centre
/// 0.160 m on the downstream wall) against the band that the experiment and the published SPH
/// results at that sensor span ([`crate::reference::buchner_sensor_p1`]): the case passes when
/// the run's figure lies within [min, max] of the experiment and the listed peers. For the
/// impact time, a run coarser than the peers' coarsest (H/40) is also allowed the later impact
/// that Marrone et al.'s own three resolutions extrapolate to at the run's H/dx. With
/// `members` = m > 1 the figure is the median over m runs whose Courant coefficients differ by
/// [`ENSEMBLE_CFL_STEP`] (member 0 the scene's own), and the detail lists every member's.
fn buchner_p1(ctx: &Ctx) -> Result<Outcome> {
    let name = ctx.str("scene")?;
    let base = sets(ctx, "set");
    let members = ctx.usize_or("members", 1)?.max(1);
    let probe = ctx.str("probe")?;
    let figure = ctx.str("figure")?;
    let k = crate::validation::P1_FIGURES
        .iter()
        .position(|f| *f == figure)
        .ok_or_else(|| Error::CaseField {
            key: "figure",
            value: figure.to_string(),
            expected: "impact, plateau, peak or peak-time",
        })?;
    let window = ctx.f64_list("window")?;
    let peak_window = ctx.f64_list("peak_window")?;
    let (window, peak_window) = ([window[0], window[1]], [peak_window[0], peak_window[1]]);
    // The members differ in time.cfl only: the scene's constants are member 0's.
    let scene = Scene::load(name, &base)?.0;
    let h = scene
        .reference_number("height")
        .ok_or(Error::NoSceneReference { key: "height" })?;
    let g = scene.gravity_magnitude();
    let (ts, ps) = ((g / h).sqrt(), scene.fluid.rho0 * g * h);
    let mut values = Vec::with_capacity(members);
    let mut t_end = f64::INFINITY;
    for s in member_runs(name, &base, scene.time.cfl, members)? {
        let rows = s.series.probe(probe)?;
        let sph: Vec<(f64, f64)> = rows.iter().map(|r| (r.t * ts, r.pressure / ps)).collect();
        let end = sph.last().map_or(0.0, |x| x.0);
        if end < peak_window[1] {
            return Err(Error::CaseField {
                key: "peak_window",
                value: format!("{peak_window:?}"),
                expected: "a window that the run covers (time.end of the scene)",
            });
        }
        t_end = t_end.min(end);
        values.push(crate::validation::p1_figures(&sph, window, peak_window)[k]);
    }
    let mine = median(&values);
    let ensemble = if members > 1 {
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let list: Vec<String> = values.iter().map(|v| format!("{v:.3}")).collect();
        format!(
            " (median of {members} runs at time.cfl × (1 + k·{ENSEMBLE_CFL_STEP:e}): {}; spread {:.3})",
            list.join(", "),
            hi - lo
        )
    } else {
        String::new()
    };
    let n = h / scene.particles.dx;
    let band =
        crate::validation::p1_band(k, crate::validation::p1_peers(k), n, window, peak_window)?;
    let (lo, hi) = (band.lo, band.hi);
    let listed = band.listed;
    let allowance = band.allowance;
    let (centre, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    Ok(Outcome::at_most(
        (mine - centre).abs(),
        half,
        format!(
            "probe {probe}, H/dx = {n:.0}, run to T = {t_end:.2}: {figure} {mine:.3}{ensemble}; band [{lo:.3}, {hi:.3}] from {}{allowance}",
            listed.join(", ")
        ),
    ))
}

#[cfg(test)]
mod tests {
    /// The ensemble's figure is the median (the middle value, or the mean of the middle two),
    /// whatever the order the members come in.
    #[test]
    fn the_ensemble_figure_is_the_median() {
        assert_eq!(super::median(&[1.879, 1.332, 1.6]), 1.6);
        assert_eq!(super::median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(super::median(&[0.5]), 0.5);
    }

    /// Member 0 is the case's own run (the other cases share it); member m > 0 adds the Courant
    /// coefficient × (1 + m·1e-9), which the scene reads back as that number.
    #[test]
    fn an_ensemble_member_perturbs_only_the_courant_coefficient() {
        let base = vec!["particles.dx=0.03".to_string()];
        assert_eq!(super::member_sets(&base, 0.25, 0), base);
        let set = super::member_sets(&base, 0.25, 3);
        assert_eq!(set.len(), 2);
        assert_eq!(set[0], base[0]);
        let (scene, _) = crate::scene::Scene::load("buchner", &set).unwrap();
        let want = 0.25 * (1.0 + 3.0 * super::ENSEMBLE_CFL_STEP);
        assert_eq!(scene.time.cfl, want);
        assert_ne!(scene.time.cfl, 0.25);
        assert_eq!(scene.particles.dx, 0.03);
    }
}
