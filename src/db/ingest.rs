//! What `db build` does: BVH files or folders + stroke intervals → a table file.
//!
//! 1. [`collect_inputs`]: files as given, folders searched recursively for `*.bvh` (sorted, so
//!    the table does not depend on directory order).
//! 2. [`load_sources`]: every file parsed, converted to the common output layout, its joint
//!    roles, unit and up axis resolved and its body-frame arm positions computed — in parallel
//!    with rayon, results kept in input order. All files must share one skeleton (same joints,
//!    parents and channels) and one frame rate; a mismatch is refused, naming the file.
//! 3. [`build`]: each stroke interval → frames (rounded to the nearest frame), the five
//!    parameters, start/end wrists, the stroke's motion with up to `context_s` of context on
//!    each side; v_max = the 95th percentile of the strokes' active-wrist speed samples; the
//!    rest pose = the first frame of the first input (list another file first to choose it).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::builder::{BuildError, StrokeRow, TableBuilder};
use super::{Metadata, MotionInfo, RestPose, SCHEMA, SourceInfo};
use crate::motion::bvh::{self, BvhError};
use crate::motion::layout::{LayoutError, to_output_layout};
use crate::motion::{BodySpace, BodyTrack, JointMap, JointRoles, Motion, RoleError, UnitError};
use crate::params::{self, ParamsError};
use crate::segment::StrokeInterval;
use crate::stats::quantile;

/// A BVH file to read, with the path as the user gave it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFile {
    /// The path as given (a folder argument joined with the file's path inside it).
    pub given: String,
    /// The path to open.
    pub path: PathBuf,
}

/// A database could not be built.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// A file or folder could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The inputs hold no BVH file.
    #[error("no BVH files found in the inputs (expected .bvh files or folders holding them)")]
    NoInputs,
    /// A BVH file is malformed.
    #[error("{path}: {source}")]
    Bvh {
        /// The file.
        path: String,
        /// Where and what.
        #[source]
        source: BvhError,
    },
    /// A BVH file cannot be put into the common layout.
    #[error("{path}: {source}")]
    Layout {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: LayoutError,
    },
    /// Joint roles cannot be found.
    #[error("{path}: {source}")]
    Roles {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: RoleError,
    },
    /// The unit cannot be detected.
    #[error("{path}: {source}")]
    Unit {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: UnitError,
    },
    /// A file's skeleton differs from the first file's.
    #[error("{path}: expected the skeleton of {first} (one skeleton per table), found {found}")]
    SkeletonMismatch {
        /// The file.
        path: String,
        /// The first file.
        first: String,
        /// The first difference.
        found: String,
    },
    /// A file's frame rate differs from the first file's.
    #[error(
        "{path}: expected {expected} fps like {first} (one frame rate per table), found {found}"
    )]
    FpsMismatch {
        /// The file.
        path: String,
        /// The first file.
        first: String,
        /// Its fps.
        expected: f64,
        /// This file's fps.
        found: f64,
    },
    /// No stroke survived.
    #[error("no strokes to store (every interval was empty or outside its recording)")]
    NoStrokes,
    /// The table could not be assembled.
    #[error(transparent)]
    Build(#[from] BuildError),
}

/// A parsed source, ready for stroke extraction.
#[derive(Debug, Clone)]
pub struct LoadedSource {
    /// Where it came from.
    pub input: InputFile,
    /// The motion in the common output layout.
    pub motion: Motion,
    /// Joint roles in the converted skeleton.
    pub roles: JointRoles,
    /// Unit and up axis.
    pub space: BodySpace,
    /// Body-frame arm positions.
    pub track: BodyTrack,
    /// `sha256:` of the file's bytes.
    pub sha256: String,
    /// A licence found next to the file (`LICENSE*` in its folder or up to three above).
    pub license_file: Option<String>,
}

/// One stroke interval of one source.
#[derive(Debug, Clone, PartialEq)]
pub struct StrokeSpec {
    /// Index into the loaded sources.
    pub source: usize,
    /// The interval, seconds on the source's time base.
    pub interval: StrokeInterval,
    /// The speaker, when the annotation names one.
    pub speaker: Option<String>,
    /// The label (gesture kind), when the annotation gives one.
    pub label: Option<String>,
}

/// Settings of a build.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildSettings {
    /// Speaker for strokes whose annotation names none.
    pub speaker: String,
    /// Licence text for every source, overriding what is found next to the files.
    pub license: Option<String>,
    /// Context stored before and after each stroke, seconds.
    pub context_s: f64,
    /// Recorded verbatim in the table (how the strokes were found, the joint map, …).
    pub info: serde_json::Value,
}

impl Default for BuildSettings {
    fn default() -> Self {
        Self {
            speaker: "default".into(),
            license: None,
            context_s: 0.2,
            info: serde_json::Value::Null,
        }
    }
}

/// What a build kept and dropped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BuildReport {
    /// Strokes stored.
    pub strokes: usize,
    /// Intervals dropped, with the reason.
    pub skipped: Vec<String>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> IngestError + '_ {
    move |source| IngestError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Expands files and folders into BVH files.
///
/// # Errors
/// [`IngestError::Io`] for a path that cannot be read; [`IngestError::NoInputs`] when nothing
/// is found.
pub fn collect_inputs(inputs: &[PathBuf]) -> Result<Vec<InputFile>, IngestError> {
    let mut out = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input).map_err(io_err(input))?;
        if meta.is_dir() {
            let mut found = Vec::new();
            walk(input, &mut found)?;
            found.sort();
            out.extend(found.into_iter().map(|p| InputFile {
                given: p.display().to_string(),
                path: p,
            }));
        } else {
            out.push(InputFile {
                given: input.display().to_string(),
                path: input.clone(),
            });
        }
    }
    if out.is_empty() {
        return Err(IngestError::NoInputs);
    }
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), IngestError> {
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let entry = entry.map_err(io_err(dir))?;
        let p = entry.path();
        let ft = entry.file_type().map_err(io_err(&p))?;
        if ft.is_dir() {
            walk(&p, out)?;
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")) {
            out.push(p);
        }
    }
    Ok(())
}

fn find_license(path: &Path) -> Option<String> {
    let mut dir = path.parent();
    for _ in 0..4 {
        let d = dir?;
        let d = if d.as_os_str().is_empty() {
            Path::new(".")
        } else {
            d
        };
        if let Ok(rd) = std::fs::read_dir(d) {
            let mut names: Vec<PathBuf> = rd
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                        let u = n.to_ascii_uppercase();
                        u.starts_with("LICENSE") || u.starts_with("LICENCE")
                    })
                })
                .collect();
            names.sort();
            if let Some(f) = names.first() {
                let first_line = std::fs::read_to_string(f)
                    .ok()
                    .and_then(|t| {
                        t.lines()
                            .map(str::trim)
                            .find(|l| !l.is_empty())
                            .map(String::from)
                    })
                    .unwrap_or_default();
                let name = f
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                return Some(format!("{first_line} ({name})"));
            }
        }
        dir = d.parent();
    }
    None
}

/// Reads one BVH into the common layout with its joint roles, body space and body track.
///
/// # Errors
/// [`IngestError`] naming the file: unreadable, not BVH, no arm roles, unknown unit.
pub fn load_source(file: &InputFile, map: &JointMap) -> Result<LoadedSource, IngestError> {
    let bytes = std::fs::read(&file.path).map_err(io_err(&file.path))?;
    let path = || file.given.clone();
    let source = bvh::parse(&bytes).map_err(|source| IngestError::Bvh {
        path: path(),
        source,
    })?;
    let motion = to_output_layout(&source).map_err(|source| IngestError::Layout {
        path: path(),
        source,
    })?;
    let roles = map
        .resolve(motion.skeleton())
        .map_err(|source| IngestError::Roles {
            path: path(),
            source,
        })?;
    let space =
        BodySpace::resolve(&motion, map.unit, map.up).map_err(|source| IngestError::Unit {
            path: path(),
            source,
        })?;
    let track = BodyTrack::new(&motion, &roles, &space);
    Ok(LoadedSource {
        input: file.clone(),
        motion,
        roles,
        space,
        track,
        sha256: crate::digest::sha256_id(&bytes),
        license_file: find_license(&file.path),
    })
}

/// Parses and prepares every file in parallel; `progress` is called once per finished file.
///
/// # Errors
/// The first file (in input order) that fails, or a skeleton / frame-rate mismatch.
pub fn load_sources(
    files: &[InputFile],
    map: &JointMap,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<LoadedSource>, IngestError> {
    let loaded: Vec<Result<LoadedSource, IngestError>> = files
        .par_iter()
        .map(|f| {
            let r = load_source(f, map);
            progress();
            r
        })
        .collect();
    let loaded: Vec<LoadedSource> = loaded.into_iter().collect::<Result<_, _>>()?;
    if let Some(first) = loaded.first() {
        for s in &loaded[1..] {
            if let Some(found) = skeleton_difference(&first.motion, &s.motion) {
                return Err(IngestError::SkeletonMismatch {
                    path: s.input.given.clone(),
                    first: first.input.given.clone(),
                    found,
                });
            }
            if (s.motion.fps() - first.motion.fps()).abs() > 1e-6 * first.motion.fps() {
                return Err(IngestError::FpsMismatch {
                    path: s.input.given.clone(),
                    first: first.input.given.clone(),
                    expected: first.motion.fps(),
                    found: s.motion.fps(),
                });
            }
        }
    }
    Ok(loaded)
}

fn skeleton_difference(a: &Motion, b: &Motion) -> Option<String> {
    let (sa, sb) = (a.skeleton(), b.skeleton());
    if sa.same_topology(sb) {
        return None;
    }
    if sa.len() != sb.len() {
        return Some(format!(
            "{} joints and {} end sites instead of {} and {}",
            sb.joint_count(),
            sb.end_site_count(),
            sa.joint_count(),
            sa.end_site_count()
        ));
    }
    let (i, (ja, jb)) = sa
        .joints()
        .iter()
        .zip(sb.joints())
        .enumerate()
        .find(|(_, (x, y))| x.name != y.name || x.parent != y.parent || x.channels != y.channels)?;
    Some(format!(
        "node {i} is '{}' where '{}' was expected",
        jb.name, ja.name
    ))
}

fn to_f32_row(v: &glam::DVec3) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

/// Builds the table from loaded sources and stroke intervals.
///
/// # Errors
/// [`IngestError::NoStrokes`] when no interval yields a stroke; [`IngestError::Build`] when the
/// table outgrows the format.
pub fn build(
    sources: &[LoadedSource],
    strokes: &[StrokeSpec],
    settings: &BuildSettings,
) -> Result<(Vec<u8>, BuildReport), IngestError> {
    let first = sources.first().ok_or(IngestError::NoInputs)?;
    let fps = first.motion.fps();
    let context = (settings.context_s * fps).round().max(0.0) as usize;
    let skeleton = first.motion.skeleton().clone();
    let ch = skeleton.channel_count();

    let mut speakers: Vec<String> = Vec::new();
    let mut speaker_id = |name: &str| -> u32 {
        match speakers.iter().position(|s| s == name) {
            Some(i) => i as u32,
            None => {
                speakers.push(name.to_string());
                (speakers.len() - 1) as u32
            }
        }
    };
    // Sorted, so that the vocabulary and its indices depend on the labels alone.
    let labels: Vec<String> = strokes
        .iter()
        .filter_map(|s| s.label.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let label_id = |l: &Option<String>| {
        l.as_ref().map_or(super::NO_LABEL, |l| {
            labels.binary_search(l).expect("collected above") as u32
        })
    };
    let mut report = BuildReport::default();
    let mut rows: Vec<(StrokeRow, Vec<f32>)> = Vec::with_capacity(strokes.len());
    let mut speeds: Vec<f64> = Vec::new();
    for spec in strokes {
        let src = &sources[spec.source];
        let frames = src.motion.frames();
        let iv = spec.interval;
        let f0 = (iv.start_s * fps).round();
        let f1 = ((iv.end_s * fps).round()).min(frames as f64 - 1.0);
        if !(f0 >= 0.0 && f1 > f0) {
            report.skipped.push(format!(
                "{}: stroke {:.3}–{:.3} s covers fewer than two of its {frames} frames",
                src.input.given, iv.start_s, iv.end_s
            ));
            continue;
        }
        let (f0, f1) = (f0 as usize, f1 as usize);
        let p = match params::stroke_params(&src.track, f0, f1) {
            Ok(p) => p,
            Err(ParamsError::BadRange { .. }) => {
                report.skipped.push(format!(
                    "{}: stroke frames {f0}..={f1} outside its {frames} frames",
                    src.input.given
                ));
                continue;
            }
        };
        speeds.extend(params::stroke_speeds(&src.track, p.hand, f0, f1));
        let lead = context.min(f0);
        let trail = context.min(frames - 1 - f1);
        let m = src.motion.values();
        let motion: Vec<f32> = m[(f0 - lead) * ch..(f1 + trail + 1) * ch]
            .iter()
            .map(|&v| v as f32)
            .collect();
        let t = &src.track;
        let speaker = spec.speaker.as_deref().unwrap_or(&settings.speaker);
        rows.push((
            StrokeRow {
                source: spec.source as u32,
                speaker: speaker_id(speaker),
                label: label_id(&spec.label),
                hand: p.hand,
                start_frame: f0 as u32,
                end_frame: f1 as u32,
                duration_s: ((f1 - f0) as f64 / fps) as f32,
                raw: p.values,
                wrists: [
                    to_f32_row(&t.left.wrist[f0]),
                    to_f32_row(&t.right.wrist[f0]),
                    to_f32_row(&t.left.wrist[f1]),
                    to_f32_row(&t.right.wrist[f1]),
                ],
                context: [lead as u32, trail as u32],
            },
            motion,
        ));
    }
    if rows.is_empty() {
        return Err(IngestError::NoStrokes);
    }
    speeds.sort_by(f64::total_cmp);
    let v_max_m_s = quantile(&speeds, 0.95);

    let mut licenses: Vec<String> = Vec::new();
    let source_infos: Vec<SourceInfo> = sources
        .iter()
        .map(|s| {
            let license = settings
                .license
                .clone()
                .or_else(|| s.license_file.clone())
                .unwrap_or_else(|| "unknown (no LICENSE file found next to the source)".into());
            if !licenses.contains(&license) {
                licenses.push(license.clone());
            }
            SourceInfo {
                path: s.input.given.clone(),
                frames: s.motion.frames() as u64,
                sha256: s.sha256.clone(),
                license,
            }
        })
        .collect();
    let rest_values = first.motion.frame(0).to_vec();
    let rest_pose = RestPose {
        origin: format!("frame 0 of {}", first.input.given),
        values: rest_values,
        wrists_m: [
            first.track.left.wrist[0].to_array(),
            first.track.right.wrist[0].to_array(),
        ],
    };
    let meta = Metadata {
        schema: SCHEMA.into(),
        stroke_count: 0,
        fps,
        skeleton,
        space: first.space,
        roles: first.roles.clone(),
        parameters: Vec::new(),
        v_max_m_s,
        sources: source_infos,
        speakers,
        labels,
        license: licenses.join("; "),
        rest_pose,
        motion: MotionInfo {
            channels_per_frame: ch as u32,
            context_frames: context as u32,
            encoding: "f32 channel values of the stored skeleton per frame (positions in the \
                       skeleton's unit, rotations in degrees), context frames before and after \
                       the stroke frames"
                .into(),
        },
        build: serde_json::json!({
            "tool": concat!("expressgesture ", env!("CARGO_PKG_VERSION")),
            "context_s": settings.context_s,
            "rest_pose": "frame 0 of the first input",
            "v_max": "95th percentile of active-wrist speed samples over all strokes",
            "settings": settings.info,
        }),
    };
    let mut builder = TableBuilder::new(meta);
    builder.reserve(rows.len(), rows.iter().map(|r| r.1.len()).sum());
    for (row, motion) in &rows {
        builder.push(*row, motion)?;
    }
    report.strokes = builder.len();
    Ok((builder.finish(), report))
}

/// An annotation does not belong to any input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchError {
    /// A label the database cannot store or filter by.
    #[error(
        "annotation line {line}: label '{found}': expected 1 to 64 bytes without commas or control characters"
    )]
    BadLabel {
        /// The annotation's line.
        line: usize,
        /// The label found (its first 80 characters).
        found: String,
    },
    /// The annotation names a BVH that is not among the inputs.
    #[error(
        "annotation line {line}: {file} is not among the BVH inputs (paths in the CSV are relative to the CSV's folder)"
    )]
    NotAnInput {
        /// The annotation's line.
        line: usize,
        /// The file it names.
        file: String,
    },
    /// An annotation without a file, with several inputs.
    #[error(
        "annotation line {line} names no file, which only works with a single BVH input (found {inputs})"
    )]
    Ambiguous {
        /// The annotation's line.
        line: usize,
        /// Inputs given.
        inputs: usize,
    },
}

/// Assigns annotated strokes to the loaded sources: by `file` (compared as canonical paths), or
/// to the only source when the annotation names none (ELAN tiers, `segment` output).
///
/// # Errors
/// [`MatchError`] for an annotation that fits no input.
pub fn strokes_from_annotations(
    sources: &[LoadedSource],
    annotations: &[crate::segment::AnnotatedStroke],
) -> Result<Vec<StrokeSpec>, MatchError> {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let keys: Vec<PathBuf> = sources.iter().map(|s| canon(&s.input.path)).collect();
    annotations
        .iter()
        .map(|a| {
            let source = match &a.file {
                Some(f) => {
                    let key = canon(f);
                    keys.iter()
                        .position(|k| *k == key)
                        .ok_or_else(|| MatchError::NotAnInput {
                            line: a.line,
                            file: f.display().to_string(),
                        })?
                }
                None if sources.len() == 1 => 0,
                None => {
                    return Err(MatchError::Ambiguous {
                        line: a.line,
                        inputs: sources.len(),
                    });
                }
            };
            Ok(StrokeSpec {
                source,
                interval: StrokeInterval {
                    start_s: a.start_s,
                    end_s: a.end_s,
                    hand: a.hand.unwrap_or(crate::motion::Hand::Both),
                },
                speaker: a.speaker.clone(),
                label: match &a.label {
                    Some(l) => Some(checked_label(l, a.line)?),
                    None => None,
                },
            })
        })
        .collect()
}

/// Longest label, in bytes.
pub const MAX_LABEL_LEN: usize = 64;

/// A label as the database stores it: trimmed, 1–64 bytes, no comma (the `labels=` list
/// separator) and no control character.
fn checked_label(label: &str, line: usize) -> Result<String, MatchError> {
    let l = label.trim();
    if l.is_empty() || l.len() > MAX_LABEL_LEN || l.chars().any(|c| c == ',' || c.is_control()) {
        return Err(MatchError::BadLabel {
            line,
            found: label.chars().take(80).collect(),
        });
    }
    Ok(l.to_string())
}

/// Finds strokes automatically in every source (`segment::auto_strokes` on its wrist track),
/// in parallel, in source order.
pub fn auto_strokes(
    sources: &[LoadedSource],
    settings: &crate::segment::AutoStrokeSettings,
) -> Vec<StrokeSpec> {
    let per_source: Vec<Vec<StrokeSpec>> = sources
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            crate::segment::auto_strokes(&s.track.wrist_track(), settings)
                .into_iter()
                .map(|interval| StrokeSpec {
                    source: i,
                    interval,
                    speaker: None,
                    label: None,
                })
                .collect()
        })
        .collect();
    per_source.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_are_searched_recursively_in_sorted_order_with_paths_as_given() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("b/c")).unwrap();
        for f in ["b/z.bvh", "b/c/a.BVH", "a.bvh", "b/notes.txt"] {
            std::fs::write(dir.path().join(f), "x").unwrap();
        }
        let files = collect_inputs(&[dir.path().join("b"), dir.path().join("a.bvh")]).unwrap();
        let given: Vec<String> = files
            .iter()
            .map(|f| {
                Path::new(&f.given)
                    .strip_prefix(dir.path())
                    .unwrap()
                    .display()
                    .to_string()
            })
            .collect();
        assert_eq!(given, ["b/c/a.BVH", "b/z.bvh", "a.bvh"]);
        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            collect_inputs(&[empty.path().to_path_buf()]),
            Err(IngestError::NoInputs)
        ));
        assert!(matches!(
            collect_inputs(&[dir.path().join("missing")]),
            Err(IngestError::Io { .. })
        ));
    }

    #[test]
    fn a_licence_file_next_to_or_above_a_source_is_found() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("set/takes")).unwrap();
        std::fs::write(
            dir.path().join("set/LICENSE-CC-BY-NC-4.0.txt"),
            "\nAttribution-NonCommercial 4.0 International\n",
        )
        .unwrap();
        let l = find_license(&dir.path().join("set/takes/x.bvh")).unwrap();
        assert_eq!(
            l,
            "Attribution-NonCommercial 4.0 International (LICENSE-CC-BY-NC-4.0.txt)"
        );
    }
}
