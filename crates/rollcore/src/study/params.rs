//! The table of study parameters: every quantity a study may fix, put on a grid axis or
//! draw per sample, defined once.
//!
//! Each entry gives the parameter's dotted key (its TOML key and CSV column), its domain,
//! its default, how it is read from the study file and written into a sample's
//! [`SampleParams`], whether it is an option beyond the paper, its `rollpy.run_batch`
//! argument, and its label, unit and doc line. Validation, the grid and sample plumbing,
//! rollpy's batch inputs, the report's labels and the README's parameter table all come
//! from [`PARAMS`]; its order is the canonical order of grid axes and drawn dimensions.

use crate::model::controller::{Gains, Law};
use crate::model::hull::DAVENPORT_KAPPA;
use crate::model::plant::INITIAL_LIMIT;
use crate::model::sea::JONSWAP_GAMMA;
use crate::model::ship::ShipScales;
use crate::sample::{SampleExtras, SampleKey, SampleParams};
use crate::study::spec::{Param, StudySpec};

/// The values a parameter may take: `lo` (inclusive or not) up to `hi`, all finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Lower bound.
    pub lo: f64,
    /// Whether `lo` itself is allowed.
    pub lo_inclusive: bool,
    /// Upper bound (inclusive).
    pub hi: f64,
}

impl Domain {
    /// Any finite number.
    pub const ANY: Domain = Domain::new(f64::NEG_INFINITY, true, f64::INFINITY);
    /// Zero or more.
    pub const NONNEG: Domain = Domain::new(0.0, true, f64::INFINITY);
    /// More than zero.
    pub const POSITIVE: Domain = Domain::new(0.0, false, f64::INFINITY);
    /// A relative error: −1 (the quantity estimated as 0) or more.
    pub const RELATIVE_ERROR: Domain = Domain::new(-1.0, true, f64::INFINITY);
    /// An initial state component.
    pub const INITIAL: Domain = Domain::new(-INITIAL_LIMIT, true, INITIAL_LIMIT);

    const fn new(lo: f64, lo_inclusive: bool, hi: f64) -> Self {
        Self {
            lo,
            lo_inclusive,
            hi,
        }
    }

    /// Whether `x` is in the domain.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_inclusive {
                x >= self.lo
            } else {
                x > self.lo
            })
            && x <= self.hi
    }

    /// The domain in words, as an error message's "expected".
    pub fn describe(&self) -> String {
        let l = if self.lo_inclusive { ">=" } else { ">" };
        match (self.lo.is_finite(), self.hi.is_finite()) {
            (true, true) => format!("a number in [{}, {}]", self.lo, self.hi),
            (true, false) => format!("a finite number {l} {}", self.lo),
            _ => "a finite number".to_string(),
        }
    }
}

/// What a parameter is when the study does not give it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamDefault {
    /// The study must give it (or its SI twin).
    Required,
    /// An SI twin of another parameter: absent unless given, and then it sets that
    /// parameter (converted to plant units with the ship's scales).
    Twin {
        /// The plant-units parameter it sets.
        of: ParamId,
        /// Its conversion.
        scale: Scale,
    },
    /// This value.
    Value(f64),
    /// The controller's estimate of a true parameter: the true value, corrected by an
    /// error parameter (x̂ = x (1 + e) when `relative`, x̂ = x + e otherwise); exact
    /// knowledge when the error is 0.
    Estimate {
        /// The true parameter.
        truth: ParamId,
        /// Its estimate's error.
        error: ParamId,
        /// A relative (else absolute) error.
        relative: bool,
    },
}

/// The conversion of an SI twin to plant units, with a ship's [`ShipScales`]: the plant
/// value is the SI value times [`Scale::factor`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Degrees to α: π/180 / φ_v.
    Degrees,
    /// Degrees per second to α': π/180 / (φ_v ω0).
    DegreesPerSecond,
    /// Seconds to plant time: ω0.
    Seconds,
    /// rad/s to a frequency ratio: 1/ω0.
    RadPerSecond,
    /// A heeling lever in metres to plant units: 1 / (GM φ_v).
    Lever,
    /// A damping ratio ζ to β: 2.
    Zeta,
    /// IMO's decrement coefficient N (1/deg) to β2: (3/4) (180/π) φ_v.
    ImoN,
    /// B1 (N·m·s/rad) to β: 1 / (I ω0).
    B1,
    /// B2 (N·m·s²/rad²) to β2: φ_v / I.
    B2,
    /// B3 (N·m·s³/rad³) to β3: φ_v² ω0 / I.
    B3,
}

impl Scale {
    /// The factor from the SI value to the plant value for a ship of scales `s`.
    pub fn factor(self, s: &ShipScales) -> f64 {
        let (phi, w, i) = (s.angle_unit_rad(), s.omega0_rad_s, s.roll_inertia_kgm2);
        match self {
            Scale::Degrees => std::f64::consts::PI / 180.0 / phi,
            Scale::DegreesPerSecond => std::f64::consts::PI / 180.0 / (phi * w),
            Scale::Seconds => w,
            Scale::RadPerSecond => 1.0 / w,
            Scale::Lever => 1.0 / (s.gm_m * phi),
            Scale::Zeta => 2.0,
            Scale::ImoN => 0.75 * (180.0 / std::f64::consts::PI) * phi,
            Scale::B1 => 1.0 / (i * w),
            Scale::B2 => phi / i,
            Scale::B3 => phi * phi * w / i,
        }
    }
}

/// One study parameter (see the module documentation).
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    /// Its identity.
    pub id: ParamId,
    /// Dotted key: the TOML key and the CSV column, e.g. `wave.omega`.
    pub key: &'static str,
    /// Allowed values.
    pub domain: Domain,
    /// Value when absent.
    pub default: ParamDefault,
    /// An option beyond the paper: a study that sets it to anything but its default runs
    /// on the detailed kernel.
    pub beyond_paper: bool,
    /// Its argument of `rollpy.run_batch`, when it is one.
    pub batch_arg: Option<&'static str>,
    /// Short label for plots and tables.
    pub label: &'static str,
    /// Unit ("" for none).
    pub unit: &'static str,
    /// One line of documentation.
    pub doc: &'static str,
    /// The value as written in a study file, if given.
    pub read: fn(&StudySpec) -> Option<&Param>,
    /// Writes the value into a sample's parameters.
    pub write: fn(&mut SampleParams, f64),
}

impl ParamDef {
    /// The default as the README's tables show it.
    pub fn default_text(&self) -> String {
        match self.default {
            ParamDefault::Required => "—".to_string(),
            ParamDefault::Value(v) if v == f64::INFINITY => "none".to_string(),
            ParamDefault::Value(v) => format!("{v}"),
            ParamDefault::Estimate { truth, error, .. } => {
                format!("`{}`, corrected by `{}`", truth.key(), error.key())
            }
            ParamDefault::Twin { of, .. } => format!("absent (sets `{}`)", of.key()),
        }
    }
}

macro_rules! param_table {
    ($(
        $id:ident {
            key: $key:literal,
            domain: $domain:expr,
            default: $default:expr,
            beyond_paper: $beyond:expr,
            batch: $batch:expr,
            label: $label:literal,
            unit: $unit:literal,
            read: |$s:ident| $read:expr,
            write: |$p:ident, $v:ident| $write:expr,
            doc: $doc:literal $(,)?
        }
    )*) => {
        /// A study parameter, by name; `PARAMS[id as usize]` is its definition.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(usize)]
        pub enum ParamId {
            $(
                #[doc = $doc]
                $id,
            )*
        }

        /// Every study parameter, in canonical order (see the module documentation).
        pub const PARAMS: &[ParamDef] = &[$(
            ParamDef {
                id: ParamId::$id,
                key: $key,
                domain: $domain,
                default: $default,
                beyond_paper: $beyond,
                batch_arg: $batch,
                label: $label,
                unit: $unit,
                doc: $doc,
                read: |$s| $read,
                write: |$p, $v| $write,
            },
        )*];
    };
}

param_table! {
    Beta {
        key: "plant.beta", domain: Domain::ANY, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("beta"), label: "damping β", unit: "",
        read: |s| s.plant.beta.as_ref(), write: |p, v| p.plant.beta = v,
        doc: "Damping β of (14).",
    }
    Amplitude {
        key: "wave.amplitude", domain: Domain::NONNEG, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("amplitude"), label: "wave moment F", unit: "plant units",
        read: |s| s.wave.amplitude.as_ref(), write: |p, v| p.wave.amplitude = v,
        doc: "Wave moment amplitude F (in an irregular sea the significant amplitude 2 √m0).",
    }
    Omega {
        key: "wave.omega", domain: Domain::NONNEG, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("omega"), label: "wave frequency Ω", unit: "× ω0",
        read: |s| s.wave.omega.as_ref(), write: |p, v| p.wave.omega = v,
        doc: "Wave frequency Ω over the natural roll frequency (in an irregular sea the peak frequency).",
    }
    Phase {
        key: "wave.phase", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: Some("phase"), label: "wave start phase φ0", unit: "rad",
        read: |s| Some(&s.wave.phase), write: |p, v| p.wave.phase = v,
        doc: "Start phase φ0 of the wave, F sin(Ω t + φ0).",
    }
    RampTime {
        key: "wave.ramp_time", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: Some("ramp_time"), label: "wave ramp-in time", unit: "1/ω0",
        read: |s| Some(&s.wave.ramp_time),
        write: |p, v| {
            p.wave.ramp_time = v;
            p.estimate.ramp_time = v;
        },
        doc: "Time over which the wave (and the controller's estimate of it) ramps in smoothly from 0.",
    }
    EstAmplitude {
        key: "estimate.amplitude", domain: Domain::NONNEG,
        default: ParamDefault::Estimate { truth: ParamId::Amplitude, error: ParamId::EstAmplitudeError, relative: true },
        beyond_paper: false, batch: Some("estimate_amplitude"), label: "estimated wave moment F̂", unit: "plant units",
        read: |s| s.estimate.amplitude.as_ref(), write: |p, v| p.estimate.amplitude = v,
        doc: "The controller's estimate F̂ of the wave moment.",
    }
    EstOmega {
        key: "estimate.omega", domain: Domain::NONNEG,
        default: ParamDefault::Estimate { truth: ParamId::Omega, error: ParamId::EstOmegaError, relative: true },
        beyond_paper: false, batch: Some("estimate_omega"), label: "estimated wave frequency Ω̂", unit: "× ω0",
        read: |s| s.estimate.omega.as_ref(), write: |p, v| p.estimate.omega = v,
        doc: "The controller's estimate Ω̂ of the wave frequency.",
    }
    EstPhase {
        key: "estimate.phase", domain: Domain::ANY,
        default: ParamDefault::Estimate { truth: ParamId::Phase, error: ParamId::EstPhaseError, relative: false },
        beyond_paper: false, batch: Some("estimate_phase"), label: "estimated wave phase φ̂", unit: "rad",
        read: |s| s.estimate.phase.as_ref(), write: |p, v| p.estimate.phase = v,
        doc: "The controller's estimate φ̂ of the wave's phase.",
    }
    Mass {
        key: "actuator.mass", domain: Domain::POSITIVE, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("mass"), label: "rotor mass m", unit: "kg",
        read: |s| Some(&s.actuator.mass), write: |p, v| p.actuator.mass = v,
        doc: "Mass m of each unbalanced rotor.",
    }
    Arm {
        key: "actuator.arm", domain: Domain::POSITIVE, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("arm"), label: "arm |A|", unit: "m",
        read: |s| Some(&s.actuator.arm), write: |p, v| p.actuator.arm = v,
        doc: "Distance |A| of the rotor pairs from the roll axis.",
    }
    Eccentricity {
        key: "actuator.eccentricity", domain: Domain::POSITIVE, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("eccentricity"), label: "eccentricity B", unit: "m",
        read: |s| Some(&s.actuator.eccentricity), write: |p, v| p.actuator.eccentricity = v,
        doc: "Eccentricity B of each rotor's mass.",
    }
    OmegaMax {
        key: "actuator.omega_max", domain: Domain::POSITIVE, default: ParamDefault::Required,
        beyond_paper: false, batch: Some("omega_max"), label: "motor top speed ω_max", unit: "rad/s",
        read: |s| Some(&s.actuator.omega_max), write: |p, v| p.actuator.omega_max = v,
        doc: "Top rotor speed ω_max: the torque saturates at 2 m |A| B ω_max².",
    }
    TorqueScale {
        key: "actuator.torque_scale", domain: Domain::POSITIVE, default: ParamDefault::Value(1.0),
        beyond_paper: false, batch: Some("torque_scale"), label: "torque scale", unit: "N·m per plant unit",
        read: |s| Some(&s.actuator.torque_scale), write: |p, v| p.actuator.torque_scale = v,
        doc: "N·m per plant unit of torque (the paper silently uses 1).",
    }
    Alpha0 {
        key: "initial.alpha", domain: Domain::INITIAL, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: Some("alpha0"), label: "initial roll α(0)", unit: "φv",
        read: |s| Some(&s.initial.alpha), write: |p, v| p.initial.alpha = v,
        doc: "Initial roll angle α(0).",
    }
    Rate0 {
        key: "initial.rate", domain: Domain::INITIAL, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: Some("rate0"), label: "initial roll rate α'(0)", unit: "φv·ω0",
        read: |s| Some(&s.initial.rate), write: |p, v| p.initial.rate = v,
        doc: "Initial roll rate α'(0).",
    }
    Gamma {
        key: "wave.gamma", domain: Domain::new(1.0, true, 20.0), default: ParamDefault::Value(JONSWAP_GAMMA),
        beyond_paper: false, batch: None, label: "JONSWAP peak enhancement γ", unit: "",
        read: |s| s.wave.gamma.as_ref(), write: |p, v| p.extras.gamma = v,
        doc: "JONSWAP peak enhancement γ (γ = 1 is Pierson–Moskowitz).",
    }
    NoiseAlpha {
        key: "controller.noise_alpha", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "noise on measured α", unit: "φv",
        read: |s| Some(&s.controller.noise_alpha), write: |p, v| p.extras.measurement.noise_alpha = v,
        doc: "Standard deviation of the Gaussian noise on each measured α (needs sim.control_period).",
    }
    NoiseRate {
        key: "controller.noise_rate", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "noise on measured α'", unit: "φv·ω0",
        read: |s| Some(&s.controller.noise_rate), write: |p, v| p.extras.measurement.noise_rate = v,
        doc: "Standard deviation of the Gaussian noise on each measured α' (needs sim.control_period).",
    }
    Delay {
        key: "controller.delay", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "controller delay", unit: "1/ω0",
        read: |s| Some(&s.controller.delay), write: |p, v| p.extras.measurement.delay = v,
        doc: "Delay from measurement to actuator, a whole number of steps (needs sim.control_period).",
    }
    RateLimit {
        key: "actuator.rate_limit", domain: Domain::POSITIVE, default: ParamDefault::Value(f64::INFINITY),
        beyond_paper: true, batch: None, label: "rotor acceleration limit", unit: "rad/s²",
        read: |s| s.actuator.rate_limit.as_ref(), write: |p, v| p.extras.limits.rate_limit = v,
        doc: "Largest rotor acceleration |ω'|.",
    }
    ReversalTime {
        key: "actuator.reversal_time", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "reversal time of A", unit: "1/ω0",
        read: |s| Some(&s.actuator.reversal_time), write: |p, v| p.extras.limits.reversal_time = v,
        doc: "Time for A to move from +|A| to −|A| when the command changes sign.",
    }
    PhaseError {
        key: "actuator.phase_error", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "rotor phasing error δ", unit: "rad",
        read: |s| Some(&s.actuator.phase_error), write: |p, v| p.extras.limits.phase_error = v,
        doc: "Phasing error δ of rotor pair 3–4 from the paper's 90° (actuator.model = \"mechanism\" only).",
    }
    EstAmplitudeError {
        key: "estimate.amplitude_error", domain: Domain::RELATIVE_ERROR, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: None, label: "relative error of F̂", unit: "",
        read: |s| s.estimate.amplitude_error.as_ref(), write: |_p, _v| {},
        doc: "Relative error e of the estimate F̂ = F (1 + e), when estimate.amplitude is absent.",
    }
    EstOmegaError {
        key: "estimate.omega_error", domain: Domain::RELATIVE_ERROR, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: None, label: "relative error of Ω̂", unit: "",
        read: |s| s.estimate.omega_error.as_ref(), write: |_p, _v| {},
        doc: "Relative error e of the estimate Ω̂ = Ω (1 + e), when estimate.omega is absent.",
    }
    EstPhaseError {
        key: "estimate.phase_error", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: false, batch: None, label: "error of φ̂", unit: "rad",
        read: |s| s.estimate.phase_error.as_ref(), write: |_p, _v| {},
        doc: "Error e of the estimate φ̂ = φ0 + e, when estimate.phase is absent.",
    }
    S0 {
        key: "wave.s0", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "white-noise level S0", unit: "plant units² · 1/ω0",
        read: |s| s.wave.s0.as_ref(), write: |p, v| p.extras.s0 = v,
        doc: "Two-sided spectral density S0 of a white-noise moment, E[ξ(t) ξ(s)] = 2π S0 δ(t − s) (wave.spectrum = \"white_noise\").",
    }
    Beta2 {
        key: "plant.beta2", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "quadratic damping β2", unit: "",
        read: |s| s.plant.beta2.as_ref(), write: |p, v| p.extras.hull.beta2 = v,
        doc: "Quadratic damping β2 of the term β2 |α'| α'.",
    }
    Beta3 {
        key: "plant.beta3", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "cubic damping β3", unit: "",
        read: |s| s.plant.beta3.as_ref(), write: |p, v| p.extras.hull.beta3 = v,
        doc: "Cubic damping β3 of the term β3 α'³.",
    }
    GmAmplitude {
        key: "parametric.gm_amplitude_ratio", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "GM modulation h = GMa/GM0", unit: "",
        read: |s| s.parametric.as_ref().map(|p| &p.gm_amplitude_ratio),
        write: |p, v| p.extras.hull.gm_amplitude_ratio = v,
        doc: "Parametric modulation h = GMa / GM0 of the restoring moment, (1 + h e(τ) cos(Ωe τ + ψ)) r(α).",
    }
    EncounterOmega {
        key: "parametric.encounter_omega", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "encounter frequency Ωe", unit: "× ω0",
        read: |s| s.parametric.as_ref().and_then(|p| p.encounter_omega.as_ref()),
        write: |p, v| p.extras.hull.encounter_omega = v,
        doc: "Encounter frequency Ωe of the modulation over the natural roll frequency (parametric roll near Ωe = 2).",
    }
    ParametricPhase {
        key: "parametric.phase", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "modulation phase ψ", unit: "rad",
        read: |s| s.parametric.as_ref().map(|p| &p.phase),
        write: |p, v| p.extras.hull.parametric_phase = v,
        doc: "Phase ψ of the modulation.",
    }
    WindLever {
        key: "wind.lever", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "steady wind lever λ1", unit: "plant units",
        read: |s| s.wind.as_ref().and_then(|w| w.lever.as_ref()),
        write: |p, v| p.extras.hull.wind_lever = v,
        doc: "Steady wind heeling lever λ1 = l_w1 / (GM φv), a moment independent of the angle.",
    }
    GustLever {
        key: "wind.gust_lever", domain: Domain::ANY, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "gust lever λ2", unit: "plant units",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_lever.as_ref()),
        write: |p, v| p.extras.hull.gust_lever = v,
        doc: "The lever λ2 a step gust brings (wind.gust = \"step\").",
    }
    GustTime {
        key: "wind.gust_time", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "gust start", unit: "1/ω0",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_time.as_ref()),
        write: |p, v| p.extras.hull.gust_time = v,
        doc: "When the step gust starts.",
    }
    GustRise {
        key: "wind.gust_rise", domain: Domain::NONNEG, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "gust rise time", unit: "1/ω0",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_rise.as_ref()),
        write: |p, v| p.extras.hull.gust_rise = v,
        doc: "Rise time of the step gust (smoothstep; 0 is a step).",
    }
    WindSpeed {
        key: "wind.mean_speed", domain: Domain::POSITIVE, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "mean wind speed Ū", unit: "m/s",
        read: |s| s.wind.as_ref().and_then(|w| w.mean_speed.as_ref()),
        write: |p, v| p.extras.hull.wind_speed = v,
        doc: "Mean wind speed Ū of a Davenport gust (wind.gust = \"davenport\"): λ = λ1 (U/Ū)².",
    }
    WindKappa {
        key: "wind.kappa", domain: Domain::NONNEG, default: ParamDefault::Value(DAVENPORT_KAPPA),
        beyond_paper: true, batch: None, label: "surface drag coefficient κ", unit: "",
        read: |s| s.wind.as_ref().and_then(|w| w.kappa.as_ref()),
        write: |p, v| p.extras.hull.wind_kappa = v,
        doc: "Surface drag coefficient κ of the Davenport spectrum.",
    }
    GmError {
        key: "estimate.gm_error", domain: Domain::RELATIVE_ERROR, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "relative GM error of r̂", unit: "",
        read: |s| s.estimate.gm_error.as_ref(), write: |p, v| p.extras.hull.gm_error = v,
        doc: "Relative GM error e of the controller's curve, r̂ = r + e sin(φv α)/φv (a KG error; needs `[ship]`).",
    }
    GzScaleError {
        key: "estimate.gz_scale_error", domain: Domain::RELATIVE_ERROR, default: ParamDefault::Value(0.0),
        beyond_paper: true, batch: None, label: "relative scale error of r̂", unit: "",
        read: |s| s.estimate.gz_scale_error.as_ref(), write: |p, v| p.extras.hull.gz_scale_error = v,
        doc: "Relative scale error e of the controller's curve, r̂ = (1 + e) r.",
    }
    Alpha0Deg {
        key: "initial.alpha_deg", domain: Domain::new(-180.0, false, 180.0),
        default: ParamDefault::Twin { of: ParamId::Alpha0, scale: Scale::Degrees },
        beyond_paper: false, batch: None, label: "initial roll φ(0)", unit: "°",
        read: |s| s.initial.alpha_deg.as_ref(), write: |_p, _v| {},
        doc: "Initial roll angle in degrees (with `[ship]`).",
    }
    Rate0DegS {
        key: "initial.rate_deg_s", domain: Domain::INITIAL,
        default: ParamDefault::Twin { of: ParamId::Rate0, scale: Scale::DegreesPerSecond },
        beyond_paper: false, batch: None, label: "initial roll rate φ'(0)", unit: "°/s",
        read: |s| s.initial.rate_deg_s.as_ref(), write: |_p, _v| {},
        doc: "Initial roll rate in degrees per second (with `[ship]`).",
    }
    WindLeverM {
        key: "wind.lever_m", domain: Domain::ANY,
        default: ParamDefault::Twin { of: ParamId::WindLever, scale: Scale::Lever },
        beyond_paper: false, batch: None, label: "steady wind lever l_w1", unit: "m",
        read: |s| s.wind.as_ref().and_then(|w| w.lever_m.as_ref()), write: |_p, _v| {},
        doc: "Steady wind heeling lever l_w1 in metres (with `[ship]`).",
    }
    GustLeverM {
        key: "wind.gust_lever_m", domain: Domain::ANY,
        default: ParamDefault::Twin { of: ParamId::GustLever, scale: Scale::Lever },
        beyond_paper: false, batch: None, label: "gust lever l_w2", unit: "m",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_lever_m.as_ref()), write: |_p, _v| {},
        doc: "Step gust lever l_w2 in metres (with `[ship]`).",
    }
    GustTimeS {
        key: "wind.gust_time_s", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::GustTime, scale: Scale::Seconds },
        beyond_paper: false, batch: None, label: "gust start", unit: "s",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_time_s.as_ref()), write: |_p, _v| {},
        doc: "When the step gust starts, in seconds (with `[ship]`).",
    }
    GustRiseS {
        key: "wind.gust_rise_s", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::GustRise, scale: Scale::Seconds },
        beyond_paper: false, batch: None, label: "gust rise time", unit: "s",
        read: |s| s.wind.as_ref().and_then(|w| w.gust_rise_s.as_ref()), write: |_p, _v| {},
        doc: "Rise time of the step gust in seconds (with `[ship]`).",
    }
    EncounterOmegaRadS {
        key: "parametric.encounter_omega_rad_s", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::EncounterOmega, scale: Scale::RadPerSecond },
        beyond_paper: false, batch: None, label: "encounter frequency ωe", unit: "rad/s",
        read: |s| s.parametric.as_ref().and_then(|p| p.encounter_omega_rad_s.as_ref()),
        write: |_p, _v| {},
        doc: "Encounter frequency ωe in rad/s (with `[ship]`).",
    }
    ShipZeta {
        key: "ship.damping_zeta", domain: Domain::ANY,
        default: ParamDefault::Twin { of: ParamId::Beta, scale: Scale::Zeta },
        beyond_paper: false, batch: None, label: "linear damping ratio ζ", unit: "",
        read: |s| s.ship.as_ref().and_then(|h| h.damping_zeta.as_ref()), write: |_p, _v| {},
        doc: "Linear damping as a fraction of critical, ζ: β = 2ζ.",
    }
    ShipB1 {
        key: "ship.damping_b1", domain: Domain::ANY,
        default: ParamDefault::Twin { of: ParamId::Beta, scale: Scale::B1 },
        beyond_paper: false, batch: None, label: "linear damping B1", unit: "N·m·s/rad",
        read: |s| s.ship.as_ref().and_then(|h| h.damping_b1.as_ref()), write: |_p, _v| {},
        doc: "Linear damping B1: β = B1 / ((I44 + A44) ω0).",
    }
    ShipN {
        key: "ship.damping_n", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::Beta2, scale: Scale::ImoN },
        beyond_paper: false, batch: None, label: "roll decrement coefficient N", unit: "1/°",
        read: |s| s.ship.as_ref().and_then(|h| h.damping_n.as_ref()), write: |_p, _v| {},
        doc: "IMO's roll-decrement coefficient N (δφ = N φm² per half cycle, in degrees): β2 = (3/4) N (180/π) φv.",
    }
    ShipB2 {
        key: "ship.damping_b2", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::Beta2, scale: Scale::B2 },
        beyond_paper: false, batch: None, label: "quadratic damping B2", unit: "N·m·s²/rad²",
        read: |s| s.ship.as_ref().and_then(|h| h.damping_b2.as_ref()), write: |_p, _v| {},
        doc: "Quadratic damping B2: β2 = B2 φv / (I44 + A44).",
    }
    ShipB3 {
        key: "ship.damping_b3", domain: Domain::NONNEG,
        default: ParamDefault::Twin { of: ParamId::Beta3, scale: Scale::B3 },
        beyond_paper: false, batch: None, label: "cubic damping B3", unit: "N·m·s³/rad³",
        read: |s| s.ship.as_ref().and_then(|h| h.damping_b3.as_ref()), write: |_p, _v| {},
        doc: "Cubic damping B3: β3 = B3 φv² ω0 / (I44 + A44).",
    }
}

/// Number of study parameters.
pub const N_PARAMS: usize = PARAMS.len();

impl ParamId {
    /// Its definition.
    pub fn def(self) -> &'static ParamDef {
        &PARAMS[self as usize]
    }

    /// Its dotted key.
    pub fn key(self) -> &'static str {
        self.def().key
    }

    /// The SI twins that set this parameter (in [`PARAMS`] order).
    pub fn twins(self) -> impl Iterator<Item = (&'static ParamDef, Scale)> {
        PARAMS.iter().filter_map(move |p| match p.default {
            ParamDefault::Twin { of, scale } if of == self => Some((p, scale)),
            _ => None,
        })
    }
}

/// A sample's parameters from one value per study parameter (in [`PARAMS`] order, every
/// estimate already resolved), its gains, its law and its stream key.
pub fn sample_params(
    values: &[f64; N_PARAMS],
    gains: Gains,
    law: Law,
    key: SampleKey,
) -> SampleParams {
    // Every physical field is then written from the table.
    let mut p = SampleParams::paper_case(0.0, 0.0, 0.0);
    p.gains = gains;
    p.extras = SampleExtras {
        law,
        key,
        ..SampleExtras::default()
    };
    for (def, &x) in PARAMS.iter().zip(values) {
        (def.write)(&mut p, x);
    }
    p
}

/// The definition of the parameter with dotted key `key`.
pub fn find(key: &str) -> Option<&'static ParamDef> {
    PARAMS.iter().find(|p| p.key == key)
}

/// The parameters as a Markdown table (key, meaning, unit, default, values): the
/// README's.
pub fn markdown_table() -> String {
    let cell = |s: &str| s.replace('|', "\\|");
    let mut out =
        String::from("| key | meaning | unit | default | values |\n|---|---|---|---|---|\n");
    for p in PARAMS {
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            p.key,
            cell(p.doc.trim_end_matches('.')),
            cell(p.unit),
            p.default_text(),
            p.domain.describe()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_entry_sits_at_its_own_index_and_keys_are_unique() {
        for (i, p) in PARAMS.iter().enumerate() {
            assert_eq!(p.id as usize, i, "{}", p.key);
            assert_eq!(
                PARAMS.iter().filter(|q| q.key == p.key).count(),
                1,
                "{}",
                p.key
            );
            assert_eq!(find(p.key).map(|q| q.id), Some(p.id));
        }
    }

    #[test]
    fn estimates_follow_their_truth_and_errors_in_canonical_order() {
        // A sample's values are resolved in order; an estimate reads its truth and error
        // after both are known, so only the truth must precede it.
        for p in PARAMS {
            if let ParamDefault::Estimate { truth, error, .. } = p.default {
                assert!((truth as usize) < (p.id as usize), "{}", p.key);
                assert!(
                    matches!(error.def().default, ParamDefault::Value(0.0)),
                    "{}",
                    p.key
                );
            }
        }
    }
}
