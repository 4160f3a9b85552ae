"""The symbolic engine's parts: partitioned cpre, early unrealizability, the deterministic
strategy relations, bulk listing of models, and a realizability mode that never enumerates."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from mcsynth.engines.base import InitSemantics, Status
from mcsynth.engines.support import Deadline
from mcsynth.logic.parser import parse_file
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.verify import verify

from conftest import ENCODINGS

SPECS = sorted((ENCODINGS / "specs").glob("*.mcs"))


def _specs() -> list[GR1Spec]:
    return [c.to_spec() for p in SPECS for c in parse_file(p).contracts]


def _monolithic_cpre(g, z):  # type: ignore[no-untyped-def]
    """cpre(Z) = forall x'. (rho_e -> exists y'. (rho_s & Z')) on the conjoined relations."""
    sys_ok = g.bdd.exist(g.yp, g.rho_s & g.prime(z)) if g.yp else g.rho_s & g.prime(z)
    bad = g.rho_e & ~sys_ok
    stuck = g.bdd.exist(g.xp, bad) if g.xp else bad
    return g.dom & ~stuck


@pytest.mark.parametrize("cluster", [1, 1000])
def test_partitioned_cpre_is_the_monolithic_one(cluster: int) -> None:
    from mcsynth.engines.bdd_fixpoint import solve_gr1
    from mcsynth.engines.bdd_game import SymbolicGame
    for spec in _specs():
        g = SymbolicGame(spec, cluster=cluster)
        if cluster == 1:
            # one partition per clause conjunct and per domain constraint: nothing merged
            assert len(g.sys_sched.steps) >= min(1, len(spec.sys_safety))
        # every quantified variable is quantified exactly once along each schedule
        for sched, q in ((g.env_sched, g.xp), (g.sys_sched, g.yp)):
            done = list(sched.pre) + [v for _, vs in sched.steps for v in vs]
            assert sorted(done) == sorted(q), spec.name
        z = solve_gr1(g, Deadline(60)).z
        for s in (g.dom, z, z & g.js[0], g.bdd.false, g.sys_init):
            assert g.cpre(s) == _monolithic_cpre(g, s), spec.name


def test_early_stop_agrees_with_the_full_fixpoint() -> None:
    from mcsynth.engines.bdd import _init_failure
    from mcsynth.engines.bdd_fixpoint import solve_gr1
    from mcsynth.engines.bdd_game import SymbolicGame
    seen = set()
    for spec in _specs():
        for init in (InitSemantics.ALL_ENV_EXIST_SYS_INIT, InitSemantics.ALL_INIT):
            g = SymbolicGame(spec)
            full = solve_gr1(g, Deadline(60))
            fast = solve_gr1(g, Deadline(60), keep=False,
                             still_ok=lambda z: not _init_failure(g, z, init))
            want = bool(_init_failure(g, full.z, init))
            assert bool(_init_failure(g, fast.z, init)) == want, spec.name
            if not want:
                assert not fast.early and fast.z == full.z, spec.name
            # the intermediate Z contains the winning region
            assert full.z & ~fast.z == g.bdd.false
            if fast.early:
                assert fast.iterations <= full.iterations
                seen.add(spec.name)
    assert seen, "no golden spec fails its initial condition early"


def test_strategy_relations_are_deterministic_and_inside_rho_s() -> None:
    from mcsynth.engines.bdd_fixpoint import solve_gr1
    from mcsynth.engines.bdd_game import SymbolicGame
    from mcsynth.engines.bdd_strategy import strategy_relations
    for spec in _specs():
        g = SymbolicGame(spec)
        fix = solve_gr1(g, Deadline(60))
        n = 2 * (len(g.x) + len(g.y))
        for j, t in enumerate(strategy_relations(g, fix, Deadline(60))):
            assert t & ~g.rho_s == g.bdd.false
            # one answer per (state, env move): each model of the projection has one y'
            proj = g.bdd.exist(g.yp, t) if g.yp else t
            assert g.count(t, n) << len(g.yp) == g.count(proj, n), (spec.name, j)
            # every winning state answers every env move it may face
            need = fix.z & g.rho_e
            assert need & ~proj == g.bdd.false, (spec.name, j)


def test_bulk_listing_finds_every_model_once() -> None:
    import numpy as np

    from mcsynth.engines.bdd_enum import Packer, unique_rows
    from mcsynth.engines.bdd_game import SymbolicGame
    spec = parse_file(ENCODINGS / "specs" / "lift3.mcs").contracts[0].to_spec()
    g = SymbolicGame(spec)
    pk = Packer(g)
    for u in (g.dom, g.sys_init, g.js[0], g.bdd.false):
        rows = pk.states(u, 3, lambda: None)
        assert rows.shape[0] == g.count(u)
        assert (rows[:, 0] == 3).all()
        uniq, inv = unique_rows(rows)
        assert uniq.shape[0] == rows.shape[0] and (uniq[inv] == rows).all()
        # decoded states satisfy u: each one, as a cube, lies inside it
        for s in pk.decode(rows)[:50]:
            cube = g.cube(g.inputs, s[:len(g.inputs)], False) | \
                g.cube(g.outputs, s[len(g.inputs):], False)
            assert g.restrict(u, cube) == g.bdd.true
    rel = g.rho_e & g.rho_s
    src, dst = pk.moves(rel, 0, 1, lambda: None)
    assert src.shape[0] == dst.shape[0] == g.count(rel, 2 * (len(g.x) + len(g.y)))
    assert len({tuple(r) for r in np.concatenate([src, dst], axis=1)}) == src.shape[0]


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_strategy_is_its_reachable_part_and_verifies(path: Path) -> None:
    from mcsynth.engines.bdd import BddEngine
    for spec in [c.to_spec() for c in parse_file(path).contracts]:
        res = BddEngine(reduce=False).synthesize(spec, timeout=120)
        if res.status is not Status.REALIZABLE or res.stats.get("vacuous"):
            continue
        m = res.strategy
        assert m is not None and verify(m, spec).ok
        # listed exactly what the BDDs counted, then minimized
        assert res.stats["strategy_states_before"] == res.stats["strategy_reachable_nodes"]
        assert m.n_nodes <= res.stats["strategy_states_before"]


def _wide(path: Path, n: int) -> Path:
    """``n`` free Boolean inputs, none fixed initially: 2^n initial input valuations."""
    xs = " ".join(f"x{i}" for i in range(n))
    path.write_text(f"ENV: {xs};\nSYS: y z;\nENVINIT: ;\nENVTRANS: ;\nENVGOAL: []<>x0;\n"
                    "SYSINIT: ;\nSYSTRANS: [](y' <-> x0') & [](z' <-> (x1' & !z));\n"
                    "SYSGOAL: []<>y;\n")
    return path


def test_realizability_of_2_to_the_64_initial_inputs_enumerates_nothing(tmp_path: Path) -> None:
    spec = _wide(tmp_path / "wide.spc", 64)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", "--engine", "bdd", "-r",
                        str(spec), "--timeout", "60"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "realizable" in r.stdout + r.stderr
    assert time.monotonic() - t0 < 60


def test_a_strategy_too_large_to_list_stops_at_the_limits(tmp_path: Path) -> None:
    spec = _wide(tmp_path / "wide.spc", 64)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", "--engine", "bdd",
                        str(spec), "--timeout", "60", "-o", str(tmp_path / "s.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 4, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr
    # refused by the count, long before the time limit (a loaded machine gets the margin)
    assert "reachable part" in r.stderr + r.stdout
    assert time.monotonic() - t0 < 62
    assert not (tmp_path / "s.json").exists()


def test_the_backend_import_leaves_networkx_out() -> None:
    code = ("import sys; from mcsynth.engines.bdd_game import bdd_backend; bdd_backend(); "
            "print('networkx' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
