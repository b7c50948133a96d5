//! `rosgraph_msgs`: Clock, published on `/clock` for simulated time.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

/// `rosgraph_msgs/Clock`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    /// The current time.
    pub clock: Time,
}
ros_message!(Clock, "rosgraph_msgs/msg/Clock");
