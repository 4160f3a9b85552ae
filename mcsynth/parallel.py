"""Executors for chunked, embarrassingly parallel work: in-process, a local
process pool, or Dask (``dask.distributed``).

Validation over every admissible initial condition, and benchmark sweeps,
are cut into chunks (:func:`chunk_ranges`) and mapped with
:func:`map_chunks`.  Results come back *in chunk order* whatever the
executor and the number of workers, so verdicts and the first
counterexample are deterministic.  Dask's own machinery does the
scheduling and the fault handling: a task whose worker dies is re-run
(``retries`` and the scheduler's ``allowed-failures``); an exception raised
by mcsynth's code inside a chunk is reported, never swallowed.  A time-out
or Ctrl-C cancels outstanding futures and stops a cluster mcsynth started.
"""

from __future__ import annotations

import contextlib
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterator, Literal, Sequence, TypeVar

from mcsynth.errors import McsynthError, TimeoutExpired

__all__ = ["ExecutorSpec", "parse_executor", "map_chunks", "chunk_ranges", "ChunkFailed",
           "open_executor", "NO_SHARED"]

T = TypeVar("T")
R = TypeVar("R")

# progress(done_chunks, total_chunks, what)
ChunkProgress = Callable[[int, "int | None", str], None]
# on_result(chunk_index, result): called in the driver as each chunk's result arrives
OnResult = Callable[[int, Any], None]


class _NoShared:
    def __repr__(self) -> str:
        return "NO_SHARED"


NO_SHARED: Any = _NoShared()
"""Default of ``shared=``: call ``fn(item)`` rather than ``fn(shared, item)``."""


class ChunkFailed(McsynthError):
    """A chunk raised inside mcsynth's code on some worker."""


@dataclass(frozen=True)
class ExecutorSpec:
    """Where chunks run: ``inprocess``, ``local`` (process pool) or ``dask``.

    For ``dask``, ``address`` is ``None`` to start (and later stop) a
    ``LocalCluster``, or the address of an existing scheduler.
    """

    kind: Literal["inprocess", "local", "dask"]
    address: str | None = None
    workers: int | None = None

    def __str__(self) -> str:
        if self.kind == "dask" and self.address:
            # parse_executor's inverse: addresses are stored as tcp://HOST:PORT
            host = self.address[len("tcp://"):] if self.address.startswith("tcp://") else self.address
            return f"dask://{host}"
        return self.kind


def parse_executor(text: str, workers: int | None = None) -> ExecutorSpec:
    """``local`` | ``inprocess`` | ``dask`` | ``dask://HOST:PORT`` | ``tcp://HOST:PORT``."""
    t = text.strip()
    if t in ("local", "inprocess"):
        return ExecutorSpec(t, None, workers)  # type: ignore[arg-type]
    if t == "dask":
        return ExecutorSpec("dask", None, workers)
    for prefix in ("dask://", "tcp://"):
        if t.startswith(prefix) and len(t) > len(prefix):
            return ExecutorSpec("dask", "tcp://" + t[len(prefix):], workers)
    raise McsynthError(
        f'unknown executor "{text}", expected local, inprocess, dask or dask://HOST:PORT')


def chunk_ranges(n: int, n_chunks: int | None = None, min_chunk: int = 4096) -> list[tuple[int, int]]:
    """Split ``range(n)`` into contiguous ``(start, stop)`` chunks.

    Chunks hold at least ``min_chunk`` items (scheduling overhead stays
    small against the work) unless ``n`` itself is smaller.
    """
    if n <= 0:
        return []
    if n_chunks is None:
        n_chunks = max(1, min(4 * (os.cpu_count() or 1), n // max(min_chunk, 1)))
    n_chunks = max(1, min(n_chunks, n))
    size, extra = divmod(n, n_chunks)
    out, start = [], 0
    for i in range(n_chunks):
        stop = start + size + (1 if i < extra else 0)
        out.append((start, stop))
        start = stop
    return out


def _remaining(deadline: float | None) -> float | None:
    if deadline is None:
        return None
    left = deadline - time.monotonic()
    if left <= 0:
        raise TimeoutExpired("time-out while running chunks")
    return left


def map_chunks(fn: Callable[..., R], items: Sequence[Any], executor: ExecutorSpec,
               *, timeout: float | None = None, progress: ChunkProgress | None = None,
               retries: int = 2, shared: Any = NO_SHARED,
               on_result: OnResult | None = None) -> list[R]:
    """``[fn(x) for x in items]`` on ``executor``, results in input order.

    ``fn`` must be a module-level (picklable) function for ``local`` and
    ``dask``.  With ``shared`` the calls are ``fn(shared, x)`` and
    ``shared`` travels once per worker, not once per chunk: the pool's
    worker initializer for ``local``, ``client.scatter(broadcast=True)``
    for ``dask``.  ``on_result(i, r)`` runs in the caller's process as
    chunk ``i``'s result arrives (in completion order).  Raises
    :class:`TimeoutExpired` when ``timeout`` seconds run out and
    :class:`ChunkFailed` when a chunk raises.
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    total = len(items)
    if progress:
        progress(0, total, "chunks")
    if executor.kind == "inprocess" or total == 0:
        out: list[R] = []
        for i, x in enumerate(items):
            _remaining(deadline)
            r = fn(x) if shared is NO_SHARED else fn(shared, x)
            out.append(r)
            if on_result:
                on_result(i, r)
            if progress:
                progress(i + 1, total, "chunks")
        return out
    if executor.kind == "local":
        return _map_local(fn, items, executor, deadline, progress, shared, on_result)
    return _map_dask(fn, items, executor, deadline, progress, retries, shared, on_result)


_SHARED: Any = NO_SHARED


def _set_shared(value: Any) -> None:
    global _SHARED
    _SHARED = value


def _call_shared(fn: Callable[[Any, T], R], x: T) -> R:
    return fn(_SHARED, x)


def _map_local(fn: Callable[..., R], items: Sequence[Any], executor: ExecutorSpec,
               deadline: float | None, progress: ChunkProgress | None,
               shared: Any = NO_SHARED, on_result: OnResult | None = None) -> list[R]:
    workers = executor.workers or os.cpu_count() or 1
    results: list[Any] = [None] * len(items)
    if shared is NO_SHARED:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(items)))
    else:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(items)),
                                   initializer=_set_shared, initargs=(shared,))
    finished = False
    try:
        index: dict[Future[R], int] = {
            (pool.submit(fn, x) if shared is NO_SHARED else pool.submit(_call_shared, fn, x)): i
            for i, x in enumerate(items)}
        pending = set(index)
        done_count = 0
        while pending:
            done, pending = wait(pending, timeout=_remaining(deadline), return_when=FIRST_COMPLETED)
            if not done:
                raise TimeoutExpired("time-out while running chunks")
            for fut in done:
                i = index[fut]
                exc = fut.exception()
                if exc is not None:
                    raise ChunkFailed(f"chunk {i} failed: {type(exc).__name__}: {exc}")
                results[i] = fut.result()
                done_count += 1
                if on_result:
                    on_result(i, results[i])
                if progress:
                    progress(done_count, len(items), "chunks")
        finished = True
    finally:
        if not finished:
            # a time-out, a failed chunk or Ctrl-C: do not wait for running chunks;
            # the pool offers no public way to stop its workers, so stop them here
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)
    return results


def _local_cluster(workers: int | None) -> Any:
    """A LocalCluster of one-thread worker processes on loopback, without a dashboard."""
    import dask
    from distributed import LocalCluster

    # Dask's default MALLOC_TRIM_THRESHOLD_ for its workers turns off glibc's adaptive
    # mmap threshold, so every large numpy temporary of the simulator is mmap'ed and
    # page-faulted afresh: validation then needs twice the CPU time (measured in
    # results/dask.md).  Workers keep glibc's defaults instead.
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                            processes=True, host="127.0.0.1", dashboard_address=None,
                            silence_logs=40)


def _map_dask(fn: Callable[..., R], items: Sequence[Any], executor: ExecutorSpec,
              deadline: float | None, progress: ChunkProgress | None, retries: int,
              shared: Any = NO_SHARED, on_result: OnResult | None = None) -> list[R]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise McsynthError(
            "the dask executor needs dask.distributed: pip install 'dask[distributed]'") from None
    cluster = None
    client = None
    futures: list[Any] = []
    try:
        if executor.address is None:
            cluster = _local_cluster(executor.workers)
            client = Client(cluster)
        else:
            try:
                client = Client(executor.address, timeout=10)
            except OSError as e:
                raise McsynthError(f"cannot reach the Dask scheduler at {executor.address}: {e}") from None
        if shared is NO_SHARED:
            futures = client.map(fn, list(items), retries=retries, pure=False)
        else:
            # one copy per worker: a chunk's task then carries only its range
            held = client.scatter(shared, broadcast=True, hash=False)
            futures = client.map(fn, [held] * len(items), list(items), retries=retries, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[Any] = [None] * len(items)
        done_count = 0
        # results come with the completions, fetched on the client's own event loop:
        # a later fut.result() from this thread can meet an asyncio.Event bound to another
        # loop when several clients live in one process (seen with a worker killed mid-run)
        for fut, res in as_completed(futures, timeout=_remaining(deadline), with_results=True,
                                     raise_errors=False):
            i = index[fut.key]
            if fut.status == "error" or fut.cancelled():
                exc = res[1] if isinstance(res, tuple) and len(res) == 3 else res
                raise ChunkFailed(f"chunk {i} failed: {type(exc).__name__}: {exc}")
            results[i] = res
            done_count += 1
            if on_result:
                on_result(i, results[i])
            if progress:
                progress(done_count, len(items), "chunks")
            _remaining(deadline)
        return results
    except TimeoutError:
        raise TimeoutExpired("time-out while running chunks on Dask") from None
    finally:
        if client is not None and futures:
            client.cancel(futures)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def open_executor(executor: ExecutorSpec) -> Iterator[ExecutorSpec]:
    """Start once what several :func:`map_chunks` calls will share.

    For ``dask`` without an address a ``LocalCluster`` is started here and
    the yielded spec points at its scheduler; it is closed on leaving the
    block, whatever the exit (a time-out, a failed chunk, Ctrl-C).  Other
    executors are yielded unchanged.
    """
    if executor.kind != "dask" or executor.address is not None:
        yield executor
        return
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise McsynthError(
            "the dask executor needs dask.distributed: pip install 'dask[distributed]'") from None
    cluster = _local_cluster(executor.workers)
    try:
        yield replace(executor, address=cluster.scheduler_address)
    finally:
        cluster.close()
