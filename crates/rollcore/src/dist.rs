//! Distributions of sampled parameters, all drawn by inverse CDF from a uniform, so that
//! independent draws, Latin hypercubes and Sobol points share one code path.

use serde::{Deserialize, Serialize};

/// Smallest uniform any sampling design feeds to [`Distribution::quantile`] (2⁻⁶⁴).
pub const U_MIN: f64 = 1.0 / 18_446_744_073_709_551_616.0;
/// Largest uniform any sampling design feeds to [`Distribution::quantile`] (1 − 2⁻⁵³).
pub const U_MAX: f64 = 1.0 - 1.0 / 9_007_199_254_740_992.0;

/// A distribution of one parameter across the Monte Carlo samples of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform on [low, high].
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (> low).
        high: f64,
    },
    /// Normal with mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        std: f64,
    },
    /// Normal(mean, std) conditioned on [low, high].
    TruncatedNormal {
        /// Mean of the parent normal.
        mean: f64,
        /// Standard deviation of the parent normal (> 0).
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound (> low).
        high: f64,
    },
    /// exp(N(mu, sigma)): `mu` and `sigma` are those of ln X (median e^mu).
    #[serde(rename = "lognormal")]
    LogNormal {
        /// Mean of ln X.
        mu: f64,
        /// Standard deviation of ln X (> 0).
        sigma: f64,
    },
}

impl std::fmt::Display for Distribution {
    /// The distribution as written in a study file.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Uniform { low, high } => {
                write!(f, "{{ dist = \"uniform\", low = {low}, high = {high} }}")
            }
            Self::Normal { mean, std } => {
                write!(f, "{{ dist = \"normal\", mean = {mean}, std = {std} }}")
            }
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                write!(
                    f,
                    "{{ dist = \"truncated_normal\", mean = {mean}, std = {std}, low = {low}, high = {high} }}"
                )
            }
            Self::LogNormal { mu, sigma } => {
                write!(f, "{{ dist = \"lognormal\", mu = {mu}, sigma = {sigma} }}")
            }
        }
    }
}

impl Distribution {
    /// Problems with the distribution's own parameters, in words (None if fine).
    pub fn problem(&self) -> Option<String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            Self::Uniform { low, high } => {
                if !finite(&[low, high]) {
                    Some("low and high must be finite".into())
                } else if low >= high {
                    Some(format!("low = {low} must be less than high = {high}"))
                } else {
                    None
                }
            }
            Self::Normal { mean, std } => {
                if !finite(&[mean, std]) {
                    Some("mean and std must be finite".into())
                } else if std <= 0.0 {
                    Some(format!("std = {std} must be positive"))
                } else {
                    None
                }
            }
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                if !finite(&[mean, std, low, high]) {
                    Some("mean, std, low and high must be finite".into())
                } else if std <= 0.0 {
                    Some(format!("std = {std} must be positive"))
                } else if low >= high {
                    Some(format!("low = {low} must be less than high = {high}"))
                } else if normal_cdf((high - mean) / std) - normal_cdf((low - mean) / std) < 1e-12 {
                    Some(format!(
                        "[{low}, {high}] holds almost none of the normal's mass (mean {mean}, std {std})"
                    ))
                } else {
                    None
                }
            }
            Self::LogNormal { mu, sigma } => {
                if !finite(&[mu, sigma]) {
                    Some("mu and sigma must be finite".into())
                } else if sigma <= 0.0 {
                    Some(format!("sigma = {sigma} must be positive"))
                } else if !libm::exp(mu + 9.3 * sigma).is_finite()
                    || libm::exp(mu - 9.3 * sigma) == 0.0
                {
                    Some(format!(
                        "exp(mu ± 9.3 sigma) over- or underflows (mu = {mu}, sigma = {sigma}); expected |mu| + 9.3 sigma <= 700"
                    ))
                } else {
                    None
                }
            }
        }
    }

    /// Smallest and largest value a draw can take: the bounds of a bounded distribution,
    /// else the quantiles at [`U_MIN`] and [`U_MAX`], the extreme uniforms the designs
    /// produce (a normal reaches about 9.1 std below and 8.2 std above its mean).
    pub fn range(&self) -> (f64, f64) {
        match *self {
            // Bounded: the support as written (a uniform from 0 means "can be 0").
            Self::Uniform { low, high } | Self::TruncatedNormal { low, high, .. } => (low, high),
            Self::Normal { .. } | Self::LogNormal { .. } => {
                (self.quantile(U_MIN), self.quantile(U_MAX))
            }
        }
    }

    /// The value at probability `u`, clamped to [[`U_MIN`], [`U_MAX`]]: the inverse CDF.
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(U_MIN, U_MAX);
        match *self {
            Self::Uniform { low, high } => low + (high - low) * u,
            Self::Normal { mean, std } => mean + std * normal_quantile(u),
            Self::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                let (a, b) = (
                    normal_cdf((low - mean) / std),
                    normal_cdf((high - mean) / std),
                );
                (mean + std * normal_quantile(a + (b - a) * u)).clamp(low, high)
            }
            Self::LogNormal { mu, sigma } => libm::exp(mu + sigma * normal_quantile(u)),
        }
    }
}

/// Standard normal CDF Φ(z) = erfc(−z/√2)/2 (libm, identical on every platform).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

/// Standard normal quantile Φ⁻¹(p) for p in (0, 1), to about 1e-15 relative.
///
/// Acklam's rational approximation (relative error 1.15e-9) refined by one Halley step
/// on Φ computed from `erfc`, which brings it to full double precision.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.38357751867269e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    const P_LOW: f64 = 0.02425;
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < P_LOW {
        tail(libm::sqrt(-2.0 * libm::log(p)))
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail(libm::sqrt(-2.0 * libm::log(1.0 - p)))
    };
    // One Halley step on f(x) = Φ(x) − p.
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * libm::exp(x * x / 2.0);
    x - u / (1.0 + x * u / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_inverts_the_erfc_cdf() {
        for i in 1..2000 {
            let p = f64::from(i) / 2000.0;
            let x = normal_quantile(p);
            assert!(
                (normal_cdf(x) - p).abs() <= 4e-16_f64.max(4e-15 * p),
                "p = {p}"
            );
        }
        for &p in &[1e-300, 1e-100, 1e-20, 1e-10, 1.0 - 1e-12] {
            let x = normal_quantile(p);
            assert!(
                ((normal_cdf(x) - p) / p.min(1.0 - p).max(1e-300)).abs() < 1e-3
                    || (normal_cdf(x) - p).abs() < 1e-15,
                "p = {p}"
            );
        }
    }

    #[test]
    fn normal_quantile_matches_tabulated_values() {
        // Φ⁻¹(0.975) and Φ⁻¹(0.995), e.g. Abramowitz & Stegun table 26.5.
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-14);
        assert!((normal_quantile(0.995) - 2.575_829_303_548_901).abs() < 1e-14);
        assert_eq!(normal_quantile(0.5), 0.0);
    }

    #[test]
    fn truncated_normal_stays_within_its_bounds() {
        let d = Distribution::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 0.5,
            high: 3.0,
        };
        for i in 1..1000 {
            let x = d.quantile(f64::from(i) / 1000.0);
            assert!((0.5..=3.0).contains(&x));
        }
        // Median of N(0,1) on [0.5, 3]: Φ⁻¹((Φ(0.5) + Φ(3)) / 2).
        let m = normal_quantile((normal_cdf(0.5) + normal_cdf(3.0)) / 2.0);
        assert!((d.quantile(0.5) - m).abs() < 1e-15);
    }

    #[test]
    fn the_drawable_range_of_a_normal_spans_its_extreme_quantiles() {
        let d = Distribution::Normal {
            mean: 15.0,
            std: 1.0,
        };
        let (lo, hi) = d.range();
        // Φ(lo − 15) = 2⁻⁶⁴ and 1 − Φ(hi − 15) = 2⁻⁵³: about −9.08 and +8.21 std.
        assert!((normal_cdf(lo - 15.0) / U_MIN - 1.0).abs() < 1e-9, "{lo}");
        assert!(
            ((1.0 - normal_cdf(hi - 15.0)) / (1.0 - U_MAX) - 1.0).abs() < 1e-3,
            "{hi}"
        );
        assert_eq!(d.quantile(0.0), lo);
        assert_eq!(d.quantile(1.0), hi);
        assert!(
            d.range().0 > 0.0,
            "a normal mass of 15 ± 1 kg can never reach 0"
        );
    }

    #[test]
    fn distributions_display_as_study_file_tables() {
        let d = Distribution::TruncatedNormal {
            mean: 0.1,
            std: 0.02,
            low: 0.05,
            high: 0.2,
        };
        assert_eq!(
            d.to_string(),
            r#"{ dist = "truncated_normal", mean = 0.1, std = 0.02, low = 0.05, high = 0.2 }"#
        );
    }

    #[test]
    fn lognormal_median_is_exp_mu() {
        let d = Distribution::LogNormal {
            mu: 0.7,
            sigma: 0.3,
        };
        assert!((d.quantile(0.5) - 0.7f64.exp()).abs() < 1e-15);
    }
}
