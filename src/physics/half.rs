//! The fused momentum-and-continuity pass with each fluid–fluid pair evaluated once, for both
//! particles (issue 11): the pair terms of the symmetric pressure form, the artificial
//! viscosity, the continuity equation and the density diffusion are antisymmetric or
//! symmetric under i ↔ j, so one [`Pair`] (one square root, one kernel gradient, one division
//! of each term) gives particle i's contribution and particle j's.
//!
//! Determinism without atomics: the fluid particles are cut into fixed chunks
//! ([`chunk_len`], a function of the particle count only, not of the threads). A chunk
//! [a, b) sums its pairs (i, j > i), i in the chunk, into a buffer of its own that spans
//! [a, hi) (hi − 1 the largest fluid partner of the chunk), in the order of its particles and
//! their lists; then every particle adds the buffers that cover it, in chunk order. The sums
//! are therefore the same on any number of threads, though not bitwise those of the two-sided
//! pass ([`super::rates::pair_rates`]; they agree to round-off, tested). Fluid–wall pairs are
//! summed from the fluid side as in the two-sided pass (the wall particles' indices follow the
//! fluid's, so a buffer reaching them would span the whole fluid), and a wall particle's
//! continuity is its own sum over its list.
//!
//! A chunk's buffer is short when the particle order keeps neighbours close in index (the
//! lattice order of the blocks: a few lattice rows); where the order has degraded so far that
//! the buffers would span more than [`MAX_SPAN`] times the fluid particles, the evaluation
//! falls back to the two-sided pass (counted in [`HalfScratch::fallbacks`]).

use super::rates::{continuity_of, particle_factors, Rates};
use super::{PairParams, Symmetric, Tait};
use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use crate::pairs::terms;
use crate::pairs::{sub, Neighbours};
use crate::particles::Particles;
use rayon::prelude::*;

/// The fallback threshold: Σ over chunks of their buffer spans, in fluid particles.
pub const MAX_SPAN: usize = 4;

/// Fluid particles per chunk: n/32 (so that two threads share 32 chunks), at least 1 024 and at
/// most 16 384. A function of the count only, so the sums do not depend on the threads.
pub fn chunk_len(n_fluid: usize) -> usize {
    (n_fluid / 32).clamp(1024, 16384)
}

/// The chunks' buffers, kept between evaluations (no allocation once they have grown).
#[derive(Clone, Debug, Default)]
pub struct HalfScratch {
    bufs: Vec<Vec<Slot<2>>>,
    /// Per chunk, one past its largest fluid index reached.
    hi: Vec<usize>,
    /// The running maximum of `hi` (to find the first chunk that reaches a particle).
    reach: Vec<usize>,
    /// Evaluations by half pairs, and those that fell back to the two-sided pass.
    pub evaluations: u64,
    pub fallbacks: u64,
    /// A chunk length other than [`chunk_len`]'s (tests: several chunks on a small scene).
    pub chunk: Option<usize>,
}

/// One particle's sums in a chunk's buffer.
#[derive(Clone, Copy, Debug)]
pub struct Slot<const D: usize> {
    /// The pressure acceleration.
    acc: [f64; D],
    /// The viscous acceleration.
    visc: [f64; D],
    /// The continuity sum and the diffusion sum.
    cont: f64,
    diff: f64,
}

impl<const D: usize> Default for Slot<D> {
    fn default() -> Self {
        Slot {
            acc: [0.0; D],
            visc: [0.0; D],
            cont: 0.0,
            diff: 0.0,
        }
    }
}

/// The fused pass (symmetric pressure form, artificial viscosity, no laminar viscosity) with
/// each fluid–fluid pair once: the rates of [`super::rates::pair_rates`] with `CONT`, to
/// round-off. `FS`: free-slip wall particles (no viscous term with them).
#[allow(clippy::too_many_arguments)]
pub fn pair_rates_half<K, Dd, const FS: bool>(
    kernel: &K,
    parts: &Particles<2>,
    nl: &NeighbourList,
    domain: &Domain<2>,
    eos: &Tait,
    prm: &PairParams,
    dd: Dd,
    out: &mut Rates<2>,
    scratch: &mut HalfScratch,
) where
    K: Kernel<2>,
    Dd: super::DensityDiffusion<2>,
{
    const D: usize = 2;
    let n_fluid = parts.n_fluid;
    let n = parts.len();
    let len = scratch.chunk.unwrap_or_else(|| chunk_len(n_fluid)).max(1);
    let n_chunks = n_fluid.div_ceil(len);
    // Each chunk's reach, and the fallback where the order has degraded.
    scratch.hi.resize(n_chunks, 0);
    scratch.hi.par_iter_mut().enumerate().for_each(|(c, hi)| {
        let (a, b) = (c * len, ((c + 1) * len).min(n_fluid));
        // A plain loop over the chunk's part of the list (the list is CSR: its rows a..b are
        // one run).
        let mut reach = b;
        for &j in &nl.indices[nl.offsets[a]..nl.offsets[b]] {
            let j = j as usize;
            if j < n_fluid && j >= reach {
                reach = j + 1;
            }
        }
        *hi = reach;
    });
    let span: usize = (0..n_chunks).map(|c| scratch.hi[c] - c * len).sum();
    scratch.evaluations += 1;
    if span > MAX_SPAN * n_fluid.max(1) {
        scratch.fallbacks += 1;
        super::rates::pair_rates::<K, Symmetric, Dd, true, false, FS, true, D>(
            kernel, parts, nl, domain, eos, prm, dd, out,
        );
        return;
    }
    scratch.reach.clear();
    let mut m = 0;
    for &h in &scratch.hi {
        m = m.max(h);
        scratch.reach.push(m);
    }
    particle_factors::<Symmetric, Dd, true, true, D>(parts, eos, out);
    let (pos, vel, rho, mass) = (
        &parts.position,
        &parts.velocity,
        &parts.density,
        &parts.mass,
    );
    let src = Neighbours::new(kernel, prm.h, domain, pos, nl);
    let coeff = dd.coeff();
    let (sound, press, vol) = (&out.sound, &out.press, &out.vol);
    scratch.bufs.resize_with(n_chunks, Vec::new);
    let hi = &scratch.hi;
    scratch
        .bufs
        .par_iter_mut()
        .enumerate()
        .for_each(|(c, buf)| {
            let (a, b) = (c * len, ((c + 1) * len).min(n_fluid));
            buf.clear();
            buf.resize(hi[c] - a, Slot::default());
            for i in a..b {
                let (vi, rhoi, fi, ci, mi) = (&vel[i], rho[i], press[i], sound[i], mass[i]);
                for p in src.upper_pairs(i) {
                    let j = p.j;
                    let mj = mass[j];
                    let vij = sub(vi, &vel[j]);
                    // Per unit mass: the continuity term, the pressure term, the viscous term.
                    let cont = terms::continuity(1.0, &vij, &p);
                    let dp =
                        terms::pressure_acceleration_factors::<Symmetric, D>(1.0, fi, press[j], &p);
                    let fluid_j = j < n_fluid;
                    let dv = if !FS || fluid_j {
                        let cbar = 0.5 * (ci + sound[j]);
                        let rhobar = 0.5 * (rhoi + rho[j]);
                        terms::artificial_viscosity(
                            &prm.av, prm.h, prm.eta2, 1.0, &vij, cbar, rhobar, &p,
                        )
                    } else {
                        [0.0; D]
                    };
                    let si = &mut buf[i - a];
                    for k in 0..D {
                        si.acc[k] += mj * dp[k];
                        si.visc[k] += mj * dv[k];
                    }
                    si.cont += mj * cont;
                    let lap_ij = if Dd::ON && fluid_j {
                        // The Cleary–Monaghan factor x_ij·∇_i W_ij/(r² + η²) is symmetric; ψ
                        // is taken from each side (Fourtakas' ψ_ji ≠ −ψ_ij beyond first order).
                        let lap = terms::density_diffusion(coeff, 1.0, 1.0, &p, prm.eta2);
                        si.diff += lap * dd.psi(i, j, rhoi, rho[j], &p.x_ij) * vol[j];
                        lap
                    } else {
                        0.0
                    };
                    if !fluid_j {
                        continue;
                    }
                    // Particle j's side: ∇_j W_ji = −∇_i W_ij, v_ji·∇_j W_ji = v_ij·∇_i W_ij,
                    // the pressure and viscous coefficients symmetric in (i, j).
                    let sj = &mut buf[j - a];
                    for k in 0..D {
                        sj.acc[k] -= mi * dp[k];
                        sj.visc[k] -= mi * dv[k];
                    }
                    sj.cont += mi * cont;
                    if Dd::ON {
                        let neg: [f64; D] = p.x_ij.map(|x| -x);
                        sj.diff += lap_ij * dd.psi(j, i, rho[j], rhoi, &neg) * vol[i];
                    }
                }
            }
        });
    // Every particle adds the buffers that cover it, in chunk order.
    let (bufs, reach) = (&scratch.bufs, &scratch.reach);
    out.accel
        .par_iter_mut()
        .zip(out.visc.par_iter_mut().zip(out.drho.par_iter_mut()))
        .enumerate()
        .for_each(|(i, (acc_i, (visc_i, drho_i)))| {
            if i >= n_fluid {
                *acc_i = [0.0; D];
                *visc_i = [0.0; D];
                *drho_i = continuity_of(&src, i, vel, mass, rho, n_fluid, prm.eta2, &dd, vol);
                return;
            }
            let own = i / len;
            let first = reach.partition_point(|&r| r <= i);
            let (mut acc, mut visc, mut s, mut diff) = ([0.0; D], [0.0; D], 0.0, 0.0);
            for c in first..=own {
                if hi[c] <= i {
                    continue;
                }
                let slot = &bufs[c][i - c * len];
                for k in 0..D {
                    acc[k] += slot.acc[k];
                    visc[k] += slot.visc[k];
                }
                s += slot.cont;
                diff += slot.diff;
            }
            for k in 0..D {
                acc[k] += visc[k];
            }
            *acc_i = acc;
            *visc_i = visc;
            *drho_i = s + diff;
        });
    debug_assert_eq!(out.accel.len(), n);
}

#[cfg(test)]
mod tests {
    /// The chunk length is the README's rule, n/32 between 1 024 and 16 384 (so that two
    /// threads share about 32 chunks at 1e5 fluid particles). The sums are the same on any
    /// thread count for any chunk length, so only this rule pins which one a run uses; the
    /// tests of the pass itself set their own (`HalfScratch::chunk`). (Sample 5/7 of
    /// src/physics missed n/32 → n·32.)
    #[test]
    fn the_chunk_length_is_a_32nd_of_the_fluid_within_its_bounds() {
        for (n, want) in [
            (1_000, 1_024),
            (10_000, 1_024),
            (100_000, 3_125),
            (320_000, 10_000),
            (1_000_000, 16_384),
        ] {
            assert_eq!(super::chunk_len(n), want, "n = {n}");
        }
    }
}
