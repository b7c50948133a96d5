//! `feeding replay` on a committed recording of the simulated demo plate
//! (`tests/golden/plate_demo.mcap`: the RealSense topics as `feeding bag record` took them
//! from the MuJoCo bridge): two runs give the same messages byte for byte, and the scored
//! items match the golden file `tests/golden/plate_demo.replay.jsonl` (values rounded; no
//! wall-clock time anywhere). After a deliberate change (a retrained model, new figures),
//! rewrite the golden file with `FEEDING_UPDATE_GOLDEN=1 cargo test --release -p
//! feeding-cli --test replay_golden` and review its diff.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use feeding_cli::bag::reader::BagReader;
use feeding_cli::replay::{replay, ReplayConfig, OUTPUT_TOPICS};
use feeding_msgs::feeding::FoodItemArray;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn config() -> ReplayConfig {
    // Relative model paths in config/ are relative to the repo root.
    let mut c = ReplayConfig::from_config_dir(&root().join("config"));
    for (node, file) in [
        ("detection", "models/detector.onnx"),
        ("spanet", "models/spanet.onnx"),
    ] {
        let p = root().join(file);
        c.overrides
            .push((node.into(), "model_path".into(), p.display().to_string()));
    }
    c
}

fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let mut r = BagReader::open(path).unwrap();
    let mut out = Vec::new();
    while let Some(m) = r.next_message() {
        let m = m.unwrap();
        out.push((m.channel.topic.clone(), m.log_time, m.data.to_vec()));
    }
    out
}

fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// One line per output message, values rounded so the text is stable.
fn canonical(msgs: &[(String, u64, Vec<u8>)]) -> String {
    let mut out = String::new();
    for (topic, log_time, data) in msgs {
        let a: FoodItemArray = feeding_msgs::cdr::decode(data).unwrap();
        let items: Vec<serde_json::Value> = a
            .items
            .iter()
            .map(|i| {
                let p = &i.pose.position;
                let q = &i.pose.orientation;
                serde_json::json!({
                    "id": i.id,
                    "label": i.label,
                    "score": r4(f64::from(i.detection_score)),
                    "box": [i.bbox.x_offset, i.bbox.y_offset, i.bbox.width, i.bbox.height],
                    "env": i.environment,
                    "rates": i.success_rates.iter().map(|r| r4(f64::from(*r))).collect::<Vec<_>>(),
                    "axis_px": i.skewer_axis_px.iter().map(|p| [r4(p.x), r4(p.y)]).collect::<Vec<_>>(),
                    "position": [r4(p.x), r4(p.y), r4(p.z)],
                    "orientation": [r4(q.x), r4(q.y), r4(q.z), r4(q.w)],
                })
            })
            .collect();
        let line = serde_json::json!({
            "topic": topic,
            "log_time": log_time,
            "stamp": [a.header.stamp.sec, a.header.stamp.nanosec],
            "frame_id": a.header.frame_id,
            "plate": {
                "found": a.plate.found,
                "circle": [r4(f64::from(a.plate.center_u)), r4(f64::from(a.plate.center_v)), r4(f64::from(a.plate.radius_px))],
            },
            "items": items,
        });
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

/// Inference results (rates, axes, poses) move in their last digits with the CPU ONNX
/// Runtime's kernels are chosen for (the same model and inputs gave 371.4409 on one x86-64
/// machine and 371.4408 on another): fractional numbers may differ by this much. Every
/// integer (boxes, environments, stamps), string and count must be equal; two replays on
/// the same machine are compared exactly above.
const FRACTION_TOLERANCE: f64 = 2e-3;

fn json_diffs(got: &serde_json::Value, want: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (got, want) {
        (Value::Number(g), Value::Number(w)) if !(g.is_f64() && w.is_f64()) => {
            if g != w {
                out.push(format!("{at}: {g} != {w}"));
            }
        }
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (
                g.as_f64().unwrap_or(f64::NAN),
                w.as_f64().unwrap_or(f64::NAN),
            );
            let d = (g - w).abs();
            if d.is_nan() || d > FRACTION_TOLERANCE {
                out.push(format!("{at}: {g} != {w}"));
            }
        }
        (Value::Array(g), Value::Array(w)) => {
            if g.len() != w.len() {
                out.push(format!("{at}: {} elements != {}", g.len(), w.len()));
            }
            for (k, (a, b)) in g.iter().zip(w).enumerate() {
                json_diffs(a, b, &format!("{at}[{k}]"), out);
            }
        }
        (Value::Object(g), Value::Object(w)) => {
            let keys: std::collections::BTreeSet<&String> = g.keys().chain(w.keys()).collect();
            for key in keys {
                match (g.get(key), w.get(key)) {
                    (Some(a), Some(b)) => json_diffs(a, b, &format!("{at}.{key}"), out),
                    _ => out.push(format!("{at}.{key}: present on one side only")),
                }
            }
        }
        (g, w) if g == w => {}
        (g, w) => out.push(format!("{at}: {g} != {w}")),
    }
}

#[test]
fn replay_is_deterministic_and_matches_the_golden_output() {
    let input = root().join("tests/golden/plate_demo.mcap");
    let t = tempfile::tempdir().unwrap();
    let (a, b) = (t.path().join("a.mcap"), t.path().join("b.mcap"));
    let s1 = replay(&input, &a, &config()).unwrap();
    let s2 = replay(&input, &b, &config()).unwrap();
    assert_eq!(s1, s2);
    assert!(s1.frames >= 5, "{s1:?}");
    assert_eq!(s1.dropped_count, 0, "{s1:?}");
    assert_eq!(s1.items_unscored, 0, "{s1:?}");
    let (ma, mb) = (messages(&a), messages(&b));
    assert_eq!(ma.len() as u64, s1.frames * 3);
    assert_eq!(ma, mb, "two replays of the same bag differ");
    for (k, m) in ma.iter().enumerate() {
        assert_eq!(m.0, OUTPUT_TOPICS[k % 3]);
    }
    // Every scored item has an environment and six rates.
    for (topic, _, data) in ma.iter().filter(|m| m.0 == OUTPUT_TOPICS[2]) {
        let arr: FoodItemArray = feeding_msgs::cdr::decode(data).unwrap();
        assert!(!arr.items.is_empty(), "{topic}: no items");
        for i in &arr.items {
            assert_eq!(i.success_rates.len(), 6, "{i:?}");
            assert_eq!(i.skewer_axis_px.len(), 2, "{i:?}");
        }
    }
    let got = canonical(&ma);
    let golden = root().join("tests/golden/plate_demo.replay.jsonl");
    if std::env::var_os("FEEDING_UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &got).unwrap();
    }
    let want = std::fs::read_to_string(&golden).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (FEEDING_UPDATE_GOLDEN=1 writes it)",
            golden.display()
        )
    });
    for (k, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        let (gv, wv): (serde_json::Value, serde_json::Value) = (
            serde_json::from_str(g).unwrap(),
            serde_json::from_str(w).unwrap(),
        );
        let mut diffs = Vec::new();
        json_diffs(&gv, &wv, "", &mut diffs);
        assert!(
            diffs.is_empty(),
            "line {} of {} differs: {}",
            k + 1,
            golden.display(),
            diffs.join("; ")
        );
    }
    assert_eq!(got.lines().count(), want.lines().count());
}

#[test]
fn a_bag_without_camera_topics_is_a_clear_error() {
    let t = tempfile::tempdir().unwrap();
    let input = t.path().join("empty.mcap");
    let w = feeding_cli::bag::writer::BagWriter::create(
        &input,
        feeding_cli::bag::writer::Compression::None,
        1 << 20,
    )
    .unwrap();
    w.finish().unwrap();
    let e = replay(&input, &t.path().join("out.mcap"), &config()).unwrap_err();
    assert!(e.to_string().contains("/feeding/rgbd"), "{e}");
    let e = replay(
        &t.path().join("missing.mcap"),
        &t.path().join("o.mcap"),
        &config(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("missing.mcap"), "{e}");
}
