"""One wall-clock deadline and one memory budget for the whole process.

Every long loop of mcsynth (parsing, contract generation, game
construction, the engines' fixpoints, extraction, verification, checking,
validation, code generation) answers to the same two limits:

* the **deadline**: :func:`check` raises :class:`~mcsynth.errors.TimeoutExpired`
  once it has passed.  It reads one clock and compares one float, so a hot
  loop can call it every few thousand iterations (or once per batch of
  rows) at no visible cost;
* the **memory budget**: :func:`require` raises :class:`MemoryBudgetExceeded`
  when an allocation estimated *before* it is made (a state space, the rows
  of a join, steps x cells) would not fit in what is left of the budget.

The limits are process-wide because they are the user's (``--timeout``,
``--memory``): a library caller sets them with :func:`set_limits`, the
command line does so once per command.  Code that cannot poll -- a long
call into a C library -- is covered by the command line's supervisor
(:mod:`mcsynth.cli.supervise`), which watches the clock and the memory of
the process tree from outside and stops the run with exit code 4.

Both errors mean "no answer within the limits" (exit code 4), never "bad
input".
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass
from typing import Callable

from mcsynth.errors import McsynthError, TimeoutExpired

__all__ = ["Limits", "LimitExceeded", "MemoryBudgetExceeded", "set_limits", "current", "check",
           "remaining", "earlier", "fits", "require", "rss", "tree_rss", "descendants", "default_budget", "parse_size",
           "format_size", "process_start", "timeout_message"]


class LimitExceeded(McsynthError):
    """A resource limit (time or memory) ended the run: exit code 4."""


class MemoryBudgetExceeded(LimitExceeded):
    """An allocation would not fit in the memory budget (``--memory``)."""


_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096
_UNITS = {"": 1, "b": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def parse_size(text: str) -> int:
    """Bytes of a size such as ``4G``, ``512M``, ``2.5g`` or ``1000000`` (bytes)."""
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kmgtKMGT]?)(?:i?[bB])?\s*", text)
    if m is None:
        raise McsynthError(f'invalid memory size "{text}" (write e.g. 4G, 512M or 100000000)')
    n = int(float(m.group(1)) * _UNITS[m.group(2).lower()])
    if n <= 0:
        raise McsynthError(f'invalid memory size "{text}": it must be positive')
    return n


def format_size(n: int | float) -> str:
    """``n`` bytes for people: ``3.4 GB``, ``512 MB``."""
    for unit, f in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{int(n)} B"


def _mem_total() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * _PAGE
    except (ValueError, OSError, AttributeError):
        return None


def default_budget() -> int:
    """Half of the physical memory (8 GB where it cannot be read)."""
    total = _mem_total()
    return total // 2 if total else 8 << 30


def rss(pid: int | None = None) -> int:
    """Resident set size of ``pid`` (this process by default) in bytes; 0 if unknown."""
    try:
        with open(f"/proc/{pid or 'self'}/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


def _children(pid: int) -> list[int]:
    out: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for t in tasks:
        try:
            with open(f"/proc/{pid}/task/{t}/children", "rb") as f:
                out.extend(int(c) for c in f.read().split())
        except (OSError, ValueError):
            continue
    return out


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children...)."""
    out: list[int] = []
    todo = _children(pid)
    while todo:
        c = todo.pop()
        out.append(c)
        todo.extend(_children(c))
    return out


def pss(pid: int) -> int:
    """Proportional set size of ``pid`` (shared pages split among their users); RSS if unknown."""
    try:
        with open(f"/proc/{pid}/smaps_rollup", "rb") as f:
            for line in f:
                if line.startswith(b"Pss:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return rss(pid)


def tree_rss(pid: int) -> int:
    """Memory of ``pid`` and all its descendants, in bytes.

    One process: its resident set (cheap to read).  Several: the sum of
    their proportional set sizes, so that pages a forked worker still
    shares with its parent count once, not once per process.
    """
    kids = descendants(pid)
    if not kids:
        return rss(pid)
    return pss(pid) + sum(pss(c) for c in kids)


def process_start() -> float:
    """The :func:`time.monotonic` instant at which this process started.

    Read from ``/proc`` (the kernel's start time in clock ticks since
    boot), so a deadline counts the interpreter's own start-up too, as a
    user timing the command does; now where that cannot be read.
    """
    try:
        with open("/proc/self/stat", "rb") as f:
            stat = f.read()
        fields = stat[stat.rindex(b")") + 2:].split()
        ticks = int(fields[19])
        hz = os.sysconf("SC_CLK_TCK")
        started = ticks / hz
        now_boot = time.clock_gettime(time.CLOCK_BOOTTIME) if hasattr(time, "CLOCK_BOOTTIME") \
            else float(open("/proc/uptime").read().split()[0])
        age = max(0.0, now_boot - started)
        return time.monotonic() - age
    except (OSError, ValueError, IndexError, AttributeError):
        return time.monotonic()


@dataclass(frozen=True)
class Limits:
    """The process's deadline (a :func:`time.monotonic` instant) and memory budget (bytes)."""

    deadline: float | None = None
    timeout: float | None = None
    memory: int | None = None


_current = Limits()
_command_pid: int | None = None


def command_pid() -> int:
    """The pid of the command as its user started it: the supervisor's in a supervised run."""
    return _command_pid if _command_pid is not None and os.getppid() == _command_pid \
        else os.getpid()


def set_limits(timeout: float | None = None, memory: int | None = None,
               start: float | None = None) -> Limits:
    """Make ``timeout`` seconds (from ``start``, default now) and ``memory`` bytes the limits."""
    global _current
    t0 = time.monotonic() if start is None else start
    _current = Limits(None if timeout is None else t0 + timeout, timeout, memory)
    return _current


def current() -> Limits:
    """The limits in force."""
    return _current


def timeout_message(timeout: float | None) -> str:
    """The one line a run stopped by its deadline ends with."""
    t = "" if timeout is None else f" of {timeout:g} s"
    return f"timeout: the answer is unknown at the time limit{t}"


#: called once before :func:`check` raises (the command line freezes the collector there:
#: the run is ending, a full collection of its heap on the way out would cost seconds)
on_expire: list[Callable[[], None]] = []


def check(what: str | None = None) -> None:
    """Raise :class:`TimeoutExpired` if the deadline has passed (cheap: one clock read)."""
    d = _current.deadline
    if d is not None and time.monotonic() > d:
        for f in on_expire:
            f()
        msg = timeout_message(_current.timeout)
        raise TimeoutExpired(msg if what is None else f"{msg} ({what})")


def remaining() -> float | None:
    """Seconds to the deadline (None without one; never below zero)."""
    d = _current.deadline
    return None if d is None else max(0.0, d - time.monotonic())


def earlier(timeout: float | None) -> float | None:
    """The smaller of ``timeout`` and the time left to the process deadline."""
    left = remaining()
    if left is None:
        return timeout
    return left if timeout is None else min(timeout, left)


#: allocations below this many bytes are not checked against the budget one by one
#: (reading the resident size costs a system call; the supervisor watches the rest)
SMALL = 16 << 20


def fits(nbytes: int | float) -> bool:
    """Whether ``nbytes`` more fit in what is left of the memory budget (always without one)."""
    budget = _current.memory
    return budget is None or nbytes < SMALL or rss() + nbytes <= budget


def require(nbytes: int | float, what: str) -> None:
    """Raise :class:`MemoryBudgetExceeded` if ``nbytes`` more would overrun the budget.

    ``what`` names the allocation for the message ("the rows of a join",
    "the state space"...).  Without a budget only sizes beyond any
    machine (2^62 bytes) are refused.
    """
    budget = _current.memory
    if budget is None:
        if nbytes >= 1 << 62:
            raise MemoryBudgetExceeded(f"{what} would need {format_size(nbytes)} of memory")
        return
    if nbytes < SMALL:
        return
    used = rss()
    if used + nbytes > budget:
        raise MemoryBudgetExceeded(
            f"memory: {what} would need {format_size(nbytes)} more, beyond the memory budget "
            f"of {format_size(budget)} ({format_size(used)} in use; --memory sets it)")
