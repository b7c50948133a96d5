//! The paper's homogeneity tests over a set of trials: does the success rate differ across
//! environments (isolated / wall / stack, 3x2), fork pitch (VS / TV / TA, 3x2) or fork roll
//! (0 / 90 deg, 2x2)? Each for all 16 foods and for chosen food subsets, by Fisher's exact
//! test ([`crate::fisher`]), with the Bonferroni-corrected threshold alpha / number of tests.
//! Rendered as an aligned table or as CSV.
//!
//! The roll test uses only the foods tried with both rolls in the subset: the round and
//! leafy foods tried at roll 0 only would otherwise make roll stand for food.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use crate::fisher::{fisher_exact, FisherError};
use crate::trials::{Environment, Food, FoodName, Group, Pitch, Roll, Trial};

/// The family-wise significance level the threshold is derived from.
pub const DEFAULT_ALPHA: f64 = 0.05;

/// A set of foods to test on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Subset {
    /// Its name in the table (`all`, `long`, `foods`...).
    pub name: String,
    /// Its foods.
    pub foods: BTreeSet<Food>,
}

impl Subset {
    /// All 16 foods.
    pub fn all() -> Self {
        Self {
            name: "all".into(),
            foods: Food::ALL.into_iter().collect(),
        }
    }

    /// A visual group.
    pub fn group(g: Group) -> Self {
        Self {
            name: g.name().into(),
            foods: g.foods().iter().copied().collect(),
        }
    }

    /// Chosen foods, named `name`.
    pub fn foods(name: &str, foods: &[Food]) -> Self {
        Self {
            name: name.into(),
            foods: foods.iter().copied().collect(),
        }
    }
}

/// A bad `--foods` or `--group` list.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SelectionError {
    /// Not a food name.
    #[error("unknown food {0:?}; known foods: {known}", known = Food::known_names())]
    UnknownFood(String),
    /// A food of the dataset outside the study's 16.
    #[error("{0:?} is in the dataset but not one of the 16 foods of the study")]
    ExtraFood(String),
    /// Not a group name.
    #[error("unknown group {0:?}; groups: long, flat, non_flat, leafy")]
    UnknownGroup(String),
    /// Nothing in the list.
    #[error("the {0} list is empty")]
    Empty(&'static str),
}

/// Reads a comma-separated food list (`apple,bell pepper,tomato`); duplicates are dropped.
pub fn parse_foods(list: &str) -> Result<Vec<Food>, SelectionError> {
    let mut out: Vec<Food> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        match Food::parse(name) {
            FoodName::Known(f) if !out.contains(&f) => out.push(f),
            FoodName::Known(_) => {}
            FoodName::Extra(_) => return Err(SelectionError::ExtraFood(name.to_owned())),
            FoodName::Unknown => return Err(SelectionError::UnknownFood(name.to_owned())),
        }
    }
    if out.is_empty() {
        return Err(SelectionError::Empty("--foods"));
    }
    Ok(out)
}

/// Reads a comma-separated group list (`long,leafy`).
pub fn parse_groups(list: &str) -> Result<Vec<Group>, SelectionError> {
    let mut out: Vec<Group> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let g = Group::parse(name).ok_or_else(|| SelectionError::UnknownGroup(name.to_owned()))?;
        if !out.contains(&g) {
            out.push(g);
        }
    }
    if out.is_empty() {
        return Err(SelectionError::Empty("--group"));
    }
    Ok(out)
}

/// The subsets of a run: always all 16 foods; then the chosen groups, or all four when
/// neither groups nor foods are chosen; then the chosen foods (named by joining them
/// with `+`).
pub fn subsets(foods: Option<&[Food]>, groups: Option<&[Group]>) -> Vec<Subset> {
    let mut out = vec![Subset::all()];
    match (groups, foods) {
        (Some(gs), _) => out.extend(gs.iter().map(|g| Subset::group(*g))),
        (None, None) => out.extend(Group::ALL.iter().map(|g| Subset::group(*g))),
        (None, Some(_)) => {}
    }
    if let Some(fs) = foods {
        let name = fs.iter().map(|f| f.name()).collect::<Vec<_>>().join("+");
        out.push(Subset::foods(&name, fs));
    }
    out
}

/// What a test compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Factor {
    /// isolated / wall / stack.
    Environment,
    /// VS / TV / TA.
    Pitch,
    /// 0 / 90 deg.
    Roll,
}

impl Factor {
    /// The three, in table order.
    pub const ALL: [Factor; 3] = [Factor::Environment, Factor::Pitch, Factor::Roll];

    /// `environment`, `pitch`, `roll`.
    pub fn name(self) -> &'static str {
        match self {
            Factor::Environment => "environment",
            Factor::Pitch => "pitch",
            Factor::Roll => "roll",
        }
    }

    fn levels(self) -> Vec<&'static str> {
        match self {
            Factor::Environment => Environment::ALL.iter().map(|e| e.name()).collect(),
            Factor::Pitch => Pitch::ALL.iter().map(|p| p.name()).collect(),
            Factor::Roll => Roll::ALL.iter().map(|r| r.name()).collect(),
        }
    }

    fn level_of(self, t: &Trial) -> usize {
        match self {
            Factor::Environment => t.environment as usize,
            Factor::Pitch => t.action.pitch as usize,
            Factor::Roll => t.action.roll as usize,
        }
    }
}

/// Successes out of trials for one level.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LevelCount {
    /// The level (`isolated`, `VS`, `0`...).
    pub level: &'static str,
    /// Successful trials.
    pub successes: u64,
    /// All trials.
    pub trials: u64,
}

/// One test and its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TestResult {
    /// The subset's name.
    pub subset: String,
    /// How many foods of the subset have trials in the test.
    pub foods: usize,
    /// What is compared.
    pub factor: Factor,
    /// Counts per level (all levels, empty ones too).
    pub levels: Vec<LevelCount>,
    /// The exact two-sided p-value; `None` when fewer than two levels have trials (then
    /// the test is not counted in the correction).
    pub p_value: Option<f64>,
    /// Foods left out of this test, and why.
    pub note: Option<String>,
}

impl TestResult {
    /// Levels with trials x 2 (`3x2`), as tested.
    pub fn shape(&self) -> String {
        let rows = self.levels.iter().filter(|l| l.trials > 0).count();
        format!("{rows}x2")
    }
}

/// Every test of a run, with the correction.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Trials analysed (all subsets' union).
    pub trials: usize,
    /// The tests, in order: subsets as given, factors as [`Factor::ALL`].
    pub tests: Vec<TestResult>,
    /// Family-wise alpha.
    pub alpha: f64,
}

impl Report {
    /// Tests that were computed (those with a p-value).
    pub fn tested(&self) -> usize {
        self.tests.iter().filter(|t| t.p_value.is_some()).count()
    }

    /// alpha / number of tests (alpha itself when there are none).
    pub fn threshold(&self) -> f64 {
        self.alpha / self.tested().max(1) as f64
    }

    /// Whether a test is significant at the corrected threshold.
    pub fn significant(&self, t: &TestResult) -> bool {
        t.p_value.is_some_and(|p| p < self.threshold())
    }
}

/// Runs the three tests on each subset.
pub fn analyse(trials: &[Trial], subsets: &[Subset], alpha: f64) -> Result<Report, FisherError> {
    let mut tests = Vec::new();
    let mut used: BTreeSet<usize> = BTreeSet::new();
    for s in subsets {
        let of_subset: Vec<(usize, &Trial)> = trials
            .iter()
            .enumerate()
            .filter(|(_, t)| s.foods.contains(&t.food))
            .collect();
        used.extend(of_subset.iter().map(|(i, _)| *i));
        for factor in Factor::ALL {
            let mut note = None;
            let selected: Vec<&Trial> = if factor == Factor::Roll {
                let both = |f: Food| {
                    Roll::ALL.iter().all(|r| {
                        of_subset
                            .iter()
                            .any(|(_, t)| t.food == f && t.action.roll == *r)
                    })
                };
                let present: BTreeSet<Food> = of_subset.iter().map(|(_, t)| t.food).collect();
                let one_roll: Vec<&str> = present
                    .iter()
                    .filter(|f| !both(**f))
                    .map(|f| f.name())
                    .collect();
                if !one_roll.is_empty() {
                    note = Some(format!(
                        "tried with one roll only, left out: {}",
                        one_roll.join(" ")
                    ));
                }
                of_subset
                    .iter()
                    .filter(|(_, t)| both(t.food))
                    .map(|(_, t)| *t)
                    .collect()
            } else {
                of_subset.iter().map(|(_, t)| *t).collect()
            };
            tests.push(run_test(&s.name, factor, &selected, note)?);
        }
    }
    Ok(Report {
        trials: used.len(),
        tests,
        alpha,
    })
}

fn run_test(
    subset: &str,
    factor: Factor,
    trials: &[&Trial],
    note: Option<String>,
) -> Result<TestResult, FisherError> {
    let names = factor.levels();
    let mut levels: Vec<LevelCount> = names
        .iter()
        .map(|&level| LevelCount {
            level,
            successes: 0,
            trials: 0,
        })
        .collect();
    for t in trials {
        if let Some(l) = levels.get_mut(factor.level_of(t)) {
            l.trials += 1;
            l.successes += u64::from(t.success);
        }
    }
    let foods: BTreeSet<Food> = trials.iter().map(|t| t.food).collect();
    let rows: Vec<Vec<u64>> = levels
        .iter()
        .filter(|l| l.trials > 0)
        .map(|l| vec![l.successes, l.trials - l.successes])
        .collect();
    let p_value = if rows.len() >= 2 {
        Some(fisher_exact(&rows)?)
    } else {
        None
    };
    Ok(TestResult {
        subset: subset.to_owned(),
        foods: foods.len(),
        factor,
        levels,
        p_value,
        note,
    })
}

/// A p-value for people: four decimals down to 0.001, then four significant digits.
pub fn format_p(p: f64) -> String {
    if p >= 1e-3 {
        format!("{p:.4}")
    } else if p > 0.0 {
        format!("{p:.3e}")
    } else {
        // Below f64's range (< 1e-308); exact enumeration cannot say more.
        "<1e-300".into()
    }
}

fn percent(l: &LevelCount) -> String {
    if l.trials == 0 {
        "-".into()
    } else {
        format!("{:.0}%", 100.0 * l.successes as f64 / l.trials as f64)
    }
}

/// The aligned table, with a header that states the test and the threshold.
pub fn render_table(r: &Report) -> String {
    let mut out = String::new();
    let n = r.tested();
    let _ = writeln!(
        out,
        "Fisher exact tests of homogeneity of success (two-sided; r x 2 tables exact, Freeman-Halton)"
    );
    let _ = writeln!(
        out,
        "{} trials; {n} tests; Bonferroni threshold alpha/{n} = {}/{n} = {:.6}",
        r.trials,
        r.alpha,
        r.threshold()
    );
    let _ = writeln!(out);
    let header = [
        "subset",
        "foods",
        "factor",
        "table",
        "successes/trials by level",
        "p-value",
        "significant",
    ];
    let mut rows: Vec<[String; 7]> = Vec::new();
    for t in &r.tests {
        let levels = t
            .levels
            .iter()
            .map(|l| format!("{} {}/{} ({})", l.level, l.successes, l.trials, percent(l)))
            .collect::<Vec<_>>()
            .join("  ");
        let (p, sig) = match t.p_value {
            Some(p) => (
                format_p(p),
                if r.significant(t) { "yes" } else { "no" }.to_owned(),
            ),
            None => ("-".into(), "not tested".into()),
        };
        rows.push([
            t.subset.clone(),
            t.foods.to_string(),
            t.factor.name().into(),
            t.shape(),
            levels,
            p,
            sig,
        ]);
    }
    let mut width = header.map(str::len);
    for row in &rows {
        for (w, cell) in width.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &[&str]| {
        let mut s = String::new();
        for (i, (c, w)) in cells.iter().zip(width).enumerate() {
            if i > 0 {
                s.push_str("  ");
            }
            // Numbers right-aligned, text left-aligned.
            if i == 1 || i == 5 {
                let _ = write!(s, "{c:>w$}");
            } else {
                let _ = write!(s, "{c:<w$}");
            }
        }
        s.trim_end().to_owned()
    };
    let _ = writeln!(out, "{}", line(&header));
    let _ = writeln!(
        out,
        "{}",
        line(
            &width
                .map(|w| "-".repeat(w))
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>()
        )
    );
    for row in &rows {
        let _ = writeln!(
            out,
            "{}",
            line(&row.iter().map(String::as_str).collect::<Vec<_>>())
        );
    }
    let notes: Vec<String> = r
        .tests
        .iter()
        .filter_map(|t| {
            t.note
                .as_ref()
                .map(|n| format!("  {} / {}: {n}", t.subset, t.factor.name()))
        })
        .collect();
    if !notes.is_empty() {
        let _ = writeln!(out, "\nNotes:");
        for n in notes {
            let _ = writeln!(out, "{n}");
        }
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// CSV: one row per test, counts as `;`-separated lists in level order, the p-value at
/// full precision (empty when not tested).
pub fn render_csv(r: &Report) -> String {
    let mut out = String::from(
        "subset,foods,factor,levels,successes,trials,p_value,tests,threshold,significant,note\n",
    );
    for t in &r.tests {
        let join = |f: &dyn Fn(&LevelCount) -> String| {
            t.levels.iter().map(f).collect::<Vec<_>>().join(";")
        };
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{:e},{},{}",
            csv_field(&t.subset),
            t.foods,
            t.factor.name(),
            join(&|l| l.level.to_owned()),
            join(&|l| l.successes.to_string()),
            join(&|l| l.trials.to_string()),
            t.p_value.map(|p| format!("{p:e}")).unwrap_or_default(),
            r.tested(),
            r.threshold(),
            if t.p_value.is_none() {
                "".into()
            } else {
                r.significant(t).to_string()
            },
            csv_field(t.note.as_deref().unwrap_or("")),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::trials::{Action, Source};

    fn trial(
        food: Food,
        environment: Environment,
        pitch: Pitch,
        roll: Roll,
        success: bool,
    ) -> Trial {
        Trial {
            food,
            environment,
            action: Action::new(pitch, roll),
            success,
            source: Source::Line(0),
        }
    }

    fn sample() -> Vec<Trial> {
        let mut v = Vec::new();
        for (i, env) in Environment::ALL.into_iter().enumerate() {
            for (j, pitch) in Pitch::ALL.into_iter().enumerate() {
                for k in 0..10 {
                    let roll = if k % 2 == 0 { Roll::R0 } else { Roll::R90 };
                    v.push(trial(Food::Apple, env, pitch, roll, k < 8 - 2 * i - j));
                    // Banana: roll 0 only.
                    v.push(trial(Food::Banana, env, pitch, Roll::R0, k < 3));
                }
            }
        }
        v
    }

    #[test]
    fn counts_tests_and_threshold() {
        let trials = sample();
        let subsets = [
            Subset::all(),
            Subset::group(Group::Long),
            Subset::foods("foods", &[Food::Banana]),
        ];
        let r = analyse(&trials, &subsets, DEFAULT_ALPHA).unwrap();
        assert_eq!(r.trials, trials.len());
        assert_eq!(r.tests.len(), 9);
        // banana alone: roll test has no trial left (one roll only) -> not tested.
        let banana_roll = &r.tests[8];
        assert_eq!(banana_roll.p_value, None);
        assert!(banana_roll.note.as_deref().unwrap().contains("banana"));
        assert_eq!(r.tested(), 8);
        assert!((r.threshold() - 0.05 / 8.0).abs() < 1e-15);
        let env = &r.tests[0];
        assert_eq!(env.factor, Factor::Environment);
        assert_eq!(env.levels[0].trials, 60);
        // apple isolated: 8+7+6 successes; banana 3 per pitch.
        assert_eq!(env.levels[0].successes, 21 + 9);
        let all_roll = &r.tests[2];
        assert_eq!(all_roll.foods, 1);
        assert_eq!(all_roll.levels[0].trials + all_roll.levels[1].trials, 90);
        let p = env.p_value.unwrap();
        let direct = fisher_exact(&[vec![30, 30], vec![24, 36], vec![18, 42]]).unwrap();
        assert!((p - direct).abs() < 1e-15);
        let table = render_table(&r);
        assert!(
            table.contains("Bonferroni threshold alpha/8 = 0.05/8 = 0.006250"),
            "{table}"
        );
        assert!(table.contains("not tested"), "{table}");
        let csv = render_csv(&r);
        assert_eq!(csv.lines().count(), 10);
        assert!(csv
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("all,2,environment,isolated;wall;stack,30;24;18,60;60;60,"));
    }

    #[test]
    fn selections() {
        assert_eq!(
            parse_foods("apple, Bell Pepper,tomato,apple").unwrap(),
            vec![Food::Apple, Food::BellPepper, Food::CherryTomato]
        );
        let e = parse_foods("apple,durian").unwrap_err();
        assert_eq!(e, SelectionError::UnknownFood("durian".into()));
        assert!(
            e.to_string()
                .starts_with("unknown food \"durian\"; known foods: apple, banana"),
            "{e}"
        );
        assert_eq!(
            parse_foods("pineapple"),
            Err(SelectionError::ExtraFood("pineapple".into()))
        );
        assert_eq!(parse_foods(" , "), Err(SelectionError::Empty("--foods")));
        assert_eq!(
            parse_groups("leafy,non-flat").unwrap(),
            vec![Group::Leafy, Group::NonFlat]
        );
        assert_eq!(
            parse_groups("round"),
            Err(SelectionError::UnknownGroup("round".into()))
        );
        let names = |v: Vec<Subset>| v.into_iter().map(|s| s.name).collect::<Vec<_>>();
        assert_eq!(
            names(subsets(None, None)),
            ["all", "long", "flat", "non_flat", "leafy"]
        );
        assert_eq!(
            names(subsets(Some(&[Food::Kiwi, Food::Apple]), None)),
            ["all", "kiwi+apple"]
        );
        assert_eq!(
            names(subsets(Some(&[Food::Kiwi]), Some(&[Group::Flat]))),
            ["all", "flat", "kiwi"]
        );
    }

    #[test]
    fn p_values_read_well() {
        assert_eq!(format_p(1.0), "1.0000");
        assert_eq!(format_p(0.01234), "0.0123");
        assert_eq!(format_p(1.234567e-8), "1.235e-8");
        assert_eq!(format_p(0.0), "<1e-300");
    }
}
