//! Real ships against independent oracles (derivations and the Python scripts that give
//! the reference numbers are summarised in each test): the damped Mathieu equation's
//! Floquet multiplier, the work-energy angle of a heeling lever on a GZ table, and the
//! decay envelope of linear plus quadratic damping.

use crate::support::{record, study};

/// The trajectory of the first sample of a one-cell study, every `every` steps.
fn trajectory(text: &str, every: u64) -> rollcore::Trajectory {
    let s = study(text);
    let p = s.cell_samples(0).params[0];
    record(s.sim(), &p, every).1
}

const ACTUATOR: &str = "
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
";

#[test]
fn parametric_roll_grows_by_the_damped_mathieu_floquet_multiplier() {
    // α'' + β α' + (1 + h cos(Ωe τ)) α = 0 with β = 0.05, h = 0.3, Ωe = 2 (period
    // T = π): the dominant Floquet multiplier of the monodromy matrix (DOP853 at rtol
    // 1e-13, Liouville det = e^{−βT} checked to 15 digits) is μ = −1.169428395959
    // (negative: the principal tongue's response is subharmonic). From α(0) = 1e-3 at
    // rest, α(41T)/α(40T) = μ + O((μ2/μ)^40): the second multiplier is
    // e^{−βT}/μ, so that ratio is (e^{−βT}/μ²)^40 ≈ 1e-6 relative; RK4 at T/2000 errs by
    // under 1e-10 on μ (measured 5.9e-12). Tolerance 1e-5 relative.
    let period = std::f64::consts::PI;
    let dt = period / 2000.0;
    let text = format!(
        "seed = 1\nsamples = 1\n\
         [sim]\ndt = {dt:?}\nduration = {:?}\ncapsize_threshold = 10.0\ncapsize_threshold_negative = -10.0\n\
         [plant]\nbeta = 0.05\nrestoring = \"linear\"\n\
         [parametric]\ngm_amplitude_ratio = 0.3\nencounter_omega = 2.0\n\
         [wave]\namplitude = 0.0\nomega = 1.0\n\
         [initial]\nalpha = 0.001\n\
         [controller]\nlaw = \"off\"\n{ACTUATOR}",
        42.0 * period
    );
    let tr = trajectory(&text, 1000);
    // Points every 1000 steps = T/2: index 80 is 40T, index 82 is 41T.
    assert!((tr.t[80] - 40.0 * period).abs() < 1e-9, "{}", tr.t[80]);
    assert!((tr.t[82] - 41.0 * period).abs() < 1e-9, "{}", tr.t[82]);
    let ratio = tr.alpha[82] / tr.alpha[80];
    let mu = -1.169428395959;
    assert!(
        ((ratio - mu) / mu).abs() < 1e-5,
        "α(41T)/α(40T) = {ratio}, μ = {mu}"
    );
}

#[test]
fn a_steady_heeling_lever_swings_the_table_ship_to_its_work_energy_angle() {
    // Undamped and uncontrolled from upright rest under a constant lever λ = 0.5, the
    // energy balance on the curve gives α'²/2 = λ α − V(α), V the exact (piecewise
    // quartic) antiderivative of the PCHIP curve; its first root beyond 0 (brentq at xtol
    // 1e-15 on scipy's PPoly antiderivative) is α_dyn = 0.600908645816 (40.43°). RK4 at
    // dt = 0.01 reaches it within 6e-9 (measured against the same root). The run's peak
    // is the largest sampled |α|: it lies below the true peak by at most the sampling
    // error of a maximum, (dt/2)² |α''|/2 with |α''| = |λ − r(α_dyn)| ≤ 0.62 (r ≤ 1.1102):
    // 7.8e-6. So α_dyn − 7.8e-6 − 1e-7 ≤ peak ≤ α_dyn + 1e-7.
    let text = format!(
        "seed = 1\nsamples = 1\n\
         [sim]\ndt = 0.01\nduration = 8.0\n\
         [ship]\ndisplacement = 69178.0\ngm = 1.96\nroll_period = 25.0\ndamping_zeta = 0.0\n\
         gz = {{ angle_deg = [0, 5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 75], \
         gz_m = [0.000, 0.175, 0.372, 0.616, 0.935, 1.364, 1.909, 2.423, 2.555, 2.387, 2.026, 1.534, 0.952, 0.308, -0.377, -1.086] }}\n\
         [plant]\n[wind]\nlever = 0.5\n\
         [wave]\namplitude = 0.0\nomega = 1.0\n\
         [controller]\nlaw = \"off\"\n{ACTUATOR}"
    );
    let s = study(&text);
    let scales = s.sim().hull.ship.expect("a ship");
    // DESIGN's φv of the PCHIP table: 67.278729931° (scipy PPoly.roots, 2.2e-16 rad).
    assert!(
        (scales.angle_unit_deg - 67.278729931).abs() < 1e-8,
        "{}",
        scales.angle_unit_deg
    );
    let tr = trajectory(&text, 1);
    let peak = tr.alpha.iter().fold(f64::NEG_INFINITY, |m, &a| m.max(a));
    let want = 0.600908645816;
    assert!(
        peak <= want + 1e-7 && peak >= want - 7.8e-6 - 1e-7,
        "peak {peak} vs α_dyn {want}"
    );
}

#[test]
fn linear_and_quadratic_damping_decay_along_the_equivalent_linear_envelope() {
    // α'' + β1 α' + β2 |α'| α' + α = 0, β1 = 0.02, β2 = 0.15, α(0) = 0.4: averaging gives
    // dA/dt = −(β1/2) A − (4 β2/(3π)) A², whose solution is
    // A(t) = A0 e^{−β1 t/2} / (1 + (8 β2 A0/(3π β1)) (1 − e^{−β1 t/2})). At the peaks
    // (α' = 0) the first-order ripple vanishes and the second-order average is zero, so
    // the peaks follow A within a bounded O(ε²) term: rel ≤ C (β2 A0)² with C ≤ 2.8e-3
    // over every case measured (DOP853 at rtol 1e-13); we allow C = 0.01, that is
    // 3.6e-5 (+1e-9 for RK4 at dt = 0.01 and the cubic Hermite peak, O(dt⁴)).
    let text = format!(
        "seed = 1\nsamples = 1\n\
         [sim]\ndt = 0.01\nduration = 80.0\ncapsize_threshold = 10.0\ncapsize_threshold_negative = -10.0\n\
         [plant]\nbeta = 0.02\nbeta2 = 0.15\nrestoring = \"linear\"\n\
         [wave]\namplitude = 0.0\nomega = 1.0\n\
         [initial]\nalpha = 0.4\n\
         [controller]\nlaw = \"off\"\n{ACTUATOR}"
    );
    let tr = trajectory(&text, 1);
    let (b1, b2, a0) = (0.02, 0.15, 0.4);
    let envelope = |t: f64| {
        let e = (-b1 * t / 2.0).exp();
        a0 * e / (1.0 + 8.0 * b2 * a0 / (3.0 * std::f64::consts::PI * b1) * (1.0 - e))
    };
    let tol = 0.01 * (b2 * a0) * (b2 * a0) + 1e-9;
    let mut peaks = 0;
    for k in 0..tr.t.len() - 1 {
        let (r0, r1) = (tr.rate[k], tr.rate[k + 1]);
        if r0 == 0.0 || r0.signum() == r1.signum() {
            continue;
        }
        // The cubic Hermite of (α, α') on [t_k, t_k+1]: its slope is the Hermite
        // derivative, bisected to its zero.
        let (t0, h) = (tr.t[k], tr.t[k + 1] - tr.t[k]);
        let (y0, y1) = (tr.alpha[k], tr.alpha[k + 1]);
        let at = |s: f64| {
            let (s2, s3) = (s * s, s * s * s);
            let (h00, h10, h01, h11) = (
                2.0 * s3 - 3.0 * s2 + 1.0,
                s3 - 2.0 * s2 + s,
                -2.0 * s3 + 3.0 * s2,
                s3 - s2,
            );
            h00 * y0 + h10 * h * r0 + h01 * y1 + h11 * h * r1
        };
        let slope = |s: f64| {
            let s2 = s * s;
            ((6.0 * s2 - 6.0 * s) * y0
                + (3.0 * s2 - 4.0 * s + 1.0) * h * r0
                + (-6.0 * s2 + 6.0 * s) * y1
                + (3.0 * s2 - 2.0 * s) * h * r1)
                / h
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if slope(mid).signum() == slope(lo).signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        let (tp, ap) = (t0 + s * h, at(s).abs());
        let rel = (ap - envelope(tp)).abs() / envelope(tp);
        assert!(
            rel <= tol,
            "peak {peaks} at t = {tp}: |α| = {ap}, envelope {}, rel {rel}",
            envelope(tp)
        );
        peaks += 1;
    }
    // One peak per half period π over 80 time units.
    assert!(peaks >= 24, "{peaks} peaks");
}

/// The monodromy matrix Φ(T) of α'' + β α' + (1 + h cos(Ωe τ)) α = 0 over one period
/// T = 2π/Ωe, by the kernel (linear preset, no controller, RK4 at T/2000): its columns
/// are the states at T from (1, 0) and (0, 1).
fn mathieu_monodromy(beta: f64, h: f64, omega_e: f64) -> [[f64; 2]; 2] {
    let period = std::f64::consts::TAU / omega_e;
    let dt = period / 2000.0;
    let column = |alpha0: f64, rate0: f64| {
        let text = format!(
            "seed = 1\nsamples = 1\n\
             [sim]\ndt = {dt:?}\nduration = {:?}\ncapsize_threshold = 10.0\ncapsize_threshold_negative = -10.0\n\
             [plant]\nbeta = {beta:?}\nrestoring = \"linear\"\n\
             [parametric]\ngm_amplitude_ratio = {h:?}\nencounter_omega = {omega_e:?}\n\
             [wave]\namplitude = 0.0\nomega = 1.0\n\
             [initial]\nalpha = {alpha0:?}\nrate = {rate0:?}\n\
             [controller]\nlaw = \"off\"\n{ACTUATOR}",
            2000.0 * dt
        );
        let tr = trajectory(&text, 2000);
        let last = tr.t.len() - 1;
        assert!(
            (tr.t[last] - period).abs() < 1e-9 * period,
            "{}",
            tr.t[last]
        );
        [tr.alpha[last], tr.rate[last]]
    };
    let (a, b) = (column(1.0, 0.0), column(0.0, 1.0));
    [[a[0], b[0]], [a[1], b[1]]]
}

/// The largest modulus of the Floquet multipliers, the roots of μ² − tr Φ μ + det Φ = 0.
fn largest_multiplier(phi: [[f64; 2]; 2]) -> f64 {
    let tr = phi[0][0] + phi[1][1];
    let det = phi[0][0] * phi[1][1] - phi[0][1] * phi[1][0];
    let disc = tr * tr - 4.0 * det;
    if disc >= 0.0 {
        (tr.abs() + disc.sqrt()) / 2.0
    } else {
        det.sqrt()
    }
}

#[test]
fn the_linear_parametric_ship_loses_stability_on_the_ince_strutt_first_tongue() {
    // The damped Mathieu equation α'' + β α' + (1 + h cos(Ωe τ)) α = 0 is unstable iff
    // |tr Φ(T)| > 1 + e^{−βT} (Liouville: det Φ = e^{−βT}). h_crit(Ωe), the first
    // tongue's boundary for β = 0.05, from an independent DOP853 monodromy at rtol 1e-13
    // and brentq at xtol 1e-15 (fixed-step RK4 at 4096 steps per period agrees to all 10
    // digits). Just inside and outside it, at (1 ∓ 10⁻³) h_crit, max|μ| is 1 ∓ δ with
    // δ = 7.9e-5 at Ωe = 2 and 3.8e-4, 4.1e-4 at Ωe = 2.1, 1.9 (an independent RK4 of the
    // same equation); RK4 at T/2000 errs on μ by at most 5.9e-12 (measured against the
    // DOP853 multipliers at five points of the chart), seven orders below δ, so the
    // bracket must hold. det Φ is e^{−βT} to 5e-14 in that RK4; 1e-9 allows for the
    // kernel's other rounding (the modulation's cos by recurrence) with a wide margin.
    let beta = 0.05;
    for (omega_e, h_crit) in [
        (1.90, 0.2199979542),
        (2.00, 0.1000136708),
        (2.10, 0.2277665691),
    ] {
        let period = std::f64::consts::TAU / omega_e;
        for (factor, unstable) in [(0.999, false), (1.001, true)] {
            let phi = mathieu_monodromy(beta, factor * h_crit, omega_e);
            let det = phi[0][0] * phi[1][1] - phi[0][1] * phi[1][0];
            assert!(
                (det - (-beta * period).exp()).abs() < 1e-9,
                "Ωe = {omega_e}: det Φ = {det}, e^(−βT) = {}",
                (-beta * period).exp()
            );
            let mu = largest_multiplier(phi);
            assert_eq!(
                mu > 1.0,
                unstable,
                "Ωe = {omega_e}, h = {factor} h_crit: max|μ| = {mu}"
            );
        }
    }
}

/// The undamped, unforced softening ship α'' + α − α³ = 0 (energy
/// H = α'²/2 + α²/2 − α⁴/4): its heteroclinic orbits join the saddles (±1, 0) at
/// H = 1/4, α0(t) = tanh(t/√2), α0' = sech²(t/√2)/√2.
fn softening_text(dt: f64, duration: f64, extra: &str) -> String {
    format!(
        "seed = 1\nsamples = 1\n\
         [sim]\ndt = {dt:?}\nduration = {duration:?}\n\
         [plant]\nbeta = 0.0\nrestoring = \"softening\"\n\
         [wave]\namplitude = 0.0\nomega = 1.0\n\
         [controller]\nlaw = \"off\"\n{extra}{ACTUATOR}"
    )
}

#[test]
fn the_softening_ship_follows_its_heteroclinic_orbit() {
    // From (0, 1/√2) the exact solution is tanh(t/√2). An independent RK4 of
    // α'' = −α + α³ (pure Python, scripts/literature/softening_prototype.py) errs on
    // it by at most 6.445e-10 at dt = 0.02 and 4.002e-11 at dt = 0.01 over t ≤ 4
    // (ratio 16.1: fourth order), and on H by 3.64e-10 and 2.23e-11. The kernel runs the
    // same scheme on the same equation, so its errors must be those to the rounding of
    // the two codes, which the orbit's growth e^{√2 t} ≤ 290 lifts to about 1e-13:
    // 1 % of the errors at dt = 0.01 is 4e-13, a margin of four. The capsize
    // thresholds are the curve's vanishing angles ±1, which the orbit only approaches.
    let mut errors = Vec::new();
    for (dt, err_alpha, err_h) in [(0.02, 6.445e-10, 3.64e-10), (0.01, 4.002e-11, 2.23e-11)] {
        let text = softening_text(
            dt,
            4.0,
            &format!(
                "[initial]\nalpha = 0.0\nrate = {:?}\n",
                std::f64::consts::FRAC_1_SQRT_2
            ),
        );
        let tr = trajectory(&text, 1);
        assert!((tr.t[tr.t.len() - 1] - 4.0).abs() < 1e-12);
        let (mut e_alpha, mut e_h) = (0.0_f64, 0.0_f64);
        for k in 0..tr.t.len() {
            let (t, a, v) = (tr.t[k], tr.alpha[k], tr.rate[k]);
            e_alpha = e_alpha.max((a - (t * std::f64::consts::FRAC_1_SQRT_2).tanh()).abs());
            e_h = e_h.max((0.5 * v * v + 0.5 * a * a - 0.25 * a.powi(4) - 0.25).abs());
        }
        for (got, want, what) in [(e_alpha, err_alpha, "α"), (e_h, err_h, "H")] {
            assert!(
                (got - want).abs() <= 0.01 * want + 4e-13,
                "dt = {dt}: max error on {what} {got:e}, independent RK4 {want:e}"
            );
        }
        errors.push(e_alpha);
    }
    let ratio = errors[0] / errors[1];
    assert!((14.0..18.0).contains(&ratio), "convergence ratio {ratio}");
}

#[test]
fn the_undamped_softening_basin_is_the_inside_of_its_heteroclinic_loop() {
    // With β = F = 0, H is conserved: a state with H < 1/4 and |α| < 1 never reaches ±1
    // (there H = 1/4 at rest already), and one with H > 1/4 crosses ±1 within one
    // traverse (α'² ≥ 2 (H − 1/4) > 0 on [−1, 1]). So the safe grid points are exactly
    // those with H < 1/4. The grid's nearest point lies 2.5e-5 from H = 1/4; RK4's energy
    // error at dt = 0.01 is 2e-11 (previous test), and the slowest escape, from
    // H − 1/4 = 2.5e-5, takes under one traverse of [−1, 1], 9.45 time units of the 50 run
    // (scripts/literature/softening_prototype.py, which also counts the points).
    let (na, nr) = (77usize, 65usize);
    let (s, cells) = {
        let text = softening_text(
            0.01,
            50.0,
            &format!(
                "[basin]\nalpha = {{ from = -0.95, to = 0.95, steps = {na} }}\n\
                 rate = {{ from = -0.8, to = 0.8, steps = {nr} }}\n"
            ),
        );
        let s = study(&text);
        let cells = crate::support::run_study(&s);
        (s, cells)
    };
    assert_eq!(cells.len(), 1);
    let m = &cells[0].summary;
    assert_eq!(m.n, (na * nr) as u64);
    let (mut inside, mut nearest) = (0u64, f64::INFINITY);
    let (da, dr) = (1.9 / (na - 1) as f64, 1.6 / (nr - 1) as f64);
    for i in 0..na {
        for j in 0..nr {
            let (a, v) = (-0.95 + da * i as f64, -0.8 + dr * j as f64);
            let h = 0.5 * v * v + 0.5 * a * a - 0.25 * a.powi(4);
            nearest = nearest.min((h - 0.25).abs());
            inside += u64::from(h < 0.25);
        }
    }
    assert!(nearest > 2e-5, "a grid point at |H − 1/4| = {nearest}");
    assert_eq!(
        m.n - m.capsized - m.diverged,
        inside,
        "safe points against the points inside the loop (dt = {})",
        s.sim().dt
    );
    assert_eq!(inside, 3021);
    // The loop's area within the window, 2∫(1 − α²)/√2 dα over [−0.95, 0.95] =
    // √2 (1.9 − 2 · 0.95³/3), against the points' cells: a cell misclassified must meet
    // the boundary, whose length (two arcs of v = ±(1 − α²)/√2, under 2 × 2.5) times
    // the cell's diagonal bounds the difference.
    let area = std::f64::consts::SQRT_2 * (1.9 - 2.0 * 0.95_f64.powi(3) / 3.0);
    let counted = inside as f64 * da * dr;
    assert!(
        (counted - area).abs() <= 5.0 * (da * da + dr * dr).sqrt(),
        "{counted} against {area}"
    );
}

/// Melnikov's threshold for a transverse heteroclinic tangle of the softening ship
/// α'' + β α' + α − α³ = F sin Ω t: F_M = 2 β sinh(π Ω/√2) / (3 π Ω).
fn softening_melnikov(beta: f64, omega: f64) -> f64 {
    use std::f64::consts::{PI, SQRT_2};
    2.0 * beta * (PI * omega / SQRT_2).sinh() / (3.0 * PI * omega)
}

#[test]
fn the_softening_melnikov_threshold_matches_its_integrals() {
    // Along α0 = tanh(t/√2), p0 = α0' = sech²(t/√2)/√2 (even in t),
    // M(t0) = −β ∫ p0² dt + F ∫ p0(t) sin(Ω (t + t0)) dt = −β ∫ p0² + F sin(Ω t0) ∫ p0 cos(Ω t),
    // with ∫ p0² = 2√2/3 and ∫ p0 cos(Ω t) = √2 π Ω / sinh(π Ω/√2) (from
    // ∫ sech² s cos(k s) ds = π k / sinh(π k/2)); M changes sign, and the manifolds
    // cross, once F ∫ p0 cos(Ω t) ≥ β ∫ p0². p0 decays like e^{−√2|t|}, within the
    // quadrature's 1e-9 (support::melnikov_integrals).
    let p0 = |t: f64| {
        let s = 1.0 / (t * std::f64::consts::FRAC_1_SQRT_2).cosh();
        s * s * std::f64::consts::FRAC_1_SQRT_2
    };
    for omega in [0.6, 0.85, 1.0, 1.2] {
        let (damp, force) = crate::support::melnikov_integrals(p0, |t| (omega * t).cos());
        assert!(
            (damp - 2.0 * std::f64::consts::SQRT_2 / 3.0).abs() < 1e-9,
            "∫p0² = {damp}"
        );
        let f_m = 0.1 * damp / force;
        assert!(
            (f_m / softening_melnikov(0.1, omega) - 1.0).abs() < 1e-8,
            "Ω = {omega}: {f_m} vs {}",
            softening_melnikov(0.1, omega)
        );
    }
    // The README's figure.
    assert!((softening_melnikov(0.1, 0.85) - 0.080592).abs() < 1e-6);
}

#[test]
fn the_hull_keys_at_their_defaults_leave_the_papers_studies_byte_identical() {
    // Every real-ship key defaults to the paper's plant (14). Naming the defaults
    // explicitly (the escape curve, no quadratic or cubic damping) must change no byte
    // of the tables: the hull's code path reproduces the paper's to the bit, so studies
    // written before these keys existed give the results they gave.
    let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let tmp = tempfile::tempdir().expect("tmp");
    for (name, overrides) in [
        ("paper", &["samples=8"][..]),
        ("resonance", &["samples=4", "sim.duration=20.0"][..]),
        ("controllers", &["samples=4"][..]),
    ] {
        let file = examples.join(format!("{name}.toml"));
        let file = file.to_str().expect("utf-8 path");
        let run = |out: &str, extra: &[&str]| {
            let mut args = vec!["sweep", file, "-o", out, "--quiet", "--samples"];
            for s in overrides.iter().chain(extra) {
                args.extend(["--set", s]);
            }
            let o = crate::support::rollcli(tmp.path(), &args);
            assert!(
                o.status.success(),
                "rollcli {args:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            tmp.path().join(out)
        };
        let plain = run(&format!("{name}-plain"), &[]);
        let named = run(
            &format!("{name}-named"),
            &[
                "plant.restoring=\"escape\"",
                "plant.beta2=0.0",
                "plant.beta3=0.0",
            ],
        );
        for table in [
            "samples.csv",
            "summary.csv",
            "samples.parquet",
            "summary.parquet",
        ] {
            let (a, b) = (plain.join(table), named.join(table));
            let a = std::fs::read(&a).unwrap_or_else(|e| panic!("{}: {e}", a.display()));
            let b = std::fs::read(&b).unwrap_or_else(|e| panic!("{}: {e}", b.display()));
            assert!(a == b, "{name}: {table} differs with the defaults named");
        }
    }
}

#[test]
fn the_softening_basin_erodes_only_after_its_melnikov_threshold() {
    // The symmetric curve's counterpart of tests/literature.rs's escape-equation curve:
    // β = 0.1, Ω = 0.85, F = r F_M with F_M = 0.0806, the safe fraction s of the grid of
    // initial states above after 100 time units. Melnikov's theory says the stable and
    // unstable manifolds of the hilltop orbits do not cross below F_M, so the basin keeps
    // a smooth boundary there; erosion needs F > F_M.
    let f_m = softening_melnikov(0.1, 0.85);
    let ratios = [0.0, 0.5, 0.8, 1.0, 1.3, 1.6, 2.0];
    let amplitudes: Vec<String> = ratios.iter().map(|r| format!("{}", r * f_m)).collect();
    let text = format!(
        "seed = 1\nsamples = 1\n\
         [sim]\ndt = 0.02\nduration = 100.0\n\
         [plant]\nbeta = 0.1\nrestoring = \"softening\"\n\
         [wave]\namplitude = [{}]\nomega = 0.85\n\
         [controller]\nlaw = \"off\"\n\
         [basin]\nalpha = {{ from = -0.95, to = 0.95, steps = 77 }}\n\
         rate = {{ from = -0.8, to = 0.8, steps = 65 }}\n{ACTUATOR}",
        amplitudes.join(", ")
    );
    let s = study(&text);
    let cells = crate::support::run_study(&s);
    let fraction: Vec<f64> = cells
        .iter()
        .map(|c| {
            let m = &c.summary;
            (m.n - m.capsized - m.diverged) as f64 / m.n as f64
        })
        .collect();
    let at = |r: f64| fraction[ratios.iter().position(|&x| x == r).unwrap_or(0)];
    // Measured (this grid, wave phase 0; in brackets the range over phases 0, 1, …, 5):
    // s = 0.727, 0.721 [0.721, 0.725], 0.713 [0.713, 0.722], 0.703 [0.703, 0.722],
    // 0.652 [0.652, 0.670], 0.321 [0.308, 0.321], 0.141 [0.135, 0.143].
    // 1. With β > 0 and F = 0, H decreases along every path, so the grid points inside
    //    the heteroclinic loop (3021 of 5005, previous test) are safe: a rigorous floor.
    assert!(
        at(0.0) >= 3021.0 / 5005.0 && at(0.0) < 1.0,
        "s(0) = {}",
        at(0.0)
    );
    // 2. Flat below F_M: the smooth basin boundary moves by O(F) only (at most 0.014 over
    //    the phases; allowed 0.03), and little at F_M itself (at least 0.967 s(0)).
    for r in [0.5, 0.8] {
        assert!(at(0.0) - at(r) <= 0.03, "s({r}) = {}", at(r));
    }
    assert!(at(1.0) >= 0.95 * at(0.0), "s(1) = {}", at(1.0));
    // 3. Eroded once the tangle has set in (at most 0.44 and 0.20 of s(0) over phases).
    assert!(at(1.6) <= 0.6 * at(0.0), "s(1.6) = {}", at(1.6));
    assert!(at(2.0) <= 0.3 * at(0.0), "s(2) = {}", at(2.0));
    // 4. A cliff, not a trend: the drop from 1.3 F_M to 1.6 F_M dwarfs the one below
    //    F_M/2 (by a factor of at least 59 over the phases; allowed 10).
    assert!(
        at(1.3) - at(1.6) >= 10.0 * (at(0.0) - at(0.5)),
        "{fraction:?}"
    );
}
