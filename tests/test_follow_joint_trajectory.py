"""ros2_control's ``control_msgs/action/FollowJointTrajectory``, both sides.

- The simulator's server keeps joint_trajectory_controller's semantics (on the MuJoCo arm,
  no DDS): an empty or bad goal is rejected and the arm holds, a goal runs to SUCCEEDED, a
  new goal replaces the running one (CANCELED, INVALID_GOAL), a cancel holds the arm, a
  one-point hold holds, path and goal tolerances abort.
- Over DDS, an rclcpp-style client in rmw_cyclonedds' request/reply layout (the ADA
  robot's RMW; tests/rmw_cyclone.py) drives the simulator's server: goal, feedback,
  result, cancel.
- The whole graph with ``trajectory_output: action``: arm_control's ros2-client action
  client (Cyclone layout) moves the simulated arm through an AcquireFood goal with nothing
  on the trajectory topic; when the controller aborts the goal (a blocked arm) or rejects
  every goal, the attempt ends MOTION_FAILED with the controller's words and the arm holds.
"""

import math
import os
import random
import time

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
pytest.importorskip("mujoco")

from conftest import NAMES, REPO_ROOT, start_sim_graph, wait_until  # noqa: E402
from mujoco_bridge import ros2_types as rt  # noqa: E402
from mujoco_bridge import trajectory_action as ta  # noqa: E402
from rmw_cyclone import FOLLOW_JOINT_TRAJECTORY_TYPES, AcquireFoodClient, ActionClient  # noqa: E402
from mujoco_bridge.sim import ARM_JOINTS  # noqa: E402
from test_sim import make_sim  # noqa: E402
from test_sim import table  # noqa: E402,F401  (the fixture)

ACTION = NAMES["follow_joint_trajectory"]
SCENE = REPO_ROOT / "config" / "scenes" / "ci_plate.yaml"
FJT_PARAMS = REPO_ROOT / "tests" / "data" / "arm_control_fjt_action.yaml"
BRIDGE_ENV = {"PYTHONPATH": str(REPO_ROOT / "nodes" / "mujoco_bridge"), "MUJOCO_GL": "osmesa"}


def dur(t):
    return rt.Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))


def goal(points, names=ARM_JOINTS, path_tol=None, goal_tol=None, time_tol=0.0):
    tr = rt.JointTrajectory(joint_names=list(names), points=[
        rt.JointTrajectoryPoint(positions=[float(v) for v in q], time_from_start=dur(t)) for t, q in points])
    tol = lambda d: [rt.JointTolerance(name=j, position=v) for j, v in (d or {}).items()]  # noqa: E731
    return rt.FollowJointTrajectoryGoal(trajectory=tr, path_tolerance=tol(path_tol), goal_tolerance=tol(goal_tol),
                                        goal_time_tolerance=dur(time_tol))


def run(sim, server, seconds):
    for _ in range(int(round(seconds / sim.model.opt.timestep))):
        sim.step(1)
        server.step()


def ident(k):
    return bytes([k]) * 16


# --- the server's semantics on the simulated arm (no DDS) ---------------------------------


def test_bad_goals_are_rejected_and_the_arm_holds(table):  # noqa: F811
    sim = make_sim(table)
    server = ta.TrajectoryActionServer(sim, ARM_JOINTS)
    q0 = sim.q().copy()
    for g, words in [
        (goal([]), "empty trajectory rejected"),
        (goal([(1.0, q0)], names=["a", "b", "c", "d", "e", "f"]), "do not match"),
        (goal([(1.0, q0), (0.5, q0)]), "not after the previous"),
        (goal([(1.0, [math.nan] * 6)]), "NaN"),
    ]:
        ok, why = server.on_goal(ident(1), g, None)
        assert not ok and words in why, why
    run(sim, server, 1.0)
    assert np.abs(sim.q() - q0).max() < 2e-3, "the arm moved on a rejected goal"
    assert server.goals == [] and server.active is None


def test_a_goal_runs_to_success_and_a_new_goal_replaces_the_running_one(table):  # noqa: F811
    sim = make_sim(table)
    server = ta.TrajectoryActionServer(sim, ARM_JOINTS)
    q0 = sim.q().copy()
    far = q0 + np.array([0, 0, 0, 0, 0, 0.6])
    ok, _ = server.on_goal(ident(1), goal([(3.0, far)]), None)
    assert ok
    run(sim, server, 0.5)
    near = sim.q() + np.array([0, 0, 0, 0, 0, 0.05])
    ok, _ = server.on_goal(ident(2), goal([(0.5, near)], goal_tol={j: 0.02 for j in ARM_JOINTS}), None)
    assert ok
    first = server.find(ident(1))
    assert (first.status, first.error_code, first.error_string) == (ta.CANCELED, ta.INVALID_GOAL, ta.PREEMPTED)
    run(sim, server, 1.0)
    second = server.find(ident(2))
    assert (second.status, second.error_code) == (ta.SUCCEEDED, ta.SUCCESSFUL)
    assert np.abs(sim.q() - near).max() < 0.02, "the second goal was not followed"


def test_cancel_holds_where_the_arm_is(table):  # noqa: F811
    sim = make_sim(table)
    server = ta.TrajectoryActionServer(sim, ARM_JOINTS)
    q0 = sim.q().copy()
    server.on_goal(ident(1), goal([(3.0, q0 + np.array([0, 0, 0, 0, 0, 0.9]))]), None)
    run(sim, server, 0.8)
    assert sim.qd()[5] > 0.1, "the arm was not moving"
    code, goals = server.on_cancel(ident(1))
    assert code == ta.ERROR_NONE and [g.goal_id for g in goals] == [ident(1)]
    q_cancel = sim.q().copy()
    run(sim, server, 1.0)
    assert np.abs(sim.q() - q_cancel).max() < 0.05, "the arm did not hold after the cancel"
    assert abs(sim.qd()[5]) < 0.01
    g = server.find(ident(1))
    assert (g.status, g.error_code) == (ta.CANCELED, ta.SUCCESSFUL)
    assert server.on_cancel(ident(1))[0] == ta.ERROR_GOAL_TERMINATED
    assert server.on_cancel(ident(9))[0] == ta.ERROR_UNKNOWN_GOAL_ID


def test_a_one_point_hold_holds_and_succeeds(table):  # noqa: F811
    sim = make_sim(table)
    server = ta.TrajectoryActionServer(sim, ARM_JOINTS)
    q0 = sim.q().copy()
    ok, _ = server.on_goal(ident(1), goal([(0.05, q0)]), None)
    assert ok
    run(sim, server, 1.0)
    assert np.abs(sim.q() - q0).max() < 2e-3
    assert server.find(ident(1)).status == ta.SUCCEEDED


def test_tolerances_abort_the_goal(table):  # noqa: F811
    sim = make_sim(table)
    server = ta.TrajectoryActionServer(sim, ARM_JOINTS)
    q0 = sim.q().copy()
    # Faster than the servo can follow: the path tolerance trips and the arm holds.
    fast = q0 + np.array([0, 0, 0, 0, 0, 1.5])
    server.on_goal(ident(1), goal([(0.3, fast)], path_tol={ARM_JOINTS[5]: 0.05}), None)
    run(sim, server, 0.5)
    g = server.find(ident(1))
    assert (g.status, g.error_code) == (ta.ABORTED, ta.PATH_TOLERANCE_VIOLATED), g
    assert ARM_JOINTS[5] in g.error_string
    run(sim, server, 1.0)
    assert abs(sim.qd()[5]) < 0.01, "the arm did not hold after the abort"
    # The goal cannot be reached in time within a tight tolerance: GOAL_TOLERANCE_VIOLATED.
    q1 = sim.q().copy()
    server.on_goal(ident(2), goal([(0.1, q1 + np.array([0, 0, 0, 0, 0, 1.0]))],
                                  goal_tol={ARM_JOINTS[5]: 0.01}, time_tol=0.1), None)
    run(sim, server, 0.5)
    g = server.find(ident(2))
    assert (g.status, g.error_code) == (ta.ABORTED, ta.GOAL_TOLERANCE_VIOLATED), g


# --- over DDS: an rmw_cyclonedds-layout client against the simulator's server ----------------


def fjt_client(participant):
    return ActionClient(participant, ACTION, FOLLOW_JOINT_TRAJECTORY_TYPES)


def test_the_simulator_serves_rmw_cyclonedds_clients(participant, launch):
    bridge = launch([os.sys.executable, "-m", "mujoco_bridge", "--seed", "1", "--camera-rate", "0"],
                    env=BRIDGE_ENV, tag="bridge")
    js = rt.reader(participant, "sensor_msgs/msg/JointState", NAMES["joint_states"], rt.qos(depth=50))
    client = fjt_client(participant)
    client.wait_for_server(60)
    got = []
    wait_until(lambda: got.extend(rt.take_all(js)) or got, timeout=60, what=NAMES["joint_states"])
    q0 = np.array(got[-1].position)

    # Empty: rejected.
    gid = rt.UUID(uuid=list(random.randbytes(16)))
    r = client.send_goal.call(goal_id=gid, goal=goal([]))
    assert not r.accepted, r

    # A real goal: accepted, feedback, SUCCEEDED, the arm where it was sent.
    target = q0 + np.array([0, 0, 0, 0, 0, 0.3])
    gid = rt.UUID(uuid=list(random.randbytes(16)))
    r = client.send_goal.call(goal_id=gid, goal=goal([(1.0, target)]))
    assert r.accepted, r
    res = client.get_result.call(goal_id=gid, timeout=30)
    assert (res.status, res.result.error_code) == (ta.SUCCEEDED, 0), res
    fbs = client.feedback_of(gid)
    assert len(fbs) >= 5, f"{len(fbs)} feedback messages"
    assert list(fbs[-1].joint_names) == ARM_JOINTS
    # The servo lags the trajectory by a few tens of ms: the arm settles on the target.
    wait_until(lambda: got.extend(rt.take_all(js)) or np.abs(np.array(got[-1].position) - target).max() < 0.01,
               timeout=5, what="the arm on the goal's target")

    # A long goal, cancelled: CANCELED, the arm stops short of the target.
    gid = rt.UUID(uuid=list(random.randbytes(16)))
    r = client.send_goal.call(goal_id=gid, goal=goal([(4.0, target - np.array([0, 0, 0, 0, 0, 0.8]))]))
    assert r.accepted
    time.sleep(1.0)
    c = client.cancel_goal.call(goal_info=rt.GoalInfo(goal_id=gid, stamp=rt.Time()))
    assert c.return_code == ta.ERROR_NONE and [bytes(g.goal_id.uuid) for g in c.goals_canceling] == [bytes(gid.uuid)]
    res = client.get_result.call(goal_id=gid, timeout=10)
    assert res.status == ta.CANCELED, res
    time.sleep(1.0)
    got.clear()
    wait_until(lambda: got.extend(rt.take_all(js)) or len(got) > 5, timeout=5, what=NAMES["joint_states"])
    assert max(abs(v) for v in got[-1].velocity) < 0.02, "the arm still moves after the cancel"
    assert got[-1].position[5] > target[5] - 0.7, "the cancel did not stop the arm short of the target"
    statuses = rt.take_all(client.status)
    assert statuses and {s.status for s in statuses[-1].status_list} >= {ta.SUCCEEDED, ta.CANCELED}
    assert bridge.running(), bridge.describe()


# --- the graph with arm_control on the action ----------------------------------------------


def acquire(client, timeout=240):
    gid = client.new_goal_id()
    sent = client.send_goal.call(goal_id=gid, goal=rt.AcquireFoodGoal(item_id=""))
    assert sent.accepted, sent
    return gid, client.get_result.call(goal_id=gid, timeout=timeout)


def test_arm_control_drives_the_controller_through_the_action(participant, launch, bin_path):
    bin_path("feeding-arm-control")
    topic = rt.reader(participant, "trajectory_msgs/msg/JointTrajectory", NAMES["joint_trajectory"],
                      rt.qos(depth=100))
    fjt = fjt_client(participant)  # reads the server's status and feedback only
    graph = start_sim_graph(launch, SCENE, "--outcome-seed 3", ros_args=("--params-file", FJT_PARAMS))
    assert "commands: action /jaco_arm_controller/follow_joint_trajectory" in graph.stderr()
    client = AcquireFoodClient(participant)
    client.wait_for_server()
    scored = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"],
                       rt.qos(reliable=False, depth=2))
    wait_until(lambda: any(m.items for m in rt.take_all(scored)), timeout=90, what="scored items")

    # A whole attempt on the action: the arm moves, the attempt ends as the topic one does.
    gid, result = acquire(client)
    phases = {f.phase for f in client.feedback_of(gid)}
    print(f"attempt on the action: status {result.status}, AcquireFood {result.result.status}, phases {phases}")
    assert result.result.status in (0, 6), result  # SUCCESS or NO_FOOD: the arm did the attempt
    assert {"moving_above", "approaching", "skewering", "lifting"} <= phases, phases
    statuses = rt.take_all(fjt.status)
    seen = {s.status for a in statuses for s in a.status_list}
    assert ta.SUCCEEDED in seen, f"no FollowJointTrajectory goal succeeded: {seen}"
    assert rt.take_all(topic) == [], "arm_control published on the topic with trajectory_output: action"

    # The controller aborts the goal mid-approach (as for a blocked arm): MOTION_FAILED,
    # the controller's words in the log, the arm holds.
    faults = rt.writer(participant, "std_msgs/msg/String", "/sim/faults", rt.qos(depth=10))
    time.sleep(0.5)
    gid = client.new_goal_id()
    assert client.send_goal.call(goal_id=gid, goal=rt.AcquireFoodGoal(item_id="")).accepted
    seen_phases = []
    wait_until(lambda: seen_phases.extend(f.phase for f in client.feedback_of(gid)) or "approaching" in seen_phases,
               timeout=120, what="the approach")
    faults.write(rt.String(data='{"fjt": "abort"}'))
    result = client.get_result.call(goal_id=gid, timeout=60)
    assert result.result.status == 2, result  # MOTION_FAILED
    wait_until(lambda: "PATH_TOLERANCE_VIOLATED" in graph.stderr(), timeout=10, what="the controller's error logged")

    # The controller rejects every goal (its hold too): MOTION_FAILED, and arm_control
    # cancels every goal so that the controller holds.
    faults.write(rt.String(data='{"fjt": "reject"}'))
    time.sleep(0.5)
    gid, result = acquire(client, timeout=60)
    assert result.result.status in (1, 2), result  # MOTION_FAILED (or a plan refused before any command)
    if result.result.status == 2:
        wait_until(lambda: "the trajectory was rejected" in graph.stderr(), timeout=10, what="the rejection logged")
    faults.write(rt.String(data='{"fjt": "normal"}'))
    print("\n".join(line for line in graph.stderr().splitlines()
                    if "follow_joint_trajectory" in line or "attempt ended" in line))
    assert graph.running(), graph.describe()
