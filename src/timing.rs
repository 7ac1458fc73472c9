//! Gesture timing (paper §3.2): pitch peaks → [`GestureSlot`]s.
//!
//! Peaks follow MATLAB `findpeaks` semantics on the pitch contour in Hz
//! (`shared/docs/audio-features-spec.md` §C): unvoiced frames are NaN and break peaks, plateaus
//! report their first sample, prominence is measured within the peak's own voiced run (the
//! project's rule for unvoiced gaps), the prominence filter runs first and the tallest-first
//! minimum-distance rule last. Each surviving peak becomes a slot: its feature window and the room
//! a stroke may take around it, as `docs/architecture.md` §1 "Timing" defines them.

use serde::Serialize;

use crate::pitch::PitchTrack;
use crate::tuning;

/// Share of a stroke (and of a feature window) that lies before its pitch peak.
pub const STROKE_SHARE_BEFORE_PEAK: f64 = 0.55;

/// Feature window of a slot whose peak has no neighbour: 2 × the default minimum distance.
pub const LONE_PEAK_WINDOW_S: f64 = 2.2;

/// Gap kept between consecutive strokes, in seconds.
pub const MIN_STROKE_GAP_S: f64 = 0.1;

/// Peak-picking settings (the paper's defaults, tunable per request).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakSettings {
    /// Minimum prominence in Hz (≥ 0).
    pub prominence_hz: f64,
    /// Peaks this close (inclusive) to a taller one are dropped, in seconds (0.1–10).
    pub min_distance_s: f64,
}

impl Default for PeakSettings {
    fn default() -> Self {
        Self {
            prominence_hz: tuning::PEAK_PROMINENCE.default_number(),
            min_distance_s: tuning::PEAK_MIN_DISTANCE_S.default_number(),
        }
    }
}

/// A setting outside its allowed range (the ranges of [`tuning`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(transparent)]
pub struct TimingError(#[from] pub tuning::Invalid);

impl PeakSettings {
    /// Checks the ranges of `docs/architecture.md` §3 ([`tuning`]).
    ///
    /// # Errors
    /// The first setting out of range.
    pub fn validate(&self) -> Result<(), TimingError> {
        tuning::PEAK_PROMINENCE.check(self.prominence_hz)?;
        tuning::PEAK_MIN_DISTANCE_S.check(self.min_distance_s)?;
        Ok(())
    }
}

/// A pitch peak that survived both filters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PitchPeak {
    /// Frame index in the pitch track.
    #[serde(skip)]
    pub frame: usize,
    /// Frame centre, in seconds.
    pub time_s: f64,
    /// F0 at the peak, in Hz.
    pub f0_hz: f64,
    /// Prominence within the peak's voiced run, in Hz.
    pub prominence_hz: f64,
}

/// A closed time interval in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Start, in seconds.
    pub start_s: f64,
    /// End, in seconds.
    pub end_s: f64,
}

impl Interval {
    /// `end_s − start_s`.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// One gesture slot: where a stroke goes and which speech describes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GestureSlot {
    /// The pitch peak the stroke is timed to.
    pub pitch_peak_s: f64,
    /// The speech whose features predict the slot's parameters: W = 2 × the distance to the
    /// nearest other peak ([`LONE_PEAK_WINDOW_S`] for a lone peak), 55 % before the peak,
    /// clipped to the audio.
    pub window: Interval,
    /// The longest stroke that fits, with the previous stroke taken at the end of its own room
    /// (the bound before any stroke is chosen; synthesis recomputes it with the chosen stroke's
    /// real end through [`stroke_room`] and [`max_stroke_s`]).
    pub max_stroke_s: f64,
    /// Where the next peak is, if any (the room's right bound depends on it).
    #[serde(skip)]
    pub next_peak_s: Option<f64>,
    /// The feature window's full length W before clipping.
    #[serde(skip)]
    pub window_length_s: f64,
}

/// The result of [`slots`]: peaks and the slots placed at them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Timing {
    /// Surviving pitch peaks in time order.
    pub peaks: Vec<PitchPeak>,
    /// One slot per peak, in time order.
    pub slots: Vec<GestureSlot>,
}

/// Peaks of the pitch contour, then one slot per peak.
///
/// # Errors
/// Settings outside their ranges.
pub fn slots(
    track: &PitchTrack,
    audio_duration_s: f64,
    settings: &PeakSettings,
) -> Result<Timing, TimingError> {
    settings.validate()?;
    let peaks = pitch_peaks(track, settings);
    let times: Vec<f64> = peaks.iter().map(|p| p.time_s).collect();
    let slots = slots_at_peaks(&times, audio_duration_s);
    Ok(Timing { peaks, slots })
}

/// The peaks of `track` under `settings` (unvoiced frames break peaks).
pub fn pitch_peaks(track: &PitchTrack, settings: &PeakSettings) -> Vec<PitchPeak> {
    let contour: Vec<f64> = track
        .f0_hz
        .iter()
        .map(|&f| if f > 0.0 { f } else { f64::NAN })
        .collect();
    let distance_frames = snap_to_integer(settings.min_distance_s / track.time_step_s);
    find_peaks(&contour, settings.prominence_hz, distance_frames)
        .into_iter()
        .map(|(frame, prominence_hz)| PitchPeak {
            frame,
            time_s: track.frame_time_s(frame),
            f0_hz: contour[frame],
            prominence_hz,
        })
        .collect()
}

/// `x` rounded when it is within 1e-6 of an integer, so that 1.1 s / 0.01 s is 110 frames.
fn snap_to_integer(x: f64) -> f64 {
    if (x - x.round()).abs() < 1e-6 {
        x.round()
    } else {
        x
    }
}

/// MATLAB `findpeaks(y, 'MinPeakProminence', p, 'MinPeakDistance', d)` on samples, with NaN as
/// a border that also bounds each peak's prominence: `(index, prominence)` in index order.
pub fn find_peaks(y: &[f64], min_prominence: f64, min_distance: f64) -> Vec<(usize, f64)> {
    let mut peaks: Vec<(usize, f64)> = local_maxima(y)
        .into_iter()
        .map(|i| (i, prominence_within_run(y, i)))
        .filter(|&(_, prominence)| prominence >= min_prominence)
        .collect();
    if min_distance > 0.0 && peaks.len() > 1 {
        // Tallest first; the stable sort keeps equal heights left to right, so the leftmost wins.
        let mut by_height: Vec<usize> = (0..peaks.len()).collect();
        by_height.sort_by(|&a, &b| y[peaks[b].0].total_cmp(&y[peaks[a].0]));
        let mut deleted = vec![false; peaks.len()];
        for &k in &by_height {
            if deleted[k] {
                continue;
            }
            let at = peaks[k].0;
            for (j, &(other, _)) in peaks.iter().enumerate() {
                if j != k && (other.abs_diff(at) as f64) <= min_distance {
                    deleted[j] = true;
                }
            }
        }
        let mut kept = deleted.iter();
        peaks.retain(|_| !kept.next().copied().unwrap_or(true));
    }
    peaks
}

/// Indices of MATLAB-style local maxima: the first sample of each run of equal values that is
/// entered rising and left falling; the ends and NaN neighbours never make a peak.
fn local_maxima(y: &[f64]) -> Vec<usize> {
    let mut maxima = Vec::new();
    // Walk runs of equal values; `rising` says whether the last change went up (NaN resets it).
    let mut rising = false;
    let mut run_start = 0usize;
    let mut i = 0usize;
    while i < y.len() {
        let v = y[i];
        let mut j = i + 1;
        while j < y.len() && y[j] == v {
            j += 1;
        }
        if v.is_nan() {
            rising = false;
        } else {
            let next = y.get(j).copied();
            if rising && next.is_some_and(|n| n < v) {
                maxima.push(run_start);
            }
            rising = next.is_some_and(|n| n > v);
        }
        i = j;
        run_start = j;
    }
    maxima
}

/// Prominence of the peak at `i`: the horizontal line from the peak runs each way until the
/// signal rises above it, a NaN (the edge of the voiced run) or the end; the higher of the two
/// minima on the way is the reference.
fn prominence_within_run(y: &[f64], i: usize) -> f64 {
    let peak = y[i];
    let side_min = |range: &mut dyn Iterator<Item = usize>| {
        let mut lowest = peak;
        for k in range {
            let v = y[k];
            if v.is_nan() || v > peak {
                break;
            }
            lowest = lowest.min(v);
        }
        lowest
    };
    let left = side_min(&mut (0..i).rev());
    let right = side_min(&mut (i + 1..y.len()));
    peak - left.max(right)
}

/// The slots for peaks at `peak_times_s` (ascending) in audio of `audio_duration_s`.
pub fn slots_at_peaks(peak_times_s: &[f64], audio_duration_s: f64) -> Vec<GestureSlot> {
    let mut previous_room_end: Option<f64> = None;
    (0..peak_times_s.len())
        .map(|k| {
            let p = peak_times_s[k];
            let prev = k.checked_sub(1).map(|j| peak_times_s[j]);
            let next = peak_times_s.get(k + 1).copied();
            let nearest = [prev.map(|q| p - q), next.map(|q| q - p)]
                .into_iter()
                .flatten()
                .fold(f64::INFINITY, f64::min);
            let w = if nearest.is_finite() {
                2.0 * nearest
            } else {
                LONE_PEAK_WINDOW_S
            };
            let window = Interval {
                start_s: (p - STROKE_SHARE_BEFORE_PEAK * w).max(0.0),
                end_s: (p + (1.0 - STROKE_SHARE_BEFORE_PEAK) * w).min(audio_duration_s),
            };
            let room = stroke_room(p, previous_room_end, next, audio_duration_s);
            previous_room_end = Some(room.end_s);
            GestureSlot {
                pitch_peak_s: p,
                window,
                max_stroke_s: max_stroke_s(w, p, room),
                next_peak_s: next,
                window_length_s: w,
            }
        })
        .collect()
}

/// Where a stroke timed to the peak at `p` may lie: after the previous stroke's end plus
/// [`MIN_STROKE_GAP_S`], and before the point that leaves the next stroke its 55 % before its
/// own peak (the audio end for the last peak).
pub fn stroke_room(
    p: f64,
    previous_stroke_end_s: Option<f64>,
    next_peak_s: Option<f64>,
    audio_duration_s: f64,
) -> Interval {
    let start_s = previous_stroke_end_s.map_or(0.0, |e| (e + MIN_STROKE_GAP_S).max(0.0));
    let end_s = next_peak_s.map_or(audio_duration_s, |q| {
        p + (1.0 - STROKE_SHARE_BEFORE_PEAK) * (q - p)
    });
    Interval { start_s, end_s }
}

/// The longest stroke placed 55 % before `p` that stays inside `room` and is no longer than the
/// feature window `w` (0 when none fits).
pub fn max_stroke_s(w: f64, p: f64, room: Interval) -> f64 {
    let before = (p - room.start_s) / STROKE_SHARE_BEFORE_PEAK;
    let after = (room.end_s - p) / (1.0 - STROKE_SHARE_BEFORE_PEAK);
    w.min(before).min(after).max(0.0)
}

/// Where a stroke of `duration_s` goes for the peak at `p`.
pub fn place_stroke(p: f64, duration_s: f64) -> Interval {
    Interval {
        start_s: p - STROKE_SHARE_BEFORE_PEAK * duration_s,
        end_s: p + (1.0 - STROKE_SHARE_BEFORE_PEAK) * duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAN: f64 = f64::NAN;

    fn indices(peaks: &[(usize, f64)]) -> Vec<usize> {
        peaks.iter().map(|p| p.0).collect()
    }

    #[test]
    fn a_plateau_is_reported_at_its_first_sample() {
        let y = [0.0, 1.0, 3.0, 3.0, 3.0, 1.0, 0.0];
        assert_eq!(indices(&find_peaks(&y, 0.0, 0.0)), vec![2]);
    }

    #[test]
    fn a_plateau_that_keeps_rising_is_not_a_peak() {
        let y = [0.0, 2.0, 2.0, 3.0, 1.0];
        assert_eq!(indices(&find_peaks(&y, 0.0, 0.0)), vec![3]);
    }

    #[test]
    fn ends_and_nan_neighbours_never_make_peaks() {
        assert!(find_peaks(&[3.0, 1.0, 2.0], 0.0, 0.0).is_empty());
        assert!(find_peaks(&[0.0, 1.0, NAN, 1.0, 0.0], 0.0, 0.0).is_empty());
        assert_eq!(
            indices(&find_peaks(&[NAN, 1.0, 2.0, 1.0, NAN], 0.0, 0.0)),
            vec![2]
        );
    }

    #[test]
    fn equal_heights_keep_the_leftmost_and_the_distance_bound_is_inclusive() {
        // MATLAB: findpeaks([0 1 0 1 0], 'MinPeakDistance', 2) gives one peak, the first.
        let y = [0.0, 1.0, 0.0, 1.0, 0.0];
        assert_eq!(indices(&find_peaks(&y, 0.0, 2.0)), vec![1]);
        assert_eq!(indices(&find_peaks(&y, 0.0, 1.9)), vec![1, 3]);
    }

    #[test]
    fn the_tallest_peak_wins_the_distance_rule() {
        let y = [0.0, 1.0, 0.0, 5.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        assert_eq!(indices(&find_peaks(&y, 0.0, 2.0)), vec![3, 9]);
    }

    #[test]
    fn prominence_stops_at_unvoiced_frames_and_at_higher_ground() {
        // Peak 4 at index 2 inside a voiced run bounded by NaN: its own run's minimum is 3.
        let y = [NAN, 3.0, 4.0, 3.5, NAN, 0.0, 10.0, 0.0];
        let peaks = find_peaks(&y, 0.0, 0.0);
        assert_eq!(indices(&peaks), vec![2, 6]);
        assert_eq!(peaks[0].1, 4.0 - 3.5);
        assert_eq!(peaks[1].1, 10.0);
        // A higher peak to the left bounds the line: reference = max(min left, min right).
        let y = [0.0, 9.0, 2.0, 5.0, 1.0, 0.0];
        let peaks = find_peaks(&y, 0.0, 0.0);
        assert_eq!(peaks[1], (3, 5.0 - 2.0));
    }

    #[test]
    fn low_prominence_peaks_are_removed_before_the_distance_rule() {
        // The shoulder at 4 (9.9, prominence 0.2) is taller than the peak at 6 and within 2
        // samples of it: applied first, the distance rule would let it delete that peak.
        let y = [0.0, 10.0, 9.7, 9.8, 9.9, 0.0, 5.0, 0.0];
        assert_eq!(indices(&find_peaks(&y, 0.5, 2.0)), vec![1, 6]);
        let y = [0.0, 4.0, 0.0, 6.0, 5.8, 5.9, 0.0];
        assert_eq!(indices(&find_peaks(&y, 0.5, 1.0)), vec![1, 3]);
    }

    #[test]
    fn windows_and_room_follow_the_architecture_example() {
        // architecture.md §5: peaks at 1.92 and 3.40 s → W = 2.96 s, window [0.292, 3.252].
        let slots = slots_at_peaks(&[1.92, 3.40], 10.0);
        let first = &slots[0];
        assert!((first.window_length_s - 2.96).abs() < 1e-12);
        assert!((first.window.start_s - (1.92 - 0.55 * 2.96)).abs() < 1e-12);
        assert!((first.window.end_s - (1.92 + 0.45 * 2.96)).abs() < 1e-12);
        // Room [0, 1.92 + 0.45·1.48]: L_max = min(2.96, 1.92/0.55, 1.48) = 1.48.
        assert!((first.max_stroke_s - 1.48).abs() < 1e-12);
        // The last peak's room ends at the audio end; its left bound is the first room's end + 0.1.
        let left = 1.92 + 0.45 * 1.48 + 0.1;
        let expected = 2.96f64.min((3.40 - left) / 0.55).min((10.0 - 3.40) / 0.45);
        assert!((slots[1].max_stroke_s - expected).abs() < 1e-12);
    }

    #[test]
    fn a_lone_peak_gets_the_default_window_clipped_to_the_audio() {
        let slots = slots_at_peaks(&[0.5], 1.2);
        assert_eq!(slots[0].window_length_s, LONE_PEAK_WINDOW_S);
        assert_eq!(slots[0].window.start_s, 0.0);
        assert_eq!(slots[0].window.end_s, 1.2);
        assert!((slots[0].max_stroke_s - (0.5f64 / 0.55).min(0.7 / 0.45)).abs() < 1e-12);
    }

    #[test]
    fn a_stroke_placed_at_its_maximum_stays_inside_its_room() {
        let times = [0.7, 1.9, 3.05, 4.4, 6.0];
        let slots = slots_at_peaks(&times, 6.5);
        let mut previous_end: Option<f64> = None;
        for (k, slot) in slots.iter().enumerate() {
            let room = stroke_room(slot.pitch_peak_s, previous_end, slot.next_peak_s, 6.5);
            let l = max_stroke_s(slot.window_length_s, slot.pitch_peak_s, room);
            let stroke = place_stroke(slot.pitch_peak_s, l);
            assert!(stroke.start_s >= room.start_s - 1e-12, "slot {k}");
            assert!(stroke.end_s <= room.end_s + 1e-12, "slot {k}");
            if let Some(e) = previous_end {
                assert!(stroke.start_s >= e + MIN_STROKE_GAP_S - 1e-12, "slot {k}");
            }
            previous_end = Some(stroke.end_s);
        }
    }

    #[test]
    fn settings_out_of_range_are_refused() {
        let bad = PeakSettings {
            prominence_hz: -1.0,
            ..PeakSettings::default()
        };
        let e = bad.validate().unwrap_err();
        assert_eq!(e.0.name, "peak_prominence");
        let bad = PeakSettings {
            min_distance_s: 0.05,
            ..PeakSettings::default()
        };
        let e = bad.validate().unwrap_err();
        assert_eq!(e.0.name, "peak_min_distance_s");
        assert!(e.to_string().contains("between 0.1 and 10 s, got 0.05"));
        assert!(PeakSettings::default().validate().is_ok());
    }

    #[test]
    fn the_minimum_distance_is_counted_in_frames() {
        // Peaks exactly 110 frames (1.1 s) apart: the lower one goes.
        let mut f0 = vec![0.0; 300];
        for (i, v) in f0.iter_mut().enumerate().take(290).skip(10) {
            *v = 100.0 + (i as f64 * 0.05).sin();
        }
        f0[50] = 130.0;
        f0[160] = 120.0;
        let track = PitchTrack {
            first_frame_s: 0.02,
            time_step_s: 0.01,
            f0_hz: f0,
        };
        let frames: Vec<usize> = pitch_peaks(&track, &PeakSettings::default())
            .iter()
            .map(|p| p.frame)
            .collect();
        assert!(frames.contains(&50));
        assert!(!frames.contains(&160));
    }

    mod placement {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(400))]

            /// Sequential placement as the pipeline does it: each stroke takes any duration up to
            /// the slot's L_max given the previous stroke's real end.
            #[test]
            fn placed_strokes_never_overlap_and_stay_in_their_room(
                gaps in proptest::collection::vec(0.05f64..4.0, 1..30),
                fractions in proptest::collection::vec(0.0f64..=1.0, 30),
                tail in 0.0f64..3.0,
            ) {
                let mut times = Vec::new();
                let mut t = 0.0;
                for g in &gaps {
                    t += g;
                    times.push(t);
                }
                let duration = t + tail;
                let slots = slots_at_peaks(&times, duration);
                let mut previous_end: Option<f64> = None;
                for (k, slot) in slots.iter().enumerate() {
                    prop_assert!(slot.window.start_s >= 0.0 && slot.window.end_s <= duration);
                    prop_assert!(slot.window.start_s <= slot.pitch_peak_s);
                    prop_assert!(slot.pitch_peak_s <= slot.window.end_s);
                    let room = stroke_room(slot.pitch_peak_s, previous_end, slot.next_peak_s, duration);
                    let l_max = max_stroke_s(slot.window_length_s, slot.pitch_peak_s, room);
                    prop_assert!(l_max <= slot.window_length_s + 1e-12);
                    if l_max < 0.2 {
                        continue; // dropped, as the pipeline drops it
                    }
                    let stroke = place_stroke(slot.pitch_peak_s, 0.2 + fractions[k] * (l_max - 0.2));
                    prop_assert!(stroke.start_s >= room.start_s - 1e-9);
                    prop_assert!(stroke.end_s <= room.end_s + 1e-9);
                    prop_assert!(stroke.start_s >= 0.0 - 1e-9 && stroke.end_s <= duration + 1e-9);
                    if let Some(e) = previous_end {
                        prop_assert!(stroke.start_s >= e + MIN_STROKE_GAP_S - 1e-9);
                    }
                    previous_end = Some(stroke.end_s);
                }
            }
        }
    }
}
