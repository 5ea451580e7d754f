//! Dynamic boundary particles (dissertation 5.1.4; Dalrymple & Knio 2000; Crespo, Gómez-Gesteira
//! & Dalrymple 2007, CMC 5:173).
//!
//! Fixed wall particles on the fluid's lattice, in layers outside the tank, that take part in
//! the continuity equation and the equation of state like fluid particles but do not move; the
//! fluid feels them through the ordinary pressure and viscosity terms. Cheap; known to let
//! fast particles through (measured in the boundary comparison).

use super::{Boundary, Capabilities, WallContext, WallModel, Walls};
use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use crate::particles::{Kind, Particles};
use crate::physics::Tait;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The `[boundary.dynamic]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicSpec {
    /// Layers of wall particles (default: enough to cover the kernel support).
    #[serde(default)]
    pub layers: Option<usize>,
    /// How the wall particles get their pressure (default: `continuity`).
    #[serde(default)]
    pub pressure: WallPressure,
    /// How the viscous terms see the wall particles (default: `no-slip`).
    #[serde(default)]
    pub velocity: WallSlip,
}

/// Whether the viscous terms (artificial and laminar) act between fluid and wall particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallSlip {
    /// The viscous terms sum over wall particles as over fluid ones (the dissertation's dynamic
    /// wall, 5.1.4; DualSPHysics' default `ViscoBoundFactor = 1`): the wall drags the fluid
    /// along it, with a numerical boundary layer about h thick.
    #[default]
    NoSlip,
    /// The viscous terms sum over fluid neighbours only; the wall particles still enter the
    /// pressure and continuity sums, so the wall stays impermeable (Adami, Hu & Adams 2012's
    /// free-slip wall; DualSPHysics' `ViscoBoundFactor = 0`). What a high-Reynolds-number flow
    /// along a smooth wall needs when h is far thicker than its viscous boundary layer.
    FreeSlip,
}

/// The wall particles' pressure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallPressure {
    /// From their own density, evolved by the continuity equation like the fluid's (Crespo et
    /// al. 2007; DualSPHysics' DBC).
    #[default]
    Continuity,
    /// Extrapolated from the fluid before every force evaluation (Adami, Hu & Adams 2012, JCP
    /// 231:7057, eq. 27): P_w = [Σ_f P_f W_wf + g·Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf over the
    /// fluid neighbours (static walls), never negative (walls push, never pull); ρ_w from the
    /// Tait equation of P_w. The implicit mode's wall rows do the same.
    Extrapolated,
}

/// `boundary.model = "dynamic"`, with its optional `[boundary.dynamic]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicWall {
    #[serde(default)]
    pub dynamic: Option<DynamicSpec>,
}

impl WallModel for DynamicWall {
    const CAPS: Capabilities = Capabilities {
        reference: "5.1.4, Dalrymple & Knio 2000, Crespo et al. 2007",
        acts_through: "wall particles in the pair sums (continuity and EOS)",
        implicit: Some("wall rows extrapolating the fluid pressure (Adami et al. 2012)"),
        table: Some("dynamic"),
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, parts: &mut Particles<2>) -> crate::Result<Walls> {
        let (dx, lo, hi) = (ctx.dx, ctx.lo, ctx.hi);
        let layers = self
            .dynamic
            .as_ref()
            .and_then(|d| d.layers)
            .unwrap_or_else(|| (ctx.support / dx).ceil() as usize);
        // Walls start in hydrostatic balance with the fluid beside them (the level of the
        // highest hydrostatic block), so that the first steps do not pull fluid into them.
        let level = ctx.hydrostatic_level;
        let shell = match ctx.catenary {
            None => wall_shell(lo, hi, dx, layers),
            Some(spec) => {
                // Layers offset outwards along −η from an arc-length sampling at dx.
                let c = spec.curve();
                let xs = c.sample(dx, crate::geometry::catenary::Sampling::ArcLength);
                let mut pts = Vec::new();
                for l in 0..layers {
                    for &x in &xs {
                        let (_, e) = c.frame(x);
                        let d = (l as f64 + 0.5) * dx;
                        pts.push([x - d * e[0], c.f(x) - d * e[1]]);
                    }
                }
                pts
            }
        };
        let rho0 = ctx.eos.rho0;
        // An open top: no lid (the layers above the tank's top, corners included).
        let shell = shell.into_iter().filter(|x| !ctx.open_top || x[1] < hi[1]);
        for x in shell {
            let rho = if level.is_finite() && x[1] < level {
                ctx.eos.density(rho0 * ctx.g * (level - x[1]))
            } else {
                rho0
            };
            parts.push(Kind::Wall, x, [0.0; 2], rho, rho0 * dx * dx);
        }
        let pressure = self
            .dynamic
            .as_ref()
            .map(|d| d.pressure)
            .unwrap_or_default();
        Ok(Walls {
            boundary: Box::new(DynamicParticles {
                layers,
                pressure,
                kernel: ctx.kernel,
                h: ctx.h,
                gravity: ctx.gravity,
                // The contact safeguard reflects across the walls there are.
                tank: (
                    lo,
                    [hi[0], if ctx.open_top { f64::INFINITY } else { hi[1] }],
                ),
                curve: ctx.catenary.map(|c| c.curve()),
            }),
            domain: ctx.grown(layers as f64 * dx + 2.0 * ctx.support),
            warnings: Vec::new(),
        })
    }
}

pub struct DynamicParticles {
    pub layers: usize,
    pub pressure: WallPressure,
    pub kernel: crate::kernel::KernelName,
    pub h: f64,
    /// The gravity vector.
    pub gravity: [f64; 2],
    /// The tank and, in a catenary well, its curve: the contact safeguard of the extrapolated
    /// wall reflects across them.
    pub tank: ([f64; 2], [f64; 2]),
    pub curve: Option<crate::geometry::catenary::Catenary>,
}

impl Boundary for DynamicParticles {
    fn name(&self) -> &'static str {
        "dynamic"
    }

    fn prepare(
        &self,
        parts: &mut Particles<2>,
        nl: &NeighbourList,
        domain: &Domain<2>,
        eos: &Tait,
    ) {
        if self.pressure == WallPressure::Extrapolated {
            crate::with_kernel!(self.kernel, k => extrapolate_wall_pressure(&k, self.h, self.gravity, parts, nl, domain, eos));
        }
    }

    /// With the extrapolated pressure a wall particle never pushes harder than the fluid beside
    /// it, so nothing repels a particle at contact (as for the mirror walls, ∇W(0) = 0): the
    /// same contact safeguard puts a particle that crossed back, mirrored, and marks it.
    fn post_drift(&self, parts: &mut Particles<2>, crossed: &mut [bool]) {
        if self.pressure != WallPressure::Extrapolated {
            return;
        }
        let (lo, hi) = self.tank;
        super::geometric::put_back_crossed(parts, crossed, lo, hi, self.curve.as_ref());
    }
}

/// Adami et al. 2012's wall pressure (eq. 27, static walls) for every wall particle, from its
/// fluid neighbours in `nl`; a wall particle with none keeps P = 0, ρ = ρ0. Sums in neighbour
/// order (bitwise independent of threads).
pub fn extrapolate_wall_pressure<K: Kernel<2>>(
    kernel: &K,
    h: f64,
    gravity: [f64; 2],
    parts: &mut Particles<2>,
    nl: &NeighbourList,
    domain: &Domain<2>,
    eos: &Tait,
) {
    let n = parts.n_fluid;
    // Wall values written in place (no allocation per force evaluation): the fluid's halves of
    // the arrays are read, the walls' written.
    let pos = &parts.position;
    let (rho_f, rho_w) = parts.density.split_at_mut(n);
    let (prs_f, prs_w) = parts.pressure.split_at_mut(n);
    prs_w
        .par_iter_mut()
        .zip(rho_w.par_iter_mut())
        .enumerate()
        .for_each(|(k, (pw, rw))| {
            let w = n + k;
            let (mut sw, mut sp) = (0.0, 0.0);
            for &f in nl.of(w) {
                let f = f as usize;
                if f >= n {
                    continue;
                }
                let x = domain.separation(&pos[w], &pos[f]);
                let wf = kernel.value(&x, (x[0] * x[0] + x[1] * x[1]).sqrt(), h);
                sw += wf;
                sp += (prs_f[f] + rho_f[f] * (gravity[0] * x[0] + gravity[1] * x[1])) * wf;
            }
            let p = if sw > 0.0 { (sp / sw).max(0.0) } else { 0.0 };
            *pw = p;
            *rw = eos.density(p);
        });
}

/// Lattice nodes of the wall shell: the cell-centred lattice of spacing `dx` extended `layers`
/// nodes beyond each face of `[lo, hi]`, minus the nodes inside.
pub fn wall_shell(lo: [f64; 2], hi: [f64; 2], dx: f64, layers: usize) -> Vec<[f64; 2]> {
    let nx = ((hi[0] - lo[0]) / dx).round() as i64;
    let ny = ((hi[1] - lo[1]) / dx).round() as i64;
    let l = layers as i64;
    let mut pts = Vec::new();
    for j in -l..ny + l {
        for i in -l..nx + l {
            let inside = i >= 0 && i < nx && j >= 0 && j < ny;
            if !inside {
                pts.push([lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dx]);
            }
        }
    }
    pts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbours::find_neighbours;

    /// Adami et al. 2012 (eq. 27) by hand: P_w = Σ_f (P_f + ρ_f g·(x_w − x_f)) W_wf / Σ_f W_wf
    /// over the wall particle's fluid neighbours, ρ_w from the EOS, P_w ≥ 0; a wall particle with
    /// no fluid neighbour keeps P = 0 and ρ = ρ0. Three fluid particles at different distances
    /// and pressures (the weights matter: on a linear hydrostatic profile every term is the same
    /// pressure, so any weights pass), a wall particle beside them, one far away, and one below
    /// fluid at negative pressure (clamped). (Shard 8/10 of src/boundary missed r = √(x² + y²)
    /// → √(x² + 2y) in the weights: the cases extrapolate hydrostatic profiles.)
    #[test]
    fn the_extrapolated_wall_pressure_is_adamis_shepard_sum_by_hand() {
        let h = 0.02;
        let k = CubicSpline;
        // A tilted gravity, so that both components of g·(x_w − x_f) count.
        let g = [2.0, -9.81];
        let eos = Tait::new(1000.0, 20.0, 7.0);
        let mut parts = Particles::<2>::default();
        let fluid = [
            ([0.005, 0.01], 1000.0, 120.0),
            ([-0.012, 0.02], 1004.0, 310.0),
            ([0.02, 0.025], 998.0, 55.0),
            ([0.5, 0.51], 1000.0, -400.0),
        ];
        for (x, rho, _) in fluid {
            parts.push(Kind::Fluid, x, [0.0; 2], rho, 0.4);
        }
        for (f, (_, _, p)) in fluid.iter().enumerate() {
            parts.pressure[f] = *p;
        }
        let walls = [[0.0, 0.0], [-0.3, -0.3], [0.5, 0.5]];
        for x in walls {
            parts.push(Kind::Wall, x, [0.0; 2], 1000.0, 0.4);
        }
        let domain = Domain::bounded([-1.0, -1.0], [1.0, 1.0]);
        let nl =
            find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &parts.position).unwrap();
        // Through the wall model's `prepare`, as the solver calls it: the default wall
        // (continuity) leaves the wall particles' pressure and density alone, the extrapolated
        // one writes them. (Shard 9/10 of src/boundary missed `==` → `!=` in `prepare`: no unit
        // test went through it.)
        let wall = |pressure: WallPressure| DynamicParticles {
            layers: 1,
            pressure,
            kernel: crate::kernel::KernelName::CubicSpline,
            h,
            gravity: g,
            tank: ([-1.0, -1.0], [1.0, 1.0]),
            curve: None,
        };
        let n = fluid.len();
        parts.pressure[n..].iter_mut().for_each(|p| *p = 7.0);
        wall(WallPressure::Continuity).prepare(&mut parts, &nl, &domain, &eos);
        assert!(parts.pressure[n..].iter().all(|&p| p == 7.0));
        assert!(parts.density[n..].iter().all(|&r| r == 1000.0));
        wall(WallPressure::Extrapolated).prepare(&mut parts, &nl, &domain, &eos);
        let (mut sw, mut sp) = (0.0, 0.0);
        for (x, rho, p) in &fluid[..3] {
            let d = [walls[0][0] - x[0], walls[0][1] - x[1]];
            let w = Kernel::<2>::value(&k, &d, d[0].hypot(d[1]), h);
            sw += w;
            sp += (p + rho * (g[0] * d[0] + g[1] * d[1])) * w;
        }
        let want = sp / sw;
        println!(
            "P_w = {:.9} Pa by hand {want:.9} Pa; far: {} Pa, ρ {}; under negative fluid: {} Pa",
            parts.pressure[n],
            parts.pressure[n + 1],
            parts.density[n + 1],
            parts.pressure[n + 2]
        );
        assert!(want > 0.0 && sw > 0.0);
        assert!(
            (parts.pressure[n] - want).abs() <= 1e-12 * want,
            "{} against {want}",
            parts.pressure[n]
        );
        assert_eq!(parts.density[n], eos.density(want));
        assert_eq!((parts.pressure[n + 1], parts.density[n + 1]), (0.0, 1000.0));
        assert_eq!(parts.pressure[n + 2], 0.0, "negative extrapolation clamped");
    }

    /// In the box the dynamic wall's particles are the shell of the fluid's cell-centred
    /// lattice: (n_x + 2l)(n_y + 2l) − n_x n_y nodes, none inside the tank, each within l dx of
    /// it, on the lattice's own offsets (half-integer multiples of dx from lo). (Shard 9/10 of
    /// src/boundary missed `j < n_y` → `j == n_y` in the inside test, which fills the tank
    /// with wall particles: the lib tests only asked for some wall particles.)
    #[test]
    fn the_box_wall_shell_is_the_lattice_around_the_tank() {
        let (lo, hi, dx) = ([0.1, -0.2], [0.9, 0.4], 0.05);
        let (nx, ny) = (16i64, 12i64);
        for l in [1usize, 3] {
            let pts = wall_shell(lo, hi, dx, l);
            let li = l as i64;
            let want = (nx + 2 * li) * (ny + 2 * li) - nx * ny;
            let reach = l as f64 * dx + 1e-12;
            let mut bad = 0;
            for x in &pts {
                let inside = x[0] > lo[0] && x[0] < hi[0] && x[1] > lo[1] && x[1] < hi[1];
                let near = (0..2).all(|a| x[a] > lo[a] - reach && x[a] < hi[a] + reach);
                let on_lattice = (0..2).all(|a| {
                    let k = (x[a] - lo[a]) / dx - 0.5;
                    (k - k.round()).abs() < 1e-9
                });
                bad += (inside || !near || !on_lattice) as usize;
            }
            println!(
                "{l} layers: {} nodes (want {want}), {bad} misplaced",
                pts.len()
            );
            assert_eq!(pts.len() as i64, want);
            assert_eq!(bad, 0);
        }
    }

    /// On the catenary the dynamic wall's layers are offsets of the curve's arc-length sampling
    /// along the outward normal −η, layer l at (l + ½) dx: every wall particle is outside the
    /// well, at one of the distances (l + ½) dx from the curve (brute force over 2·10⁴ points of
    /// the curve refined by a ternary search between the nearest one's neighbours: an
    /// independent path, to round-off), and every layer is there. (Shard 8/10 of src/boundary missed the offset's d η_y → d/η_y: the cases run the
    /// dynamic wall in the box only.)
    #[test]
    fn catenary_dynamic_layers_lie_at_half_integer_spacings_outside_the_well() {
        let sets = [
            "boundary.model=\"dynamic\"".to_string(),
            "boundary.lennard-jones=".to_string(),
        ];
        let (scene, _) = crate::scene::Scene::load("catenary-n4", &sets).unwrap();
        let c = scene.boundary.catenary.as_ref().unwrap().curve();
        let dx = scene.particles.dx;
        let s = crate::sim::Simulation::new(scene).unwrap();
        let p = &s.parts;
        let hw = c.half_width();
        let fine = 20_000;
        let curve: Vec<[f64; 2]> = (0..=fine)
            .map(|k| {
                let x = -hw + 2.0 * hw * k as f64 / fine as f64;
                [x, c.f(x)]
            })
            .collect();
        let mut per_layer = std::collections::BTreeMap::new();
        let mut worst = 0.0f64;
        for x in &p.position[p.n_fluid..] {
            assert!(
                !c.inside(*x, f64::INFINITY),
                "wall particle {x:?} inside the well"
            );
            // The nearest of the fine points, then a ternary search between its neighbours.
            let dist = |t: f64| (x[0] - t).hypot(x[1] - c.f(t));
            let k = (0..curve.len())
                .min_by(|&a, &b| {
                    let q = |k: usize| (x[0] - curve[k][0]).hypot(x[1] - curve[k][1]);
                    q(a).total_cmp(&q(b))
                })
                .unwrap();
            let (mut lo, mut hi) = (curve[k.saturating_sub(1)][0], curve[(k + 1).min(fine)][0]);
            for _ in 0..200 {
                let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                if dist(m1) < dist(m2) {
                    hi = m2;
                } else {
                    lo = m1;
                }
            }
            let d = dist(0.5 * (lo + hi));
            let l = (d / dx - 0.5).round();
            worst = worst.max((d / dx - 0.5 - l).abs());
            *per_layer.entry(l as i64).or_insert(0usize) += 1;
        }
        println!(
            "{} wall particles, per layer {per_layer:?}; max |d/dx − (l + ½)| {worst:.2e}",
            p.len() - p.n_fluid
        );
        assert!(worst <= 1e-9, "{worst:e}");
        let layers: Vec<i64> = per_layer.keys().copied().collect();
        assert!(layers.len() >= 2 && layers[0] == 0, "{layers:?}");
        assert!(layers.windows(2).all(|w| w[1] == w[0] + 1), "{layers:?}");
    }
}
