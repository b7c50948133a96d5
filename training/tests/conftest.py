"""pytest setup of the training tests: training/ on the import path, torch on 2 threads."""

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

try:
    import torch

    torch.set_num_threads(2)
except ImportError:  # the crop tests run without torch
    pass


def pytest_configure(config):
    # torch.onnx's TorchScript exporter (used on purpose: dynamic_axes, no onnxscript
    # rewrites) warns that it is deprecated on every call.
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning")
    config.addinivalue_line("filterwarnings", "ignore::UserWarning:torch.*")
