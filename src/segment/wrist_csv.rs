//! The wrist-position CSV that `expressgesture segment` reads → a [`WristRecording`].
//!
//! The header names the columns; the reader takes the time and the two wrists by name and ignores
//! every other column (a Kinect export's hands, head, spine or phase labels):
//!
//! - time: `time` or `timestamp`, counted in a [`TimeUnit`] the caller names (seconds,
//!   milliseconds, or a clock written as `[H]MMSSmmm` digits, as in the UCI gesture-phase files);
//! - left wrist `lx,ly,lz` (or `lwx,lwy,lwz`), right wrist `rx,ry,rz` (or `rwx,rwy,rwz`);
//! - optionally the spine `sx,sy,sz`, as a Kinect export has it: when all three are present the
//!   wrists are taken relative to it row by row, which puts a track recorded in the sensor's
//!   coordinates into the body frame the detector expects.
//!
//! Positions may be in any unit (metres, centimetres, Kinect units):
//! [`auto_strokes`](super::auto_strokes) measures speed relative to the recording's own speed
//! distribution. They are body-relative (or the spine is given) with Y up, or Y down when
//! [`WristCsvSettings::y_down`] says so (a Kinect's image axes), since the detector finds the
//! rest position among the lowest hands. Times must increase. Sensors drop and jitter frames, and the detector's
//! durations count frames, so a recording whose steps are not uniform (within 1 % of the median
//! step) is resampled to its median step by linear interpolation; a gap longer than
//! [`WristCsvSettings::max_gap_s`] is refused, because interpolation would invent the motion in
//! it. The track starts at the first row; [`WristRecording::input_time`] turns a time on the
//! track back into the input's own clock and unit. The input is untrusted: every problem is a
//! [`WristCsvError`] with its line and column.

use std::fmt;
use std::str::FromStr;

use super::WristTrack;
use crate::csv_records::{Field, Records, SyntaxError};

/// How far a time step may stray from the median step, relative to it, before the recording is
/// resampled.
const STEP_TOLERANCE: f64 = 0.01;

/// Resampling may make at most this many frames per row read (real dropped-frame tracks make
/// 1.1–1.3): it bounds the memory a hostile file can ask for.
const MAX_FRAMES_PER_ROW: usize = 2;

/// What the time column counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeUnit {
    /// Seconds.
    #[default]
    Seconds,
    /// Milliseconds.
    Milliseconds,
    /// A wall clock written as the digits `[H…]HMMSSmmm` (hours, minutes, seconds,
    /// milliseconds): 5759973 is 57 min 59.973 s, and the next frame 5800004. The UCI
    /// gesture-phase files count time this way; read as milliseconds they jump 40 s at every
    /// minute.
    Clock,
}

impl TimeUnit {
    /// The name used on the command line and in the output's column names: `s`, `ms`, `clock`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Seconds => "s",
            Self::Milliseconds => "ms",
            Self::Clock => "clock",
        }
    }

    /// A time cell's value in seconds, or `None` when it is not a time of this unit (a clock
    /// value that is fractional, negative or has minutes or seconds of 60 or more).
    pub fn to_seconds(self, value: f64) -> Option<f64> {
        match self {
            Self::Seconds => Some(value),
            Self::Milliseconds => Some(value / 1000.0),
            Self::Clock => {
                // Beyond 2^53 the digits are no longer exact.
                if !(0.0..9.0e15).contains(&value) || value.fract() != 0.0 {
                    return None;
                }
                let digits = value as u64;
                let (ms, seconds) = (digits % 1000, digits / 1000 % 100);
                let (minutes, hours) = (digits / 100_000 % 100, digits / 10_000_000);
                (seconds < 60 && minutes < 60)
                    .then(|| ((hours * 60 + minutes) * 60 + seconds) as f64 + ms as f64 / 1000.0)
            }
        }
    }

    /// Seconds as a value of this unit (a clock value to the nearest millisecond).
    pub fn from_seconds(self, seconds: f64) -> f64 {
        match self {
            Self::Seconds => seconds,
            Self::Milliseconds => seconds * 1000.0,
            Self::Clock => {
                let total_ms = (seconds * 1000.0).round().max(0.0) as u64;
                let (ms, total_s) = (total_ms % 1000, total_ms / 1000);
                let (s, total_min) = (total_s % 60, total_s / 60);
                let (min, h) = (total_min % 60, total_min / 60);
                (((h * 100 + min) * 100 + s) * 1000 + ms) as f64
            }
        }
    }

    /// A value of this unit for a message: `1.25 s`, `1250 ms`, `5759973 (0:57:59.973)`.
    fn describe(self, value: f64) -> String {
        match self {
            Self::Seconds => format!("{} s", crate::readable_number(value)),
            Self::Milliseconds => format!("{} ms", crate::readable_number(value)),
            Self::Clock => {
                let s = self.to_seconds(value).unwrap_or(f64::NAN);
                format!(
                    "{value} ({}:{:02}:{:06.3})",
                    (s / 3600.0).floor(),
                    (s / 60.0).floor() % 60.0,
                    s % 60.0
                )
            }
        }
    }
}

impl fmt::Display for TimeUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TimeUnit {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "s" => Ok(Self::Seconds),
            "ms" => Ok(Self::Milliseconds),
            "clock" => Ok(Self::Clock),
            _ => Err(format!(
                "expected a time unit `s`, `ms` or `clock`, found `{s}`"
            )),
        }
    }
}

/// How [`parse_wrist_csv`] reads times.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristCsvSettings {
    /// What the time column counts.
    pub time_unit: TimeUnit,
    /// The longest step between two rows, in seconds, that resampling may bridge.
    pub max_gap_s: f64,
    /// The Y axis points down (a Kinect's image axes): Y is negated on reading.
    pub y_down: bool,
}

impl Default for WristCsvSettings {
    /// Seconds; gaps up to 0.5 s (15 frames at 30 fps, longer than the detector's bridged pause
    /// of 0.2 s, shorter than a stroke).
    fn default() -> Self {
        Self {
            time_unit: TimeUnit::Seconds,
            max_gap_s: 0.5,
            y_down: false,
        }
    }
}

/// A wrist CSV as read: the track at a uniform frame rate and where it sits on the input's clock.
#[derive(Debug, Clone, PartialEq)]
pub struct WristRecording {
    /// The wrists at uniform steps; frame 0 is the first row.
    pub track: WristTrack,
    /// The first row's time on the input's clock, in seconds.
    pub start_s: f64,
    /// The unit of the input's time column.
    pub time_unit: TimeUnit,
    /// How the rows were resampled, when their steps were not uniform.
    pub resampled: Option<Resampling>,
    /// The wrists were taken relative to the spine columns `sx,sy,sz`.
    pub relative_to_spine: bool,
}

impl WristRecording {
    /// A time on the track (seconds from frame 0) on the input's clock, in the input's unit.
    pub fn input_time(&self, track_s: f64) -> f64 {
        self.time_unit.from_seconds(self.start_s + track_s)
    }
}

/// What resampling did: rows with steps from `min_step_s` to `max_step_s` became `frames`
/// frames at `step_s`, the median step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resampling {
    /// Data rows read.
    pub rows: usize,
    /// Frames of the resampled track.
    pub frames: usize,
    /// The shortest step between rows, seconds.
    pub min_step_s: f64,
    /// The longest step between rows, seconds.
    pub max_step_s: f64,
    /// The resampled track's step (the rows' median step), seconds.
    pub step_s: f64,
}

/// A malformed wrist CSV at `line` (and `column`, 1-based characters, when it applies).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}{}: {kind}", column.map(|c| format!(", column {c}")).unwrap_or_default())]
pub struct WristCsvError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column in characters, when the problem is at one place in the line.
    pub column: Option<usize>,
    /// What was wrong.
    pub kind: WristCsvErrorKind,
}

/// The ways a wrist CSV can be malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WristCsvErrorKind {
    /// The bytes are not UTF-8.
    #[error("expected UTF-8 text, found invalid bytes")]
    NotUtf8,
    /// The header lacks a column the reader needs.
    #[error(
        "expected a header naming time,lx,ly,lz,rx,ry,rz (or timestamp and lwx…rwz), \
         found `{found}` without `{missing}`"
    )]
    BadHeader {
        /// The header row as read.
        found: String,
        /// The first column not found.
        missing: &'static str,
    },
    /// The header names some of the spine columns but not all three.
    #[error(
        "expected the spine columns sx,sy,sz together (the wrists are taken relative to them), \
         found `{found}` without `{missing}`"
    )]
    IncompleteSpine {
        /// The header row as read.
        found: String,
        /// The first spine column not found.
        missing: &'static str,
    },
    /// The header names a needed column twice.
    #[error("column `{name}` appears twice in the header")]
    DuplicateColumn {
        /// The column's name as written.
        name: String,
    },
    /// A row does not have as many cells as the header.
    #[error("expected {expected} fields as in the header, found {found}")]
    FieldCount {
        /// Cells in the header.
        expected: usize,
        /// Cells found.
        found: usize,
    },
    /// A cell is not a finite number.
    #[error("{column_name}: expected a finite number, found `{found}`")]
    BadNumber {
        /// The column's header name.
        column_name: &'static str,
        /// The cell's text.
        found: String,
    },
    /// A time cell is a number but not a time of the unit asked for.
    #[error("time: expected a time in {unit} (`[H]MMSSmmm` digits for `clock`), found `{found}`")]
    BadTime {
        /// The unit asked for.
        unit: TimeUnit,
        /// The cell's text.
        found: String,
    },
    /// Times do not increase.
    #[error("time: expected a time after the previous row's {previous}, found {found}")]
    NotIncreasing {
        /// The previous row's time, with its unit.
        previous: String,
        /// This row's time, with its unit.
        found: String,
    },
    /// Two rows lie further apart than resampling may bridge.
    #[error(
        "time: a gap of {gap_s:.3} s from {from} to {to} is longer than the {limit_s} s that \
         resampling bridges; split the recording there{hint}"
    )]
    GapTooLong {
        /// The earlier row's time, with its unit.
        from: String,
        /// This row's time, with its unit.
        to: String,
        /// The gap, seconds.
        gap_s: f64,
        /// The limit, seconds.
        limit_s: f64,
        /// A suggestion when the gap looks like a misread clock.
        hint: &'static str,
    },
    /// The steps are so irregular that resampling to the median step would invent most frames.
    #[error(
        "time: resampling {rows} rows to their median step of {step_s:.6} s would make {frames} \
         frames; expected steps mostly alike (at most {MAX_FRAMES_PER_ROW} frames per row)"
    )]
    IrregularSteps {
        /// Data rows read.
        rows: usize,
        /// Frames resampling would make.
        frames: usize,
        /// The median step, seconds.
        step_s: f64,
    },
    /// Fewer than two frames: no frame rate can be derived.
    #[error("expected at least 2 rows of wrist positions, found {found}")]
    TooShort {
        /// Data rows found.
        found: usize,
    },
    /// A quoted cell is never closed.
    #[error("quoted field is never closed")]
    UnterminatedQuote,
    /// Text follows a closing quote.
    #[error("expected `,` or a line end after a closing quote, found `{found}`")]
    CharAfterQuote {
        /// The character found.
        found: char,
    },
}

fn err(line: usize, column: Option<usize>, kind: WristCsvErrorKind) -> WristCsvError {
    WristCsvError { line, column, kind }
}

impl From<SyntaxError> for WristCsvError {
    fn from(e: SyntaxError) -> Self {
        match e {
            SyntaxError::UnterminatedQuote { line, column } => {
                err(line, Some(column), WristCsvErrorKind::UnterminatedQuote)
            }
            SyntaxError::CharAfterQuote {
                line,
                column,
                found,
            } => err(
                line,
                Some(column),
                WristCsvErrorKind::CharAfterQuote { found },
            ),
        }
    }
}

/// The columns the reader needs, in the order it stores them, with the names each may have.
const NEEDED: [(&str, &[&str]); 7] = [
    ("time", &["time", "timestamp"]),
    ("lx", &["lx", "lwx"]),
    ("ly", &["ly", "lwy"]),
    ("lz", &["lz", "lwz"]),
    ("rx", &["rx", "rwx"]),
    ("ry", &["ry", "rwy"]),
    ("rz", &["rz", "rwz"]),
];

/// The spine columns that, all three present, make the wrists relative to the spine.
const SPINE: [(&str, &[&str]); 3] = [("sx", &["sx"]), ("sy", &["sy"]), ("sz", &["sz"])];

/// Where the header names a column of `aliases`, or `None`.
///
/// # Errors
/// [`WristCsvErrorKind::DuplicateColumn`] when it is named twice.
fn find_column(record: &[Field], aliases: &[&str]) -> Result<Option<usize>, WristCsvError> {
    let mut found = record.iter().enumerate().filter(|(_, f)| {
        aliases
            .iter()
            .any(|a| a.eq_ignore_ascii_case(f.text.trim()))
    });
    let first = found.next().map(|(i, _)| i);
    if let Some((_, twice)) = found.next() {
        return Err(err(
            twice.line,
            Some(twice.column),
            WristCsvErrorKind::DuplicateColumn {
                name: twice.text.trim().to_owned(),
            },
        ));
    }
    Ok(first)
}

/// Parses a wrist-position CSV into a [`WristRecording`] whose track is uniform: at the rows' own
/// frame rate (1 / the mean step) when their steps are uniform, else resampled to the median step.
/// Positions are kept in their unit; they are made relative to the spine columns when the header
/// has them, and Y is negated with [`WristCsvSettings::y_down`] (see the module doc).
///
/// # Errors
/// A [`WristCsvError`] for a header without the needed columns or with only some of the spine
/// columns, a bad cell, decreasing times, a gap longer than `settings.max_gap_s`, or fewer than
/// two rows.
pub fn parse_wrist_csv(
    bytes: &[u8],
    settings: &WristCsvSettings,
) -> Result<WristRecording, WristCsvError> {
    let unit = settings.time_unit;
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
        err(line, None, WristCsvErrorKind::NotUtf8)
    })?;
    let mut records = Records::new(text);
    let (header_line, width, positions, spine) = match records.next_filled_record() {
        None => return Err(err(1, None, WristCsvErrorKind::TooShort { found: 0 })),
        Some(record) => {
            let record = record?;
            let header = || {
                let names: Vec<&str> = record.iter().map(|f| f.text.trim()).collect();
                names.join(",")
            };
            let mut positions = [0usize; 7];
            for ((name, aliases), position) in NEEDED.iter().zip(&mut positions) {
                *position = find_column(record, aliases)?.ok_or_else(|| {
                    err(
                        record[0].line,
                        None,
                        WristCsvErrorKind::BadHeader {
                            found: header(),
                            missing: name,
                        },
                    )
                })?;
            }
            let mut spine = [None; 3];
            for (column, (_, aliases)) in spine.iter_mut().zip(SPINE) {
                *column = find_column(record, aliases)?;
            }
            let spine = match spine {
                [Some(x), Some(y), Some(z)] => Some([x, y, z]),
                [None, None, None] => None,
                _ => {
                    let k = spine.iter().position(Option::is_none).unwrap_or(0);
                    return Err(err(
                        record[0].line,
                        None,
                        WristCsvErrorKind::IncompleteSpine {
                            found: header(),
                            missing: SPINE[k].0,
                        },
                    ));
                }
            };
            (record[0].line, record.len(), positions, spine)
        }
    };
    let y_sign = if settings.y_down { -1.0 } else { 1.0 };
    // Rows as read: time in seconds on the input's clock, its line, and both wrists.
    let mut times: Vec<(f64, usize)> = Vec::new();
    let mut left = Vec::new();
    let mut right = Vec::new();
    while let Some(record) = records.next_filled_record() {
        let record = record?;
        let line = record[0].line;
        if record.len() != width {
            return Err(err(
                line,
                None,
                WristCsvErrorKind::FieldCount {
                    expected: width,
                    found: record.len(),
                },
            ));
        }
        let mut values = [0.0; 7];
        for ((value, &position), (name, _)) in values.iter_mut().zip(&positions).zip(NEEDED) {
            *value = number(&record[position], name)?;
        }
        let time_field = &record[positions[0]];
        let time_s = unit.to_seconds(values[0]).ok_or_else(|| {
            err(
                time_field.line,
                Some(time_field.column),
                WristCsvErrorKind::BadTime {
                    unit,
                    found: time_field.text.trim().to_owned(),
                },
            )
        })?;
        if let Some(&(previous_s, _)) = times.last() {
            if time_s <= previous_s {
                return Err(err(
                    line,
                    Some(time_field.column),
                    WristCsvErrorKind::NotIncreasing {
                        previous: unit.describe(unit.from_seconds(previous_s)),
                        found: unit.describe(values[0]),
                    },
                ));
            }
            let gap_s = time_s - previous_s;
            if gap_s > settings.max_gap_s {
                return Err(err(
                    line,
                    Some(time_field.column),
                    WristCsvErrorKind::GapTooLong {
                        from: unit.describe(unit.from_seconds(previous_s)),
                        to: unit.describe(values[0]),
                        gap_s,
                        limit_s: settings.max_gap_s,
                        hint: clock_hint(unit, gap_s),
                    },
                ));
            }
        }
        let origin = match spine {
            Some(columns) => {
                let mut origin = [0.0; 3];
                for ((value, &position), (name, _)) in origin.iter_mut().zip(&columns).zip(SPINE) {
                    *value = number(&record[position], name)?;
                }
                origin
            }
            None => [0.0; 3],
        };
        let body =
            |x: f64, y: f64, z: f64| [x - origin[0], y_sign * (y - origin[1]), z - origin[2]];
        times.push((time_s, line));
        left.push(body(values[1], values[2], values[3]));
        right.push(body(values[4], values[5], values[6]));
    }
    if times.len() < 2 {
        return Err(err(
            times.last().map_or(header_line, |t| t.1),
            None,
            WristCsvErrorKind::TooShort { found: times.len() },
        ));
    }
    let n = times.len();
    let start_s = times[0].0;
    let mut steps: Vec<f64> = times.windows(2).map(|p| p[1].0 - p[0].0).collect();
    steps.sort_by(f64::total_cmp);
    let median_step = steps[steps.len() / 2];
    let (min_step, max_step) = (steps[0], steps[steps.len() - 1]);
    let uniform =
        (max_step - median_step).max(median_step - min_step) <= STEP_TOLERANCE * median_step;
    if uniform {
        let mean_step = (times[n - 1].0 - start_s) / (n - 1) as f64;
        return Ok(WristRecording {
            track: WristTrack {
                fps: 1.0 / mean_step,
                left,
                right,
            },
            start_s,
            time_unit: unit,
            resampled: None,
            relative_to_spine: spine.is_some(),
        });
    }
    let row_times: Vec<f64> = times.iter().map(|t| t.0).collect();
    let frames = ((row_times[n - 1] - start_s) / median_step + 1e-9).floor();
    if frames >= (MAX_FRAMES_PER_ROW * n) as f64 {
        return Err(err(
            times[n - 1].1,
            None,
            WristCsvErrorKind::IrregularSteps {
                rows: n,
                frames: frames as usize + 1,
                step_s: median_step,
            },
        ));
    }
    let frames = frames as usize + 1;
    let track = WristTrack {
        fps: 1.0 / median_step,
        left: resample(&row_times, &left, median_step, frames),
        right: resample(&row_times, &right, median_step, frames),
    };
    Ok(WristRecording {
        track,
        start_s,
        time_unit: unit,
        resampled: Some(Resampling {
            rows: n,
            frames,
            min_step_s: min_step,
            max_step_s: max_step,
            step_s: median_step,
        }),
        relative_to_spine: spine.is_some(),
    })
}

/// A cell of column `name` as a finite number.
fn number(field: &Field, name: &'static str) -> Result<f64, WristCsvError> {
    let text = field.text.trim();
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| {
            err(
                field.line,
                Some(field.column),
                WristCsvErrorKind::BadNumber {
                    column_name: name,
                    found: text.to_owned(),
                },
            )
        })
}

/// The advice for a gap that reading a `[H]MMSSmmm` clock as milliseconds makes: 40 s and a
/// little, at a minute's end.
fn clock_hint(unit: TimeUnit, gap_s: f64) -> &'static str {
    if unit == TimeUnit::Milliseconds && (40.0..41.0).contains(&gap_s) {
        " (a jump of 40 s is a minute boundary of a clock written as MMSSmmm digits: read the \
         times as `clock`)"
    } else {
        ""
    }
}

/// `points` sampled at `times` (increasing), linearly interpolated at `frames` instants
/// `times[0] + k·step`.
fn resample(times: &[f64], points: &[[f64; 3]], step: f64, frames: usize) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(frames);
    let mut j = 0;
    for k in 0..frames {
        let t = times[0] + k as f64 * step;
        while j + 2 < times.len() && times[j + 1] < t {
            j += 1;
        }
        let (a, b) = (j, (j + 1).min(times.len() - 1));
        let w = if times[b] > times[a] {
            ((t - times[a]) / (times[b] - times[a])).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push([0, 1, 2].map(|c| points[a][c] + (points[b][c] - points[a][c]) * w));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const HEADER: &str = "time,lx,ly,lz,rx,ry,rz\n";

    fn parse(text: &str) -> Result<WristRecording, WristCsvError> {
        parse_wrist_csv(text.as_bytes(), &WristCsvSettings::default())
    }

    fn parse_in(text: &str, time_unit: TimeUnit) -> Result<WristRecording, WristCsvError> {
        let settings = WristCsvSettings {
            time_unit,
            ..WristCsvSettings::default()
        };
        parse_wrist_csv(text.as_bytes(), &settings)
    }

    #[test]
    fn rows_become_wrist_positions_at_the_file_frame_rate() {
        let text = format!("{HEADER}0,1,2,3,4,5,6\n0.04,1.5,2,3,4,5,7\n0.08,1,2,3,4,5,6\n");
        let recording = parse(&text).expect("valid");
        let track = &recording.track;
        assert!((track.fps - 25.0).abs() < 1e-9);
        assert_eq!(track.left[1], [1.5, 2.0, 3.0]);
        assert_eq!(track.right[1], [4.0, 5.0, 7.0]);
        assert_eq!(track.left.len(), 3);
        assert_eq!(recording.resampled, None);
    }

    #[test]
    fn a_dropped_frame_is_resampled_to_the_median_step() {
        let text = format!(
            "{HEADER}10,0,0,0,0,0,0\n10.1,1,0,0,0,0,0\n10.3,3,0,0,0,0,0\n10.4,4,0,0,0,0,0\n"
        );
        let recording = parse(&text).expect("resampled");
        let track = &recording.track;
        assert!((track.fps - 10.0).abs() < 1e-9, "{}", track.fps);
        let x: Vec<f64> = track.left.iter().map(|p| p[0]).collect();
        assert_eq!(x.len(), 5);
        for (got, want) in x.iter().zip([0.0, 1.0, 2.0, 3.0, 4.0]) {
            assert!((got - want).abs() < 1e-9, "{x:?}");
        }
        let r = recording.resampled.expect("reported");
        assert_eq!((r.rows, r.frames), (4, 5));
        assert!((r.max_step_s - 0.2).abs() < 1e-9);
        // Times on the track map back onto the input's clock.
        assert!((recording.input_time(0.2) - 10.2).abs() < 1e-9);
    }

    #[test]
    fn a_gap_longer_than_the_limit_is_refused_with_its_times() {
        let text = format!("{HEADER}0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n0.9,0,0,0,0,0,0\n");
        let e = parse(&text).expect_err("gap");
        assert_eq!((e.line, e.column), (4, Some(1)));
        assert!(
            matches!(e.kind, WristCsvErrorKind::GapTooLong { .. }),
            "{e}"
        );
        let message = e.to_string();
        assert!(
            message.contains("a gap of 0.800 s from 0.1 s to 0.9 s is longer than the 0.5 s"),
            "{message}"
        );
    }

    #[test]
    fn a_clock_read_as_milliseconds_is_recognised_at_the_minute() {
        let text =
            format!("{HEADER}5759940,0,0,0,0,0,0\n5759973,0,0,0,0,0,0\n5800004,0,0,0,0,0,0\n");
        let e = parse_in(&text, TimeUnit::Milliseconds).expect_err("40 s jump");
        assert!(e.to_string().contains("read the times as `clock`"), "{e}");
        let recording = parse_in(&text, TimeUnit::Clock).expect("31 and 33 ms steps");
        assert!((recording.start_s - (57.0 * 60.0 + 59.94)).abs() < 1e-9);
        assert_eq!(recording.input_time(0.064), 5800004.0);
    }

    #[test]
    fn clock_digits_round_trip_and_refuse_impossible_times() {
        for digits in [0.0, 5759973.0, 5800004.0, 125959999.0] {
            let s = TimeUnit::Clock.to_seconds(digits).expect("a clock time");
            assert_eq!(TimeUnit::Clock.from_seconds(s), digits);
        }
        for bad in [5760000.0, 6000000.0, 12.5, -1.0, f64::NAN] {
            assert_eq!(TimeUnit::Clock.to_seconds(bad), None, "{bad}");
        }
        let text = format!("{HEADER}5759973,0,0,0,0,0,0\n5760006,0,0,0,0,0,0\n");
        let e = parse_in(&text, TimeUnit::Clock).expect_err("60 s");
        assert_eq!((e.line, e.column), (3, Some(1)));
        assert!(matches!(e.kind, WristCsvErrorKind::BadTime { .. }), "{e}");
    }

    #[test]
    fn kinect_columns_are_found_by_name_and_others_ignored() {
        let text = "lhx,lwx,lwy,lwz,rwx,rwy,rwz,timestamp,phase\n\
                    9,1,2,3,4,5,6,1000,Rest\n9,1,2,3,4,5,7,1033,Stroke\n";
        let recording = parse_in(text, TimeUnit::Milliseconds).expect("valid");
        assert_eq!(recording.track.right[1], [4.0, 5.0, 7.0]);
        assert!((recording.start_s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_spine_columns_make_the_wrists_body_relative_and_y_down_is_turned_up() {
        let text = "lwx,lwy,lwz,sx,sy,sz,rwx,rwy,rwz,timestamp\n\
                    5,6,7,4,4,4,6,7,8,1000\n5,6,7,5,5,5,6,7,8,1033\n";
        let recording = parse_in(text, TimeUnit::Milliseconds).expect("valid");
        assert!(recording.relative_to_spine);
        assert_eq!(recording.track.left, vec![[1.0, 2.0, 3.0], [0.0, 1.0, 2.0]]);
        assert_eq!(recording.track.right[0], [2.0, 3.0, 4.0]);
        let settings = WristCsvSettings {
            time_unit: TimeUnit::Milliseconds,
            y_down: true,
            ..WristCsvSettings::default()
        };
        let flipped = parse_wrist_csv(text.as_bytes(), &settings).expect("valid");
        assert_eq!(flipped.track.left[0], [1.0, -2.0, 3.0]);
        // Without the spine, positions are kept as given.
        assert!(
            !parse(&format!("{HEADER}0,1,2,3,4,5,6\n0.1,1,2,3,4,5,6\n"))
                .expect("valid")
                .relative_to_spine
        );
    }

    #[test]
    fn a_spine_named_in_part_is_refused_with_the_missing_column() {
        let e = parse("time,lx,ly,lz,rx,ry,rz,sx,sy\n0,0,0,0,0,0,0,0,0\n").expect_err("no sz");
        assert_eq!(e.line, 1);
        assert!(
            matches!(
                e.kind,
                WristCsvErrorKind::IncompleteSpine { missing: "sz", .. }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("sx,sy,sz together"), "{e}");
        let text = "time,lx,ly,lz,rx,ry,rz,sx,sy,sz\n0,0,0,0,0,0,0,0,x,0\n";
        let e = parse(text).expect_err("bad spine cell");
        assert_eq!((e.line, e.column), (2, Some(17)));
        assert!(e.to_string().contains("sy"), "{e}");
    }

    #[test]
    fn a_header_without_a_wrist_says_what_was_expected() {
        let e = parse("time,lx,ly,lz,rx,ry\n0,0,0,0,0,0\n").expect_err("no rz");
        assert_eq!(e.line, 1);
        assert!(e.to_string().contains("time,lx,ly,lz,rx,ry,rz"), "{e}");
        assert!(e.to_string().contains("without `rz`"), "{e}");
        let e = parse("time,lx,ly,lz,rx,ry,rz,lwx\n").expect_err("twice");
        assert_eq!((e.line, e.column), (1, Some(24)));
    }

    #[test]
    fn a_bad_cell_is_reported_at_its_line_and_column() {
        let text = format!("{HEADER}0,0,0,0,0,0,0\n0.1,0,0,oops,0,0,0\n");
        let e = parse(&text).expect_err("cell");
        assert_eq!((e.line, e.column), (3, Some(9)));
        assert!(e.to_string().contains("lz"), "{e}");
    }

    #[test]
    fn times_must_increase() {
        let text = format!("{HEADER}0.1,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n");
        let e = parse(&text).expect_err("time");
        assert!(matches!(e.kind, WristCsvErrorKind::NotIncreasing { .. }));
    }

    #[test]
    fn steps_too_irregular_to_resample_are_refused() {
        let text = format!(
            "{HEADER}0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n0.002,0,0,0,0,0,0\n0.4,0,0,0,0,0,0\n"
        );
        let e = parse(&text).expect_err("401 frames from 4 rows");
        assert!(
            matches!(e.kind, WristCsvErrorKind::IrregularSteps { .. }),
            "{e}"
        );
    }

    #[test]
    fn a_single_row_has_no_frame_rate() {
        let text = format!("{HEADER}0,0,0,0,0,0,0\n");
        let e = parse(&text).expect_err("short");
        assert_eq!(e.kind, WristCsvErrorKind::TooShort { found: 1 });
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            for time_unit in [TimeUnit::Seconds, TimeUnit::Milliseconds, TimeUnit::Clock] {
                let settings = WristCsvSettings { time_unit, ..WristCsvSettings::default() };
                let _ = parse_wrist_csv(&bytes, &settings);
            }
        }

        #[test]
        fn truncated_files_never_panic(cut in 0usize..200) {
            let rows = "0,0,0,0,1,1,1\n0.5,\"1\",2,3,4,5,6\n0.6,1,2,3,4,5,6\n1.0,1,2,3,4,5,6\n";
            let plain = format!("{HEADER}{rows}");
            let spine = format!("time,lx,ly,lz,rx,ry,rz,sx,sy,sz\n{}", rows.replace('\n', ",1,2,3\n"));
            for text in [plain, spine] {
                let cut = cut.min(text.len());
                let settings = WristCsvSettings { y_down: true, ..WristCsvSettings::default() };
                let _ = parse_wrist_csv(&text.as_bytes()[..cut], &settings);
            }
        }

        /// Resampled or not, the track spans the rows' time and no more.
        #[test]
        fn the_track_spans_the_rows(steps in proptest::collection::vec(0.02f64..0.05, 2..40)) {
            let mut text = String::from(HEADER);
            let mut t = 3.0;
            for (i, step) in steps.iter().enumerate() {
                text.push_str(&format!("{t},{i},0,0,0,0,0\n"));
                t += step;
            }
            let last = t - steps[steps.len() - 1];
            let recording = parse(&text).expect("valid");
            let frames = recording.track.left.len();
            let end = (frames - 1) as f64 / recording.track.fps;
            prop_assert!(recording.start_s + end <= last + 1e-9);
            prop_assert!(recording.start_s + end + 1.0 / recording.track.fps > last - 1e-9);
        }
    }
}
