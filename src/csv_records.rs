//! CSV records with the place of every field, for the readers of untrusted CSV input
//! (annotations, wrist tracks, training manifests, `features --segments`).
//!
//! The `csv` crate does the parsing (RFC 4180: quoted fields hold commas, doubled quotes and line
//! breaks; `\r\n`, `\n` and `\r` end a record; empty lines are skipped). What it does not give is
//! where each field starts, and it accepts two malformations silently: a quote that is never
//! closed swallows the rest of the file into one field, and text after a closing quote is glued
//! to the field. This module locates each field in the source — its line and column, so a reader
//! can point at a bad value — and refuses both malformations at the place they occur. A leading
//! UTF-8 byte-order mark (spreadsheets' "CSV UTF-8") is skipped. A record made only of whitespace
//! is a blank line, which [`Records::next_filled_record`] skips.

/// One field of a record: its text (quotes removed) and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Field {
    /// The field's text, unquoted and with doubled quotes collapsed.
    pub text: String,
    /// 1-based line of the field's first character.
    pub line: usize,
    /// 1-based column (in characters) of the field's first character.
    pub column: usize,
}

/// Malformed CSV syntax, found at `line`, `column`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum SyntaxError {
    /// A quoted field runs to the end of the input.
    UnterminatedQuote { line: usize, column: usize },
    /// Something other than a comma or line end follows a closing quote.
    CharAfterQuote {
        line: usize,
        column: usize,
        found: char,
    },
}

impl SyntaxError {
    /// The 1-based line and column (in characters) where the problem is.
    pub fn place(&self) -> (usize, usize) {
        match *self {
            Self::UnterminatedQuote { line, column }
            | Self::CharAfterQuote { line, column, .. } => (line, column),
        }
    }
}

/// What is wrong, without the place (the caller's error names it).
impl std::fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnterminatedQuote { .. } => f.write_str("quoted field is never closed"),
            Self::CharAfterQuote { found, .. } => write!(
                f,
                "expected `,` or a line end after a closing quote, found `{}`",
                found.escape_debug()
            ),
        }
    }
}

/// Reads records from CSV text, reusing its buffers between records.
pub(crate) struct Records<'a> {
    text: &'a str,
    comments: bool,
    reader: csv::Reader<&'a [u8]>,
    record: csv::ByteRecord,
    cursor: Cursor,
    fields: Vec<Field>,
    used: usize,
}

impl<'a> Records<'a> {
    /// A reader over `text`; a leading byte-order mark is skipped.
    pub fn new(text: &'a str) -> Self {
        Self::build(text, false)
    }

    /// As [`Records::new`], and lines that start with `#` are comments, skipped like blank lines.
    pub fn with_comments(text: &'a str) -> Self {
        Self::build(text, true)
    }

    fn build(text: &'a str, comments: bool) -> Self {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(comments.then_some(b'#'))
            .from_reader(text.as_bytes());
        Self {
            text,
            comments,
            reader,
            record: csv::ByteRecord::new(),
            cursor: Cursor::default(),
            fields: Vec::new(),
            used: 0,
        }
    }

    /// The next record that is not a blank line ([`is_blank`]), or `None` at the end of the
    /// input. The returned slice is valid until the next call.
    pub fn next_filled_record(&mut self) -> Option<Result<&[Field], SyntaxError>> {
        loop {
            if let Err(e) = self.advance()? {
                return Some(Err(e));
            }
            if !is_blank(&self.fields[..self.used]) {
                return Some(Ok(&self.fields[..self.used]));
            }
        }
    }

    /// Reads the next record into `fields[..used]`.
    fn advance(&mut self) -> Option<Result<(), SyntaxError>> {
        // Reading from memory cannot fail (no I/O, and `flexible` allows any field count); an
        // error would end the input here rather than be invented as a syntax error.
        if !self.reader.read_byte_record(&mut self.record).ok()? {
            return None;
        }
        // The record's position is where the previous one ended: skip what the reader skipped.
        let start = self.record.position().map_or(0, |p| p.byte() as usize);
        let mut at = self.skip_ignored_lines(start);
        self.used = 0;
        for i in 0..self.record.len() {
            let bytes = &self.record[i];
            self.cursor.advance_to(self.text, at);
            let (line, column) = (self.cursor.line, self.cursor.column);
            if self.fields.len() == self.used {
                self.fields.push(Field {
                    text: String::new(),
                    line,
                    column,
                });
            }
            let field = &mut self.fields[self.used];
            field.text.clear();
            // Fields split at ASCII bytes of valid UTF-8 text, so this never replaces anything.
            field.text.push_str(&String::from_utf8_lossy(bytes));
            (field.line, field.column) = (line, column);
            self.used += 1;
            let end = match self.text.as_bytes().get(at) {
                Some(b'"') => match closing_quote(self.text.as_bytes(), at) {
                    Some(quote) => quote + 1,
                    None => return Some(Err(SyntaxError::UnterminatedQuote { line, column })),
                },
                _ => at + bytes.len(),
            };
            match self.text.as_bytes().get(end) {
                None | Some(b',' | b'\r' | b'\n') => at = end + 1,
                Some(_) => {
                    self.cursor.advance_to(self.text, end);
                    let found = self.text[self.cursor.offset..]
                        .chars()
                        .next()
                        .unwrap_or('?');
                    return Some(Err(SyntaxError::CharAfterQuote {
                        line: self.cursor.line,
                        column: self.cursor.column,
                        found,
                    }));
                }
            }
        }
        Some(Ok(()))
    }

    /// The first byte at or after `at` that is not in an empty line (or a comment line) — the
    /// lines the `csv` reader skips before a record.
    fn skip_ignored_lines(&self, mut at: usize) -> usize {
        let bytes = self.text.as_bytes();
        loop {
            match bytes.get(at) {
                Some(b'\r' | b'\n') => at += 1,
                Some(b'#') if self.comments => {
                    at = bytes[at..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(bytes.len(), |i| at + i + 1);
                }
                _ => return at,
            }
        }
    }
}

/// The index of the quote that closes the quoted field opening at `open`, or `None` when the
/// input ends first. A doubled quote is an escaped quote, not a close.
fn closing_quote(bytes: &[u8], open: usize) -> Option<usize> {
    let mut i = open + 1;
    loop {
        i += bytes.get(i..)?.iter().position(|&b| b == b'"')?;
        if bytes.get(i + 1) == Some(&b'"') {
            i += 2;
        } else {
            return Some(i);
        }
    }
}

/// A place in the text, moved forward only (so locating every field costs one pass).
#[derive(Debug, Clone, Copy)]
struct Cursor {
    offset: usize,
    line: usize,
    column: usize,
}

impl Default for Cursor {
    fn default() -> Self {
        Self {
            offset: 0,
            line: 1,
            column: 1,
        }
    }
}

impl Cursor {
    fn advance_to(&mut self, text: &str, offset: usize) {
        let offset = offset.min(text.len());
        let Some(passed) = text.get(self.offset..offset) else {
            return;
        };
        for c in passed.chars() {
            if c == '\n' {
                self.line += 1;
                self.column = 1;
            } else {
                self.column += 1;
            }
        }
        self.offset = offset;
    }
}

/// Whether a record holds nothing but whitespace (a blank line).
fn is_blank(record: &[Field]) -> bool {
    record.len() == 1 && record[0].text.trim().is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A field's text, line and column.
    type Placed = (String, usize, usize);

    fn all(mut records: Records<'_>) -> Result<Vec<Vec<Placed>>, SyntaxError> {
        let mut out = Vec::new();
        while let Some(record) = records.next_filled_record() {
            out.push(
                record?
                    .iter()
                    .map(|f| (f.text.clone(), f.line, f.column))
                    .collect(),
            );
        }
        Ok(out)
    }

    fn valid(text: &str) -> Vec<Vec<(String, usize, usize)>> {
        all(Records::new(text)).expect("valid csv")
    }

    #[test]
    fn fields_carry_their_line_and_column() {
        assert_eq!(
            valid("a,bc\r\nd,,e\n"),
            vec![
                vec![("a".into(), 1, 1), ("bc".into(), 1, 3)],
                vec![("d".into(), 2, 1), ("".into(), 2, 3), ("e".into(), 2, 4)],
            ]
        );
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        assert_eq!(valid("é,x\n")[0][1], ("x".into(), 1, 3));
    }

    #[test]
    fn quoted_fields_keep_commas_quotes_and_newlines() {
        let records = valid("\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\"\nx\n");
        assert_eq!(records[0][0].0, "a,b");
        assert_eq!(records[0][1], ("say \"hi\"".into(), 1, 7));
        assert_eq!(records[0][2].0, "two\nlines");
        assert_eq!(records[1], vec![("x".into(), 3, 1)]);
    }

    #[test]
    fn empty_lines_are_skipped_and_keep_the_count() {
        assert_eq!(
            valid("a\n\n\r\n\nb,c\n")[1],
            [("b".into(), 5, 1), ("c".into(), 5, 3)]
        );
    }

    #[test]
    fn comment_lines_are_skipped_only_when_asked() {
        let text = "# a \"note\", here\na,b\n";
        let records = all(Records::with_comments(text)).expect("valid");
        assert_eq!(records, vec![vec![("a".into(), 2, 1), ("b".into(), 2, 3)]]);
        let as_data = all(Records::new(text)).expect("a quote inside a field is data");
        assert_eq!(as_data[0][0].0, "# a \"note\"");
    }

    #[test]
    fn byte_order_mark_is_skipped() {
        assert_eq!(valid("\u{feff}x,y")[0][0], ("x".into(), 1, 1));
    }

    #[test]
    fn unterminated_quote_is_an_error_at_the_opening_quote() {
        let mut records = Records::new("a,\"open\nb,c\n");
        assert_eq!(
            records.next_filled_record(),
            Some(Err(SyntaxError::UnterminatedQuote { line: 1, column: 3 }))
        );
    }

    #[test]
    fn text_after_a_closing_quote_is_an_error() {
        let mut records = Records::new("\"a\"b,c");
        assert_eq!(
            records.next_filled_record(),
            Some(Err(SyntaxError::CharAfterQuote {
                line: 1,
                column: 4,
                found: 'b'
            }))
        );
    }

    proptest! {
        #[test]
        fn arbitrary_text_never_panics(text in "[a\",\r\n #é\u{feff}]{0,60}") {
            let _ = all(Records::new(&text));
            let _ = all(Records::with_comments(&text));
        }

        /// Unquoted fields are found exactly where they are written.
        #[test]
        fn plain_fields_are_located(rows in proptest::collection::vec(
            proptest::collection::vec("[a-z0-9 .]{0,5}", 1..4), 1..6)
        ) {
            let text: String = rows.iter().map(|r| r.join(",") + "\n").collect();
            for (record, row) in valid(&text).iter().zip(rows.iter().filter(|r| r.len() > 1 || !r[0].trim().is_empty())) {
                let line = text.lines().nth(record[0].1 - 1).expect("line");
                for ((field, col), cell) in record.iter().map(|f| (&f.0, f.2)).zip(row) {
                    prop_assert_eq!(field, cell);
                    let at: String = line.chars().skip(col - 1).take(cell.chars().count()).collect();
                    prop_assert_eq!(&at, cell);
                }
            }
        }
    }
}
