//! What the core crate's integration tests share.

/// xorshift64 (13, 7, 17): deterministic draws, the same on every run and
/// machine, for tests that cannot reach the crate's own test generator.
pub struct Xorshift(pub u64);

impl Xorshift {
    /// The next state (never 0 from a state that is not).
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// A number in `[0, 1)` from the next state's top 53 bits.
    #[allow(dead_code)] // not every test file draws floats
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}
