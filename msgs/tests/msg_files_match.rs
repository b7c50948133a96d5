//! Keeps the hand-written Rust types from drifting away from the `.msg`/`.action` files:
//! each type's serde shape is traced with `serde-reflection` and compared, field by
//! field and in order, with the parsed definition; constants are compared with the
//! Rust associated constants.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
use feeding_msgs::definitions::{ACTION_DEFINITIONS, MESSAGE_DEFINITIONS, SERVICE_DEFINITIONS};
use feeding_msgs::msgdef::{
    parse_action, parse_msg, parse_service, Arity, BaseType, MsgSpec, TypeRef,
};
use feeding_msgs::RosMessage;
use feeding_msgs::{
    builtin_interfaces as bi, control_msgs as cm, diagnostic_msgs as dm, feeding as fm,
    geometry_msgs as gm,
};
use feeding_msgs::{
    rosgraph_msgs as rg, sensor_msgs as sm, std_msgs as stdm, trajectory_msgs as tm,
};
use serde_reflection::{ContainerFormat, Format, Registry, Tracer, TracerConfig};

fn trace<T: RosMessage + for<'de> serde::Deserialize<'de>>(
    tracer: &mut Tracer,
    names: &mut Vec<(String, String)>,
) {
    let (format, _) = tracer.trace_simple_type::<T>().expect("traceable");
    let Format::TypeName(rust_name) = format else {
        panic!("{} is not a struct", T::TYPE_NAME)
    };
    names.push((T::TYPE_NAME.to_owned(), rust_name));
}

fn primitive_format(p: &str) -> Format {
    match p {
        "bool" => Format::Bool,
        "byte" | "char" | "uint8" => Format::U8,
        "int8" => Format::I8,
        "int16" => Format::I16,
        "uint16" => Format::U16,
        "int32" => Format::I32,
        "uint32" => Format::U32,
        "int64" => Format::I64,
        "uint64" => Format::U64,
        "float32" => Format::F32,
        "float64" => Format::F64,
        other => panic!("unknown primitive {other}"),
    }
}

fn rust_struct_name(t: &TypeRef, names: &[(String, String)]) -> String {
    let full = t.full_name();
    names
        .iter()
        .find(|(ros, _)| *ros == full)
        .map(|(_, rust)| rust.clone())
        .unwrap_or_else(|| panic!("no Rust type traced for {full}"))
}

fn expected_format(base: &BaseType, arity: Arity, names: &[(String, String)]) -> Format {
    let element = match base {
        BaseType::Primitive(p) => primitive_format(p),
        BaseType::String | BaseType::WString => Format::Str,
        BaseType::Message(t) => Format::TypeName(rust_struct_name(t, names)),
    };
    match arity {
        Arity::Single => element,
        Arity::Fixed(n) => Format::TupleArray {
            content: Box::new(element),
            size: n,
        },
        Arity::Unbounded | Arity::Bounded(_) if element == Format::U8 => Format::Bytes,
        Arity::Unbounded | Arity::Bounded(_) => Format::Seq(Box::new(element)),
    }
}

fn check(
    ros_name: &str,
    spec: &MsgSpec,
    registry: &Registry,
    names: &[(String, String)],
) -> Vec<String> {
    let mut problems = Vec::new();
    let Some((_, rust)) = names.iter().find(|(r, _)| r == ros_name) else {
        return vec![format!("{ros_name}: no Rust type traced")];
    };
    let Some(ContainerFormat::Struct(fields)) = registry.get(rust.as_str()) else {
        return vec![format!(
            "{ros_name}: Rust type {rust} is not a struct with named fields"
        )];
    };
    if fields.len() != spec.fields.len() {
        problems.push(format!(
            "{ros_name}: .msg has {} fields, Rust {rust} has {}",
            spec.fields.len(),
            fields.len()
        ));
    }
    for (i, (msg_field, rust_field)) in spec.fields.iter().zip(fields.iter()).enumerate() {
        if msg_field.name != rust_field.name {
            problems.push(format!(
                "{ros_name}: field {i} is `{}` in the .msg but `{}` in Rust",
                msg_field.name, rust_field.name
            ));
        }
        let want = expected_format(&msg_field.base, msg_field.arity, names);
        if want != rust_field.value {
            problems.push(format!(
                "{ros_name}.{}: .msg type means {:?}, Rust has {:?}",
                msg_field.name, want, rust_field.value
            ));
        }
    }
    problems
}

/// `(pkg/kind/Name, parsed spec)` for every definition, action parts included.
fn all_specs() -> Vec<(String, MsgSpec)> {
    let mut out = Vec::new();
    for (name, text) in MESSAGE_DEFINITIONS {
        let pkg = name.split('/').next().expect("package");
        out.push((
            name.to_string(),
            parse_msg(text, pkg).unwrap_or_else(|e| panic!("{name}: {e}")),
        ));
    }
    for (name, text) in SERVICE_DEFINITIONS {
        let pkg = name.split('/').next().expect("package");
        let s = parse_service(text, pkg).unwrap_or_else(|e| panic!("{name}: {e}"));
        out.push((format!("{name}_Request"), s.request));
        out.push((format!("{name}_Response"), s.response));
    }
    for (name, text) in ACTION_DEFINITIONS {
        let pkg = name.split('/').next().expect("package");
        let a = parse_action(text, pkg).unwrap_or_else(|e| panic!("{name}: {e}"));
        out.push((format!("{name}_Goal"), a.goal));
        out.push((format!("{name}_Result"), a.result));
        out.push((format!("{name}_Feedback"), a.feedback));
    }
    out
}

#[test]
fn every_rust_type_matches_its_definition_file() {
    let mut tracer = Tracer::new(TracerConfig::default());
    let mut names = Vec::new();
    let t = &mut tracer;
    let n = &mut names;
    trace::<bi::Time>(t, n);
    trace::<bi::Duration>(t, n);
    trace::<stdm::Header>(t, n);
    trace::<stdm::String>(t, n);
    trace::<sm::Image>(t, n);
    trace::<sm::CompressedImage>(t, n);
    trace::<sm::CameraInfo>(t, n);
    trace::<sm::RegionOfInterest>(t, n);
    trace::<sm::JointState>(t, n);
    trace::<gm::Point>(t, n);
    trace::<gm::Quaternion>(t, n);
    trace::<gm::Pose>(t, n);
    trace::<gm::PoseStamped>(t, n);
    trace::<gm::Vector3>(t, n);
    trace::<gm::Wrench>(t, n);
    trace::<gm::WrenchStamped>(t, n);
    trace::<tm::JointTrajectory>(t, n);
    trace::<tm::JointTrajectoryPoint>(t, n);
    trace::<gm::Transform>(t, n);
    trace::<gm::Twist>(t, n);
    trace::<tm::MultiDOFJointTrajectory>(t, n);
    trace::<tm::MultiDOFJointTrajectoryPoint>(t, n);
    trace::<cm::JointTolerance>(t, n);
    trace::<cm::JointComponentTolerance>(t, n);
    trace::<cm::FollowJointTrajectoryGoal>(t, n);
    trace::<cm::FollowJointTrajectoryResult>(t, n);
    trace::<cm::FollowJointTrajectoryFeedback>(t, n);
    trace::<dm::DiagnosticArray>(t, n);
    trace::<dm::DiagnosticStatus>(t, n);
    trace::<dm::KeyValue>(t, n);
    trace::<rg::Clock>(t, n);
    trace::<feeding_msgs::rcl_interfaces::Log>(t, n);
    trace::<fm::RgbdFrame>(t, n);
    trace::<fm::Plate>(t, n);
    trace::<fm::FoodItem>(t, n);
    trace::<fm::FoodItemArray>(t, n);
    trace::<fm::AcquisitionTarget>(t, n);
    trace::<fm::AcquisitionTrial>(t, n);
    trace::<fm::SelectTargetRequest>(t, n);
    trace::<fm::SelectTargetResponse>(t, n);
    trace::<fm::AcquireFoodGoal>(t, n);
    trace::<fm::AcquireFoodResult>(t, n);
    trace::<fm::AcquireFoodFeedback>(t, n);
    let registry = tracer.registry().expect("complete registry");

    let specs = all_specs();
    let mut problems = Vec::new();
    for (ros_name, spec) in &specs {
        if !names.iter().any(|(r, _)| r == ros_name) {
            problems.push(format!("{ros_name} has a definition file but no Rust type"));
            continue;
        }
        problems.extend(check(ros_name, spec, &registry, &names));
    }
    for (ros_name, _) in &names {
        if !specs.iter().any(|(s, _)| s == ros_name) {
            problems.push(format!("Rust type for {ros_name} has no definition file"));
        }
    }
    assert!(
        problems.is_empty(),
        "types drifted from their definitions:\n{}",
        problems.join("\n")
    );
}

#[test]
fn constants_match_their_definition_files() {
    let rust: &[(&str, &str, i64)] = &[
        (
            "control_msgs/msg/JointComponentTolerance",
            "X_AXIS",
            cm::JointComponentTolerance::X_AXIS as i64,
        ),
        (
            "control_msgs/msg/JointComponentTolerance",
            "Y_AXIS",
            cm::JointComponentTolerance::Y_AXIS as i64,
        ),
        (
            "control_msgs/msg/JointComponentTolerance",
            "Z_AXIS",
            cm::JointComponentTolerance::Z_AXIS as i64,
        ),
        (
            "control_msgs/msg/JointComponentTolerance",
            "TRANSLATION",
            cm::JointComponentTolerance::TRANSLATION as i64,
        ),
        (
            "control_msgs/msg/JointComponentTolerance",
            "ROTATION",
            cm::JointComponentTolerance::ROTATION as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "SUCCESSFUL",
            cm::FollowJointTrajectoryResult::SUCCESSFUL as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "INVALID_GOAL",
            cm::FollowJointTrajectoryResult::INVALID_GOAL as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "INVALID_JOINTS",
            cm::FollowJointTrajectoryResult::INVALID_JOINTS as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "OLD_HEADER_TIMESTAMP",
            cm::FollowJointTrajectoryResult::OLD_HEADER_TIMESTAMP as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "PATH_TOLERANCE_VIOLATED",
            cm::FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED as i64,
        ),
        (
            "control_msgs/action/FollowJointTrajectory_Result",
            "GOAL_TOLERANCE_VIOLATED",
            cm::FollowJointTrajectoryResult::GOAL_TOLERANCE_VIOLATED as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTrial",
            "DECIDED_BY_FORCE_CHECK",
            i64::from(fm::AcquisitionTrial::DECIDED_BY_FORCE_CHECK),
        ),
        (
            "feeding_msgs/msg/AcquisitionTrial",
            "DECIDED_BY_PERSON",
            i64::from(fm::AcquisitionTrial::DECIDED_BY_PERSON),
        ),
        (
            "feeding_msgs/msg/FoodItem",
            "UNKNOWN",
            fm::FoodItem::UNKNOWN as i64,
        ),
        (
            "feeding_msgs/msg/FoodItem",
            "ISOLATED",
            fm::FoodItem::ISOLATED as i64,
        ),
        (
            "feeding_msgs/msg/FoodItem",
            "WALL",
            fm::FoodItem::WALL as i64,
        ),
        (
            "feeding_msgs/msg/FoodItem",
            "STACK",
            fm::FoodItem::STACK as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "VS0",
            fm::AcquisitionTarget::VS0 as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "VS90",
            fm::AcquisitionTarget::VS90 as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "TV0",
            fm::AcquisitionTarget::TV0 as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "TV90",
            fm::AcquisitionTarget::TV90 as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "TA0",
            fm::AcquisitionTarget::TA0 as i64,
        ),
        (
            "feeding_msgs/msg/AcquisitionTarget",
            "TA90",
            fm::AcquisitionTarget::TA90 as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "OK",
            fm::SelectTargetResponse::OK as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "NO_ITEM",
            fm::SelectTargetResponse::NO_ITEM as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "PERCEPTION_STALE",
            fm::SelectTargetResponse::PERCEPTION_STALE as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "ITEM_NOT_FOUND",
            fm::SelectTargetResponse::ITEM_NOT_FOUND as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "ITEM_UNUSABLE",
            fm::SelectTargetResponse::ITEM_UNUSABLE as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "NO_JOINT_STATE",
            fm::SelectTargetResponse::NO_JOINT_STATE as i64,
        ),
        (
            "feeding_msgs/srv/SelectTarget_Response",
            "POSE_UNUSABLE",
            fm::SelectTargetResponse::POSE_UNUSABLE as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "SUCCESS",
            fm::AcquireFoodResult::SUCCESS as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "PLANNING_FAILED",
            fm::AcquireFoodResult::PLANNING_FAILED as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "MOTION_FAILED",
            fm::AcquireFoodResult::MOTION_FAILED as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "CANCELED",
            fm::AcquireFoodResult::CANCELED as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "PERCEPTION_FAILED",
            fm::AcquireFoodResult::PERCEPTION_FAILED as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "SAFETY_STOP",
            fm::AcquireFoodResult::SAFETY_STOP as i64,
        ),
        (
            "feeding_msgs/action/AcquireFood_Result",
            "NO_FOOD",
            fm::AcquireFoodResult::NO_FOOD as i64,
        ),
        (
            "rcl_interfaces/msg/Log",
            "DEBUG",
            feeding_msgs::rcl_interfaces::Log::DEBUG as i64,
        ),
        (
            "rcl_interfaces/msg/Log",
            "INFO",
            feeding_msgs::rcl_interfaces::Log::INFO as i64,
        ),
        (
            "rcl_interfaces/msg/Log",
            "WARN",
            feeding_msgs::rcl_interfaces::Log::WARN as i64,
        ),
        (
            "rcl_interfaces/msg/Log",
            "ERROR",
            feeding_msgs::rcl_interfaces::Log::ERROR as i64,
        ),
        (
            "rcl_interfaces/msg/Log",
            "FATAL",
            feeding_msgs::rcl_interfaces::Log::FATAL as i64,
        ),
        (
            "diagnostic_msgs/msg/DiagnosticStatus",
            "OK",
            dm::DiagnosticStatus::OK as i64,
        ),
        (
            "diagnostic_msgs/msg/DiagnosticStatus",
            "WARN",
            dm::DiagnosticStatus::WARN as i64,
        ),
        (
            "diagnostic_msgs/msg/DiagnosticStatus",
            "ERROR",
            dm::DiagnosticStatus::ERROR as i64,
        ),
        (
            "diagnostic_msgs/msg/DiagnosticStatus",
            "STALE",
            dm::DiagnosticStatus::STALE as i64,
        ),
    ];
    let specs = all_specs();
    let mut problems = Vec::new();
    for (ros_name, spec) in &specs {
        for c in &spec.constants {
            match rust.iter().find(|(t, n, _)| t == ros_name && *n == c.name) {
                None => problems.push(format!("{ros_name}::{} has no Rust constant", c.name)),
                Some((_, _, v)) if c.value.parse::<i64>().ok() != Some(*v) => {
                    problems.push(format!(
                        "{ros_name}::{} is {} in the file, {v} in Rust",
                        c.name, c.value
                    ))
                }
                Some(_) => {}
            }
        }
    }
    for (t, n, _) in rust {
        if !specs
            .iter()
            .any(|(s, spec)| s == t && spec.constants.iter().any(|c| c.name == *n))
        {
            problems.push(format!(
                "Rust constant {t}::{n} is not in the definition file"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn cdr_layout_of_an_image_is_ros2s() {
    // Little-endian CDR as ROS 2 writes it: strings are u32 length incl. NUL, then bytes,
    // then NUL; byte sequences are u32 length then raw bytes.
    let img = sm::Image {
        header: stdm::Header {
            stamp: bi::Time { sec: 1, nanosec: 2 },
            frame_id: "f".into(),
        },
        height: 1,
        width: 2,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 2,
        data: vec![7, 9],
    };
    let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&img).expect("encodes");
    let mut want: Vec<u8> = Vec::new();
    want.extend(1i32.to_le_bytes());
    want.extend(2u32.to_le_bytes());
    want.extend(2u32.to_le_bytes());
    want.extend(b"f\0");
    want.extend([0, 0]); // pad to 4
    want.extend(1u32.to_le_bytes());
    want.extend(2u32.to_le_bytes());
    want.extend(6u32.to_le_bytes());
    want.extend(b"mono8\0");
    want.push(0); // is_bigendian
    want.push(0); // pad to 4
    want.extend(2u32.to_le_bytes());
    want.extend(2u32.to_le_bytes());
    want.extend([7, 9]);
    assert_eq!(bytes, want);
}
