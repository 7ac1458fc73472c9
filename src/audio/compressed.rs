//! FLAC, MP3 and Ogg Vorbis through symphonia → interleaved channels mixed to mono at the
//! source rate. The caller has recognised the format by its magic bytes ([`super::sniff`]), so
//! the matching reader is opened directly rather than probed for.
//!
//! The stream is bounded before and while it is decoded: the rate must lie in the accepted
//! range, a declared length over the limit is refused before any packet is decoded, and decoding
//! stops as soon as the samples pass the limit, so no byte string makes this allocate more than
//! the duration limit allows. A stream that ends before the length its header declares is
//! refused as truncated; a packet the decoder rejects is refused as corrupt, with its time.

use std::io::Cursor;

use symphonia::core::audio::SampleBuffer;
use symphonia::core::codecs::{CODEC_TYPE_NULL, DecoderOptions};
use symphonia::core::errors::Error as SymphoniaError;
use symphonia::core::formats::{FormatOptions, FormatReader};
use symphonia::core::io::MediaSourceStream;
use symphonia::default::formats::{FlacReader, MpaReader, OggReader};

use super::sniff::Sniffed;
use super::{AudioError, DecodeLimits};

/// Mono samples at the source rate, with what the source was.
pub(super) struct Decoded {
    pub mono: Vec<f32>,
    pub rate_hz: u32,
    pub channels: u16,
}

/// Decodes a FLAC, MP3 or Ogg (Vorbis, FLAC) stream held in memory.
pub(super) fn decode(
    bytes: &[u8],
    format: Sniffed,
    limits: &DecodeLimits,
) -> Result<Decoded, AudioError> {
    let name = format.name();
    let corrupt = |at_s: f64, error: SymphoniaError| AudioError::CorruptStream {
        format: name,
        at_s,
        message: error.to_string(),
    };
    // symphonia reads from an owned source; the copy is of the compressed bytes, which the
    // caller's body limit already bounds.
    let source = MediaSourceStream::new(Box::new(Cursor::new(bytes.to_vec())), Default::default());
    // Gapless: the encoder's delay and padding (LAME's tag, Vorbis and FLAC granules) are
    // trimmed, so that the decoded audio lines up with the recording it was made from.
    let options = FormatOptions {
        enable_gapless: true,
        ..FormatOptions::default()
    };
    let mut reader: Box<dyn FormatReader> = match format {
        Sniffed::Flac => {
            Box::new(FlacReader::try_new(source, &options).map_err(|e| corrupt(0.0, e))?)
        }
        Sniffed::Mp3 => {
            Box::new(MpaReader::try_new(source, &options).map_err(|e| corrupt(0.0, e))?)
        }
        Sniffed::OggVorbis | Sniffed::OggFlac => {
            Box::new(OggReader::try_new(source, &options).map_err(|e| corrupt(0.0, e))?)
        }
        Sniffed::Wav | Sniffed::Unsupported(_) | Sniffed::Unknown => {
            return Err(AudioError::UnsupportedFormat(name));
        }
    };
    let track = reader
        .tracks()
        .iter()
        .find(|t| t.codec_params.codec != CODEC_TYPE_NULL)
        .ok_or(AudioError::NoSamples)?;
    let track_id = track.id;
    let params = track.codec_params.clone();
    let rate_hz = params
        .sample_rate
        .ok_or_else(|| AudioError::CorruptStream {
            format: name,
            at_s: 0.0,
            message: "the stream declares no sample rate".into(),
        })?;
    super::check_source_rate(rate_hz)?;
    let declared_frames = params.n_frames;
    if let Some(frames) = declared_frames {
        let declared_s = frames as f64 / f64::from(rate_hz);
        if declared_s > limits.max_duration_s {
            return Err(AudioError::TooLong {
                duration_s: declared_s,
                limit_s: limits.max_duration_s,
            });
        }
    }
    let mut decoder = symphonia::default::get_codecs()
        .make(&params, &DecoderOptions::default())
        .map_err(|_| AudioError::UnsupportedFormat(name))?;

    // The most frames the limit allows: decoding stops past it.
    let max_frames = (limits.max_duration_s * f64::from(rate_hz)).ceil() as usize;
    let mut mono: Vec<f32> = Vec::with_capacity(
        declared_frames
            .map_or(0, |f| f as usize)
            .min(max_frames.saturating_add(1))
            .min(1 << 24),
    );
    let mut interleaved: Option<SampleBuffer<f32>> = None;
    let mut channels = 0usize;
    let time_s = |frames: usize| frames as f64 / f64::from(rate_hz);
    loop {
        let packet = match reader.next_packet() {
            Ok(packet) => packet,
            // The end of the stream: symphonia reports it as an unexpected end of input.
            Err(SymphoniaError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                break;
            }
            Err(e) => return Err(corrupt(time_s(mono.len()), e)),
        };
        if packet.track_id() != track_id {
            continue;
        }
        let audio = decoder
            .decode(&packet)
            .map_err(|e| corrupt(time_s(mono.len()), e))?;
        let spec = *audio.spec();
        let frames = audio.frames();
        if frames == 0 {
            continue;
        }
        if spec.rate != rate_hz {
            return Err(AudioError::CorruptStream {
                format: name,
                at_s: time_s(mono.len()),
                message: format!("the sample rate changes from {rate_hz} to {} Hz", spec.rate),
            });
        }
        let packet_channels = spec.channels.count();
        if channels == 0 {
            channels = packet_channels;
        } else if packet_channels != channels {
            return Err(AudioError::CorruptStream {
                format: name,
                at_s: time_s(mono.len()),
                message: format!("the channel count changes from {channels} to {packet_channels}"),
            });
        }
        // One conversion buffer for the whole stream, grown only if a packet is larger than
        // the first (packet sizes are bounded by each codec's block size).
        let buffer = match &mut interleaved {
            Some(buffer) if buffer.capacity() >= frames * channels => buffer,
            slot => slot.insert(SampleBuffer::new(audio.capacity() as u64, spec)),
        };
        buffer.copy_interleaved_ref(audio);
        let inv_channels = 1.0 / channels as f64;
        mono.extend(
            buffer.samples().chunks_exact(channels).map(|frame| {
                (frame.iter().map(|&s| f64::from(s)).sum::<f64>() * inv_channels) as f32
            }),
        );
        if mono.len() > max_frames {
            return Err(AudioError::TooLong {
                duration_s: time_s(mono.len()),
                limit_s: limits.max_duration_s,
            });
        }
    }
    if let Some(declared) = declared_frames
        && (mono.len() as u64) < declared
    {
        return Err(AudioError::StreamTruncated {
            format: name,
            decoded_s: time_s(mono.len()),
            declared_s: Some(declared as f64 / f64::from(rate_hz)),
        });
    }
    if matches!(format, Sniffed::OggVorbis | Sniffed::OggFlac) && !ogg_ends_cleanly(bytes) {
        return Err(AudioError::StreamTruncated {
            format: name,
            decoded_s: time_s(mono.len()),
            declared_s: None,
        });
    }
    if mono.is_empty() {
        return Err(AudioError::NoSamples);
    }
    Ok(Decoded {
        mono,
        rate_hz,
        channels: u16::try_from(channels).unwrap_or(u16::MAX),
    })
}

/// Whether an Ogg stream's last page is complete and marked end-of-stream (a cut file's is not;
/// the reader itself stops quietly at a partial page).
fn ogg_ends_cleanly(bytes: &[u8]) -> bool {
    // A page is at most 27 + 255 + 255 × 255 bytes, so the last one starts within that.
    const MAX_PAGE: usize = 27 + 255 + 255 * 255;
    let from = bytes.len().saturating_sub(MAX_PAGE);
    // Every "OggS" in reach is a candidate (packet data can hold the pattern too): the stream
    // ends cleanly if one of them starts a page that ends exactly at the end, marked
    // end-of-stream.
    (from..bytes.len().saturating_sub(27)).rev().any(|start| {
        let page = &bytes[start..];
        if !page.starts_with(b"OggS") || page[5] & 0x04 == 0 {
            return false;
        }
        let segments = usize::from(page[26]);
        page.get(27..27 + segments).is_some_and(|lacing| {
            27 + segments + lacing.iter().map(|&l| usize::from(l)).sum::<usize>() == page.len()
        })
    })
}
