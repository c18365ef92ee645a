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
    cargo run --release --locked -- bench pipeline --repeats 3
    cargo run --release --locked -- bench capture

# The GPU backend: set-up apart from stepping, MLUPS against the card's copy bandwidth.
bench-gpu:
    cargo run --release --locked -- bench lbm --solver gpu --large-steps 2000

# Fuzz the binary log parsers (needs nightly and cargo-fuzz).
fuzz target="usd":
    cargo +nightly fuzz run {{target}}

# Rebuild reports/: every environment, simulated and replayed, and the tables across them. On the
# CPU, as CI does: a GPU's f32 rounding differs, and reports/ is compared byte for byte.
# --overwrite: reports/ is wholly wespr's, and a fresh clone has no manifest saying so.
report:
    cargo run --release --locked -- run --solver cpu --overwrite pipelines/all.toml

# Regenerate the shipped uSD flight logs from the simulator and the synthetic captures from the
# scenes (datasets/README.md says how they were made); then `just report` replays them.
datasets:
    for e in env1 env2 env3; do \
        cargo run --release --locked -- -q run pipelines/$e.toml && \
        rm -f datasets/$e/flights/*.usd && \
        cargo run --release --locked -- -q export usd $e:fly --out-dir datasets/$e/flights --force; \
    done
    cargo run --release --locked -- capture render pipelines/env1.toml --out datasets/env1/capture --seed 0 --force
    cargo run --release --locked -- capture render pipelines/env2.toml --out datasets/env2/capture --seed 0 --force
    cargo run --release --locked -- capture render pipelines/env3.toml --out datasets/env3/capture --seed 0 --cloud-format pcd --force

# Render env2's recording as the Rerun viewer shows it, headless on lavapipe, into docs/
# (docs/recording.md says what to look for); after `just report`.
screenshot:
    scripts/render-recording reports/env2/env2.rrd docs/recording-env2.png 1600x900
