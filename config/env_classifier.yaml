# Parameters of feeding-env-classifier (ROS 2 parameter file: node name, then ros__parameters).
# Subscribes /feeding/rgbd and /feeding/food_items/detected, publishes
# /feeding/food_items/classified; rename with -r FROM:=TO.
#
# The node's built-in defaults are the lab code's reference figures (DESIGN.md §1 step 3).
# The values below are tuned on the MuJoCo bridge's plates (nodes/env_classifier/tools/
# render_eval_set.py + feeding-env-classifier-eval; tests/test_env_classifier_accuracy.py
# asserts >= 90 % on 30 plates). "TUNED" marks a value that differs from the reference, with
# the reason; every other value is the reference.
env_classifier:
  ros__parameters:
    # --- plate: Hough circle on the median-blurred grey image -------------------------------
    hough_dp: 1.5
    hough_min_dist: 100.0
    hough_param1: 100.0
    hough_param2: 70.0
    # TUNED (reference 100..150): from the home pose (camera ~0.42 m above the table, fx 615)
    # the simulator's plate (0.13 m outer radius) is ~200 px and its rim's inner edge ~165 px.
    # On the real robot set this from the plate size and camera height: r = R * fx / z.
    plate_min_radius_px: 150
    plate_max_radius_px: 260
    hough_blur_px: 5
    max_plate_candidates: 5
    # A circle is the plate when the depth over the central half of it is consistent.
    plate_center_fraction: 0.5
    plate_depth_iqr_mm: 25.0
    # TUNED (reference off): the Hough circle lands on either edge of the rim (here its inner
    # edge, the darker line), so the circle cannot be both "the rim" and "where the table
    # starts". With refine_edges the radial depth profile decides: the floor ends where the
    # depth rises rim_rise_mm above the floor (the rim), the plate ends where it drops
    # table_step_mm below it (the table; the simulator's plate is 10 mm thick).
    refine_edges: true
    rim_rise_mm: 4.0
    table_step_mm: 4.0
    # Only used without refine_edges: circle to the rim's inner edge (m).
    rim_width_m: 0.0
    # --- table plane: ring r..r+50 px outside the plate, 2-sigma rejection --------------------
    table_ring_px: 50.0
    table_outlier_sigma: 2.0
    table_fit_iterations: 5
    table_min_points: 200
    table_ring_stride: 2
    # --- items ---------------------------------------------------------------------------
    # Heights above this are an occluder (the forque in view), not food: no data.
    max_food_height_mm: 80.0
    # An item pixel (inside its box, inside the rim): this much above the box border's median
    # height, or this far from the border's median colour.
    segment_height_mm: 3.0
    segment_color_distance: 60.0
    min_item_pixels: 12
    grow_m: 0.015
    ring_gap_px: 0.0
    sectors: 15
    # TUNED (reference 17 mm above the table): a lettuce bed lifts the food around a STACK
    # item only 3..5 mm above the plate's floor in the simulator (and the floor itself is
    # 10 mm above the table), so heights are measured from the plate's floor and a sector is
    # occupied above 2 mm. Accuracy is flat for 1.5..3.0 mm on the simulator; a real D415
    # (about +-2 mm at 0.4 m) and a real lettuce bed (thicker) want this higher.
    height_reference: plate
    occupied_height_mm: 2.0
    # TUNED (built-in 0.5, the median; 0.9 of the rim): the floor is the 5th percentile of
    # the plate's surface outside the item boxes, over 0.97 of the rim radius. On the paper's
    # plates (a lettuce base under every piece, config/scenes/paper_*.yaml) the median of
    # that surface is the lettuce, so the ring around a piece on it sat "at the floor" and
    # 23 of 23 pieces came out ISOLATED or WALL; the floor shows only in the gaps between
    # beds and at the rim. 0.05 at 0.97: 23/23 STACK there, and the random plates
    # unchanged (112/115 at 0.5 and at 0.05). A real depth camera's noise pulls a low
    # quantile down by about its spread: raise occupied_height_mm with it.
    plate_floor_quantile: 0.05
    plate_floor_disc: 0.97
    # TUNED (reference 0.5, the median): an item touching another item at one point has the
    # other item in only part of one or two sectors; their median stays at the floor. A
    # sector is occupied when 30 % of its pixels are raised (same accuracy on the simulator
    # for 0.3..0.5; lower catches a touching neighbour).
    occupied_pixel_fraction: 0.3
    min_sector_pixels: 3
    near_rim_m: 0.01
    near_food_m: 0.06
    # TUNED (reference 0.3): sectors that reach the rim count as occupied, and an item
    # against the rim has up to ~half of its 15 sectors on the rim (0.20..0.47 over the
    # simulator's WALL items), so at 0.3 nearly every item against the rim came out STACK.
    # A STACK item near the rim has its other sectors raised as well (~1.0): 0.7 sits between.
    rim_stack_fraction: 0.7
    isolated_fraction: 0.15
    isolated_near_food_fraction: 0.1
    stack_fraction: 0.5
    # Majority vote over the last N labels of each item id; ids unseen this long are dropped.
    smoothing_frames: 5
    forget_after_frames: 30
    # --- node ------------------------------------------------------------------------------
    # RGB-D frames kept to match detections by exact stamp, and detections kept waiting for
    # their frame.
    frame_queue: 5
    pending_detections: 5
    # Decode the newest frame and find its plate (about two thirds of the classifier's
    # work, none of it needing the items) while the detector works on that frame, so only
    # the per-item work waits for the detections.
    prepare_ahead: true
    # ...but only while fewer than max_in_flight classified frames wait for SPANet's scores
    # (/feeding/food_items/scored), the rule by which the detector takes frames (its own
    # max_in_flight): a frame that comes while the chain is busy is one the detector drops,
    # and preparing it would only take a core from the stages that are working. 0: prepare
    # every frame. A classified frame not scored within in_flight_timeout_s stops counting.
    max_in_flight: 1
    in_flight_timeout_s: 0.25
    # OpenCV's worker threads (0: one per core). 1: on 2 cores, the other core belongs to
    # the detector or SPANet working at the same time, and splitting a 640x480 frame across
    # threads costs more than it gains there (bench/PERCEPTION.md).
    opencv_threads: 1
    # QoS of the detections: default (reliable, as the publishers of the graph) or
    # sensor_data.
    input_qos: default
    # QoS of /feeding/rgbd: sensor_data (best effort: a 1.5 MB frame that lost a fragment
    # under load is skipped, the next one is 33 ms away; reliable would hold the newer
    # frames back until it is repaired) or default.
    frames_qos: sensor_data
