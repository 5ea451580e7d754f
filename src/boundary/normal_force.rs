//! Normal-force walls (Monaghan & Kos 2001, Monaghan 2005): wall points with inward normals n
//! and spacing p0; a fluid particle at x_f feels an acceleration of magnitude
//! `law.magnitude(y, x, v·n)` along n from each wall point, with y = (x_f − x_w)·n and
//! x = (x_f − x_w)·τ its normal and tangential distances. The law is a type parameter (static
//! dispatch): its formula is in the law's own file.

use super::{Boundary, WallContext, Walls};
use crate::neighbours::{CellGrid, Domain};
use crate::particles::Particles;
use rayon::prelude::*;

/// The scales a law reads: the wall spacing p0, h, the sound speed c and the velocity factor β.
#[derive(Clone, Copy, Debug)]
pub struct Scales {
    pub p0: f64,
    pub h: f64,
    pub c: f64,
    pub beta: f64,
}

/// A normal-force law.
pub trait NormalLaw: Copy + Send + Sync + 'static {
    const NAME: &'static str;
    /// How far along n the force reaches.
    fn reach(s: &Scales) -> f64;
    /// Acceleration magnitude along n for normal distance y, tangential x, normal velocity vn.
    fn magnitude(&self, s: &Scales, y: f64, x: f64, vn: f64) -> f64;
}

pub struct NormalForceWall<L: NormalLaw> {
    pub law: L,
    pub walls: Vec<[f64; 2]>,
    pub normals: Vec<[f64; 2]>,
    pub scales: Scales,
    grid: CellGrid<2>,
}

impl<L: NormalLaw> NormalForceWall<L> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        law: L,
        walls: Vec<[f64; 2]>,
        normals: Vec<[f64; 2]>,
        domain: &Domain<2>,
        p0: f64,
        h: f64,
        c: f64,
    ) -> crate::Result<Self> {
        let scales = Scales {
            p0,
            h,
            c,
            beta: 1.0,
        };
        let grid = CellGrid::build(domain, L::reach(&scales).hypot(p0), &walls)?;
        Ok(NormalForceWall {
            law,
            walls,
            normals,
            scales,
            grid,
        })
    }

    pub fn magnitude(&self, y: f64, x: f64, vn: f64) -> f64 {
        self.law.magnitude(&self.scales, y, x, vn)
    }

    /// The acceleration wall point `w` gives a fluid particle at `xi` moving at `vi`: the law
    /// at its normal and tangential distances, along the point's normal.
    #[inline]
    pub fn accel_from(&self, w: usize, xi: [f64; 2], vi: [f64; 2]) -> [f64; 2] {
        let (wx, nn) = (self.walls[w], self.normals[w]);
        let d = [xi[0] - wx[0], xi[1] - wx[1]];
        let y = d[0] * nn[0] + d[1] * nn[1];
        let x = d[0] * nn[1] - d[1] * nn[0];
        let vn = vi[0] * nn[0] + vi[1] * nn[1];
        let m = self.magnitude(y, x, vn);
        [m * nn[0], m * nn[1]]
    }
}

/// The walls of a normal-force law on a scene: wall points every dx/2 (p0), as Monaghan & Kos
/// place them, along the geometry's faces or the catenary.
pub fn walls<L: NormalLaw>(law: L, ctx: &WallContext<'_>) -> crate::Result<Walls> {
    let p0 = 0.5 * ctx.dx;
    let (walls, normals) = ctx.wall_points(p0);
    let domain = ctx.grown(2.0 * ctx.support);
    let w = NormalForceWall::new(law, walls, normals, &domain, p0, ctx.h, ctx.eos.c0)?;
    Ok(Walls {
        boundary: Box::new(w),
        domain,
        warnings: Vec::new(),
    })
}

impl<L: NormalLaw> Boundary for NormalForceWall<L> {
    fn name(&self) -> &'static str {
        L::NAME
    }

    fn add_forces(&self, parts: &Particles<2>, accel: &mut [[f64; 2]]) {
        let n = parts.n_fluid;
        accel[..n].par_iter_mut().enumerate().for_each(|(i, a)| {
            let xi = parts.position[i];
            let vi = parts.velocity[i];
            self.grid.for_each_near_point(&xi, &self.walls, |w| {
                let f = self.accel_from(w as usize, xi, vi);
                a[0] += f[0];
                a[1] += f[1];
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::monaghan_2005::{Monaghan2005, Monaghan2005Printed};
    use crate::boundary::monaghan_kos::MonaghanKos;
    use crate::particles::Kind;

    /// The force on each fluid particle is the sum of `accel_from` over *every* wall point
    /// (brute force), at distances from the wall up to past the law's reach: the wall-point search
    /// (its radius from `NormalLaw::reach`) finds all the points the law acts from, and a
    /// particle beyond p0 from the wall (the search's radius without the reach) still feels
    /// the force where the law says it does.
    fn forces_are_the_law_over_every_wall_point<L: NormalLaw + Default>() {
        let (p0, h, c) = (0.01, 0.026, 20.0);
        let walls: Vec<[f64; 2]> = (0..=100).map(|k| [-0.5 + p0 * k as f64, 0.0]).collect();
        let normals = vec![[0.0, 1.0]; walls.len()];
        let domain = Domain::bounded([-0.6, -0.1], [0.6, 0.3]);
        let wall = NormalForceWall::new(L::default(), walls, normals, &domain, p0, h, c).unwrap();
        let mut parts = Particles::<2>::default();
        for k in 1..=15 {
            let y = 0.004 * k as f64;
            parts.push(
                Kind::Fluid,
                [0.0123 + 0.001 * k as f64, y],
                [0.1, -0.3],
                1000.0,
                0.1,
            );
        }
        let mut accel = vec![[0.0; 2]; parts.len()];
        wall.add_forces(&parts, &mut accel);
        let (mut worst, mut beyond_p0) = (0.0f64, 0.0f64);
        for (i, a) in accel.iter().enumerate() {
            let (xi, vi) = (parts.position[i], parts.velocity[i]);
            let mut want = [0.0; 2];
            for w in 0..wall.walls.len() {
                let f = wall.accel_from(w, xi, vi);
                want[0] += f[0];
                want[1] += f[1];
            }
            let scale = want[1].abs().max(1e-300);
            worst = worst.max((a[0] - want[0]).abs().max((a[1] - want[1]).abs()) / scale);
            if xi[1] > 1.5 * p0 {
                beyond_p0 = beyond_p0.max(want[1].abs());
            }
        }
        println!(
            "{}: max relative difference from the brute-force sum {worst:e}; largest force beyond 1.5 p0 {beyond_p0:e} m/s²",
            L::NAME
        );
        assert!(beyond_p0 > 0.0, "{}: no force beyond 1.5 p0", L::NAME);
        assert!(worst <= 1e-12, "{}: {worst}", L::NAME);
    }

    #[test]
    fn every_normal_law_acts_from_every_wall_point_in_its_reach() {
        forces_are_the_law_over_every_wall_point::<Monaghan2005>();
        forces_are_the_law_over_every_wall_point::<Monaghan2005Printed>();
        forces_are_the_law_over_every_wall_point::<MonaghanKos>();
        // Not (5.1–5.2) as printed: it has no range (no q < 1), so it acts from every wall
        // point; it is evaluated within the published law's reach (`MonaghanKosPrinted::reach`).
    }

    /// `accel_from` reads the law at the normal distance y = d·n and the tangential distance
    /// x = d·τ, τ = (n_y, −n_x), on a tilted wall (n = (0.6, 0.8)): a particle placed at
    /// y n + x τ from the wall point gets `magnitude(y, x, v·n)` along n, with y, x and v·n by
    /// hand. On the box's faces a wrong tangential formula can give ±x (the laws are even in x),
    /// so the tilt is what tests it. (Shard 8/10 of src/boundary missed x = d_x n_y − d_y n_x →
    /// d_x n_y + d_y n_x.)
    #[test]
    fn accel_from_reads_the_law_at_the_normal_and_tangential_distances() {
        let (p0, h, c) = (0.01, 0.026, 20.0);
        let n = [0.6, 0.8];
        let tau = [0.8, -0.6];
        let w0 = [0.3, -0.2];
        let domain = Domain::bounded([-0.6, -0.6], [0.6, 0.6]);
        let wall =
            NormalForceWall::new(MonaghanKos::default(), vec![w0], vec![n], &domain, p0, h, c)
                .unwrap();
        let (y, x) = (0.006, 0.004);
        let xi = [w0[0] + y * n[0] + x * tau[0], w0[1] + y * n[1] + x * tau[1]];
        let vi = [0.5, -1.0];
        let vn = 0.5 * 0.6 - 0.8;
        let a = wall.accel_from(0, xi, vi);
        let m = wall.magnitude(y, x, vn);
        println!("a = {a:?}, law at (y, x, v·n) = ({y}, {x}, {vn}): {m}");
        assert!(m > 0.0, "inside the law's reach");
        for k in 0..2 {
            assert!((a[k] - m * n[k]).abs() <= 1e-12 * m, "{a:?} against {m} n");
        }
    }

    /// Each law's reach is where its force ends: positive just inside (y = reach (1 − 10⁻⁶),
    /// on the wall point's normal, at rest) and zero just beyond (y = reach (1 + 10⁻⁹)). The
    /// search radius comes from the reach, so a reach too short loses force (the brute-force
    /// test above) and one too long only searches more: this bounds it from above. (Shard 8/10
    /// of src/boundary missed Monaghan 2005's printed reach 2h → 1.0.)
    #[test]
    fn each_laws_reach_is_where_its_force_ends() {
        fn tight<L: NormalLaw + Default>() {
            let s = Scales {
                p0: 0.01,
                h: 0.026,
                c: 20.0,
                beta: 1.0,
            };
            let r = L::reach(&s);
            let (inside, beyond) = (
                L::default().magnitude(&s, r * (1.0 - 1e-6), 0.0, 0.0),
                L::default().magnitude(&s, r * (1.0 + 1e-9), 0.0, 0.0),
            );
            println!(
                "{}: reach {r}, just inside {inside:e}, just beyond {beyond:e}",
                L::NAME
            );
            assert!(inside > 0.0, "{}: {inside}", L::NAME);
            assert_eq!(beyond, 0.0, "{}", L::NAME);
            // On the wall line itself (y = 0) the published laws are singular (∝ 1/y, 1/√q): a
            // particle there takes no force, as at d = 0 on the catenary; the put-back handles
            // it. (The boundary sample at shard 3/7 missed q > 0 → q ≥ 0 in Monaghan 2005.)
            let at = L::default().magnitude(&s, 0.0, 0.0, -0.5);
            assert_eq!(at, 0.0, "{} at y = 0", L::NAME);
        }
        tight::<Monaghan2005>();
        tight::<Monaghan2005Printed>();
        tight::<MonaghanKos>();
    }

    /// Monaghan 2005's law as the dissertation prints it: 0.01 c |∂W/∂r| (1 − |x|/p0) with the
    /// 2D cubic spline, by hand at q = y/h = 0.5 and 1.5, where ∂W/∂r = −(10/7π h³)·0.9375 and
    /// −(10/7π h³)·0.1875 (W = (10/7πh²)(1 − 1.5q² + 0.75q³), resp. 0.25(2 − q)³). (The boundary
    /// sample at shard 3/7 missed 0.01 c → 0.01/c: the printed law's tests only asked for a
    /// force and its reach.)
    #[test]
    fn the_printed_monaghan_2005_law_by_hand() {
        use crate::boundary::monaghan_2005::Monaghan2005Printed;
        let s = Scales {
            p0: 0.01,
            h: 0.026,
            c: 20.0,
            beta: 1.0,
        };
        let sigma = 10.0 / (7.0 * std::f64::consts::PI * s.h.powi(3));
        let x = 0.25 * s.p0;
        for (q, f) in [(0.5, 0.9375), (1.5, 0.1875)] {
            let got = Monaghan2005Printed::default().magnitude(&s, q * s.h, x, -0.3);
            let want = 0.01 * s.c * sigma * f * (1.0 - 0.25);
            println!("q = {q}: {got:.9e} by hand {want:.9e}");
            assert!((got - want).abs() <= 1e-12 * want, "{got} ≠ {want}");
        }
    }

    /// The printed Monaghan–Kos law shares the published one's R(y) = A(1 − q)/√q and
    /// P(x) = ½(1 + cos πx/p0) and differs in A only (SPEC §5): for an approaching particle
    /// within the published range, printed/published = (0.01c + βc v·n)/(0.01c² + βc|v·n|)
    /// at every y and x. (The boundary sample at shard 3/7 missed q = y/(2p0) → y·2p0 in the
    /// printed law: its tests only asked for a force, not for its shape.)
    #[test]
    fn the_printed_monaghan_kos_law_differs_from_the_published_in_a_only() {
        use crate::boundary::monaghan_kos::{MonaghanKos, MonaghanKosPrinted};
        let s = Scales {
            p0: 0.01,
            h: 0.026,
            c: 20.0,
            beta: 1.0,
        };
        let vn = -0.5;
        let want = (0.01 * s.c + s.beta * s.c * vn) / (0.01 * s.c * s.c + s.beta * s.c * vn.abs());
        let mut worst: f64 = 0.0;
        for y in [0.1, 0.5, 1.0, 1.7].map(|f| f * s.p0) {
            for x in [0.0, 0.3 * s.p0, -0.8 * s.p0] {
                let (pr, pu) = (
                    MonaghanKosPrinted::default().magnitude(&s, y, x, vn),
                    MonaghanKos::default().magnitude(&s, y, x, vn),
                );
                assert!(pu > 0.0, "published at y {y}, x {x}: {pu}");
                worst = worst.max((pr / pu - want).abs() / want.abs());
            }
        }
        println!("printed/published: want {want:.6}, worst relative deviation {worst:.1e}");
        assert!(worst < 1e-12, "{worst:e}");
    }

    /// Monaghan & Kos' law as printed (5.1–5.2) has no range: past y = 2p0 its factor 1 − q
    /// turns it into an attraction that never ends. The wall evaluates it within the published
    /// law's reach only (wall points within √((2p0)² + p0²) of the particle), so that it differs
    /// from the published law only in what was misprinted: a particle approaching a straight
    /// wall at y = 1.5 p0 feels it, one at 2.5 p0 feels nothing although the printed formula
    /// is not zero there. (Shard 8/10 of src/boundary missed the printed reach 2p0 → −1: the
    /// search radius is √(reach² + p0²), so a negative reach widens it.)
    #[test]
    fn the_printed_monaghan_kos_law_acts_within_the_published_reach() {
        use crate::boundary::monaghan_kos::MonaghanKosPrinted;
        let (p0, h, c) = (0.01, 0.026, 20.0);
        let walls: Vec<[f64; 2]> = (0..=100).map(|k| [-0.5 + p0 * k as f64, 0.0]).collect();
        let normals = vec![[0.0, 1.0]; walls.len()];
        let domain = Domain::bounded([-0.6, -0.1], [0.6, 0.3]);
        let wall = NormalForceWall::new(
            MonaghanKosPrinted::default(),
            walls,
            normals,
            &domain,
            p0,
            h,
            c,
        )
        .unwrap();
        let mut parts = Particles::<2>::default();
        for y in [1.5 * p0, 2.5 * p0] {
            parts.push(Kind::Fluid, [0.0, y], [0.0, -0.5], 1000.0, 0.1);
        }
        let mut accel = vec![[0.0; 2]; 2];
        wall.add_forces(&parts, &mut accel);
        let printed = wall.magnitude(2.5 * p0, 0.0, -0.5);
        println!(
            "a at 1.5 p0: {:?}, at 2.5 p0: {:?}; the printed formula at 2.5 p0: {printed:e}",
            accel[0], accel[1]
        );
        assert!(accel[0][1] != 0.0, "acted on within the reach");
        assert!(printed != 0.0, "the printed formula does not end at 2 p0");
        assert_eq!(accel[1], [0.0, 0.0], "nothing beyond the published reach");
    }
}
