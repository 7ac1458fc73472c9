//! The default gesture database and model, compiled into the binary, and [`Source`]: where a
//! command takes its database or model from — that built-in copy or a file.
//!
//! `db/default.egdb` and `models/prior.json` are embedded as they are at build time (replacing
//! either file and rebuilding embeds the new one; nothing here knows their content). The table is
//! embedded on a [`format::ALIGN`](crate::db::format::ALIGN)-byte boundary so that the reader
//! views its columns in place, exactly as it does over a memory map: no copy at start-up, and
//! its pages are read from the executable on first touch like a mapped file's.

use std::fmt;
use std::path::{Path, PathBuf};

/// How a command line or environment variable names the built-in database or model.
pub const BUILTIN: &str = "@builtin";

/// The file the built-in database was embedded from, relative to the crate root.
pub const DATABASE_FILE: &str = "db/default.egdb";

/// The file the built-in model was embedded from, relative to the crate root.
pub const MODEL_FILE: &str = "models/prior.json";

/// Bytes placed on a 64-byte boundary (the table's section alignment, a cache line).
#[repr(C, align(64))]
struct Aligned<Bytes: ?Sized>(Bytes);

// The unsized coercion from `&Aligned<[u8; N]>` keeps the alignment of the wrapper.
static DATABASE: &Aligned<[u8]> = &Aligned(*include_bytes!("../db/default.egdb"));

static MODEL: &[u8] = include_bytes!("../models/prior.json");

// The reader needs at least this much alignment; the wrapper's is checked against it at compile
// time, so a change to either cannot silently make the table misaligned.
const _: () = assert!(std::mem::align_of::<Aligned<[u8; 0]>>() >= crate::db::format::ALIGN);

/// The built-in gesture database's bytes (aligned for in-place reading).
pub fn database_bytes() -> &'static [u8] {
    &DATABASE.0
}

/// The built-in database's content id (`sha256:` of its bytes, as
/// [`GestureDb::content_id`](crate::db::GestureDb::content_id) computes for a file), hashed when
/// the binary was built (`build.rs`).
pub const DATABASE_ID: &str = env!("EXPRESSGESTURE_BUILTIN_DATABASE_ID");

/// The built-in model file's bytes.
pub fn model_bytes() -> &'static [u8] {
    MODEL
}

/// The built-in model's file name: what the Schedule's model id names, as for a model file.
pub fn model_file_name() -> &'static str {
    MODEL_FILE.rsplit('/').next().unwrap_or(MODEL_FILE)
}

/// Where a database or model comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The copy compiled into the binary (`@builtin`).
    BuiltIn,
    /// A file.
    File(PathBuf),
}

impl Source {
    /// The file, if this is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Self::BuiltIn => None,
            Self::File(path) => Some(path),
        }
    }
}

impl std::str::FromStr for Source {
    type Err = std::convert::Infallible;

    /// `@builtin` is the built-in copy; anything else is a path (`./@builtin` reaches a file
    /// of that name).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(if s == BUILTIN {
            Self::BuiltIn
        } else {
            Self::File(PathBuf::from(s))
        })
    }
}

impl From<&Path> for Source {
    fn from(path: &Path) -> Self {
        Self::File(path.to_owned())
    }
}

impl From<&PathBuf> for Source {
    fn from(path: &PathBuf) -> Self {
        Self::File(path.clone())
    }
}

impl From<PathBuf> for Source {
    fn from(path: PathBuf) -> Self {
        Self::File(path)
    }
}

impl From<&Source> for Source {
    fn from(source: &Source) -> Self {
        source.clone()
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BuiltIn => f.write_str(BUILTIN),
            Self::File(path) => write!(f, "{}", path.display()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_table_is_aligned_and_is_the_file_it_was_built_from() {
        let bytes = database_bytes();
        assert!((bytes.as_ptr() as usize).is_multiple_of(crate::db::format::ALIGN));
        let on_disk =
            std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(DATABASE_FILE)).unwrap();
        assert!(bytes == on_disk.as_slice(), "the embedded table is stale");
        let model = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(MODEL_FILE)).unwrap();
        assert_eq!(model_bytes(), model.as_slice());
    }

    #[test]
    fn the_builtin_id_is_the_digest_of_the_embedded_table_and_the_table_verifies() {
        assert_eq!(DATABASE_ID, crate::digest::sha256_id(database_bytes()));
        // The engine skips the full check for these bytes at load (they are part of the
        // executable); this is where it is done instead.
        crate::db::open_source(&Source::BuiltIn)
            .unwrap()
            .verify()
            .unwrap();
    }

    #[test]
    fn only_the_exact_name_means_builtin() {
        assert_eq!("@builtin".parse::<Source>().unwrap(), Source::BuiltIn);
        assert_eq!(
            "./@builtin".parse::<Source>().unwrap(),
            Source::File(PathBuf::from("./@builtin"))
        );
        assert_eq!(Source::BuiltIn.to_string(), "@builtin");
    }
}
