//! `feeding-action-selector`'s core, without DDS: it keeps the newest scored items, the
//! recent joint states and the selection policy ([`feeding_acquisition::Selector`]), and
//! answers a request (an item id, or empty for the best of all) with a
//! `feeding_msgs/AcquisitionTarget`: the chosen action, SPANet's predicted success, the
//! food's skewering force, and the item's pose converted from the camera optical frame to
//! the robot base frame through the URDF chain at the joint state of the frame's stamp.
//! Outcomes (`AcquisitionTrial`) feed the LinUCB policy; with a state file
//! ([`state_file`]) what it learnt survives a restart.

pub mod oracle;
pub mod params;
pub mod state_file;

use std::path::PathBuf;

use state_file::StateFileError;

use feeding_acquisition::selector::{Observed, SelectError, SkipReason};
use feeding_acquisition::{acquisition_target, CameraToBase, JointStateHistory, ScoredItem};
use feeding_acquisition::{Selector, SelectorParams};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{AcquisitionTrial, FoodItemArray, SelectTargetResponse};
use feeding_msgs::sensor_msgs::JointState;
use feeding_robot_model::RobotModel;

/// Why a `/joint_states` message is not kept.
#[derive(Debug, thiserror::Error)]
pub enum JointStateError {
    /// It lacks a joint of the chain, or its lists differ in length.
    #[error(transparent)]
    Joints(#[from] feeding_robot_model::ModelError),
    /// A value is not finite, or its stamp is older than the history's newest.
    #[error(transparent)]
    History(#[from] feeding_acquisition::frames::FrameError),
}

/// Why the selector cannot start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The URDF.
    #[error("URDF {path}: {why}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// Frames not in the URDF, or no chain between them.
    #[error("frames {base} -> {camera}: {why}")]
    Frames {
        /// Base frame.
        base: String,
        /// Camera frame.
        camera: String,
        /// Why.
        why: String,
    },
    /// Selector settings.
    #[error("selector: {0}")]
    Selector(String),
    /// The state file cannot be read, or does not fit (and `state_reset` is off).
    #[error(transparent)]
    State(#[from] StateFileError),
}

/// Everything the selector needs to start.
#[derive(Debug, Clone, PartialEq)]
pub struct CoreConfig {
    /// Policy, staleness, seed.
    pub selector: SelectorParams,
    /// The robot's URDF.
    pub urdf: PathBuf,
    /// Robot base frame (the target's frame).
    pub base_frame: String,
    /// Camera optical frame (the scored items' frame).
    pub camera_frame: String,
    /// Joint states kept.
    pub joint_history: usize,
    /// How far past the newest joint state a frame's stamp may be (s).
    pub joint_tolerance_s: f64,
    /// The oracle policy (simulation only): the success table for [`oracle::Oracle`].
    pub oracle_table: Option<PathBuf>,
    /// Where what the policy learnt is kept across restarts (one file per user); None: not
    /// kept.
    pub state_file: Option<PathBuf>,
    /// Start fresh when the state file is refused (and overwrite it), instead of not
    /// starting.
    pub state_reset: bool,
}

/// The selector's state.
#[derive(Debug)]
pub struct SelectorCore {
    selector: Selector,
    camera: CameraToBase,
    joints: JointStateHistory,
    latest: Option<FoodItemArray>,
    base_frame: String,
    state_file: Option<PathBuf>,
    trials: usize,
    start_note: Option<String>,
}

impl SelectorCore {
    /// Loads the URDF and builds the camera chain and the policy.
    pub fn new(cfg: &CoreConfig) -> Result<Self, StartError> {
        let model = RobotModel::from_file(&cfg.urdf).map_err(|e| StartError::Urdf {
            path: cfg.urdf.clone(),
            why: e.to_string(),
        })?;
        let camera =
            CameraToBase::new(&model, &cfg.base_frame, &cfg.camera_frame).map_err(|e| {
                StartError::Frames {
                    base: cfg.base_frame.clone(),
                    camera: cfg.camera_frame.clone(),
                    why: e.to_string(),
                }
            })?;
        let mut selector =
            Selector::new(cfg.selector.clone()).map_err(|e| StartError::Selector(e.to_string()))?;
        let mut trials = 0;
        let mut start_note = None;
        if let Some(path) = &cfg.state_file {
            let loaded = state_file::load(path).and_then(|found| match found {
                None => Ok(None),
                Some((state, n)) => selector.restore(&state).map(|()| Some(n)).map_err(|e| {
                    StateFileError::Refused {
                        path: path.clone(),
                        why: e.to_string(),
                    }
                }),
            });
            match loaded {
                Ok(None) => {
                    start_note = Some(format!(
                        "state file {}: none yet, starting fresh",
                        path.display()
                    ))
                }
                Ok(Some(n)) => {
                    trials = n;
                    start_note = Some(format!(
                        "state file {}: continuing after {n} trial(s)",
                        path.display()
                    ));
                }
                Err(e) if cfg.state_reset => {
                    start_note = Some(format!("{e}; state_reset is set: starting fresh"))
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(Self {
            selector,
            camera,
            joints: JointStateHistory::new(cfg.joint_history.max(2), cfg.joint_tolerance_s),
            latest: None,
            base_frame: cfg.base_frame.clone(),
            state_file: cfg.state_file.clone(),
            trials,
            start_note,
        })
    }

    /// What happened to the state file at start (None without one), for the log.
    pub fn start_note(&self) -> Option<&str> {
        self.start_note.as_deref()
    }

    /// Trials learnt from, those of earlier runs in the state file included.
    pub fn trials(&self) -> usize {
        self.trials
    }

    /// Writes the state file (a no-op without one).
    pub fn save_state(&self) -> Result<(), StateFileError> {
        let Some(path) = &self.state_file else {
            return Ok(());
        };
        let text = state_file::to_json(&self.selector.learnt(), self.policy_name(), self.trials);
        state_file::save(path, &text)
    }

    /// New age limit and epsilon (the node's dynamic parameters).
    pub fn set_limits(
        &mut self,
        max_age_s: f64,
        epsilon: f64,
    ) -> Result<(), feeding_acquisition::selector::SelectorError> {
        self.selector.set_limits(max_age_s, epsilon)
    }

    /// The newest scored items replace the previous ones.
    pub fn on_scored(&mut self, items: FoodItemArray) {
        self.latest = Some(items);
    }

    /// A `/joint_states` message: kept in the chain's joint order (other joints ignored).
    pub fn on_joint_state(&mut self, js: &JointState) -> Result<(), JointStateError> {
        let q = self
            .camera
            .chain()
            .positions_from_named(&js.name, &js.position)?;
        Ok(self.joints.push(js.header.stamp, q)?)
    }

    /// An attempt's outcome, for the learning policy; then the state file is written. A
    /// write that fails is the error (the outcome is learnt in memory all the same).
    pub fn on_trial(&mut self, trial: &AcquisitionTrial) -> Result<Observed, StateFileError> {
        let observed = self.selector.observe(trial);
        if observed == Observed::Learnt {
            self.trials += 1;
        }
        self.save_state()?;
        Ok(observed)
    }

    /// The policy in use.
    pub fn policy_name(&self) -> &'static str {
        self.selector.params().policy.name()
    }

    /// Answers a request at time `now`: the target, or `success = false`, the status that
    /// says why and the reason in words.
    pub fn request(&mut self, item_id: &str, now: Time) -> SelectTargetResponse {
        let fail = |status: u8, message: String| SelectTargetResponse {
            success: false,
            status,
            message,
            ..SelectTargetResponse::default()
        };
        let Some(latest) = &self.latest else {
            return fail(
                SelectTargetResponse::PERCEPTION_STALE,
                "no scored items received yet".into(),
            );
        };
        let stamp = latest.header.stamp;
        let items: Vec<ScoredItem> = latest
            .items
            .iter()
            .map(|i| ScoredItem::on_plate(i.clone(), stamp, &latest.plate))
            .collect();
        let request = (!item_id.is_empty()).then_some(item_id);
        let selection = match self.selector.select(&items, now, request) {
            Ok(s) => s,
            Err(e) => return fail(select_status(&e), e.to_string()),
        };
        let q = match self.joints.at(stamp) {
            Ok(q) => q,
            Err(e) => {
                return fail(
                    SelectTargetResponse::NO_JOINT_STATE,
                    format!("no joint state at the frame's stamp: {e}"),
                )
            }
        };
        let item = &items[selection.index].item;
        let pose = match self.camera.to_base(&item.pose, &q) {
            Ok(p) => p,
            Err(e) => {
                return fail(
                    SelectTargetResponse::POSE_UNUSABLE,
                    format!("item {:?}: pose not usable: {e}", item.id),
                )
            }
        };
        let target = acquisition_target(&selection, &pose, stamp, &self.base_frame);
        let message = format!(
            "item {:?} ({}), action {}, predicted success {:.2}{}",
            selection.item_id,
            selection.label,
            selection.action.name(),
            selection.predicted_success,
            if selection.explored {
                " (exploring)"
            } else {
                ""
            }
        );
        SelectTargetResponse {
            success: true,
            status: SelectTargetResponse::OK,
            message,
            target,
        }
    }
}

/// The status of a selection that found nothing: perception too old (some item was stale
/// or from the future), the requested item missing or unusable, or no item to acquire (no
/// items at all, or every item skipped for what it is).
pub fn select_status(e: &SelectError) -> u8 {
    match e {
        SelectError::NoCandidates { skipped } => {
            let old = skipped.iter().any(|s| {
                matches!(
                    s.reason,
                    SkipReason::Stale { .. } | SkipReason::FromTheFuture { .. }
                )
            });
            if old {
                SelectTargetResponse::PERCEPTION_STALE
            } else {
                SelectTargetResponse::NO_ITEM
            }
        }
        SelectError::ItemNotFound { .. } => SelectTargetResponse::ITEM_NOT_FOUND,
        SelectError::ItemUnusable { .. } => SelectTargetResponse::ITEM_UNUSABLE,
    }
}
