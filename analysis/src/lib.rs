//! `feeding-analysis`: the SPANet paper's dataset analysis over robot trial records.
//!
//! - [`trials`]: a trial and its vocabulary (16 foods and their spellings, visual groups,
//!   environments, the six actions);
//! - [`csv`]: the published `consolidated_successes.csv`; [`msg`]: recorded
//!   `feeding_msgs/msg/AcquisitionTrial` messages (CDR); both report unusable records by
//!   line or message number ([`input`]) and keep the rest;
//! - [`fisher`]: exact two-sided Fisher tests for r x c tables (Freeman-Halton), in log
//!   space, with a fast path for r x 2;
//! - [`report`]: the homogeneity tests across environment, fork pitch and fork roll, for
//!   all foods and food subsets, Bonferroni-corrected, as a table or CSV;
//! - [`plot`]: success-rate plots as PNG.
//!
//! The `feeding analyze` command (crate `feeding-cli`) is the wiring: it reads the file
//! (CSV, or an MCAP bag through the bag reader) and prints the report.

pub mod csv;
pub mod fisher;
pub mod input;
pub mod msg;
pub mod plot;
pub mod report;
pub mod trials;
