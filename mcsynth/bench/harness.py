"""Benchmark plumbing: isolated timed runs, machine facts, atomic result files.

Every results file records the commit, the machine (cores, memory), the
package versions and the date, so a reader can tell what was measured
where.  Runs that may take long or exhaust memory (holistic synthesis) go
through :func:`run_isolated`: a separate process with a hard time-out, so
one slow case cannot stall a whole sweep.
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

__all__ = ["Measured", "run_isolated", "machine_info", "write_atomic", "write_csv",
           "markdown_table", "provenance_header"]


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


def _child(conn: Any, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    _die_with_parent()
    t0 = time.perf_counter()
    try:
        value = fn(*args)
        conn.send(("ok", time.perf_counter() - t0, value, ""))
    except BaseException as e:  # reported to the parent, which decides
        conn.send(("error", time.perf_counter() - t0, None,
                   f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"))
    finally:
        conn.close()


def run_isolated(fn: Callable[..., Any], *args: Any, timeout: float) -> Measured:
    """Run ``fn(*args)`` in a fresh process, killed after ``timeout`` seconds.

    ``fn`` and its result must be picklable.  The time is measured inside
    the child (process start-up excluded).
    """
    ctx: Any = mp.get_context("fork" if hasattr(os, "fork") else "spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args), daemon=True)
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


def machine_info(root: Path | None = None) -> dict[str, Any]:
    """Commit, machine, package versions and date of a benchmark run."""
    root = root or Path(__file__).resolve().parents[2]
    versions = {}
    for pkg in ("mcsynth", "numpy", "networkx", "z3-solver", "python-sat", "dd", "lark", "dask"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return {
        "commit": _git_commit(root),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {_memory_gib():.0f} GiB",
        "versions": versions,
    }


def provenance_header(info: Mapping[str, Any]) -> str:
    """A Markdown paragraph naming commit, machine, versions and date."""
    vers = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    return (f"Commit `{info['commit']}`, {info['date']}, {info['machine']}, "
            f"Python {info['python']}; {vers}.\n")


def write_atomic(path: Path, text: str | bytes) -> None:
    """Write ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    if isinstance(text, bytes):
        tmp.write_bytes(text)
    else:
        tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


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
