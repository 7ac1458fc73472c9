//! Contour smoothing and the openSMILE functionals GeMAPS uses: moments (amean, stddevNorm),
//! percentiles, Peaks2 (rising/falling slopes, peaks per second) and the voiced/unvoiced segment
//! statistics (audio-features-spec.md §B.4–B.5, checked against openSMILE 3.0.2's
//! functionalPeaks2.cpp and functionalSegments.cpp).

/// Frame period of every LLD contour, seconds.
pub const FRAME_S: f64 = 0.01;

/// 3-frame moving average with the first and last frame replicated at the edges (`sma3`).
pub fn sma3(x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let n = x.len();
    for i in 0..n {
        let a = x[i.saturating_sub(1)];
        let c = x[(i + 1).min(n - 1)];
        out.push((a + x[i] + c) / 3.0);
    }
}

/// 3-frame moving average over non-zero frames only; zeros stay zero (`sma3nz`).
pub fn sma3nz(x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let n = x.len();
    for i in 0..n {
        if x[i] == 0.0 {
            out.push(0.0);
            continue;
        }
        let mut s = x[i];
        let mut k = 1.0;
        for v in [x[i.saturating_sub(1)], x[(i + 1).min(n - 1)]] {
            if v != 0.0 {
                s += v;
                k += 1.0;
            }
        }
        out.push(s / k);
    }
}

/// Arithmetic mean; 0 for no frames.
pub fn amean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Population standard deviation divided by the signed mean (σ when the mean is 0; 0 when σ is).
pub fn stddev_norm(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let m = amean(x);
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64;
    let sd = if var > 0.0 { var.sqrt() } else { 0.0 };
    if sd == 0.0 {
        0.0
    } else if m == 0.0 {
        sd
    } else {
        sd / m
    }
}

/// Linearly interpolated percentile `p` (0–1) of sorted values.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => 0.0,
        1 => sorted[0],
        n => {
            let pos = p * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            let f = pos - lo as f64;
            sorted[lo] * (1.0 - f) + sorted[hi] * f
        }
    }
}

/// Results of the Peaks2 functional.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Peaks2 {
    /// Maxima left after the threshold and alternation passes.
    pub num_peaks: usize,
    /// Mean rising slope, units per second.
    pub mean_rising: f64,
    /// Standard deviation of the rising slopes.
    pub stddev_rising: f64,
    /// Mean falling slope (positive for a fall, except the end-slope quirk).
    pub mean_falling: f64,
    /// Standard deviation of the falling slopes.
    pub stddev_falling: f64,
}

#[derive(Clone, Copy)]
struct Ext {
    is_max: bool,
    y: f64,
    x: usize,
    alive: bool,
}

/// openSMILE's Peaks2 with relThresh 0.1 (absolute threshold 0.1·range), reproducing its list
/// passes and slope quirks. `list` is scratch space.
pub fn peaks2(x: &[f64], list: &mut Vec<Ext2>) -> Peaks2 {
    let n = x.len();
    let mut res = Peaks2::default();
    if n == 0 {
        return res;
    }
    let (min, max) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let th = 0.1 * (max - min);
    let below = |d: f64| d < th;
    list.clear();
    for i in 2..n.saturating_sub(2) {
        if x[i] > x[i - 1] && x[i] > x[i + 1] {
            list.push(Ext2(Ext {
                is_max: true,
                y: x[i],
                x: i,
                alive: true,
            }));
        } else if x[i] < x[i - 1] && x[i] < x[i + 1] {
            list.push(Ext2(Ext {
                is_max: false,
                y: x[i],
                x: i,
                alive: true,
            }));
        }
    }
    // Pass A: minimum rise/fall.
    let (mut last_val, mut last_min, mut last_max) = (x[0], x[0], x[0]);
    let mut min_flag = false;
    let mut last_max_idx: Option<usize> = None;
    for k in 0..list.len() {
        let e = list[k].0;
        if e.is_max {
            if below((e.y - last_val).abs()) {
                if below(e.y - last_min) {
                    list[k].0.alive = false;
                } else {
                    if e.y > last_max * 1.05 {
                        if let Some(p) = last_max_idx {
                            list[p].0.alive = false;
                        }
                        last_max = e.y;
                        last_max_idx = Some(k);
                    } else if min_flag {
                        last_max = e.y;
                        last_max_idx = Some(k);
                    } else {
                        list[k].0.alive = false;
                    }
                    min_flag = false;
                }
            } else {
                min_flag = false;
                last_max = e.y;
                last_max_idx = Some(k);
            }
        } else if !below((e.y - last_val).abs()) {
            min_flag = true;
            last_min = e.y;
        }
        last_val = e.y;
    }
    list.retain(|e| e.0.alive);
    // Pass B: a minimum must lie clearly below the preceding maximum.
    let mut last_max = x[0];
    for e in list.iter_mut() {
        if e.0.is_max {
            last_max = e.0.y;
        } else if below(last_max - e.0.y) {
            e.0.alive = false;
        }
    }
    list.retain(|e| e.0.alive);
    // Pass C: alternate, keeping the lowest of consecutive minima and highest of maxima.
    let mut min_flag = false;
    let mut init = true;
    let (mut last_min, mut last_max) = (x[0], x[0]);
    let (mut last_min_idx, mut last_max_idx) = (0usize, 0usize);
    for k in 0..list.len() {
        let e = list[k].0;
        if !e.is_max {
            if !min_flag || init {
                last_min = e.y;
                last_min_idx = k;
                min_flag = true;
                init = false;
            } else if e.y >= last_min {
                list[k].0.alive = false;
            } else {
                list[last_min_idx].0.alive = false;
                last_min_idx = k;
                last_min = e.y;
            }
        } else if min_flag || init {
            last_max = e.y;
            last_max_idx = k;
            min_flag = false;
            init = false;
        } else if e.y <= last_max {
            list[k].0.alive = false;
        } else {
            list[last_max_idx].0.alive = false;
            last_max_idx = k;
            last_max = e.y;
        }
    }
    list.retain(|e| e.0.alive);
    res.num_peaks = list.iter().filter(|e| e.0.is_max).count();

    // Slopes.
    let t = FRAME_S as f32 as f64;
    let slopes = |list: &[Ext2], mut f: Box<dyn FnMut(bool, f64) + '_>| {
        let (mut lmax, mut lmax_pos, mut lmin, mut lmin_pos) = (x[0], 0usize, x[0], 0usize);
        let mut last_is_max: i8 = -1;
        for e in list {
            let e = e.0;
            if !e.is_max {
                lmin = e.y;
                lmin_pos = e.x;
                if lmin_pos > lmax_pos {
                    f(false, (lmax - lmin) / ((lmin_pos - lmax_pos) as f64 * t));
                    last_is_max = 0;
                }
            } else {
                lmax = e.y;
                lmax_pos = e.x;
                if lmax_pos > lmin_pos {
                    f(true, (lmax - lmin) / ((lmax_pos - lmin_pos) as f64 * t));
                    last_is_max = 1;
                }
            }
        }
        (last_is_max, lmax, lmax_pos, lmin, lmin_pos)
    };
    let (mut sr, mut nr, mut sf, mut nf) = (0.0, 0usize, 0.0, 0usize);
    let (last_is_max, lmax, lmax_pos, lmin, lmin_pos) = slopes(
        list,
        Box::new(|rising, s| {
            if rising {
                sr += s;
                nr += 1;
            } else {
                sf += s;
                nf += 1;
            }
        }),
    );
    let last = x[n - 1];
    match last_is_max {
        1 if n - 1 > lmax_pos => {
            sf += (last - lmax) / ((n - 1 - lmax_pos) as f64 * t);
            nf += 1;
        }
        0 if n - 1 > lmin_pos => {
            sr += (last - lmin) / ((n - 1 - lmin_pos) as f64 * t);
            nr += 1;
        }
        -1 => {
            // No extrema: a single slope per frame count, without the frame period (quirk).
            let s = (last - x[0]) / n as f64;
            if s > 0.0 {
                sr = s;
                nr = 1;
            } else if s < 0.0 {
                sf = s;
                nf = 1;
            }
        }
        _ => {}
    }
    let mean_r = if nr > 1 { sr / nr as f64 } else { sr };
    let mean_f = if nf > 1 { sf / nf as f64 } else { sf };
    let (mut vr, mut vf) = (0.0, 0.0);
    slopes(
        list,
        Box::new(|rising, s| {
            if rising {
                vr += (s - mean_r) * (s - mean_r);
            } else {
                vf += (s - mean_f) * (s - mean_f);
            }
        }),
    );
    if nr > 1 {
        vr /= nr as f64;
    }
    if nf > 1 {
        vf /= nf as f64;
    }
    res.mean_rising = mean_r;
    res.mean_falling = mean_f;
    res.stddev_rising = if vr > 0.0 { vr.sqrt() } else { 0.0 };
    res.stddev_falling = if vf > 0.0 { vf.sqrt() } else { 0.0 };
    res
}

/// One extremum in the Peaks2 list (opaque scratch element).
#[derive(Clone, Copy)]
pub struct Ext2(Ext);

/// Segment statistics in seconds: (segments per second, mean length, length std-dev).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Segments {
    /// Segments per second of contour.
    pub per_sec: f64,
    /// Mean segment length, seconds.
    pub mean_len_s: f64,
    /// Population standard deviation of the lengths, seconds (0 for ≤ 1 segment).
    pub stddev_len_s: f64,
}

/// openSMILE's nonX (`voiced = true`: runs of x ≠ 0) or eqX (runs of x == 0) segmentation with
/// segMinLng 3 and pauseMinLng 2. Lengths are one frame short, as in the reference.
pub fn segments(x: &[f64], voiced: bool) -> Segments {
    let n = x.len();
    if n == 0 {
        return Segments::default();
    }
    let mut lens: Vec<i64> = Vec::new();
    let mut start_idx = 0i64;
    let mut state = 0;
    let mut seg_start = 0;
    let mut seg_end = 0i64;
    for (i, &v) in x.iter().enumerate() {
        let inside = (v != 0.0) == voiced;
        let i = i as i64;
        if inside {
            match state {
                1 => {
                    seg_end = 0;
                    seg_start += 1;
                    if seg_start >= 3 {
                        seg_start = 0;
                        state = 2;
                    }
                }
                0 => {
                    seg_start += 1;
                    start_idx = i;
                    state = 1;
                }
                _ => seg_end = 0,
            }
        } else if state == 2 {
            seg_start = 0;
            seg_end += 1;
            if seg_end >= 2 {
                state = 0;
                lens.push(i - seg_end - start_idx);
                seg_end = 0;
            }
        } else if state == 1 {
            seg_end += 1;
            if seg_end >= 2 {
                state = 0;
                seg_end = 0;
                seg_start = 0;
            }
        }
    }
    if state == 2 {
        seg_end += 1;
        lens.push(n as i64 - seg_end - start_idx);
    }
    let k = lens.len();
    let sum: f64 = lens.iter().map(|&l| l as f64).sum();
    let mean = if k > 1 { sum / k as f64 } else { sum };
    let sd = if k > 1 {
        (lens.iter().map(|&l| (l as f64 - mean).powi(2)).sum::<f64>() / k as f64).sqrt()
    } else {
        0.0
    };
    Segments {
        per_sec: k as f64 / (n as f64 * FRAME_S),
        mean_len_s: mean * FRAME_S,
        stddev_len_s: sd * FRAME_S,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sma3nz_keeps_zeros_and_skips_zero_neighbours() {
        let mut out = Vec::new();
        sma3nz(&[0.0, 3.0, 6.0, 0.0, -201.0, -201.0], &mut out);
        assert_eq!(out, vec![0.0, 4.5, 4.5, 0.0, -201.0, -201.0]);
    }

    #[test]
    fn sma3_replicates_the_edges() {
        let mut out = Vec::new();
        sma3(&[3.0, 0.0, 0.0, 6.0], &mut out);
        assert_eq!(out, vec![2.0, 1.0, 2.0, 4.0]);
    }

    #[test]
    fn stddev_norm_uses_the_signed_mean() {
        assert!((stddev_norm(&[-1.0, -3.0]) + 0.5).abs() < 1e-12);
        assert_eq!(stddev_norm(&[2.0, 2.0]), 0.0);
        assert_eq!(stddev_norm(&[1.0, -1.0]), 1.0);
    }

    #[test]
    fn percentiles_interpolate_between_order_statistics() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&s, 0.5), 3.0);
        assert!((percentile(&s, 0.2) - 1.8).abs() < 1e-12);
        assert!((percentile(&s, 0.8) - 4.2).abs() < 1e-12);
    }

    #[test]
    fn fifty_three_voiced_frames_make_one_segment_of_half_a_second_and_two_hundredths() {
        let mut x = vec![0.0; 10];
        x.extend(vec![5.0; 53]);
        x.extend(vec![0.0; 10]);
        let s = segments(&x, true);
        assert!((s.mean_len_s - 0.52).abs() < 1e-12);
        assert!((s.per_sec - 1.0 / 0.73).abs() < 1e-9);
        // Leading and trailing silence are two unvoiced segments of 9 frames each.
        let u = segments(&x, false);
        assert!((u.mean_len_s - 0.09).abs() < 1e-12, "{u:?}");
        assert_eq!(u.stddev_len_s, 0.0);
    }

    #[test]
    fn short_runs_and_short_gaps_do_not_split_segments() {
        // A 2-frame run is no segment; a 1-frame gap does not end one.
        let x = [
            0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0,
        ];
        let s = segments(&x, true);
        assert!((s.per_sec - 1.0 / 0.16).abs() < 1e-9);
        assert!((s.mean_len_s - 0.07).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn peaks2_counts_clear_peaks_and_measures_slopes_in_units_per_second() {
        // Triangle wave: rises 1 per frame for 5 frames, falls for 5.
        let x: Vec<f64> = (0..41)
            .map(|i| (5 - ((i % 10) as i64 - 5).abs()) as f64)
            .collect();
        let mut scratch = Vec::new();
        let p = peaks2(&x, &mut scratch);
        assert_eq!(p.num_peaks, 4);
        assert!((p.mean_rising - 100.0).abs() < 1e-3, "{p:?}");
        assert!(p.mean_falling > 0.0);
    }

    #[test]
    fn peaks2_without_extrema_reports_the_slope_per_frame_count() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let p = peaks2(&x, &mut Vec::new());
        assert_eq!(p.num_peaks, 0);
        assert!((p.mean_rising - 0.75).abs() < 1e-12);
        assert_eq!(p.mean_falling, 0.0);
    }

    #[test]
    fn peaks2_ends_with_a_negative_falling_slope_after_the_last_maximum() {
        // One clear peak at frame 5, then a fall to the end: the end slope is negative.
        let x = [0.0, 0.0, 1.0, 2.0, 3.0, 10.0, 3.0, 2.0, 1.0, 0.5, 0.4, 0.3];
        let p = peaks2(&x, &mut Vec::new());
        assert_eq!(p.num_peaks, 1);
        assert!(p.mean_falling < 0.0, "{p:?}");
    }
}
