//! `feeding-spanet`'s core, without DDS: for each classified item of a frame, the square
//! crop its model card asks for ([`crop`]), one batched ONNX Runtime inference of SPANet
//! with the environment one-hot ([`card`] says the contract), and the item filled with its
//! six success rates, its skewering axis in image pixels (mapped back from the crop, margin
//! and padding included) and its 3-D pose in the camera optical frame ([`pose`]).
//!
//! An item whose environment is UNKNOWN is scored as the `unknown_environment` parameter
//! says (ISOLATED by default, as the lab code does) and keeps `environment = UNKNOWN` in the
//! message, so a consumer sees the rates were computed on an assumed environment.
//! An item without depth keeps a zero pose (`position.z == 0`: no 3-D position).
//!
//! The skewering axis is SPANet's unless the item's own shape in depth shows a long axis
//! plainly (the upper two thirds of the item above its floor, elongated by at least
//! `shape_axis_min_elongation`): then that axis, measured, replaces the regressed one in
//! `skewer_axis_px` and the pose. Measured on the plate benchmark, SPANet's axis was off by
//! more than 45 deg on 5 of 10 contacts with melon blocks (3:2) and 3 of 22 with carrots.
//!
//! Depth readings higher above the table than `max_food_height_mm` are an occluder (the
//! forque, always in the wrist camera's view), not food: neither the depth of the pose nor
//! the shape axis reads them. Before, a carrot next to the forque's image read the forque's
//! shape as its axis, 50 deg off (plate 410034: VS90 performed as VS0, three times).

pub mod card;
pub mod crop;
pub mod params;
pub mod pose;

use std::path::{Path, PathBuf};

use feeding_msgs::feeding::{FoodItem, FoodItemArray, RgbdFrame};
use feeding_msgs::geometry_msgs::{Point, Pose, Quaternion};
use nalgebra::{Point3, Vector3};
use ort::session::Session;
use ort::value::{Tensor, TensorElementType};

pub use card::SpanetCard;
pub use crop::{Crop, CropSpec};
use pose::Intrinsics;

/// Why SPANet cannot start or a frame cannot be scored.
#[derive(Debug, thiserror::Error)]
pub enum SpanetError {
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
    /// The frame cannot be used.
    #[error("frame: {0}")]
    Frame(String),
    /// Inference failed or gave outputs of the wrong form.
    #[error("inference: {0}")]
    Inference(String),
    /// Bad settings.
    #[error("{0}")]
    Config(String),
}

/// Everything SPANet needs to start.
#[derive(Debug, Clone, PartialEq)]
pub struct SpanetConfig {
    /// The ONNX model.
    pub model_path: PathBuf,
    /// Its card; `None`: the model path with `.card.yaml` instead of `.onnx`.
    pub card_path: Option<PathBuf>,
    /// The ONNX Runtime library (file or directory); `None`: `ORT_DYLIB_PATH`, then `.venv`.
    pub runtime_path: Option<PathBuf>,
    /// Intra-op threads (0: ONNX Runtime's default).
    pub threads: usize,
    /// Environment assumed for UNKNOWN items (`FoodItem::ISOLATED`, `WALL` or `STACK`).
    pub unknown_environment: u8,
    /// At most this many items in one inference (more are run in several batches).
    pub max_batch: usize,
    /// The item's shape axis replaces SPANet's when the upper surface is at least this
    /// elongated ([`pose::shape_axis`]); 0 or less: SPANet's axis always.
    pub shape_axis_min_elongation: f64,
    /// Readings higher than this above the table plane are an occluder, not food (m).
    pub max_food_height_m: f64,
}

/// What happened to one item (for logs and tests; the message carries the results).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ItemReport {
    /// The item id.
    pub id: String,
    /// Why the item has no rates, when it has none.
    pub unscored: Option<String>,
    /// The environment was UNKNOWN (or out of range) and the default was used.
    pub environment_assumed: bool,
    /// No depth inside the box (and no table plane to fall back on): zero pose.
    pub no_depth: bool,
}

/// A scored frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// The items, with rates, axis and pose where they could be computed.
    pub items: FoodItemArray,
    /// One report per item, in the same order.
    pub reports: Vec<ItemReport>,
    /// SPANet's feature vector per item (empty for unscored items or models without one).
    pub features: Vec<Vec<f32>>,
}

/// SPANet's outputs for one frame's items before their poses ([`Spanet::infer_items`]),
/// with the inputs they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Inference {
    /// The frame's stamp (sec, nanosec).
    stamp: (i32, u32),
    /// Per item: id, box, and the environment slot the model was given (None: no crop).
    inputs: Vec<(
        String,
        feeding_msgs::sensor_msgs::RegionOfInterest,
        Option<usize>,
    )>,
    /// Per item: the model's 10-vector, when it gave a usable one.
    rows: Vec<Option<[f32; 10]>>,
    /// Per item: its crop, when it has one.
    crops: Vec<Option<Crop>>,
    /// Per item: what happened so far.
    reports: Vec<ItemReport>,
    /// Per item: the feature vector (empty when none).
    features: Vec<Vec<f32>>,
}

impl Inference {
    /// The stamp of the frame it was computed on (sec, nanosec).
    pub fn stamp(&self) -> (i32, u32) {
        self.stamp
    }
}

/// The card next to a model: `x.onnx` -> `x.card.yaml`.
pub fn default_card_path(model: &Path) -> PathBuf {
    model.with_extension("card.yaml")
}

/// SPANet: session and card.
pub struct Spanet {
    session: Session,
    card: SpanetCard,
    unknown_environment: u8,
    max_batch: usize,
    shape_axis_min_elongation: f64,
    max_food_height_m: f64,
    /// The runtime library in use.
    pub runtime_path: PathBuf,
}

impl std::fmt::Debug for Spanet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spanet")
            .field("card", &self.card.name)
            .field("runtime_path", &self.runtime_path)
            .finish_non_exhaustive()
    }
}

/// One item ready for inference.
struct Prepared {
    index: usize,
    crop: Crop,
    env_slot: usize,
}

impl Spanet {
    /// The environment assumed for UNKNOWN items from the next call on (the node's dynamic
    /// parameter): ISOLATED, WALL or STACK.
    pub fn set_unknown_environment(&mut self, env: u8) -> Result<(), SpanetError> {
        if !(FoodItem::ISOLATED..=FoodItem::STACK).contains(&env) {
            return Err(SpanetError::Config(format!(
                "unknown_environment {env} is not ISOLATED (1), WALL (2) or STACK (3)"
            )));
        }
        self.unknown_environment = env;
        Ok(())
    }

    /// Loads the card, the runtime and the model, and checks the model against the card.
    pub fn new(cfg: &SpanetConfig) -> Result<Self, SpanetError> {
        if !(FoodItem::ISOLATED..=FoodItem::STACK).contains(&cfg.unknown_environment) {
            return Err(SpanetError::Config(format!(
                "unknown_environment {} is not ISOLATED (1), WALL (2) or STACK (3)",
                cfg.unknown_environment
            )));
        }
        let card_path = cfg
            .card_path
            .clone()
            .unwrap_or_else(|| default_card_path(&cfg.model_path));
        let card = SpanetCard::load(&card_path)?;
        let loaded =
            feeding_onnx::load_model(&cfg.model_path, cfg.runtime_path.as_deref(), cfg.threads)?;
        check_against_card(&loaded.session, &card).map_err(|why| SpanetError::CardMismatch {
            path: cfg.model_path.clone(),
            card: card_path.clone(),
            why,
        })?;
        let mut spanet = Self {
            session: loaded.session,
            card,
            unknown_environment: cfg.unknown_environment,
            max_batch: cfg.max_batch.max(1),
            shape_axis_min_elongation: cfg.shape_axis_min_elongation,
            max_food_height_m: cfg.max_food_height_m,
            runtime_path: loaded.runtime_path,
        };
        spanet.warm_up()?;
        Ok(spanet)
    }

    /// The card in use.
    pub fn card(&self) -> &SpanetCard {
        &self.card
    }

    fn crop_spec(&self) -> CropSpec {
        crop_spec(&self.card.input)
    }

    /// Scores every item of `items` (the classified items of `frame`, same stamp).
    /// An error means the whole frame cannot be used (bad colour image, inference failed);
    /// a single bad item is left unscored with a reason in its report.
    pub fn score(
        &mut self,
        frame: &RgbdFrame,
        items: FoodItemArray,
    ) -> Result<Scored, SpanetError> {
        let inference = self.infer_items(frame, &items)?;
        Ok(self.finish(frame, items, inference))
    }

    /// The model's half of [`Spanet::score`]: crops and one batched inference for the
    /// items as they are (box and environment), before any pose. The result says what it
    /// was computed from, so it can stand in for the inference of any item list with the
    /// same frame, ids, boxes and environments ([`Inference::fits`]): the node runs this on
    /// the detections with each item's last known environment while the classifier
    /// works, and keeps it when the classified items agree.
    pub fn infer_items(
        &mut self,
        frame: &RgbdFrame,
        items: &FoodItemArray,
    ) -> Result<Inference, SpanetError> {
        let (rgb, w, h) = color_rgb8(frame)?;
        let n = items.items.len();
        let mut reports: Vec<ItemReport> = items
            .items
            .iter()
            .map(|i| ItemReport {
                id: i.id.clone(),
                ..ItemReport::default()
            })
            .collect();
        let mut features = vec![Vec::new(); n];
        let mut rows: Vec<Option<[f32; 10]>> = vec![None; n];
        let mut crops: Vec<Option<Crop>> = vec![None; n];
        let mut env_slots: Vec<Option<usize>> = vec![None; n];
        let spec = self.crop_spec();
        let mut prepared = Vec::with_capacity(n);
        for (index, item) in items.items.iter().enumerate() {
            match Crop::new(&item.bbox, w, h, spec) {
                Ok(crop) => {
                    let env = if (FoodItem::ISOLATED..=FoodItem::STACK).contains(&item.environment)
                    {
                        item.environment
                    } else {
                        reports[index].environment_assumed = true;
                        self.unknown_environment
                    };
                    let env_slot = self.card.env_index(env).ok_or_else(|| {
                        SpanetError::Config(format!("environment {env} is not in the card"))
                    })?;
                    crops[index] = Some(crop);
                    env_slots[index] = Some(env_slot);
                    prepared.push(Prepared {
                        index,
                        crop,
                        env_slot,
                    });
                }
                Err(e) => reports[index].unscored = Some(e.to_string()),
            }
        }
        for chunk in prepared.chunks(self.max_batch) {
            let (rates, feats) = self.infer(rgb, w, h, chunk)?;
            for (k, p) in chunk.iter().enumerate() {
                let row = &rates[k * 10..k * 10 + 10];
                if row
                    .iter()
                    .any(|v| !v.is_finite() || !(0.0..=1.0).contains(v))
                {
                    reports[p.index].unscored =
                        Some(format!("the model gave values outside [0, 1]: {row:?}"));
                    continue;
                }
                let mut r = [0f32; 10];
                r.copy_from_slice(row);
                rows[p.index] = Some(r);
                if let Some(f) = &feats {
                    features[p.index] = f[k].clone();
                }
            }
        }
        let inputs = items
            .items
            .iter()
            .zip(&env_slots)
            .map(|(i, e)| (i.id.clone(), i.bbox, *e))
            .collect();
        Ok(Inference {
            stamp: (frame.header.stamp.sec, frame.header.stamp.nanosec),
            inputs,
            rows,
            crops,
            reports,
            features,
        })
    }

    /// The environment slot the model is given for an item (UNKNOWN and out-of-range
    /// environments: the configured default), as [`Spanet::infer_items`] chooses it.
    fn env_slot(&self, item: &FoodItem) -> Option<usize> {
        let env = if (FoodItem::ISOLATED..=FoodItem::STACK).contains(&item.environment) {
            item.environment
        } else {
            self.unknown_environment
        };
        self.card.env_index(env)
    }

    /// Whether `inference` was computed from exactly these inputs: the frame's stamp, and
    /// per item, in order, the id, the box and the environment the model is given.
    pub fn fits(&self, inference: &Inference, frame: &RgbdFrame, items: &FoodItemArray) -> bool {
        let spec = self.crop_spec();
        let (w, h) = (frame.color.width, frame.color.height);
        inference.stamp == (frame.header.stamp.sec, frame.header.stamp.nanosec)
            && inference.inputs.len() == items.items.len()
            && inference
                .inputs
                .iter()
                .zip(&items.items)
                .all(|((id, bbox, slot), it)| {
                    let slot_now = match Crop::new(&it.bbox, w, h, spec) {
                        Ok(_) => self.env_slot(it),
                        Err(_) => None,
                    };
                    *id == it.id && *bbox == it.bbox && *slot == slot_now
                })
    }

    /// The rest of [`Spanet::score`] once the model has run: rates, axis and pose into
    /// each item. `inference` must fit `items` ([`Spanet::fits`]); the reports say which
    /// environments were assumed from the items given here.
    pub fn finish(&self, frame: &RgbdFrame, items: FoodItemArray, inference: Inference) -> Scored {
        let mut items = items;
        let Inference {
            rows,
            crops,
            mut reports,
            features,
            ..
        } = inference;
        for (index, item) in items.items.iter_mut().enumerate() {
            item.success_rates.clear();
            item.skewer_axis_px.clear();
            if let Some(r) = reports.get_mut(index) {
                r.id = item.id.clone();
                r.environment_assumed = !(FoodItem::ISOLATED..=FoodItem::STACK)
                    .contains(&item.environment)
                    && crops.get(index).is_some_and(Option::is_some);
            }
            let (Some(Some(row)), Some(Some(crop))) = (rows.get(index), crops.get(index)) else {
                continue;
            };
            item.success_rates = row[4..10].to_vec();
            let (u1, v1) = crop.normalised_to_image(f64::from(row[0]), f64::from(row[1]));
            let (u2, v2) = crop.normalised_to_image(f64::from(row[2]), f64::from(row[3]));
            item.skewer_axis_px = vec![
                Point {
                    x: u1,
                    y: v1,
                    z: 0.0,
                },
                Point {
                    x: u2,
                    y: v2,
                    z: 0.0,
                },
            ];
        }
        let k = Intrinsics::from_k(&frame.camera_info.k);
        for (item, report) in items.items.iter_mut().zip(reports.iter_mut()) {
            let depth = DepthRules {
                min_elongation: self.shape_axis_min_elongation,
                max_food_height_m: self.max_food_height_m,
            };
            let pose = k.and_then(|k| item_pose(frame, item, &items.plate, &k, depth));
            match pose {
                Some((p, shape_axis)) => {
                    item.pose = p;
                    if let Some(ends) = shape_axis.filter(|_| !item.skewer_axis_px.is_empty()) {
                        item.skewer_axis_px = ends.to_vec();
                    }
                }
                None => {
                    item.pose = Pose::default();
                    report.no_depth = true;
                }
            }
        }
        Scored {
            items,
            reports,
            features,
        }
    }

    /// One inference over `batch`: the 10-vectors (row-major) and the features per item.
    #[allow(clippy::type_complexity)]
    fn infer(
        &mut self,
        rgb: &[u8],
        w: u32,
        h: u32,
        batch: &[Prepared],
    ) -> Result<(Vec<f32>, Option<Vec<Vec<f32>>>), SpanetError> {
        let inp = &self.card.input;
        let s = inp.size as usize;
        let plane = s * s;
        let m = batch.len();
        let bgr = inp.color_order == "BGR";
        // Room for the padding run_batch adds, so that the tensor is allocated once.
        let b = batch_bucket(m, self.max_batch);
        let mut image = Vec::with_capacity(b * 3 * plane);
        image.resize(m * 3 * plane, 0f32);
        let mut env = Vec::with_capacity(b * 3);
        env.resize(m * 3, 0f32);
        // The normalisation of each byte value per channel, as a table: the same
        // expression, worked out 256 times instead of once per pixel.
        let mut lut = [[0f32; 256]; 3];
        for (c, table) in lut.iter_mut().enumerate() {
            let (scale, mean, std) = (inp.scale, inp.mean[c], inp.std[c]);
            for (v, x) in table.iter_mut().enumerate() {
                *x = (f32::from(v as u8) * scale - mean) / std;
            }
        }
        let mut px = vec![0u8; plane * 3];
        for (k, p) in batch.iter().enumerate() {
            p.crop.sample_rgb_into(rgb, w, h, inp.pad_value, &mut px);
            let base = k * 3 * plane;
            for (c, table) in lut.iter().enumerate() {
                let src = if bgr { 2 - c } else { c };
                let dst = &mut image[base + c * plane..base + (c + 1) * plane];
                for (d, rgb) in dst.iter_mut().zip(px.chunks_exact(3)) {
                    *d = table[usize::from(rgb[src])];
                }
            }
            env[k * 3 + p.env_slot] = 1.0;
        }
        self.run_batch(image, env, m)
    }

    /// The batch sizes the model is run with ([`batch_bucket`] of 1..=`max_batch`).
    pub fn batch_sizes(&self) -> Vec<usize> {
        let mut sizes: Vec<usize> = (1..=self.max_batch)
            .map(|m| batch_bucket(m, self.max_batch))
            .collect();
        sizes.dedup();
        sizes
    }

    /// One inference of every batch size the node will use, on blank crops: ONNX Runtime's
    /// arena and its memory plan for each input shape are made here, at start, instead of
    /// on the first plate that needs them.
    fn warm_up(&mut self) -> Result<(), SpanetError> {
        let s = self.card.input.size as usize;
        for b in self.batch_sizes() {
            let mut env = vec![0f32; b * 3];
            for row in env.chunks_exact_mut(3) {
                row[0] = 1.0;
            }
            self.run_batch(vec![0f32; b * 3 * s * s], env, b)
                .map_err(|e| SpanetError::Inference(format!("warm-up, batch of {b}: {e}")))?;
        }
        Ok(())
    }

    /// One inference on ready tensors: `image` [m, 3, S, S] normalised as the card says and
    /// `env` [m, 3] one-hot; the 10-vectors (row-major) and the features per item (m of
    /// each). The batch is padded with blank crops to [`batch_bucket`]`(m, max_batch)`
    /// items, so the model only ever sees the few shapes [`Spanet::batch_sizes`] lists
    /// (each item's outputs do not depend on the others in the batch).
    #[allow(clippy::type_complexity)]
    pub fn run_batch(
        &mut self,
        mut image: Vec<f32>,
        mut env: Vec<f32>,
        m: usize,
    ) -> Result<(Vec<f32>, Option<Vec<Vec<f32>>>), SpanetError> {
        let s = self.card.input.size as usize;
        if m == 0 || m > self.max_batch || image.len() != m * 3 * s * s || env.len() != m * 3 {
            return Err(SpanetError::Inference(format!(
                "batch of {m} (at most {}): {} image values and {} env values, {} and {} expected",
                self.max_batch,
                image.len(),
                env.len(),
                m * 3 * s * s,
                m * 3
            )));
        }
        let b = batch_bucket(m, self.max_batch);
        image.resize(b * 3 * s * s, 0.0);
        for _ in m..b {
            env.extend_from_slice(&[1.0, 0.0, 0.0]);
        }
        self.run_exact(image, env, b, m)
    }

    /// One inference of exactly `m` items (no padding), the outputs of the first `keep`.
    #[allow(clippy::type_complexity)]
    fn run_exact(
        &mut self,
        image: Vec<f32>,
        env: Vec<f32>,
        m: usize,
        keep: usize,
    ) -> Result<(Vec<f32>, Option<Vec<Vec<f32>>>), SpanetError> {
        let s = self.card.input.size as usize;
        let inf = |e: ort::Error| SpanetError::Inference(e.to_string());
        let image =
            Tensor::from_array((vec![m as i64, 3, s as i64, s as i64], image)).map_err(inf)?;
        let env = Tensor::from_array((vec![m as i64, 3], env)).map_err(inf)?;
        let card = &self.card;
        let outputs = self
            .session
            .run(ort::inputs![
                card.input.name.as_str() => image,
                card.env_input.name.as_str() => env,
            ])
            .map_err(inf)?;
        let name = &card.outputs.rates.name;
        let rates = outputs
            .get(name)
            .ok_or_else(|| SpanetError::Inference(format!("model gave no output {name:?}")))?
            .try_extract_tensor::<f32>()
            .map_err(inf)?
            .1;
        if rates.len() != m * 10 {
            return Err(SpanetError::Inference(format!(
                "output {name:?} has {} values for {m} items, {} expected",
                rates.len(),
                m * 10
            )));
        }
        let feats = match &card.outputs.features {
            Some(f) => {
                let v = outputs
                    .get(&f.name)
                    .ok_or_else(|| {
                        SpanetError::Inference(format!("model gave no output {:?}", f.name))
                    })?
                    .try_extract_tensor::<f32>()
                    .map_err(inf)?
                    .1;
                if v.len() != m * f.size {
                    return Err(SpanetError::Inference(format!(
                        "output {:?} has {} values for {m} items, {} expected",
                        f.name,
                        v.len(),
                        m * f.size
                    )));
                }
                Some(v.chunks(f.size).take(keep).map(<[f32]>::to_vec).collect())
            }
            None => None,
        };
        Ok((rates[..keep * 10].to_vec(), feats))
    }
}

/// The batch size `m` items are run with: the next power of two, at most `max_batch`
/// (`m` is at most `max_batch`). A handful of shapes, each seen at start ([`Spanet::new`]
/// warms them up), keeps ONNX Runtime's memory steady however the item count changes
/// while a plate is cleared; padding costs at most twice the compute of the items.
pub fn batch_bucket(m: usize, max_batch: usize) -> usize {
    m.max(1).next_power_of_two().min(max_batch.max(1))
}

/// The crop window and size of a model card's image input.
pub fn crop_spec(input: &card::ImageInput) -> CropSpec {
    CropSpec {
        input_size: input.size,
        margin: input.crop_margin,
    }
}

/// The frame's colour image as tight rgb8 bytes and its size, or why it is not.
pub fn color_rgb8(frame: &RgbdFrame) -> Result<(&[u8], u32, u32), SpanetError> {
    let c = &frame.color;
    let (w, h) = (c.width, c.height);
    let need = (w as usize) * (h as usize) * 3;
    if c.encoding != "rgb8"
        || w == 0
        || h == 0
        || c.step as usize != w as usize * 3
        || c.data.len() < need
    {
        return Err(SpanetError::Frame(format!(
            "colour image {}x{} {:?} step {} with {} bytes is not tight rgb8",
            w,
            h,
            c.encoding,
            c.step,
            c.data.len()
        )));
    }
    Ok((&c.data[..need], w, h))
}

/// The crop SPANet sees of the box `bbox` in `frame`: `input.size`² RGB pixels, row
/// major, made by the same code as [`Spanet::score`] (window, bilinear sampling, the
/// card's padding colour), before the card's normalisation. `feeding dataset export`
/// writes these as the training crops.
pub fn item_crop_rgb(
    input: &card::ImageInput,
    frame: &RgbdFrame,
    bbox: &feeding_msgs::sensor_msgs::RegionOfInterest,
) -> Result<Vec<u8>, SpanetError> {
    let (rgb, w, h) = color_rgb8(frame)?;
    let crop = Crop::new(bbox, w, h, crop_spec(input))
        .map_err(|e| SpanetError::Frame(format!("box {bbox:?}: {e}")))?;
    let mut px = vec![0u8; (input.size as usize).pow(2) * 3];
    crop.sample_rgb_into(rgb, w, h, input.pad_value, &mut px);
    Ok(px)
}

/// A 16UC1 depth image, checked once: (width, height, reader of one pixel in mm).
fn depth_image(frame: &RgbdFrame) -> Option<(usize, usize, impl Fn(usize, usize) -> u16 + '_)> {
    let d = &frame.depth;
    let (w, h) = (d.width as usize, d.height as usize);
    if d.encoding != "16UC1" || d.step as usize != w * 2 || d.data.len() < w * h * 2 {
        return None;
    }
    let big_endian = d.is_bigendian != 0;
    let read = move |x: usize, y: usize| {
        let i = (y * w + x) * 2;
        let b = [d.data[i], d.data[i + 1]];
        if big_endian {
            u16::from_be_bytes(b)
        } else {
            u16::from_le_bytes(b)
        }
    };
    Some((w, h, read))
}

/// The pixel ranges of the box clipped to a `w` x `h` image, shrunk by `inset` of its
/// size on each side (0: the whole box, 0.25: its middle half), or grown by that much when
/// `inset` is negative (-0.25: half as wide again).
fn box_range(
    b: &feeding_msgs::sensor_msgs::RegionOfInterest,
    w: usize,
    h: usize,
    inset: f64,
) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    let (bx, by, bw, bh) = (
        b.x_offset as usize,
        b.y_offset as usize,
        b.width as usize,
        b.height as usize,
    );
    let side = |start: usize, len: usize, limit: usize| {
        let d = (len as f64 * inset.abs()) as usize;
        let (lo, hi) = if inset >= 0.0 {
            (start + d, (start + len).saturating_sub(d))
        } else {
            (start.saturating_sub(d), start + len + d)
        };
        let lo = lo.min(limit);
        lo..hi.min(limit).max(lo)
    };
    (side(bx, bw, w), side(by, bh, h))
}

/// Median depth (m) of the valid readings in the middle half of the box; with `occluder`
/// (the table plane and a height, m), of the readings at most that high above the plane
/// (the forque over the box is not the item), or of all of them when none is that low (a
/// box on the forque or on what it holds: that is where the thing is).
pub fn median_depth(
    frame: &RgbdFrame,
    item: &FoodItem,
    occluder: Option<([f32; 3], f64)>,
) -> Option<f64> {
    let (w, h, read) = depth_image(frame)?;
    let (xs, ys) = box_range(&item.bbox, w, h, 0.25);
    let (mut low, mut high): (Vec<u16>, Vec<u16>) = (Vec::new(), Vec::new());
    for y in ys {
        for x in xs.clone() {
            let mm = read(x, y);
            if mm == 0 {
                continue;
            }
            let is_low = occluder.is_none_or(|(plane, max_h)| {
                plane_depth(plane, x as f64, y as f64) - f64::from(mm) / 1000.0 <= max_h
            });
            if is_low { &mut low } else { &mut high }.push(mm);
        }
    }
    let mut vals = if low.is_empty() { high } else { low };
    if vals.is_empty() {
        return None;
    }
    let mid = vals.len() / 2;
    let (_, m, _) = vals.select_nth_unstable(mid);
    Some(f64::from(*m) / 1000.0)
}

/// The points (optical frame) of the item's upper two thirds: the readings in the box,
/// grown by a quarter on each side, higher above the table plane than a third of the way
/// from the floor (the 10th percentile of height over that region: plate, bed or
/// neighbour around the item) to the item's top (the 90th percentile over the box's
/// middle half), and of those only the ones joined to the box centre (4-connected: the
/// region of an item lying on a slant also holds the ends of its neighbours, which would
/// turn the axis). Empty when the item stands
/// less than 4 mm above its floor (a leaf lying flat: no shape to read). Two thirds, not
/// the upper half: a floret's stem lies low and gives its axis; its crown alone is round.
fn upper_surface(
    frame: &RgbdFrame,
    item: &FoodItem,
    plane: [f32; 3],
    k: &Intrinsics,
    max_food_height_m: f64,
) -> Vec<Point3<f64>> {
    let Some((w, h, read)) = depth_image(frame) else {
        return Vec::new();
    };
    let (mx, my) = box_range(&item.bbox, w, h, 0.25);
    // The box grown by a quarter of its size on each side: a detector's box cut short
    // of the item's ends leaves a squat surface with no axis to read.
    let (xs, ys) = box_range(&item.bbox, w, h, -0.25);
    let (bw, bh) = (xs.len(), ys.len());
    // Per box pixel, row-major: height above the table along the ray (m; NaN where the
    // depth is missing or higher than food stands: the forque).
    let mut height = vec![f64::NAN; bw * bh];
    let mut all = Vec::with_capacity(bw * bh);
    let mut middle = Vec::with_capacity(mx.len() * my.len());
    for (r, y) in ys.clone().enumerate() {
        for (c, x) in xs.clone().enumerate() {
            let mm = read(x, y);
            if mm == 0 {
                continue;
            }
            let hgt = plane_depth(plane, x as f64, y as f64) - f64::from(mm) / 1000.0;
            // NaN (a non-finite plane) is no height either.
            if hgt.is_nan() || hgt > max_food_height_m {
                continue;
            }
            height[r * bw + c] = hgt;
            all.push(hgt);
            if mx.contains(&x) && my.contains(&y) {
                middle.push(hgt);
            }
        }
    }
    let quantile = |hs: &mut Vec<f64>, q: f64| {
        if hs.is_empty() {
            return None;
        }
        let i = ((hs.len() - 1) as f64 * q).round() as usize;
        let (_, v, _) = hs.select_nth_unstable_by(i, f64::total_cmp);
        Some(*v)
    };
    let (Some(floor), Some(top)) = (quantile(&mut all, 0.1), quantile(&mut middle, 0.9)) else {
        return Vec::new();
    };
    // A non-finite plane gives NaN heights: no reading passes the cut below.
    if top - floor < 0.004 {
        return Vec::new();
    }
    let cut = floor + (top - floor) * UPPER_FRACTION;
    // The seed: the reading above the cut nearest the box centre.
    let (cr, cc) = (
        (my.start + my.end) as f64 / 2.0 - ys.start as f64,
        (mx.start + mx.end) as f64 / 2.0 - xs.start as f64,
    );
    let seed = (0..bw * bh).filter(|&i| height[i] >= cut).min_by(|&a, &b| {
        let d =
            |i: usize| ((i / bw) as f64 + 0.5 - cr).powi(2) + ((i % bw) as f64 + 0.5 - cc).powi(2);
        d(a).total_cmp(&d(b))
    });
    let Some(seed) = seed else {
        return Vec::new();
    };
    // A reading joined is marked by setting its height to NaN (no longer above the cut).
    height[seed] = f64::NAN;
    let mut stack = vec![seed];
    let mut points = Vec::new();
    while let Some(i) = stack.pop() {
        let (r, c) = (i / bw, i % bw);
        let (x, y) = (xs.start + c, ys.start + r);
        let z = f64::from(read(x, y)) / 1000.0;
        points.push(k.deproject(x as f64, y as f64, z));
        let mut visit = |j: usize| {
            if height[j] >= cut {
                height[j] = f64::NAN;
                stack.push(j);
            }
        };
        if c > 0 {
            visit(i - 1);
        }
        if c + 1 < bw {
            visit(i + 1);
        }
        if r > 0 {
            visit(i - bw);
        }
        if r + 1 < bh {
            visit(i + bw);
        }
    }
    points
}

/// The table plane's depth (m) at pixel (u, v): `plane` is (a, b, c) of z = a u + b v + c.
fn plane_depth(plane: [f32; 3], u: f64, v: f64) -> f64 {
    f64::from(plane[0]) * u + f64::from(plane[1]) * v + f64::from(plane[2])
}

/// How [`item_pose`] reads depth: the shape axis's least elongation (0 or less: SPANet's
/// axis always) and the highest reading that is still food (m).
#[derive(Debug, Clone, Copy)]
struct DepthRules {
    min_elongation: f64,
    max_food_height_m: f64,
}

/// The least number of upper-surface readings [`item_pose`] reads a shape axis from.
const SHAPE_AXIS_MIN_POINTS: usize = 30;
/// Where [`upper_surface`] cuts, as a fraction of the way from the floor to the top.
const UPPER_FRACTION: f64 = 1.0 / 3.0;

/// The item's pose in the optical frame: centre of the box at its median depth (or the
/// table plane's depth when the box has no depth), x along the skewering axis projected on
/// the table plane (the image plane's normal when no plate was found). The axis is the
/// item's shape axis when a plate was found and its upper surface is at least
/// `min_elongation` long (then also returned as two image points, the ends of the upper
/// surface's long side), else SPANet's.
fn item_pose(
    frame: &RgbdFrame,
    item: &FoodItem,
    plate: &feeding_msgs::feeding::Plate,
    k: &Intrinsics,
    rules: DepthRules,
) -> Option<(Pose, Option<[Point; 2]>)> {
    let b = &item.bbox;
    let (u, v) = (
        f64::from(b.x_offset) + f64::from(b.width) / 2.0,
        f64::from(b.y_offset) + f64::from(b.height) / 2.0,
    );
    let plane_z = plate.found.then(|| plane_depth(plate.table_plane, u, v));
    let occluder = plate
        .found
        .then_some((plate.table_plane, rules.max_food_height_m));
    let z = median_depth(frame, item, occluder)
        .or(plane_z)
        .filter(|z| z.is_finite() && *z > 0.0)?;
    let centre = k.deproject(u, v, z);
    let normal = if plate.found {
        pose::table_normal(plate.table_plane, k, (u, v)).unwrap_or(Vector3::new(0.0, 0.0, -1.0))
    } else {
        Vector3::new(0.0, 0.0, -1.0)
    };
    let shape = (plate.found && rules.min_elongation > 0.0)
        .then(|| upper_surface(frame, item, plate.table_plane, k, rules.max_food_height_m))
        .filter(|points| points.len() >= SHAPE_AXIS_MIN_POINTS)
        .and_then(|points| {
            let (axis, elongation) = pose::shape_axis(&points, normal)?;
            (elongation >= rules.min_elongation).then(|| {
                // The ends of the surface along the axis, through the box centre.
                let along = points.iter().map(|p| (p.coords - centre.coords).dot(&axis));
                let (lo, hi) = along.fold((0.0f64, 0.0f64), |(lo, hi), t| (lo.min(t), hi.max(t)));
                let project = |p: Point3<f64>| Point {
                    x: p.x / p.z * k.fx + k.cx,
                    y: p.y / p.z * k.fy + k.cy,
                    z: 0.0,
                };
                (
                    axis,
                    [project(centre + axis * lo), project(centre + axis * hi)],
                )
            })
        });
    let q = match (&shape, item.skewer_axis_px.as_slice()) {
        (Some((axis, _)), _) => pose::orientation(*axis, normal),
        (None, [a, c]) => {
            let axis = k.deproject(c.x, c.y, z) - k.deproject(a.x, a.y, z);
            pose::orientation(axis, normal)
        }
        _ => None,
    }
    .or_else(|| pose::orientation(Vector3::new(1.0, 0.0, 0.0), normal));
    let q = q.map_or(Quaternion::default(), |q| Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    });
    let pose = Pose {
        position: Point {
            x: centre.x,
            y: centre.y,
            z: centre.z,
        },
        orientation: q,
    };
    Some((pose, shape.map(|(_, ends)| ends)))
}

fn check_against_card(session: &Session, card: &SpanetCard) -> Result<(), String> {
    let s = i64::from(card.input.size);
    let (ty, shape) = feeding_onnx::input_type(session, &card.input.name)?;
    let fits = |got: &[i64], want: &[i64]| {
        got.len() == want.len()
            && got
                .iter()
                .zip(want)
                .all(|(g, w)| *g < 0 || *w < 0 || g == w)
    };
    if ty != TensorElementType::Float32 || !fits(&shape, &[-1, 3, s, s]) {
        return Err(format!(
            "input {:?} is {ty:?} {shape:?}, the card says float32 [N, 3, {s}, {s}]",
            card.input.name
        ));
    }
    let (ty, shape) = feeding_onnx::input_type(session, &card.env_input.name)?;
    if ty != TensorElementType::Float32 || !fits(&shape, &[-1, 3]) {
        return Err(format!(
            "input {:?} is {ty:?} {shape:?}, the card says float32 [N, 3]",
            card.env_input.name
        ));
    }
    let (_, shape) = feeding_onnx::output_type(session, &card.outputs.rates.name)?;
    if !fits(&shape, &[-1, 10]) {
        return Err(format!(
            "output {:?} has shape {shape:?}, the card says [N, 10]",
            card.outputs.rates.name
        ));
    }
    if let Some(f) = &card.outputs.features {
        let (_, shape) = feeding_onnx::output_type(session, &f.name)?;
        if !fits(&shape, &[-1, f.size as i64]) {
            return Err(format!(
                "output {:?} has shape {shape:?}, the card says [N, {}]",
                f.name, f.size
            ));
        }
    }
    Ok(())
}
