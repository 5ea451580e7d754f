# verisph recipes. `just` alone lists them.
default:
    @just --list

# The test suite (the README's test command; CI runs exactly this).
test:
    cargo test

# The verification table on the built-in cases (add --full for full resolution).
verify *ARGS:
    cargo run --release -- verify {{ARGS}}

# Benchmarks (divan): neighbour search, summation density and the dam-break step, 1e4–1e6 particles, 1 and 2 threads.
bench:
    cargo bench --bench neighbours
    cargo bench --bench solver

# Formatting and lints, as CI checks them.
lint:
    cargo fmt --check
    cargo clippy --all-targets -- -D warnings

fmt:
    cargo fmt
