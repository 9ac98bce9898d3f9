"""pandas reads rollcli's CSV files as they are: right dtypes, NaN for undefined values.

The sweep runs on the bundled examples/paper.toml with fewer samples (via --set), so the
test also proves the example is a valid study.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
from _rollcli import REPO, find_rollcli


def run_sweep(tmp_path: Path, *extra: str) -> Path:
    out = tmp_path / "out"
    subprocess.run(
        [str(find_rollcli()), "sweep", str(REPO / "examples" / "paper.toml"), "-o", str(out), "--quiet",
         "--set", "samples=8", "--set", "sim.duration=4.0", *extra],
        check=True,
    )
    return out


def test_summary_and_samples_have_numeric_and_boolean_dtypes(tmp_path: Path) -> None:
    out = run_sweep(tmp_path)
    summary = pd.read_csv(out / "summary.csv")
    samples = pd.read_csv(out / "samples.csv")
    assert len(summary) == 27 and len(samples) == 27 * 8
    for col in ["plant.beta", "wave.amplitude", "wave.omega", "capsize_probability", "settling_time_p90", "peak_omega_max"]:
        assert summary[col].dtype == np.float64, col
    for col in ["cell", "n", "capsized", "worst_sample"]:
        assert summary[col].dtype == np.int64, col
    for col in ["capsized", "settled", "diverged"]:
        assert samples[col].dtype == np.bool_, col
    assert samples["wave.phase"].between(0.0, 2 * np.pi).all()
    # The paper's cases settle: every sample, every cell.
    assert (summary["settled_fraction"] == 1.0).all()
    assert (summary["capsized"] == 0).all()


def test_undefined_statistics_are_nan(tmp_path: Path) -> None:
    # With 0.5 time units nothing can settle from alpha0 = 0.3: no settling statistics.
    out = run_sweep(tmp_path, "--set", "sim.duration=0.5")
    summary = pd.read_csv(out / "summary.csv")
    samples = pd.read_csv(out / "samples.csv")
    assert summary["settling_time_p50"].isna().all() and summary["settling_time_max"].isna().all()
    assert samples["settling_time"].isna().all() and samples["capsize_time"].isna().all()
    assert (summary["settled_fraction"] == 0.0).all()


def test_summary_round_trips_the_exact_floats_of_samples(tmp_path: Path) -> None:
    out = run_sweep(tmp_path)
    summary = pd.read_csv(out / "summary.csv").set_index("cell")
    samples = pd.read_csv(out / "samples.csv")
    for cell, group in samples.groupby("cell"):
        # Sequential sums in sample order, as the engine reduces: bit-exact.
        values = group.sort_values("sample")["control_effort"].to_list()
        total = 0.0
        for v in values:
            total += v
        assert summary.loc[cell, "control_effort_mean"] == total / len(values)
        assert summary.loc[cell, "peak_omega_max"] == group["peak_omega"].max()
        assert summary.loc[cell, "settling_time_p90"] == np.quantile(group["settling_time"], 0.9)
