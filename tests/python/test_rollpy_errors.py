"""rollpy's errors: Python exceptions with rollcli's messages, never a crash.

Every file of the bad-input corpus (tests/bad_configs/) must raise rollpy.ConfigError
from `rollpy.validate` with exactly the message `rollcli validate` prints after
"error: ". Wrong arguments raise TypeError or ValueError naming the argument.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import rollpy
from _rollcli import REPO, find_rollcli

BASE = {
    "samples": 4,
    "sim": {"dt": 0.01, "duration": 1.0},
    "plant": {"beta": 0.5},
    "wave": {"amplitude": 1.0, "omega": 2.0},
    "actuator": {"mass": 15, "arm": 3, "eccentricity": 1, "omega_max": 0.15},
    "gains": [{"name": "paper", "k1": 2, "k2": 3}],
}

BATCH = dict(dt=0.01, duration=2.0, beta=0.5, amplitude=0.1, omega=1.0, k1=2.0, k2=3.0, mass=15.0,
             arm=3.0, eccentricity=1.0, omega_max=50.0, torque_scale=1e6)


def with_(path: str, value: object) -> dict:
    """BASE with one value replaced (dotted path)."""
    import copy

    d = copy.deepcopy(BASE)
    *parents, last = path.split(".")
    node: dict = d
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value
    return d


def corpus() -> list[Path]:
    files = sorted((REPO / "tests" / "bad_configs").glob("*.toml"))
    assert len(files) > 40, "the corpus of bad study files is missing"
    return files


def test_every_bad_study_file_gives_the_cli_message() -> None:
    cli = str(find_rollcli())
    mismatches = []
    for path in corpus():
        rel = str(path.relative_to(REPO))
        expected = subprocess.run([cli, "validate", rel], capture_output=True, text=True, cwd=REPO).stderr
        try:
            rollpy.validate(REPO / rel)
        except rollpy.ConfigError as e:
            # rollpy labels the file with the path as given, as the CLI does.
            got = "error: " + str(e).replace(str(REPO / rel), rel) + "\n"
        else:
            got = "(no error)\n"
        if got != expected:
            mismatches.append(f"{rel}:\n  cli:    {expected.strip()}\n  rollpy: {got.strip()}")
    assert not mismatches, "\n".join(mismatches)


def test_config_error_is_a_value_error_naming_key_value_and_expectation() -> None:
    with pytest.raises(rollpy.ConfigError) as info:
        rollpy.validate(with_("actuator.mass", -1))
    e = info.value
    assert isinstance(e, ValueError)
    assert str(e) == "actuator.mass = -1 is out of range: expected a finite number > 0"
    assert (e.key, e.value, e.expected) == ("actuator.mass", -1.0, "a finite number > 0")
    with pytest.raises(rollpy.ConfigError, match=r"gains\[0\].name = \"\" is not allowed") as info:
        rollpy.validate(with_("gains", [{"name": "", "k1": 2, "k2": 3}]))
    assert info.value.key == "gains[0].name"


def test_toml_errors_have_line_and_column() -> None:
    text = "samples = 4\n[sim]\ndt = 0.01\nduration = \n"
    with pytest.raises(rollpy.ConfigError, match="line 4, column 12") as info:
        rollpy.sweep(text)
    assert info.value.key is None


def test_unknown_keys_and_wrong_types_in_a_dict() -> None:
    with pytest.raises(rollpy.ConfigError, match="unknown field `colour`"):
        rollpy.validate(with_("wave.colour", 1))
    with pytest.raises(rollpy.ConfigError, match="invalid type"):
        rollpy.validate(with_("samples", "four"))
    with pytest.raises(rollpy.ConfigError, match="missing field `samples`"):
        rollpy.validate({k: v for k, v in BASE.items() if k != "samples"})
    with pytest.raises(TypeError, match="config key wave.omega: a object"):
        rollpy.validate(with_("wave.omega", object()))
    with pytest.raises(TypeError, match="config keys must be strings"):
        rollpy.validate({1: 2})
    # NaN reaches the core's check, as in a TOML file.
    with pytest.raises(rollpy.ConfigError, match="plant.beta = NaN is out of range"):
        rollpy.validate(with_("plant.beta", float("nan")))


def test_bad_config_arguments() -> None:
    with pytest.raises(TypeError, match="config must be a path, a TOML string or a dict"):
        rollpy.sweep(42)  # type: ignore[arg-type]
    with pytest.raises(FileNotFoundError):
        rollpy.sweep("no/such/study.toml")
    with pytest.raises(FileNotFoundError):
        rollpy.validate(Path("no/such/study.toml"))
    with pytest.raises(rollpy.ConfigError, match="the study is empty"):
        rollpy.validate("# only = a comment\n")


def test_bad_sweep_and_simulate_arguments() -> None:
    with pytest.raises(ValueError, match="threads"):
        rollpy.sweep(BASE, threads=0)
    with pytest.raises(TypeError, match="threads"):
        rollpy.sweep(BASE, threads=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"cells = \(0, 2\) is out of range"):
        rollpy.sweep(BASE, cells=(0, 2))
    with pytest.raises(ValueError, match="out of range"):
        rollpy.sweep(BASE, cells=(1, 0))
    with pytest.raises(ValueError, match="cell = 1 is out of range: the study has 1 cells"):
        rollpy.simulate(BASE, cell=1)
    with pytest.raises(ValueError, match="sample = 4 is out of range: each cell has 4 samples"):
        rollpy.simulate(BASE, sample=4)
    with pytest.raises(ValueError, match="every"):
        rollpy.simulate(BASE, every=0)
    with pytest.raises(TypeError, match="progress"):
        rollpy.sweep(BASE, progress="yes")  # type: ignore[arg-type]


def test_an_error_in_the_progress_callback_stops_the_sweep() -> None:
    def fail(done: int, total: float) -> None:
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        rollpy.sweep(with_("samples", 100000), progress=fail, samples=False)


def test_run_batch_shapes_and_dtypes() -> None:
    with pytest.raises(ValueError, match="do not broadcast.*omega: \\(3,\\).*mass: \\(2,\\)"):
        rollpy.run_batch(**dict(BATCH, omega=np.ones(3), mass=np.ones(2) * 15))
    with pytest.raises(ValueError, match="beta must be a number or a 1-D array, not an array of shape \\(2, 2\\)"):
        rollpy.run_batch(**dict(BATCH, beta=np.ones((2, 2))))
    with pytest.raises(TypeError, match="k1 must be a real number"):
        rollpy.run_batch(**dict(BATCH, k1=np.array(["a", "b"])))
    with pytest.raises(TypeError, match="omega must be a real number"):
        rollpy.run_batch(**dict(BATCH, omega=np.array([1 + 1j])))
    with pytest.raises(TypeError, match="dt must be a number"):
        rollpy.run_batch(**dict(BATCH, dt="0.01"))
    with pytest.raises(TypeError):
        rollpy.run_batch(**dict(BATCH, colour=1))  # type: ignore[arg-type]
    # Integer arrays are fine.
    out = rollpy.run_batch(**dict(BATCH, mass=np.array([15, 16])))
    assert out["settled"].shape == (2,)


def test_run_batch_names_the_first_bad_sample() -> None:
    omega = np.array([1.0, 0.9, 0.8, -0.5, -1.0])
    with pytest.raises(rollpy.ConfigError) as info:
        rollpy.run_batch(**dict(BATCH, omega=omega))
    e = info.value
    assert str(e).startswith("sample 3: wave.omega = -0.5 is out of range: expected a finite number >= 0")
    assert "argument `omega`" in str(e)
    assert (e.index, e.key, e.value) == (3, "wave.omega", -0.5)
    with pytest.raises(rollpy.ConfigError, match="sample 1: actuator.omega_max = 0 is out of range"):
        rollpy.run_batch(**dict(BATCH, omega_max=np.array([1.0, 0.0])))
    with pytest.raises(rollpy.ConfigError, match="sample 0: initial.alpha = inf"):
        rollpy.run_batch(**dict(BATCH, alpha0=np.inf))
    with pytest.raises(rollpy.ConfigError, match="sample 1: gains k1 = -1, k2 = 3 .*allow_unstable=True"):
        rollpy.run_batch(**dict(BATCH, k1=np.array([1.0, -1.0])))
    assert rollpy.run_batch(**dict(BATCH, k1=np.array([1.0, -1.0])), allow_unstable=True)["run_time"].shape == (2,)


def test_run_batch_checks_the_settings() -> None:
    with pytest.raises(rollpy.ConfigError, match="duration = 2.005 must be a whole multiple of dt = 0.01") as info:
        rollpy.run_batch(**dict(BATCH, duration=2.005))
    assert info.value.key == "duration"
    with pytest.raises(rollpy.ConfigError, match="dt = 0 is out of range"):
        rollpy.run_batch(**dict(BATCH, dt=0.0))
    with pytest.raises(rollpy.ConfigError, match="only one of settling_band and settling_relative"):
        rollpy.run_batch(**BATCH, settling_band=0.1, settling_relative=0.1)
    with pytest.raises(rollpy.ConfigError, match="capsize_threshold = 0.5 is out of range"):
        rollpy.run_batch(**BATCH, capsize_threshold=0.5)
    with pytest.raises(rollpy.ConfigError, match="control_period"):
        rollpy.run_batch(**BATCH, control_period=0.015)
    with pytest.raises(ValueError, match="threads"):
        rollpy.run_batch(**BATCH, threads=0)
