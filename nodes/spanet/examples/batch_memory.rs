//! Memory probe: SPANet inference in a loop with the batch size changing as it does on a
//! plate being cleared (5, 4, 3, 2, 1 items, then again), printing VmRSS every `--every`
//! inferences, so growth in ONNX Runtime or the allocator shows apart from DDS.
//!
//! `cargo run --release -p feeding-spanet --example batch_memory -- [--iterations N]
//! [--every N] [--model FILE] [--threads N] [--node-allocator] [--rare-max N]` (`--node-allocator`: the
//! allocator policy every node sets, `node_shell::memory`).

use std::path::PathBuf;

use anyhow::Context as _;
use feeding_spanet::{Spanet, SpanetConfig};

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn main() -> anyhow::Result<()> {
    let mut iterations = 5000usize;
    let mut every = 500usize;
    let mut model = PathBuf::from("models/spanet.onnx");
    let mut threads = 1usize;
    let mut rare_max = 0usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--iterations" => iterations = value()?.parse()?,
            "--every" => every = value()?.parse::<usize>()?.max(1),
            "--model" => model = value()?.into(),
            "--threads" => threads = value()?.parse()?,
            "--rare-max" => rare_max = value()?.parse()?,
            "--node-allocator" => {
                // As every node sets it (node_shell::memory).
                feeding_node_shell::memory::start();
            }
            other => anyhow::bail!("unexpected argument {other:?}"),
        }
    }
    let mut spanet = Spanet::new(&SpanetConfig {
        model_path: model,
        card_path: None,
        runtime_path: None,
        threads,
        unknown_environment: 1,
        max_batch: 16,
        shape_axis_min_elongation: 1.35,
        max_food_height_m: 0.08,
    })?;
    let size = spanet.card().input.size as usize;
    for k in 0..iterations {
        // Now and then a larger plate (false detections, a fuller plate): every 200th
        // inference has 6, 7, ... up to `--rare-max` items, one size more each time.
        let m = if rare_max > 5 && k % 200 == 199 {
            6 + (k / 200) % (rare_max - 5)
        } else {
            5 - k % 5
        };
        let image: Vec<f32> = (0..m * 3 * size * size)
            .map(|i| ((i * 7919 + k) % 256) as f32 / 255.0)
            .collect();
        let mut env = vec![0f32; m * 3];
        for j in 0..m {
            env[j * 3 + j % 3] = 1.0;
        }
        spanet.run_batch(image, env, m)?;
        if k % every == 0 || k + 1 == iterations {
            println!("{{\"iteration\": {k}, \"rss_kb\": {}}}", rss_kb());
        }
    }
    Ok(())
}
