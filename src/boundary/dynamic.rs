//! Dynamic boundary particles (dissertation 5.1.4; Dalrymple & Knio 2000; Crespo, Gómez-Gesteira
//! & Dalrymple 2007, CMC 5:173).
//!
//! Fixed wall particles on the fluid's lattice, in layers outside the tank, that take part in
//! the continuity equation and the equation of state like fluid particles but do not move; the
//! fluid feels them through the ordinary pressure and viscosity terms. Cheap; known to let
//! fast particles through (measured in the boundary comparison).

use super::Boundary;

pub struct DynamicParticles {
    pub layers: usize,
}

impl Boundary for DynamicParticles {
    fn name(&self) -> &'static str {
        "dynamic"
    }
}

/// Lattice nodes of the wall shell: the cell-centred lattice of spacing `dx` extended `layers`
/// nodes beyond each face of `[lo, hi]`, minus the nodes inside.
pub fn wall_shell(lo: [f64; 2], hi: [f64; 2], dx: f64, layers: usize) -> Vec<[f64; 2]> {
    let nx = ((hi[0] - lo[0]) / dx).round() as i64;
    let ny = ((hi[1] - lo[1]) / dx).round() as i64;
    let l = layers as i64;
    let mut pts = Vec::new();
    for j in -l..ny + l {
        for i in -l..nx + l {
            let inside = i >= 0 && i < nx && j >= 0 && j < ny;
            if !inside {
                pts.push([lo[0] + (i as f64 + 0.5) * dx, lo[1] + (j as f64 + 0.5) * dx]);
            }
        }
    }
    pts
}
