//! `feeding-env-classifier`: the ROS shell around [`feeding_env_classifier::EnvClassifier`].
//! Subscribes `/feeding/rgbd` (RgbdFrame) and `/feeding/food_items/detected`
//! (FoodItemArray), matches them by exact header stamp keeping the last few frames
//! ([`feeding_env_classifier::queue::FrameQueue`]), publishes the items with `environment`
//! and `plate` on `/feeding/food_items/classified`. While it waits for the detections of
//! the newest frame it already decodes that frame and finds its plate, so only the
//! per-item work is left when they come; it always classifies the newest matched
//! detections (older ones waiting are stale: dropped and counted). It prepares a frame
//! ahead only while the chain below has room (`max_in_flight`, counted by
//! `/feeding/food_items/scored`, [`feeding_node_shell::flow`]), the rule the detector takes
//! frames by, so it does not spend a core on frames the detector drops. Frames come best
//! effort by default (`frames_qos`): one that lost a fragment is skipped rather than
//! holding back the newer ones while it is repaired.
//! Parameters: `config/env_classifier.yaml`; topics are renamed with `-r FROM:=TO`.

use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_env_classifier::queue::{FrameQueue, Ready};
use feeding_env_classifier::{all_unknown, params, EnvClassifier};
use feeding_msgs::feeding::{FoodItemArray, RgbdFrame};
use feeding_node_shell::drain::drain_with;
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
const DETECTIONS: Token = Token(1);
const SCORED: Token = Token(2);

fn main() {
    let shell =
        NodeShell::start_or_exit("feeding-env-classifier", "env_classifier", &params::decls());
    if let Err(e) = run(shell, ShutdownFlag::install().unwrap_or_default()) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

#[derive(Default)]
struct Stats {
    classified: u64,
    no_plate: u64,
    unmatched: u64,
    stale_dropped: u64,
    bad_frames: u64,
    publish_failed: u64,
}

struct Node {
    classifier: EnvClassifier,
    out: Publisher<FoodItemArray>,
    limiter: RateLimiter,
    stats: Stats,
}

impl Node {
    fn log_limited(&mut self, key: &str, msg: std::fmt::Arguments<'_>) {
        self.limiter.warn(key, msg);
    }

    /// Classifies and publishes; returns the stamp published, if it was.
    fn handle(&mut self, (prepared, dets): Ready<'_>) -> Option<(i32, u32)> {
        let stamp = (dets.header.stamp.sec, dets.header.stamp.nanosec);
        let result = match prepared {
            Ok(p) => {
                let c = self.classifier.classify_prepared(p, &dets);
                if let Some(reason) = &c.no_plate {
                    self.stats.no_plate += 1;
                    self.log_limited(
                        "no_plate",
                        format_args!("no plate found, items UNKNOWN: {reason}"),
                    );
                }
                for r in &c.reports {
                    if let (Some(why), None) = (&r.unknown_reason, &c.no_plate) {
                        let why = why.clone();
                        self.log_limited(
                            "item_unknown",
                            format_args!("item {:?} UNKNOWN: {why}", r.id),
                        );
                    }
                }
                c.items
            }
            Err(e) => {
                self.stats.bad_frames += 1;
                self.log_limited(
                    "bad_frame",
                    format_args!("frame cannot be classified, items UNKNOWN: {e}"),
                );
                all_unknown(&dets)
            }
        };
        match self.out.publish(result) {
            Ok(()) => {
                self.stats.classified += 1;
                Some(stamp)
            }
            Err(err) => {
                self.stats.publish_failed += 1;
                self.log_limited("publish", format_args!("cannot publish: {err:?}"));
                None
            }
        }
    }
}

fn run(mut shell: NodeShell, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let cfg = params::config(p)?;
    let frames_kept = p.i64("frame_queue")?.max(1) as usize;
    let pending = p.i64("pending_detections")?.max(1) as usize;
    let prepare_ahead = p.bool("prepare_ahead")?;
    let max_in_flight = usize::try_from(p.i64("max_in_flight")?).unwrap_or(0);
    let in_flight_timeout = Duration::from_secs_f64(p.f64("in_flight_timeout_s")?);
    let opencv_threads = i32::try_from(p.i64("opencv_threads")?).unwrap_or(1);
    // 0 keeps OpenCV's default; a refusal only costs speed.
    if opencv_threads > 0 {
        if let Err(e) = opencv::core::set_num_threads(opencv_threads) {
            log::warn!(target: "feeding", "OpenCV keeps its default threads: {e}");
        }
    }
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;

    let frames_qos_name = p.string("frames_qos")?;
    let frames_qos = qos::by_name(&frames_qos_name)
        .with_context(|| format!("parameter 'frames_qos': unknown QoS {frames_qos_name:?}"))?;
    let mut frames: Subscription<RgbdFrame> = shell.subscription(names::RGBD, &frames_qos)?;
    let mut detections: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_DETECTED, &input_qos)?;
    let mut poll = Poll::new()?;
    poll.registry()
        .register(&mut frames, FRAMES, Interest::READABLE)?;
    poll.registry()
        .register(&mut detections, DETECTIONS, Interest::READABLE)?;
    let mut scored: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_SCORED, &qos::default_qos())?;
    poll.registry()
        .register(&mut scored, SCORED, Interest::READABLE)?;
    let mut flow = InFlight::new(max_in_flight, in_flight_timeout);
    let mut events = Events::with_capacity(16);
    let mut queue = FrameQueue::new(frames_kept, pending);
    let out = shell.publisher::<FoodItemArray>(names::ITEMS_CLASSIFIED, &qos::default_qos())?;
    let mut node = Node {
        classifier: EnvClassifier::new(cfg)?,
        out,
        limiter: RateLimiter::new(Duration::from_secs(1)),
        stats: Stats::default(),
    };
    let mut cfg = node.classifier.config().clone();
    let mut stats_report = Every::stats();
    // After work (a classification, a frame prepared) look again at once: more input may
    // have come meanwhile.
    let mut busy = false;
    while !shutdown.requested() {
        let timeout = if busy {
            Duration::ZERO
        } else {
            flow.wait(Instant::now(), Duration::from_millis(100))
        };
        feeding_node_shell::shutdown::poll_events(&mut poll, &mut events, timeout)?;
        drain_with(
            &scored,
            1000,
            &mut node,
            |_, items| flow.scored((items.header.stamp.sec, items.header.stamp.nanosec)),
            |n, e| {
                n.log_limited(
                    "scored",
                    format_args!("scored FoodItemArray does not decode, ignored: {e:?}"),
                )
            },
        );
        // Frames first, so detections of a frame that came in the same wake-up match.
        drain_with(
            &frames,
            1000,
            &mut node,
            |n, f| {
                for u in queue.push_frame(f) {
                    n.stats.unmatched += 1;
                    n.log_limited("unmatched", format_args!("dropped {u}"));
                }
            },
            |n, e| {
                n.log_limited(
                    "RgbdFrame",
                    format_args!("RgbdFrame does not decode, dropped: {e:?}"),
                )
            },
        );
        drain_with(
            &detections,
            1000,
            &mut node,
            |n, d| {
                if let Err(u) = queue.push_detections(d) {
                    n.stats.unmatched += 1;
                    n.log_limited("unmatched", format_args!("dropped {u}"));
                }
            },
            |n, e| {
                n.log_limited(
                    "FoodItemArray",
                    format_args!("FoodItemArray does not decode, dropped: {e:?}"),
                )
            },
        );
        if let Some(p) = shell.params_changed() {
            // The classifier figures are dynamic: frames prepared from now on use them.
            match params::config(&p).map(EnvClassifier::new) {
                Ok(Ok(c)) => {
                    cfg = c.config().clone();
                    node.classifier = c;
                    log::info!(target: "feeding", "classifier figures updated");
                }
                Ok(Err(e)) => log::error!(target: "feeding", "new figures refused: {e}"),
                Err(e) => log::error!(target: "feeding", "new figures refused: {e}"),
            }
        }
        busy = if let Some((ready, stale)) =
            queue.take_newest(|f| feeding_env_classifier::prepare_frame(&cfg, f))
        {
            node.stats.stale_dropped += stale as u64;
            if let Some(stamp) = node.handle(ready) {
                flow.started(stamp, Instant::now());
            }
            true
        } else if prepare_ahead && flow.has_room(Instant::now()) {
            // Nothing to classify: get the newest frame ready for its detections.
            queue.prepare_newest(|f| feeding_env_classifier::prepare_frame(&cfg, f))
        } else {
            false
        };
        if stats_report.due(Instant::now()) {
            let s = &node.stats;
            log::info!(target: "feeding", "classified {}, without a plate {}, unmatched detections {}, stale dropped {}, bad frames {}, publish failures {}",
                s.classified, s.no_plate, s.unmatched, s.stale_dropped, s.bad_frames, s.publish_failed);
        }
    }
    let s = &node.stats;
    log::info!(target: "feeding", "shutting down: classified {}, unmatched detections {}", s.classified, s.unmatched);
    Ok(())
}
