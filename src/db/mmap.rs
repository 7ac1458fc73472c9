//! Opening a table file through a read-only memory map: one of the crate's three `unsafe` calls
//! (the others call AVX-compiled loops in `pitch.rs` and `gemaps/formants.rs`); and opening the
//! table a [`Source`] names, mapped or built in, behind one storage type.

use std::fs::File;
use std::path::Path;

use memmap2::{Advice, Mmap};

use super::{DbError, GestureDb};
use crate::builtin::{self, Source};

/// The bytes of a table the engine serves: a mapped file or the copy built into the binary.
/// Either way they are read in place, never copied.
#[derive(Debug)]
pub enum TableBytes {
    /// A file mapped read-only.
    Mapped(Mmap),
    /// The built-in database ([`builtin::database_bytes`]).
    BuiltIn(&'static [u8]),
}

impl AsRef<[u8]> for TableBytes {
    fn as_ref(&self) -> &[u8] {
        match self {
            Self::Mapped(map) => map,
            Self::BuiltIn(bytes) => bytes,
        }
    }
}

/// Opens the table `source` names (header and bounds checks only, as [`open_mmap`]).
///
/// # Errors
/// As [`open_mmap`]; the built-in table fails only if the binary was built from a bad file.
pub fn open_source(source: &Source) -> Result<GestureDb<TableBytes>, DbError> {
    match source {
        Source::BuiltIn => GestureDb::open(TableBytes::BuiltIn(builtin::database_bytes())),
        Source::File(path) => {
            let db = GestureDb::open(TableBytes::Mapped(map_for_opening(path)?))?;
            if let TableBytes::Mapped(map) = db.storage() {
                let _ = map.advise(Advice::Normal);
            }
            Ok(db)
        }
    }
}

/// Bytes read ahead for opening: the header and the metadata after it (the default database's
/// header and metadata take 29 kB; a larger one faults the rest in page by page).
const OPENING_BYTES: usize = 64 * 1024;

/// Maps `path` read-only and opens it as a table (header and bounds checks only; pages are
/// read from disk as queries touch them).
///
/// # Errors
/// [`DbError::Io`] if the file cannot be opened or mapped; otherwise as [`GestureDb::open`].
pub fn open_mmap(path: &Path) -> Result<GestureDb<Mmap>, DbError> {
    let db = GestureDb::open(map_for_opening(path)?)?;
    let _ = db.storage().advise(Advice::Normal);
    Ok(db)
}

/// Maps `path` read-only, advised for the few pages that opening reads.
fn map_for_opening(path: &Path) -> Result<Mmap, DbError> {
    let io = |source| DbError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let map = map_read_only(&file).map_err(io)?;
    // Opening reads the header and the metadata that follows it (a few kB). Random access stops
    // the first fault on a cold file from starting the kernel's mmap read-ahead of a large
    // window (milliseconds on a busy disk), and asking for the opening bytes up front reads them
    // in one request instead of a fault per page. Afterwards (the callers advise it once the
    // table is open) normal read-ahead suits column scans. The hints are only advice: a kernel that refuses them changes nothing but speed.
    let _ = map.advise(Advice::Random);
    let _ = map.advise_range(Advice::WillNeed, 0, map.len().min(OPENING_BYTES));
    Ok(map)
}

// SAFETY: a memory map aliases the file, so the mapped bytes change (or pages vanish, raising
// SIGBUS) if another process writes or truncates the file while it is mapped. The contract of
// the database file (docs/architecture.md §6) is that it is immutable: a new database is
// written to a new file and renamed over the old path, which leaves existing maps of the old
// inode untouched. Nothing in this crate writes to a file after building it. Within that
// contract the map is an ordinary read-only byte slice, and every read goes through the
// bounds-checked `GestureDb` accessors.
#[allow(unsafe_code)]
fn map_read_only(file: &File) -> std::io::Result<Mmap> {
    unsafe { Mmap::map(file) }
}
