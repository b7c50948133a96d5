//! The logic behind the `feeding` command, free of DDS: MCAP bags in rosbag2's
//! conventions ([`bag`]).

pub mod bag;
