"""rollpy's options that mirror rollcli's flags and its guard rails: `set=` (as `--set`)
in sweep, simulate (a what-if at the same grid point and draws) and validate; the run's
resolved study saying what shaped it; masked arrays refused by run_batch; progress on a
non-terminal as whole lines; and `rollcli simulate --set` giving what rollpy gives.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rollpy
from _rollcli import find_rollcli

STUDY = """
seed = 5
samples = 6

[sim]
dt = 0.01
duration = 8.0

[plant]
beta = { dist = "uniform", low = 0.1, high = 0.3 }

[wave]
amplitude = [0.05, 0.2]
omega = { from = 0.8, to = 1.0, steps = 3 }
phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 0.03

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0

[[gains]]
name = "soft"
k1 = 0.5
k2 = 0.5
"""


def test_set_overrides_a_sweep_as_rollcli_set_does(tmp_path: Path) -> None:
    base = rollpy.sweep(STUDY, threads=1)
    assert len(base.summary["cell"]) == 12
    one = rollpy.sweep(STUDY, threads=1, set={"wave.omega": 0.9, "samples": 3})
    assert len(one.summary["cell"]) == 4
    assert one.run["config"]["wave"]["omega"] == 0.9
    assert one.run["config"]["samples"] == 3
    # The list form, and the CLI's files for the same overrides, agree bit for bit.
    two = rollpy.sweep(STUDY, threads=1, set=["wave.omega=0.9", "samples=3"])
    assert two.run["config_hash"] == one.run["config_hash"]
    (tmp_path / "s.toml").write_text(STUDY)
    subprocess.run(
        [str(find_rollcli()), "sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o"),
         "--quiet", "--samples", "--set", "wave.omega=0.9", "--set", "samples=3"],
        check=True,
    )
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["config_hash"] == one.run["config_hash"]
    with pytest.raises(rollpy.ConfigError, match="set wave.colour=1"):
        rollpy.sweep(STUDY, set=["wave.colour=1"])


def test_the_runs_resolved_study_says_whether_samples_were_kept(tmp_path: Path) -> None:
    without = rollpy.sweep(STUDY, threads=1, samples=False, set={"samples": 3})
    with_samples = rollpy.sweep(STUDY, threads=1, samples=True, set={"samples": 3})
    assert without.run["config"]["output"]["samples"] is False
    assert with_samples.run["config"]["output"]["samples"] is True
    assert without.run["config_hash"] != with_samples.run["config_hash"]
    # validate resolves as sweep does with the same samples=.
    for run, samples in ((without.run, False), (with_samples.run, True)):
        v = rollpy.validate(STUDY, set={"samples": 3}, samples=samples)
        assert v["config"] == run["config"] and v["config_hash"] == run["config_hash"]
    # samples=False is rollcli sweep without --samples (the study does not ask for them).
    (tmp_path / "s.toml").write_text(STUDY)
    subprocess.run(
        [str(find_rollcli()), "sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "o"),
         "--quiet", "--set", "samples=3"],
        check=True,
    )
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["config"] == without.run["config"] and run["config_hash"] == without.run["config_hash"]


def test_validate_takes_set() -> None:
    v = rollpy.validate(STUDY, set={"wave.amplitude": [0.05, 0.1, 0.2]})
    assert v["cells"] == 2 * 3 * 3


def test_a_what_if_keeps_the_grid_point_and_the_draws(tmp_path: Path) -> None:
    # Cell 4: gains paper, F = 0.2, Ω = 0.9 (cells: gains slowest, then F, then Ω).
    replay = rollpy.simulate(STUDY, cell=4, sample=2)
    assert (replay.gains, replay.grid) == ("paper", {"wave.amplitude": 0.2, "wave.omega": 0.9})
    w = rollpy.simulate(STUDY, cell=4, sample=2, set={"actuator.omega_max": 0.05})
    assert (w.gains, w.grid) == ("paper", {"wave.amplitude": 0.2, "wave.omega": 0.9})
    assert w.params["actuator"]["omega_max"] == 0.05
    for a, b in [("plant", "beta"), ("wave", "phase"), ("wave", "omega"), ("wave", "amplitude")]:
        assert w.params[a][b] == replay.params[a][b], (a, b)
    same = rollpy.simulate(STUDY, cell=4, sample=2, set=["actuator.omega_max=0.03"])
    assert same.metrics == replay.metrics
    # rollcli simulate --set gives the same what-if.
    (tmp_path / "s.toml").write_text(STUDY)
    out = subprocess.run(
        [str(find_rollcli()), "simulate", str(tmp_path / "s.toml"), "--cell", "4", "--sample", "2",
         "--set", "actuator.omega_max=0.05"],
        check=True, capture_output=True, text=True,
    ).stdout
    cli = json.loads(out)
    assert cli["metrics"] == w.metrics and cli["grid"] == w.grid and cli["gains"] == "paper"
    with pytest.raises(rollpy.ConfigError, match="keeps the sample's draws"):
        rollpy.simulate(STUDY, cell=4, sample=2, set={"seed": 9})
    with pytest.raises(rollpy.ConfigError, match="single values"):
        rollpy.simulate(STUDY, cell=4, sample=2, set={"wave.omega": [0.8, 0.9]})


def test_the_trajectory_ends_at_the_end_of_the_run() -> None:
    sim = rollpy.simulate(STUDY, cell=0, sample=0, every=7)
    assert sim.trajectory is not None
    assert sim.trajectory["t"][-1] == sim.metrics["run_time"]


def batch_args(**kw):
    args = dict(dt=0.01, duration=2.0, beta=0.2, amplitude=0.1, omega=0.9, k1=2.0, k2=3.0,
                mass=15.0, arm=3.0, eccentricity=1.0, omega_max=0.03)
    args.update(kw)
    return args


def test_run_batch_refuses_masked_arrays() -> None:
    omega = np.ma.masked_array([0.8, 0.9, 1.0], mask=[False, True, False])
    with pytest.raises(TypeError, match=r"omega is a masked array.*compressed\(\)"):
        rollpy.run_batch(**batch_args(omega=omega))
    # Without a mask it is an ordinary array, and the compressed one runs.
    out = rollpy.run_batch(**batch_args(omega=omega.compressed()))
    assert len(out["rms_alpha"]) == 2


def test_progress_on_a_pipe_prints_whole_lines_at_a_modest_rate(capfd: pytest.CaptureFixture[str]) -> None:
    started = time.monotonic()
    rollpy.sweep(STUDY, threads=1, progress=True, set={"sim.duration": 60.0})
    elapsed = time.monotonic() - started
    err = capfd.readouterr().err
    assert "\r" not in err, "no carriage returns on a non-terminal"
    lines = err.splitlines()
    assert err.endswith("\n") and lines, err
    assert all(line.startswith("rollpy.sweep: ") for line in lines), lines
    assert "100.0 %" in lines[-1]
    # One line every 10 s at most, plus the first and the last.
    assert len(lines) <= 2 + elapsed / 10.0, (len(lines), elapsed)
