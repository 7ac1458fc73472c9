//! The read-only table reader, generic over its storage (`Vec<u8>`, `&[u8]`, a memory map).
//!
//! [`GestureDb::open`] checks the magic, the version, the header checksum, the file length and
//! that every section lies inside the file with the size its type and the stroke count imply,
//! and parses the (small, checksummed) metadata — work that does not grow with the number of
//! strokes. Columns are then borrowed in place with bytemuck. [`GestureDb::verify`] reads
//! everything: each section's CRC-32, the motion index, the sort orders, the padding.

use std::ops::Range;

use super::format::{
    self, ALIGN, ENTRY, FIXED_HEADER, FORMAT_VERSION, MAGIC, SectionEntry, u32_at, u64_at,
};
use super::{DbError, Metadata, ParameterInfo, SECTIONS};
use crate::motion::Hand;
use crate::motion::{Motion, Skeleton};
use crate::params::{PARAMETER_COUNT, Parameter};

const META: usize = 0;
const RAW: usize = 1;
const NORM: usize = 2;
const ORDER: usize = 3;
const DURATION: usize = 4;
const SOURCE: usize = 5;
const SPEAKER: usize = 6;
const LABEL: usize = 7;
const HAND: usize = 8;
const FRAMES: usize = 9;
const WRISTS: usize = 10;
const MOTION_AT: usize = 11;
const CONTEXT: usize = 12;
const MOTION: usize = 13;

/// A table file opened for reading.
#[derive(Debug)]
pub struct GestureDb<D> {
    data: D,
    meta: Metadata,
    n: usize,
    entries: Vec<SectionEntry>,
    ranges: Vec<Range<usize>>,
}

/// One stroke's stored motion, borrowed from the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeMotion<'a> {
    /// Channel values, frame after frame (context before, stroke, context after).
    pub values: &'a [f32],
    /// Values per frame.
    pub channels: usize,
    /// Context frames before the stroke.
    pub lead: usize,
    /// Context frames after the stroke.
    pub trail: usize,
}

impl StrokeMotion<'_> {
    /// All stored frames.
    pub fn frames(&self) -> usize {
        self.values.len().checked_div(self.channels).unwrap_or(0)
    }

    /// Frames of the stroke itself.
    pub fn stroke_frames(&self) -> usize {
        self.frames().saturating_sub(self.lead + self.trail)
    }

    /// The values of stored frame `i`.
    ///
    /// # Panics
    /// If `i >= self.frames()`.
    pub fn frame(&self, i: usize) -> &[f32] {
        &self.values[i * self.channels..(i + 1) * self.channels]
    }
}

/// Raw or normalised values of one gesture, unknown ones left out (the §5 JSON rule).
pub use crate::params::ParameterValues as ParamValues;

/// One gesture as `db inspect --gestures` lists it (`docs/architecture.md` §6).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GestureEntry {
    /// Row index.
    pub id: u64,
    /// The BVH path as given to `db build`.
    pub source: String,
    /// First stroke frame of that BVH (0-based).
    pub start_frame: u32,
    /// Last stroke frame (inclusive).
    pub end_frame: u32,
    /// `left` or `right`.
    pub hand: Hand,
    /// Speaker name.
    pub speaker: String,
    /// The stroke's label, when it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Raw values (SI units, degrees).
    pub raw: ParamValues,
    /// Normalised values.
    pub normalized: ParamValues,
}

/// Counts per name.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NamedCount {
    /// The name.
    pub name: String,
    /// Gestures with it.
    pub gestures: u64,
}

/// A source and how many gestures come from it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SourceSummary {
    /// The BVH path as given to `db build`.
    pub path: String,
    /// Frames in it.
    pub frames: u64,
    /// Its licence.
    pub license: String,
    /// Gestures taken from it.
    pub gestures: u64,
}

/// The database as `db inspect --json` and `GET /v1/database` show it: its id, then the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Description {
    /// `sha256:` of the file ([`GestureDb::content_id`]).
    pub id: String,
    /// Everything else.
    #[serde(flatten)]
    pub summary: Summary,
}

/// What `db inspect --json` prints after the id.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Format version.
    pub format_version: u32,
    /// Number of gestures (`gestures` is the list `db inspect --gestures` adds).
    pub gesture_count: u64,
    /// Frames per second.
    pub fps: f64,
    /// Joint names of the stored skeleton, root first.
    pub joints: Vec<String>,
    /// End sites in the stored skeleton.
    pub end_sites: usize,
    /// Length unit of the skeleton.
    pub unit: crate::motion::Unit,
    /// Names of the parameters the database knows.
    pub parameters: Vec<String>,
    /// Statistics and normalisation of every parameter.
    pub parameter_stats: Vec<ParameterInfo>,
    /// Transition speed limit, m/s.
    pub v_max_m_s: f64,
    /// Gestures per active hand.
    pub hands: Vec<NamedCount>,
    /// Shortest, median and longest stroke, seconds.
    pub duration_s: [f64; 3],
    /// Gestures per speaker.
    pub speakers: Vec<NamedCount>,
    /// Gestures per label (the vocabulary `labels=` filters by).
    pub labels: Vec<NamedCount>,
    /// Sources.
    pub sources: Vec<SourceSummary>,
    /// Licences.
    pub license: String,
    /// Stored motion frames in total.
    pub motion_frames: u64,
    /// Build settings.
    pub build: serde_json::Value,
}

fn corrupt(msg: impl Into<String>) -> DbError {
    DbError::Corrupt(msg.into())
}

impl<D: AsRef<[u8]>> GestureDb<D> {
    /// Opens a table held in `data`: header, bounds and metadata only.
    ///
    /// # Errors
    /// [`DbError`] saying whether the bytes are not a table, truncated, from another format
    /// version, corrupted (header or metadata checksum) or inconsistent.
    pub fn open(data: D) -> Result<Self, DbError> {
        let b = data.as_ref();
        let len = b.len() as u64;
        if b.len() < MAGIC.len() {
            return Err(if MAGIC.starts_with(b) && !b.is_empty() {
                DbError::Truncated {
                    expected: FIXED_HEADER as u64,
                    found: len,
                }
            } else {
                DbError::NotADatabase {
                    expected: MAGIC,
                    found: b.to_vec(),
                }
            });
        }
        if b[..8] != MAGIC {
            return Err(DbError::NotADatabase {
                expected: MAGIC,
                found: b[..8].to_vec(),
            });
        }
        if b.len() < FIXED_HEADER {
            return Err(DbError::Truncated {
                expected: FIXED_HEADER as u64,
                found: len,
            });
        }
        let version = u32_at(b, 8);
        let stored_crc = u32_at(b, 12);
        let file_len = u64_at(b, 16);
        let n64 = u64_at(b, 24);
        let count = u32_at(b, 32) as usize;
        let header_len = u32_at(b, 36) as usize;
        let layout_ok =
            header_len == FIXED_HEADER + ENTRY * count && header_len <= b.len() && count <= 4096;
        if version != FORMAT_VERSION {
            // A flipped bit in the version field is corruption, not a newer file: tell them
            // apart by the header checksum, which a genuine file of the same layout passes.
            if layout_ok && format::header_crc(&b[..header_len]) != stored_crc {
                return Err(DbError::ChecksumMismatch {
                    section: "header".into(),
                    expected: stored_crc,
                    found: format::header_crc(&b[..header_len]),
                });
            }
            return Err(DbError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        if header_len != FIXED_HEADER + ENTRY * count || count > 4096 {
            return Err(corrupt(format!(
                "header length {header_len} does not fit {count} sections"
            )));
        }
        if b.len() < header_len {
            return Err(DbError::Truncated {
                expected: header_len as u64,
                found: len,
            });
        }
        let crc = format::header_crc(&b[..header_len]);
        if crc != stored_crc {
            return Err(DbError::ChecksumMismatch {
                section: "header".into(),
                expected: stored_crc,
                found: crc,
            });
        }
        if len < file_len {
            return Err(DbError::Truncated {
                expected: file_len,
                found: len,
            });
        }
        if len > file_len {
            return Err(corrupt(format!(
                "expected {file_len} bytes, found {len}: unexpected bytes after the last section"
            )));
        }
        if count != SECTIONS.len() {
            return Err(corrupt(format!(
                "expected {} sections, found {count}",
                SECTIONS.len()
            )));
        }
        let mut entries = Vec::with_capacity(count);
        let mut ranges = Vec::with_capacity(count);
        let mut end_prev = header_len as u64;
        for (k, want) in SECTIONS.iter().enumerate() {
            let e = FIXED_HEADER + ENTRY * k;
            let entry = SectionEntry {
                name: b[e..e + 12].try_into().expect("12 bytes"),
                crc: u32_at(b, e + 12),
                offset: u64_at(b, e + 16),
                len: u64_at(b, e + 24),
            };
            if entry.name != format::name_bytes(want) {
                return Err(corrupt(format!(
                    "expected section {k} to be '{want}', found '{}'",
                    entry.name_str()
                )));
            }
            let end = entry.offset.checked_add(entry.len);
            if !entry.offset.is_multiple_of(ALIGN as u64)
                || entry.offset < end_prev
                || end.is_none_or(|x| x > file_len)
            {
                return Err(corrupt(format!(
                    "section '{want}' at {}+{} is misplaced (file of {file_len} bytes)",
                    entry.offset, entry.len
                )));
            }
            end_prev = end.expect("checked");
            ranges.push(entry.offset as usize..end_prev as usize);
            entries.push(entry);
        }
        if !(b.as_ptr() as usize).is_multiple_of(4) {
            return Err(DbError::Misaligned);
        }
        let meta_bytes = &b[ranges[META].clone()];
        let meta_crc = crc32fast::hash(meta_bytes);
        if meta_crc != entries[META].crc {
            return Err(DbError::ChecksumMismatch {
                section: "meta".into(),
                expected: entries[META].crc,
                found: meta_crc,
            });
        }
        let meta: Metadata =
            serde_json::from_slice(meta_bytes).map_err(|e| DbError::Metadata(e.to_string()))?;
        meta.check()?;
        if meta.stroke_count != n64 {
            return Err(corrupt(format!(
                "the header counts {n64} strokes, the metadata {}",
                meta.stroke_count
            )));
        }
        let n = usize::try_from(n64).map_err(|_| corrupt("stroke count too large"))?;
        let ch = meta.skeleton.channel_count() as u64;
        let sizes: [(usize, u64); 12] = [
            (RAW, 4 * PARAMETER_COUNT as u64),
            (NORM, 4 * PARAMETER_COUNT as u64),
            (ORDER, 4 * PARAMETER_COUNT as u64),
            (DURATION, 4),
            (SOURCE, 4),
            (SPEAKER, 4),
            (LABEL, 4),
            (HAND, 1),
            (FRAMES, 8),
            (WRISTS, 48),
            (CONTEXT, 8),
            (MOTION_AT, 4),
        ];
        for (s, per) in sizes {
            let extra = if s == MOTION_AT { 4 } else { 0 };
            let want = n64.checked_mul(per).and_then(|x| x.checked_add(extra));
            if want != Some(entries[s].len) {
                return Err(corrupt(format!(
                    "section '{}': expected {} bytes for {n} strokes, found {}",
                    SECTIONS[s],
                    want.map_or("too many".to_string(), |w| w.to_string()),
                    entries[s].len
                )));
            }
        }
        // Whole frames only; that the index's last entry matches is checked by `verify` (and
        // every read is bounds-checked), so opening touches no page past the metadata.
        if !entries[MOTION].len.is_multiple_of(4 * ch.max(1)) {
            return Err(corrupt(format!(
                "section 'motion': expected whole frames of {ch} values, found {} bytes",
                entries[MOTION].len
            )));
        }
        Ok(Self {
            data,
            meta,
            n,
            entries,
            ranges,
        })
    }

    fn col<T: bytemuck::Pod>(&self, s: usize) -> &[T] {
        // Sizes and 4-byte alignment were checked on open.
        bytemuck::cast_slice(&self.data.as_ref()[self.ranges[s].clone()])
    }

    /// The bytes the table is read from (e.g. the memory map).
    pub fn storage(&self) -> &D {
        &self.data
    }

    /// The metadata.
    pub fn meta(&self) -> &Metadata {
        &self.meta
    }

    /// The stored skeleton (common output layout).
    pub fn skeleton(&self) -> &Skeleton {
        &self.meta.skeleton
    }

    /// Number of strokes.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a table without strokes.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The normalisation and statistics of `p`.
    pub fn parameter(&self, p: Parameter) -> &ParameterInfo {
        &self.meta.parameters[p.index()]
    }

    /// Raw values of `p` for every stroke (NaN = unknown).
    pub fn raw(&self, p: Parameter) -> &[f32] {
        &self.col::<f32>(RAW)[p.index() * self.n..(p.index() + 1) * self.n]
    }

    /// Normalised values of `p` for every stroke (NaN = unknown).
    pub fn normalized(&self, p: Parameter) -> &[f32] {
        &self.col::<f32>(NORM)[p.index() * self.n..(p.index() + 1) * self.n]
    }

    /// Stroke ids by ascending raw value of `p`, unknown values last.
    pub fn sort_order(&self, p: Parameter) -> &[u32] {
        &self.col::<u32>(ORDER)[p.index() * self.n..(p.index() + 1) * self.n]
    }

    /// Stroke durations, seconds.
    pub fn durations_s(&self) -> &[f32] {
        self.col(DURATION)
    }

    /// Source index of every stroke (into `meta().sources`).
    pub fn source_ids(&self) -> &[u32] {
        self.col(SOURCE)
    }

    /// Speaker index of every stroke (into `meta().speakers`).
    pub fn speaker_ids(&self) -> &[u32] {
        self.col(SPEAKER)
    }

    /// Label index of every stroke (into `meta().labels`, [`super::NO_LABEL`] for none).
    pub fn label_ids(&self) -> &[u32] {
        self.col(LABEL)
    }

    /// The label of stroke `id`, if it has one.
    ///
    /// # Panics
    /// If `id >= self.len()`.
    pub fn label(&self, id: usize) -> Option<&str> {
        self.meta
            .labels
            .get(self.label_ids()[id] as usize)
            .map(String::as_str)
    }

    /// Active arm of every stroke: 0 left, 1 right.
    pub fn hand_codes(&self) -> &[u8] {
        self.col(HAND)
    }

    /// Active arm of stroke `id`.
    ///
    /// # Panics
    /// If `id >= self.len()`.
    pub fn hand(&self, id: usize) -> Hand {
        if self.hand_codes()[id] == 0 {
            Hand::Left
        } else {
            Hand::Right
        }
    }

    /// First and last source frame of stroke `id`.
    ///
    /// # Panics
    /// If `id >= self.len()`.
    pub fn frames(&self, id: usize) -> (u32, u32) {
        let f = self.col::<u32>(FRAMES);
        (f[2 * id], f[2 * id + 1])
    }

    /// Wrist positions of stroke `id` (body frame, m): `[start, end]` × `[left, right]`.
    ///
    /// # Panics
    /// If `id >= self.len()`.
    pub fn wrists(&self, id: usize) -> [[[f32; 3]; 2]; 2] {
        let w = &self.col::<f32>(WRISTS)[12 * id..12 * id + 12];
        let v = |k: usize| [w[3 * k], w[3 * k + 1], w[3 * k + 2]];
        [[v(0), v(1)], [v(2), v(3)]]
    }

    /// The stored motion of stroke `id`.
    ///
    /// # Errors
    /// [`DbError::UnknownGesture`] for an id past the table; [`DbError::Corrupt`] when the
    /// motion index points outside the motion section (only possible in a damaged file, which
    /// [`verify`](Self::verify) reports).
    pub fn stroke_motion(&self, id: usize) -> Result<StrokeMotion<'_>, DbError> {
        if id >= self.n {
            return Err(DbError::UnknownGesture {
                id: id as u64,
                count: self.n as u64,
            });
        }
        let at = self.col::<u32>(MOTION_AT);
        let (a, b) = (at[id] as usize, at[id + 1] as usize);
        let ch = self.meta.motion.channels_per_frame as usize;
        let motion = self.col::<f32>(MOTION);
        if a > b || b * ch > motion.len() {
            return Err(corrupt(format!(
                "motion index of gesture {id} ({a}..{b}) points outside the motion section"
            )));
        }
        let ctx = &self.col::<u32>(CONTEXT)[2 * id..2 * id + 2];
        let (lead, trail) = (ctx[0] as usize, ctx[1] as usize);
        // A stroke stores no motion at all (a searchable table without motion) or at least one
        // frame besides its context.
        if (a == b && lead + trail > 0) || (a != b && lead + trail >= b - a) {
            return Err(corrupt(format!(
                "gesture {id}: {lead}+{trail} context frames leave no stroke frames in its {} \
                 stored frames",
                b - a
            )));
        }
        Ok(StrokeMotion {
            values: &motion[a * ch..b * ch],
            channels: ch,
            lead,
            trail,
        })
    }

    /// Stroke `id`'s motion as a [`Motion`] of the stored skeleton, with or without its context
    /// frames (for `?format=bvh` and for checking).
    ///
    /// # Errors
    /// As [`stroke_motion`](Self::stroke_motion).
    pub fn stroke_as_motion(&self, id: usize, with_context: bool) -> Result<Motion, DbError> {
        let m = self.stroke_motion(id)?;
        let (first, last) = if with_context {
            (0, m.frames())
        } else {
            (m.lead, m.frames() - m.trail)
        };
        let values: Vec<f64> = m.values[first * m.channels..last * m.channels]
            .iter()
            .map(|&v| f64::from(v))
            .collect();
        Motion::new(self.meta.skeleton.clone(), 1.0 / self.meta.fps, values)
            .map_err(|e| corrupt(e.to_string()))
    }

    /// Stroke `id` as `db inspect --gestures` lists it.
    ///
    /// # Errors
    /// [`DbError::UnknownGesture`] for an id past the table; [`DbError::Corrupt`] for a source
    /// or speaker index past the metadata's lists.
    pub fn gesture(&self, id: usize) -> Result<GestureEntry, DbError> {
        if id >= self.n {
            return Err(DbError::UnknownGesture {
                id: id as u64,
                count: self.n as u64,
            });
        }
        let src = self.source_ids()[id] as usize;
        let spk = self.speaker_ids()[id] as usize;
        let source = self
            .meta
            .sources
            .get(src)
            .ok_or_else(|| corrupt(format!("gesture {id}: source index {src} out of range")))?;
        let speaker =
            self.meta.speakers.get(spk).ok_or_else(|| {
                corrupt(format!("gesture {id}: speaker index {spk} out of range"))
            })?;
        let pick = |s: usize| {
            let col = self.col::<f32>(s);
            let mut v = [0f32; PARAMETER_COUNT];
            for (p, x) in v.iter_mut().enumerate() {
                *x = col[p * self.n + id];
            }
            ParamValues::from_f32(v)
        };
        let (start_frame, end_frame) = self.frames(id);
        Ok(GestureEntry {
            id: id as u64,
            source: source.path.clone(),
            start_frame,
            end_frame,
            hand: self.hand(id),
            speaker: speaker.clone(),
            label: self.label(id).map(String::from),
            raw: pick(RAW),
            normalized: pick(NORM),
        })
    }

    /// Counts and statistics for `db inspect` (reads the small per-stroke columns once).
    pub fn summary(&self) -> Summary {
        let mut per_source = vec![0u64; self.meta.sources.len()];
        for &s in self.source_ids() {
            if let Some(c) = per_source.get_mut(s as usize) {
                *c += 1;
            }
        }
        let mut per_speaker = vec![0u64; self.meta.speakers.len()];
        for &s in self.speaker_ids() {
            if let Some(c) = per_speaker.get_mut(s as usize) {
                *c += 1;
            }
        }
        let mut per_label = vec![0u64; self.meta.labels.len()];
        for &l in self.label_ids() {
            if let Some(c) = per_label.get_mut(l as usize) {
                *c += 1;
            }
        }
        let left = self.hand_codes().iter().filter(|&&h| h == 0).count() as u64;
        let mut d: Vec<f64> = self.durations_s().iter().map(|&x| f64::from(x)).collect();
        d.sort_by(f64::total_cmp);
        let q = |x| crate::stats::quantile(&d, x);
        let s = &self.meta.skeleton;
        Summary {
            format_version: FORMAT_VERSION,
            gesture_count: self.n as u64,
            fps: self.meta.fps,
            joints: s
                .joints()
                .iter()
                .filter(|j| !j.end_site)
                .map(|j| j.name.clone())
                .collect(),
            end_sites: s.end_site_count(),
            unit: self.meta.space.unit,
            parameters: self
                .meta
                .known_parameters()
                .into_iter()
                .map(String::from)
                .collect(),
            parameter_stats: self.meta.parameters.clone(),
            v_max_m_s: self.meta.v_max_m_s,
            hands: vec![
                NamedCount {
                    name: "left".into(),
                    gestures: left,
                },
                NamedCount {
                    name: "right".into(),
                    gestures: self.n as u64 - left,
                },
            ],
            duration_s: [q(0.0), q(0.5), q(1.0)],
            speakers: self
                .meta
                .speakers
                .iter()
                .zip(per_speaker)
                .map(|(name, gestures)| NamedCount {
                    name: name.clone(),
                    gestures,
                })
                .collect(),
            labels: self
                .meta
                .labels
                .iter()
                .zip(per_label)
                .map(|(name, gestures)| NamedCount {
                    name: name.clone(),
                    gestures,
                })
                .collect(),
            sources: self
                .meta
                .sources
                .iter()
                .zip(per_source)
                .map(|(s, gestures)| SourceSummary {
                    path: s.path.clone(),
                    frames: s.frames,
                    license: s.license.clone(),
                    gestures,
                })
                .collect(),
            license: self.meta.license.clone(),
            motion_frames: u64::from(*self.col::<u32>(MOTION_AT).last().unwrap_or(&0)),
            build: self.meta.build.clone(),
        }
    }

    /// `sha256:` of the whole file: the database id in schedules. Reads every byte.
    pub fn content_id(&self) -> String {
        crate::digest::sha256_id(self.data.as_ref())
    }

    /// The full integrity check: every section's checksum, zero padding, a non-decreasing
    /// motion index, sort orders that are permutations, indices within the metadata's lists.
    ///
    /// # Errors
    /// The first failure found, naming the section.
    pub fn verify(&self) -> Result<(), DbError> {
        let b = self.data.as_ref();
        let mut prev_end = self.entries.first().map_or(0, |e| e.offset as usize);
        let header_len = FIXED_HEADER + ENTRY * self.entries.len();
        if b[header_len..prev_end].iter().any(|&x| x != 0) {
            return Err(corrupt("padding after the header is not zero"));
        }
        for (k, (e, r)) in self.entries.iter().zip(&self.ranges).enumerate() {
            if b[prev_end..r.start].iter().any(|&x| x != 0) {
                return Err(corrupt(format!(
                    "padding before section '{}' is not zero",
                    SECTIONS[k]
                )));
            }
            let crc = crc32fast::hash(&b[r.clone()]);
            if crc != e.crc {
                return Err(DbError::ChecksumMismatch {
                    section: SECTIONS[k].to_string(),
                    expected: e.crc,
                    found: crc,
                });
            }
            prev_end = r.end;
        }
        let at = self.col::<u32>(MOTION_AT);
        if at.first() != Some(&0) || at.windows(2).any(|w| w[0] > w[1]) {
            return Err(corrupt(
                "section 'motion_at' is not a non-decreasing index from 0",
            ));
        }
        let ch = self.meta.motion.channels_per_frame as usize;
        let total = at.last().map_or(0, |&t| t as usize);
        if self.col::<f32>(MOTION).len() != total * ch {
            return Err(corrupt(format!(
                "section 'motion': expected {total} frames of {ch} values, found {} values",
                self.col::<f32>(MOTION).len()
            )));
        }
        for id in 0..self.n {
            self.stroke_motion(id)?;
        }
        // Parameters may be NaN (unknown); what places and animates a stroke may not.
        let bad_value = |section: usize, what: &str, i: usize, v: f32, expected: &str| {
            corrupt(format!(
                "section '{}': {what} {i} is {v}; expected {expected}",
                SECTIONS[section]
            ))
        };
        for (id, &d) in self.col::<f32>(DURATION).iter().enumerate() {
            if !(d.is_finite() && d > 0.0) {
                return Err(bad_value(
                    DURATION,
                    "the duration of gesture",
                    id,
                    d,
                    "a positive number of seconds",
                ));
            }
        }
        for (section, what) in [(WRISTS, "wrist value"), (MOTION, "motion value")] {
            if let Some((i, &v)) = self
                .col::<f32>(section)
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
            {
                return Err(bad_value(section, what, i, v, "a finite number"));
            }
        }
        let mut seen = vec![false; self.n];
        for p in Parameter::ALL {
            seen.iter_mut().for_each(|s| *s = false);
            for &i in self.sort_order(p) {
                match seen.get_mut(i as usize) {
                    Some(s) if !*s => *s = true,
                    _ => {
                        return Err(corrupt(format!(
                            "section 'order': {} is not a permutation of the stroke ids",
                            p.name()
                        )));
                    }
                }
            }
        }
        let (ns, nk) = (self.meta.sources.len(), self.meta.speakers.len());
        if self.source_ids().iter().any(|&s| s as usize >= ns) {
            return Err(corrupt("section 'source' points past the source list"));
        }
        if self.speaker_ids().iter().any(|&s| s as usize >= nk) {
            return Err(corrupt("section 'speaker' points past the speaker list"));
        }
        let nl = self.meta.labels.len();
        if self
            .label_ids()
            .iter()
            .any(|&l| l != super::NO_LABEL && l as usize >= nl)
        {
            return Err(corrupt(format!(
                "section 'label' points past the {nl} labels of the metadata"
            )));
        }
        if self.hand_codes().iter().any(|&h| h > 1) {
            return Err(corrupt("section 'hand' holds a code other than 0 or 1"));
        }
        Ok(())
    }
}
