"""Entry point of the ``mcsynth`` command and its error handling.

Exit codes (DESIGN.md): 0 holds / realizable / validated; 1 bad input or
internal error (one line, ``file:line:col`` where known, never a
traceback); 2 usage error (click); 3 a definite no (unrealizable,
refinement fails, validation fails); 4 unknown (timeout, bound reached).

Each command group lives in its own module of this package and is added
to :data:`main` in :func:`_register`.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from typing import Any, Callable

import click

from mcsynth import __version__
from mcsynth.errors import McsynthError, TimeoutExpired, shorten
from mcsynth.limits import LimitExceeded

__all__ = ["main", "cli", "EXIT_OK", "EXIT_ERROR", "EXIT_USAGE", "EXIT_NO", "EXIT_UNKNOWN"]

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_NO, EXIT_UNKNOWN = 0, 1, 2, 3, 4

# command modules, each exposing click commands in ``COMMANDS``
_COMMAND_MODULES = (
    "convert", "synth", "check", "scenario", "flow", "codegen", "bench", "replay",
)

# every command: its module and the first paragraph of its help, so that ``mcsynth --help``
# lists the commands and ``mcsynth verify`` finds its module without importing the others
# (tests/test_startup.py checks this table against the commands themselves)
_SUMMARIES: dict[str, tuple[str, str]] = {
    "bench": ("bench", "Benchmarks; results go to results/ (or -o DIR)."),
    "check": ("check", "Check the contracts and relations declared in FILE (a native .mcs "
                       "system file)."),
    "codegen": ("codegen", "Generate code from a validated design."),
    "convert": ("convert", "Convert a spec between native, gr1c, slugs, slugsin and SPIN "
                           "formats."),
    "explain": ("synth", "Why SPEC is (un)realizable: core clauses with file:line, a losing "
                         "play."),
    "flow": ("flow", "Synthesize, compose, allocate and validate SCENARIO; write the design "
                     "to DIR."),
    "replay": ("replay", "Write DIR/replay.html: watch the validated run or the counterexample "
                         "step by step."),
    "scenario": ("scenario", "Multi-robot scenarios (TOML): draw them, generate their "
                             "contracts."),
    "show": ("convert", "Summarize a spec: variables, domain sizes, clause counts, state "
                        "space."),
    "synth": ("synth", "Synthesize a verified Mealy machine from SPEC (exit 0 / 3 unrealizable "
                       "/ 4 timeout)."),
    "verify": ("synth", "Model-check STRATEGY.json against SPEC (exit 0 holds / 3 fails / 4 "
                        "unknown)."),
}


class _Group(click.Group):
    """A click group that turns library errors into one-line messages."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (TimeoutExpired, LimitExceeded) as e:
            # a limit, not bad input: one line, exit 4 (DESIGN.md)
            _limit_exit(ctx, e.one_line())
        except McsynthError as e:
            click.echo(f"mcsynth: {e.one_line()}" if e.loc is None else e.one_line(), err=True)
            caret = e.caret()
            if caret:
                click.echo(caret, err=True)
            ctx.exit(EXIT_ERROR)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except KeyboardInterrupt as e:
            ctx.exit(_interrupted(e))
        except BrokenPipeError:
            # the reader went away (`mcsynth ... | head`): stop quietly, as cat does
            _silence_stdout()
            ctx.exit(EXIT_ERROR)
        except OSError as e:
            click.echo(f"mcsynth: {_os_message(e)}", err=True)
            ctx.exit(EXIT_ERROR)
        except RecursionError:
            click.echo("mcsynth: input nested too deeply", err=True)
            ctx.exit(EXIT_ERROR)
        except MemoryError:
            _limit_exit(ctx, "memory: out of memory")
        except Exception as e:
            # DESIGN.md: an internal error is still one line and exit 1, never a traceback;
            # MCSYNTH_DEBUG=1 shows the traceback to whoever fixes it
            if os.environ.get("MCSYNTH_DEBUG"):
                raise
            where = _origin(e)
            click.echo(f"mcsynth: internal error: {type(e).__name__}: {shorten(str(e))}{where} "
                       "(MCSYNTH_DEBUG=1 shows the traceback)", err=True)
            ctx.exit(EXIT_ERROR)

    def make_context(self, info_name: str | None, args: list[str],
                     parent: click.Context | None = None, **extra: Any) -> click.Context:
        """click's parsing of the arguments; a signal meanwhile ends the command as in
        :meth:`invoke` (one line, 128 + signal), not with click's "Aborted!" and exit 1."""
        try:
            return super().make_context(info_name, args, parent, **extra)
        except KeyboardInterrupt as e:
            raise click.exceptions.Exit(_interrupted(e)) from None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list of ``--help`` from :data:`_SUMMARIES` (no command module imported),
        laid out as click lays out its own."""
        from gettext import gettext
        limit = formatter.width - 6 - max(len(name) for name in _SUMMARIES)
        with formatter.section(gettext("Commands")):
            formatter.write_dl([(name, _short_help(name, limit)) for name in sorted(_SUMMARIES)])


def _short_help(name: str, limit: int) -> str:
    """The line ``--help`` shows for command ``name``, shortened by click as for the command."""
    return click.Command(name, help=_SUMMARIES[name][1]).get_short_help_str(limit)


def _limit_exit(ctx: click.Context, message: str) -> None:
    from mcsynth.atomic import remove_temps
    from mcsynth.cli.supervise import quit_now
    click.echo(message if message.startswith("mcsynth:") else f"mcsynth: {message}", err=True)
    remove_temps()
    quit_now(EXIT_UNKNOWN)     # under the supervisor: no teardown of a heap built for nothing
    ctx.exit(EXIT_UNKNOWN)


def _interrupted(e: KeyboardInterrupt) -> int:
    """SIGINT or SIGTERM (cli/signals.py), the writers' ``finally`` blocks run: remove
    what temp files are left, say so in one line; returns the exit code."""
    from mcsynth.atomic import remove_temps
    from mcsynth.cli.signals import Interrupted, exit_code, ignore, message
    remove_temps()
    if isinstance(e, Interrupted):
        ignore()
    signum = getattr(e, "signum", 2)
    click.echo(message(signum), err=True)
    return exit_code(signum)


def _os_message(e: OSError) -> str:
    """``path: reason`` without errno numbers or the names of temp files."""
    reason = e.strerror or str(e)
    name = e.filename
    if name is None:
        return reason
    base = os.path.basename(str(name))
    if base.startswith(".") and base.endswith(".tmp"):
        name = os.path.join(os.path.dirname(str(name)), base[1:].rsplit(".", 2)[0])
    # a file inside the temp folder of a design (mcsynth.atomic.FolderWrite): name the design's
    name = re.sub(r"(^|/)\.([^/]+)\.tmp-[A-Za-z0-9_]+(?=/|$)", r"\1\2", str(name))
    return f"cannot access {name}: {reason}"


def _origin(e: BaseException) -> str:
    tb = e.__traceback__
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    if last is None:
        return ""
    code = last.tb_frame.f_code
    return f" at {os.path.basename(code.co_filename)}:{last.tb_lineno} in {code.co_name}"


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="mcsynth")
def cli() -> None:
    """Compositional GR(1) synthesis of verified multi-robot control software.

    Contracts are checked (check), synthesized into verified Mealy machines
    (synth), composed, allocated and validated (flow), and turned into ROS
    packages (codegen).
    """
    _one_line_warnings()


def _one_line_warnings() -> None:
    """Print mcsynth's own warnings as ``mcsynth: warning: message`` on stderr (Python's
    default shows the file, the line and the source of the ``warn`` call)."""
    import warnings

    from mcsynth.errors import McsynthWarning
    shown = warnings.showwarning
    if getattr(shown, "mcsynth", False):
        return

    def show(message: Any, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        if issubclass(category, McsynthWarning):
            click.echo(f"mcsynth: warning: {shorten(' '.join(str(message).split()))}", err=True)
        else:
            shown(message, category, filename, lineno, file, line)
    show.mcsynth = True  # type: ignore[attr-defined]
    warnings.showwarning = show


_loaded: set[str] = set()


def _register(names: tuple[str, ...] = _COMMAND_MODULES) -> None:
    for name in names:
        if name in _loaded:
            continue
        _loaded.add(name)
        try:
            mod = importlib.import_module(f"mcsynth.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"mcsynth.cli.{name}":
                continue  # that command group is not part of this build
            raise
        from mcsynth.cli.supervise import add_limits
        for cmd in getattr(mod, "COMMANDS", ()):
            # bench's --timeout is per run, not a deadline for the whole command
            # flow polls its deadline: it takes and repairs its design folder first
            add_limits(cmd, deadline=name != "bench", alarm=name != "flow")
            cli.add_command(cmd)


class _Commands:
    """Command modules imported on first use: ``mcsynth flow`` imports the flow's
    module only (the module :data:`_SUMMARIES` names), not every other command's
    dependencies; listing commands takes the names from that table; any other
    name imports every module (for click's "did you mean")."""

    @staticmethod
    def get(ctx: click.Context, name: str) -> click.Command | None:
        if name in _SUMMARIES:
            _register((_SUMMARIES[name][0],))
        cmd = click.Group.get_command(cli, ctx, name)
        if cmd is None:
            _register()
            cmd = click.Group.get_command(cli, ctx, name)
        return cmd

    @staticmethod
    def names(ctx: click.Context) -> list[str]:
        return sorted(set(_SUMMARIES) | set(click.Group.list_commands(cli, ctx)))


cli.get_command = _Commands.get  # type: ignore[method-assign, assignment]
cli.list_commands = _Commands.names  # type: ignore[method-assign, assignment]


def main(argv: list[str] | None = None) -> None:
    """Run the CLI (console-script entry point); ends the process (:func:`_end`)."""
    from mcsynth.cli.supervise import supervise
    supervise(lambda: _end(_run, argv))


def _end(run: Callable[[list[str] | None], None], argv: list[str] | None) -> None:
    """Run the command, then end the process at once with its exit status.

    What the interpreter's own shutdown adds after the command is over --
    freeing every module and the heap the run built, some 40 ms of CPU with
    numpy and click loaded, seconds after a large run -- does nothing
    a user sees: the exit handlers run (:mod:`atexit`: process pools, the
    solvers' pools), the output is flushed, the process exits.  Where other
    threads still run, the interpreter's shutdown, which waits for them,
    ends the process as usual.
    """
    try:
        run(argv)
        code: Any = 0
    except SystemExit as e:
        code = e.code
    import threading
    if threading.active_count() > 1:
        sys.exit(code)
    import atexit
    atexit._run_exitfuncs()
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code & 0xFF
    else:       # sys.exit("message"), as the interpreter reports it
        try:
            print(code, file=sys.stderr)
        except (OSError, ValueError):
            pass
        status = 1
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def _run(argv: list[str] | None) -> None:
    """The command itself (in the supervised child where there is one)."""
    from mcsynth.cli.signals import ignore, install
    from mcsynth.cli.supervise import handlers_ready
    install()
    handlers_ready()
    try:
        from mcsynth.heap import keep_freed_memory
        keep_freed_memory()
        cli.main(args=argv, prog_name="mcsynth", standalone_mode=True)
    except KeyboardInterrupt as e:  # a signal before or after the command's own handling
        sys.exit(_interrupted(e))
    finally:
        ignore()  # the command is over: a signal now would only change its exit code


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
