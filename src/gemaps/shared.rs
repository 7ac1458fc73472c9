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

use super::formants::Formants;
use super::framing::{HOP, LEN20, LEN60, frame_count};
use super::pitch::{Candidates, semitone, viterbi_smooth};
use super::spectral::{SpectralFrame, mean_square};
use super::voice::{Harmonics, JitterTracker};
use super::{Extractor, INPUT_GAIN, MIN_SAMPLES, PITCH_GATE_RMS, Raw, SampleRange};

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

impl Extractor {
    /// [`extract_segments`](Self::extract_segments) with the frame work of grid-aligned
    /// segments shared; identical results.
    pub(super) fn extract_segments_shared(
        &self,
        clip: &[f32],
        segments: &[SampleRange],
    ) -> Vec<Vec<f64>> {
        let mut grid = Vec::new();
        let mut other = Vec::new();
        for (index, r) in segments.iter().enumerate() {
            let end = r.end.min(clip.len());
            let start = r.start.min(end);
            if start % HOP == 0 && end - start >= MIN_SAMPLES {
                grid.push(GridSegment {
                    index,
                    g0: start / HOP,
                    start,
                    end,
                    n20: frame_count(end - start, LEN20),
                    n60: frame_count(end - start, LEN60),
                });
            } else {
                other.push((index, start, end));
            }
        }
        let mut rows: Vec<Vec<f64>> = vec![Vec::new(); segments.len()];
        // Off-grid and too-short segments: the fresh analysis (or its row of NaN).
        let fresh: Vec<(usize, Vec<f64>)> = other
            .par_iter()
            .map(|&(i, s, e)| (i, self.extract(&clip[s..e])))
            .collect();
        for (i, row) in fresh {
            rows[i] = row;
        }
        for (i, row) in self.grid_rows(clip, &grid, MAG_CACHE_FRAMES) {
            rows[i] = row;
        }
        rows
    }

    /// The rows of the grid segments; 60 ms magnitudes are kept for up to `mag_cache_frames`
    /// clip frames.
    fn grid_rows(
        &self,
        clip: &[f32],
        grid: &[GridSegment],
        mag_cache_frames: usize,
    ) -> Vec<(usize, Vec<f64>)> {
        if grid.is_empty() {
            return Vec::new();
        }
        let p = &*self.plan;
        // The span of clip frames any segment needs: [lo, hi20) for 20 ms, [lo, hi60) for 60 ms.
        let lo = grid.iter().map(|s| s.g0).min().unwrap_or(0);
        let hi20 = grid.iter().map(|s| s.g0 + s.n20).max().unwrap_or(lo);
        let hi60 = grid.iter().map(|s| s.g0 + s.n60).max().unwrap_or(lo);
        let x_end = grid.iter().map(|s| s.end).max().unwrap_or(0);
        let x0 = lo * HOP;
        // x[i] is clip sample x0 + i, scaled as the fresh analysis scales it.
        let x: Vec<f64> = clip[x0..x_end]
            .iter()
            .map(|&s| s as f64 * INPUT_GAIN)
            .collect();
        let mut need20 = vec![false; hi20 - lo];
        let mut need60 = vec![false; hi60 - lo];
        for s in grid {
            need20[s.g0 - lo..s.g0 - lo + s.n20].fill(true);
            need60[s.g0 - lo..s.g0 - lo + s.n60].fill(true);
        }
        let cache_mag = hi60 - lo <= mag_cache_frames;

        // Stage 1, per clip frame: spectra, pitch candidates, spectral descriptors, energy.
        let chunks: Vec<(Vec<Long>, Vec<Short>, Vec<f32>)> = (0..(hi20 - lo).div_ceil(CHUNK))
            .into_par_iter()
            .map_init(
                || (p.framer.scratch(), p.shs.scratch(), vec![0.0; N_MAG20]),
                |(fs, shs_s, prev_mag), c| {
                    let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(hi20 - lo));
                    let b60 = b.min(hi60 - lo);
                    let mut long = vec![Long::default(); b60.saturating_sub(a)];
                    let mut mags = Vec::new();
                    if cache_mag {
                        mags.resize(long.len() * N_MAG60, 0.0);
                    }
                    for i in a..b60 {
                        if !need60[i] {
                            continue;
                        }
                        let frame = &x[i * HOP..i * HOP + LEN60];
                        let e60 = p.framer.long_frame(frame, fs);
                        long[i - a] = Long {
                            e60,
                            cands: p.shs.candidates(&fs.mag60, shs_s),
                        };
                        if cache_mag {
                            let dst = &mut mags[(i - a) * N_MAG60..(i - a + 1) * N_MAG60];
                            for (d, &m) in dst.iter_mut().zip(&fs.mag60) {
                                *d = m as f32;
                            }
                        }
                    }
                    let mut short = vec![Short::default(); b - a];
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
                                .short_frame(&x[(i - 1) * HOP..(i - 1) * HOP + LEN20], fs);
                            prev_mag.copy_from_slice(&fs.mag20);
                            have_prev = true;
                        }
                        let frame = &x[i * HOP..i * HOP + LEN20];
                        p.framer.short_frame(frame, fs);
                        let prev = have_prev.then_some(prev_mag.as_slice());
                        short[i - a] = Short {
                            spec: p.spectral.frame(&fs.mag20, prev),
                            energy: mean_square(frame),
                        };
                        prev_mag.copy_from_slice(&fs.mag20);
                        have_prev = true;
                    }
                    (long, short, mags)
                },
            )
            .collect();
        let long: Vec<Long> = chunks.iter().flat_map(|c| c.0.iter().copied()).collect();
        let short: Vec<Short> = chunks.iter().flat_map(|c| c.1.iter().copied()).collect();
        let mags: Vec<Vec<f32>> = chunks.into_iter().map(|c| c.2).collect();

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
                        if (fr.e60 as f32 as f64) > PITCH_GATE_RMS {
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
        // them for voiced frames only, and the functionals use no others).
        let mut need_formants = vec![false; hi60 - lo];
        for (s, sp) in grid.iter().zip(&pitch) {
            for (k, &st) in sp.semitone.iter().enumerate() {
                if st > 1e-6 {
                    need_formants[s.g0 - lo + k] = true;
                }
            }
        }
        let formant_chunks: Vec<Vec<Formants>> = (0..(hi60 - lo).div_ceil(CHUNK))
            .into_par_iter()
            .map_init(
                || (p.framer.scratch(), p.formants.scratch()),
                |(fs, form_s), c| {
                    let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(hi60 - lo));
                    (a..b)
                        .map(|i| {
                            if need_formants[i] {
                                p.framer.short_frame(&x[i * HOP..i * HOP + LEN20], fs);
                                p.formants.frame(&fs.spec20, form_s)
                            } else {
                                Formants::default()
                            }
                        })
                        .collect()
                },
            )
            .collect();
        let formants: Vec<Formants> = formant_chunks.into_iter().flatten().collect();

        // Stage 4, per segment: jitter and shimmer, harmonics, then the functionals.
        grid.par_iter()
            .zip(pitch)
            .map_init(
                || {
                    (
                        p.framer.scratch(),
                        p.harmonics.scratch(),
                        vec![0.0; N_MAG60],
                    )
                },
                |(fs, harm_s, mag), (s, sp)| {
                    let base = s.g0 - lo;
                    let xs = &x[s.start - x0..s.end - x0];
                    let mut spec: Vec<SpectralFrame> =
                        short[base..base + s.n20].iter().map(|f| f.spec).collect();
                    // The segment's first frame has no previous frame in its own analysis.
                    spec[0].flux = 0.0;
                    let energy = short[base..base + s.n20].iter().map(|f| f.energy).collect();
                    let seg_formants: Vec<Formants> = (0..s.n20)
                        .map(|k| {
                            if sp.semitone.get(k).is_some_and(|&st| st > 1e-6) {
                                formants[base + k]
                            } else {
                                Formants::default()
                            }
                        })
                        .collect();
                    let mut jt = JitterTracker::new();
                    let mut jitter = Vec::with_capacity(s.n60);
                    let mut shimmer = Vec::with_capacity(s.n60);
                    let mut harm = Vec::with_capacity(s.n60);
                    for k in 0..s.n60 {
                        let f0 = sp.f0[k];
                        let js = jt.frame(xs, k, f0);
                        jitter.push(js.jitter);
                        shimmer.push(js.shimmer_db);
                        let h = if f0 > 0.0 {
                            let i = base + k;
                            if cache_mag {
                                let m = &mags[i / CHUNK];
                                let o = (i % CHUNK) * N_MAG60;
                                for (d, &c) in mag.iter_mut().zip(&m[o..o + N_MAG60]) {
                                    *d = c as f64;
                                }
                            } else {
                                p.framer.long_frame(&x[i * HOP..i * HOP + LEN60], fs);
                                for (d, &m) in mag.iter_mut().zip(&fs.mag60) {
                                    *d = m as f32 as f64;
                                }
                            }
                            p.harmonics.frame(mag, f0, &seg_formants[k].freq_hz, harm_s)
                        } else {
                            Harmonics::UNVOICED
                        };
                        harm.push(h);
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
                },
            )
            .collect()
    }
}

/// Number of magnitude bins of a 20 ms frame.
const N_MAG20: usize = super::framing::NFFT20 / 2 + 1;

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
            .map(|(index, &(start, end))| GridSegment {
                index,
                g0: start / HOP,
                start,
                end,
                n20: frame_count(end - start, LEN20),
                n60: frame_count(end - start, LEN60),
            })
            .collect();
        assert!(clip.len() >= 40_000);
        for cache in [0, MAG_CACHE_FRAMES] {
            for (i, row) in ex.grid_rows(clip, &grid, cache) {
                let s = &grid[i];
                let fresh = ex.extract(&clip[s.start..s.end]);
                let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&row), bits(&fresh), "segment {i}, cache {cache}");
            }
        }
    }
}
