//! The interface definition text of every type the graph uses, embedded at build time.
//!
//! `feeding_msgs` types come from this package's own `msg/` and `action/` files; the
//! standard ones from `ros2_std/`, vendored from ROS 2 Jazzy by
//! `scripts/vendor_std_msgs.py` (control_msgs, which rosbags does not carry, is written out
//! there from control_msgs 4.x/5.x). MCAP schema text and the type checks read them here.

/// `(pkg/msg/Name, .msg text)` for every message type the graph uses.
pub const MESSAGE_DEFINITIONS: &[(&str, &str)] = &[
    (
        "builtin_interfaces/msg/Time",
        include_str!("../ros2_std/builtin_interfaces/msg/Time.msg"),
    ),
    (
        "builtin_interfaces/msg/Duration",
        include_str!("../ros2_std/builtin_interfaces/msg/Duration.msg"),
    ),
    (
        "std_msgs/msg/Header",
        include_str!("../ros2_std/std_msgs/msg/Header.msg"),
    ),
    (
        "std_msgs/msg/String",
        include_str!("../ros2_std/std_msgs/msg/String.msg"),
    ),
    (
        "sensor_msgs/msg/Image",
        include_str!("../ros2_std/sensor_msgs/msg/Image.msg"),
    ),
    (
        "sensor_msgs/msg/CompressedImage",
        include_str!("../ros2_std/sensor_msgs/msg/CompressedImage.msg"),
    ),
    (
        "sensor_msgs/msg/CameraInfo",
        include_str!("../ros2_std/sensor_msgs/msg/CameraInfo.msg"),
    ),
    (
        "sensor_msgs/msg/RegionOfInterest",
        include_str!("../ros2_std/sensor_msgs/msg/RegionOfInterest.msg"),
    ),
    (
        "sensor_msgs/msg/JointState",
        include_str!("../ros2_std/sensor_msgs/msg/JointState.msg"),
    ),
    (
        "geometry_msgs/msg/Point",
        include_str!("../ros2_std/geometry_msgs/msg/Point.msg"),
    ),
    (
        "geometry_msgs/msg/Quaternion",
        include_str!("../ros2_std/geometry_msgs/msg/Quaternion.msg"),
    ),
    (
        "geometry_msgs/msg/Pose",
        include_str!("../ros2_std/geometry_msgs/msg/Pose.msg"),
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        include_str!("../ros2_std/geometry_msgs/msg/PoseStamped.msg"),
    ),
    (
        "geometry_msgs/msg/Vector3",
        include_str!("../ros2_std/geometry_msgs/msg/Vector3.msg"),
    ),
    (
        "geometry_msgs/msg/Wrench",
        include_str!("../ros2_std/geometry_msgs/msg/Wrench.msg"),
    ),
    (
        "geometry_msgs/msg/WrenchStamped",
        include_str!("../ros2_std/geometry_msgs/msg/WrenchStamped.msg"),
    ),
    (
        "geometry_msgs/msg/Transform",
        include_str!("../ros2_std/geometry_msgs/msg/Transform.msg"),
    ),
    (
        "geometry_msgs/msg/Twist",
        include_str!("../ros2_std/geometry_msgs/msg/Twist.msg"),
    ),
    (
        "trajectory_msgs/msg/JointTrajectory",
        include_str!("../ros2_std/trajectory_msgs/msg/JointTrajectory.msg"),
    ),
    (
        "trajectory_msgs/msg/JointTrajectoryPoint",
        include_str!("../ros2_std/trajectory_msgs/msg/JointTrajectoryPoint.msg"),
    ),
    (
        "trajectory_msgs/msg/MultiDOFJointTrajectory",
        include_str!("../ros2_std/trajectory_msgs/msg/MultiDOFJointTrajectory.msg"),
    ),
    (
        "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
        include_str!("../ros2_std/trajectory_msgs/msg/MultiDOFJointTrajectoryPoint.msg"),
    ),
    (
        "control_msgs/msg/JointTolerance",
        include_str!("../ros2_std/control_msgs/msg/JointTolerance.msg"),
    ),
    (
        "control_msgs/msg/JointComponentTolerance",
        include_str!("../ros2_std/control_msgs/msg/JointComponentTolerance.msg"),
    ),
    (
        "diagnostic_msgs/msg/DiagnosticArray",
        include_str!("../ros2_std/diagnostic_msgs/msg/DiagnosticArray.msg"),
    ),
    (
        "diagnostic_msgs/msg/DiagnosticStatus",
        include_str!("../ros2_std/diagnostic_msgs/msg/DiagnosticStatus.msg"),
    ),
    (
        "diagnostic_msgs/msg/KeyValue",
        include_str!("../ros2_std/diagnostic_msgs/msg/KeyValue.msg"),
    ),
    (
        "rosgraph_msgs/msg/Clock",
        include_str!("../ros2_std/rosgraph_msgs/msg/Clock.msg"),
    ),
    (
        "rcl_interfaces/msg/Log",
        include_str!("../ros2_std/rcl_interfaces/msg/Log.msg"),
    ),
    (
        "feeding_msgs/msg/RgbdFrame",
        include_str!("../msg/RgbdFrame.msg"),
    ),
    ("feeding_msgs/msg/Plate", include_str!("../msg/Plate.msg")),
    (
        "feeding_msgs/msg/FoodItem",
        include_str!("../msg/FoodItem.msg"),
    ),
    (
        "feeding_msgs/msg/FoodItemArray",
        include_str!("../msg/FoodItemArray.msg"),
    ),
    (
        "feeding_msgs/msg/AcquisitionTarget",
        include_str!("../msg/AcquisitionTarget.msg"),
    ),
    (
        "feeding_msgs/msg/AcquisitionTrial",
        include_str!("../msg/AcquisitionTrial.msg"),
    ),
];

/// `(pkg/srv/Name, .srv text)` for every service of `feeding_msgs`.
pub const SERVICE_DEFINITIONS: &[(&str, &str)] = &[(
    "feeding_msgs/srv/SelectTarget",
    include_str!("../srv/SelectTarget.srv"),
)];

/// `(pkg/action/Name, .action text)` for every action the graph serves or calls.
pub const ACTION_DEFINITIONS: &[(&str, &str)] = &[
    (
        "feeding_msgs/action/AcquireFood",
        include_str!("../action/AcquireFood.action"),
    ),
    (
        "control_msgs/action/FollowJointTrajectory",
        include_str!("../ros2_std/control_msgs/action/FollowJointTrajectory.action"),
    ),
];

/// The `.msg` text of a message type given as `pkg/msg/Name` or `pkg/Name`.
pub fn message_definition(type_name: &str) -> Option<&'static str> {
    let t = crate::msgdef::TypeRef::parse(type_name)?;
    let full = t.full_name();
    MESSAGE_DEFINITIONS
        .iter()
        .find(|(n, _)| *n == full)
        .map(|(_, text)| *text)
}
