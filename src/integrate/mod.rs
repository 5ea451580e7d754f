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
    let ((dt_adapt, lim_adapt), c_max) = sim.adaptive_dt_and_c_max();
    let dt = sim.params.fixed_dt.unwrap_or(dt_adapt);
    let cfl_limit = sim.params.cfl * sim.prm.h / c_max;
    sim.last_cfl_ratio = dt / cfl_limit;
    Ok((dt_adapt, lim_adapt))
}

/// (D.4–D.5): r += Δt v^n, v += Δt a^n.
pub struct ForwardEuler;

impl Scheme for ForwardEuler {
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
    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        explicit_limit(sim)
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        sim.kick(0.5 * dt);
        if sim.params.continuity {
            use rayon::prelude::*;
            let mut half = std::mem::take(&mut sim.half);
            let xs = sim.params.xsph.is_some();
            let (pos, vel, xsph) = (&sim.parts.position, &sim.parts.velocity, &sim.xsph);
            half.par_iter_mut().enumerate().for_each(|(i, hx)| {
                let (x, v) = (pos[i], vel[i]);
                // XSPH's correction is 0 on the walls (`physics::rates::xsph` fills the fluid).
                let c = if xs { xsph[i] } else { [0.0; 2] };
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

/// The Verlet scheme of DualSPHysics (Verlet 1967; Crespo et al. 2015, Comput. Phys. Commun.
/// 187:204, eqs. 21–23): one evaluation of the acceleration a^n and of dρ/dt^n at the state n,
/// then
///
/// v^(n+1) = v^(n−1) + 2Δt a^n,  r^(n+1) = r^n + Δt v^n + ½Δt² a^n,  ρ^(n+1) = ρ^(n−1) + 2Δt Dρ^n,
///
/// and every `every`-th step (and the first) the Euler step v^(n+1) = v^n + Δt a^n,
/// ρ^(n+1) = ρ^n + Δt Dρ^n, which ties the two interleaved sequences together. Where the scene
/// allows, the momentum and continuity sums are one pass over the pairs
/// ([`crate::physics::rates::pair_rates`] with `CONT`); otherwise the two passes at the same state.
/// The viscous work over a step is the trapezoid ½Δt (P^n + P^(n+1)), P = Σ m v·a_visc, so that
/// the ledger E_kin + E_pot + E_int + E_dissipated stays second order with viscosity
/// (`solver.energy.verlet-viscous-order`; the left end Δt P^n alone measures order 1). P^(n+1)
/// is first taken with a_visc^n and corrected at the next step, when a_visc^(n+1) exists, so the
/// ledger of a finished step is never behind.
pub struct Verlet {
    pub every: u32,
}

impl Verlet {
    fn evaluate(sim: &mut Simulation) -> Result<()> {
        if !(sim.rates_valid && sim.two_step.fresh) {
            sim.evaluate_together()?;
        }
        Ok(())
    }
}

impl Scheme for Verlet {
    fn dt_limit(&mut self, sim: &mut Simulation) -> Result<(f64, Limiter)> {
        Self::evaluate(sim)?;
        explicit_limit(sim)
    }

    fn advance(&mut self, sim: &mut Simulation, dt: f64) -> Result<()> {
        use rayon::prelude::*;
        Self::evaluate(sim)?;
        let n = sim.parts.len();
        let nf = sim.parts.n_fluid;
        let ts = &mut sim.two_step;
        let euler_all = ts.velocity.len() != n || ts.steps % u64::from(self.every.max(1)) == 0;
        if ts.velocity.len() != n {
            ts.velocity.clear();
            ts.velocity.resize(n, [0.0; 2]);
            ts.written.clear();
            ts.written.resize(n, [0.0; 2]);
            ts.density.clear();
            ts.density.resize(n, 0.0);
        }
        let (acc, visc, mass) = (&sim.rates.accel, &sim.rates.visc, &sim.parts.mass);
        let xs = sim.params.xsph.is_some();
        let xsph = &sim.xsph;
        const C: usize = crate::sim::state::KICK_CHUNK;
        let mut partial = std::mem::take(&mut sim.kick_work);
        partial.clear();
        partial.resize(2 * nf.div_ceil(C), 0.0);
        let (cont, drho) = (sim.params.continuity, &sim.rates.drho);
        // ρ^(n+1) from ρ^n or ρ^(n−1) (the Euler or the Verlet step).
        let density = |r: &mut f64, prev: &mut f64, d: f64| {
            let rnew = if euler_all {
                *r + dt * d
            } else {
                *prev + 2.0 * dt * d
            };
            *prev = *r;
            *r = rnew;
        };
        let (rho_f, rho_w) = sim.parts.density.split_at_mut(nf);
        let (prev_f, prev_w) = ts.density.split_at_mut(nf);
        // The fluid's position, velocity and density in one parallel loop (one hand-off
        // between the threads a step).
        sim.parts.position[..nf]
            .par_chunks_mut(C)
            .zip(sim.parts.velocity[..nf].par_chunks_mut(C))
            .zip(ts.velocity[..nf].par_chunks_mut(C))
            .zip(ts.written[..nf].par_chunks_mut(C))
            .zip(partial.par_chunks_mut(2))
            .zip(rho_f.par_chunks_mut(C).zip(prev_f.par_chunks_mut(C)))
            .enumerate()
            .for_each(|(c, (((((xs_c, vs), prev), written), w), (rs, rprev)))| {
                if cont {
                    for k in 0..rs.len() {
                        density(&mut rs[k], &mut rprev[k], drho[c * C + k]);
                    }
                }
                let (mut now, mut next) = (0.0, 0.0);
                for k in 0..xs_c.len() {
                    let i = c * C + k;
                    let (a, av, v) = (acc[i], visc[i], vs[k]);
                    let euler = euler_all || v != written[k];
                    now += mass[i] * (v[0] * av[0] + v[1] * av[1]);
                    let base = if euler { v } else { prev[k] };
                    let f = if euler { dt } else { 2.0 * dt };
                    let vnew = [base[0] + f * a[0], base[1] + f * a[1]];
                    let cx = if xs { xsph[i] } else { [0.0; 2] };
                    let x = &mut xs_c[k];
                    x[0] += dt * (v[0] + cx[0]) + 0.5 * dt * dt * a[0];
                    x[1] += dt * (v[1] + cx[1]) + 0.5 * dt * dt * a[1];
                    next += mass[i] * (vnew[0] * av[0] + vnew[1] * av[1]);
                    prev[k] = v;
                    vs[k] = vnew;
                    written[k] = vnew;
                }
                w[0] = now;
                w[1] = next;
            });
        // Chunk sums in chunk order: the same bits on any thread count.
        let (p_now, p_next) = partial
            .chunks(2)
            .fold((0.0, 0.0), |(a, b), w| (a + w[0], b + w[1]));
        sim.kick_work = partial;
        let half = 0.5 * dt;
        // The last step's right end, now with a_visc^n; then this step's trapezoid.
        let correction = ts.pending_half_dt * p_now - ts.pending_power;
        sim.dissipated -= correction + half * p_now + half * p_next;
        ts.pending_power = half * p_next;
        ts.pending_half_dt = half;
        // The wall particles' density (a few per cent of the particles), in order.
        if cont {
            for (k, (r, prev)) in rho_w.iter_mut().zip(prev_w.iter_mut()).enumerate() {
                density(r, prev, drho[nf + k]);
            }
        }
        ts.steps += 1;
        ts.fresh = false;
        sim.after_drift();
        sim.rates_valid = false;
        Ok(())
    }
}
