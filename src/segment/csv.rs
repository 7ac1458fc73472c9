//! A small RFC 4180 record reader shared by the annotation and wrist-position parsers.
//!
//! It yields one record at a time with the line and column where each field starts, so the
//! parsers above it can say exactly where a bad value is. Quoted fields may hold commas, doubled
//! quotes and line breaks; `\r\n` and `\n` both end a record; a leading UTF-8 byte-order mark is
//! skipped. A record made only of whitespace is reported as blank so callers can skip it.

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

/// Reads records from CSV text, reusing its field buffer between records.
pub(crate) struct Records<'a> {
    chars: std::iter::Peekable<std::str::Chars<'a>>,
    line: usize,
    column: usize,
    fields: Vec<Field>,
    used: usize,
}

impl<'a> Records<'a> {
    /// A reader over `text`; a leading byte-order mark is skipped.
    pub fn new(text: &'a str) -> Self {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        Self {
            chars: text.chars().peekable(),
            line: 1,
            column: 1,
            fields: Vec::new(),
            used: 0,
        }
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.chars.next()?;
        if c == '\n' {
            self.line += 1;
            self.column = 1;
        } else {
            self.column += 1;
        }
        Some(c)
    }

    fn field_slot(&mut self, line: usize, column: usize) -> &mut Field {
        if self.used == self.fields.len() {
            self.fields.push(Field {
                text: String::new(),
                line,
                column,
            });
        }
        let field = &mut self.fields[self.used];
        field.text.clear();
        field.line = line;
        field.column = column;
        self.used += 1;
        field
    }

    /// The next record, or `None` at the end of the input. The returned slice is valid until
    /// the next call.
    pub fn next_record(&mut self) -> Option<Result<&[Field], SyntaxError>> {
        self.chars.peek()?;
        self.used = 0;
        loop {
            let (line, column) = (self.line, self.column);
            self.field_slot(line, column);
            let idx = self.used - 1;
            if self.chars.peek() == Some(&'"') {
                self.bump();
                loop {
                    match self.bump() {
                        None => return Some(Err(SyntaxError::UnterminatedQuote { line, column })),
                        Some('"') => {
                            if self.chars.peek() == Some(&'"') {
                                self.bump();
                                self.fields[idx].text.push('"');
                            } else {
                                break;
                            }
                        }
                        Some(c) => self.fields[idx].text.push(c),
                    }
                }
                // After the closing quote only a separator, a line end or the end may follow.
                match self.chars.peek().copied() {
                    None => return Some(Ok(&self.fields[..self.used])),
                    Some(',') => {
                        self.bump();
                        continue;
                    }
                    Some('\n') => {
                        self.bump();
                        return Some(Ok(&self.fields[..self.used]));
                    }
                    Some('\r') => {
                        self.bump();
                        if self.chars.peek() == Some(&'\n') {
                            self.bump();
                            return Some(Ok(&self.fields[..self.used]));
                        }
                        return Some(Err(SyntaxError::CharAfterQuote {
                            line: self.line,
                            column: self.column - 1,
                            found: '\r',
                        }));
                    }
                    Some(found) => {
                        return Some(Err(SyntaxError::CharAfterQuote {
                            line: self.line,
                            column: self.column,
                            found,
                        }));
                    }
                }
            }
            loop {
                match self.chars.peek().copied() {
                    None => return Some(Ok(&self.fields[..self.used])),
                    Some(',') => {
                        self.bump();
                        break;
                    }
                    Some('\n') => {
                        self.bump();
                        strip_cr(&mut self.fields[idx].text);
                        return Some(Ok(&self.fields[..self.used]));
                    }
                    Some(c) => {
                        self.bump();
                        self.fields[idx].text.push(c);
                    }
                }
            }
        }
    }
}

fn strip_cr(text: &mut String) {
    if text.ends_with('\r') {
        text.pop();
    }
}

/// Whether a record holds nothing but whitespace (a blank line).
pub(crate) fn is_blank(record: &[Field]) -> bool {
    record.len() == 1 && record[0].text.trim().is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(text: &str) -> Vec<Vec<(String, usize, usize)>> {
        let mut records = Records::new(text);
        let mut out = Vec::new();
        while let Some(record) = records.next_record() {
            let record = record.expect("valid csv");
            out.push(
                record
                    .iter()
                    .map(|f| (f.text.clone(), f.line, f.column))
                    .collect(),
            );
        }
        out
    }

    #[test]
    fn fields_carry_their_line_and_column() {
        let records = all("a,bc\r\nd,,e\n");
        assert_eq!(
            records,
            vec![
                vec![("a".into(), 1, 1), ("bc".into(), 1, 3)],
                vec![("d".into(), 2, 1), ("".into(), 2, 3), ("e".into(), 2, 4)],
            ]
        );
    }

    #[test]
    fn quoted_fields_keep_commas_quotes_and_newlines() {
        let records = all("\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\"\nx\n");
        assert_eq!(records[0][0].0, "a,b");
        assert_eq!(records[0][1].0, "say \"hi\"");
        assert_eq!(records[0][2].0, "two\nlines");
        assert_eq!(records[1], vec![("x".into(), 3, 1)]);
    }

    #[test]
    fn byte_order_mark_is_skipped() {
        assert_eq!(all("\u{feff}x,y")[0][0].0, "x");
    }

    #[test]
    fn unterminated_quote_is_an_error_at_the_opening_quote() {
        let mut records = Records::new("a,\"open\n");
        assert_eq!(
            records.next_record(),
            Some(Err(SyntaxError::UnterminatedQuote { line: 1, column: 3 }))
        );
    }

    #[test]
    fn text_after_a_closing_quote_is_an_error() {
        let mut records = Records::new("\"a\"b,c");
        assert_eq!(
            records.next_record(),
            Some(Err(SyntaxError::CharAfterQuote {
                line: 1,
                column: 4,
                found: 'b'
            }))
        );
    }
}
