"""``mcsynth flow SCENARIO -o DIR``: the compositional flow end to end (issue 6).

Steps 1-7 of the paper's Fig. 3 (:mod:`mcsynth.flow.pipeline`), the design
directory (:mod:`mcsynth.flow.report`) and, when the ROS generator is part
of the build, step 8 into ``DIR/ros/src``.  Exit codes: 0 validated, 3
validation fails (or no allocation meets the deadlines), 1 bad input, 4
timeout.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import click

from mcsynth.cli.options import FloatRange, not_stdout
from mcsynth.synthesis.registry import ENGINE_MODULES
from mcsynth.errors import McsynthError, ScenarioError, TimeoutExpired

__all__ = ["COMMANDS", "flow"]

EXIT_NO, EXIT_UNKNOWN = 3, 4


class _Bars:
    """One rich progress bar per flow step, on stderr."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.progress: Any = None
        self.tasks: dict[str, Any] = {}

    def __enter__(self) -> "_Bars":
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
            self.progress = Progress(TextColumn("{task.description:<15}"), BarColumn(),
                                     MofNCompleteColumn(), _rate_column(), TimeElapsedColumn(),
                                     console=Console(stderr=True), transient=False)
            self.progress.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.progress is not None:
            self.progress.__exit__(*exc)

    def __call__(self, step: str, done: int, total: int | None) -> None:
        if self.progress is None:
            return
        if step not in self.tasks:
            self.tasks[step] = self.progress.add_task(step, total=total)
        self.progress.update(self.tasks[step], completed=done, total=total)


def _rate_column() -> Any:
    """Items per second of a bar (initial conditions per second for ``validate``)."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    class Rate(ProgressColumn):
        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            return Text(f"{speed:,.0f}/s" if speed else "", style="progress.data.speed")

    return Rate()


@click.command("flow")
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a design folder"),
              required=True, help="design directory to write")
@click.option("--json", "as_json", is_flag=True, help="print the summary (flow.json) on stdout")
@click.option("--timeout", type=FloatRange(min=0), default=None,
              help="seconds for the whole flow")
@click.option("--allocator", type=click.Choice(["greedy", "smt"]), default="greedy",
              show_default=True, help="Algorithm 1 of the paper, or the exact Z3 allocation")
@click.option("--objective", type=click.Choice(["makespan", "cost"]), default="makespan",
              show_default=True, help="what the Z3 allocation minimizes")
@click.option("--paper", is_flag=True,
              help="the paper's robot contracts (sensors show the static map only; robots "
                   "assume nobody is in their way) instead of the robust ones, which are the "
                   "default: sensors also see other robots, the robots wait or detour")
@click.option("--robust", is_flag=True, hidden=True,
              help="the robust robot contracts (the default; kept for old command lines)")
@click.option("--engine", type=click.Choice(list(ENGINE_MODULES)), default="explicit",
              show_default=True, help="synthesis engine")
@click.option("--max-allocations", type=click.IntRange(1, 1000), default=5, show_default=True,
              help="allocations to validate before giving up")
@click.option("--smt-budget", type=FloatRange(min=0, min_open=True, max=1e6), default=10.0,
              show_default=True,
              help="seconds per Z3 allocation (the best one found so far is used)")
@click.option("--shared/--per-robot", default=True, show_default=True,
              help="one robot synthesis for all robots (a C_R over every start cell and target, "
                   "instantiated and verified per robot), or one per robot")
@click.option("--steps", type=click.Choice(["auto", "keep", "drop"]), default="auto",
              show_default=True,
              help="C_R's step counter: auto drops it on maps over 49 cells")
@click.option("--executor", default="local", show_default=True,
              help="where validation runs: local (a process pool; in-process for small runs), "
                   "inprocess, dask (a LocalCluster started and stopped here) or dask://HOST:PORT")
@click.option("--workers", type=click.IntRange(1, 4096), default=None,
              help="processes of the local pool or of the LocalCluster (default: the cores)")
@click.option("--certify", "certify_with", type=click.Choice(["spin"]), default=None,
              help="re-check each robot machine against its C_R with SPIN (into validation.md)")
@click.option("--no-ros", is_flag=True, help="do not generate the ROS packages")
@click.option("--quiet", "-q", is_flag=True, help="no progress bars")
@click.option("--replay", "with_replay", is_flag=True,
              help="also write DIR/replay.html: the validated run or the counterexample, "
                   "step by step in a browser (as `mcsynth replay DIR`)")
def flow(scenario: Path, out_dir: Path, as_json: bool, timeout: float | None, allocator: str,
         objective: str, paper: bool, robust: bool, engine: str, max_allocations: int, smt_budget: float,
         shared: bool, steps: str, executor: str, workers: int | None,
         certify_with: str | None, no_ros: bool, quiet: bool, with_replay: bool) -> None:
    """Synthesize, compose, allocate and validate SCENARIO; write the design to DIR."""
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.report import generate_ros, prepare_pictures, write_design, write_summary
    from mcsynth.robots.scenario import load_scenario

    try:
        text = scenario.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{scenario}: cannot read scenario: {e}") from None
    from mcsynth.parallel import parse_executor

    try:
        parse_executor(executor, workers)
    except McsynthError as e:
        raise click.BadParameter(str(e), param_hint="--executor") from None
    if paper and robust:
        raise click.UsageError("--paper and --robust exclude each other")
    scen = load_scenario(scenario)
    opts = FlowOptions(allocator=allocator, objective=objective, robust=not paper,  # type: ignore[arg-type]
                       executor=executor, workers=workers, engine=engine, timeout=timeout,
                       max_allocations=max_allocations,
                       smt_budget=smt_budget, shared=shared, steps=steps)  # type: ignore[arg-type]
    from mcsynth.atomic import FolderWrite
    from mcsynth.flow.report import DESIGN_ENTRIES

    # DIR is locked for the whole run and written into a temp sibling that replaces it at
    # the end; the context's close (any exit, a signal's too) removes that temp folder
    folder = click.get_current_context().with_resource(
        FolderWrite(out_dir, owns=DESIGN_ENTRIES.__contains__))
    t0 = time.monotonic()
    prepare_pictures(scen)  # paths.png's drawing process starts (imports, warms up) meanwhile
    try:
        # bars only for a person at a terminal: never mixed into --json or a log
        with _Bars(not quiet and not as_json and sys.stderr.isatty()) as bars:
            result = run_flow(scen, opts, progress=bars)
    except TimeoutExpired as e:
        click.echo(f"mcsynth: {e.one_line()}", err=True)
        if as_json:
            click.echo(json.dumps({"scenario": scen.name, "verdict": "unknown",
                                   "reason": e.one_line()}, indent=1))
        raise click.exceptions.Exit(EXIT_UNKNOWN)
    if certify_with is not None:
        from mcsynth.flow.certify import certify
        left = None if timeout is None else max(timeout - (time.monotonic() - t0), 0.01)
        certify(result, certify_with, timeout=left)
    tmp = folder.begin()
    files = write_design(result, tmp, text, flow_json=False)
    if with_replay and "trace.json" in files:
        from mcsynth.atomic import write_text
        from mcsynth.flow.replay import read_replay_data, replay_html
        write_text(tmp / "replay.html", replay_html(read_replay_data(tmp)))
        files.append("replay.html")
    elif with_replay:
        click.echo("mcsynth: no replay.html: validation did not run, there is no run to replay",
                   err=True)
    extra: dict[str, Any] = {}
    late = False
    if result.verdict == "validated" and not no_ros:
        if timeout is not None and time.monotonic() - t0 > timeout:
            late = True
            extra["ros"] = {"status": "skipped", "reason": "timeout"}
        else:
            extra["ros"] = generate_ros(tmp, result.machines, result)
        if "seconds" in extra["ros"]:
            result.seconds["codegen"] = float(extra["ros"]["seconds"])
    data = write_summary(result, tmp, files, files.cs_where, extra=extra)  # the last file
    folder.commit()
    if late:
        click.echo("mcsynth: timeout before ROS code generation", err=True)
        raise click.exceptions.Exit(EXIT_UNKNOWN)
    if as_json:
        click.echo(json.dumps(data, indent=1))
    else:
        v = result.validation
        click.echo(f"{scen.name}: {result.verdict}"
                   + (f" ({v.initial_conditions} initial condition"
                      f"{'s' if v.initial_conditions != 1 else ''} simulated, {v.executor}, "
                      f"{v.chunks} chunk{'s' if v.chunks != 1 else ''}, {v.rate:,.0f}/s)"
                      if v else ""))
        if len(result.tried) > 1 or (result.tried and not result.tried[-1][1].passed):
            # every allocation tried, and why each failed (Algorithm 1 failed, Z3's passed ...)
            click.echo(f"  allocations tried: {len(result.tried)}")
            for i, (al, val) in enumerate(result.tried, 1):
                desc = "; ".join(f"{r}: {', '.join(q) or '-'}" for r, q in al.robots.items())
                why = "passes" if val.passed else (
                    f"{val.failure.kind}: {val.failure.message}" if val.failure else "fails")
                click.echo(f"    {i}. {al.method} ({desc}): {why}")
        if result.allocation is not None:
            click.echo(f"  allocation ({result.allocation.method}):")
            for r, seq in result.allocation.robots.items():
                click.echo(f"    {r}: {', '.join(seq) or '-'}")
        if v is not None and v.failure is not None:
            click.echo(f"  {v.failure.kind}: {v.failure.message}")
            click.echo(f"  blame: {v.failure.blame.contract} ({v.failure.blame.side}): "
                       f"{v.failure.blame.message}")
        if result.conflict is not None:
            click.echo(f"  {result.conflict.message}")
        for n in result.notes:
            click.echo(f"  note: {n}")
        for r, c in result.certificates.items():
            click.echo(f"  {c['checker']} on {r} ({c['contract']}): {c['status']}: {c['message']}")
        secs = ", ".join(f"{k} {s:.3f}s" for k, s in data["seconds"].items())
        click.echo(f"  {secs}")
        click.echo(f"  design written to {out_dir}/")
    if result.verdict != "validated" or any(c["status"] == "fails"
                                            for c in result.certificates.values()):
        raise click.exceptions.Exit(EXIT_NO)
    if any(c["status"] == "unknown" for c in result.certificates.values()):
        raise click.exceptions.Exit(EXIT_UNKNOWN)


COMMANDS = [flow]
