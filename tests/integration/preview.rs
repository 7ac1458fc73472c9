//! `expressgesture preview`: the contact sheet and the motion statistics, end to end through the
//! binary, on `generate`'s output for the shipped sample and on a segment fixture.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::helpers::{example_wav, fixture, run_cli, stderr_last_line};

fn path(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `generate` on the sample: (BVH, Schedule).
fn generated(dir: &tempfile::TempDir) -> (PathBuf, PathBuf) {
    let (bvh, json) = (path(dir, "a.bvh"), path(dir, "a.json"));
    let out = run_cli(&[
        "generate",
        s(&example_wav()),
        "-o",
        s(&bvh),
        "--schedule",
        s(&json),
    ]);
    assert!(out.status.success(), "{}", stderr_last_line(&out));
    (bvh, json)
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = decoder.read_info().expect("a PNG");
    (reader.info().width, reader.info().height)
}

#[test]
fn preview_draws_a_png_of_the_asked_size_and_counts_the_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let (bvh, json) = generated(&dir);
    let (sheet, stats) = (path(&dir, "sheet.png"), path(&dir, "stats.json"));
    let args = [
        "preview",
        s(&bvh),
        "--schedule",
        s(&json),
        "-o",
        s(&sheet),
        "--stats",
        s(&stats),
        "--width",
        "900",
        "--height",
        "640",
    ];
    let out = run_cli(&args);
    assert!(out.status.success(), "{}", stderr_last_line(&out));
    let png = std::fs::read(&sheet).unwrap();
    assert_eq!(png_size(&png), (900, 640));
    // Deterministic: the same files give the same bytes.
    assert!(run_cli(&args).status.success());
    assert_eq!(std::fs::read(&sheet).unwrap(), png);

    let schedule: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let stats: Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    let gestures = schedule["gestures"].as_array().unwrap().len();
    assert!(gestures > 0);
    assert_eq!(stats["strokes"]["from"], "schedule");
    assert_eq!(stats["strokes"]["count"], gestures);
    assert_eq!(stats["strokes"]["overlaps"], 0);
    let hands: u64 = (0..3)
        .map(|i| stats["strokes"]["hands"][i]["strokes"].as_u64().unwrap())
        .sum();
    assert_eq!(hands as usize, gestures);
    let frames = std::fs::read_to_string(&bvh)
        .unwrap()
        .lines()
        .find_map(|l| {
            l.strip_prefix("Frames:")
                .map(|n| n.trim().parse::<u64>().unwrap())
        })
        .unwrap();
    assert_eq!(stats["frames"], frames);
    let speed = &stats["wrist_speed"];
    assert!(speed["p95_m_s"].as_f64().unwrap() <= speed["max_m_s"].as_f64().unwrap());
    assert!(
        stats["strokes"]["mean_abs_parameter_error"]
            .as_f64()
            .unwrap()
            >= 0.0
    );
}

#[test]
fn without_a_schedule_the_strokes_are_the_segmenters() {
    let dir = tempfile::tempdir().unwrap();
    let (sheet, stats) = (path(&dir, "sheet.png"), path(&dir, "stats.json"));
    let bvh = fixture("segment", "arm_two_strokes.bvh");
    let out = run_cli(&["preview", s(&bvh), "-o", s(&sheet), "--stats", s(&stats)]);
    assert!(out.status.success(), "{}", stderr_last_line(&out));
    assert_eq!(png_size(&std::fs::read(&sheet).unwrap()), (1600, 1000));
    let stats: Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(stats["strokes"]["from"], "segment");
    let segmented = run_cli(&["segment", s(&bvh)]);
    let rows = String::from_utf8(segmented.stdout).unwrap().lines().count() - 1;
    assert_eq!(stats["strokes"]["count"], rows);
    assert!(stats["strokes"].get("unique_percent").is_none());
}

#[test]
fn bad_inputs_exit_2_naming_what_is_wrong_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (bvh, json) = generated(&dir);
    let sheet = path(&dir, "sheet.png");
    let not_bvh = path(&dir, "not.bvh");
    std::fs::write(&not_bvh, b"RIFF\x24\x00\x00\x00WAVEfmt ").unwrap();
    let not_schedule = path(&dir, "not.json");
    std::fs::write(&not_schedule, br#"{"peaks": [], "slots": []}"#).unwrap();
    let other = fixture("segment", "arm_two_strokes.bvh");
    let missing = path(&dir, "missing.bvh");
    let cases: [(Vec<&str>, &str); 5] = [
        (vec![s(&missing)], "cannot read"),
        (vec![s(&not_bvh)], "BVH line 1, column 1"),
        (
            vec![s(&bvh), "--schedule", s(&not_schedule)],
            "not a Schedule JSON",
        ),
        (
            vec![s(&other), "--schedule", s(&json)],
            "does not fit the animation",
        ),
        (
            vec![s(&bvh), "--width", "10"],
            "expected each side from 320",
        ),
    ];
    for (args, needle) in cases {
        let mut all = vec!["preview"];
        all.extend(&args);
        all.extend(["-o", s(&sheet)]);
        let out = run_cli(&all);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let line = stderr_last_line(&out);
        assert!(
            line.starts_with("error: ") && line.contains(needle),
            "{args:?}: {line}"
        );
        assert!(!sheet.exists(), "{args:?} left a sheet behind");
    }
}
