//! Online per-sample metrics in O(1) memory: settling, capsize, peaks, saturation.

use serde::{Deserialize, Serialize};

use crate::kernel::DIVERGENCE_LIMIT;
use crate::kernel::exposure::ExposureMetrics;
use crate::lane::{Lane, Mask};
use crate::sample::SimSettings;

/// Everything measured on one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleMetrics {
    /// α passed the capsize threshold.
    pub capsized: bool,
    /// When α crossed the threshold (linear interpolation within the step).
    pub capsize_time: Option<f64>,
    /// The state left the finite range (|α| or |α'| > 1e100 or NaN) without capsizing:
    /// the numerics failed (a step far too coarse, or negative damping).
    pub diverged: bool,
    /// |α| ≤ band from the settling time to the end of the run, for at least the dwell
    /// time, and no capsize.
    pub settled: bool,
    /// Last entry into the band (interpolated); `None` when not settled.
    pub settling_time: Option<f64>,
    /// Largest |α| on the sample points.
    pub peak_abs_alpha: f64,
    /// Root mean square of α on the sample points up to the end (or the capsize).
    pub rms_alpha: f64,
    /// Fraction of the run during which the actuator's command was saturated.
    pub saturated_fraction: f64,
    /// Number of separate saturated intervals.
    pub saturation_episodes: u32,
    /// Largest rotor speed ω reached (rad/s).
    pub peak_omega: f64,
    /// Control effort ∫ u² dt of the delivered torque (RK4 quadrature).
    pub control_effort: f64,
    /// Simulated time of this sample (the duration, or the time of the stop).
    pub run_time: f64,
    /// α at the end of the run (the last finite state if it stopped).
    pub final_alpha: f64,
    /// α' at the end of the run.
    pub final_rate: f64,
    /// The same sample with the stabilizer off, on the same wave record (when the study
    /// compares with it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off: Option<OffMetrics>,
    /// Exposure mode's accounting (when the study has `[exposure]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<ExposureMetrics>,
}

/// What a sample does with the stabilizer off (u = 0), on the same wave record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffMetrics {
    /// α passed the capsize threshold.
    pub capsized: bool,
    /// When it did.
    pub capsize_time: Option<f64>,
    /// The numerics diverged.
    pub diverged: bool,
    /// Largest |α|.
    pub peak_abs_alpha: f64,
    /// RMS of α up to the end (or the capsize).
    pub rms_alpha: f64,
}

impl From<&SampleMetrics> for OffMetrics {
    fn from(m: &SampleMetrics) -> Self {
        Self {
            capsized: m.capsized,
            capsize_time: m.capsize_time,
            diverged: m.diverged,
            peak_abs_alpha: m.peak_abs_alpha,
            rms_alpha: m.rms_alpha,
        }
    }
}

#[inline(always)]
fn ones<L: Lane>(m: L::Mask) -> L {
    L::splat(1.0).select(m, L::splat(0.0))
}

/// Lane-wise accumulators behind [`SampleMetrics`]. Lanes that stopped keep their values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MetricsLanes<L: Lane> {
    band: L,
    inside: L::Mask,
    crossed: L::Mask,
    cross_n: L,
    cross_prev: L,
    cross_now: L,
    prev_abs: L,
    peak_abs: L,
    sum_sq: L,
    sat_steps: L,
    episodes: L,
    sat_prev: L::Mask,
    peak_u_sq: L,
    effort: L,
    pub(crate) stopped: L::Mask,
    capsized: L::Mask,
    stop_n: L,
    stop_prev: L,
    stop_now: L,
}

impl<L: Lane> MetricsLanes<L> {
    /// Starts the accumulators at sample point 0 with roll angle `alpha0`.
    pub(crate) fn new(band: L, alpha0: L) -> Self {
        let a = alpha0.simd_abs();
        let f = L::Mask::splat(false);
        Self {
            band,
            inside: a.simd_le(band),
            crossed: f,
            cross_n: L::splat(0.0),
            cross_prev: L::splat(0.0),
            cross_now: L::splat(0.0),
            prev_abs: a,
            peak_abs: a,
            // An unvalidated start beyond the finite range must not put inf in the sum.
            sum_sq: (alpha0 * alpha0).select(a.simd_le(L::splat(DIVERGENCE_LIMIT)), L::splat(0.0)),
            sat_steps: L::splat(0.0),
            episodes: L::splat(0.0),
            sat_prev: f,
            peak_u_sq: L::splat(0.0),
            effort: L::splat(0.0),
            stopped: f,
            capsized: f,
            stop_n: L::splat(0.0),
            stop_prev: L::splat(0.0),
            stop_now: L::splat(0.0),
        }
    }

    /// Records the actuator during a step (lanes `live`): saturation of the command at
    /// the step's start, u² there, and the step's RK4 sum u1² + 2 u2² + 2 u3² + u4².
    #[inline(always)]
    pub(crate) fn actuation(&mut self, live: L::Mask, saturated: L::Mask, u0_sq: L, effort: L) {
        let sat = saturated & live;
        self.sat_steps += ones::<L>(sat);
        self.episodes += ones::<L>(sat & !self.sat_prev);
        // Stopped lanes never become live again, so their flag no longer matters.
        self.sat_prev = sat;
        self.peak_u_sq = self.peak_u_sq.simd_max(u0_sq.select(live, L::splat(0.0)));
        self.effort += effort.select(live, L::splat(0.0));
    }

    /// Records sample point n + 1 (lanes `live`) with roll angle `alpha`.
    ///
    /// A stopped lane keeps its last state, so it cannot enter the band or raise its peak
    /// again: only the running sums need the `live` mask.
    #[inline(always)]
    pub(crate) fn point(&mut self, n: L, live: L::Mask, alpha: L) {
        let a = alpha.simd_abs();
        let inside = a.simd_le(self.band);
        let entering = inside & !self.inside;
        self.cross_n = n.select(entering, self.cross_n);
        self.cross_prev = self.prev_abs.select(entering, self.cross_prev);
        self.cross_now = a.select(entering, self.cross_now);
        self.crossed = self.crossed | entering;
        self.inside = inside;
        self.prev_abs = a;
        self.peak_abs = self.peak_abs.simd_max(a);
        self.sum_sq += (alpha * alpha).select(live, L::splat(0.0));
    }

    /// Marks lanes `stopping` as stopped in step `n`, from α = `prev` to α = `now`.
    #[inline(always)]
    pub(crate) fn stop(&mut self, n: L, stopping: L::Mask, capsized: L::Mask, prev: L, now: L) {
        self.stopped = self.stopped | stopping;
        self.capsized = self.capsized | (capsized & stopping);
        self.stop_n = n.select(stopping, self.stop_n);
        self.stop_prev = prev.select(stopping, self.stop_prev);
        self.stop_now = now.select(stopping, self.stop_now);
    }

    /// Extracts the metrics of lane `i` at the end of a run under `sim`.
    pub(crate) fn finish(
        &self,
        i: usize,
        sim: &SimSettings,
        omega_of_u_sq: impl Fn(f64) -> f64,
        final_state: (f64, f64),
    ) -> SampleMetrics {
        let (h, steps) = (sim.dt, sim.run_steps());
        let (threshold, dwell) = (sim.capsize_threshold, sim.settling_dwell);
        let stopped = self.stopped.test(i);
        let capsized = self.capsized.test(i);
        let stop_n = self.stop_n.extract(i);
        let steps_run = if stopped { stop_n + 1.0 } else { steps as f64 };
        let capsize_time = capsized.then(|| {
            let (prev, now) = (self.stop_prev.extract(i), self.stop_now.extract(i));
            let frac = if now.is_finite() && now > prev {
                ((threshold - prev) / (now - prev)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            (stop_n + frac) * h
        });
        let run_time = if stopped {
            capsize_time.unwrap_or(steps_run * h)
        } else {
            steps as f64 * h
        };
        let inside_at_end = !stopped && self.inside.test(i);
        let entry = inside_at_end.then(|| {
            if self.crossed.test(i) {
                let (prev, now, b) = (
                    self.cross_prev.extract(i),
                    self.cross_now.extract(i),
                    self.band.extract(i),
                );
                let frac = if prev > now {
                    ((prev - b) / (prev - now)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                (self.cross_n.extract(i) + frac) * h
            } else {
                0.0
            }
        });
        // A run that only just entered the band (e.g. an oscillation passing through zero
        // at the end) has not settled unless it stayed inside for the dwell time.
        let settling_time = entry.filter(|&t| run_time - t >= dwell);
        let settled = settling_time.is_some();
        SampleMetrics {
            capsized,
            capsize_time,
            diverged: stopped && !capsized,
            settled,
            settling_time,
            peak_abs_alpha: self.peak_abs.extract(i),
            // Sample points 0..=n of a run that stopped in step n (its last point is n).
            rms_alpha: (self.sum_sq.extract(i)
                / (if stopped {
                    stop_n + 1.0
                } else {
                    steps as f64 + 1.0
                }))
            .sqrt(),
            saturated_fraction: self.sat_steps.extract(i) / steps_run,
            saturation_episodes: self.episodes.extract(i) as u32,
            peak_omega: omega_of_u_sq(self.peak_u_sq.extract(i)),
            control_effort: self.effort.extract(i) * (h / 6.0),
            run_time,
            final_alpha: final_state.0,
            final_rate: final_state.1,
            off: None,
            exposure: None,
        }
    }
}
