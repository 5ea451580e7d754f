//! Building the particle set, the walls and the search domain from a scene.

use crate::boundary::{Boundary, WallContext};
use crate::error::{Error, Result};
use crate::neighbours::Domain;
use crate::particles::{Kind, Particles};
use crate::physics::{ArtificialViscosity, PairParams, Tait, ViscositySign};
use crate::scene::{expr::Expr, Scene, Shape};

pub struct Built {
    pub parts: Particles<2>,
    pub domain: Domain<2>,
    pub tank: ([f64; 2], [f64; 2]),
    pub boundary: Box<dyn Boundary>,
    pub warnings: Vec<String>,
}

fn bad(scene: &Scene, block: usize, reason: impl std::fmt::Display) -> Error {
    Error::Block {
        at: scene
            .block_origins
            .get(block.wrapping_sub(1))
            .cloned()
            .unwrap_or_else(|| format!("scene {}", scene.name)),
        block,
        reason: reason.to_string(),
    }
}

/// The pair-loop parameters of a scene (h, η², artificial viscosity, ν).
pub fn pair_params(scene: &Scene) -> PairParams {
    let h = scene.h();
    let av = match &scene.physics.artificial_viscosity {
        Some(av) => ArtificialViscosity {
            alpha: av.alpha,
            beta: av.beta,
            sign: av.sign,
        },
        None => ArtificialViscosity {
            alpha: 0.0,
            beta: 0.0,
            sign: ViscositySign::Dissipative,
        },
    };
    let nu = scene
        .physics
        .laminar_viscosity
        .as_ref()
        .map(|l| l.nu)
        .unwrap_or(0.0);
    PairParams {
        h,
        eta2: crate::pairs::ETA2_FACTOR * h * h,
        av,
        nu,
    }
}

/// Fluid blocks on a cell-centred lattice of spacing dx, then the walls of the chosen model.
pub fn build_particles(scene: &Scene) -> Result<Built> {
    let dx = scene.particles.dx;
    let h = scene.h();
    let eos = Tait::new(scene.fluid.rho0, scene.fluid.c0, scene.fluid.gamma);
    let g = scene.gravity_magnitude();
    let mut parts = Particles::<2>::default();
    let lo = [scene.domain.lo[0], scene.domain.lo[1]];
    let hi = [scene.domain.hi[0], scene.domain.hi[1]];
    let mut warnings = Vec::new();
    let mut top: f64 = f64::NEG_INFINITY;
    // Every block fills nodes of the same lattice: a node claimed twice would hold two particles
    // (twice the mass there), so overlapping blocks are an error.
    let mut owner: std::collections::HashMap<(i64, i64), usize> = Default::default();
    for (n, b) in scene.blocks.iter().enumerate() {
        let region = b
            .region
            .as_deref()
            .map(Expr::parse)
            .transpose()
            .map_err(|e| bad(scene, n + 1, e))?;
        let pexpr = b
            .pressure
            .as_deref()
            .map(Expr::parse)
            .transpose()
            .map_err(|e| bad(scene, n + 1, e))?;
        let vel: Vec<Expr> = b
            .velocity
            .iter()
            .map(|v| Expr::parse(v))
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| bad(scene, n + 1, e))?;
        // Nodes of the global lattice lo + (k + ½)dx that fall inside the block.
        let k0 = |a: usize| ((b.lo[a] - lo[a]) / dx - 0.5 + 1e-9).ceil() as i64;
        let k1 = |a: usize| ((b.hi[a] - lo[a]) / dx - 0.5 - 1e-9).floor() as i64;
        let mut count = 0;
        for j in k0(1)..=k1(1) {
            for i in k0(0)..=k1(0) {
                let x = [lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dx];
                if b.shape == Shape::Region {
                    let keep = region
                        .as_ref()
                        .map(|r| r.boolean(&x))
                        .transpose()
                        .map_err(|e| bad(scene, n + 1, e))?;
                    if keep != Some(true) {
                        continue;
                    }
                }
                let mut v = [0.0; 2];
                for (a, e) in vel.iter().enumerate() {
                    v[a] = e.number(&x).map_err(|e| bad(scene, n + 1, e))?;
                }
                let rho = if b.hydrostatic {
                    eos.density(scene.fluid.rho0 * g * (b.hi[1] - x[1]))
                } else if let Some(p) = &pexpr {
                    eos.density(p.number(&x).map_err(|e| bad(scene, n + 1, e))?)
                } else {
                    scene.fluid.rho0
                };
                if let Some(m) = owner.insert((i, j), n + 1) {
                    return Err(bad(
                        scene,
                        n + 1,
                        format!(
                            "overlaps block {m} at ({:.6}, {:.6}): a lattice node would hold two particles (twice the mass)",
                            x[0], x[1]
                        ),
                    ));
                }
                parts.push(Kind::Fluid, x, v, rho, scene.fluid.rho0 * dx * dx);
                top = top.max(x[1]);
                count += 1;
            }
        }
        if count == 0 {
            return Err(bad(
                scene,
                n + 1,
                format!("contains no lattice node (dx = {dx})"),
            ));
        }
    }
    // In the catenary well keep the fluid at least dx/2 from the curve (the lattice is not
    // aligned with it): nodes closer than that would start inside the wall's repulsion range.
    if let Some(spec) = &scene.boundary.catenary {
        let c = spec.curve();
        let fine = c.points(&c.sample(0.05 * dx, crate::geometry::catenary::Sampling::Recurrence));
        let keep: Vec<bool> = parts
            .position
            .iter()
            .map(|x| {
                fine.iter()
                    .all(|w| (x[0] - w[0]).hypot(x[1] - w[1]) >= 0.5 * dx - 1e-12)
            })
            .collect();
        let mut q = Particles::<2>::default();
        for i in 0..parts.len() {
            if keep[i] {
                q.push(
                    parts.kind[i],
                    parts.position[i],
                    parts.velocity[i],
                    parts.density[i],
                    parts.mass[i],
                );
            }
        }
        parts = q;
        if parts.is_empty() {
            return Err(bad(
                scene,
                1,
                "every lattice node of the blocks lies within dx/2 of the catenary wall or outside the well: no fluid particle is left",
            ));
        }
    }
    let bottom = parts
        .position
        .iter()
        .map(|x| x[1])
        .fold(f64::INFINITY, f64::min)
        - 0.5 * dx;
    let support = scene.particles.kernel.support() * h;
    // The walls: the chosen model's own build (its file under src/boundary/).
    let ctx = WallContext {
        lo,
        hi,
        periodic: scene.periodic(),
        open_top: scene.domain.open_top,
        dx,
        h,
        support,
        kernel: scene.particles.kernel,
        g,
        gravity: [
            scene.physics.gravity.first().copied().unwrap_or(0.0),
            scene.physics.gravity.get(1).copied().unwrap_or(0.0),
        ],
        eos,
        top,
        bottom,
        hydrostatic_level: scene
            .blocks
            .iter()
            .filter(|b| b.hydrostatic)
            .map(|b| b.hi[1])
            .fold(f64::NEG_INFINITY, f64::max),
        catenary: scene.boundary.catenary.as_ref(),
        pair: pair_params(scene),
        artificial_viscosity: scene.physics.artificial_viscosity.is_some(),
        laminar_viscosity: scene.physics.laminar_viscosity.is_some(),
    };
    let walls = scene.boundary.choice.build(&ctx, &mut parts)?;
    warnings.extend(walls.warnings);
    let (boundary, domain) = (walls.boundary, walls.domain);
    parts.sort_fluid_first();
    // Weak compressibility: c0 ≥ 10 max|v| with max|v| estimated from the initial velocities
    // and the free-fall speed √(2gH).
    let v0 = parts
        .velocity
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
        .fold(0.0, f64::max);
    let vff = (2.0 * g * (top - bottom).max(0.0)).sqrt();
    let vest = v0.max(vff);
    if scene.fluid.c0 < 10.0 * vest {
        let w = format!(
            "fluid.c0 = {} m/s is below 10 × the expected max speed {:.3} m/s (initial |v| or √(2gH)); density errors scale as (v/c0)²",
            scene.fluid.c0, vest
        );
        warnings.push(w);
    }
    Ok(Built {
        parts,
        domain,
        tank: (lo, hi),
        boundary,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;
    use crate::sim::state::Simulation;

    /// The lattice does not depend on where the domain sits: the still tank moved by
    /// (−1.3, 0.7) m, domain and block alike, holds the same particles moved by the same offset
    /// (to round-off), with the same pressures.
    #[test]
    fn a_moved_domain_holds_the_same_lattice_moved() {
        let build = |offset: [f64; 2]| {
            let (mut scene, _) =
                Scene::load("hydrostatic-tank", &["particles.dx=0.05".to_string()]).unwrap();
            for a in 0..2 {
                scene.domain.lo[a] += offset[a];
                scene.domain.hi[a] += offset[a];
                scene.blocks[0].lo[a] += offset[a];
                scene.blocks[0].hi[a] += offset[a];
            }
            Simulation::new(scene).unwrap()
        };
        let (a, b) = (build([0.0, 0.0]), build([-1.3, 0.7]));
        println!(
            "{} and {} fluid particles, {} and {} in all",
            a.parts.n_fluid,
            b.parts.n_fluid,
            a.parts.len(),
            b.parts.len()
        );
        assert_eq!(a.parts.n_fluid, b.parts.n_fluid);
        assert_eq!(a.parts.len(), b.parts.len());
        for i in 0..a.parts.len() {
            let (x, y) = (a.parts.position[i], b.parts.position[i]);
            assert!(
                (y[0] - x[0] + 1.3).abs() < 1e-12 && (y[1] - x[1] - 0.7).abs() < 1e-12,
                "{i}: {x:?} → {y:?}"
            );
            assert!((a.parts.pressure[i] - b.parts.pressure[i]).abs() < 1e-6);
        }
    }

    /// The message of the error `Simulation::new` must return for `scene`.
    fn build_error(scene: Scene, accepted: &str) -> String {
        Simulation::new(scene).err().expect(accepted).to_string()
    }

    /// The still tank at dx = 0.05 and a copy of its block moved to [lo, hi], for a second
    /// block of a typed scene.
    fn tank_and_block(lo: [f64; 2], hi: [f64; 2]) -> (Scene, crate::scene::BlockSpec) {
        let (scene, _) =
            Scene::load("hydrostatic-tank", &["particles.dx=0.05".to_string()]).unwrap();
        let mut b = scene.blocks[0].clone();
        b.lo = lo.to_vec();
        b.hi = hi.to_vec();
        (scene, b)
    }

    /// Two blocks that claim the same lattice nodes: the error is the second block's and names
    /// the first (`tests/solver.rs` checks the same through a scene file and `sim::run`).
    #[test]
    fn an_overlapping_block_names_itself_and_the_block_it_overlaps() {
        let (mut scene, b) = tank_and_block([0.1, 0.1], [0.2, 0.2]);
        scene.blocks.push(b);
        let e = build_error(scene, "overlap accepted");
        println!("{e}");
        assert!(e.contains("[[block]] 2: overlaps block 1 at"), "{e}");
    }

    /// A scene built through the typed API skips the loader's checks (`Simulation::new` takes
    /// any `Scene`): an expression that does not parse (an open parenthesis) in the second block
    /// is an error of block 2, for each expression field, not a panic.
    #[test]
    fn a_bad_expression_of_a_typed_scene_names_its_block() {
        use crate::scene::Shape;
        for field in ["region", "velocity", "pressure"] {
            let (mut scene, mut b) = tank_and_block([0.0, 0.5], [0.1, 0.6]);
            b.hydrostatic = false;
            match field {
                "region" => {
                    b.shape = Shape::Region;
                    b.region = Some("x < (1".into());
                }
                "velocity" => b.velocity = vec!["(x".into(), "0".into()],
                _ => b.pressure = Some("(x".into()),
            }
            scene.blocks.push(b);
            let err = build_error(scene, "a parse error");
            println!("{field}: {err}");
            assert!(err.contains("[[block]] 2:"), "{field}: {err}");
        }
    }

    /// A `hydrostatic = true` block starts at the hydrostatic pressure ρ0 g (top − y) of its own
    /// top (through the inverse Tait equation): the still tank's 100 particles, 0.5 m deep, each
    /// within round-off of it, the deepest at ρ0 g (0.5 − dx/2).
    #[test]
    fn a_hydrostatic_block_starts_at_the_pressure_of_its_depth() {
        let (scene, _) =
            Scene::load("hydrostatic-tank", &["particles.dx=0.05".to_string()]).unwrap();
        let (top, g) = (scene.blocks[0].hi[1], scene.gravity_magnitude());
        let s = Simulation::new(scene).unwrap();
        let n = s.parts.n_fluid;
        let rho0 = s.eos.rho0;
        let mut worst = 0.0f64;
        let mut deepest = 0.0f64;
        for i in 0..n {
            let want = rho0 * g * (top - s.parts.position[i][1]);
            let got = s.eos.pressure(s.parts.density[i]);
            worst = worst.max((got - want).abs());
            deepest = deepest.max(got);
        }
        println!(
            "{n} particles, max |P − ρ0 g (top − y)| = {worst:e} Pa, deepest P = {deepest} Pa"
        );
        assert_eq!(n, 100);
        assert!(worst <= 1e-9 * rho0 * g * top, "{worst}");
        assert!(
            (deepest - rho0 * g * (top - 0.025)).abs() < 1e-6,
            "{deepest}"
        );
    }
}
