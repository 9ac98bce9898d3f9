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

#[cfg(test)]
mod tests {
    use super::*;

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
