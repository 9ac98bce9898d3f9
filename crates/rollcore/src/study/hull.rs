//! The checks of a study's hull beyond the paper's plant: the ship section and its
//! scaling, the restoring curves (the true one and the controller's), the capsize
//! thresholds on both sides, parametric roll, wind, and the SI twins of plant-unit keys.
//! [`super::validate`] calls them in its order; every error names the key, the value
//! and what was expected.

use crate::error::{ParamError, check_above, short};
use crate::model::controller::Law;
use crate::model::hull::{Envelope, Gust, HullModel, Modulation};
use crate::model::restoring::RestoringCurve;
use crate::model::sea::{MAX_COMPONENTS, SeaModel};
use crate::model::ship::{ShipCurve, ShipData, ShipPlant, ShipScales};
use crate::study::params::{PARAMS, ParamDefault, ParamId};
use crate::study::spec::{
    CurvePreset, EnvelopeName, EnvelopeSpec, GustKind, GzSpec, Param, RestoringSpec, ShipPreset,
    StudySpec,
};

/// Components of a Davenport gust record when a study does not say.
pub const DEFAULT_GUST_COMPONENTS: u32 = 64;

/// A plant-units curve as written (`key` names it in errors).
pub(super) fn curve_of(r: &RestoringSpec, key: &str) -> Result<RestoringCurve, ParamError> {
    match r {
        RestoringSpec::Preset(CurvePreset::Escape) => Ok(RestoringCurve::escape()),
        RestoringSpec::Preset(CurvePreset::Softening) => Ok(RestoringCurve::softening()),
        RestoringSpec::Preset(CurvePreset::Linear) => Ok(RestoringCurve::linear()),
        RestoringSpec::Curve(t) => match (&t.polynomial, &t.alpha, &t.r) {
            (Some(c), None, None) => {
                if let Some(s) = t.symmetric {
                    return Err(ParamError::invalid(
                        format!("{key}.symmetric"),
                        s.to_string(),
                        "no symmetric with a polynomial (it is what its coefficients make it)",
                    ));
                }
                RestoringCurve::polynomial(c, &format!("{key}.polynomial"))
            }
            (None, Some(a), Some(v)) => RestoringCurve::table(a, v, t.symmetric, key),
            (None, Some(_), None) => Err(ParamError::invalid(
                format!("{key}.r"),
                "absent",
                "the table's values r beside its angles alpha",
            )),
            (None, None, Some(_)) => Err(ParamError::invalid(
                format!("{key}.alpha"),
                "absent",
                "the table's angles alpha beside its values r",
            )),
            (None, None, None) => Err(ParamError::invalid(
                key,
                "{}",
                "a table { alpha = [...], r = [...] } or { polynomial = [c2, c3, ...] }",
            )),
            (Some(_), _, _) => Err(ParamError::invalid(
                format!("{key}.polynomial"),
                "a polynomial beside a table",
                "either { polynomial = [...] } or { alpha = [...], r = [...] }, not both",
            )),
        },
    }
}

/// The ship's plant: scales and curve from `[ship]`.
fn ship_plant(spec: &StudySpec) -> Result<Option<ShipPlant>, ParamError> {
    let Some(sh) = &spec.ship else {
        return Ok(None);
    };
    let keys = sh.plant_keys();
    if keys.is_empty() {
        // A ship given by its roll period only: the time unit, and a plant in plant units.
        return match sh.roll_period {
            None => Err(ParamError::missing(
                "ship.roll_period",
                "the ship's natural roll period in seconds (or its plant: ship.displacement, ship.gm and ship.gz)",
            )),
            Some(t) => check_above("ship.roll_period", t, 0.0, false).map(|()| None),
        };
    }
    let need = |key: &str, value: Option<f64>, what: &str| {
        value.ok_or_else(|| {
            ParamError::missing(
                key,
                format!(
                    "{what}, which the ship's plant needs beside {}",
                    keys.join(", ")
                ),
            )
        })
    };
    let data = ShipData {
        displacement_t: need(
            "ship.displacement",
            sh.displacement,
            "the displacement in tonnes",
        )?,
        gm_m: need("ship.gm", sh.gm, "the metacentric height GM in metres")?,
        roll_period_s: sh.roll_period,
        roll_inertia_kgm2: sh.roll_inertia,
        roll_gyradius_m: sh.roll_gyradius,
    };
    let curve = match (&sh.gz, sh.restoring, sh.vanishing_angle_deg) {
        (Some(gz), None, None) => gz_curve(gz)?,
        (None, Some(preset), Some(v)) => match preset {
            ShipPreset::Escape => ShipCurve::Escape { vanishing_deg: v },
            ShipPreset::Softening => ShipCurve::Softening { vanishing_deg: v },
        },
        (None, Some(p), None) => {
            return Err(ParamError::invalid(
                "ship.vanishing_angle_deg",
                "absent",
                format!(
                    "the angle of vanishing stability (degrees) that scales ship.restoring = \"{}\"",
                    preset_name(p)
                ),
            ));
        }
        (Some(_), Some(p), _) => {
            return Err(ParamError::invalid(
                "ship.restoring",
                format!("\"{}\"", preset_name(p)),
                "either ship.gz (the ship's GZ curve) or ship.restoring (a preset), not both",
            ));
        }
        (_, None, Some(v)) => {
            return Err(ParamError::range(
                "ship.vanishing_angle_deg",
                v,
                "no vanishing angle without ship.restoring = \"escape\" or \"softening\" (a GZ table has its own)",
            ));
        }
        (None, None, None) => {
            return Err(ParamError::invalid(
                "ship.gz",
                "absent",
                "the ship's GZ curve, { angle_deg = [...], gz_m = [...] } (or { csv = \"file\" }, { polynomial_rad = [...] }), or a preset ship.restoring with ship.vanishing_angle_deg",
            ));
        }
    };
    data.plant(&curve, "ship.").map(Some)
}

fn preset_name(p: ShipPreset) -> &'static str {
    match p {
        ShipPreset::Escape => "escape",
        ShipPreset::Softening => "softening",
    }
}

fn gz_curve(gz: &GzSpec) -> Result<ShipCurve<'_>, ParamError> {
    match (&gz.angle_deg, &gz.gz_m, &gz.csv, &gz.polynomial_rad) {
        (Some(a), Some(g), None, None) => Ok(ShipCurve::Table {
            angle_deg: a,
            gz_m: g,
            symmetric: gz.symmetric,
        }),
        (None, None, None, Some(p)) => {
            if let Some(s) = gz.symmetric {
                return Err(ParamError::invalid(
                    "ship.gz.symmetric",
                    s.to_string(),
                    "no symmetric with a polynomial",
                ));
            }
            Ok(ShipCurve::Polynomial(p))
        }
        (None, None, Some(path), None) => Err(ParamError::invalid(
            "ship.gz.csv",
            format!("\"{path}\""),
            "a table the front end has read (rollcli and rollpy read a path relative to the study file; a study given as text or a dict needs the table inline)",
        )),
        (Some(_), None, None, None) => Err(ParamError::invalid(
            "ship.gz.gz_m",
            "absent",
            "the righting levers GZ (m) beside ship.gz.angle_deg",
        )),
        (None, Some(_), None, None) => Err(ParamError::invalid(
            "ship.gz.angle_deg",
            "absent",
            "the heel angles (degrees) beside ship.gz.gz_m",
        )),
        _ => Err(ParamError::invalid(
            "ship.gz",
            "more than one form",
            "one of { angle_deg = [...], gz_m = [...] }, { csv = \"file\" } or { polynomial_rad = [...] }",
        )),
    }
}

/// The hull of a study: its curve (from `[ship]` or `plant.restoring`), the
/// controller's knowledge of it, the modulation and the wind.
pub(super) fn hull_model(spec: &StudySpec) -> Result<HullModel, ParamError> {
    let ship = ship_plant(spec)?;
    let curve = match (&ship, &spec.plant.restoring) {
        (Some(_), Some(_)) => {
            return Err(ParamError::invalid(
                "plant.restoring",
                "given",
                "no plant.restoring with [ship]: the ship's curve is ship.gz (or ship.restoring), in degrees and metres",
            ));
        }
        (Some(p), None) => p.curve.clone(),
        (None, Some(r)) => curve_of(r, "plant.restoring")?,
        (None, None) => RestoringCurve::escape(),
    };
    let estimate = spec
        .estimate
        .restoring
        .as_ref()
        .map(|r| curve_of(r, "estimate.restoring"))
        .transpose()?;
    let e = &spec.estimate;
    if let (Some(g), None) = (&e.gm_error, &ship) {
        return Err(ParamError::invalid(
            "estimate.gm_error",
            g.to_string(),
            "a [ship]: a GM error corrects the curve by e sin(φ) GM, which needs the ship's angle unit (use estimate.gz_scale_error in plant units)",
        ));
    }
    let (modulation, envelope) = match &spec.parametric {
        None => (Modulation::None, Envelope::Regular),
        Some(p) => {
            if p.modulation == Modulation::None {
                return Err(ParamError::invalid(
                    "parametric.modulation",
                    "\"none\"",
                    "\"curve\" or \"linear\" (leave out [parametric] for no modulation)",
                ));
            }
            let envelope = match &p.envelope {
                EnvelopeSpec::Regular | EnvelopeSpec::Named(EnvelopeName::Regular) => {
                    Envelope::Regular
                }
                EnvelopeSpec::Named(EnvelopeName::Wave) => Envelope::Wave,
                EnvelopeSpec::Sea(s) => {
                    if !(1..=MAX_COMPONENTS).contains(&s.components) {
                        return Err(ParamError::range(
                            "parametric.envelope.components",
                            f64::from(s.components),
                            format!("1 to {MAX_COMPONENTS} spectral components"),
                        ));
                    }
                    Envelope::Sea {
                        spectrum: s.spectrum,
                        components: s.components,
                    }
                }
            };
            (p.modulation, envelope)
        }
    };
    let sh = spec.ship.as_ref();
    // A coefficient named at its default, a fixed 0, leaves the paper's plant (and its
    // kernel, hence its bits): only a value that can differ from 0 makes the option.
    let nonlinear_damping = in_use(&spec.plant.beta2)
        || in_use(&spec.plant.beta3)
        || sh.is_some_and(|s| {
            in_use(&s.damping_n) || in_use(&s.damping_b2) || in_use(&s.damping_b3)
        });
    let gust = match spec.wind.as_ref().map(|w| (w.gust, w.components)) {
        None | Some((GustKind::None, _)) => Gust::None,
        Some((GustKind::Step, _)) => Gust::Step,
        Some((GustKind::Davenport, c)) => Gust::Davenport {
            components: c.unwrap_or(DEFAULT_GUST_COMPONENTS),
        },
    };
    let c = &spec.controller;
    let hull = HullModel {
        curve,
        estimate,
        gm_error: false,
        scale_error: in_use(&e.gz_scale_error),
        modulation,
        envelope,
        cancel_parametric: c.cancel_parametric,
        nonlinear_damping,
        wind: spec.wind.is_some(),
        gust,
        feedforward_wind: c.feedforward_wind,
        ship: ship.map(|p| p.scales),
        ..HullModel::default()
    };
    Ok(hull.with_gm_error(in_use(&e.gm_error)))
}

/// The capsize thresholds in plant units: the positive one (given, in degrees, or 1 = the
/// positive vanishing angle) and the negative one (given, in degrees, or the curve's
/// negative vanishing angle; none for a curve that does not vanish there).
pub(super) fn thresholds(
    spec: &StudySpec,
    hull: &HullModel,
) -> Result<(f64, Option<f64>), ParamError> {
    let s = &spec.sim;
    let scales = |key: &str, v: f64| -> Result<&ShipScales, ParamError> {
        hull.ship.as_ref().ok_or_else(|| {
            ParamError::range(
                key,
                v,
                "a [ship] (degrees convert with its angle of vanishing stability); without one, give the threshold in plant units",
            )
        })
    };
    let positive = match s.capsize_threshold_deg {
        Some(d) if s.capsize_threshold != 1.0 => {
            return Err(ParamError::range(
                "sim.capsize_threshold_deg",
                d,
                format!(
                    "either sim.capsize_threshold (= {}) or sim.capsize_threshold_deg, not both",
                    s.capsize_threshold
                ),
            ));
        }
        Some(d) => {
            let sc = scales("sim.capsize_threshold_deg", d)?;
            if !(d.is_finite() && d >= sc.angle_unit_deg) {
                return Err(ParamError::range(
                    "sim.capsize_threshold_deg",
                    d,
                    format!(
                        "an angle at or beyond the angle of vanishing stability, {:.4}°",
                        sc.angle_unit_deg
                    ),
                ));
            }
            sc.alpha_of_deg(d)
        }
        None => s.capsize_threshold,
    };
    let curve = &hull.curve;
    if let Some(v) = curve.positive_vanishing()
        && !curve.is_escape()
        && positive < v
        && s.capsize_threshold_deg.is_none()
    {
        return Err(ParamError::range(
            "sim.capsize_threshold",
            positive,
            format!(
                "a threshold at or beyond the curve's positive angle of vanishing stability, {} (the default 1 is that of the paper's curve and of every ship)",
                short(v)
            ),
        ));
    }
    let negative = match (
        s.capsize_threshold_negative,
        s.capsize_threshold_negative_deg,
    ) {
        (Some(_), Some(d)) => {
            return Err(ParamError::range(
                "sim.capsize_threshold_negative_deg",
                d,
                "either sim.capsize_threshold_negative or sim.capsize_threshold_negative_deg, not both",
            ));
        }
        (Some(a), None) => {
            let lo = curve.negative_vanishing().unwrap_or(0.0);
            if !(a.is_finite() && a < 0.0 && a <= lo) {
                return Err(ParamError::range(
                    "sim.capsize_threshold_negative",
                    a,
                    if curve.negative_vanishing().is_some() {
                        format!(
                            "a threshold at or beyond the curve's negative angle of vanishing stability, {}",
                            short(lo)
                        )
                    } else {
                        "a negative threshold".to_string()
                    },
                ));
            }
            Some(a)
        }
        (None, Some(d)) => {
            let sc = scales("sim.capsize_threshold_negative_deg", d)?;
            let lo = sc.negative_vanishing_deg.unwrap_or(0.0);
            if !(d.is_finite() && d < 0.0 && d <= lo) {
                return Err(ParamError::range(
                    "sim.capsize_threshold_negative_deg",
                    d,
                    format!(
                        "a negative angle at or beyond the negative angle of vanishing stability{}",
                        sc.negative_vanishing_deg
                            .map_or(String::new(), |v| format!(", {v:.4}°"))
                    ),
                ));
            }
            Some(sc.alpha_of_deg(d))
        }
        (None, None) => curve.negative_vanishing(),
    };
    if let Some((lo, hi)) = curve.table_range() {
        if negative.is_none() {
            return Err(ParamError::invalid(
                "sim.capsize_threshold_negative",
                "absent",
                format!(
                    "a negative capsize threshold within the table (it reaches {}): the table does not vanish on the negative side",
                    short(lo)
                ),
            ));
        }
        let outside = |v: f64| v > hi || v < lo;
        if outside(positive) {
            return Err(ParamError::range(
                "sim.capsize_threshold",
                positive,
                format!(
                    "a threshold within the table's range [{}, {}] (beyond it the curve is only continued linearly)",
                    short(lo),
                    short(hi)
                ),
            ));
        }
        if let Some(n) = negative
            && outside(n)
        {
            return Err(ParamError::range(
                "sim.capsize_threshold_negative",
                n,
                format!(
                    "a threshold within the table's range [{}, {}] (beyond it the curve is only continued linearly)",
                    short(lo),
                    short(hi)
                ),
            ));
        }
    }
    Ok((positive, negative))
}

/// Parameter `id` as the study gives it: written, and not just its default (some keys,
/// such as `initial.alpha`, read as their default when absent).
fn given(spec: &StudySpec, id: ParamId) -> Option<&Param> {
    let def = id.def();
    (def.read)(spec).filter(|p| match def.default {
        ParamDefault::Value(v) => **p != Param::Fixed(v),
        _ => true,
    })
}

/// The SI twins (given only with a ship, never beside their plant-units key or another
/// twin of it), the required plant damping, and the options of the hull's sections
/// against each other.
pub(super) fn check_options(spec: &StudySpec, hull: &HullModel) -> Result<(), ParamError> {
    for def in PARAMS {
        let ParamDefault::Twin { of, .. } = def.default else {
            continue;
        };
        let Some(p) = given(spec, def.id) else {
            continue;
        };
        if hull.ship.is_none() {
            return Err(ParamError::invalid(
                def.key,
                p.to_string(),
                format!(
                    "a [ship] ({} converts to plant units with its scales); without one, give {} in plant units",
                    def.unit,
                    of.key()
                ),
            ));
        }
        if given(spec, of).is_some() {
            return Err(ParamError::invalid(
                def.key,
                p.to_string(),
                format!("either {} or {}, not both", of.key(), def.key),
            ));
        }
        if let Some((other, _)) = of
            .twins()
            .find(|(t, _)| t.id != def.id && given(spec, t.id).is_some())
            && (other.id as usize) < (def.id as usize)
        {
            return Err(ParamError::invalid(
                def.key,
                p.to_string(),
                format!(
                    "either {} or {}, not both (they set {})",
                    other.key,
                    def.key,
                    of.key()
                ),
            ));
        }
    }
    if given(spec, ParamId::Beta).is_none()
        && !ParamId::Beta
            .twins()
            .any(|(t, _)| given(spec, t.id).is_some())
    {
        return Err(ParamError::invalid(
            "plant.beta",
            "absent",
            "the damping β of (14) (with [ship]: ship.damping_zeta or ship.damping_b1 instead)",
        ));
    }
    if hull.ship.is_some() && spec.actuator.torque_scale != Param::Fixed(1.0) {
        return Err(ParamError::invalid(
            "actuator.torque_scale",
            spec.actuator.torque_scale.to_string(),
            "no actuator.torque_scale with [ship]: it is the ship's moment unit Δ g GM φv",
        ));
    }
    if let Some(p) = &spec.parametric {
        if p.encounter_omega.is_none() && p.encounter_omega_rad_s.is_none() {
            return Err(ParamError::invalid(
                "parametric.encounter_omega",
                "absent",
                "the encounter frequency of the modulation (× ω0; or, with [ship], parametric.encounter_omega_rad_s)",
            ));
        }
        if hull.envelope == Envelope::Wave && !spec.wave.spectrum.has_spectrum() {
            return Err(ParamError::invalid(
                "parametric.envelope",
                "\"wave\"",
                "an irregular [wave] (wave.spectrum = \"jonswap\" or \"pierson_moskowitz\") whose envelope to follow; in head seas give the envelope a sea of its own, { spectrum = \"jonswap\" }",
            ));
        }
        if hull.envelope == Envelope::Wave && spec.wave.model == SeaModel::Markov {
            return Err(ParamError::invalid(
                "parametric.envelope",
                "\"wave\"",
                "a [wave] of spectral components (wave.model = \"random_phase\" or \"random_amplitude\"): a Markov sea has no components whose envelope to follow",
            ));
        }
    }
    let c = &spec.controller;
    if c.cancel_parametric && spec.parametric.is_none() {
        return Err(ParamError::invalid(
            "controller.cancel_parametric",
            "true",
            "false without [parametric] (there is no modulation to cancel)",
        ));
    }
    if c.feedforward_wind && spec.wind.is_none() {
        return Err(ParamError::invalid(
            "controller.feedforward_wind",
            "true",
            "false without [wind] (there is no wind moment to feed forward)",
        ));
    }
    let laws: Vec<Law> = spec.gains.iter().map(|g| g.law_in(spec)).collect();
    if c.feedforward_wind && !laws.contains(&Law::Paper) {
        return Err(ParamError::invalid(
            "controller.feedforward_wind",
            "true",
            "a gain set with law = \"paper\" (only the paper's law has a feed-forward)",
        ));
    }
    let cancels = laws
        .iter()
        .any(|l| matches!(l, Law::Paper | Law::NoFeedforward));
    let e = &spec.estimate;
    for (key, on) in [
        ("estimate.restoring", e.restoring.is_some()),
        ("estimate.gm_error", e.gm_error.is_some()),
        ("estimate.gz_scale_error", e.gz_scale_error.is_some()),
        ("controller.cancel_parametric", c.cancel_parametric),
    ] {
        if on && !cancels {
            return Err(ParamError::invalid(
                key,
                "given",
                "a gain set whose law cancels the restoring nonlinearity (law = \"paper\" or \"no_feedforward\")",
            ));
        }
    }
    if let Some(w) = &spec.wind {
        let step = w.gust == GustKind::Step;
        let davenport = w.gust == GustKind::Davenport;
        if step && w.gust_lever.is_none() && w.gust_lever_m.is_none() {
            return Err(ParamError::invalid(
                "wind.gust_lever",
                "absent",
                "the lever of the step gust (plant units; or, with [ship], wind.gust_lever_m in metres)",
            ));
        }
        for (key, p, needs) in [
            ("wind.gust_lever", &w.gust_lever, step),
            ("wind.gust_lever_m", &w.gust_lever_m, step),
            ("wind.gust_time", &w.gust_time, step),
            ("wind.gust_time_s", &w.gust_time_s, step),
            ("wind.gust_rise", &w.gust_rise, step),
            ("wind.gust_rise_s", &w.gust_rise_s, step),
            ("wind.mean_speed", &w.mean_speed, davenport),
            ("wind.kappa", &w.kappa, davenport),
        ] {
            if let Some(p) = p
                && !needs
            {
                return Err(ParamError::invalid(
                    key,
                    p.to_string(),
                    format!(
                        "no {key} unless wind.gust = \"{}\"",
                        if key.contains("speed") || key.contains("kappa") {
                            "davenport"
                        } else {
                            "step"
                        }
                    ),
                ));
            }
        }
        if let Some(n) = w.components {
            if !davenport {
                return Err(ParamError::range(
                    "wind.components",
                    f64::from(n),
                    "no wind.components unless wind.gust = \"davenport\"",
                ));
            }
            if !(1..=MAX_COMPONENTS).contains(&n) {
                return Err(ParamError::range(
                    "wind.components",
                    f64::from(n),
                    format!("1 to {MAX_COMPONENTS} components"),
                ));
            }
        }
        if davenport {
            if hull.ship.is_none() {
                return Err(ParamError::invalid(
                    "wind.gust",
                    "\"davenport\"",
                    "a [ship]: the gust spectrum is in Hz, which needs the ship's time unit",
                ));
            }
            if w.mean_speed.is_none() {
                return Err(ParamError::invalid(
                    "wind.mean_speed",
                    "absent",
                    "the mean wind speed Ū (m/s) of the Davenport gust",
                ));
            }
        }
    }
    Ok(())
}

/// The fastest motion the hull adds (rate, what): the modulation's carrier (and its
/// envelope's sea, up to 5 Ωe), and the gust record (up to 0.5 Hz).
pub(super) fn fastest(hull: &HullModel, encounter_hi: f64) -> Option<(f64, &'static str)> {
    let mut fastest: Option<(f64, &'static str)> = None;
    let mut take = |rate: f64, what: &'static str| {
        if fastest.is_none_or(|(r, _)| rate > r) {
            fastest = Some((rate, what));
        }
    };
    if hull.modulation != Modulation::None {
        take(encounter_hi, "parametric.encounter_omega");
        match hull.envelope {
            Envelope::Sea { .. } => take(
                5.0 * encounter_hi,
                "the highest component of the envelope's sea (5 × parametric.encounter_omega)",
            ),
            Envelope::Regular | Envelope::Wave => {}
        }
    }
    if let (Gust::Davenport { .. }, Some(s)) = (hull.gust, &hull.ship) {
        take(
            std::f64::consts::TAU * crate::model::hull::GUST_BAND_HI_HZ / s.omega0_rad_s,
            "the highest component of the gust record (0.5 Hz)",
        );
    }
    fastest
}

/// Whether an optional coefficient whose default is 0 can take another value: absent or
/// a fixed 0 is the default.
fn in_use(p: &Option<Param>) -> bool {
    match p {
        None => false,
        Some(Param::Fixed(v)) => *v != 0.0,
        Some(_) => true,
    }
}
