//! XXH64, the 64-bit xxHash of Yann Collet (specification:
//! `doc/xxhash_spec.md` of the xxHash repository), streamed: it checks a
//! shard's files at memory speed, where FNV-1a's byte-serial loop would
//! spend seconds on a gigabyte. The hash is the `xxhash-rust` crate's; this
//! module fixes the seed (0) and the tag shard.json writes.

/// A streamed XXH64 of seed 0.
///
/// ```
/// use adaptid_montecarlo::checksum::Xxh64;
/// let mut h = Xxh64::new();
/// h.update(b"ab");
/// h.update(b"c");
/// assert_eq!(h.finish(), Xxh64::of(b"abc"));
/// assert_eq!(Xxh64::of(b""), 0xEF46_DB37_51D8_E999);
/// ```
#[derive(Clone)]
pub struct Xxh64(xxhash_rust::xxh64::Xxh64);

impl core::fmt::Debug for Xxh64 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Xxh64({:016x} so far)", self.finish())
    }
}

impl Default for Xxh64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Xxh64 {
    /// A hash of nothing yet.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// assert_eq!(Xxh64::new().finish(), Xxh64::of(b""));
    /// ```
    pub fn new() -> Self {
        Self(xxhash_rust::xxh64::Xxh64::new(0))
    }

    /// The hash of `bytes` at once.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// assert_eq!(Xxh64::of(b"abc"), 0x44BC_2CF5_AD77_0999);
    /// ```
    pub fn of(bytes: &[u8]) -> u64 {
        xxhash_rust::xxh64::xxh64(bytes, 0)
    }

    /// Adds `bytes` to the hash.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// let mut h = Xxh64::new();
    /// h.update(b"a");
    /// assert_eq!(h.finish(), Xxh64::of(b"a"));
    /// ```
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The hash of everything added so far (more may still be added).
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// let mut h = Xxh64::new();
    /// h.update(b"abc");
    /// assert_eq!(h.finish(), 0x44BC_2CF5_AD77_0999);
    /// ```
    pub fn finish(&self) -> u64 {
        self.0.digest()
    }
}

/// `xxh64:` and the 16 hex digits of the hash, as shard.json writes it.
///
/// ```
/// use adaptid_montecarlo::checksum::tag;
/// assert_eq!(tag(0xEF46_DB37_51D8_E999), "xxh64:ef46db3751d8e999");
/// ```
pub fn tag(hash: u64) -> String {
    format!("xxh64:{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values() {
        // From the xxHash reference implementation (xxhsum -H64).
        assert_eq!(Xxh64::of(b""), 0xef46db3751d8e999);
        assert_eq!(Xxh64::of(b"a"), 0xd24ec4f1a98c6e5b);
        assert_eq!(Xxh64::of(b"abc"), 0x44bc2cf5ad770999);
        assert_eq!(
            Xxh64::of(b"Nobody inspects the spammish repetition"),
            0xfbcea83c8a378bf1
        );
    }

    #[test]
    fn streaming_in_any_pieces_is_the_hash_at_once() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 7 + 3) as u8).collect();
        for piece in [1, 3, 31, 32, 33, 64, 999] {
            let mut h = Xxh64::new();
            for c in data.chunks(piece) {
                h.update(c);
            }
            assert_eq!(h.finish(), Xxh64::of(&data), "pieces of {piece}");
        }
    }
}
