//! Which axes a report maps, which it fixes and which it averages over; and the cell
//! values reduced accordingly (heatmap grids, curves against one axis).

use anyhow::{anyhow, bail};

use super::data::Summary;
use super::units;

/// The axes of the heatmaps and what happens to the others.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Axis along the heatmaps' x, and the axis of the line plots when only one axis varies.
    pub x: Option<usize>,
    /// Axis along the heatmaps' y; None when the study has no second axis to map.
    pub y: Option<usize>,
    /// Axes fixed at one value (axis, index of the value).
    pub fixed: Vec<(usize, usize)>,
    /// Axes with more than one value, neither mapped nor fixed: averaged over.
    pub averaged: Vec<usize>,
}

/// Chooses the axes. `x` and `y` are keys the user named; `fix` holds `KEY=VALUE`
/// strings. Errors (input errors) name the key and what is available.
///
/// Defaults: x = `wave.omega` and y = `wave.amplitude` when both are axes with more than
/// one value; otherwise the first such axes in column order.
pub fn choose(
    summary: &Summary,
    x: Option<&str>,
    y: Option<&str>,
    fix: &[String],
) -> anyhow::Result<Selection> {
    let varying: Vec<usize> = (0..summary.axes.len())
        .filter(|&a| summary.axes[a].values.len() > 1)
        .collect();
    let list = |axes: &[usize]| {
        if axes.is_empty() {
            "none".to_owned()
        } else {
            axes.iter()
                .map(|&a| summary.axes[a].key.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let named = |flag: &str, key: &str| -> anyhow::Result<usize> {
        let Some(a) = summary.axis(key) else {
            bail!(
                "{flag} {key}: `{key}` is not a grid axis of this sweep (axes with more than one value: {})",
                list(&varying)
            );
        };
        if let [] | [_] = summary.axes[a].values.as_slice() {
            let only = summary.axes[a].values.first().map_or_else(
                || "no value".to_owned(),
                |v| format!("only one value ({v})"),
            );
            bail!(
                "{flag} {key}: the axis `{key}` has {only}; axes with more than one value: {}",
                list(&varying)
            );
        }
        Ok(a)
    };
    let x = x.map(|k| named("--x", k)).transpose()?;
    let y = y.map(|k| named("--y", k)).transpose()?;
    if let (Some(a), Some(b)) = (x, y)
        && a == b
    {
        bail!(
            "--x and --y both name `{}`: choose two different axes",
            summary.axes[a].key
        );
    }

    let mut fixed: Vec<(usize, usize)> = Vec::new();
    for item in fix {
        let (key, value) = item.split_once('=').ok_or_else(|| {
            anyhow!("--fix {item}: expected KEY=VALUE, e.g. --fix actuator.omega_max=31.4")
        })?;
        let (key, value) = (key.trim(), value.trim());
        let Some(a) = summary.axis(key) else {
            bail!(
                "--fix {item}: `{key}` is not a grid axis of this sweep (axes: {})",
                list(&(0..summary.axes.len()).collect::<Vec<_>>())
            );
        };
        let axis = &summary.axes[a];
        let values = axis
            .values
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        let v: f64 = value.parse().map_err(|_| {
            anyhow!("--fix {item}: `{value}` is not a number (values of {key}: {values})")
        })?;
        let Some(i) = axis.find(v) else {
            bail!("--fix {item}: {v} is not a value of the axis {key} (its values: {values})");
        };
        if fixed.iter().any(|&(b, _)| b == a) {
            bail!("--fix {item}: `{key}` is fixed twice");
        }
        if x == Some(a) || y == Some(a) {
            bail!("--fix {item}: `{key}` is mapped by --x or --y, so it cannot also be fixed");
        }
        fixed.push((a, i));
    }
    let free: Vec<usize> = varying
        .iter()
        .copied()
        .filter(|a| !fixed.iter().any(|&(b, _)| b == *a))
        .collect();

    let pick = |taken: Option<usize>, prefer: &str| -> Option<usize> {
        let candidates: Vec<usize> = free.iter().copied().filter(|&a| Some(a) != taken).collect();
        summary
            .axis(prefer)
            .filter(|a| candidates.contains(a))
            .or_else(|| candidates.first().copied())
    };
    let (x, y) = match (x, y) {
        (Some(x), Some(y)) => (Some(x), Some(y)),
        (Some(x), None) => (Some(x), pick(Some(x), "wave.amplitude")),
        (None, Some(y)) => (pick(Some(y), "wave.omega"), Some(y)),
        (None, None) => {
            let both = summary
                .axis("wave.omega")
                .zip(summary.axis("wave.amplitude"))
                .filter(|(a, b)| free.contains(a) && free.contains(b));
            match both {
                Some((a, b)) => (Some(a), Some(b)),
                None => (free.first().copied(), free.get(1).copied()),
            }
        }
    };
    let averaged = free
        .into_iter()
        .filter(|&a| Some(a) != x && Some(a) != y)
        .collect();
    Ok(Selection {
        x,
        y,
        fixed,
        averaged,
    })
}

impl Selection {
    /// Whether a row (by its axis value indices; None: not on the axis) lies in the
    /// fixed slice.
    pub fn keeps(&self, at: &[Option<usize>]) -> bool {
        self.fixed
            .iter()
            .all(|&(a, i)| at.get(a).copied().flatten() == Some(i))
    }

    /// Whether summary row `r` lies in the fixed slice.
    pub fn keeps_row(&self, summary: &Summary, r: usize) -> bool {
        self.fixed
            .iter()
            .all(|&(a, i)| summary.axis_index[a][r] == i)
    }

    /// What the reduction does with the other axes, for titles: "mean over …; … = …",
    /// or "" when nothing is fixed or averaged. `also_averaged` are axes that a particular
    /// figure averages over besides [`Selection::averaged`].
    pub fn describe(&self, summary: &Summary, also_averaged: &[usize]) -> String {
        let mut parts = Vec::new();
        let averaged: Vec<usize> = also_averaged
            .iter()
            .chain(&self.averaged)
            .copied()
            .collect();
        if !averaged.is_empty() {
            let names: Vec<String> = averaged
                .iter()
                .map(|&a| {
                    let axis = &summary.axes[a];
                    format!("{} ({} values)", units::label(&axis.key), axis.values.len())
                })
                .collect();
            parts.push(format!("mean over {}", names.join(", ")));
        }
        for &(a, i) in &self.fixed {
            let axis = &summary.axes[a];
            parts.push(format!("{} = {}", units::label(&axis.key), axis.values[i]));
        }
        parts.join("; ")
    }
}

/// A metric over two axes for one gain set: `values[j * nx + i]` at x value i, y value
/// j, the mean over the selected cells there where it is defined (None: no cell, or the
/// statistic is undefined in all of them), and whether that value hides something.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Number of x values.
    pub nx: usize,
    /// Number of y values.
    pub ny: usize,
    /// Row-major values, y outer.
    pub values: Vec<Option<f64>>,
    /// Per square: the value leaves out part of what it reduces: a cell where the
    /// statistic is undefined, or where it covers only part of the samples (a settled
    /// fraction below 1 for a settling time).
    pub partial: Vec<bool>,
}

/// The grid of `metric` for gain set `gain` over axes (x, y) of the selection. `coverage`
/// is the fraction of each cell's samples that the metric covers (the settled fraction
/// for a settling time; None: all of them).
pub fn grid(
    summary: &Summary,
    sel: &Selection,
    (x, y): (usize, usize),
    metric: &[Option<f64>],
    coverage: Option<&[Option<f64>]>,
    gain: usize,
) -> Grid {
    let (nx, ny) = (summary.axes[x].values.len(), summary.axes[y].values.len());
    let mut sum = vec![0.0; nx * ny];
    let mut count = vec![0u64; nx * ny];
    let mut partial = vec![false; nx * ny];
    // Rows in file order: a fixed summation order.
    for (r, value) in metric.iter().enumerate().take(summary.len()) {
        if summary.gain_of_row[r] != gain || !sel.keeps_row(summary, r) {
            continue;
        }
        let k = summary.axis_index[y][r] * nx + summary.axis_index[x][r];
        let covered = coverage.is_none_or(|c| c[r].is_some_and(|f| f >= 1.0));
        if !covered || value.is_none() {
            partial[k] = true;
        }
        if let Some(v) = *value {
            sum[k] += v;
            count[k] += 1;
        }
    }
    let values: Vec<Option<f64>> = sum
        .iter()
        .zip(&count)
        .map(|(&s, &c)| (c > 0).then(|| s / c as f64))
        .collect();
    // An undefined square shows itself (grey); only a value can hide something.
    let partial = partial
        .iter()
        .zip(&values)
        .map(|(&p, v)| p && v.is_some())
        .collect();
    Grid {
        nx,
        ny,
        values,
        partial,
    }
}

/// `metric` against the values of `axis` for gain set `gain`: the mean over the
/// selected cells at each value where it is defined.
pub fn curve(
    summary: &Summary,
    sel: &Selection,
    axis: usize,
    metric: &[Option<f64>],
    gain: usize,
) -> Vec<(f64, Option<f64>)> {
    let n = summary.axes[axis].values.len();
    let mut sum = vec![0.0; n];
    let mut count = vec![0u64; n];
    for (r, value) in metric.iter().enumerate().take(summary.len()) {
        if summary.gain_of_row[r] != gain || !sel.keeps_row(summary, r) {
            continue;
        }
        if let Some(v) = *value {
            let k = summary.axis_index[axis][r];
            sum[k] += v;
            count[k] += 1;
        }
    }
    summary.axes[axis]
        .values
        .iter()
        .zip(sum.iter().zip(&count))
        .map(|(&x, (&s, &c))| (x, (c > 0).then(|| s / c as f64)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::data::read_summary;
    use super::*;

    fn resonance_like() -> Summary {
        let dir = tempfile::tempdir().expect("tmp");
        let mut text = String::from(
            "cell,gains,wave.amplitude,wave.omega,actuator.omega_max,n,capsize_probability\n",
        );
        let mut cell = 0;
        for g in ["a", "b"] {
            for f in [0.1, 0.2] {
                for w in [0.8, 0.9, 1.0] {
                    for m in [20.0, 50.0] {
                        let p = if m == 20.0 { f * w } else { 0.0 };
                        text.push_str(&format!("{cell},{g},{f},{w},{m},10,{p}\n"));
                        cell += 1;
                    }
                }
            }
        }
        let p = dir.path().join("summary.csv");
        std::fs::write(&p, text).expect("written");
        read_summary(&p, None).expect("a summary")
    }

    #[test]
    fn defaults_map_omega_against_amplitude_and_average_the_rest() -> anyhow::Result<()> {
        let s = resonance_like();
        let sel = choose(&s, None, None, &[])?;
        assert_eq!(sel.x, s.axis("wave.omega"));
        assert_eq!(sel.y, s.axis("wave.amplitude"));
        assert_eq!(sel.averaged, [2]);
        assert!(
            sel.describe(&s, &[])
                .starts_with("mean over motor top speed")
        );
        let p = s.column("capsize_probability").expect("column");
        let g = grid(&s, &sel, (1, 0), p, None, 0);
        assert_eq!((g.nx, g.ny), (3, 2));
        assert!(g.partial.iter().all(|&p| !p));
        // Mean over omega_max of (F·Ω, 0): F·Ω / 2.
        assert_eq!(g.values[0], Some(0.1 * 0.8 / 2.0));
        assert_eq!(g.values[5], Some(0.2 * 1.0 / 2.0));
        Ok(())
    }

    #[test]
    fn a_square_that_averages_over_unsettled_cells_is_marked() -> anyhow::Result<()> {
        // Settled fraction 1 at ω_max = 50, 0.2 at 20 (F·Ω·... as the capsize column):
        // a p90 defined in both cells, but the one at 20 covers a fifth of its samples.
        let s = resonance_like();
        let sel = choose(&s, None, None, &[])?;
        let p90: Vec<Option<f64>> = (0..s.len()).map(|r| Some(r as f64)).collect();
        let settled: Vec<Option<f64>> = (0..s.len())
            .map(|r| Some(if s.rows[r][4] == "20" { 0.2 } else { 1.0 }))
            .collect();
        let g = grid(&s, &sel, (1, 0), &p90, Some(&settled), 0);
        assert!(
            g.partial.iter().all(|&p| p),
            "every square averages an unsettled cell"
        );
        let all: Vec<Option<f64>> = vec![Some(1.0); s.len()];
        let g = grid(&s, &sel, (1, 0), &p90, Some(&all), 0);
        assert!(g.partial.iter().all(|&p| !p));
        // Undefined in one of the two averaged cells: marked too.
        let mut holes = p90.clone();
        holes[0] = None;
        let g = grid(&s, &sel, (1, 0), &holes, None, 0);
        assert!(g.partial[0] && !g.partial[1]);
        assert_eq!(g.values[0], Some(1.0));
        Ok(())
    }

    #[test]
    fn a_fixed_axis_slices_the_grid() -> anyhow::Result<()> {
        let s = resonance_like();
        let sel = choose(
            &s,
            Some("wave.amplitude"),
            None,
            &["actuator.omega_max=20".into()],
        )?;
        assert_eq!(sel.x, Some(0));
        assert_eq!(sel.y, Some(1));
        assert!(sel.averaged.is_empty());
        assert_eq!(sel.fixed, [(2, 0)]);
        let p = s.column("capsize_probability").expect("column");
        let c = curve(&s, &sel, 0, p, 1);
        assert_eq!(c.len(), 2);
        assert_eq!(c[1].1, Some((0.2 * 0.8 + 0.2 * 0.9 + 0.2 * 1.0) / 3.0));
        Ok(())
    }

    #[test]
    fn wrong_keys_and_values_name_what_exists() {
        let s = resonance_like();
        let e = |x: Option<&str>, y: Option<&str>, fix: &[&str]| {
            let fix: Vec<String> = fix.iter().map(|f| f.to_string()).collect();
            format!("{:#}", choose(&s, x, y, &fix).expect_err("an error"))
        };
        let m = e(Some("wave.height"), None, &[]);
        assert!(m.contains("`wave.height` is not a grid axis"), "{m}");
        assert!(
            m.contains("wave.amplitude, wave.omega, actuator.omega_max"),
            "{m}"
        );
        let m = e(None, None, &["actuator.omega_max=30"]);
        assert!(
            m.contains("30 is not a value of the axis actuator.omega_max"),
            "{m}"
        );
        assert!(m.contains("its values: 20, 50"), "{m}");
        let m = e(None, None, &["actuator.omega_max"]);
        assert!(m.contains("expected KEY=VALUE"), "{m}");
        let m = e(Some("wave.omega"), Some("wave.omega"), &[]);
        assert!(m.contains("two different axes"), "{m}");
        let m = e(Some("wave.omega"), None, &["wave.omega=0.8"]);
        assert!(m.contains("cannot also be fixed"), "{m}");
    }
}
