"""Executors give the same results in the same order, report failures, obey time-outs,
and survive a Dask worker killed mid-run."""

from __future__ import annotations

import os
import signal
import time

import pytest

from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.parallel import ChunkFailed, ExecutorSpec, chunk_ranges, map_chunks, parse_executor


def _square_sum(rng: tuple[int, int]) -> int:
    return sum(i * i for i in range(*rng))


def _slow_square_sum(rng: tuple[int, int]) -> int:
    time.sleep(0.3)
    return _square_sum(rng)


def _boom(rng: tuple[int, int]) -> int:
    if rng[0] > 0:
        raise ValueError("bad chunk")
    return 0


def _sleepy(rng: tuple[int, int]) -> int:
    time.sleep(5)
    return 0


def test_chunk_ranges_cover_exactly() -> None:
    for n in (0, 1, 7, 100, 10_001):
        for k in (1, 3, 8, None):
            chunks = chunk_ranges(n, k, min_chunk=10)
            covered = [i for a, b in chunks for i in range(a, b)]
            assert covered == list(range(n))


def test_parse_executor() -> None:
    assert parse_executor("local").kind == "local"
    assert parse_executor("dask").address is None
    assert parse_executor("dask://127.0.0.1:8786").address == "tcp://127.0.0.1:8786"
    with pytest.raises(McsynthError):
        parse_executor("spark")


@pytest.mark.parametrize("spec", [ExecutorSpec("inprocess"), ExecutorSpec("local", workers=2),
                                  ExecutorSpec("dask", workers=2)], ids=str)
def test_same_results_in_order(spec: ExecutorSpec) -> None:
    chunks = chunk_ranges(50_000, 6, min_chunk=1)
    expected = [_square_sum(c) for c in chunks]
    assert map_chunks(_square_sum, chunks, spec) == expected


@pytest.mark.parametrize("spec", [ExecutorSpec("local", workers=2), ExecutorSpec("dask", workers=2)],
                         ids=str)
def test_chunk_failure_is_reported(spec: ExecutorSpec) -> None:
    with pytest.raises(ChunkFailed, match="bad chunk"):
        map_chunks(_boom, chunk_ranges(10, 3, min_chunk=1), spec)


@pytest.mark.parametrize("spec", [ExecutorSpec("local", workers=2), ExecutorSpec("dask", workers=2)],
                         ids=str)
def test_timeout_cancels(spec: ExecutorSpec) -> None:
    t0 = time.monotonic()
    with pytest.raises(TimeoutExpired):
        map_chunks(_sleepy, chunk_ranges(4, 4, min_chunk=1), spec, timeout=1.0)
    assert time.monotonic() - t0 < 15


def test_dask_worker_killed_mid_run_does_not_change_result() -> None:
    distributed = pytest.importorskip("distributed")
    chunks = chunk_ranges(40_000, 12, min_chunk=1)
    expected = [_square_sum(c) for c in chunks]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster, \
            distributed.Client(cluster) as client:
        pids = sorted(client.run(os.getpid).values())
        killed: list[int] = []

        def kill_one_worker(done: int, total: int | None, what: str) -> None:
            if done == 1 and not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        spec = parse_executor(cluster.scheduler_address.replace("tcp://", "dask://"))
        got = map_chunks(_slow_square_sum, chunks, spec, progress=kill_one_worker, timeout=120)
    assert killed == [pids[0]]
    assert got == expected
