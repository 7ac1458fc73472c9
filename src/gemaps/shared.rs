//! Segments of one clip that start on the 10 ms frame grid share their frame-level work.
//!
//! A segment whose first sample is `g0·HOP` has frames that are exactly the clip's frames
//! `g0, g0 + 1, …`, and most of a frame's analysis is a pure function of its own samples:
//! windowing and FFT magnitudes, SHS pitch candidates, the 20 ms spectral descriptors, LPC
//! formants and energy. Those are computed once per clip frame that some segment needs; only
//! what carries state through one analysis runs per segment: the Viterbi pitch smoother, the
//! energy gate, the jitter/shimmer tracker, the harmonics (they depend on the segment's F0),
//! the spectral flux of the segment's first frame (0: it has no previous frame) and the
//! functionals. The result is bit for bit the fresh analysis of the segment's samples
//! (`Extractor::analyze`), which stays the oracle of the tests.

use rayon::prelude::*;
use realfft::num_complex::Complex;

use super::formants::Formants;
use super::framing::{HOP, LEN20, LEN60, frame_count};
use super::pitch::{Candidates, LANES, semitone, viterbi_smooth};
use super::spectral::{SpectralFrame, mean_square};
use super::voice::{Harmonics, JitterTracker};
use super::{Extractor, INPUT_GAIN, MIN_SAMPLES, Raw, SampleRange, passes_pitch_gate};

/// Clip frames processed together by one task (amortises scratch set-up and task overhead).
const CHUNK: usize = 32;

/// 60 ms frames whose float32 magnitudes are kept for the harmonics (about 2 min of audio,
/// 25 MB); longer spans recompute the spectra of voiced frames to bound memory.
const MAG_CACHE_FRAMES: usize = 12_000;

/// Number of magnitude bins of a 60 ms frame.
const N_MAG60: usize = super::framing::NFFT60 / 2 + 1;

/// A segment on the frame grid: its index in the request, first clip frame, sample range.
#[derive(Clone, Copy)]
struct GridSegment {
    index: usize,
    g0: usize,
    start: usize,
    end: usize,
    n20: usize,
    n60: usize,
}

impl GridSegment {
    /// Segment `index` over samples `start..end`, `start` on the frame grid.
    fn new(index: usize, start: usize, end: usize) -> Self {
        Self {
            index,
            g0: start / HOP,
            start,
            end,
            n20: frame_count(end - start, LEN20),
            n60: frame_count(end - start, LEN60),
        }
    }
}

/// Stateless results of the 60 ms frames.
#[derive(Clone, Copy, Default)]
struct Long {
    e60: f64,
    cands: Candidates,
}

/// Stateless results of the 20 ms frames (flux against the previous clip frame).
#[derive(Clone, Copy, Default)]
struct Short {
    spec: SpectralFrame,
    energy: f64,
}

/// The per-segment pitch: gated F0 and semitones per 60 ms frame.
struct SegmentPitch {
    f0: Vec<f64>,
    semitone: Vec<f64>,
    pending_at_end: usize,
}

/// The stateless frame analysis of a clip, or of the span of it some segments need, shared by
/// every segment that starts on its frame grid ([`Extractor::clip_frames`]).
pub struct ClipFrames {
    clip_len: usize,
    /// First clip frame of the span.
    lo: usize,
    /// Which frames of the span were analysed (relative to `lo`).
    need20: Vec<bool>,
    need60: Vec<bool>,
    long: Vec<Long>,
    short: Vec<Short>,
    /// float32 magnitudes of the 60 ms frames, per chunk of [`CHUNK`] frames, when cached.
    mags: Vec<Vec<f32>>,
    /// Per chunk, when `cache_mag`: the low bins of the 20 ms spectra the formants read, for
    /// the frames loud enough to be voiced (the pitch's energy gate), and where each frame's
    /// bins start (`u32::MAX`: not kept, recomputed if needed).
    spec20: Vec<(Vec<Complex<f64>>, Vec<u32>)>,
    cache_mag: bool,
}

impl ClipFrames {
    /// Whether `s` lies inside the span and every frame it needs was analysed.
    fn covers(&self, s: &GridSegment) -> bool {
        s.g0 >= self.lo
            && s.g0 + s.n20 <= self.lo + self.need20.len()
            && s.g0 + s.n60 <= self.lo + self.need60.len()
            && self.need20[s.g0 - self.lo..s.g0 - self.lo + s.n20]
                .iter()
                .all(|&b| b)
            && self.need60[s.g0 - self.lo..s.g0 - self.lo + s.n60]
                .iter()
                .all(|&b| b)
    }
}

/// Segments split into those on the frame grid and the rest (index, start, end), clipped to
/// the clip.
fn split(
    clip_len: usize,
    segments: &[SampleRange],
) -> (Vec<GridSegment>, Vec<(usize, usize, usize)>) {
    let mut grid = Vec::new();
    let mut other = Vec::new();
    for (index, r) in segments.iter().enumerate() {
        let end = r.end.min(clip_len);
        let start = r.start.min(end);
        if start % HOP == 0 && end - start >= MIN_SAMPLES {
            grid.push(GridSegment::new(index, start, end));
        } else {
            other.push((index, start, end));
        }
    }
    (grid, other)
}

impl Extractor {
    /// The per-frame work of every frame of `clip` that does not depend on where a segment
    /// starts, for [`extract_segments_with`](Self::extract_segments_with). Computing it does not
    /// need the segments, so it can run while they are still being found.
    pub fn clip_frames(&self, clip: &[f32]) -> ClipFrames {
        let n20 = frame_count(clip.len(), LEN20);
        let n60 = frame_count(clip.len(), LEN60);
        self.frames_for(clip, 0, vec![true; n20], vec![true; n60], MAG_CACHE_FRAMES)
    }

    /// [`extract_segments`](Self::extract_segments) over frames from
    /// [`clip_frames`](Self::clip_frames) of the same `clip`; identical results.
    pub fn extract_segments_with(
        &self,
        frames: &ClipFrames,
        clip: &[f32],
        segments: &[SampleRange],
    ) -> Vec<Vec<f64>> {
        let (grid, mut other) = split(clip.len(), segments);
        let (grid, off): (Vec<GridSegment>, Vec<GridSegment>) = grid
            .into_iter()
            .partition(|s| frames.clip_len == clip.len() && frames.covers(s));
        other.extend(off.iter().map(|s| (s.index, s.start, s.end)));
        self.rows(frames, clip, &grid, &other, segments.len())
    }

    /// [`extract_segments`](Self::extract_segments) with the frame work of grid-aligned
    /// segments shared; identical results.
    pub(super) fn extract_segments_shared(
        &self,
        clip: &[f32],
        segments: &[SampleRange],
    ) -> Vec<Vec<f64>> {
        let (grid, other) = split(clip.len(), segments);
        let frames = self.frames_of_segments(clip, &grid, MAG_CACHE_FRAMES);
        self.rows(&frames, clip, &grid, &other, segments.len())
    }

    /// The frames the grid segments need: the span [lo, hi) of clip frames they cover.
    fn frames_of_segments(
        &self,
        clip: &[f32],
        grid: &[GridSegment],
        mag_cache_frames: usize,
    ) -> ClipFrames {
        let lo = grid.iter().map(|s| s.g0).min().unwrap_or(0);
        let hi20 = grid.iter().map(|s| s.g0 + s.n20).max().unwrap_or(lo);
        let hi60 = grid.iter().map(|s| s.g0 + s.n60).max().unwrap_or(lo);
        let mut need20 = vec![false; hi20 - lo];
        let mut need60 = vec![false; hi60 - lo];
        for s in grid {
            need20[s.g0 - lo..s.g0 - lo + s.n20].fill(true);
            need60[s.g0 - lo..s.g0 - lo + s.n60].fill(true);
        }
        self.frames_for(clip, lo, need20, need60, mag_cache_frames)
    }

    fn rows(
        &self,
        frames: &ClipFrames,
        clip: &[f32],
        grid: &[GridSegment],
        other: &[(usize, usize, usize)],
        n: usize,
    ) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> = vec![Vec::new(); n];
        // Off-grid and too-short segments: the fresh analysis (or its row of NaN).
        let fresh: Vec<(usize, Vec<f64>)> = other
            .par_iter()
            .map(|&(i, s, e)| (i, self.extract(&clip[s..e])))
            .collect();
        for (i, row) in fresh {
            rows[i] = row;
        }
        for (i, row) in self.grid_rows(frames, clip, grid) {
            rows[i] = row;
        }
        rows
    }

    /// Stage 1, per frame of the span starting at clip frame `lo`:
    /// spectra, pitch candidates, spectral descriptors and energy of the frames flagged in
    /// `need20`/`need60`; 60 ms magnitudes are kept for up to `mag_cache_frames` frames.
    fn frames_for(
        &self,
        clip: &[f32],
        lo: usize,
        need20: Vec<bool>,
        need60: Vec<bool>,
        mag_cache_frames: usize,
    ) -> ClipFrames {
        let p = &*self.plan;
        let (n20, n60) = (need20.len(), need60.len());
        let cache_mag = n60 <= mag_cache_frames;
        let n_bins = p.formants.bins();
        type Chunk = (
            Vec<Long>,
            Vec<Short>,
            Vec<f32>,
            (Vec<Complex<f64>>, Vec<u32>),
        );
        let chunks: Vec<Chunk> = (0..n20.div_ceil(CHUNK))
            .into_par_iter()
            .map_init(
                || {
                    (
                        p.framer.scratch(),
                        p.shs.scratch4(),
                        vec![0.0; N_MAG20],
                        [(); LANES].map(|_| vec![0.0; N_MAG60]),
                        Vec::with_capacity(LEN60),
                    )
                },
                |(fs, shs_s, prev_mag, lanes, buf), c| {
                    let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n20));
                    let b60 = b.min(n60);
                    let mut long = vec![Long::default(); b60.saturating_sub(a)];
                    let mut mags = Vec::new();
                    if cache_mag {
                        mags.resize(long.len() * N_MAG60, 0.0);
                    }
                    // The needed 60 ms frames go through the pitch candidates four at a time
                    // (a short last group repeats its first frame and drops the copies).
                    let todo: Vec<usize> = (a..b60).filter(|&i| need60[i]).collect();
                    for group in todo.chunks(LANES) {
                        for (l, &i) in group.iter().enumerate() {
                            let frame = scaled(clip, lo + i, LEN60, buf);
                            long[i - a].e60 = p.framer.long_frame(frame, fs);
                            lanes[l].copy_from_slice(&fs.mag60);
                            if cache_mag {
                                let dst = &mut mags[(i - a) * N_MAG60..(i - a + 1) * N_MAG60];
                                for (d, &m) in dst.iter_mut().zip(&fs.mag60) {
                                    *d = m as f32;
                                }
                            }
                        }
                        let m: [&[f64]; LANES] =
                            std::array::from_fn(|l| lanes[l.min(group.len() - 1)].as_slice());
                        let cands = p.shs.candidates4(m, shs_s);
                        for (l, &i) in group.iter().enumerate() {
                            long[i - a].cands = cands[l];
                        }
                    }
                    let mut short = vec![Short::default(); b - a];
                    let (mut spec, mut spec_at) = (Vec::new(), Vec::new());
                    if cache_mag {
                        spec_at.resize(b - a, u32::MAX);
                    }
                    // Whether prev_mag holds the magnitudes of frame i − 1.
                    let mut have_prev = false;
                    for i in a..b {
                        if !need20[i] {
                            have_prev = false;
                            continue;
                        }
                        // A frame whose predecessor no segment needs is the first frame of every
                        // segment that holds it: its flux is set to 0 per segment.
                        if !have_prev && i > 0 && need20[i - 1] {
                            p.framer
                                .short_frame(scaled(clip, lo + i - 1, LEN20, buf), fs);
                            prev_mag.copy_from_slice(&fs.mag20);
                            have_prev = true;
                        }
                        let frame = scaled(clip, lo + i, LEN20, buf);
                        p.framer.short_frame(frame, fs);
                        if cache_mag && i < b60 && need60[i] && passes_pitch_gate(long[i - a].e60) {
                            spec_at[i - a] = (spec.len() / n_bins) as u32;
                            spec.extend_from_slice(&fs.spec20[..n_bins]);
                        }
                        let prev = have_prev.then_some(prev_mag.as_slice());
                        short[i - a] = Short {
                            spec: p.spectral.frame(&fs.mag20, prev),
                            energy: mean_square(frame),
                        };
                        prev_mag.copy_from_slice(&fs.mag20);
                        have_prev = true;
                    }
                    (long, short, mags, (spec, spec_at))
                },
            )
            .collect();
        let long: Vec<Long> = chunks.iter().flat_map(|c| c.0.iter().copied()).collect();
        let short: Vec<Short> = chunks.iter().flat_map(|c| c.1.iter().copied()).collect();
        let (mags, spec20) = chunks.into_iter().map(|c| (c.2, c.3)).unzip();
        ClipFrames {
            clip_len: clip.len(),
            lo,
            need20,
            need60,
            long,
            short,
            mags,
            spec20,
            cache_mag,
        }
    }

    /// Stages 2–4 for the grid segments, which `frames` covers.
    fn grid_rows(
        &self,
        frames: &ClipFrames,
        clip: &[f32],
        grid: &[GridSegment],
    ) -> Vec<(usize, Vec<f64>)> {
        if grid.is_empty() {
            return Vec::new();
        }
        let p = &*self.plan;
        let ClipFrames {
            lo,
            ref long,
            ref short,
            ref mags,
            ref spec20,
            cache_mag,
            ..
        } = *frames;
        let n60 = frames.need60.len();
        let n_bins = p.formants.bins();

        // Stage 2, per segment: the pitch smoother and the energy gate decide voicing.
        let pitch: Vec<SegmentPitch> = grid
            .par_iter()
            .map(|s| {
                let l = &long[s.g0 - lo..s.g0 - lo + s.n60];
                let cands: Vec<Candidates> = l.iter().map(|f| f.cands).collect();
                let smoothed = viterbi_smooth(&cands);
                let f0: Vec<f64> = smoothed
                    .frames
                    .iter()
                    .zip(l)
                    .map(|(&(f, _), fr)| {
                        if passes_pitch_gate(fr.e60) {
                            f as f64
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let semitone = f0.iter().map(|&f| semitone(f as f32)).collect();
                SegmentPitch {
                    f0,
                    semitone,
                    pending_at_end: smoothed.pending_at_end,
                }
            })
            .collect();

        // Stage 3, per clip frame voiced in some segment: formants (the fresh analysis computes
        // them for voiced frames only, and the functionals use no others), and the harmonics for
        // each F0 the segments give the frame (overlapping segments mostly agree).
        let mut keys: Vec<(usize, u64)> = Vec::new();
        for (s, sp) in grid.iter().zip(&pitch) {
            for (k, &f0) in sp.f0.iter().enumerate() {
                // Voiced (semitone > 1e-6) exactly when the gated F0 is positive.
                if f0 > 0.0 {
                    keys.push((s.g0 - lo + k, f0.to_bits()));
                }
            }
        }
        keys.sort_unstable();
        keys.dedup();
        let frame_chunks: Vec<(Vec<Formants>, Vec<Harmonics>)> = (0..n60.div_ceil(CHUNK))
            .into_par_iter()
            .map_init(
                || {
                    (
                        p.framer.scratch(),
                        p.formants.scratch(),
                        p.harmonics.scratch(),
                        vec![0.0; N_MAG60],
                        Vec::with_capacity(LEN60),
                    )
                },
                |(fs, form_s, harm_s, mag, buf), c| {
                    let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n60));
                    let mut form = vec![Formants::default(); b - a];
                    let ka = keys.partition_point(|&(i, _)| i < a);
                    let kb = keys.partition_point(|&(i, _)| i < b);
                    let mut harm = Vec::with_capacity(kb - ka);
                    let mut last = usize::MAX;
                    for &(i, f0_bits) in &keys[ka..kb] {
                        if i != last {
                            last = i;
                            let kept = spec20.get(i / CHUNK).and_then(|(bins, at)| {
                                let at = *at.get(i % CHUNK)? as usize;
                                bins.get(at * n_bins..(at + 1) * n_bins)
                            });
                            let spec = match kept {
                                Some(bins) => bins,
                                None => {
                                    p.framer.short_frame(scaled(clip, lo + i, LEN20, buf), fs);
                                    &fs.spec20
                                }
                            };
                            form[i - a] = p.formants.frame(spec, form_s);
                            if cache_mag {
                                let m = &mags[i / CHUNK];
                                let o = (i % CHUNK) * N_MAG60;
                                for (d, &c) in mag.iter_mut().zip(&m[o..o + N_MAG60]) {
                                    *d = c as f64;
                                }
                            } else {
                                p.framer.long_frame(scaled(clip, lo + i, LEN60, buf), fs);
                                for (d, &m) in mag.iter_mut().zip(&fs.mag60) {
                                    *d = m as f32 as f64;
                                }
                            }
                        }
                        let f0 = f64::from_bits(f0_bits);
                        harm.push(p.harmonics.frame(mag, f0, &form[i - a].freq_hz, harm_s));
                    }
                    (form, harm)
                },
            )
            .collect();
        let mut formants: Vec<Formants> = Vec::with_capacity(n60);
        let mut harmonics: Vec<Harmonics> = Vec::with_capacity(keys.len());
        for (f, h) in frame_chunks {
            formants.extend(f);
            harmonics.extend(h);
        }

        // Stage 3b, per voiced run: jitter and shimmer. The tracker's state is back to that of
        // a fresh tracker after every unvoiced frame (and it reads no samples before the run or
        // past the frame it processes), so a run's values depend only on where it starts and on
        // its F0 values: segments that agree on a run share it.
        let mut runs: Vec<(usize, Vec<u64>)> = Vec::new();
        for (s, sp) in grid.iter().zip(&pitch) {
            voiced_runs(&sp.f0, s.g0 - lo, &mut runs);
        }
        runs.sort_unstable();
        runs.dedup();
        let run_values: Vec<Vec<(f64, f64)>> = runs
            .par_iter()
            .map(|(r, bits)| {
                // The tracker reads nothing past the end of the run's last frame.
                let (start, end) = ((lo + r) * HOP, (lo + r + bits.len() - 1) * HOP + LEN60);
                let xs: Vec<f64> = clip[start..end]
                    .iter()
                    .map(|&v| v as f64 * INPUT_GAIN)
                    .collect();
                let mut jt = JitterTracker::new();
                bits.iter()
                    .enumerate()
                    .map(|(j, &b)| {
                        let js = jt.frame(&xs, j, f64::from_bits(b));
                        (js.jitter, js.shimmer_db)
                    })
                    .collect()
            })
            .collect();

        // Stage 4, per segment: the functionals.
        grid.par_iter()
            .zip(pitch)
            .map(|(s, sp)| {
                let base = s.g0 - lo;
                let mut spec: Vec<SpectralFrame> =
                    short[base..base + s.n20].iter().map(|f| f.spec).collect();
                // The segment's first frame has no previous frame in its own analysis.
                spec[0].flux = 0.0;
                let energy = short[base..base + s.n20].iter().map(|f| f.energy).collect();
                let seg_formants: Vec<Formants> = (0..s.n20)
                    .map(|k| {
                        if sp.f0.get(k).is_some_and(|&f0| f0 > 0.0) {
                            formants[base + k]
                        } else {
                            Formants::default()
                        }
                    })
                    .collect();
                // Unvoiced frames have no jitter or shimmer; voiced runs take their values.
                let mut jitter = vec![0.0; s.n60];
                let mut shimmer = vec![0.0; s.n60];
                let mut seg_runs = Vec::new();
                voiced_runs(&sp.f0, base, &mut seg_runs);
                for run in &seg_runs {
                    // Every run of every segment was computed above.
                    let Ok(r) = runs.binary_search(run) else {
                        continue;
                    };
                    let k0 = run.0 - base;
                    for (j, &(jit, shim)) in run_values[r].iter().enumerate() {
                        jitter[k0 + j] = jit;
                        shimmer[k0 + j] = shim;
                    }
                }
                let mut harm = Vec::with_capacity(s.n60);
                for k in 0..s.n60 {
                    let f0 = sp.f0[k];
                    harm.push(if f0 > 0.0 {
                        let key = (base + k, f0.to_bits());
                        // Every voiced frame of every segment has its key.
                        keys.binary_search(&key)
                            .map_or(Harmonics::UNVOICED, |h| harmonics[h])
                    } else {
                        Harmonics::UNVOICED
                    });
                }
                let raw = Raw {
                    n20: s.n20,
                    n60: s.n60,
                    f0_tail: sp.pending_at_end,
                    spec,
                    formants: seg_formants,
                    energy,
                    semitone: sp.semitone,
                    jitter,
                    shimmer,
                    harm,
                };
                (s.index, self.functionals(&raw))
            })
            .collect()
    }
}

/// Number of magnitude bins of a 20 ms frame.
const N_MAG20: usize = super::framing::NFFT20 / 2 + 1;

/// The `len` samples of clip frame `g` into `buf`, scaled as the fresh analysis scales them.
fn scaled<'a>(clip: &[f32], g: usize, len: usize, buf: &'a mut Vec<f64>) -> &'a [f64] {
    let s = g * HOP;
    buf.clear();
    buf.extend(clip[s..s + len].iter().map(|&v| v as f64 * INPUT_GAIN));
    buf
}

/// Appends the voiced runs of a segment's gated F0 contour `f0` whose first frame is span frame
/// `base`: (span frame of the run's first frame, F0 bits of each frame of the run).
fn voiced_runs(f0: &[f64], base: usize, out: &mut Vec<(usize, Vec<u64>)>) {
    let mut k = 0;
    while k < f0.len() {
        if f0[k] > 0.0 {
            let start = k;
            while k < f0.len() && f0[k] > 0.0 {
                k += 1;
            }
            out.push((
                base + start,
                f0[start..k].iter().map(|f| f.to_bits()).collect(),
            ));
        } else {
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::{DecodeLimits, decode_file};
    use crate::gemaps::FeatureSet;

    #[test]
    fn recomputed_spectra_give_the_same_rows_as_cached_ones() {
        // The long-input path (no magnitude cache) must agree with the fresh analysis too.
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/gemaps/hifitts_a.wav");
        let clip = decode_file(&path, &DecodeLimits::default()).expect("fixture decodes");
        let clip = clip.samples();
        let ex = Extractor::new(FeatureSet::Egemaps);
        let grid: Vec<GridSegment> = [(0, 24_000), (8_000, 40_000), (16_160, 30_000)]
            .iter()
            .enumerate()
            .map(|(index, &(start, end))| GridSegment::new(index, start, end))
            .collect();
        assert!(clip.len() >= 40_000);
        for cache in [0, MAG_CACHE_FRAMES] {
            let frames = ex.frames_of_segments(clip, &grid, cache);
            for (i, row) in ex.grid_rows(&frames, clip, &grid) {
                let s = &grid[i];
                let fresh = ex.extract(&clip[s.start..s.end]);
                let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&row), bits(&fresh), "segment {i}, cache {cache}");
            }
        }
    }
}
