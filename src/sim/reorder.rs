//! Cell-sorted particle order (issue 11): every `particles.reorder` steps the fluid particles
//! are put in the order of the cells of the neighbour grid they are in (cells of the Verlet
//! list's radius R + s), row after row, so that a particle's neighbours stay close to it in
//! memory and in index however the flow has mixed the fluid. DualSPHysics sorts its particles
//! by cell at every step (its cell list is rebuilt every step); verisph's Verlet list lasts tens
//! of steps, so the sort runs at a fixed interval of steps and builds the list at once in the
//! new order.
//!
//! A row runs along the axis on which the fluid spans fewer cells, so that the partners of a
//! particle lie within about one row of it: that keeps the chunk buffers of the half-pair pass
//! ([`crate::physics::half`]) short. Within a cell the particles keep their previous order (a
//! stable sort), so the order is a function of the state only: the same on any number of threads,
//! and the same in a run resumed from a checkpoint (which holds the particles in their sorted
//! order and each one's initial index, [`super::state::Outflow::origin`]). A sorted run is the
//! unsorted one to round-off, not bit for bit: a row of the neighbour list lists a cell's
//! particles in index order, so two particles whose order the sort swapped are summed in the
//! other order once they share a cell (and the half pairs split the pairs by index).
//!
//! Every per-particle array of the simulation is permuted by one list
//! ([`Simulation::per_particle`]), the same one that the open top's removal compacts, so that a
//! new array cannot be forgotten by one of them. The wall particles are not moved (they follow
//! the fluid, in their build order). The output frames are written in the initial order
//! ([`crate::output::Frame::from_particles`] sorts by the initial index), so a frame's particle k is
//! the same particle in every frame, as without the sort.

use super::state::Simulation;

// The scene's default interval, [`crate::scene::REORDER_EVERY`] = 100 steps: the list is built
// once more each time (one build per ~33 steps at the benchmark dam break's rate), and the order
// has not degraded measurably in 100 steps of a dam break (a particle moves a few spacings).

/// A per-particle array: compacted by the open top's removal, permuted by the sort. The fluid
/// particles come first in every array; an array of the fluid only is shorter, and an unused
/// one empty.
pub(crate) trait PerParticle {
    /// Keep the entries where `keep` holds.
    fn retain_mask(&mut self, keep: &[bool]);
    /// Entry k becomes the former entry `order[k]`, for k below `order.len()` (the fluid), in
    /// place (by the permutation's cycles), `done` (of `order.len()`) marking the entries set.
    fn gather(&mut self, order: &[usize], done: &mut [bool]);
}

impl<T: Copy> PerParticle for Vec<T> {
    fn retain_mask(&mut self, keep: &[bool]) {
        if self.is_empty() {
            return;
        }
        let mut k = keep.iter();
        self.retain(|_| *k.next().unwrap_or(&true));
    }

    fn gather(&mut self, order: &[usize], done: &mut [bool]) {
        if self.len() < order.len() {
            // An unused (empty) array.
            return;
        }
        done.fill(false);
        for start in 0..order.len() {
            if done[start] {
                continue;
            }
            // The cycle start ← order[start] ← order[order[start]] ← … ← start: each entry is
            // read before it is overwritten, the first one kept aside.
            let first = self[start];
            let mut k = start;
            loop {
                done[k] = true;
                let from = order[k];
                if from == start {
                    self[k] = first;
                    break;
                }
                self[k] = self[from];
                k = from;
            }
        }
    }
}

/// The cell-sorted order of particles in the cells `cells` (a cell grid's coordinates), into
/// `order`: the indices sorted by (row, column) of their cells, a row along the axis the
/// particles span fewer cells on, ties in index order (the order of a stable sort).
pub fn cell_order(cells: &[[usize; 2]], order: &mut Vec<usize>) {
    let span = |a: usize| {
        let (mn, mx) = cells
            .iter()
            .fold((usize::MAX, 0), |(mn, mx), c| (mn.min(c[a]), mx.max(c[a])));
        mx.saturating_sub(mn)
    };
    // The fast axis (a row) is the one of fewer cells.
    let fast = if span(0) <= span(1) { 0 } else { 1 };
    let slow = 1 - fast;
    order.clear();
    order.extend(0..cells.len());
    // The index breaks ties, so the keys are distinct and the unstable sort (which allocates
    // nothing) gives the stable order.
    order.sort_unstable_by_key(|&i| (cells[i][slow], cells[i][fast], i));
}

impl Simulation {
    /// Whether the fluid is sorted before the step after `self.step`: every
    /// `particles.reorder` steps (never at step 0, whose order is the lattice's), in an
    /// explicit run whose rates use the Verlet list.
    pub(crate) fn reorder_due(&self) -> bool {
        let every = self.scene.particles.reorder;
        every > 0
            && self.step > 0
            && self.step % every == 0
            && self.isph.is_none()
            && self.verlet.support > 0.0
    }

    /// Sort the fluid particles by cell, permute every per-particle array the same way and
    /// build the Verlet list in the new order (at the radius the list had). Returns whether the
    /// order changed.
    pub(crate) fn reorder_fluid(&mut self) -> crate::Result<bool> {
        let nf = self.parts.n_fluid;
        let radius = self.verlet.support + self.verlet.skin;
        let mut sc = std::mem::take(&mut self.sort);
        crate::neighbours::CellGrid::cells_of(
            &self.domain,
            radius,
            &self.parts.position[..nf],
            &mut sc.cells,
        )?;
        cell_order(&sc.cells, &mut sc.order);
        self.phases.reorders += 1;
        if sc.order.iter().enumerate().all(|(k, &i)| k == i) {
            self.sort = sc;
            return Ok(false);
        }
        if self.outflow.origin.len() != self.parts.len() {
            self.outflow.origin = (0..self.parts.len() as u32).collect();
        }
        sc.done.resize(nf, false);
        for a in self.per_particle() {
            a.gather(&sc.order, &mut sc.done);
        }
        self.sort = sc;
        let (support, pos) = (self.verlet.support, &self.parts.position);
        self.verlet.invalidate();
        let built = self
            .verlet
            .refresh(&mut self.nl, &self.domain, support, pos)?;
        self.phases.neighbour_builds += built as u64;
        Ok(true)
    }

    /// Put a simulation built from the scene (particles in their initial order, less the
    /// open top's removals) in the order of `origin`, the initial index of each particle of a
    /// saved state (a checkpoint of a sorted run).
    pub(crate) fn put_in_order(&mut self, origin: &[u32]) -> crate::Result<()> {
        let nf = self.parts.n_fluid;
        let mine: Vec<u32> = if self.outflow.origin.len() == self.parts.len() {
            self.outflow.origin.clone()
        } else {
            (0..self.parts.len() as u32).collect()
        };
        if origin.len() != mine.len() || origin == mine.as_slice() {
            return Ok(());
        }
        // `mine` is ascending (the built order, less removals): each saved index by bisection.
        let order = origin[..nf]
            .iter()
            .map(|id| mine[..nf].binary_search(id).ok())
            .collect::<Option<Vec<usize>>>()
            .ok_or_else(|| crate::Error::Setting {
                field: "--resume".into(),
                reason: "the checkpoint's particle order names particles this scene does not build: it is not this scene's".into(),
            })?;
        self.outflow.origin = mine;
        let mut done = vec![false; nf];
        for a in self.per_particle() {
            a.gather(&order, &mut done);
        }
        self.verlet.invalidate();
        Ok(())
    }

    /// Every per-particle array of the simulation (fluid first; see [`PerParticle`]).
    pub(crate) fn per_particle(&mut self) -> [&mut dyn PerParticle; 23] {
        let p = &mut self.parts;
        let r = &mut self.rates;
        let ts = &mut self.two_step;
        [
            &mut p.position,
            &mut p.velocity,
            &mut p.density,
            &mut p.pressure,
            &mut p.mass,
            &mut p.kind,
            &mut r.accel,
            &mut r.drho,
            &mut r.visc,
            &mut r.sound,
            &mut r.press,
            &mut r.vol,
            &mut self.xsph,
            &mut self.rho_grad,
            &mut self.half,
            &mut self.scratch,
            &mut self.hs,
            &mut self.omega,
            &mut self.crossed,
            &mut ts.velocity,
            &mut ts.density,
            &mut ts.written,
            &mut self.outflow.origin,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn order_of(cells: &[[usize; 2]]) -> Vec<usize> {
        let mut order = vec![7; 3];
        cell_order(cells, &mut order);
        order
    }

    fn cells_at(
        domain: &crate::neighbours::Domain<2>,
        radius: f64,
        pos: &[[f64; 2]],
    ) -> crate::Result<Vec<[usize; 2]>> {
        let mut cells = vec![[9, 9]];
        crate::neighbours::CellGrid::cells_of(domain, radius, pos, &mut cells)?;
        Ok(cells)
    }

    /// Rows along the narrow axis, cells in order, ties in index order; a permutation.
    #[test]
    fn the_order_runs_row_by_row_along_the_narrow_axis() {
        // A tall strip (2 cells wide in x, 3 in y), given top to bottom.
        let cells = [[0, 2], [1, 2], [1, 0], [0, 1], [0, 0], [1, 0]];
        let order = order_of(&cells);
        // y is slow: the cell rows y = 0, 1, 2, x within a row; the tie (2, 5) in index order.
        assert_eq!(order, vec![4, 2, 5, 3, 0, 1]);
        // A wide strip: x is slow.
        let wide: Vec<[usize; 2]> = cells.iter().map(|c| [c[1], c[0]]).collect();
        assert_eq!(order_of(&wide), order);
        // The grid's cells of positions: a cell of the domain [0, 1]² cut by radius 0.3 is 1/3.
        let domain = crate::neighbours::Domain::bounded([0.0, 0.0], [1.0, 1.0]);
        let at = cells_at(&domain, 0.3, &[[0.34, 0.99], [0.1, 1.0]]);
        assert_eq!(at.unwrap(), vec![[1, 2], [0, 2]]);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..cells.len()).collect::<Vec<_>>());
    }

    /// Gather moves entry order[k] to k in the fluid prefix, leaves the wall tail and an empty
    /// array alone; retain keeps the marked entries, of a fluid-only (shorter) array its
    /// fluid part, and leaves an empty one empty.
    #[test]
    fn gather_permutes_the_fluid_prefix_only() {
        let done = &mut [true; 3];
        let mut all = vec![10, 11, 12, 13, 14];
        all.gather(&[2, 0, 1], done);
        assert_eq!(all, [12, 10, 11, 13, 14]);
        let mut fluid_only = vec![10, 11, 12];
        fluid_only.gather(&[2, 0, 1], done);
        assert_eq!(fluid_only, [12, 10, 11]);
        let mut unused: Vec<f64> = Vec::new();
        unused.gather(&[2, 0, 1], done);
        assert!(unused.is_empty());
        // A permutation of several cycles (lengths 1, 2, 3 and 30), in place against the
        // gather from a copy.
        let mut order: Vec<usize> = vec![0, 2, 1, 4, 5, 3];
        order.extend((0..30).map(|k| 6 + (k * 7 + 3) % 30));
        let old: Vec<u64> = (0..order.len() as u64 + 4).map(|v| 1000 + v * v).collect();
        let mut inplace = old.clone();
        let mut done = vec![false; order.len()];
        inplace.gather(&order, &mut done);
        let want: Vec<u64> = (0..old.len())
            .map(|k| old[*order.get(k).unwrap_or(&k)])
            .collect();
        assert_eq!(inplace, want);
        let keep = [true, false, true, false, true];
        let mut all = vec![0, 1, 2, 3, 4];
        all.retain_mask(&keep);
        assert_eq!(all, [0, 2, 4]);
        let mut fluid = vec![10, 11, 12];
        fluid.retain_mask(&keep);
        assert_eq!(fluid, [10, 12]);
        let mut unused: Vec<i32> = Vec::new();
        unused.retain_mask(&keep);
        assert!(unused.is_empty());
    }

    /// `steps` steps of the dam break with dynamic walls and Fourtakas diffusion under `sets`.
    fn stepped(sets: &[&str], steps: usize) -> Simulation {
        let mut all: Vec<String> = [
            "particles.dx=0.005",
            "physics.density_diffusion.model=\"fourtakas\"",
            "physics.density_diffusion.delta=0.1",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        all.extend(sets.iter().map(|s| s.to_string()));
        let scene = crate::scene::Scene::load("dam-break-dynamic", &all)
            .unwrap_or_else(|e| panic!("{e}"))
            .0;
        let mut sim = Simulation::new(scene).unwrap();
        for _ in 0..steps {
            sim.step(1.0).unwrap();
        }
        sim
    }

    /// A run sorted every 7 steps is the unsorted run to round-off, particle by particle (each
    /// matched by its initial index): every per-particle array went with its particle. A
    /// forgotten one (the Verlet scheme's v^(n−1), leapfrog's rates carried into the next step,
    /// the masses) would put another particle's value in its place, an error of the order of
    /// the quantity itself. The runs are not equal bit for bit: a row of the list runs over the
    /// grid's cells in a fixed order and within a cell in index order, so once two particles
    /// whose order the sort swapped share a cell, their terms are summed in the other order
    /// (and the Verlet scheme's half pairs split the pairs by index, j > i). That is a relative
    /// round-off of n_pairs·ε ≈ 1e-14 per evaluation, grown over 60 steps of an impact-free
    /// collapse; 1e-9 of dx and of the sound speed leaves four orders for that growth and is
    /// eight below a misplaced value. The sort happened and changed the order.
    #[test]
    fn a_sorted_run_is_the_unsorted_run_to_round_off() {
        for scheme in ["verlet", "leapfrog", "symplectic-euler"] {
            let sch = format!("integrator.scheme=\"{scheme}\"");
            let plain = stepped(&[&sch, "particles.reorder=0"], 60);
            let sorted = stepped(&[&sch, "particles.reorder=7"], 60);
            assert_eq!(plain.phases.reorders, 0);
            assert_eq!(sorted.phases.reorders, 8, "{scheme}");
            let origin = &sorted.outflow.origin;
            let nf = sorted.parts.n_fluid;
            assert!(
                origin[..nf]
                    .iter()
                    .enumerate()
                    .any(|(k, &id)| k != id as usize),
                "{scheme}: the sort left the order as it was"
            );
            let (dx, c0) = (0.005, sorted.eos.c0);
            let (mut ex, mut ev, mut er) = (0.0f64, 0.0f64, 0.0f64);
            for (k, &id) in origin.iter().enumerate() {
                let i = id as usize;
                let (a, b) = (&sorted.parts, &plain.parts);
                assert_eq!(a.mass[k], b.mass[i]);
                assert_eq!(a.kind[k], b.kind[i]);
                for d in 0..2 {
                    ex = ex.max((a.position[k][d] - b.position[i][d]).abs() / dx);
                    ev = ev.max((a.velocity[k][d] - b.velocity[i][d]).abs() / c0);
                }
                er = er.max((a.density[k] - b.density[i]).abs() / b.density[i]);
            }
            assert!(
                (sorted.t - plain.t).abs() <= 1e-12 * plain.t,
                "{scheme}: the steps differ"
            );
            println!(
                "{scheme}: sorted against unsorted after 60 steps (8 sorts): |Δx|/dx {ex:.2e}, |Δv|/c0 {ev:.2e}, |Δρ|/ρ {er:.2e}"
            );
            assert!(ex < 1e-9 && ev < 1e-9 && er < 1e-9, "{scheme}");
        }
        // A sort puts the particles in the order of the cells of the list's radius R + s, and
        // builds the list (counted); a sort of a sorted state changes nothing and builds none.
        let mut sim = stepped(&["particles.reorder=7"], 7);
        let counted = sim.phases.neighbour_builds;
        assert!(sim.reorder_fluid().unwrap());
        assert_eq!(sim.phases.neighbour_builds, counted + 1);
        let nf = sim.parts.n_fluid;
        let radius = sim.verlet.support + sim.verlet.skin;
        let cells = cells_at(&sim.domain, radius, &sim.parts.position[..nf]).unwrap();
        assert_eq!(order_of(&cells), (0..nf).collect::<Vec<_>>());
        let (builds, origin) = (sim.verlet.builds, sim.outflow.origin.clone());
        assert!(!sim.reorder_fluid().unwrap());
        assert_eq!(sim.verlet.builds, builds);
        assert_eq!(sim.outflow.origin, origin);
    }

    /// A checkpoint of a run that never sorted (no initial indices kept) restores into the
    /// order the scene builds, and the next steps are the run's bit for bit.
    #[test]
    fn an_unsorted_checkpoint_restores_in_the_built_order() {
        let mut a = stepped(&["particles.reorder=0"], 5);
        assert!(a.outflow.origin.is_empty());
        let driver = crate::sim::checkpoint::DriverState::at_start(1.0, 0.01);
        let cp = crate::sim::checkpoint::Checkpoint::capture(&a, String::new(), driver);
        let mut b = stepped(&["particles.reorder=0"], 0);
        cp.restore(&mut b).unwrap();
        for _ in 0..3 {
            a.step(1.0).unwrap();
            b.step(1.0).unwrap();
        }
        assert_eq!(a.parts.position, b.parts.position);
        assert_eq!(a.parts.density, b.parts.density);
    }

    /// A frame lists the particles in their initial order: by `origin` when the run has sorted
    /// them, as stored when it has not (no origin, or an ascending one).
    #[test]
    fn a_frame_lists_the_particles_in_their_initial_order() {
        let mut p = crate::particles::Particles::<2>::default();
        for (k, x) in [[0.2, 0.0], [0.0, 1.0], [0.1, 2.0]].into_iter().enumerate() {
            p.push(
                crate::particles::Kind::Fluid,
                x,
                [k as f64, 0.0],
                1000.0 + k as f64,
                1.0,
            );
        }
        let f = crate::output::Frame::from_particles(0.0, 0, &p, &[2, 0, 1]);
        assert_eq!(f.x, [0.0, 0.1, 0.2]);
        assert_eq!(f.y, [1.0, 2.0, 0.0]);
        assert_eq!(f.vx, [1.0, 2.0, 0.0]);
        assert_eq!(f.density, [1001.0, 1002.0, 1000.0]);
        // No origin, an ascending one, one that does not cover every particle.
        for origin in [&[][..], &[0, 1, 2], &[0, 4, 9], &[1, 0]] {
            let f = crate::output::Frame::from_particles(0.0, 0, &p, origin);
            assert_eq!(f.x, [0.2, 0.0, 0.1], "{origin:?}");
        }
    }

    /// The runs that keep no Verlet list are not sorted (the sort has no list radius to cut
    /// cells by, and nothing to rebuild): variable h, searched at every evaluation at the
    /// largest h, and the implicit mode, whose solver state (the LU pattern, the unknowns'
    /// numbering) follows the particle order. Each runs its steps with a sort due every 2.
    #[test]
    fn runs_without_a_verlet_list_are_not_sorted() {
        for (scene, sets) in [
            (
                "taylor-green",
                vec![
                    "physics.variable_h=true",
                    "physics.density=\"summation\"",
                    "particles.dx=0.05",
                ],
            ),
            (
                "dam-break",
                vec![
                    "integrator.scheme=\"isph\"",
                    "boundary.model=\"ghost\"",
                    "boundary.lennard-jones=",
                    "particles.dx=0.01",
                ],
            ),
        ] {
            let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            all.push("particles.reorder=2".into());
            let scene_ = crate::scene::Scene::load(scene, &all).unwrap().0;
            let mut sim = Simulation::new(scene_).unwrap();
            for _ in 0..5 {
                sim.step(1.0).unwrap_or_else(|e| panic!("{scene}: {e}"));
            }
            assert_eq!(sim.phases.reorders, 0, "{scene}");
        }
    }
}
