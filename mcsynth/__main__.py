"""``python -m mcsynth``: the same as the ``mcsynth`` command."""

from mcsynth.cli.main import main

main()
