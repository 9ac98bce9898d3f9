//! `rollcli sweep`: a study's cells × samples in parallel, with shards, checkpoints and
//! resume, in three steps: [`plan`] (everything checked before any work), [`compute`]
//! (the cells, their rows appended to checkpointed tables in `.partial/`) and
//! [`finish`] (the tables moved into place, the MCAP, run.json).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use rollcore::{
    CellResult, DEFAULT_SAMPLES_IN_FLIGHT, Isa, RunInfo, ShardInfo, Study, SweepOptions, SweepStop,
    run_cells_prepared,
};

use crate::checkpoint::{self, State, Table};
use crate::cli::SweepArgs;
use crate::config;
use crate::failure::Failure;
use crate::output::csv::{format_rows, read_totals, samples_header, summary_header};
use crate::output::json::write_run;
use crate::output::mcap::write_worst;
use crate::progress;

/// The cells of shard `k` of `n` (0-based): a contiguous block, the blocks in order.
pub fn shard_cells(total: u64, k: u64, n: u64) -> std::ops::Range<u64> {
    let at = |i: u64| ((u128::from(total) * u128::from(i)) / u128::from(n)) as u64;
    at(k)..at(k + 1)
}

/// The output directory when `-o` is not given: `runs/` and the study file's name
/// without extension, in the current directory (one folder for every run's outputs,
/// which a repository can ignore as a whole).
fn default_output(config: &Path) -> PathBuf {
    Path::new("runs").join(config.file_stem().unwrap_or_else(|| "sweep".as_ref()))
}

/// A sweep, checked and ready to run.
struct Plan {
    args: SweepArgs,
    study: Study,
    out: PathBuf,
    want_samples: bool,
    want_mcap: bool,
    shard: (u64, u64),
    cells: std::ops::Range<u64>,
    /// Where the tables stand: fresh, or the checkpoint being resumed.
    state: State,
    resumed: bool,
}

/// Runs `rollcli sweep`.
pub fn run(a: SweepArgs) -> Result<(), Failure> {
    let plan = plan(a)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.args.threads.map_or(0, usize::from))
        .build()
        .context("cannot start the worker threads")?;
    let computed = compute(&plan, &pool)?;
    finish(&plan, &pool, computed)
}

/// Loads and checks the study, the output directory and any checkpoint there, before
/// any work starts.
fn plan(a: SweepArgs) -> Result<Plan, Failure> {
    // --samples and --trajectories are output.samples and output.trajectories.
    let study = config::load_with(&a.study.config, &a.study.set, |spec| {
        spec.output.samples |= a.samples;
        spec.output.trajectories |= a.trajectories;
    })?;
    let out = a
        .output
        .clone()
        .unwrap_or_else(|| default_output(&a.study.config));
    let want_samples = study.spec().output.samples;
    let want_mcap = study.spec().output.trajectories;
    let shard = a.shard.unwrap_or((0, 1));
    let cells = shard_cells(study.n_cells(), shard.0, shard.1);
    if out.exists() && !out.is_dir() {
        return Err(Failure::input(format!(
            "the output path {} is a file, not a directory",
            out.display()
        )));
    }
    config::check_memory(&a.study.config, &study, want_mcap)?;
    let hash = study.config_hash();
    let fresh = State {
        config_hash: hash.clone(),
        shard,
        samples: want_samples,
        next_cell: cells.start,
        summary_bytes: 0,
        samples_bytes: 0,
    };
    let previous = checkpoint::read(&out)?;
    let resumed = a.resume && previous.is_some();
    let state = match previous {
        Some(p) if a.resume => {
            if p.config_hash != hash {
                return Err(Failure::input(format!(
                    "{} holds an interrupted sweep of a different study (config hash {} here, {} there); \
                     resume it with the study it was started with, or pass --force to start over",
                    out.display(),
                    hash,
                    p.config_hash
                )));
            }
            if (p.shard, p.samples) != (fresh.shard, fresh.samples) {
                return Err(Failure::input(format!(
                    "{} holds an interrupted sweep of shard {}/{} (samples.csv: {}); resume it with the same --shard and outputs",
                    out.display(),
                    p.shard.0,
                    p.shard.1,
                    p.samples
                )));
            }
            p
        }
        Some(_) if !a.force => {
            return Err(Failure::input(format!(
                "{} holds an interrupted sweep; pass --resume to finish it or --force to start over",
                out.display()
            )));
        }
        _ => {
            if !a.force && out.join("run.json").exists() {
                return Err(Failure::input(format!(
                    "{} already holds a finished sweep (run.json); pass --force to replace it or -o to choose another directory",
                    out.display()
                )));
            }
            fresh
        }
    };
    Ok(Plan {
        args: a,
        study,
        out,
        want_samples,
        want_mcap,
        shard,
        cells,
        state,
        resumed,
    })
}

/// A positive number from the environment (for the tests of checkpoints and resume).
fn env_number<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok()?.parse().ok()
}

/// What the computation did, for run.json.
struct Computed {
    wall_seconds: f64,
    sample_steps: f64,
    isa: Isa,
}

/// Computes the cells not yet in the tables, appending their rows to `.partial/` and
/// checkpointing about once a second; on Ctrl-C saves a final checkpoint and says how to
/// resume.
fn compute(plan: &Plan, pool: &rayon::ThreadPool) -> Result<Computed, Failure> {
    let (study, out, cells) = (&plan.study, &plan.out, &plan.cells);
    let partial = checkpoint::partial_dir(out);
    std::fs::create_dir_all(&partial)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;

    let cancel = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&cancel);
    // A second handler cannot be installed (e.g. in tests); the sweep then simply runs.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));

    let mut state = plan.state.clone();
    // Killed while the finished tables were being moved to their final names: move them
    // back and finish again (they are complete, so the final files were too).
    if state.next_cell >= cells.end {
        for (name, wanted) in [("summary.csv", true), ("samples.csv", plan.want_samples)] {
            let (part, done) = (partial.join(name), out.join(name));
            if wanted && !part.exists() && done.exists() {
                rename(&done, &part)?;
            }
        }
    }
    let mut summary = Table::open(
        partial.join("summary.csv"),
        state.summary_bytes,
        &summary_header(study),
    )?;
    let mut samples = if plan.want_samples {
        Some(Table::open(
            partial.join("samples.csv"),
            state.samples_bytes,
            &samples_header(study),
        )?)
    } else {
        None
    };
    let todo = state.next_cell..cells.end;
    let todo_steps = (todo.end - todo.start) as f64
        * study.samples_per_cell() as f64
        * study.simulated_steps_per_sample() as f64;
    let bar = progress::bar(todo_steps.min(u64::MAX as f64) as u64, plan.args.quiet);
    let isa = plan.args.isa.unwrap_or_else(Isa::detect);
    let progress = |s: u64| bar.inc(s);
    let opts = SweepOptions {
        // Samples held at once (ROLLCLI_SAMPLES_IN_FLIGHT overrides it, for tests).
        samples_in_flight: env_number("ROLLCLI_SAMPLES_IN_FLIGHT")
            .filter(|&n: &usize| n > 0)
            .unwrap_or(DEFAULT_SAMPLES_IN_FLIGHT),
        cancel: Some(&cancel),
        progress: &progress,
        isa,
    };
    // Seconds between checkpoints (ROLLCLI_CHECKPOINT_SECONDS overrides it for tests).
    let every = env_number("ROLLCLI_CHECKPOINT_SECONDS")
        .filter(|s: &f64| s.is_finite() && *s >= 0.0)
        .map_or(Duration::from_secs(1), Duration::from_secs_f64);
    let save = |state: &mut State,
                next: u64,
                summary: &mut Table,
                samples: &mut Option<Table>|
     -> anyhow::Result<()> {
        state.summary_bytes = summary.sync()?;
        if let Some(s) = samples.as_mut() {
            state.samples_bytes = s.sync()?;
        }
        state.next_cell = next;
        checkpoint::write(out, state)
    };
    let started = Instant::now();
    let mut last_checkpoint = Instant::now();
    let result = pool.install(|| {
        let prepare = |r: &CellResult| format_rows(study, r, plan.want_samples);
        run_cells_prepared(
            study,
            todo.clone(),
            opts,
            prepare,
            |r, rows| -> anyhow::Result<()> {
                let rows = rows.map_err(|e| anyhow!("cannot format cell {}: {e}", r.index))?;
                summary.append(&rows.summary)?;
                if let Some(s) = samples.as_mut() {
                    s.append(&rows.samples)?;
                }
                if last_checkpoint.elapsed() >= every {
                    save(&mut state, r.index + 1, &mut summary, &mut samples)?;
                    last_checkpoint = Instant::now();
                }
                Ok(())
            },
        )
    });
    let wall_seconds = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    match result {
        Ok(()) => save(&mut state, cells.end, &mut summary, &mut samples)?,
        Err(SweepStop::Cancelled { next_cell }) => {
            save(&mut state, next_cell, &mut summary, &mut samples)?;
            eprintln!(
                "interrupted after cell {} of {}; the finished cells are kept. Resume with:\n  rollcli sweep {} -o {} --resume{}",
                next_cell,
                cells.end,
                plan.args.study.config.display(),
                out.display(),
                plan.args
                    .shard
                    .map(|(k, n)| format!(" --shard {k}/{n}"))
                    .unwrap_or_default()
            );
            return Err(Failure::Interrupted);
        }
        Err(SweepStop::Sink(e)) => return Err(Failure::Runtime(e)),
    }
    Ok(Computed {
        wall_seconds,
        sample_steps: todo_steps,
        isa,
    })
}

/// Moves the complete tables to their final names, writes the MCAP and run.json, and
/// removes the checkpoint.
fn finish(plan: &Plan, pool: &rayon::ThreadPool, computed: Computed) -> Result<(), Failure> {
    let (study, out) = (&plan.study, &plan.out);
    let partial = checkpoint::partial_dir(out);
    let mut outputs = vec!["summary.csv".to_string()];
    rename(&partial.join("summary.csv"), &out.join("summary.csv"))?;
    if plan.want_samples {
        rename(&partial.join("samples.csv"), &out.join("samples.csv"))?;
        outputs.push("samples.csv".into());
    }
    // The same tables typed (Parquet) and the column dictionary.
    outputs.extend(crate::output::parquet::write_typed(
        study,
        out,
        plan.want_samples,
    )?);
    let totals = read_totals(&out.join("summary.csv"))?;
    if plan.want_mcap {
        write_worst(study, &out.join("trajectories.mcap"), &totals.worst, pool)?;
        outputs.push("trajectories.mcap".into());
    }
    let (k, n) = plan.shard;
    let mut info = RunInfo::new(
        "rollcli",
        env!("CARGO_PKG_VERSION"),
        study,
        plan.cells.start,
        plan.cells.end,
    );
    info.config_path = Some(plan.args.study.config.display().to_string());
    info.shard = Some(ShardInfo {
        index: k,
        count: n,
        first_cell: plan.cells.start,
        end_cell: plan.cells.end,
    });
    info.resumed = plan.resumed;
    info.capsized = totals.capsized;
    info.diverged = totals.diverged;
    info.timed(computed.wall_seconds, computed.sample_steps);
    info.threads = pool.current_num_threads();
    info.isa = computed.isa.name().to_string();
    info.outputs = outputs;
    write_run(&out.join("run.json"), &info)?;
    std::fs::remove_dir_all(&partial)
        .with_context(|| format!("cannot remove {}", partial.display()))?;
    if !plan.args.quiet {
        eprintln!(
            "{} cells x {} samples x {} steps in {:.2} s ({:.3e} sample-steps/s on {} threads, {}); {} capsized; wrote {}",
            plan.cells.end - plan.state.next_cell,
            study.samples_per_cell(),
            study.run_steps(),
            computed.wall_seconds,
            info.sample_steps_per_second,
            info.threads,
            info.isa,
            totals.capsized,
            out.display()
        );
    }
    Ok(())
}

fn rename(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::rename(from, to)
        .with_context(|| format!("cannot move {} to {}", from.display(), to.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_cells_in_order() {
        for total in [0u64, 1, 7, 100, 1_000_003] {
            for n in [1u64, 2, 3, 8, 13] {
                let mut next = 0;
                for k in 0..n {
                    let r = shard_cells(total, k, n);
                    assert_eq!(r.start, next);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }
}
