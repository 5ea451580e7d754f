//! The state a scheme steps: particles, walls, the typed parameters of the scene, the rate
//! evaluation chosen at load, the stability guard; and the [`Scheme`] trait.
//!
//! The rate evaluation (neighbours → density → pressure → pair loop → gravity → walls → XSPH)
//! is chosen once at set-up as a monomorphised function for the scene's kernel, pressure form
//! and enabled terms ([`select_rates`]); the step loop calls it through one function pointer.

use crate::boundary::Boundary;
use crate::diagnostics::{self, Row};
use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::kernel::{Kernel, RadialKernel};
use crate::neighbours::{find_neighbours, Domain, NeighbourList};
use crate::particles::Particles;
use crate::physics::rates::{
    continuity_rate, pair_rates, pair_rates_gradh, solve_h, summation_density, xsph, Rates,
};
use crate::physics::{
    PairParams, PressureForm, PressureFormName, Printed242, PrintedD2, Symmetric, Tait,
};
use crate::scene::{BoundaryModel, DensityMode, Scene};
use std::time::Instant;

type RatesFn = fn(&mut Simulation) -> Result<()>;
/// dρ/dt at the given positions (None: the current ones) and the current velocities.
type ContinuityFn = fn(&mut Simulation, Option<&[[f64; 2]]>);

/// Which criterion set the time step.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Limiter {
    Fixed,
    Cfl,
    Force,
    Viscous,
    Output,
}

impl Limiter {
    pub fn as_str(self) -> &'static str {
        match self {
            Limiter::Fixed => "fixed",
            Limiter::Cfl => "cfl",
            Limiter::Force => "force",
            Limiter::Viscous => "viscous",
            Limiter::Output => "output",
        }
    }
}

pub use crate::error::Instability;

/// A simulation in progress.
pub struct Simulation {
    pub scene: Scene,
    pub parts: Particles<2>,
    /// The neighbour-search domain (the tank plus room for walls and the guard).
    pub domain: Domain<2>,
    /// The region the fluid must stay in (the tank), or the free-flow box.
    pub tank: ([f64; 2], [f64; 2]),
    pub eos: Tait,
    pub prm: PairParams,
    pub gravity: [f64; 2],
    /// The scene as typed parameters of the step (read at step time instead of the scene).
    pub params: StepParams,
    pub t: f64,
    pub step: u64,
    pub rates: Rates<2>,
    pub xsph: Vec<[f64; 2]>,
    pub dissipated: f64,
    pub nl: NeighbourList,
    pub boundary: Box<dyn Boundary>,
    pub(crate) rates_fn: RatesFn,
    pub(crate) continuity_fn: ContinuityFn,
    /// The renormalised density gradient of δ-SPH (Antuono et al. 2010), when that diffusion
    /// model is on (kept between steps: no allocation in the step loop).
    pub(crate) rho_grad: Vec<[f64; 2]>,
    pub(crate) rates_valid: bool,
    pub(crate) half: Vec<[f64; 2]>,
    pub(crate) dt_first: Option<f64>,
    /// Ratio of the step taken to the adaptive CFL limit, for the instability report.
    pub(crate) last_cfl_ratio: f64,
    pub(crate) scratch: Vec<f64>,
    /// Per-particle smoothing lengths and grad-h factors Ω (variable h only).
    pub hs: Vec<f64>,
    pub omega: Vec<f64>,
    pub warnings: Vec<String>,
    /// The catenary well, when the walls are one: its crossing is a penetration.
    pub catenary: Option<crate::geometry::catenary::Catenary>,
    /// Fluid particles that have crossed a wall at least once (counting mode of the guard).
    pub crossed: Vec<bool>,
    /// The implicit mode's state (`integrator.scheme = "isph"`).
    pub isph: Option<crate::implicit::state::IsphState>,
    /// The scheme chosen at load (taken out while it steps this state).
    pub(crate) scheme: Option<Box<dyn Scheme>>,
    /// Wall time per phase of the step loop ([`super::phases`]).
    pub phases: super::phases::PhaseTimes,
    /// Where the explicit solver's Verlet list `nl` was built ([`super::verlet`]).
    pub verlet: super::verlet::VerletState,
    /// The kick's per-chunk viscous work (scratch).
    pub(crate) kick_work: Vec<f64>,
    /// The cell sort's kept buffers ([`super::reorder`]).
    pub(crate) sort: SortScratch,
    /// What has left through an open top (`domain.open_top`).
    pub outflow: Outflow,
    /// The two-step state of the Verlet scheme ([`crate::integrate::Verlet`]).
    pub two_step: TwoStep,
    /// Momentum and continuity in one pass over the pairs, for the schemes that take both at
    /// one state (Verlet), when the scene's terms have a fused loop ([`select_fused`]).
    pub(crate) fused_fn: Option<RatesFn>,
    /// The chunk buffers of the half-pair evaluation ([`crate::physics::half`]).
    pub half_pairs: crate::physics::half::HalfScratch,
}

/// What has left through the open top.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Outflow {
    /// The removal height (the tank's top), when the top is open.
    pub top: Option<f64>,
    /// Particles removed, and their mass and energy at removal.
    pub count: u64,
    pub mass: f64,
    pub energy: f64,
    /// The initial index of every particle still in the run (open top only), and of every
    /// removed one, in the order of removal: a resumed run removes the same ones first.
    pub origin: Vec<u32>,
    pub removed: Vec<u32>,
}

impl Outflow {
    pub fn new(top: Option<f64>, n: usize) -> Self {
        Outflow {
            top,
            origin: if top.is_some() {
                (0..n as u32).collect()
            } else {
                Vec::new()
            },
            ..Default::default()
        }
    }
}

/// The indices in 0..n where `bad` holds: a parallel `any` first, the list (in order) only
/// when there is one to report.
fn offenders(n: usize, bad: impl Fn(usize) -> bool + Sync) -> Vec<usize> {
    use rayon::prelude::*;
    if (0..n).into_par_iter().any(&bad) {
        (0..n).filter(|&i| bad(i)).collect()
    } else {
        Vec::new()
    }
}

/// The cell sort's kept buffers ([`super::reorder`]): a sort allocates nothing once they have
/// grown to the fluid. The cells of the fluid particles, their sorted order, and the marks of
/// the in-place permutation.
#[derive(Clone, Debug, Default)]
pub(crate) struct SortScratch {
    pub(crate) cells: Vec<[usize; 2]>,
    pub(crate) order: Vec<usize>,
    pub(crate) done: Vec<bool>,
}

/// Particles per chunk of the kick's work sum (fixed, so the sum has the same bits on any
/// number of threads).
pub(crate) const KICK_CHUNK: usize = 4096;

/// The two-step state of the Verlet scheme ([`crate::integrate::Verlet`]): v^(n−1) and ρ^(n−1) of every particle, and v^n as the
/// scheme wrote it (a particle whose velocity differs at the next step was corrected by a
/// wall's put-back and takes an Euler step). Empty under the other schemes.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TwoStep {
    pub velocity: Vec<[f64; 2]>,
    pub density: Vec<f64>,
    pub written: Vec<[f64; 2]>,
    /// Steps taken by the scheme (the Euler steps are those with `steps % every == 0`).
    pub steps: u64,
    /// The viscous work's right-end estimate of the last step, ½Δt Σ m v^(n+1)·a_visc^n, and
    /// that step's ½Δt: the next step corrects it with a_visc^(n+1) (see [`crate::integrate::Verlet`]).
    pub pending_power: f64,
    pub pending_half_dt: f64,
    /// The rates (acceleration and dρ/dt) were evaluated together at the current state.
    #[serde(skip)]
    pub fresh: bool,
}

/// The scene's settings that the step reads, typed at load: the time-step criteria, the
/// guard, the enabled terms outside the pair loop, and what the walls are.
#[derive(Clone, Debug)]
pub struct StepParams {
    pub kernel: KernelName,
    /// The initial particle spacing dx and h/dx (variable h: h_i = (h/dx)(m_i/ρ_i)^(1/d)).
    pub dx: f64,
    pub h_dx: f64,
    /// A fixed Δt (`time.dt`), else the adaptive step.
    pub fixed_dt: Option<f64>,
    /// Courant, force and viscous coefficients of the adaptive step.
    pub cfl: f64,
    pub force: f64,
    pub viscous: f64,
    /// The guard: stop when the adaptive Δt falls below this fraction of the first step.
    pub dt_collapse: f64,
    /// [`crate::scene::GuardSpec::max_steps`].
    pub max_steps: f64,
    pub density_band: [f64; 2],
    pub stop_on_crossing: bool,
    /// XSPH ε, when enabled.
    pub xsph: Option<f64>,
    /// Density by the continuity equation (else by summation).
    pub continuity: bool,
    pub walls: BoundaryModel,
    pub boundary_name: String,
}

impl StepParams {
    pub fn from_scene(scene: &Scene) -> Self {
        let band = &scene.guard.density_band;
        StepParams {
            kernel: scene.particles.kernel,
            dx: scene.particles.dx,
            h_dx: scene.particles.h_dx,
            fixed_dt: scene.time.dt,
            cfl: scene.time.cfl,
            force: scene.time.force,
            viscous: scene.time.viscous,
            dt_collapse: scene.guard.dt_collapse,
            max_steps: scene.guard.max_steps,
            density_band: [band[0], band[1]],
            stop_on_crossing: scene.guard.stop_on_crossing,
            xsph: scene.physics.xsph,
            continuity: scene.physics.density == DensityMode::Continuity,
            walls: scene.boundary.model(),
            boundary_name: scene.boundary_name().to_string(),
        }
    }
}

/// A time-integration scheme: forward Euler, symplectic Euler, leapfrog
/// ([`crate::integrate`]) or the implicit projection ([`crate::implicit::Projection`]), chosen
/// once at load. The driver ([`Simulation::step`]) owns the step length: it asks the scheme for
/// its limit, applies the scene's fixed Δt and the output times, and then advances.
pub trait Scheme: Send + Sync {
    /// The scheme's Δt limit at the current state and the criterion that set it.
    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)>;
    /// Advance the state by `dt` (the driver then advances t and runs the guard).
    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()>;
    /// Two equal steps to an output time rather than a sliver (the projection: its pressure
    /// scales as 1/Δt, so a sliver step writes a pressure spike).
    fn split_before_output(&self) -> bool {
        false
    }
    /// Stop the run when the adaptive Δt collapses (explicit schemes: the sound speed or the
    /// accelerations blew up).
    fn stops_on_collapse(&self) -> bool {
        true
    }
}

fn rates_impl<K, P, const AV: bool, const LV: bool, const SUM: bool, const FS: bool>(
    sim: &mut Simulation,
) -> Result<()>
where
    K: RadialKernel,
    P: PressureForm,
{
    rates_with::<K, P, crate::physics::NoDiffusion, AV, LV, SUM, FS, false, false>(sim)
}

/// The rates of [`rates_impl`] (continuity density, symmetric pressure form) and the
/// continuity pass of [`continuity_with`] at the current state, in one pass over the pairs
/// (`pair_rates` with `CONT`): the same functions, the same sums, one neighbour iteration.
/// With `HALF` each fluid–fluid pair is evaluated once for both particles
/// ([`crate::physics::half`]; the same rates to round-off).
fn fused_impl<K, Dd, const FS: bool, const HALF: bool>(sim: &mut Simulation) -> Result<()>
where
    K: RadialKernel,
    Dd: DiffusionOf,
{
    rates_with::<K, Symmetric, Dd, true, false, false, FS, true, HALF>(sim)
}

/// One evaluation of the explicit rates: the Verlet list kept or rebuilt, summation density
/// (`SUM`), the EOS, the walls' preparation, the pair sums (with `CONT` the continuity equation
/// too, with the diffusion model `Dd`), the walls' rates, gravity, the walls' forces and XSPH.
fn rates_with<
    K,
    P,
    Dd,
    const AV: bool,
    const LV: bool,
    const SUM: bool,
    const FS: bool,
    const CONT: bool,
    const HALF: bool,
>(
    sim: &mut Simulation,
) -> Result<()>
where
    K: RadialKernel,
    P: PressureForm,
    Dd: DiffusionOf,
{
    let k = K::default();
    let radius = Kernel::<2>::support_radius(&k, sim.prm.h);
    let t0 = Instant::now();
    let built = sim
        .verlet
        .refresh(&mut sim.nl, &sim.domain, radius, &sim.parts.position)
        .map_err(|e| unstable_from(sim, e))?;
    sim.phases.neighbour_builds += built as u64;
    sim.phases.neighbours += t0.elapsed();
    if SUM {
        summation_density(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            sim.prm.h,
            &mut sim.scratch,
        );
        sim.boundary
            .add_density(&sim.parts, &sim.nl, &mut sim.scratch);
        std::mem::swap(&mut sim.parts.density, &mut sim.scratch);
    }
    update_pressure(&mut sim.parts, &sim.eos);
    sim.boundary
        .prepare(&mut sim.parts, &sim.nl, &sim.domain, &sim.eos);
    let dd = Dd::of(sim);
    if HALF {
        crate::physics::half::pair_rates_half::<K, Dd, FS>(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            &sim.eos,
            &sim.prm,
            dd,
            &mut sim.rates,
            &mut sim.half_pairs,
            sim.verlet.builds,
        );
        sim.phases.half_evaluations = sim.half_pairs.evaluations;
        sim.phases.half_fallbacks = sim.half_pairs.fallbacks;
        sim.phases.half_span = sim.half_pairs.span;
        sim.phases.half_busy = sim.half_pairs.busy_total;
        sim.phases.half_capacity = sim.half_pairs.capacity;
    } else {
        pair_rates::<K, P, Dd, AV, LV, FS, CONT, 2>(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            &sim.eos,
            &sim.prm,
            dd,
            &mut sim.rates,
        );
    }
    sim.boundary
        .add_rates(&sim.parts, &sim.nl, &sim.eos, &mut sim.rates);
    if CONT {
        sim.boundary.add_continuity(
            &sim.parts.position,
            &sim.parts,
            &sim.nl,
            &mut sim.rates.drho,
        );
    }
    add_gravity(sim);
    sim.boundary.add_forces(&sim.parts, &mut sim.rates.accel);
    if let Some(eps) = sim.params.xsph {
        xsph(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            sim.prm.h,
            eps,
            &mut sim.xsph,
        );
    }
    Ok(())
}

fn fused_with<K: RadialKernel, Dd: DiffusionOf>(s: &Scene, half: bool) -> RatesFn {
    match (s.boundary.free_slip_particles(), half) {
        (true, true) => fused_impl::<K, Dd, true, true>,
        (true, false) => fused_impl::<K, Dd, true, false>,
        (false, true) => fused_impl::<K, Dd, false, true>,
        (false, false) => fused_impl::<K, Dd, false, false>,
    }
}

fn pick_fused<K: RadialKernel>(_k: K, s: &Scene, half: bool) -> Option<RatesFn> {
    use crate::physics::{Fourtakas, MolteniColagrossi, NoDiffusion};
    use crate::scene::DensityDiffusionModel as M;
    match s.physics.density_diffusion.as_ref().map(|d| d.model) {
        None => Some(fused_with::<K, NoDiffusion>(s, half)),
        Some(M::MolteniColagrossi) => Some(fused_with::<K, MolteniColagrossi>(s, half)),
        Some(M::Fourtakas) => Some(fused_with::<K, Fourtakas<2>>(s, half)),
        Some(M::Antuono) => None,
    }
}

/// The fused momentum-and-continuity evaluation of a scene, where one is compiled: the
/// weakly compressible set of DualSPHysics (continuity density, constant h, the symmetric
/// pressure form, artificial viscosity, no laminar viscosity; no diffusion, Molteni–Colagrossi
/// or Fourtakas). Other scenes take the two passes at the same state (the same result).
pub(crate) fn select_fused(s: &Scene) -> Option<RatesFn> {
    select_fused_as(s, s.integrator.half_pairs())
}

/// [`select_fused`] with the half-pair evaluation (`half`) or the two-sided one.
pub(crate) fn select_fused_as(s: &Scene, half: bool) -> Option<RatesFn> {
    let ok = !s.physics.variable_h
        && s.physics.density == DensityMode::Continuity
        && s.physics.pressure == PressureFormName::Symmetric
        && s.physics.artificial_viscosity.is_some()
        && s.physics.laminar_viscosity.is_none();
    if !ok {
        return None;
    }
    crate::with_kernel!(s.particles.kernel, k => pick_fused(k, s, half))
}

/// Gravity on the fluid particles (skipped when there is none).
fn add_gravity(sim: &mut Simulation) {
    if sim.gravity != [0.0, 0.0] {
        use rayon::prelude::*;
        let g = sim.gravity;
        // In parallel: a serial loop here leaves the other thread idle long enough to fall
        // asleep before the next parallel loop (waking it costs ~30 µs on this VM).
        sim.rates.accel[..sim.parts.n_fluid]
            .par_iter_mut()
            .for_each(|a| {
                a[0] += g[0];
                a[1] += g[1];
            });
    }
}

/// Fluid pressure from the EOS; wall particles with the non-negative wall pressure.
pub(crate) fn update_pressure(parts: &mut Particles<2>, eos: &Tait) {
    use rayon::prelude::*;
    let n = parts.n_fluid;
    parts
        .pressure
        .par_iter_mut()
        .zip(parts.density.par_iter())
        .enumerate()
        .for_each(|(i, (p, rho))| {
            *p = if i < n {
                eos.pressure(*rho)
            } else {
                eos.wall_pressure(*rho)
            };
        });
}

/// The variable-h rate evaluation: search at the largest h, solve (h_i, ρ_i, Ω_i), pressure,
/// grad-h momentum, gravity.
fn rates_gradh_impl<K: RadialKernel, const AV: bool, const LV: bool>(
    sim: &mut Simulation,
) -> Result<()> {
    let k = K::default();
    let eta = sim.params.h_dx;
    let mut radius = 1.05 * K::SUPPORT * sim.hs.iter().copied().fold(0.0, f64::max);
    for _ in 0..5 {
        let t0 = Instant::now();
        sim.search_all(radius)?;
        sim.phases.neighbours += t0.elapsed();
        sim.phases.neighbour_builds += 1;
        let mut h = std::mem::take(&mut sim.hs);
        let mut om = std::mem::take(&mut sim.omega);
        let its = solve_h(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            eta,
            sim.scene.physics.grad_h,
            &mut h,
            &mut sim.scratch,
            &mut om,
        );
        sim.phases.h_newton_max = sim.phases.h_newton_max.max(its);
        sim.hs = h;
        sim.omega = om;
        let need = K::SUPPORT * sim.hs.iter().copied().fold(0.0, f64::max);
        if need <= radius {
            break;
        }
        radius = 1.05 * need;
    }
    std::mem::swap(&mut sim.parts.density, &mut sim.scratch);
    update_pressure(&mut sim.parts, &sim.eos);
    pair_rates_gradh::<K, AV, LV, 2>(
        &k,
        &sim.parts,
        &sim.nl,
        &sim.domain,
        &sim.eos,
        &sim.prm,
        &sim.hs,
        &sim.omega,
        &mut sim.rates,
    );
    add_gravity(sim);
    Ok(())
}

fn pick_gradh<K: RadialKernel>(_k: K, s: &Scene) -> RatesFn {
    match (
        s.physics.artificial_viscosity.is_some(),
        s.physics.laminar_viscosity.is_some(),
    ) {
        (false, false) => rates_gradh_impl::<K, false, false>,
        (false, true) => rates_gradh_impl::<K, false, true>,
        (true, false) => rates_gradh_impl::<K, true, false>,
        (true, true) => rates_gradh_impl::<K, true, true>,
    }
}

/// The continuity rate at `pos` with the density-diffusion model `dd`, then the walls' images.
/// The Verlet list must cover the evaluation positions (x^(n+½) for leapfrog). A failed
/// rebuild there (a particle already outside the domain) keeps the old list: the guard stops
/// the run after the drift. No-op unless the explicit rates built the list.
fn cover<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    if sim.verlet.support > 0.0 {
        let t0 = Instant::now();
        let radius = Kernel::<2>::support_radius(&K::default(), sim.prm.h);
        let pos = at.unwrap_or(&sim.parts.position);
        if let Ok(built) = sim.verlet.refresh(&mut sim.nl, &sim.domain, radius, pos) {
            sim.phases.neighbour_builds += built as u64;
        }
        sim.phases.neighbours += t0.elapsed();
    }
}

fn continuity_with<K: RadialKernel, Dd: crate::physics::DensityDiffusion<2>>(
    sim: &mut Simulation,
    at: Option<&[[f64; 2]]>,
    dd: Dd,
) {
    let k = K::default();
    cover::<K>(sim, at);
    let pos = at.unwrap_or(&sim.parts.position);
    continuity_rate(
        &k,
        pos,
        &sim.parts.velocity,
        &sim.parts.mass,
        &sim.parts.density,
        sim.parts.n_fluid,
        &sim.nl,
        &sim.domain,
        sim.prm.h,
        sim.prm.eta2,
        dd,
        &mut sim.rates.vol,
        &mut sim.rates.drho,
    );
    sim.boundary
        .add_continuity(pos, &sim.parts, &sim.nl, &mut sim.rates.drho);
}

/// δ h c0 of the scene's density diffusion.
fn diffusion_coeff(sim: &Simulation) -> f64 {
    let delta = sim
        .scene
        .physics
        .density_diffusion
        .as_ref()
        .map(|d| d.delta)
        .unwrap_or(0.0);
    delta * sim.prm.h * sim.eos.c0
}

fn continuity_impl<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    continuity_with::<K, _>(sim, at, crate::physics::NoDiffusion);
}

/// A density-diffusion model built from the simulation's coefficients.
trait DiffusionOf: crate::physics::DensityDiffusion<2> {
    fn of(sim: &Simulation) -> Self;
}

impl DiffusionOf for crate::physics::NoDiffusion {
    fn of(_: &Simulation) -> Self {
        crate::physics::NoDiffusion
    }
}

impl DiffusionOf for crate::physics::MolteniColagrossi {
    fn of(sim: &Simulation) -> Self {
        crate::physics::MolteniColagrossi {
            coeff: diffusion_coeff(sim),
        }
    }
}

impl DiffusionOf for crate::physics::Fourtakas<2> {
    fn of(sim: &Simulation) -> Self {
        crate::physics::Fourtakas {
            coeff: diffusion_coeff(sim),
            rho0: sim.eos.rho0,
            g_over_b: sim.gravity.map(|g| sim.eos.rho0 * g / sim.eos.b),
            hydro: crate::physics::PowM1::new(1.0 / sim.eos.gamma),
        }
    }
}

fn continuity_mc<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    let dd = crate::physics::MolteniColagrossi::of(sim);
    continuity_with::<K, _>(sim, at, dd);
}

fn continuity_fourtakas<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    let dd = crate::physics::Fourtakas::of(sim);
    continuity_with::<K, _>(sim, at, dd);
}

fn continuity_antuono<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    let k = K::default();
    let coeff = diffusion_coeff(sim);
    cover::<K>(sim, at);
    let mut grad = std::mem::take(&mut sim.rho_grad);
    grad.resize(sim.parts.len(), [0.0; 2]);
    {
        let pos = at.unwrap_or(&sim.parts.position);
        crate::physics::rates::renormalised_density_gradient(
            &k,
            pos,
            &sim.parts.mass,
            &sim.parts.density,
            sim.parts.n_fluid,
            &sim.nl,
            &sim.domain,
            sim.prm.h,
            &mut grad,
        );
    }
    let dd = crate::physics::Antuono { coeff, grad: &grad };
    continuity_with::<K, _>(sim, at, dd);
    sim.rho_grad = grad;
}

/// The continuity pass of the scene, chosen once: the kernel and the density-diffusion model
/// are static (a scene without diffusion compiles the term out).
pub(crate) fn pick_continuity<K: RadialKernel>(_k: K, scene: &Scene) -> ContinuityFn {
    use crate::scene::DensityDiffusionModel as M;
    match scene.physics.density_diffusion.as_ref().map(|d| d.model) {
        None => continuity_impl::<K>,
        Some(M::MolteniColagrossi) => continuity_mc::<K>,
        Some(M::Fourtakas) => continuity_fourtakas::<K>,
        Some(M::Antuono) => continuity_antuono::<K>,
    }
}

pub(crate) fn unstable_from(sim: &Simulation, e: Error) -> Error {
    match e {
        Error::OutsideDomain {
            particle,
            position,
            domain,
        } => Error::Unstable(Box::new(Instability {
            step: sim.step,
            t: sim.t,
            particles: vec![particle],
            quantity: "position".into(),
            value: position,
            cause: if sim.step_too_large() {
                format!(
                    "{}; the particle left the search domain {domain}",
                    sim.cause()
                )
            } else {
                format!("the particle left the search domain {domain}: it crossed a wall or the flow blew up")
            },
        })),
        Error::NonFinitePosition { particle, position } => Error::Unstable(Box::new(Instability {
            step: sim.step,
            t: sim.t,
            particles: vec![particle],
            quantity: "position".into(),
            value: position,
            cause: sim.cause(),
        })),
        e => e,
    }
}

fn pick_terms<K: RadialKernel, P: PressureForm>(s: &Scene) -> RatesFn {
    let av = s.physics.artificial_viscosity.is_some();
    let lv = s.physics.laminar_viscosity.is_some();
    let sum = s.physics.density == DensityMode::Summation;
    // Free-slip wall particles change only the viscous terms: without them it is the same loop.
    let fs = (av || lv) && s.boundary.free_slip_particles();
    match (av, lv, sum, fs) {
        (false, false, false, _) => rates_impl::<K, P, false, false, false, false>,
        (false, false, true, _) => rates_impl::<K, P, false, false, true, false>,
        (false, true, false, false) => rates_impl::<K, P, false, true, false, false>,
        (false, true, true, false) => rates_impl::<K, P, false, true, true, false>,
        (true, false, false, false) => rates_impl::<K, P, true, false, false, false>,
        (true, false, true, false) => rates_impl::<K, P, true, false, true, false>,
        (true, true, false, false) => rates_impl::<K, P, true, true, false, false>,
        (true, true, true, false) => rates_impl::<K, P, true, true, true, false>,
        (false, true, false, true) => rates_impl::<K, P, false, true, false, true>,
        (false, true, true, true) => rates_impl::<K, P, false, true, true, true>,
        (true, false, false, true) => rates_impl::<K, P, true, false, false, true>,
        (true, false, true, true) => rates_impl::<K, P, true, false, true, true>,
        (true, true, false, true) => rates_impl::<K, P, true, true, false, true>,
        (true, true, true, true) => rates_impl::<K, P, true, true, true, true>,
    }
}

fn pick_pressure<K: RadialKernel>(_k: K, s: &Scene) -> RatesFn {
    match s.physics.pressure {
        PressureFormName::Symmetric => pick_terms::<K, Symmetric>(s),
        PressureFormName::Printed242 => pick_terms::<K, Printed242>(s),
        PressureFormName::PrintedD2 => pick_terms::<K, PrintedD2>(s),
    }
}

/// The monomorphised rate evaluation for a scene's kernel, pressure form and terms.
pub(crate) fn select_rates(s: &Scene) -> RatesFn {
    if s.physics.variable_h {
        return crate::with_kernel!(s.particles.kernel, k => pick_gradh(k, s));
    }
    crate::with_kernel!(s.particles.kernel, k => pick_pressure(k, s))
}

impl Simulation {
    /// The scene's continuity pass at `at` (default: the current positions), timed.
    pub(crate) fn run_continuity(&mut self, at: Option<&[[f64; 2]]>) {
        let t0 = Instant::now();
        (self.continuity_fn)(self, at);
        self.phases.continuity += t0.elapsed();
    }

    /// Evaluate the rates at the current state if they are stale.
    pub fn ensure_rates(&mut self) -> Result<()> {
        if !self.rates_valid {
            let (t0, nb) = (Instant::now(), self.phases.neighbours);
            self.two_step.fresh = false;
            (self.rates_fn)(self)?;
            // The force pass: the evaluation less the neighbour search it timed itself.
            self.phases.forces += t0.elapsed().saturating_sub(self.phases.neighbours - nb);
            self.rates_valid = true;
        }
        Ok(())
    }

    /// The acceleration and dρ/dt at the current state, evaluated together: in one pass over
    /// the pairs where the scene has a fused loop ([`select_fused`]), otherwise the rates and
    /// then the continuity pass (timed as forces and continuity).
    pub(crate) fn evaluate_together(&mut self) -> Result<()> {
        self.rates_valid = false;
        match self.fused_fn {
            Some(f) => {
                let (t0, nb) = (Instant::now(), self.phases.neighbours);
                f(self)?;
                self.phases.forces += t0.elapsed().saturating_sub(self.phases.neighbours - nb);
                self.rates_valid = true;
            }
            None => {
                self.ensure_rates()?;
                if self.params.continuity {
                    self.run_continuity(None);
                }
            }
        }
        self.two_step.fresh = true;
        Ok(())
    }

    /// The adaptive step and its limiter (from the current rates), ignoring a fixed dt.
    pub fn adaptive_dt(&self) -> (f64, Limiter) {
        self.adaptive_dt_and_c_max().0
    }

    /// The largest sound speed c(ρ) over all particles, and the largest |v| and |a| over the
    /// fluid, in one parallel pass (one hand-off between the threads; a maximum is exact in
    /// any order, so the same bits on any thread count).
    fn signal_maxima(&self) -> [f64; 3] {
        use rayon::prelude::*;
        let n = self.parts.n_fluid;
        let (rho, vel, acc) = (&self.parts.density, &self.parts.velocity, &self.rates.accel);
        (0..rho.len())
            .into_par_iter()
            .map(|i| {
                let c = self.eos.sound_speed(rho[i]);
                if i < n {
                    let (v, a) = (vel[i], acc[i]);
                    [
                        c,
                        (v[0] * v[0] + v[1] * v[1]).sqrt(),
                        (a[0] * a[0] + a[1] * a[1]).sqrt(),
                    ]
                } else {
                    [c, 0.0, 0.0]
                }
            })
            .reduce(
                || [0.0; 3],
                |a, b| [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])],
            )
    }

    /// [`Self::adaptive_dt`], and the largest sound speed it was taken with.
    pub(crate) fn adaptive_dt_and_c_max(&self) -> ((f64, Limiter), f64) {
        let [c_max, v_max, a_max] = self.signal_maxima();
        let ts = &self.params;
        // No acceleration (or no viscosity) makes its limit +∞ (or NaN, 0/0, with a zero
        // coefficient), which never binds: no test for zero is needed.
        let mut best = (ts.cfl * self.prm.h / (c_max + v_max), Limiter::Cfl);
        let f = ts.force * (self.prm.h / a_max).sqrt();
        if f < best.0 {
            best = (f, Limiter::Force);
        }
        let v = ts.viscous * self.prm.h * self.prm.h / self.prm.nu;
        if v < best.0 {
            best = (v, Limiter::Viscous);
        }
        (best, c_max)
    }

    /// The report of a step too small to reach the end time within `guard.max_steps`.
    pub(crate) fn too_many_steps(&self, dt: f64, lim: Limiter, end: f64) -> Error {
        let n = self.parts.n_fluid;
        let fastest = (0..n).max_by(|&a, &b| {
            let s = |i: usize| self.parts.velocity[i][0].hypot(self.parts.velocity[i][1]);
            s(a).total_cmp(&s(b))
        });
        let v_max = fastest.map_or(0.0, |i| {
            self.parts.velocity[i][0].hypot(self.parts.velocity[i][1])
        });
        let why = match lim {
            Limiter::Fixed => "the scene's fixed time.dt".to_string(),
            Limiter::Viscous => format!(
                "the viscous criterion Δt ≤ C_ν h²/ν with ν = {} m²/s",
                self.prm.nu
            ),
            Limiter::Force => "the force criterion Δt ≤ C_f √(h/|a|max): an acceleration blew up".to_string(),
            Limiter::Output => format!(
                "the step was cut to reach an output time (output.every = {} s)",
                self.scene.output.every.map_or("end/20".into(), |e| e.to_string())
            ),
            // The implicit mode has no sound speed: its Courant criterion is the flow's.
            Limiter::Cfl if self.isph.is_some() => format!(
                "the flow criterion Δt ≤ C h/|v|max of the implicit mode with max|v| = {v_max:.3e} m/s, time.cfl = {}",
                self.params.cfl
            ),
            _ => format!(
                "the sound-speed criterion Δt ≤ C h/(c + |v|max) with max|v| = {v_max:.3e} m/s, c0 = {} m/s",
                self.eos.c0
            ),
        };
        Error::Unstable(Box::new(Instability {
            step: self.step,
            t: self.t,
            particles: match lim {
                Limiter::Cfl | Limiter::Force => fastest.into_iter().collect(),
                _ => vec![],
            },
            quantity: "dt".into(),
            value: format!(
                "{dt:.3e} s (limited by {}) leaves {:.3e} steps to t = {end} s, more than guard.max_steps = {:e}",
                lim.as_str(),
                (end - self.t) / dt,
                self.params.max_steps
            ),
            cause: format!("{why}; raise guard.max_steps to run it anyway"),
        }))
    }

    /// The step exceeded what the explicit schemes are stable with: a fixed Δt above the CFL
    /// limit, or an adaptive one with a Courant coefficient above 0.4.
    pub(crate) fn step_too_large(&self) -> bool {
        self.last_cfl_ratio > 1.0 || !self.coefficients_above_stable_range().is_empty()
    }

    /// The adaptive step's coefficients above the explicit schemes' stable range (0.4: Monaghan
    /// 1992 uses 0.3 for the Courant number, Morris et al. 1997 0.25 for both criteria).
    fn coefficients_above_stable_range(&self) -> Vec<String> {
        if self.params.fixed_dt.is_some() || self.isph.is_some() {
            return vec![];
        }
        [
            ("time.cfl", self.params.cfl),
            ("time.force", self.params.force),
        ]
        .iter()
        .filter(|(_, c)| *c > 0.4)
        .map(|(k, c)| format!("{k} = {c}"))
        .collect()
    }

    pub(crate) fn cause(&self) -> String {
        let v_max = self.parts.velocity[..self.parts.n_fluid]
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        if self.last_cfl_ratio > 1.0 {
            format!(
                "dt above the CFL limit by {:.1}× (reduce time.dt or use the adaptive step)",
                self.last_cfl_ratio
            )
        } else if self.step_too_large() {
            let high = self.coefficients_above_stable_range();
            format!(
                "{} above the explicit schemes' stable range (≲ 0.4; Monaghan 1992 uses 0.3, Morris et al. 1997 0.25): reduce {}",
                high.join(", "),
                if high.len() == 1 { "it" } else { "them" }
            )
        } else if v_max > 0.1 * self.eos.c0 {
            format!(
                "flow speed {v_max:.3} m/s exceeds c0/10 = {:.3} m/s: raise fluid.c0",
                0.1 * self.eos.c0
            )
        } else {
            "not identified: inspect the last frames before the stop".into()
        }
    }

    /// v += dt·a for the fluid; the work of the viscous part over the kick, evaluated at the
    /// kick's mean velocity, −Σ m (v + ½Δv)·(dt a_visc), is added to the dissipated energy, so
    /// that E_kin + E_pot + E_int + E_dissipated changes only through the integration error of
    /// the conservative part.
    pub(crate) fn kick(&mut self, dt: f64) {
        use rayon::prelude::*;
        let n = self.parts.n_fluid;
        let (acc, visc, mass) = (&self.rates.accel, &self.rates.visc, &self.parts.mass);
        // The work in fixed chunks summed in chunk order: the same bits on any thread count.
        let mut partial = std::mem::take(&mut self.kick_work);
        partial.clear();
        partial.resize(n.div_ceil(KICK_CHUNK), 0.0);
        self.parts.velocity[..n]
            .par_chunks_mut(KICK_CHUNK)
            .zip(partial.par_iter_mut())
            .enumerate()
            .for_each(|(c, (vs, w))| {
                let mut work = 0.0;
                for (k, v) in vs.iter_mut().enumerate() {
                    let i = c * KICK_CHUNK + k;
                    let (a, av) = (acc[i], visc[i]);
                    let dv = [dt * a[0], dt * a[1]];
                    let vm = [v[0] + 0.5 * dv[0], v[1] + 0.5 * dv[1]];
                    work += mass[i] * (vm[0] * av[0] + vm[1] * av[1]) * dt;
                    v[0] += dv[0];
                    v[1] += dv[1];
                }
                *w = work;
            });
        let work: f64 = partial.iter().sum();
        self.kick_work = partial;
        self.dissipated -= work;
    }

    pub(crate) fn drift(&mut self, dt: f64) {
        use rayon::prelude::*;
        let n = self.parts.n_fluid;
        let xs = self.params.xsph.is_some();
        let (vel, xsph) = (&self.parts.velocity, &self.xsph);
        self.parts.position[..n]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, x)| {
                let v = vel[i];
                let c = if xs { xsph[i] } else { [0.0; 2] };
                x[0] += dt * (v[0] + c[0]);
                x[1] += dt * (v[1] + c[1]);
            });
        self.after_drift();
    }

    /// What follows a drift of the fluid: the walls' post-drift correction (a reflection, a
    /// put-back) and the periodic wrap.
    pub(crate) fn after_drift(&mut self) {
        let n = self.parts.n_fluid;
        self.boundary.post_drift(&mut self.parts, &mut self.crossed);
        for a in 0..2 {
            if self.domain.periodic[a] {
                let (lo, l) = (self.domain.lo[a], self.domain.length(a));
                for x in self.parts.position[..n].iter_mut() {
                    x[a] = lo + (x[a] - lo).rem_euclid(l);
                }
            }
        }
    }

    /// Every particle's neighbours within `radius` into `self.nl`, through the kept buffers of
    /// the Verlet list's search (no allocation once grown); the Verlet list is forgotten. A
    /// search error stops the run with a report.
    pub(crate) fn search_all(&mut self, radius: f64) -> Result<()> {
        self.verlet.invalidate();
        let searched =
            self.verlet
                .search
                .search(&self.domain, radius, &self.parts.position, &mut self.nl);
        searched.map_err(|e| unstable_from(self, e))
    }

    pub(crate) fn evolve_density(&mut self, dt: f64) {
        use rayon::prelude::*;
        if self.params.continuity {
            self.parts
                .density
                .par_iter_mut()
                .zip(self.rates.drho.par_iter())
                .for_each(|(r, d)| *r += dt * d);
        }
    }

    /// Stop on NaN/∞, a fluid particle outside the tank, or a density outside the band.
    pub(crate) fn guard(&mut self) -> Result<()> {
        // A scene with no fluid is a load error, so no fluid left means the open top took it.
        self.remove_outflow();
        if self.parts.n_fluid == 0 {
            return Err(Error::Setting {
                field: "domain.open_top".into(),
                reason: format!(
                    "every fluid particle has left through the open top by t = {:.6} s (step {}): nothing is left to simulate; the output up to the last frame is written (end the run earlier with time.end)",
                    self.t, self.step
                ),
            });
        }
        let n = self.parts.n_fluid;
        // Every check in one parallel pass (one hand-off between the threads a step): the
        // common case has nothing to put back or report. Only then the put-back and the
        // checks one by one, in their order.
        if !self.any_flagged() {
            return Ok(());
        }
        if !self.params.stop_on_crossing {
            self.put_back_crossed();
        }
        let bad = |quantity: &str, idx: Vec<usize>, value: String, cause: String| {
            Err(Error::Unstable(Box::new(Instability {
                step: self.step,
                t: self.t,
                particles: idx,
                quantity: quantity.into(),
                value,
                cause,
            })))
        };
        let nonfinite = offenders(self.parts.len(), |i| self.not_finite(i));
        if let Some(&i) = nonfinite.first() {
            return bad(
                "position/velocity/density",
                nonfinite.clone(),
                format!(
                    "x = {:?}, v = {:?}, ρ = {}",
                    self.parts.position[i], self.parts.velocity[i], self.parts.density[i]
                ),
                self.cause(),
            );
        }
        let (lo, hi) = self.tank;
        let outside = |i: usize| self.is_outside(self.parts.position[i]);
        let out = offenders(n, outside);
        if let Some(&i) = out.first() {
            let mut cause = if self.params.walls == crate::scene::BoundaryModel::None {
                "the fluid left the scene's domain (enlarge [domain] for a free flow)".to_string()
            } else {
                format!(
                    "a fluid particle crossed the {} wall",
                    self.params.boundary_name
                )
            };
            if self.step_too_large() {
                cause = format!("{}; {cause}", self.cause());
            }
            return bad(
                "position",
                out.clone(),
                format!(
                    "{:?} outside the tank {lo:?}–{hi:?}",
                    self.parts.position[i]
                ),
                cause,
            );
        }
        let band = &self.params.density_band;
        let off = offenders(n, |i| self.off_band(i));
        if let Some(&i) = off.first() {
            return bad(
                "density",
                off.clone(),
                format!(
                    "ρ/ρ0 = {:.4} outside [{}, {}]",
                    self.parts.density[i] / self.eos.rho0,
                    band[0],
                    band[1]
                ),
                self.cause(),
            );
        }
        Ok(())
    }

    /// Whether any particle fails a check of [`Self::guard`] (or needs the put-back): one
    /// parallel pass in chunks, each a loop without branches (every test evaluated, combined
    /// by `|`), which the compiler vectorises; a rayon `any` with a short-circuit per
    /// particle took 4–5 ns a particle, a ninth of a step's time outside the pair sums
    /// (0.32 of 2.9 s in the benchmark dam break).
    fn any_flagged(&self) -> bool {
        use rayon::prelude::*;
        const C: usize = 1024;
        let (n, p) = (self.parts.n_fluid, &self.parts);
        let (lo, hi) = self.tank;
        // A periodic side bounds nothing: ±∞ there (a NaN is caught as not finite).
        let side = |a: usize, b: f64, inf: f64| if self.domain.periodic[a] { inf } else { b };
        let lo = [
            side(0, lo[0], f64::NEG_INFINITY),
            side(1, lo[1], f64::NEG_INFINITY),
        ];
        let hi = [side(0, hi[0], f64::INFINITY), side(1, hi[1], f64::INFINITY)];
        let (band, rho0) = (self.params.density_band, self.eos.rho0);
        let fluid = p.position[..n]
            .par_chunks(C)
            .zip(p.velocity[..n].par_chunks(C))
            .zip(p.density[..n].par_chunks(C))
            .map(|((x, v), r)| {
                let mut bad = false;
                for k in 0..x.len() {
                    let (x, v, r) = (x[k], v[k], r[k]);
                    let q = r / rho0;
                    bad |= !(x[0].is_finite()
                        & x[1].is_finite()
                        & v[0].is_finite()
                        & v[1].is_finite()
                        & r.is_finite())
                        | (x[0] < lo[0])
                        | (x[0] > hi[0])
                        | (x[1] < lo[1])
                        | (x[1] > hi[1])
                        | (q < band[0])
                        | (q > band[1]);
                }
                bad || (self.catenary.is_some() && x.iter().any(|&x| self.behind_catenary(x)))
            })
            .reduce(|| false, |a, b| a | b);
        fluid || (n..p.len()).any(|i| self.not_finite(i))
    }

    /// Particle i's position, velocity or density is NaN or ±∞.
    fn not_finite(&self, i: usize) -> bool {
        !(self.parts.position[i].iter().all(|v| v.is_finite())
            && self.parts.velocity[i].iter().all(|v| v.is_finite())
            && self.parts.density[i].is_finite())
    }

    /// Fluid particle i's ρ/ρ0 is outside the guard's band.
    fn off_band(&self, i: usize) -> bool {
        let band = &self.params.density_band;
        let r = self.parts.density[i] / self.eos.rho0;
        r < band[0] || r > band[1]
    }

    fn is_outside(&self, x: [f64; 2]) -> bool {
        let (lo, hi) = self.tank;
        (0..2).any(|a| !self.domain.periodic[a] && (x[a] < lo[a] || x[a] > hi[a]))
            || self.behind_catenary(x)
    }

    /// Beyond the catenary well's rim or below its curve (false without a catenary wall).
    fn behind_catenary(&self, x: [f64; 2]) -> bool {
        self.catenary
            .is_some_and(|c| x[0].abs() > c.half_width() || x[1] < c.f(x[0]))
    }

    /// Counting mode: mark fluid particles behind a wall and reflect them back inside.
    pub(crate) fn put_back_crossed(&mut self) {
        let (lo, hi) = self.tank;
        for i in 0..self.parts.n_fluid {
            let x = self.parts.position[i];
            if !self.is_outside(x) {
                continue;
            }
            self.crossed[i] = true;
            let (p, v) = (&mut self.parts.position[i], &mut self.parts.velocity[i]);
            match self.catenary {
                // Beyond the ends of the capped wall: back to the wall's abscissa.
                Some(c) if p[0].abs() >= c.half_width() => {
                    let xw = c.half_width() * (1.0 - 1e-9);
                    p[0] = p[0].clamp(-xw, xw);
                    v[0] = 0.0;
                    // Below the wall's top the clamped point is still behind the curve.
                    crate::boundary::geometric::reflect(p, v, lo, hi, Some(&c));
                }
                c => {
                    crate::boundary::geometric::reflect(p, v, lo, hi, c.as_ref());
                }
            }
        }
    }

    /// Number of fluid particles that have crossed a wall (counting mode).
    pub fn penetrations(&self) -> usize {
        self.crossed.iter().filter(|c| **c).count()
    }

    /// Shepard sums Σ_j V_j W_ij at the current positions (fresh neighbour search), with the
    /// list they used.
    fn shepard_with_neighbours(&self) -> Result<(Vec<f64>, crate::neighbours::NeighbourList)> {
        crate::with_kernel!(self.params.kernel, k => {
            let radius = Kernel::<2>::support_radius(&k, self.prm.h);
            let nl = find_neighbours(&self.domain, radius, &self.parts.position)?;
            let vol: Vec<f64> = self.parts.mass.iter().zip(&self.parts.density).map(|(m, r)| m / r).collect();
            let sph = crate::ops::Sph { kernel: k, h: self.prm.h, domain: &self.domain, positions: &self.parts.position, neighbours: &nl };
            let s = sph.shepard(&vol);
            Ok((s, nl))
        })
    }

    /// [`Simulation::diagnostics`], stopping the run with a report when a value is not finite
    /// (before it is written anywhere).
    pub fn checked_diagnostics(&self, dt: f64) -> Result<Row> {
        let row = self.diagnostics(dt)?;
        if let Some((name, v)) = row.non_finite() {
            return Err(Error::Unstable(Box::new(Instability {
                step: self.step,
                t: self.t,
                particles: vec![],
                quantity: format!("diagnostics {name}"),
                value: v.to_string(),
                cause: self.cause(),
            })));
        }
        Ok(row)
    }

    pub fn diagnostics(&self, dt: f64) -> Result<Row> {
        let mut row = self.ledger_row(dt)?;
        let o = &self.outflow;
        row.removed = o.count as f64;
        row.outflow_mass = o.mass;
        row.outflow_energy = o.energy;
        row.total_energy += o.energy;
        Ok(row)
    }

    fn ledger_row(&self, dt: f64) -> Result<Row> {
        let (mut shepard, nl) = self.shepard_with_neighbours()?;
        if self.isph.is_some() {
            // The implicit mode's volume error |Σ V W − 1| is read only where the whole support
            // is interior (every neighbour has a full support too), so that the kernel's
            // truncation at the free surface does not count as compression.
            let full: Vec<bool> = shepard.iter().map(|s| *s >= 0.97).collect();
            for (i, s) in shepard.iter_mut().enumerate() {
                if !nl.of(i).iter().all(|&j| full[j as usize]) {
                    *s = 0.0;
                }
            }
        }
        Ok(diagnostics::compute(
            self.t,
            self.step,
            dt,
            &self.parts,
            &self.eos,
            self.gravity,
            self.boundary.potential_energy(&self.parts),
            self.dissipated,
            &shepard,
            if self.isph.is_some() {
                diagnostics::DensityError::Volume
            } else {
                diagnostics::DensityError::Density
            },
        ))
    }
}

/// A built-in scene with `--set` style overrides, as a simulation (the unit tests' set-up).
#[cfg(test)]
pub(crate) fn scene_sim(name: &str, sets: &[&str]) -> Simulation {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let (scene, _) = Scene::load(name, &sets).unwrap();
    Simulation::new(scene).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn sim(sets: &[&str]) -> Simulation {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let (scene, _) = Scene::load("elliptical-drop", &sets).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        s.ensure_rates().unwrap();
        s
    }

    /// Free-slip dynamic walls (`[boundary.dynamic] velocity = "free-slip"`): fluid moving as
    /// a whole along the walls of the still tank feels no viscous force at all (fluid pairs have
    /// v_ij = 0, and the wall pairs are skipped), while the default no-slip wall particles drag
    /// it backwards through the artificial viscosity; the pressure part of the acceleration is
    /// the same bit for bit.
    #[test]
    fn free_slip_dynamic_walls_drop_the_viscous_drag_and_nothing_else() {
        let rates = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let (scene, _) = Scene::load("hydrostatic-tank", &sets).unwrap();
            let mut s = Simulation::new(scene).unwrap();
            for v in s.parts.velocity[..s.parts.n_fluid].iter_mut() {
                *v = [0.5, 0.0];
            }
            s.rates_valid = false;
            s.ensure_rates().unwrap();
            (s.rates.clone(), s.parts.n_fluid)
        };
        let base = ["particles.dx=0.025"];
        let (no_slip, n) = rates(&base);
        let (free, _) = rates(&[base[0], "boundary.dynamic.velocity=\"free-slip\""]);
        let drag: f64 = no_slip.visc[..n].iter().map(|v| v[0]).sum();
        let worst = free.visc[..n]
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()))
            .fold(0.0, f64::max);
        println!("Σ viscous a_x over the fluid: no-slip {drag:.4e} m/s², free-slip max |a_visc| {worst:e}");
        assert!(
            drag < -1.0,
            "the no-slip walls must drag the flow: {drag:e}"
        );
        assert_eq!(worst, 0.0);
        for i in 0..n {
            for k in 0..2 {
                let a = no_slip.accel[i][k] - no_slip.visc[i][k];
                let b = free.accel[i][k] - free.visc[i][k];
                assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{i}: {a} vs {b}");
            }
        }
    }

    /// The density diffusion's coefficient is δ h c0 (Molteni & Colagrossi 2009; Fourtakas et
    /// al. 2019), and the diffusion part of dρ/dt is linear in δ: on the still tank with its
    /// densities perturbed by ±1 %, the continuity rate at δ = 0.2 minus the rate without
    /// diffusion is twice that at δ = 0.1, to round-off, and not zero.
    #[test]
    fn density_diffusion_is_delta_h_c0_and_linear_in_delta() {
        let drho = |delta: Option<&str>| {
            let mut sets = vec!["particles.dx=0.05".to_string()];
            if let Some(d) = delta {
                sets.push("physics.density_diffusion.model=\"molteni-colagrossi\"".into());
                sets.push(format!("physics.density_diffusion.delta={d}"));
            }
            let (scene, _) = Scene::load("hydrostatic-tank", &sets).unwrap();
            let mut s = Simulation::new(scene).unwrap();
            for (i, r) in s.parts.density.iter_mut().enumerate() {
                *r *= 1.0 + 0.01 * (i as f64 * 0.7).sin();
            }
            s.rates_valid = false;
            s.ensure_rates().unwrap();
            // The continuity pass (the leapfrog runs it at x^(n+½); here at x^n).
            (s.continuity_fn)(&mut s, None);
            let coeff = diffusion_coeff(&s);
            (s.rates.drho.clone(), coeff, s.prm.h, s.eos.c0)
        };
        let (plain, c_plain, ..) = drho(None);
        let (one, c1, h, c0) = drho(Some("0.1"));
        let (two, c2, ..) = drho(Some("0.2"));
        println!("δ h c0 at δ = 0.1: {c1} (h = {h}, c0 = {c0}); without diffusion {c_plain}");
        assert_eq!(c_plain, 0.0);
        assert!((c1 - 0.1 * h * c0).abs() <= 1e-15 * c1, "{c1}");
        assert!((c2 - 2.0 * c1).abs() <= 1e-15 * c2, "{c2}");
        let (mut worst, mut size) = (0.0f64, 0.0f64);
        for i in 0..plain.len() {
            let (d1, d2) = (one[i] - plain[i], two[i] - plain[i]);
            worst = worst.max((d2 - 2.0 * d1).abs());
            size = size.max(d1.abs());
        }
        println!("max |Δ₂ − 2Δ₁| = {worst:e}, max |Δ₁| = {size:e} kg/m³/s");
        assert!(size > 1.0, "the diffusion did not act: {size}");
        assert!(worst <= 1e-9 * size, "{worst} against {size}");
    }

    /// Counting mode puts crossed particles back: one beyond the end of the catenary wall (above
    /// its top) returns to the wall's abscissa, its x-velocity stopped; one behind the curve
    /// within it is mirrored across the tangent line, its tangential velocity kept. (A particle
    /// beyond the end and far below the top is mirrored across the steep end's tangent and can
    /// stay behind the curve: not covered here, noted in the closing note of 2026-12-15.)
    #[test]
    fn crossed_particles_are_put_back_inside_the_catenary_well() {
        let (scene, _) = Scene::load("catenary-n4", &["particles.dx=0.08".to_string()]).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        let c = s.catenary.expect("a catenary scene");
        let hw = c.half_width();
        s.parts.position[0] = [hw + 0.05, c.height + 0.02];
        s.parts.velocity[0] = [1.0, -0.5];
        s.parts.position[1] = [0.3, c.f(0.3) - 0.01];
        s.parts.velocity[1] = [0.3, -1.0];
        s.put_back_crossed();
        let (p0, v0) = (s.parts.position[0], s.parts.velocity[0]);
        let (p1, v1) = (s.parts.position[1], s.parts.velocity[1]);
        println!("beyond the end → {p0:?} {v0:?}; behind the curve → {p1:?} {v1:?}");
        assert!(s.crossed[0] && s.crossed[1]);
        assert!(
            !s.is_outside(p0) && p0[0] < hw && v0[0] == 0.0,
            "{p0:?} {v0:?}"
        );
        assert!(!s.is_outside(p1) && v1[0] != 0.0, "{p1:?} {v1:?}");
    }

    /// The guard's non-finite check: a NaN or an infinity in any one of a particle's position
    /// components, velocity components or density, alone, stops the run at once with a report
    /// naming the particle (a NaN velocity left for a step spreads to the neighbours' rates).
    #[test]
    fn the_guard_stops_on_any_one_non_finite_value() {
        let mut s = sim(&["particles.dx=0.1"]);
        assert!(s.guard().is_ok());
        let k = 3;
        for what in 0..5 {
            let mut t = s.parts.clone();
            let bad = if what % 2 == 0 {
                f64::NAN
            } else {
                f64::INFINITY
            };
            match what {
                0 | 1 => t.position[k][what] = bad,
                2 | 3 => t.velocity[k][what - 2] = bad,
                _ => t.density[k] = bad,
            }
            std::mem::swap(&mut s.parts, &mut t);
            match s.guard() {
                Err(Error::Unstable(r)) => assert_eq!(
                    (r.quantity.as_str(), r.particles.as_slice()),
                    ("position/velocity/density", &[k][..]),
                    "case {what}"
                ),
                other => panic!("case {what}: {other:?}"),
            }
            std::mem::swap(&mut s.parts, &mut t);
        }
        assert!(s.guard().is_ok());
    }

    /// The guard's density band: a fluid density above or below the band stops the run with
    /// a report naming the quantity and the particle; inside it, the guard passes.
    #[test]
    fn the_guard_stops_on_a_density_outside_its_band_on_either_side() {
        let mut s = sim(&["particles.dx=0.1"]);
        let band = s.params.density_band;
        assert!(s.guard().is_ok());
        for (k, factor) in [(0, band[1] * 1.01), (1, band[0] * 0.99)] {
            let keep = s.parts.density[k];
            s.parts.density[k] = factor * s.eos.rho0;
            match s.guard() {
                Err(Error::Unstable(r)) => {
                    println!("{}", r);
                    assert_eq!(
                        (r.quantity.as_str(), r.particles.as_slice()),
                        ("density", &[k][..])
                    );
                }
                other => panic!("ρ/ρ0 = {factor}: {other:?}"),
            }
            s.parts.density[k] = keep;
        }
        assert!(s.guard().is_ok());
    }

    /// A fluid particle outside the tank stops the run with a cause that names what it left:
    /// the scene's domain in a free flow (the elliptical drop has no walls), the wall model it
    /// crossed in a tank (the hydrostatic tank's dynamic wall particles).
    #[test]
    fn the_guard_names_the_domain_or_the_wall_a_particle_left() {
        for (name, want) in [
            ("elliptical-drop", "the fluid left the scene's domain"),
            (
                "hydrostatic-tank",
                "a fluid particle crossed the dynamic wall",
            ),
        ] {
            let mut s = scene_sim(name, &[]);
            assert!(s.guard().is_ok(), "{name}");
            let (lo, _) = s.tank;
            s.parts.position[0][1] = lo[1] - 0.01;
            match s.guard() {
                Err(Error::Unstable(r)) => {
                    println!("{name}: {}", r.cause);
                    assert_eq!(r.quantity, "position", "{name}");
                    assert!(r.cause.contains(want), "{name}: {}", r.cause);
                }
                other => panic!("{name}: {other:?}"),
            }
        }
    }

    /// The stop report's cause: a flow faster than c0/10 (the weakly compressible limit,
    /// Monaghan 1994: density errors grow as (v/c0)²) names fluid.c0; a slower one, with the
    /// step and its coefficients in range, is not identified; the speed is |v| in any
    /// direction (c0 = 50 m/s, so that no other function of v crosses c0/10 where |v| does).
    #[test]
    fn the_cause_names_c0_only_for_a_flow_faster_than_c0_over_ten() {
        let mut s = super::scene_sim("dam-break", &["particles.dx=0.02", "fluid.c0=50"]);
        let c0 = s.eos.c0;
        for dir in [[1.0, 0.0], [0.0, -1.0], [0.6, 0.8]] {
            s.parts.velocity[0] = [0.05 * c0 * dir[0], 0.05 * c0 * dir[1]];
            let slow = s.cause();
            s.parts.velocity[0] = [0.2 * c0 * dir[0], 0.2 * c0 * dir[1]];
            let fast = s.cause();
            println!("{dir:?} 0.05 c0: {slow}\n{dir:?} 0.2 c0: {fast}");
            assert!(slow.starts_with("not identified"), "{dir:?}: {slow}");
            assert!(fast.contains("raise fluid.c0"), "{dir:?}: {fast}");
        }
    }

    /// XSPH (Monaghan 1989) averages the velocity over fluid neighbours only: fluid moving as
    /// a whole beside the resting wall particles of the tank gets no correction at all, and a
    /// shear gets one (the wall particles, at rest, would otherwise pull the near-wall fluid
    /// towards zero).
    #[test]
    fn xsph_averages_over_fluid_neighbours_only() {
        let (scene, _) = Scene::load(
            "hydrostatic-tank",
            &[
                "particles.dx=0.025".to_string(),
                "physics.xsph=0.5".to_string(),
            ],
        )
        .unwrap();
        let mut s = Simulation::new(scene).unwrap();
        let n = s.parts.n_fluid;
        assert!(s.parts.len() > n, "the tank has wall particles");
        // The first wall particle (index n_fluid) is a corner of the outer layer, beside no
        // fluid: put a wall particle of the floor's inner layer first instead, so that a
        // `i < n_fluid` that let it in would show. (The sample of src/physics at shard 9/10
        // missed `<` → `<=` there.)
        let inner = (n..s.parts.len())
            .min_by(|&a, &b| {
                let d = |k: usize| {
                    let x = s.parts.position[k];
                    (0..n)
                        .map(|f| {
                            let y = s.parts.position[f];
                            (x[0] - y[0]).hypot(x[1] - y[1])
                        })
                        .fold(f64::INFINITY, f64::min)
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let p = &mut s.parts;
        p.position.swap(n, inner);
        p.density.swap(n, inner);
        p.pressure.swap(n, inner);
        for v in s.parts.velocity[..n].iter_mut() {
            *v = [0.5, 0.0];
        }
        s.rates_valid = false;
        s.ensure_rates().unwrap();
        let worst = s.xsph[..n]
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()))
            .fold(0.0, f64::max);
        println!("XSPH correction of a uniform flow beside the walls: max {worst:e}");
        assert_eq!(worst, 0.0);
        for (v, x) in s.parts.velocity[..n].iter_mut().zip(&s.parts.position[..n]) {
            *v = [x[1], 0.0];
        }
        s.rates_valid = false;
        s.ensure_rates().unwrap();
        let sheared = s.xsph[..n].iter().map(|v| v[0].abs()).fold(0.0, f64::max);
        assert!(sheared > 0.0, "a shear is corrected");
        // The walls get none (the drift and the leapfrog half-step positions read the whole
        // vector), even beside a sheared fluid.
        assert!(
            s.xsph[n..].iter().all(|v| *v == [0.0, 0.0]),
            "a wall particle corrected"
        );
        // The correction smooths: Σ_i m_i v_i·Δv_i = −½ ε Σ_ij m_i m_j/ρ̄_ij W_ij |v_i − v_j|²
        // (the pair weight is symmetric) is negative for any non-uniform field; an
        // anti-smoothing sum (a pair term added with the wrong sign) makes it positive.
        let (mut work, mut scale) = (0.0, 0.0);
        for i in 0..n {
            let (m, v, d) = (s.parts.mass[i], s.parts.velocity[i], s.xsph[i]);
            work += m * (v[0] * d[0] + v[1] * d[1]);
            scale += m * v[0].hypot(v[1]) * d[0].hypot(d[1]);
        }
        println!("XSPH of the shear: Σ m v·Δv = {work:.4e} (Σ m |v||Δv| = {scale:.4e})");
        assert!(work < -1e-3 * scale, "{work:e}");
    }

    /// Leapfrog's continuity pass at x^(n+½) uses the positions half way along the drift that
    /// follows, XSPH's correction included: x^(n+½) = (x^n + x^(n+1))/2 for every fluid
    /// particle, to round-off, on a sheared dam break with XSPH (ε = 0.5).
    #[test]
    fn leapfrog_half_step_positions_are_the_drift_midpoints() {
        let mut s = scene_sim(
            "dam-break-dynamic",
            &[
                "integrator.scheme=\"leapfrog\"",
                "physics.density=\"continuity\"",
                "physics.xsph=0.5",
            ],
        );
        let n = s.parts.n_fluid;
        for i in 0..n {
            let y = s.parts.position[i][1];
            s.parts.velocity[i] = [0.5 * y, 0.1 * (7.0 * y).sin()];
        }
        s.rates_valid = false;
        s.ensure_rates().unwrap();
        let c_max = s.xsph[..n]
            .iter()
            .map(|c| c[0].hypot(c[1]))
            .fold(0.0, f64::max);
        let x0 = s.parts.position.clone();
        let (dt, _) = s.step(f64::INFINITY).unwrap();
        let mut worst: f64 = 0.0;
        for i in 0..n {
            for a in 0..2 {
                let mid = 0.5 * (x0[i][a] + s.parts.position[i][a]);
                worst = worst.max((s.half[i][a] - mid).abs());
            }
        }
        println!("max |XSPH| {c_max:.3e} m/s, dt {dt:.3e} s: max |x½ − midpoint| {worst:.2e} m");
        assert!(c_max * dt > 1e-9, "XSPH did not act");
        assert!(worst < 1e-14, "{worst:e}");
    }

    /// A drift hands the moved fluid to `after_drift`: a particle pushed across a periodic
    /// side comes back at the far side (Taylor–Green's periodic box), one pushed through a
    /// geometric floor is reflected to its mirror image, its normal velocity turned round and
    /// the crossing counted (5.1.5).
    #[test]
    fn a_drift_wraps_periodic_sides_and_reflects_at_geometric_walls() {
        let mut s = scene_sim("taylor-green", &[]);
        assert!(s.domain.periodic[0]);
        let (lo, l) = (s.domain.lo[0], s.domain.length(0));
        s.parts.position[0][0] = lo + l - 1e-4;
        s.parts.velocity[0] = [1.0, 0.0];
        s.drift(1e-3);
        let x = s.parts.position[0][0];
        println!(
            "periodic: x − lo = {:.6e} m after crossing x = lo + L",
            x - lo
        );
        assert!((x - (lo + 9e-4)).abs() < 1e-12, "wrapped to {x}, lo = {lo}");

        let mut s = scene_sim("hydrostatic-tank", &["boundary.model=\"geometric\""]);
        let floor = s.tank.0[1];
        s.parts.position[0][1] = floor + 1e-4;
        s.parts.velocity[0] = [0.0, -1.0];
        s.drift(1e-3);
        let (y, vy) = (s.parts.position[0][1], s.parts.velocity[0][1]);
        println!(
            "geometric floor: y − floor = {:.6e} m, v_y = {vy} m/s",
            y - floor
        );
        assert!(
            (y - (floor + 9e-4)).abs() < 1e-12,
            "reflected to {y}, floor {floor}"
        );
        assert_eq!(vy, 1.0);
        assert!(s.crossed[0] && !s.crossed[1..].iter().any(|&c| c));
    }

    /// Verlet's drift is the second-order Taylor step r^(n+1) = r^n + Δt (v^n + XSPH) +
    /// ½Δt² a^n (Monaghan 1989; DualSPHysics' Verlet), for every fluid particle, with XSPH on
    /// and the accelerations evaluated before the step; the walls stay put.
    #[test]
    fn verlet_positions_are_the_second_order_taylor_step() {
        let mut s = fused_state("dam-break-dynamic", &["physics.xsph=0.5"]);
        s.evaluate_together().unwrap();
        let n = s.parts.n_fluid;
        let (x0, v0, a0, c0) = (
            s.parts.position.clone(),
            s.parts.velocity.clone(),
            s.rates.accel.clone(),
            s.xsph.clone(),
        );
        let c_max = c0[..n].iter().map(|c| c[0].hypot(c[1])).fold(0.0, f64::max);
        let (dt, _) = s.step(f64::INFINITY).unwrap();
        assert!(c_max * dt > 1e-9, "XSPH did not act: max |c| {c_max:e} m/s");
        let (mut worst, mut accel_part): (f64, f64) = (0.0, 0.0);
        for i in 0..n {
            for a in 0..2 {
                let want = x0[i][a] + dt * (v0[i][a] + c0[i][a]) + 0.5 * dt * dt * a0[i][a];
                worst = worst.max((s.parts.position[i][a] - want).abs());
                accel_part = accel_part.max((0.5 * dt * dt * a0[i][a]).abs());
            }
        }
        let walls = (n..s.parts.len()).all(|i| s.parts.position[i] == x0[i]);
        println!("dt {dt:.3e} s, max ½Δt²|a| {accel_part:.2e} m: max deviation {worst:.2e} m");
        assert!(
            accel_part > 1e-9,
            "the acceleration term is too small to test"
        );
        assert!(worst < 1e-14, "{worst:e}");
        assert!(walls, "a wall particle moved");
    }

    /// Verlet's density (Crespo et al. 2015, eqs. 21–23): the first step is the Euler step
    /// ρ^1 = ρ^0 + Δt Dρ^0, the next the leapfrog ρ^2 = ρ^0 + 2Δt Dρ^1, for the fluid and the
    /// wall particles alike (dynamic walls evolve their density by continuity), each with the
    /// rates evaluated before its step; the same arithmetic, so the same bits.
    #[test]
    fn verlet_densities_are_the_euler_then_the_leapfrog_step() {
        let mut s = fused_state("dam-break-dynamic", &[]);
        let n = s.parts.n_fluid;
        assert!(s.parts.len() > n);
        s.evaluate_together().unwrap();
        let (r0, d0) = (s.parts.density.clone(), s.rates.drho.clone());
        let (dt1, _) = s.step(f64::INFINITY).unwrap();
        s.evaluate_together().unwrap();
        let (r1, d1) = (s.parts.density.clone(), s.rates.drho.clone());
        let (dt2, _) = s.step(f64::INFINITY).unwrap();
        let r2 = &s.parts.density;
        let mut moved: f64 = 0.0;
        for i in 0..s.parts.len() {
            assert_eq!(
                r1[i].to_bits(),
                (r0[i] + dt1 * d0[i]).to_bits(),
                "Euler, particle {i}"
            );
            assert_eq!(
                r2[i].to_bits(),
                (r0[i] + 2.0 * dt2 * d1[i]).to_bits(),
                "Verlet, particle {i}"
            );
            moved = moved.max((r2[i] - r0[i]).abs());
        }
        let walls: f64 = (n..s.parts.len())
            .map(|i| (r2[i] - r0[i]).abs())
            .fold(0.0, f64::max);
        println!("Verlet density: max |ρ² − ρ⁰| {moved:.3e} kg/m³ ({walls:.3e} on the walls)");
        assert!(moved > 0.0 && walls > 0.0, "the densities did not move");
    }

    /// The largest sound speed c(ρ) over every particle, as the CFL limit reads it.
    fn max_sound_speed(s: &Simulation) -> f64 {
        let c = s.parts.density.iter().map(|&r| s.eos.sound_speed(r));
        c.fold(0.0, f64::max)
    }

    /// The step's ratio to the sound-speed CFL limit (what the stop report's cause reads):
    /// Δt · max c(ρ) / (C_cfl h) at the densities the limit saw, here with a fixed Δt.
    #[test]
    fn the_cfl_ratio_is_the_step_over_the_sound_speed_limit() {
        let mut s = scene_sim("dam-break-dynamic", &["time.dt=2e-5"]);
        s.ensure_rates().unwrap();
        for (i, r) in s.parts.density.iter_mut().enumerate() {
            *r *= 1.0 + 0.01 * (i as f64 * 0.37).sin();
        }
        let c_max = max_sound_speed(&s);
        let want = 2e-5 * c_max / (s.params.cfl * s.prm.h);
        s.step(f64::INFINITY).unwrap();
        println!(
            "c_max {c_max:.4} m/s, Δt/Δt_cfl {:.6} (expected {want:.6})",
            s.last_cfl_ratio
        );
        assert!(
            (s.last_cfl_ratio - want).abs() < 1e-12 * want,
            "{}",
            s.last_cfl_ratio
        );
    }

    /// The fluid takes the EOS pressure and every wall particle, from index n_fluid on, the
    /// wall pressure (never negative): at ρ below ρ0 the two differ, so the first wall particle
    /// with the fluid's pressure would show.
    #[test]
    fn walls_take_the_non_negative_wall_pressure_from_the_first_wall_particle_on() {
        let mut s = scene_sim("dam-break-dynamic", &[]);
        let n = s.parts.n_fluid;
        assert!(s.parts.len() > n, "the scene has wall particles");
        let rho = 0.99 * s.eos.rho0;
        s.parts.density.iter_mut().for_each(|r| *r = rho);
        update_pressure(&mut s.parts, &s.eos);
        let (fluid, wall) = (s.eos.pressure(rho), s.eos.wall_pressure(rho));
        println!("ρ = 0.99 ρ0: fluid {fluid:.3} Pa, wall {wall:.3} Pa");
        assert!(fluid < 0.0 && wall == 0.0);
        assert!(s.parts.pressure[..n].iter().all(|&p| p == fluid));
        assert!(s.parts.pressure[n..].iter().all(|&p| p == wall));
    }

    /// A fixed Δt above the sound-speed CFL limit is the cause that a stop report names, with
    /// its ratio (a fixed step has no coefficients to be out of range); below the limit it is
    /// not named.
    #[test]
    fn the_cause_of_a_fixed_step_above_the_cfl_limit_is_that_step() {
        for (dt, above) in [("6e-5", true), ("2e-5", false)] {
            let mut s = scene_sim("dam-break-dynamic", &[&format!("time.dt={dt}")]);
            s.step(f64::INFINITY).unwrap();
            let (ratio, cause) = (s.last_cfl_ratio, s.cause());
            println!("Δt {dt} s: Δt/Δt_cfl {ratio:.3}, cause: {cause}");
            assert_eq!(ratio > 1.0, above, "{ratio}");
            let named = format!("dt above the CFL limit by {ratio:.1}×");
            assert_eq!(cause.starts_with(&named), above, "{cause}");
        }
    }

    /// The implicit mode's volume error (its `density_error_max`, since ρ stays ρ0) is the
    /// largest |Σ V W − 1| over the fluid particles whose neighbours all have a full support
    /// (Σ V W ≥ 0.97), so that the free surface's truncated supports do not count as
    /// compression: on the dam break at t = 0 it is small but not 0, and particles with a full
    /// support of their own next to the surface are left out.
    #[test]
    fn the_implicit_volume_error_reads_only_fully_interior_supports() {
        let s = scene_sim(
            "dam-break",
            &[
                "particles.dx=0.02",
                "integrator.scheme=\"isph\"",
                "boundary.model=\"dynamic\"",
                "boundary.lennard-jones=",
                "physics.negative_pressure=\"clamp\"",
            ],
        );
        let (sh, nl) = s.shepard_with_neighbours().unwrap();
        let n = s.parts.n_fluid;
        let full: Vec<bool> = sh.iter().map(|v| *v >= 0.97).collect();
        let inner = |i: usize| nl.of(i).iter().all(|&j| full[j as usize]);
        let want = (0..n)
            .filter(|&i| inner(i))
            .map(|i| (sh[i] - 1.0).abs())
            .fold(0.0, f64::max);
        let left_out = (0..n).filter(|&i| full[i] && !inner(i)).count();
        let got = s.diagnostics(0.0).unwrap().density_error_max;
        println!("volume error {got:.3e} (expected {want:.3e}); {left_out} of {n} full supports left out");
        assert!(want > 1e-6 && left_out > 0);
        assert_eq!(got, want);
    }

    /// A state of `name` with the Verlet scheme and every fused term active: densities and
    /// fluid velocities perturbed.
    fn fused_state(name: &str, extra: &[&str]) -> Simulation {
        let mut sets = vec!["integrator.scheme=\"verlet\"".to_string()];
        sets.extend(extra.iter().map(|s| s.to_string()));
        let (scene, _) = Scene::load(name, &sets).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        assert!(s.fused_fn.is_some(), "{name} {extra:?}: no fused loop");
        for i in 0..s.parts.len() {
            let f = (i as f64 * 0.7).sin();
            s.parts.density[i] *= 1.0 + 0.01 * f;
            if i < s.parts.n_fluid {
                s.parts.velocity[i] = [0.3 * f, -0.2 * (i as f64 * 1.3).cos()];
            }
        }
        s
    }

    type RateSet = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<f64>);

    /// The rates by the fused pass, half-pair (`Some(true)`) or two-sided (`Some(false)`), or
    /// by the two passes (`None`).
    fn rates_by(s: &mut Simulation, half: Option<bool>) -> RateSet {
        s.fused_fn = half.and_then(|h| select_fused_as(&s.scene, h));
        s.evaluate_together().unwrap();
        (
            s.rates.accel.clone(),
            s.rates.visc.clone(),
            s.rates.drho.clone(),
        )
    }

    const FUSED_CASES: [(&str, &[&str]); 4] = [
        ("dam-break-dynamic", &[]),
        (
            "dam-break-dynamic",
            &[
                "physics.density_diffusion.model=\"molteni-colagrossi\"",
                "physics.density_diffusion.delta=0.1",
            ],
        ),
        (
            "dam-break-dynamic",
            &[
                "physics.density_diffusion.model=\"fourtakas\"",
                "physics.density_diffusion.delta=0.1",
            ],
        ),
        ("buchner", &["particles.dx=0.06"]),
    ];

    /// A fused evaluation's (and a momentum pass's) force time is its own pass less the
    /// neighbour time spent inside it, whatever neighbour time the run had accumulated
    /// before (here 1000 s, as after a long run: subtracting the total instead of the
    /// increment would leave 0).
    #[test]
    fn a_fused_evaluation_times_its_own_pass() {
        use std::time::{Duration, Instant};
        let (name, extra) = FUSED_CASES[0];
        let mut s = fused_state(name, extra);
        s.phases.neighbours = Duration::from_secs(1000);
        s.phases.forces = Duration::ZERO;
        let t0 = Instant::now();
        s.evaluate_together().unwrap();
        let wall = t0.elapsed();
        let inside = s.phases.neighbours - Duration::from_secs(1000);
        println!(
            "{name}: forces {:?}, neighbours inside {inside:?}, wall {wall:?}",
            s.phases.forces
        );
        assert!(s.phases.forces > Duration::ZERO, "no force time");
        assert!(s.phases.forces + inside <= wall, "more than the wall time");
        // The same for the momentum pass alone (`ensure_rates`, the other schemes' pass).
        s.phases.forces = Duration::ZERO;
        s.rates_valid = false;
        s.ensure_rates().unwrap();
        println!("momentum pass alone: forces {:?}", s.phases.forces);
        assert!(
            s.phases.forces > Duration::ZERO,
            "no force time in ensure_rates"
        );
    }

    /// The fused momentum-and-continuity pass of the Verlet scheme, two-sided, gives bitwise
    /// the rates of the momentum pass followed by the continuity pass at the same state, for
    /// each diffusion model it compiles and with free-slip extrapolated walls (the `buchner`
    /// scene), on a state with every term active.
    #[test]
    fn the_fused_pass_is_bitwise_the_two_passes() {
        for (name, extra) in FUSED_CASES {
            let mut s = fused_state(name, extra);
            let fused = rates_by(&mut s, Some(false));
            let two = rates_by(&mut s, None);
            let dmax = two.2.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            let vmax = two.1.iter().fold(0.0f64, |m, v| m.max(v[0].abs()));
            println!("{name} {extra:?}: max |dρ/dt| {dmax:e}, max |a_visc,x| {vmax:e}");
            assert!(dmax > 0.0 && vmax > 0.0, "{name}: a term was inactive");
            assert!(fused.0 == two.0, "{name} {extra:?}: acceleration differs");
            assert!(fused.1 == two.1, "{name} {extra:?}: viscous part differs");
            assert!(fused.2 == two.2, "{name} {extra:?}: dρ/dt differs");
        }
    }

    /// The largest difference between two rate sets relative to the largest magnitude of the
    /// second: (acceleration, viscous part, dρ/dt).
    fn rel_diff(a: &RateSet, b: &RateSet) -> [f64; 3] {
        fn rel(x: impl Iterator<Item = (f64, f64)>) -> f64 {
            let (mut d, mut m) = (0.0f64, 0.0f64);
            for (p, q) in x {
                d = d.max((p - q).abs());
                m = m.max(q.abs());
            }
            d / m
        }
        let flat = |v: &[[f64; 2]], w: &[[f64; 2]]| {
            v.iter()
                .zip(w)
                .flat_map(|(p, q)| [(p[0], q[0]), (p[1], q[1])])
                .collect::<Vec<_>>()
        };
        [
            rel(flat(&a.0, &b.0).into_iter()),
            rel(flat(&a.1, &b.1).into_iter()),
            rel(a.2.iter().copied().zip(b.2.iter().copied())),
        ]
    }

    /// The half-pair evaluation (each fluid–fluid pair once, for both particles; the default
    /// fused pass) gives the two-sided rates to round-off, in one chunk and in several (a
    /// chunk of 97 particles: the buffers of earlier chunks reach into later ones). The bound:
    /// the sums differ only in the order and grouping of their ~30 terms per particle (the
    /// mass applied after the unit-mass term), so by 30·2ε times the largest term; 1e-11 of
    /// the largest rate allows terms 300× the largest rate (a hydrostatic pressure sum
    /// cancels by about 10²). A term of the wrong sign or the wrong particle's mass on j's side
    /// makes the difference O(1).
    #[test]
    fn the_half_pair_pass_is_the_two_sided_pass_to_round_off() {
        for (name, extra) in FUSED_CASES {
            for chunk in [None, Some(97)] {
                let mut s = fused_state(name, extra);
                s.half_pairs.chunk = chunk;
                let half = rates_by(&mut s, Some(true));
                assert_eq!(s.half_pairs.fallbacks, 0, "{name}: fell back");
                let two = rates_by(&mut s, Some(false));
                let d = rel_diff(&half, &two);
                println!(
                    "{name} {extra:?} chunk {chunk:?} ({} fluid): relative difference a {:.1e}, a_visc {:.1e}, dρ/dt {:.1e}",
                    s.parts.n_fluid, d[0], d[1], d[2]
                );
                for (k, what) in ["acceleration", "viscous part", "dρ/dt"].iter().enumerate() {
                    assert!(
                        d[k] < 1e-11,
                        "{name} {extra:?} chunk {chunk:?}: {what} {:e}",
                        d[k]
                    );
                }
            }
        }
    }

    /// The half pass evaluates a row's pairs four at a time in lanes (`physics::half::LANES`,
    /// one AVX register where the build targets AVX; one at a time otherwise): its rates are
    /// those of the same pass with one pair at a time, and with four lanes as arrays, bit for
    /// bit, since each lane does the scalar operations in
    /// their order and the sums stay pair by pair. The cases: bounded dynamic walls without
    /// and with each diffusion model, the Buchner tank's free-slip walls (no viscous term
    /// with a wall lane), and each radial kernel (Wendland's w′/q in lanes, the others lane
    /// by lane); rows of any length, so every pack size from 1 to 4 of the last pack.
    #[test]
    fn the_half_pass_in_lanes_is_its_pairs_one_at_a_time_bit_for_bit() {
        let kernels: [&[&str]; 5] = [
            &["particles.kernel=\"wendland-c2\""],
            &["particles.kernel=\"cubic-spline\""],
            &["particles.kernel=\"quintic-spline\""],
            &["particles.kernel=\"lucy\""],
            &["particles.kernel=\"gaussian\""],
        ];
        let cases = FUSED_CASES
            .iter()
            .map(|(n, e)| (*n, e.to_vec()))
            .chain(kernels.iter().map(|k| ("dam-break-dynamic", k.to_vec())));
        for (name, extra) in cases {
            let mut s = fused_state(name, &extra);
            s.half_pairs.chunk = Some(97);
            let lanes = rates_by(&mut s, Some(true));
            s.half_pairs.lanes = Some(1);
            let one = rates_by(&mut s, Some(true));
            s.half_pairs.lanes = Some(4);
            let arrays = rates_by(&mut s, Some(true));
            assert_eq!(s.half_pairs.fallbacks, 0, "{name}: fell back");
            let bits = |r: &RateSet| -> Vec<u64> {
                r.0.iter()
                    .chain(&r.1)
                    .flat_map(|a| a.iter().map(|x| x.to_bits()))
                    .chain(r.2.iter().map(|x| x.to_bits()))
                    .collect()
            };
            let (a, b, c) = (bits(&lanes), bits(&one), bits(&arrays));
            let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
            let differ_arrays = c.iter().zip(&b).filter(|(x, y)| x != y).count();
            let nonzero = a.iter().filter(|&&x| f64::from_bits(x) != 0.0).count();
            println!(
                "{name} {extra:?}: {} fluid ({} lanes), {differ} of {} values differ from one \
                 pair at a time, {differ_arrays} with four lanes as arrays ({nonzero} nonzero)",
                s.parts.n_fluid,
                crate::physics::half::LANES,
                a.len()
            );
            assert!(
                nonzero > s.parts.n_fluid,
                "{name} {extra:?}: fewer nonzero rates than fluid particles (the wall particles' a is 0)"
            );
            assert_eq!(
                (differ, differ_arrays),
                (0, 0),
                "{name} {extra:?}: lanes and pairs one at a time differ"
            );
        }
    }

    /// The chunks' reach is found again only when the upper rows or the chunks change: kept
    /// (and the same bits) for a second evaluation on the same list; found again for another
    /// chunk length and after a rebuild of the list at moved positions, where it differs from
    /// the kept one (a stale reach would leave a chunk's buffer short of its partners: an
    /// index out of range, or the two-sided pass's rates missed).
    #[test]
    fn the_chunks_reach_is_kept_until_the_list_or_the_chunks_change() {
        let mut s = fused_state("dam-break-dynamic", FUSED_CASES[2].1);
        s.half_pairs.chunk = Some(97);
        let first = rates_by(&mut s, Some(true));
        let reach = s.half_pairs.chunk_reach().to_vec();
        assert_eq!(s.half_pairs.hi_kept, 0);
        // The reach by its definition, from the list's whole rows: one past the largest fluid
        // partner j > i of the chunk's particles, at least the chunk's end.
        let by_definition = |s: &Simulation, len: usize| -> Vec<usize> {
            let nf = s.parts.n_fluid;
            (0..nf.div_ceil(len))
                .map(|c| {
                    let (a, b) = (c * len, ((c + 1) * len).min(nf));
                    (a..b)
                        .flat_map(|i| s.nl.of(i).iter().map(move |&j| (i, j as usize)))
                        .filter(|&(i, j)| j > i && j < nf)
                        .map(|(_, j)| j + 1)
                        .fold(b, usize::max)
                })
                .collect()
        };
        assert_eq!(reach, by_definition(&s, 97));
        let again = rates_by(&mut s, Some(true));
        assert_eq!(s.half_pairs.hi_kept, 1, "the same list and chunks: kept");
        assert!(first == again);
        // Move the fluid (a shear of up to a spacing and a half), rebuild the list there.
        let dx = s.scene.particles.dx;
        for i in 0..s.parts.n_fluid {
            let y = s.parts.position[i][1];
            s.parts.position[i][0] += 1.5 * dx * (7.0 * y).sin();
        }
        let builds = s.verlet.builds;
        let moved = rates_by(&mut s, Some(true));
        assert!(s.verlet.builds > builds, "the list was not rebuilt");
        assert_eq!(s.half_pairs.hi_kept, 1, "a rebuilt list: found again");
        let new_reach = s.half_pairs.chunk_reach().to_vec();
        assert_eq!(new_reach, by_definition(&s, 97));
        let changed = reach.iter().zip(&new_reach).filter(|(a, b)| a != b).count();
        println!(
            "after the shear: {changed} of {} chunks reach elsewhere",
            reach.len()
        );
        assert!(
            changed > 0,
            "the shear must move some chunk's reach for this test to see it"
        );
        let two = rates_by(&mut s, Some(false));
        let d = rel_diff(&moved, &two);
        println!(
            "moved: half against two-sided {:.1e} {:.1e} {:.1e}",
            d[0], d[1], d[2]
        );
        assert!(d.iter().all(|&d| d < 1e-11));
        // Another chunk length on the same list, with as many chunks (3 200 fluid: 33 of
        // 97 or of 98 particles): found again.
        s.half_pairs.chunk = Some(98);
        let other = rates_by(&mut s, Some(true));
        assert_eq!(s.half_pairs.hi_kept, 1, "another chunk length: found again");
        assert_eq!(s.half_pairs.chunk_reach().len(), new_reach.len());
        assert_ne!(s.half_pairs.chunk_reach(), &new_reach[..]);
        assert_eq!(s.half_pairs.chunk_reach(), &by_definition(&s, 98)[..]);
        let two = rates_by(&mut s, Some(false));
        assert!(rel_diff(&other, &two).iter().all(|&d| d < 1e-11));
        // Two particles far apart in index swapped (particle 5 and 2 000): chunk 0's rows now
        // reach chunk 20's particles, and a chunk between them reaches only its own partners,
        // not the earlier rows' (which a scan from row 0 instead of the chunk's first would take).
        let p = &mut s.parts;
        p.position.swap(5, 2000);
        p.velocity.swap(5, 2000);
        p.density.swap(5, 2000);
        p.pressure.swap(5, 2000);
        p.mass.swap(5, 2000);
        let swapped = rates_by(&mut s, Some(true));
        let r = s.half_pairs.chunk_reach().to_vec();
        println!("swapped: reach of chunks 0, 1, 2: {:?}", &r[..3]);
        assert!(r[0] > 2000 && r[1] < 2000, "{:?}", &r[..3]);
        assert_eq!(r, by_definition(&s, 98));
        let two = rates_by(&mut s, Some(false));
        assert!(rel_diff(&swapped, &two).iter().all(|&d| d < 1e-11));
    }

    /// The half-pair pass with several chunks (97 particles each, 33 chunks for the 3 200
    /// fluid particles) gives the same bits on one thread and on two: the chunks' sums are in
    /// the order of their particles, the gather in chunk order, whatever thread runs them.
    #[test]
    fn the_half_pair_pass_is_bitwise_the_same_on_one_and_two_threads() {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut s = fused_state("dam-break-dynamic", FUSED_CASES[2].1);
                s.half_pairs.chunk = Some(97);
                let r = rates_by(&mut s, Some(true));
                assert_eq!(s.half_pairs.fallbacks, 0);
                // The busy share: the chunks' times fit in the loop's wall time on each of
                // the threads (a chunk is timed inside the loop, at most `threads` at once).
                let hp = &s.half_pairs;
                let share = hp.busy_total.as_secs_f64() / hp.capacity.as_secs_f64();
                println!(
                    "{threads} thread(s): the chunks kept them {:.1} % busy",
                    100.0 * share
                );
                assert!(hp.busy_total > std::time::Duration::ZERO && hp.busy_total <= hp.capacity);
                assert_eq!(hp.capacity, hp.wall_total * threads as u32);
                (r, rayon::current_num_threads())
            })
        };
        let ((one, t1), (two, t2)) = (run(1), run(2));
        let amax = one
            .0
            .iter()
            .fold(0.0f64, |m, a| m.max(a[0].abs().max(a[1].abs())));
        println!("{t1} and {t2} threads: 3200 fluid in chunks of 97, max |a| {amax:e}");
        assert_eq!((t1, t2), (1, 2));
        assert!(amax > 0.0);
        assert!(one == two, "the rates differ between one and two threads");
    }

    /// Where the particle order has degraded (the fluid particles shuffled), the chunks'
    /// buffers would span the whole fluid: the half-pair pass falls back to the two-sided one,
    /// counted, and gives its rates bit for bit.
    #[test]
    fn a_shuffled_order_falls_back_to_the_two_sided_pass() {
        let mut s = fused_state("dam-break-dynamic", &[]);
        s.half_pairs.chunk = Some(16);
        let n = s.parts.n_fluid;
        // A fixed permutation of the fluid particles: k → 7919·k mod n (n is not a multiple of
        // 7919, a prime), applied to every per-particle array.
        assert_ne!(n % 7919, 0);
        let perm: Vec<usize> = (0..n).map(|k| (7919 * k) % n).collect();
        let p = &mut s.parts;
        let shuffle = |v: &mut Vec<f64>| {
            *v = (0..v.len())
                .map(|k| if k < n { v[perm[k]] } else { v[k] })
                .collect()
        };
        shuffle(&mut p.density);
        shuffle(&mut p.pressure);
        shuffle(&mut p.mass);
        let sh2 = |v: &mut Vec<[f64; 2]>| {
            *v = (0..v.len())
                .map(|k| if k < n { v[perm[k]] } else { v[k] })
                .collect()
        };
        sh2(&mut p.position);
        sh2(&mut p.velocity);
        let half = rates_by(&mut s, Some(true));
        println!(
            "{n} fluid shuffled, chunk 16: {} evaluation(s), {} fallback(s)",
            s.half_pairs.evaluations, s.half_pairs.fallbacks
        );
        assert_eq!(s.half_pairs.fallbacks, 1);
        let two = rates_by(&mut s, Some(false));
        assert!(half == two, "the fallback is the two-sided pass");
    }

    /// The continuity pass at other positions than the list's (leapfrog's x^(n+½)) checks the
    /// Verlet list there: within s/2 of the build it is kept, beyond it is rebuilt at those
    /// positions, and the rate equals the one over a list built there from scratch.
    #[test]
    fn the_continuity_pass_rebuilds_the_verlet_list_where_it_evaluates() {
        let mut s = sim(&["particles.dx=0.05"]);
        let (builds, skin) = (s.phases.neighbour_builds, s.verlet.skin);
        assert!(skin > 0.0 && s.verlet.at == s.parts.position);
        let mut near = s.parts.position.clone();
        near[3][0] += 0.4 * skin;
        s.run_continuity(Some(&near));
        assert_eq!(s.phases.neighbour_builds, builds, "kept within s/2");
        let mut far = s.parts.position.clone();
        far[3][0] += 0.6 * skin;
        s.run_continuity(Some(&far));
        assert_eq!(s.phases.neighbour_builds, builds + 1, "rebuilt beyond s/2");
        assert!(s.verlet.at == far);
        let got = s.rates.drho.clone();
        // The same pass over a list built at `far` by a fresh simulation's search.
        s.verlet.invalidate();
        s.nl = find_neighbours(&s.domain, s.prm.h * 2.0, &far).unwrap();
        (s.continuity_fn)(&mut s, Some(&far));
        let fresh = s.rates.drho.clone();
        let scale = fresh.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(scale > 0.0);
        let worst = got
            .iter()
            .zip(&fresh)
            .map(|(a, b)| (a - b).abs() / scale)
            .fold(0.0, f64::max);
        println!("continuity over the rebuilt Verlet list vs an exact list: max diff / max |dρ/dt| {worst:.1e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// The adaptive step is the smallest of the three criteria (Monaghan 1992; SPEC §D): the
    /// CFL C h/(c + |v|), the force C_f √(h/|a|) and the viscous C_ν h²/ν. Each is made to bind
    /// in turn by raising its input, and the step must be that criterion's value.
    #[test]
    fn adaptive_dt_takes_the_binding_criterion() {
        let mut s = sim(&["particles.dx=0.1"]);
        let (h, ts) = (s.prm.h, s.params.clone());
        let c = s.eos.sound_speed(s.parts.density[0]);
        let (dt, lim) = s.adaptive_dt();
        assert_eq!(
            lim,
            Limiter::Cfl,
            "the drop at rest-density starts CFL-limited"
        );
        let v_max = s.parts.velocity[..s.parts.n_fluid]
            .iter()
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max);
        let c_max = max_sound_speed(&s);
        assert!((dt - ts.cfl * h / (c_max + v_max)).abs() <= 1e-15 * dt);
        // An acceleration at which the force criterion is 1/10 of the CFL step.
        let a = (ts.force * 10.0 * (c + v_max) / ts.cfl).powi(2) / h;
        s.rates.accel[3] = [0.6 * a, -0.8 * a];
        let (dt, lim) = s.adaptive_dt();
        eprintln!("force-limited: dt = {dt:.4e} s at |a| = {a:.3e} m/s²");
        assert_eq!(lim, Limiter::Force);
        assert!((dt - ts.force * (h / a).sqrt()).abs() <= 1e-12 * dt);
        // A viscosity whose criterion is below both.
        s.prm.nu = ts.viscous * h * h / (0.01 * dt);
        let (dtv, lim) = s.adaptive_dt();
        eprintln!(
            "viscous-limited: dt = {dtv:.4e} s at ν = {:.3e} m²/s",
            s.prm.nu
        );
        assert_eq!(lim, Limiter::Viscous);
        assert!((dtv - ts.viscous * h * h / s.prm.nu).abs() <= 1e-12 * dtv);
    }

    /// The implicit mode's Δt (no sound speed): C h/|v|max while the flow moves, the force
    /// criterion C_f √(h/|a|max) of the predicted acceleration otherwise. A uniform 10 m/s makes
    /// the CFL criterion bind; at rest only the force criterion (gravity) is left.
    #[test]
    fn implicit_dt_takes_the_flow_speed_then_the_force() {
        let mut s = super::scene_sim(
            "dam-break",
            &[
                "integrator.scheme=\"isph\"",
                "boundary.model=\"dynamic\"",
                "boundary.lennard-jones=",
                "particles.dx=0.02",
            ],
        );
        let mut scheme = crate::sim::build_scheme(&s.scene);
        let (h, cfl, force) = (s.prm.h, s.params.cfl, s.params.force);
        for i in 0..s.parts.n_fluid {
            s.parts.velocity[i] = [6.0, -8.0];
        }
        let (dt, lim) = scheme.dt_limit(&mut s).unwrap();
        eprintln!("moving at 10 m/s: dt = {dt:.4e} s ({})", lim.as_str());
        assert_eq!(lim, Limiter::Cfl);
        assert!((dt - cfl * h / 10.0).abs() <= 1e-14 * dt, "{dt}");
        // Moving so slowly that the CFL step, C_f √h, lies between the force step C_f √(h/|a|)
        // and C_f √(h |a|) (|a| ≥ g > 1 m/s²): the force criterion must bind, by its own value.
        let slow = cfl * h.sqrt() / force;
        for i in 0..s.parts.n_fluid {
            s.parts.velocity[i] = [slow, 0.0];
        }
        let (dt, lim) = scheme.dt_limit(&mut s).unwrap();
        eprintln!("at {slow:.3e} m/s: dt = {dt:.4e} s ({})", lim.as_str());
        assert_eq!(lim, Limiter::Force);
        assert!(dt <= force * (h / 9.81).sqrt() * (1.0 + 1e-9), "{dt}");
        for i in 0..s.parts.n_fluid {
            s.parts.velocity[i] = [0.0, 0.0];
        }
        let (dt, lim) = scheme.dt_limit(&mut s).unwrap();
        eprintln!("at rest: dt = {dt:.4e} s ({})", lim.as_str());
        assert_eq!(lim, Limiter::Force);
        assert!(dt.is_finite() && dt <= force * (h / 9.81).sqrt() * (1.0 + 1e-9));
        // A viscosity whose criterion C_ν h²/ν is a tenth of the force step.
        let viscous = s.params.viscous;
        s.prm.nu = viscous * h * h / (0.1 * dt);
        let (dtv, lim) = scheme.dt_limit(&mut s).unwrap();
        eprintln!("viscous: dt = {dtv:.4e} s at ν = {:.3e} m²/s", s.prm.nu);
        assert_eq!(lim, Limiter::Viscous);
        assert!(
            (dtv - viscous * h * h / s.prm.nu).abs() <= 1e-12 * dtv,
            "{dtv}"
        );
    }

    /// The stability hint names the adaptive step's coefficients above 0.4 only where they
    /// set the step: not under a fixed Δt, not in the implicit mode (its own criteria).
    #[test]
    fn coefficients_above_the_stable_range_only_for_the_adaptive_explicit_step() {
        let hint = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let (scene, _) = Scene::load("dam-break", &sets).unwrap();
            Simulation::new(scene)
                .unwrap()
                .coefficients_above_stable_range()
        };
        let adaptive = hint(&["particles.dx=0.02", "time.cfl=0.5"]);
        assert_eq!(adaptive.len(), 1, "{adaptive:?}");
        assert!(adaptive[0].contains("time.cfl"), "{adaptive:?}");
        assert!(hint(&["particles.dx=0.02", "time.cfl=0.5", "time.dt=1e-5"]).is_empty());
        assert!(hint(&[
            "particles.dx=0.02",
            "time.cfl=0.5",
            "integrator.scheme=\"isph\"",
            "boundary.model=\"dynamic\"",
            "boundary.lennard-jones=",
        ])
        .is_empty());
        assert!(hint(&["particles.dx=0.02"]).is_empty());
    }

    /// The set-up warns when c0 is below 10 × the free-fall speed √(2gH) (Monaghan 1994's
    /// weak-compressibility rule), H the column's height (0.2 m less dx between the particle
    /// centres): 10√(2g · 0.195) = 19.56 m/s, so c0 = 19 warns and the scene's 20 does not.
    #[test]
    fn the_sound_speed_warning_follows_the_free_fall_speed() {
        let warns = |c0: &str| {
            let sets = vec!["particles.dx=0.005".to_string(), format!("fluid.c0={c0}")];
            let (scene, _) = Scene::load("dam-break", &sets).unwrap();
            crate::sim::build_particles(&scene)
                .unwrap()
                .warnings
                .iter()
                .any(|w| w.contains("fluid.c0"))
        };
        assert!(warns("19.0"));
        assert!(!warns("20.0"));
        // An initial velocity (−3, 4) m/s, |v| = 5 above the free-fall speed: the bound is
        // 10|v| = 50 m/s.
        let warns_moving = |c0: f64| {
            let (mut scene, _) = Scene::load("dam-break", &["particles.dx=0.005".into()]).unwrap();
            scene.fluid.c0 = c0;
            scene.blocks[0].velocity = vec!["-3".into(), "4".into()];
            crate::sim::build_particles(&scene)
                .unwrap()
                .warnings
                .iter()
                .any(|w| w.contains("fluid.c0") && w.contains("5.000 m/s"))
        };
        assert!(warns_moving(49.0));
        assert!(!warns_moving(51.0));
    }

    /// The Lennard-Jones strength defaults to D = 5 g H (Monaghan 1994) with H the fluid column
    /// of the scene (the dam break's block: 0.2 m). Read back from the built walls' force on one
    /// particle at distance d < r0 straight above a bottom wall point (the next points, dx/2
    /// along, lie beyond r0 = dx/2): a_y = D[(r0/d)^4 − (r0/d)^2]/d.
    #[test]
    fn lennard_jones_strength_defaults_to_five_g_h() {
        let (scene, _) = Scene::load("dam-break", &[]).unwrap();
        let column = scene.blocks[0].hi[1] - scene.blocks[0].lo[1];
        let (dx, g) = (scene.particles.dx, scene.gravity_magnitude());
        let s = Simulation::new(scene.clone()).unwrap();
        let (lo, hi) = (
            [scene.domain.lo[0], scene.domain.lo[1]],
            [scene.domain.hi[0], scene.domain.hi[1]],
        );
        let wall = crate::boundary::box_wall_points(lo, hi, 0.5 * dx)
            .into_iter()
            .filter(|p| p[1] == lo[1])
            .min_by(|a, b| (a[0] - 0.25).abs().total_cmp(&(b[0] - 0.25).abs()))
            .unwrap();
        let r0 = 0.5 * dx;
        let d = 0.6 * r0;
        let mut one = crate::particles::Particles::<2>::default();
        one.push(
            crate::particles::Kind::Fluid,
            [wall[0], wall[1] + d],
            [0.0; 2],
            1000.0,
            1.0,
        );
        let mut accel = vec![[0.0; 2]];
        s.boundary.add_forces(&one, &mut accel);
        let q = r0 / d;
        let strength = accel[0][1] * d / (q.powi(4) - q.powi(2));
        eprintln!(
            "Lennard-Jones D = {strength:.6} m²/s² against 5 g H = {:.6}",
            5.0 * g * column
        );
        assert!(accel[0][0].abs() <= 1e-9 * accel[0][1].abs());
        assert!((strength - 5.0 * g * column).abs() <= 1e-12 * strength);
    }

    /// Variable h (`physics.variable_h`): after an evaluation every fluid particle's h_i, ρ_i and
    /// Ω_i satisfy their definitions (Springel & Hernquist 2002; Price 2012), checked by brute
    /// force over all particles, apart from `solve_h`'s neighbour list: Σ_j m_j W(r_ij, h_i) =
    /// m_i (η/h_i)^d = ρ_i to Newton's tolerance, Ω_i = 1 + h_i/(d ρ_i) Σ_j m_j ∂W/∂h. The drop's
    /// free surface starts far from the constraint (fewer neighbours), so h must move there.
    #[test]
    fn variable_h_satisfies_its_constraint_at_every_particle() {
        use crate::kernel::{CubicSpline, Kernel};
        let s = sim(&[
            "physics.variable_h=true",
            "physics.density=\"summation\"",
            "particles.kernel=\"cubic-spline\"",
        ]);
        let k = CubicSpline;
        let eta = s.params.h_dx;
        let (p, n) = (&s.parts, s.parts.n_fluid);
        let (mut worst_sum, mut worst_omega, mut moved) = (0.0f64, 0.0f64, 0.0f64);
        let h0 = eta * s.scene.particles.dx;
        for i in 0..n {
            let hi = s.hs[i];
            let (mut sum, mut dsum) = (0.0, 0.0);
            for j in 0..p.len() {
                let x = s.domain.separation(&p.position[i], &p.position[j]);
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                sum += p.mass[j] * Kernel::<2>::value(&k, &x, r, hi);
                dsum += p.mass[j] * Kernel::<2>::dw_dh(&k, &x, r, hi);
            }
            let target = p.mass[i] * (eta / hi).powi(2);
            worst_sum = worst_sum
                .max(((sum - target) / target).abs())
                .max(((p.density[i] - target) / target).abs());
            let omega = 1.0 + hi / (2.0 * p.density[i]) * dsum;
            worst_omega = worst_omega.max((s.omega[i] - omega).abs());
            moved = moved.max((hi - h0).abs() / h0);
        }
        println!(
            "{n} fluid particles: max |Σ m W(h_i) − m (η/h_i)²| / ρ = {worst_sum:.2e}, \
             max |Ω − Ω(def)| = {worst_omega:.2e}, max |h_i − η dx| / η dx = {moved:.3}"
        );
        assert!(moved > 0.05, "h did not move from its start: {moved}");
        // Newton converges quadratically from a start within 10–20 % of the root: a handful of
        // iterations, at least one, never the cap.
        let its = s.phases.h_newton_max;
        println!("most Newton iterations of one h: {its}");
        assert!(
            (1..crate::physics::rates::H_NEWTON_CAP).contains(&its),
            "{its} Newton iterations"
        );
        // The evaluation's own search is counted in the phase split `verisph run` prints.
        assert!(
            s.phases.neighbour_builds >= 1,
            "{}",
            s.phases.neighbour_builds
        );
        // Newton stops at |Δh/h| < 1e-12; the density's sensitivity to h is O(d): 1e-10.
        assert!(worst_sum < 1e-10, "{worst_sum:e}");
        assert!(worst_omega < 1e-10, "{worst_omega:e}");
    }

    /// A point beyond any side of a closed tank is outside it, a point inside is not (the
    /// counting mode's put-back and the guard read this).
    #[test]
    fn a_point_beyond_any_side_of_the_tank_is_outside() {
        let (scene, _) =
            Scene::load("hydrostatic-tank", &["particles.dx=0.05".to_string()]).unwrap();
        let s = Simulation::new(scene).unwrap();
        let (lo, hi) = s.tank;
        let mid = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        assert!(!s.is_outside(mid));
        for a in 0..2 {
            for (edge, out) in [(lo[a], -1e-9), (hi[a], 1e-9)] {
                let mut x = mid;
                x[a] = edge + out;
                assert!(s.is_outside(x), "{x:?} beyond the tank {lo:?}–{hi:?}");
                x[a] = edge - out;
                assert!(!s.is_outside(x), "{x:?} inside the tank {lo:?}–{hi:?}");
            }
        }
    }

    /// The fused pass is compiled for DualSPHysics' set only (continuity density, constant h,
    /// the symmetric pressure form, artificial viscosity, no laminar viscosity): a scene that
    /// leaves the set in any one of the five takes the two passes (`select_fused` is None),
    /// with half pairs or not.
    #[test]
    fn the_fused_pass_is_selected_only_for_its_set() {
        use crate::scene::LaminarViscositySpec;
        let (base, _) = Scene::load("dam-break", &[]).unwrap();
        for half in [true, false] {
            assert!(
                select_fused_as(&base, half).is_some(),
                "the dam break's own set"
            );
            let mut off: Vec<(&str, Scene)> = Vec::new();
            let mut s = base.clone();
            s.physics.variable_h = true;
            off.push(("variable h", s));
            let mut s = base.clone();
            s.physics.density = DensityMode::Summation;
            off.push(("summation density", s));
            let mut s = base.clone();
            s.physics.pressure = PressureFormName::PrintedD2;
            off.push(("printed (D.2) pressure", s));
            let mut s = base.clone();
            s.physics.artificial_viscosity = None;
            off.push(("no artificial viscosity", s));
            let mut s = base.clone();
            s.physics.laminar_viscosity = Some(LaminarViscositySpec { nu: 1e-6 });
            off.push(("laminar viscosity", s));
            for (what, s) in &off {
                assert!(select_fused_as(s, half).is_none(), "{what} (half = {half})");
            }
        }
    }

    /// Gravity adds g, both components, to every fluid particle's acceleration and nothing to
    /// the walls'. Tilted (g_x ≠ 0), since every built-in scene has g_x = 0, where `+= g_x`
    /// and `-= g_x` agree.
    #[test]
    fn gravity_adds_both_components_to_the_fluid_only() {
        let (scene, _) =
            Scene::load("hydrostatic-tank", &["particles.dx=0.05".to_string()]).unwrap();
        let mut s = Simulation::new(scene).unwrap();
        s.gravity = [1.5, -9.75];
        let n = s.parts.len();
        s.rates.accel = vec![[0.25, 0.5]; n];
        add_gravity(&mut s);
        let nf = s.parts.n_fluid;
        assert!(nf > 0 && nf < n, "{nf} fluid of {n}");
        for (i, a) in s.rates.accel.iter().enumerate() {
            let want = if i < nf { [1.75, -9.25] } else { [0.25, 0.5] };
            assert_eq!(*a, want, "particle {i} (fluid: {})", i < nf);
        }
    }

    /// A point that left the catenary well over its rim (beyond the half-width, above the
    /// curve's continuation, inside the domain's box) is outside; one just inside the rim above
    /// the curve is not.
    /// The Δt limit reads |v| and |a| of the fluid only (a wall particle's are the wall's
    /// motion, not the flow's) and c(ρ) of every particle: a wall particle's speed and
    /// acceleration leave it bit for bit, a fluid particle's or a wall particle's density move it.
    #[test]
    fn the_step_limit_reads_the_fluid_speed_and_every_sound_speed() {
        let mut s = scene_sim("dam-break-dynamic", &["particles.dx=0.1"]);
        s.ensure_rates().unwrap();
        let n = s.parts.n_fluid;
        assert!(s.parts.len() > n);
        let base = s.adaptive_dt().0;
        let mut t = s.parts.clone();
        t.velocity[n] = [300.0, -400.0];
        std::mem::swap(&mut s.parts, &mut t);
        s.rates.accel[n] = [1e9, 1e9];
        assert_eq!(
            s.adaptive_dt().0.to_bits(),
            base.to_bits(),
            "a wall's motion"
        );
        s.rates.accel[n] = [0.0, 0.0];
        std::mem::swap(&mut s.parts, &mut t);
        let moved = |s: &mut Simulation, f: &dyn Fn(&mut Particles<2>)| {
            let mut t = s.parts.clone();
            f(&mut t);
            std::mem::swap(&mut s.parts, &mut t);
            let dt = s.adaptive_dt().0;
            std::mem::swap(&mut s.parts, &mut t);
            dt
        };
        let fluid_v = moved(&mut s, &|p| p.velocity[n - 1] = [30.0, -40.0]);
        let wall_rho = moved(&mut s, &|p| p.density[n] *= 1.5);
        println!("Δt {base:.4e}; a fluid particle at 50 m/s: {fluid_v:.4e}; a wall particle at 1.5 ρ: {wall_rho:.4e}");
        assert!(fluid_v < base && wall_rho < base);
    }

    /// The guard's one-pass screen flags exactly the states its checks report (so skipping
    /// them when it flags nothing skips nothing): one value at a time made non-finite, moved
    /// beyond each side, below the catenary or over its rim, or its density out of the band,
    /// for a fluid particle and a wall particle (whose position and density the checks do
    /// not bound), on a bounded, a periodic and a catenary scene.
    #[test]
    fn the_guards_one_pass_flags_exactly_what_its_checks_report() {
        let reported = |s: &Simulation| {
            (0..s.parts.len()).any(|i| {
                s.not_finite(i)
                    || (i < s.parts.n_fluid && (s.is_outside(s.parts.position[i]) || s.off_band(i)))
            })
        };
        let (mut flagged, mut cases) = (0, 0);
        for (name, sets) in [
            ("dam-break", &["particles.dx=0.1"][..]),
            ("taylor-green", &["particles.dx=0.1"][..]),
            ("catenary-n4", &[][..]),
        ] {
            let mut s = scene_sim(name, sets);
            assert!(!s.any_flagged() && !reported(&s), "{name} as set up");
            let (lo, hi) = s.tank;
            let band = s.params.density_band;
            let n = s.parts.n_fluid;
            let mut who = vec![n / 2];
            if s.parts.len() > n {
                who.push(n);
            }
            for &i in &who {
                for what in 0..29 {
                    let mut t = s.parts.clone();
                    match what {
                        0..=1 => t.position[i][what] = f64::NAN,
                        2..=3 => t.velocity[i][what - 2] = f64::INFINITY,
                        4 => t.density[i] = f64::NAN,
                        5..=6 => t.position[i][what - 5] = lo[what - 5] - 1e-9,
                        7..=8 => t.position[i][what - 7] = hi[what - 7] + 1e-9,
                        9 => t.density[i] = band[1] * 1.001 * s.eos.rho0,
                        10 => t.density[i] = band[0] * 0.999 * s.eos.rho0,
                        11 => t.density[i] = band[1] * 0.999 * s.eos.rho0,
                        12 => t.position[i][1] = f64::NEG_INFINITY,
                        13 => t.velocity[i][0] = -f64::INFINITY,
                        14 => t.position[i] = [0.5 * (lo[0] + hi[0]), lo[1] + 1e-9],
                        // On a side exactly: inside (the checks are strict).
                        17..=18 => t.position[i][what - 17] = lo[what - 17],
                        19..=20 => t.position[i][what - 19] = hi[what - 19],
                        // Two checks failing at once (an infinite coordinate is also beyond
                        // a side; an infinite density also outside the band).
                        21..=22 => t.position[i][what - 21] = f64::NEG_INFINITY,
                        23..=24 => t.position[i][what - 23] = f64::INFINITY,
                        25 => t.density[i] = f64::INFINITY,
                        26 => t.density[i] = f64::NEG_INFINITY,
                        // On the band's ends exactly: inside (strict), where ρ/ρ0 is the end.
                        27..=28 => {
                            let end = band[what - 27];
                            if (end * s.eos.rho0) / s.eos.rho0 != end {
                                continue;
                            }
                            t.density[i] = end * s.eos.rho0;
                        }
                        15 => match s.catenary {
                            Some(c) => t.position[i] = [0.0, c.f(0.0) - 1e-6],
                            None => continue,
                        },
                        _ => match s.catenary {
                            Some(c) => {
                                let xr = c.half_width() * (1.0 + 1e-3);
                                t.position[i] = [xr, c.f(xr) + 1e-6];
                            }
                            None => continue,
                        },
                    }
                    std::mem::swap(&mut s.parts, &mut t);
                    let (screen, checks) = (s.any_flagged(), reported(&s));
                    assert_eq!(screen, checks, "{name}, particle {i}, case {what}");
                    cases += 1;
                    flagged += screen as usize;
                    std::mem::swap(&mut s.parts, &mut t);
                }
            }
        }
        println!("guard screen: {flagged} of {cases} perturbed states flagged, each as its checks report");
        assert!(flagged > 20 && flagged < cases, "{flagged} of {cases}");
    }

    #[test]
    fn a_point_over_the_catenary_rim_is_outside() {
        let (scene, _) = Scene::load("catenary-n4", &[]).unwrap();
        let s = Simulation::new(scene).unwrap();
        let c = s.catenary.expect("the well's catenary");
        let (lo, hi) = s.tank;
        for side in [-1.0, 1.0] {
            let x = side * c.half_width() * (1.0 + 1e-3);
            let over = [x, c.f(x) + 1e-6];
            println!(
                "half-width {}, over the rim at {over:?}, tank {lo:?}–{hi:?}",
                c.half_width()
            );
            assert!(over[1] < hi[1] && over[0] > lo[0] && over[0] < hi[0]);
            assert!(s.is_outside(over), "{over:?} is over the rim");
            let x = side * c.half_width() * (1.0 - 1e-3);
            assert!(!s.is_outside([x, c.f(x) + 1e-6]), "{x} is inside the rim");
        }
    }
}
