"""`feeding bag record` then `feeding bag play` of a 30 Hz 640x480 RGB-D stream (10 s):
every message comes back byte for byte, on time. Python's `mcap` (not our reader) reads
both bags; a second recorder captures the replay."""

import statistics
from collections import defaultdict

import numpy as np
import pytest
from conftest import NAMES, started_recording, wait_until
from mcap.reader import make_reader

CAMERA_TOPICS = [
    NAMES["color_image"],
    NAMES["aligned_depth"],
    NAMES["color_info"],
]


def read_bag(path):
    """topic -> [(log_time, publish_time, bytes)] in file order."""
    out = defaultdict(list)
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out[channel.topic].append((message.log_time, message.publish_time, bytes(message.data)))
    return out


def test_record_then_play_reproduces_every_message(bin_path, launch, tmp_path):
    feeding, probe = bin_path("feeding"), bin_path("feeding-msg-probe")
    original, replayed = tmp_path / "original.mcap", tmp_path / "replayed.mcap"

    rec = launch([feeding, "bag", "record", "-o", original, "--topics", *CAMERA_TOPICS], tag="rec1")
    cam = launch([probe, "realsense", "--rate", "30", "--duration", "10"], tag="realsense")
    wait_until(lambda: not cam.running(), timeout=40, what="the synthetic camera to finish")
    assert cam.popen.returncode == 0, cam.describe()
    assert rec.interrupt() == 0, rec.describe()

    rec2 = launch([feeding, "bag", "record", "-o", replayed, "--topics", *CAMERA_TOPICS], tag="rec2")
    play = launch([feeding, "bag", "play", original, "--start-delay", "3"], tag="play")
    wait_until(lambda: started_recording(rec2, CAMERA_TOPICS) or not rec2.running(), timeout=15,
               what="the second recorder to subscribe")
    wait_until(lambda: not play.running(), timeout=40, what="the replay to finish")
    assert play.popen.returncode == 0, play.describe()
    assert rec2.interrupt() == 0, rec2.describe()

    a, b = read_bag(original), read_bag(replayed)
    for topic in CAMERA_TOPICS:
        assert len(a[topic]) == 300, f"{topic}: recorded {len(a[topic])} of 300"
        assert len(b[topic]) == len(a[topic]), f"{topic}: replayed {len(b[topic])} of {len(a[topic])}"
        for i, ((_, _, da), (_, _, db)) in enumerate(zip(a[topic], b[topic])):
            assert da == db, f"{topic} message {i} differs after replay"

    # Timing: each replayed message's send time (publish_time, stamped by the player's
    # DDS writer) against its original log time, both relative to the first message.
    a0 = min(m[0] for msgs in a.values() for m in msgs)
    b0 = min(m[1] for msgs in b.values() for m in msgs)
    errors_ms = [abs((mb[1] - b0) - (ma[0] - a0)) / 1e6
                 for t in CAMERA_TOPICS for ma, mb in zip(a[t], b[t])]
    errors_ms.sort()
    p50, p99 = statistics.median(errors_ms), errors_ms[int(0.99 * len(errors_ms))]
    print(f"replay send-time error: p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {errors_ms[-1]:.3f} ms")
    # The 5 ms target is measured by the benchmark; here a loose bound catches a broken scheduler
    # without failing on a busy shared machine.
    assert p50 < 5.0 and p99 < 20.0


def test_rate_option_halves_the_duration(bin_path, launch, tmp_path):
    feeding, probe = bin_path("feeding"), bin_path("feeding-msg-probe")
    original, replayed = tmp_path / "o.mcap", tmp_path / "r.mcap"
    rec = launch([feeding, "bag", "record", "-o", original, "--topics", NAMES["color_info"]], tag="rec1")
    cam = launch([probe, "realsense", "--rate", "20", "--duration", "2", "--width", "64", "--height", "48"])
    wait_until(lambda: not cam.running(), timeout=30, what="the synthetic camera")
    rec.interrupt()
    rec2 = launch([feeding, "bag", "record", "-o", replayed, "--topics", NAMES["color_info"]], tag="rec2")
    play = launch([feeding, "bag", "play", original, "--rate", "2", "--start-delay", "3"], tag="play")
    wait_until(lambda: not play.running(), timeout=30, what="the replay")
    rec2.interrupt()
    a, b = read_bag(original), read_bag(replayed)
    ta = [m[0] for m in a[NAMES["color_info"]]]
    tb = [m[1] for m in b[NAMES["color_info"]]]
    assert len(tb) == len(ta) == 40
    assert (tb[-1] - tb[0]) == pytest.approx((ta[-1] - ta[0]) / 2, rel=0.05)


def test_truncated_bag_plays_every_complete_message(bin_path, launch, tmp_path):
    """A recorder killed with SIGKILL leaves a file without footer: info and play still work."""
    feeding, probe = bin_path("feeding"), bin_path("feeding-msg-probe")
    bag = tmp_path / "killed.mcap"
    rec = launch([feeding, "bag", "record", "-o", bag, "--topics", NAMES["color_image"],
                  "--chunk-size", "100000"], tag="rec")
    cam = launch([probe, "realsense", "--rate", "30", "--duration", "3", "--width", "160", "--height", "120"])
    wait_until(lambda: not cam.running(), timeout=30, what="the synthetic camera")
    rec.popen.kill()
    rec.popen.wait(5)
    # Cut the file inside its last record as well.
    data = bag.read_bytes()
    bag.write_bytes(data[: len(data) - 1000])

    info = launch([feeding, "bag", "info", bag], tag="info")
    wait_until(lambda: not info.running(), timeout=20, what="bag info")
    assert info.popen.returncode == 0, info.describe()
    out = info.stdout()
    assert "TRUNCATED" in out and "unreadable" in out, out
    count = int(out.split("Count: ")[1].split()[0])
    assert count > 50, out

    rec2 = launch([feeding, "bag", "record", "-o", tmp_path / "again.mcap", "--topics", NAMES["color_image"]], tag="rec2")
    play = launch([feeding, "bag", "play", bag, "--start-delay", "3"], tag="play")
    wait_until(lambda: not play.running(), timeout=30, what="the replay")
    assert play.popen.returncode == 0, play.describe()
    assert "truncated" in play.stderr() and f"replayed {count} messages" in play.stderr(), play.describe()
    rec2.interrupt()
    assert len(read_bag(tmp_path / "again.mcap")[NAMES["color_image"]]) == count
    assert "panicked" not in play.stderr() + info.stderr()


def test_a_foreign_bag_of_any_message_length_replays_byte_for_byte(bin_path, launch, tmp_path):
    """A rosbag2 MCAP written by `rosbags` (not our writer), with messages whose CDR length
    is not a multiple of 4 (a 381-byte CameraInfo, strings of every length modulo 4): played by
    `feeding bag play` and recorded by `feeding bag record`, each comes back with exactly
    its bytes. RustDDS pads a payload to 4 bytes; the padding is declared in the
    encapsulation options and stripped by the reader (third_party/patches/rustdds/0016)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    info_topic, chatter = NAMES["color_info"], "/chatter"
    out = tmp_path / "foreign"
    sizes = {}
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        ci = w.add_connection(info_topic, "sensor_msgs/msg/CameraInfo", typestore=ts)
        st = w.add_connection(chatter, "std_msgs/msg/String", typestore=ts)
        for k in range(20):
            stamp = T["builtin_interfaces/msg/Time"](sec=100 + k, nanosec=7)
            roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
            info = T["sensor_msgs/msg/CameraInfo"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="camera_color_optical_frame"),
                height=480, width=640, distortion_model="plumb_bob" + "x" * (k % 4),
                d=np.zeros(5), k=np.arange(9.0), r=np.eye(3).ravel(), p=np.arange(12.0),
                binning_x=0, binning_y=0, roi=roi)
            data = bytes(ts.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
            sizes.setdefault(info_topic, set()).add(len(data))
            w.write(ci, 1_000_000_000 + k * 50_000_000, data)
            text = T["std_msgs/msg/String"](data="x" * k)
            data = bytes(ts.serialize_cdr(text, "std_msgs/msg/String"))
            sizes.setdefault(chatter, set()).add(len(data))
            w.write(st, 1_000_000_000 + k * 50_000_000 + 1_000_000, data)
    (bag,) = out.glob("*.mcap")
    assert sizes[info_topic] == {381} and {n % 4 for n in sizes[chatter]} == {0, 1, 2, 3}, sizes

    feeding = bin_path("feeding")
    replayed = tmp_path / "replayed.mcap"
    rec = launch([feeding, "bag", "record", "-o", replayed, "--topics", info_topic, chatter], tag="rec")
    play = launch([feeding, "bag", "play", bag, "--start-delay", "3"], tag="play")
    wait_until(lambda: started_recording(rec, [info_topic, chatter]) or not rec.running(), timeout=15,
               what="the recorder to subscribe")
    wait_until(lambda: not play.running(), timeout=40, what="the replay to finish")
    assert play.popen.returncode == 0, play.describe()
    assert rec.interrupt() == 0, rec.describe()

    a, b = read_bag(bag), read_bag(replayed)
    for topic in (info_topic, chatter):
        assert len(b[topic]) == len(a[topic]) == 20, f"{topic}: {len(b[topic])} of {len(a[topic])}"
        for i, ((_, _, da), (_, _, db)) in enumerate(zip(a[topic], b[topic])):
            assert db == da, f"{topic} message {i}: {len(da)} bytes written, {len(db)} came back"
