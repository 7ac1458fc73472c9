//! ExpressGesture: co-speech gesture animation from speech audio by database matching
//! (Ferstl, Neff & McDonnell, CAVW 2021).
//!
//! The modules follow the data flow of `docs/architecture.md` §1: decode the audio, track its
//! pitch, place gesture slots at pitch peaks, describe each slot's speech with GeMAPS features,
//! predict expressive parameters, search the gesture database, and synthesise the animation.
//! The offline side turns motion capture into that database. The engine is synchronous and
//! deterministic; only `cli` (and the server) know about processes, files and sockets.

#![warn(missing_docs)]
#![deny(unsafe_code)]

// Input plumbing: CSV records that know where each field is, for every CSV reader.
pub(crate) mod csv_records;

// Shared: `sha256:` content ids (database, model, sources).
pub mod digest;

// Shared: quantiles and moments.
pub mod stats;

// Shared: the tuning parameters of a request (name, range, default, doc), declared once.
pub mod tuning;

// Stage 1: bytes → mono 16 kHz clip.
pub mod audio;

// Stage 2: clip → pitch contour (Praat To Pitch (ac)).
pub mod pitch;

// Stage 3: pitch contour → gesture slots (peaks, windows, room).
pub mod timing;

// Stage 4: slot windows of the clip → GeMAPS / eGeMAPS functionals (openSMILE-compatible).
pub mod gemaps;

// Offline: stroke intervals in motion capture.
pub mod segment;

// Offline: motion capture — skeletons, BVH read/write, forward kinematics, the body frame.
pub mod motion;

// Offline: the five expressive parameters of a stroke.
pub mod params;

// Offline: a procedural talking-gesture generator (BVH takes + strokes CSV for `db build`).
pub mod procedural;

// Offline: the gesture database table file — builder, memory-mapped reader, verify.
pub mod db;

// Stage 5: slot features → predicted expressive parameters.
pub mod model;

// Offline: paired speech + motion recordings → training data for the model.
pub mod training;

// Stage 6: predicted parameters → database strokes (rank search, transition choice).
pub mod matching;

// Stage 7: placed strokes → continuous animation (preparations, retractions, idle sway).
pub mod synth;

// Output: the Schedule JSON.
pub mod schedule;

// The default database and model compiled into the binary; where a command takes them from.
pub mod builtin;

// The engine's threads: a bounded set of rayon pools, one per concurrent call.
pub mod lanes;

// The whole pipeline, shared by the command line and the server.
pub mod pipeline;

// Looking at output: a contact sheet (PNG) and motion statistics of an animation and its Schedule.
pub mod preview;

// Front end: the command line.
pub mod cli;

// Front end: the HTTP service (axum/tokio) over the pipeline; the only module besides the CLI that
// knows about networking and async.
pub mod server;

/// A number for an error message: plain when it is of everyday size, else in scientific notation
/// (so that a hostile 1e-300 or 1e308 does not become a line of hundreds of digits).
pub(crate) fn readable_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
