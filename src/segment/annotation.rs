//! Stroke annotations made by people: an annotation CSV or an ELAN `.eaf` tier → [`AnnotatedStroke`]s.
//!
//! The CSV form is `file,start_s,end_s[,hand,speaker,label]` with a header row
//! (`docs/architecture.md` §3): columns are found by name, `file` is relative to the CSV's folder,
//! times are seconds. Without a `file` column the same reader takes exactly what
//! `expressgesture segment` prints (`start_s,end_s,hand`), the strokes of a single BVH. The ELAN
//! form reads one named tier of an EAF document: its time slots are milliseconds, each annotation
//! becomes a stroke, and annotations of a dependent (symbolic) tier take the times of the
//! annotation they refer to.
//!
//! Both inputs are untrusted. Every way they can be wrong is an [`AnnotationError`] that names
//! the line (and column where one applies) and what was expected against what was found; no
//! byte string makes this module panic.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use super::Hand;
use crate::csv_records::{Field, Records, SyntaxError};

/// One stroke as a person annotated it.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotatedStroke {
    /// The BVH the stroke belongs to. From a CSV with a `file` column it is that cell, joined to
    /// the CSV's folder by [`read_annotation_csv`]; `None` for the `segment` output form and for
    /// ELAN tiers (whose media is not the motion file).
    pub file: Option<PathBuf>,
    /// Start of the stroke, seconds on the file's time base.
    pub start_s: f64,
    /// End of the stroke, seconds; always greater than `start_s`.
    pub end_s: f64,
    /// The hand, when the annotation says.
    pub hand: Option<Hand>,
    /// The speaker, when the annotation says (CSV `speaker`, the ELAN tier's `PARTICIPANT`).
    pub speaker: Option<String>,
    /// Free text (CSV `label`, the ELAN annotation value), when not empty.
    pub label: Option<String>,
    /// The 1-based line of the input the stroke came from, for messages further on.
    pub line: usize,
}

/// Why an annotation file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum AnnotationError {
    /// The file could not be read at all.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file asked for.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The content is malformed at a known place.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// The ELAN document has no tier of the requested name.
    #[error(
        "ELAN tier `{wanted}` not found; tiers present: {}",
        list_or_none(present)
    )]
    UnknownTier {
        /// The tier asked for.
        wanted: String,
        /// The tier names in the document, in document order.
        present: Vec<String>,
    },
}

fn list_or_none(names: &[String]) -> String {
    if names.is_empty() {
        "none".to_owned()
    } else {
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A malformed annotation at `line` (and `column`, 1-based characters, where it applies).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ParseError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column in characters, when the problem is at a particular place in the line.
    pub column: Option<usize>,
    /// What was wrong.
    pub kind: ParseErrorKind,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.column {
            Some(column) => write!(f, "line {}, column {column}: {}", self.line, self.kind),
            None => write!(f, "line {}: {}", self.line, self.kind),
        }
    }
}

/// The ways an annotation can be malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParseErrorKind {
    /// The bytes are not UTF-8 text.
    #[error("expected UTF-8 text, found invalid bytes")]
    NotUtf8,
    /// There is no header row.
    #[error("expected a header row `file,start_s,end_s[,hand,speaker,label]`, found an empty file")]
    Empty,
    /// A required column is missing from the header.
    #[error("header has no `{name}` column (expected `file,start_s,end_s[,hand,speaker,label]`)")]
    MissingColumn {
        /// The column's name.
        name: &'static str,
    },
    /// The header names a column this format does not have.
    #[error("unknown column `{found}` (expected file, start_s, end_s, hand, speaker, label)")]
    UnknownColumn {
        /// The header cell.
        found: String,
    },
    /// The header names a column twice.
    #[error("column `{name}` appears twice in the header")]
    DuplicateColumn {
        /// The column's name.
        name: String,
    },
    /// A row has a different number of cells than the header.
    #[error("expected {expected} fields as in the header, found {found}")]
    FieldCount {
        /// Cells in the header.
        expected: usize,
        /// Cells in this row.
        found: usize,
    },
    /// A quoted cell is never closed.
    #[error("quoted field is never closed")]
    UnterminatedQuote,
    /// Text follows a closing quote.
    #[error("expected `,` or a line end after a closing quote, found `{found}`")]
    CharAfterQuote {
        /// The character found.
        found: char,
    },
    /// A time cell is not a number.
    #[error("{field}: expected a number of seconds, found `{found}`")]
    BadNumber {
        /// The column.
        field: &'static str,
        /// The cell's text.
        found: String,
    },
    /// A time is infinite, NaN or negative.
    #[error("{field}: expected a finite time ≥ 0, found {found}")]
    BadTime {
        /// The column or attribute.
        field: &'static str,
        /// The value.
        found: f64,
    },
    /// A stroke does not end after it starts.
    #[error("expected start < end, found start {start_s} s and end {end_s} s")]
    EmptyInterval {
        /// Start, seconds.
        start_s: f64,
        /// End, seconds.
        end_s: f64,
    },
    /// A hand cell is not one of the three hands.
    #[error("hand: expected `left`, `right`, `both` or empty, found `{found}`")]
    BadHand {
        /// The cell's text.
        found: String,
    },
    /// A `file` cell is empty.
    #[error("file: expected a BVH path, found an empty cell")]
    EmptyFile,
    /// The XML is malformed.
    #[error("malformed XML: {message}")]
    Xml {
        /// What the XML reader said.
        message: String,
    },
    /// An element lacks an attribute it needs.
    #[error("<{element}> has no {attribute} attribute")]
    MissingAttribute {
        /// The element.
        element: &'static str,
        /// The attribute.
        attribute: &'static str,
    },
    /// A `TIME_VALUE` is not a whole number of milliseconds.
    #[error("TIME_VALUE: expected milliseconds (a whole number ≥ 0), found `{found}`")]
    BadTimeValue {
        /// The attribute's text.
        found: String,
    },
    /// An annotation refers to a time slot the document does not define.
    #[error("time slot `{id}` is not defined in <TIME_ORDER>")]
    UnknownTimeSlot {
        /// The slot id.
        id: String,
    },
    /// An annotation's time slot has no time (ELAN's unaligned slots).
    #[error("time slot `{id}` has no TIME_VALUE (unaligned); align the annotation in ELAN")]
    UnalignedTimeSlot {
        /// The slot id.
        id: String,
    },
    /// A reference annotation points at an annotation that does not exist, or in a loop.
    #[error("ANNOTATION_REF `{id}` does not lead to a time-aligned annotation")]
    BadAnnotationRef {
        /// The referenced id.
        id: String,
    },
}

impl ParseError {
    fn at(line: usize, column: usize, kind: ParseErrorKind) -> Self {
        Self {
            line,
            column: Some(column),
            kind,
        }
    }

    fn at_field(field: &Field, kind: ParseErrorKind) -> Self {
        Self::at(field.line, field.column, kind)
    }
}

impl From<SyntaxError> for ParseError {
    fn from(e: SyntaxError) -> Self {
        match e {
            SyntaxError::UnterminatedQuote { line, column } => {
                Self::at(line, column, ParseErrorKind::UnterminatedQuote)
            }
            SyntaxError::CharAfterQuote {
                line,
                column,
                found,
            } => Self::at(line, column, ParseErrorKind::CharAfterQuote { found }),
        }
    }
}

/// Parses a hand name as written in annotations and in `segment` output (case-insensitive).
pub fn parse_hand(text: &str) -> Option<Hand> {
    match text.trim().to_ascii_lowercase().as_str() {
        "left" => Some(Hand::Left),
        "right" => Some(Hand::Right),
        "both" => Some(Hand::Both),
        _ => None,
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Column {
    File,
    Start,
    End,
    Hand,
    Speaker,
    Label,
}

const COLUMNS: [(&str, Column); 6] = [
    ("file", Column::File),
    ("start_s", Column::Start),
    ("end_s", Column::End),
    ("hand", Column::Hand),
    ("speaker", Column::Speaker),
    ("label", Column::Label),
];

/// Reads an annotation CSV file; `file` cells are joined to the CSV's folder.
///
/// # Errors
/// [`AnnotationError::Io`] when the file cannot be read, [`AnnotationError::Parse`] as for
/// [`parse_annotation_csv`].
pub fn read_annotation_csv(path: &Path) -> Result<Vec<AnnotatedStroke>, AnnotationError> {
    let bytes = std::fs::read(path).map_err(|source| AnnotationError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut strokes = parse_annotation_csv(&bytes)?;
    let folder = path.parent().unwrap_or(Path::new(""));
    for stroke in &mut strokes {
        if let Some(file) = stroke.file.take() {
            stroke.file = Some(folder.join(file));
        }
    }
    Ok(strokes)
}

/// Parses annotation CSV bytes. `file` cells are returned as written.
///
/// The header names the columns (any order): `start_s` and `end_s` are required; `file`,
/// `hand`, `speaker` and `label` are optional; any other name is an error. Blank lines are
/// skipped; empty `hand`, `speaker` and `label` cells mean "not given".
///
/// # Errors
/// A [`ParseError`] with the line and column of the first problem.
pub fn parse_annotation_csv(bytes: &[u8]) -> Result<Vec<AnnotatedStroke>, ParseError> {
    let text = std::str::from_utf8(bytes).map_err(|e| utf8_error(bytes, e))?;
    let mut records = Records::new(text);
    let header = match records.next_filled_record() {
        None => {
            return Err(ParseError {
                line: 1,
                column: None,
                kind: ParseErrorKind::Empty,
            });
        }
        Some(record) => header_columns(record?)?,
    };
    let mut strokes = Vec::new();
    while let Some(record) = records.next_filled_record() {
        strokes.push(parse_row(&header.0, record?)?);
    }
    Ok(strokes)
}

fn utf8_error(bytes: &[u8], e: std::str::Utf8Error) -> ParseError {
    let good = &bytes[..e.valid_up_to()];
    let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
    let line_start = good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let column = 1 + String::from_utf8_lossy(&good[line_start..]).chars().count();
    ParseError::at(line, column, ParseErrorKind::NotUtf8)
}

struct Header(Vec<Column>);

fn header_columns(record: &[Field]) -> Result<Header, ParseError> {
    let mut columns = Vec::with_capacity(record.len());
    for field in record {
        let name = field.text.trim();
        let column = COLUMNS
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|&(_, c)| c)
            .ok_or_else(|| {
                ParseError::at_field(
                    field,
                    ParseErrorKind::UnknownColumn {
                        found: name.to_owned(),
                    },
                )
            })?;
        if columns.contains(&column) {
            return Err(ParseError::at_field(
                field,
                ParseErrorKind::DuplicateColumn {
                    name: name.to_owned(),
                },
            ));
        }
        columns.push(column);
    }
    for (name, required) in [("start_s", Column::Start), ("end_s", Column::End)] {
        if !columns.contains(&required) {
            return Err(ParseError {
                line: record[0].line,
                column: None,
                kind: ParseErrorKind::MissingColumn { name },
            });
        }
    }
    Ok(Header(columns))
}

fn parse_row(header: &[Column], record: &[Field]) -> Result<AnnotatedStroke, ParseError> {
    let line = record[0].line;
    if record.len() != header.len() {
        return Err(ParseError {
            line,
            column: None,
            kind: ParseErrorKind::FieldCount {
                expected: header.len(),
                found: record.len(),
            },
        });
    }
    let mut stroke = AnnotatedStroke {
        file: None,
        start_s: f64::NAN,
        end_s: f64::NAN,
        hand: None,
        speaker: None,
        label: None,
        line,
    };
    let mut end_field = &record[0];
    for (column, field) in header.iter().zip(record) {
        let text = field.text.trim();
        match column {
            Column::File => {
                if text.is_empty() {
                    return Err(ParseError::at_field(field, ParseErrorKind::EmptyFile));
                }
                stroke.file = Some(PathBuf::from(text));
            }
            Column::Start => stroke.start_s = seconds(field, "start_s")?,
            Column::End => {
                stroke.end_s = seconds(field, "end_s")?;
                end_field = field;
            }
            Column::Hand => {
                if !text.is_empty() {
                    stroke.hand = Some(parse_hand(text).ok_or_else(|| {
                        ParseError::at_field(
                            field,
                            ParseErrorKind::BadHand {
                                found: text.to_owned(),
                            },
                        )
                    })?);
                }
            }
            Column::Speaker => stroke.speaker = non_empty(text),
            Column::Label => stroke.label = non_empty(text),
        }
    }
    if stroke.start_s >= stroke.end_s {
        return Err(ParseError::at_field(
            end_field,
            ParseErrorKind::EmptyInterval {
                start_s: stroke.start_s,
                end_s: stroke.end_s,
            },
        ));
    }
    Ok(stroke)
}

fn non_empty(text: &str) -> Option<String> {
    (!text.is_empty()).then(|| text.to_owned())
}

fn seconds(field: &Field, name: &'static str) -> Result<f64, ParseError> {
    let text = field.text.trim();
    let value: f64 = text.parse().map_err(|_| {
        ParseError::at_field(
            field,
            ParseErrorKind::BadNumber {
                field: name,
                found: text.to_owned(),
            },
        )
    })?;
    if !value.is_finite() || value < 0.0 {
        return Err(ParseError::at_field(
            field,
            ParseErrorKind::BadTime {
                field: name,
                found: value,
            },
        ));
    }
    Ok(value)
}

/// Reads the annotations of one tier of an ELAN `.eaf` file.
///
/// # Errors
/// [`AnnotationError::Io`] when the file cannot be read; otherwise as for [`parse_eaf`].
pub fn read_eaf(path: &Path, tier: &str) -> Result<Vec<AnnotatedStroke>, AnnotationError> {
    let bytes = std::fs::read(path).map_err(|source| AnnotationError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_eaf(&bytes, tier)
}

/// Parses an ELAN document and returns the annotations of the tier named `tier` (exact,
/// case-sensitive), in time order.
///
/// Time slots are milliseconds. An alignable annotation spans its two time slots; a reference
/// annotation spans the annotation it refers to. The annotation value becomes the `label`, the
/// tier's `PARTICIPANT` the `speaker`; `file` and `hand` are `None`.
///
/// # Errors
/// [`AnnotationError::UnknownTier`] listing the tiers present when there is no such tier;
/// [`AnnotationError::Parse`] for malformed XML or annotations, with the line and column.
pub fn parse_eaf(bytes: &[u8], tier: &str) -> Result<Vec<AnnotatedStroke>, AnnotationError> {
    let text = std::str::from_utf8(bytes).map_err(|e| utf8_error(bytes, e))?;
    let doc = eaf::Document::parse(text)?;
    let Some(wanted) = doc.tiers.iter().find(|t| t.id == tier) else {
        return Err(AnnotationError::UnknownTier {
            wanted: tier.to_owned(),
            present: doc.tiers.iter().map(|t| t.id.clone()).collect(),
        });
    };
    let position = eaf::LineIndex::new(text);
    let mut strokes = Vec::with_capacity(wanted.annotations.len());
    for annotation in &wanted.annotations {
        let (line, column) = position.line_column(annotation.offset);
        let at = |kind| ParseError::at(line, column, kind);
        let (slot1, slot2) = doc.slots_of(annotation).map_err(at)?;
        let start_s = doc.slot_time_s(slot1).map_err(at)?;
        let end_s = doc.slot_time_s(slot2).map_err(at)?;
        if start_s >= end_s {
            return Err(at(ParseErrorKind::EmptyInterval { start_s, end_s }).into());
        }
        strokes.push(AnnotatedStroke {
            file: None,
            start_s,
            end_s,
            hand: None,
            speaker: wanted.participant.clone(),
            label: non_empty(annotation.value.trim()),
            line,
        });
    }
    strokes.sort_by(|a, b| a.start_s.total_cmp(&b.start_s).then(a.line.cmp(&b.line)));
    Ok(strokes)
}

/// The subset of the EAF schema that strokes need: time slots, tiers, annotations.
mod eaf {
    use super::{HashMap, ParseError, ParseErrorKind};
    use quick_xml::Reader;
    use quick_xml::events::{BytesStart, Event};

    pub(super) enum Target {
        Slots(String, String),
        Ref(String),
    }

    pub(super) struct Annotation {
        pub id: String,
        pub target: Target,
        pub value: String,
        /// Byte offset of the annotation element, for messages.
        pub offset: usize,
    }

    pub(super) struct Tier {
        pub id: String,
        pub participant: Option<String>,
        pub annotations: Vec<Annotation>,
    }

    pub(super) struct Document {
        /// Slot id → time in ms, `None` for an unaligned slot.
        slots: HashMap<String, Option<u64>>,
        pub tiers: Vec<Tier>,
        /// Annotation id → (tier index, annotation index), over every tier.
        by_id: HashMap<String, (usize, usize)>,
    }

    /// Byte offset → line and column, for error messages.
    pub(super) struct LineIndex<'a> {
        text: &'a str,
    }

    impl<'a> LineIndex<'a> {
        pub fn new(text: &'a str) -> Self {
            Self { text }
        }

        pub fn line_column(&self, offset: usize) -> (usize, usize) {
            let mut offset = offset.min(self.text.len());
            while !self.text.is_char_boundary(offset) {
                offset -= 1;
            }
            let before = &self.text[..offset];
            let line = 1 + before.bytes().filter(|&b| b == b'\n').count();
            let start = before.rfind('\n').map_or(0, |i| i + 1);
            (line, 1 + before[start..].chars().count())
        }
    }

    fn attr(
        e: &BytesStart<'_>,
        name: &str,
        at: &dyn Fn(ParseErrorKind) -> ParseError,
    ) -> Result<Option<String>, ParseError> {
        for a in e.attributes() {
            let a = a.map_err(|err| {
                at(ParseErrorKind::Xml {
                    message: err.to_string(),
                })
            })?;
            if a.key.as_ref() == name {
                let value = a
                    .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .map_err(|err| {
                        at(ParseErrorKind::Xml {
                            message: err.to_string(),
                        })
                    })?;
                return Ok(Some(value.into_owned()));
            }
        }
        Ok(None)
    }

    fn required(
        e: &BytesStart<'_>,
        element: &'static str,
        attribute: &'static str,
        at: &dyn Fn(ParseErrorKind) -> ParseError,
    ) -> Result<String, ParseError> {
        attr(e, attribute, at)?
            .ok_or_else(|| at(ParseErrorKind::MissingAttribute { element, attribute }))
    }

    impl Document {
        pub fn parse(text: &str) -> Result<Self, ParseError> {
            let lines = LineIndex::new(text);
            let mut reader = Reader::from_str(text);
            let mut doc = Document {
                slots: HashMap::new(),
                tiers: Vec::new(),
                by_id: HashMap::new(),
            };
            // The annotation being read: its element's start, and whether we are inside its
            // ANNOTATION_VALUE.
            let mut current: Option<Annotation> = None;
            let mut in_value = false;
            let mut in_tier = false;
            // Open elements, so a truncated document is noticed at its end.
            let mut open_elements: Vec<String> = Vec::new();
            loop {
                let offset = usize::try_from(reader.buffer_position()).unwrap_or(usize::MAX);
                let event = reader.read_event().map_err(|err| {
                    let pos = usize::try_from(reader.error_position()).unwrap_or(usize::MAX);
                    let (line, column) = lines.line_column(pos);
                    ParseError::at(
                        line,
                        column,
                        ParseErrorKind::Xml {
                            message: err.to_string(),
                        },
                    )
                })?;
                let (line, column) = lines.line_column(offset);
                let at = move |kind| ParseError::at(line, column, kind);
                match event {
                    Event::Start(e) => {
                        open(
                            &e,
                            offset,
                            &at,
                            &mut doc,
                            &mut current,
                            &mut in_value,
                            &mut in_tier,
                        )?;
                        open_elements.push(e.name().as_ref().to_owned());
                    }
                    // A self-closing element has no end event: close what it opened.
                    Event::Empty(e) => {
                        open(
                            &e,
                            offset,
                            &at,
                            &mut doc,
                            &mut current,
                            &mut in_value,
                            &mut in_tier,
                        )?;
                        close(
                            e.local_name().as_ref(),
                            &mut doc,
                            &mut current,
                            &mut in_value,
                            &mut in_tier,
                        );
                    }
                    Event::End(e) => {
                        open_elements.pop();
                        close(
                            e.local_name().as_ref(),
                            &mut doc,
                            &mut current,
                            &mut in_value,
                            &mut in_tier,
                        );
                    }
                    Event::Text(t) if in_value => {
                        if let Some(a) = current.as_mut() {
                            a.value
                                .push_str(&t.xml_content(quick_xml::XmlVersion::Implicit1_0));
                        }
                    }
                    Event::CData(t) if in_value => {
                        if let Some(a) = current.as_mut() {
                            a.value.push_str(&t);
                        }
                    }
                    Event::GeneralRef(r) if in_value => {
                        let resolved = match r.resolve_char_ref() {
                            Ok(Some(c)) => Some(c.to_string()),
                            Ok(None) => {
                                let name: &str = &r;
                                quick_xml::escape::resolve_predefined_entity(name)
                                    .map(str::to_owned)
                            }
                            Err(_) => None,
                        };
                        let resolved = resolved.ok_or_else(|| {
                            at(ParseErrorKind::Xml {
                                message: format!("unknown entity `&{};`", &*r),
                            })
                        })?;
                        if let Some(a) = current.as_mut() {
                            a.value.push_str(&resolved);
                        }
                    }
                    Event::Eof => {
                        if let Some(name) = open_elements.first() {
                            return Err(at(ParseErrorKind::Xml {
                                message: format!("document ends before </{name}>"),
                            }));
                        }
                        break;
                    }
                    _ => {}
                }
            }
            Ok(doc)
        }

        /// The two time slots an annotation spans, following references.
        ///
        /// # Errors
        /// The id of the first reference that leads nowhere or into a loop.
        pub fn slots_of<'d>(
            &'d self,
            annotation: &'d Annotation,
        ) -> Result<(&'d str, &'d str), ParseErrorKind> {
            let mut a = annotation;
            let bad = |id: &str| ParseErrorKind::BadAnnotationRef { id: id.to_owned() };
            // A chain longer than the number of annotations is a loop.
            for _ in 0..=self.by_id.len() {
                match &a.target {
                    Target::Slots(s1, s2) => return Ok((s1, s2)),
                    Target::Ref(id) => {
                        let &(t, i) = self.by_id.get(id).ok_or_else(|| bad(id))?;
                        a = &self.tiers[t].annotations[i];
                    }
                }
            }
            Err(bad(match &annotation.target {
                Target::Ref(id) => id,
                Target::Slots(..) => &annotation.id,
            }))
        }

        /// A slot's time in seconds.
        pub fn slot_time_s(&self, id: &str) -> Result<f64, ParseErrorKind> {
            match self.slots.get(id) {
                None => Err(ParseErrorKind::UnknownTimeSlot { id: id.to_owned() }),
                Some(None) => Err(ParseErrorKind::UnalignedTimeSlot { id: id.to_owned() }),
                Some(&Some(ms)) => Ok(ms as f64 / 1000.0),
            }
        }
    }

    fn open(
        e: &BytesStart<'_>,
        offset: usize,
        at: &dyn Fn(ParseErrorKind) -> ParseError,
        doc: &mut Document,
        current: &mut Option<Annotation>,
        in_value: &mut bool,
        in_tier: &mut bool,
    ) -> Result<(), ParseError> {
        match e.local_name().as_ref() {
            "TIME_SLOT" => {
                let id = required(e, "TIME_SLOT", "TIME_SLOT_ID", at)?;
                let value = match attr(e, "TIME_VALUE", at)? {
                    None => None,
                    Some(v) => Some(
                        v.trim()
                            .parse::<u64>()
                            .map_err(|_| at(ParseErrorKind::BadTimeValue { found: v.clone() }))?,
                    ),
                };
                doc.slots.insert(id, value);
            }
            "TIER" => {
                let id = required(e, "TIER", "TIER_ID", at)?;
                let participant = attr(e, "PARTICIPANT", at)?
                    .map(|p| p.trim().to_owned())
                    .filter(|p| !p.is_empty());
                doc.tiers.push(Tier {
                    id,
                    participant,
                    annotations: Vec::new(),
                });
                *in_tier = true;
            }
            "ALIGNABLE_ANNOTATION" if *in_tier => {
                let element = "ALIGNABLE_ANNOTATION";
                let id = required(e, element, "ANNOTATION_ID", at)?;
                let s1 = required(e, element, "TIME_SLOT_REF1", at)?;
                let s2 = required(e, element, "TIME_SLOT_REF2", at)?;
                *current = Some(Annotation {
                    id,
                    target: Target::Slots(s1, s2),
                    value: String::new(),
                    offset,
                });
            }
            "REF_ANNOTATION" if *in_tier => {
                let id = required(e, "REF_ANNOTATION", "ANNOTATION_ID", at)?;
                let r = required(e, "REF_ANNOTATION", "ANNOTATION_REF", at)?;
                *current = Some(Annotation {
                    id,
                    target: Target::Ref(r),
                    value: String::new(),
                    offset,
                });
            }
            "ANNOTATION_VALUE" => *in_value = current.is_some(),
            _ => {}
        }
        Ok(())
    }

    fn close(
        name: &str,
        doc: &mut Document,
        current: &mut Option<Annotation>,
        in_value: &mut bool,
        in_tier: &mut bool,
    ) {
        match name {
            "ANNOTATION_VALUE" => *in_value = false,
            "ALIGNABLE_ANNOTATION" | "REF_ANNOTATION" => {
                let t = doc.tiers.len().wrapping_sub(1);
                if let (Some(a), Some(tier)) = (current.take(), doc.tiers.last_mut()) {
                    doc.by_id.insert(a.id.clone(), (t, tier.annotations.len()));
                    tier.annotations.push(a);
                }
            }
            "TIER" => *in_tier = false,
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse_err(text: &str) -> ParseError {
        parse_annotation_csv(text.as_bytes()).expect_err("should be refused")
    }

    #[test]
    fn full_rows_become_typed_strokes() {
        let text = "file,start_s,end_s,hand,speaker,label\n\
                    takes/a.bvh,1.5,2.25,right,anna,beat\n\
                    \"takes/b, 2.bvh\",0,0.5,BOTH,,\n";
        let strokes = parse_annotation_csv(text.as_bytes()).expect("valid");
        assert_eq!(
            strokes[0],
            AnnotatedStroke {
                file: Some(PathBuf::from("takes/a.bvh")),
                start_s: 1.5,
                end_s: 2.25,
                hand: Some(Hand::Right),
                speaker: Some("anna".into()),
                label: Some("beat".into()),
                line: 2,
            }
        );
        assert_eq!(strokes[1].file, Some(PathBuf::from("takes/b, 2.bvh")));
        assert_eq!(strokes[1].hand, Some(Hand::Both));
        assert_eq!(
            (strokes[1].speaker.clone(), strokes[1].label.clone()),
            (None, None)
        );
    }

    #[test]
    fn segment_output_reads_back_as_strokes_without_a_file() {
        let written = crate::segment::write_strokes_csv(&[
            crate::segment::StrokeInterval {
                start_s: 0.5,
                end_s: 1.25,
                hand: Hand::Left,
            },
            crate::segment::StrokeInterval {
                start_s: 2.0,
                end_s: 2.5,
                hand: Hand::Both,
            },
        ]);
        let strokes = parse_annotation_csv(written.as_bytes()).expect("round trip");
        assert_eq!(strokes.len(), 2);
        assert_eq!(strokes[0].file, None);
        assert_eq!((strokes[0].start_s, strokes[0].end_s), (0.5, 1.25));
        assert_eq!(strokes[1].hand, Some(Hand::Both));
    }

    #[test]
    fn read_annotation_csv_resolves_files_against_the_csv_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let csv = dir.path().join("strokes.csv");
        std::fs::write(&csv, "file,start_s,end_s\nclip.bvh,0,1\n").expect("write");
        let strokes = read_annotation_csv(&csv).expect("valid");
        assert_eq!(strokes[0].file, Some(dir.path().join("clip.bvh")));
    }

    #[test]
    fn a_missing_file_is_an_io_error_naming_it() {
        let e = read_annotation_csv(Path::new("/nonexistent/strokes.csv")).expect_err("missing");
        assert!(matches!(e, AnnotationError::Io { .. }));
        assert!(e.to_string().contains("/nonexistent/strokes.csv"), "{e}");
    }

    #[test]
    fn a_bad_number_names_line_column_and_what_was_found() {
        let e = parse_err("file,start_s,end_s\na.bvh,1.0,soon\n");
        assert_eq!((e.line, e.column), (2, Some(11)));
        assert_eq!(
            e.to_string(),
            "line 2, column 11: end_s: expected a number of seconds, found `soon`"
        );
    }

    #[test]
    fn an_interval_that_does_not_move_forward_is_refused() {
        let e = parse_err("start_s,end_s\n2,2\n");
        assert!(
            matches!(e.kind, ParseErrorKind::EmptyInterval { .. }),
            "{e}"
        );
        assert_eq!(e.line, 2);
    }

    #[test]
    fn negative_and_non_finite_times_are_refused() {
        for bad in ["-1", "inf", "NaN"] {
            let e = parse_err(&format!("start_s,end_s\n{bad},3\n"));
            assert!(
                matches!(e.kind, ParseErrorKind::BadTime { .. }),
                "{bad}: {e}"
            );
            assert_eq!((e.line, e.column), (2, Some(1)));
        }
    }

    #[test]
    fn header_problems_are_specific() {
        assert!(matches!(parse_err("").kind, ParseErrorKind::Empty));
        assert!(matches!(
            parse_err("file,start_s\n").kind,
            ParseErrorKind::MissingColumn { name: "end_s" }
        ));
        let e = parse_err("start_s,end_s,colour\n");
        assert_eq!(e.column, Some(15));
        assert!(matches!(e.kind, ParseErrorKind::UnknownColumn { .. }));
        assert!(matches!(
            parse_err("start_s,end_s,start_s\n").kind,
            ParseErrorKind::DuplicateColumn { .. }
        ));
    }

    #[test]
    fn row_shape_and_cell_problems_are_specific() {
        assert!(matches!(
            parse_err("start_s,end_s\n1,2,3\n").kind,
            ParseErrorKind::FieldCount {
                expected: 2,
                found: 3
            }
        ));
        assert!(matches!(
            parse_err("start_s,end_s,hand\n1,2,middle\n").kind,
            ParseErrorKind::BadHand { .. }
        ));
        assert!(matches!(
            parse_err("file,start_s,end_s\n,1,2\n").kind,
            ParseErrorKind::EmptyFile
        ));
        assert!(matches!(
            parse_err("file,start_s,end_s\n\"a.bvh,1,2\n").kind,
            ParseErrorKind::UnterminatedQuote
        ));
    }

    #[test]
    fn invalid_utf8_is_reported_with_its_line() {
        let e = parse_annotation_csv(b"start_s,end_s\n1,2\n\xff,3\n").expect_err("bytes");
        assert_eq!(
            (e.line, e.column, e.kind),
            (3, Some(1), ParseErrorKind::NotUtf8)
        );
    }

    #[test]
    fn blank_lines_and_crlf_are_accepted() {
        let strokes =
            parse_annotation_csv(b"start_s,end_s\r\n\r\n1,2\r\n\r\n3,4\r\n").expect("valid");
        assert_eq!(strokes.len(), 2);
        assert_eq!(strokes[1].line, 5);
    }

    const EAF: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ANNOTATION_DOCUMENT AUTHOR="" FORMAT="3.0" VERSION="3.0">
  <HEADER MEDIA_FILE="" TIME_UNITS="milliseconds">
    <MEDIA_DESCRIPTOR MEDIA_URL="file:///take.wav" MIME_TYPE="audio/x-wav"/>
  </HEADER>
  <TIME_ORDER>
    <TIME_SLOT TIME_SLOT_ID="ts1" TIME_VALUE="1200"/>
    <TIME_SLOT TIME_SLOT_ID="ts2" TIME_VALUE="1850"/>
    <TIME_SLOT TIME_SLOT_ID="ts3" TIME_VALUE="400"/>
    <TIME_SLOT TIME_SLOT_ID="ts4" TIME_VALUE="900"/>
    <TIME_SLOT TIME_SLOT_ID="ts5"/>
  </TIME_ORDER>
  <TIER LINGUISTIC_TYPE_REF="default" PARTICIPANT="Anna" TIER_ID="Stroke">
    <ANNOTATION>
      <ALIGNABLE_ANNOTATION ANNOTATION_ID="a1" TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2">
        <ANNOTATION_VALUE>beat &amp; point</ANNOTATION_VALUE>
      </ALIGNABLE_ANNOTATION>
    </ANNOTATION>
    <ANNOTATION>
      <ALIGNABLE_ANNOTATION ANNOTATION_ID="a2" TIME_SLOT_REF1="ts3" TIME_SLOT_REF2="ts4">
        <ANNOTATION_VALUE></ANNOTATION_VALUE>
      </ALIGNABLE_ANNOTATION>
    </ANNOTATION>
  </TIER>
  <TIER LINGUISTIC_TYPE_REF="ref" PARENT_REF="Stroke" TIER_ID="Hand">
    <ANNOTATION>
      <REF_ANNOTATION ANNOTATION_ID="a3" ANNOTATION_REF="a1">
        <ANNOTATION_VALUE>right</ANNOTATION_VALUE>
      </REF_ANNOTATION>
    </ANNOTATION>
  </TIER>
  <TIER LINGUISTIC_TYPE_REF="default" TIER_ID="Broken">
    <ANNOTATION>
      <ALIGNABLE_ANNOTATION ANNOTATION_ID="a4" TIME_SLOT_REF1="ts4" TIME_SLOT_REF2="ts5">
        <ANNOTATION_VALUE>x</ANNOTATION_VALUE>
      </ALIGNABLE_ANNOTATION>
    </ANNOTATION>
  </TIER>
  <TIER LINGUISTIC_TYPE_REF="default" TIER_ID="Empty"/>
</ANNOTATION_DOCUMENT>
"#;

    #[test]
    fn an_eaf_tier_becomes_strokes_in_time_order() {
        let strokes = parse_eaf(EAF.as_bytes(), "Stroke").expect("valid");
        assert_eq!(strokes.len(), 2);
        assert_eq!((strokes[0].start_s, strokes[0].end_s), (0.4, 0.9));
        assert_eq!(strokes[0].label, None);
        assert_eq!((strokes[1].start_s, strokes[1].end_s), (1.2, 1.85));
        assert_eq!(strokes[1].label.as_deref(), Some("beat & point"));
        assert_eq!(strokes[1].speaker.as_deref(), Some("Anna"));
        assert_eq!(strokes[1].file, None);
        assert_eq!(strokes[1].line, 15);
    }

    #[test]
    fn a_reference_tier_takes_the_times_of_its_parent() {
        let strokes = parse_eaf(EAF.as_bytes(), "Hand").expect("valid");
        assert_eq!(strokes.len(), 1);
        assert_eq!((strokes[0].start_s, strokes[0].end_s), (1.2, 1.85));
        assert_eq!(strokes[0].label.as_deref(), Some("right"));
    }

    #[test]
    fn an_empty_tier_has_no_strokes() {
        assert!(
            parse_eaf(EAF.as_bytes(), "Empty")
                .expect("valid")
                .is_empty()
        );
    }

    #[test]
    fn an_unknown_tier_lists_the_tiers_present() {
        let e = parse_eaf(EAF.as_bytes(), "stroke").expect_err("case matters");
        assert_eq!(
            e.to_string(),
            "ELAN tier `stroke` not found; tiers present: `Stroke`, `Hand`, `Broken`, `Empty`"
        );
    }

    #[test]
    fn an_unaligned_slot_is_reported_at_its_annotation() {
        let e = parse_eaf(EAF.as_bytes(), "Broken").expect_err("unaligned");
        let AnnotationError::Parse(e) = e else {
            panic!("expected a parse error, got {e}");
        };
        assert_eq!(e.line, 34);
        assert!(
            matches!(e.kind, ParseErrorKind::UnalignedTimeSlot { .. }),
            "{e}"
        );
    }

    #[test]
    fn malformed_eaf_documents_give_specific_errors() {
        let unknown_slot = EAF.replace("TIME_SLOT_REF2=\"ts2\"", "TIME_SLOT_REF2=\"ts9\"");
        let e = parse_eaf(unknown_slot.as_bytes(), "Stroke").expect_err("slot");
        assert!(e.to_string().contains("`ts9` is not defined"), "{e}");

        let bad_time = EAF.replace("TIME_VALUE=\"1850\"", "TIME_VALUE=\"1.8s\"");
        let e = parse_eaf(bad_time.as_bytes(), "Stroke").expect_err("time");
        assert!(
            e.to_string().starts_with("line 8, column 5: TIME_VALUE"),
            "{e}"
        );

        let dangling = EAF.replace("ANNOTATION_REF=\"a1\"", "ANNOTATION_REF=\"zz\"");
        let e = parse_eaf(dangling.as_bytes(), "Hand").expect_err("ref");
        assert!(e.to_string().contains("`zz`"), "{e}");

        let cycle = EAF.replace("ANNOTATION_REF=\"a1\"", "ANNOTATION_REF=\"a3\"");
        assert!(parse_eaf(cycle.as_bytes(), "Hand").is_err());

        let reversed = EAF.replace("TIME_SLOT_REF1=\"ts1\"", "TIME_SLOT_REF1=\"ts5x\"");
        assert!(parse_eaf(reversed.as_bytes(), "Stroke").is_err());

        let cut = EAF
            .find("<TIER LINGUISTIC_TYPE_REF=\"ref\"")
            .expect("fixture");
        let e = parse_eaf(&EAF.as_bytes()[..cut], "Stroke").expect_err("truncated");
        assert!(
            e.to_string().contains("ends before </ANNOTATION_DOCUMENT>"),
            "{e}"
        );
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic_the_csv_reader(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = parse_annotation_csv(&bytes);
        }

        #[test]
        fn arbitrary_text_never_panics_the_csv_reader(text in "[a-z_,\"\\n\\r0-9.\\-]{0,200}") {
            let _ = parse_annotation_csv(text.as_bytes());
            let header = format!("file,start_s,end_s,hand,speaker,label\n{text}");
            let _ = parse_annotation_csv(header.as_bytes());
        }

        #[test]
        fn truncated_csv_never_panics(cut in 0usize..120) {
            let text = "file,start_s,end_s,hand,speaker,label\n\"a,b.bvh\",1,2,left,x,\"y\"\"z\"\nc.bvh,3,4,,,\n";
            let _ = parse_annotation_csv(&text.as_bytes()[..cut.min(text.len())]);
        }

        #[test]
        fn arbitrary_bytes_never_panic_the_eaf_reader(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = parse_eaf(&bytes, "Stroke");
        }

        #[test]
        fn truncated_eaf_never_panics(cut in 0usize..2000) {
            let _ = parse_eaf(&EAF.as_bytes()[..cut.min(EAF.len())], "Stroke");
            let _ = parse_eaf(&EAF.as_bytes()[..cut.min(EAF.len())], "Hand");
        }

        #[test]
        fn valid_rows_round_trip(start in 0.0f64..1e4, len in 1e-3f64..100.0) {
            let text = format!("start_s,end_s\n{start},{}\n", start + len);
            let strokes = parse_annotation_csv(text.as_bytes()).expect("valid");
            prop_assert_eq!(strokes[0].start_s, start);
        }
    }
}
