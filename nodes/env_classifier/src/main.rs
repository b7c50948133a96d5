//! `feeding-env-classifier`: the ROS shell around [`feeding_env_classifier::EnvClassifier`].
//! Subscribes `/feeding/rgbd` (RgbdFrame) and `/feeding/food_items/detected`
//! (FoodItemArray), matches them by exact header stamp keeping the last few frames,
//! publishes the items with `environment` and `plate` on `/feeding/food_items/classified`.
//! Parameters: `config/env_classifier.yaml`; topics are renamed with `-r FROM:=TO`.

use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_env_classifier::{all_unknown, params, EnvClassifier};
use feeding_msgs::feeding::FoodItemArray;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::stamp_match::{Dropped, Matched, MatchedInputs};
use feeding_node_shell::{qos, NodeShell};
use ros2_client::Publisher;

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

    fn handle(&mut self, (frame, dets): Matched) {
        let result = match self.classifier.classify(&frame, &dets) {
            Ok(c) => {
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
            Ok(()) => self.stats.classified += 1,
            Err(err) => {
                self.stats.publish_failed += 1;
                self.log_limited("publish", format_args!("cannot publish: {err:?}"));
            }
        }
    }
}

fn run(mut shell: NodeShell, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let cfg = params::config(p)?;
    let frames_kept = p.i64("frame_queue")?.max(1) as usize;
    let pending = p.i64("pending_detections")?.max(1) as usize;
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;

    let mut inputs = MatchedInputs::new(
        &mut shell,
        "/feeding/rgbd",
        "/feeding/food_items/detected",
        &input_qos,
        frames_kept,
        pending,
    )?;
    let out =
        shell.publisher::<FoodItemArray>("/feeding/food_items/classified", &qos::default_qos())?;
    let mut node = Node {
        classifier: EnvClassifier::new(cfg)?,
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
        for m in matched {
            node.handle(m);
        }
        if last_report.elapsed() >= Duration::from_secs(10) {
            let s = &node.stats;
            log::info!(target: "feeding", "classified {}, without a plate {}, unmatched detections {}, bad frames {}, publish failures {}",
                s.classified, s.no_plate, s.unmatched, s.bad_frames, s.publish_failed);
            last_report = Instant::now();
        }
    }
    let s = &node.stats;
    log::info!(target: "feeding", "shutting down: classified {}, unmatched detections {}", s.classified, s.unmatched);
    Ok(())
}
