//! The paper's controller (eq. 15): feedback linearization with wave feed-forward.
//!
//! u = −F̂ sin(Ω̂ t + φ̂) − k1 α' − α² − k2 α. With an exact estimate of the wave and an
//! unsaturated actuator, the closed loop is the damped oscillator (16)
//! α'' + (β + k1) α' + (1 + k2) α = 0.

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_finite};
use std::collections::VecDeque;

use crate::lane::{Lane, Mask};
use crate::normals::NormalLanes;
use crate::rng::Purpose;
use crate::sample::SampleKey;

/// Feedback gains of eq. (15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Velocity gain k1: adds to the damping, ζ = (β + k1) / (2 ωn).
    pub k1: f64,
    /// Position gain k2: stiffens the loop, ωn = √(1 + k2).
    pub k2: f64,
}

impl Gains {
    /// Checks the gains are finite and, unless `allow_unstable`, that the closed loop
    /// (16) with plant damping `beta` satisfies the conditions of (17).
    pub fn validate(&self, beta: f64, allow_unstable: bool) -> Result<(), ParamError> {
        check_finite("gains.k1", self.k1)?;
        check_finite("gains.k2", self.k2)?;
        if allow_unstable {
            return Ok(());
        }
        let reason = if beta + self.k1 <= 0.0 {
            format!(
                "beta + k1 = {} is not positive (no damping)",
                beta + self.k1
            )
        } else if 1.0 + self.k2 <= 0.0 {
            format!(
                "1 + k2 = {} is not positive (no restoring stiffness)",
                1.0 + self.k2
            )
        } else {
            return Ok(());
        };
        Err(ParamError::UnstableGains {
            k1: self.k1,
            k2: self.k2,
            beta,
            reason,
        })
    }

    /// Natural frequency of the closed loop (16), ωn = √(1 + k2).
    pub fn natural_frequency(&self) -> f64 {
        (1.0 + self.k2).sqrt()
    }
}

/// When the controller is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", tag = "mode", deny_unknown_fields)]
pub enum ControlMode {
    /// At every RK4 stage, as a continuous-time controller.
    #[default]
    Continuous,
    /// Once per sample period, held constant in between (zero-order hold).
    Sampled {
        /// Sample period Tc, a whole multiple of dt.
        period: f64,
    },
}

impl ControlMode {
    /// Steps between two control updates for step `dt` (1 for continuous control).
    pub fn hold_steps(&self, dt: f64) -> Result<u64, ParamError> {
        match *self {
            ControlMode::Continuous => Ok(1),
            ControlMode::Sampled { period } => {
                check_above("control_period", period, 0.0, false)?;
                let k = (period / dt).round();
                if k < 1.0 || ((k * dt - period) / period).abs() > 1e-9 {
                    return Err(ParamError::NotMultipleOfStep {
                        name: "control_period".into(),
                        value: period,
                        dt,
                    });
                }
                Ok(k as u64)
            }
        }
    }
}

/// Control law (15), lane-wise: u = −m̂(t) − k1 α' − α² − k2 α, where m̂ is the
/// controller's estimate of the wave moment.
#[inline(always)]
pub fn paper_law<L: Lane>(k1: L, k2: L, alpha: L, rate: L, moment_estimate: L) -> L {
    -moment_estimate - k1 * rate - alpha * alpha - k2 * alpha
}

/// The control law the stabilizer runs: the paper's (15) and the variants a robustness
/// study compares it with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// Eq. (15): feedback linearization with wave feed-forward, u = −m̂ − k1 α' − α² − k2 α.
    /// The feed-forward m̂ is the controller's estimate of the wave; in an irregular sea it
    /// is the true moment (an oracle no real controller has).
    #[default]
    Paper,
    /// Eq. (15) without the feed-forward: u = −k1 α' − α² − k2 α.
    NoFeedforward,
    /// A plain PD law: u = −k1 α' − k2 α.
    Pd,
    /// The stabilizer off: u = 0.
    Off,
}

impl Law {
    /// Lower-case name, as in study files.
    pub fn name(self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::NoFeedforward => "no_feedforward",
            Law::Pd => "pd",
            Law::Off => "off",
        }
    }

    /// Whether the law uses the wave feed-forward m̂.
    pub fn uses_feedforward(self) -> bool {
        self == Law::Paper
    }

    /// The commanded torque, lane-wise, for the measured state (α, α') and the estimated
    /// wave moment m̂. [`Law::Paper`] is exactly [`paper_law`].
    #[inline(always)]
    pub fn command<L: Lane>(self, k1: L, k2: L, alpha: L, rate: L, moment_estimate: L) -> L {
        match self {
            Law::Paper => paper_law(k1, k2, alpha, rate, moment_estimate),
            Law::NoFeedforward => -k1 * rate - alpha * alpha - k2 * alpha,
            Law::Pd => -k1 * rate - k2 * alpha,
            Law::Off => L::splat(0.0),
        }
    }
}

/// What a digital controller's samples see (per sample; the default is the paper's
/// perfect, instantaneous measurement).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measurement {
    /// Standard deviation of the Gaussian noise on each measured α.
    #[serde(default)]
    pub noise_alpha: f64,
    /// Standard deviation of the Gaussian noise on each measured α'.
    #[serde(default)]
    pub noise_rate: f64,
    /// Pure delay between a measurement and the command it produces reaching the
    /// actuator (rounded to whole steps; until the first command arrives, u = 0).
    #[serde(default)]
    pub delay: f64,
}

impl Measurement {
    /// Checks the noise levels and the delay are finite and non-negative.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_above("controller.noise_alpha", self.noise_alpha, 0.0, true)?;
        check_above("controller.noise_rate", self.noise_rate, 0.0, true)?;
        check_above("controller.delay", self.delay, 0.0, true)
    }

    /// Whether the measurement is the paper's: exact and instantaneous.
    pub fn is_perfect(&self) -> bool {
        self.noise_alpha == 0.0 && self.noise_rate == 0.0 && self.delay == 0.0
    }

    /// The delay in whole steps of `dt`.
    pub fn delay_steps(&self, dt: f64) -> u64 {
        (self.delay / dt).round() as u64
    }
}

/// Each lane's control law as lane-wise factors: u = on · (−f m̂ − k1 α' − q α² − k2 α),
/// with f = 1 for the feed-forward and q = 1 for the cancelled α² of (15). For the
/// paper's law (f = q = 1) this is [`paper_law`] to the bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LawLanes<L: Lane> {
    on: L::Mask,
    feedforward: L,
    quadratic: L,
    k1: L,
    k2: L,
}

impl<L: Lane> LawLanes<L> {
    /// The laws of `L::LANES` lanes with their gains.
    pub(crate) fn new(laws: &[Law], k1: L, k2: L) -> Self {
        let has = |f: fn(Law) -> bool| -> L { L::from_fn(|i| if f(laws[i]) { 1.0 } else { 0.0 }) };
        Self {
            on: L::Mask::from_fn(|i| laws[i] != Law::Off),
            feedforward: has(|l| l == Law::Paper),
            quadratic: has(|l| matches!(l, Law::Paper | Law::NoFeedforward)),
            k1,
            k2,
        }
    }

    /// The generalised command for a curve r̂ beyond the paper's:
    /// u = on · (−f m̂ − k1 α' + q c − k2 α), where c = r̂(α) − α (with the modulation
    /// the controller cancels) is the restoring nonlinearity it cancels; for the
    /// paper's curve c = −α².
    #[inline(always)]
    pub(crate) fn command_cancelling(&self, alpha: L, rate: L, moment_estimate: L, c: L) -> L {
        let u = -(self.feedforward * moment_estimate) - self.k1 * rate + self.quadratic * c
            - self.k2 * alpha;
        u.select(self.on, L::splat(0.0))
    }

    /// The command for measured (α, α') and the estimated wave moment.
    #[inline(always)]
    pub(crate) fn command(&self, alpha: L, rate: L, moment_estimate: L) -> L {
        let c = -(self.feedforward * moment_estimate)
            - self.k1 * rate
            - (self.quadratic * alpha) * alpha
            - self.k2 * alpha;
        c.select(self.on, L::splat(0.0))
    }
}

/// A digital controller's measurement noise on lanes: one Gaussian draw per measured
/// quantity and sample period, from each sample's own stream ([`Purpose::Noise`]).
pub(crate) struct NoiseLanes<L: Lane> {
    alpha: L,
    rate: L,
    on_alpha: L::Mask,
    on_rate: L::Mask,
    normals: NormalLanes,
}

impl<L: Lane> NoiseLanes<L> {
    /// Noise of standard deviations `alpha` and `rate` (0 in a lane: none), drawn from
    /// the streams of the lanes' `keys`.
    pub(crate) fn new(alpha: L, rate: L, keys: &[SampleKey]) -> Self {
        let zero = L::splat(0.0);
        Self {
            alpha,
            rate,
            on_alpha: alpha.simd_gt(zero),
            on_rate: rate.simd_gt(zero),
            normals: NormalLanes::short(keys, Purpose::Noise),
        }
    }

    /// Draws lane `lane`'s noise from now on from branch `branch` of its stream.
    pub(crate) fn set_branch(&mut self, lane: usize, branch: u32) {
        self.normals.set_branch(lane, branch);
    }

    /// The state as measured at the `k`-th sample period (k < 2^24): block k of each
    /// lane's stream gives both draws, Φ⁻¹ (AS 241) of [`crate::Stream::uniform_pair`]`(k)`,
    /// Philox and the quantile's central branch computed for eight lanes at once.
    #[inline(always)]
    pub(crate) fn measure(&self, k: u32, alpha: L, rate: L) -> (L, L) {
        let (za, zr): (L, L) = self.normals.pair(u64::from(k));
        (
            (alpha + self.alpha * za).select(self.on_alpha, alpha),
            (rate + self.rate * zr).select(self.on_rate, rate),
        )
    }
}

/// Commands in flight from a delayed controller: the batch's commands as lane vectors, in
/// the order sent (every lane sends at the same steps), each applied in a lane once the
/// lane's own delay has run out. A lane applies, at step n, the latest command sent at or
/// before n − d (d its delay in steps), the command a queue per lane would give.
pub(crate) struct DelayLine<L: Lane> {
    /// Each lane's delay in steps (exact as f64 below 2^53).
    steps: L,
    /// The lanes without delay: they apply a command as it is sent.
    instant: L::Mask,
    /// The distinct positive delays, ascending.
    delays: Vec<u64>,
    /// Commands sent and not yet applied in every lane: (step sent, command).
    pending: VecDeque<(u64, L)>,
    /// The next step at which some lane has a command due (u64::MAX: none).
    next_due: u64,
}

impl<L: Lane> DelayLine<L> {
    /// A delay line of `steps[i]` steps in lane `i`.
    pub(crate) fn new(steps: &[u64]) -> Self {
        let mut delays: Vec<u64> = steps.iter().copied().filter(|&d| d > 0).collect();
        delays.sort_unstable();
        delays.dedup();
        Self {
            steps: L::from_fn(|i| steps[i] as f64),
            instant: L::Mask::from_fn(|i| steps[i] == 0),
            delays,
            pending: VecDeque::new(),
            next_due: u64::MAX,
        }
    }

    /// Whether any lane delays its commands.
    pub(crate) fn delays(&self) -> bool {
        !self.delays.is_empty()
    }

    /// Sends the lanes' command `cmd` computed at step `n`: a lane without delay applies
    /// it to `held` at once.
    #[inline(always)]
    pub(crate) fn send(&mut self, n: u64, cmd: L, held: &mut L) {
        *held = cmd.select(self.instant, *held);
        if let Some(&shortest) = self.delays.first() {
            self.pending.push_back((n, cmd));
            self.next_due = self.next_due.min(n.saturating_add(shortest));
        }
    }

    /// Applies to `held` every command due by step `n`.
    #[inline(always)]
    pub(crate) fn deliver(&mut self, n: u64, held: &mut L) {
        if n < self.next_due {
            return;
        }
        // Oldest first, so each lane ends with the latest command due in it (applying an
        // earlier one again changes nothing: it was that lane's held command already).
        for &(sent, cmd) in &self.pending {
            let age = L::splat((n - sent) as f64);
            *held = cmd.select(age.simd_ge(self.steps) & !self.instant, *held);
        }
        // Commands due in every lane are done; the next due step is the earliest sent +
        // delay still ahead.
        let longest = self.delays.last().copied().unwrap_or(0);
        while self
            .pending
            .front()
            .is_some_and(|&(sent, _)| sent.saturating_add(longest) <= n)
        {
            self.pending.pop_front();
        }
        self.next_due = self
            .pending
            .iter()
            .flat_map(|&(sent, _)| self.delays.iter().map(move |&d| sent.saturating_add(d)))
            .filter(|&due| due > n)
            .min()
            .unwrap_or(u64::MAX);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_variants_drop_exactly_their_terms() {
        let (k1, k2, a, r, m) = (2.0, 3.0, 0.5, -0.25, 0.125);
        let paper = Law::Paper.command(k1, k2, a, r, m);
        assert_eq!(paper, paper_law(k1, k2, a, r, m));
        assert_eq!(Law::NoFeedforward.command(k1, k2, a, r, m), paper + m);
        assert_eq!(Law::Pd.command(k1, k2, a, r, m), paper + m + a * a);
        assert_eq!(Law::Off.command(k1, k2, a, r, m), 0.0);
    }

    #[test]
    fn the_delay_line_applies_in_each_lane_the_latest_command_its_delay_allows() {
        use crate::lane::{F64x8, Lane};
        // Lanes with delays 0, 1, 3, 3, 7, 12 and 40 steps (the last longer than the run
        // between two sends), commands sent every 5 steps, against the rule itself: at
        // step n a lane holds the latest command sent at a step s ≤ n − d.
        let steps = [0u64, 1, 3, 3, 7, 12, 40, 5];
        let mut line = DelayLine::<F64x8>::new(&steps);
        assert!(line.delays());
        let mut held = F64x8::splat(-1.0);
        let mut sent: Vec<(u64, F64x8)> = Vec::new();
        for n in 0..200u64 {
            if n % 5 == 0 {
                let cmd = F64x8::from_fn(|i| (n * 100 + i as u64) as f64);
                line.send(n, cmd, &mut held);
                sent.push((n, cmd));
            }
            line.deliver(n, &mut held);
            for (i, &d) in steps.iter().enumerate() {
                let want = sent
                    .iter()
                    .rev()
                    .find(|&&(s, _)| s + d <= n)
                    .map_or(-1.0, |(_, c)| c.extract(i));
                assert_eq!(held.extract(i), want, "lane {i} (delay {d}) at step {n}");
            }
        }
        assert!(!DelayLine::<F64x8>::new(&[0; 8]).delays());
    }
}
