"""rollpy.split against rollcli on a [rare] study: the same tables, number for number.

The splitting sweep of a small two-cell study runs once through `rollcli sweep` and once
through `rollpy.split`; every column of summary.csv (but the CLI's text-only ones),
runs.csv, levels.csv and paths.csv must equal rollpy's arrays float for float: both call
rollcore's `run_cell` with the same keys, and the CSV's shortest round-trip decimals read
back as the same doubles. rollpy.sweep refuses a [rare] study (it would count instead),
and rollpy.split one without [rare].
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rollpy
from _rollcli import find_rollcli

STUDY = """
seed = 4
samples = 24

[sim]
dt = 0.05
duration = 60.0

[plant]
beta = 0.1

[wave]
spectrum = "white_noise"
s0 = [0.0008, 0.0006]

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0

[initial]
alpha = 0.0

[exposure]
burn_in = 10.0

[rare]
runs = 4
block = 2
kill = 4

[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"
"""


@pytest.fixture(scope="module")
def study_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("split") / "rare.toml"
    path.write_text(STUDY)
    return path


@pytest.fixture(scope="module")
def cli_out(study_file: Path) -> Path:
    out = study_file.parent / "out"
    subprocess.run([str(find_rollcli()), "sweep", str(study_file), "-o", str(out), "--quiet"], check=True)
    return out


def test_split_equals_the_cli_tables(study_file: Path, cli_out: Path) -> None:
    result = rollpy.split(study_file, threads=2)
    text = {"gains", "end", "lineage", "method", "stop_reason"}
    for table in ("summary", "runs", "levels", "paths"):
        csv = pd.read_csv(cli_out / f"{table}.csv", dtype={"lineage": str, "gains": str})
        ours = getattr(result, table)
        assert len(ours) > 0
        for name, column in ours.items():
            assert name in csv.columns, (table, name)
            if name in text:
                assert [str(x) for x in column] == [("" if pd.isna(x) else str(x)) for x in csv[name]], (table, name)
                continue
            a = np.asarray(column, dtype=float)
            b = csv[name].to_numpy(dtype=float)
            assert np.array_equal(a, b, equal_nan=True), (table, name, a[:5], b[:5])
    assert result.frame("paths").shape[0] == len(result.paths["lineage"])
    # Thread counts change nothing.
    again = rollpy.split(study_file, threads=1)
    for table in ("summary", "runs", "levels", "paths"):
        for name, column in getattr(result, table).items():
            other = getattr(again, table)[name]
            if name in text:
                assert list(column) == list(other)
            else:
                assert np.array_equal(np.asarray(column, dtype=float), np.asarray(other, dtype=float), equal_nan=True)


def test_sweep_refuses_a_rare_study_and_split_a_counting_one(study_file: Path) -> None:
    with pytest.raises(ValueError, match=r"\[rare\].*rollpy.split"):
        rollpy.sweep(study_file)
    counting = STUDY.split("[rare]")[0] + STUDY.split("kill = 4")[1]
    with pytest.raises(ValueError, match=r"no \[rare\] section"):
        rollpy.split(counting)


def test_simulate_replays_a_path_from_its_lineage_as_the_cli_does(study_file: Path, cli_out: Path) -> None:
    """rollpy.simulate(sample=..., lineage=...) on the first and last rows of paths.csv is
    `rollcli simulate --sample --lineage`: the same report (metrics, params, lineage,
    max_coordinate), the row's capsize time to the bit (the replay redraws the same
    Philox streams along the lineage's branch points), and the trajectory the CLI writes
    with --csv, every point's doubles (the CSV's shortest round-trip decimals)."""
    paths = pd.read_csv(cli_out / "paths.csv", dtype={"lineage": str, "capsize_time": str})
    assert len(paths) >= 2
    assert paths["lineage"].notna().any(), "a split path among the rows replayed"
    rows = [0, int(np.flatnonzero(paths["lineage"].notna().to_numpy())[-1]), len(paths) - 1]
    for k, (_, row) in enumerate(paths.iloc[rows].iterrows()):
        lineage = "" if pd.isna(row["lineage"]) else row["lineage"]
        csv = cli_out.parent / f"lineage_replay{k}.csv"
        done = subprocess.run(
            [str(find_rollcli()), "simulate", str(study_file), "--cell", str(row["cell"]), "--sample",
             str(row["sample"]), "--lineage", lineage, "--csv", str(csv), "--every", "3"],
            check=True, capture_output=True, text=True,
        )
        cli = json.loads(done.stdout)
        # pandas 3 parses decimals correctly rounded by default (and deprecates the option).
        exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
        traj = pd.read_csv(csv, **exact)
        every3 = rollpy.simulate(study_file, cell=int(row["cell"]), sample=int(row["sample"]), lineage=lineage,
                                 every=3)
        assert every3.trajectory is not None and len(traj) > 10
        for name in traj.columns:
            np.testing.assert_array_equal(np.asarray(every3.trajectory[name]), traj[name].to_numpy(), err_msg=name)
        sim = rollpy.simulate(study_file, cell=int(row["cell"]), sample=int(row["sample"]), lineage=lineage)
        assert sim.metrics == cli["metrics"]
        assert sim.params == cli["params"]
        assert sim.lineage == cli["lineage"] == lineage
        assert sim.inputs is None and cli["inputs"] is None
        assert sim.max_coordinate == cli["max_coordinate"]
        assert sim.metrics["capsized"] is True
        assert sim.metrics["capsize_time"] == float(row["capsize_time"])
        assert sim.trajectory is not None and sim.trajectory["t"][-1] == sim.metrics["capsize_time"]
        bare = rollpy.simulate(study_file, cell=int(row["cell"]), sample=int(row["sample"]), lineage=lineage,
                               record=False)
        assert bare.trajectory is None and bare.metrics == sim.metrics


def test_simulate_refuses_a_lineage_that_is_not_the_studys(study_file: Path) -> None:
    roots = 4 * 24  # rare.runs x samples
    with pytest.raises(ValueError, match=rf"sample = {roots}: the cell's runs have root samples 0 to {roots - 1}"):
        rollpy.simulate(study_file, sample=roots, lineage="")
    with pytest.raises(ValueError, match=r"lineage \"x\""):
        rollpy.simulate(study_file, lineage="x")
    with pytest.raises(ValueError, match=r'rare.method is "splitting": replay its paths with sample and lineage'):
        rollpy.simulate(study_file, inputs=[0.0])
    with pytest.raises(ValueError, match=r"lineage and inputs: give one"):
        rollpy.simulate(study_file, lineage="", inputs=[0.0])
    with pytest.raises(ValueError, match=r"set with lineage"):
        rollpy.simulate(study_file, lineage="", set=["plant.beta=0.2"])
    with pytest.raises(ValueError, match=r"cell = 9 "):
        rollpy.simulate(study_file, cell=9, lineage="")
    counting = STUDY.split("[rare]")[0] + STUDY.split("kill = 4")[1]
    with pytest.raises(ValueError, match=r"no \[rare\] section"):
        rollpy.simulate(counting, lineage="")
