//! Retargeting onto skeletons of other conventions keeps each skeleton's hierarchy and the
//! gestures: the hand-to-hand and hand-to-head distance curves, in arm lengths, correlate with
//! the standard rig's. Fixtures and their sources: `tests/fixtures/README-motion.md`.

use expressgesture::model::pearson as correlation;
use expressgesture::motion::character::Character;
use expressgesture::motion::fk::ForwardKinematics;
use expressgesture::motion::retarget::{Retarget, RetargetError, bind_pose, reference_pose};
use expressgesture::motion::rig::standard_rig;
use expressgesture::motion::{HumanoidRoles, JointMap, Motion, Skeleton, bvh};
use glam::DVec3;

fn fixture(name: &str) -> Motion {
    let p = crate::helpers::fixture("motion", name);
    bvh::parse(&std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// The real Bandai clip and the plan of it onto `target` (given in its reference pose).
fn bandai_onto(target: &Skeleton, target_reference: &[f64]) -> (Motion, Motion) {
    let source = fixture("bandai_byebye_chimpira_10fps.bvh");
    let plan = Retarget::plan(
        source.skeleton(),
        &reference_pose(&source),
        &JointMap::default(),
        target,
        target_reference,
        &JointMap::default(),
    )
    .unwrap();
    let out = plan.apply(&source).unwrap();
    (source, out)
}

/// Per frame, the angle (degrees) between hips-to-head and where it points in `reference`: how
/// far the body leans or turns from its reference pose.
fn lean_deg(m: &Motion, reference: &[f64]) -> Vec<f64> {
    let s = m.skeleton();
    let roles = JointMap::default().resolve_humanoid(s).unwrap();
    let mut fk = ForwardKinematics::new(s);
    let up = |p: &[DVec3]| (p[roles.head] - p[roles.joints.hips]).normalize();
    let rest = up(fk.pose(s, reference));
    (0..m.frames())
        .map(|f| {
            let now = up(fk.pose(s, m.frame(f)));
            rest.dot(now).clamp(-1.0, 1.0).acos().to_degrees()
        })
        .collect()
}

/// The body leans as the source's does: in every frame hips-to-head is within 3° as far from
/// its reference pose as the source's is from its own (a body lying down, or bowing where the
/// source stands, is tens of degrees off). The Bandai clip itself bows by up to 38°.
fn assert_leans_like(source_lean: &[f64], m: &Motion, reference: &[f64], name: &str) {
    let lean = lean_deg(m, reference);
    assert_eq!(lean.len(), source_lean.len(), "{name}");
    for (f, (a, b)) in lean.iter().zip(source_lean).enumerate() {
        assert!(
            (a - b).abs() < 3.0,
            "{name}, frame {f}: leans {a:.1}°, the source {b:.1}°"
        );
    }
}

/// Per frame: left hand to right hand, left hand to head, right hand to head, in arm lengths.
fn gesture_curves(m: &Motion) -> [Vec<f64>; 3] {
    let s = m.skeleton();
    let roles: HumanoidRoles = JointMap::default().resolve_humanoid(s).unwrap();
    let mut fk = ForwardKinematics::new(s);
    let rest = fk.pose(s, &bind_pose(s)).to_vec();
    let d = |a: DVec3, b: DVec3| a.distance(b);
    let arm = &roles.joints.left;
    let arm_length = d(rest[arm.shoulder], rest[arm.elbow]) + d(rest[arm.elbow], rest[arm.wrist]);
    let (l, r, h) = (
        roles.joints.left.wrist,
        roles.joints.right.wrist,
        roles.head,
    );
    let mut curves = [Vec::new(), Vec::new(), Vec::new()];
    for f in 0..m.frames() {
        let p = fk.pose(s, m.frame(f));
        curves[0].push(d(p[l], p[r]) / arm_length);
        curves[1].push(d(p[l], p[h]) / arm_length);
        curves[2].push(d(p[r], p[h]) / arm_length);
    }
    curves
}

/// Population standard deviation.
fn sd(a: &[f64]) -> f64 {
    expressgesture::stats::mean_std(a.iter().copied()).1
}

#[test]
fn gestures_survive_retargeting_onto_every_convention() {
    let standard = standard_rig();
    let (source, on_standard) = bandai_onto(&standard, &bind_pose(&standard));
    let source_lean = lean_deg(&source, &reference_pose(&source));
    let reference = gesture_curves(&on_standard);
    // The standard rig's gestures are the source's own.
    for (k, (a, b)) in gesture_curves(&source).iter().zip(&reference).enumerate() {
        let r = correlation(a, b);
        println!(
            "bandai source vs standard rig, curve {k}: r = {r:.4} (sd {:.3})",
            sd(a)
        );
        assert!(r >= 0.9, "curve {k}: r = {r}");
    }
    for name in [
        "bandai_byebye_chimpira_10fps.bvh",
        "cmu_daz_tpose.bvh",
        "cmu_daz_apose.bvh",
        "rigify_def_zup.bvh",
    ] {
        let rig = fixture(name);
        let target = rig.skeleton().clone();
        let (_, out) = bandai_onto(&target, &reference_pose(&rig));
        assert_leans_like(&source_lean, &out, &reference_pose(&rig), name);
        // The hierarchy, names, offsets and channel order are the target's, through a BVH round
        // trip.
        let written = bvh::parse_str(&bvh::write_as_read(&out)).unwrap();
        assert_eq!(written.skeleton(), &target, "{name}");
        assert_eq!(written.frames(), source.frames());
        for (k, (a, b)) in gesture_curves(&out).iter().zip(&reference).enumerate() {
            let r = correlation(a, b);
            println!("{name}, curve {k}: r = {r:.4}");
            assert!(r >= 0.9, "{name}, curve {k}: r = {r}");
        }
    }
    // A convention the role code was not tuned on, read from a GLB: Unity Humanoid names in a
    // namespace, A-pose bind, 90 % scale.
    let character = Character::read(&crate::helpers::unity_apose_glb()).unwrap();
    let target = character.skeleton();
    let (_, out) = bandai_onto(target, &bind_pose(target));
    assert_leans_like(&source_lean, &out, &bind_pose(target), "unity_apose.glb");
    let written = bvh::parse_str(&bvh::write_as_read(&out)).unwrap();
    assert_eq!(written.skeleton(), target);
    for (k, (a, b)) in gesture_curves(&out).iter().zip(&reference).enumerate() {
        let r = correlation(a, b);
        println!("unity_apose.glb, curve {k}: r = {r:.4}");
        assert!(r >= 0.9, "unity_apose.glb, curve {k}: r = {r}");
    }
}

#[test]
fn the_standard_rigs_gestures_carry_over_to_the_other_conventions_too() {
    let standard = standard_rig();
    let (_, on_standard) = bandai_onto(&standard, &bind_pose(&standard));
    let reference = gesture_curves(&on_standard);
    let source_lean = lean_deg(&on_standard, &bind_pose(&standard));
    for name in ["cmu_daz_apose.bvh", "rigify_def_zup.bvh"] {
        let target = fixture(name).skeleton().clone();
        let out = Retarget::between(&standard, &target)
            .unwrap()
            .apply(&on_standard)
            .unwrap();
        assert_leans_like(&source_lean, &out, &bind_pose(&target), name);
        for (k, (a, b)) in gesture_curves(&out).iter().zip(&reference).enumerate() {
            let r = correlation(a, b);
            assert!(r >= 0.9, "{name}, curve {k}: r = {r}");
        }
    }
}

#[test]
fn cmu_collar_and_shoulder_are_told_apart_by_structure() {
    let cmu = fixture("cmu_daz_tpose.bvh");
    let s = cmu.skeleton();
    let roles = JointMap::default().resolve_humanoid(s).unwrap();
    let name = |i: usize| s.joints()[i].name.as_str();
    let left = &roles.joints.left;
    assert_eq!(left.clavicle.map(name), Some("lCollar"));
    assert_eq!(name(left.shoulder), "lShoulder");
    assert_eq!(name(left.elbow), "lElbow");
    assert_eq!(name(left.wrist), "lHand");
    assert_eq!(name(roles.joints.hips), "hip");
    assert_eq!(name(roles.head), "head");
    let leg = roles.legs[0].as_ref().unwrap();
    assert_eq!(
        (name(leg.hip), name(leg.knee), name(leg.ankle)),
        ("lHip", "lKnee", "lFoot")
    );
}

#[test]
fn rigify_twist_bones_are_skipped_and_the_hips_found_by_structure() {
    let rigify = fixture("rigify_def_zup.bvh");
    let s = rigify.skeleton();
    let roles = JointMap::default().resolve_humanoid(s).unwrap();
    let name = |i: usize| s.joints()[i].name.as_str();
    let right = &roles.joints.right;
    assert_eq!(right.clavicle.map(name), Some("DEF-shoulder.R"));
    assert_eq!(name(right.shoulder), "DEF-upper_arm.R");
    assert_eq!(name(right.elbow), "DEF-forearm.R");
    assert_eq!(name(right.wrist), "DEF-hand.R");
    assert_eq!(name(roles.joints.hips), "DEF-spine");
    assert_eq!(name(roles.head), "DEF-spine.006");
    assert_eq!(
        roles.spine.iter().map(|&j| name(j)).collect::<Vec<_>>(),
        ["DEF-spine.001", "DEF-spine.002", "DEF-spine.003"]
    );
}

#[test]
fn a_skeleton_without_arms_is_refused_naming_the_missing_role() {
    let snake = bvh::parse_str(
        "HIERARCHY\nROOT Head\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Body\n{\nOFFSET 0 0 -10\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT Tail\n{\nOFFSET 0 0 -10\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 0 -5\n}\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0 0 0 0 0 0 0\n",
    )
    .unwrap();
    let e = Retarget::between(&standard_rig(), snake.skeleton()).unwrap_err();
    assert!(
        matches!(
            e,
            RetargetError::Roles {
                which: "target",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("left wrist"), "{e}");
}

#[test]
fn an_engine_on_a_bandai_database_writes_on_the_standard_rig() {
    use expressgesture::db::GestureDb;
    use expressgesture::db::ingest::{self, BuildSettings, StrokeSpec};
    use expressgesture::pipeline::{Engine, GenerateRequest};
    use expressgesture::segment::{Hand, StrokeInterval};

    let path = crate::helpers::fixture("motion", "bandai_byebye_chimpira_10fps.bvh");
    let files = ingest::collect_inputs(&[path]).unwrap();
    let sources = ingest::load_sources(&files, &JointMap::default(), &|| {}).unwrap();
    let strokes: Vec<StrokeSpec> = [
        (0.5, 1.2, Hand::Both),
        (1.5, 2.3, Hand::Right),
        (2.6, 3.4, Hand::Left),
        (3.6, 4.4, Hand::Both),
    ]
    .into_iter()
    .map(|(start_s, end_s, hand)| StrokeSpec {
        source: 0,
        interval: StrokeInterval {
            start_s,
            end_s,
            hand,
        },
        speaker: None,
        label: None,
    })
    .collect();
    let settings = BuildSettings {
        speaker: "bandai".into(),
        ..BuildSettings::default()
    };
    let (bytes, _) = ingest::build(&sources, &strokes, &settings).unwrap();
    let db = GestureDb::open(bytes).unwrap();
    assert_ne!(
        &db.meta().skeleton,
        &standard_rig(),
        "the test needs another skeleton"
    );
    let engine = Engine::from_parts(db, expressgesture::builtin::model_bytes(), "builtin").unwrap();
    let clip = crate::helpers::decode(&crate::helpers::example_wav());
    let (schedule, motion) = engine.run(&clip, &GenerateRequest::default()).unwrap();
    assert!(!schedule.gestures.is_empty());
    let standard = standard_rig();
    assert_eq!(motion.skeleton(), &standard);
    // Carried over from a skeleton whose bind pose lies folded, the body still stands: it leans
    // no more than the Bandai clips bow (under 45°), never lies down (90°).
    let lean = lean_deg(&motion, &bind_pose(&standard));
    let most = lean.iter().copied().fold(0.0, f64::max);
    assert!(most < 45.0, "the engine's output leans {most:.1}°");
}
