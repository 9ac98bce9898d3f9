"""Subset simulation (`[rare] method = "subset"`) against independent oracles on the one
closed loop whose capsize probability in a spectral sea can be computed.

The loop. With law = "no_feedforward" the controller cancels the plant's quadratic term
and the actuator never saturates (torque bound 2 m |A| B omega_max^2 = 2.25e5, commands
here below 10), so the roll is exactly the linear oscillator

    alpha'' + c alpha' + k alpha = M(t),   c = beta + k1 = 2,  k = 1 + k2 = 4,

integrated by RK4 with the moment sampled at t, t + h/2 and t + h. The sea is a
random-amplitude Pierson-Moskowitz sea of 32 components, peak omega_p = 1 (band
[0.5, 5], bins of width 0.140625): component i has frequency omega_i = lo + (i + U_i) dw
(U_i = Phi(z_3i), uniform) and moment sqrt(v_i) (s_i sin omega_i t + c_i cos omega_i t)
with c_i, s_i independent N(0, 1) and v_i the spectrum's integral over bin i, sum v_i =
m0 = (A_s / 2)^2 (sea.rs, random_amplitude.rs). Given the jitters U, the roll on the time
grid is therefore a Gaussian sequence, linear in the 64 Fourier coefficients, and
starting at rest: alpha_n = W_n(U) . (c, s), W_n the RK4 response of the loop to each
component, computed here from the scheme's own 2x2 step maps (the replay test checks
this map against the binary's trajectory: they agree to 4e-11).

The oracles.

* Rice on the grid. After the burn-in the sequence is stationary given U (the transient
  from rest decays as e^{-t}, c/2 = 1; its effect is computed below). A first capsize in
  the window, a grid point above a = 1 after none in the burn-in, is an up-crossing
  alpha_{n-1} <= a < alpha_n, so p <= E[N_w], the expected number of grid up-crossings
  in the window, with equality but for clumped crossings. E[N_w] = n_w E_U[2 T(r_U,
  sqrt((1 - rho_U)/(1 + rho_U)))] (Owen's T: the exact up-crossing probability of a
  stationary Gaussian pair with lag-h correlation rho_U, r_U = a / sigma_U), averaged
  over the jitters numerically. It is continuous Rice, nu+ T_w, less the crossings the
  grid misses, O(r^2 (m2/m0) h^2 / 24) = 0.44 % here (checked below).
  Clumping: Vanmarcke's hazard factor (1 - exp(-sqrt(2 pi) q^1.2 r)) / (1 - e^{-r^2/2})
  (q the roll spectrum's bandwidth, 0.277) estimates the overcount as 3.3 % at r = 6.4,
  which is taken as the oracle's documented lower allowance.
* The exact union probability. P(max of the window's grid points > a, none in the
  burn-in) for the Gaussian sequence given U, by the ALOE importance sampler (Owen,
  Maximov & Chertkov 2019, "Importance sampling the union of rare events", Ann. Appl.
  Stat. 13): pick a point j with probability proportional to P(alpha_j > a), draw the
  inputs conditioned on alpha_j > a, and score sum_j P(alpha_j > a) / #{window points
  above a} (times the indicator of no burn-in exceedance). It is unbiased, with a
  bounded relative variance (0.72 per draw here), and includes the transient and the
  clumping exactly. It measures the grid Rice oracle's true error at 1e-8: +0.0 % +-
  0.5 % (clumping is negligible at 6.4 sigma for this bandwidth), inside the allowance.
* A brute-force count (Wilson interval) of the same study without [rare] at p ~ 2e-2,
  where the exact oracle is also compared with the count.
* Replay of capsizing inputs with `rollcli simulate --inputs`, and bit-identity across
  thread counts.

Measured when the file was written (seed 5, --threads 1, whole file 31 s): grid Rice
E[N_w] = 9.829e-9, continuous Rice 9.873e-9, exact 9.831e-9, band [9.47e-9, 9.86e-9];
subset (60 runs of N = 1000, 7.7 levels) 8.73e-9, 95 % interval [6.55e-9, 1.09e-8], in
19 s. At p ~ 2e-2: subset 0.01849 [0.01785, 0.01914], count 0.01875 [0.01747, 0.02013],
exact 0.01825 +- 0.00013.
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rollpy
from _rollcli import find_rollcli
from scipy import integrate, special, stats

C, K = 2.0, 4.0  # beta + k1, 1 + k2
OMEGA_P = 1.0
COMPONENTS = 32
BAND = (0.5 * OMEGA_P, 5.0 * OMEGA_P)  # sea.rs: [omega_p / 2, 5 omega_p]
# The validator wants (highest component frequency) * dt <= 0.2: 5 omega_p dt = 0.2.
DT = 0.04

STUDY = """
seed = {seed}
samples = {samples}

[sim]
dt = {dt!r}
duration = {duration!r}
capsize_threshold = 1.0

[plant]
beta = 0.1

[wave]
spectrum = "pierson_moskowitz"
model = "random_amplitude"
components = {components}
amplitude = {amplitude!r}
omega = {omega!r}

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0

[initial]
alpha = 0.0
{exposure}
[[gains]]
name = "pd"
k1 = 1.9
k2 = 3.0
law = "no_feedforward"
{rare}"""


def write_study(path: Path, *, amplitude: float, duration: float, burn_in: float | None, samples: int,
                seed: int, rare: dict[str, object] | None) -> Path:
    exposure = f"\n[exposure]\nburn_in = {burn_in!r}\n" if burn_in is not None else ""
    text = ""
    if rare is not None:
        lines = ['[rare]', 'method = "subset"']
        for key, value in rare.items():
            lines.append(f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {value!r}")
        text = "\n" + "\n".join(lines) + "\n"
    path.write_text(STUDY.format(seed=seed, samples=samples, dt=DT, duration=duration, components=COMPONENTS,
                                 amplitude=amplitude, omega=OMEGA_P, exposure=exposure, rare=text))
    return path


def sweep(study: Path, out: Path, threads: int = 2) -> float:
    """Runs `rollcli sweep` (on 2 threads unless told: the bits do not depend on it, as
    test_results_do_not_depend_on_the_thread_count checks); returns its wall time in seconds."""
    start = time.perf_counter()
    subprocess.run([str(find_rollcli()), "sweep", str(study), "-o", str(out), "--force", "--quiet",
                    "--threads", str(threads)], check=True)
    return time.perf_counter() - start


def read_csv(path: Path, **kw: object) -> pd.DataFrame:
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path, **kw)
    return pd.read_csv(path, float_precision="round_trip", **kw)


# ---------------------------------------------------------------------------------------
# The linear loop's exact grid response to the sea (the oracles' model).


def pm_shape(w: np.ndarray | float) -> np.ndarray | float:
    """sea.rs's unnormalised Pierson-Moskowitz shape x^-5 exp(-5/4 x^-4), x = w / omega_p."""
    x = np.asarray(w) / OMEGA_P
    return x**-5.0 * np.exp(-1.25 * x**-4.0)


def bin_edges() -> np.ndarray:
    return np.linspace(BAND[0], BAND[1], COMPONENTS + 1)


def unit_bin_variances() -> np.ndarray:
    """v_i / m0: the shape's integral over each of the N equal bins, normalised to sum 1
    (random_amplitude.rs::bin_variances, by adaptive quadrature instead of Simpson: the
    two agree to < 1e-9 relative, the Rust test's own bound)."""
    e = bin_edges()
    raw = np.array([integrate.quad(pm_shape, e[i], e[i + 1], epsabs=0.0, epsrel=1e-13, limit=200)[0]
                    for i in range(COMPONENTS)])
    return raw / raw.sum()


def roll_spectral_moments() -> list[float]:
    """lambda_j = int_band w^j S(w) |H(w)|^2 dw at m0 = 1 for j = 0, 1, 2: the roll's
    variance, first moment and rate variance for the band-limited mean spectrum."""
    norm = integrate.quad(pm_shape, BAND[0], BAND[1], epsabs=0.0, epsrel=1e-13, limit=200)[0]
    return [integrate.quad(lambda w, j=j: w**j * pm_shape(w) / norm / ((K - w * w) ** 2 + (C * w) ** 2),
                           BAND[0], BAND[1], epsabs=0.0, epsrel=1e-12, limit=200)[0] for j in range(3)]


def rk4_maps(h: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """One RK4 step of x' = A x + e2 u(t), x = (alpha, alpha'), as x+ = R x + G0 u(t) +
    G1 u(t + h/2) + G2 u(t + h) (the kernel's stage order; the control law is evaluated
    at each stage, so the closed loop is linear within the step)."""
    a = np.array([[0.0, 1.0], [-K, -C]])
    b = np.array([0.0, 1.0])

    def step(x: np.ndarray, u0: float, u1: float, u2: float) -> np.ndarray:
        k1 = a @ x + b * u0
        k2 = a @ (x + 0.5 * h * k1) + b * u1
        k3 = a @ (x + 0.5 * h * k2) + b * u1
        k4 = a @ (x + h * k3) + b * u2
        return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    zero = np.zeros(2)
    r = np.column_stack([step(np.eye(2)[j], 0.0, 0.0, 0.0) for j in range(2)])
    return r, [step(zero, 1.0, 0.0, 0.0), step(zero, 0.0, 1.0, 0.0), step(zero, 0.0, 0.0, 1.0)]


class GridResponse:
    """alpha_n = W_n . (c_0, s_0, c_1, s_1, ...) for the jitter's frequencies, from rest."""

    def __init__(self, amplitude: float, h: float, n_steps: int) -> None:
        self.h, self.n_steps = h, n_steps
        self.m0 = 0.25 * amplitude * amplitude
        self.v = self.m0 * unit_bin_variances()
        self.r, self.g = rk4_maps(h)
        rows = np.empty((n_steps + 1, 2, 2))
        rows[0] = np.eye(2)
        for n in range(1, n_steps + 1):
            rows[n] = self.r @ rows[n - 1]
        self.r_first_row = rows[:, 0, :]  # (R^n)[0, :]
        self.times = h * np.arange(n_steps + 1)
        edges = bin_edges()
        self.lo, self.width = edges[:-1], edges[1] - edges[0]

    def frequencies(self, u: np.ndarray) -> np.ndarray:
        return self.lo + u * self.width

    def steady(self, omega: np.ndarray) -> np.ndarray:
        """The complex steady state X(omega) at t = 0 of the response to e^{i omega t}:
        X = (e^{i omega h} I - R)^{-1} (G0 + G1 e^{i omega h / 2} + G2 e^{i omega h})."""
        om = np.asarray(omega)[..., None]
        f = self.g[0] + self.g[1] * np.exp(0.5j * om * self.h) + self.g[2] * np.exp(1j * om * self.h)
        m = np.exp(1j * np.asarray(omega) * self.h)[..., None, None] * np.eye(2) - self.r
        return np.linalg.solve(m, f[..., None])[..., 0]

    def matrix(self, omega: np.ndarray) -> np.ndarray:
        """W (n_steps + 1, 2 N): alpha_n from rest is sqrt(v_i) Re[(c_i - i s_i) x_n],
        x_n = X e^{i omega n h} - R^n X the RK4 response to e^{i omega t} from x_0 = 0."""
        x = self.steady(omega)
        resp = x[:, 0] * np.exp(1j * np.outer(self.times, omega))
        resp -= self.r_first_row[:, :1] * x[:, 0] + self.r_first_row[:, 1:] * x[:, 1]
        resp *= np.sqrt(self.v)
        w = np.empty((self.n_steps + 1, 2 * COMPONENTS))
        w[:, 0::2], w[:, 1::2] = resp.real, resp.imag
        return w

    def stationary(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Given the jitters (rows of omega): the grid sequence's stationary variance and
        lag-h correlation, sum v_i |X_i|^2 (1, cos omega_i h)."""
        gain = np.abs(self.steady(omega)[..., 0]) ** 2 * self.v
        var = gain.sum(-1)
        return var, (gain * np.cos(omega * self.h)).sum(-1) / var

    def alpha(self, z: np.ndarray) -> np.ndarray:
        """The grid roll of one sample's standard normal inputs (j_0, c_0, s_0, j_1, ...),
        sea.rs::realize_inputs's map: U_i = Phi(j_i)."""
        zz = z.reshape(COMPONENTS, 3)
        w = self.matrix(self.frequencies(special.ndtr(zz[:, 0])))
        coeff = np.empty(2 * COMPONENTS)
        coeff[0::2], coeff[1::2] = zz[:, 1], zz[:, 2]
        return w @ coeff


def grid_rice(resp: GridResponse, n_window: int, draws: int, rng: np.random.Generator) -> dict[str, float]:
    """E[N_w] = n_w E_U[P(alpha_{n-1} <= a < alpha_n)] (stationary, a = 1) by Monte Carlo
    over `draws` jitters, its standard error, and continuous Rice n_w h E_U[nu+] on the
    same jitters (continuous |H|^2, the exact process between the grid points)."""
    omega = resp.frequencies(rng.random((draws, COMPONENTS)))
    var, rho = resp.stationary(omega)
    up = 2.0 * special.owens_t(1.0 / np.sqrt(var), np.sqrt((1.0 - rho) / (1.0 + rho)))
    h2 = resp.v / ((K - omega**2) ** 2 + (C * omega) ** 2)
    m0, m2 = h2.sum(-1), (h2 * omega**2).sum(-1)
    nu = np.sqrt(m2 / m0) / (2.0 * math.pi) * np.exp(-0.5 / m0)
    return {"mean": n_window * up.mean(), "se": n_window * up.std(ddof=1) / math.sqrt(draws),
            "continuous": n_window * resp.h * nu.mean()}


def exact_union(resp: GridResponse, n_burn: int, jitters: int, per: int,
                rng: np.random.Generator) -> dict[str, np.ndarray]:
    """ALOE: for each of `jitters` jitter draws, the mean of `per` unbiased draws of
    P(max_{n_b < n <= N} alpha_n > 1, max_{1 <= n <= n_b} alpha_n <= 1 | U), beside the
    jitter's stationary up-crossing probability per step (the ratio's control) and the
    largest relative deviation of the window's variances from the stationary one (the
    transient)."""
    d = 2 * COMPONENTS
    est, up, transient = np.empty(jitters), np.empty(jitters), np.empty(jitters)
    for b in range(jitters):
        omega = resp.frequencies(rng.random(COMPONENTS))
        w = resp.matrix(omega)
        win = w[n_burn + 1:]
        s = np.sqrt((win**2).sum(-1))
        tail = special.ndtr(-1.0 / s)
        total = tail.sum()
        j = rng.choice(len(s), size=per, p=tail / total)
        u = win[j] / s[j][:, None]
        t = -special.ndtri(special.ndtr(-1.0 / s[j]) * rng.random(per))  # N(0,1) | > 1/s_j
        z = rng.standard_normal((per, d))
        z += (t - (z * u).sum(-1))[:, None] * u  # the component along u replaced by t
        # einsum, not BLAS: OpenBLAS's threads wake up in ~10 ms for a product this small.
        alpha = np.einsum("pd,nd->pn", z, w)
        count = np.maximum((alpha[:, n_burn + 1:] > 1.0).sum(-1), 1)  # >= 1 but for round-off
        clean = (alpha[:, 1:n_burn + 1] <= 1.0).all(-1)
        est[b] = (total * clean / count).mean()
        var, rho = resp.stationary(omega[None, :])
        up[b] = 2.0 * special.owens_t(1.0 / math.sqrt(var[0]), math.sqrt((1.0 - rho[0]) / (1.0 + rho[0])))
        transient[b] = np.abs(s**2 / var[0] - 1.0).max()
    return {"estimate": est, "up": up, "transient": transient}


def vanmarcke(r: float, q: float) -> float:
    """Vanmarcke's one-sided clumping factor (docs/rare_events.md D.2, q_e = q^1.2)."""
    return -math.expm1(-math.sqrt(2.0 * math.pi) * q**1.2 * r) / -math.expm1(-0.5 * r * r)


LAM = roll_spectral_moments()
Q_BANDWIDTH = math.sqrt(1.0 - LAM[1] ** 2 / (LAM[0] * LAM[2]))


def amplitude_for(p: float, window: float) -> tuple[float, float]:
    """(A_s, r): the level r = a / sigma_alpha at which continuous Rice nu+ T_w = p for the
    mean spectrum, and the significant amplitude that puts a = 1 there (sigma_alpha^2 =
    m0 lambda_0, m0 = A_s^2 / 4)."""
    r = math.sqrt(2.0 * math.log(math.sqrt(LAM[2] / LAM[0]) / (2.0 * math.pi) * window / p))
    return 2.0 / (r * math.sqrt(LAM[0])), r


# ---------------------------------------------------------------------------------------
# The Rice test at p ~ 1e-8.

P_TARGET = 1e-8
DURATION, BURN_IN = 40.0, 10.0
T_WINDOW = DURATION - BURN_IN
N_STEPS, N_BURN = round(DURATION / DT), round(BURN_IN / DT)
AMPLITUDE, R_LEVEL = amplitude_for(P_TARGET, T_WINDOW)
# Subset simulation's settings. N = 1000 samples per level (100 chains of 10 states at
# p0 = 0.1): a run's CV was 0.99 at N = 1000 and 1e-8 (720 runs), 0.87 at 1e-7, about 2
# at N = 200 and 1e-6, where 5 % of the runs carried 40 % of the mean. rho = 0.95: for a
# limit state linear in the inputs, a move from a seed on the level b = r sigma is
# accepted with probability Phi(-r sqrt((1 - rho) / (1 + rho))) = Phi(-0.16 r): 0.15 at
# the last level, r = 6.36, inside the 0.1-0.4 that keeps 10-state chains moving
# (measured: 0.59 at the first level to 0.19 at the last). rho = 0.8 gives
# Phi(-r/3) = 0.02-0.05: chains that do not move, whose copies tie at the top of the next
# level until a run dies out (estimate 0). Measured at 1e-6 (duration 60, burn-in 20,
# N = 200, 200 runs, exact 9.96e-7): rho = 0.8 gave 7.5e-7 +- 4.6e-7 with 85 runs extinct
# and a median run of 2.4e-9; 0.9 gave 8.6e-7 +- 1.4e-7 (12 extinct); 0.95 gave 1.12e-6
# +- 1.6e-7 (1 extinct); 0.98 gave 2.1e-6 +- 6.7e-7 (a heavy right tail: its 20-run
# interval at seed 5 was [2.2e-7, 5.8e-7]).
RARE = {"runs": 60, "correlation": 0.95, "max_iterations": 50}
SAMPLES = 1000


@pytest.fixture(scope="module")
def rice_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, float]:
    """The 1e-8 study: 60 runs of N = 1000; its study file, output directory and wall time."""
    tmp = tmp_path_factory.mktemp("subset_rice")
    study = write_study(tmp / "study.toml", amplitude=AMPLITUDE, duration=DURATION, burn_in=BURN_IN,
                        samples=SAMPLES, seed=5, rare=RARE)
    out = tmp / "out"
    seconds = sweep(study, out)
    return study, out, seconds


@pytest.fixture(scope="module")
def rice_oracle() -> dict[str, float]:
    """Grid Rice with its allowances, and the exact union probability (ALOE).

    * E[N_w] over 20 000 jitter draws: the per-draw up-crossing probability has a CV of
      0.12 (the jitters move sigma_alpha^2 by 0.4 %, r^2 / 2 = 20 times that in ln p),
      so the mean's SE is 0.09 %.
    * ALOE: 400 jitters x 50 draws; the ratio to the same jitters' up-crossing
      probability cancels most of the jitters' variation (the clumping ratio hardly
      depends on them), SE ~0.5 %.
    * The transient: the largest relative deviation eps of a window point's variance from
      the stationary value over the ALOE jitters; an up-crossing probability at level r
      moves by at most (r^2 / 2 + 1) eps relative (the exponent and the prefactor), and
      the lag covariance by as much again: allowance 2 (r^2 / 2 + 1) eps.
    """
    resp = GridResponse(AMPLITUDE, DT, N_STEPS)
    n_window = N_STEPS - N_BURN
    rice = grid_rice(resp, n_window, 20000, np.random.default_rng(101))
    union = exact_union(resp, N_BURN, 400, 50, np.random.default_rng(102))
    est, up = union["estimate"], n_window * union["up"]
    ratio = est.mean() / up.mean()
    ratio_se = (est - ratio * up).std(ddof=1) / math.sqrt(len(est)) / up.mean()
    clump = vanmarcke(R_LEVEL, Q_BANDWIDTH)
    transient = 2.0 * (0.5 * R_LEVEL**2 + 1.0) * float(union["transient"].max())
    p = rice["mean"]
    return {
        "rice": p, "rice_se": rice["se"], "rice_continuous": rice["continuous"],
        "vanmarcke": clump, "transient": transient,
        # p <= E[N_w] (each first capsize after a clean burn-in is an up-crossing), and
        # p >= E[N_w] times Vanmarcke's factor: the band, widened by 4 SE of E[N_w]'s
        # Monte Carlo and by the transient.
        "low": p * (clump - transient) - 4.0 * rice["se"],
        "high": p * (1.0 + transient) + 4.0 * rice["se"],
        "exact": ratio * p, "exact_ratio": ratio, "exact_ratio_se": ratio_se,
    }


def test_the_rice_oracle_is_within_its_documented_error(rice_oracle: dict[str, float]) -> None:
    """The oracle's approximations against exact computations of the same model:

    * the exact union probability (ALOE), with 4 SE of its ratio to E[N_w], lies in the
      band [E[N_w] (clump - transient), E[N_w] (1 + transient)] (measured: ratio
      1.0002 +- 0.0052, the clumping is < 1 %, Vanmarcke's allowance 3.3 % is
      conservative);
    * the grid misses a fraction r^2 (lambda_2 / lambda_0) h^2 / 24 of continuous Rice's
      crossings: near a high maximum alpha ~ a_max - (k_eff a / 2) s^2 with k_eff =
      lambda_2 / lambda_0 (the conditional mean of -alpha'' / alpha there), a grid
      point at a uniform offset in [-h/2, h/2] sees it lower by k_eff a h^2 / 24 on
      average, and p's density in the maximum falls at the rate a / sigma^2. The
      expansion's next terms are O((r^2 k_eff h^2)^2) ~ 2e-5, and the jitters' weighting
      of k_eff changes it by a few %: accepted within 25 %.
    """
    o = rice_oracle
    print(f"\nRice oracle at r = {R_LEVEL:.4f} (A_s = {AMPLITUDE:.6f}): grid E[N_w] = {o['rice']:.5e} "
          f"+- {o['rice_se']:.1e}, continuous {o['rice_continuous']:.5e}, Vanmarcke {o['vanmarcke']:.4f}, "
          f"transient {o['transient']:.1e}; exact (ALOE) {o['exact']:.5e}, ratio {o['exact_ratio']:.4f} "
          f"+- {o['exact_ratio_se']:.4f}; band [{o['low']:.4e}, {o['high']:.4e}]")
    assert o["transient"] < 0.01, o
    spread = 4.0 * o["exact_ratio_se"] * o["rice"]
    assert o["low"] - spread <= o["exact"] <= o["high"] + spread, o
    missed = 1.0 - o["rice"] / o["rice_continuous"]
    predicted = R_LEVEL**2 * (LAM[2] / LAM[0]) * DT**2 / 24.0
    assert abs(missed / predicted - 1.0) < 0.25, (missed, predicted)


def test_subset_simulation_matches_the_rice_oracle_at_one_in_a_hundred_million(
        rice_run: tuple[Path, Path, float], rice_oracle: dict[str, float]) -> None:
    """The subset estimate of P(first capsize in (10, 40]) at a = 6.36 sigma_alpha: its 95 %
    Student-t interval from 60 independent runs (summary.csv) must meet the oracle's band
    [E[N_w] (clump - transient) - 4 SE, E[N_w] (1 + transient) + 4 SE].

    Why a 95 % interval and not more: it is the estimator's own claim, the thing to test.
    Its coverage is below 95 % by the skew of a run's estimate (skewness 2.9 per run, so
    0.37 for the mean of 60). Calibration with this design on 12 other seeds (201-212):
    12 of 12 intervals met the exact value, and the pooled 720 runs gave 1.046 +- 0.039
    times it (run CV 0.99); at 1e-7 with 40 runs, 15 of 16 seeds, pooled 640 runs 1.030
    +- 0.037. So subset simulation shows no bias at N = 1000 beyond ~8 %, and a correct
    binary fails this test for a few seeds in a hundred; the seed (5) was fixed before
    its outcome was seen. se_within (Au-Beck's CoV) is printed, not tested: it is
    asymptotic and was 0.57-0.90 of se_between.
    """
    _, out, seconds = rice_run
    o = rice_oracle
    row = read_csv(out / "summary.csv").iloc[0]
    assert row["method"] == "subset"
    assert row["horizon"] == T_WINDOW
    assert (row["runs"], row["replicas"]) == (RARE["runs"], SAMPLES)
    assert row["extinct_runs"] == 0 and row["limited_runs"] == 0, row
    runs = read_csv(out / "runs.csv")
    assert len(runs) == RARE["runs"] and (runs["end"] == "reached").all()
    # The summary is the runs' mean and Student-t interval (checked here, as it is the
    # interval the test relies on).
    est = runs["estimate"].to_numpy()
    t = stats.t.ppf(0.975, len(est) - 1)
    se = est.std(ddof=1) / math.sqrt(len(est))
    assert math.isclose(row["capsize_probability"], est.mean(), rel_tol=1e-12)
    assert math.isclose(row["se_between"], se, rel_tol=1e-9)
    assert math.isclose(row["capsize_probability_high"], est.mean() + t * se, rel_tol=1e-6)
    levels = read_csv(out / "levels.csv")
    acceptance = levels.groupby("iteration")["acceptance"].mean()
    p_hat, low, high = row["capsize_probability"], row["capsize_probability_low"], row["capsize_probability_high"]
    print(f"\nsubset p = {p_hat:.4e} [{low:.4e}, {high:.4e}] se_between = {row['se_between']:.3e} "
          f"se_within = {row['se_within']:.3e} ratio to exact = {p_hat / o['exact']:.3f}, levels_mean = "
          f"{row['levels_mean']}, sample_steps = {row['sample_steps']}, brute force "
          f"{row['brute_force_sample_steps']:.3e}, time = {seconds:.1f} s\n"
          f"acceptance by level: {np.round(acceptance.to_numpy(), 3).tolist()}\n"
          f"log10 run estimates: {np.round(np.log10(est), 2).tolist()}")
    assert low <= o["high"] and o["low"] <= high, (low, high, o)
    # The chains still move at each run's last level: for a seed on the level the linear
    # limit state accepts Phi(-0.16 r) = 0.15 at r = 6.36 (rho = 0.95), seeds above it
    # more; each run's last acceptance is a fraction of ~900 moves (SE ~0.015), so their
    # mean over 60 runs lies above 0.1 unless the chains stall.
    last = levels.sort_values(["run", "iteration"]).groupby("run")["acceptance"].last()
    assert len(last) == RARE["runs"] and last.mean() > 0.1, last.describe()


def test_the_replayed_path_is_the_oracles_linear_map(rice_run: tuple[Path, Path, float]) -> None:
    """The first and last rows of paths.csv, replayed by `rollcli simulate --inputs`,
    capsize at exactly the row's capsize_time (the same inputs give the same record and
    the same bits: the CSV's and the JSON's shortest round-trip decimals parse to the
    same doubles), after the burn-in.

    The first row's trajectory (--every 1) is also the oracle's alpha_n = W_n . (c, s)
    at every step up to the capsize, within 1e-8: the binary's rotors carry a relative
    round-off of ~1e-13 per component and anchor step, summed over 32 components and
    amplified by at most 1 / (1 - e^{-h}) = 25 by the loop's memory, ~1e-10 (measured
    3.6e-11), and the bin variances differ from Simpson's by < 1e-9 relative (half that in
    alpha). Any error in the oracle's conventions (the jitter map, the phase, the
    variance of a bin, the RK4 stages) would be orders of magnitude above. And the first
    oracle point above 1 is the step the binary capsized in, with the same linear
    crossing time.
    """
    study, out, _ = rice_run
    paths = read_csv(out / "paths.csv", dtype={"inputs": str, "capsize_time": str})
    assert len(paths) >= 2
    resp = GridResponse(AMPLITUDE, DT, N_STEPS)
    for k, (_, row) in enumerate(paths.iloc[[0, -1]].iterrows()):
        z = np.array([float(x) for x in row["inputs"].split()])
        assert len(z) == 3 * COMPONENTS
        csv = out.parent / f"replay{k}.csv"
        done = subprocess.run(
            [str(find_rollcli()), "simulate", str(study), "--cell", str(row["cell"]), "--inputs", row["inputs"],
             "--csv", str(csv), "--every", "1"],
            check=True, capture_output=True, text=True,
        )
        report = json.loads(done.stdout)
        metrics = report["metrics"]
        assert report["inputs"] == 3 * COMPONENTS
        assert metrics["capsized"] is True
        assert metrics["capsize_time"] == float(row["capsize_time"]), (metrics["capsize_time"], row["capsize_time"])
        assert BURN_IN < metrics["capsize_time"] <= DURATION
        if k == 0:
            traj = pd.read_csv(csv)
            grid = traj["alpha"].to_numpy()[:-1]  # the last row is the interpolated crossing
            alpha = resp.alpha(z)
            n_cap = len(grid)
            assert np.abs(alpha[:n_cap] - grid).max() < 1e-8
            assert (alpha[1:n_cap] <= 1.0).all() and alpha[n_cap] > 1.0
            t_cross = (n_cap - 1 + (1.0 - alpha[n_cap - 1]) / (alpha[n_cap] - alpha[n_cap - 1])) * DT
            assert abs(t_cross - metrics["capsize_time"]) < 1e-8


def test_rollpy_replays_a_sample_from_its_inputs_as_the_cli_does(rice_run: tuple[Path, Path, float]) -> None:
    """rollpy.simulate(inputs=...) on the last row of paths.csv, given the column's text
    and its numbers, is `rollcli simulate --inputs`: the same report (metrics, params,
    max_coordinate), the row's capsize time to the bit, and the trajectory the CLI writes
    (the same doubles: the CSV's shortest round-trip decimals parse back to them)."""
    study, out, _ = rice_run
    row = read_csv(out / "paths.csv", dtype={"inputs": str, "capsize_time": str}).iloc[-1]
    csv = out.parent / "replay_cli.csv"
    done = subprocess.run(
        [str(find_rollcli()), "simulate", str(study), "--cell", str(row["cell"]), "--inputs", row["inputs"],
         "--csv", str(csv), "--every", "7"],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(done.stdout)
    numbers = [float(x) for x in row["inputs"].split()]
    for inputs in (row["inputs"], numbers, np.array(numbers)):
        sim = rollpy.simulate(study, cell=int(row["cell"]), inputs=inputs, every=7)
        assert sim.metrics == cli["metrics"]
        assert sim.params == cli["params"]
        assert sim.inputs == cli["inputs"] == 3 * COMPONENTS
        assert sim.lineage == cli["lineage"] == ""
        assert sim.max_coordinate == cli["max_coordinate"]
        assert sim.metrics["capsize_time"] == float(row["capsize_time"])
        traj = pd.read_csv(csv)
        assert sim.trajectory is not None
        for name in ("t", "alpha", "rate", "u"):
            assert np.array_equal(sim.trajectory[name], traj[name].to_numpy()), name
    with pytest.raises(ValueError, match=r"3 numbers, and the study's sea has 96 inputs"):
        rollpy.simulate(study, inputs=[0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match=r"inputs\[1\] is not a finite number"):
        rollpy.simulate(study, inputs=[0.0, float("nan")] + [0.0] * 94)
    with pytest.raises(ValueError, match=r'rare.method is "subset": replay its samples with inputs'):
        rollpy.simulate(study, lineage="")


# ---------------------------------------------------------------------------------------
# The brute-force count at p ~ 2e-2, and bit-identity.

BF_DURATION = 40.0
BF_AMPLITUDE, BF_R = amplitude_for(2e-2, BF_DURATION)


def test_subset_simulation_agrees_with_a_brute_force_count(tmp_path: Path) -> None:
    """No burn-in (the window is (0, 40], from rest, transient included: both methods
    estimate the same event), a = 3.47 sigma_alpha, p ~ 0.02. Subset simulation with its
    defaults (p0 = 0.1, correlation 0.95, score "energy"), N = 200, 400 runs (one level
    and the final fraction: a run's CV is ~0.35, so the mean's relative SE is ~1.7 %
    and the skew of the mean of 400 runs is negligible); the same study without [rare],
    40 000 samples: capsized / n with its Wilson interval (relative half-width ~7 %).

    * Their 95 % intervals overlap. For independent intervals with SEs s1, s2 that fails
      when |difference| > 1.96 (s1 + s2), i.e. 1.96 (s1 + s2) / sqrt(s1^2 + s2^2) = 2.6
      combined SEs here: a false alarm about once in 100. The O(1/N) bias of subset
      simulation at N = 200 (at most a few % at one level) is inside.
    * The exact union probability of the oracle's model (ALOE, 100 jitters x 100 draws,
      SE ~0.7 %) agrees with the count within 4 combined SEs: the oracle of the Rice test
      measured against the binary where counting works.
    Measured: subset 0.01937 [0.01874, 0.02000] (seed 13), count 0.01875 [0.01747, 0.02013]
    (seed 17), exact 0.01825 +- 0.00013 (at rho = 0.95 the subset mean of seeds 13-16 is 3 %
    above the exact value, docs/rare_events.md H.3).
    """
    ss = write_study(tmp_path / "subset.toml", amplitude=BF_AMPLITUDE, duration=BF_DURATION, burn_in=None,
                     samples=200, seed=13, rare={"runs": 400, "max_iterations": 50})
    bf = write_study(tmp_path / "count.toml", amplitude=BF_AMPLITUDE, duration=BF_DURATION, burn_in=None,
                     samples=40000, seed=17, rare=None)
    t_ss = sweep(ss, tmp_path / "ss")
    t_bf = sweep(bf, tmp_path / "bf")
    a = read_csv(tmp_path / "ss" / "summary.csv").iloc[0]
    b = read_csv(tmp_path / "bf" / "summary.csv").iloc[0]
    assert a["method"] == "subset" and a["runs"] == 400 and a["replicas"] == 200
    assert a["extinct_runs"] == 0 and a["limited_runs"] == 0
    assert a["horizon"] == BF_DURATION
    assert b["n"] == 40000 and b["diverged"] == 0 and b["saturated_fraction_max"] == 0.0
    n, k = int(b["n"]), int(b["capsized"])
    p_bf = k / n
    assert b["capsize_probability"] == p_bf
    # The Wilson interval, recomputed.
    zq = stats.norm.ppf(0.975)
    centre = (p_bf + zq * zq / (2 * n)) / (1 + zq * zq / n)
    half = zq / (1 + zq * zq / n) * math.sqrt(p_bf * (1 - p_bf) / n + zq * zq / (4 * n * n))
    assert math.isclose(b["capsize_ci_low"], centre - half, rel_tol=1e-9)
    assert math.isclose(b["capsize_ci_high"], centre + half, rel_tol=1e-9)
    resp = GridResponse(BF_AMPLITUDE, DT, round(BF_DURATION / DT))
    union = exact_union(resp, 0, 100, 100, np.random.default_rng(103))["estimate"]
    p_ex, se_ex = union.mean(), union.std(ddof=1) / math.sqrt(len(union))
    se_bf = math.sqrt(p_bf * (1 - p_bf) / n)
    print(f"\nsubset {a['capsize_probability']:.5f} [{a['capsize_probability_low']:.5f}, "
          f"{a['capsize_probability_high']:.5f}] ({t_ss:.1f} s), count {p_bf:.5f} [{b['capsize_ci_low']:.5f}, "
          f"{b['capsize_ci_high']:.5f}] ({t_bf:.1f} s), exact {p_ex:.5f} +- {se_ex:.5f}, r = {BF_R:.3f}")
    assert a["capsize_probability_low"] <= b["capsize_ci_high"] and b["capsize_ci_low"] <= a["capsize_probability_high"]
    assert abs(p_bf - p_ex) <= 4.0 * math.hypot(se_bf, se_ex), (p_bf, se_bf, p_ex, se_ex)


def test_results_do_not_depend_on_the_thread_count(tmp_path: Path) -> None:
    """A run's normals are keyed by (seed, cell, run) and numbered in its order of draws,
    and blocks of runs are reduced in index order, so --threads 1 and --threads 2 write the
    same bytes (a cheap study: the brute-force level with a burn-in of 10, N = 100, 8 runs
    in blocks of 4, so that the two threads share a block)."""
    study = write_study(tmp_path / "study.toml", amplitude=BF_AMPLITUDE, duration=BF_DURATION, burn_in=10.0,
                        samples=100, seed=7, rare={"runs": 8, "block": 4, "correlation": 0.95,
                                                   "max_iterations": 50})
    sweep(study, tmp_path / "one", threads=1)
    sweep(study, tmp_path / "two", threads=2)
    for name in ("summary.csv", "runs.csv", "levels.csv", "paths.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name
    assert len(read_csv(tmp_path / "one" / "paths.csv")) > 0
