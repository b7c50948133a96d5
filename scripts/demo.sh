#!/usr/bin/env bash
# The main job, end to end on this machine (no robot, no ROS 2 installation needed):
#  1. the MuJoCo bridge simulates the JACO, forque, wrist camera and a plate of food
#     (config/scenes/demo_plate.yaml) and publishes the real drivers' topics;
#  2. feeding-camera turns the camera stream into RgbdFrames;
#  3. feeding bag records the session to MCAP (rosbag2 format), then replays its camera
#     topics through a fresh camera node, and the frames are decoded by Python's
#     mcap-ros2-support from the bag's own schema text.
# All DDS traffic stays inside a loopback-only network namespace. The perception and
# acting nodes join this demo as they land.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
out=out/demo
mkdir -p "$out"
rm -f "$out"/*.mcap
launch_scripts/netns_run.sh bash -c '
  set -euo pipefail
  export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42} MUJOCO_GL=osmesa PYTHONPATH=nodes/mujoco_bridge
  pids=()
  trap "kill -INT \${pids[*]} 2>/dev/null || true; wait" EXIT
  target/release/feeding-camera --ros-args --params-file config/camera.yaml 2>out/demo/camera.log &
  pids+=($!)
  target/release/feeding bag record -o out/demo/session.mcap --topics \
    /camera/color/image_raw /camera/aligned_depth_to_color/image_raw /camera/color/camera_info \
    /feeding/rgbd /joint_states /wireless_ft/ftSensor3 /sim/ground_truth 2>out/demo/record.log &
  rec=$!
  echo "simulating 6 s of the plate in config/scenes/demo_plate.yaml ..."
  .venv/bin/python -m mujoco_bridge --scene config/scenes/demo_plate.yaml --duration 6 2>&1 | sed "s/^/  /"
  kill -INT $rec; wait $rec
  echo "replaying the recorded camera topics through a fresh camera node ..."
  launch_scripts/replay_through_camera.sh out/demo/session.mcap out/demo/replayed_rgbd.mcap 2>&1 \
    | grep -E "replayed|recorded" | sed "s/^/  /" || true
'
echo
target/release/feeding bag info "$out/session.mcap"
echo
echo "RgbdFrames published live by feeding-camera:"
.venv/bin/python scripts/print_rgbd.py "$out/session.mcap" "$out/first_frame.png"
echo
echo "RgbdFrames from the replay:"
.venv/bin/python scripts/print_rgbd.py "$out/replayed_rgbd.mcap" | tail -1
