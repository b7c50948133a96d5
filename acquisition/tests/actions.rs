//! The six actions: indices as `AcquisitionTarget`'s constants, the fork orientation each one
//! defines (tilt of the tines from vertical and roll of the tine row against the food axis,
//! measured as the MuJoCo bridge measures them), the approach figures of the lab code, the
//! food label normalisation, the fork frame convention read from the URDF, and that every action is
//! reachable by the arm over the plate.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_acquisition::actions::{
    classify, fork_orientation, fork_orientation_variant, normalise_food, plan_action,
    plan_candidates, table_axis, Action, ActionError, ActionGeometry, Lean, Style, Variant,
    ROW_AXIS, TINE_AXIS,
};
use feeding_msgs::feeding::AcquisitionTarget;
use feeding_robot_model::{CartesianPathOptions, IkOptions, RobotModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../urdf/jaco_forque.urdf");
const BASE: &str = "j2n6s200_link_base";
/// The bridge's home seed (fork down above the plate).
const HOME_SEED: [f64; 6] = [0.0, 3.0, 1.5, -2.0, 1.4, 0.0];

/// Skewering axes in the base frame: several headings, some not quite level (a food pose
/// from a tilted table normal).
fn axes() -> Vec<Vector3<f64>> {
    let mut v: Vec<Vector3<f64>> = [0.0, 30.0, 90.0, 135.0, -60.0, 180.0, 251.0]
        .iter()
        .map(|d: &f64| Vector3::new(d.to_radians().cos(), d.to_radians().sin(), 0.0))
        .collect();
    v.push(Vector3::new(0.3, -0.8, 0.1));
    v.push(Vector3::new(-2.0, 0.5, -0.3));
    v
}

/// Tilt of the tines from vertical and roll of the row against the axis (deg, 0..90),
/// computed here from the rotation as the simulator does, independent of the crate.
fn tilt_and_roll(r: &UnitQuaternion<f64>, axis: &Vector3<f64>) -> (f64, f64) {
    let tine = r * Vector3::z();
    let row = r * Vector3::x();
    let tilt = (-tine.z).clamp(-1.0, 1.0).acos();
    let a = Vector3::new(axis.x, axis.y, 0.0).normalize();
    let b = Vector3::new(row.x, row.y, 0.0).normalize();
    let roll = a.dot(&b).abs().clamp(0.0, 1.0).acos().to_degrees();
    (tilt, roll)
}

#[test]
fn indices_and_names_match_the_message_constants() {
    let expected = [
        (Action::Vs0, AcquisitionTarget::VS0, "VS0"),
        (Action::Vs90, AcquisitionTarget::VS90, "VS90"),
        (Action::Tv0, AcquisitionTarget::TV0, "TV0"),
        (Action::Tv90, AcquisitionTarget::TV90, "TV90"),
        (Action::Ta0, AcquisitionTarget::TA0, "TA0"),
        (Action::Ta90, AcquisitionTarget::TA90, "TA90"),
    ];
    for (i, (action, constant, name)) in expected.into_iter().enumerate() {
        assert_eq!(action.index(), constant);
        assert_eq!(action.index() as usize, i);
        assert_eq!(Action::ALL[i], action);
        assert_eq!(Action::from_index(constant), Some(action));
        assert_eq!(action.name(), name);
        assert_eq!(action.to_string(), name);
        assert_eq!(Action::from_name(&name.to_lowercase()), Some(action));
        assert_eq!(Action::of(action.style(), action.roll_rad() > 0.0), action);
    }
    assert_eq!(Action::from_index(6), None);
    assert_eq!(Action::from_name("VS45"), None);
}

#[test]
fn each_action_gives_the_fork_orientation_it_defines() {
    let g = ActionGeometry::default();
    let mut worst_tilt: f64 = 0.0;
    let mut worst_roll: f64 = 0.0;
    for axis in axes() {
        for action in Action::ALL {
            let r = fork_orientation(action, &axis, &g).unwrap();
            let (tilt, roll) = tilt_and_roll(&r, &axis);
            let want_tilt = match action.style() {
                Style::Vs => 0.0,
                Style::Tv => 0.5,
                Style::Ta => 1.1,
            };
            let want_roll = action.roll_rad().to_degrees();
            assert!(
                (tilt - want_tilt).abs() < 0.01,
                "{action} on axis {axis:?}: tilt {tilt} rad"
            );
            assert!(
                (roll - want_roll).abs() < 1.0,
                "{action} on axis {axis:?}: roll {roll} deg"
            );
            worst_tilt = worst_tilt.max((tilt - want_tilt).abs());
            worst_roll = worst_roll.max((roll - want_roll).abs());
            // The simulator's rule reads it as the same action.
            let reading = classify(&r, &axis);
            assert_eq!(reading.action, action, "{action} on {axis:?}: {reading:?}");
            // The tine row stays level (the tilt turns about it), so the roll is exact.
            assert!((r * ROW_AXIS).z.abs() < 1e-9);
            // The tines point down.
            assert!((r * TINE_AXIS).z < 0.0);
        }
    }
    eprintln!(
        "six actions x {} axes: worst tilt error {worst_tilt:.2e} rad, worst roll error \
         {worst_roll:.2e} deg",
        axes().len()
    );
}

#[test]
fn every_variant_is_the_same_action() {
    let g = ActionGeometry::default();
    for axis in axes() {
        for action in Action::ALL {
            let variants = Variant::all_for(action.style());
            assert_eq!(variants[0], Variant::LAB);
            assert_eq!(
                variants.len(),
                if action.style() == Style::Vs { 2 } else { 4 }
            );
            for v in variants {
                let r = fork_orientation_variant(action, &axis, &g, v).unwrap();
                let (tilt, roll) = tilt_and_roll(&r, &axis);
                let reading = classify(&r, &axis);
                assert_eq!(
                    reading.action, action,
                    "{action} {v:?} on {axis:?}: {reading:?}"
                );
                assert!((tilt - action.style().nominal_tilt_rad()).abs() < 0.01);
                assert!((roll - action.roll_rad().to_degrees()).abs() < 1.0);
                if v.lean == Lean::AlongRow && action.style() != Style::Vs {
                    // The tines lean along the row's heading.
                    let tine = r * TINE_AXIS;
                    let row = r * ROW_AXIS;
                    let (t, w) = (
                        Vector3::new(tine.x, tine.y, 0.0).normalize(),
                        Vector3::new(row.x, row.y, 0.0).normalize(),
                    );
                    assert!(t.dot(&w).abs() > 0.999);
                }
            }
        }
    }
}

#[test]
fn the_axis_sign_does_not_change_the_action() {
    let g = ActionGeometry::default();
    let axis = Vector3::new(0.6, 0.8, 0.0);
    for action in Action::ALL {
        let r = fork_orientation(action, &(-axis), &g).unwrap();
        assert_eq!(classify(&r, &axis).action, action);
    }
}

#[test]
fn vertical_axes_and_bad_geometry_are_errors() {
    let g = ActionGeometry::default();
    assert!(matches!(
        fork_orientation(Action::Vs0, &Vector3::new(0.0, 0.0, 1.0), &g),
        Err(ActionError::AxisNotInTablePlane(_))
    ));
    assert!(matches!(
        table_axis(&Vector3::new(0.001, 0.0, 1.0)),
        Err(ActionError::AxisNotInTablePlane(_))
    ));
    assert_eq!(
        fork_orientation(Action::Vs0, &Vector3::new(f64::NAN, 0.0, 0.0), &g),
        Err(ActionError::NotFinite)
    );
    let bad = ActionGeometry {
        ta_tilt_rad: 2.0,
        ..ActionGeometry::default()
    };
    assert!(matches!(
        fork_orientation(Action::Ta0, &Vector3::x(), &bad),
        Err(ActionError::InvalidGeometry(_))
    ));
    let bad = ActionGeometry {
        height_above_m: 0.0,
        ..ActionGeometry::default()
    };
    assert!(matches!(
        plan_action(Action::Vs0, &Isometry3::identity(), &bad),
        Err(ActionError::InvalidGeometry(_))
    ));
}

fn food_pose(x: f64, y: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, 0.018),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    )
}

#[test]
fn approach_follows_the_lab_figures() {
    let g = ActionGeometry::default();
    for yaw in [0.0, 40.0, 90.0, -120.0] {
        let food = food_pose(0.45, 0.02, yaw);
        let p = food.translation.vector;
        let axis = food.rotation * Vector3::x();
        for action in Action::ALL {
            let plan = plan_action(action, &food, &g).unwrap();
            assert_eq!(plan.action, action);
            assert_eq!(plan.start.rotation, plan.fork_rotation);
            assert_eq!(plan.end.rotation, plan.fork_rotation);
            assert_eq!(classify(&plan.fork_rotation, &axis).action, action);
            let start = plan.start.translation.vector;
            let end = plan.end.translation.vector;
            let d = plan.approach_direction.into_inner();
            // VS and TV end 1 cm below the food point, TA 5 mm, along the approach.
            let below = if action.style() == Style::Ta {
                0.005
            } else {
                0.01
            };
            assert!(
                (end.z - (p.z - below)).abs() < 1e-12,
                "{action}: end {end:?}"
            );
            assert!(((end - start) - d * plan.approach_length_m).norm() < 1e-12);
            match action.style() {
                Style::Vs | Style::Tv => {
                    assert!((start - (p + Vector3::new(0.0, 0.0, 0.08))).norm() < 1e-12);
                    assert!((d - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
                    assert!((plan.approach_length_m - 0.09).abs() < 1e-12);
                }
                Style::Ta => {
                    // cos45 h 0.9 above the food (h = 0.08), across by that over the slope,
                    // turned by the action angle as the lab code turns it: Rz(yaw) Rz(-roll).
                    let off = start - p;
                    let s45 = (PI / 4.0).sin();
                    let up = s45 * 0.08 * 0.9;
                    let lab = UnitQuaternion::from_axis_angle(
                        &Vector3::z_axis(),
                        yaw.to_radians() - action.roll_rad(),
                    ) * Vector3::new(0.0, -up / 2.0, up);
                    assert!((off - lab).norm() < 1e-12, "{action}: {off:?} vs {lab:?}");
                    let across = Vector3::new(off.x, off.y, 0.0);
                    assert!((across.norm() - up / 2.0).abs() < 1e-12);
                    assert!((off.z - up).abs() < 1e-12);
                    // The descent passes through the food point (the tines reach the food
                    // they aim at, whatever its size).
                    let t = (p - start).dot(&d);
                    assert!(
                        (start + d * t - p).norm() < 1e-12,
                        "{action}: the path misses the food point by {:?}",
                        start + d * t - p
                    );
                    let t_end = (end - start).dot(&d);
                    assert!(
                        (start + d * t_end - end).norm() < 1e-12 && t_end > t,
                        "{action}: TA ends on that line, past the food point"
                    );
                    // Offset across the tine row, i.e. across the axis for TA0 and along it
                    // for TA90.
                    let row = plan.fork_rotation * ROW_AXIS;
                    assert!(across.normalize().dot(&row).abs() < 1e-9);
                    // Descends at slope 2 toward the food.
                    let dh = Vector3::new(d.x, d.y, 0.0);
                    assert!((-d.z / dh.norm() - 2.0).abs() < 1e-9);
                    assert!(dh.dot(&-across) > 0.0);
                    // The tines lean toward the food, from the side the fork starts on.
                    let tine = plan.fork_rotation * TINE_AXIS;
                    assert!(Vector3::new(tine.x, tine.y, 0.0).dot(&-across) > 0.0);
                }
            }
        }
    }
}

#[test]
fn food_labels_are_normalised() {
    assert_eq!(normalise_food(" Bell Pepper "), "bell_pepper");
    assert_eq!(normalise_food("Cherry-Tomato"), "cherry_tomato");
    assert_eq!(normalise_food("pepper"), "bell_pepper");
    assert_eq!(normalise_food("pizza"), "pizza");
}

#[test]
fn fork_frame_convention_matches_the_urdf() {
    let model = RobotModel::from_file(URDF).unwrap();
    let tip = model.chain(BASE, "forkTip").unwrap();
    let ft = model.chain(BASE, "forque_ft_sensor").unwrap();
    // Tines: the bridge's tine direction (tip minus sensor) is forkTip's z.
    for q in [HOME_SEED, [1.0, 2.0, 4.0, 0.5, -1.0, 2.0]] {
        let t = tip.forward_kinematics(&q).unwrap();
        let s = ft.forward_kinematics(&q).unwrap();
        let tine = (t.translation.vector - s.translation.vector).normalize();
        assert!((tine - t.rotation * TINE_AXIS).norm() < 1e-9);
    }
    // Tine row: the four tines of forque_fork sit along its x (forkTip has no rotation from
    // forque_fork), at the same y, and end at forkTip.
    let fork = model
        .urdf()
        .links
        .iter()
        .find(|l| l.name == "forque_fork")
        .unwrap();
    let tines: Vec<[f64; 3]> = fork
        .collision
        .iter()
        .filter(|c| {
            c.name
                .as_deref()
                .is_some_and(|n| n.starts_with("fork_tine_"))
        })
        .map(|c| *c.origin.xyz)
        .collect();
    assert_eq!(tines.len(), 4);
    let xs: Vec<f64> = tines.iter().map(|t| t[0]).collect();
    assert!(
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min)
            > 0.01
    );
    for t in &tines {
        assert_eq!(t[1], 0.0);
        assert_eq!(t[2], tines[0][2]);
    }
    let joint = model
        .urdf()
        .joints
        .iter()
        .find(|j| j.name == "forkTip_joint")
        .unwrap();
    assert_eq!(*joint.origin.rpy, [0.0, 0.0, 0.0]);
    assert_eq!(joint.parent.link, "forque_fork");
    assert_eq!(ROW_AXIS, Vector3::x());
}

#[test]
fn every_action_is_reachable_over_the_plate() {
    let model = RobotModel::from_file(URDF).unwrap();
    let chain = model.chain(BASE, "forkTip").unwrap();
    let g = ActionGeometry::default();
    let ik = IkOptions::default();
    let path_opts = CartesianPathOptions::default();
    // Plate centre (0.45, 0) as the bridge's default scene, items up to 7 cm off centre.
    let spots = [
        (0.45, 0.0),
        (0.52, 0.0),
        (0.38, 0.0),
        (0.45, 0.07),
        (0.45, -0.07),
    ];
    let yaws = [0.0, 45.0, 90.0, 150.0];
    let mut tried = 0;
    let mut by_variant = std::collections::BTreeMap::new();
    let mut lab_only = 0;
    let mut failures = Vec::new();
    for &(x, y) in &spots {
        for &yaw in &yaws {
            for action in Action::ALL {
                tried += 1;
                let food = food_pose(x, y, yaw);
                let axis = food.rotation * Vector3::x();
                let mut reached = None;
                for plan in plan_candidates(action, &food, &g).unwrap() {
                    assert_eq!(classify(&plan.fork_rotation, &axis).action, action);
                    let Ok(start) = chain.inverse_kinematics(&plan.start, &HOME_SEED, &ik) else {
                        continue;
                    };
                    if chain
                        .cartesian_path(&start.q, &plan.end, &path_opts)
                        .is_ok()
                    {
                        reached = Some(plan.variant);
                        break;
                    }
                }
                match reached {
                    Some(v) => {
                        if v == Variant::LAB {
                            lab_only += 1;
                        }
                        *by_variant.entry(format!("{v:?}")).or_insert(0) += 1;
                    }
                    None => failures.push(format!("{action} at ({x}, {y}) yaw {yaw}")),
                }
            }
        }
    }
    eprintln!(
        "reachability over the plate: {tried} (spot, yaw, action) cases; first reachable \
         variant (start pose + Cartesian approach): {by_variant:?}; {lab_only} with the lab's \
         own; unreachable: {failures:?}"
    );
    assert!(failures.is_empty(), "{failures:?}");
}
