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
        assert!((tr.t[last] - period).abs() < 1e-9 * period, "{}", tr.t[last]);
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
