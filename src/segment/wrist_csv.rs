//! The wrist-position CSV that `expressgesture segment` reads → [`WristTrack`].
//!
//! Header `time,lx,ly,lz,rx,ry,rz` (exactly these columns, in this order), one row per motion
//! frame: time in seconds, then the left and right wrist positions. Positions may be in any unit
//! (metres, centimetres, Kinect units): [`auto_strokes`](super::auto_strokes) measures speed
//! relative to the recording's own speed distribution, so only the times matter for its output.
//! Time steps must be uniform — within 1 % of the mean step — because the detector's durations
//! count frames; a recording with dropped frames must be resampled first. The input is untrusted:
//! every problem is a [`WristCsvError`] with its line and column.

use super::WristTrack;
use crate::csv_records::{Records, SyntaxError};

/// The header the wrist CSV must have.
pub const WRIST_CSV_HEADER: [&str; 7] = ["time", "lx", "ly", "lz", "rx", "ry", "rz"];

/// How far a time step may stray from the mean step, relative to it.
const STEP_TOLERANCE: f64 = 0.01;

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
    /// The header is not `time,lx,ly,lz,rx,ry,rz`.
    #[error("expected the header `time,lx,ly,lz,rx,ry,rz`, found `{found}`")]
    BadHeader {
        /// The header row as read.
        found: String,
    },
    /// A row does not have seven cells.
    #[error("expected 7 fields (time,lx,ly,lz,rx,ry,rz), found {found}")]
    FieldCount {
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
    /// Times do not increase.
    #[error("time: expected a time after the previous row's {previous} s, found {found} s")]
    NotIncreasing {
        /// The previous row's time.
        previous: f64,
        /// This row's time.
        found: f64,
    },
    /// A time step differs from the others.
    #[error(
        "time: expected uniform steps of {expected_s:.6} s (±1 %), found a step of {found_s:.6} s; \
         resample to a constant frame rate first"
    )]
    NonUniformStep {
        /// The median step over the file.
        expected_s: f64,
        /// This row's step.
        found_s: f64,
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

/// Parses a wrist-position CSV into a [`WristTrack`] whose `fps` is 1 / the mean time step.
/// Positions are kept as given (see the module doc on units).
///
/// # Errors
/// A [`WristCsvError`] for a wrong header, a bad cell, decreasing or non-uniform times, or fewer
/// than two rows.
pub fn parse_wrist_csv(bytes: &[u8]) -> Result<WristTrack, WristCsvError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
        err(line, None, WristCsvErrorKind::NotUtf8)
    })?;
    let mut records = Records::new(text);
    let header_line = match records.next_filled_record() {
        None => return Err(err(1, None, WristCsvErrorKind::TooShort { found: 0 })),
        Some(record) => {
            let record = record?;
            let names: Vec<&str> = record.iter().map(|f| f.text.trim()).collect();
            if names.len() != WRIST_CSV_HEADER.len()
                || names
                    .iter()
                    .zip(WRIST_CSV_HEADER)
                    .any(|(a, b)| !a.eq_ignore_ascii_case(b))
            {
                return Err(err(
                    record[0].line,
                    None,
                    WristCsvErrorKind::BadHeader {
                        found: names.join(","),
                    },
                ));
            }
            record[0].line
        }
    };
    let mut times: Vec<(f64, usize)> = Vec::new();
    let mut left = Vec::new();
    let mut right = Vec::new();
    while let Some(record) = records.next_filled_record() {
        let record = record?;
        let line = record[0].line;
        if record.len() != WRIST_CSV_HEADER.len() {
            return Err(err(
                line,
                None,
                WristCsvErrorKind::FieldCount {
                    found: record.len(),
                },
            ));
        }
        let mut values = [0.0; 7];
        for ((value, field), name) in values.iter_mut().zip(record).zip(WRIST_CSV_HEADER) {
            let text = field.text.trim();
            *value = text
                .parse::<f64>()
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
                })?;
        }
        if let Some(&(previous, _)) = times.last()
            && values[0] <= previous
        {
            return Err(err(
                line,
                Some(record[0].column),
                WristCsvErrorKind::NotIncreasing {
                    previous,
                    found: values[0],
                },
            ));
        }
        times.push((values[0], line));
        left.push([values[1], values[2], values[3]]);
        right.push([values[4], values[5], values[6]]);
    }
    if times.len() < 2 {
        return Err(err(
            times.last().map_or(header_line, |t| t.1),
            None,
            WristCsvErrorKind::TooShort { found: times.len() },
        ));
    }
    let n = times.len();
    // The median step is the frame time; comparing against it (not the mean) points the error at
    // the row after a dropped frame rather than at the first row.
    let mut steps: Vec<f64> = times.windows(2).map(|p| p[1].0 - p[0].0).collect();
    steps.sort_by(f64::total_cmp);
    let frame_step = steps[steps.len() / 2];
    for pair in times.windows(2) {
        let step = pair[1].0 - pair[0].0;
        if (step - frame_step).abs() > STEP_TOLERANCE * frame_step {
            return Err(err(
                pair[1].1,
                Some(1),
                WristCsvErrorKind::NonUniformStep {
                    expected_s: frame_step,
                    found_s: step,
                },
            ));
        }
    }
    let mean_step = (times[n - 1].0 - times[0].0) / (n - 1) as f64;
    Ok(WristTrack {
        fps: 1.0 / mean_step,
        left,
        right,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const HEADER: &str = "time,lx,ly,lz,rx,ry,rz\n";

    #[test]
    fn rows_become_wrist_positions_at_the_file_frame_rate() {
        let text = format!("{HEADER}0,1,2,3,4,5,6\n0.04,1.5,2,3,4,5,7\n0.08,1,2,3,4,5,6\n");
        let track = parse_wrist_csv(text.as_bytes()).expect("valid");
        assert!((track.fps - 25.0).abs() < 1e-9);
        assert_eq!(track.left[1], [1.5, 2.0, 3.0]);
        assert_eq!(track.right[1], [4.0, 5.0, 7.0]);
        assert_eq!(track.left.len(), 3);
    }

    #[test]
    fn a_dropped_frame_is_refused_with_its_line() {
        let text =
            format!("{HEADER}0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n0.3,0,0,0,0,0,0\n0.4,0,0,0,0,0,0\n");
        let e = parse_wrist_csv(text.as_bytes()).expect_err("gap");
        assert_eq!(e.line, 4);
        assert!(matches!(e.kind, WristCsvErrorKind::NonUniformStep { .. }));
        assert!(e.to_string().contains("resample"), "{e}");
    }

    #[test]
    fn a_wrong_header_says_what_was_expected() {
        let e = parse_wrist_csv(b"t,x,y\n0,0,0\n").expect_err("header");
        assert_eq!(e.line, 1);
        assert!(e.to_string().contains("time,lx,ly,lz,rx,ry,rz"), "{e}");
    }

    #[test]
    fn a_bad_cell_is_reported_at_its_line_and_column() {
        let text = format!("{HEADER}0,0,0,0,0,0,0\n0.1,0,0,oops,0,0,0\n");
        let e = parse_wrist_csv(text.as_bytes()).expect_err("cell");
        assert_eq!((e.line, e.column), (3, Some(9)));
        assert!(e.to_string().contains("lz"), "{e}");
    }

    #[test]
    fn times_must_increase() {
        let text = format!("{HEADER}0.1,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n");
        let e = parse_wrist_csv(text.as_bytes()).expect_err("time");
        assert!(matches!(e.kind, WristCsvErrorKind::NotIncreasing { .. }));
    }

    #[test]
    fn a_single_row_has_no_frame_rate() {
        let text = format!("{HEADER}0,0,0,0,0,0,0\n");
        let e = parse_wrist_csv(text.as_bytes()).expect_err("short");
        assert_eq!(e.kind, WristCsvErrorKind::TooShort { found: 1 });
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse_wrist_csv(&bytes);
        }

        #[test]
        fn truncated_files_never_panic(cut in 0usize..200) {
            let text = format!("{HEADER}0,0,0,0,1,1,1\n0.5,\"1\",2,3,4,5,6\n1.0,1,2,3,4,5,6\n");
            let cut = cut.min(text.len());
            let _ = parse_wrist_csv(&text.as_bytes()[..cut]);
        }
    }
}
