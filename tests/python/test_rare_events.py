"""rollpy on the rare-event options: a white-noise exposure study with a roll period and
sequential sampling gives rollcli's summary.csv and samples.csv float for float, the
new columns included, and a bad rare-event key is a ConfigError naming it."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rollpy
from _rollcli import find_rollcli

STUDY = """
seed = 3
samples = 128

[sim]
dt = 0.05
duration = 200.0

[plant]
beta = 0.1

[wave]
spectrum = "white_noise"
s0 = [0.001, 0.003]

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
torque_scale = 1.0e6

[ship]
roll_period = 10.0

[exposure]
burn_in = 20.0
levels = [0.2, 0.4]
horizon_hours = 1.0

[sampling]
relative_half_width = 0.3
block = 32

[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"

[[gains]]
name = "pd"
k1 = 1.0
k2 = 1.0
law = "no_feedforward"
"""

NEW_COLUMNS = [
    "stop_reason", "sample_steps", "capsize_cp_low", "capsize_cp_high", "capsize_upper_95",
    "exposure_time", "exposure_hours", "capsizes_exposed", "burn_in_capsizes", "capsize_rate",
    "capsize_rate_ci_low", "capsize_rate_ci_high", "capsize_rate_per_hour",
    "capsize_rate_per_hour_ci_high", "capsize_probability_horizon", "upcrossings_0",
    "upcrossing_rate_1_per_hour",
]


def read_csv(path: Path) -> pd.DataFrame:
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


def test_rollpy_gives_the_clis_rare_event_columns_bit_for_bit(tmp_path: Path) -> None:
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    subprocess.run([str(find_rollcli()), "sweep", str(study), "-o", str(out), "--quiet", "--samples"], check=True)
    result = rollpy.sweep(study)
    assert result.samples is not None
    for ours, path in ((result.summary, out / "summary.csv"), (result.samples, out / "samples.csv")):
        csv = read_csv(path)
        assert list(ours) == list(csv.columns)
        for name, column in csv.items():
            mine = ours[str(name)]
            if mine.dtype == object:
                assert list(mine) == list(column), name
            elif mine.dtype == np.float64:
                nan = np.isnan(mine)
                assert (nan == np.isnan(column.to_numpy())).all(), name
                assert (mine[~nan].view(np.int64) == column.to_numpy()[~nan].view(np.int64)).all(), name
            else:
                assert (mine == column.to_numpy()).all(), name
    for name in NEW_COLUMNS:
        assert name in result.summary, name
    reasons = set(result.summary["stop_reason"])
    assert reasons <= {"relative_target", "sample_budget"}, reasons
    # The uncontrolled roll at the larger S0 capsizes often enough to stop early.
    assert "relative_target" in reasons


def test_a_bad_rare_event_key_is_a_config_error_naming_it() -> None:
    with pytest.raises(rollpy.ConfigError, match=r"sampling\.relative_half_width"):
        rollpy.sweep(STUDY.replace("relative_half_width = 0.3", "relative_half_width = 2.0"))
    with pytest.raises(rollpy.ConfigError, match=r"wave\.s0"):
        rollpy.sweep(STUDY.replace('s0 = [0.001, 0.003]', ''))
