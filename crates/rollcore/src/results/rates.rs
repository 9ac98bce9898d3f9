//! Exposure mode's statistics of a cell: the capsize rate per unit time and per hour with
//! its exact Poisson (Garwood) interval, the probability of at least one capsize in a
//! horizon, and the up-crossing rates of the study's roll levels.
//!
//! **Capsize rate.** With k capsizes after the burn-in over the exposure observed T (each
//! record ends at its capsize), r̂ = k/T with the Garwood interval
//! [Γ⁻¹(0.025; k), Γ⁻¹(0.975; k + 1)] / T. The records are censored exponential
//! lifetimes, whose likelihood r^k e^(−rT) is the Poisson likelihood of k events in T;
//! this assumes a constant stationary hazard, with a memory short against the time
//! between capsizes. Per hour: r · 3600 · 2π / T_n for a natural roll period T_n (s),
//! since one plant time unit is T_n / 2π s. The probability of at least one capsize in a
//! horizon T_h is 1 − e^(−r T_h), its interval the rate's mapped through it (a monotone
//! map keeps the coverage).
//!
//! **Up-crossings.** Crossings of a level come in clumps (one envelope excursion of a
//! narrow-band roll crosses several times), so their count is not Poisson. The rate
//! ν̂ = ΣN_i / ΣE_i over the records i gets the ratio estimator's between-record interval
//! ν̂ ± 1.96 s / (√R Ē), s² = Σ(N_i − ν̂ E_i)² / (R − 1): honest under clumping, and
//! accurate for R ≥ 30 records (absent for R < 2).

use serde::{Deserialize, Serialize};

use crate::kernel::SampleMetrics;
use crate::results::intervals::{garwood, garwood_upper};
use crate::results::stats::Z95;
use crate::sample::{ExposureSettings, seconds_per_time_unit};

/// A rate with its two-sided and one-sided 95 % bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// The estimate.
    pub rate: f64,
    /// Lower end of the two-sided 95 % interval.
    pub low: f64,
    /// Upper end of the two-sided 95 % interval.
    pub high: f64,
    /// The one-sided 95 % upper bound.
    pub upper_95: f64,
}

impl Rate {
    /// The rate scaled by `f` (a change of time unit).
    pub fn scaled(&self, f: f64) -> Rate {
        Rate {
            rate: self.rate * f,
            low: self.low * f,
            high: self.high * f,
            upper_95: self.upper_95 * f,
        }
    }
}

/// The up-crossings of one level in a cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LevelSummary {
    /// The level.
    pub level: f64,
    /// Up-crossings counted over every record.
    pub upcrossings: f64,
    /// ν̂ = crossings / exposure (per plant time unit).
    pub rate: f64,
    /// Lower end of the between-record 95 % interval (None for fewer than 2 records).
    pub low: Option<f64>,
    /// Upper end of the between-record 95 % interval.
    pub high: Option<f64>,
}

/// Exposure mode's statistics of one cell (columns of `summary.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExposureSummary {
    /// Exposure observed over every record (plant time units).
    pub exposure_time: f64,
    /// Capsizes after the burn-in.
    pub capsized: u64,
    /// Capsizes during the burn-in (no exposure; a sign of too short a burn-in).
    pub burn_in_capsizes: u64,
    /// The capsize rate per plant time unit (None when no exposure was observed).
    pub rate: Option<Rate>,
    /// Hours of ship time per plant time unit, T_n / (2π · 3600), with the ship's roll
    /// period T_n.
    pub hours_per_time_unit: Option<f64>,
    /// The probability of at least one capsize in the horizon: (estimate, low, high).
    pub horizon: Option<(f64, f64, f64)>,
    /// The up-crossings of each level.
    pub levels: Vec<LevelSummary>,
}

impl ExposureSummary {
    /// The statistics of a cell's `metrics` under exposure settings `e` and the ship's
    /// roll period `roll_period` (s), reduced in sample order.
    pub fn of(metrics: &[SampleMetrics], e: &ExposureSettings, roll_period: Option<f64>) -> Self {
        let records: Vec<_> = metrics.iter().filter_map(|m| m.exposure).collect();
        let t: f64 = records.iter().fold(0.0, |s, r| s + r.exposure_time);
        let k = records.iter().filter(|r| r.capsized).count() as u64;
        let burn = records.iter().filter(|r| r.burn_in_capsize).count() as u64;
        let rate = (t > 0.0).then(|| {
            let (lo, hi) = garwood(k);
            Rate {
                rate: k as f64 / t,
                low: lo / t,
                high: hi / t,
                upper_95: garwood_upper(k) / t,
            }
        });
        let horizon = match (rate, e.horizon) {
            (Some(r), Some(h)) => {
                let p = |x: f64| -libm::expm1(-x * h);
                Some((p(r.rate), p(r.low), p(r.high)))
            }
            _ => None,
        };
        let n = records.len();
        let levels = e
            .levels()
            .iter()
            .enumerate()
            .map(|(l, &level)| {
                let total: f64 = records.iter().fold(0.0, |s, r| s + r.upcrossings[l]);
                let nu = if t > 0.0 { total / t } else { 0.0 };
                let (low, high) = if total == 0.0 && t > 0.0 {
                    // No crossing: the spread between records is zero and says nothing;
                    // the exact Poisson (Garwood) interval of a count of 0 does.
                    (Some(0.0), Some(garwood(0).1 / t))
                } else if n >= 2 && t > 0.0 {
                    let mean_e = t / n as f64;
                    let ss = records.iter().fold(0.0, |s, r| {
                        let d = r.upcrossings[l] - nu * r.exposure_time;
                        s + d * d
                    });
                    let se = (ss / (n as f64 - 1.0)).sqrt() / ((n as f64).sqrt() * mean_e);
                    (Some((nu - Z95 * se).max(0.0)), Some(nu + Z95 * se))
                } else {
                    (None, None)
                };
                LevelSummary {
                    level,
                    upcrossings: total,
                    rate: nu,
                    low,
                    high,
                }
            })
            .collect();
        Self {
            exposure_time: t,
            capsized: k,
            burn_in_capsizes: burn,
            rate,
            hours_per_time_unit: roll_period.map(|tn| seconds_per_time_unit(tn) / 3600.0),
            horizon,
            levels,
        }
    }

    /// The capsize rate per hour of ship time.
    pub fn rate_per_hour(&self) -> Option<Rate> {
        Some(self.rate?.scaled(1.0 / self.hours_per_time_unit?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::ExposureMetrics;
    use crate::sample::MAX_LEVELS;

    fn record(exposure_time: f64, capsized: bool, crossings: f64) -> SampleMetrics {
        let mut up = [0.0; MAX_LEVELS];
        up[0] = crossings;
        SampleMetrics {
            capsized,
            capsize_time: None,
            diverged: false,
            settled: false,
            settling_time: None,
            peak_abs_alpha: 0.0,
            rms_alpha: 0.0,
            saturated_fraction: 0.0,
            saturation_episodes: 0,
            peak_omega: 0.0,
            control_effort: 0.0,
            run_time: 0.0,
            final_alpha: 0.0,
            final_rate: 0.0,
            off: None,
            exposure: Some(ExposureMetrics {
                exposure_time,
                capsized,
                burn_in_capsize: false,
                upcrossings: up,
            }),
        }
    }

    #[test]
    fn rates_per_hour_and_horizons_follow_the_garwood_bounds() {
        // 12 capsizes in 5e5 plant units at T_n = 10 s: r̂ = 2.4e-5 per unit; per hour
        // × 3600 · 2π / 10 = 2261.946711 (the design notes' example: 5.4287e-2 per hour,
        // P(≥ 1 in 1 h) = 5.2840e-2).
        let mut m: Vec<SampleMetrics> = (0..12).map(|_| record(1e4, true, 0.0)).collect();
        m.extend((0..38).map(|_| record(1e4, false, 0.0)));
        let hour = 3600.0 * std::f64::consts::TAU / 10.0;
        let e = ExposureSettings::new(0.0, &[0.5], Some(hour));
        let s = ExposureSummary::of(&m, &e, Some(10.0));
        let r = s.rate.expect("exposure observed");
        assert_eq!((s.capsized, s.exposure_time), (12, 5e5));
        assert_eq!(r.rate, 2.4e-5);
        let (lo, hi) = garwood(12);
        assert_eq!((r.low, r.high), (lo / 5e5, hi / 5e5));
        let ph = s.rate_per_hour().expect("ship time");
        assert!((ph.rate / 5.428_672e-2 - 1.0).abs() < 1e-6, "{}", ph.rate);
        let (p, plo, phi) = s.horizon.expect("horizon");
        assert!((p / 5.283_950e-2 - 1.0).abs() < 1e-6, "{p}");
        assert!(plo < p && p < phi);
        assert!((plo - (-libm::expm1(-r.low * hour))).abs() < 1e-17);
    }

    #[test]
    fn the_crossing_interval_is_the_ratio_estimators() {
        // Equal exposures E: the interval is the mean count's, N̄ ± 1.96 s/√R, over E.
        let m: Vec<SampleMetrics> = [3.0, 5.0, 4.0, 8.0]
            .iter()
            .map(|&c| record(2.0, false, c))
            .collect();
        let e = ExposureSettings::new(0.0, &[0.1], None);
        let l = ExposureSummary::of(&m, &e, None).levels[0];
        let mean = 5.0;
        let sd = ((4.0 + 0.0 + 1.0 + 9.0) / 3.0f64).sqrt();
        assert_eq!((l.upcrossings, l.rate), (20.0, 2.5));
        let half = Z95 * sd / 2.0 / 2.0;
        assert!((l.high.unwrap_or(0.0) - (mean / 2.0 + half)).abs() < 1e-15);
        assert!((l.low.unwrap_or(0.0) - (mean / 2.0 - half)).abs() < 1e-15);
        // No crossing in an exposure of 8: Garwood's [0, −ln 0.025] / 8, not [0, 0].
        let m: Vec<SampleMetrics> = (0..4).map(|_| record(2.0, false, 0.0)).collect();
        let l = ExposureSummary::of(&m, &e, None).levels[0];
        assert_eq!(l.low, Some(0.0));
        let want = 3.688_879_454_113_936 / 8.0;
        assert!((l.high.unwrap_or(0.0) / want - 1.0).abs() < 1e-14);
    }
}
