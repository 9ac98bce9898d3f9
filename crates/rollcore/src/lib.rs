//! # rollcore
//!
//! Physics and numerics of an active ship-roll stabilizer driven by four unbalanced
//! rotating masses, for high-rate Monte Carlo robustness studies.
//!
//! The layers, each using only those before it:
//!
//! - the model (`model/`): [`EscapePlant`], the roll equation (14); [`RegularWave`] and
//!   [`SeaState`], the wave moment; [`Gains`] and [`Law`], the controller (15);
//!   [`UnbalancedMassActuator`], the torque (13) with its saturation (18)–(20), and
//!   [`ActuatorLimits`] for a real one;
//! - a run's inputs (`sample.rs`): [`SimSettings`] shared by a study, [`SampleParams`]
//!   of one sample;
//! - the kernels (`kernel/`): [`Kernel::run`] advances a batch of samples on SIMD
//!   [`Lane`]s with RK4 ([`rk4_step`]) and returns each sample's [`SampleMetrics`];
//!   [`Isa`] picks the instruction set, every choice giving the same bits;
//! - the study (`study/`): [`Study`], grid cells × Monte Carlo samples with
//!   counter-based draws, validated from a [`StudySpec`] (a TOML file, see
//!   [`studyfile`]) against the table of parameters ([`params`]);
//! - the results (`results/`): per-cell statistics ([`CellSummary`]) with exact
//!   intervals ([`intervals`]), exposure mode's rates ([`ExposureSummary`]) and the
//!   sequential sampling rule ([`SamplingRule`]), the output tables ([`columns`]),
//!   recorded trajectories ([`record`]) and run metadata ([`RunInfo`]);
//! - the sweep (`sweep.rs`, `sequential.rs`): [`run_cells`], a study run in parallel
//!   (cells with a sequential rule block by block), cells handed over in order;
//! - rare events (`splitting.rs`): adaptive multilevel splitting for capsize
//!   probabilities of 10⁻⁶ to 10⁻⁹ ([`splitting::run_cell`]), each capsizing path
//!   replayable from its [`Lineage`].
//!
//! The crate writes no files and prints nothing.
//!
//! ```
//! use rollcore::{Study, SweepOptions, run_cells, studyfile};
//!
//! let text = r#"
//!     samples = 8
//!     [sim]
//!     dt = 0.01
//!     duration = 60.0
//!     [plant]
//!     beta = 0.1
//!     [wave]
//!     amplitude = [0.02, 0.2]
//!     omega = 0.9
//!     phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }
//!     [actuator]
//!     mass = 15.0
//!     arm = 3.0
//!     eccentricity = 1.0
//!     omega_max = 20.0
//!     torque_scale = 1e6
//!     [initial]
//!     alpha = 0.3
//!     [[gains]]
//!     name = "paper"
//!     k1 = 2.0
//!     k2 = 3.0
//! "#;
//! let study = Study::new(studyfile::spec_from_text(text, "study")?)?;
//! let mut capsize_probability = Vec::new();
//! run_cells(&study, 0..study.n_cells(), SweepOptions::default(), |cell| {
//!     capsize_probability.push(cell.summary.capsize_probability);
//!     Ok::<(), ()>(())
//! })
//! .map_err(|_| "the sweep stopped")?;
//! // The small wave is cancelled; the large one saturates the motor and capsizes the ship.
//! assert_eq!(capsize_probability[0], 0.0);
//! assert!(capsize_probability[1] > 0.5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod dist;
mod error;
mod kernel;
mod lane;
mod model;
mod normals;
mod replay;
mod results;
mod rng;
mod sample;
mod sequential;
pub mod splitting;
mod study;
pub mod subset;
mod sweep;
mod trig;

pub use dist::{Distribution, U_MAX, U_MIN, normal_cdf, normal_quantile};
pub use error::ParamError;
pub use kernel::{
    DIVERGENCE_LIMIT, Derivative, EndLanes, ExposureMetrics, Isa, Kernel, Lineage, NoObserver,
    Observer, OffMetrics, PathEnd, PathSpec, PointLanes, SampleMetrics, Score, Segment, Split,
    State, kick, kick_rk4_kick, rk4_step, run_path_observed, run_paths, simulate,
};
pub use lane::{Bools, F64s, F64x4, F64x8, Lane, Mask};
pub use model::actuator::{ActuatorResponse, MAX_TORQUE, UnbalancedMassActuator, saturate};
pub use model::actuator_dynamics::{ActuatorLimits, ActuatorModel};
pub use model::controller::{ControlMode, Gains, Law, Measurement, paper_law};
pub use model::hull::{
    DAVENPORT_KAPPA, Envelope, GUST_BAND_HI_HZ, GUST_BAND_LO_HZ, Gust, HullModel, HullParams,
    Modulation,
};
pub use model::markov_sea::{
    DEFAULT_FILTER_ORDER, FILTER_GAMMA_RANGE, FILTER_ORDERS, ShapingFilter,
};
pub use model::parametric::envelope_of;
pub use model::plant::{EscapePlant, INITIAL_LIMIT, InitialState};
pub use model::random_amplitude::{bin_variances, realize_random_amplitude};
pub use model::restoring::{
    GM_TOLERANCE, GzCurve, MAX_POLYNOMIAL_TERMS, MAX_TABLE_NODES, RestoringCurve, gz_curve,
};
pub use model::sea::{JONSWAP_GAMMA, MAX_COMPONENTS, SeaModel, SeaState, Spectrum};
pub use model::ship::{
    GRAVITY, PERIOD_TOLERANCE, ShipCurve, ShipData, ShipPlant, ShipScales, lever_of,
};
pub use model::wave::{RegularWave, WaveKind};
pub use model::white_noise::{diffusion, half_kick};
pub use model::wind::{davenport_density, gust_record};
pub use normals::normal_quantile_as241;
pub use replay::{PathChoice, ReplayError, ReplayedPath, replay_path};
pub use results::CellResult;
pub use results::rates::{ExposureSummary, LevelSummary, Rate};
pub use results::run_info::{FileRecord, RunInfo, ShardInfo};
pub use results::sampling::{SamplingRule, SamplingSummary, StopReason, Tally};
pub use results::stats::{CellSummary, OffSummary};
pub use results::trajectory::{Series, TRAJECTORY_COLUMNS, Trajectory, record, record_path};
pub use rng::{Purpose, Stream, philox4x32_10};
pub use sample::{
    DEFAULT_COMPONENTS, DEFAULT_SETTLING_BAND, ExposureSettings, MAX_LEVELS, ModelOptions,
    SampleExtras, SampleKey, SampleParams, SettlingBand, SimSettings, seconds_per_time_unit,
};
pub use study::{
    ActuatorSpec, Axis, BasinSpec, Cell, CellSamples, ControllerSpec, CurvePreset, CurveTable,
    Design, EnvelopeName, EnvelopeSea, EnvelopeSpec, EstimateSpec, ExposureSpec, GainSet, GustKind,
    GzSpec, IndexError, InitialSpec, MAX_AXIS_VALUES, MAX_TOTAL_SAMPLES, OutputSpec, Param,
    ParametricSpec, PlantSpec, RareMethod, RareSpec, RestoringSpec, SamplingSpec, ShipPreset,
    ShipSpec, SimSpec, Study, StudySpec, WaveSpec, WindSpec,
};
pub use sweep::{
    DEFAULT_SAMPLES_IN_FLIGHT, Delivery, MemoryEstimate, OpenCell, SweepOptions, SweepStop,
    available_memory, bytes_per_sample, memory_estimate, memory_shortfall, run_cells,
    run_cells_checkpointed, run_cells_prepared,
};

/// The output tables: every column of `summary.csv` and `samples.csv`, defined once.
pub mod columns {
    pub use crate::results::columns::*;
}

/// The table of study parameters, defined once.
pub mod params {
    pub use crate::study::params::*;
}

/// Study files: TOML text or a table → [`crate::StudySpec`], and `key=value`
/// overrides; shared by every front end so their messages agree.
pub mod studyfile {
    pub use crate::study::file::*;
}

/// Per-cell statistics: exact quantiles, Wilson intervals, the worst sample.
pub mod stats {
    pub use crate::results::stats::{Z95, quantile_sorted, wilson_interval, worst_sample};
}

/// Exact confidence intervals: Clopper–Pearson (a proportion) and Garwood (a Poisson
/// count), and the regularised incomplete beta and gamma functions behind them.
pub mod intervals {
    pub use crate::results::intervals::*;
}
