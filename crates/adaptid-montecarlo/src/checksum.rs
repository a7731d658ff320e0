//! XXH64, the 64-bit xxHash of Yann Collet (specification:
//! `doc/xxhash_spec.md` of the xxHash repository), streamed: it checks a
//! shard's files at memory speed, where FNV-1a's byte-serial loop would
//! spend seconds on a gigabyte. Written out here, so it needs no dependency
//! and its value is fixed by the specification.

const P1: u64 = 0x9E37_79B1_85EB_CA87;
const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
const P3: u64 = 0x1656_67B1_9E37_79F9;
const P4: u64 = 0x85EB_CA77_C2B2_AE63;
const P5: u64 = 0x27D4_EB2F_1656_67C5;

fn round(acc: u64, lane: u64) -> u64 {
    acc.wrapping_add(lane.wrapping_mul(P2))
        .rotate_left(31)
        .wrapping_mul(P1)
}

fn merge(acc: u64, v: u64) -> u64 {
    (acc ^ round(0, v)).wrapping_mul(P1).wrapping_add(P4)
}

fn lane(bytes: &[u8]) -> u64 {
    u64::from_le_bytes(bytes[..8].try_into().unwrap_or([0; 8]))
}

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
#[derive(Debug, Clone)]
pub struct Xxh64 {
    v: [u64; 4],
    buffer: [u8; 32],
    buffered: usize,
    total: u64,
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
        Self {
            v: [P1.wrapping_add(P2), P2, 0, 0u64.wrapping_sub(P1)],
            buffer: [0; 32],
            buffered: 0,
            total: 0,
        }
    }

    /// The hash of `bytes` at once.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// assert_ne!(Xxh64::of(b"a"), Xxh64::of(b"b"));
    /// ```
    pub fn of(bytes: &[u8]) -> u64 {
        let mut h = Self::new();
        h.update(bytes);
        h.finish()
    }

    fn stripe(&mut self, s: &[u8]) {
        for (k, v) in self.v.iter_mut().enumerate() {
            *v = round(*v, lane(&s[8 * k..]));
        }
    }

    /// Adds `bytes`.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// let data: Vec<u8> = (0..100u8).collect();
    /// let mut h = Xxh64::new();
    /// for chunk in data.chunks(7) { h.update(chunk); }
    /// assert_eq!(h.finish(), Xxh64::of(&data));
    /// ```
    pub fn update(&mut self, mut bytes: &[u8]) {
        self.total += bytes.len() as u64;
        if self.buffered > 0 {
            let take = (32 - self.buffered).min(bytes.len());
            self.buffer[self.buffered..self.buffered + take].copy_from_slice(&bytes[..take]);
            self.buffered += take;
            bytes = &bytes[take..];
            if self.buffered < 32 {
                return;
            }
            let buffer = self.buffer;
            self.stripe(&buffer);
            self.buffered = 0;
        }
        let mut stripes = bytes.chunks_exact(32);
        for s in &mut stripes {
            self.stripe(s);
        }
        let rest = stripes.remainder();
        self.buffer[..rest.len()].copy_from_slice(rest);
        self.buffered = rest.len();
    }

    /// The hash of everything added.
    ///
    /// ```
    /// use adaptid_montecarlo::checksum::Xxh64;
    /// let mut h = Xxh64::new();
    /// h.update(b"abc");
    /// assert_eq!(h.finish(), 0x44BC_2CF5_AD77_0999);
    /// ```
    pub fn finish(&self) -> u64 {
        let mut h = if self.total >= 32 {
            let [v1, v2, v3, v4] = self.v;
            let mut h = v1
                .rotate_left(1)
                .wrapping_add(v2.rotate_left(7))
                .wrapping_add(v3.rotate_left(12))
                .wrapping_add(v4.rotate_left(18));
            for v in self.v {
                h = merge(h, v);
            }
            h
        } else {
            P5
        };
        h = h.wrapping_add(self.total);
        let mut rest = &self.buffer[..self.buffered];
        while rest.len() >= 8 {
            h = (h ^ round(0, lane(rest)))
                .rotate_left(27)
                .wrapping_mul(P1)
                .wrapping_add(P4);
            rest = &rest[8..];
        }
        if rest.len() >= 4 {
            let w = u32::from_le_bytes(rest[..4].try_into().unwrap_or([0; 4]));
            h = (h ^ u64::from(w).wrapping_mul(P1))
                .rotate_left(23)
                .wrapping_mul(P2)
                .wrapping_add(P3);
            rest = &rest[4..];
        }
        for &b in rest {
            h = (h ^ u64::from(b).wrapping_mul(P5))
                .rotate_left(11)
                .wrapping_mul(P1);
        }
        h ^= h >> 33;
        h = h.wrapping_mul(P2);
        h ^= h >> 29;
        h = h.wrapping_mul(P3);
        h ^ (h >> 32)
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
