//! Detector outputs to detections: score threshold, per-class non-maximum suppression,
//! boxes mapped from input pixels back to image pixels and clipped to the image.

use crate::preprocess::Mapping;

/// One detection in image pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Left, top, right, bottom (image px, clipped).
    pub bbox: [f32; 4],
    /// Score.
    pub score: f32,
    /// Class index.
    pub class_id: usize,
}

/// Intersection over union of two x1 y1 x2 y2 boxes (0 for empty boxes).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Thresholds of post-processing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostConfig {
    /// Keep scores at or above this.
    pub score_threshold: f32,
    /// Suppress a box overlapping a better one of its class by more than this IoU.
    pub nms_threshold: f32,
    /// At most this many detections (best first).
    pub max_detections: usize,
}

/// Raw outputs (`boxes` flat N*4 in input pixels, `scores` N, `class_ids` N) to
/// detections in image pixels, best first. Non-finite values, negative or out-of-range
/// class ids and boxes with no area after clipping are dropped.
pub fn postprocess(
    boxes: &[f32],
    scores: &[f32],
    class_ids: &[i64],
    classes: usize,
    map: &Mapping,
    cfg: &PostConfig,
) -> Vec<Detection> {
    let n = scores.len().min(class_ids.len()).min(boxes.len() / 4);
    let (w, h) = (map.image_w as f32, map.image_h as f32);
    let mut cands: Vec<Detection> = (0..n)
        .filter_map(|i| {
            let s = scores[i];
            if !s.is_finite() || s < cfg.score_threshold {
                return None;
            }
            let c = usize::try_from(class_ids[i])
                .ok()
                .filter(|&c| c < classes)?;
            let b = &boxes[i * 4..i * 4 + 4];
            if b.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let (x1, y1) = map.to_image(b[0].min(b[2]), b[1].min(b[3]));
            let (x2, y2) = map.to_image(b[0].max(b[2]), b[1].max(b[3]));
            let bbox = [
                x1.clamp(0.0, w),
                y1.clamp(0.0, h),
                x2.clamp(0.0, w),
                y2.clamp(0.0, h),
            ];
            (bbox[2] - bbox[0] >= 1.0 && bbox[3] - bbox[1] >= 1.0).then_some(Detection {
                bbox,
                score: s,
                class_id: c,
            })
        })
        .collect();
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::new();
    for d in cands {
        if kept.len() >= cfg.max_detections {
            break;
        }
        if kept
            .iter()
            .all(|k| k.class_id != d.class_id || iou(&k.bbox, &d.bbox) <= cfg.nms_threshold)
        {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use crate::card::Resize;

    const CFG: PostConfig = PostConfig {
        score_threshold: 0.3,
        nms_threshold: 0.5,
        max_detections: 100,
    };

    #[test]
    fn iou_of_known_boxes() {
        assert_eq!(iou(&[0.0, 0.0, 10.0, 10.0], &[0.0, 0.0, 10.0, 10.0]), 1.0);
        assert!((iou(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(iou(&[0.0, 0.0, 10.0, 10.0], &[20.0, 20.0, 30.0, 30.0]), 0.0);
        assert_eq!(iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn known_outputs_give_known_boxes() {
        // Input 320x240, image 640x480: boxes double.
        let map = Mapping::new(Resize::Letterbox, 640, 480, 320, 240);
        #[rustfmt::skip]
        let boxes = [
            10.0, 10.0, 50.0, 50.0,   // 0: best of a cluster
            12.0, 10.0, 52.0, 50.0,   // 1: same object, suppressed (IoU 0.9)
            12.0, 10.0, 52.0, 50.0,   // 2: same place, other class: kept
            100.0, 100.0, 140.0, 130.0, // 3: kept
            200.0, 200.0, 240.0, 240.0, // 4: below the threshold
            300.0, 220.0, 400.0, 300.0, // 5: clipped to the image
            f32::NAN, 0.0, 1.0, 1.0,  // 6: not finite
            0.0, 0.0, 10.0, 10.0,     // 7: bad class id
        ];
        let scores = [0.9, 0.8, 0.7, 0.6, 0.2, 0.5, 0.9, 0.9];
        let classes = [0, 0, 1, 2, 0, 1, 0, 7];
        let d = postprocess(&boxes, &scores, &classes, 3, &map, &CFG);
        let got: Vec<([f32; 4], usize)> = d.iter().map(|d| (d.bbox, d.class_id)).collect();
        assert_eq!(
            got,
            vec![
                ([20.0, 20.0, 100.0, 100.0], 0),
                ([24.0, 20.0, 104.0, 100.0], 1),
                ([200.0, 200.0, 280.0, 260.0], 2),
                ([600.0, 440.0, 640.0, 480.0], 1),
            ]
        );
        // A stricter NMS threshold, and the limit on the count.
        let few = PostConfig {
            max_detections: 2,
            ..CFG
        };
        assert_eq!(
            postprocess(&boxes, &scores, &classes, 3, &map, &few).len(),
            2
        );
        // Ragged or empty outputs: only whole entries are read, no panic.
        assert!(postprocess(&[], &[], &[], 3, &map, &CFG).is_empty());
        assert_eq!(
            postprocess(&boxes[..6], &scores, &classes, 3, &map, &CFG).len(),
            1
        );
    }
}
