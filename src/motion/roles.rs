//! Joint roles: which joints are the hips and, per side, the clavicle, shoulder, elbow, wrist and
//! fingertips; for retargeting also the spine, neck, head and legs ([`HumanoidRoles`]). Found
//! from names *and* structure through a [`JointMap`]: built-in names cover the common skeletons
//! (Bandai Namco, CMU and its conversions, Trinity/GENEA, BEAT, Mixamo, Unity Humanoid,
//! Blender/Rigify), and a JSON override file names joints explicitly for anything else.
//!
//! Default matching ignores case, a namespace prefix up to the last `:` (Mixamo's
//! `mixamorig:`), Rigify's `DEF-`/`ORG-`/`MCH-` prefixes, and the separators `_`, `-`, `.` and
//! space, so `UpperArm_L`, `upperarm-l`, `DEF-upper_arm.L` and `mixamorig:LeftArm` are all
//! recognised.
//!
//! Names find the wrists; the structure decides the rest of each arm, because the same name
//! means different joints in different conventions (`LeftShoulder` is Mixamo's and Unity's
//! clavicle but the upper arm in CMU's `LeftCollar`/`LeftShoulder`/`LeftElbow` files). The arm
//! is the chain of joints from the chest (the nearest joint above both wrists) down to the
//! wrist, twist joints left out (`…Twist…`, `…Roll…`, or a parent's name plus digits, as
//! Rigify's `upper_arm.L.001`); its last three joints above the wrist are clavicle, shoulder and
//! elbow, or shoulder and elbow when only two remain. Joints named in a joint map win.
//! Fingertips are the end sites strictly below the wrist joint (so a wrist that ends in its own
//! end site has no fingertips). The hips are found by name, else as the nearest joint above the
//! chest where two other chains branch off (the legs), else the BVH root, as
//! `docs/architecture.md` §1 specifies.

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
         ({{\"{key}\": \"JointName\"}})"
    )]
    NotFound {
        /// The role.
        role: &'static str,
        /// The JSON key to set.
        key: &'static str,
        /// The default names tried.
        candidates: String,
    },
    /// The structure holds no joint for a role.
    #[error("no joint for the {role}: expected {expected}")]
    Missing {
        /// The role.
        role: &'static str,
        /// What the structure should have held.
        expected: String,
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
    "leftcollar",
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
    "lelbow",
];
const L_WRIST: &[&str] = &["handl", "lefthand", "lhand", "lwrist", "leftwrist"];
const R_CLAVICLE: &[&str] = &[
    "shoulderr",
    "rightshoulder",
    "rcollar",
    "clavicler",
    "rightclavicle",
    "rclavicle",
    "rightcollar",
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
    "relbow",
];
const R_WRIST: &[&str] = &["handr", "righthand", "rhand", "rwrist", "rightwrist"];

/// The form default matching compares: no namespace, no Rigify layer prefix, lower case, no
/// separators.
pub(crate) fn normalise(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    let base = ["DEF-", "ORG-", "MCH-", "DEF_", "ORG_", "MCH_"]
        .iter()
        .find_map(|p| {
            base.get(..p.len())
                .filter(|head| head.eq_ignore_ascii_case(p))
                .map(|_| &base[p.len()..])
        })
        .unwrap_or(base);
    base.chars()
        .filter(|c| !matches!(c, '_' | '-' | '.' | ' '))
        .flat_map(char::to_lowercase)
        .collect()
}

impl JointMap {
    /// The keys that name joints, in the order of the struct (the JSON keys, and the query
    /// parameters of `POST /v1/rigs`).
    pub const NAME_KEYS: [&'static str; 9] = [
        "hips",
        "left_clavicle",
        "left_shoulder",
        "left_elbow",
        "left_wrist",
        "right_clavicle",
        "right_shoulder",
        "right_elbow",
        "right_wrist",
    ];

    /// The joint name under `key` (one of [`JointMap::NAME_KEYS`]), to set or read.
    pub fn name_mut(&mut self, key: &str) -> Option<&mut Option<String>> {
        Some(match key {
            "hips" => &mut self.hips,
            "left_clavicle" => &mut self.left_clavicle,
            "left_shoulder" => &mut self.left_shoulder,
            "left_elbow" => &mut self.left_elbow,
            "left_wrist" => &mut self.left_wrist,
            "right_clavicle" => &mut self.right_clavicle,
            "right_shoulder" => &mut self.right_shoulder,
            "right_elbow" => &mut self.right_elbow,
            "right_wrist" => &mut self.right_wrist,
            _ => return None,
        })
    }

    /// Reads a joint map from JSON.
    ///
    /// # Errors
    /// [`RoleError::BadMap`] with serde's description (line and column) of what was wrong.
    pub fn from_json(text: &str) -> Result<Self, RoleError> {
        serde_json::from_str(text).map_err(|e| RoleError::BadMap(e.to_string()))
    }

    /// A map naming every joint of already resolved `roles` (as a database stores them), so
    /// that resolving again finds the same joints.
    pub fn naming(roles: &JointRoles, skeleton: &Skeleton) -> Self {
        let name = |i: usize| Some(skeleton.joints()[i].name.clone());
        Self {
            hips: name(roles.hips),
            left_clavicle: roles.left.clavicle.and_then(name),
            left_shoulder: name(roles.left.shoulder),
            left_elbow: name(roles.left.elbow),
            left_wrist: name(roles.left.wrist),
            right_clavicle: roles.right.clavicle.and_then(name),
            right_shoulder: name(roles.right.shoulder),
            right_elbow: name(roles.right.elbow),
            right_wrist: name(roles.right.wrist),
            unit: None,
            up: None,
        }
    }

    /// Finds every role in `skeleton`.
    ///
    /// # Errors
    /// [`RoleError`] naming the role that could not be found and how to name it.
    pub fn resolve(&self, skeleton: &Skeleton) -> Result<JointRoles, RoleError> {
        let left_wrist = self.find(
            skeleton,
            "left wrist",
            "left_wrist",
            &self.left_wrist,
            L_WRIST,
        )?;
        let right_wrist = self.find(
            skeleton,
            "right wrist",
            "right_wrist",
            &self.right_wrist,
            R_WRIST,
        )?;
        let chest = common_ancestor(skeleton, left_wrist, right_wrist);
        let hips = match self.find(skeleton, "hips", "hips", &self.hips, HIPS) {
            Ok(h) => h,
            Err(RoleError::NotFound { .. }) => branching_ancestor(skeleton, chest).unwrap_or(0),
            Err(e) => return Err(e),
        };
        let left = self.arm(
            skeleton,
            Side::Left,
            chest,
            left_wrist,
            [&self.left_clavicle, &self.left_shoulder, &self.left_elbow],
            [L_CLAVICLE, L_SHOULDER, L_ELBOW],
        )?;
        let right = self.arm(
            skeleton,
            Side::Right,
            chest,
            right_wrist,
            [
                &self.right_clavicle,
                &self.right_shoulder,
                &self.right_elbow,
            ],
            [R_CLAVICLE, R_SHOULDER, R_ELBOW],
        )?;
        Ok(JointRoles { hips, left, right })
    }

    /// The roles plus the trunk, head and legs, for retargeting.
    ///
    /// # Errors
    /// [`RoleError`] naming the role that could not be found.
    pub fn resolve_humanoid(&self, skeleton: &Skeleton) -> Result<HumanoidRoles, RoleError> {
        let joints = self.resolve(skeleton)?;
        let chest = common_ancestor(skeleton, joints.left.wrist, joints.right.wrist);
        let arm_tops = [
            joints.left.clavicle.unwrap_or(joints.left.shoulder),
            joints.right.clavicle.unwrap_or(joints.right.shoulder),
        ];
        // Spine: the joints from just above the hips up to the chest.
        let mut spine = Vec::new();
        if chest != joints.hips && skeleton.is_descendant(chest, joints.hips) {
            let mut j = chest;
            while j != joints.hips {
                spine.push(j);
                j = skeleton.joints()[j].parent.unwrap_or(joints.hips);
            }
            spine.reverse();
        }
        // Neck and head: the chain leaving the chest that is neither arm; the head is the joint
        // named so, else the last joint of that chain.
        let names = normalised_names(skeleton);
        let neck_root = skeleton
            .children(chest)
            .filter(|&c| !skeleton.joints()[c].end_site)
            .find(|&c| {
                arm_tops
                    .iter()
                    .all(|&t| t != c && !skeleton.is_descendant(t, c))
            })
            .ok_or_else(|| RoleError::Missing {
                role: "head",
                expected: format!(
                    "a neck or head joint below the chest '{}' (the joint both arms hang from)",
                    skeleton.joints()[chest].name
                ),
            })?;
        let sizes = subtree_sizes(skeleton);
        let mut chain = vec![neck_root];
        let mut j = neck_root;
        while let Some(next) = skeleton
            .children(j)
            .filter(|&c| !skeleton.joints()[c].end_site)
            .max_by_key(|&c| (sizes[c], std::cmp::Reverse(c)))
        {
            chain.push(next);
            j = next;
        }
        let head_at = chain
            .iter()
            .position(|&c| names[c] == "head")
            .unwrap_or(chain.len() - 1);
        let head = chain[head_at];
        let neck = chain[..head_at].to_vec();
        let legs = [Side::Left, Side::Right].map(|side| leg(skeleton, &names, joints.hips, side));
        Ok(HumanoidRoles {
            joints,
            spine,
            neck,
            head,
            legs,
        })
    }

    fn arm(
        &self,
        skeleton: &Skeleton,
        side: Side,
        chest: usize,
        wrist: usize,
        named: [&Option<String>; 3],
        defaults: [&[&str]; 3],
    ) -> Result<ArmRoles, RoleError> {
        let (roles, keys) = side.arm_roles();
        let (mut clavicle, shoulder, elbow) = if named[1].is_some() && named[2].is_some() {
            let shoulder = self.find(skeleton, roles[1], keys[1], named[1], defaults[1])?;
            let elbow = self.find(skeleton, roles[2], keys[2], named[2], defaults[2])?;
            let clavicle = match self.find(skeleton, roles[0], keys[0], named[0], defaults[0]) {
                Ok(c) => Some(c),
                Err(RoleError::NotFound { .. }) => None,
                Err(e) => return Err(e),
            };
            (clavicle, shoulder, elbow)
        } else {
            // The structure decides: the chain below the chest, twist joints left out.
            let names = normalised_names(skeleton);
            let mut chain = Vec::new();
            let mut j = skeleton.joints()[wrist].parent;
            while let Some(k) = j.filter(|&k| k != chest) {
                if !is_twist(skeleton, &names, k) {
                    chain.push(k);
                }
                j = skeleton.joints()[k].parent;
            }
            chain.reverse();
            match chain.len() {
                0 | 1 => {
                    return Err(RoleError::NotFound {
                        role: roles[2],
                        key: keys[2],
                        candidates: format!(
                            "a shoulder and an elbow joint between the chest '{}' and the wrist                              '{}' (found {})",
                            skeleton.joints()[chest].name,
                            skeleton.joints()[wrist].name,
                            chain.len()
                        ),
                    });
                }
                2 => (None, chain[0], chain[1]),
                n => (Some(chain[n - 3]), chain[n - 2], chain[n - 1]),
            }
        };
        if let Some(name) = named[0] {
            clavicle = Some(skeleton.find(name).ok_or_else(|| RoleError::MissingNamed {
                role: roles[0],
                name: name.clone(),
            })?);
        }
        if !skeleton.is_descendant(elbow, shoulder) || !skeleton.is_descendant(wrist, elbow) {
            let n = |i: usize| skeleton.joints()[i].name.clone();
            return Err(RoleError::NotAChain {
                side: side.name(),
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
        let normalised = normalised_names(skeleton);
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

/// One side of the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

impl Side {
    fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The role names and joint-map keys of clavicle, shoulder and elbow.
    fn arm_roles(self) -> ([&'static str; 3], [&'static str; 3]) {
        match self {
            Side::Left => (
                ["left clavicle", "left shoulder", "left elbow"],
                ["left_clavicle", "left_shoulder", "left_elbow"],
            ),
            Side::Right => (
                ["right clavicle", "right shoulder", "right elbow"],
                ["right_clavicle", "right_shoulder", "right_elbow"],
            ),
        }
    }
}

/// The joints of one leg.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LegRoles {
    /// The hip joint the thigh rotates about.
    pub hip: usize,
    /// The knee.
    pub knee: usize,
    /// The ankle.
    pub ankle: usize,
    /// The ball of the foot, where the skeleton has one.
    pub toe: Option<usize>,
}

/// Every joint a retargeter maps: [`JointRoles`] plus trunk, head and legs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HumanoidRoles {
    /// Hips and arms.
    pub joints: JointRoles,
    /// From just above the hips up to the chest (the joint both arms hang from), bottom first;
    /// empty when the arms hang from the hips joint itself.
    pub spine: Vec<usize>,
    /// Between the chest and the head, bottom first (may be empty).
    pub neck: Vec<usize>,
    /// The head.
    pub head: usize,
    /// Left and right leg, where found by name.
    pub legs: [Option<LegRoles>; 2],
}

const LEG_NAMES: [[&[&str]; 4]; 2] = [
    [
        &[
            "leftupleg",
            "leftupperleg",
            "upperlegl",
            "thighl",
            "lthigh",
            "lfemur",
            "lupleg",
            "lefthip",
            "lhip",
            "leftthigh",
        ],
        &[
            "leftleg",
            "leftlowerleg",
            "lowerlegl",
            "shinl",
            "lshin",
            "ltibia",
            "leftknee",
            "lknee",
            "calfl",
            "leftshin",
        ],
        &["leftfoot", "footl", "lfoot", "leftankle", "lankle"],
        &[
            "lefttoebase",
            "lefttoes",
            "lefttoe",
            "toesl",
            "toel",
            "ltoes",
            "ltoe",
            "balll",
        ],
    ],
    [
        &[
            "rightupleg",
            "rightupperleg",
            "upperlegr",
            "thighr",
            "rthigh",
            "rfemur",
            "rupleg",
            "righthip",
            "rhip",
            "rightthigh",
        ],
        &[
            "rightleg",
            "rightlowerleg",
            "lowerlegr",
            "shinr",
            "rshin",
            "rtibia",
            "rightknee",
            "rknee",
            "calfr",
            "rightshin",
        ],
        &["rightfoot", "footr", "rfoot", "rightankle", "rankle"],
        &[
            "righttoebase",
            "righttoes",
            "righttoe",
            "toesr",
            "toer",
            "rtoes",
            "rtoe",
            "ballr",
        ],
    ],
];

/// A leg found by name below the hips, hip above knee above ankle (above toe).
fn leg(skeleton: &Skeleton, names: &[String], hips: usize, side: Side) -> Option<LegRoles> {
    let lists = &LEG_NAMES[side as usize];
    let find = |list: &[&str], above: usize| {
        list.iter().find_map(|cand| {
            (0..names.len()).find(|&i| names[i] == *cand && skeleton.is_descendant(i, above))
        })
    };
    let hip = find(lists[0], hips)?;
    let knee = find(lists[1], hip)?;
    let ankle = find(lists[2], knee)?;
    let toe = find(lists[3], ankle);
    Some(LegRoles {
        hip,
        knee,
        ankle,
        toe,
    })
}

/// Every node's name as default matching compares it (empty for end sites).
fn normalised_names(skeleton: &Skeleton) -> Vec<String> {
    skeleton
        .joints()
        .iter()
        .map(|j| {
            if j.end_site {
                String::new()
            } else {
                normalise(&j.name)
            }
        })
        .collect()
}

/// A twist (roll) joint that splits a limb segment: named so, or its parent's name plus digits.
fn is_twist(skeleton: &Skeleton, names: &[String], j: usize) -> bool {
    let n = &names[j];
    if n.contains("twist") || n.contains("roll") {
        return true;
    }
    skeleton.joints()[j].parent.is_some_and(|p| {
        let base = names[p].trim_end_matches(|c: char| c.is_ascii_digit());
        n.len() > base.len()
            && n.starts_with(base)
            && n[base.len()..].chars().all(|c| c.is_ascii_digit())
    })
}

/// The nearest joint above (or at) both `a` and `b`.
fn common_ancestor(skeleton: &Skeleton, a: usize, b: usize) -> usize {
    let mut j = a;
    loop {
        if j == b || skeleton.is_descendant(b, j) {
            return j;
        }
        match skeleton.joints()[j].parent {
            Some(p) => j = p,
            None => return j,
        }
    }
}

/// The nearest joint strictly above `chest` with at least two other joint children (the legs).
fn branching_ancestor(skeleton: &Skeleton, chest: usize) -> Option<usize> {
    let mut below = chest;
    let mut j = skeleton.joints()[chest].parent;
    while let Some(k) = j {
        let others = skeleton
            .children(k)
            .filter(|&c| c != below && !skeleton.joints()[c].end_site)
            .count();
        if others >= 2 {
            return Some(k);
        }
        below = k;
        j = skeleton.joints()[k].parent;
    }
    None
}

/// Number of nodes in every node's subtree (itself included), in one pass from the leaves up
/// (parents precede children).
fn subtree_sizes(skeleton: &Skeleton) -> Vec<usize> {
    let mut sizes = vec![1usize; skeleton.len()];
    for i in (1..skeleton.len()).rev() {
        if let Some(p) = skeleton.joints()[i].parent {
            sizes[p] += sizes[i];
        }
    }
    sizes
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
    fn every_name_key_is_a_json_key_of_the_map() {
        for key in JointMap::NAME_KEYS {
            let mut map = JointMap::default();
            *map.name_mut(key).expect("a name key") = Some("J".into());
            let json = serde_json::to_value(&map).unwrap();
            assert_eq!(json[key], "J", "{key}");
            assert_eq!(JointMap::from_json(&json.to_string()).unwrap(), map);
        }
        assert!(JointMap::default().name_mut("unit").is_none());
        // And every JSON key but the unit and up axis is a name key.
        let json = serde_json::to_value(JointMap::default()).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        keys.retain(|k| *k != "unit" && *k != "up");
        keys.sort_unstable();
        let mut names = JointMap::NAME_KEYS.to_vec();
        names.sort_unstable();
        assert_eq!(keys, names);
    }

    #[test]
    fn a_missing_arm_says_which_key_to_set() {
        let s = skeleton(&[("Hips", None), ("Spine", Some(0))]);
        let e = JointMap::default().resolve(&s).unwrap_err();
        assert!(e.to_string().contains("left_wrist"), "{e}");
    }
}
