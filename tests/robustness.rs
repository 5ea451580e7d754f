//! Issue 13's classes of bad input and absurd settings, through the CLI as a user meets them:
//! each exits with its code (2: bad input, refused before anything runs; 1: a run that stopped)
//! and prints its exact message, and nothing wrong reaches the output folder.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_verisph"))
}

/// Run the CLI; (exit code, stderr).
fn cli(args: &[&str]) -> (i32, String) {
    let out = Command::new(bin()).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    println!("$ verisph {}\n{err}", args.join(" "));
    (out.status.code().unwrap_or(-1), err)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("verisph-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn builtin(name: &str) -> &'static str {
    verisph::scene::BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap()
        .1
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn refused_at_load_with_field_and_reason() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--set", "name=\"../../evil\""],
            "scenes/dam-break.toml (built in):3: field name: \"../../evil\" is not a file-name-safe name (letters, digits, -, _ and ., not starting with .): it names the output folder out/<name>",
        ),
        (
            &["--set", "boundary.lennard-jones.strength=-1"],
            "field boundary.lennard-jones.strength: must be a positive number, got -1 (a wall that pulls or does nothing is not a wall)",
        ),
        (
            &["--set", "boundary.lennard-jones.r0=0"],
            "field boundary.lennard-jones.r0: must be a positive number, got 0",
        ),
        (
            &["--set", "boundary.lennard-jones.p1=2", "--set", "boundary.lennard-jones.p2=4"],
            "field boundary.lennard-jones.p1: needs p1 > p2 > 0 (Monaghan 1994: 4 and 2; 12 and 6 are common); got p1 = 2, p2 = 4",
        ),
        (
            &["--set", "="],
            "--set: \"=\": the key path \"\" has an empty part (expected key.path=value, e.g. fluid.c0=40)",
        ),
        (
            &["--set", "output.every=1e-9"],
            "scenes/dam-break.toml (built in):46: field output.every: 0.000000001 s gives 2.143e8 frames to time.end = 0.2143 s (more than 1e6; each frame writes a particle snapshot): choose a longer interval",
        ),
        (
            &["--set", "particles.dx=1e-6"],
            "field particles.dx: dx = 0.000001 gives about 2.001e10 particles (2.000e10 fluid from the blocks, 7.200e6 wall particles in 4 layers): more than 2^32 − 1",
        ),
    ];
    for (sets, expect) in cases {
        let mut args = vec!["run", "dam-break", "--no-output"];
        args.extend_from_slice(sets);
        let (code, err) = cli(&args);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(expect), "expected\n  {expect}\nin\n  {err}");
    }
    let (code, err) = cli(&[
        "run",
        "dam-break-dynamic",
        "--no-output",
        "--set",
        "boundary.dynamic.layers=0",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("field boundary.dynamic.layers: needs at least 1 layer of wall particles"),
        "{err}"
    );
    // The memory estimate (100 000 dynamic wall layers) names the figure and the override.
    let (code, err) = cli(&[
        "run",
        "dam-break-dynamic",
        "--no-output",
        "--set",
        "boundary.dynamic.layers=100000",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("7.200e7 wall particles in 100000 layers), about 144.0 GB by the estimate, more than the")
            && err.contains("set guard.check_memory = false to run anyway"),
        "{err}"
    );
}

#[test]
fn block_errors_cite_their_own_block_and_line() {
    let dir = scratch("blocks");
    let base = builtin("hydrostatic-tank");
    // A second block whose region is never true: the set-up names block 2 at its own line.
    let lines = base.lines().count();
    let text = format!(
        "{base}\n[[block]]\nshape = \"region\"\nlo = [0.0, 0.55]\nhi = [0.1, 0.6]\nregion = \"x < -1\"\n"
    );
    let path = write(&dir, "never.toml", &text);
    let (code, err) = cli(&["run", &path, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    let expect = format!(
        "{path}:{}: [[block]] 2: contains no lattice node (dx = 0.0125)",
        lines + 2
    );
    assert!(err.contains(&expect), "expected {expect} in {err}");
    assert!(err.contains("nothing was written to"), "{err}");
    assert!(!dir.join("o").join("scene.toml").exists());
    // A region that uses t, and integer division by zero in a velocity or a pressure: errors
    // of block 2.
    for (field, value, expect) in [
        ("region", "\"t < 1\"", "[[block]] 2"),
        ("velocity", "[\"1/0\", \"0\"]", "[[block]] 2"),
        ("pressure", "\"1/0\"", "[[block]] 2"),
    ] {
        let text = format!(
            "{base}\n[[block]]\nshape = \"{}\"\nlo = [0.0, 0.55]\nhi = [0.1, 0.6]\n{field} = {value}\n",
            if field == "region" { "region" } else { "rectangle" }
        );
        let path = write(&dir, "bad2.toml", &text);
        let (code, err) = cli(&["run", &path, "--no-output"]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(&format!("{path}:{}", lines + 2)) && err.contains(expect),
            "{err}"
        );
    }
    // A validation error in block 2 cites block 2's line, not block 1's.
    let text = format!(
        "{base}\n[[block]]\nshape = \"rectangle\"\nlo = [0.0, 0.55]\nhi = [0.1, 0.6, 1.0]\n"
    );
    let path = write(&dir, "dims.toml", &text);
    let (code, err) = cli(&["run", &path, "--no-output"]);
    assert_eq!(code, 2);
    assert!(
        err.contains(&format!(
            "{path}:{}: [[block]] 2 field hi: needs 2 components, got 3",
            lines + 5
        )),
        "{err}"
    );
    // An initial pressure with summation density would be ignored: refused.
    let tg = builtin("taylor-green").replace(
        "velocity = [",
        "pressure = \"-0.25 * (math::cos(4*pi*x) + math::cos(4*pi*y))\"\nvelocity = [",
    );
    let path = write(&dir, "tg.toml", &tg);
    let (code, err) = cli(&["run", &path, "--no-output"]);
    assert_eq!(code, 2);
    assert!(err.contains("[[block]] 1 field pressure: an initial pressure sets the density through the equation of state, but physics.density = \"summation\" recomputes"), "{err}");
    // A deeply nested expression is an error, not a stack overflow.
    let deep = format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000));
    let text = base.replace(
        "hi = [0.5, 0.5]",
        &format!("hi = [0.5, 0.5]\nvelocity = [\"{deep}\", \"0\"]"),
    );
    let path = write(&dir, "deep.toml", &text);
    let (code, err) = cli(&["run", &path, "--no-output"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("field velocity: expression of 200001 characters: longer than 2000"),
        "{err}"
    );
    // Headers with a trailing comment keep their lines.
    let text = base
        .replace("[time]", "[time]   # adaptive")
        .replace("end = ", "end = -");
    let path = write(&dir, "comment.toml", &text);
    let (code, err) = cli(&["run", &path, "--no-output"]);
    assert_eq!(code, 2);
    let line = text.lines().position(|l| l.starts_with("end = -")).unwrap() + 1;
    assert!(
        err.contains(&format!("{path}:{line}: field time.end")),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn runs_that_cannot_finish_stop_with_a_report() {
    // A fixed Δt that would take 2e11 steps.
    let (code, err) = cli(&["run", "dam-break", "--no-output", "--set", "time.dt=1e-12"]);
    assert_eq!(code, 1);
    assert!(err.contains("dt = 1.000e-12 s (limited by fixed) leaves 2.143e11 steps to t = 0.2143 s, more than guard.max_steps = 1e9; likely cause: the scene's fixed time.dt; raise guard.max_steps to run it anyway"), "{err}");
    // A velocity of 1e160: E_kin overflows; the run stops at t = 0 before writing a NaN.
    let dir = scratch("fast");
    let text = builtin("hydrostatic-tank").replace(
        "hi = [0.5, 0.5]",
        "hi = [0.5, 0.5]\nvelocity = [\"1e160\", \"0\"]",
    );
    let path = write(&dir, "fast.toml", &text);
    let (code, err) = cli(&["run", &path, "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(
            "the run went unstable: at step 0, t = 0.000000e0 s: diagnostics kinetic_energy = inf"
        ),
        "{err}"
    );
    // An adaptive step with the Courant coefficient at 2: the report names time.cfl.
    let (code, err) = cli(&[
        "run",
        "dam-break",
        "--no-output",
        "--set",
        "time.cfl=2.0",
        "--set",
        "time.force=2.0",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("likely cause: time.cfl = 2, time.force = 2 above the explicit schemes' stable range (≲ 0.4; Monaghan 1992 uses 0.3, Morris et al. 1997 0.25): reduce them"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn outputs_are_checked_before_and_replaced_on_rerun() {
    let dir = scratch("out");
    let o = dir.join("run");
    // Twenty frames, then a rerun to a shorter --until with the same folder: no stale frame.
    let (code, _) = cli(&[
        "run",
        "hydrostatic-tank",
        "--until",
        "0.02",
        "--set",
        "output.every=0.001",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let count = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with("frame_")
            })
            .count()
    };
    assert_eq!(count(&o), 21);
    std::fs::write(o.join("notes.txt"), "mine").unwrap();
    let (code, _) = cli(&[
        "run",
        "hydrostatic-tank",
        "--until",
        "0.01",
        "--set",
        "output.every=0.005",
        "--out",
        o.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    assert_eq!(count(&o), 3, "stale frames of the first run are left");
    assert!(
        o.join("notes.txt").exists(),
        "a file that is not a run output was removed"
    );
    // The written scene is the one that ran: its end time is --until's.
    let scene = std::fs::read_to_string(o.join("scene.toml")).unwrap();
    assert!(scene.contains("end = 0.01"), "{scene}");
    // inspect refuses what is not a recording.
    let (code, err) = cli(&["inspect", o.join("scene.toml").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("not an MCAP file (it does not start with the MCAP magic bytes"),
        "{err}"
    );
    let (code, err) = cli(&["inspect", "/dev/zero"]);
    assert_eq!(code, 2);
    assert!(err.contains("/dev/zero: not a regular file"), "{err}");
    // An output folder that cannot be created: refused before the runs.
    let blocker = dir.join("file");
    std::fs::write(&blocker, "").unwrap();
    let bad = blocker.join("sub");
    for cmd in ["run", "compare", "compare-boundaries"] {
        let (code, err) = cli(&[cmd, "hydrostatic-tank", "--out", bad.to_str().unwrap()]);
        assert_eq!(code, 2, "{cmd}");
        assert!(
            err.contains(&format!(
                "--out {}: cannot create the folder",
                bad.display()
            )),
            "{err}"
        );
    }
    // compare validates every variant before the first run.
    let t = std::time::Instant::now();
    let (code, err) = cli(&[
        "compare",
        "dam-break",
        "--set",
        "physics.density_diffusion={model=\"fourtakas\"}",
        "--out",
        dir.join("c").to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("the isph variant: scenes/dam-break.toml (built in): field physics.density_diffusion: the implicit mode keeps ρ = ρ0"), "{err}");
    assert!(!err.contains("forward-euler  "), "a run started: {err}");
    println!("refused in {:.2} s", t.elapsed().as_secs_f64());
    std::fs::remove_dir_all(&dir).ok();
}

/// Frames and rows of a run folder's recording.
fn recording(dir: &Path) -> verisph::output::mcap::Recording {
    verisph::output::mcap::read(&dir.join("run.mcap")).unwrap()
}

/// Everything a user compares between two run folders: the diagnostics CSV and the probe and
/// gauge CSVs byte for byte, the recording's frames, rows and samples value for value.
fn assert_same_outputs(a: &Path, b: &Path) {
    for f in [
        "diagnostics.csv",
        "probe_p.csv",
        "gauge_g.csv",
        "particles.pvd",
    ] {
        let (x, y) = (a.join(f), b.join(f));
        if x.exists() || y.exists() {
            assert_eq!(
                std::fs::read(&x).unwrap(),
                std::fs::read(&y).unwrap(),
                "{f} differs between {} and {}",
                a.display(),
                b.display()
            );
        }
    }
    let (ra, rb) = (recording(a), recording(b));
    assert!(ra.complete && rb.complete);
    assert_eq!(ra.frames.len(), rb.frames.len());
    assert!(ra.frames == rb.frames, "frames differ");
    assert!(ra.rows == rb.rows, "rows differ");
    assert!(
        ra.probes == rb.probes && ra.gauges == rb.gauges,
        "sensor samples differ"
    );
}

/// A run stopped at a step (as Ctrl-C stops it) and resumed from its checkpoint gives the
/// uninterrupted run's outputs bit for bit: explicit (leapfrog, continuity density, dynamic
/// walls, a probe and a gauge; and the Verlet scheme, whose v^(n−1), ρ^(n−1) the checkpoint
/// carries, stopped between its Euler steps; both sorting their particles by cell every 30 and
/// 20 steps, before and after the stop) and implicit (ISPH with its LU solves), on 1 and 2
/// threads.
#[test]
fn a_resumed_run_is_bitwise_identical_to_an_uninterrupted_one() {
    let dir = scratch("resume");
    let tank = format!(
        "{}\n[[probe]]\nname = \"p\"\nposition = [0.25, 0.05]\nevery = 0.0005\n\n[[gauge]]\nname = \"g\"\nfrom = [0.25, 0.0]\nto = [0.25, 0.7]\n",
        builtin("hydrostatic-tank")
    );
    let tank = write(&dir, "tank.toml", &tank);
    let isph: Vec<&str> = vec![
        "--set",
        "integrator.scheme=\"isph\"",
        "--set",
        "boundary.model=\"dynamic\"",
        "--set",
        "boundary.lennard-jones=",
        "--set",
        "particles.dx=0.005",
    ];
    let cases: Vec<(&str, Vec<&str>, &str, &str)> = vec![
        (
            "explicit",
            vec![
                tank.as_str(),
                "--set",
                "output.every=0.002",
                "--set",
                "particles.reorder=30",
            ],
            "0.02",
            "73",
        ),
        (
            "verlet",
            vec![
                tank.as_str(),
                "--set",
                "output.every=0.002",
                "--set",
                "integrator.scheme=\"verlet\"",
                "--set",
                "integrator.verlet.euler_every=7",
                "--set",
                "particles.reorder=20",
            ],
            "0.02",
            "73",
        ),
        (
            "implicit",
            [vec!["dam-break"], isph.clone()].concat(),
            "0.1",
            "17",
        ),
    ];
    for (label, args, until, stop_at) in &cases {
        for threads in ["1", "2"] {
            let a = dir.join(format!("{label}-{threads}-a"));
            let b = dir.join(format!("{label}-{threads}-b"));
            let run = |extra: &[&str], out: &Path| {
                let mut all = vec!["run"];
                all.extend_from_slice(args);
                all.extend_from_slice(&["--until", until, "--out", out.to_str().unwrap()]);
                all.extend_from_slice(extra);
                let o = Command::new(bin())
                    .env("RAYON_NUM_THREADS", threads)
                    .args(&all)
                    .output()
                    .unwrap();
                (
                    o.status.code(),
                    String::from_utf8_lossy(&o.stderr).to_string(),
                )
            };
            let (code, err) = run(&[], &a);
            assert_eq!(code, Some(0), "{err}");
            assert_eq!(
                err.contains("cell sorts"),
                *label != "implicit",
                "{label}: the explicit runs sort their particles: {err}"
            );
            let (code, err) = run(&["--stop-after-steps", stop_at], &b);
            assert_eq!(code, Some(130), "{err}");
            let expect = format!("interrupted at step {stop_at}, t = ");
            assert!(
                err.contains(&expect)
                    && err.contains(&format!(
                        "checkpoint written; go on with `verisph run --resume {}`",
                        b.display()
                    )),
                "{err}"
            );
            assert!(
                recording(&b).complete,
                "the interrupted recording is closed"
            );
            let o = Command::new(bin())
                .env("RAYON_NUM_THREADS", threads)
                .args(["run", "--resume", b.to_str().unwrap()])
                .output()
                .unwrap();
            assert_eq!(
                o.status.code(),
                Some(0),
                "{}",
                String::from_utf8_lossy(&o.stderr)
            );
            assert_same_outputs(&a, &b);
            println!("{label}, {threads} thread(s): stopped at step {stop_at}, resumed: outputs identical");
        }
    }
    // Threads do not change the result either.
    assert_same_outputs(&dir.join("explicit-1-a"), &dir.join("explicit-2-a"));
    // A resume with another scene says what differs.
    let b = dir.join("explicit-1-b");
    let (code, err) = cli(&[
        "run",
        &tank,
        "--resume",
        b.to_str().unwrap(),
        "--set",
        "fluid.c0=40",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("the scene differs from the checkpoint's (fluid.c0: 32.0 → 40.0; output.every: 0.002 → 0.025; particles.reorder: 30 → 100)"), "{err}");
    let (code, err) = cli(&["run", "--resume", b.to_str().unwrap(), "--until", "1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--until 1 differs from the checkpoint's end time 0.02"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// SIGINT to a running process: it finishes the step, writes the checkpoint, closes the
/// recording (complete, readable) and exits 130 saying how to resume; resumed, it ends with the
/// outputs of a run that was never interrupted.
#[test]
fn ctrl_c_checkpoints_and_the_run_resumes_to_the_same_result() {
    let dir = scratch("sigint");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let args = |out: &Path| {
        vec![
            "run".to_string(),
            "dam-break".into(),
            "--until".into(),
            "0.03".into(),
            "--set".into(),
            "output.every=0.001".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let o = Command::new(bin()).args(args(&a)).output().unwrap();
    assert!(o.status.success());
    let child = Command::new(bin())
        .args(args(&b))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(b.join("particles.pvd"))
            .map(|t| t.matches("<DataSet").count())
            .unwrap_or(0);
        if n >= 3 {
            break;
        }
        assert!(start.elapsed().as_secs() < 120, "no frames");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    println!("{err}");
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        err.contains("checkpoint written; go on with `verisph run --resume"),
        "{err}"
    );
    assert!(recording(&b).complete);
    let o = Command::new(bin())
        .args(["run", "--resume", b.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_outputs(&a, &b);
    std::fs::remove_dir_all(&dir).ok();
}

/// A periodic checkpoint survives a kill: the process dies with its recording unfinished after
/// the second checkpoint (`--abort-after-frames`, as SIGKILL leaves it); `inspect` says it is
/// resumable, and the resumed run ends with the uninterrupted run's outputs.
#[test]
fn a_killed_run_resumes_from_its_last_periodic_checkpoint() {
    let dir = scratch("periodic");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let run = |out: &Path, extra: &[&str]| {
        let mut all = vec![
            "run",
            "dam-break",
            "--until",
            "0.02",
            "--set",
            "output.every=0.002",
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(extra);
        cli(&all)
    };
    assert_eq!(run(&a, &[]).0, 0);
    let (code, _) = run(
        &b,
        &["--checkpoint-every", "0.005", "--abort-after-frames", "8"],
    );
    assert_eq!(code, 3);
    assert!(!recording(&b).complete);
    let cp = verisph::sim::checkpoint::Checkpoint::read(&b).unwrap();
    println!("last checkpoint at t = {} s, step {}", cp.t, cp.step);
    assert!(
        (cp.t - 0.012).abs() < 1e-9,
        "checkpoints at the frames after 0.005 and 0.010 s"
    );
    let out = Command::new(bin())
        .args(["inspect", b.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        text.contains("aborted at t = ")
            && text.contains(&format!(
                "resumable: checkpoint at t = {} s, step {}",
                cp.t, cp.step
            )),
        "{text}"
    );
    let (code, err) = cli(&["run", "--resume", b.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_same_outputs(&a, &b);
    let out = Command::new(bin())
        .args(["inspect", b.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("finished at t = 0.02 s"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A full disk mid-run (a 1 MB tmpfs where the machine lets the test mount one, else a folder
/// made read-only mid-run): the run stops with the failing file and the system's reason, and
/// what was written before stays valid (the diagnostics CSV parses, the recording's complete
/// frames are recovered).
#[test]
fn a_full_disk_is_a_clear_error_and_keeps_what_was_written() {
    let dir = scratch("full");
    let mnt = dir.join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=1m",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let out = mnt.join("run");
    let child = Command::new(bin())
        .args([
            "run",
            "hydrostatic-tank",
            "--until",
            "0.1",
            "--set",
            "output.every=0.001",
            "--out",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    if !mounted {
        // No tmpfs: take the write permission away once a few frames exist.
        let start = std::time::Instant::now();
        while !std::fs::read_to_string(out.join("particles.pvd"))
            .is_ok_and(|t| t.matches("<DataSet").count() >= 3)
        {
            assert!(start.elapsed().as_secs() < 120);
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o555)).unwrap();
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("tmpfs mounted: {mounted}\n{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    let reason = if mounted {
        "No space left on device"
    } else {
        "Permission denied"
    };
    assert!(
        err.contains(reason) && err.contains(out.to_str().unwrap()),
        "{err}"
    );
    let csv = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(
        !rows.is_empty()
            && rows
                .iter()
                .all(|l| l.split(',').count() == verisph::diagnostics::COLUMNS.len()),
        "{csv}"
    );
    let rec = recording(&out);
    println!(
        "kept: {} CSV rows, {} recorded frames",
        rows.len(),
        rec.frames.len()
    );
    assert!(
        !rec.frames.is_empty()
            && rec
                .frames
                .iter()
                .all(|f| f.x.len() == rec.frames[0].x.len())
    );
    if mounted {
        let _ = Command::new("umount").arg(&mnt).status();
    } else {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o755));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// What `verisph inspect DIR` prints.
fn inspect_text(out: &std::path::Path) -> String {
    let o = Command::new(bin())
        .args(["inspect", out.to_str().unwrap()])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// SIGTERM, and SIGINT to a process that inherited SIGINT as ignored (`trap "" INT; exec`), are
/// handled like Ctrl-C: exit 130, a checkpoint, a closed recording.
#[test]
fn sigterm_and_an_inherited_ignored_sigint_are_handled() {
    let dir = scratch("signals");
    for (signal, shell) in [("-TERM", false), ("-INT", true)] {
        let out = dir.join(signal.trim_start_matches('-'));
        let run = format!(
            "{} run dam-break --until 0.05 --set output.every=0.001 --out {}",
            bin().display(),
            out.display()
        );
        let script = if shell {
            format!("trap '' INT; exec {run}")
        } else {
            format!("exec {run}")
        };
        let child = Command::new("sh")
            .args(["-c", &script])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        while !std::fs::read_to_string(out.join("particles.pvd"))
            .is_ok_and(|t| t.matches("<DataSet").count() >= 2)
        {
            assert!(start.elapsed().as_secs() < 120, "no frames");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let st = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!("{signal} (SIGINT ignored before exec: {shell}): {err}");
        assert_eq!(o.status.code(), Some(130), "{signal}: {err}");
        assert!(err.contains("checkpoint written; go on with"), "{err}");
        assert!(recording(&out).complete);
        let text = inspect_text(&out);
        assert!(
            text.contains("interrupted at t = ") && text.contains("resumable: checkpoint at t = "),
            "{text}"
        );
    }
    // A blown-up run: inspect says unstable, with the report, and not resumable.
    let out = dir.join("blown");
    let (code, _) = cli(&[
        "run",
        "dam-break",
        "--until",
        "0.02",
        "--set",
        "time.cfl=2.0",
        "--set",
        "time.force=2.0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    let text = inspect_text(&out);
    println!("{text}");
    assert!(
        text.contains("unstable at t = ")
            && text.contains("(end 0.02 s): the run went unstable")
            && text.contains("not resumable"),
        "{text}"
    );
    // --set errors name the override, not a line of a re-serialised text.
    let (code, err) = cli(&[
        "run",
        "dam-break",
        "--no-output",
        "--set",
        "fluid.c0=40",
        "--set",
        "physics.density=\"x\"",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--set physics.density=\"x\": unknown variant `x`, expected `summation` or `continuity` (scene scenes/dam-break.toml (built in))"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
