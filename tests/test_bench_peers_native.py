"""gr1c and slugs as peers: found or missing, run as whole processes, reading mcsynth's exports.

The first half needs no peer: a peer that is not found gives a `-` cell and
a note, a peer that fails or hangs gives an `error` / `timeout` cell (a real
process in a folder given as the peer folder), and the benchmark's spec
lists cover the corpora.  The second half runs the real gr1c and slugs on
mcsynth's exports when they are on PATH or in ``$MCSYNTH_PEER_DIR``
(``mcsynth bench engines --peer-dir`` takes the same folder), and is
skipped otherwise: CI has neither.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mcsynth.bench.exports_bench import ExportSpec, compare_one, export_specs
from mcsynth.bench.peers_bench import BenchSpec, EnginesOptions, _native_cells, peer_families
from mcsynth.bench.peers_native import find_peer, native_input, peer_verdict, run_native
from tests.conftest import CORPUS as _SIBLING, ENCODINGS

# the corpus beside the checkout, or where $MCSYNTH_CORPUS says (a work tree elsewhere)
CORPUS = _SIBLING if _SIBLING.is_dir() else Path(os.environ.get("MCSYNTH_CORPUS", _SIBLING))
GR1C = find_peer("gr1c")
SLUGS = find_peer("slugs")
SEMANTICS = sorted((ENCODINGS / "specs" / "semantics").glob("*.mcs"))


def _script(folder: Path, name: str, body: str) -> Path:
    p = folder / name
    p.write_text("#!/bin/sh\n" + body + "\n")
    p.chmod(0o755)
    return p


def _empty_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """PATH and $MCSYNTH_PEER_DIR with no peer on them (the interpreter is run by its path)."""
    empty = tmp_path / "nothing"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("MCSYNTH_PEER_DIR", raising=False)
    return empty


# ---------------------------------------------------------------- without the peers

def test_a_missing_peer_gives_a_dash_and_a_note(monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path) -> None:
    empty = _empty_path(monkeypatch, tmp_path)
    assert find_peer("gr1c", empty) is None and find_peer("slugs") is None
    row: dict[str, object] = {}
    verdicts: dict[str, str] = {}
    notes: list[str] = []
    _native_cells(BenchSpec("robot C_R", "grid 3x3", "robot:3"),
                  EnginesOptions(timeout=60, repeat=1), {"gr1c": None, "slugs": None},
                  row, verdicts, notes)
    assert row["gr1c_s"] == "-" and row["slugs_s"] == "-"
    assert "gr1c_vs_mcsynth" not in row
    # mcsynth itself ran as a whole process and decided the spec
    assert verdicts == {"mcsynth": "realizable"}
    assert isinstance(row["mcsynth_s"], float) and row["mcsynth_s"] > 0


def test_the_exports_row_of_a_missing_peer_is_a_dash(tmp_path: Path) -> None:
    spec = ExportSpec("encodings", ENCODINGS / "specs" / "arbiter2_unrealizable.mcs")
    row = compare_one(spec, {"gr1c": None, "slugs": None}, timeout=60)
    assert row["status"] == "compared" and row["mcsynth"] == "unrealizable"
    assert row["gr1c"] == "-" and row["slugs"] == "-"
    assert "gr1c_agrees" not in row and "slugs_agrees" not in row


def test_a_failing_or_hanging_peer_is_a_cell_not_a_crash(tmp_path: Path) -> None:
    bad = _script(tmp_path, "gr1c", 'echo "syntax error near line 3" >&2; exit 2')
    spc = tmp_path / "x.spc"
    spc.write_text("ENV: x;\nSYS: y;\n")
    r = run_native("gr1c", bad, spc, timeout=30)
    assert r.verdict == "error" and "exit 2" in r.detail and "syntax error" in r.detail
    # a peer that hangs is killed with the children it started, at the time-out
    pidfile = tmp_path / "child.pid"
    slow = _script(tmp_path, "slugs", f"sleep 60 & echo $! > {pidfile}; wait")
    t0 = time.perf_counter()
    r = run_native("slugs", slow, spc, timeout=1.0)
    assert r.verdict == "timeout" and time.perf_counter() - t0 < 20
    child = int(pidfile.read_text())
    for _ in range(50):
        if not Path(f"/proc/{child}").exists() or \
                Path(f"/proc/{child}/stat").read_text().split()[2] == "Z":
            break
        time.sleep(0.1)
    else:
        pytest.fail("the peer's child outlived the time-out")


def test_verdicts_are_read_from_each_peers_own_words() -> None:
    assert peer_verdict("gr1c", 0, "Realizable.\n", "") == ("realizable", "")
    assert peer_verdict("gr1c", 3, "Not realizable.\n", "") == ("unrealizable", "")
    assert peer_verdict("slugs", 0, "", "RESULT: Specification is realizable.\n")[0] == \
        "realizable"
    assert peer_verdict("slugs", 0, "", "RESULT: Specification is unrealizable.\n")[0] == \
        "unrealizable"
    # anything else is an error, never a verdict: gr1c's syntax-error exit, slugs' abort
    assert peer_verdict("gr1c", 2, "", "Error parsing")[0] == "error"
    assert peer_verdict("gr1c", 0, "Not realizable.\n", "")[0] == "error"
    assert peer_verdict("slugs", 1, "", "RESULT: Specification is realizable.")[0] == "error"
    assert peer_verdict("slugs", None, "", "")[0] == "timeout"


def test_a_peer_dir_is_searched_before_path(monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    _empty_path(monkeypatch, tmp_path)
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    a = _script(first, "gr1c", "exit 0")
    _script(second, "gr1c", "exit 0")
    monkeypatch.setenv("MCSYNTH_PEER_DIR", str(second))
    assert find_peer("gr1c", first) == a.resolve()
    assert find_peer("gr1c") == (second / "gr1c").resolve()
    (first / "slugs").write_text("not executable")
    assert find_peer("slugs", first) is None


def test_the_peer_input_is_the_file_itself_or_mcsynths_export(tmp_path: Path) -> None:
    spc = CORPUS / "gr1c" / "examples_trivial.spc"
    assert native_input("gr1c", spc, lambda: "unused", tmp_path) == spc
    mcs = ENCODINGS / "specs" / "arbiter2.mcs"
    out = native_input("slugs", mcs, lambda: "[INPUT]\nr\n", tmp_path)
    assert out.suffix == ".slugsin" and out.read_text() == "[INPUT]\nr\n"


@pytest.mark.skipif(not (CORPUS / "gr1c" / "VERDICTS.tsv").is_file(),
                    reason="the peers' corpus is not beside the checkout")
def test_the_benchmark_covers_the_gr1c_corpus_and_slugs_families() -> None:
    rows = [ln.split("\t") for ln in (CORPUS / "gr1c" / "VERDICTS.tsv").read_text().splitlines()
            if not ln.startswith("#")]
    gr1 = {Path(r[0]).stem for r in rows if r[3] in ("realizable", "unrealizable")}
    specs = peer_families(CORPUS)
    names = {b.name for b in specs}
    assert gr1 <= names
    assert not any("dreach" in n or "trivial_reach" in n for n in names)
    gen = {p.stem for p in (CORPUS / "slugs-generated").glob("*.structuredslugs")}
    assert gen <= names
    mo = [b.name for b in specs if b.family == "moving obstacle"]
    assert mo.index("moving_obstacle_8x8_0glitches") < mo.index("moving_obstacle_16x16_3glitches")
    # every spec once
    assert len({b.loader for b in specs}) == len(specs)
    ex = export_specs(CORPUS)
    assert {s.path.stem for s in ex if s.corpus == "gr1c"} == gr1
    assert any(s.path.parent.name == "semantics" for s in ex)


def test_a_peer_that_disagrees_fails_the_exports_bench(monkeypatch: pytest.MonkeyPatch,
                                                        tmp_path: Path) -> None:
    """A stand-in gr1c that answers realizable to everything: the unrealizable spec is listed."""
    from mcsynth.formats.load import load_module, save_module
    empty = _empty_path(monkeypatch, tmp_path)
    corpus = tmp_path / "corpus" / "gr1c"
    corpus.mkdir(parents=True)
    lines = ["# file\tgr1c\tomega\texpected\tnote"]
    for name, verdict in (("arbiter2", "realizable"), ("arbiter2_unrealizable", "unrealizable")):
        save_module(load_module(ENCODINGS / "specs" / f"{name}.mcs").contracts[0],
                    corpus / f"{name}.spc")
        lines.append(f"{name}.spc\t{verdict}\t{verdict}\t{verdict}\t")
    (corpus / "VERDICTS.tsv").write_text("\n".join(lines) + "\n")
    peers = tmp_path / "peers"
    peers.mkdir()
    _script(peers, "gr1c", 'echo "Realizable."; exit 0')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "mcsynth", "bench", "exports", "--peer-dir",
                        str(peers), "--corpus-dir", str(tmp_path / "corpus"), "--corpus", "gr1c",
                        "-o", str(out), "--timeout", "120"],
                       capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PATH=str(empty)))
    assert r.returncode == 3, r.stderr
    assert "VERDICTS DISAGREE" in r.stderr and "arbiter2_unrealizable.spc" in r.stderr
    assert "slugs not found" in r.stderr
    md = (out / "exports_vs_peers.md").read_text()
    assert "**DISAGREEMENTS**" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| gr1c | arbiter2_unrealizable"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:8] == ["unrealizable", "unrealizable", "realizable", "NO", "-", "–"]
    ok = next(ln for ln in md.splitlines() if ln.startswith("| gr1c | arbiter2.spc"))
    assert "| yes |" in ok
    csv = (out / "exports_vs_peers.csv").read_text()
    assert csv.splitlines()[0].startswith("corpus,spec,mcsynth,")


def test_unknown_peer_is_a_usage_error() -> None:
    r = subprocess.run([sys.executable, "-m", "mcsynth", "bench", "engines", "--peers",
                        "gr1c,nosuch"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and 'unknown peer "nosuch"' in r.stderr
    assert "gr1c" in r.stderr and "slugs" in r.stderr and "Traceback" not in r.stderr


# ---------------------------------------------------------------- with the real peers

def _header(path: Path, key: str) -> str | None:
    m = re.search(rf"^# peer: {re.escape(key)} (\w+)$", path.read_text(), re.M)
    return m.group(1) if m else None


@pytest.mark.skipif(GR1C is None, reason="gr1c is not on PATH or in $MCSYNTH_PEER_DIR")
@pytest.mark.parametrize("name", ["arbiter2.mcs", "arbiter2_unrealizable.mcs", "lift3.mcs",
                                  "lift3_unrealizable.mcs", "gridworld_obstacle.mcs"])
def test_gr1c_gives_mcsynths_verdict_on_the_export(name: str) -> None:
    row = compare_one(ExportSpec("encodings", ENCODINGS / "specs" / name),
                      {"gr1c": GR1C}, timeout=120)
    assert row["gr1c"] in ("realizable", "unrealizable"), row
    assert row["gr1c"] == row["mcsynth_gr1c_mode"] and row["gr1c_agrees"] == "yes"
    want = "unrealizable" if "unrealizable" in name else "realizable"
    assert row["gr1c"] == want


@pytest.mark.skipif(SLUGS is None, reason="slugs is not on PATH or in $MCSYNTH_PEER_DIR")
@pytest.mark.parametrize("name", ["arbiter2.mcs", "arbiter2_unrealizable.mcs", "lift3.mcs",
                                  "lift3_unrealizable.mcs", "gridworld_obstacle_unrealizable.mcs"])
def test_slugs_gives_mcsynths_verdict_on_the_export(name: str) -> None:
    row = compare_one(ExportSpec("encodings", ENCODINGS / "specs" / name),
                      {"slugs": SLUGS}, timeout=120)
    assert row["slugs"] == row["mcsynth"] and row["slugs_agrees"] == "yes", row
    want = "unrealizable" if "unrealizable" in name else "realizable"
    assert row["slugs"] == want


@pytest.mark.skipif(GR1C is None or SLUGS is None, reason="needs both gr1c and slugs")
@pytest.mark.parametrize("path", SEMANTICS, ids=[p.name for p in SEMANTICS])
def test_each_peer_reads_the_semantics_cases_as_the_table_says(path: Path) -> None:
    """The peers' verdicts in the semantics table, measured on mcsynth's exports."""
    row = compare_one(ExportSpec("encodings", path), {"gr1c": GR1C, "slugs": SLUGS},
                      timeout=120)
    assert row["status"] == "compared", row
    for peer in ("gr1c", "slugs"):
        want = _header(path, peer)
        assert want is not None
        assert row[peer] == want, (peer, row)
        assert row[f"{peer}_agrees"] == "yes", (peer, row)


@pytest.mark.skipif(GR1C is None or not (CORPUS / "gr1c").is_dir(),
                    reason="needs gr1c and the corpus")
def test_gr1c_on_the_export_of_a_corpus_spec_matches_its_verdict_table(tmp_path: Path) -> None:
    table = {ln.split("\t")[0]: ln.split("\t")[3]
             for ln in (CORPUS / "gr1c" / "VERDICTS.tsv").read_text().splitlines()
             if not ln.startswith("#")}
    assert GR1C is not None
    for name in ("gen_lift5_unreal.spc", "gen_arbiter5_noenvgoal.spc", "examples_gridworld_env.spc"):
        direct = run_native("gr1c", GR1C, CORPUS / "gr1c" / name, timeout=60)
        row = compare_one(ExportSpec("gr1c", CORPUS / "gr1c" / name), {"gr1c": GR1C},
                          timeout=120)
        assert direct.verdict == row["gr1c"] == table[name], (name, direct, row)


@pytest.mark.skipif(SLUGS is None, reason="slugs is not on PATH or in $MCSYNTH_PEER_DIR")
def test_slugs_on_its_own_file_and_on_the_export_agree() -> None:
    src = CORPUS / "slugs" / "unrealizable1.slugsin"
    if not src.is_file():
        pytest.skip("the peers' corpus is not beside the checkout")
    assert SLUGS is not None
    direct = run_native("slugs", SLUGS, src, timeout=60)
    row = compare_one(ExportSpec("slugs", src), {"slugs": SLUGS}, timeout=120)
    assert direct.verdict == row["slugs"] == row["mcsynth"] == "unrealizable"


def test_peer_environment_is_what_the_skips_look_at() -> None:
    """$MCSYNTH_PEER_DIR, when set, must hold the peers the tests above then run."""
    d = os.environ.get("MCSYNTH_PEER_DIR")
    if not d:
        pytest.skip("$MCSYNTH_PEER_DIR is not set")
    assert GR1C is not None or SLUGS is not None, f"neither gr1c nor slugs in {d}"
