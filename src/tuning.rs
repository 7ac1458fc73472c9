//! The tuning parameters of a request (`docs/architecture.md` §3), each declared once: its name
//! (the query parameter; the CLI flag is the same with dashes), what it takes (range, unit,
//! default) and its one-line doc. The CLI's flags (value parsers, defaults, help), the HTTP
//! query parser, [`GenerateRequest`](crate::pipeline::GenerateRequest)'s defaults and
//! validation, the timing stage's checks and the `openapi.yaml` test all read [`ALL`].
//!
//! The table is plain data with no dependency on the stages that use the values, so every
//! stage can read it. A parameter that is not a number takes one of the other [`Kind`]s: a
//! name checked against what the engine holds (`speaker`; a `rig` would be the same) is
//! [`Kind::Text`], and the engine refuses an unknown one as it refuses an unknown speaker. One
//! that no kind fits — a list such as `labels` (comma-separated words, since a repeated query
//! parameter is refused) — gets its own variant here, with its rule in [`Param::describe`], its
//! parsing in [`Param::parse`] and a [`Value`] variant; the compiler's exhaustive `match`es then
//! point at every reader that has to learn it (the CLI's value parser, the HTTP query's field
//! assignment, the OpenAPI test).

use std::fmt;

/// What a parameter takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A finite number in `min..=max` (no upper bound when `max` is `None`), in `unit`.
    Number {
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: Option<f64>,
        /// The unit the range is given in (`""` for a plain factor).
        unit: &'static str,
        /// The value when the parameter is not given; `None`: unset (the doc says what then).
        default: Option<f64>,
    },
    /// An unsigned 64-bit integer; unset when not given.
    U64,
    /// `true` or `false`; `false` when not given.
    Bool,
    /// One of the listed words; `default` when not given.
    Enum {
        /// The allowed words.
        words: &'static [&'static str],
        /// The word when the parameter is not given.
        default: &'static str,
    },
    /// A non-empty string; unset when not given.
    Text,
}

/// One tuning parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// Its name in the query string (`--` and dashes for the CLI flag).
    pub name: &'static str,
    /// What it takes.
    pub kind: Kind,
    /// One line for `--help` and the API documentation.
    pub doc: &'static str,
}

/// A value a parameter does not take: the parameter, what it takes and what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} must be {expected}, got {found}")]
pub struct Invalid {
    /// The parameter's name.
    pub name: &'static str,
    /// What it takes ("between 0.1 and 10 s").
    pub expected: String,
    /// The value found, as given (text) or in its shortest readable form (a number).
    pub found: String,
}

/// A parsed value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Of a [`Kind::Number`].
    Number(f64),
    /// Of a [`Kind::U64`].
    U64(u64),
    /// Of a [`Kind::Bool`].
    Bool(bool),
    /// Of a [`Kind::Enum`]: the word, as listed.
    Word(&'static str),
    /// Of a [`Kind::Text`].
    Text(String),
}

impl Param {
    /// What the parameter takes, as the error messages and `--help` say it.
    pub fn describe(&self) -> String {
        match self.kind {
            Kind::Number {
                min,
                max: Some(max),
                unit,
                ..
            } => format!("between {min} and {max}{}", with_space(unit)),
            Kind::Number {
                min,
                max: None,
                unit,
                ..
            } => format!("a finite number ≥ {min}{}", with_space(unit)),
            Kind::U64 => format!("an integer between 0 and {}", u64::MAX),
            Kind::Bool => "true or false".to_owned(),
            Kind::Enum { words, .. } => format!("one of {}", words.join(", ")),
            Kind::Text => "a non-empty string".to_owned(),
        }
    }

    /// The `--help` text: the doc, and the range of a number (clap adds the default and the
    /// possible words).
    pub fn help(&self) -> String {
        match self.kind {
            Kind::Number { .. } => format!("{} ({})", self.doc, self.describe()),
            _ => self.doc.to_owned(),
        }
    }

    /// The CLI flag: `--` and the name with dashes.
    pub fn flag(&self) -> String {
        format!("--{}", self.name.replace('_', "-"))
    }

    /// Checks a number against the range of a [`Kind::Number`] (any other kind refuses it).
    ///
    /// # Errors
    /// [`Invalid`] for a value out of range or not finite.
    pub fn check(&self, value: f64) -> Result<f64, Invalid> {
        let fits = match self.kind {
            Kind::Number { min, max, .. } => {
                value.is_finite() && value >= min && max.is_none_or(|max| value <= max)
            }
            _ => false,
        };
        if fits {
            Ok(value)
        } else {
            Err(self.invalid(crate::readable_number(value)))
        }
    }

    /// Parses `raw` (a query value or a flag's argument) as the parameter's kind and checks it.
    ///
    /// # Errors
    /// [`Invalid`] naming the parameter, what it takes and `raw`.
    pub fn parse(&self, raw: &str) -> Result<Value, Invalid> {
        let bad = || self.invalid(format!("{raw:?}"));
        match self.kind {
            Kind::Number { .. } => {
                let value = raw.trim().parse::<f64>().map_err(|_| bad())?;
                self.check(value).map(Value::Number).map_err(|_| bad())
            }
            Kind::U64 => raw.parse().map(Value::U64).map_err(|_| bad()),
            Kind::Bool => match raw {
                "true" => Ok(Value::Bool(true)),
                "false" => Ok(Value::Bool(false)),
                _ => Err(bad()),
            },
            Kind::Enum { words, .. } => words
                .iter()
                .find(|w| **w == raw)
                .map(|w| Value::Word(w))
                .ok_or_else(bad),
            Kind::Text if raw.is_empty() => Err(bad()),
            Kind::Text => Ok(Value::Text(raw.to_owned())),
        }
    }

    /// [`parse`](Self::parse) of a [`Kind::Number`]: the number.
    ///
    /// # Errors
    /// [`Invalid`] as `parse` gives it.
    pub fn number(&self, raw: &str) -> Result<f64, Invalid> {
        match self.parse(raw)? {
            Value::Number(v) => Ok(v),
            _ => Err(self.invalid(format!("{raw:?}"))),
        }
    }

    /// The default of a [`Kind::Number`] that has one; a compile error in a `const` otherwise.
    pub const fn default_number(&self) -> f64 {
        match self.kind {
            Kind::Number {
                default: Some(d), ..
            } => d,
            _ => panic!("not a number with a default"),
        }
    }

    /// The words of a [`Kind::Enum`]; a compile error in a `const` otherwise.
    pub const fn words(&self) -> &'static [&'static str] {
        match self.kind {
            Kind::Enum { words, .. } => words,
            _ => panic!("not a choice of words"),
        }
    }

    /// The default word of a [`Kind::Enum`]; a compile error in a `const` otherwise.
    pub const fn default_word(&self) -> &'static str {
        match self.kind {
            Kind::Enum { default, .. } => default,
            _ => panic!("not a choice of words"),
        }
    }

    /// The bounds of a [`Kind::Number`] (`max` = ∞ when it has none); a compile error in a
    /// `const` otherwise.
    pub const fn bounds(&self) -> (f64, f64) {
        match self.kind {
            Kind::Number { min, max, .. } => match max {
                Some(max) => (min, max),
                None => (min, f64::INFINITY),
            },
            _ => panic!("not a number"),
        }
    }

    fn invalid(&self, found: String) -> Invalid {
        Invalid {
            name: self.name,
            expected: self.describe(),
            found,
        }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

fn with_space(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// `peak_prominence`: pitch peaks less prominent than this are not gesture slots.
pub const PEAK_PROMINENCE: Param = Param {
    name: "peak_prominence",
    kind: Kind::Number {
        min: 0.0,
        max: None,
        unit: "Hz",
        default: Some(0.5),
    },
    doc: "Minimum prominence of a pitch peak",
};

/// `peak_min_distance_s`: of two pitch peaks closer than this, the smaller is dropped.
pub const PEAK_MIN_DISTANCE_S: Param = Param {
    name: "peak_min_distance_s",
    kind: Kind::Number {
        min: 0.1,
        max: Some(10.0),
        unit: "s",
        default: Some(1.1),
    },
    doc: "Pitch peaks this close to a taller one are dropped",
};

/// `match_mode`: how strokes are scored.
pub const MATCH_MODE: Param = Param {
    name: "match_mode",
    kind: Kind::Enum {
        words: &["rank", "distance"],
        default: "rank",
    },
    doc: "How strokes are scored: weighted ranks (the paper's) or weighted distances",
};

/// `speaker`: only strokes of this speaker of the database.
pub const SPEAKER: Param = Param {
    name: "speaker",
    kind: Kind::Text,
    doc: "Only strokes of this speaker of the database",
};

/// `labels`: only strokes with one of these labels, comma-separated. A list, but taken as
/// [`Kind::Text`] (the query holds it once; `pipeline::parse_labels` splits it and the engine
/// refuses a label the database lacks).
pub const LABELS: Param = Param {
    name: "labels",
    kind: Kind::Text,
    doc: "Only strokes with one of these labels, comma-separated (e.g. beat,palm_up; `db inspect` lists a database's labels)",
};

const SCALE: Kind = Kind::Number {
    min: 0.0,
    max: Some(10.0),
    unit: "",
    default: Some(1.0),
};

/// `scale_<parameter>`: multipliers of the predictions before search, in the expressive
/// parameters' order (`params::PARAMETERS`).
pub const SCALES: [Param; 5] = [
    Param {
        name: "scale_velocity",
        kind: SCALE,
        doc: "Multiplier of the predicted velocity before the search",
    },
    Param {
        name: "scale_acceleration",
        kind: SCALE,
        doc: "Multiplier of the predicted acceleration before the search",
    },
    Param {
        name: "scale_size",
        kind: SCALE,
        doc: "Multiplier of the predicted size before the search",
    },
    Param {
        name: "scale_swivel",
        kind: SCALE,
        doc: "Multiplier of the predicted arm swivel before the search",
    },
    Param {
        name: "scale_hand_opening",
        kind: SCALE,
        doc: "Multiplier of the predicted hand opening before the search",
    },
];

/// `no_repeat`: never use a stroke twice in one animation.
pub const NO_REPEAT: Param = Param {
    name: "no_repeat",
    kind: Kind::Bool,
    doc: "Never use a stroke twice in one animation",
};

/// `fps`: the animation's frame rate; the database's when not given.
pub const FPS: Param = Param {
    name: "fps",
    kind: Kind::Number {
        min: 1.0,
        max: Some(240.0),
        unit: "",
        default: None,
    },
    doc: "Frame rate of the animation; the database's by default",
};

/// `seed`: a seeded alternative take; the deterministic best choice when not given.
pub const SEED: Param = Param {
    name: "seed",
    kind: Kind::U64,
    doc: "Seed for an alternative take (a seeded choice among feasible candidates)",
};

/// Every tuning parameter, in the order the API documents them.
pub const ALL: [Param; 13] = [
    PEAK_PROMINENCE,
    PEAK_MIN_DISTANCE_S,
    MATCH_MODE,
    SPEAKER,
    LABELS,
    SCALES[0],
    SCALES[1],
    SCALES[2],
    SCALES[3],
    SCALES[4],
    NO_REPEAT,
    FPS,
    SEED,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique() {
        for (i, a) in ALL.iter().enumerate() {
            assert!(ALL[i + 1..].iter().all(|b| b.name != a.name), "{a}");
        }
    }

    #[test]
    fn defaults_are_in_range_and_bounds_are_inclusive() {
        for p in ALL {
            match p.kind {
                Kind::Number {
                    min, max, default, ..
                } => {
                    if let Some(d) = default {
                        assert_eq!(p.check(d), Ok(d), "{p}");
                    }
                    assert_eq!(p.number(&min.to_string()), Ok(min), "{p}");
                    assert!(p.check(min - 1e-9).is_err(), "{p}");
                    assert!(p.check(f64::NAN).is_err() && p.check(f64::INFINITY).is_err());
                    if let Some(max) = max {
                        assert_eq!(p.check(max), Ok(max), "{p}");
                        assert!(p.check(max + 1e-9).is_err(), "{p}");
                    }
                }
                Kind::Enum { words, default } => assert!(words.contains(&default), "{p}"),
                Kind::U64 | Kind::Bool | Kind::Text => {}
            }
        }
    }

    #[test]
    fn errors_name_the_parameter_the_range_and_the_value() {
        let e = PEAK_MIN_DISTANCE_S.number("20").unwrap_err();
        assert_eq!(
            e.to_string(),
            "peak_min_distance_s must be between 0.1 and 10 s, got \"20\""
        );
        let e = PEAK_PROMINENCE.check(-1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "peak_prominence must be a finite number ≥ 0 Hz, got -1"
        );
        assert!(
            FPS.number("abc")
                .unwrap_err()
                .to_string()
                .contains("\"abc\"")
        );
        assert!(SEED.parse("-1").is_err());
        assert_eq!(MATCH_MODE.parse("distance"), Ok(Value::Word("distance")));
        assert!(
            MATCH_MODE
                .parse("closest")
                .unwrap_err()
                .to_string()
                .contains("rank, distance")
        );
        assert!(SPEAKER.parse("").is_err());
        assert_eq!(NO_REPEAT.parse("true"), Ok(Value::Bool(true)));
        assert_eq!(
            SCALES[0].help(),
            "Multiplier of the predicted velocity before the search (between 0 and 10)"
        );
        assert_eq!(PEAK_MIN_DISTANCE_S.flag(), "--peak-min-distance-s");
    }
}
