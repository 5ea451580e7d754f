//! Open-topped tanks (`domain.open_top`): a fluid particle that rises above the tank's top is
//! removed from the run and counted, as DualSPHysics excludes the particles that leave its
//! domain. What it carries out (mass, kinetic, potential and internal energy, evaluated by the
//! same [`crate::diagnostics::compute`] as the ledger) goes to the ledger's outflow, so that
//! mass and energy still balance: Σm + outflow mass is the initial mass to round-off. The
//! counters are [`Outflow`], a field of the simulation.

use super::state::{Outflow, Simulation};
use crate::particles::{Kind, Particles};

impl Simulation {
    /// Remove the fluid particles above the open top (no-op for a closed tank). Returns how
    /// many were removed.
    pub(crate) fn remove_outflow(&mut self) -> usize {
        let Some(top) = self.outflow.top else {
            return 0;
        };
        let nf = self.parts.n_fluid;
        let gone: Vec<usize> = (0..nf)
            .filter(|&i| self.parts.position[i][1] > top)
            .collect();
        if gone.is_empty() {
            return 0;
        }
        self.remove(&gone);
        gone.len()
    }

    /// Remove the fluid particles `gone` (ascending indices below n_fluid), crediting what
    /// they carry to the outflow.
    pub(crate) fn remove(&mut self, gone: &[usize]) {
        let mut out = Particles::<2>::default();
        for &i in gone {
            let p = &self.parts;
            out.push(
                Kind::Fluid,
                p.position[i],
                p.velocity[i],
                p.density[i],
                p.mass[i],
            );
            let last = out.len() - 1;
            out.pressure[last] = p.pressure[i];
        }
        let row = crate::diagnostics::compute(
            self.t,
            self.step,
            0.0,
            &out,
            &self.eos,
            self.gravity,
            0.0,
            0.0,
            &vec![1.0; gone.len()],
            crate::diagnostics::DensityError::Density,
        );
        let o = &mut self.outflow;
        o.count += gone.len() as u64;
        o.mass += row.mass;
        o.energy += row.kinetic_energy + row.potential_energy + row.internal_energy;
        let mut keep = vec![true; self.parts.len()];
        for &i in gone {
            keep[i] = false;
            if let Some(&id) = o.origin.get(i) {
                o.removed.push(id);
            }
        }
        for a in self.per_particle() {
            a.retain_mask(&keep);
        }
        self.parts.n_fluid -= gone.len();
        self.two_step.fresh = false;
        // The neighbour list and the rates refer to the old numbering.
        self.verlet.invalidate();
        self.rates_valid = false;
    }

    /// Repeat a saved run's removals on a simulation freshly built from its scene (resume).
    pub(crate) fn replay_outflow(&mut self, saved: &Outflow) {
        let mut gone: Vec<usize> = saved.removed.iter().map(|&id| id as usize).collect();
        gone.sort_unstable();
        gone.retain(|&i| i < self.parts.n_fluid);
        if !gone.is_empty() {
            self.remove(&gone);
        }
        // The counters are the saved ones; the removal height and the surviving indices are
        // the scene's (the same, unless the checkpoint predates the open top).
        let (top, origin) = (self.outflow.top, std::mem::take(&mut self.outflow.origin));
        self.outflow = Outflow {
            top,
            origin,
            ..saved.clone()
        };
    }
}

#[cfg(test)]
mod open_top {
    use crate::scene::{Scene, Source};
    use crate::sim::{run, RunOptions, Simulation};

    /// A block thrown upwards at 4 m/s in a tank whose top is open: part of it leaves.
    const JET: &str = r#"
name = "jet"
description = "a fluid block thrown up through an open top"
[domain]
lo = [0.0, 0.0]
hi = [0.3, 0.3]
open_top = true
[fluid]
rho0 = 1000.0
c0 = 40.0
[particles]
dx = 0.01
kernel = "cubic-spline"
h_dx = 1.3
[[block]]
shape = "rectangle"
lo = [0.1, 0.05]
hi = [0.2, 0.15]
velocity = ["0", "4"]
[physics]
density = "continuity"
gravity = [0.0, -9.81]
artificial_viscosity = { alpha = 0.1, beta = 0.0 }
[boundary]
model = "dynamic"
[integrator]
scheme = "leapfrog"
[time]
end = 0.06
[output]
every = 0.01
"#;

    fn jet(sets: &[&str]) -> crate::Result<Scene> {
        let src = Source {
            file: "jet.toml".into(),
            text: JET.into(),
        };
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scene::parse(&src, &sets)
    }

    /// The dynamic walls leave the lid out: no wall particle above the top, the other faces
    /// as in the closed tank.
    #[test]
    fn the_open_tank_has_no_lid() {
        let open = Simulation::new(jet(&[]).unwrap()).unwrap();
        let closed = Simulation::new(jet(&["domain.open_top=false"]).unwrap()).unwrap();
        let above = |s: &Simulation| {
            s.parts.position[s.parts.n_fluid..]
                .iter()
                .filter(|x| x[1] > 0.3)
                .count()
        };
        let below = |s: &Simulation| {
            s.parts.position[s.parts.n_fluid..]
                .iter()
                .filter(|x| x[1] < 0.3)
                .count()
        };
        println!(
            "wall particles above the top: open {}, closed {}",
            above(&open),
            above(&closed)
        );
        assert_eq!(above(&open), 0);
        assert!(above(&closed) > 0);
        assert_eq!(below(&open), below(&closed));
    }

    /// Removing particles moves their mass and energy from the fluid to the outflow: the
    /// ledger's mass + outflow and its total energy are the same before and after, to
    /// round-off, and the arrays stay consistent.
    #[test]
    fn a_removal_moves_mass_and_energy_to_the_outflow() {
        let mut s = Simulation::new(jet(&[]).unwrap()).unwrap();
        for _ in 0..20 {
            s.step(1.0).unwrap();
        }
        let before = s.diagnostics(0.0).unwrap();
        let (n, nf) = (s.parts.len(), s.parts.n_fluid);
        s.remove(&[0, 7, nf - 1]);
        let after = s.diagnostics(0.0).unwrap();
        println!(
            "mass {:.15e} → {:.15e} + outflow {:.15e}; E_total {:.15e} → {:.15e} (outflow energy {:.6e})",
            before.mass, after.mass, after.outflow_mass, before.total_energy, after.total_energy,
            after.outflow_energy
        );
        assert_eq!(s.parts.n_fluid, nf - 3);
        assert_eq!(s.parts.len(), n - 3);
        assert_eq!(s.rates.accel.len(), n - 3);
        assert_eq!(s.crossed.len(), n - 3);
        assert_eq!(after.removed, 3.0);
        assert!(after.outflow_mass > 0.0 && after.outflow_energy != 0.0);
        let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs());
        assert!(rel(before.mass, after.mass + after.outflow_mass) < 1e-14);
        assert!(rel(before.total_energy, after.total_energy) < 1e-13);
        // The next step runs on the new numbering.
        s.step(1.0).unwrap();
    }

    /// A resume repeats the saved removals and keeps the saved counters, but the removal
    /// height and the surviving indices are the fresh simulation's: a checkpoint written
    /// before the top was opened (no height, no indices) resumes with the scene's open top.
    #[test]
    fn a_replay_keeps_the_saved_counters_and_the_scenes_height_and_indices() {
        let mut s = Simulation::new(jet(&[]).unwrap()).unwrap();
        s.remove(&[0, 7]);
        let mut saved = s.outflow.clone();
        saved.top = None;
        saved.origin.clear();
        let mut fresh = Simulation::new(jet(&[]).unwrap()).unwrap();
        let top = fresh.outflow.top;
        fresh.replay_outflow(&saved);
        println!(
            "top {:?}, {} removed, {} surviving indices",
            fresh.outflow.top,
            fresh.outflow.count,
            fresh.outflow.origin.len()
        );
        assert!(top.is_some());
        assert_eq!(fresh.outflow.top, top);
        assert_eq!(
            (fresh.outflow.count, fresh.outflow.mass),
            (2, s.outflow.mass)
        );
        assert_eq!(fresh.outflow.removed, s.outflow.removed);
        assert_eq!(fresh.outflow.origin, s.outflow.origin);
        assert_eq!(fresh.parts.position, s.parts.position);
    }

    /// The run: fluid above the top is removed (not a crossing, not a stop), the count is in
    /// the diagnostics, mass + outflow stays the initial mass; the closed tank removes none.
    #[test]
    fn fluid_that_rises_above_an_open_top_is_removed_and_counted() {
        let open = run(jet(&[]).unwrap(), &RunOptions::default()).unwrap();
        let closed = run(
            jet(&["domain.open_top=false"]).unwrap(),
            &RunOptions::default(),
        )
        .unwrap();
        let (first, last) = (&open.rows[0], open.rows.last().unwrap());
        println!(
            "open top: {} of {} fluid particles removed by t = {} s, mass {:.6e} + outflow {:.6e} = {:.15e} (initial {:.15e}); closed: {} removed",
            last.removed,
            open.final_state.n_fluid as f64 + last.removed,
            last.t,
            last.mass,
            last.outflow_mass,
            last.mass + last.outflow_mass,
            first.mass,
            closed.rows.last().unwrap().removed
        );
        assert!(last.removed >= 10.0, "{}", last.removed);
        assert_eq!(open.final_state.n_fluid as f64 + last.removed, 100.0);
        assert!(open.final_state.position[..open.final_state.n_fluid]
            .iter()
            .all(|x| x[1] <= 0.3));
        assert!(((last.mass + last.outflow_mass) - first.mass).abs() < 1e-12 * first.mass);
        assert_eq!(closed.rows.last().unwrap().removed, 0.0);
        assert_eq!(closed.final_state.n_fluid, 100);
    }

    /// A checkpoint of a run that removed particles resumes on a fresh simulation of the same
    /// scene: the removals are replayed, then the arrays put back, and the next step is the
    /// same bit for bit as the uninterrupted run's; so too with the particles sorted by cell
    /// every 3 steps (the checkpoint's order is put back from each particle's initial index).
    #[test]
    fn a_checkpoint_after_removals_resumes_bit_for_bit() {
        for sets in [["particles.reorder=0"], ["particles.reorder=3"]] {
            resumes_after_removals(&sets);
        }
    }

    fn resumes_after_removals(sets: &[&str]) {
        let scene = jet(sets).unwrap();
        let mut a = Simulation::new(scene.clone()).unwrap();
        while a.outflow.count < 5 {
            a.step(1.0).unwrap();
        }
        let driver = crate::sim::checkpoint::DriverState::at_start(0.06, 0.01);
        let cp = crate::sim::checkpoint::Checkpoint::capture(&a, String::new(), driver);
        let mut b = Simulation::new(scene).unwrap();
        cp.restore(&mut b).unwrap();
        println!(
            "{sets:?}: removed {} by step {} ({} cell sorts); resumed with {} fluid of {}",
            a.outflow.count,
            a.step,
            a.phases.reorders,
            b.parts.n_fluid,
            a.parts.n_fluid + a.outflow.count as usize
        );
        assert_eq!(a.phases.reorders > 0, sets[0].ends_with('3'));
        assert_eq!(b.parts.n_fluid, a.parts.n_fluid);
        assert_eq!(b.outflow.count, a.outflow.count);
        assert_eq!(b.outflow.origin, a.outflow.origin);
        for _ in 0..3 {
            a.step(1.0).unwrap();
            b.step(1.0).unwrap();
        }
        assert_eq!(a.parts.position, b.parts.position);
        assert_eq!(a.parts.velocity, b.parts.velocity);
        assert_eq!(a.outflow.mass.to_bits(), b.outflow.mass.to_bits());
    }

    /// A run whose fluid has all left stops with an error naming the option and the time,
    /// not with an empty state (the whole block rises above the top by t ≈ 0.08 s).
    #[test]
    fn a_run_whose_fluid_has_all_left_stops_naming_the_open_top() {
        match run(jet(&["time.end=0.2"]).unwrap(), &RunOptions::default()) {
            Err(e) => {
                let e = e.to_string();
                println!("{e}");
                assert!(e.contains("domain.open_top") && e.contains("every fluid particle"));
            }
            Ok(s) => panic!("finished with {} fluid particles", s.final_state.n_fluid),
        }
    }

    /// Models that close every face, and the implicit mode, refuse an open top by name.
    #[test]
    fn an_open_top_is_refused_where_it_is_not_built() {
        for (sets, says) in [
            (
                vec!["boundary.model=\"lennard-jones\""],
                "closes the box on every face",
            ),
            (
                vec![
                    "integrator.scheme=\"isph\"",
                    "physics.negative_pressure=\"clamp\"",
                ],
                "the implicit mode does not remove particles",
            ),
        ] {
            let e = jet(&sets).unwrap_err().to_string();
            println!("{e}");
            assert!(e.contains("open_top") && e.contains(says), "{e}");
        }
    }
}
