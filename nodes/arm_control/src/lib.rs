//! `feeding-arm-control`'s core, without DDS (`main.rs` is the ROS shell; [`params`] its
//! parameters):
//! - [`safety`]: the always-on safety monitor (wrench watchdog, frozen-sensor detection,
//!   per-phase force limits);
//! - [`controller`]: one AcquireFood attempt as a closed-loop state machine (tare, move
//!   above, approach and skewer, lift, check food on fork; stops, cancel, back-away) that the
//!   ROS shell drives at the control rate;
//! - [`trajectory`]: joint trajectories as ros2_control takes them (timing, hold, checks);
//! - [`fjt`]: the goals of the controller's `FollowJointTrajectory` action in flight (which
//!   answer is a failure the attempt stops on).

pub mod controller;
pub mod fjt;
pub mod params;
pub mod safety;
pub mod trajectory;

pub use controller::{
    Controller, ControllerConfig, Feedback, JointStateSample, Outcome, Output, StartError, Target,
    TickInput, WorkspaceBounds, WrenchSample,
};
pub use safety::{Phase, SafetyConfig, SafetyMonitor, StopReason};
pub use trajectory::{check_trajectory, hold, timed_path, Timing, TrajectoryError};
