//! The SPANet model card: the YAML file next to the model that says what it takes (input
//! names, crop size, margin, padding, normalisation, the environment one-hot order) and
//! what it gives (the 10-vector layout, the feature vector). Nothing about the model is a
//! constant in code, so a lab's own SPANet exported to this contract drops in.

use std::path::Path;

use serde::Deserialize;

/// The 10-vector layout every SPANet here gives: axis end points, then the six actions.
pub const OUTPUT_LAYOUT: [&str; 10] = [
    "p1x", "p1y", "p2x", "p2y", "VS0", "VS90", "TV0", "TV90", "TA0", "TA90",
];

/// Environment names in the card's one-hot, as `FoodItem`'s constants name them.
pub const ENVIRONMENTS: [&str; 3] = ["ISOLATED", "WALL", "STACK"];

pub use feeding_onnx::card::CardError;

/// The image input.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ImageInput {
    /// Tensor name ([N, 3, size, size], NCHW, float32).
    pub name: String,
    /// Crop side in pixels.
    pub size: u32,
    /// `RGB` or `BGR`.
    #[serde(default = "rgb")]
    pub color_order: String,
    /// x = (pixel * scale - mean[c]) / std[c], per channel in the model's order.
    pub scale: f32,
    /// Per channel.
    pub mean: [f32; 3],
    /// Per channel.
    pub std: [f32; 3],
    /// Context around the box on each side, as a fraction of its long side.
    pub crop_margin: f64,
    /// Colour outside the image (RGB, 0..255).
    #[serde(default)]
    pub pad_value: [u8; 3],
}

fn rgb() -> String {
    "RGB".into()
}

/// The environment input.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EnvInput {
    /// Tensor name ([N, 3], float32 one-hot).
    pub name: String,
    /// Environment names in one-hot order.
    pub order: Vec<String>,
}

/// One output tensor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct RatesOutput {
    /// Tensor name ([N, 10]).
    pub name: String,
    /// Must be [`OUTPUT_LAYOUT`].
    pub layout: Vec<String>,
}

/// The feature vector output (what feeds the last layer; the bandit's context).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct FeaturesOutput {
    /// Tensor name ([N, size]).
    pub name: String,
    /// Vector length.
    pub size: usize,
}

/// The outputs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Outputs {
    /// The 10-vector.
    pub rates: RatesOutput,
    /// The features, when the model gives them.
    #[serde(default)]
    pub features: Option<FeaturesOutput>,
}

/// A SPANet model card.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SpanetCard {
    /// Model name.
    pub name: String,
    /// Where the model comes from.
    #[serde(default)]
    pub provenance: String,
    /// The crop input.
    pub input: ImageInput,
    /// The environment input.
    pub env_input: EnvInput,
    /// The outputs.
    pub outputs: Outputs,
}

impl SpanetCard {
    /// Reads and checks a card.
    pub fn load(path: &Path) -> Result<Self, CardError> {
        let text = feeding_onnx::card::read(path)?;
        Self::parse(&text, path)
    }

    /// Parses and checks a card's text (`path` is for messages).
    pub fn parse(text: &str, path: &Path) -> Result<Self, CardError> {
        let card: Self = feeding_onnx::card::parse(text, path, "SPANet")?;
        let bad = |why: String| CardError::invalid(path, why);
        let i = &card.input;
        if i.size == 0 || i.size > 4096 {
            return Err(bad(format!("input size {} is not in 1..=4096", i.size)));
        }
        if i.color_order != "RGB" && i.color_order != "BGR" {
            return Err(bad(format!(
                "input color_order {:?} is not RGB or BGR",
                i.color_order
            )));
        }
        feeding_onnx::card::check_normalisation(i.scale, &i.mean, &i.std).map_err(bad)?;
        if !(i.crop_margin.is_finite() && (0.0..=2.0).contains(&i.crop_margin)) {
            return Err(bad(format!(
                "crop_margin {} is not in [0, 2]",
                i.crop_margin
            )));
        }
        let mut order = card.env_input.order.clone();
        order.sort();
        let mut want: Vec<String> = ENVIRONMENTS.iter().map(|s| s.to_string()).collect();
        want.sort();
        if order != want {
            return Err(bad(format!(
                "env_input order {:?} must name each of {ENVIRONMENTS:?} once",
                card.env_input.order
            )));
        }
        if card.outputs.rates.layout != OUTPUT_LAYOUT {
            return Err(bad(format!(
                "outputs.rates layout {:?} is not {OUTPUT_LAYOUT:?}",
                card.outputs.rates.layout
            )));
        }
        if card.outputs.features.as_ref().is_some_and(|f| f.size == 0) {
            return Err(bad("outputs.features size is 0".into()));
        }
        Ok(card)
    }

    /// Position of `environment` (`FoodItem` constant 1..=3) in the one-hot.
    pub fn env_index(&self, environment: u8) -> Option<usize> {
        let name = ENVIRONMENTS.get(usize::from(environment).checked_sub(1)?)?;
        self.env_input.order.iter().position(|o| o == name)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    const CARD: &str = include_str!("../../../models/test_spanet.card.yaml");

    #[test]
    fn the_test_card_parses() {
        let c = SpanetCard::parse(CARD, Path::new("card")).unwrap();
        assert_eq!(c.env_index(1), Some(0));
        assert_eq!(c.env_index(3), Some(2));
        assert_eq!(c.env_index(0), None);
        assert_eq!(c.env_index(4), None);
    }

    #[test]
    fn bad_cards_name_what_is_wrong() {
        let e = SpanetCard::parse("input: 3", Path::new("x.yaml")).unwrap_err();
        assert!(e.to_string().contains("x.yaml"), "{e}");
        let two = CARD.replace(
            "order: [ISOLATED, WALL, STACK]",
            "order: [ISOLATED, WALL, WALL]",
        );
        let e = SpanetCard::parse(&two, Path::new("x.yaml")).unwrap_err();
        assert!(e.to_string().contains("env_input order"), "{e}");
        let swapped = CARD.replace("VS0, VS90", "VS90, VS0");
        let e = SpanetCard::parse(&swapped, Path::new("x.yaml")).unwrap_err();
        assert!(e.to_string().contains("layout"), "{e}");
        let e = SpanetCard::load(Path::new("/nonexistent/card.yaml")).unwrap_err();
        assert!(e.to_string().contains("cannot read"), "{e}");
    }
}
