//! Synthesis (paper §3.3, Fig. 2): placed strokes → one continuous animation on the audio's
//! time base (`docs/architecture.md` §1 "Synthesis").
//!
//! The arm chains come from the matched strokes, joined by splines: a **preparation** from the
//! rest pose (or, when the gap is too short for a retraction and a preparation, a direct
//! **transition** from the previous stroke's last pose) and a **retraction** back to rest when
//! there is time. Every other joint holds the rest pose plus a small, low-frequency idle sway
//! (seeded, deterministic). Rotations are local joint quaternions; splines are cubic Hermite
//! curves in the tangent space of the target pose, with end velocities taken from the strokes,
//! so that pose and angular velocity are continuous at every phase boundary.

use glam::{DMat3, DQuat, DVec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::db::{DbError, GestureDb, Metadata};
use crate::matching::{self, PlannedStroke, Table};
use crate::motion::euler::{euler_order, joint_quat, to_euler};
use crate::motion::{Motion, MotionError};
use crate::timing::Interval;

/// Where a preparation starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PreparationFrom {
    /// The rest pose.
    Rest,
    /// The previous stroke's end pose (the previous gesture then has no retraction).
    Previous,
}

/// Synthesis failed on a database the engine accepted: a bug or a damaged file, never the
/// request's fault.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A chosen stroke's stored motion cannot be read.
    #[error("gesture {gesture}: its stored motion cannot be read")]
    StoredMotion {
        /// The stroke.
        gesture: u32,
        /// Why.
        #[source]
        source: DbError,
    },
    /// The synthesised channel values do not fit the skeleton.
    #[error("the synthesised frames do not fit the skeleton")]
    Motion(#[source] MotionError),
}

/// A retraction with less time than this before the audio ends is not started: the arm holds.
const MIN_RETRACTION_S: f64 = 0.15;

/// Longest still hold after a stroke when the hands go on to the next stroke without a rest
/// (Kendon's post-stroke hold); the rest of the gap is a slow transition.
pub const MAX_HOLD_S: f64 = 0.3;

/// Least time the hands spend at rest between two gesture units, s: strokes closer than a
/// retraction, this and a preparation stay in one unit.
pub const MIN_REST_S: f64 = 0.6;

/// What phase planning needs to know about one placed stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeTiming {
    /// Where the stroke sits on the audio time base.
    pub stroke: Interval,
    /// Distance from the rest pose to the stroke's first pose, m (the farther-moving wrist).
    pub from_rest_m: f64,
    /// Distance from the stroke's last pose back to rest, m (the farther-moving wrist).
    pub to_rest_m: f64,
    /// Distance from the previous stroke's last pose to this one's first, m (the farther-moving
    /// wrist; unused for the first stroke).
    pub from_previous_m: f64,
    /// The stroke's mean wrist speed, m/s.
    pub speed_m_s: f64,
}

/// The movement phases around one stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phases {
    /// The preparation before the stroke (for a transition: the movement after the hold).
    pub preparation: Interval,
    /// Where the preparation starts from.
    pub from: PreparationFrom,
    /// The stroke itself.
    pub stroke: Interval,
    /// The retraction after it, when there is one (it may run past the audio's end).
    pub retraction: Option<Interval>,
}

/// Preparations, transitions and retractions for strokes in time order (non-overlapping), each
/// an [`matching::unhurried_s`] movement: no faster than the stroke it leads to or comes from,
/// nor than the cap. Strokes with room for a retraction, [`MIN_REST_S`] at rest and a
/// preparation are separate gesture units; closer ones share one — the hands hold the last
/// pose (at most [`MAX_HOLD_S`]) and move on to the next stroke without going to rest. The
/// first preparation starts at 0 s at the earliest (`matching::plan` only places a first stroke
/// that leaves it its time), so the animation opens at rest.
pub fn plan_phases(strokes: &[StrokeTiming], audio_duration_s: f64) -> Vec<Phases> {
    let before = |s: &StrokeTiming, seconds: f64, earliest: f64| Interval {
        start_s: (s.stroke.start_s - seconds).max(earliest),
        end_s: s.stroke.start_s,
    };
    let mut phases: Vec<Phases> = Vec::with_capacity(strokes.len());
    for (i, s) in strokes.iter().enumerate() {
        let prepare_s = matching::unhurried_s(s.from_rest_m, s.speed_m_s);
        let (preparation, from) = match i.checked_sub(1).map(|j| (j, &strokes[j])) {
            None => (before(s, prepare_s, 0.0), PreparationFrom::Rest),
            Some((j, previous)) => {
                let gap = s.stroke.start_s - previous.stroke.end_s;
                let retract_s = matching::unhurried_s(previous.to_rest_m, previous.speed_m_s);
                if gap >= retract_s + MIN_REST_S + prepare_s {
                    phases[j].retraction = Some(Interval {
                        start_s: previous.stroke.end_s,
                        end_s: previous.stroke.end_s + retract_s,
                    });
                    (
                        before(s, prepare_s, previous.stroke.end_s),
                        PreparationFrom::Rest,
                    )
                } else {
                    let transition_s = matching::unhurried_s(
                        s.from_previous_m,
                        previous.speed_m_s.min(s.speed_m_s),
                    )
                    .max(gap - MAX_HOLD_S);
                    (
                        before(s, transition_s, previous.stroke.end_s),
                        PreparationFrom::Previous,
                    )
                }
            }
        };
        phases.push(Phases {
            preparation,
            from,
            stroke: s.stroke,
            retraction: None,
        });
    }
    if let (Some(last), Some(s)) = (phases.last_mut(), strokes.last()) {
        // The last retraction keeps its pace; the animation may end before it does.
        if audio_duration_s - s.stroke.end_s >= MIN_RETRACTION_S {
            last.retraction = Some(Interval {
                start_s: s.stroke.end_s,
                end_s: s.stroke.end_s + matching::unhurried_s(s.to_rest_m, s.speed_m_s),
            });
        }
    }
    phases
}

/// One stroke's arm-chain motion: local rotations of the animated joints, frame by frame at
/// `fps`, covering exactly the stroke.
#[derive(Debug, Clone, PartialEq)]
pub struct StrokeMotion {
    /// Source frame rate.
    pub fps: f64,
    /// `frames[k][j]`: rotation of animated joint j at source frame k (at least one frame).
    pub frames: Vec<Vec<DQuat>>,
}

impl StrokeMotion {
    fn duration_s(&self) -> f64 {
        (self.frames.len().saturating_sub(1)) as f64 / self.fps
    }

    /// The pose at `t` seconds into the stroke (slerp between source frames, held at the ends).
    fn pose_at(&self, t: f64, j: usize) -> DQuat {
        let last = self.frames.len() - 1;
        let x = (t * self.fps).clamp(0.0, last as f64);
        let k = (x.floor() as usize).min(last);
        let u = x - k as f64;
        if k == last || u == 0.0 {
            self.frames[k][j]
        } else {
            self.frames[k][j].slerp(self.frames[k + 1][j], u)
        }
    }

    /// Angular velocity (rad/s, local tangent) at the first or last frame, by one-sided
    /// differences; 0 for a one-frame stroke.
    fn end_velocity(&self, j: usize, at_start: bool) -> DVec3 {
        let n = self.frames.len();
        if n < 2 {
            return DVec3::ZERO;
        }
        let (a, b) = if at_start {
            (self.frames[0][j], self.frames[1][j])
        } else {
            (self.frames[n - 2][j], self.frames[n - 1][j])
        };
        log(a.inverse() * same_hemisphere(b, a)) * self.fps
    }
}

/// Settings of the idle sway of the non-arm joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sway {
    /// Peak angle per swaying joint, degrees.
    pub amplitude_deg: f64,
    /// Seed of the phases and frequencies.
    pub seed: u64,
}

impl Default for Sway {
    fn default() -> Self {
        Self {
            amplitude_deg: 1.2,
            seed: 0,
        }
    }
}

/// The joints of the skeleton as synthesis sees them.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Rest-pose local rotation of every joint.
    pub rest: Vec<DQuat>,
    /// The joints the strokes animate (arm chains), as indices into `rest`; a [`StrokeMotion`]'s
    /// joint j is `arm_joints[j]`.
    pub arm_joints: Vec<usize>,
    /// Torso and head joints that sway at idle.
    pub sway_joints: Vec<usize>,
}

/// Synthesis planned once for a gesture database: its rig, and the Euler order each joint's
/// rotation goes back into.
#[derive(Debug, Clone, PartialEq)]
pub struct Animator {
    rig: Rig,
    /// Rotation channel axes of every node with three of them (none for end sites and joints
    /// with fewer).
    euler_orders: Vec<Option<[usize; 3]>>,
}

impl Animator {
    /// The rig of a stored skeleton: rest rotations, the arm chains (from the clavicle or
    /// shoulder down), and the torso/head joints that sway.
    ///
    /// # Errors
    /// What the database lacks for animation (a rest pose that fits, rotating arm joints).
    pub fn new(meta: &Metadata) -> Result<Self, String> {
        let skeleton = &meta.skeleton;
        let joints = skeleton.joints();
        let rest_values = &meta.rest_pose.values;
        if rest_values.len() != skeleton.channel_count() {
            return Err(format!(
                "the rest pose has {} values for {} channels",
                rest_values.len(),
                skeleton.channel_count()
            ));
        }
        let rest: Vec<DQuat> = (0..joints.len())
            .map(|j| {
                let values = skeleton.frame_values(j, rest_values).iter().copied();
                joint_quat(&joints[j].channels, values)
            })
            .collect();
        let euler_orders: Vec<Option<[usize; 3]>> =
            joints.iter().map(|j| euler_order(&j.channels)).collect();
        let is_below = |mut j: usize, top: usize| loop {
            if j == top {
                return true;
            }
            match joints[j].parent {
                Some(p) => j = p,
                None => return false,
            }
        };
        let tops: Vec<usize> = [&meta.roles.left, &meta.roles.right]
            .iter()
            .map(|arm| arm.clavicle.unwrap_or(arm.shoulder))
            .collect();
        let arm_joints: Vec<usize> = (0..joints.len())
            .filter(|&j| !joints[j].end_site && euler_orders[j].is_some())
            .filter(|&j| tops.iter().any(|&t| is_below(j, t)))
            .collect();
        if arm_joints.is_empty() {
            return Err("no rotating arm joints below the clavicles/shoulders".to_owned());
        }
        let sway_joints: Vec<usize> = (1..joints.len())
            .filter(|&j| {
                !joints[j].end_site && euler_orders[j].is_some() && !arm_joints.contains(&j)
            })
            .filter(|&j| {
                let name = joints[j].name.to_ascii_lowercase();
                ["spine", "chest", "neck", "head"]
                    .iter()
                    .any(|k| name.contains(k))
            })
            .collect();
        Ok(Self {
            rig: Rig {
                rest,
                arm_joints,
                sway_joints,
            },
            euler_orders,
        })
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The phases of the planned strokes and the whole animation, `duration_s` long at `fps`
    /// (frame k at k / fps), its idle sway seeded with `seed`.
    ///
    /// # Errors
    /// [`SynthError`] when the database's stored motion is damaged.
    pub fn animate<D: AsRef<[u8]>>(
        &self,
        db: &GestureDb<D>,
        table: &Table<'_>,
        strokes: &[PlannedStroke],
        duration_s: f64,
        fps: f64,
        seed: u64,
    ) -> Result<(Vec<Phases>, Motion), SynthError> {
        let rest = &table.rest_wrists_m;
        let timings: Vec<StrokeTiming> = strokes
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let [start, end] = &table.wrists_m[c.gesture as usize];
                let previous_end = i
                    .checked_sub(1)
                    .map_or(rest, |p| &table.wrists_m[strokes[p].gesture as usize][1]);
                StrokeTiming {
                    stroke: c.stroke,
                    from_rest_m: matching::farthest_wrist_m(rest, start),
                    to_rest_m: matching::farthest_wrist_m(end, rest),
                    from_previous_m: matching::farthest_wrist_m(previous_end, start),
                    speed_m_s: f64::from(table.speed_m_s[c.gesture as usize]),
                }
            })
            .collect();
        let phases = plan_phases(&timings, duration_s);
        let motions: Vec<StrokeMotion> = strokes
            .iter()
            .map(|c| self.stroke_motion(db, c.gesture))
            .collect::<Result<_, _>>()?;
        let frames = ((duration_s * fps).round() as usize).max(1);
        let sway = Sway {
            seed,
            ..Sway::default()
        };
        let poses = synthesize(&self.rig, &motions, &phases, fps, frames, &sway);
        Ok((phases, self.to_motion(db, &poses, fps)?))
    }

    /// A stroke's animated joints as quaternions, stroke frames only.
    fn stroke_motion<D: AsRef<[u8]>>(
        &self,
        db: &GestureDb<D>,
        gesture: u32,
    ) -> Result<StrokeMotion, SynthError> {
        let stored = db
            .stroke_motion(gesture as usize)
            .map_err(|source| SynthError::StoredMotion { gesture, source })?;
        let skeleton = db.skeleton();
        let frames = (stored.lead..stored.frames() - stored.trail)
            .map(|f| {
                let values = stored.frame(f);
                self.rig
                    .arm_joints
                    .iter()
                    .map(|&j| {
                        let values = skeleton
                            .frame_values(j, values)
                            .iter()
                            .map(|&v| f64::from(v));
                        joint_quat(&skeleton.joints()[j].channels, values)
                    })
                    .collect()
            })
            .collect();
        Ok(StrokeMotion {
            fps: db.meta().fps,
            frames,
        })
    }

    /// Channel values from per-joint rotations; positions from the rest pose.
    fn to_motion<D: AsRef<[u8]>>(
        &self,
        db: &GestureDb<D>,
        poses: &[DQuat],
        fps: f64,
    ) -> Result<Motion, SynthError> {
        let skeleton = db.skeleton();
        let rest = &db.meta().rest_pose.values;
        let channels = skeleton.channel_count();
        let joints = self.rig.rest.len();
        let mut values = Vec::with_capacity(poses.len() / joints * channels);
        for pose in poses.chunks_exact(joints) {
            let start = values.len();
            values.extend_from_slice(rest);
            let frame = &mut values[start..start + channels];
            for (j, order) in self.euler_orders.iter().enumerate() {
                let Some(order) = *order else { continue };
                let euler = to_euler(order, &DMat3::from_quat(pose[j]));
                let joint = &skeleton.joints()[j];
                let first = skeleton.first_channel(j);
                let rotations = joint
                    .channels
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.is_rotation());
                for ((c, _), angle) in rotations.zip(euler) {
                    frame[first + c] = angle;
                }
            }
        }
        Motion::new(skeleton.clone(), 1.0 / fps, values).map_err(SynthError::Motion)
    }
}

/// Renders `frames` output frames at `fps` (frame k at k / fps), frame-major:
/// `out[k · joints + joint]` with `joints = rig.rest.len()`.
///
/// # Panics
/// If `strokes` and `phases` differ in length or a stroke has no frames (contract violations).
pub fn synthesize(
    rig: &Rig,
    strokes: &[StrokeMotion],
    phases: &[Phases],
    fps: f64,
    frames: usize,
    sway: &Sway,
) -> Vec<DQuat> {
    let mut out = vec![DQuat::IDENTITY; frames * rig.rest.len()];
    synthesize_into(rig, strokes, phases, fps, sway, &mut out);
    out
}

/// [`synthesize`] into a caller-provided buffer of whole frames (no allocation per frame).
///
/// # Panics
/// As [`synthesize`], and if `out` does not hold whole frames.
pub fn synthesize_into(
    rig: &Rig,
    strokes: &[StrokeMotion],
    phases: &[Phases],
    fps: f64,
    sway: &Sway,
    out: &mut [DQuat],
) {
    assert_eq!(strokes.len(), phases.len(), "one phase plan per stroke");
    assert!(
        strokes.iter().all(|s| !s.frames.is_empty()),
        "strokes have frames"
    );
    let joints = rig.rest.len();
    assert!(
        joints > 0 && out.len().is_multiple_of(joints),
        "whole frames"
    );
    let oscillators = sway_oscillators(rig.sway_joints.len(), sway);
    let angle = sway.amplitude_deg.to_radians();
    let mut cursor = 0usize;
    for (k, pose) in out.chunks_exact_mut(joints).enumerate() {
        let t = k as f64 / fps;
        pose.copy_from_slice(&rig.rest);
        for (s, &joint) in rig.sway_joints.iter().enumerate() {
            let [(fa, pa), (fb, pb)] = oscillators[s];
            let axis = DVec3::new(
                angle * (std::f64::consts::TAU * fa * t + pa).sin(),
                0.5 * angle * (std::f64::consts::TAU * fb * t + pb).sin(),
                0.7 * angle * (std::f64::consts::TAU * fb * t + pa).cos(),
            );
            pose[joint] = rig.rest[joint] * DQuat::from_scaled_axis(axis);
        }
        while cursor < phases.len() && span_end(phases, cursor) < t {
            cursor += 1;
        }
        // The active gesture is the one whose span (preparation, or the hold before a
        // transition, to retraction) holds t; between gesture units the arms rest.
        if let Some(g) = (cursor..phases.len())
            .find(|&g| span_start(phases, g) <= t)
            .filter(|&g| t <= span_end(phases, g))
        {
            arm_pose(rig, strokes, phases, g, t, pose);
        }
    }
}

/// Where gesture `g` hands the arms back: the end of its retraction; without one, the end of
/// its stroke when the next gesture goes on from there, and never for the last gesture (the
/// audio ends too soon for a retraction: the arms hold its last pose).
fn span_end(phases: &[Phases], g: usize) -> f64 {
    match phases[g].retraction {
        Some(r) => r.end_s,
        None if g + 1 == phases.len() => f64::INFINITY,
        None => phases[g].stroke.end_s,
    }
}

/// Where gesture `g` takes over the arms: its preparation, or — for a transition — the end of
/// the previous stroke, the hold between them included.
fn span_start(phases: &[Phases], g: usize) -> f64 {
    match phases[g].from {
        PreparationFrom::Previous if g > 0 => phases[g - 1].stroke.end_s,
        _ => phases[g].preparation.start_s,
    }
}

/// The arm joints of `pose` during gesture `g` at time `t`.
fn arm_pose(
    rig: &Rig,
    strokes: &[StrokeMotion],
    phases: &[Phases],
    g: usize,
    t: f64,
    pose: &mut [DQuat],
) {
    let phase = &phases[g];
    let stroke = &strokes[g];
    for (j, &joint) in rig.arm_joints.iter().enumerate() {
        let rest = rig.rest[joint];
        pose[joint] = if t < phase.stroke.start_s {
            let (from, from_velocity) = match phase.from {
                PreparationFrom::Rest => (rest, DVec3::ZERO),
                PreparationFrom::Previous => {
                    let previous = &strokes[g - 1];
                    let last = previous.pose_at(previous.duration_s(), j);
                    // Straight on from the stroke, or from stillness after a hold.
                    if phase.preparation.start_s > phases[g - 1].stroke.end_s {
                        (last, DVec3::ZERO)
                    } else {
                        (last, previous.end_velocity(j, false))
                    }
                }
            };
            hermite(
                from,
                from_velocity,
                stroke.frames[0][j],
                stroke.end_velocity(j, true),
                phase.preparation,
                t,
            )
        } else if t <= phase.stroke.end_s {
            stroke.pose_at(t - phase.stroke.start_s, j)
        } else if let Some(retraction) = phase.retraction {
            hermite(
                stroke.pose_at(stroke.duration_s(), j),
                stroke.end_velocity(j, false),
                rest,
                DVec3::ZERO,
                retraction,
                t,
            )
        } else {
            // No retraction: hold the last pose until the next gesture takes over.
            stroke.pose_at(stroke.duration_s(), j)
        };
    }
}

/// Cubic Hermite from (`a`, angular velocity `va`) at `span.start_s` to (`b`, `vb`) at
/// `span.end_s`, in the tangent space at `b`: q(u) = b · exp(r(u)), r(0) = log(b⁻¹a), r(1) = 0.
fn hermite(a: DQuat, va: DVec3, b: DQuat, vb: DVec3, span: Interval, t: f64) -> DQuat {
    let length = span.duration_s();
    if length <= 0.0 {
        return b;
    }
    let u = ((t - span.start_s) / length).clamp(0.0, 1.0);
    let r0 = log(b.inverse() * same_hemisphere(a, b));
    let (u2, u3) = (u * u, u * u * u);
    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
    let h10 = u3 - 2.0 * u2 + u;
    let h11 = u3 - u2;
    let r = r0 * h00 + va * (length * h10) + vb * (length * h11);
    (b * DQuat::from_scaled_axis(r)).normalize()
}

/// `q` or `−q`, whichever is on `reference`'s side (the shorter way round).
fn same_hemisphere(q: DQuat, reference: DQuat) -> DQuat {
    if q.dot(reference) < 0.0 { -q } else { q }
}

/// The rotation vector (axis × angle) of a unit quaternion.
fn log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.to_scaled_axis()
}

/// Two (frequency Hz, phase rad) pairs per swaying joint: slow (0.1–0.35 Hz), seeded.
fn sway_oscillators(joints: usize, sway: &Sway) -> Vec<[(f64, f64); 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(sway.seed);
    (0..joints)
        .map(|_| {
            std::array::from_fn(|_| {
                (
                    0.1 + 0.25 * rng.random::<f64>(),
                    std::f64::consts::TAU * rng.random::<f64>(),
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(start: f64, end: f64) -> StrokeTiming {
        StrokeTiming {
            stroke: Interval {
                start_s: start,
                end_s: end,
            },
            from_rest_m: 0.3,
            to_rest_m: 0.3,
            from_previous_m: 0.3,
            speed_m_s: 0.6,
        }
    }

    #[test]
    fn a_short_gap_becomes_a_transition_and_a_long_one_a_retraction_and_preparation() {
        let phases = plan_phases(&[timing(1.0, 1.6), timing(1.9, 2.5), timing(5.0, 5.6)], 8.0);
        assert_eq!(phases[0].from, PreparationFrom::Rest);
        assert!((phases[0].preparation.start_s - 0.5).abs() < 1e-12);
        // 0.3 s gap < 0.5 + 0.6 + 0.5: a direct transition, the first stroke has no retraction.
        assert_eq!(phases[1].from, PreparationFrom::Previous);
        assert_eq!(phases[0].retraction, None);
        assert_eq!(phases[1].preparation.start_s, 1.6);
        // 2.5 s gap: retraction, rest, preparation.
        assert_eq!(phases[2].from, PreparationFrom::Rest);
        assert!(phases[1].retraction.is_some());
        assert!(phases[2].retraction.is_some());
        for p in &phases {
            assert!(p.preparation.end_s == p.stroke.start_s);
        }
    }

    #[test]
    fn the_last_retraction_keeps_its_pace_past_the_audio_end_or_is_dropped() {
        let phases = plan_phases(&[timing(1.0, 1.6)], 1.9);
        assert!((phases[0].retraction.unwrap().end_s - 2.1).abs() < 1e-12);
        let phases = plan_phases(&[timing(1.0, 1.6)], 1.65);
        assert_eq!(phases[0].retraction, None);
    }

    #[test]
    fn close_strokes_share_a_unit_with_a_short_hold_and_nothing_hurries() {
        // 1.0 s apart: too close for retraction + rest + preparation (1.6 s), so the hands hold
        // 0.3 s and take the other 0.7 s to the next stroke.
        let phases = plan_phases(&[timing(1.0, 1.6), timing(2.6, 3.0)], 8.0);
        assert_eq!(phases[1].from, PreparationFrom::Previous);
        assert_eq!(phases[0].retraction, None);
        assert!((phases[1].preparation.start_s - (1.6 + MAX_HOLD_S)).abs() < 1e-12);
        // A slow stroke gets a slow preparation and retraction (0.3 m at 0.2 m/s), and the first
        // preparation never starts before the audio.
        let slow = StrokeTiming {
            speed_m_s: 0.2,
            ..timing(1.0, 1.6)
        };
        let phases = plan_phases(&[slow], 8.0);
        assert_eq!(phases[0].preparation.start_s, 0.0);
        let r = phases[0].retraction.unwrap();
        assert!((r.duration_s() - 1.5).abs() < 1e-12);
    }

    /// A one-joint rig whose stroke swings about Z at a constant angular velocity.
    fn swing(start_deg: f64, deg_per_s: f64, seconds: f64, fps: f64) -> StrokeMotion {
        let n = (seconds * fps).round() as usize + 1;
        StrokeMotion {
            fps,
            frames: (0..n)
                .map(|k| {
                    let angle = (start_deg + deg_per_s * k as f64 / fps).to_radians();
                    vec![DQuat::from_rotation_z(angle)]
                })
                .collect(),
        }
    }

    fn angle_z(q: DQuat) -> f64 {
        let q = if q.w < 0.0 { -q } else { q };
        q.to_scaled_axis().z.to_degrees()
    }

    #[test]
    fn pose_and_velocity_are_continuous_at_every_boundary() {
        let rig = Rig {
            rest: vec![DQuat::IDENTITY],
            arm_joints: vec![0],
            sway_joints: vec![],
        };
        // A transition that reverses direction, then a retraction.
        let strokes = vec![swing(40.0, 60.0, 0.6, 30.0), swing(60.0, -90.0, 0.5, 30.0)];
        let phases = plan_phases(
            &[
                StrokeTiming {
                    speed_m_s: 0.8,
                    ..timing(1.0, 1.6)
                },
                StrokeTiming {
                    speed_m_s: 0.8,
                    ..timing(1.9, 2.4)
                },
            ],
            4.0,
        );
        assert_eq!(phases[1].from, PreparationFrom::Previous);
        // At a high frame rate a smooth curve changes velocity little per frame, while a kink
        // (a velocity jump at a boundary) shows in full, whatever the rate.
        let fps = 480.0;
        let frames = synthesize(&rig, &strokes, &phases, fps, 1920, &Sway::default());
        let angles: Vec<f64> = frames.iter().map(|&q| angle_z(q)).collect();
        let velocity: Vec<f64> = angles.windows(2).map(|w| (w[1] - w[0]) * fps).collect();
        let max_speed = velocity.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max_speed < 600.0, "peak speed {max_speed}°/s");
        let max_velocity_step = velocity
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            max_velocity_step < 25.0,
            "a velocity jump of {max_velocity_step}°/s between frames"
        );
        // At rest before the first preparation and after the last retraction.
        assert!(angles[0].abs() < 1e-9);
        assert!(angles[1919].abs() < 1e-9);
        // Inside a stroke the source motion plays unchanged.
        let k = (1.3 * fps) as usize;
        assert!((angles[k] - (40.0 + 60.0 * 0.3)).abs() < 1e-6);
    }

    #[test]
    fn without_time_to_retract_the_arms_hold_the_last_pose_to_the_end() {
        let rig = Rig {
            rest: vec![DQuat::IDENTITY],
            arm_joints: vec![0],
            sway_joints: vec![],
        };
        let phases = plan_phases(&[timing(1.0, 1.6)], 1.7);
        assert_eq!(phases[0].retraction, None);
        let strokes = vec![swing(40.0, 60.0, 0.6, 30.0)];
        let frames = synthesize(&rig, &strokes, &phases, 30.0, 51, &Sway::default());
        for q in &frames[48..] {
            assert!((angle_z(*q) - 76.0).abs() < 1e-6, "{}", angle_z(*q));
        }
    }

    #[test]
    fn idle_sway_is_small_slow_and_reproducible() {
        let rig = Rig {
            rest: vec![DQuat::IDENTITY, DQuat::IDENTITY],
            arm_joints: vec![],
            sway_joints: vec![1],
        };
        let a = synthesize(&rig, &[], &[], 30.0, 300, &Sway::default());
        let b = synthesize(&rig, &[], &[], 30.0, 300, &Sway::default());
        assert_eq!(a, b);
        let c = synthesize(
            &rig,
            &[],
            &[],
            30.0,
            300,
            &Sway {
                seed: 7,
                ..Sway::default()
            },
        );
        assert_ne!(a, c);
        for frame in a.chunks_exact(2) {
            assert_eq!(frame[0], DQuat::IDENTITY);
            assert!(frame[1].angle_between(DQuat::IDENTITY).to_degrees() < 2.5);
        }
    }
}
