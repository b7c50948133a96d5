"""Cyclone DDS (Python) <-> the project's Rust binaries, over real DDS in the loopback netns.

- ``feeding-camera``: a RealSense-like stream in, ``feeding_msgs/RgbdFrame`` out, checked
  pixel by pixel (rgb8/bgr8/rgba8 colour, 16UC1/32FC1 depth), and a malformed frame dropped.
- ``feeding-camera`` also exits with code 0 on SIGINT.
- ``feeding-msg-probe publish``: every type it announces on stdout arrives in Cyclone equal
  to the announced JSON.
- ``feeding-msg-probe echo``: every type Cyclone sends comes back as JSON on its stdout.

The binaries come from ``target/release``; missing ones skip the tests (fail when CI=true).
"""

import re
import time

import numpy as np
import pytest

from mujoco_bridge import ros2_types as rt
from conftest import NAMES, wait_probe_catalogue

W, H = 640, 480
K = [615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0]
FRAME_ID = "camera_color_optical_frame"
COLOR_TOPIC = NAMES["color_image"]
DEPTH_TOPIC = NAMES["aligned_depth"]
INFO_TOPIC = NAMES["color_info"]
RGBD_TOPIC = NAMES["rgbd"]
FIRST_FRAME_TIMEOUT = 15.0  # discovery + the first synchronised frame
RATE_HZ = 15.0
TEST_FRAMES = 20
MIN_RECEIVED = 5  # of TEST_FRAMES: best-effort 1 MB samples may be dropped on the way in

CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4}


class CameraRig:
    """Publishes a synthetic RealSense stream and collects the node's RgbdFrames."""

    def __init__(self, node, participant, color_enc, depth_enc, reliable_input, seed):
        self.node = node
        self.color_enc, self.depth_enc = color_enc, depth_enc
        in_qos = rt.qos(reliable=reliable_input, depth=5)
        self.w_color = rt.writer(participant, "sensor_msgs/msg/Image", COLOR_TOPIC, in_qos)
        self.w_depth = rt.writer(participant, "sensor_msgs/msg/Image", DEPTH_TOPIC, in_qos)
        self.w_info = rt.writer(participant, "sensor_msgs/msg/CameraInfo", INFO_TOPIC, in_qos)
        self.r_rgbd = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", RGBD_TOPIC,
                                rt.qos(reliable=True, depth=30))
        self.rng = np.random.default_rng(seed)
        self.expected = {}  # (sec, nanosec) -> (rgb bytes, depth uint16 array), recent only
        self.good = set()  # stamps of every well-formed frame sent
        self.received = set()  # stamps of the RgbdFrames received (each checked on arrival)
        self.count = 0
        self.t0 = int(time.time())

    def next_stamp(self):
        self.count += 1
        return rt.Time(sec=self.t0 + self.count // 15, nanosec=(self.count % 15) * 66_666_666 + 7)

    def make_frame(self):
        rgb = self.rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        if self.color_enc == "rgb8":
            color = rgb
        elif self.color_enc == "bgr8":
            color = rgb[:, :, ::-1]
        else:
            alpha = self.rng.integers(0, 256, (H, W, 1), dtype=np.uint8)
            color = np.concatenate([rgb, alpha], axis=2)
        if self.depth_enc == "16UC1":
            mm = self.rng.integers(0, 10_000, (H, W), dtype=np.uint16)
            mm[self.rng.random((H, W)) < 0.05] = 0
            depth_bytes, expected_mm = mm.astype("<u2").tobytes(), mm
        else:
            whole = self.rng.integers(150, 10_000, (H, W)).astype(np.float64)
            frac = self.rng.choice([0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9], (H, W))
            metres = ((whole + frac) / 1000.0).astype(np.float32)
            pick = self.rng.random((H, W))
            metres[pick < 0.03] = np.nan
            metres[(pick >= 0.03) & (pick < 0.05)] = -0.5
            metres[(pick >= 0.05) & (pick < 0.07)] = 0.0
            valid = np.isfinite(metres) & (metres > 0)
            expected_mm = np.where(valid, np.rint(np.nan_to_num(metres).astype(np.float64) * 1000.0),
                                   0).astype(np.uint16)
            depth_bytes = metres.astype("<f4").tobytes()
        return np.ascontiguousarray(color), rgb, depth_bytes, expected_mm

    def publish(self, truncate_color: int = 0):
        """One frame (camera_info, depth, colour with one stamp); returns the stamp key.

        ``truncate_color`` bytes are cut off the colour data (a malformed frame)."""
        stamp = self.next_stamp()
        color, rgb, depth_bytes, expected_mm = self.make_frame()
        header = rt.Header(stamp=stamp, frame_id=FRAME_ID)
        info = rt.CameraInfo(header=header, height=H, width=W, distortion_model="plumb_bob",
                             d=[0.0] * 5, k=list(K),
                             r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                             p=[615.0, 0, 320.0, 0, 0, 615.0, 240.0, 0, 0, 0, 1.0, 0])
        depth_bpp = 2 if self.depth_enc == "16UC1" else 4
        depth = rt.Image(header=header, height=H, width=W, encoding=self.depth_enc,
                         is_bigendian=0, step=W * depth_bpp, data=depth_bytes)
        cbytes = color.tobytes()
        if truncate_color:
            cbytes = cbytes[:-truncate_color]
        col = rt.Image(header=header, height=H, width=W, encoding=self.color_enc,
                       is_bigendian=0, step=W * CHANNELS[self.color_enc], data=cbytes)
        self.w_info.write(info)
        self.w_depth.write(depth)
        self.w_color.write(col)
        key = (stamp.sec, stamp.nanosec)
        if not truncate_color:
            self.good.add(key)
            self.expected[key] = (rgb.tobytes(), expected_mm)
            while len(self.expected) > 60:  # keep memory bounded: ~4 s of frames
                del self.expected[next(iter(self.expected))]
        return key

    def collect(self):
        for frame in rt.take_all(self.r_rgbd):
            key = (frame.header.stamp.sec, frame.header.stamp.nanosec)
            assert key not in self.received, f"RgbdFrame {key} published twice"
            self.check(key, frame)
            self.received.add(key)
            self.expected.pop(key, None)

    def run(self, frames=None, until=None, timeout=10.0, **publish_kw):
        """Publish at RATE_HZ: ``frames`` frames, or until ``until()`` is true (fails on timeout).
        Returns the keys published."""
        keys = []
        deadline = time.monotonic() + timeout
        while True:
            start = time.monotonic()
            keys.append(self.publish(**publish_kw))
            self.collect()
            if frames is not None and len(keys) >= frames:
                return keys
            if until is not None and until():
                return keys
            if not self.node.running():
                pytest.fail("feeding-camera exited")
            if start > deadline:
                if until is not None:
                    pytest.fail(f"no RgbdFrame on {RGBD_TOPIC} within {timeout} s "
                                f"({len(keys)} frames sent)")
                return keys
            time.sleep(max(0.0, 1.0 / RATE_HZ - (time.monotonic() - start)))

    def drain(self, seconds=2.0):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.collect()
            time.sleep(0.02)

    def check(self, key, frame):
        """A received frame equals what was sent with its stamp."""
        where = f"frame {key}"
        if key not in self.expected:
            if key not in self.good:
                pytest.fail(f"RgbdFrame with stamp {key} matches no well-formed input frame")
            pytest.fail(f"{where} arrived more than ~4 s late")
        rgb, mm = self.expected[key]
        assert frame.header.frame_id == FRAME_ID, where
        c, d = frame.color, frame.depth
        assert (c.encoding, c.height, c.width, c.step) == ("rgb8", H, W, W * 3), where
        assert len(c.data) == H * W * 3, where
        if c.data != rgb:
            got = np.frombuffer(c.data, np.uint8).reshape(H, W, 3)
            bad = np.argwhere(got != np.frombuffer(rgb, np.uint8).reshape(H, W, 3))
            pytest.fail(f"{where}: colour differs at {len(bad)} values, first (row, col, ch) "
                        f"{bad[0].tolist()} (input {self.color_enc})")
        assert (d.encoding, d.height, d.width, d.step) == ("16UC1", H, W, W * 2), where
        assert d.is_bigendian == 0, where
        got_mm = np.frombuffer(d.data, dtype="<u2").reshape(H, W)
        if not np.array_equal(got_mm, mm):
            bad = np.argwhere(got_mm != mm)
            r, col = bad[0]
            pytest.fail(f"{where}: depth differs at {len(bad)} pixels, first ({r}, {col}): "
                        f"{got_mm[r, col]} mm, expected {mm[r, col]} (input {self.depth_enc})")
        ci = frame.camera_info
        assert list(ci.k) == K and ci.distortion_model == "plumb_bob", where
        assert (ci.width, ci.height) == (W, H) and list(ci.d) == [0.0] * 5, where


@pytest.mark.parametrize(
    "color_enc,depth_enc,reliable_input",
    [("rgb8", "16UC1", True), ("bgr8", "32FC1", False), ("rgba8", "16UC1", False)],
)
def test_camera_frames_pixel_exact(participant, launch, bin_path, color_enc, depth_enc,
                                   reliable_input):
    node = launch([bin_path("feeding-camera")])
    rig = CameraRig(node, participant, color_enc, depth_enc, reliable_input, seed=len(color_enc))
    rig.run(until=lambda: rig.received, timeout=FIRST_FRAME_TIMEOUT)
    keys = rig.run(frames=TEST_FRAMES)
    rig.drain()
    assert node.running(), "feeding-camera exited"
    got = [k for k in keys if k in rig.received]
    print(f"{color_enc}/{depth_enc}: {len(got)}/{len(keys)} test frames came back, "
          f"{len(rig.received)} in all")
    assert len(got) >= MIN_RECEIVED, f"only {len(got)} of {len(keys)} frames came back"


def test_camera_drops_short_frame_and_keeps_going(participant, launch, bin_path):
    node = launch([bin_path("feeding-camera")])
    rig = CameraRig(node, participant, "rgb8", "16UC1", reliable_input=True, seed=7)
    rig.run(until=lambda: rig.received, timeout=FIRST_FRAME_TIMEOUT)
    bad = rig.run(frames=3, truncate_color=W * 3)  # one row short
    bad += rig.run(frames=2, truncate_color=W * H * 3 - 10)  # almost nothing
    after = rig.run(until=lambda: any(k > bad[-1] for k in rig.received), timeout=10.0)
    rig.drain(1.0)
    assert node.running(), "feeding-camera died on a malformed frame"
    assert not [k for k in bad if k in rig.received], "a malformed frame was published"
    assert any(k in rig.received for k in after)
    reason = re.compile(r"short|length|data.*step|step.*data", re.IGNORECASE)
    deadline = time.monotonic() + 5
    while not reason.search(node.stderr()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert reason.search(node.stderr()), "stderr does not say why the frame was dropped"


def test_probe_publish_matches_json(participant, launch, bin_path):
    probe = launch([bin_path("feeding-msg-probe"), "publish"])
    catalogue = wait_probe_catalogue(probe)
    readers = {}
    for ros_type, line in catalogue.items():
        if ros_type not in rt.TYPES:
            print(f"note: the probe also offers {ros_type}, which ros2_types lacks; not checked")
            continue
        assert line["topic"] == "/probe/" + rt.topic_suffix(ros_type), line["topic"]
        readers[ros_type] = rt.reader(participant, ros_type, line["topic"],
                                      rt.qos(reliable=True, transient_local=True, depth=1))
    got = {}
    deadline = time.monotonic() + 15
    while len(got) < len(readers) and time.monotonic() < deadline:
        for ros_type, rd in readers.items():
            if ros_type not in got:
                samples = rt.take_all(rd)
                if samples:
                    got[ros_type] = samples[-1]
        time.sleep(0.05)
    missing = sorted(set(readers) - set(got))
    assert not missing, f"nothing received on {missing}"
    for ros_type, sample in got.items():
        rt.assert_plain_equal(ros_type, catalogue[ros_type]["value"], rt.to_plain(sample))


def test_probe_echo_round_trip(participant, launch, bin_path):
    echo = launch([bin_path("feeding-msg-probe"), "echo", "--duration", "20"])
    writers = {n: rt.writer(participant, n, "/probe_in/" + rt.topic_suffix(n),
                            rt.qos(reliable=True, depth=10)) for n in rt.TYPES}
    samples = {n: rt.sample(n) for n in rt.TYPES}
    seen = set()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        seen = {d.get("type") for d in echo.json_lines()}
        if all(n in seen for n in rt.REQUIRED_TYPES):
            break
        if not echo.running():
            pytest.fail("feeding-msg-probe echo exited early")
        for name, wr in writers.items():
            if name not in seen:
                wr.write(samples[name])
        time.sleep(0.2)
    missing = sorted(set(rt.REQUIRED_TYPES) - set(seen))
    assert not missing, f"echo printed nothing for {missing} within 15 s"
    for name in [n for n in rt.EXTRA_TYPES if n not in seen]:
        print(f"note: echo did not print {name} (not required)")
    for d in echo.json_lines():
        name = d.get("type")
        if name not in rt.TYPES:
            print(f"note: echo printed an unknown type {name!r}")
            continue
        assert "value" in d, d
        rt.assert_plain_equal(name, rt.sample_plain(name), d["value"])


def test_camera_exits_cleanly_on_sigint(participant, launch, bin_path):
    """Design: every node shuts down cleanly on SIGINT (exit code 0, promptly)."""
    node = launch([bin_path("feeding-camera")])
    rd = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", RGBD_TOPIC)
    deadline = time.monotonic() + FIRST_FRAME_TIMEOUT
    while not rd.get_matched_publications():
        assert node.running(), "feeding-camera exited"
        assert time.monotonic() < deadline, f"feeding-camera never offered {RGBD_TOPIC}"
        time.sleep(0.1)
    start = time.monotonic()
    code = node.interrupt(timeout=5.0)
    assert code == 0, f"feeding-camera exited with {code} on SIGINT:\n{node.stderr()[-2000:]}"
    assert time.monotonic() - start < 5.0
