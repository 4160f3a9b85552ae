"""Start-up of the ``mcsynth`` command: a tiny spec imports only what its path needs.

Issue 19 asks ``mcsynth synth`` on a tiny spec (gr1c's ``arbiter2.spc``)
to finish in under 0.3 s, as a whole process.  Timing is not asserted
here (the machine is shared); what the time goes to is: the imports.  So
each case runs the real command in a real process under ``python -X
importtime`` and asserts which packages it did not import: no SciPy, Z3,
networkx, matplotlib, PySAT, dd, lark or rich on the synth path of a gr1c
spec, no numpy and no command module for ``--help`` and ``--version``.
The measured figures are in ``results/startup.md``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from conftest import CORPUS

if TYPE_CHECKING:
    from mcsynth.strategy.mealy import Mealy

ROOT = Path(__file__).resolve().parent.parent
ARBITER2_MCS = ROOT / "encodings" / "specs" / "arbiter2.mcs"
ARBITER2_SPC = CORPUS / "gr1c" / "examples_PitPnuSaa2006_arbiter2.spc"

# packages a tiny spec's synthesis (explicit engine, gr1c reader) has no use for
NOT_FOR_TINY = ("scipy", "z3", "networkx", "matplotlib", "pysat", "dd", "lark", "rich")


def _imported(args: list[str], cwd: Path) -> tuple[subprocess.CompletedProcess[str], set[str]]:
    """Run ``mcsynth ARGS`` under ``-X importtime``: the process and every module it imported
    (the supervised child's too: both write to the same stderr)."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "mcsynth", *args],
                       capture_output=True, text=True, cwd=cwd, timeout=120,
                       stdin=subprocess.DEVNULL)
    mods = {line.split("|")[-1].strip() for line in r.stderr.splitlines()
            if line.startswith("import time:") and "|" in line}
    mods.discard("imported package")
    assert mods, r.stderr[-2000:]     # the option took effect: imports were listed
    return r, mods


def _tops(mods: set[str]) -> set[str]:
    return {m.split(".")[0] for m in mods}


@pytest.fixture(scope="module")
def arbiter2_spc(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """gr1c's arbiter2 from the corpus where it is; else the repository's arbiter2 written as gr1c."""
    if ARBITER2_SPC.is_file():
        return ARBITER2_SPC
    out = tmp_path_factory.mktemp("spc") / "arbiter2.spc"
    r = subprocess.run([sys.executable, "-m", "mcsynth", "convert", str(ARBITER2_MCS), str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


def test_tiny_gr1c_synth_imports_no_heavy_package(arbiter2_spc: Path, tmp_path: Path) -> None:
    r, mods = _imported(["synth", str(arbiter2_spc)], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "realizable" in r.stdout and "engine: explicit" in r.stdout, r.stdout
    assert not _tops(mods) & set(NOT_FOR_TINY), sorted(_tops(mods) & set(NOT_FOR_TINY))
    # one engine answers: no race, so no process pool machinery
    assert "multiprocessing" not in _tops(mods)
    assert "mcsynth.engines.bdd" not in mods and "mcsynth.cli.flow" not in mods


def test_tiny_native_synth_imports_no_solver(tmp_path: Path) -> None:
    # the native reader needs lark; nothing else of the list
    r, mods = _imported(["synth", str(ARBITER2_MCS), "--json"], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout)["status"] == "realizable"
    heavy = _tops(mods) & (set(NOT_FOR_TINY) - {"lark"})
    assert not heavy, sorted(heavy)


@pytest.mark.parametrize("args", [["--help"], ["--version"], []])
def test_help_and_version_import_no_command(args: list[str], tmp_path: Path) -> None:
    r, mods = _imported(args, tmp_path)
    assert "numpy" not in _tops(mods)
    loaded = sorted(m for m in mods if m.startswith(("mcsynth.cli.", "mcsynth.engines",
                                                     "mcsynth.logic", "mcsynth.formats")))
    assert set(loaded) <= {"mcsynth.cli.main", "mcsynth.cli.supervise", "mcsynth.cli.options",
                           "mcsynth.cli.signals"}, loaded
    if args == ["--version"]:
        assert r.returncode == 0 and "mcsynth, version" in r.stdout
    else:
        # without arguments click shows the help too (exit 2 in click 8.2, 0 before)
        out = r.stdout if args else r.stdout + r.stderr      # (click 8.2: on stderr)
        assert r.returncode in (0, 2) and "Commands:" in out, out
        from mcsynth.cli.main import _SUMMARIES
        listed = [ln.split()[0] for ln in out.split("Commands:")[1].splitlines()
                  if ln.strip() and not ln.startswith("import time:")]
        assert listed == sorted(_SUMMARIES)


def test_the_command_table_matches_the_commands() -> None:
    """``--help`` lists the commands from a table: it must say what the commands say."""
    from mcsynth.cli.main import _COMMAND_MODULES, _SUMMARIES, _register, _short_help, cli
    _register()
    assert set(_SUMMARIES) == set(cli.commands)
    for name, cmd in cli.commands.items():
        module = _SUMMARIES[name][0]
        assert module in _COMMAND_MODULES
        assert cmd.callback is not None
        assert sys.modules[f"mcsynth.cli.{module}"].COMMANDS.count(cmd) == 1, name
        for limit in (30, 45, 80, 1000):
            assert _short_help(name, limit) == cmd.get_short_help_str(limit), name


def test_strategy_on_stdout_is_complete_and_statuses_pass_through(tmp_path: Path) -> None:
    # the command ends with os._exit: the output must still be flushed, the exit code kept
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", str(ARBITER2_MCS), "-o", "-"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["nodes"]
    unreal = ROOT / "encodings" / "specs" / "arbiter2_unrealizable.mcs"
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", str(unreal)],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 3 and "unrealizable" in r.stdout, (r.returncode, r.stderr)
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", str(tmp_path / "none.spc")],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 1 and r.stderr.count("\n") == 1, r.stderr


def _graph(rng: np.random.Generator, n: int, e: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    src = np.sort(rng.integers(0, n, e))
    dst = rng.integers(0, n, e)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    return src, dst, ptr


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    pairs = set(zip(a.tolist(), b.tolist()))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


@pytest.mark.parametrize("seed", range(6))
def test_minimize_searches_in_python_agree_with_scipy(seed: int) -> None:
    """The Python searches that spare a tiny run the SciPy import give SciPy's answers."""
    from mcsynth.strategy.minimize import _reach, _scc_sorted
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    e = int(rng.integers(0, 3 * n))
    src, dst, ptr = _graph(rng, n, e)
    roots = rng.integers(0, n, int(rng.integers(1, 4)))
    assert (_reach(n, ptr, dst, roots, method="python")
            == _reach(n, ptr, dst, roots, method="scipy")).all()
    assert _same_partition(_scc_sorted(n, src, dst, method="python"),
                           _scc_sorted(n, src, dst, method="scipy"))


def test_the_supervisor_sleeps_long_only_far_below_the_budget() -> None:
    from mcsynth.cli import supervise as sv
    budget = 8 << 30
    assert sv._look_after(100 << 20, budget) == sv._LONGEST
    assert sv._look_after(int(0.849 * budget), budget) == sv._POLL
    assert sv._look_after(2 * budget, budget) == sv._POLL
    # between two looks a run growing at the assumed rate cannot pass the point it is told at
    for used in range(0, budget, budget // 64):
        wait = sv._look_after(used, budget)
        assert used + wait * sv._GROWTH <= sv._SOFT * budget or wait == sv._POLL


def _random_machine(rng: np.random.Generator, n: int) -> "Mealy":
    from mcsynth.logic.domains import BOOL, Variable
    from mcsynth.strategy.mealy import Mealy
    ins = (Variable("a", BOOL, "env"), Variable("b", BOOL, "env"))
    outs = (Variable("c", BOOL, "sys"),)
    deg = rng.integers(0, 5, n)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(deg, out=ptr[1:])
    return Mealy(ins, outs, rng.integers(0, 2, (n, 3)).astype(np.int64),
                 np.zeros(n, dtype=np.int64), np.array([0], dtype=np.int64), ptr,
                 rng.integers(0, n, int(ptr[-1])).astype(np.int64))


@pytest.mark.parametrize("seed", range(8))
def test_minimize_refinement_in_python_agrees_with_numpy(seed: int) -> None:
    """The list-based refinement that small machines get finds numpy's partition."""
    from mcsynth.strategy.minimize import equivalence_classes
    rng = np.random.default_rng(100 + seed)
    m = _random_machine(rng, int(rng.integers(1, 80)))
    py = equivalence_classes(m, method="python")
    vec = equivalence_classes(m, method="numpy")
    assert _same_partition(py, vec)
    # and it is stable: a block's nodes carry one label and step to the same blocks
    # (successors listed by their input valuation)
    sig: dict[int, tuple[object, ...]] = {}
    for v in range(m.n_nodes):
        succ = sorted(m.trans_to[m.trans_ptr[v]:m.trans_ptr[v + 1]].tolist(),
                      key=lambda w: tuple(m.state[w, :2].tolist()))
        key = (tuple(m.state[v].tolist()), tuple(int(py[w]) for w in succ))
        assert sig.setdefault(int(py[v]), key) == key
