//! The AcquireFood client side of `feeding`: `feeding acquire` (one goal, as
//! `ros2 action send_goal` would) and `feeding clear-plate` (goals until the plate is
//! clear, one line per attempt, a summary, a JSON report and an image of the plate with the
//! attempts marked). The session logic is `feeding_cli::clear_plate`, free of DDS.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use feeding_cli::clear_plate::{
    attempt_line, item_pixel, item_position, AttemptRecord, Next, PlateSession,
};
use feeding_msgs::feeding::{
    AcquireFoodFeedback, AcquireFoodGoal, AcquireFoodResult, FoodItemArray,
};
use feeding_msgs::rosgraph_msgs::Clock;
use feeding_msgs::sensor_msgs::Image;
use feeding_node_shell::clock::NodeClock;
use feeding_node_shell::drain::drain;
use feeding_node_shell::goal_client::{GoalClient, GoalEnd, GoalEvent, GoalTiming};
use feeding_node_shell::names;
use feeding_node_shell::node::{Env, NodeConfig, WireActionClient};
use feeding_node_shell::qos;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::NodeShell;

type Client = WireActionClient<AcquireFoodGoal, AcquireFoodResult, AcquireFoodFeedback>;

/// Why a goal gave no result.
#[derive(Debug)]
enum GoalError {
    /// The server did not answer the goal in time.
    NoServer,
    /// The server refused the goal.
    Rejected,
    /// Accepted, but no result came (after a cancel at the deadline).
    NoResult,
    /// The server answered the result request with STATUS_UNKNOWN: it does not have the
    /// goal (it restarted since it accepted it). The result it sent is a default, not one.
    Lost,
    /// DDS or decoding.
    Other(String),
}

/// Why a goal the server answered with STATUS_UNKNOWN has no result.
const LOST: &str = "/feeding/acquire_food does not know the goal any more (arm control restarted?); the arm may have stopped mid-attempt: check the robot";

/// What a running goal reports.
enum Event<'a> {
    Accepted,
    Feedback(&'a AcquireFoodFeedback),
    CancelRequested,
}

/// Sends one goal and waits for its result (through [`GoalClient`]: resent until the server
/// answers, the result asked again now and then); cancels at `deadline`, at `cancel_after`
/// seconds after acceptance, when `shutdown` is requested, or when `on_event` returns true
/// (on feedback), and gives up 10 s after a cancel that brought no result.
fn run_goal(
    client: &Client,
    item_id: &str,
    deadline: Instant,
    cancel_after: Option<f64>,
    shutdown: Option<&ShutdownFlag>,
    on_event: &mut dyn FnMut(Event<'_>) -> bool,
) -> Result<(String, AcquireFoodResult), GoalError> {
    let now = Instant::now();
    let timing = GoalTiming {
        server_wait: deadline.saturating_duration_since(now),
        goal_timeout: cancel_after.map(Duration::from_secs_f64),
        give_up_after_cancel: Duration::from_secs(10),
        ..GoalTiming::default()
    };
    let mut goal = GoalClient::new(timing);
    let item = AcquireFoodGoal {
        item_id: item_id.to_owned(),
    };
    goal.send(client, item, now)
        .map_err(|e| GoalError::Other(e.to_string()))?;
    loop {
        let now = Instant::now();
        let over = now >= deadline || shutdown.is_some_and(|s| s.requested());
        let mut events = Vec::new();
        if over && goal.accepted() {
            events.extend(goal.cancel(client, now));
        } else if over {
            return Err(GoalError::NoServer);
        }
        events.extend(goal.poll(client, now));
        for e in events {
            match e {
                GoalEvent::Accepted => {
                    on_event(Event::Accepted);
                }
                GoalEvent::Feedback(f) => {
                    if on_event(Event::Feedback(&f)) {
                        if let Some(e) = goal.cancel(client, Instant::now()) {
                            debug_assert_eq!(e, GoalEvent::CancelSent);
                            on_event(Event::CancelRequested);
                        }
                    }
                }
                GoalEvent::CancelSent => {
                    on_event(Event::CancelRequested);
                }
                GoalEvent::Done(GoalEnd::Result { status, result }) => {
                    return Ok((format!("{status:?}"), result))
                }
                GoalEvent::Done(GoalEnd::NoServer) => return Err(GoalError::NoServer),
                GoalEvent::Done(GoalEnd::Rejected) => return Err(GoalError::Rejected),
                GoalEvent::Done(GoalEnd::Lost) => return Err(GoalError::Lost),
                GoalEvent::Done(GoalEnd::NoResult) => return Err(GoalError::NoResult),
                GoalEvent::Done(GoalEnd::Failed(why)) => return Err(GoalError::Other(why)),
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn shell_and_client(config: NodeConfig, what: &str) -> Result<(NodeShell, Client), i32> {
    let mut shell = match NodeShell::with_config(config, &Env::from_process()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("feeding {what}: {e}");
            return Err(e.exit_code());
        }
    };
    match shell.action_client::<AcquireFoodGoal, AcquireFoodResult, AcquireFoodFeedback>(
        names::ACQUIRE_FOOD,
        "feeding_msgs/action/AcquireFood",
    ) {
        Ok(c) => Ok((shell, c)),
        Err(e) => {
            eprintln!("feeding {what}: {e}");
            Err(1)
        }
    }
}

/// `feeding acquire`: one goal; exit 0 when the result came (whatever its status; it is
/// printed), 3 when the server did not answer in time, 1 on other errors.
/// `cancel_in_phase`: cancel once the feedback names that phase.
pub fn acquire(
    config: NodeConfig,
    item_id: &str,
    timeout_s: f64,
    cancel_after: Option<f64>,
    cancel_in_phase: Option<&str>,
) -> i32 {
    feeding_node_shell::logging::init(
        "acquire_client",
        config.ros_args.log_level.unwrap_or(log::LevelFilter::Warn),
    );
    let (_shell, client) = match shell_and_client(config, "acquire") {
        Ok(x) => x,
        Err(code) => return code,
    };
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s.max(0.1));
    std::thread::sleep(Duration::from_millis(800));
    let mut print = |e: Event<'_>| match e {
        Event::Accepted => {
            println!("{{\"accepted\": true}}");
            false
        }
        Event::Feedback(f) => {
            println!(
                "{{\"feedback\": {{\"phase\": {:?}, \"force_n\": {}}}}}",
                f.phase, f.force_n
            );
            cancel_in_phase.is_some_and(|p| p == f.phase)
        }
        Event::CancelRequested => {
            println!("{{\"cancel_requested\": true}}");
            false
        }
    };
    match run_goal(&client, item_id, deadline, cancel_after, None, &mut print) {
        Ok((goal_status, r)) => {
            let t = &r.target;
            println!(
                "{{\"result\": {{\"goal_status\": {goal_status:?}, \"status\": {}, \"food_on_fork\": {}, \"item_id\": {:?}, \"action\": {}, \"expected_success\": {}}}}}",
                r.status, r.food_on_fork, t.item_id, t.action, t.expected_success
            );
            0
        }
        Err(GoalError::NoServer) => {
            eprintln!("feeding acquire: /feeding/acquire_food did not answer within {timeout_s} s");
            3
        }
        Err(GoalError::Rejected) => {
            println!("{{\"accepted\": false}}");
            1
        }
        Err(GoalError::NoResult) => {
            eprintln!("feeding acquire: no result within {timeout_s} s");
            3
        }
        Err(GoalError::Lost) => {
            eprintln!("feeding acquire: no result: {LOST}");
            3
        }
        Err(GoalError::Other(e)) => {
            eprintln!("feeding acquire: {e}");
            1
        }
    }
}

/// Options of `feeding clear-plate`.
pub struct ClearPlateOptions {
    /// Tries per item before it is left on the plate.
    pub max_attempts_per_item: u32,
    /// Whole session limit, s.
    pub timeout_s: f64,
    /// Limit of one goal, s.
    pub goal_timeout_s: f64,
    /// After a result: wait this long (the bite, the arm at rest) before looking again, s.
    pub settle_s: f64,
    /// The plate is clear after this many scored frames in a row without items.
    pub empty_frames: usize,
    /// Give up when perception stays unusable this long, s.
    pub perception_timeout_s: f64,
    /// JSON report of the session.
    pub report: Option<PathBuf>,
    /// Image of the plate (the first debug image) with the attempts marked.
    pub image: Option<PathBuf>,
    /// Labels of foods the person leaves on the plate (not tried, not waited for). The
    /// action selector's `leave_labels` should say the same.
    pub leave_labels: Vec<String>,
}

/// The newest scored items and debug image, with when they arrived, and the session's
/// clock (simulated time from `/clock` when `use_sim_time` is set).
struct View {
    scored: Option<(Instant, FoodItemArray)>,
    empty_run: usize,
    first_image: Option<Image>,
    clock: NodeClock,
}

impl View {
    fn drain(
        &mut self,
        scored: &ros2_client::Subscription<FoodItemArray>,
        debug: &mut Option<ros2_client::Subscription<Image>>,
        clock: Option<&ros2_client::Subscription<Clock>>,
        session: &PlateSession,
    ) {
        if let Some(sub) = clock {
            // Every sample, not a small budget of them: /clock comes at 100 Hz of simulated
            // time, and during a goal nothing reads it, so the reader holds a backlog whose
            // oldest samples would make the settle after the goal start in the past.
            drain(
                sub,
                1_000_000,
                |c| self.clock.on_clock(&c.clock),
                |e| log::warn!(target: "feeding", "/clock does not decode: {e:?}"),
            );
        }
        drain(
            scored,
            1000,
            |items| {
                self.empty_run = if session.to_acquire(&items).items.is_empty() {
                    self.empty_run + 1
                } else {
                    0
                };
                self.scored = Some((Instant::now(), items));
            },
            |e| log::warn!(target: "feeding", "scored items do not decode: {e:?}"),
        );
        // Only the first debug image is kept (the plate before any attempt); then the
        // reader goes, so the 1 MB stream is not received for nothing.
        if let Some(sub) = debug.as_ref() {
            match sub.take() {
                Ok(Some((img, _))) => self.first_image = Some(img),
                Ok(None) => {}
                Err(e) => log::warn!(target: "feeding", "debug image does not decode: {e:?}"),
            }
        }
        if self.first_image.is_some() {
            *debug = None;
        }
    }

    /// The newest scored items if they arrived after `since`.
    fn fresh(&self, since: Instant) -> Option<&FoodItemArray> {
        self.scored
            .as_ref()
            .filter(|(t, _)| *t > since)
            .map(|(_, s)| s)
    }
}

/// `feeding clear-plate`: AcquireFood goals until no item is in view, or every item in view
/// was tried `max_attempts_per_item` times. Exit 0 when the plate is clear, 5 when items
/// were left, 4 when a safety stop, motion failure or cancel ended the session, 3 when the
/// graph did not answer, 1 on other errors.
pub fn clear_plate(config: NodeConfig, o: &ClearPlateOptions) -> i32 {
    feeding_node_shell::logging::init(
        "clear_plate",
        config.ros_args.log_level.unwrap_or(log::LevelFilter::Warn),
    );
    let shutdown = match ShutdownFlag::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("feeding clear-plate: cannot install the signal handlers: {e}");
            return 1;
        }
    };
    let (mut shell, client) = match shell_and_client(config, "clear-plate") {
        Ok(x) => x,
        Err(code) => return code,
    };
    let subs = shell
        .subscription::<FoodItemArray>(names::ITEMS_SCORED, &qos::default_qos())
        .and_then(|s| {
            shell
                .subscription::<Image>(names::DEBUG_IMAGE, &qos::reliable(2))
                .map(|d| (s, d))
        });
    let (scored_sub, mut debug_sub) = match subs {
        Ok((s, d)) => (s, Some(d)),
        Err(e) => {
            eprintln!("feeding clear-plate: {e}");
            return 1;
        }
    };
    // In simulated time the settle after each try is simulated seconds from /clock: a
    // simulator slowed down by a busy machine still gets the person's whole bite.
    let use_sim_time = match shell.config.params.bool("use_sim_time") {
        Ok(b) => b,
        Err(e) => {
            eprintln!("feeding clear-plate: {e}");
            return 2;
        }
    };
    let clock_sub = if use_sim_time {
        match shell.subscription::<Clock>(names::CLOCK, &qos::sensor_data()) {
            Ok(s) => Some(s),
            Err(e) => {
                eprintln!("feeding clear-plate: {e}");
                return 1;
            }
        }
    } else {
        None
    };
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(o.timeout_s.max(1.0));
    let mut session = PlateSession::new(o.max_attempts_per_item, 0.025, &o.leave_labels);
    let mut view = View {
        scored: None,
        empty_run: 0,
        first_image: None,
        clock: NodeClock::new(use_sim_time),
    };
    let mut look_after = start;
    let mut perception_bad_since: Option<Instant> = None;
    let wait = |view: &mut View,
                session: &PlateSession,
                debug_sub: &mut Option<ros2_client::Subscription<Image>>| {
        std::thread::sleep(Duration::from_millis(20));
        view.drain(&scored_sub, debug_sub, clock_sub.as_ref(), session);
    };
    println!(
        "clearing the plate: up to {} tries per item",
        o.max_attempts_per_item
    );
    let (code, why) = loop {
        if shutdown.requested() {
            break (1, "interrupted".to_string());
        }
        if Instant::now() >= end {
            break (
                5,
                format!("the session limit ({} s) was reached", o.timeout_s),
            );
        }
        wait(&mut view, &session, &mut debug_sub);
        let Some(items) = view.fresh(look_after).cloned() else {
            let since = *perception_bad_since.get_or_insert_with(Instant::now);
            if since.elapsed().as_secs_f64() > o.perception_timeout_s {
                break (
                    3,
                    format!(
                        "no scored items on /feeding/food_items/scored for {} s",
                        o.perception_timeout_s
                    ),
                );
            }
            continue;
        };
        let next = session.next(&items);
        match next {
            Next::Empty if view.empty_run >= o.empty_frames => {
                break (0, "the plate is clear".to_string())
            }
            Next::Empty => continue,
            Next::Exhausted => {
                break (
                    5,
                    format!(
                        "{} item(s) left, each tried {} times",
                        items.items.len(),
                        o.max_attempts_per_item
                    ),
                )
            }
            Next::Any | Next::Item(_) => {}
        }
        if o.image.is_some() && session.attempts().is_empty() && view.first_image.is_none() {
            // Wait a moment for the first debug image (the plate before any attempt), when
            // the plate's picture was asked for.
            let until = Instant::now() + Duration::from_secs(2);
            while view.first_image.is_none() && Instant::now() < until {
                wait(&mut view, &session, &mut debug_sub);
            }
        }
        let item_id = match &next {
            Next::Item(id) => id.clone(),
            _ => String::new(),
        };
        let began = Instant::now();
        let began_unix = unix_now_s();
        let deadline = (began + Duration::from_secs_f64(o.goal_timeout_s)).min(end);
        let res = run_goal(
            &client,
            &item_id,
            deadline,
            None,
            Some(&shutdown),
            &mut |e| {
                if let Event::Feedback(f) = e {
                    log::debug!(target: "feeding", "phase {} force {:.2} N", f.phase, f.force_n);
                }
                false
            },
        );
        let (_, r) = match res {
            Ok(x) => x,
            Err(GoalError::NoServer) => {
                break (3, "/feeding/acquire_food did not answer".to_string())
            }
            Err(GoalError::Rejected) => break (1, "the goal was rejected".to_string()),
            Err(GoalError::NoResult) => {
                break (3, format!("no result within {} s", o.goal_timeout_s))
            }
            Err(GoalError::Lost) => break (3, format!("no result: {LOST}")),
            Err(GoalError::Other(e)) => break (1, e),
        };
        let chosen = items.items.iter().find(|i| i.id == r.target.item_id);
        let record = AttemptRecord {
            item_id: r.target.item_id.clone(),
            food: chosen.map_or_else(|| "?".to_string(), |i| i.label.clone()),
            environment: chosen.map_or(0, |i| i.environment),
            action: r.target.action,
            expected_success: r.target.expected_success,
            status: r.status,
            food_on_fork: r.food_on_fork,
            position: chosen.map_or([f64::NAN; 3], item_position),
            pixel: chosen.map_or([f64::NAN; 2], item_pixel),
            duration_s: began.elapsed().as_secs_f64(),
            wall_span_s: [began_unix, unix_now_s()],
            peak_force_n: r.peak_force_n,
            reason: r.reason.clone(),
        };
        let stop = record.stops_the_session();
        if record.is_try() {
            perception_bad_since = None;
            session.record(record.clone());
            println!("{}", attempt_line(session.attempts().len(), &record));
        } else {
            // Refused for stale or missing perception: no motion was made. Wait for fresh
            // frames; give up after perception_timeout_s.
            let since = *perception_bad_since.get_or_insert(began);
            log::warn!(target: "feeding", "goal refused: perception failed");
            if since.elapsed().as_secs_f64() > o.perception_timeout_s {
                break (
                    3,
                    format!("perception failed for {} s", o.perception_timeout_s),
                );
            }
        }
        if stop {
            break (
                4,
                format!(
                    "{}: the session stops (a person should check the robot)",
                    record.outcome()
                ),
            );
        }
        // The arm is back at its viewing pose; the person takes the bite; look again at
        // frames taken after that.
        if view.clock.is_simulated() && !view.clock.is_running() {
            break (
                3,
                "use_sim_time is set but no /clock came: the settle cannot be timed".to_string(),
            );
        }
        view.drain(&scored_sub, &mut debug_sub, clock_sub.as_ref(), &session);
        let settle_wall = Instant::now() + Duration::from_secs_f64(o.settle_s);
        let settle_sim_ns = view
            .clock
            .now_ns()
            .saturating_add((o.settle_s.max(0.0) * 1e9) as u64);
        let settled = |view: &View| {
            if view.clock.is_simulated() {
                view.clock.now_ns() >= settle_sim_ns
            } else {
                Instant::now() >= settle_wall
            }
        };
        while !settled(&view) && Instant::now() < end && !shutdown.requested() {
            wait(&mut view, &session, &mut debug_sub);
        }
        look_after = Instant::now();
        view.empty_run = 0;
    };
    let m = session.summary();
    println!(
        "summary: {} acquired in {} tries ({} goals): success rate per attempt {:.2}, mean predicted {:.2}, {:.0} s; {why}",
        m.acquired,
        m.tries,
        m.goals,
        m.success_rate,
        m.mean_predicted,
        start.elapsed().as_secs_f64()
    );
    let mut code = code;
    if let Some(path) = &o.report {
        if let Err(e) = write_report(path, &session, code, &why, start.elapsed().as_secs_f64()) {
            eprintln!("feeding clear-plate: {e}");
            code = code.max(1);
        }
    }
    if let Some(path) = &o.image {
        match &view.first_image {
            None => eprintln!(
                "feeding clear-plate: no debug image came; {} not written",
                path.display()
            ),
            Some(img) => {
                let marks: Vec<_> = session
                    .attempts()
                    .iter()
                    .enumerate()
                    .map(|(k, a)| feeding_debug_image::AttemptMark {
                        number: k + 1,
                        u: a.pixel[0],
                        v: a.pixel[1],
                        action: a.action_name().to_string(),
                        acquired: a.food_on_fork,
                    })
                    .collect();
                let written = feeding_debug_image::mark_attempts(img, &marks)
                    .and_then(|m| feeding_debug_image::save_image(&m, path));
                if let Err(e) = written {
                    eprintln!("feeding clear-plate: {}: {e}", path.display());
                    code = code.max(1);
                }
            }
        }
    }
    code
}

/// Seconds since the Unix epoch (0 when the clock is before it).
fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn write_report(
    path: &std::path::Path,
    s: &PlateSession,
    code: i32,
    why: &str,
    wall_s: f64,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let num = |v: f64| {
        serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)
    };
    let attempts: Vec<serde_json::Value> = s
        .attempts()
        .iter()
        .map(|a| {
            serde_json::json!({
                "item_id": a.item_id, "food": a.food,
                "environment": feeding_cli::clear_plate::env_name(a.environment),
                "action": a.action_name(), "expected_success": num(f64::from(a.expected_success)),
                "status": a.status, "food_on_fork": a.food_on_fork, "outcome": a.outcome(),
                "position": a.position.iter().map(|v| num(*v)).collect::<Vec<_>>(),
                "duration_s": num(a.duration_s),
                "wall_span_s": a.wall_span_s.iter().map(|v| num(*v)).collect::<Vec<_>>(),
                "peak_force_n": num(f64::from(a.peak_force_n)),
                "reason": a.reason,
            })
        })
        .collect();
    let m = s.summary();
    let doc = serde_json::json!({
        "exit_code": code, "ended": why, "wall_s": num(wall_s),
        "tries": m.tries, "goals": m.goals, "acquired": m.acquired,
        "success_rate": num(m.success_rate), "mean_predicted": num(m.mean_predicted),
        "attempts": attempts,
    });
    let text = serde_json::to_string_pretty(&doc).context("report")?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}
