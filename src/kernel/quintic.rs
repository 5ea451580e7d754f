//! Quintic spline (dissertation App. B; Morris, Fox & Zhu 1997, J. Comput. Phys. 136:214).
//!
//! w(q) = (3 − q)⁵ − 6(2 − q)⁵ + 15(1 − q)⁵ with each term dropped beyond its own cut-off
//! (q = 1, 2, 3). Support 3h. C⁴. The dissertation gives no σ_d; the exact derivation gives
//! 1/120, 7/(478π), 1/(120π). A widely copied table prints 3/(359π) in 3D, 0.28 % off; the
//! verification suite tells the two apart.

use super::{PublishedConstant, RadialKernel};
use crate::exact::{q, Piece, PiecewisePoly, Poly};
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Default)]
pub struct QuinticSpline;

#[inline(always)]
fn p4(x: f64) -> f64 {
    let x2 = x * x;
    x2 * x2
}

impl RadialKernel for QuinticSpline {
    const NAME: &'static str = "quintic-spline";
    const SUPPORT: f64 = 3.0;

    #[inline(always)]
    fn w(&self, _dim: usize, q: f64) -> f64 {
        let (a, b, c) = (3.0 - q, 2.0 - q, 1.0 - q);
        if q < 1.0 {
            p4(a) * a - 6.0 * p4(b) * b + 15.0 * p4(c) * c
        } else if q < 2.0 {
            p4(a) * a - 6.0 * p4(b) * b
        } else if q < 3.0 {
            p4(a) * a
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn dw(&self, _dim: usize, q: f64) -> f64 {
        let (a, b, c) = (3.0 - q, 2.0 - q, 1.0 - q);
        if q < 1.0 {
            -5.0 * (p4(a) - 6.0 * p4(b) + 15.0 * p4(c))
        } else if q < 2.0 {
            -5.0 * (p4(a) - 6.0 * p4(b))
        } else if q < 3.0 {
            -5.0 * p4(a)
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn d2w(&self, _dim: usize, q: f64) -> f64 {
        let (a, b, c) = (3.0 - q, 2.0 - q, 1.0 - q);
        if q < 1.0 {
            20.0 * (a * a * a - 6.0 * b * b * b + 15.0 * c * c * c)
        } else if q < 2.0 {
            20.0 * (a * a * a - 6.0 * b * b * b)
        } else if q < 3.0 {
            20.0 * a * a * a
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn sigma(&self, dim: usize) -> f64 {
        match dim {
            1 => 1.0 / 120.0,
            2 => 7.0 / (478.0 * PI),
            _ => 1.0 / (120.0 * PI),
        }
    }

    fn exact_shape(&self, _dim: usize) -> Option<PiecewisePoly> {
        let t = |c: i64| Poly::linear(q(c, 1), q(-1, 1)).pow(5);
        let outer = t(3);
        let middle = outer.sub(&t(2).scale(&q(6, 1)));
        let inner = middle.add(&t(1).scale(&q(15, 1)));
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
                    poly: middle,
                },
                Piece {
                    lo: q(2, 1),
                    hi: q(3, 1),
                    poly: outer,
                },
            ],
        })
    }

    fn published(&self, dim: usize) -> Vec<PublishedConstant> {
        let morris = "Morris, Fox & Zhu 1997, JCP 136:214 (2D); Liu & Liu 2003, eq. 3.10";
        match dim {
            1 => vec![PublishedConstant {
                num: 1,
                den: 120,
                pi_power: 0,
                source: morris,
            }],
            2 => vec![PublishedConstant {
                num: 7,
                den: 478,
                pi_power: 1,
                source: morris,
            }],
            _ => vec![
                PublishedConstant {
                    num: 1,
                    den: 120,
                    pi_power: 1,
                    source: morris,
                },
                PublishedConstant {
                    num: 3,
                    den: 359,
                    pi_power: 1,
                    source: "widely copied kernel table (3D entry 3/(359π))",
                },
            ],
        }
    }
}
