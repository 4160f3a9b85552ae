"""``mcsynth check FILE``: run the ``check`` statements of a system file.

Prints one line per proof obligation (``OK`` / ``FAILS`` / ``UNKNOWN`` and
its title), then, for each failure, the explanation of
:func:`mcsynth.explain.trace.explain`: the lasso as a step-aligned table,
the failing clause with file:line, its kind and the side and sub-contract
to blame.  ``--json`` prints the same as one JSON document.  A file without
checks has the consistency (realizability) of each contract checked.
Consistency is decided on an exactly equivalent smaller game: a contract
without system goals first by a controlled-invariant proof (SAT,
:mod:`mcsynth.checking.invariant`), then by the explicit engine and the BDD
engine within a budget (:mod:`mcsynth.checking.consistency`); UNKNOWN means
the budget ran out.

Exit codes (DESIGN.md): 0 every obligation OK, 3 some FAILS, 4 none fails
but some UNKNOWN, 1 bad input.
"""

from __future__ import annotations

import gc
import json
from dataclasses import replace

import click

from mcsynth.cli.options import FloatRange

from mcsynth.synthesis.registry import ENGINE_MODULES
from mcsynth.checking.obligations import Options, run_checks
from mcsynth.explain.trace import explain, obligation_json
from mcsynth.errors import SpecError
from mcsynth.logic.parser import parse_file
from mcsynth.logic.spec import CheckDecl, ContractRef, Module

__all__ = ["COMMANDS", "check"]


@click.command("check")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the obligations as JSON.")
@click.option("--engine", type=click.Choice(list(ENGINE_MODULES)), default=None,
              help="Synthesis engine for consistency and well-separation (default: explicit).")
@click.option("--method", type=click.Choice(["auto", "explicit", "bmc", "both"]), default="auto",
              show_default=True, help="Model checker for the trace-set questions.")
@click.option("--timeout", type=FloatRange(min=0), default=None,
              help="Seconds for the whole command (exit 4 past them) and at most per "
                   "query; for consistency, the budget of each contract (default 60 s, "
                   "shared by the engines tried).")
def check(file: str, as_json: bool, engine: str | None, method: str,
          timeout: float | None) -> None:
    """Check the contracts and relations declared in FILE (a native .mcs system file).

    A spec in another readable format (a Spectra ``.spectra`` file, gr1c,
    slugs) has the consistency, well-separation and vacuity of its contract
    checked.
    """
    module = _load(file)
    # the parsed module lives to the end: keep the collector off its objects
    gc.freeze()
    obs = run_checks(module, Options(method=method, engine=engine,  # type: ignore[arg-type]
                                     timeout=timeout))
    verdicts = {o.verdict for o in obs}
    code = 3 if "FAILS" in verdicts else 4 if "UNKNOWN" in verdicts else 0
    if as_json:
        click.echo(json.dumps({
            "file": file,
            "verdict": "FAILS" if code == 3 else "UNKNOWN" if code == 4 else "OK",
            "obligations": [obligation_json(o) for o in obs],
        }, indent=1, default=str))
    else:
        width = max(len(o.verdict) for o in obs)
        for o in obs:
            extra = f"  ({o.message})" if o.verdict == "UNKNOWN" and o.message else ""
            click.echo(f"{o.verdict.ljust(width)}  {o.title}{extra}")
        for o in obs:
            if o.verdict == "FAILS":
                click.echo("")
                click.echo(explain(o))
    click.get_current_context().exit(code)


def _load(file: str) -> Module:
    from mcsynth.formats.load import format_of, load_module
    try:
        fmt = format_of(file)
    except SpecError:
        fmt = "native"  # a system file of any name is native
    if fmt != "native":
        m = load_module(file)
        checks = tuple(CheckDecl(kind, (ContractRef(c.name, c.loc),), c.loc)
                       for c in m.contracts
                       for kind in ("consistent", "well_separated", "vacuity"))
        return replace(m, checks=checks)
    return parse_file(file)


COMMANDS = [check]
