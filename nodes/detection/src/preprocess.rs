//! From an `RgbdFrame`'s colour image to the model's input tensor: checked decoding
//! (rgb8 / bgr8), resize (letterbox or stretch, bilinear), channel order, normalisation and
//! layout, all as the model card says, and the mapping of input pixels back to image pixels.

use feeding_msgs::sensor_msgs::Image;

use crate::card::{ColorOrder, Layout, ModelCard, Resize};

/// Why a colour image cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    /// Zero width or height.
    #[error("colour image is empty ({width}x{height})")]
    Empty {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// Not rgb8 / bgr8.
    #[error("colour image: unsupported encoding {0:?} (rgb8 or bgr8)")]
    Encoding(String),
    /// `step` or `data` too short.
    #[error("colour image {width}x{height}: needs step >= {min_step} and {need} bytes, has step {step} and {have} bytes")]
    Data {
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
}

/// Scale and offset from image pixels to model input pixels: `input = image * scale + pad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapping {
    /// Horizontal scale.
    pub sx: f32,
    /// Vertical scale.
    pub sy: f32,
    /// Horizontal padding (input px).
    pub pad_x: f32,
    /// Vertical padding (input px).
    pub pad_y: f32,
    /// Image width (px).
    pub image_w: u32,
    /// Image height (px).
    pub image_h: u32,
}

impl Mapping {
    /// For an image of `iw`x`ih` into an input of `mw`x`mh`.
    pub fn new(resize: Resize, iw: u32, ih: u32, mw: u32, mh: u32) -> Self {
        let (fw, fh) = (iw.max(1) as f32, ih.max(1) as f32);
        match resize {
            Resize::Stretch => Self {
                sx: mw as f32 / fw,
                sy: mh as f32 / fh,
                pad_x: 0.0,
                pad_y: 0.0,
                image_w: iw,
                image_h: ih,
            },
            Resize::Letterbox => {
                let s = (mw as f32 / fw).min(mh as f32 / fh);
                Self {
                    sx: s,
                    sy: s,
                    pad_x: (mw as f32 - fw * s) / 2.0,
                    pad_y: (mh as f32 - fh * s) / 2.0,
                    image_w: iw,
                    image_h: ih,
                }
            }
        }
    }

    /// Image pixel to input pixel.
    pub fn to_input(&self, x: f32, y: f32) -> (f32, f32) {
        (x * self.sx + self.pad_x, y * self.sy + self.pad_y)
    }

    /// Input pixel to image pixel (not clipped).
    pub fn to_image(&self, x: f32, y: f32) -> (f32, f32) {
        ((x - self.pad_x) / self.sx, (y - self.pad_y) / self.sy)
    }
}

/// A checked view of an rgb8/bgr8 image.
struct Rgb<'a> {
    data: &'a [u8],
    w: usize,
    h: usize,
    step: usize,
    bgr: bool,
}

impl Rgb<'_> {
    /// Pixel (r, g, b) at integer coordinates (clamped).
    fn px(&self, x: usize, y: usize) -> [f32; 3] {
        let x = x.min(self.w - 1);
        let y = y.min(self.h - 1);
        let i = y * self.step + x * 3;
        match self.data.get(i..i + 3) {
            Some(p) if self.bgr => [f32::from(p[2]), f32::from(p[1]), f32::from(p[0])],
            Some(p) => [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])],
            None => [0.0; 3],
        }
    }

    /// Bilinear sample at continuous pixel-centre coordinates (the per-pixel reference
    /// that `preprocess`'s separable sampling must equal).
    #[cfg(test)]
    fn sample(&self, x: f32, y: f32) -> [f32; 3] {
        let x = x.clamp(0.0, (self.w - 1) as f32);
        let y = y.clamp(0.0, (self.h - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let (a, b) = (self.px(x0, y0), self.px(x0 + 1, y0));
        let (c, d) = (self.px(x0, y0 + 1), self.px(x0 + 1, y0 + 1));
        let mut out = [0.0; 3];
        for k in 0..3 {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bot = c[k] + (d[k] - c[k]) * fx;
            out[k] = top + (bot - top) * fy;
        }
        out
    }
}

fn check(img: &Image) -> Result<Rgb<'_>, ImageError> {
    if img.width == 0 || img.height == 0 {
        return Err(ImageError::Empty {
            width: img.width,
            height: img.height,
        });
    }
    let bgr = match img.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => return Err(ImageError::Encoding(other.to_owned())),
    };
    let min_step = u64::from(img.width) * 3;
    let need = u64::from(img.step) * u64::from(img.height - 1) + min_step;
    if u64::from(img.step) < min_step || (img.data.len() as u64) < need {
        return Err(ImageError::Data {
            width: img.width,
            height: img.height,
            min_step,
            step: img.step,
            need,
            have: img.data.len(),
        });
    }
    Ok(Rgb {
        data: &img.data,
        w: img.width as usize,
        h: img.height as usize,
        step: img.step as usize,
        bgr,
    })
}

/// The input tensor's data (in the card's layout and shape) and the mapping back.
pub fn preprocess(img: &Image, card: &ModelCard) -> Result<(Vec<f32>, Mapping), ImageError> {
    let src = check(img)?;
    let spec = &card.input;
    let (mw, mh) = (card.width() as usize, card.height() as usize);
    let map = Mapping::new(spec.resize, img.width, img.height, mw as u32, mh as u32);
    let mut out = vec![0.0f32; 3 * mw * mh];
    let norm = |k: usize, v: f32| (v * spec.scale - spec.mean[k]) / spec.std[k];
    // Image area in input pixels; outside it is padding.
    let (x_lo, y_lo) = (map.pad_x, map.pad_y);
    let (x_hi, y_hi) = (
        map.pad_x + img.width as f32 * map.sx,
        map.pad_y + img.height as f32 * map.sy,
    );
    // The mapping is separable: each output column's source columns and weight (or
    // padding), and each row's, are worked out once, with the same arithmetic as a
    // per-pixel `sample(to_image(..))`.
    let taps = |n: usize, lo: f32, hi: f32, to_image: &dyn Fn(f32) -> f32, len: usize| {
        (0..n)
            .map(|i| {
                let c = i as f32 + 0.5;
                if c < lo || c >= hi {
                    return None;
                }
                let s = (to_image(c) - 0.5).clamp(0.0, (len - 1) as f32);
                let s0 = s.floor() as usize;
                let f = s - s0 as f32;
                Some((s0.min(len - 1), (s0 + 1).min(len - 1), f))
            })
            .collect::<Vec<_>>()
    };
    let cols = taps(mw, x_lo, x_hi, &|c| map.to_image(c, 0.0).0, src.w);
    let rows = taps(mh, y_lo, y_hi, &|c| map.to_image(0.0, c).1, src.h);
    for (y, row) in rows.iter().enumerate() {
        for (x, col) in cols.iter().enumerate() {
            let rgb = match (row, col) {
                (Some((y0, y1, fy)), Some((x0, x1, fx))) => {
                    let (a, b) = (src.px(*x0, *y0), src.px(*x1, *y0));
                    let (c, d) = (src.px(*x0, *y1), src.px(*x1, *y1));
                    let mut v = [0.0; 3];
                    for k in 0..3 {
                        let top = a[k] + (b[k] - a[k]) * fx;
                        let bot = c[k] + (d[k] - c[k]) * fx;
                        v[k] = top + (bot - top) * fy;
                    }
                    v
                }
                _ => [spec.pad_value; 3],
            };
            let ordered = match spec.color_order {
                ColorOrder::Rgb => rgb,
                ColorOrder::Bgr => [rgb[2], rgb[1], rgb[0]],
            };
            for (k, v) in ordered.iter().enumerate() {
                let i = match spec.layout {
                    Layout::Nchw => (k * mh + y) * mw + x,
                    Layout::Nhwc => (y * mw + x) * 3 + k,
                };
                out[i] = norm(k, *v);
            }
        }
    }
    Ok((out, map))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use std::path::Path;

    fn card() -> ModelCard {
        ModelCard::parse(
            include_str!("../../../models/test_detector.card.yaml"),
            Path::new("card"),
        )
        .unwrap()
    }

    #[test]
    fn letterbox_mapping_round_trips_within_1px() {
        for (iw, ih) in [(640, 480), (1280, 720), (480, 640), (100, 900), (321, 241)] {
            let m = Mapping::new(Resize::Letterbox, iw, ih, 320, 240);
            for (x, y) in [
                (0.0, 0.0),
                (iw as f32, ih as f32),
                (iw as f32 * 0.37, ih as f32 * 0.81),
            ] {
                let (ix, iy) = m.to_input(x, y);
                assert!((-0.01..=320.01).contains(&ix) && (-0.01..=240.01).contains(&iy));
                let (bx, by) = m.to_image(ix, iy);
                assert!(
                    (bx - x).abs() < 1.0 && (by - y).abs() < 1.0,
                    "{iw}x{ih} {x},{y} -> {bx},{by}"
                );
            }
        }
        // 640x480 into 320x240: scale 0.5, no padding; 1280x720: padding top and bottom.
        let m = Mapping::new(Resize::Letterbox, 640, 480, 320, 240);
        assert_eq!((m.sx, m.pad_x, m.pad_y), (0.5, 0.0, 0.0));
        let m = Mapping::new(Resize::Letterbox, 1280, 720, 320, 240);
        assert_eq!(m.pad_x, 0.0);
        assert!((m.pad_y - 30.0).abs() < 1e-4);
    }

    fn image(w: u32, h: u32, rgb: [u8; 3]) -> Image {
        Image {
            width: w,
            height: h,
            encoding: "rgb8".into(),
            step: w * 3,
            data: rgb.repeat((w * h) as usize),
            ..Image::default()
        }
    }

    #[test]
    fn normalises_and_pads_as_the_card_says() {
        let c = card();
        // 1280x720 red: rows 0..30 and 210..240 are white padding.
        let (t, m) = preprocess(&image(1280, 720, [255, 0, 0]), &c).unwrap();
        assert!((m.pad_y - 30.0).abs() < 1e-4);
        let at = |k: usize, y: usize, x: usize| t[(k * 240 + y) * 320 + x];
        assert!((at(0, 0, 0) - 1.0).abs() < 1e-6 && (at(1, 0, 0) - 1.0).abs() < 1e-6);
        assert!((at(0, 120, 160) - 1.0).abs() < 1e-6 && at(1, 120, 160).abs() < 1e-6);
        assert_eq!(t.len(), 3 * 240 * 320);
    }

    /// The straightforward per-pixel version of `preprocess`: what the separable one must
    /// give, value for value.
    fn reference(img: &Image, card: &ModelCard) -> Vec<f32> {
        let src = check(img).unwrap();
        let spec = &card.input;
        let (mw, mh) = (card.width() as usize, card.height() as usize);
        let map = Mapping::new(spec.resize, img.width, img.height, mw as u32, mh as u32);
        let (x_hi, y_hi) = (
            map.pad_x + img.width as f32 * map.sx,
            map.pad_y + img.height as f32 * map.sy,
        );
        let mut out = vec![0.0f32; 3 * mw * mh];
        for y in 0..mh {
            let cy = y as f32 + 0.5;
            for x in 0..mw {
                let cx = x as f32 + 0.5;
                let rgb = if cx < map.pad_x || cx >= x_hi || cy < map.pad_y || cy >= y_hi {
                    [spec.pad_value; 3]
                } else {
                    let (ix, iy) = map.to_image(cx, cy);
                    src.sample(ix - 0.5, iy - 0.5)
                };
                for k in 0..3 {
                    out[(k * mh + y) * mw + x] = (rgb[k] * spec.scale - spec.mean[k]) / spec.std[k];
                }
            }
        }
        out
    }

    #[test]
    fn separable_sampling_equals_per_pixel_sampling() {
        let c = card();
        for (w, h) in [(640u32, 480u32), (1280, 720), (333, 517), (7, 5)] {
            let mut img = image(w, h, [0; 3]);
            for (i, b) in img.data.iter_mut().enumerate() {
                *b = (i * 7919 % 251) as u8;
            }
            let (t, _) = preprocess(&img, &c).unwrap();
            let r = reference(&img, &c);
            assert_eq!(t.len(), r.len());
            for (k, (a, b)) in t.iter().zip(&r).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "{w}x{h} value {k}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn bad_images_are_errors() {
        let c = card();
        let mut e = image(0, 0, [0; 3]);
        assert!(matches!(preprocess(&e, &c), Err(ImageError::Empty { .. })));
        e = image(4, 4, [0; 3]);
        e.encoding = "mono8".into();
        assert!(matches!(preprocess(&e, &c), Err(ImageError::Encoding(_))));
        e = image(4, 4, [0; 3]);
        e.data.truncate(10);
        assert!(matches!(preprocess(&e, &c), Err(ImageError::Data { .. })));
        e = image(4, 4, [0; 3]);
        e.step = 2;
        assert!(matches!(preprocess(&e, &c), Err(ImageError::Data { .. })));
    }
}
