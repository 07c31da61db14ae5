"""Subcommands of the ``casfsi`` command line, one module per command.

Contract of a command module ``casfsi/commands/<cmd>.py`` (discovered by :mod:`casfsi.cli`):

- a module docstring: its first line is the one-line help, the rest the long description;
- ``add_arguments(parser)``: adds the command's own options to its argparse subparser;
- ``run(args) -> dict``: does the work and returns the JSON summary (see docs/architecture.md);
  ``cli.py`` writes it to ``--json PATH`` when given;
- optional ``CASE_ARGUMENT``: ``"required"`` (default: a positional ``CASE``), ``"optional"``
  or ``"none"`` (no CASE and no ``--set``);
- optional ``FIGURE = False``: the command draws no figure, ``--plot`` is an error.

``cli.py`` adds the common options ``CASE``, ``--set NAME=VALUE`` (repeatable), ``--json PATH``
and ``--plot PATH`` (both checked before the run); helpers shared by the commands are in
:mod:`casfsi.commands.common` (argument types that validate values at parse time, ``draw_figure``
to write the summary before a figure).
A command module that is missing or fails to import does not break the others.
"""
