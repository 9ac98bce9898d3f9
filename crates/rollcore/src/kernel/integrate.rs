//! Fixed-step classical Runge–Kutta (RK4), generic over the lane type.

use nalgebra::SVector;

use crate::lane::Lane;

/// Roll state (α, α') of one lane of samples.
pub type State<L> = SVector<L, 2>;

/// The right-hand side x' = f(stage, x) of an ODE, evaluated at the RK4 stages.
///
/// `stage` is 0 at t, 1 and 2 at t + h/2, 3 at t + h, so time-dependent inputs can be
/// precomputed once per step. A struct implementing this (rather than a closure) is
/// inlined into the instruction-set-specific kernels (see [`crate::Isa`]).
pub trait Derivative<L, const N: usize> {
    /// x' at stage `stage` and state `x`.
    fn derivative(&mut self, stage: usize, x: &SVector<L, N>) -> SVector<L, N>;
}

impl<L, const N: usize, F: FnMut(usize, &SVector<L, N>) -> SVector<L, N>> Derivative<L, N> for F {
    #[inline(always)]
    fn derivative(&mut self, stage: usize, x: &SVector<L, N>) -> SVector<L, N> {
        self(stage, x)
    }
}

/// One classical RK4 step of size `h` for x' = f(stage, x). Global error is O(h⁴).
#[inline(always)]
pub fn rk4_step<L: Lane, const N: usize>(
    x: &SVector<L, N>,
    h: L,
    f: &mut impl Derivative<L, N>,
) -> SVector<L, N> {
    let half = h * L::splat(0.5);
    // x + k · s per component, in plain loops rather than nalgebra's closure-taking
    // constructors: everything here must inline into the ISA-specific kernels.
    let axpy = |k: &SVector<L, N>, s: L| {
        let mut y = *x;
        for i in 0..N {
            y[i] = x[i] + k[i] * s;
        }
        y
    };
    let k1 = f.derivative(0, x);
    let k2 = f.derivative(1, &axpy(&k1, half));
    let k3 = f.derivative(2, &axpy(&k2, half));
    let k4 = f.derivative(3, &axpy(&k3, h));
    // x + h/6 (k1 + 2 k2 + 2 k3 + k4).
    let mut sum = k1;
    for i in 0..N {
        sum[i] = k1[i] + k4[i] + (k2[i] + k3[i]) * L::splat(2.0);
    }
    axpy(&sum, h / L::splat(6.0))
}

/// The state after a velocity kick: (α, α' + dv).
#[inline(always)]
pub fn kick<L: Lane>(x: &State<L>, dv: L) -> State<L> {
    State::new(x[0], x[1] + dv)
}

/// One kick–RK4–kick step for x' = f(x) + (0, σ ξ(t)) with white noise ξ: α' += `kicks.0`,
/// one RK4 step of the noise-free system, α' += `kicks.1`, where the kicks are
/// σ √(h/2) Z1 and σ √(h/2) Z2 for independent standard normals (Strang splitting of
/// the drift and the diffusion, weak order 2; see [`crate::half_kick`] and
/// docs/rare_events.md §A). With zero kicks it is [`rk4_step`]. The detailed kernel makes
/// the same three moves.
#[inline(always)]
pub fn kick_rk4_kick<L: Lane>(
    x: &State<L>,
    h: L,
    f: &mut impl Derivative<L, 2>,
    kicks: (L, L),
) -> State<L> {
    kick(&rk4_step(&kick(x, kicks.0), h, f), kicks.1)
}

#[cfg(test)]
// Reference values at the digits their sources print.
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    fn decay_error(h: f64) -> f64 {
        // x' = −x from x = 1 over t ∈ [0, 2]: exact e^{−2}.
        let steps = (2.0 / h).round() as usize;
        let mut x = SVector::<f64, 1>::new(1.0);
        for _ in 0..steps {
            x = rk4_step(&x, h, &mut |_, y: &SVector<f64, 1>| -y);
        }
        (x[0] - (-2.0f64).exp()).abs()
    }

    /// The stationary covariance of one kick–RK4–kick step of x'' + c x' + k x = σ ξ,
    /// relative to the exact π S0/(ck) and π S0/c: (Var x_h / Var x − 1, Var v_h / Var v − 1).
    ///
    /// One step is y' = R (y + g √(h/2) Z1) + g √(h/2) Z2 with g = (0, σ), so the
    /// stationary Σ_h solves Σ = R Σ Rᵀ + (h/2)(R g gᵀ Rᵀ + g gᵀ). R and the two noise
    /// columns come from the scheme itself (basis states and unit kicks); the discrete
    /// Lyapunov equation is summed by doubling, Σ = Σ_j R^j W R^jᵀ (2^60 terms).
    fn krk_stationary_error(c: f64, k: f64, h: f64) -> (f64, f64) {
        let mut f = |_: usize, y: &State<f64>| State::new(y[1], -k * y[0] - c * y[1]);
        let mut step = |y: State<f64>, kicks: (f64, f64)| kick_rk4_kick(&y, h, &mut f, kicks);
        let zero = State::new(0.0, 0.0);
        let r0 = step(State::new(1.0, 0.0), (0.0, 0.0));
        let r1 = step(State::new(0.0, 1.0), (0.0, 0.0));
        let rm = nalgebra::Matrix2::new(r0[0], r1[0], r0[1], r1[1]);
        let sigma = 1.0;
        let s = sigma * (0.5 * h).sqrt();
        // Unit kicks at the start and at the end: R e_v and e_v, times the half kick.
        let a = step(zero, (s, 0.0));
        let b = step(zero, (0.0, s));
        let w = a * a.transpose() + b * b.transpose();
        // Doubling: S ← S + P S Pᵀ, P ← P² sums 2^m terms after m rounds.
        let (mut sum, mut p) = (w, rm);
        for _ in 0..60 {
            sum += p * sum * p.transpose();
            p = p * p;
        }
        let (vx, vv) = (sigma * sigma / (2.0 * c * k), sigma * sigma / (2.0 * c));
        (sum[(0, 0)] / vx - 1.0, sum[(1, 1)] / vv - 1.0)
    }

    #[test]
    fn kick_rk4_kick_without_kicks_is_rk4() {
        let mut f = |_: usize, y: &State<f64>| State::new(y[1], -y[0] + y[0] * y[0] - 0.1 * y[1]);
        let x = State::new(0.3, -0.2);
        assert_eq!(
            kick_rk4_kick(&x, 0.05, &mut f, (0.0, 0.0)),
            rk4_step(&x, 0.05, &mut f)
        );
    }

    #[test]
    fn kick_rk4_kick_stationary_variance_converges_at_its_order() {
        // The stationary covariance of the scheme in exact rational arithmetic (sympy:
        // the 2 × 2 discrete Lyapunov equation solved symbolically at each rational h,
        // 20 digits; docs/rare_events.md A.4), as (c, k, h, Var x_h/Var x − 1,
        // Var v_h/Var v − 1). Its series is
        //   Var v: c²h²/3 + (k²/24 − c²k/72 − c⁴/72) h⁴ + O(h⁵),
        //   Var x: k (k − c²) h⁴/24 + (c k²/18 − c³k/48 − k³/(72 c)) h⁵ + O(h⁶),
        // so Var v converges at weak order 2 (errors falling 4× per halving), and Var x
        // 16× per halving, or 32× when c² = k (the h⁴ term vanishes: c = 2, k = 4).
        // The doubling sum is exact to ~1e-15 of the variances, so the relative errors
        // agree with the exact ones to 1e-12 absolute.
        let exact = [
            (
                2.0,
                4.0,
                0.1,
                6.791_445_674_003_270e-6,
                0.013_360_105_261_482_046,
            ),
            (
                2.0,
                4.0,
                0.05,
                2.104_693_667_393_013e-7,
                0.003_334_863_098_599_395,
            ),
            (
                2.0,
                4.0,
                0.025,
                6.545_207_873_435_073e-9,
                0.000_833_424_512_812_511_4,
            ),
            (
                0.2,
                1.0,
                0.1,
                3.396_003_964_606_427e-6,
                0.000_136_850_756_557_779_48,
            ),
            (
                0.2,
                1.0,
                0.05,
                2.314_168_014_347_199e-7,
                0.000_033_571_942_616_168_48,
            ),
            (
                0.2,
                1.0,
                0.025,
                1.504_895_397_884_045e-8,
                8.348_819_657_600_648e-6,
            ),
        ];
        for (i, &(c, k, h, ex_exact, ev_exact)) in exact.iter().enumerate() {
            let (ex, ev) = krk_stationary_error(c, k, h);
            assert!(
                (ex - ex_exact).abs() < 1e-12,
                "c {c} k {k} h {h}: Var x {ex} vs {ex_exact}"
            );
            assert!(
                (ev - ev_exact).abs() < 1e-12,
                "c {c} k {k} h {h}: Var v {ev} vs {ev_exact}"
            );
            if i % 3 > 0 {
                let (ex0, ev0) = krk_stationary_error(c, k, 2.0 * h);
                let rv = ev0 / ev;
                assert!(
                    (3.9..=4.1).contains(&rv),
                    "c {c} k {k} h {h}: Var v ratio {rv}"
                );
                let rx = ex0 / ex;
                let want = if c * c == k { 28.0..=36.0 } else { 14.0..=18.0 };
                assert!(want.contains(&rx), "c {c} k {k} h {h}: Var x ratio {rx}");
            }
            // The leading term of Var v within its next term's size.
            let next = (k * k / 24.0 - c * c * k / 72.0 - c.powi(4) / 72.0).abs() * h.powi(4);
            assert!(
                (ev - c * c * h * h / 3.0).abs() <= 2.0 * next,
                "c {c} k {k} h {h}"
            );
        }
    }

    #[test]
    fn rk4_error_on_exponential_decay_shrinks_16x_when_h_halves() {
        let ratio = decay_error(0.1) / decay_error(0.05);
        assert!((14.0..=18.0).contains(&ratio), "ratio {ratio}");
    }
}
