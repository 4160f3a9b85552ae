"""Helpers for the code generation and ROS tests.

* :func:`greedy_mealy`: a hand-built Mealy machine in the robot-contract
  shape (inputs: four sensors, position, target; outputs: command, steps)
  that moves along a shortest path of the static grid when the next cell is
  sensed free and stays otherwise -- a stand-in strategy for small designs.
* :func:`flow_design` / :func:`flow_trace`: a scenario through the flow
  (steps 1-7) and the flow's system-level simulation of the same run.
* ROS process handling: :class:`RosMaster` (``roscore -p PORT`` in its own
  session, stopped by process group), :func:`build_workspace`,
  :func:`run_launch` (records a rosbag while a launch file runs) and
  :func:`read_bag` (read with Debian's ``/usr/bin/python3`` and ``rosbag`` in
  a subprocess, since the test interpreter may not have rospy).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

from mcsynth.codegen.design import COMMANDS, DELTAS, RobotDesign, RosDesign, Task, step_cell
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.strategy.mealy import Mealy

DEBIAN_PY = "/usr/bin/python3"


# --------------------------------------------------------------------- strategies

def _next_hop(width: int, height: int, free: tuple[bool, ...], target: int) -> dict[int, int]:
    """For every cell, the canonical command of a shortest path towards ``target`` (BFS)."""
    hop: dict[int, int] = {target: 0}
    todo = deque([target])
    while todo:
        c = todo.popleft()
        r, k = divmod(c, width)
        for cmd in range(1, 5):
            dr, dc = DELTAS[cmd]
            nr, nk = r - dr, k - dc   # the cell from which `cmd` leads to c
            if 0 <= nr < height and 0 <= nk < width:
                n = nr * width + nk
                if free[n] and n not in hop:
                    hop[n] = cmd
                    todo.append(n)
    return hop


def greedy_mealy(width: int, height: int, free: tuple[bool, ...], targets: list[int],
                 initial: list[int], max_steps: int = 40) -> Mealy:
    """A robot strategy over the reachable (inputs, outputs) states (see the module docstring).

    Environment moves: the position follows the last command (when the
    sensor of that direction was free), the target may change only when
    reached (to any of ``targets``), the sensors show the static map with
    at most one free neighbour taken by another robot.
    """
    n_cells = width * height
    tset = sorted(set(targets))
    hops = {t: _next_hop(width, height, free, t) for t in tset}
    inputs = (Variable("sensor_up", BOOL, "env"), Variable("sensor_down", BOOL, "env"),
              Variable("sensor_left", BOOL, "env"), Variable("sensor_right", BOOL, "env"),
              Variable("position", Domain.int_range(0, n_cells - 1), "env"),
              Variable("target", Domain.int_range(0, n_cells - 1), "env"))
    outputs = (Variable("command", Domain.enum(list(COMMANDS)), "sys"),
               Variable("steps", Domain.int_range(0, max_steps), "sys"))

    def answer(sensors: tuple[int, ...], pos: int, tgt: int) -> int:
        cmd = hops[tgt].get(pos, 0)
        return cmd if cmd and sensors[cmd - 1] else 0

    index: dict[tuple[int, ...], int] = {}
    states: list[list[int]] = []
    succ: list[list[int]] = []

    def node(s: tuple[int, ...]) -> int:
        if s not in index:
            index[s] = len(states)
            states.append(list(s))
            succ.append([])
            todo.append(s)
        return index[s]

    todo: deque[tuple[int, ...]] = deque()
    grid = _Grid(width, height, free)

    def readings(pos: int) -> list[tuple[int, ...]]:
        # the static map, and the map with one free neighbour taken by another robot
        base = tuple(int(step_cell(grid, pos, c) is not None) for c in (1, 2, 3, 4))  # type: ignore[arg-type]
        out = [base]
        for j in range(4):
            if base[j]:
                out.append(tuple(0 if k == j else b for k, b in enumerate(base)))
        return out

    init = []
    for p in initial:
        for t in tset:
            for sv in readings(p):
                init.append(node(sv + (p, t, answer(sv, p, t), 0)))
    while todo:
        s = todo.popleft()
        i = index[s]
        sv, pos, tgt, cmd, steps = s[:4], s[4], s[5], s[6], s[7]
        nxt = step_cell(grid, pos, cmd) if cmd else pos  # type: ignore[arg-type]
        npos = pos if nxt is None else nxt
        moved = int(npos != pos)
        nsteps = min(steps + moved, max_steps)
        tgts = tset if pos == tgt else [tgt]
        for t in tgts:
            for nsv in readings(npos):
                succ[i].append(node(nsv + (npos, t, answer(nsv, npos, t), nsteps)))
    return Mealy.from_lists(inputs, outputs, states, [0] * len(states), init, succ)


@dataclass(frozen=True)
class _Grid:
    width: int
    height: int
    free: tuple[bool, ...]


CORRIDOR_TOML = '''
name = "corridor"
map = """
A . . 1
2 # 3 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "2"
t2 = 2
t3 = "1"
t4 = { at = "3", after = ["t3"] }
'''


def scenario_of(text: str) -> Any:
    from mcsynth.robots.scenario import parse_scenario
    return parse_scenario(text)


@dataclass
class FlowDesign:
    scenario: Any
    machines: dict[str, Mealy]
    allocation: dict[str, tuple[str, ...]]
    design: RosDesign


def flow_design(scenario: Any, *, robust: bool = True) -> FlowDesign:
    """Steps 1-7 of the flow on ``scenario``; the design of its validated allocation."""
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    res = run_flow(scenario, FlowOptions(robust=robust))
    assert res.allocation is not None and res.validation is not None and res.validation.passed, \
        f"the flow did not validate {scenario.name}"
    alloc = {r: tuple(ts) for r, ts in res.allocation.robots.items()}
    return FlowDesign(scenario, dict(res.machines), alloc,
                      design_from_scenario(scenario, res.machines, alloc))


def flow_trace(fd: FlowDesign) -> Any:
    """The flow's system-level simulation of the design's initial condition (a Trace)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    system = compose(fd.scenario, fd.machines, fd.allocation)
    tr = run_trace(system, [r.initial for r in fd.design.robots], horizon=10_000)
    assert tr.status == Status.OK, tr.status
    return tr


@functools.lru_cache(maxsize=1)
def _greedy_corridor_mealy() -> Mealy:
    free = (True, True, True, True, True, False, True, True)
    return greedy_mealy(4, 2, free, [4, 2, 3, 6, 0, 7], [0, 7])


@functools.lru_cache(maxsize=8)
def greedy_design(names: tuple[str, str] = ("r1", "r2"),
                  task_names: tuple[str, ...] = ("t1", "t2", "t3", "t4"),
                  name: str = "greedy") -> RosDesign:
    """The corridor with :func:`greedy_mealy` strategies and any robot/task names."""
    width, height = 4, 2
    free = (True, True, True, True, True, False, True, True)
    cells = [4, 2, 3, 6]
    m = _greedy_corridor_mealy()
    tasks = tuple(Task(n, c) for n, c in zip(task_names, cells))
    # as the flow's scenarios: a robot may hold on any target and on its own start
    return RosDesign(name, width, height, free,
                     (RobotDesign(names[0], 0, m, (0, 1), frozenset(cells + [0])),
                      RobotDesign(names[1], 7, m, (2, 3), frozenset(cells + [7]))), tasks)


GREEDY_TOML = '''
name = "greedy"
map = """
A . . 3
1 # 4 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "1"
t2 = 2
t3 = "3"
t4 = "4"
'''


def greedy_trace(design: RosDesign) -> Any:
    """The flow's simulation of :func:`greedy_design` (same grid, machines, allocation)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    scen = scenario_of(GREEDY_TOML)
    machines = {"r1": design.robots[0].strategy, "r2": design.robots[1].strategy}
    system = compose(scen, machines, {"r1": ["t1", "t2"], "r2": ["t3", "t4"]})
    tr = run_trace(system, [0, 7], horizon=1000)
    assert tr.status == Status.OK, tr.status
    return tr


# ------------------------------------------------------------------ ROS processes

def ros_available() -> bool:
    return bool(shutil.which("catkin_make") and shutil.which("roscore")
                and os.path.exists(DEBIAN_PY))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ros_env(port: int, ros_home: Path) -> dict[str, str]:
    """An environment for ROS commands: Debian's python first, no pyenv python path."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTHON", "ROS_", "PYENV", "VIRTUAL_ENV", "CMAKE_PREFIX"))}
    env["PATH"] = "/usr/bin:/bin:" + env.get("PATH", "")
    env["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}"
    env["ROS_IP"] = "127.0.0.1"
    env["ROS_HOME"] = str(ros_home)
    env["ROS_LOG_DIR"] = str(ros_home / "log")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _stop(proc: subprocess.Popen[Any], sig: int = signal.SIGINT, grace: float = 10.0) -> None:
    """Stop a process started with start_new_session=True, and its whole group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            pass
    try:  # whatever is left of the group (children that outlived their parent)
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    if proc.poll() is None:
        proc.wait(5)


def build_workspace(ws: Path, log: Path, timeout: float = 300.0,
                    werror: bool = True) -> float:
    """``catkin_make`` in ``ws`` (warnings as errors); returns wall seconds."""
    flags = "-Wall -Wextra -Werror" if werror else "-Wall -Wextra"
    cmd = ["catkin_make", "-C", str(ws), "-DPYTHON_EXECUTABLE=/usr/bin/python3", f"-DCMAKE_CXX_FLAGS={flags}",
           "-DCATKIN_ENABLE_TESTING=OFF", "-j2"]
    env = ros_env(11311, ws / ".ros_home")
    env["PWD"] = str(ws)
    t0 = time.perf_counter()
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=ws, env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            rc = proc.wait(timeout)
        except subprocess.TimeoutExpired:
            _stop(proc, signal.SIGTERM)
            raise AssertionError(f"catkin_make timed out after {timeout} s; see {log}")
        finally:
            _stop(proc, signal.SIGTERM, 1.0)
    if rc != 0:
        raise AssertionError(f"catkin_make failed ({rc}):\n{log.read_text()[-6000:]}")
    return time.perf_counter() - t0


class RosMaster:
    """``roscore -p PORT`` in its own session; stopped (by process group) on exit."""

    def __init__(self, home: Path) -> None:
        self.port = free_port()
        self.home = home
        self.home.mkdir(parents=True, exist_ok=True)
        self.env = ros_env(self.port, home)
        self.proc: subprocess.Popen[Any] | None = None

    def __enter__(self) -> "RosMaster":
        self.log = open(self.home / "roscore.log", "w")
        self.proc = subprocess.Popen(["roscore", "-p", str(self.port)], env=self.env,
                                     stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"roscore exited: {(self.home / 'roscore.log').read_text()}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    break
            except OSError:
                time.sleep(0.1)
        else:
            self.__exit__()
            raise AssertionError("roscore did not come up")
        # the master answers before the parameter server is set up: wait for /run_id
        out = ""
        while time.monotonic() < deadline:
            r = subprocess.run([DEBIAN_PY, "-c", "import rosgraph;print(rosgraph.Master('/t')"
                                ".getParam('/run_id'))"],
                               env=self.env, capture_output=True, text=True, timeout=20)
            out = r.stdout
            if r.returncode == 0:
                break
            time.sleep(0.2)
        else:
            self.__exit__()
            raise AssertionError(f"roscore parameter server not ready: {out}")
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc is not None:
            _stop(self.proc)
            self.proc = None
        self.log.close()


@dataclass
class LaunchResult:
    wall_s: float
    returncode: int
    log: str
    bag: Path


def run_launch(master: RosMaster, ws: Path, launch: str, bag: Path, topics: list[str],
               timeout: float = 60.0, package: str = "mcsynth_control") -> LaunchResult:
    """Record ``topics`` into ``bag`` while ``roslaunch package launch`` runs (with a timeout)."""
    setup = ws / "devel" / "setup.bash"
    env = dict(master.env)
    prefix = f"set +u; source {setup}; export ROS_MASTER_URI={env['ROS_MASTER_URI']}; "
    rec = subprocess.Popen(
        ["bash", "-c", prefix + "exec rosbag record -O " + str(bag) + " " + " ".join(topics)],
        env=env, stdout=open(master.home / "rosbag.log", "w"), stderr=subprocess.STDOUT,
        start_new_session=True)
    launch_log = master.home / f"{launch}.log"
    lp: subprocess.Popen[Any] | None = None
    try:
        t0 = time.perf_counter()
        with open(launch_log, "w") as out:
            lp = subprocess.Popen(
                ["bash", "-c", prefix + f"exec roslaunch --wait {package} {launch} "
                 "extra_subscribers:=1"],
                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
            try:
                rc = lp.wait(timeout)
            except subprocess.TimeoutExpired:
                rc = -999
        wall = time.perf_counter() - t0
    finally:
        if lp is not None:
            _stop(lp)
        time.sleep(0.5)     # let the recorder write what is in flight
        _stop(rec)
    text = launch_log.read_text(errors="replace")
    if rc == -999:
        raise AssertionError(f"{launch} did not finish within {timeout} s:\n{text[-5000:]}")
    return LaunchResult(wall, rc, text, bag)


_READ_BAG = r"""
import json, sys, rosbag
out = {}
with rosbag.Bag(sys.argv[1]) as bag:
    for topic, msg, t in bag.read_messages():
        rec = {"t": t.to_sec()}
        if topic.endswith("/odom"):
            p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
            rec.update(x=p.x, y=p.y, qz=q.z, qw=q.w, qx=q.x, qy=q.y, v=tw.linear.x, w=tw.angular.z)
        elif topic.endswith("/cmd_vel"):
            rec.update(v=msg.linear.x, vy=msg.linear.y, w=msg.angular.z)
        elif hasattr(msg, "__slots__"):
            for s in msg.__slots__:
                v = getattr(msg, s)
                if isinstance(v, (bool, int, float, str)):
                    rec[s] = v
                elif isinstance(v, (list, tuple)):
                    rec[s] = list(v)
        out.setdefault(topic, []).append(rec)
json.dump(out, sys.stdout)
"""


def read_bag(bag: Path, env: dict[str, str]) -> dict[str, list[dict[str, Any]]]:
    """Messages of a bag by topic, in recording order, as plain dicts."""
    r = subprocess.run([DEBIAN_PY, "-c", _READ_BAG, str(bag)], env=env, capture_output=True,
                       text=True, timeout=120)
    if r.returncode != 0:
        raise AssertionError(f"reading {bag} failed: {r.stderr[-3000:]}")
    data: dict[str, list[dict[str, Any]]] = json.loads(r.stdout)
    return data


def by_round(msgs: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    for m in msgs:
        assert m["round"] not in out, f"round {m['round']} published twice"
        out[m["round"]] = m
    return out


@dataclass
class BagRun:
    final_round: int                  # the round in which the mission was complete
    positions: list[list[int]]        # per round, per robot
    targets: list[list[int]]          # per round, per robot (the MissionState answers)
    steps: list[int]                  # moves per robot
    reached: list[int]                # tasks reached per robot at the end
    reached_per_round: list[list[int]]  # tasks reached per robot, per round
    messages: dict[str, int]
    deviations: int
    done: bool


def analyse_bag(design: RosDesign, data: dict[str, list[dict[str, Any]]]) -> BagRun:
    """The run as recorded: positions and targets per round, steps, counts."""
    n = len(design.robots)
    world = by_round(data.get("/environment/state", []))
    mission = by_round(data.get("/mission/state", []))
    k_last = max(world) if world else -1
    assert sorted(world) == list(range(k_last + 1)), "world states missing in the bag"
    assert sorted(mission) == sorted(world), "mission answers missing in the bag"
    positions = [list(world[k]["position"]) for k in range(k_last + 1)]
    targets = [list(mission[k]["target"]) for k in range(k_last + 1)]
    steps = [sum(positions[k][i] != positions[k + 1][i] for k in range(k_last))
             for i in range(n)]
    done = bool(mission[k_last]["done"]) if mission else False
    for i in range(n):
        env = by_round(data.get(f"/r{i + 1:02d}/environment/output", []))
        assert sorted(env) == list(range(k_last)), f"robot {i}: environment outputs missing"
        for k, e in env.items():
            assert e["position"] == positions[k][i] and e["target"] == targets[k][i]
    deviations = sum(bool(m.get("deviated")) for i in range(n)
                     for m in data.get(f"/r{i + 1:02d}/robot/output", []))
    per_round = [list(mission[k]["reached"]) for k in range(k_last + 1)]
    reached = per_round[-1] if per_round else [0] * n
    counts = {t: len(v) for t, v in data.items()}
    return BagRun(k_last, positions, targets, steps, reached, per_round, counts, deviations, done)


@dataclass
class Workspace:
    root: Path
    build_s: float


def iter_pairs(xs: list[Any]) -> Iterator[tuple[Any, Any]]:
    return zip(xs, xs[1:])


def tmp_home() -> Path:
    return Path(tempfile.mkdtemp(prefix="mcsynth-ros-"))


def design_dir_trace(design_dir: Path, initial: list[int]) -> Any:
    """The flow's simulation of a design directory's allocation from ``initial`` (a Trace)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    from mcsynth.formats.strategy_json import read_strategy
    from mcsynth.robots.scenario import load_scenario
    scen = load_scenario(design_dir / "scenario.toml")
    machines = {r: read_strategy(design_dir / "strategies" / f"{r}.json") for r in scen.robot_names}
    alloc = json.loads((design_dir / "allocation.json").read_text())["robots"]
    system = compose(scen, machines, alloc)
    tr = run_trace(system, initial, horizon=10_000)
    assert tr.status == Status.OK, tr.status
    return tr
