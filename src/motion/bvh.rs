//! BVH text ⇄ [`Motion`].
//!
//! The reader takes any channel layout (any subset and order of the six channels on any joint,
//! e.g. 6 channels on every joint as in the Bandai Namco files), LF or CRLF line ends, tabs or
//! spaces, `End Site`s, joint names with spaces. Input is untrusted: every failure is a
//! [`BvhError`] with the line and column (1-based, columns in characters) and what was expected
//! there; no byte string makes it panic, and nesting depth is not limited by the call stack.
//! Motion lines must hold exactly one value per channel and their count must match `Frames:`.
//!
//! Two writers: [`write_as_read`] reproduces the structure it was given (joint order, channel
//! layout, values to the last bit), for round-trip tests; [`write`] first converts to the common
//! output layout of `docs/architecture.md` §1 ([`super::layout`]).

use std::fmt::Write as _;

use rayon::prelude::*;

use super::layout::{LayoutError, to_output_layout};
use super::{Channel, Joint, MAX_DEPTH, MAX_NODES, Motion, Skeleton, SkeletonError};

/// The shortest frame time accepted (1000 fps): motion capture runs at 30–240 fps, and the frame
/// rate sizes everything downstream (a database's fps is the default output rate).
pub const MIN_FRAME_TIME_S: f64 = 0.001;
/// The longest frame time accepted (1 fps).
pub const MAX_FRAME_TIME_S: f64 = 1.0;

/// A BVH file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("BVH line {line}, column {column}: {kind}")]
pub struct BvhError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// What was wrong.
    pub kind: BvhErrorKind,
}

/// What was wrong at a [`BvhError`]'s position.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhErrorKind {
    /// The bytes are not UTF-8 text.
    #[error("expected UTF-8 text, found an invalid byte")]
    NotUtf8,
    /// A different token (or the end of the file) where a keyword or brace belongs.
    #[error("expected {expected}, found {found}")]
    Unexpected {
        /// What the grammar allows here.
        expected: &'static str,
        /// What the file has (a token, or "end of file").
        found: String,
    },
    /// A token that should be a number.
    #[error("expected {expected}, found '{found}'")]
    BadNumber {
        /// The kind of number wanted.
        expected: &'static str,
        /// The token.
        found: String,
    },
    /// An unknown channel keyword.
    #[error("expected a channel name (Xposition … Zrotation), found '{found}'")]
    UnknownChannel {
        /// The token.
        found: String,
    },
    /// More than six channels on a joint.
    #[error("expected at most 6 channels, found {found}")]
    TooManyChannels {
        /// The declared count.
        found: u64,
    },
    /// A structural rule of the skeleton is broken.
    #[error("{0}")]
    Skeleton(SkeletonError),
    /// The skeleton declares no channels at all, so frames cannot be told apart.
    #[error("expected at least one channel in the hierarchy, found none")]
    NoChannels,
    /// A motion line with the wrong number of values.
    #[error("frame {frame}: expected {expected} values (one per channel), found {found}")]
    ValuesPerLine {
        /// 0-based frame.
        frame: usize,
        /// Channels in the hierarchy.
        expected: usize,
        /// Values on the line.
        found: usize,
    },
    /// The number of motion lines differs from `Frames:`.
    #[error("expected {declared} frames (as declared by 'Frames:'), found {found}")]
    FrameCount {
        /// The declared count.
        declared: usize,
        /// Motion lines present (counted up to the first surplus one).
        found: usize,
    },
}

struct Token<'a> {
    text: &'a str,
    line: usize,
    column: usize,
}

/// A whitespace tokenizer that knows where each token is.
struct Lexer<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
    line_start: usize,
}

impl<'a> Lexer<'a> {
    fn column_of(&self, byte: usize) -> usize {
        self.text[self.line_start..byte].chars().count() + 1
    }

    fn skip_space(&mut self) {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() && bytes[self.pos].is_ascii_whitespace() {
            if bytes[self.pos] == b'\n' {
                self.line += 1;
                self.line_start = self.pos + 1;
            }
            self.pos += 1;
        }
    }

    fn next(&mut self) -> Option<Token<'a>> {
        self.skip_space();
        let bytes = self.text.as_bytes();
        if self.pos >= bytes.len() {
            return None;
        }
        let start = self.pos;
        while self.pos < bytes.len() && !bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some(Token {
            text: &self.text[start..self.pos],
            line: self.line,
            column: self.column_of(start),
        })
    }

    /// Where the next token would start (or the end of the file).
    fn here(&mut self) -> (usize, usize) {
        self.skip_space();
        (self.line, self.column_of(self.pos))
    }

    /// The rest of the current line, trimmed (joint names may contain spaces).
    fn rest_of_line(&mut self) -> Token<'a> {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() && matches!(bytes[self.pos], b' ' | b'\t') {
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < bytes.len() && !matches!(bytes[self.pos], b'\n' | b'\r') {
            self.pos += 1;
        }
        Token {
            text: self.text[start..self.pos].trim_end(),
            line: self.line,
            column: self.column_of(start),
        }
    }

    fn error_at(&mut self, tok: Option<&Token<'_>>, kind: BvhErrorKind) -> BvhError {
        let (line, column) = match tok {
            Some(t) => (t.line, t.column),
            None => self.here(),
        };
        BvhError { line, column, kind }
    }

    fn expect(&mut self, keyword: &'static str, expected: &'static str) -> Result<(), BvhError> {
        match self.next() {
            Some(t) if t.text == keyword => Ok(()),
            other => Err(self.unexpected(other, expected)),
        }
    }

    fn unexpected(&mut self, tok: Option<Token<'_>>, expected: &'static str) -> BvhError {
        let found = match &tok {
            Some(t) => format!("'{}'", t.text),
            None => "end of file".to_string(),
        };
        self.error_at(tok.as_ref(), BvhErrorKind::Unexpected { expected, found })
    }

    fn number(&mut self, expected: &'static str) -> Result<f64, BvhError> {
        let tok = self.next();
        match &tok {
            Some(t) => parse_finite(t.text).ok_or_else(|| BvhError {
                line: t.line,
                column: t.column,
                kind: BvhErrorKind::BadNumber {
                    expected,
                    found: t.text.to_string(),
                },
            }),
            None => Err(self.unexpected(None, expected)),
        }
    }

    fn name(&mut self) -> Result<String, BvhError> {
        let t = self.rest_of_line();
        if t.text.is_empty() {
            return Err(BvhError {
                line: t.line,
                column: t.column,
                kind: BvhErrorKind::Unexpected {
                    expected: "a joint name",
                    found: "end of line".into(),
                },
            });
        }
        Ok(t.text.to_string())
    }
}

fn parse_finite(s: &str) -> Option<f64> {
    // `f64::from_str` also takes "inf" and "NaN", which no BVH exporter means.
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Parses BVH bytes.
///
/// # Errors
/// A [`BvhError`] at the first problem, with its line and column.
pub fn parse(bytes: &[u8]) -> Result<Motion, BvhError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = good.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
        // The prefix is valid UTF-8, so counting its characters is safe.
        let column = std::str::from_utf8(&good[line_start..]).map_or(1, |s| s.chars().count() + 1);
        BvhError {
            line,
            column,
            kind: BvhErrorKind::NotUtf8,
        }
    })?;
    parse_str(text)
}

/// Parses BVH text.
///
/// # Errors
/// A [`BvhError`] at the first problem, with its line and column.
pub fn parse_str(text: &str) -> Result<Motion, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lx = Lexer {
        text,
        pos: 0,
        line: 1,
        line_start: 0,
    };
    lx.expect("HIERARCHY", "'HIERARCHY'")?;
    lx.expect("ROOT", "'ROOT'")?;
    let root_name = lx.name()?;
    let (joints, skeleton_end) = parse_hierarchy(&mut lx, root_name)?;
    let skeleton = Skeleton::new(joints).map_err(|e| BvhError {
        line: skeleton_end.0,
        column: skeleton_end.1,
        kind: BvhErrorKind::Skeleton(e),
    })?;
    if skeleton.channel_count() == 0 {
        return Err(BvhError {
            line: skeleton_end.0,
            column: skeleton_end.1,
            kind: BvhErrorKind::NoChannels,
        });
    }
    lx.expect("MOTION", "'MOTION' after the hierarchy")?;
    lx.expect("Frames:", "'Frames:'")?;
    let frames_tok = lx.next();
    let declared: usize = match &frames_tok {
        Some(t) => t.text.parse().map_err(|_| BvhError {
            line: t.line,
            column: t.column,
            kind: BvhErrorKind::BadNumber {
                expected: "a frame count (non-negative integer)",
                found: t.text.to_string(),
            },
        })?,
        None => return Err(lx.unexpected(None, "a frame count")),
    };
    lx.expect("Frame", "'Frame Time:'")?;
    lx.expect("Time:", "'Frame Time:'")?;
    let tok = lx.next();
    let frame_time_s = match &tok {
        Some(t) => parse_finite(t.text)
            .filter(|v| (MIN_FRAME_TIME_S..=MAX_FRAME_TIME_S).contains(v))
            .ok_or_else(|| BvhError {
                line: t.line,
                column: t.column,
                kind: BvhErrorKind::BadNumber {
                    expected: "a frame time from 0.001 to 1 s (1 to 1000 frames per second)",
                    found: t.text.to_string(),
                },
            })?,
        None => return Err(lx.unexpected(None, "a frame time")),
    };
    let rest_line = lx.rest_of_line();
    if !rest_line.text.is_empty() {
        return Err(BvhError {
            line: rest_line.line,
            column: rest_line.column,
            kind: BvhErrorKind::Unexpected {
                expected: "end of line after the frame time",
                found: format!("'{}'", rest_line.text),
            },
        });
    }
    let values = parse_frames(&text[lx.pos..], lx.line, declared, skeleton.channel_count())?;
    Motion::new(skeleton, frame_time_s, values).map_err(|e| BvhError {
        line: lx.line,
        column: 1,
        kind: BvhErrorKind::Unexpected {
            expected: "motion data matching the hierarchy",
            found: e.to_string(),
        },
    })
}

/// Refuses the node that token `t` opens when the hierarchy already has `nodes` nodes and the
/// node would sit below `depth` open ones: the limits of [`Skeleton::new`], checked as the file
/// is read so that the error has a line and a hostile file is not read to its end.
fn check_size(t: &Token<'_>, nodes: usize, depth: usize) -> Result<(), BvhError> {
    let (what, limit) = if nodes >= MAX_NODES {
        ("joints and end sites", MAX_NODES)
    } else if depth >= MAX_DEPTH {
        ("levels of joint nesting", MAX_DEPTH)
    } else {
        return Ok(());
    };
    Err(BvhError {
        line: t.line,
        column: t.column,
        kind: BvhErrorKind::Skeleton(SkeletonError::TooLarge { what, limit }),
    })
}

fn parse_hierarchy(
    lx: &mut Lexer<'_>,
    root_name: String,
) -> Result<(Vec<Joint>, (usize, usize)), BvhError> {
    let mut joints = vec![Joint {
        name: root_name,
        parent: None,
        offset: [0.0; 3],
        channels: Vec::new(),
        end_site: false,
    }];
    let mut has_offset = vec![false];
    lx.expect("{", "'{' after the joint name")?;
    // An explicit stack instead of recursion: a hostile file can nest arbitrarily deep.
    let mut open = vec![0usize];
    while let Some(&node) = open.last() {
        let tok = lx.next();
        let Some(t) = tok else {
            return Err(lx.unexpected(None, "OFFSET, CHANNELS, JOINT, End Site or '}'"));
        };
        match t.text {
            "OFFSET" => {
                if has_offset[node] {
                    return Err(lx.unexpected(Some(t), "CHANNELS, JOINT, End Site or '}'"));
                }
                let mut o = [0.0; 3];
                for v in &mut o {
                    *v = lx.number("an OFFSET coordinate (number)")?;
                }
                joints[node].offset = o;
                has_offset[node] = true;
            }
            "CHANNELS" if !joints[node].end_site => {
                if !joints[node].channels.is_empty() {
                    return Err(lx.unexpected(Some(t), "JOINT, End Site or '}'"));
                }
                let count_tok = lx.next();
                let n: u64 = match &count_tok {
                    Some(c) => c.text.parse().map_err(|_| BvhError {
                        line: c.line,
                        column: c.column,
                        kind: BvhErrorKind::BadNumber {
                            expected: "a channel count (0 to 6)",
                            found: c.text.to_string(),
                        },
                    })?,
                    None => return Err(lx.unexpected(None, "a channel count")),
                };
                if n > 6 {
                    let c = count_tok.expect("count token was present");
                    return Err(BvhError {
                        line: c.line,
                        column: c.column,
                        kind: BvhErrorKind::TooManyChannels { found: n },
                    });
                }
                for _ in 0..n {
                    let ct = lx.next();
                    let Some(ct) = ct else {
                        return Err(lx.unexpected(None, "a channel name"));
                    };
                    let c = Channel::parse(ct.text).ok_or_else(|| BvhError {
                        line: ct.line,
                        column: ct.column,
                        kind: BvhErrorKind::UnknownChannel {
                            found: ct.text.to_string(),
                        },
                    })?;
                    if joints[node].channels.contains(&c) {
                        return Err(BvhError {
                            line: ct.line,
                            column: ct.column,
                            kind: BvhErrorKind::Skeleton(SkeletonError::DuplicateChannel {
                                name: joints[node].name.clone(),
                                channel: c.name(),
                            }),
                        });
                    }
                    joints[node].channels.push(c);
                }
            }
            "JOINT" if !joints[node].end_site => {
                check_size(&t, joints.len(), open.len())?;
                let name = lx.name()?;
                lx.expect("{", "'{' after the joint name")?;
                joints.push(Joint {
                    name,
                    parent: Some(node),
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    end_site: false,
                });
                has_offset.push(false);
                open.push(joints.len() - 1);
            }
            "End" if !joints[node].end_site => {
                check_size(&t, joints.len(), open.len())?;
                lx.expect("Site", "'Site' after 'End'")?;
                lx.expect("{", "'{' after 'End Site'")?;
                joints.push(Joint {
                    name: String::new(),
                    parent: Some(node),
                    offset: [0.0; 3],
                    channels: Vec::new(),
                    end_site: true,
                });
                has_offset.push(false);
                open.push(joints.len() - 1);
            }
            "}" => {
                if !has_offset[node] {
                    return Err(lx.unexpected(Some(t), "OFFSET before '}'"));
                }
                open.pop();
            }
            _ => {
                let expected = if joints[node].end_site {
                    "OFFSET or '}' inside End Site"
                } else {
                    "OFFSET, CHANNELS, JOINT, End Site or '}'"
                };
                return Err(lx.unexpected(Some(t), expected));
            }
        }
    }
    let end = lx.here();
    Ok((joints, end))
}

fn parse_frames(
    motion: &str,
    first_line: usize,
    declared: usize,
    channels: usize,
) -> Result<Vec<f64>, BvhError> {
    // Never trust the declared count for the allocation: a 10-byte file may claim 10^12 frames.
    let mut values = Vec::with_capacity(declared.saturating_mul(channels).min(motion.len() / 2));
    let mut frame = 0usize;
    let mut line_no = first_line;
    for raw in motion.split('\n') {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let this_line = line_no;
        line_no += 1;
        if line.trim().is_empty() {
            continue;
        }
        let col_of = |tok: &str| {
            line[..tok.as_ptr() as usize - line.as_ptr() as usize]
                .chars()
                .count()
                + 1
        };
        if frame == declared {
            let first = line.split_ascii_whitespace().next().unwrap_or(line);
            return Err(BvhError {
                line: this_line,
                column: col_of(first),
                kind: BvhErrorKind::FrameCount {
                    declared,
                    found: declared + 1,
                },
            });
        }
        let mut count = 0;
        for tok in line.split_ascii_whitespace() {
            count += 1;
            if count > channels {
                continue;
            }
            let v = parse_finite(tok).ok_or_else(|| BvhError {
                line: this_line,
                column: col_of(tok),
                kind: BvhErrorKind::BadNumber {
                    expected: "a channel value (finite number)",
                    found: tok.to_string(),
                },
            })?;
            values.push(v);
        }
        if count != channels {
            return Err(BvhError {
                line: this_line,
                column: line.chars().count() + 1,
                kind: BvhErrorKind::ValuesPerLine {
                    frame,
                    expected: channels,
                    found: count,
                },
            });
        }
        frame += 1;
    }
    if frame != declared {
        return Err(BvhError {
            line: line_no.saturating_sub(1).max(first_line),
            column: 1,
            kind: BvhErrorKind::FrameCount {
                declared,
                found: frame,
            },
        });
    }
    Ok(values)
}

/// Writes `motion` exactly as it is laid out: same joints, channels and values (shortest
/// round-trip decimal form, so reading the output gives back the same bits).
pub fn write_as_read(motion: &Motion) -> String {
    let skeleton = motion.skeleton();
    let mut out = String::with_capacity(64 * skeleton.len() + motion.values().len() * 10);
    out.push_str("HIERARCHY\n");
    write_node(&mut out, skeleton, 0, 0);
    out.push_str("MOTION\n");
    let _ = writeln!(out, "Frames: {}", motion.frames());
    let _ = writeln!(out, "Frame Time: {}", motion.frame_time_s());
    // Formatting the numbers is most of the work (about 0.2 µs each); blocks of frames are
    // formatted in parallel and joined in order, so the text is the same as sequentially.
    let channels = skeleton.channel_count();
    let blocks: Vec<String> = (0..motion.frames().div_ceil(FRAMES_PER_BLOCK))
        .into_par_iter()
        .map_init(
            || vec![(0, String::new()); channels],
            |texts, b| {
                let frames = b * FRAMES_PER_BLOCK..motion.frames().min((b + 1) * FRAMES_PER_BLOCK);
                let mut text = String::with_capacity(frames.len() * channels * 12);
                for f in frames {
                    write_frame(&mut text, motion.frame(f), texts);
                }
                text
            },
        )
        .collect();
    for block in &blocks {
        out.push_str(block);
    }
    out
}

/// Frames formatted per parallel task by [`write_as_read`].
const FRAMES_PER_BLOCK: usize = 64;

/// One MOTION line: the channel values separated by spaces. `texts` holds each channel's last
/// value (its bits) and its text: a channel that holds still (much of a body, every frame) is
/// copied rather than formatted again.
fn write_frame(out: &mut String, values: &[f64], texts: &mut [(u64, String)]) {
    for (i, (v, (bits, text))) in values.iter().zip(texts.iter_mut()).enumerate() {
        if i > 0 {
            out.push(' ');
        }
        // A formatted value is never empty, so an empty text is one not yet written.
        if text.is_empty() || v.to_bits() != *bits {
            text.clear();
            // `{}` on f64 prints the shortest string that parses back to the same value.
            let _ = write!(text, "{v}");
            *bits = v.to_bits();
        }
        out.push_str(text);
    }
    out.push('\n');
}

/// Writes `motion` in the common output layout (`docs/architecture.md` §1).
///
/// # Errors
/// [`LayoutError`] when a non-root joint's position channels move (no constant bone length).
pub fn write(motion: &Motion) -> Result<String, LayoutError> {
    Ok(write_as_read(&to_output_layout(motion)?))
}

fn write_node(out: &mut String, skeleton: &Skeleton, root: usize, depth0: usize) {
    // An explicit stack, as in the reader: a valid hierarchy can still be very deep.
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); skeleton.len()];
    for (i, j) in skeleton.joints().iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    enum Step {
        Open(usize, usize),
        Close(usize),
    }
    let mut stack = vec![Step::Open(root, depth0)];
    while let Some(step) = stack.pop() {
        match step {
            Step::Close(depth) => {
                let pad = "\t".repeat(depth);
                let _ = writeln!(out, "{pad}}}");
            }
            Step::Open(node, depth) => {
                let j = &skeleton.joints()[node];
                let pad = "\t".repeat(depth);
                if j.end_site {
                    let _ = writeln!(out, "{pad}End Site");
                } else if j.parent.is_none() {
                    let _ = writeln!(out, "{pad}ROOT {}", j.name);
                } else {
                    let _ = writeln!(out, "{pad}JOINT {}", j.name);
                }
                let _ = writeln!(out, "{pad}{{");
                let _ = writeln!(
                    out,
                    "{pad}\tOFFSET {} {} {}",
                    j.offset[0], j.offset[1], j.offset[2]
                );
                if !j.end_site {
                    let _ = write!(out, "{pad}\tCHANNELS {}", j.channels.len());
                    for c in &j.channels {
                        let _ = write!(out, " {}", c.name());
                    }
                    out.push('\n');
                }
                stack.push(Step::Close(depth));
                for &c in children[node].iter().rev() {
                    stack.push(Step::Open(c, depth + 1));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Left Arm\n\t{\n\t\tOFFSET 10 0 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 5 0 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n0 90 0 0 0 0 10 20 30\n1 91 0 1.5 -2 3 11 21 31\n";

    #[test]
    fn a_small_file_is_read_with_names_channels_and_values() {
        let m = parse(SMALL.as_bytes()).unwrap();
        assert_eq!(m.frames(), 2);
        assert_eq!(m.skeleton().joint_count(), 2);
        assert_eq!(m.skeleton().end_site_count(), 1);
        assert_eq!(m.skeleton().joints()[1].name, "Left Arm");
        assert_eq!(m.frame(1)[3], 1.5);
        assert_eq!(m.frame_time_s(), 0.0333333);
    }

    #[test]
    fn crlf_and_spaces_read_the_same_as_lf_and_tabs() {
        let crlf = SMALL.replace('\t', "  ").replace('\n', "\r\n");
        assert_eq!(
            parse(crlf.as_bytes()).unwrap(),
            parse(SMALL.as_bytes()).unwrap()
        );
    }

    #[test]
    fn held_channels_are_written_as_each_value_formatted_anew() {
        // Values that repeat, change, change sign at zero and come back, over more than one
        // block of frames.
        let frames = 2 * FRAMES_PER_BLOCK + 3;
        let base = parse(SMALL.as_bytes()).unwrap();
        let values: Vec<f64> = (0..frames * 9)
            .map(|i| match (i % 9, i / 9) {
                (0, _) => 1.0 / 3.0,
                (1, f) if f % 5 == 0 => -0.0,
                (1, _) => 0.0,
                (2, f) => (f / 7) as f64 * 1e-7,
                (_, f) => (f % 3) as f64 + 0.1,
            })
            .collect();
        let m = Motion::new(base.skeleton().clone(), 0.01, values.clone()).unwrap();
        let text = write_as_read(&m);
        let motion = text.split("Frame Time: 0.01\n").nth(1).unwrap();
        let expected: String = values
            .chunks(9)
            .map(|f| {
                f.iter()
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
                    .join(" ")
                    + "\n"
            })
            .collect();
        assert_eq!(motion, expected);
    }

    #[test]
    fn writing_what_was_read_gives_the_same_motion_back() {
        let m = parse(SMALL.as_bytes()).unwrap();
        let again = parse(write_as_read(&m).as_bytes()).unwrap();
        assert_eq!(m, again);
    }

    #[test]
    fn a_bad_number_is_reported_at_its_line_and_column() {
        let bad = SMALL.replace("1.5", "x.5");
        let e = parse(bad.as_bytes()).unwrap_err();
        assert_eq!((e.line, e.column), (20, 8));
        assert!(matches!(e.kind, BvhErrorKind::BadNumber { .. }), "{e}");
    }

    #[test]
    fn a_missing_value_names_the_frame_and_the_counts() {
        let bad = SMALL.replace(" 31\n", "\n");
        let e = parse(bad.as_bytes()).unwrap_err();
        assert_eq!(e.line, 20);
        assert_eq!(
            e.kind,
            BvhErrorKind::ValuesPerLine {
                frame: 1,
                expected: 9,
                found: 8
            }
        );
    }

    #[test]
    fn fewer_frames_than_declared_is_an_error() {
        let bad = SMALL.replace("Frames: 2", "Frames: 3");
        let e = parse(bad.as_bytes()).unwrap_err();
        assert_eq!(
            e.kind,
            BvhErrorKind::FrameCount {
                declared: 3,
                found: 2
            }
        );
    }

    #[test]
    fn a_missing_closing_brace_says_what_was_expected() {
        let bad = SMALL.replacen("\t}\n}\n", "\t}\n", 1);
        let e = parse(bad.as_bytes()).unwrap_err();
        assert_eq!(e.line, 15);
        assert!(e.to_string().contains("found 'MOTION'"), "{e}");
    }

    #[test]
    fn invalid_utf8_is_located() {
        let mut b = SMALL.as_bytes().to_vec();
        b[4] = 0xff;
        let e = parse(&b).unwrap_err();
        assert_eq!((e.line, e.column, e.kind), (1, 5, BvhErrorKind::NotUtf8));
    }

    /// A chain of `depth` joints under the root, each with an end site at the bottom, plus
    /// `flat` siblings of the root's first child.
    fn hierarchy(depth: usize, flat: usize) -> String {
        let mut s = String::from("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
        for _ in 0..flat {
            s.push_str("End Site\n{\nOFFSET 0 0 0\n}\n");
        }
        for _ in 0..depth {
            s.push_str("JOINT b\n{\nOFFSET 0 0 0\n");
        }
        s.push_str("End Site\n{\nOFFSET 0 0 0\n}\n");
        s.push_str(&"}\n".repeat(depth + 1));
        s.push_str("MOTION\nFrames: 1\nFrame Time: 0.01\n0\n");
        s
    }

    #[test]
    fn hierarchies_beyond_the_size_limits_are_refused() {
        // The root, 62 joints and an end site are 64 levels; the root and 64 joints are 65.
        assert!(parse(hierarchy(MAX_DEPTH - 2, 0).as_bytes()).is_ok());
        let e = parse(hierarchy(MAX_DEPTH, 0).as_bytes()).unwrap_err();
        assert!(e.to_string().contains("levels of joint nesting"), "{e}");
        // Root, one end site under it per `flat`, and the chain's one end site.
        assert!(parse(hierarchy(0, MAX_NODES - 2).as_bytes()).is_ok());
        let e = parse(hierarchy(0, MAX_NODES - 1).as_bytes()).unwrap_err();
        assert_eq!(
            e.kind,
            BvhErrorKind::Skeleton(SkeletonError::TooLarge {
                what: "joints and end sites",
                limit: MAX_NODES
            })
        );
    }

    #[test]
    fn frame_times_outside_1_to_1000_fps_are_refused() {
        for (time, ok) in [
            ("0.001", true),
            ("1", true),
            ("0.000999", false),
            ("1e-300", false),
            ("1.5", false),
        ] {
            let text = hierarchy(0, 0).replace("Frame Time: 0.01", &format!("Frame Time: {time}"));
            assert_eq!(parse(text.as_bytes()).is_ok(), ok, "{time}");
        }
    }

    #[test]
    fn deep_nesting_does_not_overflow_the_stack() {
        let mut s = String::from("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
        for _ in 0..200_000 {
            s.push_str("JOINT b\n{\nOFFSET 0 0 0\n");
        }
        assert!(parse(s.as_bytes()).is_err());
    }
}
