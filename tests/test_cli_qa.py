"""Bad input on every command, as a user would give it: the CLI contract of DESIGN.md.

Each case runs one command line in-process (click's CliRunner) and asserts:
the exit code DESIGN.md gives (1 bad input, 2 usage, 4 unknown), a first
stderr line ``file:line:col: message`` where the input has a position, no
traceback anywhere, no output file left behind by a failure, and ``--json``
stdout that parses.  Inputs are copies and mutations of ``encodings/`` and
the peers' corpus, made under ``tmp_path``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result

from conftest import CORPUS, ENCODINGS
from mcsynth.cli.main import cli

POSITION = re.compile(r"^[^:]+:\d+:\d+: ")
GARBAGE = bytes(range(128, 256)) + b"\x00\x01\x1b[31m" + bytes(range(0, 128, 3))


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Good and bad inputs for every command, in one directory."""
    d = tmp_path_factory.mktemp("qa")
    door = (ENCODINGS / "specs" / "door.mcs").read_text(encoding="utf-8")
    (d / "door.mcs").write_text(door, encoding="utf-8")
    spc = "ENV: x;\nSYS: y [0,4];\nENVINIT: !x;\nENVTRANS:;\nENVGOAL: []<>x;\n" \
          "SYSINIT: y=0;\nSYSTRANS: [](x -> (y'=0 | y'=4));\nSYSGOAL: []<>y=4;\n"
    (d / "ok.spc").write_text(spc, encoding="utf-8")
    (d / "trunc.spc").write_text(spc[: len(spc) // 2], encoding="utf-8")
    slugs = "[INPUT]\nx\n\n[OUTPUT]\ny\n\n[SYS_TRANS]\nx -> y'\n\n[SYS_LIVENESS]\ny\n"
    (d / "ok.structuredslugs").write_text(slugs, encoding="utf-8")
    (d / "trunc.structuredslugs").write_text(slugs.replace("x -> y'", "x ->"), encoding="utf-8")
    for ext in ("mcs", "spc", "structuredslugs", "slugsin", "toml", "json"):
        (d / f"empty.{ext}").write_bytes(b"")
        (d / f"garbage.{ext}").write_bytes(GARBAGE)
    (d / "late_garbage.mcs").write_bytes(door.encode("utf-8")[:120] + b"\xff\xfe" + b"rest\n")
    (d / "trunc.mcs").write_text(door[:200], encoding="utf-8")
    for name in ("dir.mcs", "dir.json", "dir.toml"):
        (d / name).mkdir()
    scen = (ENCODINGS / "scenarios" / "table1_9_2_2.toml").read_text(encoding="utf-8")
    (d / "ok.toml").write_text(scen, encoding="utf-8")
    (d / "badrobot.toml").write_text(scen.replace('r1 = "A"', 'r1 = "Z"'), encoding="utf-8")
    (d / "cyclic.toml").write_text(scen.replace('after = ["T1"]', 'after = ["T2"]'),
                                   encoding="utf-8")
    (d / "badsyntax.toml").write_text("name = \n", encoding="utf-8")
    r = CliRunner().invoke(cli, ["synth", str(d / "door.mcs"), "-o", str(d / "ok.json")])
    assert r.exit_code == 0, r.output
    good = (d / "ok.json").read_text(encoding="utf-8")
    (d / "trunc.json").write_text(good[: len(good) // 2], encoding="utf-8")
    (d / "legs.json").write_text('[{"robot": "r1", "from_cell": 0,', encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def design(work: Path) -> Path:
    """A design directory written by the flow (no ROS), and a broken copy of it."""
    out = work / "design"
    r = CliRunner().invoke(cli, ["flow", str(work / "ok.toml"), "-o", str(out), "-q",
                                 "--no-ros"])
    assert r.exit_code == 0, r.output
    broken = work / "design_badalloc"
    shutil.copytree(out, broken)
    (broken / "allocation.json").write_text('{"robots": {\n  "r1": [', encoding="utf-8")
    return out


def _run(args: list[str]) -> Result:
    return CliRunner().invoke(cli, args)


def _check(r: Result, code: int, positioned: bool, absent: list[Path]) -> None:
    everything = r.stdout + r.stderr
    assert "Traceback" not in everything, everything
    assert r.exit_code == code, everything
    if code == 1:
        assert r.stderr.strip(), "an error needs a message"
        first = r.stderr.splitlines()[0]
        if positioned:
            assert POSITION.match(first), first
        assert ".tmp" not in first, first  # name the target, not a temp file
        assert len(r.stderr.strip().splitlines()) <= 3, r.stderr  # message, line, caret
    for p in absent:
        assert not p.exists(), f"{p} left behind by a failed command"
        leftovers = [q.name for q in p.parent.glob(f".{p.name}.*")] if p.parent.is_dir() else []
        assert not leftovers, leftovers


# (command line with {w} for the work directory, exit code, positioned, files that must not exist)
CASES: list[tuple[str, int, bool, list[str]]] = [
    # show
    ("show {w}/nofile.mcs", 1, False, []),
    ("show {w}/dir.mcs", 1, False, []),
    ("show {w}/empty.mcs", 1, True, []),
    ("show {w}/garbage.mcs", 1, True, []),
    ("show {w}/late_garbage.mcs", 1, True, []),
    ("show {w}/trunc.mcs --json", 1, True, []),
    ("show {w}/garbage.spc", 1, True, []),
    ("show {w}/trunc.spc", 1, True, []),
    ("show {w}/garbage.structuredslugs", 1, True, []),
    ("show {w}/trunc.structuredslugs", 1, True, []),
    ("show {w}/garbage.slugsin", 1, True, []),
    ("show {w}/door.mcs --contract Nope", 1, False, []),
    ("show {w}/door.mcs --from gr1c", 1, True, []),
    ("show {w}/door.mcs --from bogus", 2, False, []),
    ("show {w}/ok.toml", 1, False, []),
    # convert
    ("convert {w}/nofile.mcs {w}/c1.spc", 1, False, ["c1.spc"]),
    ("convert {w}/garbage.mcs {w}/c2.spc", 1, True, ["c2.spc"]),
    ("convert {w}/trunc.spc {w}/c3.mcs", 1, True, ["c3.mcs"]),
    ("convert {w}/empty.mcs {w}/c4.mcs", 1, True, ["c4.mcs"]),
    ("convert {w}/door.mcs {w}/c5.spc --contract Nope", 1, False, ["c5.spc"]),
    ("convert {w}/door.mcs {w}/c6.xyz", 1, False, ["c6.xyz"]),
    ("convert {w}/door.mcs {w}/c7.mcs --to bogus", 2, False, ["c7.mcs"]),
    ("convert {w}/door.mcs -", 2, False, []),
    ("convert {w}/door.mcs /proc/mcsynth_qa.spc", 1, False, []),
    ("convert {w}/door.mcs {w}/dir.mcs", 1, False, []),
    ("convert {w}/door.mcs {w}/no/such/dir/c8.spc --json", 1, False, []),
    ("convert {w}/garbage.json {w}/c9.dot", 1, True, ["c9.dot"]),
    ("convert {w}/trunc.json {w}/c10.dot", 1, True, ["c10.dot"]),
    ("convert {w}/dir.json {w}/c11.dot", 1, False, ["c11.dot"]),
    ("convert {w}/ok.json {w}/c12.png", 1, False, ["c12.png"]),
    # synth / verify / explain
    ("synth {w}/nofile.mcs -o {w}/s1.json", 1, False, ["s1.json"]),
    ("synth {w}/garbage.mcs -o {w}/s2.json --json", 1, True, ["s2.json"]),
    ("synth {w}/trunc.structuredslugs -o {w}/s3.json", 1, True, ["s3.json"]),
    ("synth {w}/door.mcs --engine bogus -o {w}/s4.json", 2, False, ["s4.json"]),  # a Choice
    ("synth {w}/door.mcs --init bogus", 2, False, []),
    ("synth {w}/door.mcs -o /proc/mcsynth_qa.json", 1, False, []),
    ("synth {w}/door.mcs --dot /proc/mcsynth_qa.dot", 1, False, []),
    ("verify {w}/door.mcs {w}/nofile.json", 1, False, []),
    ("verify {w}/door.mcs {w}/empty.json --json", 1, True, []),
    ("verify {w}/door.mcs {w}/garbage.json", 1, True, []),
    ("verify {w}/door.mcs {w}/trunc.json", 1, True, []),
    ("verify {w}/ok.spc {w}/ok.json", 1, False, []),
    ("explain {w}/empty.mcs", 1, True, []),
    ("explain {w}/trunc.spc --json", 1, True, []),
    # check
    ("check {w}/nofile.mcs", 1, False, []),
    ("check {w}/garbage.mcs --json", 1, True, []),
    ("check {w}/trunc.spc", 1, True, []),      # a gr1c file is checked as one contract
    ("check {w}/door.mcs --method bogus", 2, False, []),
    # scenario
    ("scenario show {w}/nofile.toml", 1, False, []),
    ("scenario show {w}/empty.toml", 1, True, []),
    ("scenario show {w}/garbage.toml --json", 1, True, []),
    ("scenario show {w}/badsyntax.toml", 1, True, []),
    ("scenario show {w}/badrobot.toml", 1, True, []),
    ("scenario show {w}/cyclic.toml --json", 1, True, []),
    ("scenario show {w}/door.mcs", 1, True, []),
    ("scenario show {w}/ok.toml --png /proc/mcsynth_qa.png", 1, False, []),
    ("scenario show {w}/badrobot.toml --png {w}/p1.png", 1, True, ["p1.png"]),
    ("scenario contracts {w}/ok.toml -o /proc/mcsynth_qa", 1, False, []),
    ("scenario contracts {w}/cyclic.toml -o {w}/sc1", 1, True, ["sc1"]),
    ("scenario contracts {w}/ok.toml -o {w}/sc2 --travel-times {w}/legs.json", 1, True,
     ["sc2"]),
    ("scenario contracts {w}/ok.toml -o {w}/sc3 --travel-times {w}/garbage.json", 1, True,
     ["sc3"]),
    ("scenario contracts {w}/ok.toml -o {w}/sc4 --export bogus", 2, False, ["sc4"]),
    # flow
    ("flow {w}/nofile.toml -o {w}/f1 -q", 1, False, ["f1"]),
    ("flow {w}/cyclic.toml -o {w}/f2 -q", 1, True, ["f2"]),
    ("flow {w}/ok.toml -o {w}/f3 -q --allocator bogus", 2, False, ["f3"]),
    ("flow {w}/ok.toml -o {w}/f4 -q --engine bogus", 2, False, ["f4"]),  # a Choice
    # codegen
    ("codegen ros {w}/sc_none -o {w}/ws1/src", 1, False, ["ws1"]),
    ("codegen ros {w}/design -o {w}/ws2/src --initial r9=0", 1, False, ["ws2"]),
    ("codegen ros {w}/design -o {w}/ws3/src --initial bogus", 2, False, ["ws3"]),
    ("codegen ros {w}/design -o {w}/ws4/src --lang java", 2, False, ["ws4"]),
    ("codegen ros {w}/design_badalloc -o {w}/ws5/src", 1, True, ["ws5"]),
    ("codegen ros {w}/design -o /proc/mcsynth_qa/src", 1, False, []),
    # bench
    ("bench parse --clauses 0", 2, False, []),
    ("bench paper --rows 1_2_3", 2, False, []),
    ("bench paper --rows 9_2_2 --engines bogus -o {w}/b1", 2, False, ["b1"]),
    ("bench paper --rows 9_2_2 --timeout 0 -o {w}/b2", 2, False, ["b2"]),
    ("bench engines --peers bogus -o {w}/b3", 2, False, ["b3"]),
    ("bench engines --repeat 0 -o {w}/b4", 2, False, ["b4"]),
    ("bench smoke -o /proc/mcsynth_qa", 1, False, []),
    # usage
    ("no-such-command", 2, False, []),
    ("synth", 2, False, []),
]


@pytest.mark.parametrize("line,code,positioned,absent", CASES, ids=[c[0] for c in CASES])
def test_bad_input(work: Path, design: Path, line: str, code: int, positioned: bool,
                   absent: list[str]) -> None:
    args = line.replace("{w}", str(work)).split()
    r = _run(args)
    _check(r, code, positioned, [work / a for a in absent])


# commands that report, on good input: exit code and JSON on stdout (nothing else there)
JSON_CASES: list[tuple[str, tuple[int, ...]]] = [
    ("show {w}/door.mcs --json", (0,)),
    ("show {w}/ok.spc --json", (0,)),
    ("check {w}/ok.spc --json", (0,)),
    ("show {w}/ok.structuredslugs --json", (0,)),
    ("convert {w}/door.mcs {w}/j1.spc --json", (0,)),
    ("convert {w}/ok.spc {w}/j2.mcs --json", (0,)),
    ("convert {w}/ok.json {w}/j3.dot --json", (0,)),
    ("synth {w}/door.mcs --json", (0,)),
    ("synth {e}/specs/toy_unrealizable.mcs --json", (3,)),
    ("verify {w}/door.mcs {w}/ok.json --json", (0,)),
    ("explain {e}/specs/toy_unrealizable.mcs --json", (3,)),
    ("check {e}/specs/system_blinkers.mcs --json", (0, 3)),
    ("scenario show {w}/ok.toml --json", (0,)),
    ("scenario contracts {w}/ok.toml -o {w}/j4 --json", (0,)),
    ("codegen ros {w}/design -o {w}/j5/src --json", (0,)),
    ("bench parse --clauses 20 --json", (0,)),
]


@pytest.mark.parametrize("line,codes", JSON_CASES, ids=[c[0] for c in JSON_CASES])
def test_json_output(work: Path, design: Path, line: str, codes: tuple[int, ...]) -> None:
    args = line.replace("{w}", str(work)).replace("{e}", str(ENCODINGS)).split()
    r = _run(args)
    assert "Traceback" not in r.stdout + r.stderr
    assert r.exit_code in codes, r.stdout + r.stderr
    data: Any = json.loads(r.stdout)
    assert isinstance(data, dict) and data


def _slow_spec() -> Path:
    lift = CORPUS / "gr1c" / "gen_lift15.spc"
    return lift if lift.is_file() else ENCODINGS / "specs" / "lift3.mcs"


@pytest.mark.parametrize("command", ["synth", "explain"])
def test_timeout_is_unknown(work: Path, command: str) -> None:
    out = work / f"timeout_{command}.json"
    args = [command, str(_slow_spec()), "--timeout", "0.001", "--json"]
    if command == "synth":
        args += ["-o", str(out)]
    r = _run(args)
    assert "Traceback" not in r.stdout + r.stderr
    assert r.exit_code == 4, r.stdout + r.stderr
    json.loads(r.stdout)
    assert not out.exists()


def test_flow_timeout_is_unknown(work: Path) -> None:
    scen = ENCODINGS / "scenarios" / "table1_25_5_15.toml"
    r = _run(["flow", str(scen), "-o", str(work / "ft"), "-q", "--timeout", "0.001"])
    assert "Traceback" not in r.stdout + r.stderr
    assert r.exit_code == 4, r.stdout + r.stderr


def test_output_replaces_existing_file_with_a_normal_mode(work: Path) -> None:
    target = work / "existing.spc"
    target.write_text("old content\n", encoding="utf-8")
    r = _run(["convert", str(work / "door.mcs"), str(target)])
    assert r.exit_code == 0, r.output
    assert "old content" not in target.read_text(encoding="utf-8")
    fresh = work / "fresh.structuredslugs"
    r = _run(["convert", str(work / "door.mcs"), str(fresh)])
    assert r.exit_code == 0, r.output
    mask = os.umask(0)
    os.umask(mask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~mask
    assert not list(work.glob(".*.tmp"))


def test_non_utf8_byte_is_located(work: Path) -> None:
    r = _run(["show", str(work / "late_garbage.mcs")])
    assert r.exit_code == 1
    first, source, caret = r.stderr.splitlines()[:3]
    line, col = (int(x) for x in first.split(":")[1:3])
    text = (ENCODINGS / "specs" / "door.mcs").read_bytes()[:120].decode("utf-8")
    assert line == text.count("\n") + 1
    assert col == len(text) - (text.rfind("\n") + 1) + 1
    assert caret.index("^") == col - 1
    assert "\x1b" not in r.stderr  # a binary line is not echoed raw to the terminal


def test_strategy_error_points_at_the_node(work: Path, tmp_path: Path) -> None:
    obj = json.loads((work / "ok.json").read_text(encoding="utf-8"))
    last = list(obj["nodes"])[-1]
    obj["nodes"][last]["trans"] = [987654]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(obj, indent=1), encoding="utf-8")
    r = _run(["verify", str(work / "door.mcs"), str(bad)])
    assert r.exit_code == 1 and "Traceback" not in r.stderr
    first, source, caret = r.stderr.splitlines()[:3]
    assert POSITION.match(first) and "987654" in first
    assert source.strip().startswith(json.dumps(last) + ":")
    assert caret.index("^") == source.index('"')
