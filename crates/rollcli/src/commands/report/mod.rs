//! `rollcli report`: figures of a finished sweep, as one self-contained HTML file (inline
//! SVG, no script, no network) and, on request, as PNG files.
//!
//! From a sweep's output directory it draws:
//!
//! - heatmaps of the capsize probability and of the p90 settling time over two grid axes
//!   (one panel per gain set), the other axes averaged over or fixed at a value, and the
//!   same for extra metrics a summary may carry (`capsize_probability_off`,
//!   `roll_reduction`, `safe_basin_fraction`);
//! - for exposure studies, every cell's capsize rate (per hour when the ship has a roll
//!   period) with its Garwood 95 % interval on a log scale, a cell without a capsize as
//!   its one-sided upper bound; for sequential studies, the samples each cell used and
//!   whether it stopped at its target or ran out of budget;
//! - the settling-time distribution of each gain set (from `samples.csv`; without it,
//!   from the cells' p90);
//! - the saturated-time fraction against the wave moment F;
//! - the time series of the worst recorded samples (`trajectories.mcap`);
//! - and the table of cells, under the study's settings (`run.json`).
//!
//! Whatever is missing (a file, a second axis to map) becomes a note in the report and
//! on stderr; only a directory without a readable `summary.csv` is refused.

mod data;
mod figures;
mod html;
mod select;
mod trajectories;
mod units;

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::Value;

use self::data::{Summary, SweepDir};
use self::figures::{
    Curve, Ecdf, Estimate, EstimateSeries, Figure, Heatmap, Lines, LogEstimates, Palette, Plot,
    Scale, Traces,
};
use self::select::Selection;
use crate::cli::ReportArgs;
use crate::failure::Failure;
use crate::outdir::{self, Kind, OutDir};
use crate::output::write_atomically;

/// Extra summary statistics drawn as heatmaps when the summary has them.
const OPTIONAL_METRICS: [&str; 3] = [
    "capsize_probability_off",
    "roll_reduction",
    "safe_basin_fraction",
];

/// A report: its figures and notes.
struct Report {
    figures: Vec<Figure>,
    notes: Vec<String>,
    selection: String,
}

/// Runs `rollcli report`.
pub fn run(o: &ReportArgs) -> Result<(), Failure> {
    if let Some(p) = &o.output
        && p.is_dir()
    {
        return Err(Failure::input(format!(
            "-o {} is a directory; give the HTML file's name, e.g. -o {}",
            p.display(),
            p.join("report.html").display()
        )));
    }
    let html_path = match (&o.output, &o.png) {
        (Some(p), _) => Some(p.clone()),
        (None, None) => Some(o.dir.join("report.html")),
        (None, Some(_)) => None,
    };
    let sweep = data::read_dir(&o.dir).map_err(Failure::Input)?;
    let sel = select::choose(&sweep.summary, o.x.as_deref(), o.y.as_deref(), &o.fix)
        .map_err(Failure::Input)?;
    // The directories written into, each under its lock, taken once the input is known
    // good; the sweep's files are then checked against run.json under the lock. A
    // directory rollcli does not manage, given with -o FILE, is the user's choice.
    let mut locks: Vec<OutDir> = Vec::new();
    if let Some(d) = html_path.as_ref().map(|p| parent_of(p))
        && d.is_dir()
        && (same_dir(&d, &o.dir) || d.join(outdir::META).is_dir())
    {
        locks.push(OutDir::lock(&d)?);
    }
    if let Some(run) = &sweep.run
        && let Ok(info) = serde_json::from_value::<rollcore::RunInfo>(run.clone())
        && !info.files.is_empty()
    {
        outdir::verify_run(&o.dir, &info, true).map_err(|why| {
            Failure::input(format!("cannot report on {}: {why}", o.dir.display()))
        })?;
    }
    let report = build(&sweep, &sel, usize::from(o.worst));
    if !o.quiet {
        for n in &report.notes {
            eprintln!("note: {n}");
        }
    }
    if let Some(path) = &html_path {
        claim(&mut locks, path)?;
        let svgs = report
            .figures
            .iter()
            .map(Figure::svg)
            .collect::<anyhow::Result<Vec<String>>>()?;
        let page_figures: Vec<html::PageFigure<'_>> = report
            .figures
            .iter()
            .zip(&svgs)
            .map(|(f, svg)| html::PageFigure {
                id: &f.id,
                title: &f.title,
                subtitle: &f.subtitle,
                caption: &f.caption,
                svg,
            })
            .collect();
        let heading = format!("rollstab report: {}", heading_name(&sweep));
        let doc = html::document(&html::Page {
            heading: &heading,
            run: sweep.run.as_ref(),
            selection: &report.selection,
            notes: &report.notes,
            figures: &page_figures,
            summary: &sweep.summary,
        });
        write_atomically(path, |w| {
            std::io::Write::write_all(w, doc.as_bytes())?;
            Ok(())
        })
        .with_context(|| format!("cannot write the report {}", path.display()))?;
        if !o.quiet {
            eprintln!(
                "wrote {} ({} figures, {} cells)",
                path.display(),
                report.figures.len(),
                sweep.summary.len()
            );
        }
    }
    if let Some(dir) = &o.png {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the directory {}", dir.display()))?;
        // A directory rollcli manages (the sweep's) is locked; any other is the
        // user's choice for the figures, whose files of the same names are replaced.
        if dir.join(outdir::META).is_dir() && !locks.iter().any(|l| same_dir(l.path(), dir)) {
            locks.push(OutDir::lock(dir)?);
        }
        for f in &report.figures {
            let bytes = f.png()?;
            let path = dir.join(format!("{}.png", f.id));
            claim(&mut locks, &path)?;
            write_atomically(&path, |w| {
                std::io::Write::write_all(w, &bytes)?;
                Ok(())
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
        if !o.quiet {
            eprintln!(
                "wrote {} PNG figures into {}",
                report.figures.len(),
                dir.display()
            );
        }
    }
    Ok(())
}

/// The directory a file is written into.
fn parent_of(p: &Path) -> PathBuf {
    p.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// Whether two paths name the same existing directory.
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Records `path` as a report's file in the locked directory that holds it (refusing
/// to replace a file rollcli did not write there, or a sweep's).
fn claim(locks: &mut [OutDir], path: &Path) -> Result<(), Failure> {
    let dir = parent_of(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if let Some(l) = locks.iter_mut().find(|l| same_dir(l.path(), &dir)) {
        l.claim(&name, Kind::Report)?;
    }
    Ok(())
}

/// The study's file name, or the directory's.
fn heading_name(sweep: &SweepDir) -> String {
    sweep
        .run
        .as_ref()
        .and_then(|r| r.get("config_path")?.as_str().map(str::to_owned))
        .unwrap_or_else(|| sweep.dir.display().to_string())
}

/// "name (k1 = 2, k2 = 3)" per gain set, from run.json when it has them.
fn gain_captions(sweep: &SweepDir) -> Vec<String> {
    let gains = sweep
        .run
        .as_ref()
        .and_then(|r| r.get("config")?.get("gains")?.as_array().cloned())
        .unwrap_or_default();
    sweep
        .summary
        .gain_sets
        .iter()
        .map(|name| {
            let g = gains
                .iter()
                .find(|g| g.get("name").and_then(Value::as_str) == Some(name));
            let k = |key: &str| g.and_then(|g| g.get(key)).and_then(Value::as_f64);
            match (k("k1"), k("k2")) {
                (Some(k1), Some(k2)) => format!("gains {name} (k1 = {k1}, k2 = {k2})"),
                _ => format!("gains {name}"),
            }
        })
        .collect()
}

/// Tick labels of an axis' values.
fn ticks(summary: &Summary, axis: usize) -> Vec<String> {
    summary.axes[axis]
        .values
        .iter()
        .map(|&v| html::sig4(v))
        .collect()
}

fn build(sweep: &SweepDir, sel: &Selection, worst: usize) -> Report {
    let s = &sweep.summary;
    let mut notes = sweep.notes.clone();
    let mut figures = Vec::new();
    let gains = gain_captions(sweep);
    let key = |a: Option<usize>| a.map(|a| s.axes[a].key.clone());

    let selection = match (key(sel.x), key(sel.y)) {
        (Some(x), Some(y)) => {
            let what = sel.describe(s, &[]);
            format!(
                "Heatmaps: {} across, {} up{}. Choose with --x, --y and --fix KEY=VALUE.",
                units::title(&x),
                units::title(&y),
                if what.is_empty() {
                    String::new()
                } else {
                    format!("; {what}")
                }
            )
        }
        (Some(x), None) => {
            notes.push(format!(
                "the study has only one grid axis with more than one value ({x}): there are no two axes to map, so the figures are curves against {x}"
            ));
            format!("Curves against {}.", units::title(&x))
        }
        _ => {
            notes.push(
                "no grid axis has more than one value: there are no heatmaps or curves; the settling distributions and the table show the study".to_owned(),
            );
            "No grid axis varies.".to_owned()
        }
    };

    // A rare-event study's summary has the estimate and its interval per cell, and no
    // settling or saturation statistics: its figures are the two below.
    let rare = s.header.iter().any(|h| h == "method");
    // The maps (or, with a single varying axis, curves) of the main and the extra metrics.
    let mut metrics = vec![
        ("capsize_probability", Palette::Risk),
        ("settling_time_p90", Palette::Viridis),
    ];
    if rare {
        metrics.clear();
    }
    metrics.extend(
        OPTIONAL_METRICS
            .iter()
            .filter(|m| s.column(m).is_some())
            .map(|&m| (m, Palette::Viridis)),
    );
    for (metric, palette) in metrics {
        let Some(column) = s.column(metric) else {
            notes.push(format!(
                "summary.csv has no `{metric}` column: it is not drawn"
            ));
            continue;
        };
        match (sel.x, sel.y) {
            (Some(x), Some(y)) => {
                figures.push(heatmap(s, sel, &gains, metric, column, palette, x, y))
            }
            (Some(x), None) => figures.push(curves(s, sel, &gains, metric, column, x)),
            _ => {}
        }
    }

    figures.extend(rare_probability(s, sel, &gains, &mut notes));
    figures.extend(level_curve(sweep, sel, &gains, &mut notes));
    figures.extend(rates(s, sel, &gains));
    figures.extend(samples_used(s, sel, &gains));
    if !rare {
        figures.push(settling(sweep, sel, &mut notes));
    }

    // Saturation against F (or against the mapped x axis when F does not vary).
    let f_axis = s
        .axis("wave.amplitude")
        .filter(|a| s.axes[*a].values.len() > 1 && !sel.fixed.iter().any(|(b, _)| b == a))
        .or(sel.x)
        .filter(|_| !rare);
    match (f_axis, s.column("saturated_fraction_mean")) {
        (Some(axis), Some(mean)) => {
            figures.push(saturation(s, sel, axis, mean));
        }
        (None, _) => {}
        (_, None) => notes.push(
            "summary.csv has no `saturated_fraction_mean` column: no saturation figure".to_owned(),
        ),
    }

    if worst > 0
        && let Some(path) = &sweep.trajectories
    {
        let kept: std::collections::HashSet<u64> = (0..s.len())
            .filter(|&r| sel.keeps_row(s, r))
            .filter_map(|r| s.rows[r][s.cell_column()].parse().ok())
            .collect();
        match trajectories::read_worst(path, worst, |c| kept.contains(&c)) {
            Ok(runs) if runs.is_empty() => notes.push(format!(
                "{} records none of the selected cells",
                path.display()
            )),
            Ok(runs) => figures.push(traces(sweep, sel, runs)),
            Err(e) => notes.push(format!("{e:#}: no time series are shown")),
        }
    }
    // A ship's study: each plant unit in a title also gets its size in seconds or degrees.
    if let Some(ship) = sweep.run.as_ref().and_then(units::ShipUnits::from_run) {
        for f in &mut figures {
            for t in f.plot.titles_mut().into_iter().chain([
                &mut f.title,
                &mut f.subtitle,
                &mut f.caption,
            ]) {
                *t = ship.annotate(t);
            }
        }
    }
    Report {
        figures,
        notes,
        selection,
    }
}

#[allow(clippy::too_many_arguments)]
fn heatmap(
    s: &Summary,
    sel: &Selection,
    gains: &[String],
    metric: &str,
    column: &[Option<f64>],
    palette: Palette,
    x: usize,
    y: usize,
) -> Figure {
    // A settling time covers only the settled samples: mark where that is not all.
    let settling = metric.starts_with("settling");
    let coverage = settling.then(|| s.column("settled_fraction")).flatten();
    let panels: Vec<(String, select::Grid)> = (0..s.gain_sets.len())
        .map(|g| {
            let grid = select::grid(s, sel, (x, y), column, coverage, g);
            (gains[g].clone(), grid)
        })
        .collect();
    let any_partial = panels.iter().any(|(_, g)| g.partial.iter().any(|&p| p));
    let fixed = units::is_fraction(metric).then_some((0.0, 1.0));
    let scale = Scale::new(
        panels
            .iter()
            .flat_map(|(_, g)| g.values.iter().flatten().copied()),
        fixed,
        palette,
        units::title(metric),
    );
    let what = sel.describe(s, &[]);
    let missing = if settling {
        " Grey: no sample of those cells settled."
    } else {
        " Grey: undefined in those cells."
    };
    let averaged = if sel.averaged.is_empty() {
        ""
    } else {
        " Each square is the mean over the averaged axes' cells where it is defined."
    };
    let marked = match (any_partial, settling) {
        (false, _) => "",
        (true, true) => {
            " A value marked * is over the settled samples only: in that square some samples did not settle (a settled fraction below 1, or none settled in one of the cells averaged); read it beside the capsize map."
        }
        (true, false) => " A value marked * leaves out cells where the statistic is undefined.",
    };
    Figure {
        id: format!("{}-map", metric.replace('_', "-")),
        title: capitalized(&units::label(metric)),
        subtitle: capitalized(&what),
        caption: format!(
            "{} per cell, one panel per gain set, over {} and {}.{averaged}{missing}{marked}",
            capitalized(&units::title(metric)),
            units::title(&s.axes[x].key),
            units::title(&s.axes[y].key)
        ),
        plot: Plot::Heatmap(Heatmap {
            x_title: units::title(&s.axes[x].key),
            x_ticks: ticks(s, x),
            y_title: units::title(&s.axes[y].key),
            y_ticks: ticks(s, y),
            panels,
            scale,
        }),
    }
}

/// A series of cells for estimates drawn per cell.
struct CellSeries {
    /// Gain set and the other axes' value indices: what the series' cells share.
    key: Vec<usize>,
    /// Legend entry.
    name: String,
    /// Category colour index.
    colour: usize,
    /// (summary row, x) of its cells.
    rows: Vec<(usize, f64)>,
}

/// The kept rows grouped into series for estimates against the selection's x axis: one
/// series per gain set and per combination of the other varying axes' values (estimates
/// with their own intervals are drawn per cell, never averaged). Returns the x axis'
/// title and the series.
fn cell_series(s: &Summary, sel: &Selection, gains: &[String]) -> (String, Vec<CellSeries>) {
    let others: Vec<usize> = sel
        .y
        .into_iter()
        .chain(sel.averaged.iter().copied())
        .collect();
    let mut series: Vec<CellSeries> = Vec::new();
    for r in (0..s.len()).filter(|&r| sel.keeps_row(s, r)) {
        let g = s.gain_of_row[r];
        let mut key = vec![g];
        key.extend(others.iter().map(|&a| s.axis_index[a][r]));
        let x = sel.x.map_or(0.0, |a| s.axes[a].values[s.axis_index[a][r]]);
        match series.iter_mut().find(|c| c.key == key) {
            Some(c) => c.rows.push((r, x)),
            None => {
                let mut name = gains[g].clone();
                for &a in &others {
                    let v = s.axes[a].values[s.axis_index[a][r]];
                    name.push_str(&format!(
                        ", {} = {}",
                        units::label(&s.axes[a].key),
                        html::sig4(v)
                    ));
                }
                let colour = series.len();
                series.push(CellSeries {
                    key,
                    name,
                    colour,
                    rows: vec![(r, x)],
                });
            }
        }
    }
    let x_title = sel.x.map_or_else(
        || "(no grid axis varies)".to_owned(),
        |a| units::title(&s.axes[a].key),
    );
    (x_title, series)
}

/// The kept rows as estimate series (grouped as [`cell_series`] groups them), each row's
/// estimate given by `point(row, x)`; rows it gives `None` for are left out. Returns the x
/// axis' title and the series.
fn estimate_series(
    s: &Summary,
    sel: &Selection,
    gains: &[String],
    mut point: impl FnMut(usize, f64) -> Option<Estimate>,
) -> (String, Vec<EstimateSeries>) {
    let (x_title, groups) = cell_series(s, sel, gains);
    let mut series = Vec::with_capacity(groups.len());
    for c in groups {
        let points = c
            .rows
            .into_iter()
            .filter_map(|(r, x)| point(r, x))
            .collect();
        series.push(EstimateSeries {
            name: c.name,
            colour: c.colour,
            points,
        });
    }
    (x_title, series)
}

/// Exposure studies: the capsize rate of every cell with its Garwood 95 % interval
/// (per hour when the ship has a roll period), a cell without a capsize as its one-sided
/// 95 % upper bound, against the x axis on a log scale.
fn rates(s: &Summary, sel: &Selection, gains: &[String]) -> Option<Figure> {
    let per_hour = s.column("capsize_rate_per_hour").is_some();
    let prefix = if per_hour {
        "capsize_rate_per_hour"
    } else {
        "capsize_rate"
    };
    let rate = s.column(prefix)?;
    let low = s.column(&format!("{prefix}_ci_low"))?;
    let high = s.column(&format!("{prefix}_ci_high"))?;
    let bound = s.column(&format!("{prefix}_upper_95"))?;
    let count = s.column("capsizes_exposed");
    let (x_title, series) = estimate_series(s, sel, gains, |r, x| {
        let none = count.map_or(rate[r] == Some(0.0), |c| c[r] == Some(0.0));
        Some(if none {
            Estimate {
                x,
                value: None,
                low: 0.0,
                high: bound[r]?,
                open: false,
            }
        } else {
            Estimate {
                x,
                value: Some(rate[r]?),
                low: low[r]?,
                high: high[r]?,
                open: false,
            }
        })
    });
    let unit = if per_hour {
        "per hour of ship time (the roll period from [ship])"
    } else {
        "per unit of plant time 1/ω0 (give ship.roll_period for rates per hour)"
    };
    Some(Figure {
        id: "capsize-rate".to_owned(),
        title: "How often the ship capsizes: capsize rate with its 95 % interval".to_owned(),
        subtitle: capitalized(&sel.describe(s, &[])),
        caption: format!(
            "Each cell's capsizes after the burn-in over the exposure it observed, {unit}, on a logarithmic scale: the dot is the rate, the bar its exact Poisson (Garwood) 95 % interval. A cell that saw no capsize shows its one-sided 95 % upper bound as a bar with an arrow down. One series per gain set and per value of the other varying axes; cells are not averaged."
        ),
        plot: Plot::LogEstimates(LogEstimates {
            x_title,
            y_title: units::title(prefix),
            series,
            scatter: false,
        }),
    })
}

/// Rare-event studies (`[rare]`): every cell's capsize probability with the 95 %
/// Student-t interval of its independent runs, against the x axis on a log scale.
fn rare_probability(
    s: &Summary,
    sel: &Selection,
    gains: &[String],
    notes: &mut Vec<String>,
) -> Option<Figure> {
    let p = s.column("capsize_probability")?;
    let low = s.column("capsize_probability_low")?;
    let high = s.column("capsize_probability_high")?;
    let method_col = s.header.iter().position(|h| h == "method")?;
    let mut zero = 0usize;
    let (x_title, series) = estimate_series(s, sel, gains, |r, x| {
        let v = p[r]?;
        if v <= 0.0 {
            zero += 1;
            return None;
        }
        Some(Estimate {
            x,
            value: Some(v),
            low: low[r]?,
            high: high[r]?,
            open: false,
        })
    });
    if zero > 0 {
        notes.push(format!(
            "{zero} cell(s) have a capsize probability of 0 (every run died out before a capsize): they are not drawn on the logarithmic scale; more replicas (samples) per run reach them"
        ));
    }
    let mut methods: Vec<&str> = s.rows.iter().map(|r| r[method_col].as_str()).collect();
    methods.sort_unstable();
    methods.dedup();
    let method = methods
        .iter()
        .map(|m| match *m {
            "splitting" => "adaptive multilevel splitting",
            "subset" => "subset simulation",
            other => other,
        })
        .collect::<Vec<_>>()
        .join(" and ");
    Some(Figure {
        id: "rare-probability".to_owned(),
        title: "How often the ship capsizes: capsize probability with its 95 % interval".to_owned(),
        subtitle: capitalized(&sel.describe(s, &[])),
        caption: format!(
            "Each cell's probability of a capsize within the window, estimated by {method} ([rare]), on a logarithmic scale: the dot is the mean of the cell's independent runs, the bar the 95 % Student-t interval of their spread (summary.csv's capsize_probability_low and _high). One series per gain set and per value of the other varying axes; cells are not averaged."
        ),
        plot: Plot::LogEstimates(LogEstimates {
            x_title,
            y_title: "P(capsize in the window)".to_owned(),
            series,
            scatter: false,
        }),
    })
}

/// The most cells the level curve draws.
const LEVEL_CURVE_CELLS: usize = 8;

/// Rare-event studies: each run's levels Z_q against the product of its conditional
/// probabilities up to them, its estimate of P(score > Z_q), per cell (`levels.csv`).
fn level_curve(
    sweep: &SweepDir,
    sel: &Selection,
    gains: &[String],
    notes: &mut Vec<String>,
) -> Option<Figure> {
    let path = sweep.levels.as_ref()?;
    let s = &sweep.summary;
    let levels = match data::read_levels(path) {
        Ok(l) => l,
        Err(e) => {
            notes.push(format!("{e:#}: no level curve"));
            return None;
        }
    };
    let cell_col = s.cell_column();
    let kept: Vec<usize> = (0..s.len()).filter(|&r| sel.keeps_row(s, r)).collect();
    if kept.len() > LEVEL_CURVE_CELLS {
        notes.push(format!(
            "the level curve shows the first {LEVEL_CURVE_CELLS} of the {} selected cells; --fix KEY=VALUE selects others",
            kept.len()
        ));
    }
    let varying: Vec<usize> = (0..s.axes.len())
        .filter(|&a| s.axes[a].values.len() > 1)
        .collect();
    let series: Vec<EstimateSeries> = kept
        .into_iter()
        .take(LEVEL_CURVE_CELLS)
        .enumerate()
        .filter_map(|(colour, r)| {
            let cell: u64 = s.rows[r][cell_col].parse().ok()?;
            let mut name = format!("cell {cell}: {}", gains[s.gain_of_row[r]]);
            for &a in &varying {
                let v = s.axes[a].values[s.axis_index[a][r]];
                name.push_str(&format!(
                    ", {} = {}",
                    units::label(&s.axes[a].key),
                    html::sig4(v)
                ));
            }
            let mut points = Vec::new();
            let mut run = None;
            let mut product = 1.0;
            for l in levels.iter().filter(|l| l.cell == cell) {
                if run != Some(l.run) {
                    run = Some(l.run);
                    product = 1.0;
                }
                product *= l.survival;
                if let Some(z) = l.level
                    && product > 0.0
                {
                    points.push(Estimate {
                        x: z,
                        value: Some(product),
                        low: product,
                        high: product,
                        open: false,
                    });
                }
            }
            Some(EstimateSeries {
                name,
                colour,
                points,
            })
        })
        .collect();
    if series.iter().all(|c| c.points.is_empty()) {
        return None;
    }
    Some(Figure {
        id: "level-curve".to_owned(),
        title: "The level curve: how the runs climbed toward the capsize".to_owned(),
        subtitle: capitalized(&sel.describe(s, &[])),
        caption: "Each dot is one level Z_q of one run (levels.csv): across, the level of the reaction coordinate (1 at the capsize threshold); up, on a logarithmic scale, the product of the run's conditional probabilities up to it, the run's estimate of P(score > Z_q). A cell's runs trace the exceedance curve of its score; where they fan out the estimate is uncertain, and a curve that flattens means levels that barely rise (ties or chains that do not move). The capsize probability of the figure above is where each curve would meet the capsize.".to_owned(),
        plot: Plot::LogEstimates(LogEstimates {
            x_title: "level Z_q of the reaction coordinate".to_owned(),
            y_title: "P(score > Z_q), per run".to_owned(),
            series,
            scatter: true,
        }),
    })
}

/// Sequential studies: the samples each cell used, filled where it stopped at its
/// interval's target and open where a budget ran out.
fn samples_used(s: &Summary, sel: &Selection, gains: &[String]) -> Option<Figure> {
    let reason_col = s.header.iter().position(|h| h == "stop_reason")?;
    let n = s.column("n")?;
    if s.rows.iter().all(|r| r[reason_col] == "fixed") {
        return None;
    }
    let (x_title, series) = estimate_series(s, sel, gains, |r, x| {
        let v = n[r]?;
        let open = s.rows[r][reason_col].ends_with("_budget");
        Some(Estimate {
            x,
            value: Some(v),
            low: v,
            high: v,
            open,
        })
    });
    Some(Figure {
        id: "samples-used".to_owned(),
        title: "How many samples each cell needed (sequential sampling)".to_owned(),
        subtitle: capitalized(&sel.describe(s, &[])),
        caption: "The samples each cell used before it stopped, on a logarithmic scale. Filled: the cell stopped because its 95 % interval reached the requested width (stop_reason relative_target or absolute_target). Open: a budget ran out first (sample_budget or step_budget), so its interval is wider than asked. The table of cells lists each cell's n and stop_reason.".to_owned(),
        plot: Plot::LogEstimates(LogEstimates {
            x_title,
            y_title: "samples used n".to_owned(),
            series,
            scatter: false,
        }),
    })
}

fn capitalized(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// Axes that a curve against `axis` averages over besides [`Selection::averaged`].
fn also_averaged(sel: &Selection, axis: usize) -> Vec<usize> {
    [sel.x, sel.y]
        .into_iter()
        .flatten()
        .filter(|&a| a != axis)
        .collect()
}

fn curves(
    s: &Summary,
    sel: &Selection,
    gains: &[String],
    metric: &str,
    column: &[Option<f64>],
    axis: usize,
) -> Figure {
    let what = sel.describe(s, &also_averaged(sel, axis));
    Figure {
        id: format!("{}-curve", metric.replace('_', "-")),
        title: capitalized(&units::label(metric)),
        subtitle: capitalized(&what),
        caption: format!(
            "{} against {}, one curve per gain set.",
            capitalized(&units::title(metric)),
            units::title(&s.axes[axis].key)
        ),
        plot: Plot::Lines(Lines {
            x_title: units::title(&s.axes[axis].key),
            y_title: units::title(metric),
            y_range: units::is_fraction(metric).then_some((0.0, 1.0)),
            curves: (0..s.gain_sets.len())
                .map(|g| Curve {
                    name: gains[g].clone(),
                    points: select::curve(s, sel, axis, column, g),
                    colour: g,
                    dashed: false,
                })
                .collect(),
        }),
    }
}

fn saturation(s: &Summary, sel: &Selection, axis: usize, mean: &[Option<f64>]) -> Figure {
    let p90 = s.column("saturated_fraction_p90");
    let mut list = Vec::new();
    for g in 0..s.gain_sets.len() {
        list.push(Curve {
            name: format!("{}: mean", s.gain_sets[g]),
            points: select::curve(s, sel, axis, mean, g),
            colour: g,
            dashed: false,
        });
        if let Some(p90) = p90 {
            list.push(Curve {
                name: format!("{}: p90", s.gain_sets[g]),
                points: select::curve(s, sel, axis, p90, g),
                colour: g,
                dashed: true,
            });
        }
    }
    let what = sel.describe(s, &also_averaged(sel, axis));
    let key = &s.axes[axis].key;
    Figure {
        id: "saturation".to_owned(),
        title: format!(
            "When the actuator saturates: saturated-time fraction against {}",
            units::label(key)
        ),
        subtitle: capitalized(&what),
        caption: format!(
            "The fraction of the simulated time during which the control law asked for more torque than the actuator can give, against {}: solid, the mean over a cell's samples; dashed, their 90th percentile.",
            units::title(key)
        ),
        plot: Plot::Lines(Lines {
            x_title: units::title(key),
            y_title: "saturated-time fraction".to_owned(),
            y_range: Some((0.0, 1.0)),
            curves: list,
        }),
    }
}

fn settling(sweep: &SweepDir, sel: &Selection, notes: &mut Vec<String>) -> Figure {
    let s = &sweep.summary;
    let what =
        sel.describe(s, &also_averaged(sel, usize::MAX))
            .replacen("mean over", "pooled over", 1);
    let from_samples = sweep.samples.as_deref().and_then(|path: &Path| {
        match data::read_settling(path, s, |at| sel.keeps(at)) {
            Ok(v) => Some(v),
            Err(e) => {
                notes.push(format!(
                    "{e:#}: the settling distributions are drawn from the cells' p90 instead"
                ));
                None
            }
        }
    });
    let percent = |k: usize, n: usize| {
        if n == 0 {
            0.0
        } else {
            100.0 * k as f64 / n as f64
        }
    };
    let (series, y_title, caption) = match from_samples {
        Some(per_gain) => (
            per_gain
                .into_iter()
                .zip(&s.gain_sets)
                .map(|(d, name)| {
                    let label = format!(
                        "{name}: {:.0} % of {} settled",
                        percent(d.times.len(), d.total),
                        d.total
                    );
                    (label, d.times, d.total)
                })
                .collect::<Vec<_>>(),
            "fraction of samples settled by t".to_owned(),
            "For each gain set, the fraction of its samples (in the selected cells) that have settled by time t; a sample that never settles keeps its curve below 1. Higher and further left is better: that gain set settles more often and faster.".to_owned(),
        ),
        None => {
            let p90 = s.column("settling_time_p90");
            (
                (0..s.gain_sets.len())
                    .map(|g| {
                        let mut times: Vec<f64> = (0..s.len())
                            .filter(|&r| s.gain_of_row[r] == g && sel.keeps_row(s, r))
                            .filter_map(|r| p90.and_then(|c| c[r]))
                            .collect();
                        let total = (0..s.len())
                            .filter(|&r| s.gain_of_row[r] == g && sel.keeps_row(s, r))
                            .count();
                        times.sort_by(f64::total_cmp);
                        let label = format!("{}: {} of {total} cells", s.gain_sets[g], times.len());
                        (label, times, total)
                    })
                    .collect(),
                "fraction of cells with p90 settling time ≤ t".to_owned(),
                "Without samples.csv: for each gain set, the fraction of its cells whose p90 settling time is at most t (a cell where too few samples settled has none). Sweep with --samples for the distribution over samples.".to_owned(),
            )
        }
    };
    Figure {
        id: "settling-distribution".to_owned(),
        title: "Which gain set settles fastest: settling-time distribution".to_owned(),
        subtitle: capitalized(&what),
        caption,
        plot: Plot::Ecdf(Ecdf {
            x_title: units::title("settling_time"),
            y_title,
            series,
        }),
    }
}

fn traces(sweep: &SweepDir, sel: &Selection, runs: Vec<trajectories::RecordedRun>) -> Figure {
    let s = &sweep.summary;
    let threshold = sweep.run.as_ref().and_then(|r| {
        r.get("config")?
            .get("sim")?
            .get("capsize_threshold")?
            .as_f64()
    });
    let n = runs.len();
    let runs = runs
        .into_iter()
        .map(|r| {
            let axes: Vec<String> = r
                .axes
                .iter()
                .map(|(k, v)| {
                    let v = v.parse::<f64>().map_or_else(|_| v.clone(), html::sig4);
                    format!("{} = {v}", units::label(k))
                })
                .collect();
            let fate = if r.capsized {
                r.capsize_time.map_or("capsized".to_owned(), |t| {
                    format!("capsized at t = {}", html::sig4(t))
                })
            } else if r.settled {
                r.settling_time.map_or("settled".to_owned(), |t| {
                    format!("settled at t = {}", html::sig4(t))
                })
            } else {
                format!("not settled, peak |α| = {}", html::sig4(r.peak_abs_alpha))
            };
            let saturated = r.saturated_fraction.map_or(String::new(), |f| {
                format!(", actuator saturated {:.0} % of the time", 100.0 * f)
            });
            let caption = format!(
                "cell {}, gains {}, {}: sample {} {fate}{saturated}",
                r.cell,
                r.gains,
                axes.join(", "),
                r.sample
            );
            (caption, r)
        })
        .collect();
    let what = sel.describe(s, &[]);
    let fixed = if sel.fixed.is_empty() {
        String::new()
    } else {
        format!("Among the cells with {what}")
    };
    Figure {
        id: "worst-samples".to_owned(),
        title: format!("The {n} worst recorded samples"),
        subtitle: fixed,
        caption: "Each cell's worst sample is recorded in trajectories.mcap; these are the worst of them (capsized first, earliest first, then the largest peak roll). Above: the roll angle and the capsize threshold. Below: the torque the control law (15) commands and the torque the actuator delivers; shaded where it is saturated.".to_owned(),
        plot: Plot::Traces(Traces {
            runs,
            capsize_threshold: threshold,
            alpha_title: units::title("alpha"),
            time_title: units::title("t"),
        }),
    }
}
