//! `rollcli simulate`: replays one sample of a study exactly, optionally recording its
//! trajectory as CSV or MCAP, and prints its parameters and metrics as JSON.

use anyhow::Context;
use rollcore::{Series, TRAJECTORY_COLUMNS, record};

use crate::cli::SimulateArgs;
use crate::config;
use crate::failure::Failure;
use crate::output::mcap::{RecordedRun, cell_axis_values, write_mcap};
use crate::output::{num, write_atomically};

/// Runs `rollcli simulate`.
///
/// With `--set`, a what-if: the replayed sample's grid point and draws, with only what is
/// set changed ([`rollcore::studyfile::what_if`]); settings that would draw other samples
/// or make a grid are refused.
pub fn run(a: SimulateArgs) -> Result<(), Failure> {
    let base = config::load(&a.study.config, &[])?;
    if a.lineage.is_some() || a.inputs.is_some() {
        return replay_path(&a, &base);
    }
    let index_error = |e: rollcore::IndexError| match e {
        rollcore::IndexError::Sample { .. } => Failure::input(format!("--sample {} {e}", a.sample)),
        _ => Failure::input(format!("--cell {} {e}", a.cell)),
    };
    base.sample_at(a.cell, a.sample).map_err(index_error)?;
    let (study, cell, params, point) = if a.study.set.is_empty() {
        let params = base.sample_at(a.cell, a.sample).map_err(index_error)?;
        let point = cell_axis_values(&base, a.cell);
        (base, a.cell, params, point)
    } else {
        let w = rollcore::studyfile::what_if(&base, a.cell, a.sample, &a.study.set).map_err(
            |(arg, message)| {
                let path = a.study.config.display();
                if arg.is_empty() {
                    Failure::input(format!(
                        "{path} with --set {}: {message}",
                        a.study.set.join(" --set ")
                    ))
                } else {
                    Failure::input(format!("--set {arg}: {message}"))
                }
            },
        )?;
        (w.study, w.cell, w.params, w.point)
    };
    let gains = study.gain_sets()[study.cell(cell).gains].name.clone();
    let every = a.every.unwrap_or(study.spec().output.record_every);
    let (metrics, trajectory) = record(study.kernel(), study.sim(), &params, every);
    // The grid point that ran: the cell's gain set and axis values (with a what-if's).
    let grid = write_recording(&a, &gains, &point, &metrics, &trajectory)?;
    let report = serde_json::json!({
        "cell": a.cell,
        "sample": a.sample,
        "gains": gains,
        "grid": grid,
        "set": a.study.set,
        "params": params,
        "metrics": metrics,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).context("cannot format the report")?
    );
    Ok(())
}

/// `rollcli simulate --lineage`: one path of splitting, from its root sample (any index
/// of the cell's runs: run m's replicas are samples m N … m N + N − 1) and its branches;
/// or `--inputs`: one sample of subset simulation, from its standard normal inputs.
fn replay_path(a: &SimulateArgs, study: &rollcore::Study) -> Result<(), Failure> {
    use rollcore::{PathChoice, RareMethod, ReplayError};
    let flag = if a.inputs.is_some() {
        "--inputs"
    } else {
        "--lineage"
    };
    if study.splitting().is_some() && !a.study.set.is_empty() {
        return Err(Failure::input(format!(
            "--set with {flag}: a path is that of the study as run; replay it as it was"
        )));
    }
    let z = match &a.inputs {
        Some(text) => Some(
            text.split_whitespace()
                .map(|w| {
                    w.parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            Failure::input(format!("--inputs: `{w}` is not a finite number"))
                        })
                })
                .collect::<Result<Vec<f64>, Failure>>()?,
        ),
        None => None,
    };
    let text = a.lineage.as_deref().unwrap_or_default();
    let choice = match &z {
        Some(z) => PathChoice::Inputs(z),
        None => PathChoice::Lineage {
            sample: a.sample,
            lineage: text,
        },
    };
    let every = a.every.unwrap_or(study.spec().output.record_every);
    let path = rollcore::replay_path(study, a.cell, choice, every).map_err(|e| match e {
        ReplayError::NotRare => Failure::input(format!(
            "{flag} replays a path of a rare-event study, and {} has no [rare] section",
            a.study.config.display()
        )),
        ReplayError::WrongMethod {
            method: RareMethod::Splitting,
        } => Failure::input(
            "--inputs replays a sample of subset simulation, and this study's rare.method is \"splitting\": replay its paths with --sample and --lineage",
        ),
        ReplayError::WrongMethod {
            method: RareMethod::Subset,
        } => Failure::input(
            "--lineage replays a path of splitting, and this study's rare.method is \"subset\": replay its samples with --inputs",
        ),
        ReplayError::Cell(e) => Failure::input(format!("--cell {} {e}", a.cell)),
        ReplayError::NoSea => Failure::input("--inputs needs a sea of components"),
        ReplayError::NotFinite { index } => {
            Failure::input(format!("--inputs: number {index} is not finite"))
        }
        ReplayError::InputCount { given, expected } => Failure::input(format!(
            "--inputs: {given} numbers, and the study's sea has {expected} inputs (the `inputs` column of paths.csv)"
        )),
        ReplayError::Lineage(e) => Failure::input(format!("--lineage {text}: {e}")),
        ReplayError::Sample { sample, roots } => Failure::input(format!(
            "--sample {sample}: the cell's runs have root samples 0 to {} (rare.runs × samples)",
            roots - 1
        )),
    })?;
    let (params, metrics, trajectory) = (path.params, path.metrics, path.trajectory);
    let gains = study.gain_sets()[study.cell(a.cell).gains].name.clone();
    let point = cell_axis_values(study, a.cell);
    let grid = write_recording(a, &gains, &point, &metrics, &trajectory)?;
    let report = serde_json::json!({
        "cell": a.cell,
        "sample": a.sample,
        "lineage": path.lineage.to_text(),
        "inputs": path.inputs,
        "gains": gains,
        "grid": grid,
        "params": params,
        "metrics": metrics,
        "max_coordinate": path.end.max_coordinate.is_finite().then_some(path.end.max_coordinate),
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).context("cannot format the report")?
    );
    Ok(())
}

/// Writes the replayed run (`--cell`, `--sample`) of gain set `gains` at grid point
/// `point` where `--csv` and `--mcap` ask, and returns the grid point (axis name → value)
/// for the printed report.
fn write_recording(
    a: &SimulateArgs,
    gains: &str,
    point: &[(&str, f64)],
    metrics: &rollcore::SampleMetrics,
    trajectory: &rollcore::Trajectory,
) -> Result<serde_json::Map<String, serde_json::Value>, Failure> {
    if let Some(path) = &a.csv {
        write_trajectory_csv(path, trajectory)?;
    }
    if let Some(path) = &a.mcap {
        let run = RecordedRun {
            cell: a.cell,
            sample: a.sample,
            gains,
            axis_values: point,
            metrics,
            trajectory,
        };
        write_mcap(path, &[run])?;
    }
    Ok(point
        .iter()
        .map(|&(k, v)| (k.to_owned(), v.into()))
        .collect())
}

/// Writes a trajectory as CSV, atomically.
fn write_trajectory_csv(
    path: &std::path::Path,
    trajectory: &rollcore::Trajectory,
) -> Result<(), Failure> {
    write_atomically(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(TRAJECTORY_COLUMNS)?;
        let series = trajectory.series();
        for i in 0..trajectory.len() {
            c.write_record(series.iter().map(|(_, s)| match s {
                Series::Float(v) => num(v[i]),
                Series::Bool(v) => v[i].to_string(),
            }))?;
        }
        c.flush()?;
        Ok(())
    })?;
    Ok(())
}
