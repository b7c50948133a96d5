//! Draws what the perception stages concluded onto the colour image: the plate circle,
//! each item's box coloured by its environment, its id and label, the skewering axis,
//! and the best action with its predicted success. What a person looks at in
//! rqt_image_view or Foxglove.

use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::Image;
use opencv::core::{Mat, Point, Rect, Scalar, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

/// The six actions, in the order of `success_rates`.
pub const ACTIONS: [&str; 6] = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"];

/// Why no image could be drawn.
#[derive(Debug, thiserror::Error)]
pub enum DebugImageError {
    /// The colour image is not a tight rgb8 image of its stated size.
    #[error("colour image is not rgb8 {w}x{h} with step {step} ({len} bytes)")]
    BadColour {
        /// Width.
        w: u32,
        /// Height.
        h: u32,
        /// Step.
        step: u32,
        /// Data length.
        len: usize,
    },
    /// The image file could not be written.
    #[error("cannot write the image {0}")]
    Write(String),
    /// OpenCV failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Box colour (RGB) of an environment.
pub fn env_colour(env: u8) -> [u8; 3] {
    match env {
        FoodItem::ISOLATED => [40, 200, 60],
        FoodItem::WALL => [255, 150, 0],
        FoodItem::STACK => [220, 0, 220],
        _ => [150, 150, 150],
    }
}

/// The environment's name as the debug image and logs write it.
pub fn env_name(env: u8) -> &'static str {
    match env {
        FoodItem::ISOLATED => "isolated",
        FoodItem::WALL => "wall",
        FoodItem::STACK => "stack",
        _ => "unknown",
    }
}

fn scalar(c: [u8; 3]) -> Scalar {
    Scalar::new(c[0] as f64, c[1] as f64, c[2] as f64, 0.0)
}

/// The best action and its rate, when the item has been scored.
pub fn best_action(item: &FoodItem) -> Option<(&'static str, f32)> {
    if item.success_rates.len() != 6 || item.success_rates.iter().any(|r| !r.is_finite()) {
        return None;
    }
    let (i, r) = item
        .success_rates
        .iter()
        .enumerate()
        .fold(
            (0, f32::MIN),
            |b, (i, r)| if *r > b.1 { (i, *r) } else { b },
        );
    Some((ACTIONS[i], r))
}

/// A tight rgb8 image as an OpenCV matrix (a copy), or why it is not one.
fn rgb8_mat(image: &Image) -> Result<Mat, DebugImageError> {
    let (w, h) = (image.width as i32, image.height as i32);
    if image.encoding != "rgb8"
        || image.step != image.width * 3
        || image.data.len() != image.width as usize * image.height as usize * 3
        || w <= 0
        || h <= 0
    {
        return Err(DebugImageError::BadColour {
            w: image.width,
            h: image.height,
            step: image.step,
            len: image.data.len(),
        });
    }
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0))?;
    img.data_bytes_mut()?.copy_from_slice(&image.data);
    Ok(img)
}

/// The annotated image (rgb8), with the frame's header.
pub fn annotate(frame: &RgbdFrame, items: &FoodItemArray) -> Result<Image, DebugImageError> {
    let c = &frame.color;
    let mut img = rgb8_mat(c)?;
    let font = imgproc::FONT_HERSHEY_SIMPLEX;
    if items.plate.found
        && items.plate.radius_px.is_finite()
        && items.plate.center_u.is_finite()
        && items.plate.center_v.is_finite()
    {
        let centre = Point::new(
            items.plate.center_u.round() as i32,
            items.plate.center_v.round() as i32,
        );
        imgproc::circle(
            &mut img,
            centre,
            items.plate.radius_px.round().clamp(0.0, 10_000.0) as i32,
            scalar([255, 230, 0]),
            2,
            imgproc::LINE_AA,
            0,
        )?;
    }
    for item in &items.items {
        let b = &item.bbox;
        let colour = scalar(env_colour(item.environment));
        let rect = Rect::new(
            b.x_offset.min(i32::MAX as u32) as i32,
            b.y_offset.min(i32::MAX as u32) as i32,
            b.width.min(i32::MAX as u32 / 2) as i32,
            b.height.min(i32::MAX as u32 / 2) as i32,
        );
        imgproc::rectangle(&mut img, rect, colour, 2, imgproc::LINE_8, 0)?;
        if let [p1, p2] = item.skewer_axis_px.as_slice() {
            if [p1.x, p1.y, p2.x, p2.y]
                .iter()
                .all(|v| v.is_finite() && v.abs() < 1e6)
            {
                imgproc::line(
                    &mut img,
                    Point::new(p1.x.round() as i32, p1.y.round() as i32),
                    Point::new(p2.x.round() as i32, p2.y.round() as i32),
                    scalar([0, 220, 255]),
                    2,
                    imgproc::LINE_AA,
                    0,
                )?;
            }
        }
        let mut label = format!("{} {} {}", item.id, item.label, env_name(item.environment));
        if let Some((a, r)) = best_action(item) {
            label.push_str(&format!(" {a} {r:.2}"));
        }
        let y = (rect.y - 6).max(12);
        imgproc::put_text(
            &mut img,
            &label,
            Point::new(rect.x, y),
            font,
            0.4,
            scalar([0, 0, 0]),
            3,
            imgproc::LINE_AA,
            false,
        )?;
        imgproc::put_text(
            &mut img,
            &label,
            Point::new(rect.x, y),
            font,
            0.4,
            colour,
            1,
            imgproc::LINE_AA,
            false,
        )?;
    }
    Ok(Image {
        header: frame.header.clone(),
        height: c.height,
        width: c.width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: c.width * 3,
        data: img.data_bytes()?.to_vec(),
    })
}

/// One acquisition attempt to mark on a plate image: where (pixels), its number, the
/// action and whether the food came up on the fork.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptMark {
    /// 1-based attempt number.
    pub number: usize,
    /// Image position of the item (its box centre), px.
    pub u: f64,
    /// Image position, px.
    pub v: f64,
    /// The action performed (`VS0` .. `TA90`).
    pub action: String,
    /// Food on the fork.
    pub acquired: bool,
}

/// `image` (rgb8, e.g. a `/feeding/debug_image` of the full plate) with each attempt
/// marked: a disc (green: food on the fork, red: not) and "#n ACTION".
pub fn mark_attempts(image: &Image, marks: &[AttemptMark]) -> Result<Image, DebugImageError> {
    let mut img = rgb8_mat(image)?;
    let (w, h) = (img.cols(), img.rows());
    for (k, m) in marks.iter().enumerate() {
        if !(m.u.is_finite() && m.v.is_finite()) {
            continue;
        }
        let (u, v) = (
            m.u.clamp(0.0, f64::from(w - 1)) as i32,
            m.v.clamp(0.0, f64::from(h - 1)) as i32,
        );
        let colour = if m.acquired {
            [40, 200, 60]
        } else {
            [230, 40, 40]
        };
        imgproc::circle(
            &mut img,
            Point::new(u, v),
            6,
            scalar(colour),
            -1,
            imgproc::LINE_AA,
            0,
        )?;
        // Several attempts on one spot: stack their labels.
        let label = format!("#{} {}", m.number, m.action);
        let y = (v + 18 + 14 * (k as i32 % 3)).min(h - 4);
        for (thick, c) in [(3, [0, 0, 0]), (1, colour)] {
            imgproc::put_text(
                &mut img,
                &label,
                Point::new((u - 20).max(0), y),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.45,
                scalar(c),
                thick,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    Ok(Image {
        data: img.data_bytes()?.to_vec(),
        ..image.clone()
    })
}

/// An rgb8 image as JPEG bytes at `quality` (1..100): what the bite-choice page shows.
pub fn encode_jpeg(image: &Image, quality: i32) -> Result<Vec<u8>, DebugImageError> {
    let rgb = rgb8_mat(image)?;
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&rgb, &mut bgr, imgproc::COLOR_RGB2BGR)?;
    let mut buf = opencv::core::Vector::<u8>::new();
    let params = opencv::core::Vector::<i32>::from_slice(&[
        opencv::imgcodecs::IMWRITE_JPEG_QUALITY,
        quality.clamp(1, 100),
    ]);
    if opencv::imgcodecs::imencode(".jpg", &bgr, &mut buf, &params)? {
        Ok(buf.to_vec())
    } else {
        Err(DebugImageError::Write("JPEG in memory".into()))
    }
}

/// Writes an rgb8 image to `path` (PNG, or any format OpenCV knows by the extension).
pub fn save_image(image: &Image, path: &std::path::Path) -> Result<(), DebugImageError> {
    let rgb = rgb8_mat(image)?;
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&rgb, &mut bgr, imgproc::COLOR_RGB2BGR)?;
    let name = path.to_string_lossy();
    if opencv::imgcodecs::imwrite_def(path, &bgr)? {
        Ok(())
    } else {
        Err(DebugImageError::Write(name.into_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feeding_msgs::geometry_msgs::Point as P;
    use feeding_msgs::sensor_msgs::RegionOfInterest;

    fn frame(w: u32, h: u32) -> RgbdFrame {
        RgbdFrame {
            color: Image {
                height: h,
                width: w,
                encoding: "rgb8".into(),
                step: w * 3,
                data: vec![255; (w * h * 3) as usize],
                ..Image::default()
            },
            ..RgbdFrame::default()
        }
    }

    fn px(img: &Image, u: u32, v: u32) -> [u8; 3] {
        let o = ((v * img.width + u) * 3) as usize;
        [img.data[o], img.data[o + 1], img.data[o + 2]]
    }

    #[test]
    fn boxes_axis_and_plate_are_drawn() {
        let f = frame(200, 150);
        let mut items = FoodItemArray {
            plate: feeding_msgs::feeding::Plate {
                found: true,
                center_u: 100.0,
                center_v: 75.0,
                radius_px: 60.0,
                table_plane: [0.0; 3],
            },
            ..FoodItemArray::default()
        };
        items.items.push(FoodItem {
            id: "item-1".into(),
            label: "carrot".into(),
            bbox: RegionOfInterest {
                x_offset: 50,
                y_offset: 60,
                width: 40,
                height: 30,
                do_rectify: false,
            },
            environment: FoodItem::STACK,
            success_rates: vec![0.1, 0.2, 0.3, 0.4, 0.9, 0.5],
            skewer_axis_px: vec![
                P {
                    x: 55.0,
                    y: 75.0,
                    z: 0.0,
                },
                P {
                    x: 85.0,
                    y: 75.0,
                    z: 0.0,
                },
            ],
            ..FoodItem::default()
        });
        let img = annotate(&f, &items).unwrap();
        assert_eq!(px(&img, 50, 70), env_colour(FoodItem::STACK), "box edge");
        assert_eq!(px(&img, 70, 75), [0, 220, 255], "axis");
        assert_eq!(px(&img, 160, 75)[2], 0, "plate circle");
        assert_eq!(px(&img, 10, 140), [255, 255, 255], "untouched background");
        assert_eq!(best_action(&items.items[0]), Some(("TA0", 0.9)));
    }

    #[test]
    fn bad_input_is_an_error_or_ignored() {
        let mut f = frame(20, 10);
        f.color.data.truncate(5);
        assert!(matches!(
            annotate(&f, &FoodItemArray::default()),
            Err(DebugImageError::BadColour { .. })
        ));
        let f = frame(20, 10);
        let mut items = FoodItemArray::default();
        items.items.push(FoodItem {
            bbox: RegionOfInterest {
                x_offset: u32::MAX,
                y_offset: 5,
                width: u32::MAX,
                height: 3,
                do_rectify: false,
            },
            success_rates: vec![f32::NAN; 6],
            skewer_axis_px: vec![
                P {
                    x: f64::NAN,
                    y: 0.0,
                    z: 0.0,
                },
                P::default(),
            ],
            ..FoodItem::default()
        });
        items.plate = feeding_msgs::feeding::Plate {
            found: true,
            center_u: f32::NAN,
            ..Default::default()
        };
        assert!(annotate(&f, &items).is_ok());
        assert_eq!(best_action(&items.items[0]), None);
    }

    #[test]
    fn attempts_are_marked_green_when_acquired_and_red_when_not() {
        let base = frame(200, 100).color;
        let marks = [
            AttemptMark {
                number: 1,
                u: 50.0,
                v: 30.0,
                action: "TA90".into(),
                acquired: true,
            },
            AttemptMark {
                number: 2,
                u: 150.0,
                v: 30.0,
                action: "VS0".into(),
                acquired: false,
            },
            AttemptMark {
                number: 3,
                u: f64::NAN,
                v: 1e9,
                action: "VS0".into(),
                acquired: false,
            },
        ];
        let out = mark_attempts(&base, &marks).unwrap();
        assert_eq!(
            (out.width, out.height, out.data.len()),
            (200, 100, base.data.len())
        );
        assert_eq!(px(&out, 50, 30), [40, 200, 60]);
        assert_eq!(px(&out, 150, 30), [230, 40, 40]);
        assert_eq!(px(&out, 100, 90), [255, 255, 255]);
        let bad = Image {
            data: vec![0; 5],
            ..base
        };
        assert!(mark_attempts(&bad, &marks).is_err());
    }
}
