//! Lane-wise sine and cosine for the hot loop: the same bits on every lane type.
//!
//! The mechanism model (eq. 18 with each pair's rotor angle,
//! [`crate::model::actuator_dynamics`]) needs sin θ and cos θ of every lane at every RK4
//! stage. Calling libm lane by lane keeps the loop scalar; [`sin_cos`] is written with the
//! [`Lane`] operations only (IEEE add, sub, mul and abs, no masks in the common path and
//! no fused multiply-add), so LLVM vectorizes it and every lane type, hence every
//! instruction set, gives the same bits for the same angle.
//!
//! The method is fdlibm's (Sun, 1993), as in libm: the angle is reduced to
//! r = x − n π/2, |r| ≤ π/4, by Cody and Waite's three-part π/2 (`__ieee754_rem_pio2`'s
//! medium case), and sin r and cos r are fdlibm's `__kernel_sin` and `__kernel_cos`
//! polynomials, whose own error is below 2⁻⁵⁸ on |r| ≤ π/4. The reduction is exact up to
//! the last subtraction for |n| < 2²⁰; angles beyond [`REDUCED_LIMIT`] (or NaN) go to libm
//! lane by lane, which also depends on that lane's angle alone.

// fdlibm's constants as published (21 digits); the compiler rounds each to its f64.
#![allow(clippy::excessive_precision)]

use crate::lane::{Lane, Mask};

/// 1.5 · 2⁵²: for |y| < 2⁵¹, `(y + ROUND) − ROUND` is y rounded to the nearest integer
/// (ties to even) in round-to-nearest arithmetic.
const ROUND: f64 = 6_755_399_441_055_744.0;
/// π/2 in three parts: the first 33 bits, the next 33 bits, and the rest (fdlibm's
/// `pio2_1`, `pio2_2`, `pio2_2t`). n · `PIO2_1` and n · `PIO2_2` are exact for |n| < 2²⁰.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;

/// Angles up to this size are reduced in the lanes (|n| ≤ 2/π · 10⁶ < 2²⁰); larger ones, and
/// NaN, go to libm.
pub(crate) const REDUCED_LIMIT: f64 = 1.0e6;

// fdlibm's __kernel_sin coefficients.
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
// fdlibm's __kernel_cos coefficients.
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// Rounds each lane of `y` (|y| < 2⁵¹) to the nearest integer, ties to even.
#[inline(always)]
fn round<L: Lane>(y: L) -> L {
    let magic = L::splat(ROUND);
    (y + magic) - magic
}

/// (sin x, cos x) of every lane, within two units in the last place of 1 of libm's (the
/// tests' bound) and bit-identical on every lane type.
#[inline(always)]
pub(crate) fn sin_cos<L: Lane>(x: L) -> (L, L) {
    // r = x − n π/2 with n the nearest integer to 2x/π.
    let n = round(x * L::splat(std::f64::consts::FRAC_2_PI));
    let r = ((x - n * L::splat(PIO2_1)) - n * L::splat(PIO2_2)) - n * L::splat(PIO2_2T);

    let z = r * r;
    let one = L::splat(1.0);
    let p = L::splat(S2)
        + z * (L::splat(S3) + z * (L::splat(S4) + z * (L::splat(S5) + z * L::splat(S6))));
    let sin_r = r + (z * r) * (L::splat(S1) + z * p);
    let q = z
        * (L::splat(C1)
            + z * (L::splat(C2)
                + z * (L::splat(C3) + z * (L::splat(C4) + z * (L::splat(C5) + z * L::splat(C6))))));
    let hz = L::splat(0.5) * z;
    let w = one - hz;
    let cos_r = w + (((one - w) - hz) + z * q);

    // The quadrant t = n mod 4 in {0, 1, 2, 3} by exact arithmetic on small integers, no
    // masks: floor(n/4) = round(n/4 − 3/8), as n/4 − 3/8 lies within 3/8 of floor(n/4).
    let t = n - L::splat(4.0) * round(n * L::splat(0.25) - L::splat(0.375));
    // hs = floor(t/2): sin is negative in quadrants 2 and 3; odd = t mod 2 swaps sin and
    // cos; hc = 1 in quadrants 1 and 2, where cos is negative.
    let hs = round(t * L::splat(0.5) - L::splat(0.25));
    let odd = t - L::splat(2.0) * hs;
    let hc = L::splat(1.5) - (t - L::splat(1.5)).simd_abs();
    let even = one - odd;
    // Products with 0 or 1, sums with a zero and products with ±1 are exact (a zero result
    // may lose its sign).
    let two = L::splat(2.0);
    let mut sin = (sin_r * even + cos_r * odd) * (one - two * hs);
    let mut cos = (cos_r * even + sin_r * odd) * (one - two * hc);

    let reduced = x.simd_abs().simd_le(L::splat(REDUCED_LIMIT));
    if (!reduced).any() {
        for i in 0..L::LANES {
            if !reduced.test(i) {
                sin.replace(i, libm::sin(x.extract(i)));
                cos.replace(i, libm::cos(x.extract(i)));
            }
        }
    }
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lane::F64x8;

    /// Absolute distance in units of 2⁻⁵³ (half an ulp of 1).
    fn err(a: f64, b: f64) -> f64 {
        (a - b).abs() / f64::EPSILON * 2.0
    }

    #[test]
    fn the_parts_of_pi_over_2_sum_to_it_and_multiply_exactly() {
        // The first two parts round to π/2; the third is what they leave out of it.
        assert_eq!(PIO2_1 + PIO2_2, std::f64::consts::FRAC_PI_2);
        // The first two parts have at most 33 significant bits, so n · part is exact for
        // |n| < 2²⁰: the product's low 20 bits of mantissa are zero.
        for part in [PIO2_1, PIO2_2] {
            let m = part.to_bits() & ((1u64 << 52) - 1);
            assert_eq!(m & ((1u64 << 20) - 1), 0, "{part:e}");
        }
    }

    /// Error bound: the polynomials' own error is below 2⁻⁵⁸ (fdlibm), their evaluation
    /// and the last subtraction of the reduction round at most a few times at ≤ 1, and
    /// libm is within one ulp of the truth; together within 2 ulp of 1 (2⁻⁵¹) of libm.
    #[test]
    fn sin_and_cos_are_within_two_ulps_of_one_of_libm_over_the_reduced_range() {
        let mut worst = 0.0f64;
        let mut k = 0u64;
        let mut x = -200.0;
        while x < 2000.0 {
            let (s, c) = sin_cos(x);
            worst = worst.max(err(s, libm::sin(x))).max(err(c, libm::cos(x)));
            k += 1;
            // An irrational step visits every phase of the quadrants.
            x += 0.000_731_415_926_535_9 * (1.0 + (k % 7) as f64);
        }
        for x in [
            0.0,
            1e-300,
            1e-8,
            0.785,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            3.0 * std::f64::consts::FRAC_PI_2,
            std::f64::consts::TAU,
            1e5 + 0.3,
            9.99e5,
        ] {
            for x in [x, -x] {
                let (s, c) = sin_cos(x);
                worst = worst.max(err(s, libm::sin(x))).max(err(c, libm::cos(x)));
            }
        }
        assert!(worst <= 4.0, "{worst} half-ulps of 1");
    }

    #[test]
    fn multiples_of_pi_over_2_land_on_their_quadrants() {
        for n in -40i32..40 {
            let x = f64::from(n) * std::f64::consts::FRAC_PI_2;
            let (s, c) = sin_cos(x);
            let (want_s, want_c) = match n.rem_euclid(4) {
                0 => (0.0, 1.0),
                1 => (1.0, 0.0),
                2 => (0.0, -1.0),
                _ => (-1.0, 0.0),
            };
            assert!(
                (s - want_s).abs() < 1e-14 && (c - want_c).abs() < 1e-14,
                "{n}: {s} {c}"
            );
        }
    }

    #[test]
    fn wide_lanes_give_the_scalar_bits_and_large_angles_and_nan_are_libms() {
        let xs = [
            0.3,
            -2.0e6,
            17.25,
            f64::NAN,
            123_456.789,
            -0.0,
            1.0e7 + 0.5,
            5.5,
        ];
        let (s8, c8) = sin_cos(F64x8::from_fn(|i| xs[i]));
        for (i, &x) in xs.iter().enumerate() {
            let (s, c) = sin_cos(x);
            assert_eq!(s8.extract(i).to_bits(), s.to_bits(), "sin {x}");
            assert_eq!(c8.extract(i).to_bits(), c.to_bits(), "cos {x}");
            if x.is_nan() || x.abs() > REDUCED_LIMIT {
                assert_eq!(s.to_bits(), libm::sin(x).to_bits());
                assert_eq!(c.to_bits(), libm::cos(x).to_bits());
            }
        }
    }
}
