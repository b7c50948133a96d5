//! Input liveness: says when an input stream that was flowing stops, and when it comes
//! back. A node whose driver died, whose network cable came out or whose DDS peer was
//! lost otherwise just goes quiet; with this, its log says which input stopped and when.
//! DDS-free: the node tells it when a sample came and asks it, now and then, what changed.

use std::time::{Duration, Instant};

/// A change in an input's state, to log.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// Nothing came on `input` for `silent` (it had been flowing).
    Stopped {
        /// The input's name.
        input: String,
        /// How long it has been quiet.
        silent: Duration,
    },
    /// `input` flows again after `silent` without samples.
    Resumed {
        /// The input's name.
        input: String,
        /// How long it was quiet.
        silent: Duration,
    },
}

impl std::fmt::Display for Change {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Change::Stopped { input, silent } => write!(
                f,
                "no {input} for {:.1} s: the input stopped (is its publisher running and discovered?)",
                silent.as_secs_f64()
            ),
            Change::Resumed { input, silent } => {
                write!(f, "{input} flows again after {:.1} s without", silent.as_secs_f64())
            }
        }
    }
}

#[derive(Debug, Clone)]
struct Input {
    name: String,
    last: Option<Instant>,
    stopped: bool,
}

/// The inputs of a node and when each last delivered a sample.
#[derive(Debug, Clone)]
pub struct InputWatch {
    timeout: Duration,
    inputs: Vec<Input>,
}

impl InputWatch {
    /// Watches `names`; an input quiet for `timeout` after it had delivered counts as
    /// stopped (an input that never delivered is not reported: the node may be started
    /// before its driver).
    pub fn new(names: &[&str], timeout: Duration) -> Self {
        Self {
            timeout,
            inputs: names
                .iter()
                .map(|n| Input {
                    name: (*n).to_owned(),
                    last: None,
                    stopped: false,
                })
                .collect(),
        }
    }

    /// A sample came on input `index` (its position in `names`) at `now`. Returns the
    /// change to log if the input had been reported stopped.
    pub fn seen(&mut self, index: usize, now: Instant) -> Option<Change> {
        let input = self.inputs.get_mut(index)?;
        let change = match (input.stopped, input.last) {
            (true, Some(last)) => Some(Change::Resumed {
                input: input.name.clone(),
                silent: now.saturating_duration_since(last),
            }),
            _ => None,
        };
        input.last = Some(now);
        input.stopped = false;
        change
    }

    /// Inputs that went quiet since the last call (each reported once until it resumes).
    pub fn check(&mut self, now: Instant) -> Vec<Change> {
        let mut out = Vec::new();
        for input in &mut self.inputs {
            if let (false, Some(last)) = (input.stopped, input.last) {
                let silent = now.saturating_duration_since(last);
                if silent >= self.timeout {
                    input.stopped = true;
                    out.push(Change::Stopped {
                        input: input.name.clone(),
                        silent,
                    });
                }
            }
        }
        out
    }

    /// Names of the inputs reported stopped now.
    pub fn stopped(&self) -> Vec<&str> {
        self.inputs
            .iter()
            .filter(|i| i.stopped)
            .map(|i| i.name.as_str())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Duration = Duration::from_secs(1);

    #[test]
    fn a_flowing_input_that_stops_is_reported_once_and_again_when_it_resumes() {
        let t0 = Instant::now();
        let mut w = InputWatch::new(&["colour image", "depth image"], 2 * S);
        assert!(w.check(t0 + 10 * S).is_empty(), "never seen: not reported");
        assert_eq!(w.seen(0, t0), None);
        assert_eq!(w.seen(1, t0), None);
        assert!(w.check(t0 + S).is_empty());
        w.seen(1, t0 + S);
        let c = w.check(t0 + 2 * S);
        assert_eq!(
            c,
            vec![Change::Stopped {
                input: "colour image".into(),
                silent: 2 * S
            }]
        );
        assert!(c[0].to_string().starts_with("no colour image for 2.0 s"));
        assert!(
            w.check(t0 + 2500 * Duration::from_millis(1)).is_empty(),
            "once"
        );
        assert_eq!(w.stopped(), vec!["colour image"]);
        let r = w.seen(0, t0 + 5 * S);
        assert_eq!(
            r,
            Some(Change::Resumed {
                input: "colour image".into(),
                silent: 5 * S
            })
        );
        assert!(w.stopped().is_empty());
        let c = w.check(t0 + 7 * S);
        assert_eq!(c.len(), 2, "both quiet for 2 s or more now: {c:?}");
    }

    #[test]
    fn an_unknown_input_index_is_ignored() {
        let mut w = InputWatch::new(&["a"], S);
        assert_eq!(w.seen(5, Instant::now()), None);
    }
}
