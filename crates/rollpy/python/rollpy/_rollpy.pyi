"""Type stub of the extension module `rollpy._rollpy` (Rust, pyo3). Use the `rollpy`
package: it wraps these functions with argument handling and result classes."""

from typing import Any, Optional

import numpy as np

__all__ = ["__version__", "ConfigError", "BATCH_INPUTS", "ISA", "validate", "sweep", "simulate", "run_batch", "split"]

__version__: str
#: (argument name, study key) of each per-sample input of run_batch, in order.
BATCH_INPUTS: list[tuple[str, str]]
#: The widest instruction set of this CPU, used by the engine.
ISA: str

class ConfigError(ValueError):
    """A study or parameter that cannot be used; `key`, `value` and `expected` name it."""

    key: Optional[str]
    value: Any
    expected: Optional[str]

def validate(config: Any, label: Optional[str] = None, *, set: list[str] = ..., samples: bool = True) -> str:
    """JSON report of a study's size (cells, samples, steps, memory)."""

def sweep(
    config: Any,
    label: Optional[str] = None,
    *,
    cells: Optional[tuple[int, int]] = None,
    threads: Optional[int] = None,
    samples: bool = True,
    progress: Optional[Any] = None,
    set: list[str] = ...,
) -> dict[str, Any]:
    """Runs cells of a study: {"summary": columns, "samples": columns | None, "run": JSON}."""

def split(
    config: Any,
    label: Optional[str] = None,
    *,
    threads: Optional[int] = None,
    progress: Optional[Any] = None,
    set: list[str] = ...,
) -> dict[str, Any]:
    """Splitting on a [rare] study: {"summary", "runs", "levels", "paths"}: columns."""

def simulate(
    config: Any,
    label: Optional[str] = None,
    *,
    cell: int = 0,
    sample: int = 0,
    record: bool = True,
    every: Optional[int] = None,
    set: list[str] = ...,
    lineage: Optional[str] = None,
    inputs: Optional[list[float]] = None,
) -> dict[str, Any]:
    """Replays one sample, or one path of a [rare] study: {"report": JSON, "trajectory": columns | None}."""

def run_batch(
    inputs: list[np.ndarray],
    n: int,
    *,
    dt: float,
    duration: float,
    settling_band: Optional[float] = None,
    settling_relative: Optional[float] = None,
    settling_dwell: float = 0.0,
    capsize_threshold: float = 1.0,
    control_period: Optional[float] = None,
    allow_unstable: bool = False,
    threads: Optional[int] = None,
) -> dict[str, np.ndarray]:
    """Simulates n samples of 17 parameter arrays (length 1 or n each)."""
