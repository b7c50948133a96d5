//! `feeding-msg-probe`: the Rust end of the interop tests against Cyclone DDS.
//!
//! - `publish [--period-ms N]`: prints one JSON line per type (`type`, `topic`, `value`),
//!   then publishes that sample on `/probe/<pkg>/<Name>` (reliable, transient-local,
//!   keep-last 1) every period until SIGINT.
//! - `echo [--duration S]`: subscribes to `/probe_in/<pkg>/<Name>` for every type
//!   (reliable, volatile, keep-last 10) and prints a JSON line per message received.
//! - `realsense [--rate HZ] [--duration S] [--width W] [--height H]`: a synthetic
//!   RealSense D415 on the realsense2_camera topics (colour rgb8, aligned depth 16UC1 mm,
//!   camera_info), paced at the rate, every frame's pixels a function of its index.
//! - `transport-pub --kind image|wrench [--rate HZ] [--count N] [--reliable 0|1]`: the
//!   transport benchmark's sender (bench/transport.py): `N` 640x480 rgb8 images (or
//!   wrenches) on `/bench/image` (`/bench/wrench`), paced at the rate, each stamped with
//!   the wall clock as it is published; then prints its send figures as JSON.
//! - `transport-sub --kind image|wrench [--count N] [--timeout S] [--reliable 0|1]`: the
//!   receiver: waits (mio, no polling delay) and prints one JSON line with the one-way
//!   latency of each sample received (receive wall clock minus stamp) and the count.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use feeding_msgs::builtin_interfaces::{Duration as RosDuration, Time};
use feeding_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use feeding_msgs::feeding::*;
use feeding_msgs::geometry_msgs::*;
use feeding_msgs::rosgraph_msgs::Clock;
use feeding_msgs::sensor_msgs::*;
use feeding_msgs::std_msgs::Header;
use feeding_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use feeding_msgs::RosMessage;
use feeding_node_shell::shutdown::ShutdownFlag;
use feeding_node_shell::{qos, NodeShell};
use ros2_client::dds::{Publisher, Subscription};

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_123,
            nanosec: 456_789_012,
        },
        frame_id: "camera_color_optical_frame".into(),
    }
}

fn image() -> Image {
    Image {
        header: header(),
        height: 3,
        width: 4,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 12,
        data: (0..36u8).map(|i| i.wrapping_mul(7)).collect(),
    }
}

fn roi() -> RegionOfInterest {
    RegionOfInterest {
        x_offset: 10,
        y_offset: 20,
        height: 30,
        width: 40,
        do_rectify: true,
    }
}

fn camera_info() -> CameraInfo {
    CameraInfo {
        header: header(),
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.001, 0.002, 0.0],
        k: [615.5, 0.0, 320.25, 0.0, 615.75, 240.5, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            615.5, 0.0, 320.25, 0.0, 0.0, 615.75, 240.5, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 1,
        binning_y: 2,
        roi: roi(),
    }
}

fn pose() -> Pose {
    Pose {
        position: Point {
            x: 0.1,
            y: -0.2,
            z: 0.35,
        },
        orientation: Quaternion {
            x: 0.0,
            y: std::f64::consts::FRAC_1_SQRT_2,
            z: 0.0,
            w: std::f64::consts::FRAC_1_SQRT_2,
        },
    }
}

fn target() -> AcquisitionTarget {
    AcquisitionTarget {
        header: Header {
            frame_id: "j2n6s200_link_base".into(),
            ..header()
        },
        item_id: "item-3".into(),
        action: AcquisitionTarget::TA90,
        expected_success: 0.8125,
        food_pose: pose(),
        skewer_force_n: 22.0,
    }
}

fn food_item() -> FoodItem {
    FoodItem {
        id: "item-3".into(),
        label: "banana".into(),
        detection_score: 0.9375,
        bbox: roi(),
        environment: FoodItem::WALL,
        success_rates: vec![0.5, 0.25, 0.75, 0.125, 0.875, 0.0625],
        skewer_axis_px: vec![
            Point {
                x: 100.5,
                y: 200.25,
                z: 0.0,
            },
            Point {
                x: 140.0,
                y: 210.0,
                z: 0.0,
            },
        ],
        pose: pose(),
    }
}

fn plate() -> Plate {
    Plate {
        found: true,
        center_u: 320.5,
        center_v: 240.25,
        radius_px: 130.0,
        table_plane: [0.0001, -0.0002, 0.42],
    }
}

/// Calls `$f!(Type, sample)` for every type the graph uses.
macro_rules! for_each_type {
    ($f:ident) => {
        $f!(
            Time,
            Time {
                sec: -5,
                nanosec: 999_999_999
            }
        );
        $f!(
            RosDuration,
            RosDuration {
                sec: 3,
                nanosec: 250_000_000
            }
        );
        $f!(Header, header());
        $f!(Image, image());
        $f!(
            CompressedImage,
            CompressedImage {
                header: header(),
                format: "jpeg".into(),
                data: vec![0xff, 0xd8, 0xff, 0xe0, 0, 16]
            }
        );
        $f!(CameraInfo, camera_info());
        $f!(RegionOfInterest, roi());
        $f!(
            JointState,
            JointState {
                header: header(),
                name: (1..=6).map(|i| format!("j2n6s200_joint_{i}")).collect(),
                position: vec![0.1, 2.9, 1.3, -2.1, 1.4, 0.0],
                velocity: vec![0.0; 6],
                effort: vec![]
            }
        );
        $f!(
            Point,
            Point {
                x: 1.5,
                y: -2.5,
                z: 3.25
            }
        );
        $f!(
            Quaternion,
            Quaternion {
                x: 0.5,
                y: 0.5,
                z: -0.5,
                w: 0.5
            }
        );
        $f!(Pose, pose());
        $f!(
            PoseStamped,
            PoseStamped {
                header: header(),
                pose: pose()
            }
        );
        $f!(
            Vector3,
            Vector3 {
                x: 0.25,
                y: -9.81,
                z: 1e-3
            }
        );
        $f!(
            Wrench,
            Wrench {
                force: Vector3 {
                    x: 1.0,
                    y: 2.0,
                    z: -22.5
                },
                torque: Vector3 {
                    x: 0.01,
                    y: -0.02,
                    z: 0.03
                }
            }
        );
        $f!(
            WrenchStamped,
            WrenchStamped {
                header: Header {
                    frame_id: "forque_sensor".into(),
                    ..header()
                },
                wrench: Wrench {
                    force: Vector3 {
                        x: 0.5,
                        y: -0.5,
                        z: 4.0
                    },
                    torque: Vector3 {
                        x: 0.1,
                        y: 0.2,
                        z: 0.3
                    }
                }
            }
        );
        $f!(
            JointTrajectory,
            JointTrajectory {
                header: header(),
                joint_names: vec!["j2n6s200_joint_1".into(), "j2n6s200_joint_2".into()],
                points: vec![
                    JointTrajectoryPoint {
                        positions: vec![0.1, 2.0],
                        velocities: vec![0.0, 0.1],
                        accelerations: vec![],
                        effort: vec![],
                        time_from_start: RosDuration {
                            sec: 0,
                            nanosec: 500_000_000
                        }
                    },
                    JointTrajectoryPoint {
                        positions: vec![0.2, 2.1],
                        velocities: vec![0.0, 0.0],
                        accelerations: vec![],
                        effort: vec![],
                        time_from_start: RosDuration { sec: 1, nanosec: 0 }
                    },
                ]
            }
        );
        $f!(
            JointTrajectoryPoint,
            JointTrajectoryPoint {
                positions: vec![0.3],
                velocities: vec![0.4],
                accelerations: vec![0.5],
                effort: vec![0.6],
                time_from_start: RosDuration { sec: 2, nanosec: 1 }
            }
        );
        $f!(
            DiagnosticArray,
            DiagnosticArray {
                header: header(),
                status: vec![DiagnosticStatus {
                    level: DiagnosticStatus::WARN,
                    name: "camera".into(),
                    message: "2 frames dropped".into(),
                    hardware_id: "d415".into(),
                    values: vec![KeyValue {
                        key: "dropped".into(),
                        value: "2".into()
                    }]
                }]
            }
        );
        $f!(
            DiagnosticStatus,
            DiagnosticStatus {
                level: DiagnosticStatus::ERROR,
                name: "forque".into(),
                message: "no wrench for 0.2 s".into(),
                hardware_id: "nano25".into(),
                values: vec![]
            }
        );
        $f!(
            KeyValue,
            KeyValue {
                key: "k".into(),
                value: "v".into()
            }
        );
        $f!(
            Clock,
            Clock {
                clock: Time {
                    sec: 12,
                    nanosec: 34
                }
            }
        );
        $f!(
            RgbdFrame,
            RgbdFrame {
                header: header(),
                color: image(),
                depth: Image {
                    encoding: "16UC1".into(),
                    step: 8,
                    data: (0..24u8).collect(),
                    ..image()
                },
                camera_info: camera_info()
            }
        );
        $f!(Plate, plate());
        $f!(FoodItem, food_item());
        $f!(
            FoodItemArray,
            FoodItemArray {
                header: header(),
                items: vec![
                    food_item(),
                    FoodItem {
                        id: "item-4".into(),
                        label: "grape".into(),
                        ..FoodItem::default()
                    }
                ],
                plate: plate()
            }
        );
        $f!(AcquisitionTarget, target());
        $f!(
            AcquisitionTrial,
            AcquisitionTrial {
                stamp: Time {
                    sec: 100,
                    nanosec: 5
                },
                food: "carrot".into(),
                environment: FoodItem::STACK,
                action: AcquisitionTarget::VS90,
                success: true,
                peak_force_n: 21.5,
                item_id: "item-3".into(),
                decided_by: AcquisitionTrial::DECIDED_BY_PERSON
            }
        );
    };
}

fn topic_of<T: RosMessage>(prefix: &str) -> String {
    let mut parts = T::TYPE_NAME.split('/');
    let pkg = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    format!("/{prefix}/{pkg}/{name}")
}

fn main() {
    let shell = match NodeShell::start("msg_probe", &[]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("feeding-msg-probe: {e}");
            std::process::exit(e.exit_code());
        }
    };
    let shutdown = ShutdownFlag::install().unwrap_or_default();
    if let Err(e) = run(shell, &shutdown) {
        eprintln!("feeding-msg-probe: {e:#}");
        std::process::exit(1);
    }
}

fn run(mut shell: NodeShell, shutdown: &ShutdownFlag) -> anyhow::Result<()> {
    let args = shell.config.own_args.clone();
    let flag = |name: &str, default: f64| -> anyhow::Result<f64> {
        match args.iter().position(|a| a == name) {
            Some(i) => args
                .get(i + 1)
                .with_context(|| format!("{name} needs a value"))?
                .parse::<f64>()
                .with_context(|| format!("{name} needs a number")),
            None => Ok(default),
        }
    };
    match args.first().map(String::as_str) {
        Some("publish") => publish(&mut shell, shutdown, Duration::from_secs_f64(flag("--period-ms", 200.0)? / 1000.0)),
        Some("echo") => echo(&mut shell, shutdown, Duration::from_secs_f64(flag("--duration", 20.0)?)),
        Some("realsense") => realsense(
            &mut shell,
            shutdown,
            flag("--rate", 30.0)?,
            flag("--duration", 10.0)?,
            flag("--width", 640.0)? as u32,
            flag("--height", 480.0)? as u32,
        ),
        Some("transport-pub") => transport_pub(
            &mut shell,
            shutdown,
            &kind_arg(&args)?,
            flag("--rate", 30.0)?,
            flag("--count", 300.0)? as u32,
            flag("--reliable", 0.0)? != 0.0,
        ),
        Some("transport-sub") => transport_sub(
            &mut shell,
            shutdown,
            &kind_arg(&args)?,
            flag("--count", 300.0)? as u32,
            Duration::from_secs_f64(flag("--timeout", 30.0)?),
            flag("--reliable", 0.0)? != 0.0,
        ),
        _ => bail!("usage: feeding-msg-probe publish [--period-ms N] | echo [--duration S] | realsense [--rate HZ] [--duration S] [--width W] [--height H] | transport-pub|transport-sub --kind image|wrench [--rate HZ] [--count N] [--timeout S] [--reliable 0|1] [--ros-args ...]"),
    }
}

fn publish(shell: &mut NodeShell, shutdown: &ShutdownFlag, period: Duration) -> anyhow::Result<()> {
    let mut senders: Vec<Box<dyn Fn() -> anyhow::Result<()>>> = Vec::new();
    let mut stdout = std::io::stdout().lock();
    macro_rules! add {
        ($t:ty, $sample:expr) => {{
            let sample: $t = $sample;
            let topic = topic_of::<$t>("probe");
            let line = serde_json::json!({"type": <$t as RosMessage>::TYPE_NAME, "topic": topic, "value": sample});
            writeln!(stdout, "{line}")?;
            let p: Publisher<$t> = shell.publisher(&topic, &qos::latched())?;
            senders.push(Box::new(move || p.publish(sample.clone()).map_err(|e| anyhow::anyhow!("{topic}: {e:?}"))));
        }};
    }
    for_each_type!(add);
    stdout.flush()?;
    drop(stdout);
    while !shutdown.requested() {
        for s in &senders {
            if let Err(e) = s() {
                log::error!(target: "feeding", "{e}");
            }
        }
        std::thread::sleep(period);
    }
    Ok(())
}

fn echo(shell: &mut NodeShell, shutdown: &ShutdownFlag, duration: Duration) -> anyhow::Result<()> {
    let mut takers: Vec<Box<dyn Fn() -> Option<String>>> = Vec::new();
    macro_rules! add {
        ($t:ty, $sample:expr) => {{
            let _ = || -> $t { $sample };
            let topic = topic_of::<$t>("probe_in");
            let s: Subscription<$t> = shell.subscription(&topic, &qos::default_qos())?;
            takers.push(Box::new(move || match s.take() {
                Ok(Some((m, _))) => Some(serde_json::json!({"type": <$t as RosMessage>::TYPE_NAME, "value": m}).to_string()),
                Ok(None) => None,
                Err(e) => Some(serde_json::json!({"type": <$t as RosMessage>::TYPE_NAME, "error": format!("{e:?}")}).to_string()),
            }));
        }};
    }
    for_each_type!(add);
    let start = Instant::now();
    let mut stdout = std::io::stdout();
    while !shutdown.requested() && start.elapsed() < duration {
        let mut any = false;
        for t in &takers {
            while let Some(line) = t() {
                writeln!(stdout, "{line}")?;
                stdout.flush()?;
                any = true;
            }
        }
        if !any {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    Ok(())
}

/// Colour and depth of synthetic frame `i`: a moving gradient and a tilted plane.
pub fn synthetic_frame(i: u32, w: u32, h: u32) -> (Vec<u8>, Vec<u8>) {
    let mut color = Vec::with_capacity((w * h * 3) as usize);
    let mut depth = Vec::with_capacity((w * h * 2) as usize);
    for v in 0..h {
        for u in 0..w {
            color.extend_from_slice(&[(u + i) as u8, (v + 2 * i) as u8, (u ^ v) as u8]);
            let mm = 400 + (u / 8) as u16 + (v / 16) as u16 + (i % 50) as u16;
            depth.extend_from_slice(&mm.to_le_bytes());
        }
    }
    (color, depth)
}

fn realsense(
    shell: &mut NodeShell,
    shutdown: &ShutdownFlag,
    rate: f64,
    duration: f64,
    w: u32,
    h: u32,
) -> anyhow::Result<()> {
    if !(rate > 0.0 && rate.is_finite()) || w == 0 || h == 0 {
        bail!("--rate, --width and --height must be positive");
    }
    let q = qos::default_qos();
    let color_pub: Publisher<Image> = shell.publisher("/camera/color/image_raw", &q)?;
    let depth_pub: Publisher<Image> =
        shell.publisher("/camera/aligned_depth_to_color/image_raw", &q)?;
    let info_pub: Publisher<CameraInfo> = shell.publisher("/camera/color/camera_info", &q)?;
    let period = Duration::from_secs_f64(1.0 / rate);
    let frames = (duration * rate).round() as u32;
    // Let subscribers match before the first frame.
    std::thread::sleep(Duration::from_millis(1500));
    let start = Instant::now();
    for i in 0..frames {
        if shutdown.requested() {
            break;
        }
        let due = start + period * i;
        sleep_until(due, Duration::from_millis(2));
        let header = Header {
            stamp: Time::now(),
            frame_id: "camera_color_optical_frame".into(),
        };
        let (c, d) = synthetic_frame(i, w, h);
        let color = Image {
            header: header.clone(),
            height: h,
            width: w,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: w * 3,
            data: c,
        };
        let depth = Image {
            header: Header {
                frame_id: "camera_depth_optical_frame".into(),
                ..header.clone()
            },
            height: h,
            width: w,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: w * 2,
            data: d,
        };
        let info = CameraInfo {
            header,
            height: h,
            width: w,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [
                615.0,
                0.0,
                w as f64 / 2.0,
                0.0,
                615.0,
                h as f64 / 2.0,
                0.0,
                0.0,
                1.0,
            ],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                615.0,
                0.0,
                w as f64 / 2.0,
                0.0,
                0.0,
                615.0,
                h as f64 / 2.0,
                0.0,
                0.0,
                0.0,
                1.0,
                0.0,
            ],
            ..CameraInfo::default()
        };
        info_pub
            .publish(info)
            .map_err(|e| anyhow::anyhow!("camera_info: {e:?}"))?;
        depth_pub
            .publish(depth)
            .map_err(|e| anyhow::anyhow!("depth: {e:?}"))?;
        color_pub
            .publish(color)
            .map_err(|e| anyhow::anyhow!("colour: {e:?}"))?;
    }
    log::info!(target: "feeding", "published {frames} synthetic RGB-D frames at {rate} Hz");
    // Let reliable readers catch up before the participant leaves.
    std::thread::sleep(Duration::from_millis(500));
    Ok(())
}

fn kind_arg(args: &[String]) -> anyhow::Result<String> {
    match args
        .iter()
        .position(|a| a == "--kind")
        .and_then(|i| args.get(i + 1))
    {
        Some(k) if k == "image" || k == "wrench" => Ok(k.clone()),
        Some(k) => bail!("--kind must be image or wrench, not {k:?}"),
        None => Ok("image".into()),
    }
}

fn bench_qos(reliable: bool, count: u32) -> qos::QosProfile {
    if reliable {
        // Deep enough that no sample of a run is overwritten before the reader takes it.
        qos::reliable(count.max(1) as usize)
    } else {
        qos::sensor_data()
    }
}

/// Sleeps until `due` (in steps of at most `step`, so a late wake-up stays small).
fn sleep_until(due: Instant, step: Duration) {
    while Instant::now() < due {
        std::thread::sleep((due - Instant::now()).min(step));
    }
}

fn transport_pub(
    shell: &mut NodeShell,
    shutdown: &ShutdownFlag,
    kind: &str,
    rate: f64,
    count: u32,
    reliable: bool,
) -> anyhow::Result<()> {
    if !(rate > 0.0 && rate.is_finite()) {
        bail!("--rate must be positive");
    }
    let q = bench_qos(reliable, count);
    let period = Duration::from_secs_f64(1.0 / rate);
    let (w, h) = (640u32, 480u32);
    let pixels: Vec<u8> = (0..w * h * 3).map(|i| (i % 251) as u8).collect();
    let images: Option<Publisher<Image>> = (kind == "image")
        .then(|| shell.publisher("/bench/image", &q))
        .transpose()?;
    let wrenches: Option<Publisher<WrenchStamped>> = (kind == "wrench")
        .then(|| shell.publisher("/bench/wrench", &q))
        .transpose()?;
    std::thread::sleep(Duration::from_millis(2500));
    let start = Instant::now();
    let mut late_ms = Vec::with_capacity(count as usize);
    let mut failures = 0u32;
    for i in 0..count {
        if shutdown.requested() {
            break;
        }
        // The pixels are copied before the stamp, so the latency measured is the transport's.
        let data = images.as_ref().map(|_| pixels.clone());
        let due = start + period * i;
        sleep_until(due, Duration::from_millis(1));
        late_ms.push(Instant::now().saturating_duration_since(due).as_secs_f64() * 1e3);
        let header = Header {
            stamp: Time::now(),
            frame_id: format!("{i}"),
        };
        let sent = if let (Some(p), Some(data)) = (&images, data) {
            p.publish(Image {
                header,
                height: h,
                width: w,
                encoding: "rgb8".into(),
                is_bigendian: 0,
                step: w * 3,
                data,
            })
            .is_ok()
        } else if let Some(p) = &wrenches {
            p.publish(WrenchStamped {
                header,
                ..WrenchStamped::default()
            })
            .is_ok()
        } else {
            false
        };
        failures += u32::from(!sent);
    }
    let secs = start.elapsed().as_secs_f64();
    // Let the last samples go out before the writer is dropped.
    std::thread::sleep(Duration::from_millis(1000));
    late_ms.sort_by(f64::total_cmp);
    let p99 = late_ms
        .get(late_ms.len() * 99 / 100)
        .copied()
        .unwrap_or(0.0);
    println!(
        "{}",
        serde_json::json!({"sent": late_ms.len(), "failures": failures, "seconds": secs,
                           "achieved_hz": late_ms.len() as f64 / secs, "send_late_p99_ms": p99})
    );
    Ok(())
}

fn transport_sub(
    shell: &mut NodeShell,
    shutdown: &ShutdownFlag,
    kind: &str,
    count: u32,
    timeout: Duration,
    reliable: bool,
) -> anyhow::Result<()> {
    use rustdds::mio1::{Events, Interest, Poll, Token};
    let q = bench_qos(reliable, count);
    let mut poll = Poll::new()?;
    let mut images: Option<Subscription<Image>> = None;
    let mut wrenches: Option<Subscription<WrenchStamped>> = None;
    if kind == "image" {
        let mut s = shell.subscription("/bench/image", &q)?;
        poll.registry()
            .register(&mut s, Token(0), Interest::READABLE)?;
        images = Some(s);
    } else {
        let mut s = shell.subscription("/bench/wrench", &q)?;
        poll.registry()
            .register(&mut s, Token(0), Interest::READABLE)?;
        wrenches = Some(s);
    }
    println!("{}", serde_json::json!({"ready": true}));
    std::io::stdout().flush()?;
    let mut events = Events::with_capacity(8);
    let mut latency_ms: Vec<f64> = Vec::with_capacity(count as usize);
    let mut seen = std::collections::BTreeSet::new();
    let start = Instant::now();
    while !shutdown.requested() && (latency_ms.len() as u32) < count {
        if start.elapsed() > timeout {
            break;
        }
        feeding_node_shell::shutdown::poll_events(
            &mut poll,
            &mut events,
            Duration::from_millis(50),
        )?;
        loop {
            let got = if let Some(s) = &images {
                match s.take() {
                    Ok(Some((m, _))) => Some((m.header, m.data.len())),
                    Ok(None) => None,
                    Err(e) => bail!("take: {e:?}"),
                }
            } else if let Some(s) = &wrenches {
                match s.take() {
                    Ok(Some((m, _))) => Some((m.header, 0)),
                    Ok(None) => None,
                    Err(e) => bail!("take: {e:?}"),
                }
            } else {
                None
            };
            let Some((header, _len)) = got else { break };
            let now = Time::now().to_nanos();
            seen.insert(header.frame_id.clone());
            latency_ms.push((now - header.stamp.to_nanos()) as f64 / 1e6);
        }
    }
    println!(
        "{}",
        serde_json::json!({"received": latency_ms.len(), "distinct": seen.len(), "latency_ms": latency_ms})
    );
    Ok(())
}
