//! Decoding an `RgbdFrame` into what the classifier reads: grey and RGB pixels, depth in
//! millimetres (NaN = no data: zeros, NaN, infinities), and the intrinsics. Every size,
//! step and length is checked; nothing here panics on a malformed message.

use feeding_msgs::feeding::RgbdFrame;
use feeding_msgs::sensor_msgs::Image;
use feeding_node_shell::pixels::round_u8;

/// Why a frame cannot be classified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// Zero width or height.
    #[error("{which} image is empty ({width}x{height})")]
    Empty {
        /// colour or depth.
        which: &'static str,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// An encoding the classifier does not read.
    #[error("{which} image: unsupported encoding {encoding:?} (colour rgb8 or bgr8; depth 16UC1, mono16 or 32FC1)")]
    Encoding {
        /// colour or depth.
        which: &'static str,
        /// The encoding given.
        encoding: String,
    },
    /// `step` or `data` too short for the size.
    #[error("{which} image: {width}x{height} needs step >= {min_step} and {need} bytes, has step {step} and {have} bytes")]
    Data {
        /// colour or depth.
        which: &'static str,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Smallest step.
        min_step: u64,
        /// Step given.
        step: u32,
        /// Bytes needed.
        need: u64,
        /// Bytes given.
        have: usize,
    },
    /// Depth and colour differ in size.
    #[error(
        "depth {dw}x{dh} is not the size of colour {cw}x{ch} (depth must be aligned to colour)"
    )]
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
    /// Intrinsics that cannot describe the camera.
    #[error("camera_info: {0}")]
    CameraInfo(String),
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameView {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Grey, row-major.
    pub gray: Vec<u8>,
    /// RGB, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Depth (mm), NaN where there is none.
    pub depth: Vec<f32>,
    /// Focal length, columns (px).
    pub fx: f64,
    /// Focal length, rows (px).
    pub fy: f64,
    /// Principal point column (px).
    pub cx: f64,
    /// Principal point row (px).
    pub cy: f64,
}

fn checked(img: &Image, which: &'static str, bpp: u64) -> Result<(), FrameError> {
    if img.width == 0 || img.height == 0 {
        return Err(FrameError::Empty {
            which,
            width: img.width,
            height: img.height,
        });
    }
    let min_step = u64::from(img.width) * bpp;
    let need = u64::from(img.step) * u64::from(img.height.saturating_sub(1)) + min_step;
    if u64::from(img.step) < min_step || (img.data.len() as u64) < need {
        return Err(FrameError::Data {
            which,
            width: img.width,
            height: img.height,
            min_step,
            step: img.step,
            need,
            have: img.data.len(),
        });
    }
    Ok(())
}

impl FrameView {
    /// Decodes and checks a frame.
    pub fn from_frame(f: &RgbdFrame) -> Result<Self, FrameError> {
        let (c, d) = (&f.color, &f.depth);
        let swap = match c.encoding.as_str() {
            "rgb8" => false,
            "bgr8" => true,
            other => {
                return Err(FrameError::Encoding {
                    which: "colour",
                    encoding: other.to_owned(),
                })
            }
        };
        checked(c, "colour", 3)?;
        let float = match d.encoding.as_str() {
            "16UC1" | "mono16" => false,
            "32FC1" => true,
            other => {
                return Err(FrameError::Encoding {
                    which: "depth",
                    encoding: other.to_owned(),
                })
            }
        };
        checked(d, "depth", if float { 4 } else { 2 })?;
        if (c.width, c.height) != (d.width, d.height) {
            return Err(FrameError::SizeMismatch {
                cw: c.width,
                ch: c.height,
                dw: d.width,
                dh: d.height,
            });
        }
        let k = &f.camera_info.k;
        let (fx, fy, cx, cy) = (k[0], k[4], k[2], k[5]);
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(FrameError::CameraInfo(format!(
                "focal lengths fx {fx}, fy {fy} must be positive"
            )));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(FrameError::CameraInfo(format!(
                "principal point ({cx}, {cy}) is not finite"
            )));
        }
        let (w, h) = (c.width as usize, c.height as usize);
        // Grey = 0.299 R + 0.587 G + 0.114 B in f32, as three per-channel tables (the same
        // products, added in the same order) and an inline rounding (no libm call).
        let mut lut = [[0f32; 256]; 3];
        for (k, weight) in [0.299f32, 0.587, 0.114].into_iter().enumerate() {
            for (i, x) in lut[k].iter_mut().enumerate() {
                *x = weight * f32::from(i as u8);
            }
        }
        let mut rgb = Vec::with_capacity(w * h * 3);
        for v in 0..h {
            let row = &c.data[v * c.step as usize..v * c.step as usize + w * 3];
            if swap {
                for px in row.chunks_exact(3) {
                    rgb.extend_from_slice(&[px[2], px[1], px[0]]);
                }
            } else {
                rgb.extend_from_slice(row);
            }
        }
        let gray: Vec<u8> = rgb
            .chunks_exact(3)
            .map(|px| {
                round_u8(
                    lut[0][usize::from(px[0])]
                        + lut[1][usize::from(px[1])]
                        + lut[2][usize::from(px[2])],
                )
            })
            .collect();
        let mut depth = Vec::with_capacity(w * h);
        let big = d.is_bigendian != 0;
        for v in 0..h {
            let start = v * d.step as usize;
            if float {
                depth.extend(d.data[start..start + w * 4].chunks_exact(4).map(|px| {
                    let b = [px[0], px[1], px[2], px[3]];
                    let m = if big {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    let mm = m * 1000.0;
                    if mm.is_finite() && mm > 0.0 {
                        mm
                    } else {
                        f32::NAN
                    }
                }));
            } else {
                depth.extend(d.data[start..start + w * 2].chunks_exact(2).map(|px| {
                    let b = [px[0], px[1]];
                    let mm = if big {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    };
                    if mm == 0 {
                        f32::NAN
                    } else {
                        f32::from(mm)
                    }
                }));
            }
        }
        Ok(Self {
            width: w,
            height: h,
            gray,
            rgb,
            depth,
            fx,
            fy,
            cx,
            cy,
        })
    }

    /// Depth (mm) at a pixel inside the image; NaN when none.
    pub fn depth_mm(&self, u: usize, v: usize) -> f32 {
        self.depth
            .get(v * self.width + u)
            .copied()
            .unwrap_or(f32::NAN)
    }

    /// RGB at a pixel inside the image (black outside).
    pub fn rgb(&self, u: usize, v: usize) -> [u8; 3] {
        let k = (v * self.width + u) * 3;
        match self.rgb.get(k..k + 3) {
            Some(p) => [p[0], p[1], p[2]],
            None => [0, 0, 0],
        }
    }
}
