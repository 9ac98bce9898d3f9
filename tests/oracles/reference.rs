//! References that share no code with rollcore: the roll equation written here from the
//! paper, solved by a Taylor-series method, and classical RK4 written here from Kutta's tableau.
//!
//! The Taylor method. On a step from t0 the solution is α(t0 + s) = Σ_k a_k s^k. Put this
//! into α'' = −β α' − w2 α + q α² + m(t) + u. Matching the powers of s gives the
//! coefficients one after another:
//!
//!   (k + 1)(k + 2) a_{k+2} = −β (k + 1) a_{k+1} − w2 a_k + q (a²)_k + m_k + u δ_{k0},
//!   (a²)_k = Σ_{j ≤ k} a_j a_{k−j}.
//!
//! The forcing's coefficients m_k are exact. F sin(Ω t + φ) has m_k = F Ω^k / k! ·
//! sin(θ0 + k π/2), with θ0 = Ω t0 + φ. The ramp r(t) = 3x² − 2x³, x = t / T, is a cubic
//! in s, and its product with the sine is a finite convolution. A step never crosses
//! t = T, where r stops being analytic.
//!
//! Step size (Jorba & Zou 2005, "A software package for the numerical integration of
//! ODEs by means of high-order Taylor methods"). The coefficients estimate the radius of
//! convergence ρ ≈ min_{k ∈ {P−1, P}} (S / |a_k|)^{1/k}, with S = max(1, |α|, |α'|). With
//! h = ρ / e² the terms fall like e^{−2k}. The first neglected term, a_{P+1} h^{P+1}, is then
//! ≈ S e^{−2(P+1)} = 1e-27 S at P = 30, far below rounding. So the reference's error is
//! its rounding. Each step evaluates a sum of decreasing terms (a few ε S). Over the run
//! that error is carried by the flow like any other. The tests check the reference on
//! closed forms, on its own ODE residual, and against a second run with other steps and
//! order.

/// The right-hand side α'' = −β α' − w2 α + q α² + F r(t) sin(Ω t + φ) + u.
///
/// The roll equation (14) is w2 = q = 1 (uncontrolled when u = 0, saturated at a constant
/// torque u = ±u_max). The linear oscillator of the closed forms is q = 0.
#[derive(Debug, Clone, Copy)]
pub struct Rhs {
    pub beta: f64,
    pub w2: f64,
    pub q: f64,
    pub f: f64,
    pub omega: f64,
    pub phase: f64,
    /// Ramp-in time T (0: none).
    pub ramp: f64,
    /// A constant torque u.
    pub torque: f64,
}

impl Rhs {
    /// The roll equation (14) with the wave F sin(Ω t + φ) and no torque.
    pub fn escape(beta: f64, f: f64, omega: f64, phase: f64) -> Self {
        Self {
            beta,
            w2: 1.0,
            q: 1.0,
            f,
            omega,
            phase,
            ramp: 0.0,
            torque: 0.0,
        }
    }

    /// Smoothstep ramp 3x² − 2x³, x = min(t / T, 1).
    pub fn ramp_at(&self, t: f64) -> f64 {
        if self.ramp > 0.0 && t < self.ramp {
            let x = t / self.ramp;
            x * x * (3.0 - 2.0 * x)
        } else {
            1.0
        }
    }

    /// The wave moment F r(t) sin(Ω t + φ) (the platform's sine).
    pub fn moment(&self, t: f64) -> f64 {
        self.f * self.ramp_at(t) * (self.omega * t + self.phase).sin()
    }

    /// α'' at (t, α, α'). The terms are added in the order the paper writes (14), so that
    /// with q = w2 = 1 every product by 1 is exact.
    pub fn accel(&self, t: f64, a: f64, r: f64) -> f64 {
        -(self.beta * r) - self.w2 * a + self.q * (a * a) + self.moment(t) + self.torque
    }

    /// The forcing's Taylor coefficients at t0, m_0..=m_n: F Σ_j r_j c_{k−j}.
    fn forcing(&self, t0: f64, m: &mut [f64]) {
        let n = m.len();
        let (s, c) = (self.omega * t0 + self.phase).sin_cos();
        let cycle = [s, c, -s, -c];
        let mut sine = vec![0.0; n];
        let mut p = 1.0; // Ω^k / k!
        for (k, x) in sine.iter_mut().enumerate() {
            if k > 0 {
                p *= self.omega / k as f64;
            }
            *x = p * cycle[k % 4];
        }
        // The ramp as a polynomial in s: x = x0 + d s.
        let ramp: Vec<f64> = if self.ramp > 0.0 && t0 < self.ramp {
            let (x0, d) = (t0 / self.ramp, 1.0 / self.ramp);
            vec![
                3.0 * x0 * x0 - 2.0 * x0 * x0 * x0,
                6.0 * x0 * d - 6.0 * x0 * x0 * d,
                3.0 * d * d - 6.0 * x0 * d * d,
                -2.0 * d * d * d,
            ]
        } else {
            vec![1.0]
        };
        for (k, mk) in m.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (j, rj) in ramp.iter().enumerate().take(k + 1) {
                acc += rj * sine[k - j];
            }
            *mk = self.f * acc;
        }
    }
}

const EPS: f64 = f64::EPSILON;

/// One Taylor step: the coefficients of α about t0 and of the two columns of the
/// fundamental matrix Φ (the variational equation δ'' = −β δ' + ∂α''/∂α δ, from (1, 0)
/// and (0, 1)).
#[derive(Debug, Clone)]
pub struct Segment {
    pub t0: f64,
    pub h: f64,
    pub a: Vec<f64>,
    pub phi: [Vec<f64>; 2],
}

/// Value and first two derivatives of Σ c_k s^k (Horner).
fn eval(c: &[f64], s: f64) -> (f64, f64, f64) {
    let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
    for &ck in c.iter().rev() {
        d2 = d2 * s + 2.0 * d1;
        d1 = d1 * s + v;
        v = v * s + ck;
    }
    (v, d1, d2)
}

impl Segment {
    /// (α, α', α'') at t in [t0, t0 + h].
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        eval(&self.a, t - self.t0)
    }

    /// Φ(t, t0_run) at t, as [[∂α/∂α0, ∂α/∂α'0], [∂α'/∂α0, ∂α'/∂α'0]].
    pub fn phi_at(&self, t: f64) -> [[f64; 2]; 2] {
        let (p0, d0, _) = eval(&self.phi[0], t - self.t0);
        let (p1, d1, _) = eval(&self.phi[1], t - self.t0);
        [[p0, p1], [d0, d1]]
    }
}

/// The Taylor-series solution of an [`Rhs`] from (α0, α'0) at t = 0.
#[derive(Debug, Clone)]
pub struct Reference {
    pub rhs: Rhs,
    pub segments: Vec<Segment>,
    /// The first time α reaches `level` from below, if it does before the end.
    pub crossing: Option<f64>,
}

/// A sampled controller: its period and its law u(t_k, α, α').
type SampledLaw<'a> = (f64, &'a dyn Fn(f64, f64, f64) -> f64);

/// Order and step factor of the reference runs (see the module comment).
pub const ORDER: usize = 30;
pub const STEP_FACTOR: f64 = 0.135_335_283_236_612_7; // e^{−2}

impl Reference {
    /// Integrates to `t_end`, or until α passes `stop` (the segment holding the passage
    /// is kept). `crossing` is the first time α = `level` (≤ stop).
    pub fn solve(rhs: Rhs, x0: (f64, f64), t_end: f64, level: f64, stop: f64) -> Self {
        Self::solve_with(rhs, x0, t_end, level, stop, ORDER, STEP_FACTOR)
    }

    /// As [`Reference::solve`] with order `p` and step factor `factor` (h = factor · ρ).
    pub fn solve_with(
        rhs: Rhs,
        x0: (f64, f64),
        t_end: f64,
        level: f64,
        stop: f64,
        p: usize,
        factor: f64,
    ) -> Self {
        Self::integrate(rhs, x0, t_end, level, stop, p, factor, None)
    }

    /// Under a sampled controller: the torque is `law(t_k, α(t_k), α'(t_k))`, held over
    /// [t_k, t_k + period), t_k = k · period. No step crosses a t_k.
    pub fn solve_sampled(
        rhs: Rhs,
        x0: (f64, f64),
        t_end: f64,
        period: f64,
        law: &dyn Fn(f64, f64, f64) -> f64,
    ) -> Self {
        Self::integrate(
            rhs,
            x0,
            t_end,
            1.0,
            f64::INFINITY,
            ORDER,
            STEP_FACTOR,
            Some((period, law)),
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn integrate(
        mut rhs: Rhs,
        x0: (f64, f64),
        t_end: f64,
        level: f64,
        stop: f64,
        p: usize,
        factor: f64,
        sampled: Option<SampledLaw<'_>>,
    ) -> Self {
        let base = rhs;
        let mut next_hold = 0u64;
        let mut segments = Vec::new();
        let (mut t, mut a0, mut r0) = (0.0, x0.0, x0.1);
        let mut phi0 = [[1.0, 0.0], [0.0, 1.0]];
        let mut crossing = None;
        let mut m = vec![0.0; p + 1];
        while t < t_end {
            // The end of this step's hold, if a sampled controller holds the torque.
            let mut hold_end = f64::INFINITY;
            if let Some((period, law)) = sampled {
                if t >= next_hold as f64 * period {
                    rhs.torque = law(t, a0, r0);
                    next_hold += 1;
                }
                hold_end = next_hold as f64 * period;
            }
            rhs.forcing(t, &mut m);
            let mut a = vec![0.0; p + 1];
            let mut ph = [vec![0.0; p + 1], vec![0.0; p + 1]];
            a[0] = a0;
            a[1] = r0;
            for (j, col) in ph.iter_mut().enumerate() {
                col[0] = phi0[0][j];
                col[1] = phi0[1][j];
            }
            for k in 0..=p - 2 {
                let sq: f64 = (0..=k).map(|j| a[j] * a[k - j]).sum();
                let u = if k == 0 { rhs.torque } else { 0.0 };
                let kk = (k + 1) as f64;
                a[k + 2] = (-rhs.beta * kk * a[k + 1] - rhs.w2 * a[k] + rhs.q * sq + m[k] + u)
                    / (kk * (kk + 1.0));
                for col in ph.iter_mut() {
                    // (∂α''/∂α · δ)_k = −w2 δ_k + 2 q (α δ)_k.
                    let ad: f64 = (0..=k).map(|j| a[j] * col[k - j]).sum();
                    col[k + 2] = (-rhs.beta * kk * col[k + 1] - rhs.w2 * col[k] + 2.0 * rhs.q * ad)
                        / (kk * (kk + 1.0));
                }
            }
            let scale = 1f64.max(a0.abs()).max(r0.abs());
            let rho = [p - 1, p]
                .iter()
                .filter(|&&k| a[k] != 0.0)
                .map(|&k| (scale / a[k].abs()).powf(1.0 / k as f64))
                .fold(f64::INFINITY, f64::min);
            let mut h = (factor * rho).min(0.25).min(t_end - t);
            if rhs.ramp > t && rhs.ramp < t + h {
                h = rhs.ramp - t;
            }
            let to_hold = hold_end - t;
            if to_hold <= h {
                h = to_hold;
            }
            let seg = Segment {
                t0: t,
                h,
                a,
                phi: ph,
            };
            if crossing.is_none() {
                crossing = first_root(&seg, level);
            }
            let (a1, r1, _) = seg.at(t + h);
            phi0 = seg.phi_at(t + h);
            // The last step ends exactly at t_end, a held step exactly at its hold's end.
            t = if h == to_hold {
                hold_end
            } else if h == t_end - t {
                t_end
            } else {
                t + h
            };
            a0 = a1;
            r0 = r1;
            segments.push(seg);
            if !(a0.is_finite() && r0.is_finite()) {
                panic!("the reference left the finite range at t = {t}");
            }
            if a0 > stop {
                break;
            }
        }
        Self {
            rhs: base,
            segments,
            crossing,
        }
    }

    fn segment(&self, t: f64) -> &Segment {
        let i = self.segments.partition_point(|s| s.t0 <= t);
        let seg = &self.segments[i.saturating_sub(1)];
        assert!(
            t <= seg.t0 + seg.h * (1.0 + 1e-12) + 1e-300,
            "t = {t} is beyond the reference's end"
        );
        seg
    }

    /// (α, α') at t.
    pub fn state(&self, t: f64) -> (f64, f64) {
        let (a, r, _) = self.segment(t).at(t);
        (a, r)
    }

    /// α'' at t (the polynomial's, equal to the right-hand side's to rounding).
    pub fn accel(&self, t: f64) -> f64 {
        self.segment(t).at(t).2
    }

    /// The fundamental matrix Φ(t, 0).
    pub fn phi(&self, t: f64) -> [[f64; 2]; 2] {
        self.segment(t).phi_at(t)
    }

    /// Where the reference ends.
    pub fn end(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t0 + s.h)
    }

    /// Bound on the rounding each step adds to the state at its end, summed over the
    /// steps up to `t`: an evaluation Σ c_k s^k by Horner rounds within
    /// γ_{2(P+1)} Σ |c_k| s^k, and the coefficients themselves carry at most a relative
    /// (P + 1) ε from the recurrence: 3 (P + 1) ε Σ (|a_k| h^k + k |a_k| h^{k−1}) per step.
    /// The flow then carries each step's share: multiply by a bound on ‖Φ(t, s)‖.
    pub fn rounding(&self, t: f64) -> f64 {
        self.segments
            .iter()
            .take_while(|s| s.t0 < t)
            .map(|s| {
                let p = s.a.len() as f64;
                let (mut sum, mut pw) = (0.0, 1.0);
                for (k, &ak) in s.a.iter().enumerate() {
                    sum += ak.abs() * pw * (1.0 + k as f64 / s.h);
                    pw *= s.h;
                }
                3.0 * p * EPS * sum
            })
            .sum()
    }

    /// max over grid points s ≤ t of ‖Φ(t, s)‖∞ = ‖Φ(t) Φ(s)⁻¹‖∞ (det Φ(s) = e^{−β s}),
    /// on a grid of `dt` up to `t_end`: the growth of a perturbation made at s by t.
    pub fn growth(&self, t_end: f64, dt: f64) -> f64 {
        let n = (t_end / dt).floor() as usize;
        let phi: Vec<[[f64; 2]; 2]> = (0..=n).map(|i| self.phi(i as f64 * dt)).collect();
        let mut g: f64 = 1.0;
        for (i, p) in phi.iter().enumerate() {
            for (j, q) in phi.iter().enumerate().take(i + 1) {
                let e = (self.rhs.beta * j as f64 * dt).exp();
                let inv = [[q[1][1] * e, -q[0][1] * e], [-q[1][0] * e, q[0][0] * e]];
                let m = |r: usize, c: usize| p[r][0] * inv[0][c] + p[r][1] * inv[1][c];
                let norm = (m(0, 0).abs() + m(0, 1).abs()).max(m(1, 0).abs() + m(1, 1).abs());
                g = g.max(norm);
            }
        }
        g
    }
}

/// The first s in [0, h] with α(t0 + s) = level, approached from below, by scanning 64
/// sub-intervals and bisecting the first sign change.
fn first_root(seg: &Segment, level: f64) -> Option<f64> {
    let g = |s: f64| eval(&seg.a, s).0 - level;
    let mut lo = 0.0;
    if g(lo) >= 0.0 {
        return None;
    }
    for i in 1..=64 {
        let hi = seg.h * i as f64 / 64.0;
        if g(hi) >= 0.0 {
            let (mut a, mut b) = (lo, hi);
            for _ in 0..200 {
                let mid = 0.5 * (a + b);
                if mid <= a || mid >= b {
                    break;
                }
                if g(mid) >= 0.0 { b = mid } else { a = mid }
            }
            return Some(seg.t0 + 0.5 * (a + b));
        }
        lo = hi;
    }
    None
}

/// Bound on |kernel moment − [`Rhs::moment`] (the kernel's rotated wave)| at t.
///
/// The kernel re-anchors sin and cos of Ω t + φ from libm every 512 steps and rotates them
/// by Ω h/2 at each half step in between: at most 1024 rotations. One rotation rounds two
/// products and a sum per component, ≤ 2 u_r √2 ≤ 1.5 ε. Its coefficients cos and sin of
/// the rounded angle are each within an ulp (≤ 2 ε together). That is ≤ 3.5 ε per
/// rotation, and 1024 of them stay below 4 · 1024 ε. Each direct sine (the anchor's and
/// ours) is within an ulp of the exact sine of a rounded argument, itself within
/// ε (|Ω t| + |Ω t + φ|) of Ω t + φ. The products by F and the ramp add a few roundings.
/// While the ramp runs, the kernel's x = t · (1/T) and ours x = t / T differ by ≤ 1 ulp.
/// The smoothstep's relative sensitivity x r'(x) / r(x) = (6 − 6x) / (3 − 2x) is ≤ 2, and
/// its evaluation rounds 3 times: 6 ε in all.
pub fn moment_error(rhs: &Rhs, t: f64) -> f64 {
    let arg = (rhs.omega * t).abs() + (rhs.omega * t + rhs.phase).abs();
    let ramp = if rhs.ramp > 0.0 && t < rhs.ramp {
        6.0
    } else {
        0.0
    };
    rhs.f * (4.0 * 1024.0 + 2.0 * arg + 4.0 + ramp) * EPS
}

/// RK4 as [`rk4`] under a sampled controller: at the steps n that are multiples of
/// `hold` the torque becomes `law(t_n, α_n, α'_n)` and is held until the next.
pub fn rk4_held(
    rhs: &Rhs,
    x0: (f64, f64),
    h: f64,
    steps: u64,
    hold: u64,
    law: &dyn Fn(f64, f64, f64) -> f64,
) -> Vec<(f64, f64)> {
    let mut r = *rhs;
    let mut x = x0;
    let mut out = vec![x];
    for n in 0..steps {
        if n.is_multiple_of(hold) {
            r.torque = law(n as f64 * h, x.0, x.1);
        }
        x = *rk4_from(&r, x, h, 1, f64::INFINITY, n)
            .last()
            .expect("a step");
        out.push(x);
    }
    out
}

/// Classical RK4 (Kutta 1901: c = (0, 1/2, 1/2, 1), b = (1, 2, 2, 1)/6) of an [`Rhs`] from
/// (α0, α'0): every state (α_n, α'_n) at t_n = n h, up to the first α above `stop`.
///
/// The sums are written as x + (h/6)(k1 + k4 + 2 (k2 + k3)) with h/2 = h · 0.5, the
/// textbook tableau in one fixed order.
pub fn rk4(rhs: &Rhs, x0: (f64, f64), h: f64, steps: u64, stop: f64) -> Vec<(f64, f64)> {
    rk4_from(rhs, x0, h, steps, stop, 0)
}

/// [`rk4`] from step `first` (t = first · h) on.
fn rk4_from(
    rhs: &Rhs,
    x0: (f64, f64),
    h: f64,
    steps: u64,
    stop: f64,
    first: u64,
) -> Vec<(f64, f64)> {
    let f = |t: f64, (a, r): (f64, f64)| (r, rhs.accel(t, a, r));
    let half = h * 0.5;
    let mut x = x0;
    let mut out = vec![x];
    for n in first..first + steps {
        let t = n as f64 * h;
        let k1 = f(t, x);
        let k2 = f(t + half, (x.0 + k1.0 * half, x.1 + k1.1 * half));
        let k3 = f(t + half, (x.0 + k2.0 * half, x.1 + k2.1 * half));
        let k4 = f(t + h, (x.0 + k3.0 * h, x.1 + k3.1 * h));
        let w = h / 6.0;
        x = (
            x.0 + (k1.0 + k4.0 + (k2.0 + k3.0) * 2.0) * w,
            x.1 + (k1.1 + k4.1 + (k2.1 + k3.1) * 2.0) * w,
        );
        out.push(x);
        if x.0 > stop {
            break;
        }
    }
    out
}

// ----------------------------------------------------------------------------------------
// The references checked before they judge the kernel
// ----------------------------------------------------------------------------------------

#[cfg(test)]
mod checks {
    use super::super::forced_closed_form;
    use super::*;

    /// Growth on a grid of dt, with (1 + 2 dt) for the points between (‖A(t)‖ ≤ 2 here).
    fn growth(r: &Reference, t_end: f64, dt: f64) -> f64 {
        r.growth(t_end, dt) * (1.0 + 2.0 * dt)
    }

    #[test]
    fn taylor_reference_follows_the_forced_linear_oscillator() {
        // α'' + 1.2 α' + 4 α = 0.2 sin(3t + 0.7) from (0.1, −0.2): q = 0, closed form.
        let rhs = Rhs {
            beta: 1.2,
            w2: 4.0,
            q: 0.0,
            ..Rhs::escape(0.0, 0.2, 3.0, 0.7)
        };
        let x0 = (0.1, -0.2);
        let t_end = 40.0;
        let r = Reference::solve(rhs, x0, t_end, 10.0, 10.0);
        let exact = forced_closed_form(1.2, 4.0, (0.2, 3.0, 0.7), x0);
        let g = growth(&r, t_end, 0.1);
        // Each step's rounding, carried by the flow (≤ g), plus the closed form's own
        // rounding (a few terms of size ≤ 1: 16 ε).
        let tol = g * r.rounding(t_end) + 16.0 * f64::EPSILON;
        let mut worst: f64 = 0.0;
        for i in 0..=800 {
            let t = 0.05 * i as f64;
            let (a, v) = r.state(t);
            worst = worst
                .max((a - exact(0, t)).abs())
                .max((v - exact(1, t)).abs());
        }
        eprintln!(
            "forced linear oscillator: {} steps, max err {worst:.2e} ≤ {tol:.2e} (growth {g:.2})",
            r.segments.len()
        );
        assert!(worst <= tol);
    }

    #[test]
    fn taylor_reference_follows_the_homoclinic_orbit_and_keeps_the_energy() {
        // β = F = u = 0 from (−1/2, 0): α(t) = 1 − (3/2) sech²(t/2), up to t = 8 (after
        // that the approach to the saddle amplifies rounding by e^t).
        let rhs = Rhs::escape(0.0, 0.0, 1.0, 0.0);
        let t_end = 8.0;
        let r = Reference::solve(rhs, (-0.5, 0.0), t_end, 10.0, 10.0);
        let g = growth(&r, t_end, 0.05);
        let tol = g * r.rounding(t_end) + 16.0 * f64::EPSILON;
        let mut worst: f64 = 0.0;
        for i in 0..=160 {
            let t = 0.05 * i as f64;
            let s = 1.0 / (t / 2.0).cosh();
            let (ea, ev) = (1.0 - 1.5 * s * s, 1.5 * s * s * (t / 2.0).tanh());
            let (a, v) = r.state(t);
            worst = worst.max((a - ea).abs()).max((v - ev).abs());
        }
        eprintln!("homoclinic: max err {worst:.2e} ≤ {tol:.2e} (growth {g:.3e})");
        assert!(worst <= tol);

        // A bounded orbit (H = 1/12) for 60 time units: H is conserved to the state's
        // rounding times |∇H| = |α − α²| + |α'| ≤ 1 on it, plus H's own rounding.
        let t_end = 60.0;
        let r = Reference::solve(rhs, (0.5, 0.0), t_end, 10.0, 10.0);
        let g = growth(&r, t_end, 0.25);
        let tol = g * r.rounding(t_end) + 4.0 * f64::EPSILON;
        let h0 = super::super::energy(0.5, 0.0);
        let mut drift: f64 = 0.0;
        for i in 0..=1200 {
            let (a, v) = r.state(0.05 * i as f64);
            drift = drift.max((super::super::energy(a, v) - h0).abs());
        }
        eprintln!("energy over 60: drift {drift:.2e} ≤ {tol:.2e} (growth {g:.2})");
        assert!(drift <= tol);
    }

    #[test]
    fn taylor_reference_satisfies_its_ode_with_wave_ramp_torque_and_alpha_squared() {
        // Every term of the right-hand side at once, up to past the capsize: the
        // polynomial of each step satisfies α'' = rhs(t, α, α') at s = 0, h/3, 2h/3, h.
        // Rounding: the α'' Horner sum (γ_{2P} Σ k(k−1)|a_k| s^{k−2}) and the terms of the
        // right-hand side (a few ε each, 8 ε in all); truncation: the first missing
        // coefficient of α'', ≈ (P + 1) P |a_{P+1}| s^{P−1} ≤ P² S e^{−2(P+1)} / s² by the
        // step rule (S = max(1, |α|, |α'|)).
        let rhs = Rhs {
            ramp: 2.5,
            torque: 0.01,
            ..Rhs::escape(0.1, 0.3, 0.85, 0.4)
        };
        let r = Reference::solve(rhs, (0.2, 0.0), 30.0, 1.0, 1.5);
        assert!(r.crossing.is_some(), "premise: it capsizes");
        let p = ORDER as f64;
        let mut checked = 0;
        for seg in &r.segments {
            for j in 0..4 {
                let s = seg.h * j as f64 / 3.0;
                let (a, v, acc) = seg.at(seg.t0 + s);
                let t = seg.t0 + s;
                let terms = (rhs.beta * v).abs()
                    + a.abs()
                    + a * a
                    + rhs.moment(t).abs()
                    + rhs.torque.abs()
                    + acc.abs();
                let mut horner = 0.0;
                for (k, &ak) in seg.a.iter().enumerate().skip(2) {
                    horner += (k * (k - 1)) as f64 * ak.abs() * s.powi(k as i32 - 2);
                }
                let scale = 1f64.max(seg.a[0].abs()).max(seg.a[1].abs());
                let trunc = if s > 0.0 {
                    p * p * scale * (-2.0 * (p + 1.0)).exp() / (s * s)
                } else {
                    0.0
                };
                let tol = 2.0 * p * EPS * horner + 8.0 * EPS * terms + trunc;
                let res = acc - rhs.accel(t, a, v);
                assert!(
                    res.abs() <= tol,
                    "t = {t}: residual {res:e} > {tol:e} (α = {a})"
                );
                checked += 1;
            }
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn taylor_reference_fundamental_matrix_is_the_derivative_of_the_flow() {
        // Φ(t) e_j against central differences of two runs from x0 ± δ e_j, near resonance
        // to t = 30 (no capsize there from rest at phase 0). Central differences err by
        // ≤ δ² |∂³x/∂x0³| / 6 and by the runs' rounding / δ; with δ = 1e-5 both are below
        // 1e-6 of ‖Φ‖ here (‖Φ‖ ≤ 50, third derivatives ≤ ‖Φ‖³ t): the check asks 1e-4.
        let rhs = Rhs::escape(0.1, 0.09, 0.85, 0.0);
        let (x0, t_end, d) = ((0.0, 0.0), 30.0, 1e-5);
        let r = Reference::solve(rhs, x0, t_end, 10.0, 10.0);
        for j in 0..2 {
            let shift = |s: f64| {
                if j == 0 {
                    (x0.0 + s, x0.1)
                } else {
                    (x0.0, x0.1 + s)
                }
            };
            let plus = Reference::solve(rhs, shift(d), t_end, 10.0, 10.0);
            let minus = Reference::solve(rhs, shift(-d), t_end, 10.0, 10.0);
            for i in 0..=60 {
                let t = 0.5 * i as f64;
                let phi = r.phi(t);
                let (pa, pv) = plus.state(t);
                let (ma, mv) = minus.state(t);
                let fd = [(pa - ma) / (2.0 * d), (pv - mv) / (2.0 * d)];
                let norm = phi[0][j].abs().max(phi[1][j].abs()).max(1.0);
                for (row, &f) in fd.iter().enumerate() {
                    assert!(
                        (phi[row][j] - f).abs() <= 1e-4 * norm,
                        "t = {t}: Φ[{row}][{j}] = {} vs {f}",
                        phi[row][j]
                    );
                }
            }
        }
    }

    #[test]
    fn rk4_written_here_is_fourth_order_against_the_taylor_reference() {
        // The forced escape near resonance that survives (phase 0), h = 0.02 → 0.01: the
        // sup error over 30 time units falls 16× within [14, 18] (see
        // regimes::check_fourth_order for the slack).
        let rhs = Rhs::escape(0.1, 0.09, 0.85, 0.0);
        let r = Reference::solve(rhs, (0.0, 0.0), 30.0, 1.0, 2.0);
        let err = |h: f64| {
            let xs = rk4(
                &rhs,
                (0.0, 0.0),
                h,
                (30.0 / h).round() as u64,
                f64::INFINITY,
            );
            xs.iter()
                .enumerate()
                .map(|(i, &(a, v))| {
                    let (ea, ev) = r.state(i as f64 * h);
                    (a - ea).abs().max((v - ev).abs())
                })
                .fold(0.0, f64::max)
        };
        let (e1, e2) = (err(0.02), err(0.01));
        eprintln!("RK4 written here: {e1:.3e} → {e2:.3e}, ratio {}", e1 / e2);
        assert!((14.0..=18.0).contains(&(e1 / e2)), "ratio {}", e1 / e2);
    }
}
