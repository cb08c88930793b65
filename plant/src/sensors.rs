//! Sensors: position quantisation and counter-based noise (no generator state, so any call
//! pattern gives the same samples).

use crate::Plant;

impl Plant {
    pub(crate) fn sensor_index(&self) -> u64 {
        let k = libm::floor(self.t / self.p.sensor_period + 1e-9);
        (k as i64) as u64
    }

    /// Position sensor at time(): x1 + N(0, position_noise²) noise of sample k, then quantised
    /// to a multiple of position_quantum (round to nearest) [m].
    pub fn measured_position(&self) -> f64 {
        let mut x = self.out[0];
        if self.p.position_noise > 0.0 {
            x += self.p.position_noise * gaussian(self.p.seed, self.sensor_index(), 0);
        }
        if self.p.position_quantum > 0.0 {
            x = self.p.position_quantum * libm::round(x / self.p.position_quantum);
        }
        x
    }

    /// Pressure sensor at time(): p + N(0, pressure_noise²) noise of sample k [Pa].
    pub fn measured_pressure(&self) -> f64 {
        let mut pr = self.pressure();
        if self.p.pressure_noise > 0.0 {
            pr += self.p.pressure_noise * gaussian(self.p.seed, self.sensor_index(), 1);
        }
        pr
    }
}

// ---------------------------------------------------------------------------------------------
// Counter-based sensor noise
// ---------------------------------------------------------------------------------------------

/// splitmix64 finaliser (Steele, Lea, Flood 2014; the mixing function of `java.util.SplittableRandom`).
#[inline]
pub fn splitmix64_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `i`-th output (i = 0, 1, ...) of splitmix64 seeded with `seed`:
/// mix(seed + (i+1)·0x9E3779B97F4A7C15). Random access, so no generator state is needed.
#[inline]
pub fn splitmix64_at(seed: u64, i: u64) -> u64 {
    splitmix64_mix(seed.wrapping_add(i.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

/// Standard normal sample for sensor sample `k`, channel `ch` (0 position, 1 pressure): Box-Muller
/// on outputs 4k+2ch and 4k+2ch+1 of splitmix64(seed), with libm's sqrt/log/cos. Depends only on
/// (seed, k, ch).
pub fn gaussian(seed: u64, k: u64, ch: u64) -> f64 {
    let base = k.wrapping_mul(4).wrapping_add(2 * (ch & 1));
    let a = splitmix64_at(seed, base);
    let b = splitmix64_at(seed, base.wrapping_add(1));
    let u1 = ((a >> 11) as f64 + 1.0) * (1.0 / 9_007_199_254_740_992.0); // (0, 1]
    let u2 = (b >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0); // [0, 1)
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
}
