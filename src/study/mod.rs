//! `verisph study FILE`: a sweep declared in a file, over a case with a known answer, that
//! measures the speed–accuracy trade.
//!
//! A study file names a base scene (loaded, with its overrides, by the scene loader like any
//! scene file), the measure of its error against the reference, and axes: lists of values of
//! typed settings (`dx`, `h_dx`, `kernel`, `cfl`, `dt`, `integrator`, `ppe_solver`, `alpha`,
//! `boundary`, `c0`, `nu`). The runs are the Cartesian product of the axes in that fixed order, each
//! applied to the typed [`Scene`] (not as `--set` text) and validated before the first run.
//! Each run records its error against the reference (the same measure functions the
//! verification cases call, [`crate::reference`]), wall time, particle-steps per second, peak
//! heap memory (when the binary counts allocations, [`crate::alloc_stats`]), steps, and whether
//! it stayed stable (else the classified instability: which quantity, when).
//!
//! Outputs ([`render`]): `study.csv` (one row per run, the source of everything else),
//! `study.md` (the table as a reader wants it: `1.92 s`, `9.7 %`), `pareto.png` (error against
//! wall time, one series per value of the series axis, the Pareto front marked) and, when `dx`
//! varies, `convergence.png` (error against dx with the fitted order of each series and the
//! expected one printed). A study too big for one machine runs as shards (`--shard K/N`: the runs
//! whose index is K mod N) and `verisph study merge` combines the shards' CSVs into the same
//! outputs.

use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::scene::{PpeSolver, Scene, Scheme, Source};
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::Path;

/// The built-in studies (`verification/studies/`).
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "verification/studies/explicit-vs-implicit-dam-break.toml",
        include_str!("../../verification/studies/explicit-vs-implicit-dam-break.toml"),
    ),
    (
        "verification/studies/explicit-vs-implicit-tank.toml",
        include_str!("../../verification/studies/explicit-vs-implicit-tank.toml"),
    ),
    (
        "verification/studies/kernels-taylor-green.toml",
        include_str!("../../verification/studies/kernels-taylor-green.toml"),
    ),
    (
        "verification/studies/cfl-integrator.toml",
        include_str!("../../verification/studies/cfl-integrator.toml"),
    ),
    (
        "verification/studies/elliptical-drop.toml",
        include_str!("../../verification/studies/elliptical-drop.toml"),
    ),
    (
        "verification/studies/implicit-release-pressure.toml",
        include_str!("../../verification/studies/implicit-release-pressure.toml"),
    ),
];

/// What a run's error is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measure {
    /// Relative error of the velocity decay rate against 8π²ν/L² over `fit` (Taylor–Green).
    TaylorGreen,
    /// max |P − ρ0 g (H − y)| / ρ0 g H below H − one support radius at the end (still tank).
    Hydrostatic,
    /// max |Z_SPH − Z_exp| / Z_exp of the front against Martin & Moyce, T ∈ [1, 3].
    DamBreakFront,
    /// |y_max − y0/a(t)| / (y0/a(t)) against Monaghan's ODE at the end (elliptical drop).
    EllipticalDrop,
    /// max |P − P_FD| / ρ0 g H of the implicit mode's first-step pressure against the
    /// incompressible release pressure (Penney & Thornhill 1952) by finite differences.
    ReleasePressure,
}

/// Cells across the column of the release pressure's finite-difference reference in a study
/// (the verification case uses 40 and prints the difference to 80: below 1e-3 of ρ0 g H).
pub const RELEASE_FD_CELLS: usize = 80;

impl Measure {
    pub fn describe(self) -> &'static str {
        match self {
            Measure::TaylorGreen => {
                "relative error of the Taylor–Green velocity decay rate against 8π²ν/L²"
            }
            Measure::Hydrostatic => {
                "max |P − ρ0 g (H − y)| / ρ0 g H at the end, below H − one support radius"
            }
            Measure::DamBreakFront => {
                "max relative front error against Martin & Moyce (1952), T ∈ [1, 3]"
            }
            Measure::EllipticalDrop => {
                "relative error of the drop's extent against Monaghan's ODE at the end"
            }
            Measure::ReleasePressure => {
                "max |P − P_FD| / ρ0 g H after one step (incompressible release, by FD)"
            }
        }
    }
}

/// The `[study]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyHead {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// A built-in scene name or a scene file.
    pub scene: String,
    pub measure: Measure,
    /// End time of every run (the scene's otherwise).
    #[serde(default)]
    pub until: Option<f64>,
    /// Overrides of the base scene (the scene loader's `--set` syntax, applied before the axes).
    #[serde(default)]
    pub set: Vec<String>,
    /// Further overrides for the implicit runs (e.g. the clamp of negative pressure).
    #[serde(default)]
    pub isph_set: Vec<String>,
    /// The Taylor–Green fit window [t0, t1].
    #[serde(default)]
    pub fit: Option<[f64; 2]>,
    /// The order the method is expected to show in dx on this measure, with its source.
    #[serde(default)]
    pub expected_order: Option<f64>,
    #[serde(default)]
    pub order_reference: String,
    /// The axis whose values name the plots' series (default: the first axis other than dx).
    #[serde(default)]
    pub series: Option<String>,
}

/// The `[axes]` table: each a list of values; the runs are their product in this order.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axes {
    pub dx: Option<Vec<f64>>,
    pub h_dx: Option<Vec<f64>>,
    pub kernel: Option<Vec<KernelName>>,
    pub cfl: Option<Vec<f64>>,
    pub dt: Option<Vec<f64>>,
    pub integrator: Option<Vec<Scheme>>,
    pub ppe_solver: Option<Vec<PpeSolver>>,
    pub alpha: Option<Vec<f64>>,
    pub boundary: Option<Vec<String>>,
    pub c0: Option<Vec<f64>>,
    pub nu: Option<Vec<f64>>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    study: StudyHead,
    #[serde(default)]
    axes: Axes,
}

/// One typed setting of a run.
#[derive(Clone, Debug, PartialEq)]
pub enum Setting {
    Dx(f64),
    HDx(f64),
    Kernel(KernelName),
    Cfl(f64),
    Dt(f64),
    Integrator(Scheme),
    PpeSolver(PpeSolver),
    Alpha(f64),
    Boundary(String),
    C0(f64),
    /// Laminar (Morris) viscosity ν; 0 turns it off.
    Nu(f64),
}

pub fn scheme_name(s: Scheme) -> &'static str {
    match s {
        Scheme::ForwardEuler => "forward-euler",
        Scheme::SymplecticEuler => "symplectic-euler",
        Scheme::Leapfrog => "leapfrog",
        Scheme::Verlet => "verlet",
        Scheme::Isph => "isph",
    }
}

fn solver_name(s: PpeSolver) -> &'static str {
    match s {
        PpeSolver::Lu => "lu",
        PpeSolver::Bicgstab => "bicgstab",
        PpeSolver::Cg => "cg",
        PpeSolver::LaggedLu => "lagged-lu",
    }
}

impl Setting {
    pub fn axis(&self) -> &'static str {
        match self {
            Setting::Dx(_) => "dx",
            Setting::HDx(_) => "h_dx",
            Setting::Kernel(_) => "kernel",
            Setting::Cfl(_) => "cfl",
            Setting::Dt(_) => "dt",
            Setting::Integrator(_) => "integrator",
            Setting::PpeSolver(_) => "ppe_solver",
            Setting::Alpha(_) => "alpha",
            Setting::Boundary(_) => "boundary",
            Setting::C0(_) => "c0",
            Setting::Nu(_) => "nu",
        }
    }

    pub fn value(&self) -> String {
        match self {
            Setting::Dx(v)
            | Setting::HDx(v)
            | Setting::Cfl(v)
            | Setting::Dt(v)
            | Setting::Alpha(v)
            | Setting::C0(v)
            | Setting::Nu(v) => format!("{v}"),
            Setting::Kernel(k) => k.as_str().to_string(),
            Setting::Integrator(s) => scheme_name(*s).to_string(),
            Setting::PpeSolver(s) => solver_name(*s).to_string(),
            Setting::Boundary(m) => m.clone(),
        }
    }

    /// Apply to the typed scene.
    fn apply(&self, scene: &mut Scene) -> Result<()> {
        match self {
            Setting::Dx(v) => scene.particles.dx = *v,
            Setting::HDx(v) => scene.particles.h_dx = *v,
            Setting::Kernel(k) => scene.particles.kernel = *k,
            Setting::Cfl(v) => scene.time.cfl = *v,
            Setting::Dt(v) => scene.time.dt = Some(*v),
            Setting::Integrator(s) => scene.integrator = scene.integrator.switched(*s),
            Setting::PpeSolver(s) => {
                if let crate::scene::IntegratorSpec::Isph(t) = &mut scene.integrator {
                    t.isph.get_or_insert_with(Default::default).solver = *s;
                }
            }
            Setting::Alpha(v) => {
                let beta = scene
                    .physics
                    .artificial_viscosity
                    .as_ref()
                    .map_or(0.0, |a| a.beta);
                scene.physics.artificial_viscosity = Some(crate::scene::ArtificialViscositySpec {
                    alpha: *v,
                    beta,
                    sign: Default::default(),
                });
            }
            Setting::Boundary(m) => {
                let spec = crate::boundary::registry::by_name(m)
                    .ok_or_else(|| Error::UnknownModel(m.clone()))?;
                scene.boundary.choice = scene.boundary.choice.switched(spec.model);
            }
            Setting::C0(v) => scene.fluid.c0 = *v,
            Setting::Nu(v) => {
                scene.physics.laminar_viscosity =
                    (*v > 0.0).then_some(crate::scene::LaminarViscositySpec { nu: *v })
            }
        }
        Ok(())
    }

    /// A numeric setting by its axis name (`dx`, `h_dx`, `cfl`, `dt`, `alpha`, `c0`, `nu`).
    pub fn numeric(axis: &str, v: f64) -> Option<Setting> {
        Some(match axis {
            "dx" => Setting::Dx(v),
            "h_dx" => Setting::HDx(v),
            "cfl" => Setting::Cfl(v),
            "dt" => Setting::Dt(v),
            "alpha" => Setting::Alpha(v),
            "c0" => Setting::C0(v),
            "nu" => Setting::Nu(v),
            _ => return None,
        })
    }

    /// Apply to a scene (and validate it against its source).
    pub fn apply_to(&self, scene: &mut Scene, source: &Source) -> Result<()> {
        self.apply(scene)?;
        scene.validate(source).map_err(|e| Error::Setting {
            field: format!("{} = {}", self.axis(), self.value()),
            reason: e.to_string(),
        })
    }
}

/// One run of the study: its index in the full product and its settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub index: usize,
    pub settings: Vec<Setting>,
}

/// A parsed study: the file's text is kept (the merge checks that shards ran the same study).
#[derive(Clone, Debug)]
pub struct Study {
    pub file: String,
    pub text: String,
    pub head: StudyHead,
    pub axes: Axes,
}

impl Study {
    /// A built-in study by file name (`explicit-vs-implicit-tank`) or path, or a study file.
    pub fn load(name_or_path: &str) -> Result<Study> {
        let builtin = BUILTIN.iter().find(|(f, _)| {
            *f == name_or_path
                || f.trim_start_matches("verification/studies/")
                    .trim_end_matches(".toml")
                    == name_or_path
        });
        let (file, text) = match builtin {
            Some((f, t)) => (f.to_string(), t.to_string()),
            None => {
                let text = std::fs::read_to_string(name_or_path).map_err(|e| Error::Io {
                    path: name_or_path.to_string(),
                    source: e,
                })?;
                (name_or_path.to_string(), text)
            }
        };
        Study::parse(&file, &text)
    }

    pub fn parse(file: &str, text: &str) -> Result<Study> {
        let f: StudyFile = toml::from_str(text).map_err(|e| Error::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let bad = |field: &str, why: String| Error::Parse {
            file: file.to_string(),
            message: format!("field {field}: {why}"),
        };
        if let Some(t) = f.study.until {
            if !(t.is_finite() && t > 0.0) {
                return Err(bad(
                    "study.until",
                    format!("must be a positive time, got {t}"),
                ));
            }
        }
        if f.study.measure == Measure::TaylorGreen && f.study.fit.is_none() {
            return Err(bad(
                "study.fit",
                "the taylor-green measure needs the fit window [t0, t1]".into(),
            ));
        }
        let positive = |name: &str, v: &Option<Vec<f64>>| -> Result<()> {
            if let Some(vals) = v {
                if vals.is_empty() {
                    return Err(bad(&format!("axes.{name}"), "an empty list".into()));
                }
                if let Some(x) = vals.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                    return Err(bad(
                        &format!("axes.{name}"),
                        format!("every value must be positive and finite, got {x}"),
                    ));
                }
            }
            Ok(())
        };
        let a = &f.axes;
        positive("dx", &a.dx)?;
        positive("h_dx", &a.h_dx)?;
        positive("cfl", &a.cfl)?;
        positive("dt", &a.dt)?;
        positive("c0", &a.c0)?;
        if let Some(al) = &a.alpha {
            if let Some(x) = al.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(bad("axes.alpha", format!("must be ≥ 0, got {x}")));
            }
        }
        let study = Study {
            file: file.to_string(),
            text: text.to_string(),
            head: f.study,
            axes: f.axes,
        };
        if let Some(s) = &study.head.series {
            if !study.axis_names().iter().any(|n| n == s) {
                return Err(bad(
                    "study.series",
                    format!(
                        "\"{s}\" is not one of the study's axes ({})",
                        study.axis_names().join(", ")
                    ),
                ));
            }
        }
        Ok(study)
    }

    /// The axes the study varies, in product order.
    pub fn axis_values(&self) -> Vec<Vec<Setting>> {
        let a = &self.axes;
        fn axis<T: Clone>(vals: &Option<Vec<T>>, f: fn(T) -> Setting) -> Option<Vec<Setting>> {
            vals.as_ref().map(|x| x.iter().cloned().map(f).collect())
        }
        [
            axis(&a.dx, Setting::Dx),
            axis(&a.h_dx, Setting::HDx),
            axis(&a.kernel, Setting::Kernel),
            axis(&a.cfl, Setting::Cfl),
            axis(&a.dt, Setting::Dt),
            axis(&a.integrator, Setting::Integrator),
            axis(&a.ppe_solver, Setting::PpeSolver),
            axis(&a.alpha, Setting::Alpha),
            axis(&a.boundary, Setting::Boundary),
            axis(&a.c0, Setting::C0),
            axis(&a.nu, Setting::Nu),
        ]
        .into_iter()
        .flatten()
        .collect()
    }

    pub fn axis_names(&self) -> Vec<String> {
        self.axis_values()
            .iter()
            .filter_map(|a| a.first().map(|s| s.axis().to_string()))
            .collect()
    }

    /// The axis naming the plots' series.
    pub fn series_axis(&self) -> Option<String> {
        self.head.series.clone().or_else(|| {
            self.axis_names()
                .into_iter()
                .find(|n| n != "dx")
                .or_else(|| self.axis_names().into_iter().next())
        })
    }

    /// The runs: the product of the axes in order. A PPE-solver value other than the first is
    /// skipped for an explicit scheme (the setting does not apply there; the run would repeat
    /// the first one's).
    pub fn plans(&self) -> Vec<Plan> {
        let axes = self.axis_values();
        let mut combos: Vec<Vec<Setting>> = vec![Vec::new()];
        for axis in &axes {
            let mut next = Vec::new();
            for c in &combos {
                for s in axis {
                    let mut c2 = c.clone();
                    c2.push(s.clone());
                    next.push(c2);
                }
            }
            combos = next;
        }
        let first_solver = self
            .axes
            .ppe_solver
            .as_ref()
            .and_then(|v| v.first().copied());
        combos
            .into_iter()
            .filter(|c| {
                let explicit = c
                    .iter()
                    .any(|s| matches!(s, Setting::Integrator(x) if *x != Scheme::Isph));
                !(explicit
                    && c.iter()
                        .any(|s| matches!(s, Setting::PpeSolver(p) if Some(*p) != first_solver)))
            })
            .enumerate()
            .map(|(index, settings)| Plan { index, settings })
            .collect()
    }

    /// The scene of one run: the base scene (the implicit base when the run's scheme is isph),
    /// the run's settings applied through the typed API, validated.
    pub fn scene_of(&self, plan: &Plan) -> Result<Scene> {
        let isph = plan
            .settings
            .iter()
            .any(|s| matches!(s, Setting::Integrator(Scheme::Isph)));
        let mut sets = self.head.set.clone();
        if isph {
            sets.push("integrator.scheme=\"isph\"".into());
            sets.extend(self.head.isph_set.iter().cloned());
        }
        let (mut scene, source): (Scene, Source) = Scene::load(&self.head.scene, &sets)?;
        for s in &plan.settings {
            s.apply(&mut scene)?;
        }
        scene.validate(&source).map_err(|e| Error::Setting {
            field: format!(
                "{}: run {} ({})",
                self.file,
                plan.index,
                describe(&plan.settings)
            ),
            reason: e.to_string(),
        })?;
        Ok(scene)
    }
}

fn describe(settings: &[Setting]) -> String {
    settings
        .iter()
        .map(|s| format!("{} = {}", s.axis(), s.value()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What one run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    pub index: usize,
    /// (axis, value) in product order.
    pub settings: Vec<(String, String)>,
    /// `stable`, or `unstable: <quantity> at t = … s, step …`, or `failed: <error>`.
    pub status: String,
    /// The error against the reference (NaN when the run did not finish or has none).
    pub error: f64,
    pub wall_s: f64,
    pub steps: u64,
    pub n_fluid: usize,
    /// Fluid particle-steps per second of wall time.
    pub rate: f64,
    /// Peak heap bytes requested during the run above those live at its start (None when the
    /// binary does not count allocations).
    pub peak_bytes: Option<u64>,
}

impl Record {
    pub fn stable(&self) -> bool {
        self.status == "stable"
    }
    /// `dx = 0.01, integrator = leapfrog`.
    pub fn describe(&self) -> String {
        self.settings
            .iter()
            .map(|(a, v)| format!("{a} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    pub fn get(&self, axis: &str) -> Option<&str> {
        self.settings
            .iter()
            .find(|(a, _)| a == axis)
            .map(|(_, v)| v.as_str())
    }
}

/// The measured error of a finished run.
pub fn measure(study: &Study, scene: &Scene, s: &crate::sim::RunSummary) -> Result<f64> {
    Ok(match study.head.measure {
        Measure::TaylorGreen => {
            let fit = study.head.fit.unwrap_or([0.0, 0.1]);
            let rate = crate::reference::decay_rate(&s.rows, fit[0], fit[1]);
            let expected = crate::reference::taylor_green_rate(scene);
            ((rate - expected) / expected).abs()
        }
        Measure::Hydrostatic => {
            let depth = scene
                .reference_number("depth")
                .ok_or(Error::NoSceneReference { key: "depth" })?;
            crate::reference::hydrostatic_error(scene, &s.final_state, depth).0
        }
        Measure::DamBreakFront => {
            let file = crate::reference::martin_moyce_file(scene);
            crate::reference::scene_front_error(scene, &s.rows, file)?.unwrap_or(f64::NAN)
        }
        Measure::EllipticalDrop => crate::reference::elliptical_error(scene, s)?.relative.abs(),
        Measure::ReleasePressure => {
            crate::reference::release_pressure_error(scene, s, RELEASE_FD_CELLS)?.worst
        }
    })
}

/// Run one plan on its scene ([`Study::scene_of`]): an instability is a record (classified),
/// any other error stops the study.
pub fn run_one(study: &Study, plan: &Plan, scene: Scene) -> Result<Record> {
    let settings: Vec<(String, String)> = plan
        .settings
        .iter()
        .map(|s| (s.axis().to_string(), s.value()))
        .collect();
    crate::alloc_stats::reset_peak();
    let start = std::time::Instant::now();
    let out = crate::sim::run(
        scene.clone(),
        &crate::sim::RunOptions {
            until: study.head.until,
            ..Default::default()
        },
    );
    let wall = start.elapsed().as_secs_f64();
    let peak = crate::alloc_stats::peak_bytes();
    match out {
        Ok(s) => {
            let error = measure(study, &scene, &s)?;
            Ok(Record {
                index: plan.index,
                settings,
                status: "stable".into(),
                error,
                wall_s: wall,
                steps: s.steps,
                n_fluid: s.n_fluid,
                rate: s.n_fluid as f64 * s.steps as f64 / wall.max(1e-9),
                peak_bytes: peak,
            })
        }
        Err(Error::Unstable(r)) => Ok(Record {
            index: plan.index,
            settings,
            status: format!(
                "unstable: {} at t = {:.4} s, step {} ({})",
                r.quantity, r.t, r.step, r.cause
            ),
            error: f64::NAN,
            wall_s: wall,
            steps: r.step,
            n_fluid: 0,
            rate: f64::NAN,
            peak_bytes: peak,
        }),
        Err(e) => Err(e),
    }
}

/// A shard K/N of a study: the plans whose index is K mod N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s}: expected K/N, e.g. 0/3"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s}: K is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s}: N is not a whole number"))?;
        if n == 0 || k >= n {
            return Err(format!("--shard {s}: need 0 ≤ K < N"));
        }
        Ok(Shard { k, n })
    }
}

/// Run the study (or one shard of it): every run's scene is built and validated before the
/// first run; `each(done, total, record)` is called after every run.
pub fn run_study(
    study: &Study,
    shard: Option<Shard>,
    each: &mut dyn FnMut(usize, usize, &Record),
) -> Result<Vec<Record>> {
    let runs: Vec<(Plan, Scene)> = study
        .plans()
        .into_iter()
        .filter(|p| shard.is_none_or(|s| p.index % s.n == s.k))
        .map(|p| study.scene_of(&p).map(|scene| (p, scene)))
        .collect::<Result<_>>()?;
    let mut out = Vec::new();
    let total = runs.len();
    for (i, (p, scene)) in runs.into_iter().enumerate() {
        let r = run_one(study, &p, scene)?;
        each(i + 1, total, &r);
        out.push(r);
    }
    Ok(out)
}

const FIXED_COLUMNS: [&str; 7] = [
    "status",
    "error",
    "wall_s",
    "steps",
    "n_fluid",
    "particle_steps_per_s",
    "peak_bytes",
];

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The records as CSV (one row per run; numbers in full precision, so that a merge of shards
/// reproduces the unsharded tables).
pub fn to_csv(study: &Study, records: &[Record]) -> String {
    let axes = study.axis_names();
    let mut s = String::from("index");
    for a in &axes {
        s.push(',');
        s.push_str(a);
    }
    for c in FIXED_COLUMNS {
        s.push(',');
        s.push_str(c);
    }
    s.push('\n');
    for r in records {
        let _ = write!(s, "{}", r.index);
        for a in &axes {
            s.push(',');
            s.push_str(&csv_field(r.get(a).unwrap_or("")));
        }
        let _ = writeln!(
            s,
            ",{},{:e},{:e},{},{},{:e},{}",
            csv_field(&r.status),
            r.error,
            r.wall_s,
            r.steps,
            r.n_fluid,
            r.rate,
            r.peak_bytes.map(|b| b.to_string()).unwrap_or_default()
        );
    }
    s
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Read the records of a `study.csv` written by [`to_csv`] for this study.
pub fn from_csv(study: &Study, file: &str, text: &str) -> Result<Vec<Record>> {
    let axes = study.axis_names();
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let expected = to_csv(study, &[]);
    if header != expected.trim_end() {
        return Err(Error::Parse {
            file: file.to_string(),
            message: format!(
                "line 1: the header \"{header}\" is not this study's (\"{}\"): was it written by another study?",
                expected.trim_end()
            ),
        });
    }
    let mut out = Vec::new();
    for (n, line) in lines.enumerate() {
        let at = n + 2;
        let v = split_csv(line);
        let bad = |col: &str, why: &str| Error::Parse {
            file: file.to_string(),
            message: format!("line {at}, column {col}: {why}"),
        };
        if v.len() != 1 + axes.len() + FIXED_COLUMNS.len() {
            return Err(bad("*", "wrong number of columns"));
        }
        let num = |i: usize, col: &str| -> Result<f64> {
            v[i].parse::<f64>().map_err(|_| bad(col, "not a number"))
        };
        let k = 1 + axes.len();
        out.push(Record {
            index: v[0]
                .parse()
                .map_err(|_| bad("index", "not a whole number"))?,
            settings: axes
                .iter()
                .enumerate()
                .map(|(i, a)| (a.clone(), v[1 + i].clone()))
                .collect(),
            status: v[k].clone(),
            error: num(k + 1, "error")?,
            wall_s: num(k + 2, "wall_s")?,
            steps: v[k + 3]
                .parse()
                .map_err(|_| bad("steps", "not a whole number"))?,
            n_fluid: v[k + 4]
                .parse()
                .map_err(|_| bad("n_fluid", "not a whole number"))?,
            rate: num(k + 5, "particle_steps_per_s")?,
            peak_bytes: if v[k + 6].is_empty() {
                None
            } else {
                Some(
                    v[k + 6]
                        .parse()
                        .map_err(|_| bad("peak_bytes", "not a whole number"))?,
                )
            },
        });
    }
    Ok(out)
}

/// `1.92 s`, `85 ms`.
pub fn fmt_seconds(s: f64) -> String {
    if !s.is_finite() {
        "—".into()
    } else if s >= 100.0 {
        format!("{s:.0} s")
    } else if s >= 1.0 {
        format!("{s:.2} s")
    } else {
        format!("{:.0} ms", 1e3 * s)
    }
}

/// Two significant digits: `9.7 %`, `0.031 %`, `12.3 %`; below 0.001 % in scientific form.
pub fn fmt_percent(x: f64) -> String {
    if !x.is_finite() {
        return "—".into();
    }
    let p = 100.0 * x;
    if p == 0.0 {
        "0 %".into()
    } else if p.abs() >= 10.0 {
        format!("{p:.1} %")
    } else if p.abs() >= 1e-3 {
        let digits = (1.0 - p.abs().log10().floor()).max(0.0) as usize;
        format!("{p:.digits$} %")
    } else {
        format!("{p:.1e} %")
    }
}

/// `1.02 M/s`, `850 k/s`.
pub fn fmt_rate(r: f64) -> String {
    if !r.is_finite() {
        "—".into()
    } else if r >= 1e6 {
        format!("{:.2} M/s", r / 1e6)
    } else {
        format!("{:.0} k/s", r / 1e3)
    }
}

fn fmt_bytes(b: Option<u64>) -> String {
    match b {
        Some(b) => format!("{:.1} MB", b as f64 / 1e6),
        None => "—".into(),
    }
}

/// The least-squares slope of ln(error) against ln(dx): the observed order (None with fewer
/// than two finite points).
pub fn fitted_order(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    if sxx == 0.0 {
        return None;
    }
    Some(pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx)
}

/// The runs on the Pareto front of (wall time, error): finished runs that no other finished run
/// beats in both, sorted by wall time.
pub fn pareto(records: &[Record]) -> Vec<&Record> {
    let ok: Vec<&Record> = records
        .iter()
        .filter(|r| r.stable() && r.error.is_finite() && r.error > 0.0)
        .collect();
    let mut front: Vec<&Record> = ok
        .iter()
        .copied()
        .filter(|r| {
            !ok.iter().any(|o| {
                (o.wall_s <= r.wall_s && o.error < r.error)
                    || (o.wall_s < r.wall_s && o.error <= r.error)
            })
        })
        .collect();
    front.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    front
}

/// The series of the convergence plot: the records grouped by every axis but dx, each group's
/// (dx, error) points.
fn convergence_groups(study: &Study, records: &[Record]) -> Vec<(String, Vec<(f64, f64)>)> {
    let others: Vec<String> = study
        .axis_names()
        .into_iter()
        .filter(|a| a != "dx")
        .collect();
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in records {
        let key = others
            .iter()
            .map(|a| format!("{a} = {}", r.get(a).unwrap_or("")))
            .collect::<Vec<_>>()
            .join(", ");
        let key = if key.is_empty() { "runs".into() } else { key };
        let dx: f64 = r.get("dx").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
        let pt = (dx, if r.stable() { r.error } else { f64::NAN });
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(pt),
            None => groups.push((key, vec![pt])),
        }
    }
    groups
}

/// The Markdown report: the table, the Pareto front and the fitted orders.
pub fn markdown(study: &Study, records: &[Record]) -> String {
    let h = &study.head;
    let axes = study.axis_names();
    let mut s = format!("# Study `{}`\n\n{}\n\n", h.name, h.description.trim());
    let _ = writeln!(
        s,
        "Scene `{}`{}; error: {}. {} runs.\n",
        h.scene,
        h.until
            .map(|t| format!(" to t = {t} s"))
            .unwrap_or_default(),
        h.measure.describe(),
        records.len()
    );
    s.push_str("| run |");
    for a in &axes {
        let _ = write!(s, " {a} |");
    }
    s.push_str(
        " error | wall | steps | particles | particle-steps/s | peak heap (requested) | status |\n|---|",
    );
    for _ in &axes {
        s.push_str("---|");
    }
    s.push_str("---|---|---|---|---|---|---|\n");
    for r in records {
        let _ = write!(s, "| {} |", r.index);
        for a in &axes {
            let _ = write!(s, " {} |", r.get(a).unwrap_or(""));
        }
        let _ = writeln!(
            s,
            " {} | {} | {} | {} | {} | {} | {} |",
            fmt_percent(r.error),
            fmt_seconds(r.wall_s),
            r.steps,
            r.n_fluid,
            fmt_rate(r.rate),
            fmt_bytes(r.peak_bytes),
            r.status
        );
    }
    let front = pareto(records);
    s.push_str("\n**Pareto front** (no other run is both faster and more accurate):\n\n");
    for r in &front {
        let _ = writeln!(
            s,
            "- {} in {} ({})",
            fmt_percent(r.error),
            fmt_seconds(r.wall_s),
            r.describe()
        );
    }
    if axes.iter().any(|a| a == "dx") {
        let _ = writeln!(
            s,
            "\n**Observed order in dx** (least-squares slope of ln error against ln dx){}:\n",
            h.expected_order
                .map(|o| format!("; expected {o} ({})", h.order_reference))
                .unwrap_or_default()
        );
        for (k, pts) in convergence_groups(study, records) {
            let _ = writeln!(
                s,
                "- {k}: {}",
                fitted_order(&pts)
                    .map(|o| format!("{o:.2}"))
                    .unwrap_or_else(|| "— (fewer than two finished runs)".into())
            );
        }
    }
    s
}

/// Write `study.csv`, `study.md`, `pareto.png` (and `.svg`, `.csv` of the plotted data) and,
/// when dx varies, `convergence.png`, into `dir`; the study file is copied in as `study.toml`.
pub fn render(study: &Study, records: &[Record], dir: &Path) -> Result<()> {
    use crate::paper::draw::{Figure, Panel, Series};
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        path: dir.display().to_string(),
        source: e,
    })?;
    let put =
        |name: &str, text: &str| crate::output::write_atomic(&dir.join(name), text.as_bytes());
    put("study.toml", &study.text)?;
    put("study.csv", &to_csv(study, records))?;
    put("study.md", &markdown(study, records))?;
    let series_axis = study.series_axis();
    let mut groups: Vec<(String, Vec<[f64; 2]>)> = Vec::new();
    for r in records
        .iter()
        .filter(|r| r.stable() && r.error > 0.0 && r.error.is_finite())
    {
        let key = series_axis
            .as_deref()
            .and_then(|a| r.get(a).map(|v| format!("{a} = {v}")))
            .unwrap_or_else(|| "runs".into());
        let pt = [r.wall_s.log10(), r.error.log10()];
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(pt),
            None => groups.push((key, vec![pt])),
        }
    }
    let mut series: Vec<Series> = groups
        .into_iter()
        .map(|(k, v)| Series::markers(k, v, 5))
        .collect();
    let front: Vec<[f64; 2]> = pareto(records)
        .iter()
        .map(|r| [r.wall_s.log10(), r.error.log10()])
        .collect();
    if !front.is_empty() {
        series.push(
            Series::line("Pareto front", front)
                .colored((0, 0, 0))
                .dashed(),
        );
    }
    crate::paper::draw::write(
        &dir.join("pareto"),
        &Figure {
            title: format!("{}: error against cost", study.head.name),
            panels: vec![Panel {
                title: study.head.measure.describe().into(),
                x_label: "log10 wall time [s]".into(),
                y_label: "log10 error".into(),
                series,
                ..Default::default()
            }],
        },
    )?;
    if study.axis_names().iter().any(|a| a == "dx") {
        let mut series = Vec::new();
        for (k, pts) in convergence_groups(study, records) {
            let order = fitted_order(&pts);
            let name = format!(
                "{k}: order {}{}",
                order
                    .map(|o| format!("{o:.2}"))
                    .unwrap_or_else(|| "—".into()),
                study
                    .head
                    .expected_order
                    .map(|o| format!(" (expected {o})"))
                    .unwrap_or_default()
            );
            let mut p: Vec<[f64; 2]> = pts
                .iter()
                .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
                .map(|(x, y)| [x.log10(), y.log10()])
                .collect();
            p.sort_by(|a, b| a[0].total_cmp(&b[0]));
            series.push(Series::line(name, p));
        }
        crate::paper::draw::write(
            &dir.join("convergence"),
            &Figure {
                title: format!("{}: convergence in dx", study.head.name),
                panels: vec![Panel {
                    title: study.head.measure.describe().into(),
                    x_label: "log10 dx [m]".into(),
                    y_label: "log10 error".into(),
                    series,
                    ..Default::default()
                }],
            },
        )?;
    }
    Ok(())
}

/// Merge shards' output folders (each written by `verisph study FILE --shard K/N`): the same
/// study in each (its `study.toml`), no run twice; the records sorted by run index.
pub fn merge(dirs: &[std::path::PathBuf]) -> Result<(Study, Vec<Record>)> {
    let read = |p: &Path| {
        std::fs::read_to_string(p).map_err(|e| Error::Io {
            path: p.display().to_string(),
            source: e,
        })
    };
    let first = dirs.first().ok_or_else(|| Error::Parse {
        file: "verisph study merge".into(),
        message: "no shard folders given".into(),
    })?;
    let text = read(&first.join("study.toml"))?;
    let study = Study::parse(&first.join("study.toml").display().to_string(), &text)?;
    let mut records: Vec<Record> = Vec::new();
    for d in dirs {
        let t = read(&d.join("study.toml"))?;
        if t != text {
            return Err(Error::Parse {
                file: d.join("study.toml").display().to_string(),
                message: format!(
                    "this shard ran a different study than {}",
                    first.join("study.toml").display()
                ),
            });
        }
        let csv_path = d.join("study.csv");
        let rs = from_csv(&study, &csv_path.display().to_string(), &read(&csv_path)?)?;
        for r in rs {
            if records.iter().any(|o| o.index == r.index) {
                return Err(Error::Parse {
                    file: csv_path.display().to_string(),
                    message: format!("run {} is in more than one shard", r.index),
                });
            }
            records.push(r);
        }
    }
    records.sort_by_key(|r| r.index);
    Ok((study, records))
}
