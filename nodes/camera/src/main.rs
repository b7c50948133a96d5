//! `feeding-camera`: the ROS shell around [`feeding_camera::FramePairer`]. Subscribes to
//! the RealSense driver's colour, aligned depth and camera_info topics (sensor-data QoS),
//! publishes `feeding_msgs/RgbdFrame` on `/feeding/rgbd`. With `color_transport:=compressed`
//! / `depth_transport:=compressedDepth` it takes image_transport's `<topic>/compressed` and
//! `<topic>/compressedDepth` instead (decoded by [`feeding_camera::transport`]). Topics are renamed with
//! `--ros-args -r FROM:=TO`. An input that stops flowing for `input_timeout_s` is logged
//! ([`feeding_node_shell::input_watch`]).

use std::time::{Duration, Instant};

use anyhow::Context as _;
use feeding_camera::{params, transport, Event, FramePairer};
use feeding_msgs::feeding::RgbdFrame;
use feeding_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use feeding_node_shell::input_watch::InputWatch;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::report::Every;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use ros2_client::dds::Subscription;
use rustdds::mio1::{Events, Interest, Poll, Token};

const COLOR: Token = Token(0);
const DEPTH: Token = Token(1);
const INFO: Token = Token(2);

const COLOR_COMPRESSED: Token = Token(3);
const DEPTH_COMPRESSED: Token = Token(4);

fn main() {
    let shell = NodeShell::start_or_exit("feeding-camera", "camera", &params::decls());
    let transports = match params::transports(&shell.config.params) {
        Ok(t) => t,
        Err(e) => {
            log::error!(target: "feeding", "{e}");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(
        shell,
        transports,
        ShutdownFlag::install().unwrap_or_default(),
    ) {
        log::error!(target: "feeding", "{e:#}");
        std::process::exit(1);
    }
}

fn run(
    mut shell: NodeShell,
    transports: params::Transports,
    shutdown: ShutdownFlag,
) -> anyhow::Result<()> {
    let p = &shell.config.params;
    let config = params::pairer_config(p)?;
    let qos_name = p.string("input_qos")?;
    let input_qos = qos::by_name(&qos_name)
        .with_context(|| format!("parameter 'input_qos': unknown QoS {qos_name:?}"))?;

    // image_transport names: the transport's topic is the base topic (after remapping)
    // plus `/compressed` or `/compressedDepth`.
    let color_base = shell.config.resolve_topic(names::COLOR_IMAGE);
    let depth_base = shell.config.resolve_topic(names::ALIGNED_DEPTH);
    let mut poll = Poll::new()?;
    let mut color: Option<Subscription<Image>> = None;
    let mut color_c: Option<Subscription<CompressedImage>> = None;
    let mut depth: Option<Subscription<Image>> = None;
    let mut depth_c: Option<Subscription<CompressedImage>> = None;
    if transports.color_compressed {
        let mut s = shell.subscription(&format!("{color_base}/compressed"), &input_qos)?;
        poll.registry()
            .register(&mut s, COLOR_COMPRESSED, Interest::READABLE)?;
        color_c = Some(s);
    } else {
        let mut s = shell.subscription(&color_base, &input_qos)?;
        poll.registry()
            .register(&mut s, COLOR, Interest::READABLE)?;
        color = Some(s);
    }
    if transports.depth_compressed {
        let mut s = shell.subscription(&format!("{depth_base}/compressedDepth"), &input_qos)?;
        poll.registry()
            .register(&mut s, DEPTH_COMPRESSED, Interest::READABLE)?;
        depth_c = Some(s);
    } else {
        let mut s = shell.subscription(&depth_base, &input_qos)?;
        poll.registry()
            .register(&mut s, DEPTH, Interest::READABLE)?;
        depth = Some(s);
    }
    let mut info: Subscription<CameraInfo> = shell.subscription(names::COLOR_INFO, &input_qos)?;
    // Reliable keep-last 10, and no more than 30 frames (45 MB) kept for a slow reliable
    // subscriber (node_shell::qos::to_dds).
    let out = shell.publisher_bounded::<RgbdFrame>(names::RGBD, &qos::default_qos(), 30)?;
    poll.registry()
        .register(&mut info, INFO, Interest::READABLE)?;
    log::info!(target: "feeding", "colour from {color_base}{}, depth from {depth_base}{}",
        if transports.color_compressed { "/compressed" } else { "" },
        if transports.depth_compressed { "/compressedDepth" } else { "" });
    let mut events = Events::with_capacity(16);

    let mut pairer = FramePairer::new(config);
    let mut limiter = RateLimiter::new(Duration::from_secs(1));
    let mut stats = Stats::default();
    let mut stats_report = Every::stats();
    let input_timeout = shell.config.params.f64("input_timeout_s")?;
    let mut watch = (input_timeout > 0.0).then(|| {
        InputWatch::new(
            &[
                &format!("colour image ({color_base})"),
                &format!("depth image ({depth_base})"),
                "camera_info (/camera/color/camera_info)",
            ],
            Duration::from_secs_f64(input_timeout),
        )
    });
    while !shutdown.requested() {
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(100),
        )?;
        if let Some(p) = shell.params_changed() {
            match params::pairer_config(&p) {
                Ok(c) => {
                    pairer.set_min_interval_ns(c.min_interval_ns);
                    log::info!(target: "feeding", "max_rate_hz updated");
                }
                Err(e) => log::error!(target: "feeding", "{e}"),
            }
        }
        for ev in events.iter() {
            let input = match ev.token() {
                COLOR | COLOR_COMPRESSED => 0,
                DEPTH | DEPTH_COMPRESSED => 1,
                _ => 2,
            };
            let mut taken = 0usize;
            let produced = match ev.token() {
                COLOR => color.as_ref().map_or_else(Vec::new, |s| {
                    drain(s, &mut limiter, &mut taken, "colour", |img| {
                        pairer.push_color(img)
                    })
                }),
                DEPTH => depth.as_ref().map_or_else(Vec::new, |s| {
                    drain(s, &mut limiter, &mut taken, "depth", |img| {
                        pairer.push_depth(img)
                    })
                }),
                COLOR_COMPRESSED => color_c.as_ref().map_or_else(Vec::new, |s| {
                    drain(s, &mut limiter, &mut taken, "compressed colour", |c| {
                        match transport::decode_color(&c) {
                            Ok(img) => pairer.push_color(img),
                            Err(e) => vec![Event::Dropped(e.into())],
                        }
                    })
                }),
                DEPTH_COMPRESSED => depth_c.as_ref().map_or_else(Vec::new, |s| {
                    drain(s, &mut limiter, &mut taken, "compressed depth", |c| {
                        match transport::decode_depth(&c) {
                            Ok(img) => pairer.push_depth(img),
                            Err(e) => vec![Event::Dropped(e.into())],
                        }
                    })
                }),
                INFO => drain(&info, &mut limiter, &mut taken, "camera_info", |ci| {
                    pairer.push_info(ci);
                    Vec::new()
                }),
                _ => Vec::new(),
            };
            if taken > 0 {
                if let Some(change) = watch.as_mut().and_then(|w| w.seen(input, Instant::now())) {
                    log::info!(target: "feeding", "{change}");
                }
            }
            for e in produced {
                match e {
                    Event::Frame(f) => match out.publish(*f) {
                        Ok(()) => stats.published += 1,
                        Err(err) => {
                            stats.publish_failed += 1;
                            if let Some(held) = limiter.allow("publish", Instant::now()) {
                                log::error!(target: "feeding", "cannot publish RgbdFrame: {err:?} ({held} more since last report)");
                            }
                        }
                    },
                    Event::RateLimited => stats.rate_limited += 1,
                    Event::Dropped(reason) => {
                        stats.dropped += 1;
                        if let Some(held) = limiter.allow(reason.kind(), Instant::now()) {
                            let more = if held > 0 {
                                format!(" ({held} more like it since the last report)")
                            } else {
                                String::new()
                            };
                            log::error!(target: "feeding", "dropped input: {reason}{more}");
                        }
                    }
                }
            }
        }
        for change in watch
            .as_mut()
            .map(|w| w.check(Instant::now()))
            .unwrap_or_default()
        {
            log::warn!(target: "feeding", "{change}; frames published so far {}", stats.published);
        }
        if stats_report.due(Instant::now()) {
            log::info!(target: "feeding", "frames published {}, inputs dropped {}, skipped by rate limit {}, publish failures {}",
                stats.published, stats.dropped, stats.rate_limited, stats.publish_failed);
        }
    }
    log::info!(target: "feeding", "shutting down: frames published {}, inputs dropped {}", stats.published, stats.dropped);
    Ok(())
}

#[derive(Default)]
struct Stats {
    published: u64,
    dropped: u64,
    rate_limited: u64,
    publish_failed: u64,
}

/// Takes every waiting sample; a sample that does not decode is logged (rate-limited) and skipped.
fn drain<T: serde::de::DeserializeOwned + 'static>(
    sub: &Subscription<T>,
    limiter: &mut RateLimiter,
    taken: &mut usize,
    what: &str,
    mut f: impl FnMut(T) -> Vec<Event>,
) -> Vec<Event> {
    let mut out = Vec::new();
    let d = feeding_node_shell::drain::drain(
        sub,
        1000,
        |msg| out.extend(f(msg)),
        |e| {
            if let Some(held) = limiter.allow(what, Instant::now()) {
                log::error!(target: "feeding", "{what} message does not decode, dropped: {e:?} ({held} more since last report)");
            }
        },
    );
    *taken += d.taken;
    out
}
