//! The explicit schemes of the weakly compressible solver (dissertation App. D): forward Euler
//! (D.4–D.5), symplectic Euler and leapfrog (kick–drift–kick), each a [`Scheme`] over the rate
//! evaluation chosen at load ([`Simulation::ensure_rates`]).
//!
//! Their Δt limit is the adaptive one of [`Simulation::adaptive_dt`] (CFL with the sound speed,
//! force, viscous). The density of the continuity equation is a position-like variable: it is
//! advanced with the velocity that moves the particles, at the state where the drift is taken
//! (forward Euler: v^n at x^n; symplectic Euler: v^(n+1) at x^n; leapfrog: v^(n+½) at x^(n+½)),
//! so that symplectic Euler and leapfrog keep their order and stability.

use crate::error::Result;
use crate::sim::state::{Limiter, Scheme, Simulation};

/// The adaptive limit at the current rates; records the ratio of the step the driver will take
/// (the fixed Δt, if any) to the sound-speed CFL limit, for the instability report.
fn explicit_limit(sim: &mut Simulation) -> Result<(f64, Limiter)> {
    sim.ensure_rates()?;
    let (dt_adapt, lim_adapt) = sim.adaptive_dt();
    let dt = sim.params.fixed_dt.unwrap_or(dt_adapt);
    use rayon::prelude::*;
    let cfl_limit = sim.params.cfl * sim.prm.h
        / (sim
            .parts
            .density
            .par_iter()
            .map(|&r| sim.eos.sound_speed(r))
            .reduce(|| 0.0, f64::max));
    sim.last_cfl_ratio = dt / cfl_limit;
    Ok((dt_adapt, lim_adapt))
}

/// (D.4–D.5): r += Δt v^n, v += Δt a^n.
pub struct ForwardEuler;

impl Scheme for ForwardEuler {
    fn name(&self) -> &'static str {
        "forward-euler"
    }

    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        explicit_limit(sim)
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        if sim.params.continuity {
            sim.run_continuity(None);
        }
        sim.drift(dt);
        sim.kick(dt);
        sim.evolve_density(dt);
        sim.rates_valid = false;
        Ok(())
    }
}

/// v += Δt a^n, then r += Δt v^(n+1).
pub struct SymplecticEuler;

impl Scheme for SymplecticEuler {
    fn name(&self) -> &'static str {
        "symplectic-euler"
    }

    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        explicit_limit(sim)
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        sim.kick(dt);
        if sim.params.continuity {
            sim.run_continuity(None);
        }
        sim.drift(dt);
        sim.evolve_density(dt);
        sim.rates_valid = false;
        Ok(())
    }
}

/// Kick–drift–kick (velocity Verlet): v += ½Δt a^n, r += Δt v^(n+½), v += ½Δt a^(n+1).
pub struct Leapfrog;

impl Scheme for Leapfrog {
    fn name(&self) -> &'static str {
        "leapfrog"
    }

    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        explicit_limit(sim)
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        sim.kick(0.5 * dt);
        if sim.params.continuity {
            use rayon::prelude::*;
            let mut half = std::mem::take(&mut sim.half);
            let xs = sim.params.xsph.is_some();
            let (pos, vel, xsph, nf) = (
                &sim.parts.position,
                &sim.parts.velocity,
                &sim.xsph,
                sim.parts.n_fluid,
            );
            half.par_iter_mut().enumerate().for_each(|(i, hx)| {
                let (x, v) = (pos[i], vel[i]);
                let c = if xs && i < nf { xsph[i] } else { [0.0; 2] };
                *hx = [
                    x[0] + 0.5 * dt * (v[0] + c[0]),
                    x[1] + 0.5 * dt * (v[1] + c[1]),
                ];
            });
            sim.run_continuity(Some(&half));
            sim.half = half;
        }
        sim.drift(dt);
        sim.evolve_density(dt);
        sim.rates_valid = false;
        sim.ensure_rates()?;
        sim.kick(0.5 * dt);
        Ok(())
    }
}
