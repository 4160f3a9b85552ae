"""``--timeout`` and ``--memory`` obeyed by real ``mcsynth`` processes.

Each case runs the command line as a user would, measures its wall time
and its peak memory (the child's ``ru_maxrss`` from ``wait4``, with the
memory of the whole process tree polled while it runs), and asserts the
promise of the README: exit code 4, one line on stderr, an end within
``max(1.1 x limit, limit + 2 s)`` and a peak under the memory budget.
Valid input too large for an engine gets a message naming the variable,
never "internal error".
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.limits import parse_size, tree_rss

ROOT = Path(__file__).resolve().parent.parent
MB = 1 << 20


@dataclass
class Run:
    code: int
    stdout: str
    stderr: str
    wall: float
    peak: int          # bytes


def _run(args: list[str], tmp: Path, kill_after: float = 120.0) -> Run:
    """``mcsynth ARGS`` in a real process: exit code, output, wall time, peak memory."""
    out, err = tmp / "stdout.txt", tmp / "stderr.txt"
    with out.open("wb") as fo, err.open("wb") as fe:
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-m", "mcsynth", *args], stdout=fo, stderr=fe,
                             stdin=subprocess.DEVNULL, cwd=tmp)
        peak = 0
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - t0 > kill_after:
                for q in [p.pid]:
                    os.kill(q, signal.SIGKILL)
                pid, status, usage = os.wait4(p.pid, 0)
                break
            peak = max(peak, tree_rss(p.pid))
            time.sleep(0.02)
        wall = time.monotonic() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
    # (not the child's ru_maxrss: Linux counts in it the resident size the forked test
    # process had before exec, a gigabyte late in a full test run)
    return Run(p.returncode, out.read_text(errors="replace"), err.read_text(errors="replace"),
               wall, peak)


def _bound(limit: float) -> float:
    return max(1.1 * limit, limit + 2.0)


def _one_line(r: Run) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "internal error" not in lines[0] and "Traceback" not in r.stderr
    return lines[0]


def _stopped_by_time(r: Run, limit: float, budget: str) -> None:
    assert r.code == 4, (r.code, r.stderr)
    assert "time limit" in _one_line(r) or "timeout" in r.stderr
    assert r.wall <= _bound(limit), f"{r.wall:.2f} s for a limit of {limit} s"
    assert r.peak < parse_size(budget), f"peak {r.peak / MB:.0f} MB, budget {budget}"


def _stopped_by_a_limit(r: Run, limit: float, budget: str) -> None:
    """Stopped within the time bound and under the budget, by whichever limit came
    first: on the wide spec, how fast the enumeration grows decides that."""
    assert r.code == 4, (r.code, r.stderr)
    line = _one_line(r)
    assert any(w in line for w in ("time limit", "timeout", "memory", "rows")), line
    assert r.wall <= _bound(limit), f"{r.wall:.2f} s for a limit of {limit} s"
    assert r.peak < parse_size(budget), f"peak {r.peak / MB:.0f} MB, budget {budget}"


def _stopped_by_memory(r: Run, budget: str, limit: float) -> None:
    assert r.code == 4, (r.code, r.stderr)
    line = _one_line(r)
    assert "memory" in line or "rows" in line, line
    assert r.peak < parse_size(budget), f"peak {r.peak / MB:.0f} MB, budget {budget}"
    assert r.wall <= limit


# -- inputs --------------------------------------------------------------------------------

def _wide_spec(path: Path, n: int = 30, env_init: bool = False) -> Path:
    """A gr1c spec with 2n boolean variables: a game of 2^60 states, a BDD that blows up.

    ``env_init`` fixes the initial inputs, so that the BDD engine's time goes
    to its fixpoint (not to listing 2^n initial states).
    """
    init = " & ".join(f"!x{i}" for i in range(n)) if env_init else ""
    pairs = " | ".join(f"(x{i}' & y{i}')" for i in range(n))
    chain = " & ".join(f"(y{i}' <-> (x{(i * 7) % n}' | y{(i + 1) % n}))" for i in range(n))
    path.write_text(
        f"ENV: {' '.join(f'x{i}' for i in range(n))};\n"
        f"SYS: {' '.join(f'y{i}' for i in range(n))};\n"
        f"ENVINIT: {init};\nENVTRANS: ;\nENVGOAL: []<>x0;\nSYSINIT: ;\n"
        f"SYSTRANS: [](({pairs}) | ({chain}));\n"
        "SYSGOAL: []<>(y0 & y1) & []<>(y2 | !y3);\n")
    return path


def _grid_scenario(path: Path, side: int, robots: int, targets: int,
                   extra: str = "") -> Path:
    """An open ``side`` x ``side`` map with a pillar every fourth cell."""
    def pillar(c: int) -> bool:
        return (c // side) % 4 == 2 and (c % side) % 4 == 2
    rows = [" ".join("#" if pillar(i * side + j) else "." for j in range(side))
            for i in range(side)]
    free = [c for c in range(side * side) if not pillar(c)]
    lines = [f'name = "grid_{side}_{robots}_{targets}"', extra, 'map = """', *rows, '"""',
             "[robots]", *(f"r{k + 1} = {free[k * 3]}" for k in range(robots)),
             "[targets]", *(f"T{k + 1} = {free[-1 - k * 7]}" for k in range(targets))]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def system_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The system file of an 8 x 8 map with 3 robots (``scenario contracts``)."""
    d = tmp_path_factory.mktemp("system")
    scen = _grid_scenario(d / "s.toml", 8, 3, 3)
    r = subprocess.run([sys.executable, "-m", "mcsynth", "scenario", "contracts", str(scen),
                        "-o", str(d / "c"), "--no-export"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return d / "c" / "system.mcs"


# -- the deadline --------------------------------------------------------------------------

def test_explicit_game_construction_stops_at_the_deadline(tmp_path: Path) -> None:
    # one join step of this game runs for seconds: the deadline must hold inside a batch
    spec = _wide_spec(tmp_path / "wide.spc")
    # (a budget the join's next step fits in: with less, on a fast machine, the size
    # estimate stops the run before the deadline does)
    r = _run(["synth", "--engine", "explicit", str(spec), "--timeout", "3", "--memory", "4G", "-o",
              str(tmp_path / "s.json")], tmp_path)
    _stopped_by_a_limit(r, 3, "4G")
    assert not (tmp_path / "s.json").exists()


def test_explain_stops_at_the_deadline(tmp_path: Path) -> None:
    spec = _wide_spec(tmp_path / "wide.spc")
    r = _run(["explain", str(spec), "--timeout", "3", "--memory", "4G"], tmp_path)
    _stopped_by_a_limit(r, 3, "4G")


def test_bdd_fixpoint_stops_at_the_deadline(tmp_path: Path) -> None:
    spec = _wide_spec(tmp_path / "wide.spc", 40, env_init=True)
    r = _run(["synth", "--engine", "bdd", str(spec), "--timeout", "3"], tmp_path)
    _stopped_by_time(r, 3, "4G")


def test_flow_contract_generation_stops_at_the_deadline(tmp_path: Path) -> None:
    scen = _grid_scenario(tmp_path / "big.toml", 60, 20, 20)
    r = _run(["flow", str(scen), "-o", str(tmp_path / "d"), "-q", "--timeout", "3"], tmp_path)
    _stopped_by_time(r, 3, "4G")
    assert not (tmp_path / "d" / "flow.json").exists()


def test_check_stops_at_the_deadline(tmp_path: Path, system_file: Path) -> None:
    r = _run(["check", str(system_file), "--timeout", "2"], tmp_path)
    _stopped_by_time(r, 2, "2G")


def test_show_takes_a_timeout(tmp_path: Path) -> None:
    # a long chain with an undeclared name: quick or not, never past the deadline
    f = tmp_path / "chain.mcs"
    f.write_text("contract C {\n  input a : bool;\n  guarantee {\n    always "
                 + " && ".join(["q"] * 50_000) + ";\n  }\n}\n")
    r = _run(["show", str(f), "--timeout", "2"], tmp_path)
    assert r.code in (1, 4), r.stderr
    _one_line_or_caret = [ln for ln in r.stderr.splitlines() if "internal error" in ln]
    assert not _one_line_or_caret, r.stderr
    assert r.wall <= _bound(2)


# -- the memory budget ---------------------------------------------------------------------

def test_explicit_game_construction_stays_in_the_memory_budget(tmp_path: Path) -> None:
    spec = _wide_spec(tmp_path / "wide.spc")
    r = _run(["synth", "--engine", "explicit", str(spec), "--memory", "400M"], tmp_path)
    _stopped_by_memory(r, "400M", 60)


def test_flow_stays_in_the_memory_budget(tmp_path: Path) -> None:
    scen = _grid_scenario(tmp_path / "big.toml", 60, 20, 20)
    r = _run(["flow", str(scen), "-o", str(tmp_path / "d"), "-q", "--memory", "250M"], tmp_path)
    _stopped_by_memory(r, "250M", 60)


def test_check_stays_in_the_memory_budget(tmp_path: Path, system_file: Path) -> None:
    r = _run(["check", str(system_file), "--memory", "150M", "--timeout", "8"], tmp_path)
    # whichever limit comes first: exit 4, one line, inside both
    assert r.code == 4, r.stderr
    _one_line(r)
    assert r.peak < 150 * MB and r.wall <= _bound(8)


@pytest.mark.parametrize("key", ["max_steps", "deadline"])
def test_scenario_numbers_are_bounded(tmp_path: Path, key: str) -> None:
    scen = _grid_scenario(tmp_path / "s.toml", 10, 3, 3,
                          "max_steps = 1000000000" if key == "max_steps" else "")
    if key == "deadline":
        text = scen.read_text()
        head, _, cell = text.partition("\nT1 = ")
        cell, _, rest = cell.partition("\n")
        scen.write_text(f"{head}\nT1 = {{ at = {cell}, deadline = 1000000000 }}\n{rest}")
    r = _run(["flow", str(scen), "-o", str(tmp_path / "d"), "-q", "--timeout", "30"], tmp_path)
    assert r.code == 1, r.stderr
    first = r.stderr.splitlines()[0]
    assert "too large" in first and "1000000000" in first and first.startswith(str(scen))
    assert r.wall < 10 and r.peak < 500 * MB


def test_a_map_too_large_is_refused(tmp_path: Path) -> None:
    scen = _grid_scenario(tmp_path / "s.toml", 101, 1, 1)
    r = _run(["scenario", "show", str(scen)], tmp_path)
    assert r.code == 1 and "too many" in r.stderr.splitlines()[0], r.stderr


# -- valid input, never an internal error -------------------------------------------------

_WIDE = "contract Big {\n  input x : %s;\n  output y : %s;\n  guarantee {\n    always y' = x';\n  }\n}\n"


def _engines() -> list[str]:
    from mcsynth.synthesis.registry import available_engines
    return [e for e in ("explicit", "bdd", "sat", "smt") if e in available_engines()]


@pytest.mark.parametrize("engine", _engines())
def test_a_huge_domain_names_its_variable(tmp_path: Path, engine: str) -> None:
    f = tmp_path / "big.mcs"
    f.write_text(_WIDE % ("0..99999999999", "0..99999999999"))
    r = _run(["synth", "--engine", engine, str(f), "--timeout", "20"], tmp_path)
    line = _one_line(r)
    assert r.code in (1, 4), line
    assert "x" in line.split() or "input x" in line or "variable x" in line, line
    assert "100,000,000,000" in line, line
    if engine != "bdd":
        assert "--engine bdd" in line
    assert r.wall < 20


@pytest.mark.parametrize("bounds", ["0..9223372036854775808",
                                    "-9223372036854775809..-9223372036854775807",
                                    "9223372036854775806..9223372036854775808"])
@pytest.mark.parametrize("engine", _engines())
def test_a_bound_beyond_int64_names_its_variable(tmp_path: Path, engine: str,
                                                 bounds: str) -> None:
    f = tmp_path / "big.mcs"
    f.write_text(_WIDE % (bounds, "0..1"))
    r = _run(["synth", "--engine", engine, str(f)], tmp_path)
    line = _one_line(r)
    assert r.code == 1, line
    assert "variable x" in line and "64-bit" in line, line


# -- every command ------------------------------------------------------------------------

def _commands() -> list[tuple[str, object]]:
    import click

    from mcsynth.cli.main import _register, cli
    _register()
    out = []
    todo: list[tuple[str, click.Command]] = [(n, c) for n, c in cli.commands.items()]
    while todo:
        name, cmd = todo.pop()
        if isinstance(cmd, click.Group):
            todo += [(f"{name} {n}", c) for n, c in cmd.commands.items()]
        else:
            out.append((name, cmd))
    return sorted(out, key=lambda nc: nc[0])


@pytest.mark.parametrize("name", [n for n, _ in _commands()])
def test_every_command_takes_timeout_and_memory(name: str) -> None:
    cmd = dict(_commands())[name]
    opts = {o for p in cmd.params for o in getattr(p, "opts", ())}  # type: ignore[attr-defined]
    assert {"--timeout", "--memory"} <= opts, name


def test_a_bad_memory_size_is_a_usage_error(tmp_path: Path) -> None:
    f = tmp_path / "big.mcs"
    f.write_text(_WIDE % ("0..3", "0..3"))
    r = _run(["synth", str(f), "--memory", "lots"], tmp_path)
    assert r.code == 2 and "memory size" in r.stderr, r.stderr


def test_the_alarm_is_gone_after_an_in_process_command(tmp_path: Path) -> None:
    # click's test runner runs the command in this process: no timer may outlive it
    from mcsynth.cli.main import cli
    f = tmp_path / "door.mcs"
    f.write_text((ROOT / "encodings" / "specs" / "door.mcs").read_text())
    r = CliRunner().invoke(cli, ["synth", str(f), "--timeout", "50"])
    assert r.exit_code == 0, r.output
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    from mcsynth import limits
    assert limits.current().deadline is None


@pytest.mark.parametrize("sig, codes", [(signal.SIGTERM, (-signal.SIGTERM, 143)),
                                        (signal.SIGINT, (130,))])
def test_signals_reach_the_run(tmp_path: Path, sig: int, codes: tuple[int, ...]) -> None:
    # the watching process passes a signal on; its exit status is the run's
    spec = _wide_spec(tmp_path / "wide.spc", 40, env_init=True)
    p = subprocess.Popen([sys.executable, "-m", "mcsynth", "synth", "--engine", "bdd",
                          str(spec), "--timeout", "60"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    time.sleep(2.0)
    from mcsynth.limits import descendants
    kids = descendants(p.pid)
    t0 = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    assert p.returncode in codes, (p.returncode, err)
    assert time.monotonic() - t0 < 5
    assert "Traceback" not in err
    time.sleep(0.2)
    assert kids and not [k for k in kids if _alive(k)]


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:
        return False
