//! The random-amplitude spectral sea (`wave.model = "random_amplitude"`): each component
//! a_i cos ω_i t + b_i sin ω_i t with a_i, b_i independent N(0, v_i), i.e. amplitude
//! R_i = √(2 v_i) √(−ln U_i) (Rayleigh) and a uniform phase.
//!
//! The frequencies and phases are those of the random-phase sea ([`SeaState::realize`]:
//! the same uniforms of the same stream), so the two models of one sample are paired; the
//! amplitudes take one more uniform per component, from [`Purpose::SeaAmplitudes`]
//! (component i: word i mod 2 of block ⌊i/2⌋).
//!
//! The variance of component i is v_i = ∫_bin S dω, the spectrum's integral over its bin
//! (not S(ω_i) Δω at the jittered frequency): then Σ v_i = m0 for every jitter, and
//! conditionally on the frequencies the record is a Gaussian process with covariance
//! Σ v_i cos(ω_i τ), so its value at any time is exactly N(0, m0). (With S(ω_i) Δω the
//! total would vary with the jitter, and the record would be a scale mixture of normals
//! with too heavy a tail.) Its ensemble spectrum is S averaged over each bin.

use std::cell::RefCell;
use std::rc::Rc;

use crate::model::sea::{SeaState, Spectrum, simpson};
use crate::model::wave::RegularWave;
use crate::rng::{Purpose, Stream};

/// Simpson intervals of the bin integrals over the whole band, at least (as many as the
/// spectrum's normalisation uses on either side of the peak).
const BAND_INTERVALS: u32 = 4096;

/// The variance v_i = ∫_bin S dω of each of the sea's N equal bins of its band, by
/// composite Simpson in each bin (the bin holding ω_p split there, where JONSWAP's σ
/// jumps), scaled so that Σ v_i = m0 to round-off.
///
/// The shape depends on ω/ω_p only, so the bins' shares v_i / m0 depend on the spectrum
/// and N only: they are computed on the unit band (ω_p = 1) and the last ones are kept
/// per thread, so a sweep whose samples draw ω_p and A_s pays one quadrature per thread
/// rather than one per sample.
pub fn bin_variances(sea: &SeaState) -> Vec<f64> {
    /// The spectrum, N and the unit band's shares of the last call on this thread.
    type KeptShares = (Spectrum, u32, Rc<[f64]>);
    thread_local! {
        static LAST: RefCell<Option<KeptShares>> = const { RefCell::new(None) };
    }
    let n = sea.components.max(1);
    let shares = LAST.with(|last| {
        let mut last = last.borrow_mut();
        match &*last {
            Some((spectrum, components, shares))
                if *spectrum == sea.spectrum && *components == n =>
            {
                Rc::clone(shares)
            }
            _ => {
                let shares = unit_bin_shares(sea.spectrum, n);
                *last = Some((sea.spectrum, n, Rc::clone(&shares)));
                shares
            }
        }
    });
    let m0 = sea.variance();
    shares.iter().map(|r| m0 * r).collect()
}

/// The shares ∫_bin shape / ∫_band shape of the N equal bins of the unit band (ω_p = 1),
/// by composite Simpson with at least [`BAND_INTERVALS`] intervals over the band.
fn unit_bin_shares(spectrum: Spectrum, n: u32) -> Rc<[f64]> {
    let unit = SeaState {
        spectrum,
        significant_amplitude: 2.0,
        peak_omega: 1.0,
        components: n,
        ramp_time: 0.0,
    };
    let (lo, hi) = unit.band();
    let width = (hi - lo) / f64::from(n);
    let per_bin = 2 * BAND_INTERVALS.div_ceil(2 * n).max(1) as usize;
    let f = |x: f64| spectrum.shape(x, 1.0);
    let raw: Vec<f64> = (0..n)
        .map(|i| {
            let a = lo + f64::from(i) * width;
            let b = if i + 1 == n {
                hi
            } else {
                lo + f64::from(i + 1) * width
            };
            if a < 1.0 && 1.0 < b {
                simpson(f, a, 1.0, per_bin) + simpson(f, 1.0, b, per_bin)
            } else {
                simpson(f, a, b, per_bin)
            }
        })
        .collect();
    let total = raw.iter().sum::<f64>();
    raw.iter().map(|r| r / total).collect()
}

/// The components of one sample's record: frequencies and phases from `phases` (as the
/// random-phase sea draws them), amplitudes √(2 v_i) √(−ln U_i) with U_i from the
/// sample's [`Purpose::SeaAmplitudes`] stream `amplitudes`, and `v` from
/// [`bin_variances`].
pub fn realize_random_amplitude(
    sea: &SeaState,
    phases: &Stream,
    amplitudes: &Stream,
    v: &[f64],
) -> Vec<RegularWave> {
    let (lo, hi) = sea.band();
    let width = (hi - lo) / f64::from(sea.components);
    let mut pair = (0.0, 0.0);
    (0..sea.components)
        .map(|i| {
            if i % 2 == 0 {
                pair = amplitudes.block_pair(u64::from(i / 2));
            }
            let u = if i % 2 == 0 { pair.0 } else { pair.1 };
            let omega = lo + (f64::from(i) + phases.uniform(2 * i)) * width;
            RegularWave {
                amplitude: (2.0 * v[i as usize]).sqrt() * (-libm::log(u)).sqrt(),
                omega,
                phase: std::f64::consts::TAU * phases.uniform(2 * i + 1),
                ramp_time: sea.ramp_time,
            }
        })
        .collect()
}

/// The record of a sample's random-amplitude sea drawn from its key's streams.
pub(crate) fn realize_for(
    sea: &SeaState,
    key: &crate::sample::SampleKey,
    v: &[f64],
) -> Vec<RegularWave> {
    realize_random_amplitude(
        sea,
        &key.stream(Purpose::SeaPhases),
        &key.stream(Purpose::SeaAmplitudes),
        v,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sea(spectrum: Spectrum, components: u32) -> SeaState {
        SeaState {
            spectrum,
            significant_amplitude: 0.2,
            peak_omega: 0.85,
            components,
            ramp_time: 0.0,
        }
    }

    #[test]
    fn bin_variances_sum_to_m0_and_follow_the_spectrum() {
        for spectrum in [Spectrum::PiersonMoskowitz, Spectrum::Jonswap { gamma: 3.3 }] {
            for n in [1, 7, 64, 500] {
                let s = sea(spectrum, n);
                let v = bin_variances(&s);
                let total: f64 = v.iter().sum();
                // Scaled to the total: exact up to the rounding of n additions.
                assert!(
                    (total / s.variance() - 1.0).abs() < 1e-13,
                    "{spectrum:?} {n}"
                );
                assert!(v.iter().all(|&x| x > 0.0));
            }
            // Each bin against its own integral of the normalised density by a 16×
            // finer Simpson rule (error 16⁴ ≈ 65 000× smaller): the two agree to the
            // coarse rule's error, < 1e-9 of the bin's value at 4096 intervals.
            let s = sea(spectrum, 64);
            let v = bin_variances(&s);
            let (lo, hi) = s.band();
            let width = (hi - lo) / 64.0;
            let norm = s.normalisation();
            let p = s.peak_omega;
            let d = |w: f64| norm * spectrum.shape(w, p);
            for (i, &vi) in v.iter().enumerate() {
                let (a, b) = (lo + i as f64 * width, lo + (i + 1) as f64 * width);
                let fine = if a < p && p < b {
                    simpson(d, a, p, 1024) + simpson(d, p, b, 1024)
                } else {
                    simpson(d, a, b, 1024)
                };
                // The normalisation (Simpson over the band) and the bins' total differ
                // by < 1e-10 of m0.
                assert!(
                    (vi - fine).abs() < 1e-9 * fine + 1e-10 * s.variance(),
                    "bin {i}"
                );
            }
        }
    }

    #[test]
    fn frequencies_and_phases_are_the_random_phase_seas() {
        let s = sea(Spectrum::Jonswap { gamma: 3.3 }, 64);
        let phases = Stream::new(3, 1, 4, Purpose::SeaPhases);
        let amps = Stream::new(3, 1, 4, Purpose::SeaAmplitudes);
        let a = s.realize(&phases);
        let b = realize_random_amplitude(&s, &phases, &amps, &bin_variances(&s));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.omega, x.phase), (y.omega, y.phase));
            assert_ne!(x.amplitude, y.amplitude);
        }
    }

    #[test]
    fn squared_amplitudes_average_to_twice_the_bin_variance() {
        // E[R²] = 2 v E[−ln U] = 2 v. Over 4000 samples of component i, the mean of
        // R²/(2 v) is 1 with standard error 1/√4000 = 0.016 (−ln U is Exp(1), variance
        // 1): 4 standard errors is 0.063.
        let s = sea(Spectrum::PiersonMoskowitz, 8);
        let v = bin_variances(&s);
        let n = 4000;
        let mut sums = [0.0; 8];
        for j in 0..n {
            let rec = realize_random_amplitude(
                &s,
                &Stream::new(1, 0, j, Purpose::SeaPhases),
                &Stream::new(1, 0, j, Purpose::SeaAmplitudes),
                &v,
            );
            for (k, w) in rec.iter().enumerate() {
                sums[k] += w.amplitude * w.amplitude / (2.0 * v[k]);
            }
        }
        for (k, sum) in sums.iter().enumerate() {
            let mean = sum / f64::from(n);
            assert!((mean - 1.0).abs() < 0.063, "component {k}: {mean}");
        }
    }

    /// Points of `records` records (sample indices 0..records of stream seed 5), each at
    /// `times` times t_j = j Δ, whose value exceeds each level in absolute value: the
    /// random-amplitude sea (`gaussian`) or today's deterministic amplitudes of the same
    /// frequencies and phases. The record is advanced from point to point by rotating
    /// each component's phasor a e^(i(ω t + φ)) by e^(iωΔ): after 256 rotations the
    /// phasors carry ≲ 256 ε of relative round-off, 10⁻¹³ of σ, far below any level's
    /// resolution of the tail.
    fn tail_counts(
        s: &SeaState,
        gaussian: bool,
        records: u32,
        times: usize,
        delta: f64,
        levels: &[f64],
    ) -> Vec<u64> {
        let v = bin_variances(s);
        let norm = s.normalisation();
        let n = s.components as usize;
        let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
        let (mut rc, mut rs) = (vec![0.0; n], vec![0.0; n]);
        let mut counts = vec![0u64; levels.len()];
        for r in 0..records {
            let phases = Stream::new(5, 0, r, Purpose::SeaPhases);
            let record = if gaussian {
                realize_random_amplitude(
                    s,
                    &phases,
                    &Stream::new(5, 0, r, Purpose::SeaAmplitudes),
                    &v,
                )
            } else {
                s.realize_normalised(&phases, norm)
            };
            for (k, w) in record.iter().enumerate() {
                re[k] = w.amplitude * libm::cos(w.phase);
                im[k] = w.amplitude * libm::sin(w.phase);
                rc[k] = libm::cos(w.omega * delta);
                rs[k] = libm::sin(w.omega * delta);
            }
            for _ in 0..times {
                // X(t) = Σ a sin(ω t + φ) = Σ Im(phasor).
                let x: f64 = im.iter().sum::<f64>().abs();
                for (c, &l) in counts.iter_mut().zip(levels) {
                    *c += u64::from(x > l);
                }
                for k in 0..n {
                    let (a, b) = (re[k], im[k]);
                    re[k] = a * rc[k] - b * rs[k];
                    im[k] = a * rs[k] + b * rc[k];
                }
            }
        }
        counts
    }

    #[test]
    fn the_records_tail_is_the_normal_laws_at_four_and_five_sigma() {
        // Σ v_i = m0 for every jitter, so, given the frequencies, each X(t_j) is exactly
        // N(0, σ²), σ = A_s/2: the count K of points with |X| > xσ over R records × M
        // times has mean μ = R M · 2Φ̄(x) exactly, 2Φ̄(4) = 6.334248e-5 and
        // 2Φ̄(5) = 5.733031e-7. Points of one record are dependent: (X(t_i), X(t_j)) is
        // bivariate normal with ρ = Σ v_i cos(ω_i (t_i − t_j))/m0, and
        // Var K = R [M p(1 − p) + 2 Σ_l (M − l) E g(ρ_l)] with g the excess joint
        // exceedance (Owen's T), averaged over the jitter: for PM, N = 64, M = 256,
        // Δ ω_p = 8.5 it gives the dispersion D = Var K / μ = 1.186 at 4σ and 1.020 at
        // 5σ (docs/rare_events.md §C.4); 1.2 and 1.03 are used. The counts of different
        // records are independent, so K is close to normal (μ ≥ 30): accept
        // |K − μ| ≤ 4 √(D μ), a false alarm below 10⁻⁴ per level.
        //
        // Power: today's deterministic amplitudes have 0.316 and 0.027 of the Gaussian
        // tail at 4σ and 5σ (Gil–Pelaez, §C.3), so on the same phases they expect
        // 0.316 μ and 0.027 μ, outside both bands; the last assertion checks that the
        // 4σ band rejects them.
        let s = SeaState {
            spectrum: Spectrum::PiersonMoskowitz,
            significant_amplitude: 0.2,
            peak_omega: 0.85,
            components: 64,
            ramp_time: 0.0,
        };
        let sigma = 0.1;
        let (records, times) = (1u32 << 18, 256);
        let levels = [4.0 * sigma, 5.0 * sigma];
        let points = f64::from(records) * times as f64;
        let mu = [
            points * 6.334_248_366_623_993e-5,
            points * 5.733_031_437_583_892e-7,
        ];
        let disp = [1.2, 1.03];
        let k = tail_counts(&s, true, records, times, 10.0, &levels);
        for i in 0..2 {
            let band = 4.0 * (disp[i] * mu[i]).sqrt();
            assert!(
                (k[i] as f64 - mu[i]).abs() <= band,
                "|X| > {}σ: {} points, expected {} ± {band}",
                4 + i,
                k[i],
                mu[i]
            );
        }
        let det = tail_counts(&s, false, records / 8, times, 10.0, &levels[..1]);
        let (mu8, band8) = (mu[0] / 8.0, 4.0 * (disp[0] * mu[0] / 8.0).sqrt());
        assert!(
            (det[0] as f64) < mu8 - band8,
            "deterministic amplitudes: {} points at 4σ, Gaussian band {mu8} ± {band8}",
            det[0]
        );
    }
}
