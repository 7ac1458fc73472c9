//! Opening a table file through a read-only memory map: the one `unsafe` call in the crate.

use std::fs::File;
use std::path::Path;

use memmap2::{Advice, Mmap};

use super::{DbError, GestureDb};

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
    // Opening touches two pages (header, metadata). Without this hint the first fault on a cold
    // file starts the kernel's mmap read-ahead of a large window, which costs milliseconds on a
    // busy disk; afterwards normal read-ahead suits column scans. The hints are only advice, so
    // a kernel that refuses them changes nothing but speed.
    let _ = map.advise(Advice::Random);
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
