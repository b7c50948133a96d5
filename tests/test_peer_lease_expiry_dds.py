"""A camera driver that stops answering for longer than its DDS lease (a process frozen
under load, a machine that swapped, a cable pulled and put back): feeding-camera's DDS
forgets it when the lease runs out, says its inputs stopped, and must take the stream
again once the driver is back, without a restart. The driver here is a Cyclone DDS
process (not this project's DDS), frozen with SIGSTOP for longer than Cyclone's 10 s
default lease."""

import os
import signal
import sys
import time

from conftest import NAMES, REPO_ROOT, wait_until
from mujoco_bridge import ros2_types as rt

DRIVER = r"""
import sys, time
import numpy as np
from cyclonedds.domain import DomainParticipant
from mujoco_bridge import ros2_types as rt
W, H = 320, 240
dp = DomainParticipant(int(sys.argv[1]))
q = rt.qos(depth=5)
wc = rt.writer(dp, "sensor_msgs/msg/Image", "/camera/color/image_raw", q)
wd = rt.writer(dp, "sensor_msgs/msg/Image", "/camera/aligned_depth_to_color/image_raw", q)
wi = rt.writer(dp, "sensor_msgs/msg/CameraInfo", "/camera/color/camera_info", q)
color = np.zeros((H, W, 3), np.uint8).tobytes()
depth = np.full((H, W), 500, np.uint16).tobytes()
k = 0
while True:
    # Stamps from the wall clock, so a frame after the freeze is newer than any before it.
    t = time.time()
    h = rt.Header(stamp=rt.Time(sec=int(t), nanosec=int((t % 1) * 1e9)), frame_id="camera_color_optical_frame")
    wi.write(rt.CameraInfo(header=h, height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 5,
                           k=[300.0, 0, 159.5, 0, 300.0, 119.5, 0, 0, 1.0], r=[0.0] * 9, p=[0.0] * 12))
    wc.write(rt.Image(header=h, height=H, width=W, encoding="rgb8", is_bigendian=0, step=3 * W, data=color))
    wd.write(rt.Image(header=h, height=H, width=W, encoding="16UC1", is_bigendian=0, step=2 * W, data=depth))
    k += 1
    time.sleep(0.1)
"""


def test_the_camera_takes_the_stream_again_after_its_driver_outlived_its_lease(participant, launch, bin_path,
                                                                                domain_id):
    node = launch([bin_path("feeding-camera"), "--ros-args", "-p", "input_timeout_s:=2.0"], tag="camera")
    driver = launch([sys.executable, "-c", DRIVER, str(domain_id)],
                    env={"PYTHONPATH": str(REPO_ROOT / "nodes" / "mujoco_bridge")}, tag="driver")
    frames = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=50))
    got = []

    def newest():
        for f in rt.take_all(frames):
            got.append(f.header.stamp.sec + f.header.stamp.nanosec * 1e-9)
        assert node.running(), node.describe()
        assert driver.running(), driver.describe()
        return got[-1] if got else None

    wait_until(lambda: newest() is not None, timeout=30, what="RgbdFrames from the driver")
    os.kill(driver.popen.pid, signal.SIGSTOP)
    frozen_at = time.time()
    try:
        # Past Cyclone's default lease (10 s) and the camera's checks of it.
        deadline = time.monotonic() + 16
        while time.monotonic() < deadline:
            newest()
            time.sleep(0.2)
    finally:
        os.kill(driver.popen.pid, signal.SIGCONT)
    resumed_at = time.time()
    err = node.stderr()
    assert "no colour image (/camera/color/image_raw) for" in err, err[-3000:]
    # The stream must come back: frames stamped after the driver resumed.
    wait_until(lambda: (newest() or 0) > resumed_at, timeout=40,
               what="an RgbdFrame stamped after the driver came back")
    print(f"driver frozen {resumed_at - frozen_at:.1f} s; frames again "
          f"{time.time() - resumed_at:.1f} s after it resumed")
    wait_until(lambda: "colour image (/camera/color/image_raw) flows again after" in node.stderr(), timeout=5,
               what="the input's return in the log")
    assert "panicked" not in node.stderr()
