//! `rcl_interfaces`: Log, the message of `/rosout` (so recorded logs decode).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

/// `rcl_interfaces/Log`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Log {
    /// When it was logged.
    pub stamp: Time,
    /// DEBUG..FATAL.
    pub level: u8,
    /// Logger name.
    pub name: String,
    /// The text.
    pub msg: String,
    /// Source file.
    pub file: String,
    /// Function.
    pub function: String,
    /// Line.
    pub line: u32,
}
ros_message!(Log, "rcl_interfaces/msg/Log");

impl Log {
    /// Debug level.
    pub const DEBUG: u8 = 10;
    /// Info level.
    pub const INFO: u8 = 20;
    /// Warn level.
    pub const WARN: u8 = 30;
    /// Error level.
    pub const ERROR: u8 = 40;
    /// Fatal level.
    pub const FATAL: u8 = 50;
}
