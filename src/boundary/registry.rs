//! The one registry of wall models (dissertation ch. 5): one line per model, in the order
//! `compare-boundaries` runs them. Each line names the scene's `boundary.model` value and the
//! model's type, whose file holds its table, its [`Capabilities`] (equation, reference, the
//! geometries, schemes and pressure forms it supports) and its build. Scene validation,
//! `compare-boundaries` (which models it runs, which it lists as not applicable and why),
//! `compare` and the implicit mode read this table.
//!
//! Adding a model: its file under `src/boundary/` (a type implementing [`WallModel`], with its
//! table's fields) and its line below. The scene's `[boundary]` section is the tagged enum
//! [`ModelChoice`] made from these lines (`#[serde(tag = "model")]`): a table that belongs to
//! another model than the chosen one is an unknown field, an error by construction.

use super::{
    catenary_wall, dynamic, ferrari, geometric, ghost, lennard_jones, monaghan_2005, monaghan_kos,
    no_walls, Capabilities, WallContext, WallModel, Walls,
};
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

macro_rules! registry {
    ($( $(#[$doc:meta])* $variant:ident = $name:literal => $model:ty, )*) => {
        /// A wall model's name (`boundary.model = "..."`).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
        pub enum BoundaryModel {
            $( $(#[$doc])* #[serde(rename = $name)] $variant, )*
        }

        /// The chosen model with its own table: the scene's `[boundary]` section.
        #[derive(Clone, Debug, Deserialize, Serialize)]
        #[serde(tag = "model")]
        pub enum ModelChoice {
            $( #[serde(rename = $name)] $variant($model), )*
        }

        /// Every model, in the order `compare-boundaries` runs them.
        pub const MODELS: &[ModelSpec] = &[
            $( ModelSpec { model: BoundaryModel::$variant, name: $name, caps: <$model as WallModel>::CAPS }, )*
        ];

        impl ModelChoice {
            pub fn model(&self) -> BoundaryModel {
                match self {
                    $( ModelChoice::$variant(_) => BoundaryModel::$variant, )*
                }
            }

            /// The model with its defaults (no table).
            pub fn of(model: BoundaryModel) -> ModelChoice {
                match model {
                    $( BoundaryModel::$variant => ModelChoice::$variant(<$model>::default()), )*
                }
            }

            /// Build the walls: the model's own [`WallModel::build`].
            pub fn build(&self, ctx: &WallContext<'_>, parts: &mut Particles<2>) -> crate::Result<Walls> {
                match self {
                    $( ModelChoice::$variant(m) => m.build(ctx, parts), )*
                }
            }
        }
    };
}

registry! {
    /// The dissertation's functional wall (5.1.6).
    Catenary = "catenary" => catenary_wall::CatenaryWall,
    /// Lennard-Jones repulsive wall particles (5.4, Monaghan 1994).
    LennardJones = "lennard-jones" => lennard_jones::LennardJonesWall,
    /// Monaghan & Kos 2001 (5.1–5.2), the published form with SPEC §5's points settled.
    MonaghanKos = "monaghan-kos" => monaghan_kos::MonaghanKos,
    /// Monaghan 2005 (5.3), the published scaling.
    Monaghan2005 = "monaghan-2005" => monaghan_2005::Monaghan2005,
    /// Dynamic boundary particles (5.1.4, Dalrymple & Knio 2000; Crespo et al. 2007).
    Dynamic = "dynamic" => dynamic::DynamicWall,
    /// Confinement by reflection (5.1.5).
    Geometric = "geometric" => geometric::GeometricWall,
    /// Mirror (ghost) particles (5.1.2, Libersky): straight walls.
    Ghost = "ghost" => ghost::GhostWall,
    /// Local point-symmetric mirroring (5.1.3, Ferrari et al. 2009): straight or curved walls.
    Ferrari = "ferrari" => ferrari::FerrariWall,
    /// (5.1–5.2) as printed. Verification only.
    MonaghanKosPrinted = "monaghan-kos-printed" => monaghan_kos::MonaghanKosPrinted,
    /// (5.3) as printed (β∇W, β = 0.01c). Verification only.
    Monaghan2005Printed = "monaghan-2005-printed" => monaghan_2005::Monaghan2005Printed,
    /// No walls (free or periodic flows).
    #[default]
    None = "none" => no_walls::NoWalls,
}

impl Default for ModelChoice {
    fn default() -> Self {
        ModelChoice::of(BoundaryModel::None)
    }
}

impl ModelChoice {
    /// This choice switched to `model`, keeping each of its tables that `model` also takes
    /// (the Lennard-Jones law when going from `lennard-jones` to `catenary`), dropping the rest.
    pub fn switched(&self, model: BoundaryModel) -> ModelChoice {
        let Ok(toml::Value::Table(mine)) = toml::Value::try_from(self) else {
            return ModelChoice::of(model);
        };
        let mut keep = toml::Table::new();
        keep.insert("model".into(), toml::Value::String(spec(model).name.into()));
        for (k, v) in mine.iter().filter(|(k, _)| k.as_str() != "model") {
            let mut trial = keep.clone();
            trial.insert(k.clone(), v.clone());
            if toml::Value::Table(trial.clone())
                .try_into::<ModelChoice>()
                .is_ok()
            {
                keep = trial;
            }
        }
        toml::Value::Table(keep)
            .try_into()
            .unwrap_or_else(|_| ModelChoice::of(model))
    }
}

/// The shape of the walls, separate from the model acting through them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallGeometry {
    /// The faces of the `[domain]` box.
    #[default]
    Box,
    /// The 2nP-catenary well of `[boundary.catenary]`.
    Catenary,
}

/// A model's registry line.
#[derive(Clone, Copy, Debug)]
pub struct ModelSpec {
    pub model: BoundaryModel,
    /// The scene's name (`boundary.model = "..."`).
    pub name: &'static str,
    /// What it is and supports (from its file).
    pub caps: Capabilities,
}

/// The registry line of a model.
pub fn spec(model: BoundaryModel) -> &'static ModelSpec {
    MODELS
        .iter()
        .find(|m| m.model == model)
        .unwrap_or(&MODELS[MODELS.len() - 1])
}

/// The registry line of a scene name (`boundary.model = "..."`).
pub fn by_name(name: &str) -> Option<&'static ModelSpec> {
    MODELS.iter().find(|m| m.name == name)
}

impl ModelSpec {
    /// `None` where the model applies to the geometry, else why not.
    pub fn refusal(&self, geometry: WallGeometry) -> Option<&'static str> {
        match geometry {
            WallGeometry::Box => self.caps.box_walls,
            WallGeometry::Catenary => self.caps.catenary_walls,
        }
    }
}

/// The models `compare-boundaries` runs on a geometry, in registry order.
pub fn applicable(geometry: WallGeometry) -> Vec<&'static str> {
    MODELS
        .iter()
        .filter(|m| m.caps.compared && m.refusal(geometry).is_none())
        .map(|m| m.name)
        .collect()
}

/// The compared models that do not apply to a geometry, and why.
pub fn not_applicable(geometry: WallGeometry) -> Vec<(&'static str, &'static str)> {
    MODELS
        .iter()
        .filter(|m| m.caps.compared)
        .filter_map(|m| m.refusal(geometry).map(|why| (m.name, why)))
        .collect()
}

/// The wall models as a Markdown table (`verisph boundaries`): each model's scene name, its
/// equations and reference, how it acts on the fluid, where it applies (box, catenary, implicit
/// mode) and its own table.
pub fn describe() -> String {
    let mut s = String::from(
        "| model | equations, reference | acts through | box | catenary | implicit mode | table |\n|---|---|---|---|---|---|---|\n",
    );
    for m in MODELS {
        let c = &m.caps;
        let yes = |r: Option<&str>| r.map_or("yes".to_string(), |why| format!("no: {why}"));
        s.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            m.name,
            c.reference,
            c.acts_through,
            yes(c.box_walls),
            yes(c.catenary_walls),
            c.implicit.unwrap_or("refused at load"),
            c.table
                .map_or("—".to_string(), |t| format!("`[boundary.{t}]`")),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every model on both geometries, through the scene validation: a scene of the geometry
    /// with its model switched as `compare-boundaries` switches it is valid where the registry says the model applies and is refused,
    /// naming the reason, where it does not (the catenary well with no walls, the ghost images
    /// on the curve); and the printed pressure forms with each. (Shard 9/10 of src/boundary
    /// missed the deletion of `none`'s catenary refusal: no test loaded the well without walls.)
    #[test]
    fn each_model_loads_or_is_refused_on_each_geometry_as_the_registry_says() {
        let mut refused = Vec::new();
        for m in MODELS {
            for (scene, geometry) in [
                ("dam-break", WallGeometry::Box),
                ("catenary-n4", WallGeometry::Catenary),
            ] {
                let (mut sc, src) = crate::scene::Scene::load(scene, &[]).unwrap();
                sc.boundary.choice = sc.boundary.choice.switched(m.model);
                match (m.refusal(geometry), sc.validate(&src)) {
                    (None, Ok(_)) => {}
                    (Some(why), Err(e)) => {
                        let e = e.to_string();
                        println!("{} on {scene}: {e}", m.name);
                        assert!(e.contains(why), "{}: {e}", m.name);
                        refused.push((m.name, scene));
                    }
                    (None, Err(e)) => panic!("{} on {scene} refused: {e}", m.name),
                    (Some(why), Ok(_)) => panic!("{} on {scene} loaded ({why})", m.name),
                }
            }
        }
        // Independently of the registry: the catenary's own force needs its curve, the ghost
        // images need straight walls, and the well needs walls; everything else applies to both.
        assert_eq!(
            refused,
            [
                ("catenary", "dam-break"),
                ("ghost", "catenary-n4"),
                ("none", "catenary-n4")
            ]
        );
        // The printed pressure form (2.42) is refused with the mirror images (they are summed
        // with the symmetric form only) and accepted with every other model on the box.
        // (Shard 9/10 of src/boundary missed the deletion of Ferrari's
        // `printed_pressure_forms: false`.)
        let mut printed_refused = Vec::new();
        for m in MODELS
            .iter()
            .filter(|m| m.refusal(WallGeometry::Box).is_none())
        {
            let (mut sc, src) = crate::scene::Scene::load("dam-break", &[]).unwrap();
            sc.boundary.choice = sc.boundary.choice.switched(m.model);
            sc.physics.pressure = crate::physics::PressureFormName::Printed242;
            if let Err(e) = sc.validate(&src) {
                assert!(
                    e.to_string().contains("symmetric pressure form"),
                    "{}: {e}",
                    m.name
                );
                printed_refused.push(m.name);
            }
        }
        assert_eq!(printed_refused, ["ghost", "ferrari"]);
    }

    /// `verisph boundaries` lists every model with its reference and how it acts (each model
    /// states both), and the geometries each applies to.
    #[test]
    fn every_model_is_described_with_its_reference_and_action() {
        let table = describe();
        print!("{table}");
        for m in MODELS {
            let line = table
                .lines()
                .find(|l| l.starts_with(&format!("| `{}` |", m.name)))
                .unwrap_or_else(|| panic!("{} missing", m.name));
            assert!(
                !m.caps.reference.is_empty() && line.contains(m.caps.reference),
                "{}: no reference",
                m.name
            );
            assert!(
                !m.caps.acts_through.is_empty() && line.contains(m.caps.acts_through),
                "{}: no action",
                m.name
            );
        }
        let ghost = table
            .lines()
            .find(|l| l.starts_with("| `ghost` |"))
            .unwrap();
        assert!(
            ghost.contains("no: "),
            "ghost is refused on the catenary: {ghost}"
        );
    }

    /// Every model has exactly one line, and the lines' names are the scene's names.
    #[test]
    fn one_line_per_model_with_the_scene_name() {
        for m in MODELS {
            assert_eq!(
                MODELS.iter().filter(|n| n.model == m.model).count(),
                1,
                "{}",
                m.name
            );
            let parsed: BoundaryModel =
                serde_json::from_str(&format!("\"{}\"", m.name)).expect("a scene name");
            assert_eq!(parsed, m.model, "{}", m.name);
        }
        assert_eq!(MODELS.len(), 11);
    }

    /// The models compare-boundaries runs, per geometry (the lists it ran before the registry,
    /// in the same order, so the penetration matrix and its figures are unchanged).
    #[test]
    fn compared_models_per_geometry() {
        let printed = ["monaghan-kos-printed", "monaghan-2005-printed"];
        let mut boxed = vec!["lennard-jones", "monaghan-kos", "monaghan-2005", "dynamic"];
        boxed.extend(["geometric", "ghost", "ferrari"]);
        boxed.extend(printed);
        assert_eq!(applicable(WallGeometry::Box), boxed);
        let mut well = vec!["catenary", "lennard-jones", "monaghan-kos", "monaghan-2005"];
        well.extend(["dynamic", "geometric", "ferrari"]);
        well.extend(printed);
        assert_eq!(applicable(WallGeometry::Catenary), well);
        assert_eq!(
            not_applicable(WallGeometry::Box),
            vec![(
                "catenary",
                catenary_wall::CatenaryWall::CAPS.box_walls.unwrap()
            )]
        );
        assert_eq!(
            not_applicable(WallGeometry::Catenary),
            vec![("ghost", ghost::STRAIGHT_ONLY)]
        );
    }
}

#[cfg(test)]
mod choice {
    use super::*;

    fn parse(text: &str) -> Result<ModelChoice, String> {
        toml::from_str::<ModelChoice>(text).map_err(|e| e.to_string())
    }

    /// The chosen model's table is read; another model's table is an error by construction.
    #[test]
    fn a_table_of_another_model_is_refused() {
        let lj = parse("model = \"lennard-jones\"\n[lennard-jones]\np1 = 12\n").unwrap();
        match &lj {
            ModelChoice::LennardJones(m) => assert_eq!(m.lennard_jones.as_ref().unwrap().p1, 12.0),
            other => panic!("{other:?}"),
        }
        let e = parse("model = \"lennard-jones\"\n[dynamic]\nlayers = 1\n").unwrap_err();
        assert!(e.contains("unknown field `dynamic`"), "{e}");
        let e = parse("model = \"none\"\n[ghost]\n").unwrap_err();
        assert!(e.contains("unknown field `ghost`"), "{e}");
        // Switching keeps the tables the new model takes.
        let cat = lj.switched(BoundaryModel::Catenary);
        match &cat {
            ModelChoice::Catenary(m) => assert_eq!(m.lennard_jones.as_ref().unwrap().p1, 12.0),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            lj.switched(BoundaryModel::Dynamic),
            ModelChoice::Dynamic(dynamic::DynamicWall { dynamic: None })
        ));
    }
}

#[cfg(test)]
mod build {
    use super::*;
    use crate::kernel::KernelName;
    use crate::physics::{ArtificialViscosity, PairParams, Tait, ViscositySign};

    /// The table each model's capabilities name is the one its scene section accepts, and the
    /// tables of the other models are refused: the load error's "belongs to" list is read
    /// from `Capabilities::table`. The tables are listed here, not read from the registry (the
    /// scene format's sections: the Lennard-Jones law of `lennard-jones` and `catenary`, the
    /// dynamic wall's layers and pressure, the ghost wall's slip), so a model whose declared
    /// table went missing fails. (Shard 9/10 of src/boundary missed the deletion of ghost's
    /// `table`: the list came from the registry itself.)
    #[test]
    fn each_model_accepts_exactly_the_table_it_declares() {
        let owners = [
            ("lennard-jones", &["lennard-jones", "catenary"][..]),
            ("dynamic", &["dynamic"][..]),
            ("ghost", &["ghost"][..]),
        ];
        let tables: Vec<&str> = owners.iter().map(|o| o.0).collect();
        for m in MODELS {
            let want = owners
                .iter()
                .find(|(_, who)| who.contains(&m.name))
                .map(|o| o.0);
            assert_eq!(m.caps.table, want, "{}", m.name);
        }
        for m in MODELS {
            for t in &tables {
                let text = format!("model = \"{}\"\n[{t}]\n", m.name);
                let ok = toml::from_str::<ModelChoice>(&text).is_ok();
                assert_eq!(
                    ok,
                    m.caps.table == Some(*t),
                    "{} with [{t}] (declares {:?})",
                    m.name,
                    m.caps.table
                );
            }
        }
    }

    /// Every model builds on a small box (the catenary model on the n = 4 well), and the walls
    /// it returns carry its registry name and a search domain that contains the tank.
    #[test]
    fn every_model_builds_walls_with_its_registry_name() {
        let well = crate::geometry::catenary::CatenarySpec {
            alpha: 1.0,
            beta: 1.0,
            n: 4,
            height: 1.2818,
            spacing: None,
            sampling: crate::geometry::catenary::Sampling::ArcLength,
        };
        for m in MODELS {
            let catenary = m.refusal(WallGeometry::Box).is_some();
            let (lo, hi) = if catenary {
                ([-1.1, 0.0], [1.1, 1.3])
            } else {
                ([0.0, 0.0], [1.0, 0.5])
            };
            let ctx = WallContext {
                gravity: [0.0, -9.81],
                lo,
                hi,
                open_top: false,
                periodic: [false; 2],
                dx: 0.05,
                h: 0.065,
                support: 0.13,
                kernel: KernelName::CubicSpline,
                g: 9.81,
                eos: Tait::new(1000.0, 20.0, 7.0),
                top: 0.3,
                bottom: 0.025,
                hydrostatic_level: 0.3,
                catenary: catenary.then_some(&well),
                pair: PairParams {
                    h: 0.065,
                    eta2: 0.01 * 0.065 * 0.065,
                    av: ArtificialViscosity {
                        alpha: 0.0,
                        beta: 0.0,
                        sign: ViscositySign::Dissipative,
                    },
                    nu: 0.0,
                },
                artificial_viscosity: false,
                laminar_viscosity: false,
            };
            let mut parts = crate::particles::Particles::<2>::default();
            let walls = ModelChoice::of(m.model)
                .build(&ctx, &mut parts)
                .unwrap_or_else(|e| panic!("{}: {e}", m.name));
            assert_eq!(walls.boundary.name(), m.name);
            let d = &walls.domain;
            assert!(
                (0..2).all(|a| d.lo[a] <= lo[a] && d.hi[a] >= hi[a]),
                "{}: domain {:?}–{:?} does not contain the tank",
                m.name,
                d.lo,
                d.hi
            );
            // And not much more: the grid covers the tank, the wall particles' layers (at most
            // ⌈R/dx⌉ dx ≤ R + dx by default) and two support radii beyond, so that a particle
            // pushed through a wall is still searched until the guard reports it, and a
            // particle that leaves that margin stops the run. (Shard 9/10 of src/boundary
            // missed 2R → 2 + R in the normal-force walls' margin: only containment was checked.)
            let margin = (0..2)
                .map(|a| (lo[a] - d.lo[a]).max(d.hi[a] - hi[a]))
                .fold(0.0, f64::max);
            println!("{}: search margin {margin:.3} m", m.name);
            assert!(
                margin <= 3.0 * ctx.support + ctx.dx + 1e-12,
                "{}: margin {margin} m",
                m.name
            );
            // The dynamic wall's particles start in hydrostatic balance with the fluid beside
            // them: ρ = Tait⁻¹(ρ0 g (level − y)) below the level, ρ0 above. (The boundary sample
            // at shard 3/7 missed ρ0 g → ρ0/g there: no test read the wall's densities.)
            if m.model == BoundaryModel::Dynamic {
                let mut below = 0;
                for (x, &rho) in parts.position.iter().zip(&parts.density) {
                    let want = if x[1] < ctx.hydrostatic_level {
                        below += 1;
                        ctx.eos
                            .density(1000.0 * 9.81 * (ctx.hydrostatic_level - x[1]))
                    } else {
                        1000.0
                    };
                    assert!(
                        (rho - want).abs() <= 1e-12 * want,
                        "at {x:?}: ρ {rho}, want {want}"
                    );
                }
                println!(
                    "dynamic: {below} wall particles below the level, ρ up to {:.4}",
                    parts.density.iter().fold(0.0f64, |a, &b| a.max(b))
                );
                assert!(below > 0);
            }
            // Only the dynamic model adds wall particles.
            assert_eq!(
                !parts.is_empty(),
                m.model == BoundaryModel::Dynamic,
                "{}",
                m.name
            );
        }
    }
}
