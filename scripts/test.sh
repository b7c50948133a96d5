#!/usr/bin/env bash
# Runs every test: formatting and lints, the Rust unit and integration tests, and the
# Python tests against peers nobody here wrote (Cyclone DDS, Python mcap, rosbags),
# which run inside a loopback-only network namespace so DDS never leaves this machine.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS=0
step() { echo "== [$((SECONDS / 60)) min $((SECONDS % 60)) s] $*"; }
scripts/setup.sh

step "cargo fmt --check"
cargo fmt --all -- --check
step "the vendored RustDDS and ros2-client are their crates.io releases plus third_party/patches"
scripts/vendor_patches.sh check
step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --quiet -- -D warnings
step "cargo test"
cargo test --workspace --release --quiet 2>&1 | tee target/cargo-test.log
step "RustDDS's own unit tests, with the feeding patches (third_party/rustdds, in a loopback-only network namespace)"
cargo fetch --quiet --locked --manifest-path third_party/rustdds/Cargo.toml
launch_scripts/netns_run.sh cargo test --offline --locked --quiet --manifest-path third_party/rustdds/Cargo.toml \
  --lib --features security --target-dir target/rustdds-tests
step "the discovery probe node in Humble's wire format (tests/test_discovery_info.py)"
cargo build --release --quiet -p feeding-node-shell --example discovery_node --no-default-features --features humble
cp target/release/examples/discovery_node target/release/examples/discovery_node_humble
cargo build --release --quiet -p feeding-node-shell --example discovery_node
step "pytest (in a loopback-only network namespace)"
MUJOCO_GL=osmesa launch_scripts/netns_run.sh .venv/bin/python -m pytest tests -q -p no:cacheprovider --durations=20 "$@"
step "pytest: the training helpers that need no PyTorch (crop equivalence with crop.rs, dataset labels)"
MUJOCO_GL=osmesa .venv/bin/python -m pytest training/tests/test_crop.py training/tests/test_dataset.py -q -p no:cacheprovider
step "done"
