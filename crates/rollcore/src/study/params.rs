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
use crate::model::plant::INITIAL_LIMIT;
use crate::model::sea::JONSWAP_GAMMA;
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
    /// The study must give it (the file's schema requires the key).
    Required,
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
        read: |s| Some(&s.plant.beta), write: |p, v| p.plant.beta = v,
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
