//! The options beyond the paper against independent oracles: closed forms, the kernel's
//! own definitions evaluated by hand, conservation, and equivalences between options.

// Tolerances are derived in comments; ε = f64::EPSILON.

use crate::support::{self, run_study as run, study};
use rollcore::Isa;
use rollcore::SeaState;
use rollcore::{SampleMetrics, Study};

const EPS: f64 = f64::EPSILON;

/// A study of one regular wave with `extra` TOML appended to the given tables.
fn text(sim: &str, wave: &str, controller: &str, actuator: &str, rest: &str) -> String {
    format!(
        r#"
seed = 42
samples = 8
{rest}
[sim]
dt = 0.001
duration = 20.0
{sim}
[plant]
beta = 0.2
[wave]
{wave}
[controller]
{controller}
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
torque_scale = 1.0e6
{actuator}
"#
    )
}

const GAINS: &str = "[[gains]]\nname = \"g\"\nk1 = 2.0\nk2 = 3.0\n";

// ----------------------------------------------------------------------------------------
// The stabilizer off
// ----------------------------------------------------------------------------------------

/// With u = 0 and a small wave, the roll is the linear forced oscillator
/// α'' + β α' + α = F sin Ω t plus the O(α²) term. Started on the linear steady state
/// α_p(t) = A sin(Ω t − ψ), A = F / √((1 − Ω²)² + (β Ω)²), ψ = atan2(β Ω, 1 − Ω²), the
/// run must give the RMS of α_p over its sample points.
#[test]
fn uncontrolled_small_wave_has_the_linear_resonance_rms() {
    let (beta, f, omega): (f64, f64, f64) = (0.2, 1e-3, 0.8);
    let a = f / ((1.0 - omega * omega).powi(2) + (beta * omega).powi(2)).sqrt();
    let psi = (beta * omega).atan2(1.0 - omega * omega);
    let (a0, r0) = (-a * psi.sin(), a * omega * psi.cos());
    let s = study(&format!(
        r#"
samples = 1
[sim]
dt = 0.001
duration = 200.0
[plant]
beta = {beta}
[wave]
amplitude = {f}
omega = {omega}
[controller]
law = "off"
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 10.0
[initial]
alpha = {a0:e}
rate = {r0:e}
"#
    ));
    let m = &run(&s)[0].metrics[0];
    let n = s.run_steps();
    let sum_sq: f64 = (0..=n)
        .map(|k| (a * (omega * k as f64 * 0.001 - psi).sin()).powi(2))
        .sum();
    let want = (sum_sq / (n + 1) as f64).sqrt();
    // The quadratic term adds a mean shift and a 2Ω harmonic of size O(A²), orthogonal to
    // the fundamental: RMS² changes by O(A⁴) and the homogeneous transient it excites
    // (amplitude O(A²)) by a cross term O(A³ / (T |1 − Ω|)); relative to A² both are below
    // A / 10 ≈ 2.5e-4 here. RK4's error at h = 1e-3 is ~1e-13.
    let rel = (m.rms_alpha - want).abs() / want;
    assert!(
        rel < a / 10.0,
        "rms {} vs linear {want}: {rel:e}",
        m.rms_alpha
    );
    assert!(!m.capsized && m.control_effort == 0.0 && m.saturated_fraction == 0.0);
}

/// `sim.compare_off` runs each sample with u = 0 on the same wave record: sample for
/// sample, bit for bit, what a study with `law = "off"` gives (regular and irregular).
#[test]
fn the_off_run_is_the_law_off_study_sample_for_sample() {
    for wave in [
        "amplitude = 0.3\nomega = 0.9\nphase = { dist = \"uniform\", low = 0.0, high = 6.283185307179586 }",
        "spectrum = \"jonswap\"\namplitude = 0.3\nomega = 0.9\ncomponents = 16",
    ] {
        let on = study(&text(
            "compare_off = true",
            wave,
            "",
            "omega_max = 100.0",
            GAINS,
        ));
        let off = study(&text("", wave, "law = \"off\"", "omega_max = 100.0", GAINS));
        let (a, b) = (run(&on), run(&off));
        let mut capsized = 0;
        for (x, y) in a[0].metrics.iter().zip(&b[0].metrics) {
            let o = x.off.expect("an off run");
            assert_eq!(
                (o.capsized, o.capsize_time, o.diverged),
                (y.capsized, y.capsize_time, y.diverged)
            );
            assert_eq!(o.rms_alpha.to_bits(), y.rms_alpha.to_bits());
            assert_eq!(o.peak_abs_alpha.to_bits(), y.peak_abs_alpha.to_bits());
            capsized += usize::from(y.capsized);
        }
        // The comparison means something only if the two runs differ: F = 0.3 near
        // resonance capsizes the uncontrolled ship, and the 100 rad/s motor (torque bound
        // 0.9) keeps it up.
        assert!(capsized > 0, "{wave}");
        assert!(a[0].metrics.iter().all(|m| !m.capsized), "{wave}");
        let s = a[0].summary.off.as_ref().expect("off summary");
        assert_eq!(s.capsized, capsized as u64);
    }
}

// ----------------------------------------------------------------------------------------
// A digital controller
// ----------------------------------------------------------------------------------------

fn record(s: &Study, cell: u64, sample: usize) -> (SampleMetrics, rollcore::Trajectory) {
    let p = s.cell_samples(cell).params[sample];
    support::record(s.sim(), &p, 1)
}

/// The PD law u = −k1 α' − k2 α on the given measurement.
fn pd(k1: f64, k2: f64, a: f64, r: f64) -> f64 {
    -k1 * r - k2 * a
}

/// With a sample period of 5 steps and a delay of 20, the command at step n is the law at
/// the last sample instant m ≤ n − 20 (m a multiple of 5), and 0 before any arrives.
#[test]
fn a_delayed_command_arrives_exactly_its_delay_later() {
    let s = study(&text(
        "control_period = 0.005",
        "amplitude = 0.1\nomega = 0.9",
        "law = \"pd\"\ndelay = 0.02",
        "omega_max = 50.0",
        &format!("{GAINS}[initial]\nalpha = 0.3\n"),
    ));
    let (_, t) = record(&s, 0, 0);
    // The sample points n = 0..steps − 1 start a step; the last point is the end of the
    // run (t = duration), where the command is the one held over the last step.
    let last = t.len() - 1;
    assert_eq!(t.u_cmd[last], t.u_cmd[last - 1], "held over the last step");
    for n in 0..last {
        let want = if n < 20 {
            0.0
        } else {
            let m = (n - 20) / 5 * 5;
            pd(2.0, 3.0, t.alpha[m], t.rate[m])
        };
        // The kernel evaluates −(0·m̂) − k1 α' − (0·α) α − k2 α: the same value up to the
        // rounding of three more operations on terms of size ≤ |k1 α'| + |k2 α|.
        let m = if n < 20 { 0 } else { (n - 20) / 5 * 5 };
        let scale = 2.0 * t.rate[m].abs() + 3.0 * t.alpha[m].abs();
        assert!(
            (t.u_cmd[n] - want).abs() <= 4.0 * EPS * scale,
            "step {n}: {} vs {want}",
            t.u_cmd[n]
        );
    }
}

/// The noise on each measurement has the requested standard deviation and mean zero:
/// with the PD law, u − pd(α, α') = −k1 σ_r z_r − k2 σ_a z_a at each sample instant.
#[test]
fn measurement_noise_has_the_requested_standard_deviation() {
    for (sa, sr) in [(0.01f64, 0.0f64), (0.0, 0.02), (0.01, 0.02)] {
        let s = study(&text(
            "control_period = 0.01",
            "amplitude = 0.05\nomega = 0.9",
            &format!("law = \"pd\"\nnoise_alpha = {sa}\nnoise_rate = {sr}"),
            "omega_max = 50.0",
            &format!("{GAINS}[initial]\nalpha = 0.1\n"),
        ));
        let (_, t) = record(&s, 0, 0);
        let d: Vec<f64> = (0..t.len())
            .step_by(10)
            .map(|n| t.u_cmd[n] - pd(2.0, 3.0, t.alpha[n], t.rate[n]))
            .collect();
        let k = d.len() as f64;
        let mean = d.iter().sum::<f64>() / k;
        let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0);
        let want = (2.0 * sr).powi(2) + (3.0 * sa).powi(2);
        // A Gaussian sample variance has relative standard error √(2 / (k − 1)) ≈ 3.2 %
        // for k = 2000; the mean has standard error √(want / k). Five of each.
        let se = (2.0 / (k - 1.0)).sqrt();
        assert!(
            (var / want - 1.0).abs() < 5.0 * se,
            "σ_a {sa} σ_r {sr}: variance {var} vs {want}"
        );
        assert!(mean.abs() < 5.0 * (want / k).sqrt(), "mean {mean}");
    }
}

// ----------------------------------------------------------------------------------------
// A real actuator
// ----------------------------------------------------------------------------------------

/// From rest with a command beyond the motor's reach, ω(t) = min(ρ t, ω_max); at all
/// times |Δω| ≤ ρ dt.
#[test]
fn a_rate_limited_rotor_spins_up_at_its_limit() {
    let rho = 40.0;
    let s = study(&text(
        "",
        "amplitude = 0.0\nomega = 0.9",
        "",
        &format!("omega_max = 10.0\nrate_limit = {rho}"),
        &format!("{GAINS}[initial]\nalpha = 0.5\n"),
    ));
    let (_, t) = record(&s, 0, 0);
    // The command −k2 α ≈ −1.5 asks for ω = √(1.5 · 1e6 / 90) ≈ 129 > ω_max = 10: the
    // rotor runs up at ρ for ω_max / ρ = 0.25 time units, then stays.
    for n in 0..200 {
        let want = (rho * n as f64 * 0.001).min(10.0);
        // ω accumulates ρ h per step: n additions, each rounded by ε ω.
        assert!(
            (t.omega[n] - want).abs() <= 2.0 * n as f64 * EPS * 10.0,
            "step {n}: ω = {} vs {want}",
            t.omega[n]
        );
    }
    for n in 1..t.len() {
        assert!((t.omega[n] - t.omega[n - 1]).abs() <= rho * 0.001 * (1.0 + 1e-12));
    }
    assert!(t.sign_a.iter().all(|&a| a == 1.0 || a == -1.0));
}

/// As its limits vanish the real actuator becomes the paper's: with a rate limit of
/// 1e6 and no reversal time the rotor follows each step's command within that step, one
/// step behind the ideal actuator at most.
#[test]
fn the_real_actuator_tends_to_the_ideal_one_as_its_limits_vanish() {
    let wave = "amplitude = 0.1\nomega = 0.9\nphase = { dist = \"uniform\", low = 0.0, high = 6.283185307179586 }";
    let init = format!("{GAINS}[initial]\nalpha = 0.2\n");
    let ideal = run(&study(&text("", wave, "", "omega_max = 50.0", &init)));
    for (limits, tol) in [
        ("rate_limit = 1.0e6", 5e-3),
        ("rate_limit = 1.0e6\nmodel = \"mechanism\"", 5e-3),
    ] {
        let real = run(&study(&text(
            "",
            wave,
            "",
            &format!("omega_max = 50.0\n{limits}"),
            &init,
        )));
        for (a, b) in ideal[0].metrics.iter().zip(&real[0].metrics) {
            // The torque lags the ideal one by at most one step (h = 1e-3) where the
            // command moves: a relative change of O(h |u'| / |u|) ≲ 1e-3 in the RMS roll
            // and the effort of a run that settles within a few time units.
            assert!(
                (a.rms_alpha - b.rms_alpha).abs() <= tol * a.rms_alpha,
                "{limits}: {a:?} {b:?}"
            );
            assert!(
                (a.control_effort - b.control_effort).abs() <= tol * a.control_effort,
                "{limits}"
            );
            assert_eq!((a.capsized, a.settled), (b.capsized, b.settled), "{limits}");
        }
    }
}

/// With exact 90° phasing the mechanism model is the ideal torque law with the same
/// rotor states: its ω' terms cancel between the pairs, leaving a rounding-level
/// difference.
#[test]
fn the_mechanism_with_exact_phasing_is_the_ideal_torque_law() {
    let actuator = "omega_max = 50.0\nrate_limit = 50.0\nreversal_time = 0.3";
    let wave = "amplitude = 0.1\nomega = 0.9\nphase = { dist = \"uniform\", low = 0.0, high = 6.283185307179586 }";
    let init = format!("{GAINS}[initial]\nalpha = 0.2\n");
    let ideal = run(&study(&text("", wave, "", actuator, &init)));
    let mech = run(&study(&text(
        "",
        wave,
        "",
        &format!("model = \"mechanism\"\n{actuator}"),
        &init,
    )));
    for (a, b) in ideal[0].metrics.iter().zip(&mech[0].metrics) {
        // The factor ω² (s² + c²) − ω' (s c − c s) is ω² (1 + O(ε)): relative O(ε) torque
        // differences, carried by a stable closed loop over 2·10⁴ steps: ≤ 1e-9 relative.
        assert!(
            (a.rms_alpha - b.rms_alpha).abs() <= 1e-9 * a.rms_alpha,
            "{a:?} {b:?}"
        );
        assert!((a.control_effort - b.control_effort).abs() <= 1e-9 * a.control_effort);
        assert_eq!(a.capsized, b.capsized);
    }
}

/// A phasing error δ of the second pair makes the delivered torque at a steady top speed
/// k_T a ω² (1 − sin δ sin(2θ + δ)): it stays within k_T ω² (1 ± sin δ) and reaches both
/// ends.
#[test]
fn a_phasing_error_leaves_a_torque_ripple_of_relative_size_sin_delta() {
    let delta: f64 = 0.2;
    let s = study(&text(
        "",
        "amplitude = 0.0\nomega = 0.9",
        "",
        &format!("model = \"mechanism\"\nomega_max = 5.0\nphase_error = {delta}"),
        &format!("{GAINS}[initial]\nalpha = 0.5\n"),
    ));
    let p = s.cell_samples(0).params[0];
    let k_t = p.actuator.torque_per_omega_squared();
    let (_, t) = record(&s, 0, 0);
    let (mut lo, mut hi, mut seen) = (f64::INFINITY, f64::NEG_INFINITY, 0);
    for n in 0..t.len() {
        if t.omega[n] == 5.0 && t.sign_a[n].abs() == 1.0 {
            let r = t.u[n] / (k_t * t.sign_a[n] * 25.0) - 1.0;
            lo = lo.min(r);
            hi = hi.max(r);
            seen += 1;
        }
    }
    // At ω = 5 the ripple phase 2θ advances 0.01 rad per step: the extremes are sampled
    // within 1 − cos(0.005) ≈ 1.3e-5 of their value.
    let sd = delta.sin();
    assert!(seen > 1000, "{seen} points at top speed");
    assert!(
        hi <= sd * (1.0 + 1e-9) && lo >= -sd * (1.0 + 1e-9),
        "{lo} {hi}"
    );
    assert!(
        hi >= sd * (1.0 - 1e-4) && lo <= -sd * (1.0 - 1e-4),
        "{lo} {hi}"
    );
}

// ----------------------------------------------------------------------------------------
// Irregular seas
// ----------------------------------------------------------------------------------------

/// The kernel's rotated components reproduce the directly evaluated record Σ a_i sin(ω_i t
/// + φ_i) (with its ramp).
#[test]
fn the_kernels_irregular_sea_is_the_directly_evaluated_record() {
    let s = study(&text(
        "",
        "spectrum = \"jonswap\"\namplitude = 0.2\nomega = 0.85\ngamma = 3.3\nramp_time = 3.0",
        "",
        "omega_max = 50.0",
        GAINS,
    ));
    let p = s.cell_samples(0).params[3];
    let record = p.wave_record(s.sim());
    assert_eq!(record.len(), 64);
    let (_, t) = support::record(s.sim(), &p, 7);
    let total: f64 = record.iter().map(|w| w.amplitude).sum();
    let mut worst: f64 = 0.0;
    for (i, &ti) in t.t.iter().enumerate() {
        worst = worst.max((t.moment[i] - SeaState::moment(&record, ti)).abs());
    }
    // Per component the rotor stays within ~1e-14 of libm between anchors, and the direct
    // sine carries an argument error ε ω t ≲ 1e-14 at t = 20: ≤ 1e-12 Σ a_i.
    assert!(worst <= 1e-12 * total, "worst {worst:e} of Σa = {total}");
}

/// The paper's law with the oracle feed-forward cancels an irregular sea exactly: the
/// controlled run equals the calm-water run up to the rounding of w + u.
#[test]
fn the_oracle_feed_forward_cancels_an_irregular_sea() {
    let init = format!("{GAINS}[initial]\nalpha = 0.3\nrate = -0.2\n");
    let sea = run(&study(&text(
        "",
        "spectrum = \"pierson_moskowitz\"\namplitude = 0.3\nomega = 0.9",
        "",
        "omega_max = 200.0",
        &init,
    )));
    let calm = run(&study(&text(
        "",
        "amplitude = 0.0\nomega = 0.9",
        "",
        "omega_max = 200.0",
        &init,
    )));
    for (a, b) in sea[0].metrics.iter().zip(&calm[0].metrics) {
        // Each step adds a rounding error of ε |w| ≲ 2e-16 to α''; the stable loop (16)
        // sums them over 2·10⁴ steps of h = 1e-3 to below 1e-14.
        assert!((a.final_alpha - b.final_alpha).abs() < 1e-12, "{a:?} {b:?}");
        assert!((a.rms_alpha - b.rms_alpha).abs() < 1e-12);
        assert!(a.saturated_fraction == 0.0 && a.settled && b.settled);
    }
}

// ----------------------------------------------------------------------------------------
// Safe basins
// ----------------------------------------------------------------------------------------

/// Without damping or waves the energy H = α'²/2 + α²/2 − α³/3 is conserved: a state is
/// safe exactly when it starts inside the well (H < 1/6, −1/2 < α < 1).
#[test]
fn an_undamped_calm_basin_is_the_inside_of_the_homoclinic_orbit() {
    let s = study(
        r#"
samples = 1
[sim]
dt = 0.005
duration = 80.0
[plant]
beta = 0.0
[wave]
amplitude = 0.0
omega = 1.0
[controller]
law = "off"
[basin]
alpha = { from = -0.7, to = 0.95, steps = 34 }
rate = { from = -0.6, to = 0.6, steps = 25 }
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 10.0
"#,
    );
    let cells = run(&s);
    let c = &cells[0];
    let d = s.dims().len();
    assert_eq!(&s.dims()[d - 2..], &["initial.alpha", "initial.rate"]);
    let (mut checked, mut inside) = (0, 0);
    for (j, m) in c.metrics.iter().enumerate() {
        let (a, r) = (
            c.samples.draws[j * d + d - 2],
            c.samples.draws[j * d + d - 1],
        );
        let h = r * r / 2.0 + a * a / 2.0 - a * a * a / 3.0;
        // A state within 0.005 of the separatrix's energy takes ~ln(1/|H − 1/6|) ≈ 10
        // units per pass near the saddle; it may still be in the window at t = 80.
        if (h - 1.0 / 6.0).abs() < 0.005 {
            continue;
        }
        let safe = h < 1.0 / 6.0 && a > -0.5;
        assert_eq!(!m.capsized && !m.diverged, safe, "α0 {a} α'0 {r} H {h}");
        checked += 1;
        inside += usize::from(safe);
    }
    assert!(checked > 800 && inside > 300, "{checked} {inside}");
}

// ----------------------------------------------------------------------------------------
// Reproducibility of the detailed kernel
// ----------------------------------------------------------------------------------------

/// Every option at once, on every instruction set, in any batch split, and replayed one
/// sample at a time: the same bits.
#[test]
fn the_detailed_kernel_gives_the_same_bits_on_every_isa_batch_and_replay() {
    let s = study(&text(
        "control_period = 0.004\ncompare_off = true",
        "spectrum = \"jonswap\"\namplitude = [0.1, 0.3]\nomega = 0.9\ncomponents = 12",
        "noise_alpha = 0.01\nnoise_rate = { dist = \"uniform\", low = 0.0, high = 0.02 }\ndelay = [0.0, 0.012]",
        "model = \"mechanism\"\nomega_max = 20.0\nrate_limit = 30.0\nreversal_time = { dist = \"uniform\", low = 0.0, high = 0.5 }\nphase_error = 0.1",
        "[[gains]]\nname = \"paper\"\nk1 = 2.0\nk2 = 3.0\n[[gains]]\nname = \"pd\"\nk1 = 2.0\nk2 = 3.0\nlaw = \"pd\"\n",
    ));
    let params: Vec<_> = (0..s.n_cells())
        .flat_map(|c| s.cell_samples(c).params)
        .collect();
    let reference = support::simulate_on(Isa::Scalar, s.sim(), &params);
    assert!(reference.iter().any(|m| m.capsized) && reference.iter().any(|m| !m.capsized));
    for isa in support::available_isas("beyond: every option at once") {
        assert_eq!(
            support::simulate_on(isa, s.sim(), &params),
            reference,
            "{isa:?}"
        );
        // Batches starting anywhere: an odd split.
        let mut split = support::simulate_on(isa, s.sim(), &params[..13]);
        split.extend(support::simulate_on(isa, s.sim(), &params[13..]));
        assert_eq!(split, reference, "{isa:?} split");
    }
    for (i, p) in params.iter().enumerate().step_by(5) {
        assert_eq!(support::record(s.sim(), p, 3).0, reference[i], "sample {i}");
    }
}
