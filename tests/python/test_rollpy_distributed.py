"""rollpy.distributed.sweep on a LocalCluster of 2 worker processes equals rollpy.sweep
bit for bit, for several shard counts, and also when a worker is killed mid-run."""

from __future__ import annotations

import os
import signal
import threading
import time
from typing import Any, Iterator

import numpy as np
import pytest
import rollpy
import rollpy.distributed
from test_rollpy import STUDY_DICT, assert_tables_equal

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def assert_same_result(a: rollpy.SweepResult, b: rollpy.SweepResult) -> None:
    assert_tables_equal(a.summary, b.summary)
    assert (a.samples is None) == (b.samples is None)
    if a.samples is not None and b.samples is not None:
        assert_tables_equal(a.samples, b.samples)
    for key in ["config_hash", "config", "cells", "cell_range", "capsized", "diverged", "sample_steps"]:
        assert a.run[key] == b.run[key], key


def test_shard_ranges_cover_the_cells_in_order() -> None:
    assert rollpy.distributed.shard_ranges(10, 3) == [(0, 3), (3, 6), (6, 10)]
    assert rollpy.distributed.shard_ranges(2, 5) == [(0, 1), (1, 2)]
    with pytest.raises(ValueError):
        rollpy.distributed.shard_ranges(2, 0)


@pytest.mark.parametrize("shards", [None, 1, 5, 12])
def test_a_cluster_gives_the_local_result(client: Any, shards: Any) -> None:
    local = rollpy.sweep(STUDY_DICT)
    remote = rollpy.distributed.sweep(STUDY_DICT, client, shards=shards)
    assert_same_result(remote, local)
    assert remote.run["workers"] == 2 and remote.run["shards"] == (8 if shards is None else shards)


def test_samples_false_and_a_toml_file(client: Any, tmp_path: Any) -> None:
    from test_rollpy import STUDY

    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    local = rollpy.sweep(path, samples=False)
    remote = rollpy.distributed.sweep(path, client, shards=3, samples=False)
    assert remote.samples is None and remote.run["config_path"] == str(path)
    assert_same_result(remote, local)


def test_a_killed_worker_costs_only_its_shard(client: Any) -> None:
    study = dict(STUDY_DICT, samples=4000)  # about 1.5 s of work on 2 workers
    local = rollpy.sweep(study)
    pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]
    killed = threading.Event()

    def kill_soon() -> None:
        time.sleep(0.5)
        os.kill(victim, signal.SIGKILL)
        killed.set()

    t = threading.Thread(target=kill_soon)
    t.start()
    remote = rollpy.distributed.sweep(study, client, shards=12)
    t.join()
    assert killed.is_set()
    assert remote.run["wall_seconds"] > 0.5, "the run ended before the worker was killed"
    assert_same_result(remote, local)
    # The nanny restarts the worker (for the next tests too).
    client.wait_for_workers(2, timeout=30)
    assert victim not in client.run(os.getpid).values()
