"""`rollcli simulate` against an oracle that shares nothing with the code under test.

The oracle is the paper's model written here from its equations, the plant (14)
α'' = −β α' − α + α² + F sin(Ω t + φ0) + u, the controller (15)
u_cmd = −F̂ sin(Ω̂ t + φ̂) − k1 α' − α² − k2 α and the saturating actuator
u = clip(u_cmd, ±u_max), u_max = 2 m |A| B ω_max² / torque_scale (13), (18)–(20). It is
integrated by scipy's DOP853 (rtol = atol = 1e-13), with events for the capsize crossing
α = 1 and for the switches of the saturation. Every run is replayed with
`rollcli simulate --cell C --sample 0 --csv F --every 1`, whose CSV holds every sample
point n = 0, 1, ... (and, for a capsize, a last row at the interpolated crossing, checked
on its own) and whose printed JSON holds the metrics.

Three regimes:

(i) Forced and uncontrolled (`law = "off"`) near resonance, β = 0.1, Ω = 0.85, F = 0.09,
    above the F ≈ 0.0735 where some start phase capsizes from rest: two phases capsize
    within 40 time units, two do not.
(ii-a) Controlled and saturated without a switch: the feed-forward's estimate is wrong
    (F̂ = 10, Ω̂ = 0, φ̂ = π/2), so |u_cmd| ≥ 5 ≫ u_max and u = −u_max all the time. The
    right-hand side is smooth.
(ii-b) Controlled with exact knowledge and a motor too weak for the wave (u_max = 0.036
    < F = 0.06): the actuator enters and leaves saturation a dozen times.

Why the tolerances are what they are:

- Smooth right-hand side ((i), (ii-a)): RK4's global error is e_h(t) = h⁴ E(t) + O(h⁵).
  The constant is not guessed: each run is made at h and h/2, and the error function
  must scale by 16. In the sup norm over the run ‖e_h‖ / ‖e_{h/2}‖ ∈ [14, 18], and point
  by point ‖e_h − 16 e_{h/2}‖ ≤ ‖e_h‖ / 8. The slack is the next term: relative to the
  first it is h · |E5| / |E4| / 2, a few per cent at h = 0.02 for rates of order 1-3
  (ω = Ω, the natural frequency 1, the escape rate ≈ 0.95 at the hilltop). RK4 with its
  third stage at h instead of h/2 is first order (Σ b_i c_i = 2/3 ≠ 1/2): ratio ≈ 2. A
  wrong sign of α² converges to another solution: ratio ≈ 1.
- Capsize time: rollcli interpolates α linearly within the step that crosses. The same
  rule on the oracle's values at rollcli's grid differs from rollcli's time by at most
  max(|e_n|, |e_{n+1}|) / slope to first order (the two partial derivatives of the rule
  sum to dt / (α_{n+1} − α_n)); e_{n+1} is at most e^{L h} ≈ 1.03 times the run's worst
  error (L ≤ 1.2 is the flow's Lipschitz constant near α = 1), so the bound is
  1.1 ‖e‖ / slope. Against the exact event time the interpolation adds its own
  h² max|α''| / (8 slope).
- Non-smooth right-hand side ((ii-b)): u = clip(u_cmd) is continuous with a kink where
  |u_cmd| = u_max, so α''' jumps by a = [du/dt] there (−du_cmd/dt entering saturation,
  +du_cmd/dt leaving it). RK4's α' update over a step is, to leading order, Simpson's
  rule on α'' = g(t); for g = a (t − t_s)₊ with t_s = t_n + θ h Simpson errs by
  a h² S(θ), S(θ) = (2/3)(1/2 − θ)₊ + (1 − θ)/6 − (1 − θ)²/2 (|S| ≤ 1/24): a local
  error of order h², not h⁵. Each kink's error is then carried by the variational
  equation (the saltation matrix is the identity because u is continuous):
  e(t) ≈ Σ_s Φ(t) Φ(t_{n_s+1})⁻¹ (0, a_s h² S(θ_s)) + O(h³). The test computes that sum
  from the oracle (Φ is integrated with the state) and asks that rollcli's error equal
  it to within ‖e − P‖ ≤ 0.1 ‖P‖: the neglected O(h³) kink terms and the h⁴ smooth part
  are smaller by a factor of order h · 2 (2 = the closed loop's ωn) = 0.02 at h = 0.01.
- The oracle's own error is checked, not assumed: a second DOP853 run at rtol = 1e-12
  (whose error bounds that of the first) must agree with it to within 1 % of the
  smallest RK4 error it is used to measure.
- The CSV's other columns follow from its α and α' by the formulas, to rounding:
  a few ulps of the terms' magnitudes, and the rotated sine within
  (4 · 1024 + |Ω t + φ0| + 4) eps (1024 half-step rotations between re-anchorings).

An irregular sea is out of scope here.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import pytest
from _rollcli import find_rollcli
from scipy.integrate import solve_ivp

EPS = np.finfo(float).eps
THRESHOLD = 1.0

# The actuator of every study: the paper's masses on a ~100 t vessel (torque scale 1e6).
MASS, ARM, ECC, OMEGA_MAX, TORQUE_SCALE = 15.0, 3.0, 1.0, 20.0, 1.0e6
K_T = 2.0 * MASS * ARM * ECC / TORQUE_SCALE  # plant torque per ω², (13)
U_MAX = K_T * OMEGA_MAX**2  # 0.036


@dataclass(frozen=True)
class Case:
    """One run of the paper's model, as the oracle sees it."""

    beta: float
    amplitude: float
    omega: float
    phase: float
    alpha0: float
    duration: float
    law: str  # "off" or "paper"
    k1: float = 0.0
    k2: float = 0.0
    est_amplitude: Optional[float] = None  # None: exact knowledge
    est_omega: Optional[float] = None
    est_phase: Optional[float] = None

    def wave(self, t):
        return self.amplitude * np.sin(self.omega * t + self.phase)

    def estimate(self, t):
        if self.est_amplitude is None:
            return self.wave(t)
        return self.est_amplitude * np.sin(self.est_omega * t + self.est_phase)

    def estimate_rate(self, t):
        if self.est_amplitude is None:
            return self.amplitude * self.omega * np.cos(self.omega * t + self.phase)
        return self.est_amplitude * self.est_omega * np.cos(self.est_omega * t + self.est_phase)

    def u_cmd(self, t, a, r):
        """The paper's law (15)."""
        if self.law == "off":
            return 0.0 * a
        return -self.estimate(t) - self.k1 * r - a * a - self.k2 * a

    def accel(self, t, a, r, u):
        """The plant (14)."""
        return -self.beta * r - a + a * a + self.wave(t) + u

    def mode_at(self, t, a, r) -> int:
        c = self.u_cmd(t, a, r)
        return 1 if c > U_MAX else (-1 if c < -U_MAX else 0)

    def u_in_mode(self, mode, t, a, r):
        return self.u_cmd(t, a, r) if mode == 0 else mode * U_MAX

    def jacobian(self, mode, a):
        if self.law != "off" and mode == 0:
            # Unsaturated: u cancels α², the closed loop is (16).
            return np.array([[0.0, 1.0], [-(1.0 + self.k2), -(self.beta + self.k1)]])
        return np.array([[0.0, 1.0], [-1.0 + 2.0 * a, -self.beta]])


@dataclass
class Switch:
    t: float
    jump: float  # a = [du/dt] across the kink
    entering: bool


class Reference:
    """DOP853 solution, integrated mode by mode (unsaturated, +u_max, −u_max) so that
    every segment has a smooth right-hand side; with the fundamental matrix Φ(t)."""

    def __init__(self, case: Case, rtol: float = 1e-13):
        self.case = case
        self.segments = []  # (t0, t1, dense solution, mode)
        self.switches: list[Switch] = []
        self.capsize_time: Optional[float] = None
        self._integrate(rtol)

    def _integrate(self, rtol):
        c = self.case
        t = 0.0
        y = np.array([c.alpha0, 0.0, 1.0, 0.0, 0.0, 1.0])
        mode = 0 if c.law == "off" else c.mode_at(0.0, y[0], y[1])
        while t < c.duration:
            def rhs(t, y, mode=mode):
                a, r = y[0], y[1]
                acc = c.accel(t, a, r, c.u_in_mode(mode, t, a, r))
                phi = c.jacobian(mode, a) @ y[2:].reshape(2, 2)
                return np.concatenate([[r, acc], phi.ravel()])

            capsize = lambda t, y: y[0] - THRESHOLD  # noqa: E731
            capsize.terminal, capsize.direction = True, 1
            events = [capsize]
            if c.law != "off":
                if mode == 0:
                    up = lambda t, y: c.u_cmd(t, y[0], y[1]) - U_MAX  # noqa: E731
                    down = lambda t, y: c.u_cmd(t, y[0], y[1]) + U_MAX  # noqa: E731
                    up.terminal, up.direction = True, 1
                    down.terminal, down.direction = True, -1
                    events += [up, down]
                else:
                    leave = lambda t, y, m=mode: c.u_cmd(t, y[0], y[1]) - m * U_MAX  # noqa: E731
                    leave.terminal, leave.direction = True, -mode
                    events.append(leave)
            sol = solve_ivp(rhs, (t, c.duration), y, method="DOP853", rtol=rtol, atol=rtol,
                            dense_output=True, events=events)
            assert sol.success, sol.message
            self.segments.append((t, sol.t[-1], sol.sol, mode))
            if sol.status != 1:
                break
            t, y = sol.t[-1], sol.y[:, -1]
            if len(sol.t_events[0]):
                # Past the hilltop α runs off to +∞ in finite time; half a time unit more
                # covers the step that crosses at any dt used here.
                self.capsize_time = t
                more = solve_ivp(rhs, (t, t + 0.5), y, method="DOP853", rtol=rtol, atol=rtol,
                                 dense_output=True)
                assert more.success, more.message
                self.segments.append((t, more.t[-1], more.sol, mode))
                break
            # A kink of u: its time and the jump of du/dt across it.
            a, r = y[0], y[1]
            new = (1 if c.u_cmd(t, a, r) > 0 else -1) if mode == 0 else 0
            u_before = c.u_in_mode(mode, t, a, r)
            acc = c.accel(t, a, r, u_before)
            rate = -c.estimate_rate(t) - c.k1 * acc - 2.0 * a * r - c.k2 * r  # du_cmd/dt
            self.switches.append(Switch(t, rate if new == 0 else -rate, entering=new != 0))
            mode = new

    def __call__(self, t) -> np.ndarray:
        """State and Φ (6 rows) at the times t (each at most the end of the solution)."""
        t = np.asarray(t, dtype=float)
        out = np.full((6, t.size), np.nan)
        for i, (t0, t1, sol, _) in enumerate(self.segments):
            last = i == len(self.segments) - 1
            m = (t >= t0) & ((t <= t1) if last else (t < t1))
            if m.any():
                out[:, m] = sol(t[m])
        assert not np.isnan(out).any(), "time outside the reference solution"
        return out

    def saturated_measure(self) -> float:
        return sum(t1 - t0 for t0, t1, _, mode in self.segments if mode != 0)


@dataclass
class Run:
    metrics: dict
    t: np.ndarray
    cols: dict  # column name -> np.ndarray (saturated: bool), at the sample points t_n = n h
    dt: float
    # A capsized run's CSV ends with the interpolated crossing (t = capsize_time, α = the
    # threshold, the other columns linear within the step), not a sample point: kept here.
    crossing: Optional[dict] = None


def run_simulate(study: Path, tmp: Path, cell: int, dt: float) -> Run:
    csv_path = tmp / f"cell{cell}_dt{dt}.csv"
    cmd = [str(find_rollcli()), "simulate", str(study), "--cell", str(cell), "--sample", "0",
           "--csv", str(csv_path), "--every", "1", "--set", f"sim.dt={dt!r}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        pytest.fail(f"$ {' '.join(cmd)}\nexit {proc.returncode}\n{proc.stderr}")
    with csv_path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "saturated"}
    cols["saturated"] = np.array([r["saturated"] == "true" for r in rows])
    metrics = json.loads(proc.stdout)["metrics"]
    crossing = None
    if metrics["capsized"]:
        crossing = {k: v[-1] for k, v in cols.items()}
        cols = {k: v[:-1] for k, v in cols.items()}
    return Run(metrics, cols["t"], cols, dt, crossing)


def study_text(case_axes: str, law_block: str, duration: float, alpha0: float) -> str:
    return f"""\
samples = 1

[sim]
dt = 0.02
duration = {duration!r}

[plant]
beta = 0.1

{case_axes}

[actuator]
mass = {MASS!r}
arm = {ARM!r}
eccentricity = {ECC!r}
omega_max = {OMEGA_MAX!r}
torque_scale = {TORQUE_SCALE!r}

[initial]
alpha = {alpha0!r}

{law_block}
"""


def errors(run: Run, ref: Reference) -> np.ndarray:
    """rollcli minus the oracle at every sample point: rows α, α'."""
    x = ref(run.t)
    return np.vstack([run.cols["alpha"] - x[0], run.cols["rate"] - x[1]])


def check_columns_follow_the_model(run: Run, case: Case) -> None:
    """Each CSV row's moment, command, torque, ω, sgn A and saturation from its t, α, α'."""
    t, a, r = run.t, run.cols["alpha"], run.cols["rate"]
    arg = case.omega * t + case.phase
    bound = case.amplitude * (4 * 1024 + np.abs(arg) + 4) * EPS
    dev = np.abs(run.cols["moment"] - case.wave(t))
    assert (dev <= bound).all(), f"wave moment off by {dev.max():.3g} (bound {bound.max():.3g})"
    if case.law != "off":
        # rollcli's feed-forward is its rotated sine (the moment column when exact).
        if case.est_amplitude is None:
            estimate, est_bound = run.cols["moment"], 0.0
        else:
            estimate = case.estimate(t)
            est_arg = np.abs(case.est_omega * t + case.est_phase)
            est_bound = abs(case.est_amplitude) * (4 * 1024 + est_arg + 4) * EPS
        u_cmd = -estimate - case.k1 * r - a * a - case.k2 * a
        scale = np.abs(estimate) + np.abs(case.k1 * r) + a * a + np.abs(case.k2 * a)
        dev = np.abs(run.cols["u_cmd"] - u_cmd)
        bound = 8 * EPS * scale + est_bound
        if run.crossing is None and len(t) >= 2:
            # The row at the end of the run holds the command of the last RK4 stage: law
            # (15) at x4 = x_n + h k3, t_{n+1} (rollcli's EndLanes), not at the final state.
            end_cmd, end_bound = last_stage_command(run, case)
            dev[-1] = abs(run.cols["u_cmd"][-1] - end_cmd)
            bound[-1] = end_bound + np.broadcast_to(est_bound, dev.shape)[-1]
        assert (dev <= bound).all(), f"u_cmd is not law (15): off by {dev.max():.3g}"
    cmd = run.cols["u_cmd"]
    saturated = np.abs(cmd) > U_MAX * (1 + 4 * EPS)
    unsaturated = np.abs(cmd) < U_MAX * (1 - 4 * EPS)
    assert (run.cols["saturated"][saturated]).all() and not (run.cols["saturated"][unsaturated]).any()
    u = run.cols["u"]
    assert (u[unsaturated] == cmd[unsaturated]).all(), "an unsaturated command is not delivered as is"
    assert np.allclose(u[saturated], np.sign(cmd[saturated]) * U_MAX, rtol=4 * EPS, atol=0)
    omega = np.minimum(np.sqrt(np.abs(cmd) / K_T), OMEGA_MAX)  # (20), clamped
    assert np.allclose(run.cols["omega"], omega, rtol=4 * EPS, atol=0), "ω is not (20)"
    assert (run.cols["sign_a"] == np.where(cmd >= 0, 1.0, -1.0)).all(), "sgn A is not (19)"


def last_stage_command(run: Run, case: Case) -> tuple[float, float]:
    """Law (15) at the last RK4 stage of the run's last step, recomputed from the row
    before it, and a bound on its rounding: the stages k1..k3 each carry a relative
    error of a few ulps of the sum of the plant's terms A, and rollcli's rotated-sine
    wave (and, with exact knowledge, its estimate) is off the exact sine by up to
    W = F (4·1024 + |Ω t + φ| + 4) ε (the moment column's bound), so each stage's
    acceleration by up to 2 W; x4 = x_n + h k3 is then within
    δ = 16 ε (|x_n| + h A) + 4 h W of rollcli's (two roundings, and the stage chain,
    whose factors h/2 |∂f/∂x| are below 1 here, at most doubles a stage's error), which
    moves the law by at most (k1 + 2|α4| + k2) δ, on top of its own 8 ε of its terms.
    The feed-forward at the end is, with exact knowledge, rollcli's own moment there
    (the row's moment column), as for every other row."""
    h = run.dt
    t_n = run.t[-2]
    x = np.array([run.cols["alpha"][-2], run.cols["rate"][-2]])

    def f(t: float, y: np.ndarray) -> tuple[np.ndarray, float]:
        u = float(np.clip(case.u_cmd(t, y[0], y[1]), -U_MAX, U_MAX))
        terms = abs(case.beta * y[1]) + abs(y[0]) + y[0] ** 2 + abs(case.wave(t)) + abs(u)
        return np.array([y[1], case.accel(t, y[0], y[1], u)]), terms

    k1, a1 = f(t_n, x)
    k2, a2 = f(t_n + h / 2, x + h / 2 * k1)
    k3, a3 = f(t_n + h / 2, x + h / 2 * k2)
    x4 = x + h * k3
    t_end = run.t[-1]
    estimate = run.cols["moment"][-1] if case.est_amplitude is None else case.estimate(t_end)
    cmd = float(-estimate - case.k1 * x4[1] - x4[0] ** 2 - case.k2 * x4[0])
    wave_err = case.amplitude * (4 * 1024 + abs(case.omega * t_end + case.phase) + 4) * EPS
    delta = 16 * EPS * (np.abs(x).max() + h * max(a1, a2, a3)) + 4 * h * wave_err
    scale = abs(estimate) + abs(case.k1 * x4[1]) + x4[0] ** 2 + abs(case.k2 * x4[0])
    return cmd, 8 * EPS * scale + (case.k1 + 2 * abs(x4[0]) + case.k2) * delta


def check_fourth_order(coarse: Run, fine: Run, ref: Reference, loose: Reference, what: str) -> None:
    """‖e_h‖/‖e_{h/2}‖ ∈ [14, 18] per component and ‖e_h − 16 e_{h/2}‖ ≤ ‖e_h‖/8."""
    assert math.isclose(fine.dt * 2, coarse.dt)
    n = min(len(coarse.t), (len(fine.t) + 1) // 2)
    e_h = errors(coarse, ref)[:, :n]
    e_h2 = errors(fine, ref)[:, : 2 * n : 2]
    assert e_h2.shape == e_h.shape
    # The oracle is two orders of magnitude better than what it measures.
    x_tight, x_loose = ref(fine.t), loose(fine.t)
    ref_err = np.abs(x_tight[:2] - x_loose[:2]).max()
    for i, name in enumerate(("alpha", "rate")):
        big, small = np.abs(e_h[i]).max(), np.abs(e_h2[i]).max()
        assert ref_err < 0.01 * small, f"{what}: oracle error {ref_err:.3g} vs RK4 error {small:.3g}"
        ratio = big / small
        assert 14.0 <= ratio <= 18.0, (
            f"{what}: {name} error {big:.3g} at dt={coarse.dt}, {small:.3g} at dt={fine.dt}: "
            f"ratio {ratio:.3f}, not the 16 of a 4th-order method"
        )
        dev = np.abs(e_h[i] - 16.0 * e_h2[i]).max()
        assert dev <= big / 8, f"{what}: {name} error function does not scale as h^4 ({dev:.3g} vs {big:.3g})"


# ---------------------------------------------------------------------------- (i)

OFF_F, OFF_OMEGA, OFF_T = 0.09, 0.85, 40.0
OFF_PHASES = [0.0, 1.571, 3.142, 4.712]
OFF_DT = 0.02


def off_case(phase: float) -> Case:
    return Case(beta=0.1, amplitude=OFF_F, omega=OFF_OMEGA, phase=phase, alpha0=0.0,
                duration=OFF_T, law="off")


@pytest.fixture(scope="module")
def off_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("off")
    study = tmp / "off.toml"
    study.write_text(study_text(
        f"[wave]\namplitude = {OFF_F!r}\nomega = {OFF_OMEGA!r}\nphase = {json.dumps(OFF_PHASES)}",
        '[controller]\nlaw = "off"', OFF_T, 0.0))
    out = []
    for cell, phase in enumerate(OFF_PHASES):
        case = off_case(phase)
        out.append((case, Reference(case), Reference(case, rtol=1e-12),
                    run_simulate(study, tmp, cell, OFF_DT),
                    run_simulate(study, tmp, cell, OFF_DT / 2)))
    capsized = [ref.capsize_time is not None for _, ref, *_ in out]
    assert any(capsized) and not all(capsized), "the forced regime must mix capsizes and survivals"
    return out


def test_uncontrolled_forced_trajectories_converge_at_fourth_order(off_runs):
    for case, ref, loose, coarse, fine in off_runs:
        check_fourth_order(coarse, fine, ref, loose, f"phase {case.phase}")


def test_uncontrolled_capsize_flag_and_time_match_the_oracle(off_runs):
    for case, ref, _, coarse, fine in off_runs:
        for run in (coarse, fine):
            m, h = run.metrics, run.dt
            what = f"phase {case.phase}, dt {h}"
            assert m["capsized"] == (ref.capsize_time is not None), what
            assert not m["diverged"], what
            if not m["capsized"]:
                assert m["capsize_time"] is None and m["run_time"] == pytest.approx(OFF_T, abs=1e-12)
                continue
            worst = np.abs(errors(run, ref)[0]).max()
            # The oracle's own linear interpolation within the crossing step, on
            # rollcli's grid t_n = n h (the first grid point beyond the threshold).
            n_last = len(run.t) - 1  # rollcli's last point is the one before the crossing
            grid = np.arange(n_last + 3) * h
            alpha = ref(grid)[0]
            k = int(np.argmax(alpha > THRESHOLD))
            assert alpha[k] > THRESHOLD and k >= 1
            assert abs(k - 1 - n_last) <= 1, f"{what}: crossing step {k - 1} vs rollcli's {n_last}"
            slope = (alpha[k] - alpha[k - 1]) / h
            same_rule = (k - 1 + (THRESHOLD - alpha[k - 1]) / (alpha[k] - alpha[k - 1])) * h
            bound = 1.1 * worst / slope
            assert abs(m["capsize_time"] - same_rule) <= bound, (
                f"{what}: capsize at {m['capsize_time']!r}, the oracle interpolated {same_rule!r}, "
                f"bound {bound:.3g}")
            # Against the exact crossing, the interpolation error adds h² max|α''| / (8 slope).
            tc = ref.capsize_time
            x = ref(np.linspace(tc - h, tc, 5))
            acc = np.abs(case.accel(np.linspace(tc - h, tc, 5), x[0], x[1], 0.0)).max()
            bound_exact = bound + h * h * acc / (8 * slope) * 1.1
            assert abs(m["capsize_time"] - tc) <= bound_exact, (
                f"{what}: capsize at {m['capsize_time']!r}, exact {tc!r}, bound {bound_exact:.3g}")
            assert m["run_time"] == m["capsize_time"]
            # The CSV's last row is that crossing: t_c, α = the threshold, and the moment
            # linear between the step's ends, off the true one by at most h²/8 max|moment''|
            # (= F Ω² here, no ramp), plus its rounding (the bound of the sample points).
            c = run.crossing
            assert c is not None and c["t"] == m["capsize_time"] and c["alpha"] == THRESHOLD, what
            arg = abs(case.omega * c["t"] + case.phase)
            lin = h * h / 8 * case.amplitude * case.omega**2
            rnd = case.amplitude * (4 * 1024 + arg + 4) * EPS
            assert abs(c["moment"] - case.wave(np.array([c["t"]]))[0]) <= lin + rnd, what
            assert c["u_cmd"] == 0.0 and c["u"] == 0.0


def test_uncontrolled_metrics_match_the_oracle(off_runs):
    for case, ref, _, coarse, fine in off_runs:
        for run in (coarse, fine):
            m, h = run.metrics, run.dt
            what = f"phase {case.phase}, dt {h}"
            e = errors(run, ref)
            worst = 1.1 * np.abs(e[0]).max()  # one more step of growth for the last point
            alpha = run.cols["alpha"]
            if m["capsized"]:
                c = run.crossing
                assert c is not None
                # final_alpha, final_rate: the last sample point's state, before the crossing.
                assert m["final_alpha"] == alpha[-1] and m["final_rate"] == run.cols["rate"][-1]
                # The oracle at the points 0..n before the crossing, and the crossing.
                points = np.append(ref(run.t)[0], THRESHOLD)
                alpha = np.append(alpha, c["alpha"])
                # The trapezoid rule on them, the last part of a step (t_n to t_c) on
                # its chord, as rollcli integrates: the same rule on values within
                # `worst` of rollcli's moves the RMS by at most `worst`.
                sq = points**2
                t_n, t_c = run.t[-1], m["capsize_time"]
                integral = h * (math.fsum(sq[:-1]) - 0.5 * (sq[0] + sq[-2])) + 0.5 * (t_c - t_n) * (sq[-2] + sq[-1])
                rms_ref = math.sqrt(integral / t_c)
            else:
                steps = round(OFF_T / h)
                points = ref(np.arange(steps + 1) * h)[0]  # 0..steps, the end included
                assert run.t[-1] == OFF_T and len(run.t) == steps + 1, what
                end = ref([OFF_T])[:2, 0]
                assert m["final_alpha"] == alpha[-1] and abs(m["final_alpha"] - end[0]) <= worst, what
                assert abs(m["final_rate"] - end[1]) <= 1.1 * np.abs(e[1]).max(), what
                sq = points**2
                rms_ref = math.sqrt(h * (math.fsum(sq) - 0.5 * (sq[0] + sq[-1])) / OFF_T)
            assert m["peak_abs_alpha"] == np.abs(alpha).max(), what
            assert abs(m["peak_abs_alpha"] - np.abs(points).max()) <= worst, what
            assert abs(m["rms_alpha"] - rms_ref) <= worst, what
            assert m["saturated_fraction"] == 0.0 and m["saturation_episodes"] == 0
            assert m["control_effort"] == 0.0 and m["peak_omega"] == 0.0
            assert not m["settled"] and m["settling_time"] is None


def test_uncontrolled_columns_follow_the_model(off_runs):
    for case, _, _, coarse, fine in off_runs:
        for run in (coarse, fine):
            assert (run.cols["u_cmd"] == 0.0).all() and (run.cols["u"] == 0.0).all()
            check_columns_follow_the_model(run, case)


# --------------------------------------------------------------------------- (ii)

CTL_F, CTL_OMEGA, CTL_PHASE, CTL_ALPHA0 = 0.06, 0.85, 0.3, 0.2
GAINS = '[[gains]]\nname = "paper"\nk1 = 2.0\nk2 = 3.0'


def controlled_case(duration: float, estimate: bool) -> Case:
    est = dict(est_amplitude=10.0, est_omega=0.0, est_phase=math.pi / 2) if estimate else {}
    return Case(beta=0.1, amplitude=CTL_F, omega=CTL_OMEGA, phase=CTL_PHASE, alpha0=CTL_ALPHA0,
                duration=duration, law="paper", k1=2.0, k2=3.0, **est)


def controlled_study(tmp: Path, duration: float, estimate: bool) -> Path:
    wave = f"[wave]\namplitude = {CTL_F!r}\nomega = {CTL_OMEGA!r}\nphase = {CTL_PHASE!r}"
    if estimate:
        wave += f"\n\n[estimate]\namplitude = 10.0\nomega = 0.0\nphase = {math.pi / 2!r}"
    path = tmp / ("estimate.toml" if estimate else "exact.toml")
    path.write_text(study_text(wave, GAINS, duration, CTL_ALPHA0))
    return path


def test_saturated_without_switches_converges_at_fourth_order(tmp_path):
    T = 40.0
    case = controlled_case(T, estimate=True)
    ref, loose = Reference(case), Reference(case, rtol=1e-12)
    assert not ref.switches and ref.segments[0][3] == -1, "the case must stay saturated at -u_max"
    study = controlled_study(tmp_path, T, estimate=True)
    coarse, fine = (run_simulate(study, tmp_path, 0, h) for h in (0.02, 0.01))
    check_fourth_order(coarse, fine, ref, loose, "saturated at -u_max")
    for run in (coarse, fine):
        check_columns_follow_the_model(run, case)
        assert run.cols["saturated"].all()
        assert np.allclose(run.cols["u"], -U_MAX, rtol=4 * EPS, atol=0)
        m = run.metrics
        assert m["saturated_fraction"] == 1.0 and m["saturation_episodes"] == 1
        assert m["peak_omega"] == pytest.approx(OMEGA_MAX, rel=4 * EPS) and not m["capsized"]


def kink_prediction(run: Run, ref: Reference) -> np.ndarray:
    """Σ_s Φ(t) Φ(t_{n_s+1})⁻¹ (0, a_s h² S(θ_s)) at rollcli's points t ≥ t_{n_s+1}."""
    h = run.dt
    x = ref(run.t)
    phi_t = x[2:].reshape(2, 2, -1)
    pred = np.zeros((2, run.t.size))
    for s in ref.switches:
        n = math.floor(s.t / h)
        theta = s.t / h - n
        simpson = (2 / 3) * max(0.5 - theta, 0.0) + (1 - theta) / 6 - (1 - theta) ** 2 / 2
        t_inj = (n + 1) * h
        phi_inj = ref([t_inj])[2:, 0].reshape(2, 2)
        delta = np.linalg.solve(phi_inj, np.array([0.0, s.jump * h * h * simpson]))
        later = run.t >= t_inj - 1e-9 * h
        pred[:, later] += np.einsum("ijk,j->ik", phi_t[:, :, later], delta)
    return pred


def test_saturation_switches_give_the_derived_second_order_kink_error(tmp_path):
    T = 20.0
    case = controlled_case(T, estimate=False)
    ref = Reference(case)
    loose = Reference(case, rtol=1e-12)
    assert len(ref.switches) >= 8, f"only {len(ref.switches)} switches"
    assert ref.capsize_time is None
    study = controlled_study(tmp_path, T, estimate=False)
    for h in (0.01, 0.005):
        run = run_simulate(study, tmp_path, 0, h)
        what = f"dt {h}"
        e = errors(run, ref)
        pred = kink_prediction(run, ref)
        size = np.abs(pred).max()
        x_tight, x_loose = ref(run.t), loose(run.t)
        assert np.abs(x_tight[:2] - x_loose[:2]).max() < 0.01 * size, what
        resid = np.abs(e - pred).max()
        assert resid <= 0.1 * size, (
            f"{what}: rollcli's error {np.abs(e).max():.3g}, the kinks predict {size:.3g}, "
            f"the difference {resid:.3g} exceeds 10 %")
        check_columns_follow_the_model(run, case)
        # Saturation from the command at each step's start: the time measure of the
        # saturated segments, each of whose ends moves by less than one step.
        m = run.metrics
        sat = ref.saturated_measure() / T
        assert abs(m["saturated_fraction"] - sat) <= len(ref.switches) * h / T, what
        shortest = min(t1 - t0 for t0, t1, *_ in ref.segments)
        assert shortest > 2 * h, "a segment shorter than two steps makes the episode count uncertain"
        episodes = sum(1 for _, _, _, mode in ref.segments if mode != 0)
        assert m["saturation_episodes"] == episodes, what
        assert m["peak_omega"] == pytest.approx(OMEGA_MAX, rel=4 * EPS)
        assert not m["capsized"] and not m["diverged"]
