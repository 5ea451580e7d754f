//! The explicit solver's neighbour list as a Verlet list: built at a search radius R + s (R the
//! kernel support, s the skin) and reused while no particle has moved more than s/2 from where
//! it was when the list was built, so that every pair closer than R at the evaluation positions
//! is in the list (two particles each moved at most s/2: their distance at the build was below
//! R + s). The pair sources filter r < R ([`crate::pairs::Neighbours`]); the loops that read the
//! list directly add the kernel's exact zeros beyond R (every kernel returns 0 for q ≥ κ), so a
//! sum differs from one over an exact list only in the order of its terms (round-off).
//!
//! Skin: s = 0.1 R (GROMACS' default Verlet buffer is of the same order; LAMMPS' 0.3σ at a
//! 2.5σ cut-off is 12 %): the lists hold 1.1² = 1.21× the pairs, and at the dam break's Δt a
//! list lasts tens of steps (the builds are counted in the phase report). A periodic dimension
//! shorter than three search radii R + s takes no skin (the grid needs three cells).
//!
//! The continuity pass of leapfrog runs at x^(n+½): the list is checked there too, so that pass
//! sees every pair within R at the positions it evaluates (before the Verlet list it used the
//! list of x^n and missed the pairs that entered the support in half a step).

use crate::error::Result;
use crate::neighbours::{Domain, NeighbourList, NeighbourSearch};
use rayon::prelude::*;

/// The skin as a fraction of the kernel support.
pub const SKIN_FRACTION: f64 = 0.1;

/// Where and at which radius the list was built.
#[derive(Clone, Debug, Default)]
pub struct VerletState {
    /// Positions at the last build (empty: no valid list).
    pub at: Vec<[f64; 2]>,
    /// The kernel support R the list serves.
    pub support: f64,
    /// The skin s of the last build.
    pub skin: f64,
    /// Lists built so far: what is derived from the list (the half pass's upper rows,
    /// [`crate::physics::half`]) is renewed when this changes.
    pub builds: u64,
    /// The search's kept buffers: a rebuild allocates only when the list outgrows them.
    pub search: NeighbourSearch<2>,
}

impl VerletState {
    /// Forget the list (another search overwrote it).
    pub fn invalidate(&mut self) {
        self.at.clear();
        self.support = 0.0;
    }

    /// The skin for support R in `domain`: s = [`SKIN_FRACTION`]·R unless a periodic dimension
    /// is shorter than 3(R + s).
    pub fn skin_for(domain: &Domain<2>, support: f64) -> f64 {
        let s = SKIN_FRACTION * support;
        let fits = (0..2).all(|a| !domain.periodic[a] || domain.length(a) >= 3.0 * (support + s));
        if fits {
            s
        } else {
            0.0
        }
    }

    /// Whether the list built at `self.at` covers every pair within `support` at `pos`.
    pub fn covers(&self, domain: &Domain<2>, support: f64, pos: &[[f64; 2]]) -> bool {
        if self.at.len() != pos.len() || self.support != support || self.skin <= 0.0 {
            return false;
        }
        let half2 = 0.25 * self.skin * self.skin;
        let max2 = pos
            .par_iter()
            .zip(self.at.par_iter())
            .map(|(x, x0)| {
                let d = domain.separation(x, x0);
                d[0] * d[0] + d[1] * d[1]
            })
            .reduce(|| 0.0, f64::max);
        max2 <= half2
    }

    /// The list at `pos`: kept if it still covers them, else rebuilt at R + s. Returns whether
    /// it was rebuilt.
    pub fn refresh(
        &mut self,
        nl: &mut NeighbourList,
        domain: &Domain<2>,
        support: f64,
        pos: &[[f64; 2]],
    ) -> Result<bool> {
        if self.covers(domain, support, pos) {
            return Ok(false);
        }
        let skin = Self::skin_for(domain, support);
        self.search.search(domain, support + skin, pos, nl)?;
        self.at.clear();
        self.at.extend_from_slice(pos);
        self.support = support;
        self.skin = skin;
        self.builds += 1;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::{brute_force, sorted_lists};

    /// Every pair within R at positions moved by up to s/2 is in the list built before the move;
    /// a move beyond s/2 is detected.
    #[test]
    fn the_list_covers_every_pair_until_a_particle_moves_half_the_skin() {
        let domain = Domain::bounded([0.0, 0.0], [1.0, 1.0]);
        let n = 30;
        let pos0: Vec<[f64; 2]> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                [(i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64]
            })
            .collect();
        let support = 2.6 / n as f64;
        let mut st = VerletState::default();
        let mut nl = NeighbourList::default();
        assert!(st.refresh(&mut nl, &domain, support, &pos0).unwrap());
        let skin = st.skin;
        assert!((skin - 0.1 * support).abs() < 1e-15);
        // Each particle moves by just under s/2 in a direction of its own.
        let moved: Vec<[f64; 2]> = pos0
            .iter()
            .enumerate()
            .map(|(k, x)| {
                let a = 2.399963 * k as f64;
                let r = 0.499 * skin;
                [x[0] + r * a.cos(), x[1] + r * a.sin()]
            })
            .collect();
        assert!(!st.refresh(&mut nl, &domain, support, &moved).unwrap());
        // The build count (what the half pass's upper rows are cut by) counts builds only.
        assert_eq!(st.builds, 1);
        let exact = brute_force(&domain, support, &moved);
        let r2 = support * support;
        let mut listed = 0;
        for i in 0..moved.len() {
            for &j in exact.of(i) {
                assert!(nl.of(i).contains(&j), "pair ({i}, {j}) within R missing");
            }
            listed += nl
                .of(i)
                .iter()
                .filter(|&&j| {
                    let d = domain.separation(&moved[i], &moved[j as usize]);
                    d[0] * d[0] + d[1] * d[1] < r2
                })
                .count();
        }
        assert_eq!(listed, exact.pair_count());
        // One particle beyond s/2: rebuilt, and the new list is the exact one at R + s.
        let mut far = moved.clone();
        far[17][0] = pos0[17][0] + 0.51 * skin;
        far[17][1] = pos0[17][1];
        assert!(st.refresh(&mut nl, &domain, support, &far).unwrap());
        assert_eq!(st.builds, 2);
        assert_eq!(
            sorted_lists(&nl),
            brute_force(&domain, support + skin, &far)
        );
    }

    /// A 10 × 10 lattice in the unit box and a list just built for it at support 0.25.
    fn built_on_a_lattice() -> (Domain<2>, Vec<[f64; 2]>, VerletState, NeighbourList) {
        let domain = Domain::bounded([0.0, 0.0], [1.0, 1.0]);
        let pos: Vec<[f64; 2]> = (0..100)
            .map(|k| [0.05 + 0.1 * (k % 10) as f64, 0.05 + 0.1 * (k / 10) as f64])
            .collect();
        let mut st = VerletState::default();
        let mut nl = NeighbourList::default();
        assert!(st.refresh(&mut nl, &domain, 0.25, &pos).unwrap());
        (domain, pos, st, nl)
    }

    /// Another search that overwrites the list (the implicit mode's, variable h's) invalidates
    /// the state: the next refresh rebuilds even though no particle moved.
    #[test]
    fn an_invalidated_list_is_rebuilt() {
        let (domain, pos, mut st, mut nl) = built_on_a_lattice();
        assert!(!st.refresh(&mut nl, &domain, 0.25, &pos).unwrap());
        st.invalidate();
        assert!(!st.covers(&domain, 0.25, &pos));
        assert!(st.refresh(&mut nl, &domain, 0.25, &pos).unwrap());
    }

    /// A list built for other particles does not cover these, even where none moved: one
    /// particle fewer (removed through the open top), or another support radius.
    #[test]
    fn a_list_covers_only_the_particles_and_support_it_was_built_for() {
        let (domain, pos, st, _) = built_on_a_lattice();
        assert!(st.covers(&domain, 0.25, &pos));
        assert!(!st.covers(&domain, 0.25, &pos[..99]), "one particle fewer");
        assert!(!st.covers(&domain, 0.2, &pos), "another support");
    }

    #[test]
    fn a_short_periodic_box_takes_no_skin() {
        let d = Domain::periodic([0.0, 0.0], [1.0, 1.0]);
        assert_eq!(VerletState::skin_for(&d, 0.32), 0.0);
        assert!((VerletState::skin_for(&d, 0.3) - 0.03).abs() < 1e-15);
    }
}
