//! Gaussian kernel (dissertation 4.29), truncated at q = 3.
//!
//! w(q) = exp(−q²) for q < 3, 0 beyond; σ_d = π^(−d/2) (the untruncated normalisation, kept
//! as published). The truncation removes the mass beyond 3h: ε₁ = erfc 3 = 2.21e-5,
//! ε₂ = e⁻⁹ = 1.23e-4, ε₃ = erfc 3 + (6/√π) e⁻⁹ = 4.40e-4, so ∫W = 1 − ε_d; the kernel also
//! jumps by σ_d e⁻⁹/h^d at the cut. [`truncation_deficit`] gives ε_d and the verification suite
//! checks it against an independent quadrature.

use super::RadialKernel;
use std::f64::consts::PI;

/// Truncation radius in units of h.
pub const GAUSSIAN_TRUNCATION: f64 = 3.0;

#[derive(Clone, Copy, Debug, Default)]
pub struct Gaussian;

/// ε_d = 1 − ∫W dV for the Gaussian truncated at q = 3 (closed form).
pub fn truncation_deficit(dim: usize) -> f64 {
    let c = GAUSSIAN_TRUNCATION;
    let e = (-c * c).exp();
    match dim {
        1 => libm::erfc(c),
        2 => e,
        _ => libm::erfc(c) + 2.0 * c / PI.sqrt() * e,
    }
}

impl RadialKernel for Gaussian {
    const NAME: &'static str = "gaussian";
    const SUPPORT: f64 = GAUSSIAN_TRUNCATION;

    #[inline(always)]
    fn w(&self, _dim: usize, q: f64) -> f64 {
        if q < GAUSSIAN_TRUNCATION {
            (-q * q).exp()
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw(&self, _dim: usize, q: f64) -> f64 {
        if q < GAUSSIAN_TRUNCATION {
            -2.0 * q * (-q * q).exp()
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw_over_q(&self, _dim: usize, q: f64) -> f64 {
        if q < GAUSSIAN_TRUNCATION {
            -2.0 * (-q * q).exp()
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn d2w(&self, _dim: usize, q: f64) -> f64 {
        if q < GAUSSIAN_TRUNCATION {
            (4.0 * q * q - 2.0) * (-q * q).exp()
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn sigma(&self, dim: usize) -> f64 {
        match dim {
            1 => 1.0 / PI.sqrt(),
            2 => 1.0 / PI,
            _ => 1.0 / (PI * PI.sqrt()),
        }
    }
}
