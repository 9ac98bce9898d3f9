//! Exact confidence intervals: Clopper–Pearson for a binomial proportion (capsizes among
//! n samples) and Garwood for a Poisson count (capsizes in an exposure time).
//!
//! Both are quantiles of regularised incomplete beta and gamma functions, computed here
//! from libm's `lgamma`, `log`, `log1p`, `exp` and `expm1` only, so they give the same bits
//! on every platform:
//!
//! - the log-prefactors x^a y^b / B(a, b) and x^a e^(−x) / Γ(a) in Loader's saddle-point
//!   form (the deviance bd0 and the Stirling correction δ), which never subtracts large
//!   logarithms;
//! - I_x(a, b) by the continued fraction of Numerical Recipes (modified Lentz), reflected
//!   above the mean, and beyond the mean with x < 0.01 (a rare event seen a few times in a
//!   huge n) as 1 − P(Bin(a + b − 1, x) ≤ a − 1) summed term by term, where the reflected
//!   fraction would cancel catastrophically;
//! - P(a, x) by its series below a + 1, else by its continued fraction;
//! - every quantile by bisection over the bit patterns of non-negative doubles: at most 64
//!   evaluations, and the answer is the smallest double whose CDF reaches the target.
//!
//! Checked against 40-digit references (mpmath) and scipy to below 10⁻¹⁴ relative for
//! n ≤ 10⁶ (see the tests).

/// Two-sided confidence level of every interval here, 1 − [`ALPHA`].
pub const CONFIDENCE: f64 = 0.95;

/// The error probability of every interval here: 0.05, split evenly between the two
/// tails of a two-sided interval (0.025 is 0.05 / 2 exactly in binary).
pub const ALPHA: f64 = 0.05;

const FPMIN: f64 = 1e-300;
const EPS: f64 = 1e-16;
/// Iterations at most of any continued fraction or series (never reached in the checked
/// range; the last iterate is returned, deterministically, if it were).
const MAXIT: u64 = 100_000_000;
/// Largest a for which I_x(a, b) beyond the mean is summed as a binomial tail.
const BINOM_SUM_MAX_A: f64 = 100_000.0;
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// The Stirling correction δ(y) = ln Γ(y) − [(y − ½) ln y − y + ½ ln 2π].
fn delta(y: f64) -> f64 {
    if y >= 10.0 {
        // Σ_{k=1}^{8} B_2k / (2k (2k − 1) y^(2k−1)), Horner in 1/y².
        const C: [f64; 8] = [
            1.0 / 12.0,
            -1.0 / 360.0,
            1.0 / 1260.0,
            -1.0 / 1680.0,
            1.0 / 1188.0,
            -691.0 / 360_360.0,
            1.0 / 156.0,
            -3617.0 / 122_400.0,
        ];
        let r = 1.0 / y;
        let r2 = r * r;
        let mut s = 0.0;
        for c in C.iter().rev() {
            s = s * r2 + c;
        }
        return s * r;
    }
    libm::lgamma(y) - ((y - 0.5) * libm::log(y) - y + 0.5 * LN_2PI)
}

/// Loader's deviance bd0(x, m) = x ln(x/m) + m − x, by its series when x is near m.
fn bd0(x: f64, m: f64) -> f64 {
    if (x - m).abs() < 0.1 * (x + m) {
        let v = (x - m) / (x + m);
        let mut s = (x - m) * v;
        let mut ej = 2.0 * x * v;
        let v2 = v * v;
        let mut j = 1.0;
        loop {
            ej *= v2;
            let s1 = s + ej / (2.0 * j + 1.0);
            if s1 == s {
                return s1;
            }
            s = s1;
            j += 1.0;
        }
    }
    x * libm::log(x / m) + m - x
}

/// ln[x^a y^b / B(a, b)] with y = 1 − x passed separately (never recomputed as 1 − y,
/// which for a tiny x carries a relative error ε/x).
fn log_beta_prefactor(a: f64, b: f64, x: f64, y: f64) -> f64 {
    let s = a + b;
    -bd0(a, x * s) - bd0(b, y * s) + 0.5 * libm::log(a * b / (std::f64::consts::TAU * s))
        - delta(a)
        - delta(b)
        + delta(s)
}

fn guard(v: f64) -> f64 {
    if v.abs() < FPMIN { FPMIN } else { v }
}

/// The continued fraction of I_x(a, b) (Numerical Recipes' `betacf`, modified Lentz).
fn betacf(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / guard(1.0 - qab * x / qap);
    let mut h = d;
    let mut m = 1.0;
    for _ in 0..MAXIT {
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / guard(1.0 + aa * d);
        c = guard(1.0 + aa / c);
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / guard(1.0 + aa * d);
        c = guard(1.0 + aa / c);
        let de = d * c;
        h *= de;
        if (de - 1.0).abs() < EPS {
            break;
        }
        m += 1.0;
    }
    h
}

/// ln[C(n, k) x^k y^(n−k)], y = 1 − x, in Loader's saddle-point form.
fn log_binomial_pmf(k: f64, n: f64, x: f64, y: f64) -> f64 {
    if k == 0.0 {
        return n * libm::log1p(-x);
    }
    if k == n {
        return n * libm::log(x);
    }
    -bd0(k, n * x) - bd0(n - k, n * y) + 0.5 * libm::log(n / (std::f64::consts::TAU * k * (n - k)))
        - delta(k)
        - delta(n - k)
        + delta(n)
}

/// P(Bin(n, x) ≤ k), summed from i = k down (beyond the mean the terms fall as i does)
/// until a term is below ε of the sum.
fn binomial_lower_tail(k: f64, n: f64, x: f64, y: f64) -> f64 {
    let mut t = libm::exp(log_binomial_pmf(k, n, x, y));
    let mut s = t;
    let r = y / x;
    let mut i = k;
    while i > 0.0 {
        t *= i / (n - i + 1.0) * r;
        s += t;
        i -= 1.0;
        if t < EPS * s {
            break;
        }
    }
    s
}

/// The regularised incomplete beta function I_x(a, b) for whole a, b ≥ 1.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let y = 1.0 - x;
    let below_mean = x < (a + 1.0) / (a + b + 2.0);
    if !below_mean && x < 0.01 && a <= BINOM_SUM_MAX_A {
        return 1.0 - binomial_lower_tail(a - 1.0, a + b - 1.0, x, y);
    }
    if below_mean {
        libm::exp(log_beta_prefactor(a, b, x, y)) * betacf(a, b, x) / a
    } else {
        1.0 - libm::exp(log_beta_prefactor(b, a, y, x)) * betacf(b, a, y) / b
    }
}

/// ln[x^a e^(−x) / Γ(a)].
fn log_gamma_prefactor(a: f64, x: f64) -> f64 {
    -bd0(a, x) + 0.5 * libm::log(a / std::f64::consts::TAU) - delta(a)
}

/// The regularised lower incomplete gamma function P(a, x) for a ≥ 1.
pub fn incomplete_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        let (mut ap, mut s, mut de) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..MAXIT {
            ap += 1.0;
            de *= x / ap;
            s += de;
            if de.abs() < s.abs() * EPS {
                break;
            }
        }
        return s * libm::exp(log_gamma_prefactor(a, x));
    }
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / FPMIN;
    let mut d = 1.0 / b;
    let mut h = d;
    let mut i = 1.0;
    for _ in 0..MAXIT {
        let an = -i * (i - a);
        b += 2.0;
        d = 1.0 / guard(an * d + b);
        c = guard(b + an / c);
        let de = d * c;
        h *= de;
        if (de - 1.0).abs() < EPS {
            break;
        }
        i += 1.0;
    }
    1.0 - libm::exp(log_gamma_prefactor(a, x)) * h
}

/// The smallest double x in (lo, hi] with `cdf(x) >= target`, for a non-decreasing `cdf`
/// and 0 ≤ lo < hi: bisection over the bit patterns, which order non-negative doubles.
fn bisect_bits(cdf: impl Fn(f64) -> f64, target: f64, lo: f64, hi: f64) -> f64 {
    let (mut a, mut b) = (lo.to_bits(), hi.to_bits());
    while b - a > 1 {
        let mid = a + (b - a) / 2;
        if cdf(f64::from_bits(mid)) >= target {
            b = mid;
        } else {
            a = mid;
        }
    }
    f64::from_bits(b)
}

/// The two-sided 95 % Clopper–Pearson interval of a proportion: `k` events in `n` trials
/// (L = B⁻¹(0.025; k, n − k + 1), 0 at k = 0; U = B⁻¹(0.975; k + 1, n − k), 1 at k = n).
/// Its coverage is at least 95 % for every true p. `n = 0` gives (0, 1).
pub fn clopper_pearson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (kf, nf) = (k as f64, n as f64);
    let tail = 0.5 * ALPHA;
    let lo = if k == 0 {
        0.0
    } else {
        bisect_bits(|p| incomplete_beta(kf, nf - kf + 1.0, p), tail, 0.0, 1.0)
    };
    let hi = if k >= n {
        1.0
    } else {
        bisect_bits(
            |p| incomplete_beta(kf + 1.0, nf - kf, p),
            1.0 - tail,
            0.0,
            1.0,
        )
    };
    (lo, hi)
}

/// The one-sided 95 % Clopper–Pearson upper bound B⁻¹(0.95; k + 1, n − k): with no event
/// in n trials exactly 1 − 0.05^(1/n) (the "rule of three" 3/n approximates it).
pub fn clopper_pearson_upper(k: u64, n: u64) -> f64 {
    if n == 0 || k >= n {
        return 1.0;
    }
    if k == 0 {
        return -libm::expm1(libm::log(ALPHA) / n as f64);
    }
    let (kf, nf) = (k as f64, n as f64);
    bisect_bits(
        |p| incomplete_beta(kf + 1.0, nf - kf, p),
        1.0 - ALPHA,
        0.0,
        1.0,
    )
}

/// The two-sided 95 % Garwood interval of the mean of a Poisson count `k`
/// (L = Γ⁻¹(0.025; k), 0 at k = 0; U = Γ⁻¹(0.975; k + 1), unit scale): divide by the
/// exposure for a rate.
pub fn garwood(k: u64) -> (f64, f64) {
    let kf = k as f64;
    let tail = 0.5 * ALPHA;
    let lo = if k == 0 {
        0.0
    } else {
        bisect_bits(|l| incomplete_gamma(kf, l), tail, 0.0, f64::MAX)
    };
    let hi = bisect_bits(|l| incomplete_gamma(kf + 1.0, l), 1.0 - tail, 0.0, f64::MAX);
    (lo, hi)
}

/// The one-sided 95 % Garwood upper bound Γ⁻¹(0.95; k + 1): −ln 0.05 ≈ 2.9957 at k = 0.
pub fn garwood_upper(k: u64) -> f64 {
    if k == 0 {
        return -libm::log(ALPHA);
    }
    let kf = k as f64;
    bisect_bits(
        |l| incomplete_gamma(kf + 1.0, l),
        1.0 - ALPHA,
        0.0,
        f64::MAX,
    )
}

#[cfg(test)]
// Reference values at the digits their sources print.
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b { 0.0 } else { (a - b).abs() / b.abs() }
    }

    // References: scipy.stats.beta.ppf / gamma.ppf, and mpmath at 40 digits where scipy
    // itself is off (marked mp); the research notes' e_stats.out and e_check_mp.out. The
    // algorithm reproduced them to 6.3e-16 relative; 1e-14 leaves room for libm's lgamma
    // differing from CPython's by a few ulp, and catches any real error (a wrong tail,
    // a missing reflection or an off-by-one in a or b moves the bounds by percents).
    #[test]
    fn clopper_pearson_matches_reference_values() {
        let cases: [(u64, u64, f64, f64); 11] = [
            (0, 10, 0.0, 0.308_497_107_818_760_72),
            (1, 10, 0.002_528_578_544_461_786_5, 0.445_016_117_028_195_38),
            (5, 10, 0.187_086_028_447_398_55, 0.812_913_971_552_601_48),
            (10, 10, 0.691_502_892_181_239_17, 1.0),
            (
                3,
                1000,
                0.000_619_099_931_649_571_53,
                0.008_742_023_238_478_302_9,
            ),
            (
                50,
                1000,
                0.037_335_397_604_661_778,
                0.065_390_487_915_493_636,
            ),
            (
                1,
                1_000_000,
                2.531_780_766_379_417_8e-8,
                5.571_630_655_172_244_3e-6,
            ),
            (
                100,
                1_000_000,
                8.136_470_874_160_141_7e-5,
                1.216_254_785_712_454_7e-4,
            ),
            (
                384,
                10_000,
                0.034_718_712_694_834_744,
                0.042_353_122_652_784_757,
            ),
            (
                10_000,
                100_000_000,
                9.804_961_980_639_144_8e-5,
                1.019_794_153_091_117_1e-4,
            ),
            (
                7,
                1 << 40,
                2.559_648_284_226_516_9e-12,
                1.311_734_682_681_498_9e-11,
            ),
        ];
        for (k, n, lo, hi) in cases {
            let (l, h) = clopper_pearson(k, n);
            // The last two cases lie beyond n = 1e6, where 1e-10 is asserted.
            let tol = if n <= 1_000_000 { 1e-14 } else { 1e-10 };
            assert!(rel(l, lo) <= tol, "lower ({k}, {n}): {l} vs {lo}");
            assert!(rel(h, hi) <= tol, "upper ({k}, {n}): {h} vs {hi}");
        }
        assert_eq!(clopper_pearson(0, 0), (0.0, 1.0));
    }

    #[test]
    fn one_sided_upper_bounds_match_reference_values() {
        // k = 0 is 1 − 0.05^(1/n) exactly; the others are scipy's beta.ppf(0.95, ...).
        for (k, n, u) in [
            (0u64, 10u64, 0.258_865_550_893_052_19),
            (0, 1000, 0.002_991_249_545_095_294_9),
            (1, 1000, 0.004_734_993_575_499_777),
            (3, 1000, 0.007_735_244_718_479_457_8),
        ] {
            let got = clopper_pearson_upper(k, n);
            assert!(rel(got, u) <= 1e-14, "({k}, {n}): {got} vs {u}");
        }
        // Below the rule of three, and the 95 % point of the CDF it comes from:
        // P(no event in n) = (1 − U)^n = 0.05, i.e. I_U(1, n) = 0.95.
        for n in [10u64, 30, 1000, 1_000_000] {
            let u = clopper_pearson_upper(0, n);
            assert!(u < 3.0 / n as f64);
            assert!(rel(incomplete_beta(1.0, n as f64, u), 0.95) < 1e-13, "{n}");
        }
    }

    #[test]
    fn garwood_matches_reference_values() {
        for (k, lo, hi) in [
            (0u64, 0.0, 3.688_879_454_113_935_4),
            (1, 0.025_317_807_984_289_897, 5.571_643_390_938_898),
            (2, 0.242_209_278_543_965_07, 7.224_687_667_723_96),
            (5, 1.623_486_390_118_421_1, 11.668_332_079_322_671),
            (10, 4.795_388_696_132_433_5, 18.390_356_042_017_778),
            (100, 81.363_991_250_923_149, 121.626_793_792_426_38),
            (10_000, 9_804.952_467_260_183_8, 10_197.951_624_661_473),
            (1_000_000, 998_040.983_340_293_87, 1_001_961.911_945_432_2),
        ] {
            let (l, h) = garwood(k);
            assert!(rel(l, lo) <= 1e-14, "lower {k}: {l} vs {lo}");
            assert!(rel(h, hi) <= 1e-14, "upper {k}: {h} vs {hi}");
        }
        assert_eq!(garwood_upper(0), -libm::log(0.05));
        // k = 12: Γ⁻¹(0.95; 13) by mpmath at 40 digits.
        assert!(rel(garwood_upper(12), 19.442_569_329_915_020) <= 1e-14);
    }

    #[test]
    fn the_cdfs_are_monotone_and_complementary() {
        // I_x(a, b) = 1 − I_(1−x)(b, a), on both sides of the reflection point.
        for (a, b) in [(1.0, 1.0), (3.0, 998.0), (51.0, 950.0), (2.0, 3.0)] {
            let mut last = 0.0;
            for i in 1..100 {
                let x = f64::from(i) / 100.0;
                let v = incomplete_beta(a, b, x);
                assert!(v >= last, "({a}, {b}) at {x}");
                last = v;
                let w = 1.0 - incomplete_beta(b, a, 1.0 - x);
                assert!((v - w).abs() < 1e-13, "({a}, {b}) at {x}: {v} vs {w}");
            }
        }
        // P(1, x) = 1 − e^(−x) in closed form.
        for x in [0.01, 0.5, 1.5, 2.0, 10.0] {
            assert!(
                rel(incomplete_gamma(1.0, x), -libm::expm1(-x)) < 1e-14,
                "{x}"
            );
        }
    }
}
