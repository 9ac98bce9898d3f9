//! Reading a sweep's output directory: `summary.csv` (required), `run.json`, and the
//! optional `samples.csv`.
//!
//! Columns are taken from the files' headers, never from a fixed list: the grid axes are
//! the columns between `gains` and `n` (or those `run.json` names), every other column
//! whose fields are all numbers (or empty, for an undefined statistic) is a metric.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow, bail};
use serde_json::Value;

/// A grid axis: its dotted study key and its distinct values, ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted key, e.g. `wave.omega`.
    pub key: String,
    /// Distinct values in the summary, ascending.
    pub values: Vec<f64>,
}

impl Axis {
    /// Index of `x` among the values (exact: every row holds one of them bit for bit).
    pub fn index_of(&self, x: f64) -> Option<usize> {
        self.values.iter().position(|&v| v == x)
    }

    /// Index of the value a user typed: equal within a relative 10⁻⁹ (a range's
    /// `0.7000000000000001` is found by `0.7`).
    pub fn find(&self, x: f64) -> Option<usize> {
        self.values
            .iter()
            .position(|&v| (v - x).abs() <= 1e-9 * v.abs().max(x.abs()).max(1e-300))
    }
}

/// `summary.csv`, one row per cell.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The header, in file order.
    pub header: Vec<String>,
    /// Every field as written, for the table of cells.
    pub rows: Vec<Vec<String>>,
    /// Names of the gain sets in order of first appearance.
    pub gain_sets: Vec<String>,
    /// Per row, the index of its gain set in [`Summary::gain_sets`].
    pub gain_of_row: Vec<usize>,
    /// The grid axes, in header order.
    pub axes: Vec<Axis>,
    /// Per axis, per row, the index of the row's value in the axis' values.
    pub axis_index: Vec<Vec<usize>>,
    /// Numeric columns (None for an empty field) by name.
    numeric: HashMap<String, Vec<Option<f64>>>,
}

impl Summary {
    /// The numeric column `name`, if the summary has one.
    pub fn column(&self, name: &str) -> Option<&[Option<f64>]> {
        self.numeric.get(name).map(Vec::as_slice)
    }

    /// The axis with key `key`.
    pub fn axis(&self, key: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.key == key)
    }

    /// Number of cells (rows).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Index of the `cell` column.
    pub fn cell_column(&self) -> usize {
        self.header.iter().position(|h| h == "cell").unwrap_or(0)
    }
}

/// What a report is made from.
#[derive(Debug)]
pub struct SweepDir {
    /// The directory.
    pub dir: PathBuf,
    /// `summary.csv`.
    pub summary: Summary,
    /// `run.json`, when present and readable.
    pub run: Option<Value>,
    /// `samples.csv`, when present.
    pub samples: Option<PathBuf>,
    /// `trajectories.mcap`, when present.
    pub trajectories: Option<PathBuf>,
    /// `levels.csv` of a rare-event study, when present.
    pub levels: Option<PathBuf>,
    /// What is missing or unreadable; the report and stderr say so.
    pub notes: Vec<String>,
}

/// Reads the directory. Fails (an input error) when `dir` is not a finished sweep's
/// output directory or its `summary.csv` is not a rollcli summary; a missing or
/// unreadable optional file becomes a note.
pub fn read_dir(dir: &Path) -> anyhow::Result<SweepDir> {
    if !dir.is_dir() {
        bail!(
            "{} is not a directory; give the output directory of `rollcli sweep`",
            dir.display()
        );
    }
    let summary_path = dir.join("summary.csv");
    if crate::checkpoint::partial_dir(dir).is_dir() {
        bail!(
            "{} holds an unfinished sweep (a checkpoint in {}); finish it with `rollcli sweep STUDY.toml -o {} --resume`",
            dir.display(),
            crate::checkpoint::partial_dir(dir).display(),
            dir.display()
        );
    }
    if !summary_path.is_file() {
        bail!(
            "{} is not a sweep's output directory: it has no summary.csv (make one with `rollcli sweep STUDY.toml -o {}`)",
            dir.display(),
            dir.display()
        );
    }
    let mut notes = Vec::new();
    let run_path = dir.join("run.json");
    let run = if run_path.is_file() {
        match std::fs::read_to_string(&run_path)
            .map_err(anyhow::Error::from)
            .and_then(|t| serde_json::from_str::<Value>(&t).map_err(anyhow::Error::from))
        {
            Ok(v) => Some(v),
            Err(e) => {
                notes.push(format!(
                    "cannot read {}: {e}; the study's settings are not shown",
                    run_path.display()
                ));
                None
            }
        }
    } else {
        notes.push(format!(
            "{} has no run.json: the study's settings are not shown",
            dir.display()
        ));
        None
    };
    let run_axes: Option<Vec<String>> = run.as_ref().and_then(|r| {
        r.get("axes")?
            .as_array()?
            .iter()
            .map(|a| a.get("key")?.as_str().map(str::to_owned))
            .collect()
    });
    let summary = read_summary(&summary_path, run_axes.as_deref())?;
    if summary.len() == 0 {
        notes.push(format!("{} has no cells", summary_path.display()));
    }
    if let Some(shard) = run.as_ref().and_then(|r| r.get("shard")) {
        let count = shard.get("count").and_then(Value::as_u64).unwrap_or(1);
        if count > 1 {
            notes.push(format!(
                "this is shard {} of {} (cells {}..{}): only its cells are shown; `rollcli merge` combines the shards",
                shard.get("index").and_then(Value::as_u64).unwrap_or(0),
                count,
                shard.get("first_cell").and_then(Value::as_u64).unwrap_or(0),
                shard.get("end_cell").and_then(Value::as_u64).unwrap_or(0),
            ));
        }
    }
    let present = |name: &str| Some(dir.join(name)).filter(|p| p.is_file());
    let samples = present("samples.csv");
    let levels = present("levels.csv");
    // A rare-event study has no samples.csv to ask for (`--samples` is refused with it).
    if samples.is_none() && levels.is_none() {
        notes.push(
            "no samples.csv (sweep with --samples for it): settling-time distributions are drawn from the cells' p90 instead of the samples".to_owned(),
        );
    }
    let trajectories = present("trajectories.mcap");
    if trajectories.is_none() {
        notes.push(
            "no trajectories.mcap (sweep with --trajectories for it): no time series of the worst samples".to_owned(),
        );
    }
    Ok(SweepDir {
        dir: dir.to_path_buf(),
        summary,
        run,
        samples,
        trajectories,
        levels,
        notes,
    })
}

/// One row of a rare-event study's `levels.csv`.
pub struct LevelRow {
    /// The cell.
    pub cell: u64,
    /// The run.
    pub run: u64,
    /// Z_q, None when infinite (written empty).
    pub level: Option<f64>,
    /// The level's conditional probability 1 − K_q/N.
    pub survival: f64,
}

/// Reads `levels.csv` in its order (by cell, run and level).
pub fn read_levels(path: &Path) -> anyhow::Result<Vec<LevelRow>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("cannot read the header of {}", path.display()))?
        .clone();
    let pos = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow!("{} has no `{name}` column", path.display()))
    };
    let (cell, run, level, survival) = (pos("cell")?, pos("run")?, pos("level")?, pos("survival")?);
    let mut out = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("cannot read {}", path.display()))?;
        let bad = || anyhow!("{} line {}: not a levels.csv row", path.display(), i + 2);
        let field = |c: usize| record.get(c).ok_or_else(bad);
        out.push(LevelRow {
            cell: field(cell)?.parse().map_err(|_| bad())?,
            run: field(run)?.parse().map_err(|_| bad())?,
            level: match field(level)? {
                "" => None,
                v => Some(v.parse().map_err(|_| bad())?),
            },
            survival: field(survival)?.parse().map_err(|_| bad())?,
        });
    }
    Ok(out)
}

/// Reads and checks `summary.csv`. `run_axes`: the axis keys `run.json` lists.
pub fn read_summary(path: &Path, run_axes: Option<&[String]>) -> anyhow::Result<Summary> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("cannot read the header of {}", path.display()))?
        .iter()
        .map(str::to_owned)
        .collect();
    let pos = |name: &str| header.iter().position(|h| h == name);
    let (Some(_), Some(gains_col)) = (pos("cell"), pos("gains")) else {
        bail!(
            "{} is not a rollcli summary: its header has no `cell` and `gains` columns (it has: {})",
            path.display(),
            header.join(", ")
        );
    };
    let axis_cols: Vec<usize> = match run_axes {
        Some(keys) => keys.iter().filter_map(|k| pos(k)).collect(),
        None => {
            let end = pos("n").unwrap_or(header.len());
            (gains_col + 1..end)
                .filter(|&i| header[i].contains('.'))
                .collect()
        }
    };
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("cannot read {}", path.display()))?;
        if record.len() != header.len() {
            bail!(
                "{} line {}: {} fields, the header has {}",
                path.display(),
                i + 2,
                record.len(),
                header.len()
            );
        }
        rows.push(record.iter().map(str::to_owned).collect::<Vec<_>>());
    }

    let mut gain_sets: Vec<String> = Vec::new();
    let gain_of_row = rows
        .iter()
        .map(|r| {
            let name = &r[gains_col];
            match gain_sets.iter().position(|g| g == name) {
                Some(i) => i,
                None => {
                    gain_sets.push(name.clone());
                    gain_sets.len() - 1
                }
            }
        })
        .collect();

    let mut numeric = HashMap::new();
    for (c, name) in header.iter().enumerate() {
        if c == gains_col {
            continue;
        }
        let parsed: Option<Vec<Option<f64>>> = rows
            .iter()
            .map(|r| {
                let f = r[c].trim();
                if f.is_empty() {
                    Some(None)
                } else {
                    f.parse::<f64>().ok().map(Some)
                }
            })
            .collect();
        if let Some(values) = parsed {
            numeric.insert(name.clone(), values);
        }
    }

    let mut axes = Vec::new();
    let mut axis_index = Vec::new();
    for &c in &axis_cols {
        let key = &header[c];
        let column: Vec<f64> = numeric
            .get(key)
            .and_then(|v| v.iter().copied().collect::<Option<Vec<f64>>>())
            .ok_or_else(|| {
                anyhow!(
                    "{}: the grid axis `{key}` has a field that is not a number",
                    path.display()
                )
            })?;
        let mut values = column.clone();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let axis = Axis {
            key: key.clone(),
            values,
        };
        axis_index.push(
            column
                .iter()
                .map(|&x| axis.index_of(x).unwrap_or(0))
                .collect(),
        );
        axes.push(axis);
    }
    Ok(Summary {
        header,
        rows,
        gain_sets,
        gain_of_row,
        axes,
        axis_index,
        numeric,
    })
}

/// Settling times of the samples of one gain set.
#[derive(Debug, Clone, Default)]
pub struct SettlingSamples {
    /// Settling times of the settled samples, ascending.
    pub times: Vec<f64>,
    /// All samples of the gain set in the selected cells (settled or not).
    pub total: usize,
}

/// Reads the settling times per gain set from `samples.csv`, keeping only the rows that
/// `keep` accepts. `keep` gets, per row, the index of each summary axis' value (or None
/// when the value is not on the axis).
pub fn read_settling(
    path: &Path,
    summary: &Summary,
    keep: impl Fn(&[Option<usize>]) -> bool,
) -> anyhow::Result<Vec<SettlingSamples>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header = reader
        .byte_headers()
        .with_context(|| format!("cannot read the header of {}", path.display()))?
        .clone();
    let pos = |name: &str| {
        header
            .iter()
            .position(|h| h == name.as_bytes())
            .ok_or_else(|| anyhow!("{} has no `{name}` column", path.display()))
    };
    let gains_col = pos("gains")?;
    let time_col = pos("settling_time")?;
    let axis_cols = summary
        .axes
        .iter()
        .map(|a| pos(&a.key))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut out = vec![SettlingSamples::default(); summary.gain_sets.len()];
    let mut record = csv::ByteRecord::new();
    let mut at = Vec::with_capacity(axis_cols.len());
    let mut line = 1u64;
    while reader
        .read_byte_record(&mut record)
        .with_context(|| format!("cannot read {}", path.display()))?
    {
        line += 1;
        let field = |c: usize| {
            record
                .get(c)
                .and_then(|f| std::str::from_utf8(f).ok())
                .ok_or_else(|| anyhow!("{} line {line}: a field is missing", path.display()))
        };
        at.clear();
        for (a, &c) in summary.axes.iter().zip(&axis_cols) {
            let x: f64 = field(c)?.parse().with_context(|| {
                format!(
                    "{} line {line}: `{}` is not a number",
                    path.display(),
                    a.key
                )
            })?;
            at.push(a.index_of(x));
        }
        if !keep(&at) {
            continue;
        }
        let gains = field(gains_col)?;
        let Some(g) = summary.gain_sets.iter().position(|n| n == gains) else {
            continue;
        };
        out[g].total += 1;
        let t = field(time_col)?;
        if !t.is_empty() {
            let t: f64 = t.parse().with_context(|| {
                format!(
                    "{} line {line}: settling_time `{t}` is not a number",
                    path.display()
                )
            })?;
            out[g].times.push(t);
        }
    }
    for s in &mut out {
        s.times.sort_by(f64::total_cmp);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("written");
        p
    }

    #[test]
    fn axes_and_metrics_come_from_the_header() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        write(
            dir.path(),
            "summary.csv",
            "cell,gains,wave.omega,controller.delay,n,capsize_probability,settling_time_p90,roll_reduction\n\
             0,a,0.7000000000000001,0.5,4,0.25,,0.5\n\
             1,a,0.6,0.5,4,0.0,3.5,0.6\n\
             2,b,0.7000000000000001,0.5,4,1.0,,0.1\n",
        );
        let s = read_summary(&dir.path().join("summary.csv"), None)?;
        assert_eq!(s.gain_sets, ["a", "b"]);
        assert_eq!(s.gain_of_row, [0, 0, 1]);
        let keys: Vec<&str> = s.axes.iter().map(|a| a.key.as_str()).collect();
        assert_eq!(keys, ["wave.omega", "controller.delay"]);
        assert_eq!(s.axes[0].values, [0.6, 0.7000000000000001]);
        assert_eq!(s.axis_index[0], [1, 0, 1]);
        assert_eq!(s.axes[0].find(0.7), Some(1));
        assert_eq!(s.axes[0].find(0.65), None);
        assert_eq!(
            s.column("settling_time_p90"),
            Some(&[None, Some(3.5), None][..])
        );
        assert!(s.column("roll_reduction").is_some());
        assert!(s.column("gains").is_none());
        Ok(())
    }

    #[test]
    fn a_csv_that_is_not_a_summary_is_refused_with_its_columns() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let p = write(dir.path(), "summary.csv", "a,b\n1,2\n");
        let err = read_summary(&p, None).expect_err("not a summary");
        assert!(format!("{err:#}").contains("it has: a, b"), "{err:#}");
        let p = write(
            dir.path(),
            "summary.csv",
            "cell,gains,wave.omega,n\n0,a,x,1\n",
        );
        let err = read_summary(&p, None).expect_err("an axis of text");
        assert!(format!("{err:#}").contains("`wave.omega`"), "{err:#}");
        Ok(())
    }

    #[test]
    fn settling_times_are_grouped_by_gain_set_and_filtered() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let s = write(
            dir.path(),
            "summary.csv",
            "cell,gains,wave.omega,n\n0,a,1.0,2\n1,a,2.0,2\n2,b,1.0,2\n3,b,2.0,2\n",
        );
        let summary = read_summary(&s, None)?;
        let p = write(
            dir.path(),
            "samples.csv",
            "cell,sample,gains,wave.omega,plant.beta,settled,settling_time\n\
             0,0,a,1.0,0.1,true,3.0\n0,1,a,1.0,0.1,false,\n1,0,a,2.0,0.1,true,1.0\n\
             1,1,a,2.0,0.1,true,2.0\n2,0,b,1.0,0.1,false,\n3,0,b,2.0,0.1,true,5.0\n",
        );
        let all = read_settling(&p, &summary, |_| true)?;
        assert_eq!(all[0].times, [1.0, 2.0, 3.0]);
        assert_eq!(all[0].total, 4);
        assert_eq!((all[1].times.len(), all[1].total), (1, 2));
        let at_one = read_settling(&p, &summary, |at| at[0] == Some(0))?;
        assert_eq!(at_one[0].times, [3.0]);
        assert_eq!(at_one[0].total, 2);
        assert_eq!(at_one[1].total, 1);
        Ok(())
    }
}
