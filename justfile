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
    cargo mutants -f src/pairs/terms.rs -f src/implicit/ppe.rs --re 'cleary_monaghan|divergence|continuity|pressure_acceleration |pressure_acceleration$|pressure_acceleration ->|Symmetric>::coeff|correction_moment|::coefficient|summation' -- --test verification -- --ignored pair_layer_cases
