//! The node's ROS 2 parameters and their conversion to a [`SpanetConfig`].

use std::path::PathBuf;

use feeding_msgs::feeding::FoodItem;
use feeding_node_shell::params::ParamError;
use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::SpanetConfig;

/// Every parameter of the node.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new("model_path", ParamValue::String("models/spanet.onnx".into()), "the SPANet ONNX model (relative: to the current directory)"),
        ParamDecl::new("card_path", ParamValue::String(String::new()), "its model card (empty: the model path with .card.yaml for .onnx)"),
        ParamDecl::new("model_runtime", ParamValue::String(String::new()), "ONNX Runtime library file or directory (empty: ORT_DYLIB_PATH, then the onnxruntime wheel in .venv)"),
        ParamDecl::new("threads", ParamValue::Integer(1), "ONNX Runtime intra-op threads (0: its default)").range(0.0, 64.0),
        ParamDecl::new("unknown_environment", ParamValue::String("ISOLATED".into()), "environment assumed for UNKNOWN items: ISOLATED, WALL or STACK").choices(&["ISOLATED", "WALL", "STACK"]).dynamic(),
        ParamDecl::new("max_batch", ParamValue::Integer(16), "at most this many items in one inference (each power of two up to it is warmed up at start)").range(1.0, 64.0),
        ParamDecl::new("frame_queue", ParamValue::Integer(4), "RGB-D frames kept for matching by stamp").range(1.0, 64.0),
        ParamDecl::new("pending_items", ParamValue::Integer(8), "classified item arrays waiting for their frame").range(1.0, 256.0),
        ParamDecl::new("speculate", ParamValue::Bool(true), "run the model on the detections with each item's last environment while the classifier works; used when the classified items agree"),
        ParamDecl::new("shape_axis_min_elongation", ParamValue::Double(1.35), "the item's long axis measured in depth replaces SPANet's when its upper surface is at least this elongated (0: SPANet's always)").range(0.0, 100.0),
        ParamDecl::new("max_food_height_mm", ParamValue::Double(80.0), "depth readings higher than this above the table are an occluder (the forque in view), not food: the pose's depth and the shape axis skip them (mm)").range(1.0, 10000.0),
        ParamDecl::new("input_qos", ParamValue::String("sensor_data".into()), "QoS of /feeding/rgbd: sensor_data (best effort) or default (reliable); the item topic is always reliable"),
    ]
}

/// A configuration from resolved parameters.
pub fn config(p: &Params) -> Result<SpanetConfig, ParamError> {
    let non_empty = |s: String| (!s.is_empty()).then(|| PathBuf::from(s));
    let env = p.string("unknown_environment")?;
    let unknown_environment = match env.to_ascii_uppercase().as_str() {
        "ISOLATED" => FoodItem::ISOLATED,
        "WALL" => FoodItem::WALL,
        "STACK" => FoodItem::STACK,
        _ => {
            return Err(ParamError::Invalid {
                name: "unknown_environment".into(),
                why: format!("{env:?} is not ISOLATED, WALL or STACK"),
            })
        }
    };
    Ok(SpanetConfig {
        model_path: PathBuf::from(p.string("model_path")?),
        card_path: non_empty(p.string("card_path")?),
        runtime_path: non_empty(p.string("model_runtime")?),
        threads: p.i64("threads")?.max(0) as usize,
        unknown_environment,
        max_batch: p.i64("max_batch")?.max(1) as usize,
        shape_axis_min_elongation: p.f64("shape_axis_min_elongation")?,
        max_food_height_m: p.f64("max_food_height_mm")? / 1000.0,
    })
}
