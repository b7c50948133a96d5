//! `feeding-web-ui`: the bite-choice page on `http://<robot>:<port>/?token=<token>`.
//!
//! Subscribes `/feeding/debug_image` (the annotated plate, sent to the screens as JPEG at
//! most `image_rate_hz` times a second) and `/feeding/food_items/scored`; sends goals to
//! the `/feeding/acquire_food` action (`feeding_msgs/action/AcquireFood`), one at a time
//! for every screen together. After a try the person may say "on the fork" or "missed": the
//! verdict goes out on `/feeding/acquisition/trials` as an `AcquisitionTrial` decided by the
//! person (arm control's trial of that try, read from the same topic, with the person's
//! outcome). Without a `token` parameter the node makes a random one and
//! logs the URL; every request without it gets 401, so nobody else on the network can move
//! the arm. Parameters: `port`, `bind`, `token`, `image_rate_hz`, `jpeg_quality`,
//! `goal_timeout_s`.

use std::io::Read;
use std::net::TcpListener;
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use anyhow::Context;
use feeding_msgs::feeding::{
    AcquireFoodFeedback, AcquireFoodGoal, AcquireFoodResult, AcquisitionTrial, FoodItemArray,
};
use feeding_msgs::sensor_msgs::Image;
use feeding_node_shell::drain::drain;
use feeding_node_shell::goal_client::{GoalClient, GoalEnd, GoalEvent, GoalTiming};
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::node::WireActionClient;
use feeding_node_shell::report::Every;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell, ParamDecl, ParamValue};
use feeding_web_ui::server::{Hub, Server};
use feeding_web_ui::session::{describe_target, refusal_json, Action, ClientId, Session};
use ros2_client::action_msgs::GoalStatusEnum;
use rustdds::mio1::{Events, Interest, Poll, Token};

type Client = WireActionClient<AcquireFoodGoal, AcquireFoodResult, AcquireFoodFeedback>;

fn params() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("port", ParamValue::Integer(8080), "TCP port of the page (0: any free one, logged)")
            .range(0.0, 65535.0),
        ParamDecl::new(
            "bind",
            ParamValue::String("0.0.0.0".into()),
            "address to listen on: 0.0.0.0 for a phone on the robot's network, 127.0.0.1 for this machine only",
        ),
        ParamDecl::new(
            "token",
            ParamValue::String(String::new()),
            "the secret every request must carry (?token=...); empty: a random one, logged with the URL",
        )
        .secret(),
        ParamDecl::new("image_rate_hz", ParamValue::Double(5.0), "plate images sent to the screens per second")
            .range(0.1, 30.0)
            .dynamic(),
        ParamDecl::new("jpeg_quality", ParamValue::Integer(80), "JPEG quality of those images")
            .range(10.0, 100.0)
            .dynamic(),
        ParamDecl::new(
            "goal_timeout_s",
            ParamValue::Double(300.0),
            "a goal with no result after this long is cancelled (s)",
        )
        .range(1.0, 3600.0),
    ]
}

fn main() {
    let shell = NodeShell::start_or_exit("feeding-web-ui", "web_ui", &params());
    if let Err(e) = run(shell, ShutdownFlag::install().unwrap_or_default()) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

/// A random token: 16 bytes from the kernel, as hex.
fn random_token() -> anyhow::Result<String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .context("no random token: /dev/urandom cannot be read (set the token parameter)")?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

const FRAMES: Token = Token(0);
const ITEMS: Token = Token(1);

#[allow(clippy::too_many_lines)]
fn run(mut shell: NodeShell, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = shell.config.params.clone();
    let mut token = p.string("token")?;
    let generated = token.is_empty();
    if generated {
        token = random_token()?;
    }
    let bind = p.string("bind")?;
    let port = u16::try_from(p.i64("port")?).context("parameter 'port'")?;
    let mut image_period = Duration::from_secs_f64(1.0 / p.f64("image_rate_hz")?);
    let mut jpeg_quality = i32::try_from(p.i64("jpeg_quality")?).unwrap_or(80);
    let goal_timeout = Duration::from_secs_f64(p.f64("goal_timeout_s")?);

    let mut images = shell.subscription::<Image>(names::DEBUG_IMAGE, &qos::reliable(2))?;
    let mut scored =
        shell.subscription::<FoodItemArray>(names::ITEMS_SCORED, &qos::default_qos())?;
    // Arm control's trials (to be judged by the person) and the person's verdicts, on the
    // same topic (reliable, as arm control publishes it).
    let trials_sub = shell.subscription::<AcquisitionTrial>(names::TRIALS, &qos::reliable(50))?;
    let trials_pub = shell.publisher::<AcquisitionTrial>(names::TRIALS, &qos::reliable(50))?;
    let client: Client =
        shell.action_client(names::ACQUIRE_FOOD, "feeding_msgs/action/AcquireFood")?;
    let mut poll = Poll::new()?;
    poll.registry()
        .register(&mut images, FRAMES, Interest::READABLE)?;
    poll.registry()
        .register(&mut scored, ITEMS, Interest::READABLE)?;
    let mut events = Events::with_capacity(16);

    let listener = TcpListener::bind((bind.as_str(), port))
        .with_context(|| format!("cannot listen on {bind}:{port}"))?;
    let hub = Hub::new();
    let (tx, rx) = sync_channel(64);
    let server = Server::start(listener, hub.clone(), token.clone(), tx)
        .context("cannot start the page's server")?;
    let shown_host = if bind == "0.0.0.0" {
        "<this robot's address>".to_owned()
    } else {
        bind.clone()
    };
    log::info!(target: "feeding", "page on http://{shown_host}:{}/?token={}{}", server.addr.port(),
        if generated { token.as_str() } else { "<the token parameter>" },
        if generated { " (random token: set the token parameter to keep one)" } else { "" });
    // For scripts and tests: where it listens (never the token).
    println!(
        "{}",
        serde_json::json!({ "listening": server.addr.to_string() })
    );

    let mut session = Session::new();
    let mut shown_version = u64::MAX;
    // The one goal, driven without blocking; cancelled at goal_timeout_s after acceptance.
    let mut goal = GoalClient::new(GoalTiming {
        goal_timeout: Some(goal_timeout),
        ..GoalTiming::default()
    });
    let mut last_image: Option<Instant> = None;
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    let mut stats_report = Every::stats();
    let (mut images_sent, mut goals_sent) = (0u64, 0u64);
    while !shutdown.requested() {
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(20),
        )?;
        if let Some(p) = shell.params_changed() {
            image_period = Duration::from_secs_f64(1.0 / p.f64("image_rate_hz")?);
            jpeg_quality = i32::try_from(p.i64("jpeg_quality")?).unwrap_or(80);
        }
        // The newest annotated image, at most image_rate_hz.
        let mut newest: Option<Image> = None;
        drain(
            &images,
            100,
            |img| newest = Some(img),
            |e| {
                limiter.warn(
                    "image",
                    format_args!("debug image does not decode, dropped: {e:?}"),
                )
            },
        );
        if let Some(img) = newest {
            if last_image.is_none_or(|t| t.elapsed() >= image_period) && hub.clients() > 0 {
                match feeding_debug_image::encode_jpeg(&img, jpeg_quality) {
                    Ok(jpeg) => {
                        hub.set_image(jpeg);
                        images_sent += 1;
                        last_image = Some(Instant::now());
                    }
                    Err(e) => limiter.warn("jpeg", format_args!("plate image not shown: {e}")),
                }
            }
        }
        drain(
            &scored,
            100,
            |items| session.on_items(&items),
            |e| {
                limiter.warn(
                    "items",
                    format_args!("scored items do not decode, dropped: {e:?}"),
                )
            },
        );
        drain(
            &trials_sub,
            100,
            |t| session.on_trial(&t),
            |e| {
                limiter.warn(
                    "trials",
                    format_args!("acquisition trial does not decode, dropped: {e:?}"),
                )
            },
        );
        // Screens' commands. A refusal is told after the view is published below, so a
        // screen always shows the goal that caused it before it shows the refusal.
        let mut refusals: Vec<(ClientId, String)> = Vec::new();
        while let Ok((screen, cmd)) = rx.try_recv() {
            log::info!(target: "feeding", "web: screen {screen}: {cmd:?}");
            match session.command(screen, cmd) {
                Ok(None) => {}
                Ok(Some(Action::SendGoal(item_id))) => {
                    match goal.send(&client, AcquireFoodGoal { item_id }, Instant::now()) {
                        Ok(()) => goals_sent += 1,
                        Err(why) => session.on_failed("failed", why.to_string()),
                    }
                }
                Ok(Some(Action::PublishTrial(t))) => {
                    log::info!(target: "feeding", "web: the person says item {:?} is {}",
                        t.item_id, if t.success { "on the fork" } else { "missed" });
                    if let Err(e) = trials_pub.publish(t) {
                        log::error!(target: "feeding", "web: the person's verdict was not published: {e:?}");
                        refusals.push((
                            screen,
                            refusal_json(&format!("your verdict could not be sent: {e:?}")),
                        ));
                    }
                }
                Ok(Some(Action::CancelGoal)) => {
                    goal.cancel::<AcquireFoodResult, AcquireFoodFeedback, _>(
                        &client,
                        Instant::now(),
                    );
                }
                Err(why) => {
                    log::info!(target: "feeding", "web: screen {screen} refused: {why}");
                    refusals.push((screen, refusal_json(&why)));
                }
            }
        }
        // The goal.
        for event in goal.poll(&client, Instant::now()) {
            match event {
                GoalEvent::Accepted => session.on_accepted(),
                GoalEvent::Feedback(f) => session.on_feedback(&f.phase, f.force_n),
                GoalEvent::CancelSent => {
                    log::info!(target: "feeding", "web: cancel sent")
                }
                GoalEvent::Done(GoalEnd::Result { status, result }) => {
                    log::info!(target: "feeding", "web: goal ended {status:?}: {}", describe_target(&result.target));
                    session.on_result(&result, status == GoalStatusEnum::Canceled);
                }
                GoalEvent::Done(GoalEnd::Rejected) => session.on_failed(
                    "refused",
                    "the arm refused the goal (another goal is running)".into(),
                ),
                GoalEvent::Done(GoalEnd::NoServer) => session.on_failed(
                    "failed",
                    "no answer from /feeding/acquire_food: is arm_control running?".into(),
                ),
                // The server does not have the goal (it restarted): the result it sent is
                // a default, not this goal's.
                GoalEvent::Done(GoalEnd::Lost) => {
                    log::error!(target: "feeding", "web: arm control does not know the goal any more (it restarted?)");
                    session.on_failed(
                        "failed",
                        "the robot lost this attempt (its arm control restarted): check the robot before trying again".into(),
                    )
                }
                GoalEvent::Done(GoalEnd::NoResult) => {
                    log::error!(target: "feeding", "web: no result after the cancel at {goal_timeout:?}");
                    session.on_failed(
                        "failed",
                        "the robot gave no result for this attempt, even after it was cancelled: check the robot".into(),
                    )
                }
                GoalEvent::Done(GoalEnd::Failed(why)) => session.on_failed("failed", why),
            }
        }
        if session.version() != shown_version {
            shown_version = session.version();
            hub.set_view(session.view_json());
        }
        for (screen, json) in refusals {
            hub.tell(screen, json);
        }
        if stats_report.due(Instant::now()) {
            log::info!(target: "feeding", "web: {} screens, {images_sent} images sent, {goals_sent} goals, {} unauthorized requests refused",
                hub.clients(), hub.refused_unauthorized());
        }
    }
    drop(server);
    Ok(())
}
