//! Cubic B-spline (dissertation 4.30; Monaghan & Lattanzio 1985).
//!
//! w(q) = 2/3 − q² + q³/2 for 0 ≤ q < 1, (2 − q)³/6 for 1 ≤ q < 2, 0 beyond;
//! σ_d = 1, 15/(7π), 3/(2π). Support 2h. C² (the third derivative jumps at q = 0, 1, 2).

use super::{PublishedConstant, RadialKernel};
use crate::exact::{q, Piece, PiecewisePoly, Poly};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Default)]
pub struct CubicSpline;

impl RadialKernel for CubicSpline {
    const NAME: &'static str = "cubic-spline";
    const SUPPORT: f64 = 2.0;

    #[inline(always)]
    fn w(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            2.0 / 3.0 - q * q + 0.5 * q * q * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            t * t * t / 6.0
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            -2.0 * q + 1.5 * q * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.5 * t * t
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn d2w(&self, _dim: usize, q: f64) -> f64 {
        if q < 1.0 {
            -2.0 + 3.0 * q
        } else if q < 2.0 {
            2.0 - q
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn sigma(&self, dim: usize) -> f64 {
        match dim {
            1 => 1.0,
            2 => 15.0 / (7.0 * PI),
            _ => 3.0 / (2.0 * PI),
        }
    }

    fn exact_shape(&self, _dim: usize) -> Option<PiecewisePoly> {
        let inner = Poly::from_coeffs(vec![q(2, 3), q(0, 1), q(-1, 1), q(1, 2)]);
        let outer = Poly::linear(q(2, 1), q(-1, 1)).pow(3).scale(&q(1, 6));
        Some(PiecewisePoly {
            pieces: vec![
                Piece {
                    lo: q(0, 1),
                    hi: q(1, 1),
                    poly: inner,
                },
                Piece {
                    lo: q(1, 1),
                    hi: q(2, 1),
                    poly: outer,
                },
            ],
        })
    }

    fn published(&self, dim: usize) -> Vec<PublishedConstant> {
        let src = "Monaghan & Lattanzio 1985, A&A 149:135; Liu & Liu 2003 (eq. 3.6)";
        vec![match dim {
            1 => PublishedConstant {
                num: 1,
                den: 1,
                pi_power: 0,
                source: src,
            },
            2 => PublishedConstant {
                num: 15,
                den: 7,
                pi_power: 1,
                source: src,
            },
            _ => PublishedConstant {
                num: 3,
                den: 2,
                pi_power: 1,
                source: src,
            },
        }]
    }
}
