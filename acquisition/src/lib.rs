//! The DDS-free core of bite acquisition, shared by the action-selector and arm-control nodes.
//!
//! - [`actions`]: the six skewering actions (VS0 .. TA90): the fork's orientation in the robot
//!   base frame for a food's skewering axis, the approach (start above the food, direction,
//!   length), the simulator's classification of a fork pose, and the force limits of the
//!   lab code.
//! - [`frames`]: an item's pose from the camera optical frame to the robot base frame through
//!   the URDF chain at the joint state of the image's stamp.
//! - [`selector`]: choosing the (item, action): greedy (the paper), epsilon-greedy and LinUCB,
//!   which learns from each attempt's outcome.
//! - [`acquisition_target`]: a selection and the food's base-frame pose as the
//!   `feeding_msgs/AcquisitionTarget` the selector publishes.

pub mod actions;
pub mod frames;
pub mod rng;
pub mod selector;

use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::AcquisitionTarget;
use feeding_msgs::std_msgs::Header;
use nalgebra::Isometry3;

pub use actions::{
    classify, fork_orientation, plan_action, Action, ActionGeometry, ActionPlan, Style,
};
pub use frames::{CameraToBase, FrameError, JointStateHistory};
pub use selector::{Policy, ScoredItem, Selection, Selector, SelectorParams};

/// The `AcquisitionTarget` for a selection: the food's pose in the base frame
/// (`food_pose_in_base`, e.g. from [`CameraToBase::to_base`]), stamped with the image's
/// `stamp` in `base_frame`, the action and SPANet's predicted success. `skewer_force_n`
/// is 0: the arm's controller skewers every food to its own phase threshold (the label
/// never sets how hard to push).
pub fn acquisition_target(
    selection: &Selection,
    food_pose_in_base: &Isometry3<f64>,
    stamp: Time,
    base_frame: &str,
) -> AcquisitionTarget {
    AcquisitionTarget {
        header: Header {
            stamp,
            frame_id: base_frame.to_string(),
        },
        item_id: selection.item_id.clone(),
        action: selection.action.index(),
        expected_success: selection.predicted_success as f32,
        food_pose: frames::isometry_to_pose(food_pose_in_base),
        skewer_force_n: 0.0,
    }
}
