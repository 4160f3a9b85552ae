"""Building and running generated ROS 1 workspaces: catkin_make, roscore, roslaunch, rosbag.

Used by the ROS tests and the code generation benchmark.  Every process is
started in its own session (``start_new_session=True``) and stopped by its
process group, never by name, so a failed run leaves nothing behind;
roscore gets a free port of its own, so runs can proceed side by side.
Debian's ROS 1 Python (``/usr/bin/python3``, which has rospy and rosbag)
reads bags in a subprocess, since the calling interpreter may not.
:func:`analyse_bag` turns a recorded run of the lock-step system of
:mod:`mcsynth.codegen.ros` into positions and targets per round, steps,
targets reached and message counts.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcsynth.codegen.design import RosDesign

__all__ = [
    "DEBIAN_PY", "ros_available", "free_port", "ros_env", "build_workspace", "RosMaster",
    "LaunchResult", "run_launch", "read_bag", "by_round", "BagRun", "analyse_bag", "tmp_home",
]

DEBIAN_PY = "/usr/bin/python3"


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


def _group_members(pgid: int) -> list[int]:
    """Live (non-zombie) processes of process group ``pgid``, from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        # fields after the command name (which may contain spaces): state ppid pgrp ...
        fields = stat[stat.rfind(")") + 2:].split()
        if len(fields) > 2 and fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(d))
    return out


def _stop(proc: subprocess.Popen[Any], sig: int = signal.SIGINT, grace: float = 10.0) -> None:
    """Stop a process started with start_new_session=True, and its whole group.

    The leader may exit before its children (``rosbag record`` is a wrapper
    around the recorder, which still has to close the bag): wait for every
    member of the group, up to ``grace`` seconds, before killing what is left.
    """
    end = time.monotonic() + grace
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(max(end - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            pass
    while _group_members(proc.pid) and time.monotonic() < end:
        time.sleep(0.1)
    try:  # whatever is left of the group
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
            raise RuntimeError(f"catkin_make timed out after {timeout} s; see {log}")
        finally:
            _stop(proc, signal.SIGTERM, 1.0)
    if rc != 0:
        raise RuntimeError(f"catkin_make failed ({rc}):\n{log.read_text()[-6000:]}")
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
        try:
            self._wait_ready(time.monotonic() + 30)
        except BaseException:
            self.__exit__()   # whatever went wrong, leave nothing running
            raise
        return self

    def _wait_ready(self, deadline: float) -> None:
        assert self.proc is not None
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"roscore exited: {(self.home / 'roscore.log').read_text()}")
            if time.monotonic() > deadline:
                raise RuntimeError("roscore did not come up")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    break
            except OSError:
                time.sleep(0.1)
        # the master answers before the parameter server is set up: wait for /run_id
        while True:
            r = subprocess.run([DEBIAN_PY, "-c", "import rosgraph;print(rosgraph.Master('/t')"
                                ".getParam('/run_id'))"],
                               env=self.env, capture_output=True, text=True, timeout=30)
            if r.returncode == 0:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"roscore parameter server not ready: {r.stderr[-500:]}")
            time.sleep(0.2)

    def __exit__(self, *exc: object) -> None:
        if self.proc is not None:
            # roscore starts rosmaster and rosout in sessions of their own: learn their
            # pids before stopping roscore, and stop whatever outlives it by pid
            pids = _node_pids(self.env, master=True) if self.proc.poll() is None else []
            _stop(self.proc)
            _stop_pids(pids, self.env["ROS_MASTER_URI"])
            self.proc = None
        self.log.close()


@dataclass
class LaunchResult:
    """A finished launch: wall seconds, roslaunch's exit code, its output, the bag."""

    wall_s: float
    returncode: int
    log: str
    bag: Path


def run_launch(master: RosMaster, ws: Path, launch: str, bag: Path, topics: list[str],
               timeout: float = 60.0, package: str = "mcsynth_control") -> LaunchResult:
    """Record ``topics`` into ``bag`` while ``roslaunch package launch`` runs (with a timeout)."""
    q = shlex.quote
    setup = ws / "devel" / "setup.bash"
    env = dict(master.env)
    prefix = f"set +u; source {q(str(setup))}; export ROS_MASTER_URI={q(env['ROS_MASTER_URI'])}; "
    rec_log = open(master.home / "rosbag.log", "w")
    rec = subprocess.Popen(
        ["bash", "-c", prefix + "exec rosbag record -O " + q(str(bag)) + " "
         + " ".join(q(t) for t in topics)],
        env=env, stdout=rec_log, stderr=subprocess.STDOUT, start_new_session=True)
    launch_log = master.home / "launch.log"
    lp: subprocess.Popen[Any] | None = None
    try:
        t0 = time.perf_counter()
        with open(launch_log, "w") as out:
            # extra_subscribers:=1 -- every node waits until the recorder listens too
            lp = subprocess.Popen(
                ["bash", "-c", prefix + f"exec roslaunch --wait {q(package)} {q(launch)} "
                 "extra_subscribers:=1"],
                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
            try:
                rc = lp.wait(timeout)
            except subprocess.TimeoutExpired:
                rc = -999
        wall = time.perf_counter() - t0
    finally:
        # roslaunch starts every node in a session of its own: learn their pids from the
        # master first, so that nodes outliving a killed roslaunch are stopped by pid
        pids = _node_pids(env) if lp is not None and lp.poll() is None else []
        if lp is not None:
            _stop(lp)
        _stop_pids(pids, env["ROS_MASTER_URI"])
        time.sleep(0.5)     # let the recorder write what is in flight
        _stop(rec, grace=60.0)   # closing a bag can take long on a loaded machine
        rec_log.close()
    active = bag.with_name(bag.name + ".active")
    if not bag.exists() and active.exists():
        # the recorder was killed before it closed the bag: rebuild its index
        subprocess.run(["bash", "-c", prefix + f"exec rosbag reindex {q(str(active))}"],
                       env=env, capture_output=True, timeout=120)
        if active.exists():
            os.replace(active, bag)
    text = launch_log.read_text(errors="replace")
    if rc == -999:
        raise RuntimeError(f"{launch} did not finish within {timeout} s:\n{text[-5000:]}")
    return LaunchResult(wall, rc, text, bag)


_NODE_PIDS = r"""
import sys, rosgraph, xmlrpc.client
m = rosgraph.Master("/mcsynth_pids")
if sys.argv[1:] == ["master"]:
    print(m.getPid())
names = set()
for kind in m.getSystemState():
    for _, nodes in kind:
        names.update(nodes)
for n in sorted(names):
    try:
        print(xmlrpc.client.ServerProxy(m.lookupNode(n)).getPid("/mcsynth_pids")[2])
    except Exception:
        pass
"""


def _node_pids(env: dict[str, str], master: bool = False) -> list[int]:
    """Pids of the nodes registered with the master of ``env`` (and of the master itself)."""
    try:
        r = subprocess.run([DEBIAN_PY, "-c", _NODE_PIDS] + (["master"] if master else []),
                           env=env, capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        return []
    return [int(x) for x in r.stdout.split() if x.isdigit()]


def _stop_pids(pids: list[int], master_uri: str) -> None:
    """Stop the session of each pid that still runs against ``master_uri``."""
    for pid in pids:
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes()
        except OSError:
            continue   # already gone
        if f"ROS_MASTER_URI={master_uri}".encode() not in environ.split(b"\0"):
            continue   # the pid was reused by an unrelated process
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(pid, sig)   # roslaunch made each node a session leader
            except (ProcessLookupError, PermissionError):
                break
            time.sleep(0.5)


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
        raise RuntimeError(f"reading {bag} failed: {r.stderr[-3000:]}")
    data: dict[str, list[dict[str, Any]]] = json.loads(r.stdout)
    return data


def by_round(msgs: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    for m in msgs:
        if m["round"] in out:
            raise RuntimeError(f"round {m['round']} published twice")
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
    if sorted(world) != list(range(k_last + 1)) or sorted(mission) != sorted(world):
        raise RuntimeError("world states or mission answers missing in the bag")
    positions = [list(world[k]["position"]) for k in range(k_last + 1)]
    targets = [list(mission[k]["target"]) for k in range(k_last + 1)]
    steps = [sum(positions[k][i] != positions[k + 1][i] for k in range(k_last))
             for i in range(n)]
    done = bool(mission[k_last]["done"]) if mission else False
    for i in range(n):
        env = by_round(data.get(f"/r{i + 1:02d}/environment/output", []))
        if sorted(env) != list(range(k_last)) or any(
                e["position"] != positions[k][i] or e["target"] != targets[k][i]
                for k, e in env.items()):
            raise RuntimeError(f"robot {i + 1}: environment outputs missing or inconsistent")
    deviations = sum(bool(m.get("deviated")) for i in range(n)
                     for m in data.get(f"/r{i + 1:02d}/robot/output", []))
    per_round = [list(mission[k]["reached"]) for k in range(k_last + 1)]
    reached = per_round[-1] if per_round else [0] * n
    counts = {t: len(v) for t, v in data.items()}
    return BagRun(k_last, positions, targets, steps, reached, per_round, counts, deviations, done)




def tmp_home() -> Path:
    """A fresh ROS_HOME (logs) for one run."""
    return Path(tempfile.mkdtemp(prefix="mcsynth-ros-"))
