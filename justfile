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

# Benchmarks (release mode).
bench:
    cargo bench --locked

# Rebuild the reports of every environment.
report:
    for p in pipelines/env*.toml; do cargo run --release -- run "$p"; done
