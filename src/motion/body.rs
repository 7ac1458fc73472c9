//! The body frame of `docs/architecture.md` §1: joint positions from forward kinematics, minus
//! the hips position at every frame, in metres, rotated so the up axis is +Y. No rotation of the
//! body is removed (bone axes differ between skeletons, so a yaw read from them is not robust).
//!
//! The unit is detected from the skeleton's height in its first frame (the extent of all nodes
//! along the up axis), unless the joint map sets it; the up axis is Y unless set.

use super::fk::ForwardKinematics;
use super::roles::{ArmRoles, JointRoles};
use super::rotation::{Vec3, norm, sub};
use super::{Motion, Skeleton};
use crate::segment::{Hand, WristTrack};

/// A length unit of a motion file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Inches (never detected automatically: inch and centimetre heights overlap).
    Inch,
}

impl Unit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Cm => 0.01,
            Unit::Mm => 0.001,
            Unit::Inch => 0.0254,
        }
    }

    /// Detects the unit from a standing skeleton's height in file units.
    ///
    /// # Errors
    /// [`UnitError::Undetectable`] outside the human ranges 0.3–3 m, 30–300 cm, 300–3000 mm.
    pub fn detect(height: f64) -> Result<Unit, UnitError> {
        match height {
            h if (0.3..=3.0).contains(&h) => Ok(Unit::M),
            h if (30.0..=300.0).contains(&h) => Ok(Unit::Cm),
            h if (300.0..=3000.0).contains(&h) => Ok(Unit::Mm),
            h => Err(UnitError::Undetectable { height: h }),
        }
    }
}

/// The axis that points up in a motion file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +X up.
    X,
    /// +Y up (the BVH convention and the default).
    Y,
    /// +Z up.
    Z,
}

impl UpAxis {
    /// The axis index.
    pub fn index(self) -> usize {
        match self {
            UpAxis::X => 0,
            UpAxis::Y => 1,
            UpAxis::Z => 2,
        }
    }

    /// A proper rotation taking this axis to +Y.
    pub fn to_y_up(self, p: Vec3) -> Vec3 {
        match self {
            UpAxis::X => [-p[1], p[0], p[2]],
            UpAxis::Y => p,
            UpAxis::Z => [p[0], p[2], -p[1]],
        }
    }
}

/// The unit could not be resolved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// The height fits no known unit.
    #[error(
        "cannot tell the length unit from a skeleton height of {height} (expected 0.3–3 for \
         metres, 30–300 for centimetres or 300–3000 for millimetres); set \"unit\" in a joint map"
    )]
    Undetectable {
        /// Height along the up axis, in file units.
        height: f64,
    },
}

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
    pub fn to_body(&self, p: &Vec3, hips: &Vec3) -> Vec3 {
        let d = sub(p, hips);
        let s = self.unit.metres();
        self.up.to_y_up([d[0] * s, d[1] * s, d[2] * s])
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
    pub shoulder: Vec<Vec3>,
    /// Elbow (E) per frame.
    pub elbow: Vec<Vec3>,
    /// Wrist (W) per frame.
    pub wrist: Vec<Vec3>,
    /// Fingertips, `tip_count` per frame, row-major.
    pub tips: Vec<Vec3>,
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
            left.push(pos, &hips, &roles.left, space);
            right.push(pos, &hips, &roles.right, space);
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
        WristTrack {
            fps: self.fps,
            left: self.left.wrist.clone(),
            right: self.right.wrist.clone(),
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
                .map(|&t| norm(&sub(&rest[t], &w)) * space.unit.metres())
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

    fn push(&mut self, pos: &[Vec3], hips: &Vec3, arm: &ArmRoles, space: &BodySpace) {
        self.shoulder.push(space.to_body(&pos[arm.shoulder], hips));
        self.elbow.push(space.to_body(&pos[arm.elbow], hips));
        self.wrist.push(space.to_body(&pos[arm.wrist], hips));
        for &t in &arm.fingertips {
            self.tips.push(space.to_body(&pos[t], hips));
        }
    }
}

/// Wrist positions of both hands over `m`: metres, pelvis-relative, Y up — the input of
/// `segment::auto_strokes`.
pub fn wrist_track(m: &Motion, roles: &JointRoles, space: &BodySpace) -> WristTrack {
    BodyTrack::new(m, roles, space).wrist_track()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_heights_map_to_their_units() {
        assert_eq!(Unit::detect(1.7).unwrap(), Unit::M);
        assert_eq!(Unit::detect(165.0).unwrap(), Unit::Cm);
        assert_eq!(Unit::detect(1750.0).unwrap(), Unit::Mm);
        let e = Unit::detect(12.0).unwrap_err();
        assert!(e.to_string().contains("12"), "{e}");
    }

    #[test]
    fn z_up_becomes_y_up_by_a_proper_rotation() {
        assert_eq!(UpAxis::Z.to_y_up([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0]);
        assert_eq!(UpAxis::Z.to_y_up([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0]);
        assert_eq!(UpAxis::X.to_y_up([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]);
    }
}
