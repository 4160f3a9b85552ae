"""``--timeout`` and ``--memory`` for every command, kept even by code that cannot poll.

Two layers enforce the limits of :mod:`mcsynth.limits`:

* **inside** the run, :func:`add_limits` gives each command ``--timeout``
  and ``--memory`` and, around its body, sets the process limits and a
  ``SIGALRM`` timer at the deadline: pure-Python loops stop there with
  :class:`~mcsynth.errors.TimeoutExpired`, estimates checked by
  :func:`mcsynth.limits.require` stop before allocating;
* **outside** it, :func:`supervise` forks the command into a child and
  watches it: the clock, and the resident memory of the child with all its
  descendants (workers included).  Near the budget the child is told
  (``SIGUSR2``, raised there as :class:`~mcsynth.limits.MemoryBudgetExceeded`);
  past the budget, or past the deadline by a grace period, or when the
  child does not stop within a grace period after being told, the tree is
  killed and the command ends with one line on stderr and exit code 4.
  A long call into C (a BDD operation, a solver, one numpy kernel) thus
  costs at most the grace, and the kernel's OOM killer never gets a turn.
  The supervisor sleeps between looks (every 25 ms near the budget, up to
  0.5 s far below it) and wakes at once when the child ends, so that a
  short command costs little more than the fork.

Grace: the run stops within ``max(1.1 x limit, limit + 2 s)``; the hard
stop comes ``max(1.5 s, 8 %)`` after the deadline.  The child tells the
supervisor the limits it parsed, and that it has printed its own message,
through a pipe.  Signals sent to the supervisor are passed on to the
child, whose exit status becomes the command's.  ``MCSYNTH_NO_SUPERVISOR=1``
runs the command in the process itself (as click's test runner does).
"""

from __future__ import annotations

import functools
import gc
import math
import os
import select
import signal
import sys
import time
from typing import Any, Callable

import click

from mcsynth.cli.options import FloatRange

from mcsynth import atomic, limits
from mcsynth.errors import McsynthError, TimeoutExpired

__all__ = ["supervise", "add_limits", "reported", "quit_now", "SIZE"]

#: fraction of the budget at which the child is asked to stop
_SOFT = 0.85
#: seconds the child has to stop after being told (memory)
_MEM_GRACE = 1.5
_POLL = 0.025
#: bytes a second a run's memory is assumed to grow at most between two looks (faulting in
#: fresh pages on both cores; the engines' estimates stop larger allocations before they start)
_GROWTH = 8 << 30
#: the longest sleep between two looks at the memory
_LONGEST = 0.5

# set by the supervisor in the child: where to tell it things, when the process started
_pipe: int | None = None
_start: float | None = None


class _Size(click.ParamType):
    name = "SIZE"

    def convert(self, value: Any, param: Any, ctx: Any) -> int:
        if isinstance(value, int):
            return value
        try:
            return limits.parse_size(str(value))
        except McsynthError as e:
            self.fail(e.message, param, ctx)


SIZE = _Size()


def _hard_after(timeout: float) -> float:
    return timeout + max(1.5, 0.08 * timeout)


def _tell(msg: str) -> None:
    if _pipe is not None:
        try:
            os.write(_pipe, msg.encode("ascii") + b"\n")
        except OSError:
            pass


def reported() -> None:
    """Tell the supervisor the child has printed its own last line (no second one needed)."""
    _tell("R")


def _close_and_quit() -> None:
    """Release what the command's context holds (a design folder's lock), then :func:`quit_now`."""
    if _pipe is None:
        return
    ctx = click.get_current_context(silent=True)
    if ctx is not None:
        ctx.close()
    atomic.remove_temps()
    quit_now(4)


def quit_now(code: int) -> None:
    """In a supervised child, end at once with ``code`` (after flushing the output).

    A run stopped by a limit has unwound (``finally`` blocks done); what is
    left is freeing a heap that may have taken seconds to build, which the
    deadline has no time for.  The supervisor stops any process the child
    leaves behind.  Outside a supervised child (a library caller, click's
    test runner) this does nothing.
    """
    if _pipe is None:
        return
    reported()
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


# -- inside: options, limits and the alarm ------------------------------------------------

def _on_alarm(signum: int, frame: Any) -> None:
    # the run ends: a full collection of the heap it built (the engines and the
    # contract generator pause the collector, which resumes on the way out) would
    # spend seconds past the deadline
    gc.freeze()

    def stop() -> None:
        raise TimeoutExpired(limits.timeout_message(limits.current().timeout))
    atomic.when_safe(stop)      # not inside a rename of the writers


def _on_memory(signum: int, frame: Any) -> None:
    gc.freeze()
    budget = limits.current().memory or limits.default_budget()
    msg = (f"memory: the run reached {limits.format_size(limits.rss())} in this process, near "
           f"the memory budget of {limits.format_size(budget)} (--memory sets it)")

    def stop() -> None:
        raise limits.MemoryBudgetExceeded(msg)
    atomic.when_safe(stop)


class _Installed:
    """The limits and signal handlers of one command, undone when it returns.

    Without ``alarm`` the deadline is only polled (:func:`mcsynth.limits.check`),
    for a command that must get somewhere before it may stop (``flow`` takes
    its design folder's lock and puts back what a killed run left first); the
    supervisor's hard stop holds either way.
    """

    def __init__(self, timeout: float | None, memory: int | None, alarm: bool = True) -> None:
        start = _start if _start is not None else time.monotonic()
        budget = memory if memory is not None else limits.default_budget()
        self.prev = limits.current()
        limits.set_limits(timeout, budget, start)
        self.handlers: list[tuple[int, Any]] = []
        self.timer = False
        limits.on_expire.append(gc.freeze)
        _tell(f"L {'-' if timeout is None else repr(timeout)} {budget}")
        try:
            self.handlers.append((signal.SIGUSR2, signal.signal(signal.SIGUSR2, _on_memory)))
            if timeout is not None and alarm:
                self.handlers.append((signal.SIGALRM, signal.signal(signal.SIGALRM, _on_alarm)))
                signal.setitimer(signal.ITIMER_REAL, max(1e-3, start + timeout - time.monotonic()))
                self.timer = True
        except ValueError:      # not the main thread: the polling checks still hold
            pass

    def undo(self) -> None:
        if gc.freeze in limits.on_expire:
            limits.on_expire.remove(gc.freeze)
        if self.timer:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, h in reversed(self.handlers):
            signal.signal(sig, h)
        limits._current = self.prev


def add_limits(cmd: click.Command, deadline: bool = True, alarm: bool = True) -> None:
    """Give ``cmd`` (every command of a group) ``--timeout`` and ``--memory`` and obey them.

    A command with its own ``--timeout`` keeps it (and its meaning for its
    steps); it also becomes the deadline of the whole command unless
    ``deadline`` is False (``bench``, whose timeout is per run).  Without
    ``alarm`` the deadline is polled only (see :class:`_Installed`).
    """
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            add_limits(sub, deadline, alarm)
        return
    if getattr(cmd, "_mcsynth_limits", False) or cmd.callback is None:
        return
    names = {p.name for p in cmd.params}
    own = "timeout" in names
    if not own:
        cmd.params.append(click.Option(["--timeout"], type=FloatRange(min=0, max=1e7),
                                       default=None, help="give up after S seconds (exit 4)"))
    if "memory" not in names:
        cmd.params.append(click.Option(
            ["--memory"], type=SIZE, default=None,
            help="memory budget, e.g. 4G or 512M (default: half the physical memory); "
                 "beyond it the run stops with exit 4"))
    body: Callable[..., Any] = cmd.callback

    @functools.wraps(body)
    def run(*args: Any, **kwargs: Any) -> Any:
        memory = kwargs.pop("memory", None)
        timeout = kwargs.get("timeout") if own else kwargs.pop("timeout", None)
        inst = _Installed(timeout if deadline else None, memory, alarm)
        try:
            return body(*args, **kwargs)
        except click.exceptions.Exit as e:
            if e.exit_code == 4:        # a limit: the command has said why
                _close_and_quit()
            raise
        except SystemExit as e:
            if e.code == 4:
                _close_and_quit()
            raise
        finally:
            inst.undo()

    cmd.callback = run
    cmd._mcsynth_limits = True  # type: ignore[attr-defined]


# -- outside: the supervisor --------------------------------------------------------------

def _enabled() -> bool:
    return (sys.platform.startswith("linux") and hasattr(os, "fork")
            and not os.environ.get("MCSYNTH_NO_SUPERVISOR"))


def supervise(run: Callable[[], None]) -> None:
    """Run ``run`` in a watched child process (see the module docstring); never returns."""
    global _pipe, _start
    if not _enabled():
        run()
        return
    start = limits.process_start()
    import ctypes       # noqa: F401  (both processes call prctl: one import, before the fork)
    rfd, wfd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:
        os.close(rfd)
        _die_with(parent)
        limits._command_pid = parent
        _pipe, _start = wfd, start
        # the supervisor's "near the budget" must not kill the child before a handler is set
        signal.signal(signal.SIGUSR2, signal.SIG_IGN)
        run()           # exits through SystemExit
        return
    os.close(wfd)
    _subreaper()
    _watch(pid, rfd, start)


def _die_with(parent: int) -> None:
    """In the child: end with the supervisor (prctl PR_SET_PDEATHSIG), as if one process.

    A SIGKILL of the supervisor, which cannot be passed on, then ends the
    run too, as it would have ended an unsupervised command.
    """
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:      # it died before the call took effect
        os._exit(1)


def _subreaper() -> None:
    """Adopt the child's orphans (prctl PR_SET_CHILD_SUBREAPER), so they can be stopped too."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(36, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _orphans() -> list[int]:
    return limits.descendants(os.getpid())


def _forward(pid: int) -> Callable[[int, Any], None]:
    def handler(signum: int, frame: Any) -> None:
        if signum == signal.SIGINT:
            try:        # Ctrl-C at a terminal reaches the child by itself
                if os.isatty(0) and os.tcgetpgrp(0) == os.getpgrp():
                    return
            except OSError:
                pass
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass
    return handler


def _kill_tree(pid: int) -> None:
    for p in [pid] + limits.descendants(pid):
        try:
            os.kill(p, signal.SIGSTOP)
        except ProcessLookupError:
            pass
    for p in [pid] + limits.descendants(pid):
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _exit_with(status: int) -> None:
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        signal.signal(sig, signal.SIG_DFL)
        os.kill(os.getpid(), sig)
    os._exit(os.waitstatus_to_exitcode(status) if os.WIFEXITED(status) else 1)


_FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1)


def handlers_ready() -> None:
    """Tell the supervisor the child handles signals now: from here on it passes them on.

    Until then a signal ends the supervisor as it would have ended the
    command (the default action), and the child with it.
    """
    _tell("H")


def _look_after(used: int, budget: int) -> float:
    """Seconds until the next look at the memory of a tree that holds ``used`` bytes.

    Far below the budget the supervisor sleeps longer (every look walks the
    tree in ``/proc``, and a look that wakes it steals a turn on the CPU from
    the run): as long as growing at :data:`_GROWTH` bytes a second the run
    could not reach the point where it is told (``_SOFT`` of the budget),
    at most :data:`_LONGEST`; near the budget every ``_POLL``.
    """
    return min(_LONGEST, max(_POLL, (_SOFT * budget - used) / _GROWTH))


def _pidfd(pid: int) -> int | None:
    """A descriptor that turns readable when ``pid`` ends (Linux 5.3+); None elsewhere."""
    try:
        return os.pidfd_open(pid)
    except (AttributeError, OSError):
        return None


def _watch(pid: int, rfd: int, start: float) -> None:
    fwd = _forward(pid)
    # before the child's handlers exist, a signal ends the command as it did unsupervised
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    timeout: float | None = None
    budget = limits.default_budget()
    told_at: float | None = None
    said = False
    buf = b""
    open_pipe = True
    used = 0
    next_look = 0.0
    # the child's end wakes the wait at once (a pidfd turns readable), not at the next poll
    exited = _pidfd(pid)
    while True:
        try:
            done, status = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            os._exit(1)
        if done:
            if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 4:
                for p in _orphans():     # workers of a run stopped by a limit
                    _kill_tree(p)
            _exit_with(status)
        fds = ([rfd] if open_pipe else []) + ([exited] if exited is not None else [])
        # sleep to the next look at the memory or the hard stop, whichever comes first; a
        # message, the child's end or a signal wakes the wait before
        wait = _POLL
        if exited is not None:
            hard = math.inf if timeout is None else start + _hard_after(timeout)
            wait = max(0.0, min(next_look, hard) - time.monotonic())
        if fds:
            try:
                ready, _, _ = select.select(fds, [], [], wait)
            except InterruptedError:
                ready = []
            if rfd in ready and open_pipe:
                chunk = os.read(rfd, 4096)
                if not chunk:
                    open_pipe = False
                buf += chunk
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    parts = line.decode("ascii", "replace").split()
                    if parts[:1] == ["L"] and len(parts) == 3:
                        timeout = None if parts[1] == "-" else float(parts[1])
                        budget = int(parts[2])
                        next_look = 0.0     # a look at once against the new budget
                    elif parts[:1] == ["R"]:
                        said = True
                    elif parts[:1] == ["H"]:
                        for sig in _FORWARDED:
                            if signal.getsignal(sig) is not signal.SIG_IGN:
                                signal.signal(sig, fwd)
        else:
            time.sleep(wait)
        now = time.monotonic()
        if now >= next_look:
            used = limits.tree_rss(pid)
            next_look = now + (_POLL if told_at is not None else _look_after(used, budget))
        why: str | None = None
        if timeout is not None and now - start > _hard_after(timeout):
            why = limits.timeout_message(timeout)
        elif used >= budget:
            why = (f"memory: the run reached {limits.format_size(used)}, the memory budget of "
                   f"{limits.format_size(budget)} (--memory sets it)")
        elif told_at is not None and now - told_at > _MEM_GRACE:
            why = (f"memory: the run kept growing at {limits.format_size(used)}, near the memory "
                   f"budget of {limits.format_size(budget)} (--memory sets it)")
        elif told_at is None and used >= _SOFT * budget:
            told_at = now
            try:
                os.kill(pid, signal.SIGUSR2)
            except ProcessLookupError:
                pass
        if why is not None:
            _kill_tree(pid)
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass
            if not said:
                try:
                    os.write(2, f"mcsynth: {why}\n".encode("utf-8", "replace"))
                except OSError:
                    pass
            os._exit(4)
