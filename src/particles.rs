//! Particle storage: structure of arrays, fluid particles first, then wall particles.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum Kind {
    Fluid = 0,
    Wall = 1,
}

#[derive(Clone, Debug, Default)]
pub struct Particles<const D: usize> {
    pub position: Vec<[f64; D]>,
    pub velocity: Vec<[f64; D]>,
    pub density: Vec<f64>,
    pub pressure: Vec<f64>,
    pub mass: Vec<f64>,
    pub kind: Vec<Kind>,
    /// Number of fluid particles; indices `0..n_fluid` are fluid, the rest walls.
    pub n_fluid: usize,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    pub fn push(&mut self, kind: Kind, x: [f64; D], v: [f64; D], rho: f64, m: f64) {
        self.position.push(x);
        self.velocity.push(v);
        self.density.push(rho);
        self.pressure.push(0.0);
        self.mass.push(m);
        self.kind.push(kind);
        if kind == Kind::Fluid {
            self.n_fluid += 1;
        }
    }

    /// Keep the fluid-first order after pushes in any order.
    pub fn sort_fluid_first(&mut self) {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.sort_by_key(|&i| (self.kind[i] as u8, i));
        let p = |v: &Vec<[f64; D]>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let s = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        self.position = p(&self.position);
        self.velocity = p(&self.velocity);
        self.density = s(&self.density);
        self.pressure = s(&self.pressure);
        self.mass = s(&self.mass);
        self.kind = idx.iter().map(|&i| self.kind[i]).collect();
        self.n_fluid = self.kind.iter().filter(|k| **k == Kind::Fluid).count();
    }
}
