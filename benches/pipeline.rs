//! Matching and the whole pipeline: one rank query on tables of 23,700 and 1,000,000 strokes
//! (synthetic parameters; also with a speaker filter on 23,700), and `Engine::run` on 60 s and
//! 300 s of speech with the default database and model. Run with `cargo bench --bench pipeline`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use expressgesture::audio::{DecodeLimits, decode_file};
use expressgesture::matching::{MatchMode, Matcher, Query, RankIndex, StrokeColumns};
use expressgesture::pipeline::{Engine, GenerateRequest};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Table {
    normalized: [Vec<f32>; 5],
    duration_s: Vec<f32>,
    speaker: Vec<u32>,
    label: Vec<u32>,
}

fn table(n: usize) -> Table {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    Table {
        normalized: std::array::from_fn(|p| {
            (0..n)
                .map(|_| {
                    if p == 4 {
                        f32::NAN
                    } else {
                        rng.random::<f32>()
                    }
                })
                .collect()
        }),
        duration_s: (0..n).map(|_| 0.3 + 1.2 * rng.random::<f32>()).collect(),
        speaker: vec![0; n],
        label: (0..n).map(|g| (g % 6) as u32).collect(),
    }
}

fn query(c: &mut Criterion) {
    let mut group = c.benchmark_group("rank_query");
    // The speaker filter (every stroke is speaker 0, so the result is the same) and the label
    // filter (two of the six labels, a third of the strokes, as `labels=beat,palm_up`) count
    // and score the index's per-speaker and per-label parts.
    let cases: [(usize, Option<u32>, Option<Vec<bool>>); 4] = [
        (23_700, None, None),
        (1_000_000, None, None),
        (23_700, Some(0), None),
        (
            23_700,
            None,
            Some(vec![true, true, false, false, false, false]),
        ),
    ];
    for (n, speaker, label_filter) in cases {
        let t = table(n);
        let columns = StrokeColumns {
            normalized: std::array::from_fn(|p| t.normalized[p].as_slice()),
            duration_s: &t.duration_s,
            speaker: &t.speaker,
            label: &t.label,
        };
        let used = vec![false; n];
        let index = RankIndex::new(&columns);
        let mut matcher = Matcher::new(n);
        let mut out = Vec::new();
        let mut k = 0u32;
        let name = match (speaker, &label_filter) {
            (Some(_), _) => format!("{n}_strokes_speaker_filter"),
            (None, Some(_)) => format!("{n}_strokes_label_filter"),
            (None, None) => format!("{n}_strokes"),
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let q = (k % 97) as f64 / 97.0;
                let query = Query {
                    target: [q, 1.0 - q, 0.5, q * 0.5, 0.5],
                    max_duration_s: 1.2,
                    speaker,
                    labels: label_filter.as_deref(),
                    used: &used,
                    no_repeat: false,
                    mode: MatchMode::Rank,
                };
                matcher.candidates(&columns, &index, &query, &mut out);
                black_box(out.len())
            })
        });
    }
    group.finish();
}

fn generate(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let engine = Engine::load(root.join("db/default.egdb"), root.join("models/prior.json"))
        .expect("the default database and model load");
    let mut group = c.benchmark_group("generate");
    group.sample_size(10);
    for seconds in [60, 300] {
        let path = root.join(format!(
            "../shared/reference/samples/speech_{seconds}s_16k.wav"
        ));
        if !path.exists() {
            eprintln!(
                "skipped generate/{seconds}s: {} not present",
                path.display()
            );
            continue;
        }
        let clip = decode_file(&path, &DecodeLimits::default()).expect("sample decodes");
        let request = GenerateRequest::default();
        group.bench_function(format!("{seconds}s"), |b| {
            b.iter(|| black_box(engine.run(&clip, &request).expect("runs").1.frames()))
        });
    }
    group.finish();
}

criterion_group!(benches, query, generate);
criterion_main!(benches);
