//! Lennard-Jones repulsive walls (dissertation 5.4; Monaghan 1994, J. Comput. Phys. 110:399).
//!
//! Wall particles sit on the wall line; a fluid particle within r0 of one feels
//! `f = D[(r0/r)^p1 − (r0/r)^p2] r⃗/r²` (per unit mass) for r ≤ r0, p1 > p2 (default 4, 2,
//! Monaghan 1994; 12, 6 also common), D ≈ 5gH. The dissertation prints r⃗/r (a unit vector),
//! kept as [`LjForm::PrintedUnit`]. Wall particles do not take part in the SPH sums, so the fluid
//! near a wall has a truncated kernel support.

use super::Boundary;
use crate::neighbours::{CellGrid, Domain};
use crate::particles::Particles;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// For the catenary model: each wall point's Frenet normal η (into the fluid); the force
    /// then acts along η with the Lennard-Jones magnitude, whichever side the particle is on.
    pub normals: Option<Vec<[f64; 2]>>,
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
            normals: None,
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
}

impl Boundary for LennardJones {
    fn name(&self) -> &'static str {
        if self.normals.is_some() {
            "catenary"
        } else {
            "lennard-jones"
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
                self.grid.neighbours_of_point(&xi, &self.walls, buf);
                for &w in buf.iter() {
                    let wx = self.walls[w as usize];
                    let x = [xi[0] - wx[0], xi[1] - wx[1]];
                    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                    let f = self.accel(x, r);
                    match &self.normals {
                        None => {
                            a[0] += f[0];
                            a[1] += f[1];
                        }
                        Some(nrm) => {
                            // The catenary wall acts along its Frenet normal η (into the
                            // fluid) with the Lennard-Jones magnitude.
                            let mag = f[0].hypot(f[1]);
                            let e = nrm[w as usize];
                            a[0] += mag * e[0];
                            a[1] += mag * e[1];
                        }
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catenary_wall_acts_along_its_normal_lennard_jones_radially() {
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        let walls = vec![[0.0, 0.0]];
        let mut lj =
            LennardJones::new(walls, &domain, 0.1, 1.0, 4.0, 2.0, LjForm::RSquared).unwrap();
        let mut parts = Particles::<2>::default();
        parts.push(
            crate::particles::Kind::Fluid,
            [0.03, 0.04],
            [0.0; 2],
            1.0,
            1.0,
        );
        let mut a = vec![[0.0; 2]];
        lj.add_forces(&parts, &mut a);
        // Radial: along (0.03, 0.04).
        assert!(
            (a[0][0] * 0.04 - a[0][1] * 0.03).abs() < 1e-12 * a[0][0].abs(),
            "{:?}",
            a[0]
        );
        let radial = a[0];
        lj.normals = Some(vec![[0.0, 1.0]]);
        let mut b = vec![[0.0; 2]];
        lj.add_forces(&parts, &mut b);
        // Along η = (0, 1), with the same magnitude.
        assert_eq!(b[0][0], 0.0);
        assert!(
            (b[0][1] - radial[0].hypot(radial[1])).abs() < 1e-12 * b[0][1],
            "{:?}",
            b[0]
        );
    }
}
