//! Implicit-mode cases (SPEC §6, App. C): the (C.1) operator on a manufactured solution, the
//! projection's divergence reduction and the sign of its source, the dam break's volume.
//!
//! The lattice cases run the implicit step's own functions ([`Ppe::moments`],
//! [`ppe::source_term`], [`Ppe::fluid_row`], [`Ppe::corrected_gradients`]) on a lattice
//! whose outer layer holds known values: no copy of the assembly lives here.

use super::solver::run_case_scene;
use super::{Check, Ctx, Outcome};
use crate::error::{Error, Result};
use crate::implicit::lu_solve;
use crate::implicit::ppe::{self, Ppe};
use crate::kernel::{CubicSpline, Kernel};
use crate::neighbours::{find_neighbours, Domain, NeighbourList};
use crate::pairs::terms::DivergenceForm;
use crate::scene::{Laplacian, PpeSource};
use std::f64::consts::PI;

pub const CHECKS: &[(&str, Check)] = &[
    ("isph-manufactured", manufactured),
    ("isph-projection", projection),
    ("isph-dam-break", dam_break),
    ("isph-volume", volume),
    ("isph-at-rest", at_rest),
    ("isph-initial-pressure", initial_pressure),
];

/// A lattice on [−b, 1 + b]² with spacing 1/n (cell-centred), b ≥ the support radius: the
/// particles outside [0, 1]² are the boundary layer holding exact values.
struct Lattice {
    pos: Vec<[f64; 2]>,
    inside: Vec<bool>,
    h: f64,
    vol: f64,
}

impl Lattice {
    /// The unknown index of each inside particle (usize::MAX for the layer), and their count.
    fn unknowns(&self) -> (Vec<usize>, usize) {
        let mut idx = vec![usize::MAX; self.pos.len()];
        let mut m = 0;
        for (i, inside) in self.inside.iter().enumerate() {
            if *inside {
                idx[i] = m;
                m += 1;
            }
        }
        (idx, m)
    }
}

fn lattice(n: usize, h_dx: f64) -> Lattice {
    let dx = 1.0 / n as f64;
    let h = h_dx * dx;
    let layers = (2.0 * h / dx).ceil() as i64 + 1;
    let mut pos = Vec::new();
    let mut inside = Vec::new();
    for j in -layers..n as i64 + layers {
        for i in -layers..n as i64 + layers {
            let x = [(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx];
            pos.push(x);
            inside.push(i >= 0 && j >= 0 && i < n as i64 && j < n as i64);
        }
    }
    Lattice {
        pos,
        inside,
        h,
        vol: dx * dx,
    }
}

/// The implicit step's PPE on a lattice: every particle a fluid particle of density ρ0 and
/// mass ρ0 dx², no walls, no images, no gravity.
fn lattice_ppe<'a>(
    lat: &'a Lattice,
    domain: &'a Domain<2>,
    nl: &'a NeighbourList,
    mass: &'a [f64],
    rho0: f64,
) -> Ppe<'a, CubicSpline> {
    Ppe {
        kernel: CubicSpline,
        h: lat.h,
        eta2: crate::pairs::ETA2_FACTOR * lat.h * lat.h,
        rho0,
        gravity: [0.0; 2],
        domain,
        positions: &lat.pos,
        mass,
        list: nl,
        n_fluid: lat.pos.len(),
        images: &ppe::NO_IMAGES,
    }
}

fn parse_laplacian(ctx: &Ctx) -> Result<Laplacian> {
    match ctx.str("laplacian").unwrap_or("cleary-monaghan") {
        "cleary-monaghan" => Ok(Laplacian::ClearyMonaghan),
        "corrected" => Ok(Laplacian::Corrected),
        other => Err(Error::CaseField {
            key: "laplacian",
            value: other.to_string(),
            expected: "\"cleary-monaghan\" or \"corrected\"",
        }),
    }
}

/// Solve the implicit step's rows ∇·(∇P/ρ0)_i = ∇²P_exact/ρ0 for the inside particles, the
/// layer holding `exact`; returns max |P − exact| over the inside.
fn manufactured_error(n: usize, h_dx: f64, laplacian: Laplacian, rho0: f64) -> Result<f64> {
    let lat = lattice(n, h_dx);
    let k = CubicSpline;
    let radius = Kernel::<2>::support_radius(&k, lat.h);
    let domain = Domain::bounded([-1.0, -1.0], [2.0, 2.0]);
    let nl = find_neighbours(&domain, radius, &lat.pos)?;
    let exact = |x: [f64; 2]| (PI * x[0]).sin() * (PI * x[1]).sin();
    let lap = |x: [f64; 2]| -2.0 * PI * PI * exact(x);
    let (idx, m) = lat.unknowns();
    let mass = vec![rho0 * lat.vol; lat.pos.len()];
    let ppe = lattice_ppe(&lat, &domain, &nl, &mass, rho0);
    let known: Vec<f64> = lat.pos.iter().map(|&x| exact(x)).collect();
    let rest = vec![[0.0; 2]; lat.pos.len()];
    let mut trips = Vec::new();
    let mut b = vec![0.0; m];
    for i in 0..lat.pos.len() {
        if idx[i] == usize::MAX {
            continue;
        }
        let mom = ppe.moments(i, &rest, DivergenceForm::Correct);
        let rhs = ppe.fluid_row(
            i,
            idx[i],
            &idx,
            &mom,
            laplacian,
            lap(lat.pos[i]) / rho0,
            Some(&known),
            &mut trips,
        );
        b[idx[i]] = rhs;
    }
    let p = lu_solve(m, &trips, &b)?;
    let mut worst: f64 = 0.0;
    for i in 0..lat.pos.len() {
        if idx[i] != usize::MAX {
            worst = worst.max((p[idx[i]] - exact(lat.pos[i])).abs());
        }
    }
    Ok(worst)
}

fn manufactured(ctx: &Ctx) -> Result<Outcome> {
    let ns: Vec<usize> = ctx.f64_list("n")?.iter().map(|v| *v as usize).collect();
    let h_dx = ctx.f64("h_dx")?;
    let laplacian = parse_laplacian(ctx)?;
    let rho0 = ctx.f64_or("rho0", 1.0)?;
    let errs: Vec<f64> = ns
        .iter()
        .map(|&n| manufactured_error(n, h_dx, laplacian, rho0))
        .collect::<Result<_>>()?;
    let (e0, e1) = (errs[errs.len() - 2], errs[errs.len() - 1]);
    let (n0, n1) = (ns[ns.len() - 2] as f64, ns[ns.len() - 1] as f64);
    let order = (e0 / e1).ln() / (n1 / n0).ln();
    let band = ctx.f64_list("order")?;
    let detail = format!(
        "max |P − sin πx sin πy| at n = {:?}: {}; observed order {order:.3} (band {band:?}); laplacian {laplacian:?}, ρ0 = {rho0}",
        ns,
        errs.iter()
            .map(|e| format!("{e:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let ok = order >= band[0] && order <= band[1];
    Ok(Outcome::at_most(
        if ok { e1 } else { f64::INFINITY },
        ctx.bound()?,
        detail,
    ))
}

/// rms of the SPH divergence −Σ V u_ij·∇W over particles at least two supports from the edge,
/// before and after one projection by the implicit step's functions (Δt = 1).
fn projection_ratio(
    n: usize,
    h_dx: f64,
    source: PpeSource,
    laplacian: Laplacian,
    rho0: f64,
) -> Result<(f64, f64)> {
    let lat = lattice(n, h_dx);
    let k = CubicSpline;
    let radius = Kernel::<2>::support_radius(&k, lat.h);
    let domain = Domain::bounded([-1.0, -1.0], [2.0, 2.0]);
    let nl = find_neighbours(&domain, radius, &lat.pos)?;
    // u* = ∇φ, φ = sin πx sin πy / π: ∇·u* = −2π φ. The layer outside [0, 1]² is the free
    // surface (P = 0) and carries u* too.
    let u: Vec<[f64; 2]> = lat
        .pos
        .iter()
        .map(|x| {
            [
                (PI * x[0]).cos() * (PI * x[1]).sin(),
                (PI * x[0]).sin() * (PI * x[1]).cos(),
            ]
        })
        .collect();
    let mass = vec![rho0 * lat.vol; lat.pos.len()];
    let ppe = lattice_ppe(&lat, &domain, &nl, &mass, rho0);
    let form = ppe::source_divergence(source);
    let (idx, m) = lat.unknowns();
    let mut trips = Vec::new();
    let mut b = vec![0.0; m];
    let mut moments = Vec::with_capacity(lat.pos.len());
    for i in 0..lat.pos.len() {
        let mom = ppe.moments(i, &u, form);
        moments.push(mom);
        if idx[i] == usize::MAX {
            continue;
        }
        let s = ppe::source_term(source, &mom, 1.0, 0.0, 0.0, false, 1.0);
        let rhs = ppe.fluid_row(i, idx[i], &idx, &mom, laplacian, s, None, &mut trips);
        b[idx[i]] = rhs;
    }
    let x = lu_solve(m, &trips, &b)?;
    let p: Vec<f64> = (0..lat.pos.len())
        .map(|i| if idx[i] == usize::MAX { 0.0 } else { x[idx[i]] })
        .collect();
    let q = vec![0.0; lat.pos.len()];
    // u = u* − Δt ∇P/ρ0 with the step's corrected gradient.
    let mut un = u.clone();
    for i in 0..lat.pos.len() {
        if idx[i] == usize::MAX {
            continue;
        }
        let (g2, _) = ppe.corrected_gradients(i, &moments[i].l, &p, &q);
        un[i] = ppe.velocity(&u[i], &g2, 1.0);
    }
    let div = |v: &[[f64; 2]], i: usize| ppe.moments(i, v, DivergenceForm::Correct).divu;
    let margin = 2.0 * radius;
    let (mut s0, mut s1, mut c) = (0.0, 0.0, 0);
    for i in 0..lat.pos.len() {
        let x = lat.pos[i];
        if x[0] > margin && x[0] < 1.0 - margin && x[1] > margin && x[1] < 1.0 - margin {
            s0 += div(&u, i).powi(2);
            s1 += div(&un, i).powi(2);
            c += 1;
        }
    }
    Ok(((s0 / c as f64).sqrt(), (s1 / c as f64).sqrt()))
}

fn projection(ctx: &Ctx) -> Result<Outcome> {
    let n = ctx.f64("n")? as usize;
    let h_dx = ctx.f64("h_dx")?;
    let source = match ctx.str("source")? {
        "divergence" => PpeSource::Divergence,
        "divergence-printed" => PpeSource::DivergencePrinted,
        other => {
            return Err(Error::CaseField {
                key: "source",
                value: other.to_string(),
                expected: "\"divergence\" or \"divergence-printed\"",
            })
        }
    };
    let laplacian = parse_laplacian(ctx)?;
    let rho0 = ctx.f64_or("rho0", 1.0)?;
    let (before, after) = projection_ratio(n, h_dx, source, laplacian, rho0)?;
    let ratio = after / before;
    let detail = format!(
        "rms ∇·u over the interior: before {before:.3e}, after {after:.3e} (after/before {ratio:.3e}), source {}, laplacian {laplacian:?}, ρ0 = {rho0}",
        ctx.str("source")?
    );
    Ok(match ctx.str("expect")? {
        "reduces" => Outcome::at_most(ratio, ctx.bound()?, detail),
        _ => Outcome::at_least(
            ratio,
            ctx.bound()?,
            format!("{detail}; the printed sign must NOT reduce it"),
        ),
    })
}

/// The dam break in implicit mode: front against Martin & Moyce (the solver case's check); the
/// interior volume change is reported.
fn dam_break(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let front = super::solver::front_outcome(ctx, &scene, &s)?;
    let stats = s.isph.clone().ok_or(Error::Internal(
        "the case's scene does not run in implicit mode",
    ))?;
    let detail = format!(
        "{}; max |ΔV/V0| interior {:.3e} (case isph.dam-break.volume), all fluid {:.3e}; {} solves, {} steps, {} LU factorisations ({} lagged-LU fallbacks), {} iterations, max true residual {:.1e}, {} pinned, {} put back at walls",
        front.detail, stats.max_volume_change, stats.max_total_volume_change, stats.solves, s.steps, stats.factorisations, stats.lagged_fallbacks, stats.iterations, stats.max_residual, stats.pinned, stats.reflected
    );
    let mut o = with_active(
        Outcome::at_most(front.measured, ctx.bound()?, detail),
        &scene,
        &s,
    );
    // A lagged-LU case must have solved with old factors (or it verified LU again).
    let spec = scene.integrator.isph().cloned().unwrap_or_default();
    if spec.solver == crate::scene::PpeSolver::LaggedLu && stats.factorisations >= s.steps {
        o.passed = false;
        o.detail = format!(
            "{}; FAILS: lagged-lu factorised at every step ({} in {} steps)",
            o.detail, stats.factorisations, s.steps
        );
    }
    Ok(o)
}

/// The viscous work the implicit step credits to the dissipated energy must be dissipative
/// (positive, never decreasing) where a viscosity is on, and the pressure must have acted:
/// otherwise the case fails whatever its own figure ([`super::solver::Active`]).
fn with_active(mut o: Outcome, scene: &crate::scene::Scene, s: &crate::sim::RunSummary) -> Outcome {
    let a = super::solver::Active::of(scene, s);
    o.detail = format!("{}; {}", o.detail, a.describe());
    if let Some(why) = a.missing() {
        o.passed = false;
        o.detail = format!("{}; FAILS: {why}", o.detail);
    }
    o
}

/// The fluid's volume change in implicit mode (SPEC §4): the largest change over the run of
/// the mean specific volume ρ0/ρ_sum of the particles with a complete support. `expect =
/// "exceeds"` asserts the opposite (a variant without the volume terms must show the drift).
fn volume(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let stats = s.isph.clone().ok_or(Error::Internal(
        "the case's scene does not run in implicit mode",
    ))?;
    let spec = scene.integrator.isph().cloned().unwrap_or_default();
    let detail = format!(
        "max |ΔV/V0| of the interior over {} steps: {:.3e} (all fluid, truncated supports included: {:.3e}); source {:?}, laplacian {:?}, shifting {:?} (max {:.3} h, {} capped), volume correction β = {}, density relaxation α = {}, {} put back at walls",
        s.steps,
        stats.max_volume_change,
        stats.max_total_volume_change,
        spec.source,
        spec.laplacian,
        spec.shifting,
        stats.max_shift,
        stats.shift_capped,
        spec.volume_correction,
        spec.density_relaxation,
        stats.reflected
    );
    let o = at_most_or_exceeding(ctx, stats.max_volume_change, detail)?;
    Ok(with_active(o, &scene, &s))
}

/// The still tank as a discrete equilibrium: with ghost walls on a lattice, P = ρ0 g (H − dx/2 −
/// y) (zero on the free-surface row) satisfies the corrected PPE exactly and its corrected
/// gradient balances gravity exactly, so the fluid must stay at rest to round-off. Measured:
/// max_i |P_i − ρ0 g (H − dx/2 − y_i)| / ρ0 g H over every fluid particle at the end; the
/// kinetic energy E_kin/(M g H) is printed. `expect = "exceeds"` for a Laplacian that is not
/// consistent there.
fn at_rest(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let depth = scene
        .reference_number("depth")
        .ok_or(Error::NoSceneReference { key: "depth" })?;
    let g = scene.gravity_magnitude();
    let rho0 = scene.fluid.rho0;
    let top = depth - 0.5 * scene.particles.dx;
    let p = &s.final_state;
    let mut worst: f64 = 0.0;
    let mut mass = 0.0;
    for i in 0..p.n_fluid {
        let exact = rho0 * g * (top - p.position[i][1]);
        worst = worst.max((p.pressure[i] - exact).abs() / (rho0 * g * depth));
        mass += p.mass[i];
    }
    let ke = s.rows.last().map(|r| r.kinetic_energy).unwrap_or(0.0) / (mass * g * depth);
    let spec = scene.integrator.isph().cloned().unwrap_or_default();
    let detail = format!(
        "max |P − ρ0 g (H − dx/2 − y)| / ρ0 g H over {} fluid particles at t = {}: {worst:.3e}; E_kin/(M g H) {ke:.3e}; laplacian {:?}",
        p.n_fluid,
        s.rows.last().map(|r| r.t).unwrap_or(0.0),
        spec.laplacian
    );
    at_most_or_exceeding(ctx, worst, detail)
}

/// The implicit mode's pressure one step after the release of the dam-break column against
/// the incompressible potential problem ([`crate::reference::release_pressure_error`]).
fn initial_pressure(ctx: &Ctx) -> Result<Outcome> {
    let (scene, s) = run_case_scene(ctx, &[])?;
    let e = crate::reference::release_pressure_error(&scene, &s, ctx.usize("fd_cells")?)?;
    Ok(Outcome::at_most(e.worst, ctx.bound()?, e.detail))
}

/// At most the bound, or with `expect = "exceeds"` at least it (a variant that must show the
/// defect its default removes).
fn at_most_or_exceeding(ctx: &Ctx, measured: f64, detail: String) -> Result<Outcome> {
    Ok(if ctx.str("expect").ok() == Some("exceeds") {
        Outcome::at_least(
            measured,
            ctx.bound()?,
            format!("{detail}; must EXCEED the bound"),
        )
    } else {
        Outcome::at_most(measured, ctx.bound()?, detail)
    })
}
