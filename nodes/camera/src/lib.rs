//! The camera node's logic, free of DDS: validate and normalise colour and depth images
//! (colour to rgb8, depth to 16UC1 millimetres), pair them by stamp (exact, or within a
//! slop), attach the latest matching camera_info, and apply an optional rate limit.
//!
//! `main.rs` feeds [`FramePairer`] from the RealSense topics and publishes what comes out;
//! tests drive it directly.

pub mod params;
pub mod transport;

use std::collections::VecDeque;

use feeding_msgs::feeding::RgbdFrame;
use feeding_msgs::sensor_msgs::{CameraInfo, Image};
use feeding_msgs::std_msgs::Header;

/// Why an input was dropped. Each names what was wrong, for the log.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// An encoding this node does not convert.
    #[error("{which} image: unsupported encoding {encoding:?} (colour: rgb8, bgr8, rgba8, bgra8; depth: 16UC1, mono16, 32FC1)")]
    Encoding {
        /// colour or depth.
        which: &'static str,
        /// The encoding given.
        encoding: String,
    },
    /// Zero width or height.
    #[error("{which} image: empty ({width}x{height})")]
    Empty {
        /// colour or depth.
        which: &'static str,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// `step` smaller than a row.
    #[error("{which} image: step {step} is smaller than width {width} x {bytes_per_pixel} bytes")]
    Step {
        /// colour or depth.
        which: &'static str,
        /// Step given.
        step: u32,
        /// Width.
        width: u32,
        /// Bytes per pixel of the encoding.
        bytes_per_pixel: u32,
    },
    /// `data` length is not `height * step`.
    #[error("{which} image: data length {len} does not match height {height} x step {step} = {expected}")]
    DataLength {
        /// colour or depth.
        which: &'static str,
        /// Bytes given.
        len: usize,
        /// Height.
        height: u32,
        /// Step.
        step: u32,
        /// height * step.
        expected: u64,
    },
    /// Depth and colour sizes differ (depth must be aligned to colour).
    #[error("depth {dw}x{dh} is not the size of colour {cw}x{ch} (is depth aligned to colour?)")]
    SizeMismatch {
        /// Colour width.
        cw: u32,
        /// Colour height.
        ch: u32,
        /// Depth width.
        dw: u32,
        /// Depth height.
        dh: u32,
    },
    /// camera_info that cannot describe this camera.
    #[error("camera_info: {0}")]
    CameraInfo(String),
    /// No camera_info has arrived yet.
    #[error("no camera_info received yet")]
    NoCameraInfo,
    /// A colour or depth image found no partner within the slop before it aged out.
    #[error("{which} image at {stamp_ns} ns found no {other} image within the sync slop")]
    Unmatched {
        /// The image that aged out.
        which: &'static str,
        /// Its partner kind.
        other: &'static str,
        /// Its stamp.
        stamp_ns: i64,
    },
    /// A compressed image that does not decode.
    #[error(transparent)]
    Transport(#[from] transport::TransportError),
    /// Stamp earlier than the last published frame's.
    #[error(
        "{which} image stamp {stamp_ns} ns is older than the last frame published ({last_ns} ns)"
    )]
    OutOfOrder {
        /// colour or depth.
        which: &'static str,
        /// Its stamp.
        stamp_ns: i64,
        /// The last published stamp.
        last_ns: i64,
    },
}

impl FrameError {
    /// A short key for rate-limited logging (one line per kind of problem per period).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Transport(t) => match t.which() {
                "colour" => "compressed colour",
                "depth" => "compressed depth",
                _ => "compressed",
            },
            Self::Encoding { .. } => "encoding",
            Self::Empty { .. } => "empty",
            Self::Step { .. } => "step",
            Self::DataLength { .. } => "data_length",
            Self::SizeMismatch { .. } => "size_mismatch",
            Self::CameraInfo(_) => "camera_info",
            Self::NoCameraInfo => "no_camera_info",
            Self::Unmatched { .. } => "unmatched",
            Self::OutOfOrder { .. } => "out_of_order",
        }
    }
}

fn check_layout(img: &Image, which: &'static str, bytes_per_pixel: u32) -> Result<(), FrameError> {
    if img.width == 0 || img.height == 0 {
        return Err(FrameError::Empty {
            which,
            width: img.width,
            height: img.height,
        });
    }
    let row = img.width as u64 * bytes_per_pixel as u64;
    if (img.step as u64) < row {
        return Err(FrameError::Step {
            which,
            step: img.step,
            width: img.width,
            bytes_per_pixel,
        });
    }
    let expected = img.height as u64 * img.step as u64;
    if img.data.len() as u64 != expected {
        return Err(FrameError::DataLength {
            which,
            len: img.data.len(),
            height: img.height,
            step: img.step,
            expected,
        });
    }
    Ok(())
}

/// Colour to rgb8 with a tight step (width * 3). A tight rgb8 image is passed through
/// without copying its pixels.
pub fn normalize_color(img: Image) -> Result<Image, FrameError> {
    let (bpp, order): (u32, [usize; 3]) = match img.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        other => {
            return Err(FrameError::Encoding {
                which: "colour",
                encoding: other.to_owned(),
            })
        }
    };
    check_layout(&img, "colour", bpp)?;
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if img.encoding == "rgb8" && step == w * 3 {
        return Ok(Image {
            is_bigendian: 0,
            ..img
        });
    }
    let data = {
        let mut out = Vec::with_capacity(w * h * 3);
        for row in img.data.chunks_exact(step).take(h) {
            for px in row[..w * bpp as usize].chunks_exact(bpp as usize) {
                out.extend_from_slice(&[px[order[0]], px[order[1]], px[order[2]]]);
            }
        }
        out
    };
    Ok(Image {
        header: img.header,
        height: img.height,
        width: img.width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: img.width * 3,
        data,
    })
}

/// Depth to 16UC1 millimetres, little-endian, tight step (width * 2). 32FC1 metres are
/// rounded to mm; NaN, infinite, non-positive or beyond 65.535 m become 0 (no reading).
/// A tight little-endian 16UC1 image is passed through without copying its pixels.
pub fn normalize_depth(img: Image) -> Result<Image, FrameError> {
    let (w, h) = (img.width as usize, img.height as usize);
    let is_u16 = matches!(img.encoding.as_str(), "16UC1" | "mono16");
    if is_u16 && img.is_bigendian == 0 && img.step as usize == w * 2 {
        check_layout(&img, "depth", 2)?;
        return Ok(Image {
            encoding: "16UC1".into(),
            ..img
        });
    }
    // Allocated only after the layout check: a hostile width x height never sizes it.
    let mut out = Vec::new();
    match img.encoding.as_str() {
        "16UC1" | "mono16" => {
            check_layout(&img, "depth", 2)?;
            out.reserve_exact(w * h * 2);
            for row in img.data.chunks_exact(img.step as usize).take(h) {
                for px in row[..w * 2].chunks_exact(2) {
                    let v = if img.is_bigendian != 0 {
                        u16::from_be_bytes([px[0], px[1]])
                    } else {
                        u16::from_le_bytes([px[0], px[1]])
                    };
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        "32FC1" => {
            check_layout(&img, "depth", 4)?;
            out.reserve_exact(w * h * 2);
            for row in img.data.chunks_exact(img.step as usize).take(h) {
                for px in row[..w * 4].chunks_exact(4) {
                    let b = [px[0], px[1], px[2], px[3]];
                    let m = if img.is_bigendian != 0 {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    let mm = (m as f64 * 1000.0).round();
                    let v = if mm.is_finite() && mm > 0.0 && mm <= u16::MAX as f64 {
                        mm as u16
                    } else {
                        0
                    };
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        other => {
            return Err(FrameError::Encoding {
                which: "depth",
                encoding: other.to_owned(),
            })
        }
    }
    Ok(Image {
        header: img.header,
        height: img.height,
        width: img.width,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: img.width * 2,
        data: out,
    })
}

/// Checks camera_info against the colour image it describes.
pub fn check_camera_info(info: &CameraInfo, color: &Image) -> Result<(), FrameError> {
    if info.width != color.width || info.height != color.height {
        return Err(FrameError::CameraInfo(format!(
            "size {}x{} does not match colour {}x{}",
            info.width, info.height, color.width, color.height
        )));
    }
    let k = &info.k;
    if k.iter().any(|v| !v.is_finite()) {
        return Err(FrameError::CameraInfo(
            "K has NaN or infinite entries".into(),
        ));
    }
    if k[0] <= 0.0 || k[4] <= 0.0 {
        return Err(FrameError::CameraInfo(format!(
            "focal lengths fx={} fy={} must be positive (K all zeros?)",
            k[0], k[4]
        )));
    }
    if k[2] < 0.0 || k[2] > info.width as f64 || k[5] < 0.0 || k[5] > info.height as f64 {
        return Err(FrameError::CameraInfo(format!(
            "principal point ({}, {}) outside the image",
            k[2], k[5]
        )));
    }
    Ok(())
}

/// Nanoseconds of a header stamp.
pub fn stamp_ns(h: &Header) -> i64 {
    h.stamp.to_nanos()
}

/// Pairing settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairerConfig {
    /// Largest stamp difference of a pair (0 = exact match).
    pub slop_ns: i64,
    /// How many unmatched images of each kind to keep waiting.
    pub queue_size: usize,
    /// Least stamp interval between published frames (0 = no limit).
    pub min_interval_ns: i64,
}

impl Default for PairerConfig {
    fn default() -> Self {
        Self {
            slop_ns: 0,
            queue_size: 5,
            min_interval_ns: 0,
        }
    }
}

/// What an input produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A complete frame to publish.
    Frame(Box<RgbdFrame>),
    /// An input was dropped, and why.
    Dropped(FrameError),
    /// A frame was complete but skipped by the rate limit (not an error).
    RateLimited,
}

/// Pairs normalised colour and depth images by stamp and adds camera_info.
#[derive(Debug)]
pub struct FramePairer {
    config: PairerConfig,
    colors: VecDeque<Image>,
    depths: VecDeque<Image>,
    info: Option<CameraInfo>,
    last_out_ns: Option<i64>,
}

impl FramePairer {
    /// A new rate limit (`min_interval_ns`, 0: none) from the next frame on; the queues stay.
    pub fn set_min_interval_ns(&mut self, ns: i64) {
        self.config.min_interval_ns = ns.max(0);
    }

    /// A pairer with these settings.
    pub fn new(config: PairerConfig) -> Self {
        Self {
            config,
            colors: VecDeque::new(),
            depths: VecDeque::new(),
            info: None,
            last_out_ns: None,
        }
    }

    /// A camera_info arrived (kept until the next one).
    pub fn push_info(&mut self, info: CameraInfo) {
        self.info = Some(info);
    }

    /// A colour image arrived.
    pub fn push_color(&mut self, img: Image) -> Vec<Event> {
        match normalize_color(img) {
            Ok(c) => self.push(c, true),
            Err(e) => vec![Event::Dropped(e)],
        }
    }

    /// A depth image arrived.
    pub fn push_depth(&mut self, img: Image) -> Vec<Event> {
        match normalize_depth(img) {
            Ok(d) => self.push(d, false),
            Err(e) => vec![Event::Dropped(e)],
        }
    }

    fn push(&mut self, img: Image, is_color: bool) -> Vec<Event> {
        let mut events = Vec::new();
        let t = stamp_ns(&img.header);
        let which = if is_color { "colour" } else { "depth" };
        if let Some(last) = self.last_out_ns {
            if t <= last {
                events.push(Event::Dropped(FrameError::OutOfOrder {
                    which,
                    stamp_ns: t,
                    last_ns: last,
                }));
                return events;
            }
        }
        let (mine, theirs) = if is_color {
            (&mut self.colors, &mut self.depths)
        } else {
            (&mut self.depths, &mut self.colors)
        };
        // The partner with the closest stamp within the slop.
        let best = theirs
            .iter()
            .enumerate()
            .map(|(i, o)| (i, (stamp_ns(&o.header) - t).abs()))
            .filter(|(_, d)| *d <= self.config.slop_ns)
            .min_by_key(|(_, d)| *d)
            .map(|(i, _)| i);
        let Some(i) = best else {
            mine.push_back(img);
            if mine.len() > self.config.queue_size {
                if let Some(old) = mine.pop_front() {
                    let other = if is_color { "depth" } else { "colour" };
                    events.push(Event::Dropped(FrameError::Unmatched {
                        which,
                        other,
                        stamp_ns: stamp_ns(&old.header),
                    }));
                }
            }
            return events;
        };
        let partner = theirs.remove(i).unwrap_or_default();
        // Older images on either side can no longer be paired: frames go out in stamp order.
        let (color, depth) = if is_color {
            (img, partner)
        } else {
            (partner, img)
        };
        let ct = stamp_ns(&color.header);
        let drain = |q: &mut VecDeque<Image>,
                     which: &'static str,
                     other: &'static str,
                     events: &mut Vec<Event>| {
            while q.front().is_some_and(|f| stamp_ns(&f.header) < ct) {
                if let Some(old) = q.pop_front() {
                    events.push(Event::Dropped(FrameError::Unmatched {
                        which,
                        other,
                        stamp_ns: stamp_ns(&old.header),
                    }));
                }
            }
        };
        drain(&mut self.colors, "colour", "depth", &mut events);
        drain(&mut self.depths, "depth", "colour", &mut events);
        events.push(self.complete(color, depth));
        events
    }

    fn complete(&mut self, color: Image, depth: Image) -> Event {
        if depth.width != color.width || depth.height != color.height {
            return Event::Dropped(FrameError::SizeMismatch {
                cw: color.width,
                ch: color.height,
                dw: depth.width,
                dh: depth.height,
            });
        }
        let Some(info) = self.info.clone() else {
            return Event::Dropped(FrameError::NoCameraInfo);
        };
        if let Err(e) = check_camera_info(&info, &color) {
            return Event::Dropped(e);
        }
        let t = stamp_ns(&color.header);
        if let Some(last) = self.last_out_ns {
            if self.config.min_interval_ns > 0 && t - last < self.config.min_interval_ns {
                return Event::RateLimited;
            }
        }
        self.last_out_ns = Some(t);
        let mut camera_info = info;
        camera_info.header = color.header.clone();
        Event::Frame(Box::new(RgbdFrame {
            header: color.header.clone(),
            color,
            depth,
            camera_info,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feeding_msgs::builtin_interfaces::Time;

    fn header(ns: i64) -> Header {
        Header {
            stamp: Time::from_nanos(ns),
            frame_id: "camera_color_optical_frame".into(),
        }
    }

    fn color(ns: i64, w: u32, h: u32) -> Image {
        Image {
            header: header(ns),
            height: h,
            width: w,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: w * 3,
            data: (0..w * h * 3).map(|i| (i % 251) as u8).collect(),
        }
    }

    fn depth(ns: i64, w: u32, h: u32) -> Image {
        Image {
            header: header(ns),
            height: h,
            width: w,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: w * 2,
            data: (0..w * h).flat_map(|i| (i as u16).to_le_bytes()).collect(),
        }
    }

    fn info(w: u32, h: u32) -> CameraInfo {
        CameraInfo {
            width: w,
            height: h,
            k: [
                615.0,
                0.0,
                w as f64 / 2.0,
                0.0,
                615.0,
                h as f64 / 2.0,
                0.0,
                0.0,
                1.0,
            ],
            ..CameraInfo::default()
        }
    }

    fn frames(events: &[Event]) -> Vec<&RgbdFrame> {
        events
            .iter()
            .filter_map(|e| {
                if let Event::Frame(f) = e {
                    Some(f.as_ref())
                } else {
                    None
                }
            })
            .collect()
    }

    #[test]
    fn pairs_by_exact_stamp_in_either_order() {
        let mut p = FramePairer::new(PairerConfig::default());
        p.push_info(info(4, 2));
        assert!(p.push_color(color(100, 4, 2)).is_empty());
        let ev = p.push_depth(depth(100, 4, 2));
        let f = frames(&ev);
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].header.stamp, Time::from_nanos(100));
        assert_eq!(f[0].color.data, color(100, 4, 2).data);
        assert_eq!(f[0].depth.data, depth(100, 4, 2).data);
        assert!(p.push_depth(depth(200, 4, 2)).is_empty());
        assert_eq!(frames(&p.push_color(color(200, 4, 2))).len(), 1);
    }

    #[test]
    fn slop_pairs_close_stamps_and_ages_out_the_rest() {
        let mut p = FramePairer::new(PairerConfig {
            slop_ns: 5_000_000,
            queue_size: 2,
            min_interval_ns: 0,
        });
        p.push_info(info(4, 2));
        p.push_color(color(0, 4, 2));
        assert_eq!(frames(&p.push_depth(depth(3_000_000, 4, 2))).len(), 1);
        // Depth stream stalls: colour images age out with a reason.
        p.push_color(color(100_000_000, 4, 2));
        p.push_color(color(200_000_000, 4, 2));
        let ev = p.push_color(color(300_000_000, 4, 2));
        assert!(matches!(
            ev[0],
            Event::Dropped(FrameError::Unmatched {
                which: "colour",
                ..
            })
        ));
    }

    #[test]
    fn converts_bgr_and_float_depth() {
        let mut bgr = color(0, 2, 1);
        bgr.encoding = "bgr8".into();
        bgr.data = vec![1, 2, 3, 4, 5, 6];
        assert_eq!(normalize_color(bgr).unwrap().data, vec![3, 2, 1, 6, 5, 4]);
        let mut f = depth(0, 4, 1);
        f.encoding = "32FC1".into();
        f.step = 16;
        f.data = [0.5f32, f32::NAN, -1.0, 0.0012345]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let d = normalize_depth(f).unwrap();
        let mm: Vec<u16> = d
            .data
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(mm, vec![500, 0, 0, 1]);
        // Row padding is removed.
        let mut padded = color(0, 2, 2);
        padded.step = 8;
        padded.data = vec![1, 1, 1, 2, 2, 2, 0, 0, 3, 3, 3, 4, 4, 4, 0, 0];
        assert_eq!(
            normalize_color(padded).unwrap().data,
            vec![1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
        );
    }

    #[test]
    fn bad_inputs_are_dropped_with_a_reason() {
        let mut short = color(0, 4, 2);
        short.data.truncate(10);
        assert!(matches!(
            normalize_color(short),
            Err(FrameError::DataLength {
                len: 10,
                expected: 24,
                ..
            })
        ));
        let mut enc = color(0, 4, 2);
        enc.encoding = "yuv422".into();
        assert!(matches!(
            normalize_color(enc),
            Err(FrameError::Encoding { .. })
        ));
        let mut step = color(0, 4, 2);
        step.step = 2;
        assert!(matches!(
            normalize_color(step),
            Err(FrameError::Step { .. })
        ));
        let huge = Image {
            width: u32::MAX,
            height: u32::MAX,
            step: u32::MAX,
            encoding: "rgb8".into(),
            ..Image::default()
        };
        assert!(normalize_color(huge).is_err());

        let mut p = FramePairer::new(PairerConfig::default());
        p.push_color(color(0, 4, 2));
        assert_eq!(
            p.push_depth(depth(0, 4, 2)),
            vec![Event::Dropped(FrameError::NoCameraInfo)]
        );
        p.push_info(CameraInfo {
            width: 4,
            height: 2,
            ..CameraInfo::default()
        });
        p.push_color(color(1, 4, 2));
        let ev = p.push_depth(depth(1, 4, 2));
        assert!(matches!(&ev[0], Event::Dropped(FrameError::CameraInfo(m)) if m.contains("focal")));
        p.push_info(info(4, 2));
        p.push_color(color(2, 4, 2));
        assert!(matches!(
            p.push_depth(depth(2, 8, 2))[0],
            Event::Dropped(FrameError::SizeMismatch { .. })
        ));
        // And it keeps working.
        p.push_color(color(3, 4, 2));
        assert_eq!(frames(&p.push_depth(depth(3, 4, 2))).len(), 1);
    }

    #[test]
    fn rate_limit_skips_frames_closer_than_the_interval() {
        let mut p = FramePairer::new(PairerConfig {
            min_interval_ns: 100,
            ..PairerConfig::default()
        });
        p.push_info(info(4, 2));
        let mut out = 0;
        for t in (0..1000).step_by(10) {
            p.push_color(color(t, 4, 2));
            out += frames(&p.push_depth(depth(t, 4, 2))).len();
        }
        assert_eq!(out, 10);
    }
}
