//! `rollcli merge`: combines the output directories of `rollcli sweep --shard K/N` into
//! exactly the files one run of the whole study writes.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rollcore::{RunInfo, ShardInfo, Study};

use crate::cli::MergeArgs;
use crate::failure::Failure;
use crate::output::csv::read_totals;
use crate::output::json::write_run;
use crate::output::mcap::write_worst;
use crate::output::write_atomically;

/// Runs `rollcli merge PARTS... -o OUT`.
pub fn run(a: &MergeArgs) -> Result<(), Failure> {
    let (parts, out) = (&a.parts, &a.output);
    let mut infos = Vec::new();
    for dir in parts {
        let path = dir.join("run.json");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Failure::input(format!(
                "{} is not a finished sweep: cannot read {}: {e}",
                dir.display(),
                path.display()
            ))
        })?;
        let info: RunInfo = serde_json::from_str(&text).map_err(|e| {
            Failure::input(format!("{}: not a rollcli run.json: {e}", path.display()))
        })?;
        let shard = info.shard.ok_or_else(|| {
            Failure::input(format!(
                "{}: not the run.json of a sweep (it names no shard)",
                path.display()
            ))
        })?;
        infos.push((dir.clone(), info, shard));
    }
    let Some((first_dir, first, first_shard)) = infos.first() else {
        return Err(Failure::input("merge needs at least one sweep directory"));
    };
    for (dir, i, shard) in &infos {
        if i.config_hash != first.config_hash {
            return Err(Failure::input(format!(
                "{} and {} are parts of different studies (config hash {} and {})",
                first_dir.display(),
                dir.display(),
                first.config_hash,
                i.config_hash
            )));
        }
        if shard.count != first_shard.count || i.outputs != first.outputs {
            return Err(Failure::input(format!(
                "{} and {} were split differently ({} and {} shards) or wrote different files",
                first_dir.display(),
                dir.display(),
                first_shard.count,
                shard.count
            )));
        }
    }
    let n = first_shard.count;
    let mut by_index: Vec<Option<&PathBuf>> = vec![None; n as usize];
    for (dir, _, shard) in &infos {
        let slot = &mut by_index[shard.index as usize];
        if let Some(other) = slot {
            return Err(Failure::input(format!(
                "{} and {} are both shard {}/{n}: the parts overlap",
                other.display(),
                dir.display(),
                shard.index
            )));
        }
        *slot = Some(dir);
    }
    let missing: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, d)| d.is_none())
        .map(|(k, _)| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Failure::input(format!(
            "the set of parts is incomplete: shard(s) {} missing",
            missing.join(", ")
        )));
    }
    let study = Study::new(first.config.clone()).map_err(|e| {
        Failure::input(format!(
            "{}: the study in run.json is invalid: {e}",
            first_dir.display()
        ))
    })?;
    if study.config_hash() != first.config_hash || study.n_cells() != first.cells {
        return Err(Failure::input(format!(
            "{}: run.json's study does not match its hash",
            first_dir.display()
        )));
    }
    if out.exists() && !out.is_dir() {
        return Err(Failure::input(format!(
            "the output path {} is a file, not a directory",
            out.display()
        )));
    }
    if !a.force && out.join("run.json").exists() {
        return Err(Failure::input(format!(
            "{} already holds a finished sweep (run.json); pass --force to replace it",
            out.display()
        )));
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let dirs: Vec<&PathBuf> = by_index.into_iter().flatten().collect();
    for table in ["summary.csv", "samples.csv"] {
        if first.outputs.iter().any(|o| o == table) {
            concat_tables(&dirs, table, &out.join(table))?;
        }
    }
    if first.outputs.iter().any(|o| o == "columns.json") {
        let samples = first.outputs.iter().any(|o| o == "samples.csv");
        crate::output::parquet::write_typed(&study, out, samples)?;
    }
    let totals = read_totals(&out.join("summary.csv"))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .context("cannot start the worker threads")?;
    if first.outputs.iter().any(|o| o == "trajectories.mcap") {
        write_worst(&study, &out.join("trajectories.mcap"), &totals.worst, &pool)?;
    }
    let mut info = RunInfo::new(
        "rollcli",
        env!("CARGO_PKG_VERSION"),
        &study,
        0,
        study.n_cells(),
    );
    info.config_path = Some(format!("merged from {n} parts"));
    info.shard = Some(ShardInfo {
        index: 0,
        count: 1,
        first_cell: 0,
        end_cell: study.n_cells(),
    });
    info.capsized = totals.capsized;
    info.diverged = totals.diverged;
    let wall: f64 = infos.iter().map(|(_, i, _)| i.wall_seconds).sum();
    info.timed(wall, study.sample_steps());
    info.threads = first.threads;
    info.isa = first.isa.clone();
    info.outputs = first.outputs.clone();
    write_run(&out.join("run.json"), &info)?;
    if !a.quiet {
        eprintln!(
            "merged {n} parts ({} cells) into {}",
            study.n_cells(),
            out.display()
        );
    }
    Ok(())
}

/// Writes the header of the first part and the data rows of every part, in order.
fn concat_tables(dirs: &[&PathBuf], name: &str, to: &Path) -> anyhow::Result<()> {
    write_atomically(to, |w| {
        for (i, dir) in dirs.iter().enumerate() {
            let path = dir.join(name);
            let text =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let body_at = text
                .iter()
                .position(|&b| b == b'\n')
                .map_or(text.len(), |p| p + 1);
            let part = if i == 0 { &text[..] } else { &text[body_at..] };
            w.write_all(part)
                .with_context(|| format!("cannot write {}", to.display()))?;
        }
        Ok(())
    })
}
