//! Deeper fuzzing of the scene loader, the set-up and the first steps (issue 13), outside CI:
//! `just fuzz scene 600` (cargo-fuzz, libFuzzer, nightly). The input is taken as the text of a
//! scene file; it must load or be refused with an error, and a scene that loads must build and
//! take its first steps or stop with an error. A panic, an abort or a stack overflow is a
//! finding (libFuzzer writes the input to fuzz/artifacts/scene/). The seeded test
//! `tests/fuzz.rs` runs the same contract in CI over mutants of the built-in scenes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use verisph::scene::{Scene, Source};
use verisph::sim::Simulation;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let source = Source {
        file: "fuzz input".into(),
        text: text.to_string(),
    };
    let Ok(scene) = Scene::parse(&source, &[]) else {
        return;
    };
    // Big but valid scenes are the estimate's business (a refusal or a long run), not the fuzz's.
    if scene.estimated_particles() > 2e4 {
        return;
    }
    let Ok(mut sim) = Simulation::new(scene) else {
        return;
    };
    for _ in 0..3 {
        if sim.step(f64::INFINITY).is_err() {
            return;
        }
    }
});
