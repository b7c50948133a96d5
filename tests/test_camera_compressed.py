"""feeding-camera with image_transport's compressed transports, fed by a Cyclone DDS peer
whose images are encoded by Pillow (not by this project): `compressed` colour (PNG:
lossless, JPEG: close) and `compressedDepth` (the 12-byte config header, then a 16-bit PNG),
on the ADA robot's topic names through a remapping of the base topics. Frames come out as
rgb8 + 16UC1 equal to what was encoded; bad compressed data is dropped with a reason and the
node keeps running."""

import io
import time

import numpy as np
from PIL import Image as PILImage

from conftest import NAMES, wait_matched, wait_until
from mujoco_bridge import ros2_types as rt

W, H = 320, 240
K = [300.0, 0.0, 159.5, 0.0, 300.0, 119.5, 0.0, 0.0, 1.0]
COLOR = "/local/camera/color/image_raw"
DEPTH = "/local/camera/aligned_depth_to_color/image_raw"


def encode(arr, fmt, **kw):
    buf = io.BytesIO()
    PILImage.fromarray(arr).save(buf, format=fmt, **kw)
    return buf.getvalue()


def test_compressed_colour_and_depth(participant, launch, bin_path):
    node = launch([bin_path("feeding-camera"), "--ros-args", "-p", "color_transport:=compressed",
                   "-p", "depth_transport:=compressedDepth", "-p", "input_qos:=default",
                   "-r", f"/camera/color/image_raw:={COLOR}",
                   "-r", f"/camera/aligned_depth_to_color/image_raw:={DEPTH}",
                   "-r", "/camera/color/camera_info:=/local/camera/color/camera_info"], tag="camera")
    q = rt.qos(depth=10)
    w_color = rt.writer(participant, "sensor_msgs/msg/CompressedImage", COLOR + "/compressed", q)
    w_depth = rt.writer(participant, "sensor_msgs/msg/CompressedImage", DEPTH + "/compressedDepth", q)
    w_info = rt.writer(participant, "sensor_msgs/msg/CameraInfo", "/local/camera/color/camera_info", q)
    frames = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=20))
    rng = np.random.default_rng(5)
    color = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    color[:, :W // 2] = [200, 30, 40]  # a flat region, so JPEG is close there
    depth = (rng.integers(300, 1200, (H, W))).astype(np.uint16)
    depth[::7, ::5] = 0
    wait_until(lambda: "started on ROS domain" in node.stderr() or not node.running(), timeout=20, what="camera")
    wait_matched(w_color, w_depth, w_info, frames)
    sent = {}

    def send(sec, codec, color_bytes=None, depth_bytes=None):
        h = rt.Header(stamp=rt.Time(sec=sec, nanosec=0), frame_id="camera_color_optical_frame")
        data = color_bytes if color_bytes is not None else encode(color, codec)
        fmt = f"rgb8; {'png' if codec == 'PNG' else 'jpeg'} compressed bgr8"
        dd = depth_bytes if depth_bytes is not None else bytes(12) + encode(depth, "PNG")
        w_info.write(rt.CameraInfo(header=h, height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 5, k=K,
                                   r=[0.0] * 9, p=[0.0] * 12))
        w_color.write(rt.CompressedImage(header=h, format=fmt, data=data))
        w_depth.write(rt.CompressedImage(header=h, format="16UC1; compressedDepth png", data=dd))
        sent[sec] = codec

    got = {}

    def received(sec):
        for f in rt.take_all(frames):
            got[f.header.stamp.sec] = f
        assert node.running(), node.describe()
        return sec in got

    send(1, "PNG")
    wait_until(lambda: received(1), timeout=15, what="the PNG frame")
    f = got[1]
    assert (f.color.width, f.color.height, f.color.encoding) == (W, H, "rgb8")
    assert np.array_equal(np.frombuffer(bytes(f.color.data), np.uint8).reshape(H, W, 3), color)
    assert f.depth.encoding == "16UC1"
    assert np.array_equal(np.frombuffer(bytes(f.depth.data), "<u2").reshape(H, W), depth)
    send(2, "JPEG")
    wait_until(lambda: received(2), timeout=10, what="the JPEG frame")
    c2 = np.frombuffer(bytes(got[2].color.data), np.uint8).reshape(H, W, 3).astype(int)
    assert np.abs(c2[:, 8:W // 2 - 8] - color[:, 8:W // 2 - 8]).mean() < 3.0
    # Garbage colour, truncated depth: dropped with reasons, no frame, node alive.
    send(3, "PNG", color_bytes=b"\x89PNG garbage" * 10)
    send(4, "PNG", depth_bytes=b"\x00" * 8)
    send(5, "PNG")
    wait_until(lambda: received(5), timeout=10, what="the good frame after the bad ones")
    assert 3 not in got and 4 not in got
    wait_until(lambda: "does not decode" in node.stderr() and "shorter than its 12-byte header" in node.stderr(),
               timeout=5, what="the reasons on stderr")
    assert "panicked" not in node.stderr()


def test_an_input_that_stops_is_logged_and_so_is_its_return(participant, launch, bin_path):
    """The camera says which input went quiet (a driver that died, a peer lost), once, and
    when it flows again; an input that never came (the node started first) is not reported."""
    node = launch([bin_path("feeding-camera"), "--ros-args", "-p", "input_timeout_s:=1.0",
                   "-p", "input_qos:=default"], tag="camera")
    q = rt.qos(depth=10)
    w_color = rt.writer(participant, "sensor_msgs/msg/Image", NAMES["color_image"], q)
    w_depth = rt.writer(participant, "sensor_msgs/msg/Image", NAMES["aligned_depth"], q)
    w_info = rt.writer(participant, "sensor_msgs/msg/CameraInfo", NAMES["color_info"], q)
    frames = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=50))
    wait_until(lambda: "started on ROS domain" in node.stderr() or not node.running(), timeout=20, what="camera")
    time.sleep(2.5)
    assert "no colour image" not in node.stderr(), "reported an input that never came"
    color = np.zeros((H, W, 3), np.uint8).tobytes()
    depth = np.full((H, W), 500, np.uint16).tobytes()
    sec = [100]

    def send(with_color=True):
        h = rt.Header(stamp=rt.Time(sec=sec[0], nanosec=0), frame_id="camera_color_optical_frame")
        sec[0] += 1
        w_info.write(rt.CameraInfo(header=h, height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 5, k=K,
                                   r=[0.0] * 9, p=[0.0] * 12))
        if with_color:
            w_color.write(rt.Image(header=h, height=H, width=W, encoding="rgb8", is_bigendian=0, step=3 * W,
                                   data=color))
        w_depth.write(rt.Image(header=h, height=H, width=W, encoding="16UC1", is_bigendian=0, step=2 * W,
                               data=depth))

    n = []

    def stream(seconds, with_color):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            send(with_color)
            n.extend(rt.take_all(frames))
            assert node.running(), node.describe()
            time.sleep(0.1)

    stream(1.5, True)
    assert n, "no RgbdFrame while everything flowed"
    stream(2.5, False)  # the colour driver died; depth and camera_info go on
    err = node.stderr()
    assert "no colour image (/camera/color/image_raw) for" in err, err[-3000:]
    assert err.count("no colour image (/camera/color/image_raw) for") == 1, "reported more than once"
    assert "no depth image (" not in err and "no camera_info (" not in err
    stream(1.0, True)
    wait_until(lambda: "colour image (/camera/color/image_raw) flows again after" in node.stderr(), timeout=5,
               what="the colour image's return in the log")
    assert "panicked" not in node.stderr()
