//! SPANet through ONNX Runtime on the test model (`models/test_spanet.onnx`, built by
//! `training/make_test_spanet.py`, whose outputs are known): rates recomputed by hand from
//! the crop, the env one-hot for each environment, UNKNOWN scored as the default, the axis
//! mapped back to image pixels, the pose from depth, batching, and bad inputs (missing or
//! non-ONNX model, card/model mismatch, empty frame, no items, boxes outside the image,
//! depth of zeros).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::{Image, RegionOfInterest};
use feeding_spanet::{Crop, CropSpec, Spanet, SpanetConfig, SpanetError};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn cfg() -> SpanetConfig {
    SpanetConfig {
        model_path: models().join("test_spanet.onnx"),
        card_path: None,
        runtime_path: None,
        threads: 1,
        unknown_environment: FoodItem::ISOLATED,
        max_batch: 32,
        shape_axis_min_elongation: 1.35,
        max_food_height_m: 0.08,
    }
}

const K: [f64; 9] = [615.0, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0];

/// A white 640x480 frame with filled rectangles; depth `depth_mm` everywhere.
fn frame(rects: &[(u32, u32, u32, u32, [u8; 3])], depth_mm: u16) -> RgbdFrame {
    let (w, h) = (640u32, 480u32);
    let mut data = vec![255u8; (w * h * 3) as usize];
    for &(x0, y0, rw, rh, c) in rects {
        for y in y0..(y0 + rh).min(h) {
            for x in x0..(x0 + rw).min(w) {
                let i = ((y * w + x) * 3) as usize;
                data[i..i + 3].copy_from_slice(&c);
            }
        }
    }
    let mut f = RgbdFrame::default();
    f.header.frame_id = "camera_color_optical_frame".into();
    f.color = Image {
        width: w,
        height: h,
        encoding: "rgb8".into(),
        step: w * 3,
        data,
        ..Image::default()
    };
    f.depth = Image {
        width: w,
        height: h,
        encoding: "16UC1".into(),
        step: w * 2,
        data: depth_mm
            .to_le_bytes()
            .iter()
            .copied()
            .cycle()
            .take((w * h * 2) as usize)
            .collect(),
        ..Image::default()
    };
    f.camera_info.width = w;
    f.camera_info.height = h;
    f.camera_info.k = K;
    f
}

fn item(id: &str, x: u32, y: u32, w: u32, h: u32, env: u8) -> FoodItem {
    FoodItem {
        id: id.into(),
        label: "carrot".into(),
        detection_score: 0.9,
        bbox: RegionOfInterest {
            x_offset: x,
            y_offset: y,
            width: w,
            height: h,
            do_rectify: false,
        },
        environment: env,
        ..FoodItem::default()
    }
}

fn items(list: Vec<FoodItem>) -> FoodItemArray {
    FoodItemArray {
        items: list,
        ..FoodItemArray::default()
    }
}

/// The test model's rates, recomputed from its definition in make_test_spanet.py.
fn expected_rates(f: &RgbdFrame, b: &RegionOfInterest, env_slot: usize) -> [f64; 6] {
    let spec = CropSpec {
        input_size: 64,
        margin: 0.1,
    };
    let crop = Crop::new(b, 640, 480, spec).unwrap();
    let px = crop.sample_rgb(&f.color.data, 640, 480, [255, 255, 255]);
    let mut feat = [0.0f64; 6];
    for (c, f) in feat.iter_mut().take(3).enumerate() {
        let sum: f64 = px
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&v| f64::from(v) / 255.0)
            .sum();
        *f = sum / (64.0 * 64.0);
    }
    feat[3 + env_slot] = 1.0;
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate() {
        let mut z = 0.1 * k as f64 - 0.25;
        for (i, fi) in feat.iter().enumerate() {
            z += fi * (((6 * i + k) as f64) / 36.0 - 0.5) * 4.0;
        }
        *o = 1.0 / (1.0 + (-z).exp());
    }
    out
}

#[test]
fn rates_axis_and_pose_are_the_known_ones() {
    let mut s = Spanet::new(&cfg()).unwrap();
    let f = frame(
        &[
            (100, 200, 120, 30, [230, 120, 20]),
            (400, 100, 40, 90, [30, 160, 40]),
        ],
        400,
    );
    let a = item("a", 100, 200, 120, 30, FoodItem::ISOLATED);
    let b = item("b", 400, 100, 40, 90, FoodItem::STACK);
    let out = s.score(&f, items(vec![a.clone(), b.clone()])).unwrap();
    assert_eq!(out.items.items.len(), 2);
    for (it, env_slot) in [(&out.items.items[0], 0), (&out.items.items[1], 2)] {
        assert_eq!(it.success_rates.len(), 6);
        let want = expected_rates(&f, &it.bbox, env_slot);
        for (g, w) in it.success_rates.iter().zip(want) {
            assert!(
                (f64::from(*g) - w).abs() < 1e-5,
                "{:?} vs {want:?}",
                it.success_rates
            );
        }
        // Axis: crop points (0.3, 0.2) and (0.7, 0.8) back in image pixels.
        let bx = &it.bbox;
        let side = f64::from(bx.width.max(bx.height)) * 1.2;
        let (cx, cy) = (
            f64::from(bx.x_offset) + f64::from(bx.width) / 2.0,
            f64::from(bx.y_offset) + f64::from(bx.height) / 2.0,
        );
        let p = &it.skewer_axis_px;
        assert_eq!(p.len(), 2);
        assert!(
            (p[0].x - (cx - side / 2.0 + 0.3 * side)).abs() < 1e-3,
            "{p:?}"
        );
        assert!(
            (p[0].y - (cy - side / 2.0 + 0.2 * side)).abs() < 1e-3,
            "{p:?}"
        );
        assert!(
            (p[1].x - (cx - side / 2.0 + 0.7 * side)).abs() < 1e-3,
            "{p:?}"
        );
        assert!(
            (p[1].y - (cy - side / 2.0 + 0.8 * side)).abs() < 1e-3,
            "{p:?}"
        );
        // Pose: the box centre at 0.4 m; no plate, so z of the pose faces the camera and x
        // lies along the axis direction in the image plane.
        let pos = &it.pose.position;
        assert!((pos.z - 0.4).abs() < 1e-9);
        assert!((pos.x - (cx - 319.5) / 615.0 * 0.4).abs() < 1e-9);
        assert!((pos.y - (cy - 239.5) / 615.0 * 0.4).abs() < 1e-9);
        let q = &it.pose.orientation;
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        let xaxis = [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + z * w),
            2.0 * (x * z - y * w),
        ];
        let (dx, dy) = (p[1].x - p[0].x, p[1].y - p[0].y);
        let n = (dx * dx + dy * dy).sqrt();
        assert!(
            (xaxis[0] - dx / n).abs() < 1e-6 && (xaxis[1] - dy / n).abs() < 1e-6,
            "{xaxis:?}"
        );
    }
    assert_eq!(out.features[0].len(), 6);
    assert_eq!(out.features[1][3..], [0.0, 0.0, 1.0]);
    assert!(out
        .reports
        .iter()
        .all(|r| r.unscored.is_none() && !r.no_depth));
    // Untouched fields pass through.
    assert_eq!(out.items.items[0].id, "a");
    assert_eq!(out.items.items[1].environment, FoodItem::STACK);
}

#[test]
fn each_environment_reaches_the_model_and_unknown_uses_the_default() {
    let f = frame(&[(200, 150, 60, 60, [200, 40, 40])], 420);
    let rates = |s: &mut Spanet, env: u8| {
        let out = s
            .score(&f, items(vec![item("x", 200, 150, 60, 60, env)]))
            .unwrap();
        (
            out.items.items[0].success_rates.clone(),
            out.reports[0].clone(),
            out.items.items[0].environment,
        )
    };
    let mut s = Spanet::new(&cfg()).unwrap();
    let iso = rates(&mut s, FoodItem::ISOLATED);
    let wall = rates(&mut s, FoodItem::WALL);
    let stack = rates(&mut s, FoodItem::STACK);
    assert_ne!(iso.0, wall.0);
    assert_ne!(wall.0, stack.0);
    assert_ne!(iso.0, stack.0);
    let unknown = rates(&mut s, FoodItem::UNKNOWN);
    assert_eq!(unknown.0, iso.0);
    assert!(unknown.1.environment_assumed && !iso.1.environment_assumed);
    assert_eq!(
        unknown.2,
        FoodItem::UNKNOWN,
        "the item stays marked UNKNOWN"
    );
    // A configured default of WALL.
    let mut c = cfg();
    c.unknown_environment = FoodItem::WALL;
    let mut s = Spanet::new(&c).unwrap();
    assert_eq!(rates(&mut s, FoodItem::UNKNOWN).0, wall.0);
    assert_eq!(rates(&mut s, 17).0, wall.0, "out-of-range environments too");
    c.unknown_environment = FoodItem::UNKNOWN;
    assert!(Spanet::new(&c)
        .unwrap_err()
        .to_string()
        .contains("unknown_environment"));
}

#[test]
fn batches_give_the_same_result_as_one_inference() {
    let rects: Vec<(u32, u32, u32, u32, [u8; 3])> = (0..7)
        .map(|k| {
            (
                20 + 85 * k,
                100 + 20 * k,
                50,
                30 + 5 * k,
                [(30 * k) as u8, 200, (255 - 30 * k) as u8],
            )
        })
        .collect();
    let f = frame(&rects, 400);
    let list: Vec<FoodItem> = rects
        .iter()
        .enumerate()
        .map(|(k, r)| item(&k.to_string(), r.0, r.1, r.2, r.3, 1 + (k % 3) as u8))
        .collect();
    let mut one = Spanet::new(&cfg()).unwrap();
    let mut c = cfg();
    c.max_batch = 3;
    let mut three = Spanet::new(&c).unwrap();
    let a = one.score(&f, items(list.clone())).unwrap();
    let b = three.score(&f, items(list)).unwrap();
    for (x, y) in a.items.items.iter().zip(&b.items.items) {
        for (p, q) in x.success_rates.iter().zip(&y.success_rates) {
            assert!((p - q).abs() < 1e-6);
        }
    }
}

#[test]
fn bad_items_and_frames_give_clear_results() {
    let mut s = Spanet::new(&cfg()).unwrap();
    // No items: an empty result with the frame's header.
    let f = frame(&[], 400);
    let mut none = items(Vec::new());
    none.header.stamp.sec = 3;
    let out = s.score(&f, none).unwrap();
    assert!(out.items.items.is_empty());
    assert_eq!(out.items.header.stamp.sec, 3);
    // A box outside the image and one with no area: unscored with a reason; the good one
    // next to them is scored; an edge-touching box is scored.
    let list = vec![
        item("out", 700, 100, 20, 20, 1),
        item("flat", 100, 100, 0, 20, 1),
        item("edge", 610, 450, 60, 60, 1),
        item("ok", 300, 200, 40, 40, 1),
    ];
    let out = s.score(&f, items(list)).unwrap();
    let r = &out.reports;
    assert!(
        r[0].unscored.as_deref().unwrap().contains("outside"),
        "{r:?}"
    );
    assert!(
        r[1].unscored.as_deref().unwrap().contains("no area"),
        "{r:?}"
    );
    assert!(out.items.items[0].success_rates.is_empty());
    assert!(out.items.items[1].success_rates.is_empty());
    assert_eq!(out.items.items[2].success_rates.len(), 6);
    assert_eq!(out.items.items[3].success_rates.len(), 6);
    // A depth image of zeros: rates still, but no pose, and said so.
    let z = frame(&[(300, 200, 40, 40, [10, 10, 10])], 0);
    let out = s
        .score(&z, items(vec![item("ok", 300, 200, 40, 40, 1)]))
        .unwrap();
    assert_eq!(out.items.items[0].success_rates.len(), 6);
    assert!(out.reports[0].no_depth);
    assert_eq!(out.items.items[0].pose.position.z, 0.0);
    // An empty frame: a clear error, not a panic.
    let e = s
        .score(
            &RgbdFrame::default(),
            items(vec![item("ok", 0, 0, 4, 4, 1)]),
        )
        .unwrap_err();
    assert!(matches!(e, SpanetError::Frame(_)), "{e}");
    assert!(e.to_string().contains("rgb8"), "{e}");
    // A colour image shorter than its size says.
    let mut short = frame(&[], 400);
    short.color.data.truncate(1000);
    assert!(s
        .score(&short, items(vec![item("ok", 0, 0, 4, 4, 1)]))
        .is_err());
}

#[test]
fn bad_models_are_clear_errors() {
    let t = tempfile::tempdir().unwrap();
    let card = std::fs::read_to_string(models().join("test_spanet.card.yaml")).unwrap();

    let mut c = cfg();
    c.model_path = t.path().join("missing.onnx");
    c.card_path = Some(models().join("test_spanet.card.yaml"));
    let e = Spanet::new(&c).unwrap_err();
    assert!(
        matches!(
            e,
            SpanetError::Load(feeding_onnx::LoadError::ModelMissing(_))
        ),
        "{e}"
    );

    let junk = t.path().join("junk.onnx");
    std::fs::write(&junk, b"this is not an ONNX model").unwrap();
    std::fs::write(t.path().join("junk.card.yaml"), &card).unwrap();
    c.model_path = junk;
    c.card_path = None;
    let e = Spanet::new(&c).unwrap_err();
    assert!(
        matches!(e, SpanetError::Load(feeding_onnx::LoadError::Model { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("junk.onnx"), "{e}");

    // The card says 96 px, the model takes 64.
    let wrong = t.path().join("wrong.card.yaml");
    std::fs::write(&wrong, card.replace("size: 64", "size: 96")).unwrap();
    let mut c = cfg();
    c.card_path = Some(wrong);
    let e = Spanet::new(&c).unwrap_err();
    assert!(matches!(e, SpanetError::CardMismatch { .. }), "{e}");
    assert!(e.to_string().contains("[N, 3, 96, 96]"), "{e}");

    // A card naming an output the model lacks.
    let wrong = t.path().join("wrong2.card.yaml");
    std::fs::write(&wrong, card.replace("name: features", "name: feats")).unwrap();
    let mut c = cfg();
    c.card_path = Some(wrong);
    let e = Spanet::new(&c).unwrap_err();
    assert!(e.to_string().contains("\"feats\""), "{e}");
}

#[test]
fn an_inference_run_ahead_is_used_only_for_the_same_inputs() {
    // The node runs the model on a frame's detections with each item's last known
    // environment while the classifier works; finishing the classified items with that
    // inference must give exactly what scoring them gives, and an inference made with
    // another environment, box, id or frame must not fit.
    let f = frame(
        &[
            (200, 150, 60, 60, [200, 40, 40]),
            (400, 300, 40, 80, [40, 200, 40]),
        ],
        420,
    );
    let classified = {
        let mut a = items(vec![
            item("a", 200, 150, 60, 60, FoodItem::WALL),
            item("b", 400, 300, 40, 80, FoodItem::UNKNOWN),
        ]);
        a.plate.found = true;
        a.plate.table_plane = [0.0, 0.0, 0.43];
        a
    };
    let mut s = Spanet::new(&cfg()).unwrap();
    let direct = s.score(&f, classified.clone()).unwrap();
    // Ahead: the detections (no plate) with the environments of the last frame; "b" was
    // ISOLATED there, which is also what UNKNOWN is scored as.
    let mut ahead_items = classified.clone();
    ahead_items.plate = Default::default();
    ahead_items.items[1].environment = FoodItem::ISOLATED;
    let ahead = s.infer_items(&f, &ahead_items).unwrap();
    assert!(s.fits(&ahead, &f, &classified));
    let finished = s.finish(&f, classified.clone(), ahead);
    assert_eq!(finished, direct);
    assert!(finished.reports[1].environment_assumed);
    assert!(finished.items.items[0].pose.position.z > 0.0);

    let mut misfits = |change: &dyn Fn(&mut FoodItemArray, &mut RgbdFrame)| {
        let (mut it, mut fr) = (classified.clone(), f.clone());
        change(&mut it, &mut fr);
        let inf = s.infer_items(&f, &classified).unwrap();
        !s.fits(&inf, &fr, &it)
    };
    assert!(misfits(&|it, _| it.items[0].environment = FoodItem::STACK));
    assert!(misfits(&|it, _| it.items[1].bbox.width += 1));
    assert!(misfits(&|it, _| it.items[0].id = "c".into()));
    assert!(misfits(&|it, _| {
        it.items.pop();
    }));
    assert!(misfits(&|_, fr| fr.header.stamp.nanosec += 1));
    assert!(
        !misfits(&|it, _| it.items[1].environment = 17),
        "out of range = the default"
    );
}

#[test]
fn batches_are_padded_to_a_few_warmed_up_sizes() {
    use feeding_spanet::batch_bucket;
    assert_eq!(
        (1..=16).map(|m| batch_bucket(m, 16)).collect::<Vec<_>>(),
        [1, 2, 4, 4, 8, 8, 8, 8, 16, 16, 16, 16, 16, 16, 16, 16]
    );
    assert_eq!(batch_bucket(5, 6), 6);
    assert_eq!(batch_bucket(0, 8), 1);
    let mut c = cfg();
    c.max_batch = 6;
    let mut s = Spanet::new(&c).unwrap();
    assert_eq!(s.batch_sizes(), [1, 2, 4, 6]);
    // Padding does not change an item's outputs: three items in one (padded) batch of 4
    // against each alone.
    let size = s.card().input.size as usize;
    let plane = 3 * size * size;
    let image: Vec<f32> = (0..3 * plane)
        .map(|i| ((i * 7919) % 256) as f32 / 255.0)
        .collect();
    let env: Vec<f32> = (0..3)
        .flat_map(|k| {
            let mut e = [0f32; 3];
            e[k] = 1.0;
            e
        })
        .collect();
    let (rates, _) = s.run_batch(image.clone(), env.clone(), 3).unwrap();
    assert_eq!(
        rates.len(),
        30,
        "rates for the three items only, not the padding"
    );
    for k in 0..3 {
        let (alone, _) = s
            .run_batch(
                image[k * plane..(k + 1) * plane].to_vec(),
                env[k * 3..k * 3 + 3].to_vec(),
                1,
            )
            .unwrap();
        for (p, q) in alone.iter().zip(&rates[k * 10..k * 10 + 10]) {
            assert!(
                (p - q).abs() < 1e-5,
                "item {k}: {alone:?} alone, {:?} in the batch",
                &rates[k * 10..k * 10 + 10]
            );
        }
    }
    // More items than max_batch in one call: a clear error, not a larger shape.
    let err = s
        .run_batch(vec![0.0; 7 * plane], vec![0.0; 21], 7)
        .unwrap_err()
        .to_string();
    assert!(err.contains("batch of 7 (at most 6)"), "{err}");
}

/// The frame of [`frame`] with a 48 x 32 px block `raise_mm` nearer the camera than the
/// 420 mm table, its long side at `angle_deg` from the image x axis, centred at (cx, cy).
fn frame_with_block(cx: f64, cy: f64, angle_deg: f64, raise_mm: u16) -> RgbdFrame {
    let mut f = frame(&[], 420);
    add_block(&mut f, cx, cy, angle_deg, raise_mm);
    f
}

/// The x axis of the pose's orientation, in the optical frame.
fn pose_x_axis(it: &FoodItem) -> [f64; 3] {
    let q = &it.pose.orientation;
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + z * w),
        2.0 * (x * z - y * w),
    ]
}

#[test]
fn a_plainly_long_item_takes_its_axis_from_its_shape_in_depth() {
    let mut s = Spanet::new(&cfg()).unwrap();
    let mut plate_items = items(vec![item("block", 280, 200, 80, 80, FoodItem::ISOLATED)]);
    plate_items.plate.found = true;
    plate_items.plate.table_plane = [0.0, 0.0, 0.42];
    // The test model's axis runs from crop (0.3, 0.2) to (0.7, 0.8): 56 deg in the image.
    // The block lies at 30 deg: the pose and the axis points follow the block.
    let out = s
        .score(
            &frame_with_block(320.0, 240.0, 30.0, 20),
            plate_items.clone(),
        )
        .unwrap();
    let it = &out.items.items[0];
    let x = pose_x_axis(it);
    let (c, sn) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    assert!((x[0] * c + x[1] * sn).abs() > 0.999, "pose x {x:?}");
    let p = &it.skewer_axis_px;
    let (dx, dy) = (p[1].x - p[0].x, p[1].y - p[0].y);
    let len = (dx * dx + dy * dy).sqrt();
    assert!((dx * c + dy * sn).abs() / len > 0.999, "axis {p:?}");
    assert!(
        (len - 48.0).abs() < 3.0,
        "axis length {len} px for a 48 px block"
    );
    // The rates are SPANet's all the same.
    assert_eq!(it.success_rates.len(), 6);

    // A block 3 mm high is no shape to read (a leaf lying flat): SPANet's axis.
    let out = s
        .score(
            &frame_with_block(320.0, 240.0, 30.0, 3),
            plate_items.clone(),
        )
        .unwrap();
    let p = &out.items.items[0].skewer_axis_px;
    // The crop is 96 px square about the box centre (320, 240).
    let bx = 320.0 - 96.0 / 2.0;
    assert!((p[0].x - (bx + 0.3 * 96.0)).abs() < 1e-3, "{p:?}");
    // With the option off, SPANet's axis always.
    let mut off = cfg();
    off.shape_axis_min_elongation = 0.0;
    let mut s_off = Spanet::new(&off).unwrap();
    let out = s_off
        .score(&frame_with_block(320.0, 240.0, 30.0, 20), plate_items)
        .unwrap();
    let p = &out.items.items[0].skewer_axis_px;
    assert!((p[0].x - (bx + 0.3 * 96.0)).abs() < 1e-3, "{p:?}");
}

#[test]
fn the_forque_in_view_is_not_read_as_the_items_shape() {
    // The wrist camera always sees the forque. A block at 70 deg, and beside it, touching it
    // in the image, the forque's tines (30 x 55 px, 250 mm above the table) inside the
    // item's box grown by a quarter: before the occluder cut the forque was joined to the
    // block's surface and turned its axis (plate 410034: a carrot's axis 50 deg off, VS90
    // performed as VS0 three times).
    let mut s = Spanet::new(&cfg()).unwrap();
    let mut plate_items = items(vec![item("block", 290, 200, 60, 80, FoodItem::ISOLATED)]);
    plate_items.plate.found = true;
    plate_items.plate.table_plane = [0.0, 0.0, 0.42];
    let mut f = frame(&[], 420);
    add_block(&mut f, 320.0, 240.0, 70.0, 20);
    let fork = (420u16 - 250).to_le_bytes();
    for y in 235..290u32 {
        for x in 338..368u32 {
            let i = ((y * 640 + x) * 2) as usize;
            f.depth.data[i..i + 2].copy_from_slice(&fork);
        }
    }
    let out = s.score(&f, plate_items.clone()).unwrap();
    let it = &out.items.items[0];
    let p = &it.skewer_axis_px;
    let angle = (p[1].y - p[0].y)
        .atan2(p[1].x - p[0].x)
        .to_degrees()
        .rem_euclid(180.0);
    assert!((angle - 70.0).abs() < 8.0, "axis at {angle} deg: {p:?}");
    // The pose is at the block's top (400 mm).
    assert!(
        (it.pose.position.z - 0.400).abs() < 0.003,
        "depth {}",
        it.pose.position.z
    );
    // With the cut raised over the forque, the forque is read again (the test can fail).
    let mut high = cfg();
    high.max_food_height_m = 0.3;
    let out = Spanet::new(&high).unwrap().score(&f, plate_items).unwrap();
    let p = &out.items.items[0].skewer_axis_px;
    let angle = (p[1].y - p[0].y)
        .atan2(p[1].x - p[0].x)
        .to_degrees()
        .rem_euclid(180.0);
    assert!(
        (angle - 70.0).abs() > 8.0,
        "axis at {angle} deg with the forque read"
    );
}

/// Adds a 48 x 32 px block raised `raise_mm` at (cx, cy), turned `angle_deg`, to `f`.
fn add_block(f: &mut RgbdFrame, cx: f64, cy: f64, angle_deg: f64, raise_mm: u16) {
    let (c, s) = (angle_deg.to_radians().cos(), angle_deg.to_radians().sin());
    let near = (420 - raise_mm).to_le_bytes();
    for y in 0..480u32 {
        for x in 0..640u32 {
            let (dx, dy) = (f64::from(x) - cx, f64::from(y) - cy);
            let (along, across) = (dx * c + dy * s, -dx * s + dy * c);
            if along.abs() <= 24.0 && across.abs() <= 16.0 {
                let i = ((y * 640 + x) * 2) as usize;
                f.depth.data[i..i + 2].copy_from_slice(&near);
            }
        }
    }
}

#[test]
fn the_shape_axis_reads_past_a_box_cut_short_and_ignores_a_neighbour_in_the_box() {
    let mut s = Spanet::new(&cfg()).unwrap();
    let axis_angle = |out: &feeding_spanet::Scored| {
        let p = &out.items.items[0].skewer_axis_px;
        (p[1].y - p[0].y)
            .atan2(p[1].x - p[0].x)
            .to_degrees()
            .rem_euclid(180.0)
    };
    // A block at 120 deg; the detector's box is a 36 px square on its middle, cut short of
    // its ends: the part inside is only 1.33 times as long as wide, under the 1.35 that
    // makes an axis plain (SPANet's test axis, 56 deg, would be taken).
    let mut f = frame(&[], 420);
    add_block(&mut f, 320.0, 240.0, 120.0, 20);
    let mut tight = items(vec![item("block", 302, 222, 36, 36, FoodItem::ISOLATED)]);
    tight.plate.found = true;
    tight.plate.table_plane = [0.0, 0.0, 0.42];
    let out = s.score(&f, tight).unwrap();
    assert!(
        (axis_angle(&out) - 120.0).abs() < 2.0,
        "axis {:.1} deg",
        axis_angle(&out)
    );

    // A block at 0 deg whose box also holds the end of a neighbour at 90 deg, apart from
    // it: the neighbour's points would pull the axis round; they are not joined to it.
    let mut f = frame(&[], 420);
    add_block(&mut f, 300.0, 240.0, 0.0, 20);
    add_block(&mut f, 352.0, 262.0, 90.0, 20);
    let mut two = items(vec![item("block", 272, 220, 64, 48, FoodItem::ISOLATED)]);
    two.plate.found = true;
    two.plate.table_plane = [0.0, 0.0, 0.42];
    let out = s.score(&f, two).unwrap();
    let a = axis_angle(&out);
    assert!(a.min(180.0 - a) < 2.0, "axis {a:.1} deg");
}
