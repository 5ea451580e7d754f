//! SPH particle approximations (dissertation ch. 4, §4.3–4.4) as whole-field operators.
//!
//! Each operator sums the pair terms of [`crate::pairs::terms`] — the functions the solver's
//! loops call — over the pairs of a [`Neighbours`] source; the verification cases (`ops.*`)
//! run these, so a planted error in a pair term fails them. The operators only read a
//! [`NeighbourList`]; they never search. Each particle's result is a sum over its neighbours in
//! list order, so results are bitwise independent of thread count.

use crate::kernel::Kernel;
use crate::neighbours::{Domain, NeighbourList};
use crate::pairs::terms::{self, Regularisation};
use crate::pairs::Neighbours;
use nalgebra::SMatrix;
use rayon::prelude::*;

pub use crate::pairs::terms::{ClearyMonaghan, DivergenceForm, GradientForm};
pub use crate::pairs::ETA2_FACTOR;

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

impl<K: Kernel<D>, const D: usize> Sph<'_, K, D> {
    fn source(&self) -> Neighbours<'_, K, D> {
        Neighbours::new(
            &self.kernel,
            self.h,
            self.domain,
            self.positions,
            self.neighbours,
        )
    }

    fn map<T: Send>(&self, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
        (0..self.positions.len()).into_par_iter().map(f).collect()
    }

    /// Summation density ρ_i = Σ_j m_j W_ij (4.19 with f = ρ).
    pub fn density(&self, mass: &[f64]) -> Vec<f64> {
        let src = self.source();
        self.map(|i| {
            src.value_pairs(i)
                .map(|p| terms::summation(mass[p.j], &p))
                .sum()
        })
    }

    /// Shepard sum Σ_j V_j W_ij (= 1 for an exact partition of unity).
    pub fn shepard(&self, volume: &[f64]) -> Vec<f64> {
        self.density(volume)
    }

    /// Function approximation (4.19): f_i = Σ_j V_j f_j W_ij.
    pub fn interpolate(&self, f: &[f64], volume: &[f64]) -> Vec<f64> {
        let src = self.source();
        self.map(|i| {
            src.value_pairs(i)
                .map(|p| terms::summation(volume[p.j] * f[p.j], &p))
                .sum()
        })
    }

    /// Bonet & Lok (1999) correction matrices `L_i = M_i⁻¹`, `M_i = −Σ_j V_j ∇_i W_ij ⊗ x_ij`
    /// ([`terms::correction_moment`], [`terms::correction_matrix`] with the exact
    /// regularisation: a singular `M_i` gives the identity).
    pub fn bonet_lok(&self, volume: &[f64]) -> Vec<Mat<D>> {
        self.correction(volume, Regularisation::Exact)
            .into_iter()
            .map(|l| Mat::<D>::from_fn(|a, b| l[a][b]))
            .collect()
    }

    /// The correction matrices with the given regularisation.
    pub fn correction(&self, volume: &[f64], reg: Regularisation) -> Vec<[[f64; D]; D]> {
        let src = self.source();
        self.map(|i| {
            let mut m = [[0.0; D]; D];
            for p in src.pairs(i) {
                terms::correction_moment(volume[p.j], &p, &mut m);
            }
            terms::correction_matrix(m, reg)
        })
    }

    /// Gradient of a scalar field in the chosen form ([`terms::gradient`]), optionally with
    /// correction matrices L_i applied to the sum (Bonet–Lok).
    pub fn gradient(
        &self,
        f: &[f64],
        mass: &[f64],
        density: &[f64],
        form: GradientForm,
        correction: Option<&[Mat<D>]>,
    ) -> Vec<[f64; D]> {
        let src = self.source();
        self.map(|i| {
            let mut acc = [0.0; D];
            // j = i adds f_i ∇W(0) = 0 in every form; it is skipped as in the solver's loops.
            for p in src.pairs(i) {
                let j = p.j;
                let s = terms::gradient(form, mass[j], density[i], density[j], f[i], f[j]);
                for a in 0..D {
                    acc[a] += s * p.grad_w_ij[a];
                }
            }
            match correction {
                Some(l) => {
                    let l: [[f64; D]; D] =
                        std::array::from_fn(|a| std::array::from_fn(|b| l[i][(a, b)]));
                    terms::apply(&l, &acc)
                }
                None => acc,
            }
        })
    }

    /// Divergence of a vector field (4.36), correct or as printed ([`terms::divergence`]).
    pub fn divergence(
        &self,
        field: &[[f64; D]],
        mass: &[f64],
        density: &[f64],
        form: DivergenceForm,
    ) -> Vec<f64> {
        let src = self.source();
        self.map(|i| {
            src.pairs(i)
                .map(|p| {
                    let a_ij = crate::pairs::sub(&field[i], &field[p.j]);
                    terms::divergence(form, mass[p.j] / density[p.j], &a_ij, &p.grad_w_ij)
                })
                .sum()
        })
    }

    /// Naive kernel Laplacian (4.37): Σ_j V_j f_j ∇²W_ij ([`terms::laplacian_naive`]).
    pub fn laplacian_naive(&self, f: &[f64], mass: &[f64], density: &[f64]) -> Vec<f64> {
        self.map(|i| {
            self.neighbours
                .of(i)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let x = self
                        .domain
                        .separation(&self.positions[i], &self.positions[j]);
                    let r = crate::pairs::dot(&x, &x).sqrt();
                    let lap = self.kernel.laplacian(&x, r, self.h);
                    terms::laplacian_naive(mass[j] / density[j], f[j], lap)
                })
                .sum()
        })
    }

    /// Cleary–Monaghan Laplacian (4.42): `Σ_j c_ij (f_i − f_j)` with the pair coefficient
    /// [`terms::cleary_monaghan`] (factor 2 correct, 1 as printed), η² = 0.01h².
    pub fn laplacian_cm(
        &self,
        f: &[f64],
        mass: &[f64],
        density: &[f64],
        variant: ClearyMonaghan,
    ) -> Vec<f64> {
        let eta2 = ETA2_FACTOR * self.h * self.h;
        let src = self.source();
        self.map(|i| {
            src.pairs(i)
                .map(|p| {
                    terms::cleary_monaghan(variant, mass[p.j] / density[p.j], &p, eta2)
                        * (f[i] - f[p.j])
                })
                .sum()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbours::find_neighbours;

    /// Function approximation (4.19), f_i = Σ_j V_j f_j W_ij, of a linear f = 2 + 3x − 5y on a
    /// regular lattice: at a particle whose support is whole, the lattice is symmetric about it,
    /// so Σ_j V_j (x_j − x_i) W_ij = 0 and f_i = f(x_i) Σ_j V_j W_ij (its Shepard sum), to
    /// round-off (1e-12 of |f|). (Shard 8/10 of src/ops missed V_j f_j → V_j + f_j: no case
    /// interpolated a field other than ρ.)
    #[test]
    fn interpolation_of_a_linear_field_is_its_value_times_the_shepard_sum() {
        let (dx, h) = (0.1, 0.13);
        let mut pos = Vec::new();
        for j in 0..16 {
            for i in 0..16 {
                pos.push([i as f64 * dx, j as f64 * dx]);
            }
        }
        let domain = Domain::bounded([-0.5, -0.5], [2.0, 2.0]);
        let k = CubicSpline;
        let nl = find_neighbours(&domain, Kernel::<2>::support_radius(&k, h), &pos).unwrap();
        let sph = Sph {
            kernel: k,
            h,
            domain: &domain,
            positions: &pos,
            neighbours: &nl,
        };
        let f = |x: &[f64; 2]| 2.0 + 3.0 * x[0] - 5.0 * x[1];
        let vol = vec![dx * dx; pos.len()];
        let fi = sph.interpolate(&pos.iter().map(f).collect::<Vec<_>>(), &vol);
        let shepard = sph.shepard(&vol);
        let (mut worst, mut count) = (0.0f64, 0);
        for (i, x) in pos.iter().enumerate() {
            let whole = x.iter().all(|&c| (0.3..=1.2).contains(&c));
            if whole {
                count += 1;
                worst = worst.max((fi[i] - f(x) * shepard[i]).abs() / f(x).abs().max(1.0));
            }
        }
        println!(
            "{count} particles with a whole support: max |f_i − f(x_i) S_i| / |f| = {worst:.2e}"
        );
        assert!(count > 50);
        assert!(worst <= 1e-12, "{worst:e}");
    }
}
