//! The body frame of `docs/architecture.md` §1: joint positions from forward kinematics, minus
//! the hips position at every frame, in metres, rotated so the up axis is +Y. No rotation of the
//! body is removed (bone axes differ between skeletons, so a yaw read from them is not robust).
//!
//! The unit is detected from the skeleton's height in its first frame (the extent of all nodes
//! along the up axis), unless the joint map sets it; the up axis is Y unless set.

use glam::DVec3;

use super::fk::ForwardKinematics;
use super::roles::{ArmRoles, JointRoles};
use super::units::{Unit, UnitError, UpAxis};
use super::{Hand, Motion, Skeleton};

/// How file coordinates become body-frame coordinates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodySpace {
    /// The file's unit.
    pub unit: Unit,
    /// True when the unit was detected rather than given.
    pub unit_detected: bool,
    /// The file's up axis.
    pub up: UpAxis,
}

impl BodySpace {
    /// Resolves the unit (given, or detected from the height in the first frame) and up axis.
    ///
    /// # Errors
    /// [`UnitError`] when the unit is not given and cannot be detected.
    pub fn resolve(m: &Motion, unit: Option<Unit>, up: Option<UpAxis>) -> Result<Self, UnitError> {
        let up = up.unwrap_or(UpAxis::Y);
        let (unit, unit_detected) = match unit {
            Some(u) => (u, false),
            None => (Unit::detect(skeleton_height(m, up))?, true),
        };
        Ok(Self {
            unit,
            unit_detected,
            up,
        })
    }

    /// `p − hips` in metres, Y up.
    pub fn to_body(&self, p: DVec3, hips: DVec3) -> DVec3 {
        self.up.to_y_up((p - hips) * self.unit.metres())
    }
}

/// Extent of all nodes along `up` in the first frame (the rest pose when there are no frames),
/// in file units.
pub fn skeleton_height(m: &Motion, up: UpAxis) -> f64 {
    let s = m.skeleton();
    let mut fk = ForwardKinematics::new(s);
    let pos = if m.frames() > 0 {
        fk.pose(s, m.frame(0))
    } else {
        fk.rest(s)
    };
    let k = up.index();
    let (lo, hi) = pos
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[k]), hi.max(p[k]))
        });
    hi - lo
}

/// One arm's positions over a motion, body frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmTrack {
    /// Shoulder (S) per frame.
    pub shoulder: Vec<DVec3>,
    /// Elbow (E) per frame.
    pub elbow: Vec<DVec3>,
    /// Wrist (W) per frame.
    pub wrist: Vec<DVec3>,
    /// Fingertips, `tip_count` per frame, row-major.
    pub tips: Vec<DVec3>,
    /// Fingertips per frame (0 without finger joints).
    pub tip_count: usize,
    /// Mean fingertip distance from the wrist in the rest pose (offsets only), metres; NaN
    /// without fingertips.
    pub rest_tip_distance_m: f64,
}

/// Both arms' positions over a motion, body frame, metres, Y up.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyTrack {
    /// Frames per second.
    pub fps: f64,
    /// Number of frames.
    pub frames: usize,
    /// The left arm.
    pub left: ArmTrack,
    /// The right arm.
    pub right: ArmTrack,
}

impl BodyTrack {
    /// Runs forward kinematics over every frame of `m` (one allocation per output column, none
    /// per frame).
    pub fn new(m: &Motion, roles: &JointRoles, space: &BodySpace) -> Self {
        let s = m.skeleton();
        let n = m.frames();
        let mut fk = ForwardKinematics::new(s);
        let mut left = ArmTrack::with_capacity(s, &roles.left, n, space, &mut fk);
        let mut right = ArmTrack::with_capacity(s, &roles.right, n, space, &mut fk);
        for f in 0..n {
            let pos = fk.pose(s, m.frame(f));
            let hips = pos[roles.hips];
            left.push(pos, hips, &roles.left, space);
            right.push(pos, hips, &roles.right, space);
        }
        Self {
            fps: m.fps(),
            frames: n,
            left,
            right,
        }
    }

    /// The arm on `hand`'s side (`Both` is not an arm and gives the right one).
    pub fn arm(&self, hand: Hand) -> &ArmTrack {
        match hand {
            Hand::Left => &self.left,
            Hand::Right | Hand::Both => &self.right,
        }
    }

    /// The wrists only, as the stroke segmenter reads them.
    pub fn wrist_track(&self) -> WristTrack {
        let positions = |w: &[DVec3]| w.iter().map(|p| p.to_array()).collect();
        WristTrack {
            fps: self.fps,
            left: positions(&self.left.wrist),
            right: positions(&self.right.wrist),
        }
    }
}

impl ArmTrack {
    fn with_capacity(
        s: &Skeleton,
        arm: &ArmRoles,
        n: usize,
        space: &BodySpace,
        fk: &mut ForwardKinematics,
    ) -> Self {
        let rest = fk.rest(s);
        let rest_tip_distance_m = if arm.fingertips.is_empty() {
            f64::NAN
        } else {
            let w = rest[arm.wrist];
            arm.fingertips
                .iter()
                .map(|&t| rest[t].distance(w) * space.unit.metres())
                .sum::<f64>()
                / arm.fingertips.len() as f64
        };
        Self {
            shoulder: Vec::with_capacity(n),
            elbow: Vec::with_capacity(n),
            wrist: Vec::with_capacity(n),
            tips: Vec::with_capacity(n * arm.fingertips.len()),
            tip_count: arm.fingertips.len(),
            rest_tip_distance_m,
        }
    }

    fn push(&mut self, pos: &[DVec3], hips: DVec3, arm: &ArmRoles, space: &BodySpace) {
        self.shoulder.push(space.to_body(pos[arm.shoulder], hips));
        self.elbow.push(space.to_body(pos[arm.elbow], hips));
        self.wrist.push(space.to_body(pos[arm.wrist], hips));
        for &t in &arm.fingertips {
            self.tips.push(space.to_body(pos[t], hips));
        }
    }
}

/// Wrist positions of both hands, one sample per motion frame: metres, body frame (relative to
/// the pelvis), Y up — what the stroke segmenter reads.
#[derive(Debug, Clone, PartialEq)]
pub struct WristTrack {
    /// Samples per second.
    pub fps: f64,
    /// Left wrist position per frame.
    pub left: Vec<[f64; 3]>,
    /// Right wrist position per frame.
    pub right: Vec<[f64; 3]>,
}

/// Wrist positions of both hands over `m`: metres, pelvis-relative, Y up — the input of
/// `segment::auto_strokes`.
pub fn wrist_track(m: &Motion, roles: &JointRoles, space: &BodySpace) -> WristTrack {
    BodyTrack::new(m, roles, space).wrist_track()
}
