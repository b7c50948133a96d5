//! The oracle policy, for evaluation in simulation only: each scored item's predicted
//! success rates are replaced by the true rates of its true food in its true environment
//! (the simulator's ground truth on `/sim/ground_truth`, matched to the item by box
//! overlap, and the success table the simulator draws outcomes from,
//! `config/food_success_rates.yaml`); the greedy choice over them is the best any policy
//! could do. Items the truth does not cover keep their predicted rates and are counted.

use std::collections::BTreeMap;

use feeding_msgs::feeding::FoodItemArray;

/// Why the oracle could not be set up or fed.
#[derive(Debug, thiserror::Error)]
pub enum OracleError {
    /// The success table file.
    #[error("success table {path}: {why}")]
    Table {
        /// File.
        path: String,
        /// Reason.
        why: String,
    },
    /// A ground-truth message that is not what the simulator publishes.
    #[error("ground truth does not parse: {0}")]
    Truth(String),
}

/// The six actions, in the order of `success_rates`.
const ACTIONS: [&str; 6] = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"];

/// One item of the ground truth: its box (x, y, w, h px), food and environment.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueItem {
    /// Box in the image, px.
    pub box_px: [f64; 4],
    /// Food.
    pub food: String,
    /// `isolated`, `wall` or `stack`.
    pub environment: String,
}

/// The success table and the newest ground truth.
#[derive(Debug, Clone, Default)]
pub struct Oracle {
    table: BTreeMap<(String, String), [f32; 6]>,
    truth: Vec<TrueItem>,
    /// Items whose rates were replaced / left as predicted.
    pub replaced: u64,
    /// Items no true item matched.
    pub unmatched: u64,
}

fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (ax2, ay2, bx2, by2) = (a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]);
    let w = (ax2.min(bx2) - a[0].max(b[0])).max(0.0);
    let h = (ay2.min(by2) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

impl Oracle {
    /// Reads the success table (`foods: FOOD: ENV: ACTION: {rate: ..}`).
    pub fn from_table_file(path: &str) -> Result<Self, OracleError> {
        let err = |why: String| OracleError::Table {
            path: path.to_string(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let doc: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| err(e.to_string()))?;
        let foods = doc
            .get("foods")
            .and_then(|f| f.as_mapping())
            .ok_or_else(|| err("no `foods` mapping".into()))?;
        let mut table = BTreeMap::new();
        for (food, envs) in foods {
            let food = food
                .as_str()
                .ok_or_else(|| err("a food name is not a string".into()))?;
            let envs = envs
                .as_mapping()
                .ok_or_else(|| err(format!("{food}: not a mapping of environments")))?;
            for (env, actions) in envs {
                let env = env
                    .as_str()
                    .ok_or_else(|| err(format!("{food}: an environment is not a string")))?;
                let mut rates = [0.0f32; 6];
                for (k, a) in ACTIONS.iter().enumerate() {
                    let r = actions
                        .get(a)
                        .and_then(|c| c.get("rate"))
                        .and_then(|r| r.as_f64())
                        .filter(|r| (0.0..=1.0).contains(r))
                        .ok_or_else(|| err(format!("{food}/{env}/{a}: no rate in [0, 1]")))?;
                    rates[k] = r as f32;
                }
                table.insert((food.to_string(), env.to_string()), rates);
            }
        }
        if table.is_empty() {
            return Err(err("no food".into()));
        }
        Ok(Self {
            table,
            ..Self::default()
        })
    }

    /// A `/sim/ground_truth` document (JSON: `items: [{box_px, food, environment,
    /// attached, eaten}]`); attached and eaten items are left out.
    pub fn on_truth(&mut self, json: &str) -> Result<(), OracleError> {
        let doc: serde_json::Value =
            serde_json::from_str(json).map_err(|e| OracleError::Truth(e.to_string()))?;
        let items = doc
            .get("items")
            .and_then(|i| i.as_array())
            .ok_or_else(|| OracleError::Truth("no `items` array".into()))?;
        let mut truth = Vec::new();
        for it in items {
            let gone = ["attached", "eaten"]
                .iter()
                .any(|k| it.get(k).and_then(|v| v.as_bool()).unwrap_or(false));
            let b: Vec<f64> = it
                .get("box_px")
                .and_then(|b| b.as_array())
                .map(|b| b.iter().filter_map(|v| v.as_f64()).collect())
                .unwrap_or_default();
            let (Some(food), Some(env), [x, y, w, h]) = (
                it.get("food").and_then(|v| v.as_str()),
                it.get("environment").and_then(|v| v.as_str()),
                b.as_slice(),
            ) else {
                continue;
            };
            if !gone {
                truth.push(TrueItem {
                    box_px: [*x, *y, *w, *h],
                    food: food.to_string(),
                    environment: env.to_string(),
                });
            }
        }
        self.truth = truth;
        Ok(())
    }

    /// The true rates of the true item best overlapping `box_px` (IoU >= 0.3).
    pub fn true_rates(&self, box_px: &[f64; 4]) -> Option<[f32; 6]> {
        let best = self
            .truth
            .iter()
            .map(|t| (iou(&t.box_px, box_px), t))
            .filter(|(v, _)| *v >= 0.3)
            .max_by(|a, b| a.0.total_cmp(&b.0))?;
        self.table
            .get(&(best.1.food.clone(), best.1.environment.clone()))
            .copied()
    }

    /// `items` with every matched item's rates replaced by the true ones.
    pub fn apply(&mut self, mut items: FoodItemArray) -> FoodItemArray {
        for it in &mut items.items {
            let b = &it.bbox;
            let box_px = [
                f64::from(b.x_offset),
                f64::from(b.y_offset),
                f64::from(b.width),
                f64::from(b.height),
            ];
            match self.true_rates(&box_px) {
                Some(r) => {
                    it.success_rates = r.to_vec();
                    self.replaced += 1;
                }
                None => self.unmatched += 1,
            }
        }
        items
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use feeding_msgs::feeding::FoodItem;

    fn repo(p: &str) -> String {
        format!("{}/../../{p}", env!("CARGO_MANIFEST_DIR"))
    }

    #[test]
    fn the_true_rates_come_from_the_truth_matched_by_box() {
        let mut o = Oracle::from_table_file(&repo("config/food_success_rates.yaml")).unwrap();
        o.on_truth(
            r#"{"items": [
                {"food": "carrot", "environment": "isolated", "box_px": [100, 100, 40, 20], "attached": false, "eaten": false},
                {"food": "banana", "environment": "wall", "box_px": [300, 100, 40, 40], "attached": false, "eaten": false},
                {"food": "apple", "environment": "isolated", "box_px": [400, 300, 40, 40], "eaten": true}
            ]}"#,
        )
        .unwrap();
        // carrot isolated: VS0 0.0, VS90 1.0 (the paper's trials).
        let r = o.true_rates(&[102.0, 98.0, 40.0, 22.0]).unwrap();
        assert_eq!(r[0], 0.0);
        assert_eq!(r[1], 1.0);
        assert!(o.true_rates(&[400.0, 300.0, 40.0, 40.0]).is_none(), "eaten");
        assert!(o.true_rates(&[0.0, 0.0, 10.0, 10.0]).is_none());
        let mut items = FoodItemArray::default();
        for (x, id) in [(100, "a"), (600, "b")] {
            let mut it = FoodItem {
                id: id.into(),
                success_rates: vec![0.5; 6],
                ..FoodItem::default()
            };
            it.bbox.x_offset = x;
            it.bbox.y_offset = 100;
            it.bbox.width = 40;
            it.bbox.height = 20;
            items.items.push(it);
        }
        let out = o.apply(items);
        assert_eq!(out.items[0].success_rates[1], 1.0);
        assert_eq!(out.items[1].success_rates, vec![0.5; 6]);
        assert_eq!((o.replaced, o.unmatched), (1, 1));
    }

    #[test]
    fn bad_tables_and_truth_are_errors() {
        assert!(Oracle::from_table_file("/nonexistent.yaml").is_err());
        let dir = std::env::temp_dir().join(format!("oracle-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.yaml");
        std::fs::write(&p, "foods: {apple: {isolated: {VS0: {rate: 2.0}}}}").unwrap();
        let e = Oracle::from_table_file(p.to_str().unwrap()).unwrap_err();
        assert!(e.to_string().contains("apple/isolated"), "{e}");
        let mut o = Oracle::default();
        assert!(o.on_truth("not json").is_err());
        assert!(o.on_truth("{\"items\": 3}").is_err());
        o.on_truth("{\"items\": [{\"food\": 1}]}").unwrap();
        assert!(o.truth.is_empty());
    }
}
