//! # rollpy
//!
//! The Python extension module `rollpy._rollpy`: rollcore's sweeps, replays and batches
//! for the pure-Python package `rollpy` (crates/rollpy/python/rollpy/), which adds
//! argument handling, pandas frames and Dask.
//!
//! Every long computation runs with the GIL released on a rayon pool of the requested
//! size, on a helper thread, while the calling thread checks for signals every 100 ms:
//! Ctrl-C raises the cancel flag of [`rollcore::SweepOptions`] and the call raises
//! `KeyboardInterrupt` as soon as the workers stop (within milliseconds).
//!
//! Numbers come from rollcore's [`rollcore::columns`] rows, the ones `rollcli` writes to
//! its CSV files, so both front ends agree exactly.

mod columns;
mod config;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::panic::PanicException;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use rollcore::columns as table;
use rollcore::params::{N_PARAMS, PARAMS, ParamDefault, sample_params};
use rollcore::{
    ControlMode, DEFAULT_SAMPLES_IN_FLIGHT, Gains, IndexError, Isa, Kernel, Law, RunInfo,
    SampleKey, Series, SettlingBand, SimSettings, Study, SweepOptions, SweepStop, available_memory,
    memory_estimate, run_cells,
};

use crate::columns::Table;
use crate::config::{ConfigError, config_error, param_error, param_error_message};

/// How often the calling thread checks for Ctrl-C and reports progress.
const POLL: Duration = Duration::from_millis(100);

/// Samples per parallel work item of [`run_batch`] (a multiple of every lane width).
const BATCH: usize = 256;

/// A rayon pool of `threads` workers (all cores when None).
fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(PyValueError::new_err(
            "threads must be at least 1 (or None for all cores)",
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the worker threads: {e}")))
}

/// Runs `work` on a helper thread with the GIL released. Every [`POLL`] the calling
/// thread checks for signals and calls `tick`; on an error (KeyboardInterrupt, or one
/// raised by `tick`) it raises `cancel`, waits for `work` to return and raises the error.
fn run_interruptible<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    mut tick: impl FnMut(Python<'_>) -> PyResult<()> + Send,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (result, error) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = channel::<()>();
            let handle = s.spawn(move || {
                let r = work();
                let _ = tx.send(());
                r
            });
            let mut error: Option<PyErr> = None;
            loop {
                match rx.recv_timeout(POLL) {
                    Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) => {}
                }
                if error.is_none()
                    && let Err(e) = Python::attach(|py| {
                        py.check_signals()?;
                        tick(py)
                    })
                {
                    cancel.store(true, Ordering::Relaxed);
                    error = Some(e);
                }
            }
            (handle.join(), error)
        })
    });
    if let Some(e) = error {
        return Err(e);
    }
    result.map_err(|payload| {
        let msg = payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".to_string());
        PanicException::new_err(format!("internal error in rollcore: {msg}"))
    })
}

fn gib(b: f64) -> f64 {
    b / (1024.0 * 1024.0 * 1024.0)
}

/// Refuses a study whose cells in flight would not fit in the memory available now,
/// with `rollcli`'s message (a [`ConfigError`] on `samples`).
fn check_memory(
    py: Python<'_>,
    study: &Study,
    label: Option<&str>,
    trajectories: bool,
) -> PyResult<()> {
    let Some(why) = rollcore::memory_shortfall(study, trajectories, available_memory()) else {
        return Ok(());
    };
    let pre = label.map_or(String::new(), |l| format!("{l}: "));
    Err(config_error(
        py,
        format!("{pre}{why}"),
        Some("samples".into()),
        Some(
            study
                .samples_per_cell()
                .into_pyobject(py)?
                .into_any()
                .unbind(),
        ),
        Some("a sample count whose cells fit in the available memory".into()),
    ))
}

/// Parses and validates a study (TOML text or a dict) and returns a JSON report of its
/// size: cells, axes, samples, steps, sample-steps and the memory a sweep needs. The
/// resolved study (and its hash) has `output.samples` as `samples` says, as [`sweep`]'s.
#[pyfunction]
#[pyo3(signature = (config, label=None, *, set=Vec::new(), samples=true))]
fn validate(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
    label: Option<&str>,
    set: Vec<String>,
    samples: bool,
) -> PyResult<String> {
    let study = config::load_with(py, config, label, &set, |spec| {
        spec.output.samples = samples;
    })?;
    let spec = study.spec();
    check_memory(py, &study, label, spec.output.trajectories)?;
    let mem = memory_estimate(&study, DEFAULT_SAMPLES_IN_FLIGHT, spec.output.trajectories);
    let report = serde_json::json!({
        "config_hash": study.config_hash(),
        "config": spec,
        "cells": study.n_cells(),
        "gain_sets": study.gain_sets().iter().map(|g| g.name.as_str()).collect::<Vec<_>>(),
        "axes": study.axes(),
        "samples_per_cell": study.samples_per_cell(),
        "design": spec.design,
        "sampled": study.dims(),
        "total_samples": study.n_cells() as f64 * study.samples_per_cell() as f64,
        "steps_per_sample": study.run_steps(),
        "sample_steps": study.sample_steps(),
        "memory_bytes": mem.bytes,
        "samples_in_flight": mem.samples_in_flight,
    });
    Ok(report.to_string())
}

/// Runs cells `cells` (default: all) of a study. Returns a dict with `summary` and
/// `samples` (dicts of column → numpy array; `samples` is None unless asked for) and
/// `run` (JSON text of the run's metadata, the fields of rollcli's run.json). `set`:
/// `key=value` overrides, as `rollcli --set`; the run's resolved study has
/// `output.samples` as `samples` says.
#[pyfunction]
#[pyo3(signature = (config, label=None, *, cells=None, threads=None, samples=true, progress=None, set=Vec::new()))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    label: Option<&str>,
    cells: Option<(u64, u64)>,
    threads: Option<usize>,
    samples: bool,
    progress: Option<Py<PyAny>>,
    set: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let study = config::load_with(py, config, label, &set, |spec| {
        spec.output.samples = samples;
    })?;
    if study.splitting().is_some() {
        return Err(PyValueError::new_err(
            "the study has a [rare] section: its cells are estimated by splitting, with rollpy.split (rollpy.sweep counts samples)",
        ));
    }
    let n_cells = study.n_cells();
    let (start, stop) = cells.unwrap_or((0, n_cells));
    study
        .check_cells(start, stop)
        .map_err(|e| PyValueError::new_err(format!("cells = ({start}, {stop}) {e}")))?;
    check_memory(py, &study, label, false)?;
    let ran = stop - start;
    let total =
        ran as f64 * study.samples_per_cell() as f64 * study.simulated_steps_per_sample() as f64;
    // Refuse a run that cannot fit, before any work (an allocation failure aborts).
    if let Some(avail) = available_memory() {
        let need = memory_estimate(&study, DEFAULT_SAMPLES_IN_FLIGHT, false).bytes;
        let columns = table::sample_columns(&study).len() as f64;
        let table_bytes = if samples {
            ran as f64 * study.samples_per_cell() as f64 * columns * 8.0
        } else {
            0.0
        };
        if need + table_bytes > 0.8 * avail {
            return Err(PyMemoryError::new_err(format!(
                "this sweep needs about {:.1} GiB ({:.1} GiB for the samples table), but only {:.1} GiB are available; \
                 pass samples=False to keep only the summary, use fewer samples per cell, or run a range of cells at a time",
                gib(need + table_bytes),
                gib(table_bytes),
                gib(avail)
            )));
        }
    }
    let pool = pool(threads)?;
    let isa = Isa::detect();
    let cancel = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let count = |n: u64| {
        done.fetch_add(n, Ordering::Relaxed);
    };
    let opts = SweepOptions {
        samples_in_flight: DEFAULT_SAMPLES_IN_FLIGHT,
        cancel: Some(&cancel),
        progress: &count,
        isa,
    };
    let tick = |py: Python<'_>| -> PyResult<()> {
        if let Some(cb) = &progress {
            cb.bind(py).call1((done.load(Ordering::Relaxed), total))?;
        }
        Ok(())
    };
    let started = Instant::now();
    let study_ref = &study;
    let (result, summary, sample_table, capsized, diverged) =
        run_interruptible(py, &cancel, tick, || {
            let mut summary = Table::new(table::summary_columns(study_ref));
            let mut sample_table = samples.then(|| Table::new(table::sample_columns(study_ref)));
            let (mut capsized, mut diverged) = (0u64, 0u64);
            let result = pool.install(|| {
                run_cells(study_ref, start..stop, opts, |r| -> Result<(), ()> {
                    capsized += r.summary.capsized;
                    diverged += r.summary.diverged;
                    summary.push(table::summary_row(study_ref, &r));
                    if let Some(t) = sample_table.as_mut() {
                        for row in table::sample_rows(study_ref, &r) {
                            t.push(row);
                        }
                    }
                    Ok(())
                })
            });
            (result, summary, sample_table, capsized, diverged)
        })?;
    let wall = started.elapsed().as_secs_f64();
    match result {
        Ok(()) => {}
        Err(SweepStop::Cancelled { .. }) => {
            // Only a raised flag cancels, and run_interruptible raises it only with an
            // error, which it returned above.
            return Err(PyRuntimeError::new_err("the sweep was cancelled"));
        }
        Err(SweepStop::Sink(())) => unreachable!("the sink never fails"),
    }
    let mut run = RunInfo::new("rollpy", env!("CARGO_PKG_VERSION"), &study, start, stop);
    run.config_path = label.map(str::to_owned);
    run.capsized = capsized;
    run.diverged = diverged;
    run.timed(wall, total);
    run.threads = pool.current_num_threads();
    run.isa = isa.name().to_string();
    let run = serde_json::to_string(&run)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot format the run's metadata: {e}")))?;
    let out = PyDict::new(py);
    out.set_item("summary", summary.into_dict(py)?)?;
    match sample_table {
        Some(t) => out.set_item("samples", t.into_dict(py)?)?,
        None => out.set_item("samples", py.None())?,
    }
    out.set_item("run", run)?;
    Ok(out)
}

/// Replays sample `sample` of cell `cell`, as `rollcli simulate`. Returns a dict with
/// `report` (JSON text of {cell, sample, gains, grid, set, params, metrics}, the CLI's
/// output) and
/// `trajectory` (dict of numpy arrays, every `every`-th point and the last; None unless
/// `record`). With `set`, a what-if ([`rollcore::studyfile::what_if`]): the sample's grid
/// point and draws, with only what is set changed.
///
/// With `lineage` (splitting) or `inputs` (subset simulation), a path of a `[rare]` study
/// from its row of paths.csv ([`rollcore::replay_path`]); the report then also has
/// `lineage`, `inputs` (their count) and `max_coordinate`.
#[pyfunction]
#[pyo3(signature = (config, label=None, *, cell=0, sample=0, record=true, every=None, set=Vec::new(),
    lineage=None, inputs=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    label: Option<&str>,
    cell: u64,
    sample: u64,
    record: bool,
    every: Option<u64>,
    set: Vec<String>,
    lineage: Option<String>,
    inputs: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let base = config::load(py, config, label)?;
    if every == Some(0) {
        return Err(PyValueError::new_err("every must be at least 1"));
    }
    if lineage.is_some() || inputs.is_some() {
        let path = PathRequest {
            cell,
            sample,
            every,
            lineage: lineage.as_deref(),
            inputs: inputs.as_deref(),
        };
        return simulate_path(py, &base, path, record, &set);
    }
    let index_error = |e: IndexError| match e {
        IndexError::Sample { .. } => PyValueError::new_err(format!("sample = {sample} {e}")),
        _ => PyValueError::new_err(format!("cell = {cell} {e}")),
    };
    base.sample_at(cell, sample).map_err(index_error)?;
    let (study, run_cell, params, point) = if set.is_empty() {
        let params = base.sample_at(cell, sample).map_err(index_error)?;
        let point = grid_point(&base, cell);
        (base, cell, params, point)
    } else {
        let w = rollcore::studyfile::what_if(&base, cell, sample, &set).map_err(|(arg, m)| {
            let what = if arg.is_empty() { set.join(", ") } else { arg };
            config::config_error(py, format!("set {what}: {m}"), None, None, None)
        })?;
        (w.study, w.cell, w.params, w.point)
    };
    let gains = study.gain_sets()[study.cell(run_cell).gains].name.clone();
    let every = every.unwrap_or(study.spec().output.record_every);
    let study_ref = &study;
    let (metrics, trajectory) = py.detach(move || {
        let kernel = study_ref.kernel();
        if record {
            let (m, t) = rollcore::record(kernel, study_ref.sim(), &params, every);
            (m, Some(t))
        } else {
            let m = kernel.run_on(Isa::Scalar, study_ref.sim(), &[params])[0];
            (m, None)
        }
    });
    let grid: serde_json::Map<String, serde_json::Value> = point
        .iter()
        .map(|&(k, v)| (k.to_owned(), v.into()))
        .collect();
    let report = serde_json::json!({
        "cell": cell, "sample": sample, "gains": gains, "grid": grid, "set": set,
        "params": params, "metrics": metrics,
    });
    simulation_dict(py, &report, trajectory.as_ref())
}

/// `simulate`'s result: `report` (JSON text) and `trajectory` (dict of numpy arrays, or
/// None).
fn simulation_dict<'py>(
    py: Python<'py>,
    report: &serde_json::Value,
    trajectory: Option<&rollcore::Trajectory>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("report", report.to_string())?;
    match trajectory {
        Some(t) => {
            let d = PyDict::new(py);
            for (name, series) in t.series() {
                match series {
                    Series::Float(v) => d.set_item(name, v.to_vec().into_pyarray(py))?,
                    Series::Bool(v) => d.set_item(name, v.to_vec().into_pyarray(py))?,
                }
            }
            out.set_item("trajectory", d)?;
        }
        None => out.set_item("trajectory", py.None())?,
    }
    Ok(out)
}

/// The grid point of `cell`: each axis's dotted key with the cell's value.
fn grid_point(study: &Study, cell: u64) -> Vec<(&'static str, f64)> {
    study
        .axes()
        .iter()
        .map(|a| a.key)
        .zip(study.cell_values(&study.cell(cell)))
        .collect()
}

/// Which path of a `[rare]` study `simulate` replays.
struct PathRequest<'a> {
    cell: u64,
    sample: u64,
    every: Option<u64>,
    lineage: Option<&'a str>,
    inputs: Option<&'a [f64]>,
}

/// `simulate(lineage=...)` or `simulate(inputs=...)`: one path of a `[rare]` study, as
/// `rollcli simulate --lineage` / `--inputs`, with the GIL released while it runs.
fn simulate_path<'py>(
    py: Python<'py>,
    study: &rollcore::Study,
    path: PathRequest<'_>,
    record: bool,
    set: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    use rollcore::{PathChoice, RareMethod, ReplayError};
    let PathRequest {
        cell,
        sample,
        every,
        lineage,
        inputs,
    } = path;
    let what = if inputs.is_some() {
        "inputs"
    } else {
        "lineage"
    };
    if lineage.is_some() && inputs.is_some() {
        return Err(PyValueError::new_err(
            "lineage and inputs: give one (lineage replays a path of splitting, inputs a sample of subset simulation)",
        ));
    }
    if study.splitting().is_some() && !set.is_empty() {
        return Err(PyValueError::new_err(format!(
            "set with {what}: a path is that of the study as run; replay it as it was"
        )));
    }
    let text = lineage.unwrap_or_default();
    let choice = match inputs {
        Some(z) => PathChoice::Inputs(z),
        None => PathChoice::Lineage {
            sample,
            lineage: text,
        },
    };
    let every = every.unwrap_or(study.spec().output.record_every);
    let replayed = py
        .detach(|| rollcore::replay_path(study, cell, choice, every))
        .map_err(|e| {
            PyValueError::new_err(match e {
                ReplayError::NotRare => format!(
                    "{what} replays a path of a rare-event study, and this study has no [rare] section"
                ),
                ReplayError::WrongMethod {
                    method: RareMethod::Splitting,
                } => "inputs replays a sample of subset simulation, and this study's rare.method is \"splitting\": replay its paths with sample and lineage".to_owned(),
                ReplayError::WrongMethod {
                    method: RareMethod::Subset,
                } => "lineage replays a path of splitting, and this study's rare.method is \"subset\": replay its samples with inputs".to_owned(),
                ReplayError::Cell(e) => format!("cell = {cell} {e}"),
                ReplayError::NoSea => "inputs needs a sea of components".to_owned(),
                ReplayError::NotFinite { index } => {
                    format!("inputs[{index}] is not a finite number")
                }
                ReplayError::InputCount { given, expected } => format!(
                    "inputs: {given} numbers, and the study's sea has {expected} inputs (the `inputs` column of paths)"
                ),
                ReplayError::Lineage(e) => format!("lineage {text:?}: {e}"),
                ReplayError::Sample { sample, roots } => format!(
                    "sample = {sample}: the cell's runs have root samples 0 to {} (rare.runs × samples)",
                    roots - 1
                ),
            })
        })?;
    let gains = study.gain_sets()[study.cell(cell).gains].name.clone();
    let grid: serde_json::Map<String, serde_json::Value> = grid_point(study, cell)
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v.into()))
        .collect();
    let end = replayed.end.max_coordinate;
    let report = serde_json::json!({
        "cell": cell, "sample": sample, "lineage": replayed.lineage.to_text(),
        "inputs": replayed.inputs, "gains": gains, "grid": grid, "set": set,
        "params": replayed.params, "metrics": replayed.metrics,
        "max_coordinate": end.is_finite().then_some(end),
    });
    simulation_dict(py, &report, record.then_some(&replayed.trajectory))
}

/// [`run_batch`]'s per-sample inputs, in order, with the study key each one is: the study
/// parameters that have a batch argument (rollcore's table of parameters), then the gains.
fn batch_inputs() -> Vec<(&'static str, &'static str)> {
    PARAMS
        .iter()
        .filter_map(|p| p.batch_arg.map(|a| (a, p.key)))
        .chain([("k1", "gains.k1"), ("k2", "gains.k2")])
        .collect()
}

/// Simulates `n` samples whose parameters are `inputs` (float64 arrays of length 1 or
/// `n`, in [`batch_inputs`] order) under the given settings, in parallel with the
/// GIL released. Returns a dict of metric name → numpy array (the sample table's
/// metric columns).
#[pyfunction]
#[pyo3(signature = (inputs, n, *, dt, duration, settling_band=None, settling_relative=None,
    settling_dwell=0.0, capsize_threshold=1.0, control_period=None, allow_unstable=false,
    threads=None))]
#[allow(clippy::too_many_arguments)]
fn run_batch<'py>(
    py: Python<'py>,
    inputs: Vec<PyReadonlyArray1<'py, f64>>,
    n: usize,
    dt: f64,
    duration: f64,
    settling_band: Option<f64>,
    settling_relative: Option<f64>,
    settling_dwell: f64,
    capsize_threshold: f64,
    control_period: Option<f64>,
    allow_unstable: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let names = batch_inputs();
    if inputs.len() != names.len() {
        return Err(PyValueError::new_err(format!(
            "expected {} parameter arrays, got {}",
            names.len(),
            inputs.len()
        )));
    }
    let mut slices = Vec::with_capacity(inputs.len());
    for (a, &(name, _)) in inputs.iter().zip(&names) {
        let s = a.as_slice().map_err(|_| {
            PyValueError::new_err(format!("{name} must be a contiguous float64 array"))
        })?;
        if s.len() != 1 && s.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name} has {} values; expected 1 or {n}",
                s.len()
            )));
        }
        slices.push(s);
    }
    let settling = SettlingBand::from_options(settling_band, settling_relative, "")
        .map_err(|e| param_error(py, "", &e))?;
    let sim = SimSettings {
        dt,
        duration,
        settling,
        settling_dwell,
        capsize_threshold,
        capsize_threshold_negative: None,
        control: match control_period {
            Some(period) => ControlMode::Sampled { period },
            None => ControlMode::Continuous,
        },
        model: Default::default(),
        hull: Default::default(),
        exposure: None,
        roll_period: None,
    };
    sim.validate().map_err(|e| param_error(py, "", &e))?;
    let at = |k: usize, i: usize| {
        let s = slices[k];
        if s.len() == 1 { s[0] } else { s[i] }
    };
    // Where each study parameter's value comes from: a batch input, or its default.
    let input_of: Vec<Option<usize>> = PARAMS
        .iter()
        .map(|p| names.iter().position(|&(_, key)| key == p.key))
        .collect();
    let (k1, k2) = (names.len() - 2, names.len() - 1);
    let mut params = Vec::with_capacity(n);
    for i in 0..n {
        let mut values = [0.0; N_PARAMS];
        for (v, (def, input)) in values.iter_mut().zip(PARAMS.iter().zip(&input_of)) {
            *v = match (input, def.default) {
                (Some(k), _) => at(*k, i),
                (None, ParamDefault::Value(x)) => x,
                // Every required parameter and estimate is a batch input.
                (None, _) => 0.0,
            };
        }
        let gains = Gains {
            k1: at(k1, i),
            k2: at(k2, i),
        };
        let p = sample_params(&values, gains, Law::Paper, SampleKey::default());
        if let Err(e) = p.validate(allow_unstable) {
            let arg = |key: &str| names.iter().find(|(_, k)| *k == key).map(|(a, _)| *a);
            let hint = match &e {
                rollcore::ParamError::OutOfRange { name, .. }
                | rollcore::ParamError::Invalid { name, .. } => {
                    arg(name).map(|a| format!(" (argument `{a}`)"))
                }
                rollcore::ParamError::UnstableGains { .. } => Some(
                    " (arguments `k1`, `k2`, `beta`; pass allow_unstable=True to run it anyway)"
                        .into(),
                ),
                _ => None,
            }
            .unwrap_or_default();
            let err = param_error_message(py, format!("sample {i}: {e}{hint}"), &e);
            err.value(py).setattr("index", i)?;
            return Err(err);
        }
        params.push(p);
    }
    let pool = pool(threads)?;
    let isa = Isa::detect();
    let cancel = AtomicBool::new(false);
    let sim_ref = &sim;
    let cancel_ref = &cancel;
    let params_ref = &params;
    let chunks: Vec<Vec<rollcore::SampleMetrics>> = run_interruptible(
        py,
        &cancel,
        |_| Ok(()),
        || {
            pool.install(|| {
                params_ref
                    .par_chunks(BATCH)
                    .map(|b| {
                        if cancel_ref.load(Ordering::Relaxed) {
                            Vec::new()
                        } else {
                            Kernel::Paper.run_on(isa, sim_ref, b)
                        }
                    })
                    .collect()
            })
        },
    )?;
    let columns = table::base_metrics();
    let mut metrics = Table::new(
        columns
            .clone()
            .map(|c| table::Column {
                name: c.name.to_string(),
                kind: c.kind,
            })
            .collect(),
    );
    for m in chunks.iter().flatten() {
        metrics.push(columns.clone().map(|c| (c.value)(m)).collect());
    }
    metrics.into_dict(py)
}

/// Estimates every cell of a study with `[rare]` by its rare-event method (adaptive
/// multilevel splitting or subset simulation), as
/// `rollcli sweep` does: a dict of tables (column → numpy array) `summary`, `runs`,
/// `levels` and `paths`, the numbers of rollcli's CSV files bit for bit.
#[pyfunction]
#[pyo3(signature = (config, label=None, *, threads=None, progress=None, set=Vec::new()))]
fn split<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    label: Option<&str>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    set: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let study = config::load_with(py, config, label, &set, |_| {})?;
    let Some(settings) = study.splitting() else {
        return Err(PyValueError::new_err(
            "the study has no [rare] section: rollpy.split estimates by splitting; count its samples with rollpy.sweep",
        ));
    };
    let pool = pool(threads)?;
    let isa = Isa::detect();
    let cancel = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let total = study.n_cells() * u64::from(settings.runs);
    let tick = |py: Python<'_>| -> PyResult<()> {
        if let Some(cb) = &progress {
            cb.bind(py).call1((done.load(Ordering::Relaxed), total))?;
        }
        Ok(())
    };
    let study_ref = &study;
    let cells: Vec<rollcore::splitting::SplittingCell> =
        run_interruptible(py, &cancel, tick, || {
            pool.install(|| {
                (0..study_ref.n_cells())
                    .into_par_iter()
                    .map(|c| {
                        let count = |_: &rollcore::splitting::SplittingRun| {
                            done.fetch_add(1, Ordering::Relaxed);
                        };
                        rollcore::splitting::run_cell_until(
                            study_ref,
                            &settings,
                            c,
                            isa,
                            &count,
                            Some(&cancel),
                        )
                    })
                    .collect()
            })
        })?;
    let out = PyDict::new(py);
    for t in rollcore::columns::rare_tables(&study, &cells) {
        let mut table = Table::new(t.columns);
        for row in t.rows {
            table.push(row);
        }
        out.set_item(t.name, table.into_dict(py)?)?;
    }
    Ok(out)
}

/// The extension module behind the `rollpy` package.
#[pymodule]
fn _rollpy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("BATCH_INPUTS", batch_inputs())?;
    m.add("ISA", Isa::detect().name())?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(split, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(run_batch, m)?)?;
    Ok(())
}
