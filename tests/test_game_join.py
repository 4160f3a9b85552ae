"""The clause join of game construction and verify: exact models, wide encodings.

The join (``mcsynth.engines.join.Join``) must return exactly the assignments a
brute-force enumeration finds, whatever shortcuts its plan takes (bitmask
intersection of tables, Boolean definitions computed instead of enumerated,
split implications, retired partial checks).  Games whose ``x * ysize + y``
codes overflow int64 are numbered by input id instead, and verify enumerates
wide input groups through the join; both are checked here end to end.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from mcsynth.engines.codec import decode_codes
from mcsynth.engines.game import build_game
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.clause_join import ClauseJoin
from mcsynth.strategy.replay import replay
from mcsynth.strategy.verify import verify
from hypothesis import strategies as st
from test_engines_common import _OUT, _atoms, random_specs


def _spec(text: str) -> GR1Spec:
    return parse_text(text).contracts[0].to_spec()


def _domains(spec: GR1Spec) -> dict[str, tuple[int, int]]:
    out: dict[str, tuple[int, int]] = {}
    for v in spec.variables:
        out[v.name] = out[key(v.name, True)] = (v.domain.lo, v.domain.size)
    return out


def _brute(clauses: tuple[Clause, ...], vmap: dict[str, Variable], fixed: dict[str, int],
           bind: list[str]) -> set[tuple[int, ...]]:
    doms = [vmap[k.rstrip("'")].domain for k in bind]
    out = set()
    for vals in itertools.product(*(list(d.codes()) for d in doms)):
        a: dict[str, Any] = dict(fixed)
        a.update(zip(bind, vals))
        if all(bool(compile_formula(c.formula, vmap)(a)) for c in clauses):
            out.add(tuple(int(x) for x in vals))
    return out


# a robot on a 3-cell line with one-hot occupancy and a sensor, a done flag and
# a target: definitions, implications with conjunctive consequents, unary init
LINE = """
contract Line {
  input pos : 0..2;
  input h0, h1, h2 : bool;
  input near : bool;
  output cmd : {stay, left, right};
  output tgt : 0..2;
  output done : bool;
  assume {
    init pos = 0;
    always cmd = stay -> pos' = pos;
    always cmd = left -> pos' = (if pos = 0 then 0 else pos - 1);
    always cmd = right -> pos' = (if pos = 2 then 2 else pos + 1);
    always h0' <-> pos' = 0;
    always h1' <-> pos' = 1;
    always h2' <-> pos' = 2;
    always pos' = 1 -> (near' <-> h1') && !near';
    always pos' != 1 -> (near' <-> h0' || h2');
  }
  guarantee {
    init done = false && tgt = 2;
    always done' <-> done || pos' = tgt';
    always tgt != pos -> tgt' = tgt;
    always tgt' != 1;
    always cmd' = left -> pos' != 0;
    infinitely often done;
  }
}
"""


def _line_text() -> str:
    # the parser may not know ``if then else``: spell the moves out
    out = []
    for line in LINE.splitlines():
        if "if pos" in line:
            continue
        out.append(line)
    text = "\n".join(out)
    moves = "".join(
        f"    always pos = {p} && cmd = {c} -> pos' = {q};\n"
        for p in range(3) for c, q in (("left", max(p - 1, 0)), ("right", min(p + 1, 2))))
    return text.replace("  }\n  guarantee", moves + "  }\n  guarantee", 1)


def _assert_join_is_brute(join: Join, clauses: tuple[Clause, ...], vmap: dict[str, Variable],
                          doms: dict[str, tuple[int, int]], fixed_keys: list[str],
                          bind: list[str], *, rows: int, seed: int, runs: int = 1,
                          what: str = "") -> None:
    """On random contexts (one row if nothing is fixed), ``join`` yields exactly the
    models enumeration finds, context by context, in each of ``runs`` runs."""
    rng = np.random.default_rng(seed)
    rows = rows if fixed_keys else 1
    ctx = {k: rng.integers(doms[k][0], doms[k][0] + doms[k][1], rows) for k in fixed_keys}
    for _ in range(runs):
        src, bound = join.run(ctx, rows)
        for r in range(rows):
            got = {tuple(int(bound[k][i]) for k in bind) for i in np.nonzero(src == r)[0]}
            want = _brute(clauses, vmap, {k: int(v[r]) for k, v in ctx.items()}, bind)
            assert got == want, (what, r)


@pytest.mark.parametrize("section", ["env", "sys", "init"])
def test_join_models_equal_brute_force(section: str) -> None:
    spec = _spec(_line_text())
    vmap = {v.name: v for v in spec.variables}
    doms = _domains(spec)
    cur = [v.name for v in spec.variables]
    xp = [key(v.name, True) for v in spec.inputs]
    yp = [key(v.name, True) for v in spec.outputs]
    if section == "env":
        clauses, fixed_keys, bind = spec.env_safety, cur, xp
    elif section == "sys":
        clauses, fixed_keys, bind = spec.sys_safety, cur + xp, yp
    else:
        clauses, fixed_keys, bind = tuple(spec.env_init) + tuple(spec.sys_init), [], cur
    join = Join(clauses, fixed_keys, bind, doms, vmap, GameLimits())
    # run twice: the second run may skip partial checks the first found idle
    _assert_join_is_brute(join, clauses, vmap, doms, fixed_keys, bind, rows=40, seed=3,
                          runs=2, what=section)


def test_line_synthesizes_and_verifies() -> None:
    from mcsynth.synthesis.explicit import synthesize
    spec = _spec(_line_text())
    res = synthesize(spec)
    assert res.realizable and res.strategy is not None
    assert verify(res.strategy, spec).ok


# 40 input bits that always agree and 26 output bits that copy them: 2^66 joint
# valuations, beyond int64 state codes, but only two reachable input valuations
WIDE_IN, WIDE_OUT = 40, 26


def _wide_text() -> str:
    ins = ", ".join(f"b{i}" for i in range(WIDE_IN))
    outs = ", ".join(f"y{i}" for i in range(WIDE_OUT))
    env = "".join(f"    init b{i} <-> b0;\n    always b{i}' <-> b0';\n"
                  for i in range(1, WIDE_IN))
    sys_ = "".join(f"    init y{i} <-> b0;\n    always y{i}' <-> b0';\n" for i in range(WIDE_OUT))
    return (f"contract Wide {{\n  input {ins} : bool;\n  output {outs} : bool;\n"
            f"  assume {{\n{env}    infinitely often b0;\n  }}\n"
            f"  guarantee {{\n{sys_}    infinitely often y0;\n  }}\n}}\n")


def test_game_codes_do_not_overflow_on_wide_encodings() -> None:
    spec = _spec(_wide_text())
    game = build_game(spec)
    assert game.xtable is not None
    assert game.stats["input_valuations"] == 2
    # b0 free initially and at every step: the two uniform valuations, each copied
    assert game.n_states == 2
    cols = game.decode(np.arange(game.n_states))
    for i in range(game.n_states):
        bits = {int(cols[f"b{j}"][i]) for j in range(WIDE_IN)}
        outs = {int(cols[f"y{j}"][i]) for j in range(WIDE_OUT)}
        assert len(bits) == 1 and outs == bits
    assert sorted(game.root_x().tolist()) == [0, (1 << WIDE_IN) - 1]


def test_wide_spec_synthesizes_and_verifies() -> None:
    from mcsynth.synthesis.explicit import synthesize
    spec = _spec(_wide_text())
    res = synthesize(spec)
    assert res.realizable and res.strategy is not None
    assert verify(res.strategy, spec).ok


# a one-hot occupancy encoding of 16 cells: the input group (pos', h0'..h15')
# has 2^20 valuations, times 16 positions: verify must join, not grid, it
HOT = 16


def _hot_text() -> str:
    ins = ", ".join(f"h{i}" for i in range(HOT))
    hot = "".join(f"    always h{i}' <-> pos' = {i};\n    init h{i} <-> pos = {i};\n"
                  for i in range(HOT))
    return (f"contract Hot {{\n  input pos : 0..{HOT - 1};\n  input {ins} : bool;\n"
            f"  output at3 : bool;\n"
            f"  assume {{\n    init pos = 0;\n{hot}"
            f"    always pos' = pos || pos' = pos + 1 || pos' = 0;\n"
            f"  }}\n  guarantee {{\n    init !at3;\n    always at3' <-> h3';\n  }}\n}}\n")


def test_verify_joins_wide_input_groups_like_the_dense_grid() -> None:
    spec = _spec(_hot_text())
    vmap = {v.name: v for v in spec.variables}
    rng = np.random.default_rng(5)
    ctx = {"pos": rng.integers(0, HOT, 50)}
    ctx.update({f"h{i}": (ctx["pos"] == i).astype(np.int64) for i in range(HOT)})
    ctx["at3"] = rng.integers(0, 2, 50)
    free = [(key(v.name, True), v) for v in spec.inputs]
    sparse = ClauseJoin(spec.env_safety, vmap, free, ctx, 50, dense_cells=0.0)
    assert all(g.vals is not None for g in sparse.groups if g.free)
    counts = sparse.counts()
    # pos' in {pos, pos + 1, 0} (pos + 1 only below 16); h' follows pos'
    want = np.where(ctx["pos"] == 0, 2, np.where(ctx["pos"] == HOT - 1, 2, 3))
    assert counts.tolist() == want.tolist()
    for row in range(5):
        for model in sparse.models(row):
            p = model[0]
            assert list(model[1:]) == [int(i == p) for i in range(HOT)]


def test_verify_on_wide_inputs_accepts_the_synthesized_and_rejects_a_broken_one() -> None:
    from mcsynth.synthesis.explicit import synthesize
    spec = _spec(_hot_text())
    res = synthesize(spec, minimize=False)
    assert res.realizable and res.strategy is not None
    m = res.strategy
    good = verify(m, spec)
    assert good.ok and good.stats["env_moves"] > 0
    # drop one transition of a node with several: an allowed move goes unanswered
    counts = np.diff(m.trans_ptr)
    node = int(np.nonzero(counts > 1)[0][0])
    keep = np.ones(m.n_transitions, dtype=bool)
    keep[int(m.trans_ptr[node])] = False
    ptr = np.zeros_like(m.trans_ptr)
    np.cumsum(np.bincount(np.repeat(np.arange(m.n_nodes), counts)[keep],
                          minlength=m.n_nodes), out=ptr[1:])
    bad = Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, ptr, m.trans_to[keep])
    r = verify(bad, spec)
    if r.ok:
        pytest.skip("the dropped transition was unreachable")
    assert r.kind == "deadlock"
    assert replay(spec, r, bad) is None


# a one-hot robot on a 5-cell line (the gr1c gridworld encoding): one Boolean per
# cell, an ``exactly one of`` point list over the next cells, moves as implications,
# a pinned flag, and a second point list over the pinned flag and three more bits
ONEHOT_CELLS = 5
# tables of at most 8 cells: both point lists (32 and 16 cells) stay clauses, as
# the 42-cell lists of gr1c's gridworlds do under the default limits
SMALL_TABLES = GameLimits(table_cells=8)


def _onehot_text() -> str:
    n = ONEHOT_CELLS
    cells = [f"c{i}" for i in range(n)]

    def exactly_one(names: list[str]) -> str:
        return " || ".join("(" + " && ".join((p if p == q else "!" + p) + "'" for p in names)
                           + ")" for q in names)
    moves = "".join(
        f"    always c{i} -> " + " || ".join(f"c{j}'" for j in (i - 1, i, i + 1)
                                           if 0 <= j < n) + ";\n" for i in range(n))
    return f"""
contract Hot {{
  input  wall : bool;
  output {", ".join(cells)} : bool;
  output z, d0, d1, d2 : bool;
  assume {{ init !wall; }}
  guarantee {{
    init c0 && !c1 && !c2 && !c3 && !c4 && !z && d0 && !d1 && !d2;
{moves}    always {exactly_one(cells)};
    always !z';
    always {exactly_one(["z", "d0", "d1", "d2"])};
    always wall' -> !c{n - 1}';
    always d0 -> d1';
    infinitely often c{n - 1} || wall;
  }}
}}
"""


@pytest.mark.parametrize("section", ["sys", "init"])
def test_join_binds_point_lists_and_pinned_keys_at_once(section: str) -> None:
    spec = _spec(_onehot_text())
    vmap = {v.name: v for v in spec.variables}
    doms = _domains(spec)
    cur = [v.name for v in spec.variables]
    if section == "sys":
        clauses = spec.sys_safety
        fixed_keys = cur + [key(v.name, True) for v in spec.inputs]
        bind = [key(v.name, True) for v in spec.outputs]
    else:
        clauses, fixed_keys, bind = tuple(spec.env_init) + tuple(spec.sys_init), [], cur
    join = Join(clauses, fixed_keys, bind, doms, vmap, SMALL_TABLES)
    # the plan takes the multi-key steps this test is about
    assert any(len(st.vars) > 1 for st in join.order)
    if section == "sys":
        assert any(st.pts is not None and st.pts_keys for st in join.order)
    _assert_join_is_brute(join, clauses, vmap, doms, fixed_keys, bind, rows=60, seed=5,
                          what=section)


def test_onehot_game_matches_the_integer_encoding() -> None:
    """The one-hot line and the same line with an integer position have the same
    reachable game up to the encoding: as many states, moves and answers."""
    from mcsynth.synthesis.explicit import synthesize
    hot = _spec(_onehot_text())
    n = ONEHOT_CELLS
    moves = "".join(f"    always pos = {i} -> " + " || ".join(
        f"pos' = {j}" for j in (i - 1, i, i + 1) if 0 <= j < n) + ";\n" for i in range(n))
    num = _spec(f"""
contract Num {{
  input  wall : bool;
  output pos : 0..{n - 1};
  output z, d0, d1, d2 : bool;
  assume {{ init !wall; }}
  guarantee {{
    init pos = 0 && !z && d0 && !d1 && !d2;
{moves}    always !z';
    always d0' || d1' || d2';
    always !(d0' && d1') && !(d0' && d2') && !(d1' && d2');
    always wall' -> pos' != {n - 1};
    always d0 -> d1';
    infinitely often pos = {n - 1} || wall;
  }}
}}
""")
    g2 = build_game(num)
    for limits in (GameLimits(), SMALL_TABLES):
        g1 = build_game(hot, limits=limits)
        assert (g1.n_states, g1.n_moves, g1.n_edges) == (g2.n_states, g2.n_moves, g2.n_edges)
    r1, r2 = synthesize(hot), synthesize(num)
    assert r1.status == r2.status
    if r1.strategy is not None:
        assert verify(r1.strategy, hot).ok


# a key pinned by a one-variable table that other tables also constrain: the
# pinned step must still check them (a step of its own, no index table)
PINNED = """
contract Pin {
  input  a : bool;
  output v : 0..2;
  output w : 0..2;
  assume { }
  guarantee {
    always a;
    always v' = 0 && v' = (v + 1) % 3;
    always w' != v;
  }
}
"""


def test_join_checks_every_table_on_a_pinned_key() -> None:
    spec = _spec(PINNED)
    vmap = {v.name: v for v in spec.variables}
    doms = _domains(spec)
    fixed_keys = [v.name for v in spec.variables] + [key(v.name, True) for v in spec.inputs]
    bind = [key(v.name, True) for v in spec.outputs]
    join = Join(spec.sys_safety, fixed_keys, bind, doms, vmap, GameLimits())
    rows = [(a, ap, v, w) for a in (0, 1) for ap in (0, 1) for v in range(3) for w in range(3)]
    ctx = {k: np.array([r[i] for r in rows]) for i, k in enumerate(["a", "a'", "v", "w"])}
    src, bound = join.run(ctx, len(rows))
    for r, vals in enumerate(rows):
        got = {tuple(int(bound[k][i]) for k in bind) for i in np.nonzero(src == r)[0]}
        want = _brute(spec.sys_safety, vmap, dict(zip(["a", "a'", "v", "w"], vals)), bind)
        assert got == want, vals


def _names(f: Any) -> list[Any]:
    from mcsynth.logic.ast import Name as _N, walk
    return [g for g in walk(f) if isinstance(g, _N)]


def _brute_game(spec: GR1Spec) -> dict[tuple[int, ...], dict[tuple[int, ...], set[tuple[int, ...]]]]:
    """Every valuation's env moves and the system's answers to each, by enumeration."""
    vmap = {v.name: v for v in spec.variables}
    xs = list(itertools.product(*(list(v.domain.codes()) for v in spec.inputs)))
    ys = list(itertools.product(*(list(v.domain.codes()) for v in spec.outputs)))
    out: dict[tuple[int, ...], dict[tuple[int, ...], set[tuple[int, ...]]]] = {}
    for x in xs:
        for y in ys:
            a: dict[str, Any] = dict(zip([v.name for v in spec.variables], x + y))
            moves: dict[tuple[int, ...], set[tuple[int, ...]]] = {}
            for xp in xs:
                a.update(zip([key(v.name, True) for v in spec.inputs], xp))
                if not all(bool(compile_formula(c.formula, vmap)(a)) for c in spec.env_safety):
                    continue
                moves[xp] = set()
                for yp in ys:
                    a.update(zip([key(v.name, True) for v in spec.outputs], yp))
                    if all(bool(compile_formula(c.formula, vmap)(a)) for c in spec.sys_safety):
                        moves[xp].add(yp)
            out[x + y] = moves
    return out


def _game_dict(spec: GR1Spec, limits: GameLimits) -> dict[tuple[int, ...], dict[tuple[int, ...],
                                                                             set[tuple[int, ...]]]]:
    g = build_game(spec, init_roots="all", limits=limits)
    sm = g.state_matrix(np.arange(g.n_states))
    nin = len(spec.inputs)
    out: dict[tuple[int, ...], dict[tuple[int, ...], set[tuple[int, ...]]]] = {}
    for s in range(g.n_states):
        moves: dict[tuple[int, ...], set[tuple[int, ...]]] = {}
        for m in range(int(g.mv_ptr[s]), int(g.mv_ptr[s + 1])):
            to = g.ans_to[int(g.ans_ptr[m]):int(g.ans_ptr[m + 1])]
            answers = {tuple(int(c) for c in sm[t][nin:]) for t in to}
            xcol = decode_codes(spec.inputs, g.mv_x[m:m + 1])
            xp = tuple(int(xcol[v.name][0]) for v in spec.inputs)
            moves[xp] = answers
        out[tuple(int(c) for c in sm[s])] = moves
    return out


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=random_specs(), pin=st.integers(0, 2),
       extra=st.lists(_atoms(_OUT, True), max_size=2))
def test_game_equals_enumeration_on_random_specs(spec: GR1Spec, pin: int,
                                                 extra: list[Any]) -> None:
    """Every state's env moves and answers, whatever the join plan (default tables,
    and tables of at most 2 cells, which turns most clauses into point lists and
    formulas), are exactly what enumerating all valuations finds.  A conjunction
    ``v' = pin & extra...`` is added: a key pinned by one conjunct and constrained
    by others."""
    names = {v.name for v in spec.outputs}
    extra = [f for f in extra if {n.name for n in _names(f)} <= names]
    if "v" in names:
        extra.insert(0, Op("=", (Name("v", True), Const(pin))))
    if extra:
        from mcsynth.logic.ast import conj
        spec = spec.with_sections(sys_safety=spec.sys_safety + (Clause(conj(extra)),))
    want = _brute_game(spec)
    for limits in (GameLimits(), GameLimits(table_cells=2)):
        assert _game_dict(spec, limits) == want
