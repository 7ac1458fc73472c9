//! The whole pipeline, audio bytes → Schedule + animation, as one call that the command line
//! and the HTTP service share (`docs/architecture.md` §1).
//!
//! [`GenerateRequest`] holds the tuning settings of §3, checked against [`tuning`]'s table; [`GestureService`] is
//! what a front end needs from the engine; [`PipelineError`] says what was wrong with a request
//! in terms a front end can map to its own status codes.

use tracing::info_span;

use crate::audio::{ANALYSIS_RATE_HZ, AudioError, Clip, DecodeLimits};
use crate::builtin::{self, Source};
use crate::db::{DbError, GestureDb, TableBytes};
use crate::digest::sha256_id;
use crate::gemaps::{ClipFrames, Extractor, FeatureSet, SampleRange};
use crate::lanes::{LaneSizes, Lanes};
use crate::matching::{self, MatchMode, PlanSettings, RankIndex, StrokeColumns, Table};
use crate::model::{Model, ModelKind};
use crate::motion::character::Character;
use crate::motion::retarget::{self, Retarget};
use crate::motion::{BodySpace, JointMap, Motion, Unit, UpAxis, bvh, rig};
use crate::params::Parameter;
use crate::pitch::{PitchSettings, PitchTracker};
use crate::schedule::{
    self, AudioInfo, DatabaseInfo, Header, ModelInfo, ParameterValues, Schedule, Settings, Warning,
};
use crate::synth::{Animator, SynthError};
use crate::timing::{self, GestureSlot, Interval, PeakSettings};
use crate::tuning;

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
    /// The defaults of the [`tuning`] table.
    fn default() -> Self {
        Self {
            peak_prominence: tuning::PEAK_PROMINENCE.default_number(),
            peak_min_distance_s: tuning::PEAK_MIN_DISTANCE_S.default_number(),
            match_mode: MatchMode::default(),
            speaker: None,
            labels: None,
            scale: tuning::SCALES.map(|p| p.default_number()),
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
    tuning::SCALES[0].name,
    tuning::SCALES[1].name,
    tuning::SCALES[2].name,
    tuning::SCALES[3].name,
    tuning::SCALES[4].name,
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

    /// The matching settings, with the speaker resolved to its id and the labels to a mask of
    /// label ids.
    pub fn plan_settings<'a>(
        &self,
        speaker: Option<u32>,
        labels: Option<&'a [bool]>,
    ) -> PlanSettings<'a> {
        PlanSettings {
            mode: self.match_mode,
            speaker,
            labels,
            scale: self.scale,
            no_repeat: self.no_repeat,
            seed: self.seed,
        }
    }

    /// Checks every setting against its range.
    ///
    /// # Errors
    /// [`PipelineError::InvalidParameter`] naming the first setting out of range.
    pub fn validate(&self) -> Result<(), PipelineError> {
        tuning::PEAK_PROMINENCE.check(self.peak_prominence)?;
        tuning::PEAK_MIN_DISTANCE_S.check(self.peak_min_distance_s)?;
        for (param, &value) in tuning::SCALES.iter().zip(&self.scale) {
            param.check(value)?;
        }
        if let Some(fps) = self.fps {
            tuning::FPS.check(fps)?;
        }
        // A server limit (`--max-audio-s`), not a tuning parameter.
        if !(self.max_audio_s.is_finite() && self.max_audio_s > 0.0) {
            return Err(PipelineError::InvalidParameter {
                name: "max_audio_s",
                message: format!(
                    "max_audio_s must be a finite number > 0, got {}",
                    crate::readable_number(self.max_audio_s)
                ),
            });
        }
        Ok(())
    }
}

impl From<tuning::Invalid> for PipelineError {
    fn from(e: tuning::Invalid) -> Self {
        Self::InvalidParameter {
            name: e.name,
            message: e.to_string(),
        }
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
    /// A failure inside the engine (never the request's fault); the cause is kept for the log.
    #[error("internal error: {context}")]
    Internal {
        /// What the engine was doing.
        context: &'static str,
        /// Why it failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl PipelineError {
    /// Wraps an engine failure with what the engine was doing, keeping it as the source.
    pub fn internal<E: std::error::Error + Send + Sync + 'static>(
        context: &'static str,
    ) -> impl FnOnce(E) -> Self {
        move |source| Self::Internal {
            context,
            source: Box::new(source),
        }
    }
}

impl From<SynthError> for PipelineError {
    fn from(e: SynthError) -> Self {
        Self::internal("synthesis")(e)
    }
}

/// An animation file format (`docs/architecture.md` §3–§4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnimationFormat {
    /// BVH text in the common output layout.
    Bvh,
    /// glTF 2.0 binary: skeleton, skin, mannequin mesh, animation, the Schedule in
    /// `asset.extras`.
    Glb,
}

impl AnimationFormat {
    /// The format a file name asks for: `.glb` (any case) is GLB, everything else BVH.
    pub fn for_path(path: &std::path::Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("glb") => Self::Glb,
            _ => Self::Bvh,
        }
    }
}

/// What a request produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// The Schedule JSON's content.
    pub schedule: crate::schedule::Schedule,
    /// The animation file (BVH text or GLB bytes), when one was asked for.
    pub animation: Option<Vec<u8>>,
}

/// What a front end (the command line, the HTTP service) needs from the engine. The engine is
/// synchronous and CPU-bound: an async caller runs these on its worker pool.
pub trait GestureService: Send + Sync + 'static {
    /// Runs the whole pipeline on an audio file held in memory; renders an animation file only
    /// when `animation` names a format.
    ///
    /// # Errors
    /// [`PipelineError`] for bad audio, settings out of range or an unknown speaker.
    fn generate(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        animation: Option<AnimationFormat>,
    ) -> Result<Generated, PipelineError>;

    /// As [`generate`](Self::generate) with a BVH answer, the animation written on
    /// `character`'s skeleton (its hierarchy, names, offsets and channel order) instead of the
    /// standard rig.
    ///
    /// # Errors
    /// As [`generate`](Self::generate).
    fn generate_on_character(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        character: &Character,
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
    /// The operating system refused the engine's threads.
    #[error("cannot start the engine's threads: {source}")]
    Threads {
        /// Why.
        #[source]
        source: rayon::ThreadPoolBuildError,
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
    model: Model,
    extractor: Extractor,
    tracker: PitchTracker,
    animator: Animator,
    /// From the database's skeleton onto the standard rig, planned at load; `None` when the
    /// database is on the standard rig already.
    onto_standard_rig: Option<Retarget>,
    /// The table's parameters on the rank grid, computed once.
    rank_index: RankIndex,
    /// Each stroke's wrists at its first and last frame, widened once.
    wrists_m: Vec<[[[f64; 3]; 2]; 2]>,
    /// What every Schedule says about the database and the model.
    database_info: DatabaseInfo,
    model_info: ModelInfo,
    /// Where every call runs: one lane per concurrent call, a bounded number of threads each.
    lanes: Lanes,
}

impl<D: AsRef<[u8]>> std::fmt::Debug for Engine<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("db_id", &self.database_info.id)
            .field("model_id", &self.model_info.id)
            .finish_non_exhaustive()
    }
}

impl Engine<TableBytes> {
    /// Opens the database (a file through a memory map, fully verified; or the built-in one,
    /// verified and hashed when the binary was built) and the model.
    ///
    /// # Errors
    /// [`LoadError`] naming the file (or `@builtin`) and what is wrong with it.
    pub fn load(db: impl Into<Source>, model: impl Into<Source>) -> Result<Self, LoadError> {
        let (db_source, model_source) = (db.into(), model.into());
        let db_error = |source| LoadError::Database {
            path: db_source.to_string(),
            source,
        };
        let db = crate::db::open_source(&db_source).map_err(db_error)?;
        // The built-in table is part of the executable: checking and hashing its 36 MB again at
        // every start would cost a tenth of a `generate` run (`builtin`'s tests check it once).
        let db_id = match &db_source {
            Source::BuiltIn => builtin::DATABASE_ID.to_owned(),
            Source::File(_) => {
                db.verify().map_err(db_error)?;
                db.content_id()
            }
        };
        let model_file;
        let (model_bytes, name): (&[u8], String) = match &model_source {
            Source::BuiltIn => (
                builtin::model_bytes(),
                builtin::model_file_name().to_owned(),
            ),
            Source::File(path) => {
                model_file = std::fs::read(path).map_err(|e| LoadError::Model {
                    path: path.display().to_string(),
                    message: format!("cannot read the file: {e}"),
                })?;
                let name = path.file_name().map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                (&model_file, name)
            }
        };
        Self::assemble(db, db_id, model_bytes, &name).map_err(|e| match e {
            LoadError::Model { message, .. } => LoadError::Model {
                path: model_source.to_string(),
                message,
            },
            LoadError::Unanimatable { message, .. } => LoadError::Unanimatable {
                path: db_source.to_string(),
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
        let db_id = db.content_id();
        Self::assemble(db, db_id, model_bytes, model_name)
    }

    /// [`from_parts`](Self::from_parts) with the database's content id already known.
    fn assemble(
        db: GestureDb<D>,
        db_id: String,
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
        let animator = Animator::new(db.meta()).map_err(unanimatable)?;
        let onto_standard_rig = plan_onto_standard_rig(db.meta())
            .map_err(|e| unanimatable(format!("cannot retarget onto the standard rig: {e}")))?;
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
        let database_info = DatabaseInfo {
            id: db_id,
            gestures: db.len(),
            parameters: db
                .meta()
                .known_parameters()
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            license: db.meta().license.clone(),
        };
        let model_info = ModelInfo {
            id: model_id,
            kind: model_kind(&model).to_owned(),
        };
        Ok(Self {
            rank_index: RankIndex::new(&columns_of(&db)),
            wrists_m: (0..db.len())
                .map(|g| db.wrists(g).map(|ends| ends.map(|w| w.map(f64::from))))
                .collect(),
            database_info,
            model_info,
            db,
            model,
            extractor: Extractor::new(set),
            tracker: PitchTracker::new(ANALYSIS_RATE_HZ, PitchSettings::default())
                .map_err(|e| model_error(format!("pitch tracker: {e}")))?,
            animator,
            onto_standard_rig,
            lanes: Lanes::new(LaneSizes::all_cores())
                .map_err(|source| LoadError::Threads { source })?,
        })
    }

    /// The same engine on `sizes` of lanes: `lanes` calls at once, `threads_per_lane` threads
    /// each (by default one lane over every core).
    ///
    /// # Errors
    /// [`LoadError::Threads`] when the threads cannot be started.
    pub fn with_lanes(self, sizes: LaneSizes) -> Result<Self, LoadError> {
        let lanes = Lanes::new(sizes).map_err(|source| LoadError::Threads { source })?;
        Ok(Self { lanes, ..self })
    }

    /// The lanes calls run on.
    pub fn lane_sizes(&self) -> LaneSizes {
        self.lanes.sizes()
    }

    /// The gesture table.
    pub fn database(&self) -> &GestureDb<D> {
        &self.db
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The whole pipeline on a decoded clip: the Schedule and the animation. Each stage runs in
    /// its own `tracing` span.
    ///
    /// # Errors
    /// [`PipelineError`] for settings out of range or an unknown speaker.
    pub fn run(
        &self,
        clip: &Clip,
        request: &GenerateRequest,
    ) -> Result<(Schedule, Motion), PipelineError>
    where
        D: Sync,
    {
        // Every stage's parallel work stays on one of the engine's lanes.
        if !Lanes::on_a_lane() {
            return self.lanes.run(|| self.run(clip, request));
        }
        request.validate()?;
        let speaker = self.speaker_id(request.speaker.as_deref())?;
        let labels = self.label_mask(request.labels.as_deref())?;
        let duration_s = clip.duration_s();
        // The database's rate by default, within the range a request may ask for.
        let fps = request.fps.unwrap_or_else(|| snap_fps(self.db.meta().fps));

        let (track, frames) = info_span!("pitch_and_frames").in_scope(|| self.analyse(clip));
        let timing = info_span!("timing").in_scope(|| slots(&track, duration_s, request))?;
        let windows = feature_windows(&timing.slots, clip.samples().len());
        let features = info_span!("features").in_scope(|| {
            self.extractor
                .extract_segments_with(&frames, clip.samples(), &windows)
        });
        drop(frames);
        let predictions = info_span!("prediction").in_scope(|| self.model.predict(&features));
        let table = self.table();
        let settings = request.plan_settings(speaker, labels.as_deref());
        let plan = info_span!("matching").in_scope(|| {
            matching::plan(&table, &timing.slots, &predictions, duration_s, &settings)
        });
        let (phases, motion) = info_span!("synthesis").in_scope(|| {
            let seed = request.seed.unwrap_or(0);
            (self.animator).animate(&self.db, &table, &plan.strokes, duration_s, fps, seed)
        })?;
        let motion = info_span!("retarget").in_scope(|| self.on_standard_rig(motion))?;
        let header = self.header(clip, fps, request);
        let analysed = analysed_windows(&timing.slots, &windows);
        let warnings = timing.slots.is_empty().then(Warning::no_pitch_peaks);
        let schedule = info_span!("schedule").in_scope(|| {
            schedule::assemble(
                header,
                &self.db,
                &timing.slots,
                &analysed,
                &plan,
                &phases,
                warnings.into_iter().collect(),
            )
        });
        Ok((
            schedule.map_err(PipelineError::internal("schedule"))?,
            motion,
        ))
    }

    /// The audio decoded and run, then its animation written by `write`: all of it on one lane
    /// (both [`GestureService`] calls, which differ only in the writer).
    fn generate_then(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        write: impl FnOnce(&Motion, &Schedule) -> Result<Option<Vec<u8>>, PipelineError> + Send,
    ) -> Result<Generated, PipelineError>
    where
        D: Sync,
    {
        self.lanes.run(|| {
            let (schedule, motion) = self.decode_and_run(audio, request)?;
            let animation = write(&motion, &schedule)?;
            Ok(Generated {
                schedule,
                animation,
            })
        })
    }

    /// The clip's pitch track and its GeMAPS frame analysis, side by side: the frames do not
    /// depend on the slots the pitch peaks give.
    fn analyse(&self, clip: &Clip) -> (crate::pitch::PitchTrack, ClipFrames)
    where
        D: Sync,
    {
        rayon::join(
            || self.tracker.track(clip.samples()),
            || self.extractor.clip_frames(clip.samples()),
        )
    }

    /// The request's settings checked, the audio decoded, then [`run`](Self::run).
    fn decode_and_run(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
    ) -> Result<(Schedule, Motion), PipelineError>
    where
        D: Sync,
    {
        // Settings first, so a bad parameter is reported before the audio is decoded.
        request.validate()?;
        let clip = crate::audio::decode(
            audio,
            &DecodeLimits {
                max_duration_s: request.max_audio_s,
            },
        )?;
        self.run(&clip, request)
    }

    /// A motion on the database's skeleton, carried onto the standard rig.
    fn on_standard_rig(&self, motion: Motion) -> Result<Motion, PipelineError> {
        match &self.onto_standard_rig {
            Some(plan) => plan
                .apply(&motion)
                .map_err(PipelineError::internal("retargeting")),
            None => Ok(motion),
        }
    }

    /// The speaker's id in the database, when the request names one.
    fn speaker_id(&self, name: Option<&str>) -> Result<Option<u32>, PipelineError> {
        let Some(name) = name else { return Ok(None) };
        let speakers = &self.db.meta().speakers;
        let id = speakers.iter().position(|s| s == name).ok_or_else(|| {
            PipelineError::UnknownSpeaker {
                found: name.to_owned(),
                known: speakers.join(", "),
            }
        })?;
        Ok(Some(id as u32))
    }

    /// Which label ids the request allows, when it names labels.
    fn label_mask(&self, names: Option<&[String]>) -> Result<Option<Vec<bool>>, PipelineError> {
        let Some(names) = names else { return Ok(None) };
        let labels = &self.db.meta().labels;
        let mut allowed = vec![false; labels.len()];
        for name in names {
            let id = labels.iter().position(|l| l == name).ok_or_else(|| {
                PipelineError::UnknownLabel {
                    found: name.clone(),
                    known: if labels.is_empty() {
                        "none".to_owned()
                    } else {
                        labels.join(", ")
                    },
                }
            })?;
            allowed[id] = true;
        }
        Ok(Some(allowed))
    }

    /// What matching and synthesis read of the table.
    fn table(&self) -> Table<'_> {
        Table {
            columns: columns_of(&self.db),
            rank_index: &self.rank_index,
            wrists_m: &self.wrists_m,
            rest_wrists_m: self.db.meta().rest_pose.wrists_m,
            speed_m_s: self.db.raw(Parameter::Velocity),
        }
    }

    fn header(&self, clip: &Clip, fps: f64, request: &GenerateRequest) -> Header {
        Header {
            audio: AudioInfo {
                duration_s: clip.duration_s(),
                sample_rate_hz: clip.source_rate_hz(),
                analysis_rate_hz: ANALYSIS_RATE_HZ,
            },
            fps,
            database: self.database_info.clone(),
            model: self.model_info.clone(),
            settings: request.schedule_settings(),
        }
    }
}

impl<D: AsRef<[u8]>> Engine<D> {
    /// The animation of [`run`](Self::run) as a file: BVH text, or GLB in metres with
    /// `schedule` in its `asset.extras`.
    ///
    /// # Errors
    /// [`PipelineError::Internal`] if the writer fails (the engine's motion always fits it).
    pub fn render(
        &self,
        motion: &Motion,
        schedule: &Schedule,
        format: AnimationFormat,
    ) -> Result<Vec<u8>, PipelineError> {
        match format {
            AnimationFormat::Bvh => bvh::write(motion)
                .map(String::into_bytes)
                .map_err(PipelineError::internal("BVH output")),
            AnimationFormat::Glb => {
                crate::motion::glb::write(motion, &self.output_space(), schedule)
                    .map_err(PipelineError::internal("GLB output"))
            }
        }
    }

    /// The unit and up axis of the engine's output: the standard rig's (centimetres, Y up) when
    /// the engine retargets onto it, else the database's own (it is on the standard rig).
    fn output_space(&self) -> BodySpace {
        match self.onto_standard_rig {
            Some(_) => BodySpace {
                unit: Unit::Cm,
                unit_detected: false,
                up: UpAxis::Y,
            },
            None => self.db.meta().space,
        }
    }
}

/// The retargeting from a database's skeleton onto the standard rig, its stored rest pose as
/// the source's reference and its stored roles naming the joints; `None` for a database exactly
/// on the standard rig: the same hierarchy, names, channels and offsets (the root's offset
/// aside, which its position channels replace).
fn plan_onto_standard_rig(meta: &crate::db::Metadata) -> Result<Option<Retarget>, String> {
    let standard = rig::standard_rig();
    let skeleton = &meta.skeleton;
    let same = skeleton.same_topology(&standard)
        && skeleton
            .joints()
            .iter()
            .zip(standard.joints())
            .all(|(a, b)| {
                let positioned = a.channels.iter().filter(|c| !c.is_rotation()).count() == 3;
                a.offset == b.offset || (a.parent.is_none() && positioned)
            });
    if same {
        return Ok(None);
    }
    Retarget::plan(
        skeleton,
        &meta.rest_pose.values,
        &JointMap::naming(&meta.roles, skeleton),
        &standard,
        &retarget::bind_pose(&standard),
        &JointMap::default(),
    )
    .map(Some)
    .map_err(|e| e.to_string())
}

/// Pitch peaks → slots, with the request's peak settings.
fn slots(
    track: &crate::pitch::PitchTrack,
    duration_s: f64,
    request: &GenerateRequest,
) -> Result<timing::Timing, PipelineError> {
    let peaks = PeakSettings {
        prominence_hz: request.peak_prominence,
        min_distance_s: request.peak_min_distance_s,
    };
    timing::slots(track, duration_s, &peaks).map_err(|e| e.0.into())
}

/// The samples whose features predict each slot. The windows start on the 10 ms frame grid so
/// that overlapping windows share their frame analysis (architecture.md §1).
fn feature_windows(slots: &[GestureSlot], samples: usize) -> Vec<SampleRange> {
    slots
        .iter()
        .map(|s| SampleRange::clipped(s.window.start_s, s.window.end_s, samples).on_frame_grid())
        .collect()
}

/// The slots' windows as analysed, which the Schedule reports: the start on the frame grid.
fn analysed_windows(slots: &[GestureSlot], windows: &[SampleRange]) -> Vec<Interval> {
    slots
        .iter()
        .zip(windows)
        .map(|(slot, w)| Interval {
            start_s: w.start as f64 / f64::from(ANALYSIS_RATE_HZ),
            end_s: slot.window.end_s,
        })
        .collect()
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

/// The output frame rates a request may ask for, frames per second.
const MIN_FPS: f64 = tuning::FPS.bounds().0;
const MAX_FPS: f64 = tuning::FPS.bounds().1;

/// A database's rate as an output rate: within 0.01 % of a whole number it is that number (BVH
/// frame times are printed to a few digits, `0.0333333`, which should still mean 30 fps), and
/// within the range a request may ask for.
fn snap_fps(fps: f64) -> f64 {
    let whole = fps.round();
    let snapped = if (fps - whole).abs() < 1e-4 * whole {
        whole
    } else {
        fps
    };
    snapped.clamp(MIN_FPS, MAX_FPS)
}

fn model_kind(model: &Model) -> &'static str {
    match model.kind {
        ModelKind::Prior => "prior",
        ModelKind::Trained => "trained",
    }
}

impl<D: AsRef<[u8]> + Send + Sync + 'static> GestureService for Engine<D> {
    fn generate(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        animation: Option<AnimationFormat>,
    ) -> Result<Generated, PipelineError> {
        self.generate_then(audio, request, |motion, schedule| {
            animation
                .map(|format| self.render(motion, schedule, format))
                .transpose()
        })
    }

    fn database_json(&self) -> serde_json::Value {
        serde_json::to_value(crate::db::Description {
            id: self.database_info.id.clone(),
            summary: self.db.summary(),
        })
        .unwrap_or_default()
    }

    fn generate_on_character(
        &self,
        audio: &[u8],
        request: &GenerateRequest,
        character: &Character,
    ) -> Result<Generated, PipelineError> {
        self.generate_then(audio, request, |motion, _| {
            let bvh = character
                .write_bvh(motion)
                .map_err(PipelineError::internal("retargeting onto the character"))?;
            Ok(Some(bvh.into_bytes()))
        })
    }

    fn gesture_json(&self, id: u32) -> Option<serde_json::Value> {
        let entry = self.db.gesture(id as usize).ok()?;
        serde_json::to_value(entry).ok()
    }

    fn gesture_bvh(&self, id: u32) -> Option<String> {
        let motion = self.db.stroke_as_motion(id as usize, false).ok()?;
        self.lanes
            .run(|| bvh::write(&self.on_standard_rig(motion).ok()?).ok())
    }

    fn model_json(&self) -> serde_json::Value {
        serde_json::json!({
            "id": self.model_info.id,
            "kind": model_kind(&self.model),
            "description": self.model.description,
            "feature_set": self.model.feature_set,
            "features": self.model.features.len(),
            "standardize": self.model.standardize,
            "training": self.model.training,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_database_on_the_standard_rig_skips_retargeting_and_any_other_is_carried_onto_it() {
        let db = crate::db::open_source(&Source::BuiltIn).unwrap();
        let standard = rig::standard_rig();
        // The built-in database, whichever skeleton it is on, ends on the standard rig.
        match plan_onto_standard_rig(db.meta()).unwrap() {
            Some(plan) => assert_eq!(plan.target(), &standard),
            None => assert!(db.meta().skeleton.same_topology(&standard)),
        }
        // The same metadata on the standard rig itself (its root offset moved, which the
        // root's position channels carry) needs no plan.
        let mut meta = db.meta().clone();
        let mut joints = standard.joints().to_vec();
        joints[0].offset = [0.0, 0.0, 0.0];
        meta.skeleton = crate::motion::Skeleton::new(joints).unwrap();
        assert!(plan_onto_standard_rig(&meta).unwrap().is_none());
    }
}
