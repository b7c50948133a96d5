"""pytest setup of the training tests: training/ on the import path, torch on 2 threads."""

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

try:
    import torch

    torch.set_num_threads(2)
    # torch.onnx's export imports torch._dynamo and with it triton, which bundles its own
    # LLVM: imported after MuJoCo has rendered through OSMesa (Mesa's llvmpipe, another
    # LLVM) it segfaults the process (seen with torch 2.15, triton 3.9, Debian 12's Mesa).
    # Loaded first, both work. The training scripts never render and export in one process.
    import torch._dynamo  # noqa: F401
except ImportError:  # the crop tests run without torch
    pass


def pytest_configure(config):
    # torch.onnx's TorchScript exporter (used on purpose: dynamic_axes, no onnxscript
    # rewrites) warns that it is deprecated on every call.
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning")
    config.addinivalue_line("filterwarnings", "ignore::UserWarning:torch.*")
