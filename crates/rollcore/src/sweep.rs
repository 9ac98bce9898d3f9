//! Running a study in parallel: cells in bounded chunks, samples packed on SIMD lanes
//! across cells, results handed to a sink in cell order.

use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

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
        /// The samples of cell `next_cell` already computed, when the sweep was inside
        /// it (only [`run_cells_checkpointed`] computes part of a cell).
        open: Option<OpenCell>,
    },
    /// The sink failed.
    Sink(E),
}

/// The samples of an unfinished cell computed so far: samples `0..metrics.len()` of
/// cell `index`, in order. A checkpoint taken inside a large cell saves this, and
/// [`run_cells_checkpointed`] continues from it: a cell's statistics need all of its
/// samples, and each sample's metrics depend only on (seed, cell, sample), so the cell
/// comes out bit-identical.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenCell {
    /// The cell.
    pub index: u64,
    /// Metrics of its first samples.
    pub metrics: Vec<SampleMetrics>,
}

/// What [`run_cells_checkpointed`] hands its sink, in order.
// Moved once per cell into the sink: boxing the large variant would only add an
// allocation per cell.
#[allow(clippy::large_enum_variant)]
pub enum Delivery<'a, T> {
    /// A finished cell, with what `prepare` made of it.
    Cell(CellResult, T),
    /// After a piece of work that ended inside cell `index`: the metrics of its samples
    /// computed so far (`0..metrics.len()`, those resumed from included).
    Open {
        /// The unfinished cell (the next one to be delivered).
        index: u64,
        /// Metrics of its first samples.
        metrics: &'a [SampleMetrics],
    },
}

/// How to run a sweep.
#[derive(Clone, Copy)]
pub struct SweepOptions<'a> {
    /// Upper bound on samples held at once (at least one cell is always held).
    pub samples_in_flight: usize,
    /// Raised from outside (e.g. on SIGINT) to stop at the next batch of samples.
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
    run_pieces(study, cells, opts, None, None, prepare, |d| match d {
        Delivery::Cell(r, t) => sink(r, t),
        Delivery::Open { .. } => Ok(()),
    })
}

/// [`run_cells_prepared`] for checkpoints taken by time: the work is cut into pieces of
/// about `piece_seconds` each (sized from the throughput measured so far, at most
/// `samples_in_flight` samples), a piece may end inside a cell, and after each piece
/// that does the sink sees [`Delivery::Open`] with the metrics of that cell's samples
/// so far. `resume` continues a cell from such metrics (it must be cell `cells.start`
/// with fewer samples than a cell has). How the work is cut changes no result.
pub fn run_cells_checkpointed<T: Send, E: Send>(
    study: &Study,
    cells: Range<u64>,
    opts: SweepOptions<'_>,
    resume: Option<OpenCell>,
    piece_seconds: f64,
    prepare: impl Fn(&CellResult) -> T + Sync,
    sink: impl FnMut(Delivery<'_, T>) -> Result<(), E> + Send,
) -> Result<(), SweepStop<E>> {
    run_pieces(
        study,
        cells,
        opts,
        resume,
        Some(piece_seconds),
        prepare,
        sink,
    )
}

/// Where the next sample to compute is: (cell, sample within the cell).
#[derive(Clone, Copy)]
struct Position {
    cell: u64,
    sample: u64,
}

/// Samples `first..first + metrics.len()` of one cell, computed in one piece.
struct Segment {
    cell: u64,
    first: u64,
    samples: Arc<CellSamples>,
    metrics: Vec<SampleMetrics>,
}

/// A computed piece: its segments, where the next piece starts, and how long it took.
struct Piece {
    segments: Vec<Segment>,
    end: Position,
    /// The samples of the cell the piece ended inside, for the next piece.
    open: Option<Arc<CellSamples>>,
    samples: u64,
    seconds: f64,
}

#[allow(clippy::too_many_arguments)]
fn run_pieces<T: Send, E: Send>(
    study: &Study,
    cells: Range<u64>,
    opts: SweepOptions<'_>,
    resume: Option<OpenCell>,
    piece_seconds: Option<f64>,
    prepare: impl Fn(&CellResult) -> T + Sync,
    mut sink: impl FnMut(Delivery<'_, T>) -> Result<(), E> + Send,
) -> Result<(), SweepStop<E>> {
    if let Some(rule) = SamplingRule::of(study).filter(SamplingRule::is_sequential) {
        return run_sequential(study, cells, opts, &rule, prepare, |r, t| {
            sink(Delivery::Cell(r, t))
        });
    }
    let per_cell = study.samples_per_cell().max(1);
    let in_flight = opts.samples_in_flight.max(1) as u64;
    // Without a time target: whole cells, as many as fit in `samples_in_flight`.
    let whole_cells = (in_flight / per_cell).max(1) * per_cell;
    let smallest = (BATCH * rayon::current_num_threads().max(1)) as u64;
    let mut budget = match piece_seconds {
        None => whole_cells,
        Some(_) => smallest.min(in_flight),
    };
    let steps = study.simulated_steps_per_sample();
    let kernel = study.kernel();
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    // Computes up to `budget` samples from `pos`; None if cancelled meanwhile.
    let compute = |pos: Position, open: Option<Arc<CellSamples>>, budget: u64| -> Option<Piece> {
        if cancelled() {
            return None;
        }
        let started = Instant::now();
        // (cell, first sample, samples) of each segment.
        let mut plan = Vec::new();
        let (mut cell, mut first, mut left) = (pos.cell, pos.sample, budget.max(1));
        while cell < cells.end && (left > 0 || first >= per_cell) {
            let n = (per_cell - first.min(per_cell)).min(left);
            plan.push((cell, first, n));
            left -= n;
            if first + n < per_cell {
                first += n;
                break;
            }
            cell += 1;
            first = 0;
        }
        let end = Position {
            cell,
            sample: if cell < cells.end { first } else { 0 },
        };
        let fresh: Vec<Arc<CellSamples>> = plan
            .par_iter()
            .filter(|&&(_, f, _)| f == 0)
            .map(|&(c, _, _)| Arc::new(study.cell_samples(c)))
            .collect();
        let mut fresh = fresh.into_iter();
        let samples: Vec<Arc<CellSamples>> = plan
            .iter()
            .map(|&(c, f, _)| match (&open, f) {
                (Some(o), f) if f > 0 && c == pos.cell => Arc::clone(o),
                _ => fresh
                    .next()
                    .unwrap_or_else(|| Arc::new(study.cell_samples(c))),
            })
            .collect();
        let flat: Vec<SampleParams> = plan
            .iter()
            .zip(&samples)
            .flat_map(|(&(_, f, n), s)| s.params[f as usize..(f + n) as usize].iter().copied())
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
        let open = (end.sample > 0)
            .then(|| samples.last().map(Arc::clone))
            .flatten();
        let segments = plan
            .iter()
            .zip(samples)
            .map(|(&(cell, first, n), samples)| Segment {
                cell,
                first,
                samples,
                metrics: flat_metrics.by_ref().take(n as usize).collect(),
            })
            .collect();
        Some(Piece {
            segments,
            end,
            open,
            samples: flat.len() as u64,
            seconds: started.elapsed().as_secs_f64(),
        })
    };
    if cells.start >= cells.end {
        return Ok(());
    }
    // The unfinished cell: its index and the metrics of its first samples.
    let mut open: Option<(u64, Vec<SampleMetrics>)> = resume
        .filter(|o| o.index == cells.start)
        .map(|o| (o.index, o.metrics));
    let start = Position {
        cell: cells.start,
        sample: open.as_ref().map_or(0, |(_, m)| m.len() as u64),
    };
    let open_samples = (start.sample > 0).then(|| Arc::new(study.cell_samples(start.cell)));
    let mut next_cell = cells.start;
    let mut ready = compute(start, open_samples, budget);
    loop {
        let Some(piece) = ready else {
            return Err(SweepStop::Cancelled {
                next_cell,
                open: open
                    .filter(|(i, _)| *i == next_cell)
                    .map(|(index, metrics)| OpenCell { index, metrics }),
            });
        };
        if let Some(target) = piece_seconds {
            let rate = piece.samples as f64 / piece.seconds.max(1e-6);
            budget = ((rate * target) as u64).clamp(smallest.min(in_flight), in_flight);
            // Whole batches: a piece ending inside one would run its idle lanes for nothing
            // (rounded down, so never above `samples_in_flight`).
            let batch = BATCH as u64;
            if budget >= batch {
                budget = budget / batch * batch;
            }
        }
        let (end, piece_open) = (piece.end, piece.open.clone());
        let (next, sunk) = rayon::join(
            || (end.cell < cells.end).then(|| compute(end, piece_open, budget)),
            || -> Result<(), E> {
                // Joins each segment to the samples of its cell computed before.
                let mut finished = Vec::new();
                for seg in piece.segments {
                    let mut metrics = match open.take() {
                        Some((i, mut m)) if i == seg.cell => {
                            m.extend(seg.metrics);
                            m
                        }
                        other => {
                            // A piece continues the unfinished cell before any other.
                            debug_assert!(other.is_none() && seg.first == 0);
                            seg.metrics
                        }
                    };
                    if metrics.len() as u64 >= per_cell {
                        metrics.truncate(per_cell as usize);
                        let samples = Arc::try_unwrap(seg.samples).unwrap_or_else(|a| (*a).clone());
                        finished.push((seg.cell, samples, metrics));
                    } else {
                        open = Some((seg.cell, metrics));
                    }
                }
                let done: Vec<(CellResult, T)> = finished
                    .into_par_iter()
                    .map(|(index, samples, metrics)| {
                        let summary = CellSummary::of_study(study, &metrics, None);
                        let r = CellResult {
                            index,
                            samples,
                            metrics,
                            summary,
                        };
                        let t = prepare(&r);
                        (r, t)
                    })
                    .collect();
                for (r, t) in done {
                    next_cell = r.index + 1;
                    sink(Delivery::Cell(r, t))?;
                }
                if let Some((index, metrics)) = &open {
                    sink(Delivery::Open {
                        index: *index,
                        metrics,
                    })?;
                }
                Ok(())
            },
        );
        sunk.map_err(SweepStop::Sink)?;
        match next {
            None => return Ok(()),
            Some(n) => ready = n,
        }
    }
}

/// A sequential study (`[sampling]` with a stopping rule): chunks of whole cells, each
/// cell taking blocks of samples until its rule stops it (see [`sequential`]). A cell's
/// length is known only once it stops, so checkpoints fall between cells, and the sink
/// of one chunk overlaps the computation of the next.
fn run_sequential<T: Send, E: Send>(
    study: &Study,
    cells: Range<u64>,
    opts: SweepOptions<'_>,
    rule: &SamplingRule,
    prepare: impl Fn(&CellResult) -> T + Sync,
    mut sink: impl FnMut(CellResult, T) -> Result<(), E> + Send,
) -> Result<(), SweepStop<E>> {
    let per_cell = study.samples_per_cell().max(1) as usize;
    let chunk = (opts.samples_in_flight / per_cell).max(1) as u64;
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let compute = |start: u64| -> Option<Vec<(CellResult, T)>> {
        if cancelled() {
            return None;
        }
        let end = (start + chunk).min(cells.end);
        let done = sequential::run_chunk(study, rule, start..end, &opts, &cancelled)?;
        Some(
            done.into_par_iter()
                .map(|r| {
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
            return Err(SweepStop::Cancelled {
                next_cell: start,
                open: None,
            });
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
    /// Samples held at once: two pieces of whole cells (a cell's exact quantiles need all
    /// its samples), the one being computed and the one being written.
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
    // Two pieces at once: the next is computed while the previous one is written.
    let in_flight = (2.0 * chunk_cells * per_cell).min(total);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::StudySpec;

    /// 3 cells of 300 samples with drawn parameters (Latin hypercube across the cell).
    fn study() -> Study {
        let text = r#"
            seed = 5
            samples = 300
            design = "latin"
            [sim]
            dt = 0.01
            duration = 2.0
            [plant]
            beta = { dist = "uniform", low = 0.5, high = 1.5 }
            [wave]
            amplitude = [0.0, 0.5, 1.0]
            omega = 2.0
            [actuator]
            mass = 15
            arm = 3
            eccentricity = 1
            omega_max = 0.15
            [[gains]]
            name = "a"
            k1 = 2
            k2 = 3
        "#;
        let spec: StudySpec = toml::from_str(text).expect("valid");
        Study::new(spec).expect("valid")
    }

    fn whole(study: &Study) -> Vec<CellResult> {
        let mut cells = Vec::new();
        run_cells(
            study,
            0..3,
            SweepOptions::default(),
            |r| -> Result<(), ()> {
                cells.push(r);
                Ok(())
            },
        )
        .expect("runs");
        cells
    }

    /// Runs with the smallest pieces (a time target of 0 s), delivering (finished cells,
    /// open-cell snapshots).
    fn in_pieces(
        study: &Study,
        resume: Option<OpenCell>,
        cells: Range<u64>,
    ) -> (Vec<CellResult>, Vec<OpenCell>) {
        let (mut done, mut open) = (Vec::new(), Vec::new());
        let opts = SweepOptions {
            samples_in_flight: 1000,
            ..SweepOptions::default()
        };
        run_cells_checkpointed(
            study,
            cells,
            opts,
            resume,
            0.0,
            |_| (),
            |d| {
                match d {
                    Delivery::Cell(r, ()) => done.push(r),
                    Delivery::Open { index, metrics } => open.push(OpenCell {
                        index,
                        metrics: metrics.to_vec(),
                    }),
                }
                Ok::<(), ()>(())
            },
        )
        .expect("runs");
        (done, open)
    }

    #[test]
    fn pieces_inside_cells_give_the_cells_of_a_whole_run() {
        let study = study();
        let reference = whole(&study);
        let (done, open) = in_pieces(&study, None, 0..3);
        // 300 samples per cell and pieces of 64 × threads samples: every cell is cut.
        assert!(!open.is_empty(), "no piece ended inside a cell");
        assert_eq!(done.len(), 3);
        for (a, b) in done.iter().zip(&reference) {
            assert_eq!(
                (a.index, &a.metrics, &a.summary),
                (b.index, &b.metrics, &b.summary)
            );
        }
        // Every snapshot is a prefix of its cell's samples.
        for o in &open {
            let full = &reference[o.index as usize].metrics;
            assert!(o.metrics.len() < full.len() && o.metrics[..] == full[..o.metrics.len()]);
        }
    }

    #[test]
    fn a_cell_resumed_from_its_first_samples_is_bit_identical() {
        let study = study();
        let reference = whole(&study);
        for k in [1usize, 64, 299] {
            let resume = OpenCell {
                index: 1,
                metrics: reference[1].metrics[..k].to_vec(),
            };
            let (done, _) = in_pieces(&study, Some(resume), 1..3);
            assert_eq!(done.len(), 2);
            for (a, b) in done.iter().zip(&reference[1..]) {
                assert_eq!(
                    (a.index, &a.metrics, &a.summary),
                    (b.index, &b.metrics, &b.summary)
                );
                assert_eq!(a.samples.draws, b.samples.draws);
            }
        }
    }

    #[test]
    fn a_cancelled_sweep_hands_back_the_unfinished_cells_samples() {
        let study = study();
        let cancel = AtomicBool::new(false);
        let opts = SweepOptions {
            cancel: Some(&cancel),
            ..SweepOptions::default()
        };
        let mut seen = 0;
        let r = run_cells_checkpointed(
            &study,
            0..3,
            opts,
            None,
            0.0,
            |_| (),
            |d| {
                if let Delivery::Open { metrics, .. } = d {
                    seen = metrics.len();
                    cancel.store(true, Ordering::Relaxed);
                }
                Ok::<(), ()>(())
            },
        );
        match r {
            Err(SweepStop::Cancelled {
                next_cell: 0,
                open: Some(o),
            }) => {
                assert_eq!((o.index, o.metrics.len()), (0, seen));
            }
            other => panic!("expected a cancel inside cell 0, got {other:?}"),
        }
    }
}
