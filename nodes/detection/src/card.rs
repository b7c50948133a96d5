//! The model card: the YAML file next to a detector model that says what the model takes
//! (input name, shape, layout, colour order, resize, normalisation) and what it gives
//! (output names, class names). Nothing about the model is a constant in code.

use std::path::Path;

use serde::Deserialize;

pub use feeding_onnx::card::CardError;

/// Memory layout of the input tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Layout {
    /// [1, C, H, W].
    #[serde(rename = "NCHW")]
    Nchw,
    /// [1, H, W, C].
    #[serde(rename = "NHWC")]
    Nhwc,
}

/// Channel order the model expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum ColorOrder {
    /// Red first.
    #[serde(rename = "RGB")]
    Rgb,
    /// Blue first.
    #[serde(rename = "BGR")]
    Bgr,
}

/// How the colour image is brought to the input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resize {
    /// Scaled to fit with the aspect ratio kept, centred, padded with `pad_value`.
    Letterbox,
    /// Scaled to the input size in each direction.
    Stretch,
}

/// The input section of the card.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct InputSpec {
    /// Input tensor name.
    pub name: String,
    /// Element type; only `float32` is supported.
    #[serde(default = "float32")]
    pub dtype: String,
    /// Layout of `shape`.
    pub layout: Layout,
    /// Four dimensions, batch 1.
    pub shape: Vec<i64>,
    /// Channel order.
    pub color_order: ColorOrder,
    /// Resize mode.
    pub resize: Resize,
    /// Padding value for letterboxing (0..255, in pixel units before scaling).
    #[serde(default)]
    pub pad_value: f32,
    /// x = (pixel * scale - mean) / std.
    pub scale: f32,
    /// Per channel, in the model's channel order.
    pub mean: [f32; 3],
    /// Per channel, in the model's channel order.
    pub std: [f32; 3],
}

fn float32() -> String {
    "float32".into()
}

/// One output of the card.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct OutputSpec {
    /// Tensor name.
    pub name: String,
}

/// The outputs section of the card.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct OutputsSpec {
    /// [N, 4] x1 y1 x2 y2 in input pixels.
    pub boxes: OutputSpec,
    /// [N] scores.
    pub scores: OutputSpec,
    /// [N] int64 class indices.
    pub class_ids: OutputSpec,
}

/// A model card.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ModelCard {
    /// Model name.
    pub name: String,
    /// Where the model comes from.
    #[serde(default)]
    pub provenance: String,
    /// The input.
    pub input: InputSpec,
    /// The outputs.
    pub outputs: OutputsSpec,
    /// Class names, indexed by class id.
    pub class_names: Vec<String>,
}

impl ModelCard {
    /// Reads and checks a card.
    pub fn load(path: &Path) -> Result<Self, CardError> {
        let text = feeding_onnx::card::read(path)?;
        Self::parse(&text, path)
    }

    /// Parses and checks a card's text (`path` is for messages).
    pub fn parse(text: &str, path: &Path) -> Result<Self, CardError> {
        let card: Self = feeding_onnx::card::parse(text, path, "detector")?;
        let bad = |why: String| CardError::invalid(path, why);
        let i = &card.input;
        if i.dtype != "float32" {
            return Err(bad(format!(
                "input dtype {:?} is not supported (float32)",
                i.dtype
            )));
        }
        if i.shape.len() != 4 || i.shape[0] != 1 || i.shape.iter().any(|&d| d <= 0) {
            return Err(bad(format!(
                "input shape {:?} is not [1, C, H, W] / [1, H, W, C] with positive sizes",
                i.shape
            )));
        }
        if card.channels() != 3 {
            return Err(bad(format!(
                "input shape {:?} ({:?}) has {} channels, 3 expected",
                i.shape,
                i.layout,
                card.channels()
            )));
        }
        feeding_onnx::card::check_normalisation(i.scale, &i.mean, &i.std).map_err(bad)?;
        if card.class_names.is_empty() {
            return Err(bad("class_names is empty".into()));
        }
        Ok(card)
    }

    /// Input width (px).
    pub fn width(&self) -> u32 {
        let d = match self.input.layout {
            Layout::Nchw => self.input.shape[3],
            Layout::Nhwc => self.input.shape[2],
        };
        u32::try_from(d).unwrap_or(0)
    }

    /// Input height (px).
    pub fn height(&self) -> u32 {
        let d = match self.input.layout {
            Layout::Nchw => self.input.shape[2],
            Layout::Nhwc => self.input.shape[1],
        };
        u32::try_from(d).unwrap_or(0)
    }

    /// Channels.
    pub fn channels(&self) -> i64 {
        match self.input.layout {
            Layout::Nchw => self.input.shape[1],
            Layout::Nhwc => self.input.shape[3],
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    pub(crate) const CARD: &str = include_str!("../../../models/test_detector.card.yaml");

    #[test]
    fn the_test_card_parses() {
        let c = ModelCard::parse(CARD, Path::new("card")).unwrap();
        assert_eq!((c.width(), c.height()), (320, 240));
        assert_eq!(c.input.layout, Layout::Nchw);
        assert_eq!(c.class_names.len(), 3);
    }

    #[test]
    fn bad_cards_are_errors() {
        let e = ModelCard::parse("input: 3", Path::new("x.yaml")).unwrap_err();
        assert!(e.to_string().contains("x.yaml"), "{e}");
        let two = CARD.replace("shape: [1, 3, 240, 320]", "shape: [1, 2, 240, 320]");
        let e = ModelCard::parse(&two, Path::new("x.yaml")).unwrap_err();
        assert!(e.to_string().contains("channels"), "{e}");
        let std0 = CARD.replace("std: [1.0, 1.0, 1.0]", "std: [1.0, 0.0, 1.0]");
        assert!(ModelCard::parse(&std0, Path::new("x")).is_err());
        let e = ModelCard::load(Path::new("/nonexistent/card.yaml")).unwrap_err();
        assert!(e.to_string().contains("cannot read"), "{e}");
    }
}
