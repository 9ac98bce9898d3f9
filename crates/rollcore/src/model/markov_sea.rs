//! A Markov sea: the wave moment as the output of a linear shaping filter driven by white
//! noise, fitted to the Pierson–Moskowitz or JONSWAP spectrum, its state advanced exactly.
//!
//! **The filter.** At ω_p = 1 and m0 = 1 the fitted filter is a cascade of n/2
//! second-order sections with j zeros at the origin,
//!
//! ```text
//! H₁(s) = K s^j / Π_i (s² + a1_i s + a0_i),     S_fit(ω) = |H₁(iω)|² / π (one-sided),
//! ```
//!
//! with (a1, a0) from the tables of `shaping_tables.rs` (orders 2, 4, 6, 8; j = 1 for
//! order 2, j = n − 2 otherwise, so that the moment is C¹ and RK4 keeps its fourth order),
//! interpolated linearly in γ (a convex combination of stable sections is stable) and K
//! set so that m0 = 1 exactly. A sea of significant amplitude A_s and peak ω_p scales it:
//! A = ω_p A₁, B = √ω_p B₁, C = (A_s/2) C₁, and the stationary covariance P is that of the
//! unit filter. The fit and its errors are documented in docs/rare_events.md; order 8 (the
//! default) gives roll variances within 2 % of the full spectrum's even at 5 % damping.
//!
//! **Exact stepping.** dz = A z dt + B dW is advanced on the half-step grid of RK4 by its
//! exact transition, z ← Φ z + L ε with Φ = e^(A h/2), Q = ∫₀^(h/2) e^(As) B Bᵀ e^(Aᵀs) ds
//! (Van Loan) and Q = L Lᵀ (pivoted Cholesky, rank r ≤ n), ε ~ N(0, I_r). The record at
//! the grid is then exactly the filter process sampled there, its spectrum the filter's
//! (aliased at the grid). The filter starts from its stationary law, z₀ = L_P ε₀ with
//! P = L_P L_Pᵀ: no burn-in is needed for the sea.
//!
//! **Random numbers.** Half step m of the sample (m = 2 n + {0, 1} in step n) takes blocks
//! m ⌈n_f/2⌉ + j, j < ⌈r/2⌉, of the sample's [`Purpose::SeaNoise`] stream (two normals
//! each, AS 241's quantile: [`crate::normals`]); the start takes blocks j < ⌈n_f/2⌉ of
//! [`Purpose::SeaState`]. A lane's numbers
//! depend only on its own sample, so the state of a path can be stopped at any step and
//! continued with fresh noise.

// The filter loops index several arrays of the same order by state, as the lanes do
// (see lane.rs): plain index loops compile to the kernel's code without closures.
#![allow(clippy::needless_range_loop)]

use crate::lane::{Lane, Mask};
use crate::model::shaping_tables::{
    FILTER2, FILTER2_J, FILTER4, FILTER4_J, FILTER6, FILTER6_J, FILTER8, FILTER8_J, FilterRow,
};
use crate::model::wave::{RampLanes, RegularWave};
use crate::normals::{NormalLanes, normal_quantile_as241};
use crate::rng::Purpose;
use crate::sample::SampleKey;

/// The filter orders with a fitted table.
pub const FILTER_ORDERS: [u32; 4] = [2, 4, 6, 8];

/// The order of a Markov sea's filter when a study does not say.
pub const DEFAULT_FILTER_ORDER: u32 = 8;

/// The range of γ the tables cover (γ = 1 is Pierson–Moskowitz).
pub const FILTER_GAMMA_RANGE: (f64, f64) = (1.0, 7.0);

/// The largest order (the lanes hold this many states).
const MAX_ORDER: usize = 8;

/// Relative tolerance of the pivoted Cholesky factor: pivots below this times the trace
/// end the factor.
const CHOLESKY_TOLERANCE: f64 = 1e-15;

/// A square matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
struct Mat {
    n: usize,
    v: Vec<f64>,
}

impl Mat {
    fn zeros(n: usize) -> Self {
        Self {
            n,
            v: vec![0.0; n * n],
        }
    }

    fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n);
        for i in 0..n {
            m.v[i * n + i] = 1.0;
        }
        m
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.v[i * self.n + j]
    }

    fn set(&mut self, i: usize, j: usize, x: f64) {
        self.v[i * self.n + j] = x;
    }

    /// self · o, summed over k in order.
    fn mul(&self, o: &Mat) -> Mat {
        let n = self.n;
        let mut r = Mat::zeros(n);
        for i in 0..n {
            for j in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += self.at(i, k) * o.at(k, j);
                }
                r.set(i, j, s);
            }
        }
        r
    }

    #[cfg(test)]
    fn transpose(&self) -> Mat {
        let n = self.n;
        let mut r = Mat::zeros(n);
        for i in 0..n {
            for j in 0..n {
                r.set(j, i, self.at(i, j));
            }
        }
        r
    }

    fn scaled(&self, s: f64) -> Mat {
        Mat {
            n: self.n,
            v: self.v.iter().map(|x| x * s).collect(),
        }
    }

    fn norm1(&self) -> f64 {
        (0..self.n)
            .map(|j| (0..self.n).map(|i| self.at(i, j).abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// Quadratic form c · self · c (Σ c_i M_ij c_j, for any M).
    fn quad(&self, c: &[f64]) -> f64 {
        let mut s = 0.0;
        for i in 0..self.n {
            for j in 0..self.n {
                s += c[i] * self.at(i, j) * c[j];
            }
        }
        s
    }

    /// The matrix exponential: scaled until ‖M‖₁ ≤ 1/4, Taylor series to degree 16 in
    /// Horner form (truncation below 0.25¹⁷/17! ≈ 10⁻²⁵), squared back.
    fn exp(&self) -> Mat {
        let mut norm = self.norm1();
        let mut squarings = 0;
        let mut scale = 1.0;
        while norm > 0.25 {
            norm *= 0.5;
            scale *= 0.5;
            squarings += 1;
        }
        let m = self.scaled(scale);
        let id = Mat::identity(self.n);
        let mut t = id.clone();
        for k in (1..=16).rev() {
            let mt = m.mul(&t).scaled(1.0 / f64::from(k));
            t = mt;
            for i in 0..self.n {
                t.v[i * self.n + i] += 1.0;
            }
        }
        for _ in 0..squarings {
            t = t.mul(&t);
        }
        t
    }
}

/// Solves a dense linear system by LU with partial pivoting (rows swapped in a fixed
/// order); `a` is n × n row-major.
fn solve(mut a: Vec<f64>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let mut p = col;
        for r in col + 1..n {
            if a[r * n + col].abs() > a[p * n + col].abs() {
                p = r;
            }
        }
        if p != col {
            for k in 0..n {
                a.swap(col * n + k, p * n + k);
            }
            b.swap(col, p);
        }
        let piv = a[col * n + col];
        for r in col + 1..n {
            let f = a[r * n + col] / piv;
            if f != 0.0 {
                for k in col..n {
                    a[r * n + k] -= f * a[col * n + k];
                }
                b[r] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[i * n + k] * x[k];
        }
        x[i] = s / a[i * n + i];
    }
    x
}

/// The stationary covariance P of dz = A z dt + B dW: A P + P Aᵀ + B Bᵀ = 0, solved in
/// Kronecker form (I ⊗ A + A ⊗ I) vec P = −vec(B Bᵀ).
fn lyapunov(a: &Mat, b: &[f64]) -> Mat {
    let n = a.n;
    let nn = n * n;
    let mut k = vec![0.0; nn * nn];
    // vec stacks columns: P[i][j] is entry j n + i.
    for i in 0..n {
        for j in 0..n {
            let row = j * n + i;
            // (A P)_ij = Σ_m A_im P_mj; (P Aᵀ)_ij = Σ_m P_im A_jm.
            for m in 0..n {
                k[row * nn + j * n + m] += a.at(i, m);
                k[row * nn + m * n + i] += a.at(j, m);
            }
        }
    }
    let rhs: Vec<f64> = (0..nn)
        .map(|r| {
            let (i, j) = (r % n, r / n);
            -b[i] * b[j]
        })
        .collect();
    let x = solve(k, rhs);
    let mut p = Mat::zeros(n);
    for i in 0..n {
        for j in 0..n {
            // Symmetrised: the two triangles agree to round-off.
            p.set(i, j, 0.5 * (x[j * n + i] + x[i * n + j]));
        }
    }
    p
}

/// Q ≈ L Lᵀ with L n × r: the largest remaining pivot first, until it falls below
/// [`CHOLESKY_TOLERANCE`] × tr Q. Returns L row-major n × n (columns ≥ r zero) and r.
fn pivoted_cholesky(q: &Mat) -> (Vec<f64>, usize) {
    let n = q.n;
    let tol = CHOLESKY_TOLERANCE * (0..n).map(|i| q.at(i, i)).sum::<f64>();
    let mut l = vec![0.0; n * n];
    let mut d: Vec<f64> = (0..n).map(|i| q.at(i, i)).collect();
    let mut perm: Vec<usize> = (0..n).collect();
    let mut r = 0;
    for k in 0..n {
        let mut p = k;
        for t in k + 1..n {
            if d[perm[t]] > d[perm[p]] {
                p = t;
            }
        }
        perm.swap(k, p);
        let i = perm[k];
        let piv = d[i];
        if piv <= tol {
            break;
        }
        let lii = piv.sqrt();
        l[i * n + k] = lii;
        for &jj in &perm[k + 1..] {
            let mut s = q.at(jj, i);
            for m in 0..k {
                s -= l[jj * n + m] * l[i * n + m];
            }
            let v = s / lii;
            l[jj * n + k] = v;
            d[jj] -= v * v;
        }
        r += 1;
    }
    (l, r)
}

/// The second-order sections (a1, a0) of the order-`order` filter at γ (linear
/// interpolation between tabulated γ, clamped to the table's range) and its zeros j.
fn sections(order: u32, gamma: f64) -> (Vec<(f64, f64)>, u32) {
    fn pick<const M: usize, const R: usize>(t: &[FilterRow<M>; R], gamma: f64) -> Vec<(f64, f64)> {
        let g = gamma.clamp(t[0].0, t[R - 1].0);
        let mut i = 0;
        while i + 2 < R && g > t[i + 1].0 {
            i += 1;
        }
        let (g0, s0, _) = t[i];
        let (g1, s1, _) = t[i + 1];
        let w = (g - g0) / (g1 - g0);
        (0..M)
            .map(|k| {
                (
                    s0[k].0 + w * (s1[k].0 - s0[k].0),
                    s0[k].1 + w * (s1[k].1 - s0[k].1),
                )
            })
            .collect()
    }
    match order {
        2 => (pick(&FILTER2, gamma), FILTER2_J),
        4 => (pick(&FILTER4, gamma), FILTER4_J),
        6 => (pick(&FILTER6, gamma), FILTER6_J),
        _ => (pick(&FILTER8, gamma), FILTER8_J),
    }
}

/// The fitted shaping filter of a sea at ω_p = 1, m0 = 1 (see the module documentation),
/// in state coordinates scaled so that its stationary covariance has a unit diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapingFilter {
    order: usize,
    sections: Vec<(f64, f64)>,
    zeros: u32,
    /// The gain K that makes m0 = 1.
    gain: f64,
    a: Mat,
    b: Vec<f64>,
    c: Vec<f64>,
    p: Mat,
}

impl ShapingFilter {
    /// The filter of order `order` (2, 4, 6 or 8) fitted to JONSWAP with peak
    /// enhancement `gamma` (1: Pierson–Moskowitz), or None outside the tables
    /// ([`FILTER_ORDERS`], [`FILTER_GAMMA_RANGE`]).
    pub fn fitted(order: u32, gamma: f64) -> Option<Self> {
        let (lo, hi) = FILTER_GAMMA_RANGE;
        if !FILTER_ORDERS.contains(&order) || !(lo..=hi).contains(&gamma) {
            return None;
        }
        let (sections, zeros) = sections(order, gamma);
        Some(Self::from_sections(sections, zeros))
    }

    /// The cascade realisation with the j zeros dealt out to the sections in order (one
    /// each to the first j when j ≤ n/2, else one each to all and a second to the first
    /// j − n/2), the last section strictly proper; then scaled and normalised to m0 = 1.
    #[inline(never)]
    fn from_sections(sections: Vec<(f64, f64)>, zeros: u32) -> Self {
        let m = sections.len();
        let n = 2 * m;
        let j = zeros as usize;
        let mut e = vec![0usize; m];
        for (i, ei) in e.iter_mut().enumerate() {
            *ei = usize::from(i < j) + usize::from(j > m && i < j - m);
        }
        let mut a = Mat::zeros(n);
        let mut b = vec![0.0; n];
        // The input of section i as a row over z and a coefficient of dW.
        let mut in_z = vec![0.0; n];
        let mut in_w = 1.0;
        for (i, &(a1, a0)) in sections.iter().enumerate() {
            let (q, qd) = (2 * i, 2 * i + 1);
            a.set(q, qd, 1.0);
            a.set(qd, qd, -a1);
            a.set(qd, q, -a0);
            for (k, x) in in_z.iter().enumerate() {
                a.v[qd * n + k] += x;
            }
            b[qd] += in_w;
            let mut out_z = vec![0.0; n];
            let mut out_w = 0.0;
            match e[i] {
                0 => out_z[q] = 1.0,
                1 => out_z[qd] = 1.0,
                _ => {
                    // q'' = u − a1 q' − a0 q: the input passes through.
                    out_z.clone_from(&in_z);
                    out_z[qd] -= a1;
                    out_z[q] -= a0;
                    out_w = in_w;
                }
            }
            in_z = out_z;
            in_w = out_w;
        }
        let mut c = in_z;
        let p0 = lyapunov(&a, &b);
        // Scale the states by D = diag(√P_ii): A ← D⁻¹ A D, B ← D⁻¹ B, C ← C D.
        let d: Vec<f64> = (0..n).map(|i| p0.at(i, i).sqrt()).collect();
        for r in 0..n {
            for k in 0..n {
                a.v[r * n + k] *= d[k] / d[r];
            }
            b[r] /= d[r];
            c[r] *= d[r];
        }
        let p = lyapunov(&a, &b);
        let m0 = p.quad(&c);
        let gain = 1.0 / m0.sqrt();
        for x in &mut c {
            *x *= gain;
        }
        Self {
            order: n,
            sections,
            zeros,
            gain,
            a,
            b,
            c,
            p,
        }
    }

    /// Number of states n.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The variance C P Cᵀ of the unit filter's output: 1 up to round-off.
    pub fn variance(&self) -> f64 {
        self.p.quad(&self.c)
    }

    /// The fitted one-sided spectrum S_fit(x) = |H₁(ix)|² / π of the unit sea (ω_p = 1,
    /// m0 = 1), in closed form from the sections.
    pub fn density(&self, x: f64) -> f64 {
        let x2 = x * x;
        let den = self
            .sections
            .iter()
            .fold(1.0, |d, &(a1, a0)| d * ((a0 - x2).powi(2) + a1 * a1 * x2));
        self.gain * self.gain * x2.powi(self.zeros as i32) / den / std::f64::consts::PI
    }

    /// The autocovariance C e^(Aτ) P Cᵀ of the unit sea's moment at lag τ (in 1/ω_p).
    pub fn autocovariance(&self, tau: f64) -> f64 {
        let e = self.a.scaled(tau).exp();
        let ep = e.mul(&self.p);
        let mut s = 0.0;
        for i in 0..self.order {
            for j in 0..self.order {
                s += self.c[i] * ep.at(i, j) * self.c[j];
            }
        }
        s
    }

    /// The exact transition over `u` units of 1/ω_p: Φ = e^(A₁ u) and
    /// Q = ∫₀^u e^(A₁ s) B₁ B₁ᵀ e^(A₁ᵀ s) ds by Van Loan's block exponential.
    #[inline(never)]
    fn transition(&self, u: f64) -> (Mat, Mat) {
        let n = self.order;
        let mut m = Mat::zeros(2 * n);
        for i in 0..n {
            for j in 0..n {
                m.set(i, j, -self.a.at(i, j) * u);
                m.set(i, n + j, self.b[i] * self.b[j] * u);
                m.set(n + i, n + j, self.a.at(j, i) * u);
            }
        }
        let e = m.exp();
        let mut phi = Mat::zeros(n);
        let mut e12 = Mat::zeros(n);
        for i in 0..n {
            for j in 0..n {
                phi.set(i, j, e.at(n + j, n + i));
                e12.set(i, j, e.at(i, n + j));
            }
        }
        let q = phi.mul(&e12);
        let mut qs = Mat::zeros(n);
        for i in 0..n {
            for j in 0..n {
                qs.set(i, j, 0.5 * (q.at(i, j) + q.at(j, i)));
            }
        }
        (phi, qs)
    }

    /// The one-step variance C Q Cᵀ of the unit sea's moment over `u` units of 1/ω_p
    /// (what the transition adds to a known state), and the lag covariance C Φ P Cᵀ.
    pub fn step_moments(&self, u: f64) -> (f64, f64) {
        let (phi, q) = self.transition(u);
        (q.quad(&self.c), phi.mul(&self.p).quad(&self.c))
    }

    /// The stationary variances (Var α, Var α') of the linear roll α'' + c α' + k α = M
    /// driven by this sea with significant amplitude `a_s` and peak `omega_p`: the
    /// augmented continuous Lyapunov equation of (α, α', z), exact (no quadrature).
    pub fn roll_variances(&self, a_s: f64, omega_p: f64, c: f64, k: f64) -> (f64, f64) {
        let n = self.order;
        let mut a = Mat::zeros(n + 2);
        a.set(0, 1, 1.0);
        a.set(1, 0, -k);
        a.set(1, 1, -c);
        let mut b = vec![0.0; n + 2];
        for i in 0..n {
            a.set(1, 2 + i, 0.5 * a_s * self.c[i]);
            for j in 0..n {
                a.set(2 + i, 2 + j, omega_p * self.a.at(i, j));
            }
            b[2 + i] = omega_p.sqrt() * self.b[i];
        }
        let p = lyapunov(&a, &b);
        (p.at(0, 0), p.at(1, 1))
    }
}

/// What one lane of a Markov sea needs: its filter's exact half-step transition, noise
/// factor and stationary factor, for one (γ, ω_p, dt).
#[derive(Debug, Clone, PartialEq)]
struct LaneFilter {
    phi: Mat,
    noise: Vec<f64>,
    rank: usize,
    start: Vec<f64>,
    start_rank: usize,
    c: Vec<f64>,
}

impl LaneFilter {
    #[inline(never)]
    fn new(order: u32, gamma: f64, omega_p: f64, dt: f64) -> Self {
        // The settings check the order and the study γ; a bare sample's γ is clamped
        // into the table (and an unknown order reads the order-8 table).
        let (s, z) = sections(
            order,
            gamma.clamp(FILTER_GAMMA_RANGE.0, FILTER_GAMMA_RANGE.1),
        );
        let f = ShapingFilter::from_sections(s, z);
        let (phi, q) = f.transition(omega_p * 0.5 * dt);
        let (noise, rank) = pivoted_cholesky(&q);
        let (start, start_rank) = pivoted_cholesky(&f.p);
        Self {
            phi,
            noise,
            rank,
            start,
            start_rank,
            c: f.c,
        }
    }
}

/// A Markov sea on lanes: every lane's filter state, transition and noise factor.
pub(crate) struct MarkovSeaLanes<L: Lane> {
    order: usize,
    /// Blocks of the noise stream per half step, ⌈n/2⌉.
    blocks: u64,
    z: [L; MAX_ORDER],
    phi: [[L; MAX_ORDER]; MAX_ORDER],
    noise: [[L; MAX_ORDER]; MAX_ORDER],
    /// Lanes whose noise factor has more than k columns.
    has_column: [L::Mask; MAX_ORDER],
    columns: usize,
    c: [L; MAX_ORDER],
    current: L,
    normals: NormalLanes,
    ramp: RampLanes<L>,
}

impl<L: Lane> MarkovSeaLanes<L> {
    /// The seas of `L::LANES` lanes: filter order `order`, per lane γ `gammas`, the wave
    /// (A_s = amplitude, ω_p = omega, ramp) `waves` and the stream keys `keys`, in steps
    /// of `dt`; each starts from its stationary law.
    pub(crate) fn new(
        order: u32,
        gammas: &[f64],
        waves: &[RegularWave],
        keys: &[SampleKey],
        dt: f64,
    ) -> Self {
        let zero = L::splat(0.0);
        // The set-up is per distinct (γ, ω_p): neighbouring lanes usually share it.
        let mut filters: Vec<LaneFilter> = Vec::with_capacity(L::LANES);
        let mut last: Option<(f64, f64)> = None;
        for i in 0..L::LANES {
            let key = (gammas[i], waves[i].omega);
            let f = match (last, filters.last()) {
                (Some(k), Some(f)) if k == key => f.clone(),
                _ => LaneFilter::new(order, key.0, key.1, dt),
            };
            last = Some(key);
            filters.push(f);
        }
        let n = filters[0].c.len();
        let lane = |f: &dyn Fn(usize) -> f64| L::from_fn(f);
        let mut phi = [[zero; MAX_ORDER]; MAX_ORDER];
        let mut noise = [[zero; MAX_ORDER]; MAX_ORDER];
        let mut c = [zero; MAX_ORDER];
        let mut z = [zero; MAX_ORDER];
        let columns = filters.iter().map(|f| f.rank).max().unwrap_or(0);
        let blocks = n.div_ceil(2) as u64;
        for r in 0..n {
            for k in 0..n {
                phi[r][k] = lane(&|i| filters[i].phi.at(r, k));
                noise[r][k] = lane(&|i| filters[i].noise[r * n + k]);
            }
            c[r] = lane(&|i| 0.5 * waves[i].amplitude * filters[i].c[r]);
        }
        // The stationary start z₀ = L_P ε₀, ε₀ from the SeaState stream.
        for i in 0..L::LANES {
            let s = keys[i].stream(Purpose::SeaState);
            let f = &filters[i];
            let mut eps = [0.0; MAX_ORDER];
            for j in 0..f.start_rank.div_ceil(2) {
                let (u1, u2) = s.block_pair(j as u64);
                eps[2 * j] = normal_quantile_as241(u1);
                eps[2 * j + 1] = normal_quantile_as241(u2);
            }
            for r in 0..n {
                let mut v = 0.0;
                for (k, e) in eps.iter().enumerate().take(f.start_rank) {
                    v += f.start[r * n + k] * e;
                }
                z[r].replace(i, v);
            }
        }
        let has_column: [L::Mask; MAX_ORDER] =
            std::array::from_fn(|k| L::Mask::from_fn(|i| filters[i].rank > k));
        let mut current = zero;
        for r in 0..n {
            current += c[r] * z[r];
        }
        Self {
            order: n,
            blocks,
            z,
            phi,
            noise,
            has_column,
            columns,
            c,
            current,
            normals: NormalLanes::new(keys, Purpose::SeaNoise),
            ramp: RampLanes::new(waves, dt),
        }
    }

    /// Drives lane `lane`'s filter from now on with branch `branch` of its noise stream
    /// (its start, drawn already, stays).
    pub(crate) fn set_branch(&mut self, lane: usize, branch: u32) {
        self.normals.set_branch(lane, branch);
    }

    /// Advances every lane's filter by half a step (half step `m` of the run) and returns
    /// the moment C z there.
    #[inline(always)]
    fn advance(&mut self, m: u64) -> L {
        let n = self.order;
        let zero = L::splat(0.0);
        let mut eps = [zero; MAX_ORDER];
        let base = m * self.blocks;
        // Every lane draws the pairs the widest noise factor needs; a lane of lower
        // rank ignores the rest (its sums skip those columns).
        for j in 0..self.columns.div_ceil(2) {
            let (a, b) = self.normals.pair(base + j as u64);
            eps[2 * j] = a;
            eps[2 * j + 1] = b;
        }
        let mut next = [zero; MAX_ORDER];
        for r in 0..n {
            let mut s = self.phi[r][0] * self.z[0];
            for k in 1..n {
                s += self.phi[r][k] * self.z[k];
            }
            // Columns beyond a lane's own rank leave its sum untouched (bit for bit), so
            // no lane depends on its neighbours' ranks.
            for k in 0..self.columns {
                s = (s + self.noise[r][k] * eps[k]).select(self.has_column[k], s);
            }
            next[r] = s;
        }
        let mut out = zero;
        for r in 0..n {
            self.z[r] = next[r];
            out += self.c[r] * next[r];
        }
        out
    }

    /// The moment at t, t + h/2 and t + h of step `n`.
    #[inline(always)]
    pub(crate) fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        let s0 = self.current;
        let s1 = self.advance(2 * n);
        let s2 = self.advance(2 * n + 1);
        self.current = s2;
        self.ramp.apply(t, [s0, s1, s2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn every_tabulated_filter_has_unit_variance_and_stable_sections() {
        // At the tabulated γ the table's own K reproduces m0 = 1 (the fit normalised it
        // by scipy's Lyapunov solver), and at any γ the renormalised C P Cᵀ is 1.
        fn check<const M: usize, const R: usize>(order: u32, zeros: u32, t: &[FilterRow<M>; R]) {
            for &(g, s, k) in t {
                assert!(s.iter().all(|&(a1, a0)| a1 > 0.0 && a0 > 0.0));
                let f = ShapingFilter::fitted(order, g).expect("in the table");
                assert!((f.variance() - 1.0).abs() < 1e-12, "order {order}, γ {g}");
                // The gain from our Lyapunov solve against the table's K: 1e-12
                // relative allows the two solvers' round-off on cond(P) up to 1e5.
                let own = ShapingFilter::from_sections(s.to_vec(), zeros);
                assert!(
                    rel(own.gain, k) < 1e-10,
                    "order {order}, γ {g}: {} vs {k}",
                    own.gain
                );
            }
        }
        check(2, FILTER2_J, &FILTER2);
        check(4, FILTER4_J, &FILTER4);
        check(6, FILTER6_J, &FILTER6);
        check(8, FILTER8_J, &FILTER8);
        for g in [1.1, 2.9, 3.4, 6.9] {
            for order in FILTER_ORDERS {
                let f = ShapingFilter::fitted(order, g).expect("in range");
                assert!((f.variance() - 1.0).abs() < 1e-12, "order {order}, γ {g}");
            }
        }
        assert!(ShapingFilter::fitted(8, 7.5).is_none() && ShapingFilter::fitted(3, 2.0).is_none());
    }

    #[test]
    fn the_spectrum_integrates_to_the_variance() {
        // Parseval: ∫₀^∞ |H|²/π dω = C P Cᵀ = 1. Composite Simpson on ln ω over
        // [1e-4, 1e3] (the order-8 integrand falls like ω¹² below and ω⁻⁴ above the
        // band, so the cut tails hold < 1e-9 of m0); 20 000 intervals on 16 e-folds
        // of a smooth integrand put Simpson's error below 1e-10.
        let f = ShapingFilter::fitted(8, 3.3).expect("in range");
        let (a, b) = (1e-4f64.ln(), 1e3f64.ln());
        let n = 20_000;
        let h = (b - a) / f64::from(n);
        let g = |u: f64| f.density(u.exp()) * u.exp();
        let mut s = g(a) + g(b);
        for i in 1..n {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * g(a + f64::from(i) * h);
        }
        let integral = s * h / 3.0;
        assert!((integral - 1.0).abs() < 1e-6, "{integral}");
    }

    #[test]
    fn the_transition_agrees_with_the_stationary_covariance() {
        // Q = P − Φ P Φᵀ for a stationary process (a second, independent route to Q),
        // and the lag covariance C Φ P Cᵀ equals C e^(A u) P Cᵀ computed directly.
        for (order, g) in [(8, 1.0), (8, 3.3), (6, 2.0), (2, 1.0)] {
            let f = ShapingFilter::fitted(order, g).expect("in range");
            let u = 0.0425;
            let (phi, q) = f.transition(u);
            let ppt = phi.mul(&f.p).mul(&phi.transpose());
            let big = q.v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..f.order {
                for j in 0..f.order {
                    let want = f.p.at(i, j) - ppt.at(i, j);
                    // P − Φ P Φᵀ subtracts O(1) numbers (P has a unit diagonal) to get
                    // Q, so it carries about n ε ‖P‖ ≈ 2e-15 absolute, ≤ 1e-13 of the
                    // largest |Q_ij| here (≥ 0.02); 1e-12 leaves a factor of 10.
                    assert!((q.at(i, j) - want).abs() < 1e-12 * big, "order {order}");
                }
            }
            let (_, lag) = f.step_moments(u);
            assert!(rel(lag, f.autocovariance(u)) < 1e-13, "order {order}");
        }
    }

    #[test]
    fn the_transition_matches_an_independent_van_loan_computation() {
        // scipy's expm of the Van Loan block matrix on the notes' own realisation of the
        // order-8 filters (other state coordinates, so compare the coordinate-free
        // C Q Cᵀ and C e^(Au) P Cᵀ), divided by their m0 (1 − 1.3e-14 at γ = 3.3). Both
        // are exact to ~1e-15 of ‖Q‖ and ‖P‖; C Q Cᵀ ≈ 5e-5 is a thousandth of ‖Q‖, so
        // 1e-10 relative is its round-off bound with a margin of 10.
        for (g, m0, cqc, r_u, r_2) in [
            (
                1.0,
                1.0,
                5.243_697_174_087_71e-5,
                0.998_169_169_109_776_9,
                -0.540_358_930_864_878_5,
            ),
            (
                3.3,
                0.999_999_999_999_987,
                5.795_844_746_691_434e-5,
                0.998_420_798_313_356_3,
                -0.504_186_726_263_746_4,
            ),
        ] {
            let f = ShapingFilter::fitted(8, g).expect("in range");
            let (q, lag) = f.step_moments(0.0425);
            assert!(rel(q, cqc / m0) < 1e-10, "γ {g}: C Q Cᵀ {q}");
            assert!(rel(lag, r_u / m0) < 1e-12, "γ {g}: R(u) {lag}");
            assert!(rel(f.autocovariance(2.0), r_2 / m0) < 1e-12, "γ {g}: R(2)");
        }
    }

    #[test]
    fn the_roll_variance_matches_the_independent_lyapunov_solution() {
        // α'' + 0.4 α' + α = M, JONSWAP 3.3, ω_p = 0.85, A_s = 0.1, order 8: the notes'
        // augmented Lyapunov solution (scipy, 13 digits printed), σ_α = 0.1025628757205
        // and σ_α' = 0.09444217807609. Two solvers of one well-conditioned 10 × 10
        // system agree to ~1e-13; 1e-10 is the printed precision with a margin.
        let f = ShapingFilter::fitted(8, 3.3).expect("in range");
        let (vx, vv) = f.roll_variances(0.1, 0.85, 0.4, 1.0);
        assert!(
            rel(vx.sqrt(), 1.025_628_757_205e-1) < 1e-10,
            "σ_α {}",
            vx.sqrt()
        );
        assert!(
            rel(vv.sqrt(), 9.444_217_807_609e-2) < 1e-10,
            "σ_α' {}",
            vv.sqrt()
        );
    }

    #[test]
    fn the_stepped_record_has_the_filters_variance_and_autocovariance() {
        // The lanes' record (stationary start, exact half-step transition and noise
        // factor, AS 241 normals) against the filter's closed-form covariance from the
        // independent scipy computation above: at ω_p = 1, Var M = m0 = A_s²/4 and
        // Cov(M(t), M(t + 2)) = R(2) = −0.5403589 m0 (PM) and −0.5041867 m0 (JONSWAP
        // 3.3). R = 2¹⁵ samples in lanes of 8, half of the lanes PM and half JONSWAP
        // (so that neighbouring lanes have different filters and noise ranks), h = 0.2:
        // the transition is exact for any step. M is read at t = 0 (the stationary
        // start), 2, 40 and 42; by t = 40 the start has decayed to e^(−a1 t) ≤ 10⁻³ of
        // the covariance (slowest section a1 = 0.17), so the variance there is the one
        // the noise factor sustains.
        //
        // Tolerance: the record is exactly Gaussian with mean 0, so for R' = 2¹⁴ samples
        // of one sea the estimator (1/R') Σ X² of m0 has variance 2 m0²/R' (standard
        // error 1.1 %) and (1/R') Σ X Y of R(2) has variance (1 + ρ²) m0²/R' (0.89 % of
        // m0 at ρ = −0.54). Accept 4 standard errors (false alarm 6·10⁻⁵ each). A noise
        // factor off by √2, or a full step where a half step belongs (the pairs would
        // then be R(4) apart, −0.128 m0 (PM) and −0.287 m0 (JONSWAP) by scipy, 0.41 and
        // 0.22 of m0 from R(2) against a band of 0.036), fails by far.
        let (a_s, dt) = (0.2, 0.2);
        let m0 = 0.25 * a_s * a_s;
        let r = 1u32 << 15;
        let lanes = 8;
        let gammas: [f64; 8] = [1.0, 3.3, 1.0, 3.3, 1.0, 3.3, 1.0, 3.3];
        let waves = [RegularWave {
            amplitude: a_s,
            omega: 1.0,
            phase: 0.0,
            ramp_time: 0.0,
        }; 8];
        let reads = [0u64, 10, 200, 210];
        // Per sea (0: PM, 1: JONSWAP): Σ X² at each read, Σ X(0) X(2), Σ X(40) X(42).
        let mut sq = [[0.0f64; 4]; 2];
        let mut lag = [[0.0f64; 2]; 2];
        for batch in 0..r / lanes {
            let keys: Vec<SampleKey> = (0..lanes)
                .map(|i| SampleKey {
                    seed: 9,
                    cell: 0,
                    sample: batch * lanes + i,
                })
                .collect();
            let mut sea = MarkovSeaLanes::<crate::lane::F64x8>::new(8, &gammas, &waves, &keys, dt);
            let mut got = [[0.0f64; 8]; 4];
            for n in 0..=reads[3] {
                let [m, _, _] = sea.step(n, n as f64 * dt);
                if let Some(j) = reads.iter().position(|&x| x == n) {
                    got[j] = m.0;
                }
            }
            for i in 0..8 {
                let g = i % 2;
                for j in 0..4 {
                    sq[g][j] += got[j][i] * got[j][i];
                }
                lag[g][0] += got[0][i] * got[1][i];
                lag[g][1] += got[2][i] * got[3][i];
            }
        }
        let per_sea = f64::from(r / 2);
        for (g, r2) in [(0, -0.540_358_930_864_878_5), (1, -0.504_186_726_263_746_4)] {
            let var_band = 4.0 * (2.0 / per_sea).sqrt();
            for (j, s) in sq[g].iter().enumerate() {
                let v = s / per_sea / m0;
                assert!(
                    (v - 1.0).abs() <= var_band,
                    "sea {g}, read {j}: Var M / m0 = {v}"
                );
            }
            let cov_band = 4.0 * ((1.0 + r2 * r2) / per_sea).sqrt();
            for (j, s) in lag[g].iter().enumerate() {
                let c = s / per_sea / m0;
                assert!(
                    (c - r2).abs() <= cov_band,
                    "sea {g}, lag pair {j}: R(2)/m0 = {c} vs {r2}"
                );
            }
        }
    }
}
