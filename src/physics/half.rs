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
//! their lists; then every particle adds the buffers that cover it, in chunk order. A particle's
//! partners j > i are read from its *upper row*, the j > i of its list row in the row's order,
//! cut once per list build (a Verlet list lasts tens of steps), so the pass does not scan and
//! skip the half of each row with j ≤ i. The sums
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
use crate::kernel::{GradConsts, Kernel};
use crate::lanes::Pack;
use crate::neighbours::{Domain, NeighbourList};
use crate::pairs::terms;
use crate::pairs::{dot, Neighbours, Pair};
use crate::particles::Particles;
use rayon::prelude::*;
use std::time::{Duration, Instant};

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
    /// What `hi` was found for: the upper rows' source, the chunk length, the fluid count.
    hi_for: Option<ReachKey>,
    /// Evaluations that reused `hi` (the upper rows and chunks unchanged).
    pub hi_kept: u64,
    /// The running maximum of `hi` (to find the first chunk that reaches a particle).
    reach: Vec<usize>,
    /// Evaluations by half pairs, and those that fell back to the two-sided pass.
    pub evaluations: u64,
    pub fallbacks: u64,
    /// Σ over the evaluations of the buffers' span over the fluid count.
    pub span: f64,
    /// A chunk length other than [`chunk_len`]'s (tests: several chunks on a small scene).
    pub chunk: Option<usize>,
    /// The chunks' own time in the last evaluation (each chunk's pairs, timed by the thread
    /// that ran it).
    busy: Vec<Duration>,
    /// Σ over the evaluations of the chunks' time, of the wall time of the loop over the
    /// chunks, and of that wall time times the pool's threads: `busy / capacity` is the share
    /// of the threads' time the loop kept busy (1 on one thread, up to the imbalance and the
    /// hand-offs below 1 on two), a figure of the scaling that does not depend on how fast the
    /// shared machine ran that minute.
    pub busy_total: Duration,
    pub wall_total: Duration,
    pub capacity: Duration,
    /// Pairs per pack (tests: 1, the pairs one at a time, or 4 as arrays; else [`LANES`]).
    #[cfg(test)]
    pub lanes: Option<usize>,
    /// The upper rows: for each fluid particle i, the j > i of its row of the neighbour list,
    /// in the list's order (so the sums are those of a pass over the whole rows that skips
    /// j ≤ i, bit for bit), renewed when the list is rebuilt.
    upper: Upper,
}

/// What an upper-row cut was made from: (the list's build count, its row count, its entries).
type UpperKey = (u64, usize, usize);

/// What the chunks' reach was found for: the upper rows' key, the chunk length, the fluid count.
type ReachKey = (Option<UpperKey>, usize, usize);

impl HalfScratch {
    /// Per chunk, one past the largest fluid index its pairs reach (as last found).
    #[cfg(test)]
    pub(crate) fn chunk_reach(&self) -> &[usize] {
        &self.hi
    }
}

/// Rows i < `n_fluid` of a neighbour list cut to their j > i, and the list they were cut from.
#[derive(Clone, Debug, Default)]
struct Upper {
    offsets: Vec<usize>,
    indices: Vec<u32>,
    /// (the list's build count, its row count, its entry count) when cut.
    from: Option<UpperKey>,
}

impl Upper {
    /// Cut `nl`'s fluid rows to their j > i unless they were cut from this build already.
    fn refresh(&mut self, nl: &NeighbourList, build: u64, n_fluid: usize) {
        let key = (build, nl.len(), nl.pair_count());
        if self.from == Some(key) && self.offsets.len() == n_fluid + 1 {
            return;
        }
        self.offsets.clear();
        self.indices.clear();
        self.offsets.push(0);
        for i in 0..n_fluid {
            self.indices
                .extend(nl.of(i).iter().copied().filter(|&j| j as usize > i));
            self.offsets.push(self.indices.len());
        }
        self.from = Some(key);
    }

    #[inline(always)]
    fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }
}

/// The pairs evaluated side by side ([`crate::lanes`]): four f64 lanes in one AVX register
/// where the build targets AVX (`.cargo/config.toml`); else one pair at a time, since four
/// lanes as an array of f64 compiled to slower code than the scalar pass (SSE2 has two
/// lanes, and LLVM did not keep the array in registers).
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
pub const LANES: usize = 4;
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
type Wide = crate::lanes::Pack4;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
pub const LANES: usize = 1;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
type Wide = crate::lanes::Lanes<1>;

/// What a chunk's rows read: the particles' fields and factors, the pass's constants.
struct Row<'x, K, Dd> {
    kernel: &'x K,
    gc: GradConsts,
    vel: &'x [[f64; 2]],
    rho: &'x [f64],
    mass: &'x [f64],
    press: &'x [f64],
    sound: &'x [f64],
    vol: &'x [f64],
    n_fluid: usize,
    prm: &'x PairParams,
    dd: Dd,
    coeff: f64,
}

impl<K: Kernel<2>, Dd: super::DensityDiffusion<2>> Row<'_, K, Dd> {
    /// The chunk [a, b)'s rows into its buffer (which starts at particle a): each row's
    /// partners within the support in packs of L, the last pack padded with copies of its
    /// first pair (computed, not added).
    #[inline(always)]
    fn chunk<const L: usize, P: Pack<L>, const FS: bool>(
        &self,
        src: &Neighbours<'_, K, 2>,
        upper: &Upper,
        a: usize,
        b: usize,
        buf: &mut [Slot<2>],
    ) {
        let r2_max = src.support2();
        for i in a..b {
            // Particle i's slot in registers over its row: its partners are j > i, so no
            // pair of the row writes it (the same sums in the same order as adding in
            // place, without a store and reload per pair).
            let mut si = buf[i - a];
            let (mut js, mut xs, mut m) = ([0usize; L], [[0.0; 2]; L], 0);
            for &j in upper.of(i) {
                let j = j as usize;
                let x = src.x_ij(i, j);
                if dot(&x, &x) < r2_max {
                    (js[m], xs[m]) = (j, x);
                    m += 1;
                    if m == L {
                        self.pack::<L, P, FS>(i, &js, &xs, L, &mut si, buf, a);
                        m = 0;
                    }
                }
            }
            if m > 0 {
                for l in m..L {
                    (js[l], xs[l]) = (js[0], xs[0]);
                }
                self.pack::<L, P, FS>(i, &js, &xs, m, &mut si, buf, a);
            }
            buf[i - a] = si;
        }
    }

    /// The pairs (i, js[l]) at x_ij = xs[l], l < m, added to i's slot `si` and to each fluid
    /// j's slot, pair by pair in the row's order; the terms computed in L lanes.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pack<const L: usize, P: Pack<L>, const FS: bool>(
        &self,
        i: usize,
        js: &[usize; L],
        xs: &[[f64; 2]; L],
        m: usize,
        si: &mut Slot<2>,
        buf: &mut [Slot<2>],
        a: usize,
    ) {
        const D: usize = 2;
        let (vi, rhoi, fi, ci, mi) = (
            &self.vel[i],
            self.rho[i],
            self.press[i],
            self.sound[i],
            self.mass[i],
        );
        let at = |f: &[f64]| P::from_fn(|l| f[js[l]]);
        let s = P::splat;
        let x: [P; D] = std::array::from_fn(|k| P::from_fn(|l| xs[l][k]));
        let p = Pair::lanes::<K, L>(self.kernel, &self.gc, x);
        let vij: [P; D] = std::array::from_fn(|k| s(vi[k]) - P::from_fn(|l| self.vel[js[l]][k]));
        let (mj, rhoj) = (at(self.mass), at(self.rho));
        let fluid: [bool; L] = std::array::from_fn(|l| js[l] < self.n_fluid);
        // Per unit mass: the continuity term, the pressure term, the viscous term.
        let cont = terms::continuity(s(1.0), &vij, &p);
        let dp = terms::pressure_acceleration_factors::<Symmetric, P, D>(
            s(1.0),
            s(fi),
            at(self.press),
            &p,
        );
        let cbar = s(0.5) * (s(ci) + at(self.sound));
        let rhobar = s(0.5) * (s(rhoi) + rhoj);
        let mut dv = terms::artificial_viscosity(
            &self.prm.av,
            self.prm.h,
            self.prm.eta2,
            s(1.0),
            &vij,
            cbar,
            rhobar,
            &p,
        );
        if FS {
            // No viscous term with a free-slip wall particle: exactly +0.
            let keep = P::mask(fluid);
            dv = dv.map(|d| d.keep(keep));
        }
        let arr = |v: [P; D]| v.map(P::to_array);
        let (mdp, mdv, mcont) = (
            arr(dp.map(|d| mj * d)),
            arr(dv.map(|d| mj * d)),
            (mj * cont).to_array(),
        );
        let (idp, idv, icont) = (
            arr(dp.map(|d| s(mi) * d)),
            arr(dv.map(|d| s(mi) * d)),
            (s(mi) * cont).to_array(),
        );
        // The Cleary–Monaghan factor x_ij·∇_i W_ij/(r² + η²) is symmetric; ψ is taken from
        // each side (Fourtakas' ψ_ji ≠ −ψ_ij beyond first order). A wall lane reads ψ of
        // (i, i) (its value is not added: the diffusion acts between fluid particles).
        let (diff_i, diff_j) = if Dd::ON {
            let lap = terms::density_diffusion(s(self.coeff), s(1.0), s(1.0), &p, self.prm.eta2);
            let jd: [usize; L] = std::array::from_fn(|l| if fluid[l] { js[l] } else { i });
            let (psi_ij, psi_ji) = self.dd.psi_pair_lanes::<L, P>(i, &jd, rhoi, rhoj, &p.x_ij);
            (
                (lap * psi_ij * at(self.vol)).to_array(),
                (lap * psi_ji * s(self.vol[i])).to_array(),
            )
        } else {
            ([0.0; L], [0.0; L])
        };
        for l in 0..m {
            for k in 0..D {
                si.acc[k] += mdp[k][l];
                si.visc[k] += mdv[k][l];
            }
            si.cont += mcont[l];
            if Dd::ON && fluid[l] {
                si.diff += diff_i[l];
            }
            if !fluid[l] {
                continue;
            }
            // Particle j's side: ∇_j W_ji = −∇_i W_ij, v_ji·∇_j W_ji = v_ij·∇_i W_ij, the
            // pressure and viscous coefficients symmetric in (i, j).
            let sj = &mut buf[js[l] - a];
            for k in 0..D {
                sj.acc[k] -= idp[k][l];
                sj.visc[k] -= idv[k][l];
            }
            sj.cont += icont[l];
            if Dd::ON {
                sj.diff += diff_j[l];
            }
        }
    }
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
    build: u64,
) where
    K: Kernel<2>,
    Dd: super::DensityDiffusion<2>,
{
    const D: usize = 2;
    let n_fluid = parts.n_fluid;
    let n = parts.len();
    let len = scratch.chunk.unwrap_or_else(|| chunk_len(n_fluid)).max(1);
    let n_chunks = n_fluid.div_ceil(len);
    scratch.upper.refresh(nl, build, n_fluid);
    let upper = &scratch.upper;
    // Each chunk's reach, and the fallback where the order has degraded: functions of the
    // upper rows and the chunk length only, so found again only when either changed (a list
    // lasts tens of evaluations).
    let hi_key = (upper.from, len, n_fluid);
    if scratch.hi_for == Some(hi_key) && scratch.hi.len() == n_chunks {
        scratch.hi_kept += 1;
    } else {
        scratch.hi.resize(n_chunks, 0);
        scratch.hi.par_iter_mut().enumerate().for_each(|(c, hi)| {
            let (a, b) = (c * len, ((c + 1) * len).min(n_fluid));
            // A plain loop over the chunk's upper rows (CSR: its rows a..b are one run).
            let mut reach = b;
            for &j in &upper.indices[upper.offsets[a]..upper.offsets[b]] {
                let j = j as usize;
                if j < n_fluid && j >= reach {
                    reach = j + 1;
                }
            }
            *hi = reach;
        });
        scratch.hi_for = Some(hi_key);
    }
    let span: usize = (0..n_chunks).map(|c| scratch.hi[c] - c * len).sum();
    scratch.evaluations += 1;
    scratch.span += span as f64 / n_fluid.max(1) as f64;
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
    scratch.busy.resize(n_chunks, Duration::ZERO);
    let hi = &scratch.hi;
    #[cfg(test)]
    let lanes = scratch.lanes;
    let row = Row {
        kernel,
        gc: *src.grad_consts(),
        vel,
        rho,
        mass,
        press,
        sound,
        vol,
        n_fluid,
        prm,
        dd,
        coeff,
    };
    let wall = Instant::now();
    // One chunk per job (`with_max_len(1)`, see [`super::PAIR_JOB`]).
    scratch
        .bufs
        .par_iter_mut()
        .zip(scratch.busy.par_iter_mut())
        .with_max_len(1)
        .enumerate()
        .for_each(|(c, (buf, busy))| {
            let start = Instant::now();
            let (a, b) = (c * len, ((c + 1) * len).min(n_fluid));
            buf.clear();
            buf.resize(hi[c] - a, Slot::default());
            #[cfg(test)]
            match lanes {
                Some(1) => row.chunk::<1, crate::lanes::Lanes<1>, FS>(&src, upper, a, b, buf),
                Some(4) => row.chunk::<4, crate::lanes::Lanes<4>, FS>(&src, upper, a, b, buf),
                _ => row.chunk::<LANES, Wide, FS>(&src, upper, a, b, buf),
            }
            #[cfg(not(test))]
            row.chunk::<LANES, Wide, FS>(&src, upper, a, b, buf);
            *busy = start.elapsed();
        });
    let wall = wall.elapsed();
    scratch.wall_total += wall;
    scratch.capacity += wall * rayon::current_num_threads() as u32;
    scratch.busy_total += scratch.busy.iter().sum::<Duration>();
    // Every particle adds the buffers that cover it, in chunk order.
    let (bufs, reach) = (&scratch.bufs, &scratch.reach);
    out.accel
        .par_iter_mut()
        .zip(out.visc.par_iter_mut().zip(out.drho.par_iter_mut()))
        .with_max_len(super::PAIR_JOB)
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
    use crate::neighbours::{find_neighbours, Domain};

    /// The upper rows are the list's rows cut to j > i in the list's order, cut again only
    /// when the list was rebuilt (another build count, or another list's shape), and the
    /// fluid's rows only.
    #[test]
    fn the_upper_rows_follow_the_list_they_were_cut_from() {
        let domain = Domain::bounded([0.0, 0.0], [1.0, 1.0]);
        let lattice = |shift: f64| -> Vec<[f64; 2]> {
            (0..100)
                .map(|k| {
                    let s = shift * ((k * 7 % 11) as f64 - 5.0);
                    [
                        0.05 + 0.1 * (k % 10) as f64 + s,
                        0.05 + 0.1 * (k / 10) as f64 - s,
                    ]
                })
                .collect()
        };
        let (a, b) = (lattice(0.0), lattice(0.004));
        let (nl_a, nl_b) = (
            find_neighbours(&domain, 0.25, &a).unwrap(),
            find_neighbours(&domain, 0.25, &b).unwrap(),
        );
        let n_fluid = 90;
        let cut = |nl: &crate::neighbours::NeighbourList, i: usize| -> Vec<u32> {
            nl.of(i)
                .iter()
                .copied()
                .filter(|&j| j as usize > i)
                .collect()
        };
        let mut up = super::Upper::default();
        up.refresh(&nl_a, 1, n_fluid);
        assert_eq!(up.offsets.len(), n_fluid + 1);
        for i in 0..n_fluid {
            assert_eq!(up.of(i), &cut(&nl_a, i)[..], "row {i}");
        }
        // The same build and shape: kept (given a list of the same shape with each row
        // reversed, which the build count says is the same one). A new build, or a list of
        // another shape: cut again.
        let mut reversed = nl_a.clone();
        for i in 0..reversed.len() {
            reversed.indices[reversed.offsets[i]..reversed.offsets[i + 1]].reverse();
        }
        up.refresh(&reversed, 1, n_fluid);
        for i in 0..n_fluid {
            assert_eq!(up.of(i), &cut(&nl_a, i)[..], "row {i} kept");
        }
        assert_ne!(cut(&reversed, 0), cut(&nl_a, 0));
        up.refresh(&reversed, 2, n_fluid);
        assert_eq!(up.of(0), &cut(&reversed, 0)[..], "recut at a new build");
        assert_ne!(nl_a.pair_count(), nl_b.pair_count());
        up.refresh(&nl_b, 2, n_fluid);
        let mut differs = 0;
        for i in 0..n_fluid {
            assert_eq!(up.of(i), &cut(&nl_b, i)[..], "row {i} after the rebuild");
            differs += (cut(&nl_a, i) != cut(&nl_b, i)) as usize;
        }
        assert!(
            differs > 0,
            "the two lists must differ for this test to see the recut"
        );
        // Another fluid count with the same build: cut again.
        up.refresh(&nl_b, 2, 50);
        assert_eq!(up.offsets.len(), 51);
    }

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
