//! `verisph paper --quick` end to end (issue 14): every figure is written as a PNG that decodes
//! to a non-blank picture, an SVG and the CSV of its data, and the data behind the plots is the
//! toolkit's own: the kernel curves integrate to one, Fig. 34's particles are the scene
//! builder's, Fig. 43's neighbours are exactly those within κh, Fig. 20 shows the gaps that
//! Fig. 21 fills, and the series start at the solver's initial diagnostics.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use verisph::paper;

/// (panel, series) → points (x, y, value).
type Data = BTreeMap<(usize, String), Vec<[f64; 3]>>;

fn read_csv(path: &Path) -> Data {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = Data::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 5, "{}: {line}", path.display());
        let num = |s: &str| {
            if s.is_empty() {
                f64::NAN
            } else {
                s.parse::<f64>().unwrap()
            }
        };
        out.entry((f[0].parse().unwrap(), f[1].to_string()))
            .or_default()
            .push([num(f[2]), num(f[3]), num(f[4])]);
    }
    out
}

fn series<'a>(d: &'a Data, panel: usize, name: &str) -> &'a [[f64; 3]] {
    d.get(&(panel, name.to_string()))
        .unwrap_or_else(|| panic!("no series ({panel}, {name}) in {:?}", d.keys()))
}

fn quick_out() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("verisph-paper-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    dir
}

#[test]
fn quick_paper_writes_every_figure_from_the_toolkits_own_data() {
    let dir = quick_out();
    let start = std::time::Instant::now();
    let made = paper::make(&[], true, &dir, |m| println!("{m}")).unwrap();
    println!(
        "{} figures in {:.1} s",
        made.len(),
        start.elapsed().as_secs_f64()
    );
    let wanted: Vec<u32> = paper::figures()
        .unwrap()
        .iter()
        .flat_map(|(_, s)| s.figs.clone())
        .collect();
    assert_eq!(made.iter().map(|m| m.fig).collect::<Vec<_>>(), wanted);
    // Every number of the list is made.
    for f in [
        5, 6, 7, 8, 9, 10, 11, 12, 20, 21, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43,
    ]
    .into_iter()
    .chain(22..=33)
    {
        assert!(wanted.contains(&f), "Fig. {f} has no definition");
    }
    for m in &made {
        let png = m.stem.with_extension("png");
        let img = image::open(&png)
            .unwrap_or_else(|e| panic!("{}: {e}", png.display()))
            .to_rgb8();
        let mut colours = std::collections::HashSet::new();
        for p in img.pixels().step_by(7) {
            colours.insert(p.0);
        }
        assert!(
            img.width() >= 600 && img.height() >= 500 && colours.len() > 20,
            "{}: {}×{} with {} colours",
            png.display(),
            img.width(),
            img.height(),
            colours.len()
        );
        let svg = std::fs::read_to_string(m.stem.with_extension("svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        let d = read_csv(&m.stem.with_extension("csv"));
        assert!(!d.is_empty(), "{}: no data", m.stem.display());
    }

    // Figs. 8–10: σ_d w(q) integrates to one over the plane in 2D (trapezoid over 440 steps of
    // the plotted curve, error O(Δq²) ≈ 1e-5; the Gaussian misses e⁻⁹ = 1.2e-4 beyond 3h).
    for (fig, tol) in [(8, 1e-3), (9, 1e-3), (10, 1e-3)] {
        let d = read_csv(&dir.join(format!("fig{fig:02}.csv")));
        let w = series(&d, 0, "2D");
        let integral: f64 = w
            .windows(2)
            .map(|p| {
                let f = |q: [f64; 3]| 2.0 * std::f64::consts::PI * q[0] * q[1];
                0.5 * (f(p[0]) + f(p[1])) * (p[1][0] - p[0][0])
            })
            .sum();
        println!("Fig. {fig}: ∫W dA from the plotted 2D curve = {integral:.6}");
        assert!((integral - 1.0).abs() < tol, "Fig. {fig}: {integral}");
        // The derivative panel is the derivative of the shape panel (central differences).
        let dw = series(&d, 1, "2D");
        let mut worst: f64 = 0.0;
        for k in 1..w.len() - 1 {
            // Skip the knots and cut-offs (q = 1, 2, 3), where a difference straddles a kink or the
            // Gaussian's jump; elsewhere the error is Δq²|W‴|/6 ≈ 1e-5.
            if [1.0, 2.0, 3.0].iter().any(|c| (w[k][0] - c).abs() < 0.02) {
                continue;
            }
            let fd = (w[k + 1][1] - w[k - 1][1]) / (w[k + 1][0] - w[k - 1][0]);
            worst = worst.max((fd - dw[k][1]).abs());
        }
        println!("Fig. {fig}: max |central difference of W − plotted dW| = {worst:.2e}");
        assert!(worst < 1e-3, "Fig. {fig}: {worst}");
    }

    // Fig. 20 shows gaps (uniform x), Fig. 21 fills them (arc length): chords over Δ.
    let gap = |fig: u32| -> (f64, f64) {
        let d = read_csv(&dir.join(format!("fig{fig}.csv")));
        let g = series(&d, 1, "chord / Δ");
        g.iter()
            .fold((f64::INFINITY, 0.0), |(a, b), q| (a.min(q[1]), b.max(q[1])))
    };
    let (lo20, hi20) = gap(20);
    let (lo21, hi21) = gap(21);
    println!("chord/Δ: uniform x {lo20:.3}..{hi20:.3}, arc length {lo21:.4}..{hi21:.4}");
    assert!(hi20 > 5.0, "uniform-x sampling must leave gaps: {hi20}");
    // Arc-length steps are total/n, within Δ/(2·total) of Δ, and a chord is shorter than its
    // arc by at most κ²s³/24 (κ ≤ 60/m at the rim for Δ = 0.05 m): both under 2 %.
    assert!(lo21 > 0.98 && hi21 < 1.02, "{lo21}..{hi21}");

    // Fig. 34: the particles plotted are those the scene builder places (quick resolution).
    let runs: toml::Table = toml::from_str(paper::RUNS_FILE.1).unwrap();
    let quick: paper::QuickSpec = runs["quick"].clone().try_into().unwrap();
    let n4: paper::RunSpec = runs["run"].as_array().unwrap()[0]
        .clone()
        .try_into()
        .unwrap();
    assert_eq!(n4.id, "n4");
    let sim = verisph::sim::Simulation::new(paper::run_scene(&n4, &quick, true).unwrap()).unwrap();
    let d = read_csv(&dir.join("fig34.csv"));
    let name = format!("{} fluid particles", sim.parts.n_fluid);
    let plotted = series(&d, 0, &name);
    assert_eq!(plotted.len(), sim.parts.n_fluid);
    for (q, x) in plotted.iter().zip(&sim.parts.position) {
        assert!((q[0] - x[0]).abs() < 1e-12 && (q[1] - x[1]).abs() < 1e-12);
    }
    // The series start at the solver's initial diagnostics (Fig. 35, n = 36).
    let n36: paper::RunSpec = runs["run"].as_array().unwrap()[1]
        .clone()
        .try_into()
        .unwrap();
    let sim = verisph::sim::Simulation::new(paper::run_scene(&n36, &quick, true).unwrap()).unwrap();
    let row = sim.diagnostics(0.0).unwrap();
    let d = read_csv(&dir.join("fig35.csv"));
    let e = series(&d, 0, "E total");
    println!(
        "Fig. 35: E(0) plotted {:.6e}, solver {:.6e}",
        e[0][1], row.total_energy
    );
    assert_eq!(e[0][0], 0.0);
    assert!((e[0][1] - row.total_energy).abs() <= 1e-9 * row.total_energy.abs());
    assert!(e.last().unwrap()[0] > 0.1, "the run reached the quick end");

    // Fig. 43: the neighbours the grid returns are exactly the particles within κh of i.
    let d = read_csv(&dir.join("fig43.csv"));
    let i = series(&d, 0, "particle i")[0];
    let r = 2.0 * 1.3;
    let dist = |q: &[f64; 3]| (q[0] - i[0]).hypot(q[1] - i[1]);
    let nb = series(&d, 0, "neighbours (within κh)");
    assert!(nb.iter().all(|q| dist(q) < r) && nb.len() > 10);
    for other in ["searched but farther than κh", "other particles"] {
        assert!(series(&d, 0, other).iter().all(|q| dist(q) >= r), "{other}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unknown_figure_is_refused_with_the_list() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_verisph"))
        .args(["paper", "--quick", "--fig", "99", "--out"])
        .arg(quick_out().join("none"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err.contains("--fig 99: no such figure; the figures made are 5, 6, 7, 8,"),
        "{err}"
    );
}

/// paper/errata.md is what the cases measure now: regenerated and compared (run `verisph
/// errata` after a change that moves a figure; a case that stops refuting its printed
/// equation fails here too).
#[test]
fn the_committed_errata_are_what_the_cases_measure() {
    let (text, passed) =
        paper::errata::markdown(|r| println!("{} {}", r.name, r.measured)).unwrap();
    assert!(
        passed,
        "a case that refutes a printed equation fails:\n{text}"
    );
    let committed = include_str!("../paper/errata.md");
    assert!(
        committed == text,
        "paper/errata.md is stale: run `verisph errata` (first differing line: {:?})",
        committed.lines().zip(text.lines()).find(|(a, b)| a != b)
    );
    // Every equation the issue lists has an entry.
    for eq in [
        "(4.36)",
        "(4.42)",
        "(2.41)/(2.42)",
        "(2.44)",
        "(2.38)",
        "(D.2)/(D.5)",
        "(5.1–5.2)",
        "(5.3)",
        "(5.4)",
        "(5.12)/(5.13)",
        "(C.1)",
        "quintic σ₃",
    ] {
        assert!(text.contains(&format!("| {eq} |")), "no erratum {eq}");
    }
}

/// paper/README.md is the index the figure definitions give (`verisph paper --index`), and it
/// lists every figure file.
#[test]
fn the_committed_index_is_generated_from_the_definitions() {
    let text = paper::index_markdown().unwrap();
    assert!(
        include_str!("../paper/README.md") == text,
        "paper/README.md is stale: run `verisph paper --index`"
    );
    for (file, _) in paper::FIGURE_FILES {
        assert!(text.contains(&format!("(figures/{file})")), "{file}");
    }
}
