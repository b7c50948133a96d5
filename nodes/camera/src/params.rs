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
        .range(0.0, 1000.0),
        ParamDecl::new(
            "input_qos",
            ParamValue::String("sensor_data".into()),
            "QoS of the camera subscriptions: sensor_data or default",
        ),
    ]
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
