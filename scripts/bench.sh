#!/usr/bin/env bash
# Runs the benchmarks (not part of the tests) and writes bench/FOUNDATION.md.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --examples --quiet
launch_scripts/netns_run.sh .venv/bin/python bench/foundation.py
