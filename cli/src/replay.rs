//! `feeding replay`: a recorded plate through the perception nodes' own logic, in one
//! process and in bag order, so the result is the same on every run: the camera's pairing
//! and normalisation (when the bag holds the RealSense topics), detection, the environment
//! classifier and SPANet, each configured from its ROS 2 parameter file as the node would
//! be. Their outputs are written to an MCAP in rosbag2's conventions on the nodes' topics
//! (`/feeding/food_items/detected`, `.../classified`, `.../scored`), each message stamped
//! with the log time of the input message that completed its frame (no wall clock).

use std::path::{Path, PathBuf};

use feeding_camera::{Event, FramePairer};
use feeding_detection::Detector;
use feeding_env_classifier::EnvClassifier;
use feeding_msgs::cdr;
use feeding_msgs::feeding::{FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::{CameraInfo, Image};
use feeding_msgs::RosMessage;
use feeding_node_shell::names;
use feeding_node_shell::{qos, Params};
use feeding_spanet::Spanet;

use crate::bag::reader::{scan, BagReader, ReadError};
use crate::bag::writer::{BagWriter, Compression, WriteError};

/// The input topics, as the nodes name them by default.
pub const RGBD_TOPIC: &str = names::RGBD;
/// RealSense colour.
pub const COLOR_TOPIC: &str = names::COLOR_IMAGE;
/// RealSense aligned depth.
pub const DEPTH_TOPIC: &str = names::ALIGNED_DEPTH;
/// RealSense camera info.
pub const INFO_TOPIC: &str = names::COLOR_INFO;
/// The outputs, in pipeline order.
pub const OUTPUT_TOPICS: [&str; 3] = [
    names::ITEMS_DETECTED,
    names::ITEMS_CLASSIFIED,
    names::ITEMS_SCORED,
];

/// Why a replay cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The input bag.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The output bag.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A node's parameters.
    #[error("{node} parameters: {why}")]
    Params {
        /// The node.
        node: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A node cannot start (model missing, ...).
    #[error("{node} cannot start: {why}")]
    Start {
        /// The node.
        node: &'static str,
        /// Why.
        why: String,
    },
    /// The bag holds neither frames nor the camera topics.
    #[error("{path}: no {RGBD_TOPIC} (feeding_msgs/msg/RgbdFrame) and no {COLOR_TOPIC} + {DEPTH_TOPIC} + {INFO_TOPIC} to replay")]
    NoInput {
        /// The bag.
        path: PathBuf,
    },
    /// A result that does not encode (a bug).
    #[error("encoding {topic}: {why}")]
    Encode {
        /// The topic.
        topic: &'static str,
        /// Why.
        why: String,
    },
}

/// Where the nodes' parameters come from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplayConfig {
    /// Parameter files read for every node (each takes its own section, as
    /// `--params-file` does), e.g. `config/camera.yaml`, `config/detection.yaml`, ...
    pub params_files: Vec<PathBuf>,
    /// `name:=value` overrides, per node: (node, name, value).
    pub overrides: Vec<(String, String, String)>,
}

impl ReplayConfig {
    /// The project's parameter files in `dir` (`camera.yaml`, `detection.yaml`,
    /// `env_classifier.yaml`, `spanet.yaml`), those that exist.
    pub fn from_config_dir(dir: &Path) -> Self {
        let params_files = ["camera", "detection", "env_classifier", "spanet"]
            .iter()
            .map(|n| dir.join(format!("{n}.yaml")))
            .filter(|p| p.is_file())
            .collect();
        Self {
            params_files,
            overrides: Vec::new(),
        }
    }

    fn params(
        &self,
        node: &'static str,
        decls: &[feeding_node_shell::ParamDecl],
    ) -> Result<Params, ReplayError> {
        let cli: Vec<(String, String)> = self
            .overrides
            .iter()
            .filter(|(n, _, _)| n == node)
            .map(|(_, k, v)| (k.clone(), v.clone()))
            .collect();
        Params::resolve("/", node, decls, &self.params_files, &cli).map_err(|e| {
            ReplayError::Params {
                node,
                why: e.to_string(),
            }
        })
    }
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplaySummary {
    /// Frames run through the three stages.
    pub frames: u64,
    /// Items scored (with six rates), over all frames.
    pub items_scored: u64,
    /// Items left without rates, over all frames.
    pub items_unscored: u64,
    /// Input messages or frames dropped, each with its reason (first 100 kept).
    pub dropped: Vec<String>,
    /// How many were dropped in all.
    pub dropped_count: u64,
    /// Messages written.
    pub messages_written: u64,
}

impl ReplaySummary {
    /// Counts a drop and keeps its reason (the first 100).
    pub fn drop(&mut self, why: String) {
        self.dropped_count += 1;
        if self.dropped.len() < 100 {
            self.dropped.push(why);
        }
    }
}

/// The three perception stages, configured as the nodes are.
pub struct Pipeline {
    detector: Detector,
    classifier: EnvClassifier,
    spanet: Spanet,
}

/// One frame's outputs, in pipeline order.
pub type StageOutputs = [FoodItemArray; 3];

impl Pipeline {
    /// Starts the stages from `cfg`'s parameters.
    pub fn new(cfg: &ReplayConfig) -> Result<Self, ReplayError> {
        let start = |node: &'static str| {
            move |e: &dyn std::fmt::Display| ReplayError::Start {
                node,
                why: e.to_string(),
            }
        };
        let p = cfg.params("detection", &feeding_detection::params::decls())?;
        let dcfg = feeding_detection::params::config(&p).map_err(|e| ReplayError::Params {
            node: "detection",
            why: e.to_string(),
        })?;
        let detector = Detector::new(&dcfg).map_err(|e| start("detection")(&e))?;
        let p = cfg.params("env_classifier", &feeding_env_classifier::params::decls())?;
        let ecfg = feeding_env_classifier::params::config(&p).map_err(|e| ReplayError::Params {
            node: "env_classifier",
            why: e.to_string(),
        })?;
        let classifier = EnvClassifier::new(ecfg).map_err(|e| start("env_classifier")(&e))?;
        let p = cfg.params("spanet", &feeding_spanet::params::decls())?;
        let scfg = feeding_spanet::params::config(&p).map_err(|e| ReplayError::Params {
            node: "spanet",
            why: e.to_string(),
        })?;
        let spanet = Spanet::new(&scfg).map_err(|e| start("spanet")(&e))?;
        Ok(Self {
            detector,
            classifier,
            spanet,
        })
    }

    /// Runs one frame through detection, classification and scoring, as the nodes do
    /// (a stage that fails on the frame passes its input on, as the node publishes it).
    pub fn run(&mut self, frame: &RgbdFrame, summary: &mut ReplaySummary) -> StageOutputs {
        self.run_timed(frame, summary).0
    }

    /// [`Pipeline::run`], with the time each stage took (detection, classifier, SPANet).
    pub fn run_timed(
        &mut self,
        frame: &RgbdFrame,
        summary: &mut ReplaySummary,
    ) -> (StageOutputs, [std::time::Duration; 3]) {
        let t0 = std::time::Instant::now();
        let detected = match self.detector.process(frame) {
            Ok(d) => d,
            Err(e) => {
                summary.drop(format!("detection skipped a frame: {e}"));
                FoodItemArray {
                    header: frame.header.clone(),
                    ..FoodItemArray::default()
                }
            }
        };
        let t1 = std::time::Instant::now();
        let classified = match self.classifier.classify(frame, &detected) {
            Ok(c) => c.items,
            Err(e) => {
                summary.drop(format!("env_classifier: items UNKNOWN: {e}"));
                feeding_env_classifier::all_unknown(&detected)
            }
        };
        let t2 = std::time::Instant::now();
        let scored = match self.spanet.score(frame, classified.clone()) {
            Ok(s) => s.items,
            Err(e) => {
                summary.drop(format!("spanet: frame not scored: {e}"));
                classified.clone()
            }
        };
        for i in &scored.items {
            if i.success_rates.len() == 6 {
                summary.items_scored += 1;
            } else {
                summary.items_unscored += 1;
            }
        }
        let t3 = std::time::Instant::now();
        summary.frames += 1;
        ([detected, classified, scored], [t1 - t0, t2 - t1, t3 - t2])
    }

    /// The SPANet stage (for benchmarks).
    pub fn spanet(&mut self) -> &mut Spanet {
        &mut self.spanet
    }

    /// The environment classifier stage (for benchmarks).
    pub fn classifier(&mut self) -> &mut EnvClassifier {
        &mut self.classifier
    }
}

enum Source {
    Rgbd,
    Camera(Box<FramePairer>),
}

/// Which input `input` holds (one pass over the bag): its `/feeding/rgbd` frames, else
/// the RealSense topics with a pairer configured from the camera's parameters.
fn frame_source(input: &Path, cfg: &ReplayConfig) -> Result<Source, ReplayError> {
    let bag = scan(input)?;
    let has = |topic: &str| bag.channels.iter().any(|c| c.topic == topic);
    if has(RGBD_TOPIC) {
        Ok(Source::Rgbd)
    } else if has(COLOR_TOPIC) && has(DEPTH_TOPIC) && has(INFO_TOPIC) {
        let p = cfg.params("camera", &feeding_camera::params::decls())?;
        let pc = feeding_camera::params::pairer_config(&p).map_err(|e| ReplayError::Params {
            node: "camera",
            why: e.to_string(),
        })?;
        Ok(Source::Camera(Box::new(FramePairer::new(pc))))
    } else {
        Err(ReplayError::NoInput {
            path: input.to_owned(),
        })
    }
}

/// Calls `f` with each RGB-D frame of `input` and the log time of the message that
/// completed it, in bag order: the `/feeding/rgbd` frames when the bag has them, else the
/// RealSense topics paired and normalised as `feeding-camera` does. Undecodable messages
/// and frames the camera logic drops are counted in `summary` with their reasons.
pub fn for_each_frame(
    input: &Path,
    cfg: &ReplayConfig,
    summary: &mut ReplaySummary,
    f: impl FnMut(RgbdFrame, u64, &mut ReplaySummary) -> Result<(), ReplayError>,
) -> Result<(), ReplayError> {
    let source = frame_source(input, cfg)?;
    frames_of(input, source, summary, f)
}

/// The frames of `input` from `source`, as [`for_each_frame`] gives them.
fn frames_of(
    input: &Path,
    mut source: Source,
    summary: &mut ReplaySummary,
    mut f: impl FnMut(RgbdFrame, u64, &mut ReplaySummary) -> Result<(), ReplayError>,
) -> Result<(), ReplayError> {
    let mut reader = BagReader::open(input)?;
    while let Some(m) = reader.next_message() {
        let m = m?;
        let topic = m.channel.topic.as_str();
        let frames: Vec<RgbdFrame> = match (&mut source, topic) {
            (Source::Rgbd, RGBD_TOPIC) => match cdr::decode::<RgbdFrame>(&m.data) {
                Ok(f) => vec![f],
                Err(e) => {
                    summary.drop(format!("{topic} message {}: {e}", m.sequence));
                    continue;
                }
            },
            (Source::Camera(pairer), COLOR_TOPIC | DEPTH_TOPIC) => {
                let events = match cdr::decode::<Image>(&m.data) {
                    Ok(img) if topic == COLOR_TOPIC => pairer.push_color(img),
                    Ok(img) => pairer.push_depth(img),
                    Err(e) => {
                        summary.drop(format!("{topic} message {}: {e}", m.sequence));
                        continue;
                    }
                };
                let mut out = Vec::new();
                for ev in events {
                    match ev {
                        Event::Frame(f) => out.push(*f),
                        Event::Dropped(e) => summary.drop(format!("camera: {e}")),
                        Event::RateLimited => {}
                    }
                }
                out
            }
            (Source::Camera(pairer), INFO_TOPIC) => {
                match cdr::decode::<CameraInfo>(&m.data) {
                    Ok(ci) => pairer.push_info(ci),
                    Err(e) => summary.drop(format!("{topic} message {}: {e}", m.sequence)),
                }
                continue;
            }
            _ => continue,
        };
        for frame in frames {
            f(frame, m.log_time, summary)?;
        }
    }
    Ok(())
}

/// Replays `input` through the pipeline into `output` (which must not exist).
pub fn replay(
    input: &Path,
    output: &Path,
    cfg: &ReplayConfig,
) -> Result<ReplaySummary, ReplayError> {
    // Fail on a bag without input before creating the output or loading models.
    let source = frame_source(input, cfg)?;
    let mut pipeline = Pipeline::new(cfg)?;
    let mut writer = BagWriter::create(output, Compression::Zstd, 4 * 1024 * 1024)?;
    let qos_yaml = qos::to_rosbag2_yaml(&qos::default_qos());
    let mut channels = [0u16; 3];
    for (ch, topic) in channels.iter_mut().zip(OUTPUT_TOPICS) {
        *ch = writer
            .add_topic(topic, FoodItemArray::TYPE_NAME, &qos_yaml)?
            .0;
    }
    let mut summary = ReplaySummary::default();
    frames_of(input, source, &mut summary, |frame, log_time, summary| {
        let outs = pipeline.run(&frame, summary);
        for ((msg, ch), topic) in outs.iter().zip(channels).zip(OUTPUT_TOPICS) {
            let data = cdr::encode(msg).map_err(|e| ReplayError::Encode {
                topic,
                why: e.to_string(),
            })?;
            writer.write(ch, log_time, log_time, &data)?;
        }
        Ok(())
    })?;
    summary.messages_written = writer.finish()?;
    Ok(summary)
}
