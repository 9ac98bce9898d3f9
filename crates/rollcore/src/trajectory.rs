//! Recording one run: the trajectory at a chosen decimation, for plots and MCAP.

use serde::{Deserialize, Serialize};

use crate::actuator::UnbalancedMassActuator;
use crate::metrics::SampleMetrics;
use crate::simulate::{Observer, PointLanes, SampleParams, SimSettings, simulate_observed};

/// A recorded run, one entry per kept sample point (column layout).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time.
    pub t: Vec<f64>,
    /// Roll angle α.
    pub alpha: Vec<f64>,
    /// Roll rate α'.
    pub rate: Vec<f64>,
    /// True wave moment F r(t) sin(Ω t + φ0).
    pub moment: Vec<f64>,
    /// Commanded torque u_cmd of (15).
    pub u_cmd: Vec<f64>,
    /// Delivered torque u (plant units).
    pub u: Vec<f64>,
    /// Rotor speed ω of (20), clamped to ω_max.
    pub omega: Vec<f64>,
    /// sgn A of (19).
    pub sign_a: Vec<f64>,
    /// The command was beyond the actuator's reach.
    pub saturated: Vec<bool>,
}

impl Trajectory {
    /// Number of recorded points.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

struct Recorder {
    every: u64,
    actuator: UnbalancedMassActuator,
    out: Trajectory,
}

impl Observer<f64> for Recorder {
    fn point(&mut self, n: u64, p: &PointLanes<f64>) {
        if !n.is_multiple_of(self.every) {
            return;
        }
        let r = self.actuator.respond(p.u_cmd);
        let o = &mut self.out;
        o.t.push(p.t);
        o.alpha.push(p.alpha);
        o.rate.push(p.rate);
        o.moment.push(p.moment);
        o.u_cmd.push(p.u_cmd);
        o.u.push(p.u);
        o.omega.push(r.omega);
        o.sign_a.push(r.sign_a);
        o.saturated.push(r.saturated);
    }
}

/// Runs one sample and records every `every`-th sample point (every ≥ 1; 0 counts as 1).
///
/// The metrics are those of [`crate::simulate_batch`] for the same sample, bit for bit.
pub fn simulate_recorded(
    sim: &SimSettings,
    params: &SampleParams,
    every: u64,
) -> (SampleMetrics, Trajectory) {
    let mut rec = Recorder {
        every: every.max(1),
        actuator: params.actuator,
        out: Trajectory::default(),
    };
    let metrics = simulate_observed(sim, params, &mut rec);
    (metrics, rec.out)
}
