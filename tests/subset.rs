//! Rare events by subset simulation ([`rollcore::subset`]): the input map's law against
//! the sweep's own sea, agreement with a brute-force count, the Au–Beck variance against
//! the runs' spread, bit-identity across instruction sets and thread counts, and the
//! replay of a capsizing sample from its inputs.
//!
//! (Rice's rate for a linear closed loop at small probabilities is
//! tests/python/test_subset_rice.py.)

use crate::support::{available_isas, run_study, study};
use rollcore::splitting::run_cell;
use rollcore::subset::SeaInputs;
use rollcore::{Isa, Lineage, Purpose, Stream, normal_quantile_as241, record_path};

/// The uncontrolled escape equation α'' + 0.1 α' + α − α² = M(t) in a JONSWAP sea of 16
/// components (`model`), significant amplitude 0.08 at ω_p = 0.9, from rest to t = 60
/// (dt = 0.04), with `rest` added: P(capsize) ≈ 0.02.
fn sea(samples: u64, model: &str, rest: &str) -> String {
    format!(
        r#"
seed = 5
samples = {samples}
[sim]
dt = 0.04
duration = 60.0
[plant]
beta = 0.1
[wave]
spectrum = "jonswap"
model = "{model}"
components = 16
amplitude = 0.08
omega = 0.9
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 10.0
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

/// The count of a sweep of `n` samples: p and its standard error.
fn count(model: &str, n: u64) -> (f64, f64) {
    let c = &run_study(&study(&sea(n, model, "")))[0].summary;
    let p = c.capsize_probability;
    (p, (p * (1.0 - p) / n as f64).sqrt())
}

/// Subset simulation agrees with the count for both sea models. Its estimator is
/// asymptotically unbiased with a bias of order 1/N (docs/rare_events.md §H); at N = 200
/// and p0 = 0.1 (one or two levels) that is of order p0/N-relative, a few per cent, below
/// the test's resolution: |Δ| ≤ 4 combined standard errors (the mean of 200 runs is close
/// to normal; the count's se is binomial), a false alarm below 10⁻³ — and the Au–Beck
/// within-run estimate agrees with the runs' spread within 30 % (the empirical variance of
/// 200 skewed estimates has a relative standard error ≈ √((κ − 1)/200) ≈ 0.15 at
/// kurtosis κ ≈ 5; 2 of those).
///
/// Interval coverage by repetition: each model's 200 runs make 20 groups of 10, and each
/// group's 95 % Student-t interval, widened by the count's own standard error
/// (t₉ √(s² + se_bf²): the reference p is itself estimated, its se_bf 0.3–0.4 of a group's
/// s), must cover the count's p in at least 32 of the 40 groups. A true coverage of 90 %
/// (a mean of 10 runs whose estimates have a skewness of about 0.5) meets that with
/// probability 0.96 (binomial, as the splitting test), so a failure means intervals that
/// are too narrow or an estimate that is biased. (At this seed 38 of 40 cover.)
#[test]
fn subset_simulation_agrees_with_a_brute_force_count() {
    let t9 = 2.262_157_162_798_205;
    let (mut covered, mut groups) = (0, 0);
    for model in ["random_amplitude", "random_phase"] {
        let (p_bf, se_bf) = count(model, 40_000);
        assert!((0.005..0.05).contains(&p_bf), "{model}: {p_bf}");
        let s = study(&sea(
            200,
            model,
            "[rare]\nmethod = \"subset\"\nruns = 200\nblock = 20\nscore = \"roll\"\n",
        ));
        let set = s.splitting().expect("[rare]");
        let c = run_cell(&s, &set, 0, Isa::detect(), &|_| {});
        let m = &c.summary;
        assert_eq!(
            (m.runs, m.replicas, m.kill, m.extinct_runs),
            (200, 200, 180, 0)
        );
        println!(
            "{model}: subset {:.5} ± {:.5} (within {:.5}), count {p_bf:.5} ± {se_bf:.5}",
            m.p, m.se_between, m.se_within
        );
        let tol = 4.0 * (se_bf * se_bf + m.se_between * m.se_between).sqrt();
        assert!((m.p - p_bf).abs() <= tol, "{model}: {} vs {p_bf}", m.p);
        let est: Vec<f64> = c.runs.iter().map(|r| r.estimate).collect();
        for g in est.chunks_exact(10) {
            let mean = g.iter().sum::<f64>() / 10.0;
            let var = g.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / 9.0 / 10.0;
            groups += 1;
            if (mean - p_bf).abs() <= t9 * (var + se_bf * se_bf).sqrt() {
                covered += 1;
            }
        }
        assert!(
            (m.se_within / m.se_between - 1.0).abs() < 0.3,
            "{model}: within {} vs between {}",
            m.se_within,
            m.se_between
        );
        // Every level reports the fraction of its moves accepted, and the chains moved.
        let acc: Vec<f64> = c
            .runs
            .iter()
            .flat_map(|r| &r.levels)
            .map(|l| l.acceptance.expect("a level with moves"))
            .collect();
        assert!(acc.iter().all(|a| (0.0..=1.0).contains(a)));
        assert!(
            acc.iter().sum::<f64>() / acc.len() as f64 > 0.0,
            "{model}: no move accepted"
        );
    }
    println!("coverage: {covered} of {groups} groups of 10 runs");
    assert_eq!(groups, 40);
    assert!(
        covered >= 32,
        "{covered} of {groups} groups cover the count's p"
    );
}

/// The inputs' map has the sweep's law: over 4000 standard normal input vectors the
/// record's moment variance Σ a_i²/2 has the mean of the sweep's records (both m0 in
/// expectation, docs/rare_events.md §H.1) within 4 standard errors of the difference.
#[test]
fn the_input_map_gives_the_seas_law() {
    for model in ["random_amplitude", "random_phase"] {
        let s = study(&sea(4000, model, ""));
        let samples = s.cell_samples_range(0, 0..4000).params;
        let map = SeaInputs::new(s.sim(), &samples[0]).expect("a sea of components");
        let d = map.dimension();
        let stream = Stream::new(9, 0, 0, Purpose::Subset);
        let var =
            |r: &[rollcore::RegularWave]| r.iter().map(|w| w.amplitude.powi(2) / 2.0).sum::<f64>();
        let from_inputs: Vec<f64> = (0..4000u64)
            .map(|g| {
                let z: Vec<f64> = (0..d as u64)
                    .map(|c| normal_quantile_as241(stream.block_pair(g * d as u64 + c).0))
                    .collect();
                var(&map.record(&z))
            })
            .collect();
        let drawn: Vec<f64> = samples
            .iter()
            .map(|p| var(&p.wave_record(s.sim())))
            .collect();
        let stats = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let s2 = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
            (m, s2 / v.len() as f64)
        };
        let ((a, va), (b, vb)) = (stats(&from_inputs), stats(&drawn));
        let m0 = (0.08f64 / 2.0).powi(2);
        println!("{model}: inputs {a:.6e}, sweep {b:.6e}, m0 {m0:.6e}");
        assert!(
            (a - b).abs() <= 4.0 * (va + vb).sqrt(),
            "{model}: {a} vs {b}"
        );
        assert!((a / m0 - 1.0).abs() < 0.05, "{model}: {a} vs m0 {m0}");
    }
}

fn small() -> String {
    sea(
        40,
        "random_amplitude",
        "[rare]\nmethod = \"subset\"\nruns = 4\nblock = 2\np0 = 0.25\n",
    )
}

#[test]
fn subset_simulation_gives_the_same_bits_on_every_instruction_set_and_thread_count() {
    let s = study(&small());
    let set = s.splitting().expect("[rare]");
    let reference = run_cell(&s, &set, 0, Isa::Scalar, &|_| {});
    assert!(reference.runs.iter().all(|r| !r.events.is_empty()));
    for isa in available_isas("subset_simulation_gives_the_same_bits") {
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

/// A capsizing sample's inputs replay it: the same capsize time, bit for bit.
#[test]
fn a_capsizing_sample_replays_from_its_inputs() {
    let s = study(&small());
    let set = s.splitting().expect("[rare]");
    let c = run_cell(&s, &set, 0, Isa::detect(), &|_| {});
    let params = s.cell_samples_range(0, 0..1).params[0];
    let map = SeaInputs::new(s.sim(), &params).expect("a sea of components");
    let mut replayed = 0;
    for e in c.runs.iter().flat_map(|r| &r.events).take(5) {
        assert_eq!(e.inputs.len(), map.dimension());
        let record = map.record(&e.inputs);
        let (m, _, _) = record_path(
            s.sim(),
            set.score,
            &params,
            &Lineage::default(),
            Some(&record),
            1,
        );
        assert!(m.capsized);
        assert_eq!(m.capsize_time, Some(e.capsize_time));
        replayed += 1;
    }
    assert!(replayed > 0);
}
