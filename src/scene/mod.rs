//! Scenes: TOML files describing one run (schema in `scenes/README.md`).
//!
//! A scene is parsed with `deny_unknown_fields` (so a misspelt key is an error with its line),
//! then validated: out-of-range values and inconsistent choices are refused at load with the
//! file, line, field and reason. Built-in scenes are embedded in the binary.

pub mod expr;

use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::physics::{PressureFormName, ViscositySign};
use serde::{Deserialize, Serialize};

/// The built-in scenes (name, TOML text).
pub const BUILTIN: &[(&str, &str)] = &[
    ("dam-break", include_str!("../../scenes/dam-break.toml")),
    ("buchner", include_str!("../../scenes/buchner.toml")),
    (
        "dam-break-square",
        include_str!("../../scenes/dam-break-square.toml"),
    ),
    (
        "dam-break-dynamic",
        include_str!("../../scenes/dam-break-dynamic.toml"),
    ),
    (
        "hydrostatic-tank",
        include_str!("../../scenes/hydrostatic-tank.toml"),
    ),
    ("still-water", include_str!("../../scenes/still-water.toml")),
    (
        "taylor-green",
        include_str!("../../scenes/taylor-green.toml"),
    ),
    (
        "rotating-patch",
        include_str!("../../scenes/rotating-patch.toml"),
    ),
    ("free-patch", include_str!("../../scenes/free-patch.toml")),
    ("impact", include_str!("../../scenes/impact.toml")),
    ("catenary-n4", include_str!("../../scenes/catenary-n4.toml")),
    (
        "catenary-n36",
        include_str!("../../scenes/catenary-n36.toml"),
    ),
    (
        "catenary-n36-middle",
        include_str!("../../scenes/catenary-n36-middle.toml"),
    ),
    (
        "elliptical-drop",
        include_str!("../../scenes/elliptical-drop.toml"),
    ),
];

/// The scene `verisph run` uses without arguments.
pub const DEFAULT_SCENE: &str = "catenary-n36";

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default = "two")]
    pub dimension: usize,
    pub domain: DomainSpec,
    pub fluid: FluidSpec,
    pub particles: ParticleSpec,
    #[serde(rename = "block")]
    pub blocks: Vec<BlockSpec>,
    #[serde(default)]
    pub physics: PhysicsSpec,
    #[serde(default)]
    pub boundary: BoundarySpec,
    #[serde(default)]
    pub integrator: IntegratorSpec,
    pub time: TimeSpec,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default)]
    pub guard: GuardSpec,
    /// Point sensors ([`crate::probes`]).
    #[serde(default, rename = "probe", skip_serializing_if = "Vec::is_empty")]
    pub probes: Vec<crate::probes::ProbeSpec>,
    /// Free-surface gauges ([`crate::probes`]).
    #[serde(default, rename = "gauge", skip_serializing_if = "Vec::is_empty")]
    pub gauges: Vec<crate::probes::GaugeSpec>,
    /// Dimensions the validation cases read (column width a, n², …); free-form numbers.
    #[serde(default)]
    pub reference: toml::Table,
    /// Where each `[[block]]` starts (`file:line`), for the set-up's errors; filled by
    /// [`Scene::parse`], empty for a scene built in code.
    #[serde(skip)]
    pub block_origins: Vec<String>,
}

fn two() -> usize {
    2
}

/// The tank (for wall models) or the periodic box.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    #[serde(default)]
    pub periodic: Vec<bool>,
    /// An open-topped tank: the walls leave the top face open, and a fluid particle that
    /// rises above `hi[1]` is removed and counted (its mass and energy go to the ledger's
    /// outflow) instead of stopping the run — DualSPHysics' "excluded" particles. Dynamic
    /// walls (or none), explicit schemes. Default false.
    #[serde(default)]
    pub open_top: bool,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density ρ0 [kg/m³].
    #[serde(default = "rho0")]
    pub rho0: f64,
    /// Numerical sound speed c0 [m/s]; should be ≥ 10 max|v| (weak compressibility).
    pub c0: f64,
    /// Tait exponent γ.
    #[serde(default = "gamma")]
    pub gamma: f64,
    /// Background pressure p_b added to the Tait pressure (Morris et al. 1997; Adami et al.
    /// 2013): regularises confined and periodic flows against tensile clumping. Not for free
    /// surfaces (the surface would feel p_b). Default 0.
    #[serde(default)]
    pub background_pressure: f64,
}

fn rho0() -> f64 {
    1000.0
}
fn gamma() -> f64 {
    7.0
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Initial particle spacing.
    pub dx: f64,
    pub kernel: KernelName,
    /// h/dx.
    pub h_dx: f64,
    /// Sort the fluid particles by cell every this many steps (0: keep the lattice order);
    /// explicit schemes only ([`crate::sim::reorder`]).
    #[serde(default = "reorder_every")]
    pub reorder: u64,
}

/// The default of `particles.reorder`, in steps ([`crate::sim::reorder`] says why).
pub const REORDER_EVERY: u64 = 100;

fn reorder_every() -> u64 {
    REORDER_EVERY
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// Every lattice node in `[lo, hi]`.
    Rectangle,
    /// Every lattice node in `[lo, hi]` where `region` (a condition in x, y) holds.
    Region,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BlockSpec {
    pub shape: Shape,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Condition for `shape = "region"`, e.g. `"x*x + y*y <= 1"`.
    #[serde(default)]
    pub region: Option<String>,
    /// Initial velocity components as expressions in x, y (default at rest).
    #[serde(default)]
    pub velocity: Vec<String>,
    /// Start from the hydrostatic density ρ(P = ρ0 g (y_top − y)) of this block.
    #[serde(default)]
    pub hydrostatic: bool,
    /// Initial pressure as an expression in x, y; the density follows from the EOS.
    #[serde(default)]
    pub pressure: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DensityMode {
    /// ρ_i = Σ_j m_j W_ij every step.
    Summation,
    /// dρ_i/dt = Σ_j m_j v_ij·∇_i W_ij, integrated.
    #[default]
    Continuity,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    #[serde(default)]
    pub density: DensityMode,
    #[serde(default = "symmetric")]
    pub pressure: PressureFormName,
    /// Gravity vector (default none).
    #[serde(default)]
    pub gravity: Vec<f64>,
    #[serde(default)]
    pub artificial_viscosity: Option<ArtificialViscositySpec>,
    #[serde(default)]
    pub laminar_viscosity: Option<LaminarViscositySpec>,
    /// XSPH ε (Monaghan 1989); off when absent.
    #[serde(default)]
    pub xsph: Option<f64>,
    /// Variable smoothing length with grad-h terms (2.36–2.40); off by default.
    #[serde(default)]
    pub variable_h: bool,
    /// The grad-h term's ∂h/∂ρ: `correct` (−h/(dρ)) or `printed-2.38` (−h/ρ; verification).
    #[serde(default)]
    pub grad_h: crate::physics::GradHForm,
    /// Density diffusion in the continuity equation (off when absent).
    #[serde(default)]
    pub density_diffusion: Option<DensityDiffusionSpec>,
    /// Negative fluid pressure: `allow` (plain Tait) or `clamp` (P evaluated at max(ρ, ρ0),
    /// Hughes & Graham 2010; PySPH's `hg_correction`), which keeps free surfaces from tensile
    /// blow-up when the continuity equation's truncated-support error lowers their density.
    #[serde(default)]
    pub negative_pressure: NegativePressure,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum NegativePressure {
    #[default]
    Allow,
    Clamp,
}

fn symmetric() -> PressureFormName {
    PressureFormName::Symmetric
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        PhysicsSpec {
            density: DensityMode::Continuity,
            pressure: PressureFormName::Symmetric,
            gravity: Vec::new(),
            artificial_viscosity: None,
            laminar_viscosity: None,
            xsph: None,
            variable_h: false,
            grad_h: Default::default(),
            density_diffusion: None,
            negative_pressure: NegativePressure::Allow,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialViscositySpec {
    pub alpha: f64,
    #[serde(default)]
    pub beta: f64,
    #[serde(default)]
    pub sign: ViscositySign,
}

/// Which density-diffusion term (the δ-term of the continuity equation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DensityDiffusionModel {
    /// Molteni & Colagrossi 2009: the Laplacian of ρ.
    MolteniColagrossi,
    /// Antuono et al. 2010 (δ-SPH): less the renormalised density gradient.
    Antuono,
    /// Fourtakas et al. 2019 (DualSPHysics' DDT2): less the hydrostatic density difference.
    Fourtakas,
}

/// `physics.density_diffusion = { model = "...", delta = 0.1 }`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DensityDiffusionSpec {
    pub model: DensityDiffusionModel,
    /// δ (default 0.1, the value of Molteni & Colagrossi, Antuono et al. and DualSPHysics).
    #[serde(default = "delta_default")]
    pub delta: f64,
}

fn delta_default() -> f64 {
    0.1
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LaminarViscositySpec {
    /// Kinematic viscosity ν [m²/s].
    pub nu: f64,
}

pub use crate::boundary::registry::{BoundaryModel, WallGeometry};

pub use crate::geometry::catenary::CatenarySpec;

pub use crate::boundary::lennard_jones::LjForm;

pub use crate::boundary::dynamic::DynamicSpec;
pub use crate::boundary::ghost::{GhostSpec, GhostVelocity};
pub use crate::boundary::lennard_jones::LennardJonesSpec;
pub use crate::boundary::registry::ModelChoice;

/// The `[boundary]` section: the model with its own table (the tagged enum of the registry,
/// `model = "..."`), and the wall geometry with its table.
#[derive(Clone, Debug, Deserialize, Serialize, Default)]
pub struct BoundarySpec {
    #[serde(flatten)]
    pub choice: ModelChoice,
    #[serde(default)]
    pub geometry: WallGeometry,
    #[serde(default)]
    pub catenary: Option<CatenarySpec>,
}

impl BoundarySpec {
    pub fn model(&self) -> BoundaryModel {
        self.choice.model()
    }

    /// Whether the viscous terms skip the wall particles (`[boundary.dynamic] velocity =
    /// "free-slip"`); every other model keeps its own treatment.
    pub fn free_slip_particles(&self) -> bool {
        matches!(
            &self.choice,
            crate::boundary::registry::ModelChoice::Dynamic(m)
                if m.dynamic.as_ref().map(|d| d.velocity)
                    == Some(crate::boundary::dynamic::WallSlip::FreeSlip)
        )
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// (D.4–D.5): r += Δt v^n, v += Δt a^n.
    ForwardEuler,
    /// v += Δt a^n, then r += Δt v^(n+1).
    #[default]
    SymplecticEuler,
    /// Kick–drift–kick (velocity Verlet).
    Leapfrog,
    /// DualSPHysics' two-step Verlet (one evaluation per step; see `[integrator.verlet]`).
    Verlet,
    /// Incompressible SPH projection (App. C; Cummins & Rudman 1999): see `[integrator.isph]`.
    Isph,
}

/// The source of the pressure Poisson equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PpeSource {
    /// ∇·(∇P/ρ) = ∇·u*/Δt (C.1 with the sign corrected, SPEC §6).
    #[default]
    Divergence,
    /// (C.1) as printed: ∇·(∇P/ρ) = −∇·u*/Δt. Verification only.
    DivergencePrinted,
    /// ∇·(∇P/ρ) = (ρ_ref − ρ*)/(ρ_ref Δt²), ρ* = ρ_sum(1 − Δt ∇·u*) (Shao & Lo 2003) on the
    /// particles with a complete support, the divergence source on the others.
    DensityInvariant,
}

/// The linear solver of the pressure Poisson equation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PpeSolver {
    /// faer's sparse LU (symbolic factorisation reused while the pattern is unchanged).
    #[default]
    Lu,
    /// faer's BiCGSTAB with a Jacobi preconditioner.
    Bicgstab,
    /// faer's conjugate gradient with a Jacobi preconditioner (symmetric matrices only).
    Cg,
    /// BiCGSTAB preconditioned by the sparse LU factors of an earlier step's matrix (a lagged,
    /// or frozen, preconditioner: Knoll & Keyes 2004, §3.1): the step that factorises solves
    /// by LU; the next steps' matrices differ little (the particles move a fraction of a
    /// spacing per step), so BiCGSTAB with the old factors converges in a few iterations. The
    /// factors are renewed when the last pressure solve needed more than `refactor_iterations`
    /// iterations, when the particle count changes, or when BiCGSTAB does not converge.
    LaggedLu,
}

/// The PPE's Laplacian in implicit mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Laplacian {
    /// (C.1): the Cleary–Monaghan form, as the dissertation prints it (inconsistent for a
    /// linear pressure where the support is truncated: the still tank's surface row rises).
    ClearyMonaghan,
    /// (C.1) minus m_i·∇P_i (m_i = Σ_j c_ij x_ij, ∇P_i the corrected gradient): exact for a
    /// linear pressure where the support is truncated (the free surface), same sparsity.
    #[default]
    Corrected,
}

/// The pressure condition of the implicit mode at its free-surface particles (∇·r below
/// `free_surface`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SurfaceCondition {
    /// P = 0 at every free-surface particle (Dirichlet at the particle; Cummins & Rudman 1999,
    /// Lee et al. 2008).
    #[default]
    Dirichlet,
    /// Every fluid particle is an unknown. A free-surface particle's row takes the missing part
    /// of its kernel support at P = 0 (its diagonal raised to that of a full lattice support:
    /// the Dirichlet condition moved out from the particle to its missing neighbours, one
    /// spacing beyond it, as a finite-difference free surface puts P = 0 in the air cells next to
    /// the fluid, the first-order variant Gibou et al. 2002 set against their ghost-fluid condition) and no source (the truncated support's ∇·u* is
    /// inconsistent, O(|u|/h) off for a linear velocity): its pressure is the one its
    /// neighbours and the air around it give. P ≥ 0 on the surface by an active set (a surface
    /// particle solved to P < 0 is set to P = 0 and the system solved again). A front
    /// compressed against a wall then carries pressure over its particles instead of over the
    /// one in the corner.
    Extended,
}

/// Particle shifting in implicit mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Shifting {
    /// No shifting: pure divergence-free projection (the particles drift and cluster).
    None,
    /// Fickian shifting, δr = −D ∇C (Lind et al. 2012) with D = A h |u| Δt (Skillen et al.
    /// 2013); only the tangential part near the free surface.
    #[default]
    Fickian,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IsphSpec {
    #[serde(default)]
    pub source: PpeSource,
    #[serde(default)]
    pub solver: PpeSolver,
    /// Relative residual ‖b − AP‖/‖b‖ the solve must reach (checked on the true residual).
    #[serde(default = "ppe_tol")]
    pub tolerance: f64,
    #[serde(default = "ppe_iters")]
    pub max_iterations: usize,
    /// `solver = "lagged-lu"`: renew the LU factors after a pressure solve that took more than
    /// this many BiCGSTAB iterations.
    #[serde(default = "refactor_iterations")]
    pub refactor_iterations: usize,
    /// Free surface: ∇·r below this (2 in the interior of a 2D fluid; Lee et al. 2008 use 1.5).
    #[serde(default = "free_surface")]
    pub free_surface: f64,
    /// The pressure condition at the free-surface particles.
    #[serde(default)]
    pub surface: SurfaceCondition,
    /// α of the density-error term added to the divergence source, α (ρ0 − ρ_i)/(ρ0 Δt²) on
    /// the particles with a complete support (Asai et al. 2012; 0 = pure (C.1)).
    #[serde(default = "density_relaxation")]
    pub density_relaxation: f64,
    /// β of the volume correction: the positions move by δr = β ∇q/ρ0 where L q = (ρ_i −
    /// ρ0)/ρ0 with the PPE matrix L (a second right side; q = 0 on the free surface), which
    /// removes the fraction β of the interior density error without entering the pressure
    /// (0 = off).
    #[serde(default = "volume_correction")]
    pub volume_correction: f64,
    #[serde(default)]
    pub laplacian: Laplacian,
    #[serde(default)]
    pub shifting: Shifting,
    /// A in the shifting coefficient D = A h |u_i| Δt (Skillen et al. 2013 use 1–6).
    #[serde(default = "shifting_coefficient")]
    pub shifting_coefficient: f64,
}

impl Default for IsphSpec {
    fn default() -> Self {
        IsphSpec {
            source: PpeSource::default(),
            solver: PpeSolver::default(),
            tolerance: ppe_tol(),
            max_iterations: ppe_iters(),
            refactor_iterations: refactor_iterations(),
            free_surface: free_surface(),
            surface: SurfaceCondition::default(),
            density_relaxation: density_relaxation(),
            volume_correction: volume_correction(),
            laplacian: Laplacian::default(),
            shifting: Shifting::default(),
            shifting_coefficient: shifting_coefficient(),
        }
    }
}

fn ppe_tol() -> f64 {
    1e-9
}
fn ppe_iters() -> usize {
    2000
}
fn refactor_iterations() -> usize {
    20
}
fn free_surface() -> f64 {
    1.5
}
fn density_relaxation() -> f64 {
    0.0
}
fn volume_correction() -> f64 {
    0.5
}
fn shifting_coefficient() -> f64 {
    2.0
}

/// The `[integrator]` section: the scheme with its own table, a tagged enum (`scheme = "..."`),
/// so that an `[integrator.isph]` table under an explicit scheme is an unknown field by
/// construction.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "scheme", rename_all = "kebab-case")]
pub enum IntegratorSpec {
    ForwardEuler(ExplicitTable),
    SymplecticEuler(ExplicitTable),
    Leapfrog(ExplicitTable),
    Verlet(VerletTable),
    Isph(ImplicitTable),
}

/// The Verlet scheme's optional `[integrator.verlet]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VerletTable {
    #[serde(default)]
    pub verlet: Option<VerletSpec>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VerletSpec {
    /// Every `euler_every`-th step is an Euler step (DualSPHysics' `VerletSteps`, 40).
    #[serde(default = "verlet_euler_every")]
    pub euler_every: u32,
    /// How the fused pass evaluates a fluid–fluid pair: once for both particles (`half`, the
    /// default) or from each side (`two-sided`); the same rates to round-off
    /// ([`crate::physics::half`]).
    #[serde(default)]
    pub pairs: PairEvaluation,
}

/// `[integrator.verlet] pairs`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairEvaluation {
    #[default]
    Half,
    TwoSided,
}

/// Steps between the Euler steps of the Verlet scheme (DualSPHysics' `VerletSteps`).
pub const VERLET_EULER_EVERY: u32 = 40;

fn verlet_euler_every() -> u32 {
    VERLET_EULER_EVERY
}

/// An explicit scheme takes no table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitTable {}

/// The implicit mode's optional `[integrator.isph]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ImplicitTable {
    #[serde(default)]
    pub isph: Option<IsphSpec>,
}

impl Default for IntegratorSpec {
    fn default() -> Self {
        IntegratorSpec::of(Scheme::default())
    }
}

impl IntegratorSpec {
    /// A scheme with its defaults.
    pub fn of(scheme: Scheme) -> Self {
        match scheme {
            Scheme::ForwardEuler => IntegratorSpec::ForwardEuler(ExplicitTable {}),
            Scheme::SymplecticEuler => IntegratorSpec::SymplecticEuler(ExplicitTable {}),
            Scheme::Leapfrog => IntegratorSpec::Leapfrog(ExplicitTable {}),
            Scheme::Verlet => IntegratorSpec::Verlet(VerletTable::default()),
            Scheme::Isph => IntegratorSpec::Isph(ImplicitTable::default()),
        }
    }

    pub fn scheme(&self) -> Scheme {
        match self {
            IntegratorSpec::ForwardEuler(_) => Scheme::ForwardEuler,
            IntegratorSpec::SymplecticEuler(_) => Scheme::SymplecticEuler,
            IntegratorSpec::Leapfrog(_) => Scheme::Leapfrog,
            IntegratorSpec::Verlet(_) => Scheme::Verlet,
            IntegratorSpec::Isph(_) => Scheme::Isph,
        }
    }

    /// The `[integrator.isph]` table, when the scheme is `isph` and the scene gives one.
    pub fn isph(&self) -> Option<&IsphSpec> {
        match self {
            IntegratorSpec::Isph(t) => t.isph.as_ref(),
            _ => None,
        }
    }

    /// The Verlet scheme's Euler-step interval (its default under any other scheme).
    pub fn verlet_euler_every(&self) -> u32 {
        match self {
            IntegratorSpec::Verlet(VerletTable { verlet: Some(v) }) => v.euler_every,
            _ => verlet_euler_every(),
        }
    }

    /// Whether the Verlet scheme's fused pass evaluates each fluid–fluid pair once.
    pub fn half_pairs(&self) -> bool {
        match self {
            IntegratorSpec::Verlet(VerletTable { verlet: Some(v) }) => {
                v.pairs == PairEvaluation::Half
            }
            _ => true,
        }
    }

    /// This section switched to `scheme`, keeping the scheme's own table (`[integrator.isph]`,
    /// `[integrator.verlet]`) when the section already is of that scheme.
    pub fn switched(&self, scheme: Scheme) -> Self {
        match (scheme, self) {
            (Scheme::Isph, IntegratorSpec::Isph(t)) => IntegratorSpec::Isph(t.clone()),
            (Scheme::Verlet, IntegratorSpec::Verlet(t)) => IntegratorSpec::Verlet(t.clone()),
            _ => IntegratorSpec::of(scheme),
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    pub end: f64,
    /// Fixed time step; adaptive when absent.
    #[serde(default)]
    pub dt: Option<f64>,
    /// Courant coefficient: Δt ≤ C_cfl h/(c_max + |v|_max) (Monaghan 1992; Morris 1997).
    #[serde(default = "c_cfl")]
    pub cfl: f64,
    /// Force coefficient: Δt ≤ C_f √(h/|a|_max).
    #[serde(default = "c_cfl")]
    pub force: f64,
    /// Viscous coefficient: Δt ≤ C_ν h²/ν (Morris, Fox & Zhu 1997).
    #[serde(default = "c_visc")]
    pub viscous: f64,
}

fn c_cfl() -> f64 {
    0.25
}
fn c_visc() -> f64 {
    0.125
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output interval (frames and diagnostics rows) in simulated seconds; by default a
    /// twentieth of the run's time span (20 rows after the one at t = 0).
    #[serde(default)]
    pub every: Option<f64>,
    #[serde(default = "yes")]
    pub mcap: bool,
    #[serde(default = "yes")]
    pub vtk: bool,
}

fn yes() -> bool {
    true
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            every: None,
            mcap: true,
            vtk: true,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GuardSpec {
    /// Allowed ρ/ρ0 band for fluid particles.
    #[serde(default = "band")]
    pub density_band: Vec<f64>,
    /// Stop when the adaptive Δt falls below this fraction of the first Δt.
    #[serde(default = "collapse")]
    pub dt_collapse: f64,
    /// Stop at the first fluid particle that crosses a wall (default). When false, crossings
    /// are counted (`penetrations` of the run summary) and the particle is put back across the
    /// wall so that the run can go on: the boundary comparison measures leaks this way.
    #[serde(default = "yes")]
    pub stop_on_crossing: bool,
    /// Stop when the steps left to the end time at the current Δt exceed this (a Δt that no
    /// longer advances time, or settings that would run for days).
    #[serde(default = "max_steps")]
    pub max_steps: f64,
    /// Refuse a scene whose memory estimate exceeds the memory available.
    #[serde(default = "yes")]
    pub check_memory: bool,
}

fn max_steps() -> f64 {
    1e9
}
fn band() -> Vec<f64> {
    vec![0.5, 1.5]
}
fn collapse() -> f64 {
    1e-3
}

impl Default for GuardSpec {
    fn default() -> Self {
        GuardSpec {
            density_band: band(),
            dt_collapse: collapse(),
            stop_on_crossing: true,
            max_steps: max_steps(),
            check_memory: true,
        }
    }
}

/// The memory available to a new process (Linux: MemAvailable), if known.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The most frames a run writes (`output.every` against the end time).
pub const MAX_FRAMES: f64 = 1e6;

/// Where a scene came from, for error messages.
#[derive(Clone, Debug)]
pub struct Source {
    pub file: String,
    pub text: String,
}

impl Source {
    /// The 1-based line of `key` inside `[section]` (or at top level), if present.
    pub fn line_of(&self, section: &str, key: &str) -> Option<usize> {
        let mut in_section = section.is_empty();
        for (n, line) in self.text.lines().enumerate() {
            // A trailing comment (`[time]   # adaptive`) is not part of the header or key.
            let t = line.split('#').next().unwrap_or("").trim();
            if t.starts_with('[') {
                let name = t.trim_matches(|c| c == '[' || c == ']').trim();
                in_section = !t.starts_with("[[") && name == section;
                continue;
            }
            if in_section {
                if let Some((k, _)) = t.split_once('=') {
                    if k.trim() == key {
                        return Some(n + 1);
                    }
                }
            }
        }
        None
    }

    /// The 1-based line of the table header `[name]`, if present.
    pub fn line_of_table(&self, name: &str) -> Option<usize> {
        self.text
            .lines()
            .position(|line| {
                let t = line.split('#').next().unwrap_or("").trim();
                t.starts_with('[')
                    && !t.starts_with("[[")
                    && t.trim_matches(|c| c == '[' || c == ']').trim() == name
            })
            .map(|n| n + 1)
    }

    /// The line of `key` in the `k`-th (0-based) `[[section]]` table, or of the table's header.
    pub fn line_of_nth(&self, section: &str, k: usize, key: &str) -> Option<usize> {
        let mut seen = 0usize;
        let mut inside = false;
        let mut header = None;
        for (n, line) in self.text.lines().enumerate() {
            let t = line.split('#').next().unwrap_or("").trim();
            if t.starts_with('[') {
                let is_it = t.starts_with("[[")
                    && t.trim_matches(|c| c == '[' || c == ']').trim() == section;
                if inside && !is_it {
                    return header;
                }
                if is_it {
                    inside = seen == k;
                    if inside {
                        header = Some(n + 1);
                    }
                    seen += 1;
                } else {
                    inside = false;
                }
                continue;
            }
            if inside {
                if let Some((key_here, _)) = t.split_once('=') {
                    if key_here.trim() == key {
                        return Some(n + 1);
                    }
                }
            }
        }
        header
    }

    /// An error at `key` of the `k`-th `[[section]]` table, named `section k+1` (`probe 2`).
    pub fn error_nth(
        &self,
        section: &str,
        k: usize,
        key: &str,
        reason: impl std::fmt::Display,
    ) -> Error {
        let at = match self.line_of_nth(section, k, key) {
            Some(l) => format!("{}:{l}", self.file),
            None => self.file.clone(),
        };
        Error::Parse {
            file: at,
            message: format!("[[{section}]] {} field {key}: {reason}", k + 1),
        }
    }

    pub fn error(&self, section: &str, key: &str, reason: impl std::fmt::Display) -> Error {
        let field = if section.is_empty() {
            key.to_string()
        } else {
            format!("{section}.{key}")
        };
        let at = match self.line_of(section, key) {
            Some(l) => format!("{}:{l}", self.file),
            None => self.file.clone(),
        };
        Error::Parse {
            file: at,
            message: format!("field {field}: {reason}"),
        }
    }
}

/// A model table (`[boundary.<table>]`) that belongs to another model than the chosen one. The
/// tagged `[boundary]` enum refuses it by construction (an unknown field); this names the table,
/// its line and the model it belongs to.
fn foreign_model_tables(table: &toml::Table, source: &Source) -> Result<()> {
    use crate::boundary::registry::{by_name, MODELS};
    let Some(toml::Value::Table(b)) = table.get("boundary") else {
        return Ok(());
    };
    let chosen = match b.get("model") {
        Some(toml::Value::String(m)) => match by_name(m) {
            Some(spec) => spec,
            None => return Ok(()),
        },
        _ => return Ok(()),
    };
    for key in b.keys() {
        let owners: Vec<&str> = MODELS
            .iter()
            .filter(|m| m.caps.table == Some(key.as_str()))
            .map(|m| m.name)
            .collect();
        if owners.is_empty() || chosen.caps.table == Some(key.as_str()) {
            continue;
        }
        let takes = match chosen.caps.table {
            Some(t) => format!("it takes [boundary.{t}]"),
            None => "it takes no table".into(),
        };
        let at = match source.line_of_table(&format!("boundary.{key}")) {
            Some(l) => format!("{}:{l}", source.file),
            None => source.file.clone(),
        };
        return Err(Error::Parse {
            file: at,
            message: format!(
                "table boundary.{key}: a [boundary.{key}] table is given but boundary.model = \"{}\" ({takes}; [boundary.{key}] belongs to {})",
                chosen.name,
                owners.join(", ")
            ),
        });
    }
    if let Some(toml::Value::Table(t)) = table.get("integrator") {
        let scheme = t.get("scheme").and_then(|v| v.as_str()).unwrap_or("");
        if t.contains_key("isph") && !scheme.is_empty() && scheme != "isph" {
            let at = match source.line_of_table("integrator.isph") {
                Some(l) => format!("{}:{l}", source.file),
                None => source.file.clone(),
            };
            return Err(Error::Parse {
                file: at,
                message: format!("table integrator.isph: an [integrator.isph] table is given but integrator.scheme = \"{scheme}\" (the table belongs to scheme = \"isph\")"),
            });
        }
    }
    Ok(())
}

/// The error of a scene that does not deserialise with its `--set` overrides: the file's own
/// error (with its line) when the file alone fails too, else the (last) override without which
/// it loads, with the reason but no line of the re-serialised text.
fn override_error(source: &Source, sets: &[String], combined: toml::de::Error) -> Error {
    if let Err(e) = toml::from_str::<Scene>(&source.text) {
        return Error::Parse {
            file: source.file.clone(),
            message: e.to_string(),
        };
    }
    // The culprit is an override without which the scene loads (the last such, as a later
    // override can repair what an earlier one needs, e.g. a model switch and its settings).
    for i in (0..sets.len()).rev() {
        let Ok(mut table) = toml::from_str::<toml::Table>(&source.text) else {
            break;
        };
        let others: Vec<String> = (0..sets.len())
            .filter(|&j| j != i)
            .map(|j| sets[j].clone())
            .collect();
        if apply_overrides(&mut table, &others, &source.file).is_err() {
            continue;
        }
        let text = toml::to_string(&table).unwrap_or_default();
        if toml::from_str::<Scene>(&text).is_ok() {
            return Error::Parse {
                file: format!("--set {}", sets[i]),
                message: format!("{} (scene {})", combined.message(), source.file),
            };
        }
    }
    Error::Parse {
        file: format!("{} (with --set {})", source.file, sets.join(" --set ")),
        message: combined.message().to_string(),
    }
}

/// Apply `--set key.path=value` overrides to the TOML text's table.
fn apply_overrides(table: &mut toml::Table, sets: &[String], file: &str) -> Result<()> {
    for s in sets {
        let (path, value) = s.split_once('=').ok_or_else(|| Error::Parse {
            file: "--set".into(),
            message: format!("\"{s}\" is not key.path=value"),
        })?;
        let v: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(t) => t
                .get("v")
                .cloned()
                .unwrap_or(toml::Value::String(value.to_string())),
            Err(_) => toml::Value::String(value.to_string()),
        };
        let keys: Vec<&str> = path.trim().split('.').map(str::trim).collect();
        if keys.iter().any(|k| k.is_empty()) {
            return Err(Error::Parse {
                file: "--set".into(),
                message: format!(
                    "\"{s}\": the key path \"{}\" has an empty part (expected key.path=value, e.g. fluid.c0=40)",
                    path.trim()
                ),
            });
        }
        let mut cur = &mut *table;
        for (n, k) in keys.iter().enumerate() {
            if n + 1 == keys.len() {
                if value.trim().is_empty() {
                    // `--set key=` removes the key (e.g. a model's parameter table).
                    cur.remove(*k);
                } else {
                    cur.insert(k.to_string(), v.clone());
                }
            } else {
                let e = cur
                    .entry(k.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                cur = match e {
                    toml::Value::Table(t) => t,
                    _ => {
                        return Err(Error::Parse {
                            file: format!("{file} (--set {s})"),
                            message: format!("{} is not a table", keys[..=n].join(".")),
                        })
                    }
                };
            }
        }
    }
    Ok(())
}

impl Scene {
    /// Load a built-in scene by name or a file by path, apply overrides, validate.
    pub fn load(name_or_path: &str, sets: &[String]) -> Result<(Scene, Source)> {
        let source = if let Some((n, t)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            Source {
                file: format!("scenes/{n}.toml (built in)"),
                text: t.to_string(),
            }
        } else {
            let text = std::fs::read_to_string(name_or_path).map_err(|e| Error::Io {
                path: name_or_path.to_string(),
                source: std::io::Error::new(
                    e.kind(),
                    format!(
                        "{e} (not a file, nor a built-in scene; built-in: {})",
                        BUILTIN
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ),
            })?;
            Source {
                file: name_or_path.to_string(),
                text,
            }
        };
        let scene = Scene::parse(&source, sets)?;
        Ok((scene, source))
    }

    pub fn parse(source: &Source, sets: &[String]) -> Result<Scene> {
        let mut table: toml::Table = toml::from_str(&source.text).map_err(|e| Error::Parse {
            file: source.file.clone(),
            message: e.to_string(),
        })?;
        apply_overrides(&mut table, sets, &source.file)?;
        foreign_model_tables(&table, source)?;
        let text = if sets.is_empty() {
            source.text.clone()
        } else {
            toml::to_string(&table).unwrap_or_default()
        };
        let scene: Scene = match toml::from_str(&text) {
            Ok(s) => s,
            Err(e) if sets.is_empty() => {
                return Err(Error::Parse {
                    file: source.file.clone(),
                    message: e.to_string(),
                })
            }
            // The text with the overrides is a re-serialisation: its line numbers mean nothing
            // to the user. Name the file's own error at its line, or the first --set that
            // breaks it.
            Err(e) => return Err(override_error(source, sets, e)),
        };
        scene.validate(source)?;
        let mut scene = scene;
        scene.block_origins = (0..scene.blocks.len())
            .map(|k| match source.line_of_nth("block", k, "") {
                Some(l) => format!("{}:{l}", source.file),
                None => source.file.clone(),
            })
            .collect();
        Ok(scene)
    }

    /// An upper estimate of the particle count before anything is built: the blocks' areas
    /// over dx² (a region block counts its whole box) and wall particles around the domain's
    /// perimeter, as many layers as the kernel support needs (or the dynamic walls' `layers`).
    pub fn estimated_particles(&self) -> f64 {
        let (fluid, wall, _) = self.estimated_counts();
        fluid + wall
    }

    /// [`Scene::estimated_particles`] as (fluid, wall, wall layers).
    pub fn estimated_counts(&self) -> (f64, f64, f64) {
        let dx = self.particles.dx;
        let fluid: f64 = self
            .blocks
            .iter()
            .map(|b| {
                (0..self.dimension.min(b.lo.len()).min(b.hi.len()))
                    .map(|a| ((b.hi[a] - b.lo[a]) / dx).max(1.0))
                    .product::<f64>()
            })
            .sum();
        let periodic = self.periodic();
        let mut perimeter = 0.0;
        for a in 0..2 {
            if !periodic[1 - a] {
                perimeter += 2.0 * (self.domain.hi[a] - self.domain.lo[a]);
            }
        }
        let support_layers = (self.particles.kernel.support() * self.h() / dx).ceil() + 1.0;
        let layers = match &self.boundary.choice {
            crate::boundary::registry::ModelChoice::Dynamic(m) => m
                .dynamic
                .as_ref()
                .and_then(|d| d.layers)
                .map_or(support_layers, |l| l as f64),
            crate::boundary::registry::ModelChoice::None(_) => 0.0,
            _ => support_layers.max(2.0),
        };
        (fluid, perimeter / dx * layers, layers)
    }

    /// The memory a run of `particles` needs by this estimate: about 2 kB per particle in the
    /// explicit schemes (state, rates, neighbour lists; measured 0.55 kB at h = 1.3 dx with the
    /// cubic spline, 2 kB leaves room for wider kernels), 8 kB in the implicit mode (the sparse
    /// matrix and its LU factors).
    pub fn estimated_bytes(&self, particles: f64) -> f64 {
        let per = if self.integrator.scheme() == Scheme::Isph {
            8e3
        } else {
            2e3
        };
        particles * per
    }

    /// The run must fit: at most 2^32 − 1 particles (the neighbour indices are u32), and the
    /// memory estimate within what the machine has available (unless `guard.check_memory =
    /// false`), refused before anything is allocated.
    fn validate_size(&self, src: &Source) -> Result<()> {
        let (fluid, wall, layers) = self.estimated_counts();
        let n = fluid + wall;
        let what = format!(
            "dx = {} gives about {n:.3e} particles ({fluid:.3e} fluid from the blocks, {wall:.3e} wall particles in {layers} layers)",
            self.particles.dx
        );
        if n.is_nan() || n >= u32::MAX as f64 {
            return Err(src.error("particles", "dx", format!("{what}: more than 2^32 − 1")));
        }
        let need = self.estimated_bytes(n);
        if self.guard.check_memory {
            if let Some(avail) = available_memory() {
                if need > avail {
                    return Err(src.error(
                        "particles",
                        "dx",
                        format!(
                            "{what}, about {:.1} GB by the estimate, more than the {:.1} GB available (/proc/meminfo MemAvailable); coarsen dx (or fewer wall layers), or set guard.check_memory = false to run anyway",
                            need / 1e9,
                            avail / 1e9
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The wall models' own parameters: the Lennard-Jones law (also the catenary wall's) needs
    /// p1 > p2 > 0 (a repulsion that grows towards the wall, Monaghan 1994), r0 and D positive;
    /// dynamic walls need at least one layer.
    fn validate_wall_tables(&self, src: &Source) -> Result<()> {
        use crate::boundary::registry::ModelChoice;
        let lj = match &self.boundary.choice {
            ModelChoice::LennardJones(m) => m.lennard_jones.as_ref(),
            ModelChoice::Catenary(m) => m.lennard_jones.as_ref(),
            ModelChoice::Dynamic(m) => {
                if m.dynamic.as_ref().and_then(|d| d.layers) == Some(0) {
                    return Err(src.error(
                        "boundary.dynamic",
                        "layers",
                        "needs at least 1 layer of wall particles (default: enough to cover the kernel support)",
                    ));
                }
                if self.boundary.free_slip_particles() && self.physics.variable_h {
                    return Err(src.error(
                        "boundary.dynamic",
                        "velocity",
                        "\"free-slip\" is not implemented with physics.variable_h (the grad-h momentum loop keeps the wall particles in its viscous terms)",
                    ));
                }
                None
            }
            _ => None,
        };
        let Some(lj) = lj else { return Ok(()) };
        let sec = "boundary.lennard-jones";
        if !(lj.p1.is_finite() && lj.p2.is_finite() && lj.p1 > lj.p2 && lj.p2 > 0.0) {
            return Err(src.error(
                sec,
                "p1",
                format!("needs p1 > p2 > 0 (Monaghan 1994: 4 and 2; 12 and 6 are common); got p1 = {}, p2 = {}", lj.p1, lj.p2),
            ));
        }
        for (key, v) in [("r0", lj.r0), ("strength", lj.strength)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(src.error(
                        sec,
                        key,
                        format!("must be a positive number, got {v} (a wall that pulls or does nothing is not a wall)"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Range and consistency checks.
    /// Probes and gauges: a name that can be a file name, unique; points inside the domain and
    /// not inside a wall (on a wall face is allowed: a pressure sensor sits there); a positive
    /// sampling interval.
    fn validate_sensors(&self, src: &Source) -> Result<()> {
        let (lo, hi) = (&self.domain.lo, &self.domain.hi);
        let curve = match self.boundary.geometry {
            WallGeometry::Catenary => self.boundary.catenary.as_ref().map(|c| c.curve()),
            WallGeometry::Box => None,
        };
        let place = |p: [f64; 2]| -> Option<String> {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Some(format!("({}, {}) is not a finite point", p[0], p[1]));
            }
            let tol = 1e-9 * (hi[0] - lo[0]).abs().max(hi[1] - lo[1]).max(1.0);
            if (0..2).any(|a| p[a] < lo[a] - tol || p[a] > hi[a] + tol) {
                return Some(format!(
                    "({}, {}) is outside the domain [{}, {}] × [{}, {}]",
                    p[0], p[1], lo[0], hi[0], lo[1], hi[1]
                ));
            }
            if let Some(c) = &curve {
                if p[0].abs() > c.half_width() + tol || p[1] < c.f(p[0]) - tol {
                    return Some(format!(
                        "({}, {}) is inside the catenary wall (below y = f(x) = {:.6} there)",
                        p[0],
                        p[1],
                        c.f(p[0].clamp(-c.half_width(), c.half_width()))
                    ));
                }
            }
            None
        };
        let name_ok = |n: &str| {
            !n.is_empty()
                && n.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        };
        let every_ok = |e: Option<f64>| e.is_none_or(|e| e.is_finite() && e > 0.0);
        let mut names = std::collections::BTreeSet::new();
        for (k, p) in self.probes.iter().enumerate() {
            if !name_ok(&p.name) {
                return Err(src.error_nth(
                    "probe",
                    k,
                    "name",
                    format!(
                        "{:?} is not a file-name-safe name (letters, digits, - and _)",
                        p.name
                    ),
                ));
            }
            if !names.insert(p.name.clone()) {
                return Err(src.error_nth(
                    "probe",
                    k,
                    "name",
                    format!("{:?} is used by another probe", p.name),
                ));
            }
            if let Some(why) = place(p.position) {
                return Err(src.error_nth("probe", k, "position", why));
            }
            if !every_ok(p.every) {
                return Err(src.error_nth(
                    "probe",
                    k,
                    "every",
                    "the sampling interval must be a positive number of seconds",
                ));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        for (k, g) in self.gauges.iter().enumerate() {
            if !name_ok(&g.name) {
                return Err(src.error_nth(
                    "gauge",
                    k,
                    "name",
                    format!(
                        "{:?} is not a file-name-safe name (letters, digits, - and _)",
                        g.name
                    ),
                ));
            }
            if !names.insert(g.name.clone()) {
                return Err(src.error_nth(
                    "gauge",
                    k,
                    "name",
                    format!("{:?} is used by another gauge", g.name),
                ));
            }
            for (key, p) in [("from", g.from), ("to", g.to)] {
                if let Some(why) = place(p) {
                    return Err(src.error_nth("gauge", k, key, why));
                }
            }
            if g.from == g.to {
                return Err(src.error_nth(
                    "gauge",
                    k,
                    "to",
                    "the gauge line has zero length (from = to)",
                ));
            }
            if !every_ok(g.every) {
                return Err(src.error_nth(
                    "gauge",
                    k,
                    "every",
                    "the sampling interval must be a positive number of seconds",
                ));
            }
        }
        Ok(())
    }

    pub fn validate(&self, src: &Source) -> Result<()> {
        // The default output folder is out/<name>: a name with a path separator, `..` or an
        // absolute path would write outside it.
        if self.name.is_empty()
            || self.name.starts_with('.')
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
        {
            return Err(src.error(
                "",
                "name",
                format!(
                    "{:?} is not a file-name-safe name (letters, digits, -, _ and ., not starting with .): it names the output folder out/<name>",
                    self.name
                ),
            ));
        }
        let d = self.dimension;
        if d != 2 {
            return Err(src.error(
                "",
                "dimension",
                format!("{d} is not supported: the solver is 2D for now"),
            ));
        }
        let vec_len = |sec: &str, key: &str, v: &[f64]| -> Result<()> {
            if v.len() != d {
                return Err(src.error(sec, key, format!("needs {d} components, got {}", v.len())));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(src.error(sec, key, "components must be finite"));
            }
            Ok(())
        };
        vec_len("domain", "lo", &self.domain.lo)?;
        vec_len("domain", "hi", &self.domain.hi)?;
        if (0..d).any(|a| self.domain.hi[a] <= self.domain.lo[a]) {
            return Err(src.error("domain", "hi", "must exceed lo in every dimension"));
        }
        if !self.domain.periodic.is_empty() && self.domain.periodic.len() != d {
            return Err(src.error("domain", "periodic", format!("needs {d} entries")));
        }
        let positive = |sec: &str, key: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(src.error(sec, key, format!("must be a positive number, got {v}")))
            }
        };
        positive("fluid", "rho0", self.fluid.rho0)?;
        positive("fluid", "c0", self.fluid.c0)?;
        if self.fluid.background_pressure != 0.0
            && !self.periodic().iter().all(|p| *p)
            && self.boundary.model() == BoundaryModel::None
        {
            return Err(src.error("fluid", "background_pressure", "a background pressure acts on a free surface as a pull; use it only in periodic or confined flows"));
        }
        if !self.fluid.background_pressure.is_finite() {
            return Err(src.error("fluid", "background_pressure", "must be finite"));
        }
        if !(self.fluid.gamma > 1.0 && self.fluid.gamma <= 15.0) {
            return Err(src.error(
                "fluid",
                "gamma",
                format!("{} is outside (1, 15]: the Tait internal energy needs γ > 1 (γ = 1, the isothermal law, has a logarithmic energy that is not implemented); water is 7", self.fluid.gamma),
            ));
        }
        let dc = self.guard.dt_collapse;
        if !(dc.is_finite() && dc > 0.0 && dc < 1.0) {
            return Err(src.error(
                "guard",
                "dt_collapse",
                format!("needs 0 < dt_collapse < 1 (the fraction of the first step below which the run stops; 0 or less would turn the guard off); got {dc}"),
            ));
        }
        if let Some(c) = &self.boundary.catenary {
            if let Some(sp) = c.spacing {
                // Below dx/100 the sampling takes more than 100 points per fluid spacing (a
                // tiny spacing never finishes); above dx the wall has gaps the fluid sees.
                let dx = self.particles.dx;
                if !(sp.is_finite() && sp >= 0.01 * dx && sp <= dx) {
                    return Err(src.error(
                        "boundary.catenary",
                        "spacing",
                        format!("needs dx/100 ≤ spacing ≤ dx (dx = {dx}; default dx/2); got {sp}"),
                    ));
                }
            }
        }
        self.validate_wall_tables(src)?;
        positive("particles", "dx", self.particles.dx)?;
        if !(self.particles.h_dx >= 0.5 && self.particles.h_dx <= 6.0) {
            return Err(src.error(
                "particles",
                "h_dx",
                format!("{} is outside [0.5, 6]", self.particles.h_dx),
            ));
        }
        let min_len = (0..d)
            .map(|a| self.domain.hi[a] - self.domain.lo[a])
            .fold(f64::INFINITY, f64::min);
        if self.particles.dx > 0.5 * min_len {
            return Err(src.error(
                "particles",
                "dx",
                format!(
                    "{} is more than half the domain size {min_len}",
                    self.particles.dx
                ),
            ));
        }
        if self.blocks.is_empty() {
            return Err(src.error("", "block", "a scene needs at least one [[block]] of fluid"));
        }
        for (n, b) in self.blocks.iter().enumerate() {
            let sec = "block";
            for (key, v) in [("lo", &b.lo), ("hi", &b.hi)] {
                if v.len() != d {
                    return Err(src.error_nth(
                        sec,
                        n,
                        key,
                        format!("needs {d} components, got {}", v.len()),
                    ));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(src.error_nth(sec, n, key, "components must be finite"));
                }
            }
            let inside = (0..d).all(|a| {
                b.lo[a] >= self.domain.lo[a] - 1e-12
                    && b.hi[a] <= self.domain.hi[a] + 1e-12
                    && b.hi[a] > b.lo[a]
            });
            if !inside {
                return Err(src.error_nth(
                    sec,
                    n,
                    "hi",
                    "[lo, hi] must be non-empty and inside the domain",
                ));
            }
            match (b.shape, &b.region) {
                (Shape::Region, None) => {
                    return Err(src.error_nth(
                        sec,
                        n,
                        "region",
                        "shape = \"region\" needs a region condition",
                    ))
                }
                (Shape::Rectangle, Some(_)) => {
                    return Err(src.error_nth(
                        sec,
                        n,
                        "region",
                        "a region condition needs shape = \"region\"",
                    ))
                }
                (_, Some(r)) => {
                    expr::Expr::parse(r).map_err(|e| src.error_nth(sec, n, "region", e))?;
                }
                _ => {}
            }
            if !b.velocity.is_empty() && b.velocity.len() != d {
                return Err(src.error_nth(sec, n, "velocity", format!("needs {d} expressions")));
            }
            for v in &b.velocity {
                expr::Expr::parse(v).map_err(|e| src.error_nth(sec, n, "velocity", e))?;
            }
            if let Some(p) = &b.pressure {
                expr::Expr::parse(p).map_err(|e| src.error_nth(sec, n, "pressure", e))?;
                if b.hydrostatic {
                    return Err(src.error_nth(
                        sec,
                        n,
                        "pressure",
                        "give either pressure or hydrostatic = true, not both",
                    ));
                }
                if self.physics.density == DensityMode::Summation {
                    return Err(src.error_nth(sec, n, "pressure", "an initial pressure sets the density through the equation of state, but physics.density = \"summation\" recomputes the density (and so the pressure) from the positions before the first step: the expression would be ignored; use density = \"continuity\" or drop it"));
                }
            }
            if b.hydrostatic && self.gravity_magnitude() == 0.0 {
                return Err(src.error_nth(
                    sec,
                    n,
                    "hydrostatic",
                    "a hydrostatic start needs physics.gravity",
                ));
            }
        }
        if !self.physics.gravity.is_empty() {
            vec_len("physics", "gravity", &self.physics.gravity)?;
        }
        if let Some(av) = &self.physics.artificial_viscosity {
            let ok = |v: f64| v.is_finite() && v >= 0.0;
            if !ok(av.alpha) || !ok(av.beta) {
                return Err(src.error(
                    "physics.artificial_viscosity",
                    "alpha",
                    "α and β must be finite and ≥ 0",
                ));
            }
        }
        if let Some(lv) = &self.physics.laminar_viscosity {
            positive("physics.laminar_viscosity", "nu", lv.nu)?;
        }
        if let Some(e) = self.physics.xsph {
            if !(0.0..=1.0).contains(&e) {
                return Err(src.error("physics", "xsph", format!("ε = {e} is outside [0, 1]")));
            }
        }
        if self.physics.variable_h {
            if self.physics.density != DensityMode::Summation {
                return Err(src.error("physics", "variable_h", "variable_h = true needs density = \"summation\" (the grad-h terms come from the summation density); got density = \"continuity\""));
            }
            if self.physics.pressure != PressureFormName::Symmetric {
                return Err(src.error(
                    "physics",
                    "variable_h",
                    "variable_h = true is only derived for pressure = \"symmetric\"",
                ));
            }
            if self.boundary.model() != BoundaryModel::None {
                return Err(src.error(
                    "physics",
                    "variable_h",
                    format!(
                        "variable_h = true is not combined with boundary.model = \"{}\" yet",
                        self.boundary_name()
                    ),
                ));
            }
        }
        self.validate_sensors(src)?;
        self.validate_size(src)?;
        if let Some(dd) = &self.physics.density_diffusion {
            if !(dd.delta.is_finite() && (0.0..=1.0).contains(&dd.delta)) {
                return Err(src.error(
                    "physics",
                    "density_diffusion",
                    format!(
                        "delta = {} is outside [0, 1] (0.1 is the usual value)",
                        dd.delta
                    ),
                ));
            }
            if self.physics.density != DensityMode::Continuity {
                return Err(src.error("physics", "density_diffusion", "density diffusion is a term of the continuity equation: it needs density = \"continuity\""));
            }
            if self.integrator.scheme() == Scheme::Isph {
                return Err(src.error("physics", "density_diffusion", "the implicit mode keeps ρ = ρ0 and has no continuity equation: density diffusion applies to the explicit schemes"));
            }
        }
        if !self.physics.variable_h && self.physics.grad_h != crate::physics::GradHForm::Correct {
            return Err(src.error(
                "physics",
                "grad_h",
                "grad_h selects the form of the variable-h correction: it needs variable_h = true",
            ));
        }
        if self.physics.variable_h && self.physics.xsph.is_some() {
            return Err(src.error(
                "physics",
                "variable_h",
                "variable_h = true is not combined with xsph yet",
            ));
        }
        let model = crate::boundary::registry::spec(self.boundary.model());
        if let Some(why) = model.refusal(self.boundary.geometry) {
            let geometry = match self.boundary.geometry {
                WallGeometry::Box => "box",
                WallGeometry::Catenary => "catenary",
            };
            let field = if self.boundary.model() == BoundaryModel::None {
                "geometry"
            } else {
                "model"
            };
            let fits: Vec<&str> = crate::boundary::registry::applicable(self.boundary.geometry);
            return Err(src.error(
                "boundary",
                field,
                format!(
                    "boundary.model = \"{}\" does not apply to boundary.geometry = \"{geometry}\": {why} (models for this geometry: {})",
                    model.name,
                    fits.join(", ")
                ),
            ));
        }
        if self.boundary.geometry == WallGeometry::Catenary {
            let spec = self.boundary.catenary.clone().ok_or_else(|| {
                src.error(
                    "boundary",
                    "geometry",
                    "boundary.geometry = \"catenary\" needs a [boundary.catenary] table",
                )
            })?;
            let pos = |v: f64| v.is_finite() && v > 0.0;
            if spec.n == 0
                || spec.n > 64
                || !pos(spec.alpha)
                || !pos(spec.beta)
                || !pos(spec.height)
            {
                return Err(src.error(
                    "boundary.catenary",
                    "n",
                    "needs 1 ≤ n ≤ 64 and positive alpha, beta, height",
                ));
            }
            let c = spec.curve();
            let xw = c.half_width();
            if self.domain.lo[0] > -xw
                || self.domain.hi[0] < xw
                || self.domain.lo[1] > 0.0
                || self.domain.hi[1] < spec.height
            {
                return Err(src.error(
                    "domain",
                    "lo",
                    format!(
                        "the domain must contain the catenary well [−{xw:.4}, {xw:.4}] × [0, {}]",
                        spec.height
                    ),
                ));
            }
            if spec.sampling == crate::geometry::catenary::Sampling::RecurrencePrinted
                && spec.n != 4
            {
                return Err(src.error(
                    "boundary.catenary",
                    "sampling",
                    "the printed (5.12) recurrence exists for n = 4 only",
                ));
            }
        } else if self.boundary.catenary.is_some() {
            return Err(src.error(
                "boundary",
                "geometry",
                "a [boundary.catenary] table is given but boundary.geometry = \"box\"",
            ));
        }
        if self.domain.open_top {
            let why = if !matches!(
                self.boundary.model(),
                BoundaryModel::Dynamic | BoundaryModel::None
            ) {
                Some(format!("boundary.model = \"{}\" closes the box on every face; an open top is built for the dynamic wall particles (or no walls)", self.boundary_name()))
            } else if self.boundary.catenary.is_some() {
                Some("the catenary well has no box top to open".to_string())
            } else if self.domain.periodic.get(1).copied().unwrap_or(false) {
                Some("the domain is periodic in y".to_string())
            } else if self.integrator.scheme() == Scheme::Isph {
                Some("the implicit mode does not remove particles (its PPE pattern and warm starts are per particle); use an explicit scheme".to_string())
            } else {
                None
            };
            if let Some(why) = why {
                return Err(src.error("domain", "open_top", format!("open_top = true: {why}")));
            }
        }
        let any_periodic = self.domain.periodic.iter().any(|p| *p);
        if any_periodic && self.boundary.model() != BoundaryModel::None {
            return Err(src.error("boundary", "model", format!("boundary.model = \"{}\" puts walls on the domain faces, but domain.periodic makes some of them periodic", self.boundary_name())));
        }
        if self.integrator.verlet_euler_every() == 0 {
            return Err(src.error(
                "integrator.verlet",
                "euler_every",
                "euler_every = 0: needs ≥ 1 (every euler_every-th step is an Euler step; 1 makes every step one, DualSPHysics' VerletSteps is 40)",
            ));
        }
        if self.integrator.scheme() == Scheme::Isph {
            if model.caps.implicit.is_none() {
                let walls: Vec<&str> = crate::boundary::registry::MODELS
                    .iter()
                    .filter(|m| m.caps.implicit.is_some() && m.model != BoundaryModel::None)
                    .map(|m| m.name)
                    .collect();
                return Err(src.error("integrator", "scheme", format!("integrator.scheme = \"isph\" supports the walls {}; got boundary.model = \"{}\"", walls.join(", "), self.boundary_name())));
            }
            if self.physics.variable_h || self.physics.xsph.is_some() {
                return Err(src.error(
                    "integrator",
                    "scheme",
                    "integrator.scheme = \"isph\" is not combined with variable_h or xsph",
                ));
            }
            let spec = self.integrator.isph().cloned().unwrap_or_default();
            if !(spec.tolerance > 0.0 && spec.tolerance < 1.0) || spec.max_iterations == 0 {
                return Err(src.error(
                    "integrator.isph",
                    "tolerance",
                    "needs 0 < tolerance < 1 and max_iterations ≥ 1",
                ));
            }
            if spec.refactor_iterations == 0 {
                return Err(src.error(
                    "integrator.isph",
                    "refactor_iterations",
                    "needs refactor_iterations ≥ 1 (the BiCGSTAB iterations after which \"lagged-lu\" renews its LU factors)",
                ));
            }
            if spec.solver == PpeSolver::Cg
                && (spec.laplacian != Laplacian::ClearyMonaghan || !model.caps.symmetric_ppe)
            {
                return Err(src.error(
                    "integrator.isph",
                    "solver",
                    format!(
                        "solver = \"cg\" needs a symmetric matrix: laplacian = \"cleary-monaghan\" with walls none or ghost (got laplacian = \"{}\", boundary.model = \"{}\"); use \"bicgstab\" or \"lu\"",
                        match spec.laplacian {
                            Laplacian::ClearyMonaghan => "cleary-monaghan",
                            Laplacian::Corrected => "corrected",
                        },
                        self.boundary_name()
                    ),
                ));
            }
            for (key, value, hi, why) in [
                (
                    "density_relaxation",
                    spec.density_relaxation,
                    1.0,
                    "a fraction of the density error removed per step",
                ),
                (
                    "volume_correction",
                    spec.volume_correction,
                    1.0,
                    "the fraction of the interior density error removed per step",
                ),
                (
                    "shifting_coefficient",
                    spec.shifting_coefficient,
                    10.0,
                    "Skillen et al. 2013 use 1–6",
                ),
            ] {
                if !(value.is_finite() && (0.0..=hi).contains(&value)) {
                    return Err(src.error(
                        "integrator.isph",
                        key,
                        format!("needs 0 ≤ {key} ≤ {hi} ({why}); got {value}"),
                    ));
                }
            }
            // ∇·r is d = 2 in the interior and about d/2 at a free surface.
            let fs = spec.free_surface;
            if !(fs.is_finite() && fs > 0.0 && fs < 2.0) {
                return Err(src.error(
                    "integrator.isph",
                    "free_surface",
                    format!("needs 0 < free_surface < 2 (∇·r is 2 inside a 2D fluid, about 1 at its surface; Lee et al. 2008 use 1.5); got {fs}"),
                ));
            }
        }
        if !model.caps.printed_pressure_forms
            && self.physics.pressure != PressureFormName::Symmetric
        {
            return Err(src.error(
                "physics",
                "pressure",
                format!(
                    "boundary.model = \"{}\" images use the symmetric pressure form; the printed forms are for walls of other models",
                    self.boundary_name()
                ),
            ));
        }
        positive("time", "end", self.time.end)?;
        if let Some(dt) = self.time.dt {
            positive("time", "dt", dt)?;
        }
        for (k, v) in [
            ("cfl", self.time.cfl),
            ("force", self.time.force),
            ("viscous", self.time.viscous),
        ] {
            if !(v > 0.0 && v <= 2.0) {
                return Err(src.error("time", k, format!("{v} is outside (0, 2]")));
            }
        }
        if let Some(e) = self.output.every {
            positive("output", "every", e)?;
            let frames = self.time.end / e;
            if frames > MAX_FRAMES {
                return Err(src.error(
                    "output",
                    "every",
                    format!("{e} s gives {frames:.3e} frames to time.end = {} s (more than {MAX_FRAMES:e}; each frame writes a particle snapshot): choose a longer interval", self.time.end),
                ));
            }
        }
        if self.guard.max_steps.is_nan() || self.guard.max_steps < 1.0 {
            return Err(src.error(
                "guard",
                "max_steps",
                format!("needs at least 1 step; got {}", self.guard.max_steps),
            ));
        }
        if self.guard.density_band.len() != 2
            || !(self.guard.density_band[0] < 1.0 && self.guard.density_band[1] > 1.0)
        {
            return Err(src.error(
                "guard",
                "density_band",
                "needs [low, high] with low < 1 < high",
            ));
        }
        Ok(())
    }

    pub fn boundary_name(&self) -> &'static str {
        crate::boundary::registry::spec(self.boundary.model()).name
    }

    pub fn gravity_magnitude(&self) -> f64 {
        self.physics
            .gravity
            .iter()
            .map(|g| g * g)
            .sum::<f64>()
            .sqrt()
    }

    pub fn h(&self) -> f64 {
        self.particles.h_dx * self.particles.dx
    }

    pub fn periodic(&self) -> [bool; 2] {
        let mut p = [false; 2];
        for (a, v) in self.domain.periodic.iter().enumerate().take(2) {
            p[a] = *v;
        }
        p
    }

    /// A number from the `[reference]` table.
    pub fn reference_number(&self, key: &str) -> Option<f64> {
        match self.reference.get(key) {
            Some(toml::Value::Float(v)) => Some(*v),
            Some(toml::Value::Integer(v)) => Some(*v as f64),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Switching the scheme (`verisph compare`, a study's integrator axis) keeps the scheme's own
    /// table when the section is already of that scheme, and otherwise gives the scheme with its
    /// defaults: every scheme maps to itself.
    #[test]
    fn a_switched_integrator_keeps_its_own_table() {
        let verlet = IntegratorSpec::Verlet(VerletTable {
            verlet: Some(VerletSpec {
                euler_every: 7,
                pairs: PairEvaluation::TwoSided,
            }),
        });
        assert_eq!(verlet.switched(Scheme::Verlet).verlet_euler_every(), 7);
        assert!(!verlet.switched(Scheme::Verlet).half_pairs());
        assert_eq!(
            IntegratorSpec::of(Scheme::Leapfrog)
                .switched(Scheme::Verlet)
                .verlet_euler_every(),
            VERLET_EULER_EVERY
        );
        assert_eq!(verlet.switched(Scheme::Leapfrog).scheme(), Scheme::Leapfrog);
        for s in [
            Scheme::ForwardEuler,
            Scheme::SymplecticEuler,
            Scheme::Leapfrog,
            Scheme::Verlet,
            Scheme::Isph,
        ] {
            assert_eq!(IntegratorSpec::of(s).scheme(), s);
            assert_eq!(verlet.switched(s).scheme(), s);
            println!("{s:?}: switched from Verlet(7) → {:?}", verlet.switched(s));
        }
    }
}
