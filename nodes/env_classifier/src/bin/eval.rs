//! `feeding-env-classifier-eval DIR [--params-file FILE]... [-p NAME:=VALUE]... [--verbose]
//! [--dump FILE] [--reps N]`: classifies an evaluation set written by
//! `tools/render_eval_set.py` (one frame per plate, no smoothing) and prints the confusion
//! matrix against the simulator's ground truth and the accuracy. The last stdout line is a
//! JSON summary for scripts.
//!
//! `--dump FILE` writes, per plate, what the classifier found (plate circle, table plane,
//! every item's label, sectors and fractions) and how long `classify_frame` took (the
//! median of `--reps` runs, default 1): the reference that `bench/env_classifier_py.py`,
//! the same algorithm in Python OpenCV/NumPy, is compared against.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use feeding_env_classifier::{classify_frame, params, Config};
use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::{CameraInfo, Image, RegionOfInterest};
use serde::Deserialize;

#[derive(Deserialize)]
struct Index {
    plates: Vec<String>,
}

#[derive(Deserialize)]
struct PlateMeta {
    seed: i64,
    width: u32,
    height: u32,
    k: [f64; 9],
    items: Vec<ItemMeta>,
}

#[derive(Deserialize)]
struct ItemMeta {
    id: String,
    food: String,
    environment: u8,
    #[serde(rename = "box")]
    bbox: [u32; 4],
}

const NAMES: [&str; 4] = ["unknown", "isolated", "wall", "stack"];

fn load(dir: &Path, stem: &str) -> anyhow::Result<(PlateMeta, RgbdFrame, FoodItemArray)> {
    let meta: PlateMeta = serde_json::from_slice(
        &std::fs::read(dir.join(format!("{stem}.json"))).with_context(|| format!("{stem}.json"))?,
    )
    .with_context(|| format!("{stem}.json"))?;
    let rgb =
        std::fs::read(dir.join(format!("{stem}.rgb"))).with_context(|| format!("{stem}.rgb"))?;
    let depth = std::fs::read(dir.join(format!("{stem}.depth")))
        .with_context(|| format!("{stem}.depth"))?;
    let (w, h) = (meta.width, meta.height);
    let mut frame = RgbdFrame {
        color: Image {
            height: h,
            width: w,
            encoding: "rgb8".into(),
            step: w * 3,
            data: rgb,
            ..Image::default()
        },
        depth: Image {
            height: h,
            width: w,
            encoding: "16UC1".into(),
            step: w * 2,
            data: depth,
            ..Image::default()
        },
        camera_info: CameraInfo {
            height: h,
            width: w,
            k: meta.k,
            ..CameraInfo::default()
        },
        ..RgbdFrame::default()
    };
    frame.header.stamp.sec = meta.seed as i32;
    let items = FoodItemArray {
        header: frame.header.clone(),
        items: meta
            .items
            .iter()
            .map(|it| FoodItem {
                id: it.id.clone(),
                label: it.food.clone(),
                detection_score: 1.0,
                bbox: RegionOfInterest {
                    x_offset: it.bbox[0],
                    y_offset: it.bbox[1],
                    width: it.bbox[2],
                    height: it.bbox[3],
                    do_rectify: false,
                },
                ..FoodItem::default()
            })
            .collect(),
        ..FoodItemArray::default()
    };
    Ok((meta, frame, items))
}

fn main() -> anyhow::Result<()> {
    let mut dir = None;
    let mut files: Vec<PathBuf> = Vec::new();
    let mut verbose = false;
    let mut dump: Option<PathBuf> = None;
    let mut reps: usize = 1;
    let mut cli: Vec<(String, String)> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--params-file" => {
                files.push(args.next().context("--params-file needs a file")?.into())
            }
            "--verbose" | "-v" => verbose = true,
            "--dump" => dump = Some(args.next().context("--dump needs a file")?.into()),
            "--reps" => {
                let n = args.next().context("--reps needs a count")?;
                reps = n
                    .parse()
                    .ok()
                    .filter(|&r| r >= 1)
                    .with_context(|| format!("--reps {n:?}: not a count >= 1"))?;
            }
            "-p" => {
                let kv = args.next().context("-p needs name:=value")?;
                let (k, v) = kv.split_once(":=").context("-p needs name:=value")?;
                cli.push((k.to_owned(), v.to_owned()));
            }
            "-h" | "--help" => {
                println!("usage: feeding-env-classifier-eval DIR [--params-file FILE]... [-p NAME:=VALUE]... [--verbose] [--dump FILE] [--reps N]");
                return Ok(());
            }
            _ if dir.is_none() => dir = Some(PathBuf::from(a)),
            other => bail!("unexpected argument {other:?}"),
        }
    }
    let dir = dir.context("usage: feeding-env-classifier-eval DIR [--params-file FILE]...")?;
    let resolved =
        feeding_node_shell::Params::resolve("/", "env_classifier", &params::decls(), &files, &cli)?;
    let cfg: Config = params::config(&resolved)?;
    let index: Index = serde_json::from_slice(
        &std::fs::read(dir.join("index.json"))
            .with_context(|| format!("{}/index.json", dir.display()))?,
    )?;
    // confusion[truth][predicted], 0 = unknown.
    let mut confusion = [[0u64; 4]; 4];
    let mut no_plate = 0u64;
    let t0 = std::time::Instant::now();
    let mut dumped = Vec::new();
    for stem in &index.plates {
        let (meta, frame, items) = load(&dir, stem)?;
        let mut times_ms = Vec::with_capacity(reps);
        let mut c = None;
        for _ in 0..reps {
            let t = std::time::Instant::now();
            c = Some(classify_frame(&cfg, &frame, &items)?);
            times_ms.push(t.elapsed().as_secs_f64() * 1000.0);
        }
        let c = c.context("no classification ran")?;
        times_ms.sort_by(f64::total_cmp);
        if dump.is_some() {
            dumped.push(dump_plate(stem, times_ms[times_ms.len() / 2], &c));
        }
        if let Some(reason) = &c.no_plate {
            no_plate += 1;
            eprintln!("{stem} (seed {}): no plate: {reason}", meta.seed);
        }
        if verbose {
            let p = &c.items.plate;
            eprintln!(
                "{stem}: plate found {} at ({:.1}, {:.1}) r {:.1} px, plane {:?}",
                p.found, p.center_u, p.center_v, p.radius_px, p.table_plane
            );
        }
        for (it, rep) in meta.items.iter().zip(&c.reports) {
            let truth = usize::from(it.environment.min(3));
            let pred = usize::from(rep.raw.min(3));
            confusion[truth][pred] += 1;
            if verbose || (truth != pred && std::env::var_os("EVAL_SHOW_ERRORS").is_some()) {
                let sectors: String = rep
                    .sectors
                    .iter()
                    .map(|s| match (s.counted, s.touches_rim, s.occupied) {
                        (false, _, _) => '.',
                        (_, true, _) => 'R',
                        (_, _, true) => '#',
                        _ => '-',
                    })
                    .collect();
                let heights: Vec<String> = rep
                    .sectors
                    .iter()
                    .map(|s| format!("{:.0}", s.median_height_mm))
                    .collect();
                eprintln!(
                    "{stem} {:>8} {:>13} truth {:>8} got {:>8} {} rim {} food {} occ {:.2} px {} [{sectors}] h [{}]{}",
                    it.id,
                    it.food,
                    NAMES[truth],
                    NAMES[pred],
                    if truth == pred { "  " } else { "XX" },
                    u8::from(rep.near_rim),
                    u8::from(rep.near_food),
                    rep.occupied_fraction,
                    rep.item_pixels,
                    heights.join(" "),
                    rep.unknown_reason.as_deref().map(|r| format!(" ({r})")).unwrap_or_default()
                );
            }
        }
    }
    let total: u64 = confusion.iter().flatten().sum();
    let right: u64 = (0..4).map(|k| confusion[k][k]).sum();
    let accuracy = if total > 0 {
        right as f64 / total as f64
    } else {
        0.0
    };
    println!(
        "{} plates, {total} items, {no_plate} plates without a plate found, {:.1} ms per plate",
        index.plates.len(),
        t0.elapsed().as_secs_f64() * 1000.0 / index.plates.len().max(1) as f64
    );
    println!("confusion (rows: truth, columns: classifier)");
    println!(
        "{:>10} {:>8} {:>8} {:>8} {:>8}",
        "", NAMES[0], NAMES[1], NAMES[2], NAMES[3]
    );
    for (t, row) in confusion.iter().enumerate().skip(1) {
        println!(
            "{:>10} {:>8} {:>8} {:>8} {:>8}",
            NAMES[t], row[0], row[1], row[2], row[3]
        );
    }
    println!("accuracy {accuracy:.3} ({right}/{total})");
    let summary = serde_json::json!({
        "plates": index.plates.len(),
        "items": total,
        "correct": right,
        "accuracy": accuracy,
        "no_plate": no_plate,
        "confusion": confusion,
    });
    println!("{summary}");
    if let Some(path) = dump {
        let doc = serde_json::json!({ "classifier": "rust", "reps": reps, "plates": dumped });
        std::fs::write(&path, serde_json::to_vec_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// One plate of the `--dump` file. NaN heights (no data) become `null`.
fn dump_plate(
    stem: &str,
    classify_ms: f64,
    c: &feeding_env_classifier::Classification,
) -> serde_json::Value {
    let p = &c.items.plate;
    let num = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    serde_json::json!({
        "stem": stem,
        "classify_ms": classify_ms,
        "no_plate": c.no_plate.as_ref().map(|r| r.to_string()),
        "plate": {
            "found": p.found,
            "center_u": p.center_u,
            "center_v": p.center_v,
            "radius_px": p.radius_px,
            "table_plane": p.table_plane,
        },
        "items": c.reports.iter().map(|r| serde_json::json!({
            "id": r.id,
            "raw": r.raw,
            "near_rim": r.near_rim,
            "near_food": r.near_food,
            "occupied_fraction": num(r.occupied_fraction),
            "item_pixels": r.item_pixels,
            "unknown_reason": r.unknown_reason,
            "sectors": r.sectors.iter().map(|s| serde_json::json!({
                "counted": s.counted,
                "touches_rim": s.touches_rim,
                "occupied": s.occupied,
                "median_height_mm": num(s.median_height_mm),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}
