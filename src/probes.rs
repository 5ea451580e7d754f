//! Probes and gauges: what a sensor in the tank reads.
//!
//! A `[[probe]]` samples pressure and velocity at a point by a Shepard-normalised kernel
//! interpolation over the fluid particles, f(x) = Σ_j V_j f_j W(x − x_j) / Σ_j V_j W(x − x_j),
//! V_j = m_j/ρ_j (DualSPHysics' MeasureTool and PySPH's probe interpolation do the same). A
//! `[[gauge]]` is a line that reports the free-surface height: the highest point along it where
//! the kernel-interpolated fluid fraction Σ_j V_j W(x − x_j) crosses ½, found on a grid of dx/4
//! along the line and located by linear interpolation between its two bracketing points.
//!
//! Each probe and gauge samples at its own interval (`every`), independent of the frames: at the
//! end of the first step that reaches each sampling time (the run's Δt is not changed by a probe,
//! so adding one does not change the run; each row carries the time it was taken at).

use crate::kernel::Kernel;
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// Below this Shepard sum Σ V W the probe is dry: it reads pressure 0 and velocity 0 (its
/// `fluid_fraction` column says so), as DualSPHysics' MeasureTool reads zero without fluid.
pub const DRY: f64 = 0.1;

/// `[[probe]]`: a point sensor.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// File and channel name (`probe_<name>.csv`); letters, digits, `-` and `_`.
    pub name: String,
    pub position: [f64; 2],
    /// Sampling interval [s] (default: the frame interval).
    #[serde(default)]
    pub every: Option<f64>,
}

/// `[[gauge]]`: a free-surface gauge along the segment `from` → `to` (usually vertical, from
/// below the surface upwards).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeSpec {
    pub name: String,
    pub from: [f64; 2],
    pub to: [f64; 2],
    #[serde(default)]
    pub every: Option<f64>,
}

/// One probe reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ProbeSample {
    pub t: f64,
    pub pressure: f64,
    pub velocity: [f64; 2],
    /// Σ_j V_j W(x − x_j): ≈ 1 inside the fluid, ½ at a free surface or a wall, 0 when dry.
    pub fluid_fraction: f64,
}

/// One gauge reading: the surface point on the line (NaN-free: a dry gauge reports its `from`
/// point and `wet = false`, a submerged one its `to` point and `wet = true`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GaugeSample {
    pub t: f64,
    pub x: f64,
    pub height: f64,
    /// Whether fluid was found on the line at all.
    pub wet: bool,
}

/// Σ_j V_j W(x − x_j) f_j and the Shepard sum, over the fluid particles within the support.
fn sums<K: Kernel<2>>(
    kernel: &K,
    h: f64,
    parts: &Particles<2>,
    at: [f64; 2],
    mut f: impl FnMut(usize, f64),
) -> f64 {
    let radius = kernel.support_radius(h);
    let r2max = radius * radius;
    let mut shepard = 0.0;
    for j in 0..parts.n_fluid {
        let x = [at[0] - parts.position[j][0], at[1] - parts.position[j][1]];
        let r2 = x[0] * x[0] + x[1] * x[1];
        if r2 >= r2max {
            continue;
        }
        let vw = parts.mass[j] / parts.density[j] * kernel.value(&x, r2.sqrt(), h);
        shepard += vw;
        f(j, vw);
    }
    shepard
}

/// The probe reading at `at` (summed in particle order: bitwise independent of threads).
pub fn sample_probe<K: Kernel<2>>(
    kernel: &K,
    h: f64,
    parts: &Particles<2>,
    at: [f64; 2],
    t: f64,
) -> ProbeSample {
    let (mut p, mut v) = (0.0, [0.0; 2]);
    let shepard = sums(kernel, h, parts, at, |j, vw| {
        p += vw * parts.pressure[j];
        v[0] += vw * parts.velocity[j][0];
        v[1] += vw * parts.velocity[j][1];
    });
    if shepard < DRY {
        return ProbeSample {
            t,
            fluid_fraction: shepard,
            ..Default::default()
        };
    }
    ProbeSample {
        t,
        pressure: p / shepard,
        velocity: [v[0] / shepard, v[1] / shepard],
        fluid_fraction: shepard,
    }
}

/// The fluid fraction Σ_j V_j W(x − x_j) at a point.
pub fn fluid_fraction<K: Kernel<2>>(kernel: &K, h: f64, parts: &Particles<2>, at: [f64; 2]) -> f64 {
    sums(kernel, h, parts, at, |_, _| {})
}

/// The gauge reading: scanning from `to` towards `from` on points dx/4 apart, the first point
/// whose fluid fraction reaches ½, interpolated linearly with the point before it.
pub fn sample_gauge<K: Kernel<2>>(
    kernel: &K,
    h: f64,
    dx: f64,
    parts: &Particles<2>,
    g: &GaugeSpec,
    t: f64,
) -> GaugeSample {
    let d = [g.to[0] - g.from[0], g.to[1] - g.from[1]];
    let len = d[0].hypot(d[1]);
    let n = ((4.0 * len / dx).ceil() as usize).max(1);
    let point = |k: usize| {
        let s = 1.0 - k as f64 / n as f64;
        [g.from[0] + s * d[0], g.from[1] + s * d[1]]
    };
    let mut prev = (point(0), fluid_fraction(kernel, h, parts, point(0)));
    if prev.1 >= 0.5 {
        return GaugeSample {
            t,
            x: g.to[0],
            height: g.to[1],
            wet: true,
        };
    }
    for k in 1..=n {
        let p = point(k);
        let f = fluid_fraction(kernel, h, parts, p);
        if f >= 0.5 {
            let w = (0.5 - prev.1) / (f - prev.1);
            return GaugeSample {
                t,
                x: prev.0[0] + w * (p[0] - prev.0[0]),
                height: prev.0[1] + w * (p[1] - prev.0[1]),
                wet: true,
            };
        }
        prev = (p, f);
    }
    GaugeSample {
        t,
        x: g.from[0],
        height: g.from[1],
        wet: false,
    }
}

/// The recorded series of a run, one per probe and gauge (in scene order).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Series {
    pub probes: Vec<(ProbeSpec, Vec<ProbeSample>)>,
    pub gauges: Vec<(GaugeSpec, Vec<GaugeSample>)>,
}

impl Series {
    /// The samples of the probe `name`; a name the scene has no probe of is an error naming it.
    pub fn probe(&self, name: &str) -> crate::error::Result<&[ProbeSample]> {
        named(
            &self.probes,
            |p| p.name == name,
            "probe",
            name,
            "the name of one of the scene's [[probe]]s",
        )
    }

    /// The samples of the gauge `name`; a name the scene has no gauge of is an error naming it.
    pub fn gauge(&self, name: &str) -> crate::error::Result<&[GaugeSample]> {
        named(
            &self.gauges,
            |g| g.name == name,
            "gauge",
            name,
            "the name of one of the scene's [[gauge]]s",
        )
    }
}

fn named<'a, S, T>(
    list: &'a [(S, Vec<T>)],
    is: impl Fn(&S) -> bool,
    key: &'static str,
    name: &str,
    expected: &'static str,
) -> crate::error::Result<&'a [T]> {
    list.iter()
        .find(|(s, _)| is(s))
        .map(|(_, rows)| rows.as_slice())
        .ok_or_else(|| crate::error::Error::CaseField {
            key,
            value: name.to_string(),
            expected,
        })
}

/// `probe_<name>.csv`: a `#` header with the probe's position and the interpolation, then
/// `t,pressure,velocity_x,velocity_y,fluid_fraction`.
pub fn probe_csv(spec: &ProbeSpec, rows: &[ProbeSample]) -> String {
    let mut s = format!(
        "# probe {} at ({}, {}) m: Shepard-normalised kernel interpolation over fluid particles; pressure 0 where fluid_fraction < {DRY} (dry)\nt,pressure,velocity_x,velocity_y,fluid_fraction\n",
        spec.name, spec.position[0], spec.position[1]
    );
    for r in rows {
        s.push_str(&format!(
            "{:.10e},{:.10e},{:.10e},{:.10e},{:.10e}\n",
            r.t, r.pressure, r.velocity[0], r.velocity[1], r.fluid_fraction
        ));
    }
    s
}

/// `gauge_<name>.csv`: a `#` header with the line, then `t,x,height,wet`.
pub fn gauge_csv(spec: &GaugeSpec, rows: &[GaugeSample]) -> String {
    let mut s = format!(
        "# gauge {} from ({}, {}) to ({}, {}) m: the highest point where the fluid fraction Σ V W crosses 1/2\nt,x,height,wet\n",
        spec.name, spec.from[0], spec.from[1], spec.to[0], spec.to[1]
    );
    for r in rows {
        s.push_str(&format!(
            "{:.10e},{:.10e},{:.10e},{}\n",
            r.t, r.x, r.height, r.wet as u8
        ));
    }
    s
}

/// Figures of a pressure series on a wall, in the units of a dam break (T = t√(g/H),
/// p/(ρ0 g H)): the impact time (the first sample above `impact` ρ0gH), the plateau mean over
/// the window, the plateau noise — the rms of p minus its centred moving average over ΔT = 0.25
/// (what the eye sees as noise on a wall-pressure plot: oscillations faster than the flow) —
/// and the extremes over the whole series.
#[derive(Clone, Copy, Debug)]
pub struct WallFigures {
    pub impact: f64,
    pub plateau: f64,
    pub noise: f64,
    pub p_min: f64,
    pub p_max: f64,
    pub fraction: f64,
}

pub fn wall_figures(
    rows: &[ProbeSample],
    t_scale: f64,
    p_scale: f64,
    window: [f64; 2],
    impact: f64,
) -> WallFigures {
    let d: Vec<(f64, f64, f64)> = rows
        .iter()
        .map(|r| (r.t * t_scale, r.pressure / p_scale, r.fluid_fraction))
        .collect();
    let win: Vec<&(f64, f64, f64)> = d
        .iter()
        .filter(|x| x.0 >= window[0] && x.0 <= window[1])
        .collect();
    let n = win.len().max(1) as f64;
    let mut dev2 = 0.0;
    for x in &win {
        let (mut s, mut c) = (0.0, 0.0);
        for y in d.iter().filter(|y| (y.0 - x.0).abs() <= 0.125) {
            s += y.1;
            c += 1.0;
        }
        dev2 += (x.1 - s / c).powi(2);
    }
    WallFigures {
        impact: d
            .iter()
            .find(|x| x.1 > impact)
            .map(|x| x.0)
            .unwrap_or(f64::INFINITY),
        plateau: win.iter().map(|x| x.1).sum::<f64>() / n,
        noise: (dev2 / n).sqrt(),
        p_min: d.iter().map(|x| x.1).fold(f64::INFINITY, f64::min),
        p_max: d.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max),
        fraction: win.iter().map(|x| x.2).sum::<f64>() / n,
    }
}

/// A digitised curve (T, p) sampled every `step` by linear interpolation, from its first time
/// to its last, after sorting it and averaging the points that share a time: a digitisation's
/// points are irregular (dense where the line bends or where two traces of a thick line
/// interleave), so a plain mean over them would weight those stretches.
pub fn resample(points: &[(f64, f64)], step: f64) -> Vec<(f64, f64)> {
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64, f64)> = Vec::new();
    for (t, p) in sorted {
        match merged.last_mut() {
            Some(m) if m.0 == t => {
                m.1 += p;
                m.2 += 1.0;
            }
            _ => merged.push((t, p, 1.0)),
        }
    }
    let curve: Vec<(f64, f64)> = merged.iter().map(|m| (m.0, m.1 / m.2)).collect();
    let (Some(first), Some(last)) = (curve.first(), curve.last()) else {
        return Vec::new();
    };
    let n = ((last.0 - first.0) / step).floor() as usize;
    let mut out = Vec::with_capacity(n + 1);
    let mut k = 0;
    for i in 0..=n {
        let t = first.0 + i as f64 * step;
        while k + 2 < curve.len() && curve[k + 1].0 < t {
            k += 1;
        }
        let (a, b) = (curve[k], curve[(k + 1).min(curve.len() - 1)]);
        let p = if b.0 > a.0 {
            a.1 + (b.1 - a.1) * ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0)
        } else {
            a.1
        };
        out.push((t, p));
    }
    out
}

/// The largest p of (T, p) samples over the window and its T (a dam-break probe's secondary
/// peak, when the overturning wave falls back onto the water at the wall); `None` when no
/// sample lies in the window.
pub fn peak_in(points: &[(f64, f64)], window: [f64; 2]) -> Option<(f64, f64)> {
    points
        .iter()
        .filter(|x| x.0 >= window[0] && x.0 <= window[1])
        .fold(None, |best: Option<(f64, f64)>, &(t, p)| match best {
            Some((bp, _)) if bp >= p => best,
            _ => Some((p, t)),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    /// A line through irregular, repeated points is resampled on its own grid: the samples lie
    /// on the line (a linear interpolation of a linear function is exact), repeated times are
    /// averaged, and the peak of a tent is its apex.
    #[test]
    fn resample_and_peak_follow_a_digitised_line() {
        let pts = [(2.0, 4.0), (1.0, 2.0), (1.0, 2.2), (1.5, 3.1), (3.0, 6.0)];
        let r = resample(&pts, 0.25);
        assert_eq!(r.len(), 9);
        for &(t, p) in &r {
            // Through (1, 2.1), (1.5, 3.1), (2, 4), (3, 6).
            let want = if t <= 1.5 {
                2.1 + 2.0 * (t - 1.0)
            } else if t <= 2.0 {
                3.1 + 1.8 * (t - 1.5)
            } else {
                4.0 + 2.0 * (t - 2.0)
            };
            assert!((p - want).abs() < 1e-12, "{t}: {p} vs {want}");
        }
        let tent: Vec<(f64, f64)> = (0..=20)
            .map(|i| (i as f64 * 0.1, 1.0 - (i as f64 * 0.1 - 1.3).abs()))
            .collect();
        let (p, t) = peak_in(&tent, [0.5, 2.0]).unwrap();
        assert!(
            (t - 1.3).abs() < 1e-12 && (p - 1.0).abs() < 1e-12,
            "{p} at {t}"
        );
        assert_eq!(peak_in(&tent, [3.0, 4.0]), None);
    }
    /// The wall figures of a synthetic series with known answers: p = 0 until T = 2.5, then
    /// 0.5 + 0.1 sin(2π T/0.05), sampled every ΔT = 0.01 (five samples a period). The moving
    /// average over ±0.125 spans 25 samples, five whole periods, so it is 0.5 and the noise is the
    /// sine's rms on five equidistant phases, 0.1/√2; the plateau over [2.995, 5.495] (the 250
    /// samples T = 3.00 … 5.49, 50 periods) is 0.5; the impact is the first sample above 0.2,
    /// T = 2.5; the extremes are 0 and the largest sample, 0.5 + 0.1 sin(2π/5); the fraction is
    /// the window's mean. The series is given in seconds and pascals (t = T/2,
    /// P = 10 p) to check the scales.
    #[test]
    fn wall_figures_read_a_synthetic_series() {
        let rows: Vec<ProbeSample> = (0..=800)
            .map(|i| {
                let tt = i as f64 * 0.01;
                let p = if i < 250 {
                    0.0
                } else {
                    0.5 + 0.1 * (2.0 * std::f64::consts::PI * (i % 5) as f64 / 5.0).sin()
                };
                ProbeSample {
                    t: tt / 2.0,
                    pressure: 10.0 * p,
                    velocity: [0.0; 2],
                    fluid_fraction: if (300..550).contains(&i) { 0.8 } else { 0.3 },
                }
            })
            .collect();
        let f = wall_figures(&rows, 2.0, 10.0, [2.995, 5.495], 0.2);
        eprintln!("{f:?}");
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(f.impact, 2.5), "{f:?}");
        assert!(close(f.plateau, 0.5), "{f:?}");
        assert!(close(f.noise, 0.1 / 2f64.sqrt()), "{f:?}");
        assert!(close(f.p_min, 0.0), "{f:?}");
        let top = 0.5 + 0.1 * (2.0 * std::f64::consts::PI / 5.0).sin();
        assert!(close(f.p_max, top), "{f:?}");
        assert!(close(f.fraction, 0.8), "{f:?}");
        // A series that never exceeds the threshold has no impact.
        let f = wall_figures(&rows, 2.0, 10.0, [2.995, 5.495], 0.7);
        assert_eq!(f.impact, f64::INFINITY);
    }

    use crate::particles::Kind;

    /// A sensor is found by its name; a name the scene has none of is an error that names it.
    #[test]
    fn series_finds_sensors_by_name() {
        let gauge = |name: &str| GaugeSpec {
            name: name.into(),
            from: [0.0, 0.0],
            to: [0.0, 1.0],
            every: None,
        };
        let sample = |height| GaugeSample {
            height,
            ..Default::default()
        };
        let s = Series {
            probes: Vec::new(),
            gauges: vec![
                (gauge("a"), vec![sample(1.0)]),
                (gauge("b"), vec![sample(2.0)]),
            ],
        };
        assert_eq!(s.gauge("b").unwrap()[0].height, 2.0);
        let e = s.gauge("c").unwrap_err().to_string();
        assert!(e.contains("\"c\"") && e.contains("[[gauge]]"), "{e}");
        let e = s.probe("b").unwrap_err().to_string();
        assert!(e.contains("probe") && e.contains("[[probe]]"), "{e}");
    }

    /// A lattice of still water with hydrostatic pressure P = ρ0 g (H − y): a probe in the
    /// interior reads the linear field exactly up to the Shepard interpolation's second-order
    /// error (zero for a linear field on a full symmetric support: ≤ 1e-9 relative); a gauge
    /// finds the surface within dx/2 of H (the fluid fraction crosses ½ at the lattice's edge,
    /// H, up to the kernel's discrete sum there).
    #[test]
    fn probe_and_gauge_read_still_water() {
        let (dx, h, rho0, g, depth) = (0.01, 0.013, 1000.0, 9.81, 0.3);
        let parts = still_water();
        let k = CubicSpline;
        let at = [0.2, 0.1];
        let s = sample_probe(&k, h, &parts, at, 0.25);
        assert_eq!(s.t, 0.25);
        let exact = rho0 * g * (depth - at[1]);
        eprintln!(
            "probe at {at:?}: P = {:.6} Pa (exact {exact:.6}), fraction {:.6}",
            s.pressure, s.fluid_fraction
        );
        assert!((s.pressure - exact).abs() < 1e-9 * exact);
        assert!((s.velocity[0] - 0.2).abs() < 1e-12 && (s.velocity[1] + 0.1).abs() < 1e-12);
        // A dry probe reads zeros, at the time it was sampled; one just above the surface,
        // within the support of the top row but below the DRY fraction, reads zeros too and
        // reports the fraction it found.
        let dry = sample_probe(&k, h, &parts, [0.2, 0.5], 0.5);
        assert_eq!((dry.t, dry.pressure, dry.fluid_fraction), (0.5, 0.0, 0.0));
        let damp = sample_probe(&k, h, &parts, [0.2, 0.316], 0.5);
        eprintln!(
            "probe 0.021 m above the top row: fraction {:.4}",
            damp.fluid_fraction
        );
        assert!(
            damp.fluid_fraction > 0.0 && damp.fluid_fraction < DRY,
            "{damp:?}"
        );
        assert_eq!((damp.t, damp.pressure, damp.velocity), (0.5, 0.0, [0.0; 2]));
        assert_eq!(
            damp.fluid_fraction,
            fluid_fraction(&k, h, &parts, [0.2, 0.316])
        );
        // The fraction Σ V W is dimensionless: the same lattice 100 times larger (dx = 1 m,
        // h = 1.3 m, a support of 2.6 m) reads the same fraction to round-off.
        let mut big = parts.clone();
        for j in 0..big.len() {
            big.position[j] = [100.0 * big.position[j][0], 100.0 * big.position[j][1]];
            big.mass[j] *= 1e4;
        }
        let (small, large) = (
            fluid_fraction(&k, h, &parts, [0.2, 0.29]),
            fluid_fraction(&k, 100.0 * h, &big, [20.0, 29.0]),
        );
        eprintln!("fraction at (0.2, 0.29) m: {small:.15}; at 100 × that scale {large:.15}");
        assert!((small - large).abs() < 1e-12, "{small} vs {large}");
        let gauge = GaugeSpec {
            name: "g".into(),
            from: [0.2, 0.0],
            to: [0.2, 0.5],
            every: None,
        };
        let r = sample_gauge(&k, h, dx, &parts, &gauge, 0.0);
        eprintln!("gauge: surface at y = {:.5} (H = {depth})", r.height);
        assert!(r.wet && (r.height - depth).abs() < 0.5 * dx, "{r:?}");
        // A slanted gauge, (0.05, 0) → (0.35, 0.5), crosses the surface y = H at x = 0.23: its
        // reading lies on its line (to round-off: the interpolation between two of the line's
        // points) and within dx/2 of H in height, so within 0.3 dx of 0.23 in x.
        let slanted = GaugeSpec {
            from: [0.05, 0.0],
            to: [0.35, 0.5],
            ..gauge.clone()
        };
        let r = sample_gauge(&k, h, dx, &parts, &slanted, 0.25);
        let on_line = 0.05 + (r.height - 0.0) * (0.35 - 0.05) / 0.5;
        eprintln!(
            "slanted gauge: ({:.5}, {:.5}), the line's x at that height {on_line:.5}",
            r.x, r.height
        );
        assert!(r.wet && r.t == 0.25, "{r:?}");
        assert!((r.x - on_line).abs() < 1e-12, "{r:?} is off its line");
        assert!((r.height - depth).abs() < 0.5 * dx, "{r:?}");
        assert!((r.x - 0.23).abs() < 0.3 * dx, "{r:?}");
    }

    /// A 0.4 m × 0.3 m lattice of water (dx = 0.01 m, ρ0 = 1000) with the hydrostatic pressure
    /// ρ0 g (0.3 m − y), translating at (0.2, −0.1) m/s (both components, so that a probe's
    /// velocity is read in each).
    fn still_water() -> Particles<2> {
        let (dx, rho0, g, depth) = (0.01, 1000.0, 9.81, 0.3);
        let mut parts = Particles::<2>::default();
        for j in 0..30 {
            for i in 0..40 {
                let x = [(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx];
                parts.push(Kind::Fluid, x, [0.2, -0.1], rho0, rho0 * dx * dx);
            }
        }
        for k in 0..parts.len() {
            parts.pressure[k] = rho0 * g * (depth - parts.position[k][1]);
        }
        parts
    }

    /// The gauge's scan on points s ≤ dx/4 apart finds the highest crossing of ½ to the accuracy
    /// of a linear interpolation on that grid: |y − y0| ≤ s²/8 · max|f″| / min|f′| over the
    /// bracket (the interpolation error of f, divided by its slope), with y0 the crossing of the
    /// fluid fraction f found by bisection to 1e-13 m and f′, f″ by central differences. A gauge
    /// whose top is under water reads its `to` point, wet; one wholly above the water its `from`
    /// point, dry.
    #[test]
    fn gauge_finds_the_crossing_its_scan_resolves() {
        let (dx, h): (f64, f64) = (0.01, 0.013);
        let parts = still_water();
        let k = CubicSpline;
        let x = 0.2;
        let f = |y: f64| fluid_fraction(&k, h, &parts, [x, y]);
        let (mut lo, mut hi) = (0.28, 0.32);
        assert!(f(lo) > 0.5 && f(hi) < 0.5, "{} {}", f(lo), f(hi));
        while hi - lo > 1e-13 {
            let mid = 0.5 * (lo + hi);
            if f(mid) >= 0.5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let y0 = 0.5 * (lo + hi);
        // A gauge 3 m long (so that its scan has 1 200 points, n = ⌈4 L/dx⌉).
        let gauge = GaugeSpec {
            name: "g".into(),
            from: [x, 0.0],
            to: [x, 3.0],
            every: None,
        };
        let n = (4.0 * 3.0 / dx).ceil();
        let s = 3.0 / n;
        let e = 1e-5;
        let (mut f2, mut f1) = (0.0f64, f64::INFINITY);
        for i in 0..=100 {
            let y = y0 - s + 2.0 * s * i as f64 / 100.0;
            f2 = f2.max(((f(y + e) - 2.0 * f(y) + f(y - e)) / (e * e)).abs());
            f1 = f1.min(((f(y + e) - f(y - e)) / (2.0 * e)).abs());
        }
        let bound = s * s / 8.0 * f2 / f1;
        let r = sample_gauge(&k, h, dx, &parts, &gauge, 0.0);
        eprintln!(
            "gauge {:.7} m, crossing {y0:.7} m: error {:.2e} m (bound {bound:.2e} m at s = {s} m)",
            r.height,
            (r.height - y0).abs()
        );
        assert!(r.wet && (r.height - y0).abs() <= bound, "{r:?}");
        let submerged = GaugeSpec {
            from: [x, 0.1],
            to: [x, 0.25],
            ..gauge.clone()
        };
        let r = sample_gauge(&k, h, dx, &parts, &submerged, 0.0);
        assert!(r.wet && (r.x, r.height) == (x, 0.25), "{r:?}");
        let above = GaugeSpec {
            from: [x, 0.35],
            ..gauge.clone()
        };
        let r = sample_gauge(&k, h, dx, &parts, &above, 0.0);
        assert!(!r.wet && (r.x, r.height) == (x, 0.35), "{r:?}");
    }
}
