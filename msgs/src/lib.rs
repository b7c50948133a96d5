//! `feeding_msgs`: the project's ROS 2 interfaces and the standard ROS 2 types the graph
//! uses, as plain serde types that serialize to the same CDR as ROS 2.
//!
//! The types are written by hand rather than generated at build time: they are few, they
//! carry docs and constants a reader looks for, and a generator would be one more build
//! step to trust. What keeps them honest is `tests/msg_files_match.rs`, which parses every
//! `.msg`/`.action` file and compares it with the serde shape of the Rust type (traced with
//! `serde-reflection`, so the check reads the types, not a second hand-written list), and
//! the Cyclone DDS and rosbags cross-checks under `tests/`.

pub mod builtin_interfaces;
pub mod cdr;
pub mod control_msgs;
pub mod definitions;
pub mod diagnostic_msgs;
pub mod feeding;
pub mod geometry_msgs;
pub mod msgdef;
pub mod rcl_interfaces;
pub mod rosgraph_msgs;
pub mod schema;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod trajectory_msgs;

/// A ROS 2 message type.
pub trait RosMessage {
    /// The ROS 2 name, `pkg/msg/Name`.
    const TYPE_NAME: &'static str;

    /// The DDS type name ROS 2 middlewares use: `pkg::msg::dds_::Name_`.
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }
}

/// `pkg/msg/Name` -> `pkg::msg::dds_::Name_` (also for `pkg/action/Name`).
pub fn dds_type_name(ros_name: &str) -> String {
    let parts: Vec<&str> = ros_name.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        _ => ros_name.to_owned(),
    }
}

/// `pkg::msg::dds_::Name_` -> `pkg/msg/Name`; `None` when it is not a ROS 2 type name.
pub fn ros_type_name(dds_name: &str) -> Option<String> {
    let parts: Vec<&str> = dds_name.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => {
            let name = name.strip_suffix('_')?;
            Some(format!("{pkg}/{kind}/{name}"))
        }
        _ => None,
    }
}

macro_rules! ros_message {
    ($t:ty, $name:literal) => {
        impl $crate::RosMessage for $t {
            const TYPE_NAME: &'static str = $name;
        }
    };
}
pub(crate) use ros_message;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_round_trip() {
        assert_eq!(
            sensor_msgs::Image::dds_type_name(),
            "sensor_msgs::msg::dds_::Image_"
        );
        assert_eq!(
            ros_type_name("sensor_msgs::msg::dds_::Image_").as_deref(),
            Some("sensor_msgs/msg/Image")
        );
        assert_eq!(ros_type_name("DCPSParticipant"), None);
    }
}
