//! The table file: round trips, determinism, integrity checks that tell truncation, corruption
//! and a wrong version apart, the memory-mapped reader, building from BVH, and arbitrary bytes.

use expressgesture::db::format::FORMAT_VERSION;
use expressgesture::db::ingest::{self, BuildSettings, StrokeSpec};
use expressgesture::db::{
    DbError, GestureDb, Metadata, SECTIONS, SourceInfo, StrokeRow, TableBuilder, open_mmap,
};
use expressgesture::motion::bvh;
use expressgesture::motion::layout::to_output_layout;
use expressgesture::motion::{BodySpace, JointMap, Motion};
use expressgesture::params::Parameter;
use expressgesture::segment::{Hand, StrokeInterval};
use proptest::prelude::*;

fn fixture_path(name: &str) -> std::path::PathBuf {
    crate::helpers::fixture("motion", name)
}

fn test_motion() -> Motion {
    let m = bvh::parse(&std::fs::read(fixture_path("test_ok.bvh")).unwrap()).unwrap();
    to_output_layout(&m).unwrap()
}

/// A deterministic pseudo-random value in [0, 1) (no RNG crate needed).
fn noise(i: usize, k: usize) -> f64 {
    let x = ((i * 2654435761 + k * 40503) % 1_000_003) as f64;
    (x * 0.618_033_988_75).fract()
}

fn synthetic_table(n: usize) -> (Vec<u8>, Vec<StrokeRow>, Motion) {
    let motion = test_motion();
    let roles = JointMap::default().resolve(motion.skeleton()).unwrap();
    let space = BodySpace::resolve(&motion, None, None).unwrap();
    let mut meta = Metadata::new(motion.skeleton().clone(), motion.fps(), space, roles);
    meta.sources = vec![SourceInfo {
        path: "test_ok.bvh".into(),
        frames: motion.frames() as u64,
        sha256: "sha256:00".into(),
        license: "test".into(),
    }];
    meta.speakers = vec!["a".into(), "b".into()];
    meta.labels = vec!["beat".into()];
    meta.v_max_m_s = 1.5;
    let mut b = TableBuilder::new(meta);
    let ch = motion.skeleton().channel_count();
    let mut rows = Vec::new();
    for i in 0..n {
        let start = (i % 5) as u32;
        let end = start + 3 + (i % 4) as u32;
        let row = StrokeRow {
            source: 0,
            speaker: (i % 2) as u32,
            label: if i % 4 == 0 {
                0
            } else {
                expressgesture::db::NO_LABEL
            },
            hand: if i % 3 == 0 { Hand::Left } else { Hand::Right },
            start_frame: start,
            end_frame: end,
            duration_s: (end - start) as f32 / 30.0,
            raw: [
                noise(i, 0) * 2.0,
                noise(i, 1) * 10.0,
                noise(i, 2),
                noise(i, 3) * 90.0,
                f64::NAN,
            ],
            wrists: [
                [i as f32, 0.0, 0.0],
                [0.0, i as f32, 0.0],
                [0.0, 0.0, 1.0],
                [1.0; 3],
            ],
            // No context before, one frame after.
            context: [0, 1],
        };
        let values: Vec<f32> = motion.values()[start as usize * ch..(end as usize + 2) * ch]
            .iter()
            .map(|&v| v as f32)
            .collect();
        b.push(row, &values).unwrap();
        rows.push(row);
    }
    (b.finish(), rows, motion)
}

#[test]
fn a_table_round_trips_rows_parameters_and_motion() {
    let (bytes, rows, motion) = synthetic_table(60);
    let db = GestureDb::open(bytes).unwrap();
    db.verify().unwrap();
    assert_eq!(db.len(), 60);
    for p in Parameter::ALL {
        let raw = db.raw(p);
        let order = db.sort_order(p);
        for (i, r) in rows.iter().enumerate() {
            let want = r.raw[p.index()] as f32;
            assert!(raw[i] == want || (raw[i].is_nan() && want.is_nan()));
        }
        // The sort order lists ascending raw values, unknown ones last.
        let sorted: Vec<f32> = order.iter().map(|&i| raw[i as usize]).collect();
        assert!(
            sorted.windows(2).all(|w| w[0] <= w[1] || w[1].is_nan()),
            "{p:?}"
        );
        let norm = db.normalized(p);
        if p == Parameter::HandOpening {
            assert!(norm.iter().all(|x| x.is_nan()));
            assert!(!db.parameter(p).known);
        } else {
            assert!(norm.iter().all(|x| (0.0..=1.0).contains(x)));
        }
    }
    assert_eq!(
        db.meta().known_parameters(),
        ["velocity", "acceleration", "size", "swivel"]
    );
    let ch = motion.skeleton().channel_count();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(
            db.hand(i),
            if i % 3 == 0 { Hand::Left } else { Hand::Right }
        );
        assert_eq!(db.frames(i), (r.start_frame, r.end_frame));
        assert_eq!(db.wrists(i)[0][0], r.wrists[0]);
        let m = db.stroke_motion(i).unwrap();
        assert_eq!(m.stroke_frames() as u32, r.end_frame - r.start_frame + 1);
        assert_eq!(m.trail, 1);
        let f = r.start_frame as usize;
        assert_eq!(m.frame(0)[ch - 1], motion.frame(f)[ch - 1] as f32);
    }
    let g = db.gesture(3).unwrap();
    let json = serde_json::to_value(&g).unwrap();
    assert_eq!(json["hand"], "left");
    assert_eq!(json["speaker"], "b");
    assert!(json["raw"].get("hand_opening").is_none());
    assert!(json["normalized"]["velocity"].is_number());
    assert!(matches!(
        db.gesture(60),
        Err(DbError::UnknownGesture { .. })
    ));
}

#[test]
fn the_same_rows_give_the_same_bytes() {
    assert_eq!(synthetic_table(40).0, synthetic_table(40).0);
}

#[test]
fn truncation_a_flipped_bit_and_a_wrong_version_are_told_apart() {
    let (bytes, _, _) = synthetic_table(30);
    // Truncated.
    let e = GestureDb::open(bytes[..bytes.len() - 7].to_vec()).unwrap_err();
    assert!(matches!(e, DbError::Truncated { .. }), "{e}");
    assert!(e.to_string().starts_with("truncated"), "{e}");
    // A flipped bit in a column: opening (header and bounds only) succeeds, verify names it.
    let db = GestureDb::open(bytes.clone()).unwrap();
    let raw_at = {
        let e = 64 + 32;
        u64::from_le_bytes(bytes[e + 16..e + 24].try_into().unwrap()) as usize
    };
    let mut flipped = bytes.clone();
    flipped[raw_at + 5] ^= 0x10;
    let db2 = GestureDb::open(flipped).unwrap();
    let e = db2.verify().unwrap_err();
    assert!(
        e.to_string().contains("checksum mismatch in section 'raw'"),
        "{e}"
    );
    drop(db);
    // A flipped bit in the header.
    let mut flipped = bytes.clone();
    flipped[28] ^= 0x01;
    let e = GestureDb::open(flipped).unwrap_err();
    assert!(e.to_string().contains("section 'header'"), "{e}");
    // A flipped bit in the version field is corruption, not a new version.
    let mut flipped = bytes.clone();
    flipped[8] ^= 0x02;
    let e = GestureDb::open(flipped).unwrap_err();
    assert!(e.to_string().contains("section 'header'"), "{e}");
    // A genuine file of another version (consistent header checksum).
    let mut other = bytes.clone();
    other[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let header_len = 64 + 32 * SECTIONS.len();
    let crc = expressgesture::db::format::header_crc(&other[..header_len]);
    other[12..16].copy_from_slice(&crc.to_le_bytes());
    let e = GestureDb::open(other).unwrap_err();
    assert!(
        e.to_string().contains(&format!(
            "unsupported format version {}",
            FORMAT_VERSION + 1
        )),
        "{e}"
    );
    // Not a table at all.
    let e = GestureDb::open(b"HIERARCHY\nROOT x".to_vec()).unwrap_err();
    assert!(matches!(e, DbError::NotADatabase { .. }), "{e}");
}

#[test]
fn a_memory_mapped_table_reads_like_the_bytes() {
    let (bytes, _, _) = synthetic_table(25);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.egdb");
    std::fs::write(&path, &bytes).unwrap();
    let mapped = open_mmap(&path).unwrap();
    mapped.verify().unwrap();
    let inmem = GestureDb::open(bytes).unwrap();
    assert_eq!(mapped.raw(Parameter::Size), inmem.raw(Parameter::Size));
    assert_eq!(mapped.content_id(), inmem.content_id());
    assert!(mapped.content_id().starts_with("sha256:"));
    let e = open_mmap(&dir.path().join("missing.egdb")).unwrap_err();
    assert!(e.to_string().contains("missing.egdb"), "{e}");
}

#[test]
fn building_from_bvh_measures_strokes_and_stores_their_motion() {
    let files = ingest::collect_inputs(&[fixture_path("bandai_byebye_active_cut.bvh")]).unwrap();
    let sources = ingest::load_sources(&files, &JointMap::default(), &|| {}).unwrap();
    assert_eq!(sources[0].motion.skeleton().joints()[0].name, "Hips");
    let strokes = vec![
        StrokeSpec {
            source: 0,
            interval: StrokeInterval {
                start_s: 2.0 / 30.0,
                end_s: 12.0 / 30.0,
                hand: Hand::Right,
            },
            speaker: None,
            label: None,
        },
        StrokeSpec {
            source: 0,
            interval: StrokeInterval {
                start_s: 0.3,
                end_s: 0.31,
                hand: Hand::Right,
            },
            speaker: None,
            label: None,
        },
    ];
    let settings = BuildSettings {
        speaker: "bandai".into(),
        ..BuildSettings::default()
    };
    let (bytes, report) = ingest::build(&sources, &strokes, &settings).unwrap();
    assert_eq!(report.strokes, 1);
    assert_eq!(report.skipped.len(), 1, "{:?}", report.skipped);
    let db = GestureDb::open(bytes.clone()).unwrap();
    db.verify().unwrap();
    assert_eq!(db.frames(0), (2, 12));
    let p = expressgesture::params::stroke_params(&sources[0].track, 2, 12).unwrap();
    assert_eq!(
        db.raw(Parameter::Velocity)[0],
        p.get(Parameter::Velocity) as f32
    );
    assert!(db.raw(Parameter::HandOpening)[0].is_nan());
    // Context: 0.2 s at 30 fps = 6 frames, limited by the clip's start (2 frames before).
    let m = db.stroke_motion(0).unwrap();
    assert_eq!((m.lead, m.trail), (2, 2));
    let back = db.stroke_as_motion(0, false).unwrap();
    assert_eq!(back.frames(), 11);
    let src = sources[0].motion.frame(2);
    for (a, b) in back.frame(0).iter().zip(src) {
        assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0));
    }
    assert!(db.meta().license.contains("unknown") || !db.meta().license.is_empty());
    // Deterministic.
    assert_eq!(
        ingest::build(&sources, &strokes, &settings).unwrap().0,
        bytes
    );
}

#[test]
fn a_second_skeleton_is_refused_by_name() {
    let files = ingest::collect_inputs(&[
        fixture_path("bandai_byebye_active_cut.bvh"),
        fixture_path("test_ok.bvh"),
    ])
    .unwrap();
    let e = ingest::load_sources(&files, &JointMap::default(), &|| {}).unwrap_err();
    assert!(e.to_string().contains("one skeleton per table"), "{e}");
    assert!(e.to_string().contains("test_ok.bvh"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        if let Ok(db) = GestureDb::open(bytes) {
            let _ = db.verify();
        }
    }

    #[test]
    fn every_truncation_is_reported_as_truncated(cut in 1usize..100_000) {
        let (bytes, _, _) = synthetic_table(8);
        let cut = cut % bytes.len();
        prop_assume!(cut > 0);
        let e = GestureDb::open(bytes[..cut].to_vec()).unwrap_err();
        prop_assert!(matches!(e, DbError::Truncated { .. }), "{}", e);
    }

    #[test]
    fn every_changed_byte_is_caught_by_open_or_verify(pos in 0usize..1_000_000, x in 1u8..=255) {
        let (mut bytes, _, _) = synthetic_table(8);
        let p = pos % bytes.len();
        bytes[p] ^= x;
        if let Ok(db) = GestureDb::open(bytes) {
            prop_assert!(db.verify().is_err());
            for id in 0..db.len() {
                let _ = db.stroke_motion(id);
                let _ = db.gesture(id);
            }
            let _ = db.summary();
        }
    }
}

mod cli {
    use std::path::Path;
    use std::process::Output;

    use crate::helpers::{binary, stderr_last_line as last_stderr_line};

    fn run(args: &[&str], cwd: &Path) -> Output {
        binary().args(args).current_dir(cwd).output().unwrap()
    }

    /// A folder with the Bandai fixture and an annotation CSV naming two strokes in it.
    fn workspace() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("takes")).unwrap();
        std::fs::copy(
            super::fixture_path("bandai_byebye_active_cut.bvh"),
            dir.path().join("takes/a.bvh"),
        )
        .unwrap();
        std::fs::write(
            dir.path().join("strokes.csv"),
            "file,start_s,end_s,hand,speaker,label\ntakes/a.bvh,0.1,0.3,right,anna,wave\ntakes/a.bvh,0.3,0.45,,,\n",
        )
        .unwrap();
        dir
    }

    #[test]
    fn build_inspect_and_verify_a_table_from_the_command_line() {
        let ws = workspace();
        let o = run(
            &[
                "db",
                "build",
                "takes",
                "--strokes",
                "strokes.csv",
                "--speaker",
                "bob",
                "-o",
                "t.egdb",
            ],
            ws.path(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = run(
            &["db", "inspect", "t.egdb", "--json", "--gestures"],
            ws.path(),
        );
        assert!(o.status.success());
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["gesture_count"], 2);
        assert!(v["id"].as_str().unwrap().starts_with("sha256:"));
        let g = &v["gestures"][0];
        assert_eq!(g["source"], "takes/a.bvh");
        assert_eq!(
            (g["start_frame"].as_u64(), g["end_frame"].as_u64()),
            (Some(3), Some(9))
        );
        assert_eq!(g["speaker"], "anna");
        assert_eq!(v["gestures"][1]["speaker"], "bob");
        assert!(g["raw"]["velocity"].as_f64().unwrap() > 0.0);
        assert!(g["raw"].get("hand_opening").is_none());
        let o = run(&["db", "inspect", "t.egdb"], ws.path());
        assert!(String::from_utf8_lossy(&o.stdout).contains("gestures    2 ("));
        let o = run(&["db", "verify", "t.egdb"], ws.path());
        assert!(o.status.success());
        assert!(String::from_utf8_lossy(&o.stdout).starts_with("ok:"));
    }

    #[test]
    fn verify_names_truncation_corruption_and_version_with_exit_code_2() {
        let ws = workspace();
        let o = run(
            &[
                "db",
                "build",
                "takes/a.bvh",
                "--strokes",
                "strokes.csv",
                "-o",
                "t.egdb",
            ],
            ws.path(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(ws.path().join("t.egdb")).unwrap();
        let cases: [(&str, Vec<u8>, &str); 3] = [
            ("cut.egdb", bytes[..bytes.len() / 2].to_vec(), "truncated"),
            (
                "flip.egdb",
                {
                    let mut b = bytes.clone();
                    let motion = expressgesture::db::SECTIONS
                        .iter()
                        .position(|s| *s == "motion")
                        .unwrap();
                    let e = 64 + 32 * motion;
                    let motion_at = u64::from_le_bytes(b[e + 16..e + 24].try_into().unwrap());
                    b[motion_at as usize + 100] ^= 0x04;
                    b
                },
                "checksum mismatch in section 'motion'",
            ),
            (
                "v9.egdb",
                {
                    let mut b = bytes.clone();
                    b[8..12].copy_from_slice(&9u32.to_le_bytes());
                    let crc = expressgesture::db::format::header_crc(
                        &b[..64 + 32 * expressgesture::db::SECTIONS.len()],
                    );
                    b[12..16].copy_from_slice(&crc.to_le_bytes());
                    b
                },
                "unsupported format version 9",
            ),
        ];
        for (name, b, want) in cases {
            std::fs::write(ws.path().join(name), b).unwrap();
            let o = run(&["db", "verify", name], ws.path());
            assert_eq!(o.status.code(), Some(2), "{name}");
            let line = last_stderr_line(&o);
            assert!(
                line.starts_with("error: ") && line.contains(want),
                "{name}: {line}"
            );
        }
    }

    #[test]
    fn a_build_needs_a_stroke_source_and_one_skeleton() {
        let ws = workspace();
        let o = run(&["db", "build", "takes", "-o", "t.egdb"], ws.path());
        assert_eq!(o.status.code(), Some(2));
        std::fs::copy(
            super::fixture_path("test_ok.bvh"),
            ws.path().join("takes/b.bvh"),
        )
        .unwrap();
        let o = run(
            &["db", "build", "takes", "--auto-strokes", "-o", "t.egdb"],
            ws.path(),
        );
        assert_eq!(o.status.code(), Some(2));
        let line = last_stderr_line(&o);
        assert!(
            line.contains("takes/b.bvh") && line.contains("one skeleton per table"),
            "{line}"
        );
        assert!(!ws.path().join("t.egdb").exists());
    }
}
