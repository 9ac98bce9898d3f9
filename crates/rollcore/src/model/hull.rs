//! The hull's roll dynamics beyond the paper's plant (14), and what the controller knows
//! of them.
//!
//! With every option at its default this is the paper's plant: r(α) = α − α², linear
//! damping β, no parametric modulation and no wind. Otherwise the plant is
//!
//! ```text
//! α'' + β α' + β2 |α'| α' + β3 α'³ + (1 + h(τ)) r(α) = m(τ) + λ(τ) + u
//! ```
//!
//! (with `modulation = "linear"` the modulation is r(α) + h(τ) α instead), where r is a
//! [`RestoringCurve`], h(τ) = h e(τ) cos(Ωe τ + ψ) the parametric modulation of the
//! restoring moment (GM(t) = GM0 + GMa cos(ωe t + ψ), h = GMa / GM0; e = 1 in regular
//! waves, else the normalised envelope of a sea, see [`Envelope`]), and λ(τ) a wind
//! heeling lever, steady plus a gust (a step, or a Davenport spectrum).
//!
//! The controller (15) generalised cancels the curve's nonlinear part,
//! u = −m̂ − k1 α' + (r̂(α) − α) − k2 α, from the true curve or from an estimate r̂ of it
//! (another curve, a GM error or a scale error, see [`HullModel`]); with
//! `cancel_parametric` it also cancels the modulation, (1 + h) r̂ − α, with the true h
//! (an oracle, as the feed-forward of an irregular sea is).
//!
//! The study-wide choices ([`HullModel`], in [`crate::SimSettings`]) decide which plant
//! the kernel compiles for a study; the per-sample values ([`HullParams`], in
//! [`crate::SampleExtras`]) are study parameters like any other.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_finite};
use crate::model::restoring::{HermiteTable, RestoringCurve, gm_correction};
use crate::model::sea::Spectrum;
use crate::model::ship::ShipScales;

/// How the parametric modulation acts on the restoring moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Modulation {
    /// No modulation.
    #[default]
    None,
    /// The whole curve is scaled, (1 + h(τ)) r(α): GZ(φ, t) = GZ_calm(φ) GM(t)/GM0; the
    /// vanishing angles stay where they are.
    Curve,
    /// Only the initial slope is modulated, r(α) + h(τ) α (the same in the linear limit).
    Linear,
}

/// The envelope e(τ) the modulation's amplitude follows.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Envelope {
    /// Regular waves: e = 1.
    #[default]
    Regular,
    /// The normalised envelope of the study's irregular `[wave]` record,
    /// e = |Σ a_i exp(i θ_i)| / √(Σ a_i²).
    Wave,
    /// The normalised envelope of a sea of its own (one record per sample, from its own
    /// stream) peaked at the encounter frequency: for head seas, where the wave gives no
    /// roll moment.
    Sea {
        /// Its spectrum.
        spectrum: Spectrum,
        /// Its components.
        components: u32,
    },
}

/// The wind gust on top of the steady lever.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gust {
    /// None: the steady lever only.
    #[default]
    None,
    /// The lever goes from λ1 to λ2 at `wind.gust_time`, over `wind.gust_rise`
    /// (smoothstep; 0 is a step, taken from the first RK4 stage at or after it).
    Step,
    /// A Davenport gust spectrum: the wind speed U = Ū + u'(t), u' a random-phase sum of
    /// `components` over 0.001–0.5 Hz, and λ = λ1 (U/Ū)².
    Davenport {
        /// Components of the gust record.
        components: u32,
    },
}

/// Lowest frequency of a Davenport gust record (Hz).
pub const GUST_BAND_LO_HZ: f64 = 0.001;
/// Highest frequency of a Davenport gust record (Hz).
pub const GUST_BAND_HI_HZ: f64 = 0.5;

/// The study-wide choices of the hull's dynamics and of the controller's knowledge of
/// them. The default is the paper's plant.
#[derive(Debug, Clone, PartialEq)]
pub struct HullModel {
    /// The restoring curve r(α).
    pub curve: RestoringCurve,
    /// The controller's curve r̂ when it is not the true one.
    pub estimate: Option<RestoringCurve>,
    /// The study draws or grids a GM error of the controller's curve (`estimate.gm_error`).
    pub gm_error: bool,
    /// The study draws or grids a scale error of it (`estimate.gz_scale_error`).
    pub scale_error: bool,
    /// The parametric modulation.
    pub modulation: Modulation,
    /// Its envelope.
    pub envelope: Envelope,
    /// The controller also cancels the modulation (with the true h(τ): an oracle).
    pub cancel_parametric: bool,
    /// The study has quadratic or cubic damping somewhere (`plant.beta2`, `plant.beta3`).
    pub nonlinear_damping: bool,
    /// The study has a wind lever somewhere.
    pub wind: bool,
    /// The gust.
    pub gust: Gust,
    /// The controller's feed-forward includes the wind moment (measured).
    pub feedforward_wind: bool,
    /// The ship's scales, when the study has a `[ship]`.
    pub ship: Option<ShipScales>,
    /// S(α) = sin(φ_v α)/φ_v, tabulated, when the controller's curve has a GM error.
    pub(crate) gm_sine: Option<Arc<HermiteTable>>,
}

impl Default for HullModel {
    fn default() -> Self {
        Self {
            curve: RestoringCurve::escape(),
            estimate: None,
            gm_error: false,
            scale_error: false,
            modulation: Modulation::None,
            envelope: Envelope::Regular,
            cancel_parametric: false,
            nonlinear_damping: false,
            wind: false,
            gust: Gust::None,
            feedforward_wind: false,
            ship: None,
            gm_sine: None,
        }
    }
}

impl HullModel {
    /// Whether this is the paper's plant (14): the escape curve with linear damping, no
    /// modulation and no wind, the controller knowing the curve. Only then can the
    /// paper's kernel and the paper's plant code compute a study.
    pub fn is_paper(&self) -> bool {
        self.curve.is_escape()
            && self.estimate.as_ref().is_none_or(RestoringCurve::is_escape)
            && !self.gm_error
            && !self.scale_error
            && self.modulation == Modulation::None
            && !self.nonlinear_damping
            && !self.wind
            && self.gust == Gust::None
    }

    /// Sets the GM error option: S(α) is tabulated for the ship's φ_v (a GM error needs
    /// the ship's angle unit; without a ship φ_v = 1 rad).
    pub fn with_gm_error(mut self, on: bool) -> Self {
        self.gm_error = on;
        self.gm_sine = on.then(|| {
            let phi_v = self.ship.map_or(1.0, |s| s.angle_unit_rad());
            Arc::new(gm_correction(phi_v))
        });
        self
    }

    /// The tabulated GM correction S(α) (when the GM error option is on).
    pub(crate) fn gm_sine(&self) -> Option<&HermiteTable> {
        self.gm_sine.as_deref()
    }

    /// The controller's base curve: the estimate, or the true curve.
    pub fn controller_curve(&self) -> &RestoringCurve {
        self.estimate.as_ref().unwrap_or(&self.curve)
    }
}

/// Surface drag coefficient κ of the Davenport spectrum when a study does not say.
pub const DAVENPORT_KAPPA: f64 = 0.0025;

/// The per-sample values of the hull's options (study parameters); the default is the
/// paper's sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HullParams {
    /// Quadratic damping β2 (of β2 |α'| α').
    #[serde(default)]
    pub beta2: f64,
    /// Cubic damping β3 (of β3 α'³).
    #[serde(default)]
    pub beta3: f64,
    /// Parametric modulation h = GMa / GM0.
    #[serde(default)]
    pub gm_amplitude_ratio: f64,
    /// Encounter frequency Ωe of the modulation (× ω0).
    #[serde(default)]
    pub encounter_omega: f64,
    /// Its phase ψ (rad).
    #[serde(default)]
    pub parametric_phase: f64,
    /// Steady wind heeling lever λ1 (plant units).
    #[serde(default)]
    pub wind_lever: f64,
    /// The gust's lever λ2 (plant units; a step gust goes from λ1 to λ2).
    #[serde(default)]
    pub gust_lever: f64,
    /// When the gust step starts (1/ω0).
    #[serde(default)]
    pub gust_time: f64,
    /// Its rise time (1/ω0; 0 is a step).
    #[serde(default)]
    pub gust_rise: f64,
    /// Mean wind speed Ū of a Davenport gust (m/s).
    #[serde(default)]
    pub wind_speed: f64,
    /// Surface drag coefficient κ of the Davenport spectrum.
    #[serde(default = "default_kappa")]
    pub wind_kappa: f64,
    /// Relative GM error e of the controller's curve: r̂ = r + e sin(φ_v α)/φ_v.
    #[serde(default)]
    pub gm_error: f64,
    /// Relative scale error e of the controller's curve: r̂ = (1 + e) r.
    #[serde(default)]
    pub gz_scale_error: f64,
}

fn default_kappa() -> f64 {
    DAVENPORT_KAPPA
}

impl Default for HullParams {
    fn default() -> Self {
        Self {
            beta2: 0.0,
            beta3: 0.0,
            gm_amplitude_ratio: 0.0,
            encounter_omega: 0.0,
            parametric_phase: 0.0,
            wind_lever: 0.0,
            gust_lever: 0.0,
            gust_time: 0.0,
            gust_rise: 0.0,
            wind_speed: 0.0,
            wind_kappa: DAVENPORT_KAPPA,
            gm_error: 0.0,
            gz_scale_error: 0.0,
        }
    }
}

impl HullParams {
    /// Checks the values: damping terms and levers finite (β2, β3 ≥ 0), the modulation
    /// h ≥ 0 and Ωe ≥ 0, times ≥ 0, the wind speed > 0 and κ ≥ 0 when used.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_above("plant.beta2", self.beta2, 0.0, true)?;
        check_above("plant.beta3", self.beta3, 0.0, true)?;
        check_above(
            "parametric.gm_amplitude_ratio",
            self.gm_amplitude_ratio,
            0.0,
            true,
        )?;
        check_above(
            "parametric.encounter_omega",
            self.encounter_omega,
            0.0,
            true,
        )?;
        check_finite("parametric.phase", self.parametric_phase)?;
        check_finite("wind.lever", self.wind_lever)?;
        check_finite("wind.gust_lever", self.gust_lever)?;
        check_above("wind.gust_time", self.gust_time, 0.0, true)?;
        check_above("wind.gust_rise", self.gust_rise, 0.0, true)?;
        check_above("wind.mean_speed", self.wind_speed, 0.0, true)?;
        check_above("wind.kappa", self.wind_kappa, 0.0, true)?;
        check_above("estimate.gm_error", self.gm_error, -1.0, true)?;
        check_above("estimate.gz_scale_error", self.gz_scale_error, -1.0, true)
    }

    /// Whether every value is the paper's (no option in use).
    pub fn is_paper(&self) -> bool {
        *self == Self::default()
    }
}
