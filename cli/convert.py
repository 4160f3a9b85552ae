"""``mcsynth convert`` and ``mcsynth show``: spec files between formats, and their summary.

``convert IN OUT`` reads any readable format (native ``.mcs``, gr1c ``.spc``,
slugs ``.structuredslugs`` / ``.slugsin``) and writes any format (those plus
SPIN LTL), each chosen by extension or by ``--from`` / ``--to``; ``OUT`` may be
``-`` for standard output.  ``show FILE`` prints each contract's variables
with domains and sizes, clause counts per GR(1) section and the size of the
state space (``--json`` for the same as data).  Bad input exits 1 with
``file:line:col: message`` and a caret line (see :mod:`mcsynth.cli.main`).
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import click

from mcsynth.formats.load import (
    FORMATS, READABLE, dumps_module, format_of, load_module, parse_module, pick_contract,
    save_module,
)
from mcsynth.errors import Loc, SpecError
from mcsynth.logic.spec import SECTIONS, Contract, Module

__all__ = ["COMMANDS", "convert", "show", "describe"]


def describe(c: Contract) -> dict[str, Any]:
    """The summary ``show`` prints (the printer's when it is there)."""
    try:
        from mcsynth.logic.printer import describe_spec
        return describe_spec(c)
    except ImportError:  # pragma: no cover - the printer ships with mcsynth
        pass
    spec = c.to_spec()
    return {
        "name": spec.name,
        "variables": [{"name": v.name, "owner": "input" if v.owner == "env" else "output",
                       "domain": str(v.domain), "kind": v.domain.kind, "size": v.domain.size}
                      for v in spec.variables],
        "inputs": len(spec.inputs), "outputs": len(spec.outputs),
        "clauses": {s: len(spec.section(s)) for s in SECTIONS},
        "clause_count": spec.clause_count(),
        "states": math.prod(v.domain.size for v in spec.variables),
        "log2_states": sum(math.log2(v.domain.size) for v in spec.variables),
        "input_states": math.prod(v.domain.size for v in spec.inputs),
        "output_states": math.prod(v.domain.size for v in spec.outputs),
    }


def _load(path: str, fmt: str | None) -> Module:
    """The module in ``path`` (``-``: standard input, native unless ``--from``); a file
    without a contract is an error, not an empty result."""
    if path == "-":
        module = parse_module(sys.stdin.read(), fmt or "native", "<stdin>")
    else:
        try:
            module = load_module(path, fmt)
        except SpecError as e:
            if e.message.startswith("cannot tell the format"):
                raise SpecError(e.message + " (or name the format with --from)", e.loc) from None
            raise
    if not module.contracts:
        raise SpecError("no contract in this file (a spec declares contract NAME { ... })",
                        Loc(path, 1, 1))
    return module


@click.command("convert")
@click.argument("infile", metavar="IN")
@click.argument("outfile", metavar="OUT")
@click.option("--to", "to", type=click.Choice(FORMATS), default=None,
              help="Output format (default: from OUT's extension).")
@click.option("--from", "from_", type=click.Choice(READABLE), default=None,
              help="Input format (default: from IN's extension).")
@click.option("--contract", default=None, help="Contract to write when IN holds several.")
@click.option("--json", "as_json", is_flag=True, help="Report what was written as JSON.")
def convert(infile: str, outfile: str, to: str | None, from_: str | None,
            contract: str | None, as_json: bool) -> None:
    """Convert a spec between native, gr1c, slugs, slugsin and SPIN formats.

    A strategy (gr1c automaton ``.json``) converts to DOT (``OUT.dot``).
    """
    if infile.lower().endswith(".json"):
        _convert_strategy(infile, outfile, as_json)
        return
    module = _load(infile, from_)
    src_fmt = format_of(infile, from_) if infile != "-" else from_ or "native"
    if outfile == "-":
        if to is None:
            raise click.UsageError("writing to standard output needs --to FORMAT")
        text = dumps_module(module, to, contract)
        click.echo(text, nl=not text.endswith("\n"))
        return
    fmt = save_module(module, outfile, to, contract)
    written = ([c.name for c in module.contracts] if fmt == "native" and contract is None
               else [pick_contract(module, contract).name])
    if as_json:
        click.echo(json.dumps({"input": infile, "input_format": src_fmt, "output": outfile,
                               "output_format": fmt, "contracts": written}, indent=1))
    else:
        click.echo(f"wrote {outfile} ({fmt}): " + ", ".join(written))


def _convert_strategy(infile: str, outfile: str, as_json: bool) -> None:
    from pathlib import Path

    from mcsynth.formats.dot import mealy_to_dot, write_dot
    from mcsynth.formats.strategy_json import read_strategy, write_strategy
    m = read_strategy(infile)
    name = Path(infile).stem
    if outfile == "-":
        click.echo(mealy_to_dot(m, name), nl=False)
        return
    ext = Path(outfile).suffix.lower()
    if ext == ".dot":
        write_dot(m, outfile, name)
    elif ext == ".json":
        write_strategy(m, outfile)
    else:
        raise SpecError(f'a strategy converts to .dot or .json, not "{ext or outfile}"')
    fmt = ext[1:]
    if as_json:
        click.echo(json.dumps({"input": infile, "input_format": "strategy", "output": outfile,
                               "output_format": fmt, "nodes": m.n_nodes}, indent=1))
    else:
        click.echo(f"wrote {outfile} ({fmt}): strategy with {m.n_nodes} nodes")


@click.command("show")
@click.argument("file", metavar="FILE|-")
@click.option("--from", "from_", type=click.Choice(READABLE), default=None,
              help="Input format (default: from the extension).")
@click.option("--contract", default=None, help="Show only this contract.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def show(file: str, from_: str | None, contract: str | None, as_json: bool) -> None:
    """Summarize a spec: variables, domain sizes, clause counts, state space.

    FILE ``-`` reads the spec from standard input (native unless --from).
    """
    module = _load(file, from_)
    contracts = [pick_contract(module, contract)] if contract else list(module.contracts)
    infos = [describe(c) for c in contracts]
    if as_json:
        click.echo(json.dumps({"file": file, "format": format_of(file, from_) if file != "-" else from_ or "native",
                               "contracts": infos, "checks": len(module.checks)}, indent=1))
        return
    for k, info in enumerate(infos):
        if k:
            click.echo("")
        click.echo(_render(info))
    if module.checks and not contract:
        click.echo(f"\n{len(module.checks)} check statement(s)")


def _render(info: dict[str, Any]) -> str:
    vs = info["variables"]
    lines = [f"contract {info['name']}: {info['inputs']} input(s), {info['outputs']} output(s)"]
    w = max((len(v["name"]) for v in vs), default=0)
    dw = max((len(str(v["domain"])) for v in vs), default=0)
    for v in vs:
        lines.append(f"  {v['owner']:<6} {v['name']:<{w}} : {str(v['domain']):<{dw}}"
                     f"  ({v['size']} values)")
    cl = info["clauses"]
    for side in ("env", "sys"):
        label = "assume   " if side == "env" else "guarantee"
        lines.append(f"  {label} init {cl[side + '_init']}, always {cl[side + '_safety']}, "
                     f"infinitely often {cl[side + '_justice']}")
    states = info["states"]
    size = f"{states}" if states < 10 ** 12 else f"2^{info['log2_states']:.1f}"
    lines.append(f"  state space: {size} states ({info['input_states']} input x "
                 f"{info['output_states']} output valuations), {info['clause_count']} clauses")
    return "\n".join(lines)


COMMANDS = [convert, show]
