//! The gesture database: one immutable, little-endian table file (`*.egdb`,
//! `docs/architecture.md` §6) holding every stroke's expressive parameters as plain columns,
//! the normalisation that maps them to 0–1, per-parameter sort orders for rank search, and each
//! stroke's motion in the common BVH layout.
//!
//! - [`format`]: the header and section table (magic, [`FORMAT_VERSION`], CRC-32 per section).
//! - [`TableBuilder`]: rows in, file bytes out (deterministic: same rows → same bytes).
//! - [`GestureDb`]: the read-only reader over any `AsRef<[u8]>` — a `Vec<u8>` in tests, a
//!   memory map or the built-in copy in production ([`open_mmap`], [`open_source`]). Opening checks the header and section bounds only,
//!   so it costs the same for any file size; [`GestureDb::verify`] checks every checksum.
//! - [`ingest`]: BVH files + stroke intervals → rows (what `db build` runs).
//!
//! Sections (n strokes, P = 5 parameters in [`crate::params::Parameter::ALL`] order):
//!
//! | name | type | shape | meaning |
//! |---|---|---|---|
//! | `meta` | JSON | – | [`Metadata`] |
//! | `raw` | f32 | P × n | parameters in SI units / degrees, NaN = unknown |
//! | `norm` | f32 | P × n | normalised to 0–1 (1st–99th percentile, clipped) |
//! | `order` | u32 | P × n | stroke ids by ascending raw value, NaN last, ties by id |
//! | `duration` | f32 | n | stroke duration, seconds ((f1 − f0)·dt) |
//! | `source` | u32 | n | index into `meta.sources` |
//! | `speaker` | u32 | n | index into `meta.speakers` |
//! | `label` | u32 | n | index into `meta.labels`, or [`NO_LABEL`] |
//! | `hand` | u8 | n | active arm: 0 left, 1 right |
//! | `frames` | u32 | 2 × n | first and last stroke frame in the source (inclusive) |
//! | `wrists` | f32 | 12 × n | start left, start right, end left, end right wrist (body frame, m) |
//! | `motion_at` | u32 | n + 1 | first motion frame of each stroke; the last entry is the total |
//! | `context` | u32 | 2 × n | frames of context stored before and after each stroke |
//! | `motion` | f32 | frames × channels | channel values of the stored skeleton, file units, degrees |

pub mod builder;
pub mod format;
pub mod ingest;
mod mmap;
pub mod reader;

pub use builder::{StrokeRow, TableBuilder};
pub use format::FORMAT_VERSION;
pub use mmap::{TableBytes, open_mmap, open_source};
pub use reader::{Description, GestureDb, GestureEntry, StrokeMotion, Summary};

use crate::motion::{BodySpace, JointRoles, Skeleton};
use crate::params::PARAMETER_COUNT;

/// The section names, in file order.
pub const SECTIONS: [&str; 14] = [
    "meta",
    "raw",
    "norm",
    "order",
    "duration",
    "source",
    "speaker",
    "label",
    "hand",
    "frames",
    "wrists",
    "motion_at",
    "context",
    "motion",
];

/// The table's schema string in the metadata.
pub const SCHEMA: &str = "expressgesture.gesturedb/2";

/// The `label` column's value for a stroke without a label.
pub const NO_LABEL: u32 = u32::MAX;

/// A table file could not be opened, read or verified.
#[derive(Debug, thiserror::Error)]
pub enum DbError {
    /// Reading the file failed.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with the table magic.
    #[error(
        "not an ExpressGesture database: expected the bytes {expected:02x?} at the start, found {found:02x?}"
    )]
    NotADatabase {
        /// The magic.
        expected: [u8; 8],
        /// The first bytes found.
        found: Vec<u8>,
    },
    /// The file is shorter than its header says.
    #[error(
        "truncated: expected {expected} bytes, found {found}; the file was cut short (copy it again or rebuild it with `expressgesture db build`)"
    )]
    Truncated {
        /// Bytes the header announces (or the header's own size).
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// A file written by another format version.
    #[error(
        "unsupported format version {found} (this build reads version {supported}); rebuild the database with `expressgesture db build`"
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// A section's (or the header's) bytes do not match its checksum.
    #[error(
        "checksum mismatch in section '{section}' (expected crc32 {expected:#010x}, found {found:#010x}): the file is corrupted; rebuild it with `expressgesture db build`"
    )]
    ChecksumMismatch {
        /// The section (`header` for the header itself).
        section: String,
        /// The stored checksum.
        expected: u32,
        /// The checksum of the bytes present.
        found: u32,
    },
    /// The structure is inconsistent (bounds, sizes, indices), though checksums may pass.
    #[error("corrupt database: {0}")]
    Corrupt(String),
    /// The metadata is not the JSON this build expects.
    #[error("corrupt database metadata: {0}")]
    Metadata(String),
    /// The bytes are not 4-byte aligned in memory, so columns cannot be viewed in place.
    #[error(
        "the database bytes start at a misaligned address (expected a multiple of 4); load them into an aligned buffer or use open_mmap"
    )]
    Misaligned,
    /// A gesture id beyond the table.
    #[error("no gesture {id}: the database has {count} (ids 0..{count})")]
    UnknownGesture {
        /// The id asked for.
        id: u64,
        /// Strokes in the table.
        count: u64,
    },
}

/// Per-parameter statistics and normalisation, as stored in the metadata.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParameterInfo {
    /// Parameter name (`velocity`, …).
    pub name: String,
    /// Unit of the raw values.
    pub unit: String,
    /// True if at least one stroke has a value.
    pub known: bool,
    /// Strokes with a value.
    pub count: u64,
    /// The 1st percentile (maps to 0); absent when unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p01: Option<f64>,
    /// The 99th percentile (maps to 1); absent when unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p99: Option<f64>,
    /// Smallest value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Median.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<f64>,
    /// Largest value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Mean.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean: Option<f64>,
}

impl ParameterInfo {
    /// Maps a raw value to 0–1 with this parameter's stored normalisation: linear from p01 → 0
    /// to p99 → 1, clipped; 0.5 when p01 = p99; NaN when the value or the parameter is unknown.
    pub fn normalize(&self, raw: f64) -> f64 {
        match (self.p01, self.p99) {
            (Some(lo), Some(hi)) if raw.is_finite() => {
                if hi > lo {
                    ((raw - lo) / (hi - lo)).clamp(0.0, 1.0)
                } else {
                    0.5
                }
            }
            _ => f64::NAN,
        }
    }
}

/// One source recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SourceInfo {
    /// The BVH path as given to `db build` (a folder argument joined with the file's path in it).
    pub path: String,
    /// Frames in the recording.
    pub frames: u64,
    /// `sha256:` of the BVH file's bytes.
    pub sha256: String,
    /// The licence that applies to it.
    pub license: String,
}

/// The rest pose stored with the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RestPose {
    /// Where it came from.
    pub origin: String,
    /// One frame of channel values for the stored skeleton.
    pub values: Vec<f64>,
    /// Left and right wrist in the body frame, metres.
    pub wrists_m: [[f64; 3]; 2],
}

/// How the stroke motion is stored.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MotionInfo {
    /// Values per motion frame (the stored skeleton's channel count).
    pub channels_per_frame: u32,
    /// Most context frames stored before and after a stroke.
    pub context_frames: u32,
    /// A description of the encoding.
    pub encoding: String,
}

/// Everything a table says about itself (the `meta` section).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metadata {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Strokes in the table.
    pub stroke_count: u64,
    /// Frames per second of the motion.
    pub fps: f64,
    /// The skeleton of the stored motion, in the common output layout.
    pub skeleton: Skeleton,
    /// Unit and up axis of the skeleton.
    pub space: BodySpace,
    /// Joint roles, as indices into `skeleton`.
    pub roles: JointRoles,
    /// The five parameters in table order.
    pub parameters: Vec<ParameterInfo>,
    /// The 95th percentile of in-stroke active-wrist speeds, m/s (the transition limit).
    pub v_max_m_s: f64,
    /// Source recordings.
    pub sources: Vec<SourceInfo>,
    /// Speaker names.
    pub speakers: Vec<String>,
    /// Stroke labels (the gesture kinds of a procedural database, an annotation's `label`
    /// column for motion capture), sorted; the `label` column indexes them.
    pub labels: Vec<String>,
    /// The licences of the sources, joined ("; ") in first-seen order.
    pub license: String,
    /// The rest pose.
    pub rest_pose: RestPose,
    /// The motion encoding.
    pub motion: MotionInfo,
    /// The settings the table was built with.
    pub build: serde_json::Value,
}

impl Metadata {
    /// Metadata for a table of `skeleton` at `fps`, with no sources or speakers yet, the rest
    /// pose all zeros and v_max 0 (set it before building); the builder fills in the stroke count and the
    /// parameter statistics.
    pub fn new(skeleton: Skeleton, fps: f64, space: BodySpace, roles: JointRoles) -> Self {
        let ch = skeleton.channel_count();
        Self {
            schema: SCHEMA.into(),
            stroke_count: 0,
            fps,
            space,
            roles,
            parameters: Vec::new(),
            v_max_m_s: 0.0,
            sources: Vec::new(),
            speakers: Vec::new(),
            labels: Vec::new(),
            license: String::new(),
            rest_pose: RestPose {
                origin: "zeros".into(),
                values: vec![0.0; ch],
                wrists_m: [[0.0; 3]; 2],
            },
            motion: MotionInfo {
                channels_per_frame: ch as u32,
                context_frames: 0,
                encoding: "f32 channel values of the stored skeleton per frame".into(),
            },
            build: serde_json::Value::Null,
            skeleton,
        }
    }

    /// Names of the parameters with at least one known value.
    pub fn known_parameters(&self) -> Vec<&str> {
        self.parameters
            .iter()
            .filter(|p| p.known)
            .map(|p| p.name.as_str())
            .collect()
    }

    fn check(&self) -> Result<(), DbError> {
        if self.schema != SCHEMA {
            return Err(DbError::Metadata(format!(
                "expected schema '{SCHEMA}', found '{}'",
                self.schema
            )));
        }
        if self.parameters.len() != PARAMETER_COUNT {
            return Err(DbError::Metadata(format!(
                "expected {PARAMETER_COUNT} parameters, found {}",
                self.parameters.len()
            )));
        }
        if self.motion.channels_per_frame as usize != self.skeleton.channel_count() {
            return Err(DbError::Metadata(format!(
                "expected {} channels per motion frame (the skeleton's), found {}",
                self.skeleton.channel_count(),
                self.motion.channels_per_frame
            )));
        }
        if self.rest_pose.values.len() != self.skeleton.channel_count() {
            return Err(DbError::Metadata(format!(
                "expected a rest pose of {} values, found {}",
                self.skeleton.channel_count(),
                self.rest_pose.values.len()
            )));
        }
        let n = self.skeleton.len();
        let r = &self.roles;
        let arm_ok = |a: &crate::motion::ArmRoles| {
            [a.shoulder, a.elbow, a.wrist].iter().all(|&i| i < n)
                && a.clavicle.is_none_or(|c| c < n)
                && a.fingertips.iter().all(|&i| i < n)
        };
        if r.hips >= n || !arm_ok(&r.left) || !arm_ok(&r.right) {
            return Err(DbError::Metadata(format!(
                "joint roles point past the skeleton's {n} nodes"
            )));
        }
        if !(1.0..=1000.0).contains(&self.fps) {
            return Err(DbError::Metadata(format!(
                "expected an fps from 1 to 1000, found {}",
                crate::readable_number(self.fps)
            )));
        }
        Ok(())
    }
}
