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
    if let Some(path) = &a.csv {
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
    }
    if let Some(path) = &a.mcap {
        let run = RecordedRun {
            cell: a.cell,
            sample: a.sample,
            gains: &gains,
            axis_values: &point,
            metrics: &metrics,
            trajectory: &trajectory,
        };
        write_mcap(path, &[run])?;
    }
    // The grid point that ran: the cell's gain set and axis values (with a what-if's).
    let grid: serde_json::Map<String, serde_json::Value> = point
        .iter()
        .map(|&(k, v)| (k.to_owned(), v.into()))
        .collect();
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
