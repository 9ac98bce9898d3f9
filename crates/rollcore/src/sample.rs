//! What a run needs: the settings every sample of a study shares ([`SimSettings`]) and
//! every parameter of one sample ([`SampleParams`]), fully resolved. They sit between the
//! model (`model/`) and the kernels (`kernel/`): a study produces them, a kernel runs them.

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_within};
use crate::model::actuator::UnbalancedMassActuator;
use crate::model::actuator_dynamics::{ActuatorLimits, ActuatorModel};
use crate::model::controller::{ControlMode, Gains, Law, Measurement};
use crate::model::hull::{HullModel, HullParams};
use crate::model::markov_sea::{DEFAULT_FILTER_ORDER, FILTER_ORDERS};
use crate::model::plant::{EscapePlant, InitialState};
use crate::model::random_amplitude::{bin_variances, realize_for};
use crate::model::sea::{JONSWAP_GAMMA, MAX_COMPONENTS, SeaModel, SeaState, Spectrum};
use crate::model::wave::{RegularWave, WaveKind};
use crate::rng::{Purpose, Stream};

/// The band |α| ≤ b that counts as settled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SettlingBand {
    /// A fixed band b.
    Absolute(f64),
    /// A band b = fraction × √(α0² + α'0²), relative to the initial deviation.
    Relative(f64),
}

/// The band of a study that names neither `settling_band` nor `settling_relative`.
pub const DEFAULT_SETTLING_BAND: f64 = 0.01;

impl Default for SettlingBand {
    fn default() -> Self {
        Self::Absolute(DEFAULT_SETTLING_BAND)
    }
}

impl SettlingBand {
    /// The band from the two ways of giving it (at most one of them; neither gives the
    /// default). `prefix` is put before the key names in the error (`"sim."` in a study).
    pub fn from_options(
        band: Option<f64>,
        relative: Option<f64>,
        prefix: &str,
    ) -> Result<Self, ParamError> {
        match (band, relative) {
            (Some(_), Some(f)) => Err(ParamError::range(
                format!("{prefix}settling_relative"),
                f,
                format!("only one of {prefix}settling_band and {prefix}settling_relative"),
            )),
            (_, Some(f)) => Ok(Self::Relative(f)),
            (b, None) => Ok(Self::Absolute(b.unwrap_or(DEFAULT_SETTLING_BAND))),
        }
    }

    /// Checks the band (or fraction) is positive and finite.
    pub fn validate(&self) -> Result<(), ParamError> {
        match *self {
            Self::Absolute(b) => check_above("settling_band", b, 0.0, false),
            Self::Relative(f) => check_above("settling_relative", f, 0.0, false),
        }
    }

    /// The absolute band for a sample starting at (α0, α'0).
    pub fn for_initial(&self, alpha0: f64, rate0: f64) -> f64 {
        match *self {
            Self::Absolute(b) => b,
            Self::Relative(f) => f * (alpha0 * alpha0 + rate0 * rate0).sqrt(),
        }
    }
}

/// Settings shared by every sample of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// RK4 step.
    pub dt: f64,
    /// Simulated time per sample, a whole multiple of dt.
    pub duration: f64,
    /// Band that counts as settled.
    pub settling: SettlingBand,
    /// Time a run must have stayed in the band at its end to count as settled (0: any
    /// run inside the band at the end is settled).
    pub settling_dwell: f64,
    /// α beyond which the ship capsizes (≥ the positive angle of vanishing stability,
    /// 1 for the paper's curve).
    pub capsize_threshold: f64,
    /// α below which the ship capsizes to the other side (≤ the negative angle of
    /// vanishing stability); None: it capsizes to the positive side only, as the
    /// paper's ship (whose restoring moment only grows for α < 0).
    pub capsize_threshold_negative: Option<f64>,
    /// Continuous or sampled (zero-order hold) control.
    pub control: ControlMode,
    /// Model options beyond the paper (the default is the paper's model).
    pub model: ModelOptions,
    /// The hull's dynamics beyond the paper's plant (the default is the paper's).
    pub hull: HullModel,
    /// Exposure mode: a burn-in, then capsizes and up-crossings counted per unit time.
    pub exposure: Option<ExposureSettings>,
    /// The ship's natural roll period T_n in seconds (one plant time unit is T_n / 2π s).
    pub roll_period: Option<f64>,
}

/// Most roll levels whose up-crossings an exposure study counts.
pub const MAX_LEVELS: usize = 8;

/// Exposure mode's settings (see the study's `[exposure]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureSettings {
    /// Time discarded at the start of each record, a whole multiple of dt.
    pub burn_in: f64,
    /// The levels whose up-crossings are counted (the first `n_levels`, increasing).
    pub levels: [f64; MAX_LEVELS],
    /// How many levels there are.
    pub n_levels: usize,
    /// An exposure time (plant units) for the probability of at least one capsize.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<f64>,
}

impl ExposureSettings {
    /// Settings with a burn-in and levels (at most [`MAX_LEVELS`]; more are dropped).
    pub fn new(burn_in: f64, levels: &[f64], horizon: Option<f64>) -> Self {
        let mut l = [0.0; MAX_LEVELS];
        let n = levels.len().min(MAX_LEVELS);
        l[..n].copy_from_slice(&levels[..n]);
        Self {
            burn_in,
            levels: l,
            n_levels: n,
            horizon,
        }
    }

    /// The levels.
    pub fn levels(&self) -> &[f64] {
        &self.levels[..self.n_levels.min(MAX_LEVELS)]
    }

    /// Steps of the burn-in for step `dt` (the burn-in is a whole multiple of it).
    pub fn burn_in_steps(&self, dt: f64) -> u64 {
        (self.burn_in / dt).round() as u64
    }
}

/// Seconds per plant time unit for a natural roll period `roll_period` (s): T_n / 2π.
pub fn seconds_per_time_unit(roll_period: f64) -> f64 {
    roll_period / std::f64::consts::TAU
}

/// Components of an irregular sea when a study does not say.
pub const DEFAULT_COMPONENTS: u32 = 64;

/// Study-wide model choices beyond the paper; the default is the paper's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelOptions {
    /// A regular wave, or an irregular sea from a spectrum.
    #[serde(default)]
    pub sea: WaveKind,
    /// Components of an irregular sea.
    #[serde(default = "default_components")]
    pub components: u32,
    /// How the actuator's torque follows from its rotors.
    #[serde(default)]
    pub actuator: ActuatorModel,
    /// Also run every sample with the stabilizer off, on the same wave record.
    #[serde(default)]
    pub compare_off: bool,
    /// How a sea with a spectrum is realised.
    #[serde(default, skip_serializing_if = "is_random_phase")]
    pub sea_model: SeaModel,
    /// States of a Markov sea's shaping filter.
    #[serde(default = "default_filter_order")]
    pub filter_order: u32,
}

fn default_components() -> u32 {
    DEFAULT_COMPONENTS
}

fn default_filter_order() -> u32 {
    DEFAULT_FILTER_ORDER
}

fn is_random_phase(m: &SeaModel) -> bool {
    *m == SeaModel::RandomPhase
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            sea: WaveKind::Regular,
            components: DEFAULT_COMPONENTS,
            actuator: ActuatorModel::Ideal,
            compare_off: false,
            sea_model: SeaModel::RandomPhase,
            filter_order: DEFAULT_FILTER_ORDER,
        }
    }
}

impl ModelOptions {
    /// Whether any choice is beyond the paper's model (an irregular sea, the mechanism
    /// torque, the stabilizer-off run): only the detailed kernel computes it.
    pub fn beyond_paper(&self) -> bool {
        self.sea != WaveKind::Regular || self.actuator != ActuatorModel::Ideal || self.compare_off
    }
}

impl SimSettings {
    /// Settings with the given step and duration and every default.
    pub fn new(dt: f64, duration: f64) -> Self {
        Self {
            dt,
            duration,
            settling: SettlingBand::default(),
            settling_dwell: 0.0,
            capsize_threshold: 1.0,
            capsize_threshold_negative: None,
            control: ControlMode::Continuous,
            model: ModelOptions::default(),
            hull: HullModel::default(),
            exposure: None,
            roll_period: None,
        }
    }

    /// Whether the settings use an option beyond the paper's model (the model options or
    /// the hull's): only the detailed kernel computes them.
    pub fn beyond_paper(&self) -> bool {
        self.model.beyond_paper() || !self.hull.is_paper()
    }

    /// Checks the settings and returns the number of RK4 steps of a run.
    pub fn validate(&self) -> Result<u64, ParamError> {
        check_above("dt", self.dt, 0.0, false)?;
        check_above("duration", self.duration, self.dt, false)?;
        let steps = (self.duration / self.dt).round();
        if ((steps * self.dt - self.duration) / self.duration).abs() > 1e-9 {
            return Err(ParamError::NotMultipleOfStep {
                name: "duration".into(),
                value: self.duration,
                dt: self.dt,
            });
        }
        if steps > 1e12 {
            return Err(ParamError::range(
                "duration",
                self.duration,
                format!(
                    "at most 1e12 steps per sample (duration / dt = {steps:e} with dt = {})",
                    crate::error::short(self.dt)
                ),
            ));
        }
        self.settling.validate()?;
        check_within("settling_dwell", self.settling_dwell, 0.0, self.duration)?;
        // At or beyond the angles of vanishing stability (where the ship capsizes
        // statically); a curve without one takes any positive threshold.
        let curve = &self.hull.curve;
        check_within(
            "capsize_threshold",
            self.capsize_threshold,
            curve.positive_vanishing().unwrap_or(f64::MIN_POSITIVE),
            1.0e6,
        )?;
        if let Some(neg) = self.capsize_threshold_negative {
            check_within(
                "capsize_threshold_negative",
                neg,
                -1.0e6,
                curve.negative_vanishing().unwrap_or(-f64::MIN_POSITIVE),
            )?;
        }
        self.control.hold_steps(self.dt)?;
        if self.model.sea.has_spectrum()
            && self.model.sea_model.has_components()
            && !(1..=MAX_COMPONENTS).contains(&self.model.components)
        {
            return Err(ParamError::range(
                "wave.components",
                f64::from(self.model.components),
                format!("1 to {MAX_COMPONENTS} spectral components"),
            ));
        }
        if self.model.sea_model == SeaModel::Markov
            && !FILTER_ORDERS.contains(&self.model.filter_order)
        {
            return Err(ParamError::range(
                "wave.filter_order",
                f64::from(self.model.filter_order),
                "a shaping filter of order 2, 4, 6 or 8 (the fitted tables; 8 is the default and the accurate one)",
            ));
        }
        if let Some(e) = &self.exposure {
            check_within("exposure.burn_in", e.burn_in, 0.0, self.duration - self.dt)?;
            let k = (e.burn_in / self.dt).round();
            if ((k * self.dt - e.burn_in) / self.duration).abs() > 1e-9 {
                return Err(ParamError::NotMultipleOfStep {
                    name: "exposure.burn_in".into(),
                    value: e.burn_in,
                    dt: self.dt,
                });
            }
            if e.n_levels > MAX_LEVELS {
                return Err(ParamError::range(
                    "exposure.levels",
                    e.n_levels as f64,
                    format!("at most {MAX_LEVELS} levels"),
                ));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, &a) in e.levels().iter().enumerate() {
                if !a.is_finite() || a <= last || a >= self.capsize_threshold {
                    return Err(ParamError::range(
                        format!("exposure.levels[{i}]"),
                        a,
                        format!(
                            "finite levels in increasing order, each below sim.capsize_threshold = {}",
                            self.capsize_threshold
                        ),
                    ));
                }
                last = a;
            }
            if let Some(h) = e.horizon {
                check_above("exposure.horizon", h, 0.0, false)?;
            }
        }
        if let Some(t) = self.roll_period {
            check_above("ship.roll_period", t, 0.0, false)?;
        }
        Ok(steps as u64)
    }

    /// RK4 steps of one run, duration / dt (assumes valid settings).
    pub fn run_steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }
}

/// Every parameter of one sample, fully resolved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleParams {
    /// The roll plant (14).
    pub plant: EscapePlant,
    /// The true wave.
    pub wave: RegularWave,
    /// The controller's estimate (F̂, Ω̂, φ̂) of the wave (equal to `wave` when exact).
    pub estimate: RegularWave,
    /// Gains of the controller (15).
    pub gains: Gains,
    /// The actuator (18)–(20).
    pub actuator: UnbalancedMassActuator,
    /// Initial state.
    pub initial: InitialState,
    /// Options beyond the paper, and the sample's identity for its random streams.
    #[serde(default)]
    pub extras: SampleExtras,
}

/// The per-sample options beyond the paper (the default is the paper's sample).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleExtras {
    /// The control law (the paper's (15) by default).
    #[serde(default)]
    pub law: Law,
    /// JONSWAP peak enhancement γ (irregular seas with `WaveKind::Jonswap` only).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Measurement noise and delay of a digital controller.
    #[serde(default)]
    pub measurement: Measurement,
    /// Rate limit, reversal time and phasing error of a real actuator.
    #[serde(default)]
    pub limits: ActuatorLimits,
    /// The hull's options: nonlinear damping, parametric modulation, wind, errors of
    /// the controller's curve.
    #[serde(default, skip_serializing_if = "HullParams::is_paper")]
    pub hull: HullParams,
    /// Keys of the sample's random streams (irregular-sea phases, measurement noise).
    #[serde(default)]
    pub key: SampleKey,
    /// Two-sided spectral density S0 of a white-noise moment (white-noise seas only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub s0: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn default_gamma() -> f64 {
    JONSWAP_GAMMA
}

impl Default for SampleExtras {
    fn default() -> Self {
        Self {
            law: Law::Paper,
            gamma: JONSWAP_GAMMA,
            measurement: Measurement::default(),
            limits: ActuatorLimits::default(),
            hull: HullParams::default(),
            key: SampleKey::default(),
            s0: 0.0,
        }
    }
}

/// The identity of a sample for its random streams: (seed, cell, sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleKey {
    /// The study's seed.
    pub seed: u64,
    /// The cell.
    pub cell: u64,
    /// The sample within the cell.
    pub sample: u32,
}

impl SampleKey {
    /// The sample's stream for `purpose`.
    pub fn stream(&self, purpose: Purpose) -> Stream {
        Stream::new(self.seed, self.cell, self.sample, purpose)
    }
}

impl SampleParams {
    /// One of the paper's cases: damping β, wave (F, Ω), m = 15 kg, |A| = 3 m, B = 1 m, with
    /// our choices for what the paper leaves open: k1 = 2, k2 = 3 (ζ ≈ 0.6–0.9), α(0) = 0.3,
    /// α'(0) = 0, ω_max = 10 rad/s (torque up to 9000 plant units: never saturated here).
    pub fn paper_case(beta: f64, omega: f64, amplitude: f64) -> Self {
        let wave = RegularWave {
            amplitude,
            omega,
            phase: 0.0,
            ramp_time: 0.0,
        };
        Self {
            plant: EscapePlant { beta },
            wave,
            estimate: wave,
            gains: Gains { k1: 2.0, k2: 3.0 },
            actuator: UnbalancedMassActuator::paper(10.0),
            initial: InitialState {
                alpha: 0.3,
                rate: 0.0,
            },
            extras: SampleExtras::default(),
        }
    }

    /// Checks every parameter; gains that violate (17) pass only with `allow_unstable`.
    pub fn validate(&self, allow_unstable: bool) -> Result<(), ParamError> {
        self.plant.validate()?;
        self.wave.validate("wave")?;
        self.estimate.validate("estimate")?;
        self.gains.validate(self.plant.beta, allow_unstable)?;
        self.actuator.validate()?;
        self.initial.validate()?;
        check_within("wave.gamma", self.extras.gamma, 1.0, 20.0)?;
        check_above("wave.s0", self.extras.s0, 0.0, true)?;
        self.extras.measurement.validate()?;
        self.extras.limits.validate()?;
        self.extras.hull.validate()
    }

    /// Whether the sample uses none of the per-sample options beyond the paper.
    pub(crate) fn has_paper_options(&self) -> bool {
        let e = &self.extras;
        e.law == Law::Paper
            && e.measurement.is_perfect()
            && e.limits.is_ideal()
            && e.hull.is_paper()
            && e.s0 == 0.0
    }

    /// The sea state of an irregular sample under `sim` (None for a regular wave):
    /// `wave.amplitude` is its significant amplitude, `wave.omega` its peak frequency.
    pub fn sea_state(&self, sim: &SimSettings) -> Option<SeaState> {
        let spectrum = match sim.model.sea {
            WaveKind::Regular | WaveKind::WhiteNoise => return None,
            WaveKind::PiersonMoskowitz => Spectrum::PiersonMoskowitz,
            WaveKind::Jonswap => Spectrum::Jonswap {
                gamma: self.extras.gamma,
            },
        };
        Some(SeaState {
            spectrum,
            significant_amplitude: self.wave.amplitude,
            peak_omega: self.wave.omega,
            components: sim.model.components,
            ramp_time: self.wave.ramp_time,
        })
    }

    /// The components of the sample's wave record: the regular wave itself, or the
    /// irregular sea's components drawn from the sample's stream.
    ///
    /// A Markov sea and white noise have no components: their record is empty.
    pub fn wave_record(&self, sim: &SimSettings) -> Vec<RegularWave> {
        if sim.model.sea == WaveKind::WhiteNoise {
            return Vec::new();
        }
        match (self.sea_state(sim), sim.model.sea_model) {
            (None, _) => vec![self.wave],
            (Some(_), SeaModel::Markov) => Vec::new(),
            (Some(sea), SeaModel::RandomAmplitude) => {
                realize_for(&sea, &self.extras.key, &bin_variances(&sea))
            }
            (Some(sea), SeaModel::RandomPhase) => {
                sea.realize(&self.extras.key.stream(Purpose::SeaPhases))
            }
        }
    }
}
