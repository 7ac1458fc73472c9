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
mod shared;
#[allow(clippy::needless_range_loop)]
mod spectral;
#[allow(clippy::needless_range_loop)]
mod voice;

use std::sync::Arc;

use rayon::prelude::*;

pub use shared::ClipFrames;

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

/// Inputs of up to this many 60 ms frames (about 41 s) keep their spectra for the harmonics.
const MAG_CACHE_FRAMES: usize = 4096;

/// Energy gate of the pitch: frames whose windowed RMS is not above this are unvoiced.
const PITCH_GATE_RMS: f64 = 0.001;

/// Whether a 60 ms frame with windowed RMS `e60` passes the pitch's energy gate (compared in
/// float32, as the reference stores it).
fn passes_pitch_gate(e60: f64) -> bool {
    (e60 as f32 as f64) > PITCH_GATE_RMS
}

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
    /// [`from_seconds`](Self::from_seconds) cut to a clip of `clip_len` samples; empty for
    /// bounds that name no samples (a window the pipeline clipped to the audio never does).
    pub fn clipped(start_s: f64, end_s: f64, clip_len: usize) -> Self {
        Self::from_seconds(start_s, end_s).map_or(Self { start: 0, end: 0 }, |r| Self {
            start: r.start.min(clip_len),
            end: r.end.min(clip_len),
        })
    }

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

    /// The range with its start moved to the nearest multiple of 10 ms (160 samples; halfway
    /// rounds up), not past its end. Segments starting there share their frames with the
    /// clip's frames, which [`Extractor::extract_segments`] exploits.
    pub fn on_frame_grid(self) -> Self {
        let hop = framing::HOP;
        let start = ((self.start + hop / 2) / hop * hop).min(self.end);
        Self {
            start,
            end: self.end,
        }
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
        let raw = self.analyze(samples, false);
        self.functionals(&raw)
    }

    /// The functionals of each segment of `clip`, each the result of a fresh analysis of just
    /// its samples, computed in parallel. Ranges are clipped to the clip; what is left of a range
    /// shorter than [`MIN_SAMPLES`] gives a row of NaN. Segments that start on the clip's 10 ms
    /// frame grid (see [`SampleRange::on_frame_grid`]) share the work on the frames they have in
    /// common, with results identical to [`extract_segments_fresh`](Self::extract_segments_fresh).
    pub fn extract_segments(&self, clip: &[f32], segments: &[SampleRange]) -> Vec<Vec<f64>> {
        self.extract_segments_shared(clip, segments)
    }

    /// [`extract_segments`](Self::extract_segments) with every segment analysed on its own
    /// (the reference the shared analysis is tested against).
    pub fn extract_segments_fresh(&self, clip: &[f32], segments: &[SampleRange]) -> Vec<Vec<f64>> {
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
        let raw = self.analyze(samples, true);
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

    /// Frame-level analysis of one input of at least [`MIN_SAMPLES`] samples; formants of
    /// unvoiced frames only when `all_formants`.
    fn analyze(&self, samples: &[f32], all_formants: bool) -> Raw {
        let p = &*self.plan;
        let x: Vec<f64> = samples.iter().map(|&s| s as f64 * INPUT_GAIN).collect();
        let n20 = frame_count(x.len(), LEN20);
        let n60 = frame_count(x.len(), LEN60);
        let mut fs: FrameScratch = p.framer.scratch();

        let mut shs_s = p.shs.scratch();
        let mut cands: Vec<Candidates> = Vec::with_capacity(n60);
        let mut e60 = Vec::with_capacity(n60);
        // The harmonics pass needs the 60 ms spectra again once F0 is known. Slot-sized inputs
        // keep them (as the reference's float32) instead of recomputing; long inputs recompute
        // to bound memory.
        let n_mag = fs.mag60.len();
        let cache_mag = n60 <= MAG_CACHE_FRAMES;
        let mut mag_cache: Vec<f32> = Vec::with_capacity(if cache_mag { n60 * n_mag } else { 0 });
        for k in 0..n60 {
            let frame = &x[k * HOP..k * HOP + LEN60];
            e60.push(p.framer.long_frame(frame, &mut fs));
            cands.push(p.shs.candidates(&fs.mag60, &mut shs_s));
            if cache_mag {
                mag_cache.extend(fs.mag60.iter().map(|&m| m as f32));
            }
        }
        let smoothed = viterbi_smooth(&cands);
        let f0: Vec<f64> = smoothed
            .frames
            .iter()
            .zip(&e60)
            .map(
                |(&(f, _), &e)| {
                    if passes_pitch_gate(e) { f as f64 } else { 0.0 }
                },
            )
            .collect();
        let semitones: Vec<f64> = f0.iter().map(|&f| semitone(f as f32)).collect();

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
            // Functionals use formants of voiced frames only (harmonics and the voiced copies),
            // so unvoiced frames skip the LPC unless every frame's LLD is wanted.
            let needed = all_formants || semitones.get(k).is_some_and(|&s| s > 1e-6);
            formants.push(if needed {
                p.formants.frame(&fs.spec20, &mut form_s)
            } else {
                Formants::default()
            });
            energy.push(mean_square(frame));
        }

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
                if cache_mag {
                    let cached = &mag_cache[k * n_mag..(k + 1) * n_mag];
                    for (m, &c) in fs.mag60.iter_mut().zip(cached) {
                        *m = c as f64;
                    }
                } else {
                    let frame = &x[k * HOP..k * HOP + LEN60];
                    p.framer.long_frame(frame, &mut fs);
                    for m in fs.mag60.iter_mut() {
                        *m = *m as f32 as f64;
                    }
                }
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

    fn lcg_noise(n: usize, amp: f32, seed: u64) -> Vec<f32> {
        let mut st = seed;
        (0..n)
            .map(|_| {
                st = st
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((st >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * amp
            })
            .collect()
    }

    fn tone(f: f32, amp: f32, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| amp * (2.0 * std::f32::consts::PI * f * i as f32 / 16_000.0).sin())
            .collect()
    }

    fn value(set: FeatureSet, row: &[f64], name: &str) -> f64 {
        row[set.names().iter().position(|n| *n == name).unwrap()]
    }

    #[test]
    fn digital_silence_gives_the_reference_floor_values() {
        let set = FeatureSet::Egemaps;
        let row = Extractor::new(set).extract(&vec![0.0; 16_000]);
        assert!(row.iter().all(|v| v.is_finite()));
        assert_eq!(value(set, &row, "equivalentSoundLevel_dBp"), -120.0);
        assert!((value(set, &row, "slopeUV0-500_sma3nz_amean") - 0.112).abs() < 1e-9);
        assert_eq!(value(set, &row, "F0semitoneFrom27.5Hz_sma3nz_amean"), 0.0);
        assert_eq!(value(set, &row, "VoicedSegmentsPerSec"), 0.0);
        // The whole clip is one unvoiced run, one frame short as in openSMILE.
        let n60 = (16_000 - 960) / 160 + 1;
        let want = (n60 - 1 - 1) as f64 * 0.01;
        assert!((value(set, &row, "MeanUnvoicedSegmentLength") - want).abs() < 1e-9);
    }

    #[test]
    fn hard_inputs_never_panic_and_give_finite_features() {
        let n = 24_000;
        let mut clipped = tone(220.0, 3.0, n);
        clipped.iter_mut().for_each(|v| *v = v.clamp(-1.0, 1.0));
        let dc: Vec<f32> = tone(180.0, 0.2, n).iter().map(|v| v + 0.5).collect();
        let mut impulses = vec![0.0f32; n];
        impulses.iter_mut().step_by(137).for_each(|v| *v = 1.0);
        let inputs: Vec<(&str, Vec<f32>)> = vec![
            ("silence", vec![0.0; n]),
            ("clipped", clipped),
            ("dc offset", dc),
            ("constant", vec![0.7; n]),
            ("tone 100 Hz", tone(100.0, 0.5, n)),
            ("tone 440 Hz", tone(440.0, 0.5, n)),
            ("tone 3 kHz", tone(3000.0, 0.5, n)),
            ("tone at Nyquist/2", tone(4000.0, 0.9, n)),
            ("noise", lcg_noise(n, 0.5, 1)),
            ("faint noise", lcg_noise(n, 1e-6, 2)),
            ("impulses", impulses),
        ];
        for set in [FeatureSet::Gemaps, FeatureSet::Egemaps] {
            let ex = Extractor::new(set);
            for (label, x) in &inputs {
                let row = ex.extract(x);
                assert_eq!(row.len(), set.names().len());
                for (name, v) in set.names().iter().zip(&row) {
                    assert!(v.is_finite(), "{label}: {name} = {v}");
                }
                let lld = ex.lld(x);
                assert!((0..lld.frame_count()).all(|i| lld.row(i).iter().all(|v| v.is_finite())));
            }
        }
    }

    #[test]
    fn non_finite_samples_do_not_panic() {
        // Float WAVs can carry NaN or infinities; the features may be NaN but nothing panics.
        let mut x = tone(200.0, 0.3, 8_000);
        x[1000] = f32::NAN;
        x[3000] = f32::INFINITY;
        x[5000] = f32::NEG_INFINITY;
        for set in [FeatureSet::Gemaps, FeatureSet::Egemaps] {
            let ex = Extractor::new(set);
            assert_eq!(ex.extract(&x).len(), set.names().len());
            assert_eq!(ex.lld(&x).frame_count(), (8_000 - 960) / 160 + 1);
        }
    }

    #[test]
    fn a_voiced_tone_is_tracked_and_white_noise_is_not() {
        let set = FeatureSet::Gemaps;
        let ex = Extractor::new(set);
        // A 150 Hz tone with harmonics: F0 ≈ 12·log2(150/27.5) ≈ 29.37 semitones.
        let harmonic: Vec<f32> = (0..32_000)
            .map(|i| {
                let t = i as f32 / 16_000.0;
                (1..=6)
                    .map(|h| (2.0 * std::f32::consts::PI * 150.0 * h as f32 * t).sin() / h as f32)
                    .sum::<f32>()
                    * 0.2
            })
            .collect();
        let row = ex.extract(&harmonic);
        let f0 = value(set, &row, "F0semitoneFrom27.5Hz_sma3nz_amean");
        assert!((f0 - 12.0 * (150.0f64 / 27.5).log2()).abs() < 0.2, "{f0}");
        let noise = ex.extract(&lcg_noise(32_000, 0.3, 9));
        assert_eq!(value(set, &noise, "F0semitoneFrom27.5Hz_sma3nz_amean"), 0.0);
        assert_eq!(
            value(set, &noise, "F1amplitudeLogRelF0_sma3nz_amean"),
            -201.0
        );
    }

    #[test]
    fn segments_shorter_than_60_ms_give_a_row_of_nan() {
        let ex = Extractor::new(FeatureSet::Gemaps);
        for n in [0, 1, 959] {
            let row = ex.extract(&vec![0.1; n]);
            assert_eq!(row.len(), 62);
            assert!(row.iter().all(|v| v.is_nan()));
        }
        assert!(ex.extract(&vec![0.1; 960]).iter().all(|v| v.is_finite()));
        assert_eq!(ex.lld(&vec![0.1; 959]).frame_count(), 0);
    }

    #[test]
    fn each_segment_is_a_fresh_analysis_of_its_samples() {
        let ex = Extractor::new(FeatureSet::Egemaps);
        let clip = lcg_noise(40_000, 0.2, 5)
            .iter()
            .zip(tone(130.0, 0.3, 40_000))
            .map(|(a, b)| a + b)
            .collect::<Vec<_>>();
        let ranges = [
            SampleRange {
                start: 0,
                end: 16_000,
            },
            SampleRange {
                start: 8_000,
                end: 30_000,
            },
            SampleRange {
                start: 39_500,
                end: 45_000,
            },
        ];
        let rows = ex.extract_segments(&clip, &ranges);
        assert_eq!(rows[0], ex.extract(&clip[..16_000]));
        assert_eq!(rows[1], ex.extract(&clip[8_000..30_000]));
        // Clipped to the clip: 500 samples remain, shorter than one frame.
        assert!(rows[2].iter().all(|v| v.is_nan()));
    }

    #[test]
    fn lld_has_one_row_per_complete_60_ms_frame() {
        let ex = Extractor::new(FeatureSet::Egemaps);
        let m = ex.lld(&tone(200.0, 0.3, 16_000));
        assert_eq!(m.frame_count(), (16_000 - 960) / 160 + 1);
        assert_eq!(m.names().len(), 25);
        assert_eq!(m.row(3).len(), 25);
        assert!((m.frame_start_s(3) - 0.03).abs() < 1e-12);
    }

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
