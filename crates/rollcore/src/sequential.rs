//! Sequential sampling in a sweep: a chunk of cells, each taking blocks of samples until
//! its [`SamplingRule`] stops it, computed in parallel.
//!
//! The work goes in rounds. Each round gives every cell still running a few more blocks
//! (more once it has run a while, so that its last round wastes at most about a quarter
//! of its work, and enough in all to keep every thread busy), computes them on the lanes
//! in batches, then applies the rule to each cell's blocks in index order: the blocks
//! after the one that stops a cell are discarded. What a cell keeps is therefore the
//! rule applied to the prefix of its samples, whatever the rounds and the threads, and
//! each cell is still handed over as one [`CellResult`], in order.

use std::ops::Range;

use rayon::prelude::*;

use crate::kernel::SampleMetrics;
use crate::results::CellResult;
use crate::results::sampling::{SamplingRule, StopReason, Tally};
use crate::results::stats::CellSummary;
use crate::study::{CellSamples, Study};
use crate::sweep::{BATCH, SweepOptions};

/// A cell taking its blocks.
struct Running {
    index: u64,
    params: CellSamples,
    metrics: Vec<SampleMetrics>,
    tally: Tally,
    stop: Option<StopReason>,
}

/// Runs cells `cells` of `study` under the sequential `rule`; None if `cancelled`.
pub(crate) fn run_chunk(
    study: &Study,
    rule: &SamplingRule,
    cells: Range<u64>,
    opts: &SweepOptions<'_>,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<Vec<CellResult>> {
    let sim = study.sim();
    let kernel = study.kernel();
    let runs = if sim.model.compare_off { 2.0 } else { 1.0 };
    let steps = study.simulated_steps_per_sample();
    let block = rule.block as usize;
    let budget_blocks = (rule.max_samples / rule.block) as usize;
    let mut running: Vec<Running> = cells
        .map(|index| Running {
            index,
            params: CellSamples {
                params: Vec::new(),
                draws: Vec::new(),
            },
            metrics: Vec::new(),
            tally: Tally::default(),
            stop: None,
        })
        .collect();
    // Enough samples per round for every thread to have several batches.
    let round_min = rayon::current_num_threads().max(1) * 4 * BATCH;
    loop {
        if cancelled() {
            return None;
        }
        let open: Vec<usize> = (0..running.len())
            .filter(|&i| running[i].stop.is_none())
            .collect();
        if open.is_empty() {
            break;
        }
        // Blocks this round per open cell: a quarter of what it has run, at least one,
        // at least its share of `round_min`, within its budget.
        let share = round_min.div_ceil(open.len() * block);
        let plan: Vec<(usize, Range<usize>)> = open
            .iter()
            .map(|&i| {
                let done = running[i].metrics.len() / block;
                let ahead = (done / 4).max(share).max(1).min(budget_blocks - done);
                (i, done * block..(done + ahead) * block)
            })
            .collect();
        let samples: Vec<CellSamples> = plan
            .par_iter()
            .map(|(i, r)| study.cell_samples_range(running[*i].index, r.clone()))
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
                let m = kernel.run_on(opts.isa, sim, b);
                (opts.progress)(b.len() as u64 * steps);
                m
            })
            .collect();
        if cancelled() {
            return None;
        }
        let mut flat_metrics = metrics.into_iter().flatten();
        for ((i, _), s) in plan.iter().zip(samples) {
            let cell = &mut running[*i];
            let m: Vec<SampleMetrics> = flat_metrics.by_ref().take(s.params.len()).collect();
            let width = if s.params.is_empty() {
                0
            } else {
                s.draws.len() / s.params.len()
            };
            for (b, chunk) in m.chunks(block).enumerate() {
                for x in chunk {
                    cell.tally.add(x, sim.dt, runs);
                }
                let from = b * block;
                let to = from + chunk.len();
                cell.metrics.extend_from_slice(chunk);
                cell.params.params.extend_from_slice(&s.params[from..to]);
                cell.params
                    .draws
                    .extend_from_slice(&s.draws[from * width..to * width]);
                if let Some(why) = rule.decide(&cell.tally) {
                    cell.stop = Some(why);
                    break;
                }
            }
        }
    }
    Some(
        running
            .into_par_iter()
            .map(|c| CellResult {
                index: c.index,
                summary: CellSummary::of_study(study, &c.metrics, c.stop),
                samples: c.params,
                metrics: c.metrics,
            })
            .collect(),
    )
}
