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

use crate::kernel::integrate::{Derivative, State};
use crate::kernel::metrics::{EndLanes, MetricsLanes, SampleMetrics};
use crate::kernel::{DIVERGENCE_LIMIT, Observer};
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
    /// Command at stage 3, at the step's end (or the held command).
    pub(crate) cmd3: L,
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
            if stage == 3 {
                self.cmd3 = c;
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
    /// The command at the step's end (the last RK4 stage's, or the held command).
    pub(crate) cmd_end: L,
    /// The true wave moment at the step's start.
    pub(crate) moment: L,
    /// The true wave moment at the step's end.
    pub(crate) moment_end: L,
    /// The actuator's states (ω, a = A / |A|) at the step's start and at its end, when
    /// it has them.
    pub(crate) actuator: Option<((L, L), (L, L))>,
}

/// Whether `_obs` watches the points of lanes like `_state` ([`Observer::WATCHES`]).
#[inline(always)]
pub(crate) fn watches<L: Lane, O: Observer<L>>(_obs: &O, _state: &State<L>) -> bool {
    O::WATCHES
}

/// `v` in every lane of the lane type of `_state`.
#[inline(always)]
pub(crate) fn splat_like<L: Lane>(_state: &State<L>, v: f64) -> L {
    L::splat(v)
}

/// a + (b − a) f, lane-wise.
#[inline(always)]
fn lerp<L: Lane>(a: L, b: L, f: L) -> L {
    a + (b - a) * f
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
    dt: L,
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
            dt: L::splat(sim.dt),
        }
    }

    /// Ends step `n` (its output `s`) from `x`; returns the state the lanes keep and
    /// whether every lane has now stopped. A lane that stops here leaves its last point
    /// (the interpolated capsize crossing, or the last finite state) in `end`.
    #[inline(always)]
    pub(crate) fn apply(
        &self,
        m: &mut MetricsLanes<L>,
        n: u64,
        s: &StepOut<L>,
        x: &State<L>,
        end: Option<&mut EndLanes<L>>,
    ) -> (State<L>, bool) {
        let (u, x_new) = (&s.u, &s.x_new);
        let live = !m.stopped;
        let ok = x_new[0].simd_le(self.threshold)
            & x_new[0].simd_ge(self.low)
            & x_new[1].simd_abs().simd_le(self.limit);
        let stopping = live & !ok;
        let running = live & ok;
        // RK4 quadrature of u² over the step, without its factor h/6 (applied at the end).
        let u0_sq = u[0] * u[0];
        let u3_sq = u[3] * u[3];
        let mid_sq = u[1] * u[1] + u[2] * u[2];
        let effort = u0_sq + u3_sq + mid_sq * L::splat(2.0);
        let saturated = s.cmd0.simd_abs().simd_gt(self.u_max);
        m.actuation(live, saturated, u0_sq, effort);

        let nf = L::splat(n as f64);
        let mut all_stopped = false;
        if stopping.any() {
            let capsized = x_new[0].simd_gt(self.threshold) | x_new[0].simd_lt(self.negative);
            // The level crossed: the negative threshold for a lane below it, else the
            // positive one.
            let level = self
                .negative
                .select(x_new[0].simd_lt(self.negative), self.threshold);
            let frac = m.stop(
                nf,
                stopping,
                capsized,
                level,
                (x[0], x_new[0]),
                saturated,
                [u0_sq, mid_sq, u3_sq],
                effort,
            );
            all_stopped = !running.any();
            if let Some(end) = end {
                let caps = capsized & stopping;
                Self::last_point(end, stopping, (caps, level), frac, n, s, x, self);
            }
        }
        let kept = State::new(
            x_new[0].select(running, x[0]),
            x_new[1].select(running, x[1]),
        );
        m.point(nf, running, kept[0]);
        (kept, all_stopped)
    }

    /// Leaves in `end` the last point of lanes `stopping` in step `n` (output `s`, from
    /// `x`): at the crossing (the part `frac` of the step) of those that capsized, `caps`,
    /// of the capsize level `level`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn last_point(
        end: &mut EndLanes<L>,
        stopping: L::Mask,
        (caps, level): (L::Mask, L),
        frac: L,
        n: u64,
        s: &StepOut<L>,
        x: &State<L>,
        this: &Self,
    ) {
        let (u, x_new) = (&s.u, &s.x_new);
        let nf = L::splat(n as f64);
        {
            // The last point: a capsize's crossing (in time, linearly within the step),
            // a divergence's last finite state.
            let f = frac.select(caps, L::splat(0.0));
            let rate_ok = x_new[1].simd_abs().simd_le(this.limit);
            let st = stopping;
            end.t = ((nf + f) * this.dt).select(st, end.t);
            end.alpha = level.select(caps, x[0]).select(st, end.alpha);
            end.rate = lerp(x[1], x_new[1], f)
                .select(rate_ok, x[1])
                .select(st, end.rate);
            end.moment = lerp(s.moment, s.moment_end, f).select(st, end.moment);
            end.u_cmd = lerp(s.cmd0, s.cmd_end, f).select(st, end.u_cmd);
            end.u = lerp(u[0], u[3], f).select(st, end.u);
            if let (Some(((w0, a0), (w1, a1))), Some((w, a))) = (s.actuator, end.actuator.as_mut())
            {
                *w = lerp(w0, w1, f).select(st, *w);
                *a = lerp(a0, a1, f).select(st, *a);
            }
        }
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
        let zero = $crate::kernel::step::splat_like(&x, 0.0);
        // The last point of each lane: filled at its stop, or after the loop. (Only an
        // observer reads it; without one the compiler drops it.)
        let mut end = $crate::kernel::metrics::EndLanes {
            t: zero,
            alpha: zero,
            rate: zero,
            moment: zero,
            u_cmd: zero,
            u: zero,
            actuator: None,
        };
        let (mut last_cmd, mut last_u, mut last_moment) = (zero, zero, zero);
        let watches = $crate::kernel::step::watches(&*obs, &x);
        let mut n: u64 = 0;
        while n < steps {
            let $n = n;
            let $t = n as f64 * dt;
            let $live = !m.stopped;
            let s: $crate::kernel::step::StepOut<_> = {
                let $x = &x;
                $step
            };
            if let Some(((omega, arm), _)) = s.actuator {
                obs.actuator_state(n, omega, arm);
                if end.actuator.is_none() {
                    end.actuator = Some((zero, zero));
                }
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
            (x, all_stopped) = ends.apply(&mut m, n, &s, &x, watches.then_some(&mut end));
            if watches {
                (last_cmd, last_u, last_moment) = (s.cmd_end, s.u[3], s.moment_end);
                if let (Some((_, (omega, arm))), Some((w, a))) = (s.actuator, end.actuator.as_mut())
                {
                    let running = !m.stopped;
                    *w = omega.select(running, *w);
                    *a = arm.select(running, *a);
                }
            }
            n += 1;
            if all_stopped {
                break;
            }
        }
        // Lanes that ran to the end end there, at the last step's final stage.
        let running = !m.stopped;
        end.t = $crate::kernel::step::splat_like(&x, steps as f64 * dt).select(running, end.t);
        end.alpha = x[0].select(running, end.alpha);
        end.rate = x[1].select(running, end.rate);
        end.moment = last_moment.select(running, end.moment);
        end.u_cmd = last_cmd.select(running, end.u_cmd);
        end.u = last_u.select(running, end.u);
        if watches {
            obs.end(&end);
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
