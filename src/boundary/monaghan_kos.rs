//! Normal-force walls: Monaghan & Kos 2001 (dissertation 5.1–5.2) and Monaghan 2005 (5.3).
//!
//! Wall points with inward normals n and spacing p0. For a fluid particle at x_f, with
//! y = (x_f − x_w)·n and x = (x_f − x_w)·τ the normal and tangential distances:
//!
//! **Monaghan & Kos 2001**, f = n R(y) P(x), q = y/(2p0), R(y) = A(1 − q)/√q,
//! P(x) = ½[1 + cos(πx/p0)]. Settled here (SPEC §5): A = (1/h)(0.01c² + βc·|v·n|) with the
//! velocity term only while approaching (v·n < 0) and the 0.01c² term always (a resting particle
//! keeps its support); the cut-offs are |x| < p0 and 0 < q < 1 (so R never turns attractive).
//! The printed form ([`WallLaw::MonaghanKosPrinted`]) keeps A = (1/h)(0.01c + βc v·n), applied
//! only while approaching, P for every x < p0, and R for every q > 0.
//!
//! **Monaghan 2005** (Rep. Prog. Phys. 68:1703, §5.5): f = (m_w/(m_f + m_w)) Γ(y) χ(x) n with
//! equal masses (factor ½), Γ(y) = (0.02c²/y)·g(q), q = y/h, g = 2/3 (q < 2/3), 2q − 3q²/2
//! (2/3 ≤ q < 1), (2 − q)²/2 (1 ≤ q < 2) — the shape of the cubic spline's |w′| with its peak
//! flattened — and χ(x) = 1 − |x|/p0 for |x| < p0. The dissertation prints R(y) = β∇W(q) with
//! β = 0.01c, which is not an acceleration; that literal form is
//! [`WallLaw::Monaghan2005Printed`]: R = 0.01c·|∇W(y, h)| (cubic spline, 2D).

use super::Boundary;
use crate::kernel::{CubicSpline, RadialKernel};
use crate::neighbours::{CellGrid, Domain};
use crate::particles::Particles;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WallLaw {
    MonaghanKos,
    MonaghanKosPrinted,
    Monaghan2005,
    Monaghan2005Printed,
}

pub struct NormalForceWall {
    pub law: WallLaw,
    pub walls: Vec<[f64; 2]>,
    pub normals: Vec<[f64; 2]>,
    pub p0: f64,
    pub h: f64,
    pub c: f64,
    pub beta: f64,
    grid: CellGrid<2>,
}

impl NormalForceWall {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        law: WallLaw,
        walls: Vec<[f64; 2]>,
        normals: Vec<[f64; 2]>,
        domain: &Domain<2>,
        p0: f64,
        h: f64,
        c: f64,
    ) -> crate::Result<Self> {
        let reach = match law {
            WallLaw::MonaghanKos | WallLaw::MonaghanKosPrinted => 2.0 * p0,
            WallLaw::Monaghan2005 | WallLaw::Monaghan2005Printed => 2.0 * h,
        };
        let grid = CellGrid::build(domain, reach.hypot(p0), &walls)?;
        Ok(NormalForceWall {
            law,
            walls,
            normals,
            p0,
            h,
            c,
            beta: 1.0,
            grid,
        })
    }

    /// Acceleration magnitude along n for normal distance y, tangential x, normal velocity vn.
    pub fn magnitude(&self, y: f64, x: f64, vn: f64) -> f64 {
        let (p0, h, c) = (self.p0, self.h, self.c);
        match self.law {
            WallLaw::MonaghanKos => {
                let q = y / (2.0 * p0);
                if !(q > 0.0 && q < 1.0 && x.abs() < p0) {
                    return 0.0;
                }
                let a = (0.01 * c * c
                    + if vn < 0.0 {
                        self.beta * c * vn.abs()
                    } else {
                        0.0
                    })
                    / h;
                a * (1.0 - q) / q.sqrt() * 0.5 * (1.0 + (std::f64::consts::PI * x / p0).cos())
            }
            WallLaw::MonaghanKosPrinted => {
                let q = y / (2.0 * p0);
                if !(q > 0.0 && x < p0 && vn < 0.0) {
                    return 0.0;
                }
                let a = (0.01 * c + self.beta * c * vn) / h;
                a * (1.0 - q) / q.sqrt() * 0.5 * (1.0 + (std::f64::consts::PI * x / p0).cos())
            }
            WallLaw::Monaghan2005 => {
                let q = y / h;
                if !(q > 0.0 && q < 2.0 && x.abs() < p0) {
                    return 0.0;
                }
                let g = if q < 2.0 / 3.0 {
                    2.0 / 3.0
                } else if q < 1.0 {
                    2.0 * q - 1.5 * q * q
                } else {
                    0.5 * (2.0 - q) * (2.0 - q)
                };
                0.5 * 0.02 * c * c / y * g * (1.0 - x.abs() / p0)
            }
            WallLaw::Monaghan2005Printed => {
                if !(y > 0.0 && x.abs() < p0) {
                    return 0.0;
                }
                0.01 * c * CubicSpline.dw_dr(2, y, h).abs() * (1.0 - x.abs() / p0)
            }
        }
    }
}

impl Boundary for NormalForceWall {
    fn name(&self) -> &'static str {
        match self.law {
            WallLaw::MonaghanKos | WallLaw::MonaghanKosPrinted => "monaghan-kos",
            WallLaw::Monaghan2005 | WallLaw::Monaghan2005Printed => "monaghan-2005",
        }
    }

    fn add_forces(&self, parts: &Particles<2>, accel: &mut [[f64; 2]]) {
        let n = parts.n_fluid;
        accel[..n]
            .par_iter_mut()
            .enumerate()
            .for_each_init(Vec::new, |buf, (i, a)| {
                buf.clear();
                let xi = parts.position[i];
                let vi = parts.velocity[i];
                self.grid.neighbours_of_point(&xi, &self.walls, buf);
                for &w in buf.iter() {
                    let (wx, nn) = (self.walls[w as usize], self.normals[w as usize]);
                    let d = [xi[0] - wx[0], xi[1] - wx[1]];
                    let y = d[0] * nn[0] + d[1] * nn[1];
                    let x = d[0] * nn[1] - d[1] * nn[0];
                    let vn = vi[0] * nn[0] + vi[1] * nn[1];
                    let m = self.magnitude(y, x, vn);
                    a[0] += m * nn[0];
                    a[1] += m * nn[1];
                }
            });
    }
}
