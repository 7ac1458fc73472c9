//! Posing a humanoid from a few gesture variables: wrist positions in gesture space, an elbow
//! swivel angle, a palm direction and a hand opening per arm, plus a small torso lean/turn and a
//! head nod. Works on any skeleton whose arm roles [`JointRoles`] finds: every rotation is
//! computed as a change of the bind pose (frame 0 of the rig), so the skeleton's local axes and
//! rest rotations do not matter.
//!
//! - Two-bone IK with an explicit swivel angle (Tolani, Goswami & Badler 2000): the elbow lies
//!   on the circle of points at upper-arm length from the shoulder and forearm length from the
//!   wrist; the swivel angle φ picks the point, measured as `params::swivel` measures it
//!   (0 = elbow lowest, larger = raised out to the side).
//! - The upper arm and forearm are aimed by the smallest rotation from their bind direction; the
//!   hand then gets its own world orientation (the forearm's direction, twisted about it until
//!   the palm faces the asked direction), so the arm's twist never shows in the hand.
//! - Fingers curl toward the palm about one axis per finger (relaxed, open or closed from the
//!   hand opening); an index finger can stay extended for pointing.

use glam::{DMat3, DQuat, DVec3};

use crate::motion::euler::to_euler;
use crate::motion::fk::{ForwardKinematics, local_transform};
use crate::motion::{ArmRoles, BodySpace, JointRoles, Skeleton};

type Vec3 = DVec3;
type Mat3 = DMat3;

fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    *a + *b
}
fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    *a - *b
}
fn scale(a: &Vec3, k: f64) -> Vec3 {
    *a * k
}
fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a.dot(*b)
}
fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    a.cross(*b)
}
fn norm(a: &Vec3) -> f64 {
    a.length()
}
fn unit(a: &Vec3) -> Vec3 {
    a.normalize_or_zero()
}
fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    *a * *b
}
fn apply(m: &Mat3, v: &Vec3) -> Vec3 {
    *m * *v
}
fn transpose(m: &Mat3) -> Mat3 {
    m.transpose()
}
fn rotation_about(axis: &Vec3, rad: f64) -> Mat3 {
    DMat3::from_axis_angle(*axis, rad)
}
/// The smallest rotation taking the direction `from` to the direction `to`.
fn rotation_between(from: &Vec3, to: &Vec3) -> Mat3 {
    DMat3::from_quat(DQuat::from_rotation_arc(unit(from), unit(to)))
}

/// Why a skeleton cannot be posed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A joint the generator rotates lacks three rotation channels.
    #[error("joint '{joint}' ({role}): expected three rotation channels to pose it, found {found}")]
    Channels {
        /// The joint's name.
        joint: String,
        /// What the generator uses it for.
        role: &'static str,
        /// Rotation channels it has.
        found: usize,
    },
    /// The arms are too short or the shoulders coincide.
    #[error("the skeleton's arms are degenerate: {0}")]
    Degenerate(String),
}

/// What one arm does in one frame. Positions are gesture space: metres from the midpoint of
/// the shoulders in the bind pose, x toward this arm's side (outward), y up, z forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    /// The wrist, gesture space.
    pub wrist: [f64; 3],
    /// Elbow swivel angle, degrees (0 = lowest).
    pub swivel_deg: f64,
    /// Palm direction, degrees: 0 down, 90 facing the body's midline, 180 up.
    pub palm_deg: f64,
    /// 0 = closed hand, 1 = every finger straight.
    pub opening: f64,
    /// 0–1: how far the index finger is extended regardless of `opening` (pointing).
    pub point: f64,
}

/// The whole body in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// Left and right arm.
    pub arms: [ArmPose; 2],
    /// Forward lean of the trunk, degrees (spread over the spine joints).
    pub lean_deg: f64,
    /// Turn of the trunk toward the left (positive) about the up axis, degrees.
    pub turn_deg: f64,
    /// Head nod (forward), degrees.
    pub nod_deg: f64,
}

/// One arm's planned joints and bind-pose geometry.
#[derive(Debug, Clone)]
struct Arm {
    /// +1 left, −1 right: the sign of "outward" along the lateral axis.
    side: f64,
    shoulder: usize,
    elbow: usize,
    wrist: usize,
    /// Upper arm and forearm lengths, file units.
    upper: f64,
    fore: f64,
    /// The wrist joint's world rotation and the forearm's direction in the bind pose.
    hand_bind: Mat3,
    fore_bind: Vec3,
    /// The palm normal in the bind pose (world).
    palm_bind: Vec3,
    /// Per finger joint: (joint, local curl axis, curl degrees when fully closed, is index).
    fingers: Vec<(usize, Vec3, f64, bool)>,
}

/// A skeleton planned for posing: bind pose, body axes, arm chains.
#[derive(Debug, Clone)]
pub struct Poser {
    skeleton: Skeleton,
    bind: Vec<f64>,
    bind_world: Vec<Mat3>,
    bind_local: Vec<Mat3>,
    fk: ForwardKinematics,
    /// Gesture-space origin (shoulder midpoint, bind pose) and unit axes, file coordinates.
    origin: Vec3,
    lateral: Vec3,
    up: Vec3,
    forward: Vec3,
    /// File units per metre.
    units_per_m: f64,
    arms: [Arm; 2],
    /// Shoulders in gesture space (left, right), bind pose.
    shoulders: [[f64; 3]; 2],
    spine: Vec<usize>,
    head: Vec<usize>,
}

/// Curl of the three joints of a finger when the hand is fully closed, degrees (knuckle first);
/// the thumb's is smaller.
const FINGER_CURL_DEG: [f64; 3] = [80.0, 95.0, 65.0];
const THUMB_CURL_DEG: [f64; 3] = [25.0, 30.0, 25.0];

impl Poser {
    /// Plans posing for `skeleton` whose bind pose is the frame `bind`.
    ///
    /// # Errors
    /// [`PoseError`] when a joint to be rotated lacks three rotation channels or the arms are
    /// degenerate.
    pub fn new(
        skeleton: &Skeleton,
        bind: &[f64],
        roles: &JointRoles,
        space: &BodySpace,
    ) -> Result<Self, PoseError> {
        let mut fk = ForwardKinematics::new(skeleton);
        let positions = fk.pose(skeleton, bind).to_vec();
        let bind_world = fk.rotations().to_vec();
        let bind_local: Vec<Mat3> = (0..skeleton.len())
            .map(|i| {
                let first = skeleton.first_channel(i);
                let joint = &skeleton.joints()[i];
                local_transform(joint, &bind[first..first + joint.channels.len()]).0
            })
            .collect();
        let mut up = DVec3::ZERO;
        up[space.up.index()] = 1.0;
        let (ls, rs) = (
            positions[roles.left.shoulder],
            positions[roles.right.shoulder],
        );
        let across = sub(&ls, &rs);
        let lateral = unit(&sub(&across, &scale(&up, dot(&across, &up))));
        if norm(&across) < 1e-9 {
            return Err(PoseError::Degenerate("the shoulders coincide".into()));
        }
        // Right-handed axes: left × up = forward (the standard rig: +X × +Y = +Z).
        let forward = cross(&lateral, &up);
        let origin = scale(&add(&ls, &rs), 0.5);
        let units_per_m = 1.0 / space.unit.metres();

        let check = |j: usize, role: &'static str| {
            let joint = &skeleton.joints()[j];
            let found = joint.channels.iter().filter(|c| c.is_rotation()).count();
            if found == 3 {
                Ok(j)
            } else {
                Err(PoseError::Channels {
                    joint: joint.name.clone(),
                    role,
                    found,
                })
            }
        };
        let arm = |a: &ArmRoles, side: f64| -> Result<Arm, PoseError> {
            check(a.shoulder, "shoulder")?;
            check(a.elbow, "elbow")?;
            check(a.wrist, "wrist")?;
            let (s, e, w) = (
                positions[a.shoulder],
                positions[a.elbow],
                positions[a.wrist],
            );
            let (upper, fore) = (norm(&sub(&e, &s)), norm(&sub(&w, &e)));
            if upper < 1e-6 || fore < 1e-6 {
                return Err(PoseError::Degenerate(format!(
                    "upper arm {upper} and forearm {fore} file units long"
                )));
            }
            let fore_bind = unit(&sub(&w, &e));
            // Palms face down in a T- or A-pose; for arms hanging in the bind pose, toward the
            // body's midline.
            let down = scale(&up, -1.0);
            let flat = sub(&down, &scale(&fore_bind, dot(&down, &fore_bind)));
            let palm_bind = if norm(&flat) > 0.3 {
                unit(&flat)
            } else {
                scale(&lateral, -side)
            };
            let mut fingers = Vec::new();
            for chain in a.fingers(skeleton) {
                let (Some(&first), Some(&last)) = (chain.first(), chain.last()) else {
                    continue;
                };
                let tip = skeleton
                    .children(last)
                    .next()
                    .map_or(positions[last], |c| positions[c]);
                let direction = sub(&tip, &positions[first]);
                let axis = cross(&direction, &palm_bind);
                if norm(&axis) < 1e-9 {
                    continue;
                }
                let axis = unit(&axis);
                let name = skeleton.joints()[first].name.to_ascii_lowercase();
                let (curls, index) = if name.contains("thumb") {
                    (THUMB_CURL_DEG, false)
                } else {
                    (FINGER_CURL_DEG, name.contains("index"))
                };
                for (k, &j) in chain.iter().enumerate() {
                    check(j, "finger")?;
                    let local_axis = apply(&transpose(&bind_world[j]), &axis);
                    fingers.push((j, local_axis, curls[k.min(2)], index));
                }
            }
            Ok(Arm {
                side,
                shoulder: a.shoulder,
                elbow: a.elbow,
                wrist: a.wrist,
                upper,
                fore,
                hand_bind: bind_world[a.wrist],
                fore_bind,
                palm_bind,
                fingers,
            })
        };
        let arms = [arm(&roles.left, 1.0)?, arm(&roles.right, -1.0)?];

        // The trunk: the joints from the one above the hips up to the clavicles' parent.
        let top = roles
            .left
            .clavicle
            .unwrap_or(roles.left.shoulder)
            .min(roles.right.clavicle.unwrap_or(roles.right.shoulder));
        let mut spine = Vec::new();
        let mut node = skeleton.joints()[top].parent;
        while let Some(j) = node.filter(|&j| j != roles.hips) {
            if skeleton.joints()[j]
                .channels
                .iter()
                .filter(|c| c.is_rotation())
                .count()
                == 3
            {
                spine.push(j);
            }
            node = skeleton.joints()[j].parent;
        }
        let head: Vec<usize> = (0..skeleton.len())
            .filter(|&j| {
                let joint = &skeleton.joints()[j];
                let name = joint.name.to_ascii_lowercase();
                (name.contains("neck") || name == "head" || name.ends_with(":head"))
                    && joint.channels.iter().filter(|c| c.is_rotation()).count() == 3
            })
            .collect();

        let to_gesture = |p: &Vec3, side: f64| {
            let d = scale(&sub(p, &origin), 1.0 / units_per_m);
            [side * dot(&d, &lateral), dot(&d, &up), dot(&d, &forward)]
        };
        let shoulders = [to_gesture(&ls, 1.0), to_gesture(&rs, -1.0)];
        Ok(Self {
            skeleton: skeleton.clone(),
            bind: bind.to_vec(),
            bind_world,
            bind_local,
            fk,
            origin,
            lateral,
            up,
            forward,
            units_per_m,
            arms,
            shoulders,
            spine,
            head,
        })
    }

    /// Shoulder positions in gesture space (left, right), each in its own arm's outward x.
    pub fn shoulders(&self) -> [[f64; 3]; 2] {
        self.shoulders
    }

    /// Arm length (upper arm + forearm), metres.
    pub fn arm_length_m(&self) -> f64 {
        (self.arms[0].upper + self.arms[0].fore) / self.units_per_m
    }

    /// Channels per frame.
    pub fn channels(&self) -> usize {
        self.skeleton.channel_count()
    }

    /// File coordinates of a gesture-space point of the arm on `side` (+1 left, −1 right).
    fn to_file(&self, p: &[f64; 3], side: f64) -> Vec3 {
        let d = add(
            &add(&scale(&self.lateral, side * p[0]), &scale(&self.up, p[1])),
            &scale(&self.forward, p[2]),
        );
        add(&self.origin, &scale(&d, self.units_per_m))
    }

    /// Writes the channel values of `pose` into `out` (one frame).
    ///
    /// # Panics
    /// If `out` is not one frame of the planned skeleton.
    pub fn pose(&mut self, pose: &BodyPose, out: &mut [f64]) {
        assert_eq!(out.len(), self.bind.len(), "one frame of the skeleton");
        out.copy_from_slice(&self.bind);
        // Trunk and head: a rotation about a world axis at each joint, shared out evenly.
        let n = self.spine.len().max(1) as f64;
        let trunk = mul(
            &rotation_about(&self.up, (pose.turn_deg / n).to_radians()),
            &rotation_about(&self.lateral, (pose.lean_deg / n).to_radians()),
        );
        for k in 0..self.spine.len() {
            self.rotate_about_world(self.spine[k], &trunk, out);
        }
        let m = self.head.len().max(1) as f64;
        let nod = rotation_about(&self.lateral, (pose.nod_deg / m).to_radians());
        for k in 0..self.head.len() {
            self.rotate_about_world(self.head[k], &nod, out);
        }

        // Upper arms, then forearms (each aim needs the pose above it), then hands and fingers.
        let mut wrists = [DVec3::ZERO; 2];
        self.fk.pose(&self.skeleton, out);
        for (a, arm_pose) in pose.arms.iter().enumerate() {
            let arm = &self.arms[a];
            let s = self.fk_position(arm.shoulder);
            let target = self.to_file(&arm_pose.wrist, arm.side);
            let (e, w) = self.two_bone(a, &s, &target, arm_pose.swivel_deg);
            wrists[a] = w;
            let current = self.fk_position(arm.elbow);
            self.aim(arm.shoulder, &s, &current, &e, out);
        }
        self.fk.pose(&self.skeleton, out);
        for (a, wrist) in wrists.iter().enumerate() {
            let arm = &self.arms[a];
            let e = self.fk_position(arm.elbow);
            let current = self.fk_position(arm.wrist);
            self.aim(arm.elbow, &e, &current, wrist, out);
        }
        self.fk.pose(&self.skeleton, out);
        let rotations = self.fk.rotations();
        let positions = |j: usize| self.fk_position(j);
        for (a, arm_pose) in pose.arms.iter().enumerate() {
            let arm = &self.arms[a];
            let fore = unit(&sub(&positions(arm.wrist), &positions(arm.elbow)));
            let align = rotation_between(&arm.fore_bind, &fore);
            let palm_now = apply(&align, &arm.palm_bind);
            let (s, c) = arm_pose.palm_deg.to_radians().sin_cos();
            let wanted = add(&scale(&self.up, -c), &scale(&self.lateral, -arm.side * s));
            let twist = signed_angle_about(
                &fore,
                &palm_now,
                &palm_target(&wanted, &fore, &self.forward),
            );
            let hand = mul(&mul(&rotation_about(&fore, twist), &align), &arm.hand_bind);
            let parent = self.skeleton.joints()[arm.wrist]
                .parent
                .expect("a wrist has a parent");
            let local = mul(&transpose(&rotations[parent]), &hand);
            set_rotation(&self.skeleton, arm.wrist, &local, out);
            for &(j, axis, full_deg, index) in &arm.fingers {
                let closed = 1.0 - arm_pose.opening.clamp(0.0, 1.0);
                let closed = if index {
                    closed * (1.0 - arm_pose.point.clamp(0.0, 1.0))
                } else {
                    closed
                };
                let curl = rotation_about(&axis, (closed * full_deg).to_radians());
                set_rotation(&self.skeleton, j, &mul(&self.bind_local[j], &curl), out);
            }
        }
    }

    /// Position of node `j` from the last forward-kinematics pass.
    fn fk_position(&self, j: usize) -> Vec3 {
        self.fk.positions()[j]
    }

    /// Elbow and (reachable) wrist in file coordinates for the arm `a` with its shoulder at `s`
    /// reaching for `target` at swivel `swivel_deg`.
    fn two_bone(&self, a: usize, s: &Vec3, target: &Vec3, swivel_deg: f64) -> (Vec3, Vec3) {
        let arm = &self.arms[a];
        let (l1, l2) = (arm.upper, arm.fore);
        let to = sub(target, s);
        let reach = norm(&to);
        let lo = (l1 - l2).abs() + 0.05 * (l1 + l2);
        let hi = 0.97 * (l1 + l2);
        let d = reach.clamp(lo, hi);
        let axis = if reach > 1e-9 {
            scale(&to, 1.0 / reach)
        } else {
            self.forward
        };
        let w = add(s, &scale(&axis, d));
        let (c, r) = elbow_circle(l1, l2, d);
        // φ = 0: the down direction across the arm (as params::swivel measures it); for an arm
        // pointing straight down, backward.
        let down = scale(&self.up, -1.0);
        let flat = sub(&down, &scale(&axis, dot(&down, &axis)));
        let u = if norm(&flat) > 1e-6 {
            unit(&flat)
        } else {
            scale(&self.forward, -1.0)
        };
        let mut v = unit(&cross(&axis, &u));
        if dot(&v, &scale(&self.lateral, arm.side)) < 0.0 {
            v = scale(&v, -1.0);
        }
        let (sp, cp) = swivel_deg.to_radians().sin_cos();
        let e = add(
            &add(s, &scale(&axis, c)),
            &add(&scale(&u, r * cp), &scale(&v, r * sp)),
        );
        (e, w)
    }

    /// Rotates joint `j` so that the bone from `from` toward `current` points at `target`.
    fn aim(&self, j: usize, from: &Vec3, current: &Vec3, target: &Vec3, out: &mut [f64]) {
        let q = rotation_between(&sub(current, from), &sub(target, from));
        let rotations = self.fk.rotations();
        let parent = self.skeleton.joints()[j]
            .parent
            .map_or(DMat3::IDENTITY, |p| rotations[p]);
        let world = rotations[j];
        let local = mul(&transpose(&parent), &mul(&q, &world));
        set_rotation(&self.skeleton, j, &local, out);
    }

    /// Applies the world rotation `q` at joint `j` on top of its bind rotation.
    fn rotate_about_world(&self, j: usize, q: &Mat3, out: &mut [f64]) {
        let parent = self.skeleton.joints()[j]
            .parent
            .map_or(DMat3::IDENTITY, |p| self.bind_world[p]);
        let local = mul(
            &mul(&mul(&transpose(&parent), q), &parent),
            &self.bind_local[j],
        );
        set_rotation(&self.skeleton, j, &local, out);
    }
}

/// Centre distance along the shoulder–wrist axis and radius of the circle the elbow can lie on,
/// for bone lengths `l1`, `l2` and shoulder–wrist distance `d` (law of cosines).
pub fn elbow_circle(l1: f64, l2: f64, d: f64) -> (f64, f64) {
    let cos = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
    (l1 * cos, l1 * (1.0 - cos * cos).sqrt())
}

/// Where the forearm points within this cosine of the asked palm direction (or of its
/// opposite), the palm direction starts to lean toward [`palm_target`]'s fallback.
const PALM_FALLBACK_FROM: f64 = 0.6;
/// How far toward the fallback the palm turns when the forearm points exactly along the asked
/// palm direction (then the fallback alone decides it).
const PALM_FALLBACK_WEIGHT: f64 = 0.5;

/// The direction the palm is turned toward about the forearm `fore`: the asked direction
/// `wanted`, blended with a fallback as the forearm comes to point along it. Across a forearm
/// parallel to `wanted` the asked direction has no length left, and without the blend the hand
/// spun half a turn within two or three frames as the forearm passed by (a forearm across the
/// chest with the palm asked to face the midline). The fallback is to face the body when the
/// forearm points along `wanted` and to face forward when it points against it: every smooth
/// choice leaves some forearm direction undefined (hairy ball), and these two put it where the
/// forearm points backward, into the body, which the arms of a talking gesture do not do.
fn palm_target(wanted: &Vec3, fore: &Vec3, forward: &Vec3) -> Vec3 {
    let along = dot(wanted, fore);
    let x = ((along.abs() - PALM_FALLBACK_FROM) / (1.0 - PALM_FALLBACK_FROM)).clamp(0.0, 1.0);
    let weight = PALM_FALLBACK_WEIGHT * x * x * (3.0 - 2.0 * x);
    add(wanted, &scale(forward, -weight * along.signum()))
}

/// The angle (radians) of the rotation about `axis` taking `from` closest to `to`, both taken
/// across the axis.
fn signed_angle_about(axis: &Vec3, from: &Vec3, to: &Vec3) -> f64 {
    let flat = |v: &Vec3| sub(v, &scale(axis, dot(v, axis)));
    let (a, b) = (flat(from), flat(to));
    if norm(&a) < 1e-9 || norm(&b) < 1e-9 {
        return 0.0;
    }
    dot(&cross(&a, &b), axis).atan2(dot(&a, &b))
}

/// Writes the rotation `local` into joint `j`'s rotation channels (checked to be three).
fn set_rotation(skeleton: &Skeleton, j: usize, local: &Mat3, out: &mut [f64]) {
    let joint = &skeleton.joints()[j];
    let first = skeleton.first_channel(j);
    let mut slots = [(0usize, 0usize); 3];
    let rotations = joint
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_rotation());
    for (slot, (k, c)) in slots.iter_mut().zip(rotations) {
        *slot = (first + k, c.axis());
    }
    let axes = [slots[0].1, slots[1].1, slots[2].1];
    let angles = to_euler(axes, local);
    for ((slot, _), angle) in slots.iter().zip(angles) {
        out[*slot] = angle;
    }
}
