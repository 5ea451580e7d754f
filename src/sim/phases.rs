//! Wall time per phase of the step loop, as DualSPHysics prints its own profile at the end of a
//! run: the neighbour search, the force pass (momentum with its wall terms), the continuity pass,
//! the rest of the step (integration, the Δt limit, the guard), the sensors and diagnostics, and
//! the output. Two `Instant` reads per phase per step (tens of ns against a step of ms).

use std::time::Duration;

/// Accumulated wall time per phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Neighbour-list builds and the Verlet list's displacement checks.
    pub neighbours: Duration,
    /// How many times the neighbour list was built.
    pub neighbour_builds: u64,
    /// Fused evaluations by half pairs ([`crate::physics::half`]), and those of them that fell
    /// back to the two-sided pass (the particle order had degraded).
    pub half_evaluations: u64,
    pub half_fallbacks: u64,
    /// Σ over the half-pair evaluations of the chunk buffers' span in fluid particles over the
    /// fluid count (its mean is how far the particle order keeps neighbours in index; the
    /// pass falls back above [`crate::physics::half::MAX_SPAN`]).
    pub half_span: f64,
    /// Σ of the half-pair pass's chunk times and of its loop's wall time times the threads
    /// (`HalfScratch::busy_total`, `capacity`): the share of the threads' time it kept busy.
    pub half_busy: Duration,
    pub half_capacity: Duration,
    /// Cell sorts of the fluid ([`super::reorder`]).
    pub reorders: u64,
    /// Variable h: the most Newton iterations one particle's h took in any solve (0 without
    /// variable h; [`crate::physics::rates::H_NEWTON_CAP`] means a solve did not converge).
    pub h_newton_max: usize,
    /// The momentum pass: pressure, viscosity, wall terms and forces, gravity, XSPH.
    pub forces: Duration,
    /// The continuity pass (with density diffusion and its gradient pass).
    pub continuity: Duration,
    /// Whole steps (`Simulation::step`), the three passes above included.
    pub step: Duration,
    /// Probes, gauges and the diagnostics rows.
    pub diagnostics: Duration,
    /// Frames, series and recordings written.
    pub output: Duration,
}

impl PhaseTimes {
    /// The rest of the step: integration, Δt limit, guard (and the implicit solve).
    pub fn integration(&self) -> Duration {
        self.step
            .saturating_sub(self.neighbours + self.forces + self.continuity)
    }

    /// The phases and their shares of the total, for the end-of-run report.
    pub fn rows(&self) -> Vec<(&'static str, Duration)> {
        vec![
            ("neighbours", self.neighbours),
            ("forces", self.forces),
            ("continuity", self.continuity),
            ("integration", self.integration()),
            ("diagnostics", self.diagnostics),
            ("output", self.output),
        ]
    }

    /// One line: each phase's seconds and share, e.g. `neighbours 3.1 s (18 %), …`.
    pub fn summary(&self) -> String {
        let rows = self.rows();
        let total: f64 = rows.iter().map(|r| r.1.as_secs_f64()).sum();
        rows.iter()
            .map(|(name, d)| {
                let s = d.as_secs_f64();
                format!(
                    "{name} {s:.2} s ({:.0} %)",
                    if total > 0.0 { 100.0 * s / total } else { 0.0 }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
            + &format!("; {} neighbour-list builds", self.neighbour_builds)
            + &if self.reorders > 0 {
                format!(", {} cell sorts", self.reorders)
            } else {
                String::new()
            }
            + &if self.half_evaluations > 0 {
                format!(
                    "; each pair once in {} of {} evaluations ({} fell back to two-sided; chunk buffers {:.2}× the fluid on average)",
                    self.half_evaluations - self.half_fallbacks,
                    self.half_evaluations,
                    self.half_fallbacks,
                    self.half_span / self.half_evaluations as f64
                ) + &if self.half_capacity.is_zero() {
                    String::new()
                } else {
                    format!(
                        "; its chunks took {:.2} s of the threads' time and kept them {:.1} % busy",
                        self.half_busy.as_secs_f64(),
                        100.0 * self.half_busy.as_secs_f64() / self.half_capacity.as_secs_f64()
                    )
                }
            } else {
                String::new()
            }
            + &match self.h_newton_max {
                0 => String::new(),
                n if n >= crate::physics::rates::H_NEWTON_CAP => format!(
                "; variable h: a solve stopped at the cap of {n} Newton iterations (not converged)"
            ),
                n => format!("; variable h: at most {n} Newton iterations"),
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integration_is_the_rest_of_the_step() {
        let p = PhaseTimes {
            neighbours: Duration::from_millis(2),
            forces: Duration::from_millis(5),
            continuity: Duration::from_millis(3),
            step: Duration::from_millis(13),
            diagnostics: Duration::from_millis(1),
            output: Duration::from_millis(4),
            neighbour_builds: 0,
            half_evaluations: 0,
            half_fallbacks: 0,
            half_span: 0.0,
            half_busy: Duration::ZERO,
            half_capacity: Duration::ZERO,
            reorders: 0,
            h_newton_max: 0,
        };
        assert_eq!(p.integration(), Duration::from_millis(3));
        let s = p.summary();
        assert!(s.contains("forces 0.01 s (28 %)"), "{s}");
        assert!(s.contains("integration 0.00 s (17 %)"), "{s}");
        assert!(!s.contains("pair once"), "{s}");
        assert!(!s.contains("variable h"), "{s}");
        let v = PhaseTimes {
            h_newton_max: 4,
            ..p
        };
        assert!(v
            .summary()
            .ends_with("; variable h: at most 4 Newton iterations"));
        let capped = PhaseTimes {
            h_newton_max: crate::physics::rates::H_NEWTON_CAP,
            ..p
        };
        assert!(
            capped.summary().ends_with("(not converged)"),
            "{}",
            capped.summary()
        );
        let h = PhaseTimes {
            half_evaluations: 40,
            half_fallbacks: 3,
            half_span: 50.0,
            reorders: 2,
            ..p
        };
        assert!(
            h.summary().contains("builds, 2 cell sorts;"),
            "{}",
            h.summary()
        );
        assert!(
            h.summary().ends_with(
                "each pair once in 37 of 40 evaluations (3 fell back to two-sided; chunk buffers 1.25× the fluid on average)"
            ),
            "{}",
            h.summary()
        );
        let busy = PhaseTimes {
            half_busy: Duration::from_millis(19),
            half_capacity: Duration::from_millis(20),
            ..h
        };
        assert!(
            busy.summary()
                .ends_with("the fluid on average); its chunks took 0.02 s of the threads' time and kept them 95.0 % busy"),
            "{}",
            busy.summary()
        );
    }
}
