"""Every column of summary.csv, recomputed from samples.csv by code that shares nothing
with the writer.

Four studies whose samples differ substantially within a cell (drawn start phase, β,
α(0) and α'(0): settling times spread over tens of time units, peaks, saturation and
capsize times vary), with cells that capsize, cells that saturate, cells that never
settle and cells that all settle:

- MAIN: 3 wave heights x 2 motors x 2 gain sets, 40 samples each;
- COMPARE_OFF: `sim.compare_off = true`, for the `*_off` columns and `roll_reduction`;
- BASIN: a `[basin]` grid of initial states, for `safe_basin_fraction` (and `_off`);
- IDENTICAL: nothing drawn, so every sample of a cell is the same run: the worst-sample
  rule's ties, in each of its three classes.

What is expected, and how exactly:

- Counts (n, capsized, diverged, the `_off` ones) and ratios of counts
  (capsize_probability, settled_fraction, safe_basin_fraction): exact.
- Means: the engine reduces in sample order; the test sums the values of samples.csv in
  sample order with a Python loop, so the mean is bit-exact. (A pairwise or fsum sum
  could differ by up to (n − 1) eps Σ|x|, which is also checked against the exactly
  rounded math.fsum, so the claim does not rest on the order alone.)
- Maxima: exact.
- Quantiles p50/p90/p99: numpy's default method ('linear', Hyndman-Fan type 7). numpy
  evaluates the interpolation as b − (b − a)(1 − γ) when γ ≥ 1/2, the engine as
  a + γ (b − a): each has at most three roundings of magnitude ≤ max|x|, so they agree to
  4 eps max|x|. On these data every other numpy method, and the neighbouring levels
  (0.5, 0.9, 0.99), differ from it by more than that in some cell (asserted), so a
  wrong level or rule cannot pass. At q = 1/2 the continuous methods 5-9 coincide by
  symmetry; the median is checked against the discontinuous ones only.
- Wilson 95 % interval with z = Φ⁻¹(0.975) from scipy.stats.norm.ppf, in the form
  (k + z²/2 ± z √(k (n − k)/n + z²/4)) / (n + z²) (algebraically the textbook one,
  evaluated differently): 1e-12 absolute, where round-off is ~1e-15; z = 1.645 moves
  a bound of every cell by more than 1e-3 here (asserted).
- worst_sample, as documented in crates/rollcore/src/stats.rs: the earliest capsize,
  else the not-settled sample with the largest final |α|, else the slowest to settle;
  ties to the lowest index. The data have cells whose latest capsize is not their
  earliest (asserted), so ranking by the latest capsize fails.
- roll_reduction, as documented in README: √(Σ rms_on² / Σ rms_off²) over the samples
  that neither capsized nor diverged with or without the stabilizer, sums in sample
  order: bit-exact; undefined (NaN) when no sample qualifies.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _rollcli import find_rollcli
from scipy.stats import norm

EPS = np.finfo(float).eps
Z = float(norm.ppf(0.975))

ACTUATOR = """
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = [20.0, 60.0]
torque_scale = 1.0e6
"""

MAIN = f"""
seed = 11
samples = 40
design = "random"

[sim]
dt = 0.02
duration = 30.0
settling_dwell = 1.0

[plant]
beta = {{ dist = "lognormal", mu = -2.3, sigma = 0.3 }}

[wave]
amplitude = [0.02, 0.09, 0.14]
omega = 0.85
phase = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}
{ACTUATOR}
[initial]
alpha = {{ dist = "uniform", low = -0.4, high = 0.4 }}
rate = {{ dist = "truncated_normal", mean = 0.0, std = 0.15, low = -0.3, high = 0.3 }}

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0

[[gains]]
name = "soft"
k1 = 0.3
k2 = 0.5
"""

COMPARE_OFF = f"""
seed = 5
samples = 30
design = "latin"

[sim]
dt = 0.02
duration = 40.0
compare_off = true

[plant]
beta = 0.1

[wave]
amplitude = [0.04, 0.08, 0.11]
omega = 0.85
phase = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}
ramp_time = 5.0
{ACTUATOR}
[initial]
alpha = {{ dist = "uniform", low = -0.3, high = 0.3 }}

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
"""

BASIN = """
samples = 1

[sim]
dt = 0.02
duration = 30.0
compare_off = true

[plant]
beta = 0.1

[wave]
amplitude = [0.03, 0.09]
omega = 0.85

[basin]
alpha = { from = -0.8, to = 0.95, steps = 8 }
rate = { from = -0.6, to = 0.6, steps = 7 }

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 20.0
torque_scale = 1.0e6

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
"""

IDENTICAL = """
samples = 5

[sim]
dt = 0.02
duration = 20.0

[plant]
beta = 0.1

[wave]
amplitude = [0.01, 0.07, 0.2]
omega = 0.85

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 20.0
torque_scale = 1.0e6

[initial]
alpha = 0.3

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
"""

STUDIES = {"main": MAIN, "compare_off": COMPARE_OFF, "basin": BASIN, "identical": IDENTICAL}

QUANTILES = {
    "settling_time_p50": ("settling_time", 0.5),
    "settling_time_p90": ("settling_time", 0.9),
    "settling_time_p99": ("settling_time", 0.99),
    "saturated_fraction_p90": ("saturated_fraction", 0.9),
    "peak_omega_p99": ("peak_omega", 0.99),
    "peak_abs_alpha_p99": ("peak_abs_alpha", 0.99),
}
OTHER_METHODS = ["inverted_cdf", "averaged_inverted_cdf", "closest_observation",
                 "interpolated_inverted_cdf", "hazen", "weibull", "median_unbiased",
                 "normal_unbiased", "lower", "higher", "nearest", "midpoint"]
MEDIAN_METHODS = ["inverted_cdf", "closest_observation", "interpolated_inverted_cdf",
                  "lower", "higher", "nearest"]


def read_csv(path: Path) -> pd.DataFrame:
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> dict:
    out = {}
    for name, text in STUDIES.items():
        tmp = tmp_path_factory.mktemp(name)
        study = tmp / f"{name}.toml"
        study.write_text(text)
        cmd = [str(find_rollcli()), "sweep", str(study), "-o", str(tmp / "out"), "--quiet", "--samples"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        if proc.returncode != 0:
            pytest.fail(f"$ {' '.join(cmd)}\nexit {proc.returncode}\n{proc.stderr}")
        summary = read_csv(tmp / "out" / "summary.csv")
        samples = read_csv(tmp / "out" / "samples.csv")
        out[name] = (summary.set_index("cell", drop=False), samples)
    return out


def cells(samples: pd.DataFrame):
    for cell, group in samples.groupby("cell", sort=True):
        yield int(cell), group.sort_values("sample", kind="stable")


def in_order_mean(values) -> float:
    values = list(values)
    if not values:
        return math.nan
    total = 0.0
    for v in values:
        total += float(v)
    mean = total / len(values)
    # The same mean from the exactly rounded sum, within the bound of any summation order.
    bound = (len(values) - 1) * EPS * math.fsum(abs(v) for v in values) / len(values) + EPS * abs(mean)
    assert abs(mean - math.fsum(values) / len(values)) <= bound
    return mean


def wilson(k: int, n: int, z: float = Z) -> tuple[float, float]:
    """Wilson score interval as (k + z²/2 ± z √(k(n−k)/n + z²/4)) / (n + z²), bounds
    exactly 0 at k = 0 and 1 at k = n."""
    centre = k + z * z / 2
    half = z * math.sqrt(k * (n - k) / n + z * z / 4)
    lo = 0.0 if k == 0 else max(0.0, (centre - half) / (n + z * z))
    hi = 1.0 if k == n else min(1.0, (centre + half) / (n + z * z))
    return lo, hi


def worst(group: pd.DataFrame) -> int:
    """The worst sample: earliest capsize, else largest final |α| among the not settled,
    else the slowest to settle; ties to the lowest index."""
    rows = list(group.itertuples(index=False))
    capsized = [r for r in rows if r.capsized]
    if capsized:
        key = min(r.capsize_time for r in capsized)
        return min(r.sample for r in capsized if r.capsize_time == key)
    unsettled = [r for r in rows if not r.settled]
    if unsettled:
        key = max(abs(r.final_alpha) for r in unsettled)
        return min(r.sample for r in unsettled if abs(r.final_alpha) == key)
    key = max(r.settling_time for r in rows)
    return min(r.sample for r in rows if r.settling_time == key)


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def quantile(x: np.ndarray, q: float, method: str = "linear") -> float:
    return float(np.quantile(x, q, method=method)) if len(x) else math.nan


def quantile_tol(x: np.ndarray) -> float:
    return 4 * EPS * float(np.abs(x).max()) if len(x) else 0.0


def expected_row(group: pd.DataFrame, compare_off: bool, basin: bool) -> dict:
    n = len(group)
    settled = group.loc[group["settled"], "settling_time"].to_numpy()
    assert not np.isnan(settled).any() and group.loc[~group["settled"], "settling_time"].isna().all()
    k = int(group["capsized"].sum())
    d = int(group["diverged"].sum())
    lo, hi = wilson(k, n)
    e = {
        "n": n,
        "capsized": k,
        "capsize_probability": k / n,
        "capsize_ci_low": lo,
        "capsize_ci_high": hi,
        "diverged": d,
        "settled_fraction": len(settled) / n,
        "settling_time_mean": in_order_mean(settled),
        "settling_time_max": float(settled.max()) if len(settled) else math.nan,
        "saturated_fraction_mean": in_order_mean(group["saturated_fraction"]),
        "saturated_fraction_max": float(group["saturated_fraction"].max()),
        "saturation_episodes_mean": in_order_mean(group["saturation_episodes"]),
        "peak_omega_max": float(group["peak_omega"].max()),
        "rms_alpha_mean": in_order_mean(group["rms_alpha"]),
        "control_effort_mean": in_order_mean(group["control_effort"]),
        "worst_sample": worst(group),
    }
    if compare_off:
        k_off = int(group["capsized_off"].sum())
        d_off = int(group["diverged_off"].sum())
        lo_off, hi_off = wilson(k_off, n)
        both = group[~(group["capsized"] | group["diverged"] | group["capsized_off"] | group["diverged_off"])]
        on_sq = off_sq = 0.0
        for on, off in zip(both["rms_alpha"], both["rms_alpha_off"]):
            on_sq += on * on
            off_sq += off * off
        e |= {
            "capsized_off": k_off,
            "capsize_probability_off": k_off / n,
            "capsize_ci_low_off": lo_off,
            "capsize_ci_high_off": hi_off,
            "diverged_off": d_off,
            "rms_alpha_off_mean": in_order_mean(group["rms_alpha_off"]),
            "roll_reduction": math.sqrt(on_sq / off_sq) if len(both) and off_sq > 0 else math.nan,
        }
    if basin:
        e["safe_basin_fraction"] = (n - k - d) / n
        if compare_off:
            e["safe_basin_fraction_off"] = (n - e["capsized_off"] - e["diverged_off"]) / n
    return e


APPROX = {"capsize_ci_low", "capsize_ci_high", "capsize_ci_low_off", "capsize_ci_high_off"}


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_every_summary_column_is_recomputed_from_the_samples(sweeps, name):
    summary, samples = sweeps[name]
    compare_off, basin = "capsized_off" in samples, name == "basin"
    axes = [c for c in summary.columns if "." in c]
    assert set(summary.index) == set(samples["cell"])
    for cell, group in cells(samples):
        row = summary.loc[cell]
        assert (group["gains"] == row["gains"]).all()
        for axis in axes:
            assert (group[axis] == row[axis]).all(), (cell, axis)
        assert group["sample"].tolist() == list(range(len(group)))
        expected = expected_row(group, compare_off, basin)
        for col, (source, q) in QUANTILES.items():
            x = group.loc[group["settled"], source].to_numpy() if source == "settling_time" else group[source].to_numpy()
            value = float(row[col])
            if len(x) == 0:
                assert math.isnan(value), (cell, col)
            else:
                assert abs(value - quantile(x, q)) <= quantile_tol(x), (cell, col, value, quantile(x, q))
        for col, want in expected.items():
            got = row[col]
            if col in APPROX:
                assert abs(float(got) - want) <= 1e-12, (name, cell, col, got, want)
            elif isinstance(want, int):
                assert int(got) == want, (name, cell, col, got, want)
            else:
                assert same(float(got), want), (name, cell, col, got, want)
        # Nothing in summary.csv goes unchecked.
        checked = {"cell", "gains", *axes, *QUANTILES, *expected}
        assert set(summary.columns) == checked, set(summary.columns) ^ checked


def test_the_main_study_varies_within_cells_and_covers_every_regime(sweeps):
    summary, samples = sweeps["main"]
    spread = samples.groupby("cell")["settling_time"].agg(lambda s: s.max() - s.min())
    assert (spread > 1.0).sum() >= 4, spread
    assert (summary["capsized"] > 1).any() and (summary["capsized"] == 0).any()
    assert (summary["saturated_fraction_mean"] > 0.5).any() and (summary["saturated_fraction_max"] == 0).any()
    assert (summary["settled_fraction"] == 0).any() and (summary["settled_fraction"] == 1).any()
    classes = set()
    for cell, group in cells(samples):
        w = group.iloc[summary.loc[cell, "worst_sample"]]
        classes.add("capsized" if w["capsized"] else ("unsettled" if not w["settled"] else "settled"))
    assert classes == {"capsized", "unsettled", "settled"}, classes


def test_quantile_level_and_method_are_distinguished_by_the_data(sweeps):
    """On these data a q = 0.9 for a p99 (or any other level or numpy method) would fail."""
    levels = {0.5: (0.9, 0.99), 0.9: (0.5, 0.99), 0.99: (0.9, 0.95)}
    for col, (source, q) in QUANTILES.items():
        per_cell = []
        for name in ("main", "compare_off"):
            _, samples = sweeps[name]
            for _, group in cells(samples):
                x = group.loc[group["settled"], source].to_numpy() if source == "settling_time" else group[source].to_numpy()
                if len(x):
                    per_cell.append(x)
        for alt in levels[q]:
            assert any(abs(quantile(x, alt) - quantile(x, q)) > quantile_tol(x) for x in per_cell), (col, alt)
        for method in MEDIAN_METHODS if q == 0.5 else OTHER_METHODS:
            assert any(abs(quantile(x, q, method) - quantile(x, q)) > quantile_tol(x) for x in per_cell), (col, method)


def test_wilson_z_is_distinguished_by_the_data(sweeps):
    for name in ("main", "compare_off"):
        summary, _ = sweeps[name]
        for _, row in summary.iterrows():
            k, n = int(row["capsized"]), int(row["n"])
            lo, hi = wilson(k, n, 1.645)
            assert abs(hi - row["capsize_ci_high"]) > 1e-3 or abs(lo - row["capsize_ci_low"]) > 1e-3
    assert abs(Z - 1.959963984540054) < 1e-15


def test_worst_sample_takes_the_earliest_capsize_not_the_latest(sweeps):
    summary, samples = sweeps["main"]
    distinguishing = 0
    for cell, group in cells(samples):
        capsized = group[group["capsized"]]
        if capsized["capsize_time"].nunique() < 2:
            continue
        latest = int(capsized.loc[capsized["capsize_time"].idxmax(), "sample"])
        earliest = int(capsized.loc[capsized["capsize_time"].idxmin(), "sample"])
        assert latest != earliest
        assert summary.loc[cell, "worst_sample"] == earliest != latest
        # The first capsized index would not do either, in some cell.
        distinguishing += int(capsized["sample"].iloc[0]) != earliest
    assert distinguishing >= 1


def test_worst_sample_ties_go_to_the_lowest_index(sweeps):
    summary, samples = sweeps["identical"]
    kinds = set()
    for cell, group in cells(samples):
        metrics = group.drop(columns=["sample"])
        assert (metrics.nunique(dropna=False) == 1).all(), "the samples of a cell must be identical"
        assert summary.loc[cell, "worst_sample"] == 0
        first = group.iloc[0]
        kinds.add("capsized" if first["capsized"] else ("unsettled" if not first["settled"] else "settled"))
    assert kinds == {"capsized", "unsettled", "settled"}, kinds


def test_compare_off_and_basin_columns_are_not_trivial(sweeps):
    summary, samples = sweeps["compare_off"]
    assert (summary["capsized_off"] > summary["capsized"]).any()
    rr = summary["roll_reduction"]
    assert rr.notna().any() and (rr.dropna() < 1).all()
    # Some cell pools only part of its samples: capsizes are left out of the ratio.
    partial = [
        cell for cell, g in cells(samples)
        if 0 < (~(g["capsized"] | g["capsized_off"])).sum() < len(g)
    ]
    assert partial
    basin, _ = sweeps["basin"]
    assert (basin["safe_basin_fraction"] > basin["safe_basin_fraction_off"]).any()
    assert ((basin["safe_basin_fraction_off"] > 0) & (basin["safe_basin_fraction_off"] < 1)).any()
