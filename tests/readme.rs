//! The README's numbers about the examples' results, recomputed from the examples
//! themselves: each claim is rebuilt from the output and must appear in the README word
//! for word, so that neither can drift from the other.

use std::collections::HashMap;

use rollcore::columns::{self as table, Value};

use crate::support;

/// One example's summary, row by row: column → value.
struct Summary {
    rows: Vec<HashMap<String, Value>>,
}

impl Summary {
    /// Runs `examples/{name}.toml` in full and keeps its summary table.
    fn of(name: &str) -> Self {
        let path = format!("{}/../../examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).expect("the example");
        let study = support::study(&text);
        let names: Vec<String> = table::summary_columns(&study)
            .into_iter()
            .map(|c| c.name)
            .collect();
        let rows = support::run_study(&study)
            .iter()
            .map(|r| {
                names
                    .iter()
                    .cloned()
                    .zip(table::summary_row(&study, r))
                    .collect()
            })
            .collect();
        Summary { rows }
    }

    /// The rows whose columns equal `at` (numbers exactly, gain sets by name).
    fn select(&self, at: &[(&str, Value)]) -> Vec<&HashMap<String, Value>> {
        self.rows
            .iter()
            .filter(|r| at.iter().all(|(k, v)| r.get(*k) == Some(v)))
            .collect()
    }

    /// Column `col` of the rows at `at`, as numbers.
    fn values(&self, at: &[(&str, Value)], col: &str) -> Vec<f64> {
        let v: Vec<f64> = self
            .select(at)
            .iter()
            .map(|r| match &r[col] {
                Value::Float(x) => *x,
                Value::Int(i) => *i as f64,
                other => panic!("{col} = {other:?} is not a number"),
            })
            .collect();
        assert!(!v.is_empty(), "no rows at {at:?}");
        v
    }
}

fn f(x: f64) -> Value {
    Value::Float(x)
}

fn g(name: &str) -> Value {
    Value::Text(name.to_owned())
}

/// A fraction as a percentage with `decimals` decimals.
fn pct(p: f64, decimals: usize) -> String {
    format!("{:.*} %", decimals, 100.0 * p)
}

/// The range of fractions `ps` as "a–b %" (or "a %" when both round alike).
fn pct_range(ps: &[f64]) -> String {
    let lo = ps.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (a, b) = (format!("{:.0}", 100.0 * lo), format!("{:.0}", 100.0 * hi));
    if a == b {
        format!("{a} %")
    } else {
        format!("{a}–{b} %")
    }
}

fn readme() -> String {
    // The README wraps lines: compare with every run of white space as one space.
    let text = std::fs::read_to_string(format!("{}/../../README.md", env!("CARGO_MANIFEST_DIR")))
        .expect("README.md");
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Asserts that the README states `claim`.
fn states(readme: &str, claim: &str) {
    assert!(
        readme.contains(claim),
        "the README does not say (the output does): {claim}"
    );
}

#[test]
fn the_resonance_paragraph_is_the_examples_output() {
    let s = Summary::of("resonance");
    let r = readme();
    let p = "capsize_probability";
    let n = s.values(&[], "n");
    assert!(n.iter().all(|&k| k == 1000.0));
    states(
        &r,
        "It has 252 cells (3 gain sets × 7 wave frequencies × 4 wave heights × 3 motor top speeds), 1000 Latin-hypercube samples each",
    );
    assert_eq!(s.rows.len(), 252);

    let at = |w: f64, m: f64| {
        vec![
            ("wave.amplitude", f(0.2)),
            ("wave.omega", f(w)),
            ("actuator.omega_max", f(m)),
        ]
    };
    // 20 rad/s, F = 0.2.
    for w in [0.8, 0.9] {
        assert!(
            s.values(&at(w, 20.0), p).iter().all(|&x| x == 1.0),
            "Ω = {w}"
        );
    }
    let at_1 = s.values(&at(1.0, 20.0), p);
    let mut sat = Vec::new();
    for w in [0.8, 0.9, 1.0] {
        sat.extend(s.values(&at(w, 20.0), "saturated_fraction_mean"));
    }
    states(
        &r,
        &format!(
            "the 20 rad/s motor loses the ship at F = 0.2: every gain set capsizes in all 1000 samples at Ω = 0.8 and 0.9, and in {} at Ω = 1.0, with the actuator saturated {} of the time.",
            pct_range(&at_1),
            pct_range(&sat)
        ),
    );
    // 31.4 rad/s.
    let at_09 = s.values(&at(0.9, 31.4), p);
    let mut at_10 = at(1.0, 31.4);
    at_10.push(("gains", g("gentle")));
    let gentle = s.values(&at_10, p)[0];
    at_10.pop();
    at_10.push(("gains", g("stiff")));
    let stiff = s.values(&at_10, p)[0];
    at_10.pop();
    let all_10 = s.values(&at_10, p);
    assert!(
        all_10.iter().all(|&x| x >= gentle && x <= stiff),
        "gentle least, stiff most"
    );
    states(
        &r,
        &format!(
            "The 31.4 rad/s motor capsizes it at Ω = 0.9 in {} of samples, and at Ω = 1.0 in {} (gentle gains) to {} (stiff).",
            pct_range(&at_09),
            pct(gentle, 1),
            pct(stiff, 0)
        ),
    );
    // 50 rad/s: none; below F = 0.2 only Ω = 0.9 at 20 rad/s.
    assert!(
        s.values(&[("actuator.omega_max", f(50.0))], p)
            .iter()
            .all(|&x| x == 0.0)
    );
    states(&r, "At 50 rad/s no sample capsizes.");
    let mut small = Vec::new();
    for row in &s.rows {
        let (Value::Float(fa), Value::Float(pr)) = (&row["wave.amplitude"], &row[p]) else {
            panic!("numbers");
        };
        if *fa < 0.2 && *pr > 0.0 {
            assert_eq!(row["wave.omega"], f(0.9));
            assert_eq!(row["actuator.omega_max"], f(20.0));
            assert_eq!(row["wave.amplitude"], f(0.1));
            small.push(*pr);
        }
    }
    states(
        &r,
        &format!(
            "Below F = 0.2 only Ω = 0.9 with the 20 rad/s motor capsizes any sample ({} at F = 0.1).",
            pct_range(&small)
        ),
    );
}
