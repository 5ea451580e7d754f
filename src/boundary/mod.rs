//! Boundary models (dissertation ch. 5). A model is chosen in the scene (`[boundary] model`),
//! separately from the wall geometry (here: the faces of the tank `[domain]`).
//!
//! The solver sees a model through [`Boundary`], a once-per-step hook: wall particles that take
//! part in the SPH sums are added to the particle set at setup (dynamic particles), and forces
//! that act on fluid particles from outside the sums are added after the pair loop
//! (Lennard-Jones).

pub mod dynamic;
pub mod geometric;
pub mod lennard_jones;
pub mod mirror;
pub mod monaghan_kos;
pub mod registry;

use crate::neighbours::NeighbourList;
use crate::particles::Particles;
use crate::physics::rates::Rates;
use crate::physics::Tait;

pub trait Boundary: Send + Sync {
    fn name(&self) -> &'static str;
    /// Add wall accelerations to the fluid particles.
    fn add_forces(&self, _parts: &Particles<2>, _accel: &mut [[f64; 2]]) {}
    /// Correct positions and velocities after a drift (geometric confinement; the contact
    /// safeguard of the mirror models, which marks the particles it puts back in `crossed`).
    fn post_drift(&self, _parts: &mut Particles<2>, _crossed: &mut [bool]) {}
    /// Add the wall's images to the fluid's summation density (mirror models).
    fn add_density(&self, _parts: &Particles<2>, _nl: &NeighbourList, _rho: &mut [f64]) {}
    /// Add the wall's images to the continuity rate at positions `pos` (mirror models).
    fn add_continuity(
        &self,
        _pos: &[[f64; 2]],
        _parts: &Particles<2>,
        _nl: &NeighbourList,
        _drho: &mut [f64],
    ) {
    }
    /// Add the wall's images to the momentum equation (mirror models).
    fn add_rates(
        &self,
        _parts: &Particles<2>,
        _nl: &NeighbourList,
        _eos: &Tait,
        _rates: &mut Rates<2>,
    ) {
    }
}

/// No walls.
pub struct NoWalls;

impl Boundary for NoWalls {
    fn name(&self) -> &'static str {
        "none"
    }
}

/// Points along the faces of the box `[lo, hi]` with spacing close to `spacing` (corners
/// included once), for wall models that place particles on the wall line.
pub fn box_wall_points(lo: [f64; 2], hi: [f64; 2], spacing: f64) -> Vec<[f64; 2]> {
    let mut pts = Vec::new();
    let mut edge = |a: [f64; 2], b: [f64; 2]| {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = (len / spacing).round().max(1.0) as usize;
        for k in 0..n {
            let t = k as f64 / n as f64;
            pts.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    };
    edge([lo[0], lo[1]], [hi[0], lo[1]]);
    edge([hi[0], lo[1]], [hi[0], hi[1]]);
    edge([hi[0], hi[1]], [lo[0], hi[1]]);
    edge([lo[0], hi[1]], [lo[0], lo[1]]);
    pts
}
