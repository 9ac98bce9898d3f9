//! `run.json`: what was run, with what, and how fast.

use std::path::Path;

use serde::Serialize;

use super::write_atomically;

/// Metadata of a finished sweep.
#[derive(Debug, Serialize)]
pub struct RunInfo<'a> {
    /// Always "rollcli".
    pub tool: &'static str,
    /// Version of rollcli (and rollcore, released together).
    pub version: &'static str,
    /// The study file as given.
    pub config_path: String,
    /// FNV-1a 64 hash of the resolved study, as 16 hex digits.
    pub config_hash: String,
    /// The fully resolved study (every default filled in).
    pub config: &'a rollcore::StudySpec,
    /// Seed of every random stream.
    pub seed: u64,
    /// Number of cells.
    pub cells: u64,
    /// Samples per cell.
    pub samples_per_cell: u64,
    /// RK4 steps per sample.
    pub steps_per_sample: u64,
    /// Which part of the study this run computed.
    pub shard: ShardInfo,
    /// This run finished an interrupted one (`--resume`).
    pub resumed: bool,
    /// Grid axes after the gain set.
    pub axes: &'a [rollcore::study::Axis],
    /// Parameters drawn per sample.
    pub sampled: Vec<&'static str>,
    /// Capsized samples over the whole study.
    pub capsized: u64,
    /// Diverged samples over the whole study.
    pub diverged: u64,
    /// Wall time of the sweep in seconds.
    pub wall_seconds: f64,
    /// cells × samples × steps / wall seconds.
    pub sample_steps_per_second: f64,
    /// Worker threads.
    pub threads: usize,
    /// Instruction set of the kernel.
    pub isa: &'static str,
    /// Files written beside this one.
    pub outputs: Vec<&'static str>,
}

/// The part of a study a run computed (`--shard K/N`; 0/1 for the whole study).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ShardInfo {
    /// K, from 0.
    pub index: u64,
    /// N.
    pub count: u64,
    /// First cell computed.
    pub first_cell: u64,
    /// One past the last cell computed.
    pub end_cell: u64,
}

/// Writes `run.json` atomically.
pub fn write_run(path: &Path, info: &RunInfo<'_>) -> anyhow::Result<()> {
    write_atomically(path, |w| {
        serde_json::to_writer_pretty(&mut *w, info)?;
        std::io::Write::write_all(w, b"\n")?;
        Ok(())
    })
}
