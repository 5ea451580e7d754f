//! Solver behaviour a user relies on: bitwise determinism across thread counts, the stability
//! guard's report, interrupted runs leaving readable output, and clear errors on bad scenes.

use std::path::PathBuf;
use std::process::Command;
use verisph::error::Error;
use verisph::scene::Scene;
use verisph::sim::{run, RunOptions};

fn quick(name: &str, extra: &[&str]) -> Scene {
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Scene::load(name, &sets).unwrap_or_else(|e| panic!("{e}")).0
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn bitwise_identical_on_one_and_two_threads() {
    for (name, sets) in [
        (
            "dam-break-dynamic",
            vec!["particles.dx=0.005", "time.end=0.01"],
        ),
        ("free-patch", vec!["time.end=0.02"]),
        (
            "dam-break-dynamic",
            vec![
                "particles.dx=0.005",
                "time.end=0.01",
                "integrator.scheme=\"verlet\"",
                "physics.density_diffusion.model=\"fourtakas\"",
                "physics.density_diffusion.delta=0.1",
                "particles.reorder=10",
            ],
        ),
        (
            "taylor-green",
            vec!["time.end=0.02", "physics.density=\"summation\""],
        ),
        (
            "dam-break",
            vec![
                "particles.dx=0.005",
                "time.end=0.03",
                "integrator.scheme=\"isph\"",
                "boundary.model=\"ghost\"",
                "boundary.lennard-jones=",
                "physics.negative_pressure=\"clamp\"",
            ],
        ),
    ] {
        let scene = quick(name, &sets);
        let a = in_pool(1, || run(scene.clone(), &RunOptions::default()).unwrap());
        let b = in_pool(2, || run(scene.clone(), &RunOptions::default()).unwrap());
        // Outside a pool, as the CLI runs it: a small run goes onto a pool of its own
        // (`sim::threads::for_particles`), a large one onto the global pool.
        let c = run(scene.clone(), &RunOptions::default()).unwrap();
        assert!(a.steps > 5, "{name}: only {} steps", a.steps);
        let bits = |s: &verisph::sim::RunSummary| -> Vec<u64> {
            let p = &s.final_state;
            p.position
                .iter()
                .chain(&p.velocity)
                .flat_map(|x| x.iter().map(|v| v.to_bits()))
                .chain(p.density.iter().map(|v| v.to_bits()))
                .collect()
        };
        assert_eq!(
            bits(&a),
            bits(&b),
            "{name}: final states differ between 1 and 2 threads"
        );
        assert_eq!(
            a.rows, b.rows,
            "{name}: diagnostics differ between 1 and 2 threads"
        );
        assert_eq!(
            bits(&a),
            bits(&c),
            "{name}: the run as the CLI makes it ({} particles) differs from the one-thread run",
            c.n_fluid + c.n_wall
        );
        assert_eq!(a.rows, c.rows, "{name}: diagnostics differ outside a pool");
        println!(
            "{name}: {} steps, {} particles, final states bitwise equal on 1 and 2 threads and as the CLI runs it",
            a.steps,
            c.n_fluid + c.n_wall
        );
    }
}

#[test]
fn dt_ten_times_the_cfl_limit_stops_with_a_report() {
    // CFL limit ≈ 0.25 h / c0 = 0.25·0.0065/20 = 8.1e-5 s at dx = 0.005: take ten times that.
    let scene = quick(
        "dam-break",
        &["particles.dx=0.005", "time.dt=8.1e-4", "time.end=0.1"],
    );
    let dir = std::env::temp_dir().join(format!("verisph-unstable-{}", std::process::id()));
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        ..Default::default()
    };
    match run(scene, &opts) {
        Err(Error::Unstable(r)) => {
            let msg = r.to_string();
            println!("{msg}");
            assert!(msg.contains("CFL limit by"), "{msg}");
            assert!(
                r.step > 0 && !r.particles.is_empty() || r.quantity == "dt",
                "{msg}"
            );
        }
        Err(e) => panic!("expected an instability report, got {e}"),
        Ok(_) => panic!("a run at 10× the CFL limit finished"),
    }
    // Nothing non-finite on disk: every CSV value parses as a finite number.
    let csv = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    for line in csv.lines().skip(1) {
        for v in line.split(',').take(20) {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite(), "{line}");
        }
    }
    let rec = verisph::output::mcap::read(&dir.join("run.mcap")).unwrap();
    assert!(rec.complete && !rec.frames.is_empty());
    assert!(rec
        .frames
        .iter()
        .all(|f| f.x.iter().chain(&f.vx).all(|v| v.is_finite())));
    std::fs::remove_dir_all(&dir).ok();
}

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_verisph"))
}

#[test]
fn an_interrupted_run_leaves_readable_frames() {
    let dir = std::env::temp_dir().join(format!("verisph-abort-{}", std::process::id()));
    let out = Command::new(bin())
        .args([
            "run",
            "free-patch",
            "--until",
            "0.1",
            "--abort-after-frames",
            "4",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = verisph::output::mcap::read(&dir.join("run.mcap")).unwrap();
    println!(
        "recovered {} frames, complete = {}, {:?}",
        rec.frames.len(),
        rec.complete,
        rec.error
    );
    assert!(
        !rec.complete,
        "the recording was not finished, the reader must say so"
    );
    assert_eq!(rec.frames.len(), 4, "every complete frame is recovered");
    assert_eq!(rec.rows.len(), 4);
    // The CSV and the ParaView series are whole files up to the last frame.
    let csv = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    let pvd = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 4);
    // A finished run's recording is complete and matches its CSV.
    let dir2 = dir.with_extension("full");
    let st = Command::new(bin())
        .args(["run", "free-patch", "--until", "0.04", "--out"])
        .arg(&dir2)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let rec = verisph::output::mcap::read(&dir2.join("run.mcap")).unwrap();
    assert!(rec.complete);
    assert_eq!(
        rec.rows.len() + 1,
        std::fs::read_to_string(dir2.join("diagnostics.csv"))
            .unwrap()
            .lines()
            .count()
    );
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&dir2).ok();
}

#[test]
fn bad_scenes_are_rejected_with_file_line_field_and_reason() {
    let dir = std::env::temp_dir().join(format!("verisph-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = verisph::scene::BUILTIN
        .iter()
        .find(|(n, _)| *n == "hydrostatic-tank")
        .unwrap()
        .1;
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            base.replace("c0 = 32.0", "c0 = -3.0"),
            vec![":12", "fluid.c0", "positive"],
        ),
        (
            base.replace("gamma = 7.0", "gamma = 7.0\nviscosity = 1"),
            vec!["viscosity", "unknown field"],
        ),
        (
            base.replace("h_dx = 1.3", "h_dx = \"big\""),
            vec!["h_dx", "line"],
        ),
        (
            base.replace("model = \"dynamic\"", "model = \"ghosts\""),
            vec!["ghosts", "lennard-jones"],
        ),
        (
            base.replace(
                "density = \"continuity\"",
                "density = \"continuity\"\nvariable_h = true",
            ),
            vec!["variable_h", "summation"],
        ),
        (
            base.replace("hi = [0.5, 0.5]", "hi = [0.5, 0.9]"),
            vec!["block", "inside the domain"],
        ),
        (
            format!("{base}\n[[probe]]\nname = \"p\"\nposition = [0.25, 0.1]\n\n[[probe]]\nname = \"q\"\nposition = [0.6, 0.1]\n"),
            vec![":52", "[[probe]] 2", "position", "outside the domain"],
        ),
        (
            format!("{base}\n[[probe]]\nname = \"p\"\nposition = [0.25, 0.1]\n\n[[probe]]\nname = \"p\"\nposition = [0.2, 0.1]\n"),
            vec!["[[probe]] 2", "name", "another probe"],
        ),
        (
            format!("{base}\n[[gauge]]\nname = \"g/1\"\nfrom = [0.2, 0.0]\nto = [0.2, 0.6]\n"),
            vec!["[[gauge]] 1", "name", "file-name-safe"],
        ),
        (
            format!("{base}\n[[gauge]]\nname = \"g\"\nfrom = [0.2, 0.0]\nto = [0.2, 0.6]\nevery = 0\n"),
            vec!["[[gauge]] 1", "every", "positive"],
        ),
    ];
    for (n, (text, expect)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{n}.toml"));
        std::fs::write(&path, text).unwrap();
        let e = Scene::load(path.to_str().unwrap(), &[])
            .unwrap_err()
            .to_string();
        println!("{e}");
        assert!(e.contains(&format!("bad{n}.toml")), "{e}");
        for x in expect {
            assert!(e.contains(x), "expected \"{x}\" in: {e}");
        }
    }
    // Overrides are checked the same way.
    let e = Scene::load("dam-break", &["fluid.c0=0".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("fluid.c0"), "{e}");
    let e = Scene::load("dam-break", &["nonsense".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("key.path=value"), "{e}");
    // The implicit mode's position corrections are range-checked.
    for (key, value) in [
        ("volume_correction", "1.5"),
        ("density_relaxation", "-0.1"),
        ("shifting_coefficient", "nan"),
    ] {
        let e = Scene::load(
            "dam-break",
            &[
                "integrator.scheme=\"isph\"".into(),
                "boundary.model=\"dynamic\"".into(),
                "boundary.lennard-jones=".into(),
                format!("integrator.isph.{key}={value}"),
            ],
        )
        .unwrap_err()
        .to_string();
        println!("{e}");
        assert!(e.contains(&format!("integrator.isph.{key}")), "{e}");
    }
    let e = Scene::load(
        "dam-break",
        &[
            "integrator.scheme=\"isph\"".into(),
            "boundary.model=\"dynamic\"".into(),
            "boundary.lennard-jones=".into(),
            "integrator.isph.shifting=\"lind\"".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("lind") && e.contains("fickian"), "{e}");
    // CG is refused where the matrix is not symmetric (the corrected Laplacian, dynamic walls).
    let e = Scene::load(
        "dam-break",
        &[
            "integrator.scheme=\"isph\"".into(),
            "boundary.model=\"ghost\"".into(),
            "boundary.lennard-jones=".into(),
            "integrator.isph.solver=\"cg\"".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    println!("{e}");
    assert!(
        e.contains("integrator.isph.solver") && e.contains("symmetric"),
        "{e}"
    );
    // Values that used to run silently wrong or hang (issue 13).
    for (set, field) in [
        ("fluid.gamma=1", "fluid.gamma"),
        ("guard.dt_collapse=-1", "guard.dt_collapse"),
        ("guard.dt_collapse=nan", "guard.dt_collapse"),
    ] {
        let e = Scene::load("dam-break", &[set.into()])
            .unwrap_err()
            .to_string();
        println!("{e}");
        assert!(e.contains(field), "{set}: {e}");
    }
    for sp in ["0", "1e-9", "-0.01", "nan"] {
        let e = Scene::load("catenary-n4", &[format!("boundary.catenary.spacing={sp}")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("boundary.catenary.spacing"), "{sp}: {e}");
    }
    for fs in ["0", "2", "nan", "-inf", "65"] {
        let e = Scene::load(
            "dam-break",
            &[
                "integrator.scheme=\"isph\"".into(),
                "boundary.model=\"dynamic\"".into(),
                "boundary.lennard-jones=".into(),
                format!("integrator.isph.free_surface={fs}"),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("integrator.isph.free_surface"), "{fs}: {e}");
    }
    for cmd in ["compare", "compare-boundaries"] {
        for t in ["-1", "0", "nan", "inf"] {
            let out = Command::new(bin())
                .args([cmd, "dam-break", "--until", t])
                .output()
                .unwrap();
            assert_eq!(out.status.code(), Some(2), "{cmd} --until {t}");
        }
    }
    // Overlapping blocks would put two particles on one lattice node.
    let text =
        format!("{base}\n[[block]]\nshape = \"rectangle\"\nlo = [0.2, 0.2]\nhi = [0.3, 0.3]\n");
    let path = dir.join("overlap.toml");
    std::fs::write(&path, text).unwrap();
    let (scene, _) = Scene::load(path.to_str().unwrap(), &[]).unwrap();
    let e = verisph::sim::run(scene, &RunOptions::default())
        .unwrap_err()
        .to_string();
    println!("{e}");
    assert!(
        e.contains("[[block]] 2") && e.contains("overlaps block 1"),
        "{e}"
    );
    // Unknown scene names list the built-in ones.
    let e = Scene::load("dambreak", &[]).unwrap_err().to_string();
    assert!(e.contains("dam-break") && e.contains("taylor-green"), "{e}");
    // The CLI exits 2 on a bad scene without writing anything.
    let out = Command::new(bin())
        .args(["run", dir.join("bad0.toml").to_str().unwrap(), "--out"])
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.join("o").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_run_leaves_every_complete_frame() {
    let dir = std::env::temp_dir().join(format!("verisph-kill-{}", std::process::id()));
    let mut child = Command::new(bin())
        .args(["run", "dam-break", "--set", "output.every=0.002", "--out"])
        .arg(&dir)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let pvd = dir.join("particles.pvd");
    let start = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(&pvd)
            .map(|t| t.matches("<DataSet").count())
            .unwrap_or(0);
        if n >= 4 {
            break;
        }
        assert!(
            start.elapsed().as_secs() < 120,
            "the run produced no frames"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no chance to finish the recording
    child.wait().unwrap();
    let rec = verisph::output::mcap::read(&dir.join("run.mcap")).unwrap();
    let csv_rows = std::fs::read_to_string(dir.join("diagnostics.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    println!(
        "killed: recovered {} frames (CSV has {csv_rows} rows), complete = {}",
        rec.frames.len(),
        rec.complete
    );
    assert!(!rec.complete);
    assert!(
        rec.frames.len() >= 4,
        "{} frames recovered",
        rec.frames.len()
    );
    // Frames are whole: every one has all particles and finite values.
    let n = rec.frames[0].x.len();
    assert!(rec
        .frames
        .iter()
        .all(|f| f.x.len() == n && f.y.iter().all(|v| v.is_finite())));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn xsph_correction_is_pairwise_antisymmetric_and_zero_on_uniform_flow() {
    use verisph::sim::Simulation;
    // Uniform velocity: every v_j − v_i vanishes, so the correction must be exactly zero.
    let mut sim = Simulation::new(quick("free-patch", &["physics.xsph=0.5"])).unwrap();
    for v in sim.parts.velocity.iter_mut() {
        *v = [0.3, -0.2];
    }
    sim.ensure_rates().unwrap();
    assert!(sim.xsph.iter().all(|c| c[0] == 0.0 && c[1] == 0.0));
    // Shearing start: a non-zero correction whose mass-weighted sum vanishes (pair terms are
    // antisymmetric), so XSPH moves particles without moving the centre of mass differently.
    let mut sim = Simulation::new(quick("free-patch", &["physics.xsph=0.5"])).unwrap();
    sim.ensure_rates().unwrap();
    let (mut sx, mut sy, mut scale) = (0.0, 0.0, 0.0);
    for i in 0..sim.parts.n_fluid {
        let (m, c) = (sim.parts.mass[i], sim.xsph[i]);
        sx += m * c[0];
        sy += m * c[1];
        scale += m * c[0].hypot(c[1]);
    }
    println!(
        "XSPH: Σ m|Δv| = {scale:.3e}, |Σ m Δv| = {:.3e}",
        sx.hypot(sy)
    );
    assert!(scale > 1e-6, "the correction is active");
    assert!(sx.hypot(sy) <= 1e-13 * scale, "Σ m Δv = ({sx:e}, {sy:e})");
}

#[test]
fn compare_writes_a_table_of_five_schemes_and_a_plot() {
    let dir = std::env::temp_dir().join(format!("verisph-compare-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(bin())
        .args([
            "compare",
            "hydrostatic-tank",
            "--set",
            "particles.dx=0.05",
            "--until",
            "0.05",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("schemes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let schemes: Vec<&str> = rows.iter().map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(
        schemes,
        [
            "forward-euler",
            "symplectic-euler",
            "leapfrog",
            "verlet",
            "isph"
        ],
        "{csv}"
    );
    for row in &rows[1..] {
        assert!(row.contains("\"finished\""), "{csv}");
    }
    let png = std::fs::metadata(dir.join("schemes.png")).unwrap().len();
    assert!(png > 10_000, "schemes.png is only {png} bytes");
    println!("compare: {} rows, schemes.png {png} bytes", rows.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `lagged-lu` on the moving dam break (the matrix and its set of unknowns change at every
/// step) gives LU's pressures to its tolerance, with fewer factorisations than steps. The
/// bound: each solve meets a relative residual of 10·tol = 1e-8, so the pressure is within
/// κ(A)·1e-8 of LU's, κ ≈ 4(a/dx)² = 1.6e3 for the Laplacian at a/dx = 20 (2e-5 of P per step);
/// the difference feeds back through the positions, summed over the run's ~60 steps at most
/// 1e-3 of the largest pressure.
#[test]
fn lagged_lu_gives_the_lu_pressures_with_fewer_factorisations() {
    let run_with = |solver: &str| {
        let sets = [
            "integrator.scheme=\"isph\"".to_string(),
            "boundary.model=\"ghost\"".into(),
            "boundary.lennard-jones=".into(),
            "physics.negative_pressure=\"clamp\"".into(),
            "particles.dx=0.005".into(),
            format!("integrator.isph.solver=\"{solver}\""),
        ];
        let (scene, _) = Scene::load("dam-break", &sets).unwrap();
        let s = run(
            scene,
            &RunOptions {
                until: Some(0.06),
                ..Default::default()
            },
        )
        .unwrap();
        let st = s.isph.unwrap();
        (s.final_state.pressure, st, s.steps)
    };
    let (p_lu, lu, steps_lu) = run_with("lu");
    let (p, st, steps) = run_with("lagged-lu");
    let pmax = p_lu.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = p_lu
        .iter()
        .zip(&p)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "lagged-lu: {steps} steps (lu {steps_lu}), {} factorisations (lu {}), {} solves, {} iterations, {} fallbacks, max |P − P_LU| = {diff:.3e} Pa of max P {pmax:.1} Pa, max residual {:.2e}",
        st.factorisations, lu.factorisations, st.solves, st.iterations, st.lagged_fallbacks, st.max_residual
    );
    assert_eq!(steps, steps_lu);
    assert!(pmax > 100.0, "no pressure to compare: {pmax}");
    assert!(diff <= 1e-3 * pmax, "{diff} Pa against {pmax} Pa");
    assert_eq!(lu.factorisations, steps_lu, "LU factorises at every step");
    assert!(
        st.factorisations * 3 <= steps,
        "{} factorisations in {steps} steps",
        st.factorisations
    );
    assert!(st.max_residual <= 1e-8, "{}", st.max_residual);
}

/// The three linear solvers of the implicit mode give the same pressures (the iterative ones to
/// their tolerance), and the iterative ones log a falling true-residual history.
#[test]
fn isph_solvers_agree_and_log_their_residuals() {
    let base = [
        "integrator.scheme=\"isph\"".to_string(),
        "boundary.model=\"ghost\"".into(),
        "physics.negative_pressure=\"clamp\"".into(),
        "particles.dx=0.025".into(),
        // With the corrected Laplacian the tank is an exact equilibrium: the previous pressure
        // solves the next system already and the iterative solvers stop at iteration 0.
        "integrator.isph.laplacian=\"cleary-monaghan\"".into(),
    ];
    let pressures = |solver: &str| {
        let mut sets = base.to_vec();
        sets.push(format!("integrator.isph.solver=\"{solver}\""));
        let (scene, _) = Scene::load("hydrostatic-tank", &sets).unwrap();
        let s = run(
            scene,
            &RunOptions {
                until: Some(0.05),
                ..Default::default()
            },
        )
        .unwrap();
        let st = s.isph.unwrap();
        (s.final_state.pressure, st)
    };
    let (p_lu, lu) = pressures("lu");
    assert!(lu.last_history.is_empty());
    // The iterative solves stop at a relative residual of 1e-9 (×10 slack on the true one); the
    // error is at most the condition number, ≈ (H/dx)² = 400, times that, of P ≈ ρ0 g H ≈ 5e3 Pa:
    // 2e-2 Pa at worst.
    for solver in ["bicgstab", "cg"] {
        let (p, st) = pressures(solver);
        let diff = p_lu
            .iter()
            .zip(&p)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let h = &st.last_history;
        println!(
            "{solver}: max |P − P_LU| = {diff:.3e} Pa, {} solves, {} iterations, history {:?}",
            st.solves, st.iterations, h
        );
        assert!(diff < 2e-2, "{solver} differs from LU by {diff} Pa");
        assert!(h.len() >= 2, "{solver}: history {h:?}");
        assert!(h.iter().all(|r| r.is_finite()));
        assert!(
            h.last().unwrap() < &h[0],
            "{solver}: residual did not fall: {h:?}"
        );
    }
}

/// A scene with a probe and a gauge writes their CSVs (a `#` header naming the position), the
/// same samples to its MCAP channels and to the run summary, at the probe's own interval.
#[test]
fn probes_and_gauges_write_csv_and_mcap() {
    let dir = std::env::temp_dir().join(format!("verisph-probe-{}", std::process::id()));
    let mut scene = quick(
        "dam-break",
        &["particles.dx=0.01", "time.end=0.05", "output.every=0.01"],
    );
    scene.probes.push(verisph::probes::ProbeSpec {
        name: "floor".into(),
        position: [0.05, 0.02],
        every: Some(0.002),
    });
    scene.gauges.push(verisph::probes::GaugeSpec {
        name: "column".into(),
        from: [0.05, 0.0],
        to: [0.05, 0.4],
        every: Some(0.005),
    });
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        ..Default::default()
    };
    let s = verisph::sim::run(scene, &opts).unwrap();
    // The scene's own sensors come first (the dam break's `back-wall` gauge); these by name.
    let probe = s.series.probe("floor").unwrap();
    // t = 0 and every 2 ms to 0.05 s: 26 samples.
    assert_eq!(probe.len(), 26, "{probe:?}");
    // Each sample at the end of the first step reaching k × 2 ms (Δt ≈ 0.16 ms here).
    for (k, p) in probe.iter().enumerate() {
        let tk = 0.002 * k as f64;
        assert!(p.t >= tk - 1e-12 && p.t < tk + 2e-4, "sample {k}: {p:?}");
    }
    // At the floor of the still column the probe reads about ρ0 g (0.2 − 0.02) = 1766 Pa.
    let p0 = probe[0].pressure;
    println!("floor probe at t = 0: {p0:.1} Pa");
    assert!((p0 - 1765.8).abs() < 0.1 * 1765.8, "{p0}");
    let gauge = s.series.gauge("column").unwrap();
    assert_eq!(gauge.len(), 11);
    assert!((gauge[0].height - 0.2).abs() < 0.005, "{:?}", gauge[0]);
    let csv = std::fs::read_to_string(dir.join("probe_floor.csv")).unwrap();
    assert!(csv.starts_with("# probe floor at (0.05, 0.02) m"), "{csv}");
    assert_eq!(csv.lines().count(), 2 + 26);
    let csv = std::fs::read_to_string(dir.join("gauge_column.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2 + 11);
    let rec = verisph::output::mcap::read(&dir.join("run.mcap")).unwrap();
    assert_eq!(rec.probes["floor"], probe);
    assert_eq!(rec.gauges["column"], gauge);
    std::fs::remove_dir_all(&dir).ok();
}

/// `verisph buchner`'s library call runs the scene, reads its wall probe and writes the plot
/// against the experiment; the experiment's figures come from the embedded digitisation
/// (impact at T = 2.51 where p first exceeds 0.2 ρ0gH, plateau 0.55 over T ∈ [3, 5.5]).
#[test]
fn buchner_validation_writes_the_probe_plot() {
    let dir = std::env::temp_dir().join(format!("verisph-buchner-{}", std::process::id()));
    let (scene, _) = Scene::load("buchner", &["particles.dx=0.06".into()]).unwrap();
    let r = verisph::validation::buchner(scene, &dir).unwrap();
    println!("SPH {:?}\nexperiment {:?}", r.sph, r.experiment);
    assert!(r.plot.exists());
    assert!(
        (r.experiment.impact - 2.51).abs() < 0.01,
        "{:?}",
        r.experiment
    );
    assert!(
        (r.experiment.plateau - 0.547).abs() < 0.005,
        "{:?}",
        r.experiment
    );
    assert!(r.sph.impact.is_finite() && r.sph.plateau.is_finite());
    // Sensor P1: the run's four figures and the bands, which contain the experiment's figures
    // (the experiment is a member of every band): six curves, five for the impact.
    let (mine, bands) = r.p1.expect("the scene has a probe P1");
    println!("P1 {mine:?}");
    assert_eq!(bands.len(), 4);
    assert!(mine.iter().all(|x| x.is_finite()), "{mine:?}");
    assert!(bands[0].lo <= 2.515 && 2.515 <= bands[0].hi);
    assert!(bands[1].lo <= 0.543 && 0.543 <= bands[1].hi);
    assert_eq!(bands[0].listed.len(), 5, "{:?}", bands[0].listed);
    assert_eq!(bands[1].listed.len(), 6, "{:?}", bands[1].listed);
    std::fs::remove_dir_all(&dir).ok();
}

/// Each Verlet step is Crespo et al. 2015's eqs. 21–23 (DualSPHysics' Verlet) on the state
/// before it, with the rates that step evaluated: r^(n+1) = r^n + Δt (v^n + ĉ^n) + ½Δt² a^n (ĉ
/// the XSPH correction, on here), v^(n+1) = v^(n−1) + 2Δt a^n and ρ^(n+1) = ρ^(n−1) + 2Δt Dρ^n,
/// and on its Euler steps (every 3rd here) v^n and ρ^n in place of v^(n−1) and ρ^(n−1). Compared
/// to 1e-13 of each quantity's scale (round-off of a few operations), particle by particle.
#[test]
fn verlet_steps_follow_crespo_eqs_21_to_23() {
    let scene = quick(
        "dam-break-dynamic",
        &[
            "particles.dx=0.01",
            "integrator.scheme=\"verlet\"",
            "integrator.verlet.euler_every=3",
            "physics.xsph=0.5",
            "physics.density_diffusion.model=\"fourtakas\"",
            "physics.density_diffusion.delta=0.1",
        ],
    );
    let mut sim = verisph::sim::state::Simulation::new(scene).unwrap();
    for _ in 0..4 {
        sim.step(1.0).unwrap();
    }
    let (mut verlet, mut euler) = (0, 0);
    for _ in 0..6 {
        let (x0, v0, r0) = (
            sim.parts.position.clone(),
            sim.parts.velocity.clone(),
            sim.parts.density.clone(),
        );
        let (vp, rp) = (sim.two_step.velocity.clone(), sim.two_step.density.clone());
        let is_euler = sim.two_step.steps % 3 == 0;
        let (dt, _) = sim.step(1.0).unwrap();
        let (a, d, c) = (&sim.rates.accel, &sim.rates.drho, &sim.xsph);
        let n = sim.parts.n_fluid;
        let (vs, xs_, rs) = (1.0, 1.0, 1000.0);
        let close = |got: f64, want: f64, scale: f64| (got - want).abs() <= 1e-13 * scale;
        let mut moved = 0.0f64;
        for i in 0..n {
            let (base_v, f) = if is_euler {
                (v0[i], dt)
            } else {
                (vp[i], 2.0 * dt)
            };
            for k in 0..2 {
                let x = x0[i][k] + dt * (v0[i][k] + c[i][k]) + 0.5 * dt * dt * a[i][k];
                assert!(
                    close(sim.parts.position[i][k], x, xs_),
                    "particle {i}: x {} against {x}",
                    sim.parts.position[i][k]
                );
                let v = base_v[k] + f * a[i][k];
                assert!(
                    close(sim.parts.velocity[i][k], v, vs),
                    "particle {i}: v {} against {v} (euler step: {is_euler})",
                    sim.parts.velocity[i][k]
                );
            }
            moved = moved.max(c[i][0].abs() + c[i][1].abs());
        }
        for i in 0..sim.parts.len() {
            let r = if is_euler {
                r0[i] + dt * d[i]
            } else {
                rp[i] + 2.0 * dt * d[i]
            };
            assert!(
                close(sim.parts.density[i], r, rs),
                "particle {i}: ρ {} against {r}",
                sim.parts.density[i]
            );
        }
        assert!(moved > 0.0, "the XSPH correction was zero: nothing tested");
        if is_euler {
            euler += 1;
        } else {
            verlet += 1;
        }
    }
    println!(
        "{verlet} Verlet and {euler} Euler steps follow eqs. 21–23 (XSPH on, Fourtakas diffusion)"
    );
    assert!(
        verlet > 0 && euler > 0,
        "{verlet} Verlet, {euler} Euler steps"
    );
}
