//! Online per-sample metrics in O(1) memory: settling, capsize, peaks, saturation.

use serde::{Deserialize, Serialize};

use crate::kernel::DIVERGENCE_LIMIT;
use crate::kernel::exposure::ExposureMetrics;
use crate::lane::{Lane, Mask};
use crate::sample::SimSettings;

/// Everything measured on one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleMetrics {
    /// α passed a capsize threshold (either side).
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
    /// Largest |α| on the sample points; for a capsized run the crossing value (the
    /// threshold), which the points before it stay below.
    pub peak_abs_alpha: f64,
    /// Root mean square of α over the run, √(∫α² dt / run_time), by the trapezoid rule on
    /// the sample points (second order in dt): to the end, or to the interpolated capsize.
    pub rms_alpha: f64,
    /// Fraction of the run time during which the actuator's command was saturated (from
    /// the command at each step's start; a capsize's step counts to the crossing).
    pub saturated_fraction: f64,
    /// Number of separate saturated intervals.
    pub saturation_episodes: u32,
    /// Largest rotor speed ω reached (rad/s).
    pub peak_omega: f64,
    /// Control effort ∫ u² dt of the delivered torque (RK4 quadrature), to the end or to
    /// the interpolated capsize.
    pub control_effort: f64,
    /// Simulated time of this sample: the duration, the capsize time, or the end of the
    /// step in which the state diverged.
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
///
/// Everything that depends on the time of a stop is settled when the stop happens (a
/// rare branch, [`MetricsLanes::stop`]) or in [`MetricsLanes::finish`]: the per-step work
/// is additions, products and selects only, with no division.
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
    /// α² at sample point 0 (0 for a start beyond the finite range).
    first_sq: L,
    /// Σ α² over the sample points of the run (0 up to the last before a stop).
    sum_sq: L,
    /// Saturated time in steps: whole steps, plus the part of a capsize's step before
    /// the crossing.
    sat_steps: L,
    episodes: L,
    sat_prev: L::Mask,
    peak_u_sq: L,
    /// Σ of the steps' RK4 sums u1² + 2 u2² + 2 u3² + u4² (six times the mean of u² over
    /// a step), the capsize's step only up to the crossing.
    effort: L,
    pub(crate) stopped: L::Mask,
    capsized: L::Mask,
    stop_n: L,
    /// α at the last sample point before the stop.
    stop_prev: L,
    /// The part of the stopping step before the stop: the interpolated crossing of a
    /// capsize, 1 for a divergence.
    stop_frac: L,
    /// The capsize level a lane crossed (the positive or the negative threshold).
    stop_level: L,
}

/// The values at the end of a recorded run: the end of the last step, or the
/// interpolated capsize crossing (for a divergence, the last finite state), lane-wise.
#[derive(Debug, Clone, Copy)]
pub struct EndLanes<L> {
    /// Time of the point.
    pub t: L,
    /// Roll angle α (the capsize threshold at a crossing).
    pub alpha: L,
    /// Roll rate α'.
    pub rate: L,
    /// True wave moment.
    pub moment: L,
    /// Commanded torque u_cmd (at the last RK4 stage).
    pub u_cmd: L,
    /// Delivered torque u (at the last RK4 stage).
    pub u: L,
    /// The actuator's states (ω, a = A / |A|), when it has them.
    pub actuator: Option<(L, L)>,
}

impl<L: Lane> MetricsLanes<L> {
    /// Starts the accumulators at sample point 0 with roll angle `alpha0`.
    pub(crate) fn new(band: L, alpha0: L) -> Self {
        let a = alpha0.simd_abs();
        let f = L::Mask::splat(false);
        // An unvalidated start beyond the finite range must not put inf in the sum.
        let first_sq =
            (alpha0 * alpha0).select(a.simd_le(L::splat(DIVERGENCE_LIMIT)), L::splat(0.0));
        Self {
            band,
            inside: a.simd_le(band),
            crossed: f,
            cross_n: L::splat(0.0),
            cross_prev: L::splat(0.0),
            cross_now: L::splat(0.0),
            prev_abs: a,
            peak_abs: a,
            first_sq,
            sum_sq: first_sq,
            sat_steps: L::splat(0.0),
            episodes: L::splat(0.0),
            sat_prev: f,
            peak_u_sq: L::splat(0.0),
            effort: L::splat(0.0),
            stopped: f,
            capsized: f,
            stop_n: L::splat(0.0),
            stop_prev: L::splat(0.0),
            stop_frac: L::splat(1.0),
            stop_level: L::splat(0.0),
        }
    }

    /// Records the actuator during a step (lanes `live`): saturation of the command at
    /// the step's start, u² there, and the step's RK4 sum u1² + 2 u2² + 2 u3² + u4². A
    /// lane that capsizes in the step gives back the part after the crossing in
    /// [`MetricsLanes::stop`].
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

    /// Marks lanes `stopping` as stopped in step `n`, from α = `prev` to α = `now`; lanes
    /// `capsized` among them crossed `threshold`. `saturated` and `u_sq` = (u1², u2² + u3²,
    /// u4²) are the step's actuator, `effort` its RK4 sum, as counted whole by
    /// [`MetricsLanes::actuation`]. Returns f, the part of the step before the stop (1 for a divergence).
    ///
    /// A capsize ends the run at the interpolated crossing t_c = (n + f) h: the peak |α|
    /// becomes the threshold, and the saturated time and ∫u² dt get only the part of the
    /// step before t_c (∫u² by the quadratic through u1², (u2² + u3²)/2 and u4² at the
    /// step's start, middle and end, which over the whole step is the RK4 rule). A
    /// divergence keeps its whole last step.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn stop(
        &mut self,
        n: L,
        stopping: L::Mask,
        capsized: L::Mask,
        threshold: L,
        (prev, now): (L, L),
        saturated: L::Mask,
        u_sq: [L; 3],
        effort: L,
    ) -> L {
        let zero = L::splat(0.0);
        let one = L::splat(1.0);
        let caps = capsized & stopping;
        self.stopped = self.stopped | stopping;
        self.capsized = self.capsized | caps;
        self.stop_n = n.select(stopping, self.stop_n);
        self.stop_prev = prev.select(stopping, self.stop_prev);
        // The linear crossing of the threshold within the step (1 when the end state is
        // not a number to interpolate to). A lane that capsized crossed `threshold` from
        // `prev` on its side, so now > prev above a positive threshold and now < prev
        // below a negative one.
        let interpolable =
            now.simd_abs().simd_le(L::splat(f64::MAX)) & (now.simd_gt(prev) | now.simd_lt(prev));
        let crossing = ((threshold - prev) / (now - prev))
            .simd_max(zero)
            .simd_min(one);
        let frac = crossing.select(caps & interpolable, one);
        self.stop_frac = frac.select(stopping, self.stop_frac);
        self.stop_level = threshold.select(stopping, self.stop_level);
        // The step was counted whole in `actuation`: count only its part before t_c. The
        // whole steps are an exact integer k, and k + f rounds as the run's span n + f
        // does, so that a run saturated throughout has a fraction of exactly 1 and a
        // tiny f is not lost to cancellation (as 1 − (1 − f) would lose it).
        self.sat_steps = (self.sat_steps - one + frac).select(saturated & caps, self.sat_steps);
        self.peak_abs = self
            .peak_abs
            .simd_max(threshold.simd_abs().select(caps, zero));
        // 6 ∫₀^f p(θ) dθ for the quadratic p through (0, a), (1/2, m2 / 2), (1, b). The
        // quadratic through values of u² ≥ 0 can dip below 0 (u² small at the start and
        // large at the end, as when the rotor spins up), but ∫₀^f u² lies between 0 and
        // the whole step's: the part is kept within [0, effort], so that ∫u² dt is never
        // negative nor more than the whole step gives.
        let [a, m2, b] = u_sq;
        let f2 = frac * frac;
        let partial = (a * frac * L::splat(6.0)
            + (m2 * L::splat(2.0) - a * L::splat(3.0) - b) * f2 * L::splat(3.0)
            + (a - m2 + b) * f2 * frac * L::splat(4.0))
        .simd_max(zero)
        .simd_min(effort);
        self.effort -= (effort - partial).select(caps, zero);
        frac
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
        let dwell = sim.settling_dwell;
        let stopped = self.stopped.test(i);
        let capsized = self.capsized.test(i);
        let stop_n = self.stop_n.extract(i);
        let frac = self.stop_frac.extract(i);
        // The run in steps: to the end, to the crossing of a capsize, or through the
        // step of a divergence.
        let span = if stopped { stop_n + frac } else { steps as f64 };
        let capsize_time = capsized.then_some((stop_n + frac) * h);
        let run_time = span * h;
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
            rms_alpha: self.rms(i, sim, final_state.0),
            saturated_fraction: self.sat_steps.extract(i) / span,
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

    /// RMS α of lane `i` over its run, √(∫α² dt / T) by the trapezoid rule on the sample
    /// points (second order in h): to the end (α = `last` there), to the crossing of a
    /// capsize (α = the threshold there, the last step's part by the trapezoid on its
    /// chord), or to the last finite point of a divergence.
    fn rms(&self, i: usize, sim: &SimSettings, last: f64) -> f64 {
        let (sum, first) = (self.sum_sq.extract(i), self.first_sq.extract(i));
        let (integral, span) = if !self.stopped.test(i) {
            (sum - 0.5 * (first + last * last), sim.run_steps() as f64)
        } else {
            let (n, prev) = (self.stop_n.extract(i), self.stop_prev.extract(i));
            let whole = sum - 0.5 * (first + prev * prev);
            if self.capsized.test(i) {
                let f = self.stop_frac.extract(i);
                let c = self.stop_level.extract(i);
                (whole + 0.5 * f * (prev * prev + c * c), n + f)
            } else {
                (whole, n)
            }
        };
        if span > 0.0 {
            (integral.max(0.0) / span).sqrt()
        } else {
            first.sqrt()
        }
    }
}
