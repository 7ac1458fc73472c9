//! Configuration of the HTTP service: the `serve` flags of `docs/architecture.md` §3, each also an
//! `EXPRESSGESTURE_<FLAG>` environment variable, validated once into [`Settings`].
//!
//! The flags are what was typed ([`ServeArgs`]); [`Settings`] is the checked form the server is
//! built from, with defaults resolved (workers = cores, engine threads = cores / workers, queue =
//! 4 × workers). Its `Display` is the start-up log line and never shows the API key.

use std::fmt;
use std::net::SocketAddr;
use std::time::Duration;

use axum::http::HeaderValue;

use crate::builtin::{BUILTIN, Source};
use crate::lanes::{LaneSizes, available_cores};

/// The `serve` subcommand's flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (HOST:PORT).
    #[arg(long, env = "EXPRESSGESTURE_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The gesture database file, or @builtin for the one compiled in.
    #[arg(long, env = "EXPRESSGESTURE_DB", default_value = BUILTIN, value_name = "FILE")]
    pub db: Source,
    /// The speech→parameter model file, or @builtin for the one compiled in.
    #[arg(long, env = "EXPRESSGESTURE_MODEL", default_value = BUILTIN, value_name = "FILE")]
    pub model: Source,
    /// Requests processed at once [default: one per core].
    #[arg(long, env = "EXPRESSGESTURE_WORKERS")]
    pub workers: Option<usize>,
    /// Threads each request's engine work may use [default: cores / workers, at least 1; keep
    /// workers × engine threads ≤ cores].
    #[arg(long, env = "EXPRESSGESTURE_ENGINE_THREADS")]
    pub engine_threads: Option<usize>,
    /// Requests allowed to wait for a worker [default: 4 × workers].
    #[arg(long, env = "EXPRESSGESTURE_QUEUE")]
    pub queue: Option<usize>,
    /// Largest request body, MiB.
    #[arg(long, env = "EXPRESSGESTURE_MAX_BODY_MIB", default_value_t = 64)]
    pub max_body_mib: u64,
    /// Characters kept for `rig=ID` (`POST /v1/rigs`); the oldest is evicted beyond this.
    #[arg(long, env = "EXPRESSGESTURE_MAX_RIGS", default_value_t = 64)]
    pub max_rigs: usize,
    /// Largest character file `POST /v1/rigs` takes, MiB (capped at --max-body-mib).
    #[arg(long, env = "EXPRESSGESTURE_MAX_RIG_MIB", default_value_t = 16)]
    pub max_rig_mib: u64,
    /// Longest audio accepted, seconds.
    #[arg(long, env = "EXPRESSGESTURE_MAX_AUDIO_S", default_value_t = 600.0)]
    pub max_audio_s: f64,
    /// Time a generation request may take from arrival, queueing included, seconds.
    #[arg(long, env = "EXPRESSGESTURE_DEADLINE_S", default_value_t = 60.0)]
    pub deadline_s: f64,
    /// Bearer token required on the API routes (health, readiness, metrics and the OpenAPI
    /// document stay open).
    #[arg(long, env = "EXPRESSGESTURE_API_KEY", hide_env_values = true)]
    pub api_key: Option<String>,
    /// Browser origin allowed by CORS (repeatable or comma-separated; `*` allows any).
    #[arg(long, env = "EXPRESSGESTURE_CORS_ORIGIN", value_delimiter = ',')]
    pub cors_origin: Vec<String>,
}

impl Default for ServeArgs {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            db: Source::BuiltIn,
            model: Source::BuiltIn,
            workers: None,
            engine_threads: None,
            queue: None,
            max_body_mib: 64,
            max_rigs: 64,
            max_rig_mib: 16,
            max_audio_s: 600.0,
            deadline_s: 60.0,
            api_key: None,
            cors_origin: Vec::new(),
        }
    }
}

/// Which browser origins CORS lets in.
#[derive(Debug, Clone, PartialEq)]
pub enum CorsOrigins {
    /// No CORS headers at all (the default: same-origin and non-browser clients only).
    None,
    /// Any origin (`*`).
    Any,
    /// Exactly these origins.
    List(Vec<HeaderValue>),
}

/// A setting that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid {flag}: {message}")]
pub struct ConfigError {
    /// The flag, as typed on the command line.
    pub flag: &'static str,
    /// What was wrong and what is allowed.
    pub message: String,
}

/// The validated settings the server is built from.
#[derive(Clone, PartialEq)]
pub struct Settings {
    /// Address to listen on.
    pub addr: SocketAddr,
    /// The gesture database (for the start-up line; the engine is loaded by the caller).
    pub db: Source,
    /// The model (as above).
    pub model: Source,
    /// Requests processed at once (≥ 1).
    pub workers: usize,
    /// Threads each request's engine work may use (≥ 1).
    pub engine_threads: usize,
    /// Requests allowed to wait for a worker.
    pub queue: usize,
    /// Largest request body, bytes.
    pub max_body_bytes: usize,
    /// Characters kept (≥ 1).
    pub max_rigs: usize,
    /// Largest character file, bytes (capped at the body limit).
    pub max_rig_bytes: usize,
    /// Longest audio accepted, seconds.
    pub max_audio_s: f64,
    /// Generation deadline from arrival.
    pub deadline: Duration,
    /// Bearer token, when auth is on.
    pub api_key: Option<String>,
    /// CORS allow-list.
    pub cors: CorsOrigins,
}

impl Settings {
    /// The engine's lanes: one per worker, `engine_threads` threads each.
    pub fn lane_sizes(&self) -> LaneSizes {
        LaneSizes {
            lanes: self.workers,
            threads_per_lane: self.engine_threads,
        }
    }

    /// True when the configuration asks for more busy threads than there are cores (allowed, but
    /// then requests slow each other down).
    pub fn oversubscribes_cores(&self) -> bool {
        self.workers * self.engine_threads > available_cores()
    }

    /// Checks the flags and resolves the defaults.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first flag that cannot be used.
    pub fn from_args(args: &ServeArgs) -> Result<Self, ConfigError> {
        let err = |flag, message: String| ConfigError { flag, message };
        let cores = available_cores();
        let workers = args.workers.unwrap_or(cores);
        if !(1..=1024).contains(&workers) {
            return Err(err("--workers", format!("must be 1–1024, got {workers}")));
        }
        let engine_threads = args.engine_threads.unwrap_or((cores / workers).max(1));
        if !(1..=1024).contains(&engine_threads) {
            return Err(err(
                "--engine-threads",
                format!("must be 1–1024, got {engine_threads}"),
            ));
        }
        let queue = args.queue.unwrap_or(4 * workers);
        if queue > 65_536 {
            return Err(err("--queue", format!("must be 0–65536, got {queue}")));
        }
        if !(1..=4096).contains(&args.max_body_mib) {
            return Err(err(
                "--max-body-mib",
                format!("must be 1–4096, got {}", args.max_body_mib),
            ));
        }
        let max_body_bytes = usize::try_from(args.max_body_mib * 1024 * 1024)
            .map_err(|_| err("--max-body-mib", "too large for this platform".into()))?;
        if !(1..=65_536).contains(&args.max_rigs) {
            return Err(err(
                "--max-rigs",
                format!("must be 1–65536, got {}", args.max_rigs),
            ));
        }
        if !(1..=4096).contains(&args.max_rig_mib) {
            return Err(err(
                "--max-rig-mib",
                format!("must be 1–4096, got {}", args.max_rig_mib),
            ));
        }
        if !(args.max_audio_s.is_finite() && args.max_audio_s > 0.0) {
            return Err(err(
                "--max-audio-s",
                format!("must be a positive number, got {}", args.max_audio_s),
            ));
        }
        if !(args.deadline_s.is_finite() && args.deadline_s > 0.0 && args.deadline_s <= 86_400.0) {
            return Err(err(
                "--deadline-s",
                format!("must be between 0 and 86400 s, got {}", args.deadline_s),
            ));
        }
        let api_key = match &args.api_key {
            Some(key) if key.is_empty() => {
                return Err(err("--api-key", "must not be empty".into()));
            }
            Some(key) if HeaderValue::from_str(&format!("Bearer {key}")).is_err() => {
                return Err(err(
                    "--api-key",
                    "must be visible ASCII (it travels in an HTTP header)".into(),
                ));
            }
            other => other.clone(),
        };
        Ok(Self {
            addr: args.addr,
            db: args.db.clone(),
            model: args.model.clone(),
            workers,
            engine_threads,
            queue,
            max_body_bytes,
            max_rigs: args.max_rigs,
            // Capped at the body limit, which fits in a usize (checked above).
            max_rig_bytes: usize::try_from(args.max_rig_mib * 1024 * 1024)
                .map_or(max_body_bytes, |rig| rig.min(max_body_bytes)),
            max_audio_s: args.max_audio_s,
            deadline: Duration::from_secs_f64(args.deadline_s),
            api_key,
            cors: cors_origins(&args.cors_origin)?,
        })
    }
}

fn cors_origins(raw: &[String]) -> Result<CorsOrigins, ConfigError> {
    let origins: Vec<&str> = raw
        .iter()
        .map(|o| o.trim())
        .filter(|o| !o.is_empty())
        .collect();
    if origins.is_empty() {
        return Ok(CorsOrigins::None);
    }
    if origins.contains(&"*") {
        return Ok(CorsOrigins::Any);
    }
    origins
        .iter()
        .map(|o| {
            // An origin is scheme://host[:port] with no path; a trailing slash never matches
            // what browsers send, so it is refused rather than silently never matching.
            let plausible = (o.starts_with("http://") || o.starts_with("https://"))
                && !o.ends_with('/')
                && o.matches('/').count() == 2;
            match HeaderValue::from_str(o) {
                Ok(value) if plausible => Ok(value),
                _ => Err(ConfigError {
                    flag: "--cors-origin",
                    message: format!(
                        "{o:?} is not an origin like https://example.org or http://localhost:3000"
                    ),
                }),
            }
        })
        .collect::<Result<_, _>>()
        .map(CorsOrigins::List)
}

// Hand-written so that the API key can never reach a log line.
impl fmt::Debug for Settings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl fmt::Display for Settings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cors = match &self.cors {
            CorsOrigins::None => "off".to_string(),
            CorsOrigins::Any => "*".to_string(),
            CorsOrigins::List(list) => list
                .iter()
                .map(|v| v.to_str().unwrap_or("?"))
                .collect::<Vec<_>>()
                .join(","),
        };
        write!(
            f,
            "addr={} db={} model={} workers={} engine_threads={} queue={} max_body_mib={} \
             max_rigs={} max_rig_mib={} max_audio_s={} deadline_s={} api_key={} cors_origin={}",
            self.addr,
            self.db,
            self.model,
            self.workers,
            self.engine_threads,
            self.queue,
            self.max_body_bytes / (1024 * 1024),
            self.max_rigs,
            self.max_rig_bytes / (1024 * 1024),
            self.max_audio_s,
            self.deadline.as_secs_f64(),
            if self.api_key.is_some() {
                "<redacted>"
            } else {
                "off"
            },
            cors,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_resolve_to_one_worker_per_core_and_four_times_that_queue() {
        let settings = Settings::from_args(&ServeArgs::default()).unwrap();
        assert_eq!(settings.workers, available_cores());
        assert_eq!(settings.engine_threads, 1);
        assert!(!settings.oversubscribes_cores());
        assert_eq!(settings.queue, 4 * settings.workers);
        assert_eq!(settings.max_body_bytes, 64 << 20);
        assert_eq!(settings.deadline, Duration::from_secs(60));
        assert_eq!(settings.cors, CorsOrigins::None);
    }

    #[test]
    fn the_rig_store_is_bounded_and_its_file_limit_capped_at_the_body_limit() {
        let settings = Settings::from_args(&ServeArgs::default()).unwrap();
        assert_eq!((settings.max_rigs, settings.max_rig_bytes), (64, 16 << 20));
        let small_bodies = ServeArgs {
            max_body_mib: 1,
            ..ServeArgs::default()
        };
        assert_eq!(
            Settings::from_args(&small_bodies).unwrap().max_rig_bytes,
            1 << 20
        );
        for (max_rigs, max_rig_mib, flag) in [(0, 16, "--max-rigs"), (64, 0, "--max-rig-mib")] {
            let args = ServeArgs {
                max_rigs,
                max_rig_mib,
                ..ServeArgs::default()
            };
            assert_eq!(Settings::from_args(&args).unwrap_err().flag, flag);
        }
    }

    #[test]
    fn engine_threads_share_the_cores_among_the_workers() {
        let cores = available_cores();
        let one_worker = ServeArgs {
            workers: Some(1),
            ..ServeArgs::default()
        };
        let settings = Settings::from_args(&one_worker).unwrap();
        assert_eq!(settings.engine_threads, cores);
        assert_eq!(
            settings.lane_sizes(),
            LaneSizes {
                lanes: 1,
                threads_per_lane: cores
            }
        );
        let more_workers_than_cores = ServeArgs {
            workers: Some(cores + 1),
            ..ServeArgs::default()
        };
        let settings = Settings::from_args(&more_workers_than_cores).unwrap();
        assert_eq!(settings.engine_threads, 1);
        assert!(settings.oversubscribes_cores());
        let explicit = ServeArgs {
            workers: Some(1),
            engine_threads: Some(cores + 1),
            ..ServeArgs::default()
        };
        let settings = Settings::from_args(&explicit).unwrap();
        assert_eq!(settings.engine_threads, cores + 1);
        assert!(settings.oversubscribes_cores());
        assert!(
            settings
                .to_string()
                .contains(&format!("engine_threads={}", cores + 1))
        );
    }

    #[test]
    fn the_api_key_never_appears_in_the_startup_line() {
        let args = ServeArgs {
            api_key: Some("s3cret-token".into()),
            ..ServeArgs::default()
        };
        let settings = Settings::from_args(&args).unwrap();
        let line = settings.to_string();
        assert!(!line.contains("s3cret-token"), "{line}");
        assert!(line.contains("api_key=<redacted>"), "{line}");
        assert!(!format!("{settings:?}").contains("s3cret-token"));
    }

    #[test]
    fn bad_values_name_their_flag() {
        let bad = [
            (
                ServeArgs {
                    workers: Some(0),
                    ..ServeArgs::default()
                },
                "--workers",
            ),
            (
                ServeArgs {
                    engine_threads: Some(0),
                    ..ServeArgs::default()
                },
                "--engine-threads",
            ),
            (
                ServeArgs {
                    deadline_s: f64::NAN,
                    ..ServeArgs::default()
                },
                "--deadline-s",
            ),
            (
                ServeArgs {
                    max_audio_s: 0.0,
                    ..ServeArgs::default()
                },
                "--max-audio-s",
            ),
            (
                ServeArgs {
                    cors_origin: vec!["https://a.example/".into()],
                    ..ServeArgs::default()
                },
                "--cors-origin",
            ),
            (
                ServeArgs {
                    api_key: Some("line\nbreak".into()),
                    ..ServeArgs::default()
                },
                "--api-key",
            ),
        ];
        for (args, flag) in bad {
            assert_eq!(Settings::from_args(&args).unwrap_err().flag, flag);
        }
    }

    #[test]
    fn cors_origins_accept_lists_and_the_wildcard() {
        let list = cors_origins(&["https://a.example".into(), "http://localhost:3000".into()]);
        assert!(matches!(list, Ok(CorsOrigins::List(v)) if v.len() == 2));
        assert_eq!(cors_origins(&["*".into()]).unwrap(), CorsOrigins::Any);
    }
}
