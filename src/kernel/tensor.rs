//! Tensor-product kernels (dissertation 4.32–4.35): W(x) = Π_j W_1D(|x_j|, h_j), h_x = h_y = h.
//!
//! The support is the box [−κh, κh]^D, so the neighbour-search radius is κh√D. The product of
//! unit-normalised 1D kernels is unit-normalised in D dimensions (Fubini), which the
//! verification suite checks by quadrature.

use super::{Kernel, RadialKernel};

#[derive(Clone, Copy, Debug, Default)]
pub struct TensorProduct<K: RadialKernel>(pub K);

impl<K: RadialKernel> TensorProduct<K> {
    #[inline(always)]
    fn w1(&self, x: f64, h: f64) -> f64 {
        self.0.w_r(1, x.abs(), h)
    }
    #[inline(always)]
    fn dw1(&self, x: f64, h: f64) -> f64 {
        self.0.dw_dr(1, x.abs(), h) * x.signum()
    }
}

impl<K: RadialKernel, const D: usize> Kernel<D> for TensorProduct<K> {
    fn name(&self) -> String {
        format!("tensor-{}", K::NAME)
    }
    fn support_radius(&self, h: f64) -> f64 {
        K::SUPPORT * h * (D as f64).sqrt()
    }
    fn value(&self, x_ij: &[f64; D], _r: f64, h: f64) -> f64 {
        x_ij.iter().map(|&x| self.w1(x, h)).product()
    }
    fn grad(&self, x_ij: &[f64; D], _r: f64, h: f64) -> [f64; D] {
        let w: [f64; D] = x_ij.map(|x| self.w1(x, h));
        std::array::from_fn(|a| {
            let mut g = self.dw1(x_ij[a], h);
            for (b, wb) in w.iter().enumerate() {
                if b != a {
                    g *= wb;
                }
            }
            g
        })
    }
    fn laplacian(&self, x_ij: &[f64; D], _r: f64, h: f64) -> f64 {
        let w: [f64; D] = x_ij.map(|x| self.w1(x, h));
        (0..D)
            .map(|a| {
                let mut t = self.0.d2w_dr2(1, x_ij[a].abs(), h);
                for (b, wb) in w.iter().enumerate() {
                    if b != a {
                        t *= wb;
                    }
                }
                t
            })
            .sum()
    }
    fn dw_dh(&self, x_ij: &[f64; D], _r: f64, h: f64) -> f64 {
        // Product rule over the D factors, each with ∂W_1D/∂h.
        let w: [f64; D] = x_ij.map(|x| self.w1(x, h));
        (0..D)
            .map(|a| {
                let mut t = self.0.dw_dh_r(1, x_ij[a].abs(), h);
                for (b, wb) in w.iter().enumerate() {
                    if b != a {
                        t *= wb;
                    }
                }
                t
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{CubicSpline, WendlandC2};

    /// A tensor-product kernel names its radial factor ("tensor-" + its name), so that output
    /// and verification rows tell it from the radial kernel.
    #[test]
    fn a_tensor_kernel_names_its_factor() {
        let names = [
            Kernel::<2>::name(&TensorProduct(CubicSpline)),
            Kernel::<2>::name(&TensorProduct(WendlandC2)),
        ];
        println!("{names:?}");
        assert_eq!(names, ["tensor-cubic-spline", "tensor-wendland-c2"]);
    }
}
