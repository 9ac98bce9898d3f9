//! The study file's schema, as the user writes it: every section of the TOML, and
//! [`Param`], a value that is fixed, a grid axis or a distribution drawn per sample.
//!
//! These types only read and write the file; [`super::Study::new`] validates them.

use std::fmt;

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};

use crate::dist::Distribution;
use crate::model::actuator_dynamics::ActuatorModel;
use crate::model::controller::Law;
use crate::model::hull::Modulation;
use crate::model::sea::{SeaModel, Spectrum};
use crate::model::wave::WaveKind;

/// One parameter of the study: fixed, a grid axis, or a per-sample distribution.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Param {
    /// The same value everywhere.
    Fixed(f64),
    /// A grid axis given as its values.
    List(Vec<f64>),
    /// A grid axis of `steps` evenly spaced values from `from` to `to`.
    Range {
        /// First value.
        from: f64,
        /// Last value.
        to: f64,
        /// Number of values (≥ 1).
        steps: u64,
    },
    /// Drawn per Monte Carlo sample.
    Dist(Distribution),
}

impl Param {
    /// The grid values of an axis (None for fixed values and distributions).
    ///
    /// A range's values are the f64s nearest the exact values from + i (to − from) /
    /// (steps − 1) of the decimals `from` and `to` as written (their shortest round-trip
    /// forms): `{ from = 0.6, to = 1.2, steps = 7 }` gives exactly 0.6, 0.7, ..., 1.2, as
    /// if each had been typed. Bounds too long for exact integer arithmetic fall back to
    /// the floating-point formula.
    pub fn axis_values(&self) -> Option<Vec<f64>> {
        match *self {
            Param::List(ref v) => Some(v.clone()),
            Param::Range { from, to, steps } => Some(
                (0..steps)
                    .map(|i| {
                        if steps == 1 {
                            from
                        } else if i == steps - 1 {
                            // Exactly `to`: the formula can overshoot it by an ulp.
                            to
                        } else {
                            decimal_point(from, to, i, steps - 1).unwrap_or_else(|| {
                                from + (to - from) * (i as f64 / (steps - 1) as f64)
                            })
                        }
                    })
                    .collect(),
            ),
            _ => None,
        }
    }

    /// Smallest and largest value the parameter can take.
    pub(crate) fn bounds(&self) -> (f64, f64) {
        match self {
            Param::Fixed(v) => (*v, *v),
            Param::Dist(d) => d.range(),
            _ => {
                let v = self.axis_values().unwrap_or_default();
                v.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                        (lo.min(x), hi.max(x))
                    })
            }
        }
    }
}

/// `x` as an integer mantissa m and a number of decimals k, x = m / 10^k, from its
/// shortest round-trip decimal form; None when that does not fit.
fn decimal_parts(x: f64) -> Option<(i128, u32)> {
    if !x.is_finite() {
        return None;
    }
    let text = format!("{x}");
    let (negative, digits) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text.as_str()),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    if int.len() + frac.len() > 36 {
        return None;
    }
    let m: i128 = format!("{int}{frac}").parse().ok()?;
    Some((if negative { -m } else { m }, frac.len() as u32))
}

/// The f64 nearest from + i (to − from) / d for the decimals of `from` and `to`, computed
/// exactly in integers: the rational (A d + i (B − A)) / (d 10^K) written out to 40
/// significant digits (exact when it is a finite decimal) and parsed, which rounds
/// correctly. None when the integers would overflow.
fn decimal_point(from: f64, to: f64, i: u64, d: u64) -> Option<f64> {
    let (a, ka) = decimal_parts(from)?;
    let (b, kb) = decimal_parts(to)?;
    let k = ka.max(kb);
    let scale = |m: i128, km: u32| m.checked_mul(10i128.checked_pow(k - km)?);
    let (a, b) = (scale(a, ka)?, scale(b, kb)?);
    let (i, d) = (i128::from(i), i128::from(d));
    let num = a
        .checked_mul(d)?
        .checked_add(i.checked_mul(b.checked_sub(a)?)?)?;
    let den = d.checked_mul(10i128.checked_pow(k)?)?;
    // Long division of |num| by den: the integer part, then decimals.
    let mut text = String::new();
    if num < 0 {
        text.push('-');
    }
    let n = num.unsigned_abs();
    let den = den.unsigned_abs();
    text.push_str(&(n / den).to_string());
    text.push('.');
    let mut r = n % den;
    let mut significant = text.trim_start_matches(['-', '0', '.']).len();
    while r != 0 && significant < 40 {
        r = r.checked_mul(10)?;
        let digit = r / den;
        r %= den;
        text.push(char::from(b'0' + digit as u8));
        if significant > 0 || digit != 0 {
            significant += 1;
        }
    }
    if r != 0 {
        // Not a finite decimal: a last digit that is not 0 keeps an exact tie from
        // rounding the wrong way.
        text.push('1');
    }
    text.parse().ok()
}

impl fmt::Display for Param {
    /// The parameter as written in a study file.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Param::Fixed(x) => write!(f, "{x}"),
            Param::List(v) => {
                let items: Vec<String> = v.iter().map(f64::to_string).collect();
                write!(f, "[{}]", items.join(", "))
            }
            Param::Range { from, to, steps } => {
                write!(f, "{{ from = {from}, to = {to}, steps = {steps} }}")
            }
            Param::Dist(d) => write!(f, "{d}"),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamTable {
    from: Option<f64>,
    to: Option<f64>,
    steps: Option<u64>,
    dist: Option<String>,
    low: Option<f64>,
    high: Option<f64>,
    mean: Option<f64>,
    std: Option<f64>,
    mu: Option<f64>,
    sigma: Option<f64>,
}

impl ParamTable {
    fn into_param<E: de::Error>(self) -> Result<Param, E> {
        let need = |v: Option<f64>, what: &str, kind: &str| {
            v.ok_or_else(|| E::custom(format!("{kind} needs `{what}`")))
        };
        match (
            self.dist.as_deref(),
            self.from.is_some() || self.to.is_some() || self.steps.is_some(),
        ) {
            (Some(_), true) => Err(E::custom(
                "a parameter is either a grid {from, to, steps} or a distribution {dist = ...}, not both",
            )),
            (None, true) => {
                let steps = self
                    .steps
                    .ok_or_else(|| E::custom("a grid {from, to, steps} needs `steps`"))?;
                Ok(Param::Range {
                    from: need(self.from, "from", "a grid")?,
                    to: need(self.to, "to", "a grid")?,
                    steps,
                })
            }
            (None, false) => Err(E::custom(
                "expected a number, a list of numbers, a grid {from, to, steps} or a distribution {dist = \"uniform\" | \"normal\" | \"truncated_normal\" | \"lognormal\", ...}",
            )),
            (Some(kind), false) => {
                let unused = |names: &[(&str, bool)]| -> Result<(), E> {
                    match names.iter().find(|(_, present)| *present) {
                        Some((n, _)) => Err(E::custom(format!(
                            "`{n}` is not a parameter of dist = \"{kind}\""
                        ))),
                        None => Ok(()),
                    }
                };
                let (lo, hi, me, sd, mu, sg) = (
                    self.low.is_some(),
                    self.high.is_some(),
                    self.mean.is_some(),
                    self.std.is_some(),
                    self.mu.is_some(),
                    self.sigma.is_some(),
                );
                let d = match kind {
                    "uniform" => {
                        unused(&[("mean", me), ("std", sd), ("mu", mu), ("sigma", sg)])?;
                        Distribution::Uniform {
                            low: need(self.low, "low", "uniform")?,
                            high: need(self.high, "high", "uniform")?,
                        }
                    }
                    "normal" => {
                        unused(&[("low", lo), ("high", hi), ("mu", mu), ("sigma", sg)])?;
                        Distribution::Normal {
                            mean: need(self.mean, "mean", "normal")?,
                            std: need(self.std, "std", "normal")?,
                        }
                    }
                    "truncated_normal" => {
                        unused(&[("mu", mu), ("sigma", sg)])?;
                        Distribution::TruncatedNormal {
                            mean: need(self.mean, "mean", "truncated_normal")?,
                            std: need(self.std, "std", "truncated_normal")?,
                            low: need(self.low, "low", "truncated_normal")?,
                            high: need(self.high, "high", "truncated_normal")?,
                        }
                    }
                    "lognormal" => {
                        unused(&[("low", lo), ("high", hi), ("mean", me), ("std", sd)])?;
                        Distribution::LogNormal {
                            mu: need(self.mu, "mu", "lognormal")?,
                            sigma: need(self.sigma, "sigma", "lognormal")?,
                        }
                    }
                    other => {
                        return Err(E::custom(format!(
                            "unknown dist = \"{other}\", expected \"uniform\", \"normal\", \"truncated_normal\" or \"lognormal\""
                        )));
                    }
                };
                Ok(Param::Dist(d))
            }
        }
    }
}

impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Param;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, a list of numbers, a grid {from, to, steps} or a distribution {dist = ...}")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Param, E> {
                Ok(Param::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Param, E> {
                Ok(Param::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Param, E> {
                Ok(Param::Fixed(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Param, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Param::List(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Param, A::Error> {
                ParamTable::deserialize(de::value::MapAccessDeserializer::new(map))?.into_param()
            }
        }
        d.deserialize_any(V)
    }
}

/// How the uniforms behind a cell's distributions are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Independent draws.
    #[default]
    Random,
    /// Latin hypercube: each dimension's samples fill its n strata once.
    Latin,
    /// Owen-scrambled Sobol points (best with a power-of-two sample count, ≤ 65 536).
    Sobol,
}

/// Simulation settings as written in a study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSpec {
    /// RK4 step.
    pub dt: f64,
    /// Simulated time per sample.
    pub duration: f64,
    /// Absolute settling band |α| ≤ b (default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_band: Option<f64>,
    /// Settling band relative to the initial deviation √(α0² + α'0²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_relative: Option<f64>,
    /// Time the roll must stay in the band at the end to count as settled (default 0).
    #[serde(default)]
    pub settling_dwell: f64,
    /// Capsize threshold on α (default 1, the positive vanishing angle of the paper's
    /// and every ship's curve).
    #[serde(default = "one")]
    pub capsize_threshold: f64,
    /// Capsize threshold on the negative side (default: the curve's negative vanishing
    /// angle, if it has one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capsize_threshold_negative: Option<f64>,
    /// The capsize threshold in degrees, with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capsize_threshold_deg: Option<f64>,
    /// The negative capsize threshold in degrees, with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capsize_threshold_negative_deg: Option<f64>,
    /// Sample period of a digital controller with zero-order hold (absent: continuous).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// Also run every sample with the stabilizer off on the same wave record, for the
    /// roll-reduction ratio and the capsize probability without control.
    #[serde(default, skip_serializing_if = "is_false")]
    pub compare_off: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_zero(p: &Param) -> bool {
    *p == Param::Fixed(0.0)
}

fn one() -> f64 {
    1.0
}
fn zero() -> Param {
    Param::Fixed(0.0)
}
fn one_param() -> Param {
    Param::Fixed(1.0)
}

/// The plant as written in a study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Damping β of (14) (required, unless `[ship]` gives the linear damping).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta: Option<Param>,
    /// Quadratic damping β2 of β2 |α'| α' (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta2: Option<Param>,
    /// Cubic damping β3 of β3 α'³ (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta3: Option<Param>,
    /// The restoring curve in plant units (default: the paper's "escape", α − α²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restoring: Option<RestoringSpec>,
}

/// A restoring curve in plant units as written in a study file: a preset name, or a
/// table `{ polynomial = [c2, c3, ...] }` (r = α + c2 α² + ...) or
/// `{ alpha = [...], r = [...], symmetric = bool }` (PCHIP through the nodes).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum RestoringSpec {
    /// `"escape"`, `"softening"` or `"linear"`.
    Preset(CurvePreset),
    /// A polynomial or a table.
    Curve(CurveTable),
}

/// A named restoring curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurvePreset {
    /// α − α² (the paper's).
    Escape,
    /// α − α³.
    Softening,
    /// α.
    Linear,
}

/// A polynomial or a table of a restoring curve in plant units.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveTable {
    /// [c2, c3, ...] of r = α + c2 α² + c3 α³ + ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polynomial: Option<Vec<f64>>,
    /// Table nodes α_k.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Vec<f64>>,
    /// Table values r_k.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<Vec<f64>>,
    /// Mirror a one-sided table as an odd function (default: when no α is negative).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symmetric: Option<bool>,
}

impl<'de> Deserialize<'de> for RestoringSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RestoringSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "\"escape\", \"softening\", \"linear\", { polynomial = [c2, c3, ...] } or { alpha = [...], r = [...] }",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RestoringSpec, E> {
                CurvePreset::deserialize(de::value::StrDeserializer::<E>::new(v))
                    .map(RestoringSpec::Preset)
                    .map_err(|_| {
                        E::custom(format!(
                            "unknown restoring curve \"{v}\", expected \"escape\", \"softening\", \"linear\", or a table {{ polynomial = [...] }} or {{ alpha = [...], r = [...] }}"
                        ))
                    })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RestoringSpec, A::Error> {
                CurveTable::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(RestoringSpec::Curve)
            }
        }
        d.deserialize_any(V)
    }
}

/// The ship section: physical data from which the plant is made dimensionless (see
/// [`crate::ShipScales`]). With only `roll_period` it gives the time unit (rates and
/// exposures per hour) and the plant stays as written in plant units; with the
/// displacement and GM it is the ship's plant.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShipSpec {
    /// Displacement Δ (t).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement: Option<f64>,
    /// Metacentric height GM (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gm: Option<f64>,
    /// Natural roll period T_n (s): one plant time unit (1/ω0) is T_n / (2π) seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_period: Option<f64>,
    /// Roll inertia with added inertia, I44 + A44 (kg·m²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_inertia: Option<f64>,
    /// Roll radius of gyration with added mass (m): I44 + A44 = Δ k².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_gyradius: Option<f64>,
    /// The GZ curve: a table in degrees and metres, a CSV file of one, or a polynomial.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gz: Option<GzSpec>,
    /// A preset curve scaled to the ship instead of a GZ table: "escape" or "softening".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restoring: Option<ShipPreset>,
    /// The angle of vanishing stability of the preset (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vanishing_angle_deg: Option<f64>,
    /// Linear damping as a fraction of critical, ζ (β = 2ζ).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_zeta: Option<Param>,
    /// Linear damping B1 (N·m·s/rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_b1: Option<Param>,
    /// IMO's roll-decrement coefficient N (1/deg): δφ = N φ_m² per half cycle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_n: Option<Param>,
    /// Quadratic damping B2 (N·m·s²/rad²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_b2: Option<Param>,
    /// Cubic damping B3 (N·m·s³/rad³).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_b3: Option<Param>,
}

impl ShipSpec {
    /// The keys of the ship's plant (all but `roll_period`) that are given.
    pub fn plant_keys(&self) -> Vec<&'static str> {
        [
            ("ship.displacement", self.displacement.is_some()),
            ("ship.gm", self.gm.is_some()),
            ("ship.roll_inertia", self.roll_inertia.is_some()),
            ("ship.roll_gyradius", self.roll_gyradius.is_some()),
            ("ship.gz", self.gz.is_some()),
            ("ship.restoring", self.restoring.is_some()),
            (
                "ship.vanishing_angle_deg",
                self.vanishing_angle_deg.is_some(),
            ),
            ("ship.damping_zeta", self.damping_zeta.is_some()),
            ("ship.damping_b1", self.damping_b1.is_some()),
            ("ship.damping_n", self.damping_n.is_some()),
            ("ship.damping_b2", self.damping_b2.is_some()),
            ("ship.damping_b3", self.damping_b3.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, given)| given.then_some(k))
        .collect()
    }
}

/// A preset curve scaled to a ship's vanishing angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShipPreset {
    /// GZ = GM φ (1 − φ/φ_v).
    Escape,
    /// GZ = GM φ (1 − (φ/φ_v)²).
    Softening,
}

/// A ship's GZ curve as written: `{ angle_deg = [...], gz_m = [...] }`,
/// `{ csv = "file" }` (columns `angle_deg,gz_m`, read by the front end relative to the
/// study file) or `{ polynomial_rad = [g1, g2, ...] }` (GZ = g1 φ + g2 φ² + ..., φ in rad).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GzSpec {
    /// Heel angles (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<Vec<f64>>,
    /// GZ (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gz_m: Option<Vec<f64>>,
    /// A CSV file with the table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub csv: Option<String>,
    /// Coefficients of a polynomial GZ (m, φ in rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polynomial_rad: Option<Vec<f64>>,
    /// Mirror a one-sided table as an odd function (default: when no angle is negative).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symmetric: Option<bool>,
}

/// Parametric roll as written in a study file: the restoring moment modulated by
/// h e(τ) cos(Ωe τ + ψ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParametricSpec {
    /// h = GMa / GM0.
    pub gm_amplitude_ratio: Param,
    /// Ωe (× ω0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encounter_omega: Option<Param>,
    /// ωe (rad/s), with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encounter_omega_rad_s: Option<Param>,
    /// ψ (rad).
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub phase: Param,
    /// "curve" ((1 + h) r(α), default) or "linear" (r(α) + h α).
    #[serde(default = "curve_modulation")]
    pub modulation: Modulation,
    /// "regular" (e = 1, default), "wave" (the envelope of the irregular `[wave]`) or a
    /// sea of its own `{ spectrum, gamma, components }` peaked at Ωe.
    #[serde(default, skip_serializing_if = "EnvelopeSpec::is_regular")]
    pub envelope: EnvelopeSpec,
}

fn curve_modulation() -> Modulation {
    Modulation::Curve
}

/// The envelope of the modulation as written in a study file.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
#[serde(untagged)]
pub enum EnvelopeSpec {
    /// "regular" or "wave".
    Named(EnvelopeName),
    /// A sea of its own.
    Sea(EnvelopeSea),
    /// e = 1 (the default).
    #[default]
    #[serde(skip)]
    Regular,
}

impl EnvelopeSpec {
    /// Whether the envelope is e = 1.
    pub(crate) fn is_regular(&self) -> bool {
        matches!(
            self,
            EnvelopeSpec::Regular | EnvelopeSpec::Named(EnvelopeName::Regular)
        )
    }
}

/// A named envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvelopeName {
    /// e = 1.
    Regular,
    /// The envelope of the study's irregular `[wave]`.
    Wave,
}

/// An envelope's own sea: `{ spectrum = "jonswap", gamma = 3.3, components = 64 }`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvelopeSea {
    /// The spectrum (with its γ).
    #[serde(flatten)]
    pub spectrum: Spectrum,
    /// Its components (default 64).
    #[serde(default = "default_envelope_components")]
    pub components: u32,
}

fn default_envelope_components() -> u32 {
    64
}

impl<'de> Deserialize<'de> for EnvelopeSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = EnvelopeSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "\"regular\", \"wave\" or { spectrum = ..., gamma = ..., components = ... }",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<EnvelopeSpec, E> {
                EnvelopeName::deserialize(de::value::StrDeserializer::<E>::new(v))
                    .map(EnvelopeSpec::Named)
                    .map_err(|_| {
                        E::custom(format!(
                            "unknown envelope \"{v}\", expected \"regular\", \"wave\" or a sea {{ spectrum = \"jonswap\", gamma = 3.3, components = 64 }}"
                        ))
                    })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<EnvelopeSpec, A::Error> {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct Keys {
                    spectrum: String,
                    #[serde(default)]
                    gamma: Option<f64>,
                    #[serde(default = "default_envelope_components")]
                    components: u32,
                }
                let k = Keys::deserialize(de::value::MapAccessDeserializer::new(map))?;
                let spectrum = match (k.spectrum.as_str(), k.gamma) {
                    ("pierson_moskowitz", None) => Spectrum::PiersonMoskowitz,
                    ("pierson_moskowitz", Some(_)) => {
                        return Err(de::Error::custom(
                            "no gamma with spectrum = \"pierson_moskowitz\" (it is JONSWAP's)",
                        ));
                    }
                    ("jonswap", g) => Spectrum::Jonswap {
                        gamma: g.unwrap_or(crate::model::sea::JONSWAP_GAMMA),
                    },
                    (other, _) => {
                        return Err(de::Error::custom(format!(
                            "unknown spectrum \"{other}\", expected \"jonswap\" or \"pierson_moskowitz\""
                        )));
                    }
                };
                Ok(EnvelopeSpec::Sea(EnvelopeSea {
                    spectrum,
                    components: k.components,
                }))
            }
        }
        d.deserialize_any(V)
    }
}

/// Wind as written in a study file: a steady heeling lever and a gust.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    /// Steady lever λ1 (plant units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lever: Option<Param>,
    /// Steady lever l_w1 (m), with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lever_m: Option<Param>,
    /// The gust: "none" (default), "step" or "davenport".
    #[serde(default, skip_serializing_if = "GustKind::is_none")]
    pub gust: GustKind,
    /// A step gust's lever λ2 (plant units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_lever: Option<Param>,
    /// A step gust's lever l_w2 (m), with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_lever_m: Option<Param>,
    /// When a step gust starts (1/ω0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_time: Option<Param>,
    /// When a step gust starts (s), with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_time_s: Option<Param>,
    /// A step gust's rise time (1/ω0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_rise: Option<Param>,
    /// A step gust's rise time (s), with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_rise_s: Option<Param>,
    /// A Davenport gust's mean wind speed Ū (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_speed: Option<Param>,
    /// The Davenport spectrum's surface drag coefficient κ (default 0.0025).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<Param>,
    /// Components of a Davenport gust record (default 64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<u32>,
}

/// The kind of gust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GustKind {
    /// No gust.
    #[default]
    None,
    /// A step to the gust lever.
    Step,
    /// A Davenport gust spectrum.
    Davenport,
}

impl GustKind {
    fn is_none(&self) -> bool {
        *self == GustKind::None
    }
}

/// The wave as written in a study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveSpec {
    /// Moment amplitude F (required unless the sea is white noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Param>,
    /// Frequency ratio Ω (required unless the sea is white noise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega: Option<Param>,
    /// Start phase φ0 (rad).
    #[serde(default = "zero")]
    pub phase: Param,
    /// Ramp-in time.
    #[serde(default = "zero")]
    pub ramp_time: Param,
    /// A regular wave (the default), or an irregular sea from a spectrum; then
    /// `amplitude` is the significant amplitude 2 √m0 and `omega` the peak frequency.
    #[serde(default, skip_serializing_if = "is_regular")]
    pub spectrum: WaveKind,
    /// JONSWAP peak enhancement γ (default 3.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<Param>,
    /// Components of an irregular sea (default 64).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<u32>,
    /// Two-sided spectral density S0 of a white-noise moment (`spectrum = "white_noise"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s0: Option<Param>,
    /// How an irregular sea is realised: random phases (the default), random amplitudes
    /// and phases, or a Markov shaping filter.
    #[serde(default, skip_serializing_if = "is_random_phase")]
    pub model: SeaModel,
    /// States of a Markov sea's shaping filter (2, 4, 6 or 8; default 8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filter_order: Option<u32>,
}

fn is_random_phase(m: &SeaModel) -> bool {
    *m == SeaModel::RandomPhase
}

fn is_regular(k: &WaveKind) -> bool {
    *k == WaveKind::Regular
}

/// The controller as written in a study file: its law and a digital controller's
/// measurement (the sample period is `sim.control_period`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// The control law (default: the paper's (15)).
    #[serde(default)]
    pub law: Law,
    /// Standard deviation of the noise on each measured α.
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub noise_alpha: Param,
    /// Standard deviation of the noise on each measured α'.
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub noise_rate: Param,
    /// Delay from measurement to actuator.
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub delay: Param,
    /// The law also cancels the parametric modulation, with the true h(τ) (an oracle).
    #[serde(default, skip_serializing_if = "is_false")]
    pub cancel_parametric: bool,
    /// The feed-forward includes the wind moment (measured by an anemometer).
    #[serde(default, skip_serializing_if = "is_false")]
    pub feedforward_wind: bool,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            law: Law::Paper,
            noise_alpha: zero(),
            noise_rate: zero(),
            delay: zero(),
            cancel_parametric: false,
            feedforward_wind: false,
        }
    }
}

fn is_default_controller(c: &ControllerSpec) -> bool {
    *c == ControllerSpec::default()
}

/// A safe-basin study: each cell runs a grid of initial states (α0, α'0) in place of
/// `[initial]`, `samples` times each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasinSpec {
    /// Grid of α(0).
    pub alpha: Param,
    /// Grid of α'(0).
    pub rate: Param,
}

/// The controller's estimate of the wave; an absent key means exact knowledge.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateSpec {
    /// F̂.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Param>,
    /// Ω̂.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega: Option<Param>,
    /// φ̂.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Param>,
    /// Relative error of F̂ when `amplitude` is absent: F̂ = F (1 + e).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_error: Option<Param>,
    /// Relative error of Ω̂ when `omega` is absent: Ω̂ = Ω (1 + e).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega_error: Option<Param>,
    /// Error of φ̂ (rad) when `phase` is absent: φ̂ = φ0 + e.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_error: Option<Param>,
    /// The controller's restoring curve r̂, when it is not the true one (plant units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restoring: Option<RestoringSpec>,
    /// Relative GM error of the controller's curve: r̂ = r + e sin(φ_v α)/φ_v.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gm_error: Option<Param>,
    /// Relative scale error of the controller's curve: r̂ = (1 + e) r.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gz_scale_error: Option<Param>,
}

/// The actuator as written in a study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Rotor mass m (kg).
    pub mass: Param,
    /// |A| (m).
    pub arm: Param,
    /// B (m).
    pub eccentricity: Param,
    /// ω_max (rad/s).
    pub omega_max: Param,
    /// N·m per plant unit.
    #[serde(default = "one_param")]
    pub torque_scale: Param,
    /// Torque law: "ideal" (13) or "mechanism" (the pairs' torques of (1)–(12)).
    #[serde(default, skip_serializing_if = "is_ideal_model")]
    pub model: ActuatorModel,
    /// Largest rotor acceleration |ω'| (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_limit: Option<Param>,
    /// Time to reverse the sign of A (default 0: instant).
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub reversal_time: Param,
    /// Phasing error of pair 3–4 from 90° (rad; mechanism model only).
    #[serde(default = "zero", skip_serializing_if = "is_zero")]
    pub phase_error: Param,
}

fn is_ideal_model(m: &ActuatorModel) -> bool {
    *m == ActuatorModel::Ideal
}

/// The initial state as written in a study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// α(0).
    #[serde(default = "zero")]
    pub alpha: Param,
    /// α'(0).
    #[serde(default = "zero")]
    pub rate: Param,
    /// α(0) in degrees, with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_deg: Option<Param>,
    /// α'(0) in degrees per second, with `[ship]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_deg_s: Option<Param>,
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self {
            alpha: zero(),
            rate: zero(),
            alpha_deg: None,
            rate_deg_s: None,
        }
    }
}

/// A named gain set of the controller (15).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainSet {
    /// Name shown in outputs.
    pub name: String,
    /// Velocity gain.
    pub k1: f64,
    /// Position gain.
    pub k2: f64,
    /// The control law of this gain set (default: `controller.law`), so that one study
    /// can compare laws side by side.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<Law>,
}

impl GainSet {
    /// The law this gain set runs in `spec`.
    pub fn law_in(&self, spec: &StudySpec) -> Law {
        self.law.unwrap_or(spec.controller.law)
    }
}

/// What a front end should write besides the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// One row per sample (`samples.csv`).
    #[serde(default)]
    pub samples: bool,
    /// Each cell's worst sample, re-simulated and recorded (`trajectories.mcap`).
    #[serde(default)]
    pub trajectories: bool,
    /// Keep every n-th sample point of recorded trajectories.
    #[serde(default = "ten")]
    pub record_every: u64,
}

fn ten() -> u64 {
    10
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            samples: false,
            trajectories: false,
            record_every: 10,
        }
    }
}

/// Exposure mode: each sample is one long stationary record; after a burn-in, its
/// capsizes and up-crossings are counted over the exposure time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureSpec {
    /// Time discarded at the start of each record (a whole multiple of sim.dt, below
    /// sim.duration); the exposure is the rest of the record.
    #[serde(default)]
    pub burn_in: f64,
    /// Roll levels whose up-crossings are counted after the burn-in (at most 8,
    /// increasing, below sim.capsize_threshold).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub levels: Vec<f64>,
    /// An exposure time T (plant units) for the probability of at least one capsize in
    /// it, 1 − exp(−r T).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<f64>,
    /// The same exposure time in hours of ship time (needs ship.roll_period).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon_hours: Option<f64>,
}

/// Sequential sampling: blocks of samples in index order until the capsize estimate's
/// 95 % interval is as narrow as asked, or a budget runs out. `samples` is the budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingSpec {
    /// Stop once the 95 % interval's half-width is at most this fraction of the
    /// estimate (the capsize probability, or in exposure mode the capsize rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_half_width: Option<f64>,
    /// Stop once the half-width is at most this (a probability, or a rate per plant
    /// time unit in exposure mode).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absolute_half_width: Option<f64>,
    /// Samples per block: the rule looks at the counts after each whole block.
    #[serde(default = "default_block")]
    pub block: u64,
    /// A budget of sample-steps per cell (steps actually simulated, in whole blocks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_sample_steps: Option<f64>,
}

fn default_block() -> u64 {
    64
}

/// The rare-event method of `[rare]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RareMethod {
    /// Adaptive multilevel splitting ([`crate::splitting`]).
    #[default]
    Splitting,
    /// Subset simulation in the sea's input space ([`crate::subset`]).
    Subset,
}

impl RareMethod {
    /// Lower-case name, as in study files.
    pub fn name(self) -> &'static str {
        match self {
            RareMethod::Splitting => "splitting",
            RareMethod::Subset => "subset",
        }
    }
}

/// Rare events: each cell's capsize probability within the horizon by a rare-event
/// method instead of counting; `samples` is then the replicas N of each run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RareSpec {
    /// The method.
    #[serde(default)]
    pub method: RareMethod,
    /// Splitting: replicas killed per iteration k (1 ≤ k < samples, default 10); more
    /// are killed on ties.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kill: Option<u64>,
    /// Subset simulation: the conditional probability p0 of each level (default 0.1;
    /// samples × p0 a whole number).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p0: Option<f64>,
    /// Subset simulation: the correlation ρ of the preconditioned Crank–Nicolson moves
    /// z' = ρ z + √(1 − ρ²) ξ (default 0.95; 0 ≤ ρ < 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correlation: Option<f64>,
    /// Independent runs per cell: exactly these without `relative_half_width`, else the
    /// most.
    #[serde(default = "default_runs")]
    pub runs: u64,
    /// Runs per block (the target is checked after each whole block).
    #[serde(default = "default_run_block")]
    pub block: u64,
    /// Stop once the 95 % interval's half-width is at most this fraction of the estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_half_width: Option<f64>,
    /// Most iterations of one run.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u64,
    /// The reaction coordinate: "energy" (the default: the closed loop's energy over its
    /// value at the threshold) or "roll" (α over the capsize threshold).
    #[serde(default)]
    pub score: crate::kernel::Score,
}

/// Splitting's k when `rare.kill` is not given.
pub const DEFAULT_KILL: u64 = 10;
/// Subset simulation's p0 when `rare.p0` is not given.
pub const DEFAULT_P0: f64 = 0.1;
/// Subset simulation's ρ when `rare.correlation` is not given.
///
/// For a limit state linear in the inputs, a move from a seed on the level b = r (in
/// standard deviations) is accepted with probability Φ(−r √((1 − ρ)/(1 + ρ))): at
/// ρ = 0.95 that is Φ(−0.16 r), 0.14–0.18 at the last levels of p = 10⁻⁶–10⁻⁹
/// (r = 5.6–6.7), where 10-state chains still move; at 0.8, Φ(−r/3) = 0.01–0.03, and
/// chains that do not move bias the estimate low (docs/rare_events.md §H.3).
pub const DEFAULT_CORRELATION: f64 = 0.95;

fn default_runs() -> u64 {
    20
}

fn default_run_block() -> u64 {
    4
}

fn default_max_iterations() -> u64 {
    1_000_000
}

/// A study file, as the user writes it (the TOML schema of `rollcli sweep`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Seed of every random stream.
    #[serde(default)]
    pub seed: u64,
    /// Monte Carlo samples per cell.
    pub samples: u64,
    /// Sampling design.
    #[serde(default)]
    pub design: Design,
    /// Accept gains that violate (17).
    #[serde(default)]
    pub allow_unstable: bool,
    /// Simulation settings.
    pub sim: SimSpec,
    /// Plant.
    pub plant: PlantSpec,
    /// True wave.
    pub wave: WaveSpec,
    /// Controller's estimate of the wave.
    #[serde(default)]
    pub estimate: EstimateSpec,
    /// Actuator.
    pub actuator: ActuatorSpec,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialSpec,
    /// The control law and a digital controller's measurement.
    #[serde(default, skip_serializing_if = "is_default_controller")]
    pub controller: ControllerSpec,
    /// A grid of initial states per cell (a safe-basin study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basin: Option<BasinSpec>,
    /// The ship's physical data (the plant is then scaled from them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ship: Option<ShipSpec>,
    /// Parametric roll: the restoring moment modulated at the encounter frequency.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parametric: Option<ParametricSpec>,
    /// Wind: a steady heeling lever and a gust.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<WindSpec>,
    /// Gain sets (one more grid axis; may be omitted with `controller.law = "off"`).
    #[serde(default)]
    pub gains: Vec<GainSet>,
    /// Outputs to write.
    #[serde(default)]
    pub output: OutputSpec,
    /// Exposure mode: long stationary records with a burn-in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<ExposureSpec>,
    /// Sequential sampling with exact intervals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<SamplingSpec>,
    /// Rare events by splitting.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rare: Option<RareSpec>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(from: f64, to: f64, steps: u64) -> Vec<f64> {
        Param::Range { from, to, steps }
            .axis_values()
            .expect("an axis")
    }

    #[test]
    fn a_range_of_decimals_gives_the_decimals_as_typed() {
        // Each value must be the f64 that the decimal literal parses to, bit for bit.
        let typed = |v: &[&str]| {
            v.iter()
                .map(|s| s.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            range(0.6, 1.2, 7),
            typed(&["0.6", "0.7", "0.8", "0.9", "1.0", "1.1", "1.2"])
        );
        assert_eq!(
            range(0.0, 1.0, 11),
            typed(&[
                "0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9", "1"
            ])
        );
        assert_eq!(range(-0.3, 0.3, 3), typed(&["-0.3", "0", "0.3"]));
        assert_eq!(range(0.05, 0.2, 4), typed(&["0.05", "0.1", "0.15", "0.2"]));
        assert_eq!(
            range(10.0, 20.0, 5),
            typed(&["10", "12.5", "15", "17.5", "20"])
        );
        assert_eq!(range(1e-3, 3e-3, 3), typed(&["0.001", "0.002", "0.003"]));
        // The floating-point formula misses some of them (the reason for the integers).
        let formula: Vec<f64> = (0..7).map(|i| 0.6 + 0.6 * (i as f64 / 6.0)).collect();
        assert_ne!(formula, range(0.6, 1.2, 7));
    }

    #[test]
    fn a_range_that_is_no_finite_decimal_gives_the_nearest_f64() {
        // 1/3 and 2/3: the nearest f64s are the correctly rounded quotients.
        assert_eq!(range(0.0, 1.0, 4), [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
        assert_eq!(range(0.0, 2.0, 8)[1], 2.0 / 7.0);
        // Ends too long for the integers fall back to the formula, still ending at `to`.
        let v = range(1e-300, 1e300, 3);
        assert_eq!((v[0], v[2]), (1e-300, 1e300));
        assert!(v[1].is_finite() && v[1] > 0.0);
        assert_eq!(range(0.5, 2.5, 1), [0.5]);
    }
}
