//! Building the particle set, the walls and the search domain from a scene.

use crate::boundary::{box_wall_points, dynamic, lennard_jones::LennardJones, Boundary, NoWalls};
use crate::error::{Error, Result};
use crate::neighbours::Domain;
use crate::particles::{Kind, Particles};
use crate::physics::{ArtificialViscosity, PairParams, Tait, ViscositySign};
use crate::scene::{expr::Expr, BoundaryModel, Scene, Shape};

pub struct Built {
    pub parts: Particles<2>,
    pub domain: Domain<2>,
    pub tank: ([f64; 2], [f64; 2]),
    pub boundary: Box<dyn Boundary>,
    pub warnings: Vec<String>,
}

fn bad(scene: &Scene, msg: String) -> Error {
    Error::Invalid(format!("scene {}: {msg}", scene.name))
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
    for (n, b) in scene.blocks.iter().enumerate() {
        let region = b
            .region
            .as_deref()
            .map(Expr::parse)
            .transpose()
            .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?;
        let pexpr = b
            .pressure
            .as_deref()
            .map(Expr::parse)
            .transpose()
            .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?;
        let vel: Vec<Expr> = b
            .velocity
            .iter()
            .map(|v| Expr::parse(v))
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?;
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
                        .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?;
                    if keep != Some(true) {
                        continue;
                    }
                }
                let mut v = [0.0; 2];
                for (a, e) in vel.iter().enumerate() {
                    v[a] = e
                        .number(&x)
                        .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?;
                }
                let rho = if b.hydrostatic {
                    eos.density(scene.fluid.rho0 * g * (b.hi[1] - x[1]))
                } else if let Some(p) = &pexpr {
                    eos.density(
                        p.number(&x)
                            .map_err(|e| bad(scene, format!("block {}: {e}", n + 1)))?,
                    )
                } else {
                    scene.fluid.rho0
                };
                parts.push(Kind::Fluid, x, v, rho, scene.fluid.rho0 * dx * dx);
                top = top.max(x[1]);
                count += 1;
            }
        }
        if count == 0 {
            return Err(bad(
                scene,
                format!("block {} contains no lattice node (dx = {dx})", n + 1),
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
    }
    let bottom = parts
        .position
        .iter()
        .map(|x| x[1])
        .fold(f64::INFINITY, f64::min)
        - 0.5 * dx;
    let support = scene.particles.kernel.support() * h;
    let periodic = scene.periodic();
    let (boundary, domain): (Box<dyn Boundary>, Domain<2>) = match scene.boundary.model {
        BoundaryModel::None => {
            let mut d = Domain::bounded(lo, hi);
            d.periodic = periodic;
            (Box::new(NoWalls), d)
        }
        BoundaryModel::LennardJones | BoundaryModel::Catenary => {
            let spec =
                scene
                    .boundary
                    .lennard_jones
                    .clone()
                    .unwrap_or(crate::scene::LennardJonesSpec {
                        p1: 4.0,
                        p2: 2.0,
                        r0: None,
                        strength: None,
                        form: Default::default(),
                    });
            let r0 = spec.r0.unwrap_or(0.5 * dx);
            let height = (top - bottom + 0.5 * dx).max(dx);
            let strength = spec.strength.unwrap_or(5.0 * g.max(1e-12) * height);
            if g == 0.0 && spec.strength.is_none() {
                warnings.push("lennard-jones strength D defaults to 5gH, but there is no gravity: set boundary.lennard-jones.strength".into());
            }
            let (walls, normals) = wall_points(scene, lo, hi, 0.5 * dx);
            let m = 2.0 * support.max(r0);
            let domain = Domain::bounded([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
            let mut lj =
                LennardJones::new(walls, &domain, r0, strength, spec.p1, spec.p2, spec.form)?;
            if scene.boundary.model == BoundaryModel::Catenary {
                lj.normals = Some(normals);
            }
            (Box::new(lj), domain)
        }
        BoundaryModel::MonaghanKos
        | BoundaryModel::MonaghanKosPrinted
        | BoundaryModel::Monaghan2005
        | BoundaryModel::Monaghan2005Printed => {
            use crate::boundary::monaghan_kos::{NormalForceWall, WallLaw};
            let law = match scene.boundary.model {
                BoundaryModel::MonaghanKos => WallLaw::MonaghanKos,
                BoundaryModel::MonaghanKosPrinted => WallLaw::MonaghanKosPrinted,
                BoundaryModel::Monaghan2005 => WallLaw::Monaghan2005,
                _ => WallLaw::Monaghan2005Printed,
            };
            // Wall points every dx/2 (p0), as Monaghan & Kos place them.
            let p0 = 0.5 * dx;
            let (walls, normals) = wall_points(scene, lo, hi, p0);
            let m = 2.0 * support;
            let domain = Domain::bounded([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
            let w = NormalForceWall::new(law, walls, normals, &domain, p0, h, scene.fluid.c0)?;
            (Box::new(w), domain)
        }
        BoundaryModel::Geometric => {
            let m = 2.0 * support;
            let domain = Domain::bounded([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
            let refl = crate::boundary::geometric::Reflection {
                lo,
                hi,
                catenary: scene.boundary.catenary.as_ref().map(|c| c.curve()),
            };
            (Box::new(refl), domain)
        }
        BoundaryModel::Ghost | BoundaryModel::Ferrari => {
            use crate::boundary::mirror::{self, Rule, Shape};
            let m = 2.0 * support;
            let domain = Domain::bounded([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
            let rule = if scene.boundary.model == BoundaryModel::Ferrari {
                Rule::Ferrari
            } else {
                let v = scene.boundary.ghost.clone().unwrap_or_default().velocity;
                Rule::Ghost {
                    free_slip: v == crate::scene::GhostVelocity::FreeSlip,
                }
            };
            let shape = match &scene.boundary.catenary {
                None => Shape::Box { lo, hi },
                Some(spec) => Shape::curve(
                    spec.curve(),
                    spec.spacing.unwrap_or(0.5 * dx),
                    &domain,
                    support,
                )?,
            };
            let b = mirror::build(
                scene.particles.kernel,
                scene.physics.artificial_viscosity.is_some(),
                scene.physics.laminar_viscosity.is_some(),
                rule,
                shape,
                pair_params(scene),
            );
            (b, domain)
        }
        BoundaryModel::Dynamic => {
            let layers = scene
                .boundary
                .dynamic
                .as_ref()
                .and_then(|d| d.layers)
                .unwrap_or_else(|| (support / dx).ceil() as usize);
            // Walls start in hydrostatic balance with the fluid beside them (the level of the
            // highest hydrostatic block), so that the first steps do not pull fluid into them.
            let level = scene
                .blocks
                .iter()
                .filter(|b| b.hydrostatic)
                .map(|b| b.hi[1])
                .fold(f64::NEG_INFINITY, f64::max);
            let shell = match &scene.boundary.catenary {
                None => dynamic::wall_shell(lo, hi, dx, layers),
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
            for x in shell {
                let rho = if level.is_finite() && x[1] < level {
                    eos.density(scene.fluid.rho0 * g * (level - x[1]))
                } else {
                    scene.fluid.rho0
                };
                parts.push(Kind::Wall, x, [0.0; 2], rho, scene.fluid.rho0 * dx * dx);
            }
            let m = layers as f64 * dx + 2.0 * support;
            let domain = Domain::bounded([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
            (Box::new(dynamic::DynamicParticles { layers }), domain)
        }
    };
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

/// The wall points (and inward normals) of the scene's wall geometry, spacing `spacing`.
fn wall_points(
    scene: &Scene,
    lo: [f64; 2],
    hi: [f64; 2],
    spacing: f64,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    match &scene.boundary.catenary {
        None => {
            let pts = box_wall_points(lo, hi, spacing);
            let normals = pts
                .iter()
                .map(|p| {
                    // Inward normal of the nearest face.
                    let d = [p[0] - lo[0], hi[0] - p[0], p[1] - lo[1], hi[1] - p[1]];
                    let k = (0..4).min_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
                    [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]][k]
                })
                .collect();
            (pts, normals)
        }
        Some(spec) => {
            let c = spec.curve();
            let xs = c.sample(spec.spacing.unwrap_or(spacing), spec.sampling);
            (c.points(&xs), xs.iter().map(|&x| c.frame(x).1).collect())
        }
    }
}
