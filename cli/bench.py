"""``mcsynth bench``: benchmarks that write results/ (Markdown, CSV, PNG).

Subcommands: ``paper`` (the paper's Tables 1-3, holistic against
decomposed, the generated code on a real ROS master), ``scaling`` (beyond
the paper: the largest instance each engine solves, the decomposed flow on
the same instances), ``engines`` (our engines against peer tools),
``parse`` (parser throughput), ``certify`` (strategies re-verified by
SPIN), ``smoke`` (the smallest rows, quickly; what
the tests run).  Every file records commit, machine, versions, date and
the seed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Callable

import click

from mcsynth.cli.options import FloatRange, not_stdout

__all__ = ["COMMANDS", "bench"]


class _Bar:
    """A rich progress bar on a terminal's stderr, silent otherwise."""

    def __init__(self, label: str, quiet: bool) -> None:
        self.label = label
        self.enabled = not quiet and sys.stderr.isatty()
        self.progress: Any = None
        self.task: Any = None

    def __enter__(self) -> Callable[[int, int, str], None]:
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
            self.progress = Progress(TextColumn("{task.description:<28}"), BarColumn(),
                                     MofNCompleteColumn(), console=Console(stderr=True))
            self.progress.__enter__()
            self.task = self.progress.add_task(self.label, total=None)

        def update(done: int, total: int, what: str) -> None:
            if self.progress is not None:
                self.progress.update(self.task, completed=done, total=total,
                                     description=f"{self.label}: {what}"[:28])
        return update

    def __exit__(self, *exc: Any) -> None:
        if self.progress is not None:
            self.progress.__exit__(*exc)


def _rows(text: str | None) -> tuple[tuple[int, int, int], ...]:
    from mcsynth.bench.paper import TABLE1_ROWS
    if not text:
        return TABLE1_ROWS
    out = []
    for part in text.split(","):
        try:
            c, r, t = (int(x) for x in part.strip().split("_"))
        except ValueError:
            raise click.BadParameter(f'"{part}" is not CELLS_ROBOTS_TARGETS, e.g. 16_2_2') from None
        if (c, r, t) not in TABLE1_ROWS:
            raise click.BadParameter(f'"{part}" is not a row of Table 1')
        out.append((c, r, t))
    return tuple(out)


# a time budget: positive seconds
_SECONDS = FloatRange(min=0, min_open=True)
# numpy's generators take non-negative seeds (SeedSequence)
_SEED = click.IntRange(min=0, max=2**63 - 1)


def _engines(text: str) -> tuple[str, ...]:
    """Engine names of ``--engines``, checked before hours of benchmarking start."""
    from mcsynth.synthesis.registry import ENGINE_MODULES, available_engines
    names = tuple(e.strip() for e in text.split(",") if e.strip())
    have = available_engines()
    for e in names:
        if e not in ENGINE_MODULES or e not in have:
            raise click.BadParameter(f'unknown engine "{e}"; the available engines are: '
                                     + ", ".join(have), param_hint="--engines")
    if not names:
        raise click.BadParameter("name at least one engine", param_hint="--engines")
    return names


def _peers(text: str) -> tuple[str, ...]:
    from mcsynth.bench.peers import PEERS
    from mcsynth.bench.peers_native import NATIVE_PEERS
    known = (*PEERS, *NATIVE_PEERS)
    names = tuple(p.strip() for p in text.split(",") if p.strip())
    for p in names:
        if p not in known:
            raise click.BadParameter(f'unknown peer "{p}"; the peers are: ' + ", ".join(known),
                                     param_hint="--peers")
    return names


def _out_dir(out: Path) -> Path:
    """``out``, created and known to be writable before the benchmark runs (not after)."""
    import tempfile

    from mcsynth.errors import McsynthError
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        raise McsynthError(f"cannot write results into {out}: {e.strerror or e}") from None
    return out


@click.group()
def bench() -> None:
    """Benchmarks; results go to results/ (or -o DIR)."""


@bench.command("paper")
@click.option("--rows", help="comma-separated rows CELLS_ROBOTS_TARGETS (default: all 13)")
@click.option("--engines", default="explicit", show_default=True,
              help="engines for holistic C_S synthesis, comma-separated")
@click.option("--timeout", type=_SECONDS, default=600.0, show_default=True,
              help="seconds per holistic synthesis run")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--seed", type=_SEED, default=0, show_default=True)
@click.option("--no-plots", is_flag=True)
@click.option("--executor", default="local", show_default=True,
              help="where the flow validates: local, inprocess, dask or dask://HOST:PORT")
@click.option("--all-holistic", is_flag=True,
              help="run every row holistically, also those at least as large as a row the "
                   "engine did not solve")
@click.option("--no-ros", is_flag=True,
              help="Table 3 from the flow's simulation only, no ROS missions")
@click.option("--ros-timeout", type=_SECONDS, default=120.0, show_default=True,
              help="seconds per ROS mission (roslaunch)")
@click.option("--no-turtlebot", is_flag=True,
              help="Table 3 without the Turtlebot3 deployment (lock-step missions only)")
@click.option("--json", "as_json", is_flag=True, help="print the rows as JSON")
@click.option("--quiet", "-q", is_flag=True)
def paper_cmd(rows: str | None, engines: str, timeout: float, out: Path, seed: int,
              no_plots: bool, executor: str, all_holistic: bool, no_ros: bool,
              ros_timeout: float, no_turtlebot: bool, as_json: bool, quiet: bool) -> None:
    """The paper's Tables 1-3: holistic C_S against the decomposed flow; ROS missions."""
    from mcsynth.bench.paper import PaperOptions, bench_paper
    opts = PaperOptions(rows=_rows(rows), engines=_engines(engines),
                        holistic_timeout=timeout, out=_out_dir(out), seed=seed,
                        plots=not no_plots, executor=executor, ros=not no_ros,
                        ros_timeout=ros_timeout, skip_covered=not all_holistic,
                        turtlebot=not no_turtlebot)
    with _Bar("paper", quiet or as_json) as update:
        res = bench_paper(opts, progress=update)
    if as_json:
        click.echo(json.dumps(res, default=str, indent=1))
    else:
        click.echo(f"wrote {out / 'table1.md'}, {out / 'table2.md'} and {out / 'table3.md'}"
                   + ("" if res["ros"] == "ran" else f" ({res['ros']})"))


def _ladder(families: tuple[str, ...]) -> Any:
    from mcsynth.bench.scaling import LADDER
    if not families:
        return LADDER
    known = list(dict.fromkeys(i.family for i in LADDER))
    for f in families:
        if f not in known:
            raise click.BadParameter(f'unknown ladder "{f}"; the ladders are: ' + ", ".join(known),
                                     param_hint="--ladder")
    return tuple(i for i in LADDER if i.family in families)


@bench.command("scaling")
@click.option("--engines", default="explicit,sat,smt,bdd", show_default=True,
              help="engines for holistic C_S synthesis, comma-separated")
@click.option("--timeout", type=_SECONDS, default=60.0, show_default=True,
              help="seconds per holistic synthesis run")
@click.option("--flow-timeout", type=_SECONDS, default=120.0, show_default=True,
              help="seconds per decomposed flow run")
@click.option("--ladder", "families", multiple=True,
              help='only these ladders (e.g. "grid", "robots 10x10"); repeatable')
@click.option("--no-decomposed", is_flag=True, help="holistic runs only")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--seed", type=_SEED, default=0, show_default=True,
              help="generates the instances (obstacles, starts, targets)")
@click.option("--no-plots", is_flag=True)
@click.option("--json", "as_json", is_flag=True)
@click.option("--quiet", "-q", is_flag=True)
def scaling_cmd(engines: str, timeout: float, flow_timeout: float, families: tuple[str, ...],
                no_decomposed: bool, out: Path, seed: int, no_plots: bool, as_json: bool,
                quiet: bool) -> None:
    """Beyond the paper: grow each instance until each engine times out; the flow beside."""
    from mcsynth.bench.scaling import ScalingOptions, bench_scaling
    opts = ScalingOptions(ladder=_ladder(families), engines=_engines(engines), timeout=timeout,
                          flow_timeout=flow_timeout, out=_out_dir(out), seed=seed,
                          plots=not no_plots, decomposed=not no_decomposed)
    with _Bar("scaling", quiet or as_json) as update:
        res = bench_scaling(opts, progress=update)
    if as_json:
        click.echo(json.dumps(res, default=str, indent=1))
    else:
        click.echo(f"wrote {out / 'scaling.md'}")
        for eng, best in res["largest"].items():
            click.echo(f"largest holistic instance ({eng}): {best or 'none'}")
    if res["disagreements"]:
        for d in res["disagreements"]:
            click.echo(f"mcsynth: VERDICTS DISAGREE: {d}", err=True)
        sys.exit(3)


@bench.command("engines")
@click.option("--engines", default="explicit", show_default=True)
@click.option("--peers", default="omega,gr1py", show_default=True,
              help="omega, gr1py (own venvs); gr1c, slugs (binaries, whole processes)")
@click.option("--peer-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="folder holding the gr1c and slugs binaries (else $MCSYNTH_PEER_DIR, PATH)")
@click.option("--corpus-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
              default=None, help="the peers' corpus (default: shared/corpus beside the checkout)")
@click.option("--family", "families", multiple=True,
              help="only these families (robot C_R, holistic C_S, arbiter, lift, gridworld, spectra)")
@click.option("--timeout", type=_SECONDS, default=120.0, show_default=True)
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True,
              help="runs of a cell under 2 s, each its own process; the fastest counts")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--json", "as_json", is_flag=True)
@click.option("--quiet", "-q", is_flag=True)
def engines_cmd(engines: str, peers: str, peer_dir: Path | None, corpus_dir: Path | None,
                families: tuple[str, ...],
                timeout: float, repeat: int, out: Path, as_json: bool, quiet: bool) -> None:
    """Our engines against omega, gr1py, gr1c and slugs on the same specs; exit 3 if verdicts disagree."""
    from mcsynth.bench.peers_bench import EnginesOptions, bench_engines
    opts = EnginesOptions(engines=_engines(engines), peers=_peers(peers), timeout=timeout,
                          out=_out_dir(out), only=families, repeat=repeat, peer_dir=peer_dir,
                          **({"corpus": corpus_dir} if corpus_dir else {}))
    with _Bar("engines", quiet or as_json) as update:
        res = bench_engines(opts, progress=update)
    if as_json:
        click.echo(json.dumps(res, default=str, indent=1))
    else:
        click.echo(f"wrote {out / 'engines_vs_peers.md'}")
        for n in res["notes"]:
            if "not found" in n:
                click.echo(f"mcsynth: note: {n}", err=True)
    if res["disagreements"]:
        for d in res["disagreements"]:
            click.echo(f"mcsynth: VERDICTS DISAGREE: {d}", err=True)
        sys.exit(3)


@bench.command("exports")
@click.option("--peer-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="folder holding the gr1c and slugs binaries (else $MCSYNTH_PEER_DIR, PATH)")
@click.option("--corpus-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
              default=None, help="the peers' corpus (default: shared/corpus beside the checkout)")
@click.option("--corpus", "corpora", multiple=True,
              help="only these corpora (gr1c, slugs, slugs-generated, encodings, spectra)")
@click.option("--timeout", type=_SECONDS, default=30.0, show_default=True,
              help="per mcsynth run and per peer run")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"), default=Path("results"), show_default=True)
@click.option("--json", "as_json", is_flag=True)
@click.option("--quiet", "-q", is_flag=True)
def exports_cmd(peer_dir: Path | None, corpus_dir: Path | None, corpora: tuple[str, ...],
                timeout: float, out: Path, as_json: bool, quiet: bool) -> None:
    """gr1c and slugs decide mcsynth's exports of every corpus spec; exit 3 if a verdict differs."""
    from mcsynth.bench.exports_bench import ExportsOptions, bench_exports
    opts = ExportsOptions(timeout=timeout, out=_out_dir(out), peer_dir=peer_dir, only=corpora,
                          **({"corpus": corpus_dir} if corpus_dir else {}))
    with _Bar("exports", quiet or as_json) as update:
        res = bench_exports(opts, progress=update)
    if as_json:
        click.echo(json.dumps(res, default=str, indent=1))
    else:
        click.echo(f"wrote {out / 'exports_vs_peers.md'}")
    for p in res["missing"]:
        click.echo(f"mcsynth: note: {p} not found in --peer-dir, $MCSYNTH_PEER_DIR or on PATH",
                   err=True)
    if res["disagreements"]:
        for d in res["disagreements"]:
            click.echo(f"mcsynth: VERDICTS DISAGREE: {d}", err=True)
        sys.exit(3)


@bench.command("parse")
@click.option("--clauses", type=click.IntRange(min=1), default=10_000, show_default=True)
@click.option("--json", "as_json", is_flag=True)
def parse_cmd(clauses: int, as_json: bool) -> None:
    """Parser throughput on a generated spec of N clauses."""
    from mcsynth.bench.parse import bench_parse
    res = bench_parse(clauses)
    click.echo(json.dumps(res, default=str, indent=1) if as_json else
               "\n".join(f"{k}: {v}" for k, v in res.items()))


@bench.command("smoke")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results") / "smoke", show_default=True, callback=not_stdout("a folder"),
              help="folder of the tables (a folder of its own: the full benchmarks' tables "
                   "in results/ stay as they are)")
@click.option("--timeout", type=_SECONDS, default=60.0, show_default=True,
              help="seconds per holistic synthesis and per flow")
@click.option("--ros", is_flag=True, help="run Table 3's ROS missions too (slow: catkin builds)")
@click.option("--seed", type=_SEED, default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="print the results as JSON (seconds)")
def smoke_cmd(out: Path, timeout: float, ros: bool, seed: int, as_json: bool) -> None:
    """The two smallest rows of Table 1 and a tiny scaling sweep, quickly (what the tests run).

    Times are wall-clock seconds.
    """
    from mcsynth.bench.paper import PaperOptions, bench_paper
    from mcsynth.bench.scaling import SMOKE_LADDER, ScalingOptions, bench_scaling
    res = bench_paper(PaperOptions(rows=((9, 2, 2), (16, 1, 2)), holistic_timeout=timeout,
                                   out=_out_dir(out), plots=True, ros=ros, seed=seed))
    sc = bench_scaling(ScalingOptions(ladder=SMOKE_LADDER, engines=("explicit",),
                                      timeout=timeout, flow_timeout=timeout, out=out, seed=seed))
    if as_json:
        click.echo(json.dumps({"out": str(out), "unit": "seconds", "table1": res["rows"],
                               "table3": res["table3"], "scaling_largest": sc["largest"]},
                              default=str, indent=1))
        return
    for r in res["rows"]:
        hol = r.get("hol_explicit_total")
        hol_text = f"{hol:.3f} s" if isinstance(hol, (int, float)) else str(hol)
        click.echo(f"{r['cells']}/{r['robots']}/{r['targets']}: decomposed {r['dec_total']:.3f} s "
                   f"({r['dec_verdict']}), holistic explicit: {hol_text}")
    for r3 in res["table3"]:
        click.echo(f"table 3 {r3['cells']}/{r3['robots']}/{r3['targets']}: {r3.get('status')}, "
                   f"{r3.get('steps', r3.get('sim_steps'))} steps")
    for eng, best in sc["largest"].items():
        click.echo(f"scaling: largest holistic instance ({eng}): {best or 'none'}")
    click.echo(f"wrote {out}/")


@bench.command("table")
@click.option("--engines", default="explicit,sat,smt,bdd", show_default=True)
@click.option("--timeout", type=_SECONDS, default=60.0, show_default=True)
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--quiet", "-q", is_flag=True)
def table_cmd(engines: str, timeout: float, out: Path, quiet: bool) -> None:
    """Our engines side by side per spec family: time, memory, strategy states, ratio to explicit."""
    from mcsynth.bench.engines_bench import engines_table, write_engines_table
    _out_dir(out)
    with _Bar("engines", quiet) as update:
        rows = engines_table(_engines(engines), timeout=timeout,
                             progress=update)
    click.echo(f"wrote {write_engines_table(rows, out)}")


@bench.command("flow")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--quick", is_flag=True, help="skip the 20x20 scenario")
def flow_cmd(out: Path, quick: bool) -> None:
    """The flow's speed: whole flow, composition alone, validation throughput."""
    from mcsynth.bench.flow_bench import run_all
    _out_dir(out)
    rows = run_all(out, quick=quick)
    click.echo(f"wrote {out / 'flow_bench.md'} ({len(rows)} rows)")


@bench.command("codegen")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--ros", is_flag=True, help="also build and run the C++ workspace on ROS")
@click.option("--repeats", type=click.IntRange(min=1), default=5, show_default=True)
def codegen_cmd(out: Path, ros: bool, repeats: int) -> None:
    """Code generation time, and with --ros the build and mission wall times."""
    from mcsynth.bench import codegen_bench
    from mcsynth.bench.harness import machine_info, write_atomic, write_csv
    _out_dir(out)
    rows = codegen_bench.run_all(repeats=repeats, ros=ros)
    write_csv(out / "codegen_bench.csv", rows, codegen_bench.COLUMNS)
    write_atomic(out / "codegen_bench.md", codegen_bench.markdown(rows, machine_info()))
    click.echo(f"wrote {out / 'codegen_bench.md'}")


@bench.command("dask")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--quick", is_flag=True, help="3 rooms of 5 x 5 (13,824 initial conditions)")
@click.option("--repeat", type=click.IntRange(min=1), default=2, show_default=True)
def dask_cmd(out: Path, quick: bool, repeat: int) -> None:
    """Validation throughput against executor and worker count (in-process, pool, Dask)."""
    from mcsynth.bench.dask_bench import run_dask_bench
    out.mkdir(parents=True, exist_ok=True)
    rows = run_dask_bench(out, *((3, 5) if quick else (4, 6)), repeat=repeat)
    click.echo(f"wrote {out / 'dask.md'}")
    if not all(r["same_result"] for r in rows):
        click.echo("mcsynth: executors disagree on the validation result", err=True)
        sys.exit(3)


@bench.command("strategies")
@click.option("--timeout", type=_SECONDS, default=60.0, show_default=True)
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--quiet", "-q", is_flag=True)
def strategies_cmd(timeout: float, out: Path, quiet: bool) -> None:
    """Strategy sizes of our engines against omega's on the corpus; exit 3 if ours is larger."""
    from mcsynth.bench.strategy_sizes import StrategyOptions, bench_strategies
    with _Bar("strategies", quiet) as update:
        res = bench_strategies(StrategyOptions(timeout=timeout, out=out), progress=update)
    click.echo(f"wrote {out / 'strategy_sizes.md'}")
    if res["larger"]:
        for x in res["larger"]:
            click.echo(f"mcsynth: strategy larger than the peer's: {x}", err=True)
        sys.exit(3)


@bench.command("certify")
@click.option("--specs", help="comma-separated corpus specs (default: every realizable one)")
@click.option("--rows", "row_names", help="comma-separated Table 1 scenarios, e.g. table1_9_2_2 "
              "(default: all); --rows none skips them")
@click.option("--corpus", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="the peers' corpus folder (default: shared/corpus beside the checkout)")
@click.option("--timeout", type=_SECONDS, default=60.0, show_default=True,
              help="seconds per explicit synthesis (a spec not done in time is skipped)")
@click.option("--spin-timeout", type=_SECONDS, default=900.0, show_default=True,
              help="seconds per SPIN check")
@click.option("--flow-timeout", type=_SECONDS, default=900.0, show_default=True,
              help="seconds per Table 1 row (flow and certification)")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="strategies checked at once")
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path),
              callback=not_stdout("a folder"),
              default=Path("results"), show_default=True)
@click.option("--join", "joins", multiple=True, type=click.Path(dir_okay=False, path_type=Path),
              help="run nothing: write the rows of earlier runs' --json outputs as one table "
                   "(a row of a later file replaces one of the same name)")
@click.option("--json", "as_json", is_flag=True, help="print the rows as JSON")
@click.option("--quiet", "-q", is_flag=True)
def certify_cmd(specs: str | None, row_names: str | None, corpus: Path | None, timeout: float,
                spin_timeout: float, flow_timeout: float, jobs: int, out: Path,
                joins: tuple[Path, ...], as_json: bool, quiet: bool) -> None:
    """SPIN re-verifies every strategy of the corpus and Table 1, and refuses broken copies.

    Exit 3 when SPIN and mcsynth disagree (or SPIN accepts a broken strategy),
    4 when a check did not finish.
    """
    from mcsynth.bench.certify_bench import CertifyOptions, bench_certify

    def names(text: str | None) -> tuple[str, ...] | None:
        if text is None:
            return None
        return () if text.strip() == "none" else tuple(
            x.strip() for x in text.split(",") if x.strip())
    opts = CertifyOptions(out=_out_dir(out), specs=names(specs), rows=names(row_names),
                          timeout=timeout, spin_timeout=spin_timeout, flow_timeout=flow_timeout,
                          jobs=jobs, **({"corpus": corpus} if corpus is not None else {}))
    if joins:
        from mcsynth.bench.certify_bench import write_results
        from mcsynth.errors import McsynthError
        rows: list[Any] = []
        for j in joins:
            try:
                rows += json.loads(j.read_text(encoding="utf-8"))["rows"]
            except (OSError, ValueError, KeyError, TypeError) as e:
                raise McsynthError(f"{j}: not the --json output of bench certify: {e}") from None
        # a name run again (a later file) replaces its earlier row
        rows = list({(r.get("set"), r.get("name")): r for r in rows}.values())
        # the corpus in its order, then the Table 1 rows smallest first
        rows.sort(key=lambda r: (0,) if r.get("set") != "Table 1" else
                  (1, *(int(x) for x in str(r["name"]).split("_")[1:])))
        res = write_results(rows, opts, note=f"The rows of {len(joins)} runs of `mcsynth bench "
                            "certify`, joined by `--join` (the line above names the joining "
                            "checkout).")
    else:
        with _Bar("certify", quiet or as_json) as update:
            res = bench_certify(opts, progress=update)
    if as_json:
        click.echo(json.dumps(res, default=str, indent=1))
    else:
        click.echo(f"wrote {out / 'spin_certificates.md'} and {out / 'spin_certificates.csv'} "
                   f"({len(res['rows'])} strategies, {len(res['skipped'])} skipped)")
    for name in res["disagree"]:
        click.echo(f"mcsynth: SPIN and mcsynth disagree on {name}", err=True)
    for name in res["unfinished"]:
        click.echo(f"mcsynth: a check did not finish on {name}", err=True)
    if res["disagree"]:
        sys.exit(3)
    if res["unfinished"]:
        sys.exit(4)


COMMANDS = [bench]
