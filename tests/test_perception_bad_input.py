"""Bad input to the model nodes (feeding-detection, feeding-spanet): models that are
missing, not ONNX or disagree with their card stop the node at start with a message naming
the file (exit 1, no panic); over Cyclone DDS, an empty frame, a frame with no items, boxes
outside the image and a depth image of zeros give an empty or partial result with a
logged reason, and the node keeps running."""

import subprocess
import time

from conftest import NAMES, REPO_ROOT, wait_matched, wait_until
from mujoco_bridge import ros2_types as rt

W, H = 640, 480
K = [615.0, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0]


def run(args, **kw):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=30, cwd=REPO_ROOT, **kw)


def test_bad_models_stop_the_node_at_start_naming_the_file(bin_path, tmp_path):
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not an onnx model")
    (tmp_path / "junk.card.yaml").write_text((REPO_ROOT / "models/test_spanet.card.yaml").read_text())
    wrong_card = tmp_path / "wrong.card.yaml"
    wrong_card.write_text((REPO_ROOT / "models/test_spanet.card.yaml").read_text().replace("size: 64", "size: 96"))
    cases = [
        (["feeding-spanet", "-p", "model_path:=/nonexistent/spanet.onnx",
          "-p", f"card_path:={REPO_ROOT / 'models/test_spanet.card.yaml'}"], "/nonexistent/spanet.onnx"),
        (["feeding-spanet", "-p", f"model_path:={junk}"], "junk.onnx"),
        (["feeding-spanet", "-p", "model_path:=models/test_spanet.onnx", "-p", f"card_path:={wrong_card}"],
         "[N, 3, 96, 96]"),
        (["feeding-detection", "-p", "model_path:=/nonexistent/detector.onnx",
          "-p", f"card_path:={REPO_ROOT / 'models/test_detector.card.yaml'}"], "/nonexistent/detector.onnx"),
    ]
    for (node, *params), words in cases:
        r = run([bin_path(node), "--ros-args", *params])
        assert r.returncode == 1, (node, params, r)
        assert words in r.stderr, (words, r.stderr)
        assert "panicked" not in r.stderr, r.stderr
    r = run([bin_path("feeding-spanet"), "--ros-args", "-p", "unknown_environment:=SOUP"])
    assert r.returncode == 2 and "unknown_environment" in r.stderr and "SOUP" in r.stderr, r.stderr


def frame(sec, pixels=True, depth_mm=400):
    header = rt.Header(stamp=rt.Time(sec=sec, nanosec=0), frame_id="camera_color_optical_frame")
    if not pixels:
        return rt.RgbdFrame(header=header)
    color = rt.Image(header=header, height=H, width=W, encoding="rgb8", is_bigendian=0, step=W * 3,
                     data=bytes([200]) * (W * H * 3))
    depth = rt.Image(header=header, height=H, width=W, encoding="16UC1", is_bigendian=0, step=W * 2,
                     data=int(depth_mm).to_bytes(2, "little") * (W * H))
    info = rt.CameraInfo(header=header, height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 5, k=K,
                         r=[0.0] * 9, p=[0.0] * 12)
    return rt.RgbdFrame(header=header, color=color, depth=depth, camera_info=info)


def item(id_, x, y, w, h, env=1):
    return rt.FoodItem(id=id_, label="carrot", detection_score=0.9,
                       box=rt.RegionOfInterest(x_offset=x, y_offset=y, height=h, width=w, do_rectify=False),
                       environment=env)


def test_spanet_node_keeps_running_on_bad_frames_and_items(participant, launch, bin_path):
    node = launch([bin_path("feeding-spanet"), "--ros-args", "-p", "model_path:=models/test_spanet.onnx"],
                  tag="spanet")
    frames = rt.writer(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=5))
    items = rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_classified"],
                      rt.qos(depth=10))
    scored = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"],
                       rt.qos(depth=20))
    out = {}

    def send(sec, f, its):
        frames.write(f)
        items.write(rt.FoodItemArray(header=f.header, items=its))

    def got(sec):
        for m in rt.take_all(scored):
            out[m.header.stamp.sec] = m
        assert node.running(), node.describe()
        return sec in out

    wait_until(lambda: "started on ROS domain" in node.stderr() or not node.running(), timeout=20,
               what="spanet start")
    wait_matched(frames, items, scored)
    # 1. An empty frame (no pixels) with an item: published without rates, reason logged.
    send(1, frame(1, pixels=False), [item("a", 10, 10, 20, 20)])
    wait_until(lambda: got(1), timeout=15, what="the empty frame's items")
    assert [len(i.success_rates) for i in out[1].items] == [0]
    # 2. A frame with no items: an empty result.
    send(2, frame(2), [])
    wait_until(lambda: got(2), timeout=10, what="the itemless frame")
    assert out[2].items == []
    # 3. Boxes outside the image / without area beside a good one; depth zeros.
    send(3, frame(3, depth_mm=0), [item("out", 900, 10, 20, 20), item("flat", 10, 10, 0, 5),
                                   item("ok", 300, 200, 40, 40), item("unknown", 100, 100, 30, 30, env=0)])
    wait_until(lambda: got(3), timeout=10, what="the frame with bad boxes")
    by_id = {i.id: i for i in out[3].items}
    assert len(by_id["out"].success_rates) == 0 and len(by_id["flat"].success_rates) == 0
    assert len(by_id["ok"].success_rates) == 6 and by_id["ok"].pose.position.z == 0.0
    assert len(by_id["unknown"].success_rates) == 6 and by_id["unknown"].environment == 0
    for words in ["frame not scored", "lies outside", "no depth"]:
        wait_until(lambda: words in node.stderr(), timeout=5, what=f"'{words}' on stderr")
    assert "panicked" not in node.stderr()
    assert node.running(), node.describe()


def test_detection_node_keeps_running_on_an_empty_frame(participant, launch, bin_path):
    node = launch([bin_path("feeding-detection"), "--ros-args", "-p", "model_path:=models/test_detector.onnx"],
                  tag="detection")
    frames = rt.writer(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=5))
    detected = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_detected"],
                         rt.qos(depth=20))
    wait_until(lambda: "started on ROS domain" in node.stderr() or not node.running(), timeout=20,
               what="detection start")
    wait_matched(frames, detected)
    frames.write(frame(1, pixels=False))
    wait_until(lambda: "frame skipped" in node.stderr() or not node.running(), timeout=15,
               what="'frame skipped' on stderr")
    assert node.running(), node.describe()
    # A plain white frame afterwards: an empty item list, published.
    frames.write(frame(2))
    seen = []
    wait_until(lambda: seen.extend(rt.take_all(detected)) or any(m.header.stamp.sec == 2 for m in seen),
               timeout=15, what="detections of the white frame")
    assert [m for m in seen if m.header.stamp.sec == 2][0].items == []
    assert "panicked" not in node.stderr()
