//! Random valid study files through Study::new and run_cells.

use super::*;

// ----------------------------------------------------------------------------------------
// Studies: random valid study files through Study::new and run_cells
// ----------------------------------------------------------------------------------------

fn num(x: f64) -> String {
    // `{:?}` is the shortest text that reads back as the same f64, in a form TOML accepts.
    format!("{x:?}")
}

/// A TOML value for a parameter within [lo, hi]: fixed, a list, a range, or a bounded
/// distribution (uniform, truncated normal).
fn param_toml(lo: f64, hi: f64) -> BoxedStrategy<String> {
    prop_oneof![
        4 => (lo..=hi).prop_map(num),
        1 => proptest::collection::vec(lo..=hi, 1..=3)
            .prop_map(|v| format!("[{}]", v.into_iter().map(num).collect::<Vec<_>>().join(", "))),
        1 => (lo..=hi, lo..=hi, 1u64..=3).prop_map(|(a, b, steps)| {
            let to = if steps == 1 { a } else { b };
            format!("{{ from = {}, to = {}, steps = {steps} }}", num(a), num(to))
        }),
        2 => (lo..=hi, lo..=hi).prop_map(|(a, b)| {
            if a == b {
                num(a)
            } else {
                format!(
                    "{{ dist = \"uniform\", low = {}, high = {} }}",
                    num(a.min(b)),
                    num(a.max(b))
                )
            }
        }),
        1 => (lo..=hi, 1e-3f64..=1.0, 0.01f64..=1.0, 0.01f64..=1.0).prop_map(move |(mean, s, a, b)| {
            let w = hi - lo;
            let (low, high) = ((mean - a * w).max(lo), (mean + b * w).min(hi));
            if low < high {
                format!(
                    "{{ dist = \"truncated_normal\", mean = {}, std = {}, low = {}, high = {} }}",
                    num(mean), num(s * w), num(low), num(high)
                )
            } else {
                num(mean)
            }
        }),
    ]
    .boxed()
}

/// A random valid study: a few keys fixed, on grids or drawn, any design, small counts.
fn study_toml() -> impl Strategy<Value = String> {
    let sim = (
        prop_oneof![Just(1e-3), Just(2e-3), Just(5e-3)],
        2u64..=200,
        prop_oneof![
            Just(String::new()),
            log_uniform(-3.0, 0.0).prop_map(|b| format!("settling_band = {}\n", num(b))),
            log_uniform(-2.0, 0.0).prop_map(|b| format!("settling_relative = {}\n", num(b))),
        ],
        prop_oneof![Just(0.0), 0.0..=1.0f64],
        1.0..=10.0f64,
        prop_oneof![Just(0u64), 1u64..=10],
    )
        .prop_map(|(dt, steps, band, dwell, threshold, hold)| {
            let duration = steps as f64 * dt;
            let period = if hold > 0 {
                format!("control_period = {}\n", num(hold as f64 * dt))
            } else {
                String::new()
            };
            format!(
                "[sim]\ndt = {}\nduration = {}\n{band}settling_dwell = {}\ncapsize_threshold = {}\n{period}",
                num(dt),
                num(duration),
                num(dwell * duration),
                num(threshold)
            )
        });
    let beta = prop_oneof![
        4 => param_toml(-0.5, 2.0),
        1 => (0.0..=1.0f64, 1e-3f64..=0.05)
            .prop_map(|(m, s)| format!("{{ dist = \"normal\", mean = {}, std = {} }}", num(m), num(s))),
    ];
    let phase = prop_oneof![
        3 => param_toml(-7.0, 7.0),
        1 => (-3.0..=3.0f64, 0.01f64..=1.0)
            .prop_map(|(m, s)| format!("{{ dist = \"normal\", mean = {}, std = {} }}", num(m), num(s))),
    ];
    let optional = |s: BoxedStrategy<String>| prop_oneof![Just(None), s.prop_map(Some)];
    let omega_max = prop_oneof![
        3 => param_toml(1e-3, 20.0),
        1 => (-3.0..=2.0f64, 0.05f64..=0.5)
            .prop_map(|(mu, s)| format!("{{ dist = \"lognormal\", mu = {}, sigma = {} }}", num(mu), num(s))),
    ];
    let wave = (
        param_toml(0.0, 2.0),
        param_toml(0.0, 20.0),
        phase,
        param_toml(0.0, 1.0),
    );
    let estimate = (
        optional(param_toml(0.0, 2.0)),
        optional(param_toml(0.0, 20.0)),
        optional(param_toml(-7.0, 7.0)),
    );
    let initial = (param_toml(-0.9, 0.9), param_toml(-0.9, 0.9));
    let head = (
        0u64..(i64::MAX as u64),
        1u64..=16,
        prop_oneof![Just("random"), Just("latin"), Just("sobol")],
        any::<bool>(),
    );
    let gains = proptest::collection::vec((0.0..=1.0f64, 0.0..=1.0f64), 1..=2);
    (head, sim, beta, wave, estimate, omega_max, initial, gains).prop_map(
        |(
            (seed, samples, design, allow_unstable),
            sim,
            beta,
            (amp, omega, phase, ramp),
            (e_amp, e_omega, e_phase),
            omega_max,
            (alpha, rate),
            gains,
        )| {
            let mut t = format!(
                "seed = {seed}\nsamples = {samples}\ndesign = \"{design}\"\nallow_unstable = {allow_unstable}\n\n{sim}\n\
                 [plant]\nbeta = {beta}\n\n[wave]\namplitude = {amp}\nomega = {omega}\nphase = {phase}\nramp_time = {ramp}\n\n[estimate]\n"
            );
            for (k, v) in [("amplitude", e_amp), ("omega", e_omega), ("phase", e_phase)] {
                if let Some(v) = v {
                    t += &format!("{k} = {v}\n");
                }
            }
            t += &format!(
                "\n[actuator]\nmass = 15.0\narm = 3.0\neccentricity = 1.0\nomega_max = {omega_max}\ntorque_scale = 2.0\n\n\
                 [initial]\nalpha = {alpha}\nrate = {rate}\n"
            );
            for (i, (a, b)) in gains.into_iter().enumerate() {
                // Stable gains (β ≥ −0.5) unless allow_unstable, else anything in [−0.5, 10].
                let (k1, k2) = if allow_unstable {
                    (-0.5 + 10.5 * a, -0.5 + 10.5 * b)
                } else {
                    (0.6 + 9.4 * a, 10.0 * b)
                };
                t += &format!("\n[[gains]]\nname = \"g{i}\"\nk1 = {}\nk2 = {}\n", num(k1), num(k2));
            }
            t
        },
    )
}

/// Every cell of `study` with `opts`: (index, params, draws, metrics, summary).
type Delivered = Vec<(
    u64,
    Vec<SampleParams>,
    Vec<f64>,
    Vec<SampleMetrics>,
    rollcore::CellSummary,
)>;

fn run_all(study: &Study, opts: SweepOptions<'_>) -> Delivered {
    let mut out = Vec::new();
    run_cells(
        study,
        0..study.n_cells(),
        opts,
        |c: CellResult| -> Result<(), ()> {
            out.push((
                c.index,
                c.samples.params,
                c.samples.draws,
                c.metrics,
                c.summary,
            ));
            Ok(())
        },
    )
    .expect("run_cells");
    out
}

proptest! {
    #![proptest_config(config(64))]

    /// Random valid study files: accepted, every drawn sample valid, every summary
    /// consistent, and the same results whatever the chunking and instruction set.
    #[test]
    fn random_valid_studies_give_consistent_summaries(text in study_toml()) {
        let spec: StudySpec = toml::from_str(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        let allow_unstable = spec.allow_unstable;
        let study = Study::new(spec).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        // Keep the case small: the text can put up to 10 keys on grids.
        prop_assume!(study.n_cells() * study.samples_per_cell() <= 4096);
        let sim = study.sim().clone();
        let duration = study.run_steps() as f64 * sim.dt;
        let default = run_all(&study, SweepOptions::default());
        prop_assert_eq!(default.len() as u64, study.n_cells());
        for (i, (index, params, draws, metrics, summary)) in default.iter().enumerate() {
            prop_assert_eq!(*index, i as u64);
            prop_assert_eq!(params.len() as u64, study.samples_per_cell());
            prop_assert_eq!(draws.len(), params.len() * study.dims().len());
            prop_assert!(draws.iter().all(|x| x.is_finite()));
            for (p, m) in params.iter().zip(metrics) {
                prop_assert!(p.validate(allow_unstable).is_ok(), "{:?}\n{}", p.validate(allow_unstable), text);
                prop_assert!(p.initial.alpha < sim.capsize_threshold);
                check_sample_metrics(&sim, duration, p, m);
            }
            check_cell_summary(summary, study.samples_per_cell());
        }
        let one_at_a_time = run_all(
            &study,
            SweepOptions { samples_in_flight: 1, isa: Isa::Scalar, ..SweepOptions::default() },
        );
        prop_assert!(one_at_a_time == default, "chunking or ISA changed the results\n{}", text);
    }
}
