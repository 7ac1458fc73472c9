//! Forward kinematics: channel values of one frame → global position and orientation of every
//! node (end sites included), in the file's unit and axes.
//!
//! [`ForwardKinematics`] owns its output buffers, so posing frame after frame allocates nothing.

use glam::{DMat3, DVec3};

use super::euler::joint_matrix;
use super::{Joint, Skeleton};

/// The local transform of `joint` for its channel values `values` (one per channel, in order):
/// rotation channels compose in listed order; position channels replace offset components.
pub fn local_transform(joint: &Joint, values: &[f64]) -> (DMat3, DVec3) {
    let r = joint_matrix(&joint.channels, values.iter().copied());
    let mut t = DVec3::from(joint.offset);
    for (c, v) in joint.channels.iter().zip(values) {
        if !c.is_rotation() {
            t[c.axis()] = *v;
        }
    }
    (r, t)
}

/// Reusable forward-kinematics buffers for one skeleton.
#[derive(Debug, Clone)]
pub struct ForwardKinematics {
    rotations: Vec<DMat3>,
    positions: Vec<DVec3>,
}

impl ForwardKinematics {
    /// Buffers sized for `skeleton`.
    pub fn new(skeleton: &Skeleton) -> Self {
        Self {
            rotations: vec![DMat3::IDENTITY; skeleton.len()],
            positions: vec![DVec3::ZERO; skeleton.len()],
        }
    }

    /// Poses one frame; returns every node's global position.
    ///
    /// # Panics
    /// If `frame` is shorter than the skeleton's channel count or the buffers were made for
    /// another skeleton.
    pub fn pose(&mut self, skeleton: &Skeleton, frame: &[f64]) -> &[DVec3] {
        for (i, joint) in skeleton.joints().iter().enumerate() {
            let (r, t) = local_transform(joint, skeleton.frame_values(i, frame));
            self.place(i, joint.parent, r, t);
        }
        &self.positions
    }

    /// The rest pose: offsets only, every channel ignored.
    pub fn rest(&mut self, skeleton: &Skeleton) -> &[DVec3] {
        for (i, joint) in skeleton.joints().iter().enumerate() {
            self.place(i, joint.parent, DMat3::IDENTITY, DVec3::from(joint.offset));
        }
        &self.positions
    }

    /// Global positions from the last call to [`pose`](Self::pose) or [`rest`](Self::rest).
    pub fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// Global orientations from the last call to [`pose`](Self::pose) or [`rest`](Self::rest).
    pub fn rotations(&self) -> &[DMat3] {
        &self.rotations
    }

    fn place(&mut self, i: usize, parent: Option<usize>, r: DMat3, t: DVec3) {
        match parent {
            None => {
                self.rotations[i] = r;
                self.positions[i] = t;
            }
            Some(p) => {
                let pr = self.rotations[p];
                self.rotations[i] = pr * r;
                self.positions[i] = self.positions[p] + pr * t;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::Channel::*;

    fn chain() -> Skeleton {
        Skeleton::new(vec![
            Joint {
                name: "root".into(),
                parent: None,
                offset: [0.0, 0.0, 0.0],
                channels: vec![
                    Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
                ],
                end_site: false,
            },
            Joint {
                name: "arm".into(),
                parent: Some(0),
                offset: [1.0, 0.0, 0.0],
                channels: vec![Zrotation],
                end_site: false,
            },
            Joint {
                name: String::new(),
                parent: Some(1),
                offset: [2.0, 0.0, 0.0],
                channels: vec![],
                end_site: true,
            },
        ])
        .unwrap()
    }

    #[test]
    fn a_rotated_parent_carries_its_child_along() {
        let s = chain();
        let mut fk = ForwardKinematics::new(&s);
        // Root at (0, 5, 0) turned 90° about Z; the arm bends another 90°.
        let p = fk.pose(&s, &[0.0, 5.0, 0.0, 90.0, 0.0, 0.0, 90.0]);
        assert!((p[1][0] - 0.0).abs() < 1e-12 && (p[1][1] - 6.0).abs() < 1e-12);
        assert!((p[2][0] + 2.0).abs() < 1e-12 && (p[2][1] - 6.0).abs() < 1e-12);
    }

    #[test]
    fn position_channels_replace_the_offset() {
        let s = chain();
        let mut fk = ForwardKinematics::new(&s);
        let p = fk.pose(&s, &[3.0, 4.0, 5.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(p[0], DVec3::new(3.0, 4.0, 5.0));
        let rest = fk.rest(&s);
        assert_eq!(rest[2], DVec3::new(3.0, 0.0, 0.0));
    }
}
