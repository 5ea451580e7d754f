//! The driver: set-up from a [`Scene`], the time step (one owner: [`Simulation::step`] caps
//! the scheme's limit at the output times, fixes it when the scene does, and stops a collapse),
//! the output cadence and the run loop ([`run`], [`run_observed`]).

pub mod checkpoint;
pub mod outflow;
pub mod phases;
pub mod reorder;
mod setup;
pub mod state;
pub mod threads;
pub mod verlet;

pub use setup::build_particles;
pub use state::{Instability, Limiter, Scheme, Simulation, StepParams};

use crate::diagnostics::{self, Row};
use crate::error::{Error, Result};
use crate::neighbours::NeighbourList;
use crate::output::{self, Frame};
use crate::particles::Particles;
use crate::physics::rates::Rates;
use crate::physics::Tait;
use crate::scene::{Scene, Scheme as SchemeName};
use state::{pick_continuity, select_rates, update_pressure};
use std::path::{Path, PathBuf};

impl Simulation {
    /// The state of a scene at t = 0 and its scheme, chosen once: the rate evaluation is
    /// monomorphised for the kernel, pressure form and enabled terms, the scheme for the
    /// integrator (and, in implicit mode, the kernel and viscous terms).
    pub fn new(scene: Scene) -> Result<Self> {
        let built = build_particles(&scene)?;
        let scene_catenary = scene.boundary.catenary.as_ref().map(|c| c.curve());
        let mut eos = Tait::new(scene.fluid.rho0, scene.fluid.c0, scene.fluid.gamma);
        eos.clamp = scene.physics.negative_pressure == crate::scene::NegativePressure::Clamp;
        eos.background = scene.fluid.background_pressure;
        let mut gravity = [0.0; 2];
        for (a, g) in scene.physics.gravity.iter().enumerate().take(2) {
            gravity[a] = *g;
        }
        let prm = setup::pair_params(&scene);
        let h = prm.h;
        let n = built.parts.len();
        let mut rates = Rates::default();
        rates.resize(n);
        let scheme = build_scheme(&scene);
        let outflow = state::Outflow::new(scene.domain.open_top.then_some(built.tank.1[1]), n);
        let mut sim = Simulation {
            outflow,
            rates_fn: select_rates(&scene),
            continuity_fn: crate::with_kernel!(scene.particles.kernel, k => pick_continuity(k, &scene)),
            fused_fn: (scene.integrator.scheme() == SchemeName::Verlet)
                .then(|| state::select_fused(&scene))
                .flatten(),
            two_step: Default::default(),
            half_pairs: Default::default(),
            rho_grad: Vec::new(),
            half: vec![[0.0; 2]; n],
            params: StepParams::from_scene(&scene),
            scene,
            parts: built.parts,
            domain: built.domain,
            tank: built.tank,
            eos,
            prm,
            gravity,
            t: 0.0,
            step: 0,
            rates,
            xsph: vec![[0.0; 2]; n],
            dissipated: 0.0,
            nl: NeighbourList::default(),
            boundary: built.boundary,
            rates_valid: false,
            dt_first: None,
            last_cfl_ratio: 0.0,
            scratch: vec![0.0; n],
            hs: vec![h; n],
            omega: vec![1.0; n],
            warnings: built.warnings,
            catenary: scene_catenary,
            crossed: vec![false; n],
            isph: None,
            scheme: Some(scheme),
            phases: phases::PhaseTimes::default(),
            verlet: verlet::VerletState::default(),
            kick_work: Vec::new(),
            sort: Default::default(),
        };
        if sim.scene.integrator.scheme() == SchemeName::Isph {
            sim.isph = Some(crate::implicit::state::IsphState::new(
                &sim.scene,
                sim.tank,
                &sim.domain,
            )?);
            for i in 0..sim.parts.n_fluid {
                sim.parts.density[i] = sim.eos.rho0;
            }
        }
        update_pressure(&mut sim.parts, &sim.eos);
        Ok(sim)
    }

    /// One step of at most `dt_cap` (the time to the next output); returns the step taken and
    /// its limiter. The one owner of Δt: the scheme's limit, or the scene's fixed Δt; capped at
    /// the output time (the projection splits a step that would leave a sliver into two equal
    /// ones); a collapse of the adaptive step stops the run with a report.
    pub fn step(&mut self, dt_cap: f64) -> Result<(f64, Limiter)> {
        let mut scheme = self.scheme.take().ok_or(Error::Internal(
            "the simulation has no scheme (a step failed inside the scheme)",
        ))?;
        let t0 = std::time::Instant::now();
        let out = self.step_with(scheme.as_mut(), dt_cap);
        self.phases.step += t0.elapsed();
        self.scheme = Some(scheme);
        out
    }

    fn step_with(&mut self, scheme: &mut dyn Scheme, dt_cap: f64) -> Result<(f64, Limiter)> {
        if self.reorder_due() {
            let t0 = std::time::Instant::now();
            self.reorder_fluid()?;
            self.phases.neighbours += t0.elapsed();
        }
        let (dt_limit, lim_limit) = scheme.dt_limit(self)?;
        let fixed = self.params.fixed_dt;
        let (mut dt, mut lim) = match fixed {
            Some(dt) => (dt, Limiter::Fixed),
            None => (dt_limit, lim_limit),
        };
        if !dt.is_finite() {
            // No criterion applies (a fluid at rest without gravity).
            dt = dt_cap;
            lim = Limiter::Output;
        }
        if dt > dt_cap {
            dt = dt_cap;
            lim = Limiter::Output;
        } else if scheme.split_before_output() && fixed.is_none() && 2.0 * dt > dt_cap {
            dt = 0.5 * dt_cap;
            lim = Limiter::Output;
        }
        if fixed.is_none() && scheme.stops_on_collapse() {
            let first = *self.dt_first.get_or_insert(dt_limit);
            if dt_limit < self.params.dt_collapse * first {
                return Err(Error::Unstable(Box::new(Instability {
                    step: self.step,
                    t: self.t,
                    particles: vec![],
                    quantity: "dt".into(),
                    value: format!(
                        "{dt_limit:.3e} s, below {} × the first step {first:.3e} s (limited by {})",
                        self.params.dt_collapse,
                        lim_limit.as_str()
                    ),
                    cause: "the time step collapsed: accelerations or sound speed blew up".into(),
                })));
            }
        }
        scheme.advance(self, dt)?;
        self.t += dt;
        self.step += 1;
        self.guard()?;
        if self.isph.is_some() {
            self.guard_displacement(dt)?;
        }
        Ok((dt, lim))
    }
}

impl Simulation {
    /// The implicit mode's blow-up guard. It keeps ρ = ρ0, so the density band cannot see a
    /// step that amplifies the velocity; what it must not do is move a particle past its own
    /// kernel support in one step (flow Courant number max|v|Δt/h above κ, the support in h):
    /// the pressure of the step was solved on neighbourhoods the particle has then left.
    fn guard_displacement(&self, dt: f64) -> Result<()> {
        let nf = self.parts.n_fluid;
        let (i, v) = self.parts.velocity[..nf]
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
            .enumerate()
            .fold((0, 0.0f64), |b, (i, v)| if v > b.1 { (i, v) } else { b });
        let support = self.params.kernel.support() * self.prm.h;
        if v * dt > support {
            return Err(Error::Unstable(Box::new(Instability {
                step: self.step,
                t: self.t,
                particles: vec![i],
                quantity: "displacement".into(),
                value: format!(
                    "|v| Δt = {:.3e} m ({v:.3e} m/s × {dt:.3e} s), beyond the kernel support {support:.3e} m",
                    v * dt
                ),
                cause: format!(
                    "the step outran the kernel support (flow Courant number |v|Δt/h = {:.2} > {}): reduce time.dt or time.cfl",
                    v * dt / self.prm.h,
                    self.params.kernel.support()
                ),
            })));
        }
        Ok(())
    }
}

/// The scheme of a scene's `integrator.scheme`.
fn build_scheme(scene: &Scene) -> Box<dyn Scheme> {
    match scene.integrator.scheme() {
        SchemeName::ForwardEuler => Box::new(crate::integrate::ForwardEuler),
        SchemeName::SymplecticEuler => Box::new(crate::integrate::SymplecticEuler),
        SchemeName::Leapfrog => Box::new(crate::integrate::Leapfrog),
        SchemeName::Verlet => Box::new(crate::integrate::Verlet {
            every: scene.integrator.verlet_euler_every(),
        }),
        SchemeName::Isph => {
            let av = scene.physics.artificial_viscosity.is_some();
            let lv = scene.physics.laminar_viscosity.is_some();
            crate::with_kernel!(scene.particles.kernel, k => crate::implicit::build(k, av, lv))
        }
    }
}

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder; no files are written when `None`.
    pub out_dir: Option<PathBuf>,
    /// Override of the scene's end time.
    pub until: Option<f64>,
    /// Stop after this many frames (used to test interrupted runs): the run returns
    /// [`Error::Aborted`] and leaves the MCAP recording unfinished, as a killed process would.
    pub abort_after_frames: Option<usize>,
    /// Write a checkpoint (`checkpoint.json` in the output folder) at the first frame at least
    /// this many simulated seconds after the previous one.
    pub checkpoint_every: Option<f64>,
    /// Go on from this checkpoint (the outputs already in `out_dir` are kept and continued).
    pub resume: Option<checkpoint::Checkpoint>,
    /// Checked after every step: once set (Ctrl-C, SIGTERM), the run finishes the step, writes
    /// a checkpoint, closes its outputs and returns [`Error::Interrupted`].
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Set `stop` after this many steps of this run (tests an interruption at a known step).
    pub stop_after_steps: Option<u64>,
}

/// What a run tells its caller while it goes (the library prints nothing): the CLI shows a
/// progress bar and the warnings, a study may log or ignore them. Called once per output
/// frame, not per step.
pub trait Observer: Send {
    /// A frame was written (or would be, without an output folder): its diagnostics row.
    fn frame(&mut self, _t: f64, _end: f64, _row: &Row) {}
    /// A warning, also kept in [`RunSummary::warnings`].
    fn warning(&mut self, _message: &str) {}
    /// The output folder was opened (after the set-up succeeded): from here on a stop keeps
    /// what was written.
    fn output_opened(&mut self, _dir: &Path) {}
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// What a finished run returns (the library entry point for studies).
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub rows: Vec<Row>,
    /// Fluid particles that ever crossed a wall (0 unless `guard.stop_on_crossing = false`).
    pub penetrations: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub n_fluid: usize,
    pub n_wall: usize,
    pub final_state: Particles<2>,
    pub warnings: Vec<String>,
    /// The implicit mode's counters and timers.
    pub isph: Option<crate::implicit::IsphStats>,
    /// The probes' and gauges' samples.
    pub series: crate::probes::Series,
    /// Wall time per phase of the step loop.
    pub phases: phases::PhaseTimes,
}

/// The probes and gauges of a run and when each samples next.
struct Sensors {
    series: crate::probes::Series,
    every_p: Vec<f64>,
    every_g: Vec<f64>,
    next_p: Vec<f64>,
    next_g: Vec<f64>,
}

impl Sensors {
    fn new(scene: &Scene, frame_every: f64) -> Self {
        Sensors {
            series: crate::probes::Series {
                probes: scene
                    .probes
                    .iter()
                    .map(|p| (p.clone(), Vec::new()))
                    .collect(),
                gauges: scene
                    .gauges
                    .iter()
                    .map(|g| (g.clone(), Vec::new()))
                    .collect(),
            },
            every_p: scene
                .probes
                .iter()
                .map(|p| p.every.unwrap_or(frame_every))
                .collect(),
            every_g: scene
                .gauges
                .iter()
                .map(|g| g.every.unwrap_or(frame_every))
                .collect(),
            next_p: vec![0.0; scene.probes.len()],
            next_g: vec![0.0; scene.gauges.len()],
        }
    }

    /// Sample every probe and gauge whose next sampling time the run has reached (once per
    /// step: a step longer than the interval skips the times it jumped over), recording each
    /// sample to the MCAP.
    fn sample(&mut self, sim: &Simulation, mut writers: Option<&mut Writers>) -> Result<()> {
        let (t, h, dx) = (sim.t, sim.prm.h, sim.params.dx);
        let tol = |e: f64| 1e-9 * e;
        for k in 0..self.next_p.len() {
            if t >= self.next_p[k] - tol(self.every_p[k]) {
                let at = self.series.probes[k].0.position;
                let s = crate::with_kernel!(sim.scene.particles.kernel, kk => crate::probes::sample_probe(&kk, h, &sim.parts, at, t));
                while self.next_p[k] <= t + tol(self.every_p[k]) {
                    self.next_p[k] += self.every_p[k];
                }
                if let Some(m) = writers.as_deref_mut().and_then(|w| w.mcap.as_mut()) {
                    m.probe(k, &s)?;
                }
                self.series.probes[k].1.push(s);
            }
        }
        for k in 0..self.next_g.len() {
            if t >= self.next_g[k] - tol(self.every_g[k]) {
                let spec = &self.series.gauges[k].0;
                let s = crate::with_kernel!(sim.scene.particles.kernel, kk => crate::probes::sample_gauge(&kk, h, dx, &sim.parts, spec, t));
                while self.next_g[k] <= t + tol(self.every_g[k]) {
                    self.next_g[k] += self.every_g[k];
                }
                if let Some(m) = writers.as_deref_mut().and_then(|w| w.mcap.as_mut()) {
                    m.gauge(k, &s)?;
                }
                self.series.gauges[k].1.push(s);
            }
        }
        Ok(())
    }
}

/// The files a run writes into its folder (and a rerun replaces).
fn is_run_output(name: &str) -> bool {
    let numbered = |prefix: &str, ext: &str| {
        name.strip_prefix(prefix)
            .and_then(|r| r.strip_suffix(ext))
            .is_some_and(|m| !m.is_empty())
    };
    matches!(
        name,
        "scene.toml" | "run.mcap" | "diagnostics.csv" | "particles.pvd"
    ) || numbered("frame_", ".vtu")
        || numbered("probe_", ".csv")
        || numbered("gauge_", ".csv")
        || name.ends_with(".tmp")
}

/// How a run ended, written to `status.json` in its folder.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunStatus {
    /// `finished`, `interrupted`, `unstable`, `aborted` or `error`.
    pub status: String,
    pub t: f64,
    pub step: u64,
    pub end: f64,
    /// The report (the error's message), empty when finished.
    pub message: String,
}

struct Writers {
    dir: PathBuf,
    mcap: Option<output::mcap::Recorder>,
    vtk: bool,
    pvd: Vec<(f64, String)>,
}

impl Writers {
    /// Create the folder, remove the outputs a previous run left there (only the files a run
    /// writes: a reused folder must not mix two runs' frames), write the scene as run (with the
    /// end time actually used) and open the recording.
    fn open(
        dir: &Path,
        scene: &Scene,
        end: f64,
        resume: Option<&checkpoint::DriverState>,
    ) -> Result<Self> {
        let io = |e: std::io::Error| Error::Io {
            path: dir.display().to_string(),
            source: e,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        if let Some(driver) = resume {
            return Writers::reopen(dir, scene, driver);
        }
        for entry in std::fs::read_dir(dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            if is_run_output(&name) && path.is_file() {
                std::fs::remove_file(&path).map_err(|e| Error::Io {
                    path: path.display().to_string(),
                    source: e,
                })?;
            }
        }
        let mut as_run = scene.clone();
        as_run.time.end = end;
        let text = toml::to_string(&as_run).map_err(|e| Error::Io {
            path: dir.join("scene.toml").display().to_string(),
            source: std::io::Error::other(format!("the scene could not be written as TOML: {e}")),
        })?;
        output::write_atomic(&dir.join("scene.toml"), text.as_bytes())?;
        let mcap = if scene.output.mcap {
            Some(Self::recorder(&dir.join("run.mcap"), scene)?)
        } else {
            None
        };
        Ok(Writers {
            dir: dir.to_path_buf(),
            mcap,
            vtk: scene.output.vtk,
            pvd: Vec::new(),
        })
    }

    /// A new recording with the scene's probe and gauge channels.
    fn recorder(path: &Path, scene: &Scene) -> Result<output::mcap::Recorder> {
        let probes: Vec<&str> = scene.probes.iter().map(|p| p.name.as_str()).collect();
        let gauges: Vec<&str> = scene.gauges.iter().map(|g| g.name.as_str()).collect();
        output::mcap::Recorder::create(path, &probes, &gauges)
    }

    /// The writers of a resumed run: the recording so far is read back and written again into
    /// a new `run.mcap` (an MCAP file cannot be appended to once finished), then continued; the
    /// VTK series and the CSVs go on from the checkpoint's lists.
    fn reopen(dir: &Path, scene: &Scene, driver: &checkpoint::DriverState) -> Result<Self> {
        let mcap = if scene.output.mcap {
            let path = dir.join("run.mcap");
            let old = if path.exists() {
                Some(output::mcap::read(&path)?)
            } else {
                None
            };
            let mut rec = Self::recorder(&path, scene)?;
            let n = driver.rows.len();
            if let Some(old) = old {
                for (f, r) in old.frames.iter().zip(&old.rows).take(n) {
                    rec.record(f, r)?;
                }
            }
            for (k, (_, samples)) in driver.series.probes.iter().enumerate() {
                for smp in samples {
                    rec.probe(k, smp)?;
                }
            }
            for (k, (_, samples)) in driver.series.gauges.iter().enumerate() {
                for smp in samples {
                    rec.gauge(k, smp)?;
                }
            }
            Some(rec)
        } else {
            None
        };
        Ok(Writers {
            dir: dir.to_path_buf(),
            mcap,
            vtk: scene.output.vtk,
            pvd: driver.pvd.clone(),
        })
    }

    fn frame(&mut self, sim: &Simulation, rows: &[Row]) -> Result<()> {
        let frame = Frame::from_particles(sim.t, sim.step, &sim.parts, &sim.outflow.origin);
        output::write_atomic(
            &self.dir.join("diagnostics.csv"),
            diagnostics::csv_text(rows).as_bytes(),
        )?;
        if let (Some(m), Some(row)) = (self.mcap.as_mut(), rows.last()) {
            m.record(&frame, row)?;
        }
        if self.vtk {
            let name = output::vtk::write_frame(&self.dir, self.pvd.len(), &frame)?;
            self.pvd.push((sim.t, name));
            output::vtk::write_pvd(&self.dir, &self.pvd)?;
        }
        Ok(())
    }

    /// Rewrite each probe's and gauge's CSV (atomically) with the samples so far.
    fn series(&self, series: &crate::probes::Series) -> Result<()> {
        for (spec, rows) in &series.probes {
            output::write_atomic(
                &self.dir.join(format!("probe_{}.csv", spec.name)),
                crate::probes::probe_csv(spec, rows).as_bytes(),
            )?;
        }
        for (spec, rows) in &series.gauges {
            output::write_atomic(
                &self.dir.join(format!("gauge_{}.csv", spec.name)),
                crate::probes::gauge_csv(spec, rows).as_bytes(),
            )?;
        }
        Ok(())
    }

    /// Drop the writers without finishing the MCAP file (an interrupted run).
    fn abandon(self) {
        if let Some(m) = self.mcap {
            m.abandon();
        }
    }

    fn finish(self) -> Result<()> {
        if let Some(m) = self.mcap {
            m.finish()?;
        }
        Ok(())
    }

    /// `status.json`: how the run ended (what `verisph inspect` reports).
    fn status(&self, status: &RunStatus) -> Result<()> {
        let text = serde_json::to_vec_pretty(status).map_err(|e| Error::Io {
            path: self.dir.join("status.json").display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        output::write_atomic(&self.dir.join("status.json"), &text)
    }
}

/// Run a scene to its end time (or `opts.until`), writing outputs when asked.
pub fn run(scene: Scene, opts: &RunOptions) -> Result<RunSummary> {
    run_observed(scene, opts, &mut Silent)
}

/// [`run`], reporting frames and warnings to `observer`.
pub fn run_observed(
    scene: Scene,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary> {
    let start = std::time::Instant::now();
    let end = opts.until.unwrap_or(scene.time.end);
    let every = scene.output.every.unwrap_or(end / 20.0);
    if end / every > crate::scene::MAX_FRAMES {
        return Err(Error::Setting {
            field: "output.every".into(),
            reason: format!(
                "{every} s gives {:.3e} frames to t = {end} s (more than {:e}): choose a longer interval",
                end / every,
                crate::scene::MAX_FRAMES
            ),
        });
    }
    let sim = Simulation::new(scene)?;
    threads::for_particles(sim.parts.len(), move || {
        drive(sim, opts, observer, start, end, every)
    })
}

/// The run loop of [`run_observed`], on the thread [`threads::for_particles`] chose.
fn drive(
    mut sim: Simulation,
    opts: &RunOptions,
    observer: &mut dyn Observer,
    start: std::time::Instant,
    end: f64,
    every: f64,
) -> Result<RunSummary> {
    // The scene as run (its end time), for the checkpoints.
    let mut as_run = sim.scene.clone();
    as_run.time.end = end;
    let scene_toml = toml::to_string(&as_run).unwrap_or_default();
    let resume = opts.resume.as_ref();
    if let Some(cp) = resume {
        cp.restore(&mut sim)?;
    } else {
        for w in &sim.warnings {
            observer.warning(w);
        }
    }
    let mut writers = match &opts.out_dir {
        Some(d) => {
            let w = Writers::open(d, &sim.scene, end, resume.map(|c| &c.driver))?;
            observer.output_opened(d);
            Some(w)
        }
        None => None,
    };
    let mut sensors = Sensors::new(&sim.scene, every);
    let mut rows;
    let mut next;
    let mut dt_min;
    let mut counts: std::collections::BTreeMap<Limiter, u64> = Default::default();
    let mut warned_c0;
    let mut last_checkpoint;
    if let Some(cp) = resume {
        let d = &cp.driver;
        rows = d.rows.clone();
        next = d.next;
        dt_min = d.dt_min.unwrap_or(f64::INFINITY);
        counts.extend(d.counts.iter().copied());
        warned_c0 = d.warned_c0;
        last_checkpoint = d.last_checkpoint;
        sensors.series = d.series.clone();
        sensors.next_p.clone_from(&d.next_probe);
        sensors.next_g.clone_from(&d.next_gauge);
    } else {
        sim.ensure_rates()?;
        rows = vec![sim.checked_diagnostics(0.0)?];
        sensors.sample(&sim, writers.as_mut())?;
        if let Some(w) = writers.as_mut() {
            w.frame(&sim, &rows)?;
            w.series(&sensors.series)?;
        }
        next = every;
        dt_min = f64::INFINITY;
        warned_c0 = false;
        last_checkpoint = 0.0;
    }
    let steps_before = sim.step;
    let result = (|| -> Result<()> {
        while sim.t < end * (1.0 - 1e-12) {
            let target = next.min(end);
            let (dt, lim) = sim.step(target - sim.t)?;
            let left = (end - sim.t) / dt;
            if left > sim.params.max_steps {
                return Err(sim.too_many_steps(dt, lim, end));
            }
            if sim.step == 1 && left > 1e6 {
                let w = format!(
                    "about {left:.2e} steps to t = {end} s at the first Δt = {dt:.3e} s (limited by {}): a long run",
                    lim.as_str()
                );
                observer.warning(&w);
                sim.warnings.push(w);
            }
            let t_diag = std::time::Instant::now();
            sensors.sample(&sim, writers.as_mut())?;
            sim.phases.diagnostics += t_diag.elapsed();
            dt_min = dt_min.min(dt);
            *counts.entry(lim).or_default() += 1;
            let dt_nominal = sim.params.fixed_dt.unwrap_or(dt);
            let at_frame = sim.t >= target - 1e-6 * dt_nominal;
            if at_frame {
                let t_diag = std::time::Instant::now();
                let mut row = sim.checked_diagnostics(dt)?;
                sim.phases.diagnostics += t_diag.elapsed();
                row.dt_min = dt_min;
                row.dt_limiter = counts
                    .iter()
                    .max_by_key(|(_, c)| **c)
                    .map(|(l, _)| l.as_str().to_string())
                    .unwrap_or_default();
                if !warned_c0 && sim.isph.is_none() && row.speed_max > 0.1 * sim.eos.c0 {
                    warned_c0 = true;
                    let w = format!(
                        "t = {:.4}: max|v| = {:.3} m/s exceeds c0/10 = {:.3} m/s; density errors grow as (v/c0)² — consider raising fluid.c0",
                        sim.t, row.speed_max, 0.1 * sim.eos.c0
                    );
                    observer.warning(&w);
                    sim.warnings.push(w);
                }
                rows.push(row);
                dt_min = f64::INFINITY;
                counts.clear();
                next += every;
                if let Some(w) = writers.as_mut() {
                    let t_out = std::time::Instant::now();
                    w.frame(&sim, &rows)?;
                    w.series(&sensors.series)?;
                    sim.phases.output += t_out.elapsed();
                }
                if let Some(row) = rows.last() {
                    observer.frame(sim.t, end, row);
                }
                if opts.abort_after_frames.is_some_and(|n| rows.len() >= n) {
                    return Err(Error::Aborted { frames: rows.len() });
                }
            }
            if opts
                .stop_after_steps
                .is_some_and(|n| sim.step - steps_before >= n)
            {
                if let Some(s) = &opts.stop {
                    s.store(true, std::sync::atomic::Ordering::SeqCst);
                }
            }
            let stop = opts
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst));
            let due = at_frame
                && opts
                    .checkpoint_every
                    .is_some_and(|e| sim.t >= last_checkpoint + e * (1.0 - 1e-9));
            if stop || due {
                let written = match (&opts.out_dir, writers.as_ref()) {
                    (Some(dir), Some(w)) => {
                        last_checkpoint = sim.t;
                        let driver = checkpoint::DriverState {
                            end,
                            every,
                            next,
                            dt_min: dt_min.is_finite().then_some(dt_min),
                            counts: counts.iter().map(|(l, c)| (*l, *c)).collect(),
                            warned_c0,
                            rows: rows.clone(),
                            series: sensors.series.clone(),
                            next_probe: sensors.next_p.clone(),
                            next_gauge: sensors.next_g.clone(),
                            pvd: w.pvd.clone(),
                            last_checkpoint,
                        };
                        checkpoint::Checkpoint::capture(&sim, scene_toml.clone(), driver)
                            .write(dir)?;
                        Some(dir.clone())
                    }
                    _ => None,
                };
                if stop {
                    return Err(Error::Interrupted {
                        t: sim.t,
                        step: sim.step,
                        checkpoint: written.map(|d| d.display().to_string()),
                    });
                }
            }
        }
        Ok(())
    })();
    let status = |name: &str, message: String| RunStatus {
        status: name.into(),
        t: sim.t,
        step: sim.step,
        end,
        message,
    };
    if let Err(e) = result {
        if let Error::Aborted { .. } = e {
            // As a killed process leaves it: the recording's last chunk written, no footer.
            if let Some(w) = writers {
                w.status(&status("aborted", e.to_string()))?;
                w.abandon();
            }
            return Err(e);
        }
        // Keep everything written so far: frames and CSV are complete files; close the MCAP.
        // Best effort: when the stop is itself a write failure (a full disk), these may fail
        // too, and the error to report is the first one.
        if let Some(w) = writers {
            let name = match &e {
                Error::Interrupted { .. } => "interrupted",
                Error::Unstable(_) => "unstable",
                _ => "error",
            };
            let closing = w
                .status(&status(name, e.to_string()))
                .and_then(|_| w.series(&sensors.series))
                .and_then(|_| w.finish());
            if let (Err(c), Error::Interrupted { .. }) = (closing, &e) {
                return Err(c);
            }
        }
        return Err(e);
    }
    if let Some(w) = writers {
        w.status(&status("finished", String::new()))?;
        w.series(&sensors.series)?;
        w.finish()?;
    }
    Ok(RunSummary {
        penetrations: sim.penetrations(),
        steps: sim.step,
        wall_seconds: start.elapsed().as_secs_f64(),
        n_fluid: sim.parts.n_fluid,
        n_wall: sim.parts.len() - sim.parts.n_fluid,
        warnings: sim.warnings.clone(),
        isph: sim.isph.as_ref().map(|s| s.stats.clone()),
        series: sensors.series,
        phases: sim.phases,
        final_state: sim.parts,
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without `output.every` a run writes a row every twentieth of its time span: 21 rows to
    /// t = 0.02 s, the last at the end.
    #[test]
    fn a_run_without_an_output_interval_writes_twenty_rows_after_the_first() {
        let (mut scene, _) = Scene::load("taylor-green", &["time.end=0.02".to_string()]).unwrap();
        scene.output.every = None;
        let s = run(scene, &RunOptions::default()).unwrap();
        let t: Vec<f64> = s.rows.iter().map(|r| r.t).collect();
        println!("{} rows, t = {:?} … {:?}", t.len(), &t[..2], t.last());
        assert_eq!(t.len(), 21);
        assert!(
            (t[1] - 0.001).abs() < 1e-9 && (t[20] - 0.02).abs() < 1e-9,
            "{t:?}"
        );
    }

    /// The implicit guard measures |v| from both components: a particle at 1.01 × support/Δt
    /// along x, along y or along (0.6, 0.8) stops the step; at 0.99 × it does not.
    #[test]
    fn the_displacement_guard_reads_the_speed_from_both_components() {
        let mut s = crate::sim::state::scene_sim("taylor-green", &["integrator.scheme=\"isph\""]);
        let (support, dt) = (s.params.kernel.support() * s.prm.h, 1e-3);
        for dir in [[1.0, 0.0], [0.0, 1.0], [0.6, 0.8]] {
            for (f, stops) in [(1.01, true), (0.99, false)] {
                s.parts.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
                let speed = f * support / dt;
                s.parts.velocity[5] = [speed * dir[0], speed * dir[1]];
                let got = s.guard_displacement(dt);
                assert_eq!(
                    got.is_err(),
                    stops,
                    "direction {dir:?}, {f} × support/Δt: {got:?}"
                );
            }
        }
    }

    /// The implicit mode keeps ρ = ρ0, so only the displacement guard sees a step that
    /// amplifies the flow: Taylor–Green at Δt = 0.2 s (C = Δt U/h = 4) grows from 1 m/s to
    /// 900 m/s in four steps; the guard stops it at the first step whose |v|Δt exceeds the
    /// support κh = 0.1 m, and a step of C = 0.25 runs on.
    #[test]
    fn the_implicit_guard_stops_a_step_that_outruns_the_kernel_support() {
        let load = |dt: &str| {
            let sets = vec![
                "integrator.scheme=\"isph\"".to_string(),
                format!("time.dt={dt}"),
                "output.every=0.2".to_string(),
            ];
            Scene::load("taylor-green", &sets).unwrap().0
        };
        let until = RunOptions {
            until: Some(1.0),
            ..Default::default()
        };
        match run(load("0.2"), &until) {
            Err(Error::Unstable(r)) => {
                println!("{}: {} ({})", r.quantity, r.value, r.cause);
                assert_eq!(r.quantity, "displacement");
                assert!(r.step <= 3, "stopped at step {}", r.step);
                assert!(r.cause.contains("flow Courant number"), "{}", r.cause);
            }
            Ok(s) => panic!(
                "not stopped: max|v| {} m/s at t = 1 s",
                s.rows.last().unwrap().speed_max
            ),
            Err(e) => panic!("{e}"),
        }
        let short = RunOptions {
            until: Some(0.1),
            ..Default::default()
        };
        run(load("0.0125"), &short).unwrap();
    }

    /// A probe and a gauge sampled every 10 ms over 50 ms of a still tank: one sample at t = 0 and one at
    /// the first step at or after each multiple of the interval — six samples, consecutive ones
    /// an interval apart to within one step (C h/c0 = 0.5 ms, h = 1.3 dx = 0.065 m, c0 = 32 m/s).
    #[test]
    fn probes_sample_at_their_own_interval() {
        let sets: Vec<String> = ["particles.dx=0.05", "time.end=0.05"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let (mut scene, _) = Scene::load("hydrostatic-tank", &sets).unwrap();
        scene.probes.push(crate::probes::ProbeSpec {
            name: "p".into(),
            position: [0.25, 0.1],
            every: Some(0.01),
        });
        scene.gauges.push(crate::probes::GaugeSpec {
            name: "g".into(),
            from: [0.25, 0.0],
            to: [0.25, 0.5],
            every: Some(0.01),
        });
        let s = run(scene, &RunOptions::default()).unwrap();
        let probe: Vec<f64> = s.series.probes[0].1.iter().map(|x| x.t).collect();
        let gauge: Vec<f64> = s.series.gauges[0].1.iter().map(|x| x.t).collect();
        // The adaptive step is at most C h/c0 (the sound speed dominates a still tank).
        let dt_max = 0.25 * 0.065 / 32.0 * 1.1;
        for (what, times) in [("probe", probe), ("gauge", gauge)] {
            eprintln!("{what} samples at {times:?}, steps ≤ {dt_max:.2e} s");
            assert_eq!(times.len(), 6, "{what}: {times:?}");
            assert_eq!(times[0], 0.0);
            for w in times.windows(2) {
                let gap = w[1] - w[0];
                assert!((gap - 0.01).abs() <= dt_max + 1e-12, "{what}: {times:?}");
            }
        }
    }

    /// The run warns once when the flow outruns a tenth of the sound speed (density errors
    /// grow as (v/c0)², Monaghan 1994): the dam break's front reaches about 2 m/s, so c0 =
    /// 5 m/s warns and c0 = 40 m/s does not.
    #[test]
    fn the_sound_speed_warning_fires_above_a_tenth_of_c0() {
        let warnings = |c0: &str| {
            let sets: Vec<String> = ["particles.dx=0.02", "time.end=0.25", c0]
                .iter()
                .map(|s| s.to_string())
                .collect();
            let (scene, _) = Scene::load("dam-break", &sets).unwrap();
            let s = run(scene, &RunOptions::default()).unwrap();
            // The step counter advances once per step: the last row's step is the run's count.
            assert!(s.steps > 100, "{} steps", s.steps);
            assert_eq!(s.rows.last().map(|r| r.step), Some(s.steps));
            let speed = s.rows.iter().map(|r| r.speed_max).fold(0.0, f64::max);
            let n = s
                .warnings
                .iter()
                .filter(|w| w.contains("exceeds c0/10"))
                .count();
            // A run of a few thousand steps is not "a long run" (the driver warns above 1e6).
            assert!(
                !s.warnings.iter().any(|w| w.contains("a long run")),
                "{:?}",
                s.warnings
            );
            (n, speed)
        };
        let (slow_c0, v1) = warnings("fluid.c0=5.0");
        let (fast_c0, v2) = warnings("fluid.c0=40.0");
        eprintln!(
            "max|v| {v1:.2} m/s at c0 = 5: {slow_c0} warning(s); {v2:.2} m/s at c0 = 40: {fast_c0}"
        );
        assert!(v1 > 0.5 && v2 < 4.0, "{v1} {v2}");
        assert_eq!((slow_c0, fast_c0), (1, 0));
    }

    /// `checkpoint_every = 0.02` over frames every 5 ms to t = 0.05 s: checkpoints at the frames
    /// of t = 0.02 and 0.04 (the first frame at least the interval after the previous one), so
    /// the one left on disk is t = 0.04's, not the last frame's.
    #[test]
    fn periodic_checkpoints_are_written_at_their_interval() {
        let dir = std::env::temp_dir().join(format!("verisph-periodic-cp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (scene, _) = Scene::load("dam-break", &["particles.dx=0.02".to_string()]).unwrap();
        let opts = RunOptions {
            out_dir: Some(dir.clone()),
            until: Some(0.05),
            checkpoint_every: Some(0.02),
            ..Default::default()
        };
        run(scene, &opts).unwrap();
        let cp = checkpoint::Checkpoint::read(&dir).unwrap();
        // The finished run closed its recording (`Writers::finish`).
        let recording = output::mcap::read(&dir.join("run.mcap")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(recording.complete, "the finished run's MCAP has no footer");
        println!(
            "checkpoint at t = {} (last_checkpoint {})",
            cp.t, cp.driver.last_checkpoint
        );
        assert!((cp.t - 0.04).abs() < 1e-9, "{}", cp.t);
        assert_eq!(cp.driver.last_checkpoint, cp.t);
    }

    /// An observer that keeps the warnings.
    struct Warnings(Vec<String>);
    impl Observer for Warnings {
        fn warning(&mut self, m: &str) {
            self.0.push(m.to_string());
        }
    }

    /// The dam break at dx = 0.02 run to `until` and stopped after its first step, so that a
    /// driver that let a run through would stop there (Interrupted), not run for hours.
    fn one_step_to(until: f64) -> (Result<RunSummary>, Vec<String>) {
        let (scene, _) = Scene::load("dam-break", &["particles.dx=0.02".to_string()]).unwrap();
        let opts = RunOptions {
            until: Some(until),
            stop: Some(Default::default()),
            stop_after_steps: Some(1),
            ..Default::default()
        };
        let mut w = Warnings(Vec::new());
        let r = run_observed(scene, &opts, &mut w);
        (r, w.0)
    }

    /// The driver checks `--until` itself (the scene's load checks only time.end): frames every
    /// 5 ms to t = 1e5 s are 2e7 frames, refused naming output.every before any step.
    #[test]
    fn the_driver_refuses_too_many_frames_to_until() {
        match one_step_to(1e5) {
            (Err(Error::Setting { field, reason }), _) => {
                println!("refused: {field}: {reason}");
                assert_eq!(field, "output.every");
                assert!(reason.contains("2.000e7 frames"), "{reason}");
            }
            (r, _) => panic!("not refused: {:?}", r.map(|s| s.steps)),
        }
    }

    /// To t = 1e3 s (2e5 frames, allowed) the first Δt (~1e-4 s) leaves ~1e7 steps: the driver
    /// warns "a long run" once (above 1e6 steps; a short run does not warn, see
    /// `the_sound_speed_warning_fires_above_a_tenth_of_c0`).
    #[test]
    fn the_driver_warns_of_a_long_run() {
        let (r, warnings) = one_step_to(1e3);
        assert!(
            matches!(r, Err(Error::Interrupted { step: 1, .. })),
            "{:?}",
            r.err()
        );
        let long: Vec<&String> = warnings
            .iter()
            .filter(|w| w.contains("a long run"))
            .collect();
        println!("{long:?}");
        assert_eq!(long.len(), 1, "{warnings:?}");
    }

    /// An implicit run whose flow-limited Δt leaves more steps than guard.max_steps stops with
    /// a report naming the implicit mode's criterion, C h/|v|max, not the sound speed (which
    /// the implicit mode does not use).
    #[test]
    fn too_many_implicit_steps_name_the_flow_criterion() {
        let sets = [
            "integrator.scheme=\"isph\"",
            "guard.max_steps=5",
            "time.end=10.0",
            "output.every=1.0",
        ]
        .map(String::from);
        // Taylor–Green at U = 1 m/s, h = 0.05 m: Δt = 0.25 h/U = 12.5 ms, 800 steps to 10 s.
        let scene = Scene::load("taylor-green", &sets).unwrap().0;
        match run(scene, &RunOptions::default()) {
            Err(Error::Unstable(i)) => {
                println!("{}: {}; {}", i.quantity, i.value, i.cause);
                assert_eq!(i.quantity, "dt");
                assert!(i.value.contains("limited by cfl"), "{}", i.value);
                assert!(i.cause.contains("flow criterion"), "{}", i.cause);
                assert!(!i.cause.contains("c0"), "{}", i.cause);
            }
            r => panic!("not stopped: {:?}", r.map(|s| s.steps)),
        }
    }

    /// The explicit mode's Courant criterion is the sound speed's, C h/(c0 + |v|max); and a
    /// step cut short by the output interval is reported as that, not as a criterion.
    #[test]
    fn too_many_explicit_steps_name_the_sound_speed_or_the_output_interval() {
        let stop = |extra: &[&str]| {
            let mut sets = vec!["guard.max_steps=5".to_string(), "time.end=1.0".to_string()];
            sets.extend(extra.iter().map(|s| s.to_string()));
            let scene = Scene::load("dam-break", &sets).unwrap().0;
            match run(scene, &RunOptions::default()) {
                Err(Error::Unstable(i)) => {
                    println!("{}: {}; {}", i.quantity, i.value, i.cause);
                    (i.value, i.cause)
                }
                r => panic!("not stopped: {:?}", r.map(|s| s.steps)),
            }
        };
        let (value, cause) = stop(&[]);
        assert!(value.contains("limited by cfl"), "{value}");
        assert!(cause.contains("sound-speed criterion"), "{cause}");
        let (value, cause) = stop(&["output.every=1e-5"]);
        assert!(value.contains("limited by output"), "{value}");
        assert!(cause.contains("output.every = 0.00001 s"), "{cause}");
    }
}
