//! The `verisph` command line.

#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod cli_progress;

use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use verisph::verify;

/// Counts heap bytes for the measurements that report memory (`verisph study`).
#[global_allocator]
static ALLOC: verisph::alloc_stats::CountingAlloc = verisph::alloc_stats::CountingAlloc;

#[derive(Parser)]
#[command(
    name = "verisph",
    version,
    about = "A verification-first SPH research toolkit"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum StudyAction {
    /// Combine the output folders of a sharded study into one study.csv, study.md and plots.
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder (default: the first folder's parent).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Run the verification cases of verification/*.toml and print a table (or JSON).
    Verify {
        /// Print one JSON document instead of the table.
        #[arg(long)]
        json: bool,
        /// Run the full-resolution versions of the cases that have one.
        #[arg(long)]
        full: bool,
        /// List the cases (name, check, quantity) without running them.
        #[arg(long)]
        list: bool,
        /// Run only the cases whose name contains one of these strings.
        names: Vec<String>,
    },
    /// List the kernels and their support radii.
    Kernels,
    /// List the wall models: equations and reference, how each acts, where it applies (box,
    /// catenary, implicit mode) and its table (a Markdown table).
    Boundaries,
    /// Run a scene (a built-in name or a TOML file; default: the dam break in the n = 36 catenary well, scene catenary-n36).
    Run {
        /// Built-in scene name or path to a scene file.
        scene: Option<String>,
        /// Output folder (default out/<scene>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// End time, overriding the scene's time.end.
        #[arg(long)]
        until: Option<f64>,
        /// Override any scene value, e.g. --set fluid.c0=40 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Write nothing (diagnostics are still printed).
        #[arg(long)]
        no_output: bool,
        /// Exit after this many frames without finishing the recording (tests interrupted runs).
        #[arg(long, hide = true)]
        abort_after_frames: Option<usize>,
        /// Write a checkpoint (checkpoint.json in the output folder) every T simulated seconds
        /// (at the first frame after each T); Ctrl-C and SIGTERM always write one.
        #[arg(long, value_name = "T")]
        checkpoint_every: Option<f64>,
        /// Go on from the checkpoint in this run folder (the scene is the checkpoint's; a
        /// scene given too, or --set, must not differ from it).
        #[arg(long, value_name = "DIR")]
        resume: Option<PathBuf>,
        /// Stop as Ctrl-C would after this many steps (tests interruption and resume).
        #[arg(long, hide = true)]
        stop_after_steps: Option<u64>,
    },
    /// List the built-in scenes.
    Scenes,
    /// Run one scene with every applicable boundary model; write a Markdown and CSV table.
    CompareBoundaries {
        /// Built-in scene name or path to a scene file (default: the dam break in the n = 36 catenary well, scene catenary-n36).
        scene: Option<String>,
        /// Output folder (default out/compare-boundaries/<scene>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// End time, overriding the scene's.
        #[arg(long)]
        until: Option<f64>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Run one scene with each explicit scheme (forward Euler, symplectic Euler, leapfrog,
    /// Verlet) and the implicit mode (ISPH) at the same resolution: a table (Markdown, CSV)
    /// and the time series side by side (PNG).
    Compare {
        /// Built-in scene name or path to a scene file (default: the n = 36 well).
        scene: Option<String>,
        /// Output folder (default out/compare/<scene>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// End time, overriding the scene's.
        #[arg(long)]
        until: Option<f64>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// The Buchner 2002 dam break (scene buchner): run it, plot its wall probes against the
    /// experiment's digitisations and the peer SPH codes at sensor P1 (PNG), print the impact
    /// time, plateau and noise against the experiment's and the P1 figures against their bands
    /// (the cases of verification/validation.toml).
    Buchner {
        /// Full resolution, H/dx = 60 (default: the CI size, H/20).
        #[arg(long)]
        full: bool,
        /// Output folder (default out/buchner/).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Run a sweep declared in a study file (a built-in name such as explicit-vs-implicit-tank,
    /// or a path): error against the reference, wall time, particle-steps/s, peak heap and
    /// stability of every run; writes study.csv, study.md, pareto.png and convergence.png.
    /// `verisph study merge DIR...` combines the outputs of `--shard` runs.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Study {
        #[command(subcommand)]
        action: Option<StudyAction>,
        /// The study (built-in name or file).
        #[arg(required = true)]
        file: Option<String>,
        /// Run only the K-th of N disjoint parts (the runs whose index is K mod N), e.g. 0/3.
        #[arg(long, value_name = "K/N")]
        shard: Option<verisph::study::Shard>,
        /// Output folder (default out/study/<name>/, or .../shard-K-of-N/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// List the built-in studies and the runs of FILE without running them.
        #[arg(long)]
        list: bool,
    },
    /// Regenerate the dissertation's figures (paper/figures/*.toml) as PNG, SVG and the CSV of
    /// the data plotted, into paper/out/ (see paper/README.md for the index).
    Paper {
        /// Make only these figure numbers (repeatable, e.g. --fig 8 --fig 35).
        #[arg(long = "fig", value_name = "N")]
        figs: Vec<u32>,
        /// Coarse and short runs (dx = 0.05 m, to 0.15 s): a first look in seconds; the test
        /// runs this.
        #[arg(long)]
        quick: bool,
        /// Output folder (default paper/out/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the index paper/README.md from the figure definitions instead (no runs).
        #[arg(long)]
        index: bool,
    },
    /// One self-contained HTML page (images embedded): every verification case grouped by
    /// family, the dissertation's figures and the errata.
    Report {
        /// Only the cases whose name contains one of these strings (all when none).
        names: Vec<String>,
        /// The full-resolution versions of the cases that have one.
        #[arg(long)]
        full: bool,
        /// The figures from the coarse, short runs of `verisph paper --quick`.
        #[arg(long)]
        quick: bool,
        /// Output file (default out/report.html; its figures go to report-figures/ beside it).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write paper/errata.md: the printed equations the verification cases refute, with what
    /// each case measures now (the cases of paper/errata.toml are run).
    Errata {
        /// Output file (default paper/errata.md).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print what an MCAP recording holds (frames, diagnostics, whether it is complete).
    Inspect {
        /// A run folder or a run.mcap file.
        path: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify {
            json,
            full,
            list,
            names,
        } => run_verify(json, full, list, &names),
        Command::Paper {
            figs,
            quick,
            out,
            index,
        } => {
            if index {
                run_index()
            } else {
                run_paper(&figs, quick, out)
            }
        }
        Command::Errata { out } => run_errata(out),
        Command::Report {
            names,
            full,
            quick,
            out,
        } => run_report(&names, full, quick, out),
        Command::Run {
            scene,
            out,
            until,
            sets,
            no_output,
            abort_after_frames,
            checkpoint_every,
            resume,
            stop_after_steps,
        } => run_scene(RunArgs {
            scene: scene.as_deref(),
            out,
            until,
            sets: &sets,
            no_output,
            abort_after_frames,
            checkpoint_every,
            resume,
            stop_after_steps,
        }),
        Command::Scenes => {
            for (name, text) in verisph::scene::BUILTIN {
                let desc = text
                    .lines()
                    .find_map(|l| l.strip_prefix("description = "))
                    .unwrap_or("")
                    .trim_matches('"');
                let mark = if *name == verisph::scene::DEFAULT_SCENE {
                    " (default)"
                } else {
                    ""
                };
                println!("{name:<20} {desc}{mark}");
            }
            ExitCode::SUCCESS
        }
        Command::Inspect { path } => inspect(&path),
        Command::Study {
            action,
            file,
            shard,
            out,
            list,
        } => study(action, file, shard, out, list),
        Command::Buchner { full, out, sets } => {
            let mut all = Vec::new();
            if full {
                all.push("particles.dx=0.01".to_string()); // H/60
            }
            all.extend(sets);
            let scene = match verisph::scene::Scene::load("buchner", &all) {
                Ok((s, _)) => s,
                Err(e) => {
                    eprintln!("verisph buchner: {e}");
                    return ExitCode::from(2);
                }
            };
            let dir = out.unwrap_or_else(|| PathBuf::from("out/buchner"));
            match verisph::validation::buchner(scene, &dir) {
                Ok(r) => {
                    println!("Buchner 2002, {} fluid particles, {} steps (T = t√(g/H), p in ρ0gH; plateau over T in [3, 5.5])", r.n_fluid, r.steps);
                    println!("| | impact T (p > 0.2) | plateau mean | plateau noise | p max |");
                    println!("|---|---|---|---|---|");
                    for (name, f) in [
                        ("SPH probe", &r.sph),
                        ("experiment (PySPH digitisation)", &r.experiment),
                    ] {
                        println!(
                            "| {name} | {:.2} | {:.3} | {:.3} | {:.2} |",
                            f.impact, f.plateau, f.noise, f.p_max
                        );
                    }
                    if let Some((p, t)) = r.wall_peak {
                        println!("secondary peak of the `wall` probe (T in [5.5, 7]): {p:.3} at T = {t:.2}");
                    }
                    if let Some((mine, bands)) = &r.p1 {
                        println!();
                        println!("Sensor P1 (0.160 m) against the experiment and the peer SPH results there (the bands of verification/validation.toml):");
                        println!("| figure | verisph | band [min, max] | inside | from |");
                        println!("|---|---|---|---|---|");
                        for (k, b) in bands.iter().enumerate() {
                            let inside = mine[k] >= b.lo && mine[k] <= b.hi;
                            println!(
                                "| {} | {:.3} | [{:.3}, {:.3}] | {} | {}{} |",
                                verisph::validation::P1_FIGURES[k],
                                mine[k],
                                b.lo,
                                b.hi,
                                if inside { "yes" } else { "NO" },
                                b.listed.join(", "),
                                b.allowance
                            );
                        }
                    }
                    eprintln!(
                        "written: {} (and the run in {})",
                        r.plot.display(),
                        dir.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("verisph buchner: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::CompareBoundaries {
            scene,
            out,
            until,
            sets,
        } => {
            if let Some(t) = until.filter(|t| !(t.is_finite() && *t > 0.0)) {
                eprintln!("verisph compare-boundaries: --until {t}: the end time must be a positive number");
                return ExitCode::from(2);
            }
            let name = scene.unwrap_or_else(|| verisph::scene::DEFAULT_SCENE.to_string());
            let (base, source) = match verisph::scene::Scene::load(&name, &sets) {
                Ok(loaded) => loaded,
                Err(e) => {
                    eprintln!("verisph compare-boundaries: {e}");
                    return ExitCode::from(2);
                }
            };
            let dir = out.unwrap_or_else(|| default_dir("out/compare-boundaries", &name));
            if let Err(e) = writable_dir(&dir) {
                eprintln!("verisph compare-boundaries: {e}");
                return ExitCode::from(2);
            }
            let geometry = base.boundary.geometry;
            let result = verisph::compare::compare_boundaries(&base, &source, until, &mut |r| {
                eprintln!(
                    "{:<24} {:<36} penetrations {:>5}  {:.3} ms/step",
                    r.model, r.status, r.penetrations, r.cost_ms_per_step
                )
            });
            match result {
                Ok(rows) => {
                    if let Err(e) = verisph::compare::write(&dir, &base, &rows, geometry) {
                        eprintln!("verisph compare-boundaries: {e}");
                        return ExitCode::from(2);
                    }
                    print!("{}", verisph::compare::markdown(&name, &rows, geometry));
                    eprintln!(
                        "written: {}/boundaries.md and boundaries.csv",
                        dir.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("verisph compare-boundaries: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Compare {
            scene,
            out,
            until,
            sets,
        } => {
            if let Some(t) = until.filter(|t| !(t.is_finite() && *t > 0.0)) {
                eprintln!("verisph compare: --until {t}: the end time must be a positive number");
                return ExitCode::from(2);
            }
            let name = scene.unwrap_or_else(|| verisph::scene::DEFAULT_SCENE.to_string());
            let (base, source) = match verisph::scene::Scene::load(&name, &sets) {
                Ok(loaded) => loaded,
                Err(e) => {
                    eprintln!("verisph compare: {e}");
                    return ExitCode::from(2);
                }
            };
            let dir = out.unwrap_or_else(|| default_dir("out/compare", &name));
            if let Err(e) = writable_dir(&dir) {
                eprintln!("verisph compare: {e}");
                return ExitCode::from(2);
            }
            let result = verisph::schemes::compare(&base, &source, until, &mut |r| {
                eprintln!(
                    "{:<14} {:<40} {:>7} steps  {:.2} s",
                    r.scheme, r.status, r.steps, r.wall_seconds
                )
            });
            match result {
                Ok((rows, walls)) => {
                    if let Err(e) = verisph::schemes::write(&dir, &base, &walls, &rows) {
                        eprintln!("verisph compare: {e}");
                        return ExitCode::from(2);
                    }
                    print!("{}", verisph::schemes::markdown(&name, &walls, &rows));
                    eprintln!(
                        "written: {}/schemes.md, schemes.csv and schemes.png",
                        dir.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("verisph compare: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Boundaries => {
            print!("{}", verisph::boundary::registry::describe());
            ExitCode::SUCCESS
        }
        Command::Kernels => {
            for k in verisph::kernel::KernelName::ALL {
                println!("{:<16} support {}h", k.as_str(), k.support());
            }
            ExitCode::SUCCESS
        }
    }
}

/// out/<command>/<scene file stem or name>.
fn default_dir(root: &str, name: &str) -> PathBuf {
    PathBuf::from(root).join(
        std::path::Path::new(name)
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or(name.to_string()),
    )
}

/// Create the output folder and check that a file can be written there, before any run.
fn writable_dir(dir: &std::path::Path) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("--out {}: cannot create the folder: {e}", dir.display()))?;
    let probe = dir.join(".verisph-write-test");
    std::fs::write(&probe, b"")
        .and_then(|_| std::fs::remove_file(&probe))
        .map_err(|e| format!("--out {}: cannot write there: {e}", dir.display()))
}

fn run_verify(json: bool, full: bool, list: bool, names: &[String]) -> ExitCode {
    let cases = match verify::all_cases().and_then(|c| verify::select(c, names)) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("verisph verify: {e}");
            return ExitCode::from(2);
        }
    };
    if list {
        for c in &cases {
            println!("{:<58} {:<34} {}", c.name, c.spec.check, c.spec.quantity);
        }
        return ExitCode::SUCCESS;
    }
    let start = std::time::Instant::now();
    let report = if json {
        verify::run_cases(&cases, full, |_| {})
    } else {
        println!("{}", verify::table_header());
        verify::run_cases(&cases, full, |r| {
            println!("{}", verify::format_row(r));
            let _ = std::io::stdout().flush();
        })
    };
    if json {
        match serde_json::to_string_pretty(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("verisph verify: cannot serialise the report: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        println!(
            "\n{} passed, {} failed ({} cases, {:.1} s{})",
            report.passed,
            report.failed,
            report.cases.len(),
            start.elapsed().as_secs_f64(),
            if full { ", full resolution" } else { "" }
        );
    }
    if report.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

struct RunArgs<'a> {
    scene: Option<&'a str>,
    out: Option<PathBuf>,
    until: Option<f64>,
    sets: &'a [String],
    no_output: bool,
    abort_after_frames: Option<usize>,
    checkpoint_every: Option<f64>,
    resume: Option<PathBuf>,
    stop_after_steps: Option<u64>,
}

/// The scene and checkpoint of `--resume DIR`: the checkpoint's scene, refused when a scene
/// named too (or `--set`) differs from it, or when --until or --out would change the run.
fn resume_scene(
    dir: &std::path::Path,
    a: &RunArgs,
) -> Result<(verisph::scene::Scene, verisph::sim::checkpoint::Checkpoint), String> {
    use verisph::sim::checkpoint::{scene_differences, Checkpoint, FILE};
    let cp = Checkpoint::read(dir).map_err(|e| e.to_string())?;
    let source = verisph::scene::Source {
        file: dir.join(FILE).display().to_string(),
        text: cp.scene.clone(),
    };
    let given = match a.scene {
        Some(name) => Some(
            verisph::scene::Scene::load(name, a.sets)
                .map_err(|e| e.to_string())?
                .0,
        ),
        None if !a.sets.is_empty() => {
            Some(verisph::scene::Scene::parse(&source, a.sets).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    if let Some(mut g) = given {
        g.time.end = cp.driver.end;
        let text = toml::to_string(&g).unwrap_or_default();
        let diff = scene_differences(&cp.scene, &text);
        if !diff.is_empty() {
            return Err(format!(
                "--resume {}: the scene differs from the checkpoint's ({}); resume with the checkpoint's scene (no SCENE, no --set) or start a new run",
                dir.display(),
                diff.join("; ")
            ));
        }
    }
    if let Some(t) = a.until {
        if t != cp.driver.end {
            return Err(format!("--resume {}: --until {t} differs from the checkpoint's end time {} (the output cadence depends on it)", dir.display(), cp.driver.end));
        }
    }
    if a.out.as_deref().is_some_and(|o| o != dir) || a.no_output {
        return Err(format!("--resume {}: a resumed run continues the outputs in its own folder (no --out, no --no-output)", dir.display()));
    }
    let scene = verisph::scene::Scene::parse(&source, &[]).map_err(|e| e.to_string())?;
    Ok((scene, cp))
}

fn run_scene(a: RunArgs) -> ExitCode {
    let name = a.scene.unwrap_or(verisph::scene::DEFAULT_SCENE);
    let mut resume = None;
    let scene = if let Some(dir) = &a.resume {
        match resume_scene(dir, &a) {
            Ok((s, cp)) => {
                resume = Some(cp);
                s
            }
            Err(e) => {
                eprintln!("verisph run: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        match verisph::scene::Scene::load(name, a.sets) {
            Ok((s, _)) => s,
            Err(e) => {
                eprintln!("verisph run: {e}");
                return ExitCode::from(2);
            }
        }
    };
    let until = if resume.is_some() { None } else { a.until };
    if let Some(t) = until {
        if !(t.is_finite() && t > 0.0) {
            eprintln!("verisph run: --until {t}: the end time must be a positive number");
            return ExitCode::from(2);
        }
    }
    if let Some(t) = a.checkpoint_every {
        if !(t.is_finite() && t > 0.0) {
            eprintln!(
                "verisph run: --checkpoint-every {t}: needs a positive number of simulated seconds"
            );
            return ExitCode::from(2);
        }
    }
    let out_dir = match &a.resume {
        Some(d) => Some(d.clone()),
        None => (!a.no_output).then(|| {
            a.out
                .clone()
                .unwrap_or_else(|| PathBuf::from("out").join(&scene.name))
        }),
    };
    if let Some(d) = &out_dir {
        if let Err(e) = writable_dir(d) {
            eprintln!("verisph run: {e}");
            return ExitCode::from(2);
        }
    }
    // Ctrl-C and SIGTERM (installed explicitly, also when SIGINT was inherited as ignored):
    // the run finishes its step, writes a checkpoint and closes its outputs.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }) {
            eprintln!("warning: no Ctrl-C handler ({e}): an interrupted run will not checkpoint");
        }
    }
    let opts = verisph::sim::RunOptions {
        out_dir: out_dir.clone(),
        until,
        abort_after_frames: a.abort_after_frames,
        checkpoint_every: a.checkpoint_every,
        resume,
        stop: Some(stop),
        stop_after_steps: a.stop_after_steps,
    };
    let estimate = scene.estimated_particles();
    eprintln!(
        "verisph run: scene {} ({}), kernel {}, integrator {:?}, boundary {}, end t = {}; at most ~{:.0} particles, ~{:.0} MB by the estimate",
        scene.name,
        scene.description,
        scene.particles.kernel,
        scene.integrator.scheme(),
        scene.boundary_name(),
        until.unwrap_or(scene.time.end),
        estimate,
        scene.estimated_bytes(estimate) / 1e6
    );
    let end = until.unwrap_or(scene.time.end);
    let mut progress = cli_progress::Progress::new(end);
    let result = verisph::sim::run_observed(scene, &opts, &mut progress);
    progress.finish();
    match result {
        Ok(s) => {
            let last = s.rows.last();
            eprintln!(
                "done: {} fluid + {} wall particles, {} steps in {:.1} s ({:.2} M particle-steps/s, {:.2} M fluid particle-steps/s){}",
                s.n_fluid,
                s.n_wall,
                s.steps,
                s.wall_seconds,
                (s.n_fluid + s.n_wall) as f64 * s.steps as f64 / s.wall_seconds / 1e6,
                s.n_fluid as f64 * s.steps as f64 / s.wall_seconds / 1e6,
                out_dir.map(|d| format!("; output in {}", d.display())).unwrap_or_default()
            );
            eprintln!("time per phase: {}", s.phases.summary());
            if let Some(r) = last {
                eprintln!(
                    "final: t = {:.5} s, E_total = {:.6e} J (E_kin {:.4e}, dissipated {:.4e}), front_x = {:.4} m, max|v| = {:.4} m/s",
                    r.t, r.total_energy, r.kinetic_energy, r.dissipated_energy, r.front_x, r.speed_max
                );
                if r.removed > 0.0 {
                    eprintln!(
                        "open top: {} fluid particles removed above the tank, carrying {:.4e} kg and {:.4e} J (both in the ledger: mass + outflow = {:.6e} kg)",
                        r.removed, r.outflow_mass, r.outflow_energy, r.mass + r.outflow_mass
                    );
                }
            }
            if let Some(st) = &s.isph {
                eprintln!(
                    "implicit mode: {} solves, {} iterations, max true residual {:.2e}, {} LU factorisations (symbolic reused {}×, {} lagged-LU fallbacks, {} pair solves), max volume change {:.3e} interior / {:.3e} all fluid, max shift {:.3} h ({} capped), {} pinned, {} active-set passes ({} steps unfinished), {} put back at walls; time assembly {:.2} s, solve {:.2} s, rest {:.2} s",
                    st.solves, st.iterations, st.max_residual, st.factorisations, st.symbolic_reused, st.lagged_fallbacks, st.pair_solves, st.max_volume_change, st.max_total_volume_change, st.max_shift, st.shift_capped, st.pinned, st.active_set_passes, st.active_set_unfinished, st.reflected, st.assembly_seconds, st.solve_seconds, st.other_seconds
                );
                if !st.last_history.is_empty() {
                    let h: Vec<String> =
                        st.last_history.iter().map(|r| format!("{r:.1e}")).collect();
                    eprintln!(
                        "last iterative solve, true relative residual every {} iterations: {}",
                        verisph::implicit::HISTORY_EVERY,
                        h.join(" → ")
                    );
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("verisph run: {e}");
            match (&progress.opened, out_dir) {
                (Some(d), _) => eprintln!(
                    "everything written up to the stop is kept in {}",
                    d.display()
                ),
                (None, Some(d)) => eprintln!(
                    "nothing was written to {} (the run stopped before its output opened)",
                    d.display()
                ),
                (None, None) => {}
            }
            match e {
                verisph::Error::Aborted { .. } => return ExitCode::from(3),
                verisph::Error::Interrupted { .. } => return ExitCode::from(130),
                // The scene's blocks could not be built: bad input, like a loader error.
                verisph::Error::Block { .. } | verisph::Error::Setting { .. } => {
                    return ExitCode::from(2)
                }
                _ => {}
            }
            ExitCode::FAILURE
        }
    }
}

fn inspect(path: &std::path::Path) -> ExitCode {
    let (dir, file) = if path.is_dir() {
        (Some(path.to_path_buf()), path.join("run.mcap"))
    } else {
        (None, path.to_path_buf())
    };
    match verisph::output::mcap::read(&file) {
        Ok(r) => {
            println!(
                "{}: {} frames, {} diagnostics rows, recording {}",
                file.display(),
                r.frames.len(),
                r.rows.len(),
                if r.complete {
                    "complete".to_string()
                } else {
                    format!(
                        "unfinished (the process was killed; recovered the complete chunks: {})",
                        r.error.clone().unwrap_or_default()
                    )
                }
            );
            if let Some(d) = &dir {
                if let Ok(text) = std::fs::read_to_string(d.join("scene.toml")) {
                    if let Ok(scene) = toml::from_str::<verisph::scene::Scene>(&text) {
                        println!(
                            "scene {} ({}), {} scheme, {} walls, end t = {} s",
                            scene.name,
                            scene.description,
                            format!("{:?}", scene.integrator.scheme()).to_lowercase(),
                            scene.boundary_name(),
                            scene.time.end
                        );
                    }
                }
            }
            if let (Some(f), Some(l)) = (r.frames.first(), r.frames.last()) {
                let fluid = l.kind.iter().filter(|k| **k == 0).count();
                println!(
                    "t from {} to {} s (step {}), {} particles per frame ({fluid} fluid)",
                    f.t,
                    l.t,
                    l.step,
                    l.x.len()
                );
            }
            if !r.rows.is_empty() {
                let range = |f: fn(&verisph::diagnostics::Row) -> f64| {
                    r.rows
                        .iter()
                        .map(f)
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                            (a.min(v), b.max(v))
                        })
                };
                let (e0, e1) = range(|r| r.total_energy);
                let (_, v) = range(|r| r.speed_max);
                let (_, de) = range(|r| r.density_error_max);
                let (p0, p1) = (range(|r| r.pressure_min).0, range(|r| r.pressure_max).1);
                println!("E_total in [{e0:.6e}, {e1:.6e}] J, max|v| ≤ {v:.4} m/s, density error ≤ {:.3} %, P in [{p0:.4e}, {p1:.4e}] Pa", 100.0 * de);
            }
            if let Some(d) = &dir {
                let status = std::fs::read(d.join("status.json"))
                    .ok()
                    .and_then(|b| serde_json::from_slice::<verisph::sim::RunStatus>(&b).ok());
                let checkpoint = verisph::sim::checkpoint::Checkpoint::read(d).ok();
                match (&status, r.complete) {
                    (Some(s), _) if s.status == "finished" => {
                        println!("finished at t = {} s, step {}", s.t, s.step)
                    }
                    (Some(s), _) => println!(
                        "{} at t = {} s, step {} (end {} s): {}",
                        s.status, s.t, s.step, s.end, s.message
                    ),
                    (None, false) => println!("killed before it could record how it ended"),
                    (None, true) => {
                        println!("no status.json (a run before 2026-12-15 or written elsewhere)")
                    }
                }
                match checkpoint {
                    Some(cp) if status.as_ref().is_none_or(|s| s.status != "finished") => println!(
                        "resumable: checkpoint at t = {} s, step {}: verisph run --resume {}",
                        cp.t,
                        cp.step,
                        d.display()
                    ),
                    Some(cp) => println!("checkpoint at t = {} s (the run has finished since)", cp.t),
                    None => println!("not resumable (no checkpoint.json; write one with --checkpoint-every T, or Ctrl-C)"),
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("verisph inspect: {e}");
            ExitCode::from(2)
        }
    }
}

fn run_paper(figs: &[u32], quick: bool, out: Option<PathBuf>) -> ExitCode {
    let out = out.unwrap_or_else(|| PathBuf::from("paper/out"));
    if let Err(e) = writable_dir(&out) {
        eprintln!("verisph paper: {e}");
        return ExitCode::from(2);
    }
    let start = std::time::Instant::now();
    match verisph::paper::make(figs, quick, &out, |m| eprintln!("{m}")) {
        Ok(made) => {
            println!(
                "{} figures in {} ({:.1} s{}): PNG, SVG and the CSV of the plotted data; index in paper/README.md",
                made.len(),
                out.display(),
                start.elapsed().as_secs_f64(),
                if quick { ", --quick" } else { "" }
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("verisph paper: {e}");
            if matches!(e, verisph::error::Error::Setting { .. }) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run_errata(out: Option<PathBuf>) -> ExitCode {
    let out = out.unwrap_or_else(|| PathBuf::from("paper/errata.md"));
    let md = verisph::paper::errata::markdown(|r| eprintln!("{}", verify::format_row(r)));
    match md {
        Ok((text, passed)) => {
            if let Err(e) = verisph::output::write_atomic(&out, text.as_bytes()) {
                eprintln!("verisph errata: {e}");
                return ExitCode::from(2);
            }
            println!("written: {}", out.display());
            if passed {
                ExitCode::SUCCESS
            } else {
                eprintln!(
                    "verisph errata: a case that refutes a printed equation fails (see the table)"
                );
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("verisph errata: {e}");
            ExitCode::from(2)
        }
    }
}

fn run_index() -> ExitCode {
    let path = PathBuf::from("paper/README.md");
    let written = verisph::paper::index_markdown()
        .and_then(|t| verisph::output::write_atomic(&path, t.as_bytes()));
    match written {
        Ok(()) => {
            println!("written: {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("verisph paper --index: {e}");
            ExitCode::from(2)
        }
    }
}

fn run_report(names: &[String], full: bool, quick: bool, out: Option<PathBuf>) -> ExitCode {
    let out = out.unwrap_or_else(|| PathBuf::from("out/report.html"));
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if let Err(e) = writable_dir(&dir) {
        eprintln!("verisph report: {e}");
        return ExitCode::from(2);
    }
    let figures = dir.join("report-figures");
    let built = verisph::paper::report::html(names, full, quick, &figures, |m| eprintln!("{m}"));
    match built {
        Ok((html, summary)) => {
            if let Err(e) = verisph::output::write_atomic(&out, html.as_bytes()) {
                eprintln!("verisph report: {e}");
                return ExitCode::from(2);
            }
            println!(
                "written: {} ({} cases, {} failed; {} figures; {} errata cases)",
                out.display(),
                summary.cases,
                summary.failed,
                summary.figures,
                summary.errata
            );
            if summary.failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("verisph report: {e}");
            match e {
                verisph::error::Error::NoMatchingCase(_) => ExitCode::from(2),
                _ => ExitCode::FAILURE,
            }
        }
    }
}

fn study(
    action: Option<StudyAction>,
    file: Option<String>,
    shard: Option<verisph::study::Shard>,
    out: Option<PathBuf>,
    list: bool,
) -> ExitCode {
    use verisph::study;
    if let Some(StudyAction::Merge { dirs, out }) = action {
        return match study::merge(&dirs) {
            Ok((s, records)) => {
                let dir = out.unwrap_or_else(|| {
                    dirs[0]
                        .parent()
                        .map(|p| p.to_path_buf())
                        .unwrap_or_else(|| PathBuf::from("."))
                });
                match study::render(&s, &records, &dir) {
                    Ok(()) => {
                        println!("{}", study::markdown(&s, &records));
                        eprintln!("merged {} runs into {}", records.len(), dir.display());
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("verisph study merge: {e}");
                        ExitCode::FAILURE
                    }
                }
            }
            Err(e) => {
                eprintln!("verisph study merge: {e}");
                ExitCode::from(2)
            }
        };
    }
    let Some(file) = file else {
        eprintln!("verisph study: give a study file or a built-in name");
        return ExitCode::from(2);
    };
    let s = match study::Study::load(&file) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("verisph study: {e}");
            return ExitCode::from(2);
        }
    };
    let plans = s.plans();
    if list {
        println!("built-in studies:");
        for (f, _) in study::BUILTIN {
            println!("  {f}");
        }
        println!("{} ({} runs):", s.file, plans.len());
        for p in &plans {
            let set: Vec<String> = p
                .settings
                .iter()
                .map(|x| format!("{} = {}", x.axis(), x.value()))
                .collect();
            println!("  run {}: {}", p.index, set.join(", "));
        }
        return ExitCode::SUCCESS;
    }
    let dir = out.unwrap_or_else(|| {
        let base = PathBuf::from("out/study").join(&s.head.name);
        match shard {
            Some(sh) => base.join(format!("shard-{}-of-{}", sh.k, sh.n)),
            None => base,
        }
    });
    let total = plans
        .iter()
        .filter(|p| shard.is_none_or(|sh| p.index % sh.n == sh.k))
        .count();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let mut each = |done: usize, total: usize, r: &study::Record| {
        bar.set_position(done as u64);
        let line = format!(
            "run {} ({}): {}, error {}, {}",
            r.index,
            r.describe(),
            r.status,
            study::fmt_percent(r.error),
            study::fmt_seconds(r.wall_s)
        );
        if bar.is_hidden() {
            eprintln!("[{done}/{total}] {line}");
        } else {
            bar.println(line);
        }
    };
    match study::run_study(&s, shard, &mut each) {
        Ok(records) => {
            bar.finish_and_clear();
            if let Err(e) = study::render(&s, &records, &dir) {
                eprintln!("verisph study: {e}");
                return ExitCode::FAILURE;
            }
            println!("{}", study::markdown(&s, &records));
            eprintln!("written: {}", dir.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            bar.finish_and_clear();
            eprintln!("verisph study: {e}");
            ExitCode::FAILURE
        }
    }
}
