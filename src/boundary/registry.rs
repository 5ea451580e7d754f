//! The one registry of wall models (dissertation ch. 5): each model's name, equation and
//! reference, and what it supports — the wall geometries, the implicit mode, the printed
//! pressure forms — and how it acts in the pair sums. Scene validation, `compare-boundaries`
//! (which models it runs, which it lists as not applicable and why) and `compare` read this
//! table, so a model's capabilities are declared once.
//!
//! Adding a model: its file under `src/boundary/` (the [`super::Boundary`] it builds), a variant
//! of [`BoundaryModel`], its line in [`MODELS`], and its arm in `sim/setup.rs`'s `build` (the
//! scene's `[boundary.<model>]` table, when it has one, in `scene/mod.rs`).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryModel {
    /// No walls (free or periodic flows).
    #[default]
    None,
    /// Lennard-Jones repulsive wall particles (5.4, Monaghan 1994).
    LennardJones,
    /// Dynamic boundary particles (5.1.4, Dalrymple & Knio 2000; Crespo et al. 2007).
    Dynamic,
    /// The dissertation's functional wall (5.1.6): wall points on the catenary, each pushing
    /// fluid within r0 along its Frenet normal η with the Lennard-Jones magnitude.
    Catenary,
    /// Monaghan & Kos 2001 (5.1–5.2), the published form with SPEC §5's points settled.
    MonaghanKos,
    /// (5.1–5.2) as printed. Verification only.
    MonaghanKosPrinted,
    /// Monaghan 2005 (5.3), the published scaling.
    #[serde(rename = "monaghan-2005")]
    Monaghan2005,
    /// (5.3) as printed (β∇W, β = 0.01c). Verification only.
    #[serde(rename = "monaghan-2005-printed")]
    Monaghan2005Printed,
    /// Confinement by reflection (5.1.5).
    Geometric,
    /// Mirror (ghost) particles (5.1.2, Libersky): straight walls.
    Ghost,
    /// Local point-symmetric mirroring (5.1.3, Ferrari et al. 2009): straight or curved walls.
    Ferrari,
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

/// What a model is and supports.
#[derive(Clone, Copy, Debug)]
pub struct ModelSpec {
    pub model: BoundaryModel,
    /// The scene's name (`boundary.model = "..."`).
    pub name: &'static str,
    /// Equation number and reference.
    pub reference: &'static str,
    /// How it acts on the fluid.
    pub acts_through: &'static str,
    /// `None` where the model applies to the box's faces, else why not.
    pub box_walls: Option<&'static str>,
    /// `None` where the model applies to the catenary well, else why not.
    pub catenary_walls: Option<&'static str>,
    /// How it acts in implicit mode (`integrator.scheme = "isph"`), `None` where refused.
    pub implicit: Option<&'static str>,
    /// Its PPE rows keep the matrix symmetric (with the Cleary–Monaghan Laplacian): CG applies.
    pub symmetric_ppe: bool,
    /// Takes the `[boundary.lennard-jones]` table (its repulsive law).
    pub lennard_jones_table: bool,
    /// Run by `compare-boundaries` (every model but `none`).
    pub compared: bool,
}

const STRAIGHT_ONLY: &str =
    "mirrors across straight walls; the catenary is curved (ferrari mirrors locally)";
const CATENARY_ONLY: &str =
    "acts through the catenary's Frenet normals: needs the catenary geometry";

/// Every model, in the order `compare-boundaries` runs them.
pub const MODELS: &[ModelSpec] = &[
    ModelSpec {
        model: BoundaryModel::Catenary,
        name: "catenary",
        reference: "5.1.6 (5.14–5.15), the dissertation's 2nP-catenary wall",
        acts_through: "wall points on the curve, force along the Frenet normal with the Lennard-Jones magnitude",
        box_walls: Some(CATENARY_ONLY),
        catenary_walls: None,
        implicit: Some("its Frenet frame as a local mirror (images), no force"),
        symmetric_ppe: false,
        lennard_jones_table: true,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::LennardJones,
        name: "lennard-jones",
        reference: "(5.4), Monaghan 1994",
        acts_through: "a repulsive force from wall points",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: true,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::MonaghanKos,
        name: "monaghan-kos",
        reference: "(5.1–5.2), Monaghan & Kos 2001",
        acts_through: "a normal force from wall points",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Monaghan2005,
        name: "monaghan-2005",
        reference: "(5.3), Monaghan 2005",
        acts_through: "a normal force from wall points",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Dynamic,
        name: "dynamic",
        reference: "5.1.4, Dalrymple & Knio 2000, Crespo et al. 2007",
        acts_through: "wall particles in the pair sums (continuity and EOS)",
        box_walls: None,
        catenary_walls: None,
        implicit: Some("wall rows extrapolating the fluid pressure (Adami et al. 2012)"),
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Geometric,
        name: "geometric",
        reference: "5.1.5",
        acts_through: "reflection of a particle that crossed the wall",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Ghost,
        name: "ghost",
        reference: "5.1.2, Libersky & Petschek 1991",
        acts_through: "mirror images of the fluid neighbours (a second source of pairs)",
        box_walls: None,
        catenary_walls: Some(STRAIGHT_ONLY),
        implicit: Some("mirror images with hydrostatic pressures (Neumann)"),
        symmetric_ppe: true,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Ferrari,
        name: "ferrari",
        reference: "5.1.3, Ferrari et al. 2009",
        acts_through: "local mirror images across the tangent line (a second source of pairs)",
        box_walls: None,
        catenary_walls: None,
        implicit: Some("local mirror images with hydrostatic pressures (Neumann)"),
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::MonaghanKosPrinted,
        name: "monaghan-kos-printed",
        reference: "(5.1–5.2) as printed (verification only)",
        acts_through: "a normal force from wall points",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::Monaghan2005Printed,
        name: "monaghan-2005-printed",
        reference: "(5.3) as printed (verification only)",
        acts_through: "a normal force from wall points",
        box_walls: None,
        catenary_walls: None,
        implicit: None,
        symmetric_ppe: false,
        lennard_jones_table: false,
        compared: true,
    },
    ModelSpec {
        model: BoundaryModel::None,
        name: "none",
        reference: "no walls (free or periodic flows)",
        acts_through: "nothing",
        box_walls: None,
        catenary_walls: Some("the catenary geometry needs a wall model"),
        implicit: Some("no wall rows"),
        symmetric_ppe: true,
        lennard_jones_table: false,
        compared: false,
    },
];

/// The registry line of a model.
pub fn spec(model: BoundaryModel) -> &'static ModelSpec {
    MODELS
        .iter()
        .find(|m| m.model == model)
        .unwrap_or(&MODELS[MODELS.len() - 1])
}

impl ModelSpec {
    /// `None` where the model applies to the geometry, else why not.
    pub fn refusal(&self, geometry: WallGeometry) -> Option<&'static str> {
        match geometry {
            WallGeometry::Box => self.box_walls,
            WallGeometry::Catenary => self.catenary_walls,
        }
    }
}

/// The models `compare-boundaries` runs on a geometry, in registry order.
pub fn applicable(geometry: WallGeometry) -> Vec<&'static str> {
    MODELS
        .iter()
        .filter(|m| m.compared && m.refusal(geometry).is_none())
        .map(|m| m.name)
        .collect()
}

/// The compared models that do not apply to a geometry, and why.
pub fn not_applicable(geometry: WallGeometry) -> Vec<(&'static str, &'static str)> {
    MODELS
        .iter()
        .filter(|m| m.compared)
        .filter_map(|m| m.refusal(geometry).map(|why| (m.name, why)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
            vec![("catenary", CATENARY_ONLY)]
        );
        assert_eq!(
            not_applicable(WallGeometry::Catenary),
            vec![("ghost", STRAIGHT_ONLY)]
        );
    }
}
