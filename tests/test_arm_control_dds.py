"""feeding-arm-control over real DDS: the AcquireFood action (`feeding acquire`, ros2-client's
action client) reaches the node, which asks the action selector, and without perception
the goal ends with PERCEPTION_FAILED, without a single trajectory command sent; the node
publishes /diagnostics. Read by a Cyclone DDS peer."""

import json
import os
import subprocess

from conftest import NAMES, REPO_ROOT, wait_until
from mujoco_bridge import ros2_types as rt

PERCEPTION_FAILED = 4


def test_goal_without_perception_fails_cleanly_and_never_moves(participant, launch, bin_path, domain_id):
    cfg = REPO_ROOT / "config"
    arm = launch([bin_path("feeding-arm-control"), "--ros-args", "--params-file", cfg / "arm_control.yaml"],
                 tag="arm_control")
    sel = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file", cfg / "action_selector.yaml"],
                 tag="selector")
    commands = rt.reader(participant, "trajectory_msgs/msg/JointTrajectory", NAMES["joint_trajectory"],
                         rt.qos(depth=10))
    diag = rt.reader(participant, "diagnostic_msgs/msg/DiagnosticArray", NAMES["diagnostics"], rt.qos(depth=5))
    wait_until(lambda: "action /feeding/acquire_food" in arm.stderr() or not arm.running(), timeout=20,
               what="arm control start")
    r = subprocess.run([str(bin_path("feeding")), "acquire", "--timeout", "30"], capture_output=True, text=True,
                       timeout=60, cwd=REPO_ROOT, env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
    assert "panicked" not in r.stderr, r.stderr
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    assert {"accepted": True} in lines, (r, arm.describe())
    result = [ln["result"] for ln in lines if "result" in ln]
    assert result and result[0]["status"] == PERCEPTION_FAILED, (r.stdout, arm.describe())
    assert "no scored items" in arm.stderr() or "no scored items" in sel.stderr()
    got = []
    wait_until(lambda: got.extend(rt.take_all(diag)) or got, timeout=10, what=NAMES["diagnostics"])
    assert got[0].status[0].name == "arm_control: safety"
    assert rt.take_all(commands) == [], "the arm was commanded without perception"
    assert arm.running() and sel.running()
