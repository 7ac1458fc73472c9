//! The whole pipeline, audio bytes → Schedule + animation, as one call that the command line
//! and the HTTP service share (`docs/architecture.md` §1).
//!
//! [`GenerateRequest`] holds the tuning settings of §3 with their ranges; [`GestureService`] is
//! what a front end needs from the engine; [`PipelineError`] says what was wrong with a request
//! in terms a front end can map to its own status codes.

use crate::audio::AudioError;
use crate::matching::MatchMode;

/// The tuning settings of one request (`docs/architecture.md` §3), with the documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateRequest {
    /// Minimum pitch-peak prominence, Hz (≥ 0).
    pub peak_prominence: f64,
    /// Minimum distance between pitch peaks, s (0.1–10).
    pub peak_min_distance_s: f64,
    /// Rank or distance matching.
    pub match_mode: MatchMode,
    /// Only strokes of this speaker, when set.
    pub speaker: Option<String>,
    /// Multipliers of the predictions before search (0–10), in the parameters' order.
    pub scale: [f64; 5],
    /// Never reuse a stroke within the request.
    pub no_repeat: bool,
    /// Output frame rate (1–240); the database's when unset.
    pub fps: Option<f64>,
    /// Seed for alternative takes; the deterministic best choice when unset.
    pub seed: Option<u64>,
    /// Longest audio accepted, s.
    pub max_audio_s: f64,
}

impl Default for GenerateRequest {
    fn default() -> Self {
        Self {
            peak_prominence: 0.5,
            peak_min_distance_s: 1.1,
            match_mode: MatchMode::Rank,
            speaker: None,
            scale: [1.0; 5],
            no_repeat: false,
            fps: None,
            seed: None,
            max_audio_s: 600.0,
        }
    }
}

/// The names of the scale settings, in the parameters' order (`scale_velocity` …).
pub const SCALE_NAMES: [&str; 5] = [
    "scale_velocity",
    "scale_acceleration",
    "scale_size",
    "scale_swivel",
    "scale_hand_opening",
];

impl GenerateRequest {
    /// Checks every setting against its range.
    ///
    /// # Errors
    /// [`PipelineError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<(), PipelineError> {
        let check = |name: &'static str, value: f64, lo: f64, hi: f64| {
            if value.is_finite() && (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(PipelineError::InvalidParameter {
                    name,
                    message: format!("{name} must be between {lo} and {hi}, got {value}"),
                })
            }
        };
        check("peak_prominence", self.peak_prominence, 0.0, f64::MAX)?;
        check("peak_min_distance_s", self.peak_min_distance_s, 0.1, 10.0)?;
        for (name, &value) in SCALE_NAMES.iter().zip(&self.scale) {
            check(name, value, 0.0, 10.0)?;
        }
        if let Some(fps) = self.fps {
            check("fps", fps, 1.0, 240.0)?;
        }
        check("max_audio_s", self.max_audio_s, f64::MIN_POSITIVE, f64::MAX)?;
        Ok(())
    }
}

/// Why a request could not be served.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The audio could not be decoded or analysed.
    #[error(transparent)]
    Audio(#[from] AudioError),
    /// A tuning setting out of range.
    #[error("{message}")]
    InvalidParameter {
        /// The setting's name (as in the query string).
        name: &'static str,
        /// What was wrong and the allowed range.
        message: String,
    },
    /// `speaker` names no speaker of the database.
    #[error("unknown speaker {found:?}; the database has: {known}")]
    UnknownSpeaker {
        /// The name asked for.
        found: String,
        /// The speakers there are, comma-separated.
        known: String,
    },
    /// A failure inside the engine (never the request's fault).
    #[error("internal error: {0}")]
    Internal(String),
}

/// What a request produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// The Schedule JSON's content.
    pub schedule: crate::schedule::Schedule,
    /// The animation as BVH text, when it was asked for.
    pub bvh: Option<String>,
}

/// What a front end (the command line, the HTTP service) needs from the engine. The engine is
/// synchronous and CPU-bound: an async caller runs these on its worker pool.
pub trait GestureService: Send + Sync + 'static {
    /// Runs the whole pipeline on an audio file held in memory; renders the BVH only when
    /// `want_bvh`.
    ///
    /// # Errors
    /// [`PipelineError`] for bad audio, settings out of range or an unknown speaker.
    fn generate(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        want_bvh: bool,
    ) -> Result<Generated, PipelineError>;

    /// What `db inspect --json` prints for the serving database.
    fn database_json(&self) -> serde_json::Value;

    /// One stroke's entry (as in `db inspect --gestures`), if `id` exists.
    fn gesture_json(&self, id: u32) -> Option<serde_json::Value>;

    /// One stroke's motion as BVH text, if `id` exists.
    fn gesture_bvh(&self, id: u32) -> Option<String>;

    /// The model's metadata: kind, feature set, what it was trained on, cross-validation scores.
    fn model_json(&self) -> serde_json::Value;
}
