//! The selector core on scripted inputs: the argmax (item, action) comes back with its pose
//! in the base frame (checked against forward kinematics of the URDF chain at the frame's
//! joint state), a requested item gets its own best action, and every refusal says why
//! (nothing scored yet, stale items, no joint state at the frame's stamp, unknown item).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use feeding_acquisition::selector::LinUcbParams;
use feeding_acquisition::{Policy, SelectorParams};
use feeding_action_selector::state_file::StateFileError;
use feeding_action_selector::{CoreConfig, SelectorCore, StartError};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{AcquisitionTrial, FoodItem, FoodItemArray, SelectTargetResponse};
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
        state_file: None,
        state_reset: false,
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
    assert_eq!(r.status, SelectTargetResponse::NO_JOINT_STATE);
    core.on_joint_state(&joints(t(10, 0))).unwrap();
    let r = core.request("", t(12, 0));
    assert!(
        !r.success,
        "two-second-old rates must not be chosen: {}",
        r.message
    );
    assert_eq!(r.status, SelectTargetResponse::PERCEPTION_STALE);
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

fn linucb_cfg(lambda: f64, state: &Path) -> CoreConfig {
    let mut c = cfg();
    c.selector.policy = Policy::LinUcb(LinUcbParams {
        lambda,
        ..LinUcbParams::default()
    });
    c.state_file = Some(state.to_owned());
    c
}

/// Asks for a target on a fresh frame and reports its outcome (every try fails: the bandit
/// moves away from each action in turn). Returns (item, action).
fn try_once(core: &mut SelectorCore, k: i32) -> (String, u8) {
    core.on_joint_state(&joints(t(10 + k, 0))).unwrap();
    core.on_scored(scored(t(10 + k, 0)));
    let r = core.request("", t(10 + k, 100));
    assert!(r.success, "{}", r.message);
    let label = scored(t(0, 0))
        .items
        .iter()
        .find(|i| i.id == r.target.item_id)
        .map(|i| i.label.clone())
        .unwrap();
    core.on_trial(&AcquisitionTrial {
        food: label,
        environment: FoodItem::ISOLATED,
        action: r.target.action,
        success: false,
        ..AcquisitionTrial::default()
    })
    .unwrap();
    (r.target.item_id.clone(), r.target.action)
}

#[test]
fn what_linucb_learnt_survives_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("linucb_user1.json");
    let mut first = SelectorCore::new(&linucb_cfg(1.0, &state)).unwrap();
    assert!(first.start_note().unwrap().contains("starting fresh"));
    let before: Vec<_> = (0..4).map(|k| try_once(&mut first, k)).collect();
    assert_ne!(
        before[0], before[3],
        "the failures moved the bandit: {before:?}"
    );
    assert!(state.exists(), "written after every trial");
    // The selector stops; a new one reads the file and chooses what the first would have.
    let mut restarted = SelectorCore::new(&linucb_cfg(1.0, &state)).unwrap();
    assert_eq!(restarted.trials(), 4);
    assert!(restarted.start_note().unwrap().contains("after 4 trial"));
    let mut fresh = SelectorCore::new(&linucb_cfg(1.0, &dir.path().join("other.json"))).unwrap();
    for k in 4..8 {
        let next = try_once(&mut first, k);
        assert_eq!(try_once(&mut restarted, k), next, "try {k}");
        if k == 4 {
            assert_ne!(
                try_once(&mut fresh, k),
                next,
                "a fresh bandit chooses otherwise"
            );
        }
    }
}

#[test]
fn a_corrupt_or_mismatched_state_file_is_refused_unless_told_to_start_fresh() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("linucb.json");
    let refused = |c: &CoreConfig| match SelectorCore::new(c) {
        Err(StartError::State(StateFileError::Refused { path, why })) => {
            assert_eq!(path, state);
            why
        }
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("a bad state file was accepted"),
    };
    // Corrupt: cut in half.
    let mut core = SelectorCore::new(&linucb_cfg(1.0, &state)).unwrap();
    try_once(&mut core, 0);
    let text = std::fs::read_to_string(&state).unwrap();
    std::fs::write(&state, &text[..text.len() / 2]).unwrap();
    let why = refused(&linucb_cfg(1.0, &state));
    assert!(why.contains("not a state file"), "{why}");
    let msg = SelectorCore::new(&linucb_cfg(1.0, &state))
        .err()
        .unwrap()
        .to_string();
    assert!(
        msg.contains("linucb.json") && msg.contains("state_reset"),
        "the error names the file and the way out: {msg}"
    );
    // Told to: starts fresh, and the next trial overwrites the file.
    let mut reset = linucb_cfg(1.0, &state);
    reset.state_reset = true;
    let mut core = SelectorCore::new(&reset).unwrap();
    assert!(core.start_note().unwrap().contains("starting fresh"));
    assert_eq!(core.trials(), 0);
    try_once(&mut core, 0);
    assert!(SelectorCore::new(&linucb_cfg(1.0, &state)).is_ok());
    // Another regularisation: the arms do not fit.
    let why = refused(&linucb_cfg(1000.0, &state));
    assert!(why.contains("linucb_lambda"), "{why}");
    // Another policy: greedy has no bandit.
    let mut greedy = cfg();
    greedy.state_file = Some(state.clone());
    let why = refused(&greedy);
    assert!(why.contains("linucb"), "{why}");
    // Numbers that cannot be a bandit's: one value too many in an arm's b.
    let bad = std::fs::read_to_string(&state)
        .unwrap()
        .replacen("\"b\": [", "\"b\": [0.5, ", 1);
    std::fs::write(&state, bad).unwrap();
    let why = refused(&linucb_cfg(1.0, &state));
    assert!(why.contains("b 8"), "{why}");
}

#[test]
fn epsilon_greedy_continues_its_exploration_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("eps.json");
    let mut c = cfg();
    c.selector.policy = Policy::EpsilonGreedy { epsilon: 0.5 };
    c.state_file = Some(state.clone());
    let mut first = SelectorCore::new(&c).unwrap();
    let before: Vec<_> = (0..6).map(|k| try_once(&mut first, k)).collect();
    let mut restarted = SelectorCore::new(&c).unwrap();
    let mut seeded_again = SelectorCore::new(&CoreConfig {
        state_file: None,
        ..c.clone()
    })
    .unwrap();
    let after: Vec<_> = (6..18).map(|k| try_once(&mut first, k)).collect();
    let resumed: Vec<_> = (6..18).map(|k| try_once(&mut restarted, k)).collect();
    let replayed: Vec<_> = (6..18).map(|k| try_once(&mut seeded_again, k)).collect();
    assert_eq!(
        resumed, after,
        "the same draws as the selector before the restart"
    );
    assert_ne!(
        replayed, after,
        "without the file the seed replays the first draws ({before:?})"
    );
}

#[test]
fn every_refusal_has_a_status_and_only_an_empty_plate_is_no_item() {
    let mut core = SelectorCore::new(&cfg()).unwrap();
    let r = core.request("", t(10, 0));
    assert_eq!(
        (r.success, r.status),
        (false, SelectTargetResponse::PERCEPTION_STALE)
    );
    core.on_joint_state(&joints(t(10, 0))).unwrap();
    core.on_scored(scored(t(10, 0)));
    let r = core.request("", t(10, 100));
    assert_eq!(
        (r.success, r.status),
        (true, SelectTargetResponse::OK),
        "{}",
        r.message
    );
    let r = core.request("zzz", t(10, 100));
    assert_eq!(
        r.status,
        SelectTargetResponse::ITEM_NOT_FOUND,
        "{}",
        r.message
    );
    // Every item is a food the person leaves: nothing to acquire, whatever the message says.
    let mut c = cfg();
    c.selector.leave_labels = vec!["carrot".into(), "banana".into()];
    let mut core = SelectorCore::new(&c).unwrap();
    core.on_joint_state(&joints(t(10, 0))).unwrap();
    core.on_scored(scored(t(10, 0)));
    let r = core.request("", t(10, 100));
    assert_eq!(
        (r.success, r.status),
        (false, SelectTargetResponse::NO_ITEM),
        "{}",
        r.message
    );
    let r = core.request("a", t(10, 100));
    assert_eq!(
        r.status,
        SelectTargetResponse::ITEM_UNUSABLE,
        "{}",
        r.message
    );
    // An empty plate: nothing to acquire.
    let mut empty = scored(t(11, 0));
    empty.items.clear();
    core.on_scored(empty);
    let r = core.request("", t(11, 100));
    assert_eq!(
        (r.success, r.status),
        (false, SelectTargetResponse::NO_ITEM),
        "{}",
        r.message
    );
    // Items too old: perception, not an empty plate.
    let mut core = SelectorCore::new(&cfg()).unwrap();
    core.on_joint_state(&joints(t(10, 0))).unwrap();
    core.on_scored(scored(t(10, 0)));
    let r = core.request("", t(13, 0));
    assert_eq!(
        r.status,
        SelectTargetResponse::PERCEPTION_STALE,
        "{}",
        r.message
    );
}
