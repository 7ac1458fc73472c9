//! Stroke intervals: from annotation files, or found automatically in wrist trajectories.
//!
//! Three ways in, one shape out. [`read_annotation_csv`] and [`read_eaf`] read what people
//! annotated (annotation CSV, ELAN tier) into [`AnnotatedStroke`]s; [`auto_strokes`] finds strokes
//! in a [`WristTrack`] from the wrists' speed and distance from rest (the method, its thresholds
//! and its measured accuracy are in `docs/segmentation.md`); [`parse_wrist_csv`] reads the
//! wrist-position CSV that `expressgesture segment` accepts, resampling irregular time steps.
//! [`write_strokes_csv`] prints strokes as `start_s,end_s,hand`, which [`parse_annotation_csv`]
//! reads back; [`write_strokes_csv_on`] prints them on a wrist CSV's own clock and unit.

mod annotation;
mod auto;
mod wrist_csv;

pub use annotation::{
    AnnotatedStroke, AnnotationError, ParseError, ParseErrorKind, parse_annotation_csv, parse_eaf,
    parse_hand, read_annotation_csv, read_eaf,
};
pub use auto::{AutoStrokeSettings, SettingsError, auto_strokes};
pub use wrist_csv::{
    Resampling, TimeUnit, WristCsvError, WristCsvErrorKind, WristCsvSettings, WristRecording,
    parse_wrist_csv,
};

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
/// with millisecond precision — the output of `expressgesture segment` for a BVH.
pub fn write_strokes_csv(strokes: &[StrokeInterval]) -> String {
    write_strokes_csv_on(strokes, TimeUnit::Seconds, 0.0)
}

/// Strokes found on a track whose frame 0 is at `start_s` seconds of an input's clock, written
/// on that clock in its `unit`: `start_s,end_s,hand` with millisecond precision for seconds,
/// `start_ms,end_ms,hand` or `start_clock,end_clock,hand` in whole milliseconds otherwise.
pub fn write_strokes_csv_on(strokes: &[StrokeInterval], unit: TimeUnit, start_s: f64) -> String {
    use std::fmt::Write as _;
    let name = unit.as_str();
    let mut out = format!("start_{name},end_{name},hand\n");
    let decimals = if unit == TimeUnit::Seconds { 3 } else { 0 };
    for s in strokes {
        let [start, end] = [s.start_s, s.end_s].map(|t| unit.from_seconds(start_s + t));
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{start:.decimals$},{end:.decimals$},{}",
            s.hand.as_str()
        );
    }
    out
}
