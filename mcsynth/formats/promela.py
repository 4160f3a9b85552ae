"""Promela export of a strategy's closed loop, for re-verification by SPIN.

:func:`write_promela` writes one process that plays the environment and the
Mealy machine against each other, and one ``ltl`` property, the GR(1)
implication of the spec over four bits the process keeps::

    ltl gr1 { ([] env_ok && []<> env_round) -> ([] sys_ok && []<> sys_round) }

SPIN checks it with an acceptance-cycle search (``pan -a``).  The model
follows the project's Mealy semantics: at each step the environment picks
the next inputs, then the machine answers seeing them.

* **Every environment move.**  The next inputs are chosen one variable at a
  time over its whole domain (a nondeterministic ``if``), so SPIN explores
  every valuation; an env_safety clause is checked, in Promela, as soon as
  the inputs it reads are chosen, and a move that breaks one ends the run in
  the ``abandon`` sink, where ``env_ok`` is false: the assumption fails and
  the run satisfies the implication.  This only prunes moves; ``env_ok`` is
  evaluated again, on the whole of env_safety, when the step is done.
* **The machine's answer** is a table look-up on (node, inputs): one
  ``d_step`` per transition on small machines, and past
  :data:`C_TABLE_FROM` transitions one ``d_step`` whose ``c_code`` searches
  C tables of the answers (``spin -a`` and gcc take time in the number of
  Promela statements, nearly none in the size of a C array).  An allowed move without an answer sets ``stuck``: the run
  stays in that state forever with ``sys_ok`` false, a violation unless the
  environment broke its own assumptions first (``env_round`` holds there,
  so env justice cannot excuse the system).
* **The bits** are recomputed when a step is complete (``ph`` 1 at the first
  state, 2 after) and neutral while one is being chosen (``ph`` 0: ``*_ok``
  1, ``*_round`` 0).  ``env_ok`` is env_init at the first state and
  env_safety after; ``sys_ok`` likewise with sys_init and sys_safety.
  Safety clauses read the previous state from the ``p_`` copies and the new
  one from the ``v_`` variables, so the property needs no ``X``.  The
  justice conditions ``GF J_0 & ... & GF J_(m-1)`` become one ``GF`` of a
  bit set whenever a counter through the ``J_i`` wraps around (the usual
  reduction of generalized Buchi acceptance): SPIN's LTL translation is
  exponential in the number of ``[]<>`` terms, and this keeps the never
  claim a few states whatever the spec's size.
* **One stored state per step.**  A step (the inputs chosen, the answer,
  the bits) is one ``atomic`` sequence, so pan stores only the states
  between steps; in them the ``p_`` copies are cleared (they are read by
  the bits only) and the sink is entered with every variable cleared, so
  that a state is stored once, not once per way of reaching it.  This is
  exact (no state is merged with one that has another future); it halves
  pan's states and more on the robot machines of Table 1.
* **Initial states** follow :class:`~mcsynth.engines.base.InitSemantics` as
  :func:`mcsynth.strategy.verify.verify` reads it: a run may start in any
  initial node (its sys_init is checked where env_init holds), and the
  quantified part is covered: every input valuation of env_init
  (``ALL_ENV_EXIST_SYS_INIT``), every full valuation of env_init & sys_init
  (``ALL_INIT``, ``ROBOTICS``), of a nonempty env_init or of ``True``
  (``ONE_SIDE_INIT``), or at least one node (``ONE_SIDE_INIT`` with a
  sys_init); a valuation no initial node covers starts a stuck run.

Values are the project's codes (Booleans 0/1, integers themselves, enum
values their indices); variables are renamed ``v_NAME`` so that no spec name
meets a Promela keyword.  The machine must be deterministic (one answer per
node and input), as :func:`~mcsynth.strategy.verify.verify` requires.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError, SpecError
from mcsynth.formats.spin import _ident, _resolve_enums
from mcsynth.logic.ast import CMP_OPS, TEMPORAL_OPS, Const, Formula, Name, Op, names
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.evaluate import _enum_domain
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["write_promela", "promela_files", "PROPERTY", "MODEL", "TABLES", "C_TABLE_FROM"]

PROPERTY = "gr1"
MODEL, TABLES = "model.pml", "mc_tables.c"
# machines with more transitions than this get their answers as C tables
C_TABLE_FROM = 200

_CMP = {"=": "==", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">="}
_ARITH = {"+": "+", "-": "-", "*": "*"}


def _ctype(d: Domain) -> str:
    if d.is_bool:
        return "bit"
    if 0 <= d.lo and d.hi <= 255:
        return "byte"
    if -32768 <= d.lo and d.hi <= 32767:
        return "short"
    return "int"


class _Writer:
    """Formulas as Promela expressions (0/1 for Booleans), names through ``ident``."""

    def __init__(self, variables: Sequence[Variable], ident: Callable[[str, bool], str]) -> None:
        self.vars = {v.name: v for v in variables}
        self.ident = ident

    def expr(self, f: Formula, dom: Domain | None = None) -> str:
        if isinstance(f, Const):
            v = f.value
            if isinstance(v, bool):
                return "1" if v else "0"
            if isinstance(v, str):
                if dom is None or v not in dom.values:
                    raise SpecError(f'cannot place the enum literal "{v}" in a domain', f.loc)
                return str(dom.values.index(v))
            return str(v) if v >= 0 else f"({v})"
        if isinstance(f, Name):
            if f.name not in self.vars:
                raise SpecError(f'undeclared variable "{f.name}"', f.loc)
            return self.ident(f.name, f.primed)
        op, a = f.op, f.args
        if op in TEMPORAL_OPS:
            raise SpecError(f'temporal operator "{op}" inside a GR(1) clause', f.loc)
        if op == "!":
            return f"(!{self.expr(a[0])})"
        if op in ("&", "|"):
            sep = " && " if op == "&" else " || "
            return "(" + sep.join(self.expr(x) for x in a) + ")"
        if op == "->":
            return f"(!{self.expr(a[0])} || {self.expr(a[1])})"
        if op in ("<->", "^"):
            # Booleans are 0/1 in Promela (C): equivalence is equality
            return f"({self.expr(a[0])} {'==' if op == '<->' else '!='} {self.expr(a[1])})"
        if op == "ite":
            d = dom or _enum_domain(f, self.vars)
            return f"({self.expr(a[0])} -> {self.expr(a[1], d)} : {self.expr(a[2], d)})"
        if op in CMP_OPS:
            f2 = _resolve_enums(f, self.vars)
            assert isinstance(f2, Op)
            d = _enum_domain(f2.args[0], self.vars) or _enum_domain(f2.args[1], self.vars)
            return f"({self.expr(f2.args[0], d)} {_CMP[op]} {self.expr(f2.args[1], d)})"
        if op in _ARITH:
            return f"({self.expr(a[0])} {_ARITH[op]} {self.expr(a[1])})"
        if op == "neg":
            return f"(-{self.expr(a[0])})"
        if op in ("/", "%"):
            # the project's floor division and modulo (0 for a zero divisor);
            # C truncates toward zero, so correct the quotient when signs differ
            n, d_ = self.expr(a[0]), self.expr(a[1])
            q = (f"({n} / {d_} - ((({n} % {d_}) != 0 && (({n} < 0) != ({d_} < 0))) -> 1 : 0))")
            if op == "/":
                return f"(({d_} == 0) -> 0 : {q})"
            return f"(({d_} == 0) -> 0 : ({n} - {d_} * {q}))"
        raise SpecError(f'cannot write operator "{op}" in Promela', f.loc)

    def conj(self, clauses: Sequence[Clause]) -> str:
        if not clauses:
            return "1"
        return "(" + " && ".join(self.expr(c.formula) for c in clauses) + ")"


def _staged(clauses: Sequence[Clause], order: Sequence[str],
            read: Callable[[Clause], set[str]]) -> list[list[Clause]]:
    """Clauses by the position in ``order`` after which all they read is chosen (0 = before)."""
    pos = {n: i + 1 for i, n in enumerate(order)}
    out: list[list[Clause]] = [[] for _ in range(len(order) + 1)]
    for c in clauses:
        out[max((pos[n] for n in read(c) if n in pos), default=0)].append(c)
    return out


def _answers(mealy: Mealy) -> list[dict[tuple[int, ...], int]]:
    """Each node's successor by the input part of the successor (deterministic machines only)."""
    k = len(mealy.inputs)
    ptr = np.asarray(mealy.trans_ptr)
    out: list[dict[tuple[int, ...], int]] = []
    for u in range(mealy.n_nodes):
        answers: dict[tuple[int, ...], int] = {}
        for j in (int(x) for x in mealy.trans_to[ptr[u]:ptr[u + 1]]):
            key = tuple(int(x) for x in mealy.state[j, :k])
            if answers.setdefault(key, j) != j:
                raise McsynthError(f"the Promela export needs a deterministic machine: node {u} "
                                   f"has two successors for one input")
        out.append(answers)
    return out


def _promela_lookup(mealy: Mealy, answers: list[dict[tuple[int, ...], int]],
                    match: Callable[[int, Sequence[int]], str],
                    assign: Callable[[int, Sequence[int]], str], settle: str) -> list[str]:
    """The look-up as Promela: one transition per answer (a d_step guarded by the inputs;
    SPIN bounds a d_step's length, so the whole look-up is not one)."""
    k = len(mealy.inputs)
    in_cols = list(range(k))
    out_cols = list(range(k, len(mealy.variables)))
    out = ["     if"]
    for u, ans in enumerate(answers):
        if not ans:
            continue
        out.append(f"     :: node == {u} ->")
        out.append("        if")
        for j in ans.values():
            out.append(f"        :: d_step {{ {match(j, in_cols)} -> {assign(j, out_cols)} }}")
        out.append("        :: else -> stuck = 1")
        out.append("        fi")
    out.append("     :: else -> stuck = 1")
    out.append("     fi;")
    out.append(f"     d_step {{ {settle} }}")
    return out


def _c_array(name: str, values: Sequence[int]) -> str:
    body = ",\n".join(", ".join(str(int(v)) for v in values[i:i + 16])
                       for i in range(0, len(values), 16)) if len(values) else "0"
    return f"const int {name}[] = {{\n{body}\n}};"


def _c_lookup(mealy: Mealy, answers: list[dict[tuple[int, ...], int]], base: dict[str, str],
              settle: str) -> tuple[list[str], list[str], str]:
    """The look-up as one d_step over C tables (``c_decl``, ``c_code``): per node, the
    answers sorted by input code, found by binary search.  spin -a and the C compiler
    take time in the number of Promela statements; the tables cost them nearly nothing."""
    ins, outs = mealy.inputs, mealy.outputs
    k = len(ins)
    strides = [1] * k
    for i in range(k - 2, -1, -1):
        strides[i] = strides[i + 1] * ins[i + 1].domain.size
    ptr: list[int] = [0]
    keys: list[int] = []
    tos: list[int] = []
    vals: list[int] = []
    for ans in answers:
        rows = sorted((sum((c - v.domain.lo) * st for c, v, st in zip(key, ins, strides)), j)
                      for key, j in ans.items())
        for code, j in rows:
            keys.append(code)
            tos.append(j)
            vals.extend(int(x) for x in mealy.state[j, k:])
        ptr.append(len(keys))
    code_expr = " + ".join(f"(now.{base[v.name]} - ({v.domain.lo})) * {st}"
                           for v, st in zip(ins, strides)) or "0"
    nout = len(outs)
    sets = " ".join(f"now.{base[v.name]} = mc_out[mc_lo * {nout} + {i}];"
                    for i, v in enumerate(outs))
    return [
        "     d_step {",
        "       c_code { {",
        f"         int mc_code = {code_expr};",
        "         int mc_lo = mc_ptr[now.node], mc_hi = mc_ptr[now.node + 1], mc_end = mc_hi;",
        "         while (mc_lo < mc_hi) { int mc_mid = (mc_lo + mc_hi) / 2;",
        "           if (mc_key[mc_mid] < mc_code) mc_lo = mc_mid + 1; else mc_hi = mc_mid; }",
        "         if (mc_lo < mc_end && mc_key[mc_lo] == mc_code) {",
        f"           {sets} now.node = mc_to[mc_lo];",
        "         } else { now.stuck = 1; }",
        "       } };",
        f"       {settle}",
        "     }",
    ], [
        f"/* the machine's answers are C tables in {TABLES}, compiled beside pan.c */",
        "c_decl { extern const int mc_ptr[], mc_key[], mc_to[], mc_out[]; }",
    ], "\n".join([f"/* answers of the machine of {PROPERTY}_loop, written by mcsynth: per node n,"
                   " entries mc_ptr[n] .. mc_ptr[n+1]-1 by increasing input code */",
                   _c_array("mc_ptr", ptr), _c_array("mc_key", keys), _c_array("mc_to", tos),
                   _c_array("mc_out", vals)]) + "\n"


def write_promela(mealy: Mealy, spec: GR1Spec,
                  init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                  c_table: bool | None = None) -> str:
    """The Promela model of :func:`promela_files` (with C tables it needs their file too)."""
    return promela_files(mealy, spec, init, c_table)[MODEL]


def promela_files(mealy: Mealy, spec: GR1Spec,
                  init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                  c_table: bool | None = None) -> dict[str, str]:
    """The Promela model and ``ltl`` property of ``mealy`` against ``spec`` (module docstring).

    Returns ``{file name: text}``: :data:`MODEL`, and :data:`TABLES` when the
    machine's answers are C tables (compile it with pan.c).  ``c_table``
    chooses: Promela statements (readable; False) or C tables behind
    ``c_code`` (True; SPIN bounds the text of a ``c_decl``, so they are a file
    of their own); by default the tables past :data:`C_TABLE_FROM` transitions.
    """
    variables = mealy.variables
    if [v.name for v in variables] != [v.name for v in spec.inputs + spec.outputs]:
        raise McsynthError("the strategy's variables are not the spec's inputs then outputs")
    inputs, outputs = mealy.inputs, mealy.outputs
    k = len(inputs)
    input_names = {v.name for v in inputs}
    for c in spec.env_safety:
        for n, primed in names(c.formula):
            if primed and n not in input_names:
                raise McsynthError(f'an assumption reads the next value of output "{n}"', c.loc)

    base: dict[str, str] = {}
    for v in variables:
        name = "v_" + _ident(v.name)
        while name in base.values():
            name += "_"
        base[v.name] = name

    def now(n: str, primed: bool) -> str:
        return base[n]

    def step(n: str, primed: bool) -> str:
        return base[n] if primed else "p" + base[n][1:]

    w_now = _Writer(variables, now)
    w_step = _Writer(variables, step)

    out: list[str] = [
        f"/* closed loop of a Mealy machine ({mealy.n_nodes} nodes, "
        f"{mealy.n_transitions} transitions) with spec {spec.name}, "
        f"initial states {init.value}; written by mcsynth */"]
    for v in variables:
        side = "input " if v.is_input else "output"
        out.append(f"{_ctype(v.domain)} {base[v.name]}, p{base[v.name][1:]};"
                   f"   /* {side} {v.name}: {v.domain} */")
    out += ["int node;     /* the machine's node */",
            "byte ph;      /* 0 while a step is chosen, 1 at the first state, 2 after it */",
            "bit stuck;    /* an allowed move the machine does not answer */",
            "bit gone;     /* the environment broke an assumption: the run is over */",
            "bit env_ok = 1, sys_ok = 1;  /* the state (step) keeps the assumptions, guarantees */",
            "bit env_round, sys_round;    /* every env (sys) justice seen since the last round */",
            "byte ej, sj;                 /* the env (sys) justice awaited in this round */",
            ""]

    def justice(w: _Writer, clauses: Sequence[Clause]) -> list[str]:
        return [w.expr(c.formula) for c in clauses] or ["1"]

    je = justice(w_now, spec.env_justice)
    js = justice(w_now, spec.sys_justice)

    def rounds(live: list[str], counter: str, bit: str) -> list[str]:
        # GF e_0 & ... & GF e_(m-1) is GF of a bit set when a counter through
        # the e_i wraps around (the generalized Buchi condition with one set)
        if len(live) == 1:
            return [f"{bit} = {live[0]}"]
        opts = " ".join(f":: {counter} == {i} && {e} -> {counter} = {(i + 1) % len(live)}"
                        + (f"; {bit} = 1" if i == len(live) - 1 else "")
                        for i, e in enumerate(live))
        return [f"{bit} = 0", f"if {opts} :: else -> skip fi"]

    def settle(ph: int) -> str:
        if ph == 1:
            env = w_now.conj(spec.env_init)
            sys = f"(!stuck && {w_now.conj(spec.sys_init)})"
        else:
            env = w_step.conj(spec.env_safety)
            sys = f"(!stuck && {w_step.conj(spec.sys_safety)})"
        parts = [f"ph = {ph}", f"env_ok = {env}", f"sys_ok = {sys}"]
        # a stuck state repeats forever: its env justice holds, so that only the
        # environment's safety can excuse the system
        parts += ["if :: stuck -> env_round = 1 :: else -> "
                  + "; ".join(rounds(je, "ej", "env_round")) + " fi"]
        parts += rounds(js, "sj", "sys_round")
        if ph == 2:
            # the previous state is read: forget it, so that a state is stored once
            # whatever step led to it (else once per predecessor)
            parts += [f"p{base[v.name][1:]} = 0" for v in variables]
        return "; ".join(parts)

    # the sink, entered with every variable cleared: one state however the
    # environment broke its assumptions (a jump with the values kept would store
    # one state per broken move)
    zero = "; ".join(f"{base[v.name]} = 0; p{base[v.name][1:]} = 0" for v in variables)
    sink = (f"d_step {{ gone = 1; {zero + '; ' if zero else ''}node = 0; stuck = 0; ph = 2; "
            "env_ok = 0; sys_ok = 1; env_round = 0; sys_round = 0; ej = 0; sj = 0 }; "
            "goto abandon")

    def choose(scope: Sequence[Variable], checks: list[list[Clause]], w: _Writer,
               pad: str) -> list[str]:
        lines: list[str] = []
        for i in range(len(scope) + 1):
            if i:
                v = scope[i - 1]
                opts = " ".join(f":: {base[v.name]} = {c}" for c in v.domain.codes())
                lines.append(f"{pad}if {opts} fi;")
            if checks[i]:
                lines.append(f"{pad}if :: {w.conj(checks[i])} -> skip :: else -> {sink} fi;")
        return lines

    def match(node: int, cols: Sequence[int]) -> str:
        row = mealy.state[node]
        return _match_row(base, [variables[i] for i in cols], tuple(int(row[i]) for i in cols))

    def assign(node: int, cols: Sequence[int]) -> str:
        row = mealy.state[node]
        return "; ".join([f"{base[variables[i].name]} = {int(row[i])}" for i in cols]
                         + [f"node = {node}"])

    # -- initial states
    initial = sorted({int(x) for x in np.asarray(mealy.initial).reshape(-1)})
    out.append(f"active proctype {PROPERTY}_loop() {{")
    out.append("  if")
    for i in initial:
        out.append(f"  :: d_step {{ {assign(i, range(len(variables)))} }}")
    one_side_sys = init is InitSemantics.ONE_SIDE_INIT and bool(spec.sys_init)
    if one_side_sys and spec.env_init:
        raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; both are given")
    if one_side_sys:
        if not initial:
            out.append("  :: stuck = 1")
    else:
        if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
            scope, cover = list(inputs), list(spec.env_init)
        else:
            scope = list(variables)
            cover = list(spec.env_init) + ([] if init is InitSemantics.ONE_SIDE_INIT
                                            else list(spec.sys_init))
        in_scope = {v.name for v in scope}
        for c in cover:
            stray = {n for n, _ in names(c.formula)} - in_scope
            if stray:
                raise McsynthError(f"under {init.value} the initial condition may not read "
                                   + ", ".join(sorted(stray)), c.loc)
        cols = [variables.index(v) for v in scope]
        seen = sorted({tuple(int(x) for x in mealy.state[i, cols]) for i in initial})
        covered = " || ".join(_match_row(base, scope, r) for r in seen) or "0"
        out.append("  :: skip ->")
        out += choose(scope, _staged(cover, [v.name for v in scope],
                                     lambda c: {n for n, _ in names(c.formula)}), w_now, "     ")
        out.append(f"     if :: ({covered}) -> {sink} "
                   f":: else -> stuck = 1 fi")
    out.append("  fi;")
    # the first state is complete: its bits, once for every way of starting
    out.append(f"  d_step {{ {settle(1)} }};")

    # -- the steps
    out.append("  do")
    out.append("  :: stuck")
    copy = "; ".join(f"p{base[v.name][1:]} = {base[v.name]}" for v in variables)
    neutral = "ph = 0; env_ok = 1; sys_ok = 1; env_round = 0; sys_round = 0"
    # one step is one atomic sequence: pan stores the states between steps only,
    # not those in which the inputs are being chosen
    out.append(f"  :: atomic {{ !stuck -> d_step {{ {copy + '; ' if copy else ''}{neutral} }};")
    checks = _staged(spec.env_safety, [v.name for v in inputs],
                     lambda c: {n for n, p in names(c.formula) if p})
    out += choose(inputs, checks, w_step, "     ")
    answers = _answers(mealy)
    files: dict[str, str] = {}
    width = int(np.prod([v.domain.size for v in inputs], dtype=np.float64)) if inputs else 1
    if c_table is None:
        c_table = mealy.n_transitions > C_TABLE_FROM
    if c_table and width < 1 << 30:
        body, decl, tables = _c_lookup(mealy, answers, base, settle(2))
        files[TABLES] = tables
        out += body
        at = out.index(f"active proctype {PROPERTY}_loop() {{")
        out[at:at] = decl + [""]
    else:
        out += _promela_lookup(mealy, answers, match, assign, settle(2))
    out.append("     }")
    out.append("  od;")
    out.append("abandon:")
    out.append("  do :: gone od")
    out.append("}")
    out.append("")
    out.append(f"ltl {PROPERTY} {{ ([] env_ok && []<> env_round) -> ([] sys_ok && []<> sys_round) }}")
    files[MODEL] = "\n".join(out) + "\n"
    return files


def _match_row(base: dict[str, str], scope: Sequence[Variable], row: tuple[int, ...]) -> str:
    """``v_a == 1 && v_b == 0``: the Promela test that the variables of ``scope`` hold ``row``."""
    if not scope:
        return "1"
    return "(" + " && ".join(f"{base[v.name]} == {c}" for v, c in zip(scope, row)) + ")"
