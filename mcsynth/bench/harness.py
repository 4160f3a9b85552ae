"""Benchmark plumbing: isolated timed runs, machine facts, atomic result files.

Every results file records the commit, the machine (cores, memory, load
when the run started), the package versions, the date and -- for the
benchmarks that take one -- the ``--seed``, so a reader can tell what was
measured where and rerun it.  Runs that may take long or exhaust memory
(holistic synthesis) go through :func:`run_isolated`: a separate process
with a hard time-out and optionally a cap on its address space, so one slow
or huge case cannot stall a whole sweep or the shared machine.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import multiprocessing as mp
import os
import platform
import subprocess
import time
import traceback
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from mcsynth.atomic import write_bytes

__all__ = ["Measured", "run_isolated", "machine_info", "write_atomic", "write_csv",
           "markdown_table", "provenance_header", "figure", "save_png", "draw_series"]


@dataclass(frozen=True)
class Measured:
    """Outcome of one isolated run: ``status`` ok / timeout / error, seconds, value."""

    status: str
    seconds: float
    value: Any = None
    error: str = ""


def _die_with_parent() -> None:
    """Ask Linux to kill this process when its parent dies (PR_SET_PDEATHSIG).

    A benchmark killed by its own time-out must not leave a holistic
    synthesis running for hours behind it.
    """
    try:
        import ctypes
        import signal
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _cap_memory(gib: float | None) -> None:
    """Cap this process's address space at ``gib`` GiB (RLIMIT_AS): MemoryError, not swap."""
    if gib is None:
        return
    try:
        import resource
        limit = int(gib * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (ImportError, ValueError, OSError):
        pass


def _child(conn: Any, fn: Callable[..., Any], args: tuple[Any, ...],
           memory_gib: float | None = None) -> None:
    _die_with_parent()
    _cap_memory(memory_gib)
    t0 = time.perf_counter()
    try:
        value = fn(*args)
        conn.send(("ok", time.perf_counter() - t0, value, ""))
    except BaseException as e:  # reported to the parent, which decides
        conn.send(("error", time.perf_counter() - t0, None,
                   f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))
    finally:
        conn.close()


def run_isolated(fn: Callable[..., Any], *args: Any, timeout: float,
                 memory_gib: float | None = None, fresh: bool = False) -> Measured:
    """Run ``fn(*args)`` in a fresh process, killed after ``timeout`` seconds.

    ``fn`` and its result must be picklable.  The time is measured inside
    the child (process start-up excluded).  ``memory_gib`` caps the child's
    address space, so an instance too large for memory ends as an error
    (``MemoryError``) instead of pushing the machine into swap.  The child
    is forked, unless ``fresh`` asks for a new interpreter: a forked child
    shares the parent's heap copy-on-write, and its first writes to those
    pages (every reference count it touches) are page faults counted as its
    CPU time -- a few milliseconds, which matter when a cell takes a few.
    """
    ctx: Any = mp.get_context("fork" if hasattr(os, "fork") and not fresh else "spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args, memory_gib), daemon=True)
    t0 = time.perf_counter()
    proc.start()
    child.close()
    try:
        if parent.poll(timeout):
            status, seconds, value, err = parent.recv()
            return Measured(status, seconds, value, err)
        return Measured("timeout", time.perf_counter() - t0)
    except EOFError:
        return Measured("error", time.perf_counter() - t0, None,
                        f"process died (exit code {proc.exitcode})")
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5)
        parent.close()


def _git_commit(root: Path) -> str:
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "") if out.returncode == 0 else "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


def _memory_gib() -> float:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return float("nan")


def machine_info(root: Path | None = None, seed: int | None = None) -> dict[str, Any]:
    """Commit, machine, package versions, date (and ``seed``, if any) of a benchmark run."""
    root = root or Path(__file__).resolve().parents[2]
    versions = {}
    for pkg in ("mcsynth", "numpy", "scipy", "networkx", "z3-solver", "python-sat", "dd", "lark",
                "dask", "matplotlib"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    try:
        load = f"{os.getloadavg()[0]:.1f}"
    except OSError:
        load = "unknown"
    info: dict[str, Any] = {
        "commit": _git_commit(root),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {_memory_gib():.0f} GiB",
        "load": load,
        "versions": versions,
    }
    if seed is not None:
        info["seed"] = seed
    return info


def provenance_header(info: Mapping[str, Any]) -> str:
    """A Markdown paragraph naming commit, machine, load, versions, date and seed."""
    vers = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    load = f", load {info['load']} at the start" if "load" in info else ""
    seed = f"; `--seed {info['seed']}`" if "seed" in info else ""
    return (f"Commit `{info['commit']}`, {info['date']}, {info['machine']}{load}, "
            f"Python {info['python']}; {vers}{seed}.\n")


def write_atomic(path: Path, text: str | bytes) -> None:
    """Write ``path`` through a temporary file and a rename (:mod:`mcsynth.atomic`)."""
    write_bytes(path, text if isinstance(text, bytes) else text.encode("utf-8"))


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    write_atomic(path, buf.getvalue())


def _cell(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "–"
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"
    return "–" if v is None else str(v)


def markdown_table(rows: Iterable[Mapping[str, Any]], columns: Sequence[tuple[str, str]]) -> str:
    """A Markdown table; ``columns`` are (key, header) pairs."""
    head = "| " + " | ".join(h for _, h in columns) + " |"
    sep = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(_cell(r.get(k)) for k, _ in columns) + " |" for r in rows]
    return "\n".join([head, sep, *body]) + "\n"


def figure() -> Any:
    """A matplotlib module on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_png(fig: Any, path: Path, dpi: int = 110) -> None:
    """Write a matplotlib figure to ``path`` atomically, and close it."""
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def draw_series(ax: Any, label: str, xs: Sequence[float], values: Sequence[Any],
                statuses: Sequence[str], timeout: float | None, style: str) -> bool:
    """One line of a log-scale time plot: solved runs joined, time-outs and errors marked.

    ``values`` are seconds; ``statuses`` say "ok" for a measured value,
    "timeout" for a run stopped at ``timeout`` -- a hollow triangle on the
    time-out line, in the line's colour, so a reader sees where a method
    stopped -- and "error" for a run that gave up (a cross on that line).
    Other statuses (not run) are left out, and so is a series with nothing
    to show.  Returns whether anything was drawn.
    """
    ok = [(x, float(v)) for x, v, s in zip(xs, values, statuses)
          if s == "ok" and isinstance(v, (int, float)) and v == v and v > 0]
    marks = {kind: [x for x, s in zip(xs, statuses) if s == kind] for kind in ("timeout", "error")}
    if not ok and (timeout is None or not any(marks.values())):
        return False
    line = ax.plot([x for x, _ in ok], [v for _, v in ok], style, label=label)[0]
    if timeout is not None:
        for kind, marker in (("timeout", "^"), ("error", "x")):
            if marks[kind]:
                ax.plot(marks[kind], [timeout] * len(marks[kind]), linestyle="none",
                        marker=marker, markersize=8, markerfacecolor="none",
                        color=line.get_color())
    return True
