//! The logic behind the `feeding` command, free of DDS: MCAP bags in rosbag2's
//! conventions ([`bag`]) and the input of `feeding analyze` ([`analyze`]; the statistics
//! are in `feeding-analysis`) and `feeding replay`, a recorded plate through the perception
//! stages ([`replay`]), the plate-clearing session of `feeding clear-plate`
//! ([`clear_plate`]), and training data from recorded sessions ([`dataset`]).

pub mod analyze;
pub mod bag;
pub mod clear_plate;
pub mod dataset;
pub mod replay;
