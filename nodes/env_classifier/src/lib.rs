//! The environment classifier's logic, free of DDS (DESIGN.md §1 step 3): find the plate
//! with a Hough circle, fit the table plane from the depth in a ring outside it, turn depth
//! into a height map, segment each detected item inside its box, grow its outline, split
//! the grown ring into angular sectors and label the item ISOLATED, WALL or STACK from the
//! fraction of occupied sectors; then smooth per item id over recent frames.
//!
//! [`classify_frame`] is one frame, stateless; [`EnvClassifier`] adds the smoothing.
//! [`Config::default`] holds the reference figures of the lab's code (DESIGN.md);
//! `config/env_classifier.yaml` holds the figures tuned on the simulator, with the reasons.

pub mod frame;
pub mod params;
pub mod plane;
pub mod queue;
pub mod smoothing;

use feeding_msgs::feeding::{FoodItem, FoodItemArray, Plate, RgbdFrame};
use opencv::core::{Mat, Vec3f, Vector};
use opencv::prelude::*;

pub use frame::{FrameError, FrameView};
pub use plane::{fit_plane, fit_plane_robust, Plane, PlaneFit};
pub use smoothing::Smoother;

/// Which surface sector heights are measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeightReference {
    /// The fitted table plane (the reference code).
    Table,
    /// The plate's floor: the median height of the plate's free surface above the table.
    Plate,
}

impl HeightReference {
    /// `table` or `plate`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "table" => Some(Self::Table),
            "plate" => Some(Self::Plate),
            _ => None,
        }
    }
}

/// Every figure of the classifier. [`Config::default`] is the lab code's reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Hough accumulator resolution (inverse ratio), reference 1.5.
    pub hough_dp: f64,
    /// Smallest distance between circle centres (px), reference 100.
    pub hough_min_dist: f64,
    /// Canny high threshold, reference 100.
    pub hough_param1: f64,
    /// Accumulator threshold, reference 70.
    pub hough_param2: f64,
    /// Smallest plate radius (px), reference 100.
    pub plate_min_radius_px: i32,
    /// Largest plate radius (px), reference 150.
    pub plate_max_radius_px: i32,
    /// Median blur of the grey image before the Hough transform (odd px; 1 = none).
    pub hough_blur_px: i32,
    /// Circles tried, strongest first.
    pub max_plate_candidates: usize,
    /// The central disc (fraction of the radius) whose depth must be consistent.
    pub plate_center_fraction: f64,
    /// Largest inter-quartile range of depth in that disc (mm) for a plate.
    pub plate_depth_iqr_mm: f64,
    /// From the detected circle inwards to the inner edge of the rim, where the floor
    /// ends (m); 0 when the circle found is the rim itself. Unused with `refine_edges`.
    pub rim_width_m: f64,
    /// Find the rim and the plate's outer edge from the radial depth profile around the
    /// circle's centre (the Hough circle may be either edge of the rim): the floor ends
    /// where the depth rises `rim_rise_mm` above the floor's, the table begins where it
    /// falls `table_step_mm` below it. Off in the reference (the circle is both).
    pub refine_edges: bool,
    /// Rise of the rim above the floor that ends the floor (mm).
    pub rim_rise_mm: f64,
    /// Drop from the plate floor to the table (mm).
    pub table_step_mm: f64,
    /// Table ring width outside the circle (px), reference 50.
    pub table_ring_px: f64,
    /// Outlier rejection of the plane fit (standard deviations), reference 2.
    pub table_outlier_sigma: f64,
    /// Rejection rounds of the plane fit.
    pub table_fit_iterations: usize,
    /// Fewest ring pixels with depth for a plane fit.
    pub table_min_points: usize,
    /// Take every n-th pixel of the ring (speed).
    pub table_ring_stride: usize,
    /// Heights above this (mm) are an occluder (the fork, a hand), not food: no data.
    pub max_food_height_mm: f64,
    /// An item pixel: height above the box border's median by more than this (mm).
    pub segment_height_mm: f64,
    /// ...or a colour this far (RGB distance, 0..441) from the box border's median colour.
    pub segment_color_distance: f64,
    /// Fewer item pixels than this: the inscribed ellipse of the box is the item.
    pub min_item_pixels: usize,
    /// Outline grown by (m), reference 0.015.
    pub grow_m: f64,
    /// Ring pixels closer than this to the item (px) are left out (edge pixels that mix
    /// item and surroundings).
    pub ring_gap_px: f64,
    /// Angular sectors of the grown ring, reference 15.
    pub sectors: usize,
    /// Sector occupied when its median height is above this (mm), reference 17.
    pub occupied_height_mm: f64,
    /// Occupied when at least this fraction of a sector's pixels is above that height;
    /// 0.5 is the reference's "median height above".
    pub occupied_pixel_fraction: f64,
    /// What that height is measured from, reference the table.
    pub height_reference: HeightReference,
    /// The plate's floor ([`HeightReference::Plate`]) is this quantile of the heights of
    /// its surface outside every item box; 0.5 (the median) when the floor is most of that
    /// surface. A lettuce base covers most of it, and the floor shows only in gaps: a low
    /// quantile finds it there (nothing on a plate lies below its floor).
    pub plate_floor_quantile: f64,
    /// ...taken within this fraction of the rim radius.
    pub plate_floor_disc: f64,
    /// Fewest pixels with data for a sector to count.
    pub min_sector_pixels: usize,
    /// Near the rim when an item pixel is within this of the rim (m), reference 0.01.
    pub near_rim_m: f64,
    /// Near food when another item's centre is within this (m), reference 0.06.
    pub near_food_m: f64,
    /// Near the rim: STACK at or above this occupied fraction, reference 0.3.
    pub rim_stack_fraction: f64,
    /// Not near the rim: ISOLATED at or below this, reference 0.15.
    pub isolated_fraction: f64,
    /// ...at or below this when near food, reference 0.1.
    pub isolated_near_food_fraction: f64,
    /// Not near the rim: STACK at or above this, reference 0.5.
    pub stack_fraction: f64,
    /// Majority vote over this many recent labels per item (1: none).
    pub smoothing_frames: usize,
    /// Forget an item id not seen for this many frames.
    pub forget_after_frames: u64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            hough_dp: 1.5,
            hough_min_dist: 100.0,
            hough_param1: 100.0,
            hough_param2: 70.0,
            plate_min_radius_px: 100,
            plate_max_radius_px: 150,
            hough_blur_px: 5,
            max_plate_candidates: 5,
            plate_center_fraction: 0.5,
            plate_depth_iqr_mm: 25.0,
            rim_width_m: 0.0,
            refine_edges: false,
            rim_rise_mm: 4.0,
            table_step_mm: 4.0,
            table_ring_px: 50.0,
            table_outlier_sigma: 2.0,
            table_fit_iterations: 5,
            table_min_points: 200,
            table_ring_stride: 2,
            max_food_height_mm: 80.0,
            segment_height_mm: 3.0,
            segment_color_distance: 60.0,
            min_item_pixels: 12,
            grow_m: 0.015,
            ring_gap_px: 0.0,
            sectors: 15,
            occupied_height_mm: 17.0,
            occupied_pixel_fraction: 0.5,
            height_reference: HeightReference::Table,
            plate_floor_quantile: 0.5,
            plate_floor_disc: 0.9,
            min_sector_pixels: 3,
            near_rim_m: 0.01,
            near_food_m: 0.06,
            rim_stack_fraction: 0.3,
            isolated_fraction: 0.15,
            isolated_near_food_fraction: 0.1,
            stack_fraction: 0.5,
            smoothing_frames: 5,
            forget_after_frames: 30,
        }
    }
}

/// A configuration that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("env classifier parameter {name}: {why}")]
pub struct ConfigError {
    /// The parameter.
    pub name: &'static str,
    /// What is wrong.
    pub why: String,
}

impl Config {
    /// Checks every figure; the first bad one is named.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |name, why: &str| {
            Err(ConfigError {
                name,
                why: why.to_owned(),
            })
        };
        let pos = [
            ("hough_dp", self.hough_dp),
            ("hough_min_dist", self.hough_min_dist),
            ("hough_param1", self.hough_param1),
            ("hough_param2", self.hough_param2),
            ("plate_center_fraction", self.plate_center_fraction),
            ("table_ring_px", self.table_ring_px),
            ("table_outlier_sigma", self.table_outlier_sigma),
            ("max_food_height_mm", self.max_food_height_mm),
            ("grow_m", self.grow_m),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, &format!("must be a positive number, got {v}"));
            }
        }
        let non_neg = [
            ("plate_depth_iqr_mm", self.plate_depth_iqr_mm),
            ("rim_width_m", self.rim_width_m),
            ("rim_rise_mm", self.rim_rise_mm),
            ("table_step_mm", self.table_step_mm),
            ("segment_height_mm", self.segment_height_mm),
            ("segment_color_distance", self.segment_color_distance),
            ("ring_gap_px", self.ring_gap_px),
            ("occupied_height_mm", self.occupied_height_mm),
            ("near_rim_m", self.near_rim_m),
            ("near_food_m", self.near_food_m),
        ];
        for (name, v) in non_neg {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, &format!("must be a number >= 0, got {v}"));
            }
        }
        let fractions = [
            ("rim_stack_fraction", self.rim_stack_fraction),
            ("isolated_fraction", self.isolated_fraction),
            (
                "isolated_near_food_fraction",
                self.isolated_near_food_fraction,
            ),
            ("stack_fraction", self.stack_fraction),
            ("occupied_pixel_fraction", self.occupied_pixel_fraction),
            ("plate_floor_quantile", self.plate_floor_quantile),
            ("plate_floor_disc", self.plate_floor_disc),
        ];
        for (name, v) in fractions {
            if !(0.0..=1.0).contains(&v) {
                return bad(name, &format!("must be a fraction in 0..1, got {v}"));
            }
        }
        if self.plate_min_radius_px < 1 || self.plate_max_radius_px < self.plate_min_radius_px {
            return bad(
                "plate_max_radius_px",
                &format!(
                    "radius range {}..{} px is empty",
                    self.plate_min_radius_px, self.plate_max_radius_px
                ),
            );
        }
        if self.hough_blur_px < 1 || self.hough_blur_px % 2 == 0 {
            return bad("hough_blur_px", "must be an odd number >= 1");
        }
        if self.sectors == 0 || self.sectors > 360 {
            return bad("sectors", "must be 1..360");
        }
        if self.max_plate_candidates == 0 {
            return bad("max_plate_candidates", "must be >= 1");
        }
        if self.table_ring_stride == 0 {
            return bad("table_ring_stride", "must be >= 1");
        }
        if self.isolated_fraction >= self.stack_fraction {
            return bad(
                "isolated_fraction",
                "must be below stack_fraction (otherwise no item is WALL)",
            );
        }
        Ok(())
    }
}

/// Why no plate was found (every item is then UNKNOWN).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoPlate {
    /// The Hough transform found no circle in the radius range.
    #[error("no circle of radius {min}..{max} px in the colour image")]
    NoCircle {
        /// Smallest radius searched.
        min: i32,
        /// Largest radius searched.
        max: i32,
    },
    /// Circles were found, none with consistent depth at its centre.
    #[error("{circles} circle(s) found, none with consistent depth at the centre (best inter-quartile range {best_iqr_mm:.1} mm, {best_valid:.0}% of pixels with depth)")]
    InconsistentDepth {
        /// Circles tried.
        circles: usize,
        /// Smallest depth spread seen (mm).
        best_iqr_mm: f64,
        /// Share of the centre with depth for that circle (%).
        best_valid: f64,
    },
    /// Too few table pixels with depth around the plate.
    #[error("table ring around the plate has {points} pixels with depth (need {need})")]
    TableRing {
        /// Pixels with depth.
        points: usize,
        /// Needed.
        need: usize,
    },
    /// The ring's depth does not make a plane.
    #[error("table plane fit failed")]
    PlaneFit,
    /// The OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(String),
}

/// One sector of an item's grown ring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sector {
    /// The ring reaches the plate rim here.
    pub touches_rim: bool,
    /// Median height of its ring pixels (mm above the reference; NaN: no data).
    pub median_height_mm: f64,
    /// Counted as occupied.
    pub occupied: bool,
    /// Has enough data to count at all.
    pub counted: bool,
}

/// What the classifier found out about one item.
#[derive(Debug, Clone, PartialEq)]
pub struct ItemReport {
    /// Item id.
    pub id: String,
    /// The label of this frame (before smoothing).
    pub raw: u8,
    /// After smoothing.
    pub smoothed: u8,
    /// An item pixel is within `near_rim_m` of the rim.
    pub near_rim: bool,
    /// Another item's centre is within `near_food_m`.
    pub near_food: bool,
    /// Occupied sectors / sectors with data.
    pub occupied_fraction: f64,
    /// Item pixels found (0 when the box fallback was used).
    pub item_pixels: usize,
    /// The sectors.
    pub sectors: Vec<Sector>,
    /// Why the item is UNKNOWN, if it is.
    pub unknown_reason: Option<String>,
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Classification {
    /// The items with `environment` set and the plate filled.
    pub items: FoodItemArray,
    /// Per item, in the order of `items.items`.
    pub reports: Vec<ItemReport>,
    /// Set when no plate was found.
    pub no_plate: Option<NoPlate>,
}

/// The plate as found: circle, table plane and derived figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateFound {
    /// Centre column (px).
    pub u: f64,
    /// Centre row (px).
    pub v: f64,
    /// Radius of the detected circle (px).
    pub radius_px: f64,
    /// Radius where the floor ends and the rim begins (px).
    pub rim_px: f64,
    /// Median depth of the plate centre (m).
    pub depth_m: f64,
    /// Table plane.
    pub plane: PlaneFit,
}

/// Input items with every environment UNKNOWN and no plate (for frames that cannot be
/// classified).
pub fn all_unknown(items: &FoodItemArray) -> FoodItemArray {
    let mut out = items.clone();
    for it in &mut out.items {
        it.environment = FoodItem::UNKNOWN;
    }
    out.plate = Plate::default();
    out
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let k = k.min(v.len() - 1);
    let (_, x, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *x
}

fn median(v: &mut [f64]) -> f64 {
    percentile(v, 0.5)
}

/// Finds the plate circle and the table plane.
pub fn find_plate(view: &FrameView, cfg: &Config) -> Result<PlateFound, NoPlate> {
    let cv = |e: opencv::Error| NoPlate::OpenCv(e.to_string());
    let (w, h) = (view.width, view.height);
    // The grey image borrowed, not copied.
    let gray = Mat::new_rows_cols_with_data(h as i32, w as i32, &view.gray).map_err(cv)?;
    let mut circles = Vector::<Vec3f>::new();
    fn hough(
        src: &impl opencv::core::ToInputArray,
        out: &mut Vector<Vec3f>,
        cfg: &Config,
    ) -> opencv::Result<()> {
        opencv::imgproc::hough_circles(
            src,
            out,
            opencv::imgproc::HOUGH_GRADIENT,
            cfg.hough_dp,
            cfg.hough_min_dist,
            cfg.hough_param1,
            cfg.hough_param2,
            cfg.plate_min_radius_px,
            cfg.plate_max_radius_px,
        )
    }
    if cfg.hough_blur_px > 1 {
        let mut blurred = Mat::default();
        opencv::imgproc::median_blur(&gray, &mut blurred, cfg.hough_blur_px).map_err(cv)?;
        hough(&blurred, &mut circles, cfg).map_err(cv)?;
    } else {
        hough(&gray, &mut circles, cfg).map_err(cv)?;
    }
    if circles.is_empty() {
        return Err(NoPlate::NoCircle {
            min: cfg.plate_min_radius_px,
            max: cfg.plate_max_radius_px,
        });
    }
    let mut best: Option<(f64, f64)> = None;
    let mut chosen = None;
    for c in circles.iter().take(cfg.max_plate_candidates) {
        let (cu, cvv, r) = (f64::from(c[0]), f64::from(c[1]), f64::from(c[2]));
        let rc = r * cfg.plate_center_fraction;
        let mut depths = Vec::new();
        let mut total = 0usize;
        for_disc_pixels(cu, cvv, rc, w, h, 2, |u, v| {
            total += 1;
            let d = view.depth_mm(u, v);
            if d.is_finite() {
                depths.push(f64::from(d));
            }
        });
        let valid = depths.len() as f64 / total.max(1) as f64;
        let iqr = if depths.len() >= 8 {
            percentile(&mut depths, 0.75) - percentile(&mut depths, 0.25)
        } else {
            f64::INFINITY
        };
        if best.is_none_or(|(b, _)| iqr < b) {
            best = Some((iqr, valid * 100.0));
        }
        if valid >= 0.3 && iqr <= cfg.plate_depth_iqr_mm {
            chosen = Some((cu, cvv, r, median(&mut depths) / 1000.0));
            break;
        }
    }
    let Some((cu, cvv, r, depth_m)) = chosen else {
        let (best_iqr_mm, best_valid) = best.unwrap_or((f64::INFINITY, 0.0));
        return Err(NoPlate::InconsistentDepth {
            circles: circles.len(),
            best_iqr_mm,
            best_valid,
        });
    };
    let (rim_px, r) = if cfg.refine_edges {
        refine_edges(view, cfg, cu, cvv, r, depth_m * 1000.0)
    } else {
        (
            (r - cfg.rim_width_m * view.fx / depth_m.max(1e-3)).max(1.0),
            r,
        )
    };
    // The table ring r..r+ring outside the circle.
    let stride = cfg.table_ring_stride;
    let mut pts = Vec::new();
    let r_out = r + cfg.table_ring_px;
    for_disc_pixels(cu, cvv, r_out, w, h, stride, |u, v| {
        let d2 = (u as f64 - cu).powi(2) + (v as f64 - cvv).powi(2);
        if d2 < r * r {
            return;
        }
        let d = view.depth_mm(u, v);
        if d.is_finite() {
            pts.push((u as f64, v as f64, f64::from(d) / 1000.0));
        }
    });
    let need = (cfg.table_min_points / (stride * stride)).max(3);
    if pts.len() < need {
        return Err(NoPlate::TableRing {
            points: pts.len(),
            need,
        });
    }
    let plane = fit_plane_robust(
        &pts,
        cfg.table_outlier_sigma,
        cfg.table_fit_iterations,
        need,
    )
    .ok_or(NoPlate::PlaneFit)?;
    Ok(PlateFound {
        u: cu,
        v: cvv,
        radius_px: r,
        rim_px,
        depth_m,
        plane,
    })
}

/// Median depth (mm) on the circle of radius `r` around (cu, cv), 180 samples; NaN when
/// fewer than a quarter have depth (off the image, occluded).
fn ring_median(view: &FrameView, cu: f64, cv: f64, r: f64) -> f64 {
    let mut ds = Vec::with_capacity(180);
    for k in 0..180 {
        let a = k as f64 * std::f64::consts::TAU / 180.0;
        let (u, v) = (cu + r * a.cos(), cv + r * a.sin());
        if u < 0.0 || v < 0.0 || u >= view.width as f64 || v >= view.height as f64 {
            continue;
        }
        let d = view.depth_mm(u as usize, v as usize);
        if d.is_finite() {
            ds.push(f64::from(d));
        }
    }
    if ds.len() < 45 {
        return f64::NAN;
    }
    median(&mut ds)
}

/// (rim radius, outer radius) in px from the radial depth profile: walking out from half
/// the circle's radius, the floor ends where the depth rises above the floor's (the rim)
/// and the plate ends where the depth falls below it (the table). Where the profile says
/// nothing (no depth), the circle stands for both.
fn refine_edges(
    view: &FrameView,
    cfg: &Config,
    cu: f64,
    cv: f64,
    r: f64,
    floor_mm: f64,
) -> (f64, f64) {
    let mut rim = None;
    let mut outer = None;
    let mut rr = r * 0.5;
    while rr <= r * 1.6 {
        let d = ring_median(view, cu, cv, rr);
        if d.is_finite() {
            if rim.is_none() && (d < floor_mm - cfg.rim_rise_mm || d > floor_mm + cfg.table_step_mm)
            {
                rim = Some(rr);
            }
            if d > floor_mm + cfg.table_step_mm {
                outer = Some(rr);
                break;
            }
        }
        rr += 1.0;
    }
    let outer = outer.unwrap_or(r);
    (rim.unwrap_or(outer).min(outer), outer)
}

/// Calls `f(u, v)` for the pixels of the disc (centre, radius) inside the image, every
/// `stride`-th row/column, row by row (plain loops: this runs over most of the plate on
/// every frame).
fn for_disc_pixels(
    cu: f64,
    cv: f64,
    r: f64,
    w: usize,
    h: usize,
    stride: usize,
    mut f: impl FnMut(usize, usize),
) {
    let stride = stride.max(1);
    if w == 0 || h == 0 {
        return;
    }
    let v0 = (cv - r).floor().max(0.0) as usize;
    let v1 = ((cv + r).ceil().max(0.0) as usize).min(h - 1);
    let u0 = (cu - r).floor().max(0.0) as usize;
    let u1 = ((cu + r).ceil().max(0.0) as usize).min(w - 1);
    if v0 > v1 || u0 > u1 {
        return;
    }
    let r2 = r * r;
    for v in (v0..=v1).step_by(stride) {
        let dv2 = (v as f64 - cv).powi(2);
        for u in (u0..=u1).step_by(stride) {
            if (u as f64 - cu).powi(2) + dv2 <= r2 {
                f(u, v);
            }
        }
    }
}

/// Height above the table plane (mm) at one pixel; NaN where there is no depth.
#[inline]
pub fn height_at(view: &FrameView, plane: &Plane, u: usize, v: usize) -> f32 {
    let d = view.depth_mm(u, v);
    if d.is_finite() {
        let t = plane.depth_at(u as f64, v as f64) * 1000.0;
        (t - f64::from(d)) as f32
    } else {
        f32::NAN
    }
}

/// Height above the table plane (mm) at every pixel; NaN where there is no depth.
/// The classifier itself reads heights only where it looks ([`height_at`]): the plate's
/// floor and each item's window.
pub fn height_map(view: &FrameView, plane: &Plane) -> Vec<f32> {
    let mut out = Vec::with_capacity(view.width * view.height);
    for v in 0..view.height {
        for u in 0..view.width {
            out.push(height_at(view, plane, u, v));
        }
    }
    out
}

/// A decoded frame and what the classifier finds in it before it sees the items: the
/// plate and the table plane (or why there is none). The node makes this as soon as a
/// frame arrives, while the detector is still working on the same frame.
#[derive(Debug, Clone)]
pub struct PreparedFrame {
    /// The decoded frame.
    pub view: FrameView,
    /// The plate, or why none was found.
    pub plate: Result<PlateFound, NoPlate>,
}

/// Decodes a frame and finds its plate ([`PreparedFrame`]).
pub fn prepare_frame(cfg: &Config, frame: &RgbdFrame) -> Result<PreparedFrame, FrameError> {
    Ok(prepare_view(cfg, FrameView::from_frame(frame)?))
}

/// Finds the plate of a decoded frame ([`PreparedFrame`]).
pub fn prepare_view(cfg: &Config, view: FrameView) -> PreparedFrame {
    let plate = find_plate(&view, cfg);
    PreparedFrame { view, plate }
}

/// Classifies one frame (no smoothing: `smoothed` equals `raw`). Errors only when the frame
/// itself cannot be read; a frame without a plate gives UNKNOWN items and `no_plate`.
pub fn classify_frame(
    cfg: &Config,
    frame: &RgbdFrame,
    items: &FoodItemArray,
) -> Result<Classification, FrameError> {
    Ok(classify_prepared(cfg, &prepare_frame(cfg, frame)?, items))
}

/// [`classify_frame`] on a decoded frame.
pub fn classify_view(cfg: &Config, view: &FrameView, items: &FoodItemArray) -> Classification {
    classify_with_plate(cfg, view, find_plate(view, cfg).as_ref(), items)
}

/// [`classify_frame`] on a prepared frame: only the per-item work is left.
pub fn classify_prepared(
    cfg: &Config,
    prepared: &PreparedFrame,
    items: &FoodItemArray,
) -> Classification {
    classify_with_plate(cfg, &prepared.view, prepared.plate.as_ref(), items)
}

fn classify_with_plate(
    cfg: &Config,
    view: &FrameView,
    plate: Result<&PlateFound, &NoPlate>,
    items: &FoodItemArray,
) -> Classification {
    let plate = match plate {
        Ok(p) => *p,
        Err(reason) => {
            let out = all_unknown(items);
            let reports = out
                .items
                .iter()
                .map(|it| unknown_report(&it.id, &format!("no plate: {reason}")))
                .collect();
            return Classification {
                items: out,
                reports,
                no_plate: Some(reason.clone()),
            };
        }
    };
    let plane = plate.plane.plane;
    let floor = plate_floor_height(view, cfg, &plane, &plate, items);
    let reference = match cfg.height_reference {
        HeightReference::Table => 0.0,
        HeightReference::Plate => floor,
    };
    let ctx = Ctx {
        cfg,
        view,
        plane,
        plate: &plate,
        floor,
        reference,
    };
    // Segment every item first: near-food needs every centre.
    let segs: Vec<Result<Segment, String>> = items.items.iter().map(|it| ctx.segment(it)).collect();
    let mut out = items.clone();
    let mut reports = Vec::with_capacity(items.items.len());
    for (i, it) in out.items.iter_mut().enumerate() {
        let report = match &segs[i] {
            Err(why) => unknown_report(&it.id, why),
            Ok(seg) => {
                let near_food = segs.iter().enumerate().any(|(j, o)| match o {
                    Ok(o) if j != i => {
                        let d = ((o.centre_m.0 - seg.centre_m.0).powi(2)
                            + (o.centre_m.1 - seg.centre_m.1).powi(2))
                        .sqrt();
                        d <= cfg.near_food_m
                    }
                    _ => false,
                });
                ctx.label(&it.id, seg, near_food)
            }
        };
        it.environment = report.raw;
        reports.push(report);
    }
    out.plate = Plate {
        found: true,
        center_u: plate.u as f32,
        center_v: plate.v as f32,
        radius_px: plate.radius_px as f32,
        table_plane: [
            plate.plane.plane.a as f32,
            plate.plane.plane.b as f32,
            plate.plane.plane.c as f32,
        ],
    };
    Classification {
        items: out,
        reports,
        no_plate: None,
    }
}

fn unknown_report(id: &str, why: &str) -> ItemReport {
    ItemReport {
        id: id.to_owned(),
        raw: FoodItem::UNKNOWN,
        smoothed: FoodItem::UNKNOWN,
        near_rim: false,
        near_food: false,
        occupied_fraction: f64::NAN,
        item_pixels: 0,
        sectors: Vec::new(),
        unknown_reason: Some(why.to_owned()),
    }
}

/// Height (mm above the table) of the plate's floor: `plate_floor_quantile` of its
/// surface outside every item box.
fn plate_floor_height(
    view: &FrameView,
    cfg: &Config,
    plane: &Plane,
    plate: &PlateFound,
    items: &FoodItemArray,
) -> f64 {
    let boxes: Vec<(u32, u32, u32, u32)> = items
        .items
        .iter()
        .map(|it| {
            let b = &it.bbox;
            (
                b.x_offset,
                b.y_offset,
                b.x_offset.saturating_add(b.width),
                b.y_offset.saturating_add(b.height),
            )
        })
        .collect();
    let mut hs = Vec::new();
    let r = plate.rim_px * cfg.plate_floor_disc;
    for_disc_pixels(plate.u, plate.v, r, view.width, view.height, 2, |u, v| {
        let (uu, vv) = (u as u32, v as u32);
        if boxes
            .iter()
            .any(|b| uu >= b.0 && uu < b.2 && vv >= b.1 && vv < b.3)
        {
            return;
        }
        let hh = height_at(view, plane, u, v);
        if hh.is_finite() {
            hs.push(f64::from(hh));
        }
    });
    if hs.len() < 50 {
        // The boxes cover the plate: take the whole floor (items are a minority of it).
        hs.clear();
        for_disc_pixels(plate.u, plate.v, r, view.width, view.height, 2, |u, v| {
            let hh = height_at(view, plane, u, v);
            if hh.is_finite() {
                hs.push(f64::from(hh));
            }
        });
    }
    let m = percentile(&mut hs, cfg.plate_floor_quantile);
    if m.is_finite() {
        m
    } else {
        0.0
    }
}

struct Ctx<'a> {
    cfg: &'a Config,
    view: &'a FrameView,
    plane: Plane,
    plate: &'a PlateFound,
    floor: f64,
    reference: f64,
}

/// An item's pixels in a padded window of the image.
struct Segment {
    /// Window origin and size (image px).
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    /// 1 for item pixels, row-major over the window.
    mask: Vec<u8>,
    pixels: usize,
    centroid: (f64, f64),
    centre_m: (f64, f64),
    /// Metres per pixel at the item.
    m_per_px: f64,
    grow_px: f64,
}

impl Ctx<'_> {
    fn height(&self, u: usize, v: usize) -> f64 {
        let h = f64::from(height_at(self.view, &self.plane, u, v)) - self.floor;
        if h.is_finite() && h <= self.cfg.max_food_height_mm {
            h
        } else {
            f64::NAN
        }
    }

    fn inside_rim(&self, u: usize, v: usize) -> bool {
        let d2 = (u as f64 - self.plate.u).powi(2) + (v as f64 - self.plate.v).powi(2);
        d2 < self.plate.rim_px * self.plate.rim_px
    }

    fn segment(&self, it: &FoodItem) -> Result<Segment, String> {
        let (w, h) = (self.view.width, self.view.height);
        let b = &it.bbox;
        let bx0 = b.x_offset as usize;
        let by0 = b.y_offset as usize;
        let bx1 = (b.x_offset as usize)
            .saturating_add(b.width as usize)
            .min(w);
        let by1 = (b.y_offset as usize)
            .saturating_add(b.height as usize)
            .min(h);
        if bx0 >= bx1 || by0 >= by1 {
            return Err(format!(
                "box ({}, {}, {}x{}) is empty or outside the {w}x{h} image",
                b.x_offset, b.y_offset, b.width, b.height
            ));
        }
        // Depth at the item: the median of the box (the plate's if the box has none).
        let mut ds: Vec<f64> = Vec::with_capacity((by1 - by0) * (bx1 - bx0));
        for v in by0..by1 {
            for d in &self.view.depth[v * w + bx0..v * w + bx1] {
                if d.is_finite() {
                    ds.push(f64::from(*d));
                }
            }
        }
        let z = match median(&mut ds) {
            d if d.is_finite() && d > 0.0 => d / 1000.0,
            _ => self.plate.depth_m,
        };
        let m_per_px = z / self.view.fx;
        let grow_px = self.cfg.grow_m / m_per_px;
        // The box border: its median height and colour are the item's surroundings.
        let mut border_h = Vec::new();
        let mut border_c: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for v in by0..by1 {
            for u in bx0..bx1 {
                let edge = v < by0 + 2 || v + 2 >= by1 || u < bx0 + 2 || u + 2 >= bx1;
                if !edge {
                    continue;
                }
                let hh = self.height(u, v);
                if hh.is_finite() {
                    border_h.push(hh);
                }
                let c = self.view.rgb(u, v);
                for k in 0..3 {
                    border_c[k].push(f64::from(c[k]));
                }
            }
        }
        let base = match median(&mut border_h) {
            m if m.is_finite() => m,
            _ => 0.0,
        };
        let bc = [
            median(&mut border_c[0]),
            median(&mut border_c[1]),
            median(&mut border_c[2]),
        ];
        // Window = box padded by the grown ring.
        let pad = (grow_px.ceil() as usize) + 2;
        let x0 = bx0.saturating_sub(pad);
        let y0 = by0.saturating_sub(pad);
        let x1 = (bx1 + pad).min(w);
        let y1 = (by1 + pad).min(h);
        let (ww, wh) = (x1 - x0, y1 - y0);
        let mut mask = vec![0u8; ww * wh];
        for v in by0..by1 {
            for u in bx0..bx1 {
                if !self.inside_rim(u, v) {
                    continue;
                }
                let hh = self.height(u, v);
                let by_height = hh.is_finite() && hh > base + self.cfg.segment_height_mm;
                let c = self.view.rgb(u, v);
                let dc = ((f64::from(c[0]) - bc[0]).powi(2)
                    + (f64::from(c[1]) - bc[1]).powi(2)
                    + (f64::from(c[2]) - bc[2]).powi(2))
                .sqrt();
                let by_colour = dc > self.cfg.segment_color_distance;
                if by_height || by_colour {
                    mask[(v - y0) * ww + (u - x0)] = 1;
                }
            }
        }
        let mut mask = largest_component(&open3(&mask, ww, wh), ww, wh);
        let mut pixels = mask.iter().filter(|m| **m != 0).count();
        if pixels < self.cfg.min_item_pixels {
            // The box's inscribed ellipse stands in for the item.
            mask.iter_mut().for_each(|m| *m = 0);
            let (cu, cv) = ((bx0 + bx1) as f64 / 2.0, (by0 + by1) as f64 / 2.0);
            let (ru, rv) = (
                ((bx1 - bx0) as f64 / 2.0).max(0.5),
                ((by1 - by0) as f64 / 2.0).max(0.5),
            );
            for v in by0..by1 {
                for u in bx0..bx1 {
                    let e =
                        ((u as f64 + 0.5 - cu) / ru).powi(2) + ((v as f64 + 0.5 - cv) / rv).powi(2);
                    if e <= 1.0 {
                        mask[(v - y0) * ww + (u - x0)] = 1;
                    }
                }
            }
            pixels = 0;
        }
        let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
        for (k, m) in mask.iter().enumerate() {
            if *m != 0 {
                su += (x0 + k % ww) as f64;
                sv += (y0 + k / ww) as f64;
                n += 1.0;
            }
        }
        if n == 0.0 {
            return Err("no item pixels in the box".into());
        }
        let centroid = (su / n, sv / n);
        let centre_m = (
            (centroid.0 - self.view.cx) * m_per_px,
            (centroid.1 - self.view.cy) * m_per_px,
        );
        Ok(Segment {
            x0,
            y0,
            w: ww,
            h: wh,
            mask,
            pixels,
            centroid,
            centre_m,
            m_per_px,
            grow_px,
        })
    }

    fn label(&self, id: &str, seg: &Segment, near_food: bool) -> ItemReport {
        let cfg = self.cfg;
        let dist = match distance_to_item(&seg.mask, seg.w, seg.h) {
            Ok(d) => d,
            Err(e) => {
                return unknown_report(id, &format!("OpenCV distance transform: {e}"));
            }
        };
        let n = cfg.sectors;
        let mut touches = vec![false; n];
        let mut hs: Vec<Vec<f64>> = vec![Vec::new(); n];
        let mut near_rim = false;
        let rim_m = |u: usize, v: usize| {
            let d = ((u as f64 - self.plate.u).powi(2) + (v as f64 - self.plate.v).powi(2)).sqrt();
            (self.plate.rim_px - d) * seg.m_per_px
        };
        for wy in 0..seg.h {
            for wx in 0..seg.w {
                let k = wy * seg.w + wx;
                let (u, v) = (seg.x0 + wx, seg.y0 + wy);
                if seg.mask[k] != 0 {
                    if rim_m(u, v) <= cfg.near_rim_m {
                        near_rim = true;
                    }
                    continue;
                }
                let d = f64::from(dist[k]);
                if d <= cfg.ring_gap_px || d > seg.grow_px {
                    continue;
                }
                let ang = (v as f64 - seg.centroid.1).atan2(u as f64 - seg.centroid.0);
                let s = (((ang + std::f64::consts::PI) / std::f64::consts::TAU) * n as f64).floor()
                    as usize
                    % n;
                if !self.inside_rim(u, v) {
                    touches[s] = true;
                    continue;
                }
                let hh = self.height(u, v);
                if hh.is_finite() {
                    hs[s].push(hh + self.floor - self.reference);
                }
            }
        }
        let mut sectors = Vec::with_capacity(n);
        for (s, h) in hs.iter_mut().enumerate() {
            let raised = h.iter().filter(|x| **x > cfg.occupied_height_mm).count();
            let m = if h.is_empty() { f64::NAN } else { median(h) };
            let counted = touches[s] || h.len() >= cfg.min_sector_pixels;
            let occupied = touches[s]
                || (counted
                    && raised as f64 >= cfg.occupied_pixel_fraction * h.len() as f64
                    && raised > 0);
            sectors.push(Sector {
                touches_rim: touches[s],
                median_height_mm: m,
                occupied,
                counted,
            });
        }
        let counted = sectors.iter().filter(|s| s.counted).count();
        if counted == 0 {
            let mut r = unknown_report(id, "no depth around the item");
            r.sectors = sectors;
            return r;
        }
        let occ = sectors.iter().filter(|s| s.occupied).count() as f64 / counted as f64;
        let raw = if near_rim {
            if occ >= cfg.rim_stack_fraction {
                FoodItem::STACK
            } else {
                FoodItem::WALL
            }
        } else {
            let iso = if near_food {
                cfg.isolated_near_food_fraction
            } else {
                cfg.isolated_fraction
            };
            if occ <= iso {
                FoodItem::ISOLATED
            } else if occ >= cfg.stack_fraction {
                FoodItem::STACK
            } else {
                FoodItem::WALL
            }
        };
        ItemReport {
            id: id.to_owned(),
            raw,
            smoothed: raw,
            near_rim,
            near_food,
            occupied_fraction: occ,
            item_pixels: seg.pixels,
            sectors,
            unknown_reason: None,
        }
    }
}

/// 3x3 opening of a 0/1 mask (drops single stray pixels and one-pixel bridges).
fn open3(mask: &[u8], w: usize, h: usize) -> Vec<u8> {
    let at = |m: &[u8], u: isize, v: isize| -> u8 {
        if u < 0 || v < 0 || u >= w as isize || v >= h as isize {
            0
        } else {
            m[v as usize * w + u as usize]
        }
    };
    let mut eroded = vec![0u8; mask.len()];
    for v in 0..h as isize {
        for u in 0..w as isize {
            let all = (-1..=1).all(|dv| (-1..=1).all(|du| at(mask, u + du, v + dv) != 0));
            eroded[v as usize * w + u as usize] = u8::from(all);
        }
    }
    let mut out = vec![0u8; mask.len()];
    for v in 0..h as isize {
        for u in 0..w as isize {
            let any = (-1..=1).any(|dv| (-1..=1).any(|du| at(&eroded, u + du, v + dv) != 0));
            out[v as usize * w + u as usize] = u8::from(any);
        }
    }
    // Opening erases items thinner than 3 px; keep the raw mask then.
    if out.iter().all(|m| *m == 0) {
        return mask.to_vec();
    }
    out
}

/// The largest 8-connected component of a 0/1 mask.
fn largest_component(mask: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut label = vec![0u32; mask.len()];
    let mut best = (0u32, 0usize);
    let mut next = 0u32;
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if mask[start] == 0 || label[start] != 0 {
            continue;
        }
        next += 1;
        let mut size = 0usize;
        label[start] = next;
        stack.push(start);
        while let Some(k) = stack.pop() {
            size += 1;
            let (u, v) = ((k % w) as isize, (k / w) as isize);
            for dv in -1..=1isize {
                for du in -1..=1isize {
                    let (nu, nv) = (u + du, v + dv);
                    if nu < 0 || nv < 0 || nu >= w as isize || nv >= h as isize {
                        continue;
                    }
                    let j = nv as usize * w + nu as usize;
                    if mask[j] != 0 && label[j] == 0 {
                        label[j] = next;
                        stack.push(j);
                    }
                }
            }
        }
        if size > best.1 {
            best = (next, size);
        }
    }
    label
        .iter()
        .map(|l| u8::from(*l != 0 && *l == best.0))
        .collect()
}

/// Euclidean distance (px) of every window pixel to the nearest item pixel (OpenCV).
fn distance_to_item(mask: &[u8], w: usize, h: usize) -> opencv::Result<Vec<f32>> {
    let inv: Vec<u8> = mask.iter().map(|m| if *m != 0 { 0 } else { 255 }).collect();
    let src = Mat::new_rows_cols_with_data(h as i32, w as i32, &inv)?;
    let mut dst = Mat::default();
    opencv::imgproc::distance_transform(
        &src,
        &mut dst,
        opencv::imgproc::DIST_L2,
        opencv::imgproc::DIST_MASK_5,
        opencv::core::CV_32F,
    )?;
    Ok(dst.data_typed::<f32>()?.to_vec())
}

/// The classifier with per-item smoothing across frames.
#[derive(Debug, Clone)]
pub struct EnvClassifier {
    cfg: Config,
    smoother: Smoother,
}

impl EnvClassifier {
    /// A classifier with these figures (checked).
    pub fn new(cfg: Config) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let smoother = Smoother::new(cfg.smoothing_frames, cfg.forget_after_frames);
        Ok(Self { cfg, smoother })
    }

    /// The figures in use.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Classifies one frame and smooths each item's label over its recent frames.
    pub fn classify(
        &mut self,
        frame: &RgbdFrame,
        items: &FoodItemArray,
    ) -> Result<Classification, FrameError> {
        let prepared = self.prepare(frame)?;
        Ok(self.classify_prepared(&prepared, items))
    }

    /// The frame-level half of [`EnvClassifier::classify`] (decoding, plate, table
    /// plane), which needs no items; the same frame's items then go to
    /// [`EnvClassifier::classify_prepared`].
    pub fn prepare(&self, frame: &RgbdFrame) -> Result<PreparedFrame, FrameError> {
        prepare_frame(&self.cfg, frame)
    }

    /// The per-item half of [`EnvClassifier::classify`] on a prepared frame, smoothed.
    pub fn classify_prepared(
        &mut self,
        prepared: &PreparedFrame,
        items: &FoodItemArray,
    ) -> Classification {
        let mut c = classify_prepared(&self.cfg, prepared, items);
        self.smoother.next_frame();
        for (it, rep) in c.items.items.iter_mut().zip(c.reports.iter_mut()) {
            rep.smoothed = self.smoother.push(&it.id, rep.raw);
            it.environment = rep.smoothed;
        }
        c
    }
}
