//! The implicit mode's state between steps: settings, mirror images, the LU factors and
//! their pattern, counters.

use crate::boundary::mirror::{Mirror, Shape};
use crate::neighbours::Domain;
use crate::scene::{IsphSpec, Scene};
use faer::sparse::linalg::lu::{NumericLu, SymbolicLu};
use std::mem::MaybeUninit;

/// Counters and timers of the implicit mode.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct IsphStats {
    pub solves: u64,
    /// Iterations summed over the solves (iterative solvers; 1 per LU solve).
    pub iterations: u64,
    /// Worst true relative residual ‖b − AP‖/‖b‖ over the solves.
    pub max_residual: f64,
    /// LU factorisations that reused the previous symbolic factorisation.
    pub symbolic_reused: u64,
    #[serde(default)]
    /// Numeric LU factorisations (every pressure solve with `lu`; the renewals of
    /// `lagged-lu`).
    pub factorisations: u64,
    #[serde(default)]
    /// `lagged-lu` solves whose BiCGSTAB did not converge with the old factors and were
    /// factorised and solved again.
    pub lagged_fallbacks: u64,
    #[serde(default)]
    /// `lagged-lu` steps whose two right sides (pressure and volume correction) were solved
    /// together, by block BiCGSTAB with the old factors.
    pub pair_solves: u64,
    pub assembly_seconds: f64,
    pub solve_seconds: f64,
    pub other_seconds: f64,
    /// Largest |mean interior specific volume / initial − 1| so far.
    pub max_volume_change: f64,
    /// Largest |Σ_i m_i/ρ_sum,i / initial − 1| over all fluid particles (truncated supports
    /// included: the near-surface layer's spreading shows here, not in the interior measure).
    pub max_total_volume_change: f64,
    /// Free-surface particles at the last step.
    pub free_surface: usize,
    /// Particles pinned to P = 0 because their group had no free-surface particle.
    pub pinned: u64,
    #[serde(default)]
    /// Extra solves of the extended surface condition's active set (a surface particle solved to
    /// P < 0 set to P = 0, the system solved again).
    pub active_set_passes: u64,
    #[serde(default)]
    /// Steps whose active set was still changing after [`ACTIVE_SET_PASSES`] solves (the
    /// remaining negative surface pressures clamped to 0).
    pub active_set_unfinished: u64,
    /// Particles the contact safeguard put back inside the walls.
    pub reflected: u64,
    /// Largest shifting displacement |δr|/h of a step (Fickian shifting).
    pub max_shift: f64,
    /// Shifts cut to the cap of 0.1 h.
    pub shift_capped: u64,
    /// True relative residuals of the last iterative solve, at iterations 0, 10, 20, … (the
    /// final one is `max_residual`'s candidate, checked after the solve).
    pub last_history: Vec<f64>,
    #[serde(skip)]
    pub v0: Option<f64>,
    #[serde(skip)]
    pub total0: Option<f64>,
}

/// The most solves of one step's active set (extended surface condition).
pub const ACTIVE_SET_PASSES: u64 = 16;

impl IsphStats {
    /// Records a step's volume measures: the mean interior specific volume (none when no
    /// particle has a complete support) and the total fluid volume Σ m/ρ_sum. The first values
    /// seen are the references; the largest relative changes against them are kept.
    pub fn record_volumes(&mut self, interior: Option<f64>, total: f64) {
        if let Some(v) = interior {
            let v0 = *self.v0.get_or_insert(v);
            self.max_volume_change = self.max_volume_change.max(relative_change(v, v0));
        }
        let total0 = *self.total0.get_or_insert(total);
        self.max_total_volume_change = self
            .max_total_volume_change
            .max(relative_change(total, total0));
    }
}

/// The mean specific volume ρ0/ρ of the particles flagged `inner` (none when no particle is).
pub fn mean_specific_volume(rho0: f64, rho: &[f64], inner: &[bool]) -> Option<f64> {
    let (mut sv, mut cnt) = (0.0, 0usize);
    for (r, _) in rho.iter().zip(inner).filter(|(_, &i)| i) {
        sv += rho0 / r;
        cnt += 1;
    }
    (cnt > 0).then(|| sv / cnt as f64)
}

/// The viscous terms' work over a step at the step's mean velocity,
/// Σ m_i ½(u^n + u^{n+1})·(a_i − g) Δt, with a_i the prediction's acceleration before the wall
/// forces (gravity included, so it is taken out).
pub fn viscous_work(
    mass: &[f64],
    u0: &[[f64; 2]],
    u1: &[[f64; 2]],
    visc: &[[f64; 2]],
    g: [f64; 2],
    dt: f64,
) -> f64 {
    (0..mass.len())
        .map(|i| {
            let av = [visc[i][0] - g[0], visc[i][1] - g[1]];
            mass[i] * 0.5 * ((u0[i][0] + u1[i][0]) * av[0] + (u0[i][1] + u1[i][1]) * av[1]) * dt
        })
        .sum()
}

/// Σ m/ρ.
pub fn fluid_volume(mass: &[f64], rho: &[f64]) -> f64 {
    mass.iter().zip(rho).map(|(m, r)| m / r).sum()
}

/// |x / x0 − 1|.
fn relative_change(x: f64, x0: f64) -> f64 {
    (x / x0 - 1.0).abs()
}

/// The solves' buffers, kept in [`IsphState`] between steps (cleared, their capacity kept), so
/// that a solve by BiCGSTAB or CG, and by `lagged-lu` with its old factors, allocates nothing:
/// faer's matrix-free solvers take their scratch from a kept byte buffer grown to the largest
/// request so far, and the right sides, iterates and preconditioners are views of these
/// vectors. (faer's LU factorisation allocates its factors: a step that factorises does.)
/// Here, not in `solve`, so that the state does not import the solver that imports it.
#[derive(Default)]
pub(crate) struct SolveWork {
    /// The solutions of the last `solve::solve`: the pressure and the volume-correction potential
    /// (the second only when a second right side was given, or after `solve::solve_second`).
    pub(crate) sol: Vec<f64>,
    pub(crate) sol_q: Vec<f64>,
    pub(super) bufs: Buffers,
}

#[derive(Default)]
pub(crate) struct Buffers {
    /// Right sides and iterates of the Krylov solves, column-major n × k.
    pub(super) rhs: Vec<f64>,
    pub(super) x: Vec<f64>,
    /// 1/diag(A): the Jacobi preconditioner (and `lagged-lu`'s step for new unknowns).
    pub(super) dinv: Vec<f64>,
    /// `lagged-lu`: each new unknown's index in the factorised system.
    pub(super) old: Vec<usize>,
    /// b − A x of the true residual.
    pub(super) r: Vec<f64>,
    pub(super) history: Vec<f64>,
    pub(super) mem: Vec<MaybeUninit<u8>>,
}

pub struct IsphState {
    pub spec: IsphSpec,
    pub mirror: Option<Mirror>,
    pub stats: IsphStats,
    /// Summation density of the fluid at the last step.
    pub rho_sum: Vec<f64>,
    /// Free-surface flags of the last step.
    pub surface: Vec<bool>,
    /// The column pointers and row indices of the last factorised matrix (meaningful while
    /// `symbolic` is set).
    pub(crate) pattern: (Vec<usize>, Vec<usize>),
    pub(crate) symbolic: Option<std::sync::Arc<SymbolicLu<usize>>>,
    /// The numeric LU factors of the last factorised matrix (of `symbolic`'s pattern).
    pub(crate) lu: Option<NumericLu<usize, f64>>,
    /// `lagged-lu`: each particle's unknown (or `usize::MAX`) in the factorised matrix.
    pub(crate) lu_unknowns: Vec<usize>,
    /// The factors are those of the matrix being solved (not an earlier one's).
    pub(crate) lu_fresh: bool,
    /// `lagged-lu`: the BiCGSTAB iterations of the last pressure solve with old factors.
    pub(crate) lagged_iterations: usize,
    /// The previous volume-correction potential (the iterative solvers' initial guess).
    pub q: Vec<f64>,
    /// The step's reused buffers.
    pub(crate) work: super::Work,
    /// The solves' reused buffers and their solutions.
    pub(crate) solved: SolveWork,
    /// The most solves of a step's active set: [`ACTIVE_SET_PASSES`] (a field so that a test
    /// can reach the limit).
    pub(crate) active_set_limit: u64,
}

impl IsphState {
    /// The implicit state of a scene: its settings and, for mirror walls (ghost, Ferrari, the
    /// catenary's Frenet frame), the image maker.
    pub fn new(
        scene: &Scene,
        tank: ([f64; 2], [f64; 2]),
        domain: &Domain<2>,
    ) -> crate::Result<Self> {
        let radius = scene.particles.kernel.support() * scene.h();
        let rule = crate::boundary::registry::spec(scene.boundary.model())
            .caps
            .implicit_images;
        let mirror = match rule {
            None => None,
            Some(rule) => {
                let (lo, hi) = tank;
                let shape = match &scene.boundary.catenary {
                    None => Shape::Box { lo, hi },
                    Some(spec) => Shape::curve(
                        spec.curve(),
                        spec.spacing.unwrap_or(0.5 * scene.particles.dx),
                        domain,
                        radius,
                    )?,
                };
                Some(Mirror {
                    rule,
                    shape,
                    radius,
                })
            }
        };
        let spec = scene.integrator.isph().cloned().unwrap_or_default();
        Ok(IsphState::with(spec, mirror))
    }

    pub fn with(spec: IsphSpec, mirror: Option<Mirror>) -> Self {
        IsphState {
            spec,
            mirror,
            stats: IsphStats::default(),
            rho_sum: Vec::new(),
            surface: Vec::new(),
            pattern: (Vec::new(), Vec::new()),
            symbolic: None,
            lu: None,
            lu_unknowns: Vec::new(),
            lu_fresh: false,
            lagged_iterations: 0,
            q: Vec::new(),
            work: Default::default(),
            solved: Default::default(),
            active_set_limit: ACTIVE_SET_PASSES,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::IsphStats;

    /// The two volume measures on values far from 1 (so that ρ0·ρ or m·ρ would not pass):
    /// ρ0 = 1000 over ρ = 800 and 1250 (the third particle not inner) gives (1.25 + 0.8)/2;
    /// masses 2 and 3 at ρ = 4 and 0.5 give 0.5 + 6.
    #[test]
    fn volume_measures_of_a_known_state() {
        let v = super::mean_specific_volume(1000.0, &[800.0, 1250.0, 10.0], &[true, true, false]);
        assert_eq!(v, Some(1.025));
        assert_eq!(
            super::mean_specific_volume(1000.0, &[800.0], &[false]),
            None
        );
        assert_eq!(super::fluid_volume(&[2.0, 3.0], &[4.0, 0.5]), 6.5);
    }

    /// The viscous work on two particles by hand: m ½(u0 + u1)·(a − g) Δt with every component
    /// distinct, so that a sign or a dropped term changes the sum.
    #[test]
    fn viscous_work_by_hand() {
        let w = super::viscous_work(
            &[2.0, 3.0],
            &[[1.0, 2.0], [0.5, -1.0]],
            &[[3.0, 4.0], [1.5, -3.0]],
            &[[0.5, -9.0], [-1.0, -10.81]],
            [0.0, -9.81],
            0.1,
        );
        // 2·½·(4·0.5 + 6·0.81)·0.1 + 3·½·(2·(−1) + (−4)·(−1))·0.1
        let expect = 2.0 * 0.5 * (4.0 * 0.5 + 6.0 * 0.81) * 0.1 + 3.0 * 0.5 * (-2.0 + 4.0) * 0.1;
        assert!((w - expect).abs() < 1e-12, "{w} vs {expect}");
    }

    /// An unchanged state measures 0; a 1 % growth and a 3 % shrinkage measure 1 % and 3 %
    /// against references that are not 1 (so that x·x0 or x − x0 would not pass), and the
    /// largest change is kept.
    #[test]
    fn volume_measures_are_relative_to_the_first_step() {
        let mut st = IsphStats::default();
        st.record_volumes(Some(2.0), 50.0);
        st.record_volumes(Some(2.0), 50.0);
        println!(
            "unchanged: {} {}",
            st.max_volume_change, st.max_total_volume_change
        );
        assert_eq!(
            (st.max_volume_change, st.max_total_volume_change),
            (0.0, 0.0)
        );
        st.record_volumes(Some(2.02), 48.5);
        st.record_volumes(Some(2.0), 50.0);
        st.record_volumes(None, 50.0);
        println!(
            "changed: {} {}",
            st.max_volume_change, st.max_total_volume_change
        );
        assert!((st.max_volume_change - 0.01).abs() < 1e-14);
        assert!((st.max_total_volume_change - 0.03).abs() < 1e-14);
        assert_eq!((st.v0, st.total0), (Some(2.0), Some(50.0)));
    }
}
