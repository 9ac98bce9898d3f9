//! What both kernels share: the lanes of a batch, the step loop that drives a kernel's
//! closed loop, the end of every step (metrics, stops, the observer) and the finish.
//!
//! A kernel is only its closed loop: the body of one RK4 step, which advances the state
//! and says what the actuator did. [`drive!`] runs it from t = 0 to the end of the run or
//! until every lane has stopped; [`finish`] extracts the metrics.
//!
//! `drive!` is a macro, not a function taking the step as a closure or as a method: a
//! closure is a function of its own, compiled without the instruction set of the kernel
//! that calls it (measured: 2.2× the instructions per step), and a struct behind
//! `&mut self` keeps the loop's invariants in memory (10 % more instructions in reloads
//! and spills, measured with callgrind). Expanded in place, the step's locals are the
//! kernel's own.

use crate::kernel::DIVERGENCE_LIMIT;
use crate::kernel::integrate::{Derivative, State};
use crate::kernel::metrics::{MetricsLanes, SampleMetrics};
use crate::lane::{Lane, Mask};
use crate::model::actuator::saturate;
use crate::model::controller::{LawLanes, paper_law};
use crate::model::plant::EscapePlant;
use crate::sample::{SampleParams, SimSettings};

/// Packs one value per sample into a lane; the tail of a short batch repeats the last
/// sample (its results are discarded).
#[inline(always)]
pub(crate) fn pack<L: Lane>(p: &[SampleParams], f: impl Fn(&SampleParams) -> f64) -> L {
    L::from_fn(|i| f(&p[i.min(p.len() - 1)]))
}

/// The samples of one batch of `L::LANES` lanes and what every kernel reads of them.
pub(crate) struct Batch<L: Lane> {
    /// Lanes that hold real samples (the rest repeat the last one).
    pub(crate) n_lanes: usize,
    /// The samples, padded to `L::LANES`.
    pub(crate) padded: Vec<SampleParams>,
    /// Damping β of (14).
    pub(crate) beta: L,
    /// The actuator's torque bound 2 m |A| B ω_max² / scale.
    pub(crate) u_max: L,
    /// Initial state.
    pub(crate) x0: State<L>,
    /// Settling band.
    pub(crate) band: L,
}

impl<L: Lane> Batch<L> {
    /// The lanes of up to `L::LANES` samples `p` (at least one).
    #[inline(always)]
    pub(crate) fn new(sim: &SimSettings, p: &[SampleParams]) -> Self {
        Self {
            n_lanes: p.len().min(L::LANES),
            padded: (0..L::LANES).map(|i| p[i.min(p.len() - 1)]).collect(),
            beta: pack(p, |s| s.plant.beta),
            u_max: pack(p, |s| s.actuator.max_torque()),
            x0: State::new(pack(p, |s| s.initial.alpha), pack(p, |s| s.initial.rate)),
            band: pack(p, |s| {
                sim.settling.for_initial(s.initial.alpha, s.initial.rate)
            }),
        }
    }
}

/// A control law on lanes: the command at RK4 stage `stage` for measured (α, α') and
/// the estimated external moment.
pub(crate) trait Command<L: Lane> {
    /// The command u_cmd.
    fn command(&self, stage: usize, alpha: L, rate: L, moment_estimate: L) -> L;
}

/// The paper's law (15) in every lane.
#[derive(Clone, Copy)]
pub(crate) struct PaperLaw<L> {
    pub(crate) k1: L,
    pub(crate) k2: L,
}

impl<L: Lane> Command<L> for PaperLaw<L> {
    #[inline(always)]
    fn command(&self, _stage: usize, alpha: L, rate: L, moment_estimate: L) -> L {
        paper_law(self.k1, self.k2, alpha, rate, moment_estimate)
    }
}

impl<L: Lane> Command<L> for LawLanes<L> {
    #[inline(always)]
    fn command(&self, _stage: usize, alpha: L, rate: L, moment_estimate: L) -> L {
        LawLanes::command(self, alpha, rate, moment_estimate)
    }
}

/// The roll plant on lanes: the acceleration α'' at RK4 stage `stage`.
pub(crate) trait Plant<L: Lane> {
    /// α'' for state (α, α'), external moment `moment` and delivered torque `torque`.
    fn acceleration(&self, stage: usize, alpha: L, rate: L, moment: L, torque: L) -> L;
}

/// The paper's plant (14) in every lane: damping β, r(α) = α − α².
#[derive(Clone, Copy)]
pub(crate) struct Escape<L> {
    pub(crate) beta: L,
}

impl<L: Lane> Plant<L> for Escape<L> {
    #[inline(always)]
    fn acceleration(&self, _stage: usize, alpha: L, rate: L, moment: L, torque: L) -> L {
        EscapePlant::acceleration(self.beta, alpha, rate, moment, torque)
    }
}

/// How the delivered torque follows from the command at an RK4 stage.
pub(crate) trait Torque<L: Lane> {
    /// The torque at `stage` for command `cmd`.
    fn torque(&self, stage: usize, cmd: L) -> L;
}

/// The ideal actuator (18)–(20) in every lane: the command, saturated.
#[derive(Clone, Copy)]
pub(crate) struct Saturated<L> {
    pub(crate) u_max: L,
}

impl<L: Lane> Torque<L> for Saturated<L> {
    #[inline(always)]
    fn torque(&self, _stage: usize, cmd: L) -> L {
        saturate(cmd, self.u_max)
    }
}

/// Lanes with the ideal actuator (`ideal`) beside lanes whose actuator has states and
/// delivers `states[stage]`.
#[derive(Clone, Copy)]
pub(crate) struct MixedActuators<L: Lane> {
    pub(crate) u_max: L,
    pub(crate) ideal: L::Mask,
    pub(crate) states: [L; 4],
}

impl<L: Lane> Torque<L> for MixedActuators<L> {
    #[inline(always)]
    fn torque(&self, stage: usize, cmd: L) -> L {
        saturate(cmd, self.u_max).select(self.ideal, self.states[stage])
    }
}

/// The closed loop at one step: the plant (14), or a hull beyond it, driven by the
/// external moment and by the actuator's response to the controller, stage by stage.
/// Continuous control evaluates the law at every stage; sampled control holds `cmd0`
/// and `u`.
pub(crate) struct ClosedLoop<L: Lane, C, T, P> {
    pub(crate) law: C,
    pub(crate) actuator: T,
    pub(crate) plant: P,
    /// True wave moment at the four stages.
    pub(crate) w: [L; 4],
    /// The controller's estimate of it.
    pub(crate) e: [L; 4],
    /// The law is evaluated at every stage (continuous control).
    pub(crate) continuous: bool,
    /// Command at stage 0 (or the held command).
    pub(crate) cmd0: L,
    /// Delivered torque at each stage.
    pub(crate) u: [L; 4],
}

impl<L: Lane, C: Command<L>, T: Torque<L>, P: Plant<L>> Derivative<L, 2>
    for ClosedLoop<L, C, T, P>
{
    #[inline(always)]
    fn derivative(&mut self, stage: usize, y: &State<L>) -> State<L> {
        if self.continuous {
            let c = self.law.command(stage, y[0], y[1], self.e[stage]);
            if stage == 0 {
                self.cmd0 = c;
            }
            self.u[stage] = self.actuator.torque(stage, c);
        }
        State::new(
            y[1],
            self.plant
                .acceleration(stage, y[0], y[1], self.w[stage], self.u[stage]),
        )
    }
}

/// What one step of a kernel's closed loop produced.
pub(crate) struct StepOut<L> {
    /// The state at the step's end.
    pub(crate) x_new: State<L>,
    /// The command at the step's start (or the held command).
    pub(crate) cmd0: L,
    /// The delivered torque at the four RK4 stages.
    pub(crate) u: [L; 4],
    /// The true wave moment at the step's start.
    pub(crate) moment: L,
    /// The actuator's states (ω, a = A / |A|) at the step's start, when it has them.
    pub(crate) actuator: Option<(L, L)>,
}

/// What ends every step: the actuator's metrics, the stop of lanes that capsize (past
/// either threshold) or leave the finite range (they keep their last state), and the new
/// sample point.
pub(crate) struct StepEnd<L> {
    u_max: L,
    threshold: L,
    /// The lowest α that runs on: the negative capsize threshold, else −limit.
    low: L,
    /// The negative capsize threshold, else −∞ (no capsize to that side).
    negative: L,
    limit: L,
}

impl<L: Lane> StepEnd<L> {
    /// The end of the steps of `batch` under `sim`.
    #[inline(always)]
    pub(crate) fn new(sim: &SimSettings, batch: &Batch<L>) -> Self {
        let neg = sim.capsize_threshold_negative;
        Self {
            u_max: batch.u_max,
            threshold: L::splat(sim.capsize_threshold),
            low: L::splat(neg.unwrap_or(-DIVERGENCE_LIMIT)),
            negative: L::splat(neg.unwrap_or(f64::NEG_INFINITY)),
            limit: L::splat(DIVERGENCE_LIMIT),
        }
    }

    /// Ends step `n` from `x` to `x_new`, with the command `cmd0` at its start and the
    /// delivered torque `u` at its four stages; returns the state the lanes keep and
    /// whether every lane has now stopped.
    #[inline(always)]
    pub(crate) fn apply(
        &self,
        m: &mut MetricsLanes<L>,
        n: u64,
        cmd0: L,
        u: &[L; 4],
        x: &State<L>,
        x_new: &State<L>,
    ) -> (State<L>, bool) {
        let live = !m.stopped;
        // RK4 quadrature of u² over the step, without its factor h/6 (applied at the end).
        let u0_sq = u[0] * u[0];
        let effort = u0_sq + u[3] * u[3] + (u[1] * u[1] + u[2] * u[2]) * L::splat(2.0);
        m.actuation(live, cmd0.simd_abs().simd_gt(self.u_max), u0_sq, effort);

        let ok = x_new[0].simd_le(self.threshold)
            & x_new[0].simd_ge(self.low)
            & x_new[1].simd_abs().simd_le(self.limit);
        let stopping = live & !ok;
        let nf = L::splat(n as f64);
        let running = live & ok;
        let mut all_stopped = false;
        if stopping.any() {
            let capsized = x_new[0].simd_gt(self.threshold) | x_new[0].simd_lt(self.negative);
            m.stop(nf, stopping, capsized, x[0], x_new[0]);
            all_stopped = !running.any();
        }
        let kept = State::new(
            x_new[0].select(running, x[0]),
            x_new[1].select(running, x[1]),
        );
        m.point(nf, running, kept[0]);
        (kept, all_stopped)
    }
}

/// Runs a batch's closed loop from t = 0 to the end of the run or until every lane has
/// stopped, reporting each sample point to `obs`; evaluates to the metrics'
/// accumulators and the final state.
///
/// `drive!(sim, batch, obs, |n, t, x, live| { ... })`: the block advances state `x`
/// (a `&State`) over step `n` (from t = n dt) and evaluates to its [`StepOut`]; `live`
/// are the lanes still running.
macro_rules! drive {
    ($sim:expr, $batch:expr, $obs:expr, |$n:ident, $t:ident, $x:ident, $live:ident| $step:block) => {{
        let sim: &$crate::sample::SimSettings = $sim;
        let batch = $batch;
        let obs = $obs;
        let steps = sim.run_steps();
        let dt = sim.dt;
        let ends = $crate::kernel::step::StepEnd::new(sim, batch);
        let mut x = batch.x0;
        let mut m = $crate::kernel::metrics::MetricsLanes::new(batch.band, x[0]);
        let mut n: u64 = 0;
        while n < steps {
            let $n = n;
            let $t = n as f64 * dt;
            let $live = !m.stopped;
            let s: $crate::kernel::step::StepOut<_> = {
                let $x = &x;
                $step
            };
            if let Some((omega, arm)) = s.actuator {
                obs.actuator_state(n, omega, arm);
            }
            obs.point(
                n,
                &$crate::kernel::PointLanes {
                    t: $t,
                    alpha: x[0],
                    rate: x[1],
                    moment: s.moment,
                    u_cmd: s.cmd0,
                    u: s.u[0],
                },
            );
            let all_stopped;
            (x, all_stopped) = ends.apply(&mut m, n, s.cmd0, &s.u, &x, &s.x_new);
            n += 1;
            if all_stopped {
                break;
            }
        }
        (m, x)
    }};
}
pub(crate) use drive;

/// The metrics of the batch's real lanes at the end of a run.
/// `rotor_peak`: the peak rotor speed of the lanes whose rotor is a state (the mask);
/// the others' follows from their peak torque by (20).
pub(crate) fn finish<L: Lane>(
    sim: &SimSettings,
    batch: &Batch<L>,
    m: &MetricsLanes<L>,
    x: &State<L>,
    rotor_peak: Option<(L, L::Mask)>,
) -> Vec<SampleMetrics> {
    (0..batch.n_lanes)
        .map(|i| {
            let a = batch.padded[i].actuator;
            let mut r = m.finish(
                i,
                sim,
                |u_sq| a.omega_for(u_sq.sqrt()).min(a.omega_max),
                (x[0].extract(i), x[1].extract(i)),
            );
            if let Some((peak, states)) = rotor_peak
                && states.test(i)
            {
                r.peak_omega = peak.extract(i);
            }
            r
        })
        .collect()
}
