"""Re-verification of a strategy by SPIN, a model checker from outside the project.

:func:`check_with_spin` writes the closed loop of a Mealy machine and the
spec's GR(1) property as Promela (:func:`mcsynth.formats.promela.write_promela`)
in a temporary folder, then runs the SPIN tool chain there::

    spin -a model.pml                      # the verifier's C source, pan.c
    gcc -O0|-O2 -DNOREDUCE -DCOLLAPSE ... -o pan pan.c [mc_tables.c]
    ./pan -a -m<depth> -w<hash bits>       # acceptance-cycle search

and reads pan's report: ``errors: 0`` on a complete search is *holds*, any
error (an acceptance cycle is a run that satisfies the assumptions and
breaks a guarantee) is *fails*; a search cut short (depth, memory, time) is
*unknown*.  The verdict is SPIN's alone: nothing of mcsynth's own model
checker takes part.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError
from mcsynth.formats.promela import MODEL, TABLES, promela_files
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["SpinVerdict", "check_with_spin", "spin_available", "parse_pan"]

SpinStatus = Literal["holds", "fails", "unknown"]

# pan's search depth bound and hash table (2^bits slots); the state stack grows on demand
_DEPTH = 1_000_000
_HASH_BITS = 22
# pan's memory bound (-DMEMLIM, MB): pan takes memory as it needs it, so a high bound
# costs nothing on small machines; the robot machines of Table 1's 25-cell rows need
# more than 1 GB
MEMORY_MB = 4096
# nodes times input valuations past which pan is compiled optimized: -O2 costs
# about 4 s more of gcc and halves the search (1e6 states: 9.9 -> 5.3 s)
_OPTIMIZE_FROM = 200_000


@dataclass(frozen=True)
class SpinVerdict:
    """SPIN's answer: ``status``, pan's numbers and, on failure, its error line."""

    status: SpinStatus
    message: str
    states: int | None = None
    transitions: int | None = None
    depth: int | None = None
    errors: int | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    version: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "holds"

    def to_json(self) -> dict[str, Any]:
        return {"status": self.status, "message": self.message, "states": self.states,
                "transitions": self.transitions, "depth": self.depth, "errors": self.errors,
                "seconds": dict(self.seconds), "version": self.version}


def spin_available() -> bool:
    """Whether ``spin`` and a C compiler are on PATH."""
    return shutil.which("spin") is not None and shutil.which("gcc") is not None


def parse_pan(text: str) -> SpinVerdict:
    """The verdict in pan's report ``text`` (see module docstring)."""
    def num(pattern: str) -> int | None:
        m = re.search(pattern, text)
        return int(m.group(1)) if m else None

    errors = num(r"errors:\s*(\d+)")
    states = num(r"(\d+) states, stored")
    trans = num(r"(\d+) transitions")
    depth = num(r"depth reached (\d+)")
    if "max search depth too small" in text:
        return SpinVerdict("unknown", "pan: the search depth bound was reached",
                           states, trans, depth, errors)
    if re.search(r"out of memory|memory limit|MEMLIM bound", text, re.I):
        return SpinVerdict("unknown", "pan: out of memory (the search was cut short)",
                           states, trans, depth, errors)
    if errors is None:
        last = next((ln for ln in reversed(text.splitlines()) if ln.strip()), "no output")
        return SpinVerdict("unknown", f"pan gave no verdict: {last.strip()}")
    if errors == 0 and "Search not completed" in text:
        # pan prints "errors: 0" on any search it stopped early: that proves nothing
        return SpinVerdict("unknown", "pan: the search was not completed", states, trans,
                           depth, errors)
    if errors == 0:
        return SpinVerdict("holds", f"errors: 0 ({states} states)", states, trans, depth, 0)
    err = re.search(r"^pan:\d*:?\s*(.+)$", text, re.M)
    what = err.group(1).strip() if err else "error"
    return SpinVerdict("fails", f"{what}; errors: {errors}", states, trans, depth, errors)


def _run(cmd: list[str], cwd: Path, timeout: float | None, what: str) -> str:
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError:
        raise McsynthError(f"{cmd[0]} is not on PATH (Debian: apt-get install spin gcc)") from None
    if p.returncode != 0 and what != "pan":
        tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
        raise McsynthError(f"{what} failed: " + " / ".join(tail))
    return p.stdout + p.stderr


def check_with_spin(mealy: Mealy, spec: GR1Spec,
                    init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT, *,
                    timeout: float | None = 600.0, memory_mb: int = MEMORY_MB,
                    keep: str | Path | None = None, c_table: bool | None = None) -> SpinVerdict:
    """SPIN's verdict on ``mealy`` against ``spec`` (see module docstring).

    ``timeout`` bounds the whole tool chain (an expired one is *unknown*),
    ``memory_mb`` pan's memory; ``keep`` names a folder that receives the
    model (``model.pml``, with ``mc_tables.c`` when the answers are C tables)
    and pan's report (``pan.out``) for a reader;
    ``c_table`` is passed to :func:`~mcsynth.formats.promela.write_promela`.
    """
    if not spin_available():
        raise McsynthError("spin and gcc must be on PATH to check with SPIN "
                           "(Debian: apt-get install spin gcc)")
    files = promela_files(mealy, spec, init, c_table=c_table)
    width = 1
    for var in mealy.inputs:
        width *= var.domain.size
    opt = "-O2" if mealy.n_nodes * width > _OPTIMIZE_FROM else "-O0"
    t_end = None if timeout is None else time.monotonic() + timeout
    secs: dict[str, float] = {}

    def left() -> float | None:
        return None if t_end is None else max(t_end - time.monotonic(), 0.01)

    with tempfile.TemporaryDirectory(prefix="mcsynth-spin-") as tmp:
        d = Path(tmp)
        for name, body in files.items():
            (d / name).write_text(body, encoding="utf-8")
        try:
            t0 = time.perf_counter()
            version = _run(["spin", "-V"], d, left(), "spin -V").strip()
            _run(["spin", "-a", MODEL], d, left(), "spin -a")
            t1 = time.perf_counter()
            secs["spin"] = t1 - t0
            _run(["gcc", opt, "-w", "-DNOREDUCE", "-DCOLLAPSE", f"-DMEMLIM={int(memory_mb)}",
                  "-o", "pan", "pan.c"] + ([TABLES] if TABLES in files else []), d, left(), "gcc")
            t2 = time.perf_counter()
            secs["gcc"] = t2 - t1
            report = _run(["./pan", "-a", f"-m{_DEPTH}", f"-w{_HASH_BITS}"], d, left(), "pan")
            secs["pan"] = time.perf_counter() - t2
        except subprocess.TimeoutExpired:
            return SpinVerdict("unknown", f"SPIN did not finish within {timeout:g} s",
                               seconds=secs)
        if keep is not None:
            k = Path(keep)
            k.mkdir(parents=True, exist_ok=True)
            for name, body in list(files.items()) + [("pan.out", report)]:
                tmp_file = k / f".{name}.tmp{os.getpid()}"
                tmp_file.write_text(body, encoding="utf-8")
                os.replace(tmp_file, k / name)
    v = parse_pan(report)
    return SpinVerdict(v.status, v.message, v.states, v.transitions, v.depth, v.errors,
                       secs, version)
