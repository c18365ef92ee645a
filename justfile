# Daily loop. Nothing here is needed for the README's two commands.

default: test

# Run a pipeline (default: environment 2).
run pipeline="pipelines/env2.toml":
    cargo run --release -- run {{pipeline}}

# All tests, as CI runs them (interop tests need .venv; see .ci/run).
test:
    cargo test --locked

# Everything CI does, from scratch: Python readers, then the tests.
ci:
    .ci/run

fmt:
    cargo fmt --all

lint:
    cargo fmt --all -- --check
    cargo clippy --all-targets --locked -- -D warnings

# Benchmarks (release mode): the rasteriser, the wind solver (MLUPS), planning per part.
bench:
    cargo bench --locked
    cargo run --release --locked -- bench lbm
    cargo run --release --locked -- bench plan

# Fuzz the binary log parsers (needs nightly and cargo-fuzz).
fuzz target="usd":
    cargo +nightly fuzz run {{target}}

# Rebuild the reports of every environment.
report:
    for p in pipelines/env*.toml; do cargo run --release -- run "$p"; done
