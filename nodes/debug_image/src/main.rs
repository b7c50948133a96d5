//! `feeding-debug-image`: subscribes `/feeding/rgbd` and an item list (default
//! `/feeding/food_items/scored`; remap to `/feeding/food_items/classified` to see the
//! environment stage alone), matches them by stamp, publishes the annotated colour image
//! on `/feeding/debug_image` (sensor_msgs/Image rgb8).

use std::time::{Duration, Instant};

use feeding_debug_image::annotate;
use feeding_msgs::sensor_msgs::Image;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::report::Every;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::stamp_match::{Dropped, MatchedInputs};
use feeding_node_shell::{qos, NodeShell, ParamDecl, ParamValue};

fn params() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "frame_queue",
            ParamValue::Integer(10),
            "RGB-D frames kept for matching",
        )
        .range(1.0, 100.0),
        ParamDecl::new(
            "pending_items",
            ParamValue::Integer(10),
            "item lists kept waiting for their frame",
        )
        .range(1.0, 100.0),
        ParamDecl::new(
            "max_rate_hz",
            ParamValue::Double(0.0),
            "publish at most this many images per second (0: every matched frame); a phone on \
             Wi-Fi needs fewer than the camera gives",
        )
        .range(0.0, 1000.0)
        .dynamic(),
    ]
}

fn main() {
    let shell = NodeShell::start_or_exit("feeding-debug-image", "debug_image", &params());
    if let Err(e) = run(shell, ShutdownFlag::install().unwrap_or_default()) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

fn run(mut shell: NodeShell, shutdown: ShutdownFlag) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let (frames_kept, pending) = (
        p.i64("frame_queue")? as usize,
        p.i64("pending_items")? as usize,
    );
    let mut inputs = MatchedInputs::new(
        &mut shell,
        names::RGBD,
        names::ITEMS_SCORED,
        // Best effort, as the perception nodes take frames: a viewer never holds the camera
        // back. Reliable, its reader fell behind under load and the camera's bounded frame
        // writer then had to fail frames for every node.
        &qos::sensor_data(),
        frames_kept,
        pending,
    )?;
    // At most 6 images (5.5 MB) kept for a slow reliable viewer.
    let out = shell.publisher_bounded::<Image>(names::DEBUG_IMAGE, &qos::reliable(2), 6)?;
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    let (mut published, mut dropped_n) = (0u64, 0u64);
    let mut stats_report = Every::stats();
    let mut max_rate_hz = shell.config.params.f64("max_rate_hz")?;
    let mut last_published: Option<Instant> = None;
    let mut rate_skipped = 0u64;
    while !shutdown.requested() {
        if let Some(p) = shell.params_changed() {
            max_rate_hz = p.f64("max_rate_hz")?;
            log::info!(target: "feeding", "max_rate_hz {max_rate_hz}");
        }
        let (matched, dropped) = inputs.wait(Duration::from_millis(100))?;
        for d in dropped {
            dropped_n += 1;
            let (key, text) = match d {
                Dropped::Unmatched(u) => ("unmatched", u.to_string()),
                Dropped::Undecodable(what, e) => (what, format!("{what} does not decode: {e}")),
            };
            if let Some(held) = limiter.allow(key, Instant::now()) {
                log::error!(target: "feeding", "dropped {text} ({held} more since the last report)");
            }
        }
        for (frame, items) in matched {
            if max_rate_hz > 0.0
                && last_published.is_some_and(|t| t.elapsed().as_secs_f64() < 1.0 / max_rate_hz)
            {
                rate_skipped += 1;
                continue;
            }
            last_published = Some(Instant::now());
            match annotate(&frame, &items)
                .map_err(|e| e.to_string())
                .and_then(|img| out.publish(img).map_err(|e| format!("{e:?}")))
            {
                Ok(()) => published += 1,
                Err(e) => {
                    if let Some(held) = limiter.allow("annotate", Instant::now()) {
                        log::error!(target: "feeding", "no debug image: {e} ({held} more since the last report)");
                    }
                }
            }
        }
        if stats_report.due(Instant::now()) {
            log::info!(target: "feeding", "debug images published {published}, inputs dropped {dropped_n}, skipped by max_rate_hz {rate_skipped}");
        }
    }
    Ok(())
}
