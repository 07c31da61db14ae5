"""Subcommands of the ``casfsi`` command line, one module per command.

Contract of a command module ``casfsi/commands/<cmd>.py`` (discovered by :mod:`casfsi.cli`):

- a module docstring: its first line is the one-line help, the rest the long description;
- ``add_arguments(parser)``: adds the command's own options to its argparse subparser;
- ``run(args) -> dict``: does the work and returns the JSON summary (see docs/architecture.md);
  ``cli.py`` writes it to ``--json PATH`` when given;
- optional ``CASE_ARGUMENT``: ``"required"`` (default: a positional ``CASE``), ``"optional"``
  or ``"none"`` (no CASE; ``--set`` per ``SET_PARAMETERS``);
- optional ``FIGURE = False``: the command draws no figure, ``--plot`` is an error;
- optional ``MODEL`` (default: the command has a CASE): it builds a model, so it takes
  ``--case-set KEY=VALUE`` and ``--inplane`` (applied by ``common.system_from_args``);
- optional ``SET_PARAMETERS`` for a command without a CASE: ``{name: argument dest}`` or a
  function of the args returning one (``--set NAME=VALUE`` then sets that argument), or
  ``"run"`` (the command applies ``--set`` itself); without it ``--set`` is an error.

``cli.py`` adds the common options ``CASE``, ``--set NAME=VALUE`` (repeatable), ``--json PATH``
and ``--plot PATH`` (both checked before the run), ``--quiet``/``--verbose``
(:mod:`casfsi.verbosity`; a command prints its one summary line with ``summary_line``, the
line kept by ``--quiet``), after the command's own options (an option the command defines
itself is kept). The JSON summary of each command is described in ``docs/json.md``
(:mod:`casfsi.commands.schema`). Helpers shared by the commands are in
:mod:`casfsi.commands.common` (argument types that validate values at parse time, ``draw_figure``
to write the summary before a figure).
A command module that is missing or fails to import does not break the others.
"""
