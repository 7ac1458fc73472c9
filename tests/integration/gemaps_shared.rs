//! The shared frame analysis of `Extractor::extract_segments` (segments on the 10 ms grid) gives
//! bit for bit the rows of the fresh per-segment analysis, on real speech with overlapping,
//! nested, adjacent, off-grid, edge and too-short segments.

use expressgesture::gemaps::{Extractor, FeatureSet, SampleRange};

use crate::helpers::{decode, fixture};

fn clip(name: &str) -> Vec<f32> {
    decode(&fixture("gemaps", name)).samples().to_vec()
}

/// Overlapping windows as the pipeline makes them (lengths 0.3–3 s at a 0.37 s stride, starts
/// snapped to the grid), plus the awkward cases.
fn segments(n: usize) -> Vec<SampleRange> {
    let mut out = Vec::new();
    let mut t = 0.0;
    let mut k = 0;
    while t < n as f64 / 16_000.0 {
        let len = 0.3 + (k * 7 % 10) as f64 * 0.3;
        out.push(SampleRange::clipped(t, t + len, n).on_frame_grid());
        t += 0.37;
        k += 1;
    }
    out.extend([
        // Off the grid: analysed fresh.
        SampleRange {
            start: 1_234,
            end: 30_000,
        },
        // Nested in and adjacent to others, the first frame of the clip, the clip's end.
        SampleRange {
            start: 0,
            end: 16_000,
        },
        SampleRange {
            start: 1_600,
            end: 9_600,
        },
        SampleRange {
            start: 16_000,
            end: 24_000,
        },
        SampleRange {
            start: (n - 20_000) / 160 * 160,
            end: n,
        },
        // Shorter than one 60 ms frame, on the grid: a row of NaN.
        SampleRange {
            start: 3_200,
            end: 4_000,
        },
        // Past the clip's end.
        SampleRange {
            start: n - 3_200,
            end: n + 10_000,
        },
    ]);
    out
}

fn bits(rows: &[Vec<f64>]) -> Vec<Vec<u64>> {
    rows.iter()
        .map(|r| r.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[test]
fn shared_frame_analysis_equals_the_fresh_analysis_bit_for_bit() {
    for file in ["lj.wav", "sonnet.wav", "hifitts_b.wav", "noise.wav"] {
        let x = clip(file);
        let segs = segments(x.len());
        assert!(segs.iter().filter(|s| s.start % 160 == 0).count() >= 3);
        for set in [FeatureSet::Egemaps, FeatureSet::Gemaps] {
            let ex = Extractor::new(set);
            let shared = ex.extract_segments(&x, &segs);
            let fresh = ex.extract_segments_fresh(&x, &segs);
            // The same over the whole clip's frames, as the pipeline computes them.
            let frames = ex.clip_frames(&x);
            let whole = ex.extract_segments_with(&frames, &x, &segs);
            assert_eq!(
                bits(&whole),
                bits(&fresh),
                "{file} {set:?} whole-clip frames"
            );
            assert_eq!(shared.len(), segs.len());
            for (i, (a, b)) in bits(&shared).iter().zip(&bits(&fresh)).enumerate() {
                assert_eq!(a, b, "{file} {set:?} segment {i} {:?}", segs[i]);
            }
            // Some rows are real features, not all NaN.
            assert!(shared.iter().any(|r| r.iter().all(|v| v.is_finite())));
        }
    }
}

#[test]
fn on_frame_grid_moves_the_start_to_the_nearest_10_ms() {
    let r = |start, end| SampleRange { start, end };
    assert_eq!(r(4_639, 9_000).on_frame_grid(), r(4_640, 9_000));
    assert_eq!(r(4_719, 9_000).on_frame_grid(), r(4_640, 9_000));
    assert_eq!(r(4_720, 9_000).on_frame_grid(), r(4_800, 9_000));
    assert_eq!(r(0, 10).on_frame_grid(), r(0, 10));
    // Never past the end.
    assert_eq!(r(150, 155).on_frame_grid(), r(155, 155));
}

#[test]
fn frames_of_another_clip_are_not_used() {
    // Frames of a different (shorter) clip: every segment falls back to the fresh analysis.
    let x = clip("lj.wav");
    let ex = Extractor::new(FeatureSet::Egemaps);
    let other = ex.clip_frames(&x[..20_000]);
    let segs = [SampleRange {
        start: 8_000,
        end: 40_000,
    }];
    assert_eq!(
        bits(&ex.extract_segments_with(&other, &x, &segs)),
        bits(&ex.extract_segments_fresh(&x, &segs))
    );
}
