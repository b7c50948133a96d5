#!/usr/bin/env bash
# Runs the benchmarks (not part of the tests): bench/FOUNDATION.md (camera node latency,
# replay timing, bag throughput beside Python mcap) and bench/BRIDGE.md (simulator camera
# rate and real-time factor) and bench/PERCEPTION.md (per-stage and graph latency, SPANet
# through ort beside Python onnxruntime and PyTorch). About 6 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --examples --quiet
launch_scripts/netns_run.sh .venv/bin/python bench/foundation.py
launch_scripts/netns_run.sh .venv/bin/python bench/bridge.py
launch_scripts/netns_run.sh .venv/bin/python bench/perception.py
