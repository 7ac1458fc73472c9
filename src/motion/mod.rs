//! Motion capture in memory: a [`Skeleton`] (joints, parents, offsets, channels) and a
//! [`Motion`] (one row of channel values per frame), as BVH describes them.
//!
//! Submodules: [`bvh`] reads and writes BVH text, [`layout`] converts any source layout into the
//! common output layout of `docs/architecture.md` §1, [`fk`] runs forward kinematics,
//! [`rig`] builds the standard rig (Mixamo names, T-pose, fingers),
//! [`euler`] converts rotation channels and Euler angles to and from glam rotations,
//! [`units`] names length units and up axes, [`roles`] finds the joints the expressive
//! parameters need (hips, arms, fingertips) from names and structure, [`retarget`] carries a
//! motion from one humanoid skeleton onto another, and [`body`] turns a motion into pelvis-relative positions in metres, Y up
//! (the body frame of §1), including the [`WristTrack`] the stroke segmenter reads; [`glb`]
//! writes a motion as glTF 2.0 binary for game engines and viewers.
//!
//! Semantics follow the BVH convention the sources use: rotation channels compose in the order
//! they are listed (intrinsic, degrees), and a position channel *replaces* the matching component
//! of the joint's offset (the Bandai files carry bone offsets in their position channels).

pub mod body;
pub mod bvh;
pub mod character;
pub mod euler;
pub mod fk;
pub mod glb;
pub mod layout;
pub mod retarget;
pub mod rig;
pub mod roles;
pub mod units;

pub use body::{BodySpace, BodyTrack, WristTrack, wrist_track};
pub use retarget::{Retarget, RetargetError};
pub use roles::{ArmRoles, HumanoidRoles, JointMap, JointRoles, LegRoles, RoleError};
pub use units::{Unit, UnitError, UpAxis};

/// Which hand performs a stroke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
    /// Both hands together.
    Both,
}

impl Hand {
    /// The lowercase name used in CSV and JSON: `left`, `right` or `both`.
    pub fn as_str(self) -> &'static str {
        match self {
            Hand::Left => "left",
            Hand::Right => "right",
            Hand::Both => "both",
        }
    }
}

/// One animation channel of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Channel {
    /// Translation along X.
    Xposition,
    /// Translation along Y.
    Yposition,
    /// Translation along Z.
    Zposition,
    /// Rotation about X, degrees.
    Xrotation,
    /// Rotation about Y, degrees.
    Yrotation,
    /// Rotation about Z, degrees.
    Zrotation,
}

impl Channel {
    /// The channel's BVH keyword.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parses a BVH channel keyword (case-insensitive, as some exporters write `XPOSITION`).
    pub fn parse(s: &str) -> Option<Channel> {
        const ALL: [Channel; 6] = [
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Xrotation,
            Channel::Yrotation,
            Channel::Zrotation,
        ];
        ALL.into_iter().find(|c| c.name().eq_ignore_ascii_case(s))
    }

    /// The axis, 0 = X, 1 = Y, 2 = Z.
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// True for the rotation channels.
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The rotation channel about `axis` (0..3).
    pub(crate) fn rotation(axis: usize) -> Channel {
        [Channel::Xrotation, Channel::Yrotation, Channel::Zrotation][axis]
    }
}

/// One node of the hierarchy: a joint (`ROOT`/`JOINT`) or an `End Site`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Joint {
    /// The joint's name; empty for an end site.
    pub name: String,
    /// Index of the parent node; `None` for the root.
    pub parent: Option<usize>,
    /// Offset from the parent, in the file's unit.
    pub offset: [f64; 3],
    /// The joint's channels in file order; empty for an end site.
    pub channels: Vec<Channel>,
    /// True for an `End Site`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub end_site: bool,
}

/// Most joints and end sites in a skeleton (full-body rigs with fingers and a face have a few
/// hundred); output size and every per-frame pass grow with it.
pub const MAX_NODES: usize = 1000;
/// Deepest nesting, root = 1 (a spine, arm and finger chain is about 15 levels); the BVH writers
/// indent by depth, so their output grows with nodes × depth.
pub const MAX_DEPTH: usize = 64;

/// Why a list of joints is not a valid skeleton.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkeletonError {
    /// The list is empty.
    #[error("a skeleton needs at least one joint, found none")]
    Empty,
    /// More nodes than [`MAX_NODES`], or nesting deeper than [`MAX_DEPTH`].
    #[error("expected at most {limit} {what}, found more")]
    TooLarge {
        /// What is counted.
        what: &'static str,
        /// The limit.
        limit: usize,
    },
    /// Node 0 must be the root and the only node without a parent.
    #[error("node {index} ('{name}'): expected {expected}, found {found}")]
    BadParent {
        /// The offending node.
        index: usize,
        /// Its name.
        name: String,
        /// What the parent should be.
        expected: &'static str,
        /// What it is.
        found: String,
    },
    /// An end site with channels or children.
    #[error("end site {index}: expected no channels and no children, found {found}")]
    BadEndSite {
        /// The offending node.
        index: usize,
        /// What it has.
        found: String,
    },
    /// A channel listed twice on one joint.
    #[error("joint '{name}': channel {channel} is listed twice")]
    DuplicateChannel {
        /// The joint.
        name: String,
        /// The repeated channel.
        channel: &'static str,
    },
    /// An offset that is not a finite number.
    #[error("joint '{name}': expected a finite offset, found {offset:?}")]
    NonFiniteOffset {
        /// The joint.
        name: String,
        /// Its offset.
        offset: [f64; 3],
    },
}

/// A validated joint hierarchy: nodes in depth-first file order, every parent before its children.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "Vec<Joint>", into = "Vec<Joint>")]
pub struct Skeleton {
    joints: Vec<Joint>,
    first_channel: Vec<usize>,
    channel_count: usize,
}

impl TryFrom<Vec<Joint>> for Skeleton {
    type Error = SkeletonError;
    fn try_from(joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        Skeleton::new(joints)
    }
}

impl From<Skeleton> for Vec<Joint> {
    fn from(s: Skeleton) -> Vec<Joint> {
        s.joints
    }
}

impl Skeleton {
    /// Validates a node list: node 0 is the only root, parents precede children, end sites are
    /// leaves without channels, no channel repeats on a joint.
    ///
    /// # Errors
    /// A [`SkeletonError`] naming the first offending node.
    pub fn new(joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        if joints.is_empty() {
            return Err(SkeletonError::Empty);
        }
        if joints.len() > MAX_NODES {
            return Err(SkeletonError::TooLarge {
                what: "joints and end sites",
                limit: MAX_NODES,
            });
        }
        // Levels from the root (1); parents come first, as checked below.
        let mut depth = vec![1usize; joints.len()];
        let mut first_channel = Vec::with_capacity(joints.len());
        let mut channel_count = 0;
        for (i, j) in joints.iter().enumerate() {
            match (i, j.parent) {
                (0, None) => {}
                (0, Some(p)) => {
                    return Err(SkeletonError::BadParent {
                        index: 0,
                        name: j.name.clone(),
                        expected: "no parent (the root)",
                        found: format!("parent {p}"),
                    });
                }
                (_, None) => {
                    return Err(SkeletonError::BadParent {
                        index: i,
                        name: j.name.clone(),
                        expected: "a parent (only node 0 is a root)",
                        found: "none".into(),
                    });
                }
                (_, Some(p)) if p >= i || joints[p].end_site => {
                    return Err(SkeletonError::BadParent {
                        index: i,
                        name: j.name.clone(),
                        expected: "an earlier joint that is not an end site",
                        found: format!("parent {p}"),
                    });
                }
                (_, Some(p)) => {
                    depth[i] = depth[p] + 1;
                    if depth[i] > MAX_DEPTH {
                        return Err(SkeletonError::TooLarge {
                            what: "levels of joint nesting",
                            limit: MAX_DEPTH,
                        });
                    }
                }
            }
            if j.end_site && !j.channels.is_empty() {
                return Err(SkeletonError::BadEndSite {
                    index: i,
                    found: format!("{} channels", j.channels.len()),
                });
            }
            for (k, c) in j.channels.iter().enumerate() {
                if j.channels[..k].contains(c) {
                    return Err(SkeletonError::DuplicateChannel {
                        name: j.name.clone(),
                        channel: c.name(),
                    });
                }
            }
            if j.offset.iter().any(|v| !v.is_finite()) {
                return Err(SkeletonError::NonFiniteOffset {
                    name: j.name.clone(),
                    offset: j.offset,
                });
            }
            first_channel.push(channel_count);
            channel_count += j.channels.len();
        }
        Ok(Self {
            joints,
            first_channel,
            channel_count,
        })
    }

    /// All nodes (joints and end sites) in file order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of nodes, end sites included.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Always false: a skeleton has a root.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of joints (`ROOT` and `JOINT`), end sites not counted.
    pub fn joint_count(&self) -> usize {
        self.joints.iter().filter(|j| !j.end_site).count()
    }

    /// Number of end sites.
    pub fn end_site_count(&self) -> usize {
        self.joints.iter().filter(|j| j.end_site).count()
    }

    /// Total channels per frame.
    pub fn channel_count(&self) -> usize {
        self.channel_count
    }

    /// Index of node `i`'s first value in a frame row.
    pub fn first_channel(&self, i: usize) -> usize {
        self.first_channel[i]
    }

    /// Node `i`'s values in a frame row, one per channel.
    ///
    /// # Panics
    /// If `frame` is shorter than the skeleton's channel count.
    pub fn frame_values<'a, T>(&self, i: usize, frame: &'a [T]) -> &'a [T] {
        let first = self.first_channel[i];
        &frame[first..first + self.joints[i].channels.len()]
    }

    /// The joint named `name` (exact match), if any.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints
            .iter()
            .position(|j| !j.end_site && j.name == name)
    }

    /// Indices of the direct children of node `i`, in file order.
    pub fn children(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(move |(_, j)| j.parent == Some(i))
            .map(|(k, _)| k)
    }

    /// True if `node` lies strictly below `ancestor`.
    pub fn is_descendant(&self, node: usize, ancestor: usize) -> bool {
        let mut p = self.joints[node].parent;
        while let Some(q) = p {
            if q == ancestor {
                return true;
            }
            p = self.joints[q].parent;
        }
        false
    }

    /// Same joints, parents, channels and names (offsets may differ): what "one skeleton per
    /// table" means.
    pub fn same_topology(&self, other: &Skeleton) -> bool {
        self.joints.len() == other.joints.len()
            && self.joints.iter().zip(&other.joints).all(|(a, b)| {
                a.name == b.name
                    && a.parent == b.parent
                    && a.channels == b.channels
                    && a.end_site == b.end_site
            })
    }
}

/// Why a motion's frame data does not fit its skeleton.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// The value count is not frames × channels.
    #[error("expected {expected} channel values ({frames} frames × {channels}), found {found}")]
    ValueCount {
        /// Values needed.
        expected: usize,
        /// Frames.
        frames: usize,
        /// Channels per frame.
        channels: usize,
        /// Values given.
        found: usize,
    },
    /// The frame time is not a positive finite number.
    #[error("expected a positive frame time in seconds, found {0}")]
    FrameTime(f64),
    /// A channel value that is NaN or infinite.
    #[error("frame {frame}, channel {channel}: expected a finite value, found {value}")]
    NonFiniteValue {
        /// 0-based frame.
        frame: usize,
        /// 0-based channel.
        channel: usize,
        /// The value.
        value: f64,
    },
}

/// A skeleton and its animation: `frames` rows of `channel_count` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    skeleton: Skeleton,
    frame_time_s: f64,
    frames: usize,
    values: Vec<f64>,
}

impl Motion {
    /// Builds a motion from row-major channel values.
    ///
    /// # Errors
    /// [`MotionError`] if the value count or the frame time is wrong.
    pub fn new(
        skeleton: Skeleton,
        frame_time_s: f64,
        values: Vec<f64>,
    ) -> Result<Self, MotionError> {
        if !(frame_time_s.is_finite() && frame_time_s > 0.0) {
            return Err(MotionError::FrameTime(frame_time_s));
        }
        let channels = skeleton.channel_count();
        let frames = values.len().checked_div(channels).unwrap_or(0);
        if frames * channels != values.len() {
            return Err(MotionError::ValueCount {
                expected: frames * channels,
                frames,
                channels,
                found: values.len(),
            });
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(MotionError::NonFiniteValue {
                frame: i / channels,
                channel: i % channels,
                value: values[i],
            });
        }
        Ok(Self {
            skeleton,
            frame_time_s,
            frames,
            values,
        })
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// Seconds per frame.
    pub fn frame_time_s(&self) -> f64 {
        self.frame_time_s
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Channel values of frame `i`.
    ///
    /// # Panics
    /// If `i >= self.frames()`.
    pub fn frame(&self, i: usize) -> &[f64] {
        let c = self.skeleton.channel_count();
        &self.values[i * c..(i + 1) * c]
    }

    /// All channel values, row-major.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Frames `first..=last` as a new motion with the same skeleton.
    ///
    /// # Panics
    /// If the range is empty or runs past the last frame.
    pub fn slice(&self, first: usize, last: usize) -> Motion {
        assert!(
            first <= last && last < self.frames,
            "frame range out of bounds"
        );
        let c = self.skeleton.channel_count();
        Motion {
            skeleton: self.skeleton.clone(),
            frame_time_s: self.frame_time_s,
            frames: last - first + 1,
            values: self.values[first * c..(last + 1) * c].to_vec(),
        }
    }
}
