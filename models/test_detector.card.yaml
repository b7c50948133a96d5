# Model card of models/test_detector.onnx. Read by feeding-detection (nodes/detection).
name: test_detector
provenance: "built by training/make_test_detector.py; not trained"
test_model: true
description: >-
  A fixed-weight TEST graph, not a trained detector. Anchors are a fixed grid of
  32x32 px windows with stride 16 px over the 320x240 input (19 x 14 = 266, row-major).
  scores = mean over the window and the 3 channels of (1 - x), the fraction of
  "non-white" (a white plate scores 0, a pure red/green/blue patch 2/3, black 1).
  class_ids = argmax over channels of the window's mean x (the dominant colour).
  boxes = the anchors (no regression). Score threshold and NMS are done by the node.
model_file: test_detector.onnx
input:
  name: image
  dtype: float32
  layout: NCHW
  shape: [1, 3, 240, 320]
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
class_names: [red_food, green_food, blue_food]
