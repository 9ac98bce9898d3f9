"""rollpy against rollcli: the same study gives the same numbers, bit for bit.

A small study written here (2 gain sets x 3 wave amplitudes x 2 motor top speeds = 12
cells, with five sampled parameters, sampled control, a dwell and a ramp) runs through
`rollcli sweep --samples` and through `rollpy.sweep`; every column of summary.csv and
samples.csv must equal rollpy's arrays float for float (NaN where the CSV field is
empty). Some cells capsize and some do not settle, so every column kind and missing
values are exercised. `run_batch` is checked against the sweep on the same draws, and
`simulate` against `rollcli simulate`.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import rollpy
from _rollcli import REPO, find_rollcli

STUDY = """
seed = 11
samples = 24
design = "latin"

[sim]
dt = 0.01
duration = 40.0
settling_band = 0.02
settling_dwell = 5.0
control_period = 0.02

[plant]
beta = { dist = "truncated_normal", mean = 0.1, std = 0.03, low = 0.02, high = 0.2 }

[wave]
amplitude = [0.02, 0.1, 0.25]
omega = { dist = "uniform", low = 0.8, high = 1.0 }
phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }
ramp_time = 5.0

[estimate]
amplitude = { dist = "normal", mean = 0.1, std = 0.01 }

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = [20.0, 50.0]
torque_scale = 1.0e6

[initial]
alpha = { dist = "uniform", low = -0.2, high = 0.2 }
rate = 0.05

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0

[[gains]]
name = "stiff"
k1 = 4.0
k2 = 8.0
"""

# The same study as a dict, with ints where the TOML has floats.
STUDY_DICT: dict[str, Any] = {
    "seed": 11,
    "samples": 24,
    "design": "latin",
    "sim": {"dt": 0.01, "duration": 40, "settling_band": 0.02, "settling_dwell": 5, "control_period": 0.02},
    "plant": {"beta": {"dist": "truncated_normal", "mean": 0.1, "std": 0.03, "low": 0.02, "high": 0.2}},
    "wave": {
        "amplitude": [0.02, 0.1, 0.25],
        "omega": {"dist": "uniform", "low": 0.8, "high": 1},
        "phase": {"dist": "uniform", "low": 0, "high": 6.283185307179586},
        "ramp_time": 5,
    },
    "estimate": {"amplitude": {"dist": "normal", "mean": 0.1, "std": 0.01}},
    "actuator": {"mass": 15, "arm": 3, "eccentricity": 1, "omega_max": [20, 50], "torque_scale": 1e6},
    "initial": {"alpha": {"dist": "uniform", "low": -0.2, "high": 0.2}, "rate": 0.05},
    "gains": [{"name": "paper", "k1": 2, "k2": 3}, {"name": "stiff", "k1": 4, "k2": 8}],
}


@pytest.fixture(scope="module")
def study_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("study") / "study.toml"
    path.write_text(STUDY)
    return path


@pytest.fixture(scope="module")
def cli_out(study_file: Path) -> Path:
    out = study_file.parent / "out"
    subprocess.run(
        [str(find_rollcli()), "sweep", str(study_file), "-o", str(out), "--quiet", "--samples", "--threads", "2"],
        check=True,
    )
    return out


@pytest.fixture(scope="module")
def result(study_file: Path) -> rollpy.SweepResult:
    return rollpy.sweep(study_file)


def read_csv(path: Path) -> pd.DataFrame:
    # The exact f64 of the shortest round-trip text the CLI writes: pandas 3 parses it
    # exactly by default (and deprecates the option), pandas 2 needs round_trip.
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


def assert_same_column(name: str, ours: np.ndarray, csv: pd.Series) -> None:
    assert len(ours) == len(csv), name
    if ours.dtype == object:
        assert list(ours) == list(csv), name
        assert all(type(x) is str for x in ours), name
        return
    assert ours.dtype == csv.dtype, (name, ours.dtype, csv.dtype)
    theirs = csv.to_numpy()
    if ours.dtype == np.float64:
        nan = np.isnan(ours)
        assert (nan == np.isnan(theirs)).all(), name
        # Bit for bit, not merely ==.
        assert (ours[~nan].view(np.int64) == theirs[~nan].view(np.int64)).all(), name
    else:
        assert (ours == theirs).all(), name


def test_summary_and_samples_equal_the_cli_csv_files(result: rollpy.SweepResult, cli_out: Path) -> None:
    summary = read_csv(cli_out / "summary.csv")
    samples = read_csv(cli_out / "samples.csv")
    assert list(result.summary) == list(summary.columns)
    assert result.samples is not None
    assert list(result.samples) == list(samples.columns)
    for name, csv in summary.items():
        assert_same_column(str(name), result.summary[str(name)], csv)
    for name, csv in samples.items():
        assert_same_column(str(name), result.samples[str(name)], csv)
    # The study exercises what it should: capsizes, unsettled cells (NaN statistics).
    assert result.summary["capsized"].sum() > 0
    assert np.isnan(result.summary["settling_time_p50"]).any()
    assert (result.summary["settled_fraction"] > 0).any()


def test_run_metadata_matches_run_json(result: rollpy.SweepResult, cli_out: Path) -> None:
    run = json.loads((cli_out / "run.json").read_text())
    for key in ["version", "config_hash", "config", "seed", "cells", "samples_per_cell", "steps_per_sample",
                "axes", "sampled", "capsized", "diverged", "isa"]:
        assert result.run[key] == run[key], key
    assert result.run["cell_range"] == [0, 12]
    assert result.run["threads"] >= 1 and result.run["wall_seconds"] > 0
    assert result.run["sample_steps"] == 12 * 24 * 4000
    assert result.run["sample_steps_per_second"] > 0


def test_dict_toml_string_and_path_give_the_same_result(result: rollpy.SweepResult, study_file: Path) -> None:
    for config in (STUDY, str(study_file), STUDY_DICT):
        other = rollpy.sweep(config, threads=1)
        assert other.run["config_hash"] == result.run["config_hash"]
        assert other.run["threads"] == 1
        assert_tables_equal(other.summary, result.summary)
        assert other.samples is not None and result.samples is not None
        assert_tables_equal(other.samples, result.samples)


def assert_tables_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert list(a) == list(b)
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        if a[k].dtype == np.float64:
            assert (a[k].view(np.int64) == b[k].view(np.int64)).all(), k
        else:
            assert (a[k] == b[k]).all(), k


def test_numpy_values_in_a_dict_config_are_accepted(result: rollpy.SweepResult) -> None:
    d = json.loads(json.dumps(STUDY_DICT))
    d["samples"] = np.int64(24)
    d["wave"]["amplitude"] = np.array([0.02, 0.1, 0.25])
    d["actuator"]["mass"] = np.float32(15.0)
    d["estimate"]["omega"] = None  # absent: exact knowledge
    assert rollpy.validate(d)["config_hash"] == result.run["config_hash"]


def test_the_resolved_config_is_a_study_of_its_own(result: rollpy.SweepResult) -> None:
    resolved = rollpy.validate(STUDY)["config"]
    assert resolved == result.run["config"]
    assert rollpy.validate(resolved)["config_hash"] == result.run["config_hash"]


def test_shards_of_cells_concatenate_to_the_whole(result: rollpy.SweepResult, study_file: Path) -> None:
    parts = [rollpy.sweep(study_file, cells=r, samples=(r[0] != 5)) for r in [(0, 5), (5, 5), (5, 12)]]
    assert parts[1].summary["cell"].size == 0
    for k, v in result.summary.items():
        got = np.concatenate([p.summary[k] for p in parts])
        assert got.dtype == v.dtype, k
        if v.dtype == object:
            assert list(got) == list(v), k
        else:
            assert got.tobytes() == v.tobytes(), k
    assert parts[0].run["cell_range"] == [0, 5]
    assert parts[2].samples is None


def test_samples_false_keeps_only_the_summary(study_file: Path, result: rollpy.SweepResult) -> None:
    r = rollpy.sweep(study_file, samples=False)
    assert r.samples is None
    assert_tables_equal(r.summary, result.summary)
    with pytest.raises(ValueError, match="samples=False"):
        r.samples_frame()
    summary, samples = r.to_pandas()
    assert samples is None and len(summary) == 12


def test_pandas_frames_have_the_csv_dtypes(result: rollpy.SweepResult, cli_out: Path) -> None:
    summary, samples = result.to_pandas()
    assert samples is not None
    csv = read_csv(cli_out / "samples.csv")
    for name in csv.columns:
        if csv[name].dtype.kind in "ifb":
            assert samples[name].dtype == csv[name].dtype, name
    pd.testing.assert_frame_equal(summary, read_csv(cli_out / "summary.csv"), check_exact=True)
    pd.testing.assert_frame_equal(samples, csv, check_exact=True)


def test_progress_callback_reaches_the_total(study_file: Path) -> None:
    calls: list[tuple[int, float]] = []
    rollpy.sweep(study_file, progress=lambda done, total: calls.append((done, total)), samples=False)
    # Reports every 0.1 s (the sweep may finish before the first) and one at the end.
    assert calls[-1] == (12 * 24 * 4000, 12 * 24 * 4000)
    for done, total in calls:
        assert 0 <= done <= total == 12 * 24 * 4000


def test_progress_true_writes_to_stderr(study_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rollpy.sweep(study_file, progress=True, samples=False)
    assert "rollpy.sweep" in capsys.readouterr().err


def test_validate_matches_rollcli_validate(study_file: Path) -> None:
    v = rollpy.validate(study_file)
    out = subprocess.run([str(find_rollcli()), "validate", str(study_file)], check=True,
                         capture_output=True, text=True).stdout
    assert f"cells:              {v['cells']}" in out
    assert f"steps per sample:   {v['steps_per_sample']}" in out
    lines = dict(line.split(":", 1) for line in out.splitlines()[1:] if ":" in line)
    assert float(lines["total sample-steps"]) == v["sample_steps"]
    assert f"about {v['memory_bytes'] / 2**20:.1f} MiB ({v['samples_in_flight']:g} samples in flight)" in out
    assert v["cells"] == 12 and v["samples_per_cell"] == 24 and v["steps_per_sample"] == 4000
    assert v["sampled"] == ["plant.beta", "wave.omega", "wave.phase", "estimate.amplitude", "initial.alpha"]
    assert [a["key"] for a in v["axes"]] == ["wave.amplitude", "actuator.omega_max"]
    assert v["gain_sets"] == ["paper", "stiff"]


def test_simulate_equals_rollcli_simulate(study_file: Path, result: rollpy.SweepResult, tmp_path: Path) -> None:
    assert result.samples is not None
    # A capsized sample and a settled one.
    capsized = int(np.flatnonzero(result.samples["capsized"])[0])
    settled = int(np.flatnonzero(result.samples["settled"])[0])
    for row in (capsized, settled):
        cell, sample = int(result.samples["cell"][row]), int(result.samples["sample"][row])
        csv = tmp_path / f"t{row}.csv"
        out = subprocess.run(
            [str(find_rollcli()), "simulate", str(study_file), "--cell", str(cell), "--sample", str(sample),
             "--csv", str(csv), "--every", "3"],
            check=True, capture_output=True, text=True,
        ).stdout
        sim = rollpy.simulate(study_file, cell=cell, sample=sample, every=3)
        # Every field rollcli prints, the grid point that ran included.
        assert {"cell": sim.cell, "sample": sim.sample, "gains": sim.gains, "grid": sim.grid, "set": sim.set,
                "params": sim.params, "metrics": sim.metrics} == json.loads(out)
        assert sim.trajectory is not None
        traj = read_csv(csv)
        assert list(sim.trajectory) == list(traj.columns)
        for name in traj.columns:
            assert_same_column(str(name), sim.trajectory[str(name)], traj[name])
        # The metrics are that sample's row of the samples table.
        for name, value in sim.metrics.items():
            ours = result.samples[name][row]
            assert (np.isnan(ours) if value is None else ours == value), name
        # Without recording: the same metrics, no trajectory.
        bare = rollpy.simulate(STUDY, cell=cell, sample=sample, record=False)
        assert bare.trajectory is None and bare.metrics == sim.metrics
        frame = sim.trajectory_frame()
        assert frame["saturated"].dtype == np.bool_ and len(frame) == len(traj)


def batch_inputs(result: rollpy.SweepResult) -> dict[str, Any]:
    """run_batch's arguments for the samples of a sweep: the drawn and grid values from
    the samples table, the fixed ones from the resolved study."""
    assert result.samples is not None
    samples, config = result.samples, result.run["config"]
    kwargs: dict[str, Any] = {}
    for arg, key in rollpy.BATCH_KEYS.items():
        section, name = key.split(".")
        if key in samples:
            kwargs[arg] = samples[key]
        elif section == "gains":
            by_name = {g["name"]: g[name] for g in config["gains"]}
            kwargs[arg] = np.array([by_name[g] for g in samples["gains"]])
        elif name in config[section]:
            kwargs[arg] = config[section][name]
    sim = config["sim"]
    return dict(kwargs, dt=sim["dt"], duration=sim["duration"], settling_band=sim["settling_band"],
                settling_dwell=sim["settling_dwell"], capsize_threshold=sim["capsize_threshold"],
                control_period=sim["control_period"])


def test_run_batch_equals_the_sweep_on_the_same_draws(result: rollpy.SweepResult) -> None:
    assert result.samples is not None
    kwargs = batch_inputs(result)
    # Scalars (the fixed values) broadcast against the per-sample arrays.
    assert np.ndim(kwargs["mass"]) == 0 and np.ndim(kwargs["beta"]) == 1
    metrics = rollpy.run_batch(**kwargs)
    n = len(result.samples["cell"])
    assert set(metrics) <= set(result.samples)
    assert len(metrics) == 14
    for name, ours in metrics.items():
        theirs = result.samples[name]
        assert ours.shape == (n,) and ours.dtype == theirs.dtype, name
        if ours.dtype == np.float64:
            assert ours.tobytes() == theirs.tobytes(), name
        else:
            assert (ours == theirs).all(), name
    # Thread count and a reversed order change nothing.
    rev = {k: (v[::-1] if np.ndim(v) == 1 else v) for k, v in kwargs.items()}
    again = rollpy.run_batch(**rev, threads=1)
    for name, ours in metrics.items():
        assert again[name][::-1].tobytes() == ours.tobytes(), name


def test_run_batch_broadcasts_and_defaults_to_exact_knowledge() -> None:
    omega = np.linspace(0.5, 1.5, 7)
    common = dict(dt=0.01, duration=20.0, beta=0.1, amplitude=0.1, k1=2, k2=3, mass=15.0, arm=3.0,
                  eccentricity=1.0, omega_max=50.0, torque_scale=1e6, alpha0=0.1)
    exact = rollpy.run_batch(omega=omega, **common)
    explicit = rollpy.run_batch(omega=omega, estimate_omega=omega, estimate_amplitude=0.1, estimate_phase=0.0,
                                **common)
    for k in exact:
        assert exact[k].shape == (7,)
        assert exact[k].tobytes() == explicit[k].tobytes(), k
    one = rollpy.run_batch(omega=1.0, **common)
    assert one["settled"].shape == (1,)
    column = rollpy.run_batch(omega=omega[:, None][:, 0].tolist(), **common)
    assert column["rms_alpha"].tobytes() == exact["rms_alpha"].tobytes()
    empty = rollpy.run_batch(omega=np.array([]), **common)
    assert all(v.shape == (0,) for v in empty.values())
    assert empty["saturation_episodes"].dtype == np.int64 and empty["settled"].dtype == np.bool_


def test_version() -> None:
    out = subprocess.run([str(find_rollcli()), "--version"], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["rollcli", rollpy.__version__]


def test_examples_are_valid_studies() -> None:
    for path in sorted((REPO / "examples").glob("*.toml")):
        v = rollpy.validate(path)
        assert v["cells"] >= 1, path


class _Stop(Exception):
    """Raised by a progress callback to end a call once the test has seen enough."""


# A sweep that runs far longer than the test waits (12 cells x 10^5 samples x 4000
# steps, 4.8e9 sample-steps: over 10 s on 2 cores): the calls below end when the test
# says so, after about half a second.
_LONG_STUDY = dict(STUDY_DICT, samples=100_000)
# At most this many progress ticks (one per 0.1 s of a call) before a probe gives up.
_MAX_TICKS = 100


def _alternations(seq: list[str]) -> int:
    return sum(1 for a, b in zip(seq, seq[1:]) if a != b)


def test_the_gil_is_released_during_a_sweep() -> None:
    """Two sweeps in two threads run at the same time: their progress ticks interleave.

    Each call reports progress from inside, every 0.1 s. A call that held the GIL for its
    whole length would keep the other thread out of Python, so the other call could not
    even start until it returned: the ticks would come as A..A B..B, one alternation. With
    the GIL released they alternate; at four alternations both calls are stopped (a
    callback's exception cancels its sweep). No clock is read: only the order of events.
    """
    import threading

    order: list[str] = []
    ticks = {"a": 0, "b": 0}
    errors: list[BaseException] = []

    def run(name: str) -> None:
        def progress(done: float, total: float) -> None:
            order.append(name)
            ticks[name] += 1
            if _alternations(order) >= 4 or ticks[name] >= _MAX_TICKS:
                raise _Stop

        try:
            rollpy.sweep(_LONG_STUDY, samples=False, progress=progress)
            errors.append(AssertionError(f"sweep {name} finished before the test stopped it"))
        except _Stop:
            pass
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(n,)) for n in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert _alternations(order) >= 4, f"the two sweeps did not run at once: {''.join(order)}"


def test_the_gil_is_released_during_a_batch() -> None:
    """While the main thread is inside run_batch, another thread's sweep keeps ticking.

    The helper thread's progress callback needs the GIL; it counts the ticks that come
    while the main thread is inside run_batch (a flag set just before the call). Holding
    the GIL for the call would allow at most a tick or two (those that slip in between
    setting the flag and entering the call). Five ticks inside show the GIL free; the
    helper then interrupts the batch with SIGINT (run_batch raises the handler's
    exception) and stops its own sweep. The batch would take about 20 s; the test stops
    it after about 0.5 s.
    """
    import os
    import signal
    import threading

    class Interrupted(Exception):
        pass

    state = {"inside": False, "seen": 0}
    errors: list[BaseException] = []

    def helper() -> None:
        def progress(done: float, total: float) -> None:
            if state["inside"]:
                state["seen"] += 1
                if state["seen"] >= 5:
                    os.kill(os.getpid(), signal.SIGINT)
                    raise _Stop
            if not state["inside"] and state["seen"] > 0:
                raise _Stop  # run_batch returned: nothing more to see

        try:
            rollpy.sweep(_LONG_STUDY, samples=False, progress=progress, threads=1)
        except _Stop:
            pass
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    def interrupted(signum: int, frame: Any) -> None:
        raise Interrupted

    kwargs = dict(dt=0.01, duration=2000.0, beta=0.1, amplitude=0.1, omega=np.linspace(0.5, 1.5, 20000),
                  k1=2.0, k2=3.0, mass=15.0, arm=3.0, eccentricity=1.0, omega_max=50.0, torque_scale=1e6)
    previous = signal.signal(signal.SIGINT, interrupted)
    t = threading.Thread(target=helper)
    try:
        t.start()
        state["inside"] = True
        try:
            rollpy.run_batch(**kwargs)
            finished = True
        except Interrupted:
            finished = False
        state["inside"] = False
        t.join()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not errors, errors
    assert state["seen"] >= 5 and not finished, f"{state['seen']} ticks of the other thread while run_batch ran"
