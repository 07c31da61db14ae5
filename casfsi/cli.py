"""The ``casfsi`` command line: ``casfsi CMD [CASE] [--set NAME=VALUE ...] [--json PATH]``.

Subcommands are the modules of :mod:`casfsi.commands` (see its docstring for the contract);
a module that is missing or fails to import is listed as unavailable and does not break the
others. Bad input (:class:`~casfsi.case.CaseError`, :class:`~casfsi.commands.common.
CommandError`) is reported as ``casfsi: error: ...`` with exit status 2, without a traceback;
a command that ran but failed raises ``CommandFailed`` (message, exit status 1, its summary
still written to ``--json``).

>>> main(["info", "plate-pulsatile", "--no-build"])  # doctest: +ELLIPSIS
case plate-pulsatile: ...
0
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from . import __version__
from .case import CaseError
from .commands.common import CommandError, CommandFailed, write_json

COMMANDS = ("info", "modes", "static", "frc", "simulate", "poincare", "lyapunov", "codegen",
            "study")
_HELPERS = ("common",)


def discover_commands() -> tuple[dict, dict]:
    """Import the command modules: ``({name: module}, {name: error message})``.

    The known commands first, in the order of :data:`COMMANDS`, then any other module of
    :mod:`casfsi.commands` (not starting with ``_``) in alphabetical order.
    """
    from . import commands
    found = [m.name for m in pkgutil.iter_modules(commands.__path__)
             if not m.name.startswith("_") and m.name not in _HELPERS]
    names = list(COMMANDS) + sorted(n for n in found if n not in COMMANDS)
    modules, errors = {}, {}
    for name in names:
        try:
            mod = importlib.import_module(f"casfsi.commands.{name}")
        except ModuleNotFoundError as err:
            errors[name] = ("not implemented yet" if err.name == f"casfsi.commands.{name}"
                            else f"{type(err).__name__}: {err}")
            continue
        except Exception as err:  # a broken command must not break the others
            errors[name] = f"{type(err).__name__}: {err}"
            continue
        if not (callable(getattr(mod, "add_arguments", None))
                and callable(getattr(mod, "run", None))):
            errors[name] = "module lacks add_arguments(parser) or run(args)"
            continue
        modules[name] = mod
    return modules, errors


def _doc(mod) -> tuple[str, str]:
    doc = (mod.__doc__ or "").strip()
    return (doc.splitlines()[0] if doc else ""), doc


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with one subparser per available command (and stubs for the rest)."""
    parser = argparse.ArgumentParser(
        prog="casfsi", description="Nonlinear dynamics and stability of plates and shells "
                                   "conveying pulsatile flow.")
    parser.add_argument("--version", action="version", version=f"casfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules, errors = discover_commands()
    for name, mod in modules.items():
        short, long = _doc(mod)
        p = sub.add_parser(name, help=short, description=long,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        _add_common(p, getattr(mod, "CASE_ARGUMENT", "required"))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    for name, reason in errors.items():
        p = sub.add_parser(name, help=f"(not available: {reason})", add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(_unavailable=reason)
    return parser


def _add_common(p, case_argument: str):
    if case_argument not in ("required", "optional", "none"):
        raise ValueError(f"CASE_ARGUMENT must be 'required', 'optional' or 'none', "
                         f"got {case_argument!r}")
    if case_argument != "none":
        p.add_argument("case", metavar="CASE", nargs=None if case_argument == "required" else "?",
                       help="case file (TOML) or packaged case name, e.g. plate-pulsatile")
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="override a runtime parameter by its dotted name, e.g. "
                            "flow.U=0.2 (repeatable)")
    p.add_argument("--json", metavar="PATH", help="write the JSON summary to PATH")
    p.add_argument("--plot", metavar="PATH", help="write a figure to PATH")


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 success, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if hasattr(args, "_unavailable"):
        print(f"casfsi: error: command {args.command!r} is not available: {args._unavailable}",
              file=sys.stderr)
        return 2
    try:
        summary = args._run(args)
        if args.json and summary is not None:
            write_json(args.json, summary)
    except (CaseError, CommandError) as err:
        print(f"casfsi: error: {err}", file=sys.stderr)
        return 2
    except CommandFailed as err:
        if args.json and err.summary is not None:
            write_json(args.json, err.summary)
        print(f"casfsi: failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:   # nothing interrupted is written; finished checkpoints stay
        ck = getattr(args, "checkpoint", None)
        print("casfsi: interrupted" + (f"; the finished steps are kept in {ck}: rerun the same "
                                       f"command to continue (static, frc: with --resume {ck})"
                                       if ck else ""), file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
