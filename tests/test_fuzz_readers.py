"""A bounded fuzz test of every reader (issue 17), with hypothesis.

Real files (encodings/ and, when present, the peer corpus in /work/shared/corpus) are
mutated -- characters inserted, deleted or replaced, lines duplicated or dropped, the
text truncated, hostile tokens spliced in, numbers made huge or odd -- and read through
the entry the CLI uses for that kind of file: native ``.mcs`` (specs and system files),
gr1c ``.spc``, slugs ``.structuredslugs`` and ``.slugsin`` (``load_module`` and each
contract's GR(1) spec), gr1c strategy JSON (``read_strategy``, alone and against a
spec's variables), scenario TOML (``load_scenario``), a design's allocation.json
(``load_design``, as ``codegen ros`` reads it) and travel-time JSON (``scenario
contracts --travel-times``).  Every outcome must be a value
or the project's own :class:`McsynthError`; any other exception is a crash (the CLI
would print "internal error"), and an example taking over :data:`LIMIT` seconds is a
hang.  (mcsynth reads no ``.edc`` file.)

``MCSYNTH_FUZZ_EXAMPLES`` sets the examples per reader (default 250: about 30-60 s in
all); ``-s`` prints the counts.
"""

from __future__ import annotations

import collections
import os
import re
import signal
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.errors import McsynthError

ROOT = Path(__file__).resolve().parent.parent
ENC = ROOT / "encodings"
CORPUS = Path(os.environ.get("MCSYNTH_CORPUS", "/work/shared/corpus"))
EXAMPLES = int(os.environ.get("MCSYNTH_FUZZ_EXAMPLES", "250"))
LIMIT = 2.0              # seconds an example may take
MAX_SEED = 20_000        # bytes: larger seed files make slow examples, not new paths

HOSTILE = ["\x00", "\ufeff", "\u202e", "\r", "\n\n\n", "\t", "'", '"', "\\", "{", "}", "[",
           "]", "(", ")", ";", ":", "=", ",", "..", "-", "--", "#", "//", "/*", "*/",
           "99999999999999999999999", "-9223372036854775809", "1e308", "NaN", "inf",
           "0x", "true", "null", "[[", "]]", "'''", '"""', "..0", "0..", "@", "\udcff",
           "a" * 300, "(" * 200, ")" * 200, "!" * 200, "'" * 50, "é", "🤖",
           "(" * 3000, "[" * 3000, "{" * 3000, "!" * 3000, "! " * 3000, "| " * 3000]


# what a number of the file becomes: too large for a machine word, negative, not an integer
NUMBERS = ["99999999999999999999", "9223372036854775808", "-9223372036854775809", "-1", "0",
           "1e400", "1.5", "NaN", "-0", "4294967296", "65536", "1" * 400]


class Hang(Exception):
    """An example ran past LIMIT seconds."""


def _seeds(*patterns: tuple[Path, str]) -> list[tuple[str, str]]:
    out = []
    for root, pattern in patterns:
        for p in sorted(root.glob(pattern)):
            if p.is_file() and p.stat().st_size <= MAX_SEED:
                try:
                    out.append((p.name, p.read_text(encoding="utf-8")))
                except UnicodeDecodeError:
                    continue
    return out


def _spec_reader(path: Path) -> object:
    from mcsynth.formats.load import load_module
    module = load_module(path)
    return [c.to_spec() for c in module.contracts]


def _scenario_reader(path: Path) -> object:
    from mcsynth.robots.scenario import load_scenario
    return load_scenario(path)


def _door_variables() -> Any:
    from mcsynth.formats.load import load_module
    return load_module(ENC / "specs" / "door.mcs").contracts[0].to_spec().variables


def _strategy_reader(path: Path) -> object:
    from mcsynth.formats.strategy_json import read_strategy
    m = read_strategy(path)
    try:
        read_strategy(path, _door_variables())
    except McsynthError:
        pass
    return m


def _strategy_seeds() -> list[tuple[str, str]]:
    """Strategies of small specs, as ``synth -o`` writes them."""
    from mcsynth.synthesis.registry import get_engine
    from mcsynth.formats.load import load_module
    from mcsynth.formats.strategy_json import encode_strategy
    out = []
    for name in ("door.mcs", "toy_copy.mcs", "arbiter2.mcs", "traffic_light.mcs"):
        spec = load_module(ENC / "specs" / name).contracts[0].to_spec()
        r = get_engine("explicit").synthesize(spec, strategy=True)
        assert r.strategy is not None
        out.append((name + ".json", bytes(encode_strategy(r.strategy)).decode("ascii")))
    return out


def _system_seed() -> list[tuple[str, str]]:
    """The system file that ``scenario contracts`` writes for a scenario."""
    from mcsynth.robots.scenario import load_scenario
    from mcsynth.robots.system import contract_files
    files = contract_files(load_scenario(ENC / "scenarios" / "flow_two_rooms.toml"))
    return [(k, v) for k, v in files.items() if k.endswith(".mcs")][:3]


_DESIGN: list[Path] = []


def _design() -> Path:
    """A design folder that ``mcsynth flow`` wrote (made once, in a temp folder)."""
    if not _DESIGN:
        import tempfile

        from click.testing import CliRunner

        from mcsynth.cli.main import cli
        d = Path(tempfile.mkdtemp(prefix="mcsynth-fuzz-")) / "design"
        r = CliRunner().invoke(cli, ["flow", str(ENC / "scenarios" / "flow_two_rooms.toml"),
                                     "-o", str(d), "-q", "--no-ros"])
        assert r.exit_code == 0, r.output
        _DESIGN.append(d)
    return _DESIGN[0]


def _design_seeds(name: str) -> Callable[[], list[tuple[str, str]]]:
    return lambda: [(name, (_design() / name).read_text(encoding="utf-8"))]


def _allocation_reader(path: Path) -> object:
    """``codegen ros``'s reader of a design, with ``path`` as its allocation.json."""
    from mcsynth.codegen.design import load_design
    d = _design()
    (d / "allocation.json").write_bytes(path.read_bytes())
    return load_design(d)


def _travel_reader(path: Path) -> object:
    from mcsynth.cli.scenario import _travel_times
    return _travel_times(str(path))


READERS: dict[str, tuple[str, Callable[[Path], object], Callable[[], list[tuple[str, str]]]]] = {
    "native": (".mcs", _spec_reader, lambda: _seeds((ENC / "specs", "*.mcs"),
                                                     (ENC / "malformed", "*.mcs"))),
    "system": (".mcs", _spec_reader, lambda: _seeds((ENC / "systems", "*.mcs")) + _system_seed()),
    "gr1c": (".spc", _spec_reader, lambda: _seeds((CORPUS / "gr1c", "*.spc"))),
    "slugs": (".structuredslugs", _spec_reader,
              lambda: _seeds((CORPUS / "slugs", "*.structuredslugs"),
                             (CORPUS / "slugs-generated", "*.structuredslugs"))),
    "slugsin": (".slugsin", _spec_reader, lambda: _seeds((CORPUS / "slugs", "*.slugsin"))),
    "strategy": (".json", _strategy_reader, _strategy_seeds),
    "scenario": (".toml", _scenario_reader, lambda: _seeds((ENC / "scenarios", "*.toml"))),
    "allocation": (".json", _allocation_reader, _design_seeds("allocation.json")),
    "travel-times": (".json", _travel_reader, _design_seeds("travel_times.json")),
}

# outcome counts over the session, printed at the end (pytest -s)
COUNTS: collections.Counter[str] = collections.Counter()
CRASHES: list[str] = []


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print(f"\nfuzz readers: {dict(COUNTS)}")
    for c in CRASHES[:20]:
        print("  " + c)


@st.composite
def mutated(draw: st.DrawFn, seeds: list[tuple[str, str]]) -> tuple[str, str]:
    name, text = draw(st.sampled_from(seeds))
    for _ in range(draw(st.integers(1, 6))):
        n = len(text)
        kind = draw(st.sampled_from(["insert", "delete", "replace", "truncate", "hostile",
                                     "number", "number", "dup_line", "drop_line", "swap"]))
        at = draw(st.integers(0, n))
        if kind == "insert":
            text = text[:at] + draw(st.text(max_size=8)) + text[at:]
        elif kind == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 40)):]
        elif kind == "replace" and n:
            at = min(at, n - 1)
            text = text[:at] + draw(st.characters()) + text[at + 1:]
        elif kind == "truncate":
            text = text[:at]
        elif kind == "hostile":
            text = text[:at] + draw(st.sampled_from(HOSTILE)) + text[at:]
        elif kind == "number":
            runs = [m.span() for m in re.finditer(r"\d+", text)]
            if runs:
                a, b = runs[draw(st.integers(0, len(runs) - 1))]
                text = text[:a] + draw(st.sampled_from(NUMBERS)) + text[b:]
        else:
            lines = text.split("\n")
            i = draw(st.integers(0, len(lines) - 1))
            if kind == "dup_line":
                lines.insert(i, lines[i])
            elif kind == "drop_line":
                del lines[i]
            else:
                j = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
    return name, text


def _alarm(signum: int, frame: Any) -> None:
    raise Hang(f"over {LIMIT} s")


def read_one(reader: Callable[[Path], object], path: Path, text: str) -> str:
    """Write ``text`` to ``path`` and read it; the outcome's kind."""
    path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, LIMIT)
    t0 = time.monotonic()
    try:
        reader(path)
        return "ok"
    except McsynthError as e:
        # a user-facing error is one line (a caret excerpt aside)
        assert "\n" not in e.one_line(), e.one_line()
        return "error"
    except Hang:
        return "hang"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        if time.monotonic() - t0 > LIMIT:
            COUNTS["slow"] += 1


def _door_strategy() -> str:
    return _strategy_seeds()[0][1]


# inputs the fuzzing found crashing, fixed since: each must now be an McsynthError
FOUND = [
    ("strategy", lambda: re.sub(r'"state": \[\d+', '"state": [99999999999999999999',
                                _door_strategy(), count=1)),
    ("strategy", lambda: _door_strategy().replace('"mode": 0', '"mode": -99999999999999999999', 1)),
    ("strategy", lambda: '{"version": 1, "nodes": ' + "[" * 100_000 + "]" * 100_000 + "}"),
    ("slugs", lambda: "[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\n" + "(" * 3000 + "b\n"),
    ("slugsin", lambda: "[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\n" + "| " * 3000 + "b\n"),
    ("gr1c", lambda: "ENV: x;\nSYS: y;\nSYSTRANS: [](" + "!" * 3000 + "y');\n"),
    ("scenario", lambda: 'name = "x"\nmap = ' + "[" * 5000 + "]" * 5000 + "\n"),
    ("travel-times", lambda: '[{"robot": "r1", "from_cell": 0, "to_cell": 1, "steps": 1e400}]'),
    ("travel-times", lambda: "[" * 100_000 + "]" * 100_000),
    ("allocation", lambda: '{"robots": ' + "[" * 100_000 + "]" * 100_000 + "}"),
]


@pytest.mark.parametrize("kind, make", FOUND, ids=[k for k, _ in FOUND])
def test_found_crashes_are_errors_now(kind: str, make: Callable[[], str], tmp_path: Path) -> None:
    ext, reader, _ = READERS[kind]
    assert read_one(reader, tmp_path / f"found{ext}", make()) == "error"


@pytest.mark.parametrize("kind", list(READERS))
def test_reader_fails_only_with_its_own_errors(kind: str, tmp_path: Path) -> None:
    ext, reader, seed_fn = READERS[kind]
    seeds = seed_fn()
    if not seeds:
        pytest.skip(f"no seed files for {kind}")
    path = tmp_path / f"fuzz{ext}"
    found: list[str] = []

    @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.filter_too_much])
    @given(mutated(seeds))
    def run(case: tuple[str, str]) -> None:
        name, text = case
        COUNTS["inputs"] += 1
        try:
            got = read_one(reader, path, text)
        except Exception as e:     # not the project's own error: what the CLI calls internal
            COUNTS["crash"] += 1
            keep = tmp_path / f"crash-{len(found)}{ext}"
            keep.write_bytes(path.read_bytes())
            tb = traceback.extract_tb(e.__traceback__)[-1]
            msg = (f"{kind} {name}: {type(e).__name__}: {str(e)[:200]} at "
                   f"{Path(tb.filename).name}:{tb.lineno} (input kept in {keep})")
            CRASHES.append(msg)
            found.append(msg)
            return
        COUNTS[got] += 1
        if got == "hang":
            found.append(f"{kind} {name}: hang (over {LIMIT} s)")

    run()
    assert not found, "\n".join(found[:10])
