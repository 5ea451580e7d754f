//! Adaptive Gauss–Kronrod (7/15) quadrature: the independent numerical path beside the exact
//! rational integrals.

const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

fn gk15(f: &mut dyn FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let hl = 0.5 * (b - a);
    let fc = f(c);
    let mut k = fc * WGK[7];
    let mut g = fc * WG[3];
    for j in 0..7 {
        let x = hl * XGK[j];
        let s = f(c - x) + f(c + x);
        k += WGK[j] * s;
        if j % 2 == 1 {
            g += WG[j / 2] * s;
        }
    }
    (k * hl, ((k - g) * hl).abs())
}

/// ∫_a^b f with absolute error estimate ≤ `tol` (best effort; the returned estimate is the sum
/// of the Kronrod–Gauss differences of the accepted panels).
pub fn integrate(f: &mut dyn FnMut(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
    fn rec(f: &mut dyn FnMut(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32) -> (f64, f64) {
        let (v, e) = gk15(f, a, b);
        // Stop at the tolerance, or at the round-off floor of the panel (an unattainable
        // tolerance must not subdivide to the full depth).
        if e <= tol
            || e <= 50.0 * f64::EPSILON * v.abs()
            || depth == 0
            || (b - a).abs() < 1e-15 * (1.0 + a.abs())
        {
            return (v, e);
        }
        let m = 0.5 * (a + b);
        let (v1, e1) = rec(f, a, m, 0.5 * tol, depth - 1);
        let (v2, e2) = rec(f, m, b, 0.5 * tol, depth - 1);
        (v1 + v2, e1 + e2)
    }
    rec(f, a, b, tol, 40)
}

/// ∫ over `[a, b]` split at the given interior breakpoints (kinks of the integrand).
pub fn integrate_split(
    f: &mut dyn FnMut(f64) -> f64,
    a: f64,
    b: f64,
    breaks: &[f64],
    tol: f64,
) -> (f64, f64) {
    let mut pts: Vec<f64> = vec![a];
    let mut inner: Vec<f64> = breaks.iter().copied().filter(|&x| x > a && x < b).collect();
    inner.sort_by(f64::total_cmp);
    pts.extend(inner);
    pts.push(b);
    let n = (pts.len() - 1) as f64;
    pts.windows(2).fold((0.0, 0.0), |(v, e), w| {
        let (dv, de) = integrate(f, w[0], w[1], tol / n);
        (v + dv, e + de)
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn integrates_smooth_and_kinked() {
        let (v, _) = super::integrate(&mut |x: f64| x.sin(), 0.0, std::f64::consts::PI, 1e-13);
        assert!((v - 2.0).abs() < 1e-12, "{v}");
        let (v, _) = super::integrate_split(&mut |x: f64| (x - 0.3).abs(), 0.0, 1.0, &[0.3], 1e-13);
        assert!((v - (0.045 + 0.245)).abs() < 1e-13, "{v}");
    }
}
