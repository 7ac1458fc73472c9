//! Automatic strokes from wrist speed: [`WristTrack`] → [`StrokeInterval`]s.
//!
//! The detector is scale-free: every threshold is relative to the recording's own speed
//! distribution, so the same settings work on mocap in metres, in centimetres, or Kinect units.
//! The method and the measured accuracy are in `docs/segmentation.md`.

use super::{Hand, StrokeInterval, WristTrack};

/// Settings of [`auto_strokes`]. Speeds are fractions of the recording's reference speed (the
/// `reference_quantile` of the faster wrist's speed), durations are seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoStrokeSettings {
    /// A recording whose reference speed is below this many body sizes per second (body size =
    /// the median wrist distance from the pelvis) is taken to hold no gestures at all.
    pub min_reference_speed: f64,
    /// Width of the centred moving average applied to positions before differentiating.
    pub smoothing_s: f64,
    /// Quantile of the faster wrist's speed over the recording that speeds are measured against.
    pub reference_quantile: f64,
    /// A movement starts when the relative speed rises above this.
    pub enter_speed: f64,
    /// A movement ends when the relative speed falls below this (hysteresis, ≤ `enter_speed`).
    pub exit_speed: f64,
    /// Pauses shorter than this inside a movement are bridged.
    pub min_pause_s: f64,
    /// Strokes shorter than this are dropped.
    pub min_stroke_s: f64,
    /// A hand counts as taking part when its path length is at least this fraction of the other
    /// hand's; both taking part makes the stroke `both`.
    pub both_hands_ratio: f64,
}

impl Default for AutoStrokeSettings {
    fn default() -> Self {
        Self {
            min_reference_speed: 0.2,
            smoothing_s: 0.1,
            reference_quantile: 0.98,
            enter_speed: 0.3,
            exit_speed: 0.15,
            min_pause_s: 0.2,
            min_stroke_s: 0.2,
            both_hands_ratio: 0.5,
        }
    }
}

/// Settings that [`auto_strokes`] cannot work with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("auto-stroke setting {name}: expected {expected}, found {found}")]
pub struct SettingsError {
    /// The field.
    pub name: &'static str,
    /// The allowed range.
    pub expected: &'static str,
    /// The value given.
    pub found: f64,
}

impl AutoStrokeSettings {
    /// Checks every field's range.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let check = |name, ok: bool, expected, found| {
            if ok {
                Ok(())
            } else {
                Err(SettingsError {
                    name,
                    expected,
                    found,
                })
            }
        };
        let s = self;
        let finite_pos = |x: f64| x.is_finite() && x >= 0.0;
        check(
            "min_reference_speed",
            finite_pos(s.min_reference_speed),
            "a finite value ≥ 0",
            s.min_reference_speed,
        )?;
        check(
            "smoothing_s",
            finite_pos(s.smoothing_s),
            "a finite value ≥ 0",
            s.smoothing_s,
        )?;
        check(
            "reference_quantile",
            s.reference_quantile > 0.0 && s.reference_quantile <= 1.0,
            "a quantile in (0, 1]",
            s.reference_quantile,
        )?;
        check(
            "enter_speed",
            s.enter_speed.is_finite() && s.enter_speed > 0.0,
            "a finite value > 0",
            s.enter_speed,
        )?;
        check(
            "exit_speed",
            finite_pos(s.exit_speed) && s.exit_speed <= s.enter_speed,
            "a value in [0, enter_speed]",
            s.exit_speed,
        )?;
        check(
            "min_pause_s",
            finite_pos(s.min_pause_s),
            "a finite value ≥ 0",
            s.min_pause_s,
        )?;
        check(
            "min_stroke_s",
            finite_pos(s.min_stroke_s),
            "a finite value ≥ 0",
            s.min_stroke_s,
        )?;
        check(
            "both_hands_ratio",
            s.both_hands_ratio > 0.0 && s.both_hands_ratio <= 1.0,
            "a ratio in (0, 1]",
            s.both_hands_ratio,
        )
    }
}

/// Finds strokes in a wrist track: in time order, never overlapping, at least
/// `min_stroke_s` long. A track with no usable frame rate or fewer than three frames has none.
/// Frames past the shorter of the two wrists' sequences are ignored.
///
/// # Panics
/// When `settings` fail [`AutoStrokeSettings::validate`].
pub fn auto_strokes(track: &WristTrack, settings: &AutoStrokeSettings) -> Vec<StrokeInterval> {
    if let Err(e) = settings.validate() {
        panic!("{e}");
    }
    let n = track.left.len().min(track.right.len());
    if !(track.fps.is_finite() && track.fps > 0.0) || n < 3 {
        return Vec::new();
    }
    let dt = 1.0 / track.fps;
    let half = ((settings.smoothing_s * track.fps / 2.0).round() as usize).min(n / 2);
    let left = smoothed(&track.left[..n], half);
    let right = smoothed(&track.right[..n], half);
    let speed_l = speeds(&left, track.fps);
    let speed_r = speeds(&right, track.fps);
    let fast: Vec<f64> = speed_l
        .iter()
        .zip(&speed_r)
        .map(|(a, b)| a.max(*b))
        .collect();
    let reference = quantile(&fast, settings.reference_quantile);
    // Percentile thresholds would find "strokes" in sensor jitter: a recording whose fastest
    // movements stay below `min_reference_speed` body sizes per second has none.
    let body = body_scale(&left, &right);
    if !(reference > 0.0 && reference >= settings.min_reference_speed * body) {
        return Vec::new();
    }
    let enter = settings.enter_speed * reference;
    let exit = settings.exit_speed * reference;
    let min_pause = (settings.min_pause_s * track.fps).round() as usize;
    let min_len = settings.min_stroke_s * track.fps;

    let mut moving = vec![false; fast.len()];
    let mut on = false;
    for (m, &v) in moving.iter_mut().zip(&fast) {
        on = if on { v >= exit } else { v > enter };
        *m = on;
    }
    bridge_short_gaps(&mut moving, min_pause);

    let mut strokes = Vec::new();
    for (a, b) in runs(&moving) {
        // Speed sample i spans frames i..i+1, so a run of samples a..=b covers frames a..=b+1.
        let (f0, f1) = (a, b + 1);
        if ((f1 - f0) as f64) < min_len {
            continue;
        }
        strokes.push(StrokeInterval {
            start_s: f0 as f64 * dt,
            end_s: f1 as f64 * dt,
            hand: active_hand(&speed_l[a..=b], &speed_r[a..=b], settings.both_hands_ratio),
        });
    }
    strokes
}

/// Centred moving average of half-width `half` frames, shrinking at the ends. Summed per window
/// (not by running sums) so a still wrist stays exactly still; non-finite samples count as the
/// origin.
fn smoothed(points: &[[f64; 3]], half: usize) -> Vec<[f64; 3]> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let window = &points[i.saturating_sub(half)..=(i + half).min(n - 1)];
            let mut out = [0.0; 3];
            for p in window {
                for k in 0..3 {
                    out[k] += if p[k].is_finite() { p[k] } else { 0.0 };
                }
            }
            out.map(|v| v / window.len() as f64)
        })
        .collect()
}

/// The body's size in the track's own unit: the median distance of the wrists from the pelvis
/// (the origin of the body frame). Standing with the arms down this is about 0.25 m.
fn body_scale(left: &[[f64; 3]], right: &[[f64; 3]]) -> f64 {
    let distances: Vec<f64> = left
        .iter()
        .chain(right)
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .collect();
    quantile(&distances, 0.5)
}

/// Speed per frame step: |p[i+1] − p[i]| · fps, `n − 1` samples.
fn speeds(points: &[[f64; 3]], fps: f64) -> Vec<f64> {
    points
        .windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() * fps
        })
        .collect()
}

/// The `q` quantile by linear interpolation between order statistics; 0 for no data.
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return 0.0;
    }
    sorted.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Fills interior `false` runs shorter than `min_gap`.
fn bridge_short_gaps(mask: &mut [bool], min_gap: usize) {
    let gaps: Vec<(usize, usize)> = runs_of(mask, false);
    for (a, b) in gaps {
        if a > 0 && b + 1 < mask.len() && b - a + 1 < min_gap {
            mask[a..=b].fill(true);
        }
    }
}

/// Inclusive index ranges where `mask` is true.
fn runs(mask: &[bool]) -> Vec<(usize, usize)> {
    runs_of(mask, true)
}

fn runs_of(mask: &[bool], value: bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &m) in mask.iter().enumerate() {
        match (m == value, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, mask.len() - 1));
    }
    out
}

/// The hand that moves more over a stroke, or both when the other moves at least `ratio` as far.
fn active_hand(speed_l: &[f64], speed_r: &[f64], ratio: f64) -> Hand {
    let path_l: f64 = speed_l.iter().sum();
    let path_r: f64 = speed_r.iter().sum();
    if path_l.min(path_r) >= ratio * path_l.max(path_r) {
        Hand::Both
    } else if path_l > path_r {
        Hand::Left
    } else {
        Hand::Right
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FPS: f64 = 30.0;

    /// A wrist that rests, then moves at `speed` along x for the given seconds, per segment.
    fn trajectory(segments: &[(f64, f64)]) -> Vec<[f64; 3]> {
        let mut x = -0.3;
        let mut out = vec![[x, 0.0, 0.0]];
        for &(seconds, speed) in segments {
            let frames = (seconds * FPS).round() as usize;
            for i in 0..frames {
                // Smooth bell-shaped speed inside each moving segment, as a real stroke has.
                let phase = (i as f64 + 0.5) / frames as f64;
                let v = speed * (std::f64::consts::PI * phase).sin().powi(2) * 2.0;
                x += v / FPS;
                out.push([x, 0.0, 0.0]);
            }
        }
        out
    }

    fn still(n: usize) -> Vec<[f64; 3]> {
        vec![[0.3, -0.1, 0.1]; n]
    }

    #[test]
    fn two_strokes_separated_by_a_hold_are_found_in_order() {
        // rest 1 s → stroke 0.6 s → hold 0.8 s → stroke 0.6 s → rest 1 s
        let right = trajectory(&[(1.0, 0.0), (0.6, 1.0), (0.8, 0.0), (0.6, 1.0), (1.0, 0.0)]);
        let track = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right,
        };
        let strokes = auto_strokes(&track, &AutoStrokeSettings::default());
        assert_eq!(strokes.len(), 2, "{strokes:?}");
        for (s, (t0, t1)) in strokes.iter().zip([(1.0, 1.6), (2.4, 3.0)]) {
            assert!((s.start_s - t0).abs() < 0.15, "{s:?} vs {t0}");
            assert!((s.end_s - t1).abs() < 0.15, "{s:?} vs {t1}");
            assert_eq!(s.hand, Hand::Right);
        }
    }

    #[test]
    fn a_motionless_track_has_no_strokes() {
        let track = WristTrack {
            fps: FPS,
            left: still(100),
            right: still(100),
        };
        assert!(auto_strokes(&track, &AutoStrokeSettings::default()).is_empty());
    }

    #[test]
    fn units_do_not_change_the_result() {
        let right = trajectory(&[(0.5, 0.0), (0.7, 1.2), (0.5, 0.0), (0.4, 0.8), (0.6, 0.0)]);
        let metres = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right: right.clone(),
        };
        let centimetres = WristTrack {
            fps: FPS,
            left: metres.left.iter().map(|p| p.map(|v| v * 100.0)).collect(),
            right: right.iter().map(|p| p.map(|v| v * 100.0)).collect(),
        };
        let settings = AutoStrokeSettings::default();
        assert_eq!(
            auto_strokes(&metres, &settings),
            auto_strokes(&centimetres, &settings)
        );
    }

    #[test]
    fn both_hands_moving_together_is_a_both_stroke() {
        let hand = trajectory(&[(0.8, 0.0), (0.8, 1.0), (0.8, 0.0)]);
        let track = WristTrack {
            fps: FPS,
            left: hand.clone(),
            right: hand,
        };
        let strokes = auto_strokes(&track, &AutoStrokeSettings::default());
        assert_eq!(strokes.len(), 1);
        assert_eq!(strokes[0].hand, Hand::Both);
    }

    #[test]
    fn a_bad_frame_rate_gives_no_strokes_instead_of_a_panic() {
        let right = trajectory(&[(0.5, 0.0), (0.5, 1.0), (0.5, 0.0)]);
        for fps in [0.0, -30.0, f64::NAN, f64::INFINITY] {
            let track = WristTrack {
                fps,
                left: still(right.len()),
                right: right.clone(),
            };
            assert!(auto_strokes(&track, &AutoStrokeSettings::default()).is_empty());
        }
    }

    #[test]
    fn settings_out_of_range_are_named() {
        let bad = AutoStrokeSettings {
            exit_speed: 0.9,
            ..AutoStrokeSettings::default()
        };
        assert_eq!(bad.validate().expect_err("exit > enter").name, "exit_speed");
        assert!(AutoStrokeSettings::default().validate().is_ok());
    }
}
