"""``mcsynth synth``, ``mcsynth verify`` and ``mcsynth explain``.

* ``synth SPEC [-o OUT.json] [--dot OUT.dot] [--engine E] [--init SEM]
  [--contract NAME] [--timeout S] [--realizability] [--json]``: decide
  realizability; when realizable write the verified, minimized Mealy
  machine as gr1c JSON (and DOT); ``-`` writes either to standard output,
  and the summary to stderr.  The default engine ``auto`` picks one from
  the spec's size (or races two) and the report says which answered and
  why; ``--realizability`` builds no strategy.  Exit 0 realizable, 3 unrealizable (run ``explain`` for why), 4
  timeout.
* ``verify SPEC STRATEGY.json [--with spin]``: model-check a strategy file
  against the spec (exit 0 holds, 3 fails, with the counterexample); with
  ``--with spin`` SPIN checks it too and its verdict is shown beside (exit 3
  if either fails, 4 if SPIN does not finish).
* ``explain SPEC``: the verdict, the initial-state semantics and its edge
  cases, and for an unrealizable spec the core (clauses with file:line) and
  the environment's counterstrategy played against the system.

Specs are read by :func:`mcsynth.formats.load.load_module` (native ``.mcs``,
gr1c ``.spc``, slugs); the library does the work, this module only prints.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Callable, Iterator

import click

from mcsynth.cli.options import STDOUT, FloatRange
from mcsynth.synthesis.registry import ENGINE_MODULES
from mcsynth.engines.base import InitSemantics, Result, Status
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.spec import GR1Spec

__all__ = ["COMMANDS", "synth", "verify_cmd", "explain_cmd", "load_spec"]

EXIT_OK, EXIT_NO, EXIT_UNKNOWN = 0, 3, 4

# GR1C_DEFAULT: gr1c's own default reading, as a spec transformation (mcsynth.engines.gr1c_init)
_INIT_CHOICES = [s.value for s in InitSemantics] + ["GR1C_DEFAULT"]


def load_spec(path: str, contract: str | None) -> GR1Spec:
    """The GR(1) spec of ``contract`` (or the only contract) in ``path``."""
    from mcsynth.formats.load import load_module, pick_contract
    module = load_module(path)
    return pick_contract(module, contract).to_spec()


def _init(value: str) -> InitSemantics:
    v = value.upper()
    return InitSemantics.ALL_ENV_EXIST_SYS_INIT if v == "GR1C_DEFAULT" else InitSemantics(v)


def _semantics(spec: GR1Spec, value: str) -> tuple[GR1Spec, InitSemantics]:
    """The spec and semantics to run for ``--init value`` (GR1C_DEFAULT rewrites env_init)."""
    if value.upper() == "GR1C_DEFAULT":
        from mcsynth.engines.gr1c_init import gr1c_default
        spec = gr1c_default(spec)
    return spec, _init(value)


class _Bar:
    """A progress display on a terminal (rich), silent otherwise."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._prog: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> "_Bar":
        if self.enabled:
            from rich.console import Console
            from rich.progress import Progress
            self._prog = Progress(console=Console(stderr=True), transient=True)
            self._prog.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._prog is not None:
            self._prog.__exit__(*exc)

    def callback(self) -> Callable[[int, int | None, str], None] | None:
        if self._prog is None:
            return None

        def cb(done: int, total: int | None, what: str) -> None:
            t = self._tasks.get(what)
            if t is None:
                t = self._tasks[what] = self._prog.add_task(what, total=total)
            self._prog.update(t, completed=done, total=total)
        return cb


def _summary(r: Result) -> dict[str, Any]:
    def clean(v: Any) -> Any:
        if isinstance(v, (bool, int, float, str)) or v is None:
            return v
        try:
            return float(v)
        except (TypeError, ValueError):
            return str(v)
    out = {"status": r.status.value, "engine": r.engine, "reason": r.reason,
           "stats": {k: clean(v) for k, v in r.stats.items()}}
    if "engine_choice" in r.stats:
        out["engine_choice"] = str(r.stats["engine_choice"])
    return out


def _unknown_exit(r: Result, as_json: bool, echo: bool = True) -> None:
    """Report a run stopped by its deadline (JSON with ``--json``) on stderr; exit 4."""
    from mcsynth.cli.supervise import reported
    if as_json and echo:
        click.echo(json.dumps(_summary(r), indent=1))
    click.echo(f"unknown: {r.reason}", err=True)
    reported()
    sys.exit(EXIT_UNKNOWN)


@click.command("synth")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="write the strategy as gr1c JSON here (- for standard output)")
@click.option("--dot", "dot_path", type=click.Path(dir_okay=False), default=None,
              help="also write the strategy as Graphviz DOT (- for standard output)")
@click.option("--engine", type=click.Choice(list(ENGINE_MODULES)), default="auto",
              show_default=True,
              help="synthesis engine (auto: chosen from the spec's size, see mcsynth.engines.auto)")
@click.option("--init", "init_sem", type=click.Choice(_INIT_CHOICES, case_sensitive=False),
              default=InitSemantics.ALL_ENV_EXIST_SYS_INIT.value, show_default=True,
              help="initial-state semantics")
@click.option("--contract", default=None, help="contract to synthesize (files with several)")
@click.option("--timeout", type=FloatRange(min=0), default=None,
              help="give up after S seconds (exit 4)")
@click.option("--realizability", "-r", "realizability", is_flag=True,
              help="decide realizability only: build no strategy (as gr1c -r)")
@click.option("--json", "as_json", is_flag=True, help="print the result as JSON")
def synth(spec_path: str, output: str | None, dot_path: str | None, engine: str, init_sem: str,
          contract: str | None, timeout: float | None, realizability: bool,
          as_json: bool) -> None:
    """Synthesize a verified Mealy machine from SPEC (exit 0 / 3 unrealizable / 4 timeout)."""
    from mcsynth.synthesis.registry import get_engine
    to_stdout = [o for o, v in (("-o", output), ("--dot", dot_path)) if v == STDOUT]
    if len(to_stdout) > 1 or (to_stdout and as_json):
        raise click.UsageError(f"only one of {', '.join(to_stdout + ['--json'] * as_json)} "
                               "can write to standard output")
    if realizability and (output or dot_path):
        raise click.UsageError("--realizability builds no strategy: it takes no -o or --dot")
    # with -o - (or --dot -) stdout carries the strategy alone, the summary goes to stderr
    say_err = bool(to_stdout)
    try:
        # the deadline may come while reading the spec or loading the engine, too
        spec = load_spec(spec_path, contract)
        eng = get_engine(engine)
        spec, init = _semantics(spec, init_sem)
        with _Bar(not as_json) as bar:
            r = eng.synthesize(spec, init=init, strategy=not realizability, timeout=timeout,
                               progress=bar.callback())
    except TimeoutExpired as e:
        _unknown_exit(Result(Status.UNKNOWN, engine, reason=e.message), as_json)
    # the portfolio's choice, for the report (auto sets it; a forced engine has none)
    chosen = r.stats.get("engine_choice")
    if r.status is Status.REALIZABLE and r.strategy is not None:
        if output == STDOUT:
            from mcsynth.formats.strategy_json import encode_strategy
            sys.stdout.flush()
            text = encode_strategy(r.strategy, extra=f"mcsynth {engine} {spec.name}")
            sys.stdout.buffer.write(text)
            sys.stdout.buffer.flush()
        elif output:
            from mcsynth.formats.strategy_json import write_strategy
            write_strategy(r.strategy, output, extra=f"mcsynth {engine} {spec.name}")
        if dot_path == STDOUT:
            from mcsynth.formats.dot import mealy_to_dot
            click.echo(mealy_to_dot(r.strategy, name=spec.name), nl=False)
        elif dot_path:
            from mcsynth.formats.dot import write_dot
            write_dot(r.strategy, dot_path, name=spec.name)
    if as_json:
        if r.status is Status.UNKNOWN:
            _unknown_exit(r, True)
        click.echo(json.dumps(_summary(r), indent=1))
    else:
        st = r.stats
        if r.status is Status.REALIZABLE:
            extra = f" ({r.reason})" if r.reason else ""
            # the one-player lasso search visits no states of the game: no count to show
            visited = f"{st['states']} states, " if "states" in st else ""
            built = "" if realizability else f"strategy {st.get('strategy_states', '?')} nodes, "
            click.echo(f"realizable{extra}: {visited}{built}"
                       f"{float(st.get('seconds', 0.0)):.3f} s", err=say_err)
            if output and output != STDOUT:
                click.echo(f"wrote {output}", err=say_err)
        elif r.status is Status.UNREALIZABLE:
            click.echo(f"unrealizable: {r.reason or 'the system cannot win'} "
                       f"(mcsynth explain {spec_path} shows why)", err=say_err)
        if chosen:
            click.echo(f"engine: {r.engine} ({chosen})", err=say_err or r.status is Status.UNKNOWN)
        if r.status is Status.UNKNOWN:
            _unknown_exit(r, False)
    sys.exit(EXIT_OK if r.status is Status.REALIZABLE else
             EXIT_NO if r.status is Status.UNREALIZABLE else EXIT_UNKNOWN)


@click.command("verify")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False))
@click.argument("strategy_path", metavar="STRATEGY.json", type=click.Path(dir_okay=False))
@click.option("--init", "init_sem", type=click.Choice(_INIT_CHOICES, case_sensitive=False),
              default=InitSemantics.ALL_ENV_EXIST_SYS_INIT.value, show_default=True)
@click.option("--contract", default=None)
@click.option("--with", "with_tool", type=click.Choice(["spin"]), default=None,
              help="also check with an outside model checker (SPIN: Promela model, pan -a)")
@click.option("--timeout", type=FloatRange(min=0), default=600.0, show_default=True,
              help="seconds for the outside checker (exit 4 when it runs out)")
@click.option("--json", "as_json", is_flag=True)
def verify_cmd(spec_path: str, strategy_path: str, init_sem: str, contract: str | None,
               with_tool: str | None, timeout: float, as_json: bool) -> None:
    """Model-check STRATEGY.json against SPEC (exit 0 holds / 3 fails / 4 unknown)."""
    from mcsynth.formats.strategy_json import read_strategy
    from mcsynth.strategy.verify import verify
    spec = load_spec(spec_path, contract)
    if not Path(strategy_path).is_file():
        raise McsynthError(f"cannot read {strategy_path}: no such file")
    mealy = read_strategy(strategy_path, spec.variables)
    spec, init = _semantics(spec, init_sem)
    res = verify(mealy, spec, init)
    spin = None
    if with_tool == "spin":
        from mcsynth.checking.spin import check_with_spin
        spin = check_with_spin(mealy, spec, init, timeout=timeout)
    if as_json:
        data: dict[str, Any] = {"ok": res.ok, "kind": res.kind, "message": res.message,
                                "clause": res.clause.describe() if res.clause else None,
                                "trace": [dict(t) for t in res.trace], "loop": res.loop}
        if spin is not None:
            data["spin"] = spin.to_json()
        click.echo(json.dumps(data, indent=1, default=str))
    elif res.ok:
        click.echo(f"holds: {mealy.n_nodes} nodes satisfy {spec.name}")
    else:
        click.echo(f"fails ({res.kind}): {res.message}")
        if res.trace:
            from mcsynth.synthesis.counter import Play, play_table
            click.echo(play_table(Play("liveness" if res.loop is not None else "safety",
                                       tuple(res.trace), res.loop), spec.variables))
    if spin is not None and not as_json:
        secs = sum(spin.seconds.values())
        click.echo(f"spin: {spin.status}: {spin.message}, {secs:.2f} s")
    if not res.ok or (spin is not None and spin.status == "fails"):
        sys.exit(EXIT_NO)
    sys.exit(EXIT_UNKNOWN if spin is not None and spin.status == "unknown" else EXIT_OK)


@click.command("explain")
@click.argument("spec_path", metavar="SPEC", type=click.Path(dir_okay=False))
@click.option("--init", "init_sem", type=click.Choice(_INIT_CHOICES, case_sensitive=False),
              default=InitSemantics.ALL_ENV_EXIST_SYS_INIT.value, show_default=True)
@click.option("--contract", default=None)
@click.option("--timeout", type=FloatRange(min=0), default=None,
              help="give up after S seconds (exit 4)")
@click.option("--json", "as_json", is_flag=True)
@click.option("--verbose", "-v", is_flag=True,
              help="also explain the initial-state semantics (a paragraph, the same every run)")
def explain_cmd(spec_path: str, init_sem: str, contract: str | None, timeout: float | None,
                as_json: bool, verbose: bool) -> None:
    """Why SPEC is (un)realizable: core clauses with file:line, a losing play."""
    try:
        from mcsynth.explain.core import explain
        spec, init = _semantics(load_spec(spec_path, contract), init_sem)
        with _Bar(not as_json) as bar:
            ex = explain(spec, init=init, timeout=timeout, progress=bar.callback())
    except TimeoutExpired as e:
        _unknown_exit(Result(Status.UNKNOWN, "explicit", reason=e.message), as_json)
    if as_json:
        d = dict(ex.__dict__)
        click.echo(json.dumps(d, indent=1, default=str))
    else:
        click.echo(ex.text(verbose=verbose))
    if ex.realizable is None:
        _unknown_exit(Result(Status.UNKNOWN, "explicit", reason=ex.reason), False, echo=False)
    sys.exit(EXIT_OK if ex.realizable else EXIT_NO)


def _commands() -> Iterator[click.Command]:
    yield synth
    yield verify_cmd
    yield explain_cmd


COMMANDS = list(_commands())
