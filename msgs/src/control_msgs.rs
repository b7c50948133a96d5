//! `control_msgs`: the `FollowJointTrajectory` action of ros2_controllers'
//! joint_trajectory_controller, as control_msgs 4.x (Humble) and 5.x (Jazzy) define it
//! (`ros2_std/control_msgs/`), for arm_control's action client and its tests.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::ros_message;
use crate::std_msgs::Header;
use crate::trajectory_msgs::{
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint,
};

/// `control_msgs/JointTolerance`: 0 = the controller's default, negative = no limit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointTolerance {
    /// Joint name.
    pub name: String,
    /// Position tolerance (rad).
    pub position: f64,
    /// Velocity tolerance (rad/s).
    pub velocity: f64,
    /// Acceleration tolerance (rad/s^2).
    pub acceleration: f64,
}
ros_message!(JointTolerance, "control_msgs/msg/JointTolerance");

/// `control_msgs/JointComponentTolerance` (multi-DOF joints).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    /// Joint name.
    pub joint_name: String,
    /// Which component: `X_AXIS` .. `ROTATION`.
    pub component: u16,
    /// Position tolerance.
    pub position: f64,
    /// Velocity tolerance.
    pub velocity: f64,
    /// Acceleration tolerance.
    pub acceleration: f64,
}
ros_message!(
    JointComponentTolerance,
    "control_msgs/msg/JointComponentTolerance"
);

impl JointComponentTolerance {
    /// Component: the x axis.
    pub const X_AXIS: u16 = 1;
    /// Component: the y axis.
    pub const Y_AXIS: u16 = 2;
    /// Component: the z axis.
    pub const Z_AXIS: u16 = 3;
    /// Component: the translation.
    pub const TRANSLATION: u16 = 4;
    /// Component: the rotation.
    pub const ROTATION: u16 = 5;
}

/// Goal of `control_msgs/action/FollowJointTrajectory`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGoal {
    /// The trajectory of the revolute and prismatic joints (stamp 0 = start now).
    pub trajectory: JointTrajectory,
    /// Planar and floating joints (empty for an arm).
    pub multi_dof_trajectory: MultiDOFJointTrajectory,
    /// Tolerances while the trajectory runs (empty = the controller's).
    pub path_tolerance: Vec<JointTolerance>,
    /// Multi-DOF path tolerances.
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    /// Tolerances at the end.
    pub goal_tolerance: Vec<JointTolerance>,
    /// Multi-DOF goal tolerances.
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    /// How late the end may be reached.
    pub goal_time_tolerance: Duration,
}
ros_message!(
    FollowJointTrajectoryGoal,
    "control_msgs/action/FollowJointTrajectory_Goal"
);

/// Result of `control_msgs/action/FollowJointTrajectory`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FollowJointTrajectoryResult {
    /// `SUCCESSFUL` or one of the errors.
    pub error_code: i32,
    /// What went wrong, in words.
    pub error_string: String,
}
ros_message!(
    FollowJointTrajectoryResult,
    "control_msgs/action/FollowJointTrajectory_Result"
);

impl FollowJointTrajectoryResult {
    /// The trajectory was followed.
    pub const SUCCESSFUL: i32 = 0;
    /// The goal was refused (for instance empty, or times not increasing).
    pub const INVALID_GOAL: i32 = -1;
    /// The joint names do not match the controller's.
    pub const INVALID_JOINTS: i32 = -2;
    /// The trajectory's stamp is in the past.
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    /// The arm left the path tolerance.
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    /// The arm did not reach the goal tolerance in time.
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;

    /// The error code's name.
    pub fn code_name(code: i32) -> &'static str {
        match code {
            Self::SUCCESSFUL => "SUCCESSFUL",
            Self::INVALID_GOAL => "INVALID_GOAL",
            Self::INVALID_JOINTS => "INVALID_JOINTS",
            Self::OLD_HEADER_TIMESTAMP => "OLD_HEADER_TIMESTAMP",
            Self::PATH_TOLERANCE_VIOLATED => "PATH_TOLERANCE_VIOLATED",
            Self::GOAL_TOLERANCE_VIOLATED => "GOAL_TOLERANCE_VIOLATED",
            _ => "unknown error code",
        }
    }
}

/// Feedback of `control_msgs/action/FollowJointTrajectory`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedback {
    /// Stamp.
    pub header: Header,
    /// Joint names of the points below.
    pub joint_names: Vec<String>,
    /// Where the arm should be.
    pub desired: JointTrajectoryPoint,
    /// Where it is.
    pub actual: JointTrajectoryPoint,
    /// desired - actual.
    pub error: JointTrajectoryPoint,
    /// Multi-DOF joint names.
    pub multi_dof_joint_names: Vec<String>,
    /// Multi-DOF desired.
    pub multi_dof_desired: MultiDOFJointTrajectoryPoint,
    /// Multi-DOF actual.
    pub multi_dof_actual: MultiDOFJointTrajectoryPoint,
    /// Multi-DOF error.
    pub multi_dof_error: MultiDOFJointTrajectoryPoint,
}
ros_message!(
    FollowJointTrajectoryFeedback,
    "control_msgs/action/FollowJointTrajectory_Feedback"
);
