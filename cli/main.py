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
from typing import Any

import click

from mcsynth import __version__
from mcsynth.errors import McsynthError

__all__ = ["main", "cli", "EXIT_OK", "EXIT_ERROR", "EXIT_USAGE", "EXIT_NO", "EXIT_UNKNOWN"]

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_NO, EXIT_UNKNOWN = 0, 1, 2, 3, 4

# command modules, each exposing click commands in ``COMMANDS``
_COMMAND_MODULES = (
    "convert", "synth", "check", "scenario", "flow", "codegen", "bench",
)


class _Group(click.Group):
    """A click group that turns library errors into one-line messages."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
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
            click.echo("mcsynth: out of memory", err=True)
            ctx.exit(EXIT_ERROR)
        except Exception as e:
            # DESIGN.md: an internal error is still one line and exit 1, never a traceback;
            # MCSYNTH_DEBUG=1 shows the traceback to whoever fixes it
            if os.environ.get("MCSYNTH_DEBUG"):
                raise
            where = _origin(e)
            click.echo(f"mcsynth: internal error: {type(e).__name__}: {e}{where} "
                       "(MCSYNTH_DEBUG=1 shows the traceback)", err=True)
            ctx.exit(EXIT_ERROR)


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
        for cmd in getattr(mod, "COMMANDS", ()):
            cli.add_command(cmd)


class _Commands:
    """Command modules imported on first use: ``mcsynth flow`` imports the flow's
    module only (a command named like its module), not every other command's
    dependencies; listing commands, or any other name, imports them all."""

    @staticmethod
    def get(ctx: click.Context, name: str) -> click.Command | None:
        if name in _COMMAND_MODULES:
            _register((name,))
        cmd = click.Group.get_command(cli, ctx, name)
        if cmd is None:
            _register()
            cmd = click.Group.get_command(cli, ctx, name)
        return cmd

    @staticmethod
    def names(ctx: click.Context) -> list[str]:
        _register()
        return click.Group.list_commands(cli, ctx)


cli.get_command = _Commands.get  # type: ignore[method-assign, assignment]
cli.list_commands = _Commands.names  # type: ignore[method-assign, assignment]


def main(argv: list[str] | None = None) -> None:
    """Run the CLI (console-script entry point)."""
    from mcsynth.cli.signals import ignore, install
    install()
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
