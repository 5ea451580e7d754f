//! Mirror-image walls: ghost particles (dissertation 5.1.2; Libersky & Petschek 1991, Libersky
//! et al. 1993) and Ferrari's local point symmetry (5.1.3; Ferrari, Dumbser, Toro & Armanini
//! 2009, Comput. Fluids 38:1203).
//!
//! Neither model places particles in the particle set or applies a force: after the fluid's pair
//! loops, each fluid particle i within the kernel support of a wall adds the contributions of
//! *images* of its fluid neighbours behind the wall to its density sum, continuity rate and
//! momentum equation (symmetric pressure form, artificial and laminar viscosity when the scene
//! has them). An image carries the mass, density and pressure of its source particle.
//!
//! - `ghost` (5.1.2): the image of neighbour j is its reflection across the wall face,
//!   x_g = x_j − 2((x_j − x_w)·n)n — one global mirror, the same for every i. Near a corner of the
//!   box the point reflection through the corner is added, so that the region behind the walls
//!   is covered exactly once. Velocity: the dissertation's rule (5.5), u_g = −(d_g/d_f) u_f, with
//!   d_g = d_f for a mirror image, i.e. u_g = −u_f (no-slip, the default); the free-slip variant
//!   reverses the normal component only. Straight (box) walls only: the reflection of a curved
//!   wall is not one map.
//! - `ferrari` (5.1.3): a *local* mirror: for each fluid particle i, its neighbours are reflected
//!   across the tangent line of the wall at the wall point nearest to i, and every image carries
//!   the neighbour's mass, density and pressure but the velocity −u_i of the fluid particle
//!   itself. The dissertation: "the wall's contribution depends on the position and velocity of
//!   the fluid particle, not on its neighbours"; the continuity term is then 2m_j u_i·∇W, a
//!   flux through the wall that only the normal velocity of i feeds, and the viscous terms see
//!   the wall at rest. The mirror is per particle, so the model works on curved walls (the
//!   catenary; images that fall inside the well are dropped); the image contributions are not
//!   pairwise antisymmetric, and momentum is exchanged with the wall, as it must be. On the box
//!   the mirror lines are the faces, with the corner point reflection where two faces are
//!   within the support. Our reading, stated: the dissertation's "point-to-point symmetric"
//!   mirroring through the wall point was tried first — with the neighbours' pressures it
//!   reverses the tangential hydrostatic gradient along a vertical wall (the tank's side
//!   columns went through the floor within 0.45 s), with P_i the wall half of that gradient is
//!   lost (the tank circulated at 0.2 m/s), with the linear extension 2P_i − P_j the corner
//!   region has no consistent point (particles crossed at 0.11 s); the tangent-line mirror
//!   keeps the hydrostatic state (E_kin 2e-6 J after 0.5 s, as the ghosts).
//!
//! Only neighbours in i's list are mirrored: for a straight wall every source whose image lies
//! within the support of i is itself within the support (|x_i − x_j| ≤ |x_i − x'|), so nothing
//! is lost; on the catenary the same holds to first order in the curvature.

use super::Boundary;
use crate::geometry::catenary::Catenary;
use crate::kernel::{Kernel, RadialKernel};
use crate::neighbours::{CellGrid, Domain, NeighbourList};
use crate::pairs::{terms, Pair};
use crate::particles::Particles;
use crate::physics::rates::Rates;
use crate::physics::{PairParams, Symmetric, Tait};
use rayon::prelude::*;

/// How images are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// Reflection across the wall (5.1.2); `free_slip` reverses only the normal velocity.
    Ghost { free_slip: bool },
    /// Point symmetry through the wall point nearest to each fluid particle (5.1.3).
    Ferrari,
}

/// The wall shapes the images are made for.
pub enum Shape {
    /// The faces of the tank.
    Box { lo: [f64; 2], hi: [f64; 2] },
    /// The catenary well, sampled at spacing Δ for the nearest-point search.
    Curve {
        curve: Catenary,
        points: Vec<[f64; 2]>,
        tangents: Vec<[f64; 2]>,
        grid: Box<CellGrid<2>>,
    },
}

impl Shape {
    pub fn curve(
        curve: Catenary,
        spacing: f64,
        domain: &Domain<2>,
        radius: f64,
    ) -> crate::Result<Self> {
        let xs = curve.sample(spacing, crate::geometry::catenary::Sampling::ArcLength);
        let points = curve.points(&xs);
        let tangents = xs.iter().map(|&x| curve.frame(x).0).collect();
        let grid = CellGrid::build(domain, radius, &points)?;
        Ok(Shape::Curve {
            curve,
            points,
            tangents,
            grid: Box::new(grid),
        })
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Image {
    pub j: usize,
    pub x: [f64; 2],
    /// The reflected velocity (normal component reversed): the continuity equation's.
    pub v: [f64; 2],
    /// The velocity the viscous terms see: (5.5) no-slip or the reflected one.
    pub vw: [f64; 2],
}

/// The image maker: a rule, a wall shape and the support radius.
pub struct Mirror {
    pub rule: Rule,
    pub shape: Shape,
    pub radius: f64,
}

/// A mirror wall for kernel `K`, with the viscous terms `AV`, `LV` compiled in or out.
pub struct MirrorWall<K, const AV: bool, const LV: bool> {
    pub mirror: Mirror,
    pub prm: PairParams,
    kernel: K,
}

impl<K: RadialKernel, const AV: bool, const LV: bool> MirrorWall<K, AV, LV> {
    pub fn new(rule: Rule, shape: Shape, prm: PairParams) -> Self {
        let kernel = K::default();
        let radius = Kernel::<2>::support_radius(&kernel, prm.h);
        MirrorWall {
            mirror: Mirror {
                rule,
                shape,
                radius,
            },
            prm,
            kernel,
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn images(
        &self,
        i: usize,
        pos: &[[f64; 2]],
        vel: &[[f64; 2]],
        nl: &NeighbourList,
        n_fluid: usize,
        out: &mut Vec<Image>,
        tmp: &mut Vec<u32>,
    ) {
        self.mirror.images(i, pos, vel, nl, n_fluid, out, tmp)
    }
}

impl Mirror {
    /// The images behind the wall of the fluid neighbours of `i` that fall within its support.
    #[allow(clippy::too_many_arguments)]
    pub fn images(
        &self,
        i: usize,
        pos: &[[f64; 2]],
        vel: &[[f64; 2]],
        nl: &NeighbourList,
        n_fluid: usize,
        out: &mut Vec<Image>,
        tmp: &mut Vec<u32>,
    ) {
        out.clear();
        let xi = pos[i];
        let r2max = self.radius * self.radius;
        let mut push = |j: usize, x: [f64; 2], v: [f64; 2], vw: [f64; 2]| {
            let d = [xi[0] - x[0], xi[1] - x[1]];
            if d[0] * d[0] + d[1] * d[1] < r2max {
                out.push(Image { j, x, v, vw });
            }
        };
        let no_slip = !matches!(self.rule, Rule::Ghost { free_slip: true });
        match &self.shape {
            Shape::Box { lo, hi } => {
                // Faces: 0 x = lo₀, 1 x = hi₀, 2 y = lo₁, 3 y = hi₁.
                let wall = [lo[0], hi[0], lo[1], hi[1]];
                let dist = [xi[0] - lo[0], hi[0] - xi[0], xi[1] - lo[1], hi[1] - xi[1]];
                let near = dist.map(|d| d < self.radius);
                if !near.iter().any(|&b| b) {
                    return;
                }
                let ferrari = self.rule == Rule::Ferrari;
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j >= n_fluid {
                        continue;
                    }
                    let (xj, vj) = (pos[j], vel[j]);
                    for f in 0..4 {
                        if !near[f] {
                            continue;
                        }
                        let (a, b) = (f / 2, 1 - f / 2);
                        let mut x = [0.0; 2];
                        x[a] = 2.0 * wall[f] - xj[a];
                        x[b] = xj[b];
                        // Keep the slab behind face f alone; the corners are done below.
                        if x[b] < lo[b] || x[b] > hi[b] {
                            continue;
                        }
                        // Ghost: the source's velocity; Ferrari: the fluid particle's own.
                        let u = if ferrari { vel[i] } else { vj };
                        let mut v = u;
                        v[a] = -v[a];
                        let vw = if no_slip { [-u[0], -u[1]] } else { v };
                        push(j, x, v, vw);
                    }
                    for fa in 0..2 {
                        for fb in 2..4 {
                            if near[fa] && near[fb] {
                                let x = [2.0 * wall[fa] - xj[0], 2.0 * wall[fb] - xj[1]];
                                let u = if ferrari { vel[i] } else { vj };
                                push(j, x, [-u[0], -u[1]], [-u[0], -u[1]]);
                            }
                        }
                    }
                }
            }
            Shape::Curve {
                curve,
                points,
                tangents,
                grid,
            } => {
                tmp.clear();
                grid.neighbours_of_point(&xi, points, tmp);
                let Some(&k) = tmp.iter().min_by(|&&a, &&b| {
                    let da = (xi[0] - points[a as usize][0]).hypot(xi[1] - points[a as usize][1]);
                    let db = (xi[0] - points[b as usize][0]).hypot(xi[1] - points[b as usize][1]);
                    da.total_cmp(&db).then(a.cmp(&b))
                }) else {
                    return;
                };
                // The tangent line at the wall sample nearest to i: the local mirror.
                let (p, t) = (points[k as usize], tangents[k as usize]);
                let nrm = [-t[1], t[0]];
                let u = vel[i];
                let un = u[0] * nrm[0] + u[1] * nrm[1];
                let v = [u[0] - 2.0 * un * nrm[0], u[1] - 2.0 * un * nrm[1]];
                let vw = [-u[0], -u[1]];
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j >= n_fluid {
                        continue;
                    }
                    let xj = pos[j];
                    let s = (xj[0] - p[0]) * nrm[0] + (xj[1] - p[1]) * nrm[1];
                    let x = [xj[0] - 2.0 * s * nrm[0], xj[1] - 2.0 * s * nrm[1]];
                    if curve.inside(x, f64::INFINITY) {
                        continue;
                    }
                    push(j, x, v, vw);
                }
            }
        }
    }
}

impl Image {
    /// The pair (i, image) as the pair terms see it, with its kernel gradient.
    #[inline(always)]
    pub fn pair<K: Kernel<2>>(&self, kernel: &K, h: f64, x_i: &[f64; 2]) -> Pair<2> {
        Pair::new(kernel, h, self.j, [x_i[0] - self.x[0], x_i[1] - self.x[1]])
    }

    /// The pair with its kernel value and gradient.
    #[inline(always)]
    pub fn full_pair<K: Kernel<2>>(&self, kernel: &K, h: f64, x_i: &[f64; 2]) -> Pair<2> {
        Pair::full(kernel, h, self.j, [x_i[0] - self.x[0], x_i[1] - self.x[1]])
    }
}

impl<K: RadialKernel, const AV: bool, const LV: bool> Boundary for MirrorWall<K, AV, LV> {
    fn name(&self) -> &'static str {
        match self.mirror.rule {
            Rule::Ghost { .. } => "ghost",
            Rule::Ferrari => "ferrari",
        }
    }

    /// Mirror images give no repulsion at contact (∇W(0) = 0 for the image of the particle
    /// itself), so a particle that reaches the wall is reflected back (as the geometric model
    /// does) and counted as a penetration: the safeguard keeps the run going, the count shows
    /// how often the images alone did not hold the fluid.
    fn post_drift(&self, parts: &mut Particles<2>, crossed: &mut [bool]) {
        let (lo, hi, cat) = match &self.mirror.shape {
            Shape::Box { lo, hi } => (*lo, *hi, None),
            Shape::Curve { curve, .. } => ([f64::NEG_INFINITY; 2], [f64::INFINITY; 2], Some(curve)),
        };
        super::geometric::put_back_crossed(parts, crossed, lo, hi, cat);
    }

    fn add_density(&self, parts: &Particles<2>, nl: &NeighbourList, rho: &mut [f64]) {
        let n = parts.n_fluid;
        let (pos, vel, mass) = (&parts.position, &parts.velocity, &parts.mass);
        rho[..n].par_iter_mut().enumerate().for_each_init(
            || (Vec::new(), Vec::new()),
            |(img, tmp), (i, r)| {
                self.images(i, pos, vel, nl, n, img, tmp);
                for im in img.iter() {
                    let x = [pos[i][0] - im.x[0], pos[i][1] - im.x[1]];
                    let p = Pair::value(&self.kernel, self.prm.h, im.j, x);
                    *r += terms::summation(mass[im.j], &p);
                }
            },
        );
    }

    fn add_continuity(
        &self,
        pos: &[[f64; 2]],
        parts: &Particles<2>,
        nl: &NeighbourList,
        drho: &mut [f64],
    ) {
        let n = parts.n_fluid;
        let (vel, mass) = (&parts.velocity, &parts.mass);
        drho[..n].par_iter_mut().enumerate().for_each_init(
            || (Vec::new(), Vec::new()),
            |(img, tmp), (i, d)| {
                self.images(i, pos, vel, nl, n, img, tmp);
                for im in img.iter() {
                    let p = im.pair(&self.kernel, self.prm.h, &pos[i]);
                    let v = [vel[i][0] - im.v[0], vel[i][1] - im.v[1]];
                    *d += terms::continuity(mass[im.j], &v, &p);
                }
            },
        );
    }

    fn add_rates(
        &self,
        parts: &Particles<2>,
        nl: &NeighbourList,
        eos: &Tait,
        rates: &mut Rates<2>,
    ) {
        let n = parts.n_fluid;
        let (pos, vel, mass) = (&parts.position, &parts.velocity, &parts.mass);
        let (rho, prs) = (&parts.density, &parts.pressure);
        let prm = &self.prm;
        rates.accel[..n]
            .par_iter_mut()
            .zip(rates.visc[..n].par_iter_mut())
            .enumerate()
            .for_each_init(
                || (Vec::new(), Vec::new()),
                |(img, tmp), (i, (acc, visc))| {
                    self.images(i, pos, vel, nl, n, img, tmp);
                    let (rhoi, pi) = (rho[i], prs[i]);
                    let ci = if AV { eos.sound_speed(rhoi) } else { 0.0 };
                    for im in img.iter() {
                        let j = im.j;
                        let (rhoj, pj) = (rho[j], prs[j]);
                        let p = im.pair(&self.kernel, prm.h, &pos[i]);
                        let mj = mass[j];
                        let vij = [vel[i][0] - im.vw[0], vel[i][1] - im.vw[1]];
                        let mut dv = terms::pressure_acceleration::<Symmetric, 2>(
                            mj, pi, rhoi, pj, rhoj, &p,
                        );
                        let mut dvis = [0.0; 2];
                        if AV {
                            let cbar = 0.5 * (ci + eos.sound_speed(rhoj));
                            let rhobar = 0.5 * (rhoi + rhoj);
                            let a = terms::artificial_viscosity(
                                &prm.av, prm.h, prm.eta2, mj, &vij, cbar, rhobar, &p,
                            );
                            dvis[0] += a[0];
                            dvis[1] += a[1];
                        }
                        if LV {
                            let l = terms::laminar_viscosity(
                                prm.nu,
                                prm.eta2,
                                mj,
                                rhoi,
                                rhoj,
                                &vij,
                                &p.x_ij,
                                &p.grad_w_ij,
                                p.r2,
                            );
                            dvis[0] += l[0];
                            dvis[1] += l[1];
                        }
                        dv[0] += dvis[0];
                        dv[1] += dvis[1];
                        acc[0] += dv[0];
                        acc[1] += dv[1];
                        visc[0] += dvis[0];
                        visc[1] += dvis[1];
                    }
                },
            );
    }
}

/// A mirror wall for the scene's kernel and viscous terms.
/// The mirror walls of a scene with the image rule `rule`: the tank's faces, or the catenary
/// sampled at its `spacing` (default dx/2).
pub fn walls(ctx: &super::WallContext<'_>, rule: Rule) -> crate::Result<super::Walls> {
    let domain = ctx.grown(2.0 * ctx.support);
    let shape = match ctx.catenary {
        None => Shape::Box {
            lo: ctx.lo,
            hi: ctx.hi,
        },
        Some(spec) => Shape::curve(
            spec.curve(),
            spec.spacing.unwrap_or(0.5 * ctx.dx),
            &domain,
            ctx.support,
        )?,
    };
    let boundary = build(
        ctx.kernel,
        ctx.artificial_viscosity,
        ctx.laminar_viscosity,
        rule,
        shape,
        ctx.pair,
    );
    Ok(super::Walls {
        boundary,
        domain,
        warnings: Vec::new(),
    })
}

pub fn build(
    kernel: crate::kernel::KernelName,
    av: bool,
    lv: bool,
    rule: Rule,
    shape: Shape,
    prm: PairParams,
) -> Box<dyn Boundary> {
    fn pick<K: RadialKernel>(
        _k: K,
        av: bool,
        lv: bool,
        rule: Rule,
        shape: Shape,
        prm: PairParams,
    ) -> Box<dyn Boundary> {
        match (av, lv) {
            (false, false) => Box::new(MirrorWall::<K, false, false>::new(rule, shape, prm)),
            (false, true) => Box::new(MirrorWall::<K, false, true>::new(rule, shape, prm)),
            (true, false) => Box::new(MirrorWall::<K, true, false>::new(rule, shape, prm)),
            (true, true) => Box::new(MirrorWall::<K, true, true>::new(rule, shape, prm)),
        }
    }
    crate::with_kernel!(kernel, k => pick(k, av, lv, rule, shape, prm))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbours::find_neighbours;
    use crate::particles::Kind;

    /// The fluid's own momentum rates (symmetric form, no artificial viscosity, laminar
    /// viscosity if `LV`), before a wall adds its images.
    fn momentum<const LV: bool>(
        k: &CubicSpline,
        parts: &Particles<2>,
        nl: &NeighbourList,
        domain: &Domain<2>,
        eos: &Tait,
        prm: &PairParams,
        rates: &mut Rates<2>,
    ) {
        crate::physics::rates::pair_rates::<_, Symmetric, _, false, LV, false, false, 2>(
            k,
            parts,
            nl,
            domain,
            eos,
            prm,
            crate::physics::NoDiffusion,
            rates,
        );
    }

    /// An n × n cell-centred lattice of spacing dx from `origin`, unit density, volume dx²,
    /// velocity `u(x)`.
    fn lattice(
        n: usize,
        dx: f64,
        origin: [f64; 2],
        u: impl Fn(&[f64; 2]) -> [f64; 2],
    ) -> Particles<2> {
        let mut parts = Particles::<2>::default();
        for j in 0..n {
            for i in 0..n {
                let x = [
                    origin[0] + (i as f64 + 0.5) * dx,
                    origin[1] + (j as f64 + 0.5) * dx,
                ];
                parts.push(Kind::Fluid, x, u(&x), 1.0, dx * dx);
            }
        }
        parts
    }

    /// The images of particle i are exactly the reflections of the fluid particles across the
    /// box's faces and corners that fall within the support radius of i (the contract of
    /// `Mirror::images`), by brute force over every particle, face and corner: the same set,
    /// each once, for every particle of a lattice in a box. (The sample of src/boundary at
    /// shard 3/7 missed r² = x² + y² → x² − y² in the radius test: the extra images lie beyond
    /// the support, where W and ∇W are 0, so no sum saw them.)
    #[test]
    fn the_box_images_are_the_reflections_within_the_support() {
        let dx = 0.1;
        let h = 1.3 * dx;
        let (lo, hi) = ([0.0, 0.0], [1.0, 0.8]);
        let parts = lattice(8, dx, [0.1, 0.0], |_| [0.0; 2]);
        let pos = &parts.position;
        let vel = &parts.velocity;
        let domain = Domain::bounded([-1.0, -1.0], [2.0, 2.0]);
        let radius = Kernel::<2>::support_radius(&CubicSpline, h);
        let nl = find_neighbours(&domain, radius, pos).unwrap();
        let mirror = Mirror {
            rule: Rule::Ghost { free_slip: false },
            shape: Shape::Box { lo, hi },
            radius,
        };
        let reflect = |x: [f64; 2], faces: [Option<f64>; 2]| {
            [0, 1].map(|a| faces[a].map_or(x[a], |w| 2.0 * w - x[a]))
        };
        let mut total = 0;
        let (mut out, mut tmp) = (Vec::new(), Vec::new());
        for i in 0..parts.len() {
            mirror.images(i, pos, vel, &nl, parts.len(), &mut out, &mut tmp);
            let mut got: Vec<(usize, [f64; 2])> = out.iter().map(|im| (im.j, im.x)).collect();
            let mut want = Vec::new();
            for (j, &xj) in pos.iter().enumerate() {
                let mut cands = Vec::new();
                for w in [lo[0], hi[0]] {
                    cands.push(reflect(xj, [Some(w), None]));
                }
                for w in [lo[1], hi[1]] {
                    cands.push(reflect(xj, [None, Some(w)]));
                }
                for wx in [lo[0], hi[0]] {
                    for wy in [lo[1], hi[1]] {
                        cands.push(reflect(xj, [Some(wx), Some(wy)]));
                    }
                }
                for x in cands {
                    if (pos[i][0] - x[0]).hypot(pos[i][1] - x[1]) < radius {
                        want.push((j, x));
                    }
                }
            }
            let key = |a: &(usize, [f64; 2]), b: &(usize, [f64; 2])| {
                a.0.cmp(&b.0)
                    .then(a.1[0].total_cmp(&b.1[0]))
                    .then(a.1[1].total_cmp(&b.1[1]))
            };
            got.sort_by(key);
            want.sort_by(key);
            assert_eq!(got, want, "particle {i} at {:?}", pos[i]);
            total += got.len();
        }
        println!(
            "{} particles: {total} images, each a reflection within the radius",
            parts.len()
        );
        assert!(total > 100);
    }

    /// A half-filled lattice beside a ghost wall sums to the density of a full lattice: the
    /// images restore the kernel support exactly (same lattice behind the wall).
    #[test]
    fn ghost_images_restore_the_full_lattice_density() {
        let dx = 0.1;
        let h = 1.3 * dx;
        // A box off the origin, so that a face's distance x − lo and hi − x are not x ± 0.
        let lo = [0.25, -0.5];
        let hi = [2.25, 1.5];
        let parts = lattice(20, dx, lo, |_| [0.0; 2]);
        let domain = Domain::bounded([-1.0, -1.5], [3.5, 2.5]);
        let k = CubicSpline;
        let nl =
            find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &parts.position).unwrap();
        let prm = av_params(h, 0.0);
        for rule in [Rule::Ghost { free_slip: false }, Rule::Ferrari] {
            let w = MirrorWall::<CubicSpline, false, false>::new(rule, Shape::Box { lo, hi }, prm);
            let mut rho = vec![0.0; parts.len()];
            crate::physics::rates::summation_density(&k, &parts, &nl, &domain, h, &mut rho);
            w.add_density(&parts, &nl, &mut rho);
            // The infinite-lattice value at this h/dx.
            let mut full = 0.0;
            for a in -5i32..=5 {
                for b in -5i32..=5 {
                    let x = [a as f64 * dx, b as f64 * dx];
                    full +=
                        dx * dx * Kernel::<2>::value(&k, &x, crate::pairs::dot(&x, &x).sqrt(), h);
                }
            }
            let worst = rho.iter().map(|r| (r - full).abs()).fold(0.0, f64::max);
            // Ghost and Ferrari images of a lattice aligned with a straight wall are lattice
            // points: the sums agree to round-off, corners included.
            assert!(worst < 1e-12, "{rule:?}: worst density error {worst:e}");
        }
    }

    /// Ghost images of a uniform-pressure lattice complete it: every fluid particle's pressure
    /// acceleration (the fluid pairs from `pair_rates` plus the images from `add_rates`) cancels
    /// to round-off, as on the infinite lattice; without the images the wall rows are pushed.
    #[test]
    fn ghost_images_cancel_a_uniform_pressure() {
        let dx = 0.1;
        let h = 1.3 * dx;
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        let mut parts = lattice(20, dx, [0.0, 0.0], |_| [0.0; 2]);
        parts.pressure.iter_mut().for_each(|p| *p = 1.0);
        let domain = Domain::bounded([-1.0, -1.0], [3.0, 3.0]);
        let k = CubicSpline;
        let nl =
            find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &parts.position).unwrap();
        let prm = av_params(h, 0.0);
        let eos = Tait::new(1.0, 10.0, 7.0);
        let mut rates = Rates::<2>::default();
        rates.resize(parts.len());
        momentum::<false>(&k, &parts, &nl, &domain, &eos, &prm, &mut rates);
        let bare = rates
            .accel
            .iter()
            .map(|a| a[0].hypot(a[1]))
            .fold(0.0, f64::max);
        let w = MirrorWall::<CubicSpline, false, false>::new(
            Rule::Ghost { free_slip: false },
            Shape::Box { lo, hi },
            prm,
        );
        w.add_rates(&parts, &nl, &eos, &mut rates);
        let worst = rates
            .accel
            .iter()
            .map(|a| a[0].hypot(a[1]))
            .fold(0.0, f64::max);
        assert!(
            bare > 1.0,
            "the bare lattice is pushed at its walls: {bare:e}"
        );
        assert!(
            worst < 1e-12 * bare,
            "with images: {worst:e} (bare {bare:e})"
        );
    }

    /// No-slip ghost images continue a linear shear u = (γy, 0) across the wall y = 0 (the
    /// image at −y carries −γy = γ(−y)), so a particle near the wall sees the infinite lattice
    /// of that shear, on which the Morris laminar term Σ m_j (ν_i+ν_j)/(ρ_iρ_j) x_ij·∇W_ij
    /// /(r²+η²) v_ij vanishes by symmetry (x·∇W is even in x_ij, v_ij = γ y_ij e_x is odd): the
    /// fluid pairs plus the images' laminar term cancel to round-off; without the images the
    /// rows at the wall are dragged (the truncated sum).
    #[test]
    fn ghost_images_continue_a_linear_shear_in_the_laminar_term() {
        let dx = 0.1;
        let h = 1.3 * dx;
        let gamma = 3.0;
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        // Along the floor, u = (γy, 0), and, turned by 90°, along the left wall, u = (0, γx):
        // so both components of the images' laminar term are at work. (The boundary sample at
        // shard 3/7 missed `dvis_y += l_y` → `*=`: the floor's shear has no y component.)
        for wall in [1usize, 0] {
            let along = 1 - wall;
            let parts = lattice(20, dx, [0.0, 0.0], |x| {
                let mut u = [0.0; 2];
                u[along] = gamma * x[wall];
                u
            });
            let domain = Domain::bounded([-1.0, -1.0], [3.0, 3.0]);
            let k = CubicSpline;
            let radius = Kernel::<2>::support_radius(&k, h);
            let nl = find_neighbours(&domain, radius, &parts.position).unwrap();
            let prm = PairParams {
                nu: 0.1,
                ..av_params(h, 0.0)
            };
            let eos = Tait::new(1.0, 10.0, 7.0);
            let mut rates = Rates::<2>::default();
            rates.resize(parts.len());
            momentum::<true>(&k, &parts, &nl, &domain, &eos, &prm, &mut rates);
            // The particles within the support of that wall only (away from the walls across,
            // and beyond the reach of the wall opposite).
            let near: Vec<usize> = (0..parts.len())
                .filter(|&i| {
                    let x = parts.position[i];
                    x[wall] < radius && x[along] > radius && x[along] < hi[along] - radius
                })
                .collect();
            let worst = |a: &[[f64; 2]]| {
                near.iter()
                    .map(|&i| a[i][0].hypot(a[i][1]))
                    .fold(0.0, f64::max)
            };
            let bare = worst(&rates.accel);
            let w = MirrorWall::<CubicSpline, false, true>::new(
                Rule::Ghost { free_slip: false },
                Shape::Box { lo, hi },
                prm,
            );
            w.add_rates(&parts, &nl, &eos, &mut rates);
            let with_images = worst(&rates.accel);
            let visc = worst(&rates.visc);
            assert!(near.len() >= 2 * 14, "{} particles tested", near.len());
            eprintln!(
                "laminar shear at wall {wall}: bare {bare:.3e}, with images {with_images:.3e}"
            );
            assert!(
                bare > 1.0,
                "the truncated shear is dragged at the wall: {bare:e}"
            );
            assert!(
                with_images < 1e-12 * bare && visc < 1e-12 * bare,
                "with images: {with_images:e} (viscous part {visc:e}, bare {bare:e})"
            );
        }
    }

    /// The n = 4 well sampled at 0.01 for the nearest-point search, with the support radius
    /// 0.052 and a domain around it.
    fn n4_curve() -> (f64, Domain<2>, Shape) {
        let curve = crate::geometry::catenary::Catenary {
            alpha: 1.0,
            beta: 1.0,
            n: 4,
            height: 1.2818,
        };
        let radius = 0.052;
        let domain = Domain::bounded([-1.5, -0.5], [1.5, 1.5]);
        let shape = Shape::curve(curve, 0.01, &domain, radius).unwrap();
        (radius, domain, shape)
    }

    /// Ferrari images on the catenary carry the particle's velocity reflected across the wall's
    /// tangent: near the bottom of the n = 4 well the tangent is horizontal (f′ ≈ 8x⁷ sinh x⁸),
    /// so u = (u_x, u_y) becomes (u_x, −u_y), and the viscous velocity is −u.
    #[test]
    fn ferrari_images_on_the_curve_reflect_across_the_tangent() {
        let (radius, domain, shape) = n4_curve();
        let mirror = Mirror {
            rule: Rule::Ferrari,
            shape,
            radius,
        };
        let pos = vec![[0.003, 0.01], [0.02, 0.015], [-0.015, 0.03]];
        let u = [0.7, -0.4];
        let vel = vec![u, [0.1, 0.2], [-0.3, 0.0]];
        let nl = find_neighbours(&domain, radius, &pos).unwrap();
        let (mut out, mut tmp) = (Vec::new(), Vec::new());
        mirror.images(0, &pos, &vel, &nl, pos.len(), &mut out, &mut tmp);
        assert!(
            !out.is_empty(),
            "particle 0 sits within the radius of the wall"
        );
        for im in &out {
            assert!(
                (im.v[0] - u[0]).abs() < 1e-12 && (im.v[1] + u[1]).abs() < 1e-12,
                "{im:?}"
            );
            assert_eq!(im.vw, [-u[0], -u[1]]);
            // The image lies below the wall (y < 0 near the bottom).
            assert!(im.x[1] < 0.0, "{im:?}");
        }
    }

    fn av_params(h: f64, alpha: f64) -> PairParams {
        PairParams {
            h,
            eta2: 0.01 * h * h,
            av: crate::physics::ArtificialViscosity {
                alpha,
                beta: 0.0,
                sign: crate::physics::ViscositySign::Dissipative,
            },
            nu: 0.0,
        }
    }

    /// A fluid particle that the images did not hold (it is behind a face after the drift) is
    /// put back: reflected across the face it crossed, its normal velocity reversed, and counted
    /// as crossed; a particle inside is left alone. Both rules, on the box. (Shard 8/10 of
    /// src/boundary missed `post_drift` → `()`: in the cases the images hold every particle.)
    #[test]
    fn a_particle_behind_a_mirror_wall_is_put_back_and_counted() {
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        for rule in [Rule::Ghost { free_slip: false }, Rule::Ferrari] {
            let w = MirrorWall::<CubicSpline, false, false>::new(
                rule,
                Shape::Box { lo, hi },
                av_params(0.13, 0.0),
            );
            let mut parts = Particles::<2>::default();
            parts.push(Kind::Fluid, [-0.01, 0.5], [-1.0, 0.3], 1.0, 0.01);
            parts.push(Kind::Fluid, [1.0, 2.02], [0.2, 0.5], 1.0, 0.01);
            parts.push(Kind::Fluid, [1.0, 1.0], [0.4, -0.7], 1.0, 0.01);
            let mut crossed = vec![false; 3];
            w.post_drift(&mut parts, &mut crossed);
            println!(
                "{rule:?}: {:?}, {:?}, {crossed:?}",
                parts.position, parts.velocity
            );
            let want_x = [[0.01, 0.5], [1.0, 1.98], [1.0, 1.0]];
            let want_v = [[1.0, 0.3], [0.2, -0.5], [0.4, -0.7]];
            for i in 0..3 {
                for a in 0..2 {
                    assert!(
                        (parts.position[i][a] - want_x[i][a]).abs() < 1e-15,
                        "{rule:?}: particle {i} at {:?}",
                        parts.position[i]
                    );
                    assert_eq!(parts.velocity[i][a], want_v[i][a], "{rule:?}: particle {i}");
                }
            }
            assert_eq!(crossed, [true, true, false], "{rule:?}");
        }
    }

    /// The 20 × 20 lattice (dx = 0.1, h = 1.3 dx) filling the box [0, 2]², moving at `u`, and
    /// the accelerations its no-slip ghost images alone give it through Monaghan's artificial
    /// viscosity (α = 1, β = 0) at sound speed `c0`: positions and accelerations.
    fn image_viscosity(u: [f64; 2], c0: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let (dx, h) = (0.1, 0.13);
        let (lo, hi) = ([0.0, 0.0], [2.0, 2.0]);
        let domain = Domain::bounded([-1.0, -1.0], [3.0, 3.0]);
        let w = MirrorWall::<CubicSpline, true, false>::new(
            Rule::Ghost { free_slip: false },
            Shape::Box { lo, hi },
            av_params(h, 1.0),
        );
        let parts = lattice(20, dx, lo, |_| u);
        let radius = Kernel::<2>::support_radius(&CubicSpline, h);
        let nl = find_neighbours(&domain, radius, &parts.position).unwrap();
        let mut rates = Rates::<2>::default();
        rates.resize(parts.len());
        w.add_rates(&parts, &nl, &Tait::new(1.0, c0, 7.0), &mut rates);
        (parts.position, rates.accel)
    }

    /// The images' artificial viscosity is Monaghan's Π_ij = −α c̄_ij μ_ij / ρ̄_ij (β = 0), with
    /// c̄_ij the mean of the two sound speeds: linear in c̄, so doubling c0 (at ρ = ρ0, where
    /// c = c0 for both) doubles the image accelerations to round-off. The lattice falls onto the
    /// floor at 1 m/s (P = 0, so only the viscosity acts); the no-slip images (u_g = −u_f)
    /// approach, and the floor rows are pushed up. With β = 0 it is linear in the approach
    /// speed too (μ_ij ∝ v_ij·x_ij, and v_ij = u_f − u_g = 2u_f): a fall at 2 m/s doubles it.
    /// (Shard 8/10 of src/boundary missed c̄ = 0.5 (c_i + c_j) → 0.5 + (c_i + c_j): the cases
    /// run one c0; shard 9/10 missed v_ij,y = u_y − u_g,y → u_y / u_g,y, which is −1 at any
    /// fall speed.)
    #[test]
    fn ghost_images_viscosity_is_linear_in_the_mean_sound_speed() {
        let accel = |fall: f64, c0: f64| image_viscosity([0.0, -fall], c0).1;
        let (a1, a2, a3) = (accel(1.0, 10.0), accel(1.0, 20.0), accel(2.0, 10.0));
        let big = a1.iter().map(|a| a[0].hypot(a[1])).fold(0.0, f64::max);
        let off_double = |b: &[[f64; 2]]| {
            a1.iter()
                .zip(b)
                .map(|(a, b)| (b[0] - 2.0 * a[0]).hypot(b[1] - 2.0 * a[1]))
                .fold(0.0, f64::max)
        };
        let (worst_c, worst_u) = (off_double(&a2), off_double(&a3));
        let floor_up = (0..20).map(|i| a1[i][1]).fold(f64::INFINITY, f64::min);
        println!("image viscosity: max |a| {big:.4e} at c0 = 10 and 1 m/s, max |a(2c0) − 2 a| {worst_c:.2e}, max |a(2u) − 2 a| {worst_u:.2e}, floor row a_y ≥ {floor_up:.4e}");
        assert!(big > 1.0, "the images' viscosity acts: {big:e}");
        assert!(floor_up > 0.0, "the floor row is pushed up: {floor_up:e}");
        assert!(
            worst_c <= 1e-12 * big,
            "not linear in c̄: {worst_c:e} of {big:e}"
        );
        assert!(
            worst_u <= 1e-12 * big,
            "not linear in the approach speed: {worst_u:e} of {big:e}"
        );
    }

    /// A lattice sliding along the floor at U between no-slip ghost images (u_g = −U) is
    /// dragged: with β = 0 only the images ahead of a particle approach it (v_ij·x_ij =
    /// 2U(x_i − x_j) < 0), and their Π_ij > 0 pushes it along x_ij, back and up, so the floor
    /// row away from the side walls gets a_x < 0 and a_y > 0, both linear in U. (Shard 9/10
    /// of src/boundary missed `dvis_x += Π_x` → `*=`, which drops the images' x viscosity: the
    /// falling lattice above has none.)
    #[test]
    fn no_slip_images_drag_a_lattice_sliding_along_the_floor() {
        let (pos, a1) = image_viscosity([1.0, 0.0], 10.0);
        let (_, a2) = image_viscosity([2.0, 0.0], 10.0);
        let (dx, width) = (0.1, 2.0);
        let radius = Kernel::<2>::support_radius(&CubicSpline, 0.13);
        let row: Vec<usize> = (0..pos.len())
            .filter(|&i| pos[i][1] < dx && pos[i][0] > radius && pos[i][0] < width - radius)
            .collect();
        let drag = row
            .iter()
            .map(|&i| a1[i][0])
            .fold(f64::NEG_INFINITY, f64::max);
        let lift = row.iter().map(|&i| a1[i][1]).fold(f64::INFINITY, f64::min);
        let off = row
            .iter()
            .map(|&i| (a2[i][0] - 2.0 * a1[i][0]).hypot(a2[i][1] - 2.0 * a1[i][1]))
            .fold(0.0, f64::max);
        println!(
            "{} floor particles: a_x ≤ {drag:.4e}, a_y ≥ {lift:.4e} at U = 1, |a(2U) − 2a(U)| ≤ {off:.1e}",
            row.len()
        );
        assert!(row.len() >= 12);
        assert!(drag < -1.0, "dragged back: {drag:e}");
        assert!(lift > 0.0, "pushed up: {lift:e}");
        assert!(off <= 1e-12 * drag.abs(), "{off:e}");
    }

    /// Ferrari images on a steep part of the catenary (tangent at about 45°, where neither of
    /// the normal's components is 0 or 1): the image of neighbour j is its reflection across the
    /// tangent line at the wall sample nearest to i, and it carries u_i reflected across that
    /// line (tangential part kept, normal part reversed) and −u_i for the viscous terms. The
    /// nearest sample is found by brute force over the shape's samples. (Shard 8/10 of
    /// src/boundary missed u − 2(u·n) n_y → u − 2(u·n)/n_y: the test above has n = (0, 1).)
    #[test]
    fn ferrari_images_on_a_steep_wall_reflect_across_its_tangent() {
        let (radius, domain, shape) = n4_curve();
        let (points, tangents) = match &shape {
            Shape::Curve {
                points, tangents, ..
            } => (points.clone(), tangents.clone()),
            Shape::Box { .. } => unreachable!(),
        };
        // The sample whose tangent is nearest to 45°.
        let k45 = (0..points.len())
            .min_by(|&a, &b| {
                let off = |k: usize| (tangents[k][0].abs() - tangents[k][1].abs()).abs();
                off(a).total_cmp(&off(b))
            })
            .unwrap();
        let (p, t) = (points[k45], tangents[k45]);
        let n = [-t[1], t[0]];
        // i a little off the wall on one side, j beside it.
        let off = 0.3 * radius;
        let xi = [p[0] + off * n[0], p[1] + off * n[1]];
        let xj = [xi[0] + 0.2 * radius * t[0], xi[1] + 0.2 * radius * t[1]];
        let pos = vec![xi, xj];
        let u = [0.7, -0.4];
        let vel = vec![u, [0.1, 0.2]];
        let mirror = Mirror {
            rule: Rule::Ferrari,
            shape,
            radius,
        };
        let nl = find_neighbours(&domain, radius, &pos).unwrap();
        let (mut out, mut tmp) = (Vec::new(), Vec::new());
        mirror.images(0, &pos, &vel, &nl, pos.len(), &mut out, &mut tmp);
        // The sample nearest to i, by brute force.
        let k = (0..points.len())
            .min_by(|&a, &b| {
                let d = |k: usize| (xi[0] - points[k][0]).hypot(xi[1] - points[k][1]);
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let (p, t) = (points[k], tangents[k]);
        let n = [-t[1], t[0]];
        let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
        println!("tangent {t:?} at sample {k}; {} images: {out:?}", out.len());
        assert!(
            t[0].abs() > 0.5 && t[1].abs() > 0.5,
            "a steep sample: {t:?}"
        );
        assert!(out.iter().any(|im| im.j == 1), "j is mirrored: {out:?}");
        for im in &out {
            let src = pos[im.j];
            let d = |x: [f64; 2]| [x[0] - p[0], x[1] - p[1]];
            assert!((dot(d(im.x), t) - dot(d(src), t)).abs() < 1e-12, "{im:?}");
            assert!((dot(d(im.x), n) + dot(d(src), n)).abs() < 1e-12, "{im:?}");
            assert!((dot(im.v, t) - dot(u, t)).abs() < 1e-12, "{im:?}");
            assert!((dot(im.v, n) + dot(u, n)).abs() < 1e-12, "{im:?}");
            assert_eq!(im.vw, [-u[0], -u[1]]);
        }
    }

    /// The images' continuity term Σ m_j (u_i − u_g)·∇W on the floor of the box, for a block far
    /// from the side walls: ghost images carry the reflected velocity (normal part reversed), so
    /// a block sliding along the floor gets exactly nothing from them (u_i − u_g = 0 for the
    /// same velocity), and a block falling onto it is compressed (dρ/dt > 0 in the rows at the
    /// floor). (Shard 8/10 of src/boundary missed u_i − u_g → u_i / u_g in the x component.)
    #[test]
    fn ghost_images_feed_continuity_with_the_normal_velocity_only() {
        let dx = 0.1;
        let h = 1.3 * dx;
        let (lo, hi) = ([0.0, 0.0], [4.0, 2.0]);
        let parts = lattice(6, dx, [1.7, 0.0], |_| [0.0; 2]);
        let domain = Domain::bounded([-1.0, -1.0], [5.0, 3.0]);
        let k = CubicSpline;
        let nl =
            find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &parts.position).unwrap();
        let w = MirrorWall::<CubicSpline, false, false>::new(
            Rule::Ghost { free_slip: false },
            Shape::Box { lo, hi },
            av_params(h, 0.0),
        );
        let rate = |u: [f64; 2]| {
            let mut p = parts.clone();
            p.velocity.iter_mut().for_each(|v| *v = u);
            let mut drho = vec![0.0; p.len()];
            w.add_continuity(&p.position, &p, &nl, &mut drho);
            drho
        };
        let (slide, fall) = (rate([1.0, 0.0]), rate([0.0, -1.0]));
        let slide_max = slide.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let floor_min = (0..6).map(|i| fall[i]).fold(f64::INFINITY, f64::min);
        println!("images' dρ/dt: sliding max |{slide_max:e}|, falling floor row ≥ {floor_min:.4e}");
        assert_eq!(slide_max, 0.0, "a tangential motion feeds no continuity");
        assert!(floor_min > 0.0, "an approach compresses the floor row");
    }
}
