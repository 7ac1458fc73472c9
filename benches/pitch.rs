//! Decode + pitch ("To Pitch (ac)", Praat defaults) on 60 s and 300 s of 16 kHz speech.
//!
//! Input: `../shared/reference/samples/speech_{60,300}s_16k.wav` when present; otherwise the
//! committed fixture `tests/fixtures/pitch/glitteringplain_11_morris_0037.wav` tiled to the same
//! length (printed, so the numbers are never mistaken for the shared files').

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use expressgesture::audio::{DecodeLimits, decode};
use expressgesture::pitch::{PitchSettings, PitchTracker};

/// WAV bytes of `seconds` of speech, and where they came from.
fn speech_wav(seconds: u32) -> (Vec<u8>, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shared = root.join(format!(
        "../shared/reference/samples/speech_{seconds}s_16k.wav"
    ));
    if let Ok(bytes) = std::fs::read(&shared) {
        return (bytes, shared.display().to_string());
    }
    let fixture = root.join("tests/fixtures/pitch/glitteringplain_11_morris_0037.wav");
    let mut reader = hound::WavReader::open(&fixture).expect("committed fixture");
    let spec = reader.spec();
    let clip: Vec<i16> = reader
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .collect();
    let wanted = seconds as usize * spec.sample_rate as usize;
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut writer = hound::WavWriter::new(&mut out, spec).expect("in-memory WAV");
        for &s in clip.iter().cycle().take(wanted) {
            writer.write_sample(s).expect("in-memory WAV");
        }
        writer.finalize().expect("in-memory WAV");
    }
    (
        out.into_inner(),
        format!(
            "{} tiled to {seconds} s (shared sample not present)",
            fixture.display()
        ),
    )
}

fn bench_pitch(c: &mut Criterion) {
    let tracker = PitchTracker::new(16_000, PitchSettings::default()).expect("default settings");
    let limits = DecodeLimits::default();
    let mut group = c.benchmark_group("pitch");
    group.sample_size(10);
    for seconds in [60, 300] {
        let (wav, source) = speech_wav(seconds);
        println!("pitch bench input {seconds} s: {source}");
        group.bench_function(format!("decode+track/{seconds}s"), |b| {
            b.iter(|| {
                let clip = decode(black_box(&wav), &limits).expect("speech WAV");
                tracker.track(clip.samples())
            })
        });
        let clip = decode(&wav, &limits).expect("speech WAV");
        group.bench_function(format!("track/{seconds}s"), |b| {
            b.iter(|| tracker.track(black_box(clip.samples())))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_pitch);
criterion_main!(benches);
