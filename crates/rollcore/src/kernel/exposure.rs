//! Exposure mode's accounting of one sample (one long stationary record): the exposure
//! observed after the burn-in, whether it capsized after or during the burn-in, and the
//! up-crossings of the study's roll levels.
//!
//! A capsize ends the record: the exposure observed is min(t_cap, T) − T_b for a capsize
//! after the burn-in T_b, and none for one during it (counted apart: it flags a burn-in
//! too short or an initial state too far from the stationary law). The up-crossings of a
//! level a in step n are α_n < a ≤ α_{n+1}, counted for steps that start at or after the
//! burn-in (it is a whole number of steps, so every counted crossing lies after it),
//! including the crossings of the step in which the sample capsizes (they come before
//! the threshold's). Equality counts on the upper side only, so a path that touches a
//! level is counted once; two crossings within one step are missed (a grid bias of
//! O(h) under white noise and O(h²) in a smooth sea, which the test oracles include).

use serde::{Deserialize, Serialize};

use crate::kernel::metrics::SampleMetrics;
use crate::lane::Lane;
use crate::sample::{ExposureSettings, MAX_LEVELS};

/// What exposure mode measures on one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureMetrics {
    /// Time observed after the burn-in: to the end of the record, or to its capsize (or
    /// the stop of a diverged run).
    pub exposure_time: f64,
    /// It capsized after the burn-in: an event of the capsize rate.
    pub capsized: bool,
    /// It capsized during the burn-in (no exposure observed).
    pub burn_in_capsize: bool,
    /// Up-crossings of each of the study's levels after the burn-in (0 beyond them).
    pub upcrossings: [f64; MAX_LEVELS],
}

impl ExposureMetrics {
    /// The exposure accounting of a finished sample with metrics `m`, under settings
    /// `e`, with up-crossing counts `upcrossings`.
    pub(crate) fn of(
        m: &SampleMetrics,
        e: &ExposureSettings,
        upcrossings: [f64; MAX_LEVELS],
    ) -> Self {
        let end = if m.capsized {
            m.capsize_time.unwrap_or(m.run_time)
        } else {
            m.run_time
        };
        let burn_in_capsize = m.capsized && end <= e.burn_in;
        Self {
            exposure_time: (end - e.burn_in).max(0.0),
            capsized: m.capsized && !burn_in_capsize,
            burn_in_capsize,
            upcrossings,
        }
    }
}

/// The up-crossing counters of a batch, lane-wise.
pub(crate) struct CrossingLanes<L: Lane> {
    levels: [L; MAX_LEVELS],
    n: usize,
    from_step: u64,
    counts: [L; MAX_LEVELS],
}

impl<L: Lane> CrossingLanes<L> {
    /// Counters of the levels of `e` for steps of `dt`.
    pub(crate) fn new(e: &ExposureSettings, dt: f64) -> Self {
        let zero = L::splat(0.0);
        let mut levels = [zero; MAX_LEVELS];
        for (l, &a) in levels.iter_mut().zip(e.levels()) {
            *l = L::splat(a);
        }
        Self {
            levels,
            n: e.levels().len(),
            from_step: e.burn_in_steps(dt),
            counts: [zero; MAX_LEVELS],
        }
    }

    /// Counts the up-crossings of step `n` from roll angle `prev` to `now` in lanes
    /// `live` (those running at the step's start).
    #[inline(always)]
    pub(crate) fn count(&mut self, n: u64, live: L::Mask, prev: L, now: L) {
        if n < self.from_step {
            return;
        }
        let (one, zero) = (L::splat(1.0), L::splat(0.0));
        for l in 0..self.n {
            let up = prev.simd_lt(self.levels[l]) & now.simd_ge(self.levels[l]) & live;
            self.counts[l] += one.select(up, zero);
        }
    }

    /// The counts of lane `i`.
    pub(crate) fn lane(&self, i: usize) -> [f64; MAX_LEVELS] {
        let mut c = [0.0; MAX_LEVELS];
        for (x, l) in c.iter_mut().zip(&self.counts) {
            *x = l.extract(i);
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_upward_passage_counts_once_and_downward_ones_never() {
        let e = ExposureSettings::new(0.2, &[0.0, 0.5], None);
        let mut c = CrossingLanes::<f64>::new(&e, 0.1);
        // Steps 0 and 1 lie in the burn-in; then 0 → 0.5 (touching: counts 0 once and
        // 0.5 once), 0.5 → 0.7, back down, and up through both from below.
        let path = [-1.0, 1.0, -1.0, 0.0, 0.5, 0.7, -0.2, 0.6];
        for (n, w) in path.windows(2).enumerate() {
            c.count(n as u64, true, w[0], w[1]);
        }
        let got = c.lane(0);
        assert_eq!(&got[..2], &[2.0, 2.0]);
        assert!(got[2..].iter().all(|&x| x == 0.0));
        // A stopped lane counts nothing.
        let mut d = CrossingLanes::<f64>::new(&e, 0.1);
        d.count(5, false, -1.0, 1.0);
        assert_eq!(d.lane(0)[0], 0.0);
    }
}
