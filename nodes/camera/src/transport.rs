//! image_transport's compressed formats, decoded with OpenCV: `compressed` colour
//! (`sensor_msgs/CompressedImage` with JPEG or PNG data, as `<topic>/compressed`) and
//! `compressedDepth` (compressed_depth_image_transport: a 12-byte config header — the
//! compression format as int32 and two float32 depth-quantisation parameters — then a PNG
//! of the 16-bit depth image, as `<topic>/compressedDepth`). The encoders are here too, for
//! tests and benchmarks.
//!
//! Only lossless 16UC1 depth is accepted from compressedDepth (its inverse-depth mode for
//! 32FC1 quantises depth and is refused with a reason). Bad data gives a
//! [`TransportError`] naming what was wrong, never a panic.

use feeding_msgs::sensor_msgs::{CompressedImage, Image};
use opencv::core::{Mat, Vector, CV_16UC1, CV_8UC3};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

/// The compressedDepth config header length (int32 format + 2 x float32).
pub const DEPTH_HEADER_LEN: usize = 12;

/// Why a compressed image was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransportError {
    /// A format string this node does not decode.
    #[error("{which} image: compressed format {format:?} is not supported ({supported})")]
    Format {
        /// colour or depth.
        which: &'static str,
        /// The format given.
        format: String,
        /// What is.
        supported: &'static str,
    },
    /// No data.
    #[error("{which} image: compressed data is empty")]
    Empty {
        /// colour or depth.
        which: &'static str,
    },
    /// OpenCV could not decode the bytes.
    #[error("{which} image: {codec} data does not decode ({len} bytes){why}")]
    Decode {
        /// colour or depth.
        which: &'static str,
        /// jpeg / png.
        codec: &'static str,
        /// Bytes given.
        len: usize,
        /// OpenCV's message, if any.
        why: String,
    },
    /// The decoded image is not of the expected kind.
    #[error("{which} image: decoded to {got}, {want} expected")]
    Decoded {
        /// colour or depth.
        which: &'static str,
        /// What came out.
        got: String,
        /// What was expected.
        want: &'static str,
    },
    /// compressedDepth shorter than its header.
    #[error("depth image: compressedDepth data of {0} bytes is shorter than its 12-byte header")]
    DepthHeader(usize),
    /// OpenCV failed otherwise.
    #[error("{0}")]
    OpenCv(String),
}

impl TransportError {
    /// `colour` or `depth`: which stream the data came on.
    pub fn which(&self) -> &'static str {
        match self {
            Self::Format { which, .. }
            | Self::Empty { which }
            | Self::Decode { which, .. }
            | Self::Decoded { which, .. } => which,
            Self::DepthHeader(_) => "depth",
            Self::OpenCv(_) => "image",
        }
    }
}

fn cv(e: opencv::Error) -> TransportError {
    TransportError::OpenCv(e.to_string())
}

/// Which codec a colour format string names (`jpeg`, `png`, `rgb8; jpeg compressed bgr8`).
fn color_codec(format: &str) -> Option<&'static str> {
    let f = format.to_ascii_lowercase();
    if f.contains("compresseddepth") {
        None
    } else if f.contains("jpeg") || f.contains("jpg") {
        Some("jpeg")
    } else if f.contains("png") {
        Some("png")
    } else {
        None
    }
}

/// Decodes `compressed` colour to an rgb8 [`Image`] with the message's header.
pub fn decode_color(msg: &CompressedImage) -> Result<Image, TransportError> {
    let which = "colour";
    let codec = color_codec(&msg.format).ok_or_else(|| TransportError::Format {
        which,
        format: msg.format.clone(),
        supported: "jpeg or png",
    })?;
    if msg.data.is_empty() {
        return Err(TransportError::Empty { which });
    }
    let buf = Vector::<u8>::from_slice(&msg.data);
    let decode_err = |why: String| TransportError::Decode {
        which,
        codec,
        len: msg.data.len(),
        why,
    };
    let bgr = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_COLOR)
        .map_err(|e| decode_err(format!(": {e}")))?;
    if bgr.empty() {
        return Err(decode_err(String::new()));
    }
    if bgr.typ() != CV_8UC3 {
        return Err(TransportError::Decoded {
            which,
            got: format!("OpenCV type {}", bgr.typ()),
            want: "8-bit, 3 channels",
        });
    }
    let mut rgb = Mat::default();
    imgproc::cvt_color(&bgr, &mut rgb, imgproc::COLOR_BGR2RGB, 0).map_err(cv)?;
    let (w, h) = (rgb.cols() as u32, rgb.rows() as u32);
    Ok(Image {
        header: msg.header.clone(),
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data: rgb.data_bytes().map_err(cv)?.to_vec(),
    })
}

/// Decodes `compressedDepth` (16UC1, PNG) to a 16UC1 [`Image`] with the message's header.
pub fn decode_depth(msg: &CompressedImage) -> Result<Image, TransportError> {
    let which = "depth";
    let f = msg.format.to_ascii_lowercase();
    let lossless_16 = f.contains("16uc1") || f.contains("mono16");
    if !(f.contains("compresseddepth") && f.contains("png") && lossless_16) {
        return Err(TransportError::Format {
            which,
            format: msg.format.clone(),
            supported:
                "\"16UC1; compressedDepth png\" (compressed_depth_image_transport, lossless)",
        });
    }
    if msg.data.len() <= DEPTH_HEADER_LEN {
        return Err(TransportError::DepthHeader(msg.data.len()));
    }
    let png = &msg.data[DEPTH_HEADER_LEN..];
    let buf = Vector::<u8>::from_slice(png);
    let decode_err = |why: String| TransportError::Decode {
        which,
        codec: "png",
        len: png.len(),
        why,
    };
    let m = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_UNCHANGED)
        .map_err(|e| decode_err(format!(": {e}")))?;
    if m.empty() {
        return Err(decode_err(String::new()));
    }
    if m.typ() != CV_16UC1 {
        return Err(TransportError::Decoded {
            which,
            got: format!("OpenCV type {}", m.typ()),
            want: "16-bit, 1 channel",
        });
    }
    let (w, h) = (m.cols() as u32, m.rows() as u32);
    // OpenCV's Mat holds native-endian u16: write them out little-endian as ROS does.
    let mut data = Vec::with_capacity((w * h * 2) as usize);
    for v in m.data_typed::<u16>().map_err(cv)? {
        data.extend_from_slice(&v.to_le_bytes());
    }
    Ok(Image {
        header: msg.header.clone(),
        height: h,
        width: w,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: w * 2,
        data,
    })
}

/// Encodes a tight rgb8 image as `compressed` (`codec` "jpeg" or "png"), format string as
/// image_transport writes it.
pub fn encode_color(
    img: &Image,
    codec: &str,
    jpeg_quality: i32,
) -> Result<CompressedImage, TransportError> {
    let (w, h) = (img.width as i32, img.height as i32);
    if img.encoding != "rgb8" || img.data.len() != (w * h * 3) as usize || w == 0 {
        return Err(TransportError::Decoded {
            which: "colour",
            got: format!("{} {}x{} with {} bytes", img.encoding, w, h, img.data.len()),
            want: "tight rgb8",
        });
    }
    let mut rgb = Mat::new_rows_cols_with_default(h, w, CV_8UC3, opencv::core::Scalar::all(0.0))
        .map_err(cv)?;
    rgb.data_bytes_mut().map_err(cv)?.copy_from_slice(&img.data);
    let mut bgr = Mat::default();
    imgproc::cvt_color(&rgb, &mut bgr, imgproc::COLOR_RGB2BGR, 0).map_err(cv)?;
    let (ext, params) = match codec {
        "png" => (".png", Vector::<i32>::new()),
        _ => (
            ".jpg",
            Vector::<i32>::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, jpeg_quality]),
        ),
    };
    let mut out = Vector::<u8>::new();
    imgcodecs::imencode(ext, &bgr, &mut out, &params).map_err(cv)?;
    Ok(CompressedImage {
        header: img.header.clone(),
        format: format!(
            "rgb8; {} compressed bgr8",
            if codec == "png" { "png" } else { "jpeg" }
        ),
        data: out.to_vec(),
    })
}

/// Encodes a 16UC1 image as compressedDepth (header for 16-bit PNG, then the PNG).
pub fn encode_depth(img: &Image) -> Result<CompressedImage, TransportError> {
    let (w, h) = (img.width as i32, img.height as i32);
    if img.encoding != "16UC1" || img.data.len() != (w * h * 2) as usize || w == 0 {
        return Err(TransportError::Decoded {
            which: "depth",
            got: format!("{} {}x{} with {} bytes", img.encoding, w, h, img.data.len()),
            want: "tight 16UC1",
        });
    }
    let mut m = Mat::new_rows_cols_with_default(h, w, CV_16UC1, opencv::core::Scalar::all(0.0))
        .map_err(cv)?;
    for (dst, src) in m
        .data_typed_mut::<u16>()
        .map_err(cv)?
        .iter_mut()
        .zip(img.data.chunks_exact(2))
    {
        *dst = u16::from_le_bytes([src[0], src[1]]);
    }
    let mut png = Vector::<u8>::new();
    imgcodecs::imencode(".png", &m, &mut png, &Vector::new()).map_err(cv)?;
    // compressed_depth_image_transport's ConfigHeader: format (INV_DEPTH = 0; unused for
    // 16-bit), depthParam[2] (unused for 16-bit).
    let mut data = Vec::with_capacity(DEPTH_HEADER_LEN + png.len());
    data.extend_from_slice(&0i32.to_le_bytes());
    data.extend_from_slice(&0f32.to_le_bytes());
    data.extend_from_slice(&0f32.to_le_bytes());
    data.extend_from_slice(png.as_slice());
    Ok(CompressedImage {
        header: img.header.clone(),
        format: "16UC1; compressedDepth png".into(),
        data,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn rgb(w: u32, h: u32) -> Image {
        let data = (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                [(x * 255 / w) as u8, (y * 255 / h) as u8, 128]
            })
            .collect();
        Image {
            width: w,
            height: h,
            encoding: "rgb8".into(),
            step: w * 3,
            data,
            ..Image::default()
        }
    }

    fn depth(w: u32, h: u32) -> Image {
        let data = (0..w * h)
            .flat_map(|i| ((300 + i % 1000) as u16 * if i % 17 == 0 { 0 } else { 1 }).to_le_bytes())
            .collect();
        Image {
            width: w,
            height: h,
            encoding: "16UC1".into(),
            step: w * 2,
            data,
            ..Image::default()
        }
    }

    #[test]
    fn png_colour_and_depth_round_trip_exactly() {
        let mut img = rgb(64, 48);
        img.header.stamp.sec = 9;
        let c = encode_color(&img, "png", 90).unwrap();
        let back = decode_color(&c).unwrap();
        assert_eq!(back, img);
        let d = depth(64, 48);
        let cd = encode_depth(&d).unwrap();
        assert_eq!(decode_depth(&cd).unwrap(), d);
    }

    #[test]
    fn jpeg_colour_decodes_close_to_the_original() {
        let img = rgb(64, 48);
        let c = encode_color(&img, "jpeg", 95).unwrap();
        assert!(c.format.contains("jpeg"));
        let back = decode_color(&c).unwrap();
        assert_eq!(
            (back.width, back.height, back.encoding.as_str()),
            (64, 48, "rgb8")
        );
        let err: f64 = back
            .data
            .iter()
            .zip(&img.data)
            .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
            .sum::<f64>()
            / img.data.len() as f64;
        assert!(err < 3.0, "mean abs error {err}");
    }

    #[test]
    fn bad_compressed_data_is_a_reason_not_a_panic() {
        let mut c = encode_color(&rgb(16, 16), "png", 90).unwrap();
        c.data.truncate(20);
        assert!(matches!(
            decode_color(&c),
            Err(TransportError::Decode { .. })
        ));
        c.data = b"garbage garbage garbage".to_vec();
        assert!(decode_color(&c).is_err());
        c.data.clear();
        assert_eq!(
            decode_color(&c),
            Err(TransportError::Empty { which: "colour" })
        );
        c.format = "theora".into();
        assert!(matches!(
            decode_color(&c),
            Err(TransportError::Format { .. })
        ));
        let mut d = encode_depth(&depth(16, 16)).unwrap();
        d.data.truncate(8);
        assert_eq!(decode_depth(&d), Err(TransportError::DepthHeader(8)));
        d.format = "32FC1; compressedDepth png".into();
        assert!(matches!(
            decode_depth(&d),
            Err(TransportError::Format { .. })
        ));
        // A colour PNG sent as depth decodes to the wrong kind.
        let mut wrong = encode_color(&rgb(16, 16), "png", 90).unwrap();
        let mut data = vec![0u8; DEPTH_HEADER_LEN];
        data.extend(&wrong.data);
        wrong.data = data;
        wrong.format = "16UC1; compressedDepth png".into();
        assert!(matches!(
            decode_depth(&wrong),
            Err(TransportError::Decoded { .. })
        ));
    }
}
