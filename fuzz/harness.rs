// The fuzz harness of study files, shared by the cargo-fuzz target
// (fuzz/fuzz_targets/config.rs) and its stable-Rust fallback, the mutation property test
// of tests/props.rs. It is `include!`d by both, so it holds items only (no inner
// attributes) and names everything by its full path.
//
// Any input: bytes → text (UTF-8, lossy) → TOML → `StudySpec` → `Study::new`, exactly as
// `rollcli` reads a study file without `--set`. No input may panic. A valid study must be
// self-consistent, and when it is tiny (at most 1e5 sample-steps in all) its first cell is
// run and its results must be finite and in range.

/// Largest study (cells × samples × steps) whose first cell the harness runs.
pub const RUN_LIMIT: f64 = 1e5;

/// How far one input got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// Not TOML, or not of the study schema.
    NotAStudy,
    /// A study the checks refuse.
    Invalid,
    /// A valid study too large to run here.
    Valid,
    /// A valid study whose first cell ran.
    Ran,
}

/// Runs one input through parsing, validation and (when tiny) one cell.
///
/// Panics, to be caught by the fuzzer, when a result breaks the core's guarantees.
pub fn check_config(data: &[u8]) -> Outcome {
    let text = String::from_utf8_lossy(data);
    let spec = match toml::from_str::<rollcore::StudySpec>(&text) {
        Ok(spec) => spec,
        Err(e) => {
            // The message is shown to users: formatting it must not panic.
            let _ = e.to_string();
            return Outcome::NotAStudy;
        }
    };
    let study = match rollcore::Study::new(spec) {
        Ok(study) => study,
        Err(e) => {
            let message = e.to_string();
            assert!(!message.is_empty(), "empty validation message");
            return Outcome::Invalid;
        }
    };
    let (n_cells, samples, steps) = (study.n_cells(), study.samples_per_cell(), study.run_steps());
    assert!(
        n_cells >= 1 && samples >= 1 && steps >= 1,
        "empty valid study"
    );
    let sample_steps = study.sample_steps();
    assert!(
        sample_steps.is_finite() && sample_steps >= 1.0,
        "sample_steps = {sample_steps}"
    );
    assert_eq!(
        study.run_steps(),
        study
            .sim()
            .validate()
            .expect("a valid study has valid settings")
    );
    let last = study.cell(n_cells - 1);
    assert!(last.gains < study.gain_sets().len(), "last cell {last:?}");
    assert_eq!(last.coords.len(), study.axes().len());
    let memory = rollcore::memory_estimate(&study, 1 << 16, true);
    assert!(
        memory.bytes.is_finite() && memory.bytes >= 0.0,
        "{memory:?}"
    );
    if sample_steps > RUN_LIMIT {
        return Outcome::Valid;
    }
    let sim = study.sim().clone();
    let duration = steps as f64 * sim.dt;
    let mut delivered = 0u64;
    let run = rollcore::run_cells(
        &study,
        0..1,
        rollcore::SweepOptions::default(),
        |cell: rollcore::CellResult| -> Result<(), ()> {
            delivered += 1;
            assert_eq!(cell.index, 0);
            assert_eq!(cell.metrics.len() as u64, samples);
            assert_eq!(cell.samples.params.len() as u64, samples);
            assert_eq!(
                cell.samples.draws.len(),
                samples as usize * study.dims().len()
            );
            for (p, m) in cell.samples.params.iter().zip(&cell.metrics) {
                check_sample_metrics(&sim, duration, p, m);
            }
            check_cell_summary(&cell.summary, samples);
            Ok(())
        },
    );
    assert!(run.is_ok(), "run_cells failed");
    assert_eq!(delivered, 1);
    Outcome::Ran
}

/// The guarantees of one sample's metrics (see `rollcore::SampleMetrics`).
pub fn check_sample_metrics(
    sim: &rollcore::SimSettings,
    duration: f64,
    p: &rollcore::SampleParams,
    m: &rollcore::SampleMetrics,
) {
    let ctx = || format!("{sim:?}\n{p:?}\n{m:?}");
    let floats = [
        m.peak_abs_alpha,
        m.rms_alpha,
        m.saturated_fraction,
        m.peak_omega,
        m.control_effort,
        m.run_time,
        m.final_alpha,
        m.final_rate,
        m.capsize_time.unwrap_or(0.0),
        m.settling_time.unwrap_or(0.0),
    ];
    assert!(
        floats.iter().all(|x| x.is_finite()),
        "non-finite output\n{}",
        ctx()
    );
    assert!(
        (0.0..=1.0).contains(&m.saturated_fraction),
        "saturated_fraction\n{}",
        ctx()
    );
    assert_eq!(
        m.saturated_fraction > 0.0,
        m.saturation_episodes > 0,
        "saturation episodes vs fraction\n{}",
        ctx()
    );
    assert!(
        m.run_time >= 0.0 && m.run_time <= duration,
        "run_time\n{}",
        ctx()
    );
    assert_eq!(m.settled, m.settling_time.is_some(), "settled\n{}", ctx());
    if let Some(t) = m.settling_time {
        assert!(
            0.0 <= t && t <= m.run_time,
            "settling_time outside [0, run_time]\n{}",
            ctx()
        );
        assert!(m.run_time - t >= sim.settling_dwell, "dwell\n{}", ctx());
        assert!(!m.capsized && !m.diverged, "settled and stopped\n{}", ctx());
    }
    assert_eq!(m.capsized, m.capsize_time.is_some(), "capsized\n{}", ctx());
    if let Some(t) = m.capsize_time {
        assert!(t >= 0.0 && t <= duration, "capsize_time\n{}", ctx());
        assert_eq!(m.run_time, t, "run_time of a capsize\n{}", ctx());
    }
    assert!(
        !(m.capsized && m.diverged),
        "capsized and diverged\n{}",
        ctx()
    );
    if !m.capsized && !m.diverged {
        assert_eq!(m.run_time, duration, "full run\n{}", ctx());
    }
    assert!(
        m.peak_omega >= 0.0 && m.peak_omega <= p.actuator.omega_max,
        "peak_omega above omega_max\n{}",
        ctx()
    );
    assert!(
        m.peak_abs_alpha >= p.initial.alpha.abs(),
        "peak below the start\n{}",
        ctx()
    );
    // RMS over the sample points ≤ their peak, to the round-off of the sum.
    assert!(
        m.rms_alpha >= 0.0 && m.rms_alpha <= m.peak_abs_alpha * (1.0 + 1e-9),
        "rms above peak\n{}",
        ctx()
    );
    assert!(m.control_effort >= 0.0, "effort\n{}", ctx());
    // A stopped run keeps its last state, which passed the stop checks.
    assert!(
        m.final_alpha <= sim.capsize_threshold,
        "final alpha\n{}",
        ctx()
    );
}

/// The guarantees of a cell's summary of `n` samples.
pub fn check_cell_summary(s: &rollcore::CellSummary, n: u64) {
    let ctx = || format!("{s:?}");
    assert_eq!(s.n, n, "{}", ctx());
    assert!(s.capsized <= n && s.diverged <= n, "{}", ctx());
    let unit = |x: f64| x.is_finite() && (0.0..=1.0).contains(&x);
    for x in [
        s.capsize_probability,
        s.capsize_ci_low,
        s.capsize_ci_high,
        s.settled_fraction,
        s.saturated_fraction_mean,
        s.saturated_fraction_p90,
        s.saturated_fraction_max,
    ] {
        assert!(unit(x), "fraction outside [0, 1]: {x}\n{}", ctx());
    }
    assert!(
        s.capsize_ci_low <= s.capsize_probability && s.capsize_probability <= s.capsize_ci_high,
        "Wilson interval does not bracket the estimate\n{}",
        ctx()
    );
    assert!(
        s.saturated_fraction_p90 <= s.saturated_fraction_max,
        "{}",
        ctx()
    );
    assert!(s.peak_omega_p99 <= s.peak_omega_max, "{}", ctx());
    let q = [
        s.settling_p50,
        s.settling_p90,
        s.settling_p99,
        s.settling_max,
    ];
    let settled = s.settled_fraction > 0.0;
    assert!(
        q.iter().all(|x| x.is_some() == settled) && s.settling_mean.is_some() == settled,
        "settling statistics present iff some sample settled\n{}",
        ctx()
    );
    if let [Some(p50), Some(p90), Some(p99), Some(max)] = q {
        assert!(
            p50 <= p90 && p90 <= p99 && p99 <= max && p50 >= 0.0,
            "settling quantiles out of order\n{}",
            ctx()
        );
    }
    for x in [
        s.saturation_episodes_mean,
        s.peak_omega_p99,
        s.peak_omega_max,
        s.peak_alpha_p99,
        s.rms_alpha_mean,
        s.control_effort_mean,
        s.settling_mean.unwrap_or(0.0),
    ] {
        assert!(x.is_finite() && x >= 0.0, "{x}\n{}", ctx());
    }
}
