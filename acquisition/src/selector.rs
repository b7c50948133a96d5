//! Choosing the (item, action) to try: the paper's greedy rule over SPANet's six success
//! rates per item, epsilon-greedy exploration, and LinUCB, a contextual bandit that learns
//! from each attempt's outcome.
//!
//! Every policy sees the same candidates. An item is skipped, with a [`SkipReason`] in the
//! [`Selection`] (or the error) for the caller to log, when:
//! - its rates are older than [`SelectorParams::max_age_s`] (or stamped that far in the
//!   future: a clock mismatch) — stale items are never chosen;
//! - its pose is unusable: `position.z <= 0` in the camera optical frame (no depth, or behind
//!   the lens), a NaN, or a zero quaternion;
//! - it has not exactly 6 rates, each finite and in [0, 1];
//! - (LinUCB) its context vector has the wrong length or is not finite.
//!
//! Greedy takes the highest score over all candidates and actions; ties go to the smaller
//! item id (string order), then the smaller action index, so the answer does not depend on
//! the order of the list. A request for one item id picks that item's best action, or says
//! why it cannot ([`SelectError::ItemNotFound`], [`SelectError::ItemUnusable`]).
//!
//! # LinUCB
//!
//! Disjoint LinUCB (Li et al. 2010), one ridge regression per action: for context `x`,
//! score `θ_aᵀx + α·sqrt(xᵀA_a⁻¹x)`, with `A_a = λI + Σ xxᵀ` and `θ_a = A_a⁻¹(λθ0_a + Σ r x)`,
//! reward `r` = 1 for food on the fork, 0 otherwise. The lab's later work (Gordon et al.,
//! `personalrobotics/conban_spanet`) used SPANet's features with α = 0.01 and L2
//! regularisation λ = 1000, warm-started from a policy fitted offline; the defaults here
//! are those figures. The context is, by default, SPANet's 6 rates plus a bias term 1
//! ([`Features::RatesAndBias`]), or a vector the caller gives per item
//! ([`Features::Custom`]). The warm start ([`Prior::SpanetRates`]) is `θ0_a` = "read rate a
//! from the context", so before any trial LinUCB ranks exactly as SPANet (greedy) does and
//! the λ-regularisation pulls toward SPANet's prediction, not toward zero. (A zero prior,
//! [`Prior::Zero`], ignores SPANet until the bandit has learnt: all actions score ~0 and the
//! first choices are arbitrary.)
//!
//! **How fast it shifts with the lab's figures.** When one context `x` keeps failing with
//! action a (and nothing else is learnt), after n failures
//! `θ_aᵀx = p_a · λ / (λ + n|x|²)` (Sherman-Morrison), while the other actions stay at their
//! rates; the exploration bonus `α|x|/sqrt(λ)` ≈ 5e-4 is negligible at α = 0.01. So the
//! choice moves to the runner-up b after about `n = λ (p_a/p_b − 1) / |x|²` failures: with
//! λ = 1000 and rates (0.8, 0.7, ...) (|x|² ≈ 2.7 with the bias) that is **54 failures** —
//! the prior weighs as much as λ/|x|² ≈ 375 trials of that very context. With λ = 1000 the
//! bandit is SPANet-greedy that learns slowly; λ = 10 (conban_spanet's `LAMB_DEFAULT`)
//! shifts after 1 failure. The tests run the scripted stream with the prescribed defaults and
//! report the count, and with λ = 10.
//!
//! Outcomes arrive as `feeding_msgs/AcquisitionTrial` (item id, environment, action,
//! success), which carries no context: the selector remembers the context of each of its
//! recent selections and [`Selector::observe`] matches a trial to the newest pending
//! selection of the same item, environment and action (of the same food label only for a
//! trial without an item id, as older recordings have). A person's verdict
//! (`decided_by` PERSON, the stamp of the trial it overrides) replaces the force check's
//! outcome in what was learnt: the reward of that context is swapped, the design matrix
//! is unchanged.

use std::collections::VecDeque;
use std::fmt;

use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{AcquisitionTrial, FoodItem};
use nalgebra::{DMatrix, DVector};

use crate::actions::{normalise_food, Action};
use crate::rng::Pcg32;
use feeding_msgs::feeding::Plate;

/// One scored item as the selector sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredItem {
    /// The item (id, label, environment, 6 success rates, pose in the camera optical frame).
    pub item: FoodItem,
    /// The stamp of the frame its rates come from.
    pub stamp: Time,
    /// LinUCB's context for this item with [`Features::Custom`] (ignored otherwise).
    pub features: Option<Vec<f64>>,
    /// How far the item lies in front of the table plane, m ([`height_above_table_m`]);
    /// None when no plate was found.
    pub height_above_table_m: Option<f64>,
}

impl ScoredItem {
    /// An item with no custom features and no plate.
    pub fn new(item: FoodItem, stamp: Time) -> Self {
        Self {
            item,
            stamp,
            features: None,
            height_above_table_m: None,
        }
    }

    /// An item of a frame with its plate (the table plane gives its height).
    pub fn on_plate(item: FoodItem, stamp: Time, plate: &Plate) -> Self {
        let height_above_table_m = height_above_table_m(&item, plate);
        Self {
            height_above_table_m,
            ..Self::new(item, stamp)
        }
    }
}

/// Items further than this in front of the table plane are not on the plate (m): the
/// default of [`SelectorParams::max_height_above_table_m`].
pub const DEFAULT_MAX_HEIGHT_ABOVE_TABLE_M: f64 = 0.08;

/// Whether `label` names one of `leave` (both compared after
/// [`crate::actions::normalise_food`]).
pub fn label_in(label: &str, leave: &[String]) -> bool {
    let food = normalise_food(label);
    leave.iter().any(|l| normalise_food(l) == food)
}

/// How far in front of the table plane an item lies along the camera's depth, m: the
/// plane's depth at the item's box centre (`depth = a*u + b*v + c`, as the environment
/// classifier fits it) minus the item's depth. None without a plate or a usable pose.
/// Food on a plate is a few centimetres above the table; an item 20 cm nearer the camera
/// is not on the plate (the bite held on the fork, in view at the viewing pose).
pub fn height_above_table_m(item: &FoodItem, plate: &Plate) -> Option<f64> {
    if !plate.found {
        return None;
    }
    let [a, b, c] = plate.table_plane.map(f64::from);
    let u = f64::from(item.bbox.x_offset) + f64::from(item.bbox.width) / 2.0;
    let v = f64::from(item.bbox.y_offset) + f64::from(item.bbox.height) / 2.0;
    let table = a * u + b * v + c;
    let z = item.pose.position.z;
    (table.is_finite() && z.is_finite() && z > 0.0 && table > 0.0).then_some(table - z)
}

/// LinUCB's context vector.
#[derive(Debug, Clone, PartialEq)]
pub enum Features {
    /// SPANet's 6 rates then a bias term 1 (7 values).
    RatesAndBias,
    /// The caller's [`ScoredItem::features`], of this length.
    Custom {
        /// Length of the vector.
        dim: usize,
    },
}

/// LinUCB's warm start `θ0` (what the regularisation pulls toward).
#[derive(Debug, Clone, PartialEq)]
pub enum Prior {
    /// Each action's estimate starts at SPANet's rate for it (needs
    /// [`Features::RatesAndBias`]).
    SpanetRates,
    /// All weights zero.
    Zero,
    /// Given weights, one row of `dim` values per action (6 rows).
    Weights(Vec<Vec<f64>>),
}

/// LinUCB settings.
#[derive(Debug, Clone, PartialEq)]
pub struct LinUcbParams {
    /// Exploration weight of the confidence bonus.
    pub alpha: f64,
    /// L2 regularisation (the weight of the prior), > 0.
    pub lambda: f64,
    /// The context.
    pub features: Features,
    /// The warm start.
    pub prior: Prior,
}

impl Default for LinUcbParams {
    fn default() -> Self {
        Self {
            alpha: 0.01,
            lambda: 1000.0,
            features: Features::RatesAndBias,
            prior: Prior::SpanetRates,
        }
    }
}

/// Thompson sampling on SPANet's rates, for exploration rounds whose trials a fine-tune
/// learns from. Each candidate (item, action) draws a success rate from Beta(k·p, k·(1−p)),
/// p SPANet's rate and k [`Self::prior_trials`] (how many trials the rate is taken to be
/// worth); the highest draw gives the item and its leading action. With probability
/// 1 − [`Self::leader`] the item's action is the challenger instead: the argmax of new
/// draws of that item's six rates that is not the leader (top-two Thompson sampling,
/// Russo 2016). An action the model ranks a close second is then tried about as often as
/// the first, which is what telling 0.9 from 1.0 needs; one it rates far below is seldom
/// tried (epsilon-greedy spends most of its exploration there). It learns nothing online:
/// the fine-tune that reads its trials does. Only the rates decide, never the label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThompsonParams {
    /// Trials the rate is worth (the Beta's a + b), > 0: smaller explores more.
    pub prior_trials: f64,
    /// Chance of playing the leader, in [0, 1]; 1 is plain Thompson sampling.
    pub leader: f64,
}

impl Default for ThompsonParams {
    fn default() -> Self {
        Self {
            prior_trials: 10.0,
            leader: 0.5,
        }
    }
}

impl ThompsonParams {
    /// Checks the ranges.
    pub fn check(&self) -> Result<(), SelectorError> {
        if !(self.prior_trials.is_finite() && self.prior_trials > 0.0) {
            return Err(SelectorError::InvalidParams(format!(
                "thompson prior_trials must be > 0, got {}",
                self.prior_trials
            )));
        }
        if !(0.0..=1.0).contains(&self.leader) {
            return Err(SelectorError::InvalidParams(format!(
                "thompson leader must be in [0, 1], got {}",
                self.leader
            )));
        }
        Ok(())
    }
}

/// How many times a challenger is redrawn before the leader is played after all (an
/// action SPANet is all but sure of).
const MAX_CHALLENGER_DRAWS: usize = 64;

/// The selection policy.
#[derive(Debug, Clone, PartialEq)]
pub enum Policy {
    /// Highest predicted success (the paper).
    Greedy,
    /// Greedy, except with probability `epsilon` a uniformly random candidate (item, action).
    EpsilonGreedy {
        /// Exploration probability, 0..1.
        epsilon: f64,
    },
    /// The contextual bandit.
    LinUcb(LinUcbParams),
    /// Thompson sampling on SPANet's rates (exploration aimed at the actions that may be
    /// best): see [`ThompsonParams`].
    Thompson(ThompsonParams),
    /// The greedy item, a uniformly random action (the paper's random baseline).
    RandomAction,
}

impl Policy {
    /// The policy of a parameter value: `greedy`, `epsilon_greedy` (with `epsilon`),
    /// `linucb` (with `linucb`), `thompson` (with `thompson`) or `random_action`.
    pub fn from_name(
        name: &str,
        epsilon: f64,
        linucb: LinUcbParams,
        thompson: ThompsonParams,
    ) -> Result<Self, SelectorError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "greedy" => Ok(Policy::Greedy),
            "epsilon_greedy" => Ok(Policy::EpsilonGreedy { epsilon }),
            "linucb" => Ok(Policy::LinUcb(linucb)),
            "thompson" => Ok(Policy::Thompson(thompson)),
            "random_action" => Ok(Policy::RandomAction),
            other => Err(SelectorError::InvalidParams(format!(
                "unknown policy {other:?} (greedy, epsilon_greedy, linucb, thompson or random_action)"
            ))),
        }
    }

    /// The parameter name of the policy.
    pub fn name(&self) -> &'static str {
        match self {
            Policy::Greedy => "greedy",
            Policy::EpsilonGreedy { .. } => "epsilon_greedy",
            Policy::LinUcb(_) => "linucb",
            Policy::Thompson(_) => "thompson",
            Policy::RandomAction => "random_action",
        }
    }
}

/// Selector settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectorParams {
    /// Items whose rates are older than this (s) are never chosen.
    pub max_age_s: f64,
    /// The policy.
    pub policy: Policy,
    /// Seed of the exploration generator.
    pub seed: u64,
    /// How many recent selections are remembered for matching outcomes to contexts.
    pub max_pending: usize,
    /// Labels of foods the person leaves on the plate (the paper's lettuce base): never
    /// chosen. This is what to eat, the person's choice, and the one decision a label may
    /// make; how an item is acquired never depends on it. Compared after
    /// [`crate::actions::normalise_food`].
    pub leave_labels: Vec<String>,
    /// Items further than this in front of the table plane are not on the plate (m).
    pub max_height_above_table_m: f64,
}

impl Default for SelectorParams {
    fn default() -> Self {
        Self {
            max_age_s: 1.0,
            policy: Policy::Greedy,
            seed: 1,
            max_pending: 16,
            leave_labels: vec!["lettuce".to_string()],
            max_height_above_table_m: DEFAULT_MAX_HEIGHT_ABOVE_TABLE_M,
        }
    }
}

/// Why an item was not a candidate.
#[derive(Debug, Clone, PartialEq)]
pub enum SkipReason {
    /// Its rates are older than the limit.
    Stale {
        /// Age, s.
        age_s: f64,
        /// The limit, s.
        max_age_s: f64,
    },
    /// Its stamp is further in the future than the age limit (clocks disagree).
    FromTheFuture {
        /// How far ahead, s.
        ahead_s: f64,
    },
    /// No usable pose (depth missing: z <= 0 in the camera frame, NaN, zero quaternion).
    NoPose(String),
    /// Not 6 finite rates in [0, 1].
    BadRates(String),
    /// The LinUCB context is unusable.
    BadFeatures(String),
    /// Its label is one the person leaves on the plate (`leave_labels`).
    LeftOnPlate(String),
    /// It lies too far above the table to be on the plate (e.g. the bite on the fork).
    NotOnPlate {
        /// Its height in front of the table plane, m.
        height_m: f64,
    },
}

impl fmt::Display for SkipReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SkipReason::Stale { age_s, max_age_s } => {
                write!(f, "rates are {age_s:.3} s old (limit {max_age_s} s)")
            }
            SkipReason::FromTheFuture { ahead_s } => {
                write!(f, "stamp is {ahead_s:.3} s in the future (clock mismatch?)")
            }
            SkipReason::NoPose(why) => write!(f, "no valid pose: {why}"),
            SkipReason::BadRates(why) => write!(f, "no valid success rates: {why}"),
            SkipReason::BadFeatures(why) => write!(f, "no valid context: {why}"),
            SkipReason::NotOnPlate { height_m } => write!(
                f,
                "{:.0} mm in front of the table: not on the plate",
                height_m * 1e3
            ),
            SkipReason::LeftOnPlate(label) => {
                write!(f, "{label:?} is left on the plate (leave_labels)")
            }
        }
    }
}

/// An item left out of a selection, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The item's id.
    pub item_id: String,
    /// Why.
    pub reason: SkipReason,
}

/// The chosen (item, action).
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Index of the item in the list given.
    pub index: usize,
    /// The item's id.
    pub item_id: String,
    /// The item's label (food kind).
    pub label: String,
    /// The item's environment (FoodItem constant).
    pub environment: u8,
    /// The action.
    pub action: Action,
    /// SPANet's predicted success of this action on this item.
    pub predicted_success: f64,
    /// The policy's score of the choice (the rate for greedy; the upper confidence bound for
    /// LinUCB; the rate for an epsilon-greedy exploration pick).
    pub score: f64,
    /// True when epsilon-greedy picked at random.
    pub explored: bool,
    /// Items that were not candidates, with the reasons.
    pub skipped: Vec<Skipped>,
}

/// Why nothing could be chosen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SelectError {
    /// No item is a candidate.
    #[error(
        "no item can be chosen ({} items, all skipped{})",
        .skipped.len(),
        list_reasons(.skipped)
    )]
    NoCandidates {
        /// Every item and why it was skipped.
        skipped: Vec<Skipped>,
    },
    /// The requested item id is not in the list.
    #[error("item {id:?} is not among the scored items")]
    ItemNotFound {
        /// The id asked for.
        id: String,
    },
    /// The requested item is in the list but cannot be chosen.
    #[error("item {id:?} cannot be chosen: {reason}")]
    ItemUnusable {
        /// The id asked for.
        id: String,
        /// Why.
        reason: SkipReason,
    },
}

fn list_reasons(skipped: &[Skipped]) -> String {
    skipped
        .iter()
        .map(|s| format!("; {}: {}", s.item_id, s.reason))
        .collect()
}

/// A bad setting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SelectorError {
    /// A parameter is out of range or inconsistent.
    #[error("invalid selector parameters: {0}")]
    InvalidParams(String),
}

/// What a selector has learnt and where its exploration stands, as plain numbers (a state
/// file holds this): LinUCB's arms, and the generator that draws epsilon-greedy's and
/// random_action's choices. [`Selector::learnt`] takes it, [`Selector::restore`] puts it
/// back, after which the selector chooses exactly as the one it was taken from.
#[derive(Debug, Clone, PartialEq)]
pub struct LearntState {
    /// The generator's (state, increment).
    pub rng: (u64, u64),
    /// LinUCB only: its context length, regularisation and one entry per action (action
    /// order VS0..TA90); None for the other policies.
    pub bandit: Option<BanditState>,
}

/// LinUCB's learnt numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct BanditState {
    /// Context length.
    pub dim: usize,
    /// The regularisation the arms were built with.
    pub lambda: f64,
    /// Per action, in [`Action::ALL`] order.
    pub arms: Vec<ArmState>,
}

/// One action's ridge regression: `A⁻¹` (row-major, dim x dim), `b`, trials learnt.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    /// `A⁻¹`, row-major.
    pub a_inv: Vec<f64>,
    /// `b`.
    pub b: Vec<f64>,
    /// Outcomes learnt.
    pub trials: usize,
}

/// Why a [`LearntState`] does not fit a selector.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateMismatch {
    /// LinUCB state for a selector without LinUCB, or the other way round.
    #[error("the state is for {state}, the selector runs {selector}")]
    Policy {
        /// What the state holds.
        state: &'static str,
        /// What the selector runs.
        selector: &'static str,
    },
    /// A different context length or regularisation than the selector's parameters.
    #[error("the state's {what} is {state}, the selector's {selector}")]
    Shape {
        /// Which figure.
        what: &'static str,
        /// The state's.
        state: String,
        /// The selector's.
        selector: String,
    },
    /// Numbers that cannot be a bandit's (wrong counts, not finite, an even increment).
    #[error("the state is not valid: {0}")]
    Invalid(String),
}

/// What [`Selector::observe`] did with a trial.
#[derive(Debug, Clone, PartialEq)]
pub enum Observed {
    /// The bandit learnt from it (the matching selection's context).
    Learnt,
    /// The policy does not learn; the matching selection was forgotten.
    NotLearning,
    /// No remembered selection matches the trial's item, environment and action (the
    /// attempt was not chosen by this selector, or too long ago), or no trial learnt from
    /// matches a person's verdict: nothing learnt.
    NoMatchingSelection,
    /// A person's verdict agreed with the force check learnt from: nothing changed.
    Confirmed,
    /// A person's verdict disagreed with the force check: its reward was replaced.
    Corrected,
}

/// One action's ridge regression.
#[derive(Debug, Clone)]
struct Arm {
    a_inv: DMatrix<f64>,
    b: DVector<f64>,
    theta: DVector<f64>,
    trials: usize,
}

/// Disjoint LinUCB over the six actions (see the module documentation).
#[derive(Debug, Clone)]
pub struct LinUcb {
    alpha: f64,
    lambda: f64,
    dim: usize,
    arms: Vec<Arm>,
}

impl LinUcb {
    /// A bandit with no trials.
    pub fn new(params: &LinUcbParams) -> Result<Self, SelectorError> {
        let bad = |m: String| Err(SelectorError::InvalidParams(m));
        if !(params.alpha.is_finite() && params.alpha >= 0.0) {
            return bad(format!("LinUCB alpha must be >= 0, got {}", params.alpha));
        }
        if !(params.lambda.is_finite() && params.lambda > 0.0) {
            return bad(format!("LinUCB lambda must be > 0, got {}", params.lambda));
        }
        let dim = match params.features {
            Features::RatesAndBias => 7,
            Features::Custom { dim } if dim > 0 => dim,
            Features::Custom { .. } => return bad("custom feature length must be > 0".into()),
        };
        let mut arms = Vec::with_capacity(6);
        for a in 0..6 {
            let theta0 = match &params.prior {
                Prior::Zero => DVector::zeros(dim),
                Prior::SpanetRates => {
                    if params.features != Features::RatesAndBias {
                        return bad("the SpanetRates prior needs the RatesAndBias features".into());
                    }
                    let mut t = DVector::zeros(dim);
                    t[a] = 1.0;
                    t
                }
                Prior::Weights(rows) => {
                    let row = rows.get(a).filter(|r| r.len() == dim);
                    let Some(row) = row.filter(|r| r.iter().all(|v| v.is_finite())) else {
                        return bad(format!(
                            "prior weights must be 6 finite rows of {dim} values"
                        ));
                    };
                    DVector::from_column_slice(row)
                }
            };
            arms.push(Arm {
                a_inv: DMatrix::identity(dim, dim) / params.lambda,
                b: &theta0 * params.lambda,
                theta: theta0,
                trials: 0,
            });
        }
        Ok(Self {
            alpha: params.alpha,
            lambda: params.lambda,
            dim,
            arms,
        })
    }

    /// Context length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The regularisation.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The estimated success `θ_aᵀx` of `action` in context `x` (length [`Self::dim`]).
    pub fn estimate(&self, action: Action, x: &[f64]) -> f64 {
        let arm = &self.arms[action as usize];
        arm.theta.iter().zip(x).map(|(t, v)| t * v).sum()
    }

    /// The confidence half-width `α·sqrt(xᵀA⁻¹x)`.
    pub fn bonus(&self, action: Action, x: &[f64]) -> f64 {
        let arm = &self.arms[action as usize];
        let xv = DVector::from_column_slice(x);
        let q = (&arm.a_inv * &xv).dot(&xv);
        self.alpha * q.max(0.0).sqrt()
    }

    /// The upper confidence bound: estimate + bonus.
    pub fn ucb(&self, action: Action, x: &[f64]) -> f64 {
        self.estimate(action, x) + self.bonus(action, x)
    }

    /// Learns one outcome: `reward` (1 success, 0 failure) of `action` in context `x`.
    /// A context of the wrong length or not finite is ignored (returns false).
    pub fn update(&mut self, action: Action, x: &[f64], reward: f64) -> bool {
        if x.len() != self.dim || !x.iter().all(|v| v.is_finite()) || !reward.is_finite() {
            return false;
        }
        let arm = &mut self.arms[action as usize];
        let xv = DVector::from_column_slice(x);
        let ax = &arm.a_inv * &xv;
        let denom = 1.0 + xv.dot(&ax);
        arm.a_inv -= &ax * ax.transpose() / denom;
        arm.b += &xv * reward;
        arm.theta = &arm.a_inv * &arm.b;
        arm.trials += 1;
        true
    }

    /// Replaces the reward `old` learnt for `action` in context `x` by `new` (a person's
    /// verdict overriding the force check): the design matrix stays, `b` moves by
    /// `(new - old) x`. A context of the wrong length or not finite is ignored (false).
    pub fn replace_reward(&mut self, action: Action, x: &[f64], old: f64, new: f64) -> bool {
        if x.len() != self.dim || !x.iter().all(|v| v.is_finite()) || !(old - new).is_finite() {
            return false;
        }
        let arm = &mut self.arms[action as usize];
        arm.b += DVector::from_column_slice(x) * (new - old);
        arm.theta = &arm.a_inv * &arm.b;
        true
    }

    /// Outcomes learnt for `action`.
    pub fn trials(&self, action: Action) -> usize {
        self.arms[action as usize].trials
    }

    fn state(&self) -> BanditState {
        BanditState {
            dim: self.dim,
            lambda: self.lambda,
            arms: self
                .arms
                .iter()
                .map(|a| ArmState {
                    a_inv: a.a_inv.transpose().as_slice().to_vec(),
                    b: a.b.as_slice().to_vec(),
                    trials: a.trials,
                })
                .collect(),
        }
    }

    /// Every arm from `s`, checked first: nothing changes on an error.
    fn restore(&mut self, s: &BanditState) -> Result<(), StateMismatch> {
        if s.dim != self.dim {
            return Err(StateMismatch::Shape {
                what: "context length",
                state: s.dim.to_string(),
                selector: self.dim.to_string(),
            });
        }
        if s.lambda.to_bits() != self.lambda.to_bits() {
            return Err(StateMismatch::Shape {
                what: "linucb_lambda",
                state: s.lambda.to_string(),
                selector: self.lambda.to_string(),
            });
        }
        if s.arms.len() != self.arms.len() {
            return Err(StateMismatch::Invalid(format!(
                "{} arms, not {}",
                s.arms.len(),
                self.arms.len()
            )));
        }
        let d = self.dim;
        let mut arms = Vec::with_capacity(s.arms.len());
        for (k, a) in s.arms.iter().enumerate() {
            let name = Action::ALL[k];
            if a.a_inv.len() != d * d || a.b.len() != d {
                return Err(StateMismatch::Invalid(format!(
                    "{name}: A⁻¹ has {} values and b {}, for a context of {d}",
                    a.a_inv.len(),
                    a.b.len()
                )));
            }
            if !a.a_inv.iter().chain(&a.b).all(|v| v.is_finite()) {
                return Err(StateMismatch::Invalid(format!(
                    "{name}: a value is not finite"
                )));
            }
            let a_inv = DMatrix::from_row_slice(d, d, &a.a_inv);
            // A⁻¹ of a ridge regression is symmetric with a positive diagonal.
            let asym = (&a_inv - a_inv.transpose()).amax();
            if asym > 1e-9 * a_inv.amax().max(1.0) || (0..d).any(|i| a_inv[(i, i)] <= 0.0) {
                return Err(StateMismatch::Invalid(format!(
                    "{name}: A⁻¹ is not symmetric with a positive diagonal"
                )));
            }
            let b = DVector::from_column_slice(&a.b);
            arms.push(Arm {
                theta: &a_inv * &b,
                a_inv,
                b,
                trials: a.trials,
            });
        }
        self.arms = arms;
        Ok(())
    }
}

/// A selection remembered until its outcome arrives.
#[derive(Debug, Clone)]
struct Pending {
    item_id: String,
    food: String,
    environment: u8,
    action: Action,
    context: Vec<f64>,
}

/// A trial learnt from, kept so that a person's verdict on it can replace its reward.
#[derive(Debug, Clone)]
struct Judgeable {
    stamp: Time,
    item_id: String,
    action: Action,
    context: Vec<f64>,
    reward: f64,
}

/// A valid candidate item.
struct Candidate<'a> {
    index: usize,
    item: &'a ScoredItem,
    rates: [f64; 6],
    context: Vec<f64>,
}

/// The (item, action) selector: policy, exploration generator, bandit and pending outcomes.
#[derive(Debug, Clone)]
pub struct Selector {
    params: SelectorParams,
    rng: Pcg32,
    bandit: Option<LinUcb>,
    pending: VecDeque<Pending>,
    /// The latest trials learnt from, which a person's verdict may still correct.
    judgeable: VecDeque<Judgeable>,
}

impl Selector {
    /// A selector; checks the parameters.
    pub fn new(params: SelectorParams) -> Result<Self, SelectorError> {
        if !(params.max_age_s.is_finite() && params.max_age_s > 0.0) {
            return Err(SelectorError::InvalidParams(format!(
                "max_age_s must be > 0, got {}",
                params.max_age_s
            )));
        }
        let bandit = match &params.policy {
            Policy::Greedy | Policy::RandomAction => None,
            Policy::EpsilonGreedy { epsilon } => {
                if !(0.0..=1.0).contains(epsilon) {
                    return Err(SelectorError::InvalidParams(format!(
                        "epsilon must be in [0, 1], got {epsilon}"
                    )));
                }
                None
            }
            Policy::LinUcb(p) => Some(LinUcb::new(p)?),
            Policy::Thompson(t) => {
                t.check()?;
                None
            }
        };
        Ok(Self {
            rng: Pcg32::new(params.seed),
            params,
            bandit,
            pending: VecDeque::new(),
            judgeable: VecDeque::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SelectorParams {
        &self.params
    }

    /// Changes the age limit and, for epsilon-greedy, epsilon while the selector runs (the
    /// bandit and the pending outcomes stay). Nothing changes on an error.
    pub fn set_limits(&mut self, max_age_s: f64, epsilon: f64) -> Result<(), SelectorError> {
        if !(max_age_s.is_finite() && max_age_s > 0.0) {
            return Err(SelectorError::InvalidParams(format!(
                "max_age_s must be > 0, got {max_age_s}"
            )));
        }
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(SelectorError::InvalidParams(format!(
                "epsilon must be in [0, 1], got {epsilon}"
            )));
        }
        self.params.max_age_s = max_age_s;
        if let Policy::EpsilonGreedy { epsilon: e } = &mut self.params.policy {
            *e = epsilon;
        }
        Ok(())
    }

    /// The bandit (LinUCB only).
    pub fn bandit(&self) -> Option<&LinUcb> {
        self.bandit.as_ref()
    }

    /// What this selector has learnt and its generator (see [`LearntState`]).
    pub fn learnt(&self) -> LearntState {
        LearntState {
            rng: self.rng.to_parts(),
            bandit: self.bandit.as_ref().map(LinUcb::state),
        }
    }

    /// Continues from `s`, taken from a selector with the same policy and LinUCB shape
    /// (its exploration weight may differ). Nothing changes on an error.
    pub fn restore(&mut self, s: &LearntState) -> Result<(), StateMismatch> {
        let rng = Pcg32::from_parts(s.rng.0, s.rng.1)
            .ok_or_else(|| StateMismatch::Invalid("the generator's increment is even".into()))?;
        let kind = |linucb: bool| {
            if linucb {
                "linucb"
            } else {
                "a policy without a bandit"
            }
        };
        match (self.bandit.as_mut(), &s.bandit) {
            (Some(b), Some(state)) => b.restore(state)?,
            (None, None) => {}
            (mine, theirs) => {
                return Err(StateMismatch::Policy {
                    state: kind(theirs.is_some()),
                    selector: kind(mine.is_some()),
                })
            }
        }
        self.rng = rng;
        Ok(())
    }

    /// Chooses an (item, action) among `items` at time `now`: over all items, or only the
    /// item with id `request` (its best action).
    pub fn select(
        &mut self,
        items: &[ScoredItem],
        now: Time,
        request: Option<&str>,
    ) -> Result<Selection, SelectError> {
        let mut skipped = Vec::new();
        let mut candidates = Vec::new();
        for (index, item) in items.iter().enumerate() {
            match self.check(item, now) {
                Ok((rates, context)) => candidates.push(Candidate {
                    index,
                    item,
                    rates,
                    context,
                }),
                Err(reason) => skipped.push(Skipped {
                    item_id: item.item.id.clone(),
                    reason,
                }),
            }
        }
        if let Some(id) = request {
            let found: Vec<Candidate> = candidates
                .into_iter()
                .filter(|c| c.item.item.id == id)
                .collect();
            if found.is_empty() {
                return Err(match skipped.into_iter().find(|s| s.item_id == id) {
                    Some(s) => SelectError::ItemUnusable {
                        id: id.to_string(),
                        reason: s.reason,
                    },
                    None => SelectError::ItemNotFound { id: id.to_string() },
                });
            }
            // The same id twice (two frames): the newest.
            let newest = found.iter().map(|c| c.item.stamp).max();
            candidates = found
                .into_iter()
                .filter(|c| Some(c.item.stamp) == newest)
                .take(1)
                .collect();
        }
        if candidates.is_empty() {
            return Err(SelectError::NoCandidates { skipped });
        }
        let (pick, action, score, explored) = self.choose(&candidates);
        let c = &candidates[pick];
        self.remember(c, action);
        Ok(Selection {
            index: c.index,
            item_id: c.item.item.id.clone(),
            label: c.item.item.label.clone(),
            environment: c.item.item.environment,
            action,
            predicted_success: c.rates[action as usize],
            score,
            explored,
            skipped,
        })
    }

    /// Matches an attempt's outcome to the newest remembered selection of the same food,
    /// environment and action, and (LinUCB) learns from it.
    pub fn observe(&mut self, trial: &AcquisitionTrial) -> Observed {
        if trial.decided_by == AcquisitionTrial::DECIDED_BY_PERSON {
            return self.observe_verdict(trial);
        }
        let Some(action) = Action::from_index(trial.action) else {
            return Observed::NoMatchingSelection;
        };
        let food = normalise_food(&trial.food);
        let Some(at) = self.pending.iter().rposition(|p| {
            p.action == action
                && p.environment == trial.environment
                && if trial.item_id.is_empty() {
                    p.food == food
                } else {
                    p.item_id == trial.item_id
                }
        }) else {
            return Observed::NoMatchingSelection;
        };
        let Some(p) = self.pending.remove(at) else {
            return Observed::NoMatchingSelection;
        };
        let reward = if trial.success { 1.0 } else { 0.0 };
        match self.bandit.as_mut() {
            Some(b) => {
                b.update(action, &p.context, reward);
                self.judgeable.push_back(Judgeable {
                    stamp: trial.stamp,
                    item_id: trial.item_id.clone(),
                    action,
                    context: p.context,
                    reward,
                });
                while self.judgeable.len() > self.params.max_pending.max(1) {
                    self.judgeable.pop_front();
                }
                Observed::Learnt
            }
            None => Observed::NotLearning,
        }
    }

    /// A person's verdict on a trial learnt from (same stamp and item): its reward is
    /// replaced by the verdict's.
    fn observe_verdict(&mut self, verdict: &AcquisitionTrial) -> Observed {
        let Some(bandit) = self.bandit.as_mut() else {
            return Observed::NotLearning;
        };
        let Some(l) = self.judgeable.iter_mut().rev().find(|l| {
            l.stamp == verdict.stamp
                && l.item_id == verdict.item_id
                && Action::from_index(verdict.action) == Some(l.action)
        }) else {
            return Observed::NoMatchingSelection;
        };
        let reward = if verdict.success { 1.0 } else { 0.0 };
        if reward == l.reward {
            return Observed::Confirmed;
        }
        if !bandit.replace_reward(l.action, &l.context, l.reward, reward) {
            return Observed::NoMatchingSelection;
        }
        l.reward = reward;
        Observed::Corrected
    }

    /// Learns directly from an outcome in a known context (LinUCB; false otherwise).
    pub fn learn(&mut self, action: Action, context: &[f64], success: bool) -> bool {
        match self.bandit.as_mut() {
            Some(b) => b.update(action, context, if success { 1.0 } else { 0.0 }),
            None => false,
        }
    }

    /// The LinUCB context of an item under these parameters (the rates plus bias, or its
    /// custom features); the rates plus bias for the other policies.
    pub fn context(&self, item: &ScoredItem) -> Result<Vec<f64>, SkipReason> {
        let rates = check_rates(&item.item.success_rates)?;
        self.context_from(item, &rates)
    }

    fn context_from(&self, item: &ScoredItem, rates: &[f64; 6]) -> Result<Vec<f64>, SkipReason> {
        let custom = match &self.params.policy {
            Policy::LinUcb(LinUcbParams {
                features: Features::Custom { dim },
                ..
            }) => Some(*dim),
            _ => None,
        };
        match custom {
            None => {
                let mut x = rates.to_vec();
                x.push(1.0);
                Ok(x)
            }
            Some(dim) => {
                let Some(f) = &item.features else {
                    return Err(SkipReason::BadFeatures(format!(
                        "no feature vector (expected {dim} values)"
                    )));
                };
                if f.len() != dim {
                    return Err(SkipReason::BadFeatures(format!(
                        "{} values, expected {dim}",
                        f.len()
                    )));
                }
                if !f.iter().all(|v| v.is_finite()) {
                    return Err(SkipReason::BadFeatures("not finite".into()));
                }
                Ok(f.clone())
            }
        }
    }

    fn check(&self, item: &ScoredItem, now: Time) -> Result<([f64; 6], Vec<f64>), SkipReason> {
        if self.leaves(&item.item.label) {
            return Err(SkipReason::LeftOnPlate(item.item.label.clone()));
        }
        if let Some(h) = item.height_above_table_m {
            if h > self.params.max_height_above_table_m {
                return Err(SkipReason::NotOnPlate { height_m: h });
            }
        }
        let age_s = (now.to_nanos() - item.stamp.to_nanos()) as f64 * 1e-9;
        let max = self.params.max_age_s;
        if age_s > max {
            return Err(SkipReason::Stale {
                age_s,
                max_age_s: max,
            });
        }
        if -age_s > max {
            return Err(SkipReason::FromTheFuture { ahead_s: -age_s });
        }
        let pose = &item.item.pose;
        let (p, o) = (&pose.position, &pose.orientation);
        if ![p.x, p.y, p.z, o.x, o.y, o.z, o.w]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(SkipReason::NoPose("not finite".into()));
        }
        if p.z <= 0.0 {
            return Err(SkipReason::NoPose(format!(
                "depth {} m in the camera frame",
                p.z
            )));
        }
        if (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt() < 1e-6 {
            return Err(SkipReason::NoPose("zero quaternion".into()));
        }
        let rates = check_rates(&item.item.success_rates)?;
        let context = self.context_from(item, &rates)?;
        Ok((rates, context))
    }

    /// Whether `label` is one the person leaves on the plate.
    pub fn leaves(&self, label: &str) -> bool {
        label_in(label, &self.params.leave_labels)
    }

    /// (candidate index, action, score, explored).
    fn choose(&mut self, candidates: &[Candidate]) -> (usize, Action, f64, bool) {
        if let Policy::EpsilonGreedy { epsilon } = self.params.policy {
            if epsilon > 0.0 && self.rng.next_f64() < epsilon {
                let k = self.rng.below(candidates.len() * 6);
                let (i, a) = (k / 6, Action::ALL[k % 6]);
                return (i, a, candidates[i].rates[a as usize], true);
            }
        }
        if let Policy::Thompson(t) = self.params.policy {
            return self.thompson(candidates, &t);
        }
        let bandit = self.bandit.as_ref();
        let mut best: Option<(usize, Action, f64)> = None;
        for (i, c) in candidates.iter().enumerate() {
            for a in Action::ALL {
                let score = match bandit {
                    Some(b) => b.ucb(a, &c.context),
                    None => c.rates[a as usize],
                };
                let better = match best {
                    None => true,
                    Some((bi, ba, bs)) => match score.total_cmp(&bs) {
                        std::cmp::Ordering::Greater => true,
                        std::cmp::Ordering::Less => false,
                        std::cmp::Ordering::Equal => {
                            let (id, bid) = (&c.item.item.id, &candidates[bi].item.item.id);
                            id < bid || (id == bid && a < ba)
                        }
                    },
                };
                if better {
                    best = Some((i, a, score));
                }
            }
        }
        let (i, a, s) = best.unwrap_or((0, Action::Vs0, candidates[0].rates[0]));
        if self.params.policy == Policy::RandomAction {
            let a = Action::ALL[self.rng.below(6)];
            return (i, a, candidates[i].rates[a as usize], true);
        }
        (i, a, s, false)
    }

    /// Top-two Thompson sampling (see [`ThompsonParams`]): (candidate, action, its rate,
    /// whether it differs from the greedy choice of that item).
    fn thompson(
        &mut self,
        candidates: &[Candidate],
        t: &ThompsonParams,
    ) -> (usize, Action, f64, bool) {
        let mut best: Option<(usize, Action, f64)> = None;
        for (i, c) in candidates.iter().enumerate() {
            for a in Action::ALL {
                let draw = self.beta_draw(c.rates[a as usize], t.prior_trials);
                if best.is_none_or(|(_, _, d)| draw > d) {
                    best = Some((i, a, draw));
                }
            }
        }
        let (i, mut action, _) = best.unwrap_or((0, Action::Vs0, 0.0));
        let rates = candidates[i].rates;
        if self.rng.next_f64() >= t.leader {
            for _ in 0..MAX_CHALLENGER_DRAWS {
                let draws = rates.map(|p| self.beta_draw(p, t.prior_trials));
                let top = argmax(&draws);
                if top != action {
                    action = top;
                    break;
                }
            }
        }
        (i, action, rates[action as usize], argmax(&rates) != action)
    }

    /// A draw of Beta(k·p, k·(1−p)), p kept off 0 and 1 so both shapes stay > 0.
    fn beta_draw(&mut self, p: f64, k: f64) -> f64 {
        let p = p.clamp(1e-3, 1.0 - 1e-3);
        self.rng.beta(k * p, k * (1.0 - p))
    }

    fn remember(&mut self, c: &Candidate, action: Action) {
        self.pending.push_back(Pending {
            item_id: c.item.item.id.clone(),
            food: normalise_food(&c.item.item.label),
            environment: c.item.item.environment,
            action,
            context: c.context.clone(),
        });
        while self.pending.len() > self.params.max_pending.max(1) {
            self.pending.pop_front();
        }
    }
}

/// The action of the highest of six values (the first on a tie).
fn argmax(values: &[f64; 6]) -> Action {
    let k = (0..6).fold(0, |b, k| if values[k] > values[b] { k } else { b });
    Action::ALL[k]
}

/// Six finite rates in [0, 1].
fn check_rates(rates: &[f32]) -> Result<[f64; 6], SkipReason> {
    if rates.len() != 6 {
        return Err(SkipReason::BadRates(format!(
            "{} values, expected 6",
            rates.len()
        )));
    }
    let mut out = [0.0; 6];
    for (i, (&r, o)) in rates.iter().zip(out.iter_mut()).enumerate() {
        if !r.is_finite() || !(0.0..=1.0).contains(&r) {
            return Err(SkipReason::BadRates(format!(
                "{} = {r} is not in [0, 1]",
                Action::ALL[i]
            )));
        }
        *o = r as f64;
    }
    Ok(out)
}
