//! Crop geometry: which image region becomes the model input, and how points map between
//! image pixels and model-input pixels (both ways, including the letterbox offset).

use feeding_msgs::sensor_msgs::RegionOfInterest;
use feeding_node_shell::pixels::round_u8;

/// Why a crop cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CropError {
    /// A box with no area.
    #[error("box {width}x{height} at ({x}, {y}) has no area")]
    EmptyBox {
        /// Left.
        x: u32,
        /// Top.
        y: u32,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// A box entirely outside the image.
    #[error("box at ({x}, {y}) lies outside the {image_w}x{image_h} image")]
    OutsideImage {
        /// Left.
        x: u32,
        /// Top.
        y: u32,
        /// Image width.
        image_w: u32,
        /// Image height.
        image_h: u32,
    },
    /// A model input size of zero, or a margin that is negative or not finite.
    #[error("bad crop settings: {0}")]
    Settings(String),
}

/// How the crop is made (from the model card).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropSpec {
    /// Model input side (square), pixels.
    pub input_size: u32,
    /// Extra context around the box, as a fraction of its long side on each side.
    pub margin: f64,
}

/// One item's crop: a square window in the image (it may extend past the image edges,
/// which are padded), scaled to the model input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crop {
    /// Window left edge in image pixels (may be negative).
    pub x0: f64,
    /// Window top edge in image pixels (may be negative).
    pub y0: f64,
    /// Window side in image pixels.
    pub side: f64,
    /// Model input pixels per image pixel.
    pub scale: f64,
    /// Model input side.
    pub input_size: u32,
}

impl Crop {
    /// The crop of `bbox` in an image of `image_w` x `image_h`.
    pub fn new(
        bbox: &RegionOfInterest,
        image_w: u32,
        image_h: u32,
        spec: CropSpec,
    ) -> Result<Self, CropError> {
        if spec.input_size == 0 || !spec.margin.is_finite() || spec.margin < 0.0 {
            return Err(CropError::Settings(format!(
                "input_size {} margin {}",
                spec.input_size, spec.margin
            )));
        }
        if bbox.width == 0 || bbox.height == 0 {
            return Err(CropError::EmptyBox {
                x: bbox.x_offset,
                y: bbox.y_offset,
                width: bbox.width,
                height: bbox.height,
            });
        }
        if bbox.x_offset >= image_w || bbox.y_offset >= image_h {
            return Err(CropError::OutsideImage {
                x: bbox.x_offset,
                y: bbox.y_offset,
                image_w,
                image_h,
            });
        }
        // Clip the box to the image first: a detector may report boxes past the edge.
        let x1 = (bbox.x_offset as f64 + bbox.width as f64).min(image_w as f64);
        let y1 = (bbox.y_offset as f64 + bbox.height as f64).min(image_h as f64);
        let (bx, by) = (bbox.x_offset as f64, bbox.y_offset as f64);
        let (w, h) = (x1 - bx, y1 - by);
        let side = w.max(h) * (1.0 + 2.0 * spec.margin);
        let (cx, cy) = (bx + w / 2.0, by + h / 2.0);
        Ok(Self {
            x0: cx - side / 2.0,
            y0: cy - side / 2.0,
            side,
            scale: spec.input_size as f64 / side,
            input_size: spec.input_size,
        })
    }

    /// Image pixel -> model-input pixel (continuous coordinates, pixel centres at .5).
    pub fn to_input(&self, u: f64, v: f64) -> (f64, f64) {
        ((u - self.x0) * self.scale, (v - self.y0) * self.scale)
    }

    /// Model-input pixel -> image pixel.
    pub fn to_image(&self, x: f64, y: f64) -> (f64, f64) {
        (x / self.scale + self.x0, y / self.scale + self.y0)
    }

    /// A point normalised to the crop ([0, 1] across the model input, as SPANet outputs
    /// its axis end points) -> image pixel.
    pub fn normalised_to_image(&self, nx: f64, ny: f64) -> (f64, f64) {
        self.to_image(nx * self.input_size as f64, ny * self.input_size as f64)
    }

    /// Samples the crop from an RGB image (bilinear, padded with `pad` outside the image),
    /// as `input_size` x `input_size` x 3 bytes, row-major. The mapping is separable, so
    /// source columns and rows with their weights are worked out once per output column and
    /// row (this runs for every item of every frame).
    pub fn sample_rgb(&self, rgb: &[u8], image_w: u32, image_h: u32, pad: [u8; 3]) -> Vec<u8> {
        let n = self.input_size as usize;
        let mut out = vec![0u8; n * n * 3];
        self.sample_rgb_into(rgb, image_w, image_h, pad, &mut out);
        out
    }

    /// [`Crop::sample_rgb`] into `out` (at least `input_size`^2 * 3 bytes; a shorter `out`
    /// is left as it is), reusing the caller's buffer.
    pub fn sample_rgb_into(
        &self,
        rgb: &[u8],
        image_w: u32,
        image_h: u32,
        pad: [u8; 3],
        out: &mut [u8],
    ) {
        let n = self.input_size as usize;
        let (w, h) = (image_w as usize, image_h as usize);
        if out.len() < n * n * 3 {
            return;
        }
        let out = &mut out[..n * n * 3];
        if w == 0 || h == 0 || rgb.len() < w * h * 3 {
            out.fill(0);
            return;
        }
        // Per output index: (first source index, second, weight of the second), or None
        // when the sample falls outside the image.
        let taps = |offset: f64, len: usize| -> Vec<Option<(usize, usize, f32)>> {
            (0..n)
                .map(|i| {
                    let s = (i as f64 + 0.5) / self.scale + offset - 0.5;
                    if s < -0.5 || s > len as f64 - 0.5 {
                        return None;
                    }
                    let s0 = s.floor().clamp(0.0, (len - 1) as f64);
                    let s1 = (s0 + 1.0).min((len - 1) as f64);
                    let f = (s - s0).clamp(0.0, 1.0) as f32;
                    Some((s0 as usize, s1 as usize, f))
                })
                .collect()
        };
        let cols = taps(self.x0, w);
        let rows = taps(self.y0, h);
        for (y, row) in rows.iter().enumerate() {
            let line = &mut out[y * n * 3..(y + 1) * n * 3];
            let Some((v0, v1, fv)) = *row else {
                for px in line.chunks_exact_mut(3) {
                    px.copy_from_slice(&pad);
                }
                continue;
            };
            let (r0, r1) = (
                &rgb[v0 * w * 3..(v0 + 1) * w * 3],
                &rgb[v1 * w * 3..(v1 + 1) * w * 3],
            );
            for (px, col) in line.chunks_exact_mut(3).zip(&cols) {
                let Some((u0, u1, fu)) = *col else {
                    px.copy_from_slice(&pad);
                    continue;
                };
                let (a, b) = (&r0[u0 * 3..u0 * 3 + 3], &r0[u1 * 3..u1 * 3 + 3]);
                let (d, e) = (&r1[u0 * 3..u0 * 3 + 3], &r1[u1 * 3..u1 * 3 + 3]);
                for c in 0..3 {
                    let (a, b) = (f32::from(a[c]), f32::from(b[c]));
                    let (d, e) = (f32::from(d[c]), f32::from(e[c]));
                    let top = a + (b - a) * fu;
                    let bottom = d + (e - d) * fu;
                    px[c] = round_u8(top + (bottom - top) * fv);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roi(x: u32, y: u32, w: u32, h: u32) -> RegionOfInterest {
        RegionOfInterest {
            x_offset: x,
            y_offset: y,
            width: w,
            height: h,
            do_rectify: false,
        }
    }

    const SPEC: CropSpec = CropSpec {
        input_size: 144,
        margin: 0.1,
    };

    #[test]
    fn points_round_trip_within_a_pixel_for_wide_tall_and_edge_boxes() {
        for b in [
            roi(100, 200, 120, 30),
            roi(300, 50, 25, 140),
            roi(0, 0, 60, 40),
            roi(600, 440, 40, 40),
            roi(620, 100, 60, 20),
        ] {
            let c = Crop::new(&b, 640, 480, SPEC).unwrap();
            for (u, v) in [
                (b.x_offset as f64, b.y_offset as f64),
                (b.x_offset as f64 + 5.5, b.y_offset as f64 + 3.25),
            ] {
                let (x, y) = c.to_input(u, v);
                let (u2, v2) = c.to_image(x, y);
                assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9);
            }
            // The box's centre maps to the input's centre; its long side spans 1/(1+2m) of it.
            let cx = b.x_offset as f64 + (b.width.min(640 - b.x_offset)) as f64 / 2.0;
            let cy = b.y_offset as f64 + (b.height.min(480 - b.y_offset)) as f64 / 2.0;
            let (x, y) = c.to_input(cx, cy);
            assert!(
                (x - 72.0).abs() < 1.0 && (y - 72.0).abs() < 1.0,
                "{b:?}: centre at ({x}, {y})"
            );
            let (nx, ny) = c.normalised_to_image(0.5, 0.5);
            assert!((nx - cx).abs() < 1.0 && (ny - cy).abs() < 1.0);
        }
    }

    #[test]
    fn sampled_pixels_come_from_the_right_place() {
        // An image whose pixel value encodes its column and row.
        let (w, h) = (200u32, 100u32);
        let rgb: Vec<u8> = (0..h)
            .flat_map(|v| (0..w).flat_map(move |u| [u as u8, v as u8, 7]))
            .collect();
        let c = Crop::new(
            &roi(50, 20, 40, 40),
            w,
            h,
            CropSpec {
                input_size: 40,
                margin: 0.0,
            },
        )
        .unwrap();
        let out = c.sample_rgb(&rgb, w, h, [0, 0, 0]);
        // Input pixel (10, 5) is image pixel (60, 25).
        let o = (5 * 40 + 10) * 3;
        assert_eq!(&out[o..o + 3], &[60, 25, 7]);
        // Past the image edge: padding.
        let c = Crop::new(
            &roi(0, 0, 20, 20),
            w,
            h,
            CropSpec {
                input_size: 40,
                margin: 0.5,
            },
        )
        .unwrap();
        let out = c.sample_rgb(&rgb, w, h, [1, 2, 3]);
        assert_eq!(&out[0..3], &[1, 2, 3]);
    }

    #[test]
    fn sampling_into_a_reused_buffer_gives_the_same_crop() {
        let (w, h) = (64u32, 48u32);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
        let mut buf = vec![7u8; 144 * 144 * 3];
        for b in [roi(3, 5, 20, 11), roi(50, 40, 30, 30), roi(0, 0, 64, 48)] {
            let c = Crop::new(&b, w, h, SPEC).unwrap();
            c.sample_rgb_into(&rgb, w, h, [1, 2, 3], &mut buf);
            assert_eq!(buf, c.sample_rgb(&rgb, w, h, [1, 2, 3]));
        }
    }

    #[test]
    fn bad_boxes_are_errors() {
        assert!(matches!(
            Crop::new(&roi(10, 10, 0, 5), 640, 480, SPEC),
            Err(CropError::EmptyBox { .. })
        ));
        assert!(matches!(
            Crop::new(&roi(700, 10, 5, 5), 640, 480, SPEC),
            Err(CropError::OutsideImage { .. })
        ));
        assert!(matches!(
            Crop::new(
                &roi(1, 1, 5, 5),
                640,
                480,
                CropSpec {
                    input_size: 0,
                    margin: 0.1
                }
            ),
            Err(CropError::Settings(_))
        ));
        assert!(matches!(
            Crop::new(
                &roi(1, 1, 5, 5),
                640,
                480,
                CropSpec {
                    input_size: 9,
                    margin: f64::NAN
                }
            ),
            Err(CropError::Settings(_))
        ));
        // Huge boxes do not overflow.
        assert!(Crop::new(&roi(0, 0, u32::MAX, u32::MAX), 640, 480, SPEC).is_ok());
        // Too short an image buffer gives zeros, not a panic.
        let c = Crop::new(&roi(0, 0, 10, 10), 640, 480, SPEC).unwrap();
        assert!(c
            .sample_rgb(&[0u8; 10], 640, 480, [0, 0, 0])
            .iter()
            .all(|b| *b == 0));
    }
}
