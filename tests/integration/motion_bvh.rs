//! BVH reading and writing on committed fixtures (see `tests/fixtures/README-motion.md`), the
//! whole Bandai Namco gesture set when `../shared/data` is present, and arbitrary bytes.

use std::path::PathBuf;

use expressgesture::motion::bvh::{self, BvhErrorKind};
use expressgesture::motion::fk::ForwardKinematics;
use expressgesture::motion::layout::to_output_layout;
use expressgesture::motion::{JointMap, Motion};
use proptest::prelude::*;

fn fixture(name: &str) -> Vec<u8> {
    let p = crate::helpers::fixture("motion", name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn bandai_dir() -> Option<PathBuf> {
    crate::helpers::shared("data/bandai_namco_gestures").filter(|d| d.is_dir())
}

/// Every node's world position must agree between two motions (the second may lack a folded
/// dummy root, so its nodes are matched by name and end sites by order).
fn assert_same_world_positions(a: &Motion, b: &Motion, tol: f64) {
    let mut fa = ForwardKinematics::new(a.skeleton());
    let mut fb = ForwardKinematics::new(b.skeleton());
    let skip = a.skeleton().len() - b.skeleton().len();
    for f in 0..a.frames() {
        let pa = fa.pose(a.skeleton(), a.frame(f)).to_vec();
        let pb = fb.pose(b.skeleton(), b.frame(f));
        for (i, q) in pb.iter().enumerate() {
            let p = pa[i + skip];
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(d < tol, "frame {f} node {i}: {p:?} vs {q:?}");
        }
    }
}

#[test]
fn the_reference_test_file_reads_with_its_joints_frames_and_frame_time() {
    let m = bvh::parse(&fixture("test_ok.bvh")).unwrap();
    assert_eq!(m.skeleton().joint_count(), 25);
    assert_eq!(m.skeleton().end_site_count(), 7);
    assert_eq!(m.frames(), 12);
    assert!((m.frame_time_s() - 1.0 / 30.0).abs() < 1e-6);
}

#[test]
fn crlf_with_tabs_reads_the_same_motion_as_lf_with_spaces() {
    let lf = bvh::parse(&fixture("test_ok.bvh")).unwrap();
    let crlf = bvh::parse(&fixture("test_ok_crlf.bvh")).unwrap();
    assert_eq!(lf, crlf);
}

#[test]
fn as_read_writing_round_trips_bit_for_bit() {
    for name in [
        "test_ok.bvh",
        "test_ok_crlf.bvh",
        "bandai_byebye_active_cut.bvh",
    ] {
        let m = bvh::parse(&fixture(name)).unwrap();
        let text = bvh::write_as_read(&m);
        let again = bvh::parse(text.as_bytes()).unwrap();
        assert_eq!(m, again, "{name}");
        assert_eq!(text, bvh::write_as_read(&again), "{name}");
    }
}

#[test]
fn a_file_already_in_the_common_layout_keeps_its_values_and_only_zeroes_the_root_offset() {
    let m = bvh::parse(&fixture("test_ok.bvh")).unwrap();
    let out = to_output_layout(&m).unwrap();
    assert_eq!(out.values(), m.values());
    assert_eq!(out.skeleton().joints()[0].offset, [0.0; 3]);
    assert_eq!(out.skeleton().joints()[1..], m.skeleton().joints()[1..]);
    assert_same_world_positions(&m, &out, 1e-12);
}

#[test]
fn bandai_layout_is_converted_to_the_common_layout_with_the_same_pose() {
    let m = bvh::parse(&fixture("bandai_byebye_active_cut.bvh")).unwrap();
    assert_eq!(m.skeleton().joint_count(), 22);
    let out = to_output_layout(&m).unwrap();
    let s = out.skeleton();
    assert_eq!(s.joints()[0].name, "Hips");
    assert_eq!(s.joint_count(), 21);
    assert_eq!(s.joints()[0].channels.len(), 6);
    assert!(s.joints()[1..].iter().all(
        |j| j.end_site || (j.channels.len() == 3 && j.channels.iter().all(|c| c.is_rotation()))
    ));
    assert_eq!(out.frames(), m.frames());
    assert_eq!(out.frame_time_s(), m.frame_time_s());
    assert_same_world_positions(&m, &out, 1e-6);
    // The written common layout reads back to the same motion.
    let text = bvh::write(&m).unwrap();
    assert_eq!(bvh::parse(text.as_bytes()).unwrap(), out);
}

#[test]
fn malformed_reference_files_fail_with_line_and_reason() {
    let e = bvh::parse(&fixture("bad_frame_count.bvh")).unwrap_err();
    assert_eq!(
        e.kind,
        BvhErrorKind::FrameCount {
            declared: 12,
            found: 11
        }
    );
    let e = bvh::parse(&fixture("bad_short_line.bvh")).unwrap_err();
    assert_eq!(e.line, 168);
    assert!(
        matches!(
            e.kind,
            BvhErrorKind::ValuesPerLine {
                frame: 10,
                expected: 78,
                found: 77
            }
        ),
        "{e}"
    );
    let e = bvh::parse(&fixture("bad_number.bvh")).unwrap_err();
    assert_eq!(e.line, 163);
    assert!(e.to_string().contains("'abc'"), "{e}");
    let e = bvh::parse(&fixture("bad_braces.bvh")).unwrap_err();
    assert!(e.to_string().contains("found 'MOTION'"), "{e}");
    assert_eq!(e.line, 154);
}

#[test]
fn every_bandai_file_reads_round_trips_and_converts() {
    let Some(dir) = bandai_dir() else {
        eprintln!("skipped: ../shared/data not present");
        return;
    };
    let manifest = std::fs::read_to_string(dir.join("manifest.csv")).unwrap();
    let mut checked = 0;
    for row in manifest.lines().skip(1) {
        let cols: Vec<&str> = row.split(',').collect();
        let bytes = std::fs::read(dir.join(cols[0])).unwrap();
        let m = bvh::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", cols[0]));
        assert_eq!(
            m.skeleton().joint_count(),
            cols[5].parse::<usize>().unwrap()
        );
        assert_eq!(m.frames(), cols[6].parse::<usize>().unwrap(), "{}", cols[0]);
        assert_eq!(m, bvh::parse(bvh::write_as_read(&m).as_bytes()).unwrap());
        let out = to_output_layout(&m).unwrap();
        assert_same_world_positions(&m, &out, 1e-6);
        let roles = JointMap::default().resolve(m.skeleton()).unwrap();
        assert!(roles.left.fingertips.is_empty() && roles.right.fingertips.is_empty());
        checked += 1;
    }
    assert_eq!(checked, 105);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let _ = bvh::parse(&bytes);
    }

    #[test]
    fn a_truncated_file_never_panics_and_is_refused_before_the_motion(cut in 0usize..13_494) {
        let full = fixture("test_ok.bvh");
        let cut = cut.min(full.len());
        let r = bvh::parse(&full[..cut]);
        let motion_at = full.windows(6).position(|w| w == b"MOTION").unwrap();
        if cut < motion_at {
            prop_assert!(r.is_err());
        }
    }

    #[test]
    fn mutated_tokens_never_panic(pos in 0usize..13_494, byte in any::<u8>()) {
        let mut b = fixture("test_ok.bvh");
        let p = pos % b.len();
        b[p] = byte;
        let _ = bvh::parse(&b);
    }
}

/// A standing skeleton (cm) with both arms along ±X from shoulders at 140 cm; the right arm's
/// shoulder channels are `Xrotation Zrotation Yrotation`, everything else Z X Y. `frame(f)`
/// gives (hips x, right shoulder X, right shoulder Z, right elbow Z) per frame.
fn arm_bvh(frames: usize, fps: f64, frame: impl Fn(usize) -> [f64; 4]) -> Motion {
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n \
         JOINT Spine\n {\n  OFFSET 0 50 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
         JOINT Head\n  {\n   OFFSET 0 30 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   End Site\n   {\n    OFFSET 0 0 0\n   }\n  }\n  \
         JOINT RightArm\n  {\n   OFFSET -15 0 0\n   CHANNELS 3 Xrotation Zrotation Yrotation\n   \
         JOINT RightForeArm\n   {\n    OFFSET -30 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    \
         JOINT RightHand\n    {\n     OFFSET -30 0 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n     End Site\n     {\n      OFFSET -5 0 0\n     }\n    }\n   }\n  }\n  \
         JOINT LeftArm\n  {\n   OFFSET 15 0 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   \
         JOINT LeftForeArm\n   {\n    OFFSET 30 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    \
         JOINT LeftHand\n    {\n     OFFSET 30 0 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n     End Site\n     {\n      OFFSET 5 0 0\n     }\n    }\n   }\n  }\n }\n \
         JOINT Leg\n {\n  OFFSET 0 -90 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 0 0\n  }\n }\n}\n",
    );
    s.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: {}\n",
        1.0 / fps
    ));
    for f in 0..frames {
        let [hx, sx, sz, ez] = frame(f);
        s.push_str(&format!(
            "{hx} 90 0 0 0 0  0 0 0  0 0 0  {sx} {sz} 0  {ez} 0 0  0 0 0  0 0 0  0 0 0  0 0 0  0 0 0\n"
        ));
    }
    bvh::parse(s.as_bytes()).unwrap()
}

fn track_of(m: &Motion) -> expressgesture::motion::BodyTrack {
    let roles = JointMap::default().resolve(m.skeleton()).unwrap();
    let space = expressgesture::motion::BodySpace::resolve(m, None, None).unwrap();
    assert_eq!(space.unit, expressgesture::motion::Unit::Cm);
    expressgesture::motion::BodyTrack::new(m, &roles, &space)
}

#[test]
fn a_straight_arm_swinging_at_a_known_rate_has_the_known_path_and_speed() {
    // The right arm (60 cm shoulder to wrist) turns 3° per frame about Z at 30 fps (90°/s) for
    // 1 s while the hips walk sideways: the wrist moves 30 chords of a 0.60 m circle.
    let m = arm_bvh(31, 30.0, |f| [2.0 * f as f64, 0.0, 3.0 * f as f64, 0.0]);
    let t = track_of(&m);
    let p = expressgesture::params::stroke_params(&t, 0, 30).unwrap();
    let size = 30.0 * 2.0 * 0.60 * (1.5_f64).to_radians().sin();
    assert_eq!(p.hand, expressgesture::segment::Hand::Right);
    assert!(
        (p.values[2] - size).abs() < 1e-9,
        "{} vs {size}",
        p.values[2]
    );
    assert!((p.values[0] - size).abs() < 1e-9);
    assert!(p.values[1].abs() < 1e-6, "constant speed: {}", p.values[1]);
    // A straight arm has no swivel plane; the skeleton has no fingers.
    assert!(p.values[3].is_nan() && p.values[4].is_nan());
}

#[test]
fn an_elbow_turned_about_the_shoulder_wrist_axis_has_that_swivel() {
    // Upper arm 30° below the horizontal, elbow bent 60° so the wrist sits on the shoulder's
    // X axis; turning the shoulder about X by φ swings the elbow about that axis by φ.
    for phi in [0.0, 20.0, 45.0, 90.0, 150.0] {
        let m = arm_bvh(3, 30.0, |_| [0.0, phi, 30.0, -60.0]);
        let t = track_of(&m);
        let sw = expressgesture::params::swivel(&t.right, 0, 2);
        assert!((sw - phi).abs() < 1e-9, "{phi} -> {sw}");
    }
}

#[test]
fn the_standard_rig_as_glb_passes_the_khronos_validator() {
    use expressgesture::motion::{BodySpace, Unit, UpAxis, glb, rig};
    let motion = rig::t_pose(1.0 / 30.0);
    let space = BodySpace {
        unit: Unit::Cm,
        unit_detected: false,
        up: UpAxis::Y,
    };
    let bytes = glb::write(&motion, &space, &serde_json::json!({"rig": "standard"})).unwrap();
    // Kept in cargo's scratch folder for the Blender check (tools/blender_gltf_check.py).
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("standard_rig_t_pose.glb");
    std::fs::write(&path, &bytes).unwrap();
    crate::helpers::assert_gltf_valid(&path);
}
