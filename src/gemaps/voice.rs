//! Voice quality: jitter and shimmer from waveform periods (openSMILE cPitchJitter), and the
//! harmonic descriptors HNR, H1-H2, H1-A3 and the formant amplitudes from the 60 ms spectrum
//! (cHarmonics), as audio-features-spec.md §B.3.4–B.3.5 describes them, quirks included.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner};

use super::framing::{HOP, LEN60, NFFT60, RATE_HZ};
use super::pitch::quad_from_3pts;

/// Jitter and shimmer of one 60 ms F0 frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JitterShimmer {
    /// Local jitter, 0–1 (0 when unvoiced).
    pub jitter: f64,
    /// Local shimmer in dB (0 when unvoiced).
    pub shimmer_db: f64,
}

/// cPitchJitter: a read pointer walks the raw waveform period by period; its state carries from
/// one F0 frame to the next, so one tracker serves one analysis from its first frame.
pub struct JitterTracker {
    last_idx: i64,
    last_mis: i64,
    last_t0: f64,
    last_j: f64,
    last_s: f64,
    cc: Vec<f64>,
}

impl JitterTracker {
    /// A tracker at the start of an analysis.
    pub fn new() -> Self {
        Self {
            last_idx: 0,
            last_mis: 0,
            last_t0: 0.0,
            last_j: 0.0,
            last_s: 0.0,
            cc: Vec::with_capacity(64),
        }
    }

    /// Processes F0 frame `k` with the gated F0 `f0` (Hz, 0 = unvoiced) over the waveform `x`.
    pub fn frame(&mut self, x: &[f64], k: usize, f0: f64) -> JitterShimmer {
        let pp_len = HOP as i64;
        let len_f = LEN60 as i64;
        let to_read0 = pp_len + self.last_mis;
        let mut to_read = to_read0;
        let (mut t0f, mut tmin, mut tmax) = (0i64, 0i64, 0i64);
        if f0 > 0.0 {
            let tf = RATE_HZ / f0;
            t0f = tf.round() as i64;
            tmin = (0.9 * tf).floor() as i64;
            tmax = (1.1 * tf).ceil() as i64;
            to_read = to_read.max(2 * tmax + 2);
        }
        let mut max_read = self.last_mis + len_f;
        if to_read > max_read {
            to_read = max_read;
        }
        let start_vidx = k as i64 * pp_len;
        if start_vidx - self.last_mis != self.last_idx {
            self.last_idx = start_vidx;
            to_read = to_read.min(len_f);
            max_read = max_read.min(len_f);
        }
        let _ = max_read;
        let lo = self.last_idx.clamp(0, x.len() as i64) as usize;
        let hi = (self.last_idx + to_read.max(0)).clamp(0, x.len() as i64) as usize;
        let seg = &x[lo..hi.max(lo)];

        let mut n_periods = 0usize;
        let mut n_local = 0usize;
        let mut sum_period = 0.0;
        let mut sum_diff = 0.0;
        let mut sum_amp = 0.0;
        let mut sum_amp_diff = 0.0;
        let mut last_period = 0i64;
        if f0 > 0.0 && tmin > 1 {
            let n_t = seg.len() as i64;
            let mut start = 0i64;
            let n_lags = (tmax - tmin + 1) as usize;
            while start < n_t - 2 * tmax - 1 {
                self.cc.clear();
                for lag in tmin..=tmax {
                    let s = start as usize;
                    let l = lag as usize;
                    self.cc
                        .push(cross_corr(&seg[s..s + l], &seg[s + l..s + 2 * l]));
                }
                let cc = &self.cc;
                let mut max_i: i64 = -1;
                let mut max = 0.0;
                for i in 1..n_lags.saturating_sub(2) {
                    if cc[i - 1] < cc[i] && cc[i] > cc[i + 1] && (max_i == -1 || cc[i] > max) {
                        max_i = i as i64;
                        max = cc[i];
                    }
                }
                if max_i >= 0 {
                    let pp = tmin + max_i;
                    let os = start as usize;
                    let ppu = pp as usize;
                    let a0 = peak_to_peak(&seg[os..os + ppu]);
                    let a1 = peak_to_peak(&seg[os + ppu..os + 2 * ppu]);
                    start += pp;
                    let mi = max_i as usize;
                    let (xv, cc_i) = quad_from_3pts(
                        (mi - 1) as f64,
                        cc[mi - 1],
                        mi as f64,
                        cc[mi],
                        (mi + 1) as f64,
                        cc[mi + 1],
                    );
                    // Periods and their sums are float32 in the reference; re-measuring the
                    // same period from a shifted lag range then gives exactly zero jitter.
                    let period = ((tmin as f64 + xv).abs() / RATE_HZ) as f32 as f64;
                    if cc_i > 0.5 {
                        sum_period = (sum_period + period) as f32 as f64;
                        n_periods += 1;
                        if self.last_t0 > 0.0 {
                            let diff = (self.last_t0 - period).abs() as f32 as f64;
                            sum_diff = (sum_diff + diff) as f32 as f64;
                            n_local += 1;
                        }
                        self.last_t0 = period;
                        sum_amp += (a0 + a1) / 2.0;
                        sum_amp_diff += (a0 - a1).abs();
                    }
                } else {
                    start += t0f;
                }
                if start < to_read0 - 1 {
                    last_period = start;
                }
            }
            self.last_mis = to_read0 - last_period;
        } else {
            last_period = to_read0;
            self.last_mis = 0;
            self.last_t0 = 0.0;
            self.last_j = 0.0;
            self.last_s = 0.0;
        }
        self.last_idx += last_period;

        let voiced = f0 > 0.0;
        let jitter = if n_periods > 0 && n_local > 0 && voiced {
            let j = (sum_diff / n_local as f64) / (sum_period / n_periods as f64);
            self.last_j = j.min(1.0);
            self.last_j
        } else if n_periods == 0 && voiced {
            self.last_j = self.last_j.min(1.0);
            self.last_j
        } else {
            0.0
        };
        if n_periods > 0 && voiced {
            self.last_s = if sum_amp > 0.0 {
                sum_amp_diff / sum_amp
            } else {
                0.0
            };
        }
        let shimmer_db = if voiced {
            self.last_s = self.last_s.min(1.0);
            20.0 * (self.last_s + 1.0).log10()
        } else {
            0.0
        };
        JitterShimmer { jitter, shimmer_db }
    }
}

impl Default for JitterTracker {
    fn default() -> Self {
        Self::new()
    }
}

/// Pearson correlation of two equally long periods; 0 when either is constant. One pass over
/// the raw sums: the periods are short and centred near zero, so cancellation is negligible.
fn cross_corr(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    // Four interleaved partial sums per moment, so that the loop vectorises.
    let mut acc = [[0.0f64; 4]; 5];
    let (xc, yc) = (x[..n].chunks_exact(4), y[..n].chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a4, b4) in xc.zip(yc) {
        for l in 0..4 {
            let (a, b) = (a4[l], b4[l]);
            acc[0][l] += a;
            acc[1][l] += b;
            acc[2][l] += a * a;
            acc[3][l] += b * b;
            acc[4][l] += a * b;
        }
    }
    for (&a, &b) in xr.iter().zip(yr) {
        acc[0][0] += a;
        acc[1][0] += b;
        acc[2][0] += a * a;
        acc[3][0] += b * b;
        acc[4][0] += a * b;
    }
    let total = |k: usize| (acc[k][0] + acc[k][1]) + (acc[k][2] + acc[k][3]);
    let (sx, sy, sxx, syy, sxy) = (total(0), total(1), total(2), total(3), total(4));
    let nf = n as f64;
    let c = sxy - sx * sy / nf;
    let vx = (sxx - sx * sx / nf).max(0.0);
    let vy = (syy - sy * sy / nf).max(0.0);
    let d = vx.sqrt() * vy.sqrt();
    // The reference divides by zero here; a NaN correlation never wins a peak, nor does 0.
    if d > 0.0 { c / d } else { 0.0 }
}

/// max − min over the period without its first and last sample.
fn peak_to_peak(x: &[f64]) -> f64 {
    if x.len() < 3 {
        return 0.0;
    }
    let inner = &x[1..x.len() - 1];
    let max = inner.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = inner.iter().copied().fold(f64::INFINITY, f64::min);
    max - min
}

/// Harmonic descriptors of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Harmonics {
    /// HNR from the autocorrelation at the pitch period, dB.
    pub hnr_db: f64,
    /// Level of harmonic index 1 minus index 2 (openSMILE's "H1-H2"), dB.
    pub h1_h2: f64,
    /// Level of harmonic index 1 minus the harmonic nearest F3, dB.
    pub h1_a3: f64,
    /// Level of the strongest harmonic near F1, F2, F3 relative to F0, dB.
    pub formant_amp: [f64; 3],
}

impl Harmonics {
    /// What cHarmonics reports for an unvoiced frame.
    pub const UNVOICED: Harmonics = Harmonics {
        hnr_db: 0.0,
        h1_h2: 0.0,
        h1_a3: 0.0,
        formant_amp: [-201.0; 3],
    };
}

const N_HARM: usize = 100;
const N_BINS: usize = NFFT60 / 2 + 1;
const BIN_HZ: f64 = RATE_HZ / NFFT60 as f64;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Harmonic {
    bin: i64,
    freq_interp: f64,
    magnitude: f64,
    mag_interp: f64,
    /// Merged into the previous harmonic (same bin): no peak, level −201 dB.
    merged: bool,
}

/// cHarmonics with its inverse FFT plan.
pub struct HarmonicsAnalyzer {
    ifft: Arc<dyn ComplexToReal<f64>>,
}

/// Buffers of one analysis.
pub struct HarmonicsScratch {
    spec: Vec<Complex<f64>>,
    acf: Vec<f64>,
    work: Vec<Complex<f64>>,
    h: Vec<Harmonic>,
}

impl HarmonicsAnalyzer {
    /// Plans the 1024-point inverse FFT of the ACF.
    pub fn new() -> Self {
        let mut planner = RealFftPlanner::<f64>::new();
        Self {
            ifft: planner.plan_fft_inverse(NFFT60),
        }
    }

    /// Buffers for one analysis.
    pub fn scratch(&self) -> HarmonicsScratch {
        HarmonicsScratch {
            spec: self.ifft.make_input_vec(),
            acf: self.ifft.make_output_vec(),
            work: self.ifft.make_scratch_vec(),
            h: vec![Harmonic::default(); N_HARM],
        }
    }

    /// Descriptors of one 60 ms frame from its magnitudes `mag` (513 bins), the gated F0 (Hz) and
    /// the formant frequencies of the 20 ms frame with the same index (0 = none).
    pub fn frame(
        &self,
        mag: &[f64],
        f0: f64,
        formants_hz: &[f64; 5],
        s: &mut HarmonicsScratch,
    ) -> Harmonics {
        if f0 <= 0.0 {
            return Harmonics::UNVOICED;
        }
        let hnr_db = self.hnr(mag, f0, s);
        let h = &mut s.h;
        find_harmonic_peaks(mag, f0, h);
        // A harmonic in the same bin as the one before it is merged away (the comparison sees
        // the previous entry after its own merge, as in the reference).
        for i in 1..N_HARM {
            if h[i].bin == h[i - 1].bin {
                h[i] = Harmonic {
                    merged: true,
                    ..Harmonic::default()
                };
            }
        }
        // Log levels relative to the raw magnitude of harmonic 0 (F0 itself). Only harmonics 1,
        // 2 and those nearest the formants are used, so only their levels are computed.
        let m0 = h[0].magnitude as f32;
        let lm0 = (m0 as f64).log10();
        let level = |i: usize| {
            let hi = &h[i];
            if i == 0 {
                0.0
            } else if m0 == 0.0 || hi.merged {
                -201.0
            } else if hi.mag_interp > 0.0 {
                (20.0 * (hi.mag_interp.log10() - lm0)).max(-200.0)
            } else {
                -200.0
            }
        };
        let mut fidx = [-1i64; 3];
        for (f, idx) in fidx.iter_mut().enumerate() {
            let c = formants_hz[f] as f32;
            let left = (0.8f32 * c) as f64;
            let right = (1.2f32 * c) as f64;
            let mut max_mag = 0.0;
            for (k, hk) in h.iter().enumerate() {
                if hk.freq_interp >= left && hk.freq_interp <= right && hk.magnitude > max_mag {
                    *idx = k as i64;
                    max_mag = hk.magnitude;
                }
            }
        }
        let h1_h2 = (level(1) - level(2)).clamp(-201.0, 201.0);
        let h1_a3 = if fidx[2] >= 0 {
            level(1) - level(fidx[2] as usize)
        } else {
            level(1) - 201.0
        }
        .clamp(-201.0, 201.0);
        let mut formant_amp = [0.0; 3];
        for (a, &i) in formant_amp.iter_mut().zip(&fidx) {
            *a = if i >= 0 { level(i as usize) } else { 0.0 };
        }
        Harmonics {
            hnr_db,
            h1_h2,
            h1_a3,
            formant_amp,
        }
    }

    fn hnr(&self, mag: &[f64], f0: f64, s: &mut HarmonicsScratch) -> f64 {
        for (c, &m) in s.spec.iter_mut().zip(mag) {
            *c = Complex::new(m * m, 0.0);
        }
        let _ = self
            .ifft
            .process_with_scratch(&mut s.spec, &mut s.acf, &mut s.work);
        for v in s.acf.iter_mut() {
            *v = v.abs();
        }
        let acf = &s.acf[..N_BINS];
        let t = (RATE_HZ / f0).floor() as i64;
        if t <= 0 {
            return 0.0;
        }
        let t = closest_peak(acf, t);
        if t <= 0 {
            return 0.0;
        }
        let at = acf[t as usize];
        let den = acf[0] - at;
        let r = if den == 0.0 { 1e11 } else { at / den };
        if r > 1e11 {
            110.0
        } else if r < 1e-9 {
            -90.0
        } else {
            10.0 * r.log10()
        }
    }
}

impl Default for HarmonicsAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

fn is_peak(x: &[f64], n: i64) -> bool {
    let len = x.len() as i64;
    if n < 0 || n >= len {
        return false;
    }
    let n = n as usize;
    if (n as i64) + 1 < len {
        if n > 0 {
            x[n] > x[n - 1] && x[n] > x[n + 1]
        } else {
            x[0] > x[1]
        }
    } else {
        n > 0 && x[n] > x[n - 1]
    }
}

fn closest_peak(x: &[f64], idx: i64) -> i64 {
    let n = x.len() as i64;
    if is_peak(x, idx) {
        return idx;
    }
    let mut o = 1;
    while idx - o > 0 || idx + o < n - 1 {
        if idx - o > 0 && is_peak(x, idx - o) {
            return idx - o;
        }
        if idx + o < n - 1 && is_peak(x, idx + o) {
            return idx + o;
        }
        o += 1;
    }
    if idx < 0 || idx >= n {
        return idx.clamp(0, n - 1);
    }
    let xi = x[idx as usize];
    let (x0, xn) = (x[0], x[(n - 1) as usize]);
    if x0 > xi && xn <= xi {
        0
    } else if x0 <= xi && xn > xi {
        n - 1
    } else if x0 > xi && xn > xi {
        if idx < n / 2 { 0 } else { n - 1 }
    } else {
        idx
    }
}

/// The bin nearest `freq` at or above `start` (ties round up); 0 beyond the last bin. This is
/// openSMILE's upward scan for the first bin above `freq`, computed directly.
fn freq_to_bin(freq: f32, start: i64) -> i64 {
    let freq = freq as f64;
    let n = N_BINS as i64;
    // First bin strictly above freq.
    let mut b = (freq / BIN_HZ).floor() as i64 + 1;
    while b > 0 && (b - 1) as f64 * BIN_HZ > freq {
        b -= 1;
    }
    while (b as f64) * BIN_HZ <= freq {
        b += 1;
    }
    let b = b.max(start.max(0));
    if b >= n {
        return 0;
    }
    let fb = b as f64 * BIN_HZ;
    let fprev = (b - 1) as f64 * BIN_HZ;
    if fb - freq > freq - fprev { b - 1 } else { b }
}

/// The peak of each harmonic of `f0` in `mag` (openSMILE's search).
fn find_harmonic_peaks(mag: &[f64], f0: f64, h: &mut [Harmonic]) {
    find_harmonic_peaks_from(mag, f0, h, true);
}

/// [`find_harmonic_peaks`]; with `stop_at_last_bin`, the search ends at the first harmonic at or
/// above the last bin (the Nyquist frequency). From there on the full search finds no peak for
/// any harmonic: its candidate bin is 0 (the bin search's "beyond the last bin"), bin 0 is never
/// a harmonic peak, and the neighbourhood scan is empty, so the entry is the empty harmonic —
/// which the rest get directly. The tests compare both ways.
fn find_harmonic_peaks_from(mag: &[f64], f0: f64, h: &mut [Harmonic], stop_at_last_bin: bool) {
    let last_bin_hz = (N_BINS - 1) as f64 * BIN_HZ;
    let f0 = f0 as f32;
    let n_bins = mag.len() as i64;
    let mut last_bin = freq_to_bin(0.5 * f0, 1);
    let first_bin = freq_to_bin(0.5 * f0, last_bin);
    for i in 0..h.len() {
        let fi = i as f32;
        if stop_at_last_bin && f64::from((fi + 1.0) * f0) >= last_bin_hz {
            h[i..].fill(Harmonic::default());
            return;
        }
        let hi = &mut h[i];
        let cand = freq_to_bin((fi + 1.0) * f0, last_bin);
        let mut peak = -1i64;
        if is_peak(mag, cand) {
            peak = cand;
        } else {
            let mut l = cand - 1;
            let mut r = cand + 1;
            let lower = freq_to_bin((fi + 0.5) * f0, last_bin);
            let upper = freq_to_bin((fi + 1.5) * f0, cand);
            while (l >= lower || r <= upper) && peak == -1 {
                if r <= upper {
                    if is_peak(mag, r) {
                        peak = r;
                        break;
                    }
                    r += 1;
                }
                if l >= lower {
                    if is_peak(mag, l) {
                        peak = l;
                        break;
                    }
                    l -= 1;
                }
            }
        }
        if peak >= first_bin && peak < n_bins - 1 && peak >= 1 {
            let p = peak as usize;
            let (fx, my) = quad_from_3pts(
                (p - 1) as f64 * BIN_HZ,
                mag[p - 1],
                p as f64 * BIN_HZ,
                mag[p],
                (p + 1) as f64 * BIN_HZ,
                mag[p + 1],
            );
            *hi = Harmonic {
                bin: peak,
                freq_interp: fx as f32 as f64,
                magnitude: mag[p],
                mag_interp: my as f32 as f64,
                merged: false,
            };
        } else {
            *hi = Harmonic {
                bin: cand,
                ..Harmonic::default()
            };
        }
        last_bin = cand;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemaps::framing::Framer;

    fn tone(f0: f64, amps: &[f64], n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / RATE_HZ;
                amps.iter()
                    .enumerate()
                    .map(|(h, a)| a * (2.0 * std::f64::consts::PI * f0 * (h + 1) as f64 * t).sin())
                    .sum::<f64>()
                    * 0.2
            })
            .collect()
    }

    #[test]
    fn the_harmonic_search_may_stop_at_the_last_bin() {
        // Spectra with peaks everywhere (noise) and F0 from 50 to 1000 Hz, including F0s whose
        // harmonics land exactly on the last bin (8000 Hz = 512 bins).
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut noise = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let exact = [8000.0 / 16.0, 8000.0 / 40.0, 8000.0 / 53.0, 8000.0 / 100.0];
        for trial in 0..400 {
            let mag: Vec<f64> = (0..N_BINS).map(|_| noise()).collect();
            let f0 = match exact.get(trial % 10) {
                Some(&f) if trial % 3 == 0 => f,
                _ => 50.0 + 950.0 * noise(),
            };
            let mut fast = vec![Harmonic::default(); N_HARM];
            let mut full = vec![Harmonic::default(); N_HARM];
            find_harmonic_peaks_from(&mag, f0, &mut fast, true);
            find_harmonic_peaks_from(&mag, f0, &mut full, false);
            assert_eq!(fast, full, "f0 {f0}");
        }
    }

    #[test]
    fn h1_h2_compares_the_second_and_third_harmonic() {
        // openSMILE's "H1" is harmonic index 1 (2·F0): amplitudes 1, 0.5, 0.1 give 20·log10(5).
        let x = tone(200.0, &[1.0, 0.5, 0.1], LEN60);
        let framer = Framer::new();
        let mut fs = framer.scratch();
        framer.long_frame(&x, &mut fs);
        let an = HarmonicsAnalyzer::new();
        let mut s = an.scratch();
        let h = an.frame(&fs.mag60, 200.0, &[0.0; 5], &mut s);
        assert!((h.h1_h2 - 20.0 * 5f64.log10()).abs() < 0.3, "{}", h.h1_h2);
        // The windowed ACF of a periodic frame still decays, which bounds HNR near 13 dB here.
        assert!(h.hnr_db > 10.0, "{}", h.hnr_db);
        assert_eq!(h.formant_amp, [0.0; 3]);
    }

    #[test]
    fn unvoiced_frames_carry_the_formant_amplitude_floor() {
        let an = HarmonicsAnalyzer::new();
        let mut s = an.scratch();
        let h = an.frame(&[0.0; N_BINS], 0.0, &[500.0; 5], &mut s);
        assert_eq!(h, Harmonics::UNVOICED);
    }

    #[test]
    fn perfectly_periodic_wave_has_no_jitter() {
        let x = tone(125.0, &[1.0, 0.6, 0.3], 16_000);
        let mut jt = JitterTracker::new();
        let mut last = JitterShimmer::default();
        for k in 0..50 {
            last = jt.frame(&x, k, 125.0);
        }
        assert!(last.jitter < 1e-3, "{:?}", last);
        assert!(last.shimmer_db < 0.05, "{:?}", last);
    }

    #[test]
    fn unvoiced_frame_resets_jitter_to_zero() {
        let x = tone(125.0, &[1.0], 4_000);
        let mut jt = JitterTracker::new();
        jt.frame(&x, 0, 125.0);
        assert_eq!(jt.frame(&x, 1, 0.0), JitterShimmer::default());
    }
}
