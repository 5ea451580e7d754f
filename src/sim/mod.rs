//! The explicit weakly compressible driver: set-up from a [`Scene`], the time-step control,
//! the integrators, the stability guard and the output cadence.
//!
//! The rate evaluation (neighbours → density → pressure → pair loop → gravity → walls → XSPH)
//! is chosen once at set-up as a monomorphised function for the scene's kernel, pressure form
//! and enabled terms ([`select_rates`]); the step loop calls it through one function pointer.

mod setup;

pub use setup::build_particles;

use crate::boundary::Boundary;
use crate::diagnostics::{self, Row};
use crate::error::{Error, Result};
use crate::kernel::{Kernel, RadialKernel};
use crate::neighbours::{find_neighbours, Domain, NeighbourList};
use crate::output::{self, Frame};
use crate::particles::Particles;
use crate::physics::rates::{
    continuity_rate, pair_rates, pair_rates_gradh, solve_h, summation_density, xsph, Rates,
};
use crate::physics::{
    PairParams, PressureForm, PressureFormName, Printed242, PrintedD2, Symmetric, Tait,
};
use crate::scene::{DensityMode, Scene, Scheme};

use std::path::{Path, PathBuf};

type RatesFn = fn(&mut Simulation) -> Result<()>;
/// dρ/dt at the given positions (None: the current ones) and the current velocities.
type ContinuityFn = fn(&mut Simulation, Option<&[[f64; 2]]>);

/// Which criterion set the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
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
    pub h: f64,
    pub t: f64,
    pub step: u64,
    pub rates: Rates<2>,
    pub xsph: Vec<[f64; 2]>,
    pub dissipated: f64,
    pub nl: NeighbourList,
    pub boundary: Box<dyn Boundary>,
    rates_fn: RatesFn,
    continuity_fn: ContinuityFn,
    pub(crate) rates_valid: bool,
    half: Vec<[f64; 2]>,
    dt_first: Option<f64>,
    /// Ratio of the step taken to the adaptive CFL limit, for the instability report.
    last_cfl_ratio: f64,
    scratch: Vec<f64>,
    /// Per-particle smoothing lengths and grad-h factors Ω (variable h only).
    pub hs: Vec<f64>,
    pub omega: Vec<f64>,
    pub warnings: Vec<String>,
    /// The catenary well, when the walls are one: its crossing is a penetration.
    pub catenary: Option<crate::geometry::catenary::Catenary>,
    /// Fluid particles that have crossed a wall at least once (counting mode of the guard).
    pub crossed: Vec<bool>,
    /// The implicit mode's state (`integrator.scheme = "isph"`).
    pub isph: Option<crate::implicit::IsphState>,
    isph_fn: Option<crate::implicit::IsphFn>,
}

fn rates_impl<K, P, const AV: bool, const LV: bool, const SUM: bool>(
    sim: &mut Simulation,
) -> Result<()>
where
    K: RadialKernel,
    P: PressureForm,
{
    let k = K::default();
    let radius = Kernel::<2>::support_radius(&k, sim.h);
    sim.nl = find_neighbours(&sim.domain, radius, &sim.parts.position)
        .map_err(|e| unstable_from(sim, e))?;
    if SUM {
        summation_density(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            sim.h,
            &mut sim.scratch,
        );
        sim.boundary
            .add_density(&sim.parts, &sim.nl, &mut sim.scratch);
        std::mem::swap(&mut sim.parts.density, &mut sim.scratch);
    }
    update_pressure(&mut sim.parts, &sim.eos);
    pair_rates::<K, P, AV, LV, 2>(
        &k,
        &sim.parts,
        &sim.nl,
        &sim.domain,
        &sim.eos,
        &sim.prm,
        &mut sim.rates,
    );
    sim.boundary
        .add_rates(&sim.parts, &sim.nl, &sim.eos, &mut sim.rates);
    add_gravity(sim);
    sim.boundary.add_forces(&sim.parts, &mut sim.rates.accel);
    if let Some(eps) = sim.scene.physics.xsph {
        xsph(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            sim.h,
            eps,
            &mut sim.xsph,
        );
    }
    Ok(())
}

/// Gravity on the fluid particles (skipped when there is none).
fn add_gravity(sim: &mut Simulation) {
    if sim.gravity != [0.0, 0.0] {
        let g = sim.gravity;
        for a in sim.rates.accel[..sim.parts.n_fluid].iter_mut() {
            a[0] += g[0];
            a[1] += g[1];
        }
    }
}

/// Fluid pressure from the EOS; wall particles with the non-negative wall pressure.
fn update_pressure(parts: &mut Particles<2>, eos: &Tait) {
    let n = parts.n_fluid;
    for (i, (p, rho)) in parts.pressure.iter_mut().zip(&parts.density).enumerate() {
        *p = if i < n {
            eos.pressure(*rho)
        } else {
            eos.wall_pressure(*rho)
        };
    }
}

/// The variable-h rate evaluation: search at the largest h, solve (h_i, ρ_i, Ω_i), pressure,
/// grad-h momentum, gravity.
fn rates_gradh_impl<K: RadialKernel, const AV: bool, const LV: bool>(
    sim: &mut Simulation,
) -> Result<()> {
    let k = K::default();
    let eta = sim.scene.particles.h_dx;
    let mut radius = 1.05 * K::SUPPORT * sim.hs.iter().copied().fold(0.0, f64::max);
    for _ in 0..5 {
        sim.nl = find_neighbours(&sim.domain, radius, &sim.parts.position)
            .map_err(|e| unstable_from(sim, e))?;
        let mut h = std::mem::take(&mut sim.hs);
        let mut om = std::mem::take(&mut sim.omega);
        solve_h(
            &k,
            &sim.parts,
            &sim.nl,
            &sim.domain,
            eta,
            &mut h,
            &mut sim.scratch,
            &mut om,
        );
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

fn continuity_impl<K: RadialKernel>(sim: &mut Simulation, at: Option<&[[f64; 2]]>) {
    let k = K::default();
    let pos = at.unwrap_or(&sim.parts.position);
    continuity_rate(
        &k,
        pos,
        &sim.parts.velocity,
        &sim.parts.mass,
        &sim.nl,
        &sim.domain,
        sim.h,
        &mut sim.rates.drho,
    );
    sim.boundary
        .add_continuity(pos, &sim.parts, &sim.nl, &mut sim.rates.drho);
}

fn pick_continuity<K: RadialKernel>(_k: K) -> ContinuityFn {
    continuity_impl::<K>
}

pub(crate) fn unstable_from(sim: &Simulation, e: Error) -> Error {
    match e {
        Error::OutsideDomain { particle, position, domain } => Error::Unstable(Box::new(Instability {
            step: sim.step,
            t: sim.t,
            particles: vec![particle],
            quantity: "position".into(),
            value: position,
            cause: format!("the particle left the search domain {domain}: it crossed a wall or the flow blew up"),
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
    match (av, lv, sum) {
        (false, false, false) => rates_impl::<K, P, false, false, false>,
        (false, false, true) => rates_impl::<K, P, false, false, true>,
        (false, true, false) => rates_impl::<K, P, false, true, false>,
        (false, true, true) => rates_impl::<K, P, false, true, true>,
        (true, false, false) => rates_impl::<K, P, true, false, false>,
        (true, false, true) => rates_impl::<K, P, true, false, true>,
        (true, true, false) => rates_impl::<K, P, true, true, false>,
        (true, true, true) => rates_impl::<K, P, true, true, true>,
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
fn select_rates(s: &Scene) -> RatesFn {
    if s.physics.variable_h {
        return crate::with_kernel!(s.particles.kernel, k => pick_gradh(k, s));
    }
    crate::with_kernel!(s.particles.kernel, k => pick_pressure(k, s))
}

impl Simulation {
    pub fn new(scene: Scene) -> Result<Self> {
        let built = build_particles(&scene)?;
        let scene_catenary = scene.boundary.catenary.as_ref().map(|c| c.curve());
        let h = scene.h();
        let mut eos = Tait::new(scene.fluid.rho0, scene.fluid.c0, scene.fluid.gamma);
        eos.clamp = scene.physics.negative_pressure == crate::scene::NegativePressure::Clamp;
        eos.background = scene.fluid.background_pressure;
        let mut gravity = [0.0; 2];
        for (a, g) in scene.physics.gravity.iter().enumerate().take(2) {
            gravity[a] = *g;
        }
        let prm = setup::pair_params(&scene);
        let n = built.parts.len();
        let mut rates = Rates::default();
        rates.resize(n);
        let mut sim = Simulation {
            rates_fn: select_rates(&scene),
            continuity_fn: crate::with_kernel!(scene.particles.kernel, k => pick_continuity(k)),
            half: vec![[0.0; 2]; n],
            scene,
            parts: built.parts,
            domain: built.domain,
            tank: built.tank,
            eos,
            prm,
            gravity,
            h,
            t: 0.0,
            step: 0,
            rates,
            xsph: vec![[0.0; 2]; n],
            dissipated: 0.0,
            nl: NeighbourList::default(),
            boundary: built.boundary,
            rates_valid: false,
            dt_first: None,
            last_cfl_ratio: 0.0,
            scratch: vec![0.0; n],
            hs: vec![h; n],
            omega: vec![1.0; n],
            warnings: built.warnings,
            catenary: scene_catenary,
            crossed: vec![false; n],
            isph: None,
            isph_fn: None,
        };
        if sim.scene.integrator.scheme == Scheme::Isph {
            use crate::boundary::mirror::{Mirror, Rule, Shape};
            use crate::scene::BoundaryModel;
            let sc = &sim.scene;
            let radius = sc.particles.kernel.support() * h;
            let rule = match sc.boundary.model {
                BoundaryModel::Ghost => Some(Rule::Ghost { free_slip: true }),
                BoundaryModel::Ferrari | BoundaryModel::Catenary => Some(Rule::Ferrari),
                _ => None,
            };
            let mirror = match rule {
                None => None,
                Some(rule) => {
                    let (lo, hi) = sim.tank;
                    let shape = match &sc.boundary.catenary {
                        None => Shape::Box { lo, hi },
                        Some(spec) => Shape::curve(
                            spec.curve(),
                            spec.spacing.unwrap_or(0.5 * sc.particles.dx),
                            &sim.domain,
                            radius,
                        )?,
                    };
                    Some(Mirror {
                        rule,
                        shape,
                        radius,
                    })
                }
            };
            let spec = sc.integrator.isph.clone().unwrap_or_default();
            let lv = sc.physics.laminar_viscosity.is_some();
            let av = sc.physics.artificial_viscosity.is_some();
            sim.isph_fn = Some(
                crate::with_kernel!(sc.particles.kernel, k => crate::implicit::pick(k, av, lv)),
            );
            sim.isph = Some(crate::implicit::IsphState::new(spec, mirror));
            for i in 0..sim.parts.n_fluid {
                sim.parts.density[i] = sim.eos.rho0;
            }
        }
        update_pressure(&mut sim.parts, &sim.eos);
        Ok(sim)
    }

    /// Evaluate the rates at the current state if they are stale.
    pub fn ensure_rates(&mut self) -> Result<()> {
        if !self.rates_valid {
            (self.rates_fn)(self)?;
            self.rates_valid = true;
        }
        Ok(())
    }

    /// The adaptive step and its limiter (from the current rates), ignoring a fixed dt.
    pub fn adaptive_dt(&self) -> (f64, Limiter) {
        let n = self.parts.n_fluid;
        let c_max = self
            .parts
            .density
            .iter()
            .map(|&r| self.eos.sound_speed(r))
            .fold(0.0, f64::max);
        let v_max = self.parts.velocity[..n]
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
            .fold(0.0, f64::max);
        let a_max = self.rates.accel[..n]
            .iter()
            .map(|a| (a[0] * a[0] + a[1] * a[1]).sqrt())
            .fold(0.0, f64::max);
        let ts = &self.scene.time;
        let mut best = (ts.cfl * self.h / (c_max + v_max), Limiter::Cfl);
        if a_max > 0.0 {
            let f = ts.force * (self.h / a_max).sqrt();
            if f < best.0 {
                best = (f, Limiter::Force);
            }
        }
        if self.prm.nu > 0.0 {
            let v = ts.viscous * self.h * self.h / self.prm.nu;
            if v < best.0 {
                best = (v, Limiter::Viscous);
            }
        }
        best
    }

    fn cause(&self) -> String {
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
    fn kick(&mut self, dt: f64) {
        let n = self.parts.n_fluid;
        let mut work = 0.0;
        for i in 0..n {
            let a = self.rates.accel[i];
            let av = self.rates.visc[i];
            let v = &mut self.parts.velocity[i];
            let dv = [dt * a[0], dt * a[1]];
            let vm = [v[0] + 0.5 * dv[0], v[1] + 0.5 * dv[1]];
            work += self.parts.mass[i] * (vm[0] * av[0] + vm[1] * av[1]) * dt;
            v[0] += dv[0];
            v[1] += dv[1];
        }
        self.dissipated -= work;
    }

    fn drift(&mut self, dt: f64) {
        let n = self.parts.n_fluid;
        let xs = self.scene.physics.xsph.is_some();
        for i in 0..n {
            let v = self.parts.velocity[i];
            let c = if xs { self.xsph[i] } else { [0.0; 2] };
            let x = &mut self.parts.position[i];
            x[0] += dt * (v[0] + c[0]);
            x[1] += dt * (v[1] + c[1]);
        }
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

    fn evolve_density(&mut self, dt: f64) {
        if self.scene.physics.density == DensityMode::Continuity {
            for (r, d) in self.parts.density.iter_mut().zip(&self.rates.drho) {
                *r += dt * d;
            }
        }
    }

    /// One step of at most `dt_cap`; returns the step taken and its limiter.
    pub fn step(&mut self, dt_cap: f64) -> Result<(f64, Limiter)> {
        if let Some(f) = self.isph_fn {
            return f(self, dt_cap);
        }
        self.ensure_rates()?;
        let (dt_adapt, lim_adapt) = self.adaptive_dt();
        let (mut dt, mut lim) = match self.scene.time.dt {
            Some(dt) => (dt, Limiter::Fixed),
            None => (dt_adapt, lim_adapt),
        };
        let cfl_limit = self.scene.time.cfl * self.h
            / (self
                .parts
                .density
                .iter()
                .map(|&r| self.eos.sound_speed(r))
                .fold(0.0, f64::max));
        self.last_cfl_ratio = dt / cfl_limit;
        if dt > dt_cap {
            dt = dt_cap;
            lim = Limiter::Output;
        }
        if self.scene.time.dt.is_none() {
            let first = *self.dt_first.get_or_insert(dt_adapt);
            if dt_adapt < self.scene.guard.dt_collapse * first {
                return Err(Error::Unstable(Box::new(Instability {
                    step: self.step,
                    t: self.t,
                    particles: vec![],
                    quantity: "dt".into(),
                    value: format!(
                        "{dt_adapt:.3e} s, below {} × the first step {first:.3e} s (limited by {})",
                        self.scene.guard.dt_collapse,
                        lim_adapt.as_str()
                    ),
                    cause: "the time step collapsed: accelerations or sound speed blew up".into(),
                })));
            }
        }
        // The density of the continuity equation is a position-like variable: it is advanced
        // with the velocity that moves the particles, at the state where the drift is taken
        // (forward Euler: v^n at x^n; symplectic Euler: v^(n+1) at x^n; leapfrog: v^(n+½) at
        // x^(n+½)), so that symplectic Euler and leapfrog keep their order and stability.
        let cont = self.scene.physics.density == DensityMode::Continuity;
        match self.scene.integrator.scheme {
            Scheme::ForwardEuler => {
                if cont {
                    (self.continuity_fn)(self, None);
                }
                self.drift(dt);
                self.kick(dt);
                self.evolve_density(dt);
                self.rates_valid = false;
            }
            Scheme::SymplecticEuler => {
                self.kick(dt);
                if cont {
                    (self.continuity_fn)(self, None);
                }
                self.drift(dt);
                self.evolve_density(dt);
                self.rates_valid = false;
            }
            Scheme::Isph => {
                return Err(Error::Invalid(
                    "integrator.scheme = \"isph\" without its implicit-mode state".into(),
                ))
            }
            Scheme::Leapfrog => {
                self.kick(0.5 * dt);
                if cont {
                    let mut half = std::mem::take(&mut self.half);
                    let xs = self.scene.physics.xsph.is_some();
                    for i in 0..self.parts.len() {
                        let (x, v) = (self.parts.position[i], self.parts.velocity[i]);
                        let c = if xs && i < self.parts.n_fluid {
                            self.xsph[i]
                        } else {
                            [0.0; 2]
                        };
                        half[i] = [
                            x[0] + 0.5 * dt * (v[0] + c[0]),
                            x[1] + 0.5 * dt * (v[1] + c[1]),
                        ];
                    }
                    (self.continuity_fn)(self, Some(&half));
                    self.half = half;
                }
                self.drift(dt);
                self.evolve_density(dt);
                self.rates_valid = false;
                self.ensure_rates()?;
                self.kick(0.5 * dt);
            }
        }
        self.t += dt;
        self.step += 1;
        self.guard()?;
        Ok((dt, lim))
    }

    /// Stop on NaN/∞, a fluid particle outside the tank, or a density outside the band.
    pub(crate) fn guard(&mut self) -> Result<()> {
        if !self.scene.guard.stop_on_crossing {
            self.put_back_crossed();
        }
        let n = self.parts.n_fluid;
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
        let nonfinite: Vec<usize> = (0..self.parts.len())
            .filter(|&i| {
                !(self.parts.position[i].iter().all(|v| v.is_finite())
                    && self.parts.velocity[i].iter().all(|v| v.is_finite())
                    && self.parts.density[i].is_finite())
            })
            .collect();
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
        let out: Vec<usize> = (0..n)
            .filter(|&i| self.is_outside(self.parts.position[i]))
            .collect();
        if let Some(&i) = out.first() {
            let mut cause = if self.scene.boundary.model == crate::scene::BoundaryModel::None {
                "the fluid left the scene's domain (enlarge [domain] for a free flow)".to_string()
            } else {
                format!(
                    "a fluid particle crossed the {} wall",
                    self.scene.boundary_name()
                )
            };
            if self.last_cfl_ratio > 1.0 {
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
        let band = &self.scene.guard.density_band;
        let off: Vec<usize> = (0..n)
            .filter(|&i| {
                let r = self.parts.density[i] / self.eos.rho0;
                r < band[0] || r > band[1]
            })
            .collect();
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

    fn is_outside(&self, x: [f64; 2]) -> bool {
        let (lo, hi) = self.tank;
        (0..2).any(|a| !self.domain.periodic[a] && (x[a] < lo[a] || x[a] > hi[a]))
            || self
                .catenary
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

    /// Shepard sums Σ_j V_j W_ij at the current positions (fresh neighbour search).
    pub fn shepard(&self) -> Result<Vec<f64>> {
        crate::with_kernel!(self.scene.particles.kernel, k => {
            let radius = Kernel::<2>::support_radius(&k, self.h);
            let nl = find_neighbours(&self.domain, radius, &self.parts.position)?;
            let vol: Vec<f64> = self.parts.mass.iter().zip(&self.parts.density).map(|(m, r)| m / r).collect();
            let sph = crate::ops::Sph { kernel: k, h: self.h, domain: &self.domain, positions: &self.parts.position, neighbours: &nl };
            Ok(sph.shepard(&vol))
        })
    }

    pub fn diagnostics(&self, dt: f64) -> Result<Row> {
        let shepard = self.shepard()?;
        Ok(diagnostics::compute(
            self.t,
            self.step,
            dt,
            &self.parts,
            &self.eos,
            self.gravity,
            self.dissipated,
            &shepard,
        ))
    }
}

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder; no files are written when `None`.
    pub out_dir: Option<PathBuf>,
    /// Override of the scene's end time.
    pub until: Option<f64>,
    /// Stop after this many frames (used to test interrupted runs): the run returns
    /// [`Error::Aborted`] and leaves the MCAP recording unfinished, as a killed process would.
    pub abort_after_frames: Option<usize>,
}

/// What a run tells its caller while it goes (the library prints nothing): the CLI shows a
/// progress bar and the warnings, a study may log or ignore them. Called once per output
/// frame, not per step.
pub trait Observer {
    /// A frame was written (or would be, without an output folder): its diagnostics row.
    fn frame(&mut self, _t: f64, _end: f64, _row: &Row) {}
    /// A warning, also kept in [`RunSummary::warnings`].
    fn warning(&mut self, _message: &str) {}
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// What a finished run returns (the library entry point for studies).
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub rows: Vec<Row>,
    /// Fluid particles that ever crossed a wall (0 unless `guard.stop_on_crossing = false`).
    pub penetrations: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub n_fluid: usize,
    pub n_wall: usize,
    pub final_state: Particles<2>,
    pub warnings: Vec<String>,
    /// The implicit mode's counters and timers.
    pub isph: Option<crate::implicit::IsphStats>,
}

struct Writers {
    dir: PathBuf,
    mcap: Option<output::mcap::Recorder>,
    vtk: bool,
    pvd: Vec<(f64, String)>,
}

impl Writers {
    fn open(dir: &Path, scene: &Scene) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io {
            path: dir.display().to_string(),
            source: e,
        })?;
        let text = toml::to_string(scene).unwrap_or_default();
        output::write_atomic(&dir.join("scene.toml"), text.as_bytes())?;
        let mcap = if scene.output.mcap {
            Some(output::mcap::Recorder::create(&dir.join("run.mcap"))?)
        } else {
            None
        };
        Ok(Writers {
            dir: dir.to_path_buf(),
            mcap,
            vtk: scene.output.vtk,
            pvd: Vec::new(),
        })
    }

    fn frame(&mut self, sim: &Simulation, rows: &[Row]) -> Result<()> {
        let frame = Frame::from_particles(sim.t, sim.step, &sim.parts);
        output::write_atomic(
            &self.dir.join("diagnostics.csv"),
            diagnostics::csv_text(rows).as_bytes(),
        )?;
        if let (Some(m), Some(row)) = (self.mcap.as_mut(), rows.last()) {
            m.record(&frame, row)?;
        }
        if self.vtk {
            let name = output::vtk::write_frame(&self.dir, self.pvd.len(), &frame)?;
            self.pvd.push((sim.t, name));
            output::vtk::write_pvd(&self.dir, &self.pvd)?;
        }
        Ok(())
    }

    /// Drop the writers without finishing the MCAP file (an interrupted run).
    fn abandon(self) {
        if let Some(m) = self.mcap {
            m.abandon();
        }
    }

    fn finish(self) -> Result<()> {
        if let Some(m) = self.mcap {
            m.finish()?;
        }
        Ok(())
    }
}

/// Run a scene to its end time (or `opts.until`), writing outputs when asked.
pub fn run(scene: Scene, opts: &RunOptions) -> Result<RunSummary> {
    run_observed(scene, opts, &mut Silent)
}

/// [`run`], reporting frames and warnings to `observer`.
pub fn run_observed(
    scene: Scene,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary> {
    let start = std::time::Instant::now();
    let end = opts.until.unwrap_or(scene.time.end);
    let every = scene.output.every.unwrap_or(end / 20.0);
    let mut sim = Simulation::new(scene)?;
    for w in &sim.warnings {
        observer.warning(w);
    }
    let mut writers = match &opts.out_dir {
        Some(d) => Some(Writers::open(d, &sim.scene)?),
        None => None,
    };
    sim.ensure_rates()?;
    let mut rows = vec![sim.diagnostics(0.0)?];
    if let Some(w) = writers.as_mut() {
        w.frame(&sim, &rows)?;
    }
    let mut next = every;
    let mut dt_min = f64::INFINITY;
    let mut counts: std::collections::BTreeMap<Limiter, u64> = Default::default();
    let mut warned_c0 = false;
    let result = (|| -> Result<()> {
        while sim.t < end * (1.0 - 1e-12) {
            let target = next.min(end);
            let (dt, lim) = sim.step(target - sim.t)?;
            dt_min = dt_min.min(dt);
            *counts.entry(lim).or_default() += 1;
            let dt_nominal = sim.scene.time.dt.unwrap_or(dt);
            if sim.t >= target - 1e-6 * dt_nominal {
                let mut row = sim.diagnostics(dt)?;
                row.dt_min = dt_min;
                row.dt_limiter = counts
                    .iter()
                    .max_by_key(|(_, c)| **c)
                    .map(|(l, _)| l.as_str().to_string())
                    .unwrap_or_default();
                if !warned_c0 && sim.isph.is_none() && row.speed_max > 0.1 * sim.eos.c0 {
                    warned_c0 = true;
                    let w = format!(
                        "t = {:.4}: max|v| = {:.3} m/s exceeds c0/10 = {:.3} m/s; density errors grow as (v/c0)² — consider raising fluid.c0",
                        sim.t, row.speed_max, 0.1 * sim.eos.c0
                    );
                    observer.warning(&w);
                    sim.warnings.push(w);
                }
                rows.push(row);
                dt_min = f64::INFINITY;
                counts.clear();
                next += every;
                if let Some(w) = writers.as_mut() {
                    w.frame(&sim, &rows)?;
                }
                if let Some(row) = rows.last() {
                    observer.frame(sim.t, end, row);
                }
                if opts.abort_after_frames.is_some_and(|n| rows.len() >= n) {
                    return Err(Error::Aborted { frames: rows.len() });
                }
            }
        }
        Ok(())
    })();
    if let Err(e) = result {
        if let Error::Aborted { .. } = e {
            // As a killed process leaves it: the recording's last chunk written, no footer.
            if let Some(w) = writers {
                w.abandon();
            }
            return Err(e);
        }
        // Keep everything written so far: frames and CSV are complete files; close the MCAP.
        if let Some(w) = writers {
            w.finish()?;
        }
        return Err(e);
    }
    if let Some(w) = writers {
        w.finish()?;
    }
    Ok(RunSummary {
        penetrations: sim.penetrations(),
        steps: sim.step,
        wall_seconds: start.elapsed().as_secs_f64(),
        n_fluid: sim.parts.n_fluid,
        n_wall: sim.parts.len() - sim.parts.n_fluid,
        warnings: sim.warnings.clone(),
        isph: sim.isph.as_ref().map(|s| s.stats.clone()),
        final_state: sim.parts,
        rows,
    })
}
