//! One AcquireFood attempt as a closed-loop state machine, free of DDS: a thin ROS shell
//! feeds it joint states and wrench samples, calls [`Controller::tick`] at the control rate
//! (100 Hz or faster) and [`Controller::on_wrench`] on every wrench sample, sends the
//! returned joint trajectories, taring requests, feedback and result. Times are
//! nanoseconds on the shell's clock (injectable: tests and replays are deterministic).
//!
//! # Driving it
//!
//! - While idle too, pass every wrench sample to [`Controller::on_wrench`] (a start needs a
//!   fresh, live wrench) and send whatever it returns at once: that is how a stop goes out
//!   on the very sample that calls for it. Samples may instead be batched into
//!   [`TickInput::wrench`]; each sample goes to exactly one of the two.
//! - [`Controller::start`] with a [`Target`] (the selector's choice, e.g.
//!   [`Target::from_acquisition_target`]) and the latest joint state; a refusal
//!   ([`StartError::status`]) sends nothing.
//! - [`Controller::tick`] every control period with the latest joint state (chain order,
//!   `Chain::positions_from_named`) and the cancel flag; send [`Output::commands`] in
//!   order, publish [`Output::feedback`], tare on [`Output::tare_request`] and answer with
//!   [`Controller::tare_done`]; [`Output::done`] ends the goal.
//!
//! # Phases
//!
//! 1. `taring`: the controller asks the shell to tare the F/T sensor
//!    ([`Output::tare_request`]); the shell answers with [`Controller::tare_done`].
//! 2. `moving_above`: a joint-space move to the IK solution of the plan's start pose (0.08 m
//!    above the food for VS / TV), timed from the largest joint move at a fraction of the
//!    URDF speed limits and a tip speed cap; then the arm rests `settle_s` and the wrench is
//!    averaged over `baseline_s`: that mean is subtracted from every later sample. (The tare
//!    was taken in another orientation: the forque's own weight, seen by the sensor from the
//!    new orientation, is not contact and not food.)
//! 3. `approaching` / `skewering`: one Cartesian straight line from the start pose to the
//!    plan's end (`Chain::cartesian_path`), sent as one trajectory at `approach_speed_m_s`.
//!    It is `approaching` (free-space force limit, 4 N) until the force exceeds
//!    `contact_force_n` or the tip comes within `skewer_zone_m` of the food's centre height,
//!    then `skewering` (limit: the hard ceiling, 40 N / 4 Nm). Skewering ends, as the paper's
//!    controller does, "until a certain force threshold is met or the trajectory has
//!    ended": when the force reaches `skewer_force_n` or the torque `skewer_torque_nm` (the
//!    food resists, or the tines met the plate under it; the stop is sent from
//!    [`Controller::on_wrench`], on that very sample) or at the end of the path. That is
//!    the normal end of a skewer, not a stop: the arm holds, lifts and the weight decides.
//!    The thresholds are phase figures, the same for every food: nothing about how the arm
//!    acquires an item depends on its class label (an unseen food has none; the label is
//!    only carried into the trial for logs).
//! 4. `lifting`: straight up `lift_height_m` at `lift_speed_m_s`.
//! 5. `checking`: the arm holds for `check_s`; the mean wrench over the last
//!    `weigh_window_s` against the baseline, projected on gravity in the sensor frame, is the
//!    weight on the fork. Food on fork when it is at least `food_weight_threshold_n`.
//!
//! # Stops
//!
//! Never an empty trajectory: a stop is a one-point trajectory at the measured joint values,
//! reached `hold_s` after receipt. A safety stop (force or torque over the phase's limit,
//! wrench silent or frozen, joint states stale) ends the goal with `SAFETY_STOP`, a cancel
//! with `CANCELED`; after the hold the arm backs away straight up `back_away_m` slowly,
//! unless the wrench is silent, frozen or not finite (moving without force sensing is
//! unsafe: hold only). A motion that does not arrive in time ends with `MOTION_FAILED`
//! (hold only), except the skewer: a fork stopped short of its end under the force
//! threshold (food pinned against the rim) has ended the skewer there, and lifts. A plan
//! that would leave the workspace box or break a joint limit is `PLANNING_FAILED` and
//! never sent.
//!
//! A completed attempt ends with `SUCCESS` whether or not food is on the fork
//! ([`Outcome::food_on_fork`] says which; the AcquireFood result has no "missed" status),
//! and carries the [`AcquisitionTrial`] to publish ([`Outcome::trial`]).

use crate::command::{Command, CommandGate, GateError, Reach};
use feeding_acquisition::actions::{plan_candidates, Action, ActionGeometry};
use feeding_acquisition::frames::pose_to_isometry;
use feeding_acquisition::ActionPlan;
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{AcquireFoodResult, AcquisitionTarget, AcquisitionTrial};
use feeding_msgs::trajectory_msgs::JointTrajectory;
use feeding_robot_model::{CartesianPathOptions, Chain, IkOptions, LimitPolicy, ModelError};
use nalgebra::{Isometry3, Translation3, Vector3};

use crate::safety::{Phase, SafetyConfig, SafetyMonitor, StopReason};
use crate::trajectory::{joint_delta, timed_path, Timing, TrajectoryError};

/// A box in the robot base frame (m): every target pose's tip must lie inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceBounds {
    /// Smallest x, y, z.
    pub min: [f64; 3],
    /// Largest x, y, z.
    pub max: [f64; 3],
}

impl WorkspaceBounds {
    /// Whether `p` is inside (bounds included).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

impl Default for WorkspaceBounds {
    /// Around the simulator's default plate (centre (0.45, 0) m on the table, z = 0, radius
    /// 0.11 m): 0.2 m either way in x and y, from the table top to 0.45 m above it.
    fn default() -> Self {
        Self {
            min: [0.25, -0.2, 0.0],
            max: [0.65, 0.2, 0.45],
        }
    }
}

/// The controller's settings (ROS parameters in the shell).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The actions' geometry (`height_above_m`: the start 0.08 m above the food), used by
    /// [`Target::from_acquisition_target`].
    pub geometry: ActionGeometry,
    /// Tip speed cap of the free-space move above the food, m/s.
    pub free_speed_m_s: f64,
    /// Tip speed of the approach and skewer, m/s.
    pub approach_speed_m_s: f64,
    /// Tip speed of the lift, m/s.
    pub lift_speed_m_s: f64,
    /// Tip speed of the back-away after a stop, m/s.
    pub back_away_speed_m_s: f64,
    /// Time from rest to full speed (and back) of every move, s.
    pub ramp_s: f64,
    /// Largest joint speed as a fraction of the URDF limit.
    pub joint_speed_fraction: f64,
    /// How far the lift goes up, m.
    pub lift_height_m: f64,
    /// How far the arm backs away upward after a stop or cancel, m.
    pub back_away_m: f64,
    /// Rest after arriving before the wrench is averaged (baseline, weighing), s.
    pub settle_s: f64,
    /// Averaging time of the baseline above the food, s.
    pub baseline_s: f64,
    /// Holding time after the lift (the paper: the food must stay on for 5 s), s.
    pub check_s: f64,
    /// After the check, move back to the joint values the goal started at.
    pub return_to_start: bool,
    /// Averaging window at the end of the check, s.
    pub weigh_window_s: f64,
    /// Weight change (N) from which food is on the fork. A skewered item weighs 5..20 g
    /// (0.049..0.196 N); 0.025 N is half the lightest; the sensor noise (0.03 N per axis in
    /// the simulator, like the Nano25's) averaged over 1 s at 50 Hz and the 0.5 s baseline
    /// leaves about 0.007 N, so both a false "food" and a missed 5 g item are > 3 sigma.
    pub food_weight_threshold_n: f64,
    /// Force that marks contact (approaching -> skewering), N.
    pub contact_force_n: f64,
    /// Force at which the skewer ends (hold, lift, weigh), N: the phase threshold, the same
    /// for every food (above the lab's 22 N grab force, below the 40 N ceiling).
    pub skewer_force_n: f64,
    /// Torque at which the skewer ends, N m (the lab's 2 Nm; the ceiling is 4 Nm).
    pub skewer_torque_nm: f64,
    /// Height above the food's centre below which the approach is skewering, m.
    pub skewer_zone_m: f64,
    /// What to do with a planned point outside the URDF's limits.
    pub limit_policy: LimitPolicy,
    /// Box the target poses must stay in.
    pub workspace: WorkspaceBounds,
    /// The shell's control period, ns.
    pub control_period_ns: u64,
    /// Time to reach a hold point (a stop), s; at least one control period.
    pub hold_s: f64,
    /// Joint states older than this stop the arm (and refuse a start), ns.
    pub joint_state_timeout_ns: u64,
    /// Perception older than this refuses a start, ns.
    pub perception_max_age_ns: u64,
    /// Longest wait for the tare, ns.
    pub tare_timeout_ns: u64,
    /// Largest joint error at which a move has arrived, rad.
    pub arrival_tolerance_rad: f64,
    /// How late a move may arrive before it failed, s.
    pub motion_timeout_s: f64,
    /// Feedback period, ns.
    pub feedback_period_ns: u64,
    /// IK settings (start pose).
    pub ik: IkOptions,
    /// Cartesian path settings.
    pub path: CartesianPathOptions,
    /// Joint step between waypoints of the joint-space move, rad.
    pub joint_move_step_rad: f64,
    /// How far the joint-space move's tip may dip below its lower end, m.
    pub max_dip_m: f64,
    /// The safety monitor.
    pub safety: SafetyConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            geometry: ActionGeometry::default(),
            free_speed_m_s: 0.10,
            approach_speed_m_s: 0.05,
            lift_speed_m_s: 0.05,
            back_away_speed_m_s: 0.02,
            ramp_s: 0.3,
            joint_speed_fraction: 0.5,
            lift_height_m: 0.08,
            back_away_m: 0.04,
            settle_s: 0.3,
            baseline_s: 0.5,
            check_s: 5.0,
            return_to_start: true,
            weigh_window_s: 1.0,
            food_weight_threshold_n: 0.025,
            contact_force_n: 1.0,
            skewer_force_n: 25.0,
            skewer_torque_nm: 2.0,
            skewer_zone_m: 0.03,
            limit_policy: LimitPolicy::Error,
            workspace: WorkspaceBounds::default(),
            control_period_ns: 10_000_000,
            hold_s: 0.05,
            joint_state_timeout_ns: 100_000_000,
            perception_max_age_ns: 1_000_000_000,
            tare_timeout_ns: 3_000_000_000,
            arrival_tolerance_rad: 0.02,
            motion_timeout_s: 2.0,
            feedback_period_ns: 100_000_000,
            ik: IkOptions::default(),
            path: CartesianPathOptions::default(),
            joint_move_step_rad: 0.05,
            max_dip_m: 0.02,
            safety: SafetyConfig::default(),
        }
    }
}

/// What to acquire: the action's plans (in order of preference, e.g. from
/// `plan_candidates`; the first the arm reaches is taken) and the item.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Plans of one action on one food, preferred first.
    pub candidates: Vec<ActionPlan>,
    /// The item's id.
    pub item_id: String,
    /// The food's label.
    pub food: String,
    /// `FoodItem` environment constant.
    pub environment: u8,
    /// SPANet's predicted success.
    pub expected_success: f64,
    /// A gentler skewering force for this goal, N (None: the configured phase threshold;
    /// a goal may ask for less than `ControllerConfig::skewer_force_n`, never more).
    pub skewer_force_n: Option<f64>,
    /// The stamp of the camera frame the target comes from, ns.
    pub perception_stamp_ns: u64,
}

/// Why a selector's `AcquisitionTarget` cannot be a [`Target`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetError {
    /// The action index is not one of the six.
    #[error("action index {0} is not 0..5")]
    Action(u8),
    /// The food pose is not a pose (non-finite, or not a rotation).
    #[error(transparent)]
    Pose(#[from] feeding_acquisition::frames::FrameError),
    /// No plan can be made for the action at that pose.
    #[error(transparent)]
    Plan(#[from] feeding_acquisition::actions::ActionError),
}

/// The tolerances of a lift's straight line when the path's own cannot be met
/// ([`Controller::lift_plan`]).
pub struct LiftTolerance {
    /// Largest tip position error of a waypoint, m.
    pub position_m: f64,
    /// Largest tip orientation error of a waypoint, rad.
    pub orientation_rad: f64,
    /// Iteration cap of a waypoint's IK.
    pub max_iterations: usize,
}

/// 1 mm and 20 mrad (1.1°) off the straight line up, 200 iterations a waypoint.
pub const LIFT_TOLERANCE: LiftTolerance = LiftTolerance {
    position_m: 1e-3,
    orientation_rad: 0.02,
    max_iterations: 200,
};

/// Why a move cannot be planned (the attempt then stops, or the plan is not chosen).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MoveError {
    /// Forward kinematics or the Cartesian path failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The Cartesian path cannot be made (IK, joint jumps).
    #[error(transparent)]
    Path(#[from] feeding_robot_model::IkError),
    /// A joint move would take the tip down towards the table.
    #[error("the tip would dip to z = {z:.3} m (floor {floor:.3} m) on the way")]
    Dip {
        /// The lowest tip height on the way, m.
        z: f64,
        /// The floor, m.
        floor: f64,
    },
    /// The move's end is outside the workspace box.
    #[error("target ({x:.3}, {y:.3}, {z:.3}) m is outside the workspace")]
    Workspace {
        /// Base frame, m.
        x: f64,
        /// Base frame, m.
        y: f64,
        /// Base frame, m.
        z: f64,
    },
    /// Timing the path failed.
    #[error(transparent)]
    Timing(#[from] TrajectoryError),
    /// The gate refused the command.
    #[error(transparent)]
    Gate(#[from] GateError),
}

impl Target {
    /// A target from the selector's `AcquisitionTarget` (food pose in the base frame): the
    /// plans are every variant of its action ([`plan_candidates`]).
    pub fn from_acquisition_target(
        msg: &AcquisitionTarget,
        food: &str,
        environment: u8,
        geometry: &ActionGeometry,
    ) -> Result<Target, TargetError> {
        let action = Action::from_index(msg.action).ok_or(TargetError::Action(msg.action))?;
        let pose = pose_to_isometry(&msg.food_pose)?;
        let candidates = plan_candidates(action, &pose, geometry)?;
        let force = f64::from(msg.skewer_force_n);
        Ok(Target {
            candidates,
            item_id: msg.item_id.clone(),
            food: food.to_string(),
            environment,
            expected_success: f64::from(msg.expected_success),
            skewer_force_n: (force.is_finite() && force > 0.0).then_some(force),
            perception_stamp_ns: msg.header.stamp.to_nanos().max(0) as u64,
        })
    }
}

/// A joint state in the chain's joint order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointStateSample {
    /// When it was measured, ns.
    pub stamp_ns: u64,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s (may be empty).
    pub velocity: Vec<f64>,
}

/// One tared wrench sample (force N, torque Nm, sensor frame) and when it arrived, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchSample {
    /// Arrival time, ns.
    pub stamp_ns: u64,
    /// fx, fy, fz, tx, ty, tz.
    pub wrench: [f64; 6],
}

/// What the shell gives a tick.
#[derive(Debug, Clone, Copy, Default)]
pub struct TickInput<'a> {
    /// The latest joint state, if one arrived since the last tick (the last one is kept).
    pub joint_state: Option<&'a JointStateSample>,
    /// Wrench samples since the last tick that were not given to
    /// [`Controller::on_wrench`] (each sample goes to exactly one of the two).
    pub wrench: &'a [WrenchSample],
    /// The client asked to cancel the goal.
    pub cancel_requested: bool,
}

/// AcquireFood feedback.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    /// The phase's name.
    pub phase: &'static str,
    /// The live force (against the baseline), N.
    pub force_n: f64,
}

/// How a goal ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// An `AcquireFoodResult` status constant.
    pub status: u8,
    /// Whether food is on the fork (only measured by a completed attempt).
    pub food_on_fork: bool,
    /// The weight measured on the fork, N (None: no check was made).
    pub weight_n: Option<f64>,
    /// Peak force from the approach to the end of the lift, N.
    pub peak_force_n: f64,
    /// Why it ended (empty for a success).
    pub reason: String,
    /// The item.
    pub item_id: String,
    /// The action.
    pub action: Action,
    /// The trial to publish (`AcquisitionTrial`): set when the attempt was carried out to
    /// the end (the fork went into the food and the weight was checked).
    pub trial: Option<AcquisitionTrial>,
}

/// What a tick (or a wrench sample) asks the shell to do.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Output {
    /// Trajectories to send, in order (each replaces the one before).
    pub commands: Vec<Command>,
    /// Feedback to publish.
    pub feedback: Option<Feedback>,
    /// The goal is over.
    pub done: Option<Outcome>,
    /// Tare the F/T sensor, then call [`Controller::tare_done`].
    pub tare_request: bool,
}

/// Why a goal cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StartError {
    /// A goal is running.
    #[error("a goal is already running")]
    Busy,
    /// The joint state has the wrong length or a NaN.
    #[error("unusable joint state: {0}")]
    BadJointState(String),
    /// The joint state is too old.
    #[error("joint state is {age_ms:.0} ms old (limit {limit_ms:.0} ms)")]
    StaleJointState {
        /// Its age.
        age_ms: f64,
        /// The limit.
        limit_ms: f64,
    },
    /// No fresh, live wrench.
    #[error("wrench: {0}")]
    Wrench(StopReason),
    /// The target comes from a camera frame too old (or from the future).
    #[error("perception is {age_ms:.0} ms old (limit {limit_ms:.0} ms)")]
    StalePerception {
        /// Its age (negative: from the future).
        age_ms: f64,
        /// The limit.
        limit_ms: f64,
    },
    /// No candidate plan is feasible.
    #[error("planning failed: {0}")]
    Planning(String),
}

impl StartError {
    /// The AcquireFood result status for this refusal.
    pub fn status(&self) -> u8 {
        match self {
            StartError::StalePerception { .. } => AcquireFoodResult::PERCEPTION_FAILED,
            StartError::Planning(_) => AcquireFoodResult::PLANNING_FAILED,
            StartError::Busy => AcquireFoodResult::MOTION_FAILED,
            StartError::BadJointState(_)
            | StartError::StaleJointState { .. }
            | StartError::Wrench(_) => AcquireFoodResult::SAFETY_STOP,
        }
    }
}

/// A move under way.
#[derive(Debug, Clone, PartialEq)]
struct Motion {
    final_q: Vec<f64>,
    end_ns: u64,
    deadline_ns: u64,
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Idle,
    Taring {
        requested: bool,
        result: Option<bool>,
        since_ns: u64,
    },
    MovingAbove(Motion),
    Settling {
        since_ns: u64,
    },
    Approaching(Motion),
    Skewering(Motion),
    SkewerStopped,
    Lifting(Motion),
    Checking {
        since_ns: u64,
    },
    Returning(Motion),
    Stopping {
        since_ns: u64,
        status: u8,
        reason: String,
        back_away: bool,
    },
    BackingAway {
        motion: Motion,
        status: u8,
        reason: String,
    },
}

/// The goal in progress.
#[derive(Debug, Clone)]
struct Attempt {
    target: Target,
    plan: ActionPlan,
    q_above: Vec<f64>,
    q_start: Vec<f64>,
    skewer_force_n: f64,
    peak_force_n: f64,
    weight_n: Option<f64>,
}

/// A command as sent, to know where the arm should be.
#[derive(Debug, Clone, PartialEq)]
struct SentCommand {
    at_ns: u64,
    q_start: Vec<f64>,
    points: Vec<(f64, Vec<f64>)>,
}

/// A running mean of wrench samples.
#[derive(Debug, Clone, Copy, Default)]
struct Mean {
    sum: [f64; 6],
    n: usize,
}

impl Mean {
    fn add(&mut self, w: &[f64; 6]) {
        for (s, v) in self.sum.iter_mut().zip(w) {
            *s += v;
        }
        self.n += 1;
    }
    fn get(&self) -> Option<[f64; 6]> {
        (self.n > 0).then(|| self.sum.map(|s| s / self.n as f64))
    }
}

/// The AcquireFood controller (one goal at a time).
#[derive(Debug, Clone)]
pub struct Controller {
    chain: Chain,
    /// Every command goes through it ([`crate::command`]).
    gate: CommandGate,
    cfg: ControllerConfig,
    monitor: SafetyMonitor,
    state: State,
    attempt: Option<Attempt>,
    joint: Option<JointStateSample>,
    baseline: [f64; 6],
    force_n: f64,
    mean: Mean,
    last_feedback: Option<(u64, Phase)>,
    /// The last command sent.
    last_cmd: Option<SentCommand>,
    /// Fork tip height at the last joint state, m.
    tip_z: f64,
}

fn secs_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9) as u64
    } else {
        0
    }
}

fn norm3(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Whether a stop reason means the force sensing is gone (no back-away then).
fn sensor_lost(r: &StopReason) -> bool {
    matches!(
        r,
        StopReason::WrenchSilent { .. }
            | StopReason::WrenchFrozen { .. }
            | StopReason::NotFinite(_)
            | StopReason::NoWrench
    )
}

impl Controller {
    /// A controller for `chain` (base -> `forkTip` of `urdf/jaco_forque.urdf`).
    pub fn new(chain: Chain, cfg: ControllerConfig) -> Self {
        Self {
            monitor: SafetyMonitor::new(cfg.safety.clone()),
            gate: CommandGate::new(chain.clone(), cfg.workspace),
            chain,
            cfg,
            state: State::Idle,
            attempt: None,
            joint: None,
            baseline: [0.0; 6],
            force_n: 0.0,
            mean: Mean::default(),
            last_feedback: None,
            last_cmd: None,
            tip_z: f64::INFINITY,
        }
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The kinematic chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The safety monitor (read only).
    pub fn monitor(&self) -> &SafetyMonitor {
        &self.monitor
    }

    /// Whether a goal is running.
    pub fn is_active(&self) -> bool {
        self.state != State::Idle
    }

    /// The current phase (as the feedback names it: [`Phase::name`]).
    pub fn phase(&self) -> Phase {
        match &self.state {
            State::Idle => Phase::Idle,
            State::Taring { .. } => Phase::Taring,
            State::MovingAbove(_) | State::Settling { .. } => Phase::MovingAbove,
            State::Approaching(_) => Phase::Approaching,
            State::Skewering(_) | State::SkewerStopped => Phase::Skewering,
            State::Lifting(_) => Phase::Lifting,
            State::Checking { .. } => Phase::Checking,
            State::Returning(_) => Phase::Returning,
            State::Stopping { .. } | State::BackingAway { .. } => Phase::BackingAway,
        }
    }

    /// The phase whose limits the safety monitor applies. Backing away (maybe with the
    /// fork still in the food, or food on it) and the stop at the skewering force use the
    /// food-on-fork limits; stopping keeps the limits of the phase that stopped (the
    /// monitor is latched anyway).
    fn monitor_phase(&self) -> Phase {
        match (&self.state, self.phase()) {
            // The skewer ended and the hold is out: while the arm decelerates the force
            // overshoots (a stiff food or the plate, 0.05 m/s); the fork is still in the
            // food, so the skewering ceiling applies until the lift starts.
            (State::SkewerStopped, _) => Phase::Skewering,
            (_, Phase::BackingAway) => Phase::Lifting,
            (_, p) => p,
        }
    }

    /// The plan chosen for the running goal.
    pub fn plan(&self) -> Option<&ActionPlan> {
        self.attempt.as_ref().map(|a| &a.plan)
    }

    /// The live force against the baseline, N.
    pub fn force_n(&self) -> f64 {
        self.force_n
    }

    /// Starts a goal at `now_ns` with the arm at `joint`: refused without a fresh joint
    /// state, a fresh live wrench (samples must keep coming through [`Self::on_wrench`] or
    /// [`Self::tick`] while idle), fresh perception, or a feasible plan (workspace box, IK,
    /// Cartesian approach, joint limits).
    pub fn start(
        &mut self,
        target: Target,
        now_ns: u64,
        joint: &JointStateSample,
    ) -> Result<(), StartError> {
        if self.is_active() {
            return Err(StartError::Busy);
        }
        self.check_joint_state(joint)?;
        let age = now_ns as f64 - joint.stamp_ns as f64;
        if age > self.cfg.joint_state_timeout_ns as f64 {
            return Err(StartError::StaleJointState {
                age_ms: age / 1e6,
                limit_ms: self.cfg.joint_state_timeout_ns as f64 / 1e6,
            });
        }
        self.monitor.clear_latch();
        self.monitor.may_start(now_ns).map_err(StartError::Wrench)?;
        let p_age = now_ns as f64 - target.perception_stamp_ns as f64;
        let limit = self.cfg.perception_max_age_ns as f64;
        if p_age > limit || p_age < -limit {
            return Err(StartError::StalePerception {
                age_ms: p_age / 1e6,
                limit_ms: limit / 1e6,
            });
        }
        let force = target
            .skewer_force_n
            .filter(|f| f.is_finite() && *f > 0.0)
            .map_or(self.cfg.skewer_force_n, |f| f.min(self.cfg.skewer_force_n));
        let (plan, q_above) = self.choose_plan(&target, &joint.position)?;
        self.tip_z = self
            .chain
            .forward_kinematics(&joint.position)
            .map_or(f64::INFINITY, |p| p.translation.vector.z);
        self.joint = Some(joint.clone());
        self.attempt = Some(Attempt {
            target,
            plan,
            q_above,
            q_start: joint.position.clone(),
            skewer_force_n: force,
            peak_force_n: 0.0,
            weight_n: None,
        });
        self.baseline = [0.0; 6];
        self.force_n = 0.0;
        self.mean = Mean::default();
        self.last_feedback = None;
        self.last_cmd = None;
        self.state = State::Taring {
            requested: false,
            result: None,
            since_ns: now_ns,
        };
        Ok(())
    }

    fn check_joint_state(&self, js: &JointStateSample) -> Result<(), StartError> {
        if js.position.len() != self.chain.dof() {
            return Err(StartError::BadJointState(format!(
                "{} positions for {} joints",
                js.position.len(),
                self.chain.dof()
            )));
        }
        if !js.position.iter().all(|v| v.is_finite()) {
            return Err(StartError::BadJointState("position not finite".to_string()));
        }
        Ok(())
    }

    /// The first candidate whose poses are in the box and whose start, approach and
    /// joint-space move the arm can do within its limits.
    fn choose_plan(
        &self,
        target: &Target,
        q: &[f64],
    ) -> Result<(ActionPlan, Vec<f64>), StartError> {
        let mut why = Vec::new();
        if target.candidates.is_empty() {
            return Err(StartError::Planning("no candidate plan".to_string()));
        }
        for plan in &target.candidates {
            let name = format!("{} {:?}", plan.action, plan.variant);
            let lift_top = plan.end.translation.vector + Vector3::z() * self.cfg.lift_height_m;
            let outside = [
                ("start", plan.start.translation.vector),
                ("end", plan.end.translation.vector),
                ("lift", lift_top),
            ]
            .into_iter()
            .find(|(_, p)| !self.cfg.workspace.contains(p));
            if let Some((what, p)) = outside {
                why.push(format!(
                    "{name}: {what} ({:.3}, {:.3}, {:.3}) m is outside the workspace {:?}",
                    p.x, p.y, p.z, self.cfg.workspace
                ));
                continue;
            }
            let ik = match self.chain.inverse_kinematics(&plan.start, q, &self.cfg.ik) {
                Ok(s) => s,
                Err(e) => {
                    why.push(format!("{name}: start pose: {e}"));
                    continue;
                }
            };
            if let Err(e) = self.chain.cartesian_path(&ik.q, &plan.end, &self.cfg.path) {
                why.push(format!("{name}: approach: {e}"));
                continue;
            }
            if let Err(e) = self.joint_move(q, &ik.q) {
                why.push(format!("{name}: move above: {e}"));
                continue;
            }
            return Ok((plan.clone(), ik.q));
        }
        Err(StartError::Planning(why.join("; ")))
    }

    fn timing(&self, speed: f64) -> Timing {
        Timing {
            tip_speed_m_s: speed,
            ramp_s: self.cfg.ramp_s,
            joint_speed_fraction: self.cfg.joint_speed_fraction,
        }
    }

    /// The joint-space move from `from` to `to` (continuous joints the short way round),
    /// refused when the tip dips more than `max_dip_m` below the lower of its two ends.
    fn joint_move(&self, from: &[f64], to: &[f64]) -> Result<(Command, f64), MoveError> {
        let limits = self.chain.limits();
        let deltas: Vec<f64> = limits
            .iter()
            .zip(from.iter().zip(to))
            .map(|(l, (a, b))| joint_delta(&l.position, *a, *b))
            .collect();
        let largest = deltas.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
        let steps = ((largest / self.cfg.joint_move_step_rad).ceil() as usize).max(1);
        let path: Vec<Vec<f64>> = (0..=steps)
            .map(|k| {
                let f = k as f64 / steps as f64;
                from.iter().zip(&deltas).map(|(a, d)| a + d * f).collect()
            })
            .collect();
        let z = |q: &[f64]| {
            self.chain
                .forward_kinematics(q)
                .map(|p| p.translation.vector.z)
        };
        let floor = z(from)?.min(z(to)?) - self.cfg.max_dip_m;
        for q in &path {
            let zq = z(q)?;
            if zq < floor {
                return Err(MoveError::Dip { z: zq, floor });
            }
        }
        let (traj, d) = timed_path(
            &self.chain,
            &path,
            &self.timing(self.cfg.free_speed_m_s),
            self.cfg.limit_policy,
        )?;
        // Between poses the arm was at or the plan checked: the dip rule above keeps the
        // tip off the table; the box does not apply.
        let cmd = self.gate.check(traj, Reach::Anywhere)?;
        Ok((cmd, d))
    }

    /// The Cartesian move from `from` to `to`, timed at `speed`.
    fn cartesian_move(
        &self,
        from: &[f64],
        to: &Isometry3<f64>,
        speed: f64,
    ) -> Result<(Command, f64), MoveError> {
        self.cartesian_move_with(from, to, speed, &self.cfg.path)
    }

    fn cartesian_move_with(
        &self,
        from: &[f64],
        to: &Isometry3<f64>,
        speed: f64,
        options: &CartesianPathOptions,
    ) -> Result<(Command, f64), MoveError> {
        if !self.cfg.workspace.contains(&to.translation.vector) {
            let p = to.translation.vector;
            return Err(MoveError::Workspace {
                x: p.x,
                y: p.y,
                z: p.z,
            });
        }
        let path = self.chain.cartesian_path(from, to, options)?;
        let (traj, d) = timed_path(
            &self.chain,
            &path,
            &self.timing(speed),
            self.cfg.limit_policy,
        )?;
        let cmd = self.gate.check(traj, Reach::InWorkspace)?;
        Ok((cmd, d))
    }

    /// The shell's answer to [`Output::tare_request`].
    pub fn tare_done(&mut self, ok: bool) {
        if let State::Taring { result, .. } = &mut self.state {
            *result = Some(ok);
        }
    }

    fn q(&self) -> Option<&[f64]> {
        self.joint.as_ref().map(|j| j.position.as_slice())
    }

    /// Where the arm should be at `now_ns` if it follows the last command.
    fn expected_position(&self, now_ns: u64) -> Option<Vec<f64>> {
        let c = self.last_cmd.as_ref()?;
        let t = now_ns.saturating_sub(c.at_ns) as f64 / 1e9;
        let mut t0 = 0.0;
        let mut q0 = &c.q_start;
        for (t1, q1) in &c.points {
            if t <= *t1 {
                let f = if *t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                return Some(q0.iter().zip(q1).map(|(a, b)| a + (b - a) * f).collect());
            }
            t0 = *t1;
            q0 = q1;
        }
        Some(q0.clone())
    }

    /// Notes a command sent at `now_ns` (for [`Self::expected_position`]).
    fn record(&mut self, now_ns: u64, cmd: &Command) {
        let traj = cmd.trajectory();
        let q_start = self
            .expected_position(now_ns)
            .or_else(|| self.q().map(|q| q.to_vec()))
            .unwrap_or_default();
        self.last_cmd = Some(SentCommand {
            at_ns: now_ns,
            q_start,
            points: traj
                .points
                .iter()
                .map(|p| (p.time_from_start.as_secs_f64(), p.positions.clone()))
                .collect(),
        });
    }

    /// The stop command at `now_ns`: hold at the measured joint values (or, when the joint
    /// state is older than two control periods, where the last command has brought the
    /// arm), reached no sooner than `hold_s` and no faster than 90 % of the URDF speed
    /// limits from where the arm is estimated to be (the last command's position now, and
    /// the measured position moved on at the measured speed).
    fn hold_command(&self, now_ns: u64) -> Option<Command> {
        let js = self.joint.as_ref()?;
        let age_ns = now_ns.saturating_sub(js.stamp_ns);
        let expected = self.expected_position(now_ns);
        let fresh = age_ns <= 2 * self.cfg.control_period_ns;
        let target = match (&expected, fresh) {
            (Some(e), false) if e.len() == js.position.len() => e.clone(),
            _ => js.position.clone(),
        };
        let mut estimates = Vec::new();
        if let Some(e) = expected.filter(|e| e.len() == target.len()) {
            estimates.push(e);
        }
        if js.velocity.len() == target.len() {
            let age = age_ns as f64 / 1e9;
            estimates.push(
                js.position
                    .iter()
                    .zip(&js.velocity)
                    .map(|(q, v)| if v.is_finite() { q + v * age } else { *q })
                    .collect(),
            );
        }
        let mut hold_s = self.cfg.hold_s.max(self.cfg.control_period_ns as f64 / 1e9);
        for e in &estimates {
            for ((l, a), b) in self.chain.limits().iter().zip(&target).zip(e) {
                let t = joint_delta(&l.position, *b, *a).abs() / (0.9 * l.max_velocity);
                if t.is_finite() {
                    hold_s = hold_s.max(t);
                }
            }
        }
        self.gate.hold(&target, hold_s).ok()
    }

    /// The node is shutting down: while an attempt is under way, the hold to send (at the
    /// measured joint values, as any stop); `None` when idle.
    pub fn shutdown_hold(&self, now_ns: u64) -> Option<Command> {
        if self.is_active() {
            self.hold_command(now_ns)
        } else {
            None
        }
    }

    /// Stops the arm (returns the hold command) and goes to `Stopping`.
    fn begin_stop(
        &mut self,
        now_ns: u64,
        status: u8,
        reason: String,
        back_away: bool,
    ) -> Option<Command> {
        self.state = State::Stopping {
            since_ns: now_ns,
            status,
            reason,
            back_away,
        };
        self.hold_command(now_ns)
    }

    /// The arm's controller refused, aborted or did not answer the last command
    /// (`control_msgs/action/FollowJointTrajectory`): the attempt stops with
    /// `MOTION_FAILED` and `reason`, without backing away (the arm did not do what it was
    /// told, so no further motion is planned). Returns the hold to send; `None` when idle
    /// or already stopping (the hold is out).
    pub fn command_failed(&mut self, now_ns: u64, reason: &str) -> Option<Command> {
        if matches!(self.state, State::Idle | State::Stopping { .. }) {
            return None;
        }
        let cmd = self.begin_stop(
            now_ns,
            AcquireFoodResult::MOTION_FAILED,
            format!("the arm's controller: {reason}"),
            false,
        );
        if let Some(c) = &cmd {
            self.record(now_ns, c);
        }
        cmd
    }

    /// A wrench sample (tared, sensor frame) arriving at `now_ns`: checked at once against
    /// the phase's limits. Returns the command to send now: the hold, when the sample trips
    /// the safety monitor or reaches the skewering force.
    pub fn on_wrench(&mut self, now_ns: u64, w: [f64; 6]) -> Option<Command> {
        let cmd = self.wrench_sample(now_ns, w);
        if let Some(c) = &cmd {
            self.record(now_ns, c);
        }
        cmd
    }

    fn wrench_sample(&mut self, now_ns: u64, w: [f64; 6]) -> Option<Command> {
        let mut corrected = w;
        for (c, b) in corrected.iter_mut().zip(&self.baseline) {
            *c -= b;
        }
        let force = norm3(&corrected[..3]);
        if force.is_finite() {
            self.force_n = force;
        }
        if let State::Approaching(m) = &self.state {
            // Contact counts only near the food: a touch higher up is a collision in free
            // space, which the free-space limit is for.
            let near = self.attempt.as_ref().is_some_and(|a| {
                self.tip_z <= a.plan.food.translation.vector.z + 2.0 * self.cfg.skewer_zone_m
            });
            if near && force >= self.cfg.contact_force_n {
                self.state = State::Skewering(m.clone());
            }
        }
        let phase = self.monitor_phase();
        let stop = self.monitor.on_wrench(now_ns, corrected, phase);
        if let Some(a) = self.attempt.as_mut() {
            if matches!(
                phase,
                Phase::Approaching | Phase::Skewering | Phase::Lifting
            ) && force.is_finite()
            {
                a.peak_force_n = a.peak_force_n.max(force);
            }
        }
        match (&self.state, stop) {
            (State::Idle | State::Taring { .. }, _) => None,
            (State::Stopping { .. }, _) => None,
            (State::BackingAway { status, reason, .. }, Some(r)) => {
                // Stopped again while backing away: hold, the goal ends at the next tick.
                let (status, reason) = (*status, format!("{reason}; back-away stopped: {r}"));
                self.begin_stop(now_ns, status, reason, false)
            }
            (_, Some(r)) => {
                let back = !sensor_lost(&r);
                self.begin_stop(now_ns, AcquireFoodResult::SAFETY_STOP, r.to_string(), back)
            }
            (State::Skewering(_), None) => {
                let target = self
                    .attempt
                    .as_ref()
                    .map_or(f64::INFINITY, |a| a.skewer_force_n);
                let torque = norm3(&corrected[3..]);
                if force >= target || torque >= self.cfg.skewer_torque_nm {
                    self.state = State::SkewerStopped;
                    self.hold_command(now_ns)
                } else {
                    None
                }
            }
            (State::Settling { since_ns }, None) => {
                if now_ns >= since_ns + secs_to_ns(self.cfg.settle_s) && corrected_ok(&corrected) {
                    self.mean.add(&corrected);
                }
                None
            }
            (State::Checking { since_ns }, None) => {
                let from = since_ns
                    + secs_to_ns(self.cfg.settle_s)
                        .max(secs_to_ns(self.cfg.check_s - self.cfg.weigh_window_s));
                if now_ns >= from && corrected_ok(&corrected) {
                    self.mean.add(&corrected);
                }
                None
            }
            _ => None,
        }
    }

    fn arrived(&self, m: &Motion, now_ns: u64) -> bool {
        let Some(q) = self.q() else {
            return false;
        };
        now_ns >= m.end_ns
            && self
                .chain
                .limits()
                .iter()
                .zip(q.iter().zip(&m.final_q))
                .all(|(l, (a, b))| {
                    joint_delta(&l.position, *a, *b).abs() <= self.cfg.arrival_tolerance_rad
                })
    }

    fn motion(&self, now_ns: u64, q_final: Vec<f64>, duration_s: f64) -> Motion {
        let end_ns = now_ns + secs_to_ns(duration_s);
        Motion {
            final_q: q_final,
            end_ns,
            deadline_ns: end_ns + secs_to_ns(self.cfg.motion_timeout_s),
        }
    }

    fn final_q(traj: &JointTrajectory) -> Vec<f64> {
        traj.points
            .last()
            .map(|p| p.positions.clone())
            .unwrap_or_default()
    }

    fn finish(&mut self, now_ns: u64, status: u8, reason: String) -> Option<Outcome> {
        let attempt = self.attempt.take()?;
        self.state = State::Idle;
        let food_on_fork = status == AcquireFoodResult::SUCCESS
            && attempt
                .weight_n
                .is_some_and(|w| w >= self.cfg.food_weight_threshold_n);
        let trial =
            (status == AcquireFoodResult::SUCCESS && attempt.weight_n.is_some()).then(|| {
                AcquisitionTrial {
                    stamp: Time::from_nanos(now_ns.min(i64::MAX as u64) as i64),
                    food: attempt.target.food.clone(),
                    environment: attempt.target.environment,
                    action: attempt.plan.action.index(),
                    success: food_on_fork,
                    peak_force_n: attempt.peak_force_n as f32,
                    item_id: attempt.target.item_id.clone(),
                    decided_by: AcquisitionTrial::DECIDED_BY_FORCE_CHECK,
                }
            });
        Some(Outcome {
            status,
            food_on_fork,
            weight_n: attempt.weight_n,
            peak_force_n: attempt.peak_force_n,
            reason,
            item_id: attempt.target.item_id.clone(),
            action: attempt.plan.action,
            trial,
        })
    }

    /// One control tick at `now_ns`.
    pub fn tick(&mut self, now_ns: u64, input: TickInput<'_>) -> Output {
        let mut out = Output::default();
        if let Some(js) = input.joint_state {
            if self.check_joint_state(js).is_ok() {
                self.tip_z = self
                    .chain
                    .forward_kinematics(&js.position)
                    .map_or(f64::INFINITY, |p| p.translation.vector.z);
                self.joint = Some(js.clone());
            }
        }
        for s in input.wrench {
            if let Some(cmd) = self.wrench_sample(s.stamp_ns, s.wrench) {
                out.commands.push(cmd);
            }
        }
        if self.state != State::Idle {
            self.step(now_ns, input.cancel_requested, &mut out);
        }
        for c in &out.commands {
            self.record(now_ns, c);
        }
        if self.state == State::Idle {
            return out;
        }
        if out.done.is_none() {
            let phase = self.phase();
            let due = match self.last_feedback {
                None => true,
                Some((t, p)) => p != phase || now_ns >= t + self.cfg.feedback_period_ns,
            };
            if due {
                self.last_feedback = Some((now_ns, phase));
                out.feedback = Some(Feedback {
                    phase: phase.name(),
                    force_n: self.force_n,
                });
            }
        }
        out
    }

    /// The one way a running attempt stops from a tick: [`Controller::begin_stop`], its hold
    /// (if any) into `out`.
    fn stop(&mut self, out: &mut Output, now_ns: u64, status: u8, reason: String, back_away: bool) {
        let cmd = self.begin_stop(now_ns, status, reason, back_away);
        Self::push(out, cmd);
    }

    /// Holds and ends the attempt now with `status` (no back-away).
    fn hold_and_end(&mut self, out: &mut Output, now_ns: u64, status: u8, reason: String) {
        self.stop(out, now_ns, status, reason.clone(), false);
        out.done = self.finish(now_ns, status, reason);
    }

    fn push(out: &mut Output, cmd: Option<Command>) {
        if let Some(c) = cmd {
            out.commands.push(c);
        }
    }

    /// What every tick checks before the state's own step, in order: a cancel (hold, then
    /// back away unless the force sensing is gone), the wrench watchdog, stale joint states
    /// while the arm may move. True when one of them ended the tick.
    fn guard(&mut self, now_ns: u64, cancel: bool, out: &mut Output) -> bool {
        let stopping = matches!(
            self.state,
            State::Stopping { .. } | State::BackingAway { .. }
        );
        // Cancel: hold, then back away unless the force sensing is gone.
        if cancel && !stopping {
            let lost = match self.monitor.stopped() {
                Some(r) if sensor_lost(r) => Some(r.clone()),
                _ => self.monitor.may_start(now_ns).err().filter(sensor_lost),
            };
            let reason = match &lost {
                Some(r) => format!("canceled; no back-away: {r}"),
                None => "canceled".to_string(),
            };
            self.stop(
                out,
                now_ns,
                AcquireFoodResult::CANCELED,
                reason,
                lost.is_none(),
            );
            return true;
        }
        // The watchdog (silence), every tick.
        if let Some(r) = self.monitor.on_tick(now_ns, self.monitor_phase()) {
            match &self.state {
                State::Stopping { .. } => {}
                State::BackingAway { status, reason, .. } => {
                    let (status, reason) = (*status, format!("{reason}; back-away stopped: {r}"));
                    self.hold_and_end(out, now_ns, status, reason);
                    return true;
                }
                _ => {
                    let lost = sensor_lost(&r);
                    self.stop(
                        out,
                        now_ns,
                        AcquireFoodResult::SAFETY_STOP,
                        r.to_string(),
                        !lost,
                    );
                    if lost {
                        out.done =
                            self.finish(now_ns, AcquireFoodResult::SAFETY_STOP, r.to_string());
                    }
                    return true;
                }
            }
        }
        // Stale joint states while the arm may move: hold, no back-away.
        let moving = !matches!(self.state, State::Taring { .. } | State::Stopping { .. });
        let stale = self
            .joint
            .as_ref()
            .is_none_or(|j| now_ns.saturating_sub(j.stamp_ns) > self.cfg.joint_state_timeout_ns);
        if let (true, State::Stopping { status, reason, .. }) = (stale, &self.state) {
            // Held already; no back-away without knowing where the arm is.
            let (status, reason) = (
                *status,
                format!("{reason}; no back-away: joint states stale"),
            );
            out.done = self.finish(now_ns, status, reason);
            return true;
        }
        if moving && stale {
            let reason = "joint states stale".to_string();
            self.hold_and_end(out, now_ns, AcquireFoodResult::SAFETY_STOP, reason);
            return true;
        }
        false
    }

    fn step(&mut self, now_ns: u64, cancel: bool, out: &mut Output) {
        if self.guard(now_ns, cancel, out) {
            return;
        }
        let Some(q) = self.q().map(|q| q.to_vec()) else {
            return;
        };
        match self.state.clone() {
            State::Idle => {}
            State::Taring {
                requested,
                result,
                since_ns,
            } => self.step_taring(now_ns, &q, requested, result, since_ns, out),
            State::Skewering(m) if now_ns > m.deadline_ns => {
                // The fork stopped short of the skewer's end with the force under the
                // threshold (the food pinned against the rim, the plate under it): the
                // skewer has ended where it stopped, as at the threshold ("until a force
                // threshold is met or the trajectory has ended"). Hold, lift, weigh.
                let cmd = self.hold_command(now_ns);
                Self::push(out, cmd);
                self.state = State::SkewerStopped;
            }
            State::MovingAbove(m)
            | State::Approaching(m)
            | State::Lifting(m)
            | State::Returning(m)
                if now_ns > m.deadline_ns =>
            {
                let reason = format!("the arm did not arrive while {}", self.phase().name());
                self.hold_and_end(out, now_ns, AcquireFoodResult::MOTION_FAILED, reason);
            }
            State::MovingAbove(m) => {
                if self.arrived(&m, now_ns) {
                    self.mean = Mean::default();
                    self.state = State::Settling { since_ns: now_ns };
                }
            }
            State::Settling { since_ns } => self.step_settling(now_ns, &q, since_ns, out),
            State::Approaching(m) => {
                let food_z = self
                    .attempt
                    .as_ref()
                    .map_or(f64::NEG_INFINITY, |a| a.plan.food.translation.vector.z);
                if self.tip_z <= food_z + self.cfg.skewer_zone_m {
                    self.state = State::Skewering(m.clone());
                }
                if self.arrived(&m, now_ns) {
                    self.start_lift(now_ns, &q, out);
                }
            }
            State::Skewering(m) => {
                if self.arrived(&m, now_ns) {
                    self.start_lift(now_ns, &q, out);
                }
            }
            State::SkewerStopped => self.start_lift(now_ns, &q, out),
            State::Lifting(m) => {
                if self.arrived(&m, now_ns) {
                    self.mean = Mean::default();
                    self.state = State::Checking { since_ns: now_ns };
                }
            }
            State::Checking { since_ns } => self.step_checking(now_ns, &q, since_ns, out),
            State::Returning(m) => {
                if self.arrived(&m, now_ns) {
                    out.done = self.finish(now_ns, AcquireFoodResult::SUCCESS, String::new());
                }
            }
            State::Stopping {
                since_ns,
                status,
                reason,
                back_away,
            } => self.step_stopping(now_ns, &q, since_ns, status, reason, back_away, out),
            State::BackingAway {
                motion,
                status,
                reason,
            } => self.step_backing_away(now_ns, &motion, status, reason, out),
        }
    }

    /// Taring: ask the shell once, wait for its answer (or the tare timeout), then the move
    /// above the food.
    fn step_taring(
        &mut self,
        now_ns: u64,
        q: &[f64],
        requested: bool,
        result: Option<bool>,
        since_ns: u64,
        out: &mut Output,
    ) {
        match result {
            None if !requested => {
                out.tare_request = true;
                self.state = State::Taring {
                    requested: true,
                    result: None,
                    since_ns,
                };
            }
            None => {
                if now_ns > since_ns + self.cfg.tare_timeout_ns {
                    out.done = self.finish(
                        now_ns,
                        AcquireFoodResult::SAFETY_STOP,
                        "the F/T sensor did not confirm the tare in time".to_string(),
                    );
                }
            }
            Some(false) => {
                out.done = self.finish(
                    now_ns,
                    AcquireFoodResult::SAFETY_STOP,
                    "the F/T sensor tare failed".to_string(),
                );
            }
            Some(true) => {
                if let Err(r) = self.monitor.may_start(now_ns) {
                    out.done = self.finish(
                        now_ns,
                        AcquireFoodResult::SAFETY_STOP,
                        format!("no motion after the tare: {r}"),
                    );
                    return;
                }
                let q_above = self
                    .attempt
                    .as_ref()
                    .map(|a| a.q_above.clone())
                    .unwrap_or_default();
                match self.joint_move(q, &q_above) {
                    Ok((traj, d)) => {
                        self.state = State::MovingAbove(self.motion(
                            now_ns,
                            Self::final_q(traj.trajectory()),
                            d,
                        ));
                        out.commands.push(traj);
                    }
                    Err(e) => {
                        out.done = self.finish(
                            now_ns,
                            AcquireFoodResult::PLANNING_FAILED,
                            format!("move above: {e}"),
                        );
                    }
                }
            }
        }
    }

    /// Settling above the food, then the baseline, then the approach.
    fn step_settling(&mut self, now_ns: u64, q: &[f64], since_ns: u64, out: &mut Output) {
        let until = since_ns + secs_to_ns(self.cfg.settle_s + self.cfg.baseline_s);
        if now_ns < until {
            return;
        }
        if let Some(mean) = self.mean.get() {
            for (b, m) in self.baseline.iter_mut().zip(mean) {
                *b += m;
            }
        }
        let Some(end) = self.attempt.as_ref().map(|a| a.plan.end) else {
            return;
        };
        match self.cartesian_move(q, &end, self.cfg.approach_speed_m_s) {
            Ok((traj, d)) => {
                self.state =
                    State::Approaching(self.motion(now_ns, Self::final_q(traj.trajectory()), d));
                out.commands.push(traj);
            }
            Err(e) => {
                let reason = format!("approach: {e}");
                self.hold_and_end(out, now_ns, AcquireFoodResult::PLANNING_FAILED, reason);
            }
        }
    }

    /// Weighing after the lift, then the return to the start (or the end).
    fn step_checking(&mut self, now_ns: u64, q: &[f64], since_ns: u64, out: &mut Output) {
        if now_ns < since_ns + secs_to_ns(self.cfg.check_s) {
            return;
        }
        let weight = self.mean.get().and_then(|mean| {
            let r = self.chain.forward_kinematics(q).ok()?.rotation;
            // Gravity in the sensor frame (forque_ft_sensor turns as forkTip).
            let g = r.inverse() * -Vector3::z();
            Some(Vector3::new(mean[0], mean[1], mean[2]).dot(&g).abs())
        });
        if let Some(a) = self.attempt.as_mut() {
            a.weight_n = weight;
        }
        if weight.is_none() {
            out.done = self.finish(
                now_ns,
                AcquireFoodResult::SUCCESS,
                "no wrench sample to weigh".to_string(),
            );
            return;
        }
        let q_start = self.attempt.as_ref().map(|a| a.q_start.clone());
        match q_start.filter(|_| self.cfg.return_to_start) {
            None => out.done = self.finish(now_ns, AcquireFoodResult::SUCCESS, String::new()),
            Some(q_start) => match self.joint_move(q, &q_start) {
                Ok((traj, d)) => {
                    self.state =
                        State::Returning(self.motion(now_ns, Self::final_q(traj.trajectory()), d));
                    out.commands.push(traj);
                }
                Err(e) => {
                    // Weighed already: the attempt counts; the arm stays here.
                    out.done = self.finish(
                        now_ns,
                        AcquireFoodResult::SUCCESS,
                        format!("no return to the start: {e}"),
                    );
                }
            },
        }
    }

    /// Holding after a stop for `hold_s`, then the back-away (or the end).
    #[allow(clippy::too_many_arguments)]
    fn step_stopping(
        &mut self,
        now_ns: u64,
        q: &[f64],
        since_ns: u64,
        status: u8,
        reason: String,
        back_away: bool,
        out: &mut Output,
    ) {
        if now_ns < since_ns + secs_to_ns(self.cfg.hold_s) {
            return;
        }
        if !back_away {
            out.done = self.finish(now_ns, status, reason);
            return;
        }
        self.monitor.clear_latch();
        if let Err(r) = self.monitor.may_start(now_ns) {
            let reason = format!("{reason}; no back-away: {r}");
            out.done = self.finish(now_ns, status, reason);
            return;
        }
        let up = self.chain.forward_kinematics(q).map(|p| {
            Isometry3::from_parts(
                Translation3::from(p.translation.vector + Vector3::z() * self.cfg.back_away_m),
                p.rotation,
            )
        });
        let planned = up
            .map_err(MoveError::from)
            .and_then(|to| self.cartesian_move(q, &to, self.cfg.back_away_speed_m_s));
        match planned {
            Ok((traj, d)) => {
                let motion = self.motion(now_ns, Self::final_q(traj.trajectory()), d);
                self.state = State::BackingAway {
                    motion,
                    status,
                    reason,
                };
                out.commands.push(traj);
            }
            Err(e) => {
                let reason = format!("{reason}; no back-away: {e}");
                out.done = self.finish(now_ns, status, reason);
            }
        }
    }

    /// Backing away: the end once arrived, a hold and the end past its deadline.
    fn step_backing_away(
        &mut self,
        now_ns: u64,
        motion: &Motion,
        status: u8,
        reason: String,
        out: &mut Output,
    ) {
        if self.arrived(motion, now_ns) {
            out.done = self.finish(now_ns, status, reason);
        } else if now_ns > motion.deadline_ns {
            let reason = format!("{reason}; back-away did not arrive");
            let cmd = self.hold_command(now_ns);
            Self::push(out, cmd);
            out.done = self.finish(now_ns, status, reason);
        }
    }

    /// The lift from `q` (where the skewer ended): `lift_height_m` straight up at the lift
    /// speed. When the straight line cannot be followed within the path's tolerances (the
    /// fork ends the skewer wherever the food stopped it, and a waypoint can miss the
    /// orientation by a milliradian), the same straight line within the looser
    /// [`LIFT_TOLERANCE`]: a fork coming up out of food need not hold its angle to 0.06°,
    /// and a lift that is not planned leaves it in the food. Never a joint-space move: its
    /// tines would sweep sideways through the food and the plate. The error is the strict
    /// line's when neither can be made.
    pub fn lift_plan(&self, q: &[f64]) -> Result<(Command, f64), MoveError> {
        let p = self.chain.forward_kinematics(q)?;
        let to = Isometry3::from_parts(
            Translation3::from(p.translation.vector + Vector3::z() * self.cfg.lift_height_m),
            p.rotation,
        );
        self.cartesian_move(q, &to, self.cfg.lift_speed_m_s)
            .or_else(|strict| {
                let mut loose = self.cfg.path.clone();
                let ik = &mut loose.ik;
                ik.position_tolerance = ik.position_tolerance.max(LIFT_TOLERANCE.position_m);
                ik.orientation_tolerance =
                    ik.orientation_tolerance.max(LIFT_TOLERANCE.orientation_rad);
                ik.max_iterations = ik.max_iterations.max(LIFT_TOLERANCE.max_iterations);
                self.cartesian_move_with(q, &to, self.cfg.lift_speed_m_s, &loose)
                    .map_err(|_| strict)
            })
    }

    fn start_lift(&mut self, now_ns: u64, q: &[f64], out: &mut Output) {
        match self.lift_plan(q) {
            Ok((traj, d)) => {
                self.state =
                    State::Lifting(self.motion(now_ns, Self::final_q(traj.trajectory()), d));
                out.commands.push(traj);
            }
            Err(e) => {
                let reason = format!("lift: {e}");
                self.hold_and_end(out, now_ns, AcquireFoodResult::PLANNING_FAILED, reason);
            }
        }
    }
}

fn corrected_ok(w: &[f64; 6]) -> bool {
    w.iter().all(|v| v.is_finite())
}
