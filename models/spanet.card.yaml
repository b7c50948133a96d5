# Model card of models/spanet.onnx (written by training/spanet.py and
# training/evaluate.py; do not edit by hand).
name: spanet
model_file: spanet.onnx
provenance: 'trained by `.venv-train/bin/python training/spanet.py train --size 144 --threads 1 --out
  models/spanet.onnx` (seed 0, git 50ce2da, 2026-12-14), 23.0 min with 1 torch thread(s) on this machine''s
  2 shared CPU cores, 14 epochs (best 13, early stopping on 733 validation crops); data: 5089 crops (x3
  box variants) from 1402 simulated plates (training/dataset.py, MuJoCo bridge renders, seeds 0..1401,
  camera jitter); held-out kinds: none. No pretrained weights.'
description: 'The project''s own SPANet (training/spanet.py): AlexNet-style conv base with batch norm,
  env one-hot concatenated to the image feature vector, three fully convolutional (1x1) layers and a linear
  layer; 7 conv layers, 1101370 parameters. Trained at 144x144 (the paper used 288; 144 is the lab''s
  later size and fits this machine''s time budget) on simulator renders only.'
parameters: 1101370
held_out: []
input:
  name: image
  dtype: float32
  layout: NCHW
  size: 144
  color_order: RGB
  scale: 0.00392156862745098
  mean: [0.8523, 0.8428, 0.7146]
  std: [0.2364, 0.2892, 0.337]
  crop_margin: 0.1
  pad_value: [0, 0, 0]
env_input:
  name: env
  order: [ISOLATED, WALL, STACK]
outputs:
  rates:
    name: output
    layout: [p1x, p1y, p2x, p2y, VS0, VS90, TV0, TV90, TA0, TA90]
  features: {name: features, size: 128}
metrics:
  source: training/evaluation.json (training/evaluate.py)
  test_plates: 200
  test_seeds: [200000, 200200]
  in_class: {items: 732, expected_success: 0.774, best_action: 0.7761, random_action: 0.4878, loss_vs_best_pp: 0.2049}
  out_of_class:
    items: 732
    expected_success: 0.6015
    best_action: 0.7761
    random_action: 0.4878
    loss_vs_best_pp: 17.459
    folds: [0, 1, 2, 3]
  axis_end_point_error_px_elongated: 5.8094
