//! Labels and units of the columns a report shows: grid axes (dotted study keys) and
//! summary statistics.
//!
//! The plant is nondimensional (PAPER.md, "Units"): the roll angle α is in units of the
//! angle of vanishing stability φv, time in units of 1/ω0 (ω0 the natural roll
//! frequency), moments in plant units (Δ·GM·φv). The actuator is in SI units.
//! A key missing from the table is shown by its own name, without a unit.

/// Label and unit of a known key, or `None`: study parameters and table columns as
/// rollcore defines them, then the trajectory channels and settings a report draws.
fn known(key: &str) -> Option<(&'static str, &'static str)> {
    if let Some(known) = rollcore::columns::label_and_unit(key) {
        return Some(known);
    }
    Some(match key {
        "sim.control_period" => ("control period", "1/ω0"),
        // Trajectory channels.
        "alpha" => ("roll angle α", "φv"),
        "u" => ("torque", "plant units"),
        "t" => ("time t", "1/ω0"),
        _ => return None,
    })
}

/// Label of `key`: its description, or the key itself when unknown.
pub fn label(key: &str) -> String {
    known(key).map_or_else(|| key.to_owned(), |(l, _)| l.to_owned())
}

/// Unit of `key` ("" when dimensionless or unknown).
pub fn unit(key: &str) -> &'static str {
    known(key).map_or("", |(_, u)| u)
}

/// "label (unit)", or the bare label when there is no unit: an axis title.
pub fn title(key: &str) -> String {
    match unit(key) {
        "" => label(key),
        u => format!("{} ({u})", label(key)),
    }
}

/// Whether `key` names a probability or a fraction, plotted on a fixed [0, 1] scale.
pub fn is_fraction(key: &str) -> bool {
    key.contains("probability") || key.contains("fraction") || key.starts_with("capsize_ci_")
}

/// What one plant unit is for a ship's study (`[ship]`, from run.json's `ship` scales):
/// the time unit 1/ω0 in seconds and the angle unit φv in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipUnits {
    /// 1/ω0 (s).
    pub time_s: f64,
    /// φv (degrees).
    pub angle_deg: f64,
}

impl ShipUnits {
    /// The units a run.json records (`ship.time_unit_s`, `ship.angle_unit_deg`), or
    /// `None` for a study in plant units only.
    pub fn from_run(run: &serde_json::Value) -> Option<Self> {
        let ship = run.get("ship")?;
        let time_s = ship.get("time_unit_s")?.as_f64()?;
        let angle_deg = ship.get("angle_unit_deg")?.as_f64()?;
        (time_s.is_finite() && time_s > 0.0 && angle_deg.is_finite() && angle_deg > 0.0)
            .then_some(Self { time_s, angle_deg })
    }

    /// `title` with each plant unit given its size beside it: "(1/ω0)" becomes
    /// "(1/ω0 = 3.979 s)" and "(φv)" "(φv = 67.28°)", so the axes read in seconds and
    /// degrees as well as in plant units.
    pub fn annotate(&self, title: &str) -> String {
        title
            .replace(
                "(1/ω0)",
                &format!("(1/ω0 = {} s)", significant(self.time_s)),
            )
            .replace("(φv)", &format!("(φv = {}°)", significant(self.angle_deg)))
    }
}

/// `v` to 4 significant digits, without trailing zeros.
fn significant(v: f64) -> String {
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ships_plant_units_get_their_size_in_seconds_and_degrees() {
        let run = serde_json::json!({"ship": {"time_unit_s": 3.9788735772973833, "angle_unit_deg": 67.278729931}});
        let u = ShipUnits::from_run(&run).expect("ship units");
        assert_eq!(
            u.annotate(&title("settling_time_p90")),
            "p90 settling time (1/ω0 = 3.979 s)"
        );
        assert_eq!(u.annotate(&title("alpha")), "roll angle α (φv = 67.28°)");
        assert_eq!(
            u.annotate(&title("capsize_probability")),
            "capsize probability"
        );
        assert_eq!(ShipUnits::from_run(&serde_json::json!({"seed": 1})), None);
        assert_eq!(significant(25.0), "25");
        assert_eq!(significant(0.125), "0.125");
    }

    #[test]
    fn known_keys_carry_units_and_unknown_keys_show_themselves() {
        assert_eq!(title("actuator.omega_max"), "motor top speed ω_max (rad/s)");
        assert_eq!(title("capsize_probability"), "capsize probability");
        assert_eq!(title("settling_time_p90"), "p90 settling time (1/ω0)");
        assert_eq!(
            title("actuator.rate_limit"),
            "rotor acceleration limit (rad/s²)"
        );
        assert_eq!(title("colour"), "colour");
        assert!(is_fraction("capsize_probability_off"));
        assert!(!is_fraction("settling_time_p90"));
    }
}
