//! Random valid and extreme inputs: no panic, finite and consistent metrics, the same bits on every ISA.

// Each property keeps its cases small (≤ 2 time units, dt ≥ 1e-3, at most 40 samples) so
// that the module runs in seconds; the extremes run what is expensive on a single sample
// or with a handful of steps per sample. The fuzz harness of study files lives in
// fuzz/harness.rs, shared with the cargo-fuzz target; here its stable-Rust fallback feeds
// it mutations of the example and bad study files (scripts/fuzz.sh runs it for longer).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crate::support;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use rollcore::Isa;
use rollcore::{
    CellResult, ControlMode, EscapePlant, F64x4, Gains, InitialState, RegularWave, SampleMetrics,
    SampleParams, SettlingBand, SimSettings, Study, StudySpec, SweepOptions,
    UnbalancedMassActuator, run_cells,
};

/// Runs `cases` mutated inputs through the fuzz harness (repeatedly until `seconds` have
/// passed, when given) and returns how many reached each outcome.
fn env_cases() -> Option<u32> {
    std::env::var("PROPTEST_CASES").ok()?.parse().ok()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

mod harness {
    include!("../../fuzz/harness.rs");
}

use harness::{Outcome, check_cell_summary, check_config, check_sample_metrics};

/// `cases` cases (or `PROPTEST_CASES`, as proptest itself reads it), no regression files
/// written into the source tree.
fn config(cases: u32) -> Config {
    Config {
        cases: env_cases().unwrap_or(cases),
        failure_persistence: None,
        ..Config::default()
    }
}

// ----------------------------------------------------------------------------------------
// Strategies: random valid settings and samples
// ----------------------------------------------------------------------------------------

/// 10^e for e uniform in [lo, hi]: log-uniform, clamped to [10^lo, 10^hi].
fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(move |e| 10f64.powf(e).clamp(10f64.powf(lo), 10f64.powf(hi)))
}

/// Valid settings: dt in [1e-3, 0.02], 2 to 2000 steps of at most 2 time units, any band,
/// dwell, capsize threshold in [1, 10], continuous or sampled control.
fn sim_strategy() -> impl Strategy<Value = SimSettings> {
    (1e-3f64..=0.02)
        .prop_flat_map(|dt| {
            let max_steps = ((2.0 / dt).floor() as u64).clamp(2, 2000);
            (Just(dt), 2u64..=max_steps)
        })
        .prop_flat_map(|(dt, steps)| {
            let duration = steps as f64 * dt;
            let band = prop_oneof![
                log_uniform(-4.0, 0.0).prop_map(SettlingBand::Absolute),
                log_uniform(-3.0, 0.0).prop_map(SettlingBand::Relative),
            ];
            let dwell = prop_oneof![Just(0.0), (0.0..=1.0f64).prop_map(move |f| f * duration)];
            let control = prop_oneof![
                Just(ControlMode::Continuous),
                (1u64..=20).prop_map(move |k| ControlMode::Sampled {
                    period: k as f64 * dt
                }),
            ];
            (band, dwell, 1.0f64..=10.0, control).prop_map(
                move |(settling, settling_dwell, capsize_threshold, control)| SimSettings {
                    dt,
                    duration,
                    settling,
                    settling_dwell,
                    capsize_threshold,
                    capsize_threshold_negative: None,
                    control,
                    ..SimSettings::new(dt, duration)
                },
            )
        })
}

/// A valid sample for step dt: β in [−0.5, 2] and gains in [−0.5, 10]² (any, as with
/// allow_unstable), F in [0, 1e3], Ω in [0, 50] with Ω dt ≤ 0.2, an estimate that may
/// differ from the truth, ω_max in [1e-6, 1e3], torque_scale in [1e-3, 1e6], initial state
/// within ±0.9.
fn sample_strategy(dt: f64) -> impl Strategy<Value = SampleParams> {
    let omega_top = (0.2 / dt).min(50.0);
    let amplitude = || prop_oneof![Just(0.0), 0.0..=2.0f64, 0.0..=1e3f64];
    let omega = move || prop_oneof![Just(0.0), 0.0..=omega_top];
    let ramp = || prop_oneof![Just(0.0), 0.0..=3.0f64];
    let wave = (amplitude(), omega(), -10.0..=10.0f64, ramp()).prop_map(
        |(amplitude, omega, phase, ramp_time)| RegularWave {
            amplitude,
            omega,
            phase,
            ramp_time,
        },
    );
    let estimate = prop_oneof![
        Just(None),
        (amplitude(), omega(), -10.0..=10.0f64, ramp()).prop_map(Some),
    ];
    let wave_pair = (wave, estimate).prop_map(|(w, e)| {
        let est = match e {
            None => w,
            Some((amplitude, omega, phase, ramp_time)) => RegularWave {
                amplitude,
                omega,
                phase,
                ramp_time,
            },
        };
        (w, est)
    });
    let actuator = (
        log_uniform(-1.0, 2.0),
        log_uniform(-1.0, 1.0),
        log_uniform(-2.0, 0.5),
        log_uniform(-6.0, 3.0),
        log_uniform(-3.0, 6.0),
    )
        .prop_map(|(mass, arm, eccentricity, omega_max, torque_scale)| {
            UnbalancedMassActuator {
                mass,
                arm,
                eccentricity,
                omega_max,
                torque_scale,
            }
        });
    (
        -0.5..=2.0f64,
        wave_pair,
        (-0.5..=10.0f64, -0.5..=10.0f64),
        actuator,
        (-0.9..=0.9f64, -0.9..=0.9f64),
    )
        .prop_map(
            |(beta, (wave, estimate), (k1, k2), actuator, (alpha, rate))| SampleParams {
                plant: EscapePlant { beta },
                wave,
                estimate,
                gains: Gains { k1, k2 },
                actuator,
                initial: InitialState { alpha, rate },
                extras: Default::default(),
            },
        )
}

/// Settings and a batch of 1 to 39 samples (tails of every lane width).
fn batch_strategy() -> impl Strategy<Value = (SimSettings, Vec<SampleParams>)> {
    sim_strategy().prop_flat_map(|sim| {
        (
            Just(sim.clone()),
            proptest::collection::vec(sample_strategy(sim.dt), 1..40),
        )
    })
}

/// The instruction sets this CPU runs (those it lacks are printed once, as skipped).
fn available_isas() -> impl Iterator<Item = Isa> {
    static ISAS: OnceLock<Vec<Isa>> = OnceLock::new();
    ISAS.get_or_init(|| support::available_isas("props: every path"))
        .clone()
        .into_iter()
}

/// Runs the batch on the scalar path, checks every sample and every other path.
fn check_batch(sim: &SimSettings, params: &[SampleParams]) -> Result<(), TestCaseError> {
    let steps = sim
        .validate()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(steps, sim.run_steps());
    for p in params {
        prop_assert!(p.validate(true).is_ok(), "{:?}", p.validate(true));
    }
    let duration = steps as f64 * sim.dt;
    prop_assert!((duration - sim.duration).abs() <= 1e-12 * sim.duration);
    let reference = support::simulate_on(Isa::Scalar, sim, params);
    prop_assert_eq!(reference.len(), params.len());
    for (p, m) in params.iter().zip(&reference) {
        check_sample_metrics(sim, duration, p, m);
    }
    for isa in available_isas() {
        prop_assert!(
            support::simulate_on(isa, sim, params) == reference,
            "{:?} differs from the scalar path",
            isa
        );
    }
    prop_assert!(
        support::simulate::<F64x4>(sim, params) == reference,
        "F64x4"
    );
    Ok(())
}

proptest! {
    #![proptest_config(config(128))]

    /// Random valid samples: every guarantee of the metrics holds, on every path.
    #[test]
    fn random_valid_samples_give_consistent_metrics_on_every_path(
        (sim, params) in batch_strategy()
    ) {
        check_batch(&sim, &params)?;
    }

    /// One sample, recorded: the same metrics bit for bit, and a finite trajectory of the
    /// points the run went through.
    #[test]
    fn a_recorded_sample_has_the_batch_metrics(
        (sim, p, every) in sim_strategy()
            .prop_flat_map(|sim| (Just(sim.clone()), sample_strategy(sim.dt), 1u64..=50))
    ) {
        let batch = support::simulate_on(Isa::Scalar, &sim, &[p])[0];
        let (m, traj) = support::record(&sim, &p, every);
        prop_assert_eq!(m, batch);
        let steps = sim.run_steps();
        check_sample_metrics(&sim, steps as f64 * sim.dt, &p, &m);
        let columns = [&traj.t, &traj.alpha, &traj.rate, &traj.moment, &traj.u_cmd, &traj.u,
            &traj.omega, &traj.sign_a];
        prop_assert!(columns.iter().all(|c| c.len() == traj.len()));
        prop_assert_eq!(traj.saturated.len(), traj.len());
        prop_assert!(columns.iter().all(|c| c.iter().all(|x| x.is_finite())));
        prop_assert!(traj.t.windows(2).all(|w| w[0] < w[1]));
        prop_assert!(traj.omega.iter().all(|&w| (0.0..=p.actuator.omega_max).contains(&w)));
        prop_assert_eq!(traj.alpha.first().copied(), Some(p.initial.alpha));
        // The kept points n = 0, every, 2 every, ... < steps, then the run's last point.
        if !m.diverged {
            prop_assert_eq!(traj.t.last().copied(), Some(m.run_time));
        }
        if !m.capsized && !m.diverged {
            prop_assert_eq!(traj.len() as u64, steps.div_ceil(every) + 1);
        }
    }
}

/// The sample strategy is not degenerate: over a few hundred batches it reaches every
/// verdict (settled, capsized, neither) and both saturated and unsaturated runs.
#[test]
fn random_valid_samples_reach_every_verdict() {
    use std::cell::Cell;
    let counts: [Cell<u32>; 6] = Default::default();
    let bump = |i: usize| counts[i].set(counts[i].get() + 1);
    let fixed = Config {
        cases: 200,
        ..config(200)
    };
    TestRunner::new(fixed)
        .run(&batch_strategy(), |(sim, params)| {
            for m in support::simulate_on(Isa::detect(), &sim, &params) {
                bump(if m.settled {
                    0
                } else if m.capsized {
                    1
                } else {
                    2
                });
                bump(if m.saturated_fraction > 0.0 { 3 } else { 4 });
                if m.settled && m.settling_time.is_some_and(|t| t > 0.0) {
                    bump(5);
                }
            }
            Ok(())
        })
        .expect("runs");
    let c = counts.map(Cell::into_inner);
    eprintln!(
        "verdicts: {} settled, {} capsized, {} neither; {} saturated, {} not; {} settled after t = 0",
        c[0], c[1], c[2], c[3], c[4], c[5]
    );
    assert!(c.iter().all(|&n| n > 0), "{c:?}");
}

mod extremes;
mod fuzz;
mod studies;
