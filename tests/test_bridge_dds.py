"""The MuJoCo bridge as a ROS 2 peer over real DDS: its camera stream becomes RgbdFrames in
the Rust camera node, it follows trajectories sent on the ros2_control topic, refuses bad
ones while the arm holds, serves the F/T tare, and refuses a scene with an unknown food."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from conftest import NAMES, REPO_ROOT, wait_matched, wait_until  # noqa: E402
from mujoco_bridge import ros2_types as rt  # noqa: E402

ARM = [f"j2n6s200_joint_{i}" for i in range(1, 7)]
BRIDGE_ENV = {"PYTHONPATH": str(REPO_ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa"}


def bridge_cmd(*args):
    return [sys.executable, "-m", "mujoco_bridge", *args]


def latest_joints(reader, store):
    for js in rt.take_all(reader):
        store["q"] = np.array(js.position)
        store["n"] = store.get("n", 0) + 1
    return store.get("q")


def trajectory(names, points, sec=0):
    return rt.JointTrajectory(
        header=rt.Header(stamp=rt.Time(sec=sec, nanosec=0), frame_id=""),
        joint_names=list(names),
        points=[rt.JointTrajectoryPoint(positions=list(p), velocities=[], accelerations=[], effort=[],
                                        time_from_start=rt.Duration(sec=int(t), nanosec=int((t % 1) * 1e9)))
                for t, p in points])


def test_camera_stream_reaches_the_rust_camera_node(participant, launch, bin_path):
    camera = launch([bin_path("feeding-camera")], tag="camera")
    bridge = launch(bridge_cmd("--seed", "4", "--camera-rate", "10"), env=BRIDGE_ENV, tag="bridge")
    rd = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=10))
    frames = []

    def got_frames():
        assert bridge.running(), bridge.describe()
        frames.extend(rt.take_all(rd))
        return len(frames) >= 3

    wait_until(got_frames, timeout=60, what="three RgbdFrames from the bridge through feeding-camera")
    f = frames[-1]
    assert (f.color.width, f.color.height, f.color.encoding) == (640, 480, "rgb8")
    assert (f.depth.encoding, f.depth.step) == ("16UC1", 1280)
    mm = np.frombuffer(f.depth.data, "<u2")
    assert 200 < np.median(mm[mm > 0]) < 600, "the plate is not 20-60 cm below the wrist camera"
    assert f.camera_info.k[0] == pytest.approx(615.0)
    assert camera.running()


def test_trajectories_over_dds_and_bad_ones_refused(participant, launch):
    bridge = launch(bridge_cmd("--seed", "1", "--camera-rate", "0"), env=BRIDGE_ENV, tag="bridge")
    js = rt.reader(participant, "sensor_msgs/msg/JointState", NAMES["joint_states"], rt.qos(depth=50))
    w = rt.writer(participant, "trajectory_msgs/msg/JointTrajectory", NAMES["joint_trajectory"],
                  rt.qos(depth=10))
    store = {}
    wait_until(lambda: latest_joints(js, store) is not None, timeout=60, what="/joint_states from the bridge")
    wait_matched(w)  # the trajectory writer and the bridge's reader
    q0 = latest_joints(js, store)
    bad = [
        trajectory(["x1", "x2", "x3", "x4", "x5", "x6"], [(1.0, q0)]),
        trajectory(ARM, [(1.0, [float("nan")] * 6)]),
        trajectory(ARM, []),
        trajectory(ARM, [(1.0, list(q0[:1]) + [0.1] + list(q0[2:]))]),  # joint 2 below 47 deg
    ]
    for msg in bad:
        w.write(msg)
    time.sleep(2.0)
    q_after = latest_joints(js, store)
    assert np.all(np.abs(q_after - q0) < 0.005), f"the arm moved on a bad trajectory: {q_after - q0}"
    wait_until(lambda: bridge.stderr().count("trajectory refused") >= 1, timeout=5, what="a refusal on the log")
    assert bridge.running()
    target = q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    w.write(trajectory(ARM, [(1.0, target)]))
    wait_until(lambda: np.all(np.abs(latest_joints(js, store) - target) < 0.01), timeout=10,
               what="the arm to reach the target")


def test_tare_service_and_wrench_stream(participant, launch):
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    launch(bridge_cmd("--seed", "2", "--camera-rate", "0"), env=BRIDGE_ENV, tag="bridge")
    wr = rt.reader(participant, "geometry_msgs/msg/WrenchStamped", NAMES["wrench"],
                   rt.qos(reliable=False, depth=50))
    rq, rr = rt.service_topics("/wireless_ft/set_bias")
    req_w = DataWriter(participant, Topic(participant, rq, rt.SetBoolRequest), qos=rt.qos(depth=10))
    rep_r = DataReader(participant, Topic(participant, rr, rt.SetBoolResponse), qos=rt.qos(depth=10))
    samples = []
    wait_until(lambda: samples.extend(rt.take_all(wr)) or len(samples) > 10, timeout=60, what="wrench samples")
    t0, n0 = time.monotonic(), len(samples)
    while time.monotonic() - t0 < 2.0:  # drain often: the reader keeps only the last 50
        samples.extend(rt.take_all(wr))
        time.sleep(0.05)
    rate = (len(samples) - n0) / (time.monotonic() - t0)
    assert rate > 80, f"wrench at {rate:.0f} Hz"
    assert samples[-1].header.frame_id == "forque_ft_sensor"
    replies = []

    def answered():
        req_w.write(rt.SetBoolRequest(client_guid=0x1122334455667788, sequence_number=7, data=True))
        time.sleep(0.2)
        replies.extend(rt.take_all(rep_r))
        return replies

    wait_until(answered, timeout=20, what="a reply from /wireless_ft/set_bias")
    r = replies[0]
    assert (r.client_guid, r.sequence_number, r.success) == (0x1122334455667788, 7, True)
    time.sleep(0.5)
    rt.take_all(wr)
    time.sleep(0.5)
    after = rt.take_all(wr)
    f = np.array([[s.wrench.force.x, s.wrench.force.y, s.wrench.force.z] for s in after])
    assert len(f) > 20 and np.all(np.abs(f.mean(axis=0)) < 0.1), f.mean(axis=0)
    assert 0.005 < f.std(axis=0).mean() < 0.2, "the wrench has no sensor noise"


def test_scene_with_unknown_food_is_refused(tmp_path):
    scene = tmp_path / "bad.yaml"
    scene.write_text("plate: {center: [0.45, 0.0], radius: 0.11}\nitems:\n  - {food: durian, xy: [0, 0]}\n")
    r = subprocess.run(bridge_cmd("--scene", str(scene)), capture_output=True, text=True, timeout=60,
                       env={**os.environ, **BRIDGE_ENV})
    assert r.returncode == 2, r
    assert "durian" in r.stderr and "known foods" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_clock_and_ground_truth_topics(participant, launch):
    import json as _json

    launch(bridge_cmd("--scene", str(REPO_ROOT / "config/scenes/demo_plate.yaml"), "--camera-rate", "0", "--clock"),
           env=BRIDGE_ENV, tag="bridge")
    clock = rt.reader(participant, "rosgraph_msgs/msg/Clock", NAMES["clock"], rt.qos(depth=100))
    truth = rt.reader(participant, "std_msgs/msg/String", "/sim/ground_truth", rt.qos(transient_local=True, depth=1))
    ticks, docs = [], []

    def got():
        ticks.extend(c.clock.sec + c.clock.nanosec * 1e-9 for c in rt.take_all(clock))
        docs.extend(_json.loads(s.data) for s in rt.take_all(truth))
        return len(ticks) > 50 and docs

    wait_until(got, timeout=60, what="/clock and /sim/ground_truth")
    assert all(b >= a for a, b in zip(ticks, ticks[1:])), "/clock went backwards"
    assert ticks[-1] - ticks[0] > 0.3
    items = docs[-1]["items"]
    assert [i["food"] for i in items] == ["carrot", "cantaloupe", "strawberry", "banana", "broccoli", "grape"]
    assert {i["environment"] for i in items} == {"isolated", "wall", "stack"}
