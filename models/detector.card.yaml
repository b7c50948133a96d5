# Model card of models/detector.onnx. Read by feeding-detection (nodes/detection).
# Written by training/detector.py and training/evaluate.py; do not edit by hand.
name: detector
provenance: 'first trained by `.venv-train/bin/python training/detector.py train --threads 1 --max-minutes
  34 --out models/detector.onnx` (21.3 min, 10 epochs), then trained by `.venv-train/bin/python training/detector.py
  train --threads 1 --init out/detector_stage1.pt --init-info out/detector_stage1.train.json --lr 1e-3
  --epochs 12 --max-minutes 12.5 --seed 1 --out models/detector.onnx` (seed 1, git 50ce2da, 2026-12-14),
  9.8 min with 1 torch thread(s) on this machine''s 2 shared CPU cores, 6 epochs (best 4 on validation
  P/R); data: 1402 simulated plates (5089 boxes; training/dataset.py, MuJoCo bridge renders, seeds 0..1401,
  camera jitter), trained from scratch, no pretrained weights.'
description: 'RetinaNet-style single-stage detector (training/detector.py): strided conv backbone with
  batch norm, feature pyramid on strides 8 and 16, shared head, 9 anchors per location (13500 in all),
  focal loss; 489540 parameters. Boxes are decoded in the graph; scores = max class probability, set to
  0 for the anchors that a class-agnostic NMS inside the graph suppresses (IoU 0.5, score floor 0.05,
  at most 100 kept): the node''s NMS is per class, and neighbouring anchors on one item often disagree
  on similar foods. Score threshold and per-class NMS are the node''s parameters (config/detection.yaml);
  metrics.score_threshold and metrics.nms_threshold are the values evaluated (the threshold chosen on
  validation plates).'
model_file: detector.onnx
input:
  name: image
  dtype: float32
  layout: NCHW
  shape: [1, 3, 240, 320]
  color_order: RGB
  resize: letterbox
  pad_value: 128
  scale: 0.00392156862745098
  mean: [0.5, 0.5, 0.5]
  std: [0.25, 0.25, 0.25]
outputs:
  boxes:
    name: boxes
    shape: [13500, 4]
    meaning: x1, y1, x2, y2 in input (letterboxed) pixels, float32
  scores:
    name: scores
    shape: [13500]
    meaning: max class probability in [0, 1], float32; 0 where the class-agnostic NMS inside the graph
      suppressed the anchor
  class_ids:
    name: class_ids
    shape: [13500]
    meaning: index into class_names, int64
class_names: [apple, banana, bell_pepper, broccoli, cantaloupe, carrot, cauliflower, celery, cherry_tomato,
  grape, honeydew, kale, kiwi, lettuce, spinach, strawberry]
metrics:
  source: training/evaluation.json (training/evaluate.py)
  test_plates: 200
  test_seeds: [200000, 200200]
  items: 732
  iou_threshold: 0.5
  score_threshold: 0.2
  nms_threshold: 0.5
  precision: 0.9187
  recall: 0.9877
  recall_on_lettuce_leafy: 1.0
  precision_class_aware: 0.6582
  recall_class_aware: 0.7077
  ms_per_frame_1_thread: 5.9703
  ms_per_frame_1_thread_p10: 4.4696
  recommended_node_parameters: {score_threshold: 0.2, nms_threshold: 0.5}
  at_score_threshold_0.3: {precision: 0.9627, recall: 0.847, recall_on_lettuce_leafy: 0.8333}
