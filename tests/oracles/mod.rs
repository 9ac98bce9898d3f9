//! Validation of `rollcore` against independent oracles: closed forms, invariants, a Taylor-series reference.

// Every tolerance is derived in a comment from the error of the method (RK4's truncation
// error, linear interpolation's error, IEEE rounding), never tuned to make a test pass.
// Notation: h = dt, N = number of steps, ε = f64::EPSILON = 2⁻⁵², u_r = ε/2.

use crate::support;
use reference::{Reference, Rhs, rk4};
use rollcore::{
    ControlMode, EscapePlant, F64x4, Gains, InitialState, RegularWave, SampleMetrics, SampleParams,
    SettlingBand, SimSettings, UnbalancedMassActuator, saturate,
};

const EPS: f64 = f64::EPSILON;

// ----------------------------------------------------------------------------------------
// Builders
// ----------------------------------------------------------------------------------------

fn wave(amplitude: f64, omega: f64, phase: f64, ramp_time: f64) -> RegularWave {
    RegularWave {
        amplitude,
        omega,
        phase,
        ramp_time,
    }
}

/// A sample whose controller knows the wave exactly (estimate == wave).
fn sample(
    beta: f64,
    (k1, k2): (f64, f64),
    w: RegularWave,
    actuator: UnbalancedMassActuator,
    (alpha, rate): (f64, f64),
) -> SampleParams {
    SampleParams {
        plant: EscapePlant { beta },
        wave: w,
        estimate: w,
        gains: Gains { k1, k2 },
        actuator,
        initial: InitialState { alpha, rate },
        extras: Default::default(),
    }
}

/// The paper's device with ω_max = 10: |u| ≤ 9000, never reached in these tests.
fn ideal() -> UnbalancedMassActuator {
    UnbalancedMassActuator::paper(10.0)
}

/// An actuator that delivers exactly no torque. With ω_max = 1e-200 the maximum torque
/// (90 · 1e-200) · 1e-200 underflows to exactly 0.0 (stronger than the "1e-160 gives
/// ~1e-318" trick: no subnormal ever reaches the plant). Then saturate(c, 0) = ±0 and
/// a + (±0) == a, so the kernel integrates the *uncontrolled* plant (14), bit for bit.
fn no_torque() -> UnbalancedMassActuator {
    let a = UnbalancedMassActuator::paper(1e-200);
    assert_eq!(a.max_torque(), 0.0);
    a
}

fn settings(dt: f64, duration: f64) -> SimSettings {
    let s = SimSettings::new(dt, duration);
    s.validate().expect("valid settings");
    s
}

/// Round-off allowance for a state after `n` RK4 steps: each step rounds the state (and
/// the cancelled wave/α² terms, of size `scale`) at the ε level; the stable closed loops
/// here do not amplify old errors, so they add up at most linearly: n · ε · scale.
fn roundoff(n: u64, scale: f64) -> f64 {
    n as f64 * EPS * scale
}

/// H = α'²/2 + α²/2 − α³/3, conserved by (14) when β = F = u = 0; the saddle has H = 1/6.
fn energy(alpha: f64, rate: f64) -> f64 {
    rate * rate / 2.0 + alpha * alpha / 2.0 - alpha * alpha * alpha / 3.0
}

fn assert_finite(m: &SampleMetrics, what: &str) {
    let fields = [
        ("peak_abs_alpha", m.peak_abs_alpha),
        ("rms_alpha", m.rms_alpha),
        ("saturated_fraction", m.saturated_fraction),
        ("peak_omega", m.peak_omega),
        ("control_effort", m.control_effort),
        ("run_time", m.run_time),
        ("final_alpha", m.final_alpha),
        ("final_rate", m.final_rate),
        ("capsize_time", m.capsize_time.unwrap_or(0.0)),
        ("settling_time", m.settling_time.unwrap_or(0.0)),
    ];
    for (name, v) in fields {
        assert!(v.is_finite(), "{what}: {name} = {v} is not finite: {m:?}");
    }
}

// ----------------------------------------------------------------------------------------
// Oracle 1: closed form of the closed loop (16), α'' + c α' + w2 α = 0, any derivative.
// ----------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
pub(crate) enum Oscillator {
    /// α = Re(C e^{st}), s = −σ + iω_d, C = cr + i ci.
    Under {
        sigma: f64,
        wd: f64,
        cr: f64,
        ci: f64,
    },
    /// α = (c1 + c2 t) e^{st}.
    Critical { s: f64, c1: f64, c2: f64 },
    /// α = c1 e^{s1 t} + c2 e^{s2 t}.
    Over { s1: f64, s2: f64, c1: f64, c2: f64 },
}

impl Oscillator {
    /// The solution of α'' + c α' + w2 α = 0 with α(0) = a0, α'(0) = r0 (c > 0, w2 > 0).
    fn new(c: f64, w2: f64, a0: f64, r0: f64) -> Self {
        assert!(c > 0.0 && w2 > 0.0);
        let disc = c * c - 4.0 * w2;
        if disc < 0.0 {
            let (sigma, wd) = (c / 2.0, (-disc).sqrt() / 2.0);
            // e^{−σt}(a0 cos ω_d t + b sin ω_d t) = Re((a0 − i b) e^{st}); α'(0) = −σ a0 + b ω_d.
            let b = (r0 + sigma * a0) / wd;
            Self::Under {
                sigma,
                wd,
                cr: a0,
                ci: -b,
            }
        } else if disc == 0.0 {
            let s = -c / 2.0;
            Self::Critical {
                s,
                c1: a0,
                c2: r0 - s * a0,
            }
        } else {
            // The larger-magnitude root first, the other from s1 s2 = w2 (no cancellation).
            let s2 = (-c - disc.sqrt()) / 2.0;
            let s1 = w2 / s2;
            let c1 = (r0 - s2 * a0) / (s1 - s2);
            Self::Over {
                s1,
                s2,
                c1,
                c2: a0 - c1,
            }
        }
    }

    /// Closed loop (16) of a sample: c = β + k1, w2 = 1 + k2, from its initial state.
    pub(crate) fn of(p: &SampleParams) -> Self {
        Self::new(
            p.plant.beta + p.gains.k1,
            1.0 + p.gains.k2,
            p.initial.alpha,
            p.initial.rate,
        )
    }

    /// The k-th time derivative α^(k)(t).
    fn d(&self, k: u32, t: f64) -> f64 {
        match *self {
            Self::Under { sigma, wd, cr, ci } => {
                let (mut pr, mut pi) = (cr, ci);
                for _ in 0..k {
                    (pr, pi) = (-sigma * pr - wd * pi, wd * pr - sigma * pi);
                }
                (-sigma * t).exp() * (pr * (wd * t).cos() - pi * (wd * t).sin())
            }
            Self::Critical { s, c1, c2 } => {
                let tail = if k == 0 {
                    0.0
                } else {
                    k as f64 * s.powi(k as i32 - 1) * c2
                };
                (s * t).exp() * (s.powi(k as i32) * (c1 + c2 * t) + tail)
            }
            Self::Over { s1, s2, c1, c2 } => {
                c1 * s1.powi(k as i32) * (s1 * t).exp() + c2 * s2.powi(k as i32) * (s2 * t).exp()
            }
        }
    }

    /// Leading RK4 global error of component `j` (0: α, 1: α') at time t for step h.
    ///
    /// For a linear autonomous system x' = A x one RK4 step is R(hA) with
    /// R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 = e^z (1 − z⁵/120 + z⁶/144 + O(z⁷)). Everything
    /// commutes with A, so after N steps (t = N h) the error is
    /// R(hA)^N x0 − e^{tA} x0 = −(t h⁴/120) [x⁽⁵⁾(t) − (5h/6) x⁽⁶⁾(t)] + O(t h⁶ x⁽⁷⁾, t² h⁸).
    fn rk4_error(&self, j: u32, t: f64, h: f64) -> f64 {
        -(t * h.powi(4) / 120.0) * (self.d(5 + j, t) - (5.0 * h / 6.0) * self.d(6 + j, t))
    }
}

/// The forced linear oscillator α'' + c α' + w2 α = F sin(Ω t + φ), from (a0, r0): the
/// closed loop when the controller ignores the wave (F̂ = 0) but still cancels α².
fn forced_closed_form(
    c: f64,
    w2: f64,
    (f, om, ph): (f64, f64, f64),
    (a0, r0): (f64, f64),
) -> impl Fn(u32, f64) -> f64 {
    // Particular solution Im(F e^{i(Ωt+φ)} / D), D = w2 − Ω² + i c Ω; derivatives bring (iΩ)^k.
    let (dr, di) = (w2 - om * om, c * om);
    let den = dr * dr + di * di;
    let (qr, qi) = (f * dr / den, -f * di / den); // F / D
    let part = move |k: u32, t: f64| {
        let (mut pr, mut pi) = (qr, qi);
        for _ in 0..k {
            (pr, pi) = (-om * pi, om * pr);
        }
        let (s, co) = (om * t + ph).sin_cos();
        pr * s + pi * co // Im((pr + i pi)(co + i s))
    };
    let hom = Oscillator::new(c, w2, a0 - part(0, 0.0), r0 - part(1, 0.0));
    move |k, t| part(k, t) + hom.d(k, t)
}

#[test]
fn closed_form_oracle_satisfies_its_ode_and_initial_state() {
    // Self-check of the oracle before it judges the kernel: residual of (16) and of its
    // derivatives, relative to the size of the terms, at the ε level.
    for &(c, w2) in &[(0.6, 4.0), (4.0, 4.0), (6.0, 4.0), (1.5, 1.0)] {
        for &(a0, r0) in &[(0.3, 0.0), (-0.2, 0.5), (0.0, 1.0)] {
            let o = Oscillator::new(c, w2, a0, r0);
            assert!((o.d(0, 0.0) - a0).abs() <= 4.0 * EPS, "{o:?}");
            assert!((o.d(1, 0.0) - r0).abs() <= 16.0 * EPS, "{o:?}");
            for i in 0..50 {
                let t = 0.2 * i as f64;
                for k in 0..6 {
                    let (a, b, cc) = (o.d(k, t), o.d(k + 1, t), o.d(k + 2, t));
                    let scale = cc.abs() + (c * b).abs() + (w2 * a).abs() + 1e-300;
                    let res = cc + c * b + w2 * a;
                    assert!(res.abs() <= 64.0 * EPS * scale, "{o:?} k={k} t={t}: {res}");
                }
            }
        }
    }
}

mod dynamics;
mod metrics;
pub(crate) use metrics::check_settling;
mod reference;
mod regimes;
mod summaries;
