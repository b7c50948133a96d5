//! What reading trial records gives: the trials, the records that could not be used (each
//! with its line or message number, the rest are still analysed), and the dataset's extra
//! foods that were left out.

use std::collections::BTreeMap;
use std::fmt;

use crate::trials::{Source, Trial};

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Line(n) => write!(f, "line {n}"),
            Source::Message(n) => write!(f, "trial message {n}"),
        }
    }
}

/// Why one record was not used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProblemKind {
    /// Not `<name>, <loss>` or not `<action>_<env>+<food>-angle-<a>-trial-<n>`.
    #[error("cannot parse {text:?}: {reason} (expected `<action>_<env>+<food>-angle-<0|90>-trial-<n>, <loss>`)")]
    Format {
        /// The line, cut to 120 characters.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The line is not UTF-8 text.
    #[error("not UTF-8 text")]
    NotText,
    /// A food name that is neither one of the 16 foods nor a known extra.
    #[error("unknown food {0:?}")]
    UnknownFood(String),
    /// An environment other than isolated / wall / lettuce (stack).
    #[error("unknown environment {0:?} (expected isolated, wall or lettuce)")]
    UnknownEnvironment(String),
    /// An action other than the three.
    #[error(
        "unknown action {0:?} (expected vertical_skewer, tilted_vertical_skewer or tilted_angled)"
    )]
    UnknownAction(String),
    /// A roll angle other than 0 or 90.
    #[error("fork roll angle {0:?} is not 0 or 90")]
    BadAngle(String),
    /// A loss other than 0 or 1.
    #[error("loss {0:?} is not 0 (success) or 1 (failure)")]
    BadLoss(String),
    /// The same trial twice.
    #[error("duplicate of the trial on line {first}; counted once")]
    Duplicate {
        /// Where it was first seen.
        first: usize,
    },
    /// An AcquisitionTrial environment constant other than 1..3.
    #[error("environment constant {0} is not ISOLATED (1), WALL (2) or STACK (3)")]
    BadEnvironmentConstant(u8),
    /// An AcquisitionTrial action constant other than 0..5.
    #[error("action constant {0} is not one of VS0..TA90 (0..5)")]
    BadActionConstant(u8),
    /// A message whose CDR could not be decoded.
    #[error("cannot decode the CDR: {0}")]
    Decode(String),
    /// A person's verdict on a trial that is not among the messages before it.
    #[error("a person's verdict on item {item_id:?}: no earlier trial with its stamp")]
    UnmatchedVerdict {
        /// The item it judges.
        item_id: String,
    },
}

/// One record that was not used, and where it was.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{at}: {kind}")]
pub struct Problem {
    /// Line or message.
    pub at: Source,
    /// What was wrong.
    pub kind: ProblemKind,
}

/// Trials read from a file.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    /// The usable trials, in file order.
    pub trials: Vec<Trial>,
    /// The records that were skipped.
    pub problems: Vec<Problem>,
    /// Trials of foods in the dataset that are not among the 16 (name -> count), left out.
    pub left_out: BTreeMap<&'static str, usize>,
}

/// Why nothing could be analysed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// The file holds no records at all.
    #[error("the file is empty: no trial records")]
    Empty,
    /// Records, but none usable.
    #[error("no usable trial: {problems} record(s) could not be used{}", if *.left_out > 0 { format!(", {} left out as not one of the 16 foods", .left_out) } else { String::new() })]
    NoTrials {
        /// Records skipped as problems.
        problems: usize,
        /// Records left out as extra foods.
        left_out: usize,
    },
}

impl Loaded {
    /// `Err` when there is nothing to analyse.
    pub fn check_usable(&self) -> Result<(), LoadError> {
        if self.trials.is_empty() {
            let left_out = self.left_out.values().sum();
            if self.problems.is_empty() && left_out == 0 {
                return Err(LoadError::Empty);
            }
            return Err(LoadError::NoTrials {
                problems: self.problems.len(),
                left_out,
            });
        }
        Ok(())
    }

    /// Whether any problem is an unknown food (to list the known names once).
    pub fn has_unknown_food(&self) -> bool {
        self.problems
            .iter()
            .any(|p| matches!(p.kind, ProblemKind::UnknownFood(_)))
    }
}
