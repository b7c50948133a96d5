//! `feeding-spanet`: the ROS shell around [`feeding_spanet::Spanet`]. Subscribes
//! `/feeding/rgbd` (RgbdFrame, QoS `input_qos`: best effort by default, so a frame that
//! lost a fragment is skipped rather than holding back the newer ones while it is
//! repaired) and `/feeding/food_items/classified` (FoodItemArray, reliable), matches them
//! by exact header stamp keeping the last few frames, always scores the newest matched
//! frame (older ones waiting are dropped and counted), and publishes the items with
//! rates, axis and pose on `/feeding/food_items/scored`.
//!
//! With `speculate` (the default) it also subscribes `/feeding/food_items/detected` and,
//! while the classifier works on a frame, runs the model on that frame's detections with
//! each item's environment from the last classified frame (the classifier smooths labels
//! over frames, so they rarely change). When the classified items come with the same
//! ids, boxes and environments, that inference is used and only the poses are left;
//! otherwise the items are scored again, so the output is what it would be without.
//! Parameters: `config/spanet.yaml`; topics are renamed with `-r FROM:=TO`.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_msgs::feeding::RgbdFrame;
use feeding_msgs::feeding::{FoodItem, FoodItemArray};
use feeding_node_shell::drain::drain_with;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::report::Every;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::stamp_match::{Matched, StampMatcher};
use feeding_node_shell::{qos, NodeShell};
use feeding_spanet::{params, Inference, Spanet, SpanetConfig};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::dds::Subscription;
use ros2_client::Publisher;

const FRAMES: Token = Token(0);
const ITEMS: Token = Token(1);
const DETECTED: Token = Token(2);

fn main() {
    let shell = NodeShell::start_or_exit("feeding-spanet", "spanet", &params::decls());
    // A parameter with a value the node cannot use exits 2, as a malformed one does.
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

#[derive(Default)]
struct Stats {
    scored: u64,
    stale_dropped: u64,
    unmatched: u64,
    bad_frames: u64,
    publish_failed: u64,
    speculated: u64,
    speculation_used: u64,
}

struct Node {
    spanet: Spanet,
    out: Publisher<FoodItemArray>,
    limiter: RateLimiter,
    stats: Stats,
    /// The inference run ahead on the newest detections, if any.
    speculation: Option<Inference>,
    /// Each item's environment in the last classified frame.
    last_env: HashMap<String, u8>,
}

impl Node {
    fn log_limited(&mut self, key: &str, msg: std::fmt::Arguments<'_>) {
        self.limiter.warn(key, msg);
    }

    /// Runs the model on `dets` with each item's last known environment, to be used if
    /// the classified items of the same frame agree.
    fn speculate(&mut self, (frame, dets): Matched) {
        let mut items = dets;
        for it in &mut items.items {
            it.environment = self
                .last_env
                .get(&it.id)
                .copied()
                .unwrap_or(FoodItem::UNKNOWN);
        }
        self.speculation = self.spanet.infer_items(&frame, &items).ok();
        self.stats.speculated += 1;
    }

    fn handle(&mut self, (frame, items): Matched) {
        let mut unscored = items.clone();
        for i in &mut unscored.items {
            i.success_rates.clear();
            i.skewer_axis_px.clear();
        }
        self.last_env = items
            .items
            .iter()
            .map(|i| (i.id.clone(), i.environment))
            .collect();
        let ahead = self
            .speculation
            .take()
            .filter(|inf| self.spanet.fits(inf, &frame, &items));
        let scored = match ahead {
            Some(inf) => {
                self.stats.speculation_used += 1;
                Ok(self.spanet.finish(&frame, items, inf))
            }
            None => self.spanet.score(&frame, items),
        };
        let result = match scored {
            Ok(s) => {
                for r in &s.reports {
                    if let Some(why) = &r.unscored {
                        let msg = format!("item {:?} not scored: {why}", r.id);
                        self.log_limited("unscored", format_args!("{msg}"));
                    }
                    if r.no_depth {
                        let msg = format!(
                            "item {:?}: no depth in its box and no table plane, pose left zero",
                            r.id
                        );
                        self.log_limited("no_depth", format_args!("{msg}"));
                    }
                }
                s.items
            }
            Err(e) => {
                self.stats.bad_frames += 1;
                self.log_limited(
                    "bad_frame",
                    format_args!("frame not scored, items published without rates: {e}"),
                );
                unscored
            }
        };
        match self.out.publish(result) {
            Ok(()) => self.stats.scored += 1,
            Err(err) => {
                self.stats.publish_failed += 1;
                self.log_limited("publish", format_args!("cannot publish: {err:?}"));
            }
        }
    }
}

fn run(mut shell: NodeShell, cfg: SpanetConfig, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let frames_kept = p.i64("frame_queue")?.max(1) as usize;
    let pending = p.i64("pending_items")?.max(1) as usize;
    let speculate = p.bool("speculate")?;
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;
    let spanet = Spanet::new(&cfg).context("cannot start SPANet")?;
    log::info!(target: "feeding", "model {} (card {:?}, crop {} px), ONNX Runtime {}",
        cfg.model_path.display(), spanet.card().name, spanet.card().input.size, spanet.runtime_path.display());

    let mut frames: Subscription<RgbdFrame> = shell.subscription(names::RGBD, &input_qos)?;
    let mut classified: Subscription<FoodItemArray> =
        shell.subscription(names::ITEMS_CLASSIFIED, &qos::default_qos())?;
    let mut poll = Poll::new()?;
    poll.registry()
        .register(&mut frames, FRAMES, Interest::READABLE)?;
    poll.registry()
        .register(&mut classified, ITEMS, Interest::READABLE)?;
    let mut detected: Option<Subscription<FoodItemArray>> = None;
    if speculate {
        let mut d = shell.subscription(names::ITEMS_DETECTED, &qos::default_qos())?;
        poll.registry()
            .register(&mut d, DETECTED, Interest::READABLE)?;
        detected = Some(d);
    }
    let mut events = Events::with_capacity(16);
    let mut matcher = StampMatcher::new(frames_kept, pending);
    // The same frames for the detections (speculation only).
    let mut ahead_matcher = StampMatcher::new(frames_kept, pending);
    let out = shell.publisher::<FoodItemArray>(names::ITEMS_SCORED, &qos::default_qos())?;
    let mut node = Node {
        spanet,
        out,
        limiter: RateLimiter::new(Duration::from_secs(1)),
        stats: Stats::default(),
        speculation: None,
        last_env: HashMap::new(),
    };
    let mut stats_report = Every::stats();
    let mut last_scored = (i32::MIN, 0u32);
    while !shutdown.requested() {
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(100),
        )?;
        if let Some(p) = shell.params_changed() {
            match params::config(&p)
                .map(|c| node.spanet.set_unknown_environment(c.unknown_environment))
            {
                Ok(Ok(())) => log::info!(target: "feeding", "unknown_environment updated"),
                Ok(Err(e)) => {
                    log::error!(target: "feeding", "new unknown_environment refused: {e}")
                }
                Err(e) => log::error!(target: "feeding", "new unknown_environment refused: {e}"),
            }
        }
        // Frames first, so items of a frame that came in the same wake-up match.
        let mut matched: Vec<Matched> = Vec::new();
        let mut ahead: Vec<Matched> = Vec::new();
        drain_with(
            &frames,
            1000,
            &mut node,
            |n, f| {
                let f = Arc::new(f);
                if detected.is_some() {
                    // Detections this frame shows will never match are of no use ahead:
                    // nothing to report about them.
                    ahead.extend(ahead_matcher.push_frame(Arc::clone(&f)).0);
                }
                let (m, dropped) = matcher.push_frame(f);
                matched.extend(m);
                for u in dropped {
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
            &classified,
            1000,
            &mut node,
            |n, items| match matcher.push_detections(items) {
                Ok(Some(m)) => matched.push(m),
                Ok(None) => {}
                Err(u) => {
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
        if let Some(d) = &detected {
            drain_with(
                d,
                1000,
                &mut node,
                |_, dets| {
                    if let Ok(Some(m)) = ahead_matcher.push_detections(dets) {
                        ahead.push(m);
                    }
                },
                |n, e| {
                    n.log_limited(
                        "FoodItemArray",
                        format_args!("detections do not decode, not used ahead: {e:?}"),
                    )
                },
            );
        }
        let stamp = |(f, _): &Matched| (f.header.stamp.sec, f.header.stamp.nanosec);
        // Always the newest: older matched frames still waiting are stale.
        matched.sort_by_key(stamp);
        let n = matched.len();
        if let Some(m) = matched.into_iter().last() {
            node.stats.stale_dropped += (n - 1) as u64;
            last_scored = last_scored.max(stamp(&m));
            node.handle(m);
        }
        // Then, ahead of its classification, the newest frame not yet scored.
        if let Some(m) = ahead.into_iter().max_by_key(stamp) {
            if stamp(&m) > last_scored {
                node.speculate(m);
            }
        }
        if stats_report.due(Instant::now()) {
            let s = &node.stats;
            log::info!(target: "feeding", "scored {} ({} with the inference run ahead, of {} run), stale dropped {}, unmatched {}, bad frames {}, publish failures {}",
                s.scored, s.speculation_used, s.speculated, s.stale_dropped, s.unmatched, s.bad_frames, s.publish_failed);
        }
    }
    let s = &node.stats;
    log::info!(target: "feeding", "shutting down: scored {} ({} with the inference run ahead, of {} run), stale dropped {}, unmatched {}",
        s.scored, s.speculation_used, s.speculated, s.stale_dropped, s.unmatched);
    Ok(())
}
