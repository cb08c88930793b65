//! The tests' deterministic PRNG (xorshift64*): the same stream on every machine, no dependency.

#![allow(dead_code)]

pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    /// Uniform in [lo, hi).
    pub fn unif(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    /// Mostly plausible values, sometimes garbage (NaN, Inf, huge, negative zero).
    pub fn wild(&mut self, lo: f64, hi: f64) -> f64 {
        match self.next() % 16 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => self.unif(-1e30, 1e30),
            4 => -0.0,
            _ => self.unif(lo, hi),
        }
    }
}
