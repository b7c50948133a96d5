//! `feeding-action-selector`: the ROS shell around [`feeding_action_selector::SelectorCore`].
//! Subscribes `/feeding/food_items/scored` (newest kept), `/joint_states` (recent kept, to
//! put an item in the base frame at its frame's stamp) and `/feeding/acquisition/trials`
//! (outcomes, for LinUCB); serves `/feeding/select_target` (`feeding_msgs/srv/SelectTarget`)
//! and publishes every target it returns on `/feeding/acquisition/target`.
//! Parameters: `config/action_selector.yaml`; names are renamed with `-r FROM:=TO`.

use std::time::Duration;

use anyhow::Context as _;
use feeding_action_selector::oracle::Oracle;
use feeding_action_selector::{params, CoreConfig, SelectorCore};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{
    AcquisitionTarget, AcquisitionTrial, FoodItemArray, SelectTargetRequest, SelectTargetResponse,
};
use feeding_msgs::rosgraph_msgs::Clock;
use feeding_msgs::sensor_msgs::JointState;
use feeding_msgs::std_msgs::String as StringMsg;
use feeding_node_shell::clock::NodeClock;
use feeding_node_shell::drain::{drain, drain_calls, drain_with};
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::node::Wire;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use ros2_client::dds::Subscription;
use rustdds::mio1::{Events, Interest, Poll, Token};

const SCORED: Token = Token(0);
const JOINTS: Token = Token(1);
const TRIALS: Token = Token(2);
const REQUESTS: Token = Token(3);
const CLOCK: Token = Token(4);

fn main() {
    let shell = NodeShell::start_or_exit(
        "feeding-action-selector",
        "action_selector",
        &params::decls(),
    );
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

fn run(mut shell: NodeShell, cfg: CoreConfig, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let mut node_clock = NodeClock::new(shell.config.params.bool("use_sim_time")?);
    let mut core = SelectorCore::new(&cfg).context("cannot start the action selector")?;
    log::info!(target: "feeding", "policy {}, items older than {} s are never chosen, frames {} -> {}",
        core.policy_name(), cfg.selector.max_age_s, cfg.camera_frame, cfg.base_frame);
    if let Some(note) = core.start_note() {
        log::info!(target: "feeding", "{note}");
    }

    let mut scored: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_SCORED, &qos::default_qos())?;
    let mut joints: Subscription<JointState> =
        shell.subscription(names::JOINT_STATES, &qos::sensor_data())?;
    let mut trials: Subscription<AcquisitionTrial> =
        shell.subscription(names::TRIALS, &qos::reliable(50))?;
    let mut clock: Subscription<Clock> = shell.subscription(names::CLOCK, &qos::sensor_data())?;
    // The oracle policy (simulation only): the truth and the simulator's success table.
    let mut oracle = match &cfg.oracle_table {
        None => None,
        Some(path) => {
            let o = Oracle::from_table_file(&path.to_string_lossy())?;
            let truth: Subscription<StringMsg> =
                shell.subscription("/sim/ground_truth", &qos::latched())?;
            log::warn!(target: "feeding", "oracle policy: the true rates from /sim/ground_truth \
                and {} replace SPANet's (simulation only)", path.display());
            Some((o, truth))
        }
    };
    let mut server = shell.server::<SelectTargetRequest, SelectTargetResponse>(
        names::SELECT_TARGET,
        "feeding_msgs/srv/SelectTarget",
    )?;
    let targets = shell.publisher::<AcquisitionTarget>(names::TARGET, &qos::reliable(10))?;
    let mut poll = Poll::new()?;
    let reg = poll.registry();
    reg.register(&mut scored, SCORED, Interest::READABLE)?;
    reg.register(&mut joints, JOINTS, Interest::READABLE)?;
    reg.register(&mut trials, TRIALS, Interest::READABLE)?;
    reg.register(&mut server, REQUESTS, Interest::READABLE)?;
    reg.register(&mut clock, CLOCK, Interest::READABLE)?;
    let mut events = Events::with_capacity(16);
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    let (mut answered, mut refused) = (0u64, 0u64);
    while !shutdown.requested() {
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(100),
        )?;
        if let Some(p) = shell.params_changed() {
            match (p.f64("max_age_s"), p.f64("epsilon")) {
                (Ok(age), Ok(eps)) => match core.set_limits(age, eps) {
                    Ok(()) => log::info!(target: "feeding", "max_age_s {age} s, epsilon {eps}"),
                    Err(e) => log::error!(target: "feeding", "new limits refused: {e}"),
                },
                (Err(e), _) | (_, Err(e)) => log::error!(target: "feeding", "{e}"),
            }
        }
        drain(
            &clock,
            10_000,
            |c| node_clock.on_clock(&c.clock),
            |e| limiter.warn("clock", format_args!("/clock does not decode: {e:?}")),
        );
        drain_with(
            &joints,
            10_000,
            &mut limiter,
            |l, js| {
                if let Err(e) = core.on_joint_state(&js) {
                    l.warn("joints", format_args!("joint state dropped: {e}"));
                }
            },
            |l, e| {
                l.warn(
                    "joints_decode",
                    format_args!("/joint_states does not decode: {e:?}"),
                )
            },
        );
        if let Some((o, truth)) = oracle.as_mut() {
            drain_with(
                &*truth,
                100,
                &mut limiter,
                |l, doc| {
                    if let Err(e) = o.on_truth(&doc.data) {
                        l.warn("truth", format_args!("{e}"));
                    }
                },
                |l, e| l.warn("truth", format_args!("ground truth does not decode: {e:?}")),
            );
        }
        drain(
            &scored,
            10_000,
            |items| match oracle.as_mut() {
                Some((o, _)) => core.on_scored(o.apply(items)),
                None => core.on_scored(items),
            },
            |e| limiter.warn("scored", format_args!("scored items do not decode: {e:?}")),
        );
        drain(
            &trials,
            10_000,
            |t| match core.on_trial(&t) {
                Ok(observed) => log::info!(target: "feeding",
                        "outcome {} {} action {} success {}: {observed:?}",
                        t.food, t.environment, t.action, t.success),
                Err(e) => log::error!(target: "feeding", "outcome learnt, but not kept: {e}"),
            },
            |e| limiter.warn("trials", format_args!("trial does not decode: {e:?}")),
        );
        drain_calls(
            100,
            &mut limiter,
            || server.receive_request(),
            |limiter, (id, Wire(req))| {
                let now = Time::from_nanos(node_clock.now_ns().min(i64::MAX as u64) as i64);
                let resp = core.request(&req.item_id, now);
                if resp.success {
                    answered += 1;
                    log::info!(target: "feeding", "target: {}", resp.message);
                    if let Err(e) = targets.publish(resp.target.clone()) {
                        limiter.warn("publish", format_args!("cannot publish the target: {e:?}"));
                    }
                } else {
                    refused += 1;
                    log::warn!(target: "feeding", "no target for request {:?}: {}", req.item_id, resp.message);
                }
                if let Err(e) = server.send_response(id, Wire(resp)) {
                    limiter.warn("respond", format_args!("cannot answer a request: {e:?}"));
                }
            },
            |limiter, e| limiter.warn("request", format_args!("request does not decode: {e:?}")),
        );
    }
    log::info!(target: "feeding", "shutting down: {answered} targets given, {refused} requests refused");
    Ok(())
}
