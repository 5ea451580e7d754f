//! The 2nP-catenary well (dissertation §5.1.6; Barbosa et al. 2017):
//! y = f(x) = (cosh(β x^{2n}) − 1)/α, the curve shifted down by 1/α so the bottom is at y = 0,
//! the fluid in the well above it, the wall capped at height H_w (default 1.2818: the text's
//! "ξ(1) = −1.049 and cosh(−1.049) − 1 = 1.28184" holds as cosh((−1.049)⁸) − 1 for n = 4,
//! α = β = 1). The wall runs over |x| ≤ X with f(X) = H_w.
//!
//! f′(x) = (2nβ/α) x^{2n−1} sinh(β x^{2n}) (5.11 for n = 4). The Frenet frame (5.14–5.15):
//! τ = (1, f′)/√(1 + f′²), η = (−f′, 1)/√(1 + f′²), η pointing into the fluid; it is computed
//! with `hypot`, never forming 1 + f′² (for n = 36, f′ reaches ~10² on the capped wall and
//! overflows just beyond it).
//!
//! Sampling (Fig. 20/21): uniform in x (steep walls get gaps of Δ√(1 + f′²)); the dissertation's
//! recurrence ξ_{k+1} = ξ_k + Δ/√(1 + f′(ξ_k)²) (5.13), an explicit Euler step on arc length,
//! with the printed (5.12) — √(1 + 64β²/α² x¹⁴ sinh(βx⁸)), the square on sinh missing, n = 4 only —
//! as a named variant; and exact arc-length sampling (s(x) = ∫√(1 + f′²) dx by adaptive
//! quadrature, inverted by bisection).

use crate::quadrature::integrate;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Catenary {
    pub alpha: f64,
    pub beta: f64,
    pub n: u32,
    /// Wall height above the bottom.
    pub height: f64,
}

impl Default for Catenary {
    fn default() -> Self {
        Catenary {
            alpha: 1.0,
            beta: 1.0,
            n: 4,
            height: 1.2818,
        }
    }
}

/// How the wall particles are placed along the curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Equal steps δx = Δ (the gaps of Fig. 20).
    UniformX,
    /// The recurrence (5.13) with the correct f′² under the root.
    Recurrence,
    /// The recurrence with (5.12) as printed (n = 4 only): √(1 + 64β²/α² x¹⁴ sinh(βx⁸)).
    RecurrencePrinted,
    /// Exact arc-length sampling: equal arc-length steps as close to Δ as divides the length.
    ArcLength,
}

impl Catenary {
    fn m(&self) -> i32 {
        2 * self.n as i32
    }

    /// f(x) (bottom at 0).
    pub fn f(&self, x: f64) -> f64 {
        ((self.beta * x.powi(self.m())).cosh() - 1.0) / self.alpha
    }

    /// f′(x) = (2nβ/α) x^{2n−1} sinh(β x^{2n}).
    pub fn df(&self, x: f64) -> f64 {
        let m = self.m();
        m as f64 * self.beta / self.alpha * x.powi(m - 1) * (self.beta * x.powi(m)).sinh()
    }

    /// f″(x), for the curvature.
    pub fn d2f(&self, x: f64) -> f64 {
        let m = self.m() as f64;
        let (a, b) = (self.alpha, self.beta);
        let u = b * x.powi(self.m());
        let xm1 = x.powi(self.m() - 1);
        (m * b / a) * ((m - 1.0) * x.powi(self.m() - 2) * u.sinh() + xm1 * u.cosh() * m * b * xm1)
    }

    /// The half-width X of the capped wall: f(X) = H_w.
    pub fn half_width(&self) -> f64 {
        ((self.alpha * self.height + 1.0).acosh() / self.beta).powf(1.0 / self.m() as f64)
    }

    /// Unit tangent τ and inward normal η (5.14–5.15), without forming 1 + f′².
    pub fn frame(&self, x: f64) -> ([f64; 2], [f64; 2]) {
        let d = self.df(x);
        let s = d.hypot(1.0);
        ([1.0 / s, d / s], [-d / s, 1.0 / s])
    }

    /// Curvature |f″|/(1 + f′²)^{3/2}.
    pub fn curvature(&self, x: f64) -> f64 {
        let d = self.df(x);
        self.d2f(x).abs() / d.hypot(1.0).powi(3)
    }

    /// The arc-length density √(1 + f′²) as the recurrence uses it.
    fn root(&self, x: f64, printed: bool) -> f64 {
        if printed {
            // (5.12) as printed: 64β²/α² x¹⁴ sinh(βx⁸), the square on sinh missing.
            let (a, b) = (self.alpha, self.beta);
            (1.0 + 64.0 * b * b / (a * a) * x.powi(14) * (b * x.powi(8)).sinh()).sqrt()
        } else {
            self.df(x).hypot(1.0)
        }
    }

    /// Arc length from −X to x.
    pub fn arc_length(&self, x: f64) -> f64 {
        let x0 = -self.half_width();
        let n = 64;
        let h = (x - x0) / n as f64;
        (0..n)
            .map(|k| {
                let a = x0 + k as f64 * h;
                integrate(&mut |t| self.df(t).hypot(1.0), a, a + h, 1e-14).0
            })
            .sum()
    }

    /// Sample the wall with nominal spacing Δ. Returns the x positions from −X to X.
    pub fn sample(&self, spacing: f64, how: Sampling) -> Vec<f64> {
        let xw = self.half_width();
        match how {
            Sampling::UniformX => {
                let n = ((2.0 * xw) / spacing).round().max(1.0) as usize;
                (0..=n)
                    .map(|k| -xw + 2.0 * xw * k as f64 / n as f64)
                    .collect()
            }
            Sampling::Recurrence | Sampling::RecurrencePrinted => {
                let printed = how == Sampling::RecurrencePrinted;
                let mut xs = vec![-xw];
                let mut x = -xw;
                // At most 10 000 000 points: a scene cannot ask for more (a wall spacing below
                // dx/100 is a load error); the cap is the loop's bound, not a test in it.
                for _ in 0..10_000_000 {
                    x += spacing / self.root(x, printed);
                    if x <= xw {
                        xs.push(x);
                    } else {
                        break;
                    }
                }
                xs
            }
            Sampling::ArcLength => {
                let total = self.arc_length(xw);
                let n = (total / spacing).round().max(1.0) as usize;
                let step = total / n as f64;
                let mut xs = Vec::with_capacity(n + 1);
                xs.push(-xw);
                let mut lo = -xw;
                for _ in 1..n {
                    lo = self.arc_step(lo, step, xw).0;
                    xs.push(lo);
                }
                xs.push(xw);
                xs
            }
        }
    }

    /// The tangent estimate of the next arc-length point, lo + step/√(1 + f′(lo)²), at most X.
    /// It is off the root by at most ½ κ_max step²: the tangent turns by at most κ_max per unit
    /// arc, so the x-projection of an arc of length step differs from step·cos θ(lo) by at most
    /// ∫₀^step κ_max s ds.
    fn tangent_start(&self, lo: f64, step: f64, xw: f64) -> f64 {
        (lo + step / self.df(lo).hypot(1.0)).min(xw)
    }

    /// One point of the arc-length sampling: the x in (lo, X] where ∫_lo^x √(1 + f′²) = step, to
    /// the resolution of the positions (the Newton correction within 4 ulp of X). Newton on that
    /// integral from [`Self::tangent_start`], safeguarded by bisection on the bracket [lo, X] (a
    /// Newton iterate outside the current bracket is replaced by its midpoint). Returns the point,
    /// the number of corrections taken (100 at most; 100 means the resolution was not reached) and
    /// how many of them were bisections. A tolerance on the arc itself (1e-14 of the step, before
    /// 2026-12-24) can sit below what x resolves where the wall is steep (one ulp of x moves the
    /// arc by ulp·√(1 + f′²)): 244 of the default n = 36 well's 449 points then ran all 100
    /// corrections. From the tangent start Newton converges quadratically, so a few corrections
    /// reach the resolution (`arc_steps_converge_in_a_few_newton_corrections`).
    fn arc_step(&self, lo: f64, step: f64, xw: f64) -> (f64, u32, u32) {
        let (mut a, mut b, mut bisections) = (lo, xw, 0);
        let mut x = self.tangent_start(lo, step, xw);
        for k in 0..100 {
            let g = self.arc_between(lo, x) - step;
            let dx = g / self.df(x).hypot(1.0);
            if dx.abs() <= 4.0 * ulp(xw) {
                return (x, k, bisections);
            }
            if g > 0.0 {
                b = x;
            } else {
                a = x;
            }
            let nx = x - dx;
            x = if nx > a && nx < b {
                nx
            } else {
                bisections += 1;
                0.5 * (a + b)
            };
        }
        (x, 100, bisections)
    }

    /// Arc length between a and b (adaptive Gauss–Kronrod) to round-off: each panel is
    /// accepted when its Kronrod–Gauss difference is below 50 ε of its value
    /// ([`integrate`]'s floor). A tolerance of 1e-13 of a bound on the arc, used before
    /// 2026-12-24, sat just above that floor, so its size did not matter (shard 8/10: its sign
    /// mutated, nothing changed).
    pub fn arc_between(&self, a: f64, b: f64) -> f64 {
        integrate(&mut |t| self.df(t).hypot(1.0), a, b, 0.0).0
    }

    /// The points (x, f(x)) of a sampling.
    pub fn points(&self, xs: &[f64]) -> Vec<[f64; 2]> {
        xs.iter().map(|&x| [x, self.f(x)]).collect()
    }

    /// True inside the well: above the curve, within the wall, below `level`.
    pub fn inside(&self, x: [f64; 2], level: f64) -> bool {
        x[0].abs() < self.half_width() && x[1] > self.f(x[0]) && x[1] < level
    }
}

/// The spacing of the f64 values at |x|: at X, the resolution of the wall points' positions.
fn ulp(x: f64) -> f64 {
    x.abs().next_up() - x.abs()
}

/// Chord lengths between consecutive points.
pub fn gaps(points: &[[f64; 2]]) -> Vec<f64> {
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .collect()
}

/// The scene's `[boundary.catenary]` table: the well's shape and its wall-point sampling.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CatenarySpec {
    #[serde(default = "one")]
    pub alpha: f64,
    #[serde(default = "one")]
    pub beta: f64,
    #[serde(default = "four")]
    pub n: u32,
    /// Wall height above the bottom (default 1.2818, the dissertation's).
    #[serde(default = "wall_height")]
    pub height: f64,
    /// Wall-point spacing Δ (default dx/2).
    #[serde(default)]
    pub spacing: Option<f64>,
    #[serde(default = "arc")]
    pub sampling: Sampling,
}

fn one() -> f64 {
    1.0
}
fn four() -> u32 {
    4
}
fn wall_height() -> f64 {
    1.2818
}
fn arc() -> Sampling {
    Sampling::ArcLength
}

impl CatenarySpec {
    pub fn curve(&self) -> Catenary {
        Catenary {
            alpha: self.alpha,
            beta: self.beta,
            n: self.n,
            height: self.height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f′ and f″ (the curvature, the foot point's Newton step) against second-order automatic
    /// differentiation of f itself (num-dual's hyper-dual numbers: an independent path), over
    /// the whole wall for n = 1, 2, 4, 36 and two shapes; both are exact formulas, so they agree
    /// to round-off (1e-12 relative to max(|f″|, 1)).
    #[test]
    fn f_derivatives_match_automatic_differentiation() {
        use num_dual::{second_derivative, Dual2_64, DualNum};
        let mut worst = 0.0f64;
        for n in [1, 2, 4, 36] {
            for (alpha, beta) in [(1.0, 1.0), (1.7, 0.6)] {
                let c = Catenary {
                    alpha,
                    beta,
                    n,
                    height: 1.2818,
                };
                let m = 2 * n as i32;
                let hw = c.half_width();
                for k in 0..=40 {
                    let x = -hw + 2.0 * hw * k as f64 / 40.0;
                    let (_, d1, d2) = second_derivative(
                        |x: Dual2_64| ((x.powi(m) * beta).cosh() - 1.0) / alpha,
                        x,
                    );
                    let e1 = (c.df(x) - d1).abs() / d1.abs().max(1.0);
                    let e2 = (c.d2f(x) - d2).abs() / d2.abs().max(1.0);
                    assert!(
                        e1 < 1e-12 && e2 < 1e-12,
                        "n = {n}, x = {x}: f′ {e1:e}, f″ {e2:e}"
                    );
                    worst = worst.max(e1).max(e2);
                }
            }
        }
        println!("max relative error of f′, f″ against AD: {worst:.2e}");
    }

    /// Uniform-x sampling (Fig. 20) runs from −X to X in n = round(2X/Δ) equal steps, so each
    /// step is within ½/n of Δ relative (the default well: X = 1.049, Δ = 0.01, n = 210).
    #[test]
    fn uniform_x_sampling_takes_equal_steps_closest_to_the_spacing() {
        let c = Catenary::default();
        let (xw, spacing) = (c.half_width(), 0.01);
        let xs = c.sample(spacing, Sampling::UniformX);
        let n = xs.len() - 1;
        let steps: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
        let (lo, hi) = steps
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
        println!("X = {xw:.6}, n = {n}, steps {lo:.9}–{hi:.9} (Δ = {spacing})");
        assert_eq!((xs[0], xs[n]), (-xw, xw));
        assert!(hi - lo < 1e-14, "unequal steps {lo}–{hi}");
        assert!(
            (lo - spacing).abs() <= 0.5 / n as f64 * spacing,
            "step {lo} for Δ = {spacing}"
        );
    }

    /// The half-width solves f(X) = H_w for any α, β, n and H_w (the defaults are all 1 or 4:
    /// a β or an α on the wrong side would not show there).
    #[test]
    fn the_half_width_is_where_the_curve_reaches_the_wall_height() {
        for (alpha, beta, n, height) in [
            (1.0, 1.0, 4, 1.2818),
            (0.7, 1.6, 4, 0.9),
            (2.5, 0.4, 36, 1.7),
        ] {
            let c = Catenary {
                alpha,
                beta,
                n,
                height,
            };
            let x = c.half_width();
            let f = c.f(x);
            println!("α {alpha}, β {beta}, n {n}: X = {x:.9}, f(X) = {f:.15} (H_w = {height})");
            assert!((f - height).abs() < 1e-12 * height, "f(X) = {f}");
        }
    }

    /// Inside the well: strictly above the curve, within |x| < X and below the level.
    #[test]
    fn inside_is_above_the_curve_within_the_wall_and_below_the_level() {
        let c = Catenary::default();
        let xw = c.half_width();
        let y9 = c.f(0.9);
        for (x, level, want) in [
            ([0.0, 0.5], 1.0, true),
            ([0.9, y9 + 1e-9], 1.0, true),
            ([0.9, y9], 1.0, false),
            ([0.9, y9 - 1e-9], 1.0, false),
            ([-0.5, 1.1], 1.0, false),
            ([-xw - 1e-9, 1.2], 2.0, false),
            ([-xw + 1e-6, 1.2818], 2.0, true),
            // On the wall's ends |x| = X exactly: outside (the open interval).
            ([xw, 1.5], 2.0, false),
            ([-xw, 1.5], 2.0, false),
            // At the level exactly: outside.
            ([0.0, 1.0], 1.0, false),
        ] {
            assert_eq!(c.inside(x, level), want, "{x:?} below {level}");
        }
    }

    /// The printed (5.12) density is SPEC §5's erratum text, √(1 + 64β²/α² x¹⁴ sinh(βx⁸)), at
    /// shapes where every factor matters (α, β ≠ 1), and it differs from the correct
    /// √(1 + f′²) = √(1 + 64β²/α² x¹⁴ sinh²(βx⁸)) by the missing square.
    #[test]
    fn printed_density_is_the_printed_5_12() {
        for (alpha, beta, x) in [(1.0, 1.0, 0.9), (1.7, 0.6, -0.8), (0.8, 1.3, 0.95)] {
            let c = Catenary {
                alpha,
                beta,
                n: 4,
                height: 1.2818,
            };
            let s = (beta * f64::powi(x, 8)).sinh();
            let printed = (1.0 + 64.0 * beta * beta / (alpha * alpha) * x.powi(14) * s).sqrt();
            let correct = (1.0 + 64.0 * beta * beta / (alpha * alpha) * x.powi(14) * s * s).sqrt();
            eprintln!(
                "(α, β, x) = ({alpha}, {beta}, {x}): printed {:.6}, correct {:.6}",
                c.root(x, true),
                c.root(x, false)
            );
            assert!((c.root(x, true) - printed).abs() <= 1e-14 * printed);
            assert!((c.root(x, false) - correct).abs() <= 1e-14 * correct);
            assert!(
                (printed - correct).abs() > 1e-3,
                "the square must matter here"
            );
        }
    }

    /// Each arc-length point is Newton's root to the resolution of the positions: the arc from lo
    /// is below the step 8 ulp of X to the left of the point and above it 8 ulp of X to the right
    /// (twice the stopping rule's 4 ulp; near x = 0 the ulp of x itself is no measure). The tangent
    /// start is within ½ κ_max step² of that root ([`Catenary::tangent_start`]'s bound). And
    /// Newton, from that start, converges quadratically: the start's relative error is ε0 ≤ ½ κ_max
    /// step and ε_(k+1) = O(ε_k²), so where κ_max step ≤ 0.1 (ε0 ≤ 0.05: 0.05, 2.5e-3, 6e-6, 4e-11,
    /// 1e-21) at most 4 corrections reach f64's resolution; a start on the wrong side of lo, or a
    /// safeguard that rejects every Newton step (bisection: ~50), needs more. Where κ_max step is
    /// larger (the n = 36 well's corners; the coarse spacings 0.2 and 0.5) only convergence is
    /// asserted; there the safeguard acts (Newton iterates outside the bracket, bisected instead),
    /// and it must have acted somewhere. Wells n = 1, 4, 36 and an α, β ≠ 1 shape, spacings 0.5,
    /// 0.2, 0.05 and 0.01.
    #[test]
    fn arc_steps_converge_in_a_few_newton_corrections() {
        let mut bisections = 0;
        for (alpha, beta, n) in [(1.0, 1.0, 1), (1.0, 1.0, 4), (1.0, 1.0, 36), (1.7, 0.6, 4)] {
            let c = Catenary {
                alpha,
                beta,
                n,
                height: 1.2818,
            };
            let xw = c.half_width();
            let kappa = (0..=2000)
                .map(|k| c.curvature(-xw + xw * k as f64 / 1000.0))
                .fold(0.0, f64::max);
            let total = c.arc_length(xw);
            for spacing in [0.5, 0.2, 0.05, 0.01] {
                let n_steps = (total / spacing).round() as usize;
                let step = total / n_steps as f64;
                let (mut lo, mut most, mut sum, mut start_off) = (-xw, 0u32, 0u32, 0.0f64);
                let mut bisected = 0;
                for _ in 1..n_steps {
                    let (x, k, b) = c.arc_step(lo, step, xw);
                    bisected += b;
                    assert!(x > lo && x < xw, "n = {n}: the point {x} left ({lo}, {xw})");
                    let d = 8.0 * (xw.next_up() - xw);
                    let (left, right) = (c.arc_between(lo, x - d), c.arc_between(lo, x + d));
                    assert!(
                        left < step && right > step,
                        "n = {n}, x = {x}: the arc {left:e}, {right:e} 8 ulp either side of {step:e}"
                    );
                    let off = (c.tangent_start(lo, step, xw) - x).abs();
                    assert!(
                        off <= 0.5 * kappa * step * step,
                        "n = {n}, x = {x}: the start is {off:e} off"
                    );
                    (most, sum, start_off) = (most.max(k), sum + k, start_off.max(off / step));
                    lo = x;
                }
                println!(
                    "α {alpha}, β {beta}, n {n}, Δ {spacing}: κ_max step {:.3}, {} points, start off ≤ {start_off:.1e} step, corrections max {most}, mean {:.2}, bisections {bisected}",
                    kappa * step,
                    n_steps - 1,
                    sum as f64 / (n_steps - 1) as f64
                );
                assert!(most < 100, "n = {n}, Δ {spacing}: not converged");
                bisections += bisected;
                if kappa * step <= 0.1 {
                    assert!(most <= 4, "n = {n}, Δ {spacing}: {most} corrections");
                }
            }
        }
        println!("bisections in all: {bisections}");
        assert!(bisections > 0, "the safeguard never acted");
    }

    /// An empty `[boundary.catenary]` table is the dissertation's well (SPEC §5: α = β = 1,
    /// n = 4, wall height 1.2818, arc-length sampling, Δ from the scene's dx).
    #[test]
    fn an_empty_catenary_table_is_the_dissertations_well() {
        let spec: CatenarySpec = toml::from_str("").unwrap();
        let c = spec.curve();
        assert_eq!((c.alpha, c.beta, c.n, c.height), (1.0, 1.0, 4, 1.2818));
        assert_eq!((spec.spacing, spec.sampling), (None, Sampling::ArcLength));
    }
}
