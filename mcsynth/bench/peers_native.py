"""The native GR(1) peers gr1c and slugs, run as whole processes beside mcsynth.

gr1c (C, CUDD; tulip-control/gr1c) reads gr1c ``.spc`` and answers
``gr1c -r FILE`` with ``Realizable.`` (exit 0) or ``Not realizable.``
(exit 3).  slugs (C++, CUDD; VerifiableRobotics/slugs) reads ``.slugsin``;
without options it checks realizability only: ``slugs FILE`` answers
``RESULT: Specification is realizable.`` or ``... unrealizable.`` on
standard error.  Neither ships
with mcsynth: each is looked up in a folder the user names
(``--peer-dir``), then in ``$MCSYNTH_PEER_DIR``, then on ``PATH``; a peer
that is not found is reported as missing, never raised.

slugs' own ``.structuredslugs`` files go through slugs' compiler
(``StructuredSlugsParser/compiler.py``, Python 3) when it is found beside
the binary, so that slugs is timed on the bit-level text its users give
it; every other spec reaches the peers as mcsynth's export
(:func:`mcsynth.formats.gr1c.write_gr1c`, :func:`mcsynth.formats.slugs.write_slugsin`).

Each run is timed by the wall clock around the whole process (start-up
included), the same clock as :func:`run_mcsynth`, which times ``python -m
mcsynth synth -r FILE`` with its default engine.  A time-out kills the
process group the run started, so that no child outlives its cell.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["NATIVE_PEERS", "ProcessRun", "find_peer", "slugs_compiler", "peer_version",
           "run_process", "run_native", "run_mcsynth", "native_input", "peer_verdict",
           "best_of"]

NATIVE_PEERS: tuple[str, ...] = ("gr1c", "slugs")

# what each peer reads, by file suffix
_SUFFIX = {"gr1c": ".spc", "slugs": ".slugsin"}


@dataclass(frozen=True)
class ProcessRun:
    """One whole process: ``verdict`` is realizable / unrealizable / timeout / error."""

    verdict: str
    seconds: float          # wall clock, process start to exit
    detail: str = ""


def find_peer(name: str, peer_dir: Path | None = None) -> Path | None:
    """The executable of peer ``name``: in ``peer_dir``, ``$MCSYNTH_PEER_DIR``, or on PATH."""
    folders = [peer_dir] if peer_dir is not None else []
    env = os.environ.get("MCSYNTH_PEER_DIR")
    if env:
        folders.append(Path(env))
    for d in folders:
        p = Path(d) / name
        if p.is_file() and os.access(p, os.X_OK):
            return p.resolve()
    found = shutil.which(name)
    return Path(found).resolve() if found else None


def slugs_compiler(slugs: Path | None) -> Path | None:
    """slugs' ``StructuredSlugsParser/compiler.py`` beside the binary or its source tree."""
    if slugs is None:
        return None
    for base in (slugs.parent, slugs.parent.parent / "tools", slugs.parent.parent.parent / "tools"):
        p = base / "StructuredSlugsParser" / "compiler.py"
        if p.is_file():
            return p
    return None


def peer_version(name: str, path: Path) -> str:
    """The version the peer reports (gr1c ``-V``), or the binary's path where it has none."""
    if name == "gr1c":
        try:
            out = subprocess.run([str(path), "-V"], capture_output=True, text=True, timeout=10)
            line = (out.stdout or out.stderr).strip().splitlines()
            if line:
                return line[0].strip()
        except (OSError, subprocess.TimeoutExpired):
            pass
    return str(path)


def run_process(cmd: Sequence[str], timeout: float) -> tuple[int | None, str, str, float]:
    """Run ``cmd`` in its own process group: ``(returncode, stdout, stderr, wall seconds)``.

    ``returncode`` is None on a time-out, after the whole group is killed.
    """
    t0 = time.perf_counter()
    proc = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.communicate()
        return None, "", "", time.perf_counter() - t0
    return proc.returncode, out, err, time.perf_counter() - t0


def peer_verdict(name: str, returncode: int | None, out: str, err: str) -> tuple[str, str]:
    """``(verdict, detail)`` from a peer's exit code and output."""
    if returncode is None:
        return "timeout", ""
    text = out + "\n" + err
    if name == "gr1c":
        if returncode == 0 and "Realizable." in out and "Not realizable." not in out:
            return "realizable", ""
        if returncode == 3 and "Not realizable." in out:
            return "unrealizable", ""
    elif name == "slugs" and returncode == 0:
        if "RESULT: Specification is realizable." in err:
            return "realizable", ""
        if "RESULT: Specification is unrealizable." in err:
            return "unrealizable", ""
    last = [ln for ln in text.strip().splitlines() if ln.strip()][-3:]
    return "error", f"exit {returncode}: " + " / ".join(last)[-300:]


def run_native(name: str, exe: Path, path: Path, timeout: float) -> ProcessRun:
    """One realizability run of peer ``name`` (at ``exe``) on its input file ``path``."""
    # slugs without options decides realizability and builds no strategy
    cmd = [str(exe), "-r", str(path)] if name == "gr1c" else [str(exe), str(path)]
    try:
        rc, out, err, wall = run_process(cmd, timeout)
    except OSError as e:
        return ProcessRun("error", 0.0, f"cannot run {exe}: {e.strerror or e}")
    verdict, detail = peer_verdict(name, rc, out, err)
    return ProcessRun(verdict, wall, detail)


def run_mcsynth(path: Path, timeout: float, init: str | None = None) -> ProcessRun:
    """``python -m mcsynth synth -r FILE`` (default engine) as a whole process."""
    cmd = [sys.executable, "-m", "mcsynth", "synth", "-r", str(path)]
    if init:
        cmd += ["--init", init]
    rc, out, err, wall = run_process(cmd, timeout)
    if rc is None:
        return ProcessRun("timeout", wall)
    if rc == 0:
        return ProcessRun("realizable", wall)
    if rc == 3:
        return ProcessRun("unrealizable", wall)
    verdict = "timeout" if rc == 4 else "error"
    return ProcessRun(verdict, wall, f"exit {rc}: {(err or out).strip()[-300:]}")


def best_of(run: Callable[[], ProcessRun], repeat: int, below: float) -> ProcessRun:
    """The fastest of up to ``repeat`` runs; a run over ``below`` s or without a verdict stops."""
    best: ProcessRun | None = None
    for _ in range(max(repeat, 1)):
        r = run()
        if r.verdict not in ("realizable", "unrealizable"):
            return best or r
        if best is None or r.seconds < best.seconds:
            best = r
        if r.seconds > below:
            break
    assert best is not None
    return best


def native_input(name: str, source: Path | None, spec_text: Callable[[], str],
                 folder: Path, compiler: Path | None = None, timeout: float = 120.0) -> Path:
    """The file peer ``name`` reads for a spec, written into ``folder`` when needed.

    ``source`` is the spec's own file where it has one: read as it is when it
    is already in the peer's format, compiled by slugs' ``compiler`` when it
    is slugs' structured format; otherwise ``spec_text()`` (mcsynth's export)
    is written.  Raises :class:`McsynthError` when slugs' compiler fails.
    """
    from mcsynth.atomic import write_text
    from mcsynth.errors import McsynthError
    if source is not None and source.suffix == _SUFFIX[name]:
        return source
    out = folder / f"{name}{_SUFFIX[name]}"
    if name == "slugs" and source is not None and source.suffix == ".structuredslugs" \
            and compiler is not None:
        rc, text, err, _ = run_process([sys.executable, str(compiler), str(source)], timeout)
        if rc != 0 or not text.strip():
            raise McsynthError(f"slugs' compiler failed on {source.name}: "
                               f"{(err or 'time-out').strip()[-200:]}")
        write_text(out, text)
        return out
    write_text(out, spec_text())
    return out
