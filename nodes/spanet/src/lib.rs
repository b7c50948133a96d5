//! SPANet scoring, the DDS-free part: the crop geometry (square crop around an item's box
//! with a margin, long side resized to the model input, letterboxed) with exact mapping
//! of points between image and crop, and the item's 3-D pose from depth and intrinsics
//! (orientation with x along the skewering axis projected on the table plane).
//!
//! The ONNX inference and the node shell come with the perception issue's SPANet part.

pub mod crop;
pub mod pose;
