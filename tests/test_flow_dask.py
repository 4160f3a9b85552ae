"""Validation scaled out (issue 10): the verdict, the count of initial conditions and the
counterexample do not depend on the executor, the chunking or a Dask worker killed mid-run;
a chunk failing inside mcsynth is reported."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest
from click.testing import CliRunner

from mcsynth.bench.flow_bench import rooms_scenario
from mcsynth.cli.main import cli
from mcsynth.errors import TimeoutExpired
from mcsynth.flow.pipeline import FlowOptions, FlowResult, run_flow
from mcsynth.flow.reference import policy_mealy
from mcsynth.flow.simulate import ComposedSystem, Status, run_batch
from mcsynth.flow.validate import (KIND, Validation, admissible_initial_conditions,
                                   count_initial_conditions, validate)
from mcsynth.parallel import ChunkFailed, ExecutorSpec, parse_executor
from mcsynth.robots import load_scenario, parse_scenario

distributed = pytest.importorskip("distributed")

SCEN = Path(__file__).resolve().parent.parent / "encodings" / "scenarios"

# an open grid where the plain reference machines fail whenever two robots meet
# (their sensors show the static map only) and pass otherwise: mixed outcomes
OPEN = """name = "open_mixed"
map = '''
. . . . . .
. . . . . .
. . . . . .
. . . . . .
. . . . . .
'''
[robots]
r1 = [0, 1, 2, 6, 7, 8, 12, 13, 14]
r2 = [3, 4, 5, 9, 10, 11, 15, 16, 17]
r3 = [24, 25, 26, 27, 18, 19, 20, 21]
[targets]
t1 = 29
t2 = 24
t3 = 5
"""


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  silence_logs=40) as c:
        yield c


def _dask(cluster: Any) -> ExecutorSpec:
    return parse_executor(cluster.scheduler_address.replace("tcp://", "dask://"))


def _reference(text: str) -> tuple[ComposedSystem, list[tuple[int, ...]], tuple[str, ...]]:
    s = parse_scenario(text, "scenario.toml")
    machines = {r: policy_mealy(s.grid, s.allowed_targets(r), robust=False, suffix=r)
                for r in s.robot_names}
    r = run_flow(s, FlowOptions(max_allocations=1, contracts=False, executor="inprocess"),
                 machines=machines)
    assert r.allocation is not None
    return r.system(r.allocation), [x.initial for x in s.robots], s.robot_names


def _oracle(system: ComposedSystem, initial: list[tuple[int, ...]], horizon: int
            ) -> tuple[int, dict[str, int], tuple[int, ...] | None, tuple[int, ...] | None]:
    """One unchunked batch over the whole enumeration: count, counts, first and shortest failure."""
    ics = admissible_initial_conditions(initial)
    res, _ = run_batch(system, ics, horizon=horizon)
    kinds, n = np.unique(res.status, return_counts=True)
    counts = {KIND[Status(int(k))]: int(c) for k, c in zip(kinds, n)}
    failing = np.nonzero(res.status != Status.OK)[0]
    if failing.size == 0:
        return ics.shape[0], counts, None, None
    first = tuple(int(c) for c in ics[failing[0]])
    shortest = tuple(int(c) for c in ics[failing[np.argmin(res.step[failing])]])
    return ics.shape[0], counts, first, shortest


def _key(v: Validation) -> tuple[Any, ...]:
    f = v.failure
    return (v.passed, v.initial_conditions, dict(v.counts), dict(v.worst_finish),
            v.first_failing, v.first_failing_index, v.first_failing_kind,
            None if f is None else (f.kind, f.step, f.initial, f.message, f.failing_runs,
                                    f.blame.message, f.trace.cells.tolist()))


def _executors(cluster: Any) -> list[ExecutorSpec]:
    return [ExecutorSpec("inprocess"), ExecutorSpec("local", workers=2), _dask(cluster)]


@pytest.mark.parametrize("text, passes", [(OPEN, False), (rooms_scenario(3, 4), True)],
                         ids=["mixed", "rooms"])
def test_executors_and_chunkings_agree_with_one_batch(cluster: Any, text: str,
                                                     passes: bool) -> None:
    system, initial, robots = _reference(text)
    n, counts, first, shortest = _oracle(system, initial, 200)
    assert n == count_initial_conditions(initial) > 500
    runs = {}
    for spec in _executors(cluster):
        for chunk in (n, 97):
            v = validate(system, initial, horizon=200, robots=robots, executor=spec,
                         chunk_size=chunk)
            assert v.chunks == -(-n // chunk)
            # local falls back to in-process below two chunks' worth of initial conditions
            assert v.executor == ("inprocess" if spec.kind == "local" and chunk == n else str(spec))
            runs[(str(spec), chunk)] = _key(v)
            assert v.passed is passes and v.initial_conditions == n and dict(v.counts) == counts
            assert v.first_failing == first
            assert (v.failure.initial if v.failure else None) == shortest
    assert len(set(map(repr, runs.values()))) == 1, runs.keys()
    assert (first is None) is passes


@pytest.fixture(scope="module")
def corridor_inprocess() -> FlowResult:
    # the paper's robots, without the file's order (which is there for the make-way
    # repair of the robust robots): the shortest failing run then starts elsewhere than
    # the first failing initial condition, so both selections of the merge are exercised
    text = (SCEN / "flow_corridor_starts.toml").read_text(encoding="utf-8").replace(
        'order = [["drop_right", "drop_left"]]\n', "")
    return run_flow(parse_scenario(text, "flow_corridor_starts.toml"),
                    FlowOptions(robust=False, executor="inprocess", max_allocations=2,
                                chunk_size=2))


def test_synthesized_failing_flow_same_on_every_executor(cluster: Any,
                                                         corridor_inprocess: FlowResult) -> None:
    base = corridor_inprocess
    assert base.verdict == "fails"
    assert base.validation is not None and base.validation.initial_conditions == 9
    assert base.validation.failure is not None
    # the paper's robot contracts: the robots meet, a sensor assumption breaks
    assert base.validation.failure.kind == "assumption"
    # the first failing initial condition and the shortest failing run differ (and sit in
    # different chunks of 2): both selections of the merge are exercised
    assert base.validation.first_failing_index == 0
    assert base.validation.first_failing != base.validation.failure.initial
    for ex in ("local", _dask(cluster)):
        r = run_flow(base.scenario, FlowOptions(robust=False, executor=str(ex), workers=2,
                                                max_allocations=2, chunk_size=2),
                     machines=base.machines)
        assert r.verdict == base.verdict
        assert [a.robots for a, _ in r.tried] == [a.robots for a, _ in base.tried]
        assert [_key(v) for _, v in r.tried] == [_key(v) for _, v in base.tried]


def test_flow_with_dask_starts_and_stops_its_own_cluster() -> None:
    scen = load_scenario(SCEN / "flow_two_rooms.toml")
    base = run_flow(scen, FlowOptions(executor="inprocess"))
    seen: list[tuple[str, int, int | None]] = []
    r = run_flow(scen, FlowOptions(executor="dask", workers=2, chunk_size=2),
                 progress=lambda step, done, total: seen.append((step, done, total)),
                 machines=base.machines)
    assert r.verdict == base.verdict == "validated"
    assert r.validation is not None and base.validation is not None
    assert r.validation.executor.startswith("dask://127.0.0.1:")
    assert _key(r.validation) == _key(base.validation)
    # progress across the cluster: chunks done / total and initial conditions done / total
    assert ("validate chunks", 4, 4) in seen and ("validate", 8, 8) in seen
    host, port = r.validation.executor[len("dask://"):].split(":")
    import socket
    with socket.socket() as s:        # the LocalCluster mcsynth started is gone
        assert s.connect_ex((host, int(port))) != 0


def test_chunk_failing_inside_mcsynth_is_reported(cluster: Any) -> None:
    system, initial, robots = _reference(rooms_scenario(2, 3))
    bad = [initial[0], (10_000,)]          # a cell the world does not have
    for spec in (ExecutorSpec("inprocess"), ExecutorSpec("local", workers=2), _dask(cluster)):
        with pytest.raises((ChunkFailed, IndexError)) as e:
            validate(system, bad, horizon=50, robots=robots, executor=spec, chunk_size=2)
        if spec.kind != "inprocess":
            assert e.type is ChunkFailed and "IndexError" in str(e.value)


def test_timeout_cancels_the_chunks(cluster: Any) -> None:
    system, initial, robots = _reference(rooms_scenario(3, 4))
    for spec in (ExecutorSpec("local", workers=2), _dask(cluster)):
        t0 = time.monotonic()
        with pytest.raises(TimeoutExpired):
            validate(system, initial, horizon=200, robots=robots, executor=spec, chunk_size=5,
                     timeout=0.05)
        assert time.monotonic() - t0 < 15


def test_cli_executor_options(tmp_path: Path, cluster: Any) -> None:
    scen = str(SCEN / "flow_corridor_starts.toml")
    out: dict[str, Any] = {}
    for ex in ("inprocess", str(_dask(cluster))):
        res = CliRunner().invoke(cli, ["flow", scen, "-o", str(tmp_path / ex.replace("/", "_")),
                                       "--json", "-q", "--no-ros", "--executor", ex,
                                       "--max-allocations", "1"])
        assert res.exit_code == 3, res.output
        out[ex] = json.loads(res.stdout)
        vj = json.loads((tmp_path / ex.replace("/", "_") / "validation.json").read_text())
        out[ex + "/v"] = {k: vj.get(k) for k in ("passed", "initial_conditions", "counts",
                                                   "first_failing")}
    a, b = (out[k] for k in out if not k.endswith("/v"))
    assert a["verdict"] == b["verdict"] == "fails"
    assert a["initial_conditions_validated"] == b["initial_conditions_validated"] == 9
    va, vb = (out[k] for k in out if k.endswith("/v"))
    assert va == vb and va["first_failing"] is not None
    res = CliRunner().invoke(cli, ["flow", scen, "-o", str(tmp_path / "x"), "--executor", "spark"])
    assert res.exit_code == 2 and "--executor" in res.output


def test_dask_worker_killed_mid_validation_does_not_change_result(cluster: Any) -> None:
    system, initial, robots = _reference(OPEN)
    want = _key(validate(system, initial, horizon=200, robots=robots))
    with distributed.Client(cluster) as client:
        pids = sorted(client.run(os.getpid).values())
    assert len(pids) == 2
    killed: list[int] = []

    def kill_one(done: int, total: int) -> None:
        if done >= 1 and not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    v = validate(system, initial, horizon=200, robots=robots, executor=_dask(cluster),
                 chunk_size=20, chunk_progress=kill_one, timeout=120)
    assert killed == [pids[0]]
    assert v.chunks > 20
    assert _key(v) == want
    with distributed.Client(cluster) as client:
        assert pids[0] not in client.run(os.getpid).values()
