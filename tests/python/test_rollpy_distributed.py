"""rollpy.distributed.sweep on a LocalCluster of 2 worker processes equals rollpy.sweep
bit for bit, for several shard counts, and also when a worker is killed mid-run."""

from __future__ import annotations

import os
import signal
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


def test_a_killed_worker_costs_only_its_shard(client: Any, tmp_path: Any) -> None:
    # Defined here, so that Dask pickles the class by value for the worker processes
    # (this test module is not importable there).
    class KillAtFirstShard(distributed.WorkerPlugin):
        """Kills its worker, if it is the victim, the moment it starts executing a shard.

        The kill is an event of the run itself (the transition of a shard to "executing" on
        the victim), not a time: the victim dies with exactly one shard in flight and none
        finished. Before dying it writes that shard's key to `note`. A restarted worker has
        another pid and is left alone.
        """

        def __init__(self, victim: int, note: str) -> None:
            self.victim = victim
            self.note = note

        def transition(self, key: Any, start: str, finish: str, **kwargs: Any) -> None:
            if finish == "executing" and os.getpid() == self.victim and "_run_shard" in str(key):
                with open(self.note, "w") as f:
                    f.write(str(key))
                os.kill(os.getpid(), signal.SIGKILL)

    study = dict(STUDY_DICT, samples=400)
    local = rollpy.sweep(study)
    pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]
    note = tmp_path / "killed-shard"
    client.register_plugin(KillAtFirstShard(victim, str(note)), name="kill-at-first-shard")
    try:
        with distributed.get_task_stream(client) as stream:
            remote = rollpy.distributed.sweep(study, client, shards=12)
    finally:
        client.unregister_worker_plugin("kill-at-first-shard")
    assert_same_result(remote, local)
    assert note.exists(), "the victim never started a shard"
    killed = note.read_text()
    # Every shard ran to completion exactly once: the lost worker cost only the shard it
    # was running, which another worker then ran.
    done = [t for t in stream.data if "_run_shard" in str(t["key"]) and t.get("status", "OK") == "OK"]
    keys = [str(t["key"]) for t in done]
    assert len(keys) == 12 and len(set(keys)) == 12, keys
    assert killed in keys
    # The nanny restarts the worker (for the next tests too).
    client.wait_for_workers(2, timeout=30)
    assert victim not in client.run(os.getpid).values()
