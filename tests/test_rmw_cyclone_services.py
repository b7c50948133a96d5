"""The graph's services and its AcquireFood action answer rclcpp/rclpy clients on
rmw_cyclonedds (the ADA robot's RMW, Humble and Jazzy: the same request/reply layout), and
ros2-client's own Enhanced clients (the layout rmw_fastrtps speaks) keep working beside them.

The rmw_cyclonedds side is tests/rmw_cyclone.py on the Cyclone DDS Python binding: a
16-byte header (client instance id, sequence number) in front of each request, echoed in
front of the reply, replies for other clients dropped.
"""

import json
import os
import subprocess
import threading
import time

from conftest import NAMES, REPO_ROOT, ros_time_now, scored_item, start_sim_graph, wait_until
from mujoco_bridge import ros2_types as rt
from rmw_cyclone import AcquireFoodClient, ServiceClient, with_user_data

Q = [0.0, 2.9, 1.3, 4.2, 1.4, 1.4]
SCENE = REPO_ROOT / "config" / "scenes" / "ci_plate.yaml"
# action_msgs/msg/GoalStatus
SUCCEEDED, CANCELED, ABORTED = 4, 5, 6


def test_select_target_answers_rmw_cyclonedds_and_enhanced_clients(participant, launch, bin_path, domain_id):
    node = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file",
                   REPO_ROOT / "config/action_selector.yaml"], tag="selector")
    joints = rt.writer(participant, "sensor_msgs/msg/JointState", NAMES["joint_states"], rt.qos(reliable=False, depth=5))
    scored = rt.writer(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"], rt.qos(depth=5))
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            joints.write(rt.JointState(header=rt.Header(stamp=ros_time_now(), frame_id=""),
                                       name=[f"j2n6s200_joint_{k}" for k in range(1, 7)], position=Q,
                                       velocity=[0.0] * 6, effort=[0.0] * 6))
            scored.write(rt.FoodItemArray(
                header=rt.Header(stamp=ros_time_now(-0.03), frame_id="camera_color_optical_frame"),
                items=[scored_item("a", "carrot", [0.2, 0.3, 0.9, 0.1, 0.1, 0.1], 0.01),
                       scored_item("b", "banana", [0.5, 0.6, 0.4, 0.3, 0.95, 0.2], -0.03)]))
            time.sleep(0.05)

    th = threading.Thread(target=publish, name="perception_and_joints", daemon=True)
    th.start()
    try:
        wait_until(lambda: "policy greedy" in node.stderr() or not node.running(), timeout=20, what="selector start")
        # Two rclcpp-style clients at once: each gets its own reply, with its own header.
        c1 = ServiceClient(participant, NAMES["select_target"], rt.SelectTargetRequest, rt.SelectTargetResponse,
                           client_guid=0x0123456789ABCDEF)
        c2 = ServiceClient(participant, NAMES["select_target"], rt.SelectTargetRequest, rt.SelectTargetResponse,
                           client_guid=0xFEDCBA9876543210)
        c1.wait_for_service()
        c2.wait_for_service()
        time.sleep(0.5)  # fresh scored items at the selector
        s1 = c1.send(item_id="")
        s2 = c2.send(item_id="a")
        s1b = c1.send(item_id="zzz")
        r1, r2, r1b = c1.reply(s1), c2.reply(s2), c1.reply(s1b)
        assert (r1.client_guid, r1.sequence_number) == (0x0123456789ABCDEF, s1)
        assert r1.success and (r1.target.item_id, r1.target.action) == ("b", 4), r1
        assert abs(r1.target.expected_success - 0.95) < 1e-6 and r1.target.header.frame_id == "j2n6s200_link_base"
        assert (r2.client_guid, r2.sequence_number) == (0xFEDCBA9876543210, s2)
        assert r2.success and (r2.target.item_id, r2.target.action) == ("a", 2), r2
        assert not r1b.success and "zzz" in r1b.message, r1b
        assert r1b.status == 3, f"SelectTarget ITEM_NOT_FOUND, read by status: {r1b}"
        # Each saw the other's replies on the shared reply topic and dropped them.
        assert c1.foreign_replies >= 1 and c2.foreign_replies >= 1

        # ros2-client's Enhanced client (as rmw_fastrtps lays requests out), same server.
        r = subprocess.run([str(bin_path("feeding")), "select-target", "--timeout", "10"], capture_output=True,
                           text=True, timeout=30, cwd=REPO_ROOT, env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
        assert r.returncode == 0 and lines, (r.stdout, r.stderr[-2000:])
        resp = json.loads(lines[-1])
        assert (resp["item_id"], resp["action"]) == ("b", 4), resp
        assert node.running(), node.describe()
    finally:
        stop.set()
        th.join(2)


def answered_before_the_reader_opens(node, client: ServiceClient, item_id: str) -> int:
    """Sends a request for ``item_id`` from ``client``, which has no reply reader yet;
    waits until the selector has answered it (no scored items: a refusal); then opens
    the reader and checks that the reply arrives. Returns the request's sequence number."""
    seq = client.send(item_id=item_id)
    wait_until(lambda: f'"{item_id}"' in node.stderr(), timeout=20, what="the selector answering")
    client.open_reader()
    r = client.reply(seq, timeout=15)
    assert (r.client_guid, r.sequence_number) == (client.client_guid, seq)
    assert not r.success and "no scored items" in r.message, r
    assert r.status == 2, f"SelectTarget PERCEPTION_STALE, read by status: {r}"
    return seq


def test_a_reply_waits_for_the_reader_of_the_client_that_asked(launch, bin_path, domain_id):
    """Two rmw_cyclonedds clients in one participant, which the server discovers in the
    worst order: the other client's reply reader first, then this client's request, and
    this client's reply reader last. The reply must wait for the reader with this
    client's ``clientid``: the other client's reader must not make the participant look
    ready, or the reply goes out before this client can receive it and never arrives
    (the reply topic is volatile). This is how a CI run lost a reply when two clients
    shared a participant."""
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader

    node = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file",
                   REPO_ROOT / "config/action_selector.yaml"], tag="selector")
    wait_until(lambda: "policy greedy" in node.stderr() or not node.running(), timeout=20, what="selector start")
    dp = DomainParticipant(domain_id)
    asking = ServiceClient(dp, NAMES["select_target"], rt.SelectTargetRequest, rt.SelectTargetResponse,
                           client_guid=0x3333, with_reader=False)
    # The other client's reply reader alone: its request writer comes later, if ever.
    other = DataReader(dp, asking.reply_topic, qos=with_user_data(rt.qos(depth=10), b"clientid=another.client;"))
    asking.wait_for_service()
    wait_until(lambda: other.get_matched_publications(), timeout=20, what="the other reader matching the server")
    time.sleep(1.0)  # the server's side of that match
    answered_before_the_reader_opens(node, asking, "asked_first")
    # The reply waited for this client's reader, not for the 2 s limit.
    assert "writing it anyway" not in node.stderr(), node.stderr()[-2000:]
    # The other reader sees the reply too (one reply topic), and drops it as foreign.
    wait_until(lambda: [r for r in rt.take_all(other) if r.client_guid == 0x3333], timeout=10,
               what="the reply on the shared reply topic")
    assert node.running(), node.describe()


def test_a_reply_waits_for_the_clients_reply_reader(launch, bin_path, domain_id):
    """A client whose reply reader the server matches only after its request (discovery
    announces a client's two endpoints separately) still gets its reply: the server holds
    the reply until the reader matches, as rmw_cyclonedds' servers wait for it. Without
    that, the volatile reply topic gives the late reader nothing. A client that never
    brings a reply reader gets its reply written after 2 s, with an error logged, and does not
    stop the server answering others."""
    from cyclonedds.domain import DomainParticipant

    node = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file",
                   REPO_ROOT / "config/action_selector.yaml"], tag="selector")
    wait_until(lambda: "policy greedy" in node.stderr() or not node.running(), timeout=20, what="selector start")
    late_dp, mute_dp = DomainParticipant(domain_id), DomainParticipant(domain_id)
    late = ServiceClient(late_dp, NAMES["select_target"], rt.SelectTargetRequest, rt.SelectTargetResponse,
                         client_guid=0x1111, with_reader=False)
    late.wait_for_service()
    s1 = answered_before_the_reader_opens(node, late, "late_reader")

    mute = ServiceClient(mute_dp, NAMES["select_target"], rt.SelectTargetRequest, rt.SelectTargetResponse,
                         client_guid=0x2222, with_reader=False)
    mute.wait_for_service()
    mute.send(item_id="never_read")
    wait_until(lambda: '"never_read"' in node.stderr(), timeout=20, what="the selector taking the mute request")
    # Others are answered while the mute client's reply is held.
    r2 = late.call(item_id="meanwhile", timeout=15)
    assert (r2.client_guid, r2.sequence_number) == (0x1111, s1 + 1) and not r2.success, r2
    wait_until(lambda: "has not matched in 2s; writing it anyway" in node.stderr(), timeout=20,
               what="the selector giving up on the mute client")
    r3 = late.call(item_id="after", timeout=15)
    assert r3.sequence_number == s1 + 2, r3
    assert node.running(), node.describe()


def test_acquire_food_goal_feedback_result_and_cancel_from_rmw_cyclonedds(participant, launch, bin_path):
    bin_path("feeding-arm-control")
    graph = start_sim_graph(launch, SCENE, "--outcome-seed 3")
    client = AcquireFoodClient(participant)
    client.wait_for_server()
    # As a robot's UI would: wait until perception has scored the plate.
    scored = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"],
                       rt.qos(reliable=False, depth=2))
    wait_until(lambda: any(m.items for m in rt.take_all(scored)), timeout=90, what="scored items")

    # A goal the robot chooses the item for: accepted, feedback with phases, a result.
    goal = client.new_goal_id()
    sent = client.send_goal.call(goal_id=goal, goal=rt.AcquireFoodGoal(item_id=""))
    assert sent.accepted, sent
    res_seq = client.get_result.send(goal_id=goal)
    result = client.get_result.reply(res_seq, timeout=240)
    phases = [f.phase for f in client.feedback_of(goal)]
    print(f"goal 1: status {result.status}, result {result.result}, phases {sorted(set(phases))}")
    assert result.status in (SUCCEEDED, ABORTED), result
    assert result.result.target.item_id, result
    assert {"moving_above", "approaching", "skewering"} <= set(phases), sorted(set(phases))
    if result.status == SUCCEEDED:
        assert result.result.status == 0, result

    # A second goal, cancelled once the arm is moving: the cancel is accepted for that
    # goal and the result says CANCELED.
    goal2 = client.new_goal_id()
    sent2 = client.send_goal.call(goal_id=goal2, goal=rt.AcquireFoodGoal(item_id=""))
    assert sent2.accepted, sent2
    seen = []
    wait_until(lambda: seen.extend(f.phase for f in client.feedback_of(goal2)) or
               any(p in ("moving_above", "approaching") for p in seen), timeout=120, what="the arm to move")
    cancel = client.cancel_goal.call(goal_info=rt.GoalInfo(goal_id=goal2, stamp=rt.Time(sec=0, nanosec=0)))
    assert cancel.return_code == 0, cancel  # ERROR_NONE
    assert [bytes(g.goal_id.uuid) for g in cancel.goals_canceling] == [bytes(goal2.uuid)], cancel
    result2 = client.get_result.call(goal_id=goal2, timeout=120)
    print(f"goal 2: status {result2.status}, result {result2.result}")
    assert result2.status == CANCELED and result2.result.status == 3, result2  # AcquireFood CANCELED

    # A result request for a goal the server never had: answered at once with
    # STATUS_UNKNOWN (as rclcpp's servers answer), not kept waiting for ever.
    unknown = client.get_result.call(goal_id=client.new_goal_id(), timeout=10)
    assert unknown.status == 0, unknown  # action_msgs/GoalStatus STATUS_UNKNOWN

    # A goal for an item that does not exist: accepted, then aborted with a reason-bearing status.
    goal3 = client.new_goal_id()
    sent3 = client.send_goal.call(goal_id=goal3, goal=rt.AcquireFoodGoal(item_id="no_such_item"))
    if sent3.accepted:
        result3 = client.get_result.call(goal_id=goal3, timeout=60)
        assert result3.status == ABORTED and result3.result.status != 0, result3
    assert graph.running(), graph.describe()
