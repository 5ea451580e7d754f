# verisph recipes. `just` alone lists them.
default:
    @just --list

# The test suite (the README's test command; CI runs exactly this).
test:
    cargo test

# The verification table on the built-in cases (add --full for full resolution).
verify *ARGS:
    cargo run --release -- verify {{ARGS}}

# Benchmarks: neighbour search, summation density and the dam-break step (divan, 1e4–1e6 particles, 1 and 2 threads); the implicit step split into assembly, solve and the rest (1e4, 1e5; LU and BiCGSTAB).
bench:
    cargo bench --bench neighbours
    cargo bench --bench solver
    cargo bench --bench isph

# Formatting and lints, as CI checks them.
lint:
    cargo fmt --check
    cargo clippy --all-targets -- -D warnings

fmt:
    cargo fmt

# Mutation test of the pair layer and the PPE (cargo-mutants on the production code): every
# mutant of the listed terms must fail one of the verification cases of `pair_layer_cases`.
mutants:
    cargo mutants -f src/pairs/terms.rs -f src/implicit/ppe.rs --re 'cleary_monaghan|divergence|continuity|pressure_acceleration |pressure_acceleration$|pressure_acceleration ->|Symmetric>::coeff|correction_moment|::coefficient|summation' -C --lib -- -- --ignored pair_layer_cases

# The production directories that the mutation sample and the diff run cover.
mutant_dirs := "-f 'src/kernel/*.rs' -f 'src/ops/*.rs' -f 'src/pairs/*.rs' -f 'src/physics/*.rs' -f 'src/integrate/*.rs' -f 'src/sim/*.rs' -f 'src/boundary/*.rs' -f 'src/geometry/*.rs' -f 'src/implicit/*.rs'"

# The tests a mutant must fail: every unit test of the library and the mutation profile of the
# verification cases (src/verify/profile.rs MUTATION_PROFILE), all in the library's own test
# binary, so that a mutant's build is one compilation of the crate and one link (77 s
# incremental here, against 223 s when the plain library, the CLI and two integration-test
# binaries were built too). `-C` passes the target selection to the build as well as the test
# run. The src/sim mutants also run the run driver's robustness tests (tests/robustness.rs:
# load errors, stops, reruns, resumes, signals, a full disk; they run the CLI), which need the
# plain library and the CLI built: `mutant_tests_sim`. The tests run under nextest (one process
# per test, two at a time), whose fail-fast ends the run at the first failing test, where
# libtest would finish every other test first; the mutation profile hands out its cheap cases
# first (src/verify/profile.rs).
mutant_tests := "--test-tool nextest -C --lib -- --run-ignored all -E 'not test(verlet_cases) and not test(pair_layer_cases)'"
mutant_tests_sim := "--test-tool nextest -C --lib -C --test=robustness -- --run-ignored all -E 'not test(verlet_cases) and not test(pair_layer_cases)'"
mutant_dirs_lib := "-f 'src/kernel/*.rs' -f 'src/ops/*.rs' -f 'src/pairs/*.rs' -f 'src/physics/*.rs' -f 'src/integrate/*.rs' -f 'src/boundary/*.rs' -f 'src/geometry/*.rs' -f 'src/implicit/*.rs'"

# A systematic sample of the production code's mutants: shard K of N, round-robin (every Nth
# mutant, not a block of consecutive ones), run in shuffled order so that a run stopped early
# is a random subsample of the shard. Two strata side by side, one job each: the eight
# directories whose tests are all in the library (mutants-lib/mutants.out, log
# mutants-lib.log) and src/sim with the run driver's robustness tests too (mutants-sim/...).
# Each stratum runs `--in-place` in a clone of HEAD of its own under target/ with a copy of
# target/mutants made by `cp -a` (cargo-mutants' own `--copy-target` loses the timestamps that
# cargo's fingerprints compare, cargo-mutants issue #403, and its first build then rebuilt
# every dependency, past the build limit when the cores were shared). Build the `mutants`
# profile first (`cargo test --profile mutants --lib --test robustness --no-run`). Summarise
# with `python3 scripts/mutants_summary.py mutants-lib/mutants.out mutants-sim/mutants.out`.
# ARGS go to cargo-mutants; to go on from a stopped sample, put its lists
# (verification/mutants/) in mutants-lib/mutants.out and mutants-sim/mutants.out and pass
# `--iterate` (it skips the mutants listed as caught or unviable).
mutants-sample SHARD="0/10" *ARGS:
    #!/usr/bin/env bash
    set -eu
    root=$(pwd)
    for s in lib sim; do
        tree="target/mutants-tree-$s"
        rm -rf "$tree"
        git clone -q . "$tree"
        mkdir -p "$tree/target"
        cp -a target/mutants "$tree/target/"
    done
    common="--in-place --profile mutants --baseline skip --timeout 300 --build-timeout 900 --shard {{SHARD}} --sharding round-robin --shuffle"
    (cd target/mutants-tree-lib && cargo mutants $common --output "$root/mutants-lib" {{ARGS}} {{mutant_dirs_lib}} {{mutant_tests}}) > mutants-lib.log 2>&1 &
    (cd target/mutants-tree-sim && cargo mutants $common --output "$root/mutants-sim" {{ARGS}} -f 'src/sim/*.rs' {{mutant_tests_sim}}) > mutants-sim.log 2>&1 &
    wait
    python3 scripts/mutants_summary.py mutants-lib/mutants.out mutants-sim/mutants.out

# The mutants of the sensors' sampling and the recording's point clouds (src/probes.rs: the
# probes' Shepard interpolation and the gauges' scan; src/output/mcap.rs: the Foxglove point
# cloud and its decoding), against the unit tests of `probes` and `output` and the sensor cases
# (src/verify/profile.rs SENSOR_CASES). `--max-fail 1:immediate`: a mutant that a unit test
# catches ends the sensor cases still running (nextest's default waits for them, 47-74 s a
# mutant). Build the `mutants` profile first (`cargo test --profile
# mutants --lib --no-run`). verification/mutants/2026-12-25-sensors.md is its record.
mutants-sensors *ARGS:
    cargo mutants --in-place --profile mutants --baseline skip --timeout 600 --build-timeout 900 -f src/probes.rs -f src/output/mcap.rs --re 'in (sums|sample_probe|sample_gauge|point_cloud|frame_of)$|(sums|sample_probe|fluid_fraction|sample_gauge|point_cloud|frame_of) ->' {{ARGS}} --test-tool nextest -C --lib -- --run-ignored all --max-fail 1:immediate -E 'test(probes::) or test(output::) or test(sensor_cases)'

# The mutants of what changed in the production directories since BASE (cargo mutants --in-diff).
mutants-diff BASE="origin/main":
    git diff {{BASE}} -- src/ > target/mutants.diff
    cargo mutants -j 2 --copy-target true --profile mutants --timeout 300 --build-timeout 900 --in-diff target/mutants.diff {{mutant_dirs}} {{mutant_tests_sim}}

# The dissertation's figures (issue 14): PNG, SVG and CSV into paper/out/ (`just paper --quick`
# for a first look in seconds, `just paper --fig 42` for one figure). Index: paper/README.md.
paper *ARGS:
    cargo run --release -- paper {{ARGS}}

# Deeper fuzzing outside CI (cargo-fuzz, libFuzzer, nightly): TARGET is `scene` (a scene file:
# load, build, three steps) or `expr` (a scene expression); SECONDS bounds the run. Seeds: the
# built-in scenes. A finding lands in fuzz/artifacts/TARGET/ (replay: cargo +nightly fuzz run
# TARGET fuzz/artifacts/TARGET/FILE).
fuzz TARGET="scene" SECONDS="600":
    mkdir -p fuzz/corpus/scene fuzz/corpus/expr
    cp scenes/*.toml fuzz/corpus/scene/
    printf 'x*x + y*y <= 1' > fuzz/corpus/expr/disc
    printf -- '-100*x + math::sin(pi*y)' > fuzz/corpus/expr/field
    cargo +nightly fuzz run {{TARGET}} -- -max_total_time={{SECONDS}} -rss_limit_mb=4096

# A speed–accuracy study (verification/studies/NAME.toml, or a path), release build; ARGS such
# as --shard K/N or --out DIR go to `verisph study`.
study NAME *ARGS:
    cargo run --release -- study {{NAME}} {{ARGS}}
