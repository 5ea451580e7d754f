//! Exact rational arithmetic on piecewise polynomials.
//!
//! The piecewise-polynomial kernels (cubic and quintic splines, Lucy, Wendland C2) are held as
//! exact rational coefficients so that their normalisation, continuity, positivity and monotone
//! decay are *decided*, not estimated: integrals are exact, derivatives at breakpoints are
//! compared for equality, and the sign of a polynomial on an interval is decided with a Sturm
//! sequence (number of distinct real roots in an open interval).

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};
use std::fmt;

/// An exact rational number.
pub type Q = BigRational;

/// `n/d` as an exact rational.
pub fn q(n: i64, d: i64) -> Q {
    Q::new(BigInt::from(n), BigInt::from(d))
}

/// A polynomial in one variable with exact rational coefficients, lowest degree first.
#[derive(Clone, PartialEq, Eq, Debug)]
pub struct Poly {
    coeffs: Vec<Q>,
}

impl Poly {
    pub fn zero() -> Self {
        Poly { coeffs: Vec::new() }
    }

    pub fn constant(c: Q) -> Self {
        Poly::from_coeffs(vec![c])
    }

    /// `a + b x`.
    pub fn linear(a: Q, b: Q) -> Self {
        Poly::from_coeffs(vec![a, b])
    }

    pub fn from_coeffs(mut coeffs: Vec<Q>) -> Self {
        while coeffs.last().is_some_and(|c| c.is_zero()) {
            coeffs.pop();
        }
        Poly { coeffs }
    }

    pub fn coeffs(&self) -> &[Q] {
        &self.coeffs
    }

    /// Mutable access for verification code that plants a wrong coefficient on purpose.
    pub fn coeff_mut(&mut self, k: usize) -> &mut Q {
        if self.coeffs.len() <= k {
            self.coeffs.resize(k + 1, Q::zero());
        }
        &mut self.coeffs[k]
    }

    pub fn is_zero(&self) -> bool {
        self.coeffs.is_empty()
    }

    /// Degree; the zero polynomial reports `None`.
    pub fn degree(&self) -> Option<usize> {
        self.coeffs.len().checked_sub(1)
    }

    pub fn eval(&self, x: &Q) -> Q {
        let mut acc = Q::zero();
        for c in self.coeffs.iter().rev() {
            acc = acc * x + c;
        }
        acc
    }

    pub fn eval_f64(&self, x: f64) -> f64 {
        self.coeffs
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * x + c.to_f64().unwrap_or(f64::NAN))
    }

    pub fn derivative(&self) -> Poly {
        Poly::from_coeffs(
            self.coeffs
                .iter()
                .enumerate()
                .skip(1)
                .map(|(k, c)| c * Q::from_integer(BigInt::from(k)))
                .collect(),
        )
    }

    /// Antiderivative with zero constant term.
    pub fn integral(&self) -> Poly {
        let mut out = vec![Q::zero()];
        out.extend(
            self.coeffs
                .iter()
                .enumerate()
                .map(|(k, c)| c / Q::from_integer(BigInt::from(k + 1))),
        );
        Poly::from_coeffs(out)
    }

    /// Exact definite integral over `[a, b]`.
    pub fn integrate(&self, a: &Q, b: &Q) -> Q {
        let p = self.integral();
        p.eval(b) - p.eval(a)
    }

    pub fn scale(&self, s: &Q) -> Poly {
        Poly::from_coeffs(self.coeffs.iter().map(|c| c * s).collect())
    }

    pub fn add(&self, o: &Poly) -> Poly {
        let n = self.coeffs.len().max(o.coeffs.len());
        Poly::from_coeffs(
            (0..n)
                .map(|k| {
                    let a = self.coeffs.get(k).cloned().unwrap_or_else(Q::zero);
                    let b = o.coeffs.get(k).cloned().unwrap_or_else(Q::zero);
                    a + b
                })
                .collect(),
        )
    }

    pub fn sub(&self, o: &Poly) -> Poly {
        self.add(&o.scale(&-Q::one()))
    }

    pub fn mul(&self, o: &Poly) -> Poly {
        if self.is_zero() || o.is_zero() {
            return Poly::zero();
        }
        let mut out = vec![Q::zero(); self.coeffs.len() + o.coeffs.len() - 1];
        for (i, a) in self.coeffs.iter().enumerate() {
            for (j, b) in o.coeffs.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Poly::from_coeffs(out)
    }

    pub fn pow(&self, n: u32) -> Poly {
        (0..n).fold(Poly::constant(Q::one()), |acc, _| acc.mul(self))
    }

    /// Multiply by `x^k`.
    pub fn shift(&self, k: usize) -> Poly {
        let mut c = vec![Q::zero(); k];
        c.extend(self.coeffs.iter().cloned());
        Poly::from_coeffs(c)
    }

    /// Euclidean division: `(quotient, remainder)`.
    pub fn div_rem(&self, d: &Poly) -> (Poly, Poly) {
        assert!(!d.is_zero(), "division by the zero polynomial");
        let dd = d.coeffs.len() - 1;
        let lead = d.coeffs[dd].clone();
        let mut rem = self.coeffs.clone();
        if rem.len() <= dd {
            return (Poly::zero(), self.clone());
        }
        let mut quot = vec![Q::zero(); rem.len() - dd];
        for k in (0..quot.len()).rev() {
            let c = &rem[k + dd] / &lead;
            for (j, dc) in d.coeffs.iter().enumerate() {
                rem[k + j] -= &c * dc;
            }
            quot[k] = c;
        }
        rem.truncate(dd);
        (Poly::from_coeffs(quot), Poly::from_coeffs(rem))
    }

    /// Sturm sequence p, p', -rem(p, p'), ...
    fn sturm_sequence(&self) -> Vec<Poly> {
        let mut seq = vec![self.clone(), self.derivative()];
        while !seq[seq.len() - 1].is_zero() {
            let n = seq.len();
            let (_, r) = seq[n - 2].div_rem(&seq[n - 1]);
            seq.push(r.scale(&-Q::one()));
        }
        seq.pop();
        seq
    }

    fn sign_changes(seq: &[Poly], x: &Q) -> usize {
        let signs: Vec<i32> = seq
            .iter()
            .map(|p| {
                let v = p.eval(x);
                if v.is_positive() {
                    1
                } else if v.is_negative() {
                    -1
                } else {
                    0
                }
            })
            .filter(|&s| s != 0)
            .collect();
        signs.windows(2).filter(|w| w[0] != w[1]).count()
    }

    /// Number of distinct real roots in the open interval `(a, b)`, decided exactly.
    pub fn roots_in_open(&self, a: &Q, b: &Q) -> usize {
        assert!(!self.is_zero());
        // Remove roots at the end points so that Sturm's theorem applies to the open interval.
        let mut p = self.clone();
        for e in [a, b] {
            let factor = Poly::linear(-e.clone(), Q::one());
            while p.degree().unwrap_or(0) > 0 && p.eval(e).is_zero() {
                p = p.div_rem(&factor).0;
            }
        }
        if p.degree() == Some(0) {
            return 0;
        }
        let seq = p.sturm_sequence();
        Poly::sign_changes(&seq, a) - Poly::sign_changes(&seq, b)
    }

    /// True when the polynomial is strictly positive on the open interval `(a, b)`.
    pub fn positive_on_open(&self, a: &Q, b: &Q) -> bool {
        if self.is_zero() {
            return false;
        }
        let mid = (a + b) / q(2, 1);
        self.roots_in_open(a, b) == 0 && self.eval(&mid).is_positive()
    }
}

impl fmt::Display for Poly {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_zero() {
            return write!(f, "0");
        }
        let terms: Vec<String> = self
            .coeffs
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.is_zero())
            .map(|(k, c)| match k {
                0 => format!("{c}"),
                1 => format!("({c})q"),
                _ => format!("({c})q^{k}"),
            })
            .collect();
        write!(f, "{}", terms.join(" + "))
    }
}

/// One piece of a piecewise polynomial, valid on `[lo, hi)`.
#[derive(Clone, Debug)]
pub struct Piece {
    pub lo: Q,
    pub hi: Q,
    pub poly: Poly,
}

/// A kernel shape w(q) as exact pieces on `[0, support)`, zero beyond.
#[derive(Clone, Debug)]
pub struct PiecewisePoly {
    pub pieces: Vec<Piece>,
}

impl PiecewisePoly {
    pub fn support(&self) -> Q {
        self.pieces
            .last()
            .map(|p| p.hi.clone())
            .unwrap_or_else(Q::zero)
    }

    /// Exact `∫_0^support w(q) q^k dq`.
    pub fn moment(&self, k: usize) -> Q {
        self.pieces
            .iter()
            .map(|p| p.poly.shift(k).integrate(&p.lo, &p.hi))
            .fold(Q::zero(), |a, b| a + b)
    }

    /// The breakpoints where two pieces meet, and the support edge (where w meets 0).
    pub fn joints(&self) -> Vec<(Q, Poly, Poly)> {
        let mut out = Vec::new();
        for w in self.pieces.windows(2) {
            out.push((w[0].hi.clone(), w[0].poly.clone(), w[1].poly.clone()));
        }
        if let Some(last) = self.pieces.last() {
            out.push((last.hi.clone(), last.poly.clone(), Poly::zero()));
        }
        out
    }

    /// Evaluate in floating point (for comparison with the f64 kernels).
    pub fn eval_f64(&self, x: f64) -> f64 {
        for p in &self.pieces {
            if x < p.hi.to_f64().unwrap_or(f64::NAN) {
                return p.poly.eval_f64(x);
            }
        }
        0.0
    }
}

/// Highest order `m ≤ max` such that derivatives 0..=m of the two sides agree exactly at `x`.
pub fn matching_order(x: &Q, left: &Poly, right: &Poly, max: usize) -> Option<usize> {
    let (mut l, mut r) = (left.clone(), right.clone());
    let mut order = None;
    for m in 0..=max {
        if l.eval(x) != r.eval(x) {
            break;
        }
        order = Some(m);
        l = l.derivative();
        r = r.derivative();
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sturm_counts_roots() {
        // (x - 1/2)(x - 3/2)(x - 5/2) has 2 roots in (0, 2), 0 in (3, 4), and none in (1/2, 3/2).
        let p = Poly::linear(q(-1, 2), q(1, 1))
            .mul(&Poly::linear(q(-3, 2), q(1, 1)))
            .mul(&Poly::linear(q(-5, 2), q(1, 1)));
        assert_eq!(p.roots_in_open(&q(0, 1), &q(2, 1)), 2);
        assert_eq!(p.roots_in_open(&q(3, 1), &q(4, 1)), 0);
        assert_eq!(p.roots_in_open(&q(1, 2), &q(3, 2)), 0);
        // A double root counts once.
        let d = Poly::linear(q(-1, 1), q(1, 1)).pow(2);
        assert_eq!(d.roots_in_open(&q(0, 1), &q(2, 1)), 1);
        assert!(!d.positive_on_open(&q(0, 1), &q(2, 1)));
        assert!(d.positive_on_open(&q(1, 1), &q(2, 1)));
    }

    #[test]
    fn exact_integral() {
        // ∫_0^1 (1 - x)^3 dx = 1/4
        let p = Poly::linear(q(1, 1), q(-1, 1)).pow(3);
        assert_eq!(p.integrate(&q(0, 1), &q(1, 1)), q(1, 4));
    }
}
