"""The shared incremental SAT instances answer exactly as fresh ones do."""

from __future__ import annotations

import pytest
from conftest import ENCODINGS

from mcsynth.checking.bmc import reset_pools
from mcsynth.checking.obligations import Options, check_decl
from mcsynth.logic.parser import parse_file

SYSTEMS = sorted((ENCODINGS / "systems").glob("*.mcs"))


@pytest.mark.parametrize("path", SYSTEMS, ids=[p.stem for p in SYSTEMS])
def test_shared_and_fresh_solvers_give_the_same_verdicts(path: object) -> None:
    mod = parse_file(path)  # type: ignore[arg-type]
    decls = [d for d in mod.checks if d.kind not in ("consistent", "well_separated")]
    opts = Options(method="bmc")
    shared = [[o.verdict for o in check_decl(d, mod, opts)] for d in decls]
    fresh = []
    for d in decls:
        reset_pools()
        fresh.append([o.verdict for o in check_decl(d, mod, opts)])
    assert shared == fresh
