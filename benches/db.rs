//! Gesture-database benchmarks: building and opening tables of 23,700 and 1,000,000 strokes
//! (synthetic parameters; the Bandai skeleton of the committed fixture), and reading one
//! stroke's motion. Before the timings it prints, once, the resident memory of a process that
//! opens the 1,000,000-stroke table through mmap and then touches one column, to show that
//! opening maps without reading.
//!
//! Run: `cargo bench --bench db`.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use expressgesture::db::{GestureDb, Metadata, SourceInfo, StrokeRow, TableBuilder, open_mmap};
use expressgesture::motion::layout::to_output_layout;
use expressgesture::motion::{BodySpace, JointMap, Motion, bvh};
use expressgesture::params::Parameter;
use expressgesture::segment::Hand;

fn skeleton_motion() -> Motion {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/motion/bandai_byebye_active_cut.bvh");
    to_output_layout(&bvh::parse(&std::fs::read(p).unwrap()).unwrap()).unwrap()
}

/// A table of `n` strokes with `frames` stored motion frames each (0 = no motion).
fn synthetic(n: usize, frames: usize, motion: &Motion) -> Vec<u8> {
    let roles = JointMap::default().resolve(motion.skeleton()).unwrap();
    let space = BodySpace::resolve(motion, None, None).unwrap();
    let mut meta = Metadata::new(motion.skeleton().clone(), 30.0, space, roles);
    meta.sources = vec![SourceInfo {
        path: "synthetic.bvh".into(),
        frames: 1_000_000,
        sha256: "sha256:0".into(),
        license: "synthetic".into(),
    }];
    meta.speakers = vec!["synthetic".into()];
    meta.v_max_m_s = 2.0;
    let ch = motion.skeleton().channel_count();
    let mut b = TableBuilder::new(meta);
    b.reserve(n, n * frames * ch);
    let frame: Vec<f32> = motion.frame(0).iter().map(|&v| v as f32).collect();
    let mut clip = Vec::with_capacity(frames * ch);
    for _ in 0..frames {
        clip.extend_from_slice(&frame);
    }
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        // xorshift64*: deterministic, no RNG dependency.
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..n {
        let len = if frames > 0 {
            frames as u32
        } else {
            5 + (i % 40) as u32
        };
        let row = StrokeRow {
            source: 0,
            speaker: 0,
            label: expressgesture::db::NO_LABEL,
            hand: if i % 2 == 0 { Hand::Left } else { Hand::Right },
            start_frame: (i as u32) % 900_000,
            end_frame: (i as u32) % 900_000 + len - 1,
            duration_s: (len - 1) as f32 / 30.0,
            raw: [
                next() * 2.0,
                next() * 20.0,
                next(),
                next() * 120.0,
                f64::NAN,
            ],
            wrists: [[next() as f32; 3]; 4],
            context: [0, 0],
        };
        b.push(row, &clip).unwrap();
    }
    b.finish()
}

/// (RssAnon, RssFile) of this process in KiB: heap versus mapped file pages.
fn rss_kib() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            .unwrap_or(0)
    };
    (field("RssAnon:"), field("RssFile:"))
}

/// Drops `path`'s pages from the page cache (coreutils `dd iflag=nocache count=0`, i.e.
/// `posix_fadvise(DONTNEED)` over the whole file). False if that could not be run.
fn drop_from_page_cache(path: &std::path::Path) -> bool {
    std::process::Command::new("dd")
        .arg(format!("if={}", path.display()))
        .args(["iflag=nocache", "count=0", "status=none"])
        .status()
        .is_ok_and(|s| s.success())
}

fn benches(c: &mut Criterion) {
    let motion = skeleton_motion();
    let dir = tempfile::tempdir().unwrap();
    let small_path = dir.path().join("small.egdb");
    let big_path = dir.path().join("big.egdb");
    let small = synthetic(23_700, 8, &motion);
    std::fs::write(&small_path, &small).unwrap();
    {
        let big = synthetic(1_000_000, 0, &motion);
        std::fs::write(&big_path, &big).unwrap();
        eprintln!(
            "table sizes: 23,700 strokes × 8 frames = {} bytes; 1,000,000 strokes, no motion = {} bytes",
            small.len(),
            big.len()
        );
    }

    // Resident memory around an mmap open of the big table (the bytes above were dropped).
    let (anon0, file0) = rss_kib();
    let t = Instant::now();
    let db = open_mmap(&big_path).unwrap();
    let open_time = t.elapsed();
    let (anon1, file1) = rss_kib();
    black_box(db.gesture(123_456).unwrap());
    let (anon2, file2) = rss_kib();
    let s: f32 = db.raw(Parameter::Velocity).iter().sum();
    black_box(s);
    let (anon3, file3) = rss_kib();
    eprintln!(
        "1,000,000 strokes: first open {open_time:?}; resident memory growth (heap / mapped file, KiB): \
         after open +{} / +{}, after one gesture entry +{} / +{}, after summing one 4 MB column +{} / +{}",
        anon1.saturating_sub(anon0),
        file1.saturating_sub(file0),
        anon2.saturating_sub(anon0),
        file2.saturating_sub(file0),
        anon3.saturating_sub(anon0),
        file3.saturating_sub(file0),
    );
    drop(db);

    let mut g = c.benchmark_group("db");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(5));
    g.bench_function("build 23,700 strokes (8 motion frames each)", |b| {
        b.iter(|| black_box(synthetic(23_700, 8, &motion)).len())
    });
    g.bench_function("build 1,000,000 strokes (no motion)", |b| {
        b.iter(|| black_box(synthetic(1_000_000, 0, &motion)).len())
    });
    g.bench_function("open 23,700 strokes (mmap)", |b| {
        b.iter(|| black_box(open_mmap(&small_path).unwrap()).len())
    });
    g.bench_function("open 1,000,000 strokes (mmap)", |b| {
        b.iter(|| black_box(open_mmap(&big_path).unwrap()).len())
    });
    // Cold: the file's pages are dropped from the page cache before every open (outside the
    // timed region), so the open pays for its disk reads. The spread matters as much as the
    // median (a service restart opens once), so 50 single cold opens are reported first.
    if drop_from_page_cache(&big_path) {
        let mut times: Vec<Duration> = (0..50)
            .map(|_| {
                drop_from_page_cache(&big_path);
                let t = Instant::now();
                black_box(open_mmap(&big_path).unwrap().len());
                t.elapsed()
            })
            .collect();
        times.sort();
        eprintln!(
            "1,000,000 strokes, 50 cold opens: min {:?}, median {:?}, 90th {:?}, max {:?}",
            times[0], times[25], times[45], times[49]
        );
        g.bench_function("open 1,000,000 strokes (mmap, cold page cache)", |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    drop_from_page_cache(&big_path);
                    let t = Instant::now();
                    black_box(open_mmap(&big_path).unwrap().len());
                    total += t.elapsed();
                }
                total
            })
        });
    } else {
        eprintln!("skipped: cold open (cannot drop the file from the page cache with dd)");
    }
    g.bench_function("verify 23,700 strokes", |b| {
        let db = GestureDb::open(small.clone()).unwrap();
        b.iter(|| db.verify().unwrap())
    });
    let db = open_mmap(&small_path).unwrap();
    g.bench_function("read one stroke's motion (23,700-stroke table)", |b| {
        let mut id = 0;
        b.iter(|| {
            id = (id + 7919) % db.len();
            let m = db.stroke_motion(id).unwrap();
            black_box(m.values.iter().sum::<f32>())
        })
    });
    g.finish();
}

criterion_group!(db_benches, benches);
criterion_main!(db_benches);
