//! Lennard-Jones repulsive walls (dissertation 5.4; Monaghan 1994, J. Comput. Phys. 110:399).
//!
//! Wall particles sit on the wall line; a fluid particle within r0 of one feels
//! `f = D[(r0/r)^p1 − (r0/r)^p2] r⃗/r²` (per unit mass) for r ≤ r0, p1 > p2 (default 4, 2,
//! Monaghan 1994; 12, 6 also common), D ≈ 5gH. The dissertation prints r⃗/r (a unit vector),
//! kept as [`LjForm::PrintedUnit`]. Wall particles do not take part in the SPH sums, so the fluid
//! near a wall has a truncated kernel support.

use super::{Boundary, Capabilities, WallContext, WallModel, Walls};
use crate::neighbours::{CellGrid, Domain};
use crate::particles::Particles;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The `[boundary.lennard-jones]` table: the repulsive law (also the catenary wall's).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LennardJonesSpec {
    #[serde(default = "p1")]
    pub p1: f64,
    #[serde(default = "p2")]
    pub p2: f64,
    /// Cut-off r0 (default: the wall-particle spacing, dx/2).
    #[serde(default)]
    pub r0: Option<f64>,
    /// Strength D (default 5 g H with H the highest fluid column, Monaghan 1994).
    #[serde(default)]
    pub strength: Option<f64>,
    #[serde(default)]
    pub form: LjForm,
}

fn p1() -> f64 {
    4.0
}
fn p2() -> f64 {
    2.0
}

impl Default for LennardJonesSpec {
    fn default() -> Self {
        LennardJonesSpec {
            p1: p1(),
            p2: p2(),
            r0: None,
            strength: None,
            form: LjForm::default(),
        }
    }
}

/// `boundary.model = "lennard-jones"`, with its optional `[boundary.lennard-jones]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LennardJonesWall {
    #[serde(default, rename = "lennard-jones")]
    pub lennard_jones: Option<LennardJonesSpec>,
}

/// The Lennard-Jones walls of a scene: the force, each wall point's inward normal (the
/// catenary's Frenet η), the search domain and the warnings.
pub struct LjWalls {
    pub lj: LennardJones,
    pub normals: Vec<[f64; 2]>,
    pub domain: Domain<2>,
    pub warnings: Vec<String>,
}

impl LennardJonesSpec {
    /// The walls' force law on a scene: wall points every dx/2 (r0 = dx/2 unless set) with the
    /// strength D = 5gH unless set (H the fluid column), and the search domain.
    pub fn walls(&self, ctx: &WallContext<'_>) -> crate::Result<LjWalls> {
        let mut warnings = Vec::new();
        let r0 = self.r0.unwrap_or(0.5 * ctx.dx);
        let height = (ctx.top - ctx.bottom + 0.5 * ctx.dx).max(ctx.dx);
        let strength = self.strength.unwrap_or(5.0 * ctx.g.max(1e-12) * height);
        if ctx.g == 0.0 && self.strength.is_none() {
            warnings.push("lennard-jones strength D defaults to 5gH, but there is no gravity: set boundary.lennard-jones.strength".into());
        }
        let (walls, normals) = ctx.wall_points(0.5 * ctx.dx);
        let domain = ctx.grown(2.0 * ctx.support.max(r0));
        let lj = LennardJones::new(walls, &domain, r0, strength, self.p1, self.p2, self.form)?;
        Ok(LjWalls {
            lj,
            normals,
            domain,
            warnings,
        })
    }
}

impl WallModel for LennardJonesWall {
    const CAPS: Capabilities = Capabilities {
        reference: "(5.4), Monaghan 1994",
        acts_through: "a repulsive force from wall points",
        table: Some("lennard-jones"),
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        let spec = self.lennard_jones.clone().unwrap_or_default();
        let w = spec.walls(ctx)?;
        Ok(Walls {
            boundary: Box::new(w.lj),
            domain: w.domain,
            warnings: w.warnings,
        })
    }
}

/// The force law of the Lennard-Jones wall (5.4), correct or as printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LjForm {
    /// f = D[(r0/r)^p1 − (r0/r)^p2] r⃗/r² (Monaghan 1994).
    #[default]
    RSquared,
    /// The dissertation's (5.4) as printed, with the unit vector r⃗/r.
    PrintedUnit,
}

pub struct LennardJones {
    pub walls: Vec<[f64; 2]>,
    grid: CellGrid<2>,
    pub r0: f64,
    pub strength: f64,
    pub p1: f64,
    pub p2: f64,
    pub form: LjForm,
}

impl LennardJones {
    pub fn new(
        walls: Vec<[f64; 2]>,
        domain: &Domain<2>,
        r0: f64,
        strength: f64,
        p1: f64,
        p2: f64,
        form: LjForm,
    ) -> crate::Result<Self> {
        let grid = CellGrid::build(domain, r0, &walls)?;
        Ok(LennardJones {
            walls,
            grid,
            r0,
            strength,
            p1,
            p2,
            form,
        })
    }

    /// Acceleration on a particle at separation `x` (fluid − wall), |x| = r.
    #[inline(always)]
    pub fn accel(&self, x: [f64; 2], r: f64) -> [f64; 2] {
        if r >= self.r0 || r <= 0.0 {
            return [0.0; 2];
        }
        let q = self.r0 / r;
        let mag = self.strength * (q.powf(self.p1) - q.powf(self.p2));
        let f = match self.form {
            LjForm::RSquared => mag / (r * r),
            LjForm::PrintedUnit => mag / r,
        };
        [f * x[0], f * x[1]]
    }

    /// The potential per unit mass of one wall point at distance r, zero from r0 on (where the
    /// force ends), so that −dU/dr is the magnitude of [`Self::accel`]: with q = r0/r,
    /// U = D[(q^p1 − 1)/p1 − (q^p2 − 1)/p2] for Monaghan 1994's r⃗/r², and
    /// U = D r0[(q^(p1−1) − 1)/(p1 − 1) − (q^(p2−1) − 1)/(p2 − 1)] for the printed r⃗/r.
    #[inline(always)]
    pub fn potential(&self, r: f64) -> f64 {
        if r >= self.r0 || r <= 0.0 {
            return 0.0;
        }
        let q = self.r0 / r;
        let (p1, p2) = (self.p1, self.p2);
        match self.form {
            LjForm::RSquared => self.strength * ((q.powf(p1) - 1.0) / p1 - (q.powf(p2) - 1.0) / p2),
            LjForm::PrintedUnit => {
                let part = |p: f64| {
                    if p == 1.0 {
                        q.ln()
                    } else {
                        (q.powf(p - 1.0) - 1.0) / (p - 1.0)
                    }
                };
                self.strength * self.r0 * (part(p1) - part(p2))
            }
        }
    }
}

impl LennardJones {
    /// Add to each fluid particle the force of every wall point within r0, turned by
    /// `direct(wall point, force)` (the radial force itself for this model).
    pub fn add_forces_with(
        &self,
        parts: &Particles<2>,
        accel: &mut [[f64; 2]],
        direct: impl Fn(usize, [f64; 2]) -> [f64; 2] + Sync,
    ) {
        let n = parts.n_fluid;
        accel[..n].par_iter_mut().enumerate().for_each(|(i, a)| {
            let xi = parts.position[i];
            self.grid.for_each_near_point(&xi, &self.walls, |w| {
                let wx = self.walls[w as usize];
                let x = [xi[0] - wx[0], xi[1] - wx[1]];
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                let f = direct(w as usize, self.accel(x, r));
                a[0] += f[0];
                a[1] += f[1];
            });
        });
    }
}

impl Boundary for LennardJones {
    fn name(&self) -> &'static str {
        "lennard-jones"
    }

    fn add_forces(&self, parts: &Particles<2>, accel: &mut [[f64; 2]]) {
        self.add_forces_with(parts, accel, |_, f| f);
    }

    /// Σ_i m_i Σ_w U(|x_i − x_w|), summed in particle order (bitwise independent of threads).
    fn potential_energy(&self, parts: &Particles<2>) -> f64 {
        let mut buf = Vec::new();
        let mut total = 0.0;
        for i in 0..parts.n_fluid {
            buf.clear();
            let xi = parts.position[i];
            self.grid.neighbours_of_point(&xi, &self.walls, &mut buf);
            let mut u = 0.0;
            for &w in buf.iter() {
                let wx = self.walls[w as usize];
                u += self.potential((xi[0] - wx[0]).hypot(xi[1] - wx[1]));
            }
            total += parts.mass[i] * u;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default law is Monaghan 1994's (p1, p2) = (4, 2), whether the table is left out or
    /// given empty; a table that names one exponent keeps the other's default.
    #[test]
    fn the_default_exponents_are_monaghan_1994s() {
        let d = LennardJonesSpec::default();
        let empty: LennardJonesSpec = toml::from_str("").unwrap();
        let only_p1: LennardJonesSpec = toml::from_str("p1 = 12.0").unwrap();
        println!(
            "default ({}, {}), empty table ({}, {}), p1 = 12: ({}, {})",
            d.p1, d.p2, empty.p1, empty.p2, only_p1.p1, only_p1.p2
        );
        assert_eq!((d.p1, d.p2), (4.0, 2.0));
        assert_eq!((empty.p1, empty.p2), (4.0, 2.0));
        assert_eq!((only_p1.p1, only_p1.p2), (12.0, 2.0));
    }

    /// The wall potential is the force's: −dU/dr equals the radial component of `accel`
    /// (a sixth-order central difference, error O(δ⁶) far below the 1e-9 asked), U(r0) = 0
    /// where the force ends, for both forms and two exponent pairs.
    #[test]
    fn potential_is_the_force_potential() {
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        for form in [LjForm::RSquared, LjForm::PrintedUnit] {
            for (p1, p2) in [(4.0, 2.0), (12.0, 6.0)] {
                let lj =
                    LennardJones::new(vec![[0.0, 0.0]], &domain, 0.01, 9.81, p1, p2, form).unwrap();
                assert_eq!(lj.potential(lj.r0), 0.0);
                let mut worst: f64 = 0.0;
                for k in 0..10 {
                    let r = lj.r0 * (0.5 + 0.05 * k as f64);
                    let d = 1e-5 * r;
                    let u = |s: f64| lj.potential(s);
                    let du = (45.0 * (u(r + d) - u(r - d))
                        - 9.0 * (u(r + 2.0 * d) - u(r - 2.0 * d))
                        + (u(r + 3.0 * d) - u(r - 3.0 * d)))
                        / (60.0 * d);
                    let a = lj.accel([r, 0.0], r)[0];
                    worst = worst.max((-du - a).abs() / a.abs());
                }
                eprintln!("{form:?} ({p1}, {p2}): max |−dU/dr − a|/|a| = {worst:.2e}");
                assert!(worst < 1e-9, "{form:?} ({p1}, {p2}): {worst:e}");
            }
        }
    }
}
