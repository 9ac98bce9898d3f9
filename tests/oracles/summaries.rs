//! Every column of the summary table recomputed from the sample table by code written here, on studies whose samples differ.
//!
//! rollcore's tables (`rollcore::columns`: the rows of summary.csv and samples.csv) are
//! the code under test, with the statistics behind them. The sample rows are first held
//! to each sample's metrics, field by field, under the column's name. Then each summary
//! column is recomputed from the sample rows alone: counts, means, type-7 quantiles
//! (Hyndman and Fan 1996; numpy's default), Wilson intervals with z = Φ⁻¹(0.975) =
//! 1.959963984540054 (tables), the worst-sample rule, the stabilizer-off statistics and
//! the safe-basin fraction. The studies draw their parameters, so a cell's settling times,
//! peaks and saturation fractions all differ: a wrong quantile level, interpolation or
//! ranking shows. (The Python tests recompute the CSV files with pandas in the same way.)

use std::collections::BTreeMap;

use rollcore::columns::{Value, sample_columns, sample_rows, summary_columns, summary_row};

use super::*;

/// z of a two-sided 95 % interval, Φ⁻¹(0.975), from tables.
const Z: f64 = 1.959_963_984_540_054;

/// A row as a map from column name to value.
fn named(columns: &[rollcore::columns::Column], row: Vec<Value>) -> BTreeMap<String, Value> {
    assert_eq!(columns.len(), row.len(), "one value per column");
    columns.iter().map(|c| c.name.clone()).zip(row).collect()
}

fn float(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Int(k) => Some(*k as f64),
        Value::Missing => None,
        other => panic!("not a number: {other:?}"),
    }
}

fn boolean(v: &Value) -> bool {
    match v {
        Value::Bool(b) => *b,
        other => panic!("not a bool: {other:?}"),
    }
}

/// Type-7 quantile of sorted data: h = (n − 1) q, v[⌊h⌋] + (h − ⌊h⌋)(v[⌊h⌋ + 1] − v[⌊h⌋]).
fn type7(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * q;
    let i = h.floor() as usize;
    if i + 1 >= n {
        return Some(sorted[n - 1]);
    }
    Some(sorted[i] + (h - i as f64) * (sorted[i + 1] - sorted[i]))
}

/// Wilson score interval, (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n), clamped
/// to [0, 1], exactly 0 at k = 0 and 1 at k = n.
fn wilson(k: usize, n: usize) -> (f64, f64) {
    let (kf, nf) = (k as f64, n as f64);
    let p = kf / nf;
    let d = 1.0 + Z * Z / nf;
    let centre = (p + Z * Z / (2.0 * nf)) / d;
    let half = Z * (p * (1.0 - p) / nf + Z * Z / (4.0 * nf * nf)).sqrt() / d;
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Compares `got` with `want` to within `tol` times the size of the data: a sum of n terms
/// in another order differs by ≤ n ε Σ|x|, a quantile's interpolation by a few ε max|x|.
fn check(what: &str, got: &Value, want: Option<f64>, tol: f64) {
    let got = float(got);
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => assert!(
            (g - w).abs() <= tol,
            "{what}: table {g}, recomputed {w} (tol {tol:e})"
        ),
        _ => panic!("{what}: table {got:?}, recomputed {want:?}"),
    }
}

/// The worst sample by the rule, written here: the earliest capsize; else, among the
/// samples that did not settle, the largest final |α|; else the slowest to settle; the
/// lowest index on ties.
fn worst(rows: &[BTreeMap<String, Value>]) -> Option<usize> {
    let pick = |keep: &dyn Fn(&BTreeMap<String, Value>) -> bool,
                key: &dyn Fn(&BTreeMap<String, Value>) -> f64| {
        let mut best: Option<(usize, f64)> = None;
        for (i, r) in rows.iter().enumerate().filter(|(_, r)| keep(r)) {
            let k = key(r);
            if best.is_none_or(|(_, b)| k > b) {
                best = Some((i, k));
            }
        }
        best.map(|(i, _)| i)
    };
    let capsized = |r: &BTreeMap<String, Value>| boolean(&r["capsized"]);
    pick(&capsized, &|r| {
        -float(&r["capsize_time"]).expect("a capsize time")
    })
    .or_else(|| {
        pick(&|r| !boolean(&r["settled"]), &|r| {
            float(&r["final_alpha"]).expect("final α").abs()
        })
    })
    .or_else(|| pick(&|_| true, &|r| float(&r["settling_time"]).expect("settled")))
}

/// The sample rows of a cell are its metrics, field by field, under the columns' names.
fn check_sample_row(row: &BTreeMap<String, Value>, m: &SampleMetrics) {
    let f = |x: f64| Value::Float(x);
    let opt = |x: Option<f64>| x.map_or(Value::Missing, Value::Float);
    let mut want: Vec<(&str, Value)> = vec![
        ("capsized", Value::Bool(m.capsized)),
        ("capsize_time", opt(m.capsize_time)),
        ("diverged", Value::Bool(m.diverged)),
        ("settled", Value::Bool(m.settled)),
        ("settling_time", opt(m.settling_time)),
        ("peak_abs_alpha", f(m.peak_abs_alpha)),
        ("rms_alpha", f(m.rms_alpha)),
        ("saturated_fraction", f(m.saturated_fraction)),
        (
            "saturation_episodes",
            Value::Int(u64::from(m.saturation_episodes)),
        ),
        ("peak_omega", f(m.peak_omega)),
        ("control_effort", f(m.control_effort)),
        ("run_time", f(m.run_time)),
        ("final_alpha", f(m.final_alpha)),
        ("final_rate", f(m.final_rate)),
    ];
    if let Some(o) = &m.off {
        want.extend([
            ("capsized_off", Value::Bool(o.capsized)),
            ("capsize_time_off", opt(o.capsize_time)),
            ("diverged_off", Value::Bool(o.diverged)),
            ("peak_abs_alpha_off", f(o.peak_abs_alpha)),
            ("rms_alpha_off", f(o.rms_alpha)),
        ]);
    }
    for (name, v) in want {
        assert_eq!(row.get(name), Some(&v), "sample column {name}");
    }
}

/// Runs `text` and recomputes every summary column of every cell; returns how many
/// cells had (settled samples with distinct p50 < p90 < p99 < max, a capsize, both
/// saturated and unsaturated samples).
fn recompute(text: &str) -> (usize, usize, usize) {
    let s = support::study(text);
    let cells = support::run_study(&s);
    let scols = summary_columns(&s);
    let pcols = sample_columns(&s);
    let names: Vec<&str> = scols.iter().map(|c| c.name.as_str()).collect();
    let (mut spread, mut capsizing, mut mixed) = (0, 0, 0);
    let off = s.sim().model.compare_off;
    let basin = !s.basin().is_empty();
    for r in &cells {
        let rows: Vec<BTreeMap<String, Value>> =
            sample_rows(&s, r).map(|v| named(&pcols, v)).collect();
        assert_eq!(rows.len(), r.metrics.len());
        for (row, m) in rows.iter().zip(&r.metrics) {
            check_sample_row(row, m);
        }
        let sum = named(&scols, summary_row(&s, r));
        let n = rows.len();
        let nf = n as f64;
        let col = |name: &str| -> Vec<f64> {
            rows.iter()
                .map(|row| float(&row[name]).unwrap_or_else(|| panic!("{name} missing")))
                .collect()
        };
        let sorted = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v
        };
        let count = |name: &str| rows.iter().filter(|row| boolean(&row[name])).count();
        let what = |c: &str| format!("cell {} {c}", r.index);
        // Size of the data for the tolerances.
        let big = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let sum_tol = |v: &[f64]| (v.len() as f64 + 2.0) * EPS * big(v);
        let q_tol = |v: &[f64]| 4.0 * EPS * big(v);

        check(&what("n"), &sum["n"], Some(nf), 0.0);
        let capsized = count("capsized");
        check(
            &what("capsized"),
            &sum["capsized"],
            Some(capsized as f64),
            0.0,
        );
        check(
            &what("capsize_probability"),
            &sum["capsize_probability"],
            Some(capsized as f64 / nf),
            EPS,
        );
        let (lo, hi) = wilson(capsized, n);
        // A few roundings of values ≤ 1 (the formula's are ≤ 12 deep).
        check(
            &what("capsize_ci_low"),
            &sum["capsize_ci_low"],
            Some(lo),
            16.0 * EPS,
        );
        check(
            &what("capsize_ci_high"),
            &sum["capsize_ci_high"],
            Some(hi),
            16.0 * EPS,
        );
        let diverged = count("diverged");
        check(
            &what("diverged"),
            &sum["diverged"],
            Some(diverged as f64),
            0.0,
        );

        let settled: Vec<f64> = rows
            .iter()
            .filter(|row| boolean(&row["settled"]))
            .map(|row| float(&row["settling_time"]).expect("a settled sample's time"))
            .collect();
        check(
            &what("settled_fraction"),
            &sum["settled_fraction"],
            Some(settled.len() as f64 / nf),
            EPS,
        );
        check(
            &what("settling_time_mean"),
            &sum["settling_time_mean"],
            mean(&settled),
            sum_tol(&settled),
        );
        let st = sorted(settled.clone());
        for (c, q) in [
            ("settling_time_p50", 0.5),
            ("settling_time_p90", 0.9),
            ("settling_time_p99", 0.99),
        ] {
            check(&what(c), &sum[c], type7(&st, q), q_tol(&st));
        }
        check(
            &what("settling_time_max"),
            &sum["settling_time_max"],
            st.last().copied(),
            0.0,
        );
        if let (Some(a), Some(b), Some(c), Some(d)) = (
            type7(&st, 0.5),
            type7(&st, 0.9),
            type7(&st, 0.99),
            st.last().copied(),
        ) && a < b
            && b < c
            && c < d
        {
            spread += 1;
        }

        let sat = col("saturated_fraction");
        check(
            &what("saturated_fraction_mean"),
            &sum["saturated_fraction_mean"],
            mean(&sat),
            sum_tol(&sat),
        );
        let ss = sorted(sat.clone());
        check(
            &what("saturated_fraction_p90"),
            &sum["saturated_fraction_p90"],
            type7(&ss, 0.9),
            q_tol(&ss),
        );
        check(
            &what("saturated_fraction_max"),
            &sum["saturated_fraction_max"],
            ss.last().copied(),
            0.0,
        );
        if ss[0] == 0.0 && ss[n - 1] > 0.0 {
            mixed += 1;
        }
        let episodes = col("saturation_episodes");
        check(
            &what("saturation_episodes_mean"),
            &sum["saturation_episodes_mean"],
            mean(&episodes),
            sum_tol(&episodes),
        );
        let om = sorted(col("peak_omega"));
        check(
            &what("peak_omega_p99"),
            &sum["peak_omega_p99"],
            type7(&om, 0.99),
            q_tol(&om),
        );
        check(
            &what("peak_omega_max"),
            &sum["peak_omega_max"],
            om.last().copied(),
            0.0,
        );
        let pa = sorted(col("peak_abs_alpha"));
        check(
            &what("peak_abs_alpha_p99"),
            &sum["peak_abs_alpha_p99"],
            type7(&pa, 0.99),
            q_tol(&pa),
        );
        let rms = col("rms_alpha");
        check(
            &what("rms_alpha_mean"),
            &sum["rms_alpha_mean"],
            mean(&rms),
            sum_tol(&rms),
        );
        let effort = col("control_effort");
        check(
            &what("control_effort_mean"),
            &sum["control_effort_mean"],
            mean(&effort),
            sum_tol(&effort),
        );
        assert_eq!(
            float(&sum["worst_sample"]),
            worst(&rows).map(|i| i as f64),
            "{}",
            what("worst_sample")
        );
        if capsized > 0 {
            capsizing += 1;
        }
        let mut expected = vec![
            "n",
            "capsized",
            "capsize_probability",
            "capsize_ci_low",
            "capsize_ci_high",
            "diverged",
            "settled_fraction",
            "settling_time_mean",
            "settling_time_p50",
            "settling_time_p90",
            "settling_time_p99",
            "settling_time_max",
            "saturated_fraction_mean",
            "saturated_fraction_p90",
            "saturated_fraction_max",
            "saturation_episodes_mean",
            "peak_omega_p99",
            "peak_omega_max",
            "peak_abs_alpha_p99",
            "rms_alpha_mean",
            "control_effort_mean",
            "worst_sample",
        ];

        if off {
            let k = count("capsized_off");
            check(
                &what("capsized_off"),
                &sum["capsized_off"],
                Some(k as f64),
                0.0,
            );
            check(
                &what("capsize_probability_off"),
                &sum["capsize_probability_off"],
                Some(k as f64 / nf),
                EPS,
            );
            let (lo, hi) = wilson(k, n);
            check(
                &what("capsize_ci_low_off"),
                &sum["capsize_ci_low_off"],
                Some(lo),
                16.0 * EPS,
            );
            check(
                &what("capsize_ci_high_off"),
                &sum["capsize_ci_high_off"],
                Some(hi),
                16.0 * EPS,
            );
            let d = count("diverged_off");
            check(
                &what("diverged_off"),
                &sum["diverged_off"],
                Some(d as f64),
                0.0,
            );
            let rms_off: Vec<f64> = rows
                .iter()
                .map(|row| float(&row["rms_alpha_off"]).expect("rms off"))
                .collect();
            check(
                &what("rms_alpha_off_mean"),
                &sum["rms_alpha_off_mean"],
                mean(&rms_off),
                sum_tol(&rms_off),
            );
            // Pooled over the samples that ran to the end both ways.
            let both: Vec<(f64, f64)> = rows
                .iter()
                .filter(|row| {
                    !["capsized", "diverged", "capsized_off", "diverged_off"]
                        .iter()
                        .any(|c| boolean(&row[*c]))
                })
                .map(|row| {
                    (
                        float(&row["rms_alpha"]).expect("rms"),
                        float(&row["rms_alpha_off"]).expect("rms off"),
                    )
                })
                .collect();
            let on_sq: f64 = both.iter().map(|(a, _)| a * a).sum();
            let off_sq: f64 = both.iter().map(|(_, b)| b * b).sum();
            let rr = (!both.is_empty() && off_sq > 0.0).then(|| (on_sq / off_sq).sqrt());
            // Two sums of squares in any order (n ε each, relative), halved by the root.
            check(
                &what("roll_reduction"),
                &sum["roll_reduction"],
                rr,
                (both.len() as f64 + 2.0) * EPS * rr.unwrap_or(0.0),
            );
            expected.extend([
                "capsized_off",
                "capsize_probability_off",
                "capsize_ci_low_off",
                "capsize_ci_high_off",
                "diverged_off",
                "rms_alpha_off_mean",
                "roll_reduction",
            ]);
        }
        if basin {
            check(
                &what("safe_basin_fraction"),
                &sum["safe_basin_fraction"],
                Some((n - capsized - diverged) as f64 / nf),
                EPS,
            );
            expected.push("safe_basin_fraction");
            if off {
                let lost = count("capsized_off") + count("diverged_off");
                check(
                    &what("safe_basin_fraction_off"),
                    &sum["safe_basin_fraction_off"],
                    Some((n - lost) as f64 / nf),
                    EPS,
                );
                expected.push("safe_basin_fraction_off");
            }
        }
        // Nothing in the table that was not recomputed: the statistics follow the cell's
        // coordinates (cell, gains, one column per grid axis).
        let axes = 2 + s.axes().len();
        assert_eq!(
            &names[axes..],
            expected.as_slice(),
            "the summary's statistic columns"
        );
        assert_eq!(float(&sum["cell"]), Some(r.index as f64));
    }
    (spread, capsizing, mixed)
}

/// The report study (2 gain sets × F × Ω × ω_max), with 40 drawn samples a cell and a
/// drawn damping, so that every statistic is spread.
fn varied(extra_sim: &str) -> String {
    support::REPORT_STUDY
        .replace("samples = 8", "samples = 40\ndesign = \"latin\"")
        .replace(
            "beta = 0.1",
            "beta = { dist = \"uniform\", low = 0.05, high = 0.3 }",
        )
        .replace(
            "settling_band = 0.05",
            &format!("settling_band = 0.05\n{extra_sim}"),
        )
        .replace("trajectories = true", "trajectories = false")
}

#[test]
fn every_summary_column_is_recomputed_from_the_sample_rows() {
    let (spread, capsizing, mixed) = recompute(&varied(""));
    eprintln!(
        "{spread} cells with p50 < p90 < p99 < max, {capsizing} capsizing, {mixed} mixed saturation"
    );
    assert!(
        spread >= 4 && capsizing >= 2 && mixed >= 2,
        "the study is not varied enough"
    );
}

#[test]
fn stabilizer_off_and_safe_basin_columns_are_recomputed_from_the_sample_rows() {
    let (_, capsizing, _) = recompute(&varied("compare_off = true"));
    assert!(capsizing >= 1);
    // A small basin grid, with and without the stabilizer.
    let basin = r#"
seed = 5
samples = 1
[sim]
dt = 0.02
duration = 20.0
compare_off = true
[plant]
beta = 0.1
[wave]
amplitude = [0.0, 0.1]
omega = 0.85
[basin]
alpha = { from = -0.8, to = 0.98, steps = 7 }
rate = { from = -0.8, to = 0.8, steps = 5 }
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 20.0
torque_scale = 1.0e6
[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
"#;
    let (_, capsizing, _) = recompute(basin);
    assert!(capsizing >= 1, "some initial states capsize");
}
