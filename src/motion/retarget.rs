//! Retargeting: a motion on one humanoid skeleton → the same gestures on another, keeping the
//! target's hierarchy, names, offsets and channel order (`../shared/docs/rig.md`).
//!
//! Both skeletons' joints are matched by role ([`HumanoidRoles`]: hips, spine, neck, head, arms,
//! legs; fingers by name). Each skeleton has a *reference pose* — its bind pose (every rotation
//! channel at zero, as BVH defines it) unless the caller gives another, such as a database's
//! standing rest pose. Per matched joint, the plan stores the rotation that takes the target's
//! reference bone direction onto the source's (the bone pointing from the joint to the next one
//! along its chain, its twist fixed by the body's forward axis), so that a target whose
//! reference is an A-pose, or whose bones lie along other axes, still points every bone where
//! the source's points:
//!
//! `G_t = W · G_s · R_s⁻¹ · W⁻¹ · A · R_t`, with `G` a joint's global rotation in a frame, `R` in
//! the reference pose, `A` the bone alignment (target world) and `W` the rotation from the
//! source's body frame (left, up, forward) to the target's. The target's local rotation is
//! `G_parent⁻¹ · G_t`, so the alignment appears on both sides of the animated rotation. Joints
//! without a match keep their reference rotation relative to their parent. The hips' travel
//! from the source's reference is carried over scaled by the ratio of leg lengths (thigh +
//! shank, or hips-to-head when either skeleton has no legs).
//!
//! [`Retarget::plan`] does the role finding and alignment once per (source, target) pair;
//! [`Retarget::apply`] is one forward-kinematics pass per frame into preallocated buffers.

use glam::{DMat3, DQuat, DVec3};

use super::euler::{euler_order, joint_quat, to_euler};
use super::fk::ForwardKinematics;
use super::roles::{HumanoidRoles, JointMap, RoleError, normalise};
use super::{Motion, Skeleton};

/// Why a retargeting cannot be planned or applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RetargetError {
    /// A role could not be found in one of the skeletons.
    #[error("the {which} skeleton is not a usable humanoid: {error}")]
    Roles {
        /// "source" or "target".
        which: &'static str,
        /// What is missing.
        error: RoleError,
    },
    /// A reference pose does not fit its skeleton.
    #[error("the {which} reference pose: expected {expected} channel values, found {found}")]
    ReferenceLength {
        /// "source" or "target".
        which: &'static str,
        /// The skeleton's channel count.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// The body has no extent to orient it by.
    #[error("the {which} skeleton: {what}")]
    Degenerate {
        /// "source" or "target".
        which: &'static str,
        /// What is degenerate.
        what: String,
    },
    /// The motion is on another skeleton than the plan's source.
    #[error("the motion's skeleton is not the source skeleton this retargeting was planned for")]
    WrongSource,
}

/// The bind pose of a skeleton as channel values: every rotation zero, every position channel
/// at its joint's offset.
pub fn bind_pose(skeleton: &Skeleton) -> Vec<f64> {
    let mut values = vec![0.0; skeleton.channel_count()];
    for (i, j) in skeleton.joints().iter().enumerate() {
        for (k, c) in j.channels.iter().enumerate() {
            if !c.is_rotation() {
                values[skeleton.first_channel(i) + k] = j.offset[c.axis()];
            }
        }
    }
    values
}

/// The reference pose of a motion file (a rig or mocap): its bind pose with the position
/// channels of the first frame (so hips travel counts from there), when that bind pose stands
/// (hips to head within 30° of +Y or +Z); otherwise — bones folded along one axis, as the
/// Bandai files have them — the first frame itself, which shows the body standing.
pub fn reference_pose(motion: &Motion) -> Vec<f64> {
    reference_pose_with(motion, &JointMap::default())
}

/// [`reference_pose`] with the body's joints found through `map`.
pub fn reference_pose_with(motion: &Motion, map: &JointMap) -> Vec<f64> {
    let skeleton = motion.skeleton();
    let mut values = bind_pose(skeleton);
    if motion.frames() == 0 {
        return values;
    }
    let first = motion.frame(0);
    for (i, j) in skeleton.joints().iter().enumerate() {
        for (k, c) in j.channels.iter().enumerate() {
            if !c.is_rotation() {
                let at = skeleton.first_channel(i) + k;
                values[at] = first[at];
            }
        }
    }
    let Ok(roles) = map.resolve_humanoid(skeleton) else {
        return values;
    };
    let mut fk = ForwardKinematics::new(skeleton);
    let p = fk.pose(skeleton, &values);
    let up = p[roles.head] - p[roles.joints.hips];
    let cos_30 = 30f64.to_radians().cos();
    let stands = up.try_normalize().is_some_and(|u| u.y.max(u.z) >= cos_30);
    if stands { values } else { first.to_vec() }
}

/// What drives one target joint.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    /// The global rotation of a source joint, corrected: `G_t = W · G_s · correction`.
    Source { joint: usize, correction: DQuat },
    /// No match: the reference rotation relative to the parent.
    Reference,
}

/// A planned retargeting from one skeleton onto another.
#[derive(Debug, Clone)]
pub struct Retarget {
    source: Skeleton,
    target: Skeleton,
    drives: Vec<Drive>,
    world: DQuat,
    root_scale: f64,
    source_hips: usize,
    source_reference_hips: DVec3,
    target_reference: Vec<f64>,
    target_reference_local: Vec<DQuat>,
    /// Rotation channel axes of every target joint with exactly three rotation channels.
    target_axes: Vec<Option<[usize; 3]>>,
}

/// One skeleton in its reference pose, as the planner measures it.
struct Measured {
    roles: HumanoidRoles,
    globals: Vec<DQuat>,
    positions: Vec<DVec3>,
    /// Body frame: columns left, up, forward.
    frame: DMat3,
}

/// Where a joint's bone points.
#[derive(Debug, Clone, Copy)]
enum Toward {
    /// To joint k.
    To(usize),
    /// Along the mean of the joint's children; from joint k when it has none.
    Children(usize),
}

impl Measured {
    fn new(
        which: &'static str,
        skeleton: &Skeleton,
        reference: &[f64],
        roles: HumanoidRoles,
    ) -> Result<Self, RetargetError> {
        if reference.len() != skeleton.channel_count() {
            return Err(RetargetError::ReferenceLength {
                which,
                expected: skeleton.channel_count(),
                found: reference.len(),
            });
        }
        let mut fk = ForwardKinematics::new(skeleton);
        let positions = fk.pose(skeleton, reference).to_vec();
        let globals: Vec<DQuat> = fk.rotations().iter().map(DQuat::from_mat3).collect();
        let up = positions[roles.head] - positions[roles.joints.hips];
        let left = positions[roles.joints.left.shoulder] - positions[roles.joints.right.shoulder];
        let degenerate = |what: &str| RetargetError::Degenerate {
            which,
            what: what.to_owned(),
        };
        let up = up
            .try_normalize()
            .ok_or_else(|| degenerate("the head is at the hips in the reference pose"))?;
        let left = (left - up * left.dot(up)).try_normalize().ok_or_else(|| {
            degenerate("the shoulders are not side by side in the reference pose")
        })?;
        let frame = DMat3::from_cols(left, up, left.cross(up));
        Ok(Self {
            roles,
            globals,
            positions,
            frame,
        })
    }

    fn direction(&self, skeleton: &Skeleton, joint: usize, toward: Toward) -> Option<DVec3> {
        let p = self.positions[joint];
        let d = match toward {
            Toward::To(k) => self.positions[k] - p,
            Toward::Children(from) => {
                let (sum, n) = skeleton
                    .children(joint)
                    .fold((DVec3::ZERO, 0usize), |(s, n), c| {
                        (s + self.positions[c], n + 1)
                    });
                let mean = if n > 0 {
                    sum / n as f64 - p
                } else {
                    DVec3::ZERO
                };
                if mean.length() > 1e-9 {
                    mean
                } else {
                    p - self.positions[from]
                }
            }
        };
        d.try_normalize()
    }

    /// Leg length: mean thigh + shank, or `None` without both legs.
    fn leg_length(&self) -> Option<f64> {
        let legs: Vec<f64> = self
            .roles
            .legs
            .iter()
            .flatten()
            .map(|l| {
                self.positions[l.hip].distance(self.positions[l.knee])
                    + self.positions[l.knee].distance(self.positions[l.ankle])
            })
            .collect();
        (legs.len() == 2).then(|| (legs[0] + legs[1]) / 2.0)
    }

    fn trunk_length(&self) -> f64 {
        self.positions[self.roles.head].distance(self.positions[self.roles.joints.hips])
    }

    /// The bones of this skeleton's trunk above the hips: spine, neck, head, each pointing to
    /// the next.
    fn trunk(&self) -> Vec<usize> {
        let r = &self.roles;
        let mut chain = r.spine.clone();
        chain.extend(&r.neck);
        chain.push(r.head);
        chain
    }
}

impl Retarget {
    /// Plans a retargeting with the default joint names on both sides and each skeleton's bind
    /// pose as its reference.
    ///
    /// # Errors
    /// [`RetargetError`] naming the skeleton and the role that could not be found.
    pub fn between(source: &Skeleton, target: &Skeleton) -> Result<Self, RetargetError> {
        Self::plan(
            source,
            &bind_pose(source),
            &JointMap::default(),
            target,
            &bind_pose(target),
            &JointMap::default(),
        )
    }

    /// Plans a retargeting from `source` (in the pose `source_reference`, its joints found
    /// through `source_map`) onto `target` (in its reference pose `target_reference`, its joints
    /// found through `target_map`).
    ///
    /// # Errors
    /// [`RetargetError`] naming the skeleton and what is wrong with it.
    pub fn plan(
        source: &Skeleton,
        source_reference: &[f64],
        source_map: &JointMap,
        target: &Skeleton,
        target_reference: &[f64],
        target_map: &JointMap,
    ) -> Result<Self, RetargetError> {
        let roles = |which, map: &JointMap, s: &Skeleton| {
            map.resolve_humanoid(s)
                .map_err(|error| RetargetError::Roles { which, error })
        };
        let src = Measured::new(
            "source",
            source,
            source_reference,
            roles("source", source_map, source)?,
        )?;
        let tgt = Measured::new(
            "target",
            target,
            target_reference,
            roles("target", target_map, target)?,
        )?;
        let world = DQuat::from_mat3(&(tgt.frame * src.frame.transpose())).normalize();
        let (up, forward) = (tgt.frame.col(1), tgt.frame.col(2));

        let mut drives = vec![Drive::Reference; target.len()];
        for (t, s, toward_t, toward_s) in matched_bones(source, &src, target, &tgt) {
            let a = match (
                tgt.direction(target, t, toward_t),
                src.direction(source, s, toward_s),
            ) {
                (Some(dt), Some(ds)) => {
                    let ds = world * ds;
                    // The twist about the bone is fixed by the body's forward axis, or its up
                    // axis for bones that point forward (feet).
                    let secondary = if dt.dot(forward).abs().max(ds.dot(forward).abs()) > 0.9 {
                        up
                    } else {
                        forward
                    };
                    DQuat::from_mat3(
                        &(bone_frame(ds, secondary) * bone_frame(dt, secondary).transpose()),
                    )
                }
                _ => DQuat::IDENTITY,
            };
            let correction = src.globals[s].inverse() * world.inverse() * a * tgt.globals[t];
            drives[t] = Drive::Source {
                joint: s,
                correction: correction.normalize(),
            };
        }

        let root_scale = match (tgt.leg_length(), src.leg_length()) {
            (Some(t), Some(s)) if s > 0.0 => t / s,
            _ => tgt.trunk_length() / src.trunk_length(),
        };
        let target_reference_local = target
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                joint_quat(
                    &j.channels,
                    target.frame_values(i, target_reference).iter().copied(),
                )
            })
            .collect();
        let target_axes = target
            .joints()
            .iter()
            .map(|j| euler_order(&j.channels))
            .collect();
        Ok(Self {
            source: source.clone(),
            target: target.clone(),
            drives,
            world,
            root_scale,
            source_hips: src.roles.joints.hips,
            source_reference_hips: src.positions[src.roles.joints.hips],
            target_reference: target_reference.to_vec(),
            target_reference_local,
            target_axes,
        })
    }

    /// The target skeleton.
    pub fn target(&self) -> &Skeleton {
        &self.target
    }

    /// The source motion on the target skeleton, frame for frame. Position channels below the
    /// root and rotation channels of joints with fewer than three keep their reference values;
    /// the root's position channels carry the scaled hips travel.
    ///
    /// # Errors
    /// [`RetargetError::WrongSource`] for a motion on another skeleton.
    pub fn apply(&self, motion: &Motion) -> Result<Motion, RetargetError> {
        if motion.skeleton() != &self.source {
            return Err(RetargetError::WrongSource);
        }
        let channels = self.target.channel_count();
        let mut values = Vec::with_capacity(motion.frames() * channels);
        let mut fk = ForwardKinematics::new(&self.source);
        let mut globals = vec![DQuat::IDENTITY; self.target.len()];
        for f in 0..motion.frames() {
            let hips = fk.pose(&self.source, motion.frame(f))[self.source_hips];
            let travel = self.world * (hips - self.source_reference_hips) * self.root_scale;
            let rotations = fk.rotations();
            let start = values.len();
            values.extend_from_slice(&self.target_reference);
            let row = &mut values[start..];
            for (j, joint) in self.target.joints().iter().enumerate() {
                if joint.end_site {
                    continue;
                }
                let parent = joint.parent.map(|p| globals[p]);
                let global = match self.drives[j] {
                    Drive::Source {
                        joint: s,
                        correction,
                    } => self.world * DQuat::from_mat3(&rotations[s]) * correction,
                    Drive::Reference => {
                        parent.unwrap_or(DQuat::IDENTITY) * self.target_reference_local[j]
                    }
                };
                globals[j] = global;
                let local = parent.map_or(global, |p| p.inverse() * global).normalize();
                let first = self.target.first_channel(j);
                if let Some(axes) = self.target_axes[j] {
                    let euler = to_euler(axes, &DMat3::from_quat(local));
                    let mut r = 0;
                    for (k, c) in joint.channels.iter().enumerate() {
                        if c.is_rotation() {
                            row[first + k] = euler[r];
                            r += 1;
                        }
                    }
                }
                if joint.parent.is_none() {
                    for (k, c) in joint.channels.iter().enumerate() {
                        if !c.is_rotation() {
                            row[first + k] += travel[c.axis()];
                        }
                    }
                }
            }
        }
        Ok(
            Motion::new(self.target.clone(), motion.frame_time_s(), values)
                .expect("one row of finite values per source frame"),
        )
    }
}

/// The matched bones: (target joint, source joint, where each one's bone points).
fn matched_bones(
    source: &Skeleton,
    src: &Measured,
    target: &Skeleton,
    tgt: &Measured,
) -> Vec<(usize, usize, Toward, Toward)> {
    let mut out = Vec::new();
    let (s, t) = (&src.roles, &tgt.roles);
    // Hips and trunk: each joint points to the next one up; the head along its children.
    let (trunk_s, trunk_t) = (src.trunk(), tgt.trunk());
    out.push((
        t.joints.hips,
        s.joints.hips,
        Toward::To(trunk_t[0]),
        Toward::To(trunk_s[0]),
    ));
    let up_chain = |chain: &[usize], i: usize, hips: usize| match chain.get(i + 1) {
        Some(&next) => Toward::To(next),
        None => Toward::Children(if i == 0 { hips } else { chain[i - 1] }),
    };
    for (ts, ss) in [(&t.spine, &s.spine), (&t.neck, &s.neck)] {
        for (i, j) in evenly_paired(ts.len(), ss.len()) {
            let (tj, sj) = (ts[i], ss[j]);
            let ti = trunk_t.iter().position(|&x| x == tj).unwrap_or(0);
            let si = trunk_s.iter().position(|&x| x == sj).unwrap_or(0);
            out.push((
                tj,
                sj,
                up_chain(&trunk_t, ti, t.joints.hips),
                up_chain(&trunk_s, si, s.joints.hips),
            ));
        }
    }
    let head_from = |chain: &[usize], hips: usize| {
        Toward::Children(if chain.len() > 1 {
            chain[chain.len() - 2]
        } else {
            hips
        })
    };
    out.push((
        t.head,
        s.head,
        head_from(&trunk_t, t.joints.hips),
        head_from(&trunk_s, s.joints.hips),
    ));
    // Arms: clavicle → shoulder → elbow → wrist → the hand's children.
    for (ta, sa) in [
        (&t.joints.left, &s.joints.left),
        (&t.joints.right, &s.joints.right),
    ] {
        if let (Some(tc), Some(sc)) = (ta.clavicle, sa.clavicle) {
            out.push((tc, sc, Toward::To(ta.shoulder), Toward::To(sa.shoulder)));
        }
        out.push((
            ta.shoulder,
            sa.shoulder,
            Toward::To(ta.elbow),
            Toward::To(sa.elbow),
        ));
        out.push((
            ta.elbow,
            sa.elbow,
            Toward::To(ta.wrist),
            Toward::To(sa.wrist),
        ));
        out.push((
            ta.wrist,
            sa.wrist,
            Toward::Children(ta.elbow),
            Toward::Children(sa.elbow),
        ));
        // Fingers: joints below the wrists with the same name on both sides.
        for tj in (0..target.len())
            .filter(|&j| !target.joints()[j].end_site && target.is_descendant(j, ta.wrist))
        {
            let name = normalise(&target.joints()[tj].name);
            if let Some(sj) = (0..source.len()).find(|&j| {
                !source.joints()[j].end_site
                    && source.is_descendant(j, sa.wrist)
                    && normalise(&source.joints()[j].name) == name
            }) {
                let tp = target.joints()[tj].parent.unwrap_or(ta.wrist);
                let sp = source.joints()[sj].parent.unwrap_or(sa.wrist);
                out.push((tj, sj, Toward::Children(tp), Toward::Children(sp)));
            }
        }
    }
    // Legs: hip → knee → ankle → toe.
    for (tl, sl) in t.legs.iter().zip(&s.legs) {
        let (Some(tl), Some(sl)) = (tl, sl) else {
            continue;
        };
        out.push((tl.hip, sl.hip, Toward::To(tl.knee), Toward::To(sl.knee)));
        out.push((tl.knee, sl.knee, Toward::To(tl.ankle), Toward::To(sl.ankle)));
        let foot = |toe: Option<usize>, knee| toe.map_or(Toward::Children(knee), Toward::To);
        out.push((
            tl.ankle,
            sl.ankle,
            foot(tl.toe, tl.knee),
            foot(sl.toe, sl.knee),
        ));
        if let (Some(tt), Some(st)) = (tl.toe, sl.toe) {
            out.push((
                tt,
                st,
                Toward::Children(tl.ankle),
                Toward::Children(sl.ankle),
            ));
        }
    }
    out
}

/// Pairs `n` target joints of a chain with `m` source joints, both bottom first: each target
/// joint takes the source joint at or below its fraction of the chain, the last the last, so
/// a chain with more joints bends where the shorter one does; nothing when either is empty.
fn evenly_paired(n: usize, m: usize) -> Vec<(usize, usize)> {
    if n == 0 || m == 0 {
        return Vec::new();
    }
    (0..n)
        .map(|i| {
            let j = if n == 1 { m - 1 } else { i * (m - 1) / (n - 1) };
            (i, j)
        })
        .collect()
}

/// An orthonormal frame whose first axis is `d` and whose second lies in the plane of `d` and
/// `secondary`.
fn bone_frame(d: DVec3, secondary: DVec3) -> DMat3 {
    let x = d.normalize();
    let y = (secondary - x * x.dot(secondary))
        .try_normalize()
        .unwrap_or_else(|| x.any_orthonormal_vector());
    DMat3::from_cols(x, y, x.cross(y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::rig::standard_rig;

    #[test]
    fn chains_pair_evenly_with_the_last_on_the_last() {
        assert_eq!(evenly_paired(3, 3), vec![(0, 0), (1, 1), (2, 2)]);
        assert_eq!(evenly_paired(3, 2), vec![(0, 0), (1, 0), (2, 1)]);
        assert_eq!(evenly_paired(1, 4), vec![(0, 3)]);
        assert_eq!(evenly_paired(2, 5), vec![(0, 0), (1, 4)]);
        assert!(evenly_paired(0, 2).is_empty());
    }

    #[test]
    fn the_standard_rig_onto_itself_is_the_identity() {
        let rig = standard_rig();
        let plan = Retarget::between(&rig, &rig).unwrap();
        let mut values = bind_pose(&rig);
        // Bend the left elbow and turn the head.
        let elbow = rig.find("LeftForeArm").unwrap();
        let head = rig.find("Head").unwrap();
        values[rig.first_channel(elbow)] = 40.0;
        values[rig.first_channel(head) + 2] = -25.0;
        values[0] += 3.0;
        let motion = Motion::new(rig.clone(), 1.0 / 30.0, values.clone()).unwrap();
        let out = plan.apply(&motion).unwrap();
        for (a, b) in out.values().iter().zip(&values) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn a_motion_on_another_skeleton_is_refused() {
        let rig = standard_rig();
        let plan = Retarget::between(&rig, &rig).unwrap();
        let other = crate::motion::bvh::parse_str(
            "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n",
        )
        .unwrap();
        assert_eq!(plan.apply(&other).unwrap_err(), RetargetError::WrongSource);
    }
}
