//! The command line (`docs/architecture.md` §3): clap definitions, the subcommand dispatch, and
//! the process conventions every command shares — exit code 2 with one `error: …` line when the
//! user's input or arguments are at fault, 1 on an internal failure, logs on stderr, output to
//! stdout or written atomically to `-o`.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use serde::Serialize;

use crate::audio::{self, Clip, DecodeLimits};
use crate::pitch::{PitchSettings, PitchTrack, PitchTracker};
use crate::timing::{self, PeakSettings};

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
    /// Pitch contour (Praat To Pitch (ac), default settings) as CSV `time,f0` (0 = unvoiced).
    Pitch(PitchArgs),
    /// Gesture timing: pitch peaks and the slots placed at them, as JSON.
    Timing(TimingArgs),
    /// The HTTP service (`docs/architecture.md` §4); every flag also as `EXPRESSGESTURE_<FLAG>`.
    Serve(crate::server::ServeArgs),
    /// Exit 0 iff URL answers 2xx within 2 s (the container's HEALTHCHECK, without curl).
    Probe {
        /// The URL to GET (plain http).
        url: String,
    },
}

/// An audio file argument with its decoding limit.
#[derive(Debug, Args)]
struct AudioInput {
    /// Speech recording (WAV: PCM 8/16/24/32-bit or 32-bit float, any channels, ≥ 8 kHz).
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
    /// Minimum prominence of a pitch peak, in Hz (≥ 0).
    #[arg(long, default_value_t = 0.5)]
    peak_prominence: f64,
    /// Pitch peaks this close to a taller one are dropped, in seconds (0.1–10).
    #[arg(long, default_value_t = 1.1)]
    peak_min_distance_s: f64,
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
        Command::Pitch(args) => pitch(&args),
        Command::Timing(args) => timing(&args),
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
    match runtime.block_on(crate::server::run(args, move || load_engine(&db, &model))) {
        Ok(()) => Ok(()),
        Err(e @ (RunError::Config(_) | RunError::Bind { .. } | RunError::Load(_))) => {
            Err(Failure::input(e))
        }
        Err(e @ RunError::Serve(_)) => Err(Failure::internal(e)),
    }
}

/// The engine `serve` runs, loaded once from the database and model files.
fn load_engine(
    db: &Path,
    model: &Path,
) -> anyhow::Result<std::sync::Arc<dyn crate::pipeline::GestureService>> {
    anyhow::bail!(
        "this build has no pipeline::Engine to load {} and {} with",
        db.display(),
        model.display()
    )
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
    let clip = audio::decode_file(path, &limits)
        .with_context(|| format!("{}", path.display()))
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

/// Serialises `value` as pretty JSON (with a final newline) to `path` or stdout.
///
/// # Errors
/// As [`write_output`].
pub fn write_json(path: Option<&Path>, value: &impl Serialize) -> Result<(), Failure> {
    let mut json = serde_json::to_vec_pretty(value).map_err(Failure::internal)?;
    json.push(b'\n');
    write_output(path, &json)
}

/// Writes `bytes` to `path` atomically (a temporary file in the same folder, then a rename), or
/// to stdout without a path.
///
/// # Errors
/// An unwritable path is an input failure; a closed stdout is not an error.
pub fn write_output(path: Option<&Path>, bytes: &[u8]) -> Result<(), Failure> {
    let Some(path) = path else {
        let mut stdout = std::io::stdout().lock();
        return match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
            other => other
                .context("writing to stdout")
                .map_err(Failure::internal),
        };
    };
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let unwritable = |e: std::io::Error| {
        Failure::Input(anyhow::Error::new(e).context(format!("cannot write {}", path.display())))
    };
    let mut file = tempfile::NamedTempFile::new_in(folder).map_err(unwritable)?;
    file.write_all(bytes).map_err(unwritable)?;
    file.persist(path).map_err(|e| unwritable(e.error))?;
    Ok(())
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
    format!("{error:#}").replace('\n', " ")
}

/// clap's own message for `--help`/`--version` (exit 0) or a usage error (exit 2), with the
/// `error: …` line moved to the end so that it is the last line on stderr, as for every failure.
fn report_usage_error(error: clap::Error) -> ExitCode {
    if !error.use_stderr() {
        // --help or --version: the "error" is the requested text.
        let _ = error.print();
        return ExitCode::SUCCESS;
    }
    let rendered = error.render().to_string();
    let mut lines: Vec<&str> = rendered.lines().collect();
    let first = if lines.is_empty() {
        String::from("error: invalid arguments")
    } else {
        lines.remove(0).to_owned()
    };
    let rest = lines.join("\n");
    let rest = rest.trim();
    if !rest.is_empty() {
        eprintln!("{rest}");
    }
    eprintln!("{first}");
    ExitCode::from(2)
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
        .with_target(false)
        .try_init();
}
