#!/usr/bin/env bash
# The main job, end to end on this machine (no robot, no ROS 2 installation needed):
#  1. the MuJoCo bridge simulates the JACO, forque, wrist camera and a cluttered plate of
#     six foods (config/scenes/demo_plate.yaml), publishes the real drivers' topics and
#     /clock, and plays the person: food held up still at the viewing pose is eaten;
#  2. launch_scripts/run_graph.py starts and supervises the graph (camera, detection,
#     environment classifier, SPANet, action selector, arm control, debug image) in the
#     simulator's time;
#  3. `feeding clear-plate` sends AcquireFood goals until the plate is clear (up to three
#     tries per item): one line per attempt (item, food, environment, action, predicted
#     success, outcome), a summary, out/demo/clear_plate.json and out/demo/plate.png (the
#     plate with each attempt marked: green food on fork, red missed);
#  4. `feeding bag record` records the session to out/demo/session.mcap (rosbag2 format),
#     summarised by `feeding bag info` and decoded by Python's mcap-ros2-support;
#  5. `feeding dataset export` turns it into training records (out/demo/dataset: one per
#     attempt, with the crop SPANet saw; the frames with their boxes in COCO JSON).
# All DDS traffic stays inside a loopback-only network namespace. About 3 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
out=out/demo
mkdir -p "$out"
rm -f "$out"/*.mcap "$out"/*.png "$out"/*.json
export SCENE=${SCENE:-config/scenes/demo_plate.yaml}
launch_scripts/netns_run.sh bash -c '
  set -euo pipefail
  export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} MUJOCO_GL=osmesa
  target/release/feeding bag record -o out/demo/session.mcap --compression zstd --topics \
    /camera/color/camera_info /feeding/rgbd /feeding/food_items/scored /feeding/debug_image \
    /feeding/acquisition/target /feeding/acquisition/trials /joint_states /wireless_ft/ftSensor3 \
    /jaco_arm_controller/joint_trajectory /diagnostics /sim/ground_truth /sim/skewer_attempts /clock \
    2>out/demo/record.log &
  rec=$!
  echo "simulating the plate in $SCENE; the graph clears it (logs: out/demo/graph.log)"
  .venv/bin/python launch_scripts/run_graph.py --sim --sim-time --sim-args "--scene $SCENE --camera-rate 10" \
    2>out/demo/graph.log &
  graph=$!
  sleep 6
  status=0
  target/release/feeding clear-plate --report out/demo/clear_plate.json --image out/demo/plate.png || status=$?
  kill -INT $graph; wait $graph || true
  kill -INT $rec; wait $rec || true
  exit $status
' || echo "feeding clear-plate ended with exit code $? (0 clear, 5 items left, 4 safety stop, 3 no answer)"
echo
target/release/feeding bag info "$out/session.mcap"
echo
echo "What the graph published (decoded by Python's mcap-ros2-support):"
(cd scripts && ../.venv/bin/python print_perception.py "../$out/session.mcap" "../$out/debug_image.png") | sed "s/^/  /"
echo
echo "Training records from the session (feeding dataset export):"
rm -rf "$out/dataset"
target/release/feeding dataset export "$out/session.mcap" -o "$out/dataset" | sed "s/^/  /"
echo
echo "The plate with the attempts marked: $out/plate.png; the session: $out/clear_plate.json, $out/session.mcap"
