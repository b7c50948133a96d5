//! A nearest-box tracker: each detection takes the id (`item-<n>`) of the closest box of
//! the previous frames (centre distance, same label, within a gate), greedily, closest pairs
//! first; the rest get new ids. Tracks unseen for `forget_after` frames are dropped.

/// A tracked box.
#[derive(Debug, Clone, PartialEq)]
struct Track {
    id: u64,
    label: usize,
    center: (f32, f32),
    size: f32,
    missed: u32,
}

/// Gives stable ids across frames.
#[derive(Debug, Clone)]
pub struct Tracker {
    tracks: Vec<Track>,
    next_id: u64,
    /// A detection matches a track whose centre is within this fraction of the larger box
    /// diagonal (and `min_gate_px`).
    pub gate: f32,
    /// Smallest gate (px).
    pub min_gate_px: f32,
    /// Frames a track survives unseen.
    pub forget_after: u32,
}

impl Default for Tracker {
    fn default() -> Self {
        Self::new(0.5, 10.0, 15)
    }
}

fn center(b: &[f32; 4]) -> (f32, f32) {
    ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0)
}

fn diag(b: &[f32; 4]) -> f32 {
    (b[2] - b[0]).hypot(b[3] - b[1])
}

impl Tracker {
    /// A tracker with these settings.
    pub fn new(gate: f32, min_gate_px: f32, forget_after: u32) -> Self {
        Self {
            tracks: Vec::new(),
            next_id: 0,
            gate,
            min_gate_px,
            forget_after,
        }
    }

    /// Ids for this frame's boxes (with their class index), in the boxes' order.
    pub fn update(&mut self, boxes: &[([f32; 4], usize)]) -> Vec<String> {
        let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
        for (d, (b, label)) in boxes.iter().enumerate() {
            let c = center(b);
            for (t, tr) in self.tracks.iter().enumerate() {
                if tr.label != *label {
                    continue;
                }
                let dist = (c.0 - tr.center.0).hypot(c.1 - tr.center.1);
                let gate = (self.gate * diag(b).max(tr.size)).max(self.min_gate_px);
                if dist <= gate {
                    pairs.push((dist, d, t));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut det_track: Vec<Option<usize>> = vec![None; boxes.len()];
        let mut used = vec![false; self.tracks.len()];
        for (_, d, t) in pairs {
            if det_track[d].is_none() && !used[t] {
                det_track[d] = Some(t);
                used[t] = true;
            }
        }
        for (t, tr) in self.tracks.iter_mut().enumerate() {
            if !used[t] {
                tr.missed += 1;
            }
        }
        let mut ids = Vec::with_capacity(boxes.len());
        for (d, (b, label)) in boxes.iter().enumerate() {
            let id = match det_track[d] {
                Some(t) => {
                    let tr = &mut self.tracks[t];
                    tr.center = center(b);
                    tr.size = diag(b);
                    tr.missed = 0;
                    tr.id
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    self.tracks.push(Track {
                        id,
                        label: *label,
                        center: center(b),
                        size: diag(b),
                        missed: 0,
                    });
                    id
                }
            };
            ids.push(format!("item-{id}"));
        }
        let forget = self.forget_after;
        self.tracks.retain(|t| t.missed <= forget);
        ids
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    #[test]
    fn keeps_ids_across_frames() {
        let mut t = Tracker::default();
        let a = [10.0, 10.0, 50.0, 50.0];
        let b = [200.0, 100.0, 260.0, 160.0];
        assert_eq!(t.update(&[(a, 0), (b, 1)]), ["item-0", "item-1"]);
        // Moved a little, other order: same ids.
        let a2 = [14.0, 12.0, 54.0, 52.0];
        let b2 = [205.0, 98.0, 265.0, 158.0];
        assert_eq!(t.update(&[(b2, 1), (a2, 0)]), ["item-1", "item-0"]);
        // One missing for a frame, then back; a new item gets a new id.
        assert_eq!(t.update(&[(b2, 1)]), ["item-1"]);
        let c = [400.0, 300.0, 440.0, 340.0];
        assert_eq!(
            t.update(&[(a2, 0), (b2, 1), (c, 0)]),
            ["item-0", "item-1", "item-2"]
        );
        // Another label at the same place is another item.
        assert_eq!(t.update(&[(a2, 2)]), ["item-3"]);
        // Two detections near one track: the closer keeps the id.
        let mut t = Tracker::default();
        t.update(&[(a, 0)]);
        let near = [11.0, 10.0, 51.0, 50.0];
        let farther = [20.0, 10.0, 60.0, 50.0];
        assert_eq!(t.update(&[(farther, 0), (near, 0)]), ["item-1", "item-0"]);
    }

    #[test]
    fn forgets_after_a_while() {
        let mut t = Tracker::new(0.5, 10.0, 2);
        let a = [10.0, 10.0, 50.0, 50.0];
        t.update(&[(a, 0)]);
        for _ in 0..3 {
            t.update(&[]);
        }
        assert_eq!(t.update(&[(a, 0)]), ["item-1"]);
    }
}
