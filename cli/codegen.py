"""``mcsynth codegen ros DESIGN_DIR -o WS/src``: ROS 1 catkin packages (issue 7, step 8).

Reads a design directory written by ``mcsynth flow`` and writes the
``mcsynth_msgs`` and ``mcsynth_control`` packages (:mod:`mcsynth.codegen.ros`)
into a catkin workspace's ``src`` directory.  Exit codes: 0 written, 1 bad
input, 3 the design did not pass validation (refused unless ``--force``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import click

from mcsynth.cli.options import not_stdout
from mcsynth.errors import McsynthError

__all__ = ["COMMANDS", "codegen"]


@click.group("codegen")
def codegen() -> None:
    """Generate code from a validated design."""


def _initial(values: tuple[str, ...]) -> dict[str, int]:
    out: dict[str, int] = {}
    for v in values:
        robot, sep, cell = v.partition("=")
        if not sep or not robot or not cell.strip().isdigit():
            raise click.BadParameter(f"{v!r} is not ROBOT=CELL", param_hint="--initial")
        out[robot.strip()] = int(cell)
    return out


@codegen.command("ros")
@click.argument("design_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder of packages"),
              required=True, help="the catkin workspace's src directory to write into")
@click.option("--lang", "language", type=click.Choice(["cpp", "python"]), default="cpp",
              show_default=True, help="language of the robot controller nodes")
@click.option("--turtlebot", is_flag=True,
              help="add Turtlebot3 adapters, a unicycle simulator and turtlebot.launch")
@click.option("--initial", multiple=True, metavar="ROBOT=CELL",
              help="start ROBOT in CELL (one of its admissible cells; default: the first)")
@click.option("--force", is_flag=True,
              help="generate even when the design did not pass validation (the README says so)")
@click.option("--json", "as_json", is_flag=True, help="print a summary as JSON")
def ros(design_dir: Path, out_dir: Path, language: str, turtlebot: bool,
        initial: tuple[str, ...], force: bool, as_json: bool) -> None:
    """Write catkin packages for DESIGN_DIR (from `mcsynth flow`) into WS/src.

    A design whose validation failed (flow.json's verdict is not "validated")
    is refused with exit 3, and one without flow.json with exit 1, unless
    --force; forced packages say in their README that they are not validated.
    """
    from mcsynth.codegen.design import design_verdict, load_design
    from mcsynth.codegen.ros import generate_files, write_tree

    t0 = time.perf_counter()
    design = load_design(design_dir, initial=_initial(initial))
    verdict = design_verdict(design_dir)
    if verdict != "validated":
        why = (f"its verdict is {verdict!r}" if verdict is not None
               else "it has no readable flow.json, so its validation is unknown")
        if not force:
            click.echo(f"mcsynth: {design_dir}: refusing to generate code for a design that did "
                       f"not pass validation ({why}); --force generates it anyway", err=True)
            sys.exit(3 if verdict is not None else 1)
        click.echo(f"mcsynth: warning: {design_dir} did not pass validation ({why}); "
                   "generating it as --force asks", err=True)
        design = replace(design, unvalidated=f"verdict: {verdict}" if verdict is not None
                         else "no flow.json: validation unknown")
    files = generate_files(design, language="python" if language == "python" else "cpp",
                           turtlebot=turtlebot)
    try:
        write_tree(files, out_dir)
    except OSError as e:
        where = f" ({e.filename})" if e.filename and str(e.filename) != str(out_dir) else ""
        raise McsynthError(f"cannot write {out_dir}: {e.strerror or e}{where}") from None
    seconds = time.perf_counter() - t0
    launches = ["system.launch"] + (["turtlebot.launch"] if turtlebot else [])
    if as_json:
        click.echo(json.dumps({"files": len(files), "out": str(out_dir), "seconds": seconds,
                               "robots": len(design.robots), "launch": launches}, indent=1))
        return
    click.echo(f"wrote {len(files)} files for {len(design.robots)} robots into {out_dir} "
               f"({seconds:.3f} s)")
    ws = out_dir.resolve().parent
    click.echo(f"build: cd {ws} && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3")
    click.echo(f"run:   source {ws}/devel/setup.bash && roslaunch mcsynth_control {launches[-1]}")


COMMANDS = [codegen]
