//! Benchmark helper: reads every message of a bag with the project's reader, then writes
//! them to a new bag with the project's writer, and prints both throughputs as JSON.
//! `cargo run --release --example bag_io -- IN.mcap OUT.mcap [--repeat N]`

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use feeding_cli::bag::reader::BagReader;
use feeding_cli::bag::writer::{BagWriter, Compression};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(input), Some(output)) = (args.first(), args.get(1)) else {
        anyhow::bail!("usage: bag_io IN.mcap OUT.mcap [--repeat N]");
    };
    let repeat: usize = match args.iter().position(|a| a == "--repeat") {
        Some(i) => args.get(i + 1).map(|s| s.parse()).transpose()?.unwrap_or(1),
        None => 1,
    };
    let mut read_mb_s = Vec::new();
    let mut write_mb_s = Vec::new();
    let mut messages = Vec::new();
    for _ in 0..repeat {
        let t = Instant::now();
        let mut reader = BagReader::open(&PathBuf::from(input))?;
        messages.clear();
        while let Some(m) = reader.next_message() {
            messages.push(m?);
        }
        let secs = t.elapsed().as_secs_f64();
        let bytes: usize = messages.iter().map(|m| m.data.len()).sum();
        read_mb_s.push(bytes as f64 / secs / 1e6);
        if std::env::var_os("BAG_IO_READ_ONLY").is_some() {
            continue;
        }

        let out = PathBuf::from(output);
        let _ = std::fs::remove_file(&out);
        let t = Instant::now();
        let mut w = BagWriter::create(&out, Compression::None, 4 * 1024 * 1024)?;
        let mut channels = BTreeMap::new();
        for m in &messages {
            let ch = match channels.get(&m.channel.id) {
                Some(c) => *c,
                None => {
                    let (c, _) = w.add_topic(
                        &m.channel.topic,
                        &m.channel.type_name,
                        m.channel.qos_yaml.as_deref().unwrap_or(""),
                    )?;
                    channels.insert(m.channel.id, c);
                    c
                }
            };
            w.write(ch, m.log_time, m.publish_time, &m.data)?;
        }
        w.finish()?;
        let secs = t.elapsed().as_secs_f64();
        write_mb_s.push(bytes as f64 / secs / 1e6);
    }
    let bytes: usize = messages.iter().map(|m| m.data.len()).sum();
    println!(
        "{{\"messages\": {}, \"bytes\": {bytes}, \"read_mb_s\": {read_mb_s:?}, \"write_mb_s\": {write_mb_s:?}}}",
        messages.len()
    );
    Ok(())
}
