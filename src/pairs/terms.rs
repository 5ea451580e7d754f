//! Every SPH pair term, once (the dissertation's equation numbers; SPEC.md digests them).
//!
//! Each function is the contribution of one [`Pair`] (i, j) to a sum over j; the loops that
//! add them up (explicit rates, mirror images, implicit projection, the `ops` operators of the
//! verification cases) call these and nothing else. Where the dissertation prints a formula
//! wrongly, the printed form is a named variant *inside* the function — the sign or factor
//! where it is printed — so a case that runs the variant runs this formula, not a
//! transformation of the correct result.
//!
//! Conventions: `x_ij = x_i − x_j`, `v_ij = v_i − v_j`, `V_j = m_j/ρ_j`,
//! `∇_i W_ij = (x_ij/r_ij) ∂W/∂r` (4.22).

use super::{dot, Pair};
use crate::lanes::Real;

// --- Summation sums --------------------------------------------------------------------

/// Summation density (4.19 with f = ρ): the pair's m_j W_ij (j = i included). With the volume
/// V_j in place of m_j it is the Shepard sum Σ_j V_j W_ij.
#[inline(always)]
pub fn summation<const D: usize>(m_j: f64, pair: &Pair<D>) -> f64 {
    m_j * pair.w_ij
}

// --- Momentum (2.55, E.4–E.9) ----------------------------------------------------------

/// A pressure-gradient form as a static type: the coefficient c_ij of ∇_i W_ij in dv_i/dt per
/// unit m_j (momentum pair term m_j c_ij ∇_i W_ij, [`pressure_acceleration`]).
pub trait PressureForm: Copy + Default + Send + Sync + 'static {
    /// The per-particle factor of the form (P/ρ² or P/ρ), computed once per particle by the
    /// rate loops.
    fn factor(p: f64, rho: f64) -> f64;
    /// c_ij from the two factors (one pair's, or lanes of pairs').
    fn combine<R: Real>(f_i: R, f_j: R) -> R;
    #[inline(always)]
    fn coeff(p_i: f64, rho_i: f64, p_j: f64, rho_j: f64) -> f64 {
        Self::combine(Self::factor(p_i, rho_i), Self::factor(p_j, rho_j))
    }
}

/// −(P_i/ρ_i² + P_j/ρ_j²): the form derived in (E.4–E.9) and used in (2.55); its pair terms
/// are antisymmetric, so momentum is conserved to round-off.
#[derive(Clone, Copy, Debug, Default)]
pub struct Symmetric;
impl PressureForm for Symmetric {
    #[inline(always)]
    fn factor(p: f64, rho: f64) -> f64 {
        p / (rho * rho)
    }
    #[inline(always)]
    fn combine<R: Real>(f_i: R, f_j: R) -> R {
        -(f_i + f_j)
    }
}

/// (2.41)/(2.42) as printed: −(P_i/ρ_i − P_j/ρ_j). Not an acceleration (missing 1/ρ), pushes
/// fluid towards high pressure, pair terms symmetric so momentum is not conserved.
#[derive(Clone, Copy, Debug, Default)]
pub struct Printed242;
impl PressureForm for Printed242 {
    #[inline(always)]
    fn factor(p: f64, rho: f64) -> f64 {
        p / rho
    }
    #[inline(always)]
    fn combine<R: Real>(f_i: R, f_j: R) -> R {
        -(f_i - f_j)
    }
}

/// (D.2)/(D.5) as printed: +(P_i/ρ_i² + P_j/ρ_j²) (the minus sign missing).
#[derive(Clone, Copy, Debug, Default)]
pub struct PrintedD2;
impl PressureForm for PrintedD2 {
    #[inline(always)]
    fn factor(p: f64, rho: f64) -> f64 {
        p / (rho * rho)
    }
    #[inline(always)]
    fn combine<R: Real>(f_i: R, f_j: R) -> R {
        f_i + f_j
    }
}

/// The pressure pair term from the two per-particle factors of the form `P`
/// ([`PressureForm::factor`]): m_j c_ij ∇_i W_ij, bit for bit [`pressure_acceleration`].
#[inline(always)]
pub fn pressure_acceleration_factors<P: PressureForm, R: Real, const D: usize>(
    m_j: R,
    f_i: R,
    f_j: R,
    pair: &Pair<D, R>,
) -> [R; D] {
    let c = P::combine(f_i, f_j);
    pair.grad_w_ij.map(|g| m_j * c * g)
}

/// The pressure pair term of dv_i/dt: m_j c_ij ∇_i W_ij, c_ij from the form `P`.
#[inline(always)]
pub fn pressure_acceleration<P: PressureForm, const D: usize>(
    m_j: f64,
    p_i: f64,
    rho_i: f64,
    p_j: f64,
    rho_j: f64,
    pair: &Pair<D>,
) -> [f64; D] {
    pressure_acceleration_factors::<P, f64, D>(
        m_j,
        P::factor(p_i, rho_i),
        P::factor(p_j, rho_j),
        pair,
    )
}

/// The grad-h pressure pair term (dissertation 2.36–2.40; Springel & Hernquist 2002, Price
/// 2012): −m_j [P_i/(Ω_i ρ_i²) ∇_i W_ij(h_i) + P_j/(Ω_j ρ_j²) ∇_i W_ij(h_j)], with
/// `f_i = P_i/(Ω_i ρ_i²)`, `f_j = P_j/(Ω_j ρ_j²)` and the gradients at h_i and h_j.
#[inline(always)]
pub fn pressure_acceleration_gradh<const D: usize>(
    m_j: f64,
    f_i: f64,
    f_j: f64,
    grad_i: &[f64; D],
    grad_j: &[f64; D],
) -> [f64; D] {
    std::array::from_fn(|k| -(m_j * (f_i * grad_i[k] + f_j * grad_j[k])))
}

/// Sign convention of the α term of Monaghan's artificial viscosity (2.44).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ViscositySign {
    /// Π = (−α c̄ φ + β φ²)/ρ̄ with φ < 0 on approach: dissipative (Monaghan 1992).
    #[default]
    Dissipative,
    /// (2.44) as printed, +α c̄ φ: anti-dissipative. Verification only.
    Printed,
}

/// Monaghan's artificial viscosity (Monaghan 1992; dissertation 2.44–2.49).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArtificialViscosity {
    pub alpha: f64,
    pub beta: f64,
    pub sign: ViscositySign,
}

/// The artificial-viscosity pair term of dv_i/dt: −m_j Π_ij ∇_i W_ij with
/// Π_ij = (∓α c̄_ij φ_ij + β φ_ij²)/ρ̄_ij for v_ij·x_ij < 0 (else 0), φ_ij = h v_ij·x_ij/(r_ij² + η²)
/// (2.44–2.45): −α (dissipative, Monaghan 1992) or +α as (2.44) is printed. `h` and η² are the
/// pair's (h̄_ij with variable h); c̄_ij and ρ̄_ij the pair means (c0 and ρ0 in the implicit
/// prediction).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn artificial_viscosity<R: Real, const D: usize>(
    av: &ArtificialViscosity,
    h: f64,
    eta2: f64,
    m_j: R,
    v_ij: &[R; D],
    c_bar: R,
    rho_bar: R,
    pair: &Pair<D, R>,
) -> [R; D] {
    let vx = dot(v_ij, &pair.x_ij);
    // One division: φ = h v·x/(r² + η²) and Π = (∓α c̄ φ + β φ²)/ρ̄ from 1/((r² + η²) ρ̄).
    let inv = R::splat(1.0) / ((pair.r2 + R::splat(eta2)) * rho_bar);
    let phi_over_rho = R::splat(h) * vx * inv;
    let phi = phi_over_rho * rho_bar;
    let alpha = match av.sign {
        ViscositySign::Dissipative => -av.alpha,
        ViscositySign::Printed => av.alpha,
    };
    let pi_ij = (R::splat(alpha) * c_bar + R::splat(av.beta) * phi) * phi_over_rho;
    // Only approaching pairs (v·x < 0) are viscous; the others give +0 exactly. A mask of the
    // bits, not a branch: the sign of v·x is a coin toss from pair to pair, and a branch on it
    // was mispredicted about half the time.
    let keep = vx.lt(R::splat(0.0));
    pair.grad_w_ij.map(|g| (-(m_j * pi_ij * g)).keep(keep))
}

/// The laminar-viscosity pair term of dv_i/dt (Cleary & Monaghan 1999, dissertation 3.31, in
/// Morris' symmetric weighting): ν m_j (1/ρ_i + 1/ρ_j) v_ij (x_ij·∇_i W_ij)/(r_ij² + η²), which
/// is ν∇²v with the factor 2 of the correct (4.42) when ρ_i = ρ_j.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn laminar_viscosity<const D: usize>(
    nu: f64,
    eta2: f64,
    m_j: f64,
    rho_i: f64,
    rho_j: f64,
    v_ij: &[f64; D],
    x_ij: &[f64; D],
    grad: &[f64; D],
    r2: f64,
) -> [f64; D] {
    let f = m_j * nu * (1.0 / rho_i + 1.0 / rho_j) * dot(x_ij, grad) / (r2 + eta2);
    v_ij.map(|v| f * v)
}

/// XSPH (Monaghan 1989): the pair's ε (m_j/ρ̄_ij)(v_j − v_i) W_ij of Δv_i.
#[inline(always)]
pub fn xsph<const D: usize>(
    eps: f64,
    m_j: f64,
    rho_i: f64,
    rho_j: f64,
    v_i: &[f64; D],
    v_j: &[f64; D],
    pair: &Pair<D>,
) -> [f64; D] {
    let f = eps * m_j / (0.5 * (rho_i + rho_j)) * pair.w_ij;
    std::array::from_fn(|k| f * (v_j[k] - v_i[k]))
}

/// The particle-concentration gradient's pair term of Fickian shifting (Lind et al. 2012, with
/// their anti-pairing term): V_j (1 + R (W_ij/W(dx))⁴) ∇_i W_ij.
#[inline(always)]
pub fn concentration_gradient<const D: usize>(
    vol_j: f64,
    r: f64,
    w_dx: f64,
    pair: &Pair<D>,
) -> [f64; D] {
    let f = vol_j * (1.0 + r * (pair.w_ij / w_dx).powi(4));
    pair.grad_w_ij.map(|g| f * g)
}

// --- Continuity and divergence (2.50, 4.36) --------------------------------------------

/// The continuity pair term dρ_i/dt ∋ m_j v_ij·∇_i W_ij (2.50).
#[inline(always)]
pub fn continuity<R: Real, const D: usize>(m_j: R, v_ij: &[R; D], pair: &Pair<D, R>) -> R {
    m_j * dot(v_ij, &pair.grad_w_ij)
}

/// The density-diffusion pair term dρ_i/dt ∋ δ h c0 ψ_ij · 2 V_j (x_ij·∇_i W_ij)/(r² + η²):
/// the Cleary–Monaghan Laplacian's coefficient ([`cleary_monaghan`]) times the diffused
/// difference ψ_ij, which is ρ_i − ρ_j (Molteni & Colagrossi 2009), less the hydrostatic part
/// (Fourtakas et al. 2019) or less the renormalised-gradient part (Antuono et al. 2010): see
/// [`crate::physics::DensityDiffusion`]. `coeff` = δ h c0.
#[inline(always)]
pub fn density_diffusion<R: Real, const D: usize>(
    coeff: R,
    vol_j: R,
    psi_ij: R,
    pair: &Pair<D, R>,
    eta2: f64,
) -> R {
    coeff * psi_ij * cleary_monaghan(ClearyMonaghan::Correct, vol_j, pair, eta2)
}

/// Which divergence (4.36).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DivergenceForm {
    /// `Σ_j V_j (A_j − A_i)·∇_i W_ij`, which gives +d on A(x) = x.
    Correct,
    /// (4.36) as printed, `Σ_j V_j (A_i − A_j)·∇_i W_ij`: gives −d on A(x) = x (erratum, SPEC
    /// §2). (C.1)'s printed source is this divergence (SPEC §6).
    Printed,
}

/// The divergence pair term of (4.36) for `a_ij = A_i − A_j` (for ∇·r, a_ij = x_ij).
#[inline(always)]
pub fn divergence<const D: usize>(
    form: DivergenceForm,
    vol_j: f64,
    a_ij: &[f64; D],
    grad: &[f64; D],
) -> f64 {
    match form {
        DivergenceForm::Correct => vol_j * dot(&a_ij.map(|a| -a), grad),
        DivergenceForm::Printed => vol_j * dot(a_ij, grad),
    }
}

// --- Gradients (4.21) ------------------------------------------------------------------

/// Which gradient approximation (4.21 and its standard relatives).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientForm {
    /// (4.21) with ∇ taken with respect to particle i: `Σ_j V_j f_j ∇_i W_ij`.
    Plain,
    /// `Σ_j V_j (f_j − f_i) ∇_i W_ij`: exact for constants, first-order consistent on a
    /// symmetric neighbourhood; exact for linear fields with the kernel-gradient correction.
    Difference,
    /// `ρ_i Σ_j m_j (f_i/ρ_i² + f_j/ρ_j²) ∇_i W_ij`: the momentum equation's pressure term
    /// ([`Symmetric`]) times −ρ_i.
    Symmetric,
}

/// The coefficient of ∇_i W_ij in the gradient of f at i (sum over j: ∇f_i).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn gradient(form: GradientForm, m_j: f64, rho_i: f64, rho_j: f64, f_i: f64, f_j: f64) -> f64 {
    match form {
        GradientForm::Plain => m_j / rho_j * f_j,
        GradientForm::Difference => m_j / rho_j * (f_j - f_i),
        GradientForm::Symmetric => -(rho_i * m_j) * Symmetric::coeff(f_i, rho_i, f_j, rho_j),
    }
}

// --- Laplacians (4.37–4.42, C.1) -------------------------------------------------------

/// The Cleary–Monaghan Laplacian (4.38–4.42; Cleary & Monaghan 1999, JCP 148:227).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClearyMonaghan {
    /// `2 Σ_j V_j f_ij (x_ij·∇_i W_ij)/(r_ij² + η²)`, the Taylor-consistent form.
    Correct,
    /// (4.42) as printed, without the factor 2: exactly one half of the Laplacian (erratum).
    Printed,
}

/// The Cleary–Monaghan coefficient of f_i − f_j in ∇²f_i (4.42):
/// `2 w_j (x_ij·∇_i W_ij)/(r_ij² + η²)`, or without the 2 as printed. `w_j` = V_j for ∇²f and
/// V_j/ρ for ∇·(∇P/ρ) — the PPE coefficient of (C.1) ([`crate::implicit`]).
#[inline(always)]
pub fn cleary_monaghan<R: Real, const D: usize>(
    variant: ClearyMonaghan,
    w_j: R,
    pair: &Pair<D, R>,
    eta2: f64,
) -> R {
    let xg = dot(&pair.x_ij, &pair.grad_w_ij);
    let den = pair.r2 + R::splat(eta2);
    match variant {
        ClearyMonaghan::Correct => R::splat(2.0) * w_j * xg / den,
        ClearyMonaghan::Printed => w_j * xg / den,
    }
}

/// The naive kernel Laplacian's pair term (4.37): V_j f_j ∇²W_ij. Sensitive to particle
/// disorder, because ∇²W changes sign inside the support.
#[inline(always)]
pub fn laplacian_naive(vol_j: f64, f_j: f64, lap_w_ij: f64) -> f64 {
    vol_j * f_j * lap_w_ij
}

// --- Kernel-gradient correction (Bonet & Lok 1999) -------------------------------------

/// The pair's contribution to the moment matrix M_i = −Σ_j V_j ∇_i W_ij ⊗ x_ij
/// (M[a][b] −= V_j ∂_aW x_b), whose inverse L_i makes the corrected difference gradient
/// L_i Σ_j V_j (f_j − f_i) ∇_i W_ij exact for linear fields (Bonet & Lok 1999, CMAME 180:97).
#[inline(always)]
pub fn correction_moment<const D: usize>(vol_j: f64, pair: &Pair<D>, m: &mut [[f64; D]; D]) {
    for a in 0..D {
        for b in 0..D {
            m[a][b] -= vol_j * pair.x_ij[b] * pair.grad_w_ij[a];
        }
    }
}

/// How the correction matrix L = M⁻¹ is regularised where M is ill conditioned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Regularisation {
    /// M⁻¹ wherever M is invertible, the identity where it is singular (the exact form of
    /// Bonet & Lok; the `ops` cases).
    Exact,
    /// In 2D, M⁻¹ where the smaller real part of M's eigenvalues exceeds `floor`, else
    /// I / max(tr M/2, ½): a particle with a nearly empty support (a splash) keeps a bounded
    /// gradient (the implicit mode, floor 0.25). Other dimensions: as `Exact`.
    Floor(f64),
}

/// The correction matrix L = M⁻¹ of the moment matrix of [`correction_moment`].
pub fn correction_matrix<const D: usize>(m: [[f64; D]; D], reg: Regularisation) -> [[f64; D]; D] {
    let identity =
        |f: f64| std::array::from_fn(|a| std::array::from_fn(|b| if a == b { f } else { 0.0 }));
    if D == 2 {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let well = match reg {
            Regularisation::Exact => det != 0.0,
            Regularisation::Floor(floor) => {
                let tr = m[0][0] + m[1][1];
                let disc = (0.25 * (m[0][0] - m[1][1]).powi(2) + m[0][1] * m[1][0])
                    .max(0.0)
                    .sqrt();
                0.5 * tr - disc > floor && det != 0.0
            }
        };
        if well {
            let mut l = [[0.0; D]; D];
            l[0][0] = m[1][1] / det;
            l[0][1] = -m[0][1] / det;
            l[1][0] = -m[1][0] / det;
            l[1][1] = m[0][0] / det;
            return l;
        }
        return match reg {
            Regularisation::Exact => identity(1.0),
            Regularisation::Floor(_) => identity(1.0 / (0.5 * (m[0][0] + m[1][1])).max(0.5)),
        };
    }
    // The floor is defined in 2D (the implicit mode); other dimensions take the exact form.
    let mm = nalgebra::SMatrix::<f64, D, D>::from_fn(|a, b| m[a][b]);
    match mm.try_inverse() {
        Some(l) => std::array::from_fn(|a| std::array::from_fn(|b| l[(a, b)])),
        None => identity(1.0),
    }
}

/// L v.
#[inline(always)]
pub fn apply<const D: usize>(l: &[[f64; D]; D], v: &[f64; D]) -> [f64; D] {
    std::array::from_fn(|a| {
        let mut s = 0.0;
        for b in 0..D {
            s += l[a][b] * v[b];
        }
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monaghan's viscosity against its formula (2.44–2.45) written out apart, with β ≠ 0 so
    /// the φ² term counts, for both signs of α: an approaching pair gets −m_j Π ∇W to
    /// round-off; a receding pair and one moving at right angles (v·x = 0 exactly) get +0
    /// exactly, bit for bit the `[0.0; D]` of the branch the mask replaced.
    #[test]
    fn the_artificial_viscosity_is_its_formula_and_exactly_zero_unless_approaching() {
        let (h, eta2, m, c, rho) = (0.05, 0.01 * 0.05 * 0.05, 0.3, 12.0, 1010.0);
        let x = [0.031, -0.012];
        let pair = crate::pairs::Pair::new(&crate::kernel::CubicSpline, h, 1, x);
        let mut worst: f64 = 0.0;
        for sign in [ViscositySign::Dissipative, ViscositySign::Printed] {
            let av = ArtificialViscosity {
                alpha: 0.7,
                beta: 1.5,
                sign,
            };
            let v = [-2.0, 0.4];
            let vx = v[0] * x[0] + v[1] * x[1];
            assert!(vx < 0.0);
            let mu = h * vx / (x[0] * x[0] + x[1] * x[1] + eta2);
            let a = if sign == ViscositySign::Dissipative {
                -0.7
            } else {
                0.7
            };
            let pi = (a * c * mu + 1.5 * mu * mu) / rho;
            let got = artificial_viscosity(&av, h, eta2, m, &v, c, rho, &pair);
            for d in 0..2 {
                let want = -m * pi * pair.grad_w_ij[d];
                worst = worst.max(((got[d] - want) / want).abs());
            }
            for v in [[2.0, -0.4], [0.0, 0.0], [x[1], 0.0]] {
                let p0 = crate::pairs::Pair {
                    x_ij: [x[0], 0.0],
                    ..pair
                };
                let (p, v) = if v == [x[1], 0.0] {
                    (&p0, [0.0, 1.0])
                } else {
                    (&pair, v)
                };
                let got = artificial_viscosity(&av, h, eta2, m, &v, c, rho, p);
                assert_eq!(got.map(f64::to_bits), [0u64; 2], "v = {v:?}: {got:?}");
            }
        }
        println!("artificial viscosity against (2.44–2.45): {worst:.1e} relative");
        assert!(worst < 1e-14, "{worst:e}");
    }

    /// Each gradient form's coefficient depends on the masses and densities only through the
    /// volumes V_j = m_j/ρ_j (Plain and Difference: V_j f_j, V_j (f_j − f_i); Symmetric:
    /// ρ_i m_j (f_i/ρ_i² + f_j/ρ_j²), of degree 0 in (m, ρ)): scaling every mass and density
    /// by s = 1000 (unit density to water's) leaves it unchanged to round-off. The operator
    /// cases run on lattices of unit density, where m_j ρ_j = m_j/ρ_j.
    #[test]
    fn a_gradient_coefficient_depends_on_the_volumes_only() {
        let (m, ri, rj, fi, fj) = (0.01, 1.2, 0.9, 3.0, 5.0);
        let s = 1000.0;
        for form in [
            GradientForm::Plain,
            GradientForm::Difference,
            GradientForm::Symmetric,
        ] {
            let unit = gradient(form, m, ri, rj, fi, fj);
            let water = gradient(form, s * m, s * ri, s * rj, fi, fj);
            println!("{form:?}: {unit:.12e} at unit density, {water:.12e} at ×{s}");
            assert!(
                (water - unit).abs() <= 1e-12 * unit.abs(),
                "{form:?}: {unit} against {water}"
            );
        }
    }

    /// Each pressure form's coefficient c_ij, evaluated by hand at P_i = 3, ρ_i = 2, P_j = 5,
    /// ρ_j = 4: the correct symmetric form −(P_i/ρ_i² + P_j/ρ_j²) = −(3/4 + 5/16), and the two
    /// printed variants kept by name, (2.42) −(P_i/ρ_i − P_j/ρ_j) = −(3/2 − 5/4) and (D.2)
    /// +(3/4 + 5/16). The verification cases measure what each does to a run; this pins that
    /// each variant is what the dissertation printed.
    #[test]
    fn each_pressure_form_is_its_printed_or_derived_coefficient() {
        let (pi, ri, pj, rj) = (3.0, 2.0, 5.0, 4.0);
        let forms = [
            (
                "symmetric",
                Symmetric::coeff(pi, ri, pj, rj),
                -(0.75 + 0.3125),
            ),
            (
                "printed (2.42)",
                Printed242::coeff(pi, ri, pj, rj),
                -(1.5 - 1.25),
            ),
            (
                "printed (D.2)",
                PrintedD2::coeff(pi, ri, pj, rj),
                0.75 + 0.3125,
            ),
        ];
        for (name, got, want) in forms {
            assert!((got - want).abs() < 1e-15, "{name}: {got} vs {want}");
        }
    }

    /// XSPH's pair term ε (m_j/ρ̄_ij)(v_j − v_i) W_ij (Monaghan 1989) by hand: ε = 0.5,
    /// m_j = 2, ρ̄ = (1000 + 1200)/2, W_ij = 0.3, v_j − v_i = (3, −4). (The scene-level test
    /// `xsph_averages_over_fluid_neighbours_only` runs a uniform flow, where any factor gives 0.)
    #[test]
    fn xsph_is_the_monaghan_1989_pair_term() {
        let pair = Pair {
            j: 1,
            x_ij: [0.01, 0.0],
            r2: 1e-4,
            r_ij: 0.01,
            w_ij: 0.3,
            grad_w_ij: [f64::NAN; 2],
        };
        let got = xsph(0.5, 2.0, 1000.0, 1200.0, &[1.0, 2.0], &[4.0, -2.0], &pair);
        let f = 0.5 * 2.0 / 1100.0 * 0.3;
        let want = [3.0 * f, -4.0 * f];
        for k in 0..2 {
            assert!(
                (got[k] - want[k]).abs() < 1e-18,
                "component {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }

    /// The laminar pair term ν m_j (1/ρ_i + 1/ρ_j) v_ij (x_ij·∇_i W_ij)/(r_ij² + η²) (Cleary &
    /// Monaghan 1999, dissertation 3.31, Morris et al. 1997's weighting) by hand at distinct
    /// densities, ρ_i = 1000 and ρ_j = 1200: the viscosity cases run at one density, or at unit
    /// density, where 1/ρ_j = ρ_j (shard 7/10 of src/pairs: `1.0 / rho_j` → `1.0 * rho_j` missed).
    #[test]
    fn the_laminar_term_is_morris_weighting_by_hand() {
        let (nu, eta2, m_j, ri, rj) = (0.5, 1e-6, 2.0, 1000.0, 1200.0);
        let (v, x, g, r2) = ([3.0, -4.0], [0.01, 0.02], [-5.0, 7.0], 5e-4);
        let got = laminar_viscosity(nu, eta2, m_j, ri, rj, &v, &x, &g, r2);
        let f =
            0.5 * 2.0 * (1.0 / 1000.0 + 1.0 / 1200.0) * (0.01 * -5.0 + 0.02 * 7.0) / (5e-4 + 1e-6);
        let want = [3.0 * f, -4.0 * f];
        println!("laminar term {got:?}, by hand {want:?}");
        for k in 0..2 {
            assert!(
                (got[k] - want[k]).abs() <= 1e-14 * want[k].abs(),
                "component {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }

    /// The floored correction matrix (the implicit mode's and the Cleary–Monaghan Laplacian's,
    /// floor 0.25): M⁻¹ where the smaller eigenvalue of M exceeds the floor, I / max(tr M/2, ½)
    /// below it. Hand values: diag(3, 0.1) has eigenvalue 0.1 < 0.25, so L = I / 1.55; diag(0.2,
    /// 0.1) has tr/2 = 0.15 < ½, so L = 2 I; [[2, 1], [1, 2]] (eigenvalues 1 and 3) inverts to
    /// [[2, −1], [−1, 2]]/3. Shard 7/10 of src/pairs missed `tr` → `m₀₀ m₁₁` in the fallback: the
    /// cases reach it only at splashes, where both give about the same scale.
    #[test]
    fn the_floored_correction_falls_back_to_the_trace_scale() {
        let reg = Regularisation::Floor(0.25);
        type M = [[f64; 2]; 2];
        let cases: [(M, M); 3] = [
            (
                [[3.0, 0.0], [0.0, 0.1]],
                [[1.0 / 1.55, 0.0], [0.0, 1.0 / 1.55]],
            ),
            ([[0.2, 0.0], [0.0, 0.1]], [[2.0, 0.0], [0.0, 2.0]]),
            (
                [[2.0, 1.0], [1.0, 2.0]],
                [[2.0 / 3.0, -1.0 / 3.0], [-1.0 / 3.0, 2.0 / 3.0]],
            ),
        ];
        for (m, want) in cases {
            let got = correction_matrix(m, reg);
            println!("M = {m:?}: L = {got:?}, by hand {want:?}");
            for a in 0..2 {
                for b in 0..2 {
                    assert!(
                        (got[a][b] - want[a][b]).abs() <= 1e-15,
                        "M = {m:?}: L[{a}][{b}] = {} vs {}",
                        got[a][b],
                        want[a][b]
                    );
                }
            }
        }
    }
}
