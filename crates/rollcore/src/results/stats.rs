//! Per-cell statistics: exact quantiles, Wilson intervals, reduced in a fixed order.

use serde::{Deserialize, Serialize};

use crate::kernel::metrics::SampleMetrics;
use crate::results::rates::ExposureSummary;
use crate::results::sampling::{SamplingSummary, StopReason};
use crate::study::Study;

/// z for a two-sided 95 % interval, Φ⁻¹(0.975).
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for `k` successes in `n` trials at normal quantile `z`.
pub fn wilson_interval(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // The bounds are exactly 0 at k = 0 and 1 at k = n; round-off must not move them.
    let lo = if k == 0.0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

/// Quantile `q` of sorted data by linear interpolation between order statistics
/// (Hyndman–Fan type 7, numpy's and pandas' default). None for no data.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0u64), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// The statistics of one cell over its samples (one row of `summary.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// Number of samples.
    pub n: u64,
    /// Samples that capsized.
    pub capsized: u64,
    /// capsized / n.
    pub capsize_probability: f64,
    /// Lower end of the Wilson 95 % interval of the capsize probability.
    pub capsize_ci_low: f64,
    /// Upper end of the Wilson 95 % interval.
    pub capsize_ci_high: f64,
    /// Samples whose numerics diverged (see [`SampleMetrics::diverged`]).
    pub diverged: u64,
    /// Fraction of samples that settled.
    pub settled_fraction: f64,
    /// Mean settling time over settled samples.
    pub settling_mean: Option<f64>,
    /// Median settling time over settled samples.
    pub settling_p50: Option<f64>,
    /// 90th percentile of settling time over settled samples.
    pub settling_p90: Option<f64>,
    /// 99th percentile of settling time over settled samples.
    pub settling_p99: Option<f64>,
    /// Longest settling time over settled samples.
    pub settling_max: Option<f64>,
    /// Mean saturated-time fraction.
    pub saturated_fraction_mean: f64,
    /// 90th percentile of the saturated-time fraction.
    pub saturated_fraction_p90: f64,
    /// Largest saturated-time fraction.
    pub saturated_fraction_max: f64,
    /// Mean number of saturation episodes.
    pub saturation_episodes_mean: f64,
    /// 99th percentile of the peak rotor speed.
    pub peak_omega_p99: f64,
    /// Largest peak rotor speed.
    pub peak_omega_max: f64,
    /// 99th percentile of peak |α|.
    pub peak_alpha_p99: f64,
    /// Mean RMS α.
    pub rms_alpha_mean: f64,
    /// Mean control effort ∫u² dt.
    pub control_effort_mean: f64,
    /// The same samples with the stabilizer off (when the study compares with it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off: Option<OffSummary>,
    /// Exposure mode's rates (when the study has `[exposure]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<ExposureSummary>,
    /// Why the cell stopped and its exact intervals (when the study has `[sampling]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<SamplingSummary>,
}

/// A cell's statistics with the stabilizer off, on the same wave records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OffSummary {
    /// Samples that capsized without control.
    pub capsized: u64,
    /// capsized / n.
    pub capsize_probability: f64,
    /// Lower end of its Wilson 95 % interval.
    pub capsize_ci_low: f64,
    /// Upper end of its Wilson 95 % interval.
    pub capsize_ci_high: f64,
    /// Samples whose numerics diverged without control.
    pub diverged: u64,
    /// Mean RMS α without control.
    pub rms_alpha_mean: f64,
    /// Roll-reduction ratio: RMS roll with the stabilizer over RMS roll without it,
    /// pooled (√(Σ rms_on² / Σ rms_off²)) over the samples that ran to the end both
    /// ways (an RMS up to a capsize is not comparable); None if there are none.
    pub roll_reduction: Option<f64>,
}

impl OffSummary {
    fn of(m: &[SampleMetrics]) -> Option<Self> {
        let off: Vec<(&SampleMetrics, &crate::kernel::metrics::OffMetrics)> = m
            .iter()
            .filter_map(|s| s.off.as_ref().map(|o| (s, o)))
            .collect();
        if off.is_empty() || off.len() != m.len() {
            return None;
        }
        let n = m.len() as u64;
        let capsized = off.iter().filter(|(_, o)| o.capsized).count() as u64;
        let diverged = off.iter().filter(|(_, o)| o.diverged).count() as u64;
        let (lo, hi) = wilson_interval(capsized, n, Z95);
        let both: Vec<(f64, f64)> = off
            .iter()
            .filter(|(s, o)| !(s.capsized || s.diverged || o.capsized || o.diverged))
            .map(|(s, o)| (s.rms_alpha, o.rms_alpha))
            .collect();
        let (on_sq, off_sq) = both
            .iter()
            .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x * x, b + y * y));
        Some(Self {
            capsized,
            capsize_probability: capsized as f64 / n as f64,
            capsize_ci_low: lo,
            capsize_ci_high: hi,
            diverged,
            rms_alpha_mean: mean(off.iter().map(|(_, o)| o.rms_alpha)).unwrap_or(0.0),
            roll_reduction: (!both.is_empty() && off_sq > 0.0).then(|| (on_sq / off_sq).sqrt()),
        })
    }
}

impl CellSummary {
    /// Summarizes a cell's samples, in index order (the result is independent of how
    /// the samples were scheduled).
    pub fn of(m: &[SampleMetrics]) -> Self {
        let n = m.len() as u64;
        let nf = n.max(1) as f64;
        let capsized = m.iter().filter(|s| s.capsized).count() as u64;
        let diverged = m.iter().filter(|s| s.diverged).count() as u64;
        let settle = sorted(m.iter().filter_map(|s| s.settling_time).collect());
        let sat = sorted(m.iter().map(|s| s.saturated_fraction).collect());
        let omega = sorted(m.iter().map(|s| s.peak_omega).collect());
        let alpha = sorted(m.iter().map(|s| s.peak_abs_alpha).collect());
        let (lo, hi) = wilson_interval(capsized, n, Z95);
        let q = |v: &[f64], p: f64| quantile_sorted(v, p).unwrap_or(0.0);
        Self {
            n,
            capsized,
            capsize_probability: capsized as f64 / nf,
            capsize_ci_low: lo,
            capsize_ci_high: hi,
            diverged,
            settled_fraction: settle.len() as f64 / nf,
            settling_mean: mean(m.iter().filter_map(|s| s.settling_time)),
            settling_p50: quantile_sorted(&settle, 0.5),
            settling_p90: quantile_sorted(&settle, 0.9),
            settling_p99: quantile_sorted(&settle, 0.99),
            settling_max: settle.last().copied(),
            saturated_fraction_mean: mean(m.iter().map(|s| s.saturated_fraction)).unwrap_or(0.0),
            saturated_fraction_p90: q(&sat, 0.9),
            saturated_fraction_max: sat.last().copied().unwrap_or(0.0),
            saturation_episodes_mean: mean(m.iter().map(|s| f64::from(s.saturation_episodes)))
                .unwrap_or(0.0),
            peak_omega_p99: q(&omega, 0.99),
            peak_omega_max: omega.last().copied().unwrap_or(0.0),
            peak_alpha_p99: q(&alpha, 0.99),
            rms_alpha_mean: mean(m.iter().map(|s| s.rms_alpha)).unwrap_or(0.0),
            control_effort_mean: mean(m.iter().map(|s| s.control_effort)).unwrap_or(0.0),
            off: OffSummary::of(m),
            exposure: None,
            sampling: None,
        }
    }

    /// [`CellSummary::of`] with what `study` adds: exposure mode's rates, and with
    /// `[sampling]` the exact intervals and why the cell stopped (`stop`; a cell run to
    /// its `samples` without a sequential rule is [`StopReason::Fixed`]).
    pub fn of_study(study: &Study, m: &[SampleMetrics], stop: Option<StopReason>) -> Self {
        let mut s = Self::of(m);
        let sim = study.sim();
        s.exposure = sim
            .exposure
            .as_ref()
            .map(|e| ExposureSummary::of(m, e, sim.roll_period));
        if study.spec().sampling.is_some() {
            let runs = if sim.model.compare_off { 2.0 } else { 1.0 };
            s.sampling = Some(SamplingSummary::of(
                m,
                stop.unwrap_or(StopReason::Fixed),
                sim.dt,
                runs,
            ));
        }
        s
    }
}

/// Index of a cell's worst sample: the earliest capsize, else a sample that never
/// settled (largest final |α|), else the slowest to settle; ties go to the lowest index.
pub fn worst_sample(m: &[SampleMetrics]) -> Option<usize> {
    // Rank: (class, key) with larger = worse; class 2 capsized, 1 unsettled, 0 settled.
    let rank = |s: &SampleMetrics| -> (u8, f64) {
        if s.capsized {
            (2, -s.capsize_time.unwrap_or(s.run_time))
        } else if !s.settled {
            (1, s.final_alpha.abs())
        } else {
            (0, s.settling_time.unwrap_or(0.0))
        }
    };
    let mut best: Option<(usize, (u8, f64))> = None;
    for (i, s) in m.iter().enumerate() {
        let r = rank(s);
        if best.is_none_or(|(_, b)| r.0 > b.0 || (r.0 == b.0 && r.1 > b.1)) {
            best = Some((i, r));
        }
    }
    best.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_a_textbook_value() {
        // Newcombe (1998), table I: 81/263 → 0.2553 to 0.3662.
        let (lo, hi) = wilson_interval(81, 263, Z95);
        assert!(
            (lo - 0.2553).abs() < 5e-5 && (hi - 0.3662).abs() < 5e-5,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson_interval(0, 10, Z95);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.2775).abs() < 5e-5, "{hi}");
    }

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let v = [1.0, 2.0, 4.0, 8.0];
        // numpy.quantile([1, 2, 4, 8], [0, 0.5, 0.9, 1]) = [1, 3, 6.8, 8]
        assert_eq!(quantile_sorted(&v, 0.0), Some(1.0));
        assert_eq!(quantile_sorted(&v, 0.5), Some(3.0));
        assert!((quantile_sorted(&v, 0.9).unwrap_or(0.0) - 6.8).abs() < 1e-12);
        assert_eq!(quantile_sorted(&v, 1.0), Some(8.0));
        assert_eq!(quantile_sorted(&[], 0.5), None);
    }
}
