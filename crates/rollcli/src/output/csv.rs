//! `summary.csv` (one row per cell) and `samples.csv` (one row per sample).
//!
//! Numbers are written in shortest round-trip form, so pandas reads back the exact f64;
//! an undefined statistic (no settled sample) is an empty field, NaN in pandas.

use std::io::Write;

use rollcore::table::{self, Value};
use rollcore::{CellResult, Study};

use super::num;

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
pub fn write_sample_rows(
    out: &mut csv::Writer<impl Write>,
    study: &Study,
    r: &CellResult,
) -> csv::Result<()> {
    for row in table::sample_rows(study, r) {
        out.write_record(row.iter().map(field))?;
    }
    Ok(())
}
