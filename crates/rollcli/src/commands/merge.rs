//! `rollcli merge`: combines the output directories of `rollcli sweep --shard K/N` into
//! exactly the files one run of the whole study writes (a `[rare]` study's too).

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use rollcore::columns::rare_tables;
use rollcore::{FileRecord, RunInfo, ShardInfo, Study};

use crate::cli::MergeArgs;
use crate::commands::sweep::shard_cells;
use crate::failure::Failure;
use crate::outdir::{self, Kind, OutDir, hash_file, verify_run};
use crate::output::csv::{read_totals, samples_header, summary_header};
use crate::output::json::write_run;
use crate::output::mcap::write_worst;
use crate::output::write_atomically;

/// The largest run.json read (a study's resolved configuration is a few kilobytes).
const MAX_RUN_JSON: u64 = 64 << 20;

/// A part: its directory, run.json and shard.
struct Part {
    dir: PathBuf,
    info: RunInfo,
    shard: ShardInfo,
}

/// Reads a part's run.json, refusing what no sweep writes.
fn read_part(dir: &Path) -> Result<Part, Failure> {
    let path = dir.join("run.json");
    let mut bytes = Vec::new();
    std::fs::File::open(&path)
        .and_then(|f| f.take(MAX_RUN_JSON).read_to_end(&mut bytes))
        .map_err(|e| {
            Failure::input(format!(
                "{} is not a finished sweep: cannot read {}: {e}",
                dir.display(),
                path.display()
            ))
        })?;
    let info: RunInfo = serde_json::from_slice(&bytes)
        .map_err(|e| Failure::input(format!("{}: not a rollcli run.json: {e}", path.display())))?;
    let shard = info.shard.ok_or_else(|| {
        Failure::input(format!(
            "{}: not the run.json of a sweep (it names no shard)",
            path.display()
        ))
    })?;
    if shard.count == 0 || shard.index >= shard.count {
        return Err(Failure::input(format!(
            "{}: damaged: shard {}/{} is not a part of a study (expected K/N with 0 <= K < N)",
            path.display(),
            shard.index,
            shard.count
        )));
    }
    Ok(Part {
        dir: dir.to_path_buf(),
        info,
        shard,
    })
}

/// Runs `rollcli merge PARTS... -o OUT`.
pub fn run(a: &MergeArgs) -> Result<(), Failure> {
    let (parts, out) = (&a.parts, &a.output);
    let infos = parts
        .iter()
        .map(|d| read_part(d))
        .collect::<Result<Vec<Part>, Failure>>()?;
    let Some(first) = infos.first() else {
        return Err(Failure::input("merge needs at least one sweep directory"));
    };
    for p in &infos {
        if p.info.config_hash != first.info.config_hash {
            return Err(Failure::input(format!(
                "{} and {} are parts of different studies (config hash {} and {})",
                first.dir.display(),
                p.dir.display(),
                first.info.config_hash,
                p.info.config_hash
            )));
        }
        if p.shard.count != first.shard.count || p.info.outputs != first.info.outputs {
            return Err(Failure::input(format!(
                "{} and {} were split differently ({} and {} shards) or wrote different files",
                first.dir.display(),
                p.dir.display(),
                first.shard.count,
                p.shard.count
            )));
        }
    }
    let n = first.shard.count;
    let mut by_index: BTreeMap<u64, &Part> = BTreeMap::new();
    for p in &infos {
        if let Some(other) = by_index.insert(p.shard.index, p) {
            return Err(Failure::input(format!(
                "{} and {} are both shard {}/{n}: the parts overlap",
                other.dir.display(),
                p.dir.display(),
                p.shard.index
            )));
        }
    }
    if by_index.len() as u64 != n {
        // n > the parts given here, so the loop is bounded by what is listed.
        let missing: Vec<String> = (0..n)
            .filter(|k| !by_index.contains_key(k))
            .take(16)
            .map(|k| format!("{k}/{n}"))
            .collect();
        let more = n - by_index.len() as u64;
        return Err(Failure::input(format!(
            "the set of parts is incomplete: shard(s) {}{} missing",
            missing.join(", "),
            if more > missing.len() as u64 {
                format!(" and {} more", more - missing.len() as u64)
            } else {
                String::new()
            }
        )));
    }
    let study = Study::new(first.info.config.clone()).map_err(|e| {
        Failure::input(format!(
            "{}: the study in run.json is invalid: {e}",
            first.dir.display()
        ))
    })?;
    if study.config_hash() != first.info.config_hash || study.n_cells() != first.info.cells {
        return Err(Failure::input(format!(
            "{}: run.json's study does not match its hash",
            first.dir.display()
        )));
    }
    let ordered: Vec<&Part> = by_index.values().copied().collect();
    let rare = study.splitting().is_some();
    let tables: Vec<&str> = if rare {
        RARE_TABLES.to_vec()
    } else {
        ["summary.csv", "samples.csv"]
            .into_iter()
            .filter(|t| first.info.outputs.iter().any(|o| o == t))
            .collect()
    };
    if let Some(t) = tables
        .iter()
        .find(|t| !first.info.outputs.iter().any(|o| o == *t))
        .or_else(|| (!tables.contains(&"summary.csv")).then_some(&"summary.csv"))
    {
        return Err(Failure::input(format!(
            "{}: run.json lists no {t}",
            first.dir.display()
        )));
    }
    for p in &ordered {
        check_part(&study, p, &tables)?;
    }
    if parts.iter().any(|p| same_dir(p, out)) {
        return Err(Failure::input(format!(
            "-o {} is one of the parts; merge into another directory",
            out.display()
        )));
    }
    // Held to the end: the lock of the output directory.
    let _dir = claim_output(a, &first.info.outputs)?;
    if rare {
        return merge_rare(a, &study, &infos, &ordered);
    }
    let mut files = Vec::new();
    for table in &tables {
        let path = out.join(table);
        concat_tables(&ordered, table, &path)?;
        files.push(file_record(&path)?);
    }
    if first.info.outputs.iter().any(|o| o == "columns.json") {
        let samples = tables.contains(&"samples.csv");
        for name in crate::output::parquet::write_typed(&study, out, samples)? {
            files.push(file_record(&out.join(name))?);
        }
    }
    let totals = read_totals(&out.join("summary.csv"))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .context("cannot start the worker threads")?;
    if first.info.outputs.iter().any(|o| o == "trajectories.mcap") {
        let path = out.join("trajectories.mcap");
        write_worst(&study, &path, &totals.worst, &pool, None)?;
        files.push(file_record(&path)?);
    }
    write_merged_run(a, &study, &infos, &ordered, files, |info| {
        info.capsized = totals.capsized;
        info.diverged = totals.diverged;
    })
}

/// Writes the merge's run.json, last: the identity of a whole run (shard 0/1, every
/// cell), `files`, the parts' wall time summed, no work of this process, and the rest
/// from shard 0; `counts` sets the study's counts from the merged tables or the parts.
fn write_merged_run(
    a: &MergeArgs,
    study: &Study,
    parts: &[Part],
    ordered: &[&Part],
    files: Vec<FileRecord>,
    counts: impl FnOnce(&mut RunInfo),
) -> Result<(), Failure> {
    let first = ordered[0];
    let n = ordered.len();
    let mut info = RunInfo::new(
        "rollcli",
        env!("CARGO_PKG_VERSION"),
        study,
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
    counts(&mut info);
    let wall: f64 = parts.iter().map(|p| p.info.wall_seconds).sum();
    info.timed(wall, info.sample_steps);
    info.threads = first.info.threads;
    info.isa = first.info.isa.clone();
    info.outputs = first.info.outputs.clone();
    info.cells_computed = 0;
    info.samples_computed = 0;
    info.files = files;
    write_run(&a.output.join("run.json"), &info)?;
    if !a.quiet {
        eprintln!(
            "merged {n} parts ({} cells) into {}",
            study.n_cells(),
            a.output.display()
        );
    }
    Ok(())
}

/// The tables of a rare-event study, as `rollcli sweep` writes them.
const RARE_TABLES: [&str; 4] = ["summary.csv", "runs.csv", "levels.csv", "paths.csv"];

/// Writes the merged files of a rare-event study's parts (checked, in cell order) into
/// `a.output`: each table's rows in order, its Parquet copy and the column dictionary,
/// each cell's first capsizing path replayed into trajectories.mcap (the paths a whole
/// run records), and run.json last, with the parts' counts summed.
fn merge_rare(
    a: &MergeArgs,
    study: &Study,
    infos: &[Part],
    ordered: &[&Part],
) -> Result<(), Failure> {
    let out = &a.output;
    let first = ordered[0];
    let columns = rare_tables(study, &[]);
    let mut files = Vec::new();
    for name in &first.info.outputs {
        let path = out.join(name);
        let stem = name.rsplit_once('.').map_or(name.as_str(), |(s, _)| s);
        let table = columns.iter().find(|t| t.name == stem);
        match (table, name.ends_with(".csv"), name.ends_with(".parquet")) {
            (Some(_), true, _) => concat_tables(ordered, name, &path)?,
            (Some(t), _, true) => crate::output::parquet::write_table(
                &out.join(format!("{stem}.csv")),
                &path,
                &t.columns,
            )?,
            _ if name == "columns.json" => {
                crate::output::parquet::write_rare_dictionary(study, &path)?;
            }
            _ if name == "trajectories.mcap" => {
                let capsizes =
                    crate::commands::rare::capsizes_from_paths(study, &out.join("paths.csv"))?;
                crate::commands::rare::write_capsizes(&path, study, &capsizes)?;
            }
            _ => {
                return Err(Failure::input(format!(
                    "{}: run.json lists {name}, which no [rare] sweep writes",
                    first.dir.display()
                )));
            }
        }
        files.push(file_record(&path)?);
    }
    write_merged_run(a, study, infos, ordered, files, |info| {
        info.capsized = infos.iter().map(|p| p.info.capsized).sum();
        info.sample_steps = infos.iter().map(|p| p.info.sample_steps).sum();
    })
}

/// Whether two paths name the same existing directory.
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Checks a part: its cells are those of its shard, its files are those its run.json
/// describes (sizes and hashes), and its tables have the study's header and one row
/// per cell (per sample for samples.csv).
fn check_part(study: &Study, p: &Part, tables: &[&str]) -> Result<(), Failure> {
    let damaged = |why: String| {
        Failure::input(format!(
            "{} is a damaged part (shard {}/{}): {why}",
            p.dir.display(),
            p.shard.index,
            p.shard.count
        ))
    };
    let cells = shard_cells(study.n_cells(), p.shard.index, p.shard.count);
    if (p.shard.first_cell, p.shard.end_cell) != (cells.start, cells.end)
        || p.info.cell_range != [cells.start, cells.end]
    {
        return Err(damaged(format!(
            "run.json says cells {}..{}, shard {}/{} of {} cells is {}..{}",
            p.shard.first_cell,
            p.shard.end_cell,
            p.shard.index,
            p.shard.count,
            study.n_cells(),
            cells.start,
            cells.end
        )));
    }
    // A part of an older rollcli lists no hashes; the checks below still apply to it.
    if !p.info.files.is_empty() {
        verify_run(&p.dir, &p.info, false).map_err(damaged)?;
    }
    let n = cells.end - cells.start;
    let rare = study.splitting();
    let rare_headers = rare.map(|_| rare_tables(study, &[]));
    for table in tables {
        // The header, and the rows when they are known in advance (a rare-event study's
        // levels and paths vary).
        let (header, rows): (Vec<String>, Option<u64>) = match (&rare_headers, rare) {
            (Some(t), Some(split)) => {
                let t = t
                    .iter()
                    .find(|t| format!("{}.csv", t.name) == *table)
                    .ok_or_else(|| damaged(format!("{table} is not a table of a [rare] study")))?;
                let rows = match t.name {
                    "summary" => Some(n),
                    "runs" => Some(n * u64::from(split.runs)),
                    _ => None,
                };
                (t.columns.iter().map(|c| c.name.clone()).collect(), rows)
            }
            _ if *table == "summary.csv" => (summary_header(study), Some(n)),
            _ => (samples_header(study), Some(n * study.samples_per_cell())),
        };
        let path = p.dir.join(table);
        let mut r = csv::Reader::from_path(&path)
            .map_err(|e| damaged(format!("cannot read {}: {e}", path.display())))?;
        let h: Vec<String> = r
            .headers()
            .map_err(|e| damaged(format!("{}: {e}", path.display())))?
            .iter()
            .map(str::to_owned)
            .collect();
        if h != header {
            return Err(damaged(format!(
                "{} does not have this study's header",
                path.display()
            )));
        }
        let mut count = 0u64;
        for rec in r.records() {
            let rec = rec.map_err(|e| damaged(format!("{}: {e}", path.display())))?;
            if rare.is_some() {
                // Every row of a rare-event table leads with its cell.
                let cell = rec.get(0).and_then(|c| c.parse::<u64>().ok());
                if !cell.is_some_and(|c| cells.contains(&c)) {
                    return Err(damaged(format!(
                        "{} row {}: cell {} is not one of the shard's cells {}..{}",
                        path.display(),
                        count + 1,
                        rec.get(0).unwrap_or_default(),
                        cells.start,
                        cells.end
                    )));
                }
            }
            count += 1;
        }
        if let Some(rows) = rows.filter(|&r| r != count) {
            return Err(damaged(format!(
                "{} has {count} rows, its shard {rows}",
                path.display()
            )));
        }
    }
    Ok(())
}

/// Takes the output directory under its lock: refuses one with a finished sweep
/// (without --force) or with files rollcli did not write (without --force), clears
/// the previous run's files with --force, and claims the merged files' names.
fn claim_output(a: &MergeArgs, outputs: &[String]) -> Result<OutDir, Failure> {
    let out = &a.output;
    outdir::survey(out)?;
    crate::preflight::check_writable(out)?;
    let mut dir = OutDir::lock(out)?;
    let survey = outdir::survey(out)?;
    if a.force {
        dir.remove("run.json")?;
        for f in dir.files(None) {
            dir.remove(&f)?;
        }
    } else if dir.owns("run.json").is_some() && out.join("run.json").exists() {
        return Err(Failure::input(format!(
            "{} already holds a finished sweep (run.json); pass --force to replace it",
            out.display()
        )));
    } else if let Some(f) = dir.files(None).iter().find(|f| out.join(f).exists()) {
        return Err(Failure::input(format!(
            "{} holds {} of an earlier rollcli run; pass --force to replace it",
            out.display(),
            out.join(f).display()
        )));
    } else if !survey.foreign.is_empty() {
        return Err(Failure::input(format!(
            "{} holds files that rollcli did not write ({}); pass --force to write beside them (they are kept), or choose another -o",
            out.display(),
            outdir::some_names(&survey.foreign, 5)
        )));
    }
    for f in outputs.iter().map(String::as_str).chain(["run.json"]) {
        dir.claim(f, Kind::Run)?;
    }
    Ok(dir)
}

/// The size and hash of a written file.
fn file_record(path: &Path) -> anyhow::Result<FileRecord> {
    let (bytes, sha256) = hash_file(path, None)?;
    Ok(FileRecord {
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        bytes,
        sha256,
    })
}

/// Writes the header of the first part and the data rows of every part, in order.
fn concat_tables(parts: &[&Part], name: &str, to: &Path) -> anyhow::Result<()> {
    write_atomically(to, |w| {
        for (i, p) in parts.iter().enumerate() {
            let path = p.dir.join(name);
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
