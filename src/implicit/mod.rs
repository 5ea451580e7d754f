//! The implicit mode: incompressible SPH projection (dissertation App. C; Cummins & Rudman 1999,
//! Shao & Lo 2003), `integrator.scheme = "isph"`.
//!
//! One step at the positions x^n:
//! 1. u* = u^n + Δt (g + ν-term + wall forces): the prediction without pressure;
//! 2. free surface: ∇·r_i = −Σ_j V_j x_ij·∇_i W_ij (walls and images included) below
//!    `free_surface` (default 1.5 against 2 in the interior of a 2D fluid; Lee et al. 2008)
//!    makes P_i = 0 (Dirichlet; `surface = "dirichlet"`, default), or, with `surface =
//!    "extended"`, makes i an unknown whose row has the missing part of its support at P = 0
//!    and no source ([`Ppe::surface_row`]), P ≥ 0 kept by an active set of re-solves;
//! 3. the pressure Poisson equation (C.1) for the other fluid particles,
//!    Σ_j (2V_j/ρ_j)(P_i − P_j) x_ij·∇_iW_ij/(r_ij² + η²) = s_i, η² = 0.01h², with the source
//!    s_i = ∇·u*_i/Δt, ∇·u*_i = −Σ_j V_j u*_ij·∇_iW_ij (SPEC §6: the printed (C.1) has the
//!    opposite sign, kept as `divergence-printed`), or the density-invariant
//!    s_i = (ρ_ref − ρ*_i)/(ρ_refΔt²), ρ*_i = ρ_i(1 − Δt∇·u*_i) with ρ_i the summation density
//!    (on the particles with a complete support; the divergence source on the others);
//!    the Laplacian is (C.1) minus m_i·∇P_i (`laplacian = "corrected"`, default; m_i =
//!    Σ_j c_ij x_ij, ∇P_i the corrected gradient of step 4), exact for a linear pressure on a
//!    truncated support, or (C.1) as printed (`"cleary-monaghan"`);
//!    the matrix is assembled from triplets (rows in parallel) as a faer sparse matrix and solved
//!    by sparse LU (symbolic factorisation reused while the pattern is unchanged), BiCGSTAB or
//!    CG with a Jacobi preconditioner, or BiCGSTAB preconditioned by an earlier step's LU
//!    factors (`lagged-lu`); the true residual ‖b − AP‖/‖b‖ is checked after every
//!    solve;
//! 4. u^{n+1} = u* − Δt ∇P/ρ0 with the corrected difference form (Bonet & Lok 1999), see below;
//! 5. x^{n+1} = x^n + Δt (u^n + u^{n+1})/2 + β ∇q/ρ0, the volume correction: L q =
//!    (ρ_i − ρ_ref)/ρ_ref with the same matrix L on the particles with a complete support
//!    (`volume_correction = β`, default 0.5; a second right side, the LU factors reused);
//! 6. Fickian shifting (Lind et al. 2012, D = A h |u| Δt), tangential near the free surface.
//!
//! Without 5 and 6 the divergence-free projection lets the particles drift: in the dam break
//! the bottom rows sank into the floor's wall particles (summation density 2.4 ρ0, interior
//! volume −12 %).
//!
//! The fluid density is ρ0 (incompressible); the summation density is kept for the
//! density-invariant source and for the compressibility diagnostic (the change of the mean
//! specific volume ρ0/ρ of the interior particles, SPEC §4).
//!
//! Walls: `dynamic` particles are unknowns whose rows extrapolate the fluid pressure
//! hydrostatically, P_w Σ_f W_wf = Σ_f W_wf (P_f + ρ0 g·(x_w − x_f)) (Adami, Hu & Adams 2012);
//! a wall particle with no fluid neighbour gets P = 0. `ghost`, `ferrari` and `catenary` walls
//! act through mirror images of the fluid neighbours (reflection across the face, or across
//! the catenary's tangent line at the wall point nearest to i), each carrying its source's
//! pressure extended hydrostatically, P' = P_j + ρ0 g·(x' − x_j) (a Neumann condition
//! ∂P/∂n = ρ0 g·n), in the free-surface test, the PPE and the pressure gradient. The catenary
//! model acts through its wall points' Frenet frame as that mirror; its repulsive force is left
//! out of the prediction (with it the n = 36 well blew up at t = 0.4 s: a stiff explicit force
//! fights the projection). Particles that reach a wall anyway (a free-surface particle has
//! P = 0 and meets the wall with no pressure) are reflected back and counted as penetrations.
//! Negative pressures are clamped to 0 when the scene sets `physics.negative_pressure =
//! "clamp"` (the ISPH scenes do: unclamped suction at the dam-break front pulled particles onto
//! the floor and the run blew up at t = 0.16 s). The time step is limited by
//! CFL on the velocity, Δt ≤ C h/|u|_max, by the force criterion C_f √(h/|a|_max) and the
//! viscous one, never by the sound speed.

pub mod ppe;
mod solve;
pub mod state;

pub use ppe::{Moments, Ppe};
pub use solve::{lu_solve, residual, HISTORY_EVERY};
pub use state::{IsphState, IsphStats};

use crate::boundary::mirror::Image;
use crate::error::{Error, Result};
use crate::kernel::{Kernel, RadialKernel};
use crate::pairs::terms::{self, ArtificialViscosity};
use crate::pairs::{dot, Pair};
use crate::scene::{BoundaryModel, Shifting, SurfaceCondition};
use crate::sim::state::{Limiter, Scheme, Simulation};
use faer::sparse::SparseColMat;
use rayon::prelude::*;
use solve::solve;
use std::time::Instant;

/// The projection as a [`Scheme`] for kernel `K` with the viscous terms `AV`, `LV` compiled in
/// or out. Its Δt limit needs the prediction's accelerations (force criterion), so
/// [`Scheme::dt_limit`] computes them and [`Scheme::advance`] uses them.
pub struct Projection<K, const AV: bool, const LV: bool> {
    prediction: Prediction,
    _kernel: std::marker::PhantomData<K>,
}

/// What the Δt limit computed for the step: accelerations without pressure (with the wall
/// forces), their viscous part, and when the step started (the timers). Its vectors are kept
/// between steps; `t_start` is `None` until the Δt limit has computed them for the step.
#[derive(Default)]
struct Prediction {
    acc: Vec<[f64; 2]>,
    visc: Vec<[f64; 2]>,
    t_start: Option<Instant>,
}

/// The projection scheme for a scene's kernel and viscous terms.
pub fn build<K: RadialKernel>(_k: K, artificial: bool, laminar: bool) -> Box<dyn Scheme> {
    fn make<K: RadialKernel, const AV: bool, const LV: bool>() -> Box<dyn Scheme> {
        Box::new(Projection::<K, AV, LV> {
            prediction: Prediction::default(),
            _kernel: std::marker::PhantomData,
        })
    }
    match (artificial, laminar) {
        (false, false) => make::<K, false, false>(),
        (false, true) => make::<K, false, true>(),
        (true, false) => make::<K, true, false>(),
        (true, true) => make::<K, true, true>(),
    }
}

impl<K: RadialKernel, const AV: bool, const LV: bool> Scheme for Projection<K, AV, LV> {
    /// CFL on the velocity, Δt ≤ C h/|u|_max, the force criterion C_f √(h/|a|_max) and the
    /// viscous one; never the sound speed.
    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        let t_start = Instant::now();
        let k = K::default();
        let h = sim.prm.h;
        let radius = Kernel::<2>::support_radius(&k, h);
        sim.search_all(radius)?;
        let Prediction { acc, visc, .. } = &mut self.prediction;
        predict::<K, AV, LV>(sim, acc, visc);
        let nf = sim.parts.n_fluid;
        let vmax = sim.parts.velocity[..nf]
            .iter()
            .map(|v| dot(v, v).sqrt())
            .fold(0.0, f64::max);
        let amax = acc[..nf]
            .iter()
            .map(|a| dot(a, a).sqrt())
            .fold(0.0, f64::max);
        let (ts, nu) = (&sim.params, sim.prm.nu);
        let (mut dt, mut lim) = (f64::INFINITY, Limiter::Cfl);
        if vmax > 0.0 {
            dt = ts.cfl * h / vmax;
        }
        if amax > 0.0 && ts.force * (h / amax).sqrt() < dt {
            dt = ts.force * (h / amax).sqrt();
            lim = Limiter::Force;
        }
        if nu > 0.0 && ts.viscous * h * h / nu < dt {
            dt = ts.viscous * h * h / nu;
            lim = Limiter::Viscous;
        }
        self.prediction.t_start = Some(t_start);
        Ok((dt, lim))
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        let t_start = self.prediction.t_start.take().ok_or(Error::Internal(
            "implicit step advanced without its prediction",
        ))?;
        let pred = &self.prediction;
        let mut st = sim.isph.take().ok_or(Error::Internal(
            "integrator.scheme = \"isph\" without its implicit-mode state",
        ))?;
        let out = project::<K, AV, LV>(sim, &mut st, dt, pred, t_start);
        sim.isph = Some(st);
        out
    }

    fn split_before_output(&self) -> bool {
        true
    }

    fn stops_on_collapse(&self) -> bool {
        false
    }
}

/// Step 1: the accelerations without pressure, u* = u^n + Δt a (gravity and the viscous
/// terms, then the wall forces) into `acc`, and their viscous part (with gravity) into `visc`.
fn predict<K: RadialKernel, const AV: bool, const LV: bool>(
    sim: &Simulation,
    acc: &mut Vec<[f64; 2]>,
    visc: &mut Vec<[f64; 2]>,
) {
    let k = K::default();
    let h = sim.prm.h;
    let eta2 = sim.prm.eta2;
    let n = sim.parts.len();
    let nf = sim.parts.n_fluid;
    let rho0 = sim.eos.rho0;
    let g = sim.gravity;
    let nu = sim.prm.nu;
    let c0 = sim.eos.c0;
    let av: &ArtificialViscosity = &sim.prm.av;
    let (pos, vel, mass) = (&sim.parts.position, &sim.parts.velocity, &sim.parts.mass);
    let nl = &sim.nl;
    let dom = &sim.domain;
    // Free-slip wall particles (`[boundary.dynamic] velocity = "free-slip"`): the viscous terms
    // over fluid neighbours only. A flag test per pair here, not a monomorphised loop: this
    // predictor is a few per cent of an implicit step, whose cost is the pressure solve.
    let fluid_only = sim.scene.boundary.free_slip_particles();
    // 1. Accelerations without pressure.
    acc.clear();
    acc.resize(n, [0.0; 2]);
    acc[..nf].par_iter_mut().enumerate().for_each(|(i, a)| {
        let mut s = g;
        if AV || LV {
            for &j in nl.of(i) {
                let j = j as usize;
                if j == i || (fluid_only && j >= nf) {
                    continue;
                }
                let p = Pair::new(&k, h, j, dom.separation(&pos[i], &pos[j]));
                let v = [vel[i][0] - vel[j][0], vel[i][1] - vel[j][1]];
                if LV {
                    let f = terms::laminar_viscosity(
                        nu,
                        eta2,
                        mass[j],
                        rho0,
                        rho0,
                        &v,
                        &p.x_ij,
                        &p.grad_w_ij,
                        p.r2,
                    );
                    s[0] += f[0];
                    s[1] += f[1];
                }
                if AV {
                    // Monaghan's α term with c0 and ρ0: a numerical viscosity ν ≈ α c0 h/8.
                    let f = terms::artificial_viscosity(av, h, eta2, mass[j], &v, c0, rho0, &p);
                    s[0] += f[0];
                    s[1] += f[1];
                }
            }
        }
        *a = s;
    });
    // The catenary wall acts through its Frenet frame as the mirror (images), not through its
    // repulsive force: a stiff wall force in the prediction fights the projection (the n = 36
    // well blew up at t = 0.4 s with it).
    visc.clear();
    if AV || LV {
        visc.extend_from_slice(&acc[..nf]);
    }
    if sim.params.walls != BoundaryModel::Catenary {
        sim.boundary.add_forces(&sim.parts, acc);
    }
}

/// Particles (or unknowns) per parallel chunk of the implicit step's image and row buffers.
const CHUNK: usize = 256;

/// The implicit step's buffers, kept in [`IsphState`] between steps and reused (cleared, their
/// capacity kept): the mirror images and the matrix rows, per chunk and joined.
#[derive(Default)]
pub(crate) struct Work {
    images: ppe::Images,
    chunks: Vec<Chunk>,
    unknowns: Vec<usize>,
    trips: Vec<faer::sparse::Triplet<usize, usize, f64>>,
    matrix: solve::CscStore,
    /// u* (all particles) and u* − Δt g (fluid).
    us: Vec<[f64; 2]>,
    ws: Vec<[f64; 2]>,
    per: Vec<Moments>,
    surface: Vec<bool>,
    inner: Vec<bool>,
    has_fluid: Vec<bool>,
    full: Vec<f64>,
    zero: Vec<bool>,
    idx: Vec<usize>,
    b: Vec<f64>,
    bq: Vec<f64>,
    guess: Vec<f64>,
    guess_q: Vec<f64>,
    q: Vec<f64>,
    p: Vec<f64>,
    unew: Vec<[f64; 2]>,
    dr: Vec<[f64; 2]>,
    grad: Vec<[f64; 2]>,
    shifts: Vec<([f64; 2], bool)>,
    reached: Vec<bool>,
    todo: Vec<usize>,
}

/// One parallel chunk's buffers.
#[derive(Default)]
struct Chunk {
    images: Vec<Image>,
    counts: Vec<usize>,
    buf: Vec<Image>,
    tmp: Vec<u32>,
    trips: Vec<faer::sparse::Triplet<usize, usize, f64>>,
    b: Vec<f64>,
    bq: Vec<f64>,
}

/// The per-particle values `v` of the particles that are unknowns (`idx[i] != usize::MAX`),
/// in unknown order (0 for a particle beyond `v`), into `out`: the solves' initial guesses.
fn of_unknowns(idx: &[usize], v: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(
        (0..idx.len())
            .filter(|&i| idx[i] != usize::MAX)
            .map(|i| v.get(i).copied().unwrap_or(0.0)),
    );
}

/// Steps 2–6: the projection over `dt` with the prediction of [`predict`].
fn project<K: RadialKernel, const AV: bool, const LV: bool>(
    sim: &mut Simulation,
    st: &mut IsphState,
    dt: f64,
    pred: &Prediction,
    t_start: Instant,
) -> Result<()> {
    let Prediction { acc, visc, .. } = pred;
    // The step's buffers (kept between steps: a step allocates nothing once they have grown).
    let mut work = std::mem::take(&mut st.work);
    let out = project_with::<K, AV, LV>(sim, st, &mut work, dt, acc, visc, t_start);
    st.work = work;
    out
}

/// [`project`] with the step's buffers `work`.
#[allow(clippy::too_many_arguments)]
fn project_with<K: RadialKernel, const AV: bool, const LV: bool>(
    sim: &mut Simulation,
    st: &mut IsphState,
    work: &mut Work,
    dt: f64,
    acc: &[[f64; 2]],
    visc: &[[f64; 2]],
    t_start: Instant,
) -> Result<()> {
    let k = K::default();
    let h = sim.prm.h;
    let eta2 = sim.prm.eta2;
    let n = sim.parts.len();
    let nf = sim.parts.n_fluid;
    let rho0 = sim.eos.rho0;
    let g = sim.gravity;
    let (pos, vel, mass) = (&sim.parts.position, &sim.parts.velocity, &sim.parts.mass);
    let nl = &sim.nl;
    let dom = &sim.domain;
    // 2. Prediction.
    // Walls and images: the part of u* beyond the gravity increment Δt g is mirrored (wall
    // particles: at rest), and Δt g is continued, so that a fluid at rest has ∇·u* = 0 and the
    // hydrostatic pressure comes from the Neumann condition alone (counting both would apply
    // the wall's support twice).
    let dg = [dt * g[0], dt * g[1]];
    let Work {
        images,
        chunks,
        unknowns,
        trips,
        matrix,
        us,
        ws,
        per,
        surface,
        inner,
        has_fluid,
        full,
        zero,
        idx,
        b,
        bq,
        guess,
        guess_q,
        q,
        p,
        unew,
        dr,
        grad,
        shifts,
        reached,
        todo,
    } = work;
    us.clear();
    us.resize(n, dg);
    ws.clear();
    ws.resize(nf, [0.0; 2]);
    for i in 0..nf {
        us[i] = [vel[i][0] + dt * acc[i][0], vel[i][1] + dt * acc[i][1]];
        ws[i] = [us[i][0] - dg[0], us[i][1] - dg[1]];
    }
    images.clear();
    if let Some(m) = &st.mirror {
        let nc = nf.div_ceil(CHUNK);
        // Grown, never shrunk: the buffers are kept between steps.
        chunks.resize_with(chunks.len().max(nc), Chunk::default);
        chunks[..nc].par_iter_mut().enumerate().for_each(|(c, ch)| {
            ch.images.clear();
            ch.counts.clear();
            for i in c * CHUNK..((c + 1) * CHUNK).min(nf) {
                m.images(i, pos, ws, nl, nf, &mut ch.buf, &mut ch.tmp);
                ch.counts.push(ch.buf.len());
                ch.images.extend(ch.buf.iter().map(|im| Image {
                    v: [im.v[0] + dg[0], im.v[1] + dg[1]],
                    ..*im
                }));
            }
        });
        images.start.push(0);
        for ch in &chunks[..nc] {
            for &k in &ch.counts {
                let last = images.start[images.start.len() - 1];
                images.start.push(last + k);
            }
            images.all.extend_from_slice(&ch.images);
        }
    }
    // Free surface (∇·r), divergence of u*, summation density, and per particle the correction
    // matrix L_i of the corrected gradient (step 4) and m_i = Σ_j c_ij x_ij of the corrected
    // Laplacian (step 3), all from one pass over the pairs at x^n.
    let ppe = Ppe {
        kernel: k,
        h,
        eta2,
        rho0,
        gravity: g,
        domain: dom,
        positions: pos,
        mass,
        list: nl,
        n_fluid: nf,
        images,
    };
    let form = ppe::source_divergence(st.spec.source);
    (0..nf)
        .into_par_iter()
        .map(|i| ppe.moments(i, us, form))
        .collect_into_vec(per);
    surface.clear();
    surface.extend(per.iter().map(|p| p.divr < st.spec.free_surface));
    // Under the extended condition every fluid particle is an unknown and the surface rows are
    // strictly diagonally dominant (their missing support is at P = 0): no group needs a pin.
    let extended = st.spec.surface == SurfaceCondition::Extended;
    // Every group of interior particles must reach a free-surface particle through the
    // neighbour graph, or its pressure is defined up to a constant (a singular matrix): a
    // splash or a drop with no particle flagged by ∇·r gets its lowest-∇·r particle pinned to
    // P = 0. (Wall rows extrapolate from the fluid, so fluid connectivity decides.)
    if !extended {
        st.stats.pinned += pin_unreached_groups(nl, nf, |i| per[i].divr, surface, reached, todo);
    }
    st.rho_sum.clear();
    st.rho_sum.extend(per.iter().map(|p| p.rho));
    // A complete support: not a surface particle and no surface particle among the fluid
    // neighbours (the summation density of the others is deficient by truncation).
    inner.clear();
    inner.extend((0..nf).map(|i| {
        !surface[i]
            && nl
                .of(i)
                .iter()
                .all(|&j| (j as usize) >= nf || !surface[j as usize])
    }));
    // The compressibility diagnostic (SPEC §4): the mean specific volume ρ0/ρ_sum of the
    // particles with a complete support against its value at the first step. That first value
    // (the lattice's kernel sum, ≠ ρ0 by the discretisation) is also the reference density ρ_ref
    // of the density terms, so that they keep the initial volume instead of creating a change
    // of their own (with ρ0 the volume correction lifted the still tank's surface by 0.5 %).
    let interior = state::mean_specific_volume(rho0, &st.rho_sum, inner);
    let total = state::fluid_volume(&mass[..nf], &st.rho_sum[..nf]);
    st.stats.record_volumes(interior, total);
    let rho_ref = rho0 / st.stats.v0.unwrap_or(1.0);
    // Unknowns: interior fluid particles (all fluid particles under the extended condition,
    // less those its active set has set to P = 0), then wall particles with a fluid neighbour.
    let fluid_unknown = |i: usize, zero: &[bool]| !surface[i] || (extended && !zero[i]);
    // A wall row needs a positive weight Σ_f W_wf (a fluid particle strictly inside its
    // support), or it is singular.
    let w0 = Kernel::<2>::value(&k, &[0.0; 2], 0.0, h);
    has_fluid.clear();
    has_fluid.extend((nf..n).map(|w| {
        let sw: f64 = nl
            .of(w)
            .iter()
            .filter(|&&j| (j as usize) < nf)
            .map(|&j| {
                let x = dom.separation(&pos[w], &pos[j as usize]);
                Pair::value(&k, h, j as usize, x).w_ij
            })
            .sum();
        sw > 1e-6 * w0
    }));
    let t_asm = Instant::now();
    // 3. Assembly, row by row in parallel: −Σ_j c_ij (P_i − P_j) = −s_i (diagonal > 0).
    let source = st.spec.source;
    let alpha = st.spec.density_relaxation;
    let laplacian = st.spec.laplacian;
    // The full-support diagonal of the extended surface rows (a lattice sum of a few dozen
    // points per surface particle).
    full.clear();
    if extended {
        full.extend((0..nf).map(|i| {
            if surface[i] {
                ppe.full_support_diagonal(mass[i] / rho0)
            } else {
                0.0
            }
        }));
    }
    // The active set of the extended condition: surface particles solved to P < 0 are set to
    // P = 0 and the system solved again (P ≥ 0 on the surface; a negative one comes from a
    // negative interior neighbour, a suction the scene clamps anyway).
    zero.clear();
    if extended {
        zero.resize(nf, false);
    }
    let mut passes = 0;
    // Assembly and solve times summed over the passes; `t_pass` starts the next pass's assembly.
    let (mut asm_seconds, mut solve_seconds, mut t_pass) = (0.0, 0.0, t_asm);
    let beta = st.spec.volume_correction;
    let mut m;
    let mut a: Option<SparseColMat<usize, f64>> = None;
    // Without the active set there is one pass: the volume correction's right side is solved
    // with the pressure's.
    let together = !extended && beta > 0.0;
    loop {
        idx.clear();
        idx.resize(n, usize::MAX);
        m = 0;
        for i in 0..nf {
            if fluid_unknown(i, zero) {
                idx[i] = m;
                m += 1;
            }
        }
        for w in nf..n {
            if has_fluid[w - nf] {
                idx[w] = m;
                m += 1;
            }
        }
        // Rows in chunks of CHUNK unknowns in parallel, each into its chunk's buffers, then
        // joined in the unknowns' order (the same triplets in the same order on any number of
        // threads).
        unknowns.clear();
        unknowns.extend((0..n).filter(|&i| idx[i] != usize::MAX));
        let nc = unknowns.len().div_ceil(CHUNK);
        // Grown, never shrunk: the buffers are kept between steps.
        chunks.resize_with(chunks.len().max(nc), Chunk::default);
        let (unknowns, idx, per, inner, surface, full) = (
            &unknowns[..],
            &idx[..],
            &per[..],
            &inner[..],
            &surface[..],
            &full[..],
        );
        chunks[..nc].par_iter_mut().enumerate().for_each(|(c, ch)| {
            ch.trips.clear();
            ch.b.clear();
            ch.bq.clear();
            for &i in &unknowns[c * CHUNK..((c + 1) * CHUNK).min(unknowns.len())] {
                let t = &mut ch.trips;
                let (rhs, err) = if i < nf {
                    let err = if inner[i] {
                        (rho_ref - per[i].rho) / rho_ref
                    } else {
                        0.0
                    };
                    let s = ppe::source_term(source, &per[i], dt, alpha, err, inner[i], rho_ref);
                    // The volume correction: L q = (ρ_i − ρ_ref)/ρ_ref on the complete supports.
                    let rhs = if surface[i] {
                        ppe.surface_row(i, idx[i], idx, &per[i], full[i], t)
                    } else {
                        ppe.fluid_row(i, idx[i], idx, &per[i], laplacian, s, None, t)
                    };
                    (rhs, err)
                } else {
                    (ppe.wall_row(i, idx[i], idx, t), 0.0)
                };
                ch.b.push(rhs);
                ch.bq.push(err);
            }
        });
        trips.clear();
        b.clear();
        bq.clear();
        for ch in &chunks[..nc] {
            trips.extend_from_slice(&ch.trips);
            b.extend_from_slice(&ch.b);
            bq.extend_from_slice(&ch.bq);
        }
        if let Some(old) = a.take() {
            matrix.recycle(old);
        }
        let am = a.insert(matrix.build(m, trips)?);
        let t_solve = Instant::now();
        asm_seconds += (t_solve - t_pass).as_secs_f64();
        of_unknowns(idx, &sim.parts.pressure, guess);
        guess_q.clear();
        if together {
            of_unknowns(idx, &st.q, guess_q);
        }
        // No unknowns (every particle pinned or on the surface): `solve` returns the empty
        // solutions of the zero right sides without a solve.
        solve(
            st,
            am,
            b,
            guess,
            idx,
            together.then_some((&bq[..], &guess_q[..])),
        )?;
        t_pass = Instant::now();
        solve_seconds += (t_pass - t_solve).as_secs_f64();
        if !extended {
            break;
        }
        let mut changed = false;
        let x = &st.solved.sol;
        for i in 0..nf {
            if surface[i] && !zero[i] && x[idx[i]] < 0.0 {
                zero[i] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        passes += 1;
        if passes >= st.active_set_limit {
            st.stats.active_set_unfinished += 1;
            break;
        }
        st.stats.active_set_passes += 1;
    }
    let a = a.ok_or(Error::Internal("the implicit step assembled no matrix"))?;
    q.clear();
    q.resize(n, 0.0);
    if beta > 0.0 && m > 0 {
        if !together {
            of_unknowns(idx, &st.q, guess_q);
            solve::solve_second(st, &a, bq, guess_q, idx)?;
        }
        let xq = &st.solved.sol_q;
        for i in 0..n {
            if idx[i] != usize::MAX {
                q[i] = xq[idx[i]];
            }
        }
    }
    matrix.recycle(a);
    let t_rest = Instant::now();
    p.clear();
    p.resize(n, 0.0);
    let clamp = sim.eos.clamp;
    let x = &st.solved.sol;
    for i in 0..n {
        if idx[i] != usize::MAX {
            p[i] = if clamp { x[idx[i]].max(0.0) } else { x[idx[i]] };
        }
    }
    // 4. Correction u = u* − Δt ∇P/ρ0 with the kernel-gradient-corrected difference form
    //    ∇P_i = L_i Σ_j V_j (P_j − P_i) ∇W_ij, L_i = (Σ_j V_j (x_j − x_i) ⊗ ∇W_ij)⁻¹ (Bonet &
    //    Lok 1999), exact for a linear pressure even where the support is truncated (down to
    //    the regularisation below). (The
    //    symmetric form, exact only with a full support, gives a free-surface particle with
    //    P = 0 half the hydrostatic gradient: the surface row fell at ≈ g/2, merged with the
    //    row below, the free surface vanished from the ∇·r test and the matrix turned singular.)
    //    The volume correction's displacement δr_i = β ∇q_i/ρ0 uses the same corrected
    //    gradient (images carry q_j: ∂q/∂n = 0 at the walls).
    (0..nf)
        .into_par_iter()
        .map(|i| {
            let (g2, q2) = ppe.corrected_gradients(i, &per[i].l, p, q);
            let u = ppe.velocity(&us[i], &g2, dt);
            if beta > 0.0 {
                (u, [beta * q2[0] / rho0, beta * q2[1] / rho0])
            } else {
                (u, [0.0; 2])
            }
        })
        .unzip_into_vecs(unew, dr);
    st.stats.free_surface = surface.iter().filter(|s| **s).count();
    std::mem::swap(&mut st.surface, surface);
    // 5. Move. The viscous terms' work over the step, at the step's mean velocity, goes to the
    //    dissipated energy (as in the explicit kick): −Σ m_i ½(u^n + u^{n+1})·(a_i − g) Δt, with
    //    a_i the prediction's acceleration before the wall forces.
    if AV || LV {
        sim.dissipated -= state::viscous_work(
            &sim.parts.mass[..nf],
            &sim.parts.velocity[..nf],
            &unew[..nf],
            &visc[..nf],
            g,
            dt,
        );
    }
    for i in 0..nf {
        let (u0, u1) = (sim.parts.velocity[i], unew[i]);
        let x = &mut sim.parts.position[i];
        x[0] += 0.5 * dt * (u0[0] + u1[0]) + dr[i][0];
        x[1] += 0.5 * dt * (u0[1] + u1[1]) + dr[i][1];
        sim.parts.velocity[i] = u1;
    }
    std::mem::swap(&mut st.q, q);
    if st.spec.shifting == Shifting::Fickian {
        shift::<K>(sim, st, dt, inner, chunks, grad, shifts);
    }
    std::mem::swap(&mut sim.parts.pressure, p);
    for d in sim.parts.density.iter_mut() {
        *d = rho0;
    }
    sim.boundary.post_drift(&mut sim.parts, &mut sim.crossed);
    // The projection makes no force on a free-surface particle (P = 0) meeting a wall: a
    // particle found behind a wall is reflected back (as the geometric model does) and counted
    // as a penetration.
    if sim.params.walls != BoundaryModel::None {
        let before = sim.crossed.iter().filter(|c| **c).count();
        sim.put_back_crossed();
        st.stats.reflected += (sim.crossed.iter().filter(|c| **c).count() - before) as u64;
    }
    // The volume correction's solve (after the last pass) counts as solve time.
    st.stats.assembly_seconds += asm_seconds;
    st.stats.solve_seconds += solve_seconds + (t_rest - t_pass).as_secs_f64();
    st.stats.other_seconds += (t_asm - t_start).as_secs_f64() + t_rest.elapsed().as_secs_f64();
    sim.rates_valid = false;
    Ok(())
}

/// Fickian particle shifting after the move (Lind et al. 2012): δr_i = −D ∇C_i with the
/// particle concentration gradient ∇C_i = Σ_j V_j (1 + R (W_ij/W(dx))⁴) ∇_iW_ij over the fluid,
/// the wall particles and the mirror images (R = 0.2: Lind's anti-pairing term), and
/// D = A h |u_i| Δt (Skillen et al. 2013). Particles on or next to the free surface (flagged, or
/// with a flagged neighbour) are shifted only along the surface: the component of ∇C_i along the
/// surface normal N_i (the kernel-weighted mean of the neighbours' ∇C, normalised) is removed,
/// else the truncated support pushes them outwards and the fluid swells. A shift is capped at
/// 0.1 h (counted). Velocities are not re-interpolated to the shifted position.
fn shift<K: RadialKernel>(
    sim: &mut Simulation,
    st: &mut IsphState,
    dt: f64,
    inner: &[bool],
    chunks: &mut Vec<Chunk>,
    grad: &mut Vec<[f64; 2]>,
    shifts: &mut Vec<([f64; 2], bool)>,
) {
    const R: f64 = 0.2;
    const CAP: f64 = 0.1;
    let k = K::default();
    let h = sim.prm.h;
    let nf = sim.parts.n_fluid;
    let rho0 = sim.eos.rho0;
    let coef = st.spec.shifting_coefficient;
    let dx = sim.params.dx;
    let wdx = Kernel::<2>::value(&k, &[dx, 0.0], dx, h);
    let (pos, vel, mass) = (&sim.parts.position, &sim.parts.velocity, &sim.parts.mass);
    let nl = &sim.nl;
    let dom = &sim.domain;
    let mirror = &st.mirror;
    // In chunks of CHUNK particles, each with its chunk's image buffers.
    grad.clear();
    grad.resize(nf, [0.0; 2]);
    let nc = nf.div_ceil(CHUNK);
    chunks.resize_with(chunks.len().max(nc), Chunk::default);
    grad.par_chunks_mut(CHUNK)
        .zip(chunks[..nc].par_iter_mut())
        .enumerate()
        .for_each(|(c, (out, ch))| {
            for (o, i) in out.iter_mut().zip(c * CHUNK..) {
                let (buf, tmp) = (&mut ch.buf, &mut ch.tmp);
                let mut g = [0.0; 2];
                let mut add = |x: [f64; 2], vj: f64| {
                    let p = Pair::full(&k, h, 0, x);
                    let d = terms::concentration_gradient(vj, R, wdx, &p);
                    g[0] += d[0];
                    g[1] += d[1];
                };
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j != i {
                        add(dom.separation(&pos[i], &pos[j]), mass[j] / rho0);
                    }
                }
                if let Some(m) = mirror {
                    m.images(i, pos, vel, nl, nf, buf, tmp);
                    for im in buf.iter() {
                        add(
                            [pos[i][0] - im.x[0], pos[i][1] - im.x[1]],
                            mass[im.j] / rho0,
                        );
                    }
                }
                *o = g;
            }
        });
    let grad = &grad[..];
    (0..nf)
        .into_par_iter()
        .map(|i| {
            let mut g = grad[i];
            // On or next to the free surface: no complete support.
            if !inner[i] {
                let mut nn = [0.0; 2];
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j < nf {
                        let x = dom.separation(&pos[i], &pos[j]);
                        let w = Kernel::<2>::value(&k, &x, dot(&x, &x).sqrt(), h);
                        nn[0] += w * grad[j][0];
                        nn[1] += w * grad[j][1];
                    }
                }
                let l = dot(&nn, &nn).sqrt();
                if l > 0.0 {
                    let gn = dot(&g, &nn) / (l * l);
                    g = [g[0] - gn * nn[0], g[1] - gn * nn[1]];
                }
            }
            let d = coef * h * dot(&vel[i], &vel[i]).sqrt() * dt;
            let mut dr = [-d * g[0], -d * g[1]];
            let len = dot(&dr, &dr).sqrt();
            let capped = len > CAP * h;
            if capped {
                dr = [dr[0] * CAP * h / len, dr[1] * CAP * h / len];
            }
            (dr, capped)
        })
        .collect_into_vec(shifts);
    let mut worst: f64 = 0.0;
    for (i, &(dr, capped)) in shifts.iter().enumerate() {
        let x = &mut sim.parts.position[i];
        x[0] += dr[0];
        x[1] += dr[1];
        worst = worst.max(dot(&dr, &dr).sqrt() / h);
        st.stats.shift_capped += capped as u64;
    }
    st.stats.max_shift = st.stats.max_shift.max(worst);
}

/// Every group of fluid particles that no free-surface particle reaches through the fluid
/// neighbour graph (`nl` restricted to the fluid, indices below `nf`: walls do not connect) gets
/// its particle of lowest `divr` flagged as surface (P = 0), ties to the lower index; the number
/// pinned. Without it the pressure of such a group is defined up to a constant.
fn pin_unreached_groups(
    nl: &crate::neighbours::NeighbourList,
    nf: usize,
    divr: impl Fn(usize) -> f64,
    surface: &mut [bool],
    reached: &mut Vec<bool>,
    todo: &mut Vec<usize>,
) -> u64 {
    reached.clear();
    reached.extend_from_slice(surface);
    todo.clear();
    todo.extend((0..nf).filter(|&i| surface[i]));
    flood_fluid(nl, nf, reached, todo, |_| {});
    // Every particle left unreached seeds a group; groups are found in index order, so the
    // search for the next seed resumes after the last one.
    let (mut pinned, mut next) = (0, 0);
    while let Some(seed) = (next..nf).find(|&i| !reached[i]) {
        next = seed + 1;
        reached[seed] = true;
        // The group's particle of lowest ∇·r, ties to the lower index.
        let mut pin = seed;
        todo.push(seed);
        flood_fluid(nl, nf, reached, todo, |j| {
            if divr(j).total_cmp(&divr(pin)).then(j.cmp(&pin)).is_lt() {
                pin = j;
            }
        });
        surface[pin] = true;
        pinned += 1;
    }
    pinned
}

/// Marks every fluid particle (index below `nf`) reachable through `nl` from those in `todo` as
/// `reached`, calling `visit` on each newly reached one; `todo` is left empty.
fn flood_fluid(
    nl: &crate::neighbours::NeighbourList,
    nf: usize,
    reached: &mut [bool],
    todo: &mut Vec<usize>,
    mut visit: impl FnMut(usize),
) {
    while let Some(i) = todo.pop() {
        for &j in nl.of(i) {
            let j = j as usize;
            if j < nf && !reached[j] {
                reached[j] = true;
                visit(j);
                todo.push(j);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::scene::Scene;

    /// The solves' initial guesses are the values of the particles that are unknowns, in
    /// unknown order, 0 beyond the values given (a particle new since the last step). A guess
    /// only sets where an iterative solve starts, so no solve's result shows a wrong one
    /// (a mutant that took the other particles survived the solver tests).
    #[test]
    fn the_initial_guesses_are_the_unknowns_values() {
        let m = usize::MAX;
        let mut out = vec![9.0; 7];
        of_unknowns(&[m, 0, m, 1, 2], &[1.0, 2.0, 3.0, 4.0], &mut out);
        println!("guesses {out:?}");
        assert_eq!(out, [2.0, 4.0, 0.0]);
    }

    /// The implicit prediction's laminar term on the Taylor–Green field u = (−cos kx sin ky,
    /// sin kx cos ky), k = 2π: ν∇²u = −2k²ν u, each component. The SPH Laplacian of a Fourier
    /// mode is the exact one times the kernel's smoothing factor, 1 − μ₂(kh)²/(2d) + O((kh)⁴)
    /// for the mode's |k|² = 2k² (μ₂ = 5/9 for the 2D Wendland C2, h = 2dx = 0.05: 0.973), so
    /// the fitted amplitude of each component must be within [0.9, 1.0] of −2k²ν (the
    /// deficit 2.7 %, allowed up to 10 % for the lattice sum's own error); so the x and the y
    /// components are both checked.
    #[test]
    fn the_prediction_has_the_laminar_term_of_each_component() {
        use crate::kernel::WendlandC2;
        let sets: Vec<String> = ["integrator.scheme=\"isph\""]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let (scene, _) = Scene::load("taylor-green", &sets).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        let radius = Kernel::<2>::support_radius(&WendlandC2, s.prm.h);
        s.nl = crate::neighbours::find_neighbours(&s.domain, radius, &s.parts.position).unwrap();
        let n = s.parts.n_fluid;
        let (mut acc, mut visc) = (Vec::new(), Vec::new());
        predict::<WendlandC2, false, true>(&s, &mut acc, &mut visc);
        let k = 2.0 * std::f64::consts::PI;
        let exact = -2.0 * k * k * s.prm.nu;
        let fit = |a: usize| {
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..n {
                num += visc[i][a] * s.parts.velocity[i][a];
                den += s.parts.velocity[i][a] * s.parts.velocity[i][a];
            }
            num / den / exact
        };
        let (fx, fy) = (fit(0), fit(1));
        println!(
            "laminar term / (−2k²ν u): x {fx:.5}, y {fy:.5} (ν = {}, smoothing factor predicted 0.973)",
            s.prm.nu
        );
        assert!((0.9..=1.0).contains(&fx), "x: {fx}");
        assert!((0.9..=1.0).contains(&fy), "y: {fy}");
    }

    /// The dam break at dx = 0.02 in implicit mode with the extended surface condition and
    /// ghost walls: the active set engages within its first 100 steps.
    fn extended_dam_break() -> Simulation {
        crate::sim::state::scene_sim(
            "dam-break",
            &[
                "integrator.scheme=\"isph\"",
                "integrator.isph.surface=\"extended\"",
                "boundary.model=\"ghost\"",
                "boundary.lennard-jones=",
                "particles.dx=0.02",
            ],
        )
    }

    /// The extended surface condition's active set (surface unknowns solved to P < 0 set to
    /// P = 0 and the system solved again) on the dam break: it engages (the collapsing
    /// column's surface rows go negative at some steps) and each step's set settles within
    /// its limit of passes, i.e. a step re-solves only while the set changes.
    #[test]
    fn the_active_set_re_solves_only_while_it_changes() {
        let mut s = extended_dam_break();
        let wall = std::time::Instant::now();
        for _ in 0..400 {
            s.step(1.0).unwrap();
        }
        let wall = wall.elapsed().as_secs_f64();
        let st = s.isph.as_ref().unwrap();
        println!(
            "400 steps: {} solves, {} active-set passes, {} unfinished",
            st.stats.solves, st.stats.active_set_passes, st.stats.active_set_unfinished
        );
        assert!(
            st.stats.active_set_passes > 0,
            "the active set never engaged"
        );
        assert_eq!(st.stats.active_set_unfinished, 0);
        // The phase times `verisph run` reports, summed over the passes: each is a sum of
        // elapsed times, so positive. (Shard 9/10 of src/implicit missed `asm += …` → `-=` in
        // the pass loop, and `+=` → `-=` and `+` → `-` where the step adds them to the
        // totals: nothing read the figures.)
        let phases = st.stats.assembly_seconds + st.stats.solve_seconds + st.stats.other_seconds;
        println!(
            "assembly {:.3} s, solve {:.3} s, other {:.3} s: {phases:.3} s of the steps' {wall:.3} s",
            st.stats.assembly_seconds, st.stats.solve_seconds, st.stats.other_seconds
        );
        assert!(st.stats.assembly_seconds > 0.0 && st.stats.solve_seconds > 0.0);
        assert!(st.stats.other_seconds > 0.0);
        // Every interval lies inside a step (from the prediction to the end of the
        // projection), so together they cannot exceed the steps' own wall time.
        assert!(phases <= wall, "{phases} s of {wall} s");
        // The limit of passes: with one solve a step, a step whose set changes is counted
        // unfinished and re-solves nothing. (Sample 5/7 of src/implicit missed `passes += 1` →
        // `*= 1`: no step of the dam break reaches the default limit of 16.)
        let mut s = extended_dam_break();
        s.isph.as_mut().unwrap().active_set_limit = 1;
        let mut steps = 0;
        while steps < 400 && s.isph.as_ref().unwrap().stats.active_set_unfinished == 0 {
            s.step(1.0).unwrap();
            steps += 1;
        }
        let st = s.isph.as_ref().unwrap();
        println!(
            "limit 1: first unfinished step {steps}, {} active-set passes",
            st.stats.active_set_passes
        );
        assert_eq!(st.stats.active_set_unfinished, 1);
        assert_eq!(st.stats.active_set_passes, 0);
    }

    /// With the extended surface condition the volume correction is solved once a step, after
    /// the active set has settled (with the last pass's matrix), not at every pass: a step
    /// makes at most passes + 2 solves (the pressure at each pass, then the correction, when
    /// its side is not zero), and a step with passes does solve its correction. (Sample 5/7 of
    /// src/implicit missed `!extended && β > 0` → `||`, which solves the correction at every
    /// pass: the same answer at a higher cost.)
    #[test]
    fn the_volume_correction_is_solved_once_after_the_active_set() {
        let mut s = extended_dam_break();
        assert!(s.isph.as_ref().unwrap().spec.volume_correction > 0.0);
        let (mut most, mut with_passes) = (0, 0);
        for k in 0..100 {
            let before = s.isph.as_ref().unwrap().stats.clone();
            s.step(1.0).unwrap();
            let st = &s.isph.as_ref().unwrap().stats;
            let (solves, passes) = (
                st.solves - before.solves,
                st.active_set_passes - before.active_set_passes,
            );
            assert!(
                solves <= passes + 2,
                "step {k}: {solves} solves, {passes} passes"
            );
            most = most.max(solves);
            if passes > 0 && solves == passes + 2 {
                with_passes += 1;
            }
        }
        println!("100 steps: at most {most} solves a step; {with_passes} steps with passes solved their correction");
        assert!(with_passes > 0);
    }

    /// The implicit mode's prediction with free-slip dynamic walls: fluid moving as a whole
    /// along the walls gets gravity only (no viscous drag from the wall particles), while the
    /// default no-slip walls drag it backwards.
    #[test]
    fn the_prediction_skips_free_slip_wall_particles_in_the_viscous_terms() {
        let predicted = |extra: &[&str]| {
            let mut sets: Vec<String> = ["particles.dx=0.025", "integrator.scheme=\"isph\""]
                .iter()
                .map(|s| s.to_string())
                .collect();
            sets.extend(extra.iter().map(|s| s.to_string()));
            let (scene, _) = Scene::load("hydrostatic-tank", &sets).unwrap();
            let mut s = Simulation::new(scene).unwrap();
            for v in s.parts.velocity[..s.parts.n_fluid].iter_mut() {
                *v = [0.5, 0.0];
            }
            let radius = Kernel::<2>::support_radius(&CubicSpline, s.prm.h);
            s.nl =
                crate::neighbours::find_neighbours(&s.domain, radius, &s.parts.position).unwrap();
            let n = s.parts.n_fluid;
            let (mut acc, mut visc) = (Vec::new(), Vec::new());
            predict::<CubicSpline, true, false>(&s, &mut acc, &mut visc);
            let g = s.gravity;
            visc[..n]
                .iter()
                .map(|a| [a[0] - g[0], a[1] - g[1]])
                .collect::<Vec<_>>()
        };
        let no_slip = predicted(&[]);
        let free = predicted(&["boundary.dynamic.velocity=\"free-slip\""]);
        let drag: f64 = no_slip.iter().map(|a| a[0]).sum();
        let worst = free
            .iter()
            .map(|a| a[0].abs().max(a[1].abs()))
            .fold(0.0, f64::max);
        println!("implicit prediction, Σ viscous a_x: no-slip {drag:.4e} m/s², free-slip max |a| {worst:e}");
        assert!(drag < -1.0, "{drag:e}");
        assert_eq!(worst, 0.0);
    }

    /// Shifting at a free surface keeps only the tangential part of the shift (Lind et al.
    /// 2012): the concentration gradient's component along the surface normal, estimated from
    /// the neighbours' gradients, is removed. On a periodic strip of lattice whose two surfaces
    /// run at 45° (lattice rows i − j = const), each surface particle's neighbourhood is
    /// symmetric under the reflection across its normal, so its gradient is along the normal and
    /// its projected shift vanishes to round-off; unprojected (every particle flagged inner) the
    /// same particles are shifted along the normal. The 45° matters: with a horizontal surface
    /// a normal estimate reflected in one component is still the normal. (Shard 8/10 of
    /// src/implicit missed n_y += w ∇C_y → −=.)
    #[test]
    fn shifting_at_a_slanted_free_surface_is_tangential() {
        let sets = ["integrator.scheme=\"isph\"".to_string()];
        let (scene, _) = Scene::load("taylor-green", &sets).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        let dx = s.params.dx;
        let n = (1.0 / dx).round() as i64;
        let (m, rho0) = (s.parts.mass[0], s.eos.rho0);
        let mut parts = crate::particles::Particles::<2>::default();
        let mut row = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let band = (i - j).rem_euclid(n);
                if band < n / 2 {
                    let x = [(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx];
                    parts.push(crate::particles::Kind::Fluid, x, [1.0, 0.0], rho0, m);
                    row.push(band);
                }
            }
        }
        s.parts = parts;
        assert_eq!(
            s.scene.particles.kernel,
            crate::kernel::KernelName::WendlandC2
        );
        let radius = Kernel::<2>::support_radius(&crate::kernel::WendlandC2, s.prm.h);
        s.nl = crate::neighbours::find_neighbours(&s.domain, radius, &s.parts.position).unwrap();
        let mut st = s.isph.take().unwrap();
        let start = s.parts.position.clone();
        // Inner: more than a support radius (in rows, each dx/√2 apart) from both surfaces.
        let rows_in = (radius / (dx / 2f64.sqrt())).ceil() as i64;
        let inner: Vec<bool> = row
            .iter()
            .map(|&b| b >= rows_in && b < n / 2 - rows_in)
            .collect();
        assert!(inner.iter().any(|&x| x) && inner.iter().any(|&x| !x));
        let moved = |s: &mut Simulation, st: &mut IsphState, inner: &[bool], dt: f64| {
            s.parts.position.clone_from(&start);
            let (mut chunks, mut grad, mut shifts) = (Vec::new(), Vec::new(), Vec::new());
            shift::<crate::kernel::WendlandC2>(
                s,
                st,
                dt,
                inner,
                &mut chunks,
                &mut grad,
                &mut shifts,
            );
            let d: Vec<[f64; 2]> = s
                .parts
                .position
                .iter()
                .zip(&start)
                .map(|(a, b)| [a[0] - b[0], a[1] - b[1]])
                .collect();
            d
        };
        let all_inner = vec![true; row.len()];
        let free = moved(&mut s, &mut st, &all_inner, 1e-3);
        let kept = moved(&mut s, &mut st, &inner, 1e-3);
        let surface: Vec<usize> = (0..row.len())
            .filter(|&i| row[i] == 0 || row[i] == n / 2 - 1)
            .collect();
        let len = |d: [f64; 2]| d[0].hypot(d[1]);
        let unprojected = surface
            .iter()
            .map(|&i| len(free[i]))
            .fold(f64::INFINITY, f64::min);
        let projected = surface.iter().map(|&i| len(kept[i])).fold(0.0, f64::max);
        let normal = [0.5f64.sqrt(), -(0.5f64.sqrt())];
        let along = surface
            .iter()
            .map(|&i| (free[i][0] * normal[0] + free[i][1] * normal[1]).abs() / len(free[i]))
            .fold(f64::INFINITY, f64::min);
        println!(
            "{} surface particles: unprojected shift ≥ {unprojected:.3e} m (|cos| to the normal ≥ {along:.12}), projected ≤ {projected:.3e} m",
            surface.len()
        );
        assert!(
            unprojected > 0.0 && along > 1.0 - 1e-9,
            "the gradient is along the normal"
        );
        assert!(
            projected <= 1e-9 * unprojected,
            "{projected:e} of {unprojected:e}"
        );
        // With Δt 10⁴ times longer the unprojected surface shifts (≥ 10⁴ × the figure above)
        // exceed the cap 0.1 h: each is cut to 0.1 h exactly, along the same direction, and
        // counted. (Shard 9/10 of src/implicit missed CAP · h → CAP + h: no case's shift
        // reaches the cap.)
        st.stats.shift_capped = 0;
        st.stats.max_shift = 0.0;
        let long = moved(&mut s, &mut st, &all_inner, 10.0);
        let h = s.prm.h;
        let capped: Vec<usize> = surface
            .iter()
            .copied()
            .filter(|&i| len(free[i]) * 1e4 > 0.1 * h)
            .collect();
        let worst = capped
            .iter()
            .map(|&i| (len(long[i]) / (0.1 * h) - 1.0).abs())
            .fold(0.0, f64::max);
        println!(
            "Δt = 10 s: {} surface shifts over the cap, each |δr|/(0.1 h) − 1 within {worst:.1e}; {} capped in all, max shift {} h",
            capped.len(),
            st.stats.shift_capped,
            st.stats.max_shift
        );
        assert_eq!(capped.len(), surface.len());
        assert!(worst < 1e-12, "{worst:e}");
        for &i in &capped {
            let c =
                (long[i][0] * free[i][0] + long[i][1] * free[i][1]) / len(long[i]) / len(free[i]);
            assert!(c > 1.0 - 1e-12, "particle {i} turned: cos {c}");
        }
        assert!(st.stats.shift_capped >= capped.len() as u64);
        assert!((st.stats.max_shift - 0.1).abs() < 1e-12);
    }

    /// Shifting counts the mirror images in the concentration gradient (Lind et al. 2012 sum
    /// over the wall's contribution too). In the hydrostatic tank with ghost walls the fluid
    /// is a cell-centred lattice whose images across the floor and the side walls continue it,
    /// so below the top's support every particle's support is a complete, symmetric lattice
    /// and its gradient cancels pair by pair: the shift is round-off (bound 1e-12 h; measured
    /// 0). Without the images the particles within R/2 of a wall are pushed off it, by at
    /// least 3.9e-2 h at Δt = 1 ms and |u| = 1 m/s, as the top's layer is. (Sample 5/7 of src/implicit missed
    /// x_i − x_image → x_i + x_image here: the slanted-surface test has no walls.)
    #[test]
    fn shifting_next_to_mirror_walls_counts_the_images() {
        let mut s = crate::sim::state::scene_sim(
            "hydrostatic-tank",
            &[
                "integrator.scheme=\"isph\"",
                "boundary.model=\"ghost\"",
                "particles.dx=0.025",
            ],
        );
        let nf = s.parts.n_fluid;
        for v in s.parts.velocity[..nf].iter_mut() {
            *v = [1.0, 0.0];
        }
        let radius = Kernel::<2>::support_radius(&CubicSpline, s.prm.h);
        s.nl = crate::neighbours::find_neighbours(&s.domain, radius, &s.parts.position).unwrap();
        let mut st = s.isph.take().unwrap();
        assert!(st.mirror.is_some(), "ghost walls make images");
        let start = s.parts.position.clone();
        let inner = vec![true; nf];
        let h = s.prm.h;
        let moved = |s: &mut Simulation, st: &mut IsphState| {
            s.parts.position.clone_from(&start);
            let (mut chunks, mut grad, mut shifts) = (Vec::new(), Vec::new(), Vec::new());
            shift::<CubicSpline>(s, st, 1e-3, &inner, &mut chunks, &mut grad, &mut shifts);
            (0..nf)
                .map(|i| {
                    let (a, b) = (s.parts.position[i], start[i]);
                    (a[0] - b[0]).hypot(a[1] - b[1]) / h
                })
                .collect::<Vec<f64>>()
        };
        let with = moved(&mut s, &mut st);
        st.mirror = None;
        let without = moved(&mut s, &mut st);
        // The fluid's top is at y = 0.5 m; its support is the layer within R of it.
        let below = |i: usize| start[i][1] < 0.5 - radius;
        // Within R/2 of a wall: the particle's own image is within its support.
        let near_wall = |i: usize| {
            let [x, y] = start[i];
            let r = 0.5 * radius;
            below(i) && (y < r || x < r || x > 0.5 - r)
        };
        let worst = (0..nf)
            .filter(|&i| below(i))
            .map(|i| with[i])
            .fold(0.0, f64::max);
        let top = (0..nf)
            .filter(|&i| !below(i))
            .map(|i| with[i])
            .fold(0.0, f64::max);
        let bare = (0..nf)
            .filter(|&i| near_wall(i))
            .map(|i| without[i])
            .fold(f64::INFINITY, f64::min);
        println!(
            "shift / h: below the top's support ≤ {worst:.2e} with the images; next to the walls ≥ {bare:.2e} without them; at the top up to {top:.2e}"
        );
        assert!(top > 1e-6, "the shift is active at the top: {top:e}");
        assert!(bare > 1e-6, "a wall's missing rows push: {bare:e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// Groups of fluid particles that no surface particle reaches get one pin each, at their
    /// lowest ∇·r, and a wall particle does not connect two groups. On a line at spacing 0.1:
    /// fluid 0–2 (0 on the surface), fluid 3–4 (∇·r 1.9 and 1.7), fluid 5 alone far away, and
    /// wall particle 6 (index n_fluid, the first wall) between 2 and 3, within the radius of
    /// both. So 4 and 5 are pinned. (Shard 8/10 of src/implicit missed `j < nf` → `j <= nf`: in
    /// the scenes the first wall particle is a corner of the outer layer, never a fluid
    /// neighbour.)
    #[test]
    fn each_unreached_group_is_pinned_once_and_walls_do_not_connect() {
        use crate::neighbours::{find_neighbours, Domain};
        let pos: Vec<[f64; 2]> = [0.0, 0.1, 0.2, 0.5, 0.6, 2.0, 0.35]
            .iter()
            .map(|&x| [x, 0.0])
            .collect();
        let nf = 6;
        let domain = Domain::bounded([-1.0, -1.0], [3.0, 1.0]);
        let nl = find_neighbours(&domain, 0.16, &pos).unwrap();
        assert!(
            nl.of(2).contains(&6) && nl.of(3).contains(&6),
            "the wall neighbours both"
        );
        let divr = [3.0, 2.0, 2.0, 1.9, 1.7, 1.95];
        let mut surface = vec![true, false, false, false, false, false];
        let (mut reached, mut todo) = (Vec::new(), Vec::new());
        let pinned =
            pin_unreached_groups(&nl, nf, |i| divr[i], &mut surface, &mut reached, &mut todo);
        println!("pinned {pinned}: surface {surface:?}");
        assert_eq!(pinned, 2);
        assert_eq!(surface, [true, false, false, false, true, true]);
    }

    /// The periodic Taylor–Green box has no free surface, so its whole fluid is one group that no
    /// surface particle reaches: each projection pins one particle (P = 0 there; the pressure is
    /// otherwise defined up to a constant), and the run's statistics count it.
    #[test]
    fn a_periodic_box_pins_one_particle_per_projection() {
        let mut s = crate::sim::state::scene_sim("taylor-green", &["integrator.scheme=\"isph\""]);
        for _ in 0..3 {
            s.step(1.0).unwrap();
        }
        let st = s.isph.as_ref().unwrap();
        println!(
            "3 steps: {} solves, {} pinned",
            st.stats.solves, st.stats.pinned
        );
        assert_eq!(st.stats.pinned, 3);
    }
}
