//! The whole pipeline on the default database and model, as `generate` and the server run it:
//! determinism, placement, phase bookkeeping, continuity at every boundary, and a golden
//! Schedule for the shipped speech sample.

use std::path::PathBuf;

use expressgesture::audio::Clip;
use expressgesture::motion::{Motion, bvh};
use expressgesture::pipeline::GenerateRequest;
use expressgesture::schedule::{PreparationFrom, Schedule};
use glam::DQuat;

use crate::helpers::{binary, decode, example_wav, real_engine as engine, repo};

fn example() -> Clip {
    decode(&example_wav())
}

fn fixture(name: &str) -> PathBuf {
    crate::helpers::fixture("pipeline", name)
}

/// Local rotation of every rotating joint at every frame.
fn rotations(motion: &Motion) -> Vec<Vec<DQuat>> {
    let skeleton = motion.skeleton();
    (0..motion.frames())
        .map(|f| {
            let values = motion.frame(f);
            skeleton
                .joints()
                .iter()
                .enumerate()
                .map(|(j, joint)| {
                    let first = skeleton.first_channel(j);
                    joint
                        .channels
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| c.is_rotation())
                        .fold(DQuat::IDENTITY, |q, (i, c)| {
                            let a = values[first + i].to_radians();
                            q * match c.axis() {
                                0 => DQuat::from_rotation_x(a),
                                1 => DQuat::from_rotation_y(a),
                                _ => DQuat::from_rotation_z(a),
                            }
                        })
                })
                .collect()
        })
        .collect()
}

/// Peak angular speed over all joints between frames f and f + 1, degrees per second.
fn peak_speed(rot: &[Vec<DQuat>], f: usize, fps: f64) -> f64 {
    rot[f]
        .iter()
        .zip(&rot[f + 1])
        .map(|(a, b)| a.angle_between(*b).to_degrees() * fps)
        .fold(0.0, f64::max)
}

fn check_schedule(schedule: &Schedule, duration_s: f64) {
    let mut previous_end = f64::NEG_INFINITY;
    for (k, g) in schedule.gestures.iter().enumerate() {
        assert_eq!(g.index, k);
        let (s, e) = (g.stroke.start_s, g.stroke.end_s);
        assert!(
            s >= previous_end + 0.1 - 1e-9,
            "gesture {k} overlaps the previous one"
        );
        assert!(
            g.window.start_s - 1e-9 <= s && e <= g.window.end_s + 1e-9,
            "gesture {k} leaves its window"
        );
        assert!(s >= -1e-9 && e <= duration_s + 1e-9);
        // The stroke sits 55 % before its peak.
        assert!(
            (g.pitch_peak_s - (s + 0.55 * (e - s))).abs() < 1e-6,
            "gesture {k}"
        );
        assert!((g.preparation.end_s - s).abs() < 1e-12);
        if let Some(r) = g.retraction {
            assert!((r.start_s - e).abs() < 1e-12 && r.end_s > r.start_s);
        }
        if g.preparation.from == PreparationFrom::Previous {
            assert!(schedule.gestures[k - 1].retraction.is_none());
        }
        previous_end = e;
    }
}

#[test]
fn generate_gives_the_same_bytes_twice() {
    let engine = engine();
    let clip = example();
    let request = GenerateRequest::default();
    let (a, ma) = engine.run(&clip, &request).unwrap();
    let (b, mb) = engine.run(&clip, &request).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    assert_eq!(bvh::write(&ma).unwrap(), bvh::write(&mb).unwrap());
    // A seed gives an alternative take, reproducibly.
    let seeded = GenerateRequest {
        seed: Some(7),
        ..GenerateRequest::default()
    };
    let (c, _) = engine.run(&clip, &seeded).unwrap();
    let (d, _) = engine.run(&clip, &seeded).unwrap();
    assert_eq!(
        serde_json::to_string(&c).unwrap(),
        serde_json::to_string(&d).unwrap()
    );
}

#[test]
fn the_animation_covers_the_audio_and_the_schedule_is_consistent() {
    let engine = engine();
    let clip = example();
    let (schedule, motion) = engine.run(&clip, &GenerateRequest::default()).unwrap();
    let expected_frames = (clip.duration_s() * schedule.fps).round() as usize;
    assert_eq!(motion.frames(), expected_frames);
    assert!((motion.frame_time_s() - 1.0 / schedule.fps).abs() < 1e-12);
    assert!(
        schedule.gestures.len() >= 4,
        "{} gestures in 9.7 s",
        schedule.gestures.len()
    );
    check_schedule(&schedule, clip.duration_s());
    assert_eq!(schedule.model.kind, "prior");
    let json = serde_json::to_string(&schedule).unwrap();
    assert!(!json.contains("null"));
    // The default database has fingers: hand_opening is predicted, matched and animated.
    assert!(
        schedule
            .database
            .parameters
            .iter()
            .any(|p| p == "hand_opening"),
        "{:?}",
        schedule.database.parameters
    );
    assert!(
        schedule
            .gestures
            .iter()
            .all(|g| g.predicted.hand_opening.is_some() && g.matched.raw.hand_opening.is_some())
    );
    let skeleton = motion.skeleton();
    let finger = skeleton
        .joints()
        .iter()
        .position(|j| j.name.contains("Index1"))
        .expect("the standard rig has index fingers");
    let first = skeleton.first_channel(finger);
    let channels = skeleton.joints()[finger].channels.len();
    let moved = (1..motion.frames()).any(|f| {
        (0..channels).any(|c| (motion.frame(f)[first + c] - motion.frame(0)[first + c]).abs() > 1.0)
    });
    assert!(
        moved,
        "the finger channels never move: hand_opening is not animated"
    );
    // Written as BVH and read back: same joints, frames and frame time.
    let text = bvh::write(&motion).unwrap();
    let back = bvh::parse_str(&text).unwrap();
    assert_eq!(back.frames(), motion.frames());
    assert_eq!(
        back.skeleton().joints().len(),
        motion.skeleton().joints().len()
    );
}

/// Peak joint angular speed (°/s) over the frame pairs that straddle a phase boundary, and over
/// the frame pairs lying wholly inside the (mocap) strokes.
fn boundary_and_stroke_peaks(schedule: &Schedule, motion: &Motion) -> (f64, f64) {
    let fps = schedule.fps;
    let rot = rotations(motion);
    let last_pair = motion.frames() - 2;
    let mut inside = 0.0f64;
    let mut boundary = 0.0f64;
    for g in &schedule.gestures {
        // Pairs (k, k + 1) with start ≤ k/fps and (k + 1)/fps ≤ end.
        let first = (g.stroke.start_s * fps).ceil().max(0.0) as usize;
        let last = ((g.stroke.end_s * fps).floor() as usize)
            .saturating_sub(1)
            .min(last_pair);
        for k in first..=last {
            inside = inside.max(peak_speed(&rot, k, fps));
        }
        let mut times = vec![g.preparation.start_s, g.stroke.start_s, g.stroke.end_s];
        if let Some(r) = g.retraction {
            times.push(r.end_s);
        }
        for t in times.into_iter().filter(|&t| t > 0.0) {
            let k = ((t * fps).floor() as usize).min(last_pair);
            boundary = boundary.max(peak_speed(&rot, k, fps));
        }
    }
    (boundary, inside)
}

#[test]
fn boundaries_are_no_faster_than_the_mocap_strokes() {
    let engine = engine();
    let (schedule, motion) = engine.run(&example(), &GenerateRequest::default()).unwrap();
    let (boundary, inside) = boundary_and_stroke_peaks(&schedule, &motion);
    assert!(inside > 0.0);
    assert!(
        boundary <= inside,
        "boundary peak {boundary:.1}°/s above in-stroke peak {inside:.1}°/s"
    );
}

#[test]
fn four_minutes_of_speech_give_varied_gestures_at_conversational_rate() {
    let Some(path) =
        crate::helpers::shared("data/speech_ljspeech_coqui/LJ001_0001-0032_concat_16k.wav")
    else {
        eprintln!("skipped: ../shared/data not present");
        return;
    };
    let clip = decode(&path);
    let (schedule, motion) = engine().run(&clip, &GenerateRequest::default()).unwrap();
    let n = schedule.gestures.len();
    let mut ids: Vec<u32> = schedule
        .gestures
        .iter()
        .map(|g| g.matched.gesture_id)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let (boundary, inside) = boundary_and_stroke_peaks(&schedule, &motion);
    eprintln!(
        "{:.1} s: {n} gestures, {:.2} s per gesture, {} unique ({:.1} %), boundary peak {boundary:.0}°/s, in-stroke peak {inside:.0}°/s, {} warnings",
        clip.duration_s(),
        clip.duration_s() / n as f64,
        ids.len(),
        100.0 * ids.len() as f64 / n as f64,
        schedule.warnings.len()
    );
    check_schedule(&schedule, clip.duration_s());
    let rate = clip.duration_s() / n as f64;
    assert!((1.2..=2.0).contains(&rate), "{rate} s per gesture");
    assert!(
        ids.len() as f64 >= 0.95 * n as f64,
        "{} unique of {n}",
        ids.len()
    );
    assert!(
        boundary <= inside,
        "boundary peak {boundary:.1}°/s above in-stroke peak {inside:.1}°/s"
    );
}

#[test]
fn silence_gives_a_full_length_idle_animation_and_a_warning() {
    let engine = engine();
    let clip = Clip::from_analysis_samples(vec![0.0; 16_000 * 3]);
    let (schedule, motion) = engine.run(&clip, &GenerateRequest::default()).unwrap();
    assert!(schedule.gestures.is_empty());
    assert_eq!(schedule.warnings[0].code, "no_pitch_peaks");
    assert_eq!(motion.frames(), (3.0 * schedule.fps).round() as usize);
}

#[test]
fn an_unknown_speaker_is_refused_by_name() {
    let engine = engine();
    let request = GenerateRequest {
        speaker: Some("nobody".into()),
        ..GenerateRequest::default()
    };
    let error = engine.run(&example(), &request).unwrap_err().to_string();
    assert!(error.contains("nobody"), "{error}");
}

#[test]
fn the_schedule_of_the_shipped_sample_matches_its_golden_file() {
    let (schedule, _) = engine()
        .run(&example(), &GenerateRequest::default())
        .unwrap();
    let json = serde_json::to_string_pretty(&schedule).unwrap() + "\n";
    let golden = fixture("lj001-0001.schedule.json");
    if std::env::var_os("EXPRESSGESTURE_BLESS").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, &json).unwrap();
    }
    let expected = std::fs::read_to_string(&golden)
        .expect("golden file missing: run with EXPRESSGESTURE_BLESS=1 to write it");
    assert_eq!(
        json, expected,
        "the Schedule changed; if intended, bless it again"
    );
}

#[test]
fn the_served_database_description_is_what_db_inspect_prints() {
    use expressgesture::pipeline::GestureService;
    let served = engine().database_json();
    let output = binary()
        .args(["db", "inspect", "--json"])
        .arg(repo("db/default.egdb"))
        .output()
        .unwrap();
    assert!(output.status.success());
    let inspected: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(served, inspected);
    assert!(served["id"].as_str().unwrap().starts_with("sha256:"));
}
