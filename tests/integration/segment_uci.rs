//! Integration tests of stroke intervals: the readers and `expressgesture segment` on the
//! fixture files in `tests/fixtures/segment/` (see `tests/fixtures/README-segment.md`),
//! automatic strokes against expert labels, and the stroke count of the Bandai-Namco takes that
//! the default database is built from.
//!
//! The expert labels are those of the UCI Gesture Phase Segmentation recordings
//! (Madeo, Lima & Peres 2013; Wagner et al. 2014; CC BY 4.0) in `../shared/data/gesture_phase_uci`.
//!
//! Each `*_raw.csv` holds Kinect wrist, head and spine positions per frame with the expert phase
//! label (Rest, Preparation, Stroke, Hold, Retraction) and a timestamp written as clock digits
//! `MMSSmmm`. The test turns every recording into a [`WristTrack`] the way a caller would (wrists
//! relative to the spine, Y up) and lets [`parse_wrist_csv`] resample the rows' irregular steps
//! on their own clock; runs [`auto_strokes`], and scores the strokes against the labelled Stroke
//! runs: stroke-level F1 where a prediction matches a label one-to-one at IoU ≥ 0.5, greedy by
//! best IoU, hands ignored. The numbers are printed per video and per person, with thresholds
//! chosen on one person scored on the other; `expressgesture segment` also runs on the files as
//! distributed. `docs/segmentation.md` §3 records the numbers.

use std::path::{Path, PathBuf};

use expressgesture::motion;
use expressgesture::segment::{
    AnnotationError, AutoStrokeSettings, Hand, StrokeInterval, TimeUnit, WristCsvErrorKind,
    WristCsvSettings, WristTrack, auto_strokes, parse_wrist_csv, read_annotation_csv, read_eaf,
};

const VIDEOS: [&str; 5] = ["a1", "a2", "a3", "b1", "b3"];

/// The two people of the recordings and their videos.
const PEOPLE: [(&str, &[&str]); 2] = [("A", &["a1", "a2", "a3"]), ("B", &["b1", "b3"])];

/// Regression floors for the mean F1 over the five videos, on the rows' own clock (measured
/// 0.240 and 0.329, docs/segmentation.md §3; the earlier 0.25 / 0.34 were measured with the
/// timestamps misread as milliseconds, which split a1, a3 and b1 at their minute boundaries).
const DEFAULT_FLOOR: f64 = 0.23;
const UNSPLIT_FLOOR: f64 = 0.32;

fn data_dir() -> Option<PathBuf> {
    crate::helpers::shared("data/gesture_phase_uci").filter(|dir| dir.join("a1_raw.csv").is_file())
}

/// One UCI recording as a caller of the wrist reader has it: the track the reader made from the
/// rows' own clock, and the labelled Stroke runs in seconds on that track.
struct Recording {
    track: WristTrack,
    labelled: Vec<(f64, f64)>,
}

/// Column of the spine joint (`sx`) and of the left and right wrists (`lwx`, `rwx`) in a
/// `*_raw.csv` row; 18 is the timestamp, 19 the phase.
const SPINE: usize = 9;
const LEFT_WRIST: usize = 12;
const RIGHT_WRIST: usize = 15;

/// Reads a `*_raw.csv` through [`parse_wrist_csv`]: wrists relative to the spine with Y up (the
/// body frame a [`WristTrack`] is in; Kinect y grows downwards), times as written (a `clock`).
fn read_raw(path: &Path) -> Recording {
    let text = std::fs::read_to_string(path).expect("readable UCI file");
    let mut csv = String::from("time,lx,ly,lz,rx,ry,rz\n");
    let mut phases: Vec<(f64, bool)> = Vec::new();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 20, "{}: {line}", path.display());
        let v: Vec<f64> = cells[..18]
            .iter()
            .map(|c| c.trim().parse().expect("number"))
            .collect();
        let rel = |k: usize| {
            let s = SPINE;
            format!(
                "{},{},{}",
                v[k] - v[s],
                -(v[k + 1] - v[s + 1]),
                v[k + 2] - v[s + 2]
            )
        };
        let stamp = cells[18].trim();
        csv.push_str(&format!(
            "{stamp},{},{}\n",
            rel(LEFT_WRIST),
            rel(RIGHT_WRIST)
        ));
        let time_s = TimeUnit::Clock
            .to_seconds(stamp.parse().expect("timestamp"))
            .expect("clock digits");
        phases.push((time_s, cells[19].trim() == "Stroke"));
    }
    let settings = WristCsvSettings {
        time_unit: TimeUnit::Clock,
        ..WristCsvSettings::default()
    };
    let recording = parse_wrist_csv(csv.as_bytes(), &settings).expect("the reader takes it");
    let t0 = recording.start_s;
    let mut labelled = Vec::new();
    let mut run: Option<f64> = None;
    for (k, &(time_s, stroke)) in phases.iter().enumerate() {
        match (stroke, run) {
            (true, None) => run = Some(time_s - t0),
            (false, Some(s)) => {
                labelled.push((s, phases[k - 1].0 - t0));
                run = None;
            }
            _ => {}
        }
    }
    if let Some(s) = run {
        labelled.push((s, phases[phases.len() - 1].0 - t0));
    }
    Recording {
        track: recording.track,
        labelled,
    }
}

fn read_all(dir: &Path) -> Vec<(&'static str, Recording)> {
    VIDEOS
        .iter()
        .map(|&video| (video, read_raw(&dir.join(format!("{video}_raw.csv")))))
        .collect()
}

fn iou(a: (f64, f64), b: (f64, f64)) -> f64 {
    let inter = (a.1.min(b.1) - a.0.max(b.0)).max(0.0);
    let union = a.1.max(b.1) - a.0.min(b.0);
    if union > 0.0 { inter / union } else { 0.0 }
}

/// One-to-one matches at IoU ≥ 0.5, greedy by best IoU.
fn matches(predicted: &[StrokeInterval], labelled: &[(f64, f64)]) -> usize {
    let mut pairs = Vec::new();
    for (i, p) in predicted.iter().enumerate() {
        for (j, &l) in labelled.iter().enumerate() {
            let u = iou((p.start_s, p.end_s), l);
            if u >= 0.5 {
                pairs.push((u, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let (mut used_p, mut used_l) = (vec![false; predicted.len()], vec![false; labelled.len()]);
    let mut count = 0;
    for (_, i, j) in pairs {
        if !used_p[i] && !used_l[j] {
            used_p[i] = true;
            used_l[j] = true;
            count += 1;
        }
    }
    count
}

fn f1(matched: usize, predicted: usize, labelled: usize) -> f64 {
    if matched == 0 {
        return 0.0;
    }
    let precision = matched as f64 / predicted as f64;
    let recall = matched as f64 / labelled as f64;
    2.0 * precision * recall / (precision + recall)
}

/// Matched, predicted and labelled strokes of `settings` on one recording.
fn counts(recording: &Recording, settings: &AutoStrokeSettings) -> (usize, usize, usize) {
    let strokes = auto_strokes(&recording.track, settings);
    for pair in strokes.windows(2) {
        assert!(pair[0].end_s <= pair[1].start_s, "{pair:?}");
    }
    (
        matches(&strokes, &recording.labelled),
        strokes.len(),
        recording.labelled.len(),
    )
}

/// The mean per-video F1 of `settings` over `videos`.
fn mean_f1(
    recordings: &[(&str, Recording)],
    videos: &[&str],
    settings: &AutoStrokeSettings,
) -> f64 {
    let scores: Vec<f64> = recordings
        .iter()
        .filter(|(video, _)| videos.contains(video))
        .map(|(_, r)| {
            let (m, p, l) = counts(r, settings);
            f1(m, p, l)
        })
        .collect();
    scores.iter().sum::<f64>() / scores.len() as f64
}

/// Prints the per-video and per-person F1 of `settings`; returns the mean over the videos.
fn score(recordings: &[(&str, Recording)], settings: &AutoStrokeSettings, name: &str) -> f64 {
    println!("{name}\nvideo  labelled  predicted  matched  F1");
    for (video, recording) in recordings {
        let (m, p, l) = counts(recording, settings);
        println!("{video:5}  {l:8}  {p:9}  {m:7}  {:.2}", f1(m, p, l));
    }
    for (person, videos) in PEOPLE {
        println!(
            "person {person}: mean F1 {:.3}",
            mean_f1(recordings, videos, settings)
        );
    }
    let mean = mean_f1(recordings, &VIDEOS, settings);
    println!("mean F1 {mean:.3}\n");
    mean
}

#[test]
fn automatic_strokes_are_scored_against_expert_labels() {
    let Some(dir) = data_dir() else {
        println!("skipped: ../shared/data not present");
        return;
    };
    let recordings = read_all(&dir);
    let mean = score(
        &recordings,
        &AutoStrokeSettings::default(),
        "default settings",
    );
    assert!(
        mean >= DEFAULT_FLOOR,
        "mean stroke F1 {mean:.3} fell below {DEFAULT_FLOOR}"
    );
    // Annotators label a run of repeated beats as one stroke; without the split at 2 s (which
    // the gesture database needs) and with the annotators' minimum length the match is closer.
    let mean = score(
        &recordings,
        &unsplit(),
        "max_stroke_s = inf, min_stroke_s = 0.5",
    );
    assert!(
        mean >= UNSPLIT_FLOOR,
        "mean stroke F1 {mean:.3} fell below {UNSPLIT_FLOOR}"
    );
    // Single movements cut the annotators' strokes into beats: reported, not a target.
    score(
        &recordings,
        &AutoStrokeSettings::single_movements(),
        "AutoStrokeSettings::single_movements()",
    );
}

fn unsplit() -> AutoStrokeSettings {
    AutoStrokeSettings {
        max_stroke_s: f64::INFINITY,
        min_stroke_s: 0.5,
        ..AutoStrokeSettings::default()
    }
}

/// The thresholds the shipped ones were chosen among (docs/segmentation.md §2), coarsely.
fn threshold_grid() -> Vec<AutoStrokeSettings> {
    let mut grid = Vec::new();
    for enter_speed in [0.25, 0.35, 0.45] {
        for core_distance in [0.4, 0.55, 0.7] {
            for min_stroke_s in [0.3, 0.5] {
                for max_stroke_s in [2.0, f64::INFINITY] {
                    grid.push(AutoStrokeSettings {
                        enter_speed,
                        core_distance,
                        min_stroke_s,
                        max_stroke_s,
                        ..AutoStrokeSettings::default()
                    });
                }
            }
        }
    }
    grid
}

/// Leave one person out: thresholds chosen on one person (the best of the grid by mean F1 over
/// their videos), scored on the other. Printed per person beside the in-person score, with every
/// setting's score on each person (docs/segmentation.md §3 reads them).
#[test]
fn thresholds_chosen_on_one_person_are_scored_on_the_other() {
    let Some(dir) = data_dir() else {
        println!("skipped: ../shared/data not present");
        return;
    };
    let recordings = read_all(&dir);
    let grid = threshold_grid();
    let people: Vec<Vec<f64>> = PEOPLE
        .iter()
        .map(|(_, videos)| {
            grid.iter()
                .map(|s| mean_f1(&recordings, videos, s))
                .collect()
        })
        .collect();
    let best = |k: usize| -> usize {
        let scores = &people[k];
        let mut best = 0;
        for (i, &s) in scores.iter().enumerate() {
            if s > scores[best] {
                best = i;
            }
        }
        best
    };
    println!("settings (enter, core, min, max)  F1 on A  F1 on B");
    for (i, s) in grid.iter().enumerate() {
        println!(
            "{:.2}, {:.2}, {:.1}, {:4}              {:.3}    {:.3}",
            s.enter_speed,
            s.core_distance,
            s.min_stroke_s,
            s.max_stroke_s,
            people[0][i],
            people[1][i]
        );
    }
    let b_not_below_a = (0..grid.len())
        .filter(|&i| people[1][i] >= people[0][i])
        .count();
    println!(
        "settings scoring B at least as high as A: {b_not_below_a} of {}\n",
        grid.len()
    );
    println!("built on  scored on  settings (enter, core, min, max)  F1 built-on  F1 held-out");
    let mut held_out_vs_built_on = [(0.0, 0.0); 2];
    for (k, (person, videos)) in PEOPLE.iter().enumerate() {
        let other = 1 - k;
        let chosen = best(other);
        let s = &grid[chosen];
        let (built_on, held_out) = (people[other][chosen], people[k][chosen]);
        held_out_vs_built_on[k] = (held_out, built_on);
        println!(
            "{:8}  {person:9}  {:.2}, {:.2}, {:.1}, {:4}            {built_on:.3}        \
             {held_out:.3}   (best on {person} itself: {:.3})",
            PEOPLE[other].0,
            s.enter_speed,
            s.core_distance,
            s.min_stroke_s,
            s.max_stroke_s,
            people[k][best(k)]
        );
        for (video, recording) in recordings.iter().filter(|(v, _)| videos.contains(v)) {
            let (m, p, l) = counts(recording, s);
            println!("    {video}: F1 {:.2}", f1(m, p, l));
        }
    }
    // Built on B, A held out does not do worse than B itself (0.261 against 0.210). The other
    // direction does not hold for any setting of the grid (printed above): B scores below A
    // whatever the thresholds, as docs/segmentation.md §3 explains.
    let (a_held_out, b_built_on) = held_out_vs_built_on[0];
    assert!(
        a_held_out >= b_built_on,
        "built on B: A held out scored {a_held_out:.3}, below B's own {b_built_on:.3}"
    );
}

#[test]
fn the_labels_are_read_as_the_dataset_documents_them() {
    let Some(dir) = data_dir() else {
        println!("skipped: ../shared/data not present");
        return;
    };
    // SOURCE.md: a1 has 12 Stroke segments, b3 has 14.
    for (video, expected) in [("a1", 12), ("b3", 14)] {
        let recording = read_raw(&dir.join(format!("{video}_raw.csv")));
        assert_eq!(recording.labelled.len(), expected, "{video}");
    }
}

fn fixture(name: &str) -> PathBuf {
    crate::helpers::fixture("segment", name)
}

#[test]
fn the_annotation_csv_fixture_reads_with_paths_next_to_it() {
    let strokes = read_annotation_csv(&fixture("strokes.csv")).expect("valid fixture");
    assert_eq!(strokes.len(), 3);
    assert_eq!(
        strokes[2].file.as_deref(),
        Some(fixture("takes/take 02, second.bvh").as_path())
    );
    assert_eq!((strokes[0].start_s, strokes[0].end_s), (1.25, 1.9));
    assert_eq!(strokes[0].hand, Some(Hand::Right));
    assert_eq!(strokes[0].speaker.as_deref(), Some("anna"));
    assert_eq!(strokes[1].label, None);
    assert_eq!(strokes[2].label.as_deref(), Some("points \"there\""));
}

#[test]
fn a_stroke_ending_before_it_starts_is_refused_with_its_place() {
    let e = read_annotation_csv(&fixture("strokes_bad_end.csv")).expect_err("bad end");
    assert!(
        e.to_string()
            .starts_with("line 3, column 25: expected start < end"),
        "{e}"
    );
}

#[test]
fn the_eaf_fixture_reads_its_stroke_tier() {
    let strokes = read_eaf(&fixture("gestures.eaf"), "Stroke").expect("valid fixture");
    let times: Vec<(f64, f64)> = strokes.iter().map(|s| (s.start_s, s.end_s)).collect();
    assert_eq!(times, vec![(1.25, 1.9), (2.5, 2.9)]);
    assert!(strokes.iter().all(|s| s.speaker.as_deref() == Some("anna")));
    match read_eaf(&fixture("gestures.eaf"), "Strokes") {
        Err(AnnotationError::UnknownTier { present, .. }) => {
            assert_eq!(present, vec!["Stroke".to_owned(), "Phase".to_owned()]);
        }
        other => panic!("expected an unknown-tier error, got {other:?}"),
    }
}

#[test]
fn the_wrist_fixture_has_its_two_strokes() {
    let bytes = std::fs::read(fixture("wrist_two_strokes.csv")).expect("fixture");
    let track = parse_wrist_csv(&bytes, &WristCsvSettings::default())
        .expect("valid fixture")
        .track;
    assert!((track.fps - 30.0).abs() < 0.01, "{}", track.fps);
    let strokes = auto_strokes(&track, &AutoStrokeSettings::default());
    assert_eq!(strokes.len(), 2, "{strokes:?}");
    for (s, truth) in strokes.iter().zip([(1.5, 1.9), (2.5, 2.9)]) {
        assert!(
            iou((s.start_s, s.end_s), truth) >= 0.5,
            "{s:?} vs {truth:?}"
        );
        assert_eq!(s.hand, Hand::Right);
    }
}

#[test]
fn a_wrist_csv_with_a_dropped_frame_is_resampled_and_a_long_gap_refused() {
    let bytes = std::fs::read(fixture("wrist_dropped_frame.csv")).expect("fixture");
    let recording =
        parse_wrist_csv(&bytes, &WristCsvSettings::default()).expect("one dropped frame");
    let resampled = recording.resampled.expect("resampled");
    assert_eq!((resampled.rows, resampled.frames), (58, 59));
    assert!(
        (recording.track.fps - 30.0).abs() < 0.05,
        "{}",
        recording.track.fps
    );
    let strict = WristCsvSettings {
        max_gap_s: 0.05,
        ..WristCsvSettings::default()
    };
    let e = parse_wrist_csv(&bytes, &strict).expect_err("gap over 0.05 s");
    assert_eq!(e.line, 42);
    assert!(
        matches!(e.kind, WristCsvErrorKind::GapTooLong { .. }),
        "{e}"
    );
}

fn segment_cli(args: &[&str]) -> (i32, String, String) {
    let out = crate::helpers::binary()
        .arg("segment")
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn parse_segment_output(csv: &str, header: &str) -> Vec<(f64, f64, String)> {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(header));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            assert_eq!(c.len(), 3, "{l}");
            (
                c[0].parse().expect("start"),
                c[1].parse().expect("end"),
                c[2].to_owned(),
            )
        })
        .collect()
}

#[test]
fn segment_prints_the_strokes_of_a_wrist_csv() {
    let path = fixture("wrist_two_strokes.csv");
    let (code, stdout, stderr) = segment_cli(&[path.to_str().expect("utf-8 path")]);
    assert_eq!(code, 0, "{stderr}");
    let strokes = parse_segment_output(&stdout, "start_s,end_s,hand");
    assert_eq!(strokes.len(), 2, "{stdout}");
    for ((start, end, hand), truth) in strokes.iter().zip([(1.5, 1.9), (2.5, 2.9)]) {
        assert!(iou((*start, *end), truth) >= 0.5, "{stdout}");
        assert_eq!(hand, "right");
    }
    // The output is an annotation CSV that `db build --strokes` reads back.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("strokes.csv");
    let (code, stdout_o, stderr) = segment_cli(&[
        path.to_str().expect("utf-8 path"),
        "-o",
        out.to_str().expect("utf-8 path"),
    ]);
    assert_eq!((code, stdout_o.as_str()), (0, ""), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out).expect("written"), stdout);
    let read_back = read_annotation_csv(&out).expect("reads back");
    assert_eq!(read_back.len(), 2);
    assert_eq!(read_back[0].hand, Some(Hand::Right));
}

#[test]
fn segment_reads_a_bvh_through_forward_kinematics() {
    let path = fixture("arm_two_strokes.bvh");
    let (code, stdout, stderr) = segment_cli(&[path.to_str().expect("utf-8 path")]);
    assert_eq!(code, 0, "{stderr}");
    let strokes = parse_segment_output(&stdout, "start_s,end_s,hand");
    assert_eq!(strokes.len(), 2, "{stdout}");
    for ((start, end, hand), truth) in strokes.iter().zip([(1.5, 2.0), (2.6, 3.1)]) {
        assert!(iou((*start, *end), truth) >= 0.5, "{stdout}");
        assert_eq!(hand, "right");
    }
    // The wrist CSV's options do not apply to a BVH: said, and the strokes are the same.
    let (code, stdout_y, stderr) = segment_cli(&[path.to_str().expect("utf-8 path"), "--y-down"]);
    assert_eq!((code, stdout_y.as_str()), (0, stdout.as_str()), "{stderr}");
    assert!(stderr.contains("apply to wrist CSVs"), "{stderr}");
}

#[test]
fn segment_refuses_bad_input_with_exit_2_and_one_error_line() {
    let dropped = fixture("wrist_dropped_frame.csv");
    let eaf = fixture("gestures.eaf");
    let missing = fixture("no_such_file.csv");
    for (path, says) in [
        (
            &dropped,
            "line 42, column 1: time: a gap of 0.067 s from 1.3 s to 1.3667 s",
        ),
        (&eaf, "not a BVH"),
        (&missing, "cannot read"),
    ] {
        let (code, stdout, stderr) =
            segment_cli(&[path.to_str().expect("utf-8 path"), "--max-gap-s", "0.05"]);
        assert_eq!(code, 2, "{stderr}");
        assert!(stdout.is_empty());
        let last = stderr.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error: ") && last.contains(says),
            "{stderr}"
        );
    }
}

/// `segment` on the UCI files exactly as distributed (absolute Kinect positions, y down, the
/// rows' own clock): it takes the wrists relative to the spine columns, resamples the rows
/// itself and answers on their clock.
#[test]
fn segment_reads_the_raw_uci_files_on_their_own_clock() {
    let Some(dir) = data_dir() else {
        println!("skipped: ../shared/data not present");
        return;
    };
    println!("raw file  rows' clock  strokes  matched  F1");
    for video in VIDEOS {
        let path = dir.join(format!("{video}_raw.csv"));
        let (code, stdout, stderr) = segment_cli(&[
            path.to_str().expect("utf-8 path"),
            "--time-unit",
            "clock",
            "--y-down",
            "-v",
        ]);
        assert_eq!(code, 0, "{video}: {stderr}");
        assert!(stderr.contains("resampled"), "{video}: {stderr}");
        assert!(
            stderr.contains("relative to the spine columns sx,sy,sz"),
            "{video}: {stderr}"
        );
        let text = std::fs::read_to_string(&path).expect("readable");
        let stamps: Vec<f64> = text
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').nth(18))
            .map(|c| c.trim().parse().expect("timestamp"))
            .collect();
        let seconds = |clock: f64| TimeUnit::Clock.to_seconds(clock).expect("clock digits");
        let (first, last) = (seconds(stamps[0]), seconds(stamps[stamps.len() - 1]));
        let strokes: Vec<StrokeInterval> =
            parse_segment_output(&stdout, "start_clock,end_clock,hand")
                .into_iter()
                .map(|(start, end, _)| StrokeInterval {
                    start_s: seconds(start) - first,
                    end_s: seconds(end) - first,
                    hand: Hand::Both,
                })
                .collect();
        for s in &strokes {
            assert!(
                s.start_s >= 0.0 && first + s.end_s <= last,
                "{video}: {s:?} outside {}–{}",
                stamps[0],
                stamps[stamps.len() - 1]
            );
        }
        // The file as distributed, read by the CLI (spine columns, Y down), is the track the
        // protocol above builds by hand: the same strokes, printed to the millisecond.
        let recording = read_raw(&path);
        let expected = auto_strokes(&recording.track, &AutoStrokeSettings::default());
        assert_eq!(strokes.len(), expected.len(), "{video}");
        for (s, e) in strokes.iter().zip(&expected) {
            assert!(
                (s.start_s - e.start_s).abs() < 1.5e-3 && (s.end_s - e.end_s).abs() < 1.5e-3,
                "{video}: {s:?} vs {e:?}"
            );
        }
        let m = matches(&strokes, &recording.labelled);
        println!(
            "{video:8}  {}–{}  {:7}  {m:7}  {:.2}",
            stamps[0],
            stamps[stamps.len() - 1],
            strokes.len(),
            f1(m, strokes.len(), recording.labelled.len())
        );
    }
}

#[test]
fn the_bandai_takes_give_enough_single_phase_strokes_for_the_default_database() {
    let Some(dir) = crate::helpers::shared("data/bandai_namco_gestures/manifest.csv")
        .and_then(|manifest| manifest.parent().map(Path::to_path_buf))
    else {
        println!("skipped: ../shared/data not present");
        return;
    };
    let mut files = Vec::new();
    for set in ["dataset-1", "dataset-2"] {
        for entry in std::fs::read_dir(dir.join(set)).expect("dataset folder") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "bvh") {
                files.push(path);
            }
        }
    }
    files.sort();
    assert_eq!(files.len(), 105);
    let mut tracks = Vec::new();
    for path in &files {
        let bytes = std::fs::read(path).expect("readable BVH");
        let source = motion::bvh::parse(&bytes).expect("valid BVH");
        let m = motion::layout::to_output_layout(&source).expect("convertible");
        let roles = motion::JointMap::default()
            .resolve(m.skeleton())
            .expect("Bandai joint names");
        let space = motion::BodySpace::resolve(&m, None, None).expect("centimetres");
        tracks.push(motion::wrist_track(&m, &roles, &space));
    }
    bandai_strokes("default settings", &tracks, &AutoStrokeSettings::default());
    let (_, single) = bandai_strokes(
        "single_movements()",
        &tracks,
        &AutoStrokeSettings::single_movements(),
    );
    assert!(single >= 0.85, "{single}");
}

/// Whether the active wrist's speed over `stroke` (3-frame moving average) rises above half
/// its maximum in exactly one run: one main speed peak, a single movement.
fn single_peak(track: &WristTrack, stroke: &StrokeInterval) -> bool {
    let f0 = (stroke.start_s * track.fps).round() as usize;
    let f1 = ((stroke.end_s * track.fps).round() as usize).min(track.left.len() - 1);
    let speeds = |p: &[[f64; 3]]| -> Vec<f64> {
        let raw: Vec<f64> = p[f0..=f1]
            .windows(2)
            .map(|w| {
                let d = [0, 1, 2].map(|k| w[1][k] - w[0][k]);
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() * track.fps
            })
            .collect();
        (0..raw.len())
            .map(|i| {
                let window = &raw[i.saturating_sub(1)..(i + 2).min(raw.len())];
                window.iter().sum::<f64>() / window.len() as f64
            })
            .collect()
    };
    let (l, r) = (speeds(&track.left), speeds(&track.right));
    let v = if l.iter().sum::<f64>() > r.iter().sum::<f64>() {
        l
    } else {
        r
    };
    let max = v.iter().copied().fold(0.0, f64::max);
    let above: Vec<bool> = v.iter().map(|&x| x >= 0.5 * max).collect();
    let runs = usize::from(above[0]) + above.windows(2).filter(|w| w[1] && !w[0]).count();
    runs == 1
}

/// Counts and checks the strokes of the Bandai takes; returns (strokes, fraction single-peak).
fn bandai_strokes(
    name: &str,
    tracks: &[WristTrack],
    settings: &AutoStrokeSettings,
) -> (usize, f64) {
    let mut durations = Vec::new();
    let mut single = 0;
    for (i, track) in tracks.iter().enumerate() {
        let strokes = auto_strokes(track, settings);
        for pair in strokes.windows(2) {
            assert!(pair[0].end_s <= pair[1].start_s, "{name}, take {i}");
        }
        single += strokes.iter().filter(|s| single_peak(track, s)).count();
        durations.extend(strokes.iter().map(|s| s.end_s - s.start_s));
    }
    assert!(
        durations.len() >= 300,
        "{name}: {} strokes",
        durations.len()
    );
    durations.sort_by(f64::total_cmp);
    let q = |p: f64| durations[((durations.len() - 1) as f64 * p).round() as usize];
    let single = single as f64 / durations.len() as f64;
    println!(
        "{name}: {} strokes from {} takes; duration min {:.2} s, quartiles {:.2} / {:.2} / {:.2}, \
         max {:.2} s; one main speed peak in {:.0} %",
        durations.len(),
        tracks.len(),
        durations[0],
        q(0.25),
        q(0.5),
        q(0.75),
        q(1.0),
        100.0 * single
    );
    assert!(durations[0] >= settings.min_stroke_s - 1e-9);
    (durations.len(), single)
}
