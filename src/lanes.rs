//! Several pairs at once: the pair terms written once over [`Real`], which is `f64` (one pair)
//! or [`Lanes`] (L pairs side by side, each lane doing the scalar code's IEEE operations in
//! the same order, so each lane's result is the scalar result bit for bit).
//!
//! The fused half pass ([`crate::physics::half`]) evaluates a row's pairs L at a time: the
//! square root, the kernel, the divisions and the series of its terms then run as vector
//! instructions (the compiler turns a loop over L lanes of `[f64; L]` into them), while the
//! sums into the particles' slots stay sequential, pair by pair in the row's order, as before.
//! The same functions with `f64` are what every other pass and every check calls.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number of the pair terms: one `f64`, or L of them in [`Lanes`].
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A lane mask: all ones where a comparison holds, zeros where it does not.
    type Mask: Copy;
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    /// Where `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// Where `self <= o`.
    fn le(self, o: Self) -> Self::Mask;
    /// Where `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// `self` where `m` holds and +0 where it does not, by the bits (no branch): a NaN stays
    /// a NaN where `m` holds.
    fn keep(self, m: Self::Mask) -> Self;
    /// `self` where `m` does not hold and +0 where it does.
    fn zero_where(self, m: Self::Mask) -> Self;
}

#[inline(always)]
fn ones(c: bool) -> u64 {
    if c {
        u64::MAX
    } else {
        0
    }
}

impl Real for f64 {
    type Mask = u64;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> u64 {
        ones(self < o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> u64 {
        ones(self <= o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> u64 {
        ones(self >= o)
    }
    #[inline(always)]
    fn keep(self, m: u64) -> Self {
        f64::from_bits(self.to_bits() & m)
    }
    #[inline(always)]
    fn zero_where(self, m: u64) -> Self {
        f64::from_bits(self.to_bits() & !m)
    }
}

/// L values of a [`Real`] as an array: what a pass gathers into lanes and adds out of them.
pub trait Pack<const L: usize>: Real {
    fn from_array(a: [f64; L]) -> Self;
    fn to_array(self) -> [f64; L];
    /// The mask that holds in the lanes where `b` is true.
    fn mask(b: [bool; L]) -> Self::Mask;
    /// The lanes from a function of the lane index.
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self::from_array(std::array::from_fn(f))
    }
}

/// The pack the half pass uses: four lanes in one AVX register where the build targets AVX
/// (`.cargo/config.toml`), else an array of four.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
pub type Pack4 = avx::F64x4;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
pub type Pack4 = Lanes<4>;

/// L values side by side: every operation is the `f64` operation lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Pack<L> for Lanes<L> {
    #[inline(always)]
    fn from_array(a: [f64; L]) -> Self {
        Lanes(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; L] {
        self.0
    }
    #[inline(always)]
    fn mask(b: [bool; L]) -> [u64; L] {
        b.map(ones)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for l in 0..L {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lanes(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Lanes(self.0.map(|x| -x))
    }
}

macro_rules! lane_cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: Self) -> [u64; L] {
            let mut m = [0u64; L];
            for l in 0..L {
                m[l] = ones(self.0[l] $op o.0[l]);
            }
            m
        }
    };
}

impl<const L: usize> Real for Lanes<L> {
    type Mask = [u64; L];
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes(self.0.map(f64::sqrt))
    }
    lane_cmp!(lt, <);
    lane_cmp!(le, <=);
    lane_cmp!(ge, >=);
    #[inline(always)]
    fn keep(self, m: [u64; L]) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = f64::from_bits(self.0[l].to_bits() & m[l]);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn zero_where(self, m: [u64; L]) -> Self {
        let mut r = self.0;
        for l in 0..L {
            r[l] = f64::from_bits(self.0[l].to_bits() & !m[l]);
        }
        Lanes(r)
    }
}

/// Four f64 lanes in an AVX register: each operation is the IEEE operation of `f64` on each
/// lane (add, sub, mul, div and sqrt are correctly rounded in both; neg flips the sign bit in
/// both; the comparisons are the ordered, quiet ones of `<`, `<=`, `>=`).
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
pub mod avx {
    use super::{Pack, Real};
    use core::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    #[derive(Clone, Copy, Debug)]
    pub struct F64x4(pub __m256d);

    macro_rules! op {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: the build targets AVX (this module's cfg).
                    F64x4(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    op!(Add, add, _mm256_add_pd);
    op!(Sub, sub, _mm256_sub_pd);
    op!(Mul, mul, _mm256_mul_pd);
    op!(Div, div, _mm256_div_pd);

    impl Neg for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: as above.
            F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Real for F64x4 {
        type Mask = __m256d;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as above.
            F64x4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: as above.
            F64x4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> __m256d {
            // SAFETY: as above.
            unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> __m256d {
            // SAFETY: as above.
            unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn ge(self, o: Self) -> __m256d {
            // SAFETY: as above.
            unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn keep(self, m: __m256d) -> Self {
            // SAFETY: as above.
            F64x4(unsafe { _mm256_and_pd(self.0, m) })
        }
        #[inline(always)]
        fn zero_where(self, m: __m256d) -> Self {
            // SAFETY: as above. andnot(m, x) = !m & x.
            F64x4(unsafe { _mm256_andnot_pd(m, self.0) })
        }
    }

    impl Pack<4> for F64x4 {
        #[inline(always)]
        fn from_array(a: [f64; 4]) -> Self {
            // SAFETY: as above; `a` is four f64.
            F64x4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: as above; `a` holds four f64.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn mask(b: [bool; 4]) -> __m256d {
            let m = b.map(|b| -(b as i64));
            // SAFETY: as above.
            unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(m[3], m[2], m[1], m[0])) }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Lanes, Pack, Pack4, Real};

    /// Every operation of a pack is the `f64` operation lane by lane, bit for bit, over
    /// values that include ±0, subnormals, infinities and NaN; the masks keep or clear the
    /// bits exactly (a kept NaN stays NaN, a cleared lane is +0). For the array lanes and
    /// for the pack the half pass uses (AVX where the build targets it).
    fn check<P: Pack<4>>(name: &str) -> usize {
        let v = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            3.0e-310,
            1.0e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            0.1,
            7.0 / 3.0,
            -1.0e-7,
        ];
        let mut checked = 0;
        for a in v.chunks(4) {
            for b in v.rchunks(4) {
                let (a, b): ([f64; 4], [f64; 4]) = (a.try_into().unwrap(), b.try_into().unwrap());
                let (x, y) = (P::from_array(a), P::from_array(b));
                type Op = fn(f64, f64) -> f64;
                let ops: [(P, Op); 9] = [
                    (x + y, |a, b| a + b),
                    (x - y, |a, b| a - b),
                    (x * y, |a, b| a * b),
                    (x / y, |a, b| a / b),
                    (-x, |a, _| -a),
                    (Real::sqrt(x), |a, _| a.sqrt()),
                    (x.keep(x.lt(y)), |a, b| a.keep(a.lt(b))),
                    (x.keep(x.le(y)), |a, b| a.keep(a.le(b))),
                    (x.zero_where(x.ge(y)), |a, b| a.zero_where(a.ge(b))),
                ];
                for (got, f) in ops {
                    let got = got.to_array();
                    for l in 0..4 {
                        assert_eq!(
                            got[l].to_bits(),
                            f(a[l], b[l]).to_bits(),
                            "{name}: {} {}",
                            a[l],
                            b[l]
                        );
                        checked += 1;
                    }
                }
                let m = [a[0] < b[0], true, false, a[3] >= b[3]];
                let kept = x.keep(P::mask(m)).to_array();
                for l in 0..4 {
                    let want = if m[l] { a[l].to_bits() } else { 0 };
                    assert_eq!(kept[l].to_bits(), want, "{name}: mask lane {l}");
                }
            }
        }
        assert_eq!(
            P::splat(-0.0).to_array().map(f64::to_bits),
            [(-0.0f64).to_bits(); 4]
        );
        println!("{name}: {checked} lane results equal to the scalar ones bit for bit");
        checked
    }

    #[test]
    fn the_lanes_are_the_scalar_operations_lane_by_lane() {
        assert_eq!(check::<Lanes<4>>("Lanes<4>"), 9 * 4 * 9);
        assert_eq!(check::<Pack4>(std::any::type_name::<Pack4>()), 9 * 4 * 9);
        // The scalar masks themselves: a kept value is itself (NaN too), a dropped one +0.
        assert_eq!((-0.0f64).keep(u64::MAX).to_bits(), (-0.0f64).to_bits());
        assert!(f64::NAN.keep(u64::MAX).is_nan());
        assert_eq!((-3.0f64).keep(0).to_bits(), 0.0f64.to_bits());
        assert_eq!((-3.0f64).zero_where(u64::MAX).to_bits(), 0.0f64.to_bits());
        assert_eq!(1.0f64.lt(f64::NAN), 0);
        assert_eq!(f64::NAN.ge(1.0), 0);
        assert_eq!(1.0f64.le(1.0), u64::MAX);
    }
}
