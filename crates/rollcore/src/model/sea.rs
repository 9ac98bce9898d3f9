//! Irregular seas: the wave moment as a random-phase sum of sinusoids drawn from a
//! Pierson–Moskowitz or JONSWAP spectrum, in plant units.
//!
//! Conventions (ITTC two-parameter spectra). A sea of significant wave height
//! H_s = 4 √m0 and peak frequency ω_p has the Pierson–Moskowitz spectrum
//!
//! ```text
//! S_PM(ω) = (5/16) H_s² ω_p⁴ ω⁻⁵ exp(−5/4 (ω_p/ω)⁴),    m0 = ∫₀^∞ S_PM dω = H_s²/16,
//! ```
//!
//! and the JONSWAP spectrum (Hasselmann et al. 1973) multiplies it by the peak
//! enhancement γ^r, r = exp(−(ω − ω_p)² / (2 σ² ω_p²)), σ = 0.07 for ω ≤ ω_p and 0.09
//! above, then renormalises to the same m0. Here the spectrum is that of the wave *moment*
//! on the roll equation (14), not of the surface elevation: its amplitude scale is the
//! significant moment amplitude A_s = 2 √m0 (= H_s / 2, the amplitude of the significant
//! wave). A regular wave F sin(Ω t) has m0 = F²/2, so A_s = √2 F: a sea with A_s = F
//! carries half the energy of the regular wave with amplitude F.
//!
//! The spectrum is cut to the band [ω_p / 2, 5 ω_p] (see [`SeaState::band`]) and
//! renormalised there, so a realised record has variance m0 = (A_s/2)² exactly in
//! expectation.

use std::cell::Cell;

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above};
use crate::lane::Lane;
use crate::model::wave::{ANCHOR_STEPS, RampLanes, RegularWave, WaveRotor};
use crate::rng::Stream;

/// Most components a sea may be split into: the kernel advances one rotor per component.
pub const MAX_COMPONENTS: u32 = 4096;

/// Lower end of the band as a multiple of ω_p.
const BAND_LO: f64 = 0.5;
/// Upper end of the band as a multiple of ω_p.
const BAND_HI: f64 = 5.0;
/// Simpson intervals on each side of ω_p for the normalising integral.
const QUADRATURE_INTERVALS: usize = 4096;

/// Peak enhancement γ of the mean JONSWAP spectrum (Hasselmann et al. 1973).
pub const JONSWAP_GAMMA: f64 = 3.3;

/// How a sea with a spectrum is realised for a sample (`wave.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeaModel {
    /// A sum of components with deterministic amplitudes √(2 S(ω_i) Δω) and random
    /// phases ([`SeaState::realize`]). Its extremes are too rare: the record is bounded
    /// by Σ a_i, and with the project's spectra at 64 components P(X > 4σ) is a third
    /// of the Gaussian value or less.
    #[default]
    RandomPhase,
    /// Random amplitudes and phases: component amplitudes √(2 v_i) √(−ln U_i) (Rayleigh,
    /// i.e. Gaussian Fourier coefficients) with v_i the spectrum's integral over the
    /// bin, so that the record at any time is exactly N(0, m0).
    RandomAmplitude,
    /// The output of a linear shaping filter fitted to the spectrum, driven by white
    /// noise and advanced exactly: a stationary Gaussian Markov process.
    Markov,
}

impl SeaModel {
    /// Lower-case name, as in study files.
    pub fn name(self) -> &'static str {
        match self {
            SeaModel::RandomPhase => "random_phase",
            SeaModel::RandomAmplitude => "random_amplitude",
            SeaModel::Markov => "markov",
        }
    }

    /// Whether the sea is a sum of spectral components (`wave.components` applies).
    pub fn has_components(self) -> bool {
        self != SeaModel::Markov
    }
}

/// Wave spectrum shape.
///
/// As TOML on its own: `{ spectrum = "pierson_moskowitz" }` or
/// `{ spectrum = "jonswap", gamma = 3.3 }`; inside a [`SeaState`] the two keys sit flat
/// beside the others.
// Not `#[serde(tag = ...)]`: serde's internally tagged enums let unknown keys through
// on unit variants (a `gamma` beside "pierson_moskowitz" would vanish silently).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SpectrumKeys", into = "SpectrumKeys")]
pub enum Spectrum {
    /// Pierson–Moskowitz: a fully developed sea.
    PiersonMoskowitz,
    /// JONSWAP: a fetch-limited sea, Pierson–Moskowitz times the peak enhancement γ^r.
    Jonswap {
        /// Peak enhancement factor γ ≥ 1 (1 gives Pierson–Moskowitz; 3.3 is the mean
        /// JONSWAP value and the default, 1–7 the usual range).
        gamma: f64,
    },
}

impl Spectrum {
    /// The unnormalised shape at `omega` for peak `peak`: x⁻⁵ exp(−5/4 x⁻⁴) γ^r, x = ω/ω_p.
    pub(crate) fn shape(&self, omega: f64, peak: f64) -> f64 {
        if omega <= 0.0 {
            return 0.0;
        }
        let x4 = (omega / peak).powi(4);
        let pm = 1.0 / (x4 * (omega / peak)) * (-1.25 / x4).exp();
        match *self {
            Self::PiersonMoskowitz => pm,
            Self::Jonswap { gamma } => {
                let sigma = if omega <= peak { 0.07 } else { 0.09 };
                let d = (omega - peak) / (sigma * peak);
                pm * gamma.powf((-0.5 * d * d).exp())
            }
        }
    }

    /// ∫ shape(x, 1) dx over the unit band [`BAND_LO`, `BAND_HI`]: the normalising
    /// integral of a sea with ω_p = 1.
    ///
    /// The shape depends on ω/ω_p only, so a sea's integral over its band
    /// [`BAND_LO` ω_p, `BAND_HI` ω_p] is ω_p times this one (substitute ω = ω_p x): one
    /// quadrature per spectrum, not per sea state. Composite Simpson with
    /// [`QUADRATURE_INTERVALS`] intervals on [`BAND_LO`, 1] and on [1, `BAND_HI`]
    /// (JONSWAP's σ jumps at the peak), a relative error below 10⁻¹¹. The last value is
    /// kept per thread: a sweep whose samples draw ω_p and A_s computes it once per
    /// thread, rather than 2 × 4097 evaluations of the shape (a `powf` and two `exp`
    /// each) per sample.
    pub(crate) fn unit_band_integral(self) -> f64 {
        thread_local! {
            static LAST: Cell<Option<(Spectrum, f64)>> = const { Cell::new(None) };
        }
        LAST.with(|last| match last.get() {
            Some((spectrum, integral)) if spectrum == self => integral,
            _ => {
                let f = |x: f64| self.shape(x, 1.0);
                let integral = simpson(f, BAND_LO, 1.0, QUADRATURE_INTERVALS)
                    + simpson(f, 1.0, BAND_HI, QUADRATURE_INTERVALS);
                last.set(Some((self, integral)));
                integral
            }
        })
    }
}

/// An irregular sea: the wave moment as a random-phase sum of `components` sinusoids
/// drawn from a spectrum, in plant units.
///
/// In a study file the keys are those of a regular wave where they mean the same thing:
///
/// ```toml
/// spectrum = "jonswap"   # or "pierson_moskowitz"
/// gamma = 3.3            # JONSWAP only; default 3.3
/// amplitude = 0.1        # significant amplitude A_s = 2 √m0
/// omega = 0.85           # peak frequency ω_p
/// components = 128       # default 128
/// ramp_time = 10.0       # default 0
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SeaStateKeys", into = "SeaStateKeys")]
pub struct SeaState {
    /// Spectrum shape.
    pub spectrum: Spectrum,
    /// Significant amplitude A_s = 2 √m0 of the moment (plant units; key `amplitude`):
    /// half the ITTC significant height H_s = 4 √m0, the amplitude of the significant wave.
    pub significant_amplitude: f64,
    /// Peak frequency ω_p (plant units: ratio to the natural roll frequency; key `omega`).
    pub peak_omega: f64,
    /// Number of components N (1 ≤ N ≤ [`MAX_COMPONENTS`]).
    pub components: u32,
    /// Ramp-in time (as [`RegularWave::ramp_time`]), shared by every component.
    pub ramp_time: f64,
}

/// The study-file form of a [`Spectrum`].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpectrumKeys {
    spectrum: SpectrumName,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
}

#[derive(Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum SpectrumName {
    PiersonMoskowitz,
    Jonswap,
}

impl TryFrom<SpectrumKeys> for Spectrum {
    type Error = ParamError;

    fn try_from(k: SpectrumKeys) -> Result<Self, ParamError> {
        match (k.spectrum, k.gamma) {
            (SpectrumName::PiersonMoskowitz, None) => Ok(Self::PiersonMoskowitz),
            (SpectrumName::PiersonMoskowitz, Some(g)) => Err(ParamError::invalid(
                "gamma",
                g.to_string(),
                "no gamma with spectrum = \"pierson_moskowitz\" (it is JONSWAP's)",
            )),
            (SpectrumName::Jonswap, g) => Ok(Self::Jonswap {
                gamma: g.unwrap_or(JONSWAP_GAMMA),
            }),
        }
    }
}

impl From<Spectrum> for SpectrumKeys {
    fn from(s: Spectrum) -> Self {
        match s {
            Spectrum::PiersonMoskowitz => Self {
                spectrum: SpectrumName::PiersonMoskowitz,
                gamma: None,
            },
            Spectrum::Jonswap { gamma } => Self {
                spectrum: SpectrumName::Jonswap,
                gamma: Some(gamma),
            },
        }
    }
}

/// The flat study-file form of a [`SeaState`] (no `#[serde(flatten)]` of the spectrum's
/// keys: it would disable `deny_unknown_fields`).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SeaStateKeys {
    spectrum: SpectrumName,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
    amplitude: f64,
    omega: f64,
    #[serde(default = "default_components")]
    components: u32,
    #[serde(default)]
    ramp_time: f64,
}

fn default_components() -> u32 {
    128
}

impl TryFrom<SeaStateKeys> for SeaState {
    type Error = ParamError;

    fn try_from(k: SeaStateKeys) -> Result<Self, ParamError> {
        Ok(Self {
            spectrum: Spectrum::try_from(SpectrumKeys {
                spectrum: k.spectrum,
                gamma: k.gamma,
            })?,
            significant_amplitude: k.amplitude,
            peak_omega: k.omega,
            components: k.components,
            ramp_time: k.ramp_time,
        })
    }
}

impl From<SeaState> for SeaStateKeys {
    fn from(s: SeaState) -> Self {
        let SpectrumKeys { spectrum, gamma } = s.spectrum.into();
        Self {
            spectrum,
            gamma,
            amplitude: s.significant_amplitude,
            omega: s.peak_omega,
            components: s.components,
            ramp_time: s.ramp_time,
        }
    }
}

impl SeaState {
    /// Checks the sea's parameters; `prefix` (e.g. `"wave"`) names the keys in errors.
    ///
    /// A_s = 0 is accepted (a calm sea); ω_p must be positive, γ finite and ≥ 1, and
    /// 1 ≤ N ≤ [`MAX_COMPONENTS`].
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        check_above(
            &format!("{prefix}.amplitude"),
            self.significant_amplitude,
            0.0,
            true,
        )?;
        check_above(&format!("{prefix}.omega"), self.peak_omega, 0.0, false)?;
        if let Spectrum::Jonswap { gamma } = self.spectrum {
            check_above(&format!("{prefix}.gamma"), gamma, 1.0, true)?;
        }
        if !(1..=MAX_COMPONENTS).contains(&self.components) {
            return Err(ParamError::range(
                format!("{prefix}.components"),
                f64::from(self.components),
                format!("a whole number in [1, {MAX_COMPONENTS}]"),
            ));
        }
        check_above(&format!("{prefix}.ramp_time"), self.ramp_time, 0.0, true)
    }

    /// The band [ω_p/2, 5 ω_p] the components cover.
    ///
    /// The Pierson–Moskowitz energy below x ω_p is exp(−5/4 x⁻⁴) of m0 (the shape
    /// integrates in closed form), so the cut drops e⁻²⁰ ≈ 2·10⁻⁹ of m0 below the band
    /// and 1 − e^(−1/500) ≈ 0.20 % above it; JONSWAP, whose extra energy is all near ω_p,
    /// drops less (0.13 % at γ = 3.3). The band is renormalised to hold all of m0.
    pub fn band(&self) -> (f64, f64) {
        (BAND_LO * self.peak_omega, BAND_HI * self.peak_omega)
    }

    /// The spectrum S(ω), zero outside [`band`](Self::band), normalised so that
    /// ∫_band S dω = (A_s/2)² = m0.
    ///
    /// The normalising integral is ω_p times the unit band's (the shape depends on ω/ω_p
    /// only), which is computed by composite Simpson quadrature (4096 intervals either
    /// side of the peak, where JONSWAP's σ jumps; a relative error below 10⁻¹¹) once per
    /// spectrum and thread.
    pub fn density(&self, omega: f64) -> f64 {
        self.density_with(omega, self.normalisation())
    }

    /// The variance m0 = (A_s/2)² of the moment.
    pub fn variance(&self) -> f64 {
        0.25 * self.significant_amplitude * self.significant_amplitude
    }

    /// The highest frequency any component can have (the band's upper end), for the check
    /// that the time step resolves the record.
    pub fn highest_omega(&self) -> f64 {
        self.band().1
    }

    /// The components of one sample's record.
    ///
    /// The band is split into N equal bins of width Δω; component i has its frequency
    /// ω_i drawn uniformly within bin i (so frequencies are unevenly spaced, distinct, and
    /// the record does not repeat), amplitude a_i = √(2 S(ω_i) Δω) and phase φ_i uniform
    /// in [0, 2π). Because ω_i is uniform in its bin, E[S(ω_i) Δω] = ∫_bin S, so the
    /// record's variance Σ a_i²/2 is m0 in expectation (stratified sampling of the
    /// integral). Component i uses the uniforms `2i` (jitter) and `2i + 1` (phase) of
    /// `stream`; each component carries the sea's `ramp_time`.
    pub fn realize(&self, stream: &Stream) -> Vec<RegularWave> {
        self.realize_normalised(stream, self.normalisation())
    }

    /// [`realize`](Self::realize) with the sea's [`normalisation`](Self::normalisation)
    /// computed once for many samples of the same sea state.
    pub fn realize_normalised(&self, stream: &Stream, norm: f64) -> Vec<RegularWave> {
        let (lo, hi) = self.band();
        let width = (hi - lo) / f64::from(self.components);
        (0..self.components)
            .map(|i| {
                let omega = lo + (f64::from(i) + stream.uniform(2 * i)) * width;
                RegularWave {
                    amplitude: (2.0 * self.density_with(omega, norm) * width).sqrt(),
                    omega,
                    phase: std::f64::consts::TAU * stream.uniform(2 * i + 1),
                    ramp_time: self.ramp_time,
                }
            })
            .collect()
    }

    /// Standard normal inputs per component of a record of `model` in subset simulation
    /// ([`SeaState::realize_inputs`]): 2 for random phases, 3 for random amplitudes, none
    /// for a Markov sea (its record is not a function of finitely many inputs).
    pub fn inputs_per_component(model: SeaModel) -> usize {
        match model {
            SeaModel::RandomPhase => 2,
            SeaModel::RandomAmplitude => 3,
            SeaModel::Markov => 0,
        }
    }

    /// The record as a function of standard normal inputs `z` (length `components` ×
    /// [`SeaState::inputs_per_component`]), with the same law as the record the sample's
    /// streams draw, so that subset simulation can move through it with a
    /// law-preserving Markov chain (`crate::subset`).
    ///
    /// - Random phases (`z = [j₀, φ₀, j₁, φ₁, …]`): component i has ω_i = lo + (i +
    ///   Φ(j_i)) Δω, a_i = √(2 S(ω_i) Δω) and phase 2π Φ(φ_i), [`realize`](Self::realize)'s
    ///   law since Φ(Z) is uniform.
    /// - Random amplitudes (`z = [j₀, c₀, s₀, …]`): ω_i as above, and the Gaussian Fourier
    ///   coefficients a_i sin(ω t + φ_i) = √v_i (s_i sin ω_i t + c_i cos ω_i t), i.e.
    ///   a_i = √v_i √(c_i² + s_i²), φ_i = atan2(c_i, s_i): a Rayleigh amplitude √(2 v_i)
    ///   √E with E ~ Exp(1) (as c² + s² ~ 2 E) and a uniform phase, independent of each
    ///   other, which is [`crate::realize_random_amplitude`]'s law. `bins` are the bin
    ///   variances v_i ([`crate::bin_variances`]).
    ///
    /// `norm` is the random-phase sea's [`normalisation`](Self::normalisation).
    pub fn realize_inputs(
        &self,
        model: SeaModel,
        z: &[f64],
        norm: f64,
        bins: &[f64],
    ) -> Vec<RegularWave> {
        let per = Self::inputs_per_component(model);
        debug_assert_eq!(z.len(), per * self.components as usize);
        let (lo, hi) = self.band();
        let width = (hi - lo) / f64::from(self.components);
        (0..self.components as usize)
            .map(|i| {
                let zi = &z[per * i..per * (i + 1)];
                let omega = lo + (i as f64 + crate::dist::normal_cdf(zi[0])) * width;
                let (amplitude, phase) = match model {
                    SeaModel::RandomAmplitude => {
                        let (c, s) = (zi[1], zi[2]);
                        (bins[i].sqrt() * libm::hypot(c, s), libm::atan2(c, s))
                    }
                    _ => (
                        (2.0 * self.density_with(omega, norm) * width).sqrt(),
                        std::f64::consts::TAU * crate::dist::normal_cdf(zi[1]),
                    ),
                };
                RegularWave {
                    amplitude,
                    omega,
                    phase,
                    ramp_time: self.ramp_time,
                }
            })
            .collect()
    }

    /// The moment of a realised record at time t, evaluated directly (reference, not hot
    /// path): ramp × Σ a_i sin(ω_i t + φ_i), summed in component order.
    pub fn moment(record: &[RegularWave], t: f64) -> f64 {
        record.iter().map(|w| w.moment(t)).sum()
    }

    /// m0 / ∫_band shape: the factor that turns the shape into S.
    pub fn normalisation(&self) -> f64 {
        self.variance() / self.shape_integral()
    }

    /// ∫_band shape dω = ω_p ∫_unit band shape(x, 1) dx
    /// ([`Spectrum::unit_band_integral`]).
    fn shape_integral(&self) -> f64 {
        self.peak_omega * self.spectrum.unit_band_integral()
    }

    fn density_with(&self, omega: f64, norm: f64) -> f64 {
        let (lo, hi) = self.band();
        if (lo..=hi).contains(&omega) {
            norm * self.spectrum.shape(omega, self.peak_omega)
        } else {
            0.0
        }
    }
}

/// Composite Simpson rule with `n` (even) intervals, summed in index order.
pub(crate) fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let inner = (1..n).fold(0.0, |s, k| {
        let w = if k % 2 == 1 { 4.0 } else { 2.0 };
        s + w * f(a + k as f64 * h)
    });
    (f(a) + inner + f(b)) * h / 3.0
}

/// An irregular sea on lanes: one exact rotor per component, summed, then ramped.
pub(crate) struct SeaLanes<L> {
    rotors: Vec<WaveRotor<L>>,
    /// The sum at the rotors' current angle (the end of the last step), if known.
    current: Option<L>,
    ramp: RampLanes<L>,
}

impl<L: Lane> SeaLanes<L> {
    /// The sea of each lane from its components `records` and ramps `ramps`.
    pub(crate) fn new(records: &[Vec<RegularWave>], ramps: &[RegularWave], dt: f64) -> Self {
        let n = records[0].len();
        let rotors = (0..n)
            .map(|k| {
                let comp: Vec<RegularWave> = records.iter().map(|r| r[k]).collect();
                WaveRotor::new(&comp, dt)
            })
            .collect();
        Self {
            rotors,
            current: None,
            ramp: RampLanes::new(ramps, dt),
        }
    }

    #[inline(always)]
    fn sum(&self) -> L {
        self.rotors
            .iter()
            .fold(L::splat(0.0), |s, r| r.add_unramped_moment(s))
    }

    /// Advances every rotor by half a step and sums the components there (one pass).
    #[inline(always)]
    fn advance_and_sum(&mut self) -> L {
        let mut s = L::splat(0.0);
        for r in &mut self.rotors {
            r.advance_half_step();
            s = r.add_unramped_moment(s);
        }
        s
    }

    /// The summed moment at t, t + h/2 and t + h of step `n`.
    #[inline(always)]
    pub(crate) fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        if n.is_multiple_of(ANCHOR_STEPS) {
            for r in &mut self.rotors {
                r.anchor(t);
            }
            self.current = None;
        }
        // The end of one step is the start of the next: the same rotor state, the same sum.
        let s0 = match self.current {
            Some(s) => s,
            None => self.sum(),
        };
        let s1 = self.advance_and_sum();
        let s2 = self.advance_and_sum();
        self.current = Some(s2);
        self.ramp.apply(t, [s0, s1, s2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Purpose;

    fn sea(spectrum: Spectrum) -> SeaState {
        SeaState {
            spectrum,
            significant_amplitude: 0.2,
            peak_omega: 0.85,
            components: 64,
            ramp_time: 0.0,
        }
    }

    const JONSWAP: Spectrum = Spectrum::Jonswap { gamma: 3.3 };

    #[test]
    fn record_variance_matches_spectrum_within_sampling_error() {
        let s = sea(JONSWAP);
        let m0 = s.variance();
        let n = 400u32;
        // Two estimators per realisation, both unbiased for m0 (phases uniform, ω_i
        // uniform within bins): the infinite-time variance Σ a_i²/2, and the mean of
        // moment(t)² over a finite window sampled every 0.25 (the cross and 2ω terms
        // have zero mean over the random phases, whatever the window or sampling).
        let (mut inf, mut win) = (Vec::new(), Vec::new());
        for k in 0..n {
            let rec = s.realize(&Stream::new(9, 0, k, Purpose::SeaPhases));
            inf.push(
                rec.iter()
                    .map(|w| 0.5 * w.amplitude * w.amplitude)
                    .sum::<f64>(),
            );
            let times = 2000;
            let sq: f64 = (0..times)
                .map(|j| SeaState::moment(&rec, 0.25 * f64::from(j)).powi(2))
                .sum();
            win.push(sq / f64::from(times));
        }
        for (name, xs) in [("infinite-time", &inf), ("windowed", &win)] {
            let mean = xs.iter().sum::<f64>() / f64::from(n);
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f64::from(n - 1);
            let se = (var / f64::from(n)).sqrt();
            // 4 standard errors of the mean of 400 realisations: a false alarm about
            // once in 16 000 seeds. se/m0 is 0.25 % and 0.33 % for the two estimators
            // (the narrow JONSWAP peak spans about one bin, so bins near it vary most),
            // so an error of 1.5 % in m0 is caught; a wrong factor in a_i or S is 50 %.
            assert!(
                (mean - m0).abs() < 4.0 * se,
                "{name}: mean {mean} vs m0 {m0}, se {se}"
            );
            assert!(
                se < 0.005 * m0,
                "{name}: se {se} too large to resolve 2 % errors"
            );
        }
    }

    #[test]
    fn density_integrates_to_the_variance_over_the_band() {
        // Pierson–Moskowitz: ∫_lo^hi x⁻⁵ exp(−5/4 x⁻⁴) dω = ω_p (e^(−5/4 (ω_p/hi)⁴) −
        // e^(−5/4 (ω_p/lo)⁴)) / 5 in closed form, so S must equal m0 · shape / that.
        let pm = sea(Spectrum::PiersonMoskowitz);
        let (lo, hi) = pm.band();
        let p = pm.peak_omega;
        let exact = p * ((-1.25 * (p / hi).powi(4)).exp() - (-1.25 * (p / lo).powi(4)).exp()) / 5.0;
        for w in [0.5, 0.85, 1.0, 2.0, 4.0] {
            let want = pm.variance() * Spectrum::PiersonMoskowitz.shape(w, p) / exact;
            // Simpson with h = 0.85·0.5/4096 (or 0.85·4/4096) has a relative error of
            // ~1e-12 here (it shrinks 16× per halving: 7e-11 at 2048 intervals); 1e-10
            // leaves room for round-off in 8192 terms.
            assert!(((pm.density(w) - want) / want).abs() < 1e-10, "at {w}");
        }
        // JONSWAP: an independent, 8× finer Simpson rule on the test's own grid (error
        // 8⁴ = 4096× smaller). density(w) is density_with(w, normalisation()); the
        // normalisation is hoisted only to keep the test fast.
        for gamma in [1.0, 3.3, 7.0] {
            let s = sea(Spectrum::Jonswap { gamma });
            let (lo, hi) = s.band();
            let norm = s.normalisation();
            let d = |w| s.density_with(w, norm);
            assert_eq!(d(1.3), s.density(1.3));
            let n = 8 * QUADRATURE_INTERVALS;
            let i = simpson(d, lo, p, n) + simpson(d, p, hi, n);
            assert!(
                ((i - s.variance()) / s.variance()).abs() < 1e-10,
                "γ {gamma}: {i}"
            );
        }
    }

    #[test]
    fn jonswap_with_unit_gamma_is_pierson_moskowitz() {
        let pm = sea(Spectrum::PiersonMoskowitz);
        let j1 = sea(Spectrum::Jonswap { gamma: 1.0 });
        for k in 0..=100 {
            let w = 0.4 + 0.05 * f64::from(k);
            // 1^r = 1 exactly, and both take the same quadrature path.
            assert_eq!(pm.density(w), j1.density(w), "at {w}");
        }
    }

    #[test]
    fn the_band_integral_is_omega_p_times_the_unit_bands() {
        // The band's Simpson rule on [lo, ω_p] ∪ [ω_p, hi] has its nodes at ω_p times the
        // unit rule's, and shape(ω_p x, ω_p) = shape(x, 1) up to the rounding of ω/ω_p:
        // the two sums differ by round-off alone, a few ε per term over 8194 terms of
        // one sign, < 1e-12 relative. The spectra alternate, so a value kept from the
        // last call must belong to the spectrum asked for.
        for spectrum in [
            Spectrum::PiersonMoskowitz,
            Spectrum::Jonswap { gamma: 3.3 },
            Spectrum::PiersonMoskowitz,
            Spectrum::Jonswap { gamma: 7.0 },
            Spectrum::Jonswap { gamma: 3.3 },
        ] {
            for p in [0.3, 0.85, 1.0, 12.5, 19.9] {
                let s = SeaState {
                    peak_omega: p,
                    ..sea(spectrum)
                };
                let (lo, hi) = s.band();
                let f = |w: f64| spectrum.shape(w, p);
                let direct = simpson(f, lo, p, QUADRATURE_INTERVALS)
                    + simpson(f, p, hi, QUADRATURE_INTERVALS);
                let got = s.variance() / s.normalisation();
                assert!(
                    ((got - direct) / direct).abs() < 1e-12,
                    "{spectrum:?} at ω_p = {p}: {got} vs {direct}"
                );
            }
        }
    }

    #[test]
    fn jonswap_peaks_at_omega_p_with_height_gamma_times_normalisation_ratio() {
        let pm = sea(Spectrum::PiersonMoskowitz);
        let j = sea(JONSWAP);
        let p = j.peak_omega;
        for s in [pm, j] {
            let (lo, hi) = s.band();
            let h = 1e-4;
            let best = (0..=((hi - lo) / h) as u32)
                .map(|k| lo + f64::from(k) * h)
                .fold(lo, |b, w| {
                    // S = normalisation × shape: the argmax of the shape is that of S.
                    let f = |w| s.spectrum.shape(w, p);
                    if f(w) > f(b) { w } else { b }
                });
            // The maximum of a grid of spacing h is within h of the true peak.
            assert!((best - p).abs() <= h, "{:?} peaks at {best}", s.spectrum);
        }
        // At ω_p the enhancement is γ^1; both are scaled to the same m0, so the ratio is
        // γ · ∫PM / ∫JONSWAP (integrals of the unnormalised shapes, by the test's own
        // finer rule).
        let (lo, hi) = j.band();
        let n = 8 * QUADRATURE_INTERVALS;
        let int = |sp: Spectrum| {
            simpson(|w| sp.shape(w, p), lo, p, n) + simpson(|w| sp.shape(w, p), p, hi, n)
        };
        let want = 3.3 * int(Spectrum::PiersonMoskowitz) / int(JONSWAP);
        let got = j.density(p) / pm.density(p);
        assert!(((got - want) / want).abs() < 1e-10, "{got} vs {want}");
    }

    #[test]
    fn draws_depend_only_on_the_stream() {
        let s = sea(JONSWAP);
        let a = s.realize(&Stream::new(5, 2, 7, Purpose::SeaPhases));
        assert_eq!(a, s.realize(&Stream::new(5, 2, 7, Purpose::SeaPhases)));
        assert_eq!(a.len(), 64);
        for other in [
            Stream::new(5, 2, 8, Purpose::SeaPhases),
            Stream::new(5, 3, 7, Purpose::SeaPhases),
            Stream::new(6, 2, 7, Purpose::SeaPhases),
            Stream::new(5, 2, 7, Purpose::Draws),
        ] {
            let b = s.realize(&other);
            assert!(
                a.iter()
                    .zip(&b)
                    .all(|(x, y)| x.omega != y.omega && x.phase != y.phase)
            );
        }
    }

    #[test]
    fn frequencies_lie_in_their_bins_and_are_distinct() {
        let s = SeaState {
            components: 500,
            ramp_time: 3.0,
            ..sea(Spectrum::PiersonMoskowitz)
        };
        let (lo, hi) = s.band();
        let width = (hi - lo) / 500.0;
        for k in 0..20 {
            let rec = s.realize(&Stream::new(1, 0, k, Purpose::SeaPhases));
            for (i, w) in rec.iter().enumerate() {
                let bin = lo + i as f64 * width;
                assert!(
                    w.omega > bin && w.omega < bin + width,
                    "ω_{i} = {}",
                    w.omega
                );
                assert!((0.0..std::f64::consts::TAU).contains(&w.phase));
                assert_eq!(w.ramp_time, 3.0);
            }
            assert!(rec.windows(2).all(|p| p[0].omega < p[1].omega));
        }
    }

    #[test]
    fn moment_is_ramped_sum_of_components() {
        let s = SeaState {
            ramp_time: 4.0,
            ..sea(JONSWAP)
        };
        let rec = s.realize(&Stream::new(3, 0, 0, Purpose::SeaPhases));
        assert_eq!(SeaState::moment(&rec, 0.0), 0.0);
        let t = 2.0;
        let direct: f64 = rec
            .iter()
            .map(|w| w.amplitude * libm::sin(w.omega * t + w.phase))
            .sum();
        assert!((SeaState::moment(&rec, t) - 0.5 * direct).abs() < 1e-14);
    }

    #[test]
    fn validate_refuses_bad_values_naming_the_key() {
        let ok = sea(JONSWAP);
        assert_eq!(ok.validate("wave"), Ok(()));
        let calm = SeaState {
            significant_amplitude: 0.0,
            ..ok
        };
        assert_eq!(calm.validate("wave"), Ok(()));
        assert_eq!(calm.density(0.85), 0.0);
        let cases = [
            (
                SeaState {
                    significant_amplitude: -0.1,
                    ..ok
                },
                "wave.amplitude",
            ),
            (
                SeaState {
                    significant_amplitude: f64::NAN,
                    ..ok
                },
                "wave.amplitude",
            ),
            (
                SeaState {
                    peak_omega: 0.0,
                    ..ok
                },
                "wave.omega",
            ),
            (
                SeaState {
                    peak_omega: f64::INFINITY,
                    ..ok
                },
                "wave.omega",
            ),
            (
                SeaState {
                    spectrum: Spectrum::Jonswap { gamma: 0.9 },
                    ..ok
                },
                "wave.gamma",
            ),
            (
                SeaState {
                    spectrum: Spectrum::Jonswap { gamma: f64::NAN },
                    ..ok
                },
                "wave.gamma",
            ),
            (
                SeaState {
                    components: 0,
                    ..ok
                },
                "wave.components",
            ),
            (
                SeaState {
                    components: MAX_COMPONENTS + 1,
                    ..ok
                },
                "wave.components",
            ),
            (
                SeaState {
                    ramp_time: -1.0,
                    ..ok
                },
                "wave.ramp_time",
            ),
        ];
        for (s, key) in cases {
            let msg = s.validate("wave").unwrap_err().to_string();
            assert!(msg.starts_with(&format!("{key} = ")), "{msg}");
        }
    }

    #[test]
    fn study_file_keys_round_trip_and_unknown_keys_are_refused() {
        let s: SeaState = toml::from_str(
            "spectrum = \"jonswap\"\namplitude = 0.1\nomega = 0.85\nramp_time = 10.0",
        )
        .unwrap();
        assert_eq!(
            s.spectrum,
            Spectrum::Jonswap {
                gamma: JONSWAP_GAMMA
            }
        );
        assert_eq!((s.significant_amplitude, s.peak_omega), (0.1, 0.85));
        assert_eq!((s.components, s.ramp_time), (128, 10.0));
        let back: SeaState = toml::from_str(&toml::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        for bad in [
            "spectrum = \"jonswap\"\namplitude = 0.1\nomega = 0.85\nheight = 1.0",
            "spectrum = \"pierson_moskowitz\"\ngamma = 2.0\namplitude = 0.1\nomega = 0.85",
            "spectrum = \"bretschneider\"\namplitude = 0.1\nomega = 0.85",
        ] {
            assert!(toml::from_str::<SeaState>(bad).is_err(), "{bad}");
        }
        let sp: Spectrum = toml::from_str("spectrum = \"jonswap\"\ngamma = 2.0").unwrap();
        assert_eq!(sp, Spectrum::Jonswap { gamma: 2.0 });
        assert!(toml::from_str::<Spectrum>("spectrum = \"jonswap\"\nsigma = 2.0").is_err());
        assert!(
            toml::from_str::<Spectrum>("spectrum = \"pierson_moskowitz\"\ngamma = 2.0").is_err()
        );
    }
}
