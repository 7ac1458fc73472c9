//! The motion statistics of issue 14's "must show", from an [`Animation`] and its [`Strokes`]:
//! everything pelvis-relative (the body frame), so stepping and swaying do not count.
//!
//! - a hand above the head: either wrist higher than the top of the head
//!   ([`Animation::head_top`]); above a shoulder: either wrist higher than its own shoulder
//!   joint (the upper-arm joint, S of the swivel definition) — percent of frames;
//! - wrist speed: |p(k+1) − p(k)| · fps of each wrist, both wrists pooled, no smoothing (the
//!   speed samples of `docs/architecture.md` §1); its 95th percentile (the §1 quantile rule) and
//!   maximum, and a histogram in 0.01 m/s bins so that runs over several files can pool frames;
//! - from the strokes: the share of each `hand` value, gestures per second (over the audio's
//!   duration when the Schedule gives it, else the animation's), percent unique strokes (distinct
//!   gesture ids), overlaps (a gesture whose first phase starts before the previous one's last
//!   phase ends), and the mean |predicted − matched| over every gesture's known parameters (the
//!   Schedule's `database.parameters`; a parameter missing on either side is left out).

use std::collections::BTreeSet;

use serde::Serialize;

use super::{Animation, Strokes};
use crate::motion::Hand;

/// Width of a wrist-speed histogram bin, m/s.
pub const SPEED_BIN_M_S: f64 = 0.01;

/// Frames where a condition held.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameShare {
    /// How many frames.
    pub frames: usize,
    /// As a percentage of all frames.
    pub percent: f64,
}

/// Pelvis-relative wrist speeds, both wrists pooled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WristSpeed {
    /// Speed samples (frames − 1 per wrist).
    pub samples: usize,
    /// 95th percentile, m/s.
    pub p95_m_s: f64,
    /// Maximum, m/s.
    pub max_m_s: f64,
    /// Width of a histogram bin, m/s ([`SPEED_BIN_M_S`]).
    pub histogram_bin_m_s: f64,
    /// Samples per bin: bin i holds speeds in [i, i + 1) × the bin width.
    pub histogram: Vec<u32>,
}

/// How many strokes each `hand` value has, and their share.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandShare {
    /// `left`, `right` or `both`.
    pub hand: Hand,
    /// Strokes with that hand.
    pub strokes: usize,
    /// Their fraction of all strokes (0–1).
    pub fraction: f64,
}

/// What the strokes say.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrokeStats {
    /// `schedule` or `segment` (found by the segmenter: no ids, predictions or phases).
    pub from: &'static str,
    /// Number of strokes.
    pub count: usize,
    /// Strokes per second of the recording.
    pub gestures_per_s: f64,
    /// Share of each hand value, in the order left, right, both.
    pub hands: Vec<HandShare>,
    /// Percent of strokes whose gesture id no earlier stroke used (Schedule only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unique_percent: Option<f64>,
    /// Gestures whose first phase starts before the previous gesture's last phase ends.
    pub overlaps: usize,
    /// Mean |predicted − matched| over the known parameters of every gesture (Schedule only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_abs_parameter_error: Option<f64>,
    /// How many (gesture, parameter) pairs that mean is over.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parameter_pairs: Option<usize>,
}

/// Every statistic of one animation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionStats {
    /// Frames of the animation.
    pub frames: usize,
    /// Its frame rate.
    pub fps: f64,
    /// The duration the pace is measured over, s.
    pub duration_s: f64,
    /// Frames with a wrist above the top of the head.
    pub hand_above_head: FrameShare,
    /// Frames with a wrist above its own shoulder.
    pub hand_above_shoulder: FrameShare,
    /// Wrist speeds.
    pub wrist_speed: WristSpeed,
    /// The strokes.
    pub strokes: StrokeStats,
}

impl MotionStats {
    /// Measures `animation` and its `strokes`.
    pub fn measure(animation: &Animation, strokes: &Strokes) -> Self {
        let roles = animation.roles();
        let head = animation.head_top();
        let frames = animation.frames();
        let (mut above_head, mut above_shoulder) = (0, 0);
        for f in 0..frames {
            let pose = animation.pose(f);
            let arms = [&roles.left, &roles.right];
            if arms.iter().any(|a| pose[a.wrist].y > pose[head].y) {
                above_head += 1;
            }
            if arms.iter().any(|a| pose[a.wrist].y > pose[a.shoulder].y) {
                above_shoulder += 1;
            }
        }
        let share = |n: usize| FrameShare {
            frames: n,
            percent: 100.0 * n as f64 / frames as f64,
        };
        let duration_s = strokes
            .schedule
            .as_ref()
            .and_then(|s| s.audio.as_ref())
            .map_or(frames as f64 / animation.fps(), |a| a.duration_s);
        Self {
            frames,
            fps: animation.fps(),
            duration_s,
            hand_above_head: share(above_head),
            hand_above_shoulder: share(above_shoulder),
            wrist_speed: wrist_speed(animation),
            strokes: stroke_stats(strokes, duration_s),
        }
    }
}

fn wrist_speed(animation: &Animation) -> WristSpeed {
    let roles = animation.roles();
    let frames = animation.frames();
    let mut speeds = Vec::with_capacity(2 * frames.saturating_sub(1));
    for wrist in [roles.left.wrist, roles.right.wrist] {
        speeds.extend((1..frames).map(|f| animation.wrist_speed_m_s(wrist, f)));
    }
    speeds.sort_by(f64::total_cmp);
    let max_m_s = speeds.last().copied().unwrap_or(0.0);
    let mut histogram = vec![0u32; (max_m_s / SPEED_BIN_M_S) as usize + 1];
    for v in &speeds {
        histogram[(v / SPEED_BIN_M_S) as usize] += 1;
    }
    WristSpeed {
        samples: speeds.len(),
        p95_m_s: crate::stats::quantile(&speeds, 0.95),
        max_m_s,
        histogram_bin_m_s: SPEED_BIN_M_S,
        histogram,
    }
}

fn stroke_stats(strokes: &Strokes, duration_s: f64) -> StrokeStats {
    let marks = &strokes.marks;
    let count = marks.len();
    let hands = [Hand::Left, Hand::Right, Hand::Both]
        .into_iter()
        .map(|hand| {
            let n = marks.iter().filter(|m| m.hand == hand).count();
            HandShare {
                hand,
                strokes: n,
                fraction: if count == 0 {
                    0.0
                } else {
                    n as f64 / count as f64
                },
            }
        })
        .collect();
    let first_start = |m: &super::StrokeMark| m.preparation.unwrap_or(m.stroke).start_s;
    let last_end = |m: &super::StrokeMark| m.retraction.unwrap_or(m.stroke).end_s;
    let overlaps = marks
        .windows(2)
        .filter(|w| first_start(&w[1]) < last_end(&w[0]) - 1e-9)
        .count();
    let (unique_percent, error) = match &strokes.schedule {
        Some(schedule) => {
            let ids: BTreeSet<u32> = schedule
                .gestures
                .iter()
                .map(|g| g.matched.gesture_id)
                .collect();
            let unique = if count == 0 {
                100.0
            } else {
                100.0 * ids.len() as f64 / count as f64
            };
            let known: &[String] = schedule
                .database
                .as_ref()
                .map_or(&[], |d| d.parameters.as_slice());
            let mut sum = 0.0;
            let mut pairs = 0;
            for g in &schedule.gestures {
                for p in known {
                    if let (Some(q), Some(v)) = (g.predicted.get(p), g.matched.normalized.get(p)) {
                        sum += (q - v).abs();
                        pairs += 1;
                    }
                }
            }
            let mean = (pairs > 0).then(|| sum / pairs as f64);
            (Some(unique), Some((mean, pairs)))
        }
        None => (None, None),
    };
    StrokeStats {
        from: if strokes.schedule.is_some() {
            "schedule"
        } else {
            "segment"
        },
        count,
        gestures_per_s: if duration_s > 0.0 {
            count as f64 / duration_s
        } else {
            0.0
        },
        hands,
        unique_percent,
        overlaps,
        mean_abs_parameter_error: error.and_then(|(mean, _)| mean),
        parameter_pairs: error.map(|(_, pairs)| pairs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preview::ScheduleView;

    const FPS: f64 = 30.0;
    const FRAMES: usize = 31;
    /// Shoulder height above the hips, arm length (shoulder to wrist) and head-top height, cm.
    const SHOULDER_CM: f64 = 55.0;
    const ARM_CM: f64 = 55.0;
    const HEAD_TOP_CM: f64 = 80.0;

    /// The left arm's raise (about Z, degrees) at frame f: from hanging (−90°) to past
    /// horizontal and up, faster and faster, so speeds differ frame to frame.
    fn raise_deg(f: usize) -> f64 {
        -90.0 + 0.2 * (f * f) as f64
    }

    /// A hand-made body, cm, Y up: the hips wander (which must not count), the left arm swings up
    /// in the frontal plane from the shoulder, the right arm hangs still.
    fn bvh() -> String {
        let mut text = String::from(
            "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition \
             Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 30 0\n  CHANNELS 3 \
             Zrotation Xrotation Yrotation\n  JOINT Head\n  {\n   OFFSET 0 30 0\n   CHANNELS 3 \
             Zrotation Xrotation Yrotation\n   End Site\n   {\n    OFFSET 0 20 0\n   }\n  }\n",
        );
        for (side, sign) in [("Left", 1.0), ("Right", -1.0)] {
            text += &format!(
                "  JOINT {side}Arm\n  {{\n   OFFSET {} 25 0\n   CHANNELS 3 Zrotation Xrotation \
                 Yrotation\n   JOINT {side}ForeArm\n   {{\n    OFFSET {} 0 0\n    CHANNELS 3 \
                 Zrotation Xrotation Yrotation\n    JOINT {side}Hand\n    {{\n     OFFSET {} 0 \
                 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n     End Site\n     {{\n      \
                 OFFSET {} 0 0\n     }}\n    }}\n   }}\n  }}\n",
                15.0 * sign,
                30.0 * sign,
                25.0 * sign,
                5.0 * sign
            );
        }
        text += " }\n";
        for (side, sign) in [("Left", 1.0), ("Right", -1.0)] {
            text += &format!(
                " JOINT {side}UpLeg\n {{\n  OFFSET {} -10 0\n  CHANNELS 3 Zrotation Xrotation \
                 Yrotation\n  JOINT {side}Leg\n  {{\n   OFFSET 0 -45 0\n   CHANNELS 3 Zrotation \
                 Xrotation Yrotation\n   End Site\n   {{\n    OFFSET 0 -50 0\n   }}\n  }}\n }}\n",
                10.0 * sign
            );
        }
        text += &format!("}}\nMOTION\nFrames: {FRAMES}\nFrame Time: {}\n", 1.0 / FPS);
        for f in 0..FRAMES {
            let hips = [3.0 * f as f64, 100.0 + (f % 3) as f64, -2.0 * f as f64];
            // Channels in file order: hips (6), spine and head (3 each), the left arm's three
            // joints (raised about Z at the shoulder), the right arm's (+90° about Z turns its −X
            // bone straight down), the legs' four joints.
            let mut row = vec![hips[0], hips[1], hips[2], 0.0, 0.0, 0.0];
            row.extend([0.0; 6]);
            row.extend([raise_deg(f), 0.0, 0.0]);
            row.extend([0.0; 6]);
            row.extend([90.0, 0.0, 0.0]);
            row.extend([0.0; 6]);
            row.extend([0.0; 12]);
            let row: Vec<String> = row.iter().map(|v| v.to_string()).collect();
            text += &row.join(" ");
            text.push('\n');
        }
        text
    }

    fn animation() -> Animation {
        Animation::from_bvh(bvh().as_bytes()).unwrap()
    }

    /// The left wrist's height above the hips at frame f, cm — geometry, not forward kinematics.
    fn left_wrist_height_cm(f: usize) -> f64 {
        SHOULDER_CM + ARM_CM * raise_deg(f).to_radians().sin()
    }

    #[test]
    fn frames_above_the_head_and_a_shoulder_are_counted_pelvis_relative() {
        let stats = MotionStats::measure(&animation(), &Strokes::detected(&animation()));
        let above_head = (0..FRAMES)
            .filter(|&f| left_wrist_height_cm(f) > HEAD_TOP_CM)
            .count();
        let above_shoulder = (0..FRAMES)
            .filter(|&f| left_wrist_height_cm(f) > SHOULDER_CM)
            .count();
        // The raise passes both heights inside the clip, so both counts are strictly partial.
        assert!(0 < above_head && above_head < above_shoulder && above_shoulder < FRAMES);
        assert_eq!(stats.hand_above_head.frames, above_head);
        assert_eq!(stats.hand_above_shoulder.frames, above_shoulder);
        let expected = 100.0 * above_shoulder as f64 / FRAMES as f64;
        assert!((stats.hand_above_shoulder.percent - expected).abs() < 1e-12);
    }

    #[test]
    fn wrist_speed_is_the_chord_per_frame_of_the_swinging_arm() {
        let stats = MotionStats::measure(&animation(), &Strokes::detected(&animation()));
        // The left wrist moves on a circle of radius ARM_CM about the shoulder: each frame's step
        // is the chord 2 r sin(Δθ / 2); the right wrist does not move (hips motion cancels).
        let mut speeds: Vec<f64> = (1..FRAMES)
            .map(|f| {
                let dtheta = (raise_deg(f) - raise_deg(f - 1)).to_radians();
                2.0 * ARM_CM / 100.0 * (dtheta / 2.0).sin() * FPS
            })
            .chain((1..FRAMES).map(|_| 0.0))
            .collect();
        speeds.sort_by(f64::total_cmp);
        let max = speeds[speeds.len() - 1];
        // numpy's default percentile, by hand: position (n − 1)·0.95 between order statistics.
        let pos = (speeds.len() - 1) as f64 * 0.95;
        let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
        let p95 = speeds[lo] + frac * (speeds[lo + 1] - speeds[lo]);
        assert_eq!(stats.wrist_speed.samples, 2 * (FRAMES - 1));
        assert!((stats.wrist_speed.max_m_s - max).abs() < 1e-9, "{stats:?}");
        assert!((stats.wrist_speed.p95_m_s - p95).abs() < 1e-9, "{stats:?}");
        let in_bins: u32 = stats.wrist_speed.histogram.iter().sum();
        assert_eq!(in_bins as usize, speeds.len());
        assert_eq!(stats.wrist_speed.histogram[0], FRAMES as u32 - 1);
    }

    #[test]
    fn stroke_statistics_come_from_the_schedule() {
        let animation = animation();
        // Ids 5, 5, 7, 9 (3 of 4 unique); gesture 2 starts before gesture 1's retraction ends;
        // `hand_opening` is predicted but not among the database's parameters.
        let schedule = r#"{"schema": "expressgesture.schedule/2", "fps": 30.0,
          "audio": {"duration_s": 10.0},
          "database": {"parameters": ["velocity", "size"]},
          "gestures": [
            {"stroke": {"start_s": 0.0, "end_s": 0.1},
             "predicted": {"velocity": 0.5, "size": 0.5, "hand_opening": 0.0},
             "match": {"gesture_id": 5, "hand": "left", "label": "beat",
                       "normalized": {"velocity": 0.4, "size": 0.7, "hand_opening": 1.0}}},
            {"preparation": {"start_s": 0.1, "end_s": 0.2}, "stroke": {"start_s": 0.2, "end_s": 0.3},
             "retraction": {"start_s": 0.3, "end_s": 0.5},
             "predicted": {"velocity": 0.1}, "match": {"gesture_id": 5, "hand": "left", "normalized": {"velocity": 0.2}}},
            {"preparation": {"start_s": 0.45, "end_s": 0.6}, "stroke": {"start_s": 0.6, "end_s": 0.7},
             "predicted": {}, "match": {"gesture_id": 7, "hand": "right", "normalized": {}}},
            {"stroke": {"start_s": 0.8, "end_s": 0.9},
             "match": {"gesture_id": 9, "hand": "both", "future_field": [1, 2]}}
          ]}"#;
        let view = ScheduleView::from_json(schedule.as_bytes()).unwrap();
        let strokes = Strokes::from_schedule(view, &animation).unwrap();
        assert_eq!(strokes.marks[0].label, "beat");
        assert_eq!(strokes.marks[1].label, "left #5");
        let s = MotionStats::measure(&animation, &strokes).strokes;
        assert_eq!((s.from, s.count, s.overlaps), ("schedule", 4, 1));
        assert!((s.gestures_per_s - 0.4).abs() < 1e-12);
        assert_eq!(s.unique_percent, Some(75.0));
        let fractions: Vec<(Hand, usize)> = s.hands.iter().map(|h| (h.hand, h.strokes)).collect();
        assert_eq!(
            fractions,
            [(Hand::Left, 2), (Hand::Right, 1), (Hand::Both, 1)]
        );
        // |0.5 − 0.4| + |0.5 − 0.7| + |0.1 − 0.2| over three pairs.
        assert_eq!(s.parameter_pairs, Some(3));
        let mean = s.mean_abs_parameter_error.unwrap();
        assert!((mean - 0.4 / 3.0).abs() < 1e-12, "{mean}");
    }

    #[test]
    fn a_schedule_for_another_animation_is_refused_by_name() {
        let animation = animation();
        let too_long = r#"{"schema": "expressgesture.schedule/2", "fps": 30.0, "gestures": [
            {"stroke": {"start_s": 0.5, "end_s": 4.0}, "match": {"gesture_id": 1, "hand": "left"}}]}"#;
        let other_fps = r#"{"schema": "expressgesture.schedule/2", "fps": 25.0, "gestures": []}"#;
        for (json, needle) in [(too_long, "gesture 0's stroke"), (other_fps, "fps is 25")] {
            let view = ScheduleView::from_json(json.as_bytes()).unwrap();
            let e = Strokes::from_schedule(view, &animation).unwrap_err();
            assert!(matches!(e, crate::preview::PreviewError::DoesNotFit(_)));
            assert!(e.to_string().contains(needle), "{e}");
        }
        for json in [
            r#"{"schema": "other/1", "fps": 30, "gestures": []}"#,
            "[1, 2]",
            "{",
        ] {
            let e = ScheduleView::from_json(json.as_bytes()).unwrap_err();
            assert!(
                e.to_string()
                    .starts_with("the schedule is not a Schedule JSON"),
                "{e}"
            );
        }
    }
}
