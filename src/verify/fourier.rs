//! Fourier analysis of SPH sums on regular lattices: the source of the derived error bounds.
//!
//! On a lattice of spacing dx (node volume V = dx^D), Poisson summation gives
//! `Σ_j V φ(x_i − x_j) = Σ_{m ∈ Z^D} φ̂(2πm/dx)`, where φ̂ is the Fourier transform. The m = 0
//! term is the continuum integral; every other term is discretisation error, so
//! `|lattice sum − ∫φ| ≤ Σ_{m≠0} |φ̂(2πm/dx)|`. For a radial φ, φ̂ is a Hankel transform,
//! computed here by adaptive quadrature; the lattice sum is truncated at |m|_∞ ≤ K and its tail
//! estimated from the decay between doubling shells (and counted twice).

use crate::quadrature::integrate;
use std::collections::HashMap;
use std::f64::consts::PI;

/// A radial function on `[0, support]` with the radii where it (or a derivative) has kinks.
pub struct Radial<'a> {
    pub f: &'a (dyn Fn(f64) -> f64 + Sync),
    pub support: f64,
    pub breaks: Vec<f64>,
}

impl Radial<'_> {
    /// Fourier transform in `dim` dimensions at |ξ| = `xi`.
    pub fn ft(&self, dim: usize, xi: f64) -> f64 {
        let kernel = |r: f64| -> f64 {
            let f = (self.f)(r);
            match dim {
                1 => 2.0 * f * (xi * r).cos(),
                2 => 2.0 * PI * f * libm::j0(xi * r) * r,
                _ => {
                    let s = if xi * r < 1e-8 {
                        1.0
                    } else {
                        (xi * r).sin() / (xi * r)
                    };
                    4.0 * PI * f * s * r * r
                }
            }
        };
        // Panels: the kinks, then pieces no longer than half an oscillation.
        let mut pts = vec![0.0];
        let mut b: Vec<f64> = self
            .breaks
            .iter()
            .copied()
            .filter(|&x| x > 0.0 && x < self.support)
            .collect();
        b.sort_by(f64::total_cmp);
        pts.extend(b);
        pts.push(self.support);
        let panel = if xi > 0.0 { PI / xi } else { f64::INFINITY };
        let mut total = 0.0;
        for w in pts.windows(2) {
            let n = (((w[1] - w[0]) / panel).ceil() as usize).clamp(1, 4000);
            let step = (w[1] - w[0]) / n as f64;
            for k in 0..n {
                let a = w[0] + k as f64 * step;
                total += integrate(&mut |r| kernel(r), a, a + step, 1e-15).0;
            }
        }
        total
    }
}

/// Truncation of the lattice-vector sum: enough shells that 2πK·h/dx ≥ `reach` (ξh at the
/// last shell), at least 8.
pub fn shells_to(h_over_dx: f64, reach: f64) -> i64 {
    ((reach / (2.0 * PI * h_over_dx)).ceil() as i64).max(8)
}

/// The default truncation per dimension: ξh ≥ 600 in 1D, 300 in 2D, 120 in 3D (the series
/// there converge faster per shell than the cost grows).
pub fn shells(h_over_dx: f64, dim: usize) -> i64 {
    shells_to(h_over_dx, [600.0, 300.0, 120.0][dim.clamp(1, 3) - 1])
}

fn for_lattice_vectors(dim: usize, k: i64, mut f: impl FnMut(&[i64; 3])) {
    let r = |d: usize| if d < dim { -k..=k } else { 0..=0 };
    for a in r(0) {
        for b in r(1) {
            for c in r(2) {
                if a != 0 || b != 0 || c != 0 {
                    f(&[a, b, c]);
                }
            }
        }
    }
}

/// Shell sums of a lattice-vector series and the tail beyond the last shell: the sums over
/// |m|_∞ ≤ K/4, K/4 < |m|_∞ ≤ K/2 and K/2 < |m|_∞ ≤ K give a ratio ρ between consecutive
/// doubling shells; the tail is taken as the geometric continuation s₂ρ/(1 − ρ) (a power-law
/// decay has a constant doubling ratio). A ratio ≥ 1 means the series does not converge: the
/// bound is then infinite, and any check using it fails.
struct Shells {
    inner: f64,
    s1: f64,
    s2: f64,
}

impl Shells {
    fn add(&mut self, m: &[i64; 3], k: i64, v: f64) {
        let linf = m.iter().map(|x| x.abs()).max().unwrap_or(0);
        if 4 * linf <= k {
            self.inner += v;
        } else if 2 * linf <= k {
            self.s1 += v;
        } else {
            self.s2 += v;
        }
    }

    fn bound(&self) -> f64 {
        let total = self.inner + self.s1 + self.s2;
        // Shells below double-precision significance (e.g. a B-spline at integer h/dx, whose
        // transform vanishes at every lattice vector): the tail is negligible as well.
        // The transforms are computed to ~1e-15 absolute, so outer shells summing below 1e-12
        // are at the quadrature's noise floor: count them twice instead of extrapolating.
        if self.s1 + self.s2 <= 1e-12 {
            return total + self.s1 + self.s2;
        }
        let rho = self.s2 / self.s1;
        if rho.is_nan() || rho >= 1.0 {
            return f64::INFINITY;
        }
        // The geometric tail is exact for a pure power law; it is counted twice to cover the
        // pre-asymptotic part of the decay (in 1D the bound is attained at lattice nodes, so
        // an underestimated tail would show).
        total + 2.0 * self.s2 * rho / (1.0 - rho)
    }
}

/// `Σ_{m≠0} |ĝ(|2πm/dx|)|` for a radial transform `ghat`, with the tail estimate.
pub fn poisson_bound(ghat: &dyn Fn(f64) -> f64, dim: usize, dx: f64, k: i64) -> f64 {
    let mut cache: HashMap<i64, f64> = HashMap::new();
    let mut sh = Shells {
        inner: 0.0,
        s1: 0.0,
        s2: 0.0,
    };
    for_lattice_vectors(dim, k, |m| {
        let n2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
        let v = *cache
            .entry(n2)
            .or_insert_with(|| ghat(2.0 * PI / dx * (n2 as f64).sqrt()).abs());
        sh.add(m, k, v);
    });
    sh.bound()
}

/// `Σ_{m≠0} |ψ(2πm/dx)|` for a function of the lattice wave vector, with the tail estimate.
pub fn poisson_bound_vector(psi: &dyn Fn([f64; 3]) -> f64, dim: usize, dx: f64, k: i64) -> f64 {
    let mut sh = Shells {
        inner: 0.0,
        s1: 0.0,
        s2: 0.0,
    };
    for_lattice_vectors(dim, k, |m| {
        let xi = std::array::from_fn(|a| 2.0 * PI / dx * m[a] as f64);
        sh.add(m, k, psi(xi).abs());
    });
    sh.bound()
}

/// A tabulated radial transform on `[0, xi_max]` for fast repeated evaluation (linear
/// interpolation on a grid fine enough that the interpolation error is far below the bound).
pub struct Table {
    step: f64,
    values: Vec<f64>,
}

impl Table {
    pub fn new(radial: &Radial<'_>, dim: usize, xi_max: f64, n: usize) -> Self {
        use rayon::prelude::*;
        let step = xi_max / n as f64;
        let values = (0..=n)
            .into_par_iter()
            .map(|k| radial.ft(dim, k as f64 * step))
            .collect();
        Table { step, values }
    }

    pub fn eval(&self, xi: f64) -> f64 {
        let t = xi / self.step;
        let k = t.floor() as usize;
        if k + 1 >= self.values.len() {
            return *self.values.last().unwrap_or(&0.0);
        }
        let f = t - k as f64;
        self.values[k] * (1.0 - f) + self.values[k + 1] * f
    }
}
