"""rollpy: Monte Carlo robustness studies of an unbalanced-mass ship-roll stabilizer.

The Rust engine of ``rollcli`` (rollcore), from Python, with the same numbers:

- :func:`sweep` runs a study (every cell x sample) and returns its summary and sample
  tables as dicts of numpy arrays (:class:`SweepResult`), equal to rollcli's
  ``summary.csv`` and ``samples.csv`` value for value.
- :func:`simulate` replays one sample with its trajectory, as ``rollcli simulate``.
- :func:`run_batch` simulates per-sample parameter arrays of your own design (SALib,
  ``scipy.stats.qmc``, ...) on all cores.
- :func:`validate` checks a study and tells its size.
- :func:`fit_roll_decay` fits linear, quadratic (and cubic) damping to a roll-decay
  record, with the fit's uncertainty.
- :mod:`rollpy.distributed` runs a sweep on a Dask cluster, with the local result.
- ``result.plot`` (:mod:`rollpy.plot`) draws a sweep's heatmaps, settling-time
  distributions and saturation curves with matplotlib (``pip install matplotlib``; in a
  rollstab checkout ``pip install "./crates/rollpy[plot]"``).

A study (``config``) is one of:

- a path (``str`` naming an existing file, or any ``os.PathLike``) of a TOML study file,
- a TOML string (any ``str`` that is not an existing file and holds a newline or ``=``),
- a dict of the same schema, e.g. ``{"samples": 100, "sim": {"dt": 1e-3, ...},
  "gains": [{"name": "paper", "k1": 2, "k2": 3}], ...}`` (ints and floats both work;
  a ``None`` value means "absent": the default applies).

See the README of the repository for the schema. Every long call releases the GIL,
runs on ``threads`` worker threads (default: all cores), and stops on Ctrl-C with
``KeyboardInterrupt``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _rollpy
from ._rollpy import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from .plot import SweepPlots

__version__: str = _rollpy.__version__

__all__ = [
    "ConfigError",
    "SweepResult",
    "SplitResult",
    "Simulation",
    "sweep",
    "split",
    "simulate",
    "run_batch",
    "validate",
    "fit_roll_decay",
    "DecayFit",
    "BATCH_KEYS",
    "__version__",
]

Config = Union[str, "os.PathLike[str]", Mapping[str, Any]]
"""A study: a path, a TOML string or a dict of the CLI's schema."""

Progress = Union[bool, Callable[[int, float], object], None]

Overrides = Union[Sequence[str], Mapping[str, Any], None]
"""``set=``: ``key=value`` overrides of a study, as ``rollcli --set``: a list of
``"key=value"`` strings (the value in TOML, e.g. ``"wave.omega=[0.8, 0.9]"``) or a dict
``{"wave.omega": 0.9, "gains.0.k1": 4}``."""


def _toml(value: Any, key: str) -> str:
    """A Python value as a TOML value, for ``set=``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml(v, key) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml(v, key)}" for k, v in value.items()) + " }"
    raise TypeError(f"set: the value of {key} ({value!r}) is not a number, bool, string, list or dict")


def _overrides(set: Overrides) -> list[str]:
    """``set=`` as ``key=value`` strings."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_toml(v, str(k))}" for k, v in set.items()]
    if isinstance(set, str):
        raise TypeError('set must be a list of "key=value" strings or a dict, not a single string')
    out = []
    for item in set:
        if not isinstance(item, str):
            raise TypeError(f"set: {item!r} is not a \"key=value\" string")
        out.append(item)
    return out


def _source(config: Config) -> Tuple[Any, Optional[str]]:
    """The study as TOML text or a dict for the extension, and its label for messages."""
    if isinstance(config, Mapping):
        return _plain(config, ""), None
    if isinstance(config, os.PathLike):
        path = os.fspath(config)
        return _read(str(path)), str(path)
    if isinstance(config, str):
        if os.path.isfile(config) or not ("\n" in config or "=" in config):
            return _read(config), config
        return config, None
    raise TypeError(
        f"config must be a path, a TOML string or a dict, not {type(config).__name__}"
    )


#: The largest study file read, as rollcli: a study is a few kilobytes of TOML, and
#: ``/dev/zero`` or a log given by mistake must not be read until memory runs out.
_MAX_STUDY_BYTES = 16 << 20


def _read(path: str) -> str:
    """The text of a study file of at most 16 MiB, with rollcli's messages
    (FileNotFoundError and other OSErrors pass through)."""
    with open(path, "rb") as f:
        data = f.read(_MAX_STUDY_BYTES + 1)
    if len(data) > _MAX_STUDY_BYTES:
        e = ConfigError(
            f"{path}: the file is larger than {_MAX_STUDY_BYTES >> 20} MiB; "
            "a study file is a few kilobytes of TOML (see examples/)"
        )
        e.key, e.value, e.expected = None, None, "a study file of at most 16 MiB"
        raise e
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as u:
        e = ConfigError(
            f"cannot read the study file {path}: stream did not contain valid UTF-8 (at byte {u.start})"
        )
        e.key, e.value, e.expected = None, None, "a UTF-8 text file"
        raise e from None


def _plain(value: Any, key: str) -> Any:
    """A config value made of plain dict, list, bool, int, float and str (numpy scalars
    and arrays become Python numbers and lists)."""
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"config keys must be strings, not {type(k).__name__} ({k!r})")
            out[k] = _plain(v, f"{key}.{k}" if key else k)
        return out
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return _plain(value.tolist(), key)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{key}.{i}") for i, v in enumerate(value)]
    raise TypeError(
        f"config key {key}: a {type(value).__name__} ({value!r}) is not a study value; "
        "expected a number, a bool, a string, a list or a dict"
    )


class _StderrProgress:
    """Progress on stderr: tqdm's bar on a terminal when tqdm is installed, a line
    rewritten in place on a terminal without it, and whole lines at most every
    ``LINE_SECONDS`` (and once at the end) when stderr is a file or a pipe."""

    LINE_SECONDS = 10.0

    def __init__(self, label: str) -> None:
        self.label = label
        self.started = time.monotonic()
        self.bar: Any = None
        self.last: Optional[float] = None
        self.done = 0
        self.total = 0.0
        try:
            self.terminal = sys.stderr.isatty()
        except (AttributeError, ValueError):
            self.terminal = False
        self.tqdm = None
        if self.terminal:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                pass
            else:
                self.tqdm = tqdm

    def _line(self, done: int, total: float) -> str:
        elapsed = time.monotonic() - self.started
        frac = done / total if total else 1.0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        return f"{self.label}: {100 * frac:5.1f} %  {rate:.3e} sample-steps/s  ETA {eta_s}"

    def __call__(self, done: int, total: float) -> None:
        self.done, self.total = done, total
        if self.tqdm is not None:
            if self.bar is None:
                self.bar = self.tqdm(total=total, desc=self.label, unit="sample-steps", unit_scale=True)
            self.bar.update(done - self.bar.n)
            return
        if self.terminal:
            sys.stderr.write(f"\r{self._line(done, total)}   ")
            sys.stderr.flush()
            return
        now = time.monotonic()
        if self.last is None or now - self.last >= self.LINE_SECONDS:
            if done < total or self.last is None:
                self.last = now
                sys.stderr.write(self._line(done, total) + "\n")
                sys.stderr.flush()

    def close(self, done: bool) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.terminal:
            sys.stderr.write("\n")
            sys.stderr.flush()
        elif done:
            sys.stderr.write(self._line(int(self.total), self.total) + "\n")
            sys.stderr.flush()


def _frame(columns: Mapping[str, np.ndarray]) -> "pandas.DataFrame":
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - exercised only without pandas
        raise ImportError(
            "pandas is needed for DataFrames: pip install pandas (or rollpy[pandas]); "
            "the columns are also available as numpy arrays in .summary and .samples"
        ) from e
    return pd.DataFrame(dict(columns))


@dataclass
class SweepResult:
    """The result of :func:`sweep`.

    Attributes:
        summary: one entry per column of rollcli's ``summary.csv``, in its order: name
            -> numpy array with one value per cell (int64, float64 with NaN where a
            statistic is undefined, or object arrays of str for ``gains``).
        samples: the same for ``samples.csv`` (one value per sample, bool for flags),
            or None when the sweep ran with ``samples=False``.
        run: the run's metadata, the fields of rollcli's ``run.json``: ``version``,
            ``config_hash`` (equal to the CLI's for the same study), ``config`` (the
            fully resolved study), ``seed``, ``cells``, ``cell_range``,
            ``samples_per_cell``, ``steps_per_sample``, ``axes``, ``sampled``,
            ``capsized``, ``diverged``, ``sample_steps``, ``wall_seconds``,
            ``sample_steps_per_second``, ``threads``, ``isa``.
    """

    summary: dict[str, np.ndarray]
    samples: Optional[dict[str, np.ndarray]]
    run: dict[str, Any] = field(default_factory=dict)

    def summary_frame(self) -> "pandas.DataFrame":
        """The summary as a pandas DataFrame (needs pandas)."""
        return _frame(self.summary)

    def samples_frame(self) -> "pandas.DataFrame":
        """The samples table as a pandas DataFrame (needs pandas; raises ValueError
        when the sweep ran with ``samples=False``)."""
        if self.samples is None:
            raise ValueError("this sweep ran with samples=False: it has no samples table")
        return _frame(self.samples)

    def to_pandas(self) -> "Tuple[pandas.DataFrame, Optional[pandas.DataFrame]]":
        """``(summary_frame, samples_frame)``; the second is None without samples."""
        return self.summary_frame(), (None if self.samples is None else self.samples_frame())

    @property
    def plot(self) -> "SweepPlots":
        """The sweep's figures with matplotlib (needs ``rollpy[plot]``):
        ``result.plot.heatmap()``, ``.settling()``, ``.saturation()``; see
        :mod:`rollpy.plot`."""
        from .plot import SweepPlots

        return SweepPlots(self)


def _threads(threads: Optional[int]) -> Optional[int]:
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)):
        raise TypeError(f"threads must be an int or None, not {type(threads).__name__}")
    if threads < 1:
        raise ValueError(f"threads = {threads}: expected at least 1 (or None for all cores)")
    return int(threads)


def sweep(
    config: Config,
    *,
    threads: Optional[int] = None,
    progress: Progress = False,
    samples: bool = True,
    cells: Optional[Tuple[int, int]] = None,
    set: Overrides = None,
) -> SweepResult:
    """Runs a study: every cell of its grid x its Monte Carlo samples, in parallel.

    Args:
        config: the study (a path, a TOML string or a dict; see the module's doc).
        threads: worker threads (default: all cores). Results do not depend on it.
        progress: True for progress on stderr (tqdm's bar on a terminal when installed;
            whole lines every 10 s and at the end when stderr is a file or a pipe), or a
            callable ``f(done_sample_steps, total_sample_steps)`` called about every
            0.1 s and once at the end with ``done == total``.
        samples: also return the samples table (one row per sample); False saves its
            memory. The run's resolved study (``run["config"]``) has ``output.samples``
            as this says, so its ``config_hash`` equals that of ``rollcli sweep`` with
            ``--samples`` (True) or without it on a study that does not ask for samples
            (False).
        cells: ``(start, stop)`` to run only cells ``start <= cell < stop`` (a shard);
            default all. The rows keep their global cell index.
        set: ``key=value`` overrides, as ``rollcli sweep --set`` (see :data:`Overrides`).

    Returns:
        A :class:`SweepResult` whose tables equal rollcli's CSV files for the same study.

    Raises:
        ConfigError: the study is invalid (the message names key, value, expectation).
        FileNotFoundError: the study file does not exist.
        MemoryError: the sweep (with its samples table) would not fit in memory.
        KeyboardInterrupt: Ctrl-C; the workers stop within milliseconds.
    """
    source, label = _source(config)
    if cells is not None:
        start, stop = (int(c) for c in cells)
        if start < 0 or stop < 0:
            raise ValueError(f"cells = {cells!r}: expected 0 <= start <= stop")
        cells = (start, stop)
    reporter: Any
    if progress is True:
        reporter = _StderrProgress("rollpy.sweep")
    elif progress is False or progress is None:
        reporter = None
    elif callable(progress):
        reporter = progress
    else:
        raise TypeError("progress must be a bool or a callable(done, total)")
    ok = False
    try:
        out = _rollpy.sweep(
            source,
            label,
            cells=cells,
            threads=_threads(threads),
            samples=bool(samples),
            progress=reporter,
            set=_overrides(set),
        )
        run = json.loads(out["run"])
        if reporter is not None:
            reporter(int(run["sample_steps"]), run["sample_steps"])
        ok = True
    finally:
        if isinstance(reporter, _StderrProgress):
            reporter.close(ok)
    return SweepResult(summary=out["summary"], samples=out["samples"], run=run)


@dataclass
class SplitResult:
    """The result of :func:`split`: rollcli's tables of a ``[rare]`` study, each a dict of
    column name -> numpy array (object arrays of str for texts).

    The columns are those of rollcli's files (their dictionary is the ``columns.json``
    beside them, and the README's column table).

    Attributes:
        summary: one row per cell: ``cell``, ``gains``, the grid axes, ``method``,
            ``capsize_probability`` with ``capsize_probability_low``/``_high`` (95 %
            Student-t over the runs), ``se_between``, ``se_within``, the cost
            (``paths``, ``sample_steps``, ``brute_force_sample_steps``, ``speedup``), the
            window (``horizon``, ``horizon_hours``) and, with ``ship.roll_period``, the
            rates per hour.
        runs: one row per run: ``cell``, ``run``, ``estimate``, ``variance_estimate``,
            ``levels``, ``end``, ``paths``, ``sample_steps``.
        levels: every level of every run: ``cell``, ``run``, ``iteration``, ``level``,
            ``killed``, ``survival`` (and ``acceptance`` for subset simulation).
        paths: the capsizing paths of each run's final population: ``cell``, ``run``,
            ``replica``, ``capsize_time``, and the path's identity: ``sample`` and
            ``lineage`` for splitting (replay with ``rollcli simulate --cell C --sample S
            --lineage L``), ``inputs`` for subset simulation (``--inputs "Z..."``).
    """

    summary: dict[str, np.ndarray]
    runs: dict[str, np.ndarray]
    levels: dict[str, np.ndarray]
    paths: dict[str, np.ndarray]

    def frame(self, table: str = "summary") -> "pandas.DataFrame":
        """One of the tables (``summary``, ``runs``, ``levels``, ``paths``) as a pandas
        DataFrame (needs pandas)."""
        if table not in ("summary", "runs", "levels", "paths"):
            raise ValueError(f"table = {table!r}: expected 'summary', 'runs', 'levels' or 'paths'")
        return _frame(getattr(self, table))


def split(
    config: Config,
    *,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, float], object]] = None,
    set: Overrides = None,
) -> SplitResult:
    """Estimates every cell of a study with a ``[rare]`` section by its method (adaptive
    multilevel splitting, or subset simulation with ``rare.method = "subset"``), as
    ``rollcli sweep`` does: capsize probabilities of 1e-6 to 1e-9 and below, with
    intervals and the cost brute force would have.

    Args:
        config: the study (a path, a TOML string or a dict; see the module's doc).
        threads: worker threads (default: all cores). Results do not depend on it.
        progress: a callable ``f(done_runs, total_runs)`` called about every 0.1 s.
        set: ``key=value`` overrides, as ``rollcli sweep --set``.

    Returns:
        A :class:`SplitResult` whose tables hold the numbers of rollcli's CSV files.

    Raises:
        ConfigError: the study is invalid (the message names key, value, expectation).
        ValueError: the study has no ``[rare]`` section (count it with :func:`sweep`).
        KeyboardInterrupt: Ctrl-C; the runs stop after their current block.
    """
    source, label = _source(config)
    if progress is not None and not callable(progress):
        raise TypeError("progress must be None or a callable(done, total)")
    out = _rollpy.split(source, label, threads=_threads(threads), progress=progress, set=_overrides(set))
    return SplitResult(summary=out["summary"], runs=out["runs"], levels=out["levels"], paths=out["paths"])


@dataclass
class Simulation:
    """One replayed sample (:func:`simulate`).

    Attributes:
        cell, sample: which sample of the study.
        gains, grid: the grid point that ran: the gain set's name and each axis' value
            (the cell's, or what ``set`` made it).
        set: the ``key=value`` overrides of this what-if, in order (empty for a plain
            replay).
        params: its fully resolved parameters (nested dict, as ``rollcli simulate``).
        metrics: its metrics (dict; None for an undefined time), equal to its row of
            the samples table and to ``rollcli simulate``'s JSON.
        trajectory: every ``every``-th sample point as numpy arrays ``t``, ``alpha``,
            ``rate``, ``moment`` (the true wave moment), ``u_cmd``, ``u``, ``omega``,
            ``sign_a`` (float64) and ``saturated`` (bool); None with ``record=False``.
        lineage: a replayed path of splitting (``simulate(lineage=...)``): its lineage
            (``""`` for a root path); a sample of subset simulation: ``""``; None for a
            plain replay.
        inputs: a replayed sample of subset simulation: how many standard normal inputs
            drove its sea; otherwise None.
        max_coordinate: a replayed path of a ``[rare]`` study: the largest reaction
            coordinate over its counted points (the ``score`` of paths.csv; None when no
            point was counted); otherwise None.
    """

    cell: int
    sample: int
    gains: str
    grid: dict[str, float]
    set: list[str]
    params: dict[str, Any]
    metrics: dict[str, Any]
    trajectory: Optional[dict[str, np.ndarray]]
    lineage: Optional[str] = None
    inputs: Optional[int] = None
    max_coordinate: Optional[float] = None

    def trajectory_frame(self) -> "pandas.DataFrame":
        """The trajectory as a pandas DataFrame (needs pandas)."""
        if self.trajectory is None:
            raise ValueError("this replay ran with record=False: it has no trajectory")
        return _frame(self.trajectory)


def simulate(
    config: Config,
    *,
    cell: int = 0,
    sample: int = 0,
    record: bool = True,
    every: Optional[int] = None,
    set: Overrides = None,
    lineage: Optional[str] = None,
    inputs: Optional[Sequence[float]] = None,
) -> Simulation:
    """Replays sample ``sample`` of cell ``cell`` exactly, as ``rollcli simulate``.

    With ``set``, a what-if: the same grid point (gain set and axis values) and the
    sample's draws, with only what is set changed; overrides that would draw other
    samples (``samples``, ``seed``, ``design``, ``basin``) or make a grid or a
    distribution are refused with a :class:`ConfigError`.

    With ``lineage`` or ``inputs``, one path of a ``[rare]`` study from its row of the
    ``paths`` table (:func:`split`, or paths.csv), as ``rollcli simulate --lineage`` /
    ``--inputs``: a path of splitting is its root ``sample`` and its ``lineage``; a sample
    of subset simulation is its standard normal ``inputs`` (the column's numbers, or its
    text). The replay draws the same random numbers, so its metrics are the row's bits.

    Args:
        config: the study (a path, a TOML string or a dict).
        cell: cell index (row of the summary).
        sample: sample index within the cell.
        record: also record the trajectory.
        every: keep every n-th sample point (default: the study's output.record_every);
            the run's last point (its end, or the capsize crossing) is always kept.
        set: ``key=value`` overrides (see :data:`Overrides`).
        lineage: splitting: the path's lineage (the ``lineage`` column).
        inputs: subset simulation: the sample's inputs (the ``inputs`` column, as text
            or numbers).

    Raises:
        ConfigError: the study is invalid. ValueError: cell, sample or every out of range;
        a lineage or inputs that are not the study's (no ``[rare]``, the other method, a
        wrong count, a lineage that does not parse).
    """
    source, label = _source(config)
    for name, v in (("cell", cell), ("sample", sample)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"{name} must be an int, not {type(v).__name__}")
        if v < 0:
            raise ValueError(f"{name} = {v} is out of range: expected a non-negative index")
    if every is not None:
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)):
            raise TypeError(f"every must be an int or None, not {type(every).__name__}")
        if every < 1:
            raise ValueError(f"every = {every}: expected at least 1")
        every = int(every)
    if lineage is not None and not isinstance(lineage, str):
        raise TypeError(f"lineage must be a str or None, not {type(lineage).__name__}")
    z: Optional[list[float]] = None
    if inputs is not None:
        if isinstance(inputs, str):
            try:
                z = [float(w) for w in inputs.split()]
            except ValueError as e:
                raise ValueError(f"inputs: {e}") from None
        else:
            z = [float(x) for x in np.asarray(inputs, dtype=np.float64).ravel()]
    out = _rollpy.simulate(
        source, label, cell=int(cell), sample=int(sample), record=bool(record), every=every,
        set=_overrides(set), lineage=lineage, inputs=z,
    )
    report = json.loads(out["report"])
    return Simulation(
        cell=report["cell"],
        sample=report["sample"],
        gains=report["gains"],
        grid=report["grid"],
        set=report["set"],
        params=report["params"],
        metrics=report["metrics"],
        trajectory=out["trajectory"],
        lineage=report.get("lineage"),
        inputs=report.get("inputs"),
        max_coordinate=report.get("max_coordinate"),
    )


def validate(config: Config, *, set: Overrides = None, samples: bool = True) -> dict[str, Any]:
    """Checks a study without running it, as ``rollcli validate`` (``set``: its
    ``--set`` overrides). ``samples`` is :func:`sweep`'s: the resolved study and its
    hash are those of ``sweep(config, set=set, samples=samples)``.

    Returns:
        A dict with ``cells``, ``gain_sets``, ``axes`` (key and values of each grid
        axis), ``samples_per_cell``, ``design``, ``sampled`` (the drawn parameters),
        ``total_samples``, ``steps_per_sample``, ``sample_steps``, ``memory_bytes`` and
        ``samples_in_flight`` (what a sweep holds at once, without its samples table),
        ``config_hash`` and ``config`` (the fully resolved study).

    Raises:
        ConfigError: the study is invalid.
    """
    source, label = _source(config)
    report: dict[str, Any] = json.loads(_rollpy.validate(source, label, set=_overrides(set), samples=bool(samples)))
    return report


#: The per-sample inputs of :func:`run_batch` and the study key each one is.
BATCH_KEYS: dict[str, str] = dict(_rollpy.BATCH_INPUTS)

def _as_input(name: str, value: Any) -> np.ndarray:
    if isinstance(value, np.ma.MaskedArray):
        raise TypeError(
            f"{name} is a masked array: run_batch would simulate the masked values too; "
            f"pass {name}.compressed() (and the same for the other arrays) to drop them, "
            f"or {name}.filled(x) to replace them"
        )
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be a real number or an array of real numbers, not an array of dtype {a.dtype}"
        )
    if a.ndim > 1:
        raise ValueError(f"{name} must be a number or a 1-D array, not an array of shape {a.shape}")
    return a


def run_batch(
    *,
    dt: float,
    duration: float,
    beta: Any,
    amplitude: Any,
    omega: Any,
    k1: Any,
    k2: Any,
    mass: Any,
    arm: Any,
    eccentricity: Any,
    omega_max: Any,
    phase: Any = 0.0,
    ramp_time: Any = 0.0,
    estimate_amplitude: Any = None,
    estimate_omega: Any = None,
    estimate_phase: Any = None,
    torque_scale: Any = 1.0,
    alpha0: Any = 0.0,
    rate0: Any = 0.0,
    settling_band: Optional[float] = None,
    settling_relative: Optional[float] = None,
    settling_dwell: float = 0.0,
    capsize_threshold: float = 1.0,
    control_period: Optional[float] = None,
    allow_unstable: bool = False,
    threads: Optional[int] = None,
) -> dict[str, np.ndarray]:
    """Simulates samples whose parameters you give as arrays, on all cores.

    Each per-sample parameter is a number or a 1-D array; they are broadcast against
    each other (numpy rules) to n samples. The names are those of the study file:
    ``beta`` (plant.beta), ``amplitude``, ``omega``, ``phase``, ``ramp_time`` (wave.*),
    ``estimate_amplitude``, ``estimate_omega``, ``estimate_phase`` (the controller's
    estimate; default: the true wave, exact knowledge), ``k1``, ``k2`` (gains),
    ``mass``, ``arm``, ``eccentricity``, ``omega_max``, ``torque_scale`` (actuator.*),
    ``alpha0``, ``rate0`` (initial.alpha, initial.rate). :data:`BATCH_KEYS` maps each
    to its study key.

    The simulation settings are those of ``[sim]``: ``dt``, ``duration``,
    ``settling_band`` (default 0.01) or ``settling_relative``, ``settling_dwell``,
    ``capsize_threshold``, ``control_period`` (None: continuous control).

    This is the paper's model (regular wave, law (15), ideal actuator). The options
    beyond it (irregular seas, other laws, noise and delay, the real actuator, the
    stabilizer-off run, safe basins) need a study: use :func:`sweep` or
    :func:`simulate`.

    Every sample is checked first; gains that violate (17) are refused unless
    ``allow_unstable``. The engine and the metrics are the sweep's: the same parameters
    give the same bits as in :func:`sweep`'s samples table.

    Returns:
        The metric columns of the samples table, name -> array of n: ``capsized``,
        ``capsize_time`` (NaN if not capsized), ``diverged``, ``settled``,
        ``settling_time`` (NaN if not settled), ``peak_abs_alpha``, ``rms_alpha``,
        ``saturated_fraction``, ``saturation_episodes`` (int64), ``peak_omega``,
        ``control_effort``, ``run_time``, ``final_alpha``, ``final_rate``.

    Raises:
        TypeError: a parameter that is not real numbers, or a masked array.
        ValueError: shapes that do not broadcast or are not 1-D.
        ConfigError: a sample or setting outside the model's domain; the message names
            the sample index (attribute ``index``), the key and the expectation.
    """
    given = dict(
        beta=beta, amplitude=amplitude, omega=omega, phase=phase, ramp_time=ramp_time,
        estimate_amplitude=estimate_amplitude, estimate_omega=estimate_omega,
        estimate_phase=estimate_phase, k1=k1, k2=k2, mass=mass, arm=arm,
        eccentricity=eccentricity, omega_max=omega_max, torque_scale=torque_scale,
        alpha0=alpha0, rate0=rate0,
    )
    for est, wave in (("estimate_amplitude", "amplitude"), ("estimate_omega", "omega"), ("estimate_phase", "phase")):
        if given[est] is None:
            given[est] = given[wave]
    arrays = {name: _as_input(name, given[name]) for name in BATCH_KEYS}
    try:
        (n,) = np.broadcast_shapes(*(a.shape for a in arrays.values()), (1,))
    except ValueError:
        shapes = ", ".join(f"{k}: {a.shape}" for k, a in arrays.items() if a.ndim == 1 and a.shape[0] != 1)
        raise ValueError(f"the parameter arrays do not broadcast to one length ({shapes})") from None
    inputs = [np.ascontiguousarray(a, dtype=np.float64).reshape(-1) for a in arrays.values()]
    settings: dict[str, Any] = {}
    for name, v in (("dt", dt), ("duration", duration), ("settling_dwell", settling_dwell),
                    ("capsize_threshold", capsize_threshold), ("settling_band", settling_band),
                    ("settling_relative", settling_relative), ("control_period", control_period)):
        if v is None:
            settings[name] = None
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name} must be a number, not {type(v).__name__}")
        settings[name] = float(v)
    out: dict[str, np.ndarray] = _rollpy.run_batch(
        inputs, int(n), allow_unstable=bool(allow_unstable), threads=_threads(threads), **settings
    )
    return out


@dataclass
class DecayFit:
    """A roll-decay record's damping, fitted by :func:`fit_roll_decay`.

    The model is φ'' + β φ' + β2 |φ'| φ' + β3 φ'³ + c φ = 0 in the record's own units
    (plant units for a rollpy trajectory: then c is 1 and β, β2, β3 are ``plant.beta``,
    ``plant.beta2``, ``plant.beta3``; in radians and seconds, β = B1/(I44 + A44) and so
    on, and c = ω0²).

    Attributes:
        beta: linear damping β.
        beta2: quadratic damping β2.
        beta3: cubic damping β3 (0 and not fitted unless ``cubic=True``).
        stiffness: c, the linear restoring per unit inertia (ω0²).
        stderr: the standard error of each fitted coefficient (keys ``beta``, ``beta2``,
            ``beta3`` if fitted, ``stiffness``): √(s² (XᵀX)⁻¹) with s² the residual
            variance, as for independent residuals.
        covariance: the covariance of the fitted coefficients in that order, s² (XᵀX)⁻¹.
        sensitivity: √((XᵀX)⁻¹) on the diagonal, per coefficient: a residual vector e
            moves coefficient k by at most sensitivity[k] · ‖e‖ (Cauchy–Schwarz), so an
            error bound on the record's derivatives bounds the coefficients.
        residual_rms: RMS of φ'' + model over the points fitted.
        points: how many points were fitted (the record's, less two at each end).
    """

    beta: float
    beta2: float
    beta3: float
    stiffness: float
    stderr: dict[str, float]
    covariance: np.ndarray
    sensitivity: dict[str, float]
    residual_rms: float
    points: int


def fit_roll_decay(t: Any, phi: Any, *, cubic: bool = False) -> DecayFit:
    """Fits linear, quadratic (and with ``cubic`` cubic) damping to a roll-decay record.

    The record φ(t), free decay from a heel, sampled at uniform times ``t``, is
    differentiated by the five-point central stencils (errors s⁴ φ⁽⁵⁾/30 and
    s⁴ φ⁽⁶⁾/90 for a spacing s), and φ'' + β φ' + β2 |φ'| φ' + β3 φ'³ + c φ = 0 is
    fitted by linear least squares in (β, β2, [β3,] c) over the interior points. Sample
    the record finely (s ω0 ≤ 0.1 makes the stencils' relative error below 4e-6); a
    measured record should be low-pass filtered first, since the stencils amplify noise
    by about 5/s² on φ''.

    Args:
        t: times, 1-D, uniformly spaced and increasing.
        phi: roll angles at those times, 1-D, finite.
        cubic: also fit β3.

    Raises:
        ValueError: the arrays are not 1-D of one length, have fewer than 12 points,
            are not finite, or the times are not uniform and increasing; or the record
            does not determine the coefficients (e.g. a record at rest).
    """
    tt = np.asarray(t, dtype=np.float64)
    pp = np.asarray(phi, dtype=np.float64)
    if tt.ndim != 1 or pp.ndim != 1 or tt.shape != pp.shape:
        raise ValueError(f"t and phi must be 1-D of one length, not {tt.shape} and {pp.shape}")
    if tt.size < 12:
        raise ValueError(f"t has {tt.size} points: expected at least 12 (the stencils use 5)")
    for name, a in (("t", tt), ("phi", pp)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] = {a[bad[0]]}: expected a finite number")
    steps = np.diff(tt)
    s = (tt[-1] - tt[0]) / (tt.size - 1)
    if not s > 0.0 or np.max(np.abs(steps - s)) > 1e-9 * max(s, abs(tt[-1])):
        i = int(np.argmax(np.abs(steps - s)))
        raise ValueError(
            f"t[{i + 1}] - t[{i}] = {steps[i]}: expected uniformly spaced, increasing times "
            f"(spacing {s})"
        )
    d1 = (-pp[4:] + 8.0 * pp[3:-1] - 8.0 * pp[1:-3] + pp[:-4]) / (12.0 * s)
    d2 = (-pp[4:] + 16.0 * pp[3:-1] - 30.0 * pp[2:-2] + 16.0 * pp[1:-3] - pp[:-4]) / (12.0 * s * s)
    names = ["beta", "beta2"] + (["beta3"] if cubic else []) + ["stiffness"]
    columns = [d1, np.abs(d1) * d1] + ([d1**3] if cubic else []) + [pp[2:-2]]
    x = np.column_stack(columns)
    y = -d2
    n, k = x.shape
    gram = x.T @ x
    if np.linalg.matrix_rank(x) < k:
        raise ValueError("the record does not determine the damping (is it a decay from a heel?)")
    inv = np.linalg.inv(gram)
    coef = inv @ (x.T @ y)
    r = y - x @ coef
    s2 = float(r @ r) / (n - k)
    cov = inv * s2
    values = dict(zip(names, (float(c) for c in coef)))
    return DecayFit(
        beta=values["beta"],
        beta2=values["beta2"],
        beta3=values.get("beta3", 0.0),
        stiffness=values["stiffness"],
        stderr={m: float(math.sqrt(cov[i, i])) for i, m in enumerate(names)},
        covariance=cov,
        sensitivity={m: float(math.sqrt(inv[i, i])) for i, m in enumerate(names)},
        residual_rms=float(math.sqrt(float(r @ r) / n)),
        points=int(n),
    )
