#!/usr/bin/env bash
# The main job, end to end on this machine (no robot, no ROS 2 installation):
# records a short synthetic RealSense D415 stream (640x480 colour + aligned depth, 30 Hz)
# to MCAP, replays it through the camera node, records the node's RgbdFrames, and prints
# what came out. All DDS traffic stays inside a loopback-only network namespace.
# Later stages of the graph (detection ... arm control) join this demo as they land.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
out=out/demo
mkdir -p "$out"
rm -f "$out/realsense.mcap" "$out/rgbd.mcap"
launch_scripts/netns_run.sh bash -c '
  set -euo pipefail
  export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
  target/release/feeding bag record -o out/demo/realsense.mcap \
    --topics /camera/color/image_raw /camera/aligned_depth_to_color/image_raw /camera/color/camera_info 2>/dev/null &
  rec=$!
  target/release/feeding-msg-probe realsense --rate 30 --duration 3 2>/dev/null
  kill -INT $rec; wait $rec
  launch_scripts/replay_through_camera.sh out/demo/realsense.mcap out/demo/rgbd.mcap 2>&1 | grep -E "camera\]|replayed|recorded" || true
'
echo
target/release/feeding bag info "$out/realsense.mcap"
echo
.venv/bin/python scripts/print_rgbd.py "$out/rgbd.mcap" "$out/first_frame.png"
