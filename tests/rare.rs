//! Rare events: exposure mode's up-crossing counts on white noise and on a Markov sea
//! against exact Gaussian oracles, the sequential sampler's coverage of a known capsize
//! probability, its agreement with fixed-size sampling, and the CLI's exposure columns.
//!
//! The oracle values are derived independently of the code (closed forms, discrete
//! Lyapunov equations of the integrator's own Gaussian chain, Owen's T, 1-D quadrature at
//! 40 digits); each tolerance is derived in a comment.

use std::collections::HashMap;

use crate::support::{read_csv, rollcli, run_study, study, write_config};
use rollcore::intervals::clopper_pearson;
use rollcore::{CellResult, Purpose, SamplingRule, StopReason, Stream, Tally};

/// An exposure study of the linear closed loop α'' + (β + k1) α' + (1 + k2) α = M: the
/// law `no_feedforward` cancels α², and with torque_scale = 1 the actuator's bound
/// (2 m |A| B ω_max² = 2.25·10⁵) is never reached, so the loop is linear and Gaussian.
fn linear_exposure(samples: u64, dt: f64, duration: f64, wave: &str, rest: &str) -> String {
    format!(
        r#"
seed = 7
samples = {samples}
[sim]
dt = {dt}
duration = {duration}
[plant]
beta = 0.1
[wave]
{wave}
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
{rest}
"#
    )
}

/// The up-crossing rates of the levels of a one-cell exposure study.
fn crossing_rates(cells: &[CellResult]) -> Vec<f64> {
    assert_eq!(cells.len(), 1);
    let e = cells[0]
        .summary
        .exposure
        .as_ref()
        .expect("exposure summary");
    assert_eq!(
        e.capsized + e.burn_in_capsizes,
        0,
        "the levels sit far below capsize"
    );
    e.levels.iter().map(|l| l.rate).collect()
}

/// Case W: white noise of two-sided density S0 = 0.16/(2π) (σ² = 2π S0 = 0.16) on
/// c = β + k1 = 2, k = 1 + k2 = 4, so σ_α = √(σ²/(2ck)) = 0.1 and σ_α' = 0.2 exactly.
/// The oracle is the exact up-crossing rate of the kick–RK4–kick chain at h = 0.05: its
/// stationary covariance Σ_h solves the discrete Lyapunov equation of the scheme, the
/// chain is Gaussian, so P(α_n < a ≤ α_(n+1)) = 2 T(a/s, √((1−ρ)/(1+ρ))) (Owen's T) with
/// s² = Σ_h,11 and ρ the lag-one correlation; per unit time 4.29889738·10⁻² at a = 2σ and
/// 3.52142248·10⁻³ at 3σ (Rice's continuous rates are 0.2 % and 0.4 % higher).
///
/// Tolerance: R = 2000 records of exposure 1000 after a burn-in of 20 (the transient
/// decays like e^(−c t) = 4·10⁻¹⁸). The expected counts are μ = 85 977.9 and 7042.8; the
/// counts' variance is D μ with the dispersion D = 0.93 (2σ) and 1.01 (3σ) of the chain's
/// crossings, so 4 standard errors are 4 √(D μ)/μ = 1.36 % and 4.79 % (false alarm
/// ≈ 6·10⁻⁵ each). A σ off by √2, or Euler–Maruyama's +11 % in Var α, fails by far.
#[test]
fn white_noise_crossings_match_the_integrators_exact_gaussian_rate() {
    let s = study(&linear_exposure(
        2000,
        0.05,
        1020.0,
        "spectrum = \"white_noise\"\ns0 = 0.025464790894703253",
        "[exposure]\nburn_in = 20.0\nlevels = [0.2, 0.3]\n\
         [[gains]]\nname = \"linear\"\nk1 = 1.9\nk2 = 3.0\nlaw = \"no_feedforward\"\n",
    ));
    let rates = crossing_rates(&run_study(&s));
    for (got, want, tol) in [
        (rates[0], 4.298_897_38e-2, 0.0136),
        (rates[1], 3.521_422_48e-3, 0.0479),
    ] {
        assert!(
            (got / want - 1.0).abs() <= tol,
            "up-crossing rate {got} vs {want} (tolerance {tol})"
        );
    }
}

/// Case J: a JONSWAP γ = 3.3 Markov sea (order 8) of significant amplitude 0.1 at
/// ω_p = 0.85 on c = 0.4, k = 1. The sea and the plant form one linear Gaussian system,
/// whose stationary law solves the augmented continuous Lyapunov equation:
/// σ_α = 1.025628757205·10⁻¹, σ_α' = 9.444217807609·10⁻², so Rice's
/// ν⁺(a) = σ_α'/(2π σ_α) exp(−a²/(2σ_α²)) gives 1.9833847649·10⁻² at a = 2σ_α and
/// 1.6280613570·10⁻³ at 3σ_α. The sampled record is exactly the filter's process at the
/// grid (exact transition and noise covariance), and for this smooth response the grid
/// misses crossings only at O(h²): −0.036 % and −0.08 % at h = 0.05, less at h = 0.04
/// (the step the dt check asks for).
///
/// Tolerance: R = 1000 records of exposure 1000 after a burn-in of 40 (the plant's
/// variance transient decays like e^(−c t) = 10⁻⁷; the sea starts stationary). The counts
/// clump (dispersion D = 1.58 at 2σ, 1.49 at 3σ), so 4 standard errors are
/// 4 √(D μ)/μ = 3.56 % and 12.1 % with μ = 19 834 and 1628; plus 0.1 % for the grid.
#[test]
fn markov_sea_crossings_match_rice_for_the_exact_gaussian_response() {
    let (sa, sv) = (1.025_628_757_205e-1_f64, 9.444_217_807_609e-2_f64);
    let rice = |a: f64| sv / (2.0 * std::f64::consts::PI * sa) * (-a * a / (2.0 * sa * sa)).exp();
    let s = study(&linear_exposure(
        1000,
        0.04,
        1040.0,
        "spectrum = \"jonswap\"\nmodel = \"markov\"\namplitude = 0.1\nomega = 0.85\ngamma = 3.3",
        &format!(
            "[exposure]\nburn_in = 40.0\nlevels = [{}, {}]\n\
             [[gains]]\nname = \"linear\"\nk1 = 0.3\nk2 = 0.0\nlaw = \"no_feedforward\"\n",
            2.0 * sa,
            3.0 * sa
        ),
    ));
    let want = [rice(2.0 * sa), rice(3.0 * sa)];
    assert!((want[0] / 1.983_384_764_9e-2 - 1.0).abs() < 1e-9);
    assert!((want[1] / 1.628_061_357_0e-3 - 1.0).abs() < 1e-9);
    let rates = crossing_rates(&run_study(&s));
    for (got, want, tol) in [(rates[0], want[0], 0.0366), (rates[1], want[1], 0.122)] {
        assert!(
            (got / want - 1.0).abs() <= tol,
            "up-crossing rate {got} vs Rice {want} (tolerance {tol})"
        );
    }
}

/// The known-p case: β = 0, calm, stabilizer off, α0 and α0' independent N(0, 0.3²).
/// H = α'²/2 + α²/2 − α³/3 is conserved, and a sample escapes over the hilltop (α = 1)
/// iff H > 1/6 or α0 ≥ 1 (or α0 ≤ −½, where V ≥ 1/6), so
/// p = Φ(−0.5/s) + Φ̄(1/s) + ∫_{−1/2}^{1} φ_s(α) 2 Φ̄(√(2(1/6 − V(α)))/s) dα
///   = 0.148406602343397 (s = 0.3, quadrature at relative 10⁻¹³).
/// RK4 at dt = 0.05 over T = 60 misclassifies a probability ≤ 4·10⁻⁸ (its numerical escape
/// boundary lies within 2.4·10⁻⁸ of H = 1/6, where H has density 1.67). The threshold is
/// 3 so that every drawn α0 (|α0| ≤ 9.1 s = 2.7) starts inside it; an escaping path
/// passes α = 1 and runs off to +∞, crossing 3 within O(1) time, so the classification is
/// the same as at threshold 1.
const KNOWN_P: f64 = 0.148_406_602_343_397;

fn known_p_study(repetitions: usize, sampling: &str, samples: u64) -> String {
    format!(
        r#"
seed = 11
samples = {samples}
[sim]
dt = 0.05
duration = 60.0
capsize_threshold = 3.0
[plant]
beta = 0.0
[wave]
amplitude = 0.0
omega = 1.0
[initial]
alpha = {{ dist = "normal", mean = 0.0, std = 0.3 }}
rate = {{ dist = "normal", mean = 0.0, std = 0.3 }}
[controller]
law = "off"
[actuator]
mass = {{ from = 1.0, to = {repetitions}.0, steps = {repetitions} }}
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
{sampling}
"#
    )
}

/// Coverage by repetition: R = 200 cells (with the stabilizer off the rotor mass does
/// nothing, so every cell is an independent repetition of the same p on its own streams),
/// each sampled in blocks of 64 until the Clopper–Pearson half-width is 20 % of p̂, budget
/// 2²⁰. Dynamic programming over the blocks gives the exact law of the stop: coverage
/// c = 0.95215 and E[n] = 617.0. The number C of covering intervals is Binomial(200, c):
/// accept C ∈ [177, 200], its exact 5·10⁻⁵ quantiles (false alarm 3.6·10⁻⁵; a coverage of
/// 0.80 fails with probability > 0.9999). The mean n must lie within 4 standard errors
/// (from the sample SD) of 617.0.
#[test]
fn the_sequential_interval_covers_a_known_probability_at_its_exact_rate() {
    let r = 200;
    let s = study(&known_p_study(
        r,
        "[sampling]\nrelative_half_width = 0.2\nblock = 64",
        1 << 20,
    ));
    let cells = run_study(&s);
    assert_eq!(cells.len(), r);
    let mut covered = 0;
    let mut ns = Vec::new();
    for c in &cells {
        let sm = c.summary.sampling.as_ref().expect("sampling summary");
        assert_eq!(sm.stop_reason, StopReason::RelativeTarget);
        covered += usize::from(sm.capsize_cp_low <= KNOWN_P && KNOWN_P <= sm.capsize_cp_high);
        ns.push(c.summary.n as f64);
    }
    assert!(
        (177..=200).contains(&covered),
        "{covered} of {r} intervals cover p"
    );
    let mean = ns.iter().sum::<f64>() / r as f64;
    let sd = (ns.iter().map(|n| (n - mean).powi(2)).sum::<f64>() / (r - 1) as f64).sqrt();
    assert!(
        (mean - 617.0).abs() <= 4.0 * sd / (r as f64).sqrt(),
        "mean samples {mean} (sd {sd}) vs 617.0"
    );
}

/// The adaptive sampler is the rule applied to the prefix of a fixed-size run: each
/// sample has the same streams in both, so the stopped cell's samples must be bit-equal
/// to the first n of the fixed run, and n the first whole block at which an independent
/// evaluation of the rule (Clopper–Pearson half-width ≤ ρ p̂, k > 0) stops.
#[test]
fn the_adaptive_sampler_is_the_rule_applied_to_a_fixed_runs_prefix() {
    let (block, rho, budget) = (32_u64, 0.25, 2048_u64);
    let fixed = run_study(&study(&known_p_study(
        4,
        &format!("[sampling]\nblock = {block}"),
        budget,
    )));
    let adaptive = run_study(&study(&known_p_study(
        4,
        &format!("[sampling]\nblock = {block}\nrelative_half_width = {rho}"),
        budget,
    )));
    for (f, a) in fixed.iter().zip(&adaptive) {
        assert_eq!(
            f.summary.sampling.as_ref().map(|s| s.stop_reason),
            Some(StopReason::Fixed)
        );
        assert_eq!(f.metrics.len() as u64, budget);
        let mut stop = budget;
        let mut k = 0;
        for (i, m) in f.metrics.iter().enumerate() {
            k += u64::from(m.capsized);
            let n = i as u64 + 1;
            if n.is_multiple_of(block) {
                let (lo, hi) = clopper_pearson(k, n);
                if k > 0 && 0.5 * (hi - lo) <= rho * k as f64 / n as f64 {
                    stop = n;
                    break;
                }
            }
        }
        assert!(stop < budget, "the rule stops well within the budget");
        assert_eq!(a.metrics.len() as u64, stop, "cell {}", a.index);
        assert_eq!(
            a.summary.sampling.as_ref().map(|s| s.stop_reason),
            Some(StopReason::RelativeTarget)
        );
        assert_eq!(&f.metrics[..stop as usize], &a.metrics[..]);
        assert_eq!(&f.samples.params[..stop as usize], &a.samples.params[..]);
    }
}

/// The CLI end to end: a white-noise exposure study with a roll period and sequential
/// sampling writes the same summary for 1 and 2 threads, and its per-hour columns are
/// the per-unit ones times 3600 · 2π / T_n (one plant time unit is T_n/(2π) s).
#[test]
fn an_exposure_sweep_reports_rates_per_hour_identically_for_any_thread_count() {
    let text = linear_exposure(
        256,
        0.05,
        300.0,
        "spectrum = \"white_noise\"\ns0 = [0.002, 0.004]",
        "[ship]\nroll_period = 10.0\n\
         [exposure]\nburn_in = 20.0\nlevels = [0.3, 0.5]\nhorizon_hours = 1.0\n\
         [sampling]\nrelative_half_width = 0.3\nblock = 64\n\
         [output]\nsamples = true\n\
         [[gains]]\nname = \"off\"\nk1 = 0.0\nk2 = 0.0\nlaw = \"off\"\n\
         [[gains]]\nname = \"pd\"\nk1 = 1.0\nk2 = 1.0\nlaw = \"no_feedforward\"\n",
    );
    let dir = tempfile::tempdir().expect("tempdir");
    write_config(dir.path(), &text);
    let mut summaries = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("out{threads}");
        let o = rollcli(
            dir.path(),
            &[
                "sweep",
                "study.toml",
                "-o",
                &out,
                "--threads",
                threads,
                "--quiet",
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        summaries.push(std::fs::read(dir.path().join(&out).join("summary.csv")).expect("read"));
    }
    assert_eq!(
        summaries[0], summaries[1],
        "1 and 2 threads agree byte for byte"
    );
    let (header, rows) = read_csv(&dir.path().join("out1/summary.csv"));
    let (sheader, srows) = read_csv(&dir.path().join("out1/samples.csv"));
    let hours_per_unit = 10.0 / (2.0 * std::f64::consts::PI * 3600.0);
    for row in &rows {
        let v: HashMap<&str, &str> = header
            .iter()
            .map(String::as_str)
            .zip(row.iter().map(String::as_str))
            .collect();
        let f = |k: &str| -> f64 { v[k].parse().unwrap_or_else(|_| panic!("{k} = {}", v[k])) };
        // Exact conversions: a factor of two floating-point products, within 4 ulp.
        let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs());
        assert!(close(
            f("exposure_hours"),
            f("exposure_time") * hours_per_unit
        ));
        for c in ["", "_ci_low", "_ci_high", "_upper_95"] {
            assert!(close(
                f(&format!("capsize_rate_per_hour{c}")) * hours_per_unit,
                f(&format!("capsize_rate{c}"))
            ));
        }
        assert!(close(
            f("capsize_rate"),
            f("capsizes_exposed") / f("exposure_time")
        ));
        // 1 − exp(−r T) at the horizon T = 1 h in plant time.
        let horizon = 1.0 / hours_per_unit;
        assert!(
            (f("capsize_probability_horizon") - (-(-f("capsize_rate") * horizon).exp_m1())).abs()
                <= 1e-12
        );
        // The samples of the cell sum to its exposure and its capsizes.
        let cell = v["cell"];
        let col = |k: &str| sheader.iter().position(|h| h == k).expect(k);
        let mine: Vec<&Vec<String>> = srows.iter().filter(|r| r[col("cell")] == cell).collect();
        assert_eq!(mine.len() as f64, f("n"));
        let t: f64 = mine
            .iter()
            .map(|r| r[col("exposure_time")].parse::<f64>().expect("t"))
            .sum();
        assert!((t / f("exposure_time") - 1.0).abs() <= 1e-12);
        let reason = v["stop_reason"];
        if f("capsizes_exposed") == 0.0 {
            assert_eq!(reason, "sample_budget");
            // No capsize: the one-sided bound is −ln 0.05 / T (Garwood with k = 0).
            // The bisection's quantile is exact to about 10⁻¹⁵ (the CDF's error over its
            // slope); 10⁻¹⁴ relative.
            let bound = f("capsize_rate_upper_95") * f("exposure_time");
            assert!((bound / -(0.05_f64.ln()) - 1.0).abs() <= 1e-14, "{bound}");
        } else {
            assert!(
                reason == "relative_target" || reason == "sample_budget",
                "{reason}"
            );
        }
    }
}

/// The cost-per-answer case of scripts/rare_bench.sh: calm water, stabilizer off,
/// β = 0.1, α'(0) = 0, α(0) ~ U(0, b) with b = 1/(1 − p). The hilltop (1, 0) is an
/// equilibrium of RK4 as of the flow, and the line α' = 0 crosses its stable manifold
/// only there, so a sample capsizes iff α(0) > 1, p = (b − 1)/b exactly (the escape from
/// 1 + δ, δ ≥ 2⁻⁵², to the threshold 1.05 takes ln(0.05/δ)/0.95 ≤ 35 < 40).
fn exact_p_study(p: f64, samples: u64, sampling: &str) -> String {
    format!(
        r#"
seed = 1
samples = {samples}
[sim]
dt = 0.1
duration = 40.0
capsize_threshold = 1.05
[plant]
beta = 0.1
[wave]
amplitude = 0.0
omega = 1.0
[initial]
alpha = {{ dist = "uniform", low = 0.0, high = {b:?} }}
rate = 0.0
[controller]
law = "off"
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
{sampling}
"#,
        b = 1.0 / (1.0 - p)
    )
}

/// The README's cost-per-answer samples. For each p the sequential rule (blocks of 64,
/// CP half-width ≤ 0.2 p̂) is applied to the exact capsize indicators α(0) > 1 of the
/// cell's draws, without the kernel; at p = 10⁻² and 10⁻³ the sweep itself is run and
/// must agree sample for sample (which checks the exactness argument), and the fixed
/// sizes n = ⌈(1.96/0.2)² (1 − p)/p⌉ give the README's capsize counts.
#[test]
fn the_cost_per_answer_samples_are_the_rule_on_the_exact_capsize_indicator() {
    let rule = "[sampling]\nrelative_half_width = 0.2\nblock = 64";
    // (p, sequential n, its capsizes, fixed n, its capsizes, the two CP half-widths over
    // p̂ to 3 decimals): the README's table.
    for (p, n_seq, k_seq, n_fix, k_fix, w_seq, w_fix) in [
        (1e-2, 10_240, 102, 9508, 96, 0.198, 0.205),
        (1e-3, 91_520, 102, 95_944, 105, 0.199, 0.196),
        (1e-4, 1_024_192, 102, 960_304, 90, 0.199, 0.213),
    ] {
        for (n, k, w) in [(n_seq, k_seq, w_seq), (n_fix, k_fix, w_fix)] {
            let (lo, hi) = clopper_pearson(k, n);
            let half = 0.5 * (hi - lo) / (k as f64 / n as f64);
            assert!(
                (half - w).abs() <= 5e-4,
                "p = {p}, n = {n}: half-width/p̂ {half}"
            );
        }
        assert_eq!(
            n_fix,
            ((1.96_f64 / 0.2).powi(2) * (1.0 - p) / p).ceil() as u64,
            "the fixed size"
        );
        let s = study(&exact_p_study(p, 1 << 24, rule));
        let mut capsizes: Vec<bool> = Vec::new();
        let mut stop: Option<(u64, u64)> = None;
        let mut k = 0u64;
        while stop.is_none() || (capsizes.len() as u64) < n_fix {
            let at = capsizes.len();
            for sp in &s.cell_samples_range(0, at..at + (1 << 16)).params {
                let c = sp.initial.alpha > 1.0;
                capsizes.push(c);
                k += u64::from(c);
                let n = capsizes.len() as u64;
                if stop.is_none() && n.is_multiple_of(64) {
                    let (lo, hi) = clopper_pearson(k, n);
                    if k > 0 && 0.5 * (hi - lo) <= 0.2 * k as f64 / n as f64 {
                        stop = Some((n, k));
                    }
                }
            }
        }
        assert_eq!(stop, Some((n_seq, k_seq)), "p = {p}: the rule's stop");
        let fixed = capsizes[..n_fix as usize].iter().filter(|&&c| c).count() as u64;
        assert_eq!(fixed, k_fix, "p = {p}: capsizes in the first {n_fix}");
        if p < 1e-3 {
            continue;
        }
        for (text, n) in [
            (exact_p_study(p, 1 << 24, rule), n_seq),
            (
                exact_p_study(p, n_fix, &format!("[sampling]\nblock = {n_fix}")),
                n_fix,
            ),
        ] {
            let cells = run_study(&study(&text));
            assert_eq!(cells[0].metrics.len() as u64, n, "p = {p}");
            for (i, m) in cells[0].metrics.iter().enumerate() {
                assert_eq!(m.capsized, capsizes[i], "p = {p}, sample {i}");
            }
        }
    }
}

/// The stopping rule's exact law by dynamic programming over blocks, for Bernoulli(p)
/// samples in blocks of `block` with the relative target `rho`: per block index m, the
/// probability of stopping at n = m·block, and the coverage P(CP(k, n) ∋ p at the stop).
/// The rule is evaluated independently of the sampler (k > 0 and CP half-width ≤ ρ k/n).
fn stop_law(p: f64, block: u64, rho: f64, max_blocks: usize) -> (Vec<f64>, f64) {
    let b = block as usize;
    // Binomial(block, p) by the recurrence of its terms.
    let mut binom = vec![(1.0 - p).powi(b as i32); b + 1];
    for j in 1..=b {
        binom[j] = binom[j - 1] * (b - j + 1) as f64 / j as f64 * p / (1.0 - p);
    }
    let mut alive = vec![1.0];
    let (mut stops, mut coverage) = (Vec::new(), 0.0);
    for m in 1..=max_blocks {
        let mut next = vec![0.0; alive.len() + b];
        for (k, &a) in alive.iter().enumerate() {
            for (j, &q) in binom.iter().enumerate() {
                next[k + j] += a * q;
            }
        }
        let n = (m * b) as u64;
        let mut stopped = 0.0;
        for (k, mass) in next.iter_mut().enumerate() {
            // Far tails are dropped: at most 12 801 entries of < 10⁻²⁰ per block,
            // below 3·10⁻¹⁴ over 200 blocks, far below what 3000 repetitions can see.
            if *mass < 1e-20 {
                *mass = 0.0;
                continue;
            }
            let (lo, hi) = clopper_pearson(k as u64, n);
            if k > 0 && 0.5 * (hi - lo) <= rho * k as f64 / n as f64 {
                stopped += *mass;
                if lo <= p && p <= hi {
                    coverage += *mass;
                }
                *mass = 0.0;
            }
        }
        stops.push(stopped);
        alive = next;
        if alive.iter().sum::<f64>() < 1e-15 {
            stops.resize(max_blocks, 0.0);
            break;
        }
    }
    (stops, coverage)
}

/// The sampler's stopping code (`SamplingRule::decide` on whole blocks) on R = 3000
/// repetitions of Bernoulli(p = 0.1) samples, against the exact law of the stop.
///
/// Coverage: the number C of repetitions whose Clopper–Pearson interval at the stop
/// covers p is Binomial(R, c) with the exact c from the dynamic programme; accept
/// |C − R c| ≤ 4.5 √(R c (1 − c)) (false alarm 7·10⁻⁶; at c ≈ 0.95 the band is
/// ±54, so a coverage of 0.92 (R c lower by 90) fails).
///
/// Distribution of the stop: the counts of stops per block index, pooled so that each
/// class expects ≥ 10, against the exact probabilities by Pearson's χ² with d = classes − 1
/// degrees of freedom; accept χ² ≤ the 10⁻⁴ upper quantile by Wilson–Hilferty,
/// d (1 − 2/(9d) + 3.719 √(2/(9d)))³ (accurate to < 1 % of the quantile for d ≥ 3).
/// And the mean of n within 4.5 standard errors (the law's own standard deviation) of
/// the exact E[n].
#[test]
fn the_stopping_code_has_the_exact_law_and_coverage_of_the_rule() {
    let (p, block, rho, reps) = (0.1, 64u64, 0.2, 3000u64);
    let max_blocks = 200;
    let rule = SamplingRule {
        block,
        relative_half_width: Some(rho),
        absolute_half_width: None,
        max_samples: block * max_blocks as u64,
        max_sample_steps: None,
        rate: false,
    };
    let (law, c) = stop_law(p, block, rho, max_blocks);
    assert!(
        (law.iter().sum::<f64>() - 1.0).abs() < 1e-9,
        "the rule stops within the budget"
    );
    let mut observed = vec![0u64; max_blocks];
    let mut covered = 0u64;
    for rep in 0..reps {
        let s = Stream::new(2026, rep, 0, Purpose::Draws);
        let mut t = Tally::default();
        let mut i = 0;
        let why = loop {
            for _ in 0..block {
                t.samples += 1;
                t.capsized += u64::from(s.uniform(i) < p);
                i += 1;
            }
            if let Some(why) = rule.decide(&t) {
                break why;
            }
        };
        assert_eq!(why, StopReason::RelativeTarget);
        observed[(t.samples / block - 1) as usize] += 1;
        let (_, lo, hi) = rule.interval(&t).expect("an interval");
        covered += u64::from(lo <= p && p <= hi);
    }
    let r = reps as f64;
    let band = 4.5 * (r * c * (1.0 - c)).sqrt();
    assert!(
        (covered as f64 - r * c).abs() <= band,
        "{covered} of {reps} cover p; exact coverage {c} (band ±{band})"
    );
    // E[n] and SD[n] of the exact law.
    let en: f64 = law
        .iter()
        .enumerate()
        .map(|(m, q)| q * ((m + 1) as u64 * block) as f64)
        .sum();
    let en2: f64 = law
        .iter()
        .enumerate()
        .map(|(m, q)| q * (((m + 1) as u64 * block) as f64).powi(2))
        .sum();
    let sd = (en2 - en * en).sqrt();
    let mean = observed
        .iter()
        .enumerate()
        .map(|(m, &o)| o as f64 * ((m + 1) as u64 * block) as f64)
        .sum::<f64>()
        / r;
    assert!(
        (mean - en).abs() <= 4.5 * sd / r.sqrt(),
        "mean n {mean} vs exact {en} (sd {sd})"
    );
    // χ² over classes pooled from the first block on until each expects ≥ 10.
    let (mut chi2, mut classes) = (0.0, 0);
    let (mut e, mut o) = (0.0, 0u64);
    for m in 0..max_blocks {
        e += law[m] * r;
        o += observed[m];
        let rest: f64 = law[m + 1..].iter().sum::<f64>() * r;
        if e >= 10.0 && (rest >= 10.0 || m + 1 == max_blocks) {
            chi2 += (o as f64 - e).powi(2) / e;
            classes += 1;
            (e, o) = (0.0, 0);
        } else if rest < 10.0 {
            // The tail joins the current class.
            e += rest;
            o += observed[m + 1..].iter().sum::<u64>();
            chi2 += (o as f64 - e).powi(2) / e;
            classes += 1;
            break;
        }
    }
    let d = f64::from(classes - 1);
    assert!(d >= 3.0, "{classes} classes");
    let q = d * (1.0 - 2.0 / (9.0 * d) + 3.719 * (2.0 / (9.0 * d)).sqrt()).powi(3);
    assert!(
        chi2 <= q,
        "χ² = {chi2} over {classes} classes, 10⁻⁴ quantile {q}"
    );
}
