//! Lucy's "bell" kernel (dissertation 4.28; Lucy 1977, AJ 82:1013).
//!
//! w(q) = (1 + 3q)(1 − q)³ for 0 ≤ q < 1, 0 beyond; σ_d = 5/4, 5/π, 105/(16π). Support h. C².

use super::{PublishedConstant, RadialKernel};
use crate::exact::{q, Piece, PiecewisePoly, Poly};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Default)]
pub struct Lucy;

impl RadialKernel for Lucy {
    const NAME: &'static str = "lucy";
    const SUPPORT: f64 = 1.0;

    #[inline(always)]
    fn w(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            let t = 1.0 - q;
            (1.0 + 3.0 * q) * t * t * t
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            let t = 1.0 - q;
            -12.0 * q * t * t
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw_over_q(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            let t = 1.0 - q;
            -12.0 * t * t
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn d2w(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            -12.0 * (1.0 - q) * (1.0 - 3.0 * q)
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn sigma(&self, dim: usize) -> f64 {
        match dim {
            1 => 5.0 / 4.0,
            2 => 5.0 / PI,
            _ => 105.0 / (16.0 * PI),
        }
    }

    fn exact_shape(&self, _dim: usize) -> Option<PiecewisePoly> {
        let poly = Poly::linear(q(1, 1), q(3, 1)).mul(&Poly::linear(q(1, 1), q(-1, 1)).pow(3));
        Some(PiecewisePoly {
            pieces: vec![Piece {
                lo: q(0, 1),
                hi: q(1, 1),
                poly,
            }],
        })
    }

    fn published(&self, dim: usize) -> Vec<PublishedConstant> {
        let src = "Lucy 1977; dissertation eq. 4.28";
        vec![match dim {
            1 => PublishedConstant {
                num: 5,
                den: 4,
                pi_power: 0,
                source: src,
            },
            2 => PublishedConstant {
                num: 5,
                den: 1,
                pi_power: 1,
                source: src,
            },
            _ => PublishedConstant {
                num: 105,
                den: 16,
                pi_power: 1,
                source: src,
            },
        }]
    }
}
