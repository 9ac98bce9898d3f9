//! Running a study in parallel: cells in bounded chunks, samples packed on SIMD lanes
//! across cells, results handed to a sink in cell order.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::kernel::{Isa, SampleMetrics};
use crate::results::CellResult;
use crate::results::sampling::SamplingRule;
use crate::results::stats::CellSummary;
use crate::sample::SampleParams;
use crate::sequential;
use crate::study::{CellSamples, Study};

/// Samples per parallel work item (a multiple of every lane width).
pub(crate) const BATCH: usize = 64;

/// Default number of samples held in memory at once.
pub const DEFAULT_SAMPLES_IN_FLIGHT: usize = 1 << 16;

/// Why a sweep stopped early.
#[derive(Debug)]
pub enum SweepStop<E> {
    /// The cancel flag was raised; the cells before `next_cell` were delivered.
    Cancelled {
        /// First cell not delivered.
        next_cell: u64,
    },
    /// The sink failed.
    Sink(E),
}

/// How to run a sweep.
#[derive(Clone, Copy)]
pub struct SweepOptions<'a> {
    /// Upper bound on samples held at once (at least one cell is always held).
    pub samples_in_flight: usize,
    /// Raised from outside (e.g. on SIGINT) to stop at the next chunk.
    pub cancel: Option<&'a AtomicBool>,
    /// Called from worker threads with the sample-steps just finished.
    pub progress: &'a (dyn Fn(u64) + Sync),
    /// Instruction set of the kernel (every choice gives the same bits).
    pub isa: Isa,
}

impl Default for SweepOptions<'_> {
    fn default() -> Self {
        Self {
            samples_in_flight: DEFAULT_SAMPLES_IN_FLIGHT,
            cancel: None,
            progress: &|_| {},
            isa: Isa::detect(),
        }
    }
}

/// Runs cells `cells` of `study` on the current rayon pool, handing each finished cell
/// to `sink` in increasing index order. Results do not depend on the thread count.
pub fn run_cells<E: Send>(
    study: &Study,
    cells: Range<u64>,
    opts: SweepOptions<'_>,
    mut sink: impl FnMut(CellResult) -> Result<(), E> + Send,
) -> Result<(), SweepStop<E>> {
    run_cells_prepared(study, cells, opts, |_| (), |r, ()| sink(r))
}

/// [`run_cells`] with a `prepare` step (e.g. formatting a cell's output rows) that runs
/// in parallel for each cell before `sink` receives it with its result. The sink of one
/// chunk of cells overlaps the computation of the next.
pub fn run_cells_prepared<T: Send, E: Send>(
    study: &Study,
    cells: Range<u64>,
    opts: SweepOptions<'_>,
    prepare: impl Fn(&CellResult) -> T + Sync,
    mut sink: impl FnMut(CellResult, T) -> Result<(), E> + Send,
) -> Result<(), SweepStop<E>> {
    let per_cell = study.samples_per_cell().max(1) as usize;
    let chunk = (opts.samples_in_flight / per_cell).max(1) as u64;
    let steps = study.simulated_steps_per_sample();
    let kernel = study.kernel();
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    // Computes the chunk of cells from `start`; None if cancelled meanwhile.
    let compute = |start: u64| -> Option<Vec<(CellResult, T)>> {
        if cancelled() {
            return None;
        }
        let end = (start + chunk).min(cells.end);
        if let Some(rule) = SamplingRule::of(study).filter(SamplingRule::is_sequential) {
            let cells = sequential::run_chunk(study, &rule, start..end, &opts, &cancelled)?;
            return Some(
                cells
                    .into_par_iter()
                    .map(|r| {
                        let t = prepare(&r);
                        (r, t)
                    })
                    .collect(),
            );
        }
        let samples: Vec<CellSamples> = (start..end)
            .into_par_iter()
            .map(|c| study.cell_samples(c))
            .collect();
        let flat: Vec<_> = samples
            .iter()
            .flat_map(|s| s.params.iter().copied())
            .collect();
        let metrics: Vec<Vec<SampleMetrics>> = flat
            .par_chunks(BATCH)
            .map(|b| {
                if cancelled() {
                    return Vec::new();
                }
                let m = kernel.run_on(opts.isa, study.sim(), b);
                (opts.progress)(b.len() as u64 * steps);
                m
            })
            .collect();
        if cancelled() {
            return None;
        }
        let mut flat_metrics = metrics.into_iter().flatten();
        let per_cell: Vec<(CellSamples, Vec<SampleMetrics>)> = samples
            .into_iter()
            .map(|s| {
                let m: Vec<SampleMetrics> = flat_metrics.by_ref().take(s.params.len()).collect();
                (s, m)
            })
            .collect();
        Some(
            per_cell
                .into_par_iter()
                .enumerate()
                .map(|(i, (s, m))| {
                    let summary = CellSummary::of_study(study, &m, None);
                    let r = CellResult {
                        index: start + i as u64,
                        samples: s,
                        metrics: m,
                        summary,
                    };
                    let t = prepare(&r);
                    (r, t)
                })
                .collect(),
        )
    };
    let mut start = cells.start;
    if start >= cells.end {
        return Ok(());
    }
    let mut ready = compute(start);
    loop {
        let Some(current) = ready else {
            return Err(SweepStop::Cancelled { next_cell: start });
        };
        let next_start = start + current.len() as u64;
        let (next, sunk) = rayon::join(
            || (next_start < cells.end).then(|| compute(next_start)),
            || current.into_iter().try_for_each(|(r, t)| sink(r, t)),
        );
        sunk.map_err(SweepStop::Sink)?;
        start = next_start;
        match next {
            None => return Ok(()),
            Some(n) => ready = n,
        }
    }
}

/// Memory a sweep of `study` holds at once, for `samples_in_flight` (see [`run_cells`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    /// Samples held at once (whole cells: a cell's exact quantiles need all its samples).
    pub samples_in_flight: f64,
    /// Bytes for them, including the per-cell worst-sample list of `trajectories`.
    pub bytes: f64,
}

/// Bytes held per sample in flight: its parameters twice (per cell and packed for the
/// lanes), its metrics twice (per batch and per cell), its draws, and the sorted copies
/// of four metrics that exact quantiles need.
pub fn bytes_per_sample(dims: usize) -> usize {
    2 * std::mem::size_of::<SampleParams>()
        + 2 * std::mem::size_of::<SampleMetrics>()
        + 8 * dims
        + 4 * 8
}

/// Estimates the memory of a sweep of `study` with `samples_in_flight` and, when
/// `trajectories` is set, the worst-sample list kept per cell.
pub fn memory_estimate(
    study: &Study,
    samples_in_flight: usize,
    trajectories: bool,
) -> MemoryEstimate {
    let per_cell = study.samples_per_cell() as f64;
    let total = per_cell * study.n_cells() as f64;
    let chunk_cells = (samples_in_flight as f64 / per_cell).floor().max(1.0);
    let in_flight = (chunk_cells * per_cell).min(total);
    let worst = if trajectories {
        study.n_cells() as f64 * (16.0 + std::mem::size_of::<SampleMetrics>() as f64)
    } else {
        0.0
    };
    MemoryEstimate {
        samples_in_flight: in_flight,
        bytes: in_flight * bytes_per_sample(study.dims().len()) as f64 + worst,
    }
}

/// Why a sweep of `study` would not fit in `available` bytes (with a margin of 20 %), in
/// words naming `samples`; None if it fits or `available` is unknown.
pub fn memory_shortfall(
    study: &Study,
    trajectories: bool,
    available: Option<f64>,
) -> Option<String> {
    let need = memory_estimate(study, DEFAULT_SAMPLES_IN_FLIGHT, trajectories).bytes;
    let avail = available?;
    let gib = |b: f64| b / (1024.0 * 1024.0 * 1024.0);
    (need > 0.8 * avail).then(|| {
        format!(
            "samples = {} needs about {:.1} GiB in memory (a cell's samples are held together for exact quantiles), \
             but only {:.1} GiB are available; use fewer samples per cell",
            study.samples_per_cell(),
            gib(need),
            gib(avail)
        )
    })
}

/// Memory available to a new allocation, in bytes (Linux: `MemAvailable` of
/// /proc/meminfo; None elsewhere). The one thing rollcore reads from the system: the
/// front ends refuse a sweep that would not fit before any work starts.
pub fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}
