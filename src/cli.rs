//! The command line (`docs/architecture.md` §3): clap definitions, the subcommand dispatch, and
//! the process conventions every command shares — exit code 2 with one `error: …` line when the
//! user's input or arguments are at fault, 1 on an internal failure, logs on stderr, output to
//! stdout or written atomically to `-o`.

use std::fmt::Write as _;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;

use crate::audio::{self, Clip, DecodeLimits};
use crate::builtin::{BUILTIN, Source};
use crate::csv_records::{Records, SyntaxError};
use crate::gemaps::{self, FeatureSet, SampleRange};
use crate::motion;
use crate::pipeline::{AnimationFormat, Engine, GenerateRequest, PipelineError};
use crate::pitch::{PitchSettings, PitchTrack, PitchTracker};
use crate::segment::{self, AutoStrokeSettings};
use crate::timing::{self, PeakSettings};
use crate::tuning::{
    self, FPS, LABELS, MATCH_MODE, NO_REPEAT, PEAK_MIN_DISTANCE_S, PEAK_PROMINENCE, SCALES, SEED,
    SPEAKER,
};

/// Speech audio in, co-speech gesture animation out.
#[derive(Debug, Parser)]
#[command(name = "expressgesture", version, about, propagate_version = true)]
pub struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace); RUST_LOG overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole pipeline offline: speech in, BVH animation (and optionally the Schedule JSON) out.
    Generate(GenerateArgs),
    /// Train a speech→parameter model on paired speech + motion (ridge, CV grouped by recording).
    Train(TrainArgs),
    /// Pitch contour (Praat To Pitch (ac), default settings) as CSV `time,f0` (0 = unvoiced).
    Pitch(PitchArgs),
    /// Gesture timing: pitch peaks and the slots placed at them, as JSON.
    Timing(TimingArgs),
    /// GeMAPS / eGeMAPS features (openSMILE-compatible) as CSV: functionals per segment, or LLDs.
    Features(FeaturesArgs),
    /// Strokes found automatically in a BVH or a wrist-position CSV, as CSV `start_s,end_s,hand`.
    Segment(SegmentArgs),
    /// A contact sheet (PNG) of an animation: the body at each stroke's middle, front and side,
    /// over a wrist-speed timeline with the Schedule's phases and labels; optionally its motion
    /// statistics as JSON.
    Preview(PreviewArgs),
    /// The gesture database: build one from motion capture, inspect it, verify it.
    #[command(subcommand)]
    Db(DbCommand),
    /// The HTTP service (`docs/architecture.md` §4); every flag also as `EXPRESSGESTURE_<FLAG>`.
    Serve(crate::server::ServeArgs),
    /// Exit 0 iff URL answers 2xx within 2 s (the container's HEALTHCHECK, without curl).
    Probe {
        /// The URL to GET (plain http).
        url: String,
    },
}

#[derive(Debug, Subcommand)]
enum DbCommand {
    /// BVH files or folders + stroke intervals → a table file (*.egdb).
    Build(DbBuildArgs),
    /// Counts, skeleton, fps, parameter statistics, sources and licences.
    Inspect(DbInspectArgs),
    /// Full integrity check (every checksum); exit 2 naming the failure.
    Verify(DbVerifyArgs),
    /// The standard rig (Mixamo names, T-pose, fingers) as BVH, in centimetres.
    Rig(DbRigArgs),
    /// Procedural talking gestures: BVH takes + a strokes CSV for `db build`.
    Procedural(DbProceduralArgs),
}

#[derive(Debug, Args)]
struct DbProceduralArgs {
    /// The skeleton to generate on (its frame 0 is the bind pose); default the standard rig.
    #[arg(long, value_name = "BVH")]
    rig: Option<PathBuf>,
    /// JSON joint-name map for --rig (joint names, unit, up axis).
    #[arg(long, value_name = "FILE")]
    joint_map: Option<PathBuf>,
    /// Strokes to generate.
    #[arg(long)]
    count: usize,
    /// Seed of the generator (same seed, same skeleton → same bytes).
    #[arg(long)]
    seed: u64,
    /// Strokes per BVH take.
    #[arg(long, default_value_t = 25)]
    strokes_per_take: usize,
    /// The folder to write take_NNNN.bvh and strokes.csv into (created if missing).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("stroke_source").required(true).args(["strokes", "auto_strokes"])))]
struct DbBuildArgs {
    /// BVH files, or folders searched recursively for *.bvh; one skeleton for all.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Stroke intervals: an annotation CSV `file,start_s,end_s[,hand,speaker,label]` (`file`
    /// relative to the CSV's folder), an ELAN .eaf (with --eaf-tier), or for a single BVH the
    /// output of `segment`.
    #[arg(long, value_name = "FILE")]
    strokes: Option<PathBuf>,
    /// Find strokes automatically in every input: the `segment` detector cut down to single
    /// movements (one swing or beat per stroke, `AutoStrokeSettings::single_movements`).
    #[arg(long)]
    auto_strokes: bool,
    /// The ELAN tier holding the strokes (for an .eaf --strokes file).
    #[arg(long, value_name = "NAME")]
    eaf_tier: Option<String>,
    /// Speaker name for strokes whose annotation names none.
    #[arg(long, value_name = "NAME", default_value = "default")]
    speaker: String,
    /// JSON joint-name map overriding the default joint names, unit and up axis.
    #[arg(long, value_name = "FILE")]
    joint_map: Option<PathBuf>,
    /// Licence text recorded for every source (default: the first line of a LICENSE* file
    /// next to each source, or up to three folders above it).
    #[arg(long, value_name = "TEXT")]
    license: Option<String>,
    /// Context stored before and after each stroke's motion, in seconds.
    #[arg(long, default_value_t = 0.2)]
    context_s: f64,
    /// The table file to write (atomically).
    #[arg(short, long, value_name = "OUT.egdb")]
    output: PathBuf,
}

#[derive(Debug, Args)]
struct DbInspectArgs {
    /// The table file, or @builtin for the one compiled in.
    file: Source,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// List every gesture (id, source, frames, hand, speaker, label, raw and normalised
    /// parameters).
    #[arg(long)]
    gestures: bool,
}

#[derive(Debug, Args)]
struct DbRigArgs {
    /// Write the BVH here (atomically) instead of stdout.
    #[arg(short, long, value_name = "OUT.bvh")]
    output: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct DbVerifyArgs {
    /// The table file, or @builtin for the one compiled in.
    file: Source,
}

/// The audio argument that means standard input.
const STDIN: &str = "-";

/// An audio file argument with its decoding limit.
#[derive(Debug, Args)]
struct AudioInput {
    /// Speech recording, or - for standard input: WAV (PCM 8/16/24/32-bit or 32-bit float),
    /// FLAC, MP3 or Ogg Vorbis, recognised by content; any channels, ≥ 8 kHz.
    audio: PathBuf,
    /// Refuse recordings longer than this, in seconds.
    #[arg(long, default_value_t = 600.0, value_parser = positive_seconds)]
    max_audio_s: f64,
}

#[derive(Debug, Args)]
struct PitchArgs {
    #[command(flatten)]
    input: AudioInput,
    /// Write the CSV here (atomically) instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

/// Peak-picking flags, shared by every command that times gestures.
#[derive(Debug, Args)]
pub struct PeakArgs {
    #[arg(long, value_parser = number(PEAK_PROMINENCE), help = PEAK_PROMINENCE.help(),
          default_value_t = PEAK_PROMINENCE.default_number())]
    peak_prominence: f64,
    #[arg(long, value_parser = number(PEAK_MIN_DISTANCE_S), help = PEAK_MIN_DISTANCE_S.help(),
          default_value_t = PEAK_MIN_DISTANCE_S.default_number())]
    peak_min_distance_s: f64,
}

/// A clap value parser for a number of the [`tuning`] table: its range, its error message.
fn number(param: tuning::Param) -> impl TypedValueParser<Value = f64> {
    move |raw: &str| param.number(raw).map_err(|e| e.to_string())
}

/// A clap value parser for a text of the [`tuning`] table: its rule, its error message.
fn text(param: tuning::Param) -> impl TypedValueParser<Value = String> {
    move |raw: &str| {
        param
            .parse(raw)
            .map(|_| raw.to_owned())
            .map_err(|e| e.to_string())
    }
}

impl PeakArgs {
    /// The validated settings.
    ///
    /// # Errors
    /// A value out of range, as an input failure.
    pub fn settings(&self) -> Result<PeakSettings, Failure> {
        let settings = PeakSettings {
            prominence_hz: self.peak_prominence,
            min_distance_s: self.peak_min_distance_s,
        };
        settings.validate().map_err(Failure::input)?;
        Ok(settings)
    }
}

#[derive(Debug, Args)]
struct TimingArgs {
    #[command(flatten)]
    input: AudioInput,
    #[command(flatten)]
    peaks: PeakArgs,
    /// Write the JSON here (atomically) instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

/// The tuning flags of `generate` (the HTTP service takes the same names as query parameters);
/// ranges, defaults and help from [`tuning`].
#[derive(Debug, Args)]
pub struct TuningArgs {
    #[command(flatten)]
    peaks: PeakArgs,
    #[arg(long, help = MATCH_MODE.help(), default_value = MATCH_MODE_DEFAULT,
          value_parser = PossibleValuesParser::new(MATCH_MODE.words()))]
    match_mode: String,
    #[arg(long, help = SPEAKER.help(), value_parser = text(SPEAKER))]
    speaker: Option<String>,
    #[arg(long, help = LABELS.help(), value_name = "LIST", value_parser = text(LABELS))]
    labels: Option<String>,
    #[arg(long, value_parser = number(SCALES[0]), help = SCALES[0].help(),
          default_value_t = SCALES[0].default_number())]
    scale_velocity: f64,
    #[arg(long, value_parser = number(SCALES[1]), help = SCALES[1].help(),
          default_value_t = SCALES[1].default_number())]
    scale_acceleration: f64,
    #[arg(long, value_parser = number(SCALES[2]), help = SCALES[2].help(),
          default_value_t = SCALES[2].default_number())]
    scale_size: f64,
    #[arg(long, value_parser = number(SCALES[3]), help = SCALES[3].help(),
          default_value_t = SCALES[3].default_number())]
    scale_swivel: f64,
    #[arg(long, value_parser = number(SCALES[4]), help = SCALES[4].help(),
          default_value_t = SCALES[4].default_number())]
    scale_hand_opening: f64,
    #[arg(long, help = NO_REPEAT.help())]
    no_repeat: bool,
    #[arg(long, value_parser = number(FPS), help = FPS.help())]
    fps: Option<f64>,
    #[arg(long, help = SEED.help())]
    seed: Option<u64>,
}

/// `--match-mode`'s default, checked when compiling.
const MATCH_MODE_DEFAULT: &str = MATCH_MODE.default_word();

impl TuningArgs {
    /// The request these flags describe, validated.
    ///
    /// # Errors
    /// A setting out of range, as an input failure naming the flag.
    pub fn request(&self, max_audio_s: f64) -> Result<GenerateRequest, Failure> {
        let request = GenerateRequest {
            peak_prominence: self.peaks.peak_prominence,
            peak_min_distance_s: self.peaks.peak_min_distance_s,
            match_mode: (self.match_mode.parse())
                .map_err(|()| Failure::Internal(anyhow::anyhow!("--match-mode word not mapped")))?,
            speaker: self.speaker.clone(),
            labels: match &self.labels {
                None => None,
                Some(list) => Some(crate::pipeline::parse_labels(list).ok_or_else(|| {
                    Failure::input(anyhow::anyhow!(
                        "--labels: expected comma-separated labels such as beat,palm_up, found {list:?}"
                    ))
                })?),
            },
            scale: [
                self.scale_velocity,
                self.scale_acceleration,
                self.scale_size,
                self.scale_swivel,
                self.scale_hand_opening,
            ],
            no_repeat: self.no_repeat,
            fps: self.fps,
            seed: self.seed,
            max_audio_s,
        };
        request.validate().map_err(|e| match e {
            PipelineError::InvalidParameter { name, message } => {
                Failure::Input(anyhow::anyhow!("--{}: {message}", name.replace('_', "-")))
            }
            other => Failure::input(other),
        })?;
        Ok(request)
    }
}

#[derive(Debug, Args)]
struct GenerateArgs {
    #[command(flatten)]
    input: AudioInput,
    /// Write the animation here (atomically) instead of BVH to stdout: glTF binary when the name
    /// ends in `.glb`, BVH otherwise.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Also write the Schedule JSON here.
    #[arg(long)]
    schedule: Option<PathBuf>,
    /// Write the animation on this character's skeleton instead of the standard rig: a BVH file
    /// (its hierarchy, names, offsets and channel order are kept) or a GLB / glTF file (the
    /// first skin's joints, names and hierarchy, as BVH with the bind pose as zero pose). BVH
    /// output only.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
    /// JSON joint-name map for --rig, for a skeleton whose names no convention covers:
    /// `{"left_wrist": "Hand_L", …}` (keys hips, left_/right_ clavicle, shoulder, elbow, wrist).
    #[arg(long, value_name = "FILE", requires = "rig")]
    joint_map: Option<PathBuf>,
    /// The gesture database file, or @builtin for the one compiled in.
    #[arg(long, env = "EXPRESSGESTURE_DB", default_value = BUILTIN, value_name = "FILE")]
    db: Source,
    /// The speech→parameter model file, or @builtin for the one compiled in.
    #[arg(long, env = "EXPRESSGESTURE_MODEL", default_value = BUILTIN, value_name = "FILE")]
    model: Source,
    #[command(flatten)]
    tuning: TuningArgs,
}

/// The character of `--rig FILE` (its joints named by `--joint-map`), read and checked before
/// any other work.
fn read_character(
    path: &Path,
    joint_map: Option<&Path>,
) -> Result<motion::character::Character, Failure> {
    let map = read_joint_map(joint_map)?;
    // The character's unit and up axis come from its own proportions (leg length, hips to
    // head): a map's `unit` and `up`, which `db build` uses, would be ignored here.
    if map.unit.is_some() || map.up.is_some() {
        return Err(Failure::Input(anyhow::anyhow!(
            "--joint-map for --rig takes joint names only; \"unit\" and \"up\" are found from \
             the character's own proportions"
        )));
    }
    let bytes = std::fs::read(path)
        .with_context(|| format!("--rig {}: cannot read the file", path.display()))
        .map_err(Failure::Input)?;
    motion::character::Character::read_with(&bytes, &map)
        .with_context(|| format!("--rig {}", path.display()))
        .map_err(Failure::Input)
}

fn generate(args: &GenerateArgs) -> Result<(), Failure> {
    let request = args.tuning.request(args.input.max_audio_s)?;
    let format = args
        .output
        .as_deref()
        .map_or(AnimationFormat::Bvh, AnimationFormat::for_path);
    if args.rig.is_some() && format != AnimationFormat::Bvh {
        return Err(Failure::Input(anyhow::anyhow!(
            "--rig writes BVH only; give -o a .bvh name (GLB output is on the standard rig)"
        )));
    }
    // The user's rig first: a skeleton that cannot be retargeted fails before any work.
    let character = args
        .rig
        .as_deref()
        .map(|rig| read_character(rig, args.joint_map.as_deref()))
        .transpose()?;
    // Loading (which hashes the database file) and decoding are independent: overlap them.
    let (engine, clip) = rayon::join(
        || Engine::load(&args.db, &args.model).map_err(Failure::input),
        || load_clip(&args.input.audio, args.input.max_audio_s),
    );
    let engine = engine?;
    tracing::info!(
        model = engine.model().description.as_str(),
        kind = ?engine.model().kind,
        "model {}",
        args.model
    );
    let clip = clip?;
    let (schedule, motion) = engine.run(&clip, &request).map_err(|e| match e {
        internal @ PipelineError::Internal { .. } => Failure::internal(internal),
        other => Failure::input(other),
    })?;
    for warning in &schedule.warnings {
        tracing::warn!(code = warning.code, "{}", warning.message);
    }
    tracing::info!(
        gestures = schedule.gestures.len(),
        frames = motion.frames(),
        fps = schedule.fps,
        model_kind = schedule.model.kind.as_str(),
        "generated"
    );
    let animation = match &character {
        // The user's skeleton as it is, channel order and all.
        Some(character) => character
            .write_bvh(&motion)
            .map_err(Failure::internal)?
            .into_bytes(),
        None => engine
            .render(&motion, &schedule, format)
            .map_err(Failure::internal)?,
    };
    // Both files are written before either is renamed into place: a failure leaves neither.
    let schedule_file = match &args.schedule {
        Some(path) => Some(Staged::new(path, &json_bytes(&schedule)?)?),
        None => None,
    };
    let animation_file = match &args.output {
        Some(path) => Some(Staged::new(path, &animation)?),
        None => None,
    };
    if let Some(file) = schedule_file {
        file.commit()?;
    }
    match animation_file {
        Some(file) => file.commit(),
        None => write_output(None, &animation),
    }
}

#[derive(Debug, Args)]
struct SegmentArgs {
    /// A BVH file, or a CSV of wrist positions whose header names `time` (or `timestamp`) and
    /// `lx,ly,lz,rx,ry,rz` (or `lwx,lwy,lwz,rwx,rwy,rwz`); other columns are ignored, except the
    /// spine `sx,sy,sz`, which the wrists are taken relative to when all three are present.
    /// Positions in any unit, body-relative (or with the spine given), Y up (see `--y-down`).
    /// Irregular time steps are resampled to the median step.
    input: PathBuf,
    /// What a wrist CSV's time column counts: `s`, `ms`, or `clock` (`[H]MMSSmmm` digits, as in
    /// the UCI gesture-phase files). The strokes are written on the same clock in the same unit:
    /// columns `start_s,end_s` (seconds, 3 decimals), `start_ms,end_ms` or
    /// `start_clock,end_clock` (whole milliseconds). A BVH's clock is seconds from frame 0.
    #[arg(long, default_value = "s", value_parser = clap::value_parser!(segment::TimeUnit))]
    time_unit: segment::TimeUnit,
    /// The longest step between two rows of a wrist CSV, in seconds, that resampling bridges; a
    /// longer gap is refused.
    #[arg(long, default_value_t = segment::WristCsvSettings::default().max_gap_s)]
    max_gap_s: f64,
    /// A wrist CSV's Y axis points down, as in a Kinect's image axes (the UCI gesture-phase
    /// files): Y is negated on reading, so that the rest position is found among the lowest hands.
    #[arg(long)]
    y_down: bool,
    /// Write the CSV here (atomically) instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct PreviewArgs {
    /// The animation: a BVH (as `generate` writes it, or any BVH whose joints the defaults name).
    animation: PathBuf,
    /// The Schedule JSON `generate --schedule` wrote with it: its phases and labels are drawn and
    /// counted. Without it, the strokes are the ones `segment` finds.
    #[arg(long, value_name = "S.json")]
    schedule: Option<PathBuf>,
    /// Write the PNG here (atomically).
    #[arg(short, long, value_name = "SHEET.png")]
    output: PathBuf,
    /// Also write the motion statistics (hands above head / shoulder, wrist speed, the strokes'
    /// hands, pace, variety, overlaps, |predicted − matched|) as JSON here.
    #[arg(long, value_name = "STATS.json")]
    stats: Option<PathBuf>,
    /// Width of the sheet in pixels (320–8000).
    #[arg(long, default_value_t = 1600)]
    width: u32,
    /// Height of the sheet in pixels (320–8000).
    #[arg(long, default_value_t = 1000)]
    height: u32,
}

#[derive(Debug, Args)]
struct FeaturesArgs {
    #[command(flatten)]
    input: AudioInput,
    /// Feature set: `egemaps` (eGeMAPSv02, 88 functionals) or `gemaps` (GeMAPSv01b, 62).
    #[arg(long, default_value = "egemaps", value_parser = clap::value_parser!(FeatureSet))]
    set: FeatureSet,
    /// CSV of segments with header `start,end` (or `start_s,end_s`), seconds; one output row each.
    /// Without it, one row for the whole clip.
    #[arg(long)]
    segments: Option<PathBuf>,
    /// Low-level descriptors instead of functionals: columns `segment,frame,time,<LLD names>`,
    /// one row per 10 ms frame; `time` is the frame's start in seconds from the start of the clip.
    #[arg(long)]
    lld: bool,
    /// Write the CSV here (atomically) instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct TrainArgs {
    /// CSV `audio,bvh,strokes`, one time-aligned recording per row (paths relative to it;
    /// `strokes` an annotation CSV or `auto`).
    #[arg(long)]
    pairs: PathBuf,
    /// Write the model file here (atomically).
    #[arg(short, long)]
    output: PathBuf,
    /// Feature set: eGeMAPSv02 (`egemaps`, 88) or GeMAPSv01b (`gemaps`, 62).
    #[arg(long, default_value = "egemaps")]
    set: String,
    /// Cross-validation folds, grouped by recording (at least 2).
    #[arg(long, default_value_t = 5)]
    folds: usize,
    /// A JSON joint-name map for skeletons the defaults do not recognise.
    #[arg(long)]
    joint_map: Option<PathBuf>,
}

fn train(args: &TrainArgs) -> Result<(), Failure> {
    let set: crate::gemaps::FeatureSet = args.set.parse().map_err(Failure::input)?;
    let joint_map = read_joint_map(args.joint_map.as_deref())?;
    let recordings = crate::training::read_manifest(&args.pairs).map_err(Failure::input)?;
    let bar = indicatif::ProgressBar::new(recordings.len() as u64).with_message("recordings");
    let extractor = crate::gemaps::Extractor::new(set);
    let data = crate::training::training_set(&recordings, &extractor, &joint_map, &|| bar.inc(1))
        .map_err(Failure::input)?;
    bar.finish_and_clear();
    let model = crate::model::train(
        &data,
        args.folds,
        set.opensmile_name(),
        set.names(),
        &args.pairs.display().to_string(),
    )
    .map_err(Failure::input)?;
    write_output(Some(&args.output), &model.to_json())?;
    let Some(training) = &model.training else {
        return Err(Failure::internal(anyhow::anyhow!(
            "a trained model has a report"
        )));
    };
    let mut report = format!(
        "trained on {} strokes of {} recordings, {}-fold CV grouped by recording\n\
         parameter,lambda,r2,pearson_r,baseline_r2,baseline_pearson_r\n",
        training.strokes, training.recordings, training.folds
    );
    for s in &training.scores {
        let _ = writeln!(
            report,
            "{},{},{:.4},{:.4},{:.4},{:.4}",
            s.parameter, s.lambda, s.r2, s.pearson_r, s.baseline_r2, s.baseline_pearson_r
        );
    }
    write_output(None, report.as_bytes())
}

/// How a command failed; decides the exit code.
#[derive(Debug)]
pub enum Failure {
    /// The user's input or arguments are at fault: exit 2.
    Input(anyhow::Error),
    /// Something inside went wrong: exit 1.
    Internal(anyhow::Error),
}

impl Failure {
    /// An input failure from any error.
    pub fn input(error: impl Into<anyhow::Error>) -> Self {
        Self::Input(error.into())
    }

    /// An internal failure from any error.
    pub fn internal(error: impl Into<anyhow::Error>) -> Self {
        Self::Internal(error.into())
    }
}

/// Runs the command line and returns the process's exit code.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return report_usage_error(error),
    };
    init_tracing(cli.verbose);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(error)) => {
            eprintln!("error: {}", one_line(&error));
            ExitCode::from(2)
        }
        Err(Failure::Internal(error)) => {
            tracing::error!("internal failure: {error:?}");
            eprintln!("error: internal failure: {}", one_line(&error));
            ExitCode::from(1)
        }
    }
}

fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::Generate(args) => generate(&args),
        Command::Train(args) => train(&args),
        Command::Pitch(args) => pitch(&args),
        Command::Timing(args) => timing(&args),
        Command::Segment(args) => segment(&args),
        Command::Preview(args) => preview(&args),
        Command::Db(DbCommand::Build(args)) => db_build(&args),
        Command::Db(DbCommand::Inspect(args)) => db_inspect(&args),
        Command::Db(DbCommand::Verify(args)) => db_verify(&args),
        Command::Db(DbCommand::Rig(args)) => {
            let t_pose = crate::motion::rig::t_pose(1.0 / 30.0);
            write_output(
                args.output.as_deref(),
                crate::motion::bvh::write_as_read(&t_pose).as_bytes(),
            )
        }
        Command::Db(DbCommand::Procedural(args)) => db_procedural(&args),
        Command::Features(args) => features(&args),
        Command::Serve(args) => serve(args),
        Command::Probe { url } if crate::server::probe_blocking(&url) => Ok(()),
        Command::Probe { url } => Err(Failure::input(anyhow::anyhow!(
            "{url} did not answer 2xx within 2 s"
        ))),
    }
}

fn serve(args: crate::server::ServeArgs) -> Result<(), Failure> {
    use crate::server::RunError;
    let runtime = tokio::runtime::Runtime::new().map_err(Failure::internal)?;
    let (db, model) = (args.db.clone(), args.model.clone());
    let load = move |lanes| load_engine(&db, &model, lanes);
    match runtime.block_on(crate::server::run(args, load)) {
        Ok(()) => Ok(()),
        Err(e @ (RunError::Config(_) | RunError::Bind { .. } | RunError::Load(_))) => {
            Err(Failure::input(e))
        }
        Err(e @ RunError::Serve(_)) => Err(Failure::internal(e)),
    }
}

/// The engine `serve` runs, loaded once from the database and model files, on the server's lanes.
fn load_engine(
    db: &Source,
    model: &Source,
    lanes: crate::lanes::LaneSizes,
) -> anyhow::Result<std::sync::Arc<dyn crate::pipeline::GestureService>> {
    Ok(std::sync::Arc::new(
        Engine::load(db, model)?.with_lanes(lanes)?,
    ))
}

fn pitch(args: &PitchArgs) -> Result<(), Failure> {
    let clip = load_clip(&args.input.audio, args.input.max_audio_s)?;
    let track = track_pitch(&clip)?;
    let mut csv = String::with_capacity(track.len() * 32 + 8);
    csv.push_str("time,f0\n");
    for (i, f0) in track.f0_hz.iter().enumerate() {
        let _ = writeln!(csv, "{},{}", track.frame_time_s(i), f0);
    }
    write_output(args.output.as_deref(), csv.as_bytes())
}

fn timing(args: &TimingArgs) -> Result<(), Failure> {
    let settings = args.peaks.settings()?;
    let clip = load_clip(&args.input.audio, args.input.max_audio_s)?;
    let track = track_pitch(&clip)?;
    let timing = timing::slots(&track, clip.duration_s(), &settings).map_err(Failure::input)?;
    tracing::info!(
        peaks = timing.peaks.len(),
        seconds_per_gesture = clip.duration_s() / timing.peaks.len().max(1) as f64,
        "gesture timing"
    );
    write_json(args.output.as_deref(), &timing)
}

fn segment(args: &SegmentArgs) -> Result<(), Failure> {
    let path = &args.input;
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .map_err(Failure::Input)?;
    let settings = segment::WristCsvSettings {
        time_unit: args.time_unit,
        max_gap_s: args.max_gap_s,
        y_down: args.y_down,
    };
    let recording = wrist_recording(&bytes, &settings)
        .with_context(|| format!("{}", path.display()))
        .map_err(Failure::Input)?;
    if let Some(r) = recording.resampled {
        tracing::info!(
            "{}: resampled {} rows (steps {:.1}–{:.1} ms) to {} frames at the median step of \
             {:.3} ms",
            path.display(),
            r.rows,
            r.min_step_s * 1000.0,
            r.max_step_s * 1000.0,
            r.frames,
            r.step_s * 1000.0
        );
    }
    if recording.relative_to_spine {
        tracing::info!(
            "{}: wrists taken relative to the spine columns sx,sy,sz",
            path.display()
        );
    }
    let strokes = segment::auto_strokes(&recording.track, &AutoStrokeSettings::default());
    tracing::info!(path = %path.display(), strokes = strokes.len(), "segmented");
    write_output(
        args.output.as_deref(),
        segment::write_strokes_csv_on(&strokes, recording.time_unit, recording.start_s).as_bytes(),
    )
}

/// `preview`: the sheet (and the statistics), both staged before either is renamed into place.
fn preview(args: &PreviewArgs) -> Result<(), Failure> {
    use crate::preview::{Animation, MotionStats, ScheduleView, SheetSize, Strokes};
    let size = SheetSize::new(args.width, args.height).map_err(Failure::input)?;
    let read = |path: &Path| {
        std::fs::read(path)
            .with_context(|| format!("cannot read {}", path.display()))
            .map_err(Failure::Input)
    };
    let in_file = |path: &Path| {
        let path = path.display().to_string();
        move |e: crate::preview::PreviewError| Failure::Input(anyhow::Error::new(e).context(path))
    };
    let animation =
        Animation::from_bvh(&read(&args.animation)?).map_err(in_file(&args.animation))?;
    let strokes = match &args.schedule {
        Some(path) => {
            let view = ScheduleView::from_json(&read(path)?).map_err(in_file(path))?;
            Strokes::from_schedule(view, &animation).map_err(in_file(path))?
        }
        None => Strokes::detected(&animation),
    };
    let png = crate::preview::draw_png(&animation, &strokes, size).map_err(Failure::internal)?;
    let sheet = Staged::new(&args.output, &png)?;
    let stats = match &args.stats {
        Some(path) => Some(Staged::new(
            path,
            &json_bytes(&MotionStats::measure(&animation, &strokes))?,
        )?),
        None => None,
    };
    sheet.commit()?;
    stats.map_or(Ok(()), Staged::commit)
}

/// The wrists of a BVH (sniffed by its `HIERARCHY` keyword) through forward kinematics in the
/// body frame, as `db build` computes them, on the clock of its frame 0; otherwise a
/// wrist-position CSV.
fn wrist_recording(
    bytes: &[u8],
    settings: &segment::WristCsvSettings,
) -> anyhow::Result<segment::WristRecording> {
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(64)]);
    if !head
        .trim_start_matches('\u{feff}')
        .trim_start()
        .starts_with("HIERARCHY")
    {
        return segment::parse_wrist_csv(bytes, settings)
            .context("not a BVH (no HIERARCHY at the start), so read as a wrist CSV");
    }
    if settings.y_down || settings.time_unit != segment::TimeUnit::Seconds {
        tracing::warn!(
            "--y-down and --time-unit apply to wrist CSVs: a BVH's axes come from its skeleton and \
             its clock is seconds from frame 0"
        );
    }
    let motion = motion::layout::to_output_layout(&motion::bvh::parse(bytes)?)?;
    let roles = motion::JointMap::default().resolve(motion.skeleton())?;
    let space = motion::BodySpace::resolve(&motion, None, None)?;
    Ok(segment::WristRecording {
        track: motion::wrist_track(&motion, &roles, &space),
        start_s: 0.0,
        time_unit: segment::TimeUnit::Seconds,
        resampled: None,
        relative_to_spine: false,
    })
}

/// `features`: functionals (or LLDs) of the whole clip or of each requested segment, each
/// segment a fresh analysis of its own samples.
fn features(args: &FeaturesArgs) -> Result<(), Failure> {
    let clip = load_clip(&args.input.audio, args.input.max_audio_s)?;
    let n = clip.samples().len();
    // (start text, end text, samples): the request is echoed as written.
    let requests: Vec<(String, String, SampleRange)> = match &args.segments {
        Some(path) => read_segments(path, n)?,
        None => vec![(
            "0".to_owned(),
            clip.duration_s().to_string(),
            SampleRange { start: 0, end: n },
        )],
    };
    let extractor = gemaps::Extractor::new(args.set);
    let mut csv = String::new();
    if args.lld {
        let _ = writeln!(csv, "segment,frame,time,{}", args.set.lld_names().join(","));
        for (i, (_, _, range)) in requests.iter().enumerate() {
            let lld = extractor.lld(&clip.samples()[range.start..range.end]);
            let t0 = range.start as f64 / f64::from(gemaps::SAMPLE_RATE_HZ);
            for k in 0..lld.frame_count() {
                let _ = write!(csv, "{i},{k},{}", t0 + lld.frame_start_s(k));
                push_values(&mut csv, lld.row(k));
            }
        }
    } else {
        let ranges: Vec<SampleRange> = requests.iter().map(|r| r.2).collect();
        let rows = extractor.extract_segments(clip.samples(), &ranges);
        let _ = writeln!(csv, "segment,start,end,{}", args.set.names().join(","));
        for (i, ((start, end, _), row)) in requests.iter().zip(&rows).enumerate() {
            let _ = write!(csv, "{i},{start},{end}");
            push_values(&mut csv, row);
        }
    }
    write_output(args.output.as_deref(), csv.as_bytes())
}

/// `,v1,v2,…\n` with round-trippable numbers (`NaN` for missing values).
fn push_values(csv: &mut String, values: &[f64]) {
    for v in values {
        let _ = write!(csv, ",{v}");
    }
    csv.push('\n');
}

/// Reads a segment CSV (header `start,end` or `start_s,end_s`, seconds) for a clip of
/// `n_samples`; every problem names the line (and column) at fault.
fn read_segments(
    path: &Path,
    n_samples: usize,
) -> Result<Vec<(String, String, SampleRange)>, Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read segments {}", path.display()))
        .map_err(Failure::Input)?;
    let bad = |line: usize, msg: String| {
        Failure::Input(anyhow::anyhow!("{} line {line}: {msg}", path.display()))
    };
    let mut records = Records::new(&text);
    let syntax = |e: SyntaxError| {
        let (line, column) = e.place();
        bad(line, format!("column {column}: {e}"))
    };
    let Some(header) = records.next_filled_record().transpose().map_err(syntax)? else {
        return Err(bad(1, "empty file; expected a header `start,end`".into()));
    };
    let h = header[0].line;
    let cols: Vec<&str> = header.iter().map(|f| f.text.trim()).collect();
    if !matches!(cols.as_slice(), ["start", "end"] | ["start_s", "end_s"]) {
        return Err(bad(
            h,
            format!(
                "header {:?} must be `start,end` or `start_s,end_s`",
                cols.join(",")
            ),
        ));
    }
    let names = [cols[0].to_owned(), cols[1].to_owned()];
    let rate = f64::from(gemaps::SAMPLE_RATE_HZ);
    let duration_s = n_samples as f64 / rate;
    let mut out = Vec::new();
    while let Some(fields) = records.next_filled_record().transpose().map_err(syntax)? {
        let line = fields[0].line;
        if fields.len() != 2 {
            return Err(bad(
                line,
                format!("expected 2 columns, found {}", fields.len()),
            ));
        }
        let mut v = [0.0f64; 2];
        for (c, ((field, name), slot)) in fields.iter().zip(&names).zip(&mut v).enumerate() {
            let text = field.text.trim();
            *slot = match text.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => {
                    return Err(bad(
                        line,
                        format!(
                            "column {}: {name}: expected a number of seconds, found {text:?}",
                            c + 1
                        ),
                    ));
                }
            };
        }
        let [start, end] = v;
        // Half a sample of slack: an end written as the clip's duration is inside the clip.
        if start < 0.0 || end <= start || end > duration_s + 0.5 / rate {
            return Err(bad(
                line,
                format!(
                    "segment [{start}, {end}] s is not inside the clip (0–{duration_s} s) or is empty"
                ),
            ));
        }
        let Some(mut range) = SampleRange::from_seconds(start, end) else {
            return Err(bad(
                line,
                format!("segment [{start}, {end}] s is not valid"),
            ));
        };
        range.end = range.end.min(n_samples);
        range.start = range.start.min(range.end);
        out.push((
            fields[0].text.trim().to_owned(),
            fields[1].text.trim().to_owned(),
            range,
        ));
    }
    if out.is_empty() {
        return Err(bad(h + 1, "no segments after the header".into()));
    }
    Ok(out)
}

/// The pitch contour of a clip with Praat's default settings.
fn track_pitch(clip: &Clip) -> Result<PitchTrack, Failure> {
    let tracker = PitchTracker::new(clip.sample_rate_hz(), PitchSettings::default())
        .map_err(Failure::internal)?;
    Ok(tracker.track(clip.samples()))
}

/// Decodes an audio file; every decoding problem is the input's fault.
///
/// # Errors
/// An input failure naming the file and what is wrong with it.
pub fn load_clip(path: &Path, max_audio_s: f64) -> Result<Clip, Failure> {
    let limits = DecodeLimits {
        max_duration_s: max_audio_s,
    };
    let clip = if path == Path::new(STDIN) {
        let mut bytes = Vec::new();
        std::io::stdin()
            .lock()
            .read_to_end(&mut bytes)
            .context("cannot read the audio from standard input")
            .map_err(Failure::Input)?;
        audio::decode(&bytes, &limits).context("standard input")
    } else {
        audio::decode_file(path, &limits).with_context(|| format!("{}", path.display()))
    }
    .map_err(Failure::Input)?;
    tracing::info!(
        path = %path.display(),
        duration_s = clip.duration_s(),
        source_rate_hz = clip.source_rate_hz(),
        source_channels = clip.source_channels(),
        "decoded audio"
    );
    Ok(clip)
}

/// The joint map of a `--joint-map` file, or the defaults.
fn read_joint_map(path: Option<&Path>) -> Result<motion::JointMap, Failure> {
    let Some(path) = path else {
        return Ok(motion::JointMap::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--joint-map {}: cannot read the file", path.display()))
        .map_err(Failure::Input)?;
    motion::JointMap::from_json(&text)
        .with_context(|| format!("--joint-map {}", path.display()))
        .map_err(Failure::Input)
}

fn db_procedural(args: &DbProceduralArgs) -> Result<(), Failure> {
    use crate::procedural::{self, Settings};
    let (rig, roles, space) = match &args.rig {
        None => {
            let rig = motion::rig::t_pose(1.0 / 30.0);
            let roles = motion::JointMap::default()
                .resolve(rig.skeleton())
                .map_err(Failure::internal)?;
            let space = motion::BodySpace::resolve(&rig, Some(motion::Unit::Cm), None)
                .map_err(Failure::internal)?;
            (rig, roles, space)
        }
        Some(path) => {
            let map = read_joint_map(args.joint_map.as_deref())?;
            let file = crate::db::ingest::InputFile {
                given: path.display().to_string(),
                path: path.clone(),
            };
            let source = crate::db::ingest::load_source(&file, &map).map_err(Failure::input)?;
            (source.motion, source.roles, source.space)
        }
    };
    let settings = Settings {
        count: args.count,
        seed: args.seed,
        strokes_per_take: args.strokes_per_take,
    };
    let generated =
        procedural::generate(&rig, &roles, &space, &settings).map_err(Failure::input)?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))
        .map_err(Failure::Input)?;
    let mut staged = Vec::with_capacity(generated.takes.len() + 1);
    let paths: Vec<PathBuf> = generated
        .takes
        .iter()
        .map(|(name, _)| args.output.join(name))
        .chain([args.output.join("strokes.csv")])
        .collect();
    for ((_, take), path) in generated.takes.iter().zip(&paths) {
        staged.push(Staged::new(
            path,
            motion::bvh::write_as_read(take).as_bytes(),
        )?);
    }
    let csv = procedural::strokes_csv(&generated.strokes);
    staged.push(Staged::new(
        paths.last().expect("the CSV path"),
        csv.as_bytes(),
    )?);
    for file in staged {
        file.commit()?;
    }
    eprintln!(
        "wrote {}: {} strokes in {} takes and strokes.csv",
        args.output.display(),
        generated.strokes.len(),
        generated.takes.len()
    );
    Ok(())
}

fn db_build(args: &DbBuildArgs) -> Result<(), Failure> {
    use crate::db::ingest::{self, BuildSettings};
    if !(args.context_s.is_finite() && (0.0..=5.0).contains(&args.context_s)) {
        return Err(Failure::input(anyhow::anyhow!(
            "--context-s: expected 0 to 5 seconds, found {}",
            args.context_s
        )));
    }
    let joint_map = read_joint_map(args.joint_map.as_deref())?;
    let files = ingest::collect_inputs(&args.inputs).map_err(Failure::input)?;
    let bar = indicatif::ProgressBar::new(files.len() as u64).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} BVH files {msg}")
            .map_err(Failure::internal)?,
    );
    let sources = ingest::load_sources(&files, &joint_map, &|| bar.inc(1));
    bar.finish_and_clear();
    let sources = sources.map_err(Failure::input)?;
    let (strokes, origin) = match (&args.strokes, args.auto_strokes) {
        (Some(path), _) => {
            let eaf = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("eaf"));
            let annotations = if eaf {
                let tier = args.eaf_tier.as_deref().ok_or_else(|| {
                    Failure::input(anyhow::anyhow!(
                        "{} is an ELAN file: name the tier with --eaf-tier NAME",
                        path.display()
                    ))
                })?;
                crate::segment::read_eaf(path, tier)
            } else {
                crate::segment::read_annotation_csv(path)
            }
            .map_err(Failure::input)?;
            let strokes =
                ingest::strokes_from_annotations(&sources, &annotations).map_err(Failure::input)?;
            // The file's name only: where a checkout lives must not change the bytes (or id).
            let name = path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            (
                strokes,
                serde_json::json!({"strokes": name, "eaf_tier": args.eaf_tier}),
            )
        }
        (None, _) => {
            // A database wants one speed peak per stroke; the segmenter's defaults keep a
            // wave's repeated swings together, as annotators mark stroke phases.
            let settings = crate::segment::AutoStrokeSettings::single_movements();
            (
                ingest::auto_strokes(&sources, &settings),
                serde_json::json!({"strokes": "auto (segment::auto_strokes, AutoStrokeSettings::single_movements())"}),
            )
        }
    };
    let settings = BuildSettings {
        speaker: args.speaker.clone(),
        license: args.license.clone(),
        context_s: args.context_s,
        info: serde_json::json!({
            "stroke_source": origin,
            "joint_map": joint_map,
            "speaker": args.speaker,
        }),
    };
    let (bytes, report) = ingest::build(&sources, &strokes, &settings).map_err(Failure::input)?;
    for why in &report.skipped {
        tracing::warn!("stroke skipped: {why}");
    }
    write_output(Some(&args.output), &bytes)?;
    eprintln!(
        "wrote {}: {} gestures from {} BVH files ({} intervals skipped)",
        args.output.display(),
        report.strokes,
        sources.len(),
        report.skipped.len()
    );
    Ok(())
}

fn open_db(source: &Source) -> Result<crate::db::GestureDb<crate::db::TableBytes>, Failure> {
    crate::db::open_source(source)
        .with_context(|| source.to_string())
        .map_err(Failure::Input)
}

fn db_inspect(args: &DbInspectArgs) -> Result<(), Failure> {
    let db = open_db(&args.file)?;
    let gestures = if args.gestures {
        (0..db.len())
            .map(|i| db.gesture(i))
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| args.file.to_string())
            .map_err(Failure::Input)?
    } else {
        Vec::new()
    };
    let summary = db.summary();
    if args.json {
        #[derive(Serialize)]
        struct Inspect<'a> {
            #[serde(flatten)]
            description: crate::db::Description,
            #[serde(skip_serializing_if = "Option::is_none")]
            gestures: Option<&'a [crate::db::GestureEntry]>,
        }
        let value = Inspect {
            description: crate::db::Description {
                id: db.content_id(),
                summary,
            },
            gestures: args.gestures.then_some(gestures.as_slice()),
        };
        return write_json(None, &value);
    }
    let mut out = String::new();
    let _ = writeln!(out, "{}", args.file);
    let _ = writeln!(out, "  id          {}", db.content_id());
    let _ = writeln!(out, "  format      version {}", summary.format_version);
    let _ = writeln!(
        out,
        "  gestures    {} ({} left, {} right), {} motion frames stored",
        summary.gesture_count,
        summary.hands[0].gestures,
        summary.hands[1].gestures,
        summary.motion_frames
    );
    let _ = writeln!(
        out,
        "  duration    {:.3} / {:.3} / {:.3} s (min / median / max)",
        summary.duration_s[0], summary.duration_s[1], summary.duration_s[2]
    );
    let _ = writeln!(
        out,
        "  skeleton    {} joints, {} end sites, root {}, unit {:?}",
        summary.joints.len(),
        summary.end_sites,
        summary.joints.first().map_or("", String::as_str),
        summary.unit
    );
    let _ = writeln!(out, "  fps         {}", summary.fps);
    let _ = writeln!(out, "  v_max       {:.3} m/s", summary.v_max_m_s);
    let _ = writeln!(out, "  parameters  (min / p01 / median / p99 / max, mean)");
    for p in &summary.parameter_stats {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.4}"));
        if p.known {
            let _ = writeln!(
                out,
                "    {:<13} {} / {} / {} / {} / {}, mean {} {}",
                p.name,
                f(p.min),
                f(p.p01),
                f(p.median),
                f(p.p99),
                f(p.max),
                f(p.mean),
                p.unit
            );
        } else {
            let _ = writeln!(out, "    {:<13} unknown (no values)", p.name);
        }
    }
    for s in &summary.speakers {
        let _ = writeln!(out, "  speaker     {} ({} gestures)", s.name, s.gestures);
    }
    if !summary.labels.is_empty() {
        let labels: Vec<String> = summary
            .labels
            .iter()
            .map(|l| format!("{} {}", l.name, l.gestures))
            .collect();
        let _ = writeln!(out, "  labels      {}", labels.join(", "));
    }
    let _ = writeln!(out, "  license     {}", summary.license);
    let _ = writeln!(out, "  sources     {}", summary.sources.len());
    for s in &summary.sources {
        let _ = writeln!(
            out,
            "    {} ({} frames, {} gestures; {})",
            s.path, s.frames, s.gestures, s.license
        );
    }
    for g in &gestures {
        let _ = writeln!(
            out,
            "{}",
            serde_json::to_string(g).map_err(Failure::internal)?
        );
    }
    write_output(None, out.as_bytes())
}

fn db_verify(args: &DbVerifyArgs) -> Result<(), Failure> {
    let db = open_db(&args.file)?;
    db.verify()
        .with_context(|| args.file.to_string())
        .map_err(Failure::Input)?;
    let out = format!(
        "ok: {}: {} gestures, format version {}, every section checksum matches\n",
        args.file,
        db.len(),
        crate::db::FORMAT_VERSION
    );
    write_output(None, out.as_bytes())
}

/// Serialises `value` as pretty JSON (with a final newline) to `path` or stdout.
///
/// # Errors
/// As [`write_output`].
pub fn write_json(path: Option<&Path>, value: &impl Serialize) -> Result<(), Failure> {
    write_output(path, &json_bytes(value)?)
}

/// `value` as pretty JSON with a final newline.
fn json_bytes(value: &impl Serialize) -> Result<Vec<u8>, Failure> {
    let mut json = serde_json::to_vec_pretty(value).map_err(Failure::internal)?;
    json.push(b'\n');
    Ok(json)
}

/// Writes `bytes` to `path` atomically (a temporary file in the same folder, then a rename), or
/// to stdout without a path.
///
/// # Errors
/// An unwritable path is an input failure; a closed stdout is not an error.
pub fn write_output(path: Option<&Path>, bytes: &[u8]) -> Result<(), Failure> {
    match path {
        Some(path) => Staged::new(path, bytes)?.commit(),
        None => {
            let mut stdout = std::io::stdout().lock();
            match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                other => other
                    .context("writing to stdout")
                    .map_err(Failure::internal),
            }
        }
    }
}

/// An output written in full to a temporary file beside its destination, not yet renamed into
/// place: a command with several outputs stages them all before it commits any, so that a
/// failure leaves none of them behind.
struct Staged<'a> {
    file: tempfile::NamedTempFile,
    path: &'a Path,
}

impl<'a> Staged<'a> {
    fn new(path: &'a Path, bytes: &[u8]) -> Result<Self, Failure> {
        let folder = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let mut file = tempfile::NamedTempFile::new_in(folder).map_err(|e| unwritable(path, e))?;
        // Temporary files are created owner-only; the result is an ordinary output file.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            file.as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644))
                .map_err(|e| unwritable(path, e))?;
        }
        file.write_all(bytes).map_err(|e| unwritable(path, e))?;
        Ok(Self { file, path })
    }

    fn commit(self) -> Result<(), Failure> {
        self.file
            .persist(self.path)
            .map_err(|e| unwritable(self.path, e.error))?;
        Ok(())
    }
}

fn unwritable(path: &Path, e: std::io::Error) -> Failure {
    Failure::Input(anyhow::Error::new(e).context(format!("cannot write {}", path.display())))
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "expected a positive number of seconds, got {text:?}"
        )),
    }
}

/// The chain of causes on one line: `a: b: c`.
fn one_line(error: &anyhow::Error) -> String {
    // The causes in order, skipping any that an outer message already quotes (several errors
    // carry their source in their own text as well as in the chain).
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

/// clap's own message for `--help`/`--version` (exit 0) or a usage error (exit 2), with the
/// `error: …` line (and the indented lines that complete it) moved to the end as one line, so
/// that the last line on stderr says what is wrong, as for every failure.
fn report_usage_error(error: clap::Error) -> ExitCode {
    if !error.use_stderr() {
        // --help or --version: the "error" is the requested text.
        let _ = error.print();
        return ExitCode::SUCCESS;
    }
    let rendered = error.render().to_string();
    let (rest, last) = usage_error_lines(&rendered, error.kind());
    if !rest.is_empty() {
        eprintln!("{rest}");
    }
    eprintln!("{last}");
    ExitCode::from(2)
}

/// Splits clap's rendering into the text to print first and the one `error: …` line to end on.
fn usage_error_lines(rendered: &str, kind: clap::error::ErrorKind) -> (String, String) {
    let lines: Vec<&str> = rendered.lines().collect();
    let Some(at) = lines.iter().position(|l| l.starts_with("error:")) else {
        // clap showed the help instead of an error (no subcommand given).
        let last = match kind {
            clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            | clap::error::ErrorKind::MissingSubcommand => {
                "error: a subcommand is required (listed above)"
            }
            _ => "error: invalid arguments (see above)",
        };
        return (rendered.trim().to_owned(), last.to_owned());
    };
    let mut last = lines[at].trim_end().to_owned();
    let mut end = at + 1;
    while end < lines.len() && lines[end].starts_with(char::is_whitespace) {
        if !lines[end].trim().is_empty() {
            last.push(' ');
            last.push_str(lines[end].trim());
        }
        end += 1;
    }
    let rest: Vec<&str> = lines[..at].iter().chain(&lines[end..]).copied().collect();
    (rest.join("\n").trim().to_owned(), last)
}

/// Logs to stderr at `warn`, raised by `-v`; `RUST_LOG` overrides both.
fn init_tracing(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}
