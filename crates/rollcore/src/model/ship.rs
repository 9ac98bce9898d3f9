//! A ship's physical data and the scaling that makes the plant dimensionless.
//!
//! The dimensional roll equation
//!
//! ```text
//! (I44 + A44) φ'' + B1 φ' + B2 |φ'| φ' + B3 φ'³ + Δ g GZ(φ) = M_wave + Δ g l_w + T_stab
//! ```
//!
//! becomes the plant's (14) with φ = φ_v α, t = τ / ω0 and moments divided by
//! Δ g GM φ_v = (I44 + A44) ω0² φ_v:
//!
//! - the angle unit is φ_v, the angle of vanishing stability on the positive side, so
//!   capsize is at α = 1 as in the paper and every preset;
//! - the time unit is 1/ω0, with ω0 = 2π / T_roll, or √(Δ g GM / (I44 + A44)) from the
//!   inertia (including the added inertia A44); ω0 is the undamped small-amplitude
//!   frequency: a measured (damped) period differs by √(1 − ζ²), under 0.05 % for
//!   ζ ≤ 0.03;
//! - the moment unit is Δ g GM φ_v (N·m per plant unit), so r'(0) = 1 and the
//!   actuator's `torque_scale` follows from the ship;
//! - damping: β1 = B1 / (I ω0) = 2ζ, β2 = B2 φ_v / I, β3 = B3 φ_v² ω0 / I; IMO's
//!   decrement coefficient N (δφ = N φ_m² per half cycle, in degrees) gives
//!   B2 / I = (3/4) N (180/π) by equivalent linearisation;
//! - a heeling lever l_w (m) is λ = l_w / (GM φ_v).

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above};
use crate::model::restoring::{GM_TOLERANCE, RestoringCurve, gz_curve};

/// Standard gravity g (m/s²).
pub const GRAVITY: f64 = 9.80665;

/// Largest relative difference accepted between the roll period and the one the roll
/// inertia gives, when a ship states both.
pub const PERIOD_TOLERANCE: f64 = 0.02;

/// The derived scales of a ship's plant: what one plant unit of angle, time and moment
/// is in SI units (`run.json` records them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShipScales {
    /// Displacement Δ (t).
    pub displacement_t: f64,
    /// Metacentric height GM (m).
    pub gm_m: f64,
    /// Natural roll frequency ω0 (rad/s): 1/ω0 is the plant's time unit.
    pub omega0_rad_s: f64,
    /// The time unit 1/ω0 (s).
    pub time_unit_s: f64,
    /// The natural roll period 2π/ω0 (s).
    pub roll_period_s: f64,
    /// Roll inertia including the added inertia, I44 + A44 = Δ g GM / ω0² (kg·m²).
    pub roll_inertia_kgm2: f64,
    /// The angle unit φ_v, the positive angle of vanishing stability (degrees).
    pub angle_unit_deg: f64,
    /// The negative angle of vanishing stability φ_v− (degrees), if the curve has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub negative_vanishing_deg: Option<f64>,
    /// The moment unit Δ g GM φ_v (N·m per plant unit).
    pub moment_unit_nm: f64,
    /// GM estimated from the GZ table's first nodes (m), when a table is given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gm_from_table_m: Option<f64>,
}

impl ShipScales {
    /// The angle unit φ_v in radians.
    pub fn angle_unit_rad(&self) -> f64 {
        self.angle_unit_deg.to_radians()
    }

    /// Plant angle α of `deg` degrees.
    pub fn alpha_of_deg(&self, deg: f64) -> f64 {
        deg.to_radians() / self.angle_unit_rad()
    }

    /// Degrees of plant angle `alpha`.
    pub fn deg_of_alpha(&self, alpha: f64) -> f64 {
        alpha * self.angle_unit_deg
    }

    /// Seconds of plant time `tau`.
    pub fn seconds_of(&self, tau: f64) -> f64 {
        tau * self.time_unit_s
    }
}

/// The ship's mass and roll data as given (SI), before the curve sets the angle unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipData {
    /// Displacement Δ (t).
    pub displacement_t: f64,
    /// GM (m).
    pub gm_m: f64,
    /// Natural roll period T (s).
    pub roll_period_s: Option<f64>,
    /// I44 + A44 (kg·m²).
    pub roll_inertia_kgm2: Option<f64>,
    /// Radius of gyration including added mass, k (m): I44 + A44 = Δ k².
    pub roll_gyradius_m: Option<f64>,
}

/// How the ship's righting lever is given.
#[derive(Debug, Clone, PartialEq)]
pub enum ShipCurve<'a> {
    /// A GZ table, degrees and metres.
    Table {
        /// Heel angles (degrees).
        angle_deg: &'a [f64],
        /// GZ (m).
        gz_m: &'a [f64],
        /// Mirror a one-sided table (default: when no angle is negative).
        symmetric: Option<bool>,
    },
    /// GZ(φ) = g1 φ + g2 φ² + … (φ in rad, GZ in m); g1 is checked against GM and
    /// pinned to it.
    Polynomial(&'a [f64]),
    /// GZ = GM φ (1 − φ/φ_v): the escape equation.
    Escape {
        /// φ_v (degrees).
        vanishing_deg: f64,
    },
    /// GZ = GM φ (1 − (φ/φ_v)²): the softening curve.
    Softening {
        /// φ_v (degrees).
        vanishing_deg: f64,
    },
}

/// A ship's plant: its scales and its restoring curve in plant units.
#[derive(Debug, Clone, PartialEq)]
pub struct ShipPlant {
    /// The scales.
    pub scales: ShipScales,
    /// r(α).
    pub curve: RestoringCurve,
}

impl ShipData {
    /// The ship's plant: checks the data (naming the keys under `prefix`, e.g. `ship.`),
    /// builds the curve and derives the scales.
    pub fn plant(&self, curve: &ShipCurve, prefix: &str) -> Result<ShipPlant, ParamError> {
        let key = |k: &str| format!("{prefix}{k}");
        check_above(&key("displacement"), self.displacement_t, 0.0, false)?;
        check_above(&key("gm"), self.gm_m, 0.0, false)?;
        let mass = 1000.0 * self.displacement_t;
        let weight_gm = mass * GRAVITY * self.gm_m;
        let inertia = match (self.roll_inertia_kgm2, self.roll_gyradius_m) {
            (Some(_), Some(k)) => {
                return Err(ParamError::range(
                    key("roll_gyradius"),
                    k,
                    format!(
                        "only one of {} and {} (the gyradius gives the inertia, Δ k²)",
                        key("roll_inertia"),
                        key("roll_gyradius")
                    ),
                ));
            }
            (Some(i), None) => {
                check_above(&key("roll_inertia"), i, 0.0, false)?;
                Some(i)
            }
            (None, Some(k)) => {
                check_above(&key("roll_gyradius"), k, 0.0, false)?;
                Some(mass * k * k)
            }
            (None, None) => None,
        };
        let omega0 = match (self.roll_period_s, inertia) {
            (None, None) => {
                return Err(ParamError::invalid(
                    key("roll_period"),
                    "absent",
                    format!(
                        "the natural roll period in seconds ({}), or the roll inertia with added inertia ({} or {})",
                        key("roll_period"),
                        key("roll_inertia"),
                        key("roll_gyradius")
                    ),
                ));
            }
            (Some(t), i) => {
                check_above(&key("roll_period"), t, 0.0, false)?;
                if let Some(i) = i {
                    let from_inertia = std::f64::consts::TAU * (i / weight_gm).sqrt();
                    let apart = (t - from_inertia).abs() / t;
                    if apart > PERIOD_TOLERANCE {
                        let which = if self.roll_inertia_kgm2.is_some() {
                            "roll_inertia"
                        } else {
                            "roll_gyradius"
                        };
                        return Err(ParamError::range(
                            key("roll_period"),
                            t,
                            format!(
                                "the period the roll inertia gives, 2π √((I44 + A44)/(Δ g GM)) = {from_inertia:.2} s: they are {:.1} % apart (more than {} %); give only one of them, or check that {} includes the added inertia A44",
                                100.0 * apart,
                                100.0 * PERIOD_TOLERANCE,
                                key(which)
                            ),
                        ));
                    }
                }
                std::f64::consts::TAU / t
            }
            (None, Some(i)) => (weight_gm / i).sqrt(),
        };
        let (curve, phi_v, phi_v_neg, gm_table) = match *curve {
            ShipCurve::Table {
                angle_deg,
                gz_m,
                symmetric,
            } => {
                let c = gz_curve(
                    angle_deg,
                    gz_m,
                    self.gm_m,
                    symmetric,
                    &key("gz"),
                    &key("gm"),
                )?;
                (c.curve, c.phi_v, c.phi_v_negative, Some(c.gm_table))
            }
            ShipCurve::Polynomial(g) => {
                let (c, phi_v, phi_v_neg) = polynomial_curve(g, self.gm_m, prefix)?;
                (c, phi_v, phi_v_neg, None)
            }
            ShipCurve::Escape { vanishing_deg } | ShipCurve::Softening { vanishing_deg } => {
                let k = key("vanishing_angle_deg");
                if !(vanishing_deg.is_finite() && vanishing_deg > 0.0 && vanishing_deg < 180.0) {
                    return Err(ParamError::range(
                        k,
                        vanishing_deg,
                        "an angle in (0, 180) degrees",
                    ));
                }
                let phi_v = vanishing_deg.to_radians();
                if matches!(curve, ShipCurve::Escape { .. }) {
                    (RestoringCurve::escape(), phi_v, None, None)
                } else {
                    (RestoringCurve::softening(), phi_v, Some(-phi_v), None)
                }
            }
        };
        let inertia = inertia.unwrap_or(weight_gm / (omega0 * omega0));
        Ok(ShipPlant {
            scales: ShipScales {
                displacement_t: self.displacement_t,
                gm_m: self.gm_m,
                omega0_rad_s: omega0,
                time_unit_s: 1.0 / omega0,
                roll_period_s: std::f64::consts::TAU / omega0,
                roll_inertia_kgm2: inertia,
                angle_unit_deg: phi_v.to_degrees(),
                negative_vanishing_deg: phi_v_neg.map(f64::to_degrees),
                moment_unit_nm: weight_gm * phi_v,
                gm_from_table_m: gm_table,
            },
            curve,
        })
    }
}

/// GZ(φ) = g1 φ + g2 φ² + … in plant units: g1 checked against GM and pinned to it,
/// φ_v the first positive root, r(α) = α + Σ_k (g_k φ_v^(k−1) / GM) α^k.
fn polynomial_curve(
    g: &[f64],
    gm: f64,
    prefix: &str,
) -> Result<(RestoringCurve, f64, Option<f64>), ParamError> {
    let key = format!("{prefix}gz.polynomial_rad");
    let Some(&g1) = g.first() else {
        return Err(ParamError::invalid(
            key,
            "[]",
            "the coefficients [g1, g2, ...] of GZ = g1 φ + g2 φ² + ... (m, φ in rad), g1 = GM",
        ));
    };
    if !g1.is_finite() || (g1 - gm).abs() > GM_TOLERANCE * gm {
        return Err(ParamError::range(
            format!("{key}[0]"),
            g1,
            format!(
                "the initial slope GM = {gm} m/rad within {} % (the polynomial's first coefficient is GZ'(0))",
                100.0 * GM_TOLERANCE
            ),
        ));
    }
    // In units of φ_v from a unit-scale curve: first the roots of GZ / GM in radians.
    let unit: Vec<f64> = g[1..].iter().map(|c| c / gm).collect();
    let in_rad = RestoringCurve::polynomial(&unit, &key)?;
    let Some(phi_v) = in_rad.positive_vanishing() else {
        return Err(ParamError::invalid(
            key,
            format!("{g:?}"),
            "a polynomial GZ with an angle of vanishing stability (a positive root) below 10 rad",
        ));
    };
    let tail: Vec<f64> = unit
        .iter()
        .enumerate()
        .map(|(i, c)| c * phi_v.powi(i as i32 + 1))
        .collect();
    let curve = RestoringCurve::polynomial(&tail, &key)?;
    Ok((curve, phi_v, in_rad.negative_vanishing()))
}

/// A heeling lever in plant units, λ = l / (GM φ_v).
pub fn lever_of(scales: &ShipScales, lever_m: f64) -> f64 {
    lever_m / (scales.gm_m * scales.angle_unit_rad())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::restoring::tests_data::{DEG, GZ};

    fn c11() -> ShipData {
        ShipData {
            displacement_t: 69178.0,
            gm_m: 1.96,
            roll_period_s: Some(25.0),
            roll_inertia_kgm2: None,
            roll_gyradius_m: None,
        }
    }

    fn table() -> ShipCurve<'static> {
        ShipCurve::Table {
            angle_deg: &DEG,
            gz_m: &GZ,
            symmetric: None,
        }
    }

    #[test]
    fn the_containership_scales_are_the_designs() {
        // DESIGN.md A.5 (independent Python, g = 9.81): ω0 = 0.251327 rad/s, 1/ω0 =
        // 3.9789 s, I = 2.1058e10 kg m², φ_v = 67.278730°, Δ g GM φ_v = 1.5619e9 N m;
        // here g is standard gravity, 9.80665, so I and the moment unit are 9.80665/9.81
        // of the design's.
        let s = c11().plant(&table(), "ship.").unwrap().scales;
        let g = GRAVITY / 9.81;
        assert!((s.omega0_rad_s - 0.251327).abs() < 5e-7);
        assert!((s.time_unit_s - 3.9789).abs() < 5e-5);
        assert!((s.roll_inertia_kgm2 / (2.1058e10 * g) - 1.0).abs() < 5e-5);
        assert!((s.angle_unit_deg - 67.278730).abs() < 5e-7);
        assert!((s.moment_unit_nm / (1.5619e9 * g) - 1.0).abs() < 5e-5);
        assert_eq!(s.negative_vanishing_deg, Some(-s.angle_unit_deg));
        // IMO N = 0.01 1/deg → β2 = (3/4) N (180/π) φ_v = 0.505 (design A.5).
        let beta2 = 0.75 * 0.01 * (180.0 / std::f64::consts::PI) * s.angle_unit_rad();
        assert!((beta2 - 0.505).abs() < 5e-4);
        // The lever of a 1.418187 m gust: λ = 0.6162 (design G.4).
        assert!((lever_of(&s, 1.418187) - 0.616200647).abs() < 1e-6);
    }

    #[test]
    fn inconsistent_ship_data_is_refused_naming_the_key() {
        let mut d = c11();
        // The inertia without its added part (about 20 % less): 10 % off in the period.
        d.roll_inertia_kgm2 = Some(0.8 * 2.10506e10);
        let e = d.plant(&table(), "ship.").unwrap_err().to_string();
        assert!(
            e.contains("ship.roll_period = 25") && e.contains("added inertia"),
            "{e}"
        );
        d.roll_inertia_kgm2 = Some(2.10506e10);
        assert!(d.plant(&table(), "ship.").is_ok());
        d.roll_period_s = None;
        let s = d.plant(&table(), "ship.").unwrap().scales;
        assert!((s.roll_period_s - 25.0).abs() < 1e-3);
        d.roll_gyradius_m = Some(17.45);
        let e = d.plant(&table(), "ship.").unwrap_err().to_string();
        assert!(e.contains("only one of ship.roll_inertia"), "{e}");
        let mut d = c11();
        d.roll_period_s = None;
        let e = d.plant(&table(), "ship.").unwrap_err().to_string();
        assert!(e.contains("ship.roll_period = absent"), "{e}");
        let mut d = c11();
        d.gm_m = -1.0;
        let e = d.plant(&table(), "ship.").unwrap_err().to_string();
        assert!(e.contains("ship.gm = -1"), "{e}");
    }

    #[test]
    fn presets_and_polynomials_in_si_scale_to_the_plant_curves() {
        let d = c11();
        let p = d
            .plant(
                &ShipCurve::Escape {
                    vanishing_deg: 60.0,
                },
                "ship.",
            )
            .unwrap();
        assert!(p.curve.is_escape());
        assert!((p.scales.angle_unit_deg - 60.0).abs() < 1e-12);
        // GZ = GM φ − GM φ² / φ_v as a polynomial is the escape curve.
        let phi_v = 60f64.to_radians();
        let g = [1.96, -1.96 / phi_v];
        let q = d.plant(&ShipCurve::Polynomial(&g), "ship.").unwrap();
        assert!((q.scales.angle_unit_deg - 60.0).abs() < 1e-9);
        for a in [0.1, 0.5, 0.9] {
            assert!((q.curve.value(a) - (a - a * a)).abs() < 1e-12);
        }
        let e = d
            .plant(&ShipCurve::Polynomial(&[2.5, -1.0]), "ship.")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ship.gz.polynomial_rad[0] = 2.5"), "{e}");
    }
}
