# Parameters of feeding-detection (ROS 2 parameter file: node name, then ros__parameters).
# Subscribes /feeding/rgbd, publishes /feeding/food_items/detected; rename with -r FROM:=TO.
# Input size, layout and normalisation come from the model card, not from here.
detection:
  ros__parameters:
    # The detector and its card (empty card_path: the model path with .card.yaml for .onnx).
    # Relative paths are relative to the current directory (run from the repo root).
    # The project's trained detector (training/detector.py; see its card for data and
    # metrics). models/test_detector.onnx is a fixed-weight TEST model for the node's tests.
    model_path: models/detector.onnx
    card_path: ""
    # ONNX Runtime library (file or directory). Empty: ORT_DYLIB_PATH, else the onnxruntime
    # wheel in the repo's .venv (.venv/lib/python3*/site-packages/onnxruntime/capi/).
    model_runtime: ""
    # Chosen on the validation plates by training/evaluate.py (the card's
    # metrics.recommended_node_parameters): P 91.9 %, R 98.8 % on held-out plates.
    score_threshold: 0.2
    # Per-class NMS: suppress a box overlapping a better one of its class by more than this.
    nms_threshold: 0.5
    max_detections: 50
    threads: 1
    # Frames at most between this node's output and SPANet's scored items. 1: a frame goes
    # down the chain only when the one before it is scored, and frames that come meanwhile
    # are dropped, never queued. On 2 cores that keeps camera -> scored items near one
    # frame's own time (bench/PERCEPTION.md); 0 lets every stage work on its own frame,
    # which needs a core per stage.
    max_in_flight: 1
    in_flight_timeout_s: 0.25
    # Replaces the card's class names (same count); empty: the card's.
    class_names: []
    # QoS of /feeding/rgbd: sensor_data (best effort: a 1.5 MB frame that lost a fragment
    # under load is skipped, the next one is 33 ms away; reliable would hold the newer
    # frames back until it is repaired) or default (reliable).
    input_qos: sensor_data
