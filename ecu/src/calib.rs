//! ADC calibration: raw counts → SI, with a valid raw range.

use crate::Float;

/// Linear calibration of one sensor channel: `si = gain · counts + offset`, accepted only for
/// raw counts in `[raw_min, raw_max]`. Counts outside that range (open wire, short to a rail,
/// sensor supply lost) are a sensor fault, not a measurement.
///
/// In [`Float`], the controller's type (f32 by default: two hardware operations per channel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// SI units per count.
    pub gain: Float,
    /// SI value at 0 counts.
    pub offset: Float,
    /// Lowest valid raw reading [counts].
    pub raw_min: u16,
    /// Highest valid raw reading [counts].
    pub raw_max: u16,
}

/// A raw reading outside the valid range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutOfRange;

impl Calibration {
    /// Counts → SI, or [`OutOfRange`].
    pub fn convert(&self, counts: u16) -> Result<Float, OutOfRange> {
        if counts < self.raw_min || counts > self.raw_max {
            return Err(OutOfRange);
        }
        Ok(self.gain * Float::from(counts) + self.offset)
    }

    /// Inverse (nearest count, saturating), for test stimuli and board simulations.
    pub fn counts_of(&self, si: f64) -> u16 {
        let c = libm_round((si - f64::from(self.offset)) / f64::from(self.gain));
        if c.is_nan() || c <= 0.0 {
            0
        } else if c >= 65535.0 {
            65535
        } else {
            c as u16
        }
    }

    /// Example position sensor: 12-bit ADC, 0.5..4.5 V over −1..26 mm on a 0..5 V range
    /// (counts 410..3686); 10 counts of margin at each end before a reading is invalid.
    pub const POSITION_12BIT: Calibration = Calibration {
        gain: (27.0e-3 / 3276.0) as Float,
        offset: (-1.0e-3 - 410.0 * (27.0e-3 / 3276.0)) as Float,
        raw_min: 400,
        raw_max: 3696,
    };

    /// Example pressure sensor: 12-bit ADC, 0.5..4.5 V over 0..16 bar absolute
    /// (counts 410..3686); 10 counts of margin at each end.
    pub const PRESSURE_12BIT: Calibration = Calibration {
        gain: (16.0e5 / 3276.0) as Float,
        offset: (-410.0 * (16.0e5 / 3276.0)) as Float,
        raw_min: 400,
        raw_max: 3696,
    };
}

fn libm_round(x: f64) -> f64 {
    // floor(x + 0.5) without libm (this crate does not need it anywhere else).
    let t = x + 0.5;
    let i = t as i64 as f64;
    if i > t {
        i - 1.0
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converts_inside_the_range_and_rejects_outside() {
        let c = Calibration::POSITION_12BIT;
        // Within the rounding of the type (f32: about 1e-9 m at 26 mm).
        let lo = f64::from(c.convert(410).unwrap());
        let hi = f64::from(c.convert(3686).unwrap());
        assert!((lo - -1.0e-3).abs() < 1e-8, "{lo}");
        assert!((hi - 26.0e-3).abs() < 1e-8, "{hi}");
        assert_eq!(c.convert(399), Err(OutOfRange));
        assert_eq!(c.convert(3697), Err(OutOfRange));
        assert!(c.convert(400).is_ok() && c.convert(3696).is_ok());
        assert_eq!(c.convert(0), Err(OutOfRange));
        assert_eq!(c.convert(4095), Err(OutOfRange));
    }

    #[test]
    fn counts_of_inverts_convert() {
        for c in [Calibration::POSITION_12BIT, Calibration::PRESSURE_12BIT] {
            for n in [400u16, 410, 1000, 2047, 3686, 3696] {
                assert_eq!(c.counts_of(f64::from(c.convert(n).unwrap())), n);
            }
        }
        let p = Calibration::PRESSURE_12BIT;
        let one_bar = f64::from(p.convert(p.counts_of(1.0e5)).unwrap());
        assert!((one_bar - 1.0e5).abs() <= f64::from(p.gain) / 2.0 + 0.05);
    }
}
