//! The trajectory oracles: the closed form of (16), RK4's order, conservation, the homoclinic orbit, escape, extremes.

use super::*;

// ----------------------------------------------------------------------------------------
// Test 1: controlled, unsaturated, exact estimate: the kernel follows (16) to RK4 accuracy.
// ----------------------------------------------------------------------------------------

#[test]
fn controlled_unsaturated_trajectory_matches_closed_form_of_16_to_rk4_accuracy() {
    let (dt, duration) = (0.01, 10.0);
    let sim = settings(dt, duration);
    let n_steps = sim.run_steps();
    // F ≠ 0, phase ≠ 0, high Ω: with the exact estimate the law cancels the wave (and α²).
    let w = wave(0.5, 15.0, 0.3, 0.0);
    let cases = [
        // (name, β, (k1, k2)): under-damped ζ = 0.15, critical (β + k1 = 4 = 2√(1 + k2)
        // exactly, so the discriminant is exactly 0), over-damped ζ = 1.5.
        ("under", 0.1, (0.5, 3.0)),
        ("critical", 0.5, (3.5, 3.0)),
        ("over", 0.5, (5.5, 3.0)),
    ];
    let inits = [(0.3, 0.0), (-0.2, 0.5), (0.0, -0.8)];
    for &(name, beta, gains) in &cases {
        for &init in &inits {
            let p = sample(beta, gains, w, ideal(), init);
            let osc = Oscillator::of(&p);
            let (m, tr) = support::record(&sim, &p, 1);
            // Sample points n = 0..N−1, then the run's last point: the final state at N h.
            assert_eq!(tr.len() as u64, n_steps + 1);
            assert!(!m.capsized && !m.diverged);
            let points: Vec<(f64, f64, f64)> = (0..tr.len())
                .map(|i| (tr.t[i], tr.alpha[i], tr.rate[i]))
                .collect();
            assert_eq!(points[n_steps as usize].1, m.final_alpha);
            assert_eq!(points[n_steps as usize].2, m.final_rate);
            for (i, &(t, _, _)) in points.iter().enumerate() {
                assert_eq!(t, i as f64 * dt, "sample point {i} is at n·dt");
            }
            // Round-off: N steps, terms of size |x| ≲ 1 plus the cancelled wave F = 0.5.
            let r = roundoff(n_steps, 1.0 + w.amplitude);
            for j in 0..2u32 {
                let mut max_err: f64 = 0.0;
                let mut max_pred: f64 = 0.0;
                let mut max_dev: f64 = 0.0;
                for &(t, a, v) in &points {
                    let got = if j == 0 { a } else { v };
                    let err = got - osc.d(j, t);
                    let pred = osc.rk4_error(j, t, dt);
                    max_err = max_err.max(err.abs());
                    max_pred = max_pred.max(pred.abs());
                    max_dev = max_dev.max((err - pred).abs());
                }
                // Bound: |e(t)| ≤ max_t |leading term| · (1 + the neglected relative terms:
                // O((h|λ|)²) ≤ 3e-3 for |λ| ≤ 5.3, O(t h⁴ |λ|⁵) ≤ 1e-3) ⇒ factor 1.1, plus
                // round-off. As C·dt⁴: C = 1.1 · max_t t |x⁽⁵⁾ − (5h/6) x⁽⁶⁾| / 120.
                let c = 1.1 * max_pred / dt.powi(4);
                let tol = c * dt.powi(4) + r;
                eprintln!(
                    "{name} {init:?} comp {j}: max err {max_err:.3e}, tol {tol:.3e} \
                     (C = {c:.3e}), |err − predicted| {max_dev:.3e}"
                );
                assert!(
                    max_err <= tol,
                    "{name} {init:?} comp {j}: {max_err} > {tol}"
                );
                // Sharper: the error *is* RK4's leading term, pointwise, to within the same
                // neglected terms (10 % of its maximum): a wrong stage time or weight would
                // change the error's shape, not only its size.
                assert!(
                    max_dev <= 0.1 * max_pred + r,
                    "{name} {init:?} comp {j}: error deviates from RK4's by {max_dev}"
                );
            }
        }
    }
}

// ----------------------------------------------------------------------------------------
// Test 2: convergence order 4.
// ----------------------------------------------------------------------------------------

#[test]
fn global_error_shrinks_16x_when_dt_halves() {
    // (a) Autonomous closed loop (16), under-damped (σ = 0.2, ω_d ≈ 1.99), at t = 5: the
    // state is not small there (|x| ~ 0.1), so the error ~ 1e-8 ≫ round-off ~ 1e-13.
    // Leading error C h⁴ (1 + O(h)): for dt = 0.02 → 0.01 the ratio is 16 (1 + O(h|λ|)),
    // |λ| = 2, so [14, 18] holds with margin; a 3rd-order defect would give 8, a 5th 32.
    let w = wave(0.5, 15.0, 0.3, 0.0);
    let p = sample(0.1, (0.3, 3.0), w, ideal(), (0.3, 0.0));
    let osc = Oscillator::of(&p);
    let err = |dt: f64| {
        let m = support::simulate::<f64>(&settings(dt, 5.0), &[p])[0];
        (m.final_alpha - osc.d(0, 5.0)).hypot(m.final_rate - osc.d(1, 5.0))
    };
    let (e1, e2) = (err(0.02), err(0.01));
    eprintln!(
        "autonomous: e(0.02) = {e1:.3e}, e(0.01) = {e2:.3e}, ratio {}",
        e1 / e2
    );
    assert!((14.0..=18.0).contains(&(e1 / e2)), "ratio {}", e1 / e2);

    // (b) The wave *does* reach the plant: the controller ignores it (F̂ = 0) and the closed
    // loop is the forced oscillator, whose closed form tests the wave's stage times t,
    // t + h/2, t + h and the phase. Ω = 3, F = 0.2, φ = 0.7 (sudden start included).
    let w = wave(0.2, 3.0, 0.7, 0.0);
    let mut p = sample(0.2, (1.0, 3.0), w, ideal(), (0.1, -0.2));
    p.estimate.amplitude = 0.0;
    let exact = forced_closed_form(1.2, 4.0, (0.2, 3.0, 0.7), (0.1, -0.2));
    let err = |dt: f64| {
        let m = support::simulate::<f64>(&settings(dt, 5.0), &[p])[0];
        (m.final_alpha - exact(0, 5.0)).hypot(m.final_rate - exact(1, 5.0))
    };
    let (e1, e2) = (err(0.02), err(0.01));
    eprintln!(
        "forced: e(0.02) = {e1:.3e}, e(0.01) = {e2:.3e}, ratio {}",
        e1 / e2
    );
    // Same derivation, now with |λ| ≤ Ω = 3 (h Ω = 0.06): ratio in [14, 18].
    assert!((14.0..=18.0).contains(&(e1 / e2)), "ratio {}", e1 / e2);
}

// ----------------------------------------------------------------------------------------
// Test 3: energy conservation with β = F = u = 0.
// ----------------------------------------------------------------------------------------

#[test]
fn energy_is_conserved_to_rk4_order_without_damping_wave_or_torque() {
    // Bounded orbit from (0.5, 0): H0 = 1/8 − 1/24 = 1/12 < 1/6 (inside the well).
    let init = (0.5, 0.0);
    let h0 = energy(init.0, init.1);
    let free = Rhs::escape(0.0, 0.0, 1.0, 0.0);
    let drift = |dt: f64, duration: f64| {
        let steps = (duration / dt).round() as u64;
        let xs = rk4(&free, init, dt, steps, f64::INFINITY);
        for &(a, _) in &xs {
            // The orbit stays between its turning points V(α) = 1/12: α ∈ (−0.4, 0.5]
            // (V(−0.4) = 0.1013 > 1/12), up to the drift.
            assert!((-0.4..=0.5 + 1e-6).contains(&a), "left the orbit: {a}");
        }
        xs.iter()
            .map(|&(a, v)| (energy(a, v) - h0).abs())
            .fold(0.0, f64::max)
    };
    // RK4's energy error has two parts. (i) A bounded oscillation O(h⁴) along the orbit:
    // the h⁴ term of RK4's modified equation changes H at a rate that averages to zero
    // over an orbit. (ii) A secular drift O(t h⁵): already for the harmonic oscillator
    // |R(iy)|² = 1 − y⁶/72 + y⁸/576, i.e. H changes by O(h⁶) per step. So "16× when h
    // halves" holds within about one orbit (period ≈ 7 here), and 32× for the long-run drift.
    //
    // (a) Within one orbit (t ≤ 5), h = 0.05 → 0.025: the h⁴ part dominates (the secular
    // part is ≲ t h / (period) of it, a few %): ratio 16 (1 + O(h)) ∈ [12, 20]. Round-off
    // (N ε ≈ 4e-14) ≪ drift (≈ 4e-10).
    let (s1, s2) = (drift(0.05, 5.0), drift(0.025, 5.0));
    eprintln!(
        "energy, one orbit: {s1:.3e} (0.05), {s2:.3e} (0.025), ratio {}",
        s1 / s2
    );
    assert!((12.0..=20.0).contains(&(s1 / s2)), "ratio {}", s1 / s2);
    // (b) Over ≈ 8 orbits (t ≤ 60), h = 0.1 → 0.05: total = A h⁴ + B t h⁵. With φ the
    // bounded part's share at h = 0.1 (bounded by its one-orbit maximum, measured), the
    // ratio is 32 / (1 + φ); ±10 % for the O(h²) corrections (y²/8 ≈ 1e-3) and for the
    // one-orbit maximum standing in for the all-time maximum of the oscillation.
    let (l1, l2) = (drift(0.1, 60.0), drift(0.05, 60.0));
    let phi = drift(0.1, 7.0) / l1;
    let window = (0.9 * 32.0 / (1.0 + phi), 1.1 * 32.0);
    eprintln!(
        "energy, 8 orbits: {l1:.3e} (0.1), {l2:.3e} (0.05), ratio {}, φ = {phi:.3}, window {window:?}",
        l1 / l2
    );
    assert!(
        phi < 0.5,
        "the secular part must dominate over 8 orbits: φ = {phi}"
    );
    assert!(
        (window.0..=window.1).contains(&(l1 / l2)),
        "ratio {} outside {window:?}",
        l1 / l2
    );

    // The kernel with no wave (F = 0) and no torque is *exactly* the RK4 loop written here
    // (Kutta's tableau, the terms of (14) in the paper's order): wave moment 0 · 1 · sin =
    // ±0 and torque ±0 add nothing, so the states agree bit for bit.
    let dt = 0.05;
    let sim = settings(dt, 60.0);
    let p = sample(0.0, (0.0, 0.0), wave(0.0, 1.0, 0.0, 0.0), no_torque(), init);
    let (m, tr) = support::record(&sim, &p, 1);
    let xs = rk4(&free, init, dt, sim.run_steps(), f64::INFINITY);
    for (i, x) in xs.iter().enumerate().take(tr.len()) {
        assert_eq!((tr.alpha[i], tr.rate[i]), *x, "sample point {i}");
    }
    assert_eq!((m.final_alpha, m.final_rate), xs[sim.run_steps() as usize]);
    assert!(tr.u.iter().all(|&u| u == 0.0));
}

// ----------------------------------------------------------------------------------------
// Test 4: the homoclinic orbit of the saddle.
// ----------------------------------------------------------------------------------------

#[test]
fn homoclinic_orbit_is_followed_and_keeps_the_saddle_energy() {
    // α(t) = 1 − (3/2) sech²(t/2), α'(t) = (3/2) sech²(t/2) tanh(t/2): α(0) = −1/2,
    // α'(0) = 0, H = 1/6. Run through the kernel (β = F = u = 0) over t ∈ [0, 8].
    let exact = |t: f64| {
        let s = 1.0 / (t / 2.0).cosh();
        (1.0 - 1.5 * s * s, 1.5 * s * s * (t / 2.0).tanh())
    };
    let p = sample(
        0.0,
        (0.0, 0.0),
        wave(0.0, 1.0, 0.0, 0.0),
        no_torque(),
        (-0.5, 0.0),
    );
    let run = |dt: f64| {
        let sim = settings(dt, 8.0);
        let (m, tr) = support::record(&sim, &p, 1);
        assert!(!m.capsized && !m.diverged, "{m:?}");
        // The sample points and the run's last point, the final state.
        let xs: Vec<(f64, f64)> = (0..tr.len()).map(|i| (tr.alpha[i], tr.rate[i])).collect();
        assert_eq!(xs.last(), Some(&(m.final_alpha, m.final_rate)));
        xs
    };
    let h = 0.01;
    let (coarse, fine) = (run(h), run(h / 2.0));
    let (mut err, mut err_fine, mut rich): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (i, &(a, v)) in coarse.iter().enumerate() {
        let t = i as f64 * h;
        let (ea, ev) = exact(t);
        let (fa, fv) = fine[2 * i];
        err = err.max((a - ea).hypot(v - ev));
        err_fine = err_fine.max((fa - ea).hypot(fv - ev));
        // Richardson: x_h − x_{h/2} = C h⁴ (1 − 1/16) + O(h⁵) ⇒ e_h ≈ (16/15)(x_h − x_{h/2}).
        rich = rich.max((16.0 / 15.0) * (a - fa).hypot(v - fv));
    }
    // The error is amplified near the saddle (eigenvalue +1: e^t), so no simple a-priori
    // bound is sharp; the tolerance is the Richardson estimate (measured at h and h/2)
    // with 25 % for its O(h) remainder, and the estimate must be the actual error within
    // the same 25 % (4th order in the asymptotic regime), and 16× smaller at h/2.
    let tol = 1.25 * rich + roundoff(1600, 1.0);
    eprintln!(
        "homoclinic: max err {err:.3e} (h), {err_fine:.3e} (h/2); Richardson {rich:.3e}; tol {tol:.3e}"
    );
    assert!(err <= tol, "{err} > {tol}");
    assert!(
        err >= 0.8 * rich,
        "error {err} is not RK4's leading term {rich}"
    );
    assert!(
        err_fine <= 1.25 * err / 16.0,
        "order: {err} → {err_fine} at h/2"
    );
    // H stays 1/6: |ΔH| ≤ |∇H| |e| + |e|² with ∇H = (α − α², α'), plus rounding of H.
    for (i, &(a, v)) in coarse.iter().enumerate() {
        let (ea, ev) = exact(i as f64 * h);
        let grad = (ea - ea * ea).abs() + ev.abs();
        let tol_h = grad * tol + tol * tol + 4.0 * EPS;
        let dh = (energy(a, v) - 1.0 / 6.0).abs();
        assert!(
            dh <= tol_h,
            "t = {}: |H − 1/6| = {dh} > {tol_h}",
            i as f64 * h
        );
    }
}

// ----------------------------------------------------------------------------------------
// Test 6: extreme inputs give finite outputs.
// ----------------------------------------------------------------------------------------

#[test]
fn extreme_waves_and_negative_damping_give_finite_outputs() {
    let mut cases: Vec<(&str, SimSettings, SampleParams)> = Vec::new();
    let sim = settings(1e-3, 20.0);
    for &f in &[1e200, 1e300, f64::MAX] {
        for &phase in &[0.0, std::f64::consts::PI] {
            // Controlled (the law's feed-forward is of the same size) and uncontrolled.
            cases.push((
                "huge F",
                sim.clone(),
                sample(
                    0.5,
                    (2.0, 3.0),
                    wave(f, 15.0, phase, 0.0),
                    ideal(),
                    (0.3, 0.0),
                ),
            ));
            cases.push((
                "huge F, no torque",
                sim.clone(),
                sample(
                    0.5,
                    (2.0, 3.0),
                    wave(f, 15.0, phase, 0.0),
                    no_torque(),
                    (0.3, 0.0),
                ),
            ));
            let mut blind = sample(
                0.5,
                (2.0, 3.0),
                wave(f, 15.0, phase, 0.0),
                ideal(),
                (0.3, 0.0),
            );
            blind.estimate.amplitude = 0.0;
            cases.push(("huge F, unknown to the law", sim.clone(), blind));
        }
    }
    // Negative damping β = −0.5: compensated by k1 = 2 (β + k1 = 1.5 > 0); uncontrolled;
    // unstable closed loop (k1 = k2 = 0) with a capsize threshold of 1e6 and a long run.
    let neg = sample(
        -0.5,
        (2.0, 3.0),
        wave(1.0, 15.0, 0.0, 0.0),
        ideal(),
        (0.3, 0.0),
    );
    cases.push(("β < 0, compensated", sim.clone(), neg));
    let free = sample(
        -0.5,
        (0.0, 0.0),
        wave(0.05, 0.8, 0.0, 0.0),
        no_torque(),
        (0.3, 0.0),
    );
    cases.push(("β < 0, no torque", sim.clone(), free));
    let mut far = settings(1e-2, 200.0);
    far.capsize_threshold = 1e6;
    let unstable = sample(
        -0.5,
        (0.0, 0.0),
        wave(1.0, 15.0, 0.0, 0.0),
        ideal(),
        (0.3, 0.0),
    );
    cases.push(("β + k1 < 0, threshold 1e6", far, unstable));
    for (name, sim, p) in &cases {
        let m = support::simulate::<f64>(sim, &[*p])[0];
        assert_finite(&m, name);
        let m4 = support::simulate::<F64x4>(sim, &[*p])[0];
        assert_eq!(m, m4, "{name}: scalar and SIMD differ");
        let (mr, tr) = support::record(sim, p, 1);
        assert_eq!(m, mr, "{name}: recorded metrics differ");
        for (col, v) in [
            ("alpha", &tr.alpha),
            ("rate", &tr.rate),
            ("u", &tr.u),
            ("omega", &tr.omega),
        ] {
            assert!(
                v.iter().all(|x| x.is_finite()),
                "{name}: trajectory {col} not finite"
            );
        }
        assert!(
            m.run_time <= sim.duration && m.run_time > 0.0,
            "{name}: {m:?}"
        );
        assert!(
            m.capsized || m.diverged || m.run_time == sim.duration,
            "{name}"
        );
        eprintln!(
            "{name}: capsized {} diverged {} run_time {}",
            m.capsized, m.diverged, m.run_time
        );
    }
    let by_name = |n: &str| {
        let (_, s, p) = cases.iter().find(|c| c.0 == n).unwrap();
        support::simulate::<f64>(s, &[*p])[0]
    };
    assert!(by_name("β < 0, compensated").settled);
    assert!(by_name("β < 0, no torque").capsized);
    let far = by_name("β + k1 < 0, threshold 1e6");
    assert!(far.capsized && far.peak_abs_alpha > 1.0, "{far:?}");
}
