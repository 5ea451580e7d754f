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

    /// The derivatives of the product against central differences of the product itself (an
    /// independent path: only `value` is differenced): ∇W and ∂W/∂h from W, ∇²W from ∇W, at
    /// points whose components avoid the cubic spline's knots |x_j| = h, 2h, in 2D and 3D. Step
    /// ε = 10⁻⁵ h: truncation O(ε²) ~ 10⁻¹⁰ and round-off O(10⁻¹⁶/ε) ~ 10⁻¹¹ of the scale, so a
    /// tolerance of 10⁻⁷ of the largest derivative. (Shard 8/10 of src/kernel missed the 1D
    /// gradient factor replaced by 0: the symmetry case sees ∇W(x) + ∇W(−x) = 0 for any odd
    /// factor, zero included.)
    fn derivatives_match_differences<const D: usize, K: RadialKernel>(k: K, points: &[[f64; D]]) {
        let t = TensorProduct(k);
        let h = 0.7;
        let e = 1e-5 * h;
        let shifted = |x: &[f64; D], a: usize, s: f64| {
            let mut y = *x;
            y[a] += s;
            y
        };
        let w = |x: &[f64; D], h: f64| Kernel::<D>::value(&t, x, 0.0, h);
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for q in points {
            let x: [f64; D] = q.map(|c| c * h);
            let g = Kernel::<D>::grad(&t, &x, 0.0, h);
            let mut lap_fd = 0.0;
            for a in 0..D {
                let fd = (w(&shifted(&x, a, e), h) - w(&shifted(&x, a, -e), h)) / (2.0 * e);
                worst = worst.max((g[a] - fd).abs());
                scale = scale.max(g[a].abs());
                let gp = Kernel::<D>::grad(&t, &shifted(&x, a, e), 0.0, h);
                let gm = Kernel::<D>::grad(&t, &shifted(&x, a, -e), 0.0, h);
                lap_fd += (gp[a] - gm[a]) / (2.0 * e);
            }
            let lap = Kernel::<D>::laplacian(&t, &x, 0.0, h);
            let dh = Kernel::<D>::dw_dh(&t, &x, 0.0, h);
            let dh_fd = (w(&x, h + e) - w(&x, h - e)) / (2.0 * e);
            worst = worst.max((lap - lap_fd).abs() * h).max((dh - dh_fd).abs());
            scale = scale.max(lap.abs() * h).max(dh.abs());
        }
        println!(
            "{}D {}: max |analytic − difference| {worst:.2e} of {scale:.3e}",
            D,
            Kernel::<D>::name(&t)
        );
        assert!(scale > 0.0);
        assert!(worst <= 1e-7 * scale, "{worst:e} of {scale:e}");
    }

    #[test]
    fn tensor_derivatives_are_the_derivatives_of_the_product() {
        let p2 = [[0.37, -0.81], [1.3, 0.45], [-0.6, 1.7], [0.05, -1.45]];
        let p3 = [[0.3, -0.7, 1.2], [-1.6, 0.25, 0.55]];
        derivatives_match_differences::<2, _>(CubicSpline, &p2);
        derivatives_match_differences::<3, _>(CubicSpline, &p3);
        derivatives_match_differences::<2, _>(WendlandC2, &p2);
        derivatives_match_differences::<3, _>(WendlandC2, &p3);
    }

    /// The search radius is the smallest ball around the box support [−κh, κh]^D: the kernel is
    /// positive just inside the box's corner, at distance κh√D (1 − 10⁻⁹), and the radius is
    /// that corner's distance, κh√D, to round-off. A smaller radius would lose pairs, a larger
    /// one costs neighbours that contribute 0. (Shard 8/10 of src/kernel missed κ·h√D → κ + h√D:
    /// a larger radius changes no sum, only the search.)
    #[test]
    fn the_tensor_support_radius_is_the_box_corner() {
        let h = 0.3;
        let t = TensorProduct(CubicSpline);
        let k = CubicSpline::SUPPORT;
        let r2 = Kernel::<2>::support_radius(&t, h);
        let r3 = Kernel::<3>::support_radius(&t, h);
        let c = k * h * (1.0 - 1e-9);
        let w2 = Kernel::<2>::value(&t, &[c, -c], 0.0, h);
        let w3 = Kernel::<3>::value(&t, &[-c, c, c], 0.0, h);
        println!("radius 2D {r2}, 3D {r3}; W just inside the corner: {w2:e}, {w3:e}");
        assert!(w2 > 0.0 && w3 > 0.0);
        assert!((r2 - k * h * 2f64.sqrt()).abs() <= 1e-15 * r2, "{r2}");
        assert!((r3 - k * h * 3f64.sqrt()).abs() <= 1e-15 * r3, "{r3}");
    }
}
