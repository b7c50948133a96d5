//! Benchmark helper (bench/perception.py runs it): times each perception stage on the
//! frames of a recording, in process, as `feeding replay` runs them, and SPANet inference
//! alone on a fixed batch (the same batch shape the Python peers time), and the environment
//! classifier's frame-level and per-item halves apart. Prints one JSON object: per stage
//! p50/p99 in ms, items per frame, and the inference figures.
//!
//! `cargo run --release -p feeding-cli --example perception_stages -- BAG [--reps N]
//!  [--config-dir DIR] [--batch N] [-p NODE:NAME:=VALUE ...]`

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use feeding_cli::replay::{for_each_frame, Pipeline, ReplayConfig, ReplaySummary};
use feeding_msgs::feeding::RgbdFrame;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k.min(v.len() - 1)]
}

fn stats(v: &[Duration]) -> serde_json::Value {
    let mut ms: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    serde_json::json!({
        "n": ms.len(),
        "p50_ms": percentile(&mut ms, 0.5),
        "p99_ms": percentile(&mut ms, 0.99),
        "max_ms": percentile(&mut ms, 1.0),
    })
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut bag: Option<PathBuf> = None;
    let mut reps = 20usize;
    let mut batch = 6usize;
    let mut config_dir = PathBuf::from("config");
    let mut overrides = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--reps" => reps = args.next().context("--reps N")?.parse()?,
            "--batch" => batch = args.next().context("--batch N")?.parse()?,
            "--config-dir" => config_dir = args.next().context("--config-dir DIR")?.into(),
            "-p" => {
                let p = args.next().context("-p NODE:NAME:=VALUE")?;
                let Some((node, rest)) = p.split_once(':') else {
                    bail!("-p {p:?} is not NODE:NAME:=VALUE");
                };
                let Some((k, v)) = rest.split_once(":=") else {
                    bail!("-p {p:?} is not NODE:NAME:=VALUE");
                };
                overrides.push((node.to_owned(), k.to_owned(), v.to_owned()));
            }
            _ if bag.is_none() => bag = Some(a.into()),
            _ => bail!("unexpected argument {a:?}"),
        }
    }
    let bag = bag.context("usage: perception_stages BAG [--reps N] [--batch N] [-p ...]")?;
    let mut cfg = ReplayConfig::from_config_dir(&config_dir);
    cfg.overrides = overrides;
    let mut frames: Vec<RgbdFrame> = Vec::new();
    let mut summary = ReplaySummary::default();
    for_each_frame(&bag, &cfg, &mut summary, |f, _, _| {
        frames.push(f);
        Ok(())
    })?;
    if frames.is_empty() {
        bail!("{}: no frames", bag.display());
    }
    let mut pipeline = Pipeline::new(&cfg)?;
    let mut det = Vec::new();
    let mut env = Vec::new();
    let mut spa = Vec::new();
    let mut total = Vec::new();
    let mut items = Vec::new();
    let mut detected = Vec::new();
    // One warm-up pass, then `reps` timed passes over every frame.
    for rep in 0..=reps {
        for f in &frames {
            let (outs, t) = pipeline.run_timed(f, &mut summary);
            if rep > 0 {
                det.push(t[0]);
                env.push(t[1]);
                spa.push(t[2]);
                total.push(t[0] + t[1] + t[2]);
                items.push(outs[2].items.len());
            }
            if rep == 0 {
                detected.push(outs[0].clone());
            }
        }
    }
    // The classifier's two halves apart: the frame-level one (decoding, plate, table
    // plane), which the node runs while detection works on the same frame, and the
    // per-item one, which waits for the detections.
    let mut env_frame = Vec::new();
    let mut env_items = Vec::new();
    for rep in 0..=reps {
        for (f, dets) in frames.iter().zip(&detected) {
            let t = Instant::now();
            let prepared = pipeline.classifier().prepare(f)?;
            let t1 = Instant::now();
            let c = pipeline.classifier().classify_prepared(&prepared, dets);
            let t2 = Instant::now();
            std::hint::black_box(c);
            if rep > 0 {
                env_frame.push(t1 - t);
                env_items.push(t2 - t1);
            }
        }
    }
    // SPANet inference alone on a fixed batch.
    let size = pipeline.spanet().card().input.size as usize;
    let n = batch.max(1);
    let image: Vec<f32> = (0..n * 3 * size * size)
        .map(|i| ((i * 7919) % 256) as f32 / 255.0)
        .collect();
    let mut onehot = vec![0f32; n * 3];
    for k in 0..n {
        onehot[k * 3 + k % 3] = 1.0;
    }
    let mut infer = Vec::new();
    for rep in 0..(reps * 5 + 3) {
        let t = Instant::now();
        pipeline
            .spanet()
            .run_batch(image.clone(), onehot.clone(), n)?;
        if rep >= 3 {
            infer.push(t.elapsed());
        }
    }
    let mean_items = items.iter().sum::<usize>() as f64 / items.len().max(1) as f64;
    let out = serde_json::json!({
        "bag": bag.display().to_string(),
        "frames": frames.len(),
        "image": [frames[0].color.width, frames[0].color.height],
        "items_per_frame": mean_items,
        "stages": {
            "detection": stats(&det),
            "env_classifier": stats(&env),
            "spanet": stats(&spa),
            "total": stats(&total),
            "env_classifier_frame": stats(&env_frame),
            "env_classifier_items": stats(&env_items),
        },
        "spanet_inference": {
            "batch": n,
            "input_size": size,
            "timing": stats(&infer),
        },
    });
    println!("{out}");
    Ok(())
}
