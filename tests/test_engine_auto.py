"""The ``auto`` engine (the default of ``mcsynth synth``): its choice, its race, its report.

Small specs go to the explicit engine in the same process; specs whose
inputs or outputs do not fit the explicit engine's 64-bit codes go to
``bdd``; in between both run as processes and the first definite answer
wins.  The gr1c corpus (``../shared/corpus/gr1c``, ``VERDICTS.tsv``) is
decided by the default engine with gr1c's verdicts, realizability only as
``gr1c -r``; the Spectra corpus is in ``tests/test_spectra.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from conftest import CORPUS, ENCODINGS
from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.auto import CODE_BITS, EXPLICIT_BITS, choose, measure, race
from mcsynth.engines.base import InitSemantics, Status
from mcsynth.errors import McsynthError
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.verify import verify

GR1C = CORPUS / "gr1c"

# a shuttle behind a door (realizable), shared with the engine tests
SMALL = (ENCODINGS / "specs" / "door_shuttle.mcs").read_text(encoding="utf-8")

# 300 x 300 valuations: over the explicit limit, small enough for both engines
MEDIUM = """\
contract Echo {
  input  x : 0..299;
  output y : 0..299;
  assume { infinitely often x = 0; }
  guarantee { always y' = x'; infinitely often y = 0; }
}
"""

MEDIUM_UNREAL = MEDIUM.replace("infinitely often y = 0;", "infinitely often y = 1;")

# 2^64 input valuations: beyond the explicit engine's state codes
HUGE = ("contract Wide {\n"
        + "".join(f"  input  r{i} : bool;\n" for i in range(64))
        + "  output y : bool;\n  assume { init "
        # the initial inputs fixed: the bdd engine lists the initial input valuations
        + " && ".join(f"!r{i}" for i in range(64)) + "; infinitely often r0; }\n"
        + "  guarantee { always r0' -> y'; always r1' && !r0' -> !y'; infinitely often y; }\n}\n")


def spec_of(text: str) -> GR1Spec:
    return parse_text(text, "t.mcs").contracts[0].to_spec()


def test_small_spec_picks_explicit_in_process() -> None:
    spec = spec_of(SMALL)
    assert measure(spec).space == 2 * 4
    c = choose(spec)
    assert c.engines == ("explicit",) and "within the explicit limit" in c.why
    r = get_engine("auto").synthesize(spec)
    assert r.status is Status.REALIZABLE and r.engine == "explicit"
    assert r.stats["engine_choice"] == c.why
    assert r.strategy is not None and verify(r.strategy, spec).ok


def test_huge_domain_spec_picks_bdd() -> None:
    spec = spec_of(HUGE)
    m = measure(spec)
    assert m.inputs == 1 << 64 and m.space == 1 << 65        # Python ints: no overflow
    c = choose(spec)
    assert c.engines == ("bdd",) and "64-bit" in c.why and "2^65 states" in c.why
    # realizability only: a Mealy machine over 2^64 input valuations is not enumerable
    r = get_engine("auto").synthesize(spec, strategy=False, timeout=120)
    assert r.status is Status.REALIZABLE and r.engine == "bdd", r.reason
    assert r.stats["engine_choice"] == c.why
    # the explicit engine refuses it with a message, never an overflow warning
    from mcsynth.synthesis.explicit import synthesize
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(McsynthError, match="64 bits"):
            synthesize(spec, timeout=60)


def test_radix_weights_past_int64_are_refused_not_wrapped() -> None:
    from mcsynth.engines.codec import Radix
    spec = spec_of(HUGE)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(McsynthError, match="2\\^6"):
            Radix(spec.variables)
        r = Radix(spec.outputs)
    assert r.w[:, 0].tolist() == [1]


def test_medium_spec_races_and_the_answer_is_verified() -> None:
    spec = spec_of(MEDIUM)
    assert measure(spec).space > 1 << EXPLICIT_BITS
    c = choose(spec)
    assert c.engines == ("explicit", "bdd")
    r = get_engine("auto").synthesize(spec, timeout=300)
    assert r.status is Status.REALIZABLE, r.reason
    assert r.engine in ("explicit", "bdd")
    assert f"{r.engine} answered first" in r.stats["engine_choice"]
    assert r.strategy is not None and verify(r.strategy, spec).ok
    bad = spec_of(MEDIUM_UNREAL)
    assert get_engine("auto").synthesize(bad, timeout=300).status is Status.UNREALIZABLE


def test_race_kills_the_larger_process_past_the_memory_budget() -> None:
    spec = spec_of(MEDIUM)
    # a budget of one byte: the first look at the processes' memory stops the larger one,
    # the last one is never stopped for memory and answers
    winner, notes = race(spec, ("explicit", "bdd"), init=InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                         strategy=False, timeout=300, memory=1)
    assert winner is not None and winner.status is Status.REALIZABLE
    # an engine that answers before the first look at the memory is not stopped; every
    # one that is stopped is stopped for the budget
    stopped = [text for _, text in notes if "stopped" in text or "killed" in text]
    assert all("memory budget" in text for text in stopped), notes


def test_race_timeout_is_unknown_and_kills_both() -> None:
    spec = spec_of(MEDIUM)
    t0 = time.monotonic()
    winner, notes = race(spec, ("explicit", "bdd"), init=InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                         strategy=True, timeout=0.0)
    assert winner is None and notes and notes[0][0] == "unknown"
    assert time.monotonic() - t0 < 30
    import multiprocessing
    assert not [p for p in multiprocessing.active_children() if p.name.startswith("mcsynth-")]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_json_and_text_name_the_engine_and_the_reason(tmp_path: Path) -> None:
    small, huge = tmp_path / "door.mcs", tmp_path / "wide.mcs"
    small.write_text(SMALL)
    huge.write_text(HUGE)
    r = _cli("synth", str(huge), "--json", "-r")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["engine"] == "bdd" and "64-bit" in data["engine_choice"]
    assert "strategy_states" not in data["stats"]           # realizability only
    out = tmp_path / "s.json"
    r = _cli("synth", str(small), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "engine: explicit (auto: 8 states, within the explicit limit 2^16)" in r.stdout
    assert _cli("verify", str(small), str(out)).returncode == 0
    r = _cli("synth", str(small), "-r", "-o", str(tmp_path / "x.json"))
    assert r.returncode == 2 and "--realizability" in r.stderr
    # a forced engine is used as given, with no choice to report
    r = _cli("synth", str(small), "--engine", "explicit", "--json")
    assert r.returncode == 0 and "engine_choice" not in json.loads(r.stdout)


def _gr1c_cases() -> list[tuple[str, str]]:
    path = GR1C / "VERDICTS.tsv"
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        cols = line.split("\t")
        if line.startswith("#") or len(cols) < 4:
            continue
        if cols[3] in ("realizable", "unrealizable"):
            rows.append((cols[0], cols[3]))
    return rows


GR1C_CASES = _gr1c_cases()
# the machine runs other work besides: the bound of issue 22 (10 s) times a margin
BOUND = 60.0


@pytest.mark.parametrize("name,expected", GR1C_CASES, ids=[c[0] for c in GR1C_CASES])
def test_gr1c_corpus_default_engine_verdict(name: str, expected: str) -> None:
    """The default engine, realizability only as ``gr1c -r``: gr1c's verdict, within the bound."""
    from mcsynth.formats.load import load_module
    module = load_module(GR1C / name)
    t0 = time.monotonic()
    for contract in module.contracts:
        r = get_engine("auto").synthesize(contract.to_spec(), strategy=False, timeout=BOUND)
        assert r.status.value == expected, (r.reason, r.stats.get("engine_choice"))
        assert r.stats.get("engine_choice")
    assert time.monotonic() - t0 < BOUND


def test_code_bits_match_the_explicit_engine() -> None:
    from mcsynth.engines.codec import CODE_LIMIT
    assert 1 << CODE_BITS == CODE_LIMIT
