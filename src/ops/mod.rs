//! SPH particle approximations (dissertation ch. 4, §4.3–4.4).
//!
//! Conventions: `x_ij = x_i − x_j`, `V_j = m_j/ρ_j`, `∇_i W_ij = (x_ij/r_ij) ∂W/∂r` (4.22).
//! The operators only read a [`NeighbourList`]; they never search. Each particle's result is a
//! sum over its neighbours in list order, so results are bitwise independent of thread count.

use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use nalgebra::SMatrix;
use rayon::prelude::*;

/// Which gradient approximation (4.21 and its standard relatives).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientForm {
    /// (4.21) with ∇ taken with respect to particle i: `Σ_j V_j f_j ∇_i W_ij`.
    Plain,
    /// `Σ_j V_j (f_j − f_i) ∇_i W_ij`: exact for constants, first-order consistent on a
    /// symmetric neighbourhood.
    Difference,
    /// `ρ_i Σ_j m_j (f_i/ρ_i² + f_j/ρ_j²) ∇_i W_ij`: the form whose pair terms are antisymmetric
    /// (momentum-conserving pressure gradient, E.4–E.9).
    Symmetric,
}

/// The divergence (4.36).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DivergenceForm {
    /// `Σ_j V_j (A_j − A_i)·∇_i W_ij`, which gives +d on A(x) = x.
    Correct,
    /// (4.36) as printed, `Σ_j V_j (A_i − A_j)·∇_i W_ij`: gives −d on A(x) = x (erratum).
    Printed,
}

/// The Cleary–Monaghan Laplacian (4.38–4.42; Cleary & Monaghan 1999, JCP 148:227).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClearyMonaghan {
    /// `2 Σ_j V_j f_ij (x_ij·∇_i W_ij)/(r_ij² + η²)`, the Taylor-consistent form.
    Correct,
    /// (4.42) as printed, without the factor 2: exactly one half of the Laplacian (erratum).
    Printed,
}

impl ClearyMonaghan {
    pub fn factor(self) -> f64 {
        match self {
            ClearyMonaghan::Correct => 2.0,
            ClearyMonaghan::Printed => 1.0,
        }
    }
}

/// η² = `ETA2_FACTOR`·h², the regulariser of (4.42), (2.45) and (C.1).
pub const ETA2_FACTOR: f64 = 0.01;

/// A D×D matrix (Bonet–Lok correction).
pub type Mat<const D: usize> = SMatrix<f64, D, D>;

/// The particle set and neighbourhoods an operator works on.
pub struct Sph<'a, K, const D: usize> {
    pub kernel: K,
    pub h: f64,
    pub domain: &'a Domain<D>,
    pub positions: &'a [[f64; D]],
    pub neighbours: &'a NeighbourList,
}

#[inline(always)]
fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<K: Kernel<D>, const D: usize> Sph<'_, K, D> {
    #[inline(always)]
    fn pair(&self, i: usize, j: usize) -> ([f64; D], f64) {
        let x = self
            .domain
            .separation(&self.positions[i], &self.positions[j]);
        let r = dot(&x, &x).sqrt();
        (x, r)
    }

    fn map<T: Send>(&self, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
        (0..self.positions.len()).into_par_iter().map(f).collect()
    }

    /// Summation density ρ_i = Σ_j m_j W_ij (4.19 with f = ρ).
    pub fn density(&self, mass: &[f64]) -> Vec<f64> {
        self.map(|i| {
            self.neighbours
                .of(i)
                .iter()
                .map(|&j| {
                    let (x, r) = self.pair(i, j as usize);
                    mass[j as usize] * self.kernel.value(&x, r, self.h)
                })
                .sum()
        })
    }

    /// Shepard sum Σ_j V_j W_ij (= 1 for an exact partition of unity).
    pub fn shepard(&self, volume: &[f64]) -> Vec<f64> {
        self.density(volume)
    }

    /// Function approximation (4.19): f_i = Σ_j V_j f_j W_ij.
    pub fn interpolate(&self, f: &[f64], volume: &[f64]) -> Vec<f64> {
        self.map(|i| {
            self.neighbours
                .of(i)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let (x, r) = self.pair(i, j);
                    volume[j] * f[j] * self.kernel.value(&x, r, self.h)
                })
                .sum()
        })
    }

    /// Bonet & Lok (1999) correction matrices `L_i = M_i⁻¹`, `M_i = −Σ_j V_j ∇_i W_ij ⊗ x_ij`,
    /// so that the corrected difference gradient with `L_i ∇_i W_ij` is exact for linear
    /// fields on any particle set. A singular `M_i` (too few neighbours) gives the identity.
    pub fn bonet_lok(&self, volume: &[f64]) -> Vec<Mat<D>> {
        self.map(|i| {
            let mut m = Mat::<D>::zeros();
            for &j in self.neighbours.of(i) {
                let j = j as usize;
                let (x, r) = self.pair(i, j);
                let g = self.kernel.grad(&x, r, self.h);
                for a in 0..D {
                    for b in 0..D {
                        m[(a, b)] -= volume[j] * g[a] * x[b];
                    }
                }
            }
            m.try_inverse().unwrap_or_else(Mat::<D>::identity)
        })
    }

    /// Gradient of a scalar field in the chosen form, optionally with Bonet–Lok matrices
    /// (applied to every ∇_i W_ij of particle i).
    pub fn gradient(
        &self,
        f: &[f64],
        mass: &[f64],
        density: &[f64],
        form: GradientForm,
        correction: Option<&[Mat<D>]>,
    ) -> Vec<[f64; D]> {
        self.map(|i| {
            let mut acc = [0.0; D];
            for &j in self.neighbours.of(i) {
                let j = j as usize;
                let (x, r) = self.pair(i, j);
                let mut g = self.kernel.grad(&x, r, self.h);
                if let Some(l) = correction {
                    let v = l[i] * nalgebra::SVector::<f64, D>::from(g);
                    g = std::array::from_fn(|a| v[a]);
                }
                let s = match form {
                    GradientForm::Plain => mass[j] / density[j] * f[j],
                    GradientForm::Difference => mass[j] / density[j] * (f[j] - f[i]),
                    GradientForm::Symmetric => {
                        density[i]
                            * mass[j]
                            * (f[i] / (density[i] * density[i]) + f[j] / (density[j] * density[j]))
                    }
                };
                for a in 0..D {
                    acc[a] += s * g[a];
                }
            }
            acc
        })
    }

    /// Divergence of a vector field (4.36), correct or as printed.
    pub fn divergence(
        &self,
        field: &[[f64; D]],
        mass: &[f64],
        density: &[f64],
        form: DivergenceForm,
    ) -> Vec<f64> {
        let sign = match form {
            DivergenceForm::Correct => 1.0,
            DivergenceForm::Printed => -1.0,
        };
        self.map(|i| {
            let mut acc = 0.0;
            for &j in self.neighbours.of(i) {
                let j = j as usize;
                let (x, r) = self.pair(i, j);
                let g = self.kernel.grad(&x, r, self.h);
                let d: [f64; D] = std::array::from_fn(|a| field[j][a] - field[i][a]);
                acc += mass[j] / density[j] * dot(&d, &g);
            }
            sign * acc
        })
    }

    /// Naive kernel Laplacian (4.37): Σ_j V_j f_j ∇²W_ij. Sensitive to particle disorder,
    /// because ∇²W changes sign inside the support.
    pub fn laplacian_naive(&self, f: &[f64], mass: &[f64], density: &[f64]) -> Vec<f64> {
        self.map(|i| {
            self.neighbours
                .of(i)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let (x, r) = self.pair(i, j);
                    mass[j] / density[j] * f[j] * self.kernel.laplacian(&x, r, self.h)
                })
                .sum()
        })
    }

    /// Cleary–Monaghan Laplacian (4.42): `c Σ_j V_j (f_i − f_j)(x_ij·∇_i W_ij)/(r² + η²)` with
    /// c = 2 (correct) or 1 (printed), η² = 0.01h².
    pub fn laplacian_cm(
        &self,
        f: &[f64],
        mass: &[f64],
        density: &[f64],
        variant: ClearyMonaghan,
    ) -> Vec<f64> {
        let eta2 = ETA2_FACTOR * self.h * self.h;
        let c = variant.factor();
        self.map(|i| {
            let mut acc = 0.0;
            for &j in self.neighbours.of(i) {
                let j = j as usize;
                let (x, r) = self.pair(i, j);
                let g = self.kernel.grad(&x, r, self.h);
                acc += mass[j] / density[j] * (f[i] - f[j]) * dot(&x, &g) / (r * r + eta2);
            }
            c * acc
        })
    }
}
