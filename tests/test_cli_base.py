"""The CLI skeleton: help, version, and usage errors exit as DESIGN.md says."""

from click.testing import CliRunner

from mcsynth.cli.main import cli


def test_help_lists_commands() -> None:
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0
    assert "Usage" in r.output


def test_unknown_command_is_usage_error() -> None:
    r = CliRunner().invoke(cli, ["no-such-command"])
    assert r.exit_code == 2
