//! Replaying one path of a rare-event study exactly: a path of splitting from its root
//! sample and lineage, or a sample of subset simulation from its standard normal inputs
//! (the `lineage` and `inputs` columns of paths.csv). Shared by `rollcli simulate` and
//! `rollpy.simulate`, which name their own options in the errors.

use crate::kernel::{Lineage, PathEnd, SampleMetrics};
use crate::results::trajectory::{Trajectory, record_path};
use crate::sample::SampleParams;
use crate::study::{IndexError, RareMethod, Study};
use crate::subset::SeaInputs;

/// Which path of a `[rare]` study to replay.
#[derive(Debug, Clone, Copy)]
pub enum PathChoice<'a> {
    /// Splitting: root sample `sample` (any index of the cell's runs: run m's replicas
    /// are samples m N … m N + N − 1) and its branches, as paths.csv writes them.
    Lineage {
        /// The root sample.
        sample: u64,
        /// The lineage's text (empty: the root path itself).
        lineage: &'a str,
    },
    /// Subset simulation: the sample's standard normal inputs, in the sea's order.
    Inputs(&'a [f64]),
}

/// Why a path cannot be replayed.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayError {
    /// The study has no `[rare]` section.
    NotRare,
    /// A lineage was given for subset simulation, or inputs for splitting.
    WrongMethod {
        /// The study's `rare.method`.
        method: RareMethod,
    },
    /// The cell does not exist.
    Cell(IndexError),
    /// Inputs were given, and the cell's sea has no components (subset simulation needs
    /// a spectral sea).
    NoSea,
    /// Input `index` is not a finite number.
    NotFinite {
        /// Its position.
        index: usize,
    },
    /// The number of inputs is not the sea's.
    InputCount {
        /// How many were given.
        given: usize,
        /// How many the sea has.
        expected: usize,
    },
    /// The lineage's text does not parse.
    Lineage(String),
    /// The root sample is beyond the cell's runs.
    Sample {
        /// The sample asked for.
        sample: u64,
        /// How many root samples the cell has: rare.runs × samples.
        roots: u64,
    },
}

/// A replayed path.
#[derive(Debug, Clone)]
pub struct ReplayedPath {
    /// Its root sample's parameters.
    pub params: SampleParams,
    /// Its lineage (empty for subset simulation).
    pub lineage: Lineage,
    /// Subset simulation: how many inputs drove the sea.
    pub inputs: Option<usize>,
    /// Its metrics, equal to its row of paths.csv.
    pub metrics: SampleMetrics,
    /// The path's largest reaction coordinate and split step.
    pub end: PathEnd,
    /// Every `every`-th point, and its last.
    pub trajectory: Trajectory,
}

/// Replays path `choice` of cell `cell` of the `[rare]` study `study`, recording every
/// `every`-th point: the same random numbers, so the same bits, as the sweep that wrote it.
pub fn replay_path(
    study: &Study,
    cell: u64,
    choice: PathChoice<'_>,
    every: u64,
) -> Result<ReplayedPath, ReplayError> {
    let split = study.splitting().ok_or(ReplayError::NotRare)?;
    match (split.method, choice) {
        (RareMethod::Splitting, PathChoice::Inputs(_))
        | (RareMethod::Subset, PathChoice::Lineage { .. }) => {
            return Err(ReplayError::WrongMethod {
                method: split.method,
            });
        }
        _ => {}
    }
    study.check_cell(cell).map_err(ReplayError::Cell)?;
    let (lineage, sea, j) = match choice {
        PathChoice::Inputs(z) => {
            if let Some(index) = z.iter().position(|x| !x.is_finite()) {
                return Err(ReplayError::NotFinite { index });
            }
            let params = study.cell_samples_range(cell, 0..1).params[0];
            let map = SeaInputs::new(study.sim(), &params).ok_or(ReplayError::NoSea)?;
            if z.len() != map.dimension() {
                return Err(ReplayError::InputCount {
                    given: z.len(),
                    expected: map.dimension(),
                });
            }
            (Lineage::default(), Some(map.record(z)), 0)
        }
        PathChoice::Lineage { sample, lineage } => {
            let lineage = Lineage::parse(lineage).map_err(ReplayError::Lineage)?;
            let roots = u64::from(split.runs) * split.replicas as u64;
            if sample >= roots {
                return Err(ReplayError::Sample { sample, roots });
            }
            (lineage, None, sample as usize)
        }
    };
    let params = study.cell_samples_range(cell, j..j + 1).params[0];
    let (metrics, end, trajectory) = record_path(
        study.sim(),
        split.score,
        &params,
        &lineage,
        sea.as_deref(),
        every,
    );
    Ok(ReplayedPath {
        params,
        lineage,
        inputs: match choice {
            PathChoice::Inputs(z) => Some(z.len()),
            PathChoice::Lineage { .. } => None,
        },
        metrics,
        end,
        trajectory,
    })
}
