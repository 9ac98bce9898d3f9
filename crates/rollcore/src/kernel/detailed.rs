//! The detailed kernel: the plant (14) with every model option beyond the paper —
//! irregular seas (random phases, random amplitudes, a Markov shaping filter), white-noise
//! forcing (the kick–RK4–kick splitting), exposure mode's up-crossings, the control-law
//! variants, a digital controller with measurement noise
//! and delay, a real actuator (rate limit, sign reversal, mechanism torque), and the
//! stabilizer-off comparison, and a hull beyond the paper's plant (restoring curves,
//! nonlinear damping, parametric modulation, wind; [`super::hull`]) — on the same SIMD
//! lanes as the paper's kernel.
//!
//! Every option is per lane and deterministic: a sample's result does not depend on its
//! batch neighbours or the lane width. With every option at the paper's value, the result
//! is bit for bit that of the paper's kernel in [`super::paper`] (tested), so a study may
//! mix both.

use crate::kernel::branching::{BranchLanes, PathEnd, PathSpec, Score};
use crate::kernel::exposure::{CrossingLanes, ExposureMetrics};
use crate::kernel::hull::{HullLanes, PaperHull, RollModel};
use crate::kernel::integrate::{kick, rk4_step};
use crate::kernel::metrics::OffMetrics;
use crate::kernel::step::{
    Batch, ClosedLoop, Command, MixedActuators, StepOut, drive, finish, pack,
};
use crate::kernel::{NoObserver, Observer, SampleMetrics};
use crate::lane::{Lane, Mask};
use crate::model::actuator::saturate;
use crate::model::actuator_dynamics::{ActuatorLimits, ActuatorModel, RotorLanes, StepRates};
use crate::model::controller::{ControlMode, DelayLine, Law, LawLanes, NoiseLanes};
use crate::model::markov_sea::MarkovSeaLanes;
use crate::model::random_amplitude::{bin_variances, realize_for};
use crate::model::sea::{SeaLanes, SeaModel, SeaState, Spectrum};
use crate::model::wave::{RegularWave, WaveKind, WaveLanes};
use crate::model::white_noise::KickLanes;
use crate::rng::Purpose;
use crate::sample::{SampleKey, SampleParams, SimSettings};

/// Simulates one batch (up to `L::LANES` samples), and with `sim.model.compare_off` the
/// same samples with the stabilizer off, reporting the controlled run to `obs`.
#[inline(always)]
pub(crate) fn run_lanes<L: Lane, O: Observer<L>>(
    sim: &SimSettings,
    p: &[SampleParams],
    obs: &mut O,
) -> Vec<SampleMetrics> {
    // The hull's plant is chosen for the study, never for a batch: a sample's bits must
    // not depend on its batch neighbours.
    if sim.hull.is_paper() {
        assert!(
            p.iter().all(|s| s.extras.hull.is_paper()),
            "samples with hull options need SimSettings::hull beyond the paper's"
        );
        run_both::<L, O, PaperHull<L>>(sim, p, obs)
    } else {
        run_both::<L, O, HullLanes<'_, L>>(sim, p, obs)
    }
}

/// The controlled run, and with `sim.model.compare_off` the run with the stabilizer off.
#[inline(always)]
fn run_both<'a, L: Lane, O: Observer<L>, M: RollModel<'a, L>>(
    sim: &'a SimSettings,
    p: &[SampleParams],
    obs: &mut O,
) -> Vec<SampleMetrics> {
    let mut m = run_closed_loop::<L, _, M>(sim, p, false, obs, None);
    if sim.model.compare_off {
        let off = run_closed_loop::<L, _, M>(sim, p, true, &mut NoObserver, None);
        for (a, b) in m.iter_mut().zip(&off) {
            a.off = Some(OffMetrics::from(b));
        }
    }
    m
}

/// Runs one batch of splitting's paths `specs` (their root samples `p`) with the
/// stabilizer as the study has it, reporting the run to `obs`: each path's metrics and
/// [`PathEnd`].
#[inline(always)]
pub(crate) fn run_paths<L: Lane, O: Observer<L>>(
    sim: &SimSettings,
    score: Score,
    p: &[SampleParams],
    specs: &[PathSpec<'_>],
    obs: &mut O,
) -> Vec<(SampleMetrics, PathEnd)> {
    let at = |i: usize| &p[i.min(p.len() - 1)];
    let x0 = (
        L::from_fn(|i| at(i).initial.alpha),
        L::from_fn(|i| at(i).initial.rate),
    );
    let mut paths = BranchLanes::<L>::new(sim, score, p, specs, x0);
    let m = if sim.hull.is_paper() {
        run_closed_loop::<L, O, PaperHull<L>>(sim, p, false, obs, Some(&mut paths))
    } else {
        run_closed_loop::<L, O, HullLanes<'_, L>>(sim, p, false, obs, Some(&mut paths))
    };
    m.into_iter()
        .enumerate()
        .map(|(i, m)| (m, paths.end(i)))
        .collect()
}

/// The wave moment of a batch: regular, a sum of spectral components, a Markov sea, or
/// none (white noise, whose moment enters as the kicks of the splitting).
enum Excitation<L: Lane> {
    Regular(WaveLanes<L>),
    Irregular(SeaLanes<L>),
    Markov(MarkovSeaLanes<L>),
    Kicks,
}

impl<L: Lane> Excitation<L> {
    /// Drives lane `lane`'s sea from now on with branch `branch` of its noise (only a
    /// Markov sea has noise after its start).
    fn set_branch(&mut self, lane: usize, branch: u32) {
        if let Excitation::Markov(s) = self {
            s.set_branch(lane, branch);
        }
    }

    /// The true wave of the padded batch `padded`; an irregular sea's records are
    /// `given` (one per lane) instead of drawn from the samples' streams when present.
    fn new(
        sim: &SimSettings,
        padded: &[SampleParams],
        keys: &[SampleKey],
        dt: f64,
        given: Option<&[Vec<RegularWave>]>,
    ) -> Self {
        let waves: Vec<RegularWave> = padded.iter().map(|s| s.wave).collect();
        if sim.model.sea == WaveKind::WhiteNoise {
            return Excitation::Kicks;
        }
        if !sim.model.sea.is_irregular() {
            return Excitation::Regular(WaveLanes::new(&waves, dt));
        }
        if sim.model.sea_model == SeaModel::Markov {
            let gammas: Vec<f64> = padded
                .iter()
                .map(|s| match s.sea_state(sim).map(|sea| sea.spectrum) {
                    Some(Spectrum::Jonswap { gamma }) => gamma,
                    _ => 1.0,
                })
                .collect();
            return Excitation::Markov(MarkovSeaLanes::new(
                sim.model.filter_order,
                &gammas,
                &waves,
                keys,
                dt,
            ));
        }
        if let Some(records) = given {
            return Excitation::Irregular(SeaLanes::new(records, &waves, dt));
        }
        // The spectrum's normalisation (or bin integrals) is a quadrature: once per
        // distinct sea state.
        let random_amplitude = sim.model.sea_model == SeaModel::RandomAmplitude;
        let mut last: Option<(SeaState, f64, Vec<f64>)> = None;
        let records: Vec<Vec<RegularWave>> = padded
            .iter()
            .map(|s| {
                let Some(sea) = s.sea_state(sim) else {
                    return vec![s.wave];
                };
                let (norm, bins) = match last.take() {
                    Some((prev, norm, bins)) if prev == sea => (norm, bins),
                    _ if random_amplitude => (0.0, bin_variances(&sea)),
                    _ => (sea.normalisation(), Vec::new()),
                };
                let record = if random_amplitude {
                    realize_for(&sea, &s.extras.key, &bins)
                } else {
                    sea.realize_normalised(&s.extras.key.stream(Purpose::SeaPhases), norm)
                };
                last = Some((sea, norm, bins));
                record
            })
            .collect();
        Excitation::Irregular(SeaLanes::new(&records, &waves, dt))
    }

    #[inline(always)]
    fn step(&mut self, n: u64, t: f64) -> [L; 3] {
        match self {
            Excitation::Regular(w) => w.step(n, t),
            Excitation::Irregular(s) => s.step(n, t),
            Excitation::Markov(s) => s.step(n, t),
            Excitation::Kicks => [L::splat(0.0); 3],
        }
    }
}

/// Advances up to `L::LANES` samples (with the stabilizer off in every lane if
/// `force_off`) from t = 0 to the end or their stop.
#[inline(always)]
fn run_closed_loop<'a, L: Lane, O: Observer<L>, M: RollModel<'a, L>>(
    sim: &'a SimSettings,
    p: &[SampleParams],
    force_off: bool,
    obs: &mut O,
    mut paths: Option<&mut BranchLanes<L>>,
) -> Vec<SampleMetrics> {
    let batch = Batch::<L>::new(sim, p);
    let mut model = M::new(sim, &batch);
    let padded = &batch.padded;
    let dt = sim.dt;
    let sampled = !matches!(sim.control, ControlMode::Continuous);
    let laws: Vec<Law> = padded
        .iter()
        .map(|s| if force_off { Law::Off } else { s.extras.law })
        .collect();
    let all_off = laws.iter().all(|&l| l == Law::Off);
    // The lanes' stream keys: the sea's, the kicks' and the measurement noise's draws.
    let keys: Vec<SampleKey> = padded.iter().map(|s| s.extras.key).collect();

    // The controller's estimate of the wave, for the feed-forward of (15). In an
    // irregular sea the feed-forward is the true moment (an oracle); with exact knowledge
    // of a regular wave the estimate is the same computation: reuse it.
    let waves: Vec<RegularWave> = padded.iter().map(|s| s.wave).collect();
    let estimates: Vec<RegularWave> = padded.iter().map(|s| s.estimate).collect();
    let feedforward = laws.iter().any(|l| l.uses_feedforward());
    let own_estimate = feedforward && !sim.model.sea.is_irregular() && waves != estimates;

    // A digital controller's measurement: noise per control sample, and delay.
    let noisy = sampled
        && !all_off
        && padded.iter().any(|s| {
            let m = &s.extras.measurement;
            m.noise_alpha > 0.0 || m.noise_rate > 0.0
        });
    let mut noise = noisy.then(|| {
        NoiseLanes::new(
            pack(p, |s| s.extras.measurement.noise_alpha),
            pack(p, |s| s.extras.measurement.noise_rate),
            &keys,
        )
    });
    let delay_steps: Vec<u64> = padded
        .iter()
        .map(|s| s.extras.measurement.delay_steps(dt))
        .collect();
    let delay_line = DelayLine::<L>::new(&delay_steps);
    let delay = (sampled && !all_off && delay_line.delays()).then_some(delay_line);

    // The actuator: lanes with states (rate limit, reversal time, mechanism) and lanes
    // whose torque is the saturated command.
    let limits: Vec<ActuatorLimits> = padded.iter().map(|s| s.extras.limits).collect();
    let mechanism = sim.model.actuator == ActuatorModel::Mechanism;
    let ideal = L::Mask::from_fn(|i| !mechanism && limits[i].is_ideal());
    let any_states = !all_off && (mechanism || limits.iter().any(|l| !l.is_ideal()));
    let rotors = RotorLanes::new(
        pack(p, |s| s.actuator.torque_per_omega_squared()),
        pack(p, |s| s.actuator.omega_max),
        &limits,
        sim.model.actuator,
    );

    let law = LawLanes::new(&laws, pack(p, |s| s.gains.k1), pack(p, |s| s.gains.k2));
    let u_max = batch.u_max;
    let h = L::splat(dt);
    let hold = sim.control.hold_steps(dt).unwrap_or(1);
    let records = paths.as_deref().and_then(|b| b.records());
    let mut wave = Excitation::new(sim, padded, &keys, dt, records);
    let mut est = WaveLanes::new(&estimates, dt);
    // White noise: the kicks of the kick–RK4–kick splitting, from each sample's stream.
    let mut kicks = (sim.model.sea == WaveKind::WhiteNoise).then(|| {
        let s0: Vec<f64> = padded.iter().map(|s| s.extras.s0).collect();
        KickLanes::<L>::new(&s0, &keys, dt)
    });
    // Exposure mode: the up-crossings of the study's roll levels.
    let mut crossings = sim
        .exposure
        .as_ref()
        .map(|e| CrossingLanes::<L>::new(e, dt));
    let mut delay = delay;
    let mut rotors = rotors;
    let zero = L::splat(0.0);
    let mut peak_omega = zero;
    let mut held_cmd = zero;
    let mut held_u = zero;

    let (m, x) = drive!(sim, &batch, obs, |n, t, x, live| {
        // Splitting: the lanes whose path draws from a new branch from this step on.
        if let Some(b) = paths.as_deref_mut()
            && b.switches_at(n)
        {
            b.switch(n, |i, branch| {
                wave.set_branch(i, branch);
                if let Some(k) = &mut kicks {
                    k.set_branch(i, branch);
                }
                if let Some(z) = &mut noise {
                    z.set_branch(i, branch);
                }
            });
        }
        let [w0, w1, w2] = wave.step(n, t);
        // The first half kick acts after the grid state (which a digital controller
        // measures) and before the drift; the second after it.
        let (kick_start, kick_end) = match &kicks {
            Some(k) => {
                let (z1, z2) = k.normals(n);
                (k.scale * z1, k.scale * z2)
            }
            None => (zero, zero),
        };
        let xk = if kicks.is_some() {
            kick(x, kick_start)
        } else {
            *x
        };
        // Lanes without the feed-forward multiply it by 0 whatever it is.
        let [e0, e1, e2] = if own_estimate {
            est.step(n, t)
        } else {
            [w0, w1, w2]
        };
        // The hull's plant and law of this step, and its moments (wind).
        let (mut ws, mut es) = ([w0, w1, w2], [e0, e1, e2]);
        let (plant, step_law) = model.step(n, t, &law, &mut ws, &mut es);
        let ([w0, w1, w2], [e0, e1, e2]) = (ws, es);

        if sampled && n.is_multiple_of(hold) {
            let (ya, yr) = match &noise {
                // Fewer than 2^24 measurements per sample (checked by the study).
                Some(noise) => noise.measure((n / hold) as u32, x[0], x[1]),
                None => (x[0], x[1]),
            };
            let c = step_law.command(0, ya, yr, e0);
            match &mut delay {
                Some(line) => line.send(n, c, &mut held_cmd),
                None => held_cmd = c,
            }
        }
        if let Some(line) = &mut delay {
            line.deliver(n, &mut held_cmd);
        }
        if sampled {
            held_u = saturate(held_cmd, u_max);
        }

        // Torques of the lanes with actuator states, set by the command at the step's
        // start.
        let mut rates: Option<StepRates<L>> = None;
        let mut u_states = [zero; 4];
        if any_states {
            let cmd = if sampled {
                held_cmd
            } else {
                step_law.command(0, xk[0], xk[1], e0)
            };
            let r = rotors.rates(cmd, h);
            u_states = rotors.torques(&r, dt);
            rates = Some(r);
        }
        let mut rhs = ClosedLoop {
            law: step_law,
            actuator: MixedActuators {
                u_max,
                ideal,
                states: u_states,
            },
            plant,
            w: [w0, w1, w1, w2],
            e: [e0, e1, e1, e2],
            continuous: !sampled && !all_off,
            cmd0: held_cmd,
            cmd3: held_cmd,
            // Written out: a closure (as in `array::map`) would be compiled without the
            // kernel's instruction set.
            u: if all_off {
                [zero; 4]
            } else {
                [
                    held_u.select(ideal, u_states[0]),
                    held_u.select(ideal, u_states[1]),
                    held_u.select(ideal, u_states[2]),
                    held_u.select(ideal, u_states[3]),
                ]
            },
        };
        let x_new = rk4_step(&xk, h, &mut rhs);
        let x_new = if kicks.is_some() {
            kick(&x_new, kick_end)
        } else {
            x_new
        };
        if let Some(c) = &mut crossings {
            c.count(n, live, x[0], x_new[0]);
        }
        if let Some(b) = paths.as_deref_mut() {
            b.observe(n, live, x_new[0], x_new[1]);
        }

        let mut actuator = None;
        if let Some(r) = &rates {
            rotors.advance(r, dt, n + 1);
            peak_omega = peak_omega.simd_max(rotors.omega.select(live, zero));
            actuator = Some(((r.omega0, r.arm0), (rotors.omega, rotors.arm)));
        }
        StepOut {
            x_new,
            cmd0: rhs.cmd0,
            cmd_end: rhs.cmd3,
            u: rhs.u,
            moment: w0,
            moment_end: w2,
            actuator,
        }
    });
    let rotor_peak = any_states.then_some((peak_omega, !ideal));
    let mut out = finish(sim, &batch, &m, &x, rotor_peak);
    if let (Some(e), Some(c)) = (&sim.exposure, &crossings) {
        for (i, r) in out.iter_mut().enumerate() {
            r.exposure = Some(ExposureMetrics::of(r, e, c.lane(i)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{Isa, Kernel};
    use crate::model::controller::Gains;

    /// The dispatch test's batch, with a gain set per sample as well.
    fn mixed_batch() -> Vec<SampleParams> {
        let mut params = crate::kernel::dispatch::tests::mixed_batch();
        for (i, p) in params.iter_mut().enumerate() {
            p.gains = Gains {
                k1: 1.0 + 0.1 * i as f64,
                k2: 2.0,
            };
        }
        params
    }

    #[test]
    fn with_the_papers_options_the_detailed_kernel_gives_the_fast_kernels_bits() {
        for control in [
            ControlMode::Continuous,
            ControlMode::Sampled { period: 0.004 },
        ] {
            let mut sim = SimSettings::new(1e-3, 10.0);
            sim.control = control;
            let params = mixed_batch();
            let fast = Kernel::Paper.run_on(Isa::Scalar, &sim, &params);
            assert!(
                fast.iter().any(|m| m.capsized) && fast.iter().any(|m| m.saturated_fraction > 0.0)
            );
            for isa in Isa::ALL.into_iter().filter(|i| i.is_available()) {
                assert_eq!(
                    Kernel::Detailed.run_on(isa, &sim, &params),
                    fast,
                    "{control:?} {isa:?}"
                );
            }
        }
    }
}
