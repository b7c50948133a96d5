//! The node's ROS 2 parameters and their conversion to a [`DetectorConfig`].

use std::path::PathBuf;

use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::{DetectorConfig, PostConfig};

/// Every parameter of the node.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("model_path", ParamValue::String("models/test_detector.onnx".into()), "the detector ONNX model (relative: to the current directory)"),
        ParamDecl::new("card_path", ParamValue::String(String::new()), "its model card (empty: the model path with .card.yaml for .onnx)"),
        ParamDecl::new("model_runtime", ParamValue::String(String::new()), "ONNX Runtime library file or directory (empty: ORT_DYLIB_PATH, then the onnxruntime wheel in .venv)"),
        ParamDecl::new("score_threshold", ParamValue::Double(0.3), "keep detections scoring at least this").range(0.0, 1.0).dynamic(),
        ParamDecl::new("nms_threshold", ParamValue::Double(0.3), "suppress boxes of a class overlapping a better one by more than this IoU").range(0.0, 1.0).dynamic(),
        ParamDecl::new("max_detections", ParamValue::Integer(50), "at most this many items per frame").range(1.0, 10000.0).dynamic(),
        ParamDecl::new("max_in_flight", ParamValue::Integer(0), "frames at most between this node's output and SPANet's scored items (0: no limit); frames that come while the chain is full are dropped, never queued").range(0.0, 16.0).dynamic(),
        ParamDecl::new("in_flight_timeout_s", ParamValue::Double(0.25), "a frame in flight without scored items after this long no longer counts (s)").range(0.01, 10.0).dynamic(),
        ParamDecl::new("threads", ParamValue::Integer(1), "ONNX Runtime intra-op threads (0: its default)").range(0.0, 64.0),
        ParamDecl::new("class_names", ParamValue::StringArray(Vec::new()), "replace the card's class names (same count; empty: the card's)"),
        ParamDecl::new("input_qos", ParamValue::String("sensor_data".into()), "QoS of /feeding/rgbd: sensor_data (best effort) or default (reliable)"),
    ]
}

/// A detector configuration from resolved parameters.
pub fn config(p: &Params) -> Result<DetectorConfig, feeding_node_shell::params::ParamError> {
    let non_empty = |s: String| (!s.is_empty()).then(|| PathBuf::from(s));
    Ok(DetectorConfig {
        model_path: PathBuf::from(p.string("model_path")?),
        card_path: non_empty(p.string("card_path")?),
        runtime_path: non_empty(p.string("model_runtime")?),
        post: PostConfig {
            score_threshold: p.f64("score_threshold")? as f32,
            nms_threshold: p.f64("nms_threshold")? as f32,
            max_detections: p.i64("max_detections")?.max(1) as usize,
        },
        threads: p.i64("threads")?.max(0) as usize,
        class_names: p.strings("class_names")?,
    })
}
