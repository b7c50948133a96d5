//! `feeding-detection`'s core, without DDS: a RetinaNet-style detector ONNX model run
//! through ONNX Runtime (the `ort` crate, `load-dynamic`, the library from the project's
//! `.venv` onnxruntime wheel, found by `feeding-onnx`), with everything about the model's input and
//! outputs read from its model card ([`card`]), the colour image letterboxed and normalised
//! ([`preprocess`]), score threshold and NMS ([`postprocess`]), and stable item ids from a
//! nearest-box tracker ([`tracker`]).

pub mod card;
pub mod params;
pub mod postprocess;
pub mod preprocess;
pub mod tracker;

use std::path::{Path, PathBuf};

use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::sensor_msgs::RegionOfInterest;
use ort::session::Session;
use ort::value::{Tensor, TensorElementType};

pub use card::ModelCard;
pub use postprocess::{Detection, PostConfig};
use tracker::Tracker;

/// Why the detector cannot start or a frame cannot be detected.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The model card.
    #[error(transparent)]
    Card(#[from] card::CardError),
    /// The runtime or the model cannot be loaded.
    #[error(transparent)]
    Load(#[from] feeding_onnx::LoadError),
    /// The model and its card disagree.
    #[error("model {path} does not match its card {card}: {why}")]
    CardMismatch {
        /// The model.
        path: PathBuf,
        /// The card.
        card: PathBuf,
        /// What differs.
        why: String,
    },
    /// The colour image cannot be used.
    #[error(transparent)]
    Image(#[from] preprocess::ImageError),
    /// Inference failed or gave outputs of the wrong form.
    #[error("inference: {0}")]
    Inference(String),
    /// Bad settings.
    #[error("{0}")]
    Config(String),
}

/// Everything the detector needs to start.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// The ONNX model.
    pub model_path: PathBuf,
    /// Its card; empty: the model path with `.card.yaml` instead of `.onnx`.
    pub card_path: Option<PathBuf>,
    /// The ONNX Runtime library (file or directory); `None`: `ORT_DYLIB_PATH`, then `.venv`.
    pub runtime_path: Option<PathBuf>,
    /// Score threshold, NMS threshold, count limit.
    pub post: PostConfig,
    /// Intra-op threads (0: ONNX Runtime's default).
    pub threads: usize,
    /// Replaces the card's class names when not empty (same count as the card's).
    pub class_names: Vec<String>,
}

/// The card next to a model: `x.onnx` -> `x.card.yaml`.
pub fn default_card_path(model: &Path) -> PathBuf {
    model.with_extension("card.yaml")
}

/// The detector: session, card, tracker.
pub struct Detector {
    session: Session,
    card: ModelCard,
    class_names: Vec<String>,
    post: PostConfig,
    tracker: Tracker,
    /// The runtime library in use.
    pub runtime_path: PathBuf,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("card", &self.card.name)
            .field("runtime_path", &self.runtime_path)
            .finish_non_exhaustive()
    }
}

impl Detector {
    /// Replaces the score threshold, NMS threshold and count limit (the node's dynamic
    /// parameters) from the next frame on.
    pub fn set_post(&mut self, post: PostConfig) -> Result<(), DetectError> {
        if !(0.0..=1.0).contains(&post.nms_threshold) || !post.score_threshold.is_finite() {
            return Err(DetectError::Config(format!(
                "nms_threshold {} must be in [0, 1] and score_threshold {} finite",
                post.nms_threshold, post.score_threshold
            )));
        }
        self.post = post;
        Ok(())
    }

    /// Loads the card, the runtime and the model, and checks the model against the card.
    pub fn new(cfg: &DetectorConfig) -> Result<Self, DetectError> {
        if !(0.0..=1.0).contains(&cfg.post.nms_threshold) || !cfg.post.score_threshold.is_finite() {
            return Err(DetectError::Config(format!(
                "nms_threshold {} must be in [0, 1] and score_threshold {} finite",
                cfg.post.nms_threshold, cfg.post.score_threshold
            )));
        }
        let card_path = cfg
            .card_path
            .clone()
            .unwrap_or_else(|| default_card_path(&cfg.model_path));
        let card = ModelCard::load(&card_path)?;
        let class_names = if cfg.class_names.is_empty() {
            card.class_names.clone()
        } else if cfg.class_names.len() == card.class_names.len() {
            cfg.class_names.clone()
        } else {
            return Err(DetectError::Config(format!(
                "class_names has {} names, the card {} has {}",
                cfg.class_names.len(),
                card_path.display(),
                card.class_names.len()
            )));
        };
        let feeding_onnx::LoadedModel {
            session,
            runtime_path,
        } = feeding_onnx::load_model(&cfg.model_path, cfg.runtime_path.as_deref(), cfg.threads)?;
        let mismatch = |why: String| DetectError::CardMismatch {
            path: cfg.model_path.clone(),
            card: card_path.clone(),
            why,
        };
        check_against_card(&session, &card).map_err(mismatch)?;
        Ok(Self {
            session,
            card,
            class_names,
            post: cfg.post,
            tracker: Tracker::default(),
            runtime_path,
        })
    }

    /// The card in use.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The class names in use.
    pub fn class_names(&self) -> &[String] {
        &self.class_names
    }

    /// Runs the model on a frame's colour image: detections in image pixels, best first.
    pub fn detect(&mut self, frame: &RgbdFrame) -> Result<Vec<Detection>, DetectError> {
        let (data, map) = preprocess::preprocess(&frame.color, &self.card)?;
        let inf = |e: ort::Error| DetectError::Inference(e.to_string());
        let input = Tensor::from_array((self.card.input.shape.clone(), data)).map_err(inf)?;
        let outs = &self.card.outputs;
        let outputs = self
            .session
            .run(ort::inputs![self.card.input.name.as_str() => input])
            .map_err(inf)?;
        let get = |name: &str| {
            outputs
                .get(name)
                .ok_or_else(|| DetectError::Inference(format!("model gave no output {name:?}")))
        };
        let (_, boxes) = get(&outs.boxes.name)?
            .try_extract_tensor::<f32>()
            .map_err(inf)?;
        let (_, scores) = get(&outs.scores.name)?
            .try_extract_tensor::<f32>()
            .map_err(inf)?;
        let cls = get(&outs.class_ids.name)?;
        let class_ids: Vec<i64> = match cls.try_extract_tensor::<i64>() {
            Ok((_, c)) => c.to_vec(),
            Err(_) => cls
                .try_extract_tensor::<i32>()
                .map(|(_, c)| c.iter().map(|&v| i64::from(v)).collect())
                .map_err(inf)?,
        };
        if boxes.len() != scores.len() * 4 || class_ids.len() != scores.len() {
            return Err(DetectError::Inference(format!(
                "outputs disagree: {} box values, {} scores, {} class ids",
                boxes.len(),
                scores.len(),
                class_ids.len()
            )));
        }
        Ok(postprocess::postprocess(
            boxes,
            scores,
            &class_ids,
            self.class_names.len(),
            &map,
            &self.post,
        ))
    }

    /// Detects and tracks: the `FoodItemArray` of a frame (header = the frame's header).
    pub fn process(&mut self, frame: &RgbdFrame) -> Result<FoodItemArray, DetectError> {
        let dets = self.detect(frame)?;
        Ok(self.to_items(frame, &dets))
    }

    /// Tracks detections and builds the message.
    pub fn to_items(&mut self, frame: &RgbdFrame, dets: &[Detection]) -> FoodItemArray {
        let keyed: Vec<([f32; 4], usize)> = dets.iter().map(|d| (d.bbox, d.class_id)).collect();
        let ids = self.tracker.update(&keyed);
        let items = dets
            .iter()
            .zip(ids)
            .map(|(d, id)| FoodItem {
                id,
                label: self
                    .class_names
                    .get(d.class_id)
                    .cloned()
                    .unwrap_or_else(|| format!("class-{}", d.class_id)),
                detection_score: d.score,
                bbox: roi(&d.bbox),
                ..FoodItem::default()
            })
            .collect();
        FoodItemArray {
            header: frame.header.clone(),
            items,
            ..FoodItemArray::default()
        }
    }
}

/// A clipped float box to whole pixels (rounded outward to the pixel grid).
pub fn roi(b: &[f32; 4]) -> RegionOfInterest {
    let x1 = b[0].floor().max(0.0) as u32;
    let y1 = b[1].floor().max(0.0) as u32;
    let x2 = b[2].ceil().max(0.0) as u32;
    let y2 = b[3].ceil().max(0.0) as u32;
    RegionOfInterest {
        x_offset: x1,
        y_offset: y1,
        width: x2.saturating_sub(x1),
        height: y2.saturating_sub(y1),
        do_rectify: false,
    }
}

fn check_against_card(session: &Session, card: &ModelCard) -> Result<(), String> {
    let want = &card.input;
    let (ty, shape) = feeding_onnx::input_type(session, &want.name)?;
    if ty != TensorElementType::Float32 {
        return Err(format!(
            "input {:?} is {ty:?}, the card says float32",
            want.name
        ));
    }
    let agrees = shape.len() == want.shape.len()
        && shape.iter().zip(&want.shape).all(|(m, c)| *m < 0 || m == c);
    if !agrees {
        return Err(format!(
            "input {:?} has shape {shape:?}, the card says {:?} ({:?})",
            want.name, want.shape, want.layout
        ));
    }
    for o in [
        &card.outputs.boxes,
        &card.outputs.scores,
        &card.outputs.class_ids,
    ] {
        if !session.outputs().iter().any(|x| x.name() == o.name) {
            let names: Vec<&str> = session.outputs().iter().map(|i| i.name()).collect();
            return Err(format!(
                "the card's output {:?} is not among the model's outputs {names:?}",
                o.name
            ));
        }
    }
    Ok(())
}
