//! Framing, windows and magnitude spectra of the two openSMILE framers (audio-features-spec.md
//! §B.1): 60 ms Gaussian frames (σ = 0.4, FFT 1024) for pitch and voice quality, and 20 ms
//! Hamming frames (FFT 512) for loudness, spectral shape, MFCC and formants. Both hop 10 ms, are
//! left-aligned (frame k starts at sample 160·k) and are centred in their zero-padded FFT buffer.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};

/// Sample rate every descriptor is specified at.
pub const RATE_HZ: f64 = 16_000.0;
/// Hop between frames in samples (10 ms).
pub const HOP: usize = 160;
/// Length of the long (pitch) frame in samples (60 ms).
pub const LEN60: usize = 960;
/// FFT size of the long frame.
pub const NFFT60: usize = 1024;
/// Length of the short (spectral) frame in samples (20 ms).
pub const LEN20: usize = 320;
/// FFT size of the short frame.
pub const NFFT20: usize = 512;

/// Number of complete frames of `len` samples at a 10 ms hop in `n` samples.
pub fn frame_count(n: usize, len: usize) -> usize {
    if n < len { 0 } else { (n - len) / HOP + 1 }
}

/// Windows and FFT plans shared by every analysis.
pub struct Framer {
    gauss: Vec<f64>,
    hamming: Vec<f64>,
    fft60: Arc<dyn RealToComplex<f64>>,
    fft20: Arc<dyn RealToComplex<f64>>,
}

/// Per-analysis buffers of the two framers, reused for every frame.
pub struct FrameScratch {
    buf60: Vec<f64>,
    spec60: Vec<Complex<f64>>,
    work60: Vec<Complex<f64>>,
    buf20: Vec<f64>,
    work20: Vec<Complex<f64>>,
    /// |X| of the latest 60 ms frame, 513 bins.
    pub mag60: Vec<f64>,
    /// Complex spectrum of the latest 20 ms frame, 257 bins (standard e^{−jωn} sign).
    pub spec20: Vec<Complex<f64>>,
    /// |X| of the latest 20 ms frame, 257 bins.
    pub mag20: Vec<f64>,
}

impl Framer {
    /// Builds the windows and plans the two FFTs.
    pub fn new() -> Self {
        let mut planner = RealFftPlanner::<f64>::new();
        let n60 = (LEN60 - 1) as f64;
        let gauss = (0..LEN60)
            .map(|i| {
                let t = (i as f64 - n60 / 2.0) / (0.4 * n60 / 2.0);
                (-0.5 * t * t).exp()
            })
            .collect();
        let n20 = (LEN20 - 1) as f64;
        let hamming = (0..LEN20)
            .map(|i| 0.54 - 0.46 * (2.0 * std::f64::consts::PI * i as f64 / n20).cos())
            .collect();
        Self {
            gauss,
            hamming,
            fft60: planner.plan_fft_forward(NFFT60),
            fft20: planner.plan_fft_forward(NFFT20),
        }
    }

    /// Buffers for one analysis.
    pub fn scratch(&self) -> FrameScratch {
        FrameScratch {
            buf60: vec![0.0; NFFT60],
            spec60: self.fft60.make_output_vec(),
            work60: self.fft60.make_scratch_vec(),
            buf20: vec![0.0; NFFT20],
            work20: self.fft20.make_scratch_vec(),
            mag60: vec![0.0; NFFT60 / 2 + 1],
            spec20: self.fft20.make_output_vec(),
            mag20: vec![0.0; NFFT20 / 2 + 1],
        }
    }

    /// Windows the 960 samples of `frame` and fills `s.mag60`; returns the RMS of the windowed
    /// frame (openSMILE's `e60`, the energy gate of the pitch).
    pub fn long_frame(&self, frame: &[f64], s: &mut FrameScratch) -> f64 {
        let pad = (NFFT60 - LEN60) / 2;
        // The transform leaves its input as scratch: the zero padding is written every time,
        // the frame's own samples overwrite the rest (a short frame is padded with zeros).
        s.buf60[..pad].fill(0.0);
        s.buf60[pad + frame.len().min(LEN60)..].fill(0.0);
        let mut e = 0.0;
        for (i, (&x, &w)) in frame.iter().zip(&self.gauss).enumerate() {
            let v = x * w;
            e += v * v;
            s.buf60[pad + i] = v;
        }
        // The plan's sizes match the buffers by construction, so the transform cannot fail.
        let _ = self
            .fft60
            .process_with_scratch(&mut s.buf60, &mut s.spec60, &mut s.work60);
        // sqrt(re² + im²) rather than the overflow-safe but slow hypot: magnitudes are small.
        for (m, c) in s.mag60.iter_mut().zip(&s.spec60) {
            *m = (c.re * c.re + c.im * c.im).sqrt();
        }
        (e / LEN60 as f64).sqrt()
    }

    /// Windows the 320 samples of `frame` and fills `s.spec20` and `s.mag20`.
    pub fn short_frame(&self, frame: &[f64], s: &mut FrameScratch) {
        let pad = (NFFT20 - LEN20) / 2;
        s.buf20[..pad].fill(0.0);
        s.buf20[pad + frame.len().min(LEN20)..].fill(0.0);
        // The reference's frames are float32; the formant chain is sensitive to that rounding.
        for (i, (&x, &w)) in frame.iter().zip(&self.hamming).enumerate() {
            s.buf20[pad + i] = ((x as f32) * (w as f32)) as f64;
        }
        let _ = self
            .fft20
            .process_with_scratch(&mut s.buf20, &mut s.spec20, &mut s.work20);
        for (m, c) in s.mag20.iter_mut().zip(&s.spec20) {
            *m = (c.re * c.re + c.im * c.im).sqrt();
        }
    }
}

impl Default for Framer {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_counts_follow_complete_frames_only() {
        assert_eq!(frame_count(959, LEN60), 0);
        assert_eq!(frame_count(960, LEN60), 1);
        assert_eq!(frame_count(64_000, LEN60), 395);
        assert_eq!(frame_count(64_000, LEN20), 399);
    }

    #[test]
    fn long_frame_of_a_constant_has_its_energy_at_dc() {
        let framer = Framer::new();
        let mut s = framer.scratch();
        let e = framer.long_frame(&vec![0.5; LEN60], &mut s);
        assert!(e > 0.0 && e < 0.5);
        let dc = s.mag60[0];
        // The Gaussian window is cut at 4.4 % of its peak, so leakage is small but not nil.
        assert!(s.mag60[20..].iter().all(|&m| m < dc * 1e-2));
    }
}
