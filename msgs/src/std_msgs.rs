//! `std_msgs`: Header.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

/// `std_msgs/Header`: time of validity and coordinate frame.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was valid.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}
ros_message!(Header, "std_msgs/msg/Header");
