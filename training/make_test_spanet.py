#!/usr/bin/env python3
"""Builds the TEST SPANet `models/test_spanet.onnx` and its card `models/test_spanet.card.yaml`.

A fixed-weight graph built with onnx.helper, NOT a trained model: it has the same contract
as the trained SPANet (inputs `image` [N, 3, S, S] and `env` [N, 3] one-hot, outputs
`output` [N, 10] and `features` [N, 6]) and outputs that a test can compute by hand:

- features = [mean R, mean G, mean B of the crop (x = pixel / 255), env one-hot (3)];
- rates (6) = sigmoid(features @ W + B) with W, B below;
- axis end points = (0.3, 0.2) and (0.7, 0.8) in the crop, whatever the input;
- output = [p1x, p1y, p2x, p2y, VS0, VS90, TV0, TV90, TA0, TA90].

The Rust tests of feeding-spanet recompute W and B from the formulas here (keep them in step).
Run: .venv/bin/python training/make_test_spanet.py  (needs the pinned `onnx` package).
"""

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

SIZE = 64
ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "models"
POINTS = np.asarray([0.3, 0.2, 0.7, 0.8], dtype=np.float32)


def weights():
    """W[i, k] = (6 * i + k) / 36 - 0.5 scaled by 4; B[k] = 0.1 * k - 0.25."""
    w = (np.arange(36, dtype=np.float32).reshape(6, 6) / 36.0 - 0.5) * 4.0
    b = np.arange(6, dtype=np.float32) * 0.1 - 0.25
    return w.astype(np.float32), b.astype(np.float32)


def build() -> onnx.ModelProto:
    w, b = weights()
    inits = [
        numpy_helper.from_array(w, "W"),
        numpy_helper.from_array(b, "B"),
        numpy_helper.from_array(np.zeros((6, 4), np.float32), "Zero"),
        numpy_helper.from_array(POINTS, "P"),
    ]
    nodes = [
        helper.make_node("ReduceMean", ["image"], ["chan_mean"], axes=[2, 3], keepdims=0),
        helper.make_node("Concat", ["chan_mean", "env"], ["features"], axis=1),
        helper.make_node("MatMul", ["features", "W"], ["logits0"]),
        helper.make_node("Add", ["logits0", "B"], ["logits"]),
        helper.make_node("Sigmoid", ["logits"], ["rates"]),
        helper.make_node("MatMul", ["features", "Zero"], ["zero_pts"]),
        helper.make_node("Add", ["zero_pts", "P"], ["points"]),
        helper.make_node("Concat", ["points", "rates"], ["output"], axis=1),
    ]
    graph = helper.make_graph(
        nodes,
        "test_spanet",
        [
            helper.make_tensor_value_info("image", TensorProto.FLOAT, ["N", 3, SIZE, SIZE]),
            helper.make_tensor_value_info("env", TensorProto.FLOAT, ["N", 3]),
        ],
        [
            helper.make_tensor_value_info("output", TensorProto.FLOAT, ["N", 10]),
            helper.make_tensor_value_info("features", TensorProto.FLOAT, ["N", 6]),
        ],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="make_test_spanet.py")
    model.ir_version = 8
    helper.set_model_props(model, {"card": "test_spanet.card.yaml", "provenance": "built by training/make_test_spanet.py; not trained"})
    onnx.checker.check_model(model)
    return model


CARD = f"""# Model card of models/test_spanet.onnx. Read by feeding-spanet (nodes/spanet).
name: test_spanet
provenance: "built by training/make_test_spanet.py; not trained"
test_model: true
description: >-
  A fixed-weight TEST graph, not a trained SPANet. features = per-channel crop mean (x =
  pixel / 255) then the env one-hot; rates = sigmoid(features @ W + B); axis end points
  fixed at (0.3, 0.2) and (0.7, 0.8) of the crop. See training/make_test_spanet.py.
model_file: test_spanet.onnx
input:
  name: image
  size: {SIZE}
  color_order: RGB
  # x = (pixel * scale - mean[c]) / std[c]
  scale: 0.00392156862745098
  mean: [0.0, 0.0, 0.0]
  std: [1.0, 1.0, 1.0]
  # Square window centred on the box, side = long side * (1 + 2 * crop_margin).
  crop_margin: 0.1
  pad_value: [255, 255, 255]
env_input:
  name: env
  order: [ISOLATED, WALL, STACK]
outputs:
  rates:
    name: output
    layout: [p1x, p1y, p2x, p2y, VS0, VS90, TV0, TV90, TA0, TA90]
  features:
    name: features
    size: 6
"""


def main() -> None:
    OUT.mkdir(exist_ok=True)
    onnx.save(build(), OUT / "test_spanet.onnx")
    (OUT / "test_spanet.card.yaml").write_text(CARD)
    print(f"wrote {OUT / 'test_spanet.onnx'} ({(OUT / 'test_spanet.onnx').stat().st_size} bytes)")


if __name__ == "__main__":
    main()
