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

/// Angle steps up to this size are taken by rotation in [`sin_cos_ahead`]; larger ones
/// (and NaN) by [`sin_cos`] of the sum.
pub(crate) const ROTATION_LIMIT: f64 = 0.125;

// Taylor coefficients of sin d − d and cos d − 1 (1/3!, 1/5!, … rounded to f64).
const T3: f64 = -1.0 / 6.0;
const T5: f64 = 1.0 / 120.0;
const T7: f64 = -1.0 / 5040.0;
const T9: f64 = 1.0 / 362_880.0;
const T4: f64 = 1.0 / 24.0;
const T6: f64 = -1.0 / 720.0;
const T8: f64 = 1.0 / 40_320.0;
const T10: f64 = -1.0 / 3_628_800.0;

/// (sin(θ + d), cos(θ + d)) of every lane from (sin θ, cos θ) = (`s`, `c`): for
/// |d| ≤ [`ROTATION_LIMIT`] by rotating through d, whose sine and cosine come from their
/// Taylor series, with neither a reduction nor a quadrant; other lanes from [`sin_cos`] of
/// θ + d. This is how the mechanism model gets the rotor angle's sine and cosine at the
/// RK4 stages after the first: one reduction per step instead of three.
///
/// Error: the series stop before d¹¹/11! and d¹²/12!, below 3 · 10⁻¹⁸ and 10⁻¹⁹ at
/// |d| = 1/8, and the rotation is written as sin θ + (sin θ (cos d − 1) + cos θ sin d), so
/// its terms are at most ~|d| and round well below an ulp of 1: the result is within an ulp
/// of 1 of the exact rotation of (`s`, `c`), which [`sin_cos`] gives within two.
#[inline(always)]
pub(crate) fn sin_cos_ahead<L: Lane>(theta: L, s: L, c: L, d: L) -> (L, L) {
    let z = d * d;
    let sin_d =
        d + (d * z) * (L::splat(T3) + z * (L::splat(T5) + z * (L::splat(T7) + z * L::splat(T9))));
    let cos_d_m1 = z
        * (L::splat(-0.5)
            + z * (L::splat(T4) + z * (L::splat(T6) + z * (L::splat(T8) + z * L::splat(T10)))));
    let mut sin = s + (s * cos_d_m1 + c * sin_d);
    let mut cos = c + (c * cos_d_m1 - s * sin_d);
    let small = d.simd_abs().simd_le(L::splat(ROTATION_LIMIT));
    if (!small).any() {
        let (s_far, c_far) = sin_cos(theta + d);
        sin = sin.select(small, s_far);
        cos = cos.select(small, c_far);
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
    fn rotating_ahead_is_within_three_ulps_of_one_of_libm_and_far_steps_are_sin_cos() {
        // θ = k 2⁻¹⁰ and d = j 2⁻³⁰ have few bits, so θ + d is exact and libm's sin and
        // cos of it are the reference (within half an ulp): the bound is sin_cos's two
        // ulps of 1 for (sin θ, cos θ), the rotation's one, and libm's half.
        let mut worst = 0.0f64;
        for k in (-3000i32..30_000).step_by(7) {
            let theta = f64::from(k) / 1024.0;
            let (s, c) = sin_cos(theta);
            for j in [
                -134_217_728i32,
                -99_999_999,
                -1_000_003,
                -1,
                0,
                1,
                77,
                1 << 20,
                54_321_987,
                134_217_728,
            ] {
                let d = f64::from(j) / f64::from(1u32 << 30);
                assert!(d.abs() <= ROTATION_LIMIT && theta + d - theta == d);
                let (sa, ca) = sin_cos_ahead(theta, s, c, d);
                worst = worst
                    .max(err(sa, libm::sin(theta + d)))
                    .max(err(ca, libm::cos(theta + d)));
            }
        }
        assert!(worst <= 6.0, "{worst} half-ulps of 1");
        // Beyond the limit (and NaN) the lane is sin_cos of the sum, bit for bit.
        for d in [0.125 + 1e-12, -0.2, 3.0, f64::NAN] {
            let theta = 1.3;
            let (s, c) = sin_cos(theta);
            let (sa, ca) = sin_cos_ahead(theta, s, c, d);
            let (sw, cw) = sin_cos(theta + d);
            assert_eq!(
                (sa.to_bits(), ca.to_bits()),
                (sw.to_bits(), cw.to_bits()),
                "{d}"
            );
        }
    }

    #[test]
    fn rotating_ahead_on_wide_lanes_gives_each_lanes_scalar_bits() {
        // A far lane among near ones must not change the near lanes' results.
        let thetas = [0.3, -2.0, 17.25, 5.0, 100.0, -0.0, 2.5, 5.5];
        let ds = [1e-4, 0.5, -0.1, 0.125, -3.0, 0.0, 1e-9, f64::NAN];
        let t8 = F64x8::from_fn(|i| thetas[i]);
        let (s8, c8) = sin_cos(t8);
        let (sa8, ca8) = sin_cos_ahead(t8, s8, c8, F64x8::from_fn(|i| ds[i]));
        for i in 0..8 {
            let (s, c) = sin_cos(thetas[i]);
            let (sa, ca) = sin_cos_ahead(thetas[i], s, c, ds[i]);
            assert_eq!(sa8.extract(i).to_bits(), sa.to_bits(), "sin, lane {i}");
            assert_eq!(ca8.extract(i).to_bits(), ca.to_bits(), "cos, lane {i}");
        }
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
