//! The uncontrolled model against the known behaviour of the escape equation near
//! resonance (β = 0.1): the Melnikov threshold for the onset of basin erosion, capsize
//! from rest, and the safe-basin integrity curve. The numbers and their margins are
//! derived in docs/literature.md (with the prototype that measured them,
//! scripts/literature/escape_prototype.py).

use std::f64::consts::PI;

use rollcore::{CellResult, Study};

use crate::support;

/// Melnikov's threshold for a transverse homoclinic tangle of α'' + β α' + α − α² =
/// F sin Ω t: F_M = β sinh(π Ω) / (5 π Ω²) (docs/literature.md, section 1).
fn melnikov(beta: f64, omega: f64) -> f64 {
    beta * (PI * omega).sinh() / (5.0 * PI * omega * omega)
}

fn run(text: &str) -> (Study, Vec<CellResult>) {
    let study = support::study(text);
    let cells = support::run_study(&study);
    (study, cells)
}

/// The actuator is unused with `law = "off"` but part of every study.
const ACTUATOR: &str = "[actuator]\nmass = 15.0\narm = 3.0\neccentricity = 1.0\nomega_max = 10.0\n";

#[test]
fn the_melnikov_threshold_matches_its_integrals() {
    // M(t0) = −β ∫ p0² dt + F cos(Ω t0) ∫ p0(t) sin(Ω t) dt along the homoclinic orbit
    // α0 = 1 − (3/2) sech²(t/2), p0 = α0' = (3/2) sech²(t/2) tanh(t/2); F_M is where the
    // second integral times F reaches the first times β. Midpoint rule on [−60, 60]: the
    // integrands decay like e^{−|t|}, so the tails and the O(h²) error are far below 1e-9.
    let p0 = |t: f64| {
        let s = 1.0 / (t / 2.0).cosh();
        1.5 * s * s * (t / 2.0).tanh()
    };
    for omega in [0.6, 0.85, 1.0, 1.2] {
        let (damp, force) = support::melnikov_integrals(p0, |t| (omega * t).sin());
        assert!((damp - 1.2).abs() < 1e-9, "∫p0² = {damp}");
        let f_m = 0.1 * damp / force;
        assert!(
            (f_m / melnikov(0.1, omega) - 1.0).abs() < 1e-8,
            "Ω = {omega}: {f_m} vs {}",
            melnikov(0.1, omega)
        );
    }
    assert!((melnikov(0.1, 0.85) - 0.063335).abs() < 1e-6);
}

#[test]
fn capsize_from_rest_needs_more_than_the_melnikov_threshold() {
    let (study, cells) = run(&format!(
        r#"
seed = 11
samples = 72
design = "latin"
[sim]
dt = 0.02
duration = 300.0
[plant]
beta = 0.1
[controller]
law = "off"
[wave]
amplitude = {{ from = 0.05, to = 0.2, steps = 31 }}
omega = [0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0]
phase = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}
{ACTUATOR}
"#
    ));
    let p = |f: f64, omega: f64| -> f64 {
        let c = cells
            .iter()
            .find(|c| {
                let v = study.cell_values(&study.cell(c.index));
                (v[0] - f).abs() < 1e-9 && (v[1] - omega).abs() < 1e-9
            })
            .unwrap_or_else(|| panic!("no cell ({f}, {omega})"));
        c.summary.capsize_probability
    };
    let mut first_at_085 = None;
    for c in &cells {
        let v = study.cell_values(&study.cell(c.index));
        let (f, omega) = (v[0], v[1]);
        let prob = c.summary.capsize_probability;
        // 1. Below the Melnikov threshold the basin is intact: nothing capsizes from rest
        //    (measured F_rest / F_M >= 1.16 at every Ω: a 16 % margin).
        if f <= melnikov(0.1, omega) {
            assert_eq!(prob, 0.0, "F = {f}, Ω = {omega} below F_M");
        }
        // 4. The sharp minimum of the escape threshold lies at Ω = 0.85: elsewhere nothing
        //    capsizes up to F = 0.08 (measured F_rest >= 0.0845).
        if (omega - 0.85).abs() > 1e-9 && f <= 0.080 + 1e-9 {
            assert_eq!(prob, 0.0, "F = {f}, Ω = {omega}");
        }
        if (omega - 0.85).abs() < 1e-9 && prob > 0.0 && first_at_085.is_none() {
            first_at_085 = Some(f);
        }
    }
    // 2. At Ω = 0.85 the first capsizing F on the 0.005 grid is 0.075 (measured F_rest in
    //    (0.0730, 0.0735]; 33 of 72 phases capsize at 0.075).
    let first = first_at_085.unwrap_or(f64::NAN);
    assert!((first - 0.075).abs() < 1e-9, "first capsize at {first}");
    // 3. Above it the capsize probability climbs fast (binomial sd with n = 72 is ≤ 0.06).
    assert!(p(0.080, 0.85) >= 0.5, "{}", p(0.080, 0.85));
    assert!(p(0.110, 0.85) >= 0.9, "{}", p(0.110, 0.85));
    // 5. A loose bound on how far above F_M capsize from rest starts.
    assert!(first / melnikov(0.1, 0.85) < 1.5);
}

#[test]
fn the_safe_basin_erodes_only_after_the_melnikov_threshold() {
    let f_m = melnikov(0.1, 0.85);
    let ratios = [0.0, 0.5, 0.8, 1.0, 1.1, 1.3, 1.5, 2.0];
    let amplitudes: Vec<String> = ratios.iter().map(|r| format!("{}", r * f_m)).collect();
    let (_, cells) = run(&format!(
        r#"
seed = 1
samples = 1
[sim]
dt = 0.02
duration = 100.0
capsize_threshold = 1.5
[plant]
beta = 0.1
[controller]
law = "off"
[wave]
amplitude = [{}]
omega = 0.85
[basin]
alpha = {{ from = -0.8, to = 1.0, steps = 101 }}
rate = {{ from = -0.8, to = 0.8, steps = 81 }}
{ACTUATOR}
"#,
        amplitudes.join(", ")
    ));
    let s: Vec<f64> = cells
        .iter()
        .map(|c| {
            let m = &c.summary;
            (m.n - m.capsized - m.diverged) as f64 / m.n as f64
        })
        .collect();
    let at = |r: f64| s[ratios.iter().position(|&x| x == r).unwrap_or(0)];
    // 1. The grid points inside the homoclinic loop (H < 1/6, 40.7 % of the window) are
    //    safe whenever β > 0; the measured s(0) is 0.583 (0.588 on a 4× finer grid).
    assert!(at(0.0) > 0.4072 && at(0.0) < 0.62, "s(0) = {}", at(0.0));
    // 2. Flat below F_M: the smooth basin boundary moves by O(F) only (measured 0.022 and
    //    0.037, at most 0.041 at other wave phases).
    for r in [0.5, 0.8] {
        assert!((at(r) - at(0.0)).abs() <= 0.06, "s({r}) = {}", at(r));
    }
    for r in [1.0, 1.1] {
        assert!(at(r) >= 0.85 * at(0.0), "s({r}) = {}", at(r));
    }
    // 3. Eroded after the tangle has set in (measured 0.38, 0.114 and 1e-4 of s(0)).
    assert!(at(1.3) <= 0.5 * at(0.0), "s(1.3) = {}", at(1.3));
    assert!(at(1.5) <= 0.2 * at(0.0), "s(1.5) = {}", at(1.5));
    assert!(at(2.0) <= 0.01, "s(2) = {}", at(2.0));
    // 4. A cliff, not a trend: the drop from F_M to 1.5 F_M dwarfs the one below F_M/2
    //    (measured: a factor of 21).
    assert!(at(1.0) - at(1.5) >= 10.0 * (at(0.0) - at(0.5)), "{s:?}");
}
