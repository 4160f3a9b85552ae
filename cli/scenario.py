"""``mcsynth scenario``: look at a multi-robot scenario and generate its contracts.

``scenario show FILE`` draws the map with robots and targets in the
terminal (``--png OUT.png`` also as a picture, ``--json`` as data).
``scenario contracts FILE -o DIR`` writes the paper's contracts (section 4
of Spellini et al. 2019) in the native language (``C_S.mcs``,
``C_R_<robot>.mcs``, ``C_E.mcs``, ``C_M.mcs``), the system file
``system.mcs`` with the relations to check, and for every contract its gr1c
(``.spc``) and slugs (``.structuredslugs``) export.  DIR is written whole
(:class:`mcsynth.atomic.FolderWrite`): into a temp sibling renamed over it,
or, when DIR holds other files too, entry by entry with the stale contract
files of an earlier run removed.  Bad scenarios exit 1 with ``file:line:col``
pointing into the map (see :mod:`mcsynth.cli.main`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from mcsynth.atomic import FolderWrite, write_text
from mcsynth.errors import Loc, McsynthError, read_source
from mcsynth.formats._common import atomic_write
from mcsynth.robots.render import render_png, render_text, scenario_data
from mcsynth.robots.scenario import load_scenario
from mcsynth.robots.system import EXPORT_FORMATS, contract_files

__all__ = ["COMMANDS", "scenario"]


def _travel_times(path: str) -> list[tuple[str, int, int, int]]:
    """(robot, from_cell, to_cell, steps) rows of a travel-time JSON file of the flow."""
    text = read_source(path, "travel-time file", McsynthError)
    try:
        rows: Any = json.loads(text)
    except json.JSONDecodeError as e:
        lines = text.splitlines()
        raise McsynthError(f"malformed travel-time JSON: {e.msg}",
                           Loc(path, e.lineno, e.colno,
                               lines[e.lineno - 1] if 0 < e.lineno <= len(lines) else None)
                           ) from None
    if isinstance(rows, dict):
        rows = rows.get("legs", rows.get("travel_times"))
    if not isinstance(rows, list):
        raise McsynthError(f"{path}: expected a list of legs "
                           f'{{"robot", "from_cell", "to_cell", "steps"}}')
    out = []
    for i, row in enumerate(rows):
        try:
            if row.get("steps") is None:
                continue  # an unreachable leg
            out.append((str(row["robot"]), int(row["from_cell"]), int(row["to_cell"]),
                        int(row["steps"])))
        except (AttributeError, KeyError, TypeError, ValueError):
            raise McsynthError(f"{path}: leg {i + 1} needs robot, from_cell, to_cell and "
                               f"steps, got {row!r}") from None
    return out


@click.group("scenario")
def scenario() -> None:
    """Multi-robot scenarios (TOML): draw them, generate their contracts."""


@scenario.command("show")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--png", "png", type=click.Path(dir_okay=False), default=None,
              help="Also draw the map into this PNG file.")
@click.option("--json", "as_json", is_flag=True, help="Print the scenario as JSON data.")
@click.option("--numbers", is_flag=True, help="Show the cell numbers of free cells.")
def show(file: str, png: str | None, as_json: bool, numbers: bool) -> None:
    """Draw the map of FILE with its robots and targets."""
    s = load_scenario(file)
    if png:
        atomic_write(png, render_png(s))
    if as_json:
        data = scenario_data(s)
        if png:
            data["png"] = png
        click.echo(json.dumps(data, indent=2))
    else:
        click.echo(render_text(s, numbers=numbers), nl=False)
        if png:
            click.echo(f"wrote {png}")


def _contract_file(name: str) -> bool:
    """A file name ``scenario contracts`` writes (for some scenario and options)."""
    return name == "system.mcs" or (
        name.startswith("C_") and name.endswith((".mcs", *EXPORT_FORMATS.values())))


@scenario.command("contracts")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Directory for the contract files (created if missing).")
@click.option("--robust", is_flag=True,
              help="Also write the robust robot contracts C_Rrobust_<robot>.")
@click.option("--travel-times", "travel", type=click.Path(dir_okay=False), default=None,
              help="JSON legs (robot, from_cell, to_cell, steps) of the flow for C_M.")
@click.option("--export", "exports", multiple=True, type=click.Choice(["gr1c", "slugs"]),
              help="Export formats (default: gr1c and slugs); repeat the option.")
@click.option("--no-export", is_flag=True, help="Write the native files only.")
@click.option("--steps-bound", type=click.IntRange(min=0), default=None,
              help="Saturation bound of the robots' steps counters (0: no counter; "
                   "default: the longest shortest path between cells a robot is sent between).")
@click.option("--any-cell", is_flag=True,
              help="Robot contracts accept any free cell as target (mission-independent).")
@click.option("--json", "as_json", is_flag=True, help="List the written files as JSON.")
def contracts(file: str, outdir: str, robust: bool, travel: str | None,
              exports: tuple[str, ...], no_export: bool, steps_bound: int | None,
              any_cell: bool, as_json: bool) -> None:
    """Write the contracts C_S, C_R_*, C_E, C_M of FILE and the system file into DIR."""
    s = load_scenario(file)
    tt = _travel_times(travel) if travel else None
    formats: tuple[str, ...] = () if no_export else (exports or ("gr1c", "slugs"))
    try:
        files = contract_files(s, robust=robust, travel_times=tt, formats=formats,
                               steps_bound=steps_bound, any_cell=any_cell)
    except ValueError as e:
        raise McsynthError(str(e)) from None
    out = Path(outdir)
    # DIR whole: built in a temp sibling; stale contract files of an earlier run go, other files stay
    with FolderWrite(out, owns=lambda e: e in files or _contract_file(e), foreign="keep") as fw:
        tmp = fw.begin()
        for name, text in files.items():
            write_text(tmp / name, text, parents=False)
        fw.commit()
    if as_json:
        click.echo(json.dumps({"scenario": s.name, "directory": str(out),
                               "files": sorted(files)}, indent=2))
    else:
        click.echo(f"wrote {len(files)} files to {out}: " + ", ".join(sorted(files)))


COMMANDS = [scenario]
