//! The selector's state file (`-p state_file:=PATH`, one per user): what LinUCB has learnt and
//! where the exploration generator stands ([`feeding_acquisition::selector::LearntState`]),
//! as JSON, written after every trial (a temporary file beside it, then a rename: a crash
//! never leaves half a file) and read at start, so a restarted selector chooses exactly as
//! the one before it. A file that does not parse, is of another format or version, or does
//! not fit the configured policy (LinUCB's context length or regularisation) is refused
//! with an error naming the file and what is wrong; the node then starts fresh only with
//! `state_reset: true`.

use std::path::{Path, PathBuf};

use feeding_acquisition::selector::{ArmState, BanditState, LearntState};
use serde::{Deserialize, Serialize};

/// The `format` field of every state file.
pub const FORMAT: &str = "feeding-selector-state";
/// The layout version this code reads and writes.
pub const VERSION: u32 = 1;

/// Why a state file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    /// Reading or writing failed.
    #[error("state file {path}: {why}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        why: String,
    },
    /// The contents are not a state this selector can continue from.
    #[error("state file {path} is refused: {why} (set state_reset:=true to start fresh and overwrite it)")]
    Refused {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileArm {
    action: String,
    trials: usize,
    a_inv: Vec<f64>,
    b: Vec<f64>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBandit {
    dim: usize,
    lambda: f64,
    arms: Vec<FileArm>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    /// The policy that wrote it (for a person reading the file; the fit is checked on the
    /// numbers).
    policy: String,
    trials: usize,
    rng_state: u64,
    rng_inc: u64,
    linucb: Option<FileBandit>,
}

/// The JSON text of `state`, written by a selector running `policy` after `trials` trials.
pub fn to_json(state: &LearntState, policy: &str, trials: usize) -> String {
    let f = File {
        format: FORMAT.into(),
        version: VERSION,
        policy: policy.into(),
        trials,
        rng_state: state.rng.0,
        rng_inc: state.rng.1,
        linucb: state.bandit.as_ref().map(|b| FileBandit {
            dim: b.dim,
            lambda: b.lambda,
            arms: b
                .arms
                .iter()
                .zip(feeding_acquisition::Action::ALL)
                .map(|(a, name)| FileArm {
                    action: name.to_string(),
                    trials: a.trials,
                    a_inv: a.a_inv.clone(),
                    b: a.b.clone(),
                })
                .collect(),
        }),
    };
    // A struct of numbers and strings always serialises.
    serde_json::to_string_pretty(&f).unwrap_or_default() + "\n"
}

/// A state from JSON text, and the trial count it was written after. The numbers' fit to
/// the selector is checked by [`feeding_acquisition::Selector::restore`].
pub fn from_json(text: &str) -> Result<(LearntState, usize), String> {
    let f: File = serde_json::from_str(text).map_err(|e| format!("not a state file: {e}"))?;
    if f.format != FORMAT {
        return Err(format!("format {:?}, not {FORMAT:?}", f.format));
    }
    if f.version != VERSION {
        return Err(format!(
            "version {} (this selector reads version {VERSION})",
            f.version
        ));
    }
    let bandit = match f.linucb {
        None => None,
        Some(b) => {
            let mut arms = Vec::with_capacity(b.arms.len());
            for (k, a) in b.arms.into_iter().enumerate() {
                let want = feeding_acquisition::Action::ALL
                    .get(k)
                    .map(|x| x.to_string())
                    .unwrap_or_default();
                if a.action != want {
                    return Err(format!(
                        "arm {k} is {:?}, expected {want:?} (arms in the order VS0..TA90)",
                        a.action
                    ));
                }
                arms.push(ArmState {
                    a_inv: a.a_inv,
                    b: a.b,
                    trials: a.trials,
                });
            }
            Some(BanditState {
                dim: b.dim,
                lambda: b.lambda,
                arms,
            })
        }
    };
    Ok((
        LearntState {
            rng: (f.rng_state, f.rng_inc),
            bandit,
        },
        f.trials,
    ))
}

/// Reads `path`: Ok(None) when it does not exist (a new user), the state otherwise.
pub fn load(path: &Path) -> Result<Option<(LearntState, usize)>, StateFileError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(StateFileError::Io {
                path: path.to_owned(),
                why: e.to_string(),
            })
        }
    };
    from_json(&text)
        .map(Some)
        .map_err(|why| StateFileError::Refused {
            path: path.to_owned(),
            why,
        })
}

/// Writes `text` to `path` through a temporary file beside it and a rename.
pub fn save(path: &Path, text: &str) -> Result<(), StateFileError> {
    let io = |why: std::io::Error| StateFileError::Io {
        path: path.to_owned(),
        why: why.to_string(),
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(text.as_bytes()).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}
