//! The chain API on `urdf/jaco_forque.urdf`: the Jacobian against finite differences of forward
//! kinematics, joint limits with both policies, errors on bad input, and the forque and camera
//! frames (the camera must look at what the fork touches).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_robot_model::{Chain, LimitPolicy, ModelError, PositionLimit, RobotModel};
use nalgebra::{Isometry3, Vector3};

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../urdf/jaco_forque.urdf");
const BASE: &str = "j2n6s200_link_base";
const JOINTS: [&str; 6] = [
    "j2n6s200_joint_1",
    "j2n6s200_joint_2",
    "j2n6s200_joint_3",
    "j2n6s200_joint_4",
    "j2n6s200_joint_5",
    "j2n6s200_joint_6",
];
const CONFIGS: [[f64; 6]; 4] = [
    [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458379, 1.3233374],
    [1.0, 0.9, 0.4, -2.0, 2.5, -1.2],
    [-2.3, 4.1, 5.5, 3.0, -0.7, 2.2],
    [0.3, 1.6, 2.7, 1.1, 4.0, -3.0],
];

fn model() -> RobotModel {
    RobotModel::from_file(URDF).unwrap()
}

fn fork_chain() -> Chain {
    model().chain(BASE, "forkTip").unwrap()
}

#[test]
fn chain_to_fork_tip_has_the_six_arm_joints() {
    let chain = fork_chain();
    assert_eq!(chain.joint_names(), JOINTS);
    assert_eq!(chain.base(), BASE);
    assert_eq!(chain.tip(), "forkTip");
    let links = chain.link_names();
    assert_eq!(links.first(), Some(&BASE));
    for link in [
        "j2n6s200_link_6",
        "j2n6s200_end_effector",
        "forque_ft_sensor",
        "forkTip",
    ] {
        assert!(links.contains(&link), "{link} missing from {links:?}");
    }
}

#[test]
fn forque_frames_sit_where_design_says() {
    let chain = fork_chain();
    for q in &CONFIGS {
        let ee = chain.link_pose("j2n6s200_end_effector", q).unwrap();
        let ft = chain.link_pose("forque_ft_sensor", q).unwrap();
        let tip = chain.forward_kinematics(q).unwrap();
        let ee_to_ft = ee.inverse() * ft;
        let ft_to_tip = ft.inverse() * tip;
        assert!((ee_to_ft.translation.vector - Vector3::new(0.0, 0.0, 0.092)).norm() < 1e-9);
        assert!((ft_to_tip.translation.vector - Vector3::new(0.0, 0.0, 0.093)).norm() < 1e-9);
        assert!(ee_to_ft.rotation.angle() < 1e-9 && ft_to_tip.rotation.angle() < 1e-9);
    }
}

#[test]
fn camera_looks_along_the_fork_at_the_tines() {
    let m = model();
    let cam = m.chain(BASE, "camera_color_optical_frame").unwrap();
    let body = m.chain(BASE, "camera_link").unwrap();
    let fork = fork_chain();
    assert_eq!(cam.joint_names(), fork.joint_names());
    assert_eq!(
        m.parent_link("camera_link").unwrap(),
        Some("j2n6s200_end_effector")
    );
    // D415 colour field of view: 69 x 42 deg.
    let (half_h, half_v) = (34.7_f64.to_radians().tan(), 21.2_f64.to_radians().tan());
    for q in &CONFIGS {
        let optical = cam.forward_kinematics(q).unwrap();
        let camera_link = body.forward_kinematics(q).unwrap();
        let tip = fork.forward_kinematics(q).unwrap();
        // REP-103: optical z = body x (forward), optical x = -body y (right), y = -body z (down).
        let o = |v: Vector3<f64>| optical.rotation * v;
        let b = |v: Vector3<f64>| camera_link.rotation * v;
        assert!((o(Vector3::z()) - b(Vector3::x())).norm() < 1e-9);
        assert!((o(Vector3::x()) + b(Vector3::y())).norm() < 1e-9);
        assert!((o(Vector3::y()) + b(Vector3::z())).norm() < 1e-9);
        // The optical axis points along the fork (the tines' direction).
        let angle = o(Vector3::z()).angle(&(tip.rotation * Vector3::z()));
        assert!(
            angle < 2f64.to_radians(),
            "optical axis {} deg off the fork",
            angle.to_degrees()
        );
        // The tines' tip is in front of the camera and inside its field of view.
        let p = optical.inverse_transform_point(&tip.translation.vector.into());
        assert!(p.z > 0.1 && p.z < 0.2, "tip at {p} in the optical frame");
        assert!(
            (p.x / p.z).abs() < half_h && (p.y / p.z).abs() < half_v,
            "tip at {p}"
        );
    }
    let optical = cam.forward_kinematics(&CONFIGS[0]).unwrap();
    let tip = fork.forward_kinematics(&CONFIGS[0]).unwrap();
    let rel: Isometry3<f64> = optical.inverse() * tip;
    eprintln!(
        "fork tip in the optical frame: {:?} m; optical axis {:.2} deg off the fork",
        rel.translation.vector.as_slice(),
        (optical.rotation * Vector3::z())
            .angle(&(tip.rotation * Vector3::z()))
            .to_degrees()
    );
}

/// Pose difference as a 6-vector [dp; dtheta] (rotation vector of b * a^-1).
fn twist(a: &Isometry3<f64>, b: &Isometry3<f64>) -> [f64; 6] {
    let dp = b.translation.vector - a.translation.vector;
    let dr = (b.rotation * a.rotation.inverse()).scaled_axis();
    [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z]
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = model();
    for tip in [
        "forkTip",
        "j2n6s200_end_effector",
        "camera_color_optical_frame",
    ] {
        let chain = m.chain(BASE, tip).unwrap();
        for q in &CONFIGS {
            let jac = chain.jacobian(q).unwrap();
            assert_eq!(jac.ncols(), 6);
            let h = 1e-6;
            for j in 0..6 {
                let (mut qp, mut qm) = (*q, *q);
                qp[j] += h;
                qm[j] -= h;
                let plus = chain.forward_kinematics(&qp).unwrap();
                let minus = chain.forward_kinematics(&qm).unwrap();
                let d = twist(&minus, &plus);
                for (row, value) in d.iter().enumerate() {
                    let numeric = value / (2.0 * h);
                    let analytic = jac[(row, j)];
                    assert!(
                        (numeric - analytic).abs() < 1e-6,
                        "{tip}, q {q:?}: J[{row},{j}] = {analytic}, finite differences {numeric}"
                    );
                }
            }
        }
    }
}

#[test]
fn limits_come_from_the_urdf() {
    let chain = fork_chain();
    let limits = chain.limits();
    assert_eq!(limits.len(), 6);
    for (i, l) in limits.iter().enumerate() {
        let speed = if i < 3 { 0.6283 } else { 0.8378 };
        assert_eq!(l.max_velocity, speed, "{}", l.joint);
        assert!(l.max_effort.is_finite() && l.max_effort > 0.0);
        match (i, l.position) {
            (1, PositionLimit::Range { min, max }) => {
                assert!((min.to_degrees() - 47.0).abs() < 1e-9);
                assert!((max.to_degrees() - 313.0).abs() < 1e-9);
            }
            (2, PositionLimit::Range { min, max }) => {
                assert!((min.to_degrees() - 19.0).abs() < 1e-9);
                assert!((max.to_degrees() - 341.0).abs() < 1e-9);
            }
            (1 | 2, other) => panic!("joint {i} should be limited, got {other:?}"),
            (_, p) => assert_eq!(p, PositionLimit::Continuous, "{}", l.joint),
        }
    }
}

#[test]
fn position_limits_clamp_or_refuse() {
    let chain = fork_chain();
    let j2 = chain.joint_limits("j2n6s200_joint_2").unwrap();
    let (min, max) = (47f64.to_radians(), 313f64.to_radians());
    assert_eq!(j2.check_position(1.0, LimitPolicy::Error), Ok(1.0));
    assert_eq!(j2.check_position(0.1, LimitPolicy::Clamp), Ok(min));
    assert!((j2.check_position(6.0, LimitPolicy::Clamp).unwrap() - max).abs() < 1e-12);
    assert!(matches!(
        j2.check_position(0.1, LimitPolicy::Error),
        Err(ModelError::PositionOutOfLimits { ref joint, value, .. })
            if joint == "j2n6s200_joint_2" && value == 0.1
    ));
    assert!(!j2.contains(0.1) && j2.contains(3.0) && !j2.contains(f64::NAN));
    // Continuous joints take any finite angle.
    let j1 = chain.joint_limits("j2n6s200_joint_1").unwrap();
    assert_eq!(j1.check_position(100.0, LimitPolicy::Error), Ok(100.0));
    // NaN is refused whatever the policy.
    for policy in [LimitPolicy::Clamp, LimitPolicy::Error] {
        assert!(matches!(
            j1.check_position(f64::NAN, policy),
            Err(ModelError::NotFinite {
                what: "position",
                ..
            })
        ));
    }
    // Whole commands.
    let q = [0.0, 0.1, 6.2, 0.0, 0.0, 0.0];
    let clamped = chain.check_positions(&q, LimitPolicy::Clamp).unwrap();
    assert_eq!(clamped[1], min);
    assert!((clamped[2] - 341f64.to_radians()).abs() < 1e-12);
    assert!(matches!(
        chain.check_positions(&q, LimitPolicy::Error),
        Err(ModelError::PositionOutOfLimits { ref joint, .. }) if joint == "j2n6s200_joint_2"
    ));
    assert!(matches!(
        chain.check_positions(&q[..5], LimitPolicy::Clamp),
        Err(ModelError::WrongLength {
            expected: 6,
            got: 5
        })
    ));
}

#[test]
fn velocity_limits_clamp_or_refuse() {
    let chain = fork_chain();
    let v = [1.0, -0.5, 0.0, -2.0, 0.8, 0.0];
    let clamped = chain.check_velocities(&v, LimitPolicy::Clamp).unwrap();
    assert_eq!(clamped, vec![0.6283, -0.5, 0.0, -0.8378, 0.8, 0.0]);
    assert!(matches!(
        chain.check_velocities(&v, LimitPolicy::Error),
        Err(ModelError::VelocityOutOfLimits { ref joint, value, limit })
            if joint == "j2n6s200_joint_1" && value == 1.0 && limit == 0.6283
    ));
    assert!(matches!(
        chain.check_velocities(&[0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0], LimitPolicy::Clamp),
        Err(ModelError::NotFinite { ref joint, what: "velocity", .. }) if joint == "j2n6s200_joint_3"
    ));
}

#[test]
fn bad_joint_values_are_errors() {
    let chain = fork_chain();
    assert_eq!(
        chain.forward_kinematics(&[0.0; 5]),
        Err(ModelError::WrongLength {
            expected: 6,
            got: 5
        })
    );
    assert!(matches!(
        chain.jacobian(&[0.0; 7]),
        Err(ModelError::WrongLength {
            expected: 6,
            got: 7
        })
    ));
    let q = [0.0, 1.0, f64::NAN, 0.0, 0.0, 0.0];
    for result in [
        chain.forward_kinematics(&q).map(|_| ()),
        chain.jacobian(&q).map(|_| ()),
        chain.link_pose("forque_ft_sensor", &q).map(|_| ()),
    ] {
        assert!(matches!(
            result,
            Err(ModelError::NotFinite { ref joint, what: "position", .. })
                if joint == "j2n6s200_joint_3"
        ));
    }
    assert!(matches!(
        chain.link_pose("camera_link", &[1.0; 6]),
        Err(ModelError::LinkNotInChain { ref link, .. }) if link == "camera_link"
    ));
}

#[test]
fn named_positions_are_reordered() {
    let chain = fork_chain();
    let names = [
        "j2n6s200_joint_6",
        "j2n6s200_joint_5",
        "j2n6s200_joint_4",
        "finger_1",
        "j2n6s200_joint_3",
        "j2n6s200_joint_2",
        "j2n6s200_joint_1",
    ];
    let values = [6.0, 5.0, 4.0, 9.0, 3.0, 2.0, 1.0];
    assert_eq!(
        chain.positions_from_named(&names, &values),
        Ok(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    );
    assert_eq!(
        chain.positions_from_named(&names[1..], &values[1..]),
        Err(ModelError::MissingJoint("j2n6s200_joint_6".into()))
    );
    assert!(matches!(
        chain.positions_from_named(&names, &values[1..]),
        Err(ModelError::WrongLength { .. })
    ));
    assert_eq!(
        chain.joint_index("nope"),
        Err(ModelError::MissingJoint("nope".into()))
    );
}

#[test]
fn bad_chains_are_errors() {
    let m = model();
    assert_eq!(
        m.chain(BASE, "fork_tip").err(),
        Some(ModelError::MissingLink("fork_tip".into()))
    );
    assert!(matches!(
        m.chain("forkTip", BASE),
        Err(ModelError::NotConnected { .. })
    ));
    assert!(matches!(
        m.chain("camera_link", "forkTip"),
        Err(ModelError::NotConnected { .. })
    ));
    // A chain from a link to itself has no joints and the identity pose.
    let empty = m.chain("forkTip", "forkTip").unwrap();
    assert_eq!(empty.dof(), 0);
    assert_eq!(empty.forward_kinematics(&[]), Ok(Isometry3::identity()));
    // A sub-chain: the wrist only.
    let wrist = m.chain("j2n6s200_link_3", "j2n6s200_end_effector").unwrap();
    assert_eq!(wrist.joint_names(), &JOINTS[3..]);
}

const PRISMATIC: &str = r#"<robot name="slider">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="hinge" type="revolute">
    <parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="b"/><child link="c"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

#[test]
fn unsupported_and_malformed_urdfs_are_errors() {
    let m = RobotModel::from_urdf_str(PRISMATIC).unwrap();
    assert_eq!(m.chain("a", "b").unwrap().dof(), 1);
    assert_eq!(
        m.chain("a", "c").err(),
        Some(ModelError::UnsupportedJoint {
            joint: "slide".into(),
            kind: "prismatic".into()
        })
    );
    let zero_axis = PRISMATIC.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#);
    assert!(matches!(
        RobotModel::from_urdf_str(&zero_axis).unwrap().chain("a", "b"),
        Err(ModelError::BadJoint { ref joint, .. }) if joint == "hinge"
    ));
    let inverted = PRISMATIC.replace(r#"lower="-1" upper="1""#, r#"lower="1" upper="-1""#);
    assert!(matches!(
        RobotModel::from_urdf_str(&inverted).unwrap().chain("a", "b"),
        Err(ModelError::InvalidLimits { ref joint, .. }) if joint == "hinge"
    ));
    let two_parents = PRISMATIC.replace(r#"<child link="c"/>"#, r#"<child link="b"/>"#);
    assert!(matches!(
        RobotModel::from_urdf_str(&two_parents),
        Err(ModelError::NotATree(_))
    ));
    let dangling = PRISMATIC.replace(r#"<child link="c"/>"#, r#"<child link="d"/>"#);
    assert!(matches!(
        RobotModel::from_urdf_str(&dangling),
        Err(ModelError::NotATree(_))
    ));
    assert!(matches!(
        RobotModel::from_urdf_str("<robot name=\"x\"><link"),
        Err(ModelError::Urdf { .. })
    ));
    assert!(matches!(
        RobotModel::from_file("/nonexistent/robot.urdf"),
        Err(ModelError::Urdf { ref source_name, .. }) if source_name == "/nonexistent/robot.urdf"
    ));
}
