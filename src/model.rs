//! Speech → parameter models (paper §3.3, `docs/architecture.md` §7): from a slot's GeMAPS
//! functionals to its five expected gesture parameters, normalised to 0–1.
//!
//! A model file is JSON (`schema: "expressgesture.model/1"`): the feature set and its ordered
//! names, how features are standardised (`fixed`: mean and spread stored in the file;
//! `utterance`: computed over the slots of the request), and one linear (ridge) model per
//! parameter whose output is clipped to 0–1. `kind` says whether it is the documented,
//! untrained `prior` or was `trained` on paired data, and a trained model carries its
//! cross-validation report. [`train`] fits such a model with the regularisation chosen by
//! cross-validation grouped by recording.

use serde::{Deserialize, Serialize};

use crate::params::PARAMETERS;

/// The schema string every model file carries.
pub const SCHEMA: &str = "expressgesture.model/1";

/// Whether a model was fitted to data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// A documented mapping from prosodic emphasis to expressivity, not fitted to data.
    Prior,
    /// Fitted to paired speech and motion; see [`Training`].
    Trained,
}

/// How feature values are standardised before the linear models see them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Standardize {
    /// With the mean and standard deviation stored in the file.
    Fixed,
    /// Over the slots of the request, so relative emphasis drives relative expressivity.
    Utterance,
}

/// One parameter's linear model: `clip(intercept + Σ weights · z, 0, 1)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearModel {
    /// Which parameter (one of [`PARAMETERS`]).
    pub parameter: String,
    /// Output for an average slot.
    pub intercept: f64,
    /// One weight per feature, on standardised features.
    pub weights: Vec<f64>,
}

/// Cross-validated scores of one parameter, next to a predict-the-training-mean baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterScore {
    /// Which parameter.
    pub parameter: String,
    /// The ridge penalty chosen by cross-validation.
    pub lambda: f64,
    /// Out-of-fold R² of the model.
    pub r2: f64,
    /// Out-of-fold Pearson r of the model.
    pub pearson_r: f64,
    /// Out-of-fold R² of predicting the training folds' mean.
    pub baseline_r2: f64,
    /// Out-of-fold Pearson r of that baseline (near 0 or undefined by construction).
    pub baseline_pearson_r: f64,
}

/// What a trained model was trained on, and how well it generalised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Where the pairs came from (the manifest's path as given).
    pub source: String,
    /// Recordings in the manifest.
    pub recordings: usize,
    /// Strokes used (those with finite features and parameters).
    pub strokes: usize,
    /// Cross-validation folds (grouped by recording).
    pub folds: usize,
    /// Scores per parameter.
    pub scores: Vec<ParameterScore>,
}

/// A speech → parameter model as stored in its file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Prior or trained.
    pub kind: ModelKind,
    /// What the model is, in a sentence or two.
    pub description: String,
    /// openSMILE's name of the feature set: `eGeMAPSv02` or `GeMAPSv01b`.
    pub feature_set: String,
    /// The feature names, in the extractor's order.
    pub features: Vec<String>,
    /// How features are standardised.
    pub standardize: Standardize,
    /// Per-feature means (`fixed` only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mean: Vec<f64>,
    /// Per-feature standard deviations (`fixed` only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub std: Vec<f64>,
    /// One model per parameter, in [`PARAMETERS`] order.
    pub parameters: Vec<LinearModel>,
    /// Present for trained models.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<Training>,
}

/// Why a model file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// Not JSON, or not the model schema's shape.
    #[error("model file is not valid: {0}")]
    Malformed(String),
    /// Another schema or version.
    #[error("model schema is {found:?}; this build reads {SCHEMA:?}")]
    Schema {
        /// The schema found.
        found: String,
    },
    /// The model was made for other features than the extractor produces.
    #[error("model expects feature set {found} but the extractor produces {expected}")]
    FeatureSet {
        /// The extractor's set.
        expected: String,
        /// The model's set.
        found: String,
    },
    /// Feature names differ.
    #[error("model feature {index} is {found:?}, the extractor's is {expected:?}")]
    FeatureName {
        /// Position of the first difference.
        index: usize,
        /// The extractor's name there.
        expected: String,
        /// The model's name there.
        found: String,
    },
    /// Feature counts differ.
    #[error("model has {found} features, the extractor produces {expected}")]
    FeatureCount {
        /// The extractor's count.
        expected: usize,
        /// The model's count.
        found: usize,
    },
    /// A parameter model is missing, misplaced or misshapen.
    #[error("model parameter {index}: {what}")]
    Parameter {
        /// Position in `parameters`.
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// `fixed` standardisation without usable statistics.
    #[error("fixed standardisation needs {expected} finite means and positive spreads: {what}")]
    Statistics {
        /// The feature count.
        expected: usize,
        /// What is wrong.
        what: String,
    },
}

impl Model {
    /// Parses and validates a model file against the extractor's feature set and names.
    ///
    /// # Errors
    /// [`ModelError`] naming the first mismatch.
    pub fn from_json(
        bytes: &[u8],
        feature_set: &str,
        feature_names: &[&str],
    ) -> Result<Self, ModelError> {
        // The schema is checked first so that a future version gets that message, not a shape one.
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| ModelError::Malformed(e.to_string()))?;
        match value.get("schema").and_then(|s| s.as_str()) {
            Some(SCHEMA) => {}
            Some(other) => {
                return Err(ModelError::Schema {
                    found: other.to_owned(),
                });
            }
            None => return Err(ModelError::Malformed("no \"schema\" string".to_owned())),
        }
        let model: Model =
            serde_json::from_value(value).map_err(|e| ModelError::Malformed(e.to_string()))?;
        model.validate(feature_set, feature_names)?;
        Ok(model)
    }

    /// The file's JSON (pretty, with a final newline).
    pub fn to_json(&self) -> Vec<u8> {
        let mut bytes = serde_json::to_vec_pretty(self).unwrap_or_default();
        bytes.push(b'\n');
        bytes
    }

    /// Checks shape and names against the extractor.
    ///
    /// # Errors
    /// [`ModelError`] naming the first mismatch.
    pub fn validate(&self, feature_set: &str, feature_names: &[&str]) -> Result<(), ModelError> {
        if self.feature_set != feature_set {
            return Err(ModelError::FeatureSet {
                expected: feature_set.to_owned(),
                found: self.feature_set.clone(),
            });
        }
        if self.features.len() != feature_names.len() {
            return Err(ModelError::FeatureCount {
                expected: feature_names.len(),
                found: self.features.len(),
            });
        }
        if let Some((index, (found, expected))) = self
            .features
            .iter()
            .zip(feature_names)
            .enumerate()
            .find(|(_, (a, b))| a.as_str() != **b)
        {
            return Err(ModelError::FeatureName {
                index,
                expected: (*expected).to_owned(),
                found: found.clone(),
            });
        }
        let n = feature_names.len();
        if self.parameters.len() != PARAMETERS.len() {
            return Err(ModelError::Parameter {
                index: self.parameters.len().min(PARAMETERS.len()),
                what: format!(
                    "expected {} parameter models ({}), found {}",
                    PARAMETERS.len(),
                    PARAMETERS.join(", "),
                    self.parameters.len()
                ),
            });
        }
        for (index, (model, name)) in self.parameters.iter().zip(PARAMETERS).enumerate() {
            let what = if model.parameter != name {
                Some(format!("expected {name:?}, found {:?}", model.parameter))
            } else if model.weights.len() != n {
                Some(format!(
                    "{name} has {} weights for {n} features",
                    model.weights.len()
                ))
            } else if std::iter::once(&model.intercept)
                .chain(&model.weights)
                .any(|c| !c.is_finite() || c.abs() > MAX_COEFFICIENT)
            {
                Some(format!(
                    "{name} has a coefficient that is not a number of at most \
                     {MAX_COEFFICIENT:e} in magnitude"
                ))
            } else {
                None
            };
            if let Some(what) = what {
                return Err(ModelError::Parameter { index, what });
            }
        }
        if self.standardize == Standardize::Fixed {
            let what = if self.mean.len() != n || self.std.len() != n {
                Some(format!(
                    "found {} means and {} spreads",
                    self.mean.len(),
                    self.std.len()
                ))
            } else if self.mean.iter().any(|m| !m.is_finite()) {
                Some("a mean is not finite".to_owned())
            } else if self
                .std
                .iter()
                .any(|s| !(s.is_finite() && (*s == 0.0 || *s >= MIN_SPREAD)))
            {
                Some(format!(
                    "a spread is not 0 (a constant feature) or a finite number ≥ {MIN_SPREAD:e}"
                ))
            } else {
                None
            };
            if let Some(what) = what {
                return Err(ModelError::Statistics { expected: n, what });
            }
        }
        Ok(())
    }

    /// Predicted normalised parameters (0–1) for each row of `features` (one row per slot, in
    /// the model's feature order). A NaN feature counts as average (standardised 0).
    pub fn predict(&self, features: &[Vec<f64>]) -> Vec<[f64; 5]> {
        let n = self.features.len();
        let (mean, std) = match self.standardize {
            Standardize::Fixed => (self.mean.clone(), self.std.clone()),
            Standardize::Utterance => column_statistics(features, n),
        };
        let mut z = vec![0.0; n];
        features
            .iter()
            .map(|row| {
                for (j, zj) in z.iter_mut().enumerate() {
                    let x = row.get(j).copied().unwrap_or(f64::NAN);
                    // Bounded, so that no sum of weighted terms can overflow into NaN.
                    *zj = if x.is_finite() && std[j] > 0.0 {
                        ((x - mean[j]) / std[j]).clamp(-MAX_STANDARDIZED, MAX_STANDARDIZED)
                    } else {
                        0.0
                    };
                }
                std::array::from_fn(|p| {
                    let m = &self.parameters[p];
                    let y = m.intercept + m.weights.iter().zip(&z).map(|(w, z)| w * z).sum::<f64>();
                    y.clamp(0.0, 1.0)
                })
            })
            .collect()
    }
}

/// Largest intercept or weight a model file may hold: weights act on standardised features, so
/// anything near this is already a step function.
const MAX_COEFFICIENT: f64 = 1e6;
/// Smallest non-zero spread a fixed standardisation may hold (a feature that varies less is
/// constant, and dividing by such a spread overflows).
const MIN_SPREAD: f64 = 1e-12;
/// A standardised feature is clipped to ± this many spreads.
const MAX_STANDARDIZED: f64 = 1e6;

/// The default prior's mapping: (parameter, feature, weight on the utterance-standardised
/// feature). Louder, more pitch-dynamic, faster-rising speech maps to faster, larger, more open
/// gestures; `docs/prior-model.md` gives the reasons. Every weight is per standard deviation of
/// the feature within the request, around an intercept of 0.5 (the middle of the database).
pub const PRIOR_WEIGHTS: [(&str, &str, f64); 20] = [
    ("velocity", "loudness_sma3_amean", 0.10),
    ("velocity", "loudness_sma3_meanRisingSlope", 0.06),
    ("velocity", "F0semitoneFrom27.5Hz_sma3nz_pctlrange0-2", 0.05),
    ("velocity", "loudnessPeaksPerSec", 0.04),
    ("velocity", "spectralFlux_sma3_amean", 0.04),
    ("acceleration", "loudness_sma3_meanRisingSlope", 0.10),
    (
        "acceleration",
        "F0semitoneFrom27.5Hz_sma3nz_meanRisingSlope",
        0.06,
    ),
    ("acceleration", "spectralFlux_sma3_amean", 0.05),
    ("acceleration", "loudness_sma3_amean", 0.04),
    ("size", "loudness_sma3_amean", 0.08),
    ("size", "F0semitoneFrom27.5Hz_sma3nz_pctlrange0-2", 0.07),
    ("size", "equivalentSoundLevel_dBp", 0.05),
    ("size", "F0semitoneFrom27.5Hz_sma3nz_stddevNorm", 0.04),
    ("swivel", "loudness_sma3_percentile80.0", 0.07),
    ("swivel", "F0semitoneFrom27.5Hz_sma3nz_percentile80.0", 0.06),
    ("swivel", "loudness_sma3_pctlrange0-2", 0.04),
    ("hand_opening", "loudness_sma3_amean", 0.06),
    (
        "hand_opening",
        "F0semitoneFrom27.5Hz_sma3nz_pctlrange0-2",
        0.05,
    ),
    ("hand_opening", "hammarbergIndexV_sma3nz_amean", -0.04),
    ("hand_opening", "alphaRatioV_sma3nz_amean", 0.03),
];

/// The default prior for `feature_names` of `feature_set`: [`PRIOR_WEIGHTS`] with utterance
/// standardisation. Features the table names but the set lacks contribute nothing.
pub fn prior(feature_set: &str, feature_names: &[&str]) -> Model {
    let parameters = PARAMETERS
        .iter()
        .map(|&parameter| LinearModel {
            parameter: parameter.to_owned(),
            intercept: 0.5,
            weights: feature_names
                .iter()
                .map(|&feature| {
                    PRIOR_WEIGHTS
                        .iter()
                        .filter(|(p, f, _)| *p == parameter && *f == feature)
                        .map(|(_, _, w)| w)
                        .sum()
                })
                .collect(),
        })
        .collect();
    Model {
        schema: SCHEMA.to_owned(),
        kind: ModelKind::Prior,
        description: "Untrained prior (docs/prior-model.md): relative prosodic emphasis within \
                      the utterance drives relative gesture expressivity. Not fitted to any data."
            .to_owned(),
        feature_set: feature_set.to_owned(),
        features: feature_names.iter().map(|s| (*s).to_owned()).collect(),
        standardize: Standardize::Utterance,
        mean: Vec::new(),
        std: Vec::new(),
        parameters,
        training: None,
    }
}

/// Per-column mean and population standard deviation over the finite values (0 spread when
/// fewer than two).
fn column_statistics(rows: &[Vec<f64>], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut mean = vec![0.0; n];
    let mut std = vec![0.0; n];
    for j in 0..n {
        let values: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.get(j).copied())
            .filter(|x| x.is_finite())
            .collect();
        if values.len() < 2 {
            mean[j] = values.first().copied().unwrap_or(0.0);
            continue;
        }
        let m = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|x| (x - m).powi(2)).sum::<f64>() / values.len() as f64;
        mean[j] = m;
        std[j] = var.sqrt();
    }
    (mean, std)
}

/// Training data: one row per stroke.
#[derive(Debug, Clone, Default)]
pub struct TrainingSet {
    /// Features of each stroke's speech window, in the extractor's order.
    pub features: Vec<Vec<f64>>,
    /// Normalised parameters of each stroke (NaN where unknown).
    pub targets: Vec<[f64; 5]>,
    /// Recording index of each stroke (the cross-validation groups).
    pub recording: Vec<usize>,
}

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// Too few recordings to hold any out.
    #[error("cross-validation needs at least 2 recordings with strokes, found {0}")]
    TooFewRecordings(usize),
    /// Folds out of range.
    #[error("folds must be at least 2, got {0}")]
    Folds(usize),
    /// A parameter has too few known values.
    #[error("parameter {parameter} is known for only {known} strokes; at least 10 are needed")]
    TooFewTargets {
        /// Which parameter.
        parameter: &'static str,
        /// Strokes where it is known.
        known: usize,
    },
}

/// Ridge penalties tried by cross-validation (on standardised features).
pub const LAMBDAS: [f64; 9] = [1e-2, 1e-1, 1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e4];

/// Fits one ridge model per parameter, the penalty chosen by `folds`-fold cross-validation
/// grouped by recording (no stroke of a held-out recording is ever in training), and reports
/// out-of-fold R² and Pearson r beside a predict-the-mean baseline.
///
/// # Errors
/// [`TrainError`] when there is too little data to cross-validate.
pub fn train(
    data: &TrainingSet,
    folds: usize,
    feature_set: &str,
    feature_names: &[&str],
    source: &str,
) -> Result<Model, TrainError> {
    if folds < 2 {
        return Err(TrainError::Folds(folds));
    }
    let n_features = feature_names.len();
    let usable: Vec<usize> = (0..data.features.len())
        .filter(|&i| data.features[i].len() == n_features)
        .filter(|&i| data.features[i].iter().all(|x| x.is_finite()))
        .collect();
    let mut recordings: Vec<usize> = usable.iter().map(|&i| data.recording[i]).collect();
    recordings.sort_unstable();
    recordings.dedup();
    if recordings.len() < 2 {
        return Err(TrainError::TooFewRecordings(recordings.len()));
    }
    let folds = folds.min(recordings.len());
    // Recording r goes to fold (position of r) mod folds: deterministic and balanced by count.
    let fold_of = |i: usize| {
        recordings
            .binary_search(&data.recording[i])
            .unwrap_or_default()
            % folds
    };
    let rows: Vec<&[f64]> = usable
        .iter()
        .map(|&i| data.features[i].as_slice())
        .collect();
    let all_rows: Vec<usize> = (0..usable.len()).collect();
    let (mean, std) = standardization(&rows, &all_rows, n_features);

    let mut parameters = Vec::with_capacity(5);
    let mut scores = Vec::with_capacity(5);
    for (p, &name) in PARAMETERS.iter().enumerate() {
        let known: Vec<usize> = (0..usable.len())
            .filter(|&k| data.targets[usable[k]][p].is_finite())
            .collect();
        let y = |k: usize| data.targets[usable[k]][p];
        if known.len() < 10 {
            // Without enough targets (e.g. no finger joints for hand opening) the parameter gets
            // the flat model: its prediction is the middle of the database's range.
            if known.is_empty() {
                parameters.push(LinearModel {
                    parameter: name.to_owned(),
                    intercept: 0.5,
                    weights: vec![0.0; n_features],
                });
                continue;
            }
            return Err(TrainError::TooFewTargets {
                parameter: name,
                known: known.len(),
            });
        }
        let mut best: Option<(f64, f64, Vec<f64>, Vec<f64>)> = None;
        for &lambda in &LAMBDAS {
            let mut predicted = vec![0.0; known.len()];
            let mut baseline = vec![0.0; known.len()];
            for fold in 0..folds {
                let train_rows: Vec<usize> = known
                    .iter()
                    .copied()
                    .filter(|&k| fold_of(usable[k]) != fold)
                    .collect();
                if train_rows.is_empty() {
                    continue;
                }
                let (m, s) = standardization(&rows, &train_rows, n_features);
                let (intercept, weights) = ridge(&rows, &train_rows, &y, &m, &s, lambda);
                let train_mean =
                    train_rows.iter().map(|&k| y(k)).sum::<f64>() / train_rows.len() as f64;
                for (slot, &k) in known.iter().enumerate() {
                    if fold_of(usable[k]) == fold {
                        predicted[slot] = (intercept + dot_standardized(rows[k], &m, &s, &weights))
                            .clamp(0.0, 1.0);
                        baseline[slot] = train_mean;
                    }
                }
            }
            let truth: Vec<f64> = known.iter().map(|&k| y(k)).collect();
            let r2 = r_squared(&truth, &predicted);
            if best.as_ref().is_none_or(|b| r2 > b.1) {
                best = Some((lambda, r2, predicted, baseline));
            }
        }
        let (lambda, r2, predicted, baseline) =
            best.unwrap_or((LAMBDAS[0], f64::NAN, vec![], vec![]));
        let truth: Vec<f64> = known.iter().map(|&k| y(k)).collect();
        scores.push(ParameterScore {
            parameter: name.to_owned(),
            lambda,
            r2,
            pearson_r: pearson(&truth, &predicted),
            baseline_r2: r_squared(&truth, &baseline),
            baseline_pearson_r: pearson(&truth, &baseline),
        });
        // The final model: all strokes, the chosen penalty, the same standardisation as stored.
        let (intercept, weights) = ridge(&rows, &known, &y, &mean, &std, lambda);
        parameters.push(LinearModel {
            parameter: name.to_owned(),
            intercept,
            weights,
        });
    }
    Ok(Model {
        schema: SCHEMA.to_owned(),
        kind: ModelKind::Trained,
        description: format!(
            "Ridge regression per parameter on {feature_set} functionals, trained on {}.",
            source
        ),
        feature_set: feature_set.to_owned(),
        features: feature_names.iter().map(|s| (*s).to_owned()).collect(),
        standardize: Standardize::Fixed,
        mean,
        std,
        parameters,
        training: Some(Training {
            source: source.to_owned(),
            recordings: recordings.len(),
            strokes: usable.len(),
            folds,
            scores,
        }),
    })
}

/// Mean and population spread of each feature over `subset`.
fn standardization(rows: &[&[f64]], subset: &[usize], n: usize) -> (Vec<f64>, Vec<f64>) {
    let count = subset.len().max(1) as f64;
    let mut mean = vec![0.0; n];
    for &k in subset {
        for (m, x) in mean.iter_mut().zip(rows[k]) {
            *m += x;
        }
    }
    mean.iter_mut().for_each(|m| *m /= count);
    let mut std = vec![0.0; n];
    for &k in subset {
        for ((s, x), m) in std.iter_mut().zip(rows[k]).zip(&mean) {
            *s += (x - m).powi(2);
        }
    }
    std.iter_mut().for_each(|s| *s = (*s / count).sqrt());
    (mean, std)
}

fn standardized(x: f64, mean: f64, std: f64) -> f64 {
    if std > 0.0 { (x - mean) / std } else { 0.0 }
}

fn dot_standardized(row: &[f64], mean: &[f64], std: &[f64], weights: &[f64]) -> f64 {
    row.iter()
        .zip(mean)
        .zip(std)
        .zip(weights)
        .map(|(((x, m), s), w)| w * standardized(*x, *m, *s))
        .sum()
}

/// Ridge regression on standardised features: the intercept is the targets' mean (features are
/// centred), the weights solve (ZᵀZ + λI) w = Zᵀ(y − ȳ) by Cholesky.
fn ridge(
    rows: &[&[f64]],
    subset: &[usize],
    y: &impl Fn(usize) -> f64,
    mean: &[f64],
    std: &[f64],
    lambda: f64,
) -> (f64, Vec<f64>) {
    let n = mean.len();
    let y_mean = subset.iter().map(|&k| y(k)).sum::<f64>() / subset.len().max(1) as f64;
    let mut gram = vec![0.0; n * n];
    let mut rhs = vec![0.0; n];
    let mut z = vec![0.0; n];
    for &k in subset {
        for (j, zj) in z.iter_mut().enumerate() {
            *zj = standardized(rows[k][j], mean[j], std[j]);
        }
        let dy = y(k) - y_mean;
        for a in 0..n {
            rhs[a] += z[a] * dy;
            for b in 0..=a {
                gram[a * n + b] += z[a] * z[b];
            }
        }
    }
    for a in 0..n {
        for b in 0..a {
            gram[b * n + a] = gram[a * n + b];
        }
        gram[a * n + a] += lambda;
    }
    (y_mean, solve_spd(&mut gram, rhs, n))
}

/// Solves A x = b for symmetric positive definite A (n × n, row-major) by Cholesky.
fn solve_spd(a: &mut [f64], mut b: Vec<f64>, n: usize) -> Vec<f64> {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        let d = d.max(1e-300).sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    b
}

/// 1 − SS_res / SS_tot (NaN for constant truth).
pub fn r_squared(truth: &[f64], predicted: &[f64]) -> f64 {
    let mean = truth.iter().sum::<f64>() / truth.len().max(1) as f64;
    let total: f64 = truth.iter().map(|t| (t - mean).powi(2)).sum();
    let residual: f64 = truth
        .iter()
        .zip(predicted)
        .map(|(t, p)| (t - p).powi(2))
        .sum();
    if total > 0.0 {
        1.0 - residual / total
    } else {
        f64::NAN
    }
}

/// Pearson correlation (NaN when either side is constant).
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const NAMES: [&str; 6] = ["f0", "f1", "f2", "f3", "f4", "f5"];

    /// Strokes from 12 recordings; parameter 0 depends monotonically on feature 2 plus noise,
    /// the others on nothing.
    fn planted(seed: u64) -> TrainingSet {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut data = TrainingSet::default();
        for recording in 0..12 {
            for _ in 0..25 {
                let features: Vec<f64> = (0..6).map(|_| rng.random::<f64>() * 10.0).collect();
                let signal = 1.0 / (1.0 + (-(features[2] - 5.0)).exp());
                let noise = (rng.random::<f64>() - 0.5) * 0.2;
                let targets = [
                    (signal * 0.8 + 0.1 + noise).clamp(0.0, 1.0),
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    f64::NAN,
                ];
                data.features.push(features);
                data.targets.push(targets);
                data.recording.push(recording);
            }
        }
        data
    }

    fn score<'a>(model: &'a Model, parameter: &str) -> &'a ParameterScore {
        let training = model.training.as_ref().unwrap();
        training
            .scores
            .iter()
            .find(|s| s.parameter == parameter)
            .unwrap()
    }

    #[test]
    fn a_planted_monotone_relation_is_recovered() {
        let model = train(&planted(1), 5, "test", &NAMES, "planted").unwrap();
        let velocity = score(&model, "velocity");
        eprintln!(
            "planted: r {:.3}, R² {:.3} (baseline R² {:.3})",
            velocity.pearson_r, velocity.r2, velocity.baseline_r2
        );
        assert!(velocity.pearson_r >= 0.8, "r = {}", velocity.pearson_r);
        assert!(velocity.r2 > velocity.baseline_r2 + 0.5);
        // The weight of the planted feature dominates.
        let w = &model.parameters[0].weights;
        assert!(
            w[2].abs()
                > 5.0
                    * w.iter()
                        .enumerate()
                        .filter(|(j, _)| *j != 2)
                        .map(|(_, w)| w.abs())
                        .fold(0.0, f64::max)
        );
        // Unrelated parameters do not beat their baseline by much.
        for parameter in ["acceleration", "size", "swivel"] {
            assert!(score(&model, parameter).r2 <= 0.05, "{parameter}");
        }
        // hand_opening is unknown everywhere: the flat model, and no score claimed for it.
        assert!(model.parameters[4].weights.iter().all(|&w| w == 0.0));
        assert_eq!(model.training.as_ref().unwrap().scores.len(), 4);
    }

    #[test]
    fn shuffled_pairs_give_no_cross_validated_skill() {
        let mut data = planted(2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Break the pairing: shuffle targets across strokes (Fisher–Yates).
        for i in (1..data.targets.len()).rev() {
            let j = (rng.random::<f64>() * (i + 1) as f64) as usize;
            data.targets.swap(i, j);
        }
        let model = train(&data, 5, "test", &NAMES, "shuffled").unwrap();
        for s in &model.training.as_ref().unwrap().scores {
            eprintln!(
                "shuffled {}: R² {:.3} (baseline {:.3})",
                s.parameter, s.r2, s.baseline_r2
            );
            assert!(s.r2 <= 0.05, "{}: R² {}", s.parameter, s.r2);
        }
    }

    #[test]
    fn folds_never_mix_a_recording_into_its_own_training() {
        // Each recording's targets are a constant unique to it: a leak would predict it well.
        let mut data = planted(4);
        for (i, t) in data.targets.iter_mut().enumerate() {
            t[1] = (data.recording[i] as f64 * 0.37).fract();
        }
        for (i, f) in data.features.iter_mut().enumerate() {
            f[5] = data.recording[i] as f64;
        }
        let model = train(&data, 4, "test", &NAMES, "groups").unwrap();
        assert!(score(&model, "acceleration").r2 < 0.3);
    }

    #[test]
    fn model_files_round_trip_and_validate() {
        let model = train(&planted(5), 3, "test", &NAMES, "planted").unwrap();
        let bytes = model.to_json();
        assert_eq!(Model::from_json(&bytes, "test", &NAMES).unwrap(), model);
    }

    #[test]
    fn malformed_and_mismatched_model_files_are_refused_specifically() {
        let model = train(&planted(6), 3, "test", &NAMES, "planted").unwrap();
        let json = String::from_utf8(model.to_json()).unwrap();
        assert!(matches!(
            Model::from_json(b"{", "test", &NAMES),
            Err(ModelError::Malformed(_))
        ));
        let v2 = json.replace(SCHEMA, "expressgesture.model/2");
        assert!(matches!(
            Model::from_json(v2.as_bytes(), "test", &NAMES),
            Err(ModelError::Schema { .. })
        ));
        assert!(matches!(
            Model::from_json(json.as_bytes(), "eGeMAPSv02", &NAMES),
            Err(ModelError::FeatureSet { .. })
        ));
        let renamed = ["f0", "f1", "other", "f3", "f4", "f5"];
        assert_eq!(
            Model::from_json(json.as_bytes(), "test", &renamed),
            Err(ModelError::FeatureName {
                index: 2,
                expected: "other".into(),
                found: "f2".into()
            })
        );
        assert!(matches!(
            Model::from_json(json.as_bytes(), "test", &NAMES[..5]),
            Err(ModelError::FeatureCount { .. })
        ));
        let mut broken = model.clone();
        broken.parameters[3].weights.pop();
        assert!(matches!(
            Model::from_json(&broken.to_json(), "test", &NAMES),
            Err(ModelError::Parameter { index: 3, .. })
        ));
        let mut swapped = model.clone();
        swapped.parameters.swap(0, 1);
        assert!(matches!(
            Model::from_json(&swapped.to_json(), "test", &NAMES),
            Err(ModelError::Parameter { index: 0, .. })
        ));
        let mut no_stats = model;
        no_stats.std.clear();
        assert!(matches!(
            Model::from_json(&no_stats.to_json(), "test", &NAMES),
            Err(ModelError::Statistics { .. })
        ));
    }

    #[test]
    fn utterance_standardisation_makes_relative_emphasis_drive_the_output() {
        let model = Model {
            schema: SCHEMA.into(),
            kind: ModelKind::Prior,
            description: String::new(),
            feature_set: "test".into(),
            features: NAMES.iter().map(|s| (*s).into()).collect(),
            standardize: Standardize::Utterance,
            mean: vec![],
            std: vec![],
            parameters: PARAMETERS
                .iter()
                .map(|p| LinearModel {
                    parameter: (*p).into(),
                    intercept: 0.5,
                    weights: vec![0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
                })
                .collect(),
            training: None,
        };
        // The same relative pattern at two loudness scales gives the same predictions.
        let quiet: Vec<Vec<f64>> = [1.0, 2.0, 3.0]
            .iter()
            .map(|&x| vec![x, 0.0, 0.0, 0.0, 0.0, f64::NAN])
            .collect();
        let loud: Vec<Vec<f64>> = [10.0, 20.0, 30.0]
            .iter()
            .map(|&x| vec![x, 5.0, 5.0, 5.0, 5.0, 5.0])
            .collect();
        let a = model.predict(&quiet);
        let b = model.predict(&loud);
        for (x, y) in a.iter().zip(&b) {
            for p in 0..5 {
                assert!((x[p] - y[p]).abs() < 1e-12);
            }
        }
        assert!(a[0][0] < 0.5 && (a[1][0] - 0.5).abs() < 1e-12 && a[2][0] > 0.5);
        // One slot alone has no spread: every feature is average.
        assert_eq!(model.predict(&quiet[..1])[0], [0.5; 5]);
    }

    #[test]
    fn cholesky_solves_a_known_system() {
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let x = solve_spd(&mut a, vec![2.0, 1.0], 2);
        assert!((x[0] - 0.5).abs() < 1e-12 && x[1].abs() < 1e-12);
    }

    #[test]
    fn the_shipped_prior_is_exactly_the_documented_table() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/prior.json");
        let shipped: Model = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let names: Vec<&str> = shipped.features.iter().map(String::as_str).collect();
        assert_eq!(names.len(), 88);
        assert_eq!(shipped, prior("eGeMAPSv02", &names));
        // Every feature the table names exists in the set, so no weight is silently dropped.
        for (_, feature, _) in PRIOR_WEIGHTS {
            assert!(names.contains(&feature), "{feature}");
        }
    }
}
