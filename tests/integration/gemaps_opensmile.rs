//! GeMAPSv01b / eGeMAPSv02 functionals against opensmile 2.6.0 (Python engine) on the committed
//! fixtures in `tests/fixtures/gemaps/` (see `tests/fixtures/README-gemaps.md` for their sources).
//!
//! The acceptance criteria are the project's, checked on read speech and on spontaneous-style
//! speech separately: over all segments of a collection, Pearson r ≥ 0.99 for at
//! least 95 % of the functionals and ≥ 0.95 for every one, and for at least 90 % of them a median
//! absolute error of at most 1 % of the reference's P90 − P10 spread.

use std::path::{Path, PathBuf};

use expressgesture::gemaps::{Extractor, FeatureSet, SampleRange};

use crate::helpers::{binary, decode};

fn fixture(name: &str) -> PathBuf {
    crate::helpers::fixture("gemaps", name)
}

fn samples(name: &str) -> Vec<f32> {
    decode(&fixture(name)).samples().to_vec()
}

/// Rows of a CSV with a header, as numbers ("nan" parses as NaN).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("fixture readable");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse::<f64>().expect("number"))
                .collect()
        })
        .collect();
    (header, rows)
}

/// Read speech: audiobook and newsreader recordings.
const READ: [&str; 4] = ["hifitts_a", "hifitts_b", "sonnet", "lj"];

/// Spontaneous-style speech (espeak-ng): hesitations, pauses, creaky and low or fast and high
/// voices, with 1.5 s windows that cut voiced runs at their edges.
const SPONTANEOUS: [&str; 3] = ["espeak_creaky", "espeak_fast", "espeak_slow"];

/// (ours, reference) per functional, pooled over every segment of `files`.
fn pooled(set: FeatureSet, files: &[&str]) -> (Vec<&'static str>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let names = set.names().to_vec();
    let ex = Extractor::new(set);
    let mut ours = vec![Vec::new(); names.len()];
    let mut refs = vec![Vec::new(); names.len()];
    for &file in files {
        let clip = samples(&format!("{file}.wav"));
        let (_, segs) = read_csv(&fixture(&format!("{file}.segments.csv")));
        let ranges: Vec<SampleRange> = segs
            .iter()
            .map(|s| SampleRange::from_seconds(s[0], s[1]).expect("valid segment"))
            .collect();
        let rows = ex.extract_segments(&clip, &ranges);
        let (header, ref_rows) =
            read_csv(&fixture(&format!("{file}.{}.csv", set.opensmile_name())));
        assert_eq!(
            &header[3..],
            names.as_slice(),
            "names and order as openSMILE"
        );
        assert_eq!(ref_rows.len(), rows.len());
        for (row, r) in rows.iter().zip(&ref_rows) {
            for (k, (&a, &b)) in row.iter().zip(&r[3..]).enumerate() {
                ours[k].push(a);
                refs[k].push(b);
            }
        }
    }
    (names, ours, refs)
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa == 0.0 || sbb == 0.0 {
        // A constant feature correlates perfectly only if it is the same constant.
        let same = a
            .iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-6 * y.abs().max(1.0));
        return if same { 1.0 } else { 0.0 };
    }
    sab / (saa.sqrt() * sbb.sqrt())
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

fn check_against_opensmile(set: FeatureSet, files: &[&str]) {
    let (names, ours, refs) = pooled(set, files);
    let n = names.len();
    let mut r_ok = 0;
    let mut spread_ok = 0;
    let mut report = Vec::new();
    for k in 0..n {
        assert!(
            ours[k].iter().all(|v| v.is_finite()),
            "{} not finite",
            names[k]
        );
        let r = pearson(&ours[k], &refs[k]);
        let mut sorted = refs[k].clone();
        sorted.sort_by(f64::total_cmp);
        let spread = quantile(&sorted, 0.9) - quantile(&sorted, 0.1);
        let mut err: Vec<f64> = ours[k]
            .iter()
            .zip(&refs[k])
            .map(|(a, b)| (a - b).abs())
            .collect();
        err.sort_by(f64::total_cmp);
        let med = quantile(&err, 0.5);
        let rel = if spread > 0.0 {
            med / spread
        } else if med < 1e-9 {
            0.0
        } else {
            f64::INFINITY
        };
        r_ok += usize::from(r >= 0.99);
        spread_ok += usize::from(rel <= 0.01);
        if r < 0.99 || rel > 0.01 {
            report.push(format!(
                "{}: r = {r:.4}, median error / spread = {rel:.4}",
                names[k]
            ));
        }
        assert!(
            r >= 0.95,
            "{}: r = {r:.4} < 0.95\n{}",
            names[k],
            report.join("\n")
        );
    }
    assert!(
        r_ok as f64 >= 0.95 * n as f64,
        "only {r_ok}/{n} functionals with r ≥ 0.99:\n{}",
        report.join("\n")
    );
    assert!(
        spread_ok as f64 >= 0.90 * n as f64,
        "only {spread_ok}/{n} functionals within 1 % of the spread:\n{}",
        report.join("\n")
    );
}

#[test]
fn gemaps_functionals_match_opensmile_on_real_speech_segments() {
    check_against_opensmile(FeatureSet::Gemaps, &READ);
}

#[test]
fn egemaps_functionals_match_opensmile_on_real_speech_segments() {
    check_against_opensmile(FeatureSet::Egemaps, &READ);
}

#[test]
fn gemaps_functionals_match_opensmile_on_spontaneous_style_windows() {
    check_against_opensmile(FeatureSet::Gemaps, &SPONTANEOUS);
}

#[test]
fn egemaps_functionals_match_opensmile_on_spontaneous_style_windows() {
    check_against_opensmile(FeatureSet::Egemaps, &SPONTANEOUS);
}

fn single_row(file: &str) -> (Vec<f64>, Vec<f64>) {
    let ex = Extractor::new(FeatureSet::Egemaps);
    let ours = ex.extract(&samples(&format!("{file}.wav")));
    let (_, rows) = read_csv(&fixture(&format!("{file}.eGeMAPSv02.csv")));
    (ours, rows[0][3..].to_vec())
}

#[test]
fn synthetic_vowel_matches_opensmile_within_two_percent() {
    // A 120 Hz pulse train through resonators at 600/1400/2600 Hz: openSMILE's sign-flipped
    // formant polynomial and H1-H2 definition are in play on every voiced frame.
    let (ours, refs) = single_row("vowel");
    for ((name, a), b) in FeatureSet::Egemaps.names().iter().zip(&ours).zip(&refs) {
        let tol = 0.02 * b.abs().max(1.0);
        assert!((a - b).abs() <= tol, "{name}: ours {a}, openSMILE {b}");
    }
}

#[test]
fn white_noise_has_no_voiced_features_and_matches_opensmile() {
    let (ours, refs) = single_row("noise");
    let names = FeatureSet::Egemaps.names();
    for ((name, a), b) in names.iter().zip(&ours).zip(&refs) {
        let tol = 1e-3 * b.abs().max(1.0);
        assert!((a - b).abs() <= tol, "{name}: ours {a}, openSMILE {b}");
    }
    let at = |n: &str| ours[names.iter().position(|x| *x == n).expect("name")];
    assert_eq!(at("F0semitoneFrom27.5Hz_sma3nz_amean"), 0.0);
    assert_eq!(at("VoicedSegmentsPerSec"), 0.0);
    // Unvoiced frames carry the −201 floor, and the non-zero filter keeps them.
    assert_eq!(at("F1amplitudeLogRelF0_sma3nz_amean"), -201.0);
}

// The `features` subcommand: the same numbers through the CSV contract of architecture.md §3.

fn features_cli(args: &[&str]) -> std::process::Output {
    binary()
        .arg("features")
        .args(args)
        .output()
        .expect("binary runs")
}

#[test]
fn features_command_writes_one_row_per_segment_with_the_requested_bounds() {
    let dir = tempfile::tempdir().expect("temp dir");
    let seg = dir.path().join("seg.csv");
    std::fs::write(&seg, "start_s,end_s\n0.00,1.50\n1.39,2.20\n4.99,5.00\n").expect("write");
    let out = dir.path().join("out.csv");
    let wav = fixture("lj.wav");
    let o = features_cli(&[
        wav.to_str().expect("utf-8"),
        "--set",
        "gemaps",
        "--segments",
        seg.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).expect("output written");
    let lines: Vec<&str> = text.lines().collect();
    let header = format!("segment,start,end,{}", FeatureSet::Gemaps.names().join(","));
    assert_eq!(lines[0], header);
    assert_eq!(lines.len(), 4);
    assert!(lines[1].starts_with("0,0.00,1.50,"));
    assert!(lines[2].starts_with("1,1.39,2.20,"));
    // 10 ms is shorter than one 60 ms frame: a row of NaN, not an error.
    assert!(lines[3].starts_with("2,4.99,5.00,NaN,"));
    // The numbers are the library's, printed round-trippably.
    let ex = Extractor::new(FeatureSet::Gemaps);
    let clip = samples("lj.wav");
    let want = ex.extract(&clip[22_240..35_200]);
    let got: Vec<f64> = lines[2]
        .split(',')
        .skip(3)
        .map(|v| v.parse().expect("number"))
        .collect();
    assert_eq!(got, want);
}

#[test]
fn features_command_lld_rows_carry_frame_index_and_time() {
    let wav = fixture("vowel.wav");
    let o = features_cli(&[wav.to_str().expect("utf-8"), "--lld"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).expect("utf-8");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        format!(
            "segment,frame,time,{}",
            FeatureSet::Egemaps.lld_names().join(",")
        )
    );
    // 1 s of audio: (16000 − 960) / 160 + 1 frames of 60 ms.
    assert_eq!(lines.len() - 1, 95);
    assert!(lines[3].starts_with("0,2,0.02,"));
}

#[test]
fn features_command_rejects_bad_segment_files_with_exit_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let wav = fixture("vowel.wav");
    for (content, needle) in [
        ("start,end\n0,0.5\n0.2,x\n", "line 3: column 2"),
        ("begin,end\n0,0.5\n", "line 1"),
        ("start,end\n0.5,2.5\n", "not inside the clip"),
        ("start,end\n0.6,0.5\n", "not inside the clip"),
        ("start,end\n0.1\n", "expected 2 columns"),
        ("start,end\n", "no segments"),
    ] {
        let seg = dir.path().join("seg.csv");
        std::fs::write(&seg, content).expect("write");
        let o = features_cli(&[
            wav.to_str().expect("utf-8"),
            "--segments",
            seg.to_str().expect("utf-8"),
        ]);
        assert_eq!(o.status.code(), Some(2), "{content:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        let last = err.lines().last().unwrap_or("");
        assert!(
            last.starts_with("error: ") && last.contains(needle),
            "{content:?}: {last}"
        );
    }
}
