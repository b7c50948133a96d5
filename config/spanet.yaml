# Parameters of feeding-spanet (ROS 2 parameter file: node name, then ros__parameters).
# Subscribes /feeding/rgbd and /feeding/food_items/classified, publishes
# /feeding/food_items/scored; rename with -r FROM:=TO.
# Crop size, margin, padding and normalisation come from the model card, not from here.
spanet:
  ros__parameters:
    # The model and its card (empty card_path: the model path with .card.yaml for .onnx).
    # Relative paths are relative to the current directory (run from the repo root).
    model_path: models/spanet.onnx
    card_path: ""
    # ONNX Runtime library (file or directory). Empty: ORT_DYLIB_PATH, else the onnxruntime
    # wheel in the repo's .venv.
    model_runtime: ""
    # ONNX Runtime intra-op threads (0: one per core). 2: with the detector's max_in_flight
    # at 1 the chain works on one frame at a time, so while SPANet scores it the detector
    # and the classifier wait and both cores are SPANet's (6 items: 14 -> 7 ms in the
    # graph, bench/PERCEPTION.md). The threads sleep when idle (no spinning).
    threads: 2
    # Environment assumed for items the classifier left UNKNOWN (the lab code: ISOLATED).
    # Such items keep environment UNKNOWN in the output.
    unknown_environment: ISOLATED
    # At most this many items in one inference (more are run in several). Each batch is
    # padded to the next power of two (1, 2, 4, 8, 16), and every one of those shapes is
    # run once at start, so ONNX Runtime's memory is set up front and stays steady while
    # plates are cleared (bench/SOAK.md) instead of growing with each new item count.
    max_batch: 16
    # Run the model on the detections (/feeding/food_items/detected) with each item's
    # environment from the last classified frame while the classifier works on the frame;
    # the result is used only when the classified items have the same ids, boxes and
    # environments (the classifier smooths labels over frames, so they rarely change),
    # otherwise the items are scored again. Takes SPANet off the classifier's heels.
    speculate: true
    # The item's own long axis, measured in depth (the upper two thirds of the item above
    # its floor, principal direction on the table plane), replaces SPANet's regressed axis
    # when that surface is at least this elongated (a 3:2 melon block: about 1.5; a carrot:
    # 3 or more; on the demo recording berries, grapes and florets measured 1.0-1.3 and are
    # left to SPANet). 0: SPANet's axis always. In the plate benchmark SPANet's axis was off
    # by more than 45 deg on half the contacts with melon blocks.
    shape_axis_min_elongation: 1.35
    # Depth readings higher than this above the table are an occluder (the forque, always in
    # the wrist camera's view), not food: the pose's depth and the shape axis skip them, as
    # the environment classifier does (its max_food_height_mm). Without it a carrot beside
    # the forque's image took the forque's outline for its axis, 50 deg off.
    max_food_height_mm: 80.0
    # RGB-D frames kept for matching by stamp, and item arrays waiting for their frame.
    frame_queue: 4
    pending_items: 8
    # QoS of /feeding/rgbd: sensor_data (best effort: a 1.5 MB frame that lost a fragment
    # under load is skipped rather than holding the newer ones back while it is repaired)
    # or default (reliable). The classified items always come reliable.
    input_qos: sensor_data
