//! `trajectory_msgs`: the joint trajectory the arm controller follows.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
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
