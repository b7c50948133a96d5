//! The published trials file (`consolidated_successes.csv`): one trial a line,
//! `<action>_<env>+<food>-angle-<0|90>-trial-<n>, <loss>`, loss 1 = failure; action
//! `vertical_skewer`, `tilted_vertical_skewer` or `tilted_angled`; env `isolated`, `wall` or
//! `lettuce` (= stack); food names as recorded (`pepper`, `tomato`, `red_grape`, ...).
//!
//! Blank lines and lines starting with `#` are skipped. A line that cannot be used is
//! reported with its number and the rest are read; an unknown food is named. Trials of
//! `pineapple`, in the dataset but not one of the study's 16 foods, are counted and left
//! out.

use std::collections::HashMap;

use crate::input::{Loaded, Problem, ProblemKind};
use crate::trials::{Action, Environment, Food, FoodName, Pitch, Roll, Source, Trial};

/// Reads a whole file's bytes (need not be UTF-8: such lines are reported).
pub fn parse_trials_csv(bytes: &[u8]) -> Loaded {
    let mut out = Loaded::default();
    let mut seen: HashMap<String, usize> = HashMap::new();
    // A trailing "\n" ends the last line; it does not start an empty one.
    let body = bytes.strip_suffix(b"\n").unwrap_or(bytes);
    if body.is_empty() {
        return out;
    }
    for (i, raw) in body.split(|&b| b == b'\n').enumerate() {
        let line_no = i + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let problem = |kind| Problem {
            at: Source::Line(line_no),
            kind,
        };
        let Ok(line) = std::str::from_utf8(raw) else {
            out.problems.push(problem(ProblemKind::NotText));
            continue;
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        match parse_line(line) {
            Ok(Parsed::Trial(t, key)) => {
                if let Some(&first) = seen.get(&key) {
                    out.problems.push(problem(ProblemKind::Duplicate { first }));
                    continue;
                }
                seen.insert(key, line_no);
                out.trials.push(Trial {
                    source: Source::Line(line_no),
                    ..t
                });
            }
            Ok(Parsed::Extra(name)) => *out.left_out.entry(name).or_default() += 1,
            Err(kind) => out.problems.push(problem(kind)),
        }
    }
    out
}

enum Parsed {
    /// The trial and its name (to find duplicates).
    Trial(Trial, String),
    /// A trial of a food outside the 16.
    Extra(&'static str),
}

fn format_error(line: &str, reason: &str) -> ProblemKind {
    let text: String = line.chars().take(120).collect();
    ProblemKind::Format {
        text,
        reason: reason.to_owned(),
    }
}

const ACTIONS: [(&str, Pitch); 3] = [
    // Longest first: `tilted_vertical_skewer_` must not be read as something shorter.
    ("tilted_vertical_skewer_", Pitch::Tv),
    ("vertical_skewer_", Pitch::Vs),
    ("tilted_angled_", Pitch::Ta),
];

fn parse_line(line: &str) -> Result<Parsed, ProblemKind> {
    let Some((name, loss)) = line.rsplit_once(',') else {
        return Err(format_error(line, "no comma before the loss"));
    };
    let name = name.trim();
    let loss = loss.trim();
    let success = match loss {
        "0" => true,
        "1" => false,
        "" => return Err(format_error(line, "no loss after the comma")),
        other => return Err(ProblemKind::BadLoss(other.to_owned())),
    };
    let Some((pitch, rest)) = ACTIONS
        .iter()
        .find_map(|(p, pitch)| name.strip_prefix(p).map(|rest| (*pitch, rest)))
    else {
        let action = name.split('+').next().unwrap_or(name);
        let action = action
            .rsplit_once('_')
            .map_or(action, |(a, _)| a)
            .to_owned();
        return Err(ProblemKind::UnknownAction(action));
    };
    let Some((env, rest)) = rest.split_once('+') else {
        return Err(format_error(
            line,
            "no `+` between the environment and the food",
        ));
    };
    let environment = match env {
        "isolated" => Environment::Isolated,
        "wall" => Environment::Wall,
        "lettuce" | "stack" => Environment::Stack,
        other => return Err(ProblemKind::UnknownEnvironment(other.to_owned())),
    };
    let Some((food, rest)) = rest.rsplit_once("-angle-") else {
        return Err(format_error(line, "no `-angle-` after the food"));
    };
    let Some((angle, trial)) = rest.split_once("-trial-") else {
        return Err(format_error(line, "no `-trial-` after the angle"));
    };
    if trial.is_empty() || !trial.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format_error(line, "the trial number is not a whole number"));
    }
    let roll = match angle {
        "0" => Roll::R0,
        "90" => Roll::R90,
        other => return Err(ProblemKind::BadAngle(other.to_owned())),
    };
    let food = match Food::parse(food) {
        FoodName::Known(f) => f,
        FoodName::Extra(name) => return Ok(Parsed::Extra(name)),
        FoodName::Unknown => return Err(ProblemKind::UnknownFood(food.to_owned())),
    };
    Ok(Parsed::Trial(
        Trial {
            food,
            environment,
            action: Action::new(pitch, roll),
            success,
            source: Source::Line(0),
        },
        name.to_owned(),
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn reads_every_action_and_environment() {
        let text = "\
tilted_angled_isolated+apple-angle-0-trial-0, 1
tilted_vertical_skewer_wall+pepper-angle-90-trial-3, 0
vertical_skewer_lettuce+cherry_tomato-angle-0-trial-12,0
# a comment

vertical_skewer_isolated+red_grape-angle-90-trial-1 , 1\r
";
        let l = parse_trials_csv(text.as_bytes());
        assert!(l.problems.is_empty(), "{:?}", l.problems);
        assert_eq!(l.trials.len(), 4);
        let t = &l.trials[1];
        assert_eq!(t.food, Food::BellPepper);
        assert_eq!(t.environment, Environment::Wall);
        assert_eq!(t.action, Action::new(Pitch::Tv, Roll::R90));
        assert!(t.success);
        assert_eq!(t.source, Source::Line(2));
        assert_eq!(l.trials[0].action, Action::new(Pitch::Ta, Roll::R0));
        assert!(!l.trials[0].success);
        assert_eq!(l.trials[2].environment, Environment::Stack);
        assert_eq!(l.trials[2].food, Food::CherryTomato);
        assert_eq!(l.trials[3].food, Food::Grape);
        assert_eq!(l.trials[3].source, Source::Line(6));
    }

    #[test]
    fn bad_lines_are_reported_with_their_numbers_and_the_rest_is_read() {
        let text = "\
vertical_skewer_isolated+apple-angle-0-trial-0, 1
this is not a trial
vertical_skewer_isolated+durian-angle-0-trial-0, 1
vertical_skewer_garden+apple-angle-0-trial-1, 1
sideways_isolated+apple-angle-0-trial-1, 1
vertical_skewer_isolated+apple-angle-45-trial-1, 1
vertical_skewer_isolated+apple-angle-0-trial-2, 2
vertical_skewer_isolated+apple-angle-0-trial-x, 1
vertical_skewer_isolated+apple-angle-0-trial-0, 0
vertical_skewer_isolated+pineapple-angle-0-trial-0, 0
vertical_skewer_isolated+apple-angle-0-trial-3,
vertical_skewer_isolated+apple-angle-90-trial-0, 0
";
        let l = parse_trials_csv(text.as_bytes());
        let lines: Vec<String> = l.problems.iter().map(|p| p.to_string()).collect();
        assert_eq!(l.trials.len(), 2, "{lines:#?}");
        assert_eq!(l.left_out.get("pineapple"), Some(&1));
        let at = |n: usize| {
            l.problems
                .iter()
                .find(|p| p.at == Source::Line(n))
                .map(|p| p.kind.clone())
                .unwrap_or_else(|| panic!("no problem on line {n}: {lines:#?}"))
        };
        assert!(matches!(at(2), ProblemKind::Format { .. }));
        assert_eq!(at(3), ProblemKind::UnknownFood("durian".into()));
        assert_eq!(at(4), ProblemKind::UnknownEnvironment("garden".into()));
        assert_eq!(at(5), ProblemKind::UnknownAction("sideways".into()));
        assert_eq!(at(6), ProblemKind::BadAngle("45".into()));
        assert_eq!(at(7), ProblemKind::BadLoss("2".into()));
        assert!(matches!(at(8), ProblemKind::Format { .. }));
        assert_eq!(at(9), ProblemKind::Duplicate { first: 1 });
        assert!(matches!(at(11), ProblemKind::Format { .. }));
        assert_eq!(l.problems.len(), 9);
        assert!(
            lines[1].starts_with("line 3: unknown food \"durian\""),
            "{}",
            lines[1]
        );
        assert!(l.has_unknown_food());
        assert!(l.check_usable().is_ok());
    }

    #[test]
    fn empty_and_useless_files_are_errors() {
        use crate::input::LoadError;
        assert_eq!(parse_trials_csv(b"").check_usable(), Err(LoadError::Empty));
        assert_eq!(
            parse_trials_csv(b"\n").check_usable(),
            Err(LoadError::Empty)
        );
        assert_eq!(
            parse_trials_csv(b"\n\n# only a comment\n").check_usable(),
            Err(LoadError::Empty)
        );
        assert_eq!(
            parse_trials_csv(b"garbage\n\xff\xfe\n").check_usable(),
            Err(LoadError::NoTrials {
                problems: 2,
                left_out: 0
            })
        );
        let l = parse_trials_csv(b"ok\n\xff\xfe\n");
        assert_eq!(l.problems[1].to_string(), "line 2: not UTF-8 text");
    }
}
