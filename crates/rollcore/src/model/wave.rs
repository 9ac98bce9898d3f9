//! Wave excitation: a regular wave F sin(Ω t + φ0) with an optional ramp-in.
//!
//! The sine is advanced by an exact rotation of (sin, cos) per half step, so the hot loop
//! calls no transcendental function; every [`ANCHOR_STEPS`] steps it is re-anchored from
//! a direct evaluation, so the drift of the rotation stays at round-off level.

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_finite};
use crate::lane::Lane;

/// Steps between two re-anchorings of the rotated sine from `libm`.
pub(crate) const ANCHOR_STEPS: u64 = 512;

/// A regular wave moment F sin(Ω t + φ0), ramped in smoothly over `ramp_time`.
///
/// The ramp r(t) = 3x² − 2x³ with x = min(t / ramp_time, 1) (C¹ smoothstep) avoids the
/// velocity kick of about F/Ω that a sudden start gives the roll.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegularWave {
    /// Moment amplitude F (plant units).
    pub amplitude: f64,
    /// Frequency ratio Ω (wave frequency over the natural roll frequency).
    pub omega: f64,
    /// Start phase φ0 in radians.
    #[serde(default)]
    pub phase: f64,
    /// Ramp-in time (0: the wave starts at full amplitude).
    #[serde(default)]
    pub ramp_time: f64,
}

impl RegularWave {
    /// Checks the wave's parameters; `name` prefixes the keys in errors.
    pub fn validate(&self, name: &str) -> Result<(), ParamError> {
        check_above(&format!("{name}.amplitude"), self.amplitude, 0.0, true)?;
        check_above(&format!("{name}.omega"), self.omega, 0.0, true)?;
        check_finite(&format!("{name}.phase"), self.phase)?;
        check_above(&format!("{name}.ramp_time"), self.ramp_time, 0.0, true)
    }

    /// Ramp factor r(t) in [0, 1].
    pub fn ramp(&self, t: f64) -> f64 {
        let (inv, off) = self.ramp_coefficients();
        smoothstep((t * inv + off).min(1.0))
    }

    /// The moment F r(t) sin(Ω t + φ0), evaluated directly (reference, not hot path).
    pub fn moment(&self, t: f64) -> f64 {
        self.amplitude * self.ramp(t) * libm::sin(self.omega * t + self.phase)
    }

    /// (1 / ramp_time, 0) for a ramp, (0, 1) for none: x = min(t · inv + off, 1).
    fn ramp_coefficients(&self) -> (f64, f64) {
        if self.ramp_time > 0.0 {
            (1.0 / self.ramp_time, 0.0)
        } else {
            (0.0, 1.0)
        }
    }
}

/// The kind of sea a study runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaveKind {
    /// A regular wave F sin(Ω t + φ0) ([`RegularWave`]).
    #[default]
    Regular,
    /// An irregular sea from the ITTC / Pierson–Moskowitz spectrum ([`crate::SeaState`]).
    PiersonMoskowitz,
    /// An irregular sea from the JONSWAP spectrum with peak enhancement γ.
    Jonswap,
    /// A white-noise moment of two-sided spectral density S0 (`wave.s0`), integrated by
    /// the kick–RK4–kick splitting.
    WhiteNoise,
}

impl WaveKind {
    /// Whether the sea is irregular: anything but a regular wave (a spectrum or white
    /// noise). The paper's law then feeds forward the true moment, an oracle.
    pub fn is_irregular(self) -> bool {
        self != WaveKind::Regular
    }

    /// Whether the sea has a wave spectrum (Pierson–Moskowitz or JONSWAP), with a
    /// significant amplitude and a peak frequency.
    pub fn has_spectrum(self) -> bool {
        matches!(self, WaveKind::PiersonMoskowitz | WaveKind::Jonswap)
    }

    /// Lower-case name, as in study files.
    pub fn name(self) -> &'static str {
        match self {
            WaveKind::Regular => "regular",
            WaveKind::PiersonMoskowitz => "pierson_moskowitz",
            WaveKind::Jonswap => "jonswap",
            WaveKind::WhiteNoise => "white_noise",
        }
    }
}

/// C¹ smoothstep 3x² − 2x³ on [0, 1].
#[inline(always)]
fn smoothstep<L: Lane>(x: L) -> L {
    x * x * (L::splat(3.0) - L::splat(2.0) * x)
}

/// Ramp coefficients of a batch of waves, lane-wise, for steps of `dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RampLanes<L> {
    inv: L,
    off: L,
    /// Past this time every lane's ramp factor is exactly 1: t · (1/T) rounds to at least
    /// 1 once t ≥ T (1 + 1e-9), so skipping the ramp changes no bit.
    until: f64,
    dt: f64,
}

impl<L: Lane> RampLanes<L> {
    /// Packs the ramps of `waves` (one per lane) for steps of `dt`.
    pub fn new(waves: &[RegularWave], dt: f64) -> Self {
        let longest = waves[..L::LANES]
            .iter()
            .fold(0.0f64, |m, w| m.max(w.ramp_time));
        Self {
            inv: L::from_fn(|i| waves[i].ramp_coefficients().0),
            off: L::from_fn(|i| waves[i].ramp_coefficients().1),
            until: if longest > 0.0 {
                longest * (1.0 + 1e-9) + dt
            } else {
                0.0
            },
            dt,
        }
    }

    /// Ramp factors at time `t` (shared by all lanes).
    #[inline(always)]
    pub fn at(&self, t: f64) -> L {
        smoothstep((L::splat(t) * self.inv + self.off).simd_min(L::splat(1.0)))
    }

    /// Whether some lane's ramp factor may still be below 1 in the step from `t`.
    #[inline(always)]
    pub fn active(&self, t: f64) -> bool {
        t < self.until
    }

    /// Moments `s` at t, t + dt/2 and t + dt, times their ramp factors (unchanged once
    /// every ramp is complete: times 1 is exact).
    #[inline(always)]
    pub fn apply(&self, t: f64, s: [L; 3]) -> [L; 3] {
        if self.active(t) {
            let h = self.dt;
            [
                s[0] * self.at(t),
                s[1] * self.at(t + 0.5 * h),
                s[2] * self.at(t + h),
            ]
        } else {
            s
        }
    }
}

/// sin and cos of Ω t + φ0 for a batch of waves, advanced by exact half-step rotations.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WaveRotor<L> {
    /// sin(Ω t + φ0) at the current time.
    pub sin: L,
    /// cos(Ω t + φ0) at the current time.
    pub cos: L,
    rot_cos: L,
    rot_sin: L,
    amplitude: L,
    omega: L,
    phase: L,
}

impl<L: Lane> WaveRotor<L> {
    /// Packs `waves` (one per lane) for steps of `dt`, anchored at t = 0.
    pub fn new(waves: &[RegularWave], dt: f64) -> Self {
        let mut rotor = Self {
            sin: L::splat(0.0),
            cos: L::splat(1.0),
            rot_cos: L::from_fn(|i| libm::cos(waves[i].omega * (0.5 * dt))),
            rot_sin: L::from_fn(|i| libm::sin(waves[i].omega * (0.5 * dt))),
            amplitude: L::from_fn(|i| waves[i].amplitude),
            omega: L::from_fn(|i| waves[i].omega),
            phase: L::from_fn(|i| waves[i].phase),
        };
        rotor.anchor(0.0);
        rotor
    }

    /// Re-evaluates sin and cos directly at time `t` (per lane, off the hot path).
    pub fn anchor(&mut self, t: f64) {
        let (omega, phase) = (self.omega, self.phase);
        self.sin = L::from_fn(|i| libm::sin(omega.extract(i) * t + phase.extract(i)));
        self.cos = L::from_fn(|i| libm::cos(omega.extract(i) * t + phase.extract(i)));
    }

    /// Advances the angle by Ω dt / 2: (sin, cos) times the rotation, each new value one
    /// product and one fused multiply-add ([`Lane::mul_add`], rounded once on every
    /// instruction set), 4 vector operations where separate products take 6.
    #[inline(always)]
    pub fn advance_half_step(&mut self) {
        let s = self.sin.mul_add(self.rot_cos, self.cos * self.rot_sin);
        let c = self.cos.mul_add(self.rot_cos, -(self.sin * self.rot_sin));
        self.sin = s;
        self.cos = c;
    }

    /// The wave moment F · ramp · sin(Ω t + φ0) at the current angle.
    #[inline(always)]
    pub fn moment(&self, ramp: L) -> L {
        self.amplitude * ramp * self.sin
    }

    /// The wave moment F · sin(Ω t + φ0) once the ramp is complete.
    #[inline(always)]
    pub fn unramped_moment(&self) -> L {
        self.amplitude * self.sin
    }

    /// `sum` + F · sin(Ω t + φ0), fused ([`Lane::mul_add`]): one term of a sea's sum of
    /// components.
    #[inline(always)]
    pub fn add_unramped_moment(&self, sum: L) -> L {
        self.amplitude.mul_add(self.sin, sum)
    }
}

/// A batch of waves with their ramps: the moments at t, t + dt/2 and t + dt, step by step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WaveLanes<L> {
    rotor: WaveRotor<L>,
    ramp: RampLanes<L>,
    dt: f64,
}

impl<L: Lane> WaveLanes<L> {
    /// Packs `waves` (one per lane) for steps of `dt`.
    pub fn new(waves: &[RegularWave], dt: f64) -> Self {
        Self {
            rotor: WaveRotor::new(waves, dt),
            ramp: RampLanes::new(waves, dt),
            dt,
        }
    }

    /// Moments at t, t + dt/2 and t + dt for step `n` (t = n dt); advances the rotor.
    #[inline(always)]
    pub fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        if n.is_multiple_of(ANCHOR_STEPS) {
            self.rotor.anchor(t);
        }
        let dt = self.dt;
        if self.ramp.active(t) {
            let w0 = self.rotor.moment(self.ramp.at(t));
            self.rotor.advance_half_step();
            let w1 = self.rotor.moment(self.ramp.at(t + 0.5 * dt));
            self.rotor.advance_half_step();
            [w0, w1, self.rotor.moment(self.ramp.at(t + dt))]
        } else {
            // (F · 1) · sin = F · sin exactly: the same bits as the ramped formula.
            let w0 = self.rotor.unramped_moment();
            self.rotor.advance_half_step();
            let w1 = self.rotor.unramped_moment();
            self.rotor.advance_half_step();
            [w0, w1, self.rotor.unramped_moment()]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotor_tracks_direct_sine_to_round_off_over_a_long_run() {
        let wave = RegularWave {
            amplitude: 1.0,
            omega: 17.3,
            phase: 0.4,
            ramp_time: 0.0,
        };
        let dt = 1e-3;
        let mut rotor = WaveRotor::<f64>::new(&[wave], dt);
        let mut worst: f64 = 0.0;
        for n in 0..100_000u64 {
            if n.is_multiple_of(ANCHOR_STEPS) {
                rotor.anchor(n as f64 * dt);
            }
            let t = n as f64 * dt;
            worst = worst.max((rotor.sin - libm::sin(17.3 * t + 0.4)).abs());
            rotor.advance_half_step();
            rotor.advance_half_step();
        }
        // Each rotation adds O(eps) error; 2 * 512 rotations random-walk to ~1e-14, and
        // the direct sine itself carries an argument error of eps * Ω t ≈ 4e-13 at t = 100.
        assert!(worst < 1e-12, "worst deviation {worst}");
    }

    #[test]
    fn ramp_is_smooth_from_zero_to_one() {
        let wave = RegularWave {
            amplitude: 2.0,
            omega: 1.0,
            phase: 0.0,
            ramp_time: 4.0,
        };
        assert_eq!(wave.ramp(0.0), 0.0);
        assert_eq!(wave.ramp(2.0), 0.5);
        assert_eq!(wave.ramp(4.0), 1.0);
        assert_eq!(wave.ramp(9.0), 1.0);
        let none = RegularWave {
            ramp_time: 0.0,
            ..wave
        };
        assert_eq!(none.ramp(0.0), 1.0);
    }
}
