//! `feeding_msgs`: the project's own messages and the AcquireFood action (mirrors of
//! `msgs/msg/*.msg`, `msgs/srv/SelectTarget.srv` and `msgs/action/AcquireFood.action`).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::geometry_msgs::{Point, Pose};
use crate::ros_message;
use crate::sensor_msgs::{CameraInfo, Image, RegionOfInterest};
use crate::std_msgs::Header;

/// One synchronised, validated RGB-D frame: colour rgb8, depth 16UC1 millimetres.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RgbdFrame {
    /// The colour image's stamp and frame.
    pub header: Header,
    /// Colour, rgb8.
    pub color: Image,
    /// Depth aligned to colour, 16UC1 mm.
    pub depth: Image,
    /// Intrinsics of the colour camera.
    pub camera_info: CameraInfo,
}
ros_message!(RgbdFrame, "feeding_msgs/msg/RgbdFrame");

/// The plate found in the image and the table plane around it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Plate {
    /// Whether a plate was found.
    pub found: bool,
    /// Centre column (px).
    pub center_u: f32,
    /// Centre row (px).
    pub center_v: f32,
    /// Radius (px).
    pub radius_px: f32,
    /// a, b, c of depth = a*u + b*v + c (m).
    pub table_plane: [f32; 3],
}
ros_message!(Plate, "feeding_msgs/msg/Plate");

/// One food item.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FoodItem {
    /// Stable id across frames.
    pub id: String,
    /// Food kind.
    pub label: String,
    /// Detector score.
    pub detection_score: f32,
    /// Bounding box in the colour image.
    #[serde(rename = "box")]
    pub bbox: RegionOfInterest,
    /// UNKNOWN, ISOLATED, WALL or STACK.
    pub environment: u8,
    /// VS0 VS90 TV0 TV90 TA0 TA90; empty until scored.
    pub success_rates: Vec<f32>,
    /// Two end points of the skewering axis (px); empty until scored.
    pub skewer_axis_px: Vec<Point>,
    /// Centre in the camera optical frame, x along the skewering axis.
    pub pose: Pose,
}
ros_message!(FoodItem, "feeding_msgs/msg/FoodItem");

impl FoodItem {
    /// Environment not known (e.g. no plate found).
    pub const UNKNOWN: u8 = 0;
    /// Nothing around the item.
    pub const ISOLATED: u8 = 1;
    /// Near the rim or leaning on another item.
    pub const WALL: u8 = 2;
    /// On top of other food.
    pub const STACK: u8 = 3;
}

/// Every item seen in one frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FoodItemArray {
    /// Stamp and frame of the source RgbdFrame.
    pub header: Header,
    /// The items.
    pub items: Vec<FoodItem>,
    /// The plate.
    pub plate: Plate,
}
ros_message!(FoodItemArray, "feeding_msgs/msg/FoodItemArray");

/// The chosen item and action.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AcquisitionTarget {
    /// Robot base frame.
    pub header: Header,
    /// Item id.
    pub item_id: String,
    /// VS0..TA90.
    pub action: u8,
    /// Predicted success of the action on the item.
    pub expected_success: f32,
    /// Food pose in the base frame.
    pub food_pose: Pose,
    /// Force to skewer this food (N).
    pub skewer_force_n: f32,
}
ros_message!(AcquisitionTarget, "feeding_msgs/msg/AcquisitionTarget");

impl AcquisitionTarget {
    /// Vertical skewer, roll 0.
    pub const VS0: u8 = 0;
    /// Vertical skewer, roll 90.
    pub const VS90: u8 = 1;
    /// Tilted vertical, roll 0.
    pub const TV0: u8 = 2;
    /// Tilted vertical, roll 90.
    pub const TV90: u8 = 3;
    /// Tilted angled, roll 0.
    pub const TA0: u8 = 4;
    /// Tilted angled, roll 90.
    pub const TA90: u8 = 5;
}

/// The outcome of one skewering attempt.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AcquisitionTrial {
    /// When it happened.
    pub stamp: Time,
    /// Food kind.
    pub food: String,
    /// FoodItem environment constant.
    pub environment: u8,
    /// AcquisitionTarget action constant.
    pub action: u8,
    /// Food on the fork after the lift.
    pub success: bool,
    /// Peak force during the skewer (N).
    pub peak_force_n: f32,
    /// The item the attempt went for (`AcquisitionTarget::item_id`).
    pub item_id: String,
    /// Who decided `success`: [`Self::DECIDED_BY_FORCE_CHECK`] or
    /// [`Self::DECIDED_BY_PERSON`] (which repeats the stamp of the trial it overrides).
    pub decided_by: u8,
}
ros_message!(AcquisitionTrial, "feeding_msgs/msg/AcquisitionTrial");

impl AcquisitionTrial {
    /// `decided_by`: arm control's food-on-fork weight check.
    pub const DECIDED_BY_FORCE_CHECK: u8 = 0;
    /// `decided_by`: the person (the web page's verdict), overriding the force check.
    pub const DECIDED_BY_PERSON: u8 = 1;

    /// Decodes a serialized trial (encapsulation header + CDR) of this definition or of
    /// the first one, which bags recorded before `item_id` and `decided_by` hold (read as
    /// no item id, decided by the force check): old recordings are read, not lost. The
    /// error is the one of this definition.
    pub fn decode_any_version(data: &[u8]) -> Result<Self, crate::cdr::CdrError> {
        crate::cdr::decode::<Self>(data).or_else(|e| {
            crate::cdr::decode::<AcquisitionTrialV1>(data)
                .map(|v| Self {
                    stamp: v.stamp,
                    food: v.food,
                    environment: v.environment,
                    action: v.action,
                    success: v.success,
                    peak_force_n: v.peak_force_n,
                    item_id: String::new(),
                    decided_by: Self::DECIDED_BY_FORCE_CHECK,
                })
                .map_err(|_| e)
        })
    }
}

/// `AcquisitionTrial` as first defined (six fields), for [`AcquisitionTrial::decode_any_version`].
#[derive(Deserialize)]
struct AcquisitionTrialV1 {
    stamp: Time,
    food: String,
    environment: u8,
    action: u8,
    success: bool,
    peak_force_n: f32,
}

/// Request of `feeding_msgs/srv/SelectTarget`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SelectTargetRequest {
    /// Item to take; empty: the best of all.
    pub item_id: String,
}
ros_message!(SelectTargetRequest, "feeding_msgs/srv/SelectTarget_Request");

/// Response of `feeding_msgs/srv/SelectTarget`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SelectTargetResponse {
    /// Whether a target was chosen.
    pub success: bool,
    /// [`Self::OK`], or why nothing can be chosen (the constants below). Decisions read
    /// this, never the message.
    pub status: u8,
    /// Why not, or what was chosen, in words.
    pub message: String,
    /// The chosen item and action.
    pub target: AcquisitionTarget,
}

impl SelectTargetResponse {
    /// A target was chosen.
    pub const OK: u8 = 0;
    /// Every scored item was skipped for what it is: no food to acquire.
    pub const NO_ITEM: u8 = 1;
    /// No scored items yet, or the newest are too old.
    pub const PERCEPTION_STALE: u8 = 2;
    /// The requested item id is not among the newest scored items.
    pub const ITEM_NOT_FOUND: u8 = 3;
    /// The requested item cannot be chosen.
    pub const ITEM_UNUSABLE: u8 = 4;
    /// No joint state at the frame's stamp.
    pub const NO_JOINT_STATE: u8 = 5;
    /// The item's pose cannot be put in the base frame.
    pub const POSE_UNUSABLE: u8 = 6;
}
ros_message!(
    SelectTargetResponse,
    "feeding_msgs/srv/SelectTarget_Response"
);

/// Goal of `feeding_msgs/action/AcquireFood`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AcquireFoodGoal {
    /// Item to take; empty lets the selector choose.
    pub item_id: String,
}
ros_message!(AcquireFoodGoal, "feeding_msgs/action/AcquireFood_Goal");

/// Result of `feeding_msgs/action/AcquireFood`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AcquireFoodResult {
    /// One of the status constants.
    pub status: u8,
    /// The item and action used.
    pub target: AcquisitionTarget,
    /// Whether food is on the fork.
    pub food_on_fork: bool,
    /// Peak force from the approach to the end of the lift (N); 0 when the fork did not move.
    pub peak_force_n: f32,
    /// Why the attempt ended, for logs and reports (empty for a completed attempt).
    pub reason: String,
}
ros_message!(AcquireFoodResult, "feeding_msgs/action/AcquireFood_Result");

impl AcquireFoodResult {
    /// Food acquired.
    pub const SUCCESS: u8 = 0;
    /// No target could be planned.
    pub const PLANNING_FAILED: u8 = 1;
    /// The arm did not follow.
    pub const MOTION_FAILED: u8 = 2;
    /// Cancelled by the client.
    pub const CANCELED: u8 = 3;
    /// No fresh perception.
    pub const PERCEPTION_FAILED: u8 = 4;
    /// A force or watchdog limit stopped the arm.
    pub const SAFETY_STOP: u8 = 5;
    /// Nothing left to take.
    pub const NO_FOOD: u8 = 6;
}

/// Feedback of `feeding_msgs/action/AcquireFood`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AcquireFoodFeedback {
    /// Current phase.
    pub phase: String,
    /// Live force (N).
    pub force_n: f32,
}
ros_message!(
    AcquireFoodFeedback,
    "feeding_msgs/action/AcquireFood_Feedback"
);
