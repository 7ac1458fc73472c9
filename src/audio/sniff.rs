//! What a byte string is, from its first bytes alone (never a file name or a media type): the
//! formats this crate decodes, and the common ones it does not, named so that a refusal can say
//! what was found.

/// A container (and, where the first bytes tell, its codec).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sniffed {
    /// RIFF/WAVE: decoded by the WAV path (hound).
    Wav,
    /// Native FLAC (`fLaC`).
    Flac,
    /// MPEG audio layer III, bare frames or behind an ID3v2 tag.
    Mp3,
    /// Ogg holding Vorbis.
    OggVorbis,
    /// Ogg holding FLAC.
    OggFlac,
    /// Something recognised that is not decoded: its name for the error message.
    Unsupported(&'static str),
    /// Nothing recognised.
    Unknown,
}

impl Sniffed {
    /// The format's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Wav => "WAV",
            Self::Flac => "FLAC",
            Self::Mp3 => "MP3",
            Self::OggVorbis => "Ogg Vorbis",
            Self::OggFlac => "Ogg FLAC",
            Self::Unsupported(name) => name,
            Self::Unknown => "unknown",
        }
    }
}

/// Recognises `bytes` by their magic numbers.
pub fn sniff(bytes: &[u8]) -> Sniffed {
    let starts = |magic: &[u8]| bytes.starts_with(magic);
    let at = |offset: usize, magic: &[u8]| {
        bytes
            .get(offset..offset + magic.len())
            .is_some_and(|b| b == magic)
    };
    if starts(b"RIFF") && at(8, b"WAVE") {
        return Sniffed::Wav;
    }
    // RF64 and Wave64 are WAV's large-file variants, which hound does not read.
    if starts(b"RF64") {
        return Sniffed::Unsupported("RF64 (64-bit WAV)");
    }
    if starts(b"riff") && at(24, b"wave") {
        return Sniffed::Unsupported("Wave64");
    }
    if starts(b"fLaC") {
        return Sniffed::Flac;
    }
    if starts(b"OggS") {
        return ogg_codec(bytes);
    }
    if starts(b"ID3") {
        // An ID3v2 tag precedes MP3 frames (and, rarely, AAC): what follows it decides.
        return match id3v2_end(bytes).and_then(|end| bytes.get(end..)) {
            Some(rest) if rest.starts_with(b"fLaC") => Sniffed::Flac,
            Some(rest) if mpeg_frame(rest) != Sniffed::Unknown => mpeg_frame(rest),
            _ => Sniffed::Mp3,
        };
    }
    if at(4, b"ftyp") {
        return Sniffed::Unsupported("MP4/M4A (AAC or ALAC)");
    }
    if starts(&[0x1a, 0x45, 0xdf, 0xa3]) {
        return Sniffed::Unsupported("Matroska/WebM (a browser's MediaRecorder output)");
    }
    if starts(b"FORM") && (at(8, b"AIFF") || at(8, b"AIFC")) {
        return Sniffed::Unsupported("AIFF");
    }
    if starts(b"caff") {
        return Sniffed::Unsupported("Core Audio Format (CAF)");
    }
    if starts(b"#!AMR") {
        return Sniffed::Unsupported("AMR");
    }
    if starts(b".snd") {
        return Sniffed::Unsupported("Sun/NeXT audio (.au)");
    }
    mpeg_frame(bytes)
}

/// The codec of an Ogg stream, from the identification packet of its first page.
fn ogg_codec(bytes: &[u8]) -> Sniffed {
    // The first page's header is 27 bytes plus one lacing value per segment; the first packet
    // starts right after it.
    let Some(&segments) = bytes.get(26) else {
        return Sniffed::Unsupported("Ogg (truncated before its first packet)");
    };
    let packet = bytes.get(27 + usize::from(segments)..).unwrap_or_default();
    let starts = |magic: &[u8]| packet.starts_with(magic);
    if starts(b"\x01vorbis") {
        Sniffed::OggVorbis
    } else if starts(b"\x7fFLAC") {
        Sniffed::OggFlac
    } else if starts(b"OpusHead") {
        Sniffed::Unsupported("Ogg Opus")
    } else if starts(b"Speex   ") {
        Sniffed::Unsupported("Ogg Speex")
    } else if starts(b"\x80theora") {
        Sniffed::Unsupported("Ogg Theora (video)")
    } else {
        Sniffed::Unsupported("Ogg with an unrecognised codec")
    }
}

/// Where an ID3v2 tag ends (10-byte header, syncsafe size, optional 10-byte footer).
fn id3v2_end(bytes: &[u8]) -> Option<usize> {
    let header = bytes.get(..10)?;
    let size = header[6..10].iter().try_fold(0usize, |acc, &b| {
        (b < 0x80).then_some(acc << 7 | usize::from(b))
    })?;
    let footer = if header[5] & 0x10 != 0 { 10 } else { 0 };
    Some(10 + size + footer)
}

/// An MPEG audio frame header at the start of `bytes`: layer III is MP3; layers I/II and ADTS
/// AAC are named as unsupported.
fn mpeg_frame(bytes: &[u8]) -> Sniffed {
    let Some(&[b0, b1, b2, ..]) = bytes.get(..3) else {
        return Sniffed::Unknown;
    };
    // 11 sync bits, then version (2 bits; 01 is reserved) and layer (2 bits).
    if b0 != 0xff || b1 & 0xe0 != 0xe0 {
        return Sniffed::Unknown;
    }
    let version = (b1 >> 3) & 0b11;
    let layer = (b1 >> 1) & 0b11;
    let bitrate = b2 >> 4;
    let rate = (b2 >> 2) & 0b11;
    if b1 & 0xf6 == 0xf0 {
        return Sniffed::Unsupported("AAC (ADTS)");
    }
    if version == 0b01 || bitrate == 0b1111 || rate == 0b11 {
        return Sniffed::Unknown;
    }
    match layer {
        0b01 => Sniffed::Mp3,
        0b10 => Sniffed::Unsupported("MPEG audio layer II (MP2)"),
        0b11 => Sniffed::Unsupported("MPEG audio layer I (MP1)"),
        _ => Sniffed::Unknown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magic_numbers_decide() {
        assert_eq!(sniff(b"RIFF\0\0\0\0WAVEfmt "), Sniffed::Wav);
        assert_eq!(sniff(b"fLaC\0\0\0\x22"), Sniffed::Flac);
        assert_eq!(sniff(&[0xff, 0xfb, 0x90, 0x64]), Sniffed::Mp3);
        assert_eq!(
            sniff(&[0xff, 0xf1, 0x50, 0x80]),
            Sniffed::Unsupported("AAC (ADTS)")
        );
        assert_eq!(
            sniff(b"ID3\x04\0\0\0\0\0\x02\0\0\xff\xfb\x90\x64"),
            Sniffed::Mp3
        );
        assert_eq!(
            sniff(b"\0\0\0\x20ftypM4A "),
            Sniffed::Unsupported("MP4/M4A (AAC or ALAC)")
        );
        assert_eq!(sniff(b"hello"), Sniffed::Unknown);
        assert_eq!(sniff(b""), Sniffed::Unknown);
    }

    #[test]
    fn ogg_is_told_apart_by_its_first_packet() {
        let page = |packet: &[u8]| {
            let mut b = b"OggS\0\x02".to_vec();
            b.extend_from_slice(&[0; 20]);
            b.push(1); // one segment
            b.push(packet.len() as u8);
            b.extend_from_slice(packet);
            b
        };
        assert_eq!(sniff(&page(b"\x01vorbis\0\0\0\0")), Sniffed::OggVorbis);
        assert_eq!(
            sniff(&page(b"OpusHead\x01\x01")),
            Sniffed::Unsupported("Ogg Opus")
        );
        assert_eq!(sniff(&page(b"\x7fFLAC\x01\0")), Sniffed::OggFlac);
    }
}
