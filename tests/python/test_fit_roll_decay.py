"""rollpy.fit_roll_decay against decay records whose damping is known.

The records are rollpy.simulate trajectories of the uncontrolled linear-restoring ship,
α'' + β α' + β2 |α'| α' + β3 α'³ + α = 0, from α(0) = 0.5 at rest, by the kernel's RK4
at dt = 1e-3, kept every 10 steps (s = 0.01). The fit must return the study's
coefficients within a bound derived from the stencils' truncation error, which the fit's
own sensitivity turns into a bound on each coefficient.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import rollpy

A0 = 0.5


def decay_record(beta: float, beta2: float, beta3: float) -> tuple[np.ndarray, np.ndarray]:
    study = f"""
seed = 1
samples = 1
[sim]
dt = 0.001
duration = 60.0
capsize_threshold = 10.0
capsize_threshold_negative = -10.0
[plant]
beta = {beta!r}
beta2 = {beta2!r}
beta3 = {beta3!r}
restoring = "linear"
[wave]
amplitude = 0.0
omega = 1.0
[initial]
alpha = {A0!r}
[controller]
law = "off"
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
"""
    sim = rollpy.simulate(study, every=10)
    assert sim.trajectory is not None
    return sim.trajectory["t"], sim.trajectory["alpha"]


def truncation_bound(fit: rollpy.DecayFit, beta: float, beta2: float, beta3: float, s: float) -> float:
    """A bound on ‖e‖, the residual the stencils' truncation leaves in φ'' + model.

    The five-point stencils err by s⁴ |φ⁽⁶⁾|/90 on φ'' and s⁴ |φ⁽⁵⁾|/30 on φ'; the
    damping terms' slopes in φ' are β, 2 β2 |φ'| and 3 β3 φ'². The decay of a unit-
    frequency oscillator from A0 has |φ⁽ᵏ⁾| ≤ A0 (1 + O(β)) for every k; 2 A0 bounds
    the derivatives and |φ'| with a margin. The RK4 solution differs from the exact one
    by a smooth O(dt⁴) = 1e-12 function, whose stencil error is far below this.
    """
    d = 2.0 * A0
    per_point = s**4 * d * (1.0 / 90.0 + (beta + 2.0 * beta2 * d + 3.0 * beta3 * d * d) / 30.0)
    return math.sqrt(fit.points) * per_point


@pytest.mark.parametrize(
    "beta, beta2, beta3, cubic",
    [(0.05, 0.1, 0.0, False), (0.05, 0.1, 0.05, True), (0.02, 0.0, 0.0, False)],
)
def test_the_fit_returns_the_simulated_damping_within_its_truncation_bound(
    beta: float, beta2: float, beta3: float, cubic: bool
) -> None:
    t, phi = decay_record(beta, beta2, beta3)
    s = float(t[1] - t[0])
    assert s == pytest.approx(0.01, rel=1e-12)
    fit = rollpy.fit_roll_decay(t, phi, cubic=cubic)
    e = truncation_bound(fit, beta, beta2, beta3, s)
    # Cauchy–Schwarz: the residual e moves coefficient k by at most sensitivity[k] ‖e‖.
    truth = {"beta": beta, "beta2": beta2, "stiffness": 1.0}
    if cubic:
        truth["beta3"] = beta3
    for name, value in truth.items():
        got = getattr(fit, name)
        bound = fit.sensitivity[name] * e
        assert abs(got - value) <= bound, f"{name}: {got} against {value}, bound {bound}"
        # The standard error describes the same residual: it is as small.
        assert fit.stderr[name] <= bound, f"{name}: stderr {fit.stderr[name]}, bound {bound}"
    if not cubic:
        assert fit.beta3 == 0.0 and "beta3" not in fit.stderr
    assert fit.covariance.shape == (len(truth), len(truth))


def test_a_quadratic_fit_of_a_cubic_record_is_told_by_its_uncertainty() -> None:
    # Leaving β3 out of the model leaves its term in the residual: the fit's standard
    # errors grow by orders of magnitude over the truncation-level ones above, so the
    # uncertainty tells the user that the model is short.
    t, phi = decay_record(0.05, 0.1, 0.05)
    short = rollpy.fit_roll_decay(t, phi, cubic=False)
    full = rollpy.fit_roll_decay(t, phi, cubic=True)
    assert short.stderr["beta2"] > 100.0 * full.stderr["beta2"]
    assert short.residual_rms > 100.0 * full.residual_rms


@pytest.mark.parametrize(
    "t, phi, message",
    [
        (np.arange(5.0), np.zeros(5), "at least 12"),
        (np.arange(20.0), np.zeros(19), "1-D of one length"),
        (np.r_[np.arange(10.0), 10.5, np.arange(11.0, 20.0)], np.ones(20), "uniformly spaced"),
        (np.arange(20.0), np.r_[np.ones(19), np.nan], "phi[19] = nan"),
        (np.arange(20.0), np.zeros(20), "does not determine"),
    ],
)
def test_records_it_cannot_fit_are_refused_with_a_value_error(t: np.ndarray, phi: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        rollpy.fit_roll_decay(t, phi)
