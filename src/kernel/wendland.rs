//! Wendland C2 (Wendland 1995, Adv. Comput. Math. 4:389; the DualSPHysics/PySPH default).
//!
//! Support 2h. In 2D and 3D w(q) = (1 − q/2)⁴(2q + 1), σ = 7/(4π), 21/(16π); in 1D the C2
//! function is a different polynomial, w(q) = (1 − q/2)³(1.5q + 1), σ = 5/8.

use super::{PublishedConstant, RadialKernel};
use crate::exact::{q, Piece, PiecewisePoly, Poly};
use crate::lanes::{Pack, Real};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC2;

/// w′(q)/q: −3(1 − q/2)² in 1D, −5(1 − q/2)³ in 2D and 3D, +0 for q ≥ 2 (one function for a
/// pair and for lanes of pairs).
#[inline(always)]
fn dw_over_q<R: Real>(dim: usize, q: R) -> R {
    let t = R::splat(1.0) - R::splat(0.5) * q;
    let v = if dim == 1 {
        R::splat(-3.0) * t * t
    } else {
        R::splat(-5.0) * t * t * t
    };
    v.zero_where(q.ge(R::splat(2.0)))
}

impl RadialKernel for WendlandC2 {
    const NAME: &'static str = "wendland-c2";
    const SUPPORT: f64 = 2.0;

    #[inline(always)]
    fn w(&self, dim: usize, q: f64) -> f64 {
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        if dim == 1 {
            t * t * t * (1.5 * q + 1.0)
        } else {
            let t2 = t * t;
            t2 * t2 * (2.0 * q + 1.0)
        }
    }

    #[inline(always)]
    fn dw(&self, dim: usize, q: f64) -> f64 {
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        if dim == 1 {
            -3.0 * q * t * t
        } else {
            -5.0 * q * t * t * t
        }
    }

    #[inline(always)]
    fn dw_over_q(&self, dim: usize, q: f64) -> f64 {
        dw_over_q(dim, q)
    }

    #[inline(always)]
    fn dw_over_q_lanes<const L: usize, P: Pack<L>>(&self, dim: usize, q: P) -> P {
        dw_over_q(dim, q)
    }

    #[inline(always)]
    fn d2w(&self, dim: usize, q: f64) -> f64 {
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        if dim == 1 {
            -3.0 * t * (1.0 - 1.5 * q)
        } else {
            -5.0 * t * t * (1.0 - 2.0 * q)
        }
    }

    #[inline(always)]
    fn sigma(&self, dim: usize) -> f64 {
        match dim {
            1 => 5.0 / 8.0,
            2 => 7.0 / (4.0 * PI),
            _ => 21.0 / (16.0 * PI),
        }
    }

    fn exact_shape(&self, dim: usize) -> Option<PiecewisePoly> {
        let t = Poly::linear(q(1, 1), q(-1, 2));
        let poly = if dim == 1 {
            t.pow(3).mul(&Poly::linear(q(1, 1), q(3, 2)))
        } else {
            t.pow(4).mul(&Poly::linear(q(1, 1), q(2, 1)))
        };
        Some(PiecewisePoly {
            pieces: vec![Piece {
                lo: q(0, 1),
                hi: q(2, 1),
                poly,
            }],
        })
    }

    fn published(&self, dim: usize) -> Vec<PublishedConstant> {
        vec![match dim {
            1 => PublishedConstant {
                num: 5,
                den: 8,
                pi_power: 0,
                source: "Monaghan 2005 (Rep. Prog. Phys. 68:1703) 1D Wendland form",
            },
            2 => PublishedConstant {
                num: 7,
                den: 4,
                pi_power: 1,
                source: "Dehnen & Aly 2012 (MNRAS 425:1068), DualSPHysics 2D",
            },
            _ => PublishedConstant {
                num: 21,
                den: 16,
                pi_power: 1,
                source: "Dehnen & Aly 2012 (MNRAS 425:1068), DualSPHysics 3D",
            },
        }]
    }
}
