//! The camera node's ROS 2 parameters and the pairing settings they give.

use feeding_node_shell::params::ParamError;
use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::PairerConfig;

/// Every parameter of the node.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "sync_slop_ms",
            ParamValue::Double(0.0),
            "largest colour/depth stamp difference of a pair (0: exact)",
        )
        .range(0.0, 1000.0),
        ParamDecl::new(
            "queue_size",
            ParamValue::Integer(5),
            "unmatched images of each kind kept waiting for a partner",
        )
        .range(1.0, 100.0),
        ParamDecl::new(
            "max_rate_hz",
            ParamValue::Double(0.0),
            "publish at most this many frames per second (0: no limit)",
        )
        .range(0.0, 1000.0)
        .dynamic(),
        ParamDecl::new(
            "input_qos",
            ParamValue::String("sensor_data".into()),
            "QoS of the camera subscriptions: sensor_data or default",
        ),
        ParamDecl::new(
            "color_transport",
            ParamValue::String("raw".into()),
            "colour image_transport: raw, or compressed (<topic>/compressed, JPEG or PNG)",
        ),
        ParamDecl::new(
            "depth_transport",
            ParamValue::String("raw".into()),
            "depth image_transport: raw, or compressedDepth (<topic>/compressedDepth, 16-bit PNG)",
        ),
        ParamDecl::new(
            "input_timeout_s",
            ParamValue::Double(2.0),
            "an input quiet this long after it flowed is logged as stopped (0: not watched)",
        )
        .range(0.0, 3600.0),
    ]
}

/// image_transport's transports for colour and depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transports {
    /// Colour as `<topic>/compressed` (JPEG or PNG) instead of raw.
    pub color_compressed: bool,
    /// Depth as `<topic>/compressedDepth` instead of raw.
    pub depth_compressed: bool,
}

/// The transports from resolved parameters (`raw` / `compressed`, `raw` / `compressedDepth`).
pub fn transports(p: &Params) -> Result<Transports, ParamError> {
    let color = p.string("color_transport")?;
    let depth = p.string("depth_transport")?;
    let color_compressed = match color.as_str() {
        "raw" => false,
        "compressed" => true,
        _ => {
            return Err(ParamError::Invalid {
                name: "color_transport".into(),
                why: format!("{color:?} is not raw or compressed"),
            })
        }
    };
    let depth_compressed = match depth.as_str() {
        "raw" => false,
        "compressedDepth" => true,
        _ => {
            return Err(ParamError::Invalid {
                name: "depth_transport".into(),
                why: format!("{depth:?} is not raw or compressedDepth"),
            })
        }
    };
    Ok(Transports {
        color_compressed,
        depth_compressed,
    })
}

/// The pairing settings from resolved parameters.
pub fn pairer_config(p: &Params) -> Result<PairerConfig, ParamError> {
    Ok(PairerConfig {
        slop_ns: (p.f64("sync_slop_ms")? * 1e6) as i64,
        queue_size: p.i64("queue_size")? as usize,
        min_interval_ns: match p.f64("max_rate_hz")? {
            r if r > 0.0 => (1e9 / r) as i64,
            _ => 0,
        },
    })
}
