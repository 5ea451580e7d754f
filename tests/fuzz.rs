//! A seeded fuzz test of the loader, the set-up and the first steps (issue 13: "no panic,
//! ever"): every built-in scene mutated a few hundred ways (a number replaced by an extreme,
//! a line dropped, duplicated or moved, a value's type changed, the text truncated). Each
//! mutant must load or be refused with an error; one that loads must build and take its first
//! steps or stop with an error — a panic anywhere fails the test and prints the mutant. The
//! seed and the count are fixed, so a failure reproduces; the budget keeps it under a minute.

use verisph::scene::{Scene, Source, BUILTIN};
use verisph::sim::Simulation;

/// A small deterministic generator (64-bit LCG, Knuth's constants).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const EXTREMES: &[&str] = &[
    "0",
    "-1",
    "-0.0",
    "1e300",
    "-1e300",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "2",
    "0.5",
    "1e9",
    "\"x\"",
    "[]",
    "[1.0]",
    "true",
    "{}",
];

fn mutate(text: &str, g: &mut Lcg) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len();
    match g.below(6) {
        // A number (or the whole value) replaced by an extreme.
        0 | 1 => {
            let candidates: Vec<usize> = (0..n)
                .filter(|&i| lines[i].contains('=') && !lines[i].trim_start().starts_with('#'))
                .collect();
            if let Some(&i) = candidates.get(g.below(candidates.len())) {
                let (k, _) = lines[i].split_once('=').unwrap();
                lines[i] = format!("{k}= {}", EXTREMES[g.below(EXTREMES.len())]);
            }
        }
        2 => {
            lines.remove(g.below(n));
        }
        3 => {
            let i = g.below(n);
            let l = lines[i].clone();
            lines.insert(g.below(n), l);
        }
        4 => {
            let (i, j) = (g.below(n), g.below(n));
            lines.swap(i, j);
        }
        _ => {
            // Inside an array value: an element replaced.
            let candidates: Vec<usize> = (0..n)
                .filter(|&i| lines[i].contains('[') && lines[i].contains(','))
                .collect();
            if let Some(&i) = candidates.get(g.below(candidates.len())) {
                lines[i] =
                    lines[i].replacen(',', &format!(", {},", EXTREMES[g.below(EXTREMES.len())]), 1);
            } else {
                lines.truncate(g.below(n));
            }
        }
    }
    lines.join("\n")
}

#[test]
fn mutated_scenes_never_panic() {
    let mut g = Lcg(0x5eed_2026_1215);
    let start = std::time::Instant::now();
    let (mut errors, mut ran, mut big) = (0, 0, 0);
    let per_scene = 150;
    for (name, text) in BUILTIN {
        for k in 0..per_scene {
            let mutant = mutate(text, &mut g);
            let source = Source {
                file: format!("{name} mutant {k}"),
                text: mutant.clone(),
            };
            let outcome = std::panic::catch_unwind(|| -> Result<bool, String> {
                let scene = Scene::parse(&source, &[]).map_err(|e| e.to_string())?;
                // Keep the fuzz to what fits a test: big but valid scenes are the loader's and
                // the estimate's business (tested elsewhere), not the fuzz's.
                if scene.estimated_particles() > 2e4 {
                    return Ok(false);
                }
                let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
                for _ in 0..3 {
                    sim.step(f64::INFINITY).map_err(|e| e.to_string())?;
                }
                Ok(true)
            });
            match outcome {
                Err(_) => panic!("a mutant of scene {name} panicked:\n{mutant}"),
                Ok(Err(_)) => errors += 1,
                Ok(Ok(true)) => ran += 1,
                Ok(Ok(false)) => big += 1,
            }
        }
    }
    println!(
        "{} mutants in {:.1} s: {errors} refused or stopped with an error, {ran} loaded and took 3 steps, {big} loaded but too big to run here",
        BUILTIN.len() * per_scene,
        start.elapsed().as_secs_f64()
    );
    assert!(
        errors > 0 && ran > 0,
        "the mutations exercise both outcomes"
    );
}
