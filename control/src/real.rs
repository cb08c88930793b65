//! The float type of the controller: `f64` (the default, what the FMU has always
//! computed) or `f32` (what the Cortex-M4F's single-precision FPU does in hardware; f64 is
//! software arithmetic there and costs about 15 times as many instructions per step).
//!
//! Every law, filter and estimator is written once, generic over [`Real`]. Both
//! implementations use only IEEE 754 operations that are correctly rounded on every target
//! (+, −, ×, ÷, comparisons, conversions) and `libm`'s exp/ln/sqrt written in the same
//! arithmetic, so a given type computes the same bits on the host and on the MCU: the
//! ClutchController FMU with `precision = single` is the f32 firmware, bit for bit.
//!
//! Constants are written once in f64 (`R::of(0.5)`) and rounded to the nearest `R`; for
//! f64 that is the identity, so the f64 controller computes exactly what it did before the
//! type was generic.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A float type the controller can compute in: f32 or f64.
pub trait Real:
    Copy
    + Debug
    + Default
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// NaN ("not computed" in the lean outputs, "no previous sample").
    const NAN: Self;
    /// +∞.
    const INFINITY: Self;
    /// The name the FMU and the documentation use: "double" or "single".
    const NAME: &'static str;
    /// Relative margin of the logarithm bounds in `cache::s_sign` [-]: far above the
    /// rounding of u/q and of libm's log in this type (a few 2⁻⁵³ for f64, 2⁻²⁴ for f32).
    const SIGN_MARGIN: f64;
    /// Nearest value of this type to `x` (IEEE round to nearest; ±∞ beyond the range).
    fn of(x: f64) -> Self;
    /// The exact f64 value (widening is exact).
    fn to_f64(self) -> f64;
    /// Nearest value to the integer `n` (exact up to 2²⁴ for f32).
    fn of_u32(n: u32) -> Self;
    /// e^x (libm).
    fn exp(self) -> Self;
    /// Natural logarithm (libm).
    fn ln(self) -> Self;
    /// Square root (libm; correctly rounded).
    fn sqrt(self) -> Self;
    /// x solving a·x = b for a symmetric positive definite 3x3 `a` (rows), by nalgebra's
    /// U·D·Uᵀ factorisation; None if `a` is not positive definite (a pivot of D not > 0).
    /// Not Cholesky: its three square roots are software on the M4F (libm; the FPU's
    /// VSQRT is not reachable through nalgebra) and were most of its cost there (measured
    /// once under QEMU with a throwaway bench, not kept: 205 instructions per Cholesky solve,
    /// 88 with U·D·Uᵀ; the PIL's worst step guards the whole).
    fn spd_solve3(a: [[Self; 3]; 3], b: [Self; 3]) -> Option<[Self; 3]>;
    /// |x|.
    fn abs(self) -> Self;
    /// Largest integer ≤ x.
    fn floor(self) -> Self;
    /// Nearest integer, halves away from zero.
    fn round(self) -> Self;
    /// Neither NaN nor ±∞.
    fn is_finite(self) -> bool;
    /// Is NaN.
    fn is_nan(self) -> bool;
    /// The larger, ignoring a NaN operand (as `f64::max`); of two equal values (±0) `self`,
    /// on every platform.
    fn max(self, other: Self) -> Self;
    /// The smaller, ignoring a NaN operand (as `f64::min`); of two equal values (±0) `self`,
    /// on every platform.
    fn min(self, other: Self) -> Self;
    /// The bit pattern, widened to u64 (a cache key: equal bits, equal value).
    fn bits(self) -> u64;
    /// Saturating conversion to usize (NaN → 0), as `x as usize`.
    fn to_usize(self) -> usize;
    /// Saturating conversion to u32 (NaN → 0), as `x as u32`.
    fn to_u32(self) -> u32;
}

macro_rules! impl_real {
    ($t:ty, $name:literal, $margin:literal, $exp:path, $ln:path, $sqrt:path, $abs:path, $floor:path, $round:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const NAN: Self = <$t>::NAN;
            const INFINITY: Self = <$t>::INFINITY;
            const NAME: &'static str = $name;
            const SIGN_MARGIN: f64 = $margin;
            #[inline]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn of_u32(n: u32) -> Self {
                n as $t
            }
            #[inline]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline]
            fn ln(self) -> Self {
                $ln(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            fn spd_solve3(a: [[Self; 3]; 3], b: [Self; 3]) -> Option<[Self; 3]> {
                let [r0, r1, r2] = a;
                let m = nalgebra::Matrix3::from_rows(&[r0.into(), r1.into(), r2.into()]);
                let f = nalgebra::linalg::UDU::new(m)?;
                let (u, d) = (&f.u, &f.d);
                if !(d.x > 0.0 && d.y > 0.0 && d.z > 0.0) {
                    return None;
                }
                // U·y = b and Uᵀ·x = y/d by substitution, written out operation for operation
                // as nalgebra's solve_upper_triangular and tr_solve_upper_triangular compute
                // them (the same bits), because those reach its shape assertions (panic
                // machinery) through dynamic views. U's diagonal is 1 but for u33 = p33·(1/p33).
                let [b0, b1, b2] = b;
                let y2 = b2 / u.m33;
                let y1 = b1 - y2 * u.m23;
                let y0 = (b0 - y2 * u.m13) - y1 * u.m12;
                let [z0, z1, z2] = [y0 / d.x, y1 / d.y, y2 / d.z];
                let x0 = z0 - 0.0;
                let x1 = z1 - (0.0 + u.m12 * x0);
                let x2 = (z2 - ((0.0 + u.m13 * x0) + u.m23 * x1)) / u.m33;
                Some([x0, x1, x2])
            }
            #[inline]
            fn abs(self) -> Self {
                $abs(self)
            }
            #[inline]
            fn floor(self) -> Self {
                $floor(self)
            }
            #[inline]
            fn round(self) -> Self {
                $round(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
            // Written out rather than `<$t>::max/min`: those leave the choice between −0 and +0
            // (equal values) to the platform, and x86-64 and the M4F's libcall differ there.
            // Here a tie returns `self` (what x86-64 gave before), a NaN operand the other one.
            #[inline]
            fn max(self, other: Self) -> Self {
                if self >= other || other.is_nan() { self } else { other }
            }
            #[inline]
            fn min(self, other: Self) -> Self {
                if self <= other || other.is_nan() { self } else { other }
            }
            #[inline]
            fn bits(self) -> u64 {
                u64::from(self.to_bits())
            }
            #[inline]
            fn to_usize(self) -> usize {
                self as usize
            }
            #[inline]
            fn to_u32(self) -> u32 {
                self as u32
            }
        }
    };
}

impl_real!(f64, "double", 1e-12, libm::exp, libm::log, libm::sqrt, libm::fabs, libm::floor, libm::round);
impl_real!(f32, "single", 1e-5, libm::expf, libm::logf, libm::sqrtf, libm::fabsf, libm::floorf, libm::roundf);

/// Which float type a controller computes in (the FMU's `precision` parameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum Precision {
    /// f64 (default).
    #[default]
    Double = 0,
    /// f32, as the Cortex-M4F firmware.
    Single = 1,
}

impl Precision {
    /// From the integer code (FMI Integer/Enumeration).
    pub fn from_i32(v: i32) -> Option<Precision> {
        match v {
            0 => Some(Precision::Double),
            1 => Some(Precision::Single),
            _ => None,
        }
    }
}
