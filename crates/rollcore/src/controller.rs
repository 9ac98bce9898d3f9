//! The paper's controller (eq. 15): feedback linearization with wave feed-forward.
//!
//! u = −F̂ sin(Ω̂ t + φ̂) − k1 α' − α² − k2 α. With an exact estimate of the wave and an
//! unsaturated actuator, the closed loop is the damped oscillator (16)
//! α'' + (β + k1) α' + (1 + k2) α = 0.

use serde::{Deserialize, Serialize};

use crate::error::{ParamError, check_above, check_finite};
use crate::lane::Lane;

/// Feedback gains of eq. (15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// Velocity gain k1: adds to the damping, ζ = (β + k1) / (2 ωn).
    pub k1: f64,
    /// Position gain k2: stiffens the loop, ωn = √(1 + k2).
    pub k2: f64,
}

impl Gains {
    /// Checks the gains are finite and, unless `allow_unstable`, that the closed loop
    /// (16) with plant damping `beta` satisfies the conditions of (17).
    pub fn validate(&self, beta: f64, allow_unstable: bool) -> Result<(), ParamError> {
        check_finite("gains.k1", self.k1)?;
        check_finite("gains.k2", self.k2)?;
        if allow_unstable {
            return Ok(());
        }
        let reason = if beta + self.k1 <= 0.0 {
            format!(
                "beta + k1 = {} is not positive (no damping)",
                beta + self.k1
            )
        } else if 1.0 + self.k2 <= 0.0 {
            format!(
                "1 + k2 = {} is not positive (no restoring stiffness)",
                1.0 + self.k2
            )
        } else {
            return Ok(());
        };
        Err(ParamError::UnstableGains {
            k1: self.k1,
            k2: self.k2,
            beta,
            reason,
        })
    }

    /// Natural frequency of the closed loop (16), ωn = √(1 + k2).
    pub fn natural_frequency(&self) -> f64 {
        (1.0 + self.k2).sqrt()
    }

    /// Damping ratio of the closed loop (16), ζ = (β + k1) / (2 ωn).
    pub fn damping_ratio(&self, beta: f64) -> f64 {
        (beta + self.k1) / (2.0 * self.natural_frequency())
    }
}

/// When the controller is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", tag = "mode", deny_unknown_fields)]
pub enum ControlMode {
    /// At every RK4 stage, as a continuous-time controller.
    #[default]
    Continuous,
    /// Once per sample period, held constant in between (zero-order hold).
    Sampled {
        /// Sample period Tc, a whole multiple of dt.
        period: f64,
    },
}

impl ControlMode {
    /// Steps between two control updates for step `dt` (1 for continuous control).
    pub fn hold_steps(&self, dt: f64) -> Result<u64, ParamError> {
        match *self {
            ControlMode::Continuous => Ok(1),
            ControlMode::Sampled { period } => {
                check_above("control_period", period, 0.0, false)?;
                let k = (period / dt).round();
                if k < 1.0 || ((k * dt - period) / period).abs() > 1e-9 {
                    return Err(ParamError::NotMultipleOfStep {
                        name: "control_period".into(),
                        value: period,
                        dt,
                    });
                }
                Ok(k as u64)
            }
        }
    }
}

/// Control law (15), lane-wise: u = −m̂(t) − k1 α' − α² − k2 α, where m̂ is the
/// controller's estimate of the wave moment.
#[inline(always)]
pub fn paper_law<L: Lane>(k1: L, k2: L, alpha: L, rate: L, moment_estimate: L) -> L {
    -moment_estimate - k1 * rate - alpha * alpha - k2 * alpha
}
