//! The built-in database's content id, computed once when the binary is built rather than at
//! every start: hashing the 36 MB table took a tenth of a `generate` run. `src/builtin.rs`
//! embeds the same file and a unit test checks the id against `digest::sha256_id` of the
//! embedded bytes, so the two cannot drift.

use sha2::Digest;
use std::fmt::Write;

fn main() {
    const DATABASE: &str = "db/default.egdb";
    println!("cargo::rerun-if-changed={DATABASE}");
    let bytes = std::fs::read(DATABASE).unwrap_or_else(|e| panic!("cannot read {DATABASE}: {e}"));
    let mut id = String::from("sha256:");
    for b in sha2::Sha256::digest(&bytes) {
        let _ = write!(id, "{b:02x}");
    }
    println!("cargo::rustc-env=EXPRESSGESTURE_BUILTIN_DATABASE_ID={id}");
}
