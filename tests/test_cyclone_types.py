"""The Cyclone DDS IDL types in ros2_types.py agree with ROS 2 Jazzy's CDR (rosbags' serializer).

Pure Python, except ``test_dds_round_trip``, which sends over Cyclone DDS (run it in the
loopback network namespace).
"""

import time

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from mujoco_bridge import ros2_types as rt
from conftest import REPO_ROOT, wait_until

NUMPY_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
    "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}


@pytest.fixture(scope="module")
def typestore():
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, text in rt.FEEDING_MSG_DEFS.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def rosbags_value(ts, desc, value):
    """A plain value -> the object rosbags serializes, following field description ``desc``."""
    nodetype, detail = desc
    kind = nodetype.name
    if kind == "NAME":
        return rosbags_msg(ts, detail, value)
    if kind == "BASE":
        return value
    (subtype, subdetail), _ = detail
    if subtype.name == "BASE" and subdetail[0] != "string":
        return np.array(value, dtype=NUMPY_DTYPES[subdetail[0]])
    return [rosbags_value(ts, (subtype, subdetail), v) for v in value]


def rosbags_msg(ts, ros_type, plain):
    _, fields = ts.fielddefs[ros_type]
    cls = ts.types[ros_type]
    return cls(**{name: rosbags_value(ts, desc, plain[name]) for name, desc in fields})


VALUES = [(n, "sample") for n in rt.TYPES] + [(n, "default") for n in rt.TYPES]


def plain_of(ros_type, which):
    if which == "sample":
        return rt.sample_plain(ros_type)
    return rt.to_plain(rt.TYPES[ros_type]())


@pytest.mark.parametrize("ros_type,which", VALUES, ids=[f"{n}-{w}" for n, w in VALUES])
def test_cdr_matches_rosbags(typestore, ros_type, which):
    plain = plain_of(ros_type, which)
    ours = rt.from_plain(rt.TYPES[ros_type], plain).serialize()
    theirs = bytes(typestore.serialize_cdr(rosbags_msg(typestore, ros_type, plain), ros_type))
    assert ours[:4] == b"\x00\x01\x00\x00", "expected a CDR little-endian encapsulation header"
    assert ours == theirs, f"{ros_type}: cyclonedds and rosbags CDR differ"
    # and each side reads the other's bytes back to the same value
    back = rt.to_plain(typestore.deserialize_cdr(ours, ros_type))
    rt.assert_plain_equal(ros_type, plain, back)
    rt.assert_plain_equal(ros_type, plain, rt.to_plain(rt.TYPES[ros_type].deserialize(theirs)))


@pytest.mark.parametrize("names", [[f"j2n6s200_joint_{k}" for k in range(1, 7)], ["a"], []])
def test_hand_written_cdr_of_the_high_rate_streams_matches_rosbags(typestore, names):
    """The bridge writes /joint_states, the F/T stream and /clock with its own encoders
    (ros2_types.cdr_*): byte for byte what rosbags writes, padded to 4 as a DDS writer pads."""
    pad = lambda b: b + b"\0" * (-len(b) % 4)  # noqa: E731
    n = len(names)
    js = {"header": {"stamp": {"sec": 17, "nanosec": 999_999_999}, "frame_id": ""}, "name": names,
          "position": [0.1 * k - 1.0 for k in range(n)], "velocity": [1e-9 * k for k in range(n)], "effort": []}
    theirs = bytes(typestore.serialize_cdr(rosbags_msg(typestore, "sensor_msgs/msg/JointState", js),
                                           "sensor_msgs/msg/JointState"))
    assert rt.cdr_joint_state(17, 999_999_999, names, js["position"], js["velocity"]) == pad(theirs)
    frame = "forque_ft_sensor"[:max(1, 3 * n)]
    ws = {"header": {"stamp": {"sec": -2, "nanosec": 5}, "frame_id": frame},
          "wrench": {"force": {"x": 1.5, "y": -2.0, "z": 30.25}, "torque": {"x": 0.1, "y": 0.2, "z": -0.3}}}
    theirs = bytes(typestore.serialize_cdr(rosbags_msg(typestore, "geometry_msgs/msg/WrenchStamped", ws),
                                           "geometry_msgs/msg/WrenchStamped"))
    assert rt.cdr_wrench_stamped(-2, 5, frame, [1.5, -2.0, 30.25, 0.1, 0.2, -0.3]) == pad(theirs)
    theirs = bytes(typestore.serialize_cdr(rosbags_msg(typestore, "rosgraph_msgs/msg/Clock",
                                                       {"clock": {"sec": 3, "nanosec": n}}), "rosgraph_msgs/msg/Clock"))
    assert rt.cdr_clock(3, n) == pad(theirs)


def test_types_are_complete(typestore):
    """Every field rosbags (ROS 2 Jazzy) knows is in our struct, in the same order."""
    for ros_type, cls in rt.TYPES.items():
        _, fields = typestore.fielddefs[ros_type]
        assert list(rt._hints(cls)) == [name for name, _ in fields], ros_type
        assert cls.__idl_typename__ == "{}::msg::dds_::{}_".format(*ros_type.split("/")[::2])


def test_msg_files_match(typestore):
    """The repo's .msg files declare the fields assumed here: msgs/msg/ (the project's own,
    against FEEDING_MSG_DEFS) and msgs/ros2_std/ (vendored standard ones, against Jazzy)."""
    msgs = REPO_ROOT / "msgs"
    checked = 0
    for ros_type in rt.TYPES:
        pkg, _, name = ros_type.split("/")
        path = (msgs / "msg" / f"{name}.msg" if pkg == "feeding_msgs"
                else msgs / "ros2_std" / pkg / "msg" / f"{name}.msg")
        if not path.is_file():
            continue
        consts, fields = get_types_from_msg(path.read_text(), ros_type)[ros_type]
        if pkg == "feeding_msgs":
            want = get_types_from_msg(rt.FEEDING_MSG_DEFS[ros_type], ros_type)[ros_type][1]
        else:
            want_consts, want = typestore.fielddefs[ros_type]
            assert sorted(consts) == sorted(want_consts), f"{path}: constants differ"
        assert fields == want, f"{path} differs from the contract"
        checked += 1
    if not checked:
        pytest.skip("no .msg files under msgs/ yet")


def _big_image():
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, 640 * 480 * 3, dtype=np.uint8).tobytes()
    return rt.Image(header=rt.Header(stamp=rt.Time(5, 6), frame_id="camera_color_optical_frame"),
                    height=480, width=640, encoding="rgb8", step=640 * 3, data=data)


def test_large_image_is_fast_and_exact(typestore):
    img = _big_image()
    t0 = time.perf_counter()
    buf = img.serialize()
    t1 = time.perf_counter()
    back = rt.Image.deserialize(buf)
    t2 = time.perf_counter()
    print(f"640x480x3 Image: serialize {1e3 * (t1 - t0):.1f} ms, deserialize {1e3 * (t2 - t1):.1f} ms")
    assert t2 - t1 < 0.05 and t1 - t0 < 0.05
    assert isinstance(back.data, bytes) and back.data == img.data
    # a list of ints is accepted too and gives the same bytes
    assert rt.Image(**{**vars(img), "data": list(img.data[:30])}).serialize() == \
        rt.Image(**{**vars(img), "data": img.data[:30]}).serialize()
    msg = typestore.deserialize_cdr(buf, "sensor_msgs/msg/Image")
    assert msg.data.tobytes() == img.data and msg.width == 640


def test_dds_round_trip(participant):
    """Python -> Python over Cyclone DDS: a full-size image and a nested feeding message."""
    cases = [("sensor_msgs/msg/Image", _big_image()),
             ("feeding_msgs/msg/FoodItemArray", rt.sample("feeding_msgs/msg/FoodItemArray"))]
    for ros_type, value in cases:
        topic = "/test/" + rt.topic_suffix(ros_type)
        rd = rt.reader(participant, ros_type, topic)
        wr = rt.writer(participant, ros_type, topic)
        wait_until(lambda: wr.get_matched_subscriptions(), 10, what=f"{topic} to match")
        wr.write(value)
        got = wait_until(lambda: rt.take_all(rd), 10, what=f"a sample on {topic}")
        assert len(got) == 1
        rt.assert_plain_equal(ros_type, rt.to_plain(value), rt.to_plain(got[0]))
