//! The whole pipeline, audio bytes → Schedule + animation, as one call that the command line
//! and the HTTP service share (`docs/architecture.md` §1).
//!
//! [`GenerateRequest`] holds the tuning settings of §3 with their ranges; [`GestureService`] is
//! what a front end needs from the engine; [`PipelineError`] says what was wrong with a request
//! in terms a front end can map to its own status codes.

use std::fmt::Write as _;
use std::path::Path;

use glam::DQuat;

use crate::audio::{ANALYSIS_RATE_HZ, AudioError, Clip, DecodeLimits};
use crate::db::{DbError, GestureDb};
use crate::gemaps::{Extractor, FeatureSet, SampleRange};
use crate::matching::{self, MatchMode, Matcher, Query, RankIndex, StrokeColumns, TransitionNeed};
use crate::model::{Model, ModelKind};
use crate::motion::{Motion, bvh, rotation};
use crate::params::Parameter;
use crate::pitch::{PitchSettings, PitchTracker};
use crate::schedule::{
    self, AudioInfo, DatabaseInfo, Match, ModelInfo, ParameterValues, Preparation, Schedule,
    ScheduledGesture, Settings, Warning,
};
use crate::synth::{self, Rig, StrokeTiming, Sway};
use crate::timing::{self, Interval, PeakSettings};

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
    /// Only strokes with one of these labels, when set (`labels=beat,palm_up`).
    pub labels: Option<Vec<String>>,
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
            labels: None,
            scale: [1.0; 5],
            no_repeat: false,
            fps: None,
            seed: None,
            max_audio_s: 600.0,
        }
    }
}

/// A `labels` list (`beat,palm_up`): comma-separated, each label trimmed and non-empty;
/// `None` for an empty list or an empty label.
pub fn parse_labels(list: &str) -> Option<Vec<String>> {
    let labels: Vec<String> = list.split(',').map(|l| l.trim().to_owned()).collect();
    labels.iter().all(|l| !l.is_empty()).then_some(labels)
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
    /// The settings as the Schedule reports them (`scale` only when a multiplier is not 1).
    pub fn schedule_settings(&self) -> Settings {
        Settings {
            match_mode: self.match_mode,
            peak_prominence: self.peak_prominence,
            peak_min_distance_s: self.peak_min_distance_s,
            no_repeat: self.no_repeat,
            speaker: self.speaker.clone(),
            labels: self.labels.clone(),
            seed: self.seed,
            scale: (self.scale != [1.0; 5])
                .then(|| ParameterValues::from_array(self.scale, &[true; 5])),
        }
    }

    /// Checks every setting against its range.
    ///
    /// # Errors
    /// [`PipelineError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<(), PipelineError> {
        // `hi` = f64::MAX: no upper bound but finiteness.
        let check = |name: &'static str, value: f64, lo: f64, hi: f64| {
            if value.is_finite() && (lo..=hi).contains(&value) {
                return Ok(());
            }
            let range = match (lo, hi) {
                (0.0, f64::MAX) => "a finite number ≥ 0".to_owned(),
                (_, f64::MAX) => "a finite number > 0".to_owned(),
                _ => format!("between {lo} and {hi}"),
            };
            Err(PipelineError::InvalidParameter {
                name,
                message: format!(
                    "{name} must be {range}, got {}",
                    crate::readable_number(value)
                ),
            })
        };
        check("peak_prominence", self.peak_prominence, 0.0, f64::MAX)?;
        check("peak_min_distance_s", self.peak_min_distance_s, 0.1, 10.0)?;
        for (name, &value) in SCALE_NAMES.iter().zip(&self.scale) {
            check(name, value, 0.0, 10.0)?;
        }
        if let Some(fps) = self.fps {
            check("fps", fps, MIN_FPS, MAX_FPS)?;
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
    /// `labels` names a label the database does not have.
    #[error("unknown label {found:?}; the database has: {known}")]
    UnknownLabel {
        /// The label asked for.
        found: String,
        /// The labels there are, comma-separated (`none` for a database without labels).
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

/// Why the engine could not start.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The database file is unreadable, corrupt or of another version.
    #[error("gesture database {path}: {source}")]
    Database {
        /// The file.
        path: String,
        /// What is wrong with it.
        #[source]
        source: DbError,
    },
    /// The model file is unreadable or does not fit the extractor.
    #[error("model {path}: {message}")]
    Model {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// The database lacks what synthesis needs: arms in the skeleton, a matching rest pose, or
    /// stroke motion for every gesture.
    #[error("gesture database {path}: {message}")]
    Unanimatable {
        /// The file.
        path: String,
        /// What is missing.
        message: String,
    },
}

/// The loaded engine: the gesture table (memory-mapped in production), the model, and every
/// stage planned once. Shared read-only between requests.
pub struct Engine<D: AsRef<[u8]>> {
    db: GestureDb<D>,
    db_id: String,
    model: Model,
    model_id: String,
    extractor: Extractor,
    tracker: PitchTracker,
    rig: Rig,
    /// The table's parameters on the rank grid, computed once.
    rank_index: RankIndex,
    /// Rotation channel axes of every node (empty for end sites and channel-less joints).
    rotation_axes: Vec<Vec<usize>>,
    known: [bool; 5],
}

impl<D: AsRef<[u8]>> std::fmt::Debug for Engine<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("db_id", &self.db_id)
            .field("model_id", &self.model_id)
            .finish_non_exhaustive()
    }
}

impl Engine<memmap2::Mmap> {
    /// Opens the database (memory map, full checksum verification) and the model file.
    ///
    /// # Errors
    /// [`LoadError`] naming the file and what is wrong with it.
    pub fn load(db_path: &Path, model_path: &Path) -> Result<Self, LoadError> {
        let db_error = |source| LoadError::Database {
            path: db_path.display().to_string(),
            source,
        };
        let db = crate::db::open_mmap(db_path).map_err(db_error)?;
        db.verify().map_err(db_error)?;
        let model_bytes = std::fs::read(model_path).map_err(|e| LoadError::Model {
            path: model_path.display().to_string(),
            message: format!("cannot read the file: {e}"),
        })?;
        let name = model_path.file_name().map_or_else(
            || model_path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Self::from_parts(db, &model_bytes, &name).map_err(|e| match e {
            LoadError::Model { message, .. } => LoadError::Model {
                path: model_path.display().to_string(),
                message,
            },
            LoadError::Unanimatable { message, .. } => LoadError::Unanimatable {
                path: db_path.display().to_string(),
                message,
            },
            other => other,
        })
    }
}

impl<D: AsRef<[u8]>> Engine<D> {
    /// An engine over an opened table and a model file's bytes (`model_name` names it in the
    /// Schedule).
    ///
    /// # Errors
    /// [`LoadError`] when the model does not fit the extractor or the database cannot be
    /// animated.
    pub fn from_parts(
        db: GestureDb<D>,
        model_bytes: &[u8],
        model_name: &str,
    ) -> Result<Self, LoadError> {
        let model_error = |message: String| LoadError::Model {
            path: model_name.to_owned(),
            message,
        };
        let set_name = serde_json::from_slice::<serde_json::Value>(model_bytes)
            .ok()
            .and_then(|v| {
                v.get("feature_set")
                    .and_then(|s| s.as_str())
                    .map(str::to_owned)
            })
            .unwrap_or_default();
        let set: FeatureSet = set_name
            .parse()
            .map_err(|e: crate::gemaps::GemapsError| model_error(e.to_string()))?;
        let model = Model::from_json(model_bytes, set.opensmile_name(), set.names())
            .map_err(|e| model_error(e.to_string()))?;
        let model_id = format!("{model_name} {}", sha256_id(model_bytes));
        let unanimatable = |message| LoadError::Unanimatable {
            path: String::new(),
            message,
        };
        let (rig, rotation_axes) = rig_of(db.meta()).map_err(unanimatable)?;
        // A table stored without motion (as the benchmarks build) can be searched, not animated.
        for id in 0..db.len() {
            let frames = db
                .stroke_motion(id)
                .map_err(|e| unanimatable(e.to_string()))?
                .stroke_frames();
            if frames == 0 {
                return Err(unanimatable(format!(
                    "gesture {id} stores no stroke motion, so it cannot be animated"
                )));
            }
        }
        let known = std::array::from_fn(|p| db.meta().parameters.get(p).is_some_and(|i| i.known));
        let rank_index = RankIndex::new(&columns_of(&db));
        Ok(Self {
            rank_index,
            db_id: db.content_id(),
            db,
            model,
            model_id,
            extractor: Extractor::new(set),
            tracker: PitchTracker::new(ANALYSIS_RATE_HZ, PitchSettings::default())
                .map_err(|e| model_error(format!("pitch tracker: {e}")))?,
            rig,
            rotation_axes,
            known,
        })
    }

    /// The gesture table.
    pub fn database(&self) -> &GestureDb<D> {
        &self.db
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The whole pipeline on a decoded clip: the Schedule and the animation.
    ///
    /// # Errors
    /// [`PipelineError`] for settings out of range or an unknown speaker.
    pub fn run(
        &self,
        clip: &Clip,
        request: &GenerateRequest,
    ) -> Result<(Schedule, Motion), PipelineError> {
        request.validate()?;
        let meta = self.db.meta();
        let speaker = match &request.speaker {
            None => None,
            Some(name) => Some(
                meta.speakers
                    .iter()
                    .position(|s| s == name)
                    .map(|i| i as u32)
                    .ok_or_else(|| PipelineError::UnknownSpeaker {
                        found: name.clone(),
                        known: meta.speakers.join(", "),
                    })?,
            ),
        };
        let labels = match &request.labels {
            None => None,
            Some(wanted) => {
                let mut allowed = vec![false; meta.labels.len()];
                for name in wanted {
                    let id = meta.labels.iter().position(|l| l == name).ok_or_else(|| {
                        PipelineError::UnknownLabel {
                            found: name.clone(),
                            known: if meta.labels.is_empty() {
                                "none".to_owned()
                            } else {
                                meta.labels.join(", ")
                            },
                        }
                    })?;
                    allowed[id] = true;
                }
                Some(allowed)
            }
        };
        let duration_s = clip.duration_s();
        // The database's rate by default, within the range a request may ask for.
        let fps = request
            .fps
            .unwrap_or_else(|| snap_fps(meta.fps).clamp(MIN_FPS, MAX_FPS));
        let mut warnings = Vec::new();

        // Timing: pitch peaks → slots. The clip's GeMAPS frame analysis does not depend on the
        // slots, so it runs alongside the pitch tracking.
        let (tracker, extractor) = (&self.tracker, &self.extractor);
        let (track, frames) = rayon::join(
            || tracker.track(clip.samples()),
            || extractor.clip_frames(clip.samples()),
        );
        let peaks = PeakSettings {
            prominence_hz: request.peak_prominence,
            min_distance_s: request.peak_min_distance_s,
        };
        let timing = timing::slots(&track, duration_s, &peaks).map_err(|e| {
            PipelineError::InvalidParameter {
                name: "peak_min_distance_s",
                message: e.to_string(),
            }
        })?;
        if timing.slots.is_empty() {
            warnings.push(Warning {
                code: "no_pitch_peaks",
                message: "no pitch peaks were found (silence, noise or unvoiced audio): the \
                          animation is idle motion only"
                    .to_owned(),
            });
        }

        // Features of every slot's window, then the model's predictions. The windows start on
        // the 10 ms frame grid so that overlapping windows share their frame analysis
        // (architecture.md §1); the Schedule reports the window as analysed.
        let windows: Vec<SampleRange> = timing
            .slots
            .iter()
            .map(|s| {
                SampleRange::clipped(s.window.start_s, s.window.end_s, clip.samples().len())
                    .on_frame_grid()
            })
            .collect();
        let features = self
            .extractor
            .extract_segments_with(&frames, clip.samples(), &windows);
        drop(frames);
        let predictions = self.model.predict(&features);

        // Matching, slot by slot: each choice depends on where the previous stroke ended.
        let columns = self.columns();
        let mut matcher = Matcher::new(self.db.len());
        let mut used = vec![false; self.db.len()];
        let mut candidates = Vec::with_capacity(matching::CANDIDATES);
        let mut chosen: Vec<ChosenStroke> = Vec::with_capacity(timing.slots.len());
        let rest_wrists = meta.rest_pose.wrists_m;
        for (k, slot) in timing.slots.iter().enumerate() {
            let previous = chosen.last();
            let room = timing::stroke_room(
                slot.pitch_peak_s,
                previous.map(|c| c.stroke.end_s),
                slot.next_peak_s,
                duration_s,
            );
            let max_duration_s =
                timing::max_stroke_s(slot.window_length_s, slot.pitch_peak_s, room);
            let target: [f64; 5] =
                std::array::from_fn(|p| (predictions[k][p] * request.scale[p]).clamp(0.0, 1.0));
            let query = Query {
                target,
                max_duration_s,
                speaker,
                labels: labels.as_deref(),
                used: &used,
                no_repeat: request.no_repeat,
                mode: request.match_mode,
            };
            matcher.candidates(&columns, &self.rank_index, &query, &mut candidates);
            if candidates.is_empty() {
                warnings.push(Warning {
                    code: "slot_dropped",
                    message: format!(
                        "no stroke fits the slot at {:.2} s (at most {:.2} s of room)",
                        slot.pitch_peak_s, max_duration_s
                    ),
                });
                continue;
            }
            let from = previous.map_or(rest_wrists, |c| self.end_wrists(c.gesture));
            let needs: Vec<TransitionNeed> = candidates
                .iter()
                .map(|c| {
                    let stroke = timing::place_stroke(
                        slot.pitch_peak_s,
                        f64::from(columns.duration_s[c.gesture as usize]),
                    );
                    let available = match previous {
                        Some(p) => stroke.start_s - p.stroke.end_s,
                        None => stroke.start_s.min(FIRST_PREPARATION_S),
                    };
                    TransitionNeed {
                        speed_m_s: matching::transition_speed(
                            &from,
                            &self.start_wrists(c.gesture),
                            available,
                        ),
                    }
                })
                .collect();
            let seed = request
                .seed
                .map(|s| s ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let Some(choice) = matching::choose(&needs, meta.v_max_m_s, seed) else {
                continue;
            };
            let candidate = candidates[choice.index];
            used[candidate.gesture as usize] = true;
            chosen.push(ChosenStroke {
                slot: k,
                gesture: candidate.gesture,
                score: candidate.score,
                candidates_considered: candidates.len(),
                target,
                stroke: timing::place_stroke(
                    slot.pitch_peak_s,
                    f64::from(columns.duration_s[candidate.gesture as usize]),
                ),
            });
        }

        // Synthesis: phases at stroke speed, then every frame.
        let timings: Vec<StrokeTiming> = chosen
            .iter()
            .map(|c| StrokeTiming {
                stroke: c.stroke,
                from_rest_m: farthest(&rest_wrists, &self.start_wrists(c.gesture)),
                to_rest_m: farthest(&self.end_wrists(c.gesture), &rest_wrists),
                speed_m_s: f64::from(self.db.raw(Parameter::Velocity)[c.gesture as usize]),
            })
            .collect();
        let phases = synth::plan_phases(&timings, duration_s);
        let strokes: Vec<synth::StrokeMotion> = chosen
            .iter()
            .map(|c| self.stroke_motion(c.gesture))
            .collect::<Result<_, _>>()?;
        let frames = ((duration_s * fps).round() as usize).max(1);
        let sway = Sway {
            seed: request.seed.unwrap_or(0),
            ..Sway::default()
        };
        let poses = synth::synthesize(&self.rig, &strokes, &phases, fps, frames, &sway);
        let motion = self.to_motion(&poses, fps)?;

        let gestures = chosen
            .iter()
            .zip(&phases)
            .enumerate()
            .map(|(index, (c, phase))| {
                let slot = &timing.slots[c.slot];
                let window = Interval {
                    start_s: windows[c.slot].start as f64 / f64::from(ANALYSIS_RATE_HZ),
                    end_s: slot.window.end_s,
                };
                self.scheduled(index, c, phase, slot, window)
            })
            .collect::<Result<_, _>>()?;
        let schedule = Schedule {
            schema: schedule::SCHEMA,
            audio: AudioInfo {
                duration_s,
                sample_rate_hz: clip.source_rate_hz(),
                analysis_rate_hz: ANALYSIS_RATE_HZ,
            },
            fps,
            database: DatabaseInfo {
                id: self.db_id.clone(),
                gestures: self.db.len(),
                parameters: meta
                    .known_parameters()
                    .iter()
                    .map(|s| (*s).to_owned())
                    .collect(),
                license: meta.license.clone(),
            },
            model: ModelInfo {
                id: self.model_id.clone(),
                kind: model_kind(&self.model).to_owned(),
            },
            settings: request.schedule_settings(),
            gestures,
            warnings,
        };
        Ok((schedule, motion))
    }

    /// The matching columns, borrowed from the table.
    fn columns(&self) -> StrokeColumns<'_> {
        columns_of(&self.db)
    }

    fn start_wrists(&self, gesture: u32) -> [[f64; 3]; 2] {
        wrists_f64(self.db.wrists(gesture as usize)[0])
    }

    fn end_wrists(&self, gesture: u32) -> [[f64; 3]; 2] {
        wrists_f64(self.db.wrists(gesture as usize)[1])
    }

    /// A stroke's animated joints as quaternions, stroke frames only.
    fn stroke_motion(&self, gesture: u32) -> Result<synth::StrokeMotion, PipelineError> {
        let stored = self
            .db
            .stroke_motion(gesture as usize)
            .map_err(|e| PipelineError::Internal(e.to_string()))?;
        let skeleton = self.db.skeleton();
        let frames = (stored.lead..stored.frames() - stored.trail)
            .map(|f| {
                let values = stored.frame(f);
                self.rig
                    .arm_joints
                    .iter()
                    .map(|&j| {
                        let first = skeleton.first_channel(j);
                        joint_rotation(&skeleton.joints()[j].channels, |c| {
                            f64::from(values[first + c])
                        })
                    })
                    .collect()
            })
            .collect();
        Ok(synth::StrokeMotion {
            fps: self.db.meta().fps,
            frames,
        })
    }

    /// Channel values from per-joint rotations; positions from the rest pose.
    fn to_motion(&self, poses: &[DQuat], fps: f64) -> Result<Motion, PipelineError> {
        let skeleton = self.db.skeleton();
        let rest = &self.db.meta().rest_pose.values;
        let channels = skeleton.channel_count();
        let joints = self.rig.rest.len();
        let mut values = Vec::with_capacity(poses.len() / joints * channels);
        for pose in poses.chunks_exact(joints) {
            let start = values.len();
            values.extend_from_slice(rest);
            let frame = &mut values[start..start + channels];
            for (j, axes) in self.rotation_axes.iter().enumerate() {
                if axes.len() != 3 {
                    continue;
                }
                let euler = rotation::to_euler([axes[0], axes[1], axes[2]], &mat3_of(pose[j]));
                let joint = &skeleton.joints()[j];
                let first = skeleton.first_channel(j);
                let mut r = 0;
                for (c, channel) in joint.channels.iter().enumerate() {
                    if channel.is_rotation() {
                        frame[first + c] = euler[r];
                        r += 1;
                    }
                }
            }
        }
        Motion::new(skeleton.clone(), 1.0 / fps, values)
            .map_err(|e| PipelineError::Internal(e.to_string()))
    }

    fn scheduled(
        &self,
        index: usize,
        c: &ChosenStroke,
        phase: &synth::Phases,
        slot: &timing::GestureSlot,
        window: Interval,
    ) -> Result<ScheduledGesture, PipelineError> {
        let entry = self
            .db
            .gesture(c.gesture as usize)
            .map_err(|e| PipelineError::Internal(e.to_string()))?;
        Ok(ScheduledGesture {
            index,
            pitch_peak_s: slot.pitch_peak_s,
            window,
            preparation: Preparation {
                start_s: phase.preparation.start_s.max(0.0),
                end_s: phase.preparation.end_s,
                from: phase.from,
            },
            stroke: phase.stroke,
            retraction: phase.retraction,
            predicted: ParameterValues::from_array(c.target, &self.known),
            matched: Match {
                gesture_id: c.gesture,
                source: entry.source,
                speaker: entry.speaker,
                label: entry.label,
                hand: entry.hand,
                params: entry.normalized,
                raw: entry.raw,
                score: c.score,
                candidates_considered: c.candidates_considered,
            },
        })
    }
}

/// The matching columns of a table, borrowed in place.
fn columns_of<D: AsRef<[u8]>>(db: &GestureDb<D>) -> StrokeColumns<'_> {
    StrokeColumns {
        normalized: std::array::from_fn(|p| db.normalized(Parameter::ALL[p])),
        duration_s: db.durations_s(),
        speaker: db.speaker_ids(),
        label: db.label_ids(),
    }
}

/// Time a first preparation may take at most when computing its transition speed, s.
const FIRST_PREPARATION_S: f64 = 1.0;

/// A slot's chosen stroke.
#[derive(Debug, Clone, Copy)]
struct ChosenStroke {
    slot: usize,
    gesture: u32,
    score: f64,
    candidates_considered: usize,
    target: [f64; 5],
    stroke: Interval,
}

/// A rate within 0.01 % of a whole number is that number: BVH frame times are printed to a few
/// digits (`0.0333333`), which should still mean 30 fps.
/// The output frame rates a request may ask for, frames per second.
const MIN_FPS: f64 = 1.0;
const MAX_FPS: f64 = 240.0;

fn snap_fps(fps: f64) -> f64 {
    let whole = fps.round();
    if (fps - whole).abs() < 1e-4 * whole {
        whole
    } else {
        fps
    }
}

fn model_kind(model: &Model) -> &'static str {
    match model.kind {
        ModelKind::Prior => "prior",
        ModelKind::Trained => "trained",
    }
}

fn sha256_id(bytes: &[u8]) -> String {
    use sha2::Digest;
    let digest = sha2::Sha256::digest(bytes);
    let mut id = String::from("sha256:");
    for b in digest.iter() {
        let _ = write!(id, "{b:02x}");
    }
    id
}

fn wrists_f64(w: [[f32; 3]; 2]) -> [[f64; 3]; 2] {
    w.map(|p| p.map(f64::from))
}

/// The larger of the two wrists' distances.
fn farthest(a: &[[f64; 3]; 2], b: &[[f64; 3]; 2]) -> f64 {
    let d = |x: &[f64; 3], y: &[f64; 3]| rotation::norm(&rotation::sub(x, y));
    d(&a[0], &b[0]).max(d(&a[1], &b[1]))
}

/// A joint's local rotation from its rotation channels, composed in listed order.
fn joint_rotation(channels: &[crate::motion::Channel], value: impl Fn(usize) -> f64) -> DQuat {
    channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_rotation())
        .fold(DQuat::IDENTITY, |q, (i, c)| {
            let angle = value(i).to_radians();
            q * match c.axis() {
                0 => DQuat::from_rotation_x(angle),
                1 => DQuat::from_rotation_y(angle),
                _ => DQuat::from_rotation_z(angle),
            }
        })
}

/// The row-major matrix of a unit quaternion (column-vector convention, as `motion::rotation`).
fn mat3_of(q: DQuat) -> rotation::Mat3 {
    let m = glam::DMat3::from_quat(q);
    std::array::from_fn(|i| std::array::from_fn(|j| m.col(j)[i]))
}

/// The synthesis rig of a stored skeleton: rest rotations, the arm chains (from the clavicle or
/// shoulder down), and the torso/head joints that sway.
fn rig_of(meta: &crate::db::Metadata) -> Result<(Rig, Vec<Vec<usize>>), String> {
    let skeleton = &meta.skeleton;
    let joints = skeleton.joints();
    let rest_values = &meta.rest_pose.values;
    if rest_values.len() != skeleton.channel_count() {
        return Err(format!(
            "the rest pose has {} values for {} channels",
            rest_values.len(),
            skeleton.channel_count()
        ));
    }
    let rest: Vec<DQuat> = (0..joints.len())
        .map(|j| {
            let first = skeleton.first_channel(j);
            joint_rotation(&joints[j].channels, |c| rest_values[first + c])
        })
        .collect();
    let rotation_axes: Vec<Vec<usize>> = joints
        .iter()
        .map(|j| {
            j.channels
                .iter()
                .filter(|c| c.is_rotation())
                .map(|c| c.axis())
                .collect()
        })
        .collect();
    let is_below = |mut j: usize, top: usize| loop {
        if j == top {
            return true;
        }
        match joints[j].parent {
            Some(p) => j = p,
            None => return false,
        }
    };
    let tops: Vec<usize> = [&meta.roles.left, &meta.roles.right]
        .iter()
        .map(|arm| arm.clavicle.unwrap_or(arm.shoulder))
        .collect();
    let arm_joints: Vec<usize> = (0..joints.len())
        .filter(|&j| !joints[j].end_site && rotation_axes[j].len() == 3)
        .filter(|&j| tops.iter().any(|&t| is_below(j, t)))
        .collect();
    if arm_joints.is_empty() {
        return Err("no rotating arm joints below the clavicles/shoulders".to_owned());
    }
    let sway_joints: Vec<usize> = (1..joints.len())
        .filter(|&j| !joints[j].end_site && rotation_axes[j].len() == 3 && !arm_joints.contains(&j))
        .filter(|&j| {
            let name = joints[j].name.to_ascii_lowercase();
            ["spine", "chest", "neck", "head"]
                .iter()
                .any(|k| name.contains(k))
        })
        .collect();
    Ok((
        Rig {
            rest,
            arm_joints,
            sway_joints,
        },
        rotation_axes,
    ))
}

impl GestureService for Engine<memmap2::Mmap> {
    fn generate(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        want_bvh: bool,
    ) -> Result<Generated, PipelineError> {
        // Settings first, so a bad parameter is reported before the audio is decoded.
        request.validate()?;
        let clip = crate::audio::decode(
            audio,
            &DecodeLimits {
                max_duration_s: request.max_audio_s,
            },
        )?;
        let (schedule, motion) = self.run(&clip, request)?;
        let bvh = if want_bvh {
            Some(bvh::write(&motion).map_err(|e| PipelineError::Internal(e.to_string()))?)
        } else {
            None
        };
        Ok(Generated { schedule, bvh })
    }

    fn database_json(&self) -> serde_json::Value {
        serde_json::to_value(crate::db::Description {
            id: self.db_id.clone(),
            summary: self.db.summary(),
        })
        .unwrap_or_default()
    }

    fn gesture_json(&self, id: u32) -> Option<serde_json::Value> {
        let entry = self.db.gesture(id as usize).ok()?;
        serde_json::to_value(entry).ok()
    }

    fn gesture_bvh(&self, id: u32) -> Option<String> {
        let motion = self.db.stroke_as_motion(id as usize, false).ok()?;
        bvh::write(&motion).ok()
    }

    fn model_json(&self) -> serde_json::Value {
        serde_json::json!({
            "id": self.model_id,
            "kind": model_kind(&self.model),
            "description": self.model.description,
            "feature_set": self.model.feature_set,
            "features": self.model.features.len(),
            "standardize": self.model.standardize,
            "training": self.model.training,
        })
    }
}
