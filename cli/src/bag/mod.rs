//! MCAP bags as rosbag2 writes them: profile `ros2`, schema encoding `ros2msg` (with
//! dependent definitions), message encoding `cdr`, the publisher's QoS in each channel's
//! `offered_qos_profiles` metadata.
//!
//! - [`writer`]: a recorder's file, written chunk by chunk so a crash loses at most the
//!   last chunk (and at most about a second of data);
//! - [`reader`]: a streaming reader that never trusts a length from the file, plays every
//!   complete message of a truncated file and says how many bytes it could not read;
//! - [`schedule`]: replay timing (original, `--rate`, stepped) on an injectable clock.

pub mod reader;
pub mod schedule;
pub mod writer;

/// A ROS 2 profile's metadata key for the publisher QoS of a channel.
pub const QOS_METADATA_KEY: &str = "offered_qos_profiles";
