"""The bridge's ROS 2 side over the Eclipse Cyclone DDS Python binding, with ROS 2's
naming (``rt/`` topics, ``pkg::msg::dds_::Name_`` types, CDR) and the real drivers' topic
names: realsense2_camera's colour, aligned depth and camera_info; ``/joint_states``; the
forque on ``/wireless_ft/ftSensor3`` (best effort) with its tare service
``/wireless_ft/set_bias`` (std_srvs/SetBool, rmw_cyclonedds request/reply layout); the
ros2_control trajectory topic and the controller's ``follow_joint_trajectory`` action
(control_msgs/action/FollowJointTrajectory, rmw_cyclonedds layout: three services with the
request header, feedback and status topics); ``/clock``; ground truth under ``/sim/``.

Where ``rclpy`` can be imported, ``transport_rclpy.RclpyTransport`` offers the same
methods over a ROS 2 installation; CI has no ROS 2, so this module is the one tested.
"""

import json
import time
from dataclasses import dataclass

from . import ros2_types as rt


@dataclass
class Topics:
    color: str = "/camera/color/image_raw"
    depth: str = "/camera/aligned_depth_to_color/image_raw"
    camera_info: str = "/camera/color/camera_info"
    joint_states: str = "/joint_states"
    wrench: str = "/wireless_ft/ftSensor3"
    tare_service: str = "/wireless_ft/set_bias"
    trajectory: str = "/jaco_arm_controller/joint_trajectory"
    trajectory_action: str = "/jaco_arm_controller/follow_joint_trajectory"
    clock: str = "/clock"
    ground_truth: str = "/sim/ground_truth"
    attempts: str = "/sim/skewer_attempts"
    faults: str = "/sim/faults"


def stamp(t_ns: int) -> "rt.Time":
    return rt.Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


class Transport:
    def __init__(self, domain_id: int, topics: Topics | None = None, clock: bool = False):
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.t = topics or Topics()
        self.dp = DomainParticipant(domain_id)
        reliable = rt.qos(reliable=True, depth=2)
        self.w_color = rt.writer(self.dp, "sensor_msgs/msg/Image", self.t.color, reliable)
        self.w_depth = rt.writer(self.dp, "sensor_msgs/msg/Image", self.t.depth, reliable)
        self.w_info = rt.writer(self.dp, "sensor_msgs/msg/CameraInfo", self.t.camera_info, reliable)
        self.w_joints = rt.writer(self.dp, "sensor_msgs/msg/JointState", self.t.joint_states, rt.qos(depth=10))
        self.w_wrench = rt.writer(self.dp, "geometry_msgs/msg/WrenchStamped", self.t.wrench,
                                  rt.qos(reliable=False, depth=5))
        self.w_clock = rt.writer(self.dp, "rosgraph_msgs/msg/Clock", self.t.clock, rt.qos(depth=1)) if clock else None
        self.w_truth = rt.writer(self.dp, "std_msgs/msg/String", self.t.ground_truth,
                                 rt.qos(transient_local=True, depth=1))
        self.w_attempts = rt.writer(self.dp, "std_msgs/msg/String", self.t.attempts,
                                    rt.qos(transient_local=True, depth=1000))
        self.r_faults = rt.reader(self.dp, "std_msgs/msg/String", self.t.faults, rt.qos(depth=10))
        self.r_traj = rt.reader(self.dp, "trajectory_msgs/msg/JointTrajectory", self.t.trajectory, rt.qos(depth=10))
        rq, rr = rt.service_topics(self.t.tare_service)
        self.r_tare = DataReader(self.dp, Topic(self.dp, rq, rt.SetBoolRequest), qos=rt.qos(depth=10))
        self.w_tare = DataWriter(self.dp, Topic(self.dp, rr, rt.SetBoolResponse), qos=rt.qos(depth=10))
        # FollowJointTrajectory: <action>/_action/{send_goal,get_result,cancel_goal} services,
        # <action>/_action/{feedback,status} topics (status transient-local, as ROS 2's).
        act = self.t.trajectory_action.rstrip("/") + "/_action/"

        def service(name, req_type, resp_type):
            rq, rr = rt.service_topics(act + name)
            return (DataReader(self.dp, Topic(self.dp, rq, req_type), qos=rt.qos(depth=50)),
                    DataWriter(self.dp, Topic(self.dp, rr, resp_type), qos=rt.qos(depth=50)))

        self.r_fjt_goal, self.w_fjt_goal = service("send_goal", rt.FjtSendGoalRequest, rt.FjtSendGoalResponse)
        self.r_fjt_result, self.w_fjt_result = service("get_result", rt.FjtGetResultRequest,
                                                       rt.FjtGetResultResponse)
        self.r_fjt_cancel, self.w_fjt_cancel = service("cancel_goal", rt.CancelGoalRequest, rt.CancelGoalResponse)
        self.w_fjt_feedback = DataWriter(self.dp, Topic(self.dp, rt.dds_topic(act + "feedback"),
                                                        rt.FjtFeedbackMessage), qos=rt.qos(depth=10))
        self.w_fjt_status = DataWriter(self.dp, Topic(self.dp, rt.dds_topic(act + "status"), rt.GoalStatusArray),
                                       qos=rt.qos(transient_local=True, depth=1))

    def publish_camera(self, t_ns: int, rgb, depth_mm, intr, frame_id="camera_color_optical_frame"):
        h, w = depth_mm.shape
        header = rt.Header(stamp=stamp(t_ns), frame_id=frame_id)
        k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
        info = rt.CameraInfo(header=header, height=h, width=w, distortion_model="plumb_bob", d=[0.0] * 5,
                             k=k, r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                             p=[intr.fx, 0, intr.cx, 0, 0, intr.fy, intr.cy, 0, 0, 0, 1.0, 0])
        self.w_info.write(info)
        self.w_depth.write(rt.Image(header=header, height=h, width=w, encoding="16UC1", is_bigendian=0,
                                    step=w * 2, data=depth_mm.astype("<u2").tobytes()))
        self.w_color.write(rt.Image(header=header, height=h, width=w, encoding="rgb8", is_bigendian=0,
                                    step=w * 3, data=rgb.tobytes()))

    def publish_joints(self, t_ns: int, names, q, qd):
        t = stamp(t_ns)
        rt.write_cdr(self.w_joints, rt.cdr_joint_state(t.sec, t.nanosec, names, q, qd))

    def publish_wrench(self, t_ns: int, w6, frame_id="forque_ft_sensor"):
        t = stamp(t_ns)
        rt.write_cdr(self.w_wrench, rt.cdr_wrench_stamped(t.sec, t.nanosec, frame_id, w6))

    def publish_clock(self, t_ns: int):
        if self.w_clock is not None:
            t = stamp(t_ns)
            rt.write_cdr(self.w_clock, rt.cdr_clock(t.sec, t.nanosec))

    def publish_truth(self, doc: dict):
        self.w_truth.write(rt.String(data=json.dumps(doc)))

    def publish_attempt(self, doc: dict):
        self.w_attempts.write(rt.String(data=json.dumps(doc)))

    def faults(self) -> list:
        return [m.data for m in rt.take_all(self.r_faults)]

    def trajectories(self) -> list:
        return rt.take_all(self.r_traj)

    def tare_requests(self) -> list:
        return rt.take_all(self.r_tare)

    # --- FollowJointTrajectory (see trajectory_action.py) ---

    def fjt_goal_requests(self) -> list:
        return rt.take_all(self.r_fjt_goal)

    def fjt_result_requests(self) -> list:
        return rt.take_all(self.r_fjt_result)

    def fjt_cancel_requests(self) -> list:
        return rt.take_all(self.r_fjt_cancel)

    def fjt_reply_goal(self, req, accepted: bool, t_ns: int):
        self.w_fjt_goal.write(rt.FjtSendGoalResponse(client_guid=req.client_guid,
                                                     sequence_number=req.sequence_number,
                                                     accepted=accepted, stamp=stamp(t_ns)))

    def fjt_reply_result(self, req, status: int, code: int, text: str):
        self.w_fjt_result.write(rt.FjtGetResultResponse(
            client_guid=req.client_guid, sequence_number=req.sequence_number, status=status,
            result=rt.FollowJointTrajectoryResult(error_code=code, error_string=text)))

    def fjt_reply_cancel(self, req, code: int, goals: list):
        """``goals``: [(goal id bytes, accepted-at ns)]."""
        self.w_fjt_cancel.write(rt.CancelGoalResponse(
            client_guid=req.client_guid, sequence_number=req.sequence_number, return_code=code,
            goals_canceling=[rt.GoalInfo(goal_id=rt.UUID(uuid=list(g)), stamp=stamp(t)) for g, t in goals]))

    def fjt_feedback(self, goal_id: bytes, t_ns: int, names, desired, actual):
        pt = rt.JointTrajectoryPoint
        fb = rt.FollowJointTrajectoryFeedback(
            header=rt.Header(stamp=stamp(t_ns)), joint_names=list(names), desired=pt(positions=list(desired)),
            actual=pt(positions=list(actual)), error=pt(positions=[d - a for d, a in zip(desired, actual)]))
        self.w_fjt_feedback.write(rt.FjtFeedbackMessage(goal_id=rt.UUID(uuid=list(goal_id)), feedback=fb))

    def fjt_status(self, goals: list):
        """``goals``: [(goal id bytes, accepted-at ns, action_msgs/GoalStatus status)]."""
        self.w_fjt_status.write(rt.GoalStatusArray(status_list=[
            rt.GoalStatus(goal_info=rt.GoalInfo(goal_id=rt.UUID(uuid=list(g)), stamp=stamp(t)), status=s)
            for g, t, s in goals]))

    def reply_tare(self, req, success: bool, message: str):
        self.w_tare.write(rt.SetBoolResponse(client_guid=req.client_guid, sequence_number=req.sequence_number,
                                             success=success, message=message))


class RateLimitedLog:
    """One stderr line per key per period, with the count held back."""

    def __init__(self, period: float = 1.0):
        self.period = period
        self.last: dict[str, tuple[float, int]] = {}

    def __call__(self, key: str, text: str) -> None:
        import sys

        now = time.monotonic()
        t, held = self.last.get(key, (-1e9, 0))
        if now - t < self.period:
            self.last[key] = (t, held + 1)
            return
        more = f" ({held} more since the last report)" if held else ""
        print(f"[ERROR] [mujoco_bridge]: {text}{more}", file=sys.stderr, flush=True)
        self.last[key] = (now, 0)
