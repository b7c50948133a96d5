#!/usr/bin/env python3
"""Builds the TEST detector `models/test_detector.onnx` and its card `models/test_detector.card.yaml`.

This is a fixed-weight graph built with onnx.helper, NOT a trained model. It exists so the
detection node can be tested end to end with outputs that are known and deterministic:

- input `image`: float32 [1, 3, 240, 320], NCHW, RGB, x = pixel / 255 (mean 0, std 1);
- "darkness" per pixel and channel: d = 1 - x (a white plate is 0);
- anchors: a fixed grid of 32x32 px windows with stride 16 px over the 320x240 input
  (19 columns x 14 rows = 266 anchors, row-major: anchor k = row * 19 + col);
- `scores` [266]: the mean darkness over the anchor's window and the three channels
  (AveragePool 32/16, then the channel mean) - the fraction of "non-white" in the window;
- `class_ids` [266] int64: the channel (0 R, 1 G, 2 B) with the largest mean value x in the
  window, i.e. the dominant colour: 0 red_food, 1 green_food, 2 blue_food;
- `boxes` [266, 4]: the anchors themselves, x1 y1 x2 y2 in input pixels (zero regression).

Score threshold and NMS are done by the node (feeding-detection), so they stay parameters.
Run: .venv/bin/python training/make_test_detector.py  (needs the pinned `onnx` package).
"""

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

H, W = 240, 320
ANCHOR, STRIDE = 32, 16
CLASS_NAMES = ["red_food", "green_food", "blue_food"]
ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "models"


def anchors() -> np.ndarray:
    rows = (H - ANCHOR) // STRIDE + 1
    cols = (W - ANCHOR) // STRIDE + 1
    out = []
    for r in range(rows):
        for c in range(cols):
            x1, y1 = c * STRIDE, r * STRIDE
            out.append([x1, y1, x1 + ANCHOR, y1 + ANCHOR])
    return np.asarray(out, dtype=np.float32)


def build() -> onnx.ModelProto:
    a = anchors()
    n = a.shape[0]
    one = numpy_helper.from_array(np.asarray(1.0, dtype=np.float32), "one")
    anchors_t = numpy_helper.from_array(a, "anchors")
    flat = numpy_helper.from_array(np.asarray([n], dtype=np.int64), "flat_shape")
    nodes = [
        helper.make_node("Sub", ["one", "image"], ["dark"]),
        helper.make_node(
            "AveragePool", ["dark"], ["dark_pool"], kernel_shape=[ANCHOR, ANCHOR], strides=[STRIDE, STRIDE]
        ),
        helper.make_node("ReduceMean", ["dark_pool"], ["score_map"], keepdims=1, axes=[1]),
        helper.make_node("Reshape", ["score_map", "flat_shape"], ["scores"]),
        helper.make_node(
            "AveragePool", ["image"], ["color_pool"], kernel_shape=[ANCHOR, ANCHOR], strides=[STRIDE, STRIDE]
        ),
        helper.make_node("ArgMax", ["color_pool"], ["class_map"], axis=1, keepdims=1),
        helper.make_node("Reshape", ["class_map", "flat_shape"], ["class_ids"]),
        helper.make_node("Identity", ["anchors"], ["boxes"]),
    ]
    graph = helper.make_graph(
        nodes,
        "test_detector",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, H, W])],
        [
            helper.make_tensor_value_info("boxes", TensorProto.FLOAT, [n, 4]),
            helper.make_tensor_value_info("scores", TensorProto.FLOAT, [n]),
            helper.make_tensor_value_info("class_ids", TensorProto.INT64, [n]),
        ],
        initializer=[one, anchors_t, flat],
    )
    # opset 17: ReduceMean still takes `axes` as an attribute.
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="make_test_detector.py")
    model.ir_version = 8
    helper.set_model_props(
        model,
        {"card": "test_detector.card.yaml", "provenance": "built by training/make_test_detector.py; not trained"},
    )
    onnx.checker.check_model(model)
    return model


CARD = f"""# Model card of models/test_detector.onnx. Read by feeding-detection (nodes/detection).
name: test_detector
provenance: "built by training/make_test_detector.py; not trained"
test_model: true
description: >-
  A fixed-weight TEST graph, not a trained detector. Anchors are a fixed grid of
  {ANCHOR}x{ANCHOR} px windows with stride {STRIDE} px over the {W}x{H} input (19 x 14 = 266, row-major).
  scores = mean over the window and the 3 channels of (1 - x), the fraction of
  "non-white" (a white plate scores 0, a pure red/green/blue patch 2/3, black 1).
  class_ids = argmax over channels of the window's mean x (the dominant colour).
  boxes = the anchors (no regression). Score threshold and NMS are done by the node.
model_file: test_detector.onnx
input:
  name: image
  dtype: float32
  layout: NCHW
  shape: [1, 3, {H}, {W}]
  color_order: RGB
  # The colour image is scaled to fit (aspect kept) and padded, centred, with this value
  # (white: padding is plate, not food).
  resize: letterbox
  pad_value: 255
  # x = (pixel * scale - mean[c]) / std[c]
  scale: 0.00392156862745098
  mean: [0.0, 0.0, 0.0]
  std: [1.0, 1.0, 1.0]
outputs:
  boxes:
    name: boxes
    shape: [266, 4]
    meaning: "x1, y1, x2, y2 in input (letterboxed) pixels, float32"
  scores:
    name: scores
    shape: [266]
    meaning: "detection score in [0, 1], float32"
  class_ids:
    name: class_ids
    shape: [266]
    meaning: "index into class_names, int64"
class_names: [{", ".join(CLASS_NAMES)}]
"""


def main() -> None:
    OUT.mkdir(exist_ok=True)
    model = build()
    onnx.save(model, OUT / "test_detector.onnx")
    (OUT / "test_detector.card.yaml").write_text(CARD)
    print(f"wrote {OUT / 'test_detector.onnx'} ({(OUT / 'test_detector.onnx').stat().st_size} bytes)")


if __name__ == "__main__":
    main()
