//! GeMAPS / eGeMAPS extraction speed: 40 windows of 1.5 s tiling 60 s of speech, overlapping
//! windows as the pipeline's slots have them (fresh per window vs the shared frame analysis), and
//! one whole 300 s file. The audio comes from
//! `shared/reference/samples/` next to the repository; without it the benchmarks are skipped.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use expressgesture::audio::{DecodeLimits, decode_file};
use expressgesture::gemaps::{Extractor, FeatureSet, SampleRange};

fn samples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/samples")
}

fn load(name: &str) -> Option<Vec<f32>> {
    let path = samples_dir().join(name);
    if !path.exists() {
        return None;
    }
    Some(
        decode_file(&path, &DecodeLimits::default())
            .expect("sample decodes")
            .samples()
            .to_vec(),
    )
}

fn segments(name: &str) -> Option<Vec<SampleRange>> {
    let text = std::fs::read_to_string(samples_dir().join(name)).ok()?;
    Some(
        text.lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: Vec<f64> = l
                    .split(',')
                    .map(|x| x.trim().parse().expect("number"))
                    .collect();
                SampleRange::from_seconds(v[0], v[1]).expect("valid segment")
            })
            .collect(),
    )
}

fn bench_gemaps(c: &mut Criterion) {
    let (Some(clip60), Some(windows), Some(clip300)) = (
        load("speech_60s_16k.wav"),
        segments("segments40_60s.csv"),
        load("speech_300s_16k.wav"),
    ) else {
        eprintln!("skipped: ../shared/reference/samples not present");
        return;
    };
    let mut group = c.benchmark_group("gemaps");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    for set in [FeatureSet::Egemaps, FeatureSet::Gemaps] {
        let ex = Extractor::new(set);
        group.bench_function(
            format!("{}/40 windows of 1.5 s (60 s)", set.opensmile_name()),
            |b| b.iter(|| black_box(ex.extract_segments(black_box(&clip60), &windows))),
        );
        // The pipeline's case: overlapping windows (2.4 s at a 1.2 s stride, so every frame is
        // in two windows), analysed on their own or sharing the clip's frames.
        let overlapping: Vec<SampleRange> = (0..49)
            .map(|k| SampleRange {
                start: k * 19_200,
                end: (k * 19_200 + 38_400).min(clip60.len()),
            })
            .collect();
        group.bench_function(
            format!(
                "{}/49 overlapping windows of 2.4 s, fresh",
                set.opensmile_name()
            ),
            |b| b.iter(|| black_box(ex.extract_segments_fresh(black_box(&clip60), &overlapping))),
        );
        group.bench_function(
            format!(
                "{}/49 overlapping windows of 2.4 s, shared",
                set.opensmile_name()
            ),
            |b| {
                b.iter(|| {
                    let frames = ex.clip_frames(black_box(&clip60));
                    black_box(ex.extract_segments_with(&frames, &clip60, &overlapping))
                })
            },
        );
        group.bench_function(format!("{}/whole 300 s file", set.opensmile_name()), |b| {
            b.iter(|| black_box(ex.extract(black_box(&clip300))))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_gemaps);
criterion_main!(benches);
