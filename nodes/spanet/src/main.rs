//! `feeding-spanet`: the ROS shell around [`feeding_spanet::Spanet`]. Subscribes
//! `/feeding/rgbd` (RgbdFrame) and `/feeding/food_items/classified` (FoodItemArray),
//! matches them by exact header stamp keeping the last few frames, always scores the
//! newest matched frame (older ones waiting are dropped and counted), and publishes the
//! items with rates, axis and pose on `/feeding/food_items/scored`.
//! Parameters: `config/spanet.yaml`; topics are renamed with `-r FROM:=TO`.

use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_msgs::feeding::FoodItemArray;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::stamp_match::{Dropped, Matched, MatchedInputs};
use feeding_node_shell::{qos, NodeShell};
use feeding_spanet::{params, Spanet, SpanetConfig};
use ros2_client::Publisher;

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
}

struct Node {
    spanet: Spanet,
    out: Publisher<FoodItemArray>,
    limiter: RateLimiter,
    stats: Stats,
}

impl Node {
    fn log_limited(&mut self, key: &str, msg: std::fmt::Arguments<'_>) {
        self.limiter.warn(key, msg);
    }

    fn handle(&mut self, (frame, items): Matched) {
        let mut unscored = items.clone();
        for i in &mut unscored.items {
            i.success_rates.clear();
            i.skewer_axis_px.clear();
        }
        let result = match self.spanet.score(&frame, items) {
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
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;
    let spanet = Spanet::new(&cfg).context("cannot start SPANet")?;
    log::info!(target: "feeding", "model {} (card {:?}, crop {} px), ONNX Runtime {}",
        cfg.model_path.display(), spanet.card().name, spanet.card().input.size, spanet.runtime_path.display());

    let mut inputs = MatchedInputs::new(
        &mut shell,
        "/feeding/rgbd",
        "/feeding/food_items/classified",
        &input_qos,
        frames_kept,
        pending,
    )?;
    let out =
        shell.publisher::<FoodItemArray>("/feeding/food_items/scored", &qos::default_qos())?;
    let mut node = Node {
        spanet,
        out,
        limiter: RateLimiter::new(Duration::from_secs(1)),
        stats: Stats::default(),
    };
    let mut last_report = Instant::now();
    while !shutdown.requested() {
        let (matched, dropped) = inputs.wait(Duration::from_millis(100))?;
        for d in dropped {
            match d {
                Dropped::Unmatched(u) => {
                    node.stats.unmatched += 1;
                    node.log_limited("unmatched", format_args!("dropped {u}"));
                }
                Dropped::Undecodable(what, e) => {
                    node.log_limited(what, format_args!("{what} does not decode, dropped: {e}"))
                }
            }
        }
        // Always the newest: older matched frames still waiting are stale.
        let n = matched.len();
        if let Some(m) = matched.into_iter().last() {
            node.stats.stale_dropped += (n - 1) as u64;
            node.handle(m);
        }
        if last_report.elapsed() >= Duration::from_secs(10) {
            let s = &node.stats;
            log::info!(target: "feeding", "scored {}, stale dropped {}, unmatched {}, bad frames {}, publish failures {}",
                s.scored, s.stale_dropped, s.unmatched, s.bad_frames, s.publish_failed);
            last_report = Instant::now();
        }
    }
    let s = &node.stats;
    log::info!(target: "feeding", "shutting down: scored {}, stale dropped {}, unmatched {}", s.scored, s.stale_dropped, s.unmatched);
    Ok(())
}
