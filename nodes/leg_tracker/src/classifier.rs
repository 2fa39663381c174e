//! The leg classifier: gradient-boosted shallow decision trees over cluster features, with
//! logistic loss, stored as JSON.
//!
//! Boosted trees rather than a logistic regression because the features interact (a 5-point
//! cluster is a leg at 8 m and noise at 1 m) and are on very different scales; they need no
//! feature scaling and evaluate in a few dozen comparisons. Training lives here too, so the
//! committed training program and the tests use the same code.

use crate::segment::{FEATURE_NAMES, Features, NUM_FEATURES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Format tag of model files.
pub const MODEL_FORMAT: &str = "swan-leg-classifier";
/// Version of the model file layout this code reads.
pub const MODEL_VERSION: u32 = 1;

/// The model shipped with the crate (see `models/README.md` for how it was made).
pub const SHIPPED_MODEL_JSON: &str = include_str!("../models/leg_classifier.json");

/// One node of a tree: a split on `feature < threshold` (left) or a leaf with a log-odds
/// contribution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum TreeNode {
    Split {
        feature: usize,
        threshold: f64,
        left: usize,
        right: usize,
    },
    Leaf {
        leaf: f64,
    },
}

/// A tree as a node array; node 0 is the root, children always come after their parent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tree {
    pub nodes: Vec<TreeNode>,
}

/// A trained model, as stored in the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegClassifier {
    pub format: String,
    pub version: u32,
    /// Feature names in input order; must equal [`FEATURE_NAMES`].
    pub features: Vec<String>,
    /// Log-odds before any tree.
    pub base_score: f64,
    pub trees: Vec<Tree>,
    /// How the model was made (free text: data, seeds, figures), for people reading the file.
    #[serde(default)]
    pub provenance: serde_json::Value,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read leg classifier model {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("leg classifier model {origin} is not valid JSON for the model layout: {message}")]
    Json { origin: String, message: String },
    #[error(
        "leg classifier model {origin}: format `{found}` v{version}, expected `{MODEL_FORMAT}` v{MODEL_VERSION}"
    )]
    Format {
        origin: String,
        found: String,
        version: u32,
    },
    #[error(
        "leg classifier model {origin}: trained on features {found:?}, this build computes {expected:?}"
    )]
    FeatureMismatch {
        origin: String,
        found: Vec<String>,
        expected: Vec<String>,
    },
    #[error("leg classifier model {origin}: tree {tree} node {node} is invalid: {reason}")]
    BadNode {
        origin: String,
        tree: usize,
        node: usize,
        reason: String,
    },
    #[error("leg classifier model {origin}: base score {value} is not finite")]
    BadBaseScore { origin: String, value: f64 },
}

impl LegClassifier {
    /// The model compiled into the crate.
    pub fn shipped() -> Result<Self, ModelError> {
        Self::from_json(SHIPPED_MODEL_JSON, "(shipped)")
    }

    /// Loads `path`, or the shipped model if `path` is empty.
    pub fn load(path: &str) -> Result<Self, ModelError> {
        if path.is_empty() {
            return Self::shipped();
        }
        let p = Path::new(path);
        let text = std::fs::read_to_string(p).map_err(|source| ModelError::Io {
            path: p.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses and checks a model; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ModelError> {
        let m: LegClassifier = serde_json::from_str(text).map_err(|e| ModelError::Json {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        m.check(origin)?;
        Ok(m)
    }

    pub fn to_json(&self) -> String {
        // A model holds only numbers, strings and arrays: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    fn check(&self, origin: &str) -> Result<(), ModelError> {
        if self.format != MODEL_FORMAT || self.version != MODEL_VERSION {
            return Err(ModelError::Format {
                origin: origin.into(),
                found: self.format.clone(),
                version: self.version,
            });
        }
        if self
            .features
            .iter()
            .map(String::as_str)
            .ne(FEATURE_NAMES.iter().copied())
        {
            return Err(ModelError::FeatureMismatch {
                origin: origin.into(),
                found: self.features.clone(),
                expected: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            });
        }
        if !self.base_score.is_finite() {
            return Err(ModelError::BadBaseScore {
                origin: origin.into(),
                value: self.base_score,
            });
        }
        for (ti, t) in self.trees.iter().enumerate() {
            let bad = |node: usize, reason: String| ModelError::BadNode {
                origin: origin.into(),
                tree: ti,
                node,
                reason,
            };
            if t.nodes.is_empty() {
                return Err(bad(0, "tree has no nodes".into()));
            }
            for (ni, n) in t.nodes.iter().enumerate() {
                match *n {
                    TreeNode::Split {
                        feature,
                        threshold,
                        left,
                        right,
                    } => {
                        if feature >= NUM_FEATURES {
                            return Err(bad(ni, format!("feature {feature} >= {NUM_FEATURES}")));
                        }
                        if threshold.is_nan() {
                            return Err(bad(ni, "threshold is NaN".into()));
                        }
                        // Children after the parent: no cycles, evaluation always terminates.
                        for c in [left, right] {
                            if c <= ni || c >= t.nodes.len() {
                                return Err(bad(
                                    ni,
                                    format!("child {c} not in ({ni}, {})", t.nodes.len()),
                                ));
                            }
                        }
                    }
                    TreeNode::Leaf { leaf } => {
                        if !leaf.is_finite() {
                            return Err(bad(ni, format!("leaf value {leaf} is not finite")));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Log-odds that the features are a leg's.
    pub fn score(&self, f: &Features) -> f64 {
        let mut s = self.base_score;
        for t in &self.trees {
            s += eval_tree(&t.nodes, &f.values);
        }
        s
    }

    /// Probability that the features are a leg's, 0..1.
    pub fn probability(&self, f: &Features) -> f64 {
        sigmoid(self.score(f))
    }
}

fn eval_tree(nodes: &[TreeNode], x: &[f64; NUM_FEATURES]) -> f64 {
    let mut i = 0;
    loop {
        match nodes.get(i) {
            Some(TreeNode::Split {
                feature,
                threshold,
                left,
                right,
            }) => {
                // NaN features go right, as in the training split (`<` is false for NaN).
                i = if x[*feature] < *threshold {
                    *left
                } else {
                    *right
                };
            }
            Some(TreeNode::Leaf { leaf }) => return *leaf,
            None => return 0.0,
        }
    }
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// Boosting settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub trees: usize,
    pub max_depth: usize,
    pub learning_rate: f64,
    /// L2 penalty on leaf values (XGBoost's lambda).
    pub l2: f64,
    /// Smallest hessian sum in a child (XGBoost's min_child_weight).
    pub min_child_weight: f64,
    /// Candidate thresholds per feature, taken at quantiles of the training data.
    pub bins: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            trees: 120,
            max_depth: 3,
            learning_rate: 0.2,
            l2: 1.0,
            min_child_weight: 2.0,
            bins: 48,
        }
    }
}

/// A labelled training example; `weight` balances classes or conditions.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub features: Features,
    pub is_leg: bool,
    pub weight: f64,
}

/// Trains a model by Newton boosting of depth-limited trees on quantile-binned features.
pub fn train(
    samples: &[Sample],
    cfg: &TrainConfig,
    provenance: serde_json::Value,
) -> LegClassifier {
    let n = samples.len();
    let wsum: f64 = samples.iter().map(|s| s.weight).sum();
    let pos: f64 = samples.iter().filter(|s| s.is_leg).map(|s| s.weight).sum();
    let prior = ((pos + 1.0) / (wsum - pos + 1.0)).ln();
    // Candidate thresholds: distinct quantiles of each feature.
    let mut cuts: Vec<Vec<f64>> = Vec::with_capacity(NUM_FEATURES);
    for f in 0..NUM_FEATURES {
        let mut v: Vec<f64> = samples
            .iter()
            .map(|s| s.features.values[f])
            .filter(|v| v.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        let mut c = Vec::new();
        for b in 1..cfg.bins {
            if v.is_empty() {
                break;
            }
            let q = v[(b * v.len() / cfg.bins).min(v.len() - 1)];
            if c.last().is_none_or(|&l: &f64| q > l) {
                c.push(q);
            }
        }
        cuts.push(c);
    }
    // Bin index per sample and feature: bin k means cuts[k-1] <= x < cuts[k].
    let bins: Vec<[u16; NUM_FEATURES]> = samples
        .iter()
        .map(|s| {
            let mut b = [0u16; NUM_FEATURES];
            for f in 0..NUM_FEATURES {
                let x = s.features.values[f];
                b[f] = if x.is_nan() {
                    cuts[f].len() as u16
                } else {
                    cuts[f].partition_point(|&c| c <= x) as u16
                };
            }
            b
        })
        .collect();
    let mut margin = vec![prior; n];
    let mut trees = Vec::with_capacity(cfg.trees);
    let mut g = vec![0.0; n];
    let mut h = vec![0.0; n];
    for _ in 0..cfg.trees {
        for i in 0..n {
            let p = sigmoid(margin[i]);
            let y = if samples[i].is_leg { 1.0 } else { 0.0 };
            g[i] = samples[i].weight * (p - y);
            h[i] = samples[i].weight * (p * (1.0 - p)).max(1e-6);
        }
        let idx: Vec<usize> = (0..n).collect();
        let mut nodes = Vec::new();
        build_node(&mut nodes, &idx, 0, cfg, &cuts, &bins, &g, &h);
        for i in 0..n {
            margin[i] += eval_tree(&nodes, &samples[i].features.values);
        }
        trees.push(Tree { nodes });
    }
    LegClassifier {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        base_score: prior,
        trees,
        provenance,
    }
}

#[allow(clippy::too_many_arguments)]
fn build_node(
    nodes: &mut Vec<TreeNode>,
    idx: &[usize],
    depth: usize,
    cfg: &TrainConfig,
    cuts: &[Vec<f64>],
    bins: &[[u16; NUM_FEATURES]],
    g: &[f64],
    h: &[f64],
) -> usize {
    let me = nodes.len();
    let gs: f64 = idx.iter().map(|&i| g[i]).sum();
    let hs: f64 = idx.iter().map(|&i| h[i]).sum();
    let leaf = -cfg.learning_rate * gs / (hs + cfg.l2);
    nodes.push(TreeNode::Leaf { leaf });
    if depth >= cfg.max_depth || hs < 2.0 * cfg.min_child_weight {
        return me;
    }
    let parent_gain = gs * gs / (hs + cfg.l2);
    let mut best: Option<(f64, usize, usize)> = None;
    let mut hist_g = vec![0.0; cfg.bins + 1];
    let mut hist_h = vec![0.0; cfg.bins + 1];
    for f in 0..NUM_FEATURES {
        let nb = cuts[f].len() + 1;
        hist_g[..nb].fill(0.0);
        hist_h[..nb].fill(0.0);
        for &i in idx {
            let b = bins[i][f] as usize;
            hist_g[b] += g[i];
            hist_h[b] += h[i];
        }
        let (mut gl, mut hl) = (0.0, 0.0);
        // Split k: bins < k go left, i.e. x < cuts[k-1].
        for k in 1..nb {
            gl += hist_g[k - 1];
            hl += hist_h[k - 1];
            let (gr, hr) = (gs - gl, hs - hl);
            if hl < cfg.min_child_weight || hr < cfg.min_child_weight {
                continue;
            }
            let gain = gl * gl / (hl + cfg.l2) + gr * gr / (hr + cfg.l2) - parent_gain;
            if gain > 1e-9 && best.is_none_or(|(bg, _, _)| gain > bg) {
                best = Some((gain, f, k));
            }
        }
    }
    let Some((_, f, k)) = best else { return me };
    let (l_idx, r_idx): (Vec<usize>, Vec<usize>) =
        idx.iter().partition(|&&i| (bins[i][f] as usize) < k);
    let left = build_node(nodes, &l_idx, depth + 1, cfg, cuts, bins, g, h);
    let right = build_node(nodes, &r_idx, depth + 1, cfg, cuts, bins, g, h);
    nodes[me] = TreeNode::Split {
        feature: f,
        threshold: cuts[f][k - 1],
        left,
        right,
    };
    me
}

/// Confusion counts of a classifier over labelled samples at a probability threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Confusion {
    pub tp: u64,
    pub fp: u64,
    pub tn: u64,
    pub fn_: u64,
}

impl Confusion {
    pub fn of(model: &LegClassifier, samples: &[Sample], threshold: f64) -> Self {
        let mut c = Confusion::default();
        for s in samples {
            match (model.probability(&s.features) >= threshold, s.is_leg) {
                (true, true) => c.tp += 1,
                (true, false) => c.fp += 1,
                (false, false) => c.tn += 1,
                (false, true) => c.fn_ += 1,
            }
        }
        c
    }
    pub fn precision(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fp).max(1) as f64
    }
    pub fn recall(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fn_).max(1) as f64
    }
    pub fn accuracy(&self) -> f64 {
        (self.tp + self.tn) as f64 / (self.tp + self.tn + self.fp + self.fn_).max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::CleanScan;
    use crate::segment::tests::{arc, clean_from_points};
    use crate::segment::{Cluster, features};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swan_common::DVec2;

    /// Synthetic clusters: leg arcs (positives) vs straight walls and corners (negatives),
    /// with range noise and resolutions 0.25-0.5 deg.
    fn synthetic(n: usize, seed: u64) -> Vec<Sample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        while out.len() < n {
            let inc = rng.random_range(0.25f64..0.5).to_radians();
            let range = rng.random_range(0.8..8.0);
            let bearing = rng.random_range(-1.5..1.5);
            let c = DVec2::from_angle(bearing) * range;
            let kind = rng.random_range(0..3);
            let mut pts = match kind {
                0 => arc(c, rng.random_range(0.04..0.09), inc),
                1 => {
                    let len = rng.random_range(0.1..0.6);
                    let dir = DVec2::from_angle(bearing + rng.random_range(0.6..2.5));
                    let k = ((len / (range * inc)) as usize).max(3);
                    (0..k)
                        .map(|i| c + dir * (len * i as f64 / k as f64))
                        .collect()
                }
                _ => {
                    let arm = rng.random_range(0.08..0.3);
                    let d1 = DVec2::from_angle(bearing + 2.4);
                    let d2 = DVec2::from_angle(bearing - 2.4);
                    let k = ((arm / (range * inc)) as usize).max(2);
                    let mut v: Vec<DVec2> = (0..k)
                        .rev()
                        .map(|i| c + d1 * (arm * i as f64 / k as f64))
                        .collect();
                    v.extend((1..k).map(|i| c + d2 * (arm * i as f64 / k as f64)));
                    v
                }
            };
            for p in &mut pts {
                let r = p.length();
                *p *= (r + rng.random_range(-0.01..0.01)) / r;
            }
            if pts.len() < 3 {
                continue;
            }
            let s: CleanScan = clean_from_points(&pts, inc);
            let (f, _) = features(
                &s,
                Cluster {
                    start: 0,
                    end: pts.len(),
                },
                0.2,
            );
            out.push(Sample {
                features: f,
                is_leg: kind == 0,
                weight: 1.0,
            });
        }
        out
    }

    #[test]
    fn boosting_separates_arcs_from_lines_and_corners() {
        let train_set = synthetic(1500, 1);
        let test_set = synthetic(600, 2);
        let cfg = TrainConfig {
            trees: 40,
            ..TrainConfig::default()
        };
        let m = train(&train_set, &cfg, serde_json::Value::Null);
        let c = Confusion::of(&m, &test_set, 0.5);
        assert!(c.accuracy() > 0.93, "{c:?}");
        // A model that ignored the data would sit at the prior (one third legs).
        let trivial = train(
            &train_set,
            &TrainConfig { trees: 0, ..cfg },
            serde_json::Value::Null,
        );
        assert!(Confusion::of(&trivial, &test_set, 0.5).accuracy() < 0.75);
    }

    #[test]
    fn model_round_trips_through_json() {
        let m = train(
            &synthetic(300, 3),
            &TrainConfig {
                trees: 5,
                ..TrainConfig::default()
            },
            serde_json::json!({"note": "test"}),
        );
        let back = LegClassifier::from_json(&m.to_json(), "test").expect("valid");
        let s = synthetic(50, 4);
        for x in &s {
            assert_eq!(m.score(&x.features), back.score(&x.features));
        }
    }

    #[test]
    fn malformed_models_are_refused_with_a_reason() {
        let good = train(
            &synthetic(200, 5),
            &TrainConfig {
                trees: 2,
                ..TrainConfig::default()
            },
            serde_json::Value::Null,
        );
        assert!(matches!(
            LegClassifier::from_json("{", "x"),
            Err(ModelError::Json { .. })
        ));
        let mut m = good.clone();
        m.features.swap(0, 1);
        assert!(matches!(
            LegClassifier::from_json(&m.to_json(), "x"),
            Err(ModelError::FeatureMismatch { .. })
        ));
        let mut m = good.clone();
        m.format = "other".into();
        assert!(matches!(
            LegClassifier::from_json(&m.to_json(), "x"),
            Err(ModelError::Format { .. })
        ));
        let mut m = good.clone();
        m.trees[0].nodes = vec![TreeNode::Split {
            feature: 0,
            threshold: 1.0,
            left: 0,
            right: 0,
        }];
        let e = LegClassifier::from_json(&m.to_json(), "x").expect_err("cycle");
        assert!(e.to_string().contains("tree 0 node 0"), "{e}");
        let mut m = good;
        m.trees[0].nodes = vec![TreeNode::Split {
            feature: 99,
            threshold: 1.0,
            left: 1,
            right: 2,
        }];
        assert!(LegClassifier::from_json(&m.to_json(), "x").is_err());
        let e = LegClassifier::load("/nonexistent/model.json").expect_err("missing file");
        assert!(e.to_string().contains("/nonexistent/model.json"), "{e}");
    }

    #[test]
    fn shipped_model_loads() {
        let m = LegClassifier::shipped().expect("the shipped model must be valid");
        assert!(!m.trees.is_empty());
    }
}
