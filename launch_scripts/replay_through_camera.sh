#!/usr/bin/env bash
# Plain launcher (no ROS 2 installation needed): replays a bag of RealSense topics through
# the camera node and records what the node publishes on /feeding/rgbd.
# Usage: launch_scripts/replay_through_camera.sh INPUT.mcap OUTPUT.mcap
# Run it inside a network namespace (launch_scripts/netns_run.sh) unless you mean to reach
# a real network. ROS_DOMAIN_ID is honoured.
set -euo pipefail
cd "$(dirname "$0")/.."
in=$1 out=$2
bin=target/release
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

$bin/feeding-camera --ros-args --params-file config/camera.yaml &
pids+=($!)
$bin/feeding bag record -o "$out" --topics /feeding/rgbd &
rec=$!
pids+=($rec)
$bin/feeding bag play "$in" --start-delay 2 \
  --topics /camera/color/image_raw /camera/aligned_depth_to_color/image_raw /camera/color/camera_info
sleep 1
kill -INT "$rec"
wait "$rec"
