//! `std_msgs`: Header, and String (the simulator's JSON ground truth).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

/// `std_msgs/Header`: time of validity and coordinate frame.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was valid.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: std::string::String,
}
ros_message!(Header, "std_msgs/msg/Header");

/// `std_msgs/String`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct String {
    /// The text.
    pub data: std::string::String,
}
ros_message!(String, "std_msgs/msg/String");
