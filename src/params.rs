//! The five expressive parameters of a stroke (`docs/architecture.md` §1; paper §3.3), computed
//! from a [`BodyTrack`] (pelvis-relative positions in metres, Y up).
//!
//! A stroke spans frames `f0..=f1`, dt = frame time. For the active arm — the one whose wrist
//! has the larger path length — with p the wrist position:
//! - `size` = Σ_{i=f0}^{f1−1} |p_{i+1} − p_i| (m); `velocity` = size / ((f1 − f0)·dt) (m/s);
//! - speed samples v_i = |p_{i+1} − p_i| / dt at (i + ½)·dt, unsmoothed; the first major peak is
//!   the first local maximum with v ≥ 0.5·max v, and `acceleration` = (v_peak − v_{f0}) /
//!   (t_peak − t_{f0}) (m/s²), 0 when the peak is the first sample. A local maximum is a sample
//!   above its predecessor (or first) and not below its successor (or last), so a plateau counts
//!   once, at its start, and the global maximum always qualifies;
//! - `swivel`: with shoulder S, elbow E, wrist W, a = (W − S)/|W − S|, e = (E − S) minus its
//!   component along a, d = down minus its component along a, the angle between e and d
//!   (degrees, 0–180) averaged over the stroke's frames; frames with |e| < 1 mm (straight arm) or
//!   an arm pointing straight up or down (d undefined) are skipped; NaN if all are;
//! - `hand_opening`: mean |tip − wrist| over the active hand's fingertips, divided by the same
//!   mean in the rest pose, averaged over the stroke's frames; NaN without fingertips.
//!
//! Unknown parameters are NaN.

use glam::DVec3;

use crate::motion::Hand;
use crate::motion::body::{ArmTrack, BodyTrack};

/// The number of expressive parameters.
pub const PARAMETER_COUNT: usize = 5;

/// The five expressive parameters' names, in the order of every per-parameter array.
pub const PARAMETERS: [&str; PARAMETER_COUNT] =
    ["velocity", "acceleration", "size", "swivel", "hand_opening"];

/// The paper's matching weights, in [`PARAMETERS`] order.
pub const WEIGHTS: [f64; PARAMETER_COUNT] = [0.6, 0.8, 1.1, 1.3, 1.0];

/// One expressive parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// Mean wrist speed over the stroke, m/s.
    Velocity,
    /// Mean acceleration from the stroke start to the first major speed peak, m/s².
    Acceleration,
    /// Wrist path length over the stroke, m.
    Size,
    /// Mean arm swivel angle, degrees.
    Swivel,
    /// Mean fingertip distance from the wrist relative to the rest pose (ratio).
    HandOpening,
}

impl Parameter {
    /// All parameters in table order.
    pub const ALL: [Parameter; PARAMETER_COUNT] = [
        Parameter::Velocity,
        Parameter::Acceleration,
        Parameter::Size,
        Parameter::Swivel,
        Parameter::HandOpening,
    ];

    /// The parameter's name in files and JSON.
    pub fn name(self) -> &'static str {
        PARAMETERS[self.index()]
    }

    /// Position in [`Parameter::ALL`] and in every table column of parameters.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Why a stroke's parameters cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// The frame range is empty or outside the motion.
    #[error("stroke frames {f0}..={f1}: expected at least two frames inside the motion's {frames}")]
    BadRange {
        /// First frame.
        f0: usize,
        /// Last frame.
        f1: usize,
        /// Frames in the motion.
        frames: usize,
    },
}

/// The five parameters of one stroke and its active arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeParams {
    /// Values in [`Parameter::ALL`] order; NaN = unknown.
    pub values: [f64; PARAMETER_COUNT],
    /// The active arm (`Left` or `Right`).
    pub hand: Hand,
}

impl StrokeParams {
    /// The value of `p`.
    pub fn get(&self, p: Parameter) -> f64 {
        self.values[p.index()]
    }
}

/// Path length of `wrist` over frames `f0..=f1`.
pub fn path_length(wrist: &[DVec3], f0: usize, f1: usize) -> f64 {
    wrist[f0..=f1].windows(2).map(|w| w[1].distance(w[0])).sum()
}

/// Speed sample i of `wrist`: |p_{i+1} − p_i| / dt.
fn speed(wrist: &[DVec3], i: usize, dt: f64) -> f64 {
    wrist[i + 1].distance(wrist[i]) / dt
}

/// Index (relative to `f0`) and value of the first major speed peak over `f0..=f1`.
pub fn first_major_peak(wrist: &[DVec3], f0: usize, f1: usize, dt: f64) -> (usize, f64) {
    let n = f1 - f0;
    let v = |k: usize| speed(wrist, f0 + k, dt);
    let vmax = (0..n).map(v).fold(0.0, f64::max);
    let mut prev = f64::NEG_INFINITY;
    for k in 0..n {
        let cur = v(k);
        let next = if k + 1 < n {
            v(k + 1)
        } else {
            f64::NEG_INFINITY
        };
        if cur > prev && cur >= next && cur >= 0.5 * vmax {
            return (k, cur);
        }
        prev = cur;
    }
    // Unreachable for finite speeds (the first occurrence of the maximum qualifies); NaN input
    // lands here and yields an unknown acceleration.
    (0, f64::NAN)
}

/// Mean acceleration from the first speed sample to the first major peak.
pub fn acceleration(wrist: &[DVec3], f0: usize, f1: usize, dt: f64) -> f64 {
    let (k, vpeak) = first_major_peak(wrist, f0, f1, dt);
    if vpeak.is_nan() {
        return f64::NAN;
    }
    if k == 0 {
        return 0.0;
    }
    (vpeak - speed(wrist, f0, dt)) / (k as f64 * dt)
}

/// The swivel angle of one frame in degrees, or `None` when the frame is skipped.
pub fn swivel_angle(s: DVec3, e: DVec3, w: DVec3) -> Option<f64> {
    let sw = w - s;
    let len = sw.length();
    if len < 1e-9 {
        return None;
    }
    let a = sw / len;
    let se = e - s;
    let ev = se - se.dot(a) * a;
    if ev.length() < 1e-3 {
        return None;
    }
    let down = DVec3::NEG_Y;
    let dv = down - down.dot(a) * a;
    if dv.length() < 1e-9 {
        return None;
    }
    Some(ev.cross(dv).length().atan2(ev.dot(dv)).to_degrees())
}

/// Mean swivel angle over frames `f0..=f1`; NaN when every frame is skipped.
pub fn swivel(arm: &ArmTrack, f0: usize, f1: usize) -> f64 {
    let (sum, n) = (f0..=f1)
        .filter_map(|f| swivel_angle(arm.shoulder[f], arm.elbow[f], arm.wrist[f]))
        .fold((0.0, 0usize), |(s, n), a| (s + a, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Mean hand opening over frames `f0..=f1`; NaN without fingertips.
pub fn hand_opening(arm: &ArmTrack, f0: usize, f1: usize) -> f64 {
    let t = arm.tip_count;
    let usable_rest = arm.rest_tip_distance_m > 0.0;
    if t == 0 || !usable_rest {
        return f64::NAN;
    }
    let total: f64 = (f0..=f1)
        .map(|f| {
            let w = arm.wrist[f];
            arm.tips[f * t..(f + 1) * t]
                .iter()
                .map(|p| p.distance(w))
                .sum::<f64>()
                / t as f64
        })
        .sum();
    total / (f1 - f0 + 1) as f64 / arm.rest_tip_distance_m
}

/// The five parameters of the stroke `f0..=f1` of `track`.
///
/// # Errors
/// [`ParamsError::BadRange`] unless `f0 < f1 < track.frames`.
pub fn stroke_params(track: &BodyTrack, f0: usize, f1: usize) -> Result<StrokeParams, ParamsError> {
    if f0 >= f1 || f1 >= track.frames {
        return Err(ParamsError::BadRange {
            f0,
            f1,
            frames: track.frames,
        });
    }
    let dt = 1.0 / track.fps;
    let size_l = path_length(&track.left.wrist, f0, f1);
    let size_r = path_length(&track.right.wrist, f0, f1);
    // Ties go to the right arm, the dominant hand in most recordings.
    let (hand, arm, size) = if size_l > size_r {
        (Hand::Left, &track.left, size_l)
    } else {
        (Hand::Right, &track.right, size_r)
    };
    let mut values = [f64::NAN; PARAMETER_COUNT];
    values[Parameter::Size.index()] = size;
    values[Parameter::Velocity.index()] = size / ((f1 - f0) as f64 * dt);
    values[Parameter::Acceleration.index()] = acceleration(&arm.wrist, f0, f1, dt);
    values[Parameter::Swivel.index()] = swivel(arm, f0, f1);
    values[Parameter::HandOpening.index()] = hand_opening(arm, f0, f1);
    Ok(StrokeParams { values, hand })
}

/// Active-wrist speed samples of a stroke (for the database's v_max).
pub fn stroke_speeds(
    track: &BodyTrack,
    hand: Hand,
    f0: usize,
    f1: usize,
) -> impl Iterator<Item = f64> + '_ {
    let dt = 1.0 / track.fps;
    let w = &track.arm(hand).wrist;
    (f0..f1).map(move |i| speed(w, i, dt))
}

/// The five parameters with unknown ones left out (never `null`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ParameterValues {
    /// Mean wrist speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<f64>,
    /// Acceleration to the first speed peak.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<f64>,
    /// Wrist path length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// Arm swivel angle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub swivel: Option<f64>,
    /// Hand opening relative to rest.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_opening: Option<f64>,
}

impl ParameterValues {
    /// From values in [`PARAMETERS`] order, NaN (or a parameter not in `known`) left out.
    pub fn from_array(values: [f64; 5], known: &[bool; 5]) -> Self {
        let pick = |p: usize| (known[p] && values[p].is_finite()).then_some(values[p]);
        Self {
            velocity: pick(0),
            acceleration: pick(1),
            size: pick(2),
            swivel: pick(3),
            hand_opening: pick(4),
        }
    }

    /// Names of the parameters present, in [`PARAMETERS`] order.
    pub fn names(&self) -> Vec<&'static str> {
        let present = [
            self.velocity.is_some(),
            self.acceleration.is_some(),
            self.size.is_some(),
            self.swivel.is_some(),
            self.hand_opening.is_some(),
        ];
        PARAMETERS
            .iter()
            .zip(present)
            .filter(|(_, p)| *p)
            .map(|(n, _)| *n)
            .collect()
    }
}

impl ParameterValues {
    /// From stored single-precision values in [`Parameter::ALL`] order, NaN left out.
    pub fn from_f32(values: [f32; PARAMETER_COUNT]) -> Self {
        Self::from_array(values.map(f64::from), &[true; PARAMETER_COUNT])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_settings_follow_the_parameters() {
        for (scale, name) in crate::tuning::SCALES.iter().zip(PARAMETERS) {
            assert_eq!(scale.name, format!("scale_{name}"));
        }
    }

    fn arm(frames: usize, wrist: impl Fn(usize) -> [f64; 3]) -> ArmTrack {
        ArmTrack {
            shoulder: vec![DVec3::new(0.2, 0.5, 0.0); frames],
            elbow: vec![DVec3::new(0.2, 0.2, 0.0); frames],
            wrist: (0..frames).map(|f| DVec3::from(wrist(f))).collect(),
            tips: Vec::new(),
            tip_count: 0,
            rest_tip_distance_m: f64::NAN,
        }
    }

    fn track(left: ArmTrack, right: ArmTrack, fps: f64) -> BodyTrack {
        BodyTrack {
            fps,
            frames: left.wrist.len(),
            left,
            right,
        }
    }

    #[test]
    fn a_wrist_moving_in_a_straight_line_at_constant_speed() {
        // 0.5 m/s along X at 30 fps for 31 frames: size 0.5 m over 1 s.
        let r = arm(31, |f| [0.5 * f as f64 / 30.0, 0.0, 0.1]);
        let l = arm(31, |_| [-0.2, 0.0, 0.1]);
        let p = stroke_params(&track(l, r, 30.0), 0, 30).unwrap();
        assert_eq!(p.hand, Hand::Right);
        assert!((p.get(Parameter::Size) - 0.5).abs() < 1e-12);
        assert!((p.get(Parameter::Velocity) - 0.5).abs() < 1e-12);
        assert_eq!(p.get(Parameter::Acceleration), 0.0);
        assert!(p.get(Parameter::HandOpening).is_nan());
    }

    #[test]
    fn a_wrist_accelerating_uniformly_until_its_peak() {
        // x = ½·a·t² with a = 2 m/s² for 1 s, then it stops: the speed peaks at the last
        // moving sample, and the mean acceleration from the first sample to it is a.
        let fps = 100.0;
        let x = |f: usize| {
            let t = (f.min(100)) as f64 / fps;
            t * t
        };
        let r = arm(121, |f| [x(f), 0.0, 0.0]);
        let l = arm(121, |_| [0.0; 3]);
        let p = stroke_params(&track(l, r, fps), 0, 120).unwrap();
        assert!(
            (p.get(Parameter::Acceleration) - 2.0).abs() < 1e-9,
            "{:?}",
            p
        );
        assert!((p.get(Parameter::Size) - 1.0).abs() < 1e-12);
        assert!((p.get(Parameter::Velocity) - 1.0 / 1.2).abs() < 1e-12);
    }

    #[test]
    fn the_first_major_peak_ignores_small_early_bumps() {
        // Speeds 1, 0.2, 3, 10, 4: the bump at 1 is below half the maximum; the peak is 10.
        let speeds = [1.0, 0.2, 3.0, 10.0, 4.0];
        let mut w = vec![[0.0; 3]];
        for s in speeds {
            let last = *w.last().unwrap();
            w.push([last[0] + s, 0.0, 0.0]);
        }
        let w: Vec<DVec3> = w.into_iter().map(DVec3::from).collect();
        assert_eq!(first_major_peak(&w, 0, 5, 1.0), (3, 10.0));
        assert!((acceleration(&w, 0, 5, 1.0) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_active_arm_is_the_one_that_travels_further() {
        let r = arm(11, |f| [0.0, 0.01 * f as f64, 0.0]);
        let l = arm(11, |f| [0.03 * f as f64, 0.0, 0.0]);
        let p = stroke_params(&track(l, r, 10.0), 0, 10).unwrap();
        assert_eq!(p.hand, Hand::Left);
        assert!((p.get(Parameter::Size) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn an_elbow_at_a_known_swivel() {
        // Arm pointing forward (+Z) from the shoulder; the elbow sits off the axis at angle θ from
        // straight down, rotating about the arm axis towards +X.
        let s = DVec3::ZERO;
        let w = DVec3::new(0.0, 0.0, 0.5);
        for deg in [0.0_f64, 30.0, 90.0, 135.0, 180.0] {
            let th = deg.to_radians();
            let e = DVec3::new(0.1 * th.sin(), -0.1 * th.cos(), 0.25);
            let a = swivel_angle(s, e, w).unwrap();
            assert!((a - deg).abs() < 1e-9, "{deg} -> {a}");
        }
    }

    #[test]
    fn a_straight_arm_is_skipped_and_an_all_straight_stroke_is_unknown() {
        assert_eq!(
            swivel_angle(
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, 0.25),
                DVec3::new(0.0, 0.0, 0.5)
            ),
            None
        );
        let mut a = arm(3, |_| [0.0, 0.0, 0.5]);
        a.shoulder = vec![DVec3::ZERO; 3];
        a.elbow = vec![DVec3::new(0.0, 0.0, 0.25); 3];
        assert!(swivel(&a, 0, 2).is_nan());
    }

    #[test]
    fn hand_opening_is_relative_to_the_rest_pose() {
        let mut a = arm(3, |_| [0.0; 3]);
        a.tip_count = 2;
        a.rest_tip_distance_m = 0.1;
        a.tips = [DVec3::new(0.15, 0.0, 0.0), DVec3::new(0.0, 0.15, 0.0)].repeat(3);
        assert!((hand_opening(&a, 0, 2) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn an_empty_or_out_of_range_stroke_is_refused() {
        let t = track(arm(5, |_| [0.0; 3]), arm(5, |_| [0.0; 3]), 30.0);
        assert!(stroke_params(&t, 2, 2).is_err());
        assert!(stroke_params(&t, 0, 5).is_err());
    }
}
