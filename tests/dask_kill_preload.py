"""A ``dask worker --preload`` for tests/test_dask_faults.py: SIGKILL a process at the
moment this worker takes part in the broadcast of the flow's shared data.

``MCSYNTH_TEST_KILL_ON`` names the worker's handler to watch: ``update_data`` (the
scheduler hands the scattered data to a first worker) or ``gather`` (the scheduler's
replication makes another worker fetch it).  ``MCSYNTH_TEST_KILL_PID`` is the process
to kill (default: this worker); with ``MCSYNTH_TEST_KILL_MARKER`` set, only the first
worker to get there kills (it creates that file), otherwise every one does.
"""

from __future__ import annotations

import os
import signal
from typing import Any


def _first(marker: str | None) -> bool:
    if not marker:
        return True
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def dask_setup(worker: Any) -> None:
    op = os.environ.get("MCSYNTH_TEST_KILL_ON", "")
    if op not in worker.handlers:
        return          # not armed
    victim = int(os.environ.get("MCSYNTH_TEST_KILL_PID") or os.getpid())
    marker = os.environ.get("MCSYNTH_TEST_KILL_MARKER")
    original = worker.handlers[op]

    def watched(*args: Any, **kwargs: Any) -> Any:
        keys = kwargs.get("data") or kwargs.get("who_has") or {}
        if any("ValidationInput" in str(k) for k in keys) and _first(marker):
            os.kill(victim, signal.SIGKILL)
        return original(*args, **kwargs)
    worker.handlers[op] = watched
