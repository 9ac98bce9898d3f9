//! Wind: a steady heeling lever and a gust, on lanes.
//!
//! The wind heels the ship with the moment Δ g l_w, in plant units the lever
//! λ = l_w / (GM φ_v), independent of the angle as in IMO's weather criterion (IS Code
//! 2008, Part A 2.3). On top of the steady lever λ1 a gust is either
//!
//! - a step to λ2 at τ0, over a rise time (smoothstep; zero rise is a step), the
//!   criterion's l_w2 = 1.5 l_w1 acting on a ship rolled to windward; or
//! - a Davenport spectrum: the wind speed U = Ū + u'(t), with u' a random-phase sum of
//!   sinusoids drawn from S(f) = 4 κ Ū² x² / (f (1 + x²)^(4/3)), x = 1200 f / Ū
//!   (Davenport 1961; κ the surface drag coefficient, 0.0025 by default), over
//!   0.001–0.5 Hz, and λ = λ1 (U / Ū)²: λ1 is the lever of the mean speed.
//!
//! The gust record's frequencies are in Hz, so a spectrum needs the ship's time unit.
//! Its components are stratified like the sea's: the band is cut into bins of equal
//! width in log f, and each component's frequency is uniform within its bin (linear in
//! f), so E[S(f_i) Δf_i] is the bin's integral and the record's variance is the band's
//! in expectation; the amplitude is √(2 S(f_i) Δf_i), the phase uniform.

use crate::lane::Lane;
use crate::model::hull::{GUST_BAND_HI_HZ, GUST_BAND_LO_HZ};
use crate::model::wave::{ANCHOR_STEPS, RegularWave, WaveRotor};
use crate::rng::Stream;

/// The Davenport spectrum of the along-wind speed, S(f) in (m/s)²/Hz, for mean speed
/// `mean` (m/s) and surface drag coefficient `kappa`.
pub fn davenport_density(f: f64, mean: f64, kappa: f64) -> f64 {
    if f <= 0.0 || mean <= 0.0 {
        return 0.0;
    }
    let x = 1200.0 * f / mean;
    4.0 * kappa * mean * mean * x * x / (f * (1.0 + x * x).powf(4.0 / 3.0))
}

/// One sample's gust record: `components` sinusoids of the relative speed u'/Ū, their
/// frequencies in plant units (Ω = 2π f / ω0 for the ship's `omega0`), drawn from
/// `stream` (uniforms 2i: the frequency within bin i, 2i + 1: its phase).
pub fn gust_record(
    mean: f64,
    kappa: f64,
    components: u32,
    omega0: f64,
    stream: &Stream,
) -> Vec<RegularWave> {
    let (lo, hi) = (GUST_BAND_LO_HZ, GUST_BAND_HI_HZ);
    let n = f64::from(components);
    let edge = |j: f64| lo * (hi / lo).powf(j / n);
    (0..components)
        .map(|i| {
            let (a, b) = (edge(f64::from(i)), edge(f64::from(i) + 1.0));
            let f = a + stream.uniform(2 * i) * (b - a);
            RegularWave {
                amplitude: (2.0 * davenport_density(f, mean, kappa) * (b - a)).sqrt() / mean,
                omega: std::f64::consts::TAU * f / omega0,
                phase: std::f64::consts::TAU * stream.uniform(2 * i + 1),
                ramp_time: 0.0,
            }
        })
        .collect()
}

/// The gust of a batch on lanes.
enum GustLanes<L: Lane> {
    None,
    /// λ1 + (λ2 − λ1) smoothstep((τ − τ0) / rise), or a step where rise = 0.
    Step {
        delta: L,
        start: L,
        inv_rise: L,
        instant: L::Mask,
    },
    /// λ1 (1 + u'/Ū)².
    Spectrum {
        rotors: Vec<WaveRotor<L>>,
    },
}

/// The wind lever λ(τ) of a batch, on lanes.
pub(crate) struct WindLanes<L: Lane> {
    steady: L,
    gust: GustLanes<L>,
}

impl<L: Lane> WindLanes<L> {
    /// A steady lever `steady` and no gust.
    pub(crate) fn steady(steady: L) -> Self {
        Self {
            steady,
            gust: GustLanes::None,
        }
    }

    /// A steady lever with a step gust to `gust` at `start` over `rise` (per lane).
    pub(crate) fn step(steady: L, gust: L, start: L, rise: L) -> Self {
        let zero = L::splat(0.0);
        let instant = rise.simd_le(zero);
        Self {
            steady,
            gust: GustLanes::Step {
                delta: gust - steady,
                start,
                inv_rise: (L::splat(1.0) / rise).select(!instant, zero),
                instant,
            },
        }
    }

    /// A steady lever modulated by each lane's gust record (relative speeds u'/Ū).
    pub(crate) fn spectrum(steady: L, records: &[Vec<RegularWave>], dt: f64) -> Self {
        let n = records[0].len();
        let rotors = (0..n)
            .map(|k| {
                let comp: Vec<RegularWave> = records.iter().map(|r| r[k]).collect();
                WaveRotor::new(&comp, dt)
            })
            .collect();
        Self {
            steady,
            gust: GustLanes::Spectrum { rotors },
        }
    }

    #[inline(always)]
    fn ramp(delta: L, start: L, inv_rise: L, instant: L::Mask, t: f64) -> L {
        let (zero, one) = (L::splat(0.0), L::splat(1.0));
        let tau = L::splat(t);
        let x = ((tau - start) * inv_rise).simd_max(zero).simd_min(one);
        let smooth = x * x * (L::splat(3.0) - L::splat(2.0) * x);
        let stepped = one.select(tau.simd_ge(start), zero);
        delta * stepped.select(instant, smooth)
    }

    #[inline(always)]
    fn relative(rotors: &[WaveRotor<L>]) -> L {
        let mut v = L::splat(1.0);
        for r in rotors {
            v += r.unramped_moment();
        }
        v * v
    }

    /// λ at t, t + dt/2 and t + dt of step `n` (t = n dt, step `dt`); advances.
    #[inline(always)]
    pub(crate) fn at(&mut self, n: u64, t: f64, dt: f64) -> [L; 3] {
        let s = self.steady;
        match &mut self.gust {
            GustLanes::None => [s; 3],
            GustLanes::Step {
                delta,
                start,
                inv_rise,
                instant,
            } => {
                let (d, a, r, i) = (*delta, *start, *inv_rise, *instant);
                [
                    s + Self::ramp(d, a, r, i, t),
                    s + Self::ramp(d, a, r, i, t + 0.5 * dt),
                    s + Self::ramp(d, a, r, i, t + dt),
                ]
            }
            GustLanes::Spectrum { rotors } => {
                if n.is_multiple_of(ANCHOR_STEPS) {
                    for r in rotors.iter_mut() {
                        r.anchor(t);
                    }
                }
                let l0 = s * Self::relative(rotors);
                for r in rotors.iter_mut() {
                    r.advance_half_step();
                }
                let l1 = s * Self::relative(rotors);
                for r in rotors.iter_mut() {
                    r.advance_half_step();
                }
                [l0, l1, s * Self::relative(rotors)]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Purpose;

    /// ∫ S df over [a, b] by composite Simpson in log f (the spectrum spans decades).
    fn band_variance(mean: f64, kappa: f64, a: f64, b: f64) -> f64 {
        let n = 20_000;
        let (la, lb) = (a.ln(), b.ln());
        let h = (lb - la) / n as f64;
        let g = |u: f64| {
            let f = u.exp();
            davenport_density(f, mean, kappa) * f
        };
        let inner: f64 = (1..n)
            .map(|k| if k % 2 == 1 { 4.0 } else { 2.0 } * g(la + k as f64 * h))
            .sum();
        (g(la) + inner + g(lb)) * h / 3.0
    }

    #[test]
    fn a_26_metre_per_second_wind_fluctuates_by_3_1_metres_per_second() {
        // DESIGN.md G.2 (independent Python, trapezoid on 2·10⁵ points over 1e-4–2 Hz):
        // Ū = 26 m/s, κ = 0.0025 give σ_u = 3.105 m/s, printed to 3 decimals (±5e-4);
        // Simpson in log f errs far below that, so the tolerance is 1e-3. The record's
        // band 0.001–0.5 Hz holds less of it (σ_u ≈ 2.98). f S(f) peaks near 0.0375 Hz:
        // x²/(1 + x²)^(4/3) is largest where 2/x = (8/3) x/(1 + x²), x² = 3, f = √3 Ū/1200.
        let var = band_variance(26.0, 0.0025, 1e-4, 2.0);
        assert!((var.sqrt() - 3.105).abs() < 1e-3, "σ_u = {}", var.sqrt());
        let band = band_variance(26.0, 0.0025, GUST_BAND_LO_HZ, GUST_BAND_HI_HZ);
        assert!(band < var, "{band} vs {var}");
        let peak = 3f64.sqrt() * 26.0 / 1200.0;
        assert!((peak - 0.0375).abs() < 5e-4, "{peak}");
        let fs = |f: f64| f * davenport_density(f, 26.0, 0.0025);
        assert!(fs(peak) > fs(peak * 1.01) && fs(peak) > fs(peak * 0.99));
    }

    #[test]
    fn the_gust_records_variance_is_the_bands_within_sampling_error() {
        // Stratified: each record's Σ a_i²/2 (in (u'/Ū)²) has mean ∫_band S / Ū². Over 400
        // records the mean is within 5 standard errors of it.
        let (mean, kappa) = (20.0, 0.0025);
        let want = band_variance(mean, kappa, GUST_BAND_LO_HZ, GUST_BAND_HI_HZ) / (mean * mean);
        let v: Vec<f64> = (0..400)
            .map(|j| {
                let s = Stream::new(7, 0, j, Purpose::Gust);
                gust_record(mean, kappa, 32, 0.25, &s)
                    .iter()
                    .map(|w| w.amplitude * w.amplitude / 2.0)
                    .sum()
            })
            .collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let se = sd / (v.len() as f64).sqrt();
        assert!((m - want).abs() <= 5.0 * se, "{m} vs {want} (se {se})");
        // Frequencies in plant units: Ω = 2π f / ω0 within the band.
        let r = gust_record(mean, kappa, 32, 0.25, &Stream::new(7, 0, 0, Purpose::Gust));
        let to_hz = |w: &RegularWave| w.omega * 0.25 / std::f64::consts::TAU;
        assert!(
            r.iter()
                .all(|w| (GUST_BAND_LO_HZ..=GUST_BAND_HI_HZ).contains(&to_hz(w)))
        );
    }

    #[test]
    fn a_step_gust_rises_by_smoothstep_and_a_zero_rise_steps_at_the_first_stage_after() {
        let mut w = WindLanes::<f64>::step(0.1, 0.3, 1.0, 2.0);
        let [a, b, c] = w.at(100, 2.0, 0.01);
        // At τ = 2 the ramp is at x = 1/2: smoothstep 1/2.
        assert_eq!(a, 0.1 + 0.2 * 0.5);
        assert!(b > a && c > b);
        let mut s = WindLanes::<f64>::step(0.1, 0.3, 1.0, 0.0);
        assert_eq!(s.at(0, 0.99, 0.02), [0.1, 0.3, 0.3]);
        assert_eq!(s.at(0, 0.98, 0.02), [0.1, 0.1, 0.3]);
    }
}
