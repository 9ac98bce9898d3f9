//! The checks of the rare-event options, part of [`Study::new`](super::Study::new)'s
//! steps (`validate.rs` calls them in order): the seas fit for rare events (white noise,
//! random amplitudes, the Markov sea), exposure mode with its ship time, and sequential
//! sampling. Every error names the key, the value and what was expected.

use crate::error::{ParamError, check_above};
use crate::model::controller::Law;
use crate::model::markov_sea::{FILTER_GAMMA_RANGE, FILTER_ORDERS};
use crate::model::sea::SeaModel;
use crate::model::wave::WaveKind;
use crate::sample::{ExposureSettings, MAX_LEVELS, SimSettings, seconds_per_time_unit};
use crate::study::params::ParamId;
use crate::study::spec::{
    DEFAULT_CORRELATION, DEFAULT_KILL, DEFAULT_P0, Design, Param, RareMethod, StudySpec,
};
use crate::study::validate::Resolved;

/// The sea's keys against each other: white noise has a level S0 and no amplitude,
/// frequency, phase, ramp or model, and no law that feeds the wave forward; every other
/// sea has an amplitude and a frequency; a sea model needs a spectrum and a filter order
/// a Markov sea.
pub(super) fn check_seas(spec: &StudySpec) -> Result<(), ParamError> {
    let w = &spec.wave;
    if w.spectrum == WaveKind::WhiteNoise {
        for (key, p) in [("wave.amplitude", &w.amplitude), ("wave.omega", &w.omega)] {
            if let Some(p) = p {
                return Err(ParamError::invalid(
                    key,
                    p.to_string(),
                    "no wave.amplitude or wave.omega with wave.spectrum = \"white_noise\": white noise has no amplitude or frequency, its level is wave.s0 (the two-sided spectral density)",
                ));
            }
        }
        if w.s0.is_none() {
            return Err(ParamError::missing(
                "wave.s0",
                "the two-sided spectral density S0 of the white-noise moment (wave.spectrum = \"white_noise\"), e.g. wave.s0 = 0.001",
            ));
        }
        for (key, p, why) in [
            (
                "wave.phase",
                &w.phase,
                "no wave.phase with white noise (it has no phase)",
            ),
            (
                "wave.ramp_time",
                &w.ramp_time,
                "no wave.ramp_time with white noise (discard the start with exposure.burn_in)",
            ),
        ] {
            if *p != Param::Fixed(0.0) {
                return Err(ParamError::invalid(key, p.to_string(), why));
            }
        }
        if w.model != SeaModel::RandomPhase {
            return Err(ParamError::invalid(
                "wave.model",
                format!("\"{}\"", w.model.name()),
                "no wave.model with white noise (a model realises a spectrum; white noise is its own)",
            ));
        }
        for (gi, g) in spec.gains.iter().enumerate() {
            if g.law_in(spec) == Law::Paper {
                let key = if g.law.is_some() {
                    format!("gains[{gi}].law")
                } else {
                    "controller.law".to_string()
                };
                return Err(ParamError::invalid(
                    key,
                    "\"paper\"",
                    format!(
                        "law = \"no_feedforward\", \"pd\" or \"off\" with white noise (gain set `{}`): the paper's law feeds the wave moment forward, and white noise has no moment to feed forward",
                        g.name
                    ),
                ));
            }
        }
    } else {
        for (key, p) in [("wave.amplitude", &w.amplitude), ("wave.omega", &w.omega)] {
            if p.is_none() {
                return Err(ParamError::missing(
                    key,
                    "a value, a grid axis or a distribution (only white noise has no wave.amplitude and wave.omega)",
                ));
            }
        }
        if let Some(p) = &w.s0 {
            return Err(ParamError::invalid(
                "wave.s0",
                p.to_string(),
                "no wave.s0 unless wave.spectrum = \"white_noise\" (a spectrum's level is wave.amplitude)",
            ));
        }
    }
    if w.model != SeaModel::RandomPhase && !w.spectrum.has_spectrum() {
        return Err(ParamError::invalid(
            "wave.model",
            format!("\"{}\"", w.model.name()),
            format!(
                "wave.model = \"{}\" only with wave.spectrum = \"jonswap\" or \"pierson_moskowitz\" (it realises a spectrum)",
                w.model.name()
            ),
        ));
    }
    if let Some(o) = w.filter_order {
        if w.model != SeaModel::Markov {
            return Err(ParamError::range(
                "wave.filter_order",
                f64::from(o),
                "no wave.filter_order unless wave.model = \"markov\"",
            ));
        }
        if !FILTER_ORDERS.contains(&o) {
            return Err(ParamError::range(
                "wave.filter_order",
                f64::from(o),
                "a shaping filter of order 2, 4, 6 or 8 (the fitted tables; 8, the default, keeps roll variances within 2 %)",
            ));
        }
    }
    Ok(())
}

/// Exposure mode's settings, checked: a burn-in of whole steps within the record, at
/// most [`MAX_LEVELS`] increasing levels below the capsize threshold, one horizon (in
/// plant units, or in hours with the ship's roll period); no stabilizer-off run and no
/// basin.
pub(super) fn exposure(
    spec: &StudySpec,
    sim: &SimSettings,
) -> Result<Option<ExposureSettings>, ParamError> {
    let Some(e) = &spec.exposure else {
        return Ok(None);
    };
    if e.levels.len() > MAX_LEVELS {
        return Err(ParamError::range(
            "exposure.levels",
            e.levels.len() as f64,
            format!("at most {MAX_LEVELS} levels"),
        ));
    }
    let mut last = f64::NEG_INFINITY;
    for (i, &a) in e.levels.iter().enumerate() {
        if !a.is_finite() || a <= last || a >= sim.capsize_threshold {
            return Err(ParamError::range(
                format!("exposure.levels[{i}]"),
                a,
                format!(
                    "finite roll levels in increasing order, each below sim.capsize_threshold = {}",
                    sim.capsize_threshold
                ),
            ));
        }
        last = a;
    }
    if !(e.burn_in.is_finite() && e.burn_in >= 0.0 && e.burn_in < sim.duration) {
        return Err(ParamError::range(
            "exposure.burn_in",
            e.burn_in,
            format!(
                "a time in [0, sim.duration = {}) (the record's exposure is what follows it)",
                sim.duration
            ),
        ));
    }
    let k = (e.burn_in / sim.dt).round();
    if ((k * sim.dt - e.burn_in) / sim.duration).abs() > 1e-9 {
        return Err(ParamError::NotMultipleOfStep {
            name: "exposure.burn_in".into(),
            value: e.burn_in,
            dt: sim.dt,
        });
    }
    if spec.sim.compare_off {
        return Err(ParamError::invalid(
            "sim.compare_off",
            "true",
            "false in exposure mode: compare the stabilizer on and off with a gain set of law = \"off\", which gets its own cells and rates",
        ));
    }
    if let Some(b) = &spec.basin {
        return Err(ParamError::invalid(
            "basin",
            format!("{{ alpha = {}, rate = {} }}", b.alpha, b.rate),
            "no [basin] in exposure mode (a basin is a grid of short runs from initial states)",
        ));
    }
    let horizon = match (e.horizon, e.horizon_hours) {
        (Some(_), Some(h)) => {
            return Err(ParamError::range(
                "exposure.horizon_hours",
                h,
                "either exposure.horizon (plant time) or exposure.horizon_hours, not both",
            ));
        }
        (Some(h), None) => {
            check_above("exposure.horizon", h, 0.0, false)?;
            Some(h)
        }
        (None, Some(h)) => {
            check_above("exposure.horizon_hours", h, 0.0, false)?;
            let Some(tn) = sim.roll_period else {
                return Err(ParamError::missing(
                    "ship.roll_period",
                    "the natural roll period in seconds, which converts exposure.horizon_hours to plant time",
                ));
            };
            Some(h * 3600.0 / seconds_per_time_unit(tn))
        }
        (None, None) => None,
    };
    Ok(Some(ExposureSettings::new(e.burn_in, &e.levels, horizon)))
}

/// Sequential sampling: whole blocks within the budget `samples`, positive targets and
/// budgets, independent samples (design = "random") and no basin.
pub(super) fn check_sampling(spec: &StudySpec) -> Result<(), ParamError> {
    let Some(s) = &spec.sampling else {
        return Ok(());
    };
    if s.block == 0 {
        return Err(ParamError::range(
            "sampling.block",
            0.0,
            "at least 1 sample per block",
        ));
    }
    if !spec.samples.is_multiple_of(s.block) {
        return Err(ParamError::range(
            "samples",
            spec.samples as f64,
            format!(
                "a whole number of blocks of sampling.block = {} (with [sampling], samples is the budget per cell)",
                s.block
            ),
        ));
    }
    if let Some(r) = s.relative_half_width
        && !(r.is_finite() && r > 0.0 && r <= 1.0)
    {
        return Err(ParamError::range(
            "sampling.relative_half_width",
            r,
            "a fraction in (0, 1] of the estimate, e.g. 0.2 for ±20 %",
        ));
    }
    if let Some(a) = s.absolute_half_width {
        check_above("sampling.absolute_half_width", a, 0.0, false)?;
    }
    if let Some(b) = s.max_sample_steps {
        check_above("sampling.max_sample_steps", b, 0.0, false)?;
    }
    let sequential = s.relative_half_width.is_some()
        || s.absolute_half_width.is_some()
        || s.max_sample_steps.is_some();
    if sequential && spec.design != Design::Random {
        let name = match spec.design {
            Design::Latin => "latin",
            Design::Sobol => "sobol",
            Design::Random => "random",
        };
        return Err(ParamError::invalid(
            "design",
            format!("\"{name}\""),
            "design = \"random\" with sequential sampling: its intervals assume independent samples, and a prefix of a Latin hypercube or a Sobol sequence is not",
        ));
    }
    if sequential && let Some(b) = &spec.basin {
        return Err(ParamError::invalid(
            "basin",
            format!("{{ alpha = {}, rate = {} }}", b.alpha, b.rate),
            "no sequential sampling in a safe-basin study (its samples are a grid of initial states)",
        ));
    }
    Ok(())
}

/// Values the rare-event seas need within narrower ranges: a Markov sea's γ within its
/// tables, and fewer than 2^32 cells for the long-layout random streams.
pub(super) fn ranges(sim: &SimSettings, r: &Resolved, n_cells: f64) -> Result<(), ParamError> {
    if sim.model.sea_model == SeaModel::Markov && sim.model.sea == WaveKind::Jonswap {
        let (lo, hi) = r.bounds(ParamId::Gamma);
        let (glo, ghi) = FILTER_GAMMA_RANGE;
        if lo < glo || hi > ghi {
            let bad = if lo < glo { lo } else { hi };
            return Err(ParamError::range(
                ParamId::Gamma.key(),
                bad,
                format!(
                    "a number in [{glo}, {ghi}] with wave.model = \"markov\" (the range of the fitted filter tables)"
                ),
            ));
        }
    }
    let long_streams = sim.model.sea == WaveKind::WhiteNoise
        || (sim.model.sea.has_spectrum() && sim.model.sea_model != SeaModel::RandomPhase);
    if long_streams && n_cells > f64::from(u32::MAX) {
        let (key, value) = if sim.model.sea == WaveKind::WhiteNoise {
            ("wave.spectrum", "white_noise")
        } else {
            ("wave.model", sim.model.sea_model.name())
        };
        return Err(ParamError::invalid(
            key,
            format!("\"{value}\""),
            format!(
                "a study of fewer than 2^32 cells (this one has {n_cells:e}): the random streams of this sea number the cells in 32 bits"
            ),
        ));
    }
    Ok(())
}

/// Splitting (`[rare]`): its parameters, and only dynamics that are Markov in their
/// state, where a path continued from a copied state with fresh noise has the right law.
/// Each refusal says why and what to use instead.
pub(super) fn check_rare(spec: &StudySpec, sim: &SimSettings) -> Result<(), ParamError> {
    let Some(r) = &spec.rare else {
        return Ok(());
    };
    if spec.samples < 2 {
        return Err(ParamError::range(
            "samples",
            spec.samples as f64,
            "at least 2 (with [rare], samples is the replicas N of each splitting run)",
        ));
    }
    match r.method {
        RareMethod::Splitting => {
            for (key, v) in [("rare.p0", r.p0), ("rare.correlation", r.correlation)] {
                if let Some(v) = v {
                    return Err(ParamError::invalid(
                        key,
                        v.to_string(),
                        format!(
                            "no {key} with rare.method = \"splitting\" (it belongs to method = \"subset\"; splitting's levels are set by rare.kill)"
                        ),
                    ));
                }
            }
            let kill = r.kill.unwrap_or(DEFAULT_KILL);
            if kill == 0 || kill >= spec.samples {
                return Err(ParamError::range(
                    "rare.kill",
                    kill as f64,
                    format!(
                        "1 to samples − 1 = {} (the replicas killed per iteration)",
                        spec.samples - 1
                    ),
                ));
            }
        }
        RareMethod::Subset => {
            if let Some(k) = r.kill {
                return Err(ParamError::invalid(
                    "rare.kill",
                    k.to_string(),
                    "no rare.kill with rare.method = \"subset\" (its levels are set by rare.p0, the conditional probability of each)",
                ));
            }
            let p0 = r.p0.unwrap_or(DEFAULT_P0);
            let seeds = p0 * spec.samples as f64;
            if !(p0 > 0.0 && p0 <= 0.5) || seeds.fract() != 0.0 || seeds < 1.0 {
                return Err(ParamError::range(
                    "rare.p0",
                    p0,
                    format!(
                        "a fraction in (0, 0.5] with samples × p0 a whole number of at least 1 (samples = {}; e.g. 0.1)",
                        spec.samples
                    ),
                ));
            }
            let rho = r.correlation.unwrap_or(DEFAULT_CORRELATION);
            if !(0.0..1.0).contains(&rho) {
                return Err(ParamError::range(
                    "rare.correlation",
                    rho,
                    "a correlation in [0, 1) for the pCN moves z' = ρ z + √(1 − ρ²) ξ (0.95 by default; higher accepts more and moves less)",
                ));
            }
        }
    }
    if r.runs < 2 {
        return Err(ParamError::range(
            "rare.runs",
            r.runs as f64,
            "at least 2 independent runs (their spread gives the interval)",
        ));
    }
    if r.block == 0 || !r.runs.is_multiple_of(r.block) {
        return Err(ParamError::range(
            "rare.block",
            r.block as f64,
            format!("a divisor of rare.runs = {} (runs per block)", r.runs),
        ));
    }
    if r.runs.saturating_mul(spec.samples) > u64::from(u32::MAX) {
        return Err(ParamError::range(
            "rare.runs",
            r.runs as f64,
            "rare.runs × samples at most 4294967295 (each run's replicas are samples of the cell)",
        ));
    }
    if let Some(h) = r.relative_half_width {
        check_above("rare.relative_half_width", h, 0.0, false)?;
    }
    if r.max_iterations == 0 {
        return Err(ParamError::range("rare.max_iterations", 0.0, "at least 1"));
    }
    let w = &spec.wave;
    let noisy_control = !matches!(
        sim.control,
        crate::model::controller::ControlMode::Continuous
    ) && (spec.controller.noise_alpha != Param::Fixed(0.0)
        || spec.controller.noise_rate != Param::Fixed(0.0));
    match w.spectrum {
        _ if r.method == RareMethod::Subset => check_subset_sea(spec, noisy_control)?,
        WaveKind::WhiteNoise => {}
        k if k.is_irregular() && w.model == SeaModel::Markov => {}
        k if k.is_irregular() => {
            return Err(ParamError::invalid(
                "wave.model",
                format!("\"{}\"", w.model.name()),
                "wave.model = \"markov\" with [rare]: splitting continues a path from its state with fresh noise, and a sum of spectral components has no noise to renew (its future is fixed by its phases and amplitudes, so it is not a Markov process)",
            ));
        }
        _ if noisy_control => {}
        _ => {
            return Err(ParamError::invalid(
                "wave.spectrum",
                format!("\"{}\"", w.spectrum.name()),
                "a random sea with [rare]: wave.spectrum = \"white_noise\", or a spectrum with wave.model = \"markov\", or a digital controller with measurement noise (a regular wave alone is deterministic: there is nothing rare to sample)",
            ));
        }
    }
    if let Some(wind) = &spec.wind
        && wind.gust == crate::study::spec::GustKind::Davenport
    {
        return Err(ParamError::invalid(
            "wind.gust",
            "\"davenport\"",
            "no Davenport gust with [rare]: its record is a sum of components fixed at the start, not a Markov process (a steady lever or a step gust is fine)",
        ));
    }
    if let Some(p) = &spec.parametric
        && !p.envelope.is_regular()
    {
        return Err(ParamError::invalid(
            "parametric.envelope",
            "an irregular envelope",
            "parametric.envelope = \"regular\" with [rare]: an irregular envelope follows a sum of components fixed at the start, not a Markov process",
        ));
    }
    if sim.model.compare_off {
        return Err(ParamError::invalid(
            "sim.compare_off",
            "true",
            "no stabilizer-off comparison with [rare]: run the study again with controller.law = \"off\"",
        ));
    }
    if spec.sampling.is_some() {
        return Err(ParamError::invalid(
            "sampling",
            "a [sampling] section",
            "either [sampling] (counting) or [rare] (splitting), not both",
        ));
    }
    if spec.basin.is_some() {
        return Err(ParamError::invalid(
            "basin",
            "a [basin] section",
            "no safe-basin grid with [rare]",
        ));
    }
    if spec.design != Design::Random {
        return Err(ParamError::invalid(
            "design",
            format!("{:?}", spec.design).to_lowercase(),
            "design = \"random\" with [rare]: the runs must be independent",
        ));
    }
    if let Some(e) = &sim.exposure
        && !e.levels().is_empty()
    {
        return Err(ParamError::invalid(
            "exposure.levels",
            format!("{:?}", e.levels()),
            "no up-crossing levels with [rare] (splitting's levels are its own; the burn-in and the horizon apply)",
        ));
    }
    // A branch's counters leave 32 bits to the block: a Markov sea draws up to 8 blocks
    // per step.
    if r.method == RareMethod::Subset {
        return Ok(());
    }
    let blocks = sim.run_steps().saturating_mul(8);
    if blocks >= 1 << 32 {
        return Err(ParamError::range(
            "sim.duration",
            sim.duration,
            format!(
                "at most {} steps with [rare] (sim.duration / sim.dt)",
                (1u64 << 32) / 8 - 1
            ),
        ));
    }
    Ok(())
}

/// Subset simulation's sea: a spectral sea of components (random phases or random
/// amplitudes), whose record is a function of standard normal inputs, and nothing else
/// random in a sample's run (a digital controller's noise would make the score of an
/// input random).
fn check_subset_sea(spec: &StudySpec, noisy_control: bool) -> Result<(), ParamError> {
    let w = &spec.wave;
    if w.spectrum == WaveKind::WhiteNoise
        || (w.spectrum.is_irregular() && w.model == SeaModel::Markov)
    {
        let (key, value) = if w.spectrum == WaveKind::WhiteNoise {
            ("wave.spectrum", "white_noise")
        } else {
            ("wave.model", "markov")
        };
        return Err(ParamError::invalid(
            key,
            format!("\"{value}\""),
            "wave.model = \"random_phase\" or \"random_amplitude\" with rare.method = \"subset\": its inputs are a spectral sea's components; a Markov sea or white noise has fresh noise at every step, for which use rare.method = \"splitting\"",
        ));
    }
    if !w.spectrum.is_irregular() {
        return Err(ParamError::invalid(
            "wave.spectrum",
            format!("\"{}\"", w.spectrum.name()),
            "a spectrum (\"jonswap\" or \"pierson_moskowitz\") with rare.method = \"subset\": its inputs are the sea's components, and a regular wave has none",
        ));
    }
    if noisy_control {
        let (key, p) = if spec.controller.noise_alpha != Param::Fixed(0.0) {
            ("controller.noise_alpha", &spec.controller.noise_alpha)
        } else {
            ("controller.noise_rate", &spec.controller.noise_rate)
        };
        return Err(ParamError::invalid(
            key,
            p.to_string(),
            "no measurement noise with rare.method = \"subset\": the score of an input must be a function of it (use rare.method = \"splitting\" with a Markov sea for noisy control)",
        ));
    }
    Ok(())
}

/// Subset simulation's inputs are the sea's components only: no parameter drawn per
/// sample (a drawn parameter would be an input the chains do not move).
pub(super) fn check_subset_inputs(spec: &StudySpec, r: &Resolved) -> Result<(), ParamError> {
    if spec
        .rare
        .as_ref()
        .is_none_or(|x| x.method != RareMethod::Subset)
    {
        return Ok(());
    }
    if let Some(id) = r.dims.first() {
        return Err(ParamError::invalid(
            id.key(),
            "a distribution",
            "a fixed value or a grid axis with rare.method = \"subset\": its inputs are the sea's components, and the probability is per cell (put the parameter on an axis)",
        ));
    }
    Ok(())
}
