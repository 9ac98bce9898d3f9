//! The regimes that decide capsizes, uncontrolled and saturated: the kernel against RK4 and the Taylor reference written here.
//!
//! Each kernel run is held to two references that share no code with rollcore:
//!
//! (i) RK4 written here ([`rk4`]). The kernel must be the same computation. The two runs
//!     differ only in the wave moment. The kernel advances the sine by rotations, and
//!     [`Rhs::moment`] calls the platform's sine. So their states may differ by that
//!     moment error δ carried through the flow, and by the rounding it moves.
//!     [`moment_error_bounds`] derives that first-order bound from the reference's
//!     fundamental matrix. No kernel output enters it.
//! (ii) The Taylor reference ([`Reference`]). The kernel's error against it must be
//!     RK4's: it scales by 16 when h halves (checked on runs at h and h/2). The capsize
//!     time must be the reference's crossing to within the chord's interpolation error,
//!     plus the shift from RK4's state error. That state error is predicted by (i)'s RK4
//!     against the reference, before the kernel runs.
//!
//! A kernel whose RK4 third stage steps by h instead of h/2 is first order (Σ b_i c_i = 2/3
//! ≠ 1/2). It differs from (i) by O(h²) ≫ the bound, and its error ratio is ≈ 2. A flipped
//! sign of α² integrates another equation and fails both.

use super::*;
use reference::moment_error;

/// The kernel's states at its sample points n = 0, 1, …: each recorded point, then the
/// final state of a run that reached the end (which the trajectory records as its last
/// point). A capsized run's trajectory ends with the interpolated crossing (t, α, α'),
/// kept apart in `crossing`; its final state is the step point before it.
struct Run {
    h: f64,
    m: SampleMetrics,
    xs: Vec<(f64, f64)>,
    crossing: Option<(f64, f64, f64)>,
}

fn run_kernel(p: &SampleParams, h: f64, duration: f64) -> Run {
    let (m, tr) = support::record(&settings(h, duration), p, 1);
    let mut xs: Vec<(f64, f64)> = (0..tr.len()).map(|i| (tr.alpha[i], tr.rate[i])).collect();
    let last = tr.len() - 1;
    let mut crossing = None;
    if m.capsized {
        crossing = Some((tr.t[last], tr.alpha[last], tr.rate[last]));
        xs.pop();
    } else {
        assert_eq!(
            tr.t[last], m.run_time,
            "the trajectory ends with the run's last point"
        );
    }
    assert_eq!(*xs.last().expect("a point"), (m.final_alpha, m.final_rate));
    // The rotated wave of every recorded point against the platform's sine, within the
    // bound derived at [`moment_error`].
    Run { h, m, xs, crossing }
}

/// First-order bounds (α, α') on |x_kernel(t_N) − x_rk4(t_N)|, N = 0..n, for two RK4 runs
/// of step h whose α'' differ at every stage by at most δ(t) = moment_error(t) + `du`.
///
/// One step with its stage accelerations off by ≤ δ moves x_{n+1} by ≤ (h²/2, h) δ
/// (weights b summing to 1 in α', b_i c_i h² summing to h²/2 in α). Once the states
/// differ, every rounding may fall differently: per step ≤ 4 ε (|α| + h |α'|) in α and
/// 4 ε (|α'| + h A) in α', where A sums the magnitudes of the terms of α''. That is twice
/// the one or two roundings that land at that size. These injections v_n are carried to
/// t_N by the flow. The RK4 step's Jacobian is Φ(t_{n+1}, t_n) to O(h⁵), and
/// Φ(t_N, t_{n+1}) = Φ(t_N) Φ(t_{n+1})⁻¹, with det Φ(t) = e^{−β t} (Liouville). So
/// |δx_N| ≤ Σ_{n<N} |Φ(t_N, t_{n+1})| v_n, elementwise. The factor 1.1 covers the
/// neglected terms: the perturbation's spread through the later stages of its own step,
/// O(h ‖J‖) ≤ 0.05, and the second-order terms O(|δx|).
fn moment_error_bounds(
    reference: &Reference,
    rk: &[(f64, f64)],
    h: f64,
    du: f64,
) -> Vec<(f64, f64)> {
    let rhs = reference.rhs;
    let n = rk.len();
    let phi: Vec<[[f64; 2]; 2]> = (0..n).map(|i| reference.phi(i as f64 * h)).collect();
    let inv: Vec<[[f64; 2]; 2]> = phi
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let g = (rhs.beta * i as f64 * h).exp(); // 1 / det Φ
            [[p[1][1] * g, -p[0][1] * g], [-p[1][0] * g, p[0][0] * g]]
        })
        .collect();
    let v: Vec<(f64, f64)> = (0..n.saturating_sub(1))
        .map(|i| {
            let t = i as f64 * h;
            let (a, r) = rk[i];
            let delta = moment_error(&rhs, t + h).max(moment_error(&rhs, t)) + du;
            let big = (rhs.beta * r).abs()
                + (rhs.w2 * a).abs()
                + (rhs.q * a * a).abs()
                + rhs.f.abs()
                + rhs.torque.abs();
            (
                h * h / 2.0 * delta + 4.0 * EPS * (a.abs() + h * r.abs()),
                h * delta + 4.0 * EPS * (r.abs() + h * big),
            )
        })
        .collect();
    (0..n)
        .map(|big_n| {
            let (mut ba, mut br) = (0.0, 0.0);
            let p = &phi[big_n];
            for (i, &(va, vr)) in v.iter().enumerate().take(big_n) {
                let q = &inv[i + 1];
                let m00 = p[0][0] * q[0][0] + p[0][1] * q[1][0];
                let m01 = p[0][0] * q[0][1] + p[0][1] * q[1][1];
                let m10 = p[1][0] * q[0][0] + p[1][1] * q[1][0];
                let m11 = p[1][0] * q[0][1] + p[1][1] * q[1][1];
                ba += m00.abs() * va + m01.abs() * vr;
                br += m10.abs() * va + m11.abs() * vr;
            }
            (1.1 * ba, 1.1 * br)
        })
        .collect()
}

/// Holds a kernel run to RK4 written here (within [`moment_error_bounds`]) and its capsize
/// to the reference's crossing of α = 1. `du` bounds the difference of a constant torque.
fn check_run(what: &str, run: &Run, reference: &Reference, x0: (f64, f64), duration: f64, du: f64) {
    let rhs = reference.rhs;
    let h = run.h;
    let steps = (duration / h).round() as u64;
    let rk = rk4(&rhs, x0, h, steps, 1.0);
    let rk_capsized = rk.last().expect("a state").0 > 1.0;
    assert_eq!(run.m.capsized, rk_capsized, "{what}: verdict {:?}", run.m);
    assert!(!run.m.diverged, "{what}");
    // The kernel's points end before the crossing state, RK4's include it.
    let expect_len = if rk_capsized { rk.len() - 1 } else { rk.len() };
    assert_eq!(run.xs.len(), expect_len, "{what}: the crossing step");
    let bound = moment_error_bounds(reference, &rk, h, du);
    let mut worst: f64 = 0.0;
    for (i, (&(a, r), &(ra, rr))) in run.xs.iter().zip(&rk).enumerate() {
        let (ba, br) = bound[i];
        assert!(
            (a - ra).abs() <= ba && (r - rr).abs() <= br,
            "{what}: point {i} (t = {}): kernel ({a}, {r}) vs RK4 written here ({ra}, {rr}), \
             bound ({ba:.3e}, {br:.3e})",
            i as f64 * h
        );
        worst = worst.max((a - ra).abs() / ba.max(1e-300));
    }
    let b_end = bound.last().expect("a bound");
    eprintln!(
        "{what}, h = {h}: kernel = RK4 written here within {:.0} % of the bound (last: {:.2e}, {:.2e})",
        100.0 * worst,
        b_end.0,
        b_end.1
    );

    // The crossing: the reference's event, within the run.
    let crossing = reference.crossing.filter(|&t| t <= duration);
    assert_eq!(
        run.m.capsized,
        crossing.is_some(),
        "{what}: reference {crossing:?}"
    );
    let Some(t_star) = crossing else {
        assert_eq!(run.m.capsize_time, None);
        assert_eq!(run.m.run_time, steps as f64 * h);
        return;
    };
    let tc = run.m.capsize_time.expect("capsize time");
    assert_eq!(run.m.run_time, tc);
    let n = run.xs.len() - 1;
    // The trajectory's last point is the crossing: at t_c, on the threshold, with the rate
    // on the step's chord, so between the kernel's rates at the step's ends (the one at
    // n + 1 is RK4's here, within its bound).
    let (t_end, a_end, r_end) = run.crossing.expect("a capsize's crossing point");
    assert_eq!((t_end, a_end), (tc, 1.0), "{what}: the crossing point");
    let (r_lo, r_hi) = (
        run.xs[n].1.min(rk[n + 1].1) - bound[n + 1].1,
        run.xs[n].1.max(rk[n + 1].1) + bound[n + 1].1,
    );
    assert!(
        (r_lo..=r_hi).contains(&r_end),
        "{what}: the crossing's rate {r_end} is not on the step's chord [{r_lo}, {r_hi}]"
    );
    let (t_n, t_n1) = (n as f64 * h, (n + 1) as f64 * h);
    let (an, an1) = (rk[n].0, rk[n + 1].0);
    assert!(an <= 1.0 && an1 > 1.0);
    let slope = (an1 - an) / h;
    // RK4's own error at the step's ends (RK4 written here against the reference).
    let e = (an - reference.state(t_n).0)
        .abs()
        .max((an1 - reference.state(t_n1).0).abs());
    let b = bound[n].0.max(bound[n + 1].0);
    // The chord's time t = (n + (1 − p)/(q − p)) h moves by ≤ (|δp| + |δq|) / slope to
    // first order; ×1.1 for the slope's own change, which the premise keeps below 5 %.
    assert!(
        e + b < 0.05 * (an1 - an),
        "{what}: premise of the chord bound"
    );
    // The chord on exact values is within (h²/8) max|α''| / min α' of the exact root.
    let (mut acc, mut vel): (f64, f64) = (0.0, f64::INFINITY);
    for i in 0..=20 {
        let t = t_n + h * i as f64 / 20.0;
        acc = acc.max(reference.accel(t).abs());
        vel = vel.min(reference.state(t).1);
    }
    assert!(vel > 0.0, "{what}: α rises through the step");
    let interp = h * h / 8.0 * acc / vel;
    let chord_rk = (n as f64 + (1.0 - an) / (an1 - an)) * h;
    // (a) The derivation on RK4 written here: its chord against the exact crossing.
    let tol_rk = interp + 1.1 * e / slope + 4.0 * EPS * t_star;
    assert!(
        (chord_rk - t_star).abs() <= tol_rk,
        "{what}: RK4 written here crosses at {chord_rk}, the reference at {t_star} (tol {tol_rk:.3e})"
    );
    // (b) The kernel: the same chord within its state bound, the crossing within both.
    let tol_same = 1.1 * b / slope + 4.0 * EPS * tc;
    assert!(
        (tc - chord_rk).abs() <= tol_same,
        "{what}: kernel capsizes at {tc}, RK4 written here at {chord_rk} (tol {tol_same:.3e})"
    );
    let tol = tol_rk + tol_same;
    eprintln!(
        "{what}, h = {h}: capsize at {tc}, reference {t_star}: |Δ| {:.3e} ≤ {tol:.3e}",
        (tc - t_star).abs()
    );
    assert!((tc - t_star).abs() <= tol);
}

/// A second reference, of order 24 and steps e^{−3} ρ: its distance from the first bounds
/// the first's error (each is far more accurate than the RK4 errors it measures).
fn second_reference(r: &Reference, x0: (f64, f64), t_end: f64) -> Reference {
    Reference::solve_with(r.rhs, x0, t_end, 1.0, 2.0, 24, (-3.0f64).exp())
}

/// The kernel's error against the reference is RK4's: e_h(t) = h⁴ E(t) + O(h⁵).
///
/// Then in the sup norm over the run ‖e_h‖ / ‖e_{h/2}‖ ∈ [14, 18] per component, and point
/// by point ‖e_h − 16 e_{h/2}‖ ≤ ‖e_h‖ / 8. The slack is the next term. Relative to the
/// first it is h |E5| / |E4| / 2: a few per cent at h = 0.02 for rates of order 1 to 3
/// (Ω, the natural frequency 1, the escape rate near the hilltop). A first-order method
/// gives a ratio ≈ 2. Another equation converges to another solution: ratio ≈ 1. The
/// reference's own error (against [`second_reference`]) must be below 1 % of the
/// smallest error it measures.
fn check_fourth_order(
    what: &str,
    coarse: &Run,
    fine: &Run,
    reference: &Reference,
    second: &Reference,
) {
    assert_eq!(fine.h * 2.0, coarse.h);
    let n = coarse.xs.len().min(fine.xs.len().div_ceil(2));
    for comp in 0..2 {
        let get = |x: (f64, f64)| if comp == 0 { x.0 } else { x.1 };
        let (mut big, mut small, mut dev, mut own): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        let mut e_h = Vec::with_capacity(n);
        for i in 0..n {
            let t = i as f64 * coarse.h;
            let exact = get(reference.state(t));
            let eh = get(coarse.xs[i]) - exact;
            let eh2 = get(fine.xs[2 * i]) - exact;
            big = big.max(eh.abs());
            small = small.max(eh2.abs());
            own = own.max((exact - get(second.state(t))).abs());
            e_h.push((eh, eh2));
        }
        for (eh, eh2) in e_h {
            dev = dev.max((eh - 16.0 * eh2).abs());
        }
        let ratio = big / small;
        eprintln!(
            "{what}, component {comp}: ‖e_h‖ {big:.3e}, ‖e_h/2‖ {small:.3e}, ratio {ratio:.3}, \
             ‖e_h − 16 e_h/2‖ {dev:.3e}, reference {own:.1e}"
        );
        assert!(
            own < 0.01 * small,
            "{what}: the reference is not accurate enough"
        );
        assert!(
            (14.0..=18.0).contains(&ratio),
            "{what}, component {comp}: ratio {ratio}, not the 16 of a 4th-order method"
        );
        assert!(
            dev <= big / 8.0,
            "{what}, component {comp}: the error does not scale as h⁴ ({dev:e} vs {big:e})"
        );
    }
}

#[test]
fn uncontrolled_escape_capsizes_at_the_reference_crossing() {
    // A large wave from rest, β = 0.1, F = 0.5, Ω = 0.8: the ship capsizes within a few
    // time units.
    let (beta, duration) = (0.1, 40.0);
    let w = wave(0.5, 0.8, 0.0, 0.0);
    let p = sample(beta, (2.0, 3.0), w, no_torque(), (0.0, 0.0));
    let rhs = Rhs::escape(beta, 0.5, 0.8, 0.0);
    let reference = Reference::solve(rhs, (0.0, 0.0), duration, 1.0, 2.0);
    assert!(reference.crossing.is_some(), "premise: it capsizes");
    let second = second_reference(&reference, (0.0, 0.0), reference.end());
    let runs: Vec<Run> = [0.02, 0.01]
        .iter()
        .map(|&h| run_kernel(&p, h, duration))
        .collect();
    for run in &runs {
        assert_finite(&run.m, "escape");
        assert!(run.m.capsized && !run.m.settled && run.m.settling_time.is_none());
        assert!(run.m.control_effort == 0.0 && run.m.peak_omega == 0.0);
        assert_eq!(
            run.m.peak_abs_alpha, 1.0,
            "the peak of a capsize is its crossing value"
        );
        check_run("escape", run, &reference, (0.0, 0.0), duration, 0.0);
    }
    check_fourth_order("escape", &runs[0], &runs[1], &reference, &second);
}

#[test]
fn uncontrolled_forced_runs_near_resonance_follow_the_reference_at_fourth_order() {
    // β = 0.1, Ω = 0.85 (the sharp minimum of the capsize threshold), F = 0.09, above the
    // F ≈ 0.0735 where some start phase capsizes from rest: over 40 time units some of
    // these phases capsize and some do not (asserted on the reference).
    let (beta, f, omega, duration) = (0.1, 0.09, 0.85, 40.0);
    let mut verdicts = Vec::new();
    // Start phases near 0, π/2, π and 3π/2, written as in the Python oracle's study.
    #[allow(clippy::approx_constant)]
    let phases = [0.0, 1.571, 3.142, 4.712];
    for phase in phases {
        let what = format!("phase {phase}");
        let rhs = Rhs::escape(beta, f, omega, phase);
        let reference = Reference::solve(rhs, (0.0, 0.0), duration, 1.0, 2.0);
        let second = second_reference(&reference, (0.0, 0.0), reference.end());
        verdicts.push(reference.crossing.is_some());
        let p = sample(
            beta,
            (2.0, 3.0),
            wave(f, omega, phase, 0.0),
            no_torque(),
            (0.0, 0.0),
        );
        let runs: Vec<Run> = [0.02, 0.01]
            .iter()
            .map(|&h| run_kernel(&p, h, duration))
            .collect();
        for run in &runs {
            check_run(&what, run, &reference, (0.0, 0.0), duration, 0.0);
        }
        check_fourth_order(&what, &runs[0], &runs[1], &reference, &second);
    }
    assert!(
        verdicts.contains(&true) && verdicts.contains(&false),
        "the regime must mix capsizes and survivals: {verdicts:?}"
    );
}

#[test]
fn a_run_saturated_throughout_follows_the_reference_at_fourth_order() {
    // The controller's estimate is wrong (F̂ = 10, Ω̂ = 0, φ̂ = π/2: a constant 10), so
    // u_cmd = −10 − k1 α' − α² − k2 α < −u_max while |α|, |α'| < 1.5, and the delivered
    // torque is −u_max at every stage: (14) with a constant torque, near resonance.
    let (beta, f, omega, phase, alpha0, duration) = (0.1, 0.06, 0.85, 0.3, 0.2, 40.0);
    let actuator = UnbalancedMassActuator {
        mass: 15.0,
        arm: 3.0,
        eccentricity: 1.0,
        omega_max: 20.0,
        torque_scale: 1e6,
    };
    let mut p = sample(
        beta,
        (2.0, 3.0),
        wave(f, omega, phase, 0.0),
        actuator,
        (alpha0, 0.0),
    );
    p.estimate = wave(10.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0);
    // (13), (18): u_max = 2 m |A| B ω_max² / scale, computed here: 0.036.
    let u_max = 2.0 * 15.0 * 3.0 * 1.0 * 20.0 * 20.0 / 1e6;
    let rhs = Rhs {
        torque: -u_max,
        ..Rhs::escape(beta, f, omega, phase)
    };
    let reference = Reference::solve(rhs, (alpha0, 0.0), duration, 1.0, 2.0);
    let second = second_reference(&reference, (alpha0, 0.0), reference.end());
    let runs: Vec<Run> = [0.02, 0.01]
        .iter()
        .map(|&h| run_kernel(&p, h, duration))
        .collect();
    for run in &runs {
        let (_, tr) = support::record(&settings(run.h, duration), &p, 1);
        assert!(
            tr.saturated.iter().all(|&s| s),
            "premise: saturated throughout"
        );
        // The kernel's u_max and ours each round 5 times: ≤ 3 ε u_max apart.
        assert!(tr.u.iter().all(|&u| (u + u_max).abs() <= 3.0 * EPS * u_max));
        assert_eq!(run.m.saturated_fraction, 1.0);
        assert_eq!(run.m.saturation_episodes, 1);
        check_run(
            "saturated",
            run,
            &reference,
            (alpha0, 0.0),
            duration,
            3.0 * EPS * u_max,
        );
    }
    check_fourth_order("saturated", &runs[0], &runs[1], &reference, &second);
}

#[test]
fn uncontrolled_forced_kernel_with_a_ramp_is_rk4_of_the_moment_written_here() {
    // No torque, so the kernel is RK4 of (14) with its rotated, ramped sine; the moment of
    // every recorded point is the one written here within [`moment_error`], and the states
    // are RK4's written here within [`moment_error_bounds`]. Slow, resonant and fast waves,
    // with and without a ramp; none capsizes.
    let (dt, duration) = (0.01, 40.0);
    for &(f, om, ph, ramp) in &[
        (0.05, 0.8, 0.0, 0.0),
        (0.05, 1.3, 2.0, 5.0),
        (0.3, 17.0, 0.4, 2.5),
    ] {
        let what = format!("F={f} Ω={om} φ={ph} ramp={ramp}");
        let p = sample(
            0.2,
            (2.0, 3.0),
            wave(f, om, ph, ramp),
            no_torque(),
            (0.1, 0.0),
        );
        let rhs = Rhs {
            ramp,
            ..Rhs::escape(0.2, f, om, ph)
        };
        let (m, tr) = support::record(&settings(dt, duration), &p, 1);
        for i in 0..tr.len() {
            let d = (tr.moment[i] - rhs.moment(tr.t[i])).abs();
            assert!(
                d <= moment_error(&rhs, tr.t[i]),
                "{what}: moment at t = {}: {d:e}",
                tr.t[i]
            );
        }
        assert!(!m.capsized && !m.diverged, "{what}");
        let reference = Reference::solve(rhs, (0.1, 0.0), duration, 1.0, 2.0);
        let run = run_kernel(&p, dt, duration);
        check_run(&what, &run, &reference, (0.1, 0.0), duration, 0.0);
    }
}
