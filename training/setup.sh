#!/bin/sh
# Creates .venv-train (the training environment: torch on CPU, mujoco, onnx, onnxruntime,
# matplotlib) from training/requirements.txt. Run from anywhere; idempotent.
# torch from PyPI brings ~2.5 GB of CUDA wheels: expect a few minutes and the disk space.
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
VENV="$ROOT/.venv-train"
PY=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/pip" install -q -r "$ROOT/training/requirements.txt"
"$VENV/bin/python" -c "import torch, mujoco, onnx, onnxruntime, matplotlib; print('torch', torch.__version__, 'mujoco', mujoco.__version__, 'onnxruntime', onnxruntime.__version__)"
echo "ready: $VENV (MUJOCO_GL=osmesa is set by the scripts themselves)"
