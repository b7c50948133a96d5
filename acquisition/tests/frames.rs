//! Camera optical frame -> robot base frame through the URDF chain: against the chain built by
//! hand from the URDF's numbers, round trips, the camera looking down at the plate from the
//! home pose, named joint states, and the joint-state history looked up at image stamps.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_acquisition::frames::{
    isometry_to_pose, pose_to_isometry, CameraToBase, FrameError, JointStateHistory,
    DEFAULT_BASE_FRAME, DEFAULT_CAMERA_FRAME,
};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::geometry_msgs::{Point, Pose, Quaternion};
use feeding_robot_model::{IkOptions, ModelError, RobotModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../urdf/jaco_forque.urdf");
const JOINTS: [&str; 6] = [
    "j2n6s200_joint_1",
    "j2n6s200_joint_2",
    "j2n6s200_joint_3",
    "j2n6s200_joint_4",
    "j2n6s200_joint_5",
    "j2n6s200_joint_6",
];
const CONFIGS: [[f64; 6]; 3] = [
    [0.0, 3.0, 1.5, -2.0, 1.4, 0.0],
    [1.0, 0.9, 0.4, -2.0, 2.5, -1.2],
    [-2.3, 4.1, 5.5, 3.0, -0.7, 2.2],
];

fn model() -> RobotModel {
    RobotModel::from_file(URDF).unwrap()
}

fn urdf_origin(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[test]
fn default_frames_are_the_urdf_links() {
    let m = model();
    let cam = CameraToBase::with_default_frames(&m).unwrap();
    assert_eq!(cam.base_frame(), DEFAULT_BASE_FRAME);
    assert_eq!(cam.camera_frame(), DEFAULT_CAMERA_FRAME);
    assert_eq!(cam.chain().joint_names(), JOINTS);
    assert!(matches!(
        CameraToBase::new(&m, DEFAULT_BASE_FRAME, "camera_depth_optical_frame"),
        Err(FrameError::Model(ModelError::MissingLink(_)))
    ));
}

#[test]
fn camera_pose_is_the_hand_chain_then_the_calibration() {
    let m = model();
    let cam = CameraToBase::with_default_frames(&m).unwrap();
    let hand = m
        .chain(DEFAULT_BASE_FRAME, "j2n6s200_end_effector")
        .unwrap();
    // The two fixed joints, from the URDF's numbers (camera_joint, camera_color_optical_joint).
    let calibration = urdf_origin([0.0194, -0.01606, 0.029014], [0.17234, -1.56127, 2.96967])
        * urdf_origin([0.0, 0.0, 0.0], [-FRAC_PI_2, 0.0, -FRAC_PI_2]);
    for q in &CONFIGS {
        let expected = hand.forward_kinematics(q).unwrap() * calibration;
        let got = cam.camera_pose(q).unwrap();
        assert!((got.translation.vector - expected.translation.vector).norm() < 1e-12);
        assert!(got.rotation.angle_to(&expected.rotation) < 1e-12);
    }
}

#[test]
fn item_poses_round_trip_between_frames() {
    let cam = CameraToBase::with_default_frames(&model()).unwrap();
    let food = Isometry3::from_parts(
        Translation3::new(0.47, -0.03, 0.02),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7),
    );
    for q in &CONFIGS {
        let in_camera = cam.camera_pose(q).unwrap().inverse() * food;
        let back = cam.to_base(&isometry_to_pose(&in_camera), q).unwrap();
        assert!((back.translation.vector - food.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&food.rotation) < 1e-9);
    }
}

#[test]
fn from_above_the_plate_the_camera_looks_down_at_it() {
    let m = model();
    let cam = CameraToBase::with_default_frames(&m).unwrap();
    let fork = m.chain(DEFAULT_BASE_FRAME, "forkTip").unwrap();
    // Fork tip 0.26 m above the plate centre (0.45, 0, 0.01), tines down (the bridge's home).
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    let target = Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.27), down);
    let q = fork
        .inverse_kinematics(&target, &CONFIGS[0], &IkOptions::default())
        .unwrap()
        .q;
    let camera = cam.camera_pose(&q).unwrap();
    let optical_z = camera.rotation * Vector3::z();
    let off_vertical = optical_z.angle(&-Vector3::z()).to_degrees();
    assert!(
        off_vertical < 2.0,
        "optical axis {off_vertical} deg off vertical"
    );
    // An item seen at 0.42 m depth straight ahead lies near the plate surface.
    let seen = Pose {
        position: Point {
            x: 0.0,
            y: 0.0,
            z: camera.translation.vector.z - 0.01,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    let p = cam.to_base(&seen, &q).unwrap().translation.vector;
    assert!(p.z.abs() < 0.02, "{p:?}");
    assert!((p.x - 0.45).abs() < 0.1 && p.y.abs() < 0.1, "{p:?}");
    eprintln!(
        "home-like pose: camera at {:?}, optical axis {off_vertical:.2} deg off vertical; the \
         image centre falls on the table at ({:.3}, {:.3}) m",
        camera.translation.vector.as_slice(),
        p.x,
        p.y
    );
}

#[test]
fn named_joint_states_are_reordered() {
    let cam = CameraToBase::with_default_frames(&model()).unwrap();
    let q = CONFIGS[1];
    let names = [
        "j2n6s200_finger_1",
        "j2n6s200_joint_6",
        "j2n6s200_joint_5",
        "j2n6s200_joint_4",
        "j2n6s200_joint_3",
        "j2n6s200_joint_2",
        "j2n6s200_joint_1",
    ];
    let values = [0.3, q[5], q[4], q[3], q[2], q[1], q[0]];
    let pose = isometry_to_pose(&Isometry3::translation(0.0, 0.0, 0.3));
    let a = cam.to_base_named(&pose, &names, &values).unwrap();
    let b = cam.to_base(&pose, &q).unwrap();
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    assert!(matches!(
        cam.to_base_named(&pose, &names[..6], &values[..6]),
        Err(FrameError::Model(ModelError::MissingJoint(ref j))) if j == "j2n6s200_joint_1"
    ));
}

#[test]
fn bad_poses_are_errors() {
    let mut p = isometry_to_pose(&Isometry3::identity());
    p.orientation = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 0.0,
    };
    assert!(matches!(
        pose_to_isometry(&p),
        Err(FrameError::BadQuaternion(_))
    ));
    p.orientation.w = 2.0; // not normalised: accepted, normalised
    assert_eq!(
        pose_to_isometry(&p).unwrap().rotation,
        UnitQuaternion::identity()
    );
    p.position.x = f64::NAN;
    assert_eq!(pose_to_isometry(&p), Err(FrameError::NotFinite));
    let cam = CameraToBase::with_default_frames(&model()).unwrap();
    assert!(matches!(
        cam.to_base(&isometry_to_pose(&Isometry3::identity()), &[0.0; 5]),
        Err(FrameError::Model(ModelError::WrongLength { .. }))
    ));
}

fn t(ms: i64) -> Time {
    Time::from_nanos(ms * 1_000_000)
}

#[test]
fn joint_state_history_interpolates_at_a_stamp() {
    let mut h = JointStateHistory::new(4, 0.05);
    assert!(h.is_empty());
    assert!(matches!(h.at(t(0)), Err(FrameError::NoJointState { .. })));
    h.push(t(1000), vec![0.0, 1.0]).unwrap();
    h.push(t(1100), vec![1.0, 3.0]).unwrap();
    // Exactly on a sample, between two, just past the ends within the tolerance.
    assert_eq!(h.at(t(1000)).unwrap(), vec![0.0, 1.0]);
    let mid = h.at(t(1025)).unwrap();
    assert!((mid[0] - 0.25).abs() < 1e-12 && (mid[1] - 1.5).abs() < 1e-12);
    assert_eq!(h.at(t(1140)).unwrap(), vec![1.0, 3.0]);
    assert_eq!(h.at(t(960)).unwrap(), vec![0.0, 1.0]);
    // Beyond the tolerance: no joint state.
    assert!(matches!(
        h.at(t(1200)),
        Err(FrameError::NoJointState { stamp_ns, .. }) if stamp_ns == 1_200_000_000
    ));
    assert!(h.at(t(900)).is_err());
    // Out-of-order samples are inserted in order; same stamp replaces.
    h.push(t(1050), vec![5.0, 5.0]).unwrap();
    assert_eq!(h.at(t(1050)).unwrap(), vec![5.0, 5.0]);
    h.push(t(1050), vec![0.5, 2.0]).unwrap();
    assert_eq!(h.len(), 3);
    assert_eq!(h.at(t(1050)).unwrap(), vec![0.5, 2.0]);
    // Capacity: the oldest go.
    h.push(t(1200), vec![2.0, 2.0]).unwrap();
    h.push(t(1300), vec![3.0, 3.0]).unwrap();
    assert_eq!(h.len(), 4);
    assert!(h.at(t(990)).is_err());
    assert_eq!(h.latest().unwrap().0, t(1300));
    assert_eq!(
        h.push(t(1400), vec![f64::NAN, 0.0]),
        Err(FrameError::NotFinite)
    );
}
