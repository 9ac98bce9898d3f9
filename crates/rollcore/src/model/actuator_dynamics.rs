//! The real actuator: rotors with a finite spin-up rate, a sign of A that takes time to
//! reverse, and the mechanism-level torque of the force equations (1)–(12).
//!
//! The paper's actuator (13), (18)–(20) delivers T = 2 m A B ω² the instant it is asked:
//! ω jumps to √(|u| / (2 m B |A|)) and sgn A to sgn u. Here the rotor speed ω and the arm
//! A are states:
//!
//! - ω tracks the speed the command asks for, ω* = min(√(|u| / k_T), ω_max), at a rate of at
//!   most ω'_max (`rate_limit`);
//! - A moves between +|A| and −|A| at constant speed, taking `reversal_time` for a full
//!   reversal, whenever the sign of the command changes;
//! - the delivered torque is k_T a ω² with a = A / |A| ∈ [−1, 1] (the [`ActuatorModel::Ideal`]
//!   torque law (13)), or, with [`ActuatorModel::Mechanism`], the torque of the two pairs
//!   with their rotor angle θ integrated and the tangential terms kept:
//!
//!   T = k_T a [ω² (sin²θ₁ + sin²θ₂) − ω' (sin θ₁ cos θ₁ + sin θ₂ cos θ₂)],
//!   θ₁ = θ, θ₂ = θ + π/2 + δ.
//!
//!   It follows from (1)–(12) without the constant-ω assumption: a mass of pair 1 at angle
//!   θ has y = B sin θ, so m ÿ = m B (ω' cos θ − ω² sin θ), and the pair's lever
//!   x₁ = A sin θ gives T₁ = −2 x₁ m ÿ = 2 m A B (ω² sin²θ − ω' sin θ cos θ). Pair 3–4 runs
//!   90° + δ further on. With the paper's exact 90° (δ = 0) the ω' terms and the ripple of
//!   the two pairs cancel identically and T = 2 m A B ω²; a phasing error δ leaves a ripple
//!   of amplitude k_T ω² |sin δ| at twice the rotor angle, and an ω' term of the same
//!   order.
//!
//! Time in the actuator is the plant's time, as the paper's (20) implies: ω is in rad per
//! unit of plant time, ω'_max in rad per unit² (the paper silently equates plant time and
//! seconds). Within a step the command of its start sets the rates, so ω and A are
//! piecewise linear and θ piecewise quadratic in time: the rotor states are integrated
//! exactly and RK4 sees a smooth torque within every step.

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_finite};
use crate::lane::Lane;

/// How the delivered torque follows from the rotor states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorModel {
    /// T = k_T a ω² (eq. 13 with the states ω and a).
    #[default]
    Ideal,
    /// The two pairs' torques with rotor angles and ω' terms (eqs. 1–12, see the module).
    Mechanism,
}

/// The limits of a real actuator (per sample; the default is the paper's ideal device).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorLimits {
    /// Largest spin-up or spin-down rate |ω'| (rad per unit² of plant time; ∞: none).
    #[serde(default = "infinite")]
    pub rate_limit: f64,
    /// Time to reverse the sign of A from +|A| to −|A| (0: instant, eq. 19).
    #[serde(default)]
    pub reversal_time: f64,
    /// Phasing error δ of pair 3–4 from the paper's 90° (rad; mechanism model only).
    #[serde(default)]
    pub phase_error: f64,
}

fn infinite() -> f64 {
    f64::INFINITY
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        Self {
            rate_limit: f64::INFINITY,
            reversal_time: 0.0,
            phase_error: 0.0,
        }
    }
}

impl ActuatorLimits {
    /// Checks the limits: a positive rate limit (∞ allowed), a finite non-negative
    /// reversal time and a finite phasing error.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.rate_limit.is_nan() || self.rate_limit <= 0.0 {
            return Err(ParamError::range(
                "actuator.rate_limit",
                self.rate_limit,
                "a positive rotor acceleration limit (omit the key for none)",
            ));
        }
        check_above("actuator.reversal_time", self.reversal_time, 0.0, true)?;
        check_finite("actuator.phase_error", self.phase_error)
    }

    /// Whether the actuator is the paper's: instant ω and sgn A, no phasing error.
    pub fn is_ideal(&self) -> bool {
        self.rate_limit == f64::INFINITY && self.reversal_time == 0.0 && self.phase_error == 0.0
    }
}

/// The mechanism's torque per k_T a (see the module): ω² (s₁² + s₂²) − ω' (s₁c₁ + s₂c₂)
/// with (s₁, c₁) = (sin θ, cos θ) and pair 2 rotated by 90° + δ, given (cos δ, sin δ).
#[inline(always)]
pub(crate) fn mechanism_factor<L: Lane>(s1: L, c1: L, cos_d: L, sin_d: L, omega: L, rate: L) -> L {
    // θ₂ = θ + π/2 + δ: sin θ₂ = cos(θ + δ), cos θ₂ = −sin(θ + δ).
    let s2 = c1 * cos_d - s1 * sin_d;
    let c2 = -(s1 * cos_d + c1 * sin_d);
    omega * omega * (s1 * s1 + s2 * s2) - rate * (s1 * c1 + s2 * c2)
}

/// Rotor speed, arm and rotor angle of a batch of actuators, lane-wise.
#[derive(Debug, Clone)]
pub(crate) struct RotorLanes<L: Lane> {
    /// Rotor speed ω.
    pub omega: L,
    /// Arm a = A / |A| in [−1, 1].
    pub arm: L,
    /// Rotor angle θ of pair 1 (mechanism model; reduced to [0, 2π) now and then).
    pub theta: L,
    k_t: L,
    omega_max: L,
    rate_limit: L,
    instant_speed: L::Mask,
    arm_rate: L,
    instant_arm: L::Mask,
    cos_d: L,
    sin_d: L,
    mechanism: bool,
}

/// The rates of one step, set by the command at its start.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepRates<L> {
    /// ω at the step's start (the target itself when the speed is instant).
    pub omega0: L,
    /// ω' over the step.
    pub omega_rate: L,
    /// a at the step's start (the target itself when the reversal is instant).
    pub arm0: L,
    /// a' over the step.
    pub arm_rate: L,
}

impl<L: Lane> RotorLanes<L> {
    /// Actuators at rest (ω = 0, a = +1, θ = 0) with torque per ω² `k_t`, top speed
    /// `omega_max` and per-lane `limits`.
    pub fn new(k_t: L, omega_max: L, limits: &[ActuatorLimits], model: ActuatorModel) -> Self {
        let rate_limit = L::from_fn(|i| limits[i].rate_limit);
        let reversal = L::from_fn(|i| limits[i].reversal_time);
        let inf = L::splat(f64::INFINITY);
        let zero = L::splat(0.0);
        Self {
            omega: zero,
            arm: L::splat(1.0),
            theta: zero,
            k_t,
            omega_max,
            rate_limit,
            instant_speed: rate_limit.simd_ge(inf),
            // A full reversal (a from +1 to −1) takes `reversal_time`.
            arm_rate: (L::splat(2.0) / reversal).select(reversal.simd_gt(zero), inf),
            instant_arm: reversal.simd_le(zero),
            cos_d: L::from_fn(|i| libm::cos(limits[i].phase_error)),
            sin_d: L::from_fn(|i| libm::sin(limits[i].phase_error)),
            mechanism: model == ActuatorModel::Mechanism,
        }
    }

    /// The rates for a step of length `h` under command `cmd` (its start's).
    #[inline(always)]
    pub fn rates(&self, cmd: L, h: L) -> StepRates<L> {
        let zero = L::splat(0.0);
        let target = (cmd.simd_abs() / self.k_t)
            .simd_sqrt()
            .simd_min(self.omega_max);
        let omega_rate = ((target - self.omega) / h)
            .simd_min(self.rate_limit)
            .simd_max(-self.rate_limit);
        // sgn A = sgn u (19); a zero command leaves A where it is.
        let arm_target = L::splat(1.0)
            .select(cmd.simd_gt(zero), L::splat(-1.0))
            .select(cmd.simd_gt(zero) | cmd.simd_lt(zero), self.arm);
        let arm_rate = ((arm_target - self.arm) / h)
            .simd_min(self.arm_rate)
            .simd_max(-self.arm_rate);
        StepRates {
            omega0: target.select(self.instant_speed, self.omega),
            omega_rate: zero.select(self.instant_speed, omega_rate),
            arm0: arm_target.select(self.instant_arm, self.arm),
            arm_rate: zero.select(self.instant_arm, arm_rate),
        }
    }

    /// The delivered torque at the four RK4 stages of a step of length `h` (at 0, h/2,
    /// h/2 and h into it). The mechanism model takes the rotor angle's sine and cosine
    /// once, at the step's start, and rotates them through the angle turned by h/2 and h
    /// ([`crate::trig::sin_cos_ahead`]).
    #[inline(always)]
    pub fn torques(&self, r: &StepRates<L>, h: f64) -> [L; 4] {
        let at = |s: f64| {
            let sl = L::splat(s);
            (r.omega0 + r.omega_rate * sl, r.arm0 + r.arm_rate * sl)
        };
        let [(omega0, arm0), (omega1, arm1), (omega3, arm3)] = [at(0.0), at(0.5 * h), at(h)];
        if self.mechanism {
            // θ(s) = θ + ω0 s + ω' s²/2 within the step.
            let turned = |s: f64| r.omega0 * L::splat(s) + r.omega_rate * L::splat(0.5 * s * s);
            let (s0, c0) = crate::trig::sin_cos(self.theta);
            let (s1, c1) = crate::trig::sin_cos_ahead(self.theta, s0, c0, turned(0.5 * h));
            let (s3, c3) = crate::trig::sin_cos_ahead(self.theta, s0, c0, turned(h));
            let torque = |s: L, c: L, omega: L, arm: L| {
                self.k_t * arm * mechanism_factor(s, c, self.cos_d, self.sin_d, omega, r.omega_rate)
            };
            let half = torque(s1, c1, omega1, arm1);
            [
                torque(s0, c0, omega0, arm0),
                half,
                half,
                torque(s3, c3, omega3, arm3),
            ]
        } else {
            let torque = |omega: L, arm: L| self.k_t * arm * (omega * omega);
            let half = torque(omega1, arm1);
            [torque(omega0, arm0), half, half, torque(omega3, arm3)]
        }
    }

    /// Ends a step of length `h`: ω, a and θ at its end.
    #[inline(always)]
    pub fn advance(&mut self, r: &StepRates<L>, h: f64, n: u64) {
        let hl = L::splat(h);
        self.omega = (r.omega0 + r.omega_rate * hl)
            .simd_max(L::splat(0.0))
            .simd_min(self.omega_max);
        self.arm = (r.arm0 + r.arm_rate * hl)
            .simd_max(L::splat(-1.0))
            .simd_min(L::splat(1.0));
        if self.mechanism {
            self.theta += r.omega0 * hl + r.omega_rate * L::splat(0.5 * h * h);
            if n.is_multiple_of(crate::model::wave::ANCHOR_STEPS) {
                let theta = self.theta;
                self.theta = L::from_fn(|i| theta.extract(i).rem_euclid(std::f64::consts::TAU));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_exact_phasing_the_pairs_sum_to_the_ideal_torque_whatever_omega_prime() {
        for k in 0..100 {
            let th = 0.0731 * k as f64;
            let (s, c) = (th.sin(), th.cos());
            let f = mechanism_factor(s, c, 1.0, 0.0, 3.0, 17.0 * (k as f64 - 50.0));
            // s² + c² = 1 and s c − c s = 0 to rounding of O(ω' ε).
            assert!((f - 9.0).abs() < 1e-12, "θ = {th}: {f}");
        }
    }

    #[test]
    fn a_phasing_error_leaves_a_ripple_of_amplitude_sin_delta_at_twice_the_angle() {
        let delta: f64 = 0.1;
        let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        let n = 10_000;
        for k in 0..n {
            let th = std::f64::consts::TAU * k as f64 / n as f64;
            let f = mechanism_factor(th.sin(), th.cos(), delta.cos(), delta.sin(), 1.0, 0.0);
            lo = lo.min(f);
            hi = hi.max(f);
            sum += f;
        }
        // sin²θ + cos²(θ + δ) = 1 + [cos 2(θ + δ) − cos 2θ] / 2 = 1 − sin δ sin(2θ + δ):
        // mean 1, swing ±sin δ.
        assert!((sum / n as f64 - 1.0).abs() < 1e-12);
        assert!((hi - 1.0 - delta.sin()).abs() < 1e-6 && (1.0 - lo - delta.sin()).abs() < 1e-6);
    }

    #[test]
    fn the_speed_ramps_at_the_rate_limit_and_the_arm_reverses_in_the_reversal_time() {
        let limits = [ActuatorLimits {
            rate_limit: 2.0,
            reversal_time: 0.5,
            phase_error: 0.0,
        }];
        let mut r = RotorLanes::<f64>::new(1.0, 10.0, &limits, ActuatorModel::Ideal);
        let h = 0.01;
        // Ask for ω = 3 (u = 9) and then for the opposite sign.
        let mut t = 0.0;
        for n in 0..100 {
            let rates = r.rates(9.0, h);
            r.advance(&rates, h, n);
            t += h;
        }
        assert!(
            (r.omega - 2.0 * t).abs() < 1e-12,
            "ω = {} at t = {t}",
            r.omega
        );
        for n in 0..25 {
            let rates = r.rates(-9.0, h);
            r.advance(&rates, h, n);
        }
        // Half the reversal time: a has moved from +1 to 0.
        assert!(r.arm.abs() < 1e-12, "a = {}", r.arm);
        for n in 0..100 {
            let rates = r.rates(-9.0, h);
            r.advance(&rates, h, n);
        }
        assert_eq!(r.arm, -1.0);
        assert!((r.omega - 3.0).abs() < 1e-12);
    }

    #[test]
    fn without_limits_the_torque_is_the_saturated_command() {
        let limits = [ActuatorLimits::default()];
        let r = RotorLanes::<f64>::new(90.0, 0.15, &limits, ActuatorModel::Ideal);
        for u in [-3.0, -1.0, 0.5, 2.0, 5.0] {
            let rates = r.rates(u, 1e-3);
            let t = r.torques(&rates, 1e-3)[0];
            let want = crate::model::actuator::saturate(u, 90.0 * 0.15 * 0.15);
            assert!(
                (t - want).abs() < 4.0 * f64::EPSILON * want.abs(),
                "{u}: {t}"
            );
        }
    }

    #[test]
    fn limits_are_checked_by_name() {
        let zero = ActuatorLimits {
            rate_limit: 0.0,
            ..Default::default()
        };
        assert!(
            zero.validate()
                .unwrap_err()
                .to_string()
                .contains("actuator.rate_limit")
        );
        let neg = ActuatorLimits {
            reversal_time: -1.0,
            ..Default::default()
        };
        assert!(
            neg.validate()
                .unwrap_err()
                .to_string()
                .contains("actuator.reversal_time")
        );
    }
}
