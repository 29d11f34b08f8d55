//! The FNV-1a hash of the recordings' fingerprints.

/// FNV-1a (64 bit, offset basis `0xcbf29ce484222325`, prime `0x100000001b3`) over 64-bit
/// words: the fingerprints of the recordings (`sim::record::beliefs_fnv1a`,
/// [`SolvabilityCheck::fingerprint`](super::SolvabilityCheck::fingerprint)).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Fnv1a {
    /// The empty hash.
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    /// Hashes one word.
    pub fn word(&mut self, w: u64) {
        self.0 ^= w;
        self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
    }

    /// Hashes each value's IEEE-754 bits as a word.
    pub fn values(&mut self, values: impl IntoIterator<Item = f64>) {
        for v in values {
            self.word(v.to_bits());
        }
    }

    /// The hash.
    pub fn finish(self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}
