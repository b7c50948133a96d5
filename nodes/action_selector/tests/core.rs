//! The selector core on scripted inputs: the argmax (item, action) comes back with its pose
//! in the base frame (checked against forward kinematics of the URDF chain at the frame's
//! joint state), a requested item gets its own best action, and every refusal says why
//! (nothing scored yet, stale items, no joint state at the frame's stamp, unknown item).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use feeding_acquisition::{Policy, SelectorParams};
use feeding_action_selector::{CoreConfig, SelectorCore};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{FoodItem, FoodItemArray};
use feeding_msgs::geometry_msgs::{Point, Pose, Quaternion};
use feeding_msgs::sensor_msgs::JointState;
use feeding_robot_model::RobotModel;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/jaco_forque.urdf");
const Q: [f64; 6] = [0.0, 2.9, 1.3, 4.2, 1.4, 1.4];

fn cfg() -> CoreConfig {
    CoreConfig {
        selector: SelectorParams {
            max_age_s: 1.0,
            policy: Policy::Greedy,
            ..SelectorParams::default()
        },
        urdf: URDF.into(),
        base_frame: "j2n6s200_link_base".into(),
        camera_frame: "camera_color_optical_frame".into(),
        joint_history: 50,
        joint_tolerance_s: 0.1,
        oracle_table: None,
    }
}

fn t(sec: i32, ms: u32) -> Time {
    Time {
        sec,
        nanosec: ms * 1_000_000,
    }
}

fn item(id: &str, label: &str, rates: [f32; 6], x: f64) -> FoodItem {
    FoodItem {
        id: id.into(),
        label: label.into(),
        environment: FoodItem::ISOLATED,
        success_rates: rates.to_vec(),
        pose: Pose {
            position: Point { x, y: 0.02, z: 0.3 },
            orientation: Quaternion::default(),
        },
        ..FoodItem::default()
    }
}

fn joints(stamp: Time) -> JointState {
    let mut js = JointState::default();
    js.header.stamp = stamp;
    js.name = (1..=6).map(|k| format!("j2n6s200_joint_{k}")).collect();
    js.position = Q.to_vec();
    js
}

fn scored(stamp: Time) -> FoodItemArray {
    let mut a = FoodItemArray {
        items: vec![
            item("a", "carrot", [0.2, 0.3, 0.9, 0.1, 0.1, 0.1], 0.01),
            item("b", "banana", [0.5, 0.6, 0.4, 0.3, 0.95, 0.2], -0.03),
        ],
        ..FoodItemArray::default()
    };
    a.header.stamp = stamp;
    a.header.frame_id = "camera_color_optical_frame".into();
    a
}

#[test]
fn the_best_item_and_action_come_back_in_the_base_frame() {
    let mut core = SelectorCore::new(&cfg()).unwrap();
    assert!(core
        .request("", t(10, 0))
        .message
        .contains("no scored items"));
    core.on_joint_state(&joints(t(9, 900))).unwrap();
    core.on_joint_state(&joints(t(10, 100))).unwrap();
    core.on_scored(scored(t(10, 0)));
    let r = core.request("", t(10, 200));
    assert!(r.success, "{}", r.message);
    assert_eq!((r.target.item_id.as_str(), r.target.action), ("b", 4));
    assert!((r.target.expected_success - 0.95).abs() < 1e-6);
    assert_eq!(r.target.header.frame_id, "j2n6s200_link_base");
    assert_eq!(r.target.header.stamp, t(10, 0));
    assert_eq!(
        r.target.skewer_force_n, 0.0,
        "the arm's own phase threshold, not the label's"
    );
    // The pose: camera pose at Q (forward kinematics) applied to the camera-frame position.
    let model = RobotModel::from_file(Path::new(URDF)).unwrap();
    let chain = model
        .chain("j2n6s200_link_base", "camera_color_optical_frame")
        .unwrap();
    let cam = chain.forward_kinematics(&Q).unwrap();
    let want = cam * nalgebra::Point3::new(-0.03, 0.02, 0.3);
    let p = &r.target.food_pose.position;
    assert!(
        (p.x - want.x).abs() < 1e-9 && (p.y - want.y).abs() < 1e-9 && (p.z - want.z).abs() < 1e-9
    );
    // A requested item gets its own best action.
    let r = core.request("a", t(10, 200));
    assert!(r.success, "{}", r.message);
    assert_eq!((r.target.item_id.as_str(), r.target.action), ("a", 2));
    assert!(r.message.contains("carrot"), "{}", r.message);
    let r = core.request("zzz", t(10, 200));
    assert!(!r.success && r.message.contains("zzz"), "{}", r.message);
}

#[test]
fn stale_items_and_missing_joint_states_are_refused_with_a_reason() {
    let mut core = SelectorCore::new(&cfg()).unwrap();
    core.on_scored(scored(t(10, 0)));
    let r = core.request("", t(10, 100));
    assert!(
        !r.success && r.message.contains("joint state"),
        "{}",
        r.message
    );
    core.on_joint_state(&joints(t(10, 0))).unwrap();
    let r = core.request("", t(12, 0));
    assert!(
        !r.success,
        "two-second-old rates must not be chosen: {}",
        r.message
    );
    // A joint state without the arm's joints is refused.
    let mut js = joints(t(10, 50));
    js.name = vec!["other".into()];
    js.position = vec![0.0];
    assert!(core.on_joint_state(&js).is_err());
}

#[test]
fn bad_settings_are_start_errors() {
    let mut c = cfg();
    c.urdf = "/nonexistent.urdf".into();
    assert!(SelectorCore::new(&c)
        .unwrap_err()
        .to_string()
        .contains("/nonexistent.urdf"));
    let mut c = cfg();
    c.camera_frame = "no_such_frame".into();
    assert!(SelectorCore::new(&c)
        .unwrap_err()
        .to_string()
        .contains("no_such_frame"));
}
