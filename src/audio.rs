//! Audio decoding: WAV, FLAC, MP3 or Ogg Vorbis bytes → [`Clip`], mono at [`ANALYSIS_RATE_HZ`].
//!
//! The format is recognised by its magic bytes ([`sniff`]), never by a file name or media type.
//! WAV is read by hound (integer PCM straight from the data chunk); the compressed formats by
//! symphonia ([`compressed`]).
//!
//! Every analysis stage (pitch, features) is specified at 16 kHz
//! (`shared/docs/audio-features-spec.md`), so decoding ends in one canonical form: channels
//! averaged to mono, samples as `f32` in [-1, 1] (integer PCM divided by 2^(bits−1), as Praat
//! reads it), resampled with rubato's band-limited FFT resampler when the file is at another rate.
//!
//! Input is untrusted: every way a byte string can fail to be usable audio is an [`AudioError`]
//! that says what was found, and no byte string makes this module panic.

use std::io::Cursor;

mod compressed;
pub mod sniff;

use compressed::Decoded;
use sniff::Sniffed;

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Resampler, WindowFunction};

/// The rate every analysis stage works at.
pub const ANALYSIS_RATE_HZ: u32 = 16_000;

/// The lowest source rate accepted: below it, speech loses the band the features describe.
pub const MIN_SOURCE_RATE_HZ: u32 = 8_000;

/// The highest source rate accepted (the top of professional audio). The resampler's plan grows
/// with the rate (for rates sharing few factors with 16 kHz, with the rate itself), so an
/// unbounded header value could make a tiny file ask for gigabytes.
pub const MAX_SOURCE_RATE_HZ: u32 = 384_000;

/// The largest sample magnitude accepted (full scale is 1): 60 dB above full scale. Float WAV
/// can hold larger values, but they are not recorded sound, and near the float range they
/// overflow the resampler's FFT.
pub const MAX_SAMPLE_MAGNITUDE: f32 = 1000.0;

/// The shortest clip accepted, in seconds.
pub const MIN_DURATION_S: f64 = 0.1;

/// Limits applied while decoding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodeLimits {
    /// Clips longer than this are refused before their samples are decoded.
    pub max_duration_s: f64,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self {
            max_duration_s: 600.0,
        }
    }
}

/// Decoded mono audio at [`ANALYSIS_RATE_HZ`], with a note of what the source was.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    samples: Vec<f32>,
    source_rate_hz: u32,
    source_channels: u16,
}

impl Clip {
    /// A clip from mono samples already at [`ANALYSIS_RATE_HZ`] (synthetic signals, tests).
    pub fn from_analysis_samples(samples: Vec<f32>) -> Self {
        Self {
            samples,
            source_rate_hz: ANALYSIS_RATE_HZ,
            source_channels: 1,
        }
    }

    /// The mono samples at [`ANALYSIS_RATE_HZ`].
    pub fn samples(&self) -> &[f32] {
        &self.samples
    }

    /// Always [`ANALYSIS_RATE_HZ`].
    pub fn sample_rate_hz(&self) -> u32 {
        ANALYSIS_RATE_HZ
    }

    /// The rate of the file the clip was decoded from.
    pub fn source_rate_hz(&self) -> u32 {
        self.source_rate_hz
    }

    /// The channel count of the file the clip was decoded from.
    pub fn source_channels(&self) -> u16 {
        self.source_channels
    }

    /// Duration in seconds (samples / 16 kHz).
    pub fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / f64::from(ANALYSIS_RATE_HZ)
    }
}

/// Why a byte string is not usable audio.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum AudioError {
    /// The file could not be read at all.
    #[error("cannot read the file: {0}")]
    Unreadable(String),
    /// The bytes are in no format recognised.
    #[error("not a supported audio file: {found}; send WAV, FLAC, MP3 or Ogg Vorbis")]
    NotAudio {
        /// What the bytes start with.
        found: String,
    },
    /// A format that is recognised but not decoded (Ogg Opus, AAC, WebM …).
    #[error("{0} is not supported; send WAV, FLAC, MP3 or Ogg Vorbis")]
    UnsupportedFormat(&'static str),
    /// The bytes start as a RIFF/WAVE file, but its header is malformed.
    #[error("not a WAV file: {0}")]
    NotWav(String),
    /// A WAV file in an encoding this service does not decode.
    #[error("unsupported WAV encoding: {0}")]
    UnsupportedEncoding(String),
    /// The data chunk ends before the samples it declares.
    #[error("truncated WAV: the data chunk ends after {decoded} of {declared} samples")]
    Truncated {
        /// Samples (per channel times channels) the header declares.
        declared: u64,
        /// Samples actually present.
        decoded: u64,
    },
    /// A compressed stream ends before the length its header declares, or (Ogg) without its
    /// end-of-stream page.
    #[error(
        "{format} stream truncated at {decoded_s:.3} s {}",
        match declared_s {
            Some(declared) => format!("of the {declared:.3} s its header declares"),
            None => "(it ends without its end-of-stream page)".to_owned(),
        }
    )]
    StreamTruncated {
        /// The format's name.
        format: &'static str,
        /// Audio decoded before the stream ended.
        decoded_s: f64,
        /// The length the stream's header declares, when it declares one.
        declared_s: Option<f64>,
    },
    /// A compressed stream the decoder rejects partway (or at its start).
    #[error("corrupt {format} stream at {at_s:.3} s: {message}")]
    CorruptStream {
        /// The format's name.
        format: &'static str,
        /// Where decoding stopped.
        at_s: f64,
        /// What the decoder said.
        message: String,
    },
    /// A valid header with no samples.
    #[error("the audio file holds no samples")]
    NoSamples,
    /// Fewer samples than [`MIN_DURATION_S`].
    #[error("audio is {duration_s:.3} s long; at least {MIN_DURATION_S} s is needed")]
    TooShort {
        /// The clip's duration.
        duration_s: f64,
    },
    /// A float sample that is NaN, infinite or beyond [`MAX_SAMPLE_MAGNITUDE`].
    #[error(
        "sample {index} (at {time_s:.3} s) is {}; samples must be finite and at most \
         {MAX_SAMPLE_MAGNITUDE} in magnitude (full scale is 1)",
        crate::readable_number(f64::from(*.value))
    )]
    InvalidSamples {
        /// Index of the first bad sample frame.
        index: u64,
        /// Its time in seconds.
        time_s: f64,
        /// The value found.
        value: f32,
    },
    /// The source rate is below [`MIN_SOURCE_RATE_HZ`].
    #[error("sample rate {rate_hz} Hz is too low; at least {MIN_SOURCE_RATE_HZ} Hz is needed")]
    SampleRateTooLow {
        /// The file's rate.
        rate_hz: u32,
    },
    /// The clip is longer than [`DecodeLimits::max_duration_s`].
    #[error("audio is {duration_s:.1} s long; the limit is {limit_s} s")]
    TooLong {
        /// The clip's declared duration.
        duration_s: f64,
        /// The limit in force.
        limit_s: f64,
    },
}

/// Decodes an audio file held in memory (WAV, FLAC, MP3 or Ogg Vorbis, recognised by content)
/// to a mono [`Clip`] at [`ANALYSIS_RATE_HZ`].
///
/// # Errors
/// [`AudioError`] for anything that is not a decodable, finite, long-enough clip within `limits`.
pub fn decode(bytes: &[u8], limits: &DecodeLimits) -> Result<Clip, AudioError> {
    let decoded = match sniff::sniff(bytes) {
        Sniffed::Wav => decode_wav(bytes, limits)?,
        format @ (Sniffed::Flac | Sniffed::Mp3 | Sniffed::OggVorbis | Sniffed::OggFlac) => {
            compressed::decode(bytes, format, limits)?
        }
        Sniffed::Unsupported(name) => return Err(AudioError::UnsupportedFormat(name)),
        Sniffed::Unknown => {
            return Err(AudioError::NotAudio {
                found: describe_start(bytes),
            });
        }
    };
    let Decoded {
        mono,
        rate_hz,
        channels,
    } = decoded;
    if let Some((index, &value)) = mono
        .iter()
        .enumerate()
        .find(|(_, s)| !s.is_finite() || s.abs() > MAX_SAMPLE_MAGNITUDE)
    {
        return Err(AudioError::InvalidSamples {
            index: index as u64,
            time_s: index as f64 / f64::from(rate_hz),
            value,
        });
    }
    let duration_s = mono.len() as f64 / f64::from(rate_hz);
    if duration_s < MIN_DURATION_S {
        return Err(AudioError::TooShort { duration_s });
    }
    let samples = resample_to_analysis_rate(mono, rate_hz);
    Ok(Clip {
        samples,
        source_rate_hz: rate_hz,
        source_channels: channels,
    })
}

/// Refuses a source rate outside [`MIN_SOURCE_RATE_HZ`]..=[`MAX_SOURCE_RATE_HZ`].
fn check_source_rate(rate_hz: u32) -> Result<(), AudioError> {
    if rate_hz < MIN_SOURCE_RATE_HZ {
        return Err(AudioError::SampleRateTooLow { rate_hz });
    }
    if rate_hz > MAX_SOURCE_RATE_HZ {
        return Err(AudioError::UnsupportedEncoding(format!(
            "sample rate {rate_hz} Hz; at most {MAX_SOURCE_RATE_HZ} Hz is supported"
        )));
    }
    Ok(())
}

/// The first bytes of an unrecognised input, for the refusal.
fn describe_start(bytes: &[u8]) -> String {
    if bytes.is_empty() {
        return "the input is empty".to_owned();
    }
    let head = &bytes[..bytes.len().min(8)];
    let hex: Vec<String> = head.iter().map(|b| format!("{b:02x}")).collect();
    let text: String = head
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                char::from(b)
            } else {
                '.'
            }
        })
        .collect();
    format!("it starts with bytes {} ({text:?})", hex.join(" "))
}

/// A RIFF/WAVE file → mono at its own rate.
fn decode_wav(bytes: &[u8], limits: &DecodeLimits) -> Result<Decoded, AudioError> {
    let reader = hound::WavReader::new(Cursor::new(bytes)).map_err(|e| header_error(e, bytes))?;
    let spec = reader.spec();
    check_source_rate(spec.sample_rate)?;
    let channels = usize::from(spec.channels);
    let declared = u64::from(reader.len());
    let declared_frames = declared / channels as u64;
    let declared_s = declared_frames as f64 / f64::from(spec.sample_rate);
    if declared_s > limits.max_duration_s {
        return Err(AudioError::TooLong {
            duration_s: declared_s,
            limit_s: limits.max_duration_s,
        });
    }
    if declared == 0 {
        return Err(AudioError::NoSamples);
    }

    let mono = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, 16) if wav_format(bytes) == Some((0x0001, 16)) => {
            // The common case, read straight from the data chunk: hound has parsed the header
            // and left its cursor at the first sample.
            let data_start = reader.into_inner().position() as usize;
            pcm16_to_mono(
                bytes.get(data_start..).unwrap_or_default(),
                channels,
                declared,
            )?
        }
        (hound::SampleFormat::Float, 32) => {
            mix_to_mono(reader.into_samples::<f32>(), channels, declared, |s| s)?
        }
        (hound::SampleFormat::Float, bits) => {
            return Err(AudioError::UnsupportedEncoding(format!(
                "{bits}-bit float; use 32-bit float or integer PCM"
            )));
        }
        (hound::SampleFormat::Int, bits @ 1..=32) => {
            let scale = 1.0 / (1u64 << (bits - 1)) as f64;
            mix_to_mono(reader.into_samples::<i32>(), channels, declared, |s| {
                (f64::from(s) * scale) as f32
            })?
        }
        (hound::SampleFormat::Int, bits) => {
            return Err(AudioError::UnsupportedEncoding(format!(
                "{bits}-bit integer PCM"
            )));
        }
    };
    Ok(Decoded {
        mono,
        rate_hz: spec.sample_rate,
        channels: spec.channels,
    })
}

/// Reads a file and [`decode`]s it.
///
/// # Errors
/// [`AudioError::Unreadable`] when the file cannot be read, else as [`decode`].
pub fn decode_file(path: &std::path::Path, limits: &DecodeLimits) -> Result<Clip, AudioError> {
    let bytes = std::fs::read(path).map_err(|e| AudioError::Unreadable(e.to_string()))?;
    decode(&bytes, limits)
}

/// Averages interleaved channels into one, refusing a data chunk that ends early.
fn mix_to_mono<S, I>(
    samples: I,
    channels: usize,
    declared: u64,
    to_f32: impl Fn(S) -> f32,
) -> Result<Vec<f32>, AudioError>
where
    I: Iterator<Item = hound::Result<S>>,
{
    let frames = declared as usize / channels;
    // `declared` is bounded by the input's length (hound checks the data chunk against it only
    // loosely), so cap the reservation rather than trusting the header.
    let mut mono = Vec::with_capacity(frames.min(1 << 24));
    let mut acc = 0.0f64;
    let mut in_frame = 0usize;
    let mut decoded = 0u64;
    let inv_channels = 1.0 / channels as f64;
    for sample in samples {
        let sample = sample.map_err(|_| AudioError::Truncated { declared, decoded })?;
        decoded += 1;
        acc += f64::from(to_f32(sample));
        in_frame += 1;
        if in_frame == channels {
            mono.push((acc * inv_channels) as f32);
            acc = 0.0;
            in_frame = 0;
        }
    }
    if decoded < declared {
        return Err(AudioError::Truncated { declared, decoded });
    }
    Ok(mono)
}

/// 16-bit little-endian PCM → mono, refusing a data chunk that ends early.
fn pcm16_to_mono(data: &[u8], channels: usize, declared: u64) -> Result<Vec<f32>, AudioError> {
    let available = (data.len() / 2) as u64;
    if available < declared {
        return Err(AudioError::Truncated {
            declared,
            decoded: available,
        });
    }
    let samples = &data[..declared as usize * 2];
    if channels == 1 {
        // The common case, kept to a plain map so that it vectorises.
        return Ok(samples
            .chunks_exact(2)
            .map(|b| f32::from(i16::from_le_bytes([b[0], b[1]])) * (1.0 / 32768.0))
            .collect());
    }
    let scale = 1.0 / (32768.0 * channels as f64);
    Ok(samples
        .chunks_exact(2 * channels)
        .map(|frame| {
            let sum: i32 = frame
                .chunks_exact(2)
                .map(|b| i32::from(i16::from_le_bytes([b[0], b[1]])))
                .sum();
            (f64::from(sum) * scale) as f32
        })
        .collect())
}

/// Resamples to [`ANALYSIS_RATE_HZ`] with rubato's FFT resampler (delay compensated, so sample
/// k of the output is at time k / 16 kHz like the input's).
fn resample_to_analysis_rate(mono: Vec<f32>, rate_hz: u32) -> Vec<f32> {
    if rate_hz == ANALYSIS_RATE_HZ {
        return mono;
    }
    let n_in = mono.len();
    // Four FFT blocks per chunk of at least 1024 frames (rubato's default); above 48 kHz the
    // chunk grows with the rate, so that a block keeps its length in output samples and the
    // anti-aliasing filter its flat pass band (with 256-frame blocks, 384 kHz lost 1.7 % at
    // 440 Hz).
    let chunk = 1024 * (rate_hz as usize).div_ceil(48_000);
    let mut resampler = Fft::<f32>::new_custom(
        rate_hz as usize,
        ANALYSIS_RATE_HZ as usize,
        chunk,
        4,
        1,
        WindowFunction::BlackmanHarris2,
        FixedSync::Input,
    )
    .expect("rates were validated as non-zero and the chunk size is fixed");
    let n_out_needed = resampler.process_all_needed_output_len(n_in);
    let mut out = vec![0.0f32; n_out_needed];
    let input = InterleavedSlice::new(&mono, 1, n_in).expect("one channel of n_in frames");
    let mut output =
        InterleavedSlice::new_mut(&mut out, 1, n_out_needed).expect("buffer sized by rubato");
    let (_, n_out) = resampler
        .process_all_into_buffer(&input, &mut output, n_in, None)
        .expect("buffers are sized as rubato asks");
    out.truncate(n_out);
    out
}

/// Turns hound's header error into one that says what was found.
fn header_error(error: hound::Error, bytes: &[u8]) -> AudioError {
    match error {
        hound::Error::Unsupported => AudioError::UnsupportedEncoding(match wav_format(bytes) {
            Some((tag, _)) => format!(
                "format tag 0x{tag:04x} ({}); use integer PCM or 32-bit float",
                format_tag_name(tag)
            ),
            None => "an encoding other than PCM or 32-bit float".to_owned(),
        }),
        hound::Error::FormatError(_) if matches!(wav_format(bytes), Some((0x0003, bits)) if bits != 32) =>
        {
            let bits = wav_format(bytes).map_or(0, |(_, bits)| bits);
            AudioError::UnsupportedEncoding(format!(
                "{bits}-bit float; use 32-bit float or integer PCM"
            ))
        }
        hound::Error::FormatError(what) => AudioError::NotWav(what.to_owned()),
        hound::Error::IoError(_) => {
            AudioError::NotWav("the file ends inside the RIFF/WAVE header".to_owned())
        }
        other => AudioError::NotWav(other.to_string()),
    }
}

/// The `fmt ` chunk's format tag and bits per sample, found by walking the RIFF chunks (only to
/// explain a refusal).
fn wav_format(bytes: &[u8]) -> Option<(u16, u16)> {
    if bytes.get(0..4)? != b"RIFF" || bytes.get(8..12)? != b"WAVE" {
        return None;
    }
    let mut at = 12usize;
    while let Some(header) = bytes.get(at..at.checked_add(8)?) {
        let len = u32::from_le_bytes(header[4..8].try_into().ok()?) as usize;
        if &header[0..4] == b"fmt " {
            let fmt = bytes.get(at + 8..at + 24)?;
            let tag = u16::from_le_bytes([fmt[0], fmt[1]]);
            let bits = u16::from_le_bytes([fmt[14], fmt[15]]);
            return Some((tag, bits));
        }
        at = at.checked_add(8)?.checked_add(len)?.checked_add(len & 1)?;
    }
    None
}

fn format_tag_name(tag: u16) -> &'static str {
    match tag {
        0x0002 => "Microsoft ADPCM",
        0x0006 => "A-law",
        0x0007 => "µ-law",
        0x0011 => "IMA ADPCM",
        0x0055 => "MP3",
        0xfffe => "WAVE_FORMAT_EXTENSIBLE with an unsupported subformat",
        _ => "not PCM",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wav_bytes(
        spec: hound::WavSpec,
        write: impl FnOnce(&mut hound::WavWriter<&mut Cursor<Vec<u8>>>),
    ) -> Vec<u8> {
        let mut cursor = Cursor::new(Vec::new());
        {
            let mut writer = hound::WavWriter::new(&mut cursor, spec).unwrap();
            write(&mut writer);
            writer.finalize().unwrap();
        }
        cursor.into_inner()
    }

    fn int_spec(rate: u32, channels: u16, bits: u16) -> hound::WavSpec {
        hound::WavSpec {
            channels,
            sample_rate: rate,
            bits_per_sample: bits,
            sample_format: hound::SampleFormat::Int,
        }
    }

    fn sine(rate: u32, freq: f64, seconds: f64, amplitude: f64) -> Vec<f64> {
        let n = (f64::from(rate) * seconds) as usize;
        (0..n)
            .map(|i| {
                amplitude * (2.0 * std::f64::consts::PI * freq * i as f64 / f64::from(rate)).sin()
            })
            .collect()
    }

    #[test]
    fn sixteen_bit_mono_at_16k_is_passed_through_exactly() {
        let spec = int_spec(16_000, 1, 16);
        let bytes = wav_bytes(spec, |w| {
            for i in 0..3200i32 {
                w.write_sample((i % 200 - 100) as i16).unwrap();
            }
        });
        let clip = decode(&bytes, &DecodeLimits::default()).unwrap();
        assert_eq!(clip.samples().len(), 3200);
        assert_eq!(clip.samples()[0], -100.0 / 32768.0);
        assert_eq!(clip.source_rate_hz(), 16_000);
        assert!((clip.duration_s() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn stereo_channels_are_averaged() {
        let spec = int_spec(16_000, 2, 16);
        let bytes = wav_bytes(spec, |w| {
            for _ in 0..2000 {
                w.write_sample(1000i16).unwrap();
                w.write_sample(3000i16).unwrap();
            }
        });
        let clip = decode(&bytes, &DecodeLimits::default()).unwrap();
        assert_eq!(clip.samples().len(), 2000);
        assert!(clip.samples().iter().all(|&s| s == 2000.0 / 32768.0));
        assert_eq!(clip.source_channels(), 2);
    }

    #[test]
    fn every_integer_width_scales_to_the_same_level() {
        for bits in [8u16, 16, 24, 32] {
            let spec = int_spec(16_000, 1, bits);
            let full = (1i64 << (bits - 1)) as f64;
            let bytes = wav_bytes(spec, |w| {
                for _ in 0..1600 {
                    let v = (0.5 * full) as i32;
                    match bits {
                        8 => w.write_sample(v as i8).unwrap(),
                        16 => w.write_sample(v as i16).unwrap(),
                        _ => w.write_sample(v).unwrap(),
                    }
                }
            });
            let clip = decode(&bytes, &DecodeLimits::default()).unwrap();
            assert!(
                (clip.samples()[10] - 0.5).abs() < 1e-6,
                "{bits}-bit sample decoded as {}",
                clip.samples()[10]
            );
        }
    }

    /// Least-squares fit of `a·sin(ωt) + b·cos(ωt)` over `x[from..to]` at 16 kHz: the amplitude,
    /// the delay in samples, and the RMS of what the sine does not explain.
    fn fit_sine(x: &[f32], freq: f64, from: usize, to: usize) -> (f64, f64, f64) {
        let w = 2.0 * std::f64::consts::PI * freq / 16_000.0;
        let (mut ss, mut sc, mut cc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, &v) in x.iter().enumerate().take(to).skip(from) {
            let (s, c) = (w * i as f64).sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            xs += f64::from(v) * s;
            xc += f64::from(v) * c;
        }
        let det = ss * cc - sc * sc;
        let a = (xs * cc - xc * sc) / det;
        let b = (xc * ss - xs * sc) / det;
        let residual = (from..to)
            .map(|i| {
                let (s, c) = (w * i as f64).sin_cos();
                (f64::from(x[i]) - a * s - b * c).powi(2)
            })
            .sum::<f64>()
            / (to - from) as f64;
        // a·sin(ωt) + b·cos(ωt) = A·sin(ω(t − d)) with d = −atan2(b, a)/ω.
        (a.hypot(b), -b.atan2(a) / w, residual.sqrt())
    }

    #[test]
    fn resampling_keeps_a_sine_frequency_level_and_timing() {
        for rate in [
            8_000u32,
            11_025,
            22_050,
            44_100,
            48_000,
            96_000,
            192_000,
            352_800,
            MAX_SOURCE_RATE_HZ,
        ] {
            let spec = hound::WavSpec {
                channels: 1,
                sample_rate: rate,
                bits_per_sample: 32,
                sample_format: hound::SampleFormat::Float,
            };
            let signal = sine(rate, 440.0, 1.0, 0.5);
            let bytes = wav_bytes(spec, |w| {
                for &s in &signal {
                    w.write_sample(s as f32).unwrap();
                }
            });
            let clip = decode(&bytes, &DecodeLimits::default()).unwrap();
            let n = clip.samples().len();
            assert!((n as i64 - 16_000).abs() <= 1, "{rate} Hz gave {n} samples");
            let (amplitude, delay, residual) = fit_sine(clip.samples(), 440.0, 2000, 14000);
            assert!(
                (amplitude - 0.5).abs() < 1e-3,
                "{rate} Hz: amplitude {amplitude}"
            );
            assert!(delay.abs() < 1.0, "{rate} Hz: delayed by {delay} samples");
            assert!(residual < 1e-3, "{rate} Hz: {residual} RMS not at 440 Hz");
        }
    }

    #[test]
    fn float_samples_far_beyond_full_scale_are_refused() {
        // 3e38 is finite but overflowed the resampler's FFT (a panic, before this check).
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: 44_100,
            bits_per_sample: 32,
            sample_format: hound::SampleFormat::Float,
        };
        // A 150 Hz sine of `amplitude` on both channels.
        let stereo_sine = |amplitude: f64| {
            let signal = sine(44_100, 150.0, 0.5, amplitude);
            wav_bytes(spec, |w| {
                for &s in &signal {
                    w.write_sample(s as f32).unwrap();
                    w.write_sample(s as f32).unwrap();
                }
            })
        };
        match decode(&stereo_sine(3e38), &DecodeLimits::default()) {
            Err(e @ AudioError::InvalidSamples { .. }) => {
                assert!(e.to_string().contains("at most 1000 in magnitude"), "{e}")
            }
            other => panic!("expected InvalidSamples, got {other:?}"),
        }
        // Loud but plausible float audio (20 dB over full scale) still decodes.
        let bytes = stereo_sine(10.0);
        assert!(decode(&bytes, &DecodeLimits::default()).is_ok());
    }

    #[test]
    fn sample_rates_above_the_maximum_are_refused_before_any_work() {
        // A 0.1 s file declaring 30 MHz used to plan a resampler of gigabytes.
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: 30_000_001,
            bits_per_sample: 8,
            sample_format: hound::SampleFormat::Int,
        };
        let bytes = wav_bytes(spec, |w| {
            for i in 0..3_000_001 {
                w.write_sample((i % 200) as i8 - 100).unwrap();
            }
        });
        match decode(&bytes, &DecodeLimits::default()) {
            Err(AudioError::UnsupportedEncoding(m)) => {
                assert!(m.contains("30000001 Hz") && m.contains("384000"), "{m}")
            }
            other => panic!("expected UnsupportedEncoding, got {other:?}"),
        }
    }

    #[test]
    fn float_nan_is_refused_with_its_position() {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: 16_000,
            bits_per_sample: 32,
            sample_format: hound::SampleFormat::Float,
        };
        let bytes = wav_bytes(spec, |w| {
            for i in 0..4000 {
                w.write_sample(if i == 1600 { f32::NAN } else { 0.1 })
                    .unwrap();
            }
        });
        match decode(&bytes, &DecodeLimits::default()) {
            Err(AudioError::InvalidSamples { index, .. }) => assert_eq!(index, 1600),
            other => panic!("expected InvalidSamples, got {other:?}"),
        }
    }

    #[test]
    fn the_error_paths_say_what_was_wrong() {
        let limits = DecodeLimits::default();
        match decode(b"hello", &limits) {
            Err(e @ AudioError::NotAudio { .. }) => {
                assert!(e.to_string().contains("68 65 6c 6c 6f (\"hello\")"), "{e}")
            }
            other => panic!("expected NotAudio, got {other:?}"),
        }
        assert!(matches!(
            decode(b"", &limits),
            Err(AudioError::NotAudio { .. })
        ));
        assert!(matches!(
            decode(b"RIFF\x24\0\0\0WAVEfmt \x10\0", &limits),
            Err(AudioError::NotWav(_))
        ));

        let empty = wav_bytes(int_spec(16_000, 1, 16), |_| {});
        assert_eq!(decode(&empty, &limits), Err(AudioError::NoSamples));

        let short = wav_bytes(int_spec(16_000, 1, 16), |w| {
            for _ in 0..800 {
                w.write_sample(0i16).unwrap();
            }
        });
        assert!(matches!(
            decode(&short, &limits),
            Err(AudioError::TooShort { .. })
        ));

        let low = wav_bytes(int_spec(4_000, 1, 16), |w| {
            for _ in 0..4000 {
                w.write_sample(0i16).unwrap();
            }
        });
        assert_eq!(
            decode(&low, &limits),
            Err(AudioError::SampleRateTooLow { rate_hz: 4000 })
        );

        let long = wav_bytes(int_spec(8_000, 1, 16), |w| {
            for _ in 0..16_000 {
                w.write_sample(0i16).unwrap();
            }
        });
        let tight = DecodeLimits {
            max_duration_s: 1.0,
        };
        assert!(matches!(
            decode(&long, &tight),
            Err(AudioError::TooLong { .. })
        ));

        let mut truncated = long.clone();
        truncated.truncate(long.len() - 100);
        assert!(matches!(
            decode(&truncated, &limits),
            Err(AudioError::Truncated { .. })
        ));
    }

    /// A minimal RIFF/WAVE file with a plain 16-byte `fmt ` chunk.
    fn raw_wav(tag: u16, bits: u16, data: &[u8]) -> Vec<u8> {
        let rate = 16_000u32;
        let align = bits / 8;
        let mut b = Vec::new();
        b.extend_from_slice(b"RIFF");
        b.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
        b.extend_from_slice(b"WAVEfmt ");
        b.extend_from_slice(&16u32.to_le_bytes());
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&1u16.to_le_bytes());
        b.extend_from_slice(&rate.to_le_bytes());
        b.extend_from_slice(&(rate * u32::from(align)).to_le_bytes());
        b.extend_from_slice(&align.to_le_bytes());
        b.extend_from_slice(&bits.to_le_bytes());
        b.extend_from_slice(b"data");
        b.extend_from_slice(&(data.len() as u32).to_le_bytes());
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn sixty_four_bit_float_and_alaw_are_named() {
        let f64_wav = raw_wav(3, 64, &[0u8; 8 * 3200]);
        match decode(&f64_wav, &DecodeLimits::default()) {
            Err(AudioError::UnsupportedEncoding(msg)) => {
                assert!(msg.contains("64-bit float"), "{msg}")
            }
            other => panic!("{other:?}"),
        }
        let alaw = raw_wav(6, 8, &[0u8; 3200]);
        match decode(&alaw, &DecodeLimits::default()) {
            Err(AudioError::UnsupportedEncoding(msg)) => assert!(msg.contains("A-law"), "{msg}"),
            other => panic!("{other:?}"),
        }
        // The same header as PCM decodes, so the refusal above is about the encoding alone.
        assert!(decode(&raw_wav(1, 16, &[0u8; 6400]), &DecodeLimits::default()).is_ok());
    }

    // The same recording as examples/speech_lj001-0001.wav (tests/fixtures/audio/README.md).
    const FLAC: &[u8] = include_bytes!("../tests/fixtures/audio/lj001-0001.flac");
    const MP3: &[u8] = include_bytes!("../tests/fixtures/audio/lj001-0001.mp3");
    const OGG: &[u8] = include_bytes!("../tests/fixtures/audio/lj001-0001.ogg");
    const OPUS: &[u8] = include_bytes!("../tests/fixtures/audio/lj001-0001-1s.opus");

    #[test]
    fn compressed_formats_decode_to_the_recordings_length_and_level() {
        let wav = decode(
            include_bytes!("../examples/speech_lj001-0001.wav"),
            &DecodeLimits::default(),
        )
        .unwrap();
        let rms = |x: &[f32]| {
            (x.iter().map(|&s| f64::from(s).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
        };
        for (name, bytes) in [("FLAC", FLAC), ("MP3", MP3), ("Ogg Vorbis", OGG)] {
            let clip = decode(bytes, &DecodeLimits::default()).unwrap();
            assert_eq!(clip.source_rate_hz(), 22_050, "{name}");
            assert_eq!(clip.source_channels(), 1, "{name}");
            // Gapless decoding: no encoder delay or padding left in.
            assert!(
                clip.samples().len().abs_diff(wav.samples().len()) <= 16,
                "{name}: {} samples, the WAV {}",
                clip.samples().len(),
                wav.samples().len()
            );
            let (a, b) = (rms(clip.samples()), rms(wav.samples()));
            assert!((a / b - 1.0).abs() < 0.05, "{name}: RMS {a}, the WAV's {b}");
        }
    }

    #[test]
    fn unsupported_and_cut_streams_say_what_was_found() {
        let limits = DecodeLimits::default();
        assert_eq!(
            decode(OPUS, &limits),
            Err(AudioError::UnsupportedFormat("Ogg Opus"))
        );
        for (name, bytes) in [("FLAC", FLAC), ("MP3", MP3), ("Ogg Vorbis", OGG)] {
            match decode(&bytes[..bytes.len() / 2], &limits) {
                Err(AudioError::StreamTruncated {
                    format, decoded_s, ..
                }) => {
                    assert_eq!(format, name);
                    assert!((2.0..7.0).contains(&decoded_s), "{name}: {decoded_s}");
                }
                other => panic!("{name}: expected StreamTruncated, got {other:?}"),
            }
        }
        // A FLAC header declaring 2^36 samples is refused before anything is decoded.
        let mut huge = FLAC.to_vec();
        huge[21] |= 0x0f;
        huge[22..26].fill(0xff);
        assert!(matches!(
            decode(&huge, &limits),
            Err(AudioError::TooLong { .. })
        ));
        // A stream longer than the limit stops decoding at the limit.
        let tight = DecodeLimits {
            max_duration_s: 2.0,
        };
        for bytes in [FLAC, MP3, OGG] {
            assert!(matches!(
                decode(bytes, &tight),
                Err(AudioError::TooLong { .. })
            ));
        }
    }

    mod no_panic {
        use super::*;
        use proptest::prelude::*;

        fn valid_wav(channels: u16, bits: u16, float: bool) -> Vec<u8> {
            let spec = hound::WavSpec {
                channels,
                sample_rate: 22_050,
                bits_per_sample: bits,
                sample_format: if float {
                    hound::SampleFormat::Float
                } else {
                    hound::SampleFormat::Int
                },
            };
            wav_bytes(spec, |w| {
                for i in 0..(2_400 * u32::from(channels)) {
                    let x = (i as f64 * 0.01).sin();
                    match (float, bits) {
                        (true, _) => w.write_sample(x as f32).unwrap(),
                        (false, 8) => w.write_sample((x * 100.0) as i8).unwrap(),
                        (false, 16) => w.write_sample((x * 30_000.0) as i16).unwrap(),
                        (false, _) => w.write_sample((x * 8_000_000.0) as i32).unwrap(),
                    }
                }
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            #[test]
            fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
                let _ = decode(&bytes, &DecodeLimits::default());
            }

            #[test]
            fn arbitrary_bytes_behind_a_riff_header_never_panic(
                body in proptest::collection::vec(any::<u8>(), 0..2048),
            ) {
                let mut bytes = b"RIFF\xff\xff\xff\xffWAVEfmt ".to_vec();
                bytes.extend_from_slice(&body);
                let _ = decode(&bytes, &DecodeLimits::default());
            }

            #[test]
            fn truncated_wavs_are_refused_cleanly(
                layout in prop_oneof![
                    Just((1u16, 16u16, false)), Just((2, 16, false)), Just((1, 8, false)),
                    Just((3, 24, false)), Just((2, 32, true)),
                ],
                cut in 0usize..20_000,
            ) {
                let wav = valid_wav(layout.0, layout.1, layout.2);
                let cut = cut.min(wav.len() - 1);
                prop_assert!(decode(&wav[..cut], &DecodeLimits::default()).is_err());
            }

            #[test]
            fn truncated_compressed_streams_are_refused_cleanly(
                which in 0usize..3,
                cut in 0usize..200_000,
            ) {
                let bytes = [FLAC, MP3, OGG][which];
                let cut = cut % bytes.len();
                prop_assert!(decode(&bytes[..cut], &DecodeLimits::default()).is_err());
            }

            #[test]
            fn arbitrary_bytes_behind_compressed_magic_never_panic(
                magic in prop_oneof![
                    Just(b"fLaC".to_vec()),
                    Just(b"ID3\x03\0\0\0\0\0\0".to_vec()),
                    Just(vec![0xff, 0xfb, 0x90, 0x64]),
                    Just(OGG[..58].to_vec()),
                    Just(FLAC[..42].to_vec()),
                ],
                body in proptest::collection::vec(any::<u8>(), 0..4096),
            ) {
                let mut bytes = magic;
                bytes.extend_from_slice(&body);
                let _ = decode(&bytes, &DecodeLimits::default());
            }

            #[test]
            fn corrupted_compressed_streams_never_panic(
                which in 0usize..3,
                flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
                keep in 2_000usize..40_000,
            ) {
                let source = [FLAC, MP3, OGG][which];
                let mut bytes = source[..keep.min(source.len())].to_vec();
                let len = bytes.len();
                for (at, value) in flips {
                    bytes[at % len] = value;
                }
                let _ = decode(&bytes, &DecodeLimits::default());
            }

            #[test]
            fn flipped_header_bytes_never_panic(
                at in 0usize..44,
                value in any::<u8>(),
                layout in prop_oneof![Just((1u16, 16u16, false)), Just((2, 32, true))],
            ) {
                let mut wav = valid_wav(layout.0, layout.1, layout.2);
                wav[at] = value;
                let _ = decode(&wav, &DecodeLimits::default());
            }
        }
    }
}
