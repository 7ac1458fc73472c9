//! Automatic strokes from wrist motion: [`WristTrack`] → [`StrokeInterval`]s.
//!
//! A gesture unit is a period of movement between rests; within it the stroke is the part
//! performed in gesture space, after the preparation has brought the hand there from rest and
//! before the retraction takes it back (McNeill's phase structure; Kita, van Gijn & van der Hulst
//! 1998). The detector follows that structure with two signals: the speed of the faster wrist,
//! and each wrist's distance from its rest position. Both are measured relative to the
//! recording itself (its 98th percentile), so the detector is scale-free: the same settings work
//! on mocap in metres or centimetres and on Kinect units.
//!
//! 1. Positions are smoothed with a Gaussian (σ = `smoothing_s`); speed is the frame-to-frame
//!    displacement times the frame rate. The rest position of each wrist is the per-axis median
//!    of the frames in which that wrist is lowest (bottom 10 % of height, Y up).
//! 2. Movement: relative speed above `enter_speed` starts it, below `exit_speed` ends it
//!    (hysteresis); pauses shorter than `min_pause_s` are bridged.
//! 3. A movement that starts from rest (distance below `rest_distance`) begins with a
//!    preparation: the stroke starts once the hand is `core_distance` of the movement's largest
//!    distance from rest. Symmetrically, a movement that ends at rest ends with a retraction. A
//!    movement between holds (paused away from rest) is a stroke throughout. A trimmed boundary
//!    within `snap_s` of a velocity minimum moves onto it, since preparation and stroke are
//!    usually separate movements.
//! 4. A stroke longer than `max_stroke_s` is split at its deepest velocity minima (each of at
//!    least `split_prominence` relative depth), because a stroke longer than any slot window can
//!    never be placed by the matcher. [`AutoStrokeSettings::single_movements`] lowers the limit
//!    so that each swing or beat becomes its own stroke.
//! 5. Strokes shorter than `min_stroke_s` are dropped. The hand is the one with the longer path,
//!    or `both` when the other's path is at least `both_hands_ratio` of it.
//!
//! The method, its thresholds and the accuracy measured against expert labels are in
//! `docs/segmentation.md`.

use super::{Hand, StrokeInterval, WristTrack};

/// Settings of [`auto_strokes`]. Speeds are fractions of the recording's reference speed (the
/// `reference_quantile` of the faster wrist's speed), distances fractions of its reference
/// distance from rest (the same quantile of the farther wrist's distance), durations seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoStrokeSettings {
    /// A recording whose reference speed is below this many body sizes per second (body size =
    /// the median wrist distance from the pelvis) is taken to hold no gestures at all.
    pub min_reference_speed: f64,
    /// Standard deviation of the Gaussian applied to positions before differentiating.
    pub smoothing_s: f64,
    /// Quantile of speed and of distance from rest that the relative thresholds refer to.
    pub reference_quantile: f64,
    /// A movement starts when the relative speed rises above this.
    pub enter_speed: f64,
    /// A movement ends when the relative speed falls below this (hysteresis, ≤ `enter_speed`).
    pub exit_speed: f64,
    /// Pauses shorter than this inside a movement are bridged.
    pub min_pause_s: f64,
    /// A pause with the hands closer to rest than this relative distance is a rest (so the
    /// movement next to it has a preparation or a retraction); farther away it is a hold.
    pub rest_distance: f64,
    /// The stroke of a movement from or to rest is where the hand is at least this fraction of
    /// the movement's largest distance from rest.
    pub core_distance: f64,
    /// A trimmed preparation or retraction boundary within this time of a velocity minimum
    /// moves onto it.
    pub snap_s: f64,
    /// Strokes shorter than this are dropped.
    pub min_stroke_s: f64,
    /// Strokes longer than this are split at velocity minima (`f64::INFINITY` never splits).
    pub max_stroke_s: f64,
    /// Relative depth (prominence, in reference speeds) a velocity minimum needs to split at.
    pub split_prominence: f64,
    /// A hand counts as taking part when its path length is at least this fraction of the other
    /// hand's; both taking part makes the stroke `both`.
    pub both_hands_ratio: f64,
    /// Each frame's rest position is found among the frames within this many seconds of it
    /// (`f64::INFINITY`: one rest position for the whole recording). People at rest put their
    /// hands in different places over a recording (lap, table, folded), so one position for a
    /// long recording takes the later rests for holds.
    pub rest_window_s: f64,
}

impl Default for AutoStrokeSettings {
    fn default() -> Self {
        Self {
            min_reference_speed: 0.2,
            smoothing_s: 0.05,
            reference_quantile: 0.98,
            enter_speed: 0.35,
            exit_speed: 0.15,
            min_pause_s: 0.2,
            rest_distance: 0.45,
            core_distance: 0.4,
            snap_s: 0.25,
            min_stroke_s: 0.3,
            max_stroke_s: 2.0,
            split_prominence: 0.1,
            both_hands_ratio: 0.5,
            rest_window_s: 10.0,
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
    /// Settings that cut strokes down to single movements: every stroke longer than 0.6 s is
    /// split at its velocity minima, so one swing of a wave or one beat is one stroke (strokes
    /// of 0.2 s and longer are kept). For a gesture database whose strokes must each carry one
    /// speed peak; the defaults instead follow how annotators mark stroke phases, repeated beats
    /// included (see `docs/segmentation.md` for both on the same data).
    pub fn single_movements() -> Self {
        Self {
            max_stroke_s: 0.6,
            min_stroke_s: 0.2,
            ..Self::default()
        }
    }

    /// Checks every field's range.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let s = self;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        let fraction = |x: f64| x > 0.0 && x <= 1.0;
        let checks: [(&'static str, bool, &'static str, f64); 14] = [
            (
                "min_reference_speed",
                non_negative(s.min_reference_speed),
                "a finite value ≥ 0",
                s.min_reference_speed,
            ),
            (
                "smoothing_s",
                non_negative(s.smoothing_s),
                "a finite value ≥ 0",
                s.smoothing_s,
            ),
            (
                "reference_quantile",
                fraction(s.reference_quantile),
                "a quantile in (0, 1]",
                s.reference_quantile,
            ),
            (
                "enter_speed",
                s.enter_speed.is_finite() && s.enter_speed > 0.0,
                "a finite value > 0",
                s.enter_speed,
            ),
            (
                "exit_speed",
                non_negative(s.exit_speed) && s.exit_speed <= s.enter_speed,
                "a value in [0, enter_speed]",
                s.exit_speed,
            ),
            (
                "min_pause_s",
                non_negative(s.min_pause_s),
                "a finite value ≥ 0",
                s.min_pause_s,
            ),
            (
                "rest_distance",
                non_negative(s.rest_distance),
                "a finite value ≥ 0",
                s.rest_distance,
            ),
            (
                "core_distance",
                (0.0..=1.0).contains(&s.core_distance),
                "a fraction in [0, 1]",
                s.core_distance,
            ),
            (
                "snap_s",
                non_negative(s.snap_s),
                "a finite value ≥ 0",
                s.snap_s,
            ),
            (
                "min_stroke_s",
                non_negative(s.min_stroke_s),
                "a finite value ≥ 0",
                s.min_stroke_s,
            ),
            (
                "max_stroke_s",
                s.max_stroke_s > s.min_stroke_s,
                "a value > min_stroke_s (infinity allowed)",
                s.max_stroke_s,
            ),
            (
                "split_prominence",
                s.split_prominence.is_finite() && s.split_prominence > 0.0,
                "a finite value > 0",
                s.split_prominence,
            ),
            (
                "both_hands_ratio",
                fraction(s.both_hands_ratio),
                "a ratio in (0, 1]",
                s.both_hands_ratio,
            ),
            (
                "rest_window_s",
                s.rest_window_s > 0.0,
                "a value > 0 (infinity allowed)",
                s.rest_window_s,
            ),
        ];
        match checks.into_iter().find(|c| !c.1) {
            Some((name, _, expected, found)) => Err(SettingsError {
                name,
                expected,
                found,
            }),
            None => Ok(()),
        }
    }
}

/// One wrist after smoothing: its speed per frame and its distance from its rest position.
struct Wrist {
    speed: Vec<f64>,
    rest_distance: Vec<f64>,
}

impl Wrist {
    fn new(points: &[[f64; 3]], sigma_frames: f64, fps: f64, rest_window_s: f64) -> Self {
        let smooth = gaussian_smoothed(points, sigma_frames);
        // speed[i] is the step that arrives at frame i; frame 0 has none.
        let mut speed = Vec::with_capacity(smooth.len());
        speed.push(0.0);
        speed.extend(smooth.windows(2).map(|w| distance(w[0], w[1]) * fps));
        let rest_distance = rest_distances(&smooth, rest_window_s * fps, fps);
        Self {
            speed,
            rest_distance,
        }
    }
}

/// Finds strokes in a wrist track: in time order, never overlapping, each at least
/// `min_stroke_s` long. A track with no usable frame rate, fewer than three frames, or no
/// movement has none. Frames past the shorter of the two wrists' sequences are ignored, and
/// non-finite coordinates count as the origin.
///
/// # Panics
/// When `settings` fail [`AutoStrokeSettings::validate`].
pub fn auto_strokes(track: &WristTrack, settings: &AutoStrokeSettings) -> Vec<StrokeInterval> {
    if let Err(e) = settings.validate() {
        panic!("{e}");
    }
    let n = track.left.len().min(track.right.len());
    let fps = track.fps;
    if !(fps.is_finite() && fps > 0.0) || n < 3 {
        return Vec::new();
    }
    let sigma = settings.smoothing_s * fps;
    let left = Wrist::new(&track.left[..n], sigma, fps, settings.rest_window_s);
    let right = Wrist::new(&track.right[..n], sigma, fps, settings.rest_window_s);

    let mut speed: Vec<f64> = left
        .speed
        .iter()
        .zip(&right.speed)
        .map(|(a, b)| a.max(*b))
        .collect();
    let reference_speed = quantile(&speed, settings.reference_quantile);
    // Percentile thresholds would find "strokes" in sensor jitter: a recording whose fastest
    // movements stay below `min_reference_speed` body sizes per second has none.
    let body = body_scale(&track.left[..n], &track.right[..n]);
    if !(reference_speed > 0.0 && reference_speed >= settings.min_reference_speed * body) {
        return Vec::new();
    }
    speed.iter_mut().for_each(|v| *v /= reference_speed);
    let mut away: Vec<f64> = left
        .rest_distance
        .iter()
        .zip(&right.rest_distance)
        .map(|(a, b)| a.max(*b))
        .collect();
    let reference_distance = quantile(&away, settings.reference_quantile);
    if reference_distance > 0.0 {
        away.iter_mut().for_each(|v| *v /= reference_distance);
    }

    let mut moving = vec![false; n];
    let mut on = false;
    for (m, &v) in moving.iter_mut().zip(&speed) {
        on = if on {
            v >= settings.exit_speed
        } else {
            v > settings.enter_speed
        };
        *m = on;
    }
    bridge_short_gaps(&mut moving, (settings.min_pause_s * fps).round() as usize);

    let snap = (settings.snap_s * fps).round() as usize;
    let min_frames = settings.min_stroke_s * fps;
    let max_frames = settings.max_stroke_s * fps;
    let mut pieces = Vec::new();
    let mut strokes = Vec::new();
    for (a, b) in runs_of(&moving, true) {
        let Some((x0, x1)) = stroke_core(a, b, &away, &speed, snap, settings) else {
            continue;
        };
        pieces.clear();
        split_long(
            x0,
            x1,
            &speed,
            min_frames,
            max_frames,
            settings.split_prominence,
            &mut pieces,
        );
        for &(u, w) in &pieces {
            if ((w - u) as f64) < min_frames {
                continue;
            }
            strokes.push(StrokeInterval {
                start_s: u as f64 / fps,
                end_s: w as f64 / fps,
                hand: active_hand(
                    &left.speed[u + 1..=w],
                    &right.speed[u + 1..=w],
                    settings.both_hands_ratio,
                ),
            });
        }
    }
    strokes
}

/// The stroke part of the movement run `a..=b`: preparation and retraction trimmed where the run
/// starts or ends at rest. `None` when nothing is left.
fn stroke_core(
    a: usize,
    b: usize,
    away: &[f64],
    speed: &[f64],
    snap: usize,
    settings: &AutoStrokeSettings,
) -> Option<(usize, usize)> {
    let n = away.len();
    let from_rest = a == 0 || away[a - 1] < settings.rest_distance;
    let to_rest = b + 1 == n || away[b + 1] < settings.rest_distance;
    let farthest = away[a..=b].iter().copied().fold(0.0, f64::max);
    let core = settings.core_distance * farthest;
    let (mut x0, mut x1) = (a, b);
    if from_rest {
        while x0 < b && away[x0] < core {
            x0 += 1;
        }
    }
    if to_rest {
        while x1 > x0 && away[x1] < core {
            x1 -= 1;
        }
    }
    // Preparation and stroke are usually separate movements with a velocity minimum between
    // them: a trimmed boundary near one moves onto it.
    if from_rest && x0 > a {
        x0 = snap_to_minimum(x0, a, b, speed, snap, settings.split_prominence);
    }
    if to_rest && x1 < b {
        x1 = snap_to_minimum(x1, a, b, speed, snap, settings.split_prominence);
    }
    (x1 > x0).then_some((x0, x1))
}

/// The prominent velocity minimum of `a..=b` closest to `x` within `snap` frames, or `x`.
fn snap_to_minimum(
    x: usize,
    a: usize,
    b: usize,
    speed: &[f64],
    snap: usize,
    prominence: f64,
) -> usize {
    let segment = &speed[a..=b];
    let lo = x.saturating_sub(snap).max(a + 1);
    let hi = x.saturating_add(snap).min(b.saturating_sub(1));
    (lo..=hi)
        .filter(|&m| {
            let i = m - a;
            segment[i] < segment[i - 1]
                && segment[i] <= segment[i + 1]
                && minimum_prominence(segment, i) >= prominence
        })
        .min_by_key(|&m| (m.abs_diff(x), m))
        .unwrap_or(x)
}

/// Splits `u..=w` at its deepest velocity minima until every piece is at most `max_frames`
/// long or has no minimum to split at that leaves both sides `min_frames` long. Pieces share
/// their boundary frame, so they touch without overlapping; they are pushed in time order.
fn split_long(
    u: usize,
    w: usize,
    speed: &[f64],
    min_frames: f64,
    max_frames: f64,
    prominence: f64,
    out: &mut Vec<(usize, usize)>,
) {
    if ((w - u) as f64) <= max_frames {
        out.push((u, w));
        return;
    }
    let segment = &speed[u..=w];
    let best = (1..segment.len() - 1)
        .filter(|&m| (m as f64) >= min_frames && ((segment.len() - 1 - m) as f64) >= min_frames)
        .filter(|&m| segment[m] < segment[m - 1] && segment[m] <= segment[m + 1])
        .filter(|&m| minimum_prominence(segment, m) >= prominence)
        .min_by(|&x, &y| segment[x].total_cmp(&segment[y]).then(x.cmp(&y)));
    match best {
        Some(m) => {
            split_long(u, u + m, speed, min_frames, max_frames, prominence, out);
            split_long(u + m, w, speed, min_frames, max_frames, prominence, out);
        }
        None => out.push((u, w)),
    }
}

/// The prominence of the local minimum at `m` (as `scipy.signal.find_peaks` defines it for the
/// negated signal): how far the signal rises on each side before it falls below `signal[m]`,
/// the smaller of the two.
fn minimum_prominence(signal: &[f64], m: usize) -> f64 {
    let v = signal[m];
    let mut left = v;
    for &x in signal[..m].iter().rev() {
        if x < v {
            break;
        }
        left = left.max(x);
    }
    let mut right = v;
    for &x in &signal[m + 1..] {
        if x < v {
            break;
        }
        right = right.max(x);
    }
    left.min(right) - v
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Gaussian smoothing per axis with σ = `sigma` frames, the kernel cut at 4σ and the ends
/// mirrored (scipy's `gaussian_filter1d` defaults), so offline prototypes and this agree.
/// Non-finite samples count as the origin.
fn gaussian_smoothed(points: &[[f64; 3]], sigma: f64) -> Vec<[f64; 3]> {
    let clean = |p: [f64; 3]| p.map(|v| if v.is_finite() { v } else { 0.0 });
    if sigma <= 0.0 {
        return points.iter().map(|&p| clean(p)).collect();
    }
    // A kernel wider than the track changes nothing further, so it is capped at the track.
    let radius = (4.0 * sigma + 0.5).min(points.len() as f64) as usize;
    let mut kernel: Vec<f64> = (0..=2 * radius)
        .map(|k| {
            let x = k as f64 - radius as f64;
            (-0.5 * x * x / (sigma * sigma)).exp()
        })
        .collect();
    let total: f64 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    let n = points.len() as isize;
    // Mirror an index into 0..n the way scipy's "reflect" mode does (d c b a | a b c d).
    let mirror = |mut i: isize| -> usize {
        let period = 2 * n;
        i = i.rem_euclid(period);
        if i >= n {
            (period - 1 - i) as usize
        } else {
            i as usize
        }
    };
    (0..n)
        .map(|i| {
            let mut out = [0.0; 3];
            for (k, &weight) in kernel.iter().enumerate() {
                let p = clean(points[mirror(i + k as isize - radius as isize)]);
                for axis in 0..3 {
                    out[axis] += weight * p[axis];
                }
            }
            out
        })
        .collect()
}

/// Where a wrist rests: the per-axis median over the frames in its lowest 10 % of height.
/// Each frame's distance from its rest position: the [`rest_position`] of the frames within
/// `window_frames` of it. Rest positions are found at anchors every half second (and at the last
/// frame) and interpolated linearly between them; a window as long as the recording gives one
/// rest position for all of it.
fn rest_distances(smooth: &[[f64; 3]], window_frames: f64, fps: f64) -> Vec<f64> {
    let n = smooth.len();
    // Also when the window is infinite (or NaN, which `validate` refuses).
    if window_frames.is_nan() || window_frames >= n as f64 {
        let rest = rest_position(smooth);
        return smooth.iter().map(|&p| distance(p, rest)).collect();
    }
    let w = window_frames.round().max(1.0) as usize;
    let hop = ((0.5 * fps).round() as usize).max(1);
    let mut anchors: Vec<usize> = (0..n).step_by(hop).collect();
    if anchors.last() != Some(&(n - 1)) {
        anchors.push(n - 1);
    }
    let rests: Vec<[f64; 3]> = anchors
        .iter()
        .map(|&c| rest_position(&smooth[c.saturating_sub(w)..(c + w + 1).min(n)]))
        .collect();
    let mut out = Vec::with_capacity(n);
    for (k, pair) in anchors.windows(2).enumerate() {
        let (a, b) = (pair[0], pair[1]);
        for (i, &p) in smooth.iter().enumerate().take(b).skip(a) {
            let t = (i - a) as f64 / (b - a) as f64;
            let rest = [0, 1, 2].map(|c| rests[k][c] + (rests[k + 1][c] - rests[k][c]) * t);
            out.push(distance(p, rest));
        }
    }
    out.push(distance(smooth[n - 1], rests[rests.len() - 1]));
    out
}

fn rest_position(points: &[[f64; 3]]) -> [f64; 3] {
    let heights: Vec<f64> = points.iter().map(|p| p[1]).collect();
    let low = quantile(&heights, 0.1);
    let mut rest = [0.0; 3];
    for (axis, value) in rest.iter_mut().enumerate() {
        let coords: Vec<f64> = points
            .iter()
            .filter(|p| p[1] <= low)
            .map(|p| p[axis])
            .collect();
        *value = quantile(&coords, 0.5);
    }
    rest
}

/// The body's size in the track's own unit: the median distance of the wrists from the pelvis
/// (the origin of the body frame). Standing with the arms down this is about 0.25 m.
fn body_scale(left: &[[f64; 3]], right: &[[f64; 3]]) -> f64 {
    let distances: Vec<f64> = left
        .iter()
        .chain(right)
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|&p| distance(p, [0.0; 3]))
        .collect();
    quantile(&distances, 0.5)
}

/// The `q` quantile of the finite values (`stats::quantile`); 0 when there are none, which
/// leaves a motionless or empty track without strokes.
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        0.0
    } else {
        crate::stats::quantile(&sorted, q)
    }
}

/// Fills interior `false` runs shorter than `min_gap` frames.
fn bridge_short_gaps(mask: &mut [bool], min_gap: usize) {
    for (a, b) in runs_of(mask, false) {
        if a > 0 && b + 1 < mask.len() && b - a + 1 < min_gap {
            mask[a..=b].fill(true);
        }
    }
}

/// Inclusive index ranges where `mask` equals `value`.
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
    use proptest::prelude::*;

    const FPS: f64 = 30.0;

    /// Builds a wrist path from waypoints: (seconds to get there, target position). Each move has
    /// the bell-shaped speed profile of a real reach; a waypoint equal to the last is a pause.
    fn path(start: [f64; 3], moves: &[(f64, [f64; 3])]) -> Vec<[f64; 3]> {
        let mut out = vec![start];
        let mut from = start;
        for &(seconds, to) in moves {
            let frames = (seconds * FPS).round() as usize;
            for i in 1..=frames {
                let x = i as f64 / frames as f64;
                // Minimum-jerk profile: 10x³ − 15x⁴ + 6x⁵.
                let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                out.push([0, 1, 2].map(|k| from[k] + (to[k] - from[k]) * s));
            }
            from = to;
        }
        out
    }

    /// Six gestures from a low rest, a slow move (too slow to be a movement) to a rest 0.6
    /// higher, ten more gestures from there: (track, each gesture's stroke span in seconds, the
    /// time the move to the higher rest ends).
    fn track_with_a_moving_rest() -> (WristTrack, Vec<(f64, f64)>, f64) {
        let low = [0.2, -0.6, 0.1];
        let high = [0.2, 0.0, 0.1];
        let mut moves = Vec::new();
        let mut strokes = Vec::new();
        let (mut t, mut moved_s) = (0.0, 0.0);
        for cycle in 0..16 {
            let rest = if cycle < 6 { low } else { high };
            if cycle == 6 {
                moves.push((3.0, high));
                t += 3.0;
                moved_s = t;
            }
            let out = [rest[0] + 0.05, rest[1] + 0.35, rest[2] + 0.25];
            let side = [out[0] - 0.3, out[1], out[2]];
            moves.extend([
                (0.5, out),
                (0.5, side),
                (0.5, out),
                (0.5, rest),
                (3.0, rest),
            ]);
            strokes.push((t + 0.5, t + 1.5));
            t += 5.0;
        }
        let right = path(low, &moves);
        let left = vec![[-0.2, -0.6, 0.1]; right.len()];
        let track = WristTrack {
            fps: FPS,
            left,
            right,
        };
        (track, strokes, moved_s)
    }

    #[test]
    fn a_rest_that_moves_over_the_recording_is_still_a_rest() {
        let (track, truth, moved_s) = track_with_a_moving_rest();
        // Which gestures come out as strokes trimmed to their span (±0.2 s).
        let trimmed = |settings: &AutoStrokeSettings| -> Vec<bool> {
            let strokes = auto_strokes(&track, settings);
            truth
                .iter()
                .map(|&(a, b)| {
                    strokes
                        .iter()
                        .any(|s| (s.start_s - a).abs() <= 0.2 && (s.end_s - b).abs() <= 0.2)
                })
                .collect()
        };
        // The rest found near each frame: every gesture before the move, and every one more than
        // a window after it (within a window the old rest's frames are still the lowest).
        let local = AutoStrokeSettings::default();
        let found = trimmed(&local);
        for (k, (&(start_s, _), &ok)) in truth.iter().zip(&found).enumerate() {
            let settled = k < 6 || start_s >= moved_s + local.rest_window_s;
            assert!(ok || !settled, "gesture {k} at {start_s} s: {found:?}");
        }
        assert!(found.iter().filter(|&&ok| ok).count() >= 13, "{found:?}");
        // One rest for the whole recording (the lowest frames): the later rests look like holds,
        // so their gestures keep preparation and retraction.
        let one_rest = AutoStrokeSettings {
            rest_window_s: f64::INFINITY,
            ..AutoStrokeSettings::default()
        };
        let found = trimmed(&one_rest);
        assert_eq!(found, [[true; 6].as_slice(), &[false; 10]].concat());
    }

    const REST: [f64; 3] = [0.2, -0.05, 0.1];
    const GESTURE: [f64; 3] = [0.25, 0.35, 0.35];
    const SIDE: [f64; 3] = [-0.05, 0.35, 0.35];

    fn still(n: usize) -> Vec<[f64; 3]> {
        vec![[-0.2, -0.05, 0.1]; n]
    }

    fn iou(s: &StrokeInterval, (a, b): (f64, f64)) -> f64 {
        let inter = (s.end_s.min(b) - s.start_s.max(a)).max(0.0);
        inter / (s.end_s.max(b) - s.start_s.min(a))
    }

    #[test]
    fn strokes_between_preparation_hold_and_retraction_are_found() {
        // rest 1 s → preparation 0.5 s → stroke 0.4 s → hold 0.6 s → stroke 0.4 s
        // → retraction 0.5 s → rest 1 s
        let right = path(
            REST,
            &[
                (1.0, REST),
                (0.5, GESTURE),
                (0.4, SIDE),
                (0.6, SIDE),
                (0.4, GESTURE),
                (0.5, REST),
                (1.0, REST),
            ],
        );
        let track = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right,
        };
        let strokes = auto_strokes(&track, &AutoStrokeSettings::default());
        assert_eq!(strokes.len(), 2, "{strokes:?}");
        for (s, truth) in strokes.iter().zip([(1.5, 1.9), (2.5, 2.9)]) {
            assert!(iou(s, truth) >= 0.5, "{s:?} vs {truth:?}");
            assert_eq!(s.hand, Hand::Right);
        }
        // Neither the resting hand nor the rests produce anything before or after.
        assert!(
            strokes[0].start_s > 1.0 && strokes[1].end_s < 3.4,
            "{strokes:?}"
        );
    }

    #[test]
    fn a_long_repeated_movement_is_split_into_single_movements() {
        // Five beats of 0.5 s between holds: 2.5 s, longer than max_stroke_s.
        let mut moves = vec![(1.0, REST), (0.5, GESTURE), (0.5, GESTURE)];
        for k in 0..5 {
            moves.push((0.5, if k % 2 == 0 { SIDE } else { GESTURE }));
        }
        moves.extend([(0.5, SIDE), (0.5, REST), (1.0, REST)]);
        let right = path(REST, &moves);
        let track = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right,
        };
        let settings = AutoStrokeSettings::default();
        let strokes = auto_strokes(&track, &settings);
        assert!(strokes.len() >= 2, "{strokes:?}");
        let covered: f64 = strokes.iter().map(|s| s.end_s - s.start_s).sum();
        assert!(covered >= 2.0, "the beats stay covered: {strokes:?}");
        for s in &strokes {
            assert!(s.end_s - s.start_s <= settings.max_stroke_s + 1e-9, "{s:?}");
        }
        for pair in strokes.windows(2) {
            assert!(pair[0].end_s <= pair[1].start_s, "{pair:?}");
        }
    }

    #[test]
    fn single_movement_settings_give_one_stroke_per_beat() {
        let mut moves = vec![(1.0, REST), (0.5, GESTURE), (0.5, GESTURE)];
        for k in 0..5 {
            moves.push((0.5, if k % 2 == 0 { SIDE } else { GESTURE }));
        }
        moves.extend([(0.5, SIDE), (0.5, REST), (1.0, REST)]);
        let right = path(REST, &moves);
        let track = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right,
        };
        let settings = AutoStrokeSettings::single_movements();
        let strokes = auto_strokes(&track, &settings);
        assert!(strokes.len() >= 4, "{strokes:?}");
        for s in &strokes {
            assert!(s.end_s - s.start_s <= settings.max_stroke_s + 1e-9, "{s:?}");
        }
        // Each beat starts and ends at a velocity minimum: the cuts fall where one beat meets the
        // next, 0.5 s apart.
        for pair in strokes.windows(2) {
            let cut = pair[0].end_s;
            let nearest = ((cut - 2.0) / 0.5).round() * 0.5 + 2.0;
            assert!((cut - nearest).abs() < 0.1, "{strokes:?}");
        }
    }

    #[test]
    fn a_motionless_track_has_no_strokes() {
        let track = WristTrack {
            fps: FPS,
            left: still(100),
            right: path(REST, &[(3.0, REST)]),
        };
        assert!(auto_strokes(&track, &AutoStrokeSettings::default()).is_empty());
    }

    #[test]
    fn sensor_jitter_alone_is_not_a_stroke() {
        // ±1 mm of deterministic jitter on resting wrists: far below a gesture's speed.
        let jitter = |k: usize| {
            let mut p = REST;
            p[0] += 0.001 * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
            p[1] += 0.001 * ((k * 104729 % 11) as f64 / 5.0 - 1.0);
            p
        };
        let track = WristTrack {
            fps: FPS,
            left: (0..300).map(|k| jitter(k + 3)).collect(),
            right: (0..300).map(jitter).collect(),
        };
        assert!(auto_strokes(&track, &AutoStrokeSettings::default()).is_empty());
    }

    #[test]
    fn units_do_not_change_the_result() {
        let right = path(
            REST,
            &[
                (0.5, REST),
                (0.5, GESTURE),
                (0.5, SIDE),
                (0.5, SIDE),
                (0.6, REST),
                (0.5, REST),
            ],
        );
        let metres = WristTrack {
            fps: FPS,
            left: still(right.len()),
            right,
        };
        let centimetres = WristTrack {
            fps: FPS,
            left: metres.left.iter().map(|p| p.map(|v| v * 100.0)).collect(),
            right: metres.right.iter().map(|p| p.map(|v| v * 100.0)).collect(),
        };
        let settings = AutoStrokeSettings::default();
        let a = auto_strokes(&metres, &settings);
        assert!(!a.is_empty());
        assert_eq!(a, auto_strokes(&centimetres, &settings));
    }

    #[test]
    fn both_hands_moving_together_is_a_both_stroke() {
        let right = path(
            REST,
            &[
                (0.8, REST),
                (0.5, GESTURE),
                (0.5, SIDE),
                (0.5, SIDE),
                (0.5, REST),
                (0.8, REST),
            ],
        );
        let left: Vec<[f64; 3]> = right.iter().map(|p| [-p[0], p[1], p[2]]).collect();
        let track = WristTrack {
            fps: FPS,
            left,
            right,
        };
        let strokes = auto_strokes(&track, &AutoStrokeSettings::default());
        assert_eq!(strokes.len(), 1, "{strokes:?}");
        assert_eq!(strokes[0].hand, Hand::Both);
    }

    #[test]
    fn a_bad_frame_rate_gives_no_strokes_instead_of_a_panic() {
        let right = path(REST, &[(0.5, REST), (0.5, GESTURE), (0.5, REST)]);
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
        let bad = AutoStrokeSettings {
            max_stroke_s: 0.1,
            ..AutoStrokeSettings::default()
        };
        assert_eq!(bad.validate().expect_err("max < min").name, "max_stroke_s");
        assert!(AutoStrokeSettings::default().validate().is_ok());
        let never_split = AutoStrokeSettings {
            max_stroke_s: f64::INFINITY,
            ..AutoStrokeSettings::default()
        };
        assert!(never_split.validate().is_ok());
    }

    #[test]
    fn gaussian_smoothing_keeps_constants_and_matches_scipy() {
        let flat = vec![[1.5, -2.0, 0.25]; 9];
        let out = gaussian_smoothed(&flat, 1.5);
        assert!(
            out.iter().all(|p| *p == out[0]),
            "a still wrist stays exactly still"
        );
        assert!((0..3).all(|k| (out[0][k] - flat[0][k]).abs() < 1e-12));
        // scipy.ndimage.gaussian_filter1d(unit impulse at 10 of 21, 1.5)[10] = 0.2660
        let mut impulse = vec![[0.0; 3]; 21];
        impulse[10] = [1.0, 0.0, 0.0];
        let out = gaussian_smoothed(&impulse, 1.5);
        assert!((out[10][0] - 0.2660).abs() < 1e-4, "{}", out[10][0]);
        assert!((out[8][0] - 0.1093).abs() < 1e-4, "{}", out[8][0]);
    }

    proptest! {
        #[test]
        fn strokes_are_ordered_disjoint_and_inside_the_track(
            moves in proptest::collection::vec(
                (0.1f64..1.2, -0.5f64..0.5, -0.3f64..0.6, -0.2f64..0.5, any::<bool>()),
                1..14,
            ),
        ) {
            let targets: Vec<(f64, [f64; 3])> = moves
                .iter()
                .map(|&(t, x, y, z, pause)| (t, if pause { REST } else { [x, y, z] }))
                .collect();
            let right = path(REST, &targets);
            let left: Vec<[f64; 3]> = right.iter().rev().map(|p| [-p[0], p[1], p[2]]).collect();
            let duration = (right.len() - 1) as f64 / FPS;
            let track = WristTrack { fps: FPS, left, right };
            let settings = AutoStrokeSettings::default();
            let strokes = auto_strokes(&track, &settings);
            for s in &strokes {
                prop_assert!(s.start_s >= 0.0 && s.end_s <= duration + 1e-9, "{s:?}");
                prop_assert!(s.end_s - s.start_s >= settings.min_stroke_s - 1e-9, "{s:?}");
            }
            for pair in strokes.windows(2) {
                prop_assert!(pair[0].end_s <= pair[1].start_s, "{pair:?}");
            }
        }

        #[test]
        fn arbitrary_coordinates_never_panic(
            points in proptest::collection::vec(
                prop_oneof![any::<f64>(), -10.0f64..10.0], 0..120,
            ),
            fps in prop_oneof![Just(30.0), any::<f64>()],
        ) {
            let frames: Vec<[f64; 3]> = points.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            let track = WristTrack { fps, left: frames.clone(), right: frames.iter().rev().copied().collect() };
            let _ = auto_strokes(&track, &AutoStrokeSettings::default());
        }
    }
}
