//! `feeding-detection`: the ROS shell around [`feeding_detection::Detector`]. Subscribes
//! `/feeding/rgbd` (RgbdFrame), always works on the newest frame (older ones waiting are
//! dropped and counted), publishes `FoodItemArray` on `/feeding/food_items/detected`.
//! With `max_in_flight` > 0 it also reads `/feeding/food_items/scored` and takes a frame
//! only when the chain below has room ([`feeding_node_shell::flow`]).
//! Parameters: `config/detection.yaml`; topics are renamed with `-r FROM:=TO`.

use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_detection::{params, Detector};
use feeding_msgs::feeding::{FoodItemArray, RgbdFrame};
use feeding_node_shell::drain::drain;
use feeding_node_shell::flow::InFlight;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::report::Every;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use ros2_client::dds::Subscription;
use ros2_client::Publisher;
use rustdds::mio1::{Events, Interest, Poll, Token};

const FRAMES: Token = Token(0);
const SCORED: Token = Token(1);

fn main() {
    let shell = match NodeShell::start("detection", &params::decls()) {
        Ok(s) => s,
        Err(e) => {
            if e.exit_code() == 0 {
                println!("{e}");
            } else {
                eprintln!("feeding-detection: {e}");
            }
            std::process::exit(e.exit_code());
        }
    };
    if let Err(e) = run(shell, ShutdownFlag::install().unwrap_or_default()) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

#[derive(Default)]
struct Stats {
    detected: u64,
    stale_dropped: u64,
    chain_full: u64,
    bad_frames: u64,
    publish_failed: u64,
}

fn run(mut shell: NodeShell, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let cfg = params::config(p)?;
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;
    let mut detector = Detector::new(&cfg).context("cannot start the detector")?;
    log::info!(target: "feeding", "model {} (card {:?}), ONNX Runtime {}",
        cfg.model_path.display(), detector.card().name, detector.runtime_path.display());

    let mut frames: Subscription<RgbdFrame> = shell.subscription(names::RGBD, &input_qos)?;
    let out: Publisher<FoodItemArray> =
        shell.publisher(names::ITEMS_DETECTED, &qos::default_qos())?;
    let mut poll = Poll::new()?;
    poll.registry()
        .register(&mut frames, FRAMES, Interest::READABLE)?;
    let flow_of = |p: &feeding_node_shell::Params| -> anyhow::Result<(usize, Duration)> {
        Ok((
            usize::try_from(p.i64("max_in_flight")?).unwrap_or(0),
            Duration::from_secs_f64(p.f64("in_flight_timeout_s")?),
        ))
    };
    let (limit, timeout) = flow_of(&shell.config.params)?;
    let mut flow = InFlight::new(limit, timeout);
    let mut scored: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_SCORED, &qos::default_qos())?;
    poll.registry()
        .register(&mut scored, SCORED, Interest::READABLE)?;
    let mut events = Events::with_capacity(16);
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    let mut stats = Stats::default();
    let mut stats_report = Every::stats();
    while !shutdown.requested() {
        let wait = flow.wait(Instant::now(), Duration::from_millis(100));
        feeding_node_shell::shutdown::poll_events(&mut poll, &mut events, wait)?;
        drain(
            &scored,
            1000,
            |items| flow.scored((items.header.stamp.sec, items.header.stamp.nanosec)),
            |e| {
                limiter.warn(
                    "scored",
                    format_args!("scored FoodItemArray does not decode, ignored: {e:?}"),
                )
            },
        );
        // Take everything waiting, keep only the newest.
        let mut newest: Option<RgbdFrame> = None;
        drain(
            &frames,
            10_000,
            |f| {
                if newest.replace(f).is_some() {
                    stats.stale_dropped += 1;
                }
            },
            |e| {
                limiter.warn(
                    "decode",
                    format_args!("RgbdFrame does not decode, dropped: {e:?}"),
                )
            },
        );
        if let Some(p) = shell.params_changed() {
            let (limit, timeout) = flow_of(&p)?;
            flow.set(limit, timeout);
            match params::config(&p).map(|c| detector.set_post(c.post)) {
                Ok(Ok(())) => log::info!(target: "feeding", "thresholds updated"),
                Ok(Err(e)) => log::error!(target: "feeding", "new thresholds refused: {e}"),
                Err(e) => log::error!(target: "feeding", "new thresholds refused: {e}"),
            }
        }
        // A frame that came while the chain below is full is dropped: it would only wait.
        let newest = newest.filter(|_| {
            let room = flow.has_room(Instant::now());
            stats.chain_full += u64::from(!room);
            room
        });
        if let Some(frame) = newest {
            let stamp = (frame.header.stamp.sec, frame.header.stamp.nanosec);
            match detector.process(&frame) {
                Ok(items) => match out.publish(items) {
                    Ok(()) => {
                        stats.detected += 1;
                        flow.started(stamp, Instant::now());
                    }
                    Err(e) => {
                        stats.publish_failed += 1;
                        limiter.warn("publish", format_args!("cannot publish: {e:?}"));
                    }
                },
                Err(e) => {
                    stats.bad_frames += 1;
                    limiter.warn("frame", format_args!("frame skipped: {e}"));
                }
            }
        }
        if stats_report.due(Instant::now()) {
            log::info!(target: "feeding", "detected {} frames, stale frames dropped {}, dropped with the chain full {} (given up after the timeout {}), bad frames {}, publish failures {}",
                stats.detected, stats.stale_dropped, stats.chain_full, flow.timed_out(), stats.bad_frames, stats.publish_failed);
        }
    }
    log::info!(target: "feeding", "shutting down: detected {} frames, stale frames dropped {}",
        stats.detected, stats.stale_dropped);
    Ok(())
}
