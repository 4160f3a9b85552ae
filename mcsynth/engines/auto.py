"""The ``auto`` engine: choose an engine from cheap measurements of the spec, or race two.

The explicit engine enumerates the reachable game and is the fastest on
small state spaces (the paper's family, most hand-written specs); the
``bdd`` engine never enumerates and takes specs whose state space is far
beyond any table (the Spectra benchmarks, gr1c's large arbiters and lifts).
Between the two sizes neither measurement tells which one wins, so both
run, each in a forked process of its own, and the first definite answer is
taken; the other process is killed.

The measurements cost no solving: the number of valuations of the
variables (the product of the domain sizes, in Python integers, so never
an overflow) and whether the explicit engine's 64-bit state codes can hold
the inputs and the outputs at all.

Every strategy the chosen engine returns has passed
:func:`mcsynth.strategy.verify.verify` in the process that built it (the
engines never return one that has not), so a raced answer is a verified
one.  The answer's ``stats`` say which engine answered and why
(``engine_choice``).
"""

from __future__ import annotations

import math
import pickle
import time
from dataclasses import dataclass
from typing import Any

from mcsynth import limits
from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.errors import McsynthError
from mcsynth.logic.spec import GR1Spec

__all__ = ["AutoEngine", "ENGINE", "Measure", "Choice", "measure", "choose",
           "EXPLICIT_BITS", "CODE_BITS", "race"]

# state spaces of at most 2^EXPLICIT_BITS valuations are enumerated: explicit alone
EXPLICIT_BITS = 16
# the explicit engine's state codes are int64: inputs or outputs past 2^CODE_BITS do not fit
CODE_BITS = 62
# how often a race looks at its processes' memory (seconds)
_POLL = 0.05


@dataclass(frozen=True)
class Measure:
    """Sizes of a spec read off its declarations: no solving, no enumeration."""

    inputs: int           # valuations of the inputs
    outputs: int          # valuations of the outputs
    bits: int             # bits of one state in the symbolic engine's encoding

    @property
    def space(self) -> int:
        """Valuations of all the variables (the explicit engine's state space)."""
        return self.inputs * self.outputs

    @property
    def log2_space(self) -> float:
        return math.log2(self.space) if self.space > 0 else 0.0


@dataclass(frozen=True)
class Choice:
    """The engines to run (one, or two to race) and the reason, for the report."""

    engines: tuple[str, ...]
    why: str


def measure(spec: GR1Spec) -> Measure:
    """The sizes of ``spec`` that :func:`choose` decides from."""
    xs = ys = 1
    for v in spec.inputs:
        xs *= v.domain.size
    for v in spec.outputs:
        ys *= v.domain.size
    return Measure(xs, ys, sum(v.domain.bits for v in spec.variables))


def _pow2(x: float) -> str:
    return f"2^{x:.0f}" if x >= 10 else f"{2 ** x:.0f}"


def choose(spec: GR1Spec, *, explicit_bits: int = EXPLICIT_BITS) -> Choice:
    """Which engine(s) ``auto`` runs on ``spec``, and why (one line for the report)."""
    m = measure(spec)
    size = f"{_pow2(m.log2_space)} states"
    if m.space <= 1 << explicit_bits:
        return Choice(("explicit",), f"auto: {size}, within the explicit limit "
                                     f"{_pow2(explicit_bits)}")
    if m.inputs >= 1 << CODE_BITS or m.outputs >= 1 << CODE_BITS:
        side = "inputs" if m.inputs >= 1 << CODE_BITS else "outputs"
        return Choice(("bdd",), f"auto: {size}; the {side} alone exceed the explicit "
                                f"engine's 64-bit state codes")
    return Choice(("explicit", "bdd"), f"auto: {size}, over the explicit limit "
                                       f"{_pow2(explicit_bits)}: explicit and bdd raced")


def _memory_budget() -> int:
    """The bytes the racing processes may hold together: 80 % of the process's budget
    (:mod:`mcsynth.limits`, ``--memory``; half the physical memory by default), so that
    the race drops its larger engine before the command's supervisor, which warns at
    85 % and stops the whole run at 100 %, has to act."""
    return int(0.8 * (limits.current().memory or limits.default_budget()))


def _child(conn: Any, name: str, spec: GR1Spec, init: InitSemantics, strategy: bool,
           timeout: float | None) -> None:
    """Run engine ``name`` and send ``("ok", Result)`` or ``("error", message)`` as pickle."""
    from mcsynth.synthesis.registry import get_engine
    try:
        r = get_engine(name).synthesize(spec, init=init, strategy=strategy, timeout=timeout)
        try:
            data = pickle.dumps(("ok", r), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:      # an engine's counterstrategy object that does not pickle
            r.counterstrategy = None
            data = pickle.dumps(("ok", r), protocol=pickle.HIGHEST_PROTOCOL)
    except McsynthError as e:
        data = pickle.dumps(("error", e.message))
    except MemoryError:
        data = pickle.dumps(("error", f"the {name} engine ran out of memory"))
    except Exception as e:           # an engine bug: reported, the other engine may answer
        data = pickle.dumps(("error", f"the {name} engine failed: {type(e).__name__}: {e}"))
    try:
        conn.send_bytes(data)
    finally:
        conn.close()


def race(spec: GR1Spec, engines: tuple[str, ...], *, init: InitSemantics, strategy: bool,
         timeout: float | None, memory: int | None = None
         ) -> tuple[Result | None, list[tuple[str, str]]]:
    """Run ``engines`` in forked processes; the first definite (verified) answer wins.

    Returns the winner's result (None if none answered) and ``(kind,
    note)`` pairs for the others: ``error`` (the engine refused the spec or
    failed), ``unknown`` (its own timeout, the race's timeout, or a process
    killed because the processes together passed the ``memory`` budget: the
    largest one is killed, the others go on).  Every process still running
    at the end is killed.
    """
    # imported here: a spec that goes to one engine runs no race (start-up, issue 19)
    import multiprocessing
    import multiprocessing.connection
    ctx = multiprocessing.get_context("fork")
    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    procs: dict[Any, tuple[str, Any]] = {}
    for name in engines:
        recv, send = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_child, args=(send, name, spec, init, strategy, timeout),
                        daemon=True, name=f"mcsynth-{name}")
        p.start()
        send.close()
        procs[recv] = (name, p)
    notes: list[tuple[str, str]] = []
    winner: Result | None = None
    try:
        while procs and winner is None:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                notes.append(("unknown", "no engine answered within the timeout"))
                break
            ready = multiprocessing.connection.wait(
                list(procs), timeout=_POLL if left is None else min(_POLL, left))
            for got_conn in ready:
                conn: Any = got_conn
                name, p = procs.pop(conn)
                try:
                    kind, got = pickle.loads(conn.recv_bytes())
                except (EOFError, OSError, pickle.UnpicklingError):
                    p.join(1)
                    kind, got = "error", f"the {name} process died (exit code {p.exitcode})"
                conn.close()
                p.join(5)
                if kind == "ok" and got.status is not Status.UNKNOWN and winner is None:
                    winner = got
                elif kind == "ok":
                    notes.append(("unknown", f"{name}: {got.reason or got.status.value}"))
                else:
                    notes.append(("error", f"{name}: {got}"))
            if memory is not None and winner is None and len(procs) > 1:
                sizes = {conn: limits.rss(p.pid) for conn, (_, p) in procs.items() if p.pid}
                if sum(sizes.values()) > memory:
                    big = max(sizes, key=lambda c: sizes[c])
                    name, p = procs.pop(big)
                    p.kill()
                    p.join(5)
                    big.close()
                    notes.append(("unknown", f"{name}: stopped, the engines together passed "
                                             f"the memory budget of {memory >> 20} MB"))
    finally:
        for conn, (_, p) in procs.items():
            p.kill()
            p.join(5)
            conn.close()
    return winner, notes


class AutoEngine:
    """The portfolio engine (see module docstring)."""

    name = "auto"

    def __init__(self, explicit_bits: int = EXPLICIT_BITS) -> None:
        self.explicit_bits = explicit_bits

    def synthesize(self, spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        from mcsynth.synthesis.registry import get_engine
        t0 = time.perf_counter()
        choice = choose(spec, explicit_bits=self.explicit_bits)
        if len(choice.engines) == 1:
            r = get_engine(choice.engines[0]).synthesize(spec, init=init, strategy=strategy,
                                                        timeout=timeout, progress=progress)
            r.stats["engine_choice"] = choice.why
            return r
        winner, notes = race(spec, choice.engines, init=init, strategy=strategy,
                             timeout=timeout, memory=_memory_budget())
        seconds = time.perf_counter() - t0
        if winner is None:
            if notes and all(kind == "error" for kind, _ in notes):
                # every engine refused the spec: the refusal is the answer (bad input)
                raise McsynthError("; ".join(text for _, text in notes))
            return Result(Status.UNKNOWN, self.name, reason="; ".join(t for _, t in notes),
                          stats={"seconds": seconds, "timeout": timeout,
                                 "engine_choice": choice.why})
        winner.stats["engine_choice"] = f"{choice.why}; {winner.engine} answered first"
        winner.stats["seconds"] = seconds
        return winner


ENGINE = AutoEngine()
