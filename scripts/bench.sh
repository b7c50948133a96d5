#!/usr/bin/env bash
# Runs every benchmark (not part of the tests) and collects them in bench/RESULTS.md:
# transport against Cyclone DDS (bench/TRANSPORT.md), perception per stage and through the
# graph with SPANet beside Python onnxruntime and PyTorch (PERCEPTION.md), scaling with items
# and image size (SCALING.md, scaling.png), the foundation: camera node, replay timing, MCAP
# against Python mcap, bag info on 1 GB (FOUNDATION.md), the control loop and stop delay
# (CONTROL.md), the simulator (BRIDGE.md). About 20 minutes; run it on an otherwise idle
# machine (2 cores: anything else running moves the figures).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
if [[ ! -x .venv-train/bin/python ]]; then
  echo "bench.sh: no .venv-train: PyTorch eager will not be measured (training/setup.sh makes it)" >&2
fi
cargo build --release --workspace --examples --quiet
run() { echo "== $*"; launch_scripts/netns_run.sh .venv/bin/python "$@"; }
run bench/transport.py
run bench/perception.py
run bench/scaling.py
run bench/foundation.py
run bench/control.py 20
run bench/bridge.py
.venv/bin/python bench/results.py
