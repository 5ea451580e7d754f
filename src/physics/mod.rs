//! Physics terms of the weakly compressible equations (dissertation 2.42–2.49, 3.26–3.31,
//! App. D, App. E): the Tait equation of state, the pressure-gradient forms, Monaghan's
//! artificial viscosity and the Cleary–Monaghan laminar viscosity.
//!
//! Each term the pair loop can contain is a static choice: the pressure form is a type, and
//! artificial viscosity, laminar viscosity and the continuity equation are const-generic
//! switches, so a term a scene does not enable is compiled out of its loop.

pub mod half;
pub mod rates;

/// The most particles in one job of a per-particle pair loop (and one chunk per job in the
/// half-pair pass, [`half`]). Rayon splits a loop adaptively: on two threads into four quarters,
/// a quarter further only where the other thread stole it, so the thread that keeps its last
/// quarter runs it alone while the other waits, and a pair loop's cost per particle is not
/// uniform (the free surface, the walls, the wall particles' own sums at the end of the arrays).
/// Jobs of at most this many particles (~12 000 pairs at 24 neighbours, a fraction of a
/// millisecond) let the two threads end within one job of each other. The sums do not depend
/// on it: each particle's slot is written by one job.
pub const PAIR_JOB: usize = 512;

use crate::lanes::{Pack, Real};
use serde::{Deserialize, Serialize};

/// x^e by repeated multiplication ([`powi`], a few ulps) when e is a small integer — γ = 7 and
/// its sound-speed exponent (γ − 1)/2 = 3, the usual case — else `powf`: the EOS is evaluated
/// for every particle at every step, and `powf` was a fifth of the dam break's step with it.
/// The integer test is a conversion and a comparison (`e.fract()` was a call to libm's
/// `trunc` per particle, 1 % of the benchmark dam break's profile).
#[inline(always)]
pub fn ratio_pow(x: f64, e: f64) -> f64 {
    let k = e as i32;
    if k as f64 == e && k.unsigned_abs() <= 16 {
        powi(x, k)
    } else {
        x.powf(e)
    }
}

/// x^m by binary powering, inlined: the multiplications of `f64::powi` with a run-time
/// exponent (compiler-rt's and libgcc's `__powidf2`: y = x if m is odd, then x ← x², and
/// y ← y·x at each set bit), in the same order, so the same bits without the call
/// (`__powidf2` was 1.5 % of the benchmark dam break's profile).
#[inline(always)]
pub fn powi(mut x: f64, m: i32) -> f64 {
    let mut n = m.unsigned_abs();
    let mut y = if n & 1 == 1 { x } else { 1.0 };
    loop {
        n >>= 1;
        if n == 0 {
            break;
        }
        x *= x;
        if n & 1 == 1 {
            y *= x;
        }
    }
    if m < 0 {
        1.0 / y
    } else {
        y
    }
}

/// Tait equation of state P = B((ρ/ρ0)^γ − 1), B = ρ0 c0²/γ (Monaghan 1994; Batchelor 1967).
#[derive(Clone, Copy, Debug)]
pub struct Tait {
    pub rho0: f64,
    pub c0: f64,
    pub gamma: f64,
    pub b: f64,
    /// Evaluate P at max(ρ, ρ0) (no negative pressure; Hughes & Graham 2010).
    pub clamp: bool,
    /// Background pressure p_b added to P.
    pub background: f64,
}

impl Tait {
    pub fn new(rho0: f64, c0: f64, gamma: f64) -> Self {
        Tait {
            rho0,
            c0,
            gamma,
            b: rho0 * c0 * c0 / gamma,
            clamp: false,
            background: 0.0,
        }
    }

    #[inline(always)]
    pub fn pressure(&self, rho: f64) -> f64 {
        let r = if self.clamp { rho.max(self.rho0) } else { rho };
        self.b * (ratio_pow(r / self.rho0, self.gamma) - 1.0) + self.background
    }

    /// The wall particles' pressure: never negative, so that walls push and never pull
    /// (the density floor of DualSPHysics' dynamic boundary).
    #[inline(always)]
    pub fn wall_pressure(&self, rho: f64) -> f64 {
        self.b * (ratio_pow(rho.max(self.rho0) / self.rho0, self.gamma) - 1.0)
    }

    /// c(ρ) = √(dP/dρ) = c0 (ρ/ρ0)^((γ−1)/2).
    #[inline(always)]
    pub fn sound_speed(&self, rho: f64) -> f64 {
        self.c0 * ratio_pow(rho / self.rho0, 0.5 * (self.gamma - 1.0))
    }

    /// Density of a given pressure (inverse EOS), for hydrostatic initial states.
    pub fn density(&self, p: f64) -> f64 {
        self.rho0 * (1.0 + p / self.b).powf(1.0 / self.gamma)
    }

    /// Specific internal energy u(ρ) = ∫_{ρ0}^{ρ} P/ρ′² dρ′, so that du/dt = (P/ρ²) dρ/dt:
    /// u = B[ρ^(γ−1)/((γ−1)ρ0^γ) + 1/ρ] − B[1/((γ−1)ρ0) + 1/ρ0].
    /// With a background pressure p_b, u gains p_b (1/ρ0 − 1/ρ).
    pub fn internal_energy(&self, rho: f64) -> f64 {
        let bg = self.background * (1.0 / self.rho0 - 1.0 / rho);
        if self.clamp && rho < self.rho0 {
            return bg;
        }
        let g = self.gamma;
        let f = |r: f64| r.powf(g - 1.0) / ((g - 1.0) * self.rho0.powf(g)) + 1.0 / r;
        self.b * (f(rho) - f(self.rho0)) + bg
    }
}

/// A density-diffusion model: the density difference ψ_ij that the δ-term of the continuity
/// equation diffuses between fluid particles i and j ([`crate::pairs::terms::density_diffusion`]).
/// A static choice: the continuity loop is compiled once per model, and [`NoDiffusion`]
/// compiles the term out.
pub trait DensityDiffusion<const D: usize>: Copy + Send + Sync {
    /// Whether the term exists (false: compiled out).
    const ON: bool;
    /// δ h c0.
    fn coeff(&self) -> f64;
    /// ψ_ij for the pair (i, j) with x_ij = x_i − x_j.
    fn psi(&self, i: usize, j: usize, rho_i: f64, rho_j: f64, x_ij: &[f64; D]) -> f64;
    /// (ψ_ij, ψ_ji), ψ_ji being [`Self::psi`] of (j, i) at x_ji = −x_ij: both sides of a pair in
    /// the half pass ([`half`]). A model may share work between the two; the values are
    /// [`Self::psi`]'s, bit for bit (tested).
    #[inline(always)]
    fn psi_pair(&self, i: usize, j: usize, rho_i: f64, rho_j: f64, x_ij: &[f64; D]) -> (f64, f64) {
        let x_ji = x_ij.map(|x| -x);
        (
            self.psi(i, j, rho_i, rho_j, x_ij),
            self.psi(j, i, rho_j, rho_i, &x_ji),
        )
    }
    /// [`Self::psi_pair`] for the pairs (i, j_l) of L lanes, bit for bit lane by lane (by
    /// default it is called lane by lane).
    #[inline(always)]
    fn psi_pair_lanes<const L: usize, P: Pack<L>>(
        &self,
        i: usize,
        j: &[usize; L],
        rho_i: f64,
        rho_j: P,
        x_ij: &[P; D],
    ) -> (P, P) {
        let (rho_j, x) = (rho_j.to_array(), x_ij.map(P::to_array));
        let p: [(f64, f64); L] = std::array::from_fn(|l| {
            self.psi_pair(i, j[l], rho_i, rho_j[l], &std::array::from_fn(|k| x[k][l]))
        });
        (P::from_fn(|l| p[l].0), P::from_fn(|l| p[l].1))
    }
}

/// No density diffusion.
#[derive(Clone, Copy, Debug)]
pub struct NoDiffusion;

impl<const D: usize> DensityDiffusion<D> for NoDiffusion {
    const ON: bool = false;
    fn coeff(&self) -> f64 {
        0.0
    }
    #[inline(always)]
    fn psi(&self, _: usize, _: usize, _: f64, _: f64, _: &[f64; D]) -> f64 {
        0.0
    }
}

/// Molteni & Colagrossi 2009 (Comput. Phys. Commun. 180:861): ψ_ij = ρ_i − ρ_j, the plain
/// Laplacian of ρ. It also diffuses the hydrostatic density gradient where the kernel support
/// is truncated (free surface, walls), so a still tank drifts.
#[derive(Clone, Copy, Debug)]
pub struct MolteniColagrossi {
    pub coeff: f64,
}

impl<const D: usize> DensityDiffusion<D> for MolteniColagrossi {
    const ON: bool = true;
    fn coeff(&self) -> f64 {
        self.coeff
    }
    #[inline(always)]
    fn psi(&self, _: usize, _: usize, rho_i: f64, rho_j: f64, _: &[f64; D]) -> f64 {
        rho_i - rho_j
    }
    #[inline(always)]
    fn psi_pair_lanes<const L: usize, P: Pack<L>>(
        &self,
        _: usize,
        _: &[usize; L],
        rho_i: f64,
        rho_j: P,
        _: &[P; D],
    ) -> (P, P) {
        let rho_i = P::splat(rho_i);
        (rho_i - rho_j, rho_j - rho_i)
    }
}

/// Fourtakas et al. 2019 (Comput. Fluids 190:346; DualSPHysics' "DDT2"): ψ_ij = (ρ_i − ρ_j) −
/// ρ^H_ij with the hydrostatic difference ρ^H_ij = ρ0[(1 + ρ0 g·x_ij/B)^(1/γ) − 1] (the Tait
/// density of the hydrostatic pressure over the pair's height difference), so the hydrostatic
/// profile is not diffused. ρ^H is antisymmetric only to first order in ρ0 g·x_ij/B, so the term
/// conserves Σ V dρ/dt to O((ρ0 g h/B)²), not to round-off.
#[derive(Clone, Copy, Debug)]
pub struct Fourtakas<const D: usize> {
    pub coeff: f64,
    pub rho0: f64,
    /// ρ0 g/B.
    pub g_over_b: [f64; D],
    /// (1 + a)^(1/γ) − 1 with its series coefficients computed once.
    pub hydro: PowM1,
}

impl<const D: usize> DensityDiffusion<D> for Fourtakas<D> {
    const ON: bool = true;
    fn coeff(&self) -> f64 {
        self.coeff
    }
    #[inline(always)]
    fn psi(&self, _: usize, _: usize, rho_i: f64, rho_j: f64, x_ij: &[f64; D]) -> f64 {
        let gz: f64 = (0..D).map(|k| self.g_over_b[k] * x_ij[k]).sum();
        let hydro = self.rho0 * self.hydro.eval(gz);
        rho_i - rho_j - hydro
    }
    /// One g·x_ij and one series for both sides: a_ji = −a_ij exactly, and the series' even
    /// and odd parts give (1 + a)^e − 1 and (1 − a)^e − 1 together ([`PowM1::eval_pair`]).
    #[inline(always)]
    fn psi_pair(&self, _: usize, _: usize, rho_i: f64, rho_j: f64, x_ij: &[f64; D]) -> (f64, f64) {
        let (up, down) = self.hydro.eval_pair(self.gz(x_ij));
        self.psi_both(rho_i, rho_j, up, down)
    }
    #[inline(always)]
    fn psi_pair_lanes<const L: usize, P: Pack<L>>(
        &self,
        _: usize,
        _: &[usize; L],
        rho_i: f64,
        rho_j: P,
        x_ij: &[P; D],
    ) -> (P, P) {
        let (up, down) = self.hydro.eval_pair_lanes::<L, P>(self.gz(x_ij));
        self.psi_both(P::splat(rho_i), rho_j, up, down)
    }
}

impl<const D: usize> Fourtakas<D> {
    /// a = ρ0 g·x_ij/B, summed as `psi`'s iterator sum does (its first term exact).
    #[inline(always)]
    fn gz<R: Real>(&self, x_ij: &[R; D]) -> R {
        let mut s = R::splat(self.g_over_b[0]) * x_ij[0];
        for k in 1..D {
            s = s + R::splat(self.g_over_b[k]) * x_ij[k];
        }
        s
    }
    /// (ψ_ij, ψ_ji) from the two sides' hydrostatic series.
    #[inline(always)]
    fn psi_both<R: Real>(&self, rho_i: R, rho_j: R, up: R, down: R) -> (R, R) {
        let rho0 = R::splat(self.rho0);
        (rho_i - rho_j - rho0 * up, rho_j - rho_i - rho0 * down)
    }
}

/// (1 + a)^e − 1, accurate to round-off and cheap where the pair terms need it: for |a| <
/// 10⁻³ (the Fourtakas term's a = ρ0 g·x_ij/B = γ g·x_ij/c0² is ~10⁻⁴ at c0 = 10 √(gH) and
/// r ≤ 2h) the binomial series Σ_{k=1}^{6} C(e, k) a^k, whose remainder is below |C(e,7)| 10⁻¹⁸
/// of the first term; else exp_m1(e ln_1p(a)). Both avoid the cancellation of `powf − 1`, and the
/// series costs no transcendental call (a `powf` per pair was a fifth of the dam break's step).
#[inline(always)]
pub fn pow_m1(a: f64, e: f64) -> f64 {
    PowM1::new(e).eval(a)
}

/// [`pow_m1`] for one exponent, the series' binomial coefficients C(e, k) computed once (per
/// pair the divisions of the coefficients were a tenth of the fused pass).
#[derive(Clone, Copy, Debug)]
pub struct PowM1 {
    e: f64,
    /// C(e, k) for k = 1..6.
    b: [f64; 6],
}

impl PowM1 {
    pub fn new(e: f64) -> Self {
        let mut b = [e; 6];
        for k in 1..6 {
            b[k] = b[k - 1] * (e - k as f64) / (k as f64 + 1.0);
        }
        PowM1 { e, b }
    }

    /// The series' even and odd parts at a, C(e,2)a² + C(e,4)a⁴ + C(e,6)a⁶ and C(e,1)a +
    /// C(e,3)a³ + C(e,5)a⁵, each by Horner's rule in a². At −a the odd part is exactly the
    /// negative and the even part the same.
    #[inline(always)]
    fn parts<R: Real>(&self, a: R) -> (R, R) {
        let [b1, b2, b3, b4, b5, b6] = self.b.map(R::splat);
        let a2 = a * a;
        (
            a2 * (b2 + a2 * (b4 + a2 * b6)),
            a * (b1 + a2 * (b3 + a2 * b5)),
        )
    }

    /// (1 + a)^e − 1.
    #[inline(always)]
    pub fn eval(&self, a: f64) -> f64 {
        if a.abs() < 1e-3 {
            let (even, odd) = self.parts(a);
            even + odd
        } else {
            (self.e * a.ln_1p()).exp_m1()
        }
    }

    /// ((1 + a)^e − 1, (1 − a)^e − 1): [`Self::eval`] at a and −a, bit for bit, from one
    /// series where it applies (the two sides of a Fourtakas pair).
    #[inline(always)]
    pub fn eval_pair(&self, a: f64) -> (f64, f64) {
        if a.abs() < 1e-3 {
            let (even, odd) = self.parts(a);
            (even + odd, even - odd)
        } else {
            (self.eval(a), self.eval(-a))
        }
    }

    /// [`Self::eval_pair`] in L lanes, bit for bit lane by lane: the series in every lane,
    /// then the rare lane beyond it (|a| ≥ 10⁻³) by [`Self::eval`].
    #[inline(always)]
    pub fn eval_pair_lanes<const L: usize, P: Pack<L>>(&self, a: P) -> (P, P) {
        let (even, odd) = self.parts(a);
        let (up, down) = (even + odd, even - odd);
        // The series' lanes: |a| < 10⁻³, false for a NaN (as in `eval_pair`).
        let al = a.to_array();
        let inside = al.map(|a| a.abs() < 1e-3);
        if inside.iter().all(|&i| i) {
            return (up, down);
        }
        let (mut u, mut d) = (up.to_array(), down.to_array());
        for l in 0..L {
            if !inside[l] {
                (u[l], d[l]) = (self.eval(al[l]), self.eval(-al[l]));
            }
        }
        (P::from_array(u), P::from_array(d))
    }
}

/// Antuono et al. 2010 (Comput. Phys. Commun. 181:532; δ-SPH): ψ_ij = (ρ_i − ρ_j) −
/// ½(⟨∇ρ⟩_i + ⟨∇ρ⟩_j)·x_ij with the renormalised gradient ⟨∇ρ⟩_i = L_i Σ_j V_j (ρ_j − ρ_i)∇_i W_ij
/// (Bonet–Lok L), computed in a pass before the continuity loop: a linear density field (the
/// hydrostatic one, to first order) is not diffused. Antisymmetric in (i, j): Σ V dρ/dt is
/// conserved to round-off.
#[derive(Clone, Copy, Debug)]
pub struct Antuono<'a, const D: usize> {
    pub coeff: f64,
    pub grad: &'a [[f64; D]],
}

impl<const D: usize> DensityDiffusion<D> for Antuono<'_, D> {
    const ON: bool = true;
    fn coeff(&self) -> f64 {
        self.coeff
    }
    #[inline(always)]
    fn psi(&self, i: usize, j: usize, rho_i: f64, rho_j: f64, x_ij: &[f64; D]) -> f64 {
        let g: f64 = (0..D)
            .map(|k| 0.5 * (self.grad[i][k] + self.grad[j][k]) * x_ij[k])
            .sum();
        rho_i - rho_j - g
    }
}

/// The grad-h correction Ω_i = 1 − (∂h_i/∂ρ_i) Σ_j m_j ∂W_ij/∂h_i of variable smoothing length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GradHForm {
    /// ∂h/∂ρ = −h/(dρ), from h = η(m/ρ)^(1/d) (Springel & Hernquist 2002; Price 2012).
    #[default]
    Correct,
    /// (2.38) as printed: ∂h/∂ρ = −h/ρ (the 1/d missing), so Ω − 1 is d times too large.
    /// Verification only.
    #[serde(rename = "printed-2.38")]
    Printed238,
}

impl GradHForm {
    /// The divisor c of ∂h/∂ρ = −h/(cρ): d, or 1 as printed.
    pub fn divisor(self, d: usize) -> f64 {
        match self {
            GradHForm::Correct => d as f64,
            GradHForm::Printed238 => 1.0,
        }
    }
}

/// Which pressure-gradient form the momentum equation uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PressureFormName {
    /// −Σ m_j (P_i/ρ_i² + P_j/ρ_j²) ∇_i W_ij, as derived in (E.4–E.9) and used in (2.55).
    Symmetric,
    /// (2.41)/(2.42) as printed: −Σ m_j (P_i/ρ_i − P_j/ρ_j) ∇_i W_ij. Not an acceleration
    /// (missing 1/ρ), pushes fluid towards high pressure, pair terms symmetric so momentum is
    /// not conserved. Verification only.
    #[serde(rename = "printed-2.42")]
    Printed242,
    /// (D.2)/(D.5) as printed: +Σ m_j (P_i/ρ_i² + P_j/ρ_j²) ∇_i W_ij (missing minus sign).
    /// Verification only.
    #[serde(rename = "printed-d2")]
    PrintedD2,
}

pub use crate::pairs::terms::{
    ArtificialViscosity, PressureForm, Printed242, PrintedD2, Symmetric, ViscositySign,
};

/// Parameters the pair loop reads.
#[derive(Clone, Copy, Debug)]
pub struct PairParams {
    pub h: f64,
    /// η² = 0.01 h² (2.45, 4.42).
    pub eta2: f64,
    /// Artificial viscosity (α, β, sign); read only where the scene enables it.
    pub av: ArtificialViscosity,
    /// Kinematic viscosity of the laminar (Cleary–Monaghan) term.
    pub nu: f64,
}

#[cfg(test)]
mod tests {
    use super::pow_m1;

    /// (1 + s)^7 − 1 by the binomial expansion in s (no cancellation): the inverse of
    /// `pow_m1(·, 1/7)`, an independent path.
    fn seventh_m1(s: f64) -> f64 {
        let c = [7.0, 21.0, 35.0, 35.0, 21.0, 7.0, 1.0];
        c.iter().rev().fold(0.0, |acc, &ck| (acc + ck) * s)
    }

    #[test]
    fn pow_m1_inverts_the_seventh_power_on_both_branches() {
        let mut worst: f64 = 0.0;
        for k in -60..=60 {
            // a from ±1e-9 to ±0.5, both branches of pow_m1.
            let a = (k as f64).signum() * 10f64.powf(-9.0 + 8.7 * (k as f64).abs() / 60.0);
            if k == 0 {
                continue;
            }
            let s = pow_m1(a, 1.0 / 7.0);
            let err = ((seventh_m1(s) - a) / a).abs();
            worst = worst.max(err);
        }
        println!("pow_m1(a, 1/7): worst relative error of ((1+s)^7 − 1) against a: {worst:.2e}");
        // Round-off: a few ulps of the 7-term sum.
        assert!(worst < 2e-15, "pow_m1 relative error {worst:.2e}");
    }

    /// The inlined binary powering is `f64::powi` (the run-time `__powidf2`) bit for bit, for
    /// every exponent in −20..=20 (both signs, the odd and even bits) and x over six decades and
    /// both signs, subnormal to 1e300 results included; `black_box` keeps the exponent a
    /// run-time value, so `powi` is the library call and not a constant-folded expansion.
    #[test]
    fn the_inlined_powi_is_the_library_powi_bit_for_bit() {
        let mut differ = 0;
        let mut checked = 0;
        for m in -20..=20 {
            for k in 0..2000 {
                let x = (if k % 2 == 0 { 1.0 } else { -1.0 })
                    * 10f64.powf(-3.0 + 6.0 * (k as f64 / 2000.0))
                    * (1.0 + 1e-3 * (k % 7) as f64);
                let want = x.powi(std::hint::black_box(m));
                let got = super::powi(x, m);
                checked += 1;
                if got.to_bits() != want.to_bits() && !(got.is_nan() && want.is_nan()) {
                    differ += 1;
                }
            }
            let x = 1.000_731_5;
            assert_eq!(
                super::powi(x, m).to_bits(),
                x.powi(std::hint::black_box(m)).to_bits(),
                "x = {x}, m = {m}"
            );
        }
        println!("inlined powi: {differ} of {checked} values differ from f64::powi");
        assert_eq!(differ, 0);
        // And the EOS path takes it: ratio_pow(x, 7.0) is powi(x, 7).
        let x = 1.0123;
        assert_eq!(
            super::ratio_pow(x, 7.0).to_bits(),
            super::powi(x, 7).to_bits()
        );
        assert_eq!(
            super::ratio_pow(x, -3.0).to_bits(),
            x.powi(std::hint::black_box(-3)).to_bits()
        );
        assert_eq!(super::ratio_pow(x, 0.5).to_bits(), x.powf(0.5).to_bits());
        assert_eq!(super::ratio_pow(x, 17.0).to_bits(), x.powf(17.0).to_bits());
    }

    #[test]
    fn ratio_pow_agrees_with_powf_for_integer_and_fractional_exponents() {
        for &x in &[0.93, 0.999, 1.0, 1.0004, 1.07] {
            for &e in &[7.0, 3.0, 1.0, 0.0, 1.4, 0.2] {
                let (a, b) = (super::ratio_pow(x, e), f64::powf(x, e));
                assert!(((a - b) / b).abs() < 1e-15, "{x}^{e}: {a} vs {b}");
            }
        }
        // The integer path is taken: x^7 by multiplication equals x·x·x·x·x·x·x closely and
        // 2^7 exactly.
        assert_eq!(super::ratio_pow(2.0, 7.0), 128.0);
    }

    /// c(ρ) = √(dP/dρ) (Monaghan 1994; Batchelor's Tait form): checked against a central
    /// difference of the pressure, an independent path through `pressure`, away from ρ0 where
    /// the exponent (γ − 1)/2 matters. The difference's error is (δ²/6)·P‴/P′ = 5e-10 of c² at
    /// δ = 1e-5 ρ0, its round-off ≈ 1e-11; the bound 1e-7 is far below the 3–24 % by which
    /// the exponent 1/(2(γ − 1)) instead of (γ − 1)/2 moves c at ρ/ρ0 = 0.97 and 1.1.
    #[test]
    fn the_sound_speed_is_the_root_of_the_pressure_slope() {
        for &gamma in &[7.0, 1.4] {
            let eos = super::Tait::new(1000.0, 20.0, gamma);
            for &r in &[0.97, 1.0, 1.03, 1.1] {
                let rho = 1000.0 * r;
                let d = 1e-5 * 1000.0;
                let slope = (eos.pressure(rho + d) - eos.pressure(rho - d)) / (2.0 * d);
                let c = eos.sound_speed(rho);
                let err = (c * c - slope).abs() / slope;
                println!(
                    "γ = {gamma}, ρ/ρ0 = {r}: c = {c:.9} m/s, |c² − dP/dρ|/(dP/dρ) = {err:.1e}"
                );
                assert!(
                    err < 1e-7,
                    "γ = {gamma}, ρ/ρ0 = {r}: c² = {} vs dP/dρ = {slope}",
                    c * c
                );
            }
        }
        // By hand at γ = 7: c0 (ρ/ρ0)³.
        let eos = super::Tait::new(1000.0, 20.0, 7.0);
        let c = eos.sound_speed(1100.0);
        assert!((c - 20.0 * 1.1f64.powi(3)).abs() < 1e-12, "c(1.1 ρ0) = {c}");
    }

    /// The specific internal energy is the work of compression: u(ρ0) = 0 and du/dρ = P/ρ², so
    /// that du/dt = (P/ρ²) dρ/dt (Monaghan 1992, the energy equation of the Tait fluid). Checked
    /// with a background pressure and with the clamp (below ρ0 only p_b works), du/dρ by a
    /// central difference (error (δ²/6)u‴/u′ ≈ 1e-9 at δ = 1e-5 ρ0, round-off ≈ 1e-9 of
    /// P/ρ²; bound 1e-6). (Sample 5/7 of src/physics missed 1/ρ0 → 1 % ρ0 in the background's
    /// term: no scene with a background pressure reads the energy.)
    #[test]
    fn the_internal_energy_is_the_work_of_compression() {
        for &(background, clamp) in &[(0.0, false), (5e3, false), (5e3, true)] {
            let mut eos = super::Tait::new(1000.0, 20.0, 7.0);
            eos.background = background;
            eos.clamp = clamp;
            assert_eq!(
                eos.internal_energy(1000.0),
                0.0,
                "p_b = {background}, clamp {clamp}"
            );
            for &r in &[0.97, 1.03] {
                let rho = 1000.0 * r;
                let d = 1e-5 * 1000.0;
                let slope =
                    (eos.internal_energy(rho + d) - eos.internal_energy(rho - d)) / (2.0 * d);
                let want = eos.pressure(rho) / (rho * rho);
                let err = (slope - want).abs() / want.abs();
                println!("p_b = {background}, clamp {clamp}, ρ/ρ0 = {r}: du/dρ {slope:.9e}, P/ρ² {want:.9e}, relative {err:.1e}");
                assert!(err < 1e-6, "p_b = {background}, clamp {clamp}, ρ/ρ0 = {r}");
            }
        }
    }

    /// The half pass's two sides of a pair from one series: `eval_pair(a)` is `eval` at a and
    /// at −a bit for bit, on the series (|a| < 1e-3) and on the transcendental branch, and
    /// the two differ (the Fourtakas term's ψ_ji ≠ −ψ_ij beyond first order).
    #[test]
    fn the_series_gives_both_sides_of_a_pair_bit_for_bit() {
        let p = super::PowM1::new(1.0 / 7.0);
        for &a in &[1e-9, 3.7e-6, -2.2e-5, 1.3e-4, -9.99e-4, 2e-3, -0.3] {
            let (up, down) = p.eval_pair(a);
            assert_eq!(up.to_bits(), p.eval(a).to_bits(), "a = {a}");
            assert_eq!(down.to_bits(), p.eval(-a).to_bits(), "a = {a}");
            // Second order: (1+a)^e + (1−a)^e − 2 = e(e−1)a² + O(a⁴).
            let second = up + down;
            let want = (1.0 / 7.0) * (1.0 / 7.0 - 1.0) * a * a;
            assert!(
                (second - want).abs() <= 0.1 * want.abs() + 1e-30,
                "a = {a}: {second:e} vs {want:e}"
            );
        }
    }

    /// The series in lanes (`PowM1::eval_pair_lanes`, the half pass's Fourtakas term four
    /// pairs at once) is `eval_pair` lane by lane, bit for bit, for packs wholly inside the
    /// series' range and for packs with lanes beyond it (|a| ≥ 10⁻³, by `eval`), and each
    /// model's `psi_pair_lanes` is its `psi_pair` lane by lane.
    #[test]
    fn the_diffusion_terms_in_lanes_are_their_pairs_lane_by_lane() {
        use super::{Antuono, DensityDiffusion, Fourtakas, MolteniColagrossi, PowM1};
        use crate::lanes::{Lanes, Pack, Pack4};
        fn series<P: Pack<4>>() -> usize {
            let s = PowM1::new(1.0 / 7.0);
            let mut beyond = 0;
            for k in 0..200 {
                let a: [f64; 4] = std::array::from_fn(|l| {
                    let t = ((4 * k + l) as f64 * 0.61).sin();
                    if k % 3 == 0 && l == 2 {
                        3e-3 * t
                    } else {
                        9e-4 * t
                    }
                });
                let (u, d) = s.eval_pair_lanes::<4, P>(P::from_array(a));
                let (u, d) = (u.to_array(), d.to_array());
                for l in 0..4 {
                    let (wu, wd) = s.eval_pair(a[l]);
                    assert_eq!(
                        (u[l].to_bits(), d[l].to_bits()),
                        (wu.to_bits(), wd.to_bits()),
                        "a = {}",
                        a[l]
                    );
                    beyond += (a[l].abs() >= 1e-3) as usize;
                }
            }
            beyond
        }
        fn model<M: DensityDiffusion<2>, P: Pack<4>>(m: &M) {
            for k in 0..50 {
                let f = |o: f64| ((k as f64 + o) * 0.83).sin();
                let x = [
                    P::from_fn(|l| 0.02 * f(l as f64)),
                    P::from_fn(|l| 0.02 * f(l as f64 + 0.5)),
                ];
                let rj = P::from_fn(|l| 1000.0 + 3.0 * f(2.0 * l as f64));
                let j = [1, 0, 1, 0];
                let (pij, pji) = m.psi_pair_lanes::<4, P>(0, &j, 1001.5, rj, &x);
                let (pij, pji, rj) = (pij.to_array(), pji.to_array(), rj.to_array());
                let xa = x.map(P::to_array);
                for l in 0..4 {
                    let (a, b) = m.psi_pair(0, j[l], 1001.5, rj[l], &[xa[0][l], xa[1][l]]);
                    assert_eq!(
                        (pij[l].to_bits(), pji[l].to_bits()),
                        (a.to_bits(), b.to_bits())
                    );
                }
            }
        }
        let (b1, b2) = (series::<Lanes<4>>(), series::<Pack4>());
        println!("series in lanes: {b1} and {b2} of 800 lanes beyond the series' range, every lane bit for bit");
        assert!(b1 > 50 && b1 == b2);
        let g_over_b = [0.0, -1000.0 * 9.81 / (1000.0 * 20.0 * 20.0 / 7.0)];
        let f = Fourtakas::<2> {
            coeff: 0.1,
            rho0: 1000.0,
            g_over_b,
            hydro: PowM1::new(1.0 / 7.0),
        };
        let grad = [[0.3, -2.0], [1.1, 0.4]];
        let a = Antuono::<2> {
            coeff: 0.1,
            grad: &grad,
        };
        let m = MolteniColagrossi { coeff: 0.1 };
        model::<_, Lanes<4>>(&f);
        model::<_, Pack4>(&f);
        model::<_, Pack4>(&a);
        model::<_, Pack4>(&m);
        model::<_, Lanes<4>>(&m);
    }

    /// `psi_pair` is (ψ_ij, ψ_ji) of `psi` for every model, bit for bit: Fourtakas' shared
    /// series and the default (two calls) alike.
    #[test]
    fn psi_pair_is_psi_from_each_side() {
        use super::{Antuono, DensityDiffusion, Fourtakas, MolteniColagrossi};
        let x = [1.3e-2, -0.7e-2];
        let (ri, rj) = (1003.1, 998.4);
        let g_over_b = [0.0, -1000.0 * 9.81 / (1000.0 * 88.6 * 88.6 / 7.0)];
        let f = Fourtakas::<2> {
            coeff: 0.1,
            rho0: 1000.0,
            g_over_b,
            hydro: super::PowM1::new(1.0 / 7.0),
        };
        let grad = [[0.3, -2.0], [1.1, 0.4]];
        let a = Antuono::<2> {
            coeff: 0.1,
            grad: &grad,
        };
        let m = MolteniColagrossi { coeff: 0.1 };
        fn check<M: DensityDiffusion<2>>(m: &M, x: [f64; 2], ri: f64, rj: f64) -> (f64, f64) {
            let (pij, pji) = m.psi_pair(0, 1, ri, rj, &x);
            assert_eq!(pij.to_bits(), m.psi(0, 1, ri, rj, &x).to_bits());
            assert_eq!(
                pji.to_bits(),
                m.psi(1, 0, rj, ri, &[-x[0], -x[1]]).to_bits()
            );
            (pij, pji)
        }
        let (fij, fji) = check(&f, x, ri, rj);
        check(&a, x, ri, rj);
        check(&m, x, ri, rj);
        // Fourtakas' hydrostatic part is taken from each side: ψ_ij + ψ_ji is its second-order
        // remainder, ρ0 e(1 − e) a² with a = ρ0 g·x/B, not 0.
        let gz = g_over_b[1] * x[1];
        let e = 1.0 / 7.0;
        let want = 1000.0 * e * (1.0 - e) * gz * gz;
        println!(
            "Fourtakas ψ_ij + ψ_ji = {:.3e} (second order: {want:.3e})",
            fij + fji
        );
        assert!(
            ((fij + fji) - want).abs() < 1e-3 * want,
            "{} vs {want}",
            fij + fji
        );
    }

    #[test]
    fn pow_m1_is_the_exact_polynomial_for_an_integer_exponent() {
        for &a in &[3e-4, -7e-4, 0.02, -0.3] {
            let exact = 3.0 * a + 3.0 * a * a + a * a * a;
            let got = pow_m1(a, 3.0);
            assert!(
                ((got - exact) / exact).abs() < 1e-14,
                "a = {a}: {got} vs {exact}"
            );
        }
    }
}
