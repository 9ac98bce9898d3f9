//! `summary.csv` (one row per cell) and `samples.csv` (one row per sample).
//!
//! Numbers are written in shortest round-trip form, so pandas reads back the exact f64;
//! an undefined statistic (no settled sample) is an empty field, NaN in pandas.

use std::fs::File;
use std::path::Path;

use anyhow::Context;
use rollcore::{CellResult, Study};

use super::{AtomicFile, num, opt};

/// A CSV file written row by row under a temporary name.
pub struct CsvOut {
    w: csv::Writer<File>,
    file: AtomicFile,
}

impl CsvOut {
    /// Starts `path` with its header row.
    pub fn create(path: &Path, header: &[String]) -> anyhow::Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let handle = file
            .file()
            .try_clone()
            .context("cannot open the temporary file")?;
        let mut w = csv::Writer::from_writer(handle);
        w.write_record(header)
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self { w, file })
    }

    /// Appends one row.
    pub fn row(&mut self, fields: &[String]) -> anyhow::Result<()> {
        self.w
            .write_record(fields)
            .with_context(|| format!("cannot write {}", self.file.path().display()))
    }

    /// Flushes and moves the file to its final name.
    pub fn commit(mut self) -> anyhow::Result<()> {
        self.w
            .flush()
            .with_context(|| format!("cannot write {}", self.file.path().display()))?;
        drop(self.w);
        self.file.commit()
    }
}

fn cell_columns(study: &Study) -> Vec<String> {
    let mut h = vec!["cell".to_string(), "gains".to_string()];
    h.extend(study.axes().iter().map(|a| a.key.to_string()));
    h
}

fn cell_fields(study: &Study, index: u64) -> Vec<String> {
    let cell = study.cell(index);
    let mut f = vec![
        index.to_string(),
        study.gain_sets()[cell.gains].name.clone(),
    ];
    f.extend(study.cell_values(&cell).into_iter().map(num));
    f
}

/// Statistic columns of `summary.csv`, after the cell's coordinates.
pub const SUMMARY_COLUMNS: [&str; 22] = [
    "n",
    "capsized",
    "capsize_probability",
    "capsize_ci_low",
    "capsize_ci_high",
    "diverged",
    "settled_fraction",
    "settling_mean",
    "settling_p50",
    "settling_p90",
    "settling_p99",
    "settling_max",
    "saturated_fraction_mean",
    "saturated_fraction_p90",
    "saturated_fraction_max",
    "saturation_episodes_mean",
    "peak_omega_p99",
    "peak_omega_max",
    "peak_alpha_p99",
    "rms_alpha_mean",
    "control_effort_mean",
    "worst_sample",
];

/// Header of `summary.csv`.
pub fn summary_header(study: &Study) -> Vec<String> {
    let mut h = cell_columns(study);
    h.extend(SUMMARY_COLUMNS.iter().map(|s| s.to_string()));
    h
}

/// The `summary.csv` row of a finished cell.
pub fn summary_row(study: &Study, r: &CellResult) -> Vec<String> {
    let s = &r.summary;
    let mut f = cell_fields(study, r.index);
    f.extend([
        s.n.to_string(),
        s.capsized.to_string(),
        num(s.capsize_probability),
        num(s.capsize_ci_low),
        num(s.capsize_ci_high),
        s.diverged.to_string(),
        num(s.settled_fraction),
        opt(s.settling_mean),
        opt(s.settling_p50),
        opt(s.settling_p90),
        opt(s.settling_p99),
        opt(s.settling_max),
        num(s.saturated_fraction_mean),
        num(s.saturated_fraction_p90),
        num(s.saturated_fraction_max),
        num(s.saturation_episodes_mean),
        num(s.peak_omega_p99),
        num(s.peak_omega_max),
        num(s.peak_alpha_p99),
        num(s.rms_alpha_mean),
        num(s.control_effort_mean),
        rollcore::stats::worst_sample(&r.metrics)
            .map(|i| i.to_string())
            .unwrap_or_default(),
    ]);
    f
}

/// Metric columns of `samples.csv`, after the cell, sample and drawn values.
pub const SAMPLE_COLUMNS: [&str; 14] = [
    "capsized",
    "capsize_time",
    "diverged",
    "settled",
    "settling_time",
    "peak_abs_alpha",
    "rms_alpha",
    "saturated_fraction",
    "saturation_episodes",
    "peak_omega",
    "control_effort",
    "run_time",
    "final_alpha",
    "final_rate",
];

/// Header of `samples.csv`.
pub fn samples_header(study: &Study) -> Vec<String> {
    let mut h = cell_columns(study);
    h.insert(1, "sample".to_string());
    h.extend(study.dims().iter().map(|s| s.to_string()));
    h.extend(SAMPLE_COLUMNS.iter().map(|s| s.to_string()));
    h
}

/// The metric fields of one sample, in [`SAMPLE_COLUMNS`] order.
pub fn metric_fields(m: &rollcore::SampleMetrics) -> Vec<String> {
    vec![
        m.capsized.to_string(),
        opt(m.capsize_time),
        m.diverged.to_string(),
        m.settled.to_string(),
        opt(m.settling_time),
        num(m.peak_abs_alpha),
        num(m.rms_alpha),
        num(m.saturated_fraction),
        m.saturation_episodes.to_string(),
        num(m.peak_omega),
        num(m.control_effort),
        num(m.run_time),
        num(m.final_alpha),
        num(m.final_rate),
    ]
}

/// Writes the `samples.csv` rows of a finished cell.
pub fn write_sample_rows(out: &mut CsvOut, study: &Study, r: &CellResult) -> anyhow::Result<()> {
    let base = cell_fields(study, r.index);
    let d = study.dims().len();
    for (j, m) in r.metrics.iter().enumerate() {
        let mut f = base.clone();
        f.insert(1, j.to_string());
        f.extend(r.samples.draws[j * d..(j + 1) * d].iter().copied().map(num));
        f.extend(metric_fields(m));
        out.row(&f)?;
    }
    Ok(())
}
