"""The system file of a scenario: its contracts and the relations that hold between them.

Spellini et al. (CODES+ISSS 2019), section 4, decompose the holistic
contract C_S into a robot contract C_R per robot, an environment contract
C_E and a mission contract C_M, and claim C_S <= C_R "with A_S subset A_R"
(likewise for C_E and C_M) and that the composition of the parts
implements C_S.  Read as trace sets with the algebra of ``DESIGN.md``
(refinement C <= C' is A ⊇ A' and G ⊆ G'; OCRA's obligations for a
decomposition), those claims do not hold for the contracts the paper (and
:mod:`mcsynth.robots.contracts`) writes, and ``mcsynth check`` proves it
with counterexamples:

* **Direction.**  C <= C' asks the refining contract to accept *more*
  environments; "A_S subset A_R" is the opposite inclusion.  Neither
  direction holds anyway: A_R constrains robot r alone (``A_R => A_S``
  fails on the other robots, ``free_p`` and the sensors of a cell occupied
  by another robot), ``target_r`` is an input of C_R but an output of C_S,
  and a plain C_R assumes its sensors show the static map while C_S's show
  the other robots too (the reason plain robots fail validation on the
  crowded Table 1 rows).
* **Circularity.**  The parts assume each other's guarantees: C_R the
  targets C_M assigns, C_M that a robot waits at its target (C_R's
  ``stay`` and C_E's movement); C_E assumes nothing (the paper's C_E
  assumed the robots start with ``stay``, a first command C_R no longer
  guarantees, so that a first leg costs its path).  On trace sets ``A_i -> G_i`` is met by any run that
  breaks A_i, so OCRA's "correct environment" of each part only follows
  from the part itself, and "correct implementation" fails on a run where
  the parts break each other's assumptions.  That is why the paper
  validates the composition by simulating it (step 7).

So the system file states, as ordinary ``check`` lines that pass
(:func:`system_checks`), what does hold and what the flow relies on:

1. ``compatible`` and ``consistent`` of every robot contract: step 2
   synthesizes a verified machine from each C_R, which exists iff C_R is
   consistent (realizable) -- and a C_R with unsatisfiable assumptions
   would be consistent vacuously;
2. ``compatible`` and ``consistent`` of C_E: step 3's world model is
   generated from C_E, which must be realizable;
3. ``compatible`` of C_M and of C_S: the mission's and the whole system's
   assumptions are satisfiable (not vacuous);
4. ``compatible`` and ``consistent`` of the composition ``C_R_1 || ... ||
   C_E || C_M`` (Benveniste et al. 2018, section 5): the parts can be
   composed -- the composite contract has an environment and an
   implementation -- which is what step 4 relies on when it composes the
   machines into one simulator.

Left out, and why (the file says it in comments): the consistency of C_S
(the holistic game is the paper's baseline, Table 1, which the
decomposition exists to avoid: ``mcsynth synth C_S.mcs`` decides it) and of
C_M (the flow never synthesizes C_M: step 6's allocation refines it, and
with a deadline C_M is unrealizable, since its assumptions only promise
that robots reach their targets eventually).  The paper's relations are
kept, by :func:`paper_relations`, as commented ``check`` lines with their
expected verdict FAILS and the reason; the tests check that they do fail
for these reasons, and ``mcsynth check`` on a copy with the comments
removed shows the counterexamples.

:func:`contract_files` returns every file of ``mcsynth scenario
contracts`` as ``{file name: text}`` (:func:`system_text` is the system
file with its header); writing them is the caller's job.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from mcsynth.logic.ast import CMP_OPS, Formula, Op, names
from mcsynth.logic.printer import format_contract, format_module
from mcsynth.logic.spec import CheckDecl, Contract, ContractExpr, ContractOp, ContractRef, Module
from mcsynth.robots.contracts import TravelTimes, all_contracts, contract_name
from mcsynth.robots.scenario import Scenario
from mcsynth.text import comment_line

__all__ = ["system_checks", "system_module", "system_text", "paper_relations", "PaperRelation",
           "contract_files", "EXPORT_FORMATS", "gr1c_text", "GR1C_PAIR_LIMIT"]

#: export formats of :func:`contract_files`: name -> file extension
EXPORT_FORMATS = {"gr1c": ".spc", "slugs": ".structuredslugs"}


#: a comparison of two variables is written for gr1c only up to this many value pairs
GR1C_PAIR_LIMIT = 1 << 12


def _paired(c: Contract) -> tuple[str, str, int] | None:
    """Two integer variables one atom of ``c`` compares, with their value pairs, if too many."""
    dom = {v.name: v.domain for v in c.variables}
    seen: set[int] = set()
    stack: list[Formula] = [cl.formula for _, cl in list(c.assumptions.clauses())
                            + list(c.guarantees.clauses())]
    while stack:
        f = stack.pop()
        if not isinstance(f, Op) or id(f) in seen:
            continue
        seen.add(id(f))
        if f.op in CMP_OPS:
            # x' = x + 1 compares two variables too (x now and x next)
            vs = sorted(n + ("'" if p else "") for n, p in names(f))
            if len(vs) == 2 and not any(dom[v.rstrip("'")].is_bool for v in vs):
                pairs = dom[vs[0].rstrip("'")].size * dom[vs[1].rstrip("'")].size
                if pairs > GR1C_PAIR_LIMIT:
                    return vs[0], vs[1], pairs
            continue
        stack.extend(f.args)
    return None


def gr1c_text(c: Contract) -> str:
    """The gr1c export of ``c``, or a one-comment file saying why there is none.

    gr1c compares variables with constants only, so a comparison of two
    variables is written value by value; C_E and C_S compare the cells of
    two robots (:mod:`mcsynth.robots.environment`), which on a large map
    would take ``ncells`` cases per atom and hundreds of MB.  Up to
    :data:`GR1C_PAIR_LIMIT` value pairs the export is written.
    """
    from mcsynth.formats.gr1c_writer import write_gr1c
    big = _paired(c)
    if big is not None:
        a, b, n = big
        return (f"# {c.name} is not written for gr1c: it compares {a} with {b}, which gr1c "
                f"spells out value by value ({n} pairs); see {c.name}.mcs or "
                f"{c.name}.structuredslugs\n")
    try:
        return write_gr1c(c)
    except (ValueError, KeyError) as e:  # a construct gr1c cannot express
        return f"# not expressible in gr1c: {comment_line(str(e))}\n"


def _ref(name: str) -> ContractRef:
    return ContractRef(name)


@dataclass(frozen=True)
class PaperRelation:
    """A relation the paper claims, the verdict ``mcsynth check`` gives it, and why."""

    check: CheckDecl
    expected: str
    reason: str


def _parts(scenario: Scenario, names: Mapping[str, Contract] | None, robust: bool
           ) -> tuple[list[str], list[str]]:
    s = scenario
    robots = [contract_name("R", r) for r in s.robot_names]
    robust_robots = [contract_name("Rrobust", r) for r in s.robot_names]
    if names is not None:
        # only what the module holds: a flow run may carry the robust robots alone
        robots = [n for n in robots if n in names]
        robust_robots = [n for n in robust_robots if n in names]
    elif not robust:
        robust_robots = []
    return robots, robust_robots


def _composition(group: list[str]) -> ContractOp:
    parts: list[ContractExpr] = [_ref(n) for n in group + [contract_name("E"),
                                                           contract_name("M")]]
    return ContractOp("||", tuple(parts))


def system_checks(scenario: Scenario, names: Mapping[str, Contract] | None = None,
                  *, robust: bool = False) -> tuple[CheckDecl, ...]:
    """The checks of the system file: the relations that hold (module docstring, 1-4).

    With ``names`` (the contracts of the module) only the robot contracts it
    holds are referred to; otherwise ``robust`` adds the robust robots.
    """
    cs, ce, cm = contract_name("S"), contract_name("E"), contract_name("M")
    robots, robust_robots = _parts(scenario, names, robust)
    checks: list[CheckDecl] = []
    for n in robots + robust_robots + [ce]:
        checks.append(CheckDecl("compatible", (_ref(n),)))
        checks.append(CheckDecl("consistent", (_ref(n),)))
    for n in (cm, cs):
        checks.append(CheckDecl("compatible", (_ref(n),)))
    for group in (robots, robust_robots):
        if group:
            comp = _composition(group)
            checks.append(CheckDecl("compatible", (comp,)))
            checks.append(CheckDecl("consistent", (comp,)))
    return tuple(checks)


_WHY_ROBOT = ("A_R constrains robot {r} alone, so it does not imply A_S (the other robots, "
              "free_p, sensors towards occupied cells); target is an input of C_R and an "
              "output of C_S")
_WHY_PART = {
    "E": ("A_E is empty (C_E assumes nothing about the commands), while A_S constrains the "
          "positions, occupancy and sensors, which C_E outputs: A_E does not imply A_S"),
    "M": ("A_M says nothing about occupancy and sensors, which A_S constrains: A_M does not "
          "imply A_S"),
}
_WHY_COMPOSITION = ("the parts assume each other's guarantees (C_R the targets of C_M, C_M "
                    "that robots wait at their targets; C_E assumes nothing): on trace sets a "
                    "run that breaks a part's assumptions frees it from its guarantees, so the "
                    "environments of C_R and C_M do not follow from C_S and the others")


def paper_relations(scenario: Scenario, names: Mapping[str, Contract] | None = None,
                    *, robust: bool = False) -> tuple[PaperRelation, ...]:
    """The relations of the paper's section 4, each expected to FAIL (module docstring)."""
    cs, ce, cm = contract_name("S"), contract_name("E"), contract_name("M")
    robots, robust_robots = _parts(scenario, names, robust)
    out: list[PaperRelation] = []
    for n in robots + robust_robots:
        r = n.split("_", 2)[-1]
        out.append(PaperRelation(CheckDecl("refines", (_ref(cs), _ref(n))), "FAILS",
                                 _WHY_ROBOT.format(r=r)))
    for kind, n in (("E", ce), ("M", cm)):
        out.append(PaperRelation(CheckDecl("refines", (_ref(cs), _ref(n))), "FAILS",
                                 _WHY_PART[kind]))
    for group in (robots, robust_robots):
        if group:
            out.append(PaperRelation(CheckDecl("refines", (_composition(group), _ref(cs))),
                                     "FAILS", _WHY_COMPOSITION))
    return tuple(out)


def system_module(scenario: Scenario, contracts: Mapping[str, Contract] | None = None, *,
                  robust: bool = False, travel_times: TravelTimes | None = None) -> Module:
    """Every contract of the decomposition and :func:`system_checks`, as one module."""
    cons = dict(contracts) if contracts is not None else all_contracts(
        scenario, robust=robust, travel_times=travel_times)
    return Module(tuple(cons.values()), system_checks(scenario, cons, robust=robust),
                  filename="system.mcs")


def _header(scenario: Scenario, what: str) -> str:
    g = scenario.grid
    # the name and the path are data: one line each, so they cannot end the comment
    src = f" from {comment_line(scenario.path)}" if scenario.path else ""
    return (f"# {what} of scenario {comment_line(scenario.name)}{src}\n"
            f"# {g.rows}x{g.cols} grid ({g.ncells} cells, {len(g.obstacles)} obstacles), "
            f"{len(scenario.robots)} robots, {len(scenario.targets)} targets; generated by "
            f"mcsynth (Spellini et al. 2019, section 4)\n")


_SYSTEM_NOTE = """\
#
# The checks at the end are the relations that hold and that the flow relies
# on; each is expected OK:
#   compatible/consistent C_R_*   each robot's machine (step 2) exists
#   compatible/consistent C_E     the world model (step 3) exists
#   compatible C_M, C_S           the mission and system assumptions are satisfiable
#   compatible/consistent of the composition of the parts (step 4 composes them)
# Not checked: consistent C_S (the holistic game, Table 1's baseline; run
# `mcsynth synth C_S.mcs`) and consistent C_M (the flow never synthesizes C_M,
# the allocation refines it; with a deadline it is unrealizable because its
# assumptions only say that robots reach their targets eventually).
#
# The paper's relations (section 4: C_S <= C_R "with A_S subset A_R", C_S <= C_E,
# C_S <= C_M, the composition implements C_S) do not hold on trace sets, where
# refinement is A ⊇ A' and G ⊆ G': they are listed after the checks as comments,
# each with its expected verdict (FAILS) and the reason; remove the leading "# "
# to see mcsynth check's counterexamples.  This is why the paper, and mcsynth's
# flow (step 7), validate the composition by simulating it.
"""


def _module_text(mod: Module, texts: Mapping[str, str] | None) -> str:
    """:func:`format_module` of ``mod``, reusing the contracts' texts already printed."""
    if not texts:
        return format_module(mod)
    parts = [texts[c.name] if c.name in texts else format_contract(c) for c in mod.contracts]
    text = "\n".join(parts)
    if mod.checks:
        text += ("\n" if parts else "") + format_module(Module((), mod.checks))
    return text


def system_text(scenario: Scenario, contracts: Mapping[str, Contract] | None = None, *,
                robust: bool = False, travel_times: TravelTimes | None = None,
                texts: Mapping[str, str] | None = None) -> str:
    """The system file: header, contracts, :func:`system_checks`, the paper's relations.

    ``texts``: ``format_contract`` of contracts by name, when the caller has
    printed them already (a large design prints each contract once).
    """
    cons = dict(contracts) if contracts is not None else all_contracts(
        scenario, robust=robust, travel_times=travel_times)
    mod = system_module(scenario, cons, robust=robust)
    rel = paper_relations(scenario, cons, robust=robust)
    tail = ["", "# the paper's relations (section 4), expected FAILS (see the header):"]
    for p in rel:
        tail.append(f"# expected {p.expected}: {p.reason}")
        # every line commented out, should the printer ever wrap a long check
        tail.extend("# " + ln for ln in format_module(Module((), (p.check,))).strip().split("\n"))
    return (_header(scenario, "system file (contracts and relations)") + _SYSTEM_NOTE
            + _module_text(mod, texts) + "\n".join(tail) + "\n")


def contract_files(scenario: Scenario, *, robust: bool = False,
                   travel_times: TravelTimes | None = None,
                   formats: tuple[str, ...] = ("gr1c", "slugs"),
                   steps_bound: int | None = None, any_cell: bool = False) -> dict[str, str]:
    """``{file name: text}``: ``C_*.mcs``, ``system.mcs`` and the exports of each contract."""
    from mcsynth.formats.slugs import write_structuredslugs
    writers = {"gr1c": gr1c_text, "slugs": write_structuredslugs}
    for f in formats:
        if f not in writers:
            raise ValueError(f'unknown export format "{f}", the formats are: '
                             f'{", ".join(writers)}')
    cons = all_contracts(scenario, robust=robust, travel_times=travel_times,
                         steps_bound=steps_bound, any_cell=any_cell)
    files: dict[str, str] = {}
    texts: dict[str, str] = {}
    for name, c in cons.items():
        texts[name] = format_contract(c)
        files[f"{name}.mcs"] = _header(scenario, f"contract {name}") + texts[name]
        for f in formats:
            files[f"{name}{EXPORT_FORMATS[f]}"] = writers[f](c)
    files["system.mcs"] = system_text(scenario, cons, robust=robust, texts=texts)
    return files
