"""Converts a SPANet checkpoint of the lab's public code (personalrobotics
bite_selection_package ``model/spanet.py`` class ``SPANet``, also in ada_feeding's
``adapters/spanet/spanet.py``) to this project's ONNX contract (see training/spanet.py),
with a model card, so a lab with its own trained SPANet can drop it into models/.

  .venv-train/bin/python training/convert_lab_checkpoint.py CHECKPOINT.pth --out out/lab_spanet.onnx

The lab's layout (state-dict keys; RGB only, the depth branch is in the file but unused
when use_depth is False, the default): ``conv_init_rgb`` (7x7 3->16, BN, 3x3 16->32, BN,
max pool), ``conv_layers_top`` (3x3 32->64, 64->128, 128->256, each BN + max pool: 144 ->
9), ``conv_layers_bot`` (3x3 256->256 + BN, applied 3 times as a residual), flatten
9*9*256, concatenated with the 3-vector ``loc_type`` when use_wall (the default), then
``linear_layers`` (Linear -> 2048, BN1d, ReLU, Linear -> 2048, BN1d, ReLU) and ``final``
(Linear -> 10) through a sigmoid; ``features`` is the output of ``linear_layers``. Input
144x144 RGB, ``transforms.ToTensor()`` only (x = pixel / 255), the box letterboxed onto
black. The converted card says so: scale 1/255, mean 0, std 1, pad [0, 0, 0], crop margin
0 (the node's square crop of the box; the lab padded with black where the node shows the
image around the box). Env order: the lab's ``loc_type`` default is [1, 0, 0] = isolated;
[ISOLATED, WALL, STACK] (STACK = on lettuce) is assumed to be its order.

The linear sizes (2048) are read from the checkpoint. Checkpoints may be a bare state
dict or a dict holding it under 'net', 'state_dict' or 'model'; a 'module.' prefix
(DataParallel) is removed.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from common import log  # noqa: E402

LAB_SIZE = 144
FLAT = 9 * 9 * 256


class ConvertError(ValueError):
    """A checkpoint that is not of the lab's SPANet layout (the message says what differs)."""


def build_lab_model(n_env: int = 3, n_linear: int = 2048, n_features: int = 2048, n_out: int = 10):
    """A module with the lab's SPANet state-dict layout (RGB path; the depth branch and the
    merge conv exist so that the lab's state dicts load with strict=True)."""
    import torch
    import torch.nn as nn

    class LabSPANet(nn.Module):
        def __init__(self):
            super().__init__()
            self.conv_init_rgb = nn.Sequential(
                nn.Conv2d(3, 16, 7, padding=3), nn.BatchNorm2d(16), nn.ReLU(),
                nn.Conv2d(16, 32, 3, padding=1), nn.BatchNorm2d(32), nn.MaxPool2d(2), nn.ReLU())
            self.conv_init_depth = nn.Sequential(
                nn.Conv2d(1, 16, 11, padding=5), nn.BatchNorm2d(16), nn.ReLU(),
                nn.Conv2d(16, 32, 3, padding=1), nn.BatchNorm2d(32), nn.MaxPool2d(2), nn.ReLU())
            self.conv_merge = nn.Sequential(nn.Conv2d(64, 32, 3, padding=1), nn.BatchNorm2d(32), nn.ReLU())
            self.conv_layers_top = nn.Sequential(
                nn.Conv2d(32, 64, 3, padding=1), nn.BatchNorm2d(64), nn.MaxPool2d(2), nn.ReLU(),
                nn.Conv2d(64, 128, 3, padding=1), nn.BatchNorm2d(128), nn.MaxPool2d(2), nn.ReLU(),
                nn.Conv2d(128, 256, 3, padding=1), nn.BatchNorm2d(256), nn.MaxPool2d(2), nn.ReLU())
            self.conv_layers_bot = nn.Sequential(nn.Conv2d(256, 256, 3, padding=1), nn.BatchNorm2d(256), nn.ReLU())
            self.n_env = n_env
            self.linear_layers = nn.Sequential(
                nn.Linear(FLAT + n_env, n_linear), nn.BatchNorm1d(n_linear), nn.ReLU(),
                nn.Linear(n_linear, n_features), nn.BatchNorm1d(n_features), nn.ReLU())
            self.final = nn.Linear(n_features, n_out)

        def forward(self, rgb, loc_type):
            out = self.conv_layers_top(self.conv_init_rgb(rgb))
            for _ in range(3):
                out = self.conv_layers_bot(out) + out
            out = out.reshape(-1, FLAT)
            if self.n_env:
                out = torch.cat((out, loc_type), dim=1)
            out = self.linear_layers(out)
            return torch.sigmoid(self.final(out)), out

    return LabSPANet()


def build_contract_model(lab):
    """The lab module behind this project's inputs and outputs (image, env -> output,
    features). A lab model without the env input still takes ``env`` (multiplied by 0,
    so the input stays in the graph as the contract requires)."""
    import torch
    import torch.nn as nn

    class Contract(nn.Module):
        def __init__(self):
            super().__init__()
            self.lab = lab

        def forward(self, image, env):
            if self.lab.n_env:
                return self.lab(image, env)
            out, feats = self.lab(image, env)
            return out + 0.0 * env.sum(1, keepdim=True), feats

    return Contract().eval()


def load_state_dict(path: Path) -> dict:
    import torch

    try:
        obj = torch.load(str(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ConvertError(f"{path}: no such file") from None
    except Exception as e:  # noqa: BLE001 - torch raises many kinds; say which file
        raise ConvertError(f"{path}: not a PyTorch checkpoint that loads without code ({e})") from None
    if isinstance(obj, dict):
        for key in ("net", "state_dict", "model"):
            if key in obj and isinstance(obj[key], dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict) or not obj:
        raise ConvertError(f"{path}: holds no state dict")
    return {(k[7:] if k.startswith("module.") else k): v for k, v in obj.items()}


def infer_layout(sd: dict) -> dict:
    need = ["conv_init_rgb.0.weight", "conv_layers_top.8.weight", "conv_layers_bot.0.weight",
            "linear_layers.0.weight", "linear_layers.3.weight", "final.weight"]
    missing = [k for k in need if k not in sd]
    if missing:
        dense = any(k.startswith("features_rgb.") for k in sd)
        raise ConvertError(f"not the lab's SPANet layout: missing {missing}"
                           + ("; this looks like the lab's DenseSPANet, which is not supported" if dense else ""))
    n_in = int(sd["linear_layers.0.weight"].shape[1])
    n_env = n_in - FLAT
    if n_env not in (0, 3):
        raise ConvertError(f"linear_layers.0 takes {n_in} inputs = 9*9*256 + {n_env}: only an env vector of 3 "
                           f"([ISOLATED, WALL, STACK]) or none is supported")
    n_out = int(sd["final.weight"].shape[0])
    if n_out != 10:
        raise ConvertError(f"final layer has {n_out} outputs; the contract needs 10 "
                           f"[p1x, p1y, p2x, p2y, VS0, VS90, TV0, TV90, TA0, TA90]")
    return {"n_env": n_env, "n_linear": int(sd["linear_layers.0.weight"].shape[0]),
            "n_features": int(sd["linear_layers.3.weight"].shape[0]), "n_out": n_out}


def convert(checkpoint: Path, out: Path, opset: int = 17, check: bool = True) -> dict:
    import torch

    common.set_threads()
    sd = load_state_dict(Path(checkpoint))
    layout = infer_layout(sd)
    lab = build_lab_model(**layout)
    try:
        lab.load_state_dict(sd, strict=True)
    except RuntimeError as e:
        raise ConvertError(f"{checkpoint}: does not load into the lab's layout: {e}") from None
    model = build_contract_model(lab)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    x = torch.zeros(2, 3, LAB_SIZE, LAB_SIZE)
    e = torch.zeros(2, 3)
    e[:, 0] = 1
    torch.onnx.export(model, (x, e), str(out), input_names=["image", "env"], output_names=["output", "features"],
                      dynamic_axes={k: {0: "N"} for k in ("image", "env", "output", "features")},
                      opset_version=opset, dynamo=False, do_constant_folding=True)
    import onnx

    onnx.checker.check_model(str(out))
    log(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    worst = None
    if check:
        worst = parity(model, out)
    card = write_card(out, checkpoint, layout)
    return {"onnx": str(out), "card": str(card), "layout": layout, "max_abs_diff": worst}


def parity(model, path: Path, tol: float = 1e-4) -> float:
    """onnxruntime against torch at batch 1 and 7, every environment: max abs diff."""
    import torch

    sess = common.onnx_runtime_session(path)
    g = torch.Generator().manual_seed(0)
    worst = 0.0
    for n in (1, 7):
        x = torch.rand(n, 3, LAB_SIZE, LAB_SIZE, generator=g)
        env = torch.nn.functional.one_hot(torch.arange(n) % 3, 3).float()
        with torch.no_grad():
            o, f = model(x, env)
        ro, rf = sess.run(["output", "features"], {"image": x.numpy(), "env": env.numpy()})
        worst = max(worst, float(np.abs(ro - o.numpy()).max()), float(np.abs(rf - f.numpy()).max()))
    if worst >= tol:
        raise ConvertError(f"{path}: onnxruntime differs from torch by {worst:.2e}")
    log(f"{path}: onnxruntime == torch at batch 1 and 7 (max abs diff {worst:.1e})")
    return worst


def write_card(onnx_path: Path, checkpoint: Path, layout: dict) -> Path:
    p = Path(onnx_path)
    card_path = p.with_name((p.name[:-5] if p.name.endswith(".onnx") else p.name) + ".card.yaml")
    card = {
        "name": "spanet",
        "model_file": p.name,
        "provenance": (f"converted by `training/convert_lab_checkpoint.py {checkpoint}` on {common.today()} from the "
                       f"lab's SPANet layout (personalrobotics bite_selection_package); trained by whoever "
                       f"trained that checkpoint, on their data"),
        "description": ("The lab's SPANet (RGB, 144x144, two linear layers of "
                        f"{layout['n_linear']}/{layout['n_features']} after the conv base). Its crop was the "
                        "box letterboxed onto black; the node crops a square of the box's long side (margin 0) "
                        "with the image around the box, padding with black only outside the image."),
        "input": {"name": "image", "dtype": "float32", "layout": "NCHW", "size": LAB_SIZE, "color_order": "RGB",
                  "scale": 1.0 / 255.0, "mean": [0.0, 0.0, 0.0], "std": [1.0, 1.0, 1.0], "crop_margin": 0.0,
                  "pad_value": [0, 0, 0]},
        "env_input": {"name": "env", "order": ["ISOLATED", "WALL", "STACK"],
                      "used": bool(layout["n_env"])},
        "outputs": {"rates": {"name": "output",
                              "layout": ["p1x", "p1y", "p2x", "p2y", "VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]},
                    "features": {"name": "features", "size": layout["n_features"]}},
        "metrics": {},
    }
    card_path.write_text("# Model card of a converted lab SPANet checkpoint (training/convert_lab_checkpoint.py).\n"
                         + common.yaml_dump(card))
    return card_path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", type=Path, help="the lab's .pth (state dict, or a dict with 'net')")
    p.add_argument("--out", type=Path, default=common.ROOT / "out" / "lab_spanet.onnx")
    p.add_argument("--opset", type=int, default=17)
    a = p.parse_args(argv)
    try:
        res = convert(a.checkpoint, a.out, a.opset)
    except ConvertError as e:
        print(f"convert_lab_checkpoint: {e}", file=sys.stderr)
        return 2
    print(f"{res['onnx']} and {res['card']} (layout {res['layout']}, max abs diff {res['max_abs_diff']:.1e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
