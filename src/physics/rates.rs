//! The rate loops of the explicit solver: sums over the neighbour pairs of the pair terms of
//! [`crate::pairs::terms`] (the functions the verification cases run).
//!
//! Momentum (2.55, E.4–E.9): dv_i/dt = Σ_j [pressure term + artificial viscosity + laminar
//! viscosity] + g, with the pressure coefficient from the [`PressureForm`]; continuity:
//! dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij.
//!
//! Every pair term is antisymmetric under i ↔ j (times m_i), so linear momentum is conserved
//! to round-off. The viscous part of the acceleration is returned separately: the integrators
//! count its work in every kick as the dissipated energy of the diagnostics.

use super::{PairParams, PressureForm, Tait};
use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use crate::pairs::terms;
use crate::pairs::{dot, sub, Neighbours, Pair};
use crate::particles::Particles;
use rayon::prelude::*;

/// Per-particle rates written by the pair loop.
#[derive(Clone, Debug, Default)]
pub struct Rates<const D: usize> {
    pub accel: Vec<[f64; D]>,
    pub drho: Vec<f64>,
    /// The viscous part of `accel` (artificial and laminar): the integrators count its work
    /// during each kick as dissipated energy.
    pub visc: Vec<[f64; D]>,
    /// c(ρ_i) of every particle, computed once per evaluation by the momentum loop with
    /// artificial viscosity (one EOS power per particle instead of one per pair).
    pub sound: Vec<f64>,
    /// The pressure form's factor of every particle (P/ρ² for the symmetric form), computed
    /// once per evaluation by the momentum loop.
    pub press: Vec<f64>,
    /// V_j = m_j/ρ_j of every particle, computed once per continuity pass with diffusion.
    pub vol: Vec<f64>,
}

impl<const D: usize> Rates<D> {
    pub fn resize(&mut self, n: usize) {
        self.accel.resize(n, [0.0; D]);
        self.drho.resize(n, 0.0);
        self.visc.resize(n, [0.0; D]);
        self.sound.resize(n, 0.0);
        self.press.resize(n, 0.0);
        self.vol.resize(n, 0.0);
    }
}

/// The momentum pair loop with the chosen terms compiled in (fluid particles only; walls get
/// zero acceleration). With `FS` (free-slip wall particles) the viscous terms sum over fluid
/// neighbours only (j < n_fluid); the pressure term sums over all.
///
/// With `CONT` the continuity equation is summed in the same pass, at the same state, with the
/// density-diffusion model `dd` (for a fluid particle in the same iteration of its neighbours,
/// for a wall particle the continuity terms only): the two-step Verlet scheme takes both rates
/// at one state. Each sum is taken in the order of [`continuity_rate`], so the rates are bitwise
/// those of the momentum pass followed by [`continuity_rate`] (tested). Without `CONT` (`dd` is
/// then [`super::NoDiffusion`], unused) the continuity equation is [`continuity_rate`]'s
/// separate pass, which leapfrog and symplectic Euler evaluate at another state.
#[allow(clippy::too_many_arguments)]
pub fn pair_rates<
    K,
    P,
    Dd,
    const AV: bool,
    const LV: bool,
    const FS: bool,
    const CONT: bool,
    const D: usize,
>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    eos: &Tait,
    prm: &PairParams,
    dd: Dd,
    out: &mut Rates<D>,
) where
    K: Kernel<D>,
    P: PressureForm,
    Dd: super::DensityDiffusion<D>,
{
    let n_fluid = parts.n_fluid;
    let pos = &parts.position;
    let vel = &parts.velocity;
    let rho = &parts.density;
    let mass = &parts.mass;
    let src = Neighbours::new(kernel, prm.h, domain, pos, nl);
    particle_factors::<P, Dd, AV, CONT, D>(parts, eos, out);
    let coeff = dd.coeff();
    let (sound, press, vol) = (&out.sound, &out.press, &out.vol);
    out.accel
        .par_iter_mut()
        .zip(out.visc.par_iter_mut().zip(out.drho.par_iter_mut()))
        .with_max_len(super::PAIR_JOB)
        .enumerate()
        .for_each(|(i, (acc_i, (visc_i, drho_i)))| {
            let (vi, rhoi, fi) = (&vel[i], rho[i], press[i]);
            let fluid = i < n_fluid;
            let ci = if AV { sound[i] } else { 0.0 };
            let mut acc = [0.0; D];
            let mut visc = [0.0; D];
            let (mut s, mut diff) = (0.0, 0.0);
            if !fluid {
                *acc_i = acc;
                *visc_i = visc;
                if CONT {
                    *drho_i = continuity_of(&src, i, vel, mass, rho, n_fluid, prm.eta2, &dd, vol);
                }
                return;
            }
            for p in src.pairs(i) {
                let j = p.j;
                let mj = mass[j];
                let vij = sub(vi, &vel[j]);
                if CONT {
                    s += terms::continuity(mj, &vij, &p);
                    if Dd::ON && j < n_fluid {
                        let psi = dd.psi(i, j, rhoi, rho[j], &p.x_ij);
                        diff += terms::density_diffusion(coeff, vol[j], psi, &p, prm.eta2);
                    }
                }
                let dp = terms::pressure_acceleration_factors::<P, f64, D>(mj, fi, press[j], &p);
                for k in 0..D {
                    acc[k] += dp[k];
                }
                if FS && j >= n_fluid {
                    continue;
                }
                if AV {
                    let cbar = 0.5 * (ci + sound[j]);
                    let rhobar = 0.5 * (rhoi + rho[j]);
                    let dv = terms::artificial_viscosity(
                        &prm.av, prm.h, prm.eta2, mj, &vij, cbar, rhobar, &p,
                    );
                    for k in 0..D {
                        visc[k] += dv[k];
                    }
                }
                if LV {
                    let dv = terms::laminar_viscosity(
                        prm.nu,
                        prm.eta2,
                        mj,
                        rhoi,
                        rho[j],
                        &vij,
                        &p.x_ij,
                        &p.grad_w_ij,
                        p.r2,
                    );
                    for k in 0..D {
                        visc[k] += dv[k];
                    }
                }
            }
            for k in 0..D {
                acc[k] += visc[k];
            }
            *acc_i = acc;
            *visc_i = visc;
            if CONT {
                *drho_i = s + diff;
            }
        });
}

/// The per-particle factors of a rate pass, once per evaluation: c(ρ_i) with artificial
/// viscosity, the pressure form's factor, V_i = m_i/ρ_i with continuity and diffusion; `drho`
/// sized.
pub(crate) fn particle_factors<P, Dd, const AV: bool, const CONT: bool, const D: usize>(
    parts: &Particles<D>,
    eos: &Tait,
    out: &mut Rates<D>,
) where
    P: PressureForm,
    Dd: super::DensityDiffusion<D>,
{
    let (rho, prs, mass) = (&parts.density, &parts.pressure, &parts.mass);
    let n = rho.len();
    // One parallel loop for the three (one hand-off between the threads); a factor the pass
    // does not use is left unset (its vector is sized, never read).
    let vol_on = CONT && Dd::ON;
    out.sound.resize(n, 0.0);
    out.press.resize(n, 0.0);
    out.vol.resize(n, 0.0);
    out.press
        .par_iter_mut()
        .zip(out.sound.par_iter_mut().zip(out.vol.par_iter_mut()))
        .enumerate()
        .for_each(|(i, (f, (c, v)))| {
            let r = rho[i];
            *f = P::factor(prs[i], r);
            if AV {
                *c = eos.sound_speed(r);
            }
            if vol_on {
                *v = mass[i] / r;
            }
        });
    out.drho.resize(n, 0.0);
}

/// V_j = m_j/ρ_j of every particle, into the scratch `vol`.
fn volumes(mass: &[f64], rho: &[f64], vol: &mut Vec<f64>) {
    vol.resize(rho.len(), 0.0);
    vol.par_iter_mut()
        .zip(mass.par_iter().zip(rho.par_iter()))
        .for_each(|(v, (&m, &r))| *v = m / r);
}

/// dρ_i/dt of particle i: Σ_j m_j v_ij·∇_i W_ij, plus the diffusion term between fluid
/// particles when `Dd` is on (its volumes in `vol`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn continuity_of<K: Kernel<D>, Dd: super::DensityDiffusion<D>, const D: usize>(
    src: &Neighbours<'_, K, D>,
    i: usize,
    vel: &[[f64; D]],
    mass: &[f64],
    rho: &[f64],
    n_fluid: usize,
    eta2: f64,
    dd: &Dd,
    vol: &[f64],
) -> f64 {
    let coeff = dd.coeff();
    let mut s = 0.0;
    let mut diff = 0.0;
    for p in src.pairs(i) {
        s += terms::continuity(mass[p.j], &sub(&vel[i], &vel[p.j]), &p);
        if Dd::ON && i < n_fluid && p.j < n_fluid {
            let psi = dd.psi(i, p.j, rho[i], rho[p.j], &p.x_ij);
            diff += terms::density_diffusion(coeff, vol[p.j], psi, &p, eta2);
        }
    }
    s + diff
}

/// The continuity equation dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij at the given positions and
/// velocities (fluid and wall particles alike), over a list that covers every pair within the
/// support there (the solver's Verlet list is checked at these positions first,
/// [`crate::sim::verlet`]; pairs beyond the support are skipped). With a density-diffusion model
/// `dd`, the δ-term [`terms::density_diffusion`] is added between fluid particles (the first
/// `n_fluid`; as DualSPHysics, not with wall particles), volumes V_j = m_j/ρ_j (computed once
/// per particle into the scratch `vol`).
#[allow(clippy::too_many_arguments)]
pub fn continuity_rate<K: Kernel<D>, Dd: super::DensityDiffusion<D>, const D: usize>(
    kernel: &K,
    pos: &[[f64; D]],
    vel: &[[f64; D]],
    mass: &[f64],
    rho: &[f64],
    n_fluid: usize,
    nl: &NeighbourList,
    domain: &Domain<D>,
    h: f64,
    eta2: f64,
    dd: Dd,
    vol: &mut Vec<f64>,
    out: &mut [f64],
) {
    let src = Neighbours::new(kernel, h, domain, pos, nl);
    if Dd::ON {
        volumes(mass, rho, vol);
    }
    let vol = &vol[..];
    out.par_iter_mut()
        .with_max_len(super::PAIR_JOB)
        .enumerate()
        .for_each(|(i, d)| {
            *d = continuity_of(&src, i, vel, mass, rho, n_fluid, eta2, &dd, vol);
        });
}

/// The renormalised density gradient of δ-SPH (Antuono et al. 2010) for the fluid particles:
/// ⟨∇ρ⟩_i = L_i Σ_j V_j (ρ_j − ρ_i) ∇_i W_ij over fluid neighbours, L_i the Bonet–Lok correction
/// of the same neighbours ([`terms::correction_moment`], [`terms::correction_matrix`], floored
/// as in the implicit mode for nearly empty supports).
#[allow(clippy::too_many_arguments)]
pub fn renormalised_density_gradient<K: Kernel<D>, const D: usize>(
    kernel: &K,
    pos: &[[f64; D]],
    mass: &[f64],
    rho: &[f64],
    n_fluid: usize,
    nl: &NeighbourList,
    domain: &Domain<D>,
    h: f64,
    out: &mut [[f64; D]],
) {
    let src = Neighbours::new(kernel, h, domain, pos, nl);
    out[..n_fluid]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, g)| {
            let mut m = [[0.0; D]; D];
            let mut raw = [0.0; D];
            for p in src.pairs(i).filter(|p| p.j < n_fluid) {
                let v = mass[p.j] / rho[p.j];
                terms::correction_moment(v, &p, &mut m);
                let f = terms::gradient(
                    terms::GradientForm::Difference,
                    mass[p.j],
                    rho[i],
                    rho[p.j],
                    rho[i],
                    rho[p.j],
                );
                for k in 0..D {
                    raw[k] += f * p.grad_w_ij[k];
                }
            }
            let l = terms::correction_matrix(m, terms::Regularisation::Floor(0.25));
            *g = terms::apply(&l, &raw);
        });
}

/// Summation density ρ_i = Σ_j m_j W_ij over the particles of the list.
pub fn summation_density<K: Kernel<D>, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    h: f64,
    out: &mut [f64],
) {
    let src = Neighbours::new(kernel, h, domain, &parts.position, nl);
    out.par_iter_mut()
        .with_max_len(super::PAIR_JOB)
        .enumerate()
        .for_each(|(i, rho)| {
            let mut s = 0.0;
            for p in src.value_pairs(i) {
                s += terms::summation(parts.mass[p.j], &p);
            }
            *rho = s;
        });
}

/// XSPH velocity correction (Monaghan 1989): Δv_i = ε Σ_j (m_j/ρ̄_ij)(v_j − v_i) W_ij, fluid only.
pub fn xsph<K: Kernel<D>, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    h: f64,
    eps: f64,
    out: &mut [[f64; D]],
) {
    let n_fluid = parts.n_fluid;
    out.par_iter_mut().enumerate().for_each(|(i, dv)| {
        let mut s = [0.0; D];
        if i < n_fluid {
            for &j in nl.of(i) {
                let j = j as usize;
                if j == i || j >= n_fluid {
                    continue;
                }
                let x = domain.separation(&parts.position[i], &parts.position[j]);
                let p = Pair::value(kernel, h, j, x);
                let d = terms::xsph(
                    eps,
                    parts.mass[j],
                    parts.density[i],
                    parts.density[j],
                    &parts.velocity[i],
                    &parts.velocity[j],
                    &p,
                );
                for k in 0..D {
                    s[k] += d[k];
                }
            }
        }
        *dv = s;
    });
}

/// The most Newton iterations [`solve_h`] takes for one particle's h; a particle that reaches
/// it has not converged to |Δh/h| < 1e-12 (`verisph run` reports the most any solve took).
pub const H_NEWTON_CAP: usize = 30;

/// Variable smoothing length (dissertation 2.36–2.40; Springel & Hernquist 2002, Price 2012):
/// h_i = η (m_i/ρ_i)^(1/d) with ρ_i = Σ_j m_j W(r_ij, h_i), solved together by Newton
/// iterations per particle, and Ω_i = 1 − (∂h_i/∂ρ_i) Σ_j m_j ∂W_ij(h_i)/∂h_i with
/// ∂h/∂ρ = −h/(dρ) (`form`: the printed (2.38) lacks the 1/d). Returns the iterations used
/// (max over particles); `h` holds the previous values on entry (the initial guess).
#[allow(clippy::too_many_arguments)]
pub fn solve_h<K: Kernel<D>, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    eta: f64,
    form: super::GradHForm,
    h: &mut [f64],
    rho: &mut [f64],
    omega: &mut [f64],
) -> usize {
    let pos = &parts.position;
    let mass = &parts.mass;
    let d = D as f64;
    let c = form.divisor(D);
    let its: Vec<usize> = h
        .par_iter_mut()
        .zip(rho.par_iter_mut())
        .zip(omega.par_iter_mut())
        .enumerate()
        .map(|(i, ((hi, ri), oi))| {
            let mut hh = *hi;
            let mut it = 0;
            loop {
                it += 1;
                let (mut s, mut ds) = (0.0, 0.0);
                for &j in nl.of(i) {
                    let j = j as usize;
                    let x = domain.separation(&pos[i], &pos[j]);
                    let r = dot(&x, &x).sqrt();
                    s += mass[j] * kernel.value(&x, r, hh);
                    ds += mass[j] * kernel.dw_dh(&x, r, hh);
                }
                // F(h) = Σ m W(h) − m (η/h)^d, F′(h) = Σ m ∂W/∂h + d m η^d / h^(d+1).
                let target = mass[i] * (eta / hh).powi(D as i32);
                let f = s - target;
                let fp = ds + d * target / hh;
                let step = f / fp;
                let new = (hh - step).clamp(0.5 * hh, 2.0 * hh);
                let done = ((new - hh) / hh).abs() < 1e-12 || it >= H_NEWTON_CAP;
                hh = new;
                if done {
                    let rho_i = mass[i] * (eta / hh).powi(D as i32);
                    let mut dsum = 0.0;
                    for &j in nl.of(i) {
                        let j = j as usize;
                        let x = domain.separation(&pos[i], &pos[j]);
                        dsum += mass[j] * kernel.dw_dh(&x, dot(&x, &x).sqrt(), hh);
                    }
                    *ri = rho_i;
                    *oi = 1.0 + hh / (c * rho_i) * dsum;
                    *hi = hh;
                    return it;
                }
            }
        })
        .collect();
    its.into_iter().max().unwrap_or(0)
}

/// Momentum with grad-h terms: dv_i/dt = −Σ_j m_j [P_i/(Ω_i ρ_i²) ∇_i W_ij(h_i) +
/// P_j/(Ω_j ρ_j²) ∇_i W_ij(h_j)] − artificial viscosity with h̄_ij and the mean gradient
/// (+ laminar term with the mean gradient). The pressure part is the exact gradient of the
/// thermal energy with respect to positions, so energy is conserved with the grad-h terms.
#[allow(clippy::too_many_arguments)]
pub fn pair_rates_gradh<K, const AV: bool, const LV: bool, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    eos: &Tait,
    prm: &PairParams,
    h: &[f64],
    omega: &[f64],
    out: &mut Rates<D>,
) where
    K: Kernel<D>,
{
    let n_fluid = parts.n_fluid;
    let (pos, vel, rho, prs, mass) = (
        &parts.position,
        &parts.velocity,
        &parts.density,
        &parts.pressure,
        &parts.mass,
    );
    out.accel
        .par_iter_mut()
        .zip(out.visc.par_iter_mut())
        .with_max_len(super::PAIR_JOB)
        .enumerate()
        .for_each(|(i, (acc_i, visc_i))| {
            let mut acc = [0.0; D];
            let mut visc = [0.0; D];
            if i < n_fluid {
                let fi = prs[i] / (omega[i] * rho[i] * rho[i]);
                let ci = if AV { eos.sound_speed(rho[i]) } else { 0.0 };
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j == i {
                        continue;
                    }
                    let x = domain.separation(&pos[i], &pos[j]);
                    let r2 = dot(&x, &x);
                    let r = r2.sqrt();
                    let gi = kernel.grad(&x, r, h[i]);
                    let gj = kernel.grad(&x, r, h[j]);
                    let fj = prs[j] / (omega[j] * rho[j] * rho[j]);
                    let mj = mass[j];
                    let dp = terms::pressure_acceleration_gradh(mj, fi, fj, &gi, &gj);
                    for k in 0..D {
                        acc[k] += dp[k];
                    }
                    if AV || LV {
                        // The viscous terms with h̄_ij and the mean gradient.
                        let hb = 0.5 * (h[i] + h[j]);
                        let p = Pair {
                            j,
                            x_ij: x,
                            r2,
                            r_ij: r,
                            w_ij: f64::NAN,
                            grad_w_ij: std::array::from_fn(|k| 0.5 * (gi[k] + gj[k])),
                        };
                        let eta2 = crate::pairs::ETA2_FACTOR * hb * hb;
                        let vij = sub(&vel[i], &vel[j]);
                        if AV {
                            let cbar = 0.5 * (ci + eos.sound_speed(rho[j]));
                            let rhobar = 0.5 * (rho[i] + rho[j]);
                            let dv = terms::artificial_viscosity(
                                &prm.av, hb, eta2, mj, &vij, cbar, rhobar, &p,
                            );
                            for k in 0..D {
                                visc[k] += dv[k];
                            }
                        }
                        if LV {
                            let dv = terms::laminar_viscosity(
                                prm.nu,
                                eta2,
                                mj,
                                rho[i],
                                rho[j],
                                &vij,
                                &x,
                                &p.grad_w_ij,
                                r2,
                            );
                            for k in 0..D {
                                visc[k] += dv[k];
                            }
                        }
                    }
                }
                for k in 0..D {
                    acc[k] += visc[k];
                }
            }
            *acc_i = acc;
            *visc_i = visc;
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbours::find_neighbours;
    use crate::particles::Kind;
    use crate::physics::{ArtificialViscosity, NoDiffusion, Symmetric, ViscositySign};

    /// With every particle at the same h, the grad-h momentum's viscous terms (h̄_ij = h, the
    /// mean of two equal gradients, η² = 0.01 h̄²) are the fixed-h pass's: the artificial and
    /// the laminar viscosity of a jittered patch in shear, each particle's viscous acceleration
    /// equal to round-off (Ω, which only the pressure part reads, set to 1.3).
    #[test]
    fn grad_h_viscous_terms_at_uniform_h_are_the_fixed_h_terms() {
        let (dx, rho0) = (0.01, 1000.0);
        let h = 1.3 * dx;
        let mut parts = Particles::<2>::default();
        for b in 0..14 {
            for a in 0..14 {
                let k = (a * 14 + b) as f64;
                let x = [
                    (a as f64 + 0.5 + 0.2 * (1.7 * k).sin()) * dx,
                    (b as f64 + 0.5 + 0.2 * (2.3 * k).cos()) * dx,
                ];
                let v = [x[1] * 3.0, -0.5 * x[0] + (k * 0.37).sin() * 0.01];
                let rho = rho0 * (1.0 + 0.002 * (0.9 * k).sin());
                parts.push(Kind::Fluid, x, v, rho, rho0 * dx * dx);
            }
        }
        let n = parts.len();
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        let k = CubicSpline;
        let nl =
            find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &parts.position).unwrap();
        let eos = Tait::new(rho0, 20.0, 7.0);
        let prm = PairParams {
            h,
            eta2: crate::pairs::ETA2_FACTOR * h * h,
            av: ArtificialViscosity {
                alpha: 0.1,
                beta: 0.2,
                sign: ViscositySign::Dissipative,
            },
            nu: 1e-3,
        };
        let mut fixed = Rates::default();
        fixed.resize(n);
        pair_rates::<_, Symmetric, _, true, true, false, false, 2>(
            &k,
            &parts,
            &nl,
            &domain,
            &eos,
            &prm,
            NoDiffusion,
            &mut fixed,
        );
        let mut gradh = Rates::default();
        gradh.resize(n);
        let (hs, omega) = (vec![h; n], vec![1.3; n]);
        pair_rates_gradh::<_, true, true, 2>(
            &k, &parts, &nl, &domain, &eos, &prm, &hs, &omega, &mut gradh,
        );
        let scale = fixed
            .visc
            .iter()
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max);
        let worst = (0..n)
            .map(|i| {
                (gradh.visc[i][0] - fixed.visc[i][0]).hypot(gradh.visc[i][1] - fixed.visc[i][1])
            })
            .fold(0.0, f64::max);
        println!(
            "viscous accelerations up to {scale:.4e} m/s²; grad-h against fixed h: {worst:.2e}"
        );
        assert!(scale > 1.0, "the viscous terms must be active: {scale}");
        assert!(worst <= 1e-10 * scale, "{worst:e} of {scale:e}");
        // Wall particles get no rates, the first (index n_fluid, beside the fluid here)
        // included, though the fluid beside them is dragged by them. (Sample 5/7 of
        // src/physics missed `i < n_fluid` → `<=` in the grad-h pass.)
        let mut walled = parts.clone();
        for a in 0..14 {
            let x = [(a as f64 + 0.5) * dx, -0.5 * dx];
            walled.push(Kind::Wall, x, [0.0, 0.0], rho0, rho0 * dx * dx);
        }
        let nw = walled.len();
        let radius = Kernel::<2>::support_radius(&k, h);
        let nlw = find_neighbours(&domain, radius, &walled.position).unwrap();
        assert!(
            nlw.of(n).iter().any(|&j| (j as usize) < n),
            "the first wall has fluid beside it"
        );
        let mut rates = Rates::default();
        rates.resize(nw);
        let (hs, omega) = (vec![h; nw], vec![1.3; nw]);
        pair_rates_gradh::<_, true, true, 2>(
            &k, &walled, &nlw, &domain, &eos, &prm, &hs, &omega, &mut rates,
        );
        let drag = (0..n)
            .map(|i| (rates.visc[i][0] - gradh.visc[i][0]).abs())
            .fold(0.0, f64::max);
        println!(
            "a wall row beside the patch: the fluid's viscous a_x changes by up to {drag:.3e} m/s²"
        );
        assert!(drag > 1.0, "{drag:e}");
        assert!(rates.accel[n..]
            .iter()
            .chain(&rates.visc[n..])
            .all(|a| *a == [0.0; 2]));
    }
}
