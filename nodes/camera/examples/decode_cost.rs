//! Benchmark helper (bench/perception.py runs it): the cost of decoding one 640x480 frame
//! from image_transport's compressed formats (JPEG and PNG colour, compressedDepth) with
//! OpenCV, as feeding-camera does, on a synthetic plate-like image. Prints JSON: per format
//! the compressed size and the decode p50/p99 in ms.

use std::time::Instant;

use feeding_camera::transport::{decode_color, decode_depth, encode_color, encode_depth};
use feeding_msgs::sensor_msgs::Image;

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (w, h) = (640u32, 480u32);
    // A white plate on a grey table with coloured blobs and sensor-like noise.
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    let mut depth = Vec::with_capacity((w * h * 2) as usize);
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 - 300.0, y as f64 - 200.0);
            let r2 = dx * dx + dy * dy;
            let noise = ((x * 7919 + y * 104_729) % 7) as u8;
            let blob = ((x / 60 + y / 60) % 5 == 0) && r2 < 120.0 * 120.0;
            let px = if blob {
                [200, 60 + noise, 40]
            } else if r2 < 130.0 * 130.0 {
                [240 + noise, 240 + noise, 235]
            } else {
                [120 + noise, 110 + noise, 100]
            };
            rgb.extend_from_slice(&px);
            let mm: u16 = if blob { 380 } else { 400 } + u16::from(noise);
            depth.extend_from_slice(&mm.to_le_bytes());
        }
    }
    let color = Image {
        width: w,
        height: h,
        encoding: "rgb8".into(),
        step: w * 3,
        data: rgb,
        ..Image::default()
    };
    let depth = Image {
        width: w,
        height: h,
        encoding: "16UC1".into(),
        step: w * 2,
        data: depth,
        ..Image::default()
    };
    let reps = 50;
    let mut out = serde_json::Map::new();
    for (name, msg, is_depth) in [
        ("jpeg_colour", encode_color(&color, "jpeg", 90)?, false),
        ("png_colour", encode_color(&color, "png", 0)?, false),
        ("compressed_depth", encode_depth(&depth)?, true),
    ] {
        let mut t = Vec::with_capacity(reps);
        for _ in 0..reps {
            let s = Instant::now();
            if is_depth {
                decode_depth(&msg)?;
            } else {
                decode_color(&msg)?;
            }
            t.push(s.elapsed().as_secs_f64() * 1e3);
        }
        out.insert(
            name.into(),
            serde_json::json!({
                "bytes": msg.data.len(),
                "p50_ms": pct(&mut t, 0.5),
                "p99_ms": pct(&mut t, 0.99),
            }),
        );
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}
