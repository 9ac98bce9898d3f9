//! The metadata of a run (`run.json` of `rollcli sweep` and `merge`, `result.run` of
//! `rollpy.sweep`): what was run, with what, and how fast. One type for every front end,
//! so their fields agree; it reads back what it writes (`merge` reads the parts' files).

use serde::{Deserialize, Serialize};

use crate::model::ship::ShipScales;
use crate::study::{Axis, Study, StudySpec};

/// The part of a study a run computed (`--shard K/N`; 0/1 for the whole study).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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

/// One file of a run, as `run.json` lists it: name, size and content hash, so that a
/// reader can tell the files of this run from those of another.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileRecord {
    /// File name within the output directory.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the content, as 64 lowercase hex digits (what `sha256sum` prints).
    pub sha256: String,
}

/// Metadata of a finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The front end: "rollcli" or "rollpy".
    pub tool: String,
    /// Version of the front end (and of rollcore, released together).
    pub version: String,
    /// The study file as given (or a label, or how the run was assembled).
    pub config_path: Option<String>,
    /// FNV-1a 64 hash of the resolved study, as 16 hex digits.
    pub config_hash: String,
    /// The fully resolved study (every default filled in).
    pub config: StudySpec,
    /// Seed of every random stream.
    pub seed: u64,
    /// Number of cells of the study.
    pub cells: u64,
    /// The cells this run computed, [start, stop).
    pub cell_range: [u64; 2],
    /// Samples per cell.
    pub samples_per_cell: u64,
    /// RK4 steps of one run of a sample.
    pub steps_per_sample: u64,
    /// Which shard of the study this run computed (`rollcli sweep --shard`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
    /// This run finished an interrupted one (`--resume`).
    #[serde(default)]
    pub resumed: bool,
    /// Grid axes after the gain set.
    pub axes: Vec<Axis>,
    /// Parameters drawn per sample (and a basin's initial state).
    pub sampled: Vec<String>,
    /// Capsized samples over the cells run.
    pub capsized: u64,
    /// Diverged samples over the cells run.
    pub diverged: u64,
    /// RK4 steps simulated over the cells run (both runs of a sample with
    /// `sim.compare_off`).
    pub sample_steps: f64,
    /// Wall time in seconds.
    pub wall_seconds: f64,
    /// Sample-steps computed by this process per wall second.
    pub sample_steps_per_second: f64,
    /// Worker threads.
    pub threads: usize,
    /// Instruction set of the kernel.
    pub isa: String,
    /// Files written beside this one.
    #[serde(default)]
    pub outputs: Vec<String>,
    /// The ship's derived scales (studies with `[ship]`): what one plant unit of angle,
    /// time and moment is in degrees, seconds and N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ship: Option<ShipScales>,
    /// The restoring curve, when it is not the paper's α − α².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restoring: Option<String>,
    /// The files of this run beside this one, with sizes and content hashes (written
    /// last, so it describes exactly the files of its run).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<FileRecord>,
    /// Cells this process computed (fewer than the run's when it resumed a checkpoint;
    /// a cell resumed from inside counts as computed).
    #[serde(default)]
    pub cells_computed: u64,
    /// Samples this process simulated (those of a resumed checkpoint not included).
    #[serde(default)]
    pub samples_computed: u64,
}

impl RunInfo {
    /// The metadata of a run of cells `start..stop` of `study` by `tool`, with the
    /// outcome and timing still to fill in.
    pub fn new(tool: &str, version: &str, study: &Study, start: u64, stop: u64) -> Self {
        Self {
            tool: tool.to_string(),
            version: version.to_string(),
            config_path: None,
            config_hash: study.config_hash(),
            config: study.spec().clone(),
            seed: study.spec().seed,
            cells: study.n_cells(),
            cell_range: [start, stop],
            samples_per_cell: study.samples_per_cell(),
            steps_per_sample: study.run_steps(),
            shard: None,
            resumed: false,
            axes: study.axes().to_vec(),
            sampled: study.dims().iter().map(|d| d.to_string()).collect(),
            capsized: 0,
            diverged: 0,
            sample_steps: (stop - start) as f64
                * study.samples_per_cell() as f64
                * study.simulated_steps_per_sample() as f64,
            wall_seconds: 0.0,
            sample_steps_per_second: 0.0,
            threads: 0,
            isa: String::new(),
            outputs: Vec::new(),
            ship: study.sim().hull.ship,
            restoring: {
                let c = &study.sim().hull.curve;
                (!c.is_escape()).then(|| c.describe())
            },
            files: Vec::new(),
            cells_computed: stop - start,
            samples_computed: (stop - start) * study.samples_per_cell(),
        }
    }

    /// Records the wall time of `computed` sample-steps.
    pub fn timed(&mut self, wall_seconds: f64, computed: f64) {
        self.wall_seconds = wall_seconds;
        self.sample_steps_per_second = computed / wall_seconds.max(1e-9);
    }
}
