//! Sampling that stops when the answer is known: the sequential rule of a study's
//! `[sampling]` and what a cell reports about it.
//!
//! A cell's samples are taken in blocks of B in index order. After each whole block the
//! rule looks at the counts so far, and only at them: k capsizes in n samples (or, in
//! exposure mode, k capsizes in an exposure T). It stops when the 95 % interval's
//! half-width is at most ρ times the estimate (the relative target, once k > 0) or at
//! most ε (the absolute target), or when the budget of samples (`samples`) or of
//! sample-steps runs out. The decision depends on nothing but the outcomes of the
//! samples before it, each a function of (seed, cell, sample), so the stopped cell is the
//! same for any thread count, shard split or resume, and a sample of it replays exactly.
//!
//! The interval is Clopper–Pearson for a probability and Garwood over the exposure for a
//! rate, both at the stop. Optional stopping can lower the coverage of an interval; for
//! this rule the exact coverage of Clopper–Pearson at the stop, computed by dynamic
//! programming over the blocks, was 0.9515–0.9615 for B ∈ {64, 1024}, ρ ∈ {0.1, 0.2} and
//! p from 10⁻³ to 0.3 (the README, "Rare events"); the Wilson interval dipped to 0.943 there,
//! which is why the rule uses Clopper–Pearson. The relative target needs about
//! (1.96/ρ)² events (96 at ρ = 0.2), so the cost per answer is about 96/p samples
//! whatever p is, where a fixed sample size must be chosen for the smallest p expected.

use serde::{Deserialize, Serialize};

use crate::kernel::SampleMetrics;
use crate::results::intervals::{clopper_pearson, clopper_pearson_upper, garwood};
use crate::study::Study;

/// Why a cell stopped taking samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// No target: the cell ran its `samples` (a fixed-size study with exact intervals).
    Fixed,
    /// The interval's half-width reached `sampling.relative_half_width` of the estimate.
    RelativeTarget,
    /// The interval's half-width reached `sampling.absolute_half_width`.
    AbsoluteTarget,
    /// The budget of `samples` ran out first.
    SampleBudget,
    /// The budget `sampling.max_sample_steps` ran out first.
    StepBudget,
}

impl StopReason {
    /// Lower-case name, as in `summary.csv`.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Fixed => "fixed",
            StopReason::RelativeTarget => "relative_target",
            StopReason::AbsoluteTarget => "absolute_target",
            StopReason::SampleBudget => "sample_budget",
            StopReason::StepBudget => "step_budget",
        }
    }
}

/// The counts the rule looks at, summed over whole blocks in sample order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tally {
    /// Samples taken.
    pub samples: u64,
    /// Capsizes among them (in exposure mode: after the burn-in).
    pub capsized: u64,
    /// Exposure observed (exposure mode), summed in sample order.
    pub exposure: f64,
    /// Sample-steps simulated: each run's simulated time over dt, both runs with
    /// `sim.compare_off`.
    pub sample_steps: f64,
}

impl Tally {
    /// Adds one sample's metrics (`dt` the step; `runs` 2 with the stabilizer-off run).
    pub fn add(&mut self, m: &SampleMetrics, dt: f64, runs: f64) {
        self.samples += 1;
        match &m.exposure {
            Some(e) => {
                self.capsized += u64::from(e.capsized);
                self.exposure += e.exposure_time;
            }
            None => self.capsized += u64::from(m.capsized),
        }
        self.sample_steps += runs * m.run_time / dt;
    }

    /// The counts of `metrics`, in order.
    pub fn of(metrics: &[SampleMetrics], dt: f64, runs: f64) -> Self {
        let mut t = Self::default();
        for m in metrics {
            t.add(m, dt, runs);
        }
        t
    }
}

/// A study's sampling rule (from its `[sampling]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingRule {
    /// Samples per block.
    pub block: u64,
    /// The relative target ρ of the half-width.
    pub relative_half_width: Option<f64>,
    /// The absolute target ε of the half-width.
    pub absolute_half_width: Option<f64>,
    /// The budget of samples (the study's `samples`).
    pub max_samples: u64,
    /// The budget of sample-steps.
    pub max_sample_steps: Option<f64>,
    /// The estimate is a rate (exposure mode), else a probability.
    pub rate: bool,
}

impl SamplingRule {
    /// The rule of `study`, if it has `[sampling]`.
    pub fn of(study: &Study) -> Option<Self> {
        let s = study.spec().sampling.as_ref()?;
        Some(Self {
            block: s.block,
            relative_half_width: s.relative_half_width,
            absolute_half_width: s.absolute_half_width,
            max_samples: study.samples_per_cell(),
            max_sample_steps: s.max_sample_steps,
            rate: study.sim().exposure.is_some(),
        })
    }

    /// Whether the rule may stop a cell before its budget of samples.
    pub fn is_sequential(&self) -> bool {
        self.relative_half_width.is_some()
            || self.absolute_half_width.is_some()
            || self.max_sample_steps.is_some()
    }

    /// The estimate and its two-sided 95 % interval for the counts `t`: k/n with
    /// Clopper–Pearson, or k/T with Garwood (None while no exposure was observed).
    pub fn interval(&self, t: &Tally) -> Option<(f64, f64, f64)> {
        if self.rate {
            if t.exposure <= 0.0 {
                return None;
            }
            let (lo, hi) = garwood(t.capsized);
            Some((
                t.capsized as f64 / t.exposure,
                lo / t.exposure,
                hi / t.exposure,
            ))
        } else {
            if t.samples == 0 {
                return None;
            }
            let (lo, hi) = clopper_pearson(t.capsized, t.samples);
            Some((t.capsized as f64 / t.samples as f64, lo, hi))
        }
    }

    /// Whether to stop after whole blocks with counts `t`, and why.
    pub fn decide(&self, t: &Tally) -> Option<StopReason> {
        if self.is_sequential() {
            if let Some((est, lo, hi)) = self.interval(t) {
                let half = 0.5 * (hi - lo);
                if let Some(r) = self.relative_half_width
                    && t.capsized > 0
                    && half <= r * est
                {
                    return Some(StopReason::RelativeTarget);
                }
                if let Some(a) = self.absolute_half_width
                    && half <= a
                {
                    return Some(StopReason::AbsoluteTarget);
                }
            }
            if let Some(b) = self.max_sample_steps
                && t.sample_steps >= b
            {
                return Some(StopReason::StepBudget);
            }
        }
        (t.samples >= self.max_samples).then_some(if self.is_sequential() {
            StopReason::SampleBudget
        } else {
            StopReason::Fixed
        })
    }

    /// The number of samples the rule takes from the outcomes of a fixed run `metrics`
    /// (its first samples, block by block), and why it stops: what a sequential run of
    /// the same cell gives, applied to a prefix (for checking it).
    pub fn stop_in(&self, metrics: &[SampleMetrics], dt: f64, runs: f64) -> (usize, StopReason) {
        let mut t = Tally::default();
        for (b, block) in metrics.chunks(self.block as usize).enumerate() {
            for m in block {
                t.add(m, dt, runs);
            }
            if let Some(why) = self.decide(&t) {
                return (b * self.block as usize + block.len(), why);
            }
        }
        (metrics.len(), StopReason::SampleBudget)
    }
}

/// What a cell of a study with `[sampling]` reports about its samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SamplingSummary {
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Sample-steps simulated (see [`Tally::sample_steps`]).
    pub sample_steps: f64,
    /// Lower end of the Clopper–Pearson 95 % interval of the capsize probability.
    pub capsize_cp_low: f64,
    /// Upper end of the Clopper–Pearson 95 % interval.
    pub capsize_cp_high: f64,
    /// The one-sided 95 % upper bound of the capsize probability (Clopper–Pearson;
    /// 1 − 0.05^(1/n) when nothing capsized, below the rule of three 3/n).
    pub capsize_upper_95: f64,
}

impl SamplingSummary {
    /// The summary of a cell whose `metrics` stopped for `stop_reason`.
    pub fn of(metrics: &[SampleMetrics], stop_reason: StopReason, dt: f64, runs: f64) -> Self {
        let n = metrics.len() as u64;
        let k = metrics.iter().filter(|m| m.capsized).count() as u64;
        let (lo, hi) = clopper_pearson(k, n);
        Self {
            stop_reason,
            sample_steps: Tally::of(metrics, dt, runs).sample_steps,
            capsize_cp_low: lo,
            capsize_cp_high: hi,
            capsize_upper_95: clopper_pearson_upper(k, n),
        }
    }
}
