//! Descriptors of the 20 ms Hamming spectrum: loudness (26-band mel power spectrum → equal
//! loudness weighting → cube-root compression → mean), alpha ratio, Hammarberg index, the two
//! log-spectral slopes, spectral flux and MFCC 1–4 (audio-features-spec.md §B.3.7–B.3.10).

use super::framing::{NFFT20, RATE_HZ};

const N_BINS: usize = NFFT20 / 2 + 1;
const BIN_HZ: f64 = RATE_HZ / NFFT20 as f64;
const N_BANDS: usize = 26;
/// Last bin inside the 0–5000 Hz analysis range (5000 Hz itself).
const LAST_BIN_5K: usize = 160;

/// Spectral-shape descriptors of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpectralFrame {
    /// Loudness (auditory spectrum mean).
    pub loudness: f64,
    /// Energy ratio 1–5 kHz over 0–1 kHz, dB.
    pub alpha_ratio: f64,
    /// Peak ratio 0–2 kHz over 2–5 kHz, dB.
    pub hammarberg: f64,
    /// Log-spectral slope 0–500 Hz, dB/Hz.
    pub slope_0_500: f64,
    /// Log-spectral slope 500–1500 Hz, dB/Hz.
    pub slope_500_1500: f64,
    /// Spectral flux against the previous frame of the analysis.
    pub flux: f64,
    /// MFCC 1–4.
    pub mfcc: [f64; 4],
}

/// Mel filterbank, equal-loudness weights and DCT tables.
pub struct SpectralAnalyzer {
    /// (bin, band receiving the falling edge or none, weight of the falling edge).
    mel_bins: Vec<(usize, Option<usize>, Option<usize>, f64)>,
    eql: [f64; N_BANDS],
    dct: [[f64; N_BANDS]; 4],
    slope_bins: [(usize, usize); 2],
}

fn mel(f: f64) -> f64 {
    1127.0 * (1.0 + f / 700.0).ln()
}

fn mel_inv(m: f64) -> f64 {
    700.0 * ((m / 1127.0).exp() - 1.0)
}

fn equal_loudness(f: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let w2 = w * w;
    let c = w2 + 6_300_000.0;
    1e32 * ((w2 + 56.8e6) * w2 * w2) / (c * c * (w2 + 0.38e9) * (w2 * w2 * w2 * w + 1.7e31))
}

impl SpectralAnalyzer {
    /// Builds the 26-band 20–8000 Hz mel filterbank and the other tables.
    pub fn new() -> Self {
        let (lo, hi) = (mel(20.0), mel(8000.0));
        let step = (hi - lo) / (N_BANDS + 1) as f64;
        let edges: Vec<f64> = (0..N_BANDS + 2).map(|m| lo + m as f64 * step).collect();
        let n_lo = (20.0 / BIN_HZ).round() as usize;
        let n_hi = (8000.0 / BIN_HZ).round() as usize;
        let mut mel_bins = Vec::new();
        for n in n_lo + 1..n_hi {
            let mu = mel(n as f64 * BIN_HZ);
            // Segment m: c_m < μ ≤ c_{m+1}; band m−1 falls, band m rises over it.
            if let Some(m) = (0..N_BANDS + 1).find(|&m| mu > edges[m] && mu <= edges[m + 1]) {
                let w_fall = (edges[m + 1] - mu) / (edges[m + 1] - edges[m]);
                let falling = m.checked_sub(1).filter(|&b| b < N_BANDS);
                let rising = Some(m).filter(|&b| b < N_BANDS);
                mel_bins.push((n, falling, rising, w_fall));
            }
        }
        let mut eql = [0.0; N_BANDS];
        for (b, e) in eql.iter_mut().enumerate() {
            *e = equal_loudness(mel_inv(edges[b + 1]));
        }
        let mut dct = [[0.0; N_BANDS]; 4];
        for (i, row) in dct.iter_mut().enumerate() {
            let c = (i + 1) as f64;
            let lifter = 1.0 + 11.0 * (std::f64::consts::PI * c / 22.0).sin();
            for (m, v) in row.iter_mut().enumerate() {
                *v = (2.0 / N_BANDS as f64).sqrt()
                    * (std::f64::consts::PI * c * (m as f64 + 0.5) / N_BANDS as f64).cos()
                    * lifter;
            }
        }
        Self {
            mel_bins,
            eql,
            dct,
            slope_bins: [slope_range(0.0, 500.0), slope_range(500.0, 1500.0)],
        }
    }

    /// Descriptors of one frame from its magnitudes `mag` (257 bins); `prev` is the previous
    /// frame's magnitudes, or `None` for the first frame of the analysis.
    pub fn frame(&self, mag: &[f64], prev: Option<&[f64]>) -> SpectralFrame {
        let mut bands = [0.0f64; N_BANDS];
        for &(n, fall, rise, w) in &self.mel_bins {
            let p = mag[n] * mag[n];
            if let Some(b) = fall {
                bands[b] += w * p;
            }
            if let Some(b) = rise {
                bands[b] += (1.0 - w) * p;
            }
        }
        let loudness = bands
            .iter()
            .zip(&self.eql)
            .map(|(&e, &w)| (e.max(9.3e-10) * w).powf(0.33))
            .sum::<f64>()
            / N_BANDS as f64;
        let scale = 32767.0f64 * 32767.0;
        // Each band's log energy once, not once per coefficient (the same values).
        let log_bands = bands.map(|e| (e * scale).max(1.0).ln());
        let mut mfcc = [0.0; 4];
        for (c, row) in mfcc.iter_mut().zip(&self.dct) {
            *c = log_bands.iter().zip(row).map(|(&l, &d)| l * d).sum();
        }

        let power = |k: usize| mag[k] * mag[k];
        let log_p = |k: usize| {
            let p = power(k);
            if p <= 1e-14 { -140.0 } else { 10.0 * p.log10() }
        };
        let bin_1k = (1000.0 / BIN_HZ) as usize;
        let bin_2k = (2000.0 / BIN_HZ) as usize;
        let den: f64 = (0..bin_1k).map(power).sum();
        let num: f64 = (bin_1k..=LAST_BIN_5K).map(power).sum();
        let alpha_ratio = if den == 0.0 {
            0.0
        } else if num <= 1e-14 {
            10.0 * (1e-14 / den).log10()
        } else {
            10.0 * (num / den).log10()
        };
        let max_lo = (0..bin_2k).map(power).fold(0.0, f64::max);
        let max_hi = (bin_2k..=LAST_BIN_5K).map(power).fold(0.0, f64::max);
        let hammarberg = if max_hi == 0.0 {
            0.0
        } else if max_lo <= 1e-14 {
            10.0 * (1e-14 / max_hi).log10()
        } else {
            10.0 * (max_lo / max_hi).log10()
        };
        let slope = |(il, ir): (usize, usize)| {
            let (mut sf, mut sf2, mut sfl, mut sl) = (0.0, 0.0, 0.0, 0.0);
            for k in il..=ir {
                let f = k as f64 * BIN_HZ;
                let l = log_p(k);
                sf += f;
                sf2 += f * f;
                sfl += f * l;
                sl += l;
            }
            // The reference counts iR − iL points although it sums iR − iL + 1.
            let n = (ir - il) as f64;
            let d = n * sf2 - sf * sf;
            if d == 0.0 {
                0.0
            } else {
                (n * sfl - sf * sl) / d
            }
        };
        let flux = match prev {
            Some(p) => {
                let s: f64 = (0..LAST_BIN_5K)
                    .map(|j| (mag[j] - p[j]) * (mag[j] - p[j]))
                    .sum();
                (s / LAST_BIN_5K as f64).sqrt()
            }
            None => 0.0,
        };
        SpectralFrame {
            loudness,
            alpha_ratio,
            hammarberg,
            slope_0_500: slope(self.slope_bins[0]),
            slope_500_1500: slope(self.slope_bins[1]),
            flux,
            mfcc,
        }
    }
}

impl Default for SpectralAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

/// Bins iL..=iR of a slope band at 16 kHz / 512, where both edges fall on bins.
fn slope_range(lo_hz: f64, hi_hz: f64) -> (usize, usize) {
    let il = (lo_hz / BIN_HZ).floor() as usize;
    let ir = ((hi_hz / BIN_HZ).ceil() as usize).min(N_BINS - 1);
    (il, ir)
}

/// Mean square of an unwindowed frame (the energy averaged into LEq).
pub fn mean_square(frame: &[f64]) -> f64 {
    if frame.is_empty() {
        return 0.0;
    }
    frame.iter().map(|x| x * x).sum::<f64>() / frame.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digital_silence_gives_the_reference_floor_values() {
        let sa = SpectralAnalyzer::new();
        let f = sa.frame(&[0.0; N_BINS], None);
        assert!((f.slope_0_500 - 0.112).abs() < 1e-9, "{}", f.slope_0_500);
        assert_eq!(f.alpha_ratio, 0.0);
        assert_eq!(f.hammarberg, 0.0);
        assert_eq!(f.mfcc, [0.0; 4]);
        assert!(f.loudness > 0.0 && f.loudness < 1e-2);
    }

    #[test]
    fn slope_bands_cover_the_documented_bins() {
        assert_eq!(slope_range(0.0, 500.0), (0, 16));
        assert_eq!(slope_range(500.0, 1500.0), (16, 48));
    }

    #[test]
    fn flux_is_zero_for_a_repeated_frame_and_positive_for_a_change() {
        let sa = SpectralAnalyzer::new();
        let a = vec![1.0; N_BINS];
        let b = vec![2.0; N_BINS];
        assert_eq!(sa.frame(&a, Some(&a)).flux, 0.0);
        assert!((sa.frame(&b, Some(&a)).flux - 1.0).abs() < 1e-12);
    }

    #[test]
    fn louder_spectrum_is_louder() {
        let sa = SpectralAnalyzer::new();
        let quiet = sa.frame(&vec![1.0; N_BINS], None).loudness;
        let loud = sa.frame(&vec![10.0; N_BINS], None).loudness;
        assert!(loud > quiet * 4.0);
    }
}
