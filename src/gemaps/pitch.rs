//! F0 of GeMAPS: subharmonic-summation candidates on the 60 ms magnitude spectrum, smoothed by
//! openSMILE's incremental Viterbi, gated by frame energy (audio-features-spec.md §B.3.1–B.3.3).
//!
//! openSMILE keeps these levels in 32-bit floats; the candidate search is done in `f32` where
//! the reference does, so that peak choices and Viterbi decisions match frame for frame.

use super::framing::{NFFT60, RATE_HZ};

/// Number of magnitude bins of the 60 ms spectrum.
const N_MAG: usize = NFFT60 / 2 + 1;
/// Candidates kept per frame.
pub const N_CAND: usize = 6;
const N_STATES: usize = N_CAND + 1;
const UNVOICED: usize = N_CAND;
const VOICING_CUTOFF: f64 = 0.7;
const MIN_PITCH_HZ: f32 = 55.0;
const MAX_PITCH_HZ: f32 = 1000.0;
const N_HARMONICS: usize = 15;
const COMPRESSION: f32 = 0.85;
const VITERBI_BUFFER: usize = 40;

/// Pitch candidates of one frame, in openSMILE's slot order (unused slots are 0).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Candidates {
    /// Candidate frequencies in Hz.
    pub f0: [f32; N_CAND],
    /// Candidate voicing probabilities, 0–1.
    pub voicing: [f32; N_CAND],
}

/// Precomputed tables of cSpecScale (octave spline grid, auditory weighting) and cPitchShs.
pub struct ShsPitch {
    /// Natural-spline tridiagonal factors that depend only on the abscissae: per interior
    /// point (sig, 1/p, (sig − 1)/p, 1/(x[i+1] − x[i]), 6/(x[i+1] − x[i−1])).
    tri: Vec<(f64, f64, f64, f64, f64)>,
    /// For each target point: lower source index, and the weights a, b and h²/6.
    splint: Vec<(usize, f64, f64, f64)>,
    aud_weight: Vec<f64>,
    shifts: Vec<usize>,
    fmin_t: f32,
    fstep_t: f32,
}

/// Frames [`ShsPitch::candidates4`] analyses side by side.
pub const LANES: usize = 4;

/// Buffers of [`ShsPitch::candidates4`]: per-lane copies and lane-interleaved contours.
pub struct Shs4Scratch {
    lane: ShsScratch,
    a: Vec<[f64; LANES]>,
    u: Vec<[f64; LANES]>,
    y2: Vec<[f64; LANES]>,
    spec: Vec<[f32; LANES]>,
    ss: Vec<[f32; LANES]>,
}

/// Buffers of one analysis.
pub struct ShsScratch {
    a: Vec<f64>,
    y2: Vec<f64>,
    u: Vec<f64>,
    spec: Vec<f32>,
    ss: Vec<f32>,
    peaks: Vec<u8>,
}

impl ShsPitch {
    /// Builds the grids and tables for 16 kHz, FFT 1024.
    pub fn new() -> Self {
        let df = RATE_HZ / NFFT60 as f64;
        let mut src_x = vec![0.0; N_MAG];
        for (i, x) in src_x.iter_mut().enumerate().skip(1) {
            *x = (i as f64 * df).log2();
        }
        src_x[0] = 2.0 * src_x[1] - src_x[2];
        // The decomposition of the natural-spline system depends on the abscissae only.
        let mut tri = vec![(0.0, 0.0, 0.0, 0.0, 0.0); N_MAG];
        let mut y2_prev = 0.0;
        for i in 1..N_MAG - 1 {
            let sig = (src_x[i] - src_x[i - 1]) / (src_x[i + 1] - src_x[i - 1]);
            let p = sig * y2_prev + 2.0;
            let y2 = (sig - 1.0) / p;
            tri[i] = (
                sig,
                1.0 / p,
                y2,
                1.0 / (src_x[i + 1] - src_x[i]),
                6.0 / (src_x[i + 1] - src_x[i - 1]),
            );
            y2_prev = y2;
        }
        // Point i's left slope uses 1/(x[i] − x[i−1]), the right-interval term of point i − 1.
        tri[0].3 = 1.0 / (src_x[1] - src_x[0]);
        let min_f = 25.0f64;
        let max_f = df * (N_MAG - 1) as f64;
        let n_p = N_MAG;
        let fmin_t = min_f.log2();
        let fmax_t = max_f.log2();
        let step_t = (fmax_t - fmin_t) / (n_p - 1) as f64;
        let splint = (0..n_p)
            .map(|i| {
                let x = fmin_t + i as f64 * step_t;
                // Bisection as in Numerical Recipes' splint.
                let (mut lo, mut hi) = (0usize, N_MAG - 1);
                while hi - lo > 1 {
                    let k = (hi + lo) / 2;
                    if src_x[k] > x { hi = k } else { lo = k }
                }
                let h = src_x[hi] - src_x[lo];
                let a = (src_x[hi] - x) / h;
                let b = (x - src_x[lo]) / h;
                (lo, a, b, h * h / 6.0)
            })
            .collect();
        let n_oct = (max_f / min_f).log2();
        let ppo = n_p as f64 / n_oct;
        let atan_s = ppo * (65.0f64 / 50.0).log2() - 1.0;
        let aud_weight = (0..n_p)
            .map(|i| 0.5 + (3.0 * (i as f64 + 1.0 - atan_s) / ppo).atan() / std::f64::consts::PI)
            .collect();
        // cPitchShs reads points-per-octave back from float32 level metadata.
        let ppo32 = ppo as f32 as f64;
        let shifts = (2..=N_HARMONICS)
            .map(|h| (ppo32 * (h as f64).log2()).floor() as usize)
            .collect();
        let fmin32 = fmin_t as f32;
        let fmax32 = fmax_t as f32;
        Self {
            tri,
            splint,
            aud_weight,
            shifts,
            fmin_t: fmin32,
            fstep_t: (fmax32 - fmin32) / (n_p - 1) as f32,
        }
    }

    /// Buffers for one analysis.
    pub fn scratch(&self) -> ShsScratch {
        ShsScratch {
            a: vec![0.0; N_MAG],
            y2: vec![0.0; N_MAG],
            u: vec![0.0; N_MAG],
            spec: vec![0.0; N_MAG],
            ss: vec![0.0; N_MAG],
            peaks: Vec::with_capacity(N_MAG),
        }
    }

    /// Buffers for [`candidates4`](Self::candidates4).
    pub fn scratch4(&self) -> Shs4Scratch {
        Shs4Scratch {
            lane: self.scratch(),
            a: vec![[0.0; LANES]; N_MAG],
            u: vec![[0.0; LANES]; N_MAG],
            y2: vec![[0.0; LANES]; N_MAG],
            spec: vec![[0.0; LANES]; N_MAG],
            ss: vec![[0.0; LANES]; N_MAG],
        }
    }

    /// [`candidates`](Self::candidates) of four frames at once, bit for bit the same. Each
    /// frame's arithmetic is unchanged; the frames run as interleaved lanes so that the
    /// spline's recurrences (a long dependency chain per frame) overlap and vectorise.
    pub fn candidates4(&self, mags: [&[f64]; LANES], s: &mut Shs4Scratch) -> [Candidates; LANES] {
        let n = N_MAG;
        for (l, mag) in mags.iter().enumerate() {
            let a = &mut s.lane.a;
            for (a, &m) in a.iter_mut().zip(mag.iter()) {
                *a = m as f32 as f64;
            }
            enhance_peaks(a, &mut s.lane.peaks);
            smooth(a);
            for (d, &v) in s.a.iter_mut().zip(a.iter()) {
                d[l] = v;
            }
        }
        let (a4, u4, y4) = (&s.a, &mut s.u, &mut s.y2);
        u4[0] = [0.0; LANES];
        for i in 1..n - 1 {
            let (sig, inv_p, _, inv_right, six_over_span) = self.tri[i];
            let inv_left = self.tri[i - 1].3;
            let (am, a0, ap) = (a4[i - 1], a4[i], a4[i + 1]);
            let prev = u4[i - 1];
            let mut u = [0.0; LANES];
            for l in 0..LANES {
                let d = (ap[l] - a0[l]) * inv_right - (a0[l] - am[l]) * inv_left;
                u[l] = (six_over_span * d - sig * prev[l]) * inv_p;
            }
            u4[i] = u;
        }
        // Back substitution; the coefficient of point 0 is the 0 that `candidates` sets.
        y4[n - 1] = [0.0; LANES];
        for k in (0..n - 1).rev() {
            let c = if k == 0 { 0.0 } else { self.tri[k].2 };
            let next = y4[k + 1];
            let u = u4[k];
            let mut y = [0.0; LANES];
            for l in 0..LANES {
                y[l] = c * next[l] + u[l];
            }
            y4[k] = y;
        }
        for (i, &(lo, a, b, h26)) in self.splint.iter().enumerate() {
            let (a0, a1, y0, y1) = (a4[lo], a4[lo + 1], y4[lo], y4[lo + 1]);
            let w = self.aud_weight[i];
            let mut out = [0.0f32; LANES];
            for l in 0..LANES {
                let y = a * a0[l]
                    + b * a1[l]
                    + ((a * a * a - a) * y0[l] + (b * b * b - b) * y1[l]) * h26;
                let y = y as f32;
                out[l] = if y > 0.0 { (y as f64 * w) as f32 } else { 0.0 };
            }
            s.spec[i] = out;
        }
        let (ss, spec) = (&mut s.ss, &s.spec);
        ss.copy_from_slice(spec);
        // Lane-interleaved, a shift by `shift` points is a flat shift by LANES·shift values.
        let (ssf, specf) = (ss.as_flattened_mut(), spec.as_flattened());
        let mut scale = COMPRESSION;
        for &shift in &self.shifts {
            let m = LANES * (n - shift);
            for (d, &v) in ssf[..m].iter_mut().zip(&specf[LANES * shift..]) {
                *d += v * scale;
            }
            scale *= COMPRESSION;
        }
        std::array::from_fn(|l| {
            let out = &mut s.lane.ss;
            for (o, v) in out.iter_mut().zip(ss.iter()) {
                let mut x = v[l] / N_HARMONICS as f32;
                if x < 0.0 {
                    x = 0.0;
                }
                *o = x;
            }
            self.pick(out)
        })
    }

    /// Pitch candidates from the 513 magnitudes of one 60 ms frame.
    pub fn candidates(&self, mag: &[f64], s: &mut ShsScratch) -> Candidates {
        let n = N_MAG;
        // The reference reads float32 magnitudes into a double buffer.
        for (a, &m) in s.a.iter_mut().zip(mag) {
            *a = m as f32 as f64;
        }
        enhance_peaks(&mut s.a, &mut s.peaks);
        smooth(&mut s.a);
        // Natural cubic spline (second derivative 0 at both ends); the decomposition is
        // precomputed, only the right-hand side depends on the frame.
        s.y2[0] = 0.0;
        s.u[0] = 0.0;
        for i in 1..n - 1 {
            let (sig, inv_p, y2, inv_right, six_over_span) = self.tri[i];
            let inv_left = self.tri[i - 1].3;
            let d = (s.a[i + 1] - s.a[i]) * inv_right - (s.a[i] - s.a[i - 1]) * inv_left;
            s.y2[i] = y2;
            s.u[i] = (six_over_span * d - sig * s.u[i - 1]) * inv_p;
        }
        s.y2[n - 1] = 0.0;
        for k in (0..n - 1).rev() {
            s.y2[k] = s.y2[k] * s.y2[k + 1] + s.u[k];
        }
        for (i, &(lo, a, b, h26)) in self.splint.iter().enumerate() {
            let y = a * s.a[lo]
                + b * s.a[lo + 1]
                + ((a * a * a - a) * s.y2[lo] + (b * b * b - b) * s.y2[lo + 1]) * h26;
            let y = y as f32;
            s.spec[i] = if y > 0.0 {
                (y as f64 * self.aud_weight[i]) as f32
            } else {
                0.0
            };
        }
        // Subharmonic summation in float32, as cPitchShs does it.
        let (ss, spec) = (&mut s.ss, &s.spec);
        ss.copy_from_slice(spec);
        let mut scale = COMPRESSION;
        for &shift in &self.shifts {
            for (d, &v) in ss[..n - shift].iter_mut().zip(&spec[shift..]) {
                *d += v * scale;
            }
            scale *= COMPRESSION;
        }
        for v in s.ss.iter_mut() {
            *v /= N_HARMONICS as f32;
            if *v < 0.0 {
                *v = 0.0;
            }
        }
        self.pick(&s.ss)
    }

    fn pick(&self, ss: &[f32]) -> Candidates {
        let n = ss.len();
        let mut idx = [0usize; N_CAND];
        let mut score = [0f32; N_CAND];
        let mut n_cand = 0usize;
        let mut mean = ss[0] as f64;
        for i in 1..n - 1 {
            if ss[i - 1] < ss[i] && ss[i] > ss[i + 1] {
                for j in 0..N_CAND {
                    if score[j] == 0.0 || score[j] < ss[i] {
                        for jj in (j + 1..N_CAND).rev() {
                            score[jj] = score[jj - 1];
                            idx[jj] = idx[jj - 1];
                        }
                        idx[j] = i;
                        score[j] = ss[i];
                        if n_cand < N_CAND {
                            n_cand += 1;
                        }
                        break;
                    }
                }
            }
            mean += ss[i] as f64;
        }
        mean = (mean + ss[n - 1] as f64) / n as f64;
        let mut f0 = [0f32; N_CAND];
        let mut voicing = [0f32; N_CAND];
        let mut sc = [0f32; N_CAND];
        for i in 0..n_cand {
            let j = idx[i];
            let fi = j as f32;
            let x1 = fi * self.fstep_t + self.fmin_t;
            let x2 = (fi + 1.0) * self.fstep_t + self.fmin_t;
            let x0 = (fi - 1.0) * self.fstep_t + self.fmin_t;
            let (xv, yv) = quad_from_3pts(
                x0 as f64,
                ss[j - 1] as f64,
                x1 as f64,
                ss[j] as f64,
                x2 as f64,
                ss[j + 1] as f64,
            );
            f0[i] = (xv * std::f64::consts::LN_2).exp() as f32;
            sc[i] = yv as f32;
            voicing[i] = if yv > 0.0 && yv > mean {
                (1.0 - mean / yv) as f32
            } else {
                0.0
            };
        }
        // cPitchBase: drop candidates outside the pitch range, then put the best score first.
        let mut i = 0;
        while i < N_CAND && n_cand > 0 {
            if f0[i] > MAX_PITCH_HZ || f0[i] < MIN_PITCH_HZ {
                let orig = f0[i];
                for j in i + 1..N_CAND {
                    f0[j - 1] = f0[j];
                    voicing[j - 1] = voicing[j];
                    sc[j - 1] = sc[j];
                }
                f0[N_CAND - 1] = 0.0;
                voicing[N_CAND - 1] = 0.0;
                sc[N_CAND - 1] = 0.0;
                if orig > 0.0 {
                    n_cand -= 1;
                    continue;
                }
            }
            i += 1;
        }
        let mut max_i = 0;
        for i in 1..N_CAND {
            if sc[i] > sc[max_i] {
                max_i = i;
            }
        }
        f0.swap(0, max_i);
        voicing.swap(0, max_i);
        Candidates { f0, voicing }
    }
}

impl Default for ShsPitch {
    fn default() -> Self {
        Self::new()
    }
}

/// Vertex (x, y) of the parabola through three points; the largest point when it is degenerate
/// (openSMILE's `smileMath_quadFrom3pts`).
pub fn quad_from_3pts(x1: f64, y1: f64, x2: f64, y2: f64, x3: f64, y3: f64) -> (f64, f64) {
    let den =
        x1 * x1 * x2 + x2 * x2 * x3 + x3 * x3 * x1 - x3 * x3 * x2 - x2 * x2 * x1 - x1 * x1 * x3;
    if den != 0.0 {
        let a = (y1 * x2 + y2 * x3 + y3 * x1 - y3 * x2 - y2 * x1 - y1 * x3) / den;
        let b = (x1 * x1 * y2 + x2 * x2 * y3 + x3 * x3 * y1
            - x3 * x3 * y2
            - x2 * x2 * y1
            - x1 * x1 * y3)
            / den;
        let c = (x1 * x1 * x2 * y3 + x2 * x2 * x3 * y1 + x3 * x3 * x1 * y2
            - x3 * x3 * x2 * y1
            - x2 * x2 * x1 * y3
            - x1 * x1 * x3 * y2)
            / den;
        if a != 0.0 {
            let x = -b / (2.0 * a);
            return (x, c - a * x * x);
        }
    }
    if y1 > y2 && y1 > y3 {
        (x1, y1)
    } else if y2 > y1 && y2 > y3 {
        (x2, y2)
    } else if y3 > y1 && y3 > y2 {
        (x3, y3)
    } else {
        (x1, y1)
    }
}

/// Zeroes the valleys between spectral peaks, keeping ±2 bins around each (smileDsp_specEnhanceSHS,
/// including its one-peak quirk). Between the first and the last maximum, the reference zeroes
/// the bins from 3 past one maximum to 3 before the next: exactly the bins with no maximum
/// within 2 bins, which is computed here from a mask without branching per bin.
fn enhance_peaks(a: &mut [f64], mask: &mut Vec<u8>) {
    let n = a.len();
    if n < 2 {
        return;
    }
    // Maxima of the input: zeroing must not change which bins are maxima.
    mask.clear();
    mask.resize(n, 0);
    mask[0] = u8::from(a[0] > a[1]);
    for i in 1..n - 1 {
        mask[i] = u8::from(a[i] > a[i - 1]) & u8::from(a[i] >= a[i + 1]);
    }
    mask[n - 1] = u8::from(a[n - 1] > a[n - 2]);
    let Some(first) = mask.iter().position(|&m| m != 0) else {
        return;
    };
    let last = mask.iter().rposition(|&m| m != 0).unwrap_or(first);
    if first == last {
        // The reference reads the (zero) second list entry: everything from bin 3 up is zeroed.
        for v in a.iter_mut().skip(3) {
            *v = 0.0;
        }
        return;
    }
    // Bins 1 and n − 2 inside (first, last) are next to a maximum at 0 or n − 1: always kept.
    for i in (first + 1).max(2)..last.min(n - 2) {
        let near = mask[i - 2] | mask[i - 1] | mask[i] | mask[i + 1] | mask[i + 2];
        if near == 0 {
            a[i] = 0.0;
        }
    }
}

/// In-place 1-2-1 smoothing that mixes the original left neighbour with the unsmoothed right one.
fn smooth(a: &mut [f64]) {
    let n = a.len();
    let mut prev = 0.0;
    for i in 0..n.saturating_sub(1) {
        let ai = a[i];
        a[i] = (prev + 2.0 * ai + a[i + 1]) / 4.0;
        prev = ai;
    }
}

/// Frequency-range weight of the Viterbi local cost.
fn range_weight(f: f32) -> f64 {
    let f = f as f64;
    if f > 0.0 && f < 100.0 {
        1.0 - f / 100.0
    } else if (100.0..350.0).contains(&f) {
        0.0
    } else if (350.0..600.0).contains(&f) {
        (f - 350.0) / 250.0
    } else if f >= 600.0 {
        1.2
    } else {
        2.0
    }
}

fn local_cost(state: usize, c: &Candidates) -> f64 {
    if state < N_CAND {
        let pv = (c.voicing[state] as f64).clamp(0.01, 1.0);
        let thr = if pv < VOICING_CUTOFF { 4.0 } else { 0.0 };
        (-pv.ln() + thr) * 2.0 + range_weight(c.f0[state])
    } else if c.voicing.iter().any(|&v| v as f64 >= VOICING_CUTOFF) {
        2.0 * 4.0
    } else {
        0.0
    }
}

/// Output of the pitch smoother.
pub struct Smoothed {
    /// (F0 Hz, voicing) per frame.
    pub frames: Vec<(f32, f32)>,
    /// Frames still undecided when the input ended (decided by the final flush). openSMILE's
    /// functionals see exactly this many frames fewer of the 60 ms path (spec §B.6).
    pub pending_at_end: usize,
}

/// openSMILE's pitch smoother: a 7-state incremental Viterbi with a 40-frame buffer and its
/// global `lastChange` transition memory.
pub fn viterbi_smooth(cands: &[Candidates]) -> Smoothed {
    let n = cands.len();
    let mut out = vec![(0f32, 0f32); n];
    if n == 0 {
        return Smoothed {
            frames: out,
            pending_at_end: 0,
        };
    }
    let mut back = vec![[0u8; N_STATES]; n];
    let mut best = vec![0u8; n];
    let mut cost = [0f64; N_STATES];
    for (i, c) in cost.iter_mut().enumerate() {
        *c = local_cost(i, &cands[0]);
    }
    for (i, b) in back[0].iter_mut().enumerate() {
        *b = i as u8;
    }
    let mut last_change = 1.0f64;
    let mut conv: isize = -1;
    let trace = |back: &[[u8; N_STATES]], from_t: usize, state: usize, to_t: usize| -> usize {
        let mut s = state;
        let mut t = from_t;
        while t > to_t {
            s = back[t][s] as usize;
            t -= 1;
        }
        s
    };
    for t in 0..n {
        if t > 0 {
            let prev = &cands[t - 1];
            let cur = &cands[t];
            let mut new_cost = [0f64; N_STATES];
            for i in 0..N_STATES {
                let mut min_state = 0;
                let mut min_cost = f64::INFINITY;
                for j in 0..N_STATES {
                    let tc = if i < N_CAND && j < N_CAND {
                        let f0 = prev.f0[j];
                        let f1 = cur.f0[i];
                        if f0 == 0.0 || f1 == 0.0 {
                            999.0
                        } else {
                            let r = ((f1 / f0) as f64).ln();
                            let x = 10.0 * r.abs() + 10.0 * (r - last_change).abs();
                            last_change = r;
                            x
                        }
                    } else if i == UNVOICED && j == UNVOICED {
                        // The reference's u→u test never matches, so it pays the fallback cost.
                        1.0
                    } else {
                        last_change = 0.0;
                        10.0
                    };
                    let c = tc + cost[j];
                    if j == 0 || c < min_cost {
                        min_cost = c;
                        min_state = j;
                    }
                }
                new_cost[i] = min_cost + local_cost(i, cur);
                back[t][i] = min_state as u8;
            }
            cost = new_cost;
        }
        let path_len = t + 1;
        if path_len as isize - conv > VITERBI_BUFFER as isize {
            let min_state = argmin(&cost);
            conv += 1;
            best[conv as usize] = trace(&back, t, min_state, conv as usize) as u8;
        } else {
            while ((conv + 1) as usize) < path_len {
                let f = (conv + 1) as usize;
                let s0 = trace(&back, t, 0, f);
                if (1..N_STATES).all(|s| trace(&back, t, s, f) == s0) {
                    conv += 1;
                    best[f] = s0 as u8;
                } else {
                    break;
                }
            }
        }
    }
    let min_state = argmin(&cost);
    let pending = (n as isize - 1 - conv).max(0) as usize;
    for f in ((conv + 1) as usize)..n {
        best[f] = trace(&back, n - 1, min_state, f) as u8;
    }
    for (t, o) in out.iter_mut().enumerate() {
        let s = best[t] as usize;
        let c = &cands[t];
        *o = if s < N_CAND {
            (c.f0[s], c.voicing[s])
        } else {
            (0.0, c.voicing[0])
        };
    }
    Smoothed {
        frames: out,
        pending_at_end: pending,
    }
}

fn argmin(cost: &[f64; N_STATES]) -> usize {
    let mut m = 0;
    for i in 1..N_STATES {
        if cost[i] < cost[m] {
            m = i;
        }
    }
    m
}

/// F0 in semitones above 27.5 Hz as openSMILE reports it: 1 for 0 < F0 ≤ 29.136, 0 if unvoiced.
pub fn semitone(f0: f32) -> f64 {
    if f0 > 29.136 {
        (12.0f32 * (f0 / 27.5f32).ln() / 2.0f32.ln()) as f64
    } else if f0 > 0.0 {
        1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemaps::framing::{Framer, LEN60};

    fn tone_candidates(f0: f64) -> Candidates {
        let framer = Framer::new();
        let mut fs = framer.scratch();
        let frame: Vec<f64> = (0..LEN60)
            .map(|i| {
                let t = i as f64 / RATE_HZ;
                (1..=8)
                    .map(|h| (2.0 * std::f64::consts::PI * f0 * h as f64 * t).sin() / h as f64)
                    .sum::<f64>()
                    * 0.1
            })
            .collect();
        framer.long_frame(&frame, &mut fs);
        let shs = ShsPitch::new();
        let mut s = shs.scratch();
        shs.candidates(&fs.mag60, &mut s)
    }

    #[test]
    fn harmonic_tone_gives_its_fundamental_as_best_candidate() {
        let c = tone_candidates(180.0);
        assert!((c.f0[0] as f64 - 180.0).abs() < 3.0, "{:?}", c);
        assert!(c.voicing[0] as f64 > 0.7);
    }

    #[test]
    fn four_frames_at_once_give_the_candidates_of_each() {
        let framer = Framer::new();
        let mut fs = framer.scratch();
        let shs = ShsPitch::new();
        let mut s1 = shs.scratch();
        let mut s4 = shs.scratch4();
        let mut st = 7u64;
        let mags: Vec<Vec<f64>> = [0.0, 120.0, 233.0, 410.0, -1.0]
            .iter()
            .map(|&f0| {
                let frame: Vec<f64> = (0..LEN60)
                    .map(|i| {
                        st = st.wrapping_mul(6364136223846793005).wrapping_add(1);
                        let noise = ((st >> 40) as f64 / (1u64 << 24) as f64 - 0.5) * 0.02;
                        let t = i as f64 / RATE_HZ;
                        let tone = if f0 > 0.0 {
                            (1..=6)
                                .map(|h| {
                                    (std::f64::consts::TAU * f0 * h as f64 * t).sin() / h as f64
                                })
                                .sum::<f64>()
                        } else {
                            0.0
                        };
                        0.1 * tone + if f0 < 0.0 { 0.0 } else { noise }
                    })
                    .collect();
                framer.long_frame(&frame, &mut fs);
                fs.mag60.clone()
            })
            .collect();
        for first in 0..2 {
            let m: [&[f64]; LANES] = std::array::from_fn(|l| mags[first + l].as_slice());
            let four = shs.candidates4(m, &mut s4);
            for l in 0..LANES {
                let one = shs.candidates(m[l], &mut s1);
                let bits = |c: &Candidates| (c.f0.map(f32::to_bits), c.voicing.map(f32::to_bits));
                assert_eq!(bits(&four[l]), bits(&one), "frame {}", first + l);
            }
        }
    }

    #[test]
    fn silence_gives_no_candidates() {
        let shs = ShsPitch::new();
        let mut s = shs.scratch();
        let c = shs.candidates(&vec![0.0; N_MAG], &mut s);
        assert_eq!(c, Candidates::default());
    }

    #[test]
    fn viterbi_follows_a_steady_voiced_track_and_prefers_unvoiced_without_candidates() {
        let voiced = tone_candidates(150.0);
        let mut seq = vec![voiced; 30];
        seq.extend(vec![Candidates::default(); 30]);
        let out = viterbi_smooth(&seq).frames;
        assert!(
            out[..28]
                .iter()
                .all(|&(f, _)| (f - voiced.f0[0]).abs() < 1e-3)
        );
        assert!(out[32..].iter().all(|&(f, _)| f == 0.0));
    }

    #[test]
    fn semitone_scale_has_its_floor_conventions() {
        assert_eq!(semitone(0.0), 0.0);
        assert_eq!(semitone(29.0), 1.0);
        assert!((semitone(55.0) - 12.0).abs() < 1e-4);
    }

    /// The reference's loop over the list of maxima (the former implementation): zeroes the valleys between spectral peaks, keeping ±2 bins around each (smileDsp_specEnhanceSHS,
    /// including its one-peak quirk).
    fn enhance_peaks_reference(a: &mut [f64], maxima: &mut Vec<usize>) {
        let n = a.len();
        if n < 2 {
            return;
        }
        let mut first = None;
        let mut prev: Option<usize> = None;
        let mut count = 0usize;
        let zero_between = |p: usize, q: usize, a: &mut [f64]| {
            for v in a.iter_mut().take(q.saturating_sub(2)).skip(p + 3) {
                *v = 0.0;
            }
        };
        // Collect maxima first: zeroing must not change which bins are maxima.
        maxima.clear();
        if a[0] > a[1] {
            maxima.push(0);
        }
        for i in 1..n - 1 {
            if a[i] > a[i - 1] && a[i] >= a[i + 1] {
                maxima.push(i);
            }
        }
        if a[n - 1] > a[n - 2] {
            maxima.push(n - 1);
        }
        for &m in maxima.iter() {
            if let Some(p) = prev {
                zero_between(p, m, a);
            } else {
                first = Some(m);
            }
            prev = Some(m);
            count += 1;
        }
        if count == 1 && first.is_some() {
            // The reference reads the (zero) second list entry: everything from bin 3 up is zeroed.
            for v in a.iter_mut().skip(3) {
                *v = 0.0;
            }
        }
    }

    #[test]
    fn masked_peak_enhancement_equals_the_reference_loop() {
        let mut st = 3u64;
        let mut rnd = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 40) as f64 / (1u64 << 24) as f64
        };
        for case in 0..400 {
            let n = [2, 3, 5, 8, 13, 64, 513][case % 7];
            // Coarse levels make plateaus and ties; sparse ones make isolated peaks.
            let x: Vec<f64> = (0..n)
                .map(|_| match case % 3 {
                    0 => (rnd() * 4.0).floor(),
                    1 => {
                        if rnd() < 0.05 {
                            rnd()
                        } else {
                            0.0
                        }
                    }
                    _ => rnd(),
                })
                .collect();
            let (mut a, mut b) = (x.clone(), x.clone());
            enhance_peaks(&mut a, &mut Vec::new());
            enhance_peaks_reference(&mut b, &mut Vec::new());
            assert_eq!(a, b, "{x:?}");
        }
    }

    #[test]
    fn single_peak_spectrum_is_zeroed_from_bin_three_up() {
        let mut a = vec![0.0; 10];
        a[5] = 1.0;
        a[6] = 0.5;
        enhance_peaks(&mut a, &mut Vec::new());
        assert!(a[3..].iter().all(|&v| v == 0.0));
    }
}
