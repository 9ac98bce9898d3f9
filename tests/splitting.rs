//! Rare events by adaptive multilevel splitting ([`rollcore::splitting`]): agreement with
//! brute-force counts, the unbiasedness and the interval coverage by repetition, the
//! genealogical variance estimate against the runs' spread, Kramers–Mel'nikov–Meshkov for
//! the escape equation, bit-identity across instruction sets and thread counts, and the
//! replay of split paths.
//!
//! (Rice's rate for a linear closed loop down to 10⁻⁹ is tests/python/test_splitting_rice.py.)

use crate::support::{available_isas, rollcli, run_study, study, write_config};
use rollcore::splitting::{SplittingCell, run_cell};
use rollcore::{
    Isa, Kernel, Lineage, PathChoice, PathSpec, RareMethod, ReplayError, record_path, replay_path,
    run_paths,
};

/// The uncontrolled escape equation α'' + β α' + α − α² = ξ (β = 0.1), white noise of
/// two-sided density `s0`, from rest, to `duration` in steps of 0.05, with `rest` added.
fn escape(samples: u64, s0: f64, duration: f64, rest: &str) -> String {
    format!(
        r#"
seed = 11
samples = {samples}
[sim]
dt = 0.05
duration = {duration}
[plant]
beta = 0.1
[wave]
spectrum = "white_noise"
s0 = {s0}
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
[initial]
alpha = 0.0
[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"
{rest}
"#
    )
}

/// S0 of the escape equation at barrier ΔU/kT = `theta`: kT = π S0 / β, ΔU = 1/6
/// (docs/kramers.md §1).
fn s0_at(theta: f64) -> f64 {
    0.1 / (6.0 * std::f64::consts::PI * theta)
}

/// One cell's splitting answer on this CPU's widest instruction set.
fn split(text: &str) -> SplittingCell {
    let s = study(text);
    let set = s.splitting().expect("a [rare] study");
    run_cell(&s, &set, 0, Isa::detect(), &|_| {})
}

/// ΔU/kT = 6, from rest, horizon 100: p ≈ 0.023, which 40 000 samples count to ±3 %.
fn moderate() -> (f64, f64) {
    let bf = study(&escape(40_000, s0_at(6.0), 100.0, ""));
    let c = &run_study(&bf)[0].summary;
    let p = c.capsize_probability;
    (p, (p * (1.0 - p) / 40_000.0).sqrt())
}

/// Both reaction coordinates agree with the count: their estimators are unbiased
/// (Bréhier et al. 2016), so the difference of the two means is centred with variance
/// se_bf² + se_ams², and |Δ| ≤ 4 of its standard deviations fails with probability below
/// 10⁻³ (se_ams comes from 20 runs: a t with 19 degrees of freedom beyond 4 has
/// probability 7·10⁻⁴).
#[test]
fn splitting_agrees_with_a_brute_force_count_for_both_coordinates() {
    let (p_bf, se_bf) = moderate();
    assert!((0.015..0.035).contains(&p_bf), "{p_bf}");
    for score in ["energy", "roll"] {
        let c = split(&escape(
            100,
            s0_at(6.0),
            100.0,
            &format!("[rare]\nruns = 20\nkill = 10\nscore = \"{score}\"\n"),
        ));
        let s = &c.summary;
        assert_eq!(
            (s.runs, s.replicas, s.kill, s.extinct_runs),
            (20, 100, 10, 0)
        );
        let tol = 4.0 * (se_bf * se_bf + s.se_between * s.se_between).sqrt();
        println!(
            "{score}: splitting {:.5} ± {:.5}, count {p_bf:.5} ± {se_bf:.5}",
            s.p, s.se_between
        );
        assert!(
            (s.p - p_bf).abs() <= tol,
            "{score}: splitting {} ± {}, count {p_bf} ± {se_bf}",
            s.p,
            s.se_between
        );
        // The interval is the mean ± t₁₉ se: t₀.₉₇₅(19) = 2.093.
        assert!((s.p_high - s.p - 2.093 * s.se_between).abs() < 1e-3 * s.se_between);
    }
}

/// 400 runs of N = 20 replicas in 40 groups of 10: the mean of all runs is unbiased
/// (within 4 combined standard errors of the count), each group's Student-t interval
/// covers the count's p, and the runs' genealogical variance estimates average to the
/// runs' empirical variance.
///
/// Coverage: the t interval of a mean of 10 skewed estimates covers less than its nominal
/// 95 %; we require 32 of 40 groups (80 %), which a true coverage of 90 % meets with
/// probability 0.96 (binomial), so a failure means coverage well below that. The count's
/// own error (±3 % of p at 1 se) is a tenth of a group's standard error (≈ 20 %).
///
/// Variance: E[V̂] = Var p̂ exactly (docs/rare_events.md §F.3); the empirical variance of
/// 400 estimates has a relative standard error √((κ − 1)/400) ≈ 0.1 for a kurtosis κ ≈ 5,
/// the mean of the V̂ less, so we allow 40 % (4 of those standard errors).
#[test]
fn splitting_is_unbiased_and_its_intervals_cover_by_repetition() {
    let (p_bf, se_bf) = moderate();
    let c = split(&escape(
        20,
        s0_at(6.0),
        100.0,
        "[rare]\nruns = 400\nblock = 40\nkill = 2\n",
    ));
    let est: Vec<f64> = c.runs.iter().map(|r| r.estimate).collect();
    assert_eq!(est.len(), 400);
    let n = est.len() as f64;
    let mean = est.iter().sum::<f64>() / n;
    let var = est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let se = (var / n).sqrt();
    assert!(
        (mean - p_bf).abs() <= 4.0 * (se * se + se_bf * se_bf).sqrt(),
        "mean of 400 runs {mean} ± {se}, count {p_bf} ± {se_bf}"
    );
    let v_hat = c.runs.iter().map(|r| r.variance_estimate).sum::<f64>() / n;
    assert!(
        (v_hat / var - 1.0).abs() <= 0.4,
        "genealogical variance {v_hat}, empirical {var}"
    );
    let t9 = 2.262_157_162_798_205;
    let covered = est
        .chunks(10)
        .filter(|g| {
            let m = g.iter().sum::<f64>() / 10.0;
            let s = (g.iter().map(|e| (e - m).powi(2)).sum::<f64>() / 9.0 / 10.0).sqrt();
            (m - p_bf).abs() <= t9 * s
        })
        .count();
    println!(
        "400 runs: mean {mean:.5} ± {se:.5} (count {p_bf:.5}), V̂/var = {:.3}, coverage {covered}/40",
        v_hat / var
    );
    assert!(covered >= 32, "{covered} of 40 groups cover p");
}

/// Kramers' rate with Mel'nikov–Meshkov's energy-diffusion correction (docs/kramers.md,
/// from scripts/literature/kramers_escape.py, independent of this code): at β = 0.1 and
/// ΔU/kT = 14, r_MM = 1.2271·10⁻⁷ per time unit, so a window of 200 after a burn-in of 50
/// (the well's quasi-stationary law is reached within 10–40) has P = 1 − exp(−r T) =
/// 2.454·10⁻⁵, brute force's cost: 4·10⁹ sample-steps per capsize. A capsize (reaching
/// α = 1) counts the paths that touch the saddle and fall back: 1 + 0.18 β = 1.018 times the
/// escape rate (kramers.md §5). The asymptotic formula's own error is O(kT/ΔU · ln): the
/// brute-force check of kramers.md §5 found 0.94 at β = 0.1, ΔU/kT = 4, and it shrinks with
/// the barrier, so we allow that 10 % beside 4 standard errors of the 20 runs' mean.
#[test]
fn the_escape_rate_agrees_with_kramers_and_melnikov_meshkov() {
    let c = split(&escape(
        100,
        3.789_40e-4,
        250.0,
        "[exposure]\nburn_in = 50.0\n[rare]\nruns = 20\nkill = 10\n",
    ));
    let s = &c.summary;
    let oracle = 1.018 * -(-1.2271e-7f64 * 200.0).exp_m1();
    let ratio = s.p / oracle;
    let se = s.se_between / oracle;
    println!(
        "Kramers–MM: p = {:.4e} ± {:.2e}, oracle {oracle:.4e}, ratio {ratio:.3} ± {se:.3}, {} sample-steps, brute force {:.3e}",
        s.p, s.se_between, s.sample_steps, s.brute_force_sample_steps
    );
    assert!(
        (ratio - 1.0).abs() <= 4.0 * se + 0.1,
        "splitting / Kramers–MM = {ratio} ± {se}"
    );
    // Counting would need 1.96² (1 − p)/(p ε²) records of 5000 steps for the same
    // interval: at ε ≈ 0.16 that is ~10¹⁰ sample-steps, 100 times what splitting spent.
    assert!(s.brute_force_sample_steps > 100.0 * s.sample_steps as f64);
}

/// A small, cheap study whose every run branches many times.
fn small() -> String {
    escape(
        32,
        s0_at(6.0),
        40.0,
        "[rare]\nruns = 4\nblock = 2\nkill = 5\n",
    )
}

#[test]
fn splitting_gives_the_same_bits_on_every_instruction_set_and_thread_count() {
    let s = study(&small());
    let set = s.splitting().expect("[rare]");
    let reference = run_cell(&s, &set, 0, Isa::Scalar, &|_| {});
    assert!(
        reference
            .runs
            .iter()
            .all(|r| r.levels.len() > 3 && !r.events.is_empty())
    );
    for isa in available_isas("splitting_gives_the_same_bits") {
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool");
            let got = pool.install(|| run_cell(&s, &set, 0, isa, &|_| {}));
            assert_eq!(got, reference, "{isa:?}, {threads} threads");
        }
    }
}

/// The root replicas of run m are samples m N … of the cell, computed as the sweep
/// computes them: a lineage without branches changes no bit of the kernel.
#[test]
fn a_root_path_is_the_sweeps_sample() {
    let s = study(&small());
    let params = s.cell_samples_range(0, 32..48).params;
    let root = Lineage::default();
    let specs: Vec<PathSpec<'_>> = params
        .iter()
        .map(|_| PathSpec {
            lineage: &root,
            split: None,
            record: None,
        })
        .collect();
    let plain = Kernel::Detailed.run_on(Isa::detect(), s.sim(), &params);
    let paths = run_paths(Isa::detect(), s.sim(), Default::default(), &params, &specs);
    assert_eq!(paths.iter().map(|(m, _)| *m).collect::<Vec<_>>(), plain);
}

/// Every capsizing path of a run replays to its capsize time, and a split path is its
/// parent's path up to the branch point and a different one after it.
#[test]
fn a_split_path_follows_its_parent_to_the_branch_and_replays_exactly() {
    let s = study(&small());
    let set = s.splitting().expect("[rare]");
    let c = run_cell(&s, &set, 0, Isa::detect(), &|_| {});
    let mut checked = 0;
    for e in c.runs.iter().flat_map(|r| &r.events) {
        let j = e.sample as usize;
        let params = s.cell_samples_range(0, j..j + 1).params[0];
        let (m, end, path) = record_path(s.sim(), set.score, &params, &e.lineage, None, 1);
        assert!(m.capsized && end.max_coordinate >= 1.0);
        assert_eq!(m.capsize_time, Some(e.capsize_time));
        let Some(last) = e.lineage.0.last() else {
            continue;
        };
        let parent = Lineage(e.lineage.0[..e.lineage.0.len() - 1].to_vec());
        let (_, _, before) = record_path(s.sim(), set.score, &params, &parent, None, 1);
        let b = last.from_step as usize;
        // Points 0..=b are the state before any draw of step b.
        assert_eq!(path.alpha[..=b], before.alpha[..=b]);
        assert_eq!(path.rate[..=b], before.rate[..=b]);
        let n = path.alpha.len().min(before.alpha.len());
        assert!(n <= b + 1 || path.alpha[b + 1..n] != before.alpha[b + 1..n]);
        checked += 1;
    }
    assert!(checked >= 10, "{checked} split capsizes checked");
}

/// `replay_path`, which `rollcli simulate --lineage` and `rollpy.simulate(lineage=...)`
/// call, is the recorded path of the event's root sample and lineage, to the bit; what is
/// not a path of the study is refused with its reason, and by the CLI with exit 2 and a
/// message naming the option.
#[test]
fn a_replayed_path_is_its_recorded_path_and_other_paths_are_refused() {
    let s = study(&small());
    let set = s.splitting().expect("[rare]");
    let c = run_cell(&s, &set, 0, Isa::detect(), &|_| {});
    let e = c
        .runs
        .iter()
        .flat_map(|r| &r.events)
        .find(|e| !e.lineage.0.is_empty())
        .expect("a split path that capsized");
    let text = e.lineage.to_text();
    let choice = PathChoice::Lineage {
        sample: u64::from(e.sample),
        lineage: &text,
    };
    let got = replay_path(&s, 0, choice, 3).expect("replays");
    let j = e.sample as usize;
    let params = s.cell_samples_range(0, j..j + 1).params[0];
    let (m, end, path) = record_path(s.sim(), set.score, &params, &e.lineage, None, 3);
    assert_eq!(m.capsize_time, Some(e.capsize_time));
    assert_eq!(
        (got.metrics, got.end, &got.trajectory, &got.lineage),
        (m, end, &path, &e.lineage)
    );
    assert_eq!((got.params, got.inputs), (params, None));

    let root = |sample| PathChoice::Lineage {
        sample,
        lineage: "",
    };
    // 4 runs × 32 replicas: root samples 0 to 127.
    assert_eq!(
        replay_path(&s, 0, root(128), 1).unwrap_err(),
        ReplayError::Sample {
            sample: 128,
            roots: 128
        }
    );
    assert!(replay_path(&s, 0, root(127), 1).is_ok());
    assert!(matches!(
        replay_path(&s, 1, root(0), 1),
        Err(ReplayError::Cell(_))
    ));
    let bad = PathChoice::Lineage {
        sample: 0,
        lineage: "x",
    };
    assert!(matches!(
        replay_path(&s, 0, bad, 1),
        Err(ReplayError::Lineage(_))
    ));
    assert_eq!(
        replay_path(&s, 0, PathChoice::Inputs(&[0.0]), 1).unwrap_err(),
        ReplayError::WrongMethod {
            method: RareMethod::Splitting
        }
    );
    let counting = study(&escape(32, s0_at(6.0), 40.0, ""));
    assert_eq!(
        replay_path(&counting, 0, root(0), 1).unwrap_err(),
        ReplayError::NotRare
    );

    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, &small());
    for (args, message) in [
        (
            &["--sample", "128", "--lineage", ""][..],
            "--sample 128: the cell's runs have root samples 0 to 127",
        ),
        (&["--lineage", "x"], "--lineage x: "),
        (&["--cell", "1", "--lineage", ""], "--cell 1 "),
        (&["--inputs", "0"], "rare.method is \"splitting\""),
        (
            &["--inputs", "abc"],
            "--inputs: `abc` is not a finite number",
        ),
        (
            &["--lineage", "", "--set", "plant.beta=0.2"],
            "--set with --lineage",
        ),
    ] {
        let mut all = vec!["simulate", "study.toml"];
        all.extend_from_slice(args);
        let o = rollcli(d, &all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
    }
    std::fs::write(d.join("counting.toml"), escape(32, s0_at(6.0), 40.0, "")).expect("written");
    let o = rollcli(d, &["simulate", "counting.toml", "--lineage", ""]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("has no [rare] section"));
}

/// Drawn initial states: a replica whose first point is already above the level is split
/// there (everything after its initial state fresh), and the estimate still agrees with
/// the count (tolerance as in the first test). α(0) ~ U(0, 0.9) below the barrier at 1,
/// ΔU/kT = 10, horizon 50: most capsizes start high.
#[test]
fn splitting_agrees_with_a_count_when_the_initial_state_is_drawn() {
    let drawn = |samples: u64, rest: &str| {
        escape(samples, s0_at(10.0), 50.0, rest).replace(
            "alpha = 0.0",
            "alpha = { dist = \"uniform\", low = 0.0, high = 0.9 }",
        )
    };
    let bf = study(&drawn(40_000, ""));
    let p_bf = run_study(&bf)[0].summary.capsize_probability;
    let se_bf = (p_bf * (1.0 - p_bf) / 40_000.0).sqrt();
    assert!(p_bf > 0.002, "{p_bf}");
    let c = split(&drawn(
        100,
        "[rare]\nruns = 20\nkill = 10\nscore = \"roll\"\n",
    ));
    let s = &c.summary;
    println!(
        "drawn α(0): splitting {:.5} ± {:.5}, count {p_bf:.5} ± {se_bf:.5}",
        s.p, s.se_between
    );
    let tol = 4.0 * (se_bf * se_bf + s.se_between * s.se_between).sqrt();
    assert!((s.p - p_bf).abs() <= tol, "{} vs {p_bf}", s.p);
}
