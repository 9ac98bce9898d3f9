//! `rollcli sweep` on a study with `[rare]`: each cell's capsize probability by adaptive
//! multilevel splitting ([`rollcore::splitting`]) or subset simulation
//! ([`rollcore::subset`]), cells and runs in parallel; with `--shard K/N`, only the cells
//! of that shard, which `rollcli merge` joins into the files of the whole study.
//!
//! Writes, each file atomically:
//! - `summary.csv`: one row per cell, the grid point, the estimate with its 95 %
//!   interval, the cost, and the cost brute force would have for the same interval;
//! - `runs.csv`: one row per run (estimate, genealogical variance, levels, end);
//! - `levels.csv`: every level of every run (Z_q, K_q, 1 − K_q/N);
//! - `paths.csv`: the capsizing paths of each run's final population, with the root
//!   sample and lineage that `rollcli simulate --sample S --lineage L` replays;
//! - with `--trajectories`, `trajectories.mcap`: one capsizing path per cell;
//! - `run.json` last, with every file's size and SHA-256: a directory with it is whole.
//!
//! While it runs, each finished cell is saved to `DIR/.rollcli/partial/` (its runs in
//! CBOR, exact to the bit), so that `--resume` after a crash or a signal computes only the
//! cells not saved; every cell's numbers depend only on (seed, cell, run, lineage), so the
//! files are the bytes of an uninterrupted run.

use std::sync::atomic::{AtomicU64, Ordering};

use std::io::Read;
use std::path::Path;

use anyhow::{Context, anyhow};
use rayon::prelude::*;
use rollcore::columns::{RareTable, rare_tables};
use rollcore::splitting::{CellStop, SplittingCell, SplittingSettings, run_cell_until};
use rollcore::{FileRecord, Isa, PathChoice, RunInfo, ShardInfo, Study, replay_path};
use serde::{Deserialize, Serialize};

use crate::checkpoint;
use crate::cli::SweepArgs;
use crate::commands::sweep::{output_dir, shard_cells};
use crate::failure::Failure;
use crate::outdir::{self, Kind, OutDir, hash_file};
use crate::output::csv::field;
use crate::output::json::write_run;
use crate::output::mcap::{RecordedRun, cell_axis_values, write_mcap};
use crate::output::write_atomically;
use crate::signals::Signals;

/// Runs the rare-event sweep of `study` (which has `[rare]` settings `split`): the cells
/// of the shard, those a checkpoint holds read back (`--resume`), each cell saved to the
/// checkpoint as it finishes, the outputs written when all are done.
pub fn run(
    a: SweepArgs,
    study: Study,
    split: SplittingSettings,
    signals: &Signals,
) -> Result<(), Failure> {
    if a.samples {
        return Err(Failure::input(
            "--samples with [rare]: a splitting sweep writes runs.csv, levels.csv and paths.csv instead of samples.csv",
        ));
    }
    let out = output_dir(&a.study.config, a.output.as_ref())?;
    outdir::survey(&out)?;
    crate::preflight::check_writable(&out)?;
    let mut dir = OutDir::lock(&out)?;
    let mut files = vec![
        "summary.csv",
        "runs.csv",
        "levels.csv",
        "paths.csv",
        "summary.parquet",
        "runs.parquet",
        "levels.parquet",
        "paths.parquet",
        "columns.json",
    ];
    let trajectories = a.trajectories || study.spec().output.trajectories;
    if trajectories {
        files.push("trajectories.mcap");
    }
    files.push("run.json");
    let (k, n) = a.shard.unwrap_or((0, 1));
    let range = shard_cells(study.n_cells(), k, n);
    let want = RareState {
        config_hash: study.config_hash(),
        shard: (k, n),
        trajectories,
    };
    let partial = checkpoint::partial_dir(&out);
    let mut saved: Vec<SplittingCell> = Vec::new();
    if a.force {
        // Start over: the checkpoint and every file rollcli wrote here go.
        if partial.exists() {
            std::fs::remove_dir_all(&partial)
                .with_context(|| format!("cannot remove {}", partial.display()))?;
        }
        // run.json first: a kill in between leaves no run.json beside other files.
        dir.remove("run.json")?;
        for f in dir.files(None) {
            dir.remove(&f)?;
        }
    } else if partial.exists() {
        if !a.resume {
            return Err(Failure::input(format!(
                "{} holds an interrupted sweep; pass --resume to finish it or --force to start over",
                out.display()
            )));
        }
        saved = read_checkpoint(&partial, &want, &split, range.clone()).map_err(|why| {
            Failure::input(format!(
                "{} holds a checkpoint that cannot be resumed: {why}; pass --force to start over",
                out.display()
            ))
        })?;
    } else if let Some(f) = files
        .iter()
        .find(|f| dir.owns(f).is_some() && dir.join(f).exists())
    {
        if a.resume && dir.owns("run.json").is_some() && dir.join("run.json").exists() {
            let mut outputs = files.clone();
            outputs.retain(|f| *f != "run.json");
            outdir::check_finished_run(&out, &want.config_hash, want.shard, &outputs)?;
            if !a.quiet {
                eprintln!(
                    "{} already holds this sweep, complete ({} cells); nothing to do",
                    out.display(),
                    range.end - range.start
                );
            }
            return Ok(());
        }
        return Err(Failure::input(format!(
            "{} holds a finished splitting sweep ({f}); pass --force to run it again",
            out.display()
        )));
    }
    for f in &files {
        dir.claim(f, Kind::Run)?;
    }
    if saved.is_empty() {
        std::fs::create_dir_all(&partial)
            .with_context(|| format!("cannot create {}", partial.display()))?;
        write_atomically(&partial.join(STATE), |w| {
            serde_json::to_writer(&mut *w, &want)?;
            Ok(())
        })?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.map_or(0, usize::from))
        .build()
        .context("cannot start the worker threads")?;
    let isa = a.isa.unwrap_or_else(Isa::detect);
    // `saved` is in cell order.
    let todo: Vec<u64> = range
        .clone()
        .filter(|c| saved.binary_search_by_key(c, |s| s.cell).is_err())
        .collect();
    let total = (range.end - range.start) * u64::from(split.runs);
    let bar = crate::progress::count_bar(total, "runs", a.quiet);
    let done = AtomicU64::new(saved.len() as u64 * u64::from(split.runs));
    let started = std::time::Instant::now();
    let computed: Vec<SplittingCell> = pool.install(|| {
        todo.into_par_iter()
            .map(|c| -> anyhow::Result<SplittingCell> {
                let tick = |_: &_| {
                    bar.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
                };
                let cell = run_cell_until(&study, &split, c, isa, &tick, Some(signals.flag()));
                // A cancelled cell is not an answer: it is computed again on resume.
                if cell.summary.stop != CellStop::Cancelled {
                    save_cell(&partial, &cell)?;
                }
                Ok(cell)
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    bar.finish_and_clear();
    if signals.raised() {
        // The outputs' names stay free; the finished cells are in the checkpoint.
        let kept = saved.len()
            + computed
                .iter()
                .filter(|c| c.summary.stop != CellStop::Cancelled)
                .count();
        let sig = signals.signal();
        eprintln!(
            "stopped by {}; {kept} of {} cells are kept. Resume with:\n  {}",
            crate::signals::name(sig),
            range.end - range.start,
            crate::commands::sweep::resume_command(&a, &out)
        );
        return Err(Failure::Interrupted(sig));
    }
    let resumed_cells = saved.len() as u64;
    let computed_steps: u64 = computed.iter().map(|c| c.summary.sample_steps).sum();
    let computed_paths: u64 = computed.iter().map(|c| c.summary.paths).sum();
    let mut cells = saved;
    cells.extend(computed);
    cells.sort_by_key(|c| c.cell);
    for t in rare_tables(&study, &cells) {
        let csv = dir.join(&format!("{}.csv", t.name));
        write_table(&csv, &t)?;
        crate::output::parquet::write_table(
            &csv,
            &dir.join(&format!("{}.parquet", t.name)),
            &t.columns,
        )?;
    }
    crate::output::parquet::write_rare_dictionary(&study, &dir.join("columns.json"))?;
    if files.contains(&"trajectories.mcap") {
        write_capsizes(
            &dir.join("trajectories.mcap"),
            &study,
            &first_capsizes(&cells),
        )?;
    }
    let wall = started.elapsed().as_secs_f64();
    let mut info = RunInfo::new(
        "rollcli",
        env!("CARGO_PKG_VERSION"),
        &study,
        range.start,
        range.end,
    );
    info.config_path = Some(a.study.config.display().to_string());
    info.shard = Some(ShardInfo {
        index: k,
        count: n,
        first_cell: range.start,
        end_cell: range.end,
    });
    info.capsized = cells
        .iter()
        .flat_map(|c| &c.runs)
        .map(|r| r.events.len() as u64)
        .sum();
    let steps: u64 = cells.iter().map(|c| c.summary.sample_steps).sum();
    info.sample_steps = steps as f64;
    info.resumed = resumed_cells > 0;
    info.cells_computed = range.end - range.start - resumed_cells;
    info.samples_computed = computed_paths;
    info.timed(wall, computed_steps as f64);
    info.threads = pool.current_num_threads();
    info.isa = isa.name().to_string();
    let mut records = Vec::new();
    for f in files.iter().filter(|f| **f != "run.json") {
        let (bytes, sha256) = hash_file(&dir.join(f), None)?;
        records.push(FileRecord {
            name: f.to_string(),
            bytes,
            sha256,
        });
    }
    info.outputs = records.iter().map(|f| f.name.clone()).collect();
    info.files = records;
    write_run(&dir.join("run.json"), &info)?;
    std::fs::remove_dir_all(&partial)
        .with_context(|| format!("cannot remove {}", partial.display()))?;
    drop(dir);
    Ok(())
}

/// The checkpoint's description of its sweep, `DIR/.rollcli/partial/rare.json`; each
/// finished cell is `cell-C.cbor` beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RareState {
    /// Hash of the resolved study.
    config_hash: String,
    /// The shard (index, count).
    shard: (u64, u64),
    /// Whether trajectories.mcap is written.
    trajectories: bool,
}

/// The name of a `[rare]` sweep's checkpoint description.
const STATE: &str = "rare.json";

/// The largest checkpoint file read (a cell's runs are a few kilobytes to megabytes).
const MAX_CHECKPOINT: u64 = 1 << 30;

/// Saves a finished cell into the checkpoint, atomically: a kill leaves it whole or absent.
fn save_cell(partial: &Path, cell: &SplittingCell) -> anyhow::Result<()> {
    let path = partial.join(format!("cell-{}.cbor", cell.cell));
    write_atomically(&path, |w| {
        ciborium::into_writer(cell, &mut *w)
            .map_err(|e| anyhow!("cannot write {}: {e}", path.display()))
    })
}

/// Reads the checkpoint in `partial`: it must be of this sweep (`want`), and every saved
/// cell one of the shard's, finished, with the study's runs. Returns the cells, in order,
/// or why the checkpoint cannot be used.
fn read_checkpoint(
    partial: &Path,
    want: &RareState,
    split: &SplittingSettings,
    range: std::ops::Range<u64>,
) -> Result<Vec<SplittingCell>, String> {
    let state_path = partial.join(STATE);
    let text = std::fs::File::open(&state_path)
        .and_then(|f| {
            let mut t = String::new();
            f.take(1 << 16).read_to_string(&mut t).map(|_| t)
        })
        .map_err(|e| {
            format!(
                "cannot read {} ({e}): it is not the checkpoint of a [rare] sweep",
                state_path.display()
            )
        })?;
    let got: RareState = serde_json::from_str(&text)
        .map_err(|e| format!("{} is not a checkpoint: {e}", state_path.display()))?;
    if got.config_hash != want.config_hash {
        return Err(format!(
            "it is of a different study (config hash {} there, {} here): resume with the study and --set options it was started with",
            got.config_hash, want.config_hash
        ));
    }
    if got.shard != want.shard {
        return Err(format!(
            "it is of shard {}/{}, not {}/{}: resume it with --shard {}/{}",
            got.shard.0, got.shard.1, want.shard.0, want.shard.1, got.shard.0, got.shard.1
        ));
    }
    if got.trajectories != want.trajectories {
        return Err(format!(
            "it was started {} trajectories.mcap: resume it with the same outputs (--trajectories)",
            if got.trajectories { "with" } else { "without" }
        ));
    }
    let mut cells = Vec::new();
    for c in range {
        let path = partial.join(format!("cell-{c}.cbor"));
        let file = match std::fs::File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
        };
        let cell: SplittingCell = ciborium::from_reader(file.take(MAX_CHECKPOINT))
            .map_err(|e| format!("{} is damaged: {e}", path.display()))?;
        if cell.cell != c
            || cell.summary.stop == CellStop::Cancelled
            || cell.runs.is_empty()
            || cell.runs.len() > split.runs as usize
        {
            return Err(format!(
                "{} is not a finished cell {c} of this study",
                path.display()
            ));
        }
        cells.push(cell);
    }
    Ok(cells)
}

/// Writes table `t` to `path` as CSV (shortest round-trip numbers, an empty field for
/// a missing value).
fn write_table(path: &std::path::Path, t: &RareTable) -> anyhow::Result<()> {
    write_atomically(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(t.columns.iter().map(|c| c.name.as_str()))?;
        for r in &t.rows {
            c.write_record(r.iter().map(field))?;
        }
        c.flush()?;
        Ok(())
    })
}

/// A capsizing path to record: its cell, root sample, and lineage (splitting) or inputs
/// (subset simulation), as a row of paths.csv gives them.
pub struct Capsize {
    /// The cell.
    pub cell: u64,
    /// The root sample (0 for subset simulation).
    pub sample: u64,
    /// The lineage's text (splitting).
    pub lineage: String,
    /// The standard normal inputs (subset simulation).
    pub inputs: Vec<f64>,
}

/// Each cell's first capsizing path: the first of the first run that has one (the first
/// row of the cell in paths.csv).
fn first_capsizes(cells: &[SplittingCell]) -> Vec<Capsize> {
    cells
        .iter()
        .filter_map(|c| {
            let e = c.runs.iter().find_map(|r| r.events.first())?;
            Some(Capsize {
                cell: c.cell,
                sample: u64::from(e.sample),
                lineage: e.lineage.to_text(),
                inputs: e.inputs.clone(),
            })
        })
        .collect()
}

/// Each cell's first capsizing path read back from a paths.csv (whose rows are in cell
/// order), so that `rollcli merge` records the paths a whole run records.
pub fn capsizes_from_paths(study: &Study, paths: &Path) -> anyhow::Result<Vec<Capsize>> {
    let damaged = |why: String| anyhow!("{}: {why}", paths.display());
    let mut r = csv::Reader::from_path(paths)
        .with_context(|| format!("cannot read {}", paths.display()))?;
    let header = r.headers().map_err(|e| damaged(e.to_string()))?.clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let cell_at = col("cell").ok_or_else(|| damaged("no column `cell`".into()))?;
    let (sample_at, lineage_at, inputs_at) = (col("sample"), col("lineage"), col("inputs"));
    let subset = study
        .splitting()
        .is_some_and(|s| s.method == rollcore::RareMethod::Subset);
    let mut out: Vec<Capsize> = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| damaged(e.to_string()))?;
        let field = |at: Option<usize>, name: &str| {
            at.and_then(|j| rec.get(j))
                .ok_or_else(|| damaged(format!("row {}: no `{name}`", i + 1)))
        };
        let cell: u64 = field(Some(cell_at), "cell")?
            .parse()
            .map_err(|_| damaged(format!("row {}: `cell` is not a cell index", i + 1)))?;
        match out.last().map(|c| c.cell) {
            Some(last) if last > cell => {
                return Err(damaged(format!(
                    "row {}: the cells are out of order",
                    i + 1
                )));
            }
            Some(last) if last == cell => continue,
            _ => {}
        }
        let capsize = if subset {
            let inputs = field(inputs_at, "inputs")?
                .split_whitespace()
                .map(|w| w.parse::<f64>())
                .collect::<Result<Vec<f64>, _>>()
                .map_err(|_| damaged(format!("row {}: `inputs` are not numbers", i + 1)))?;
            Capsize {
                cell,
                sample: 0,
                lineage: String::new(),
                inputs,
            }
        } else {
            Capsize {
                cell,
                sample: field(sample_at, "sample")?
                    .parse()
                    .map_err(|_| damaged(format!("row {}: `sample` is not a sample", i + 1)))?,
                lineage: field(lineage_at, "lineage")?.to_owned(),
                inputs: Vec::new(),
            }
        };
        out.push(capsize);
    }
    Ok(out)
}

/// Replays each capsizing path of `capsizes` ([`rollcore::replay_path`], as `rollcli
/// simulate` does) and records them, one per cell, into the MCAP file `path`.
pub fn write_capsizes(path: &Path, study: &Study, capsizes: &[Capsize]) -> anyhow::Result<()> {
    let every = study.spec().output.record_every;
    let subset = study
        .splitting()
        .is_some_and(|s| s.method == rollcore::RareMethod::Subset);
    let mut recorded = Vec::new();
    for c in capsizes {
        let choice = if subset {
            PathChoice::Inputs(&c.inputs)
        } else {
            PathChoice::Lineage {
                sample: c.sample,
                lineage: &c.lineage,
            }
        };
        let replayed = replay_path(study, c.cell, choice, every).map_err(|e| {
            anyhow!(
                "cell {}: its capsizing path (sample {}) does not replay: {e:?}",
                c.cell,
                c.sample
            )
        })?;
        recorded.push((
            c.cell,
            c.sample,
            study.gain_sets()[study.cell(c.cell).gains].name.clone(),
            cell_axis_values(study, c.cell),
            replayed.metrics,
            replayed.trajectory,
        ));
    }
    let runs: Vec<RecordedRun<'_>> = recorded
        .iter()
        .map(
            |(cell, sample, gains, point, metrics, trajectory)| RecordedRun {
                cell: *cell,
                sample: *sample,
                gains,
                axis_values: point,
                metrics,
                trajectory,
            },
        )
        .collect();
    write_mcap(path, &runs)
}
