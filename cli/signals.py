"""SIGINT, SIGTERM, SIGHUP for the ``mcsynth`` command: stop, remove temp files, exit 128 + signal.

The first signal raises :class:`Interrupted` (a ``KeyboardInterrupt``) in
the main thread, outside the library's critical sections
(:func:`mcsynth.atomic.when_safe`), so that every ``finally`` runs: a temp
folder of :class:`mcsynth.atomic.FolderWrite` or a temp file of
:func:`mcsynth.atomic.write_bytes` is removed, the previous output stays.
:mod:`mcsynth.cli.main` prints one line and exits 130 (SIGINT), 143
(SIGTERM) or 129 (SIGHUP: the terminal went away).  A second signal, while
that clean-up runs, removes the tracked temp paths (and the lock file) at
once and exits.  A forked child (a worker of the validation pool) gets the
default action: it ends as the signal says.  A signal that the parent
process ignores (``nohup``) stays ignored.
"""

from __future__ import annotations

import os
import signal
from types import FrameType

from mcsynth import atomic

__all__ = ["Interrupted", "install", "ignore", "exit_code", "message"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A signal asked the command to stop."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_state: dict[str, int] = {}


def install() -> None:
    """Handle SIGINT, SIGTERM and SIGHUP in this process (see the module docstring)."""
    _state["pid"] = os.getpid()
    _state.pop("first", None)
    for s in _SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:  # nohup, `cmd &` in a script: keep ignoring
            signal.signal(s, _handler)


def _handler(signum: int, frame: FrameType | None) -> None:
    if os.getpid() != _state.get("pid"):
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    if "first" not in _state:
        _state["first"] = signum

        def stop() -> None:
            raise Interrupted(signum)
        atomic.when_safe(stop)
    else:
        atomic.when_safe(lambda: _hard_exit(signum))


def _hard_exit(signum: int) -> None:
    atomic.remove_temps()
    os.write(2, (message(signum) + "\n").encode())
    os._exit(exit_code(signum))


def ignore() -> None:
    """Ignore further signals: the clean-up is done, the process is exiting (a signal
    during the interpreter's shutdown would otherwise end it with the default action)."""
    for s in _SIGNALS:
        signal.signal(s, signal.SIG_IGN)


def exit_code(signum: int = signal.SIGINT) -> int:
    """128 + the signal's number, as a shell reports a process the signal ended."""
    return 128 + int(signum)


def message(signum: int = signal.SIGINT) -> str:
    return f"mcsynth: interrupted by {signal.Signals(signum).name}"
