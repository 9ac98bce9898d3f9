//! `summary.csv` (one row per cell) and `samples.csv` (one row per sample).
//!
//! Numbers are written in shortest round-trip form, so pandas reads back the exact f64;
//! an undefined statistic (no settled sample) is an empty field, NaN in pandas.

use std::fs::File;
use std::path::Path;

use anyhow::Context;
use rollcore::table::{self, Value};
use rollcore::{CellResult, Study};

use super::{AtomicFile, num};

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

/// Formats one field: shortest round-trip numbers, `true`/`false`, empty if missing.
pub fn field(v: &Value) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Float(x) => num(*x),
        Value::Missing => String::new(),
        Value::Bool(b) => b.to_string(),
        Value::Text(t) => t.clone(),
    }
}

fn names(columns: Vec<table::Column>) -> Vec<String> {
    columns.into_iter().map(|c| c.name).collect()
}

/// Header of `summary.csv`.
pub fn summary_header(study: &Study) -> Vec<String> {
    names(table::summary_columns(study))
}

/// The `summary.csv` row of a finished cell.
pub fn summary_row(study: &Study, r: &CellResult) -> Vec<String> {
    table::summary_row(study, r).iter().map(field).collect()
}

/// Header of `samples.csv`.
pub fn samples_header(study: &Study) -> Vec<String> {
    names(table::sample_columns(study))
}

/// Writes the `samples.csv` rows of a finished cell.
pub fn write_sample_rows(out: &mut CsvOut, study: &Study, r: &CellResult) -> anyhow::Result<()> {
    for row in table::sample_rows(study, r) {
        out.row(&row.iter().map(field).collect::<Vec<_>>())?;
    }
    Ok(())
}
