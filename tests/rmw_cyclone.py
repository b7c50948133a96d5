"""A service and action client that speaks rmw_cyclonedds' request/reply layout, as an
rclcpp or rclpy node on ``RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`` (Humble and Jazzy alike)
does, written on the Cyclone DDS Python binding.

rmw_cyclonedds puts a 16-byte header in front of every request: the client's 64-bit
instance id and a sequence number. The server must echo both in front of its reply, and
the client drops every reply that does not carry its own id and an outstanding sequence
number. Both endpoints of a client announce ``clientid=ID;`` in their USER_DATA
(rmw_cyclonedds' ``rmw_init_cs``), which tells a server which reply reader belongs to
which client. The request and reply structs of ``mujoco_bridge.ros2_types`` carry the
header as their first two fields (``client_guid``, ``sequence_number``), which gives
exactly those bytes on the wire.
"""

import itertools
import random
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from mujoco_bridge import ros2_types as rt


_client_counter = itertools.count(1)


def cyclone_client_id(participant) -> bytes:
    """A ``clientid`` in rmw_cyclonedds' form (``csid_to_string``): the participant's
    GUID prefix and a per-process counter, in hex octets separated by dots."""
    octets = participant.guid.bytes[:12] + next(_client_counter).to_bytes(4, "big")
    return ".".join(f"{b:x}" for b in octets).encode()


def with_user_data(qos, user_data: bytes):
    """``qos`` with a USER_DATA policy of ``user_data`` added."""
    return Qos(*qos, Policy.Userdata(data=user_data))


class ServiceClient:
    """One rmw_cyclonedds-style client of ``service`` (``rq/<service>Request``,
    ``rr/<service>Reply``)."""

    def __init__(self, participant, service: str, request_cls, reply_cls, client_guid: int | None = None,
                 with_reader: bool = True):
        rq, rr = rt.service_topics(service)
        self.service = service
        self.participant = participant
        self.user_data = b"clientid=" + cyclone_client_id(participant) + b";"
        self.reply_topic = Topic(participant, rr, reply_cls)
        self.writer = DataWriter(participant, Topic(participant, rq, request_cls),
                                 qos=with_user_data(rt.qos(depth=10), self.user_data))
        # ``with_reader=False``: the reply reader comes only with ``open_reader()``, as when a
        # server matches a client's request writer before its reply reader.
        self.reader = None
        if with_reader:
            self.open_reader()
        self.request_cls = request_cls
        self.client_guid = client_guid if client_guid is not None else random.getrandbits(64)
        self.sequence_number = 0
        self.foreign_replies = 0
        self._replies = {}  # sequence number -> reply, taken but not yet asked for

    def open_reader(self) -> None:
        self.reader = DataReader(self.participant, self.reply_topic,
                                 qos=with_user_data(rt.qos(depth=10), self.user_data))

    def wait_for_service(self, timeout: float = 20.0) -> None:
        """As rclcpp's ``wait_for_service``: both the request reader and the reply writer
        of a server are matched (only the request reader while there is no reply reader)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.writer.get_matched_subscriptions() and (
                    self.reader is None or self.reader.get_matched_publications()):
                return
            time.sleep(0.05)
        raise TimeoutError(f"service {self.service} did not appear within {timeout} s")

    def send(self, **fields) -> int:
        """Writes one request; returns its sequence number."""
        self.sequence_number += 1
        self.writer.write(self.request_cls(client_guid=self.client_guid, sequence_number=self.sequence_number,
                                           **fields))
        return self.sequence_number

    def reply(self, sequence_number: int, timeout: float = 20.0):
        """The reply to request ``sequence_number``; replies for other clients are counted
        and dropped, as rmw_cyclonedds drops them."""
        if self.reader is None:
            raise RuntimeError(f"client of {self.service} has no reply reader (open_reader)")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for r in rt.take_all(self.reader):
                if r.client_guid == self.client_guid and 0 < r.sequence_number <= self.sequence_number:
                    self._replies[r.sequence_number] = r
                else:
                    self.foreign_replies += 1
            if sequence_number in self._replies:
                return self._replies.pop(sequence_number)
            time.sleep(0.02)
        raise TimeoutError(f"no reply from {self.service} to request {sequence_number} within {timeout} s")

    def call(self, timeout: float = 20.0, **fields):
        return self.reply(self.send(**fields), timeout)


class ActionClient:
    """An rclcpp-style action client on ``name``: its three services in rmw_cyclonedds'
    layout (``types``: send-goal request and reply, get-result request and reply, the
    feedback message) and its feedback and status topics."""

    def __init__(self, participant, name: str, types):
        send_req, send_resp, result_req, result_resp, feedback_msg = types
        base = name.rstrip("/") + "/_action/"
        self.send_goal = ServiceClient(participant, base + "send_goal", send_req, send_resp)
        self.get_result = ServiceClient(participant, base + "get_result", result_req, result_resp)
        self.cancel_goal = ServiceClient(participant, base + "cancel_goal", rt.CancelGoalRequest,
                                         rt.CancelGoalResponse)
        self.feedback = DataReader(participant, Topic(participant, rt.dds_topic(base + "feedback"), feedback_msg),
                                   qos=rt.qos(depth=10000))
        self.status = DataReader(participant, Topic(participant, rt.dds_topic(base + "status"), rt.GoalStatusArray),
                                 qos=rt.qos(depth=10, transient_local=True))

    def wait_for_server(self, timeout: float = 30.0) -> None:
        for c in (self.send_goal, self.get_result, self.cancel_goal):
            c.wait_for_service(timeout)

    @staticmethod
    def new_goal_id() -> rt.UUID:
        return rt.UUID(uuid=list(random.randbytes(16)))

    def feedback_of(self, goal_id: rt.UUID) -> list:
        return [m.feedback for m in rt.take_all(self.feedback) if bytes(m.goal_id.uuid) == bytes(goal_id.uuid)]


ACQUIRE_FOOD_TYPES = (rt.AcquireFoodSendGoalRequest, rt.AcquireFoodSendGoalResponse, rt.AcquireFoodGetResultRequest,
                      rt.AcquireFoodGetResultResponse, rt.AcquireFoodFeedbackMessage)
FOLLOW_JOINT_TRAJECTORY_TYPES = (rt.FjtSendGoalRequest, rt.FjtSendGoalResponse, rt.FjtGetResultRequest,
                                 rt.FjtGetResultResponse, rt.FjtFeedbackMessage)


class AcquireFoodClient(ActionClient):
    """An rclcpp-style action client of ``feeding_msgs/action/AcquireFood`` on ``name``."""

    def __init__(self, participant, name: str = "/feeding/acquire_food"):
        super().__init__(participant, name, ACQUIRE_FOOD_TYPES)
