"""Executors for chunked, embarrassingly parallel work: in-process, a local
process pool, or Dask (``dask.distributed``).

Validation over every admissible initial condition, and benchmark sweeps,
are cut into chunks (:func:`chunk_ranges`) and mapped with
:func:`map_chunks`.  Results come back *in chunk order* whatever the
executor and the number of workers, so verdicts and the first
counterexample are deterministic.  Dask's own machinery does the
scheduling and the fault handling: a task whose worker dies is re-run
(``retries`` and the scheduler's ``allowed-failures``).  A worker lost where
Dask does not recover (during the broadcast of the shared data, say) costs
one attempt, which submits the missing chunks again; after a few attempts
the local process pool finishes them, with an :class:`ExecutorWarning`.  A
lost scheduler is one :class:`McsynthError`.  An exception raised by
mcsynth's code inside a chunk is reported, never swallowed.  A time-out
or Ctrl-C cancels outstanding futures and stops a cluster mcsynth started.
"""

from __future__ import annotations

import contextlib
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterator, Literal, Sequence, TypeVar

from mcsynth.errors import McsynthError, McsynthWarning, TimeoutExpired

__all__ = ["ExecutorSpec", "parse_executor", "map_chunks", "chunk_ranges", "ChunkFailed",
           "ExecutorWarning", "open_executor", "NO_SHARED"]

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
    for ``dask`` (after a lost worker, a retry scatters it to one worker).  ``on_result(i, r)`` runs in the caller's process as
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


class ExecutorWarning(McsynthWarning):
    """The run went on elsewhere than asked (Dask lost its workers: the local pool took over).

    Issued with :func:`warnings.warn`; the CLI prints it as one line."""


# attempts on Dask (the first and the retries) before the local pool takes over the
# chunks still missing; each attempt scatters the shared data afresh
_DASK_ATTEMPTS = 3
# seconds an attempt waits for a first worker
_WAIT_FOR_WORKERS = 10.0


class _Lost(Exception):
    """A Dask attempt lost a worker, its data or the scheduler's link (not a chunk's bug)."""


def _scheduler_reachable(address: str, timeout: float = 2.0) -> bool:
    """Whether something accepts TCP connections at ``tcp://HOST:PORT``."""
    import socket
    host, _, port = address[len("tcp://"):].rpartition(":") if address.startswith("tcp://") \
        else address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def _scatter(client: Any, shared: Any, deadline: float | None, broadcast: bool) -> Any:
    """``client.scatter(shared)``, watched: raises :class:`_Lost` as soon as a worker
    leaves the cluster while the data travels (the scheduler's replication would
    otherwise retry the dead worker for ever) and :class:`TimeoutExpired` at the
    deadline."""
    import threading
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["held"] = client.scatter(shared, broadcast=broadcast, hash=False)
        except BaseException as e:   # handed to the caller's thread below
            box["error"] = e
    before = set(client.scheduler_info()["workers"])
    thread = threading.Thread(target=run, name="mcsynth-scatter", daemon=True)
    thread.start()
    while True:
        thread.join(0.2)
        if not thread.is_alive():
            break
        if deadline is not None and time.monotonic() >= deadline:
            raise TimeoutExpired("time-out while sending the shared data to the Dask workers")
        gone = before - set(client.scheduler_info()["workers"])
        if gone:
            raise _Lost(f"worker {min(gone)} lost while the shared data was sent")
    if "error" in box:
        raise _Lost() from box["error"]
    return box["held"]


def _reason(e: BaseException) -> str:
    """One line naming ``e`` (Dask's messages can span several lines)."""
    text = " ".join(str(e).split())
    if isinstance(e, _Lost):
        return text or "a worker was lost"
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _map_dask(fn: Callable[..., R], items: Sequence[Any], executor: ExecutorSpec,
              deadline: float | None, progress: ChunkProgress | None, retries: int,
              shared: Any = NO_SHARED, on_result: OnResult | None = None) -> list[R]:
    """Chunks on Dask; a worker lost at any moment (the scatter of ``shared``
    included) costs an attempt, whose chunks still missing are submitted again,
    and after :data:`_DASK_ATTEMPTS` the local pool computes the rest (with an
    :class:`ExecutorWarning`).  Chunk results are deterministic, so the result
    is the same whichever ran them.  A scheduler that stops answering is a
    :class:`McsynthError` of one line."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise McsynthError(
            "the dask executor needs dask.distributed: pip install 'dask[distributed]'") from None
    results: list[Any] = [None] * len(items)
    have = [False] * len(items)
    done_count = [0]

    def got(i: int, r: Any) -> None:
        results[i] = r
        have[i] = True
        done_count[0] += 1
        if on_result:
            on_result(i, r)
        if progress:
            progress(done_count[0], len(items), "chunks")

    cluster: Any = None
    quiet = _QuietDask()
    try:
        quiet.__enter__()
        if executor.address is None:
            cluster = _local_cluster(executor.workers)
        address: str = executor.address or cluster.scheduler_address
        lost: BaseException | None = None
        for attempt in range(_DASK_ATTEMPTS):
            todo = [i for i, h in enumerate(have) if not h]
            if not todo:
                break
            try:
                _dask_attempt(fn, items, todo, address, deadline, retries, shared, got,
                              first=attempt == 0)
                lost = None
                break
            except _Lost as e:
                lost = e.__cause__ or e
                _remaining(deadline)       # out of time: a time-out, not a lost worker
                if not _scheduler_reachable(address):
                    raise McsynthError(f"lost the Dask scheduler at {address}: it no longer "
                                       "accepts connections; the run stopped") from None
        todo = [i for i, h in enumerate(have) if not h]
        if todo:
            import warnings
            warnings.warn(f"Dask at {address} kept losing workers ({_reason(lost or _Lost())}); "
                          f"the local executor runs the {len(todo)} remaining chunks",
                          ExecutorWarning, stacklevel=3)
            part = _map_local(fn, [items[i] for i in todo], replace(executor, kind="local",
                                                                     address=None),
                              deadline, None, shared)
            for i, r in zip(todo, part):
                got(i, r)
        return results
    finally:
        if cluster is not None:
            cluster.close()
        quiet.__exit__()


class _QuietDask:
    """Dask's loggers silenced: a lost worker or scheduler makes the client log
    tracebacks on stderr, while mcsynth reports the loss in one line itself."""

    _NAMES = ("distributed", "tornado")

    def __enter__(self) -> "_QuietDask":
        import logging
        # Dask's configuration gives child loggers (distributed.client, ...) their own levels
        names = [n for n in list(logging.root.manager.loggerDict)
                 if n.split(".")[0] in self._NAMES] + list(self._NAMES)
        self._levels = {n: logging.getLogger(n).level for n in names}
        for n in names:
            logging.getLogger(n).setLevel(logging.CRITICAL + 1)
        return self

    def __exit__(self, *exc: Any) -> None:
        import logging
        for n, level in getattr(self, "_levels", {}).items():
            logging.getLogger(n).setLevel(level)


def _dask_attempt(fn: Callable[..., Any], items: Sequence[Any], todo: list[int], address: str,
                  deadline: float | None, retries: int, shared: Any,
                  got: Callable[[int, Any], None], first: bool = True) -> None:
    """One client's try at chunks ``todo``; raises :class:`_Lost` (with the cause) when
    Dask loses a worker, data or the scheduler, :class:`ChunkFailed` when a chunk raises.

    The first attempt broadcasts ``shared`` to every worker; a retry places it on
    one worker only, and the others fetch it with their first chunk (the scheduler's
    replication is the step that a lost worker can hang)."""
    from distributed import Client, KilledWorker, as_completed
    client = None
    futures: list[Any] = []
    try:
        try:
            client = Client(address, timeout=10)
        except OSError as e:
            raise McsynthError(f"cannot reach the Dask scheduler at {address}: {e}") from None
        try:
            # a cluster that lost every worker: the local pool takes over soon, rather
            # than after a scatter's or a task's own (long) waits
            client.wait_for_workers(1, timeout=min(_WAIT_FOR_WORKERS, _remaining(deadline) or
                                                   _WAIT_FOR_WORKERS))
        except TimeoutError:
            _remaining(deadline)
            raise _Lost(f"no worker joined the scheduler within {_WAIT_FOR_WORKERS:g} s") from None
        args = [items[i] for i in todo]
        if shared is NO_SHARED:
            futures = client.map(fn, args, retries=retries, pure=False)
        else:
            # one copy per worker: a chunk's task then carries only its range
            held = _scatter(client, shared, deadline, broadcast=first)
            futures = client.map(fn, [held] * len(args), args, retries=retries, pure=False)
        index = {f.key: i for f, i in zip(futures, todo)}
        # results come with the completions, fetched on the client's own event loop:
        # a later fut.result() from this thread can meet an asyncio.Event bound to another
        # loop when several clients live in one process (seen with a worker killed mid-run)
        for fut, res in as_completed(futures, timeout=_remaining(deadline), with_results=True,
                                     raise_errors=False):
            i = index[fut.key]
            if fut.cancelled():
                raise _Lost(f"chunk {i} was cancelled")
            if fut.status == "error":
                exc = res[1] if isinstance(res, tuple) and len(res) == 3 else res
                if isinstance(exc, KilledWorker):
                    raise _Lost() from exc
                raise ChunkFailed(f"chunk {i} failed: {type(exc).__name__}: {exc}")
            got(i, res)
            _remaining(deadline)
    except TimeoutError as e:
        if deadline is not None and time.monotonic() >= deadline:
            raise TimeoutExpired("time-out while running chunks on Dask") from None
        raise _Lost() from e
    except (McsynthError, KeyboardInterrupt, _Lost):
        raise
    except Exception as e:
        # a worker killed during the scatter, a comm closed, futures cancelled by a lost
        # scheduler: Dask's machinery failed, not the chunk (chunk errors are ChunkFailed)
        raise _Lost() from e
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                if futures:
                    client.cancel(futures)
                client.close()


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
