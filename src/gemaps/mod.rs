//! GeMAPSv01b (62 functionals, 18 LLDs) and eGeMAPSv02 (88 functionals, 25 LLDs) at 16 kHz,
//! matching openSMILE 2.6.0/3.0.x as described in `shared/docs/audio-features-spec.md` §B.
//!
//! Input is the mono 16 kHz `f32` signal of an [`crate::audio::Clip`]; each analysis (a whole
//! clip or one segment) starts fresh, exactly as openSMILE runs one instance per segment. The
//! pipeline per analysis: 20 ms Hamming frames → loudness, spectral shape, MFCC, formants; 60 ms
//! Gaussian frames → SHS pitch candidates → Viterbi smoothing → energy gate → jitter/shimmer and
//! harmonic descriptors; then voiced/unvoiced routing, 3-frame smoothing and the functionals.
//! Values are `f64`; openSMILE computes in `f32`, so results agree to about 1e-4 relative.

// The DSP modules port index-based reference loops one to one, so that each can be checked
// against openSMILE line by line; iterator rewrites would obscure that correspondence.
#[allow(clippy::needless_range_loop)]
mod formants;
#[allow(clippy::needless_range_loop)]
mod framing;
#[allow(clippy::needless_range_loop)]
mod functionals;
pub mod names;
#[allow(clippy::needless_range_loop)]
mod pitch;
#[allow(clippy::needless_range_loop)]
mod spectral;
#[allow(clippy::needless_range_loop)]
mod voice;

use std::sync::Arc;

use rayon::prelude::*;

use formants::{FormantAnalyzer, Formants};
use framing::{FrameScratch, Framer, HOP, LEN20, LEN60, frame_count};
use functionals::{Ext2, amean, peaks2, percentile, segments, sma3, sma3nz, stddev_norm};
use pitch::{Candidates, ShsPitch, semitone, viterbi_smooth};
use spectral::{SpectralAnalyzer, SpectralFrame, mean_square};
use voice::{Harmonics, HarmonicsAnalyzer, JitterTracker};

/// Sample rate the features are specified at.
pub const SAMPLE_RATE_HZ: u32 = 16_000;

/// Shortest analysable input: one 60 ms pitch frame.
pub const MIN_SAMPLES: usize = LEN60;

/// Time between LLD frames, seconds.
pub const FRAME_PERIOD_S: f64 = 0.01;

/// openSMILE reads 16-bit PCM as s/32767, the decoder as s/32768.
const INPUT_GAIN: f64 = 32768.0 / 32767.0;

/// Energy gate of the pitch: frames whose windowed RMS is not above this are unvoiced.
const PITCH_GATE_RMS: f64 = 0.001;

/// Which openSMILE feature set to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FeatureSet {
    /// GeMAPSv01b: 62 functionals of 18 LLDs.
    Gemaps,
    /// eGeMAPSv02: 88 functionals of 25 LLDs.
    Egemaps,
}

impl FeatureSet {
    /// Functional names in output order.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            FeatureSet::Gemaps => &names::GEMAPS_FUNCTIONALS,
            FeatureSet::Egemaps => &names::EGEMAPS_FUNCTIONALS,
        }
    }

    /// LLD names in output order.
    pub fn lld_names(self) -> &'static [&'static str] {
        match self {
            FeatureSet::Gemaps => &names::GEMAPS_LLD,
            FeatureSet::Egemaps => &names::EGEMAPS_LLD,
        }
    }

    /// openSMILE's name of the set.
    pub fn opensmile_name(self) -> &'static str {
        match self {
            FeatureSet::Gemaps => "GeMAPSv01b",
            FeatureSet::Egemaps => "eGeMAPSv02",
        }
    }
}

impl std::str::FromStr for FeatureSet {
    type Err = GemapsError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "gemaps" | "gemapsv01b" => Ok(FeatureSet::Gemaps),
            "egemaps" | "egemapsv02" => Ok(FeatureSet::Egemaps),
            _ => Err(GemapsError::UnknownSet(s.to_owned())),
        }
    }
}

/// Errors of this stage.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GemapsError {
    /// The feature-set name is not one of the supported ones.
    #[error("unknown feature set '{0}': use 'gemaps' (GeMAPSv01b) or 'egemaps' (eGeMAPSv02)")]
    UnknownSet(String),
    /// A segment does not lie inside the clip or is empty.
    #[error(
        "segment {index} [{start_s} s, {end_s} s) is not inside the clip of {clip_s} s or is empty"
    )]
    SegmentOutsideClip {
        /// 0-based segment index.
        index: usize,
        /// Requested start, seconds.
        start_s: f64,
        /// Requested end, seconds.
        end_s: f64,
        /// Clip duration, seconds.
        clip_s: f64,
    },
}

/// A half-open range of sample indices `[start, end)` of a clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleRange {
    /// First sample.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
}

impl SampleRange {
    /// The samples openSMILE-python analyses for `[start_s, end_s)` at 16 kHz: first sample
    /// round(start·16000), length round((end − start)·16000), both rounding ties to even.
    /// `None` for negative, non-finite or reversed bounds.
    pub fn from_seconds(start_s: f64, end_s: f64) -> Option<Self> {
        if !start_s.is_finite() || !end_s.is_finite() || start_s < 0.0 || end_s < start_s {
            return None;
        }
        let rate = SAMPLE_RATE_HZ as f64;
        let start = (start_s * rate).round_ties_even();
        let len = ((end_s - start_s) * rate).round_ties_even();
        if start > usize::MAX as f64 / 2.0 || len > usize::MAX as f64 / 2.0 {
            return None;
        }
        let start = start as usize;
        Some(Self {
            start,
            end: start + len as usize,
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }

    /// True when the range holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Smoothed LLDs, one row per 10 ms frame (frame k starts at k·10 ms), columns as
/// [`FeatureSet::lld_names`].
#[derive(Debug, Clone, PartialEq)]
pub struct LldMatrix {
    names: &'static [&'static str],
    values: Vec<f64>,
}

impl LldMatrix {
    /// Column names.
    pub fn names(&self) -> &'static [&'static str] {
        self.names
    }

    /// Number of frames (rows).
    pub fn frame_count(&self) -> usize {
        self.values.len() / self.names.len()
    }

    /// The LLD values of frame `i`.
    ///
    /// # Panics
    /// If `i >= self.frame_count()`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.names.len();
        &self.values[i * w..(i + 1) * w]
    }

    /// Start time of frame `i`, seconds from the start of the analysed samples.
    pub fn frame_start_s(&self, i: usize) -> f64 {
        i as f64 * FRAME_PERIOD_S
    }
}

/// Precomputed plans shared by all analyses (and threads).
struct Plan {
    framer: Framer,
    shs: ShsPitch,
    harmonics: HarmonicsAnalyzer,
    formants: FormantAnalyzer,
    spectral: SpectralAnalyzer,
}

/// The GeMAPS/eGeMAPS extractor: construct once, then analyse any number of clips or segments.
#[derive(Clone)]
pub struct Extractor {
    set: FeatureSet,
    plan: Arc<Plan>,
}

/// Unsmoothed frame-level descriptors of one analysis.
struct Raw {
    n20: usize,
    n60: usize,
    /// Frames of the 60 ms path the reference's functionals do not see (end of input).
    f0_tail: usize,
    // 20 ms path (n20 frames).
    spec: Vec<SpectralFrame>,
    formants: Vec<Formants>,
    energy: Vec<f64>,
    // 60 ms path (n60 frames).
    semitone: Vec<f64>,
    jitter: Vec<f64>,
    shimmer: Vec<f64>,
    harm: Vec<Harmonics>,
}

impl Extractor {
    /// An extractor for `set`, with windows, FFT plans, filterbanks and tables precomputed.
    pub fn new(set: FeatureSet) -> Self {
        Self {
            set,
            plan: Arc::new(Plan {
                framer: Framer::new(),
                shs: ShsPitch::new(),
                harmonics: HarmonicsAnalyzer::new(),
                formants: FormantAnalyzer::new(),
                spectral: SpectralAnalyzer::new(),
            }),
        }
    }

    /// The feature set this extractor computes.
    pub fn set(&self) -> FeatureSet {
        self.set
    }

    /// The functionals of `samples` (mono, 16 kHz) as one fresh analysis, in the order of
    /// [`FeatureSet::names`]. Inputs shorter than [`MIN_SAMPLES`] give a row of NaN.
    pub fn extract(&self, samples: &[f32]) -> Vec<f64> {
        if samples.len() < MIN_SAMPLES {
            tracing::warn!(
                samples = samples.len(),
                "segment shorter than 60 ms: no GeMAPS frame fits, features are NaN"
            );
            return vec![f64::NAN; self.set.names().len()];
        }
        let raw = self.analyze(samples);
        self.functionals(&raw)
    }

    /// The functionals of each segment of `clip`, each a fresh analysis of just its samples,
    /// computed in parallel. Ranges are clipped to the clip; what is left of a range shorter
    /// than [`MIN_SAMPLES`] gives a row of NaN.
    pub fn extract_segments(&self, clip: &[f32], segments: &[SampleRange]) -> Vec<Vec<f64>> {
        segments
            .par_iter()
            .map(|r| {
                let end = r.end.min(clip.len());
                let start = r.start.min(end);
                self.extract(&clip[start..end])
            })
            .collect()
    }

    /// Smoothed LLDs of `samples`, one row per complete 60 ms frame (openSMILE-python's
    /// duplicated last row is not repeated). Empty for inputs shorter than [`MIN_SAMPLES`].
    pub fn lld(&self, samples: &[f32]) -> LldMatrix {
        self.lld_matrix(samples, true)
    }

    /// The same descriptors before the 3-frame smoothing (openSMILE's raw LLD levels; formant
    /// and harmonic values as reported per frame, not yet routed by voicing).
    pub fn lld_unsmoothed(&self, samples: &[f32]) -> LldMatrix {
        self.lld_matrix(samples, false)
    }

    fn lld_matrix(&self, samples: &[f32], smooth: bool) -> LldMatrix {
        let names = self.set.lld_names();
        if samples.len() < MIN_SAMPLES {
            return LldMatrix {
                names,
                values: Vec::new(),
            };
        }
        let raw = self.analyze(samples);
        let n = raw.n60;
        let e = self.set == FeatureSet::Egemaps;
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(names.len());
        let mut buf = Vec::new();
        let mut push20 = |v: Vec<f64>, cols: &mut Vec<Vec<f64>>| {
            if smooth {
                sma3(&v, &mut buf);
                cols.push(buf[..n].to_vec());
            } else {
                cols.push(v[..n].to_vec());
            }
        };
        let sp = &raw.spec;
        push20(sp.iter().map(|s| s.loudness).collect(), &mut cols);
        push20(sp.iter().map(|s| s.alpha_ratio).collect(), &mut cols);
        push20(sp.iter().map(|s| s.hammarberg).collect(), &mut cols);
        push20(sp.iter().map(|s| s.slope_0_500).collect(), &mut cols);
        push20(sp.iter().map(|s| s.slope_500_1500).collect(), &mut cols);
        if e {
            push20(sp.iter().map(|s| s.flux).collect(), &mut cols);
            for c in 0..4 {
                push20(sp.iter().map(|s| s.mfcc[c]).collect(), &mut cols);
            }
        }
        let nz = |v: Vec<f64>, cols: &mut Vec<Vec<f64>>| {
            if smooth {
                let mut out = Vec::new();
                sma3nz(&v[..n], &mut out);
                cols.push(out);
            } else {
                cols.push(v[..n].to_vec());
            }
        };
        nz(raw.semitone.clone(), &mut cols);
        nz(raw.jitter.clone(), &mut cols);
        nz(raw.shimmer.clone(), &mut cols);
        nz(raw.harm.iter().map(|h| h.hnr_db).collect(), &mut cols);
        nz(raw.harm.iter().map(|h| h.h1_h2).collect(), &mut cols);
        nz(raw.harm.iter().map(|h| h.h1_a3).collect(), &mut cols);
        for f in 0..3 {
            nz(
                raw.formants.iter().map(|x| x.freq_hz[f]).collect(),
                &mut cols,
            );
            if f == 0 || e {
                nz(
                    raw.formants.iter().map(|x| x.bandwidth_hz[f]).collect(),
                    &mut cols,
                );
            }
            nz(
                raw.harm.iter().map(|h| h.formant_amp[f]).collect(),
                &mut cols,
            );
        }
        debug_assert_eq!(cols.len(), names.len());
        let mut values = Vec::with_capacity(n * names.len());
        for k in 0..n {
            for c in &cols {
                values.push(c[k]);
            }
        }
        LldMatrix { names, values }
    }

    /// Frame-level analysis of one input of at least [`MIN_SAMPLES`] samples.
    fn analyze(&self, samples: &[f32]) -> Raw {
        let p = &*self.plan;
        let x: Vec<f64> = samples.iter().map(|&s| s as f64 * INPUT_GAIN).collect();
        let n20 = frame_count(x.len(), LEN20);
        let n60 = frame_count(x.len(), LEN60);
        let mut fs: FrameScratch = p.framer.scratch();

        let mut spec = Vec::with_capacity(n20);
        let mut formants = Vec::with_capacity(n20);
        let mut energy = Vec::with_capacity(n20);
        let mut prev_mag = vec![0.0; fs.mag20.len()];
        let mut form_s = p.formants.scratch();
        for k in 0..n20 {
            let frame = &x[k * HOP..k * HOP + LEN20];
            p.framer.short_frame(frame, &mut fs);
            let prev = (k > 0).then_some(prev_mag.as_slice());
            spec.push(p.spectral.frame(&fs.mag20, prev));
            prev_mag.copy_from_slice(&fs.mag20);
            formants.push(p.formants.frame(&fs.spec20, &mut form_s));
            energy.push(mean_square(frame));
        }

        let mut shs_s = p.shs.scratch();
        let mut cands: Vec<Candidates> = Vec::with_capacity(n60);
        let mut e60 = Vec::with_capacity(n60);
        for k in 0..n60 {
            let frame = &x[k * HOP..k * HOP + LEN60];
            e60.push(p.framer.long_frame(frame, &mut fs));
            cands.push(p.shs.candidates(&fs.mag60, &mut shs_s));
        }
        let smoothed = viterbi_smooth(&cands);
        let f0: Vec<f64> = smoothed
            .frames
            .iter()
            .zip(&e60)
            .map(|(&(f, _), &e)| {
                if (e as f32 as f64) > PITCH_GATE_RMS {
                    f as f64
                } else {
                    0.0
                }
            })
            .collect();
        let semitones: Vec<f64> = f0.iter().map(|&f| semitone(f as f32)).collect();

        let mut harm_s = p.harmonics.scratch();
        let mut jt = JitterTracker::new();
        let mut harm = Vec::with_capacity(n60);
        let mut jitter = Vec::with_capacity(n60);
        let mut shimmer = Vec::with_capacity(n60);
        for k in 0..n60 {
            let js = jt.frame(&x, k, f0[k]);
            jitter.push(js.jitter);
            shimmer.push(js.shimmer_db);
            let h = if f0[k] > 0.0 {
                let frame = &x[k * HOP..k * HOP + LEN60];
                p.framer.long_frame(frame, &mut fs);
                p.harmonics
                    .frame(&fs.mag60, f0[k], &formants[k].freq_hz, &mut harm_s)
            } else {
                Harmonics::UNVOICED
            };
            harm.push(h);
        }
        Raw {
            n20,
            n60,
            f0_tail: smoothed.pending_at_end,
            spec,
            formants,
            energy,
            semitone: semitones,
            jitter,
            shimmer,
            harm,
        }
    }

    fn functionals(&self, raw: &Raw) -> Vec<f64> {
        let e = self.set == FeatureSet::Egemaps;
        let mut out = Vec::with_capacity(self.set.names().len());
        // The reference's functionals miss the 60 ms-path frames that its pitch smoother only
        // decides when it flushes at the end of input (spec §B.6: usually 1, 2 when voicing runs
        // to the end); this reproduces its frame counts exactly.
        let m = raw.n60.saturating_sub(raw.f0_tail.max(1));
        let voiced: Vec<bool> = raw.semitone.iter().map(|&s| s > 1e-6).collect();
        let mut sm = Vec::new();
        let mut nzv = Vec::new();
        let mut sorted = Vec::new();
        let mut pk = Vec::new();

        // Non-zero frames of the sma3nz-smoothed first m frames of a 60 ms-path contour.
        let nonzero = |v: &[f64], sm: &mut Vec<f64>, nzv: &mut Vec<f64>| {
            sma3nz(&v[..raw.n60], sm);
            nzv.clear();
            nzv.extend(sm[..m].iter().copied().filter(|&x| x != 0.0));
        };
        let full = |vals: &[f64], out: &mut Vec<f64>, sorted: &mut Vec<f64>, pk: &mut Vec<Ext2>| {
            if vals.is_empty() {
                out.extend([0.0; 10]);
                return;
            }
            sorted.clear();
            sorted.extend_from_slice(vals);
            sorted.sort_by(f64::total_cmp);
            let p = peaks2(vals, pk);
            let (p20, p50, p80) = (
                percentile(sorted, 0.2),
                percentile(sorted, 0.5),
                percentile(sorted, 0.8),
            );
            out.extend([
                amean(vals),
                stddev_norm(vals),
                p20,
                p50,
                p80,
                (p80 - p20).abs(),
                p.mean_rising,
                p.stddev_rising,
                p.mean_falling,
                p.stddev_falling,
            ]);
        };
        let pair = |vals: &[f64], out: &mut Vec<f64>| {
            out.push(amean(vals));
            out.push(stddev_norm(vals));
        };

        // F0 semitone.
        nonzero(&raw.semitone, &mut sm, &mut nzv);
        let f0_smooth: Vec<f64> = sm[..m].to_vec();
        full(&nzv, &mut out, &mut sorted, &mut pk);
        // Loudness over all 20 ms frames.
        let loud: Vec<f64> = raw.spec.iter().map(|s| s.loudness).collect();
        let mut loud_s = Vec::new();
        sma3(&loud, &mut loud_s);
        full(&loud_s, &mut out, &mut sorted, &mut pk);
        let loud_peaks = peaks2(&loud_s, &mut pk);
        if e {
            let mut s20 = Vec::new();
            let flux: Vec<f64> = raw.spec.iter().map(|s| s.flux).collect();
            sma3(&flux, &mut s20);
            pair(&s20, &mut out);
            for c in 0..4 {
                let v: Vec<f64> = raw.spec.iter().map(|s| s.mfcc[c]).collect();
                sma3(&v, &mut s20);
                pair(&s20, &mut out);
            }
        }
        // Voice quality, harmonics and formants (voiced frames).
        let zero_unvoiced = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .enumerate()
                .map(|(k, x)| if voiced[k] { x } else { 0.0 })
                .collect()
        };
        let mut group: Vec<Vec<f64>> = vec![
            raw.jitter.clone(),
            raw.shimmer.clone(),
            raw.harm.iter().map(|h| h.hnr_db).collect(),
            raw.harm.iter().map(|h| h.h1_h2).collect(),
            raw.harm.iter().map(|h| h.h1_a3).collect(),
        ];
        for f in 0..3 {
            group.push(zero_unvoiced(
                raw.formants[..raw.n60]
                    .iter()
                    .map(|x| x.freq_hz[f])
                    .collect(),
            ));
            if f == 0 || e {
                group.push(zero_unvoiced(
                    raw.formants[..raw.n60]
                        .iter()
                        .map(|x| x.bandwidth_hz[f])
                        .collect(),
                ));
            }
            group.push(raw.harm.iter().map(|h| h.formant_amp[f]).collect());
        }
        for v in &group {
            nonzero(v, &mut sm, &mut nzv);
            pair(&nzv, &mut out);
        }
        // Spectral shape of voiced and of unvoiced frames (60 ms-path count).
        let spectral_at = |k: usize, i: usize| -> f64 {
            let s = &raw.spec[k];
            match i {
                0 => s.alpha_ratio,
                1 => s.hammarberg,
                2 => s.slope_0_500,
                3 => s.slope_500_1500,
                4 => s.flux,
                c => s.mfcc[c - 5],
            }
        };
        let n_voiced_desc = if e { 9 } else { 4 };
        let routed = |i: usize, want_voiced: bool| -> Vec<f64> {
            (0..raw.n60)
                .map(|k| {
                    if voiced[k] == want_voiced {
                        spectral_at(k, i)
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        for i in 0..n_voiced_desc {
            nonzero(&routed(i, true), &mut sm, &mut nzv);
            pair(&nzv, &mut out);
        }
        let n_unvoiced_desc = if e { 5 } else { 4 };
        for i in 0..n_unvoiced_desc {
            nonzero(&routed(i, false), &mut sm, &mut nzv);
            out.push(amean(&nzv));
        }
        // Temporal features.
        out.push(loud_peaks.num_peaks as f64 / (loud_s.len() as f64 * FRAME_PERIOD_S));
        let vs = segments(&f0_smooth, true);
        let us = segments(&f0_smooth, false);
        out.extend([
            vs.per_sec,
            vs.mean_len_s,
            vs.stddev_len_s,
            us.mean_len_s,
            us.stddev_len_s,
        ]);
        if e {
            let leq = amean(&raw.energy).max(1e-12);
            out.push(10.0 * leq.log10());
        }
        debug_assert_eq!(out.len(), self.set.names().len());
        let _ = raw.n20;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_ranges_round_ties_to_even() {
        let r = SampleRange::from_seconds(0.5, 2.0).unwrap();
        assert_eq!((r.start, r.end), (8000, 32000));
        // 1/32000 s is half a sample: start rounds 0.5 → 0, length 0.5 → 0.
        let r = SampleRange::from_seconds(1.0 / 32000.0, 2.0 / 32000.0).unwrap();
        assert_eq!((r.start, r.len()), (0, 0));
        assert!(SampleRange::from_seconds(2.0, 1.0).is_none());
        assert!(SampleRange::from_seconds(f64::NAN, 1.0).is_none());
    }

    #[test]
    fn feature_sets_have_the_documented_sizes() {
        assert_eq!(FeatureSet::Gemaps.names().len(), 62);
        assert_eq!(FeatureSet::Egemaps.names().len(), 88);
        assert_eq!(FeatureSet::Gemaps.lld_names().len(), 18);
        assert_eq!(FeatureSet::Egemaps.lld_names().len(), 25);
        assert_eq!("EGEMAPS".parse::<FeatureSet>(), Ok(FeatureSet::Egemaps));
        assert!("mfcc".parse::<FeatureSet>().is_err());
    }
}
