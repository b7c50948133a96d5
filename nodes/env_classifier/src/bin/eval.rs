//! `feeding-env-classifier-eval DIR [--params-file FILE]... [-p NAME:=VALUE]... [--verbose]`:
//! classifies an evaluation set written by `tools/render_eval_set.py` (one frame per plate,
//! no smoothing) and prints the confusion matrix against the simulator's ground truth and
//! the accuracy. The last stdout line is a JSON summary for scripts.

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
    let mut cli: Vec<(String, String)> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--params-file" => {
                files.push(args.next().context("--params-file needs a file")?.into())
            }
            "--verbose" | "-v" => verbose = true,
            "-p" => {
                let kv = args.next().context("-p needs name:=value")?;
                let (k, v) = kv.split_once(":=").context("-p needs name:=value")?;
                cli.push((k.to_owned(), v.to_owned()));
            }
            "-h" | "--help" => {
                println!("usage: feeding-env-classifier-eval DIR [--params-file FILE]... [-p NAME:=VALUE]... [--verbose]");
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
    for stem in &index.plates {
        let (meta, frame, items) = load(&dir, stem)?;
        let c = classify_frame(&cfg, &frame, &items)?;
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
    Ok(())
}
