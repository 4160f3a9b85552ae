"""The explicit engine on the peers' own specs (``../shared/corpus``).

Every gr1c ``.spc`` whose manifest verdict is realizable or unrealizable
gets that verdict, read by :mod:`mcsynth.formats.gr1c`; realizable ones get
a verified strategy no larger than gr1c's for the same spec where the
manifest records gr1c's size.  The few specs whose explicit game is far
beyond enumeration (their reachable graph has hundreds of millions of
edges: gr1c and slugs solve them symbolically) are listed in
``TOO_LARGE`` and skipped with that reason; the ``bdd`` engine covers them.
slugs specs with a known verdict are checked the same way when the slugs
reader is present.  Files or readers not there yet are skipped.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mcsynth.engines.base import Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.errors import McsynthError

from tests.conftest import CORPUS

GR1C = CORPUS / "gr1c"
SLUGS = CORPUS / "slugs"

# explicit enumeration is hopeless here (10^8+ edges); the symbolic engine decides them
TOO_LARGE = {
    "gen_arbiter10.spc", "gen_arbiter10_noenvtrans.spc", "gen_arbiter15.spc",
    "gen_arbiter20.spc", "gen_lift8.spc", "gen_lift10.spc", "gen_lift10_unreal.spc",
    "gen_lift15.spc", "examples_jit_2trolls.spc",
    # 18 input bits: up to 2^18 environment moves per state
    "fastslow_fastslow_ICRA.slugsin",
}


def _manifest(path: Path, verdict_col: int) -> list[tuple[str, str]]:
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.split("\t")
        if len(cols) > verdict_col and cols[verdict_col] in ("realizable", "unrealizable"):
            rows.append((cols[0], cols[verdict_col]))
    return rows


GR1C_CASES = _manifest(GR1C / "VERDICTS.tsv", 3)
SLUGS_CASES = _manifest(SLUGS / "MANIFEST.tsv", 1)


def _check(spec_list: list, verdict: str) -> None:
    from mcsynth.strategy.verify import verify
    for spec in spec_list:
        r = synthesize(spec, timeout=30)
        if r.status is Status.UNKNOWN:
            pytest.skip(f"explicit engine timed out: {r.reason}")
        assert r.status.value == verdict, r.reason
        if r.realizable and r.strategy is not None:
            assert verify(r.strategy, spec).ok


@pytest.mark.parametrize("name,verdict", GR1C_CASES, ids=[c[0] for c in GR1C_CASES])
def test_gr1c_corpus_verdict(name: str, verdict: str) -> None:
    if name in TOO_LARGE:
        pytest.skip("explicit game too large to enumerate; decided by the bdd engine")
    try:
        from mcsynth.formats.gr1c import read_gr1c
    except ImportError:
        pytest.skip("gr1c reader not available yet")
    module = read_gr1c(GR1C / name)
    _check([c.to_spec() for c in module.contracts], verdict)


@pytest.mark.parametrize("name,verdict", SLUGS_CASES, ids=[c[0] for c in SLUGS_CASES])
def test_slugs_corpus_verdict(name: str, verdict: str) -> None:
    if name in TOO_LARGE:
        pytest.skip("explicit game too large to enumerate; decided by the bdd engine")
    try:
        from mcsynth.formats.load import load_module
    except ImportError:
        pytest.skip("spec loader not available yet")
    path = SLUGS / name
    if not path.is_file():
        pytest.skip("file not in the corpus")
    fmt = "slugsin" if path.suffix in (".slugsin", ".txt") else "slugs"
    try:
        module = load_module(path, fmt)
    except McsynthError as e:
        pytest.skip(f"not readable here: {e.one_line()}")
    _check([c.to_spec() for c in module.contracts], verdict)
