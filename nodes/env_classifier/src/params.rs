//! The node's ROS 2 parameters: one per figure of [`Config`] (defaults are the reference
//! figures of `Config::default`) plus the node's own (queues, QoS), and the conversion from
//! resolved parameters to a [`Config`].

use feeding_node_shell::params::ParamError;
use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::{Config, ConfigError, HeightReference};

/// Parameters that do not make a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A parameter file or value the shell refuses.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Figures that cannot work together.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A value of the right type that means nothing here.
    #[error("parameter '{name}': {why}")]
    Value {
        /// Parameter.
        name: String,
        /// What is wrong.
        why: String,
    },
}

/// Parameters of the node that are not classifier figures.
pub const NODE_PARAMS: &[&str] = &[
    "frame_queue",
    "pending_detections",
    "input_qos",
    "frames_qos",
    "prepare_ahead",
    "max_in_flight",
    "in_flight_timeout_s",
    "opencv_threads",
];

/// Every parameter of the node, with the reference defaults.
pub fn decls() -> Vec<ParamDecl> {
    let c = Config::default();
    let d = |name, v: f64, desc, lo, hi| {
        ParamDecl::new(name, ParamValue::Double(v), desc)
            .range(lo, hi)
            .dynamic()
    };
    let i = |name, v: i64, desc, lo, hi| {
        ParamDecl::new(name, ParamValue::Integer(v), desc)
            .range(lo, hi)
            .dynamic()
    };
    // The classifier figures apply at once (a new classifier for the next frame); the
    // node's own queues and QoS are read at start only.
    let mut all = vec![
        d("hough_dp", c.hough_dp, "Hough accumulator resolution (inverse ratio)", 0.1, 10.0),
        d("hough_min_dist", c.hough_min_dist, "smallest distance between circle centres (px)", 1.0, 10000.0),
        d("hough_param1", c.hough_param1, "Hough Canny high threshold", 1.0, 1000.0),
        d("hough_param2", c.hough_param2, "Hough accumulator threshold", 1.0, 1000.0),
        i("plate_min_radius_px", i64::from(c.plate_min_radius_px), "smallest plate radius (px)", 1.0, 10000.0),
        i("plate_max_radius_px", i64::from(c.plate_max_radius_px), "largest plate radius (px)", 1.0, 10000.0),
        i("hough_blur_px", i64::from(c.hough_blur_px), "median blur before the Hough transform (odd px, 1: none)", 1.0, 31.0),
        i("max_plate_candidates", c.max_plate_candidates as i64, "circles tried, strongest first", 1.0, 100.0),
        d("plate_center_fraction", c.plate_center_fraction, "central disc (fraction of the radius) checked for consistent depth", 0.01, 1.0),
        d("plate_depth_iqr_mm", c.plate_depth_iqr_mm, "largest depth inter-quartile range in that disc (mm)", 0.0, 10000.0),
        d("rim_width_m", c.rim_width_m, "from the detected circle inwards to where the floor ends (m)", 0.0, 0.2),
        ParamDecl::new("refine_edges", ParamValue::Bool(c.refine_edges), "find the rim and the plate's outer edge from the radial depth profile").dynamic(),
        d("rim_rise_mm", c.rim_rise_mm, "rise above the floor that ends it (the rim, mm)", 0.0, 1000.0),
        d("table_step_mm", c.table_step_mm, "drop from the plate floor to the table (mm)", 0.0, 1000.0),
        d("table_ring_px", c.table_ring_px, "table ring width outside the plate (px)", 1.0, 1000.0),
        d("table_outlier_sigma", c.table_outlier_sigma, "plane fit outlier rejection (standard deviations)", 0.1, 10.0),
        i("table_fit_iterations", c.table_fit_iterations as i64, "plane fit rejection rounds", 0.0, 100.0),
        i("table_min_points", c.table_min_points as i64, "fewest ring pixels with depth", 3.0, 1e7),
        i("table_ring_stride", c.table_ring_stride as i64, "use every n-th ring pixel", 1.0, 16.0),
        d("max_food_height_mm", c.max_food_height_mm, "heights above this are an occluder, not food (mm)", 1.0, 10000.0),
        d("segment_height_mm", c.segment_height_mm, "item pixel: this far above the box border's median height (mm)", 0.0, 1000.0),
        d("segment_color_distance", c.segment_color_distance, "...or this far from its median colour (RGB distance)", 0.0, 442.0),
        i("min_item_pixels", c.min_item_pixels as i64, "fewer item pixels: the box's ellipse is the item", 0.0, 1e7),
        d("grow_m", c.grow_m, "outline grown by (m)", 0.0001, 1.0),
        d("ring_gap_px", c.ring_gap_px, "ring pixels this close to the item are left out (px)", 0.0, 100.0),
        i("sectors", c.sectors as i64, "angular sectors of the grown ring", 1.0, 360.0),
        d("occupied_height_mm", c.occupied_height_mm, "sector occupied above this median height (mm)", 0.0, 1000.0),
        d("occupied_pixel_fraction", c.occupied_pixel_fraction, "sector occupied when this fraction of its pixels is above that height (0.5: the median)", 0.0, 1.0),
        ParamDecl::new(
            "height_reference",
            ParamValue::String("table".into()),
            "sector heights measured from: table (reference) or plate (its floor)",
        ),
        d("plate_floor_quantile", c.plate_floor_quantile, "the plate's floor: this quantile of the heights of its surface outside the item boxes (0.5: the median)", 0.0, 1.0),
        d("plate_floor_disc", c.plate_floor_disc, "...within this fraction of the rim radius", 0.1, 1.0),
        i("min_sector_pixels", c.min_sector_pixels as i64, "fewest pixels with depth for a sector to count", 1.0, 1e6),
        d("near_rim_m", c.near_rim_m, "near the rim within this (m)", 0.0, 1.0),
        d("near_food_m", c.near_food_m, "near food when another centre is within this (m)", 0.0, 1.0),
        d("rim_stack_fraction", c.rim_stack_fraction, "near rim: STACK at or above this occupied fraction", 0.0, 1.0),
        d("isolated_fraction", c.isolated_fraction, "ISOLATED at or below this occupied fraction", 0.0, 1.0),
        d("isolated_near_food_fraction", c.isolated_near_food_fraction, "...at or below this when near food", 0.0, 1.0),
        d("stack_fraction", c.stack_fraction, "not near rim: STACK at or above this", 0.0, 1.0),
        i("smoothing_frames", c.smoothing_frames as i64, "majority vote over this many labels per item (1: none)", 1.0, 1000.0),
        i("forget_after_frames", c.forget_after_frames as i64, "forget an item id unseen this many frames", 1.0, 1e6),
        i("frame_queue", 5, "RGB-D frames kept for matching detections by stamp", 1.0, 100.0),
        i("pending_detections", 5, "detections kept waiting for their frame", 1.0, 100.0),
        ParamDecl::new(
            "prepare_ahead",
            ParamValue::Bool(true),
            "decode the newest frame and find its plate while waiting for its detections",
        ),
        i("max_in_flight", 1, "prepare ahead only while fewer classified frames than this await SPANet's scores (0: always)", 0.0, 100.0),
        d("in_flight_timeout_s", 0.25, "a classified frame not scored within this no longer counts (s)", 0.001, 60.0),
        i("opencv_threads", 1, "OpenCV worker threads (0: OpenCV's default, one per core)", 0.0, 64.0),
        ParamDecl::new(
            "input_qos",
            ParamValue::String("default".into()),
            "QoS of the detections: default (reliable) or sensor_data",
        ),
        ParamDecl::new(
            "frames_qos",
            ParamValue::String("sensor_data".into()),
            "QoS of /feeding/rgbd: sensor_data (best effort) or default (reliable)",
        ),
    ];
    for d in &mut all {
        d.dynamic &= !NODE_PARAMS.contains(&d.name);
    }
    all
}

/// The classifier figures from resolved parameters (checked).
pub fn config(p: &Params) -> Result<Config, ParamsError> {
    let value = |name: &str, v: i64| ParamsError::Value {
        name: name.to_owned(),
        why: format!("{v} is out of range"),
    };
    let u = |name: &str| -> Result<usize, ParamsError> {
        let v = p.i64(name)?;
        usize::try_from(v).map_err(|_| value(name, v))
    };
    let i32_ = |name: &str| -> Result<i32, ParamsError> {
        let v = p.i64(name)?;
        i32::try_from(v).map_err(|_| value(name, v))
    };
    let reference = p.string("height_reference")?;
    let cfg = Config {
        hough_dp: p.f64("hough_dp")?,
        hough_min_dist: p.f64("hough_min_dist")?,
        hough_param1: p.f64("hough_param1")?,
        hough_param2: p.f64("hough_param2")?,
        plate_min_radius_px: i32_("plate_min_radius_px")?,
        plate_max_radius_px: i32_("plate_max_radius_px")?,
        hough_blur_px: i32_("hough_blur_px")?,
        max_plate_candidates: u("max_plate_candidates")?,
        plate_center_fraction: p.f64("plate_center_fraction")?,
        plate_depth_iqr_mm: p.f64("plate_depth_iqr_mm")?,
        rim_width_m: p.f64("rim_width_m")?,
        refine_edges: p.bool("refine_edges")?,
        rim_rise_mm: p.f64("rim_rise_mm")?,
        table_step_mm: p.f64("table_step_mm")?,
        table_ring_px: p.f64("table_ring_px")?,
        table_outlier_sigma: p.f64("table_outlier_sigma")?,
        table_fit_iterations: u("table_fit_iterations")?,
        table_min_points: u("table_min_points")?,
        table_ring_stride: u("table_ring_stride")?,
        max_food_height_mm: p.f64("max_food_height_mm")?,
        segment_height_mm: p.f64("segment_height_mm")?,
        segment_color_distance: p.f64("segment_color_distance")?,
        min_item_pixels: u("min_item_pixels")?,
        grow_m: p.f64("grow_m")?,
        ring_gap_px: p.f64("ring_gap_px")?,
        sectors: u("sectors")?,
        occupied_height_mm: p.f64("occupied_height_mm")?,
        occupied_pixel_fraction: p.f64("occupied_pixel_fraction")?,
        height_reference: HeightReference::parse(&reference).ok_or_else(|| ParamsError::Value {
            name: "height_reference".into(),
            why: format!("{reference:?} is not table or plate"),
        })?,
        plate_floor_quantile: p.f64("plate_floor_quantile")?,
        plate_floor_disc: p.f64("plate_floor_disc")?,
        min_sector_pixels: u("min_sector_pixels")?,
        near_rim_m: p.f64("near_rim_m")?,
        near_food_m: p.f64("near_food_m")?,
        rim_stack_fraction: p.f64("rim_stack_fraction")?,
        isolated_fraction: p.f64("isolated_fraction")?,
        isolated_near_food_fraction: p.f64("isolated_near_food_fraction")?,
        stack_fraction: p.f64("stack_fraction")?,
        smoothing_frames: u("smoothing_frames")?,
        forget_after_frames: p.i64("forget_after_frames")?.max(1) as u64,
    };
    cfg.validate()?;
    Ok(cfg)
}

/// Resolves the parameters of node `env_classifier` from parameter files (as the node
/// would, without starting it): for tools and tests.
pub fn config_from_files(files: &[std::path::PathBuf]) -> Result<Config, ParamsError> {
    let p = Params::resolve("/", "env_classifier", &decls(), files, &[])?;
    config(&p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference_config() {
        let p = Params::resolve("/", "env_classifier", &decls(), &[], &[]).unwrap();
        assert_eq!(config(&p).unwrap(), Config::default());
    }
}
