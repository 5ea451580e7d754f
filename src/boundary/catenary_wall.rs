//! The dissertation's functional wall (5.1.6, (5.14–5.15); Barbosa et al. 2017): wall points on
//! the 2nP-catenary, each pushing a fluid particle within r0 along its Frenet normal η (into the
//! fluid) with the Lennard-Jones magnitude (5.4), whichever side of the point the particle is on.
//! The law (p1, p2, r0, D) is the `[boundary.lennard-jones]` table's; the wall points come from
//! the `[boundary.catenary]` sampling.

use super::lennard_jones::{LennardJones, LennardJonesSpec};
use super::{Boundary, Capabilities, WallContext, WallModel, Walls};
use crate::geometry::catenary::Catenary;
use crate::neighbours::CellGrid;
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// `boundary.model = "catenary"`, with its optional `[boundary.lennard-jones]` table and
/// `boundary.force`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CatenaryWall {
    #[serde(default, rename = "lennard-jones")]
    pub lennard_jones: Option<LennardJonesSpec>,
    /// How the wall pushes (default `distance`).
    #[serde(default)]
    pub force: CatenaryForceForm,
}

/// The catenary wall's force law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CatenaryForceForm {
    /// Conservative: the Lennard-Jones law of the distance d to the curve, f = φ(d) n(x*) with
    /// φ(d) = D[(r0/d)^p1 − (r0/d)^p2]/d and n the inward normal at the nearest point x* of the
    /// curve (= ∇d there), so f = −∇U(d) with U the Lennard-Jones potential of d, which the
    /// energy ledger counts. Valid where d is below the curve's radius of curvature.
    #[default]
    Distance,
    /// The dissertation's (5.14–5.15): every wall point within r0 pushes along its own Frenet
    /// normal η_k with the Lennard-Jones magnitude of the point distance, whichever side of the
    /// point the particle is on. Not the gradient of any potential: in the n = 36 well it feeds
    /// energy in (measured in the README).
    Frenet,
}

/// The wall at run time: the Lennard-Jones points and each point's Frenet normal η.
pub struct CatenaryForce {
    pub lj: LennardJones,
    pub normals: Vec<[f64; 2]>,
}

impl Boundary for CatenaryForce {
    fn name(&self) -> &'static str {
        "catenary"
    }

    fn add_forces(&self, parts: &Particles<2>, accel: &mut [[f64; 2]]) {
        self.lj.add_forces_with(parts, accel, |w, f| {
            let mag = f[0].hypot(f[1]);
            let e = self.normals[w];
            [mag * e[0], mag * e[1]]
        });
    }
}

const CATENARY_ONLY: &str =
    "acts through the catenary's Frenet normals: needs the catenary geometry";

impl WallModel for CatenaryWall {
    const CAPS: Capabilities = Capabilities {
        reference: "5.1.6 (5.14–5.15), the dissertation's 2nP-catenary wall",
        acts_through: "wall points on the curve, force along the Frenet normal with the Lennard-Jones magnitude",
        box_walls: Some(CATENARY_ONLY),
        implicit: Some("its Frenet frame as a local mirror (images), no force"),
        implicit_images: Some(super::mirror::Rule::Ferrari),
        table: Some("lennard-jones"),
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        let spec = self.lennard_jones.clone().unwrap_or_default();
        let w = spec.walls(ctx)?;
        let boundary: Box<dyn Boundary> = match (self.force, ctx.catenary) {
            (CatenaryForceForm::Distance, Some(c)) => {
                let grid = CellGrid::build(&w.domain, 1.5 * w.lj.r0, &w.lj.walls)?;
                Box::new(CatenaryDistance {
                    curve: c.curve(),
                    lj: w.lj,
                    grid,
                })
            }
            _ => Box::new(CatenaryForce {
                lj: w.lj,
                normals: w.normals,
            }),
        };
        Ok(Walls {
            boundary,
            domain: w.domain,
            warnings: w.warnings,
        })
    }
}

/// The conservative catenary wall ([`CatenaryForceForm::Distance`]).
pub struct CatenaryDistance {
    pub curve: Catenary,
    /// The law (r0, D, p1, p2, form) and the wall points (the curve's sampling), whose nearest
    /// one seeds the search for the foot point.
    pub lj: LennardJones,
    grid: CellGrid<2>,
}

impl CatenaryDistance {
    /// The foot x* of the nearest point of the curve to `p` and the signed distance d (positive
    /// on the fluid side, along the inward normal η(x*)), or `None` when no wall point is near.
    /// The nearest point is the global one: a bracketed Newton search from every wall point
    /// within 1.5 r0, the closest foot kept (in a tight bend two branches of the curve can be
    /// within r0, and the distance is to the nearer).
    pub fn foot(&self, p: [f64; 2], buf: &mut Vec<u32>) -> Option<(f64, f64, [f64; 2])> {
        buf.clear();
        self.grid.neighbours_of_point(&p, &self.lj.walls, buf);
        buf.sort_unstable();
        let n = self.lj.walls.len();
        let c = &self.curve;
        let mut best: Option<(f64, f64)> = None;
        for &w in buf.iter() {
            let w = w as usize;
            let (lo, hi) = (
                self.lj.walls[w.saturating_sub(1)][0],
                self.lj.walls[(w + 1).min(n - 1)][0],
            );
            // Newton on g(x) = (x − p_x) + (f(x) − p_y) f′(x) = 0, kept in the bracket of the
            // neighbouring samples.
            let mut x = self.lj.walls[w][0];
            for _ in 0..20 {
                let (f, df, d2f) = (c.f(x), c.df(x), c.d2f(x));
                let g = (x - p[0]) + (f - p[1]) * df;
                let gp = 1.0 + df * df + (f - p[1]) * d2f;
                if gp <= 0.0 {
                    break;
                }
                let next = (x - g / gp).clamp(lo.min(hi), lo.max(hi));
                let done = (next - x).abs() <= 1e-14 * (1.0 + x.abs());
                x = next;
                if done {
                    break;
                }
            }
            let r2 = (p[0] - x).powi(2) + (p[1] - c.f(x)).powi(2);
            if best.is_none_or(|b| r2 < b.1) {
                best = Some((x, r2));
            }
        }
        let (x, _) = best?;
        let (_, eta) = c.frame(x);
        let d = (p[0] - x) * eta[0] + (p[1] - c.f(x)) * eta[1];
        Some((x, d, eta))
    }
}

impl Boundary for CatenaryDistance {
    fn name(&self) -> &'static str {
        "catenary"
    }

    fn add_forces(&self, parts: &Particles<2>, accel: &mut [[f64; 2]]) {
        use rayon::prelude::*;
        let n = parts.n_fluid;
        accel[..n]
            .par_iter_mut()
            .enumerate()
            .for_each_init(Vec::new, |buf, (i, a)| {
                if let Some((_, d, eta)) = self.foot(parts.position[i], buf) {
                    // The law is zero outside 0 < d < r0 (`LennardJones::accel`'s range).
                    let mag = self.lj.accel([d, 0.0], d)[0];
                    a[0] += mag * eta[0];
                    a[1] += mag * eta[1];
                }
            });
    }

    /// Σ_i m_i U(d_i), U the Lennard-Jones potential of the distance to the curve.
    fn potential_energy(&self, parts: &Particles<2>) -> f64 {
        let mut buf = Vec::new();
        let mut total = 0.0;
        for i in 0..parts.n_fluid {
            if let Some((_, d, _)) = self.foot(parts.position[i], &mut buf) {
                // Zero outside 0 < d < r0 (`LennardJones::potential`'s range).
                total += parts.mass[i] * self.lj.potential(d);
            }
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::lennard_jones::LjForm;
    use crate::neighbours::Domain;

    #[test]
    fn catenary_wall_acts_along_its_normal_lennard_jones_radially() {
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        let walls = vec![[0.0, 0.0]];
        let lj = LennardJones::new(walls, &domain, 0.1, 1.0, 4.0, 2.0, LjForm::RSquared).unwrap();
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
        let wall = CatenaryForce {
            lj,
            normals: vec![[0.0, 1.0]],
        };
        let mut b = vec![[0.0; 2]];
        wall.add_forces(&parts, &mut b);
        // Along η = (0, 1), with the same magnitude.
        assert_eq!(b[0][0], 0.0);
        assert!(
            (b[0][1] - radial[0].hypot(radial[1])).abs() < 1e-12 * b[0][1],
            "{:?}",
            b[0]
        );
    }

    /// The n = 4 well's curve, `n` wall points evenly spaced in x, and the conservative wall on
    /// them (Lennard-Jones r0, D = 1, p1 = 4, p2 = 2).
    fn n4_wall(n: usize, r0: f64) -> (Catenary, Vec<[f64; 2]>, CatenaryDistance) {
        let (scene, _) = crate::scene::Scene::load("catenary-n4", &[]).unwrap();
        let c = scene.boundary.catenary.as_ref().unwrap().curve();
        let (lo, hi) = (&scene.domain.lo, &scene.domain.hi);
        let domain = Domain::bounded([lo[0], lo[1]], [hi[0], hi[1]]);
        let hw = c.half_width();
        let walls: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let x = -hw + 2.0 * hw * k as f64 / (n - 1) as f64;
                [x, c.f(x)]
            })
            .collect();
        let lj =
            LennardJones::new(walls.clone(), &domain, r0, 1.0, 4.0, 2.0, LjForm::RSquared).unwrap();
        let grid = CellGrid::build(&domain, 1.5 * r0, &walls).unwrap();
        (c, walls, CatenaryDistance { curve: c, lj, grid })
    }

    /// The foot point of the conservative wall is the curve's nearest point, at either end of
    /// the well as in its middle: the distance `foot` returns equals the minimum over 2·10⁵
    /// points of the curve (an independent path, exact to the sampling's O(spacing²)), for
    /// points within r0 of the first, the last and a middle wall point.
    #[test]
    fn the_foot_is_the_nearest_point_of_the_curve_at_both_ends() {
        let r0 = 0.03;
        let (c, walls, wall) = n4_wall(201, r0);
        let (n, hw) = (walls.len(), c.half_width());
        let fine = 200_000;
        let nearest = |p: [f64; 2]| {
            (0..=fine)
                .map(|k| {
                    let x = -hw + 2.0 * hw * k as f64 / fine as f64;
                    (p[0] - x).hypot(p[1] - c.f(x))
                })
                .fold(f64::INFINITY, f64::min)
        };
        let mut buf = Vec::new();
        let mut worst = 0.0f64;
        for w in [0, 1, n / 2, n - 2, n - 1] {
            let (_, eta) = c.frame(walls[w][0]);
            let p = [
                walls[w][0] + 0.5 * r0 * eta[0],
                walls[w][1] + 0.5 * r0 * eta[1],
            ];
            let (_, d, _) = wall.foot(p, &mut buf).expect("a wall point is near");
            let want = nearest(p);
            worst = worst.max((d.abs() - want).abs());
            assert!(
                (d.abs() - want).abs() < 1e-7,
                "wall point {w}: {d} against {want}"
            );
        }
        println!("max |d − nearest| over five points, ends included: {worst:.2e} (r0 = {r0})");
    }

    /// A particle on the curve (d = 0) takes no force and adds no potential: the law φ(d) and
    /// U(d) are singular there (∝ d^−(p1+1) and d^−p1), the wall acts for 0 < d < r0 only (the
    /// Lennard-Jones law's own range), and a particle at d ≤ 0 is the put-back's. A particle
    /// placed on a wall point is at d = 0 exactly (the foot's Newton starts there with g = 0).
    /// A particle at r0/2 on the fluid side is pushed along η with a finite force, so the test
    /// is not vacuous. (Shard 8/10 of src/boundary missed `d > 0` → `d >= 0` in a guard of its
    /// own that repeated the law's range: equivalent, and the guard is gone.)
    #[test]
    fn a_particle_on_the_curve_takes_no_singular_force() {
        let r0 = 0.03;
        let (c, walls, wall) = n4_wall(101, r0);
        let w = 30;
        let (_, eta) = c.frame(walls[w][0]);
        let mut parts = Particles::<2>::default();
        for off in [0.0, 0.5 * r0] {
            let x = [walls[w][0] + off * eta[0], walls[w][1] + off * eta[1]];
            parts.push(crate::particles::Kind::Fluid, x, [0.0; 2], 1.0, 1.0);
        }
        let (_, d, _) = wall.foot(parts.position[0], &mut Vec::new()).unwrap();
        assert_eq!(d, 0.0, "a particle on a wall point is at d = 0");
        let mut a = vec![[0.0; 2]; 2];
        wall.add_forces(&parts, &mut a);
        println!("on the curve: a = {:?}; at r0/2: a = {:?}", a[0], a[1]);
        assert_eq!(a[0], [0.0, 0.0], "no force on the curve");
        let along = a[1][0] * eta[0] + a[1][1] * eta[1];
        assert!(
            along.is_finite() && along > 0.0,
            "pushed into the fluid at r0/2: {along}"
        );
        let mut on = Particles::<2>::default();
        on.push(
            crate::particles::Kind::Fluid,
            parts.position[0],
            [0.0; 2],
            1.0,
            1.0,
        );
        assert_eq!(wall.potential_energy(&on), 0.0, "no potential on the curve");
    }
}
