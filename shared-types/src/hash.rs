//! Bit-exact hashing of simulation state.
//!
//! FNV-1a (64 bit) over the raw bits of every value fed in, in the order fed. It is not a
//! cryptographic hash; it is a fingerprint that changes when any bit of the state changes, and is
//! the same on every run, process and machine of one platform (no random keys, unlike `std`'s
//! `DefaultHasher` with `RandomState`).

/// Incremental FNV-1a 64-bit hasher over `f32`/`f64`/integer bit patterns.
#[derive(Clone, Copy, Debug)]
pub struct StateHasher {
    state: u64,
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

impl Default for StateHasher {
    fn default() -> Self {
        Self::new()
    }
}

impl StateHasher {
    /// A hasher in its initial state.
    pub const fn new() -> Self {
        Self { state: FNV_OFFSET }
    }

    /// Feeds raw bytes.
    pub fn bytes(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.state ^= u64::from(*b);
            self.state = self.state.wrapping_mul(FNV_PRIME);
        }
    }

    /// Feeds the bit pattern of an `f32` (so `-0.0` and `0.0` differ, as they do in the state).
    pub fn f32(&mut self, x: f32) {
        self.bytes(&x.to_bits().to_le_bytes());
    }

    /// Feeds the bit pattern of an `f64`.
    pub fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }

    /// Feeds a `u64`.
    pub fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.state
    }
}

/// FNV-1a 64 of a byte string in one call: the fingerprint of a file's text (policy files,
/// URDFs, configs), a container's payload, or θ's bits.
pub fn of_bytes(bytes: &[u8]) -> u64 {
    let mut h = StateHasher::new();
    h.bytes(bytes);
    h.finish()
}

/// Formats a hash the way every command prints it: 16 lower-case hex digits.
pub fn hex(hash: u64) -> String {
    format!("{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_vector() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (reference value of the algorithm).
        let mut h = StateHasher::new();
        h.bytes(b"a");
        assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn sign_of_zero_changes_hash() {
        let mut a = StateHasher::new();
        a.f32(0.0);
        let mut b = StateHasher::new();
        b.f32(-0.0);
        assert_ne!(a.finish(), b.finish());
    }
}
