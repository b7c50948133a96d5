//! The node shell: everything a node of the feeding graph needs to be a well-behaved
//! ROS 2 node, written once.
//!
//! - [`args`]: the ROS 2 command line (`--ros-args`, `-p`, `--params-file`, `-r`, `__ns`, `__node`);
//! - [`params`]: typed, validated parameters from files and the command line;
//! - [`param_services`]: ROS 2's parameter services (`ros2 param ...`) and `/parameter_events`;
//! - [`qos`]: QoS presets equal to ROS 2's (ros2-client's own defaults differ);
//! - [`node`]: the DDS context (`ROS_DOMAIN_ID`, localhost-only discovery), the node,
//!   remapped topic names, typed publishers and subscriptions;
//! - [`names`]: the graph's topic, service and action names, once (the same as
//!   `launch_scripts/graph.yaml`'s `names:`);
//! - [`logging`]: log lines to stderr and `/rosout`, and a rate limiter for repeated errors;
//! - [`report`]: when the periodic stats line is due;
//! - [`memory`]: the allocator policy of a long-running node (large buffers mapped on
//!   their own, freed memory handed back);
//! - [`shutdown`]: SIGINT/SIGTERM to a flag, so mains drop their participant and peers see
//!   the node leave;
//! - [`raw`]: topics as raw CDR bytes (recording and replay);
//! - [`security`]: ROS 2 security (SROS2 keystore and enclave from `ROS_SECURITY_*`);
//! - [`stamp_match`]: exact-stamp matching of item lists to the RGB-D frames they came from;
//! - [`drain`]: every sample waiting on a subscription, up to a budget, one way of
//!   reporting the ones that do not decode;
//! - [`clock`]: the node's clock, system or simulated (`use_sim_time`, `/clock`);
//! - [`goal_client`]: one action goal from the client's side (send, resend, result,
//!   feedback, cancel, timeouts, a lost goal) as a state machine, tested without DDS;
//! - [`goal_server`]: an action server's bookkeeping (statuses, kept results, waiting
//!   result requests, the unknown goal);
//! - [`flow`]: flow control through the perception chain (frames in flight);
//! - [`input_watch`]: input liveness (a stream that stops, and comes back);
//! - [`pixels`]: pixel arithmetic the image nodes share.

pub mod args;
pub mod clock;
pub mod drain;
pub mod flow;
pub mod goal_client;
pub mod goal_server;
pub mod input_watch;
pub mod logging;
pub mod memory;
pub mod names;
pub mod node;
pub mod param_services;
pub mod params;
pub mod pixels;
pub mod qos;
pub mod raw;
pub mod report;
pub mod security;
pub mod shutdown;
pub mod stamp_match;

pub use args::RosArgs;
pub use node::{NodeShell, ShellError};
pub use params::{ParamDecl, ParamValue, Params};
