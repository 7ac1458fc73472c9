//! A user's character: the humanoid skeleton of a BVH or glTF file (`generate --rig FILE`,
//! `POST /v1/rigs`), read once and checked, to retarget every animation onto.
//!
//! The bytes decide the format: `glTF` magic is a GLB, a JSON object (`{`, after white space
//! and an optional byte-order mark) a `.gltf`, anything else is read as BVH.
//!
//! **BVH** keeps the file's skeleton exactly (hierarchy, names, offsets, channel order); its
//! reference pose is [`reference_pose`](retarget::reference_pose) of the file.
//!
//! **glTF** (binary or JSON; buffers are not read, so a `.gltf` with external files works too):
//! the joints of the first skin, each joint's parent the nearest ancestor node that is a joint
//! too, in the nodes' depth-first order, and exactly one root. The bind pose is the nodes' rest
//! transforms (what exporters write; inverse bind matrices live in buffers and are not needed).
//! It becomes a BVH skeleton whose zero pose is that bind pose: every offset is the joint's
//! position minus its parent's in the scene's space (all node transforms applied, so an
//! armature's scale or Z-up rotation is taken out), in centimetres, Y up as glTF is. The rest
//! rotations themselves are not kept — a BVH joint has none — so the output is BVH on that
//! skeleton (the user's names and hierarchy, joint frames aligned with the world), which
//! Blender, MotionBuilder and Unity's BVH importers retarget by name. The root has six channels
//! (position, then rotation), every other joint three, all in Z X Y order; a leaf joint gets an
//! end site towards its first child node that is not a joint, or of zero length.

use glam::{DMat4, DVec3};

use super::bvh::{self, BvhError};
use super::retarget::{self, Retarget, RetargetError, reference_pose_with};
use super::roles::{HumanoidRoles, JointMap};
use super::{Channel, Joint, Motion, Skeleton, SkeletonError, rig};

/// The file a character came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CharacterFormat {
    /// BVH text.
    Bvh,
    /// glTF 2.0 binary.
    Glb,
    /// glTF 2.0 JSON.
    Gltf,
}

impl std::fmt::Display for CharacterFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Bvh => "BVH",
            Self::Glb => "GLB",
            Self::Gltf => "glTF",
        })
    }
}

/// Why bytes are not a usable character.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CharacterError {
    /// The bytes are not a readable BVH file.
    #[error("not a readable BVH file (nor glTF): {0}")]
    Bvh(#[source] BvhError),
    /// The bytes are glTF that cannot be read, or hold no usable skeleton.
    #[error("{format} file: {message}")]
    Gltf {
        /// GLB or glTF JSON.
        format: CharacterFormat,
        /// What is wrong.
        message: String,
    },
    /// The joints do not form a valid skeleton.
    #[error("{format} file: the skeleton: {source}")]
    Skeleton {
        /// Where it came from.
        format: CharacterFormat,
        /// What is wrong with it.
        #[source]
        source: SkeletonError,
    },
    /// The skeleton is readable but not a humanoid the retargeter can drive.
    #[error("{0}")]
    NotHumanoid(#[source] RetargetError),
}

/// A humanoid skeleton to write animations on, checked against the standard rig once.
#[derive(Debug, Clone)]
pub struct Character {
    format: CharacterFormat,
    skeleton: Skeleton,
    reference: Vec<f64>,
    map: JointMap,
    roles: HumanoidRoles,
}

impl Character {
    /// Reads a BVH, GLB or glTF file, finding its joints by the default names and by
    /// structure, and checks that the standard rig can be retargeted onto its skeleton.
    ///
    /// # Errors
    /// [`CharacterError`]: unreadable bytes, a skeleton that is not valid, or one whose
    /// humanoid roles cannot be found (the message names the missing role).
    pub fn read(bytes: &[u8]) -> Result<Self, CharacterError> {
        Self::read_with(bytes, &JointMap::default())
    }

    /// [`Character::read`] with joints named by `map` (the JSON of a `--joint-map` file):
    /// for a skeleton whose names no convention covers.
    ///
    /// # Errors
    /// As [`Character::read`]; a name in `map` that the skeleton lacks is a
    /// [`CharacterError::NotHumanoid`] naming it.
    pub fn read_with(bytes: &[u8], map: &JointMap) -> Result<Self, CharacterError> {
        let (format, motion) = match sniff(bytes) {
            CharacterFormat::Bvh => (
                CharacterFormat::Bvh,
                bvh::parse(bytes).map_err(CharacterError::Bvh)?,
            ),
            format => (format, gltf_skeleton(bytes, format)?),
        };
        let reference = reference_pose_with(&motion, map);
        let skeleton = motion.skeleton().clone();
        let standard = rig::standard_rig();
        // Planning checks everything the retargeter needs: roles, a body to orient by.
        Retarget::plan(
            &standard,
            &retarget::bind_pose(&standard),
            &JointMap::default(),
            &skeleton,
            &reference,
            map,
        )
        .map_err(CharacterError::NotHumanoid)?;
        let roles = map.resolve_humanoid(&skeleton).map_err(|error| {
            CharacterError::NotHumanoid(RetargetError::Roles {
                which: "target",
                error,
            })
        })?;
        Ok(Self {
            format,
            skeleton,
            reference,
            map: map.clone(),
            roles,
        })
    }

    /// The file format it came from.
    pub fn format(&self) -> CharacterFormat {
        self.format
    }

    /// Its skeleton, as animations on it are written.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The joints found for each role.
    pub fn roles(&self) -> &HumanoidRoles {
        &self.roles
    }

    /// The retargeting from `source` (in its bind pose, on the standard rig's names) onto this
    /// character.
    ///
    /// # Errors
    /// [`RetargetError`] when `source` is not a humanoid skeleton.
    pub fn plan_from(&self, source: &Skeleton) -> Result<Retarget, RetargetError> {
        Retarget::plan(
            source,
            &retarget::bind_pose(source),
            &JointMap::default(),
            &self.skeleton,
            &self.reference,
            &self.map,
        )
    }

    /// `motion` (on `source`'s skeleton) as BVH text on this character, its skeleton as
    /// [`Character::skeleton`] gives it.
    ///
    /// # Errors
    /// [`RetargetError`] when the motion's skeleton is not a humanoid.
    pub fn write_bvh(&self, motion: &Motion) -> Result<String, RetargetError> {
        let plan = self.plan_from(motion.skeleton())?;
        Ok(bvh::write_as_read(&plan.apply(motion)?))
    }

    /// Each role and the name of its joint, trunk and legs included (`spine` and `neck` list
    /// theirs bottom first), for a client to check what was recognised.
    pub fn role_names(&self) -> serde_json::Value {
        let name = |i: usize| self.skeleton.joints()[i].name.clone();
        let names = |v: &[usize]| v.iter().map(|&i| name(i)).collect::<Vec<_>>();
        let r = &self.roles;
        let mut map = serde_json::Map::new();
        map.insert("hips".into(), name(r.joints.hips).into());
        map.insert("spine".into(), names(&r.spine).into());
        map.insert("neck".into(), names(&r.neck).into());
        map.insert("head".into(), name(r.head).into());
        for (side, arm) in [("left", &r.joints.left), ("right", &r.joints.right)] {
            if let Some(c) = arm.clavicle {
                map.insert(format!("{side}_clavicle"), name(c).into());
            }
            map.insert(format!("{side}_shoulder"), name(arm.shoulder).into());
            map.insert(format!("{side}_elbow"), name(arm.elbow).into());
            map.insert(format!("{side}_wrist"), name(arm.wrist).into());
        }
        for (side, leg) in ["left", "right"].iter().zip(&r.legs) {
            if let Some(leg) = leg {
                map.insert(format!("{side}_hip"), name(leg.hip).into());
                map.insert(format!("{side}_knee"), name(leg.knee).into());
                map.insert(format!("{side}_ankle"), name(leg.ankle).into());
                if let Some(t) = leg.toe {
                    map.insert(format!("{side}_toe"), name(t).into());
                }
            }
        }
        serde_json::Value::Object(map)
    }
}

/// The format the bytes are in (by content only).
fn sniff(bytes: &[u8]) -> CharacterFormat {
    if bytes.starts_with(b"glTF") {
        return CharacterFormat::Glb;
    }
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match text.iter().find(|b| !b.is_ascii_whitespace()) {
        Some(b'{') => CharacterFormat::Gltf,
        _ => CharacterFormat::Bvh,
    }
}

/// Metres (glTF) to the centimetres the skeleton is written in.
const CM_PER_M: f64 = 100.0;

/// The skin's joints as a one-frame motion in their bind pose (module docs).
fn gltf_skeleton(bytes: &[u8], format: CharacterFormat) -> Result<Motion, CharacterError> {
    let fail = |message: String| CharacterError::Gltf { format, message };
    let document = gltf::Gltf::from_slice(bytes).map_err(|e| fail(e.to_string()))?;
    let skin = document.skins().next().ok_or_else(|| {
        fail("no skin: a character needs a skinned mesh (the skin lists its joints)".into())
    })?;
    let nodes: Vec<gltf::Node> = document.nodes().collect();
    let n = nodes.len();
    let mut is_joint = vec![false; n];
    for j in skin.joints() {
        is_joint[j.index()] = true;
    }
    // Every node's parent, refusing a node listed as the child of two nodes (or itself).
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for node in &nodes {
        for child in node.children() {
            let c = child.index();
            if parent[c].is_some() || c == node.index() {
                return Err(fail(format!(
                    "node {c} has more than one parent; a node hierarchy must be a tree"
                )));
            }
            parent[c] = Some(node.index());
        }
    }
    // World transforms, from the roots down (iteratively: a hierarchy may be deep). A node
    // never reached lies on a cycle.
    let mut world: Vec<Option<DMat4>> = vec![None; n];
    let mut order = Vec::with_capacity(n);
    let mut stack: Vec<usize> = (0..n).rev().filter(|&i| parent[i].is_none()).collect();
    while let Some(i) = stack.pop() {
        let local =
            DMat4::from_cols_array_2d(&nodes[i].transform().matrix().map(|c| c.map(f64::from)));
        world[i] = Some(parent[i].and_then(|p| world[p]).unwrap_or(DMat4::IDENTITY) * local);
        order.push(i);
        let children: Vec<usize> = nodes[i].children().map(|c| c.index()).collect();
        stack.extend(children.into_iter().rev());
    }
    if order.len() < n {
        return Err(fail("the node hierarchy has a cycle".into()));
    }
    let position = |i: usize| world[i].map_or(DVec3::ZERO, |m| m.w_axis.truncate()) * CM_PER_M;
    // The joints in depth-first order, each under its nearest joint ancestor.
    let nearest_joint_above = |i: usize| {
        let mut p = parent[i];
        while let Some(k) = p {
            if is_joint[k] {
                return Some(k);
            }
            p = parent[k];
        }
        None
    };
    // The joints in depth-first order, each with the node it is.
    let joint_nodes: Vec<usize> = order.into_iter().filter(|&i| is_joint[i]).collect();
    let Some(&root) = joint_nodes.first() else {
        return Err(fail("the skin lists no joints".into()));
    };
    let mut has_joint_child = vec![false; n];
    for &i in &joint_nodes {
        match nearest_joint_above(i) {
            Some(p) => has_joint_child[p] = true,
            None if i == root => {}
            None => {
                return Err(fail(format!(
                    "the skin's joints form more than one hierarchy ('{}' and '{}' have no joint \
                     above them); expected one skeleton",
                    node_name(&nodes[root]),
                    node_name(&nodes[i])
                )));
            }
        }
    }
    // Node index → skeleton index, end sites interleaved after their leaf joint.
    let mut index_of = vec![0usize; n];
    let mut joints: Vec<Joint> = Vec::with_capacity(joint_nodes.len() * 2);
    for &i in &joint_nodes {
        let above = nearest_joint_above(i);
        let mut channels = Vec::with_capacity(6);
        if above.is_none() {
            channels.extend([Channel::Xposition, Channel::Yposition, Channel::Zposition]);
        }
        channels.extend([Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]);
        index_of[i] = joints.len();
        joints.push(Joint {
            name: node_name(&nodes[i]),
            parent: above.map(|p| index_of[p]),
            offset: (position(i) - above.map_or(DVec3::ZERO, position)).to_array(),
            channels,
            end_site: false,
        });
        if !has_joint_child[i] {
            let tip = nodes[i]
                .children()
                .next()
                .map_or(DVec3::ZERO, |c| position(c.index()) - position(i));
            joints.push(Joint {
                name: String::new(),
                parent: Some(index_of[i]),
                offset: tip.to_array(),
                channels: Vec::new(),
                end_site: true,
            });
        }
    }
    let skeleton =
        Skeleton::new(joints).map_err(|source| CharacterError::Skeleton { format, source })?;
    let values = retarget::bind_pose(&skeleton);
    Motion::new(skeleton, 1.0 / 30.0, values).map_err(|e| fail(e.to_string()))
}

/// A node's name, or `node<index>` for an unnamed one.
fn node_name(node: &gltf::Node) -> String {
    node.name()
        .filter(|n| !n.trim().is_empty())
        .map_or_else(|| format!("node{}", node.index()), str::to_owned)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{BodySpace, Unit, UpAxis, glb};
    use proptest::prelude::*;

    fn standard_glb() -> Vec<u8> {
        let space = BodySpace {
            unit: Unit::Cm,
            unit_detected: false,
            up: UpAxis::Y,
        };
        glb::write(&rig::t_pose(1.0 / 30.0), &space, &serde_json::json!({})).unwrap()
    }

    const RIG_BVH: &[u8] = include_bytes!("../../db/rig.bvh");

    /// The Bandai fixture (bones folded along X in its bind pose, so its reference pose is its
    /// first frame) with the arm joints renamed to names no convention knows.
    fn renamed_bandai() -> (String, String) {
        let original =
            include_str!("../../tests/fixtures/motion/bandai_byebye_chimpira_10fps.bvh").to_owned();
        let renamed = arm_names(&original, true);
        (original, renamed)
    }

    /// Bandai's arm joint names (`Hand_L`) to unknown ones (`Grip_A`), or back.
    fn arm_names(bvh: &str, to_unknown: bool) -> String {
        let mut text = bvh.to_owned();
        for (side, tag) in [("L", "A"), ("R", "B")] {
            for (known, unknown) in [
                ("Shoulder", "Clav"),
                ("UpperArm", "Link1"),
                ("LowerArm", "Link2"),
                ("Hand", "Grip"),
            ] {
                let (known, unknown) = (format!("{known}_{side}\n"), format!("{unknown}_{tag}\n"));
                text = if to_unknown {
                    text.replace(&format!("JOINT {known}"), &format!("JOINT {unknown}"))
                } else {
                    text.replace(&unknown, &known)
                };
            }
        }
        text
    }

    #[test]
    fn a_joint_map_finds_what_the_names_do_not_and_the_same_pose_follows() {
        let (original, renamed) = renamed_bandai();
        let e = Character::read(renamed.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("left wrist"), "{e}");
        let map =
            JointMap::from_json(r#"{"left_wrist": "Grip_A", "right_wrist": "Grip_B"}"#).unwrap();
        let named = Character::read_with(renamed.as_bytes(), &map).unwrap();
        let plain = Character::read(original.as_bytes()).unwrap();
        // The reference pose is found through the map too (the folded bind pose does not stand,
        // so both take the first frame), and the same motion lands the same way on both.
        assert_eq!(named.reference, plain.reference);
        let mut motion = rig::t_pose(1.0 / 30.0);
        let arm = motion.skeleton().find("LeftArm").unwrap();
        let at = motion.skeleton().first_channel(arm);
        let mut frames = motion.frame(0).to_vec();
        frames.extend_from_slice(motion.frame(0));
        frames[motion.skeleton().channel_count() + at] = 40.0;
        motion = Motion::new(motion.skeleton().clone(), 1.0 / 30.0, frames).unwrap();
        let on_named = arm_names(&named.write_bvh(&motion).unwrap(), false);
        assert_eq!(on_named, plain.write_bvh(&motion).unwrap());
    }

    #[test]
    fn the_standard_rig_as_glb_reads_back_as_its_skeleton() {
        let character = Character::read(&standard_glb()).unwrap();
        assert_eq!(character.format(), CharacterFormat::Glb);
        let (read, standard) = (character.skeleton(), rig::standard_rig());
        assert!(read.same_topology(&standard));
        for (a, b) in read.joints().iter().zip(standard.joints()) {
            for k in 0..3 {
                assert!(
                    (a.offset[k] - b.offset[k]).abs() < 1e-3,
                    "{}: {a:?} vs {b:?}",
                    b.name
                );
            }
        }
        assert_eq!(character.role_names()["left_shoulder"], "LeftArm");
        assert_eq!(
            Character::read(RIG_BVH).unwrap().format(),
            CharacterFormat::Bvh
        );
    }

    #[test]
    fn node_transforms_above_the_joints_are_applied() {
        // An armature node turned 90° about Y and scaled by 2 above a two-joint chain along +X:
        // the chain ends up along -Z, twice as long, in centimetres.
        let gltf = br#"{"asset":{"version":"2.0"},
            "nodes":[{"name":"Armature","rotation":[0,0.7071068,0,0.7071068],"scale":[2,2,2],"children":[1]},
                     {"name":"A","translation":[0,1,0],"children":[2]},
                     {"name":"B","translation":[0.5,0,0],"rotation":[0,0,0.7071068,0.7071068]}],
            "skins":[{"joints":[1,2]}]}"#;
        let motion = gltf_skeleton(gltf, CharacterFormat::Gltf).unwrap();
        let s = motion.skeleton();
        let names: Vec<&str> = s.joints().iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["A", "B", ""]);
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-3);
        assert!(
            close(s.joints()[0].offset, [0.0, 200.0, 0.0]),
            "{:?}",
            s.joints()[0]
        );
        assert!(
            close(s.joints()[1].offset, [0.0, 0.0, -100.0]),
            "{:?}",
            s.joints()[1]
        );
        assert_eq!(s.joints()[0].channels.len(), 6);
        assert!(s.joints()[2].end_site);
    }

    #[test]
    fn gltf_without_a_skin_or_with_two_hierarchies_is_refused_saying_so() {
        let no_skin = br#"{"asset":{"version":"2.0"},"nodes":[{"name":"A"}]}"#;
        let e = Character::read(no_skin).unwrap_err();
        assert!(e.to_string().contains("no skin"), "{e}");
        let two = br#"{"asset":{"version":"2.0"},"nodes":[{"name":"A"},{"name":"B"}],"skins":[{"joints":[0,1]}]}"#;
        let e = Character::read(two).unwrap_err();
        assert!(e.to_string().contains("more than one hierarchy"), "{e}");
        let cycle = br#"{"asset":{"version":"2.0"},"nodes":[{"name":"A","children":[1]},{"name":"B","children":[0]}],"skins":[{"joints":[0,1]}]}"#;
        assert!(Character::read(cycle).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
            let _ = Character::read(&bytes);
            let mut glb = b"glTF".to_vec();
            glb.extend_from_slice(&bytes);
            let _ = Character::read(&glb);
            let mut json = b"{".to_vec();
            json.extend_from_slice(&bytes);
            let _ = Character::read(&json);
        }

        #[test]
        fn truncated_or_corrupted_rigs_are_errors_not_panics(
            cut in 0usize..100_000,
            flips in proptest::collection::vec((0usize..100_000, any::<u8>()), 0..8),
        ) {
            let glb = standard_glb();
            let at = cut % glb.len();
            prop_assert!(Character::read(&glb[..at]).is_err());
            let at = cut % RIG_BVH.len();
            let _ = Character::read(&RIG_BVH[..at]);
            let mut corrupt = glb.clone();
            for (i, b) in &flips {
                let n = corrupt.len();
                corrupt[i % n] = *b;
            }
            let _ = Character::read(&corrupt);
        }
    }
}
