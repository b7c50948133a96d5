"""`feeding dataset export` (issue 26): a recorded session -> one record per attempt with
the chosen item's crop as feeding-spanet made it, and the frames with their boxes in COCO.

The session: the committed recording of the simulated demo plate (the RealSense topics as
the MuJoCo bridge published them), the items feeding-spanet's own code scored on it
(`feeding replay`), and three attempts (targets and trials) written beside them by
`rosbags`' rosbag2 MCAP writer, which nobody here wrote. Each exported crop must equal,
byte for byte, the crop `training/crop.py` (the numpy twin of crop.rs) cuts from the
frame `mcap-ros2-support` decodes out of the bag; the records must carry each trial's
action, outcome and force. A bag cut short exports what it holds and says so; a bag
without the trials is refused, naming the topic. No DDS here.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from PIL import Image
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from conftest import NAMES, REPO_ROOT
from mujoco_bridge import ros2_types as rt

sys.path.insert(0, str(REPO_ROOT / "training"))
from crop import Crop  # noqa: E402

GOLDEN = REPO_ROOT / "tests" / "golden" / "plate_demo.mcap"
CARD = yaml.safe_load((REPO_ROOT / "models" / "spanet.card.yaml").read_text())["input"]
# (index of the scored frame the target was chosen on, action code, success, peak force)
ATTEMPTS = [(1, 1, True, 12.5), (3, 2, False, 3.25), (5, 4, True, 7.0)]
# The attempt (index in ATTEMPTS) the person judged otherwise than the force check did.
PERSON_JUDGED = 1


def decoded(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros in reader.iter_decoded_messages():
            yield channel.topic, message, ros


def raw(path):
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            yield channel.topic, schema, message


@pytest.fixture
def session(bin_path, tmp_path):
    """The session bag (.mcap file), the scored arrays and the targets written into it."""
    tmp = tmp_path / "session_bag"
    tmp.mkdir()
    scored_bag = tmp / "scored.mcap"
    r = subprocess.run([str(bin_path("feeding")), "replay", str(GOLDEN), "-o", str(scored_bag)],
                       capture_output=True, text=True, timeout=300, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    scored = [(m.log_time, ros) for topic, m, ros in decoded(scored_bag) if topic == NAMES["items_scored"]]
    assert len(scored) > max(a[0] for a in ATTEMPTS)

    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, text in rt.FEEDING_MSG_DEFS.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    T = ts.types
    messages = []  # (log_time, topic, msgtype, cdr bytes)
    for topic, schema, m in raw(GOLDEN):
        messages.append((m.log_time, topic, schema.name, m.data))
    for topic, schema, m in raw(scored_bag):
        if topic == NAMES["items_scored"]:
            messages.append((m.log_time, topic, schema.name, m.data))
    targets = []
    for k, (index, action, success, force) in enumerate(ATTEMPTS):
        log_time, array = scored[index]
        item = array.items[k % len(array.items)]
        stamp = T["builtin_interfaces/msg/Time"](sec=array.header.stamp.sec, nanosec=array.header.stamp.nanosec)
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=0.1, y=0.0, z=0.05),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        target = T["feeding_msgs/msg/AcquisitionTarget"](
            header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="j2n6s200_link_base"),
            item_id=item.id, action=action, expected_success=0.75, food_pose=pose, skewer_force_n=0.0)
        trial_stamp = T["builtin_interfaces/msg/Time"](sec=array.header.stamp.sec + 2, nanosec=0)
        trial = T["feeding_msgs/msg/AcquisitionTrial"](
            stamp=trial_stamp, food=item.label, environment=item.environment, action=action,
            success=success, peak_force_n=force, item_id=item.id, decided_by=0)
        messages.append((log_time + 1_000_000, NAMES["target"], "feeding_msgs/msg/AcquisitionTarget",
                         bytes(ts.serialize_cdr(target, "feeding_msgs/msg/AcquisitionTarget"))))
        messages.append((log_time + 2_000_000, NAMES["trials"], "feeding_msgs/msg/AcquisitionTrial",
                         bytes(ts.serialize_cdr(trial, "feeding_msgs/msg/AcquisitionTrial"))))
        if k == PERSON_JUDGED:
            # The person said otherwise on the web page: the same trial, decided by them.
            verdict = T["feeding_msgs/msg/AcquisitionTrial"](
                stamp=trial_stamp, food=item.label, environment=item.environment, action=action,
                success=not success, peak_force_n=force, item_id=item.id, decided_by=1)
            messages.append((log_time + 3_000_000, NAMES["trials"], "feeding_msgs/msg/AcquisitionTrial",
                             bytes(ts.serialize_cdr(verdict, "feeding_msgs/msg/AcquisitionTrial"))))
        targets.append((array, item))
    messages.sort(key=lambda m: m[0])
    out = tmp / "session"
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for _, topic, msgtype, _ in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
        for log_time, topic, _, data in messages:
            w.write(conns[topic], log_time, data)
    (bag,) = out.glob("*.mcap")
    return bag, targets


def export(bin_path, bags, out):
    return subprocess.run([str(bin_path("feeding")), "dataset", "export", *map(str, bags), "-o", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=REPO_ROOT)


def frames_by_stamp(bag):
    out = {}
    for topic, _, ros in decoded(bag):
        if topic == NAMES["color_image"]:
            out[(ros.header.stamp.sec, ros.header.stamp.nanosec)] = ros
    return out


def test_each_attempt_is_a_record_with_the_crop_spanet_saw(session, bin_path, tmp_path):
    bag, targets = session
    r = export(bin_path, [bag], tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "3 of 3 trials exported" in r.stdout, r.stdout
    records = [json.loads(line) for line in (tmp_path / "out" / "attempts.jsonl").read_text().splitlines()]
    assert len(records) == 3
    frames = frames_by_stamp(bag)
    for k, (rec, (array, item), (_, action, success, force)) in enumerate(zip(records, targets, ATTEMPTS)):
        assert rec["item_id"] == item.id and rec["label"] == item.label
        assert rec["box"] == [item.box.x_offset, item.box.y_offset, item.box.width, item.box.height]
        assert rec["action_code"] == action and rec["force_check_success"] is success
        assert rec["peak_force_n"] == pytest.approx(force)
        if k == PERSON_JUDGED:
            assert rec["decided_by"] == "person" and rec["success"] is (not success), rec
        else:
            assert rec["decided_by"] == "force check" and rec["success"] is success, rec
        assert rec["frame_stamp"] == [array.header.stamp.sec, array.header.stamp.nanosec]
        assert len(rec["success_rates"]) == 6
        # The crop, cut again by crop.py from the frame as mcap-ros2-support decodes it.
        img = frames[tuple(rec["frame_stamp"])]
        assert img.encoding == "rgb8"
        rgb = np.frombuffer(bytes(img.data), np.uint8).reshape(img.height, img.width, 3)
        # The full frame, as recorded.
        frame = np.asarray(Image.open(tmp_path / "out" / rec["frame"]).convert("RGB"))
        assert np.array_equal(frame, rgb), f"{np.count_nonzero(frame != rgb)} bytes of the frame differ"
        b = item.box
        want = Crop.new((b.x_offset, b.y_offset, b.width, b.height), img.width, img.height,
                        CARD["size"], CARD["crop_margin"]).sample_rgb(rgb, pad=tuple(CARD.get("pad_value", (0, 0, 0))))
        got = np.asarray(Image.open(tmp_path / "out" / rec["crop"]).convert("RGB"))
        assert got.shape == (CARD["size"], CARD["size"], 3)
        assert np.array_equal(got, want), f"attempt {rec['attempt']}: {np.count_nonzero(got != want)} bytes differ"
    coco = json.loads((tmp_path / "out" / "coco.json").read_text())
    assert len(coco["images"]) == 3
    names = {c["id"]: c["name"] for c in coco["categories"]}
    for image, (array, _) in zip(coco["images"], targets):
        boxes = [a for a in coco["annotations"] if a["image_id"] == image["id"]]
        assert sorted((names[a["category_id"]], tuple(a["bbox"])) for a in boxes) == sorted(
            (i.label, (i.box.x_offset, i.box.y_offset, i.box.width, i.box.height)) for i in array.items)
    # A second export into the same directory is refused rather than mixed in.
    again = export(bin_path, [bag], tmp_path / "out")
    assert again.returncode == 1 and "not empty" in again.stderr


def test_a_cut_bag_exports_what_it_holds(session, bin_path, tmp_path):
    bag, _ = session
    data = bag.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.55)])
    r = export(bin_path, [cut], tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "cut short" in r.stdout, r.stdout
    lines = (tmp_path / "out" / "attempts.jsonl").read_text().splitlines()
    assert 0 < len(lines) < 3, r.stdout


def test_a_bag_without_the_trials_is_refused_by_topic(bin_path, tmp_path):
    r = export(bin_path, [GOLDEN], tmp_path / "out")
    assert r.returncode == 1
    for topic in (NAMES["items_scored"], NAMES["target"], NAMES["trials"]):
        assert topic in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
    r = export(bin_path, [tmp_path / "missing.mcap"], tmp_path / "out")
    assert r.returncode == 1 and "missing.mcap" in r.stderr
