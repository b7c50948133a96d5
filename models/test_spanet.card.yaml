# Model card of models/test_spanet.onnx. Read by feeding-spanet (nodes/spanet).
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
  size: 64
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
