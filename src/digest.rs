//! Content identifiers: the `sha256:` + lowercase hex form that database ids, model ids and
//! source checksums share.

use std::fmt::Write as _;

use sha2::Digest as _;

/// `sha256:` followed by the 64 lowercase hex digits of the bytes' SHA-256.
pub fn sha256_id(bytes: &[u8]) -> String {
    sha256_id_of_parts(&[bytes])
}

/// The bytes' SHA-256 digest itself.
pub fn sha256(bytes: &[u8]) -> [u8; 32] {
    sha2::Sha256::digest(bytes).into()
}

/// [`sha256_id`] of the concatenated `parts`, without concatenating them.
pub fn sha256_id_of_parts(parts: &[&[u8]]) -> String {
    let mut hasher = sha2::Sha256::new();
    for part in parts {
        hasher.update(part);
    }
    let digest = hasher.finalize();
    let mut id = String::with_capacity(7 + 64);
    id.push_str("sha256:");
    for b in digest.iter() {
        // Writing to a String cannot fail.
        let _ = write!(id, "{b:02x}");
    }
    id
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_id_of_nothing_is_the_well_known_empty_digest() {
        assert_eq!(
            super::sha256_id(b""),
            "sha256:e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    #[test]
    fn parts_hash_as_their_concatenation() {
        assert_eq!(
            super::sha256_id_of_parts(&[b"ab", b"", b"c"]),
            super::sha256_id(b"abc")
        );
    }
}
