"""A hostile or broken peer (issue 8): a Cyclone DDS participant publishes, on every topic
the graph subscribes to, messages of the right type with wrong contents: sizes that
disagree with the data, NaN and infinity in every float field, huge sizes and ids, empty
arrays where one is expected, a 20 MB image, stamps in the far past and future, and floods
at 1 kHz. The whole graph (launch_scripts/run_graph.py: camera, detection, environment
classifier, SPANet, action selector, arm control, debug image; no simulator) must keep
running, log rate-limited errors (not one line per message), send no joint trajectory,
refuse an AcquireFood goal sent during the flood, and still work on good input after it."""

import os
import subprocess
import sys
import time

import numpy as np

from conftest import NAMES, REPO_ROOT, wait_until
from mujoco_bridge import ros2_types as rt

NAN, INF = float("nan"), float("inf")
W, H = 640, 480
K = [615.0, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0]
NODES = ["camera", "detection", "env_classifier", "spanet", "action_selector", "arm_control", "debug_image",
         "web_ui"]
JOINTS = [f"j2n6s200_joint_{i}" for i in range(1, 7)]


def hdr(sec=0, nanosec=0, frame="camera_color_optical_frame"):
    return rt.Header(stamp=rt.Time(sec=sec, nanosec=nanosec), frame_id=frame)


def now_hdr(frame="camera_color_optical_frame"):
    ns = time.time_ns()
    return hdr(ns // 1_000_000_000, ns % 1_000_000_000, frame)


STAMPS = [(0, 0), (-2 ** 31, 0), (2 ** 31 - 1, 999_999_999), (1, 2 ** 32 - 1)]


def bad_images(encoding, bpp):
    ok = bytes(W * H * bpp)
    return [
        rt.Image(header=now_hdr(), height=H, width=W, encoding=encoding, step=W * bpp, data=ok[:100]),  # short
        rt.Image(header=now_hdr(), height=H, width=W, encoding=encoding, step=W * bpp, data=ok + ok),  # long
        rt.Image(header=now_hdr(), height=2 ** 31, width=2 ** 31, encoding=encoding, step=2 ** 32 - 1, data=b"\0" * 16),
        rt.Image(header=now_hdr(), height=0, width=0, encoding=encoding, step=0, data=b""),  # empty
        rt.Image(header=now_hdr(), height=H, width=W, encoding="weird🙃", step=W * bpp, data=ok),
        rt.Image(header=now_hdr(), height=H, width=W, encoding=encoding, step=1, data=ok),  # step disagrees
        *[rt.Image(header=hdr(s, n), height=H, width=W, encoding=encoding, step=W * bpp, data=ok) for s, n in STAMPS],
    ]


def bad_infos():
    return [
        rt.CameraInfo(header=now_hdr(), height=H, width=W, distortion_model="plumb_bob", d=[NAN] * 5,
                      k=[NAN] * 9, r=[INF] * 9, p=[-INF] * 12),
        rt.CameraInfo(header=now_hdr(), height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 100000,
                      k=[0.0] * 9, r=[0.0] * 9, p=[0.0] * 12),
        rt.CameraInfo(header=now_hdr(), height=2 ** 32 - 1, width=0, distortion_model="", d=[], k=K,
                      r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], p=[0.0] * 12),
    ]


def bad_items():
    def item(**kw):
        base = dict(id="x", label="carrot", detection_score=0.9,
                    box=rt.RegionOfInterest(x_offset=100, y_offset=100, width=50, height=30), environment=1,
                    success_rates=[0.5] * 6, skewer_axis_px=[rt.Point(1, 2, 0), rt.Point(3, 4, 0)],
                    pose=rt.Pose(position=rt.Point(0.0, 0.0, 0.35), orientation=rt.Quaternion(0, 0, 0, 1)))
        base.update(kw)
        return rt.FoodItem(**base)

    nan_pose = rt.Pose(position=rt.Point(NAN, INF, -INF), orientation=rt.Quaternion(NAN, NAN, NAN, NAN))
    items = [
        item(success_rates=[NAN, INF, -INF, 2.0, -1.0, NAN]),
        item(success_rates=[]),
        item(success_rates=[0.9] * 100),
        item(pose=nan_pose),
        item(pose=rt.Pose(position=rt.Point(1e300, -1e300, 1e300), orientation=rt.Quaternion(0, 0, 0, 0))),
        item(box=rt.RegionOfInterest(x_offset=2 ** 32 - 1, y_offset=2 ** 32 - 1, width=2 ** 32 - 1,
                                     height=2 ** 32 - 1)),
        item(skewer_axis_px=[]),
        item(skewer_axis_px=[rt.Point(NAN, INF, 0)] * 1000),
        item(environment=255, id="", label="💥" * 1000),
        item(detection_score=NAN),
    ]
    plate = rt.Plate(found=True, center_u=NAN, center_v=INF, radius_px=-1.0, table_plane=[NAN, NAN, NAN])
    out = [rt.FoodItemArray(header=now_hdr(), items=items, plate=plate),
           rt.FoodItemArray(header=now_hdr(), items=[item(id=f"i{k}") for k in range(5000)], plate=rt.Plate()),
           rt.FoodItemArray(header=now_hdr(), items=[], plate=plate)]
    out += [rt.FoodItemArray(header=hdr(s, n), items=items[:1], plate=rt.Plate()) for s, n in STAMPS]
    return out


def bad_frames():
    color, depth = bad_images("rgb8", 3), bad_images("16UC1", 2)
    info = bad_infos()
    frames = [rt.RgbdFrame(header=c.header, color=c, depth=d, camera_info=info[k % len(info)])
              for k, (c, d) in enumerate(zip(color, depth))]
    big = rt.Image(header=now_hdr(), height=1750, width=4000, encoding="rgb8", step=12000, data=bytes(21_000_000))
    frames.append(rt.RgbdFrame(header=big.header, color=big, depth=depth[0], camera_info=info[0]))
    return frames


def bad_joints():
    return [
        rt.JointState(header=now_hdr(""), name=JOINTS, position=[NAN] * 6, velocity=[INF] * 6, effort=[]),
        rt.JointState(header=now_hdr(""), name=JOINTS, position=[], velocity=[], effort=[]),
        rt.JointState(header=now_hdr(""), name=["nope"] * 6, position=[0.0] * 6, velocity=[], effort=[]),
        rt.JointState(header=now_hdr(""), name=JOINTS, position=[1e300] * 6, velocity=[0.0] * 100, effort=[]),
        rt.JointState(header=now_hdr(""), name=JOINTS * 1000, position=[0.1] * 6000, velocity=[], effort=[]),
        *[rt.JointState(header=hdr(s, n, ""), name=JOINTS, position=[0.0] * 6, velocity=[], effort=[])
          for s, n in STAMPS],
    ]


def bad_wrenches():
    out = []
    for f in [(NAN, 0, 0), (INF, -INF, 0), (1e30, 1e30, 1e30), (0.0, 0.0, 0.0)]:
        out.append(rt.WrenchStamped(header=now_hdr("forque_ft_sensor"),
                                    wrench=rt.Wrench(force=rt.Vector3(*map(float, f)), torque=rt.Vector3(NAN, 0, 0))))
    out += [rt.WrenchStamped(header=hdr(s, n, "forque_ft_sensor"), wrench=rt.Wrench()) for s, n in STAMPS]
    return out


def test_the_graph_survives_a_hostile_peer_and_never_moves_the_arm(participant, launch, bin_path, domain_id):
    bin_path("feeding-arm-control")
    graph = launch([sys.executable, REPO_ROOT / "launch_scripts" / "run_graph.py", "--max-restarts", "0"],
                   tag="graph")
    wait_until(lambda: "action /feeding/acquire_food" in graph.stderr() or not graph.running(), timeout=60,
               what="the graph to start")
    assert graph.running(), graph.describe()
    commands = rt.reader(participant, "trajectory_msgs/msg/JointTrajectory", NAMES["joint_trajectory"],
                         rt.qos(depth=100))
    rgbd_out = rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], rt.qos(depth=10))
    big = rt.qos(depth=50)
    w = {
        "color": rt.writer(participant, "sensor_msgs/msg/Image", NAMES["color_image"], big),
        "depth": rt.writer(participant, "sensor_msgs/msg/Image", NAMES["aligned_depth"], big),
        "info": rt.writer(participant, "sensor_msgs/msg/CameraInfo", NAMES["color_info"], big),
        "rgbd": rt.writer(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"], big),
        "detected": rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_detected"], big),
        "classified": rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_classified"], big),
        "scored": rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"], big),
        "debug": rt.writer(participant, "sensor_msgs/msg/Image", NAMES["debug_image"], big),
        "joints": rt.writer(participant, "sensor_msgs/msg/JointState", NAMES["joint_states"], rt.qos(depth=100)),
        "wrench": rt.writer(participant, "geometry_msgs/msg/WrenchStamped", NAMES["wrench"],
                            rt.qos(reliable=False, depth=100)),
        "trials": rt.writer(participant, "feeding_msgs/msg/AcquisitionTrial", NAMES["trials"], big),
        "clock": rt.writer(participant, "rosgraph_msgs/msg/Clock", NAMES["clock"], rt.qos(depth=100)),
    }
    time.sleep(2.0)  # discovery
    tried = {}
    t0 = time.monotonic()
    # One of each, paced so the receivers' histories are not overrun.
    for key, msgs in [("color", bad_images("rgb8", 3)), ("depth", bad_images("16UC1", 2)), ("info", bad_infos()),
                      ("rgbd", bad_frames()), ("detected", bad_items()), ("classified", bad_items()),
                      ("scored", bad_items()), ("debug", bad_images("rgb8", 3)), ("joints", bad_joints()), ("wrench", bad_wrenches())]:
        for m in msgs:
            w[key].write(m)
            time.sleep(0.03)
        tried[key] = len(msgs)
    trials = [rt.AcquisitionTrial(stamp=rt.Time(sec=-5, nanosec=0), food="", environment=250, action=200,
                                  success=True, peak_force_n=NAN),
              rt.AcquisitionTrial(stamp=rt.Time(sec=1, nanosec=0), food="💥" * 10000, environment=1, action=1,
                                  success=False, peak_force_n=INF)]
    for m in trials:
        w["trials"].write(m)
    tried["trials"] = len(trials)
    # Floods at 1 kHz for 2 s: joint states, wrench, clock, scored items; a goal meanwhile.
    goal = subprocess.Popen([str(bin_path("feeding")), "acquire", "--timeout", "15"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT,
                            env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
    js = [m for m in bad_joints() if len(m.name) <= 6]  # small ones: the flood is about rate
    ws, sc = bad_wrenches(), bad_items()[:1]
    start = time.perf_counter()
    for k in range(2000):
        time.sleep(max(0.0, start + k * 0.001 - time.perf_counter()))
        w["joints"].write(js[k % len(js)])
        w["wrench"].write(ws[k % len(ws)])
        w["clock"].write(rt.Clock(clock=rt.Time(sec=[0, -2 ** 31, 2 ** 31 - 1][k % 3], nanosec=k % 1000)))
        if k % 100 == 0:
            w["scored"].write(sc[0])
    flood_s = time.perf_counter() - start
    out, err = goal.communicate(timeout=60)
    assert "panicked" not in err, err
    results = [ln for ln in out.splitlines() if '"result"' in ln]
    assert results and '"status": 0' not in results[0], f"a goal succeeded on hostile input: {out}"
    time.sleep(1.0)
    # Nothing moved the arm.
    assert rt.take_all(commands) == [], "a joint trajectory was sent"
    # Every node is alive and logged at a bounded rate.
    assert graph.running(), graph.describe()
    log = graph.stderr()
    assert "exited" not in log, log[-5000:]
    assert "panicked" not in log, log[-5000:]
    elapsed = time.monotonic() - t0
    for node in NODES:
        lines = [ln for ln in log.splitlines() if ln.startswith(f"[{node}]")]
        per_s = len(lines) / elapsed
        print(f"{node}: {len(lines)} log lines in {elapsed:.0f} s")
        assert per_s < 6, f"{node} logged {len(lines)} lines in {elapsed:.0f} s (not rate limited)"
    for name in ("camera", "spanet", "env_classifier", "action_selector", "arm_control"):
        assert any(ln.startswith(f"[{name}]") and ("WARN" in ln or "ERROR" in ln) for ln in log.splitlines()), \
            f"{name} said nothing about the bad input"
    # Good input still works: a valid frame through the camera.
    rt.take_all(rgbd_out)
    rgb = np.zeros((H, W, 3), np.uint8)
    dep = np.full((H, W), 400, np.uint16)
    for _ in range(5):
        h = now_hdr()
        w["info"].write(rt.CameraInfo(header=h, height=H, width=W, distortion_model="plumb_bob", d=[0.0] * 5, k=K,
                                      r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                                      p=[615.0, 0, 319.5, 0, 0, 615.0, 239.5, 0, 0, 0, 1.0, 0]))
        w["depth"].write(rt.Image(header=h, height=H, width=W, encoding="16UC1", step=W * 2, data=dep.tobytes()))
        w["color"].write(rt.Image(header=h, height=H, width=W, encoding="rgb8", step=W * 3, data=rgb.tobytes()))
        time.sleep(0.2)
    wait_until(lambda: rt.take_all(rgbd_out), timeout=10, what="a good frame through the camera after the flood")
    print(f"bad messages per topic: {tried}; floods: 2000 each of joint states, wrench, clock at "
          f"{2000 / flood_s:.0f} Hz; goal result: {results[0]}")
