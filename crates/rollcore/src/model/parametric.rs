//! Parametric roll: the restoring moment modulated at the encounter frequency, on lanes.
//!
//! In head or following seas the wave passing along the hull changes the waterplane, so
//! GM(t) = GM0 + GMa cos(ωe t + ψ) (ABS guide, Shin et al. 2004). In plant units the
//! restoring moment is (1 + h(τ)) r(α) with h(τ) = h e(τ) cos(Ωe τ + ψ), h = GMa / GM0,
//! Ωe = ωe / ω0. Its linear limit is the damped Mathieu equation
//! α'' + β α' + (1 + h cos(Ωe τ + ψ)) α = 0, whose principal instability tongue sits at
//! Ωe ≈ 2 with threshold h ≈ 2β (the Ince–Strutt chart; `tests/ships.rs` checks the
//! kernel against its Floquet boundaries).
//!
//! In regular waves e = 1. Following an irregular sea, e(τ) is the sea's normalised
//! envelope |Σ a_i exp(i θ_i(τ))| / √(Σ a_i²): it does not depend on the sea's height, has
//! a mean square of 1 over a long record (the cross terms average out), so h(τ) has the
//! regular modulation's mean square h²/2, and it is Rayleigh-like (mean ≈ √π/2). The
//! carrier stays at Ωe (`envelope_carrier = "fixed"`).
//!
//! Both the carrier and every envelope component are exact rotors, re-anchored from libm
//! every [`ANCHOR_STEPS`] steps as the wave's are: no transcendental function per lane
//! per step, and the square root of the envelope is IEEE (the same bits everywhere).

use crate::lane::Lane;
use crate::model::wave::{ANCHOR_STEPS, RegularWave, WaveRotor};

/// The normalised envelope of a record of sinusoids, on lanes.
pub(crate) struct EnvelopeLanes<L> {
    rotors: Vec<WaveRotor<L>>,
    amplitudes: Vec<L>,
    inv_norm: L,
}

impl<L: Lane> EnvelopeLanes<L> {
    /// The envelope of each lane's record (`records[lane]`, equally many components),
    /// for steps of `dt`.
    pub(crate) fn new(records: &[Vec<RegularWave>], dt: f64) -> Self {
        let n = records[0].len();
        let rotors = (0..n)
            .map(|k| {
                let comp: Vec<RegularWave> = records.iter().map(|r| r[k]).collect();
                WaveRotor::new(&comp, dt)
            })
            .collect();
        let amplitudes = (0..n)
            .map(|k| L::from_fn(|i| records[i][k].amplitude))
            .collect();
        let inv_norm = L::from_fn(|i| {
            let sum: f64 = records[i].iter().map(|w| w.amplitude * w.amplitude).sum();
            if sum > 0.0 { 1.0 / sum.sqrt() } else { 0.0 }
        });
        Self {
            rotors,
            amplitudes,
            inv_norm,
        }
    }

    /// e at the rotors' current angles.
    #[inline(always)]
    fn value(&self) -> L {
        let (mut s, mut c) = (L::splat(0.0), L::splat(0.0));
        for (r, a) in self.rotors.iter().zip(&self.amplitudes) {
            s += *a * r.sin;
            c += *a * r.cos;
        }
        (s * s + c * c).simd_sqrt() * self.inv_norm
    }

    fn anchor(&mut self, t: f64) {
        for r in &mut self.rotors {
            r.anchor(t);
        }
    }

    #[inline(always)]
    fn advance_half_step(&mut self) {
        for r in &mut self.rotors {
            r.advance_half_step();
        }
    }

    /// e at t, t + dt/2 and t + dt of step `n` (t = n dt): one value per time; advances.
    #[inline(always)]
    pub(crate) fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        if n.is_multiple_of(ANCHOR_STEPS) {
            self.anchor(t);
        }
        let e0 = self.value();
        self.advance_half_step();
        let e1 = self.value();
        self.advance_half_step();
        [e0, e1, self.value()]
    }
}

/// The parametric modulation h(τ) = h e(τ) cos(Ωe τ + ψ) of a batch, on lanes.
pub(crate) struct ModulationLanes<L> {
    carrier: WaveRotor<L>,
    h: L,
    envelope: Option<EnvelopeLanes<L>>,
}

impl<L: Lane> ModulationLanes<L> {
    /// The modulation of each lane: amplitude h, encounter frequency Ωe and phase ψ
    /// (`carriers[lane]` as a wave of that amplitude, frequency and phase), following
    /// `envelope` if any.
    pub(crate) fn new(
        carriers: &[RegularWave],
        envelope: Option<EnvelopeLanes<L>>,
        dt: f64,
    ) -> Self {
        Self {
            carrier: WaveRotor::new(carriers, dt),
            h: L::from_fn(|i| carriers[i].amplitude),
            envelope,
        }
    }

    /// h(τ) at t, t + dt/2 and t + dt of step `n`; advances.
    #[inline(always)]
    pub(crate) fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        if n.is_multiple_of(ANCHOR_STEPS) {
            self.carrier.anchor(t);
        }
        let h0 = self.h * self.carrier.cos;
        self.carrier.advance_half_step();
        let h1 = self.h * self.carrier.cos;
        self.carrier.advance_half_step();
        let h2 = self.h * self.carrier.cos;
        match &mut self.envelope {
            None => [h0, h1, h2],
            Some(env) => {
                let [e0, e1, e2] = env.step(n, t);
                [h0 * e0, h1 * e1, h2 * e2]
            }
        }
    }
}

/// The normalised envelope of a record at time t, evaluated directly (reference, not
/// hot path).
pub fn envelope_of(record: &[RegularWave], t: f64) -> f64 {
    let (mut s, mut c, mut norm) = (0.0, 0.0, 0.0);
    for w in record {
        let x = w.omega * t + w.phase;
        s += w.amplitude * libm::sin(x);
        c += w.amplitude * libm::cos(x);
        norm += w.amplitude * w.amplitude;
    }
    if norm > 0.0 {
        (s * s + c * c).sqrt() / norm.sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::sea::{SeaState, Spectrum};
    use crate::rng::{Purpose, Stream};

    #[test]
    fn the_envelope_of_a_sea_has_unit_mean_square_and_follows_the_direct_sum() {
        // e² = 1 + Σ_{j≠k} a_j a_k cos((ω_j − ω_k) t + φ_j − φ_k) / Σ a²: its mean over N
        // points dt apart differs from 1 by the mean of the cross terms, and the mean of
        // cos(δ n dt + φ) over n < N is at most min(1, 1 / (N |sin(δ dt / 2)|)) (the
        // geometric sum). That bound, for this record, is the tolerance (DESIGN.md E.4
        // measured 1.0006–1.0012 at T = 2·10⁴). The lanes follow the direct sum within
        // the rotors' drift (1e-12 over 512 steps, as the wave's).
        let sea = SeaState {
            spectrum: Spectrum::Jonswap { gamma: 3.3 },
            significant_amplitude: 1.0,
            peak_omega: 2.0,
            components: 64,
            ramp_time: 0.0,
        };
        let record = sea.realize(&Stream::new(1, 2, 3, Purpose::SeaPhases));
        let dt = 0.05;
        let steps = 400_000u64;
        let norm: f64 = record.iter().map(|w| w.amplitude * w.amplitude).sum();
        let mut bound = 0.0;
        for (j, a) in record.iter().enumerate() {
            for (k, b) in record.iter().enumerate() {
                if j != k {
                    let s = ((a.omega - b.omega) * dt / 2.0).sin().abs();
                    bound += a.amplitude * b.amplitude * (1.0f64).min(1.0 / (steps as f64 * s));
                }
            }
        }
        bound /= norm;
        let mut env = EnvelopeLanes::<f64>::new(std::slice::from_ref(&record), dt);
        let (mut sum_sq, mut worst) = (0.0, 0.0f64);
        for n in 0..steps {
            let t = n as f64 * dt;
            let [e0, _, _] = env.step(n, t);
            sum_sq += e0 * e0;
            if n % 997 == 0 {
                worst = worst.max((e0 - envelope_of(&record, t)).abs());
            }
        }
        let mean_sq = sum_sq / steps as f64;
        assert!(bound < 0.05, "a loose bound tests nothing: {bound}");
        assert!(
            (mean_sq - 1.0).abs() <= bound + 1e-9,
            "mean e² = {mean_sq}, bound {bound}"
        );
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn a_regular_modulation_is_h_cos_of_the_encounter_phase() {
        let carrier = RegularWave {
            amplitude: 0.3,
            omega: 1.9,
            phase: 0.4,
            ramp_time: 0.0,
        };
        let dt = 0.01;
        let mut m = ModulationLanes::<f64>::new(&[carrier], None, dt);
        for n in 0..3000u64 {
            let t = n as f64 * dt;
            let [h0, h1, _] = m.step(n, t);
            assert!((h0 - 0.3 * libm::cos(1.9 * t + 0.4)).abs() < 1e-12);
            assert!((h1 - 0.3 * libm::cos(1.9 * (t + 0.005) + 0.4)).abs() < 1e-12);
        }
    }
}
