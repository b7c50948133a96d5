"""The action selector over real DDS: scored items and joint states come from a Cyclone DDS
peer (as feeding-spanet and the arm driver would publish them), `feeding select-target`
calls `/feeding/select_target` (feeding_msgs/srv/SelectTarget, ros2-client on both ends),
and the target published on `/feeding/acquisition/target` is read back by Cyclone: the
argmax (item, action), a requested item's best action, and refusals with a reason for an
unknown item and for stale rates."""

import json
import os
import subprocess
import threading
import time

from conftest import NAMES, REPO_ROOT, ros_time_now, scored_item, wait_matched, wait_until
from mujoco_bridge import ros2_types as rt

Q = [0.0, 2.9, 1.3, 4.2, 1.4, 1.4]


def test_select_target_over_dds(participant, launch, bin_path, domain_id):
    node = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file",
                   REPO_ROOT / "config/action_selector.yaml"], tag="selector")
    joints = rt.writer(participant, "sensor_msgs/msg/JointState", NAMES["joint_states"], rt.qos(reliable=False, depth=5))
    scored = rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"], rt.qos(depth=5))
    targets = rt.reader(participant, "feeding_msgs/msg/AcquisitionTarget", NAMES["target"],
                        rt.qos(depth=10))
    stop = threading.Event()
    # Perception refreshes the scored items at the camera rate; `age` makes them stale.
    state = {"age": 0.0}

    def publish():
        k = 0
        while not stop.is_set():
            joints.write(rt.JointState(header=rt.Header(stamp=ros_time_now(), frame_id=""),
                                       name=[f"j2n6s200_joint_{k}" for k in range(1, 7)], position=Q,
                                       velocity=[0.0] * 6, effort=[0.0] * 6))
            if k % 3 == 0:
                scored.write(rt.FoodItemArray(
                    header=rt.Header(stamp=ros_time_now(-state["age"] - 0.03), frame_id="camera_color_optical_frame"),
                    items=[scored_item("a", "carrot", [0.2, 0.3, 0.9, 0.1, 0.1, 0.1], 0.01),
                           scored_item("b", "banana", [0.5, 0.6, 0.4, 0.3, 0.95, 0.2], -0.03)]))
            k += 1
            time.sleep(0.02)

    th = threading.Thread(target=publish, name="perception_and_joints", daemon=True)
    th.start()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}

    def select(*args):
        r = subprocess.run([str(bin_path("feeding")), "select-target", *args, "--timeout", "10"],
                           capture_output=True, text=True, timeout=30, env=env, cwd=REPO_ROOT)
        assert "panicked" not in r.stderr, r.stderr
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
        return r.returncode, (json.loads(lines[-1]) if lines else None), r

    try:
        wait_until(lambda: "policy greedy" in node.stderr() or not node.running(), timeout=20, what="selector start")
        wait_matched(targets, scored)  # the target topic is volatile (CI once lost the first)
        code, resp, r = select()
        assert code == 0, (r, node.describe())
        assert (resp["item_id"], resp["action"]) == ("b", 4), resp
        assert resp["frame_id"] == "j2n6s200_link_base" and abs(resp["expected_success"] - 0.95) < 1e-6, resp
        got = []
        wait_until(lambda: got.extend(rt.take_all(targets)) or got, timeout=10, what="the published target")
        assert got[0].item_id == "b" and got[0].action == 4
        assert abs(got[0].food_pose.position.x - resp["position"][0]) < 1e-9

        code, resp, r = select("a")
        assert code == 0 and (resp["item_id"], resp["action"]) == ("a", 2), (resp, r)
        code, resp, r = select("zzz")
        assert code == 1 and not resp["success"] and "zzz" in resp["message"], (resp, r)
        # Rates 5 s old are never chosen.
        state["age"] = 5.0
        time.sleep(0.3)
        code, resp, r = select()
        assert code == 1 and not resp["success"], (resp, r)
        assert node.running(), node.describe()
    finally:
        stop.set()
        th.join(2)
