//! Checks `urdf/jaco_forque.urdf` against Kinova's published DH parameters for the JACO 2
//! 6-DoF curved-wrist arm (j2n6s): the end effector's pose from the URDF chain must match the
//! pose computed from the DH table, at several joint configurations.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_robot_model::RobotModel;
use nalgebra::{Isometry3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../urdf/jaco_forque.urdf");

// Kinova JACO 2, 6 DoF, 60 deg ("curved") wrist, lengths in metres.
const D1: f64 = 0.2755;
const D2: f64 = 0.41;
const D3: f64 = 0.2073;
const D4: f64 = 0.0741;
const D5: f64 = 0.0741;
const D6: f64 = 0.160;
const E2: f64 = 0.0098;

/// The classic (distal) DH transform of one row: Rz(theta) Tz(d) Tx(a) Rx(alpha).
fn dh_row(alpha: f64, a: f64, d: f64, theta: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Kinova's DH table for j2n6s, with its mapping from the physical joint angles q (the ones
/// the driver reports in /joint_states, and the URDF's) to the DH thetas:
///
/// | i | alpha  | a  | d     | theta      |
/// |---|--------|----|-------|------------|
/// | 1 | pi/2   | 0  | D1    | -q1        |
/// | 2 | pi     | D2 | 0     | q2 - pi/2  |
/// | 3 | pi/2   | 0  | -e2   | q3 + pi/2  |
/// | 4 | 2aa    | 0  | -d4b  | q4         |
/// | 5 | 2aa    | 0  | -d5b  | q5 - pi    |
/// | 6 | pi     | 0  | -d6b  | q6         |
///
/// with aa = 30 deg, d4b = D3 + sin(aa)/sin(2aa)*D4, d5b = sin(aa)/sin(2aa)*(D4+D5),
/// d6b = sin(aa)/sin(2aa)*D5 + D6.
fn dh_end_effector(q: &[f64; 6]) -> Matrix4<f64> {
    let aa = PI / 6.0;
    let k = aa.sin() / (2.0 * aa).sin();
    let d4b = D3 + k * D4;
    let d5b = k * (D4 + D5);
    let d6b = k * D5 + D6;
    let rows = [
        (PI / 2.0, 0.0, D1, -q[0]),
        (PI, D2, 0.0, q[1] - PI / 2.0),
        (PI / 2.0, 0.0, -E2, q[2] + PI / 2.0),
        (2.0 * aa, 0.0, -d4b, q[3]),
        (2.0 * aa, 0.0, -d5b, q[4] - PI),
        (PI, 0.0, -d6b, q[5]),
    ];
    rows.iter().fold(Matrix4::identity(), |t, &(al, a, d, th)| {
        t * dh_row(al, a, d, th)
    })
}

fn to_isometry(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]).into(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The constant transform between the two chains, found once by fitting (over every sign of
/// the joint-angle mapping and every multiple of 90 deg as offset, positions of the end
/// effector at random configurations, then orientations):
///
/// - base: the DH base frame IS the URDF's `j2n6s200_link_base` frame (identity; the fit left
///   a residual translation below 0.03 mm);
/// - tip: the DH frame 6 IS the URDF's `j2n6s200_end_effector` frame (identity rotation, no
///   offset), with the mapping in [`dh_end_effector`] (Kinova's published one, theta6 = q6).
///
/// The other solutions of the fit are the same arm seen differently (e.g. theta1 = +q1 + pi
/// with a base turned by pi about x and lifted by 2 * D1), not a better match.
fn base_transform() -> Isometry3<f64> {
    Isometry3::identity()
}

/// Joint configurations (rad): the "candle" (arm straight up), Kinova's home pose, joints at
/// their limits, and general ones.
const CONFIGS: [[f64; 6]; 8] = [
    [0.0, PI, PI, 0.0, 0.0, 0.0],
    [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458379, 1.3233374],
    [1.0, 0.9, 0.4, -2.0, 2.5, -1.2],
    [-2.3, 4.1, 5.5, 3.0, -0.7, 2.2],
    [0.3, 1.6, 2.7, 1.1, 4.0, -3.0],
    [3.0, 0.8203047484373349, 5.951572749300664, -4.5, 0.2, 6.2],
    [-0.7, 5.462880558742251, 0.3316125578789226, 0.9, -2.2, 0.4],
    [0.0; 6],
];

#[test]
fn end_effector_matches_kinova_dh() {
    let model = RobotModel::from_file(URDF).unwrap();
    let chain = model
        .chain("j2n6s200_link_base", "j2n6s200_end_effector")
        .unwrap();
    assert_eq!(chain.dof(), 6);
    let mut worst_pos: f64 = 0.0;
    let mut worst_rot: f64 = 0.0;
    for q in &CONFIGS {
        let urdf = chain.forward_kinematics(q).unwrap();
        let dh = base_transform() * to_isometry(&dh_end_effector(q));
        let dp = (urdf.translation.vector - dh.translation.vector).norm();
        let dr = urdf.rotation.angle_to(&dh.rotation);
        eprintln!(
            "q = {q:?}: position differs by {:.4} mm, orientation by {dr:.2e} rad",
            dp * 1e3
        );
        assert!(dp < 1e-3, "q = {q:?}: URDF {urdf} vs DH {dh}: {dp} m apart");
        assert!(dr < 1e-3, "q = {q:?}: orientations {dr} rad apart");
        worst_pos = worst_pos.max(dp);
        worst_rot = worst_rot.max(dr);
    }
    eprintln!(
        "worst over {} configurations: {:.4} mm, {worst_rot:.2e} rad",
        CONFIGS.len(),
        worst_pos * 1e3
    );
    // The two descriptions are the same arm to well below a millimetre (DESIGN: 0.2 mm).
    assert!(worst_pos < 2e-4);
}

#[test]
fn candle_pose_by_hand() {
    // Hand check from the joint origins, independent of the DH code: with joints 2 and 3 at
    // 180 deg and the wrist at zero the arm stands straight up, the hand's z axis along the
    // base's z. Height: shoulder 0.15675 + 0.11875 (= D1), upper arm 0.410, forearm 0.2073,
    // then the two wrist segments of (a, b) = (0.03703, 0.06414) sideways and along: the
    // first is vertical (b up, a sideways), the second is tilted 60 deg by joint 5's frame
    // (a sin60 + b cos60 up, b sin60 - a cos60 sideways); then the hand, 0.16. Sideways: the
    // two wrist offsets less the forearm's e2 = 0.0114 - 0.0016 in the other direction.
    let model = RobotModel::from_file(URDF).unwrap();
    let chain = model
        .chain("j2n6s200_link_base", "j2n6s200_end_effector")
        .unwrap();
    let ee = chain.forward_kinematics(&CONFIGS[0]).unwrap();
    let z = ee.rotation * Vector3::z();
    assert!((z - Vector3::z()).norm() < 1e-9, "hand z axis {z}");
    let (a, b) = (0.03703_f64, 0.06414_f64);
    let (s60, c60) = (PI / 3.0).sin_cos();
    let height = 0.15675 + 0.11875 + 0.410 + 0.2073 + b + (a * s60 + b * c60) + 0.16;
    let side = a + (b * s60 - a * c60) - (0.0114 - 0.0016);
    let expected = Vector3::new(0.0, side, height);
    let got = ee.translation.vector;
    assert!(
        (got - expected).norm() < 1e-9,
        "{:?} vs {:?}",
        got.as_slice(),
        expected.as_slice()
    );
    // And the DH chain agrees on this pose too.
    let dh = to_isometry(&dh_end_effector(&CONFIGS[0]));
    assert!((dh.translation.vector - expected).norm() < 2e-4);
}
