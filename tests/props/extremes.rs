//! Extreme inputs: each must finish quickly without a panic, with finite, consistent results.

use super::*;

// ----------------------------------------------------------------------------------------
// Extremes: each must finish quickly without a panic, with finite, consistent results
// ----------------------------------------------------------------------------------------

fn paper(beta: f64, omega: f64, amplitude: f64) -> SampleParams {
    SampleParams::paper_case(beta, omega, amplitude)
}

/// Runs `params` on every path, checks them, and returns the scalar metrics.
fn run_checked(sim: &SimSettings, params: &[SampleParams]) -> Vec<SampleMetrics> {
    let steps = sim.validate().expect("valid settings");
    for p in params {
        p.validate(true).expect("valid sample");
    }
    let reference = support::simulate_on(Isa::Scalar, sim, params);
    for (p, m) in params.iter().zip(&reference) {
        check_sample_metrics(sim, steps as f64 * sim.dt, p, m);
    }
    for isa in available_isas() {
        assert_eq!(support::simulate_on(isa, sim, params), reference, "{isa:?}");
    }
    reference
}

#[test]
fn extreme_zero_and_negative_damping_run_to_a_verdict() {
    // Long enough for β = −0.1 to pump the roll out of the well (amplitude × e^{0.05 t}).
    let sim = SimSettings::new(1e-3, 60.0);
    let mut params = Vec::new();
    for beta in [0.0, -0.1, -0.5, -2.0, -10.0] {
        // Open loop (no torque at all): β ≤ 0 keeps or pumps the energy.
        let mut open = paper(beta, 1.0, 0.0);
        open.actuator.omega_max = 1e-200;
        params.push(open);
        // The paper's gains: β + k1 > 0 still holds down to β = −2 (k1 = 2).
        params.push(paper(beta, 1.0, 0.5));
        // Gains that leave the closed loop undamped (β + k1 ≤ 0).
        let mut g = paper(beta, 1.0, 0.5);
        g.gains = Gains { k1: -beta, k2: 3.0 };
        params.push(g);
        let mut g = paper(beta, 1.0, 0.5);
        g.gains = Gains {
            k1: -beta - 1.0,
            k2: 3.0,
        };
        params.push(g);
    }
    let m = run_checked(&sim, &params);
    // β = 0, no torque, from (0.3, 0): energy 0.036 < 1/6 is conserved, the ship rolls
    // forever without capsizing or settling.
    assert!(
        !m[0].capsized && !m[0].settled && !m[0].diverged,
        "{:?}",
        m[0]
    );
    // β < 0 open loop: negative damping pumps energy until the ship capsizes.
    for i in [4, 8, 12, 16] {
        assert!(m[i].capsized, "{:?}", params[i]);
    }
    // The controller keeps β + k1 > 0 for β ≥ −0.5: it still settles.
    for i in [1, 5, 9] {
        assert!(m[i].settled, "{:?}", m[i]);
    }
    // β + k1 = 0 with the controller: the undamped loop (16) rolls on at 0.3.
    for i in [2, 6, 10, 14, 18] {
        assert!(
            !m[i].settled && !m[i].capsized && !m[i].diverged,
            "{:?}",
            m[i]
        );
    }
    // β + k1 < 0 with the controller: an unstable closed loop, it never settles.
    for i in [3, 7, 11, 15, 19] {
        assert!(!m[i].settled, "{:?}", m[i]);
    }
}

#[test]
fn extreme_wave_far_beyond_the_actuator_capsizes_saturated() {
    let sim = SimSettings::new(1e-3, 5.0);
    let mut params = Vec::new();
    for (amplitude, omega) in [(1e6, 1.0), (1e6, 50.0), (1e3, 0.0), (1e6, 0.5)] {
        let mut p = paper(0.5, omega, amplitude);
        p.wave.phase = 1.0;
        p.estimate = p.wave;
        p.actuator.omega_max = 0.15; // |u| ≤ 2.025
        params.push(p);
    }
    let m = run_checked(&sim, &params);
    for (p, m) in params.iter().zip(&m) {
        assert!(m.capsized, "{p:?}\n{m:?}");
        assert!(m.saturated_fraction > 0.9, "{m:?}");
        assert!(m.capsize_time.is_some_and(|t| t < 0.1), "{m:?}");
        let w = p.actuator.omega_max;
        assert!((m.peak_omega - w).abs() <= 4.0 * f64::EPSILON * w, "{m:?}");
    }
}

#[test]
fn extreme_top_speeds_huge_and_tiny() {
    let sim = SimSettings::new(1e-3, 10.0);
    let mut huge = paper(1.0, 15.0, 1.0);
    huge.actuator.omega_max = 1e6;
    huge.actuator.torque_scale = 1e6; // 2 m |A| B ω² / scale = 9e7: finite
    let mut huger = huge;
    huger.actuator.omega_max = 1e69; // 9e139 plant units: just within the 1e140 bound
    huger.actuator.torque_scale = 1.0;
    let mut tiny = paper(0.5, 1.0, 0.0);
    tiny.actuator.omega_max = 1e-9; // 9e-17 plant units: no control to speak of
    let mut tiny_waves = paper(0.5, 1.0, 0.05);
    tiny_waves.actuator.omega_max = 1e-9;
    let params = [huge, huger, tiny, tiny_waves];
    let m = run_checked(&sim, &params);
    // Huge: never saturated, settles as the paper says.
    for m in &m[..2] {
        assert!(m.settled && m.saturated_fraction == 0.0, "{m:?}");
    }
    // Tiny: the uncontrolled, damped plant, saturated almost all the time; it still decays
    // from (0.3, 0) without a wave, and its rotor never exceeds 1e-9.
    assert!(
        m[2].saturated_fraction > 0.99 && m[2].peak_omega <= 1e-9,
        "{:?}",
        m[2]
    );
    assert!(!m[3].capsized, "{:?}", m[3]);
}

/// A valid but enormous actuator and wave: u_max = 90 · (1e100)² = 9e201 plant units is
/// finite, so `validate` and `Study::new` accept it, and F = F̂ = 1e160 (any finite F ≥ 0
/// is accepted). The controller commands |u| ≈ 1e160 < u_max, and u² = 1e320 overflows.
fn huge_torque_sample() -> SampleParams {
    let mut p = paper(0.5, 1.0, 1e160);
    p.wave.phase = 1.0;
    p.estimate = p.wave;
    p.actuator.omega_max = 1e100;
    p
}

/// A torque bound beyond 1e140 (where u² summed over many steps could overflow) is
/// refused, in the core and in a study file; at the bound itself, with a wave of 1e160
/// driving the command far past it, every output is finite.
#[test]
fn extreme_huge_torque_is_refused_beyond_the_bound_and_finite_at_it() {
    let sim = SimSettings::new(1e-3, 1.0);
    let p = huge_torque_sample();
    assert!(sim.validate().is_ok());
    let e = p
        .validate(false)
        .expect_err("a torque bound of 9e201 is refused");
    assert!(e.to_string().contains("actuator.omega_max"), "{e}");
    let mut at_bound = p;
    at_bound.actuator.omega_max = (rollcore::MAX_TORQUE / 90.0).sqrt() * (1.0 - 1e-15);
    assert!(at_bound.validate(false).is_ok());
    for isa in support::available_isas("extremes: the largest torque bound") {
        let m = support::simulate_on(isa, &sim, &[at_bound])[0];
        assert!(
            m.control_effort.is_finite() && m.peak_omega.is_finite(),
            "{isa:?}: {m:?}"
        );
        assert!(m.peak_omega <= at_bound.actuator.omega_max, "{m:?}");
    }
}

#[test]
fn extreme_smallest_steps() {
    // dt has no lower bound but steps ≤ 1e12: the smallest positive doubles, with 1000
    // steps. The wave and the closed loop barely move, and nothing may break.
    for dt in [5e-324, f64::MIN_POSITIVE, 1e-300, 1e-12] {
        let sim = SimSettings::new(dt, 1000.0 * dt);
        let mut p = paper(0.5, 50.0, 1.0);
        p.wave.ramp_time = 1e-300;
        p.estimate = p.wave;
        let mut sampled = sim.clone();
        sampled.control = ControlMode::Sampled { period: 10.0 * dt };
        sampled.settling = SettlingBand::Relative(0.5);
        sampled.settling_dwell = 500.0 * dt;
        for s in [sim, sampled] {
            let m = run_checked(&s, &[p])[0];
            assert!(!m.capsized && !m.diverged && !m.settled, "{dt:e}: {m:?}");
        }
    }
    // Through a study file: 1e12 steps is the largest count accepted.
    let text = std::fs::read_to_string(repo().join("tests/bad_configs/dt_zero.toml"))
        .expect("seed")
        .replace("dt = 0.0", "dt = 1e-12");
    let study = Study::new(toml::from_str(&text).expect("toml")).expect("valid");
    assert_eq!(study.run_steps(), 1_000_000_000_000);
    assert_eq!(study.sample_steps(), 4e12);
}

#[test]
fn extreme_ten_million_steps_in_one_sample() {
    let sim = SimSettings::new(1e-6, 10.0);
    let p = paper(1.0, 15.0, 1.0);
    let start = Instant::now();
    let m = support::simulate_on(Isa::Scalar, &sim, &[p])[0];
    let took = start.elapsed();
    eprintln!("10^7 steps, one sample, scalar: {took:.2?}");
    assert_eq!(sim.run_steps(), 10_000_000);
    check_sample_metrics(&sim, sim.run_steps() as f64 * sim.dt, &p, &m);
    // β = 1, k = (2, 3): the closed loop (16) settles at its closed form's last entry into
    // the band (1.63 time units), within the derived bound: rounding over 10^7 steps,
    // N ε (1 + F) ≈ 4e-9 in α, over the entry slope ≈ 0.015, and interpolation h²/8.
    let osc = crate::oracles::Oscillator::of(&p);
    let (err, tol) = crate::oracles::check_settling(
        m.settling_time,
        &osc,
        0.01,
        sim.dt,
        sim.run_steps(),
        p.wave.amplitude,
    );
    eprintln!("settling {:?}: err {err:.3e} ≤ {tol:.3e}", m.settling_time);
    // A step loop that did more than constant work per step would show here: the run
    // takes about 0.3 s in the test profile (3e7 steps/s, scalar), so 60 s is a margin of
    // two hundred, wide enough for a loaded shared machine.
    assert!(took < Duration::from_secs(60), "{took:?}");
}

/// The study of `tests/bad_configs/dt_zero.toml` made valid, with `edits` applied.
fn small_study(edits: &[(&str, &str)]) -> Study {
    let mut text = std::fs::read_to_string(repo().join("tests/bad_configs/dt_zero.toml"))
        .expect("seed")
        .replace("dt = 0.0", "dt = 0.01");
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    Study::new(toml::from_str(&text).expect("toml")).expect("valid")
}

#[test]
fn extreme_a_single_sample() {
    let study = small_study(&[
        ("samples = 4", "samples = 1"),
        ("duration = 1.0", "duration = 5.0"),
    ]);
    let mut n = 0;
    run_cells(
        &study,
        0..1,
        SweepOptions::default(),
        |c: CellResult| -> Result<(), ()> {
            n += 1;
            let m = c.metrics[0];
            let s = &c.summary;
            check_cell_summary(s, 1);
            assert!(m.settled && !m.capsized, "{m:?}");
            let t = m.settling_time;
            assert_eq!(
                [
                    s.settling_p50,
                    s.settling_p90,
                    s.settling_p99,
                    s.settling_max,
                    s.settling_mean
                ],
                [t; 5]
            );
            assert_eq!((s.capsize_ci_low, s.capsize_probability), (0.0, 0.0));
            // Wilson with n = 1, none capsized: the upper bound is z²/(1 + z²) exactly,
            // z = Φ⁻¹(0.975) = 1.959963984540054 (tables): 0.7934...; a few roundings
            // of a value below 1 apart.
            let z: f64 = 1.959963984540054;
            let upper = z * z / (1.0 + z * z);
            assert!(
                (s.capsize_ci_high - upper).abs() <= 8.0 * f64::EPSILON,
                "{s:?} vs {upper}"
            );
            assert_eq!(
                (s.peak_omega_p99, s.peak_omega_max),
                (m.peak_omega, m.peak_omega)
            );
            Ok(())
        },
    )
    .expect("run");
    assert_eq!(n, 1);
}

/// Resident set size of this process, in bytes (Linux; None elsewhere).
fn rss_bytes() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Set in the child process that runs the million-cell sweep alone.
const MILLION_CELLS_CHILD: &str = "ROLLSTAB_PROPS_MILLION_CELLS_CHILD";

/// VmHWM (peak resident set) of this process, in bytes (Linux; None elsewhere).
fn peak_rss_bytes() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// 10^6 cells through `run_cells`, each dropped on delivery: the sweep holds one chunk of
/// cells at a time, never the study. It runs in a child process of its own (this test
/// binary, filtered to this test), so that its memory is not mixed with other tests'.
#[test]
fn extreme_a_million_cells_stream_through_in_bounded_memory() {
    if std::env::var_os(MILLION_CELLS_CHILD).is_some() {
        million_cells();
        return;
    }
    // The test's own path, as the test harness names it (without the crate's name).
    let name = format!(
        "{}::extreme_a_million_cells_stream_through_in_bounded_memory",
        module_path!().split_once("::").map_or("", |(_, rest)| rest)
    );
    let out = std::process::Command::new(std::env::current_exe().expect("test binary"))
        .args(["--exact", &name, "--nocapture", "--test-threads=1"])
        .env(MILLION_CELLS_CHILD, "1")
        .output()
        .expect("child");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprint!("{stderr}");
    assert!(out.status.success(), "child failed:\n{stderr}");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("1 passed"),
        "the child ran no test"
    );
}

fn million_cells() {
    // 1000 × 1000 grid × 1 sample × 10 steps.
    let study = small_study(&[
        ("samples = 4", "samples = 1"),
        ("duration = 1.0", "duration = 0.1"),
        (
            "amplitude = 1.0",
            "amplitude = { from = 0.0, to = 1.0, steps = 1000 }",
        ),
        (
            "omega = 2.0",
            "omega = { from = 0.5, to = 2.0, steps = 1000 }",
        ),
    ]);
    assert_eq!(
        (study.n_cells(), study.samples_per_cell(), study.run_steps()),
        (1_000_000, 1, 10)
    );
    let start = Instant::now();
    let mut delivered = 0u64;
    let mut rss_early = None;
    let mut rss_late = None;
    let mut capsized = 0u64;
    run_cells(
        &study,
        0..study.n_cells(),
        SweepOptions::default(),
        |c: CellResult| -> Result<(), ()> {
            assert_eq!(c.index, delivered);
            delivered += 1;
            capsized += c.summary.capsized;
            if delivered == 200_000 {
                rss_early = rss_bytes();
            }
            if delivered == 999_999 {
                rss_late = rss_bytes();
            }
            // `c` is dropped here: nothing of a cell outlives its delivery.
            Ok(())
        },
    )
    .expect("run");
    let took = start.elapsed();
    let peak = peak_rss_bytes();

    assert_eq!(delivered, 1_000_000);
    assert_eq!(capsized, 0);
    // Memory is held per chunk of cells, not per study. A cell in flight holds at least
    // its CellResult and, on the heap, its sample's parameters and metrics: all 10^6
    // cells at once would take at least 10^6 times that (1.1 GB today). 8e5 more cells
    // delivered must not grow the process by a fraction of that, and the peak (two
    // chunks of 65 536 cells in flight, the thread pool, the binary) must stay far below
    // it: under half.
    let per_cell = std::mem::size_of::<CellResult>()
        + std::mem::size_of::<rollcore::SampleParams>()
        + std::mem::size_of::<rollcore::SampleMetrics>();
    let all_cells = 1e6 * per_cell as f64;
    eprintln!(
        "10^6 cells: {took:.2?}, RSS {:.0} MB after 2e5 cells, {:.0} MB after 1e6, peak {:.0} MB; all cells at least {:.0} MB",
        rss_early.unwrap_or(0.0) / 1e6,
        rss_late.unwrap_or(0.0) / 1e6,
        peak.unwrap_or(0.0) / 1e6,
        all_cells / 1e6
    );
    if let (Some(a), Some(b), Some(peak)) = (rss_early, rss_late, peak) {
        assert!(
            b - a < 0.2 * all_cells,
            "RSS grew from {a:e} to {b:e} bytes (all cells: {all_cells:e})"
        );
        assert!(
            peak < 0.5 * all_cells,
            "peak RSS {peak:e} bytes, all cells {all_cells:e} ({per_cell} bytes each)"
        );
    }
    assert!(took < Duration::from_secs(60), "{took:?}");
}

/// Bug: a study file of 600 bytes puts ten keys on grids of 10^7 values (the most one axis
/// may have). `Study::new` refuses it (10^70 cells), but only after building every axis:
/// 4.2 s and 863 MB of RSS for `rollcli validate` in release (10 axes; 15 axes take
/// ~1.3 GB). Expected: refused from the axis lengths before any axis is built.
#[test]
fn extreme_a_huge_grid_is_refused_without_building_it() {
    let grid = "{ from = 0.1, to = 0.2, steps = 10000000 }";
    let mut edits: Vec<(String, String)> = [
        "beta = 0.5",
        "amplitude = 1.0",
        "omega = 2.0",
        "mass = 15.0",
        "arm = 3.0",
        "eccentricity = 1.0",
        "omega_max = 10.0",
        "alpha = 0.3",
        "rate = 0.0",
    ]
    .iter()
    .map(|kv| {
        let key = kv.split(" = ").next().unwrap_or_default();
        (kv.to_string(), format!("{key} = {grid}"))
    })
    .collect();
    edits.push((
        "phase = { dist = \"uniform\", low = 0.0, high = 6.283185307179586 }".into(),
        format!("phase = {grid}"),
    ));
    let mut text = std::fs::read_to_string(repo().join("tests/bad_configs/dt_zero.toml"))
        .expect("seed")
        .replace("dt = 0.0", "dt = 0.01");
    for (from, to) in &edits {
        text = text.replacen(from.as_str(), to, 1);
    }
    let spec: StudySpec = toml::from_str(&text).expect("toml");
    // Counted, not timed: one axis of 10^7 values alone is 80 MB, and the bug built all
    // ten (863 MB). Refusing from the axis lengths allocates only the message and the
    // spec's own small tables: far below one axis.
    let before = support::allocated_by_this_thread();
    let e = Study::new(spec).expect_err("10^70 cells");
    let allocated = support::allocated_by_this_thread() - before;
    assert!(e.to_string().contains("at most 1e12 samples in all"), "{e}");
    assert!(
        allocated < 8_000_000,
        "refused after allocating {allocated} bytes: an axis was built"
    );
}

/// Bug (minor): a grid's last value is computed as from + (to − from) · 1, which can round
/// one ulp past `to`. `initial.rate = { from = -827332.5058967638, to = 1e6, steps = 2 }`
/// is accepted (both ends within ±1e6), yet its last value is 1000000.0000000001, so the
/// study's own samples fail `SampleParams::validate`, and the axis value written to
/// summary.csv is not the `to` the user wrote. Expected: the last value is exactly `to`
/// (as numpy.linspace does).
#[test]
fn extreme_a_range_ends_exactly_at_to() {
    let study = small_study(&[(
        "rate = 0.0",
        "rate = { from = -827332.5058967638, to = 1e6, steps = 2 }",
    )]);
    let last = study.cell_samples(study.n_cells() - 1).params[0];
    assert_eq!(study.axes()[0].values[1], 1e6);
    assert!(last.validate(false).is_ok(), "{:?}", last.validate(false));
}
