//! The metric oracles: settling, saturation, effort and the actuator's response on hand-computable runs.

use super::*;

// ----------------------------------------------------------------------------------------
// Settling-time oracle shared by tests 7, 9 and 11.
// ----------------------------------------------------------------------------------------

/// Where the closed form |α| last enters the band b, (i) as the chord of its values at the
/// sample points n h (what the metric computes), (ii) exactly, by bisection.
#[derive(Debug)]
struct Entry {
    /// Chord crossing between the last sample outside and the next one (0 if never out).
    chord: f64,
    /// The true crossing time in that step.
    exact: f64,
    /// (|α_n| − |α_{n+1}|) / h on that step.
    slope: f64,
    /// Chord interpolation bound (h²/8) max|α''| / min|α'| on that step.
    interp: f64,
}

fn last_entry(osc: &Oscillator, b: f64, h: f64, steps: u64) -> Entry {
    let abs_at = |n: u64| osc.d(0, n as f64 * h).abs();
    assert!(
        abs_at(steps) <= b,
        "the closed form must end inside the band"
    );
    let Some(n) = (0..steps).rev().find(|&n| abs_at(n) > b) else {
        return Entry {
            chord: 0.0,
            exact: 0.0,
            slope: f64::INFINITY,
            interp: 0.0,
        };
    };
    // Guard against a test set-up whose samples sit on the band edge (then the side a
    // sample falls on is decided by round-off, not by the metric).
    for m in n.saturating_sub(2)..=(n + 2).min(steps) {
        assert!(
            (abs_at(m) - b).abs() > 1e-9,
            "sample {m} is on the band edge"
        );
    }
    let (p, q) = (abs_at(n), abs_at(n + 1));
    let chord = (n as f64 + (p - b) / (p - q)) * h;
    let (mut lo, mut hi) = (n as f64 * h, (n + 1) as f64 * h);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if osc.d(0, mid).abs() > b {
            lo = mid
        } else {
            hi = mid
        }
    }
    let (mut acc, mut vel): (f64, f64) = (0.0, f64::INFINITY);
    for i in 0..=20 {
        let t = (n as f64 + i as f64 / 20.0) * h;
        acc = acc.max(osc.d(2, t).abs());
        vel = vel.min(osc.d(1, t).abs());
    }
    Entry {
        chord,
        exact: 0.5 * (lo + hi),
        slope: (p - q) / h,
        interp: h * h / 8.0 * acc / vel,
    }
}

/// Bound on the kernel's |α| error up to the end of a closed-loop run: RK4's leading term
/// (with the 1.1 of test 1) plus round-off with the cancelled wave of amplitude `f`.
fn alpha_error_bound(osc: &Oscillator, h: f64, steps: u64, f: f64) -> f64 {
    let lead = (0..=steps)
        .map(|n| osc.rk4_error(0, n as f64 * h, h).abs())
        .fold(0.0, f64::max);
    1.1 * lead + roundoff(steps, 1.0 + f)
}

/// Checks a kernel settling time against the closed form; returns (error, tolerance).
///
/// The metric is t = (n + (p − b)/(p − q)) h with p, q the numerical |α| at the step's
/// ends; ∂t/∂p and ∂t/∂q sum in magnitude to h/(p − q) = 1/slope, so state errors ≤ E move
/// it by ≤ E/slope from the chord of the exact samples (×1.1 for the slope's own change).
/// The chord's root is within the interpolation bound (h²/8) max|α''|/min|α'| of the exact
/// root (checked too: that is our derivation's claim, not the kernel's).
pub(crate) fn check_settling(
    got: Option<f64>,
    osc: &Oscillator,
    b: f64,
    h: f64,
    steps: u64,
    f: f64,
) -> (f64, f64) {
    let e = last_entry(osc, b, h, steps);
    let got = got.expect("settled");
    assert!(
        (e.chord - e.exact).abs() <= e.interp + 4.0 * EPS * e.exact,
        "oracle: chord {} vs exact {} beyond {}",
        e.chord,
        e.exact,
        e.interp
    );
    let state = alpha_error_bound(osc, h, steps, f);
    let tol_chord = 1.1 * state / e.slope + 4.0 * EPS * e.chord;
    assert!(
        (got - e.chord).abs() <= tol_chord,
        "settling {got} vs chord {} (tol {tol_chord}) {e:?}",
        e.chord
    );
    let err = (got - e.exact).abs();
    let tol = e.interp + tol_chord;
    assert!(
        err <= tol,
        "settling {got} vs exact {} (tol {tol}) {e:?}",
        e.exact
    );
    (err, tol)
}

// ----------------------------------------------------------------------------------------
// Test 7: metrics on hand-computable trajectories.
// ----------------------------------------------------------------------------------------

#[test]
fn settling_time_of_a_closed_loop_decay_is_the_last_band_entry_of_the_closed_form() {
    let (dt, duration) = (0.01, 10.0);
    let sim = settings(dt, duration); // band Absolute(0.01)
    let zero = wave(0.0, 1.0, 0.0, 0.0);
    // Over-damped (roots −0.76, −5.24) from rest: |α| decreases monotonically through the
    // band once. From (0.005, 0.05): starts inside, leaves (peak ≈ 0.013), re-enters.
    for &init in &[(0.3, 0.0), (0.005, 0.05), (-0.25, 0.4)] {
        let p = sample(0.5, (5.5, 3.0), zero, ideal(), init);
        let m = support::simulate::<f64>(&sim, &[p])[0];
        assert!(m.settled && !m.capsized, "{m:?}");
        let osc = Oscillator::of(&p);
        let (err, tol) = check_settling(m.settling_time, &osc, 0.01, dt, sim.run_steps(), 0.0);
        eprintln!(
            "settling {init:?}: {:?}, err {err:.3e} ≤ {tol:.3e}",
            m.settling_time
        );
        assert!(m.settling_time.unwrap() > 0.0);
    }
}

#[test]
fn a_run_that_starts_inside_the_band_and_stays_has_settling_time_zero() {
    let sim = settings(0.01, 10.0);
    // Over-damped from rest at α = 0.005 < 0.01: |α| only decreases.
    let p = sample(
        0.5,
        (5.5, 3.0),
        wave(0.3, 12.0, 0.0, 0.0),
        ideal(),
        (0.005, 0.0),
    );
    let (m, tr) = support::record(&sim, &p, 1);
    assert!(tr.alpha.iter().all(|a| a.abs() <= 0.01));
    assert!(m.settled);
    assert_eq!(m.settling_time, Some(0.0));
}

#[test]
fn a_run_still_outside_the_band_at_the_end_is_not_settled() {
    let sim = settings(0.01, 10.0);
    // Light damping ζ = 0.05 (c = 0.2, ωn = 2): |α(10)| ≈ 0.3 e^{−1} |cos …| — checked on
    // the closed form to be far outside the band, then on the kernel.
    let p = sample(
        0.1,
        (0.1, 3.0),
        wave(0.5, 15.0, 0.0, 0.0),
        ideal(),
        (0.3, 0.0),
    );
    let osc = Oscillator::of(&p);
    assert!(osc.d(0, 10.0).abs() > 0.05);
    let m = support::simulate::<f64>(&sim, &[p])[0];
    assert!(!m.settled && !m.capsized);
    assert_eq!(m.settling_time, None);
    // Uncontrolled, undamped orbit (H = 1/12) at a point where α is far from 0.
    let q = sample(
        0.0,
        (0.0, 0.0),
        wave(0.0, 1.0, 0.0, 0.0),
        no_torque(),
        (0.5, 0.0),
    );
    let (m, tr) = support::record(&sim, &q, 1);
    assert!(
        tr.alpha.iter().any(|a| a.abs() <= 0.01),
        "it passes through the band"
    );
    assert!(m.final_alpha.abs() > 0.01);
    assert!(!m.settled);
    assert_eq!(m.settling_time, None);
}

/// Constant demand: the estimate is a constant moment 10 (Ω̂ = 0, φ̂ = π/2: sin = 1
/// exactly), the true wave is 0, so u_cmd ≈ −10 − O(|α|) < −u_max at every stage and the
/// delivered torque is exactly −u_max throughout.
fn constant_demand(omega_max: f64) -> SampleParams {
    let mut p = sample(
        0.5,
        (2.0, 3.0),
        wave(0.0, 1.0, 0.0, 0.0),
        UnbalancedMassActuator::paper(omega_max),
        (0.0, 0.0),
    );
    p.estimate = wave(10.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0);
    p
}

#[test]
fn constant_saturated_demand_gives_full_saturation_and_effort_u_max_squared_times_t() {
    let (dt, duration) = (0.01, 10.0);
    let sim = settings(dt, duration);
    let p = constant_demand(0.01);
    let u_max = p.actuator.max_torque();
    let (m, tr) = support::record(&sim, &p, 1);
    // The trajectory confirms the premise: u ≡ −u_max, sign −1, ω ≡ ω_max, always saturated.
    assert!(tr.u.iter().all(|&u| u == -u_max));
    assert!(tr.u_cmd.iter().all(|&c| c < -u_max));
    assert!(tr.saturated.iter().all(|&s| s));
    assert!(tr.sign_a.iter().all(|&s| s == -1.0));
    assert!(tr.omega.iter().all(|&w| w == 0.01));
    assert!(!m.capsized);
    assert_eq!(m.saturated_fraction, 1.0);
    assert_eq!(m.saturation_episodes, 1);
    assert!(m.peak_omega <= 0.01, "{}", m.peak_omega);
    // ∫u² dt: each step adds fl(fl(6u²) · fl(h/6)): u² (1 rounding), the 4-term sum (3),
    // h/6 (1), the product (1) ⇒ ≤ 6 u_r = 3ε relative; naive summation of N such terms
    // adds ≤ (N − 1) u_r; the reference u_max · u_max · (N h) has 3 roundings (1.5ε):
    // |effort − u_max² T| ≤ (N/2 + 5) ε u_max² T.
    let n = sim.run_steps();
    let expect = u_max * u_max * (n as f64 * dt);
    let tol = (n as f64 / 2.0 + 5.0) * EPS * expect;
    eprintln!(
        "effort {} vs {expect}: |Δ| {:.3e} ≤ {tol:.3e}",
        m.control_effort,
        (m.control_effort - expect).abs()
    );
    assert!((m.control_effort - expect).abs() <= tol);

    // Zero saturation: the paper's case with ω_max = 10.
    let q = SampleParams::paper_case(1.0, 15.0, 1.0);
    let (m, tr) = support::record(&sim, &q, 1);
    assert_eq!(m.saturated_fraction, 0.0);
    assert_eq!(m.saturation_episodes, 0);
    let peak_u = tr.u.iter().fold(0.0f64, |a, u| a.max(u.abs()));
    assert!(m.peak_omega <= q.actuator.omega_max);
    assert_eq!(m.peak_omega, q.actuator.omega_for(peak_u));
}

#[test]
fn saturation_episodes_and_fraction_match_a_count_on_the_trajectory() {
    // A sinusoidal demand (estimate F̂ = 1, Ω̂ = 3; true wave 0) against u_max = 0.5:
    // saturated while |sin 3t + α²| > 0.5, i.e. in about 2 episodes per period 2π/3.
    let sim = settings(0.01, 10.0);
    let w_max = (0.5f64 / 90.0).sqrt();
    let mut p = sample(
        0.5,
        (0.0, 0.0),
        wave(0.0, 1.0, 0.0, 0.0),
        UnbalancedMassActuator::paper(w_max),
        (0.0, 0.0),
    );
    p.estimate = wave(1.0, 3.0, 0.0, 0.0);
    let (m, tr) = support::record(&sim, &p, 1);
    assert!(!m.capsized);
    // The steps' starts: every point but the last, which is the end of the run.
    let starts = &tr.saturated[..tr.len() - 1];
    assert_eq!(starts.len() as u64, sim.run_steps());
    let count = starts.iter().filter(|&&s| s).count();
    let episodes = starts
        .iter()
        .zip(std::iter::once(&false).chain(starts.iter()))
        .filter(|&(&now, &before)| now && !before)
        .count();
    eprintln!("episodes {episodes}, saturated steps {count}");
    assert!(episodes >= 8, "set-up: {episodes}");
    assert_eq!(m.saturation_episodes as usize, episodes);
    assert_eq!(m.saturated_fraction, count as f64 / sim.run_steps() as f64);
    assert!(tr.omega.iter().all(|&w| w <= w_max));
    assert!(m.peak_omega <= w_max, "{} > {w_max}", m.peak_omega);
}

#[test]
fn peak_omega_never_exceeds_omega_max_when_saturated() {
    // Regression (bug in commit b9cb735, simulate.rs:341, fixed in the working tree):
    // peak_omega was ω(u_max) = √(u_max / k) unclamped. For ω_max = 11.78045615739305,
    // u_max = (90 ω_max) ω_max rounds up and √(u_max / 90) = 11.780456157393052 > ω_max
    // (1 ulp); about 3 % of ω_max values do that.
    let sim = settings(0.01, 1.0);
    let mut p = constant_demand(11.78045615739305);
    let a = p.actuator;
    assert!(
        a.omega_for(a.max_torque()) > a.omega_max,
        "premise: the 1-ulp case"
    );
    // The demand must exceed u_max ≈ 12490: raise the constant estimate.
    p.estimate.amplitude = 1e5;
    let (m, tr) = support::record(&sim, &p, 1);
    assert!(tr.saturated.iter().all(|&s| s));
    assert!(
        m.peak_omega <= p.actuator.omega_max,
        "peak_omega {} > omega_max {}",
        m.peak_omega,
        p.actuator.omega_max
    );
}

// ----------------------------------------------------------------------------------------
// Test 8: the actuator's response over many commands and geometries.
// ----------------------------------------------------------------------------------------

#[test]
fn actuator_reproduces_the_command_below_saturation_and_clamps_above() {
    // Derivation: q = |u|/k, ω = √q, T = (k ω) ω: four correctly rounded operations on the
    // way (sqrt's error counts twice in ω²), and k = 2 m |A| B / scale cancels exactly, so
    // |T − u| ≤ ((1 + u_r)⁵ − 1)|u| ≈ 5 u_r |u| = 2.5 ε |u| (the 4 ulp of the brief at most).
    let tol = |u: f64| 2.5 * EPS * u.abs() * (1.0 + 8.0 * EPS);
    let geometries = [
        UnbalancedMassActuator::paper(1.0),
        UnbalancedMassActuator {
            mass: 0.37,
            arm: 12.5,
            eccentricity: 0.061,
            omega_max: 1.0,
            torque_scale: 1.0e6,
        },
        UnbalancedMassActuator {
            mass: 3.0e4,
            arm: 0.9,
            eccentricity: 2.2,
            omega_max: 1.0,
            torque_scale: 1.0e-3,
        },
    ];
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut checked = 0;
    for g in geometries {
        for &omega_max in &[1e-100, 1e-3, 0.15, 1.0, 10.0, 31.4, 1e100] {
            let a = UnbalancedMassActuator { omega_max, ..g };
            let u_max = a.max_torque();
            assert!(u_max.is_finite() && u_max > 1e-290);
            // Below saturation: fractions of u_max over 30 decades, the edge, and zero.
            let mut below: Vec<f64> = (0..200)
                .map(|_| u_max * uniform() * 10f64.powf(-30.0 * uniform()))
                .collect();
            below.extend([u_max, u_max * (1.0 - EPS), u_max * 0.5, 0.0]);
            for &mag in &below {
                for u in [mag, -mag] {
                    let r = a.respond(u);
                    assert!((r.torque - u).abs() <= tol(u), "{a:?} u = {u}: {r:?}");
                    assert!(!r.saturated, "{a:?} u = {u}: {r:?}");
                    assert!(r.omega <= omega_max);
                    assert_eq!(r.sign_a, if u >= 0.0 { 1.0 } else { -1.0 });
                    assert_eq!(saturate(u, u_max), u);
                    checked += 1;
                }
            }
            // Above: clamped to ±u_max (the ω = ω_max path is the same expression as
            // max_torque, so exact; just above u_max ω(u) may round below ω_max: 2.5 ε).
            let above: Vec<f64> = (0..50)
                .map(|_| u_max * (1.0 + 10f64.powf(-15.0 + 20.0 * uniform())))
                .chain([u_max * (1.0 + EPS), f64::MAX, f64::INFINITY])
                .collect();
            for &mag in &above {
                for u in [mag, -mag] {
                    let r = a.respond(u);
                    let clamp = u.signum() * u_max;
                    assert!(r.saturated, "{a:?} u = {u}: {r:?}");
                    assert!(
                        (r.torque - clamp).abs() <= tol(u_max),
                        "{a:?} u = {u}: {r:?}"
                    );
                    assert!(r.omega <= omega_max);
                    assert_eq!(r.sign_a, u.signum());
                    assert_eq!(saturate(u, u_max), clamp);
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 5000);
}

// ----------------------------------------------------------------------------------------
// Test 9: the paper's three cases.
// ----------------------------------------------------------------------------------------

#[test]
fn paper_cases_settle_at_the_closed_form_settling_time() {
    let (dt, duration) = (1e-3, 20.0);
    let sim = settings(dt, duration);
    let mut sampled = sim.clone();
    sampled.control = ControlMode::Sampled { period: 0.01 };
    sampled.validate().unwrap();
    for &(beta, omega) in &[(0.5, 20.0), (1.0, 15.0), (1.5, 10.0)] {
        let mut times = Vec::new();
        let mut tols = Vec::new();
        for &f in &[1.0, 2.0] {
            let p = SampleParams::paper_case(beta, omega, f);
            let m = support::simulate::<F64x4>(&sim, &[p])[0];
            assert!(m.settled && !m.capsized && !m.diverged, "{m:?}");
            assert_eq!(m.saturated_fraction, 0.0);
            // Unsaturated + exact estimate ⇒ closed loop (16): the settling time is the
            // closed form's (within the derived interpolation + RK4 + round-off bound).
            let osc = Oscillator::of(&p);
            let (err, tol) = check_settling(m.settling_time, &osc, 0.01, dt, sim.run_steps(), f);
            let ts = m.settling_time.unwrap();
            eprintln!("paper β={beta} Ω={omega} F={f}: t_s = {ts}, err {err:.3e} ≤ {tol:.3e}");
            times.push(ts);
            tols.push(tol);

            // Zero-order hold of the law over Tc = 0.01 (10 steps): between two holds the
            // plant (14) runs under a constant torque, so the Taylor reference under the
            // same held law is the exact sampled-data solution (the hold's residual moment
            // F (sin Ω t − sin Ω t_k) is of order F Ω Tc: the loop no longer follows (16)).
            let ms = support::simulate::<F64x4>(&sampled, &[p])[0];
            assert!(ms.settled && !ms.capsized, "sampled: {ms:?}");
            let tss = ms.settling_time.unwrap();
            let (serr, stol) = check_sampled_settling(tss, (beta, omega, f), &p, dt, duration);
            eprintln!(
                "  sampled Tc = 0.01: t_s = {tss} (shift {:.3e}), err {serr:.3e} ≤ {stol:.3e}",
                tss - ts
            );
        }
        // The closed loop (16) does not depend on F at all: the same time, within the two
        // tolerances (each bounds its run's distance from the one closed-form time).
        assert!(
            (times[0] - times[1]).abs() <= tols[0] + tols[1],
            "{times:?}"
        );
    }
}

/// A sampled paper case against the Taylor reference under the same held law; returns
/// (error, tolerance) of the kernel's settling time `got`.
///
/// The metric is the chord of |α| at the sample points n h. The reference's chord is
/// within the interpolation bound (h²/8) max|α''| / min|α'| of its exact entry. The
/// kernel's states are off the reference's by RK4's error, predicted by RK4 written here
/// under the same held law (its distance from the reference at the entry step, E). The
/// kernel then differs from that RK4 only by its rotated wave, ≤ δm = [`moment_error`]
/// in each stage's α'' and in the held command, carried through the stable closed loop
/// (|δx| ≤ 2 δm T: the loop's impulse response integrates to ≤ 1/(σ ω_d) ≤ 2 for these
/// gains), and by rounding, ≤ N ε (1 + F) as in [`roundoff`]. The chord moves by ≤ 1.1
/// (E + those) / slope.
fn check_sampled_settling(
    got: f64,
    (beta, omega, f): (f64, f64, f64),
    p: &SampleParams,
    h: f64,
    duration: f64,
) -> (f64, f64) {
    let (k1, k2, b) = (p.gains.k1, p.gains.k2, 0.01);
    let law = move |t: f64, a: f64, r: f64| -(f * (omega * t).sin()) - k1 * r - a * a - k2 * a;
    let rhs = Rhs::escape(beta, f, omega, 0.0);
    let x0 = (p.initial.alpha, p.initial.rate);
    let reference = Reference::solve_sampled(rhs, x0, duration, 0.01, &law);
    let steps = (duration / h).round() as u64;
    let rk = reference::rk4_held(&rhs, x0, h, steps, 10, &law);
    let abs_at = |n: u64| reference.state(n as f64 * h).0.abs();
    assert!(abs_at(steps) <= b, "the reference must end inside the band");
    let n = (0..steps)
        .rev()
        .find(|&n| abs_at(n) > b)
        .expect("it starts outside");
    let (pn, qn) = (abs_at(n), abs_at(n + 1));
    let slope = (pn - qn) / h;
    let e = (rk[n as usize].0 - reference.state(n as f64 * h).0)
        .abs()
        .max((rk[n as usize + 1].0 - reference.state((n + 1) as f64 * h).0).abs());
    let rotor = 2.0 * reference::moment_error(&rhs, duration) * duration;
    let state = e + rotor + roundoff(steps, 1.0 + f);
    // The entry step is the same for the kernel: no sample near it is within the state
    // error of the band's edge.
    for m in n.saturating_sub(2)..=(n + 2).min(steps) {
        assert!(
            (abs_at(m) - b).abs() > 2.0 * state,
            "sample {m} is on the band edge"
        );
    }
    let (mut lo, mut hi) = (n as f64 * h, (n + 1) as f64 * h);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if reference.state(mid).0.abs() > b {
            lo = mid
        } else {
            hi = mid
        }
    }
    let exact = 0.5 * (lo + hi);
    let (mut acc, mut vel): (f64, f64) = (0.0, f64::INFINITY);
    for i in 0..=20 {
        let t = (n as f64 + i as f64 / 20.0) * h;
        acc = acc.max(reference.accel(t).abs());
        vel = vel.min(reference.state(t).1.abs());
    }
    let interp = h * h / 8.0 * acc / vel;
    let chord = (n as f64 + (pn - b) / (pn - qn)) * h;
    assert!(
        (chord - exact).abs() <= interp + 4.0 * EPS * exact,
        "reference: chord {chord} vs exact {exact} beyond {interp}"
    );
    let tol = interp + 1.1 * state / slope + 4.0 * EPS * exact;
    let err = (got - exact).abs();
    assert!(
        err <= tol,
        "sampled settling {got} vs reference {exact} (tol {tol:e})"
    );
    (err, tol)
}

// ----------------------------------------------------------------------------------------
// Test 10: scalar and SIMD lanes, batch and recorded runs agree exactly.
// ----------------------------------------------------------------------------------------

#[test]
fn scalar_simd_and_recorded_metrics_are_identical() {
    let sim = settings(1e-3, 20.0);
    let mut blind = SampleParams::paper_case(0.5, 12.0, 0.8);
    blind.estimate = wave(0.64, 12.2, 0.05, 0.0);
    let mut ramped = SampleParams::paper_case(1.0, 15.0, 2.0);
    ramped.wave = wave(2.0, 15.0, 0.4, 1.0);
    ramped.estimate = ramped.wave;
    let mut multi = sample(
        0.5,
        (0.0, 0.0),
        wave(0.0, 1.0, 0.0, 0.0),
        UnbalancedMassActuator::paper((0.5f64 / 90.0).sqrt()),
        (0.0, 0.0),
    );
    multi.estimate = wave(1.0, 3.0, 0.0, 0.0);
    let params = vec![
        SampleParams::paper_case(0.5, 20.0, 1.0),
        ramped,
        sample(
            0.1,
            (2.0, 3.0),
            wave(0.5, 0.8, 0.0, 0.0),
            no_torque(),
            (0.0, 0.0),
        ),
        constant_demand(0.01),
        multi,
        blind,
        sample(
            -0.5,
            (2.0, 3.0),
            wave(1.0, 15.0, 0.0, 0.0),
            ideal(),
            (0.3, 0.0),
        ),
        sample(
            0.5,
            (2.0, 3.0),
            wave(1e200, 15.0, 0.0, 0.0),
            ideal(),
            (0.3, 0.0),
        ),
        sample(
            0.3,
            (1.0, 0.5),
            wave(0.2, 0.9, 1.0, 0.0),
            ideal(),
            (-0.4, 0.7),
        ),
    ];
    let scalar = support::simulate::<f64>(&sim, &params);
    let simd = support::simulate::<F64x4>(&sim, &params); // 4 + 4 + 1 (tail padded)
    assert_eq!(scalar.len(), 9);
    assert_eq!(simd.len(), 9);
    assert!(scalar[2].capsized, "sample 2 capsizes: {:?}", scalar[2]);
    assert_eq!(scalar[3].saturated_fraction, 1.0);
    assert!(scalar[4].saturation_episodes > 1);
    for i in 0..params.len() {
        assert_eq!(scalar[i], simd[i], "sample {i}");
        let (rec, _) = support::record(&sim, &params[i], 7);
        assert_eq!(rec, scalar[i], "recorded sample {i}");
    }
    // A sample's result does not depend on its batch neighbours: reversed order.
    let rev: Vec<SampleParams> = params.iter().rev().copied().collect();
    let simd_rev = support::simulate::<F64x4>(&sim, &rev);
    for (i, m) in simd_rev.iter().rev().enumerate() {
        assert_eq!(*m, scalar[i], "reversed sample {i}");
    }
}

// ----------------------------------------------------------------------------------------
// Test 11: relative settling band.
// ----------------------------------------------------------------------------------------

#[test]
fn relative_settling_band_scales_with_the_initial_deviation() {
    let (dt, duration) = (0.01, 15.0);
    let mut sim = settings(dt, duration);
    sim.settling = SettlingBand::Relative(0.05);
    sim.validate().unwrap();
    let init = (0.3, 0.4);
    let band = sim.settling.for_initial(init.0, init.1);
    // √(0.3² + 0.4²) = 0.5 up to the rounding of 0.3², 0.4², their sum and the root.
    assert!((band - 0.025).abs() <= 4.0 * EPS * 0.025, "{band}");
    // Under-damped (ζ = 0.375): |α| leaves and re-enters the band on overshoots; the metric
    // must give the *last* entry.
    let p = sample(0.5, (1.0, 3.0), wave(0.7, 11.0, 0.2, 0.0), ideal(), init);
    let m = support::simulate::<f64>(&sim, &[p])[0];
    assert!(m.settled, "{m:?}");
    let osc = Oscillator::of(&p);
    let (err, tol) = check_settling(m.settling_time, &osc, band, dt, sim.run_steps(), 0.7);
    eprintln!(
        "relative band {band}: t_s = {:?}, err {err:.3e} ≤ {tol:.3e}",
        m.settling_time
    );
    // The same run with the absolute band 0.025 is the same computation.
    let mut abs = sim;
    abs.settling = SettlingBand::Absolute(band);
    assert_eq!(support::simulate::<f64>(&abs, &[p])[0], m);
    // …and a different one with the absolute band 0.01 settles later.
    let later = support::simulate::<f64>(&settings(dt, duration), &[p])[0];
    assert!(later.settling_time.unwrap() > m.settling_time.unwrap());
}

// ----------------------------------------------------------------------------------------
// Extra: peak and RMS of α are those of the sample points; stops keep finite metrics.
// ----------------------------------------------------------------------------------------

#[test]
fn peak_and_rms_of_alpha_are_those_of_the_recorded_points_with_the_end_point() {
    // Recorded at every step, the trajectory holds every sample point and the run's last
    // point (t = duration, or the crossing (t_c, threshold) of a capsize). Peak: a max,
    // exact (the crossing value for a capsize). RMS: √(∫α² dt / T) by the trapezoid rule
    // on those points, recomputed here as Σ (t_{k+1} − t_k)(α_k² + α_{k+1}²)/2. The kernel
    // sums α² then subtracts the end halves: the two differ by the rounding of sums of
    // N + 2 terms each ≤ max α² (≤ 2 (N + 2) ε T max α²) and of the widths t_{k+1} − t_k
    // (each within 2 ε T of h: ≤ 2 (N + 1) ε T max α² more).
    let sim = settings(1e-3, 20.0);
    let escape = sample(
        0.1,
        (2.0, 3.0),
        wave(0.5, 0.8, 0.0, 0.0),
        no_torque(),
        (0.0, 0.0),
    );
    for p in [SampleParams::paper_case(1.0, 15.0, 2.0), escape] {
        let (m, tr) = support::record(&sim, &p, 1);
        let last = tr.len() - 1;
        assert_eq!(tr.t[last], m.run_time, "the last point ends the run");
        if m.capsized {
            assert_eq!(tr.alpha[last], sim.capsize_threshold);
            assert_eq!(Some(tr.t[last]), m.capsize_time);
        } else {
            assert_eq!(tr.alpha[last], m.final_alpha);
            assert_eq!(tr.t[last], sim.run_steps() as f64 * sim.dt);
        }
        let peak = tr.alpha.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert_eq!(m.peak_abs_alpha, peak);
        let mut integral = 0.0;
        for k in 0..last {
            let (a, b) = (tr.alpha[k], tr.alpha[k + 1]);
            integral += (tr.t[k + 1] - tr.t[k]) * (a * a + b * b) / 2.0;
        }
        let t_end = tr.t[last];
        let rms = (integral / t_end).sqrt();
        let n = last as f64;
        // Of the mean square, then of its root: δ(rms) = δ(ms) / (2 rms), + 2 roundings.
        let tol_ms = 4.0 * (n + 2.0) * EPS * peak * peak;
        let tol = tol_ms / (2.0 * rms) + 2.0 * EPS * rms;
        assert!(
            (m.rms_alpha - rms).abs() <= tol,
            "{} vs {rms} (tol {tol:.3e})",
            m.rms_alpha
        );
    }
}

/// ∫₀ᵀ g(t) dt by 5-point Gauss–Legendre on `panels` equal panels.
fn gauss_legendre(g: impl Fn(f64) -> f64, t_end: f64, panels: usize) -> f64 {
    const X: [f64; 5] = [
        0.0,
        0.538_469_310_105_683_1,
        -0.538_469_310_105_683_1,
        0.906_179_845_938_664,
        -0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
        0.236_926_885_056_189_1,
    ];
    let h = t_end / panels as f64;
    let mut sum = 0.0;
    for p in 0..panels {
        let mid = (p as f64 + 0.5) * h;
        for (x, w) in X.iter().zip(W) {
            sum += w * g(mid + 0.5 * h * x);
        }
    }
    0.5 * h * sum
}

#[test]
fn rms_alpha_of_a_damped_oscillation_is_the_exact_integral_to_the_trapezoid_bound() {
    // The controlled, unsaturated closed loop is the damped oscillator (16) with a closed
    // form α(t). The exact mean square is ∫₀ᵀ α² dt / T (Gauss–Legendre on 4000 panels of
    // the closed form: its error, ~ (T/4000)¹⁰ max|g⁽¹⁰⁾|, is far below every term here).
    // The kernel's trapezoid sum on the RK4 points differs from it by
    //   (i) the trapezoid rule's error (Euler–Maclaurin), for g = α²:
    //       (h²/12) |g'(T) − g'(0)| + (h⁴/720) T max|g⁗|;
    //  (ii) RK4's error δ on each α: |Δ(α²)| ≤ (2 max|α| + δ) δ, integrated over T;
    // (iii) rounding: the sum of N + 1 squares, ≤ 2 (N + 1) ε T max α².
    // A first-order rule (Σ α² / (N + 1), the old metric) is off by ≈ h α(0)² / (2T) in
    // the mean square, more than 10× the bound (asserted).
    let (dt, duration) = (0.01, 10.0);
    let sim = settings(dt, duration);
    let steps = sim.run_steps();
    for &(k1, k2, init) in &[(0.3, 3.0, (0.3, 0.0)), (2.0, 3.0, (-0.2, 0.5))] {
        let p = sample(0.1, (k1, k2), wave(0.0, 1.0, 0.0, 0.0), ideal(), init);
        let m = support::simulate::<f64>(&sim, &[p])[0];
        assert!(!m.capsized && m.saturated_fraction == 0.0, "{m:?}");
        let osc = Oscillator::of(&p);
        let exact = gauss_legendre(|t| osc.d(0, t).powi(2), duration, 4000) / duration;
        // Derivatives of g = α² from those of α.
        let d = |k: u32, t: f64| osc.d(k, t);
        let g1 = |t: f64| 2.0 * d(0, t) * d(1, t);
        let g4 =
            |t: f64| 2.0 * (3.0 * d(2, t).powi(2) + 4.0 * d(1, t) * d(3, t) + d(0, t) * d(4, t));
        // Maxima on a grid 20× finer than the steps, × 1.1 for what falls between.
        let grid = (0..=20 * steps).map(|i| i as f64 * dt / 20.0);
        let max_g4 = 1.1 * grid.clone().map(|t| g4(t).abs()).fold(0.0, f64::max);
        let max_a = 1.1 * grid.map(|t| d(0, t).abs()).fold(0.0, f64::max);
        let trap = dt * dt / 12.0 * (g1(duration) - g1(0.0)).abs()
            + dt.powi(4) / 720.0 * duration * max_g4;
        let delta = alpha_error_bound(&osc, dt, steps, 0.0);
        let rk4 = (2.0 * max_a + delta) * delta * duration;
        let round = 2.0 * (steps as f64 + 1.0) * EPS * duration * max_a * max_a;
        let tol_ms = (trap + rk4 + round) / duration;
        let got_ms = m.rms_alpha * m.rms_alpha;
        let first_order = dt * init.0 * init.0 / (2.0 * duration);
        eprintln!(
            "mean square {got_ms} vs exact {exact}: |Δ| {:.3e} ≤ {tol_ms:.3e} (first-order rule ≈ {first_order:.1e})",
            (got_ms - exact).abs()
        );
        assert!(
            first_order > 10.0 * tol_ms,
            "the test must tell the rules apart"
        );
        // Squaring the kernel's root adds 2 roundings (√ and the product).
        assert!((got_ms - exact).abs() <= tol_ms + 4.0 * EPS * exact);
    }
}

/// A capsize under a constant saturated torque: the estimate is a constant moment 100
/// (Ω̂ = 0, φ̂ = π/2) against a true wave of F = 2, so u_cmd ≈ −100 stays beyond the
/// small actuator's reach and u ≡ −u_max until the wave tips the ship over.
fn saturated_capsize(dt: f64) -> (SimSettings, SampleParams) {
    let sim = settings(dt, 20.0);
    let mut p = sample(
        0.1,
        (2.0, 3.0),
        wave(2.0, 1.0, 0.0, 0.0),
        UnbalancedMassActuator::paper(0.01),
        (0.0, 0.0),
    );
    p.estimate = wave(100.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0);
    (sim, p)
}

#[test]
fn effort_and_saturated_time_of_a_capsize_stop_at_the_interpolated_crossing() {
    // u ≡ −u_max exactly at every stage (checked on the trajectory), so ∫u² dt up to the
    // capsize is u_max² t_c exactly, and the saturated-time fraction is 1. The kernel adds
    // fl(6u²) per whole step and 6 u² f for the crossing's step (the quadratic's terms in
    // f², f³ cancel up to ≤ 8 roundings of 6 u²), times h/6: as in the constant-demand
    // test, ≤ (N/2 + 5) ε relative for the whole steps, plus 10 ε for the last one. The
    // old metric integrated the whole last step: (1 − f) h u_max² too much, here more
    // than 100× that bound (asserted).
    let (sim, p) = saturated_capsize(0.01);
    let u_max = p.actuator.max_torque();
    let (m, tr) = support::record(&sim, &p, 1);
    assert!(m.capsized, "{m:?}");
    assert!(tr.u.iter().all(|&u| u == -u_max) && tr.saturated.iter().all(|&s| s));
    let t_c = m.capsize_time.expect("a capsize time");
    let n = (t_c / sim.dt).floor();
    let f = t_c / sim.dt - n;
    assert!(
        f > 0.05 && f < 0.95,
        "the crossing is inside its step: f = {f}"
    );
    let expect = u_max * u_max * t_c;
    let tol = ((n + 1.0) / 2.0 + 15.0) * EPS * expect;
    let overshoot = (1.0 - f) * sim.dt * u_max * u_max;
    eprintln!(
        "effort {} vs u_max² t_c = {expect}: |Δ| {:.3e} ≤ {tol:.3e} (whole last step: +{overshoot:.1e})",
        m.control_effort,
        (m.control_effort - expect).abs()
    );
    assert!(overshoot > 100.0 * tol);
    assert!((m.control_effort - expect).abs() <= tol);
    // (n + 1 − (1 − f)) / (n + f): a few roundings of numbers ≤ n + 1.
    assert!((m.saturated_fraction - 1.0).abs() <= 4.0 * (n + 1.0) * EPS / n);
    assert_eq!(m.run_time, t_c);
}

#[test]
fn the_saturated_fraction_of_a_capsize_counts_its_last_step_to_the_crossing() {
    // A small actuator against the paper's law near resonance: saturated part of the
    // time, then a capsize. Recounted from the trajectory (every step's start): each step
    // counts its width while saturated at its start (the capsize's step only t_c − t_n);
    // over t_c.
    let sim = settings(0.01, 100.0);
    let p = sample(
        0.1,
        (2.0, 3.0),
        wave(0.3, 0.9, 0.0, 0.0),
        UnbalancedMassActuator::paper(0.02),
        (0.0, 0.0),
    );
    let (m, tr) = support::record(&sim, &p, 1);
    assert!(m.capsized, "{m:?}");
    let last = tr.len() - 1;
    let t_c = tr.t[last];
    let mut sat = 0.0;
    for k in 0..last {
        if tr.saturated[k] {
            sat += tr.t[k + 1] - tr.t[k];
        }
    }
    let whole = tr.saturated[..last].iter().filter(|&&s| s).count();
    assert!(
        whole > 0 && whole < last,
        "partly saturated: {whole} of {last}"
    );
    assert!(tr.saturated[last - 1], "saturated in the capsize's step");
    let expect = sat / t_c;
    // Sums of ≤ N terms of ≤ h each, in steps or in time: ≤ 4 N ε relative.
    let tol = 4.0 * last as f64 * EPS * expect;
    assert!(
        (m.saturated_fraction - expect).abs() <= tol,
        "{} vs {expect}",
        m.saturated_fraction
    );
}

#[test]
fn a_capsized_run_peaks_at_the_crossing_value() {
    // Uncontrolled escape: α climbs through the threshold; the last point before the
    // crossing is below it, the crossing is the threshold itself.
    for threshold in [1.0, 1.5] {
        let mut sim = settings(1e-2, 20.0);
        sim.capsize_threshold = threshold;
        let p = sample(
            0.1,
            (2.0, 3.0),
            wave(0.5, 0.8, 0.0, 0.0),
            no_torque(),
            (0.0, 0.0),
        );
        let m = support::simulate::<f64>(&sim, &[p])[0];
        assert!(m.capsized, "{m:?}");
        assert_eq!(m.peak_abs_alpha, threshold);
    }
}

#[test]
fn a_diverging_state_stops_with_finite_metrics() {
    // A rate of −1e150 (past the 1e100 divergence limit): the first step overflows α² in
    // its stages; the sample stops in step 0 with its last finite state and finite metrics.
    let sim = settings(1e-3, 2.0);
    for act in [ideal(), no_torque()] {
        let p = sample(
            0.5,
            (2.0, 3.0),
            wave(1.0, 15.0, 0.0, 0.0),
            act,
            (-0.5, -1e150),
        );
        let m = support::simulate::<f64>(&sim, &[p])[0];
        assert_finite(&m, "rate −1e150");
        assert!(m.capsized || m.diverged, "{m:?}");
        assert!(m.run_time <= sim.dt, "stopped in step 0: {m:?}");
        assert_eq!((m.final_alpha, m.final_rate), (-0.5, -1e150));
        assert_eq!(m, support::simulate::<F64x4>(&sim, &[p])[0]);
    }
}

#[test]
fn a_huge_initial_angle_is_refused_and_still_stops_with_finite_metrics() {
    let sim = settings(1e-3, 2.0);
    let p = sample(
        0.5,
        (2.0, 3.0),
        wave(1.0, 15.0, 0.0, 0.0),
        ideal(),
        (-1e200, 0.0),
    );
    assert!(p.initial.validate().is_err());
    let m = support::simulate::<f64>(&sim, &[p])[0];
    assert!(m.diverged, "{m:?}");
    assert_finite(&m, "α0 = −1e200");
}

#[test]
fn a_run_counts_as_settled_only_after_staying_in_the_band_for_the_dwell_time() {
    // The same decay as above with and without a dwell requirement: settled at T_s with
    // dwell ≤ duration − T_s, not settled (and no settling time) with a longer dwell.
    let mut sim = settings(1e-3, 6.0);
    let p = sample(
        0.0,
        (3.0, 1.0),
        wave(0.0, 1.0, 0.0, 0.0),
        ideal(),
        (0.4, 0.0),
    );
    let free = support::simulate::<f64>(&sim, &[p])[0];
    let ts = free.settling_time.expect("the decay settles");
    sim.settling_dwell = 6.0 - ts - 1e-9;
    let kept = support::simulate::<f64>(&sim, &[p])[0];
    assert_eq!(kept.settling_time, Some(ts));
    assert!(kept.settled);
    sim.settling_dwell = 6.0 - ts + 1e-9;
    let dropped = support::simulate::<f64>(&sim, &[p])[0];
    assert!(
        !dropped.settled && dropped.settling_time.is_none(),
        "{dropped:?}"
    );
    // Everything else is unchanged by the dwell rule.
    assert_eq!(dropped.peak_abs_alpha, free.peak_abs_alpha);
    assert_eq!(dropped.rms_alpha, free.rms_alpha);
}

#[test]
fn a_capsize_early_in_a_step_never_gives_a_negative_effort() {
    // The fuzzer's case: α'(0) = 65536 tips the ship over 1.06e-5 into the first step,
    // while the rate-limited rotor's torque grows from 0 at the start: the quadratic through the step's u² values dips below 0 near its start,
    // and ∫₀^f of it was −4.4e-3 / 6 · h. ∫u² dt over [0, t_c] of u² ≥ 0 lies in
    // [0, whole step's]: it must be at least 0 and at most the whole step's RK4 rule,
    // u_max² h here (|u| ≤ u_max at every stage).
    let sim = settings(0.01, 1.0);
    let mut p = sample(
        0.5,
        (2.0, 3.0),
        wave(1.0, 2.0, 4.546960119648491, 0.0),
        UnbalancedMassActuator::paper(10.0),
        (0.3, 65536.0),
    );
    // A rotor that spins up at a finite rate: its torque starts from 0.
    p.extras.limits.rate_limit = 67.78170191441737;
    let (m, _) = support::record(&sim, &p, 1);
    assert!(m.capsized, "{m:?}");
    let t_c = m.capsize_time.expect("a capsize time");
    assert!(t_c < 0.01 * sim.dt, "t_c = {t_c}");
    let u_max = p.actuator.max_torque();
    assert!(
        m.control_effort >= 0.0 && m.control_effort <= u_max * u_max * sim.dt,
        "effort {} for a capsize at {t_c}",
        m.control_effort
    );
}
