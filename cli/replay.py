"""``mcsynth replay DIR``: the design's recorded run as one self-contained ``replay.html``.

``mcsynth flow`` writes the run it validated (or the shortest failing one)
to ``DIR/trace.json``; this command turns it into ``DIR/replay.html`` (or
``-o FILE``): the map, every robot, a time slider and play/pause, with the
counterexample's steps marked (:mod:`mcsynth.flow.replay`).  The page needs
no network access.
"""

from __future__ import annotations

from pathlib import Path

import click

from mcsynth.formats._common import atomic_write

__all__ = ["COMMANDS", "replay"]


@click.command("replay")
@click.argument("design_dir", metavar="DIR",
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", "out", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="the page to write  [default: DIR/replay.html]")
def replay(design_dir: Path, out: Path | None) -> None:
    """Write DIR/replay.html: watch the validated run or the counterexample step by step."""
    from mcsynth.flow.replay import read_replay_data, replay_html

    data = read_replay_data(design_dir)
    path = out or design_dir / "replay.html"
    atomic_write(str(path), replay_html(data))
    click.echo(f"wrote {path} ({len(data['steps'])} steps, {len(data['robots'])} robots)")


COMMANDS = [replay]
