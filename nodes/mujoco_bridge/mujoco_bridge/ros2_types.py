"""ROS 2 message types as Cyclone DDS (Python) IDL structs, plus helpers for the interop tests.

Each class carries the DDS type name ROS 2 uses (``pkg::msg::dds_::Name_``), so a Python
reader or writer matches a ROS 2 node (or the project's Rust nodes) on ``rt/<topic>``.
``TYPES`` maps ``"pkg/msg/Name"`` to the class.

Byte arrays (``uint8[]``) are declared ``t.sequence[t.uint8]`` so the XTypes type object is
the one ROS 2 sends, but their (de)serializer is replaced by a bulk one (see
``_FastOctetSequence``): such fields accept ``bytes``, ``bytearray``, a list of ints or a
numpy uint8 array when writing, and always decode to ``bytes``. Cyclone's stock machine builds
a Python list of ints: for a 640x480x3 image that took ~50 ms to encode and ~9 ms to decode;
the bulk one takes ~1 ms either way, and the wire bytes are identical.

Helpers: ``from_plain`` / ``to_plain`` convert between these structs and JSON-like dicts
(field names as in the .msg files), ``sample_plain`` gives a deterministic sample of each type,
``assert_plain_equal`` compares two plain values (float32 fields with a relative tolerance),
``FEEDING_MSG_DEFS`` holds the .msg text of the project's own types; ``qos``, ``writer``,
``reader`` and ``take_all`` are thin Cyclone DDS helpers.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct
from cyclonedds.idl._machinery import PlainCdrV2SequenceOfPrimitiveMachine
from cyclonedds.idl._type_normalize import get_extended_type_hints


def _ros(pkg: str, name: str) -> str:
    return f"{pkg}::msg::dds_::{name}_"


# --- builtin_interfaces / std_msgs -------------------------------------------------------


@dataclass
class Time(IdlStruct, typename=_ros("builtin_interfaces", "Time")):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Duration(IdlStruct, typename=_ros("builtin_interfaces", "Duration")):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename=_ros("std_msgs", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Clock(IdlStruct, typename=_ros("rosgraph_msgs", "Clock")):
    clock: Time = field(default_factory=Time)


# --- sensor_msgs --------------------------------------------------------------------------


@dataclass
class Image(IdlStruct, typename=_ros("sensor_msgs", "Image")):
    header: Header = field(default_factory=Header)
    height: t.uint32 = 0
    width: t.uint32 = 0
    encoding: str = ""
    is_bigendian: t.uint8 = 0
    step: t.uint32 = 0
    data: t.sequence[t.uint8] = b""


@dataclass
class CompressedImage(IdlStruct, typename=_ros("sensor_msgs", "CompressedImage")):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: t.sequence[t.uint8] = b""


@dataclass
class RegionOfInterest(IdlStruct, typename=_ros("sensor_msgs", "RegionOfInterest")):
    x_offset: t.uint32 = 0
    y_offset: t.uint32 = 0
    height: t.uint32 = 0
    width: t.uint32 = 0
    do_rectify: bool = False


@dataclass
class CameraInfo(IdlStruct, typename=_ros("sensor_msgs", "CameraInfo")):
    header: Header = field(default_factory=Header)
    height: t.uint32 = 0
    width: t.uint32 = 0
    distortion_model: str = ""
    d: t.sequence[t.float64] = field(default_factory=list)
    k: t.array[t.float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: t.array[t.float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: t.array[t.float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: t.uint32 = 0
    binning_y: t.uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
class JointState(IdlStruct, typename=_ros("sensor_msgs", "JointState")):
    header: Header = field(default_factory=Header)
    name: t.sequence[str] = field(default_factory=list)
    position: t.sequence[t.float64] = field(default_factory=list)
    velocity: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)


# --- geometry_msgs ------------------------------------------------------------------------


@dataclass
class Point(IdlStruct, typename=_ros("geometry_msgs", "Point")):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=_ros("geometry_msgs", "Quaternion")):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename=_ros("geometry_msgs", "Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename=_ros("geometry_msgs", "PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Vector3(IdlStruct, typename=_ros("geometry_msgs", "Vector3")):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Wrench(IdlStruct, typename=_ros("geometry_msgs", "Wrench")):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
class WrenchStamped(IdlStruct, typename=_ros("geometry_msgs", "WrenchStamped")):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


# --- trajectory_msgs ----------------------------------------------------------------------


@dataclass
class JointTrajectoryPoint(IdlStruct, typename=_ros("trajectory_msgs", "JointTrajectoryPoint")):
    positions: t.sequence[t.float64] = field(default_factory=list)
    velocities: t.sequence[t.float64] = field(default_factory=list)
    accelerations: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class JointTrajectory(IdlStruct, typename=_ros("trajectory_msgs", "JointTrajectory")):
    header: Header = field(default_factory=Header)
    joint_names: t.sequence[str] = field(default_factory=list)
    points: t.sequence[JointTrajectoryPoint] = field(default_factory=list)


@dataclass
class Transform(IdlStruct, typename=_ros("geometry_msgs", "Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class Twist(IdlStruct, typename=_ros("geometry_msgs", "Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class MultiDOFJointTrajectoryPoint(IdlStruct, typename=_ros("trajectory_msgs", "MultiDOFJointTrajectoryPoint")):
    transforms: t.sequence[Transform] = field(default_factory=list)
    velocities: t.sequence[Twist] = field(default_factory=list)
    accelerations: t.sequence[Twist] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class MultiDOFJointTrajectory(IdlStruct, typename=_ros("trajectory_msgs", "MultiDOFJointTrajectory")):
    header: Header = field(default_factory=Header)
    joint_names: t.sequence[str] = field(default_factory=list)
    points: t.sequence[MultiDOFJointTrajectoryPoint] = field(default_factory=list)


# --- diagnostic_msgs ----------------------------------------------------------------------


@dataclass
class KeyValue(IdlStruct, typename=_ros("diagnostic_msgs", "KeyValue")):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename=_ros("diagnostic_msgs", "DiagnosticStatus")):
    level: t.byte = 0  # ROS `byte` is IDL `octet`; OK=0 WARN=1 ERROR=2 STALE=3
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: t.sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename=_ros("diagnostic_msgs", "DiagnosticArray")):
    header: Header = field(default_factory=Header)
    status: t.sequence[DiagnosticStatus] = field(default_factory=list)


# --- feeding_msgs (the project's own interface package) -----------------------------------

FEEDING_MSG_DEFS: dict[str, str] = {
    "feeding_msgs/msg/RgbdFrame": (
        "std_msgs/Header header\n"
        "sensor_msgs/Image color\n"
        "sensor_msgs/Image depth\n"
        "sensor_msgs/CameraInfo camera_info\n"
    ),
    "feeding_msgs/msg/Plate": (
        "bool found\n"
        "float32 center_u\n"
        "float32 center_v\n"
        "float32 radius_px\n"
        "float32[3] table_plane\n"
    ),
    "feeding_msgs/msg/FoodItem": (
        "string id\n"
        "string label\n"
        "float32 detection_score\n"
        "sensor_msgs/RegionOfInterest box\n"
        "uint8 environment\n"
        "float32[] success_rates\n"
        "geometry_msgs/Point[] skewer_axis_px\n"
        "geometry_msgs/Pose pose\n"
    ),
    "feeding_msgs/msg/FoodItemArray": (
        "std_msgs/Header header\n"
        "FoodItem[] items\n"
        "Plate plate\n"
    ),
    "feeding_msgs/msg/AcquisitionTarget": (
        "std_msgs/Header header\n"
        "string item_id\n"
        "uint8 action\n"
        "float32 expected_success\n"
        "geometry_msgs/Pose food_pose\n"
        "float32 skewer_force_n\n"
    ),
    "feeding_msgs/msg/AcquisitionTrial": (
        "builtin_interfaces/Time stamp\n"
        "string food\n"
        "uint8 environment\n"
        "uint8 action\n"
        "bool success\n"
        "float32 peak_force_n\n"
        "string item_id\n"
        "uint8 DECIDED_BY_FORCE_CHECK=0\n"
        "uint8 DECIDED_BY_PERSON=1\n"
        "uint8 decided_by\n"
    ),
}


@dataclass
class RgbdFrame(IdlStruct, typename=_ros("feeding_msgs", "RgbdFrame")):
    header: Header = field(default_factory=Header)
    color: Image = field(default_factory=Image)
    depth: Image = field(default_factory=Image)
    camera_info: CameraInfo = field(default_factory=CameraInfo)


@dataclass
class Plate(IdlStruct, typename=_ros("feeding_msgs", "Plate")):
    found: bool = False
    center_u: t.float32 = 0.0
    center_v: t.float32 = 0.0
    radius_px: t.float32 = 0.0
    table_plane: t.array[t.float32, 3] = field(default_factory=lambda: [0.0] * 3)


@dataclass
class FoodItem(IdlStruct, typename=_ros("feeding_msgs", "FoodItem")):
    id: str = ""
    label: str = ""
    detection_score: t.float32 = 0.0
    box: RegionOfInterest = field(default_factory=RegionOfInterest)
    environment: t.uint8 = 0
    success_rates: t.sequence[t.float32] = field(default_factory=list)
    skewer_axis_px: t.sequence[Point] = field(default_factory=list)
    pose: Pose = field(default_factory=Pose)


@dataclass
class FoodItemArray(IdlStruct, typename=_ros("feeding_msgs", "FoodItemArray")):
    header: Header = field(default_factory=Header)
    items: t.sequence[FoodItem] = field(default_factory=list)
    plate: Plate = field(default_factory=Plate)


@dataclass
class AcquisitionTarget(IdlStruct, typename=_ros("feeding_msgs", "AcquisitionTarget")):
    header: Header = field(default_factory=Header)
    item_id: str = ""
    action: t.uint8 = 0
    expected_success: t.float32 = 0.0
    food_pose: Pose = field(default_factory=Pose)
    skewer_force_n: t.float32 = 0.0


@dataclass
class AcquisitionTrial(IdlStruct, typename=_ros("feeding_msgs", "AcquisitionTrial")):
    stamp: Time = field(default_factory=Time)
    food: str = ""
    environment: t.uint8 = 0
    action: t.uint8 = 0
    success: bool = False
    peak_force_n: t.float32 = 0.0
    item_id: str = ""
    decided_by: t.uint8 = 0


@dataclass
class String(IdlStruct, typename=_ros("std_msgs", "String")):
    data: str = ""


# --- services in rmw_cyclonedds' request/reply layout -------------------------------------
# rmw_cyclonedds puts a header before each request and echoes it in the reply: the
# client's 64-bit instance id and a sequence number (rq/<service>Request, rr/<service>Reply).


@dataclass
class SetBoolRequest(IdlStruct, typename="std_srvs::srv::dds_::SetBool_Request_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    data: bool = False


@dataclass
class SetBoolResponse(IdlStruct, typename="std_srvs::srv::dds_::SetBool_Response_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    success: bool = False
    message: str = ""


@dataclass
class SelectTargetRequest(IdlStruct, typename="feeding_msgs::srv::dds_::SelectTarget_Request_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    item_id: str = ""


@dataclass
class SelectTargetResponse(IdlStruct, typename="feeding_msgs::srv::dds_::SelectTarget_Response_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    success: bool = False
    status: t.uint8 = 0
    message: str = ""
    target: AcquisitionTarget = field(default_factory=AcquisitionTarget)


# --- the AcquireFood action as rmw_cyclonedds lays it out ---------------------------------
# Three services (send_goal, get_result, cancel_goal: each with the request header) and two
# topics (feedback, status: plain) under <action>/_action/.


@dataclass
class UUID(IdlStruct, typename=_ros("unique_identifier_msgs", "UUID")):
    uuid: t.array[t.uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class GoalInfo(IdlStruct, typename=_ros("action_msgs", "GoalInfo")):
    goal_id: UUID = field(default_factory=UUID)
    stamp: Time = field(default_factory=Time)


@dataclass
class GoalStatus(IdlStruct, typename=_ros("action_msgs", "GoalStatus")):
    goal_info: GoalInfo = field(default_factory=GoalInfo)
    status: t.int8 = 0


@dataclass
class GoalStatusArray(IdlStruct, typename=_ros("action_msgs", "GoalStatusArray")):
    status_list: t.sequence[GoalStatus] = field(default_factory=list)


@dataclass
class AcquireFoodGoal(IdlStruct, typename="feeding_msgs::action::dds_::AcquireFood_Goal_"):
    item_id: str = ""


@dataclass
class AcquireFoodResult(IdlStruct, typename="feeding_msgs::action::dds_::AcquireFood_Result_"):
    status: t.uint8 = 0
    target: AcquisitionTarget = field(default_factory=AcquisitionTarget)
    food_on_fork: bool = False
    peak_force_n: t.float32 = 0.0
    reason: str = ""


@dataclass
class AcquireFoodFeedback(IdlStruct, typename="feeding_msgs::action::dds_::AcquireFood_Feedback_"):
    phase: str = ""
    force_n: t.float32 = 0.0


@dataclass
class AcquireFoodSendGoalRequest(IdlStruct, typename="feeding_msgs::action::dds_::AcquireFood_SendGoal_Request_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    goal_id: UUID = field(default_factory=UUID)
    goal: AcquireFoodGoal = field(default_factory=AcquireFoodGoal)


@dataclass
class AcquireFoodSendGoalResponse(IdlStruct,
                                  typename="feeding_msgs::action::dds_::AcquireFood_SendGoal_Response_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    accepted: bool = False
    stamp: Time = field(default_factory=Time)


@dataclass
class AcquireFoodGetResultRequest(IdlStruct,
                                  typename="feeding_msgs::action::dds_::AcquireFood_GetResult_Request_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    goal_id: UUID = field(default_factory=UUID)


@dataclass
class AcquireFoodGetResultResponse(IdlStruct,
                                   typename="feeding_msgs::action::dds_::AcquireFood_GetResult_Response_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    status: t.int8 = 0
    result: AcquireFoodResult = field(default_factory=AcquireFoodResult)


@dataclass
class AcquireFoodFeedbackMessage(IdlStruct, typename="feeding_msgs::action::dds_::AcquireFood_FeedbackMessage_"):
    goal_id: UUID = field(default_factory=UUID)
    feedback: AcquireFoodFeedback = field(default_factory=AcquireFoodFeedback)


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    goal_info: GoalInfo = field(default_factory=GoalInfo)


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    return_code: t.int8 = 0
    goals_canceling: t.sequence[GoalInfo] = field(default_factory=list)


# --- control_msgs/action/FollowJointTrajectory (control_msgs 4.x Humble, 5.x Jazzy) --------
# The action of ros2_controllers' joint_trajectory_controller, in rmw_cyclonedds' layout:
# the simulator serves it, arm_control calls it (trajectory_output: action).


@dataclass
class JointTolerance(IdlStruct, typename=_ros("control_msgs", "JointTolerance")):
    name: str = ""
    position: t.float64 = 0.0
    velocity: t.float64 = 0.0
    acceleration: t.float64 = 0.0


@dataclass
class JointComponentTolerance(IdlStruct, typename=_ros("control_msgs", "JointComponentTolerance")):
    joint_name: str = ""
    component: t.uint16 = 0
    position: t.float64 = 0.0
    velocity: t.float64 = 0.0
    acceleration: t.float64 = 0.0


def _fjt(part: str) -> str:
    return f"control_msgs::action::dds_::FollowJointTrajectory_{part}_"


@dataclass
class FollowJointTrajectoryGoal(IdlStruct, typename=_fjt("Goal")):
    trajectory: JointTrajectory = field(default_factory=JointTrajectory)
    multi_dof_trajectory: MultiDOFJointTrajectory = field(default_factory=MultiDOFJointTrajectory)
    path_tolerance: t.sequence[JointTolerance] = field(default_factory=list)
    component_path_tolerance: t.sequence[JointComponentTolerance] = field(default_factory=list)
    goal_tolerance: t.sequence[JointTolerance] = field(default_factory=list)
    component_goal_tolerance: t.sequence[JointComponentTolerance] = field(default_factory=list)
    goal_time_tolerance: Duration = field(default_factory=Duration)


@dataclass
class FollowJointTrajectoryResult(IdlStruct, typename=_fjt("Result")):
    error_code: t.int32 = 0
    error_string: str = ""


@dataclass
class FollowJointTrajectoryFeedback(IdlStruct, typename=_fjt("Feedback")):
    header: Header = field(default_factory=Header)
    joint_names: t.sequence[str] = field(default_factory=list)
    desired: JointTrajectoryPoint = field(default_factory=JointTrajectoryPoint)
    actual: JointTrajectoryPoint = field(default_factory=JointTrajectoryPoint)
    error: JointTrajectoryPoint = field(default_factory=JointTrajectoryPoint)
    multi_dof_joint_names: t.sequence[str] = field(default_factory=list)
    multi_dof_desired: MultiDOFJointTrajectoryPoint = field(default_factory=MultiDOFJointTrajectoryPoint)
    multi_dof_actual: MultiDOFJointTrajectoryPoint = field(default_factory=MultiDOFJointTrajectoryPoint)
    multi_dof_error: MultiDOFJointTrajectoryPoint = field(default_factory=MultiDOFJointTrajectoryPoint)


@dataclass
class FjtSendGoalRequest(IdlStruct, typename=_fjt("SendGoal_Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    goal_id: UUID = field(default_factory=UUID)
    goal: FollowJointTrajectoryGoal = field(default_factory=FollowJointTrajectoryGoal)


@dataclass
class FjtSendGoalResponse(IdlStruct, typename=_fjt("SendGoal_Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    accepted: bool = False
    stamp: Time = field(default_factory=Time)


@dataclass
class FjtGetResultRequest(IdlStruct, typename=_fjt("GetResult_Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    goal_id: UUID = field(default_factory=UUID)


@dataclass
class FjtGetResultResponse(IdlStruct, typename=_fjt("GetResult_Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    status: t.int8 = 0
    result: FollowJointTrajectoryResult = field(default_factory=FollowJointTrajectoryResult)


@dataclass
class FjtFeedbackMessage(IdlStruct, typename=_fjt("FeedbackMessage")):
    goal_id: UUID = field(default_factory=UUID)
    feedback: FollowJointTrajectoryFeedback = field(default_factory=FollowJointTrajectoryFeedback)


# --- rcl_interfaces: the parameter services, in rmw_cyclonedds' request/reply layout -----


@dataclass
class ParameterValue(IdlStruct, typename=_ros("rcl_interfaces", "ParameterValue")):
    type: t.uint8 = 0
    bool_value: bool = False
    integer_value: t.int64 = 0
    double_value: t.float64 = 0.0
    string_value: str = ""
    byte_array_value: t.sequence[t.uint8] = field(default_factory=list)
    bool_array_value: t.sequence[bool] = field(default_factory=list)
    integer_array_value: t.sequence[t.int64] = field(default_factory=list)
    double_array_value: t.sequence[t.float64] = field(default_factory=list)
    string_array_value: t.sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename=_ros("rcl_interfaces", "Parameter")):
    name: str = ""
    value: ParameterValue = field(default_factory=ParameterValue)


@dataclass
class SetParametersResult(IdlStruct, typename=_ros("rcl_interfaces", "SetParametersResult")):
    successful: bool = False
    reason: str = ""


@dataclass
class FloatingPointRange(IdlStruct, typename=_ros("rcl_interfaces", "FloatingPointRange")):
    from_value: t.float64 = 0.0
    to_value: t.float64 = 0.0
    step: t.float64 = 0.0


@dataclass
class IntegerRange(IdlStruct, typename=_ros("rcl_interfaces", "IntegerRange")):
    from_value: t.int64 = 0
    to_value: t.int64 = 0
    step: t.uint64 = 0


@dataclass
class ParameterDescriptor(IdlStruct, typename=_ros("rcl_interfaces", "ParameterDescriptor")):
    name: str = ""
    type: t.uint8 = 0
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: t.sequence[FloatingPointRange, 1] = field(default_factory=list)
    integer_range: t.sequence[IntegerRange, 1] = field(default_factory=list)


@dataclass
class ParameterEvent(IdlStruct, typename=_ros("rcl_interfaces", "ParameterEvent")):
    stamp: Time = field(default_factory=Time)
    node: str = ""
    new_parameters: t.sequence[Parameter] = field(default_factory=list)
    changed_parameters: t.sequence[Parameter] = field(default_factory=list)
    deleted_parameters: t.sequence[Parameter] = field(default_factory=list)


def _srv(name: str, part: str) -> str:
    return f"rcl_interfaces::srv::dds_::{name}_{part}_"


@dataclass
class ListParametersRequest(IdlStruct, typename=_srv("ListParameters", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    prefixes: t.sequence[str] = field(default_factory=list)
    depth: t.uint64 = 0


@dataclass
class ListParametersResult(IdlStruct, typename=_ros("rcl_interfaces", "ListParametersResult")):
    names: t.sequence[str] = field(default_factory=list)
    prefixes: t.sequence[str] = field(default_factory=list)


@dataclass
class ListParametersResponse(IdlStruct, typename=_srv("ListParameters", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    result: ListParametersResult = field(default_factory=ListParametersResult)


@dataclass
class GetParametersRequest(IdlStruct, typename=_srv("GetParameters", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class GetParametersResponse(IdlStruct, typename=_srv("GetParameters", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    values: t.sequence[ParameterValue] = field(default_factory=list)


@dataclass
class GetParameterTypesRequest(IdlStruct, typename=_srv("GetParameterTypes", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class GetParameterTypesResponse(IdlStruct, typename=_srv("GetParameterTypes", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    types: t.sequence[t.uint8] = field(default_factory=list)


@dataclass
class DescribeParametersRequest(IdlStruct, typename=_srv("DescribeParameters", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    names: t.sequence[str] = field(default_factory=list)


@dataclass
class DescribeParametersResponse(IdlStruct, typename=_srv("DescribeParameters", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    descriptors: t.sequence[ParameterDescriptor] = field(default_factory=list)


@dataclass
class SetParametersRequest(IdlStruct, typename=_srv("SetParameters", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    parameters: t.sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParametersResponse(IdlStruct, typename=_srv("SetParameters", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    results: t.sequence[SetParametersResult] = field(default_factory=list)


@dataclass
class SetParametersAtomicallyRequest(IdlStruct, typename=_srv("SetParametersAtomically", "Request")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    parameters: t.sequence[Parameter] = field(default_factory=list)


@dataclass
class SetParametersAtomicallyResponse(IdlStruct, typename=_srv("SetParametersAtomically", "Response")):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    result: SetParametersResult = field(default_factory=SetParametersResult)


TYPES: dict[str, type[IdlStruct]] = {
    "builtin_interfaces/msg/Time": Time,
    "builtin_interfaces/msg/Duration": Duration,
    "std_msgs/msg/Header": Header,
    "sensor_msgs/msg/Image": Image,
    "sensor_msgs/msg/CameraInfo": CameraInfo,
    "sensor_msgs/msg/RegionOfInterest": RegionOfInterest,
    "sensor_msgs/msg/JointState": JointState,
    "sensor_msgs/msg/CompressedImage": CompressedImage,
    "rosgraph_msgs/msg/Clock": Clock,
    "geometry_msgs/msg/Point": Point,
    "geometry_msgs/msg/Quaternion": Quaternion,
    "geometry_msgs/msg/Pose": Pose,
    "geometry_msgs/msg/PoseStamped": PoseStamped,
    "geometry_msgs/msg/Vector3": Vector3,
    "geometry_msgs/msg/Wrench": Wrench,
    "geometry_msgs/msg/WrenchStamped": WrenchStamped,
    "trajectory_msgs/msg/JointTrajectory": JointTrajectory,
    "trajectory_msgs/msg/JointTrajectoryPoint": JointTrajectoryPoint,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticStatus": DiagnosticStatus,
    "diagnostic_msgs/msg/KeyValue": KeyValue,
    "std_msgs/msg/String": String,
    "feeding_msgs/msg/RgbdFrame": RgbdFrame,
    "feeding_msgs/msg/Plate": Plate,
    "feeding_msgs/msg/FoodItem": FoodItem,
    "feeding_msgs/msg/FoodItemArray": FoodItemArray,
    "feeding_msgs/msg/AcquisitionTarget": AcquisitionTarget,
    "feeding_msgs/msg/AcquisitionTrial": AcquisitionTrial,
}
STANDARD_TYPES = [n for n in TYPES if not n.startswith("feeding_msgs/")]
# The types the interop contract names; the others (CompressedImage, Clock) are checked
# whenever a Rust binary offers them.
EXTRA_TYPES = ["sensor_msgs/msg/CompressedImage", "rosgraph_msgs/msg/Clock", "std_msgs/msg/String"]
REQUIRED_TYPES = [n for n in TYPES if n not in EXTRA_TYPES]


def topic_suffix(ros_type: str) -> str:
    """``"sensor_msgs/msg/Image"`` -> ``"sensor_msgs/Image"`` (as used in the probe topics)."""
    pkg, _, name = ros_type.split("/")
    return f"{pkg}/{name}"


def dds_topic(ros_topic: str) -> str:
    """ROS 2 topic name -> DDS topic name (``/a/b`` -> ``rt/a/b``)."""
    return "rt/" + ros_topic.lstrip("/")


# --- fast uint8[] (de)serialization -------------------------------------------------------


class _FastOctetSequence(PlainCdrV2SequenceOfPrimitiveMachine):
    """``sequence<uint8>`` written and read as one block of bytes instead of per element."""

    def __init__(self, max_length=None):
        super().__init__(t.uint8, max_length=max_length)

    def serialize(self, buffer, value, serialize_kind=None, key_enabled=None):
        data = value if isinstance(value, bytes) else bytes(value)
        assert self.max_length is None or len(data) <= self.max_length
        buffer.align(4)
        buffer.write("I", 4, len(data))
        buffer.write_bytes(data)

    def deserialize(self, buffer, deserialize_kind=None, key_enabled=None):
        buffer.align(4)
        length = buffer.read("I", 4)
        return buffer.read_bytes(length)

    def default_initialize(self):
        return b""


def _install_fast_octets(cls: type[IdlStruct]) -> None:
    idl = cls.__idl__
    idl.populate()
    for machine in (idl.v1_machine, idl.v2_machine):
        members = machine.members_machines
        for name, sub in list(members.items()):
            if type(sub) is PlainCdrV2SequenceOfPrimitiveMachine and sub.code == "B":
                members[name] = _FastOctetSequence(sub.max_length)


for _cls in TYPES.values():
    _install_fast_octets(_cls)


# --- plain (JSON-like) values -------------------------------------------------------------

_FLOAT32 = "float32"


def _hints(cls: type) -> dict[str, Any]:
    return get_extended_type_hints(cls)


def _scalar_kind(tp: Any) -> str | None:
    """'float32', 'float64', 'int', 'bool', 'str' for a scalar annotation, else None."""
    if tp is str:
        return "str"
    if tp is bool:
        return "bool"
    if tp is float or tp == t.float64:
        return "float64"
    if tp == t.float32:
        return _FLOAT32
    if tp in (int, t.int8, t.int16, t.int32, t.int64, t.uint8, t.uint16, t.uint32, t.uint64, t.byte):
        return "int"
    return None


def _element(tp: Any) -> Any | None:
    if isinstance(tp, (t.sequence, t.array)):
        return tp.subtype
    return None


def _is_octets(tp: Any) -> bool:
    return isinstance(tp, t.sequence) and tp.subtype in (t.uint8, t.byte)


def _build(tp: Any, data: Any) -> Any:
    if isinstance(tp, type) and issubclass(tp, IdlStruct):
        return from_plain(tp, data)
    if _is_octets(tp):
        return bytes(data)
    sub = _element(tp)
    if sub is not None:
        return [_build(sub, x) for x in data]
    kind = _scalar_kind(tp)
    if kind in ("float32", "float64"):
        return float(data)
    if kind == "int":
        return int(data)
    return data


def from_plain(cls: type[IdlStruct], data: dict[str, Any]) -> IdlStruct:
    """Build a struct from a dict with the .msg field names (missing fields keep defaults)."""
    hints = _hints(cls)
    unknown = set(data) - set(hints)
    if unknown:
        raise KeyError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    return cls(**{k: _build(hints[k], v) for k, v in data.items()})


def to_plain(value: Any) -> Any:
    """Any message object (cyclonedds, rosbags or mcap_ros2) -> dicts, lists and scalars."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # ROS field names are lower case; rosbags also lists constants (upper case) as fields
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("_") and not f.name.isupper()}
    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if hasattr(value, "tolist"):  # numpy arrays and scalars, array.array
        return to_plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_plain(x) for x in value]
    if hasattr(value, "__slots__") and not isinstance(value, (int, float, str, bool)):
        return {k: to_plain(getattr(value, k)) for k in value.__slots__}
    if hasattr(value, "__dict__") and not isinstance(value, type):
        return {k: to_plain(v) for k, v in vars(value).items() if not k.startswith("_")}
    return value


def _float_equal(a: Any, b: Any, rel: float) -> bool:
    if a is None or b is None:  # serde_json writes NaN as null
        other = b if a is None else a
        return other is None or (isinstance(other, float) and math.isnan(other))
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or math.isclose(a, b, rel_tol=rel, abs_tol=1e-37)


def plain_diffs(cls: type[IdlStruct], expected: Any, actual: Any, path: str = "",
                rel32: float = 1e-6, rel64: float = 0.0) -> list[str]:
    """Differences between two plain values of type ``cls`` ('' paths mean the whole value).

    float32 fields compare with relative tolerance ``rel32``, float64 with ``rel64`` (exact by
    default); both sides must have exactly the struct's fields.
    """
    return _diffs(cls, expected, actual, path or cls.__name__, rel32, rel64)


def _diffs(tp: Any, exp: Any, act: Any, path: str, rel32: float, rel64: float) -> list[str]:
    if isinstance(tp, type) and issubclass(tp, IdlStruct):
        if not isinstance(exp, dict) or not isinstance(act, dict):
            return [f"{path}: expected an object on both sides, got {type(exp).__name__} "
                    f"and {type(act).__name__}"]
        hints = _hints(tp)
        out = []
        for side, d in (("expected", exp), ("actual", act)):
            missing = set(hints) - set(d)
            extra = set(d) - set(hints)
            if missing:
                out.append(f"{path}: {side} lacks fields {sorted(missing)}")
            if extra:
                out.append(f"{path}: {side} has unknown fields {sorted(extra)}")
        for name, sub in hints.items():
            if name in exp and name in act:
                out += _diffs(sub, exp[name], act[name], f"{path}.{name}", rel32, rel64)
        return out
    sub = _element(tp)
    if sub is not None:
        if isinstance(exp, (bytes, bytearray)):
            exp = list(exp)
        if isinstance(act, (bytes, bytearray)):
            act = list(act)
        if not isinstance(exp, list) or not isinstance(act, list):
            return [f"{path}: expected lists, got {type(exp).__name__} and {type(act).__name__}"]
        if len(exp) != len(act):
            return [f"{path}: length {len(act)} != expected {len(exp)}"]
        if _is_octets(tp):
            if exp != act:
                i = next(i for i, (a, b) in enumerate(zip(exp, act)) if a != b)
                return [f"{path}[{i}]: {act[i]} != expected {exp[i]} (first difference)"]
            return []
        out = []
        for i, (e, a) in enumerate(zip(exp, act)):
            out += _diffs(sub, e, a, f"{path}[{i}]", rel32, rel64)
            if len(out) > 20:
                break
        return out
    kind = _scalar_kind(tp)
    if kind in ("float32", "float64"):
        ok = _float_equal(exp, act, rel32 if kind == _FLOAT32 else rel64)
    elif kind == "bool":
        ok = isinstance(act, bool) and isinstance(exp, bool) and act == exp
    elif kind == "int":
        ok = (isinstance(act, int) and isinstance(exp, int) and not isinstance(act, bool)
              and not isinstance(exp, bool) and act == exp)
    else:
        ok = exp == act
    return [] if ok else [f"{path}: {act!r} != expected {exp!r}"]


def assert_plain_equal(ros_type: str, expected: Any, actual: Any, **tol: float) -> None:
    diffs = plain_diffs(TYPES[ros_type], expected, actual, ros_type, **tol)
    assert not diffs, f"{ros_type} differs:\n  " + "\n  ".join(diffs[:30])


# --- deterministic samples ----------------------------------------------------------------


def _header(frame: str, sec: int = 1_700_000_000, nsec: int = 123_456_789) -> dict:
    return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}


def _pose(k: float) -> dict:
    return {"position": {"x": 0.1 * k, "y": -0.2 * k, "z": 0.3 + k},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.7071067811865476, "w": 0.7071067811865476}}


def _image(enc: str = "rgb8", w: int = 4, h: int = 3, ch: int = 3) -> dict:
    data = [(i * 37 + 11) % 256 for i in range(w * h * ch)]
    return {"header": _header("camera_color_optical_frame"), "height": h, "width": w,
            "encoding": enc, "is_bigendian": 0, "step": w * ch, "data": data}


def _camera_info() -> dict:
    return {"header": _header("camera_color_optical_frame"), "height": 480, "width": 640,
            "distortion_model": "plumb_bob", "d": [0.0, 0.1, -0.25, 0.001, 0.0],
            "k": [615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0],
            "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "p": [615.0, 0.0, 320.0, 0.0, 0.0, 615.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}


def _food_item(i: int) -> dict:
    return {"id": f"item-{i}", "label": "strawberry" if i == 0 else "banana",
            "detection_score": 0.875 - 0.125 * i,
            "box": {"x_offset": 100 + i, "y_offset": 200, "height": 40, "width": 50,
                    "do_rectify": False},
            "environment": i % 3, "success_rates": [0.5, 0.25, 0.125, 0.75, 0.0, 1.0],
            "skewer_axis_px": [{"x": 120.5, "y": 210.0, "z": 0.0}, {"x": 130.0, "y": 225.25, "z": 0.0}],
            "pose": _pose(i + 1)}


_SAMPLES = {
    "builtin_interfaces/msg/Time": lambda: {"sec": 1_700_000_123, "nanosec": 987_654_321},
    "builtin_interfaces/msg/Duration": lambda: {"sec": -3, "nanosec": 500_000_000},
    "std_msgs/msg/Header": lambda: _header("world"),
    "sensor_msgs/msg/Image": _image,
    "sensor_msgs/msg/CameraInfo": _camera_info,
    "sensor_msgs/msg/CompressedImage": lambda: {
        "header": _header("camera_color_optical_frame"), "format": "jpeg",
        "data": [0xFF, 0xD8, 0xFF, 0xE0, 0, 16, 0x4A, 0x46, 0x49, 0x46, 0, 0xFF, 0xD9]},
    "rosgraph_msgs/msg/Clock": lambda: {"clock": {"sec": 12, "nanosec": 345_000_000}},
    "std_msgs/msg/String": lambda: {"data": "{\"json\": [1, 2.5]} and unicode: \u00e9\u00e8"},
    "sensor_msgs/msg/RegionOfInterest": lambda: {
        "x_offset": 10, "y_offset": 20, "height": 30, "width": 40, "do_rectify": True},
    "sensor_msgs/msg/JointState": lambda: {
        "header": _header("j2n6s200_link_base"),
        "name": [f"j2n6s200_joint_{i}" for i in range(1, 7)],
        "position": [0.1, -1.2, 2.3, 0.0, 1.5707963267948966, -3.0],
        "velocity": [0.0] * 6, "effort": [1.5, -2.25, 0.0, 0.125, 3.0, -0.5]},
    "geometry_msgs/msg/Point": lambda: {"x": 1.0, "y": -2.5, "z": 0.1},
    "geometry_msgs/msg/Quaternion": lambda: {"x": 0.0, "y": 1.0, "z": 0.0, "w": 0.0},
    "geometry_msgs/msg/Pose": lambda: _pose(2.0),
    "geometry_msgs/msg/PoseStamped": lambda: {"header": _header("base_link"), "pose": _pose(0.5)},
    "geometry_msgs/msg/Vector3": lambda: {"x": 0.25, "y": -9.81, "z": 1e-9},
    "geometry_msgs/msg/Wrench": lambda: {"force": {"x": 1.0, "y": 2.0, "z": -3.0},
                                         "torque": {"x": 0.01, "y": -0.02, "z": 0.03}},
    "geometry_msgs/msg/WrenchStamped": lambda: {
        "header": _header("forque_sensor"),
        "wrench": {"force": {"x": 0.5, "y": -0.25, "z": 4.75},
                   "torque": {"x": 0.001, "y": 0.0, "z": -0.002}}},
    "trajectory_msgs/msg/JointTrajectory": lambda: {
        "header": _header(""), "joint_names": ["j2n6s200_joint_1", "j2n6s200_joint_2"],
        "points": [
            {"positions": [0.0, 1.0], "velocities": [0.1, 0.2], "accelerations": [],
             "effort": [], "time_from_start": {"sec": 0, "nanosec": 500_000_000}},
            {"positions": [0.5, 1.5], "velocities": [0.0, 0.0], "accelerations": [0.0, 0.0],
             "effort": [], "time_from_start": {"sec": 2, "nanosec": 0}}]},
    "trajectory_msgs/msg/JointTrajectoryPoint": lambda: {
        "positions": [1.0, 2.0, 3.0], "velocities": [], "accelerations": [0.5],
        "effort": [], "time_from_start": {"sec": 1, "nanosec": 250}},
    "diagnostic_msgs/msg/DiagnosticArray": lambda: {
        "header": _header(""),
        "status": [{"level": 1, "name": "feeding: camera", "message": "depth late",
                    "hardware_id": "realsense",
                    "values": [{"key": "fps", "value": "14.9"}, {"key": "dropped", "value": "2"}]},
                   {"level": 0, "name": "feeding: arm", "message": "ok", "hardware_id": "",
                    "values": []}]},
    "diagnostic_msgs/msg/DiagnosticStatus": lambda: {
        "level": 2, "name": "n", "message": "m", "hardware_id": "h",
        "values": [{"key": "k", "value": "v"}]},
    "diagnostic_msgs/msg/KeyValue": lambda: {"key": "temperature", "value": "41.5 C"},
    "feeding_msgs/msg/RgbdFrame": lambda: {
        "header": _header("camera_color_optical_frame"), "color": _image("rgb8"),
        "depth": _image("16UC1", ch=2), "camera_info": _camera_info()},
    "feeding_msgs/msg/Plate": lambda: {
        "found": True, "center_u": 320.5, "center_v": 241.25, "radius_px": 180.0,
        "table_plane": [0.0, -0.5, 0.75]},
    "feeding_msgs/msg/FoodItem": lambda: _food_item(0),
    "feeding_msgs/msg/FoodItemArray": lambda: {
        "header": _header("camera_color_optical_frame"),
        "items": [_food_item(0), _food_item(1)],
        "plate": {"found": True, "center_u": 300.0, "center_v": 250.0, "radius_px": 170.5,
                  "table_plane": [0.125, 0.25, 0.5]}},
    "feeding_msgs/msg/AcquisitionTarget": lambda: {
        "header": _header("j2n6s200_link_base"), "item_id": "item-0", "action": 4,
        "expected_success": 0.625, "food_pose": _pose(1.5), "skewer_force_n": 5.5},
    "feeding_msgs/msg/AcquisitionTrial": lambda: {
        "stamp": {"sec": 1_700_000_500, "nanosec": 42}, "food": "banana", "environment": 1,
        "action": 3, "success": True, "peak_force_n": 7.25, "item_id": "item-12", "decided_by": 1},
}
assert set(_SAMPLES) == set(TYPES)


def sample_plain(ros_type: str) -> dict:
    """A fixed, non-default sample of ``ros_type`` as a plain dict (a fresh copy per call)."""
    return _SAMPLES[ros_type]()


def sample(ros_type: str) -> IdlStruct:
    return from_plain(TYPES[ros_type], sample_plain(ros_type))


# --- DDS helpers --------------------------------------------------------------------------


def qos(reliable: bool = True, transient_local: bool = False, depth: int = 10):
    """A ROS-like QoS; data representation XCDR1 (plain CDR), as ROS 2 uses."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)) if reliable
        else Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def writer(participant, ros_type: str, ros_topic: str, qos_=None):
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    topic = Topic(participant, dds_topic(ros_topic), TYPES[ros_type])
    return DataWriter(participant, topic, qos=qos_ or qos())


def reader(participant, ros_type: str, ros_topic: str, qos_=None):
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    topic = Topic(participant, dds_topic(ros_topic), TYPES[ros_type])
    return DataReader(participant, topic, qos=qos_ or qos())


def service_topics(service: str) -> tuple[str, str]:
    """DDS request and reply topic names of a ROS 2 service (rmw_cyclonedds / rmw_fastrtps)."""
    name = service.lstrip("/")
    return f"rq/{name}Request", f"rr/{name}Reply"


def take_all(rd) -> list:
    """Every valid sample waiting in reader ``rd`` (no blocking)."""
    from cyclonedds.internal import InvalidSample

    out = []
    while True:
        got = rd.take(N=64)
        if not got:
            return out
        out += [s for s in got if not isinstance(s, InvalidSample)]


# --- hand-written CDR for the bridge's high-rate streams ------------------------------------
# The binding's generic serializer costs about 150 us per message in Python; /clock,
# /joint_states and the F/T stream go out 325 times per simulated second, which was a
# third of the bridge's time per simulated second. These encoders give the same bytes
# as ``sample.serialize()`` (plain CDR, little endian; tests/test_cyclone_types.py compares
# them with rosbags') and go straight to the writer, as ``DataWriter.write`` does after
# serializing.

_CDR_LE = b"\x00\x01\x00\x00"


class _Layout:
    """A message's plain CDR layout (little endian) as one ``struct`` format: the fixed
    parts (names, frame ids) written in, the numbers left as fields. Alignment counts from
    the end of the 4-byte encapsulation header."""

    def __init__(self):
        self.fmt = ["<4s"]
        self.fixed = [_CDR_LE]  # values of the fixed fields, in order, None for a number
        self.n = 0

    def _align(self, k):
        pad = -self.n % k
        if pad:
            self.fmt.append(f"{pad}x")
            self.n += pad

    def number(self, code, count=1):
        size = {"i": 4, "I": 4, "d": 8}[code]
        self._align(size)
        self.fmt.append(f"{count}{code}")
        self.fixed.extend([None] * count)
        self.n += size * count

    def uint(self, value):
        self._align(4)
        self.fmt.append("I")
        self.fixed.append(value)
        self.n += 4

    def string(self, s):
        b = s.encode() + b"\0"
        self.uint(len(b))
        self.fmt.append(f"{len(b)}s")
        self.fixed.append(b)
        self.n += len(b)

    def done(self):
        import struct

        self.fmt.append(f"{-self.n % 4}x")  # the writer pads the payload to 4 bytes
        packer = struct.Struct("".join(self.fmt))
        slots = [k for k, v in enumerate(self.fixed) if v is None]
        template = list(self.fixed)

        def encode(*numbers):
            vals = template[:]
            for k, x in zip(slots, numbers):
                vals[k] = x
            return packer.pack(*vals)

        return encode


_LAYOUTS: dict = {}


def _layout(key, build):
    enc = _LAYOUTS.get(key)
    if enc is None:
        lay = _Layout()
        build(lay)
        enc = _LAYOUTS[key] = lay.done()
    return enc


def cdr_clock(sec, nanosec):
    """rosgraph_msgs/Clock, serialized."""
    return _layout(("clock",), lambda l: (l.number("i"), l.number("I")))(sec, nanosec)


def cdr_wrench_stamped(sec, nanosec, frame_id, w6):
    """geometry_msgs/WrenchStamped, serialized."""

    def build(l):
        l.number("i"), l.number("I"), l.string(frame_id), l.number("d", 6)

    return _layout(("wrench", frame_id), build)(sec, nanosec, *map(float, w6))


def cdr_joint_state(sec, nanosec, names, position, velocity):
    """sensor_msgs/JointState with no effort, serialized."""
    names = tuple(names)
    n = len(names)

    def build(l):
        l.number("i"), l.number("I"), l.string("")
        l.uint(n)
        for name in names:
            l.string(name)
        for _ in range(2):
            l.uint(n)
            if n:
                l.number("d", n)
        l.uint(0)

    return _layout(("joints", names), build)(sec, nanosec, *map(float, position), *map(float, velocity))


def write_cdr(writer, data: bytes):
    """Writes already serialized ``data`` (whole CDR with its encapsulation header)."""
    from cyclonedds._clayer import ddspy_write
    from cyclonedds.core import DDSException

    ret = ddspy_write(writer._ref, data)
    if ret < 0:
        raise DDSException(ret, f"Occurred while writing sample in {writer!r}")
