"""The ``mcsynth`` command line: the only part of mcsynth that prints or exits."""
