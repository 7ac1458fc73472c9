//! Conversion of any source layout into the common output layout of `docs/architecture.md` §1:
//! the root with 6 channels (position, then rotation), every other joint with 3 rotation
//! channels, one rotation order throughout, bone lengths as offsets.
//!
//! Steps: a static dummy root with a single child joint (Bandai's `joint_Root`, every channel
//! constant) is folded into that child, which becomes the root; the remaining joints' constant
//! position channels become their offsets; every rotation is re-expressed in the common order
//! (the order all source joints share, or Z X Y when they differ). Angles are copied unchanged
//! where the order already matches, so a source already in the common layout converts to itself.
//! The new root's offset is zero: its place is carried entirely by its position channels, which
//! reads the same whether an importer adds or replaces the root offset.

use glam::{DMat3, DVec3};

use super::euler::{rotation_channels, to_euler};
use super::fk::local_transform;
use super::{Channel, Joint, Motion, Skeleton};

/// Position channels that move by at most this much (in the file's unit) count as constant.
/// Mocap exports carry float noise of a few 1e-6 in nominally fixed channels.
pub const CONSTANT_TOLERANCE: f64 = 1e-3;

/// The source cannot be expressed with constant bone lengths.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// A non-root joint's position channel changes over time.
    #[error(
        "joint '{joint}': expected a constant {channel} channel (a fixed bone length) for the \
         common BVH layout, found values from {min} to {max}"
    )]
    MovingJoint {
        /// The joint.
        joint: String,
        /// The channel.
        channel: &'static str,
        /// Smallest value.
        min: f64,
        /// Largest value.
        max: f64,
    },
}

/// The rotation order shared by every joint with three rotation channels, or Z X Y.
pub fn common_rotation_order(skeleton: &Skeleton) -> [usize; 3] {
    let mut order: Option<[usize; 3]> = None;
    for j in skeleton.joints() {
        let axes: Vec<usize> = j
            .channels
            .iter()
            .filter(|c| c.is_rotation())
            .map(|c| c.axis())
            .collect();
        if axes.len() == 3 {
            let a = [axes[0], axes[1], axes[2]];
            match order {
                None => order = Some(a),
                Some(o) if o != a => return [2, 0, 1],
                _ => {}
            }
        }
    }
    order.unwrap_or([2, 0, 1])
}

fn channel_is_constant(m: &Motion, index: usize) -> (bool, f64, f64) {
    let c = m.skeleton().channel_count();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in m.values().iter().skip(index).step_by(c.max(1)) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    (m.frames() == 0 || hi - lo <= CONSTANT_TOLERANCE, lo, hi)
}

/// True when node 0 is a static dummy: exactly one child, a joint, and all channels constant —
/// over at least two frames, or, for a single frame, with no effect at all (identity rotation,
/// zero translation), since one frame cannot show that a root never moves.
pub fn has_foldable_root(m: &Motion) -> bool {
    let s = m.skeleton();
    let kids: Vec<usize> = s.children(0).collect();
    if kids.len() != 1 || s.joints()[kids[0]].end_site {
        return false;
    }
    let root = &s.joints()[0];
    if m.frames() < 2 {
        let (r, t) = match m.frames() {
            0 => (DMat3::IDENTITY, DVec3::from(root.offset)),
            _ => local_transform(root, &m.frame(0)[..root.channels.len()]),
        };
        return r == DMat3::IDENTITY && t == DVec3::ZERO;
    }
    (0..root.channels.len()).all(|k| channel_is_constant(m, s.first_channel(0) + k).0)
}

/// Converts `m` into the common output layout.
///
/// # Errors
/// [`LayoutError::MovingJoint`] when a non-root joint's position channel is not constant.
pub fn to_output_layout(m: &Motion) -> Result<Motion, LayoutError> {
    let src = m.skeleton();
    let order = common_rotation_order(src);
    let fold = has_foldable_root(m);
    let new_root = if fold { 1 } else { 0 };
    // Folding removes node 0; the child (node 1, first in depth-first order) becomes the root.
    debug_assert!(!fold || src.joints()[1].parent == Some(0));

    let mut joints = Vec::with_capacity(src.len());
    let mut index_map = vec![usize::MAX; src.len()];
    for (i, j) in src.joints().iter().enumerate().skip(new_root) {
        index_map[i] = joints.len();
        let is_root = i == new_root;
        let mut offset = j.offset;
        if !is_root && !j.end_site {
            for (k, c) in j.channels.iter().enumerate() {
                if !c.is_rotation() {
                    let (constant, lo, hi) = channel_is_constant(m, src.first_channel(i) + k);
                    if !constant {
                        return Err(LayoutError::MovingJoint {
                            joint: j.name.clone(),
                            channel: c.name(),
                            min: lo,
                            max: hi,
                        });
                    }
                    if m.frames() > 0 {
                        offset[c.axis()] = m.frame(0)[src.first_channel(i) + k];
                    }
                }
            }
        }
        let channels = if j.end_site {
            Vec::new()
        } else if is_root {
            let mut c = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
            c.extend(order.iter().map(|&a| Channel::rotation(a)));
            c
        } else {
            order.iter().map(|&a| Channel::rotation(a)).collect()
        };
        joints.push(Joint {
            name: j.name.clone(),
            parent: if is_root {
                None
            } else {
                j.parent.map(|p| index_map[p])
            },
            offset: if is_root { [0.0; 3] } else { offset },
            channels,
            end_site: j.end_site,
        });
    }
    let skeleton = Skeleton::new(joints).expect("conversion keeps a valid hierarchy");

    let static_root: Option<(DMat3, DVec3)> = if fold && m.frames() > 0 {
        let f = m.frame(0);
        let r = &src.joints()[0];
        Some(local_transform(r, &f[..r.channels.len()]))
    } else {
        None
    };

    // Whether each joint's rotation channels are already in the common order, decided once
    // rather than per frame.
    let same_order: Vec<bool> = src
        .joints()
        .iter()
        .map(|j| {
            let mut axes = j
                .channels
                .iter()
                .filter(|c| c.is_rotation())
                .map(|c| c.axis());
            axes.next() == Some(order[0])
                && axes.next() == Some(order[1])
                && axes.next() == Some(order[2])
                && axes.next().is_none()
        })
        .collect();
    let out_c = skeleton.channel_count();
    let mut values = Vec::with_capacity(out_c * m.frames());
    for f in 0..m.frames() {
        let row = m.frame(f);
        for (i, j) in src.joints().iter().enumerate().skip(new_root) {
            if j.end_site {
                continue;
            }
            let first = src.first_channel(i);
            let vals = &row[first..first + j.channels.len()];
            let same_order = same_order[i];
            let copied: Option<[f64; 3]> = same_order.then(|| {
                let mut a = [0.0; 3];
                for (k, (_, v)) in rotation_channels(&j.channels, vals.iter().copied()).enumerate()
                {
                    a[k] = v;
                }
                a
            });
            if i == new_root {
                let (r, t) = local_transform(j, vals);
                let (r, t, changed) = match &static_root {
                    Some((pr, pt)) => (*pr * r, *pt + *pr * t, *pr != DMat3::IDENTITY),
                    None => (r, t, false),
                };
                values.extend_from_slice(&t.to_array());
                match copied {
                    Some(a) if !changed => values.extend_from_slice(&a),
                    _ => values.extend_from_slice(&to_euler(order, &r)),
                }
            } else {
                match copied {
                    Some(a) => values.extend_from_slice(&a),
                    None => {
                        let (r, _) = local_transform(j, vals);
                        values.extend_from_slice(&to_euler(order, &r));
                    }
                }
            }
        }
    }
    Ok(Motion::new(skeleton, m.frame_time_s(), values).expect("sizes follow the skeleton"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::bvh;
    use crate::motion::fk::ForwardKinematics;

    const BANDAI_LIKE: &str = "HIERARCHY\nROOT joint_Root\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Hips\n{\nOFFSET 1 90 -400\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Spine\n{\nOFFSET 15 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 5 0 0\n}\n}\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n0 0 0 0 0 0 1 90 -9 80 -5 4 15 0.000001 0 10 20 30\n0 0 0 0 0 0 2 91 -8 81 -6 5 15 -0.000002 0 11 21 31\n";

    #[test]
    fn a_static_dummy_root_is_folded_and_positions_become_offsets() {
        let m = bvh::parse(BANDAI_LIKE.as_bytes()).unwrap();
        let out = to_output_layout(&m).unwrap();
        let s = out.skeleton();
        assert_eq!(s.joints()[0].name, "Hips");
        assert_eq!(s.joints()[0].channels.len(), 6);
        assert_eq!(s.joints()[1].channels.len(), 3);
        assert_eq!(s.joints()[1].offset, [15.0, 0.000001, 0.0]);
        assert_eq!(
            out.frame(1),
            &[2.0, 91.0, -8.0, 81.0, -6.0, 5.0, 11.0, 21.0, 31.0]
        );
    }

    #[test]
    fn the_converted_skeleton_has_the_same_world_positions() {
        let m = bvh::parse(BANDAI_LIKE.as_bytes()).unwrap();
        let out = to_output_layout(&m).unwrap();
        let mut a = ForwardKinematics::new(m.skeleton());
        let mut b = ForwardKinematics::new(out.skeleton());
        for f in 0..2 {
            let pa = a.pose(m.skeleton(), m.frame(f)).to_vec();
            let pb = b.pose(out.skeleton(), out.frame(f));
            for (x, y) in pa[1..].iter().zip(pb) {
                for k in 0..3 {
                    assert!((x[k] - y[k]).abs() < 1e-4, "{x:?} vs {y:?}");
                }
            }
        }
    }

    #[test]
    fn a_moving_bone_is_refused_with_the_joint_named() {
        let moving = BANDAI_LIKE.replace("15 -0.000002 0 11", "17 0 0 11");
        let m = bvh::parse(moving.as_bytes()).unwrap();
        let e = to_output_layout(&m).unwrap_err();
        assert!(e.to_string().contains("'Spine'"), "{e}");
    }

    #[test]
    fn mixed_rotation_orders_are_converted_without_changing_the_pose() {
        let src = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\nJOINT A\n{\nOFFSET 0 10 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 5 0\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n1 2 3 30 40 50 60 -70 80\n";
        let m = bvh::parse(src.as_bytes()).unwrap();
        let out = to_output_layout(&m).unwrap();
        let mut a = ForwardKinematics::new(m.skeleton());
        let mut b = ForwardKinematics::new(out.skeleton());
        let pa = a.pose(m.skeleton(), m.frame(0)).to_vec();
        let pb = b.pose(out.skeleton(), out.frame(0)).to_vec();
        for (x, y) in pa.iter().zip(&pb) {
            for k in 0..3 {
                assert!(
                    (x[k] - y[k]).abs() < 1e-9,
                    "{pa:?} {pb:?} {:?}",
                    out.frame(0)
                );
            }
        }
        assert_eq!(out.skeleton().joints()[1].channels[0], Channel::Zrotation);
    }
}
