"""Peer GR(1) tools installable from PyPI, run beside mcsynth for comparison.

Each peer lives in its own virtual environment (created on first use under
a cache folder) and runs as a separate process per spec with a time-out,
so that its crash, memory use or time-out cannot disturb the measurement
of mcsynth's engines.  Peers:

* ``omega`` (BDDs through ``dd``; Filippidis et al.), fed a JSON game whose
  formulas are printed in omega's TLA+ syntax by :func:`to_omega`;
* ``gr1py`` (enumerative, pure Python; Livingston), fed gr1c ``.spc`` text.

Times are taken inside the peer's process by its script in
``peer_scripts/`` (spec file read to verdict, after imports and a warm-up
on a tiny spec), so interpreter start-up and import time -- about a
quarter of a second for omega -- are not charged to the peer; the peers
run with a fixed ``PYTHONHASHSEED`` so that their results repeat.

A verdict that disagrees with mcsynth's is reported by the caller as a
failure of the run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["PEERS", "PEER_HASH_SEED", "PeerResult", "peer_python", "run_peer", "to_omega"]

PEERS: dict[str, list[str]] = {
    "omega": ["omega==0.4.0", "dd>=0.6"],
    "gr1py": ["gr1py==0.3.1"],
}

_SCRIPTS = Path(__file__).resolve().parent / "peer_scripts"


@dataclass(frozen=True)
class PeerResult:
    """One peer run: ``verdict`` is realizable / unrealizable / timeout / error."""

    peer: str
    verdict: str
    seconds: float
    detail: str = ""
    strategy_states: int | None = None
    parse_seconds: float | None = None   # the part of ``seconds`` the peer spent parsing text


def _cache_dir() -> Path:
    base = os.environ.get("MCSYNTH_PEER_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "mcsynth", "peers")
    return Path(base)


def peer_python(peer: str) -> Path:
    """The interpreter of ``peer``'s virtual environment, created if missing."""
    if peer not in PEERS:
        raise McsynthError(f'unknown peer "{peer}", the peers are: {", ".join(PEERS)}')
    venv = _cache_dir() / peer
    py = venv / "bin" / "python"
    marker = venv / ".installed"
    if marker.exists() and py.exists():
        return py
    venv.parent.mkdir(parents=True, exist_ok=True)
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True,
                       capture_output=True, text=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                        *PEERS[peer]], check=True, capture_output=True, text=True, timeout=900)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as e:
        out = getattr(e, "stderr", "") or ""
        raise McsynthError(f"could not install peer {peer}: {out.strip()[-300:]}") from None
    marker.write_text("ok\n")
    return py


def _tla(f: Formula, variables: dict[str, Variable], enum_dom: Any = None) -> str:
    """``f`` in omega's TLA+ syntax (enums as their integer codes)."""
    if isinstance(f, Const):
        v = f.value
        if isinstance(v, bool):
            return "TRUE" if v else "FALSE"
        if isinstance(v, str):
            return str(enum_dom.values.index(v)) if enum_dom is not None else "0"
        return str(v) if v >= 0 else f"({v})"
    if isinstance(f, Name):
        return f.name + ("'" if f.primed else "")
    op, args = f.op, f.args
    if op in ("=", "!="):
        dom = None
        for a in args:
            if isinstance(a, Name) and variables[a.name].domain.is_enum:
                dom = variables[a.name].domain
        l, r = (_tla(a, variables, dom) for a in args)
        return f"({l} {'=' if op == '=' else '#'} {r})"
    s = [_tla(a, variables) for a in args]
    if op == "!":
        return f"(~ {s[0]})"
    if op in ("&", "|"):
        return "(" + (r" /\ " if op == "&" else r" \/ ").join(s) + ")"
    if op == "->":
        return f"({s[0]} => {s[1]})"
    if op == "<->":
        return f"({s[0]} <=> {s[1]})"
    if op == "^":
        return f"(~ ({s[0]} <=> {s[1]}))"
    if op in ("<", "<=", ">", ">=", "+", "-", "*", "/", "%"):
        return f"({s[0]} {op} {s[1]})"
    if op == "neg":
        return f"(0 - {s[0]})"
    if op == "ite":
        return f"(({s[0]} => {s[1]}) /\\ (~ {s[0]} => {s[2]}))"
    raise McsynthError(f"omega export: unsupported operator {op}")


def _conj_tla(clauses: tuple[Clause, ...], variables: dict[str, Variable]) -> str:
    if not clauses:
        return "TRUE"
    return r" /\ ".join(_tla(c.formula, variables) for c in clauses)


def to_omega(spec: GR1Spec) -> dict[str, Any]:
    """The JSON game that ``peer_scripts/omega_run.py`` reads."""
    variables = {v.name: v for v in spec.variables}
    decl: dict[str, Any] = {}
    for v in spec.variables:
        d = v.domain
        decl[v.name] = "bool" if d.is_bool else [d.lo, d.hi]
    # omega's actions must keep integers in range themselves
    env_ranges = [c for v in spec.inputs if not v.domain.is_bool
                  for c in (f"({v.name}' >= {v.domain.lo})", f"({v.name}' <= {v.domain.hi})")]
    sys_ranges = [c for v in spec.outputs if not v.domain.is_bool
                  for c in (f"({v.name}' >= {v.domain.lo})", f"({v.name}' <= {v.domain.hi})")]
    env_action = r" /\ ".join([_conj_tla(spec.env_safety, variables)] + env_ranges)
    sys_action = r" /\ ".join([_conj_tla(spec.sys_safety, variables)] + sys_ranges)
    env_init_r = [f"({v.name} >= {v.domain.lo}) /\\ ({v.name} <= {v.domain.hi})"
                  for v in spec.inputs if not v.domain.is_bool]
    sys_init_r = [f"({v.name} >= {v.domain.lo}) /\\ ({v.name} <= {v.domain.hi})"
                  for v in spec.outputs if not v.domain.is_bool]
    return {
        "vars": decl,
        "env": [v.name for v in spec.inputs],
        "sys": [v.name for v in spec.outputs],
        "env_init": r" /\ ".join([_conj_tla(spec.env_init, variables)] + env_init_r),
        "sys_init": r" /\ ".join([_conj_tla(spec.sys_init, variables)] + sys_init_r),
        "env_action": env_action,
        "sys_action": sys_action,
        "env_justice": [_tla(c.formula, variables) for c in spec.env_justice],
        "sys_justice": [_tla(c.formula, variables) for c in spec.sys_justice],
    }


# a fixed hash seed: omega's strategy enumeration walks Python sets of variable
# names, so the order it visits and picks states in -- and with it the number of
# states it enumerates -- may change with Python's string hashing from run to run
PEER_HASH_SEED = "0"


def run_peer(peer: str, spec: GR1Spec, timeout: float = 600.0,
             strategy: bool = False) -> PeerResult:
    """Run ``peer`` on ``spec`` in its own process; never raises for the peer's failures.

    ``PeerResult.seconds`` is the time the peer's script measures in its own
    process: from reading the spec file to the verdict, after its imports
    and a warm-up run on a tiny spec (see ``peer_scripts/``); the wall time
    of the whole process is in ``detail``.  With ``strategy`` (omega only)
    the peer also enumerates its strategy and ``PeerResult.strategy_states``
    holds its number of states.
    """
    py = peer_python(peer)
    env = dict(os.environ, PYTHONHASHSEED=PEER_HASH_SEED)
    with tempfile.TemporaryDirectory(prefix=f"mcsynth-{peer}-") as tmp:
        if peer == "omega":
            path = Path(tmp) / "game.json"
            path.write_text(json.dumps(to_omega(spec)), encoding="utf-8")
            cmd = [str(py), str(_SCRIPTS / "omega_run.py"), str(path)]
            if strategy:
                cmd.append("--strategy")
        else:
            from mcsynth.formats.gr1c_writer import write_gr1c
            path = Path(tmp) / "spec.spc"
            path.write_text(write_gr1c(spec), encoding="utf-8")
            cmd = [str(py), str(_SCRIPTS / "gr1py_run.py"), str(path)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return PeerResult(peer, "timeout", time.perf_counter() - t0)
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return PeerResult(peer, "error", wall, (proc.stderr or proc.stdout).strip()[-400:])
    out = proc.stdout.strip()
    try:
        data = json.loads(out.splitlines()[-1])
    except (ValueError, IndexError):
        return PeerResult(peer, "error", wall, out[-400:])
    verdict = "realizable" if data["realizable"] else "unrealizable"
    detail = f"process {wall:.3f}s"
    if "solve_seconds" in data:
        detail += f", fixpoint {data['solve_seconds']:.3f}s"
    return PeerResult(peer, verdict, float(data["seconds"]), detail, data.get("strategy_states"),
                      data.get("parse_seconds"))
