//! The classifier on synthetic RGB-D frames built here: a white plate with a raised rim on
//! a brown table, seen from above at ~0.42 m with fx 615 at 640x480, and food items as
//! coloured domes. Each scene's expected label is what the item physically is: alone in
//! the middle (ISOLATED), against the rim or another item (WALL), on a lettuce-like raised
//! bed (STACK). Also: no plate, depth holes, NaN depth, and bad input, which must give
//! UNKNOWN or a clear error and never panic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// Scene builders take a position, semi-axes, height and colour.
#![allow(clippy::too_many_arguments)]

use std::path::PathBuf;

use feeding_env_classifier::queue::FrameQueue;
use feeding_env_classifier::{
    classify_frame, classify_prepared, fit_plane_robust, height_at, height_map, params,
    prepare_frame, Config, EnvClassifier, FrameError, FrameView,
};
use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::{CameraInfo, Image, RegionOfInterest};

const W: usize = 640;
const H: usize = 480;
const FX: f64 = 615.0;
const TABLE_MM: f64 = 420.0;
const PLATE_MM: f64 = 10.0; // floor above the table
const RIM_MM: f64 = 16.0; // rim above the floor
const R_FLOOR: f64 = 0.11; // m
const R_OUT: f64 = 0.13; // m

fn m_to_px(m: f64) -> f64 {
    m * FX / (TABLE_MM / 1000.0)
}

/// A scene: colour and height above the table (mm) per pixel.
struct Scene {
    rgb: Vec<[u8; 3]>,
    height: Vec<f64>,
    items: Vec<FoodItem>,
    centre: (f64, f64),
}

impl Scene {
    fn table() -> Self {
        Self {
            rgb: vec![[140, 105, 75]; W * H],
            height: vec![0.0; W * H],
            items: Vec::new(),
            centre: (310.0, 230.0),
        }
    }

    fn plate() -> Self {
        let mut s = Self::table();
        let (cu, cv) = s.centre;
        let (rf, ro) = (m_to_px(R_FLOOR), m_to_px(R_OUT));
        for v in 0..H {
            for u in 0..W {
                let d = ((u as f64 - cu).powi(2) + (v as f64 - cv).powi(2)).sqrt();
                let k = v * W + u;
                if d <= rf {
                    s.rgb[k] = [245, 245, 240];
                    s.height[k] = PLATE_MM;
                } else if d <= ro {
                    // The rim: a darker inner face, then its top.
                    s.rgb[k] = if d <= rf + 4.0 {
                        [90, 90, 90]
                    } else {
                        [236, 236, 232]
                    };
                    s.height[k] = PLATE_MM + RIM_MM;
                }
            }
        }
        s
    }

    /// A dome of `height_mm` (elliptical, semi-axes in m, rotated `yaw` rad) at plate
    /// offset (dx, dy) m, on whatever is below it.
    fn blob(&mut self, dx: f64, dy: f64, a: f64, b: f64, yaw: f64, height_mm: f64, rgb: [u8; 3]) {
        let (cu, cv) = (self.centre.0 + m_to_px(dx), self.centre.1 + m_to_px(dy));
        let (ap, bp) = (m_to_px(a), m_to_px(b));
        let (c, s) = (yaw.cos(), yaw.sin());
        let base = self.height[(cv as usize) * W + cu as usize];
        for v in 0..H {
            for u in 0..W {
                let (x, y) = (u as f64 - cu, v as f64 - cv);
                let (xr, yr) = (c * x + s * y, -s * x + c * y);
                let e = (xr / ap).powi(2) + (yr / bp).powi(2);
                if e <= 1.0 {
                    let k = v * W + u;
                    let top = base + height_mm * (1.0 - e).sqrt().max(0.3);
                    if top > self.height[k] {
                        self.height[k] = top;
                        self.rgb[k] = rgb;
                    }
                }
            }
        }
    }

    /// A food item: a dome plus its detection box.
    fn item(&mut self, id: &str, dx: f64, dy: f64, a: f64, b: f64, height_mm: f64, rgb: [u8; 3]) {
        self.blob(dx, dy, a, b, 0.0, height_mm, rgb);
        let (cu, cv) = (self.centre.0 + m_to_px(dx), self.centre.1 + m_to_px(dy));
        let (ap, bp) = (m_to_px(a), m_to_px(b));
        self.items.push(FoodItem {
            id: id.into(),
            label: "test".into(),
            bbox: RegionOfInterest {
                x_offset: (cu - ap - 1.0).max(0.0) as u32,
                y_offset: (cv - bp - 1.0).max(0.0) as u32,
                width: (2.0 * ap + 3.0) as u32,
                height: (2.0 * bp + 3.0) as u32,
                do_rectify: false,
            },
            ..FoodItem::default()
        });
    }

    /// A lettuce-like bed: a flat green ellipse 5 mm thick.
    fn bed(&mut self, dx: f64, dy: f64, a: f64, b: f64) {
        self.blob(dx, dy, a, b, 0.35, 5.0, [130, 205, 90]);
    }

    fn frame(&self) -> RgbdFrame {
        let mut color = Vec::with_capacity(W * H * 3);
        for p in &self.rgb {
            color.extend_from_slice(p);
        }
        let mut depth = Vec::with_capacity(W * H * 2);
        for h in &self.height {
            let mm = (TABLE_MM - h).round() as u16;
            depth.extend_from_slice(&mm.to_le_bytes());
        }
        make_frame(color, depth, "16UC1", 2)
    }

    fn items(&self) -> FoodItemArray {
        FoodItemArray {
            items: self.items.clone(),
            ..FoodItemArray::default()
        }
    }
}

fn make_frame(color: Vec<u8>, depth: Vec<u8>, depth_enc: &str, bpp: u32) -> RgbdFrame {
    let mut k = [0.0; 9];
    k[0] = FX;
    k[4] = FX;
    k[2] = (W as f64 - 1.0) / 2.0;
    k[5] = (H as f64 - 1.0) / 2.0;
    k[8] = 1.0;
    RgbdFrame {
        color: Image {
            height: H as u32,
            width: W as u32,
            encoding: "rgb8".into(),
            step: W as u32 * 3,
            data: color,
            ..Image::default()
        },
        depth: Image {
            height: H as u32,
            width: W as u32,
            encoding: depth_enc.into(),
            step: W as u32 * bpp,
            data: depth,
            ..Image::default()
        },
        camera_info: CameraInfo {
            height: H as u32,
            width: W as u32,
            k,
            ..CameraInfo::default()
        },
        ..RgbdFrame::default()
    }
}

fn tuned() -> Config {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/env_classifier.yaml");
    params::config_from_files(&[path]).expect("config/env_classifier.yaml")
}

fn labels(scene: &Scene) -> Vec<u8> {
    let c = classify_frame(&tuned(), &scene.frame(), &scene.items()).unwrap();
    assert!(c.no_plate.is_none(), "{:?}", c.no_plate);
    for r in &c.reports {
        eprintln!(
            "{}: raw {} rim {} food {} occ {:.2} px {} {:?}",
            r.id,
            r.raw,
            r.near_rim,
            r.near_food,
            r.occupied_fraction,
            r.item_pixels,
            r.unknown_reason
        );
    }
    c.items.items.iter().map(|i| i.environment).collect()
}

const TOMATO: [u8; 3] = [220, 30, 25];
const CARROT: [u8; 3] = [240, 130, 20];

#[test]
fn plate_and_table_plane_are_found() {
    let mut s = Scene::plate();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let c = classify_frame(&tuned(), &s.frame(), &s.items()).unwrap();
    let p = c.items.plate;
    assert!(p.found);
    assert!((f64::from(p.center_u) - s.centre.0).abs() < 3.0, "{p:?}");
    assert!((f64::from(p.center_v) - s.centre.1).abs() < 3.0, "{p:?}");
    // The plate's outer edge (refine_edges), within a few pixels.
    assert!(
        (f64::from(p.radius_px) - m_to_px(R_OUT)).abs() < 6.0,
        "{p:?}"
    );
    let [a, b, cc] = p.table_plane;
    assert!(a.abs() < 1e-6 && b.abs() < 1e-6, "{p:?}");
    assert!((f64::from(cc) - TABLE_MM / 1000.0).abs() < 0.001, "{p:?}");
}

#[test]
fn an_item_alone_in_the_middle_is_isolated() {
    let mut s = Scene::plate();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    s.item("b", -0.05, 0.03, 0.03, 0.007, 14.0, CARROT);
    assert_eq!(labels(&s), vec![FoodItem::ISOLATED, FoodItem::ISOLATED]);
}

#[test]
fn an_item_against_the_rim_is_wall() {
    let mut s = Scene::plate();
    s.item("a", R_FLOOR - 0.014, 0.0, 0.013, 0.013, 24.0, TOMATO);
    s.item("b", 0.0, -(R_FLOOR - 0.009), 0.03, 0.007, 14.0, CARROT);
    assert_eq!(labels(&s), vec![FoodItem::WALL, FoodItem::WALL]);
}

#[test]
fn items_against_each_other_are_wall() {
    let mut s = Scene::plate();
    s.item("a", -0.012, 0.0, 0.013, 0.013, 24.0, TOMATO);
    s.item("b", 0.026, 0.0, 0.025, 0.012, 20.0, CARROT);
    assert_eq!(labels(&s), vec![FoodItem::WALL, FoodItem::WALL]);
}

#[test]
fn an_item_on_a_lettuce_bed_is_stack() {
    let mut s = Scene::plate();
    s.bed(0.0, 0.0, 0.045, 0.035);
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    // A flat item on a bed near the rim: the rim and the bed both surround it.
    s.bed(0.0, 0.075, 0.04, 0.03);
    s.item("b", 0.0, 0.089, 0.02, 0.012, 8.0, CARROT);
    let c = classify_frame(&tuned(), &s.frame(), &s.items()).unwrap();
    assert!(c.reports[1].near_rim, "{:?}", c.reports[1]);
    assert_eq!(labels(&s), vec![FoodItem::STACK, FoodItem::STACK]);
}

#[test]
fn pieces_on_a_lettuce_base_that_covers_most_of_the_plate_are_stack() {
    // The paper's plates: a base of overlapping beds under every piece, the floor showing
    // only in gaps and at the rim. The median of the plate's free surface is the lettuce,
    // so the floor must come from where the plate shows (plate_floor_quantile).
    let mut s = Scene::plate();
    for k in 0..8 {
        let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
        s.bed(0.055 * a.cos(), 0.055 * a.sin(), 0.045, 0.04);
    }
    s.bed(0.0, 0.0, 0.04, 0.035);
    s.item("a", 0.05, 0.0, 0.013, 0.013, 24.0, TOMATO);
    s.item("b", -0.05, 0.0, 0.025, 0.008, 12.0, CARROT);
    s.item("c", 0.0, 0.05, 0.012, 0.012, 20.0, TOMATO);
    s.item("d", 0.0, 0.0, 0.012, 0.012, 20.0, TOMATO);
    let free = s
        .height
        .iter()
        .filter(|h| (**h - PLATE_MM).abs() < 0.5)
        .count();
    let bed = s.rgb.iter().filter(|c| **c == [130, 205, 90]).count();
    assert!(
        bed > 2 * free,
        "the base covers most of the floor: {bed} vs {free} px"
    );
    assert_eq!(labels(&s), vec![FoodItem::STACK; 4]);
}

#[test]
fn depth_holes_and_zeros_do_not_change_the_labels() {
    let mut s = Scene::plate();
    s.item("iso", -0.04, -0.02, 0.013, 0.013, 24.0, TOMATO);
    s.item("rim", R_FLOOR - 0.014, 0.0, 0.013, 0.013, 24.0, TOMATO);
    s.bed(0.0, 0.05, 0.045, 0.035);
    s.item("stack", 0.0, 0.05, 0.013, 0.013, 24.0, TOMATO);
    let mut f = s.frame();
    // 10 % of pixels zero (deterministic scatter) and a hole on the table ring.
    let mut x: u32 = 12345;
    for k in 0..W * H {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
        let (u, v) = (k % W, k / W);
        let hole = (u as i32 - 80).pow(2) + (v as i32 - 60).pow(2) < 40 * 40;
        if (x >> 16).is_multiple_of(10) || hole {
            f.depth.data[2 * k] = 0;
            f.depth.data[2 * k + 1] = 0;
        }
    }
    let c = classify_frame(&tuned(), &f, &s.items()).unwrap();
    let got: Vec<u8> = c.items.items.iter().map(|i| i.environment).collect();
    assert_eq!(
        got,
        vec![FoodItem::ISOLATED, FoodItem::WALL, FoodItem::STACK]
    );
}

#[test]
fn float_depth_with_nan_is_read() {
    let mut s = Scene::plate();
    s.item("iso", -0.04, -0.02, 0.013, 0.013, 24.0, TOMATO);
    s.bed(0.0, 0.05, 0.045, 0.035);
    s.item("stack", 0.0, 0.05, 0.013, 0.013, 24.0, TOMATO);
    let f16 = s.frame();
    let mut depth = Vec::with_capacity(W * H * 4);
    for (k, h) in s.height.iter().enumerate() {
        let m = if k % 7 == 0 {
            f32::NAN
        } else {
            ((TABLE_MM - h).round() / 1000.0) as f32
        };
        depth.extend_from_slice(&m.to_le_bytes());
    }
    let f = make_frame(f16.color.data.clone(), depth, "32FC1", 4);
    let c = classify_frame(&tuned(), &f, &s.items()).unwrap();
    let got: Vec<u8> = c.items.items.iter().map(|i| i.environment).collect();
    assert_eq!(got, vec![FoodItem::ISOLATED, FoodItem::STACK]);
}

#[test]
fn no_plate_gives_unknown_and_a_reason() {
    let mut s = Scene::table();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let c = classify_frame(&tuned(), &s.frame(), &s.items()).unwrap();
    assert!(c.no_plate.is_some());
    assert!(!c.items.plate.found);
    assert_eq!(c.items.items[0].environment, FoodItem::UNKNOWN);
    assert!(c.reports[0]
        .unknown_reason
        .as_deref()
        .unwrap()
        .contains("no plate"));
    // The reference figures look for a smaller plate: a plate too big is no plate either.
    let s = Scene::plate();
    let c = classify_frame(&Config::default(), &s.frame(), &s.items()).unwrap();
    assert!(c.no_plate.is_some());
}

#[test]
fn zero_depth_gives_unknown() {
    let mut s = Scene::plate();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let mut f = s.frame();
    f.depth.data.iter_mut().for_each(|b| *b = 0);
    let c = classify_frame(&tuned(), &f, &s.items()).unwrap();
    let reason = c.no_plate.expect("no depth, no plate");
    assert!(reason.to_string().contains("depth"), "{reason}");
    assert_eq!(c.items.items[0].environment, FoodItem::UNKNOWN);
}

#[test]
fn boxes_outside_the_image_are_unknown_and_the_rest_classified() {
    let mut s = Scene::plate();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let mut items = s.items();
    for (id, x, y, w, h) in [
        ("outside", 700, 500, 20, 20),
        ("empty", 100, 100, 0, 10),
        ("huge", u32::MAX - 5, u32::MAX - 5, u32::MAX, u32::MAX),
        ("whole", 0, 0, u32::MAX, u32::MAX),
    ] {
        items.items.push(FoodItem {
            id: id.into(),
            bbox: RegionOfInterest {
                x_offset: x,
                y_offset: y,
                width: w,
                height: h,
                do_rectify: false,
            },
            ..FoodItem::default()
        });
    }
    let c = classify_frame(&tuned(), &s.frame(), &items).unwrap();
    let got: Vec<u8> = c.items.items.iter().map(|i| i.environment).collect();
    assert_eq!(got[0], FoodItem::ISOLATED);
    assert_eq!(&got[1..4], &[FoodItem::UNKNOWN; 3]);
    assert!(c.reports[1]
        .unknown_reason
        .as_deref()
        .unwrap()
        .contains("outside"));
    // A box over the whole image is classified somehow, without a panic.
    assert_eq!(got.len(), 5);
    // No items at all: an empty result with the plate.
    let c = classify_frame(&tuned(), &s.frame(), &FoodItemArray::default()).unwrap();
    assert!(c.items.items.is_empty() && c.items.plate.found);
}

#[test]
fn malformed_frames_are_clear_errors() {
    let s = Scene::plate();
    let items = s.items();
    let cfg = tuned();
    let err = |f: RgbdFrame| classify_frame(&cfg, &f, &items).unwrap_err();
    assert!(matches!(
        err(RgbdFrame::default()),
        FrameError::Encoding { .. }
    ));
    let mut f = s.frame();
    f.color.width = 0;
    assert!(matches!(err(f), FrameError::Empty { .. }));
    let mut f = s.frame();
    f.depth.width = 320;
    f.depth.step = 640;
    assert!(matches!(err(f), FrameError::SizeMismatch { .. }));
    let mut f = s.frame();
    f.color.data.truncate(1000);
    assert!(matches!(err(f), FrameError::Data { .. }));
    let mut f = s.frame();
    f.depth.step = 10;
    assert!(matches!(err(f), FrameError::Data { .. }));
    let mut f = s.frame();
    f.depth.encoding = "rgb8".into();
    assert!(matches!(err(f), FrameError::Encoding { .. }));
    let mut f = s.frame();
    f.camera_info.k[0] = 0.0;
    let e = err(f);
    assert!(matches!(e, FrameError::CameraInfo(_)), "{e}");
    let mut f = s.frame();
    f.camera_info.k[2] = f64::NAN;
    assert!(matches!(err(f), FrameError::CameraInfo(_)));
    // Huge sizes with no data: an error, not an allocation or a panic.
    let mut f = s.frame();
    f.color.width = u32::MAX;
    f.depth.width = u32::MAX;
    f.color.step = u32::MAX;
    assert!(matches!(err(f), FrameError::Data { .. }));
}

#[test]
fn smoothing_holds_a_label_through_a_flicker() {
    let mut iso = Scene::plate();
    iso.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let mut rim = Scene::plate();
    rim.item("a", R_FLOOR - 0.014, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let mut c = EnvClassifier::new(tuned()).unwrap();
    let run = |c: &mut EnvClassifier, s: &Scene| {
        let r = c.classify(&s.frame(), &s.items()).unwrap();
        (r.reports[0].raw, r.items.items[0].environment)
    };
    for _ in 0..3 {
        assert_eq!(run(&mut c, &iso), (FoodItem::ISOLATED, FoodItem::ISOLATED));
    }
    // One frame says WALL: the vote keeps ISOLATED.
    assert_eq!(run(&mut c, &rim), (FoodItem::WALL, FoodItem::ISOLATED));
    // The item stays at the rim: WALL once it has the majority of the last 5.
    assert_eq!(run(&mut c, &rim).1, FoodItem::ISOLATED);
    assert_eq!(run(&mut c, &rim).1, FoodItem::WALL);
}

#[test]
fn frames_prepared_before_their_detections_classify_as_directly() {
    // The node prepares the newest frame (decoding, plate, table plane) while the
    // detector works on it; the detections of an older frame may come first. Each set of
    // detections must meet its own frame and give what classify_frame gives.
    let cfg = tuned();
    let mut iso = Scene::plate();
    iso.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let mut rim = Scene::plate();
    rim.item("a", R_FLOOR - 0.014, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let stamped = |s: &Scene, sec: i32| {
        let (mut f, mut d) = (s.frame(), s.items());
        f.header.stamp.sec = sec;
        d.header.stamp.sec = sec;
        (f, d)
    };
    let (f1, d1) = stamped(&iso, 1);
    let (f2, d2) = stamped(&rim, 2);
    let mut q = FrameQueue::new(4, 4);
    assert!(q.push_frame(f1.clone()).is_empty());
    assert!(q.push_frame(f2.clone()).is_empty());
    assert!(q.prepare_newest(|f| prepare_frame(&cfg, f)));
    for (f, d, want) in [(&f1, &d1, FoodItem::ISOLATED), (&f2, &d2, FoodItem::WALL)] {
        q.push_detections(d.clone()).unwrap();
        let ((prepared, dets), stale) = q.take_newest(|f| prepare_frame(&cfg, f)).unwrap();
        assert_eq!(stale, 0);
        let via_queue = classify_prepared(&cfg, prepared.unwrap(), &dets);
        let direct = classify_frame(&cfg, f, d).unwrap();
        assert_eq!(via_queue, direct);
        assert_eq!(via_queue.items.items[0].environment, want);
    }
}

#[test]
fn heights_are_the_scene_heights_above_the_table() {
    // Depth is written as round(table - height) mm on a level table, so the height above
    // the fitted plane is the scene's height within the rounding, at every pixel, both
    // read one at a time (as the classifier does) and as the whole map.
    let mut s = Scene::plate();
    s.item("a", 0.0, 0.0, 0.013, 0.013, 24.0, TOMATO);
    let cfg = tuned();
    let p = prepare_frame(&cfg, &s.frame()).unwrap();
    let plane = p.plate.as_ref().unwrap().plane.plane;
    let map = height_map(&p.view, &plane);
    let view: &FrameView = &p.view;
    let mut worst = 0f64;
    for (k, want) in s.height.iter().enumerate() {
        let one = height_at(view, &plane, k % view.width, k / view.width);
        assert_eq!(map[k].to_bits(), one.to_bits(), "pixel {k}");
        worst = worst.max((f64::from(one) - want).abs());
    }
    assert!(worst < 0.6, "largest height error {worst} mm");
}

#[test]
fn plane_fit_recovers_a_tilted_plane_despite_outliers() {
    // depth = a*u + b*v + c, tilted ~10 degrees across the image, 20 % outliers.
    let (a, b, c) = (1.2e-4, -0.8e-4, 0.40);
    let mut pts = Vec::new();
    let mut x: u64 = 99;
    for v in (0..H).step_by(4) {
        for u in (0..W).step_by(4) {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            let r = (x >> 33) as f64 / (1u64 << 31) as f64;
            let (uf, vf) = (u as f64, v as f64);
            let mut d = a * uf + b * vf + c;
            if r < 0.2 {
                // Food, a hand, a cup: nearer, by 1..10 cm.
                d -= 0.01 + 0.09 * (r / 0.2);
            } else {
                d += ((r * 1000.0).fract() - 0.5) * 0.001; // 1 mm quantisation noise
            }
            pts.push((uf, vf, d));
        }
    }
    let fit = fit_plane_robust(&pts, 2.0, 10, 100).unwrap();
    for (u, v) in [
        (0.0, 0.0),
        (639.0, 0.0),
        (0.0, 479.0),
        (639.0, 479.0),
        (320.0, 240.0),
    ] {
        let err = (fit.plane.depth_at(u, v) - (a * u + b * v + c)).abs();
        assert!(err < 0.001, "error {err} m at ({u}, {v}): {fit:?}");
    }
}

#[test]
fn bad_configs_are_refused() {
    let cfg = Config {
        sectors: 0,
        ..Config::default()
    };
    assert!(EnvClassifier::new(cfg).is_err());
    let cfg = Config {
        plate_min_radius_px: 200,
        plate_max_radius_px: 100,
        ..Config::default()
    };
    let e = EnvClassifier::new(cfg).unwrap_err();
    assert!(e.to_string().contains("radius"), "{e}");
    let cfg = Config {
        hough_dp: f64::NAN,
        ..Config::default()
    };
    assert!(cfg.validate().is_err());
    assert!(Config::default().validate().is_ok());
    assert!(tuned().validate().is_ok());
}
