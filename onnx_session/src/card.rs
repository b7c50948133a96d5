//! What every model card shares: the error type, reading the YAML file, and the check of
//! an input normalisation `x = (pixel * scale - mean[c]) / std[c]`. Each node's card
//! (`feeding-detection`'s, `feeding-spanet`'s) defines its own fields on top.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Why a card cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CardError {
    /// The file cannot be read.
    #[error("model card {path}: cannot read: {source}")]
    Read {
        /// The card.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not YAML of the card's form.
    #[error("model card {path}: not a {kind} model card: {source}")]
    Parse {
        /// The card.
        path: PathBuf,
        /// Which kind of card was expected.
        kind: &'static str,
        /// Why.
        source: serde_yaml::Error,
    },
    /// A field with a value that cannot work.
    #[error("model card {path}: {why}")]
    Invalid {
        /// The card.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

impl CardError {
    /// An [`CardError::Invalid`] for `path`.
    pub fn invalid(path: &Path, why: String) -> Self {
        Self::Invalid {
            path: path.to_owned(),
            why,
        }
    }
}

/// Reads the text of the card at `path`.
pub fn read(path: &Path) -> Result<String, CardError> {
    std::fs::read_to_string(path).map_err(|source| CardError::Read {
        path: path.to_owned(),
        source,
    })
}

/// Parses a card's text as `T` (`kind` names the card for messages, `path` is for messages).
pub fn parse<T: DeserializeOwned>(
    text: &str,
    path: &Path,
    kind: &'static str,
) -> Result<T, CardError> {
    serde_yaml::from_str(text).map_err(|source| CardError::Parse {
        path: path.to_owned(),
        kind,
        source,
    })
}

/// Checks a normalisation: scale and every std finite and positive, every mean finite.
pub fn check_normalisation(scale: f32, mean: &[f32; 3], std: &[f32; 3]) -> Result<(), String> {
    if !(scale.is_finite() && scale > 0.0)
        || std.iter().any(|s| !(s.is_finite() && *s > 0.0))
        || mean.iter().any(|m| !m.is_finite())
    {
        return Err(format!(
            "normalisation scale {scale} mean {mean:?} std {std:?}: scale and std must be finite and > 0"
        ));
    }
    Ok(())
}
