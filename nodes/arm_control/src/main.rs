//! `feeding-arm-control`: the ROS shell around [`feeding_arm_control::node::ArmNode`] (the
//! node's decisions: software tare, goal lifecycle, result statuses, shutdown hold,
//! diagnostics) and its [`feeding_arm_control::Controller`]. This file only wires
//! parameters and topics: it hosts the action `/feeding/acquire_food`
//! (`feeding_msgs/action/AcquireFood`), asks `/feeding/select_target`, reads
//! `/feeding/food_items/scored`, `/joint_states` and `/wireless_ft/ftSensor3` (every wrench
//! sample handed to the node the moment it arrives: a stop goes out at once), ticks the node
//! at `control_rate_hz`, and sends its commands on `/jaco_arm_controller/joint_trajectory`
//! (or, with `trajectory_output: action`, as goals of
//! `/jaco_arm_controller/follow_joint_trajectory`: `command_sink.rs`), its feedback, results
//! and goal statuses, the `AcquisitionTrial`s on `/feeding/acquisition/trials` and the safety
//! state on `/diagnostics` at 1 Hz.

mod command_sink;

use std::time::{Duration, Instant};

use anyhow::Context as _;
use command_sink::CommandSink;
use feeding_arm_control::controller::JointStateSample;
use feeding_arm_control::node::{ArmNode, GoalAnswer, LoopTiming};
use feeding_arm_control::{params, Controller, ControllerConfig};
use feeding_msgs::diagnostic_msgs::DiagnosticArray;
use feeding_msgs::feeding::{
    AcquireFoodFeedback, AcquireFoodGoal, AcquireFoodResult, AcquisitionTrial, FoodItemArray,
    SelectTargetRequest, SelectTargetResponse,
};
use feeding_msgs::geometry_msgs::WrenchStamped;
use feeding_msgs::rosgraph_msgs::Clock as ClockMsg;
use feeding_msgs::sensor_msgs::JointState;
use feeding_node_shell::clock::NodeClock;
use feeding_node_shell::drain::{drain, drain_calls, drain_with};
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::node::Wire;
use feeding_node_shell::qos::History;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use feeding_robot_model::{Chain, RobotModel};
use ros2_client::action_msgs::{CancelGoalResponse, CancelGoalResponseEnum, GoalStatusArray};
use ros2_client::builtin_interfaces::Time;
use ros2_client::dds::Subscription;
use ros2_client::service::request_id::RmwRequestId;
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

#[allow(clippy::too_many_lines)]
fn run(mut shell: NodeShell, cfg: ControllerConfig, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let urdf = p.string("urdf_path")?;
    let (base, tip) = (p.string("base_frame")?, p.string("tip_frame")?);
    let selector_timeout_s = p.f64("selector_timeout_s")?;
    let tare_samples = p.i64("tare_samples")?.max(1) as usize;
    let (output, controller_rmw) = (p.string("trajectory_output")?, p.string("controller_rmw")?);
    let controller_timeout_s = p.f64("controller_timeout_s")?;
    let model = RobotModel::from_file(&urdf).with_context(|| format!("URDF {urdf}"))?;
    let chain: Chain = model
        .chain(&base, &tip)
        .with_context(|| format!("chain {base} -> {tip}"))?;
    let period = Duration::from_nanos(cfg.control_period_ns.max(1_000_000));
    let mut node: ArmNode<RmwRequestId> = ArmNode::new(
        Controller::new(chain.clone(), cfg),
        tare_samples,
        secs_to_ns(selector_timeout_s),
    );
    // use_sim_time: the simulator's /clock, and each sample's stamp as its arrival time.
    let mut clock = NodeClock::new(p.bool("use_sim_time")?);
    let clock_sub: Option<Subscription<ClockMsg>> = if clock.is_simulated() {
        Some(shell.subscription(names::CLOCK, &qos::sensor_data())?)
    } else {
        None
    };

    // Best effort as the drivers publish, but a deep history: every sample of a burst (a
    // loaded machine, a simulator catching up) is checked, none is overwritten unread.
    let burst_tolerant = qos::sensor_data().history(History::KeepLast { depth: 200 });
    let mut joints: Subscription<JointState> =
        shell.subscription(names::JOINT_STATES, &burst_tolerant)?;
    let mut wrench: Subscription<WrenchStamped> =
        shell.subscription(names::WRENCH, &burst_tolerant)?;
    let scored: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_SCORED, &qos::default_qos())?;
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
    let trials = shell.publisher::<AcquisitionTrial>(names::TRIALS, &qos::reliable(50))?;
    let diagnostics =
        shell.publisher::<DiagnosticArray>(names::DIAGNOSTICS, &qos::default_qos())?;
    let selector = shell.client::<SelectTargetRequest, SelectTargetResponse>(
        names::SELECT_TARGET,
        "feeding_msgs/srv/SelectTarget",
    )?;
    let server = shell.action_server::<AcquireFoodGoal, AcquireFoodResult, AcquireFoodFeedback>(
        names::ACQUIRE_FOOD,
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

    let mut next_tick = Instant::now();
    let mut last_diag = Instant::now();
    let mut last_status = Instant::now();
    let mut timing = LoopTiming::default();
    let t0 = Instant::now();
    let mono_ns = move || t0.elapsed().as_nanos() as u64;
    while !shutdown.requested() {
        let wait = next_tick.saturating_duration_since(Instant::now());
        feeding_node_shell::shutdown::poll_events(&mut poll, &mut events, wait)?;
        // Only the selector timeout is dynamic: the safety limits are read at start only,
        // so nobody can raise them over the network while the fork is near a face.
        if let Some(p) = shell.params_changed() {
            if let Ok(s) = p.f64("selector_timeout_s") {
                node.set_selector_timeout_ns(secs_to_ns(s));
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
                let arrival = clock.arrival_ns(&w.header.stamp);
                if let Some(stop) = node.on_wrench(arrival, [f.x, f.y, f.z, t.x, t.y, t.z]) {
                    commands.send(stop, mono_ns(), limiter);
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
                (Ok(position), velocity) => node.on_joint_state(JointStateSample {
                    stamp_ns: clock.arrival_ns(&js.header.stamp),
                    position,
                    velocity: velocity.unwrap_or_default(),
                }),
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
            |s| node.on_scored(s),
            |e| limiter.warn("scored", format_args!("scored items do not decode: {e:?}")),
        );
        // New goals: one at a time.
        drain_calls(
            100,
            &mut limiter,
            || server.receive_goal(),
            |limiter, (req_id, req)| {
                let Wire(g) = &req.goal;
                let answer = node.on_goal(req.goal_id, g, Time::now());
                let resp = ros2_client::action::SendGoalResponse {
                    accepted: answer != GoalAnswer::Rejected,
                    stamp: Time::now(),
                };
                if let Err(e) = server.send_goal_response(req_id, resp) {
                    limiter.warn("goal_response", format_args!("cannot answer a goal: {e:?}"));
                }
                match answer {
                    GoalAnswer::Rejected => {
                        log::warn!(target: "feeding", "goal rejected: another goal is running")
                    }
                    GoalAnswer::Accepted(request) => {
                        log::info!(target: "feeding", "goal accepted (item {:?}): asking the action selector", request.item_id);
                        let sent = selector
                            .send_request(Wire(request))
                            .map_err(|e| format!("{e:?}"));
                        node.selector_asked(sent, mono_ns());
                    }
                }
            },
            |limiter, e| limiter.warn("goal", format_args!("goal request does not decode: {e:?}")),
        );
        // Cancel requests apply to the current goal.
        drain_calls(
            100,
            &mut limiter,
            || server.receive_cancel_request(),
            |limiter, (req_id, _req)| {
                let canceling = node.on_cancel(Time::now());
                let resp = CancelGoalResponse {
                    return_code: if canceling.is_some() {
                        log::info!(target: "feeding", "cancel requested");
                        CancelGoalResponseEnum::None
                    } else {
                        CancelGoalResponseEnum::UnknownGoal
                    },
                    goals_canceling: canceling.into_iter().collect(),
                };
                if let Err(e) = server.send_cancel_response(req_id, resp) {
                    limiter.warn("cancel", format_args!("cannot answer a cancel: {e:?}"));
                }
            },
            |limiter, e| {
                limiter.warn(
                    "cancel_decode",
                    format_args!("cancel request does not decode: {e:?}"),
                )
            },
        );
        // The selector's answer.
        if let Some(request) = node.awaited_request() {
            let mut answer = None;
            drain_calls(
                100,
                &mut limiter,
                || selector.receive_response(),
                |_, (rid, Wire(resp))| {
                    if rid == request {
                        answer = Some(resp);
                    }
                },
                |limiter, e| {
                    limiter.warn(
                        "select",
                        format_args!("selector answer does not decode: {e:?}"),
                    )
                },
            );
            node.on_selector(answer, clock.now_ns(), mono_ns());
        }
        // The control tick.
        if Instant::now() >= next_tick {
            timing.tick(mono_ns());
            next_tick += period;
            if next_tick < Instant::now() {
                next_tick = Instant::now() + period;
            }
            let fx = node.tick(clock.now_ns());
            for cmd in fx.commands {
                commands.send(cmd, mono_ns(), &mut limiter);
            }
            if let Some((goal, f)) = fx.feedback {
                if let Err(e) = server.send_feedback(goal, Wire(f)) {
                    limiter.warn("feedback", format_args!("cannot send feedback: {e:?}"));
                }
            }
            if let Some(trial) = fx.trial {
                if let Err(e) = trials.publish(trial) {
                    limiter.warn("trial", format_args!("cannot publish the trial: {e:?}"));
                }
            }
        }
        // The controller's answers (action output): a refusal, an abort or no answer to
        // the last command stops the attempt; a refused hold was answered by cancelling
        // every goal (the controller then holds).
        for (reason, was_hold) in commands.poll(mono_ns(), &mut limiter) {
            log::error!(target: "feeding", "follow_joint_trajectory: {reason}{}",
                if was_hold { "; every goal canceled so that the controller holds" } else { "" });
            if let Some(hold) = node.command_failed(clock.now_ns(), &reason, was_hold) {
                commands.send(hold, mono_ns(), &mut limiter);
            }
        }
        // Result requests: answered when the goal is done.
        drain_calls(
            100,
            &mut limiter,
            || server.receive_result_request(),
            |_, (rid, req)| node.on_result_request(req.goal_id, rid),
            |limiter, e| {
                limiter.warn(
                    "result",
                    format_args!("result request does not decode: {e:?}"),
                )
            },
        );
        for due in node.due_results() {
            let resp = ros2_client::action::GetResultResponse {
                status: due.status,
                result: Wire(due.result),
            };
            if let Err(e) = server.send_result(due.request, resp) {
                log::warn!(target: "feeding", "cannot send a result: {e:?}");
            }
        }
        // Goal statuses at 5 Hz while there are any (transient-local: late clients get the last).
        let statuses = node.statuses();
        if !statuses.is_empty() && last_status.elapsed() >= Duration::from_millis(200) {
            last_status = Instant::now();
            let _ = server.send_goal_statuses(GoalStatusArray {
                status_list: statuses,
            });
        }
        if last_diag.elapsed() >= Duration::from_secs(1) {
            let window_s = last_diag.elapsed().as_secs_f64();
            last_diag = Instant::now();
            let mut d = DiagnosticArray {
                status: vec![node.diagnostics(timing.take(window_s))],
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
    if let Some(h) = node.shutdown_hold(clock.now_ns()) {
        commands.send(h, mono_ns(), &mut limiter);
    }
    log::info!(target: "feeding", "shutting down: {} immediate stops", node.stops());
    Ok(())
}

/// Seconds (a parameter) to ns; a negative or non-finite value is no time at all.
fn secs_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).min(u64::MAX as f64) as u64
    } else {
        0
    }
}
