//! `trajectory_msgs`: the joint trajectory the arm controller follows, and the multi-DOF
//! trajectory that `control_msgs/action/FollowJointTrajectory` carries beside it (empty
//! for an arm).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Transform, Twist};
use crate::ros_message;
use crate::std_msgs::Header;

/// `trajectory_msgs/JointTrajectory`. Stamp 0 means "start now".
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Start time.
    pub header: Header,
    /// Joint names, in the order of each point's values.
    pub joint_names: Vec<String>,
    /// Points with strictly increasing `time_from_start`.
    pub points: Vec<JointTrajectoryPoint>,
}
ros_message!(JointTrajectory, "trajectory_msgs/msg/JointTrajectory");

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions (rad).
    pub positions: Vec<f64>,
    /// Velocities (rad/s).
    pub velocities: Vec<f64>,
    /// Accelerations (rad/s^2).
    pub accelerations: Vec<f64>,
    /// Efforts (Nm).
    pub effort: Vec<f64>,
    /// When to reach this point, from the trajectory's start.
    pub time_from_start: Duration,
}
ros_message!(
    JointTrajectoryPoint,
    "trajectory_msgs/msg/JointTrajectoryPoint"
);

/// `trajectory_msgs/MultiDOFJointTrajectory` (planar and floating joints).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiDOFJointTrajectory {
    /// Start time.
    pub header: Header,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Points.
    pub points: Vec<MultiDOFJointTrajectoryPoint>,
}
ros_message!(
    MultiDOFJointTrajectory,
    "trajectory_msgs/msg/MultiDOFJointTrajectory"
);

/// `trajectory_msgs/MultiDOFJointTrajectoryPoint`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiDOFJointTrajectoryPoint {
    /// One transform per joint.
    pub transforms: Vec<Transform>,
    /// Velocities.
    pub velocities: Vec<Twist>,
    /// Accelerations.
    pub accelerations: Vec<Twist>,
    /// When to reach this point.
    pub time_from_start: Duration,
}
ros_message!(
    MultiDOFJointTrajectoryPoint,
    "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"
);
