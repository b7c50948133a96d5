//! Trials from `feeding_msgs/msg/AcquisitionTrial` messages, as a bag stores them: CDR with
//! its 4-byte encapsulation header (little- or big-endian plain CDR), decoded into
//! [`feeding_msgs::feeding::AcquisitionTrial`] by `feeding_msgs::cdr`, then checked (food name,
//! environment and action constants) like a CSV line. A person's verdict (`decided_by`
//! PERSON, the stamp and item of the trial it judges) replaces that trial's outcome; it is
//! no trial of its own.

use feeding_msgs::feeding::AcquisitionTrial;

use crate::input::{Loaded, Problem, ProblemKind};
use crate::trials::{Action, Environment, Food, FoodName, Source, Trial};

/// The ROS 2 type name whose messages are read.
pub const TRIAL_TYPE: &str = "feeding_msgs/msg/AcquisitionTrial";

/// Decodes one serialized message (encapsulation header + CDR).
pub fn decode_trial(data: &[u8]) -> Result<AcquisitionTrial, ProblemKind> {
    AcquisitionTrial::decode_any_version(data).map_err(|e| ProblemKind::Decode(e.to_string()))
}

/// Turns a decoded message into a trial (or says why it cannot be one). `Ok(None)` for a
/// food of the dataset outside the 16 (left out, counted by [`TrialCollector`]).
pub fn trial_from_msg(
    msg: &AcquisitionTrial,
    source: Source,
) -> Result<Option<Trial>, ProblemKind> {
    let food = match Food::parse(&msg.food) {
        FoodName::Known(f) => f,
        FoodName::Extra(_) => return Ok(None),
        FoodName::Unknown => return Err(ProblemKind::UnknownFood(msg.food.clone())),
    };
    let environment = Environment::from_msg(msg.environment)
        .ok_or(ProblemKind::BadEnvironmentConstant(msg.environment))?;
    let action = Action::from_msg(msg.action).ok_or(ProblemKind::BadActionConstant(msg.action))?;
    Ok(Some(Trial {
        food,
        environment,
        action,
        success: msg.success,
        source,
    }))
}

/// Gathers trials message by message.
#[derive(Debug, Default)]
pub struct TrialCollector {
    loaded: Loaded,
    count: u64,
    /// Index in `loaded.trials` of each force-check trial, by stamp and item id.
    by_stamp: std::collections::HashMap<(i32, u32, String), usize>,
    overridden: u64,
}

impl TrialCollector {
    /// A new, empty collector.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one serialized AcquisitionTrial message.
    pub fn add_cdr(&mut self, data: &[u8]) {
        self.count += 1;
        let source = Source::Message(self.count);
        let decoded = decode_trial(data);
        if let Ok(m) = &decoded {
            if m.decided_by == AcquisitionTrial::DECIDED_BY_PERSON {
                let key = (m.stamp.sec, m.stamp.nanosec, m.item_id.clone());
                match self.by_stamp.get(&key) {
                    Some(&i) => {
                        if let Some(t) = self.loaded.trials.get_mut(i) {
                            t.success = m.success;
                            self.overridden += 1;
                        }
                    }
                    None => self.loaded.problems.push(Problem {
                        at: source,
                        kind: ProblemKind::UnmatchedVerdict {
                            item_id: m.item_id.clone(),
                        },
                    }),
                }
                return;
            }
        }
        let key = decoded
            .as_ref()
            .ok()
            .map(|m| (m.stamp.sec, m.stamp.nanosec, m.item_id.clone()));
        let result = decoded.and_then(|m| {
            let extra = match Food::parse(&m.food) {
                FoodName::Extra(name) => Some(name),
                _ => None,
            };
            trial_from_msg(&m, source).map(|t| (t, extra))
        });
        match result {
            Ok((Some(t), _)) => {
                if let Some(k) = key {
                    self.by_stamp.insert(k, self.loaded.trials.len());
                }
                self.loaded.trials.push(t)
            }
            Ok((None, extra)) => {
                *self
                    .loaded
                    .left_out
                    .entry(extra.unwrap_or("other"))
                    .or_default() += 1
            }
            Err(kind) => self.loaded.problems.push(Problem { at: source, kind }),
        }
    }

    /// Trials whose outcome a person's verdict replaced.
    pub fn overridden(&self) -> u64 {
        self.overridden
    }

    /// Messages added so far.
    pub fn messages(&self) -> u64 {
        self.count
    }

    /// What was read.
    pub fn finish(self) -> Loaded {
        self.loaded
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use feeding_msgs::builtin_interfaces::Time;

    fn cdr(msg: &AcquisitionTrial) -> Vec<u8> {
        feeding_msgs::cdr::encode(msg).unwrap()
    }

    fn msg(food: &str, environment: u8, action: u8, success: bool) -> AcquisitionTrial {
        AcquisitionTrial {
            stamp: Time { sec: 5, nanosec: 7 },
            food: food.into(),
            environment,
            action,
            success,
            peak_force_n: 9.5,
            item_id: "item-3".into(),
            decided_by: AcquisitionTrial::DECIDED_BY_FORCE_CHECK,
        }
    }

    #[test]
    fn a_persons_verdict_replaces_the_outcome_of_its_trial_and_is_no_trial_itself() {
        let mut c = TrialCollector::new();
        c.add_cdr(&cdr(&msg("carrot", 1, 0, true)));
        let verdict = AcquisitionTrial {
            success: false,
            decided_by: AcquisitionTrial::DECIDED_BY_PERSON,
            ..msg("carrot", 1, 0, true)
        };
        c.add_cdr(&cdr(&verdict));
        // A verdict on a trial that is not there (another stamp).
        c.add_cdr(&cdr(&AcquisitionTrial {
            stamp: Time { sec: 6, nanosec: 0 },
            ..verdict
        }));
        assert_eq!(c.overridden(), 1);
        let l = c.finish();
        assert_eq!(l.trials.len(), 1, "verdicts are not trials");
        assert!(!l.trials[0].success, "the person said missed");
        assert_eq!(l.problems.len(), 1);
        assert!(
            l.problems[0].to_string().contains("no earlier trial"),
            "{}",
            l.problems[0]
        );
    }

    #[test]
    fn round_trip_and_checks() {
        let mut c = TrialCollector::new();
        c.add_cdr(&cdr(&msg("bell pepper", 2, 3, true)));
        c.add_cdr(&cdr(&msg("durian", 1, 0, false)));
        c.add_cdr(&cdr(&msg("apple", 0, 0, false)));
        c.add_cdr(&cdr(&msg("apple", 1, 9, false)));
        c.add_cdr(&cdr(&msg("pineapple", 1, 0, false)));
        c.add_cdr(&[0x00, 0x01, 0x00]);
        c.add_cdr(&[0x00, 0x01, 0x00, 0x00, 0xff, 0xff, 0xff, 0x7f]);
        assert_eq!(c.messages(), 7);
        let l = c.finish();
        assert_eq!(l.trials.len(), 1);
        let t = l.trials[0];
        assert_eq!(t.food, Food::BellPepper);
        assert_eq!(t.environment, Environment::Wall);
        assert_eq!(t.action.name(), "TV90");
        assert!(t.success);
        assert_eq!(l.left_out.get("pineapple"), Some(&1));
        let p: Vec<String> = l.problems.iter().map(|p| p.to_string()).collect();
        assert_eq!(p.len(), 5, "{p:#?}");
        assert_eq!(p[0], "trial message 2: unknown food \"durian\"");
        assert!(p[1].contains("environment constant 0"), "{}", p[1]);
        assert!(p[2].contains("action constant 9"), "{}", p[2]);
        assert!(
            p[3].starts_with("trial message 6: cannot decode"),
            "{}",
            p[3]
        );
        assert!(
            p[4].starts_with("trial message 7: cannot decode"),
            "{}",
            p[4]
        );
    }
}
