//! The paper's kernel: plant (14) driven by a regular wave and by the ideal actuator
//! (18)–(20) under the controller (15), continuous or sampled, on SIMD lanes. It computes
//! every sample that uses none of the options beyond the paper.

use crate::kernel::integrate::rk4_step;
use crate::kernel::step::{
    Batch, ClosedLoop, Escape, PaperLaw, Saturated, StepOut, drive, finish, pack,
};
use crate::kernel::{Observer, SampleMetrics};
use crate::lane::Lane;
use crate::model::actuator::saturate;
use crate::model::controller::{ControlMode, paper_law};
use crate::model::wave::{RegularWave, WaveLanes};
use crate::sample::{SampleParams, SimSettings};

/// Runs up to `L::LANES` samples from t = 0 to the end or their stop.
#[inline(always)]
pub(crate) fn run_lanes<L: Lane, O: Observer<L>>(
    sim: &SimSettings,
    p: &[SampleParams],
    obs: &mut O,
) -> Vec<SampleMetrics> {
    let batch = Batch::<L>::new(sim, p);
    let waves: Vec<RegularWave> = batch.padded.iter().map(|s| s.wave).collect();
    let estimates: Vec<RegularWave> = batch.padded.iter().map(|s| s.estimate).collect();
    let (beta, u_max) = (batch.beta, batch.u_max);
    let k1: L = pack(p, |s| s.gains.k1);
    let k2: L = pack(p, |s| s.gains.k2);
    let h = L::splat(sim.dt);
    let hold = sim.control.hold_steps(sim.dt).unwrap_or(1);
    let continuous = matches!(sim.control, ControlMode::Continuous);
    let mut wave = WaveLanes::<L>::new(&waves, sim.dt);
    let mut est = WaveLanes::<L>::new(&estimates, sim.dt);
    // With exact knowledge in every lane the estimate is the same computation: reuse it.
    let exact = waves == estimates;
    let mut held_cmd = L::splat(0.0);
    let mut held_u = L::splat(0.0);

    let (m, x) = drive!(sim, &batch, obs, |n, t, x, _live| {
        let [w0, w1, w2] = wave.step(n, t);
        let [e0, e1, e2] = if exact { [w0, w1, w2] } else { est.step(n, t) };
        if !continuous && n.is_multiple_of(hold) {
            held_cmd = paper_law(k1, k2, x[0], x[1], e0);
            held_u = saturate(held_cmd, u_max);
        }
        let mut rhs = ClosedLoop {
            law: PaperLaw { k1, k2 },
            actuator: Saturated { u_max },
            plant: Escape { beta },
            w: [w0, w1, w1, w2],
            e: [e0, e1, e1, e2],
            continuous,
            cmd0: held_cmd,
            cmd3: held_cmd,
            u: [held_u; 4],
        };
        let x_new = rk4_step(x, h, &mut rhs);
        StepOut {
            x_new,
            cmd0: rhs.cmd0,
            cmd_end: rhs.cmd3,
            u: rhs.u,
            moment: w0,
            moment_end: w2,
            actuator: None,
        }
    });
    finish(sim, &batch, &m, &x, None)
}
