//! Praat-compatible pitch: "Sound: To Pitch (ac)" (Boersma 1993) → [`PitchTrack`].
//!
//! Takes mono samples (any rate ≥ 8 kHz; the pipeline uses the 16 kHz [`crate::audio::Clip`])
//! and returns F0 in Hz on Praat's frame grid, 0 for unvoiced frames. It follows
//! `shared/docs/audio-features-spec.md` §A exactly, including the sinc-interpolation window of
//! Praat ≤ 6.4.22, so that it reproduces Praat 6.1.38 (parselmouth 0.4.7): frame timing (A.3),
//! per-frame candidates from the window-corrected autocorrelation with sinc/Brent refinement
//! (A.4, A.6) and the Viterbi path finder (A.5). [`PitchTracker::new`] validates the settings and
//! plans every size, window and FFT; [`PitchTracker::track`] analyses the frames in parallel with
//! per-thread scratch space and then runs the (sequential) path finder.

use std::f64::consts::{LOG2_E, PI};
use std::sync::Arc;

use rayon::prelude::*;
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use thiserror::Error;

/// A pitch contour on Praat's frame grid: frame `i` is centred at
/// `first_frame_s + i · time_step_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchTrack {
    /// Centre of frame 0, in seconds from the start of the clip.
    pub first_frame_s: f64,
    /// Distance between frame centres, in seconds.
    pub time_step_s: f64,
    /// F0 of each frame in Hz; 0 for an unvoiced frame (as Praat's `selected_array`).
    pub f0_hz: Vec<f64>,
}

impl PitchTrack {
    /// Centre time of frame `i`, in seconds.
    pub fn frame_time_s(&self, i: usize) -> f64 {
        self.first_frame_s + i as f64 * self.time_step_s
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.f0_hz.len()
    }

    /// True when the clip was too short for a single frame.
    pub fn is_empty(&self) -> bool {
        self.f0_hz.is_empty()
    }
}

/// The lowest sample rate the tracker accepts.
pub const MIN_SAMPLE_RATE_HZ: u32 = 8_000;

/// The most candidates per frame (after Praat raises the count to `ceiling / floor`).
pub const MAX_CANDIDATES: usize = 1_000;

/// The largest FFT the tracker plans (a lower floor needs a longer window).
const MAX_FFT_LEN: usize = 1 << 22;

/// Parameters of "To Pitch (ac)"; [`Default`] gives Praat's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchSettings {
    /// Distance between frame centres in seconds; `None` is Praat's "0 (auto)", which is
    /// 0.75 / floor (0.01 s at 75 Hz).
    pub time_step_s: Option<f64>,
    /// Pitch floor in Hz: sets the window length (3 periods) and the longest lag.
    pub floor_hz: f64,
    /// Pitch ceiling in Hz (clipped to the Nyquist frequency): candidates at or above it count
    /// as unvoiced.
    pub ceiling_hz: f64,
    /// Candidates kept per frame, counting the unvoiced one (raised to `floor(ceiling / floor)`
    /// when smaller, as Praat does).
    pub max_candidates: usize,
    /// Praat's "very accurate": a Gaussian window of 6 periods instead of a Hanning window of 3.
    pub very_accurate: bool,
    /// Frames whose peak is below this fraction of the clip's peak lean towards unvoiced.
    pub silence_threshold: f64,
    /// Strength of the unvoiced candidate; half of it is the least autocorrelation a peak needs.
    pub voicing_threshold: f64,
    /// Favour for high candidates, per octave.
    pub octave_cost: f64,
    /// Cost of an octave jump between frames (scaled by 0.01 s / time step).
    pub octave_jump_cost: f64,
    /// Cost of a voiced/unvoiced transition (scaled by 0.01 s / time step).
    pub voiced_unvoiced_cost: f64,
}

impl Default for PitchSettings {
    /// `To Pitch (ac): 0, 75, 15, "no", 0.03, 0.45, 0.01, 0.35, 0.14, 600`.
    fn default() -> Self {
        Self {
            time_step_s: None,
            floor_hz: 75.0,
            ceiling_hz: 600.0,
            max_candidates: 15,
            very_accurate: false,
            silence_threshold: 0.03,
            voicing_threshold: 0.45,
            octave_cost: 0.01,
            octave_jump_cost: 0.35,
            voiced_unvoiced_cost: 0.14,
        }
    }
}

/// Why a [`PitchTracker`] cannot be built with these settings.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PitchError {
    /// The sample rate is below [`MIN_SAMPLE_RATE_HZ`].
    #[error("sample rate {rate_hz} Hz is below the {min_hz} Hz the pitch tracker needs")]
    SampleRateTooLow {
        /// The rate given.
        rate_hz: u32,
        /// [`MIN_SAMPLE_RATE_HZ`].
        min_hz: u32,
    },
    /// A numeric setting is out of its range (or not finite).
    #[error("pitch setting `{name}` must be {expected}, found {found}")]
    InvalidSetting {
        /// The field of [`PitchSettings`].
        name: &'static str,
        /// The allowed range, in words.
        expected: &'static str,
        /// The value given.
        found: f64,
    },
    /// The ceiling is not above the floor.
    #[error("pitch ceiling {ceiling_hz} Hz must be greater than the pitch floor {floor_hz} Hz")]
    CeilingNotAboveFloor {
        /// The floor given.
        floor_hz: f64,
        /// The ceiling given.
        ceiling_hz: f64,
    },
    /// The candidate count is below 2 or (after raising it to `ceiling / floor`) above
    /// [`MAX_CANDIDATES`].
    #[error(
        "pitch setting `max_candidates` must be 2..={MAX_CANDIDATES} (after raising it to \
         ceiling/floor), found {found}"
    )]
    CandidatesOutOfRange {
        /// The count that would be used.
        found: usize,
    },
    /// The window holds fewer than 6 samples: the floor is too high for the sample rate.
    #[error(
        "a {floor_hz} Hz pitch floor gives an analysis window of {samples} samples at \
         {rate_hz} Hz, too short to analyse; lower the floor"
    )]
    WindowTooShort {
        /// The floor given.
        floor_hz: f64,
        /// The sample rate given.
        rate_hz: u32,
        /// Samples in the window.
        samples: usize,
    },
    /// The window needs an FFT longer than the tracker plans: the floor is too low.
    #[error(
        "a {floor_hz} Hz pitch floor at {rate_hz} Hz needs a {fft_len}-point FFT, more than \
         {MAX_FFT_LEN}; raise the floor"
    )]
    WindowTooLong {
        /// The floor given.
        floor_hz: f64,
        /// The sample rate given.
        rate_hz: u32,
        /// The FFT length it would need.
        fft_len: usize,
    },
}

/// One pitch candidate of a frame; frequency 0 is the unvoiced candidate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Candidate {
    frequency: f64,
    strength: f64,
}

/// What the candidate stage leaves for the path finder about one frame.
#[derive(Debug, Clone, Copy, Default)]
struct FrameSummary {
    /// Local peak relative to the clip's peak, at most 1.
    intensity: f64,
    /// Candidates in use (≥ 1: slot 0 is always the unvoiced one).
    count: usize,
}

/// A planned "To Pitch (ac)" analysis for one sample rate and one set of settings.
pub struct PitchTracker {
    settings: PitchSettings,
    /// Seconds per sample, as Praat stores it (1 / rate).
    dx: f64,
    time_step_s: f64,
    /// Ceiling after clipping to the Nyquist frequency.
    ceiling_hz: f64,
    max_candidates: usize,
    periods_per_window: f64,
    window_s: f64,
    /// N: samples in the (even-length) window.
    window_len: usize,
    /// N / 2.
    half_window: usize,
    /// Samples in the longest period (1 / floor).
    period_len: usize,
    half_period: usize,
    maximum_lag: usize,
    /// Largest lag kept in the normalised autocorrelation; it spans −brent_ixmax..=brent_ixmax.
    brent_ixmax: usize,
    /// Sinc depth of the Brent refinement (70, or 700 for the Gaussian window).
    brent_depth: usize,
    fft_len: usize,
    window: Vec<f64>,
    /// Autocorrelation of the window normalised to 1 at lag 0, lags 0..=brent_ixmax.
    window_r: Vec<f64>,
    forward: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn ComplexToReal<f64>>,
}

impl std::fmt::Debug for PitchTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PitchTracker")
            .field("settings", &self.settings)
            .field("sample_rate_hz", &(1.0 / self.dx))
            .field("time_step_s", &self.time_step_s)
            .field("window_len", &self.window_len)
            .field("fft_len", &self.fft_len)
            .finish_non_exhaustive()
    }
}

/// Per-thread working space for the candidate stage, sized once by [`PitchTracker::scratch`].
struct Scratch {
    frame: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    fft_scratch: Vec<Complex<f64>>,
    ac: Vec<f64>,
    /// Normalised autocorrelation at lags −brent_ixmax..=brent_ixmax (index brent_ixmax is lag 0).
    r: Vec<f64>,
    /// Integer lag of each candidate slot.
    imax: Vec<usize>,
}

impl PitchTracker {
    /// Validates `settings` for `sample_rate_hz` and plans the analysis (sizes, window, window
    /// autocorrelation, FFTs), following spec §A.1–A.2.
    ///
    /// # Errors
    /// [`PitchError`] naming the setting that is out of range, or saying that the window would be
    /// too short or too long for this rate.
    pub fn new(sample_rate_hz: u32, settings: PitchSettings) -> Result<Self, PitchError> {
        if sample_rate_hz < MIN_SAMPLE_RATE_HZ {
            return Err(PitchError::SampleRateTooLow {
                rate_hz: sample_rate_hz,
                min_hz: MIN_SAMPLE_RATE_HZ,
            });
        }
        validate(&settings)?;
        let fs = f64::from(sample_rate_hz);
        let dx = 1.0 / fs;
        let floor = settings.floor_hz;
        let mut periods_per_window = 3.0;

        // Praat raises the candidate count with the ceiling as given, before clipping it.
        let mut max_candidates = settings.max_candidates;
        if (max_candidates as f64) < settings.ceiling_hz / floor {
            max_candidates = (settings.ceiling_hz / floor).floor().min(1e9) as usize;
        }
        if max_candidates > MAX_CANDIDATES {
            return Err(PitchError::CandidatesOutOfRange {
                found: max_candidates,
            });
        }
        // The automatic step uses 3 periods even for the Gaussian window.
        let time_step_s = settings
            .time_step_s
            .unwrap_or(periods_per_window / floor / 4.0);
        let (brent_depth, interpolation_depth) = if settings.very_accurate {
            periods_per_window *= 2.0;
            (700, 0.25)
        } else {
            (70, 0.5)
        };

        let period_len = (1.0 / dx / floor).floor() as usize;
        let half_period = period_len / 2 + 1;
        let ceiling_hz = settings.ceiling_hz.min(0.5 / dx);
        let window_s = periods_per_window / floor;
        let nsamp_window = (window_s / dx).floor();
        if nsamp_window < 6.0 {
            return Err(PitchError::WindowTooShort {
                floor_hz: floor,
                rate_hz: sample_rate_hz,
                samples: nsamp_window as usize,
            });
        }
        if nsamp_window * (1.0 + interpolation_depth) > MAX_FFT_LEN as f64 {
            return Err(PitchError::WindowTooLong {
                floor_hz: floor,
                rate_hz: sample_rate_hz,
                fft_len: (nsamp_window * (1.0 + interpolation_depth)) as usize,
            });
        }
        let half_window = nsamp_window as usize / 2 - 1;
        let window_len = 2 * half_window;
        let maximum_lag =
            ((window_len as f64 / periods_per_window).floor() as usize + 2).min(window_len);
        let mut fft_len = 1usize;
        while (fft_len as f64) < window_len as f64 * (1.0 + interpolation_depth) {
            fft_len *= 2;
        }
        let brent_ixmax = (window_len as f64 * interpolation_depth).floor() as usize;

        let n1 = (window_len + 1) as f64;
        let window: Vec<f64> = (1..=window_len)
            .map(|i| {
                let i = i as f64;
                if settings.very_accurate {
                    let imid = 0.5 * n1;
                    let edge = (-12.0f64).exp();
                    ((-48.0 * (i - imid) * (i - imid) / n1 / n1).exp() - edge) / (1.0 - edge)
                } else {
                    0.5 - 0.5 * (i * 2.0 * PI / n1).cos()
                }
            })
            .collect();

        let mut planner = RealFftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(fft_len);
        let inverse = planner.plan_fft_inverse(fft_len);
        let mut tracker = Self {
            settings,
            dx,
            time_step_s,
            ceiling_hz,
            max_candidates,
            periods_per_window,
            window_s,
            window_len,
            half_window,
            period_len,
            half_period,
            maximum_lag,
            brent_ixmax,
            brent_depth,
            fft_len,
            window,
            window_r: Vec::new(),
            forward,
            inverse,
        };
        tracker.window_r = tracker.window_autocorrelation();
        Ok(tracker)
    }

    /// The settings this tracker was built with.
    pub fn settings(&self) -> &PitchSettings {
        &self.settings
    }

    /// Distance between frame centres, in seconds.
    pub fn time_step_s(&self) -> f64 {
        self.time_step_s
    }

    /// Duration of the analysis window in seconds (3 periods of the floor, 6 if very accurate):
    /// the shortest clip that yields a frame.
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// Tracks the pitch of mono `samples` at the tracker's rate.
    ///
    /// A clip shorter than [`Self::window_s`] gives an empty track (with `first_frame_s` 0).
    /// Non-finite samples (which a decoded [`crate::audio::Clip`] never holds) are read as 0.
    pub fn track(&self, samples: &[f32]) -> PitchTrack {
        let _span = tracing::debug_span!("pitch", samples = samples.len()).entered();
        let Some((n_frames, t1)) = self.frame_grid(samples.len()) else {
            return PitchTrack {
                first_frame_s: 0.0,
                time_step_s: self.time_step_s,
                f0_hz: Vec::new(),
            };
        };
        let mut track = PitchTrack {
            first_frame_s: t1,
            time_step_s: self.time_step_s,
            f0_hz: vec![0.0; n_frames],
        };
        let sanitized: Vec<f32>;
        let samples = if samples.par_iter().all(|s| s.is_finite()) {
            samples
        } else {
            sanitized = samples
                .iter()
                .map(|&s| if s.is_finite() { s } else { 0.0 })
                .collect();
            &sanitized
        };
        let global_peak = global_peak(samples);
        if global_peak == 0.0 {
            return track;
        }

        let width = self.max_candidates;
        let mut candidates = vec![Candidate::default(); n_frames * width];
        let mut summaries = vec![FrameSummary::default(); n_frames];
        candidates
            .par_chunks_mut(width)
            .zip(summaries.par_iter_mut())
            .enumerate()
            .with_min_len(16)
            .for_each_init(
                || self.scratch(),
                |scratch, (i, (slots, summary))| {
                    let t = t1 + i as f64 * self.time_step_s;
                    *summary = self.analyse_frame(samples, t, global_peak, scratch, slots);
                },
            );

        let winners = self.find_path(&candidates, &summaries);
        for ((f0, &winner), slots) in track
            .f0_hz
            .iter_mut()
            .zip(&winners)
            .zip(candidates.chunks(width))
        {
            let f = slots[winner].frequency;
            *f0 = if f > 0.0 && f < self.ceiling_hz {
                f
            } else {
                0.0
            };
        }
        track
    }

    /// Praat's `Sampled_shortTermAnalysis` for a sound read from a file (first sample at dx/2):
    /// the frame count and the centre of the first frame, or `None` when no frame fits.
    fn frame_grid(&self, n_samples: usize) -> Option<(usize, f64)> {
        let duration = self.dx * n_samples as f64;
        if self.window_s > duration || self.settings.floor_hz < self.periods_per_window / duration {
            return None;
        }
        let n_frames = ((duration - self.window_s) / self.time_step_s).floor() + 1.0;
        if n_frames.is_nan() || n_frames < 1.0 {
            return None;
        }
        let x1 = 0.5 * self.dx;
        let mid = x1 - 0.5 * self.dx + 0.5 * duration;
        let t1 = mid - 0.5 * (n_frames * self.time_step_s) + 0.5 * self.time_step_s;
        Some((n_frames as usize, t1))
    }

    fn scratch(&self) -> Scratch {
        Scratch {
            frame: self.forward.make_input_vec(),
            spectrum: self.forward.make_output_vec(),
            fft_scratch: vec![
                Complex::default();
                self.forward
                    .get_scratch_len()
                    .max(self.inverse.get_scratch_len())
            ],
            ac: self.inverse.make_output_vec(),
            r: vec![0.0; 2 * self.brent_ixmax + 1],
            imax: vec![0; self.max_candidates],
        }
    }

    /// Autocorrelation of the bare window via the same FFT path, normalised to 1 at lag 0.
    fn window_autocorrelation(&self) -> Vec<f64> {
        let mut scratch = self.scratch();
        scratch.frame[..self.window_len].copy_from_slice(&self.window);
        scratch.frame[self.window_len..].fill(0.0);
        self.autocorrelate(&mut scratch);
        let ac0 = scratch.ac[0];
        let mut r: Vec<f64> = scratch.ac[..=self.brent_ixmax]
            .iter()
            .map(|&v| v / ac0)
            .collect();
        r[0] = 1.0;
        r
    }

    /// `scratch.frame` (zero-padded to the FFT length) → its unnormalised autocorrelation in
    /// `scratch.ac`, through the power spectrum (spec §A.4 step 4).
    fn autocorrelate(&self, scratch: &mut Scratch) {
        self.forward
            .process_with_scratch(
                &mut scratch.frame,
                &mut scratch.spectrum,
                &mut scratch.fft_scratch,
            )
            .expect("FFT buffers are sized by the plan");
        for bin in scratch.spectrum.iter_mut() {
            *bin = Complex::new(bin.norm_sqr(), 0.0);
        }
        self.inverse
            .process_with_scratch(
                &mut scratch.spectrum,
                &mut scratch.ac,
                &mut scratch.fft_scratch,
            )
            .expect("FFT buffers are sized by the plan, and a power spectrum is real");
    }

    /// Windows the frame centred at `t` (mean removed) into `scratch.frame` and returns its local
    /// peak, or `None` if the frame reaches outside the samples (the frame grid never does).
    fn load_frame(&self, samples: &[f32], t: f64, scratch: &mut Scratch) -> Option<f64> {
        // 1-based sample numbers, as in Praat: the left neighbour of t and the one after it.
        let x1 = 0.5 * self.dx;
        let left = ((t - x1) / self.dx + 1.0).floor();
        if left.is_nan() || left < 1.0 {
            return None;
        }
        let left = left as usize;
        let right = left + 1;

        let mean_from = right.checked_sub(self.period_len)?.checked_sub(1)?;
        let mean_to = left + self.period_len; // exclusive, 0-based
        let frame_from = right.checked_sub(self.half_window)?.checked_sub(1)?;
        let frame_to = frame_from + self.window_len;
        if mean_to > samples.len() || frame_to > samples.len() {
            return None;
        }
        let sum: f64 = samples[mean_from..mean_to]
            .iter()
            .map(|&s| f64::from(s))
            .sum();
        let local_mean = sum / (2 * self.period_len) as f64;

        let frame = &mut scratch.frame;
        for ((out, &s), &w) in frame
            .iter_mut()
            .zip(&samples[frame_from..frame_to])
            .zip(&self.window)
        {
            *out = (f64::from(s) - local_mean) * w;
        }
        frame[self.window_len..].fill(0.0);

        // Central part, one half longest period to both sides (1-based j in [lo, hi]).
        let lo = (self.half_window + 1)
            .saturating_sub(self.half_period)
            .max(1);
        let hi = (self.half_window + self.half_period).min(self.window_len);
        Some(frame[lo - 1..hi].iter().fold(
            0.0f64,
            |peak, &v| if v.abs() > peak { v.abs() } else { peak },
        ))
    }

    /// The candidate stage for one frame (spec §A.4): fills `slots` (slot 0 unvoiced) and
    /// returns the frame's intensity and candidate count.
    fn analyse_frame(
        &self,
        samples: &[f32],
        t: f64,
        global_peak: f64,
        scratch: &mut Scratch,
        slots: &mut [Candidate],
    ) -> FrameSummary {
        slots[0] = Candidate::default();
        let Some(local_peak) = self.load_frame(samples, t, scratch) else {
            return FrameSummary {
                intensity: 0.0,
                count: 1,
            };
        };
        let intensity = if local_peak > global_peak {
            1.0
        } else {
            local_peak / global_peak
        };
        if local_peak == 0.0 {
            return FrameSummary {
                intensity,
                count: 1,
            };
        }
        self.autocorrelate(scratch);
        let b = self.brent_ixmax;
        let ac0 = scratch.ac[0];
        scratch.r[b] = 1.0;
        for lag in 1..=b {
            let v = scratch.ac[lag] / (ac0 * self.window_r[lag]);
            scratch.r[b + lag] = v;
            scratch.r[b - lag] = v;
        }
        let count = self.scan_candidates(scratch, slots);
        self.refine_candidates(scratch, &mut slots[..count]);
        FrameSummary { intensity, count }
    }

    /// Local maxima of r above half the voicing threshold, with parabolic lag and depth-30 sinc
    /// strength, into at most `max_candidates` slots (the weakest is replaced by a stronger one).
    fn scan_candidates(&self, scratch: &mut Scratch, slots: &mut [Candidate]) -> usize {
        let b = self.brent_ixmax;
        let r = &scratch.r;
        let rl = |lag: usize| r[b + lag];
        let floor = self.settings.floor_hz;
        let octave_cost = self.settings.octave_cost;
        let threshold = 0.5 * self.settings.voicing_threshold;
        let mut count = 1usize;
        scratch.imax[0] = 0;
        for i in 2..self.maximum_lag.min(b) {
            let (prev, here, next) = (rl(i - 1), rl(i), rl(i + 1));
            if !(here > threshold && here > prev && here >= next) {
                continue;
            }
            let dr = 0.5 * (next - prev);
            let d2r = 2.0 * here - prev - next;
            let frequency = 1.0 / self.dx / (i as f64 + dr / d2r);
            // 1-based position in the symmetric array: lag λ sits at λ + brent_ixmax + 1.
            let position = 1.0 / self.dx / frequency + (b + 1) as f64;
            let mut strength = interpolate_sinc(r, position, 30);
            if strength > 1.0 {
                strength = 1.0 / strength;
            }
            let place = if count < self.max_candidates {
                count += 1;
                Some(count - 1)
            } else {
                let mut weakest = 2.0;
                let mut place = None;
                for (slot, candidate) in slots.iter().enumerate().take(self.max_candidates).skip(1)
                {
                    let local =
                        candidate.strength - octave_cost * log2(floor / candidate.frequency);
                    if local < weakest {
                        weakest = local;
                        place = Some(slot);
                    }
                }
                if strength - octave_cost * log2(floor / frequency) <= weakest {
                    None
                } else {
                    place
                }
            };
            if let Some(place) = place {
                slots[place] = Candidate {
                    frequency,
                    strength,
                };
                scratch.imax[place] = i;
            }
        }
        count
    }

    /// Brent maximisation of the sinc-interpolated r around each voiced candidate's lag.
    fn refine_candidates(&self, scratch: &Scratch, slots: &mut [Candidate]) {
        let b = self.brent_ixmax;
        let r = &scratch.r;
        let offset = (b + 1) as f64;
        for (slot, candidate) in slots.iter_mut().enumerate().skip(1) {
            if candidate.frequency.is_nan() || candidate.frequency <= 0.0 {
                continue;
            }
            let depth = if candidate.frequency > 0.3 / self.dx {
                700
            } else {
                self.brent_depth
            };
            let (position, mut peak) = improve_maximum(r, scratch.imax[slot] + b + 1, depth);
            candidate.frequency = 1.0 / self.dx / (position - offset);
            if peak > 1.0 {
                peak = 1.0 / peak;
            }
            candidate.strength = peak;
        }
    }

    /// Praat's `Pitch_pathFinder` (spec §A.5): the Viterbi path maximising local strengths minus
    /// transition costs. Returns the winning slot of every frame.
    fn find_path(&self, candidates: &[Candidate], summaries: &[FrameSummary]) -> Vec<usize> {
        let n_frames = summaries.len();
        let width = self.max_candidates;
        let s = &self.settings;
        let correction = 0.01 / self.time_step_s;
        let jump_cost = s.octave_jump_cost * correction;
        let vuv_cost = s.voiced_unvoiced_cost * correction;
        let ceiling = self.ceiling_hz;
        let voiced = |f: f64| f > 0.0 && f < ceiling;

        let mut delta = vec![0.0f64; n_frames * width];
        let mut psi = vec![0u32; n_frames * width];
        // The local scores are independent per frame; only the recursion below is sequential.
        delta
            .par_chunks_mut(width)
            .zip(summaries.par_iter())
            .zip(candidates.par_chunks(width))
            .with_min_len(256)
            .for_each(|((frame_delta, summary), frame_candidates)| {
                let unvoiced = if s.silence_threshold <= 0.0 {
                    0.0
                } else {
                    2.0 - summary.intensity / (s.silence_threshold / (1.0 + s.voicing_threshold))
                };
                let unvoiced = s.voicing_threshold + if unvoiced > 0.0 { unvoiced } else { 0.0 };
                for (d, c) in frame_delta[..summary.count]
                    .iter_mut()
                    .zip(frame_candidates)
                {
                    *d = if voiced(c.frequency) {
                        c.strength - s.octave_cost * log2(ceiling / c.frequency)
                    } else {
                        unvoiced
                    };
                }
            });

        // ln f of every voiced candidate, once: the octave-jump cost is |log2(f1/f2)|, taken as
        // |ln f1 − ln f2|·log2 e (equal to rounding, and no logarithm per candidate pair).
        let ln_f: Vec<f64> = candidates
            .par_iter()
            .map(|c| {
                if voiced(c.frequency) {
                    c.frequency.ln()
                } else {
                    0.0
                }
            })
            .collect();
        for i in 1..n_frames {
            let (done, rest) = delta.split_at_mut(i * width);
            let prev_delta = &done[(i - 1) * width..];
            let cur_delta = &mut rest[..width];
            let prev = &candidates[(i - 1) * width..i * width];
            let cur = &candidates[i * width..(i + 1) * width];
            let prev_count = summaries[i - 1].count;
            let prev_ln = &ln_f[(i - 1) * width..i * width];
            let cur_ln = &ln_f[i * width..(i + 1) * width];
            for icand2 in 0..summaries[i].count {
                let f2 = cur[icand2].frequency;
                let current_voiced = voiced(f2);
                let mut maximum = -1e30;
                let mut place = 0usize;
                for icand1 in 0..prev_count {
                    let f1 = prev[icand1].frequency;
                    let transition = match (voiced(f1), current_voiced) {
                        (false, false) => 0.0,
                        (true, true) => {
                            jump_cost * ((prev_ln[icand1] - cur_ln[icand2]) * LOG2_E).abs()
                        }
                        _ => vuv_cost,
                    };
                    let value = prev_delta[icand1] - transition + cur_delta[icand2];
                    if value > maximum {
                        maximum = value;
                        place = icand1;
                    }
                }
                cur_delta[icand2] = maximum;
                psi[i * width + icand2] = place as u32;
            }
        }

        let mut winners = vec![0usize; n_frames];
        let Some(last) = n_frames.checked_sub(1) else {
            return winners;
        };
        let mut place = 0usize;
        let mut maximum = delta[last * width];
        for icand in 1..summaries[last].count {
            if delta[last * width + icand] > maximum {
                place = icand;
                maximum = delta[last * width + icand];
            }
        }
        for i in (0..n_frames).rev() {
            winners[i] = place;
            place = psi[i * width + place] as usize;
        }
        winners
    }
}

/// Checks every field of `settings` (the sample-rate-dependent checks are in `new`).
fn validate(s: &PitchSettings) -> Result<(), PitchError> {
    let check = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(PitchError::InvalidSetting {
                name,
                expected,
                found: value,
            })
        }
    };
    if let Some(step) = s.time_step_s {
        check(
            "time_step_s",
            step,
            step > 0.0,
            "a positive number of seconds",
        )?;
    }
    check(
        "floor_hz",
        s.floor_hz,
        s.floor_hz > 0.0,
        "a positive frequency",
    )?;
    check(
        "ceiling_hz",
        s.ceiling_hz,
        s.ceiling_hz > 0.0,
        "a positive frequency",
    )?;
    if s.ceiling_hz <= s.floor_hz {
        return Err(PitchError::CeilingNotAboveFloor {
            floor_hz: s.floor_hz,
            ceiling_hz: s.ceiling_hz,
        });
    }
    if s.max_candidates < 2 {
        return Err(PitchError::CandidatesOutOfRange {
            found: s.max_candidates,
        });
    }
    let unit = "in 0..=1";
    let non_negative = "0 or more";
    check(
        "silence_threshold",
        s.silence_threshold,
        (0.0..=1.0).contains(&s.silence_threshold),
        unit,
    )?;
    check(
        "voicing_threshold",
        s.voicing_threshold,
        (0.0..=1.0).contains(&s.voicing_threshold),
        unit,
    )?;
    check(
        "octave_cost",
        s.octave_cost,
        s.octave_cost >= 0.0,
        non_negative,
    )?;
    check(
        "octave_jump_cost",
        s.octave_jump_cost,
        s.octave_jump_cost >= 0.0,
        non_negative,
    )?;
    check(
        "voiced_unvoiced_cost",
        s.voiced_unvoiced_cost,
        s.voiced_unvoiced_cost >= 0.0,
        non_negative,
    )
}

/// Praat's `NUMlog2`.
fn log2(x: f64) -> f64 {
    x.ln() * LOG2_E
}

/// `max |x − mean(x)|` over the clip, the reference for the silence threshold.
///
/// The mean is a compensated sum (Praat averages in extended precision), taken per block of
/// [`SUM_BLOCK`] samples in parallel and the block sums then added in order, so the result does
/// not depend on the number of threads.
fn global_peak(samples: &[f32]) -> f64 {
    let blocks: Vec<(f64, f64)> = samples
        .par_chunks(SUM_BLOCK)
        .map(|block| {
            let mut sum = CompensatedSum::default();
            block.iter().for_each(|&s| sum.add(f64::from(s)));
            (sum.sum, sum.compensation)
        })
        .collect();
    let mut total = CompensatedSum::default();
    for (sum, compensation) in blocks {
        total.add(sum);
        total.add(compensation);
    }
    let mean = total.value() / samples.len() as f64;
    samples
        .par_chunks(SUM_BLOCK)
        .map(|block| {
            block
                .iter()
                .fold(0.0f64, |peak, &s| peak.max((f64::from(s) - mean).abs()))
        })
        .reduce(|| 0.0, f64::max)
}

/// Samples per block of [`global_peak`]'s parallel passes.
const SUM_BLOCK: usize = 1 << 16;

/// Neumaier's compensated summation.
#[derive(Debug, Default, Clone, Copy)]
struct CompensatedSum {
    sum: f64,
    compensation: f64,
}

impl CompensatedSum {
    fn add(&mut self, v: f64) {
        let t = self.sum + v;
        self.compensation += if self.sum.abs() >= v.abs() {
            (self.sum - t) + v
        } else {
            (v - t) + self.sum
        };
        self.sum = t;
    }

    fn value(self) -> f64 {
        self.sum + self.compensation
    }
}

/// Praat ≤ 6.4.22's `NUM_interpolate_sinc` (spec §A.6): `y` is a 1-based array seen through a
/// 0-based slice (`y[k − 1]` is sample k), `x` a 1-based position.
fn interpolate_sinc(y: &[f64], x: f64, max_depth: usize) -> f64 {
    let n = y.len();
    if n == 0 {
        return f64::NAN;
    }
    if x > n as f64 {
        return y[n - 1];
    }
    if x.is_nan() || x < 1.0 {
        return y[0];
    }
    let midleft_f = x.floor();
    let midleft = midleft_f as usize;
    if x == midleft_f {
        return y[midleft - 1];
    }
    let midright = midleft + 1;
    let depth = max_depth.min(midright - 1).min(n - midleft);
    match depth {
        0 => return y[(x + 0.5).floor() as usize - 1],
        1 => return y[midleft - 1] + (x - midleft_f) * (y[midright - 1] - y[midleft - 1]),
        2 => {
            let (yl, yr) = (y[midleft - 1], y[midright - 1]);
            let dyl = 0.5 * (yr - y[midleft - 2]);
            let dyr = 0.5 * (y[midright] - yl);
            let fil = x - midleft_f;
            let fir = midright as f64 - x;
            return yl * fir + yr * fil
                - fil * fir * (0.5 * (dyr - dyl) + (fil - 0.5) * (dyl + dyr - 2.0 * (yr - yl)));
        }
        _ => {}
    }
    let left = midright - depth;
    let right = midleft + depth;
    let d = x - midleft_f;
    let sin_pi_d = (PI * d).sin();
    sinc_sum(
        &y[left - 1..midleft],
        &y[midright - 1..right],
        d,
        midright as f64 - x,
        sin_pi_d,
    )
}

/// The windowed sinc sum of spec §A.6 (Praat ≤ 6.4.22 window) for depth D = `left.len()` =
/// `right.len()`: `left` holds the D samples up to x in array order (nearest last), `right` the
/// D samples after x (nearest first); the nearest ones lie at distances `d_left` and `d_right`.
/// A sample m places from the nearest on its side contributes
/// `y·(−1)^m·sin(πd)/(π(d + m))·(0.5 + 0.5·cos(π(d + m)/(d + D)))` (`sin(πd)` is the same on
/// both sides since d_left + d_right = 1).
///
/// This is the hot loop of the tracker (Brent evaluates it ~40 times per frame), written for
/// speed without changing the result beyond rounding. Eight lanes, four per side (lane k on
/// the samples k, k + 4, … from that side's farthest, so each lane keeps one sign), run in one
/// loop as plain arrays that the compiler keeps in vector registers:
/// - the window cosines step by the Chebyshev recurrence `cos(θ − 4h) = 2·cos(4h)·cos θ −
///   cos(θ + 4h)` from the farthest sample (angle π − h), one multiplication per term instead
///   of a `cos`;
/// - each lane sums its terms `a/u` as one fraction, `n/p + a/u = (n·u + a·p)/(p·u)`, divided
///   out every [`FRACTION_TERMS`] terms: a division per term is what bounded the direct form.
fn sinc_sum(left: &[f64], right: &[f64], d_left: f64, d_right: f64, sin_pi_d: f64) -> f64 {
    let depth = left.len();
    debug_assert_eq!(depth, right.len());
    if depth == 0 {
        return 0.0;
    }
    let mut lanes = Lanes::new(d_left, d_right, depth);
    // Whole chunks of four from the far ends; the nearest (depth mod 4) samples per side remain.
    let whole = depth / 4 * 4;
    add_chunks(&mut lanes, &left[..whole], &right[depth - whole..]);
    lanes.settle();
    // The nearest samples, fewer than four per side, continue lanes 0… and 4….
    for (k, &v) in left[whole..].iter().enumerate() {
        lanes.add_one(k, v);
    }
    for (k, &v) in right[..depth - whole].iter().rev().enumerate() {
        lanes.add_one(4 + k, v);
    }
    let sign_far = if (depth - 1).is_multiple_of(2) {
        1.0
    } else {
        -1.0
    };
    sign_far * lanes.alternating_sum() * (0.5 * sin_pi_d) / PI
}

/// The chunk loop of [`sinc_sum`] over `left` and `right` (whole chunks of four, farthest
/// first), in 256-bit vectors when the CPU has AVX. Both paths perform the same IEEE operations
/// in the same order (no fused multiply-add), so they give the same bits.
fn add_chunks(lanes: &mut Lanes, left: &[f64], right: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: `add_chunks_avx` only needs AVX, which the CPU was just found to have.
        #[allow(unsafe_code)]
        unsafe {
            add_chunks_avx(lanes, left, right);
        }
        return;
    }
    add_chunks_portable(lanes, left, right);
}

/// [`add_chunks`] on plain arrays: the reference for the vector path.
fn add_chunks_portable(lanes: &mut Lanes, left: &[f64], right: &[f64]) {
    let mut open = 0;
    for (l, r) in left.chunks_exact(4).zip(right.rchunks_exact(4)) {
        lanes.add(&[l[0], l[1], l[2], l[3], r[3], r[2], r[1], r[0]]);
        open += 1;
        if open == FRACTION_TERMS {
            lanes.settle();
            open = 0;
        }
    }
}

/// [`add_chunks`] with one AVX register per side and quantity (eight lanes in two registers).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn add_chunks_avx(lanes: &mut Lanes, left: &[f64], right: &[f64]) {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_div_pd, _mm256_mul_pd, _mm256_set_pd, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_sub_pd,
    };
    // Lanes side..side + 4 of an array as one register (element k = lane side + k), and back.
    let load = |a: &[f64; 8], side: usize| -> __m256d {
        _mm256_set_pd(a[side + 3], a[side + 2], a[side + 1], a[side])
    };
    let store = |v: __m256d, a: &mut [f64; 8], side: usize| {
        let v: [f64; 4] = bytemuck::cast(v);
        a[side..side + 4].copy_from_slice(&v);
    };
    let one = _mm256_set1_pd(1.0);
    let four = _mm256_set1_pd(4.0);
    let mut acc = [load(&lanes.acc, 0), load(&lanes.acc, 4)];
    let mut num = [load(&lanes.num, 0), load(&lanes.num, 4)];
    let mut den = [load(&lanes.den, 0), load(&lanes.den, 4)];
    let mut cos_next = [load(&lanes.cos_next, 0), load(&lanes.cos_next, 4)];
    let mut cos_prev = [load(&lanes.cos_prev, 0), load(&lanes.cos_prev, 4)];
    let mut u = [load(&lanes.u, 0), load(&lanes.u, 4)];
    let twice_cos_4h = [
        _mm256_set1_pd(lanes.twice_cos_4h[0]),
        _mm256_set1_pd(lanes.twice_cos_4h[4]),
    ];
    let mut open = 0;
    for (l, r) in left.chunks_exact(4).zip(right.rchunks_exact(4)) {
        let v = [
            _mm256_set_pd(l[3], l[2], l[1], l[0]),
            _mm256_set_pd(r[0], r[1], r[2], r[3]),
        ];
        for side in 0..2 {
            // The operations of `Lanes::add`, in its order.
            let a = _mm256_mul_pd(v[side], _mm256_add_pd(one, cos_next[side]));
            num[side] = _mm256_add_pd(
                _mm256_mul_pd(num[side], u[side]),
                _mm256_mul_pd(a, den[side]),
            );
            den[side] = _mm256_mul_pd(den[side], u[side]);
            let cos = _mm256_sub_pd(
                _mm256_mul_pd(twice_cos_4h[side], cos_next[side]),
                cos_prev[side],
            );
            cos_prev[side] = cos_next[side];
            cos_next[side] = cos;
            u[side] = _mm256_sub_pd(u[side], four);
        }
        open += 1;
        if open == FRACTION_TERMS {
            for side in 0..2 {
                acc[side] = _mm256_add_pd(acc[side], _mm256_div_pd(num[side], den[side]));
                num[side] = _mm256_setzero_pd();
                den[side] = one;
            }
            open = 0;
        }
    }
    for side in 0..2 {
        store(acc[side], &mut lanes.acc, 4 * side);
        store(num[side], &mut lanes.num, 4 * side);
        store(den[side], &mut lanes.den, 4 * side);
        store(cos_next[side], &mut lanes.cos_next, 4 * side);
        store(cos_prev[side], &mut lanes.cos_prev, 4 * side);
        store(u[side], &mut lanes.u, 4 * side);
    }
}

/// Terms per lane summed as one fraction before its single division. The denominator is a
/// product of that many distances, each below depth + 1, so 16 keeps it far inside f64 range
/// for any depth below 10^19 (70^16 ≈ 3e29).
const FRACTION_TERMS: usize = 16;

/// The eight lanes of [`sinc_sum`] (0–3 left, 4–7 right): settled sums, open fractions
/// `num / den`, the window cosines of each lane's next sample and of the one four before it,
/// the distances, and each side's recurrence factor.
struct Lanes {
    acc: [f64; 8],
    num: [f64; 8],
    den: [f64; 8],
    cos_next: [f64; 8],
    cos_prev: [f64; 8],
    u: [f64; 8],
    twice_cos_4h: [f64; 8],
}

impl Lanes {
    fn new(d_left: f64, d_right: f64, depth: usize) -> Self {
        let mut lanes = Self {
            acc: [0.0; 8],
            num: [0.0; 8],
            den: [1.0; 8],
            cos_next: [0.0; 8],
            cos_prev: [0.0; 8],
            u: [0.0; 8],
            twice_cos_4h: [0.0; 8],
        };
        for (side, d) in [(0, d_left), (4, d_right)] {
            // Sample j from the farthest sits at angle π − (j + 1)·h; the four before sample 0
            // lie past π, where the window continues by symmetry: cos(π ± m·h) = −cos(m·h).
            let cos_h = (PI / (d + depth as f64)).cos();
            let cos_2h = 2.0 * cos_h * cos_h - 1.0;
            let cos_3h = cos_h * (2.0 * cos_2h - 1.0);
            let cos_4h = 2.0 * cos_2h * cos_2h - 1.0;
            let u0 = d + (depth - 1) as f64;
            let lane = side..side + 4;
            lanes.cos_next[lane.clone()].copy_from_slice(&[-cos_h, -cos_2h, -cos_3h, -cos_4h]);
            lanes.cos_prev[lane.clone()].copy_from_slice(&[-cos_3h, -cos_2h, -cos_h, -1.0]);
            lanes.u[lane.clone()].copy_from_slice(&[u0, u0 - 1.0, u0 - 2.0, u0 - 3.0]);
            lanes.twice_cos_4h[lane].fill(2.0 * cos_4h);
        }
        lanes
    }

    /// Adds the next sample of every lane and moves every lane four samples nearer.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane k of seven arrays: indexing reads clearest
    fn add(&mut self, v: &[f64; 8]) {
        for k in 0..8 {
            let a = v[k] * (1.0 + self.cos_next[k]);
            self.num[k] = self.num[k] * self.u[k] + a * self.den[k];
            self.den[k] *= self.u[k];
            let cos = self.twice_cos_4h[k] * self.cos_next[k] - self.cos_prev[k];
            self.cos_prev[k] = self.cos_next[k];
            self.cos_next[k] = cos;
            self.u[k] -= 4.0;
        }
    }

    /// Divides out the open fractions.
    #[inline(always)]
    fn settle(&mut self) {
        for k in 0..8 {
            self.acc[k] += self.num[k] / self.den[k];
        }
        self.num = [0.0; 8];
        self.den = [1.0; 8];
    }

    /// Adds one sample to lane `k` directly (after the last settle).
    fn add_one(&mut self, k: usize, v: f64) {
        self.acc[k] += v * (1.0 + self.cos_next[k]) / self.u[k];
    }

    /// Σ (−1)^k acc[k] per side: the lanes' signs relative to their side's farthest sample.
    fn alternating_sum(&self) -> f64 {
        let a = &self.acc;
        ((a[0] - a[1]) + (a[2] - a[3])) + ((a[4] - a[5]) + (a[6] - a[7]))
    }
}

/// Praat's `NUMimproveMaximum` with sinc interpolation: Brent's method on the interpolated `y`
/// over [ixmid − 1, ixmid + 1] (1-based). Returns the 1-based position and value of the maximum.
fn improve_maximum(y: &[f64], ixmid: usize, depth: usize) -> (f64, f64) {
    if ixmid <= 1 {
        return (1.0, y[0]);
    }
    if ixmid >= y.len() {
        return (y.len() as f64, y[y.len() - 1]);
    }
    let (x, fx) = minimize_brent(
        |x| -interpolate_sinc(y, x, depth),
        ixmid as f64 - 1.0,
        ixmid as f64 + 1.0,
        1e-10,
    );
    (x, -fx)
}

/// Brent's minimiser (golden section plus parabolic steps), as Praat's `NUMminimize_brent`
/// (after the netlib `fminbnd` by Oleg Kiselyov): the minimum of `f` on [a, b] to within
/// `3·sqrt(ε)·|x| + tol`. Returns `(x, f(x))`.
fn minimize_brent(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    const GOLDEN: f64 = 1.0 - 0.618_033_988_749_894_9;
    // Praat's NUMfpp->eps is LAPACK's dlamch('E') = 2^-53.
    let sqrt_epsilon = (0.5 * f64::EPSILON).sqrt();
    let mut v = a + GOLDEN * (b - a);
    let mut fv = f(v);
    let (mut x, mut w) = (v, v);
    let (mut fx, mut fw) = (fv, fv);
    for _ in 0..60 {
        let range = b - a;
        let middle = (a + b) / 2.0;
        let tol_act = sqrt_epsilon * x.abs() + tol / 3.0;
        if (x - middle).abs() + range / 2.0 <= 2.0 * tol_act {
            return (x, fx);
        }
        let mut new_step = GOLDEN * if x < middle { b - x } else { a - x };
        if (x - w).abs() >= tol_act {
            let t = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * t;
            q = 2.0 * (q - t);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            if p.abs() < (new_step * q).abs()
                && p > q * (a - x + 2.0 * tol_act)
                && p < q * (b - x - 2.0 * tol_act)
            {
                new_step = p / q;
            }
        }
        if new_step.abs() < tol_act {
            new_step = if new_step > 0.0 { tol_act } else { -tol_act };
        }
        let t = x + new_step;
        let ft = f(t);
        if ft <= fx {
            if t < x {
                b = x;
            } else {
                a = x;
            }
            v = w;
            w = x;
            x = t;
            fv = fw;
            fw = fx;
            fx = ft;
        } else {
            if t < x {
                a = t;
            } else {
                b = t;
            }
            if ft <= fw || w == x {
                v = w;
                w = t;
                fv = fw;
                fw = ft;
            } else if ft <= fv || v == x || v == w {
                v = t;
                fv = ft;
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const FS: u32 = 16_000;

    fn tracker(settings: PitchSettings) -> PitchTracker {
        PitchTracker::new(FS, settings).unwrap()
    }

    /// `seconds` of `Σ amplitude·sin(2π·k·f0·t)` over the given harmonics, at `rate`.
    fn harmonic_tone(rate: u32, f0: f64, harmonics: &[(f64, f64)], seconds: f64) -> Vec<f32> {
        let n = (seconds * f64::from(rate)).round() as usize;
        (0..n)
            .map(|i| {
                let t = i as f64 / f64::from(rate);
                harmonics
                    .iter()
                    .map(|&(k, a)| a * (2.0 * PI * k * f0 * t).sin())
                    .sum::<f64>() as f32
            })
            .collect()
    }

    /// Deterministic white noise in [-0.5, 0.5).
    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((state >> 40) as f64 / (1u64 << 24) as f64 - 0.5) as f32
            })
            .collect()
    }

    /// Spec §A.6 written out term by term, with a `cos` per term: the oracle for the rotation.
    fn direct_sinc(y: &[f64], x: f64, max_depth: usize) -> f64 {
        let ml = x.floor() as usize;
        let mr = ml + 1;
        let d = max_depth.min(mr - 1).min(y.len() - ml);
        assert!(d >= 3, "the oracle covers the windowed-sinc branch only");
        let mut sum = 0.0;
        for k in mr - d..=ml + d {
            let u = x - k as f64;
            let width = if k <= ml {
                x - (mr - d) as f64 + 1.0
            } else {
                (ml + d) as f64 - x + 1.0
            };
            let sinc = (PI * u).sin() / (PI * u);
            sum += y[k - 1] * sinc * (0.5 + 0.5 * (PI * u / width).cos());
        }
        sum
    }

    #[test]
    fn default_settings_are_praats() {
        let s = PitchSettings::default();
        assert_eq!(s.time_step_s, None);
        assert_eq!((s.floor_hz, s.ceiling_hz), (75.0, 600.0));
        assert_eq!(s.max_candidates, 15);
        assert!(!s.very_accurate);
        assert_eq!(
            (
                s.silence_threshold,
                s.voicing_threshold,
                s.octave_cost,
                s.octave_jump_cost,
                s.voiced_unvoiced_cost
            ),
            (0.03, 0.45, 0.01, 0.35, 0.14)
        );
    }

    #[test]
    fn sizes_at_sixteen_kilohertz_are_praats() {
        let t = tracker(PitchSettings::default());
        assert_eq!(t.window_len, 638);
        assert_eq!(t.maximum_lag, 214);
        assert_eq!(t.brent_ixmax, 319);
        assert_eq!(t.fft_len, 1024);
        assert_eq!((t.period_len, t.half_period), (213, 107));
        assert!((t.time_step_s() - 0.01).abs() < 1e-15);
        assert!((t.window_s() - 0.04).abs() < 1e-15);
        let accurate = tracker(PitchSettings {
            very_accurate: true,
            ..PitchSettings::default()
        });
        assert_eq!(accurate.window_len, 1278);
        assert_eq!(accurate.fft_len, 2048);
        assert!((accurate.time_step_s() - 0.01).abs() < 1e-15);
    }

    #[test]
    fn bad_settings_are_refused_naming_what_is_wrong() {
        let d = PitchSettings::default();
        let refused = |s: PitchSettings| PitchTracker::new(FS, s).unwrap_err();
        assert!(matches!(
            PitchTracker::new(4_000, d).unwrap_err(),
            PitchError::SampleRateTooLow { rate_hz: 4_000, .. }
        ));
        for (settings, field) in [
            (PitchSettings { floor_hz: 0.0, ..d }, "floor_hz"),
            (
                PitchSettings {
                    floor_hz: f64::NAN,
                    ..d
                },
                "floor_hz",
            ),
            (
                PitchSettings {
                    time_step_s: Some(0.0),
                    ..d
                },
                "time_step_s",
            ),
            (
                PitchSettings {
                    silence_threshold: 1.5,
                    ..d
                },
                "silence_threshold",
            ),
            (
                PitchSettings {
                    voicing_threshold: -0.1,
                    ..d
                },
                "voicing_threshold",
            ),
            (
                PitchSettings {
                    octave_jump_cost: f64::INFINITY,
                    ..d
                },
                "octave_jump_cost",
            ),
        ] {
            match refused(settings) {
                PitchError::InvalidSetting { name, .. } => assert_eq!(name, field),
                other => panic!("{field}: unexpected {other:?}"),
            }
        }
        assert!(matches!(
            refused(PitchSettings {
                ceiling_hz: 75.0,
                ..d
            }),
            PitchError::CeilingNotAboveFloor { .. }
        ));
        assert!(matches!(
            refused(PitchSettings {
                max_candidates: 1,
                ..d
            }),
            PitchError::CandidatesOutOfRange { found: 1 }
        ));
        let too_short = refused(PitchSettings {
            floor_hz: 9_000.0,
            ceiling_hz: 9_500.0,
            ..d
        });
        assert!(matches!(too_short, PitchError::WindowTooShort { .. }));
        assert!(too_short.to_string().contains("lower the floor"));
        assert!(matches!(
            refused(PitchSettings {
                floor_hz: 0.01,
                ceiling_hz: 5.0,
                ..d
            }),
            PitchError::WindowTooLong { .. }
        ));
    }

    #[test]
    fn candidate_count_is_raised_to_ceiling_over_floor() {
        let t = tracker(PitchSettings {
            max_candidates: 2,
            floor_hz: 50.0,
            ceiling_hz: 800.0,
            ..PitchSettings::default()
        });
        assert_eq!(t.max_candidates, 16);
    }

    #[test]
    fn frame_count_and_first_time_follow_praats_centred_grid() {
        let t = tracker(PitchSettings::default());
        let (n, t1) = t.frame_grid(16_000).unwrap();
        assert_eq!(n, 97);
        assert!((t1 - 0.020).abs() < 1e-12, "t1 = {t1}");
        let (n, t1) = t.frame_grid(19_744).unwrap();
        assert_eq!(n, 120);
        assert!((t1 - 0.022).abs() < 1e-12, "t1 = {t1}");
        assert_eq!(t.frame_grid(640).map(|g| g.0), Some(1));
        assert_eq!(t.frame_grid(639), None);
        let track = t.track(&vec![0.0; 19_744]);
        assert_eq!(track.len(), 120);
        assert!((track.frame_time_s(119) - (0.022 + 1.19)).abs() < 1e-12);
    }

    #[test]
    fn a_clip_shorter_than_one_window_gives_an_empty_track() {
        let t = tracker(PitchSettings::default());
        for n in [0, 1, 100, 639] {
            let track = t.track(&harmonic_tone(FS, 220.0, &[(1.0, 0.5)], n as f64 / 16e3));
            assert!(track.is_empty(), "{n} samples");
            assert_eq!(track.time_step_s, t.time_step_s());
        }
    }

    #[test]
    fn a_harmonic_tone_tracks_within_a_tenth_of_a_percent_at_every_rate() {
        let harmonics = [(1.0, 0.5), (2.0, 0.3), (3.0, 0.2), (4.0, 0.1)];
        for rate in [8_000, 16_000, 22_050, 44_100, 48_000] {
            let t = PitchTracker::new(rate, PitchSettings::default()).unwrap();
            let track = t.track(&harmonic_tone(rate, 220.0, &harmonics, 1.0));
            assert_eq!(track.len(), 97, "{rate} Hz");
            for (i, &f) in track.f0_hz.iter().enumerate() {
                assert!(
                    (f / 220.0 - 1.0).abs() < 1e-3,
                    "{rate} Hz, frame {i}: {f} Hz"
                );
            }
        }
    }

    #[test]
    fn the_gaussian_window_tracks_a_low_voice() {
        let t = tracker(PitchSettings {
            very_accurate: true,
            ..PitchSettings::default()
        });
        let track = t.track(&harmonic_tone(FS, 95.0, &[(1.0, 0.4), (2.0, 0.4)], 1.0));
        assert_eq!(track.len(), 93);
        assert!(track.f0_hz.iter().all(|f| (f / 95.0 - 1.0).abs() < 1e-3));
    }

    #[test]
    fn silence_and_dc_are_unvoiced() {
        let t = tracker(PitchSettings::default());
        for level in [0.0f32, 0.25, -1.0] {
            let track = t.track(&vec![level; 16_000]);
            assert_eq!(track.len(), 97);
            assert!(track.f0_hz.iter().all(|&f| f == 0.0), "level {level}");
        }
    }

    #[test]
    fn a_pure_tone_above_the_ceiling_is_reported_at_its_subharmonic_as_praat_does() {
        // Praat (parselmouth 0.4.7) reports 400 Hz for an 800 Hz sine with the default 600 Hz
        // ceiling: every multiple of the period is a perfect autocorrelation peak.
        let t = tracker(PitchSettings::default());
        let track = t.track(&harmonic_tone(FS, 800.0, &[(1.0, 0.5)], 1.0));
        assert!(track.f0_hz.iter().all(|f| (f - 400.0).abs() < 0.5));
    }

    #[test]
    fn a_tone_above_the_ceiling_is_unvoiced_when_no_subharmonic_is_in_range() {
        // Floor 500 Hz: lags stop at 2.1 ms, so 800 Hz (≥ ceiling) is the only candidate.
        let t = tracker(PitchSettings {
            floor_hz: 500.0,
            ceiling_hz: 600.0,
            ..PitchSettings::default()
        });
        let track = t.track(&harmonic_tone(FS, 800.0, &[(1.0, 0.5)], 1.0));
        assert_eq!(track.len(), 663);
        assert!(track.f0_hz.iter().all(|&f| f == 0.0));
    }

    #[test]
    fn noise_clipping_and_non_finite_samples_do_not_panic() {
        let t = tracker(PitchSettings::default());
        let noisy = t.track(&noise(16_000, 7));
        assert_eq!(noisy.len(), 97);
        let voiced = noisy.f0_hz.iter().filter(|&&f| f > 0.0).count();
        assert!(voiced < 10, "{voiced} of 97 noise frames voiced");

        let clipped: Vec<f32> = harmonic_tone(FS, 150.0, &[(1.0, 4.0), (2.0, 1.0)], 1.0)
            .into_iter()
            .map(|s| s.clamp(-1.0, 1.0))
            .collect();
        let track = t.track(&clipped);
        assert!(track.f0_hz.iter().all(|f| (f / 150.0 - 1.0).abs() < 1e-3));

        let mut broken = harmonic_tone(FS, 150.0, &[(1.0, 0.5)], 1.0);
        broken[100] = f32::NAN;
        broken[9_000] = f32::INFINITY;
        broken[12_000] = f32::NEG_INFINITY;
        let track = t.track(&broken);
        assert_eq!(track.len(), 97);
        assert!(track.f0_hz.iter().all(|f| f.is_finite()));
    }

    #[test]
    fn fft_autocorrelation_matches_the_direct_sum() {
        let t = tracker(PitchSettings::default());
        let mut signal = harmonic_tone(FS, 173.0, &[(1.0, 0.4), (3.0, 0.2)], 0.2);
        for (s, n) in signal.iter_mut().zip(noise(3_200, 3)) {
            *s += 0.3 * n;
        }
        let mut scratch = t.scratch();
        t.load_frame(&signal, 0.1, &mut scratch).unwrap();
        let frame = scratch.frame[..t.window_len].to_vec();
        t.autocorrelate(&mut scratch);
        let direct = |lag: usize| -> f64 {
            (0..frame.len() - lag)
                .map(|j| frame[j] * frame[j + lag])
                .sum()
        };
        let a0 = direct(0);
        for lag in 0..=t.brent_ixmax {
            let fft = scratch.ac[lag] / scratch.ac[0];
            assert!(
                (fft - direct(lag) / a0).abs() < 1e-12,
                "lag {lag}: {fft} vs {}",
                direct(lag) / a0
            );
        }
        // The window's own autocorrelation, normalised the same way.
        let w = &t.window;
        let w0: f64 = w.iter().map(|v| v * v).sum();
        for lag in [1, 50, 213, t.brent_ixmax] {
            let d: f64 = (0..w.len() - lag).map(|j| w[j] * w[j + lag]).sum::<f64>() / w0;
            assert!((t.window_r[lag] - d).abs() < 1e-12);
        }
    }

    #[test]
    fn the_vector_chunk_loop_gives_the_portable_bits() {
        #[cfg(target_arch = "x86_64")]
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("skipped: this CPU has no AVX, so both paths are the portable one");
            return;
        }
        let y: Vec<f64> = noise(2_000, 5).into_iter().map(f64::from).collect();
        for (depth, d) in [(4, 0.5), (70, 0.25), (70, 0.999), (33, 1e-9), (700, 0.3)] {
            let (left, right) = (&y[..depth], &y[depth..2 * depth]);
            let whole = depth / 4 * 4;
            let mut portable = Lanes::new(d, 1.0 - d, depth);
            add_chunks_portable(&mut portable, &left[..whole], &right[depth - whole..]);
            let mut dispatched = Lanes::new(d, 1.0 - d, depth);
            add_chunks(&mut dispatched, &left[..whole], &right[depth - whole..]);
            for (a, b) in [
                (portable.acc, dispatched.acc),
                (portable.num, dispatched.num),
                (portable.den, dispatched.den),
                (portable.cos_next, dispatched.cos_next),
                (portable.u, dispatched.u),
            ] {
                assert_eq!(
                    a.map(f64::to_bits),
                    b.map(f64::to_bits),
                    "depth {depth}, d {d}"
                );
            }
        }
    }

    #[test]
    fn the_global_peak_uses_the_exact_mean_across_blocks() {
        // 16-bit PCM values (multiples of 2^-15) over several sum blocks with a large DC
        // offset: their exact sum is an integer count of 2^-15, so the mean is known exactly.
        let codes: Vec<i64> = (0..5 * SUM_BLOCK as i64 + 123)
            .map(|i| 20_000 + (i * 7919 % 12_001) - 6_000)
            .collect();
        let samples: Vec<f32> = codes.iter().map(|&c| c as f32 / 32768.0).collect();
        let mean = codes.iter().sum::<i64>() as f64 / codes.len() as f64 / 32768.0;
        let expected = samples
            .iter()
            .fold(0.0f64, |m, &s| m.max((f64::from(s) - mean).abs()));
        assert_eq!(global_peak(&samples), expected);
    }

    #[test]
    fn fast_sinc_interpolation_matches_the_term_by_term_formula() {
        let y: Vec<f64> = noise(639, 11).into_iter().map(f64::from).collect();
        for &x in &[40.25, 100.5, 320.0001, 333.7, 500.999, 600.3] {
            for depth in [30, 70, 700] {
                let fast = interpolate_sinc(&y, x, depth);
                let slow = direct_sinc(&y, x, depth);
                assert!(
                    (fast - slow).abs() < 1e-12,
                    "x {x} depth {depth}: {fast} vs {slow}"
                );
            }
        }
        assert_eq!(interpolate_sinc(&y, 12.0, 70), y[11]);
        assert_eq!(interpolate_sinc(&y, 0.5, 70), y[0]);
        assert_eq!(interpolate_sinc(&y, 700.0, 70), y[638]);
        assert_eq!(interpolate_sinc(&y, f64::NAN, 70), y[0]);
        // Near the edge the depth shrinks to linear.
        let linear = interpolate_sinc(&y, 1.25, 70);
        assert!((linear - (0.75 * y[0] + 0.25 * y[1])).abs() < 1e-15);
    }

    #[test]
    fn brent_finds_the_extremum_to_its_tolerance() {
        let (x, fx) = minimize_brent(|x| (x - 0.3).powi(2) + 2.0, -1.0, 1.0, 1e-10);
        assert!(
            (x - 0.3).abs() < 1e-7 && (fx - 2.0).abs() < 1e-14,
            "{x} {fx}"
        );
        let (x, _) = minimize_brent(|x| -(x).cos(), -1.0, 0.5, 1e-10);
        assert!(x.abs() < 1e-7);
        // A peak of a sampled cosine between samples is recovered from the interpolant.
        let y: Vec<f64> = (0..200)
            .map(|i| (2.0 * PI * (i as f64 - 100.37) / 40.0).cos())
            .collect();
        let (pos, peak) = improve_maximum(&y, 101, 70);
        assert!(
            (pos - 101.37).abs() < 1e-4 && (peak - 1.0).abs() < 1e-4,
            "{pos} {peak}"
        );
    }

    #[test]
    fn the_path_finder_rejects_an_octave_jump_for_a_slightly_stronger_candidate() {
        let t = tracker(PitchSettings::default());
        let width = t.max_candidates;
        let mut candidates = vec![Candidate::default(); 3 * width];
        let summaries = vec![
            FrameSummary {
                intensity: 1.0,
                count: 3,
            };
            3
        ];
        for frame in 0..3 {
            candidates[frame * width + 1] = Candidate {
                frequency: 200.0,
                strength: 0.9,
            };
            candidates[frame * width + 2] = Candidate {
                frequency: 100.0,
                strength: 0.2,
            };
        }
        // The middle frame's octave-up candidate is a little stronger than its 200 Hz one.
        candidates[width + 2] = Candidate {
            frequency: 400.0,
            strength: 0.95,
        };
        assert_eq!(t.find_path(&candidates, &summaries), vec![1, 1, 1]);
        // Strong enough, the jump pays: 2 octave-jump costs (0.7) against a gain of 0.8.
        candidates[width + 2].strength = 1.7;
        assert_eq!(t.find_path(&candidates, &summaries), vec![1, 2, 1]);
    }

    #[test]
    fn quiet_frames_lean_towards_unvoiced() {
        let t = tracker(PitchSettings::default());
        let mut signal = harmonic_tone(FS, 200.0, &[(1.0, 0.5), (2.0, 0.2)], 1.0);
        // The second half at 1/100 of the level: below the 0.03 silence threshold.
        for s in &mut signal[8_000..] {
            *s *= 0.01;
        }
        let track = t.track(&signal);
        assert!(track.f0_hz[..40].iter().all(|&f| f > 0.0));
        assert!(track.f0_hz[60..].iter().all(|&f| f == 0.0));
    }

    #[test]
    fn tracking_is_the_same_on_one_thread_as_on_many() {
        let t = tracker(PitchSettings::default());
        let mut signal = harmonic_tone(FS, 130.0, &[(1.0, 0.4), (2.0, 0.3), (5.0, 0.1)], 2.0);
        for (s, n) in signal.iter_mut().zip(noise(32_000, 5)) {
            *s += 0.2 * n;
        }
        let many = t.track(&signal);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| t.track(&signal));
        assert_eq!(many, one);
    }

    proptest! {
        #[test]
        fn arbitrary_samples_never_panic_and_fill_the_frame_grid(
            samples in prop::collection::vec(any::<f32>(), 0..2_500),
        ) {
            let t = tracker(PitchSettings::default());
            let track = t.track(&samples);
            let expected = t.frame_grid(samples.len()).map_or(0, |g| g.0);
            prop_assert_eq!(track.len(), expected);
            prop_assert!(track.f0_hz.iter().all(|&f| f == 0.0 || (f > 0.0 && f < 600.0)));
        }

        #[test]
        fn any_rate_and_floor_frames_stay_inside_the_clip(
            rate in 8_000u32..96_000,
            floor in 30.0f64..400.0,
            n in 0usize..20_000,
        ) {
            let settings = PitchSettings { floor_hz: floor, ceiling_hz: floor * 8.0, ..PitchSettings::default() };
            let t = PitchTracker::new(rate, settings).unwrap();
            let signal = noise(n, u64::from(rate));
            let mut scratch = t.scratch();
            if let Some((frames, t1)) = t.frame_grid(n) {
                for i in [0, frames - 1] {
                    let time = t1 + i as f64 * t.time_step_s();
                    prop_assert!(t.load_frame(&signal, time, &mut scratch).is_some());
                }
            }
        }
    }
}
