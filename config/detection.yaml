# Parameters of feeding-detection (ROS 2 parameter file: node name, then ros__parameters).
# Subscribes /feeding/rgbd, publishes /feeding/food_items/detected; rename with -r FROM:=TO.
# Input size, layout and normalisation come from the model card, not from here.
detection:
  ros__parameters:
    # The detector and its card (empty card_path: the model path with .card.yaml for .onnx).
    # Relative paths are relative to the current directory (run from the repo root).
    # models/test_detector.onnx is a TEST model (training/make_test_detector.py), not trained.
    model_path: models/test_detector.onnx
    card_path: ""
    # ONNX Runtime library (file or directory). Empty: ORT_DYLIB_PATH, else the onnxruntime
    # wheel in the repo's .venv (.venv/lib/python3*/site-packages/onnxruntime/capi/).
    model_runtime: ""
    score_threshold: 0.3
    # The test model's anchors (32 px, stride 16) overlap their row/column neighbours at
    # IoU 1/3 and diagonal ones at 1/7: 0.3 keeps one box per object edge-neighbourhood.
    nms_threshold: 0.3
    max_detections: 50
    threads: 1
    # Replaces the card's class names (same count); empty: the card's.
    class_names: []
    # QoS of /feeding/rgbd: default (reliable) or sensor_data.
    input_qos: default
