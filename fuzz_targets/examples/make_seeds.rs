//! Writes the seed corpus of each fuzz target under `fuzz/corpus/<target>/`: sample
//! messages encoded as CDR, the repo's `.msg`/`.srv`/`.action` files, `config/*.yaml`,
//! command lines, small bags written with the project's bag writer (uncompressed, zstd,
//! lz4; closed and cut short), and hand-written trials CSV lines.
//!
//! `cargo run --release -p feeding-fuzz-targets --example make_seeds` (from the repo root).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fs;
use std::path::{Path, PathBuf};

use feeding_fuzz_targets::bag_writer::{BagWriter, Compression};
use feeding_fuzz_targets::CDR_TYPES;
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::cdr::encode;
use feeding_msgs::feeding::*;
use feeding_msgs::geometry_msgs::{Point, Pose, Vector3, Wrench, WrenchStamped};
use feeding_msgs::rosgraph_msgs::Clock;
use feeding_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image, JointState};
use feeding_msgs::std_msgs::Header;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn put(target: &str, name: &str, bytes: &[u8]) {
    let dir = root().join("fuzz/corpus").join(target);
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join(name), bytes).unwrap();
}

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 5,
        },
        frame_id: "camera_color_optical_frame".into(),
    }
}

fn image(encoding: &str, w: u32, h: u32, bpp: u32) -> Image {
    Image {
        header: header(),
        height: h,
        width: w,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: w * bpp,
        data: (0..w * h * bpp).map(|i| i as u8).collect(),
    }
}

fn camera_info() -> CameraInfo {
    CameraInfo {
        header: header(),
        height: 4,
        width: 4,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.0, 0.0, 0.0],
        k: [600.0, 0.0, 2.0, 0.0, 600.0, 2.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            600.0, 0.0, 2.0, 0.0, 0.0, 600.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..Default::default()
    }
}

fn target() -> AcquisitionTarget {
    AcquisitionTarget {
        header: header(),
        item_id: "item-3".into(),
        action: AcquisitionTarget::TV90,
        expected_success: 0.8,
        food_pose: Pose::default(),
        skewer_force_n: 12.5,
    }
}

fn trial(food: &str, env: u8, action: u8, success: bool) -> AcquisitionTrial {
    AcquisitionTrial {
        stamp: header().stamp,
        food: food.into(),
        environment: env,
        action,
        success,
        peak_force_n: 9.5,
        item_id: "item-3".into(),
        decided_by: AcquisitionTrial::DECIDED_BY_FORCE_CHECK,
    }
}

/// (type name, CDR bytes) for every type of `CDR_TYPES`.
fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let item = FoodItem {
        id: "item-3".into(),
        label: "carrot".into(),
        detection_score: 0.9,
        environment: FoodItem::WALL,
        success_rates: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        skewer_axis_px: vec![
            Point::default(),
            Point {
                x: 3.0,
                y: 4.0,
                z: 0.0,
            },
        ],
        ..Default::default()
    };
    vec![
        (
            "feeding_msgs/msg/RgbdFrame",
            encode(&RgbdFrame {
                header: header(),
                color: image("rgb8", 4, 4, 3),
                depth: image("16UC1", 4, 4, 2),
                camera_info: camera_info(),
            })
            .unwrap(),
        ),
        (
            "feeding_msgs/msg/FoodItemArray",
            encode(&FoodItemArray {
                header: header(),
                items: vec![item.clone(), FoodItem::default()],
                plate: Plate {
                    found: true,
                    center_u: 320.0,
                    center_v: 240.0,
                    radius_px: 200.0,
                    table_plane: [0.0, 0.0, 0.5],
                },
            })
            .unwrap(),
        ),
        (
            "sensor_msgs/msg/Image",
            encode(&image("rgb8", 4, 2, 3)).unwrap(),
        ),
        (
            "sensor_msgs/msg/CompressedImage",
            encode(&CompressedImage {
                header: header(),
                format: "jpeg".into(),
                data: vec![0xff, 0xd8, 0xff, 0xe0, 0, 0x10],
            })
            .unwrap(),
        ),
        (
            "sensor_msgs/msg/CameraInfo",
            encode(&camera_info()).unwrap(),
        ),
        (
            "sensor_msgs/msg/JointState",
            encode(&JointState {
                header: header(),
                name: vec!["j2n6s200_joint_1".into(), "j2n6s200_joint_2".into()],
                position: vec![0.5, -1.0],
                velocity: vec![0.0, 0.1],
                effort: vec![],
            })
            .unwrap(),
        ),
        (
            "geometry_msgs/msg/WrenchStamped",
            encode(&WrenchStamped {
                header: header(),
                wrench: Wrench {
                    force: Vector3 {
                        x: 0.1,
                        y: 0.2,
                        z: -9.0,
                    },
                    torque: Vector3::default(),
                },
            })
            .unwrap(),
        ),
        (
            "feeding_msgs/msg/AcquisitionTrial",
            encode(&trial("carrot", 2, 3, true)).unwrap(),
        ),
        (
            "rosgraph_msgs/msg/Clock",
            encode(&Clock {
                clock: header().stamp,
            })
            .unwrap(),
        ),
        (
            "feeding_msgs/srv/SelectTarget_Request",
            encode(&SelectTargetRequest {
                item_id: "item-3".into(),
            })
            .unwrap(),
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            encode(&target()).unwrap(),
        ),
        (
            "feeding_msgs/action/AcquireFood_Goal",
            encode(&AcquireFoodGoal {
                item_id: String::new(),
            })
            .unwrap(),
        ),
    ]
}

fn cdr_seeds() {
    for (name, bytes) in samples() {
        let index = CDR_TYPES.iter().position(|t| *t == name).unwrap();
        let mut seed = vec![index as u8];
        seed.extend_from_slice(&bytes);
        put("cdr_messages", &name.replace('/', "_"), &seed);
    }
}

fn text_file_seeds(target: &str, dir: &str, exts: &[&str]) {
    let mut entries: Vec<_> = fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        if exts.contains(&ext) {
            let name = p.file_name().unwrap().to_str().unwrap();
            put(target, name, &fs::read(&p).unwrap());
        }
    }
}

fn args_seeds() {
    let lines: &[&[&str]] = &[
        &["--ros-args", "-p", "queue_size:=7", "-r", "__node:=camera"],
        &[
            "--mode",
            "x",
            "--ros-args",
            "-r",
            "__ns:=/feeding",
            "-r",
            "camera:/camera/color/image_raw:=/local/image",
            "--params-file",
            "config/camera.yaml",
            "-p",
            "values:=[0.5, -0.5]",
            "--log-level",
            "camera:=debug",
            "--",
            "tail",
        ],
        &[
            "--ros-args",
            "-p",
            "names:=[a, b]",
            "-p",
            "flags:=[true, false]",
            "-p",
            "limits.force_n:=20.0",
            "-p",
            "use_sim_time:=true",
            "-e",
            "/enclave",
            "--disable-rosout-logs",
        ],
        &[
            "--ros-args",
            "-p",
            "input_qos:=default",
            "-p",
            "counts:=[1, 2, 3]",
        ],
    ];
    for (i, l) in lines.iter().enumerate() {
        put("ros_args", &format!("argv{i}"), l.join("\0").as_bytes());
    }
}

/// `cut`: keep this percentage of the file (a recorder killed mid-write).
fn bag(name: &str, compression: Compression, cut: Option<usize>) {
    let dir = std::env::temp_dir().join(format!("feeding-make-seeds-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let _ = fs::remove_file(&path);
    let mut w = BagWriter::create(&path, compression, 4096).unwrap();
    let qos = "- history: 1\n  depth: 10\n  reliability: 1\n";
    let mut channels = Vec::new();
    // Types with short definitions: the schema text dominates a bag's size, and the
    // committed corpus is kept small (the CDR target covers every type).
    let small = ["rosgraph_msgs/msg/Clock", "sensor_msgs/msg/CompressedImage"];
    for (type_name, bytes) in samples().into_iter().filter(|(t, _)| small.contains(t)) {
        let topic = format!("/{}", type_name.rsplit('/').next().unwrap().to_lowercase());
        let (id, _) = w.add_topic(&topic, type_name, qos).unwrap();
        channels.push((id, bytes));
    }
    let (trials, _) = w
        .add_topic("/trials", "feeding_msgs/msg/AcquisitionTrial", qos)
        .unwrap();
    let mut t = 1_700_000_000_000_000_000u64;
    for (id, bytes) in &channels {
        w.write(*id, t, t, bytes).unwrap();
        t += 1_000_000;
    }
    for (i, (food, env, action, ok)) in [
        ("carrot", 1, 0, true),
        ("banana", 3, 5, false),
        ("grape", 2, 2, true),
    ]
    .into_iter()
    .enumerate()
    {
        let m = encode(&trial(food, env, action, ok)).unwrap();
        w.write(trials, t + i as u64, t, &m).unwrap();
    }
    w.finish().unwrap();
    let mut bytes = fs::read(&path).unwrap();
    if let Some(percent) = cut {
        bytes.truncate(bytes.len() * percent / 100);
    }
    fs::remove_file(&path).unwrap();
    put("mcap_bag", name, &bytes);
}

fn csv_seeds() {
    put(
        "trials_csv",
        "trials.csv",
        b"# action_env+food-angle-N-trial-N, loss\n\
vertical_skewer_isolated+carrot-angle-0-trial-0, 0\n\
vertical_skewer_isolated+carrot-angle-90-trial-1, 1\n\
tilted_vertical_skewer_wall+banana-angle-0-trial-0, 0\n\
tilted_angled_lettuce+red_grape-angle-90-trial-2, 1\n\
tilted_angled_isolated+pineapple-angle-0-trial-0, 0\n\
vertical_skewer_wall+strawberry-angle-90-trial-3,0\r\n\
tilted_vertical_skewer_lettuce+cantaloupe-angle-0-trial-4, 1\n\
vertical_skewer_isolated+carrot-angle-0-trial-0, 0\n\
\n\
tilted_angled_wall+celery-angle-90-trial-1, 0\n",
    );
    let mut many = String::new();
    let actions = ["vertical_skewer", "tilted_vertical_skewer", "tilted_angled"];
    let envs = ["isolated", "wall", "lettuce"];
    let foods = ["carrot", "banana", "apple", "egg", "tomato", "pepper"];
    for (i, ((a, e), f)) in actions
        .iter()
        .cycle()
        .zip(envs.iter().cycle().skip(1))
        .zip(foods.iter().cycle())
        .take(60)
        .enumerate()
    {
        many += &format!(
            "{a}_{e}+{f}-angle-{}-trial-{i}, {}\n",
            if i % 2 == 0 { 0 } else { 90 },
            (i * 7 % 3 == 0) as u8
        );
    }
    put("trials_csv", "many.csv", many.as_bytes());
    put(
        "trials_csv",
        "bad.csv",
        b"garbage\nvertical_skewer_isolated+unknownfood-angle-0-trial-0, 0\n\xff\xfe, 1\n",
    );
}

fn main() {
    cdr_seeds();
    text_file_seeds("msg_definitions", "msgs/msg", &["msg"]);
    text_file_seeds("msg_definitions", "msgs/srv", &["srv"]);
    text_file_seeds("msg_definitions", "msgs/action", &["action"]);
    text_file_seeds("params_file", "config", &["yaml"]);
    args_seeds();
    bag("none.mcap", Compression::None, None);
    bag("zstd.mcap", Compression::Zstd, None);
    bag("lz4.mcap", Compression::Lz4, None);
    bag("cut.mcap", Compression::None, Some(70));
    bag("cut_zstd.mcap", Compression::Zstd, Some(40));
    csv_seeds();
    for t in feeding_fuzz_targets::TARGETS {
        let n = fs::read_dir(root().join("fuzz/corpus").join(t.0))
            .map(|d| d.count())
            .unwrap_or(0);
        println!("{}: {n} seeds", t.0);
    }
}
