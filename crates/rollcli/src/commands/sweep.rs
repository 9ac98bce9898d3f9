//! `rollcli sweep`: a study's cells × samples in parallel, with shards, checkpoints and
//! resume, in four steps: [`plan`] (the study and what can be known of the outputs,
//! checked before anything is written), [`start`] (the output directory taken under its
//! lock: a fresh run, a checkpoint to resume, or a finished run), [`compute`] (the
//! cells, their rows appended to checkpointed tables) and [`finish`] (the tables moved
//! into place, the MCAP, run.json last).

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use rollcore::{
    CellResult, DEFAULT_SAMPLES_IN_FLIGHT, Delivery, FileRecord, Isa, OpenCell, RunInfo,
    SampleMetrics, SamplingRule, ShardInfo, Study, SweepOptions, SweepStop, run_cells_checkpointed,
};

use crate::checkpoint::{self, Damaged, Spill, State, Table};
use crate::cli::SweepArgs;
use crate::config;
use crate::failure::Failure;
use crate::outdir::{self, Kind, OutDir, hash_file, some_names};
use crate::output::csv::{format_rows, read_totals, samples_header, summary_header};
use crate::output::json::write_run;
use crate::output::mcap::write_worst;
use crate::preflight;
use crate::progress;
use crate::shell::quote;
use crate::signals::{Interrupted, Signals};

/// Seconds of work per piece: the sink sees progress (and may checkpoint) at least this
/// often, and the tail of a piece where threads wait costs a small fraction of it.
const PIECE_SECONDS: f64 = 0.5;

/// The cells of shard `k` of `n` (0-based): a contiguous block, the blocks in order.
pub fn shard_cells(total: u64, k: u64, n: u64) -> std::ops::Range<u64> {
    let at = |i: u64| ((u128::from(total) * u128::from(i)) / u128::from(n)) as u64;
    at(k)..at(k + 1)
}

/// The output directory when `-o` is not given: `runs/` and the study file's name
/// without extension, in the current directory (one folder for every run's outputs,
/// which a repository can ignore as a whole).
pub fn default_output(config: &Path) -> PathBuf {
    Path::new("runs").join(config.file_stem().unwrap_or_else(|| "sweep".as_ref()))
}

/// The output directory of `-o`, or the default one; refuses a default that is the
/// study file itself (a study file without an extension).
pub fn output_dir(config: &Path, output: Option<&PathBuf>) -> Result<PathBuf, Failure> {
    if let Some(o) = output {
        return Ok(o.clone());
    }
    let out = default_output(config);
    if out.is_file() {
        return Err(Failure::input(format!(
            "the default output directory {} (runs/ and the study file's name without extension) is an existing file; choose one with -o DIR",
            out.display()
        )));
    }
    Ok(out)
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
}

/// Runs `rollcli sweep`.
pub fn run(a: SweepArgs) -> Result<(), Failure> {
    let signals = Signals::install().context("cannot install the signal handlers")?;
    let plan = plan(a)?;
    if let Some(split) = plan.study.splitting() {
        return crate::commands::rare::run(plan.args, plan.study, split, &signals);
    }
    let mut dir = OutDir::lock(&plan.out)?;
    let Some((state, open)) = start(&plan, &mut dir)? else {
        return Ok(());
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.args.threads.map_or(0, usize::from))
        .build()
        .context("cannot start the worker threads")?;
    let computed = compute(&plan, &pool, &signals, state, open)?;
    finish(&plan, &pool, &signals, computed)?;
    drop(dir);
    Ok(())
}

/// Loads and checks the study and what can be known of the outputs, writing nothing.
fn plan(a: SweepArgs) -> Result<Plan, Failure> {
    // --samples and --trajectories are output.samples and output.trajectories.
    let study = config::load_with(&a.study.config, &a.study.set, |spec| {
        spec.output.samples |= a.samples;
        spec.output.trajectories |= a.trajectories;
    })?;
    let out = output_dir(&a.study.config, a.output.as_ref())?;
    let want_samples = study.spec().output.samples;
    let want_mcap = study.spec().output.trajectories;
    let shard = a.shard.unwrap_or((0, 1));
    let cells = shard_cells(study.n_cells(), shard.0, shard.1);
    outdir::survey(&out)?;
    config::check_memory(&a.study.config, &study, want_mcap)?;
    preflight::check_mcap(&a.study.config, &study, want_mcap)?;
    preflight::check_writable(&out)?;
    if !checkpoint::partial_dir(&out).exists() {
        // A fresh run writes every output (a resume's are checked in `start`).
        let size = preflight::estimate(
            &study,
            cells.end - cells.start,
            want_samples,
            want_mcap.then_some(cells.end - cells.start),
        );
        preflight::check_space(&out, &size)?;
    }
    Ok(Plan {
        args: a,
        study,
        out,
        want_samples,
        want_mcap,
        shard,
        cells,
    })
}

/// The files this run writes.
fn run_files(plan: &Plan) -> Vec<&'static str> {
    let mut f = vec!["summary.csv"];
    if plan.want_samples {
        f.push("samples.csv");
    }
    f.push("summary.parquet");
    if plan.want_samples {
        f.push("samples.parquet");
    }
    f.push("columns.json");
    if plan.want_mcap {
        f.push("trajectories.mcap");
    }
    f.push("run.json");
    f
}

/// The options of sweep `a` into `out` that shape its output, as `rollcli sweep`
/// arguments.
fn shaping_args(a: &SweepArgs, out: &Path) -> Vec<String> {
    let mut v = vec![
        "rollcli".to_string(),
        "sweep".into(),
        a.study.config.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ];
    for s in &a.study.set {
        v.push("--set".into());
        v.push(s.clone());
    }
    if a.samples {
        v.push("--samples".into());
    }
    if a.trajectories {
        v.push("--trajectories".into());
    }
    if let Some((k, n)) = a.shard {
        v.push("--shard".into());
        v.push(format!("{k}/{n}"));
    }
    v
}

/// The command that resumes sweep `a` into `out` (a plain or a `[rare]` one), ready to
/// paste into a shell.
pub fn resume_command(a: &SweepArgs, out: &Path) -> String {
    let mut v: Vec<String> = shaping_args(a, out).iter().map(|a| quote(a)).collect();
    v.push("--resume".into());
    v.join(" ")
}

/// Takes the output directory: decides between a fresh run, the checkpoint to resume
/// and a finished run (None: nothing to do), and clears what `--force` replaces.
fn start(plan: &Plan, dir: &mut OutDir) -> Result<Option<(State, Option<OpenCell>)>, Failure> {
    let (a, out, study) = (&plan.args, &plan.out, &plan.study);
    let survey = outdir::survey(out)?;
    let hash = study.config_hash();
    let previous = checkpoint::read(out);
    let finished = dir.owns("run.json").is_some() && out.join("run.json").is_file();
    let damaged = |e: &anyhow::Error| e.downcast_ref::<Damaged>().map(|d| d.0.clone());
    let fresh = State {
        config_hash: hash.clone(),
        shard: plan.shard,
        samples: plan.want_samples,
        trajectories: plan.want_mcap,
        next_cell: plan.cells.start,
        summary_bytes: 0,
        summary_sha256: checkpoint::empty_sha256(),
        samples_bytes: 0,
        samples_sha256: checkpoint::empty_sha256(),
        open: None,
    };
    let mut resumed: Option<(State, Option<OpenCell>)> = None;
    if a.force {
        // Start over: the checkpoint (even a damaged one) and every file rollcli wrote
        // here go; files it did not write stay.
        let partial = checkpoint::partial_dir(out);
        if partial.exists() {
            std::fs::remove_dir_all(&partial)
                .with_context(|| format!("cannot remove {}", partial.display()))?;
        }
        // run.json first: a kill in between leaves no run.json beside other files.
        dir.remove("run.json")?;
        for f in dir.files(None) {
            dir.remove(&f)?;
        }
    } else {
        match previous {
            Err(e) => {
                let why = damaged(&e).ok_or(Failure::Runtime(e))?;
                return Err(Failure::input(format!(
                    "{} holds a checkpoint that cannot be resumed: {why}; pass --force to start over",
                    out.display()
                )));
            }
            Ok(Some(p)) if a.resume => resumed = Some(check_resumable(plan, p)?),
            Ok(Some(_)) => {
                return Err(Failure::input(format!(
                    "{} holds an interrupted sweep; pass --resume to finish it or --force to start over",
                    out.display()
                )));
            }
            Ok(None) if finished => {
                if a.resume {
                    return already_complete(plan, &hash).map(|()| None);
                }
                return Err(Failure::input(format!(
                    "{} already holds a finished sweep (run.json); pass --force to replace it or -o to choose another directory",
                    out.display()
                )));
            }
            Ok(None) => {
                if let Some(f) = dir.files(None).iter().find(|f| out.join(f).exists()) {
                    return Err(Failure::input(format!(
                        "{} holds {} of an earlier rollcli run, without its run.json; pass --force to replace the run",
                        out.display(),
                        out.join(f).display()
                    )));
                }
                if !survey.foreign.is_empty() {
                    return Err(Failure::input(format!(
                        "{} holds files that rollcli did not write ({}); rollcli writes into an empty directory or its own: pass --force to write beside them (they are kept), or choose another -o",
                        out.display(),
                        some_names(&survey.foreign, 5)
                    )));
                }
            }
        }
    }
    for f in run_files(plan) {
        dir.claim(f, Kind::Run)?;
    }
    let (state, open) = resumed.unwrap_or((fresh, None));
    // The outputs of the cells still to compute must fit.
    let todo = plan.cells.end - state.next_cell.min(plan.cells.end);
    let size = preflight::estimate(
        study,
        todo,
        plan.want_samples,
        plan.want_mcap.then_some(plan.cells.end - plan.cells.start),
    );
    if let Some(w) = preflight::check_space(out, &size)?
        && !a.quiet
    {
        eprintln!("warning: {w}");
    }
    Ok(Some((state, open)))
}

/// Checks that checkpoint `p` is of this sweep, and reads its unfinished cell.
fn check_resumable(plan: &Plan, p: State) -> Result<(State, Option<OpenCell>), Failure> {
    let out = &plan.out;
    let hash = plan.study.config_hash();
    if p.config_hash != hash {
        return Err(Failure::input(format!(
            "{} holds an interrupted sweep of a different study (config hash {} here, {} there); \
             resume it with the study and --set options it was started with, or pass --force to start over",
            out.display(),
            hash,
            p.config_hash
        )));
    }
    let word = |b: bool| if b { "with" } else { "without" };
    if p.shard != plan.shard {
        return Err(Failure::input(format!(
            "{} holds an interrupted sweep of shard {}/{}, not {}/{}; resume it with --shard {}/{}",
            out.display(),
            p.shard.0,
            p.shard.1,
            plan.shard.0,
            plan.shard.1,
            p.shard.0,
            p.shard.1
        )));
    }
    if (p.samples, p.trajectories) != (plan.want_samples, plan.want_mcap) {
        return Err(Failure::input(format!(
            "{} holds an interrupted sweep {} samples.csv and {} trajectories.mcap; resume it with the same outputs (--samples, --trajectories)",
            out.display(),
            word(p.samples),
            word(p.trajectories)
        )));
    }
    let damaged = |why: String| {
        Failure::input(format!(
            "{} holds a checkpoint that cannot be resumed: {why}; pass --force to start over",
            out.display()
        ))
    };
    if !(plan.cells.start..=plan.cells.end).contains(&p.next_cell) {
        return Err(damaged(format!(
            "its next cell {} is outside the shard's cells {}..{}",
            p.next_cell, plan.cells.start, plan.cells.end
        )));
    }
    let open = match &p.open {
        None => None,
        Some(o) => {
            if o.cell != p.next_cell || o.samples >= plan.study.samples_per_cell() {
                return Err(damaged(format!(
                    "its unfinished cell {} with {} samples does not follow cell {}",
                    o.cell, o.samples, p.next_cell
                )));
            }
            Some(checkpoint::read_open(out, o).map_err(|e| damaged(format!("{e:#}")))?)
        }
    };
    Ok((p, open))
}

/// `--resume` of a finished sweep: a success when it is this sweep and its files are
/// those run.json describes.
fn already_complete(plan: &Plan, hash: &str) -> Result<(), Failure> {
    let out = &plan.out;
    let mut wanted: Vec<&str> = run_files(plan);
    wanted.retain(|f| *f != "run.json");
    outdir::check_finished_run(out, hash, plan.shard, &wanted)?;
    if !plan.args.quiet {
        eprintln!(
            "{} already holds this sweep, complete ({} cells); nothing to do",
            out.display(),
            plan.cells.end - plan.cells.start
        );
    }
    Ok(())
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
    /// First cell this process computed.
    resumed_at: u64,
    /// Whether a checkpoint's cells or samples were taken over.
    resumed: bool,
    /// Samples this process simulated (a sequential study's rounds included).
    samples_computed: u64,
    /// (length, SHA-256) of summary.csv and samples.csv.
    summary: (u64, String),
    samples: Option<(u64, String)>,
}

/// A pause for the tests of signals (`ROLLCLI_TEST_PAUSE=checkpoint` or `finish`):
/// after the first checkpoint, or before the MCAP is written, the sweep waits until a
/// signal arrives, or the file named by `ROLLCLI_TEST_PAUSE_UNTIL` exists (at most a
/// minute), so that a test can act at that moment without guessing how long the work
/// takes.
fn test_pause(at: &str, stop: &std::sync::atomic::AtomicBool) {
    if std::env::var("ROLLCLI_TEST_PAUSE").is_ok_and(|v| v == at) {
        let until = Instant::now() + Duration::from_secs(60);
        let go = std::env::var_os("ROLLCLI_TEST_PAUSE_UNTIL").map(PathBuf::from);
        while !stop.load(std::sync::atomic::Ordering::Relaxed)
            && Instant::now() < until
            && !go.as_ref().is_some_and(|g| g.exists())
        {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Where the checkpoint stands while cells are delivered.
struct Checkpointer<'a> {
    out: &'a Path,
    stop: &'a std::sync::atomic::AtomicBool,
    paused: bool,
    state: State,
    summary: Table,
    samples: Option<Table>,
    spill: Spill,
}

impl Checkpointer<'_> {
    /// Syncs the tables (and the unfinished cell's samples) and records them.
    fn save(&mut self, next: u64, open: Option<(u64, &[SampleMetrics])>) -> anyhow::Result<()> {
        (self.state.summary_bytes, self.state.summary_sha256) = self.summary.sync()?;
        if let Some(s) = self.samples.as_mut() {
            (self.state.samples_bytes, self.state.samples_sha256) = s.sync()?;
        }
        self.state.open = match open {
            Some((cell, m)) if cell == next && !m.is_empty() => Some(self.spill.save(cell, m)?),
            _ => None,
        };
        self.state.next_cell = next;
        checkpoint::write(self.out, &self.state)?;
        if !self.paused {
            self.paused = true;
            test_pause("checkpoint", self.stop);
        }
        Ok(())
    }
}

/// Computes the cells not yet in the tables, appending their rows to the checkpoint's
/// tables and checkpointing about once a second; on a signal saves a final checkpoint
/// and says how to resume.
fn compute(
    plan: &Plan,
    pool: &rayon::ThreadPool,
    signals: &Signals,
    state: State,
    open: Option<OpenCell>,
) -> Result<Computed, Failure> {
    let (study, out, cells) = (&plan.study, &plan.out, &plan.cells);
    let partial = checkpoint::partial_dir(out);
    std::fs::create_dir_all(&partial)
        .with_context(|| format!("cannot create {}", partial.display()))?;
    // Killed while the finished tables were being moved to their final names: move them
    // back and finish again (they are checked against the checkpoint as they open).
    if state.next_cell >= cells.end {
        for (name, wanted) in [("summary.csv", true), ("samples.csv", plan.want_samples)] {
            let (part, done) = (partial.join(name), out.join(name));
            if wanted && !part.exists() && done.exists() {
                rename(&done, &part)?;
            }
        }
    }
    let damaged = |e: anyhow::Error| match e.downcast::<Damaged>() {
        Ok(d) => Failure::input(format!(
            "{} holds a checkpoint that cannot be resumed: {}; pass --force to start over",
            out.display(),
            d.0
        )),
        Err(e) => Failure::Runtime(e),
    };
    let summary = Table::open(
        partial.join("summary.csv"),
        state.summary_bytes,
        &state.summary_sha256,
        &summary_header(study),
    )
    .map_err(damaged)?;
    let samples = if plan.want_samples {
        Some(
            Table::open(
                partial.join("samples.csv"),
                state.samples_bytes,
                &state.samples_sha256,
                &samples_header(study),
            )
            .map_err(damaged)?,
        )
    } else {
        None
    };
    let spill = Spill::open(out, state.open.as_ref()).map_err(damaged)?;
    let resumed_at = state.next_cell;
    let done_before = open.as_ref().map_or(0, |o| o.metrics.len() as u64);
    let mut ck = Checkpointer {
        out,
        stop: signals.flag(),
        paused: false,
        state,
        summary,
        samples,
        spill,
    };
    let todo = resumed_at..cells.end;
    let samples_computed = (todo.end - todo.start) * study.samples_per_cell() - done_before;
    let todo_steps = samples_computed as f64 * study.simulated_steps_per_sample() as f64;
    let bar = progress::bar(todo_steps.min(u64::MAX as f64) as u64, plan.args.quiet);
    let isa = plan.args.isa.unwrap_or_else(Isa::detect);
    // The sample-steps actually simulated: a sequential study stops cells early, and
    // its rounds may compute blocks past a cell's stop.
    let simulated = std::sync::atomic::AtomicU64::new(0);
    let progress = |s: u64| {
        bar.inc(s);
        simulated.fetch_add(s, Ordering::Relaxed);
    };
    let opts = SweepOptions {
        // Samples held at once (ROLLCLI_SAMPLES_IN_FLIGHT overrides it, for tests).
        samples_in_flight: env_number("ROLLCLI_SAMPLES_IN_FLIGHT")
            .filter(|&n: &usize| n > 0)
            .unwrap_or(DEFAULT_SAMPLES_IN_FLIGHT),
        cancel: Some(signals.flag()),
        progress: &progress,
        isa,
    };
    // Seconds between checkpoints (ROLLCLI_CHECKPOINT_SECONDS overrides it for tests).
    let every = env_number("ROLLCLI_CHECKPOINT_SECONDS")
        .filter(|s: &f64| s.is_finite() && *s >= 0.0)
        .map_or(Duration::from_secs(1), Duration::from_secs_f64);
    let started = Instant::now();
    let mut last_checkpoint = Instant::now();
    let result = pool.install(|| {
        let prepare = |r: &CellResult| format_rows(study, r, plan.want_samples);
        run_cells_checkpointed(
            study,
            todo.clone(),
            opts,
            open,
            PIECE_SECONDS,
            prepare,
            |d| -> anyhow::Result<()> {
                match d {
                    Delivery::Cell(r, rows) => {
                        let rows =
                            rows.map_err(|e| anyhow!("cannot format cell {}: {e}", r.index))?;
                        ck.summary.append(&rows.summary)?;
                        if let Some(s) = ck.samples.as_mut() {
                            s.append(&rows.samples)?;
                        }
                        if last_checkpoint.elapsed() >= every {
                            ck.save(r.index + 1, None)?;
                            last_checkpoint = Instant::now();
                        }
                    }
                    Delivery::Open { index, metrics } => {
                        if last_checkpoint.elapsed() >= every {
                            ck.save(index, Some((index, metrics)))?;
                            last_checkpoint = Instant::now();
                        }
                    }
                }
                Ok(())
            },
        )
    });
    let wall_seconds = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    match result {
        Ok(()) => ck.save(cells.end, None)?,
        Err(SweepStop::Cancelled { next_cell, open }) => {
            ck.save(
                next_cell,
                open.as_ref().map(|o| (o.index, o.metrics.as_slice())),
            )?;
            return Err(interrupted(
                plan,
                signals,
                &format!("after cell {next_cell} of {}", cells.end),
            ));
        }
        Err(SweepStop::Sink(e)) => return Err(Failure::Runtime(e)),
    }
    let sample_steps = simulated.load(Ordering::Relaxed);
    Ok(Computed {
        wall_seconds,
        sample_steps: sample_steps as f64,
        isa,
        resumed_at,
        resumed: resumed_at > cells.start || done_before > 0,
        // A sequential study's cells stop early: what it ran, not its budget.
        samples_computed: if is_sequential(study) {
            sample_steps / study.simulated_steps_per_sample().max(1)
        } else {
            samples_computed
        },
        summary: ck.summary.sync()?,
        samples: ck.samples.as_mut().map(Table::sync).transpose()?,
    })
}

/// Says how to resume, for the exit code of the signal.
fn interrupted(plan: &Plan, signals: &Signals, when: &str) -> Failure {
    let sig = signals.signal();
    eprintln!(
        "stopped by {} {when}; the finished work is kept. Resume with:\n  {}",
        crate::signals::name(sig),
        resume_command(&plan.args, &plan.out)
    );
    Failure::Interrupted(sig)
}

/// Moves the complete tables to their final names, writes the MCAP and run.json (last,
/// with every file's size and hash), and removes the checkpoint; a signal stops it
/// between steps, the checkpoint kept.
fn finish(
    plan: &Plan,
    pool: &rayon::ThreadPool,
    signals: &Signals,
    computed: Computed,
) -> Result<(), Failure> {
    let (study, out) = (&plan.study, &plan.out);
    let stop = |step: &str| -> Result<(), Failure> {
        if signals.raised() {
            Err(interrupted(plan, signals, &format!("while {step}")))
        } else {
            Ok(())
        }
    };
    let interrupt_or = |e: anyhow::Error, step: &str| {
        if e.downcast_ref::<Interrupted>().is_some() || signals.raised() {
            interrupted(plan, signals, &format!("while {step}"))
        } else {
            Failure::Runtime(e)
        }
    };
    stop("finishing")?;
    let partial = checkpoint::partial_dir(out);
    let record = |name: &str, (bytes, sha256): (u64, String)| FileRecord {
        name: name.to_string(),
        bytes,
        sha256,
    };
    let mut files = vec![record("summary.csv", computed.summary.clone())];
    rename(&partial.join("summary.csv"), &out.join("summary.csv"))?;
    if let Some(s) = &computed.samples {
        rename(&partial.join("samples.csv"), &out.join("samples.csv"))?;
        files.push(record("samples.csv", s.clone()));
    }
    let totals = read_totals(&out.join("summary.csv"))?;
    test_pause("finish", signals.flag());
    stop("finishing")?;
    // The same tables typed (Parquet) and the column dictionary.
    for name in crate::output::parquet::write_typed(study, out, plan.want_samples)? {
        let h = hash_file(&out.join(&name), Some(signals.flag()))
            .map_err(|e| interrupt_or(e, &format!("hashing {name}")))?;
        files.push(record(&name, h));
    }
    stop("finishing")?;
    if plan.want_mcap {
        let path = out.join("trajectories.mcap");
        write_worst(study, &path, &totals.worst, pool, Some(signals.flag()))
            .map_err(|e| interrupt_or(e, "writing trajectories.mcap"))?;
        let h = hash_file(&path, Some(signals.flag()))
            .map_err(|e| interrupt_or(e, "hashing trajectories.mcap"))?;
        files.push(record("trajectories.mcap", h));
    }
    stop("finishing")?;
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
    info.resumed = computed.resumed;
    info.cells_computed = plan.cells.end - computed.resumed_at;
    info.samples_computed = computed.samples_computed;
    info.capsized = totals.capsized;
    info.diverged = totals.diverged;
    info.timed(computed.wall_seconds, computed.sample_steps);
    info.threads = pool.current_num_threads();
    info.isa = computed.isa.name().to_string();
    info.outputs = files.iter().map(|f| f.name.clone()).collect();
    info.files = files;
    write_run(&out.join("run.json"), &info)?;
    std::fs::remove_dir_all(&partial)
        .with_context(|| format!("cannot remove {}", partial.display()))?;
    if !plan.args.quiet {
        let resumed = if info.resumed {
            let whole = plan.cells.end - plan.cells.start;
            let from_checkpoint = computed.resumed_at - plan.cells.start;
            if is_sequential(study) {
                // Its cells' lengths are the rule's: only whole cells are checkpointed.
                format!(" (resumed: {from_checkpoint} of {whole} cells came from the checkpoint)")
            } else {
                let left = whole * study.samples_per_cell() - computed.samples_computed;
                format!(
                    " (resumed: {from_checkpoint} of {whole} cells, {left} samples, came from the checkpoint)"
                )
            }
        } else {
            String::new()
        };
        eprintln!(
            "{} cells x {}{} samples x {} steps in {:.2} s ({:.3e} sample-steps/s on {} threads, {}){resumed}; {} capsized; wrote {}",
            info.cells_computed,
            if is_sequential(study) { "up to " } else { "" },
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

/// Whether `study`'s cells stop by a sequential rule (their lengths are known only then).
fn is_sequential(study: &Study) -> bool {
    SamplingRule::of(study).is_some_and(|r| r.is_sequential())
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
