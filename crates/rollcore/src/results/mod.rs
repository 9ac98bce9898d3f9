//! What a sweep produces: each cell's result and statistics ([`stats`], with exact
//! intervals from [`intervals`]), the output tables and their column dictionary
//! ([`columns`]), recorded trajectories ([`trajectory`]) and the run's metadata
//! ([`run_info`]).

pub mod columns;
pub mod intervals;
pub mod rates;
pub mod run_info;
pub mod sampling;
pub mod stats;
pub mod trajectory;

use crate::kernel::SampleMetrics;
use crate::study::CellSamples;
use stats::CellSummary;

/// One finished cell.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// Cell index.
    pub index: u64,
    /// Its samples' parameters and draws.
    pub samples: CellSamples,
    /// Its samples' metrics, in sample order.
    pub metrics: Vec<SampleMetrics>,
    /// Its statistics.
    pub summary: CellSummary,
}
