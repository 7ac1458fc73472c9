//! Joint roles: which joints are the hips and, per side, the clavicle, shoulder, elbow, wrist and
//! fingertips. Found by name through a [`JointMap`]: built-in defaults cover the common
//! skeletons (Bandai Namco, CMU, Trinity/GENEA, BEAT, Mixamo), and a JSON override file names
//! joints explicitly for anything else.
//!
//! Default matching ignores case, a namespace prefix up to the last `:` (Mixamo's
//! `mixamorig:`), and the separators `_`, `-`, `.` and space, so `UpperArm_L`, `upperarm-l` and
//! `mixamorig:LeftArm` are all recognised. Fingertips are the end sites strictly below the wrist
//! joint (so a wrist that ends in its own end site has no fingertips). When no hips joint is
//! found the BVH root is used, as `docs/architecture.md` §1 specifies.

use super::Skeleton;
use super::units::{Unit, UpAxis};

/// The joints of one arm.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ArmRoles {
    /// The clavicle (shoulder girdle) joint, where the skeleton has one.
    pub clavicle: Option<usize>,
    /// The shoulder: the joint the upper arm rotates about (S in the swivel definition).
    pub shoulder: usize,
    /// The elbow (E).
    pub elbow: usize,
    /// The wrist (W).
    pub wrist: usize,
    /// End sites below the wrist (finger tips); empty without finger joints.
    pub fingertips: Vec<usize>,
}

impl ArmRoles {
    /// Each finger's joints from the wrist outwards (knuckle first, the joint before the tip
    /// last), one chain per fingertip in fingertip order; empty without finger joints.
    pub fn fingers(&self, skeleton: &Skeleton) -> Vec<Vec<usize>> {
        self.fingertips
            .iter()
            .map(|&tip| {
                let mut chain = Vec::new();
                let mut node = skeleton.joints()[tip].parent;
                while let Some(j) = node.filter(|&j| j != self.wrist) {
                    chain.push(j);
                    node = skeleton.joints()[j].parent;
                }
                chain.reverse();
                chain
            })
            .collect()
    }
}

/// The joints the expressive parameters and the synthesis need.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct JointRoles {
    /// The pelvis joint whose position defines the body frame.
    pub hips: usize,
    /// The left arm.
    pub left: ArmRoles,
    /// The right arm.
    pub right: ArmRoles,
}

/// Explicit joint names, each optional (unset roles use the defaults), plus the unit and up-axis
/// overrides. This is the JSON of a `--joint-map` file, e.g.
/// `{"hips": "pelvis", "left_wrist": "l_hand", "unit": "cm", "up": "z"}`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointMap {
    /// The hips joint.
    pub hips: Option<String>,
    /// Left clavicle.
    pub left_clavicle: Option<String>,
    /// Left shoulder (upper-arm joint).
    pub left_shoulder: Option<String>,
    /// Left elbow.
    pub left_elbow: Option<String>,
    /// Left wrist.
    pub left_wrist: Option<String>,
    /// Right clavicle.
    pub right_clavicle: Option<String>,
    /// Right shoulder (upper-arm joint).
    pub right_shoulder: Option<String>,
    /// Right elbow.
    pub right_elbow: Option<String>,
    /// Right wrist.
    pub right_wrist: Option<String>,
    /// The skeleton's length unit; detected from its height when unset.
    pub unit: Option<Unit>,
    /// The up axis; Y when unset.
    pub up: Option<UpAxis>,
}

/// Joint roles could not be resolved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoleError {
    /// The joint-map file is not valid JSON of the expected shape.
    #[error("joint map: expected JSON like {{\"left_wrist\": \"Hand_L\", …}}, found: {0}")]
    BadMap(String),
    /// A name given in the joint map is not in the skeleton.
    #[error("joint map names '{name}' as {role}, but the skeleton has no joint of that name")]
    MissingNamed {
        /// The role.
        role: &'static str,
        /// The name given.
        name: String,
    },
    /// No joint matched the default names for a role.
    #[error(
        "no joint for the {role}: expected one of {candidates}; name it in a joint map \
         (--joint-map FILE with {{\"{key}\": \"JointName\"}})"
    )]
    NotFound {
        /// The role.
        role: &'static str,
        /// The JSON key to set.
        key: &'static str,
        /// The default names tried.
        candidates: String,
    },
    /// The joints found do not form an arm chain.
    #[error("the {side} arm: expected shoulder above elbow above wrist, found {found}")]
    NotAChain {
        /// "left" or "right".
        side: &'static str,
        /// What the hierarchy says.
        found: String,
    },
}

const HIPS: &[&str] = &["hips", "hip", "pelvis", "bip01pelvis"];
const L_CLAVICLE: &[&str] = &[
    "shoulderl",
    "leftshoulder",
    "lcollar",
    "claviclel",
    "leftclavicle",
    "lclavicle",
];
const L_SHOULDER: &[&str] = &[
    "upperarml",
    "leftarm",
    "leftupperarm",
    "lshldr",
    "lupperarm",
    "lhumerus",
    "leftuparm",
];
const L_ELBOW: &[&str] = &[
    "lowerarml",
    "leftforearm",
    "leftlowerarm",
    "lforearm",
    "llowerarm",
    "lradius",
    "leftelbow",
];
const L_WRIST: &[&str] = &["handl", "lefthand", "lhand", "lwrist", "leftwrist"];
const R_CLAVICLE: &[&str] = &[
    "shoulderr",
    "rightshoulder",
    "rcollar",
    "clavicler",
    "rightclavicle",
    "rclavicle",
];
const R_SHOULDER: &[&str] = &[
    "upperarmr",
    "rightarm",
    "rightupperarm",
    "rshldr",
    "rupperarm",
    "rhumerus",
    "rightuparm",
];
const R_ELBOW: &[&str] = &[
    "lowerarmr",
    "rightforearm",
    "rightlowerarm",
    "rforearm",
    "rlowerarm",
    "rradius",
    "rightelbow",
];
const R_WRIST: &[&str] = &["handr", "righthand", "rhand", "rwrist", "rightwrist"];

/// The form default matching compares: no namespace, lower case, no separators.
fn normalise(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    base.chars()
        .filter(|c| !matches!(c, '_' | '-' | '.' | ' '))
        .flat_map(char::to_lowercase)
        .collect()
}

impl JointMap {
    /// Reads a joint map from JSON.
    ///
    /// # Errors
    /// [`RoleError::BadMap`] with serde's description (line and column) of what was wrong.
    pub fn from_json(text: &str) -> Result<Self, RoleError> {
        serde_json::from_str(text).map_err(|e| RoleError::BadMap(e.to_string()))
    }

    /// Finds every role in `skeleton`.
    ///
    /// # Errors
    /// [`RoleError`] naming the role that could not be found and how to name it.
    pub fn resolve(&self, skeleton: &Skeleton) -> Result<JointRoles, RoleError> {
        let hips = match self.find(skeleton, "hips", "hips", &self.hips, HIPS) {
            Ok(h) => h,
            Err(RoleError::NotFound { .. }) => 0,
            Err(e) => return Err(e),
        };
        let left = self.arm(
            skeleton,
            "left",
            [
                &self.left_clavicle,
                &self.left_shoulder,
                &self.left_elbow,
                &self.left_wrist,
            ],
            [L_CLAVICLE, L_SHOULDER, L_ELBOW, L_WRIST],
        )?;
        let right = self.arm(
            skeleton,
            "right",
            [
                &self.right_clavicle,
                &self.right_shoulder,
                &self.right_elbow,
                &self.right_wrist,
            ],
            [R_CLAVICLE, R_SHOULDER, R_ELBOW, R_WRIST],
        )?;
        Ok(JointRoles { hips, left, right })
    }

    fn arm(
        &self,
        skeleton: &Skeleton,
        side: &'static str,
        named: [&Option<String>; 4],
        defaults: [&[&str]; 4],
    ) -> Result<ArmRoles, RoleError> {
        let (roles, keys): ([&'static str; 4], [&'static str; 4]) = if side == "left" {
            (
                ["left clavicle", "left shoulder", "left elbow", "left wrist"],
                ["left_clavicle", "left_shoulder", "left_elbow", "left_wrist"],
            )
        } else {
            (
                [
                    "right clavicle",
                    "right shoulder",
                    "right elbow",
                    "right wrist",
                ],
                [
                    "right_clavicle",
                    "right_shoulder",
                    "right_elbow",
                    "right_wrist",
                ],
            )
        };
        let clavicle = match self.find(skeleton, roles[0], keys[0], named[0], defaults[0]) {
            Ok(c) => Some(c),
            Err(RoleError::NotFound { .. }) => None,
            Err(e) => return Err(e),
        };
        let shoulder = self.find(skeleton, roles[1], keys[1], named[1], defaults[1])?;
        let elbow = self.find(skeleton, roles[2], keys[2], named[2], defaults[2])?;
        let wrist = self.find(skeleton, roles[3], keys[3], named[3], defaults[3])?;
        if !skeleton.is_descendant(elbow, shoulder) || !skeleton.is_descendant(wrist, elbow) {
            let n = |i: usize| skeleton.joints()[i].name.clone();
            return Err(RoleError::NotAChain {
                side,
                found: format!(
                    "shoulder '{}', elbow '{}', wrist '{}' not nested in that order",
                    n(shoulder),
                    n(elbow),
                    n(wrist)
                ),
            });
        }
        let fingertips = (0..skeleton.len())
            .filter(|&i| {
                let j = &skeleton.joints()[i];
                j.end_site && j.parent != Some(wrist) && skeleton.is_descendant(i, wrist)
            })
            .collect();
        Ok(ArmRoles {
            clavicle,
            shoulder,
            elbow,
            wrist,
            fingertips,
        })
    }

    fn find(
        &self,
        skeleton: &Skeleton,
        role: &'static str,
        key: &'static str,
        named: &Option<String>,
        defaults: &[&str],
    ) -> Result<usize, RoleError> {
        if let Some(name) = named {
            return skeleton.find(name).ok_or_else(|| RoleError::MissingNamed {
                role,
                name: name.clone(),
            });
        }
        let normalised: Vec<String> = skeleton
            .joints()
            .iter()
            .map(|j| {
                if j.end_site {
                    String::new()
                } else {
                    normalise(&j.name)
                }
            })
            .collect();
        // Candidates in priority order, so a skeleton with both `LeftArm` and `LeftUpArm`
        // resolves the same way every time.
        for cand in defaults {
            if let Some(i) = normalised.iter().position(|n| n == cand) {
                return Ok(i);
            }
        }
        Err(RoleError::NotFound {
            role,
            key,
            candidates: defaults.join(", "),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Channel, Joint};

    fn skeleton(names: &[(&str, Option<usize>)]) -> Skeleton {
        Skeleton::new(
            names
                .iter()
                .map(|(n, p)| Joint {
                    name: n.to_string(),
                    parent: *p,
                    offset: [1.0, 0.0, 0.0],
                    channels: if n.is_empty() {
                        vec![]
                    } else {
                        vec![Channel::Zrotation]
                    },
                    end_site: n.is_empty(),
                })
                .collect(),
        )
        .unwrap()
    }

    fn mixamo() -> Skeleton {
        skeleton(&[
            ("mixamorig:Hips", None),
            ("mixamorig:LeftShoulder", Some(0)),
            ("mixamorig:LeftArm", Some(1)),
            ("mixamorig:LeftForeArm", Some(2)),
            ("mixamorig:LeftHand", Some(3)),
            ("mixamorig:LeftHandIndex1", Some(4)),
            ("", Some(5)),
            ("mixamorig:RightShoulder", Some(0)),
            ("mixamorig:RightArm", Some(7)),
            ("mixamorig:RightForeArm", Some(8)),
            ("mixamorig:RightHand", Some(9)),
            ("", Some(10)),
        ])
    }

    #[test]
    fn mixamo_names_resolve_with_the_namespace_stripped() {
        let r = JointMap::default().resolve(&mixamo()).unwrap();
        assert_eq!(r.hips, 0);
        assert_eq!(
            (r.left.clavicle, r.left.shoulder, r.left.elbow, r.left.wrist),
            (Some(1), 2, 3, 4)
        );
        assert_eq!(r.left.fingertips, vec![6]);
        // The right wrist ends in its own end site: no finger joints, no fingertips.
        assert!(r.right.fingertips.is_empty());
    }

    #[test]
    fn bandai_names_resolve() {
        let s = skeleton(&[
            ("joint_Root", None),
            ("Hips", Some(0)),
            ("Shoulder_L", Some(1)),
            ("UpperArm_L", Some(2)),
            ("LowerArm_L", Some(3)),
            ("Hand_L", Some(4)),
            ("Shoulder_R", Some(1)),
            ("UpperArm_R", Some(6)),
            ("LowerArm_R", Some(7)),
            ("Hand_R", Some(8)),
        ]);
        let r = JointMap::default().resolve(&s).unwrap();
        assert_eq!((r.hips, r.left.shoulder, r.right.wrist), (1, 3, 9));
        assert_eq!(r.right.clavicle, Some(6));
    }

    #[test]
    fn an_override_file_names_joints_and_a_wrong_name_is_reported() {
        let map = JointMap::from_json(r#"{"left_wrist": "mixamorig:LeftForeArm", "left_elbow": "mixamorig:LeftArm", "left_shoulder": "mixamorig:LeftShoulder"}"#).unwrap();
        let r = map.resolve(&mixamo()).unwrap();
        assert_eq!(r.left.wrist, 3);
        let bad = JointMap::from_json(r#"{"hips": "Pelvis"}"#).unwrap();
        let e = bad.resolve(&mixamo()).unwrap_err();
        assert!(e.to_string().contains("'Pelvis'"), "{e}");
    }

    #[test]
    fn unknown_keys_in_a_joint_map_are_refused() {
        let e = JointMap::from_json(r#"{"left_hand": "x"}"#).unwrap_err();
        assert!(e.to_string().contains("left_hand"), "{e}");
    }

    #[test]
    fn a_missing_arm_says_which_key_to_set() {
        let s = skeleton(&[("Hips", None), ("Spine", Some(0))]);
        let e = JointMap::default().resolve(&s).unwrap_err();
        assert!(e.to_string().contains("left_shoulder"), "{e}");
    }
}
