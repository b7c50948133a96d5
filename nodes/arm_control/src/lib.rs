//! `feeding-arm-control`'s core, without DDS (`main.rs` is the ROS shell; [`params`] its
//! parameters):
//! - [`safety`]: the always-on safety monitor (wrench watchdog, frozen-sensor detection,
//!   per-phase force limits);
//! - [`controller`]: one AcquireFood attempt as a closed-loop state machine (tare, move
//!   above, approach and skewer, lift, check food on fork; stops, cancel, back-away) that the
//!   ROS shell drives at the control rate;
//! - [`trajectory`]: joint trajectories as ros2_control takes them (timing, hold, checks);
//! - [`command`]: the one gate every trajectory passes before it is sent ([`Command`] can
//!   only be made there, from the URDF limits and the workspace box);
//! - [`node`]: the node's decisions around the controller (software tare, the AcquireFood
//!   goal lifecycle, result statuses, shutdown hold, diagnostics);
//! - [`fjt`]: the goals of the controller's `FollowJointTrajectory` action in flight (which
//!   answer is a failure the attempt stops on).

pub mod command;
pub mod controller;
pub mod fjt;
pub mod node;
pub mod params;
pub mod safety;
pub mod trajectory;

pub use command::{Command, CommandGate, GateError, Reach};
pub use controller::{
    Controller, ControllerConfig, Feedback, JointStateSample, LiftTolerance, MoveError, Outcome,
    Output, StartError, Target, TargetError, TickInput, WorkspaceBounds, WrenchSample,
    LIFT_TOLERANCE,
};
pub use safety::{Phase, SafetyConfig, SafetyMonitor, StopReason};
pub use trajectory::{check_trajectory, timed_path, Timing, TrajectoryError};

use feeding_msgs::feeding::{AcquireFoodResult, SelectTargetResponse};

/// The AcquireFood status of a goal the action selector found no target for, from the
/// selector's status (never its message): NO_FOOD when no item is food to acquire, else
/// PERCEPTION_FAILED (perception too old, the requested item missing or unusable, no joint
/// state, no usable pose, or a status this node does not know).
pub fn goal_status_of_no_target(select_status: u8) -> u8 {
    match select_status {
        SelectTargetResponse::NO_ITEM => AcquireFoodResult::NO_FOOD,
        _ => AcquireFoodResult::PERCEPTION_FAILED,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_no_item_means_no_food() {
        assert_eq!(
            goal_status_of_no_target(SelectTargetResponse::NO_ITEM),
            AcquireFoodResult::NO_FOOD
        );
        for s in [
            SelectTargetResponse::OK,
            SelectTargetResponse::PERCEPTION_STALE,
            SelectTargetResponse::ITEM_NOT_FOUND,
            SelectTargetResponse::ITEM_UNUSABLE,
            SelectTargetResponse::NO_JOINT_STATE,
            SelectTargetResponse::POSE_UNUSABLE,
            200,
        ] {
            assert_eq!(
                goal_status_of_no_target(s),
                AcquireFoodResult::PERCEPTION_FAILED,
                "{s}"
            );
        }
    }
}
