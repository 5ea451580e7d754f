//! `verisph paper`: the dissertation's figures, regenerated from their definitions under
//! `paper/figures/` (one small TOML file per figure or group of figures) and the runs they share
//! (`paper/runs.toml`). Every figure is written as PNG, SVG and the CSV of the data plotted, so
//! a test (and a reader) can check the numbers behind a picture. The quantities are computed by
//! the toolkit's own functions: the kernels' shapes, the catenary's sampling, the neighbour grid,
//! the scene builder and the solver's step and diagnostics — never a copy.

pub mod draw;
pub mod errata;
pub mod report;

use crate::error::{Error, Result};
use crate::geometry::catenary::{gaps, Catenary, Sampling};
use crate::kernel::{KernelName, RadialKernel};
use crate::particles::Kind;
use crate::scene::{Scene, Source};
use crate::sim::Simulation;
use draw::{Coloured, Figure, Heat, Panel, Series};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The figure definitions, embedded so that `verisph paper` works from any folder.
pub const FIGURE_FILES: &[(&str, &str)] = &[
    ("fig05.toml", include_str!("../../paper/figures/fig05.toml")),
    ("fig06.toml", include_str!("../../paper/figures/fig06.toml")),
    ("fig07.toml", include_str!("../../paper/figures/fig07.toml")),
    ("fig08.toml", include_str!("../../paper/figures/fig08.toml")),
    ("fig09.toml", include_str!("../../paper/figures/fig09.toml")),
    ("fig10.toml", include_str!("../../paper/figures/fig10.toml")),
    ("fig11.toml", include_str!("../../paper/figures/fig11.toml")),
    ("fig12.toml", include_str!("../../paper/figures/fig12.toml")),
    ("fig20.toml", include_str!("../../paper/figures/fig20.toml")),
    ("fig21.toml", include_str!("../../paper/figures/fig21.toml")),
    (
        "fig22-29.toml",
        include_str!("../../paper/figures/fig22-29.toml"),
    ),
    (
        "fig30-32.toml",
        include_str!("../../paper/figures/fig30-32.toml"),
    ),
    ("fig33.toml", include_str!("../../paper/figures/fig33.toml")),
    ("fig34.toml", include_str!("../../paper/figures/fig34.toml")),
    ("fig35.toml", include_str!("../../paper/figures/fig35.toml")),
    ("fig36.toml", include_str!("../../paper/figures/fig36.toml")),
    ("fig37.toml", include_str!("../../paper/figures/fig37.toml")),
    ("fig38.toml", include_str!("../../paper/figures/fig38.toml")),
    ("fig39.toml", include_str!("../../paper/figures/fig39.toml")),
    ("fig40.toml", include_str!("../../paper/figures/fig40.toml")),
    ("fig41.toml", include_str!("../../paper/figures/fig41.toml")),
    ("fig42.toml", include_str!("../../paper/figures/fig42.toml")),
    ("fig43.toml", include_str!("../../paper/figures/fig43.toml")),
];

/// The runs the figures share.
pub const RUNS_FILE: (&str, &str) = ("runs.toml", include_str!("../../paper/runs.toml"));

/// Scene files that exist only for the paper (the Lennard-Jones box beside the n = 36 well).
pub const PAPER_SCENES: &[(&str, &str)] = &[(
    "lj-box.toml",
    include_str!("../../paper/scenes/lj-box.toml"),
)];

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    /// The dissertation's figure numbers this file makes (one output per number).
    pub figs: Vec<u32>,
    pub title: String,
    /// What was chosen where the dissertation is silent, and how it compares with the print.
    pub note: String,
    pub plot: Plot,
}

/// What a figure shows.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Plot {
    /// W and its derivatives (up to `derivatives`) against q = r/h, h = 1, per dimension.
    Kernel {
        kernel: KernelName,
        dims: Vec<usize>,
        derivatives: usize,
    },
    /// The 2D kernel W(x, y) with h = 1 as a heat map.
    KernelMap { kernel: KernelName, nodes: usize },
    /// A particle lattice with a kernel support inside the domain or cut by its wall; with
    /// `approximation`, the particles inside the support are marked (the sum of (4.20)).
    Support {
        truncated: bool,
        approximation: bool,
        kernel: KernelName,
        h_dx: f64,
    },
    /// The cell grid of the neighbour search around one particle (cells of size κh).
    NeighbourGrid {
        kernel: KernelName,
        h_dx: f64,
        seed: u64,
    },
    /// Wall points of the catenary sampled one way, with the gaps they leave.
    CatenarySampling {
        n: u32,
        spacing: f64,
        sampling: Sampling,
    },
    /// The functional region and a run's initial particles.
    Filling { run: String },
    /// Particles of runs (one panel per run) at one time per figure number.
    Snapshots {
        runs: Vec<String>,
        times: Vec<f64>,
        colour: Colour,
    },
    /// Time series of runs: each panel lists quantities; every run gives one curve per quantity.
    Series {
        runs: Vec<String>,
        panels: Vec<Vec<Quantity>>,
        /// An optional snapshot panel first (the pressure distribution of Fig. 36) at this time.
        #[serde(default)]
        snapshot: Option<f64>,
    },
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub enum Colour {
    Pressure,
    Speed,
}

/// A quantity plotted against time, from the solver's diagnostics or the particles.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum Quantity {
    TotalEnergy,
    KineticEnergy,
    PotentialEnergy,
    WallEnergy,
    InternalEnergy,
    PressureMean,
    PressureMax,
    SpeedMax,
    SpeedRms,
    CentroidX,
    CentroidY,
    FrontX,
    HeightMax,
}

impl Quantity {
    const ALL: [Quantity; 13] = [
        Quantity::TotalEnergy,
        Quantity::KineticEnergy,
        Quantity::PotentialEnergy,
        Quantity::WallEnergy,
        Quantity::InternalEnergy,
        Quantity::PressureMean,
        Quantity::PressureMax,
        Quantity::SpeedMax,
        Quantity::SpeedRms,
        Quantity::CentroidX,
        Quantity::CentroidY,
        Quantity::FrontX,
        Quantity::HeightMax,
    ];
    /// Name and unit (per metre of depth in 2D for energies).
    pub fn label(self) -> (&'static str, &'static str) {
        match self {
            Quantity::TotalEnergy => ("E total", "J/m"),
            Quantity::KineticEnergy => ("E kinetic", "J/m"),
            Quantity::PotentialEnergy => ("E potential", "J/m"),
            Quantity::WallEnergy => ("E wall (Lennard-Jones)", "J/m"),
            Quantity::InternalEnergy => ("E internal", "J/m"),
            Quantity::PressureMean => ("mean P", "Pa"),
            Quantity::PressureMax => ("max P", "Pa"),
            Quantity::SpeedMax => ("max |v|", "m/s"),
            Quantity::SpeedRms => ("rms |v|", "m/s"),
            Quantity::CentroidX => ("centroid x", "m"),
            Quantity::CentroidY => ("centroid y", "m"),
            Quantity::FrontX => ("front x", "m"),
            Quantity::HeightMax => ("highest fluid y", "m"),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunsFile {
    quick: QuickSpec,
    run: Vec<RunSpec>,
}

/// How `--quick` shrinks every run: coarser particles, an earlier end (snapshot times scale
/// with the end), samples further apart.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickSpec {
    pub set: Vec<String>,
    pub until: f64,
    pub sample_every: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    pub id: String,
    pub label: String,
    /// A built-in scene or a file of `paper/scenes/`.
    pub scene: String,
    #[serde(default)]
    pub set: Vec<String>,
    pub until: f64,
    pub sample_every: f64,
}

/// The figure files, parsed (an error names the file and the reason).
pub fn figures() -> Result<Vec<(String, FigureSpec)>> {
    let mut out = Vec::new();
    for (file, text) in FIGURE_FILES {
        let spec: FigureSpec = toml::from_str(text).map_err(|e| Error::Parse {
            file: format!("paper/figures/{file}"),
            message: e.to_string(),
        })?;
        if let Plot::Snapshots { times, .. } = &spec.plot {
            if times.len() != spec.figs.len() {
                return Err(Error::Parse {
                    file: format!("paper/figures/{file}"),
                    message: format!(
                        "plot.times has {} entries for {} figure numbers (one time per figure)",
                        times.len(),
                        spec.figs.len()
                    ),
                });
            }
        }
        out.push((file.to_string(), spec));
    }
    Ok(out)
}

fn runs_file() -> Result<RunsFile> {
    toml::from_str(RUNS_FILE.1).map_err(|e| Error::Parse {
        file: format!("paper/{}", RUNS_FILE.0),
        message: e.to_string(),
    })
}

/// One output of `verisph paper`.
#[derive(Clone, Debug)]
pub struct Made {
    pub fig: u32,
    pub stem: PathBuf,
    pub title: String,
}

/// Make the figures whose numbers are in `only` (all when empty) into `out`.
pub fn make(
    only: &[u32],
    quick: bool,
    out: &Path,
    mut progress: impl FnMut(&str),
) -> Result<Vec<Made>> {
    let specs = figures()?;
    let known: Vec<u32> = specs.iter().flat_map(|(_, s)| s.figs.clone()).collect();
    for f in only {
        if !known.contains(f) {
            let mut k = known.clone();
            k.sort_unstable();
            return Err(Error::Setting {
                field: format!("--fig {f}"),
                reason: format!(
                    "no such figure; the figures made are {}",
                    k.iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    let wanted = |s: &FigureSpec| only.is_empty() || s.figs.iter().any(|f| only.contains(f));
    std::fs::create_dir_all(out).map_err(|e| Error::Io {
        path: out.display().to_string(),
        source: e,
    })?;
    let runs = runs_file()?;
    // What each run must record: the snapshot times the chosen figures ask of it.
    let mut needs: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (file, s) in specs.iter().filter(|(_, s)| wanted(s)) {
        let (ids, times): (Vec<String>, Vec<f64>) = match &s.plot {
            Plot::Filling { run } => (vec![run.clone()], vec![]),
            Plot::Snapshots { runs, times, .. } => (runs.clone(), times.clone()),
            Plot::Series { runs, snapshot, .. } => {
                (runs.clone(), snapshot.iter().copied().collect())
            }
            _ => continue,
        };
        for id in ids {
            if !runs.run.iter().any(|r| r.id == id) {
                return Err(Error::Parse {
                    file: format!("paper/figures/{file}"),
                    message: format!("run \"{id}\" is not defined in paper/runs.toml"),
                });
            }
            needs.entry(id).or_default().extend(times.iter().copied());
        }
    }
    let mut recorded: BTreeMap<String, Record> = BTreeMap::new();
    for (id, times) in &needs {
        let spec = runs
            .run
            .iter()
            .find(|r| &r.id == id)
            .ok_or(Error::Internal("a run id checked above is missing"))?;
        progress(&format!("run {id}: {}", spec.label));
        recorded.insert(id.clone(), record(spec, &runs.quick, quick, times)?);
    }
    let mut made = Vec::new();
    for (_, s) in specs.iter().filter(|(_, s)| wanted(s)) {
        for (k, &fig) in s.figs.iter().enumerate() {
            if !only.is_empty() && !only.contains(&fig) {
                continue;
            }
            let figure = build(s, k, &recorded)?;
            let stem = out.join(format!("fig{fig:02}"));
            draw::write(&stem, &figure)?;
            progress(&format!(
                "Fig. {fig}: {}",
                stem.with_extension("png").display()
            ));
            made.push(Made {
                fig,
                stem,
                title: figure.title.clone(),
            });
        }
    }
    Ok(made)
}

/// What one run left for the figures: samples of every quantity and frames at asked times.
#[derive(Clone, Debug)]
pub struct Record {
    pub label: String,
    pub scene: String,
    /// (t, one value per `Quantity::ALL`).
    pub samples: Vec<(f64, Vec<f64>)>,
    /// Frames (t, fluid (x, y, p, |v|), wall points).
    pub frames: Vec<Frame>,
    pub curve: Option<Catenary>,
    /// The tank's box (the faces of the walls when there is no catenary).
    pub tank: ([f64; 2], [f64; 2]),
    /// The initial fluid and wall particles.
    pub initial: Frame,
    /// The time factor of `--quick` (asked times are multiplied by it).
    pub time_scale: f64,
}

#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub t: f64,
    pub fluid: Vec<[f64; 4]>,
    pub wall: Vec<[f64; 2]>,
}

/// The scene of a run (a built-in or a paper scene), with the run's and `--quick`'s overrides.
pub fn run_scene(spec: &RunSpec, quick: &QuickSpec, is_quick: bool) -> Result<Scene> {
    let mut sets = spec.set.clone();
    if is_quick {
        sets.extend(quick.set.iter().cloned());
    }
    if let Some((f, t)) = PAPER_SCENES.iter().find(|(f, _)| *f == spec.scene) {
        let source = Source {
            file: format!("paper/scenes/{f}"),
            text: t.to_string(),
        };
        Scene::parse(&source, &sets)
    } else {
        Scene::load(&spec.scene, &sets).map(|(s, _)| s)
    }
}

fn frame(sim: &Simulation) -> Frame {
    let p = &sim.parts;
    let mut f = Frame {
        t: sim.t,
        ..Default::default()
    };
    for i in 0..p.len() {
        let x = p.position[i];
        match p.kind[i] {
            Kind::Fluid => {
                let v = p.velocity[i];
                f.fluid.push([x[0], x[1], p.pressure[i], v[0].hypot(v[1])]);
            }
            Kind::Wall => f.wall.push(x),
        }
    }
    f
}

fn sample(sim: &Simulation, dt: f64) -> Result<(f64, Vec<f64>)> {
    let row = sim.checked_diagnostics(dt)?;
    let p = &sim.parts;
    let (mut psum, mut v2, mut top, mut n) = (0.0, 0.0, f64::NEG_INFINITY, 0usize);
    for i in 0..p.len() {
        if p.kind[i] == Kind::Fluid {
            psum += p.pressure[i];
            let v = p.velocity[i];
            v2 += v[0] * v[0] + v[1] * v[1];
            top = top.max(p.position[i][1]);
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    let values = Quantity::ALL
        .iter()
        .map(|q| match q {
            Quantity::TotalEnergy => row.total_energy,
            Quantity::KineticEnergy => row.kinetic_energy,
            Quantity::PotentialEnergy => row.potential_energy,
            Quantity::WallEnergy => row.wall_energy,
            Quantity::InternalEnergy => row.internal_energy,
            Quantity::PressureMean => psum / n,
            Quantity::PressureMax => row.pressure_max,
            Quantity::SpeedMax => row.speed_max,
            Quantity::SpeedRms => (v2 / n).sqrt(),
            Quantity::CentroidX => row.centroid_x,
            Quantity::CentroidY => row.centroid_y,
            Quantity::FrontX => row.front_x,
            Quantity::HeightMax => top,
        })
        .collect();
    Ok((sim.t, values))
}

/// Run a scene to its end, sampling every `sample_every` and keeping frames at `times`
/// (scaled by `--quick`'s end over the run's).
pub fn record(spec: &RunSpec, quick: &QuickSpec, is_quick: bool, times: &[f64]) -> Result<Record> {
    let scene = run_scene(spec, quick, is_quick)?;
    let (until, every) = if is_quick {
        (quick.until.min(spec.until), quick.sample_every)
    } else {
        (spec.until, spec.sample_every)
    };
    let time_scale = until / spec.until;
    let name = scene.name.clone();
    let mut sim = Simulation::new(scene)?;
    let curve = sim.catenary;
    let tank = sim.tank;
    let initial = frame(&sim);
    let mut snaps: Vec<f64> = times.iter().map(|t| (t * time_scale).min(until)).collect();
    snaps.sort_by(f64::total_cmp);
    snaps.dedup();
    let nsamples = (until / every).round().max(1.0) as usize;
    let mut targets: Vec<f64> = (1..=nsamples)
        .map(|k| until * k as f64 / nsamples as f64)
        .chain(snaps.iter().copied().filter(|&t| t > 0.0))
        .collect();
    targets.sort_by(f64::total_cmp);
    targets.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut samples = vec![sample(&sim, 0.0)?];
    let mut frames = Vec::new();
    if snaps.first() == Some(&0.0) {
        frames.push(initial.clone());
    }
    for target in targets {
        let mut dt = 0.0;
        while sim.t < target * (1.0 - 1e-12) {
            dt = sim.step(target - sim.t)?.0;
        }
        samples.push(sample(&sim, dt)?);
        if snaps.iter().any(|&s| (s - target).abs() < 1e-12) {
            frames.push(frame(&sim));
        }
    }
    Ok(Record {
        label: spec.label.clone(),
        scene: name,
        samples,
        frames,
        curve,
        tank,
        initial,
        time_scale,
    })
}

fn kernel_curve(kernel: KernelName, dim: usize, order: usize, n: usize) -> Vec<[f64; 2]> {
    crate::with_kernel!(kernel, k => shape_curve(k, dim, order, n))
}

/// σ_d w(q), σ_d w′(q) or σ_d w″(q) on [0, κ·1.1] (h = 1): the kernel's own functions.
fn shape_curve<K: RadialKernel>(k: K, dim: usize, order: usize, n: usize) -> Vec<[f64; 2]> {
    let top = K::SUPPORT * 1.1;
    (0..=n)
        .map(|i| {
            let q = top * i as f64 / n as f64;
            let s = k.sigma(dim);
            let v = match order {
                0 => k.w(dim, q),
                1 => k.dw(dim, q),
                _ => k.d2w(dim, q),
            };
            [q, s * v]
        })
        .collect()
}

fn percentile_range(v: &mut Vec<f64>) -> (f64, f64) {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = (at(0.01), at(0.99));
    if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

fn curve_points(c: &Catenary, n: usize) -> Vec<[f64; 2]> {
    let xw = c.half_width();
    (0..=n)
        .map(|k| {
            let x = -xw + 2.0 * xw * k as f64 / n as f64;
            [x, c.f(x)]
        })
        .collect()
}

fn snapshot_panel(rec: &Record, f: &Frame, colour: Colour, range: (f64, f64)) -> Panel {
    let (label, idx) = match colour {
        Colour::Pressure => ("P [Pa]", 2),
        Colour::Speed => ("|v| [m/s]", 3),
    };
    let mut series = Vec::new();
    if !f.wall.is_empty() {
        series.push(Series::markers("wall particles", f.wall.clone(), 1).colored((90, 90, 90)));
    }
    let top = rec
        .initial
        .fluid
        .iter()
        .map(|q| q[1])
        .fold(rec.curve.map_or(0.0, |c| c.height), f64::max)
        + 0.15;
    let (xr, yr) = if let Some(c) = &rec.curve {
        series.push(Series::line("catenary wall", curve_points(c, 400)).colored((0, 0, 0)));
        let xw = c.half_width();
        ((-xw - 0.05, xw + 0.05), (-0.05, top))
    } else {
        let (lo, hi) = rec.tank;
        let top = top.min(hi[1]);
        series.push(
            Series::line(
                "walls",
                vec![[lo[0], top], [lo[0], lo[1]], [hi[0], lo[1]], [hi[0], top]],
            )
            .colored((0, 0, 0)),
        );
        ((lo[0] - 0.05, hi[0] + 0.05), (lo[1] - 0.05, top))
    };
    Panel {
        title: format!("{}, t = {:.3} s", rec.label, f.t),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        series,
        coloured: Some(Coloured {
            name: "fluid".into(),
            points: f.fluid.iter().map(|q| [q[0], q[1], q[idx]]).collect(),
            label: label.into(),
            range,
            radius: 2,
        }),
        x_range: Some(xr),
        y_range: Some(yr),
        equal: true,
        ..Default::default()
    }
}

fn find<'a>(recorded: &'a BTreeMap<String, Record>, id: &str) -> Result<&'a Record> {
    recorded.get(id).ok_or(Error::Internal(
        "a figure asked for a run that was not recorded",
    ))
}

fn frame_at(rec: &Record, t: f64) -> Result<&Frame> {
    let t = t * rec.time_scale;
    rec.frames
        .iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
        .ok_or(Error::Internal("a snapshot time was not recorded"))
}

/// The figure for the `k`-th number of a spec.
pub fn build(s: &FigureSpec, k: usize, recorded: &BTreeMap<String, Record>) -> Result<Figure> {
    let fig = s.figs[k];
    let title = format!("Fig. {fig}: {}", s.title);
    let panels = match &s.plot {
        Plot::Kernel {
            kernel,
            dims,
            derivatives,
        } => {
            let names = ["W", "dW/dq", "d²W/dq²"];
            (0..=*derivatives)
                .map(|order| Panel {
                    title: format!("{} {}", kernel.as_str(), names[order.min(2)]),
                    x_label: "q = r/h".into(),
                    y_label: format!("{} · h^d", names[order.min(2)]),
                    series: dims
                        .iter()
                        .map(|&d| {
                            Series::line(format!("{d}D"), kernel_curve(*kernel, d, order, 400))
                        })
                        .collect(),
                    vlines: if *derivatives >= 2 {
                        vec![(format!("κh = {}h", kernel.support()), kernel.support())]
                    } else {
                        vec![]
                    },
                    ..Default::default()
                })
                .collect()
        }
        Plot::KernelMap { kernel, nodes } => {
            let kappa = kernel.support();
            let n = (*nodes).max(3);
            let mut values = Vec::with_capacity(n * n);
            crate::with_kernel!(*kernel, kk => {
                for j in 0..n {
                    for i in 0..n {
                        let x = -kappa + 2.0 * kappa * i as f64 / (n - 1) as f64;
                        let y = -kappa + 2.0 * kappa * j as f64 / (n - 1) as f64;
                        values.push(kk.w_r(2, x.hypot(y), 1.0));
                    }
                }
            });
            vec![Panel {
                title: format!("{} W(x, y), x′ = (0, 0), h = 1", kernel.as_str()),
                x_label: "x / h".into(),
                y_label: "y / h".into(),
                heat: Some(Heat {
                    nx: n,
                    ny: n,
                    x: (-kappa, kappa),
                    y: (-kappa, kappa),
                    values,
                    label: "W · h²".into(),
                }),
                equal: true,
                ..Default::default()
            }]
        }
        Plot::Support {
            truncated,
            approximation,
            kernel,
            h_dx,
        } => vec![support_panel(*truncated, *approximation, *kernel, *h_dx)],
        Plot::NeighbourGrid { kernel, h_dx, seed } => vec![grid_panel(*kernel, *h_dx, *seed)?],
        Plot::CatenarySampling {
            n,
            spacing,
            sampling,
        } => {
            let c = Catenary {
                n: *n,
                ..Catenary::default()
            };
            let xs = c.sample(*spacing, *sampling);
            let pts = c.points(&xs);
            let g = gaps(&pts);
            let mids: Vec<[f64; 2]> = pts
                .windows(2)
                .zip(&g)
                .map(|(w, gap)| [0.5 * (w[0][0] + w[1][0]), gap / spacing])
                .collect();
            vec![
                Panel {
                    title: format!("n = {n}, Δ = {spacing} m, {} points", pts.len()),
                    x_label: "x [m]".into(),
                    y_label: "y [m]".into(),
                    series: vec![
                        Series::line("f(x) = cosh(x^2n) − 1", curve_points(&c, 600))
                            .colored((150, 150, 150)),
                        Series::markers("wall particles", pts, 3).colored((20, 60, 200)),
                    ],
                    equal: true,
                    ..Default::default()
                },
                Panel {
                    title: "gap between neighbouring wall particles".into(),
                    x_label: "x [m]".into(),
                    y_label: "gap / Δ".into(),
                    series: vec![Series::markers("chord / Δ", mids, 3).colored((200, 40, 40))],
                    ..Default::default()
                },
            ]
        }
        Plot::Filling { run } => {
            let rec = find(recorded, run)?;
            let f = &rec.initial;
            let mut series = vec![];
            if let Some(c) = &rec.curve {
                series.push(
                    Series::line("functional wall f(x)", curve_points(c, 600)).colored((0, 0, 0)),
                );
                series.push(
                    Series::line(
                        "wall top H_w",
                        vec![[-c.half_width(), c.height], [c.half_width(), c.height]],
                    )
                    .colored((120, 120, 120))
                    .dashed(),
                );
            }
            series.push(
                Series::markers(
                    format!("{} fluid particles", f.fluid.len()),
                    f.fluid.iter().map(|q| [q[0], q[1]]).collect(),
                    2,
                )
                .colored((30, 90, 220)),
            );
            vec![Panel {
                title: format!("{}: region and particle filling", rec.label),
                x_label: "x [m]".into(),
                y_label: "y [m]".into(),
                series,
                equal: true,
                ..Default::default()
            }]
        }
        Plot::Snapshots {
            runs,
            times,
            colour,
        } => {
            let mut frames = Vec::new();
            for id in runs {
                let rec = find(recorded, id)?;
                frames.push((rec, frame_at(rec, times[k])?));
            }
            let idx = if *colour == Colour::Pressure { 2 } else { 3 };
            let mut all: Vec<f64> = frames
                .iter()
                .flat_map(|(_, f)| f.fluid.iter().map(move |q| q[idx]))
                .collect();
            let range = percentile_range(&mut all);
            frames
                .iter()
                .map(|(rec, f)| snapshot_panel(rec, f, *colour, range))
                .collect()
        }
        Plot::Series {
            runs,
            panels,
            snapshot,
        } => {
            let mut out = Vec::new();
            if let (Some(t), Some(id)) = (snapshot, runs.first()) {
                let rec = find(recorded, id)?;
                let f = frame_at(rec, *t)?;
                let mut p: Vec<f64> = f.fluid.iter().map(|q| q[2]).collect();
                let range = percentile_range(&mut p);
                out.push(snapshot_panel(rec, f, Colour::Pressure, range));
            }
            for qs in panels {
                let units: Vec<&str> = qs.iter().map(|q| q.label().1).collect();
                let mut series = Vec::new();
                for id in runs {
                    let rec = find(recorded, id)?;
                    for q in qs {
                        let col = Quantity::ALL.iter().position(|a| a == q).unwrap_or(0);
                        let name = if runs.len() > 1 {
                            format!("{}: {}", rec.label, q.label().0)
                        } else {
                            q.label().0.to_string()
                        };
                        let pts = rec.samples.iter().map(|(t, v)| [*t, v[col]]).collect();
                        series.push(Series::line(name, pts));
                    }
                }
                out.push(Panel {
                    title: qs
                        .iter()
                        .map(|q| q.label().0)
                        .collect::<Vec<_>>()
                        .join(", "),
                    x_label: "t [s]".into(),
                    y_label: format!("[{}]", units[0]),
                    series,
                    ..Default::default()
                });
            }
            out
        }
    };
    Ok(Figure { title, panels })
}

/// Figs. 5–7: a square lattice (spacing dx, h = h_dx·dx) in the domain y ≥ 0 with a wall at
/// y = 0; the support of radius κh around particle i, inside or cut by the wall.
fn support_panel(truncated: bool, approximation: bool, kernel: KernelName, h_dx: f64) -> Panel {
    let dx = 1.0;
    let r = kernel.support() * h_dx * dx;
    let n = 12;
    let lattice = crate::lattice::regular([0.0, 0.0], [n, n], dx);
    // Particle i is a lattice node: the middle one, or the second row above the wall.
    let mid = (n as f64 * 0.5 - 0.5) * dx;
    let ci = if truncated {
        [mid, 1.5 * dx]
    } else {
        [mid, mid]
    };
    let (inside, outside): (Vec<[f64; 2]>, Vec<[f64; 2]>) = lattice
        .iter()
        .filter(|p| **p != ci)
        .partition(|p| (p[0] - ci[0]).hypot(p[1] - ci[1]) < r && approximation);
    let wall: Vec<[f64; 2]> = (0..=2 * n).map(|i| [i as f64 * 0.5 * dx, 0.0]).collect();
    let mut series = vec![
        Series::line("wall y = 0", wall).colored((0, 0, 0)),
        Series::markers("particles", outside, 3).colored((150, 150, 150)),
    ];
    if approximation {
        series.push(Series::markers("j in the support of i", inside, 4).colored((30, 90, 220)));
    }
    series.push(Series::markers("particle i", vec![ci], 6).colored((200, 30, 30)));
    Panel {
        title: if truncated {
            format!("support κh = {:.2} dx cut by the wall", r / dx)
        } else {
            format!("support κh = {:.2} dx inside the domain", r / dx)
        },
        x_label: "x / dx".into(),
        y_label: "y / dx".into(),
        series,
        circles: vec![(ci, r)],
        y_range: Some((-1.5, n as f64 + 0.5)),
        x_range: Some((-0.5, n as f64 + 0.5)),
        equal: true,
        ..Default::default()
    }
}

/// Fig. 43: jittered particles binned by the production cell grid (cells of size κh); the
/// search region of particle i (its 3×3 cells) shaded, its neighbours within κh marked.
fn grid_panel(kernel: KernelName, h_dx: f64, seed: u64) -> Result<Panel> {
    use crate::neighbours::{CellGrid, Domain};
    let dx = 1.0;
    let radius = kernel.support() * h_dx * dx;
    let side = 5.0 * radius;
    let n = (side / dx).floor() as usize;
    let mut pts = crate::lattice::regular([0.0, 0.0], [n, n], dx);
    crate::lattice::jitter(&mut pts, 0.3 * dx, &mut crate::lattice::Rng::new(seed));
    let domain = Domain::bounded([0.0, 0.0], [side, side]);
    let grid = CellGrid::build(&domain, radius, &pts)?;
    let cs = grid.cell_size();
    let centre = [2.5 * cs[0], 2.5 * cs[1]];
    let i = (0..pts.len())
        .min_by(|&a, &b| {
            let d = |p: [f64; 2]| (p[0] - centre[0]).hypot(p[1] - centre[1]);
            d(pts[a]).total_cmp(&d(pts[b]))
        })
        .unwrap_or(0);
    let mut nb = Vec::new();
    grid.neighbours_of(i, &pts, &mut nb);
    let c = [(pts[i][0] / cs[0]).floor(), (pts[i][1] / cs[1]).floor()];
    let lo = [(c[0] - 1.0) * cs[0], (c[1] - 1.0) * cs[1]];
    let hi = [(c[0] + 2.0) * cs[0], (c[1] + 2.0) * cs[1]];
    let in_box = |p: &[f64; 2]| p[0] >= lo[0] && p[0] < hi[0] && p[1] >= lo[1] && p[1] < hi[1];
    let mut far = Vec::new();
    let mut candidates = Vec::new();
    let mut neighbours = Vec::new();
    for (j, p) in pts.iter().enumerate() {
        if j == i {
            continue;
        }
        if nb.contains(&(j as u32)) {
            neighbours.push(*p);
        } else if in_box(p) {
            candidates.push(*p);
        } else {
            far.push(*p);
        }
    }
    let ncell = (side / cs[0]).round() as usize;
    let lines: Vec<f64> = (0..=ncell).map(|k| k as f64 * cs[0]).collect();
    Ok(Panel {
        title: format!(
            "cells of size κh = {:.2} dx: {} neighbours of i out of {} searched",
            radius / dx,
            neighbours.len(),
            neighbours.len() + candidates.len()
        ),
        x_label: "x / dx".into(),
        y_label: "y / dx".into(),
        series: vec![
            Series::markers("other particles", far, 2).colored((170, 170, 170)),
            Series::markers("searched but farther than κh", candidates, 3).colored((60, 60, 60)),
            Series::markers("neighbours (within κh)", neighbours, 3).colored((30, 90, 220)),
            Series::markers("particle i", vec![pts[i]], 6).colored((200, 30, 30)),
        ],
        cells: vec![(lo, hi)],
        grid: Some((lines.clone(), lines)),
        circles: vec![(pts[i], radius)],
        x_range: Some((0.0, side)),
        y_range: Some((0.0, side)),
        equal: true,
        ..Default::default()
    })
}

/// paper/README.md: the index of the figures, generated from the figure and run definitions
/// (`verisph paper --index`; a test compares the committed file with it).
pub fn index_markdown() -> Result<String> {
    use std::fmt::Write as _;
    let specs = figures()?;
    let runs = runs_file()?;
    let mut s = String::from(
        "# paper/: the dissertation's figures and errata\n\n\
         Generated by `verisph paper --index` from `paper/figures/*.toml` and `paper/runs.toml`; \
         do not edit by hand.\n\n\
         - `verisph paper` (or `just paper`) makes every figure below into `paper/out/` as \
         `figNN.png`, `figNN.svg` and `figNN.csv` (the data plotted: panel, series, x, y, value); \
         `--fig N` (repeatable) makes only those, `--quick` runs coarse and short (dx = 0.05 m, \
         to 0.15 s) for a first look; `--out DIR` writes elsewhere.\n\
         - `verisph errata` regenerates [errata.md](errata.md) from the verification cases that \
         refute the printed equations.\n\
         - `verisph report` puts the verification table, these figures and the errata in one \
         self-contained HTML page (`out/report.html`).\n\
         - Each figure's definition is the file named in the table: what it plots, from which \
         run, and what was chosen where the dissertation is silent.\n\n\
         ## Runs\n\n\
         | run | scene | overrides | to t | sampled every |\n|---|---|---|---|---|\n",
    );
    for r in &runs.run {
        let _ = writeln!(
            s,
            "| {} (`{}`) | `{}` | {} | {} s | {} s |",
            r.label,
            r.id,
            r.scene,
            if r.set.is_empty() {
                "—".to_string()
            } else {
                r.set
                    .iter()
                    .map(|x| format!("`{x}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            r.until,
            r.sample_every
        );
    }
    let _ = writeln!(
        s,
        "\n`--quick`: {} added, to {} s, sampled every {} s; snapshot times scale by the quick end over the run's.\n\n## Figures\n\n| Fig. | definition | shows | command | chosen, and against the printed figure |\n|---|---|---|---|---|",
        runs.quick
            .set
            .iter()
            .map(|x| format!("`{x}`"))
            .collect::<Vec<_>>()
            .join(", "),
        runs.quick.until,
        runs.quick.sample_every
    );
    for (file, spec) in &specs {
        let figs = spec
            .figs
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        let cmd = spec
            .figs
            .iter()
            .map(|f| format!("--fig {f}"))
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            "| {figs} | [figures/{file}](figures/{file}) | {} | `verisph paper {cmd}` | {} |",
            spec.title.replace('|', "\\|"),
            spec.note.replace('|', "\\|")
        );
    }
    Ok(s)
}
