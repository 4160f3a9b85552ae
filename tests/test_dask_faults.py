"""Dask losing a worker or its scheduler (issue 17): real ``dask scheduler`` and
``dask worker`` processes on 127.0.0.1, a real ``mcsynth flow --executor dask://...``,
and a SIGKILL at the moment the flow's shared data is broadcast (a worker preload,
tests/dask_kill_preload.py, fires it from inside the worker's handler).  A lost worker
leaves the design equal to the local executor's; when Dask loses every worker the local
pool finishes the run with a one-line warning; a lost scheduler is one line, exit 1."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "encodings" / "scenarios" / "flow_corridor_starts.toml"
PRELOAD = Path(__file__).resolve().parent / "dask_kill_preload.py"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """A scheduler and ``workers`` worker processes (each under its nanny, unless
    ``nanny`` is false); ``kill_on`` arms the preload in every worker."""

    def __init__(self, tmp: Path, kill_on: str, victim: str = "self", once: bool = True,
                 workers: int = 2, nanny: bool = True) -> None:
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.marker = tmp / "killed"
        self.procs: list[subprocess.Popen[bytes]] = []
        log = open(tmp / "dask.log", "wb")
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", str(self.port), "--no-dashboard"], stdout=log, stderr=log)
        self.procs.append(self.scheduler)
        env = {**os.environ, "MCSYNTH_TEST_KILL_ON": kill_on,
               "MCSYNTH_TEST_KILL_PID": str(self.scheduler.pid) if victim == "scheduler" else ""}
        if once:
            env["MCSYNTH_TEST_KILL_MARKER"] = str(self.marker)
        for _ in range(workers):
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://{self.address}",
                 "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                 "--preload", str(PRELOAD), *([] if nanny else ["--no-nanny"])],
                stdout=log, stderr=log, env=env))
        with distributed.Client(f"tcp://{self.address}", timeout=60) as c:
            c.wait_for_workers(workers, timeout=120)

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 20
        for p in self.procs:
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def cluster_factory(tmp_path: Path) -> Iterator[Any]:
    made: list[Cluster] = []

    def make(**kw: Any) -> Cluster:
        c = Cluster(tmp_path, **kw)
        made.append(c)
        return c
    yield make
    for c in made:
        c.close()


def flow(out: Path, executor: str, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", "flow", str(SCENARIO), "-o", str(out),
                           "-q", "--no-ros", "--max-allocations", "2", "--executor", executor,
                           *args], capture_output=True, text=True, timeout=400,
                          env={**os.environ, "MCSYNTH_DEBUG": "", **env})


def design(out: Path) -> dict[str, Any]:
    """What must not depend on the executor: the verdict, the allocations, validation's
    counts and failure, and the strategies' content (without their date line)."""
    fj = json.loads((out / "flow.json").read_text())
    vj = json.loads((out / "validation.json").read_text())
    strategies = {}
    for p in sorted((out / "strategies").glob("*.json")):
        s = json.loads(p.read_text())
        s.pop("date", None)
        strategies[p.name] = s
    return {"flow": {k: fj.get(k) for k in ("verdict", "allocation", "allocations_tried",
                                            "initial_conditions_validated", "validation_counts",
                                            "failure")},
            "validation": {k: vj.get(k) for k in ("passed", "initial_conditions", "counts",
                                                  "first_failing", "failure")},
            "strategies": strategies}


@pytest.fixture(scope="module")
def local_design(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("local") / "design"
    r = flow(out, "local")
    assert r.returncode == 3, r.stderr
    d = design(out)
    assert d["flow"]["verdict"] == "fails" and d["flow"]["initial_conditions_validated"] == 9
    # two allocations with robots that only wait, two more after the make-way repair
    assert len(d["flow"]["allocations_tried"]) == 4 and d["strategies"]
    return d


@pytest.mark.parametrize("kill_on", ["update_data", "gather"])
def test_worker_killed_during_the_broadcast_gives_the_local_design(
        cluster_factory: Any, tmp_path: Path, local_design: dict[str, Any], kill_on: str) -> None:
    c = cluster_factory(kill_on=kill_on)
    out = tmp_path / "design"
    r = flow(out, f"dask://{c.address}")
    assert c.marker.exists(), "no worker was killed: the broadcast was not reached"
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert design(out) == local_design
    assert json.loads((out / "validation.json").read_text())["executor"].startswith("dask://")


def test_worker_of_mcsynths_own_cluster_killed_during_the_broadcast(
        tmp_path: Path, local_design: dict[str, Any]) -> None:
    # --executor dask starts a LocalCluster; Dask's configuration (from the environment)
    # gives its workers the same preload
    marker = tmp_path / "killed"
    out = tmp_path / "design"
    r = flow(out, "dask", "--workers", "2", MCSYNTH_TEST_KILL_ON="gather",
             MCSYNTH_TEST_KILL_MARKER=str(marker),
             DASK_DISTRIBUTED__WORKER__PRELOAD=json.dumps([str(PRELOAD)]))
    assert marker.exists(), "no worker was killed: the broadcast was not reached"
    assert r.returncode == 3 and r.stderr == "", r.stderr
    assert design(out) == local_design


def test_every_worker_lost_falls_back_to_the_local_executor(
        cluster_factory: Any, tmp_path: Path, local_design: dict[str, Any]) -> None:
    # no nanny to restart them, and every worker dies as the data reaches it
    c = cluster_factory(kill_on="update_data", once=False, nanny=False)
    out = tmp_path / "design"
    t0 = time.monotonic()
    r = flow(out, f"dask://{c.address}")
    assert r.returncode == 3, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"mcsynth: warning: Dask at tcp://{c.address}")
    assert "the local executor runs" in lines[0]
    assert design(out) == local_design
    assert time.monotonic() - t0 < 120
    assert all(p.poll() is not None for p in c.procs[1:])     # both workers were killed


def test_scheduler_killed_during_the_broadcast_is_one_line(cluster_factory: Any,
                                                           tmp_path: Path) -> None:
    c = cluster_factory(kill_on="update_data", victim="scheduler")
    t0 = time.monotonic()
    r = flow(tmp_path / "design", f"dask://{c.address}")
    assert c.marker.exists() and c.scheduler.wait(timeout=10) == -signal.SIGKILL
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert r.stderr.splitlines() == [
        f"mcsynth: lost the Dask scheduler at tcp://{c.address}: it no longer accepts "
        "connections; the run stopped"], r.stderr
    assert time.monotonic() - t0 < 60


def test_scheduler_killed_mid_validation_is_one_error(cluster_factory: Any) -> None:
    from test_flow_dask import OPEN, _reference

    from mcsynth.errors import McsynthError
    from mcsynth.flow.validate import validate
    from mcsynth.parallel import parse_executor

    c = cluster_factory(kill_on="none")
    system, initial, robots = _reference(OPEN)
    killed: list[int] = []

    def kill_scheduler(done: int, total: int) -> None:
        if done >= 1 and not killed:
            c.scheduler.send_signal(signal.SIGKILL)
            killed.append(done)

    with pytest.raises(McsynthError) as e:
        validate(system, initial, horizon=200, robots=robots, chunk_size=20,
                 executor=parse_executor(f"dask://{c.address}"), chunk_progress=kill_scheduler,
                 timeout=120)
    assert killed and type(e.value) is McsynthError
    assert str(e.value) == (f"lost the Dask scheduler at tcp://{c.address}: it no longer "
                            "accepts connections; the run stopped")
