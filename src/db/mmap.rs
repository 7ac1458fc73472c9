//! Opening a table file through a read-only memory map: one of the crate's three `unsafe` calls
//! (the others call AVX-compiled loops in `pitch.rs` and `gemaps/formants.rs`).

use std::fs::File;
use std::path::Path;

use memmap2::{Advice, Mmap};

use super::{DbError, GestureDb};

/// Bytes read ahead for opening: the header and the metadata after it (the default database's
/// header and metadata take 29 kB; a larger one faults the rest in page by page).
const OPENING_BYTES: usize = 64 * 1024;

/// Maps `path` read-only and opens it as a table (header and bounds checks only; pages are
/// read from disk as queries touch them).
///
/// # Errors
/// [`DbError::Io`] if the file cannot be opened or mapped; otherwise as [`GestureDb::open`].
pub fn open_mmap(path: &Path) -> Result<GestureDb<Mmap>, DbError> {
    let io = |source| DbError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let map = map_read_only(&file).map_err(io)?;
    // Opening reads the header and the metadata that follows it (a few kB). Random access stops
    // the first fault on a cold file from starting the kernel's mmap read-ahead of a large
    // window (milliseconds on a busy disk), and asking for the opening bytes up front reads them
    // in one request instead of a fault per page. Afterwards normal read-ahead suits column
    // scans. The hints are only advice: a kernel that refuses them changes nothing but speed.
    let _ = map.advise(Advice::Random);
    let _ = map.advise_range(Advice::WillNeed, 0, map.len().min(OPENING_BYTES));
    let db = GestureDb::open(map)?;
    let _ = db.storage().advise(Advice::Normal);
    Ok(db)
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
