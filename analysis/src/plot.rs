//! Success-rate plots as PNG, drawn with `plotters`' bitmap backend:
//! - `success_by_food.png`: one bar per food (sorted by rate) with Wilson 95% intervals;
//! - `success_by_environment.png`, `success_by_action.png`: pooled over the foods;
//! - `success_food_environment.png`, `success_food_action.png`: heat maps, one cell per
//!   food and environment (or action), with the rate and the number of trials.
//!
//! Text needs a font: `plotters` is built with `ab_glyph` (pure Rust, no fontconfig), and
//! the font file is read at run time: `$FEEDING_PLOT_FONT`, else DejaVu Sans where the
//! distributions put it (Debian's `fonts-dejavu-core`, which `scripts/setup.sh` installs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::trials::{Action, Environment, Food, Trial};

/// Environment variable naming a TrueType/OpenType font for the plots.
pub const FONT_ENV: &str = "FEEDING_PLOT_FONT";

/// Where DejaVu Sans is found on Debian/Ubuntu, Fedora, Arch and others.
pub const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
];

const FAMILY: &str = "sans-serif";

/// Why the plots could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No font file could be read.
    #[error("no font for the plot text: set {FONT_ENV} to a .ttf file or install DejaVu Sans (Debian: apt-get install fonts-dejavu-core); looked in {looked}")]
    NoFont {
        /// Where it looked.
        looked: String,
    },
    /// The font file is not a font.
    #[error("{}: not a TrueType/OpenType font", path.display())]
    BadFont {
        /// The file.
        path: PathBuf,
    },
    /// The output directory could not be made.
    #[error("{}: {source}", path.display())]
    Io {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Drawing or encoding failed.
    #[error("{}: drawing failed: {reason}", path.display())]
    Draw {
        /// The PNG.
        path: PathBuf,
        /// What plotters said.
        reason: String,
    },
    /// No trials to plot.
    #[error("no trials to plot")]
    NoTrials,
}

static FONT: OnceLock<Result<PathBuf, String>> = OnceLock::new();

/// Registers the plot font once per process: `explicit`, else `$FEEDING_PLOT_FONT`, else
/// the first of [`FONT_PATHS`] that exists. Returns the file used.
pub fn init_font(explicit: Option<&Path>) -> Result<PathBuf, PlotError> {
    let result = FONT.get_or_init(|| {
        let mut candidates: Vec<PathBuf> = Vec::new();
        if let Some(p) = explicit {
            candidates.push(p.to_owned());
        } else if let Some(p) = std::env::var_os(FONT_ENV).filter(|p| !p.is_empty()) {
            candidates.push(PathBuf::from(p));
        } else {
            candidates.extend(FONT_PATHS.iter().map(PathBuf::from));
        }
        for path in &candidates {
            let Ok(bytes) = std::fs::read(path) else {
                continue;
            };
            // plotters keeps the font for the whole process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            return match plotters::style::register_font(FAMILY, FontStyle::Normal, bytes) {
                Ok(()) => Ok(path.clone()),
                Err(_) => Err(format!("bad:{}", path.display())),
            };
        }
        Err(candidates
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "))
    });
    match result {
        Ok(p) => Ok(p.clone()),
        Err(e) => match e.strip_prefix("bad:") {
            Some(path) => Err(PlotError::BadFont { path: path.into() }),
            None => Err(PlotError::NoFont { looked: e.clone() }),
        },
    }
}

/// Successes out of trials.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rate {
    /// Successful trials.
    pub successes: u64,
    /// All trials.
    pub trials: u64,
}

impl Rate {
    fn add(&mut self, success: bool) {
        self.trials += 1;
        self.successes += u64::from(success);
    }

    /// successes / trials (0 without trials).
    pub fn value(self) -> f64 {
        if self.trials == 0 {
            0.0
        } else {
            self.successes as f64 / self.trials as f64
        }
    }

    /// Wilson score 95% interval.
    pub fn wilson95(self) -> (f64, f64) {
        if self.trials == 0 {
            return (0.0, 1.0);
        }
        let z = 1.959_963_984_540_054_f64;
        let n = self.trials as f64;
        let p = self.value();
        let denom = 1.0 + z * z / n;
        let centre = (p + z * z / (2.0 * n)) / denom;
        let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
        ((centre - half).max(0.0), (centre + half).min(1.0))
    }
}

/// Rates by any key.
pub fn rates_by<K: Ord>(trials: &[Trial], key: impl Fn(&Trial) -> K) -> BTreeMap<K, Rate> {
    let mut m: BTreeMap<K, Rate> = BTreeMap::new();
    for t in trials {
        m.entry(key(t)).or_default().add(t.success);
    }
    m
}

/// Writes every plot into `dir` (made if missing) and returns the files, in order.
pub fn write_plots(trials: &[Trial], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if trials.is_empty() {
        return Err(PlotError::NoTrials);
    }
    init_font(None)?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let by_food = rates_by(trials, |t| t.food);
    let mut foods: Vec<(Food, Rate)> = by_food.into_iter().collect();
    foods.sort_by(|a, b| b.1.value().total_cmp(&a.1.value()).then(a.0.cmp(&b.0)));
    let food_names: Vec<String> = foods.iter().map(|(f, _)| f.name().to_owned()).collect();
    let n = trials.len();
    let k = foods.len();
    let mut written = Vec::new();

    let path = dir.join("success_by_food.png");
    bars(
        &path,
        &format!("Success rate by food ({n} trials, 95% Wilson intervals)"),
        &food_names,
        &foods.iter().map(|(_, r)| *r).collect::<Vec<_>>(),
        true,
    )?;
    written.push(path);

    let by_env = rates_by(trials, |t| t.environment);
    let envs: Vec<Environment> = Environment::ALL
        .into_iter()
        .filter(|e| by_env.contains_key(e))
        .collect();
    let path = dir.join("success_by_environment.png");
    bars(
        &path,
        &format!("Success rate by environment ({n} trials, {k} foods)"),
        &envs.iter().map(|e| e.name().to_owned()).collect::<Vec<_>>(),
        &envs
            .iter()
            .map(|e| by_env.get(e).copied().unwrap_or_default())
            .collect::<Vec<_>>(),
        false,
    )?;
    written.push(path);

    let by_action = rates_by(trials, |t| t.action);
    let actions: Vec<Action> = Action::ALL
        .into_iter()
        .filter(|a| by_action.contains_key(a))
        .collect();
    let path = dir.join("success_by_action.png");
    bars(
        &path,
        &format!("Success rate by action ({n} trials, {k} foods)"),
        &actions.iter().map(|a| a.name()).collect::<Vec<_>>(),
        &actions
            .iter()
            .map(|a| by_action.get(a).copied().unwrap_or_default())
            .collect::<Vec<_>>(),
        false,
    )?;
    written.push(path);

    let food_env = rates_by(trials, |t| (t.food, t.environment));
    let path = dir.join("success_food_environment.png");
    heatmap(
        &path,
        "Success rate by food and environment (n = trials)",
        &food_names,
        &Environment::ALL
            .iter()
            .map(|e| e.name().to_owned())
            .collect::<Vec<_>>(),
        &foods
            .iter()
            .map(|(f, _)| {
                Environment::ALL
                    .iter()
                    .map(|e| food_env.get(&(*f, *e)).copied().unwrap_or_default())
                    .collect()
            })
            .collect::<Vec<Vec<Rate>>>(),
    )?;
    written.push(path);

    let food_action = rates_by(trials, |t| (t.food, t.action));
    let path = dir.join("success_food_action.png");
    heatmap(
        &path,
        "Success rate by food and action (n = trials; empty: not tried)",
        &food_names,
        &Action::ALL.iter().map(|a| a.name()).collect::<Vec<_>>(),
        &foods
            .iter()
            .map(|(f, _)| {
                Action::ALL
                    .iter()
                    .map(|a| food_action.get(&(*f, *a)).copied().unwrap_or_default())
                    .collect()
            })
            .collect::<Vec<Vec<Rate>>>(),
    )?;
    written.push(path);
    Ok(written)
}

fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

/// Text of `size` px anchored at `pos`.
fn text(size: u32, pos: Pos) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size).into_font()).pos(pos)
}

const BAR: RGBColor = RGBColor(0x3b, 0x6e, 0xa8);

/// A bar chart: horizontal bars (categories down the side) or vertical ones.
fn bars(
    path: &Path,
    title: &str,
    labels: &[String],
    rates: &[Rate],
    horizontal: bool,
) -> Result<(), PlotError> {
    let err = draw_err(path);
    let k = labels.len().max(1);
    let (w, h) = if horizontal {
        (1000, (140 + 34 * k) as u32)
    } else {
        ((260 + 120 * k).max(640) as u32, 560)
    };
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let cat = -0.5..(k as f64 - 0.5);
    if horizontal {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FAMILY, 22))
            .margin(16)
            .margin_right(90)
            .x_label_area_size(40)
            .y_label_area_size(140)
            .build_cartesian_2d(0.0..1.0f64, cat.clone())
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(0)
            .x_labels(11)
            .x_label_formatter(&|x| format!("{:.0}%", x * 100.0))
            .x_desc("success rate")
            .label_style((FAMILY, 15))
            .max_light_lines(1)
            .draw()
            .map_err(&err)?;
        for (i, (label, r)) in labels.iter().zip(rates).enumerate() {
            // First category at the top.
            let y = (k - 1 - i) as f64;
            let v = r.value();
            let (lo, hi) = r.wilson95();
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, y - 0.35), (v, y + 0.35)],
                    BAR.filled(),
                )))
                .map_err(&err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(lo, y), (hi, y)],
                    BLACK.stroke_width(2),
                )))
                .map_err(&err)?;
            for end in [lo, hi] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(end, y - 0.15), (end, y + 0.15)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(&err)?;
            }
            let (px, py) = chart.backend_coord(&(0.0, y));
            root.draw(&Text::new(
                label.clone(),
                (px - 8, py),
                text(17, Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(&err)?;
            let (qx, qy) = chart.backend_coord(&(hi, y));
            root.draw(&Text::new(
                format!("{:.0}% of {}", 100.0 * v, r.trials),
                (qx + 8, qy),
                text(14, Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(&err)?;
        }
    } else {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FAMILY, 22))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(cat.clone(), 0.0..1.0f64)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_labels(11)
            .y_label_formatter(&|y| format!("{:.0}%", y * 100.0))
            .y_desc("success rate")
            .label_style((FAMILY, 15))
            .max_light_lines(1)
            .draw()
            .map_err(&err)?;
        for (i, (label, r)) in labels.iter().zip(rates).enumerate() {
            let x = i as f64;
            let v = r.value();
            let (lo, hi) = r.wilson95();
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.35, 0.0), (x + 0.35, v)],
                    BAR.filled(),
                )))
                .map_err(&err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, lo), (x, hi)],
                    BLACK.stroke_width(2),
                )))
                .map_err(&err)?;
            for end in [lo, hi] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x - 0.12, end), (x + 0.12, end)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(&err)?;
            }
            let (px, py) = chart.backend_coord(&(x, 0.0));
            root.draw(&Text::new(
                label.clone(),
                (px, py + 10),
                text(17, Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(&err)?;
            let (qx, qy) = chart.backend_coord(&(x, hi));
            root.draw(&Text::new(
                format!("{:.0}% of {}", 100.0 * v, r.trials),
                (qx, qy - 6),
                text(14, Pos::new(HPos::Center, VPos::Bottom)),
            ))
            .map_err(&err)?;
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// White (0%) to the bar blue (100%).
fn shade(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * v).round() as u8;
    RGBColor(mix(0xf4, BAR.0), mix(0xf4, BAR.1), mix(0xf4, BAR.2))
}

/// A grid of cells, rows down the side (first on top), columns along the top.
fn heatmap(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    cells: &[Vec<Rate>],
) -> Result<(), PlotError> {
    let err = draw_err(path);
    let (nr, nc) = (rows.len().max(1), cols.len().max(1));
    let (w, h) = ((180 + 110 * nc).max(560) as u32, (130 + 36 * nr) as u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FAMILY, 20))
        .margin(16)
        .x_label_area_size(36)
        .y_label_area_size(140)
        .build_cartesian_2d(0.0..nc as f64, 0.0..nr as f64)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .draw()
        .map_err(&err)?;
    for (i, row) in cells.iter().enumerate() {
        let y = (nr - 1 - i) as f64;
        for (j, r) in row.iter().enumerate() {
            let x = j as f64;
            let color = if r.trials == 0 {
                RGBColor(0xdd, 0xdd, 0xdd)
            } else {
                shade(r.value())
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y), (x + 1.0, y + 1.0)],
                    color.filled(),
                )))
                .map_err(&err)?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y), (x + 1.0, y + 1.0)],
                    WHITE.stroke_width(2),
                )))
                .map_err(&err)?;
            if r.trials > 0 {
                let text_color = if r.value() > 0.55 { WHITE } else { BLACK };
                let (cx, cy) = chart.backend_coord(&(x + 0.5, y + 0.5));
                root.draw(&Text::new(
                    format!("{:.0}%  n={}", 100.0 * r.value(), r.trials),
                    (cx, cy),
                    text(14, Pos::new(HPos::Center, VPos::Center)).color(&text_color),
                ))
                .map_err(&err)?;
            }
        }
        let (px, py) = chart.backend_coord(&(0.0, y + 0.5));
        root.draw(&Text::new(
            rows.get(i).cloned().unwrap_or_default(),
            (px - 8, py),
            text(16, Pos::new(HPos::Right, VPos::Center)),
        ))
        .map_err(&err)?;
    }
    for (j, c) in cols.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(j as f64 + 0.5, 0.0));
        root.draw(&Text::new(
            c.clone(),
            (px, py + 8),
            text(16, Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(&err)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::trials::{Pitch, Roll, Source};

    #[test]
    fn wilson_interval() {
        let r = Rate {
            successes: 8,
            trials: 10,
        };
        let (lo, hi) = r.wilson95();
        // statsmodels proportion_confint(8, 10, method="wilson"): (0.4901624, 0.9433178)
        assert!((lo - 0.490_162_4).abs() < 1e-6, "{lo}");
        assert!((hi - 0.943_317_8).abs() < 1e-6, "{hi}");
        assert_eq!(Rate::default().wilson95(), (0.0, 1.0));
    }

    #[test]
    fn writes_pngs_when_a_font_is_there() {
        if init_font(None).is_err() {
            eprintln!("no font found; skipping the drawing test");
            return;
        }
        let mut trials = Vec::new();
        for (i, f) in [Food::Apple, Food::BellPepper, Food::Kale]
            .into_iter()
            .enumerate()
        {
            for a in Action::ALL {
                for k in 0..5 {
                    trials.push(Trial {
                        food: f,
                        environment: Environment::ALL[k % 3],
                        action: if f == Food::Kale {
                            Action::new(a.pitch, Roll::R0)
                        } else {
                            a
                        },
                        success: (k + i) % 3 != 0 || a.pitch == Pitch::Vs,
                        source: Source::Line(0),
                    });
                }
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let files = write_plots(&trials, &dir.path().join("plots")).unwrap();
        assert_eq!(files.len(), 5);
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", f.display());
            assert!(
                bytes.len() > 2000,
                "{} is {} bytes",
                f.display(),
                bytes.len()
            );
        }
        assert!(matches!(
            write_plots(&[], dir.path()),
            Err(PlotError::NoTrials)
        ));
    }
}
