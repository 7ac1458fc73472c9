//! Stroke intervals: from annotation files, or found automatically in wrist trajectories.
//!
//! Three ways in, one shape out. [`read_annotation_csv`] and [`read_eaf`] read what people
//! annotated (annotation CSV, ELAN tier) into [`AnnotatedStroke`]s; [`auto_strokes`] finds strokes
//! in a [`WristTrack`] from the wrists' speed and distance from rest (the method, its thresholds
//! and its measured accuracy are in `docs/segmentation.md`); [`parse_wrist_csv`] reads the wrist-position CSV that
//! `expressgesture segment` accepts. [`write_strokes_csv`] prints strokes as `start_s,end_s,hand`,
//! which [`parse_annotation_csv`] reads back.

mod annotation;
mod auto;
mod wrist_csv;

pub use annotation::{
    AnnotatedStroke, AnnotationError, ParseError, ParseErrorKind, parse_annotation_csv, parse_eaf,
    parse_hand, read_annotation_csv, read_eaf,
};
pub use auto::{AutoStrokeSettings, SettingsError, auto_strokes};
pub use wrist_csv::{WristCsvError, WristCsvErrorKind, parse_wrist_csv};

pub use crate::motion::{Hand, WristTrack};

/// One stroke, in seconds on its recording's time base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeInterval {
    /// Start of the stroke, in seconds.
    pub start_s: f64,
    /// End of the stroke, in seconds.
    pub end_s: f64,
    /// The hand (or hands) that move.
    pub hand: Hand,
}

/// Strokes as CSV `start_s,end_s,hand` with a header row, one stroke per line, times in seconds
/// with millisecond precision — the output of `expressgesture segment`.
pub fn write_strokes_csv(strokes: &[StrokeInterval]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("start_s,end_s,hand\n");
    for s in strokes {
        // Writing to a String cannot fail.
        let _ = writeln!(out, "{:.3},{:.3},{}", s.start_s, s.end_s, s.hand.as_str());
    }
    out
}
