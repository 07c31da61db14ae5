"""How much casfsi prints: one setting for the command line and the solvers it drives.

Three levels: :data:`QUIET` (the command's one-line summary and errors only), :data:`NORMAL`
(the default: results, tables, progress of simulations and sweeps) and :data:`VERBOSE`
(also continuation progress and the solvers' own logs, e.g. IPOPT's iteration table).
``casfsi CMD --quiet`` / ``--verbose`` set it for the run (:func:`using`); library code
asks :func:`level`, :func:`ipopt_print_level` or :func:`ipopt_options` instead of choosing
its own ``print_level``, so one setting routes every solver log::

    from casfsi import verbosity
    with verbosity.using(verbosity.VERBOSE):
        res = problem.solve()        # IPOPT prints its iterations

:func:`summary_line` prints the line a command shows even with ``--quiet`` (to the stream
that was standard output when the quiet run began: the rest of the output is discarded).
"""
from __future__ import annotations

import contextlib
import sys

QUIET, NORMAL, VERBOSE = 0, 1, 2
NAMES = {QUIET: "quiet", NORMAL: "normal", VERBOSE: "verbose"}

_level = NORMAL
_summary_stream = None     # the real stdout while a quiet run discards the rest
_shown = False             # summary_line called since the last using()


def level() -> int:
    """The current level: :data:`QUIET`, :data:`NORMAL` or :data:`VERBOSE`."""
    return _level


def is_quiet() -> bool:
    return _level <= QUIET


def is_verbose() -> bool:
    return _level >= VERBOSE


def ipopt_print_level() -> int:
    """IPOPT's ``print_level``: 5 (its iteration table) with :data:`VERBOSE`, else 0."""
    return 5 if is_verbose() else 0


def ipopt_options() -> dict:
    """The log options of a CasADi ``nlpsol(..., "ipopt", ...)``: iteration log and timing
    only with :data:`VERBOSE`; the IPOPT banner never."""
    return {"ipopt.print_level": ipopt_print_level(), "print_time": is_verbose(),
            "ipopt.sb": "yes"}


@contextlib.contextmanager
def using(new_level: int):
    """Run a block at ``new_level``; with :data:`QUIET` standard output is discarded except
    :func:`summary_line` (errors and warnings go to standard error as always)."""
    global _level, _summary_stream, _shown
    if new_level not in NAMES:
        raise ValueError(f"verbosity level must be one of {sorted(NAMES)}, got {new_level!r}")
    old, old_stream = _level, _summary_stream
    _level, _shown = new_level, False
    try:
        if new_level == QUIET:
            _summary_stream = sys.stdout
            with open_devnull() as sink, contextlib.redirect_stdout(sink):
                yield
        else:
            _summary_stream = None
            yield
    finally:
        _level, _summary_stream = old, old_stream


def open_devnull():
    import os
    return open(os.devnull, "w")


def summary_shown() -> bool:
    """True when :func:`summary_line` was called in the current :func:`using` block."""
    return _shown


def summary_line(text: str) -> None:
    """Print a command's summary line: shown at every level, ``--quiet`` included."""
    global _shown
    _shown = True
    print(text, file=_summary_stream if _summary_stream is not None else sys.stdout,
          flush=True)
