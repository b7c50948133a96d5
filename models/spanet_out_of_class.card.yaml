# Model card of models/spanet_out_of_class.onnx (written by training/spanet.py and
# training/evaluate.py; do not edit by hand).
name: spanet
model_file: spanet_out_of_class.onnx
provenance: 'trained by `.venv-train/bin/python training/spanet.py train --size 144 --threads 1 --max-minutes
  14 --hold-out carrot,celery,bell_pepper --out models/spanet_out_of_class.onnx` (seed 0, git 8dffcc2,
  2026-12-22), 13.4 min with 1 torch thread(s) on this machine''s 2 shared CPU cores, 29 epochs (best
  26, early stopping on 310 validation crops); data: 2129 crops (x3 box variants) from 700 simulated plates
  (training/dataset.py, MuJoCo bridge renders, seeds 0..699, camera jitter); held-out kinds: carrot, celery,
  bell_pepper. No pretrained weights.'
description: 'The project''s own SPANet (training/spanet.py): AlexNet-style conv base with batch norm,
  env one-hot concatenated to the image feature vector, three fully convolutional (1x1) layers and a linear
  layer; 7 conv layers, 1101370 parameters. Trained at 144x144 (the paper used 288; 144 is the lab''s
  later size and fits this machine''s time budget) on simulator renders only.'
parameters: 1101370
held_out: [carrot, celery, bell_pepper]
input:
  name: image
  dtype: float32
  layout: NCHW
  size: 144
  color_order: RGB
  scale: 0.00392156862745098
  mean: [0.8373, 0.831, 0.696]
  std: [0.2456, 0.2997, 0.3403]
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
metrics: {}
