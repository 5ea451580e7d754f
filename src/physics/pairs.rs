//! The pair loops of the explicit solver.
//!
//! Momentum (2.55, E.4–E.9): dv_i/dt = Σ_j m_j (c_ij − Π_ij) ∇_i W_ij + ν-term + g, with c_ij
//! from the [`PressureForm`]; continuity: dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij; artificial viscosity
//! (Monaghan 1992, 2.44–2.49): Π_ij = (s·α c̄_ij φ_ij + β φ_ij²)/ρ̄_ij for v_ij·x_ij < 0,
//! φ_ij = h v_ij·x_ij/(r_ij² + η²), s = −1 (dissipative) or +1 (as printed); laminar viscosity
//! (Cleary & Monaghan 1999, 3.31, in Morris' symmetric weighting):
//! ν Σ_j m_j (1/ρ_i + 1/ρ_j) v_ij (x_ij·∇_i W_ij)/(r_ij² + η²), which is ν∇²v with the
//! factor 2 of the correct (4.42) when ρ_i = ρ_j.
//!
//! Every pair term is antisymmetric under i ↔ j (times m_i), so linear momentum is conserved
//! to round-off. The viscous part of the acceleration is returned separately: the integrators
//! count its work in every kick as the dissipated energy of the diagnostics.

use super::{PairParams, PressureForm, Tait};
use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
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
}

impl<const D: usize> Rates<D> {
    pub fn resize(&mut self, n: usize) {
        self.accel.resize(n, [0.0; D]);
        self.drho.resize(n, 0.0);
        self.visc.resize(n, [0.0; D]);
    }
}

#[inline(always)]
fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// The momentum pair loop with the chosen terms compiled in (fluid particles only; walls get
/// zero). The continuity equation is a separate pass, [`continuity_rate`], because the
/// integrators evaluate it at other states than the momentum equation.
#[allow(clippy::too_many_arguments)]
pub fn pair_rates<K, P, const AV: bool, const LV: bool, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    eos: &Tait,
    prm: &PairParams,
    out: &mut Rates<D>,
) where
    K: Kernel<D>,
    P: PressureForm,
{
    let n_fluid = parts.n_fluid;
    let pos = &parts.position;
    let vel = &parts.velocity;
    let rho = &parts.density;
    let prs = &parts.pressure;
    let mass = &parts.mass;
    out.accel
        .par_iter_mut()
        .zip(out.visc.par_iter_mut())
        .enumerate()
        .for_each(|(i, (acc_i, visc_i))| {
            let (xi, vi, rhoi, pi) = (&pos[i], &vel[i], rho[i], prs[i]);
            let fluid = i < n_fluid;
            let ci = if AV { eos.sound_speed(rhoi) } else { 0.0 };
            let mut acc = [0.0; D];
            let mut visc = [0.0; D];
            if !fluid {
                *acc_i = acc;
                *visc_i = visc;
                return;
            }
            for &j in nl.of(i) {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let x = domain.separation(xi, &pos[j]);
                let r2 = dot(&x, &x);
                let r = r2.sqrt();
                let g = kernel.grad(&x, r, prm.h);
                let mj = mass[j];
                let vij: [f64; D] = std::array::from_fn(|k| vi[k] - vel[j][k]);
                let c = P::coeff(pi, rhoi, prs[j], rho[j]);
                for k in 0..D {
                    acc[k] += mj * c * g[k];
                }
                if AV {
                    let vx = dot(&vij, &x);
                    if vx < 0.0 {
                        let phi = prm.h * vx / (r2 + prm.eta2);
                        let cbar = 0.5 * (ci + eos.sound_speed(rho[j]));
                        let rhobar = 0.5 * (rhoi + rho[j]);
                        let pij = (prm.av_alpha * cbar * phi + prm.av_beta * phi * phi) / rhobar;
                        for k in 0..D {
                            visc[k] -= mj * pij * g[k];
                        }
                    }
                }
                if LV {
                    let f =
                        mj * prm.nu * (1.0 / rhoi + 1.0 / rho[j]) * dot(&x, &g) / (r2 + prm.eta2);
                    for k in 0..D {
                        visc[k] += f * vij[k];
                    }
                }
            }
            for k in 0..D {
                acc[k] += visc[k];
            }
            *acc_i = acc;
            *visc_i = visc;
        });
}

/// The continuity equation dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij at the given positions and
/// velocities (fluid and wall particles alike), over a neighbour list built at nearby
/// positions: kernels whose gradient vanishes at the support edge lose only O(δ²) from pairs
/// that enter the support between the list and the evaluation.
#[allow(clippy::too_many_arguments)]
pub fn continuity_rate<K: Kernel<D>, const D: usize>(
    kernel: &K,
    pos: &[[f64; D]],
    vel: &[[f64; D]],
    mass: &[f64],
    nl: &NeighbourList,
    domain: &Domain<D>,
    h: f64,
    out: &mut [f64],
) {
    out.par_iter_mut().enumerate().for_each(|(i, d)| {
        let mut s = 0.0;
        for &j in nl.of(i) {
            let j = j as usize;
            if j == i {
                continue;
            }
            let x = domain.separation(&pos[i], &pos[j]);
            let g = kernel.grad(&x, dot(&x, &x).sqrt(), h);
            let vij: [f64; D] = std::array::from_fn(|k| vel[i][k] - vel[j][k]);
            s += mass[j] * dot(&vij, &g);
        }
        *d = s;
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
    let pos = &parts.position;
    out.par_iter_mut().enumerate().for_each(|(i, rho)| {
        let mut s = 0.0;
        for &j in nl.of(i) {
            let j = j as usize;
            let x = domain.separation(&pos[i], &pos[j]);
            s += parts.mass[j] * kernel.value(&x, dot(&x, &x).sqrt(), h);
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
                let w = kernel.value(&x, dot(&x, &x).sqrt(), h);
                let f = eps * parts.mass[j] / (0.5 * (parts.density[i] + parts.density[j])) * w;
                for k in 0..D {
                    s[k] += f * (parts.velocity[j][k] - parts.velocity[i][k]);
                }
            }
        }
        *dv = s;
    });
}

/// Variable smoothing length (dissertation 2.36–2.40; Springel & Hernquist 2002, Price 2012):
/// h_i = η (m_i/ρ_i)^(1/d) with ρ_i = Σ_j m_j W(r_ij, h_i), solved together by Newton
/// iterations per particle, and Ω_i = 1 − (∂h_i/∂ρ_i) Σ_j m_j ∂W_ij(h_i)/∂h_i with
/// ∂h/∂ρ = −h/(dρ) (the printed (2.38) lacks the 1/d). Returns the iterations used (max over
/// particles); `h` holds the previous values on entry (the initial guess).
#[allow(clippy::too_many_arguments)]
pub fn solve_h<K: Kernel<D>, const D: usize>(
    kernel: &K,
    parts: &Particles<D>,
    nl: &NeighbourList,
    domain: &Domain<D>,
    eta: f64,
    h: &mut [f64],
    rho: &mut [f64],
    omega: &mut [f64],
) -> usize {
    let pos = &parts.position;
    let mass = &parts.mass;
    let d = D as f64;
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
                let done = ((new - hh) / hh).abs() < 1e-12 || it >= 30;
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
                    *oi = 1.0 + hh / (d * rho_i) * dsum;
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
                    for k in 0..D {
                        acc[k] -= mj * (fi * gi[k] + fj * gj[k]);
                    }
                    if AV || LV {
                        let g: [f64; D] = std::array::from_fn(|k| 0.5 * (gi[k] + gj[k]));
                        let hb = 0.5 * (h[i] + h[j]);
                        let eta2 = crate::ops::ETA2_FACTOR * hb * hb;
                        let vij: [f64; D] = std::array::from_fn(|k| vel[i][k] - vel[j][k]);
                        if AV {
                            let vx = dot(&vij, &x);
                            if vx < 0.0 {
                                let phi = hb * vx / (r2 + eta2);
                                let cbar = 0.5 * (ci + eos.sound_speed(rho[j]));
                                let pij = (prm.av_alpha * cbar * phi + prm.av_beta * phi * phi)
                                    / (0.5 * (rho[i] + rho[j]));
                                for k in 0..D {
                                    visc[k] -= mj * pij * g[k];
                                }
                            }
                        }
                        if LV {
                            let f = mj * prm.nu * (1.0 / rho[i] + 1.0 / rho[j]) * dot(&x, &g)
                                / (r2 + eta2);
                            for k in 0..D {
                                visc[k] += f * vij[k];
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
