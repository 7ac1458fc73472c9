//! The standard rig (`../shared/docs/rig.md`): the humanoid skeleton the project's own output
//! speaks unless a user brings theirs. Mixamo's joint names and hierarchy (no `mixamorig:`
//! prefix), Y up, facing +Z with its left on +X, a T-pose bind (every rest rotation is the
//! identity, so all-zero rotation channels give the T-pose), five three-joint fingers per hand,
//! centimetres.
//!
//! Built in code from Winter's anthropometric proportions of an adult of 175 cm (*Biomechanics
//! and Motor Control of Human Movement*, 4th ed., fig. 4.1), so the numbers below are the
//! documentation: fractions of the height unless said otherwise. `db/rig.bvh` is this skeleton
//! written out (`expressgesture db rig -o db/rig.bvh`); a test keeps the two equal.

use super::{Channel, Joint, Motion, Skeleton};

/// Height of the standard rig's adult, cm.
pub const HEIGHT_CM: f64 = 175.0;

/// Joints with channels in the standard rig (the glTF skin's joint count).
pub const JOINT_COUNT: usize = 52;

/// End sites in the standard rig (head top, ten fingertips, two toes).
pub const END_SITE_COUNT: usize = 13;

// Winter's segment proportions, fractions of the height.
const HIP_JOINT_HEIGHT: f64 = 0.530;
const SHOULDER_HEIGHT: f64 = 0.818;
const SHOULDER_WIDTH: f64 = 0.259;
const HIP_WIDTH: f64 = 0.191;
const UPPER_ARM: f64 = 0.186;
const FOREARM: f64 = 0.146;
const HAND: f64 = 0.108;
const THIGH: f64 = 0.245;
const SHANK: f64 = 0.246;
const ANKLE_HEIGHT: f64 = 0.039;
const FOOT: f64 = 0.152;
const CHIN_TO_CROWN: f64 = 0.130;

// How the hips-to-shoulder line is shared out: Spine, Spine1, Spine2 and Neck (which sits on the
// shoulder line). Three near-even trunk segments let the chest bend in a curve, not at one joint.
const TRUNK_SHARES: [f64; 4] = [0.20, 0.24, 0.24, 0.32];
// The clavicle's root beside the sternum: out from the midline and a little below the shoulder
// line, so that the clavicle rises slightly towards the shoulder joint.
const CLAVICLE_ROOT_OUT: f64 = 0.020;
const CLAVICLE_ROOT_BELOW_SHOULDER: f64 = 0.014;
// Ball of the foot above the ground, and the foot's share ahead of the ankle up to the ball and
// from the ball to the toe tip (the heel takes the remaining quarter behind the ankle).
const BALL_HEIGHT: f64 = 0.010;
const FOOT_TO_BALL: f64 = 0.50;
const BALL_TO_TOE: f64 = 0.25;

/// One finger in the T-pose, in fractions of the hand length (wrist to middle fingertip): the
/// knuckle's place relative to the wrist (along the arm, up, forward) and the three phalanges'
/// lengths from the knuckle out.
struct Finger {
    name: &'static str,
    knuckle: [f64; 3],
    phalanges: [f64; 3],
    /// The phalanges' direction (left hand; along the arm unless it is the thumb).
    direction: [f64; 3],
}

/// Metacarpal and phalanx lengths from hand anthropometry (the middle finger's metacarpal about
/// 47 % of the hand length, its phalanges 23/17/13 %; index and ring a little shorter, the
/// little finger about four fifths of the middle one). The thumb starts at its carpometacarpal
/// joint near the wrist and points 45° forward and down from the arm.
const FINGERS: [Finger; 5] = [
    Finger {
        name: "Thumb",
        knuckle: [0.12, -0.02, 0.12],
        phalanges: [0.25, 0.17, 0.14],
        direction: [0.6509, -0.3906, 0.6509],
    },
    Finger {
        name: "Index",
        knuckle: [0.45, 0.0, 0.14],
        phalanges: [0.22, 0.16, 0.125],
        direction: [1.0, 0.0, 0.0],
    },
    Finger {
        name: "Middle",
        knuckle: [0.47, 0.0, 0.04],
        phalanges: [0.23, 0.17, 0.13],
        direction: [1.0, 0.0, 0.0],
    },
    Finger {
        name: "Ring",
        knuckle: [0.45, 0.0, -0.05],
        phalanges: [0.22, 0.165, 0.125],
        direction: [1.0, 0.0, 0.0],
    },
    Finger {
        name: "Pinky",
        knuckle: [0.41, 0.0, -0.14],
        phalanges: [0.18, 0.13, 0.11],
        direction: [1.0, 0.0, 0.0],
    },
];

/// The standard rig, 52 joints and 13 end sites in depth-first order (Hips first). End sites are
/// unnamed, as BVH has them; [`end_site_name`] gives the names rig.md uses for them.
pub fn standard_rig() -> Skeleton {
    let mut b = Builder::default();
    let h = HEIGHT_CM;

    let hips = b.joint("Hips", None, [0.0, HIP_JOINT_HEIGHT * h, 0.0]);
    let trunk = (SHOULDER_HEIGHT - HIP_JOINT_HEIGHT) * h;
    let spine = b.joint("Spine", Some(hips), [0.0, TRUNK_SHARES[0] * trunk, 0.0]);
    let spine1 = b.joint("Spine1", Some(spine), [0.0, TRUNK_SHARES[1] * trunk, 0.0]);
    let spine2 = b.joint("Spine2", Some(spine1), [0.0, TRUNK_SHARES[2] * trunk, 0.0]);
    let neck = b.joint("Neck", Some(spine2), [0.0, TRUNK_SHARES[3] * trunk, 0.0]);
    // The head joint sits at the chin's height: the neck is the rest of the way from the shoulder
    // line, the head the chin-to-crown length.
    let chin = (1.0 - CHIN_TO_CROWN - SHOULDER_HEIGHT) * h;
    let head = b.joint("Head", Some(neck), [0.0, chin, 0.0]);
    b.end_site(head, [0.0, CHIN_TO_CROWN * h, 0.0]);

    let spine2_height = HIP_JOINT_HEIGHT
        + (TRUNK_SHARES[0] + TRUNK_SHARES[1] + TRUNK_SHARES[2])
            * (SHOULDER_HEIGHT - HIP_JOINT_HEIGHT);
    for (side, sign) in [("Left", 1.0), ("Right", -1.0)] {
        let clavicle = b.joint(
            &format!("{side}Shoulder"),
            Some(spine2),
            [
                sign * CLAVICLE_ROOT_OUT * h,
                (SHOULDER_HEIGHT - CLAVICLE_ROOT_BELOW_SHOULDER - spine2_height) * h,
                0.0,
            ],
        );
        let arm = b.joint(
            &format!("{side}Arm"),
            Some(clavicle),
            [
                sign * (SHOULDER_WIDTH / 2.0 - CLAVICLE_ROOT_OUT) * h,
                CLAVICLE_ROOT_BELOW_SHOULDER * h,
                0.0,
            ],
        );
        let forearm = b.joint(
            &format!("{side}ForeArm"),
            Some(arm),
            [sign * UPPER_ARM * h, 0.0, 0.0],
        );
        let hand = b.joint(
            &format!("{side}Hand"),
            Some(forearm),
            [sign * FOREARM * h, 0.0, 0.0],
        );
        let hand_length = HAND * h;
        for finger in &FINGERS {
            let scaled = |v: [f64; 3], len: f64| [sign * v[0] * len, v[1] * len, v[2] * len];
            let mut parent = hand;
            let mut offset = scaled(finger.knuckle, hand_length);
            for (k, &len) in finger.phalanges.iter().enumerate() {
                let name = format!("{side}Hand{}{}", finger.name, k + 1);
                parent = b.joint(&name, Some(parent), offset);
                offset = scaled(finger.direction, len * hand_length);
            }
            b.end_site(parent, offset);
        }
    }

    for (side, sign) in [("Left", 1.0), ("Right", -1.0)] {
        let up_leg = b.joint(
            &format!("{side}UpLeg"),
            Some(hips),
            [sign * HIP_WIDTH / 2.0 * h, 0.0, 0.0],
        );
        let leg = b.joint(&format!("{side}Leg"), Some(up_leg), [0.0, -THIGH * h, 0.0]);
        let foot = b.joint(&format!("{side}Foot"), Some(leg), [0.0, -SHANK * h, 0.0]);
        let toe = b.joint(
            &format!("{side}ToeBase"),
            Some(foot),
            [
                0.0,
                (BALL_HEIGHT - ANKLE_HEIGHT) * h,
                FOOT_TO_BALL * FOOT * h,
            ],
        );
        b.end_site(toe, [0.0, 0.0, BALL_TO_TOE * FOOT * h]);
    }

    Skeleton::new(b.joints).expect("the standard rig is a valid skeleton")
}

/// The name of an end site below the joint `parent_name`, for formats whose leaves are named
/// (glTF nodes): Mixamo's names on the standard rig (`HeadTop_End`, `LeftHandIndex4`,
/// `LeftToe_End`), `<parent>_End` for any other skeleton's.
pub fn end_site_name(parent_name: &str) -> String {
    if parent_name == "Head" {
        return "HeadTop_End".to_owned();
    }
    if let Some(side) = parent_name.strip_suffix("ToeBase") {
        return format!("{side}Toe_End");
    }
    match parent_name.strip_suffix(|c: char| c.is_ascii_digit() && c != '9') {
        Some(stem) if !stem.is_empty() => {
            let last = parent_name.as_bytes()[parent_name.len() - 1];
            format!("{stem}{}", char::from(last + 1))
        }
        _ => format!("{parent_name}_End"),
    }
}

/// The standard rig standing in its T-pose: one frame, the root at its offset, every rotation 0.
pub fn t_pose(frame_time_s: f64) -> Motion {
    let skeleton = standard_rig();
    let mut values = vec![0.0; skeleton.channel_count()];
    let root = &skeleton.joints()[0];
    for (k, c) in root.channels.iter().enumerate() {
        if !c.is_rotation() {
            values[k] = root.offset[c.axis()];
        }
    }
    Motion::new(skeleton, frame_time_s, values).expect("one frame of finite values")
}

/// Collects nodes depth-first, as [`Skeleton::new`] wants them (every parent before its children;
/// a joint's subtree is complete before its next sibling starts).
#[derive(Default)]
struct Builder {
    joints: Vec<Joint>,
}

impl Builder {
    fn joint(&mut self, name: &str, parent: Option<usize>, offset: [f64; 3]) -> usize {
        // Mixamo's BVH layout: the root positions then rotates, every joint rotates Z, X, Y.
        let rotations = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
        let channels = if parent.is_none() {
            let mut c = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
            c.extend(rotations);
            c
        } else {
            rotations.to_vec()
        };
        self.push(Joint {
            name: name.to_owned(),
            parent,
            offset: offset.map(round_offset),
            channels,
            end_site: false,
        })
    }

    fn end_site(&mut self, parent: usize, offset: [f64; 3]) -> usize {
        self.push(Joint {
            name: String::new(),
            parent: Some(parent),
            offset: offset.map(round_offset),
            channels: Vec::new(),
            end_site: true,
        })
    }

    fn push(&mut self, joint: Joint) -> usize {
        self.joints.push(joint);
        self.joints.len() - 1
    }
}

/// Offsets to a hundredth of a millimetre: the BVH file then shows short, exact numbers and
/// reads back to the same values.
fn round_offset(v: f64) -> f64 {
    let r = (v * 1000.0).round() / 1000.0;
    if r == 0.0 { 0.0 } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::fk::ForwardKinematics;
    use crate::motion::{JointMap, bvh};

    fn position(rig: &Skeleton, name: &str) -> [f64; 3] {
        let motion = t_pose(1.0 / 30.0);
        let mut fk = ForwardKinematics::new(rig);
        let p = fk.pose(rig, motion.frame(0))[rig.find(name).unwrap()];
        [p[0], p[1], p[2]]
    }

    fn end_site_position(rig: &Skeleton, name: &str) -> [f64; 3] {
        let i = (0..rig.len())
            .find(|&i| {
                let j = &rig.joints()[i];
                j.end_site && end_site_name(&rig.joints()[j.parent.unwrap()].name) == name
            })
            .unwrap();
        let motion = t_pose(1.0 / 30.0);
        let mut fk = ForwardKinematics::new(rig);
        let p = fk.pose(rig, motion.frame(0))[i];
        [p[0], p[1], p[2]]
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 0.02
    }

    #[test]
    fn the_rig_has_rig_md_joints_and_end_sites() {
        let rig = standard_rig();
        assert_eq!(rig.joint_count(), JOINT_COUNT);
        assert_eq!(rig.end_site_count(), END_SITE_COUNT);
        for name in [
            "Hips",
            "Spine2",
            "Head",
            "LeftShoulder",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
            "LeftHandThumb1",
            "LeftHandPinky3",
            "RightHandIndex2",
            "LeftUpLeg",
            "RightToeBase",
        ] {
            assert!(rig.find(name).is_some(), "{name} missing");
        }
    }

    #[test]
    fn the_t_pose_has_winters_proportions() {
        let rig = standard_rig();
        let h = HEIGHT_CM;
        assert!(close(position(&rig, "Hips")[1], 0.530 * h));
        let shoulder = position(&rig, "LeftArm");
        assert!(close(shoulder[1], 0.818 * h) && close(shoulder[0], 0.259 * h / 2.0));
        let r_shoulder = position(&rig, "RightArm");
        assert!(close(r_shoulder[0], -shoulder[0]));
        // Arms horizontal along ±X: elbow and wrist at the shoulder's height and depth.
        let elbow = position(&rig, "LeftForeArm");
        let wrist = position(&rig, "LeftHand");
        assert!(close(elbow[0] - shoulder[0], 0.186 * h) && close(elbow[1], shoulder[1]));
        assert!(close(wrist[0] - elbow[0], 0.146 * h) && close(wrist[2], 0.0));
        // Wrist to middle fingertip is the hand length, straight along the arm.
        let tip = end_site_position(&rig, "LeftHandMiddle4");
        assert!(close(tip[0] - wrist[0], 0.108 * h) && close(tip[1], wrist[1]));
        // The thumb points forward and down.
        let thumb = end_site_position(&rig, "LeftHandThumb4");
        assert!(thumb[2] > wrist[2] + 2.0 && thumb[1] < wrist[1]);
        // Crown at the full height, ankles at theirs, toes forward.
        assert!(close(end_site_position(&rig, "HeadTop_End")[1], h));
        assert!(close(position(&rig, "LeftFoot")[1], 0.039 * h));
        let toe = end_site_position(&rig, "LeftToe_End");
        assert!(toe[2] > 0.0 && close(toe[2], 0.75 * 0.152 * h));
        assert!(close(position(&rig, "LeftUpLeg")[0], 0.191 * h / 2.0));
    }

    #[test]
    fn end_sites_take_mixamo_names() {
        let rig = standard_rig();
        let mut names: Vec<String> = rig
            .joints()
            .iter()
            .filter(|j| j.end_site)
            .map(|j| end_site_name(&rig.joints()[j.parent.unwrap()].name))
            .collect();
        names.sort();
        assert_eq!(names.len(), END_SITE_COUNT);
        assert!(names.contains(&"HeadTop_End".to_owned()));
        assert!(names.contains(&"LeftHandThumb4".to_owned()));
        assert!(names.contains(&"RightToe_End".to_owned()));
        assert_eq!(end_site_name("jaw"), "jaw_End");
        assert_eq!(end_site_name("Finger9"), "Finger9_End");
    }

    #[test]
    fn the_role_code_finds_arms_and_fingers() {
        let rig = standard_rig();
        let roles = JointMap::default().resolve(&rig).unwrap();
        assert_eq!(roles.hips, rig.find("Hips").unwrap());
        for (arm, side) in [(&roles.left, "Left"), (&roles.right, "Right")] {
            assert_eq!(arm.clavicle, rig.find(&format!("{side}Shoulder")));
            assert_eq!(arm.shoulder, rig.find(&format!("{side}Arm")).unwrap());
            assert_eq!(arm.elbow, rig.find(&format!("{side}ForeArm")).unwrap());
            assert_eq!(arm.wrist, rig.find(&format!("{side}Hand")).unwrap());
            assert_eq!(arm.fingertips.len(), 5);
            let chains = arm.fingers(&rig);
            assert_eq!(chains.len(), 5);
            assert!(chains.iter().all(|c| c.len() == 3));
            assert_eq!(rig.joints()[chains[0][0]].name, format!("{side}HandThumb1"));
        }
    }

    #[test]
    fn db_rig_bvh_is_the_rig_written_out() {
        let text = bvh::write_as_read(&t_pose(1.0 / 30.0));
        let shipped = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/db/rig.bvh"))
            .expect("db/rig.bvh (rebuild: expressgesture db rig -o db/rig.bvh)");
        assert_eq!(
            text, shipped,
            "db/rig.bvh is stale: rebuild with `expressgesture db rig -o db/rig.bvh`"
        );
        let read = bvh::parse_str(&shipped).unwrap();
        assert!(read.skeleton().same_topology(&standard_rig()));
        for (a, b) in read.skeleton().joints().iter().zip(standard_rig().joints()) {
            assert_eq!(a.offset, b.offset);
            assert_eq!(a.channels, b.channels);
        }
    }
}
