"""The bridge's ROS 2 side through ``rclpy``, for machines with a ROS 2 installation: the
same topics, QoS and service as ``transport.Transport`` (same method names), with the
standard message classes. ``__main__`` uses it when ``import rclpy`` works and
``--transport auto`` (the default) or ``rclpy`` is chosen.

Not exercised in CI (CI has no ROS 2 installation); the Cyclone DDS transport is.
"""

import json

from .transport import Topics


class RclpyTransport:
    def __init__(self, domain_id: int, topics: Topics | None = None, clock: bool = False):
        import rclpy
        from builtin_interfaces.msg import Time  # noqa: F401 - checks the message packages exist
        from geometry_msgs.msg import WrenchStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import CameraInfo, Image, JointState
        from std_msgs.msg import String
        from std_srvs.srv import SetBool
        from trajectory_msgs.msg import JointTrajectory

        self.t = topics or Topics()
        self._m = {"Image": Image, "CameraInfo": CameraInfo, "JointState": JointState,
                   "WrenchStamped": WrenchStamped, "Clock": Clock, "String": String}
        rclpy.init(domain_id=domain_id)
        self.rclpy = rclpy
        self.node = rclpy.create_node("mujoco_bridge")
        reliable = QoSProfile(depth=2)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        n = self.node
        self.w_color = n.create_publisher(Image, self.t.color, reliable)
        self.w_depth = n.create_publisher(Image, self.t.depth, reliable)
        self.w_info = n.create_publisher(CameraInfo, self.t.camera_info, reliable)
        self.w_joints = n.create_publisher(JointState, self.t.joint_states, 10)
        self.w_wrench = n.create_publisher(WrenchStamped, self.t.wrench, qos_profile_sensor_data)
        self.w_clock = n.create_publisher(Clock, self.t.clock, 1) if clock else None
        self.w_truth = n.create_publisher(String, self.t.ground_truth, latched)
        self.w_attempts = n.create_publisher(String, self.t.attempts, QoSProfile(
            depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._traj, self._tare, self._faults = [], [], []
        n.create_subscription(JointTrajectory, self.t.trajectory, self._traj.append, 10)
        n.create_subscription(String, self.t.faults, lambda m: self._faults.append(m.data), 10)
        n.create_service(SetBool, self.t.tare_service, self._on_tare)
        self._tare_handler = None

    def _stamp(self, t_ns):
        from builtin_interfaces.msg import Time

        return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))

    def _spin(self):
        self.rclpy.spin_once(self.node, timeout_sec=0.0)

    def publish_camera(self, t_ns, rgb, depth_mm, intr, frame_id="camera_color_optical_frame"):
        m = self._m
        h, w = depth_mm.shape
        info = m["CameraInfo"]()
        info.header.stamp, info.header.frame_id = self._stamp(t_ns), frame_id
        info.height, info.width, info.distortion_model = h, w, "plumb_bob"
        info.d = [0.0] * 5
        info.k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        info.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        self.w_info.publish(info)
        for pub, enc, step, data in ((self.w_depth, "16UC1", w * 2, depth_mm.astype("<u2").tobytes()),
                                     (self.w_color, "rgb8", w * 3, rgb.tobytes())):
            img = m["Image"]()
            img.header = info.header
            img.height, img.width, img.encoding, img.is_bigendian, img.step = h, w, enc, 0, step
            img.data = data
            pub.publish(img)
        self._spin()

    def publish_joints(self, t_ns, names, q, qd):
        js = self._m["JointState"]()
        js.header.stamp = self._stamp(t_ns)
        js.name, js.position, js.velocity = list(names), [float(x) for x in q], [float(x) for x in qd]
        self.w_joints.publish(js)

    def publish_wrench(self, t_ns, w6, frame_id="forque_ft_sensor"):
        ws = self._m["WrenchStamped"]()
        ws.header.stamp, ws.header.frame_id = self._stamp(t_ns), frame_id
        f, t = ws.wrench.force, ws.wrench.torque
        f.x, f.y, f.z = map(float, w6[:3])
        t.x, t.y, t.z = map(float, w6[3:])
        self.w_wrench.publish(ws)

    def publish_clock(self, t_ns):
        if self.w_clock is not None:
            c = self._m["Clock"]()
            c.clock = self._stamp(t_ns)
            self.w_clock.publish(c)

    def publish_truth(self, doc):
        self.w_truth.publish(self._m["String"](data=json.dumps(doc)))

    def publish_attempt(self, doc):
        self.w_attempts.publish(self._m["String"](data=json.dumps(doc)))

    def faults(self):
        self._spin()
        out, self._faults[:] = list(self._faults), []
        return out

    def trajectories(self):
        self._spin()
        out, self._traj[:] = list(self._traj), []
        return out

    def tare_requests(self):
        # rclpy answers services in its callback: the request is queued for the main loop
        # and answered at once with the same result the Cyclone transport gives.
        out, self._tare[:] = list(self._tare), []
        return out

    def _on_tare(self, request, response):
        self._tare.append(request)
        response.success = True
        response.message = "F/T sensor tared" if request.data else "bias kept"
        return response

    # The FollowJointTrajectory server is offered on the Cyclone DDS transport only (with
    # ROS 2 installed, run ros2_controllers' own controller instead): no requests here.
    def fjt_goal_requests(self):
        return []

    def fjt_result_requests(self):
        return []

    def fjt_cancel_requests(self):
        return []

    def fjt_feedback(self, *a):
        pass

    def fjt_status(self, goals):
        pass

    def reply_tare(self, req, success, message):
        pass  # answered in _on_tare
