//! The six skewering actions of the SPANet paper (DESIGN.md §1, "The six actions"): for each,
//! the fork's orientation in the robot base frame, where it starts above the food, the
//! direction it moves in. How hard it presses is the arm controller's phase threshold, the
//! same for every food: the lab code's per-food skewering forces are the simulator's hidden
//! physics (DESIGN.md), never an input of the robot, which cannot know an unseen food.
//!
//! # The fork's frame (`forkTip` in `urdf/jaco_forque.urdf`)
//!
//! The URDF's `forque_fork` link carries four tines, boxes 30 mm long along its z at
//! z = 0.063..0.093 m, spread in a row along its x (at x = -8.1, -2.7, 2.7, 8.1 mm); `forkTip`
//! sits 0.093 m along the same z with no rotation. So in `forkTip`:
//! - **z** ([`TINE_AXIS`]) points out of the tines (from the F/T sensor to the tips);
//! - **x** ([`ROW_AXIS`]) is the direction the tine row spreads along.
//!
//! The MuJoCo bridge measures the same two directions from the geoms (`Sim.fork_axes`: tine =
//! tip minus sensor, row = principal direction of the fork geoms near the tip) and classifies
//! an attempt by the tine's tilt from vertical, `acos(-tine.z)` (VS 0, TV 0.5, TA 1.1 rad,
//! nearest wins), and the roll, the angle between the row and the item's major axis in the
//! table plane (below 45 deg: roll 0, else 90). [`classify`] is that rule in Rust.
//!
//! # The orientation of each action
//!
//! Built as the lab code builds it (ada_feeding's `ConfigMoveAbove`), in the food's flattened
//! frame F (origin at the food, x along the skewering axis projected on the table, z up):
//! `R = Rz(yaw of the axis) · Ry(pi) · Rz(roll) · Rx(tilt)`. `Ry(pi)` points the tines down,
//! `Rz(roll)` turns the tine row to 0 or 90 deg off the axis, and `Rx` tilts the fork about
//! its own x axis (the tine row, which therefore stays level and keeps the roll exact):
//! - **VS**: no tilt, tines straight down;
//! - **TV**: `Rx(+0.5)`, the lab's extra 0.5 rad about the fork's x axis;
//! - **TA**: `Rx(-1.1)`: the lab turns its (bent-tine) fork by `-pi/8` about x; this project's
//!   fork has straight tines and the simulator knows TA by a 1.1 rad tilt from vertical,
//!   so the tilt is 1.1 rad in the lab's direction (the tines lean toward the food from the
//!   side the fork starts on).
//!
//! # Approach
//!
//! VS and TV start with the fork tip [`ActionGeometry::height_above_m`] (0.08 m) straight
//! above the food and move straight down. TA starts at the lab's height `cos45°·h·0.9` above
//! the food, beside it on the side its tines lean away from, and descends toward the food
//! with the lab's slope of 2 (2 m down per metre across, [`ActionGeometry::ta_descent_slope`])
//! on a line through the food point. The lab starts further out (`sin45°·h·0.7` across),
//! which suits its bent tines; with this fork's straight tines that line passes 14 mm beside
//! the food point at its height and ends 9 mm short of it: in the plate benchmark 16 of 41
//! TA tries never touched the food (peak force 0.1-0.8 N), against 2 of 65 VS and TV tries.
//! VS and TV end when the tip is [`ActionGeometry::overshoot_m`] below the food point, TA
//! half as far below it (the force threshold normally stops each earlier).
//!
//! # Variants, and what the arm can reach
//!
//! The axis has no sign: `axis` and `-axis` give the same roll, but TV leans and TA comes from
//! opposite sides ([`Variant::flipped`]). And the simulator only measures the tilt and the
//! heading of the tine row, so a fork leaning *along* its tine row (a turn about the fork's y
//! axis instead of x, [`Lean::AlongRow`]) is the same action to it: the row's heading in the
//! table plane is unchanged. This matters: with the JACO's 60-deg wrist, a fork leaning
//! radially (toward or away from the robot base) by 0.5 rad or more is out of reach over the
//! plate — the wrist runs out at joint 5 = 0 or pi (checked with this crate's IK and with the
//! simulator's own, `Sim.ik`, at (0.45, 0) m, both fail with every seed). For a food whose
//! axis points at the robot, TV90 / TA90 leaning across the row are unreachable, leaning along
//! it they are not. [`plan_candidates`] lists the variants of an action in order of
//! preference — the lab's lean first, flipped, then along the row, flipped — for the
//! controller to take the first its IK reaches. Leaning along the row keeps the action's tilt
//! and roll but is not the lab's motion: for TA the fork then meets the food edge-on rather
//! than with the face of its tines.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::fmt;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// The tine direction in the `forkTip` frame (out of the tines).
pub const TINE_AXIS: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);
/// The tine row's direction in the `forkTip` frame.
pub const ROW_AXIS: Vector3<f64> = Vector3::new(1.0, 0.0, 0.0);

/// Force / torque limits of the lab code (DESIGN.md §1): while moving in free space.
pub const FREE_MOTION_FORCE_N: f64 = 4.0;
/// Torque limit while moving in free space, N m.
pub const FREE_MOTION_TORQUE_NM: f64 = 4.0;
/// Force limit for grabbing food (the lab's "grab" threshold), N.
pub const GRAB_FORCE_N: f64 = 22.0;
/// Torque limit for grabbing food, N m.
pub const GRAB_TORQUE_NM: f64 = 2.0;
/// Force limit once the food is on the fork, N.
pub const FOOD_ON_FORK_FORCE_N: f64 = 50.0;
/// Torque limit once the food is on the fork, N m.
pub const FOOD_ON_FORK_TORQUE_NM: f64 = 2.0;
/// Which way a tilted fork leans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Lean {
    /// The lab's: a turn about the fork's x axis (the tine row), the row stays level and the
    /// tines lean across it.
    AcrossRow,
    /// A turn about the fork's y axis: the tines lean along the row (the row's heading in the
    /// table plane is unchanged, so tilt and roll are the same).
    AlongRow,
}

/// How an action is carried out: the lean and the sign of the axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variant {
    /// Which way the fork leans (no effect on VS).
    pub lean: Lean,
    /// Use `-axis`: TV leans and TA comes from the other side; VS turns by a half turn.
    pub flipped: bool,
}

impl Variant {
    /// The lab code's: lean across the row, axis as given.
    pub const LAB: Variant = Variant {
        lean: Lean::AcrossRow,
        flipped: false,
    };

    /// The variants of a style in order of preference (VS: 2, TV and TA: 4).
    pub fn all_for(style: Style) -> Vec<Variant> {
        let leans: &[Lean] = match style {
            Style::Vs => &[Lean::AcrossRow],
            Style::Tv | Style::Ta => &[Lean::AcrossRow, Lean::AlongRow],
        };
        leans
            .iter()
            .flat_map(|&lean| [false, true].map(|flipped| Variant { lean, flipped }))
            .collect()
    }
}

impl Default for Variant {
    fn default() -> Self {
        Self::LAB
    }
}

/// The three ways in: vertical skewer, tilted-vertical, tilted-angled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Style {
    /// Vertical skewer: handle vertical, straight down.
    Vs,
    /// Tilted-vertical: fork tilted 0.5 rad, straight down.
    Tv,
    /// Tilted-angled: tines nearly horizontal, diagonal approach.
    Ta,
}

impl Style {
    /// "VS", "TV" or "TA".
    pub fn name(self) -> &'static str {
        match self {
            Style::Vs => "VS",
            Style::Tv => "TV",
            Style::Ta => "TA",
        }
    }

    /// The tilt of the tines from vertical by which the simulator knows this style, rad.
    pub fn nominal_tilt_rad(self) -> f64 {
        match self {
            Style::Vs => 0.0,
            Style::Tv => 0.5,
            Style::Ta => 1.1,
        }
    }
}

/// One of the six actions, numbered as `feeding_msgs/AcquisitionTarget`'s constants and
/// SPANet's outputs: VS0, VS90, TV0, TV90, TA0, TA90.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    /// Vertical skewer, tine row along the axis.
    Vs0 = 0,
    /// Vertical skewer, tine row across the axis.
    Vs90 = 1,
    /// Tilted-vertical, roll 0.
    Tv0 = 2,
    /// Tilted-vertical, roll 90.
    Tv90 = 3,
    /// Tilted-angled, roll 0.
    Ta0 = 4,
    /// Tilted-angled, roll 90.
    Ta90 = 5,
}

impl Action {
    /// All six, in index order.
    pub const ALL: [Action; 6] = [
        Action::Vs0,
        Action::Vs90,
        Action::Tv0,
        Action::Tv90,
        Action::Ta0,
        Action::Ta90,
    ];

    /// The action with this index (0..5), as in `AcquisitionTarget.action`.
    pub fn from_index(index: u8) -> Option<Action> {
        Self::ALL.get(index as usize).copied()
    }

    /// The index 0..5 (`AcquisitionTarget` constant, SPANet output position).
    pub fn index(self) -> u8 {
        self as u8
    }

    /// VS, TV or TA.
    pub fn style(self) -> Style {
        match self {
            Action::Vs0 | Action::Vs90 => Style::Vs,
            Action::Tv0 | Action::Tv90 => Style::Tv,
            Action::Ta0 | Action::Ta90 => Style::Ta,
        }
    }

    /// The tine row's angle against the skewering axis: 0 or pi/2.
    pub fn roll_rad(self) -> f64 {
        match self {
            Action::Vs0 | Action::Tv0 | Action::Ta0 => 0.0,
            Action::Vs90 | Action::Tv90 | Action::Ta90 => FRAC_PI_2,
        }
    }

    /// "VS0" .. "TA90".
    pub fn name(self) -> &'static str {
        ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"][self as usize]
    }

    /// The action of this name ("VS0" .. "TA90", case-insensitive).
    pub fn from_name(name: &str) -> Option<Action> {
        Self::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(name.trim()))
    }

    /// The action of a style and a roll (0 or 90 deg).
    pub fn of(style: Style, roll_90: bool) -> Action {
        match (style, roll_90) {
            (Style::Vs, false) => Action::Vs0,
            (Style::Vs, true) => Action::Vs90,
            (Style::Tv, false) => Action::Tv0,
            (Style::Tv, true) => Action::Tv90,
            (Style::Ta, false) => Action::Ta0,
            (Style::Ta, true) => Action::Ta90,
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The geometry of the actions; the defaults are the lab code's figures (DESIGN.md §1) and
/// the simulator's tilts.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionGeometry {
    /// Fork tip height above the food at the start of VS / TV (and the `h` of TA's offset), m.
    pub height_above_m: f64,
    /// TV's tilt about the fork's x axis, rad.
    pub tv_tilt_rad: f64,
    /// TA's tilt of the tines from vertical, rad.
    pub ta_tilt_rad: f64,
    /// TA's offset angle (the lab's 45 deg), rad.
    pub ta_offset_angle_rad: f64,
    /// TA's vertical offset factor (the lab's 0.9).
    pub ta_offset_vertical: f64,
    /// TA's descent: metres down per metre across (the lab's slope of -2 in z).
    pub ta_descent_slope: f64,
    /// How far below the food point the VS and TV approach paths end, m.
    pub overshoot_m: f64,
}

impl Default for ActionGeometry {
    fn default() -> Self {
        Self {
            height_above_m: 0.08,
            tv_tilt_rad: 0.5,
            ta_tilt_rad: 1.1,
            ta_offset_angle_rad: FRAC_PI_4,
            ta_offset_vertical: 0.9,
            ta_descent_slope: 2.0,
            overshoot_m: 0.01,
        }
    }
}

/// Why an action cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    /// The skewering axis is (nearly) vertical or zero: no direction in the table plane.
    #[error("the skewering axis {0:?} has no direction in the table plane")]
    AxisNotInTablePlane([f64; 3]),
    /// The food pose or the axis has a NaN or infinite component.
    #[error("the food pose is not finite")]
    NotFinite,
    /// A geometry parameter is out of range.
    #[error("invalid action geometry: {0}")]
    InvalidGeometry(String),
}

impl ActionGeometry {
    fn check(&self) -> Result<(), ActionError> {
        let values = [
            ("height_above_m", self.height_above_m, false),
            ("tv_tilt_rad", self.tv_tilt_rad, true),
            ("ta_tilt_rad", self.ta_tilt_rad, true),
            ("ta_offset_angle_rad", self.ta_offset_angle_rad, true),
            ("ta_offset_vertical", self.ta_offset_vertical, false),
            ("ta_descent_slope", self.ta_descent_slope, false),
            ("overshoot_m", self.overshoot_m, true),
        ];
        for (name, v, zero_ok) in values {
            if !v.is_finite() || v < 0.0 || (v == 0.0 && !zero_ok) {
                return Err(ActionError::InvalidGeometry(format!(
                    "{name} must be finite and {}, got {v}",
                    if zero_ok { "non-negative" } else { "positive" }
                )));
            }
        }
        if self.tv_tilt_rad >= FRAC_PI_2 || self.ta_tilt_rad >= FRAC_PI_2 {
            return Err(ActionError::InvalidGeometry(
                "tilts must stay below pi/2 (tines pointing down)".to_string(),
            ));
        }
        Ok(())
    }

    /// The tilt about the fork's x axis of a style, signed as the lab's code turns it.
    fn signed_tilt(&self, style: Style) -> f64 {
        match style {
            Style::Vs => 0.0,
            Style::Tv => self.tv_tilt_rad,
            Style::Ta => -self.ta_tilt_rad,
        }
    }
}

/// The skewering axis's direction in the table plane (base frame, z up), unit length.
pub fn table_axis(axis: &Vector3<f64>) -> Result<Unit<Vector3<f64>>, ActionError> {
    if !axis.iter().all(|v| v.is_finite()) {
        return Err(ActionError::NotFinite);
    }
    let flat = Vector3::new(axis.x, axis.y, 0.0);
    if flat.norm() < 1e-6 || flat.norm() < 0.05 * axis.norm() {
        return Err(ActionError::AxisNotInTablePlane([axis.x, axis.y, axis.z]));
    }
    Ok(Unit::new_normalize(flat))
}

/// The `forkTip` orientation in the base frame for `action` on a food whose skewering axis
/// is `axis` (base frame; only its direction in the table plane counts).
/// (The lab's variant, [`Variant::LAB`].)
pub fn fork_orientation(
    action: Action,
    axis: &Vector3<f64>,
    geometry: &ActionGeometry,
) -> Result<UnitQuaternion<f64>, ActionError> {
    fork_orientation_variant(action, axis, geometry, Variant::LAB)
}

/// [`fork_orientation`] for a given [`Variant`].
pub fn fork_orientation_variant(
    action: Action,
    axis: &Vector3<f64>,
    geometry: &ActionGeometry,
    variant: Variant,
) -> Result<UnitQuaternion<f64>, ActionError> {
    geometry.check()?;
    let flat = table_axis(axis)?;
    Ok(orientation_in_flat_frame(
        action,
        yaw(&flat, variant),
        geometry,
        variant,
    ))
}

fn yaw(flat: &Unit<Vector3<f64>>, variant: Variant) -> f64 {
    flat.y.atan2(flat.x) + if variant.flipped { PI } else { 0.0 }
}

fn orientation_in_flat_frame(
    action: Action,
    yaw: f64,
    g: &ActionGeometry,
    variant: Variant,
) -> UnitQuaternion<f64> {
    let tilt_axis = match variant.lean {
        Lean::AcrossRow => Vector3::x_axis(),
        Lean::AlongRow => Vector3::y_axis(),
    };
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), action.roll_rad())
        * UnitQuaternion::from_axis_angle(&tilt_axis, g.signed_tilt(action.style()))
}

/// Everything the controller needs to run one action on one food, in the robot base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionPlan {
    /// The action.
    pub action: Action,
    /// How it is carried out.
    pub variant: Variant,
    /// The food's flattened frame: at the food's centre, x along the skewering axis in the
    /// table plane, z up.
    pub food: Isometry3<f64>,
    /// `forkTip`'s orientation for the whole approach.
    pub fork_rotation: UnitQuaternion<f64>,
    /// `forkTip`'s pose where the approach starts (above / beside the food).
    pub start: Isometry3<f64>,
    /// The direction the fork tip moves in from `start`, unit.
    pub approach_direction: Unit<Vector3<f64>>,
    /// Length of the approach, m: it ends `overshoot_m` below the food's centre.
    pub approach_length_m: f64,
    /// `forkTip`'s pose at the end of the approach.
    pub end: Isometry3<f64>,
}

/// Plans `action` on a food at `food_pose` (base frame; x along the skewering axis, as
/// `FoodItem.pose` gives it once moved to the base frame), the lab's way ([`Variant::LAB`]).
pub fn plan_action(
    action: Action,
    food_pose: &Isometry3<f64>,
    geometry: &ActionGeometry,
) -> Result<ActionPlan, ActionError> {
    plan_action_variant(action, food_pose, geometry, Variant::LAB)
}

/// Every variant of `action` on the food, in order of preference ([`Variant::all_for`]): the
/// controller takes the first whose start and approach its IK reaches.
pub fn plan_candidates(
    action: Action,
    food_pose: &Isometry3<f64>,
    geometry: &ActionGeometry,
) -> Result<Vec<ActionPlan>, ActionError> {
    Variant::all_for(action.style())
        .into_iter()
        .map(|v| plan_action_variant(action, food_pose, geometry, v))
        .collect()
}

/// [`plan_action`] for a given [`Variant`]. TA starts `cos45°·h·0.9` above the food, on
/// the side its tines lean away from, on the descent line through the food point.
pub fn plan_action_variant(
    action: Action,
    food_pose: &Isometry3<f64>,
    geometry: &ActionGeometry,
    variant: Variant,
) -> Result<ActionPlan, ActionError> {
    geometry.check()?;
    let p = food_pose.translation.vector;
    if !p.iter().all(|v| v.is_finite()) || !food_pose.rotation.coords.iter().all(|v| v.is_finite())
    {
        return Err(ActionError::NotFinite);
    }
    let axis = food_pose.rotation * Vector3::x();
    let flat = table_axis(&axis)?;
    let food = Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw(&flat, Variant::LAB)),
    );
    let rotation = orientation_in_flat_frame(action, yaw(&flat, variant), geometry, variant);
    let h = geometry.height_above_m;
    let (offset, direction) = match action.style() {
        Style::Vs | Style::Tv => (Vector3::new(0.0, 0.0, h), -Vector3::z()),
        Style::Ta => {
            let c = geometry.ta_offset_angle_rad.cos();
            let tine = rotation * TINE_AXIS;
            // Toward the food: the way the tines lean (non-zero: the TA tilt is > 0 and < pi/2).
            let toward = Vector3::new(tine.x, tine.y, 0.0)
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::x);
            // Beside the food by the start height over the slope: the descent passes
            // through the food point.
            let up = c * h * geometry.ta_offset_vertical;
            let offset = -toward * (up / geometry.ta_descent_slope) + Vector3::z() * up;
            (offset, toward - Vector3::z() * geometry.ta_descent_slope)
        }
    };
    let direction = Unit::new_normalize(direction);
    let start_point = Point3::from(p + offset);
    // VS and TV go on past the food point (the tine tips meet the plate under a thin
    // food and the phase threshold ends the skewer); TA half as far: its tines lie 63 deg
    // from vertical. In the plate benchmark, 1 cm past the food point ended 3 of 20
    // random-action sessions (95 N while skewering, 2.1 Nm while lifting, an arm held up
    // with 0.6 N on the sensor, all TA); ending at the food point, 14 of 16 TA tries never
    // touched the food; 5 mm: on the same 4 plates no fault and 2 of 15 without contact.
    let drop = match action.style() {
        Style::Vs | Style::Tv => offset.z + geometry.overshoot_m,
        Style::Ta => offset.z + geometry.overshoot_m / 2.0,
    };
    let length = drop / -direction.z;
    let end_point = start_point + direction.into_inner() * length;
    Ok(ActionPlan {
        action,
        variant,
        food,
        fork_rotation: rotation,
        start: Isometry3::from_parts(start_point.coords.into(), rotation),
        approach_direction: direction,
        approach_length_m: length,
        end: Isometry3::from_parts(end_point.coords.into(), rotation),
    })
}

/// How the simulator would read a fork orientation against a food axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForkReading {
    /// The nearest action.
    pub action: Action,
    /// Tilt of the tines from vertical, `acos(-tine.z)`, rad.
    pub tilt_rad: f64,
    /// Angle between the tine row and the axis in the table plane, 0..90 deg.
    pub roll_deg: f64,
}

/// The MuJoCo bridge's classification (`Sim.classify`) of a `forkTip` orientation against a
/// food axis (both in the base frame, z up): nearest nominal tilt, roll below 45 deg -> 0.
pub fn classify(fork_rotation: &UnitQuaternion<f64>, axis: &Vector3<f64>) -> ForkReading {
    let tine = fork_rotation * TINE_AXIS;
    let row = fork_rotation * ROW_AXIS;
    let row = row - tine * row.dot(&tine);
    let tilt = (-tine.z).clamp(-1.0, 1.0).acos();
    let style = [Style::Vs, Style::Tv, Style::Ta]
        .into_iter()
        .min_by(|a, b| {
            (a.nominal_tilt_rad() - tilt)
                .abs()
                .total_cmp(&(b.nominal_tilt_rad() - tilt).abs())
        })
        .unwrap_or(Style::Vs);
    let (a, b) = (
        nalgebra::Vector2::new(axis.x, axis.y),
        nalgebra::Vector2::new(row.x, row.y),
    );
    let roll = if a.norm() < 1e-6 || b.norm() < 1e-6 {
        0.0
    } else {
        (a.dot(&b).abs() / (a.norm() * b.norm()))
            .clamp(0.0, 1.0)
            .acos()
            .to_degrees()
    };
    ForkReading {
        action: Action::of(style, roll >= 45.0),
        tilt_rad: tilt,
        roll_deg: roll,
    }
}

/// Normalises a food label: lower case, spaces and dashes to `_`; the dataset's short names
/// `pepper` and `tomato` become `bell_pepper` and `cherry_tomato`.
pub fn normalise_food(label: &str) -> String {
    let key: String = label
        .trim()
        .to_lowercase()
        .chars()
        .map(|c| if c == ' ' || c == '-' { '_' } else { c })
        .collect();
    match key.as_str() {
        "pepper" => "bell_pepper".to_string(),
        "tomato" => "cherry_tomato".to_string(),
        _ => key,
    }
}
