//! ExpressGesture: co-speech gesture animation from speech audio by database matching
//! (Ferstl, Neff & McDonnell, CAVW 2021).
//!
//! The modules follow the data flow of `docs/architecture.md` §1: decode the audio, track its
//! pitch, place gesture slots at pitch peaks, describe each slot's speech with GeMAPS features,
//! predict expressive parameters, search the gesture database, and synthesise the animation.
//! The engine is synchronous and deterministic; only `cli` knows about processes and files.

#![warn(missing_docs)]
#![deny(unsafe_code)]

// Stage 1: bytes → mono 16 kHz clip.
pub mod audio;

// Stage 2: clip → pitch contour (Praat To Pitch (ac)).
pub mod pitch;

// Stage 3: pitch contour → gesture slots (peaks, windows, room).
pub mod timing;

// Offline: stroke intervals in motion capture.
pub mod segment;

// Stage 5: slot features → predicted expressive parameters.
pub mod model;

// Stage 6: predicted parameters → database strokes (rank search, transition choice).
pub mod matching;

// Stage 7: placed strokes → continuous animation (preparations, retractions, idle sway).
pub mod synth;

// Output: the Schedule JSON.
pub mod schedule;

// The whole pipeline, shared by the command line and the server.
pub mod pipeline;

// Front end: the command line.
pub mod cli;

// Front end: the HTTP service (axum/tokio) over the pipeline; the only module besides the CLI that
// knows about networking and async.
pub mod server;
