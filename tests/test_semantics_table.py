"""The initial-state semantics table (``encodings/specs/semantics/README.md``), cell by cell.

Every cell of the table names a spec (its column) and an ``--init`` mode
(its row) and starts with mcsynth's verdict.  Each cell is one test: the
spec's own header (``# verdict:`` / ``# init-semantics: MODE VERDICT``) must
say the same, and ``mcsynth synth --init MODE`` must answer it (exit 0
realizable, 3 unrealizable, 1 error), with the vacuity stated where the cell
says vacuous.  GR1C_DEFAULT is also checked against the gr1c verdict the
spec header records, the peer answer it exists to reproduce.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import ENCODINGS
from mcsynth.cli.main import cli

FOLDER = ENCODINGS / "specs" / "semantics"
TABLE = FOLDER / "README.md"


def _cells() -> list[tuple[str, str, str, bool]]:
    """(spec file, mode, verdict, vacuous) for every cell of the table."""
    lines = [ln for ln in TABLE.read_text(encoding="utf-8").splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    files = [(re.search(r"`([\w.]+\.mcs)`", h) or [None, None])[1] for h in header]
    out = []
    for ln in lines[2:]:
        cols = [c.strip() for c in ln.strip("|").split("|")]
        mode = cols[0].strip("`")
        for f, cell in zip(files, cols):
            if f is None:
                continue
            verdict = cell.split()[0]
            out.append((f, mode, verdict, "(vacuous)" in cell))
    return out


def _header(path: Path) -> tuple[dict[str, str], dict[str, str]]:
    modes: dict[str, str] = {}
    peers: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        m = re.match(r"#\s*verdict:\s*(\w+)", line)
        if m:
            modes["ALL_ENV_EXIST_SYS_INIT"] = m.group(1)
        m = re.match(r"#\s*init-semantics:\s*(\w+)\s+(\w+)", line)
        if m:
            modes[m.group(1)] = m.group(2)
        m = re.match(r"#\s*peer:\s*(\S+)\s+(\w+)", line)
        if m:
            peers[m.group(1)] = m.group(2)
    return modes, peers


CELLS = _cells()
EXIT = {"realizable": 0, "unrealizable": 3, "error": 1}


def _synth(*args: str) -> tuple[int, str]:
    r = CliRunner().invoke(cli, ["synth", *args])
    return r.exit_code, r.output


def test_the_table_covers_every_mode_and_spec() -> None:
    modes = {m for _, m, _, _ in CELLS}
    assert modes == {"ALL_ENV_EXIST_SYS_INIT", "GR1C_DEFAULT", "ALL_INIT", "ROBOTICS",
                     "ONE_SIDE_INIT"}
    assert {f for f, _, _, _ in CELLS} == {p.name for p in FOLDER.glob("*.mcs")}


@pytest.mark.parametrize("spec,mode,verdict,vacuous", CELLS,
                         ids=[f"{f[:-4]}-{m}" for f, m, _, _ in CELLS])
def test_cell(spec: str, mode: str, verdict: str, vacuous: bool) -> None:
    modes, peers = _header(FOLDER / spec)
    assert modes[mode] == verdict, "the table and the spec's header disagree"
    if mode == "GR1C_DEFAULT":
        assert verdict == peers["gr1c"], "GR1C_DEFAULT must give gr1c's default answer"
    code, out = _synth(str(FOLDER / spec), "--init", mode)
    assert code == EXIT[verdict], out
    if verdict == "realizable":
        assert ("vacuous" in out) == vacuous, out
    if verdict == "error":
        assert "ONE_SIDE_INIT needs env_init or sys_init to be empty" in out


def test_gr1c_default_is_the_default_where_sys_init_has_completions() -> None:
    """Off the edge case, GR1C_DEFAULT changes nothing: same verdicts on the golden specs."""
    for name, want in (("toy_init_choice.mcs", 0), ("toy_init_contradiction.mcs", 0),
                       ("arbiter2.mcs", 0), ("toy_unrealizable.mcs", 3)):
        base = _synth(str(ENCODINGS / "specs" / name))[0]
        got = _synth(str(ENCODINGS / "specs" / name), "--init", "GR1C_DEFAULT")[0]
        if name == "toy_init_contradiction.mcs":
            # its sys_init is unsatisfiable: the default says unrealizable, gr1c realizable
            assert (base, got) == (3, 0)
        else:
            assert base == got == want, name
