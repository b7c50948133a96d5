//! Reading the input of `feeding analyze`: the published trials CSV, or an MCAP bag with
//! `feeding_msgs/msg/AcquisitionTrial` messages read through [`crate::bag::reader`]. The
//! kind is told by the content (the MCAP magic), else by the `.mcap` extension; anything
//! else is read as CSV. The statistics live in `feeding-analysis`.

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use feeding_analysis::csv::parse_trials_csv;
use feeding_analysis::input::{LoadError, Loaded};
use feeding_analysis::msg::{TrialCollector, TRIAL_TYPE};

use crate::bag::reader::{BagReader, EndStatus, ReadError};

/// The MCAP magic at the start of every MCAP file.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// What kind of file the input is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// Text, one trial a line.
    Csv,
    /// An MCAP bag.
    Mcap,
}

impl InputKind {
    /// `CSV` or `MCAP`.
    pub fn name(self) -> &'static str {
        match self {
            InputKind::Csv => "CSV",
            InputKind::Mcap => "MCAP",
        }
    }
}

/// Why the input could not be analysed.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The bag could not be read.
    #[error(transparent)]
    Bag(#[from] ReadError),
    /// The bag has no trial messages.
    #[error("{}: no {TRIAL_TYPE} messages in the bag (topics: {topics})", path.display())]
    NoTrialMessages {
        /// The file.
        path: PathBuf,
        /// What it holds instead.
        topics: String,
    },
    /// Nothing usable.
    #[error("{}: {source}", path.display())]
    Nothing {
        /// The file.
        path: PathBuf,
        /// Why.
        source: LoadError,
    },
}

/// The trials of a file, and remarks about the file as a whole.
#[derive(Debug)]
pub struct Input {
    /// CSV or MCAP.
    pub kind: InputKind,
    /// Trials, problems, left-out foods.
    pub loaded: Loaded,
    /// Remarks for the user (a truncated bag, other topics, a bag damaged part way).
    pub remarks: Vec<String>,
}

impl Input {
    /// `Err` when there is nothing to analyse (an empty file, or no usable record).
    pub fn check_usable(&self, path: &Path) -> Result<(), InputError> {
        self.loaded
            .check_usable()
            .map_err(|source| InputError::Nothing {
                path: path.to_owned(),
                source,
            })
    }
}

/// Tells the kind: the MCAP magic, else the extension.
pub fn detect(path: &Path) -> Result<InputKind, InputError> {
    let io = |source| InputError::Io {
        path: path.to_owned(),
        source,
    };
    let mut head = Vec::with_capacity(8);
    std::fs::File::open(path)
        .map_err(io)?
        .take(8)
        .read_to_end(&mut head)
        .map_err(io)?;
    let mcap_ext = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    Ok(if head == MCAP_MAGIC || mcap_ext {
        InputKind::Mcap
    } else {
        InputKind::Csv
    })
}

/// Reads a file of either kind. Unusable records are in `loaded.problems` (see
/// [`Input::check_usable`] for whether anything is left).
pub fn load(path: &Path) -> Result<Input, InputError> {
    if path.is_dir() {
        return Err(InputError::Io {
            path: path.to_owned(),
            source: std::io::Error::other("is a directory, not a file"),
        });
    }
    let kind = detect(path)?;
    let (loaded, remarks) = match kind {
        InputKind::Csv => {
            let bytes = std::fs::read(path).map_err(|source| InputError::Io {
                path: path.to_owned(),
                source,
            })?;
            (parse_trials_csv(&bytes), Vec::new())
        }
        InputKind::Mcap => load_bag(path)?,
    };
    Ok(Input {
        kind,
        loaded,
        remarks,
    })
}

fn load_bag(path: &Path) -> Result<(Loaded, Vec<String>), InputError> {
    let mut reader = BagReader::open(path)?;
    let mut collector = TrialCollector::new();
    let mut others: BTreeMap<String, u64> = BTreeMap::new();
    let mut remarks = Vec::new();
    while let Some(m) = reader.next_message() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                // Keep what came before the damage when there is something to keep.
                if collector.messages() == 0 {
                    return Err(e.into());
                }
                remarks.push(format!("{e}; analysing the messages before it"));
                break;
            }
        };
        if m.channel.type_name == TRIAL_TYPE && m.channel.message_encoding == "cdr" {
            collector.add_cdr(&m.data);
        } else {
            *others
                .entry(format!("{} ({})", m.channel.topic, m.channel.type_name))
                .or_default() += 1;
        }
    }
    if let Some(EndStatus::Truncated {
        unreadable_bytes,
        file_len,
    }) = reader.end_status()
    {
        remarks.push(format!(
            "the bag ends early (not closed by its recorder): the last {unreadable_bytes} of {file_len} bytes are unreadable"
        ));
    }
    if collector.messages() == 0 {
        let topics = if others.is_empty() {
            "none".to_owned()
        } else {
            others.keys().cloned().collect::<Vec<_>>().join(", ")
        };
        return Err(InputError::NoTrialMessages {
            path: path.to_owned(),
            topics,
        });
    }
    if !others.is_empty() {
        let n: u64 = others.values().sum();
        remarks.push(format!(
            "{n} message(s) of other types ignored: {}",
            others.keys().cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    Ok((collector.finish(), remarks))
}
