"""The bdd engine's relational product, phase timings and optional state count."""

from __future__ import annotations

import pytest

from mcsynth.engines.support import Deadline, available_backends
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.verify import verify

SPEC = """
contract Counter {
  input  req : bool;
  input  lvl : 0..3;
  output ack : bool;
  output cnt : 0..4;
  assume {
    init !req && lvl = 0;
    always lvl' = lvl || lvl' = lvl + 1 || lvl' = 0;
    always req && !ack -> req';
    infinitely often !req;
  }
  guarantee {
    init !ack && cnt = 0;
    always ack' -> req';
    always cnt < 4 && req' -> cnt' = cnt + 1;
    always !req' -> cnt' = 0;
    always cnt = 4 -> cnt' = 4 || cnt' = 0;
    infinitely often ack || !req;
  }
}
"""


def _spec() -> GR1Spec:
    return parse_text(SPEC).contracts[0].to_spec()


@pytest.mark.parametrize("backend", [b for b in ("cudd", "autoref")
                                     if b in available_backends()])
def test_and_exists_is_the_quantified_conjunction(backend: str) -> None:
    from mcsynth.engines.bdd import SymbolicGame
    g = SymbolicGame(_spec(), backend)
    z = g.dom & g.js[0]
    for u, v, q in ((g.rho_s, g.prime(z), g.yp), (g.rho_e, ~g.rho_s, g.xp),
                    (g.rho_e & g.rho_s, z, g.x + g.y), (g.rho_s, z, [])):
        want = g.bdd.exist(list(q), u & v) if q else u & v
        assert g.and_exists(u, v, q) == want


def test_reachable_budget_and_state_count() -> None:
    from mcsynth.engines.bdd import BddEngine, SymbolicGame
    spec = _spec()
    g = SymbolicGame(spec)
    roots = g.env_init & g.sys_init
    reach = g.reachable(roots, Deadline(None, "test"))
    assert reach is not None and g.count(reach) >= g.count(roots) > 0
    # a budget already spent gives up before the first image
    assert g.reachable(roots, Deadline(None, "test"), budget=-1.0) is None
    counted = BddEngine(count_states=True, reduce=False).synthesize(spec)
    skipped = BddEngine(count_states=False, reduce=False).synthesize(spec)
    assert counted.realizable and skipped.realizable
    assert counted.stats["states"] == g.count(reach)
    assert "states" not in skipped.stats
    for res in (counted, skipped):
        assert res.strategy is not None and verify(res.strategy, spec).ok
        for k in ("construction_seconds", "fixpoint_seconds", "extraction_seconds",
                  "verify_seconds"):
            assert res.stats[k] >= 0.0


def test_reduction_drops_the_unread_counter_and_lifts_a_verified_strategy() -> None:
    from mcsynth.engines.bdd import BddEngine
    spec = _spec()
    full = BddEngine(reduce=False).synthesize(spec)
    red = BddEngine(reduce=True).synthesize(spec)
    assert full.realizable and red.realizable
    # ``cnt`` is read by no assumption and no goal: solved without, re-added after
    assert red.stats["reduced_outputs"] == ["cnt"]
    assert red.stats["winning_states"] < full.stats["winning_states"]
    assert red.strategy is not None
    assert [v.name for v in red.strategy.variables] == [v.name for v in spec.variables]
    assert verify(red.strategy, spec).ok
    # realizability alone is decided on the spec itself: no reduced strategy to lift
    alone = BddEngine(reduce=True).synthesize(spec, strategy=False)
    assert alone.realizable and alone.strategy is None and "reduced_outputs" not in alone.stats
