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
use crate::scene::LjForm;
use rayon::prelude::*;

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
                    a[0] += f[0];
                    a[1] += f[1];
                }
            });
    }
}
