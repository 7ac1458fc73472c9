//! Writing a table file: rows (one per stroke) and their motion in, file bytes out.
//!
//! The builder computes what is derived from all rows at once — the 1st/99th-percentile
//! normalisation, per-parameter statistics, the normalised column and the sort orders — so a
//! caller only supplies measurements. Output depends on nothing but the rows, their order and
//! the metadata (no clocks, no hash-map order), so the same input gives the same bytes.

use std::io::{self, Write};

use super::format::{self, ALIGN, ENTRY, FIXED_HEADER, FORMAT_VERSION, MAGIC};
use super::{Metadata, ParameterInfo, SECTIONS};
use crate::motion::Hand;
use crate::params::{PARAMETER_COUNT, Parameter};
use crate::stats::quantile;

/// One stroke's measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeRow {
    /// Index into the metadata's `sources`.
    pub source: u32,
    /// Index into the metadata's `speakers`.
    pub speaker: u32,
    /// Index into the metadata's `labels`, or [`super::NO_LABEL`].
    pub label: u32,
    /// The active arm (`Left` or `Right`; `Both` is stored as right).
    pub hand: Hand,
    /// First stroke frame in the source.
    pub start_frame: u32,
    /// Last stroke frame in the source (inclusive).
    pub end_frame: u32,
    /// Duration in seconds.
    pub duration_s: f32,
    /// The five raw parameters, NaN = unknown.
    pub raw: [f64; PARAMETER_COUNT],
    /// Wrist positions (body frame, m): start left, start right, end left, end right.
    pub wrists: [[f32; 3]; 4],
    /// Context frames stored before and after the stroke frames.
    pub context: [u32; 2],
}

/// Why rows cannot be added.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The motion slice does not hold whole frames of the skeleton.
    #[error("stroke motion: expected a multiple of {channels} values, found {found}")]
    MotionShape {
        /// Channels per frame.
        channels: usize,
        /// Values given.
        found: usize,
    },
    /// The stroke's frames and context do not add up to the motion given.
    #[error("stroke motion: expected {expected} frames (stroke + context), found {found}")]
    MotionFrames {
        /// Frames implied by the row.
        expected: u64,
        /// Frames given.
        found: u64,
    },
    /// The table would exceed the format's 32-bit indices.
    #[error("the table is too large: more than {0} motion frames or strokes")]
    TooLarge(u32),
}

/// Accumulates rows; [`finish`](Self::finish) writes the file.
#[derive(Debug, Clone)]
pub struct TableBuilder {
    meta: Metadata,
    rows: Vec<StrokeRow>,
    motion: Vec<f32>,
    motion_at: Vec<u32>,
}

impl TableBuilder {
    /// A builder for a table described by `meta`. Its `stroke_count` and `parameters` are
    /// recomputed from the rows when the file is written.
    pub fn new(meta: Metadata) -> Self {
        Self {
            meta,
            rows: Vec::new(),
            motion: Vec::new(),
            motion_at: vec![0],
        }
    }

    /// Rows added so far.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True before the first row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Reserves room for `rows` more rows and `motion_values` more motion values.
    pub fn reserve(&mut self, rows: usize, motion_values: usize) {
        self.rows.reserve(rows);
        self.motion_at.reserve(rows);
        self.motion.reserve(motion_values);
    }

    /// Adds one stroke and its motion (`context[0]` frames before the stroke, the stroke
    /// frames, `context[1]` after; each frame the skeleton's channel values).
    ///
    /// # Errors
    /// [`BuildError`] when the motion does not match the row or the table outgrows u32 indices.
    pub fn push(&mut self, row: StrokeRow, motion: &[f32]) -> Result<(), BuildError> {
        let c = self.meta.skeleton.channel_count();
        if c == 0 || !motion.len().is_multiple_of(c) {
            return Err(BuildError::MotionShape {
                channels: c,
                found: motion.len(),
            });
        }
        let frames = (motion.len() / c) as u64;
        let expected = u64::from(row.end_frame.saturating_sub(row.start_frame))
            + 1
            + u64::from(row.context[0])
            + u64::from(row.context[1]);
        // Tables without stored motion (scale benchmarks) pass an empty slice.
        if frames != 0 && frames != expected {
            return Err(BuildError::MotionFrames {
                expected,
                found: frames,
            });
        }
        let last = u64::from(*self.motion_at.last().expect("starts with 0"));
        let total = u32::try_from(last + frames).map_err(|_| BuildError::TooLarge(u32::MAX))?;
        if self.rows.len() >= u32::MAX as usize - 1 {
            return Err(BuildError::TooLarge(u32::MAX));
        }
        self.rows.push(row);
        self.motion.extend_from_slice(motion);
        self.motion_at.push(total);
        Ok(())
    }

    /// Writes the table to `w`.
    ///
    /// # Errors
    /// Whatever `w` returns.
    pub fn write_to<W: Write>(self, w: &mut W) -> io::Result<()> {
        let strokes = self.rows.len() as u64;
        let sections = self.sections();
        let count = sections.len();
        let header_len = FIXED_HEADER + ENTRY * count;
        let mut offset = format::align_up(header_len);
        let mut header = vec![0u8; header_len];
        header[..8].copy_from_slice(&MAGIC);
        header[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        header[24..32].copy_from_slice(&strokes.to_le_bytes());
        header[32..36].copy_from_slice(&(count as u32).to_le_bytes());
        header[36..40].copy_from_slice(&(header_len as u32).to_le_bytes());
        let mut offsets = Vec::with_capacity(count);
        for (k, bytes) in sections.iter().enumerate() {
            let e = FIXED_HEADER + ENTRY * k;
            header[e..e + 12].copy_from_slice(&format::name_bytes(SECTIONS[k]));
            header[e + 12..e + 16].copy_from_slice(&crc32fast::hash(bytes).to_le_bytes());
            header[e + 16..e + 24].copy_from_slice(&(offset as u64).to_le_bytes());
            header[e + 24..e + 32].copy_from_slice(&(bytes.len() as u64).to_le_bytes());
            offsets.push(offset);
            offset = format::align_up(offset + bytes.len());
        }
        // The file ends right after the last section (no trailing padding).
        let file_len =
            offsets.last().copied().unwrap_or(header_len) + sections.last().map_or(0, Vec::len);
        header[16..24].copy_from_slice(&(file_len as u64).to_le_bytes());
        let crc = format::header_crc(&header);
        header[12..16].copy_from_slice(&crc.to_le_bytes());

        w.write_all(&header)?;
        let mut at = header_len;
        let zeros = [0u8; ALIGN];
        for (bytes, off) in sections.iter().zip(offsets) {
            w.write_all(&zeros[..off - at])?;
            w.write_all(bytes)?;
            at = off + bytes.len();
        }
        Ok(())
    }

    /// The table as bytes.
    pub fn finish(self) -> Vec<u8> {
        let mut out = Vec::new();
        self.write_to(&mut out)
            .expect("writing to a Vec cannot fail");
        out
    }

    fn sections(mut self) -> Vec<Vec<u8>> {
        let n = self.rows.len();
        let mut raw = vec![f32::NAN; PARAMETER_COUNT * n];
        for (i, r) in self.rows.iter().enumerate() {
            for p in 0..PARAMETER_COUNT {
                raw[p * n + i] = r.raw[p] as f32;
            }
        }
        let mut norm = vec![f32::NAN; PARAMETER_COUNT * n];
        let mut order = Vec::with_capacity(PARAMETER_COUNT * n);
        let mut infos = Vec::with_capacity(PARAMETER_COUNT);
        for p in Parameter::ALL {
            let col = &raw[p.index() * n..(p.index() + 1) * n];
            let info = parameter_info(p, col);
            for (dst, &v) in norm[p.index() * n..(p.index() + 1) * n].iter_mut().zip(col) {
                *dst = info.normalize(f64::from(v)) as f32;
            }
            let mut ids: Vec<u32> = (0..n as u32).collect();
            // Ascending, NaN last; the sort is stable, so ties keep id order.
            ids.sort_by(|&a, &b| {
                let (x, y) = (col[a as usize], col[b as usize]);
                match (x.is_nan(), y.is_nan()) {
                    (false, false) => x.total_cmp(&y),
                    (a_nan, b_nan) => a_nan.cmp(&b_nan),
                }
            });
            order.extend_from_slice(&ids);
            infos.push(info);
        }
        self.meta.parameters = infos;
        self.meta.stroke_count = n as u64;

        let meta = serde_json::to_vec(&self.meta).expect("metadata serialises");
        let duration: Vec<f32> = self.rows.iter().map(|r| r.duration_s).collect();
        let source: Vec<u32> = self.rows.iter().map(|r| r.source).collect();
        let speaker: Vec<u32> = self.rows.iter().map(|r| r.speaker).collect();
        let label: Vec<u32> = self.rows.iter().map(|r| r.label).collect();
        let hand: Vec<u8> = self
            .rows
            .iter()
            .map(|r| u8::from(r.hand != Hand::Left))
            .collect();
        let frames: Vec<u32> = self
            .rows
            .iter()
            .flat_map(|r| [r.start_frame, r.end_frame])
            .collect();
        let wrists: Vec<f32> = self
            .rows
            .iter()
            .flat_map(|r| r.wrists.into_iter().flatten())
            .collect();
        let context: Vec<u32> = self.rows.iter().flat_map(|r| r.context).collect();
        vec![
            meta,
            bytemuck::cast_slice(&raw).to_vec(),
            bytemuck::cast_slice(&norm).to_vec(),
            bytemuck::cast_slice(&order).to_vec(),
            bytemuck::cast_slice(&duration).to_vec(),
            bytemuck::cast_slice(&source).to_vec(),
            bytemuck::cast_slice(&speaker).to_vec(),
            bytemuck::cast_slice(&label).to_vec(),
            hand,
            bytemuck::cast_slice(&frames).to_vec(),
            bytemuck::cast_slice(&wrists).to_vec(),
            bytemuck::cast_slice(&self.motion_at).to_vec(),
            bytemuck::cast_slice(&context).to_vec(),
            bytemuck::cast_slice(&self.motion).to_vec(),
        ]
    }
}

fn parameter_info(p: Parameter, col: &[f32]) -> ParameterInfo {
    let mut v: Vec<f64> = col
        .iter()
        .filter(|x| !x.is_nan())
        .map(|&x| f64::from(x))
        .collect();
    v.sort_by(f64::total_cmp);
    let unit = match p {
        Parameter::Velocity => "m/s",
        Parameter::Acceleration => "m/s^2",
        Parameter::Size => "m",
        Parameter::Swivel => "deg",
        Parameter::HandOpening => "ratio",
    };
    let known = !v.is_empty();
    let stat = |x: f64| known.then_some(x);
    ParameterInfo {
        name: p.name().to_string(),
        unit: unit.to_string(),
        known,
        count: v.len() as u64,
        p01: stat(quantile(&v, 0.01)),
        p99: stat(quantile(&v, 0.99)),
        min: stat(v.first().copied().unwrap_or(f64::NAN)),
        median: stat(quantile(&v, 0.5)),
        max: stat(v.last().copied().unwrap_or(f64::NAN)),
        mean: stat(v.iter().sum::<f64>() / v.len().max(1) as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_maps_percentiles_to_zero_and_one_and_clips() {
        let info = parameter_info(Parameter::Size, &[0.0, 1.0, 2.0, 3.0, 4.0]);
        assert_eq!(info.normalize(info.p01.unwrap()), 0.0);
        assert_eq!(info.normalize(info.p99.unwrap()), 1.0);
        assert_eq!(info.normalize(100.0), 1.0);
        assert_eq!(info.normalize(-1.0), 0.0);
        assert!((info.normalize(2.0) - 0.5).abs() < 1e-12);
        assert!(info.normalize(f64::NAN).is_nan());
    }

    #[test]
    fn a_parameter_without_values_is_unknown() {
        let info = parameter_info(Parameter::HandOpening, &[f32::NAN, f32::NAN]);
        assert!(!info.known);
        assert!(info.normalize(1.0).is_nan());
    }
}
