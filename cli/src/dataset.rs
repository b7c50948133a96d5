//! `feeding dataset export`: recorded sessions (the MCAP `scripts/demo.sh` or a robot
//! session writes) turned into training data, one record per attempt.
//!
//! For each trial (`/feeding/acquisition/trials`) the target the selector chose for it (the
//! last `/feeding/acquisition/target` before it) names the item and the frame: the
//! target's stamp is the stamp of the scored items it was chosen from
//! (`/feeding/food_items/scored`), and of the RGB-D frame they were scored on
//! (`/feeding/rgbd`, or the RealSense topics paired as `feeding-camera` pairs them). The
//! record holds that item's box, label, environment, the action performed, the outcome
//! and the peak force, and its crop made by `feeding-spanet`'s own code
//! ([`feeding_spanet::item_crop_rgb`]: the bytes the model saw before normalisation), as
//! a PNG. The attempts' full frames go to `frames/` with every scored box in COCO JSON
//! (`coco.json`), which labelling tools read, so a person can correct the labels.
//!
//! A bag without one of the topics gives an error naming it; a bag cut short exports
//! what it holds and says so; a trial that cannot be matched (no target before it, its
//! items or frame not in the bag) is listed with the reason, never dropped silently.

use feeding_node_shell::names;
use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use feeding_acquisition::Action;
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::cdr;
use feeding_msgs::feeding::{AcquisitionTarget, AcquisitionTrial, FoodItem, FoodItemArray};
use feeding_spanet::card::SpanetCard;
use serde_json::json;

use crate::bag::reader::{scan, BagReader, EndStatus, ReadError};
use crate::replay::{for_each_frame, ReplayConfig, ReplayError, ReplaySummary};
use crate::replay::{COLOR_TOPIC, DEPTH_TOPIC, INFO_TOPIC, RGBD_TOPIC};

/// The scored items, as `feeding-spanet` publishes them.
pub const SCORED_TOPIC: &str = names::ITEMS_SCORED;
/// The selector's chosen targets.
pub const TARGET_TOPIC: &str = names::TARGET;
/// Arm control's trial outcomes.
pub const TRIALS_TOPIC: &str = names::TRIALS;

/// Why an export failed as a whole.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A bag could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The frames could not be read (camera parameters, a damaged bag).
    #[error(transparent)]
    Frames(#[from] ReplayError),
    /// A bag lacks topics the export needs.
    #[error("{}: no {} in the bag (record them with `feeding bag record --topics ...`)", path.display(), missing.join(", "))]
    MissingTopics {
        /// The bag.
        path: PathBuf,
        /// The topics it lacks.
        missing: Vec<String>,
    },
    /// The output directory exists and is not empty.
    #[error("{}: the output directory is not empty (export into a new one)", path.display())]
    OutputNotEmpty {
        /// The directory.
        path: PathBuf,
    },
    /// The model card could not be read.
    #[error("model card: {0}")]
    Card(String),
    /// Writing the output failed.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS or encoder error.
        source: std::io::Error,
    },
}

/// What an export did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExportSummary {
    /// Trials found in the bags.
    pub trials: usize,
    /// Records written (one per trial that could be matched).
    pub records: usize,
    /// Full frames written (with their boxes in coco.json).
    pub frames: usize,
    /// Trials not exported, each with why.
    pub unmatched: Vec<String>,
    /// Bags that were cut short (exported up to the cut), with how much was lost.
    pub truncated: Vec<String>,
    /// Messages that did not decode, with their reasons (first 100).
    pub undecodable: Vec<String>,
}

/// One attempt as the bag tells it, before its frame is found.
#[derive(Debug, Clone)]
struct Attempt {
    /// The trial, its outcome the person's verdict when there was one.
    trial: AcquisitionTrial,
    /// Arm control's force check's outcome.
    force_check_success: bool,
    trial_log_time: u64,
    target: AcquisitionTarget,
    item: FoodItem,
}

/// Exports the attempts of `bags` into `out` (created; must be new or empty): records in
/// `attempts.jsonl`, crops in `crops/`, frames in `frames/`, boxes in `coco.json`. The
/// crops are made as the model card at `card` says; `frames` configures the camera
/// pairing for bags with the RealSense topics instead of `/feeding/rgbd`.
pub fn export(
    bags: &[PathBuf],
    out: &Path,
    card: &Path,
    frames: &ReplayConfig,
) -> Result<ExportSummary, ExportError> {
    let card = SpanetCard::load(card).map_err(|e| ExportError::Card(e.to_string()))?;
    // Check every bag before writing anything.
    for bag in bags {
        check_topics(bag)?;
    }
    if fs::read_dir(out).is_ok_and(|mut d| d.next().is_some()) {
        return Err(ExportError::OutputNotEmpty { path: out.into() });
    }
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source: std::io::Error| ExportError::Write { path, source }
    };
    for dir in [out.join("crops"), out.join("frames")] {
        fs::create_dir_all(&dir).map_err(write_err(&dir))?;
    }
    let records_path = out.join("attempts.jsonl");
    let file = fs::File::create(&records_path).map_err(write_err(&records_path))?;
    let mut records = BufWriter::new(file);
    let mut summary = ExportSummary::default();
    let mut coco = Coco::default();
    for bag in bags {
        let BagAttempts { attempts, arrays } = attempts_of(bag, &mut summary)?;
        // Frame stamp -> the attempts chosen on that frame.
        let mut wanted: HashMap<(i32, u32), Vec<usize>> = HashMap::new();
        for (i, a) in attempts.iter().enumerate() {
            let s = a.target.header.stamp;
            wanted.entry((s.sec, s.nanosec)).or_default().push(i);
        }
        let mut found = vec![false; attempts.len()];
        let mut replay_summary = ReplaySummary::default();
        let mut failure: Option<ExportError> = None;
        for_each_frame(bag, frames, &mut replay_summary, |frame, _, _| {
            let s = frame.header.stamp;
            let Some(indices) = wanted.remove(&(s.sec, s.nanosec)) else {
                return Ok(());
            };
            let result = (|| -> Result<(), ExportError> {
                let image_id = coco.images.len() + 1;
                let frame_file = format!("frames/frame_{image_id:05}.png");
                let (rgb, w, h) =
                    feeding_spanet::color_rgb8(&frame).map_err(|e| ExportError::Write {
                        path: out.join(&frame_file),
                        source: std::io::Error::other(e.to_string()),
                    })?;
                write_png(&out.join(&frame_file), rgb, w, h)?;
                coco.add_image(image_id, &frame_file, w, h);
                for it in arrays.get(&(s.sec, s.nanosec)).into_iter().flatten() {
                    coco.add_box(image_id, it);
                }
                for &i in &indices {
                    let a = &attempts[i];
                    let n = summary.records + 1;
                    let crop_file = format!("crops/attempt_{n:05}.png");
                    let px = feeding_spanet::item_crop_rgb(&card.input, &frame, &a.item.bbox)
                        .map_err(|e| ExportError::Write {
                            path: out.join(&crop_file),
                            source: std::io::Error::other(e.to_string()),
                        })?;
                    let side = card.input.size;
                    write_png(&out.join(&crop_file), &px, side, side)?;
                    let line = record(n, bag, a, &crop_file, side, &frame_file, image_id);
                    writeln!(records, "{line}").map_err(write_err(&records_path))?;
                    summary.records += 1;
                    found[i] = true;
                }
                summary.frames += 1;
                Ok(())
            })();
            if let Err(e) = result {
                // Stops the frame loop; the export's own error is returned below.
                failure = Some(e);
                return Err(ReplayError::Encode {
                    topic: "export",
                    why: "stopped".into(),
                });
            }
            Ok(())
        })
        .map_err(|e| match failure.take() {
            Some(f) => f,
            None => ExportError::from(e),
        })?;
        summary
            .undecodable
            .extend(replay_summary.dropped.into_iter().take(100));
        for (i, a) in attempts.iter().enumerate() {
            if !found[i] {
                summary.unmatched.push(format!(
                    "{}: trial at {} ({}): no frame stamped {} in the bag",
                    bag.display(),
                    a.trial_log_time,
                    a.item.id,
                    stamp_text(a.target.header.stamp)
                ));
            }
        }
    }
    records.flush().map_err(write_err(&records_path))?;
    let coco_path = out.join("coco.json");
    let text = serde_json::to_string_pretty(&coco.to_json()).map_err(|e| ExportError::Write {
        path: coco_path.clone(),
        source: std::io::Error::other(e),
    })?;
    fs::write(&coco_path, text).map_err(write_err(&coco_path))?;
    Ok(summary)
}

/// The topics a bag must hold: scored items, targets, trials and frames.
fn check_topics(bag: &Path) -> Result<(), ExportError> {
    let s = scan(bag)?;
    let has = |t: &str| s.channels.iter().any(|c| c.topic == t);
    let mut missing: Vec<String> = [SCORED_TOPIC, TARGET_TOPIC, TRIALS_TOPIC]
        .iter()
        .filter(|t| !has(t))
        .map(|t| (*t).to_string())
        .collect();
    let camera = has(COLOR_TOPIC) && has(DEPTH_TOPIC) && has(INFO_TOPIC);
    if !(has(RGBD_TOPIC) || camera) {
        missing.push(format!(
            "{RGBD_TOPIC} (or {COLOR_TOPIC} + {DEPTH_TOPIC} + {INFO_TOPIC})"
        ));
    }
    if missing.is_empty() {
        Ok(())
    } else {
        Err(ExportError::MissingTopics {
            path: bag.into(),
            missing,
        })
    }
}

/// The bag's trials, each with its target and the scored item it names.
fn attempts_of(bag: &Path, summary: &mut ExportSummary) -> Result<BagAttempts, ExportError> {
    let mut reader = BagReader::open(bag)?;
    let mut scored: BTreeMap<(i32, u32), FoodItemArray> = BTreeMap::new();
    let mut targets: Vec<(u64, AcquisitionTarget)> = Vec::new();
    let mut trials: Vec<(u64, AcquisitionTrial)> = Vec::new();
    let mut undecodable = |topic: &str, seq: u32, e: &dyn std::fmt::Display| {
        if summary.undecodable.len() < 100 {
            summary
                .undecodable
                .push(format!("{}: {topic} message {seq}: {e}", bag.display()));
        }
    };
    while let Some(m) = reader.next_message() {
        let m = m?;
        match m.channel.topic.as_str() {
            SCORED_TOPIC => match cdr::decode::<FoodItemArray>(&m.data) {
                Ok(a) => {
                    scored.insert((a.header.stamp.sec, a.header.stamp.nanosec), a);
                }
                Err(e) => undecodable(SCORED_TOPIC, m.sequence, &e),
            },
            TARGET_TOPIC => match cdr::decode::<AcquisitionTarget>(&m.data) {
                Ok(t) => targets.push((m.log_time, t)),
                Err(e) => undecodable(TARGET_TOPIC, m.sequence, &e),
            },
            TRIALS_TOPIC => match AcquisitionTrial::decode_any_version(&m.data) {
                Ok(t) => trials.push((m.log_time, t)),
                Err(e) => undecodable(TRIALS_TOPIC, m.sequence, &e),
            },
            _ => {}
        }
    }
    if let Some(EndStatus::Truncated {
        unreadable_bytes, ..
    }) = reader.end_status()
    {
        summary.truncated.push(format!(
            "{}: cut short ({unreadable_bytes} bytes at its end unreadable); exported up to the cut",
            bag.display()
        ));
    }
    // A person's verdict (the web page) repeats the stamp and item of the trial it judges
    // and overrides its outcome; the last verdict on a trial counts.
    let (verdicts, trials): (Vec<_>, Vec<_>) = trials
        .into_iter()
        .partition(|(_, t)| t.decided_by == AcquisitionTrial::DECIDED_BY_PERSON);
    for (log_time, v) in &verdicts {
        if !trials
            .iter()
            .any(|(_, t)| t.stamp == v.stamp && t.item_id == v.item_id)
        {
            summary.unmatched.push(format!(
                "{}: the person's verdict at {log_time} on item {:?}: no trial stamped {} in the bag",
                bag.display(),
                v.item_id,
                stamp_text(v.stamp)
            ));
        }
    }
    summary.trials += trials.len();
    let mut out = Vec::new();
    let mut previous_trial = 0u64;
    for (log_time, trial) in trials {
        let verdict = verdicts
            .iter()
            .rev()
            .find(|(_, v)| v.stamp == trial.stamp && v.item_id == trial.item_id)
            .map(|(_, v)| v.success);
        // The target chosen for this trial: the last one since the previous trial.
        let target = targets
            .iter()
            .rev()
            .find(|(t, _)| *t <= log_time && *t >= previous_trial)
            .map(|(_, t)| t.clone());
        previous_trial = log_time;
        let Some(target) = target else {
            summary.unmatched.push(format!(
                "{}: trial at {log_time}: no target before it",
                bag.display()
            ));
            continue;
        };
        let s = target.header.stamp;
        let item = scored
            .get(&(s.sec, s.nanosec))
            .and_then(|a| a.items.iter().find(|i| i.id == target.item_id));
        let Some(item) = item.cloned() else {
            summary.unmatched.push(format!(
                "{}: trial at {log_time}: item {:?} not among the items scored at {}",
                bag.display(),
                target.item_id,
                stamp_text(s)
            ));
            continue;
        };
        out.push(Attempt {
            force_check_success: trial.success,
            trial: AcquisitionTrial {
                success: verdict.unwrap_or(trial.success),
                decided_by: if verdict.is_some() {
                    AcquisitionTrial::DECIDED_BY_PERSON
                } else {
                    trial.decided_by
                },
                ..trial
            },
            trial_log_time: log_time,
            target,
            item,
        });
    }
    // The scored arrays of the wanted frames, for the COCO boxes.
    let mut arrays = HashMap::new();
    for a in &out {
        let s = a.target.header.stamp;
        if let Some(array) = scored.get(&(s.sec, s.nanosec)) {
            arrays.insert((s.sec, s.nanosec), array.items.clone());
        }
    }
    Ok(BagAttempts {
        attempts: out,
        arrays,
    })
}

/// A bag's matched attempts and the items scored on each of their frames.
struct BagAttempts {
    attempts: Vec<Attempt>,
    /// Frame stamp -> every item scored on it (the boxes of coco.json).
    arrays: HashMap<(i32, u32), Vec<FoodItem>>,
}

fn stamp_text(t: Time) -> String {
    format!("{}.{:09}", t.sec, t.nanosec)
}

/// One attempt's JSON record.
fn record(
    n: usize,
    bag: &Path,
    a: &Attempt,
    crop_file: &str,
    crop_size: u32,
    frame_file: &str,
    image_id: usize,
) -> serde_json::Value {
    let action = |code: u8| Action::from_index(code).map(|a| a.to_string());
    let b = &a.item.bbox;
    json!({
        "attempt": n,
        "bag": bag.display().to_string(),
        "trial_log_time_ns": a.trial_log_time,
        "frame_stamp": [a.target.header.stamp.sec, a.target.header.stamp.nanosec],
        "item_id": a.item.id,
        "label": a.item.label,
        "detection_score": a.item.detection_score,
        "box": [b.x_offset, b.y_offset, b.width, b.height],
        "environment": feeding_debug_image::env_name(a.trial.environment),
        "environment_code": a.trial.environment,
        "action": action(a.trial.action),
        "action_code": a.trial.action,
        "chosen_action": action(a.target.action),
        "expected_success": a.target.expected_success,
        "success_rates": a.item.success_rates,
        "success": a.trial.success,
        "decided_by": if a.trial.decided_by == AcquisitionTrial::DECIDED_BY_PERSON {
            "person"
        } else {
            "force check"
        },
        "force_check_success": a.force_check_success,
        "peak_force_n": a.trial.peak_force_n,
        "crop": crop_file,
        "crop_size": crop_size,
        "frame": frame_file,
        "coco_image_id": image_id,
    })
}

/// COCO detection JSON: images, their boxes, and the labels as categories.
#[derive(Default)]
struct Coco {
    images: Vec<serde_json::Value>,
    annotations: Vec<serde_json::Value>,
    categories: BTreeMap<String, usize>,
}

impl Coco {
    fn add_image(&mut self, id: usize, file: &str, width: u32, height: u32) {
        self.images.push(json!({
            "id": id, "file_name": file, "width": width, "height": height,
        }));
    }

    fn add_box(&mut self, image_id: usize, item: &FoodItem) {
        let next = self.categories.len() + 1;
        let category = *self.categories.entry(item.label.clone()).or_insert(next);
        let b = &item.bbox;
        self.annotations.push(json!({
            "id": self.annotations.len() + 1,
            "image_id": image_id,
            "category_id": category,
            "bbox": [b.x_offset, b.y_offset, b.width, b.height],
            "area": u64::from(b.width) * u64::from(b.height),
            "iscrowd": 0,
            "score": item.detection_score,
            "item_id": item.id,
        }));
    }

    fn to_json(&self) -> serde_json::Value {
        let categories: Vec<_> = self
            .categories
            .iter()
            .map(|(name, id)| json!({"id": id, "name": name}))
            .collect();
        json!({
            "info": {"description": "feeding dataset export: the frames of recorded attempts with the detector's boxes"},
            "images": self.images,
            "annotations": self.annotations,
            "categories": categories,
        })
    }
}

/// Writes `rgb` (tight rgb8, `w` x `h`) as a PNG.
fn write_png(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<(), ExportError> {
    let err = |source: std::io::Error| ExportError::Write {
        path: path.into(),
        source,
    };
    let file = fs::File::create(path).map_err(err)?;
    let mut enc = png::Encoder::new(BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc
        .write_header()
        .map_err(|e| err(std::io::Error::other(e)))?;
    writer
        .write_image_data(rgb)
        .map_err(|e| err(std::io::Error::other(e)))?;
    writer.finish().map_err(|e| err(std::io::Error::other(e)))
}
