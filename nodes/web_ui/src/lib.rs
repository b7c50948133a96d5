//! The bite-choice page for the person being fed, served by the graph itself (no
//! rosbridge): the live annotated plate from `/feeding/debug_image`, the scored items from
//! `/feeding/food_items/scored` with each one's predicted success and action, a tap sends
//! the `AcquireFood` goal, progress and outcome come back, and retry / skip / done follow.
//!
//! - [`http`]: request heads with limits, the token, the routes;
//! - [`session`]: what the page shows and what a tap does (one goal at a time);
//! - [`server`]: the listener and the per-screen threads around a shared hub.
//!
//! The node (`main.rs`) wires these to DDS: subscriptions, the action client, JPEG.

pub mod http;
pub mod server;
pub mod session;
