#!/usr/bin/env bash
# The main job, end to end on this machine (no robot, no ROS 2 installation needed):
#  1. the MuJoCo bridge simulates the JACO, forque, wrist camera and a plate of six foods
#     (config/scenes/demo_plate.yaml) and publishes the real drivers' topics;
#  2. the graph (launch_scripts/run_graph.py: camera, detection, environment classifier,
#     SPANet, action selector, debug image) turns the camera stream into scored food items;
#  3. feeding bag records the session to MCAP (rosbag2 format) while `feeding select-target`
#     asks the action selector for the best (item, action);
#  4. the recording is decoded by Python's mcap-ros2-support (scored items, the debug image
#     as out/demo/debug_image.png) and replayed through the perception stages in process
#     (`feeding replay`, deterministic).
# All DDS traffic stays inside a loopback-only network namespace. Arm control (the
# AcquireFood action) joins this demo as it lands.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
out=out/demo
mkdir -p "$out"
rm -f "$out"/*.mcap "$out"/*.png
launch_scripts/netns_run.sh bash -c '
  set -euo pipefail
  export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} MUJOCO_GL=osmesa
  target/release/feeding bag record -o out/demo/session.mcap --compression zstd --topics \
    /camera/color/image_raw /camera/aligned_depth_to_color/image_raw /camera/color/camera_info \
    /feeding/food_items/detected /feeding/food_items/classified /feeding/food_items/scored \
    /feeding/debug_image /feeding/acquisition/target /joint_states /wireless_ft/ftSensor3 /sim/ground_truth \
    2>out/demo/record.log &
  rec=$!
  echo "simulating the plate in config/scenes/demo_plate.yaml through the whole perception graph (10 s) ..."
  .venv/bin/python launch_scripts/run_graph.py --sim --sim-args "--scene config/scenes/demo_plate.yaml --camera-rate 5" \
    --duration 10 2>out/demo/graph.log &
  graph=$!
  sleep 7
  echo "asking the action selector for the best (item, action):"
  target/release/feeding select-target | sed "s/^/  /" || echo "  (no target: see out/demo/graph.log)"
  wait $graph || echo "the graph exited with an error: see out/demo/graph.log"
  kill -INT $rec; wait $rec
'
echo
target/release/feeding bag info "$out/session.mcap"
echo
echo "What the graph published (decoded by Python's mcap-ros2-support):"
(cd scripts && ../.venv/bin/python print_perception.py "../$out/session.mcap" "../$out/debug_image.png") | sed "s/^/  /"
echo
echo "Replaying the recorded camera topics through the perception stages (feeding replay):"
target/release/feeding replay "$out/session.mcap" -o "$out/perceived.mcap" | sed "s/^/  /"
