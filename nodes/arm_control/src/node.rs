//! The node's decisions around the [`Controller`], free of DDS: the software tare of the
//! F/T sensor, the AcquireFood goal lifecycle (one goal at a time: accept or reject, ask
//! the action selector, cancel, the results and statuses kept for late clients), the
//! status a goal ends with (from the selector's status code or the controller's outcome,
//! never from message text), the shutdown hold and the safety diagnostics. `main.rs` hands
//! it what arrives and sends what it returns. `R` is the transport's request id (the
//! shell's `RmwRequestId`), opaque here: the node only compares it.

use std::collections::VecDeque;

use feeding_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use feeding_msgs::feeding::{
    AcquireFoodFeedback, AcquireFoodGoal, AcquireFoodResult, AcquisitionTarget, AcquisitionTrial,
    FoodItemArray, SelectTargetRequest, SelectTargetResponse,
};
use feeding_node_shell::goal_server::{GoalBook, ResultAnswer};
use ros2_client::action_msgs::{GoalInfo, GoalStatus, GoalStatusEnum};
use ros2_client::builtin_interfaces::Time;
use ros2_client::unique_identifier_msgs::UUID;

use crate::command::Command;
use crate::controller::{Controller, JointStateSample, Target, TickInput};
use crate::goal_status_of_no_target;

/// Goals whose status and result are kept for clients that ask late.
pub const KEPT_GOALS: usize = 20;

/// The F/T sensor tared in software: the bias is the mean of the first `samples` finite
/// samples that arrive after [`SoftwareTare::request`] (the arm is still then), however
/// long they take to come (the controller gives up after its own tare timeout).
#[derive(Debug, Clone)]
pub struct SoftwareTare {
    samples: usize,
    window: VecDeque<[f64; 6]>,
    bias: [f64; 6],
    pending: bool,
}

impl SoftwareTare {
    /// A tare over `samples` samples (at least one); no bias until the first tare.
    pub fn new(samples: usize) -> Self {
        let samples = samples.max(1);
        Self {
            samples,
            window: VecDeque::with_capacity(samples + 1),
            bias: [0.0; 6],
            pending: false,
        }
    }

    /// Starts a tare: only samples from now on count.
    pub fn request(&mut self) {
        self.window.clear();
        self.pending = true;
    }

    /// Gives up a tare that has not completed (the attempt ended); the bias stays.
    pub fn abandon(&mut self) {
        self.pending = false;
    }

    /// Whether a tare is waiting for samples.
    pub fn pending(&self) -> bool {
        self.pending
    }

    /// The bias subtracted from every sample.
    pub fn bias(&self) -> [f64; 6] {
        self.bias
    }

    /// One raw sample: the sample with the bias taken off, and whether a tare completed
    /// with it (the new bias already applies to it). A non-finite sample never enters
    /// the mean; it is passed on (the safety monitor stops on it).
    pub fn push(&mut self, raw: [f64; 6]) -> ([f64; 6], bool) {
        if raw.iter().all(|v| v.is_finite()) {
            self.window.push_back(raw);
            while self.window.len() > self.samples {
                self.window.pop_front();
            }
        }
        let mut completed = false;
        if self.pending && self.window.len() >= self.samples {
            let n = self.window.len() as f64;
            for (k, b) in self.bias.iter_mut().enumerate() {
                *b = self.window.iter().map(|s| s[k]).sum::<f64>() / n;
            }
            self.pending = false;
            completed = true;
        }
        let mut tared = raw;
        for (v, b) in tared.iter_mut().zip(&self.bias) {
            *v -= b;
        }
        (tared, completed)
    }
}

/// Where the current goal is.
enum GoalState<R> {
    /// No goal.
    Idle,
    /// Accepted; the request to the selector is being sent.
    Asking { goal: UUID },
    /// Waiting for the selector's answer to `request`, asked at `since_ns`.
    Selecting {
        goal: UUID,
        request: R,
        since_ns: u64,
    },
    /// The controller runs it, for `target`.
    Executing {
        goal: UUID,
        target: AcquisitionTarget,
    },
}

impl<R> GoalState<R> {
    fn goal(&self) -> Option<UUID> {
        match self {
            GoalState::Idle => None,
            GoalState::Asking { goal }
            | GoalState::Selecting { goal, .. }
            | GoalState::Executing { goal, .. } => Some(*goal),
        }
    }
}

/// Why a goal with a selector's answer does not start: its result status and reason.
struct Refused {
    status: u8,
    reason: String,
}

/// The answer to a goal request.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalAnswer {
    /// Another goal is running (one at a time).
    Rejected,
    /// Accepted: send this request to the action selector, then call
    /// [`ArmNode::selector_asked`].
    Accepted(SelectTargetRequest),
}

/// What a control tick gives the shell to send.
#[derive(Debug, Default)]
pub struct TickEffects {
    /// Trajectories to send, in order.
    pub commands: Vec<Command>,
    /// Feedback for the executing goal.
    pub feedback: Option<(UUID, AcquireFoodFeedback)>,
    /// The trial to publish (an attempt carried out to the end).
    pub trial: Option<AcquisitionTrial>,
    /// The goal that ended in this tick, with its result.
    pub finished: Option<(UUID, AcquireFoodResult)>,
}

/// Tick-to-tick intervals of the control loop since the last diagnostics.
#[derive(Debug, Clone, Default)]
pub struct LoopTiming {
    last_ns: Option<u64>,
    intervals_us: Vec<u64>,
}

impl LoopTiming {
    /// A tick at `mono_ns` (a monotonic clock).
    pub fn tick(&mut self, mono_ns: u64) {
        if let Some(prev) = self.last_ns.replace(mono_ns) {
            if self.intervals_us.len() < 10_000 {
                self.intervals_us.push(mono_ns.saturating_sub(prev) / 1_000);
            }
        }
    }

    /// (rate Hz, p50, p99, max ms) over a `window_s` window; starts a new window.
    pub fn take(&mut self, window_s: f64) -> (f64, f64, f64, f64) {
        let mut v = std::mem::take(&mut self.intervals_us);
        v.sort_unstable();
        let pct = |p: f64| match v.len() {
            0 => f64::NAN,
            n => v[((n - 1) as f64 * p).round() as usize] as f64 / 1e3,
        };
        (
            v.len() as f64 / window_s.max(1e-9),
            pct(0.5),
            pct(0.99),
            pct(1.0),
        )
    }
}

/// The node's state and decisions (see the module doc).
pub struct ArmNode<R> {
    ctl: Controller,
    tare: SoftwareTare,
    selector_timeout_ns: u64,
    state: GoalState<R>,
    cancel: bool,
    latest_js: Option<JointStateSample>,
    latest_scored: Option<FoodItemArray>,
    goals: GoalBook<AcquireFoodResult, R>,
    stops: u64,
}

fn result_with(status: u8, target: AcquisitionTarget, food_on_fork: bool) -> AcquireFoodResult {
    AcquireFoodResult {
        status,
        target,
        food_on_fork,
        ..AcquireFoodResult::default()
    }
}

/// The action status of a finished goal's result.
pub fn goal_status_of_result(status: u8) -> GoalStatusEnum {
    match status {
        AcquireFoodResult::SUCCESS => GoalStatusEnum::Succeeded,
        AcquireFoodResult::CANCELED => GoalStatusEnum::Canceled,
        _ => GoalStatusEnum::Aborted,
    }
}

impl<R: Copy + PartialEq> ArmNode<R> {
    /// The node around `ctl`, taring over `tare_samples` samples, giving the selector
    /// `selector_timeout_ns` to answer.
    pub fn new(ctl: Controller, tare_samples: usize, selector_timeout_ns: u64) -> Self {
        Self {
            ctl,
            tare: SoftwareTare::new(tare_samples),
            selector_timeout_ns,
            state: GoalState::Idle,
            cancel: false,
            latest_js: None,
            latest_scored: None,
            goals: GoalBook::new(KEPT_GOALS),
            stops: 0,
        }
    }

    /// The controller (phase, force, safety state).
    pub fn controller(&self) -> &Controller {
        &self.ctl
    }

    /// The software tare.
    pub fn tare(&self) -> &SoftwareTare {
        &self.tare
    }

    /// Immediate stops sent from a wrench sample since the start.
    pub fn stops(&self) -> u64 {
        self.stops
    }

    /// The goal accepted and not yet finished.
    pub fn current_goal(&self) -> Option<UUID> {
        self.state.goal()
    }

    /// A new selector timeout (the one dynamic parameter).
    pub fn set_selector_timeout_ns(&mut self, ns: u64) {
        self.selector_timeout_ns = ns;
    }

    /// A joint state, already mapped onto the chain's joints.
    pub fn on_joint_state(&mut self, js: JointStateSample) {
        self.latest_js = Some(js);
    }

    /// The newest scored items (the item of a target is looked up here).
    pub fn on_scored(&mut self, items: FoodItemArray) {
        self.latest_scored = Some(items);
    }

    /// A raw wrench sample [fx, fy, fz, tx, ty, tz] that arrived at `arrival_ns`: tared,
    /// checked by the controller the moment it arrives; a stop to send at once if it trips.
    pub fn on_wrench(&mut self, arrival_ns: u64, raw: [f64; 6]) -> Option<Command> {
        let (tared, completed) = self.tare.push(raw);
        if completed {
            self.ctl.tare_done(true);
        }
        let stop = self.ctl.on_wrench(arrival_ns, tared);
        if stop.is_some() {
            self.stops += 1;
        }
        stop
    }

    /// A goal request: accepted only when no goal is running.
    pub fn on_goal(&mut self, goal: UUID, request: &AcquireFoodGoal, stamp: Time) -> GoalAnswer {
        if self.state.goal().is_some() {
            return GoalAnswer::Rejected;
        }
        self.goals
            .set_status(goal, GoalStatusEnum::Executing, stamp);
        self.cancel = false;
        self.state = GoalState::Asking { goal };
        GoalAnswer::Accepted(SelectTargetRequest {
            item_id: request.item_id.clone(),
        })
    }

    /// The request of [`GoalAnswer::Accepted`] went out as `request` at `mono_ns` (or could
    /// not be sent: the goal ends as PERCEPTION_FAILED).
    pub fn selector_asked(&mut self, sent: Result<R, String>, mono_ns: u64) {
        let GoalState::Asking { goal } = self.state else {
            return;
        };
        match sent {
            Ok(request) => {
                self.state = GoalState::Selecting {
                    goal,
                    request,
                    since_ns: mono_ns,
                }
            }
            Err(why) => {
                log::warn!(target: "feeding", "cannot ask the action selector: {why}");
                let result = AcquireFoodResult {
                    reason: format!("cannot ask the action selector: {why}"),
                    ..result_with(
                        AcquireFoodResult::PERCEPTION_FAILED,
                        Default::default(),
                        false,
                    )
                };
                self.finish(goal, result);
            }
        }
    }

    /// The selector request whose answer is awaited.
    pub fn awaited_request(&self) -> Option<R> {
        match &self.state {
            GoalState::Selecting { request, .. } => Some(*request),
            _ => None,
        }
    }

    /// A cancel request: the goal now canceling (one goal at a time, so it is the one
    /// meant), or None when there is none (UNKNOWN_GOAL).
    pub fn on_cancel(&mut self, stamp: Time) -> Option<GoalInfo> {
        let goal = self.state.goal()?;
        self.goals
            .set_status(goal, GoalStatusEnum::Canceling, stamp);
        self.cancel = true;
        Some(GoalInfo {
            goal_id: goal,
            stamp,
        })
    }

    /// While selecting at `mono_ns`: the selector's answer to the awaited request, if one
    /// came. A cancel wins over the answer; no answer within the timeout ends the goal.
    /// The controller clock reads `now_ns`. Returns the goal that ended, with its result.
    pub fn on_selector(
        &mut self,
        answer: Option<SelectTargetResponse>,
        now_ns: u64,
        mono_ns: u64,
    ) -> Option<(UUID, AcquireFoodResult)> {
        let GoalState::Selecting { goal, since_ns, .. } = self.state else {
            return None;
        };
        let result = if self.cancel {
            result_with(AcquireFoodResult::CANCELED, Default::default(), false)
        } else if let Some(resp) = answer {
            match self.start(&resp, now_ns) {
                Ok(()) => {
                    self.state = GoalState::Executing {
                        goal,
                        target: resp.target,
                    };
                    return None;
                }
                Err(Refused { status, reason }) => AcquireFoodResult {
                    reason,
                    ..result_with(status, resp.target, false)
                },
            }
        } else if mono_ns.saturating_sub(since_ns) > self.selector_timeout_ns {
            AcquireFoodResult {
                reason: format!(
                    "no answer from the action selector in {:.1} s",
                    self.selector_timeout_ns as f64 / 1e9
                ),
                ..result_with(
                    AcquireFoodResult::PERCEPTION_FAILED,
                    Default::default(),
                    false,
                )
            }
        } else {
            return None;
        };
        if result.status != AcquireFoodResult::CANCELED {
            log::warn!(target: "feeding", "goal not started: {}", result.reason);
        }
        self.finish(goal, result.clone());
        Some((goal, result))
    }

    /// Starts the controller on the selector's answer, or why the goal ends instead: the
    /// selector's status code says why there is no target; an item missing from the newest
    /// scored items, no joint state, a target that cannot be planned or a start the
    /// controller refuses say theirs.
    fn start(&mut self, resp: &SelectTargetResponse, now_ns: u64) -> Result<(), Refused> {
        let refused = |status: u8, reason: String| Refused { status, reason };
        if !resp.success {
            let status = goal_status_of_no_target(resp.status);
            return Err(refused(status, format!("no target: {}", resp.message)));
        }
        let item = self
            .latest_scored
            .as_ref()
            .and_then(|s| s.items.iter().find(|i| i.id == resp.target.item_id));
        let Some(item) = item else {
            let why = format!(
                "item {:?} is not in the newest scored items",
                resp.target.item_id
            );
            return Err(refused(AcquireFoodResult::PERCEPTION_FAILED, why));
        };
        let Some(js) = self.latest_js.as_ref() else {
            let why = "no joint state received".to_string();
            return Err(refused(AcquireFoodResult::MOTION_FAILED, why));
        };
        let target = Target::from_acquisition_target(
            &resp.target,
            &item.label,
            item.environment,
            &self.ctl.config().geometry,
        )
        .map_err(|e| refused(AcquireFoodResult::PLANNING_FAILED, e.to_string()))?;
        self.ctl
            .start(target, now_ns, js)
            .map_err(|e| refused(e.status(), e.to_string()))
    }

    /// One control tick at `now_ns`: the controller's commands, the feedback, the trial and
    /// the goal's end.
    pub fn tick(&mut self, now_ns: u64) -> TickEffects {
        let out = self.ctl.tick(
            now_ns,
            TickInput {
                joint_state: self.latest_js.as_ref(),
                wrench: &[],
                cancel_requested: self.cancel,
            },
        );
        if out.tare_request {
            self.tare.request();
        }
        if !self.ctl.is_active() {
            self.tare.abandon();
        }
        let mut fx = TickEffects {
            commands: out.commands,
            ..TickEffects::default()
        };
        let GoalState::Executing { goal, target } = &self.state else {
            return fx;
        };
        let goal = *goal;
        if let Some(fb) = out.feedback {
            let f = AcquireFoodFeedback {
                phase: fb.phase.to_string(),
                force_n: fb.force_n as f32,
            };
            fx.feedback = Some((goal, f));
        }
        if let Some(done) = out.done {
            let mut target = target.clone();
            target.action = done.action.index();
            fx.trial = done.trial;
            let result = AcquireFoodResult {
                peak_force_n: done.peak_force_n as f32,
                reason: done.reason,
                ..result_with(done.status, target, done.food_on_fork)
            };
            self.finish(goal, result.clone());
            fx.finished = Some((goal, result));
        }
        fx
    }

    /// The arm's controller failed a command (refused, aborted, no answer): the hold to
    /// send, unless the failed command was itself a hold (the shell then cancelled every
    /// controller goal, which holds).
    pub fn command_failed(&mut self, now_ns: u64, reason: &str, was_hold: bool) -> Option<Command> {
        let hold = self.ctl.command_failed(now_ns, reason)?;
        (!was_hold).then_some(hold)
    }

    /// A result request for `goal`: answered by [`ArmNode::due_results`] once the goal is
    /// done (at once for a goal this node does not have).
    pub fn on_result_request(&mut self, goal: UUID, request: R) {
        self.goals.on_result_request(goal, request);
    }

    /// The result requests that can be answered now ([`GoalBook::due`]).
    pub fn due_results(&mut self) -> Vec<ResultAnswer<AcquireFoodResult, R>> {
        self.goals.due(self.state.goal())
    }

    /// The kept goals' statuses (for the transient-local status topic).
    pub fn statuses(&self) -> Vec<GoalStatus> {
        self.goals.statuses()
    }

    /// The hold to send when the node stops with the arm moving.
    pub fn shutdown_hold(&self, now_ns: u64) -> Option<Command> {
        self.ctl.shutdown_hold(now_ns)
    }

    /// The safety state for `/diagnostics`: ERROR with the stop's reason while stopped.
    pub fn diagnostics(&self, timing: (f64, f64, f64, f64)) -> DiagnosticStatus {
        let stopped = self.ctl.monitor().stopped().map(ToString::to_string);
        let (rate_hz, p50_ms, p99_ms, max_ms) = timing;
        let kv = |key: &str, value: String| KeyValue {
            key: key.into(),
            value,
        };
        DiagnosticStatus {
            level: if stopped.is_some() {
                DiagnosticStatus::ERROR
            } else {
                DiagnosticStatus::OK
            },
            name: "arm_control: safety".into(),
            message: stopped.unwrap_or_else(|| "ok".into()),
            hardware_id: "forque".into(),
            values: vec![
                kv("phase", self.ctl.phase().name().into()),
                kv("force_n", format!("{:.2}", self.ctl.force_n())),
                kv("stops", self.stops.to_string()),
                kv("loop_rate_hz", format!("{rate_hz:.1}")),
                kv("loop_period_p50_ms", format!("{p50_ms:.3}")),
                kv("loop_period_p99_ms", format!("{p99_ms:.3}")),
                kv("loop_period_max_ms", format!("{max_ms:.3}")),
            ],
        }
    }

    /// The one way a goal ends: its status, its result kept, back to idle.
    fn finish(&mut self, goal: UUID, result: AcquireFoodResult) {
        let status = goal_status_of_result(result.status);
        log::info!(target: "feeding", "goal done: status {} food on fork {} item {:?} action {}{}",
            result.status, result.food_on_fork, result.target.item_id, result.target.action,
            if result.reason.is_empty() { String::new() } else { format!(": {}", result.reason) });
        self.goals.finish(goal, status, result);
        self.state = GoalState::Idle;
        self.cancel = false;
    }
}
