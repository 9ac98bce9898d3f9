//! The hull on the detailed kernel's lanes: the paper's plant (14), or a ship beyond it
//! (a restoring curve, nonlinear damping, parametric modulation, wind), with the
//! controller's knowledge of it. A study's [`crate::HullModel`] picks one type for every
//! batch ([`RollModel`]), so the paper's path keeps its instructions and no result
//! depends on how samples are batched.

use crate::kernel::step::{Batch, Command, Escape, Plant, pack};
use crate::lane::Lane;
use crate::model::controller::LawLanes;
use crate::model::hull::{Envelope, Gust, HullModel, Modulation};
use crate::model::parametric::{EnvelopeLanes, ModulationLanes};
use crate::model::restoring::{HermiteTable, RestoringCurve};
use crate::model::sea::SeaState;
use crate::model::wave::RegularWave;
use crate::model::wind::{WindLanes, gust_record};
use crate::rng::Purpose;
use crate::sample::{SampleParams, SimSettings};

/// The plant and law of each step of a batch, and what the hull adds to the external
/// moment.
pub(crate) trait RollModel<'a, L: Lane>: Sized {
    /// The plant.
    type Plant: Plant<L>;
    /// The law.
    type Law: Command<L>;

    /// The model of a batch under `sim`.
    fn new(sim: &'a SimSettings, batch: &Batch<L>) -> Self;

    /// The plant and law of step `n` (from t), with `law` the lanes' control law; adds
    /// the hull's moments (wind) to the true moments `w` at t, t + dt/2, t + dt, and to
    /// the feed-forward's `e` when the controller measures them.
    fn step(
        &mut self,
        n: u64,
        t: f64,
        law: &LawLanes<L>,
        w: &mut [L; 3],
        e: &mut [L; 3],
    ) -> (Self::Plant, Self::Law);
}

/// The paper's plant: damping β and α − α², the law cancelling α².
pub(crate) struct PaperHull<L> {
    beta: L,
}

impl<'a, L: Lane> RollModel<'a, L> for PaperHull<L> {
    type Plant = Escape<L>;
    type Law = LawLanes<L>;

    #[inline(always)]
    fn new(_sim: &'a SimSettings, batch: &Batch<L>) -> Self {
        Self { beta: batch.beta }
    }

    #[inline(always)]
    fn step(
        &mut self,
        _n: u64,
        _t: f64,
        law: &LawLanes<L>,
        _w: &mut [L; 3],
        _e: &mut [L; 3],
    ) -> (Escape<L>, LawLanes<L>) {
        (Escape { beta: self.beta }, *law)
    }
}

/// A ship's plant at one step: α'' = −β α' − β2 |α'| α' − β3 α'³ − (1 + h) r(α) + m + u
/// (or r(α) + h α with the linear modulation).
#[derive(Clone, Copy)]
pub(crate) struct HullPlant<'a, L> {
    curve: &'a RestoringCurve,
    beta: L,
    beta2: L,
    beta3: L,
    nonlinear_damping: bool,
    modulation: Modulation,
    /// h(τ) at the four stages.
    h: [L; 4],
}

impl<L: Lane> Plant<L> for HullPlant<'_, L> {
    #[inline(always)]
    fn acceleration(&self, stage: usize, alpha: L, rate: L, moment: L, torque: L) -> L {
        let r = self.curve.eval(alpha);
        let restoring = match self.modulation {
            Modulation::None => r,
            Modulation::Curve => r + self.h[stage] * r,
            Modulation::Linear => r + self.h[stage] * alpha,
        };
        let mut damping = self.beta * rate;
        if self.nonlinear_damping {
            damping =
                damping + self.beta2 * rate.simd_abs() * rate + self.beta3 * rate * rate * rate;
        }
        moment + torque - damping - restoring
    }
}

/// The generalised law (15) at one step: it cancels r̂(α) − α, with r̂ the controller's
/// curve (its errors applied) and, with `cancel_parametric`, the modulation.
#[derive(Clone, Copy)]
pub(crate) struct HullLaw<'a, L: Lane> {
    law: LawLanes<L>,
    curve: &'a RestoringCurve,
    scale_error: Option<L>,
    gm_error: Option<(L, &'a HermiteTable)>,
    modulation: Modulation,
    /// ĥ(τ) at the four stages (when the law cancels the modulation).
    h: Option<[L; 4]>,
}

impl<L: Lane> Command<L> for HullLaw<'_, L> {
    #[inline(always)]
    fn command(&self, stage: usize, alpha: L, rate: L, moment_estimate: L) -> L {
        let mut r = self.curve.eval(alpha);
        if let Some(e) = self.scale_error {
            r += e * r;
        }
        if let Some((e, sine)) = self.gm_error {
            r += e * sine.eval(alpha);
        }
        if let Some(h) = self.h {
            r = match self.modulation {
                Modulation::None => r,
                Modulation::Curve => r + h[stage] * r,
                Modulation::Linear => r + h[stage] * alpha,
            };
        }
        self.law
            .command_cancelling(alpha, rate, moment_estimate, r - alpha)
    }
}

/// A ship on lanes: its per-sample coefficients and the modulation and wind of a batch.
pub(crate) struct HullLanes<'a, L: Lane> {
    hull: &'a HullModel,
    beta: L,
    beta2: L,
    beta3: L,
    scale_error: Option<L>,
    gm_error: Option<(L, &'a HermiteTable)>,
    modulation: Option<ModulationLanes<L>>,
    wind: Option<WindLanes<L>>,
    dt: f64,
}

/// Each lane's record of the sea a modulation follows.
fn envelope_records(sim: &SimSettings, padded: &[SampleParams]) -> Option<Vec<Vec<RegularWave>>> {
    match sim.hull.envelope {
        Envelope::Regular => None,
        Envelope::Wave => Some(padded.iter().map(|s| s.wave_record(sim)).collect()),
        Envelope::Sea {
            spectrum,
            components,
        } => {
            // The spectrum's normalisation is a quadrature: once per distinct sea state.
            let mut last: Option<(SeaState, f64)> = None;
            Some(
                padded
                    .iter()
                    .map(|s| {
                        let sea = SeaState {
                            spectrum,
                            significant_amplitude: 1.0,
                            peak_omega: s.extras.hull.encounter_omega,
                            components,
                            ramp_time: 0.0,
                        };
                        let norm = match last {
                            Some((ref prev, norm)) if *prev == sea => norm,
                            _ => sea.normalisation(),
                        };
                        last = Some((sea, norm));
                        sea.realize_normalised(&s.extras.key.stream(Purpose::ParametricSea), norm)
                    })
                    .collect(),
            )
        }
    }
}

impl<'a, L: Lane> RollModel<'a, L> for HullLanes<'a, L> {
    type Plant = HullPlant<'a, L>;
    type Law = HullLaw<'a, L>;

    fn new(sim: &'a SimSettings, batch: &Batch<L>) -> Self {
        let hull = &sim.hull;
        let p = &batch.padded[..];
        let dt = sim.dt;
        let modulation = (hull.modulation != Modulation::None).then(|| {
            let carriers: Vec<RegularWave> = p
                .iter()
                .map(|s| RegularWave {
                    amplitude: s.extras.hull.gm_amplitude_ratio,
                    omega: s.extras.hull.encounter_omega,
                    phase: s.extras.hull.parametric_phase,
                    ramp_time: 0.0,
                })
                .collect();
            let envelope = envelope_records(sim, p).map(|r| EnvelopeLanes::new(&r, dt));
            ModulationLanes::new(&carriers, envelope, dt)
        });
        let steady = pack(p, |s| s.extras.hull.wind_lever);
        let wind = (hull.wind || hull.gust != Gust::None).then(|| match hull.gust {
            Gust::None => WindLanes::steady(steady),
            Gust::Step => WindLanes::step(
                steady,
                pack(p, |s| s.extras.hull.gust_lever),
                pack(p, |s| s.extras.hull.gust_time),
                pack(p, |s| s.extras.hull.gust_rise),
            ),
            Gust::Davenport { components } => {
                // A Davenport gust needs the ship's time unit (checked by the study).
                let omega0 = hull.ship.map_or(1.0, |s| s.omega0_rad_s);
                let records: Vec<Vec<RegularWave>> = p
                    .iter()
                    .map(|s| {
                        let h = &s.extras.hull;
                        gust_record(
                            h.wind_speed,
                            h.wind_kappa,
                            components,
                            omega0,
                            &s.extras.key.stream(Purpose::Gust),
                        )
                    })
                    .collect();
                WindLanes::spectrum(steady, &records, dt)
            }
        });
        Self {
            hull,
            beta: batch.beta,
            beta2: pack(p, |s| s.extras.hull.beta2),
            beta3: pack(p, |s| s.extras.hull.beta3),
            scale_error: hull
                .scale_error
                .then(|| pack(p, |s| s.extras.hull.gz_scale_error)),
            gm_error: hull
                .gm_sine()
                .map(|sine| (pack(p, |s| s.extras.hull.gm_error), sine)),
            modulation,
            wind,
            dt,
        }
    }

    #[inline(always)]
    fn step(
        &mut self,
        n: u64,
        t: f64,
        law: &LawLanes<L>,
        w: &mut [L; 3],
        e: &mut [L; 3],
    ) -> (HullPlant<'a, L>, HullLaw<'a, L>) {
        let zero = L::splat(0.0);
        let h = match &mut self.modulation {
            Some(m) => {
                let [h0, h1, h2] = m.step(n, t);
                [h0, h1, h1, h2]
            }
            None => [zero; 4],
        };
        if let Some(wind) = &mut self.wind {
            let l = wind.at(n, t, self.dt);
            for i in 0..3 {
                w[i] += l[i];
            }
            if self.hull.feedforward_wind {
                for i in 0..3 {
                    e[i] += l[i];
                }
            }
        }
        let hull = self.hull;
        (
            HullPlant {
                curve: &hull.curve,
                beta: self.beta,
                beta2: self.beta2,
                beta3: self.beta3,
                nonlinear_damping: hull.nonlinear_damping,
                modulation: hull.modulation,
                h,
            },
            HullLaw {
                law: *law,
                curve: hull.controller_curve(),
                scale_error: self.scale_error,
                gm_error: self.gm_error,
                modulation: hull.modulation,
                h: hull.cancel_parametric.then_some(h),
            },
        )
    }
}
