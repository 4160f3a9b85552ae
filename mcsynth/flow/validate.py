"""Validation by simulation of every admissible initial condition (step 7 of the flow).

The paper (section 5.3) validates the composition of the solutions of the
sub-problems -- the robots' controllers (C_R), the world model (C_E) and the
task allocation (C_M) -- by simulating it "for all the possible combination
of initial conditions admissible according to the system contract": every
combination of the robots' admissible initial cells except those with two
robots in one cell (C_S's initial assumption).  The composition passes only
if no run violates C_S: no collision, every target reached (in order: the
scheduler releases a target only after its predecessors), deadlines met,
no deadlock or livelock (a repeated global state before the mission is
complete).

On failure the shortest failing run is replayed and explained
(:class:`Failure`): the step-aligned trace, the C_S clause it violates
(evaluated on the trace, with its label and location from the generated
C_S) and the *blame*: which sub-contract's assumption the composition broke
-- a robot's C_R assumed the neighbour cell free but another robot was
there (or, within the step, was entering it: the world model reads a cell
claimed by a robot listed earlier as occupied, see
:mod:`mcsynth.flow.simulate`); a robust C_R assumed a blocked cell is
eventually freed but the other robot never left; a robot that entered a
cell its sensor read occupied broke its own C_R guarantee (``obey_<dir>``),
which is the only way two robots can still collide; C_M assumed the travel
times of the (I, D, T) triples but the robots were delayed.

Each failure is named for what it is (``Failure.kind``): ``assumption``
(a robot's machine met an input its C_R does not assume: with the paper's
C_R, a robot beside it), ``deadlock`` / ``livelock`` (a repeated global
state), ``collision``, ``deadline`` (with the step the task is reached at,
following the run on past the deadline when needed), ``order``,
``obstacle``.  The blame names the robot that could not make progress (one
on its way to a released task, never a parked robot merely in the way),
the cell it wanted, the robot in that cell, the step and the clause
(:class:`Blame`; :mod:`mcsynth.flow.progress` reads the wanted cells off
the trace).

Scale-out (issue 10): the admissible initial conditions are enumerated in
a fixed order (the row-major product of each robot's sorted admissible
cells, minus the combinations with two robots in one cell) and cut into
contiguous ranges of that order; each range is simulated by the picklable
module-level :func:`validate_chunk` on an executor of
:mod:`mcsynth.parallel` (in-process, a process pool or Dask), the composed
system travelling once per worker.  The merge is a pure function of the
chunk results in chunk order -- totals, counts per outcome, the first
failing initial condition in enumeration order and the shortest failing
run (ties: the first in enumeration order) -- so the verdict and the
counterexample do not depend on the executor, the chunking or the number
of workers.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.errors import TimeoutExpired
from mcsynth.parallel import ExecutorSpec, chunk_ranges, map_chunks
from mcsynth.flow.progress import on_way, progressing, waits, wanted_move
from mcsynth.flow.simulate import DIRS, BatchResult, ComposedSystem, Status, Trace, run_batch, run_trace
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.printer import format_formula, gc_paused
from mcsynth.logic.spec import Clause, Contract

__all__ = ["Blame", "Failure", "Validation", "admissible_initial_conditions", "count_initial_conditions",
           "validate", "explain", "trace_rows", "KIND", "ValidationInput", "ChunkResult",
           "validate_chunk", "initial_conditions_in", "validation_chunks", "CHUNK_SIZE"]

CHUNK_SIZE = 65_536
"""Admissible initial conditions per chunk (a chunk then runs for about half a second)."""

KIND = {
    Status.COLLISION: "collision", Status.ASSUMPTION: "assumption", Status.OBSTACLE: "obstacle",
    Status.ORDER: "order", Status.DEADLINE: "deadline", Status.CYCLE: "deadlock",
    Status.HORIZON: "livelock", Status.OK: "ok",
}


@dataclass(frozen=True)
class Blame:
    """The sub-contract whose assumption (or guarantee) the composition broke."""

    contract: str
    side: str                      # "assumption" or "guarantee"
    message: str
    clause: Clause | None = None
    clause_text: str = ""
    # who could not make progress, the cell it wanted (or the task's cell), the robot in
    # the way and the step; None where the failure has none
    robot: str | None = None
    cell: int | None = None
    other: str | None = None
    step: int | None = None

    def to_json(self) -> dict[str, Any]:
        return {"contract": self.contract, "side": self.side, "message": self.message,
                "clause": self.clause_text or None,
                "where": self.clause.describe() if self.clause is not None else None,
                "robot": self.robot, "cell": self.cell, "other": self.other, "step": self.step}


@dataclass(frozen=True)
class Failure:
    """The shortest failing run, explained."""

    kind: str                      # collision, assumption, deadlock, livelock, deadline, order, obstacle
    step: int
    initial: tuple[int, ...]
    message: str
    violated: Clause | None
    violated_text: str
    blame: Blame
    trace: Trace = field(repr=False)
    failing_runs: int = 0

    def to_json(self, robots: Sequence[str], tasks: Sequence[str]) -> dict[str, Any]:
        return {
            "kind": self.kind, "step": self.step,
            "initial": {r: int(c) for r, c in zip(robots, self.initial)},
            "message": self.message,
            "violated_clause": self.violated_text or None,
            "violated_where": self.violated.describe() if self.violated is not None else None,
            "blame": self.blame.to_json(),
            "failing_runs": self.failing_runs,
            "loop_start": self.trace.loop_start if self.trace.loop_start >= 0 else None,
            "trace": trace_rows(self.trace, robots, tasks),
        }


@dataclass(frozen=True)
class Validation:
    """The verdict over every admissible initial condition."""

    passed: bool
    initial_conditions: int
    counts: Mapping[str, int]
    seconds: float
    failure: Failure | None
    worst_finish: Mapping[str, int]
    example: Trace | None = field(default=None, repr=False)   # a passing run, for the picture
    executor: str = "inprocess"
    chunks: int = 1
    # the first failing initial condition in enumeration order, its index and outcome
    first_failing: tuple[int, ...] | None = None
    first_failing_index: int = -1
    first_failing_kind: str = ""
    # the traffic rule the robots ran under (mcsynth.robots.traffic): priority make-way, lanes
    scheme: str = ""

    @property
    def rate(self) -> float:
        return self.initial_conditions / self.seconds if self.seconds > 0 else float("inf")

    def to_json(self, robots: Sequence[str], tasks: Sequence[str]) -> dict[str, Any]:
        return {"passed": self.passed, "initial_conditions": self.initial_conditions,
                "counts": dict(self.counts), "seconds": self.seconds,
                "initial_conditions_per_second": self.rate,
                "worst_finish": dict(self.worst_finish),
                "executor": self.executor, "chunks": self.chunks, "scheme": self.scheme,
                "first_failing": (
                    {"index": self.first_failing_index, "kind": self.first_failing_kind,
                     "initial": {r: int(c) for r, c in zip(robots, self.first_failing)}}
                    if self.first_failing is not None else None),
                "failure": self.failure.to_json(robots, tasks) if self.failure else None}


def count_initial_conditions(initial: Sequence[Sequence[int]]) -> int:
    """Closed form: combinations of distinct cells, by inclusion-exclusion over set partitions.

    For robots with admissible sets A_1..A_n, the number of injective choices
    is sum over set partitions P of the robots of
    prod_{B in P} (-1)^{|B|-1} (|B|-1)! |intersection of A_i, i in B|.
    Robots whose sets share no cell (directly or through other robots) never
    constrain each other, so the count is the product of that sum over the
    connected components of the "sets intersect" graph: a partition block
    spanning two components has an empty intersection and adds nothing.
    """
    sets = [frozenset(a) for a in initial]
    n = len(sets)
    comp = list(range(n))

    def root(i: int) -> int:
        while comp[i] != i:
            comp[i] = comp[comp[i]]
            i = comp[i]
        return i

    for i, j in itertools.combinations(range(n), 2):
        if sets[i] & sets[j]:
            comp[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return math.prod(_injective(sets, g) for g in groups.values())


def _injective(sets: Sequence[frozenset[int]], robots: list[int]) -> int:
    """The partition sum of :func:`count_initial_conditions` over ``robots``."""
    if len(robots) == 1:
        return len(sets[robots[0]])

    def partitions(items: list[int]) -> Any:
        if not items:
            yield []
            return
        first, rest = items[0], items[1:]
        for p in partitions(rest):
            for i in range(len(p)):
                yield p[:i] + [[first] + p[i]] + p[i + 1:]
            yield [[first]] + p

    total = 0
    for p in partitions(robots):
        term = 1
        for block in p:
            inter = frozenset.intersection(*(sets[i] for i in block))
            term *= (-1) ** (len(block) - 1) * math.factorial(len(block) - 1) * len(inter)
            if term == 0:
                break
        total += term
    return total


def admissible_initial_conditions(initial: Sequence[Sequence[int]]) -> np.ndarray:
    """Every combination of admissible initial cells with no two robots in one cell, (N, R)."""
    R = len(initial)
    if R == 0:
        return np.zeros((1, 0), dtype=np.int64)
    grids = np.meshgrid(*[np.asarray(sorted(set(a)), dtype=np.int64) for a in initial],
                        indexing="ij")
    ics = np.stack([g.reshape(-1) for g in grids], axis=1)
    ok = np.ones(ics.shape[0], dtype=bool)
    for i, j in itertools.combinations(range(R), 2):
        ok &= ics[:, i] != ics[:, j]
    return ics[ok]


@dataclass(frozen=True, eq=False)
class ValidationInput:
    """What every chunk needs, shipped once per worker: the system, the enumeration, the horizon."""

    system: ComposedSystem
    cells: tuple[tuple[int, ...], ...]   # each robot's admissible cells, sorted, distinct
    horizon: int

    @property
    def raw_size(self) -> int:
        """Size of the product of the admissible sets (before removing shared cells)."""
        return math.prod(len(c) for c in self.cells)


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """The outcome of one contiguous range of the enumeration (see :func:`validate_chunk`).

    Indices are local to the chunk's admissible initial conditions; the
    merge adds the chunk's offset (the counts of the chunks before it).
    """

    count: int
    status_counts: tuple[tuple[int, int], ...]     # (Status code, lanes)
    worst_finish: np.ndarray                       # (T,) -1 where never reached
    first: tuple[int, ...] | None                  # the chunk's first initial condition
    first_failing: int = -1
    first_failing_ic: tuple[int, ...] = ()
    first_failing_status: int = 0
    shortest: int = -1
    shortest_step: int = 0
    shortest_ic: tuple[int, ...] = ()
    failing: int = 0


def initial_conditions_in(cells: Sequence[Sequence[int]], start: int, stop: int) -> np.ndarray:
    """The admissible initial conditions among raw product indices ``start..stop-1``, (n, R).

    The product is row-major over each robot's sorted cells, as in
    :func:`admissible_initial_conditions`, so concatenating consecutive
    ranges gives exactly its rows, in its order.
    """
    R = len(cells)
    if R == 0:
        return np.zeros((max(0, stop - start), 0), dtype=np.int64)
    shape = tuple(len(c) for c in cells)
    idx = np.arange(start, stop, dtype=np.int64)
    coords = np.unravel_index(idx, shape)
    ics = np.empty((idx.shape[0], R), dtype=np.int64)
    for r in range(R):
        ics[:, r] = np.asarray(cells[r], dtype=np.int64)[coords[r]]
    ok = np.ones(ics.shape[0], dtype=bool)
    for i, j in itertools.combinations(range(R), 2):
        ok &= ics[:, i] != ics[:, j]
    return ics[ok]


def validate_chunk(inp: ValidationInput, rng: tuple[int, int]) -> ChunkResult:
    """Simulate the admissible initial conditions of raw product range ``rng``."""
    ics = initial_conditions_in(inp.cells, rng[0], rng[1])
    first = tuple(int(c) for c in ics[0]) if ics.shape[0] else None
    T = len(inp.system.schedule.tasks)
    if ics.shape[0] == 0:
        return ChunkResult(0, (), np.full(T, -1, dtype=np.int64), None)
    res, _ = run_batch(inp.system, ics, horizon=inp.horizon)
    codes, n = np.unique(res.status, return_counts=True)
    counts = tuple((int(c), int(k)) for c, k in zip(codes, n))
    failing = np.nonzero(res.status != Status.OK)[0]
    if failing.size == 0:
        return ChunkResult(int(ics.shape[0]), counts, res.worst_finish.copy(), first)
    f0 = int(failing[0])
    k = int(failing[np.argmin(res.step[failing])])
    return ChunkResult(int(ics.shape[0]), counts, res.worst_finish.copy(), first,
                       f0, tuple(int(c) for c in ics[f0]), int(res.status[f0]),
                       k, int(res.step[k]), tuple(int(c) for c in ics[k]), int(failing.size))


def validation_chunks(inp: ValidationInput, expected: int, chunk_size: int = CHUNK_SIZE
                      ) -> list[tuple[int, int]]:
    """Raw product ranges holding about ``chunk_size`` admissible initial conditions each."""
    n_chunks = max(1, math.ceil(expected / max(chunk_size, 1)))
    return chunk_ranges(inp.raw_size, n_chunks, min_chunk=1)


def _merge(parts: Sequence[ChunkResult]) -> tuple[int, dict[int, int], np.ndarray | None,
                                                  tuple[int, ...] | None, int, int,
                                                  tuple[int, ...] | None, int]:
    """In chunk order: total, counts per Status, worst finish, the first initial condition,
    the first failing one (global index, Status, cells) and the number of failing runs."""
    total, failing = 0, 0
    counts: dict[int, int] = {}
    worst: np.ndarray | None = None
    first: tuple[int, ...] | None = None
    ff_ic: tuple[int, ...] | None = None
    ff_index, ff_status = -1, 0
    for p in parts:
        if first is None and p.first is not None:
            first = p.first
        for c, k in p.status_counts:
            counts[c] = counts.get(c, 0) + k
        worst = p.worst_finish.copy() if worst is None else np.maximum(worst, p.worst_finish)
        if p.failing and ff_ic is None:
            ff_ic, ff_status = p.first_failing_ic, p.first_failing_status
            ff_index = total + p.first_failing
        failing += p.failing
        total += p.count
    return total, counts, worst, first, ff_index, ff_status, ff_ic, failing


def validate(system: ComposedSystem, initial: Sequence[Sequence[int]], *, horizon: int,
             robots: Sequence[str], contracts: Mapping[str, Contract] | None = None,
             planned: Mapping[str, int] | None = None,
             progress: Callable[[int, int], None] | None = None,
             timeout: float | None = None, executor: ExecutorSpec | None = None,
             chunk_size: int = CHUNK_SIZE,
             chunk_progress: Callable[[int, int], None] | None = None) -> Validation:
    """Simulate every admissible initial condition; explain the shortest failure.

    ``executor`` (default in-process) runs the chunks of about
    ``chunk_size`` initial conditions; ``local`` falls back to in-process
    when there are fewer than two chunks' worth (a process pool's start-up
    would cost more than it saves).  ``progress(done, total)`` counts
    initial conditions, ``chunk_progress(done, total)`` chunks.
    """
    with gc_paused():   # the explanation builds many small objects beside the flow's heap
        return _validate(system, initial, horizon, robots, contracts, planned, progress, timeout,
                         executor, chunk_size, chunk_progress)


def _validate(system: ComposedSystem, initial: Sequence[Sequence[int]], horizon: int,
              robots: Sequence[str], contracts: Mapping[str, Contract] | None,
              planned: Mapping[str, int] | None, progress: Callable[[int, int], None] | None,
              timeout: float | None, executor: ExecutorSpec | None, chunk_size: int,
              chunk_progress: Callable[[int, int], None] | None) -> Validation:
    t0 = time.perf_counter()
    deadline = None if timeout is None else time.monotonic() + timeout
    spec = executor or ExecutorSpec("inprocess")
    cells = tuple(tuple(sorted(set(int(c) for c in a))) for a in initial)
    inp = ValidationInput(system, cells, horizon)
    expected = count_initial_conditions(cells)
    chunks = validation_chunks(inp, expected, chunk_size) if expected > 0 else []
    if spec.kind == "local" and expected < 2 * chunk_size:
        spec = ExecutorSpec("inprocess")
    done = [0]

    def arrived(i: int, r: ChunkResult) -> None:
        done[0] += r.count
        if progress is not None:
            progress(done[0], expected)

    def chunk_note(d: int, total: int | None, what: str) -> None:
        if chunk_progress is not None:
            chunk_progress(d, total or 0)

    if progress is not None:
        progress(0, expected)
    parts = map_chunks(validate_chunk, chunks, spec, shared=inp, on_result=arrived,
                       progress=chunk_note,
                       timeout=None if deadline is None else max(deadline - time.monotonic(), 1e-3))
    total, codes, worst_arr, first, ff_index, ff_status, ff_ic, n_failing = _merge(parts)
    seconds = time.perf_counter() - t0
    tasks = system.schedule.tasks
    counts = {KIND.get(Status(c), Status(c).name.lower()): k for c, k in sorted(codes.items())}
    worst = ({t: int(v) for t, v in zip(tasks, worst_arr) if v >= 0}
             if worst_arr is not None else {})
    where = str(spec)
    if n_failing == 0:
        example = run_trace(system, list(first), horizon=horizon) \
            if first is not None else None
        return Validation(True, total, counts, seconds, None, worst, example, where, len(chunks),
                          scheme=scheme_of(system))
    if deadline is not None and time.monotonic() > deadline:
        raise TimeoutExpired("timeout during validation")
    shortest = min(((p.shortest_step, off + p.shortest, p.shortest_ic)
                    for p, off in zip(parts, itertools.accumulate([0] + [q.count for q in parts]))
                    if p.failing), key=lambda x: (x[0], x[1]))
    k_ic = shortest[2]
    tr = run_trace(system, list(k_ic), horizon=horizon)
    fail = explain(system, tr, k_ic, robots, contracts or {}, planned or {})
    fail = Failure(fail.kind, fail.step, fail.initial, fail.message, fail.violated, fail.violated_text,
                   fail.blame, fail.trace, n_failing)
    st = Status(ff_status)
    return Validation(False, total, counts, seconds, fail, worst, None, where, len(chunks),
                      ff_ic, ff_index, KIND.get(st, st.name.lower()), scheme_of(system))


def scheme_of(system: ComposedSystem) -> str:
    """The coordination scheme the composition runs (:func:`mcsynth.robots.traffic.scheme_name`)."""
    from mcsynth.robots.traffic import scheme_name
    asked = any(p.make_way_in >= 0 for p in system.robots)
    return scheme_name(system.make_way_rule == "lanes", asked)


def _counts(res: BatchResult) -> dict[str, int]:
    out: dict[str, int] = {}
    # (with counts: a plain np.unique would make numpy import its masked arrays)
    for s, n in zip(*np.unique(res.status, return_counts=True)):
        st = Status(int(s))
        out[KIND.get(st, st.name.lower())] = int(n)
    return out


# ---------------------------------------------------------------------------
# explanation

def trace_rows(tr: Trace, robots: Sequence[str], tasks: Sequence[str]) -> list[dict[str, Any]]:
    """The run as step-aligned rows (one per step; per robot: cell, sensors, target, command)."""
    rows = []
    for s in range(tr.cells.shape[0]):
        row: dict[str, Any] = {"step": s}
        for r, name in enumerate(robots):
            sens = "".join(d[0].upper() if tr.sensors[s, r, k] else "-" for k, d in enumerate(DIRS))
            g = int(tr.goals[s, r])
            row[name] = {
                "cell": int(tr.cells[s, r]), "sensors": sens, "target": int(tr.targets[s, r]),
                "task": tasks[g] if g >= 0 else None, "released": bool(tr.released[s, r]),
                "command": _cmd_name(int(tr.commands[s, r])),
            }
        m = int(tr.masks[s])
        row["reached"] = [t for i, t in enumerate(tasks) if m >> i & 1]
        rows.append(row)
    return rows


def _cmd_name(d: int) -> str:
    return "stay" if d == 4 else (DIRS[d] if 0 <= d < 4 else "-")


def _robot_contract(contracts: Mapping[str, Contract], robot: str) -> tuple[str, Contract | None]:
    # the caller puts the contract the robot's machine was synthesized from under "robot:<name>"
    key = f"robot:{robot}"
    if key in contracts:
        c = contracts[key]
        return c.name, c
    for name in (f"C_R_{robot}", f"C_Rrobust_{robot}", robot):
        if name in contracts:
            return name, contracts[name]
    return f"C_R_{robot}", None


def _assignments(system: ComposedSystem, tr: Trace, r: int) -> tuple[dict[str, np.ndarray], int]:
    """The robot's inputs and outputs at every step, by its machine's variable names."""
    port = system.robots[r]
    m = port.table.mealy
    S = tr.cells.shape[0]
    vals: dict[str, np.ndarray] = {}
    for j, v in enumerate(m.inputs):
        if j == port.pos_in:
            vals[v.name] = port.cell_value[tr.cells[:, r]]
        elif j in port.sensor_in:
            vals[v.name] = tr.sensors[:, r, port.sensor_in.index(j)].astype(np.int64)
        elif j == port.target_in:
            vals[v.name] = tr.targets[:, r].astype(np.int64)
        elif j == port.make_way_in and tr.make_way is not None:
            vals[v.name] = tr.make_way[:, r].astype(np.int64)
        else:
            vals[v.name] = np.full(S, v.domain.lo, dtype=np.int64)
    n_in = len(m.inputs)
    for j, v in enumerate(m.outputs):
        col = np.full(S, v.domain.lo, dtype=np.int64)
        ok = tr.nodes[:, r] >= 0
        col[ok] = m.state[tr.nodes[ok, r], n_in + j]
        # after a lost transition the last known output stays
        for s in range(1, S):
            if not ok[s]:
                col[s] = col[s - 1]
        vals[v.name] = col
    return vals, S


# a clause listing points (the robust C_R's sensors: one term per cell and reading) is
# named, not printed in full, in an explanation
_TEXT_MAX = 600


def _clause_text(clause: Clause) -> str:
    text = format_formula(clause.formula)
    return text if len(text) <= _TEXT_MAX else text[:_TEXT_MAX] + " ..."


def _first_violation(contract: Contract, clauses: Sequence[Clause], vals: Mapping[str, np.ndarray],
                     steps: Sequence[int], kind: str) -> tuple[Clause | None, int]:
    """The first clause false at one of ``steps`` (safety: transition step -> step + 1)."""
    byname = {v.name: v for v in contract.variables}
    for s in steps:
        for c in clauses:
            try:
                f = compile_formula(c.formula, byname)
                a: dict[str, Any] = {}
                for n, arr in vals.items():
                    if kind == "init":
                        a[n] = int(arr[s])
                    else:
                        a[n] = int(arr[s])
                        a[n + "'"] = int(arr[min(s + 1, arr.shape[0] - 1)])
                if not bool(f(a)):
                    return c, s
            except (KeyError, ValueError, TypeError, IndexError):
                continue
    return None, -1


def _labelled(contracts: Mapping[str, Contract], labels: Sequence[str]) -> tuple[Clause | None, str]:
    """The first C_S clause carrying one of ``labels`` (the generator's clause names)."""
    cs = contracts.get("C_S")
    if cs is None:
        return None, ""
    by = {c.name: c for _, c in list(cs.guarantees.clauses()) + list(cs.assumptions.clauses())
          if c.name}
    for lab in labels:
        if lab in by:
            return by[lab], format_formula(by[lab].formula)
    return None, ""


def _cs_clause(contracts: Mapping[str, Contract], words: Sequence[str]) -> tuple[Clause | None, str]:
    """The C_S clause best matching a failure: every word among its variable names."""
    cs = contracts.get("C_S")
    if cs is None:
        return None, ""
    from mcsynth.logic.ast import names as _names
    best = None
    for kind, c in list(cs.guarantees.clauses()) + list(cs.assumptions.clauses()):
        vn = " ".join(sorted(n for n, _ in _names(c.formula)))
        text = (c.name or "") + " " + vn
        if all(w in text for w in words):
            best = c
            break
    if best is None:
        return None, ""
    return best, format_formula(best.formula)


def _named(clauses: Iterable[Clause], name: str) -> tuple[Clause | None, str]:
    """The clause labelled ``name`` among ``clauses`` and its text, or (None, "")."""
    for cl in clauses:
        if cl.name == name:
            return cl, format_formula(cl.formula)
    return None, ""


def _occupant(system: ComposedSystem, tr: Trace, cell: int, step: int, but: int) -> tuple[int, str]:
    """Why ``cell`` read occupied for robot ``but`` at ``step``: (robot, "there" | "entering").

    A robot in the cell, else a robot listed before ``but`` whose command of
    ``step`` takes it into the cell (its claim, see :mod:`mcsynth.flow.simulate`);
    (-1, "") when neither (a wall or an obstacle).
    """
    R = tr.cells.shape[1]
    for q in range(R):
        if q != but and int(tr.cells[step, q]) == cell:
            return q, "there"
    move = system.world.move
    for q in range(min(but, R)):
        d = int(tr.commands[step, q])
        if 0 <= d < 4 and int(move[int(tr.cells[step, q]), d]) == cell:
            return q, "entering"
    return -1, ""


def _by(system: ComposedSystem, tr: Trace, robots: Sequence[str], cell: int, step: int,
        but: int) -> str:
    q, how = _occupant(system, tr, cell, step, but)
    if q < 0:
        return "an obstacle"
    return robots[q] if how == "there" else f"{robots[q]} (entering)"


def _make_way_note(system: ComposedSystem, tr: Trace, robots: Sequence[str],
                   others: Sequence[int], s: int) -> str:
    """Why a robot in the way did not leave although it was asked to (priority make-way)."""
    if tr.make_way is None or not others:
        return ""
    q = others[0]
    if not bool(tr.make_way[s, q]):
        return ""
    c = int(tr.cells[s, q])
    if bool(tr.sensors[s, q].any()):
        return f" ({robots[q]} was asked to make way, make_way_{robots[q]}, and did not)"
    return (f" ({robots[q]} was asked to make way, make_way_{robots[q]}, but cell {c} has no "
            f"free neighbour to move to)")


def explain(system: ComposedSystem, tr: Trace, initial: tuple[int, ...], robots: Sequence[str],
            contracts: Mapping[str, Contract], planned: Mapping[str, int]) -> Failure:
    """Kind, violated C_S clause and blame of one failing run (see module docstring)."""
    st, s = tr.status, tr.fail_step
    tasks = system.schedule.tasks
    cell_of = {i: int(c) for i, c in enumerate(system.schedule.task_cell)}

    def who(cell: int, step: int, but: int) -> str:
        q, how = _occupant(system, tr, cell, step, but)
        if q < 0:
            return "an obstacle was there"
        if how == "there":
            return f"{robots[q]} was there"
        return (f"{robots[q]} was entering it (a robot listed before {robots[but]}: its command of "
                f"step {step} claims the cell)")

    if st is Status.COLLISION:
        # C_E arbitrates: the earlier robot b got the cell, the later robot a was kept in place.
        # With the claim semantics of the sensors this happens only when a robot moved against
        # its sensor: that robot broke its C_R guarantee (obey_<dir>), and so C_E's assumption
        # that robots command only into cells they read free.
        a, b = tr.robot, tr.other
        cell = int(tr.cells[s, b]) if b >= 0 else -1
        stay = int(tr.cells[s, a])
        cmd = _cmd_name(int(tr.commands[s - 1, a])) if s > 0 else "stay"
        msg = (f"step {s}: robots {robots[b]} and {robots[a]} both moved into cell {cell}; "
               f"C_E let {robots[b]} in and kept {robots[a]} in cell {stay}")
        lo_r, hi_r = sorted((a, b))
        clause, text = _labelled(contracts, [f"no_collision_{robots[lo_r]}_{robots[hi_r]}_{cell}"])
        if clause is None:
            clause, text = _cs_clause(contracts, [f"position_{robots[a]}", f"position_{robots[b]}"])
        culprit, cdir = -1, ""
        if s > 0:
            for q in (a, b):
                d = int(tr.commands[s - 1, q])
                if 0 <= d < 4 and not tr.sensors[s - 1, q, d]:
                    culprit, cdir = q, DIRS[d]
                    break
        if culprit >= 0:
            name, cr = _robot_contract(contracts, robots[culprit])
            bc, btext = _named(cr.guarantees.safety if cr is not None else (),
                               f"obey_{cdir}_{robots[culprit]}")
            src = int(tr.cells[s - 1, culprit])
            blame = Blame(name, "guarantee",
                          f"robot {robots[culprit]} commanded {cdir} at step {s - 1} from cell {src} "
                          f"although its {cdir} sensor read occupied (cell {cell} held or claimed by "
                          f"a robot listed before it); its machine broke its C_R guarantee of moving "
                          f"only into cells read free, so C_E, which resolves contention through "
                          f"the sensors, had to refuse {robots[a]}'s move", bc, btext,
                          robots[culprit], cell, robots[b if culprit == a else a], s - 1)
            return Failure("collision", s, initial, msg, clause, text, blame, tr)
        name, cr = _robot_contract(contracts, robots[a])
        bc, btext = _named(cr.assumptions.safety if cr is not None else (),
                           f"move_{robots[a]}_{stay}_{cmd}")
        blame = Blame(name, "assumption",
                      f"robot {robots[a]}'s C_R assumed that command {cmd} at step {s - 1} takes it "
                      f"from cell {stay} to cell {cell}, but {robots[b]} entered cell {cell} at the "
                      f"same step although both read it free at step {s - 1} (the world model broke "
                      f"C_E's sensor guarantee: a cell claimed by a robot listed earlier reads "
                      f"occupied)", bc, btext, robots[a], cell, robots[b], s - 1)
        return Failure("collision", s, initial, msg, clause, text, blame, tr)
    if st is Status.ASSUMPTION:
        return _explain_assumption(system, tr, initial, robots, contracts, who)
    if st is Status.CYCLE or st is Status.HORIZON:
        lo = tr.loop_start if tr.loop_start >= 0 else max(0, s - 1)
        seg = tr.cells[lo:s + 1]
        moving = bool((seg != seg[0]).any())
        kind = "livelock" if moving else "deadlock"
        stuck = []
        for r in range(len(robots)):
            g = int(tr.goals[s, r])
            if g >= 0 and tr.released[s, r] and int(tr.cells[s, r]) != cell_of[g]:
                stuck.append(r)
        parts = []
        blame = Blame("C_M", "assumption", "C_M assumed every robot reaches its targets in the "
                      "simulated travel times, but the mission never completes")
        for r in stuck:
            c = int(tr.cells[s, r])
            blocked = [k for k in range(4) if system.world.nbr[c, k] >= 0 and not tr.sensors[s, r, k]]
            by = [f"{_by(system, tr, robots, int(system.world.nbr[c, k]), s, r)} in cell "
                  f"{int(system.world.nbr[c, k])} ({DIRS[k]})" for k in blocked]
            parts.append(f"{robots[r]} at cell {c} heading for {tasks[int(tr.goals[s, r])]}"
                         + (f", blocked by {', '.join(by)}" if by else ""))
        waiting = [r for r in range(len(robots)) if int(tr.goals[s, r]) >= 0 and not tr.released[s, r]]
        for r in waiting:
            parts.append(f"{robots[r]} waits for {tasks[int(tr.goals[s, r])]} to be released")
        wants = {r: wanted_move(system, tr, r, s) for r in stuck}
        # the robot blamed: one whose wanted cell another robot holds, else the first stuck
        stuck.sort(key=lambda q: not (wants[q] is not None and wants[q].blocked_by >= 0))  # type: ignore[union-attr]
        if stuck:
            r = stuck[0]
            w = wants[r]
            name, cr = _robot_contract(contracts, robots[r])
            jc = None
            c = int(tr.cells[s, r])
            if cr is not None and cr.assumptions.justice:
                jc = cr.assumptions.justice[0]
                dirs = ([DIRS[w.direction]] if w is not None else []) + [
                    DIRS[k] for k in range(4)
                    if system.world.nbr[c, k] >= 0 and not tr.sensors[s, r, k]]
                for cand in cr.assumptions.justice:
                    if dirs and cand.name and f"_{dirs[0]}_" in cand.name:
                        jc = cand
                        break
            others = sorted({q for k in range(4)
                             if system.world.nbr[c, k] >= 0 and not tr.sensors[s, r, k]
                             for q in [_occupant(system, tr, int(system.world.nbr[c, k]), s, r)[0]]
                             if q >= 0})
            if w is not None and w.blocked_by >= 0:
                others = [w.blocked_by]
            task = tasks[int(tr.goals[s, r])]
            wanted = (f"wants cell {w.cell} ({DIRS[w.direction]}) on its way to {task}"
                      if w is not None else f"cannot get closer to {task}")
            in_way = " and ".join(robots[q] for q in others) or "the blocking robot"
            if jc is not None:
                msg_b = (f"robot {robots[r]} at cell {c} {wanted} from step {lo} on, but {in_way} "
                         f"stayed there: its C_R assumed a blocked neighbour cell is eventually "
                         f"free")
                msg_b += _make_way_note(system, tr, robots, others, s)
                blame = Blame(name, "assumption", msg_b, jc, format_formula(jc.formula),
                              robots[r], w.cell if w is not None else None,
                              robots[others[0]] if others else None, lo)
            else:
                blame = Blame(name, "assumption",
                              f"robot {robots[r]} at cell {c} {wanted} from step {lo} on; its C_R "
                              f"assumed no other robot in its way, but {in_way} blocked it",
                              None, "", robots[r], w.cell if w is not None else None,
                              robots[others[0]] if others else None, lo)
        msg = (f"the global state of step {s} repeats that of step {lo}"
               if st is Status.CYCLE else f"the mission is not complete after {s} steps")
        if parts:
            msg += "; " + "; ".join(parts)
        r0 = stuck[0] if stuck else 0
        v, vt = _goal_clause(contracts, robots[r0], tr, tasks, system)
        return Failure(kind, s, initial, msg, v, vt, blame, tr)
    if st is Status.DEADLINE:
        return _explain_deadline(system, tr, initial, robots, contracts, planned)
    if st is Status.ORDER:
        r, t = tr.robot, tr.other
        msg = (f"step {s}: robot {robots[r]} is on {tasks[t]} before the tasks ordered before it "
               f"were reached")
        blame = Blame("C_M", "guarantee", f"the scheduler could not hold robot {robots[r]} (its "
                      f"target domain has no value for its cell), so it reached {tasks[t]} early")
        return Failure("order", s, initial, msg, None, "", blame, tr)
    if st is Status.OBSTACLE:
        r = tr.robot
        name, _ = _robot_contract(contracts, robots[r])
        msg = f"step {s}: robot {robots[r]} commanded a move into an obstacle or off the map"
        blame = Blame(name, "guarantee", f"robot {robots[r]}'s machine broke its C_R guarantee "
                      f"of moving only into cells its sensors report free")
        return Failure("obstacle", s, initial, msg, None, "", blame, tr)
    return Failure(KIND.get(st, "unknown"), s, initial, f"run ended with {st.name}", None, "",
                   Blame("?", "assumption", ""), tr)


def _explain_deadline(system: ComposedSystem, tr: Trace, initial: tuple[int, ...],
                      robots: Sequence[str], contracts: Mapping[str, Contract],
                      planned: Mapping[str, int]) -> Failure:
    """A task reached after its deadline: when, by whom, and why later than planned.

    A task still unreached when its deadline passed is followed on (the same
    run without deadlines) to name the step it is reached at.  The blame
    says which of three things happened: the allocation itself planned the
    task after its deadline (Algorithm 1 does not look at deadlines), the
    robot had to wait (for a cell another robot held, or for a release),
    or it took longer than C_M's travel times without waiting.
    """
    s = tr.fail_step
    tasks = system.schedule.tasks
    t = tr.other
    tn = tasks[t] if 0 <= t < len(tasks) else "?"
    dl = int(system.schedule.deadline[t]) if 0 <= t < len(tasks) else -1
    when = tr.reached.get(t)
    full = tr
    if when is None and 0 <= t < len(tasks):
        free = replace(system.schedule, deadline=np.full_like(system.schedule.deadline,
                                                              np.iinfo(np.int64).max // 4))
        full = run_trace(ComposedSystem(system.world, system.robots, free, system.make_way_rule),
                         list(initial),
                         horizon=4 * (s + system.world.n_cells) + 16)
        when = full.reached.get(t)
    seq = system.schedule.seq
    r = next((q for q in range(seq.shape[0]) if t in set(int(x) for x in seq[q])), -1)
    cell = int(system.schedule.task_cell[t]) if 0 <= t < len(tasks) else None
    at = f"step {when}" if when is not None else "no step (never)"
    msg = f"task {tn} is reached at {at}, after its deadline {dl}"
    if r >= 0:
        msg += f" (robot {robots[r]}, cell {cell})"
    plan = planned.get(tn)
    upto = when if when is not None else full.cells.shape[0] - 1
    held = waits(system, full, r, upto) if r >= 0 else []
    unreleased = [k for k in range(min(upto, full.cells.shape[0]))
                  if r >= 0 and int(full.goals[k, r]) >= 0 and not full.released[k, r]]
    other: str | None = None
    side = "assumption"
    if plan is not None and plan > dl:
        side = "guarantee"
        why = (f"the allocation itself plans {tn} for step {plan}, after its deadline {dl}: C_M's "
               f"deadline guarantee is broken by the allocation (Algorithm 1 does not look at "
               f"deadlines; the Z3 allocation, --allocator smt, does)")
    elif held or unreleased:
        by = sorted({q for _, q in held if q >= 0})
        other = robots[by[0]] if by else None
        parts = []
        if held:
            parts.append(f"robot {robots[r]} waited at step{'s' if len(held) > 1 else ''} "
                         + ", ".join(str(k) for k, _ in held)
                         + (f" for a cell held by {', '.join(robots[q] for q in by)}" if by else ""))
        if unreleased:
            parts.append(f"robot {robots[r]} waited {len(unreleased)} step"
                         f"{'s' if len(unreleased) > 1 else ''} for its task to be released")
        why = (f"C_M assumed, from the (I, D, T) travel times, that {tn} is reached at step "
               f"{plan}; " + "; ".join(parts))
    else:
        why = (f"C_M assumed, from the (I, D, T) travel times, that {tn} is reached at step "
               f"{plan}; robot {robots[r] if r >= 0 else '?'} never waited, it took longer "
               f"than those travel times")
    blame = Blame("C_M", side, why, None, "", robots[r] if r >= 0 else None, cell, other,
                  when if when is not None else s)
    v, vt = _labelled(contracts, [f"deadline_{tn}", "mission_in_time"])
    return Failure("deadline", s, initial, msg, v, vt, blame, tr)


_ROBUST_HINT = " (the robust robot contracts, the default without --paper, wait instead)"


def _explain_assumption(system: ComposedSystem, tr: Trace, initial: tuple[int, ...],
                        robots: Sequence[str], contracts: Mapping[str, Contract],
                        who: Callable[[int, int, int], str]) -> Failure:
    """A robot's machine met an input its C_R does not assume (it has no move for it).

    With the paper's C_R that is a sensor reading a robot where the map is
    free.  Every robot next to another breaks it at once, so the robot
    blamed is the one that could not make progress: it pursues a released
    task and the cell it wants next is the one read occupied; a parked or
    idle robot is blamed only when no robot is on its way.
    """
    s = tr.fail_step
    tasks = system.schedule.tasks
    R = len(robots)
    order = [tr.robot] + [q for q in range(R) if q != tr.robot]

    def blocked(q: int) -> list[int]:
        static = system.world.nbr[int(tr.cells[s, q])] >= 0
        return [k for k in range(4) if static[k] and not tr.sensors[s, q, k]]

    want = None
    for q in order:
        w = wanted_move(system, tr, q, s)
        if w is not None and w.blocked_by >= 0 and not tr.sensors[s, q, w.direction]:
            want = w
            break
    r = want.robot if want is not None else next((q for q in order if blocked(q)), tr.robot)
    name, cr = _robot_contract(contracts, robots[r])
    c = int(tr.cells[s, r])
    clause, text = None, ""
    if cr is not None:
        vals, _ = _assignments(system, tr, r)
        if s == 0:
            clause, _ = _first_violation(cr, cr.assumptions.init, vals, [0], "init")
        else:
            clause, _ = _first_violation(cr, cr.assumptions.safety, vals, [s - 1], "safety")
        if clause is not None:
            text = _clause_text(clause)
    other: str | None = None
    if want is not None:
        task = tasks[int(tr.goals[s, r])]
        other = robots[want.blocked_by]
        detail = (f"robot {robots[r]} at cell {c}, on its way to {task}, wants cell {want.cell} "
                  f"({DIRS[want.direction]}) at step {s}, but {who(want.cell, s, r)}; its C_R "
                  f"assumed that cell free (the paper's C_R: the sensors show the static map "
                  f"only), so its machine has no move")
        cell = want.cell
        msg = f"step {s}: robot {robots[r]} cannot enter cell {want.cell}: {detail}"
    else:
        ks = blocked(r)
        if ks:
            k = ks[0]
            cell = int(system.world.nbr[c, k])
            q = _occupant(system, tr, cell, s, r)[0]
            other = robots[q] if q >= 0 else None
            doing = ("on its way" if progressing(system, tr, r, s) else "holding its cell")
            detail = (f"robot {robots[r]} ({doing}) at cell {c} reads the cell {DIRS[k]} (cell "
                      f"{cell}) occupied at step {s}: {who(cell, s, r)}; its C_R assumed that "
                      f"cell free, so its machine has no move")
            sensed = clause is not None and (clause.name or "").startswith("sensors")
            if sensed and q >= 0 and not progressing(system, tr, r, s) \
                    and progressing(system, tr, q, s) and on_way(system, tr, q, s, c):
                # an idle robot parked on the way of one that pursues a task: that one is
                # the robot that cannot make progress, the parked one is in its way
                task = tasks[int(tr.goals[s, q])]
                detail = (f"robot {robots[q]}, on its way to {task}, must pass cell {c}, where "
                          f"{robots[r]} is parked; at step {s} it {'enters' if _occupant(system, tr, cell, s, r)[1] == 'entering' else 'stands on'} "
                          f"cell {cell}, next to {robots[r]}, whose C_R assumed that cell free "
                          f"(the paper's C_R: the sensors show the static map only), so "
                          f"{robots[r]}'s machine has no move")
                blame = Blame(name, "assumption", detail, clause, text, robots[q], c, robots[r], s)
                v, vt = _goal_clause(contracts, robots[q], tr, tasks, system)
                msg = f"step {s}: robot {robots[q]} cannot pass parked robot {robots[r]}: {detail}"
                return Failure("assumption", s, initial, msg + _ROBUST_HINT, v, vt, blame, tr)
        else:
            cell = c
            detail = (f"robot {robots[r]}'s machine has no move for its inputs at step {s} "
                      f"(cell {c}, target {int(tr.targets[s, r])})")
        if clause is not None and not (clause.name or "").startswith("sensors"):
            # not a sensor reading: say which assumption the inputs break
            cell, other = c, None
            detail = (f"robot {robots[r]}'s inputs at step {s} (cell {c}, target "
                      f"{int(tr.targets[s, r])}) break its C_R assumption "
                      f"{clause.name or text}, so its machine has no move")
        msg = f"step {s}: {detail}"
    if clause is not None and clause.name and clause.name.startswith("sensors") and R > 1:
        msg += _ROBUST_HINT
    blame = Blame(name, "assumption", detail, clause, text, robots[r], cell, other, s)
    v, vt = _goal_clause(contracts, robots[r], tr, tasks, system)
    return Failure("assumption", s, initial, msg, v, vt, blame, tr)


def _goal_clause(contracts: Mapping[str, Contract], robot: str, tr: Trace, tasks: Sequence[str],
                 system: ComposedSystem) -> tuple[Clause | None, str]:
    cs = contracts.get("C_S")
    if cs is None:
        return None, ""
    from mcsynth.logic.ast import names as _names
    for c in cs.guarantees.justice:
        ns = {n for n, _ in _names(c.formula)}
        if any(robot in n for n in ns):
            return c, format_formula(c.formula)
    if cs.guarantees.justice:
        c = cs.guarantees.justice[0]
        return c, format_formula(c.formula)
    return None, ""
