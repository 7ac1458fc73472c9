//! The byte layout of a `*.egdb` file (format version [`FORMAT_VERSION`]), little-endian:
//!
//! ```text
//! 0   magic          8 bytes  89 'E' 'G' 'D' 'B' 0D 0A 1A  (catches text-mode and 7-bit damage)
//! 8   format version u32
//! 12  header crc32   u32      over bytes 0..header_len with these 4 bytes taken as zero
//! 16  file length    u64      total bytes, so truncation is found without reading further
//! 24  stroke count   u64
//! 32  section count  u32
//! 36  header length  u32      64 + 32 × section count
//! 40  reserved       24 bytes, zero
//! 64  section table  per section: name [u8; 12] (NUL-padded ASCII), crc32 u32, offset u64,
//!                    length u64
//! ```
//! Sections follow, each starting at a multiple of [`ALIGN`] bytes with zero padding between
//! them, so every column can be viewed in place as `&[f32]` / `&[u32]`.

/// Eight bytes every table file starts with.
pub const MAGIC: [u8; 8] = [0x89, b'E', b'G', b'D', b'B', 0x0d, 0x0a, 0x1a];

/// The format version this build writes and reads.
/// Version 2 added the `label` section and the metadata's `labels` vocabulary.
pub const FORMAT_VERSION: u32 = 2;

/// Section alignment in bytes (a cache line; more than any column type needs).
pub const ALIGN: usize = 64;

/// Fixed part of the header.
pub const FIXED_HEADER: usize = 64;

/// Bytes per section-table entry.
pub const ENTRY: usize = 32;

/// Longest section name.
pub const NAME_LEN: usize = 12;

/// One entry of the section table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SectionEntry {
    /// Name, NUL-padded ASCII.
    pub name: [u8; NAME_LEN],
    /// CRC-32 (IEEE) of the section's bytes.
    pub crc: u32,
    /// Byte offset from the start of the file.
    pub offset: u64,
    /// Length in bytes.
    pub len: u64,
}

impl SectionEntry {
    /// The name as text (up to the first NUL).
    pub fn name_str(&self) -> String {
        let end = self.name.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
        String::from_utf8_lossy(&self.name[..end]).into_owned()
    }
}

/// Section name as stored.
pub fn name_bytes(name: &str) -> [u8; NAME_LEN] {
    let mut b = [0u8; NAME_LEN];
    b[..name.len()].copy_from_slice(name.as_bytes());
    b
}

/// `n` rounded up to a multiple of [`ALIGN`].
pub fn align_up(n: usize) -> usize {
    n.div_ceil(ALIGN) * ALIGN
}

/// Reads a little-endian u32 at `at` (the caller has checked the bounds).
pub fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Reads a little-endian u64 at `at` (the caller has checked the bounds).
pub fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// CRC-32 of the header bytes with the checksum field taken as zero.
pub fn header_crc(header: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&header[..12]);
    h.update(&[0; 4]);
    h.update(&header[16..]);
    h.finalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_start_on_64_byte_boundaries() {
        assert_eq!(align_up(0), 0);
        assert_eq!(align_up(1), 64);
        assert_eq!(align_up(64), 64);
        assert_eq!(align_up(65), 128);
    }

    #[test]
    fn the_header_checksum_ignores_its_own_field_but_nothing_else() {
        let mut h = vec![7u8; 96];
        let base = header_crc(&h);
        h[12..16].copy_from_slice(&[1, 2, 3, 4]);
        assert_eq!(header_crc(&h), base);
        h[40] ^= 1;
        assert_ne!(header_crc(&h), base);
    }

    #[test]
    fn section_names_round_trip_through_their_padded_form() {
        let e = SectionEntry {
            name: name_bytes("motion_at"),
            crc: 0,
            offset: 0,
            len: 0,
        };
        assert_eq!(e.name_str(), "motion_at");
    }
}
