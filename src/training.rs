//! Offline: paired speech + motion recordings → a [`TrainingSet`] for [`crate::model::train`]
//! (`docs/architecture.md` §7, "training windows").
//!
//! A manifest CSV lists one recording per row, `audio,bvh,strokes`, paths relative to the
//! manifest's folder; `strokes` is an annotation CSV (`start_s,end_s[,hand]` or with a `file`
//! column) or `auto` for [`crate::segment::auto_strokes`]. Audio and motion must share a time
//! base. For every stroke [s, e] the peak is taken at s + 0.55 (e − s), its feature window follows
//! §1 with the recording's other strokes' peaks as neighbours, and its five parameters come from
//! the motion. Targets are normalised like a database's (1st–99th percentile of the training
//! strokes → 0–1, clipped).

use std::path::{Path, PathBuf};

use crate::audio::{DecodeLimits, decode_file};
use crate::csv_records::Records;
use crate::db::ingest::{InputFile, load_sources};
use crate::gemaps::{Extractor, SampleRange};
use crate::model::TrainingSet;
use crate::motion::JointMap;
use crate::params::{PARAMETER_COUNT, stroke_params};
use crate::segment::{AutoStrokeSettings, auto_strokes, read_annotation_csv};
use crate::timing::{STROKE_SHARE_BEFORE_PEAK, slots_at_peaks};

/// One row of a manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The speech.
    pub audio: PathBuf,
    /// The time-aligned motion.
    pub bvh: PathBuf,
    /// An annotation CSV, or `None` for automatic strokes.
    pub strokes: Option<PathBuf>,
}

/// Why training data could not be assembled.
#[derive(Debug, thiserror::Error)]
pub enum TrainingDataError {
    /// The manifest cannot be read.
    #[error("cannot read manifest {path}: {source}")]
    Io {
        /// The manifest.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A malformed manifest line.
    #[error("manifest line {line}: {message}")]
    Manifest {
        /// 1-based line.
        line: usize,
        /// What was expected and found.
        message: String,
    },
    /// A recording's audio, motion or strokes could not be used.
    #[error("recording {index} ({path}): {message}")]
    Recording {
        /// 0-based row of the recording.
        index: usize,
        /// The file at fault.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// The manifest's columns, in order.
const MANIFEST_HEADER: [&str; 3] = ["audio", "bvh", "strokes"];

/// Reads a manifest CSV with the header `audio,bvh,strokes`. Blank lines and lines that start
/// with `#` are skipped; cells may be quoted (a path with a comma).
///
/// # Errors
/// [`TrainingDataError`] naming the line and what was expected.
pub fn read_manifest(path: &Path) -> Result<Vec<Recording>, TrainingDataError> {
    let text = std::fs::read_to_string(path).map_err(|source| TrainingDataError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_manifest(&text, path.parent().unwrap_or(Path::new("")))
}

/// A manifest's text → its recordings, paths joined to `folder`.
fn parse_manifest(text: &str, folder: &Path) -> Result<Vec<Recording>, TrainingDataError> {
    let at = |line: usize, message: String| TrainingDataError::Manifest { line, message };
    let mut records = Records::with_comments(text);
    let mut header_line = None;
    let mut recordings = Vec::new();
    while let Some(record) = records.next_filled_record() {
        let record = record.map_err(|e| {
            let (line, column) = e.place();
            at(line, format!("column {column}: {e}"))
        })?;
        let line = record[0].line;
        let cells: Vec<&str> = record.iter().map(|f| f.text.trim()).collect();
        if header_line.is_none() {
            if cells != MANIFEST_HEADER {
                return Err(at(
                    line,
                    format!(
                        "expected the header audio,bvh,strokes, found {:?}",
                        cells.join(",")
                    ),
                ));
            }
            header_line = Some(line);
            continue;
        }
        if cells.len() != MANIFEST_HEADER.len() {
            return Err(at(
                line,
                format!(
                    "expected 3 cells audio,bvh,strokes, found {}: {:?}",
                    cells.len(),
                    cells.join(",")
                ),
            ));
        }
        if let Some((field, name)) = record
            .iter()
            .zip(MANIFEST_HEADER)
            .find(|(f, _)| f.text.trim().is_empty())
        {
            return Err(at(
                line,
                format!(
                    "column {}: {name}: expected a path, found an empty cell",
                    field.column
                ),
            ));
        }
        let [audio, bvh, strokes] = [cells[0], cells[1], cells[2]];
        recordings.push(Recording {
            audio: folder.join(audio),
            bvh: folder.join(bvh),
            strokes: (!strokes.eq_ignore_ascii_case("auto")).then(|| folder.join(strokes)),
        });
    }
    let Some(header_line) = header_line else {
        return Err(at(
            1,
            "expected the header audio,bvh,strokes, found an empty file".to_owned(),
        ));
    };
    if recordings.is_empty() {
        return Err(at(
            header_line + 1,
            "the manifest lists no recordings".to_owned(),
        ));
    }
    Ok(recordings)
}

/// The cross-validation group of each manifest row: rows that share an audio or a motion file
/// (compared as canonical paths) are one recording, so that a file listed twice is never in
/// training and held out at once. A group is named by its first row.
fn recording_groups(recordings: &[Recording]) -> Vec<usize> {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let keys: Vec<(PathBuf, PathBuf)> = recordings
        .iter()
        .map(|r| (canon(&r.audio), canon(&r.bvh)))
        .collect();
    // Union–find over the rows, each root the smallest row of its group.
    let mut parent: Vec<usize> = (0..keys.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for i in 0..keys.len() {
        for j in 0..i {
            if keys[i].0 == keys[j].0 || keys[i].1 == keys[j].1 {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    (0..keys.len()).map(|i| root(&mut parent, i)).collect()
}

/// Features and normalised parameters of every usable stroke of every recording.
///
/// # Errors
/// [`TrainingDataError`] naming the recording and file at fault.
pub fn training_set(
    recordings: &[Recording],
    extractor: &Extractor,
    joint_map: &JointMap,
    progress: &(dyn Fn() + Sync),
) -> Result<TrainingSet, TrainingDataError> {
    let mut data = TrainingSet::default();
    let mut raw_targets: Vec<[f64; PARAMETER_COUNT]> = Vec::new();
    let groups = recording_groups(recordings);
    for (index, recording) in recordings.iter().enumerate() {
        let fail = |path: &Path, message: String| TrainingDataError::Recording {
            index,
            path: path.display().to_string(),
            message,
        };
        let clip = decode_file(&recording.audio, &DecodeLimits::default())
            .map_err(|e| fail(&recording.audio, e.to_string()))?;
        let input = InputFile {
            given: recording.bvh.display().to_string(),
            path: recording.bvh.clone(),
        };
        let source = load_sources(&[input], joint_map, &|| {})
            .map_err(|e| fail(&recording.bvh, e.to_string()))?
            .pop()
            .ok_or_else(|| fail(&recording.bvh, "no motion".to_owned()))?;
        let fps = source.motion.fps();
        let intervals: Vec<(f64, f64)> = match &recording.strokes {
            Some(csv) => read_annotation_csv(csv)
                .map_err(|e| fail(csv, e.to_string()))?
                .iter()
                .map(|s| (s.start_s, s.end_s))
                .collect(),
            None => auto_strokes(
                &source.track.wrist_track(),
                &AutoStrokeSettings::single_movements(),
            )
            .iter()
            .map(|s| (s.start_s, s.end_s))
            .collect(),
        };
        // Strokes whose speech lies outside the recording's audio cannot be described.
        let duration_s = clip.duration_s();
        let intervals: Vec<(f64, f64)> = intervals
            .into_iter()
            .filter(|&(s, e)| s >= 0.0 && e <= duration_s && e > s)
            .collect();
        let peaks: Vec<f64> = intervals
            .iter()
            .map(|&(s, e)| s + STROKE_SHARE_BEFORE_PEAK * (e - s))
            .collect();
        let mut order: Vec<usize> = (0..peaks.len()).collect();
        order.sort_by(|&a, &b| peaks[a].total_cmp(&peaks[b]));
        let sorted_peaks: Vec<f64> = order.iter().map(|&i| peaks[i]).collect();
        let slots = slots_at_peaks(&sorted_peaks, duration_s);
        // The windows `generate` analyses (start on the 10 ms grid), so that a model is fitted
        // to exactly the features it will be given.
        let windows: Vec<SampleRange> = slots
            .iter()
            .map(|s| {
                SampleRange::clipped(s.window.start_s, s.window.end_s, clip.samples().len())
                    .on_frame_grid()
            })
            .collect();
        let features = extractor.extract_segments(clip.samples(), &windows);
        for (slot_index, &i) in order.iter().enumerate() {
            let (s, e) = intervals[i];
            let f0 = (s * fps).round() as usize;
            let f1 = ((e * fps).round() as usize).min(source.track.frames.saturating_sub(1));
            let Ok(params) = stroke_params(&source.track, f0, f1) else {
                continue;
            };
            data.features.push(features[slot_index].clone());
            raw_targets.push(params.values);
            data.recording.push(groups[index]);
        }
        progress();
    }
    data.targets = normalize_targets(&raw_targets);
    Ok(data)
}

/// Each parameter's 1st–99th percentile over the strokes → 0–1, clipped (NaN stays NaN).
fn normalize_targets(raw: &[[f64; PARAMETER_COUNT]]) -> Vec<[f64; 5]> {
    let bounds: Vec<(f64, f64)> = (0..PARAMETER_COUNT)
        .map(|p| {
            let mut known: Vec<f64> = raw.iter().map(|r| r[p]).filter(|v| v.is_finite()).collect();
            known.sort_by(f64::total_cmp);
            (
                crate::stats::quantile(&known, 0.01),
                crate::stats::quantile(&known, 0.99),
            )
        })
        .collect();
    raw.iter()
        .map(|r| {
            std::array::from_fn(|p| {
                let (lo, hi) = bounds[p];
                let v = r[p];
                if !v.is_finite() {
                    f64::NAN
                } else if hi > lo {
                    ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
                } else {
                    0.5
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_sharing_a_file_are_one_cross_validation_group() {
        let dir = tempfile::tempdir().unwrap();
        let row = |audio: &str, bvh: &str| Recording {
            audio: dir.path().join(audio),
            bvh: dir.path().join(bvh),
            strokes: None,
        };
        for name in [
            "a.wav", "b.wav", "c.wav", "d.wav", "x.bvh", "y.bvh", "z.bvh", "w.bvh",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let mut twice = row("a.wav", "x.bvh");
        // The same file by another spelling of its path.
        twice.audio = dir.path().join("./a.wav");
        let rows = [
            row("a.wav", "x.bvh"),
            row("b.wav", "y.bvh"),
            twice,
            row("c.wav", "y.bvh"),
            row("d.wav", "w.bvh"),
            row("c.wav", "z.bvh"),
        ];
        assert_eq!(recording_groups(&rows), [0, 1, 0, 1, 4, 1]);
    }

    #[test]
    fn manifests_are_read_relative_to_their_folder_with_line_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pairs.csv");
        std::fs::write(
            &path,
            "audio,bvh,strokes\na.wav,a.bvh,auto\nb.wav,b.bvh,b.csv\n",
        )
        .unwrap();
        let recordings = read_manifest(&path).unwrap();
        assert_eq!(recordings.len(), 2);
        assert_eq!(recordings[0].audio, dir.path().join("a.wav"));
        assert_eq!(recordings[0].strokes, None);
        assert_eq!(recordings[1].strokes, Some(dir.path().join("b.csv")));

        std::fs::write(&path, "audio,bvh\na.wav,a.bvh\n").unwrap();
        assert!(matches!(
            read_manifest(&path),
            Err(TrainingDataError::Manifest { line: 1, .. })
        ));
        std::fs::write(&path, "audio,bvh,strokes\na.wav,,auto\n").unwrap();
        assert!(matches!(
            read_manifest(&path),
            Err(TrainingDataError::Manifest { line: 2, .. })
        ));
        std::fs::write(&path, "audio,bvh,strokes\n").unwrap();
        assert!(read_manifest(&path).is_err());
    }

    #[test]
    fn manifest_errors_name_the_column_and_quoted_paths_are_read() {
        let folder = Path::new("data");
        let e = parse_manifest("audio,bvh,strokes\n# take 2\n\na.wav, ,auto\n", folder)
            .expect_err("empty bvh");
        assert_eq!(
            e.to_string(),
            "manifest line 4: column 7: bvh: expected a path, found an empty cell"
        );
        let e = parse_manifest("audio,bvh,strokes\n\"a.wav,x.bvh,auto\n", folder)
            .expect_err("open quote");
        assert_eq!(
            e.to_string(),
            "manifest line 2: column 1: quoted field is never closed"
        );
        let recordings = parse_manifest(
            "\u{feff}audio,bvh,strokes\r\n\"a, b.wav\",b.bvh,AUTO\r\n",
            folder,
        )
        .expect("valid");
        assert_eq!(recordings[0].audio, folder.join("a, b.wav"));
        assert_eq!(recordings[0].strokes, None);
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_manifests_never_panic(text in "\\PC{0,120}") {
            let _ = parse_manifest(&text, Path::new(""));
        }

        #[test]
        fn truncated_manifests_never_panic(cut in 0usize..80) {
            let text = "audio,bvh,strokes\n\"a.wav\",b.bvh,auto\n# x\nc.wav,d.bvh,e.csv\n";
            let cut = (0..=cut.min(text.len())).rev().find(|&c| text.is_char_boundary(c)).unwrap_or(0);
            let _ = parse_manifest(&text[..cut], Path::new(""));
        }
    }

    #[test]
    fn targets_are_normalised_like_a_database() {
        let raw: Vec<[f64; 5]> = (0..101)
            .map(|i| [i as f64, 5.0, -(i as f64), f64::NAN, i as f64 * 2.0])
            .collect();
        let t = normalize_targets(&raw);
        assert!((t[50][0] - 0.5).abs() < 1e-12);
        assert_eq!(t[0][0], 0.0);
        assert_eq!(t[100][0], 1.0);
        assert_eq!(t[10][1], 0.5, "a constant parameter sits in the middle");
        assert!(t[10][3].is_nan());
        assert!(t[0][2] > t[100][2]);
    }
}
