//! `feeding-arm-control`: the ROS shell around [`feeding_arm_control::Controller`]. Hosts
//! the action `/feeding/acquire_food` (`feeding_msgs/action/AcquireFood`, one goal at a
//! time); for a goal it asks `/feeding/select_target` for a target, looks the item up in the
//! newest `/feeding/food_items/scored` (food and environment), and runs the controller at
//! `control_rate_hz`: commands on `/jaco_arm_controller/joint_trajectory` (or, with
//! `trajectory_output: action`, as goals of `/jaco_arm_controller/follow_joint_trajectory`:
//! `command_sink.rs`), every wrench
//! sample of `/wireless_ft/ftSensor3` checked the moment it arrives (a hold goes out at
//! once), feedback with the phase and force, the result, and an `AcquisitionTrial` on
//! `/feeding/acquisition/trials`. The F/T sensor is tared in software (the mean of the last
//! `tare_samples` samples while the arm is still). Safety state on `/diagnostics` at 1 Hz.
//! A cancel request stops the current goal (one goal at a time, so it is the one meant).

mod command_sink;

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use command_sink::CommandSink;
use feeding_arm_control::controller::{JointStateSample, Target, TickInput};
use feeding_arm_control::{params, Controller, ControllerConfig};
use feeding_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use feeding_msgs::feeding::{
    AcquireFoodFeedback, AcquireFoodGoal, AcquireFoodResult, AcquisitionTrial, FoodItemArray,
    SelectTargetRequest, SelectTargetResponse,
};
use feeding_msgs::geometry_msgs::WrenchStamped;
use feeding_msgs::rosgraph_msgs::Clock as ClockMsg;
use feeding_msgs::sensor_msgs::JointState;
use feeding_node_shell::clock::NodeClock;
use feeding_node_shell::drain::{drain, drain_with};
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::node::Wire;
use feeding_node_shell::qos::History;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use feeding_robot_model::{Chain, RobotModel};
use ros2_client::action_msgs::{
    CancelGoalResponse, CancelGoalResponseEnum, GoalInfo, GoalStatus, GoalStatusArray,
    GoalStatusEnum,
};
use ros2_client::dds::Subscription;
use ros2_client::unique_identifier_msgs::UUID;
use ros2_client::{builtin_interfaces, service::request_id::RmwRequestId};
use rustdds::mio1::{Events, Interest, Poll, Token};

fn main() {
    let shell = NodeShell::start_or_exit("feeding-arm-control", "arm_control", &params::decls());
    let cfg = match params::config(&shell.config.params) {
        Ok(c) => c,
        Err(e) => {
            log::error!(target: "feeding", "{e}");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(shell, cfg, ShutdownFlag::install().unwrap_or_default()) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

/// Where the current goal is.
enum GoalState {
    /// No goal.
    Idle,
    /// Waiting for the selector's answer to request `request`.
    Selecting {
        goal: UUID,
        request: RmwRequestId,
        since: Instant,
    },
    /// The controller runs it.
    Executing { goal: UUID },
}

struct Goals {
    statuses: VecDeque<GoalStatus>,
    results: Vec<(UUID, GoalStatusEnum, AcquireFoodResult)>,
    waiting: Vec<(UUID, RmwRequestId)>,
}

impl Goals {
    fn set(&mut self, goal: UUID, status: GoalStatusEnum) {
        if let Some(s) = self
            .statuses
            .iter_mut()
            .find(|s| s.goal_info.goal_id == goal)
        {
            s.status = status;
        } else {
            self.statuses.push_back(GoalStatus {
                goal_info: GoalInfo {
                    goal_id: goal,
                    stamp: builtin_interfaces::Time::now(),
                },
                status,
            });
            while self.statuses.len() > 20 {
                self.statuses.pop_front();
            }
        }
    }
}

#[allow(clippy::too_many_lines)]
fn run(mut shell: NodeShell, cfg: ControllerConfig, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let urdf = p.string("urdf_path")?;
    let (base, tip) = (p.string("base_frame")?, p.string("tip_frame")?);
    let mut selector_timeout = Duration::from_secs_f64(p.f64("selector_timeout_s")?);
    let tare_samples = p.i64("tare_samples")?.max(1) as usize;
    let (output, controller_rmw) = (p.string("trajectory_output")?, p.string("controller_rmw")?);
    let controller_timeout_s = p.f64("controller_timeout_s")?;
    let model = RobotModel::from_file(&urdf).with_context(|| format!("URDF {urdf}"))?;
    let chain: Chain = model
        .chain(&base, &tip)
        .with_context(|| format!("chain {base} -> {tip}"))?;
    let period = Duration::from_nanos(cfg.control_period_ns.max(1_000_000));
    let geometry = cfg.geometry.clone();
    let mut ctl = Controller::new(chain.clone(), cfg);
    // use_sim_time: the simulator's /clock, and each sample's stamp as its arrival time.
    let mut clock = NodeClock::new(p.bool("use_sim_time")?);
    let clock_sub: Option<Subscription<ClockMsg>> = if clock.is_simulated() {
        Some(shell.subscription("/clock", &qos::sensor_data())?)
    } else {
        None
    };

    // Best effort as the drivers publish, but a deep history: every sample of a burst (a
    // loaded machine, a simulator catching up) is checked, none is overwritten unread.
    let burst_tolerant = qos::sensor_data().history(History::KeepLast { depth: 200 });
    let mut joints: Subscription<JointState> =
        shell.subscription("/joint_states", &burst_tolerant)?;
    let mut wrench: Subscription<WrenchStamped> =
        shell.subscription("/wireless_ft/ftSensor3", &burst_tolerant)?;
    let scored: Subscription<FoodItemArray> =
        shell.subscription("/feeding/food_items/scored", &qos::default_qos())?;
    let mut commands = match output.as_str() {
        "action" => {
            let mapping = match controller_rmw.as_str() {
                "rmw_fastrtps_cpp" => ros2_client::ServiceMapping::Enhanced,
                _ => ros2_client::ServiceMapping::Cyclone,
            };
            CommandSink::action(&mut shell, mapping, controller_timeout_s)?
        }
        _ => CommandSink::topic(&mut shell)?,
    };
    let trials =
        shell.publisher::<AcquisitionTrial>("/feeding/acquisition/trials", &qos::reliable(50))?;
    let diagnostics = shell.publisher::<DiagnosticArray>("/diagnostics", &qos::default_qos())?;
    let selector = shell.client::<SelectTargetRequest, SelectTargetResponse>(
        "/feeding/select_target",
        "feeding_msgs/srv/SelectTarget",
    )?;
    let server = shell.action_server::<AcquireFoodGoal, AcquireFoodResult, AcquireFoodFeedback>(
        "/feeding/acquire_food",
        "feeding_msgs/action/AcquireFood",
    )?;
    let mut poll = Poll::new()?;
    poll.registry()
        .register(&mut wrench, Token(0), Interest::READABLE)?;
    poll.registry()
        .register(&mut joints, Token(1), Interest::READABLE)?;
    let mut events = Events::with_capacity(16);
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    log::info!(target: "feeding", "arm control: chain {base} -> {tip}, {} Hz; action /feeding/acquire_food; commands: {}",
        1e9 / period.as_nanos() as f64, commands.describe());

    let mut latest_js: Option<JointStateSample> = None;
    let mut latest_scored: Option<FoodItemArray> = None;
    let mut raw: VecDeque<[f64; 6]> = VecDeque::with_capacity(tare_samples + 1);
    let mut bias = [0.0f64; 6];
    let mut tare_pending = false;
    let mut state = GoalState::Idle;
    let mut executing_target: Option<feeding_msgs::feeding::AcquisitionTarget> = None;
    let mut cancel = false;
    let mut goals = Goals {
        statuses: VecDeque::new(),
        results: Vec::new(),
        waiting: Vec::new(),
    };
    let mut next_tick = Instant::now();
    let mut last_diag = Instant::now();
    let mut last_status = Instant::now();
    let mut stops = 0u64;
    // Control loop timing since the last diagnostics: tick-to-tick intervals (us).
    let mut last_tick: Option<Instant> = None;
    let mut tick_intervals_us: Vec<u64> = Vec::with_capacity(200);
    let t0 = Instant::now();
    let mono_ns = move || t0.elapsed().as_nanos() as u64;
    while !shutdown.requested() {
        let wait = next_tick.saturating_duration_since(Instant::now());
        feeding_node_shell::shutdown::poll_events(&mut poll, &mut events, wait)?;
        // Only the selector timeout is dynamic: the safety limits are read at start only,
        // so nobody can raise them over the network while the fork is near a face.
        if let Some(p) = shell.params_changed() {
            if let Ok(s) = p.f64("selector_timeout_s") {
                selector_timeout = Duration::from_secs_f64(s);
                log::info!(target: "feeding", "selector_timeout_s {s}");
            }
        }
        if let Some(sub) = &clock_sub {
            drain(
                sub,
                10_000,
                |c| clock.on_clock(&c.clock),
                |e| limiter.warn("clock", format_args!("/clock does not decode: {e:?}")),
            );
        }
        // Wrench first: a sample over the limit gets its hold at once.
        drain_with(
            &wrench,
            10_000,
            &mut limiter,
            |limiter, w| {
                let (f, t) = (&w.wrench.force, &w.wrench.torque);
                let sample = [f.x, f.y, f.z, t.x, t.y, t.z];
                if sample.iter().all(|v| v.is_finite()) {
                    raw.push_back(sample);
                    while raw.len() > tare_samples {
                        raw.pop_front();
                    }
                }
                // Software tare: the mean of `tare_samples` samples taken after the
                // request (the arm is still), however long they take to come; the
                // controller gives up after its tare timeout.
                if tare_pending && raw.len() >= tare_samples {
                    let n = raw.len() as f64;
                    for (k, b) in bias.iter_mut().enumerate() {
                        *b = raw.iter().map(|s| s[k]).sum::<f64>() / n;
                    }
                    tare_pending = false;
                    ctl.tare_done(true);
                }
                let mut tared = sample;
                for (v, b) in tared.iter_mut().zip(&bias) {
                    *v -= b;
                }
                let arrival = clock.arrival_ns(&w.header.stamp);
                if let Some(cmd) = ctl.on_wrench(arrival, tared) {
                    stops += 1;
                    commands.send(cmd, mono_ns(), limiter);
                }
            },
            |limiter, e| limiter.warn("wrench", format_args!("wrench does not decode: {e:?}")),
        );
        drain_with(
            &joints,
            10_000,
            &mut limiter,
            |limiter, js| match (
                chain.positions_from_named(&js.name, &js.position),
                chain.positions_from_named(&js.name, &js.velocity),
            ) {
                (Ok(position), velocity) => {
                    latest_js = Some(JointStateSample {
                        stamp_ns: clock.arrival_ns(&js.header.stamp),
                        position,
                        velocity: velocity.unwrap_or_default(),
                    })
                }
                (Err(e), _) => limiter.warn("joints", format_args!("joint state dropped: {e}")),
            },
            |limiter, e| {
                limiter.warn(
                    "joints_decode",
                    format_args!("/joint_states does not decode: {e:?}"),
                )
            },
        );
        drain(
            &scored,
            100,
            |s| latest_scored = Some(s),
            |e| limiter.warn("scored", format_args!("scored items do not decode: {e:?}")),
        );
        let finish = |goal: UUID, result: AcquireFoodResult, goals: &mut Goals| {
            let status = match result.status {
                AcquireFoodResult::SUCCESS => GoalStatusEnum::Succeeded,
                AcquireFoodResult::CANCELED => GoalStatusEnum::Canceled,
                _ => GoalStatusEnum::Aborted,
            };
            log::info!(target: "feeding", "goal done: status {} food on fork {} item {:?} action {}",
                result.status, result.food_on_fork, result.target.item_id, result.target.action);
            goals.set(goal, status);
            goals.results.push((goal, status, result));
            if goals.results.len() > 20 {
                goals.results.remove(0);
            }
        };
        // New goals: one at a time.
        loop {
            match server.receive_goal() {
                Ok(Some((req_id, req))) => {
                    let busy = !matches!(state, GoalState::Idle);
                    let resp = ros2_client::action::SendGoalResponse {
                        accepted: !busy,
                        stamp: builtin_interfaces::Time::now(),
                    };
                    if let Err(e) = server.send_goal_response(req_id, resp) {
                        limiter.warn("goal_response", format_args!("cannot answer a goal: {e:?}"));
                        continue;
                    }
                    if busy {
                        log::warn!(target: "feeding", "goal rejected: another goal is running");
                        continue;
                    }
                    let goal = req.goal_id;
                    goals.set(goal, GoalStatusEnum::Executing);
                    cancel = false;
                    let Wire(g) = req.goal;
                    log::info!(target: "feeding", "goal accepted (item {:?}): asking the action selector", g.item_id);
                    match selector.send_request(Wire(SelectTargetRequest { item_id: g.item_id })) {
                        Ok(request) => {
                            state = GoalState::Selecting {
                                goal,
                                request,
                                since: Instant::now(),
                            }
                        }
                        Err(e) => {
                            log::warn!(target: "feeding", "cannot ask the selector: {e:?}");
                            finish(
                                goal,
                                result_with(
                                    AcquireFoodResult::PERCEPTION_FAILED,
                                    Default::default(),
                                    false,
                                ),
                                &mut goals,
                            );
                        }
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    limiter.warn("goal", format_args!("goal request does not decode: {e:?}"));
                    break;
                }
            }
        }
        // Cancel requests apply to the current goal.
        loop {
            match server.receive_cancel_request() {
                Ok(Some((req_id, _req))) => {
                    let current = match &state {
                        GoalState::Selecting { goal, .. } | GoalState::Executing { goal } => {
                            Some(*goal)
                        }
                        GoalState::Idle => None,
                    };
                    let resp = CancelGoalResponse {
                        return_code: if current.is_some() {
                            CancelGoalResponseEnum::None
                        } else {
                            CancelGoalResponseEnum::UnknownGoal
                        },
                        goals_canceling: current
                            .map(|g| {
                                vec![GoalInfo {
                                    goal_id: g,
                                    stamp: builtin_interfaces::Time::now(),
                                }]
                            })
                            .unwrap_or_default(),
                    };
                    if let Some(g) = current {
                        log::info!(target: "feeding", "cancel requested");
                        goals.set(g, GoalStatusEnum::Canceling);
                        cancel = true;
                    }
                    if let Err(e) = server.send_cancel_response(req_id, resp) {
                        limiter.warn("cancel", format_args!("cannot answer a cancel: {e:?}"));
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    limiter.warn(
                        "cancel_decode",
                        format_args!("cancel request does not decode: {e:?}"),
                    );
                    break;
                }
            }
        }
        // The selector's answer.
        if let GoalState::Selecting {
            goal,
            request,
            since,
        } = &state
        {
            let (goal, request, since) = (*goal, *request, *since);
            let mut answer = None;
            loop {
                match selector.receive_response() {
                    Ok(Some((rid, Wire(resp)))) if rid == request => answer = Some(resp),
                    Ok(Some(_)) => {}
                    Ok(None) => break,
                    Err(e) => {
                        limiter.warn(
                            "select",
                            format_args!("selector answer does not decode: {e:?}"),
                        );
                        break;
                    }
                }
            }
            if cancel {
                finish(
                    goal,
                    result_with(AcquireFoodResult::CANCELED, Default::default(), false),
                    &mut goals,
                );
                state = GoalState::Idle;
            } else if let Some(resp) = answer {
                state = GoalState::Idle;
                if !resp.success {
                    let status = feeding_arm_control::goal_status_of_no_target(resp.status);
                    log::warn!(target: "feeding", "no target: {}", resp.message);
                    let result = AcquireFoodResult {
                        reason: format!("no target: {}", resp.message),
                        ..result_with(status, resp.target, false)
                    };
                    finish(goal, result, &mut goals);
                } else {
                    let item = latest_scored
                        .as_ref()
                        .and_then(|s| s.items.iter().find(|i| i.id == resp.target.item_id));
                    let started = match (item, &latest_js) {
                        (None, _) => Err((
                            AcquireFoodResult::PERCEPTION_FAILED,
                            format!(
                                "item {:?} is not in the newest scored items",
                                resp.target.item_id
                            ),
                        )),
                        (_, None) => Err((
                            AcquireFoodResult::MOTION_FAILED,
                            "no joint state received".to_string(),
                        )),
                        (Some(item), Some(js)) => Target::from_acquisition_target(
                            &resp.target,
                            &item.label,
                            item.environment,
                            &geometry,
                        )
                        .map_err(|e| (AcquireFoodResult::PLANNING_FAILED, e.to_string()))
                        .and_then(|t| {
                            ctl.start(t, clock.now_ns(), js)
                                .map_err(|e| (e.status(), e.to_string()))
                        }),
                    };
                    match started {
                        Ok(()) => {
                            log::info!(target: "feeding", "executing: {}", resp.message);
                            state = GoalState::Executing { goal };
                            executing_target = Some(resp.target);
                        }
                        Err((status, why)) => {
                            log::warn!(target: "feeding", "goal refused: {why}");
                            let result = AcquireFoodResult {
                                reason: why,
                                ..result_with(status, resp.target, false)
                            };
                            finish(goal, result, &mut goals);
                        }
                    }
                }
            } else if since.elapsed() > selector_timeout {
                log::warn!(target: "feeding", "no answer from /feeding/select_target in {:?}", selector_timeout);
                finish(
                    goal,
                    result_with(
                        AcquireFoodResult::PERCEPTION_FAILED,
                        Default::default(),
                        false,
                    ),
                    &mut goals,
                );
                state = GoalState::Idle;
            }
        }
        // The control tick.
        if Instant::now() >= next_tick {
            let now = Instant::now();
            if let Some(prev) = last_tick.replace(now) {
                if tick_intervals_us.len() < 10_000 {
                    tick_intervals_us.push(now.duration_since(prev).as_micros() as u64);
                }
            }
            next_tick += period;
            if next_tick < Instant::now() {
                next_tick = Instant::now() + period;
            }
            let out = ctl.tick(
                clock.now_ns(),
                TickInput {
                    joint_state: latest_js.as_ref(),
                    wrench: &[],
                    cancel_requested: cancel,
                },
            );
            for cmd in out.commands {
                commands.send(cmd, mono_ns(), &mut limiter);
            }
            if out.tare_request {
                raw.clear();
                tare_pending = true;
            }
            if !ctl.is_active() {
                tare_pending = false;
            }
            if let (Some(fb), GoalState::Executing { goal }) = (&out.feedback, &state) {
                let f = AcquireFoodFeedback {
                    phase: fb.phase.to_string(),
                    force_n: fb.force_n as f32,
                };
                if let Err(e) = server.send_feedback(*goal, Wire(f)) {
                    limiter.warn("feedback", format_args!("cannot send feedback: {e:?}"));
                }
            }
            if let (Some(done), GoalState::Executing { goal }) = (out.done, &state) {
                let goal = *goal;
                let mut target = executing_target.take().unwrap_or_default();
                target.action = done.action.index();
                if let Some(trial) = done.trial {
                    if let Err(e) = trials.publish(trial) {
                        limiter.warn("trial", format_args!("cannot publish the trial: {e:?}"));
                    }
                }
                if !done.reason.is_empty() {
                    log::info!(target: "feeding", "attempt ended: {}", done.reason);
                }
                finish(
                    goal,
                    AcquireFoodResult {
                        peak_force_n: done.peak_force_n as f32,
                        reason: done.reason.clone(),
                        ..result_with(done.status, target, done.food_on_fork)
                    },
                    &mut goals,
                );
                state = GoalState::Idle;
            }
        }
        // The controller's answers (action output): a refusal, an abort or no answer to
        // the last command stops the attempt; a refused hold was answered by cancelling
        // every goal (the controller then holds).
        for (reason, was_hold) in commands.poll(mono_ns(), &mut limiter) {
            log::error!(target: "feeding", "follow_joint_trajectory: {reason}{}",
                if was_hold { "; every goal canceled so that the controller holds" } else { "" });
            if let Some(hold) = ctl.command_failed(clock.now_ns(), &reason) {
                if !was_hold {
                    commands.send(hold, mono_ns(), &mut limiter);
                }
            }
        }
        // Result requests: answered when the goal is done.
        loop {
            match server.receive_result_request() {
                Ok(Some((rid, req))) => goals.waiting.push((req.goal_id, rid)),
                Ok(None) => break,
                Err(e) => {
                    limiter.warn(
                        "result",
                        format_args!("result request does not decode: {e:?}"),
                    );
                    break;
                }
            }
        }
        let results = &goals.results;
        let current = match &state {
            GoalState::Selecting { goal, .. } | GoalState::Executing { goal } => Some(*goal),
            GoalState::Idle => None,
        };
        goals.waiting.retain(|(goal, rid)| {
            let resp = match results.iter().find(|(g, _, _)| g == goal) {
                Some((_, status, result)) => ros2_client::action::GetResultResponse {
                    status: *status,
                    result: Wire(result.clone()),
                },
                // Still running: answered when it is done.
                None if current == Some(*goal) => return true,
                // A goal this server does not have (never had, or its result is no
                // longer kept): STATUS_UNKNOWN at once, as rclcpp's servers answer, so a
                // client does not wait forever and the request is not kept.
                None => ros2_client::action::GetResultResponse {
                    status: GoalStatusEnum::Unknown,
                    result: Wire(AcquireFoodResult::default()),
                },
            };
            if let Err(e) = server.send_result(*rid, resp) {
                log::warn!(target: "feeding", "cannot send a result: {e:?}");
            }
            false
        });
        // Goal statuses at 5 Hz while there are any (transient-local: late clients get the last).
        if !goals.statuses.is_empty() && last_status.elapsed() >= Duration::from_millis(200) {
            last_status = Instant::now();
            let _ = server.send_goal_statuses(GoalStatusArray {
                status_list: goals.statuses.iter().cloned().collect(),
            });
        }
        if last_diag.elapsed() >= Duration::from_secs(1) {
            let window_s = last_diag.elapsed().as_secs_f64();
            last_diag = Instant::now();
            let stopped = ctl.monitor().stopped().map(ToString::to_string);
            tick_intervals_us.sort_unstable();
            let pct = |p: f64| {
                let n = tick_intervals_us.len();
                if n == 0 {
                    return f64::NAN;
                }
                tick_intervals_us[((n - 1) as f64 * p).round() as usize] as f64 / 1e3
            };
            let (rate_hz, p50_ms, p99_ms, max_ms) = (
                tick_intervals_us.len() as f64 / window_s.max(1e-9),
                pct(0.5),
                pct(0.99),
                pct(1.0),
            );
            tick_intervals_us.clear();
            let status = DiagnosticStatus {
                level: if stopped.is_some() {
                    DiagnosticStatus::ERROR
                } else {
                    DiagnosticStatus::OK
                },
                name: "arm_control: safety".into(),
                message: stopped.clone().unwrap_or_else(|| "ok".into()),
                hardware_id: "forque".into(),
                values: vec![
                    KeyValue {
                        key: "phase".into(),
                        value: ctl.phase().name().into(),
                    },
                    KeyValue {
                        key: "force_n".into(),
                        value: format!("{:.2}", ctl.force_n()),
                    },
                    KeyValue {
                        key: "stops".into(),
                        value: stops.to_string(),
                    },
                    KeyValue {
                        key: "loop_rate_hz".into(),
                        value: format!("{rate_hz:.1}"),
                    },
                    KeyValue {
                        key: "loop_period_p50_ms".into(),
                        value: format!("{p50_ms:.3}"),
                    },
                    KeyValue {
                        key: "loop_period_p99_ms".into(),
                        value: format!("{p99_ms:.3}"),
                    },
                    KeyValue {
                        key: "loop_period_max_ms".into(),
                        value: format!("{max_ms:.3}"),
                    },
                ],
            };
            let mut d = DiagnosticArray {
                status: vec![status],
                ..DiagnosticArray::default()
            };
            let t = clock.now_ns();
            d.header.stamp.sec = (t / 1_000_000_000) as i32;
            d.header.stamp.nanosec = (t % 1_000_000_000) as u32;
            if let Err(e) = diagnostics.publish(d) {
                limiter.warn("diag", format_args!("cannot publish diagnostics: {e:?}"));
            }
        }
    }
    // Leaving with the arm moving: hold where it is.
    if let Some(h) = ctl.shutdown_hold(clock.now_ns()) {
        commands.send(h, mono_ns(), &mut limiter);
    }
    log::info!(target: "feeding", "shutting down: {stops} immediate stops");
    Ok(())
}

fn result_with(
    status: u8,
    target: feeding_msgs::feeding::AcquisitionTarget,
    food_on_fork: bool,
) -> AcquireFoodResult {
    AcquireFoodResult {
        status,
        target,
        food_on_fork,
        ..AcquireFoodResult::default()
    }
}
