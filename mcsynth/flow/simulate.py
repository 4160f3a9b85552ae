"""The composed system simulator (step 4 of the flow): robots + world + scheduler on arrays.

The paper (section 5.1) compiles the robots' Mealy machines, the world
model generated from C_E and a static task scheduler into one C++
executable.  Here the same composition is a set of numpy arrays stepped
for a whole *batch* of runs at once -- one lane per initial condition --
so that validation can simulate every admissible initial condition:

* each robot's machine becomes a :class:`MachineTable`: the transition
  relation keyed by ``node * n_codes + input_code`` (mixed-radix code of
  the input valuation), sorted for ``searchsorted`` lookups, plus a dense
  fast table ``succ_same[node, sensor_bits]`` for the common step in which
  the robot's target does not change: the next position is then a function
  of the node (its position and command), so only the four sensor bits are
  free;
* the world (:class:`World`, the model of C_E): the next position of a
  robot is its neighbour in the commanded direction.  Within a step the
  robots read their inputs and answer in priority order (the order they
  are listed in; the paper's scheduling procedure that "reproduces the
  concurrency", section 5.1): a sensor of robot i reads true iff the
  neighbour cell exists, is not an obstacle, holds no robot and is not
  *claimed* -- entered by the command a robot listed before i has just
  given in this step.  Two robots that obey their sensors can therefore
  never enter one cell at the same step (nor swap, nor follow each other
  into a cell being left), and a claim blocks a cell for one step only: the
  claiming robot is in it at the next step, so the claim adds no blocking
  beyond occupancy that the robust C_R's "a blocked neighbour is free again
  infinitely often" could not absorb.  A robot that moves against its
  sensors into a cell another robot enters in the same step is still
  refused by C_E (the robot listed first gets the cell, the other stays)
  and the run reports a collision.  On one-way lanes
  (:mod:`mcsynth.robots.lanes`) the neighbour table already leaves out the
  lane-closed directions, and a machine with a ``make_way`` input reads it
  as bit 4 of its sensor reading: true iff the robot stands on its target
  and another robot stands on a cell whose lane leads into its cell (the
  scheduler's ``make_way_r`` of C_M, and the ROS environment node's).  Off
  lanes (``ComposedSystem.make_way_rule = "priority"``) the bit is priority
  make-way (:func:`mcsynth.robots.traffic.make_way_requests`): a waiting
  robot listed earlier stands beside the robot, or the robot rests on its
  target and any waiting robot stands beside it; a robot pushed off a cell
  it can hold on goes back to the cell it last held on;
* the scheduler (:class:`Schedule`): each robot pursues the tasks of its
  allocated sequence in order; a task is *released* once every task
  ordered before it is reached; until then the robot holds (its target is
  its own cell) when its machine's target domain allows it.  A new target
  is handed over the step after the previous one was reached (C_R assumes
  the target changes only once reached).  The machines answer at step 0
  already, so a robot at distance d from its first target, with nothing in
  the way, stands on it at step d; a leg after a hand-over starts one step
  after the previous target was reached.

A run stops when every task is reached (success) or at the first failure:
collision, a robot input outside its machine's transitions (the robot's
C_R assumption broken), a move into an obstacle, a task reached out of
order, a missed deadline, or a repeated global state (deadlock or
livelock; the global state is every robot's node plus the set of reached
tasks, found by Brent's cycle detection: save the state at steps 1, 2, 4,
8, ... and compare every step).
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from mcsynth import limits
from mcsynth.errors import TimeoutExpired
from mcsynth.robots.traffic import make_way_requests
from mcsynth.strategy.mealy import Mealy, transition_keys

__all__ = [
    "DIRS", "Status", "MachineTable", "World", "RobotPort", "Schedule", "ComposedSystem",
    "BatchResult", "Trace", "run_batch", "run_trace",
]

DIRS = ("up", "down", "left", "right")
_NO_DEADLINE = np.iinfo(np.int64).max // 4
# up to this many robots, sensors and conflicts compare cells pairwise; above, an occupancy grid
SMALL_FLEET = 6


class Status(enum.IntEnum):
    """Outcome of one run (lane)."""

    RUNNING = -1
    OK = 0
    COLLISION = 1
    ASSUMPTION = 2      # an input the robot's machine has no transition for
    OBSTACLE = 3        # a robot commanded a move into an obstacle or off the map
    ORDER = 4           # a robot sat on a task's cell before the task was released
    DEADLINE = 5
    CYCLE = 6           # repeated global state: deadlock or livelock
    HORIZON = 7


@dataclass(frozen=True, eq=False)
class MachineTable:
    """A Mealy machine as lookup arrays (see module docstring)."""

    mealy: Mealy
    lo: np.ndarray          # (n_in,) lowest code of each input's domain
    stride: np.ndarray      # (n_in,) mixed-radix weights
    n_codes: int
    keys: np.ndarray        # sorted node * n_codes + code
    vals: np.ndarray        # successor node of each key
    init_codes: np.ndarray  # sorted input codes of the initial nodes
    init_nodes: np.ndarray
    node_code: np.ndarray   # (n,) input code of each node

    @staticmethod
    def from_mealy(m: Mealy) -> "MachineTable":
        k = len(m.inputs)
        lo = np.array([v.domain.lo for v in m.inputs], dtype=np.int64)
        radix = np.array([v.domain.size for v in m.inputs], dtype=np.int64)
        stride = np.ones(k, dtype=np.int64)
        for i in range(k - 2, -1, -1):
            stride[i] = stride[i + 1] * radix[i + 1]
        n_codes = int(np.prod(radix)) if k else 1
        node_code = ((m.state[:, :k] - lo) * stride).sum(axis=1).astype(np.int64)
        keys = transition_keys(m, node_code)
        if keys.shape[0] > 1 and bool((keys[1:] < keys[:-1]).any()):
            order = np.argsort(keys, kind="stable")
            keys, vals = keys[order], m.trans_to[order].astype(np.int64)
        else:   # already in input order (mealy.by_input)
            vals = np.asarray(m.trans_to, dtype=np.int64)
        # a nondeterministic strategy: keep the first listed successor
        keep = np.ones(keys.shape[0], dtype=bool)
        keep[1:] = keys[1:] != keys[:-1]
        ic = node_code[m.initial]
        o2 = np.argsort(ic, kind="stable")
        ic, inodes = ic[o2], m.initial[o2].astype(np.int64)
        k2 = np.ones(ic.shape[0], dtype=bool)
        k2[1:] = ic[1:] != ic[:-1]
        return MachineTable(m, lo, stride, n_codes, keys[keep], vals[keep], ic[k2], inodes[k2],
                            node_code)

    @property
    def n_nodes(self) -> int:
        return self.mealy.n_nodes

    def encode(self, values: np.ndarray) -> np.ndarray:
        """Input codes of valuations ``values[..., n_in]`` (encoded domain values)."""
        return ((np.asarray(values, dtype=np.int64) - self.lo) * self.stride).sum(axis=-1)

    def lookup(self, nodes: np.ndarray, codes: np.ndarray) -> np.ndarray:
        """Successor nodes for (node, input code) pairs; -1 where there is none."""
        return _search(self.keys, self.vals, nodes.astype(np.int64) * self.n_codes + codes, nodes >= 0)

    def initial(self, codes: np.ndarray) -> np.ndarray:
        """An initial node for each input code; -1 where the machine has none."""
        return _search(self.init_codes, self.init_nodes, codes, np.ones(codes.shape, dtype=bool))


def _search(keys: np.ndarray, vals: np.ndarray, q: np.ndarray, ok: np.ndarray) -> np.ndarray:
    if keys.shape[0] == 0:
        return np.full(q.shape, -1, dtype=np.int64)
    i = np.searchsorted(keys, q)
    i = np.minimum(i, keys.shape[0] - 1)
    hit = (keys[i] == q) & ok
    return np.where(hit, vals[i], -1)


@dataclass(frozen=True, eq=False)
class World:
    """The grid world of C_E: cells, static neighbours, drawing coordinates."""

    nbr: np.ndarray          # (C, 4) neighbour per direction of DIRS, -1 if wall/obstacle/off-map
    rc: np.ndarray           # (C, 2) row, column of each cell
    free: np.ndarray         # (C,) bool: the cell is not an obstacle
    labels: tuple[str, ...] = ()

    @property
    def n_cells(self) -> int:
        return int(self.nbr.shape[0])

    @property
    def move(self) -> np.ndarray:
        """(C, 5): next cell for direction 0..3 and for 4 = stay."""
        return np.concatenate([self.nbr, np.arange(self.n_cells)[:, None]], axis=1)


@dataclass(frozen=True, eq=False)
class RobotPort:
    """How one robot's machine is wired into the world and the scheduler.

    Values are encoded domain codes (bool 0/1, int itself, enum index).
    ``cmd_dir[c - lo]`` is the direction index of command code ``c`` (4 =
    stay); ``cell_value[cell]`` the position input's value at ``cell``;
    ``goal_value[task]`` the target input's value for a task; ``hold_value``
    the target value meaning "stay at this cell" (-1 where impossible).
    Target values are cell numbers.  With ``latch_target`` a new target is
    handed over only the step after the previous one was reached (C_R's
    ``keep_target`` assumption), which costs one step per hand-over.
    """

    name: str
    table: MachineTable
    pos_in: int
    sensor_in: tuple[int, int, int, int]
    target_in: int
    const_in: tuple[tuple[int, int], ...]
    cmd_out: int
    cmd_lo: int
    cmd_dir: np.ndarray
    cell_value: np.ndarray
    goal_value: np.ndarray
    hold_value: np.ndarray
    latch_target: bool = True
    # the ``make_way`` input (lanes): the robot stands on its target and another robot
    # stands on a cell whose lane leads into its cell; -1 when the machine has none
    make_way_in: int = -1
    succ_same: np.ndarray = field(init=False)
    node_cell: np.ndarray = field(init=False)
    node_dir: np.ndarray = field(init=False)
    node_target: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        st = self.table.mealy.state
        n_in = len(self.table.mealy.inputs)
        n = st.shape[0]
        # position value -> cell, by an inverse array instead of a dict per node
        cv = np.asarray(self.cell_value, dtype=np.int64)
        have = np.nonzero(cv >= 0)[0]
        pos = st[:, self.pos_in].astype(np.int64) if n else np.zeros(0, dtype=np.int64)
        vlo = int(min(cv[have].min(), pos.min())) if have.size and n else 0
        vhi = int(max(cv[have].max(), pos.max())) if have.size and n else 0
        inv = np.full(vhi - vlo + 1, -1, dtype=np.int64)
        inv[cv[have][::-1] - vlo] = have[::-1]          # the first cell of a value wins
        node_cell = inv[pos - vlo] if have.size else np.full(n, -1, dtype=np.int64)
        cmd = st[:, n_in + self.cmd_out] - self.cmd_lo
        node_dir = self.cmd_dir[np.clip(cmd, 0, self.cmd_dir.shape[0] - 1)].astype(np.int64)
        node_target = (st[:, self.target_in] if self.target_in >= 0
                       else np.zeros(n, dtype=np.int64)).astype(np.int64)
        object.__setattr__(self, "node_cell", node_cell)
        object.__setattr__(self, "node_dir", node_dir)
        object.__setattr__(self, "node_target", node_target)

    @property
    def width(self) -> int:
        """Rows of ``succ_same`` per node: 16 sensor readings, times 2 with ``make_way`` (bit 4)."""
        return 32 if self.make_way_in >= 0 else 16

    def _in_bits(self) -> tuple[int, ...]:
        """The input index read from each bit of a reading: four sensors, then ``make_way``."""
        return self.sensor_in + ((self.make_way_in,) if self.make_way_in >= 0 else ())

    def prepare(self, world: World) -> None:
        """Fill the dense fast table ``succ_same[node * width + reading]`` (once)."""
        if getattr(self, "_world", None) is world:
            return
        object.__setattr__(self, "_world", world)
        t = self.table
        n = t.n_nodes
        st = t.mealy.state
        move = world.move
        ok = self.node_cell >= 0
        nxt = np.where(ok, move[np.maximum(self.node_cell, 0), self.node_dir], -1)
        # the input code of (node's own inputs, next position, constants, sensors = 0) ...
        base = t.node_code.copy()
        pj = self.pos_in
        base += (self.cell_value[np.maximum(nxt, 0)] - st[:, pj]) * t.stride[pj]
        for j, c in self.const_in:
            base += (c - st[:, j]) * t.stride[j]
        w = self.width
        sens = np.zeros(w, dtype=np.int64)
        bits = np.arange(w, dtype=np.int64)
        for d, j in enumerate(self._in_bits()):
            if j >= 0:
                base -= (st[:, j] - t.lo[j]) * t.stride[j]
                sens += (((bits >> d) & 1) - t.lo[j]) * t.stride[j]
        # ... plus each of the w readings: no (node * w, n_in) valuation matrix
        codes = (base[:, None] + sens[None, :]).reshape(-1)
        succ = t.lookup(np.repeat(np.arange(n, dtype=np.int64), w), codes)
        succ[np.repeat(nxt < 0, w)] = -1
        object.__setattr__(self, "succ_same", succ)

    def codes(self, cells: np.ndarray, sbits: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Input codes for positions, sensor bits and target values (arrays of one shape)."""
        t = self.table
        code = (self.cell_value[cells] - t.lo[self.pos_in]) * t.stride[self.pos_in]
        for d, j in enumerate(self._in_bits()):
            if j >= 0:
                code = code + (((sbits >> d) & 1) - t.lo[j]) * t.stride[j]
        if self.target_in >= 0:
            code = code + (target - t.lo[self.target_in]) * t.stride[self.target_in]
        for j, c in self.const_in:
            code = code + (c - t.lo[j]) * t.stride[j]
        return np.asarray(code, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Schedule:
    """The static task scheduler driven by an allocation."""

    tasks: tuple[str, ...]
    task_cell: np.ndarray      # (T,) cell of each task
    seq: np.ndarray            # (R, L + 1) task indices of each robot, padded with -1
    pred_mask: np.ndarray      # (T,) bitmask of the tasks ordered before each task
    deadline: np.ndarray       # (T,) latest step (a huge number when none)

    @staticmethod
    def build(tasks: Sequence[str], task_cell: Sequence[int], robots: Sequence[Sequence[str]],
              preds: Mapping[str, Sequence[str]], deadlines: Mapping[str, int]) -> "Schedule":
        if len(tasks) > 62:
            raise ValueError("the simulator handles at most 62 tasks")
        ix = {t: i for i, t in enumerate(tasks)}
        L = max((len(s) for s in robots), default=0)
        seq = np.full((len(robots), L + 1), -1, dtype=np.int64)
        for r, s in enumerate(robots):
            seq[r, :len(s)] = [ix[t] for t in s]
        pm = np.zeros(len(tasks), dtype=np.int64)
        for t, ps in preds.items():
            for p in ps:
                pm[ix[t]] |= np.int64(1) << ix[p]
        dl = np.full(len(tasks), _NO_DEADLINE, dtype=np.int64)
        for t, d in deadlines.items():
            dl[ix[t]] = d
        return Schedule(tuple(tasks), np.asarray(task_cell, dtype=np.int64), seq, pm, dl)

    @property
    def full_mask(self) -> int:
        return (1 << len(self.tasks)) - 1


@dataclass(frozen=True, eq=False)
class ComposedSystem:
    """Robots + world + scheduler: the executable composition of step 4."""

    world: World
    robots: tuple[RobotPort, ...]
    schedule: Schedule
    # who raises a ``make_way`` input: "lanes" (a robot on its target with a robot behind
    # it, mcsynth.robots.lanes) or "priority" (priority make-way, mcsynth.robots.traffic)
    make_way_rule: str = "lanes"

    def __post_init__(self) -> None:
        for p in self.robots:
            p.prepare(self.world)


@dataclass
class BatchResult:
    """Per-lane outcome of :func:`run_batch`."""

    status: np.ndarray        # (B,) Status codes
    step: np.ndarray          # (B,) step of completion or failure
    robot: np.ndarray         # (B,) robot involved in the failure (-1 if none)
    other: np.ndarray         # (B,) second robot (collision) or task (order/deadline), -1
    worst_finish: np.ndarray  # (T,) latest step each task was reached over the passing lanes


@dataclass
class Trace:
    """One recorded run: per step, every robot's cell, inputs, node and command."""

    status: Status
    fail_step: int
    robot: int
    other: int
    cells: np.ndarray         # (S, R)
    nodes: np.ndarray         # (S, R) -1 after a robot lost its transition
    sensors: np.ndarray       # (S, R, 4) bool
    targets: np.ndarray       # (S, R) target input value
    goals: np.ndarray         # (S, R) task index pursued (-1 none)
    released: np.ndarray      # (S, R) bool
    commands: np.ndarray      # (S, R) direction index (4 stay), -1 unknown
    masks: np.ndarray         # (S,) reached-task bitmask
    reached: dict[int, int]   # task -> step
    loop_start: int = -1      # first step of the repeated segment (CYCLE)
    make_way: np.ndarray | None = None  # (S, R) bool: the ``make_way`` input (lanes)


def run_batch(system: ComposedSystem, init_cells: np.ndarray, *, horizon: int,
              record: bool = False, chunk: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              deadline: float | None = None) -> tuple[BatchResult, Trace | None]:
    """Simulate every row of ``init_cells`` ((B, R) cells) for at most ``horizon`` steps.

    With ``record`` (use it for one lane) the run is also returned as a
    :class:`Trace`.  ``deadline`` is a ``time.monotonic()`` instant after
    which :class:`TimeoutExpired` is raised.
    """
    init_cells = np.asarray(init_cells, dtype=np.int64)
    B = init_cells.shape[0]
    C = system.world.n_cells
    if chunk is None:
        chunk = max(1024, min(1 << 16, (1 << 24) // max(C, 1)))
    out = BatchResult(
        status=np.full(B, Status.RUNNING, dtype=np.int64), step=np.zeros(B, dtype=np.int64),
        robot=np.full(B, -1, dtype=np.int64), other=np.full(B, -1, dtype=np.int64),
        worst_finish=np.full(len(system.schedule.tasks), -1, dtype=np.int64))
    trace = None
    for lo in range(0, B, chunk):
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutExpired("timeout during simulation")
        hi = min(B, lo + chunk)
        trace = _run_chunk(system, init_cells[lo:hi], horizon, out, lo, record, deadline)
        if progress is not None:
            progress(hi, B)
    return out, trace


def _run_chunk(system: ComposedSystem, cells0: np.ndarray, horizon: int, out: BatchResult,
               offset: int, record: bool, deadline: float | None) -> Trace | None:
    """Simulate one chunk of lanes; arrays are (robot, lane) so every per-robot op is contiguous."""
    world, ports, sched = system.world, system.robots, system.schedule
    B, R = cells0.shape
    C = world.n_cells
    W = C + 2                      # slot C of every lane is a wall: always occupied; C + 1 empty
    nbrw = [np.where(world.nbr[:, d] >= 0, world.nbr[:, d], C).astype(np.int64) for d in range(4)]
    move = world.move.astype(np.int64)
    full = np.int64(sched.full_mask)
    T = len(sched.tasks)
    # per robot and position k of its sequence: task, cell, predecessors, target value, deadline
    seq_task = sched.seq
    pad = seq_task < 0
    st0 = np.maximum(seq_task, 0)
    seq_cell = np.where(pad, -1, sched.task_cell[st0])
    seq_pm = np.where(pad, 0, sched.pred_mask[st0])
    seq_bit = np.where(pad, 0, np.left_shift(np.int64(1), st0))
    seq_dl = np.where(pad, _NO_DEADLINE, sched.deadline[st0])
    seq_gv = np.stack([np.where(pad[r], -1, p.goal_value[st0[r]]) for r, p in enumerate(ports)]) \
        if R else np.zeros((0, seq_task.shape[1]), dtype=np.int64)
    # a robot done with its sequence and no hold value keeps its last target
    last_gv = np.stack([np.concatenate([seq_gv[r, :1], seq_gv[r, :-1]]) for r in range(R)]) \
        if R else seq_gv
    has_pm = bool((seq_pm != 0).any())
    L1 = seq_task.shape[1]
    row_off = (np.arange(R, dtype=np.int64) * L1)[:, None]
    f_task, f_cell, f_pm, f_gv = (a.ravel() for a in (seq_task, seq_cell, seq_pm, seq_gv))
    # few robots: sensors and conflicts by comparing cells pairwise against a small
    # adjacency table (cache resident); many robots: an occupancy grid per lane
    small = R <= SMALL_FLEET
    static_bits = ((world.nbr >= 0).astype(np.int64) * (1 << np.arange(4))).sum(axis=1)
    limits.require(C * C * 8 + B * (C + 2), "the simulation's cell tables")
    adj = np.zeros(C * C, dtype=np.int64)
    # into[d][c]: the cell whose move in direction d enters c (C + 1, an empty slot: none)
    into = [np.full(C, C + 1, dtype=np.int64) for _ in range(4)]
    for d in range(4):
        src = np.nonzero(world.nbr[:, d] >= 0)[0]
        adj[src * C + world.nbr[src, d]] |= 1 << d
        into[d][world.nbr[src, d]] = src
    with_make_way = [p.make_way_in >= 0 for p in ports]
    priority = system.make_way_rule == "priority" and any(with_make_way)
    # the requests of this step (priority make-way), and the scratch grid they are read from
    asked = np.zeros((R, B), dtype=bool)
    home = np.stack([np.where(p.hold_value[cells0[:, r]] >= 0, cells0[:, r], -1)
                     for r, p in enumerate(ports)]) if R else np.zeros((0, B), dtype=np.int64)
    scratch = np.full(B * W if priority else 1, R, dtype=np.int16 if R < 32000 else np.int64)
    deadlines = [(int(d), i) for i, d in enumerate(sched.deadline) if d < _NO_DEADLINE]
    latch = [p.latch_target for p in ports]

    lane = np.arange(B, dtype=np.int64)
    cells = np.ascontiguousarray(cells0.T)          # (R, B)
    base = lane * W
    occ = np.zeros(B * W if not small else 1, dtype=np.uint8)
    if not small:
        occ[base + C] = 1
        for r in range(R):
            occ[base + cells[r]] = 1
    idx = np.zeros((R, B), dtype=np.int64)
    mask = np.zeros(B, dtype=np.int64)
    status = np.full(B, Status.RUNNING, dtype=np.int64)
    fstep = np.zeros(B, dtype=np.int64)
    frob = np.full(B, -1, dtype=np.int64)
    foth = np.full(B, -1, dtype=np.int64)
    worst = out.worst_finish
    rec: dict[str, list[np.ndarray]] = {k: [] for k in (
        "cells", "nodes", "sensors", "targets", "goals", "released", "commands", "masks",
        "make_way")}
    reached_at: dict[int, int] = {}

    def fail(sel: np.ndarray, code: Status, t: int, rob: np.ndarray | int, oth: np.ndarray | int) -> None:
        sel = sel & (status == Status.RUNNING)
        if not sel.any():
            return
        status[sel] = code
        fstep[sel] = t
        frob[sel] = rob if isinstance(rob, int) else rob[sel]
        foth[sel] = oth if isinstance(oth, int) else oth[sel]

    # the current goal of every robot and lane, refreshed only where ``idx`` moves
    g_task, g_cell, g_gv, g_pm = (f[idx + row_off] for f in (f_task, f_cell, f_gv, f_pm))

    def advance(r: int, hit: np.ndarray) -> None:
        h = np.nonzero(hit)[0]
        k = idx[r, h] + 1
        idx[r, h] = k
        fi = k + r * L1
        g_task[r, h] = f_task[fi]
        g_cell[r, h] = f_cell[fi]
        g_gv[r, h] = f_gv[fi]
        g_pm[r, h] = f_pm[fi]

    def goals() -> tuple[np.ndarray, np.ndarray]:
        if not has_pm:
            return g_task, g_task >= 0
        return g_task, (g_task >= 0) & ((mask[None, :] & g_pm) == g_pm)

    def schedule_step(t: int, keep: np.ndarray | None, tv_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nonlocal mask
        for _ in range(seq_task.shape[1]):
            goal, rel = goals()
            at = rel & (cells == g_cell)
            if keep is not None:
                # a latched target counts only once it is the goal itself
                at &= ~keep | (tv_prev == g_gv)
            if not at.any():
                break
            for r in range(R):
                hit = at[r]
                if not hit.any():
                    continue
                k = idx[r, hit]
                mask[hit] |= seq_bit[r, k]
                late = t > seq_dl[r, k]
                if late.any():
                    sel = np.zeros(B, dtype=bool)
                    sel[np.nonzero(hit)[0][late]] = True
                    fail(sel, Status.DEADLINE, t, r, goal[r])
                live = hit & (status == Status.RUNNING)
                if live.any():
                    seen = np.bincount(seq_task[r, idx[r, live]], minlength=T) > 0
                    worst[seen] = np.maximum(worst[seen], t)
                if record:
                    for gi in seq_task[r, k]:
                        reached_at.setdefault(int(gi), t)
                advance(r, hit)
        goal, rel = goals()
        # a task whose deadline passed unreached fails now
        overdue = 0
        for d, i in deadlines:
            if d < t:
                overdue |= 1 << i
        if overdue:
            miss = np.int64(overdue) & ~mask
            bad = miss != 0
            if bad.any():
                low = miss & -miss
                task = np.round(np.log2(np.maximum(low, 1).astype(np.float64))).astype(np.int64)
                fail(bad, Status.DEADLINE, t, -1, task)
        return goal, rel

    def targets(goal: np.ndarray, rel: np.ndarray, keep: np.ndarray | None,
                tv_prev: np.ndarray, t: int) -> np.ndarray:
        tv = np.empty((R, B), dtype=np.int64)
        want_all = g_gv
        for r, p in enumerate(ports):
            hold = p.hold_value[cells[r]]
            # done robots and robots waiting for a release hold where they are
            wait = ~rel[r]
            row = np.where(wait & (hold >= 0), hold, want_all[r])
            nohold = wait & (hold < 0)
            if priority:
                # priority make-way: a holding robot pushed off to a cell it cannot hold on
                # goes back to the cell it last held on (its start cell at first)
                home[r] = np.where(wait & (hold >= 0), cells[r], home[r])
                back = nohold & (home[r] >= 0)
                if back.any():
                    row[back] = p.hold_value[home[r, back]]
                    nohold = nohold & ~back
            if nohold.any():
                # no hold value: the robot pursues its goal early; sitting on it is an order error
                k = idx[r]
                early = nohold & (goal[r] >= 0) & (cells[r] == seq_cell[r, k])
                fail(early, Status.ORDER, t, r, goal[r])
                done = nohold & (goal[r] < 0)
                row[done] = last_gv[r, k[done]]
            tv[r] = row
        return tv if keep is None else np.where(keep, tv_prev, tv)

    def sensor_bits(r: int, dest: np.ndarray, tvr: np.ndarray) -> np.ndarray:
        """Robot r's sensors: no obstacle, no robot, no claim of a robot listed before r.

        ``dest[q]`` (q < r) is the cell robot q's command of this step takes
        it to (its own cell when it stays); the occupancy-grid path reads the
        claims from bit 1 of ``occ`` instead.  Bit 4 (machines with a
        ``make_way`` input, lanes): r stands on its target ``tvr`` (a cell
        number) and another robot on a cell whose lane leads into r's cell.
        """
        c = cells[r]
        if priority:
            sb = static_bits[c] & ~_blocked(r, dest, c)
            return sb | (asked[r].astype(np.int64) << 4) if with_make_way[r] else sb
        if small:
            blocked = np.zeros(c.shape[0], dtype=np.int64)
            cc = c * C
            beh = np.zeros(c.shape[0], dtype=np.int64)
            for q in range(R):
                if q != r:
                    blocked |= adj[cc + cells[q]]
                    if with_make_way[r]:
                        beh |= adj[cells[q] * C + c]
                if q < r:
                    blocked |= adj[cc + dest[q]]
            sb = static_bits[c] & ~blocked
            if with_make_way[r]:
                sb |= ((beh != 0) & (tvr == c)).astype(np.int64) << 4
            return sb
        sb = (occ[base + nbrw[0][c]] == 0).astype(np.int64)
        for d in range(1, 4):
            sb |= (occ[base + nbrw[d][c]] == 0).astype(np.int64) << d
        if with_make_way[r]:
            # bit 0 of occ: a robot stands there (bit 1 is this step's claims)
            beh = occ[base + into[0][c]] & 1
            for d in range(1, 4):
                beh |= occ[base + into[d][c]] & 1
            sb |= ((beh != 0) & (tvr == c)).astype(np.int64) << 4
        return sb

    def _blocked(r: int, dest: np.ndarray, c: np.ndarray) -> np.ndarray:
        """The directions robot r reads blocked by a robot or an earlier robot's claim."""
        if small:
            blocked = np.zeros(c.shape[0], dtype=np.int64)
            cc = c * C
            for q in range(R):
                if q != r:
                    blocked |= adj[cc + cells[q]]
                if q < r:
                    blocked |= adj[cc + dest[q]]
            return blocked
        blocked = (occ[base + nbrw[0][c]] != 0).astype(np.int64)
        for d in range(1, 4):
            blocked |= (occ[base + nbrw[d][c]] != 0).astype(np.int64) << d
        return blocked

    def claim(r: int, nn: np.ndarray, dest: np.ndarray) -> None:
        """Record where robot r's new command takes it, for the sensors of the robots after it."""
        d = move[cells[r], p_dir[r][np.maximum(nn, 0)]]
        d = np.where((nn < 0) | (d < 0), cells[r], d)
        dest[r] = d
        if not small:
            occ[base + d] |= 2

    def unclaim(dest: np.ndarray) -> None:
        if not small:
            for r in range(R):
                occ[base + dest[r]] &= 1

    p_dir = [p.node_dir for p in ports]
    tv = np.zeros((R, B), dtype=np.int64)
    goal, rel = schedule_step(0, None, tv)
    tv = targets(goal, rel, None, tv, 0)
    nodes = np.zeros((R, B), dtype=np.int64)
    sbits = np.zeros((R, B), dtype=np.int64)
    dest = np.empty((R, B), dtype=np.int64)
    for r, p in enumerate(ports):
        sbits[r] = sensor_bits(r, dest, tv[r])
        nodes[r] = p.table.initial(p.codes(cells[r], sbits[r], tv[r]))
        fail(nodes[r] < 0, Status.ASSUMPTION, 0, r, -1)
        claim(r, nodes[r], dest)
    unclaim(dest)
    fail(mask == full, Status.OK, 0, -1, -1)
    if record:
        _record(rec, cells, nodes, sbits, tv, goal, rel, ports, mask)
    saved_nodes = nodes.copy()
    saved_mask = mask.copy()
    next_save = 1
    t = 0
    latch_rows = [r for r in range(R) if latch[r]]
    while t < horizon:
        run = status == Status.RUNNING
        n_run = int(run.sum())
        if n_run == 0:
            break
        if n_run < 0.7 * B:
            keep_l = np.nonzero(run)[0]
            # write back the finished lanes, then continue on the running ones only
            _flush(out, offset, lane, status, fstep, frob, foth, ~run)
            lane, mask = lane[keep_l], mask[keep_l]
            g_task, g_cell, g_gv, g_pm = (a[:, keep_l] for a in (g_task, g_cell, g_gv, g_pm))
            cells, nodes, idx, tv = cells[:, keep_l], nodes[:, keep_l], idx[:, keep_l], tv[:, keep_l]
            home = home[:, keep_l]
            status, fstep, frob, foth = status[keep_l], fstep[keep_l], frob[keep_l], foth[keep_l]
            saved_nodes, saved_mask = saved_nodes[:, keep_l], saved_mask[keep_l]
            B = keep_l.shape[0]
            base = np.arange(B, dtype=np.int64) * W
            if not small:
                occ = np.zeros(B * W, dtype=np.uint8)
                occ[base + C] = 1
                for r in range(R):
                    occ[base + cells[r]] = 1
        if deadline is not None and (t & 15) == 0 and time.monotonic() > deadline:
            raise TimeoutExpired("timeout during simulation")
        t += 1
        # 1. the world moves every robot by its command
        old = cells
        cells = np.empty_like(old)
        for r, p in enumerate(ports):
            nxt = move[old[r], p.node_dir[np.maximum(nodes[r], 0)]]
            blocked = nxt < 0
            if blocked.any():
                fail(blocked, Status.OBSTACLE, t, r, -1)
                nxt = np.where(blocked, old[r], nxt)
            cells[r] = nxt
            if not small:
                occ[base + old[r]] = 0
        for r in range(R):
            if small:
                hit = np.zeros(B, dtype=bool)
                for q in range(r):
                    hit |= cells[q] == cells[r]
                if hit.any():
                    other = np.full(B, -1, dtype=np.int64)
                    for q in range(r):
                        other = np.where(hit & (other < 0) & (cells[q] == cells[r]), q, other)
                    fail(hit, Status.COLLISION, t, r, other)
                    free_old = np.ones(B, dtype=bool)
                    for q in range(r):
                        free_old &= cells[q] != old[r]
                    back = hit & free_old
                    cells[r, back] = old[r, back]
                continue
            pos = base + cells[r]
            hit = occ[pos] != 0
            if hit.any():
                # C_E refuses the move of the later robot: it stays, its C_R assumption breaks
                other = np.full(B, -1, dtype=np.int64)
                for q in range(r):
                    other = np.where(hit & (other < 0) & (cells[q] == cells[r]), q, other)
                fail(hit, Status.COLLISION, t, r, other)
                back = hit & (occ[base + old[r]] == 0)
                cells[r, back] = old[r, back]
                pos = base + cells[r]
            occ[pos] = 1
        # 2. the scheduler marks reached tasks and hands out targets; a target
        # latches until reached (C_R: it changes only the step after it is reached)
        keep = np.zeros((R, B), dtype=bool)
        for r in latch_rows:
            keep[r] = old[r] != tv[r]
        goal, rel = schedule_step(t, keep, tv)
        ntv = targets(goal, rel, keep, tv, t)
        if priority:
            asked = make_way_requests(nbrw, cells, old, ntv, C, scratch)
        # 3. every robot, in priority order, reads its inputs and steps its machine
        dest = np.empty((R, B), dtype=np.int64)
        for r, p in enumerate(ports):
            sb = sensor_bits(r, dest, ntv[r])
            cur = nodes[r]
            cur0 = np.maximum(cur, 0)
            nn = p.succ_same[cur0 * p.width + sb]
            changed = (ntv[r] != p.node_target[cur0]) | (cells[r] != move[old[r], p.node_dir[cur0]])
            if changed.any():
                ch = np.nonzero(changed)[0]
                nn[ch] = p.table.lookup(cur[ch], p.codes(cells[r, ch], sb[ch], ntv[r, ch]))
            nn[cur < 0] = -1
            if (nn < 0).any():
                fail(nn < 0, Status.ASSUMPTION, t, r, -1)
            nodes[r] = nn
            claim(r, nn, dest)
            if record:
                sbits[r] = sb
        unclaim(dest)
        tv = ntv
        fail(mask == full, Status.OK, t, -1, -1)
        if record:
            _record(rec, cells, nodes, sbits, tv, goal, rel, ports, mask)
        # 4. a repeated global state means the mission can never complete
        same = (nodes == saved_nodes).all(axis=0) & (mask == saved_mask)
        if same.any():
            fail(same, Status.CYCLE, t, -1, -1)
        if t == next_save:
            saved_nodes = nodes.copy()
            saved_mask = mask.copy()
            next_save *= 2
    run = status == Status.RUNNING
    fail(run, Status.HORIZON, t, -1, -1)
    _flush(out, offset, lane, status, fstep, frob, foth, np.ones(B, dtype=bool))
    if not record:
        return None
    arr = {k: np.stack(v) for k, v in rec.items()}
    tr = Trace(Status(int(status[0])), int(fstep[0]), int(frob[0]), int(foth[0]),
               arr["cells"], arr["nodes"], arr["sensors"], arr["targets"], arr["goals"],
               arr["released"], arr["commands"], arr["masks"], dict(reached_at),
               make_way=arr["make_way"] if any(with_make_way) else None)
    if tr.status is Status.CYCLE:
        tr.loop_start = _first_repeat(tr)
    return tr


def _first_repeat(tr: Trace) -> int:
    seen: dict[tuple[int, ...], int] = {}
    for s in range(tr.nodes.shape[0]):
        k = tuple(int(x) for x in tr.nodes[s]) + (int(tr.masks[s]),)
        if k in seen:
            return seen[k]
        seen[k] = s
    return -1


def _record(rec: dict[str, list[np.ndarray]], cells: np.ndarray, nodes: np.ndarray,
            sbits: np.ndarray, tv: np.ndarray, goal: np.ndarray, rel: np.ndarray,
            ports: Sequence[RobotPort], mask: np.ndarray) -> None:
    """Append lane 0 of (robot, lane) arrays to the recording."""
    rec["cells"].append(cells[:, 0].copy())
    rec["nodes"].append(nodes[:, 0].copy())
    rec["sensors"].append(np.stack([(sbits[:, 0] >> d) & 1 for d in range(4)], axis=1).astype(bool))
    rec["make_way"].append(((sbits[:, 0] >> 4) & 1).astype(bool))
    rec["targets"].append(tv[:, 0].copy())
    rec["goals"].append(goal[:, 0].copy())
    rec["released"].append(rel[:, 0].copy())
    rec["commands"].append(np.array([p.node_dir[n] if n >= 0 else -1
                                     for p, n in zip(ports, nodes[:, 0])], dtype=np.int64))
    rec["masks"].append(np.asarray(mask[0]).copy())


def _flush(out: BatchResult, offset: int, lane: np.ndarray, status: np.ndarray, fstep: np.ndarray,
           frob: np.ndarray, foth: np.ndarray, sel: np.ndarray) -> None:
    g = offset + lane[sel]
    out.status[g] = status[sel]
    out.step[g] = fstep[sel]
    out.robot[g] = frob[sel]
    out.other[g] = foth[sel]


def run_trace(system: ComposedSystem, init_cells: Sequence[int], *, horizon: int) -> Trace:
    """Simulate one initial condition and record every step."""
    _, tr = run_batch(system, np.asarray([list(init_cells)], dtype=np.int64),
                      horizon=horizon, record=True)
    assert tr is not None
    return tr
