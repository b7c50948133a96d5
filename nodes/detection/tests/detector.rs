//! The detector through ONNX Runtime on the test model (`models/test_detector.onnx`, built
//! by `training/make_test_detector.py`): known boxes on a synthetic plate, stable ids, and
//! bad inputs (missing model, not ONNX, card/model shape mismatch, empty frame).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use feeding_detection::{DetectError, Detector, DetectorConfig, PostConfig};
use feeding_msgs::feeding::RgbdFrame;
use feeding_msgs::sensor_msgs::Image;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn cfg() -> DetectorConfig {
    DetectorConfig {
        model_path: models().join("test_detector.onnx"),
        card_path: None,
        runtime_path: None,
        post: PostConfig {
            score_threshold: 0.3,
            nms_threshold: 0.3,
            max_detections: 50,
        },
        threads: 1,
        class_names: Vec::new(),
    }
}

/// A white 640x480 frame with filled rectangles (x, y, w, h, rgb).
fn frame(rects: &[(u32, u32, u32, u32, [u8; 3])]) -> RgbdFrame {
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
    f.header.stamp.sec = 7;
    f.color = Image {
        width: w,
        height: h,
        encoding: "rgb8".into(),
        step: w * 3,
        data,
        ..Image::default()
    };
    f
}

#[test]
fn known_boxes_on_a_synthetic_plate() {
    let mut d = Detector::new(&cfg()).unwrap();
    assert!(d.runtime_path.to_string_lossy().contains("libonnxruntime"));
    // A red square exactly on anchor (col 3, row 2) of the 320x240 input: image px
    // (96, 64)..(160, 128); a green one on anchor (col 12, row 9): (384, 288)..(448, 352).
    let f = frame(&[
        (96, 64, 64, 64, [255, 0, 0]),
        (384, 288, 64, 64, [0, 200, 0]),
    ]);
    let out = d.process(&f).unwrap();
    assert_eq!(out.header, f.header);
    let got: Vec<(String, [u32; 4])> = out
        .items
        .iter()
        .map(|i| {
            let b = &i.bbox;
            (i.label.clone(), [b.x_offset, b.y_offset, b.width, b.height])
        })
        .collect();
    assert_eq!(
        got,
        // Best first: green (0, 200, 0) is darker than red (255, 0, 0).
        vec![
            ("green_food".to_owned(), [384, 288, 64, 64]),
            ("red_food".to_owned(), [96, 64, 64, 64]),
        ],
        "{:?}",
        out.items
    );
    assert!((out.items[1].detection_score - 2.0 / 3.0).abs() < 1e-3);
    assert!((out.items[0].detection_score - (2.0 + 55.0 / 255.0) / 3.0).abs() < 1e-3);
    // Same plate, moved 6 px: same ids.
    let ids: Vec<String> = out.items.iter().map(|i| i.id.clone()).collect();
    let f2 = frame(&[
        (102, 64, 64, 64, [255, 0, 0]),
        (384, 294, 64, 64, [0, 200, 0]),
    ]);
    let out2 = d.process(&f2).unwrap();
    let mut ids2: Vec<(String, String)> = out2
        .items
        .iter()
        .map(|i| (i.label.clone(), i.id.clone()))
        .collect();
    ids2.sort();
    assert_eq!(ids2[0], ("green_food".to_owned(), ids[0].clone()));
    assert_eq!(
        ids2.last().unwrap(),
        &("red_food".to_owned(), ids[1].clone())
    );
    // An empty plate: no items; an empty frame: a clear error.
    assert!(d.process(&frame(&[])).unwrap().items.is_empty());
    let e = d.process(&RgbdFrame::default()).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
}

#[test]
fn class_names_can_be_overridden() {
    let mut c = cfg();
    c.class_names = vec!["carrot".into(), "broccoli".into(), "blueberry".into()];
    let mut d = Detector::new(&c).unwrap();
    let out = d.process(&frame(&[(96, 64, 64, 64, [255, 0, 0])])).unwrap();
    assert_eq!(out.items[0].label, "carrot");
    c.class_names = vec!["one".into()];
    let e = Detector::new(&c).unwrap_err();
    assert!(e.to_string().contains("class_names"), "{e}");
}

#[test]
fn bad_models_are_clear_errors() {
    let t = tempfile::tempdir().unwrap();
    let card = std::fs::read_to_string(models().join("test_detector.card.yaml")).unwrap();

    let mut c = cfg();
    c.model_path = t.path().join("missing.onnx");
    c.card_path = Some(models().join("test_detector.card.yaml"));
    let e = Detector::new(&c).unwrap_err();
    assert!(
        matches!(
            e,
            DetectError::Load(feeding_onnx::LoadError::ModelMissing(_))
        ),
        "{e}"
    );
    assert!(e.to_string().contains("missing.onnx"), "{e}");

    let junk = t.path().join("junk.onnx");
    std::fs::write(&junk, b"this is not an ONNX model").unwrap();
    std::fs::write(t.path().join("junk.card.yaml"), &card).unwrap();
    c.model_path = junk;
    c.card_path = None;
    let e = Detector::new(&c).unwrap_err();
    assert!(
        matches!(e, DetectError::Load(feeding_onnx::LoadError::Model { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("junk.onnx"), "{e}");

    let wrong = t.path().join("wrong.card.yaml");
    std::fs::write(
        &wrong,
        card.replace("shape: [1, 3, 240, 320]", "shape: [1, 3, 480, 640]"),
    )
    .unwrap();
    let mut c = cfg();
    c.card_path = Some(wrong);
    let e = Detector::new(&c).unwrap_err();
    assert!(matches!(e, DetectError::CardMismatch { .. }), "{e}");
    assert!(e.to_string().contains("[1, 3, 240, 320]"), "{e}");

    let mut c = cfg();
    c.card_path = Some(t.path().join("nope.card.yaml"));
    assert!(matches!(
        Detector::new(&c).unwrap_err(),
        DetectError::Card(_)
    ));
}
