"""Bad input gives a clear message naming what was wrong, never a panic: files that are
not MCAP or are corrupt, bad parameters and arguments, and bad camera frames sent over
Cyclone DDS (the node drops them and keeps working)."""

import subprocess
import time

import numpy as np
import pytest
from conftest import NAMES, wait_until


def run(args, timeout=20, env=None):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout, env=env)


def test_non_mcap_and_corrupt_files(bin_path, tmp_path):
    feeding = bin_path("feeding")
    text = tmp_path / "notes.mcap"
    text.write_text("this is not a bag\n" * 100)
    for cmd in (["bag", "info", text], ["bag", "play", text, "--start-delay", "0"]):
        r = run([feeding, *cmd])
        assert r.returncode == 1, r
        assert "not an MCAP file" in r.stderr and "panicked" not in r.stderr, r.stderr
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    r = run([feeding, "bag", "info", empty])
    assert r.returncode == 1 and "not an MCAP file" in r.stderr, r.stderr
    missing = run([feeding, "bag", "info", tmp_path / "nope.mcap"])
    assert missing.returncode == 1 and "nope.mcap" in missing.stderr, missing.stderr


def test_corrupt_bag_is_an_error_not_a_panic(bin_path, launch, tmp_path):
    feeding, probe = bin_path("feeding"), bin_path("feeding-msg-probe")
    bag = tmp_path / "ok.mcap"
    rec = launch([feeding, "bag", "record", "-o", bag, "--topics", NAMES["color_info"],
                  "--chunk-size", "2000"], tag="rec")
    cam = launch([probe, "realsense", "--rate", "30", "--duration", "2", "--width", "32", "--height", "24"])
    wait_until(lambda: not cam.running(), timeout=30, what="the synthetic camera")
    assert rec.interrupt() == 0
    data = bytearray(bag.read_bytes())
    rng = np.random.default_rng(7)
    for trial in range(20):
        broken = bytearray(data)
        # Overwrite a run of bytes in the data section with noise (a length, an opcode, a body).
        at = int(rng.integers(8, len(broken) - 64))
        broken[at:at + 16] = rng.integers(0, 256, 16, dtype=np.uint8).tobytes()
        path = tmp_path / f"broken{trial}.mcap"
        path.write_bytes(bytes(broken))
        r = run([feeding, "bag", "info", path])
        assert "panicked" not in r.stderr, r.stderr
        assert r.returncode in (0, 1), r
        if r.returncode == 1:
            assert "corrupt" in r.stderr or "not an MCAP" in r.stderr, r.stderr


@pytest.mark.parametrize("args, words", [
    (["--ros-args", "-p", "sync_slop_ms:=abc"], ["sync_slop_ms", "expected double"]),
    (["--ros-args", "-p", "queue_size:=1.5"], ["queue_size", "expected integer"]),
    (["--ros-args", "-p", "queue_size:=100000"], ["queue_size", "outside"]),
    (["--ros-args", "-p", "no_such_param:=1"], ["no_such_param", "not a parameter"]),
    (["--ros-args", "--params-file", "/nonexistent/camera.yaml"], ["/nonexistent/camera.yaml"]),
    (["--ros-args", "-p"], ["-p needs a value"]),
    (["--ros-args", "--bogus"], ["--bogus"]),
])
def test_bad_parameters_exit_2_naming_the_problem(bin_path, args, words):
    r = run([bin_path("feeding-camera"), *args])
    assert r.returncode == 2, r
    for w in words:
        assert w in r.stderr, (w, r.stderr)
    assert "panicked" not in r.stderr


def test_bad_params_file_and_domain_id(bin_path, tmp_path):
    f = tmp_path / "camera.yaml"
    f.write_text("camera:\n  ros__parameters:\n    max_rate_hz: fast\n")
    r = run([bin_path("feeding-camera"), "--ros-args", "--params-file", f])
    assert r.returncode == 2 and "max_rate_hz" in r.stderr and str(f) in r.stderr, r.stderr
    r = run([bin_path("feeding-camera")], env={"ROS_DOMAIN_ID": "999", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 2 and "ROS_DOMAIN_ID" in r.stderr, r.stderr


def test_params_file_is_used(bin_path, launch, tmp_path):
    f = tmp_path / "camera.yaml"
    f.write_text("/**:\n  ros__parameters:\n    other_node_param: 1\ncamera:\n  ros__parameters:\n    max_rate_hz: 5.0\n")
    # Starting the node with a valid file must not fail at configuration (it then runs until SIGINT).
    cam = launch([bin_path("feeding-camera"), "--ros-args", "--params-file", f], tag="camera")
    wait_until(lambda: "started on ROS domain" in cam.stderr() or not cam.running(), timeout=10, what="camera start")
    assert cam.running(), cam.describe()
    assert cam.interrupt() == 0, cam.describe()


# --- Bad camera frames over Cyclone DDS --------------------------------------------------

from mujoco_bridge import ros2_types as rt
from test_cyclone_interop import FIRST_FRAME_TIMEOUT, H, W, CameraRig  # noqa: E402


class BadRig(CameraRig):
    """Publishes frames with one thing wrong; returns their stamps."""

    def publish_bad(self, kind: str):
        stamp = self.next_stamp()
        header = rt.Header(stamp=stamp, frame_id="camera_color_optical_frame")
        k = [615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0]
        if kind == "camera_info_zeros":
            k = [0.0] * 9
        info = rt.CameraInfo(header=header, height=H, width=W, distortion_model="plumb_bob",
                             d=[0.0] * 5, k=k, r=[0.0] * 9, p=[0.0] * 12)
        dw, dh = (W // 2, H // 2) if kind == "depth_size" else (W, H)
        depth = rt.Image(header=header, height=dh, width=dw, encoding="16UC1", is_bigendian=0,
                         step=dw * 2, data=bytes(dw * dh * 2))
        enc = "yuv422_yuy2" if kind == "encoding" else "rgb8"
        color = rt.Image(header=header, height=H, width=W, encoding=enc, is_bigendian=0,
                         step=W * 3, data=bytes(W * H * 3))
        self.w_info.write(info)
        self.w_depth.write(depth)
        self.w_color.write(color)
        return (stamp.sec, stamp.nanosec)


@pytest.mark.parametrize("kind, reason", [
    ("encoding", "unsupported encoding"),
    ("depth_size", "is not the size of colour"),
    ("camera_info_zeros", "focal lengths"),
])
def test_camera_drops_bad_frames_with_a_reason(participant, launch, bin_path, kind, reason):
    node = launch([bin_path("feeding-camera")])
    rig = BadRig(node, participant, "rgb8", "16UC1", reliable_input=True, seed=3)
    rig.run(until=lambda: rig.received, timeout=FIRST_FRAME_TIMEOUT)
    bad = []
    for _ in range(5):
        bad.append(rig.publish_bad(kind))
        time.sleep(1 / 15)
    # Good frames afterwards still come through (camera_info is good again).
    rig.run(until=lambda: any(k > bad[-1] for k in rig.received), timeout=10.0)
    assert node.running(), node.describe()
    assert not [k for k in bad if k in rig.received], "a bad frame was published"
    wait_until(lambda: reason in node.stderr(), timeout=5, what=f"'{reason}' on stderr")
    # Rate-limited: five bad frames in well under a second give one line.
    assert node.stderr().count(reason) == 1, node.stderr()


def test_max_rate_from_params_file(participant, launch, bin_path, tmp_path):
    f = tmp_path / "camera.yaml"
    f.write_text("camera:\n  ros__parameters:\n    max_rate_hz: 5.0\n")
    node = launch([bin_path("feeding-camera"), "--ros-args", "--params-file", f])
    rig = CameraRig(node, participant, "rgb8", "16UC1", reliable_input=True, seed=5)
    rig.run(until=lambda: rig.received, timeout=FIRST_FRAME_TIMEOUT)
    first = len(rig.received)
    keys = rig.run(frames=45)  # 3 s at 15 Hz
    rig.drain(1.0)
    got = len(rig.received) - first
    assert 10 <= got <= 17, f"{got} frames out of {len(keys)} at max_rate_hz 5 (expected ~15)"
