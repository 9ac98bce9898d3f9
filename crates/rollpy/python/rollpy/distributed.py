"""rollpy.distributed: a sweep on a Dask cluster, with exactly the local result.

:func:`sweep` splits a study's cells into contiguous shards, runs each shard with
``rollpy.sweep(config, cells=(start, stop))`` as one Dask task, and concatenates the
shards in cell order. Every sample's draws depend only on (seed, cell, sample) and every
statistic only on its cell's samples, so the merged tables equal ``rollpy.sweep(config)``
bit for bit, whatever the number of workers or shards. A worker lost mid-run costs only
its shards: Dask runs them again elsewhere, with the same result.

Needs Dask's distributed scheduler: ``pip install "rollpy[dask]"``. On a real cluster,
start a scheduler and workers (each with rollpy installed)::

    dask scheduler                        # prints tcp://HOST:8786
    dask worker tcp://HOST:8786 --nthreads 1 --nworkers 16   # on every machine

or use dask-jobqueue (``SLURMCluster``, ``PBSCluster``) on a batch system, then::

    from dask.distributed import Client
    import rollpy.distributed
    result = rollpy.distributed.sweep("study.toml", Client("tcp://HOST:8786"))
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from . import SweepResult, _source, _threads
from . import sweep as _local_sweep
from . import validate as _validate

if TYPE_CHECKING:  # pragma: no cover
    from distributed import Client

__all__ = ["sweep", "shard_ranges"]


def shard_ranges(cells: int, shards: int) -> list[tuple[int, int]]:
    """Splits cells 0..cells into ``shards`` contiguous ranges of nearly equal size
    (at most ``cells`` ranges, none empty), in cell order."""
    if isinstance(shards, bool) or not isinstance(shards, (int, np.integer)):
        raise TypeError(f"shards must be an int or None, not {type(shards).__name__}")
    if shards < 1:
        raise ValueError(f"shards = {shards}: expected at least 1")
    shards = min(int(shards), cells)
    bounds = [cells * i // shards for i in range(shards + 1)]
    return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]


def _run_shard(source: Any, label: Optional[str], cells: tuple[int, int], threads: Optional[int],
               samples: bool) -> SweepResult:
    """One Dask task: the cells of one shard, on the worker's threads."""
    if threads is None:
        try:
            from distributed import get_worker

            threads = int(get_worker().state.nthreads)
        except (ImportError, ValueError, AttributeError):  # pragma: no cover
            threads = None
    result = _local_sweep(source, cells=cells, threads=threads, samples=samples)
    result.run["config_path"] = label
    return result


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}


def sweep(
    config: Any,
    client: "Client",
    *,
    shards: Optional[int] = None,
    threads: Optional[int] = None,
    samples: bool = True,
    retries: int = 2,
) -> SweepResult:
    """Runs a study on a Dask cluster; the result equals :func:`rollpy.sweep`'s.

    Args:
        config: the study (a path, a TOML string or a dict). A file is read here, so the
            workers need not see it.
        client: a ``dask.distributed.Client`` of the cluster.
        shards: number of tasks (default: 4 per worker thread, at most one per cell).
        threads: threads per task (default: the worker's thread count).
        samples: also return the samples table.
        retries: times Dask reruns a task that raised (a lost worker is handled by
            Dask's scheduler on its own, up to its ``allowed-failures``).

    Returns:
        A :class:`rollpy.SweepResult`. ``run`` holds the study's metadata as the local
        sweep does, with ``wall_seconds`` and ``sample_steps_per_second`` of the whole
        distributed run, ``shards``, ``workers`` and ``threads`` (over all workers).

    Raises:
        ConfigError: the study is invalid (checked here, before anything is submitted).
        ImportError: dask.distributed is not installed.
    """
    try:
        import distributed  # noqa: F401
    except ImportError as e:  # pragma: no cover - exercised only without Dask
        raise ImportError(
            "rollpy.distributed needs Dask's distributed scheduler: pip install \"rollpy[dask]\""
        ) from e
    source, label = _source(config)
    info = _validate(source)
    n_cells = int(info["cells"])
    threads = _threads(threads)
    nthreads: dict[str, int] = client.nthreads()
    total_threads = sum(nthreads.values()) or 1
    ranges = shard_ranges(n_cells, 4 * total_threads if shards is None else shards)
    started = time.monotonic()
    futures = [
        client.submit(_run_shard, source, label, r, threads, bool(samples), retries=retries, pure=False)
        for r in ranges
    ]
    parts: list[SweepResult] = client.gather(futures)
    wall = time.monotonic() - started
    summary = _concat([p.summary for p in parts])
    sample_table = None
    if samples:
        sample_table = _concat([p.samples for p in parts if p.samples is not None])
    run = dict(parts[0].run)
    total = float(sum(p.run["sample_steps"] for p in parts))
    isas = sorted({p.run["isa"] for p in parts})
    run.update(
        config_path=label,
        cell_range=[0, n_cells],
        capsized=sum(p.run["capsized"] for p in parts),
        diverged=sum(p.run["diverged"] for p in parts),
        sample_steps=total,
        wall_seconds=wall,
        sample_steps_per_second=total / max(wall, 1e-9),
        threads=total_threads,
        isa=isas[0] if len(isas) == 1 else ",".join(isas),
        shards=len(ranges),
        workers=len(nthreads),
    )
    return SweepResult(summary=summary, samples=sample_table, run=run)
