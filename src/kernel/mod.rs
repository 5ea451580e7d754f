//! SPH smoothing kernels (dissertation ch. 4 and App. B).
//!
//! A radial kernel is `W(r, h) = σ_d / h^d · w(q)`, `q = r/h`, with compact support `κh`
//! (κ = [`RadialKernel::SUPPORT`]). Kernels are zero-sized static types: `h` is an argument, never
//! state, so the step loop is monomorphised for the chosen kernel. Every piecewise-polynomial
//! kernel also exposes its exact rational pieces ([`RadialKernel::exact_shape`]) so that the
//! verification suite integrates and differentiates it exactly.
//!
//! Gradient convention (4.22): `∇_i W_ij = (x_ij / r_ij) ∂W/∂r`, with `x_ij = x_i − x_j`;
//! it is antisymmetric in i ↔ j and points from j to i scaled by `∂W/∂r < 0`.

mod cubic;
mod gaussian;
mod lucy;
mod quintic;
mod tensor;
mod wendland;

pub use cubic::CubicSpline;
pub use gaussian::{truncation_deficit, Gaussian, GAUSSIAN_TRUNCATION};
pub use lucy::Lucy;
pub use quintic::QuinticSpline;
pub use tensor::TensorProduct;
pub use wendland::WendlandC2;

use crate::exact::PiecewisePoly;
use crate::lanes::{Pack, Real};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// A published normalisation constant `σ_d = num/den · π^(−pi_power)` and where it comes from.
#[derive(Clone, Debug)]
pub struct PublishedConstant {
    pub num: i64,
    pub den: i64,
    pub pi_power: i32,
    pub source: &'static str,
}

impl PublishedConstant {
    pub fn to_f64(&self) -> f64 {
        self.num as f64 / self.den as f64 / PI.powi(self.pi_power)
    }
}

/// The shape of a radial kernel and its normalisation, per dimension `dim ∈ {1, 2, 3}`.
pub trait RadialKernel: Copy + Default + Send + Sync + 'static {
    /// The name a scene uses (`"cubic-spline"`, ...).
    const NAME: &'static str;
    /// Support radius in units of h (κ).
    const SUPPORT: f64;
    /// Shape w(q) for 0 ≤ q; zero for q ≥ κ.
    fn w(&self, dim: usize, q: f64) -> f64;
    /// dw/dq.
    fn dw(&self, dim: usize, q: f64) -> f64;
    /// d²w/dq².
    fn d2w(&self, dim: usize, q: f64) -> f64;
    /// w′(q)/q, the radial factor of the gradient (its limit w″(0) at q = 0). Kernels whose
    /// w′/q is a polynomial override it, so that ∇W costs no division by r.
    #[inline(always)]
    fn dw_over_q(&self, dim: usize, q: f64) -> f64 {
        if q > 0.0 {
            self.dw(dim, q) / q
        } else {
            self.d2w(dim, 0.0)
        }
    }
    /// [`Self::dw_over_q`] in L lanes: lane by lane by default; a kernel whose w′/q is a
    /// polynomial writes both from one generic function, so that the lanes vectorise.
    #[inline(always)]
    fn dw_over_q_lanes<const L: usize, P: Pack<L>>(&self, dim: usize, q: P) -> P {
        let q = q.to_array();
        P::from_fn(|l| self.dw_over_q(dim, q[l]))
    }
    /// σ_d such that ∫ W dV = 1 (for the Gaussian: of the untruncated kernel).
    fn sigma(&self, dim: usize) -> f64;
    /// Exact rational pieces of w(q) for this dimension, when the kernel is piecewise polynomial.
    fn exact_shape(&self, _dim: usize) -> Option<PiecewisePoly> {
        None
    }
    /// Published normalisation constants, for comparison with the exact derivation.
    fn published(&self, _dim: usize) -> Vec<PublishedConstant> {
        Vec::new()
    }

    /// W(r, h).
    #[inline(always)]
    fn w_r(&self, dim: usize, r: f64, h: f64) -> f64 {
        self.sigma(dim) / h.powi(dim as i32) * self.w(dim, r * (1.0 / h))
    }
    /// ∂W/∂r.
    #[inline(always)]
    fn dw_dr(&self, dim: usize, r: f64, h: f64) -> f64 {
        self.sigma(dim) / h.powi(dim as i32 + 1) * self.dw(dim, r / h)
    }
    /// ∂²W/∂r².
    #[inline(always)]
    fn d2w_dr2(&self, dim: usize, r: f64, h: f64) -> f64 {
        self.sigma(dim) / h.powi(dim as i32 + 2) * self.d2w(dim, r / h)
    }
    /// ∂W/∂h = −σ_d / h^(d+1) · (d·w + q·w′).
    #[inline(always)]
    fn dw_dh_r(&self, dim: usize, r: f64, h: f64) -> f64 {
        let q = r / h;
        -self.sigma(dim) / h.powi(dim as i32 + 1)
            * (dim as f64 * self.w(dim, q) + q * self.dw(dim, q))
    }
}

/// ∇_i W_ij of a radial kernel from w′(q)/q at q = r·(1/h): (1/r) ∂W/∂r = σ/h^(d+2) · w′(q)/q
/// times x_ij, and exactly +0 at r ≤ 0 (a mask, not a branch, so that lanes share it).
#[inline(always)]
fn radial_grad<R: Real, const D: usize>(x_ij: &[R; D], r: R, c: &GradConsts, dwq: R) -> [R; D] {
    let f = R::splat(c.scale) * dwq;
    let at_zero = r.le(R::splat(0.0));
    x_ij.map(|x| (x * f).zero_where(at_zero))
}

/// The factors of a kernel's gradient that depend on h only ([`Kernel::grad_consts`]).
#[derive(Clone, Copy, Debug)]
pub struct GradConsts {
    pub h: f64,
    pub inv_h: f64,
    /// σ/h^(d+2) for a radial kernel (this and `inv_h` unused, NaN, for the others: the
    /// default `grad_with` calls `grad` with `h`).
    pub scale: f64,
}

/// A kernel as the SPH operators see it in `D` dimensions: value and derivatives of
/// `W(x_ij, h)` for a pair separated by `x_ij` (with `r = |x_ij|` precomputed).
pub trait Kernel<const D: usize>: Send + Sync {
    fn name(&self) -> String;
    /// Radius of the ball that contains the support (the neighbour-search radius).
    fn support_radius(&self, h: f64) -> f64;
    fn value(&self, x_ij: &[f64; D], r: f64, h: f64) -> f64;
    /// ∇_i W_ij.
    fn grad(&self, x_ij: &[f64; D], r: f64, h: f64) -> [f64; D];
    /// The factors of ∇W that depend on h only, for [`Kernel::grad_with`]. A pair loop takes
    /// them once: the compiler does not hoist their divisions out of a loop that stores
    /// through other references (two divisions per pair in the fused pass before).
    #[inline(always)]
    fn grad_consts(&self, h: f64) -> GradConsts {
        GradConsts {
            h,
            inv_h: f64::NAN,
            scale: f64::NAN,
        }
    }
    /// ∇_i W_ij from `c = grad_consts(h)`: `grad(x_ij, r, h)` bit for bit.
    #[inline(always)]
    fn grad_with(&self, x_ij: &[f64; D], r: f64, c: &GradConsts) -> [f64; D] {
        self.grad(x_ij, r, c.h)
    }
    /// [`Self::grad_with`] for L pairs in lanes, bit for bit lane by lane (by default it is
    /// called lane by lane; the radial kernels compute the lanes together).
    #[inline(always)]
    fn grad_lanes<const L: usize, P: Pack<L>>(&self, x_ij: &[P; D], r: P, c: &GradConsts) -> [P; D]
    where
        Self: Sized,
    {
        let (x, r) = (x_ij.map(P::to_array), r.to_array());
        let g: [[f64; D]; L] =
            std::array::from_fn(|l| self.grad_with(&std::array::from_fn(|k| x[k][l]), r[l], c));
        std::array::from_fn(|k| P::from_fn(|l| g[l][k]))
    }
    /// ∇²W_ij.
    fn laplacian(&self, x_ij: &[f64; D], r: f64, h: f64) -> f64;
    /// ∂W_ij/∂h.
    fn dw_dh(&self, x_ij: &[f64; D], r: f64, h: f64) -> f64;
}

impl<K: RadialKernel, const D: usize> Kernel<D> for K {
    fn name(&self) -> String {
        K::NAME.to_string()
    }
    #[inline(always)]
    fn support_radius(&self, h: f64) -> f64 {
        K::SUPPORT * h
    }
    #[inline(always)]
    fn value(&self, _x_ij: &[f64; D], r: f64, h: f64) -> f64 {
        self.w_r(D, r, h)
    }
    #[inline(always)]
    fn grad(&self, x_ij: &[f64; D], r: f64, h: f64) -> [f64; D] {
        self.grad_with(x_ij, r, &Kernel::<D>::grad_consts(self, h))
    }
    /// 1/h and σ/h^(d+2).
    #[inline(always)]
    fn grad_consts(&self, h: f64) -> GradConsts {
        GradConsts {
            h,
            inv_h: 1.0 / h,
            scale: self.sigma(D) / h.powi(D as i32 + 2),
        }
    }
    #[inline(always)]
    fn grad_with(&self, x_ij: &[f64; D], r: f64, c: &GradConsts) -> [f64; D] {
        radial_grad(x_ij, r, c, self.dw_over_q(D, r * c.inv_h))
    }
    #[inline(always)]
    fn grad_lanes<const L: usize, P: Pack<L>>(
        &self,
        x_ij: &[P; D],
        r: P,
        c: &GradConsts,
    ) -> [P; D] {
        let q = r * P::splat(c.inv_h);
        radial_grad(x_ij, r, c, self.dw_over_q_lanes(D, q))
    }
    #[inline(always)]
    fn laplacian(&self, _x_ij: &[f64; D], r: f64, h: f64) -> f64 {
        // ∇²W = W″ + (d − 1) W′ / r; at r = 0, W′/r → W″(0) for a smooth even kernel.
        let d2 = self.d2w_dr2(D, r, h);
        if r <= 0.0 {
            return D as f64 * d2;
        }
        d2 + (D as f64 - 1.0) * self.dw_dr(D, r, h) / r
    }
    #[inline(always)]
    fn dw_dh(&self, _x_ij: &[f64; D], r: f64, h: f64) -> f64 {
        self.dw_dh_r(D, r, h)
    }
}

/// The kernels a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelName {
    CubicSpline,
    QuinticSpline,
    Lucy,
    Gaussian,
    WendlandC2,
}

impl KernelName {
    pub const ALL: [KernelName; 5] = [
        KernelName::CubicSpline,
        KernelName::QuinticSpline,
        KernelName::Lucy,
        KernelName::Gaussian,
        KernelName::WendlandC2,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            KernelName::CubicSpline => CubicSpline::NAME,
            KernelName::QuinticSpline => QuinticSpline::NAME,
            KernelName::Lucy => Lucy::NAME,
            KernelName::Gaussian => Gaussian::NAME,
            KernelName::WendlandC2 => WendlandC2::NAME,
        }
    }

    /// Support radius in units of h.
    pub fn support(self) -> f64 {
        crate::with_kernel!(self, k => support_of(k))
    }
}

fn support_of<K: RadialKernel>(_k: K) -> f64 {
    K::SUPPORT
}

impl fmt::Display for KernelName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for KernelName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        KernelName::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = KernelName::ALL.iter().map(|k| k.as_str()).collect();
                format!(
                    "unknown kernel \"{s}\"; valid kernels: {}",
                    names.join(", ")
                )
            })
    }
}

/// Run `$body` with `$k` bound to the static kernel type that `$name` (a [`KernelName`]) names.
/// This is the one place where a runtime choice becomes a static type.
#[macro_export]
macro_rules! with_kernel {
    ($name:expr, $k:ident => $body:expr) => {
        match $name {
            $crate::kernel::KernelName::CubicSpline => {
                let $k = $crate::kernel::CubicSpline;
                $body
            }
            $crate::kernel::KernelName::QuinticSpline => {
                let $k = $crate::kernel::QuinticSpline;
                $body
            }
            $crate::kernel::KernelName::Lucy => {
                let $k = $crate::kernel::Lucy;
                $body
            }
            $crate::kernel::KernelName::Gaussian => {
                let $k = $crate::kernel::Gaussian;
                $body
            }
            $crate::kernel::KernelName::WendlandC2 => {
                let $k = $crate::kernel::WendlandC2;
                $body
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A published constant's f64 value (what `kernel.published` prints as "off by …") is
    /// num/den · π^(−p): the misprinted quintic 3D 3/(359π) is 0.279 % above the exact
    /// 1/(120π) (SPEC §1: 0.28 %); and a constant without π is its plain fraction.
    #[test]
    fn a_published_constant_is_its_fraction_over_a_power_of_pi() {
        let c = |num, den, pi_power| PublishedConstant {
            num,
            den,
            pi_power,
            source: "",
        };
        let off = c(3, 359, 1).to_f64() / c(1, 120, 1).to_f64() - 1.0;
        println!("3/(359π) against 1/(120π): {:.4} %", 100.0 * off);
        assert!((off - 1.0 / 359.0).abs() < 1e-14, "{off}");
        assert!((c(10, 7, 1).to_f64() - 10.0 / (7.0 * PI)).abs() < 1e-15);
        assert!((c(21, 16, 1).to_f64() * 16.0 * PI - 21.0).abs() < 1e-13);
        assert_eq!(c(5, 8, 0).to_f64(), 0.625);
        assert!((c(1, 1, 2).to_f64() * PI * PI - 1.0).abs() < 1e-15);
    }

    /// The gradient in lanes (`grad_lanes`, what the half pass calls with four pairs at
    /// once) is `grad_with` lane by lane, bit for bit: every radial kernel (Wendland's w′/q
    /// in lanes, the others lane by lane) and a tensor-product kernel (the trait's default),
    /// in 1, 2 and 3 dimensions, at r = 0, inside the support, at its edge and beyond it.
    #[test]
    fn the_gradient_in_lanes_is_the_gradient_lane_by_lane() {
        use crate::lanes::{Lanes, Pack, Pack4};
        fn check<K: Kernel<D>, P: Pack<4>, const D: usize>(k: &K, h: f64) -> usize {
            let c = k.grad_consts(h);
            let support = k.support_radius(h);
            let mut n = 0;
            for s in 0..40 {
                // Four separations per pack: one at r = 0 or at the support's edge, three
                // spread over [0, 1.2 support].
                let x: [[f64; D]; 4] = std::array::from_fn(|l| {
                    std::array::from_fn(|a| {
                        let t = ((s * 4 + l) * 7 + a * 3) as f64;
                        match (s % 5, l) {
                            (0, 0) => 0.0,
                            (1, 0) => {
                                if a == 0 {
                                    support
                                } else {
                                    0.0
                                }
                            }
                            _ => 1.2 * support * ((0.37 * t).sin()) / (D as f64).sqrt(),
                        }
                    })
                });
                let r: [f64; 4] = x.map(|x| crate::pairs::dot(&x, &x).sqrt());
                let xl: [P; D] = std::array::from_fn(|a| P::from_fn(|l| x[l][a]));
                let got = k
                    .grad_lanes::<4, P>(&xl, P::from_array(r), &c)
                    .map(P::to_array);
                for l in 0..4 {
                    let want = k.grad_with(&x[l], r[l], &c);
                    if r[l] == 0.0 {
                        // Coincident particles: +0, not −0 (0·w′/q < 0) and not NaN (0/0).
                        assert!(
                            want.iter().all(|g| g.to_bits() == 0),
                            "{}: ∇W at r = 0 is {want:?}",
                            k.name()
                        );
                    }
                    for a in 0..D {
                        assert_eq!(
                            got[a][l].to_bits(),
                            want[a].to_bits(),
                            "{} x {:?}",
                            k.name(),
                            x[l]
                        );
                        n += 1;
                    }
                }
            }
            n
        }
        fn all<P: Pack<4>, const D: usize>() -> usize {
            let h = 0.013;
            check::<_, P, D>(&WendlandC2, h)
                + check::<_, P, D>(&CubicSpline, h)
                + check::<_, P, D>(&QuinticSpline, h)
                + check::<_, P, D>(&Lucy, h)
                + check::<_, P, D>(&Gaussian, h)
                + check::<_, P, D>(&TensorProduct(CubicSpline), h)
        }
        let n = all::<Lanes<4>, 1>()
            + all::<Lanes<4>, 2>()
            + all::<Lanes<4>, 3>()
            + all::<Pack4, 2>()
            + all::<Pack4, 3>();
        println!("{n} gradient components in lanes equal to grad_with's");
        assert_eq!(n, 6 * 160 * (1 + 2 + 3 + 2 + 3));
    }

    /// The gradient the pair layer takes (`grad_with` on the constants of `grad_consts`, once
    /// per pass; `Pair::new`) is `grad` bit for bit, for the radial kernels (their own
    /// `grad_with`) and a tensor-product kernel (the trait's default), and both are ∇W: a
    /// central difference of `value` (step 1e-6 h: truncation ~1e-12 and round-off ~1e-10 of
    /// max|∇W|) agrees within 1e-6 of max|∇W| at 200 points inside the support.
    #[test]
    fn the_gradient_from_the_pass_constants_is_the_gradient() {
        fn check<K: Kernel<2>>(k: &K, h: f64) -> f64 {
            let gc = k.grad_consts(h);
            let reach = k.support_radius(h) / 2f64.sqrt();
            let mut worst: f64 = 0.0;
            let mut scale: f64 = 0.0;
            let mut rows = Vec::new();
            for i in 0..200 {
                let t = 0.37 + 2.399963 * i as f64;
                let rr = reach * (0.03 + 0.95 * ((i as f64 + 0.5) / 200.0));
                let x = [rr * t.cos(), rr * t.sin()];
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                let a = k.grad_with(&x, r, &gc);
                let b = k.grad(&x, r, h);
                let p = crate::pairs::Pair::new(k, h, 1, x).grad_w_ij;
                for c in 0..2 {
                    assert_eq!(a[c].to_bits(), b[c].to_bits(), "{} at {x:?}", k.name());
                    assert_eq!(p[c].to_bits(), b[c].to_bits(), "{} at {x:?}", k.name());
                }
                let d = 1e-6 * h;
                let fd: [f64; 2] = std::array::from_fn(|c| {
                    let (mut xp, mut xm) = (x, x);
                    xp[c] += d;
                    xm[c] -= d;
                    let (rp, rm) = (
                        (xp[0] * xp[0] + xp[1] * xp[1]).sqrt(),
                        (xm[0] * xm[0] + xm[1] * xm[1]).sqrt(),
                    );
                    (k.value(&xp, rp, h) - k.value(&xm, rm, h)) / (2.0 * d)
                });
                rows.push((a, fd));
                scale = scale.max(a[0].abs()).max(a[1].abs());
            }
            for (a, fd) in rows {
                worst = worst.max((a[0] - fd[0]).abs()).max((a[1] - fd[1]).abs());
            }
            println!("{}: ∇W from the pass constants = grad bit for bit; against the central difference {:.1e} of max|∇W|", k.name(), worst / scale);
            assert!(
                scale > 0.0 && worst <= 1e-6 * scale,
                "{}: {worst:e} of {scale:e}",
                k.name()
            );
            worst / scale
        }
        check(&super::wendland::WendlandC2, 0.013);
        check(&super::cubic::CubicSpline, 0.7);
        check(
            &super::tensor::TensorProduct(super::cubic::CubicSpline),
            0.7,
        );
    }

    /// w′(q)/q of every kernel (the polynomial overrides and the default) times q is w′(q), and
    /// its value at 0 is w″(0); so ∇W = σ/h^(d+2) (w′/q) x is the (x/r) ∂W/∂r it replaced.
    fn check_dw_over_q<K: RadialKernel>(k: K) {
        let mut worst: f64 = 0.0;
        for dim in 1..=3 {
            for i in 0..=400 {
                let q = K::SUPPORT * 1.05 * i as f64 / 400.0;
                let a = k.dw_over_q(dim, q) * q;
                let b = k.dw(dim, q);
                let scale = (0..=40)
                    .map(|m| k.dw(dim, K::SUPPORT * m as f64 / 40.0).abs())
                    .fold(0.0, f64::max);
                worst = worst.max((a - b).abs() / scale);
            }
            let at0 = k.dw_over_q(dim, 0.0);
            assert!(
                (at0 - k.d2w(dim, 0.0)).abs() <= 1e-14 * at0.abs().max(1.0),
                "{} {dim}D: w′/q at 0 is {at0}, w″(0) = {}",
                K::NAME,
                k.d2w(dim, 0.0)
            );
        }
        println!("{}: max |q·(w′/q) − w′| / max|w′| = {worst:.1e}", K::NAME);
        assert!(
            worst < 1e-14,
            "{}: w′/q inconsistent with w′ ({worst:.1e})",
            K::NAME
        );
    }

    #[test]
    fn the_gradient_factor_is_the_derivative_over_q() {
        check_dw_over_q(crate::kernel::CubicSpline);
        check_dw_over_q(crate::kernel::QuinticSpline);
        check_dw_over_q(crate::kernel::Lucy);
        check_dw_over_q(crate::kernel::Gaussian);
        check_dw_over_q(crate::kernel::WendlandC2);
    }

    #[test]
    fn unknown_kernel_lists_valid_names() {
        let e = "cubic".parse::<KernelName>().unwrap_err();
        assert!(
            e.contains("cubic-spline") && e.contains("wendland-c2"),
            "{e}"
        );
        assert_eq!("lucy".parse::<KernelName>().unwrap(), KernelName::Lucy);
    }

    #[test]
    fn gradient_antisymmetric() {
        let k = CubicSpline;
        let x = [0.3, -0.7];
        let r = (0.09f64 + 0.49).sqrt();
        let g1 = Kernel::<2>::grad(&k, &x, r, 0.5);
        let g2 = Kernel::<2>::grad(&k, &[-0.3, 0.7], r, 0.5);
        assert_eq!(g1[0], -g2[0]);
        assert_eq!(g1[1], -g2[1]);
    }
}
