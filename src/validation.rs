//! Validation against experiments that a user runs from the command line: the Buchner 2002 dam
//! break's wall pressure (`verisph buchner`).

use crate::error::{Error, Result};
use crate::probes::{wall_figures, WallFigures};
use crate::scene::Scene;
use crate::sim::{run, RunOptions};
use std::path::Path;

/// The run's wall-probe figures and the experiment's (PySPH's digitisation), in T = t√(g/H) and
/// p/(ρ0 g H), and the plot written.
pub struct BuchnerReport {
    pub sph: WallFigures,
    pub experiment: WallFigures,
    /// At sensor P1 (the scene's probe `P1`, when it has one): the run's four figures
    /// ([`P1_FIGURES`]) and each one's band, from the experiment and the peers.
    pub p1: Option<([f64; 4], Vec<Band>)>,
    /// The secondary peak (p, T) of the `wall` probe over T in [5.5, 7].
    pub wall_peak: Option<(f64, f64)>,
    pub plot: std::path::PathBuf,
    pub n_fluid: usize,
    pub steps: u64,
}

/// Run a Buchner scene (its probe `wall`, its `reference.height` H) into `out`, and plot the
/// probe's pressure against the three digitisations of the experiment
/// (`probe_vs_experiment.png`). The figures use the plateau window T ∈ [3, 5.5] and the impact
/// threshold 0.2 ρ0gH.
pub fn buchner(scene: Scene, out: &Path) -> Result<BuchnerReport> {
    let h = scene
        .reference_number("height")
        .ok_or(Error::NoSceneReference { key: "height" })?;
    let g = scene.gravity_magnitude();
    let (ts, ps) = ((g / h).sqrt(), scene.fluid.rho0 * g * h);
    let scene_dx = scene.particles.dx;
    let opts = RunOptions {
        out_dir: Some(out.to_path_buf()),
        ..Default::default()
    };
    let s = run(scene, &opts)?;
    let rows = s.series.probe("wall")?;
    let sph = wall_figures(rows, ts, ps, [3.0, 5.5], 0.2);
    let exp = crate::reference::buchner_pressure()?;
    let as_samples: Vec<crate::probes::ProbeSample> = exp[0]
        .1
        .iter()
        .map(|&(t, p)| crate::probes::ProbeSample {
            t,
            pressure: p,
            ..Default::default()
        })
        .collect();
    let experiment = wall_figures(&as_samples, 1.0, 1.0, [3.0, 5.5], 0.2);
    let plot = out.join("probe_vs_experiment.png");
    let line: Vec<(f64, f64)> = rows.iter().map(|r| (r.t * ts, r.pressure / ps)).collect();
    let (window, peak_window) = ([3.0, 5.5], [5.5, 7.0]);
    let wall_peak = crate::probes::peak_in(&line, peak_window);
    let mut panels = vec![crate::plot::Panel {
        title: "Buchner 2002: wall pressure at (5.366H, 0.2H)",
        x_label: "t √(g/H)",
        y_label: "p / (ρ0 g H)",
        series: vec![("verisph probe `wall`".to_string(), line)],
        points: exp,
    }];
    let mut p1 = None;
    if let Some((_, r1)) = s.series.probes.iter().find(|(p, _)| p.name == "P1") {
        let sph1: Vec<(f64, f64)> = r1.iter().map(|r| (r.t * ts, r.pressure / ps)).collect();
        let n = h / scene_dx;
        let bands = (0..P1_FIGURES.len())
            .map(|k| p1_band(k, p1_peers(k), n, window, peak_window))
            .collect::<Result<Vec<_>>>()?;
        p1 = Some((p1_figures(&sph1, window, peak_window), bands));
        let peers = crate::reference::buchner_sensor_p1()?;
        // All as lines, the run first (underneath), the experiment last (on top): markers
        // would hide the peers' curves, which follow the experiment's closely in places.
        let mut series = vec![("verisph probe `P1`".to_string(), sph1)];
        let mut experiment = Vec::new();
        for (name, pts) in peers {
            if name == "experiment" {
                experiment = pts;
            } else if name != "marrone-h80" {
                series.push((name, crate::probes::resample(&pts, 0.01)));
            }
        }
        series.push(("experiment (Buchner 2002)".to_string(), experiment));
        let points = Vec::new();
        panels.push(crate::plot::Panel {
            title: "Buchner 2002: sensor P1 (0.160 m), against peer SPH codes",
            x_label: "t √(g/H)",
            y_label: "p / (ρ0 g H)",
            series,
            points,
        });
    }
    crate::plot::panels(&plot, &panels)?;
    Ok(BuchnerReport {
        sph,
        experiment,
        p1,
        wall_peak,
        plot,
        n_fluid: s.n_fluid,
        steps: s.steps,
    })
}

/// The four figures of a wall-pressure series in T = t√(g/H) and p/(ρ0gH): the impact (first
/// p > 0.2), the plateau mean over `window`, and the secondary peak (largest p over
/// `peak_window`) with its time.
pub fn p1_figures(points: &[(f64, f64)], window: [f64; 2], peak_window: [f64; 2]) -> [f64; 4] {
    let rows: Vec<crate::probes::ProbeSample> = points
        .iter()
        .map(|&(t, p)| crate::probes::ProbeSample {
            t,
            pressure: p,
            ..Default::default()
        })
        .collect();
    let f = crate::probes::wall_figures(&rows, 1.0, 1.0, window, 0.2);
    let (peak, at) = crate::probes::peak_in(points, peak_window).unwrap_or((f64::NAN, f64::NAN));
    [f.impact, f.plateau, peak, at]
}

/// The impact time a peer's three resolutions H/dx = n0 < n1 < n2 predict at H/dx = n, from
/// T(n) = T∞ + c n^(−p) fitted through the three (p by bisection on the ratio of successive
/// differences); `None` when the differences do not shrink monotonically.
pub fn extrapolate_impact(n: f64, pts: [(f64, f64); 3]) -> Option<(f64, f64)> {
    let [(n0, t0), (n1, t1), (n2, t2)] = pts;
    let r = (t0 - t1) / (t1 - t2);
    if !(r.is_finite() && r > 0.0) {
        return None;
    }
    let ratio = |p: f64| (n0.powf(-p) - n1.powf(-p)) / (n1.powf(-p) - n2.powf(-p));
    let (mut lo, mut hi) = (0.05, 6.0);
    if (ratio(lo) - r) * (ratio(hi) - r) > 0.0 {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if (ratio(lo) - r) * (ratio(mid) - r) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let p = 0.5 * (lo + hi);
    let c = (t0 - t1) / (n0.powf(-p) - n1.powf(-p));
    Some((t1 + c * (n.powf(-p) - n1.powf(-p)), p))
}

/// The figures of [`p1_figures`], by name (the validation cases' `figure`).
pub const P1_FIGURES: [&str; 4] = ["impact", "plateau", "peak", "peak-time"];

/// The band of one figure at Buchner's sensor P1: [min, max] over the experiment and the named
/// peers of [`crate::reference::buchner_sensor_p1`] (each resampled every 0.01 in T), and for
/// the impact at H/dx = `n` < 40 the later impact Marrone et al.'s three resolutions extrapolate
/// to at `n` ([`extrapolate_impact`]).
pub struct Band {
    pub lo: f64,
    pub hi: f64,
    /// "name value" of each member, for the report.
    pub listed: Vec<String>,
    /// The extrapolation's sentence, or empty.
    pub allowance: String,
}

pub fn p1_band(
    figure: usize,
    peers: &[&str],
    n: f64,
    window: [f64; 2],
    peak_window: [f64; 2],
) -> Result<Band> {
    let all = crate::reference::buchner_sensor_p1()?;
    for w in peers {
        if !all.iter().any(|(name, _)| name == w) {
            return Err(Error::CaseField {
                key: "peers",
                value: w.to_string(),
                expected: "names of reference::buchner_sensor_p1 (marrone-h40, marrone-h80, marrone-h320, trixiparticles-h40, decourcy-h400)",
            });
        }
    }
    let mut band = Band {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
        listed: Vec::new(),
        allowance: String::new(),
    };
    let mut impacts = std::collections::HashMap::new();
    for (name, pts) in &all {
        let f = p1_figures(&crate::probes::resample(pts, 0.01), window, peak_window);
        impacts.insert(name.as_str(), f[0]);
        if name == "experiment" || peers.contains(&name.as_str()) {
            band.lo = band.lo.min(f[figure]);
            band.hi = band.hi.max(f[figure]);
            band.listed.push(format!("{name} {:.3}", f[figure]));
        }
    }
    if figure == 0 && n < 40.0 {
        let pts = [
            (40.0, impacts["marrone-h40"]),
            (80.0, impacts["marrone-h80"]),
            (320.0, impacts["marrone-h320"]),
        ];
        if let Some((t, p)) = extrapolate_impact(n, pts) {
            band.hi = band.hi.max(t);
            band.allowance = format!(
                "; Marrone et al.'s impact T(H/dx) = T∞ + c (H/dx)^−{p:.2} through H/40, H/80, H/320 gives {t:.3} at H/{n:.0}"
            );
        }
    }
    Ok(band)
}

/// The peers whose figures make each band of the validation cases (verification/validation.toml):
/// the impact leaves out De Courcy et al. (their pressure at P1 rises gradually after the front).
pub fn p1_peers(figure: usize) -> &'static [&'static str] {
    const ALL: &[&str] = &[
        "marrone-h40",
        "marrone-h80",
        "marrone-h320",
        "trixiparticles-h40",
        "decourcy-h400",
    ];
    if figure == 0 {
        &ALL[..4]
    } else {
        ALL
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fit through three resolutions recovers a known convergence law exactly: T(n) =
    /// 2.5 + 4 n^(−0.8) gives p = 0.8 and T(20) = 2.5 + 4·20^(−0.8); differences that do not
    /// shrink give no extrapolation.
    #[test]
    fn the_impact_extrapolation_recovers_a_power_law() {
        let law = |n: f64| 2.5 + 4.0 * n.powf(-0.8);
        let pts = [(40.0, law(40.0)), (80.0, law(80.0)), (320.0, law(320.0))];
        let (t, p) = extrapolate_impact(20.0, pts).unwrap();
        println!("p = {p:.12}, T(20) = {t:.12} (exact {:.12})", law(20.0));
        assert!((p - 0.8).abs() < 1e-9, "{p}");
        assert!((t - law(20.0)).abs() < 1e-9, "{t}");
        assert!(extrapolate_impact(20.0, [(40.0, 2.6), (80.0, 2.7), (320.0, 2.5)]).is_none());
        // Differences shrinking faster than any order in [0.05, 6] can fit (ratio 1000, the
        // bracket's ratios reach about 63): no extrapolation rather than a bisection to an end.
        assert!(extrapolate_impact(20.0, [(40.0, 3.0), (80.0, 2.0), (320.0, 1.999)]).is_none());
    }

    /// The band of each figure holds the experiment's figure and every listed peer's; only the
    /// impact at a run coarser than H/40 is extended, to Marrone et al.'s extrapolated impact,
    /// which lies after their H/40 impact (SPH fronts arrive later at coarser resolution).
    #[test]
    fn bands_span_the_experiment_and_the_peers() {
        let (w, pw) = ([3.0, 5.5], [5.5, 7.0]);
        let at40 = p1_band(0, p1_peers(0), 40.0, w, pw).unwrap();
        let at20 = p1_band(0, p1_peers(0), 20.0, w, pw).unwrap();
        println!(
            "impact band at H/40 [{}, {}], at H/20 [{}, {}]",
            at40.lo, at40.hi, at20.lo, at20.hi
        );
        assert!(at40.allowance.is_empty() && !at20.allowance.is_empty());
        assert_eq!(at20.lo, at40.lo);
        assert!(at20.hi > at40.hi + 0.01, "{} vs {}", at20.hi, at40.hi);
        for k in 0..4 {
            let b = p1_band(k, p1_peers(k), 60.0, w, pw).unwrap();
            assert_eq!(b.listed.len(), 1 + p1_peers(k).len());
            assert!(b.lo < b.hi, "{k}: {} {}", b.lo, b.hi);
        }
        assert!(p1_band(1, &["no-such-peer"], 20.0, w, pw).is_err());
    }
}
