"""The ``casfsi`` command line: ``casfsi CMD [CASE] [--set NAME=VALUE ...] [--json PATH]
[--plot PATH] [--quiet | --verbose]`` (and ``--case-set``/``--inplane`` where a model is built).

Subcommands are the modules of :mod:`casfsi.commands` (see its docstring for the contract);
a module that is missing or fails to import is listed as unavailable and does not break the
others. Bad input (:class:`~casfsi.case.CaseError`, :class:`~casfsi.commands.common.
CommandError`) is reported as ``casfsi: error: ...`` with exit status 2, without a traceback
(a summary the CommandError carries, what was computed before the error showed, is still
written to ``--json``);
a command that ran but failed raises ``CommandFailed`` (message, exit status 1, its summary
still written to ``--json``). Option values are validated when parsed (argument types of
:mod:`casfsi.commands.common`): a bad value, like an unknown option, is one line
``casfsi: error: CMD: argument --opt: ...`` with exit status 2, before anything is computed;
``--json`` and ``--plot`` are checked (folder created, target a regular file or absent) before
the run. Warnings raised during a run (e.g. :class:`~casfsi.case.CaseWarning` for an
implausible input) are printed as ``casfsi: warning: ...`` when they occur and listed under
``"warnings"`` in the JSON summary.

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
import warnings

from . import __version__
from .case import CaseError, CaseWarning
from . import verbosity
from .commands.common import (CommandError, CommandFailed, add_model_arguments,
                              add_verbosity_arguments, apply_set_parameters, figure_file,
                              output_file, summary_line, write_json)

COMMANDS = ("info", "modes", "static", "frc", "simulate", "poincare", "lyapunov", "codegen",
            "study")
_HELPERS = ("common", "schema")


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


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``casfsi: error: CMD: message`` (exit status 2)."""

    def error(self, message):
        where = self.prog.partition(" ")[2]
        self.exit(2, f"casfsi: error: {where + ': ' if where else ''}{message} "
                     f"(see {self.prog} --help)\n")


class _NoFigure(argparse.Action):
    """``--plot`` of a command that draws no figure (module ``FIGURE = False``): an error."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error("argument --plot: this command draws no figure")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with one subparser per available command (and stubs for the rest)."""
    parser = _Parser(
        prog="casfsi", description="Nonlinear dynamics and stability of plates and shells "
                                   "conveying pulsatile flow.")
    parser.add_argument("--version", action="version", version=f"casfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules, errors = discover_commands()
    for name, mod in modules.items():
        short, long = _doc(mod)
        p = sub.add_parser(name, help=short, description=long,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        case_argument = getattr(mod, "CASE_ARGUMENT", "required")
        _add_case(p, case_argument)
        mod.add_arguments(p)
        _add_common(p, case_argument, getattr(mod, "FIGURE", True),
                    getattr(mod, "MODEL", case_argument != "none"))
        p.set_defaults(_run=mod.run, _set_parameters=getattr(mod, "SET_PARAMETERS", None))
    for name, reason in errors.items():
        p = sub.add_parser(name, help=f"(not available: {reason})", add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(_unavailable=reason)
    return parser


def _add_case(p, case_argument: str):
    """The positional CASE and ``--set`` on the case's runtime parameters (before the
    command's own arguments, so that CASE is the first positional)."""
    if case_argument not in ("required", "optional", "none"):
        raise ValueError(f"CASE_ARGUMENT must be 'required', 'optional' or 'none', "
                         f"got {case_argument!r}")
    if case_argument != "none":
        p.add_argument("case", metavar="CASE", nargs=None if case_argument == "required" else "?",
                       help="case file (TOML) or packaged case name, e.g. plate-pulsatile; "
                            "example:NAME for a reference system (dynamics commands, frc)")
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="override a runtime parameter by its dotted name, e.g. "
                            "flow.U=0.2 (repeatable)")


def _has(p, option: str) -> bool:
    return option in p._option_string_actions


def _add_common(p, case_argument: str, figure: bool = True, model: bool = False):
    """The options every command has, added after its own (an option the command defines
    itself, with its own help, is kept): ``--set`` (commands without a CASE: the command's
    ``SET_PARAMETERS``, else an error listing none), ``--json``, ``--plot``, ``--quiet``,
    ``--verbose``, and ``--case-set``/``--inplane`` when the command builds a model."""
    if not _has(p, "--set"):
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="set a parameter of the command by name (repeatable); the valid "
                            "names are listed when a wrong one is given")
    if not _has(p, "--json"):
        p.add_argument("--json", metavar="PATH", type=output_file(),
                       help="write the JSON summary to PATH (keys: docs/json.md)")
    if _has(p, "--plot"):
        pass
    elif figure:
        p.add_argument("--plot", metavar="PATH", type=figure_file,
                       help="write a figure to PATH (.png, .pdf, .svg, ...)")
    else:  # the command draws nothing: --plot is an error, not silently ignored
        p.add_argument("--plot", nargs="?", action=_NoFigure, default=None,
                       help=argparse.SUPPRESS)
    add_verbosity_arguments(p)
    if model:
        add_model_arguments(p)


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 success, 1 failed, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # bad option (already reported), --help, --version
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    if hasattr(args, "_unavailable"):
        print(f"casfsi: error: command {args.command!r} is not available: {args._unavailable}",
              file=sys.stderr)
        return 2
    try:
        apply_set_parameters(args, args._set_parameters)
        check_output_paths(args)
        check_cache_dir()
    except CommandError as err:
        print(f"casfsi: error: {args.command}: {err}", file=sys.stderr)
        return 2
    collected: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("always", CaseWarning)
        warnings.showwarning = lambda message, *a, **k: _show_warning(message, collected)
        return _execute(args, collected)


#: The output files of a run by option (``--out`` of ``codegen`` is a folder, not a file).
_OUTPUT_FILES = ("json", "plot", "out")


def check_output_paths(args) -> None:
    """Before anything is computed: no two output files of the run are the same file, and
    none is the case file the run reads (which it would replace). The checkpoint file of
    ``static``/``frc`` (``--checkpoint PATH``, saved as ``PATH`` or ``PATH.npz``) is checked
    as an output (a directory, device or FIFO there is never replaced) and against the
    others. Raises CommandError naming the options."""
    from .commands.common import check_output_file
    outputs = []
    for name in _OUTPUT_FILES:
        value = getattr(args, name, None)
        if isinstance(value, (str, os.PathLike)) and not os.path.isdir(value):
            outputs.append((f"--{name}", str(value)))
    ck = getattr(args, "checkpoint", None)
    if args.command in ("static", "frc") and ck:
        if os.path.isdir(ck):
            raise CommandError(f"--checkpoint {ck}: is a directory; the checkpoint of "
                               f"{args.command} is one file, e.g. {os.path.join(ck, 'branch.npz')}")
        saved = ck if str(ck).endswith(".npz") else f"{ck}.npz"
        check_output_file(saved, "--checkpoint")
        outputs.append(("--checkpoint", saved))
    seen = {}
    for option, value in outputs:
        real = os.path.realpath(value)
        if real in seen:
            raise CommandError(f"{seen[real][0]} {seen[real][1]} and {option} {value}: the same "
                               f"file; give each output its own name")
        seen[real] = (option, value)
    case = getattr(args, "case", None)
    if isinstance(case, str) and os.path.isfile(case):
        real = os.path.realpath(case)
        if real in seen:
            option, value = seen[real]
            raise CommandError(f"{option} {value}: is the case file this run reads; it would "
                               f"be replaced: choose another name")


def check_cache_dir() -> None:
    """``CASFSI_CACHE`` (the compile cache, :mod:`casfsi.model.codegen`), when set, must be a
    folder or absent (it is created): a file there is a CommandError before any build."""
    path = os.environ.get("CASFSI_CACHE")
    if path and os.path.lexists(path) and not os.path.isdir(path):
        raise CommandError(f"CASFSI_CACHE={path}: exists and is not a directory (the compile "
                           f"cache is a folder); unset it or name a folder")


def _show_warning(message, collected: list):
    text = str(message).removeprefix("casfsi: ")
    if text not in collected:
        collected.append(text)
        print(f"casfsi: warning: {text}", file=sys.stderr)


def _with_warnings(summary, collected):
    if collected and isinstance(summary, dict):
        listed = summary.setdefault("warnings", [])
        listed.extend(w for w in collected if w not in listed)
    return summary


def _execute(args, collected) -> int:
    level = getattr(args, "verbosity", verbosity.NORMAL)
    with verbosity.using(level):
        status = _execute_run(args, collected)
    return status


def _execute_run(args, collected) -> int:
    try:
        summary = args._run(args)
        from .commands._units import add_units; add_units(summary, args)  # noqa: E702
        if verbosity.is_quiet() and not verbosity.summary_shown() and isinstance(summary, dict):
            summary_line(f"{args.command}: " + _status_text(summary))
        if args.json and summary is not None:
            write_json(args.json, _with_warnings(summary, collected))
    except (CaseError, CommandError) as err:
        if args.json and getattr(err, "summary", None) is not None:
            write_json(args.json, _with_warnings(err.summary, collected))
        print(f"casfsi: error: {err}", file=sys.stderr)
        return 2
    except CommandFailed as err:
        if args.json and err.summary is not None:
            write_json(args.json, _with_warnings(err.summary, collected))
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
    except OSError as err:   # the file system or the machine failed the run (disk full, ...)
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"casfsi: failed: {args.command}: {type(err).__name__}: {where}"
              f"{err.strerror or err}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"casfsi: failed: {args.command}: out of memory (MemoryError); a smaller basis "
              f"or CASFSI_MEMORY_LIMIT below the free memory refuses such builds before they "
              f"start", file=sys.stderr)
        return 1
    return 0


def _status_text(summary: dict) -> str:
    """The fallback summary line of a quiet run whose command printed none."""
    status = summary.get("status", "done")
    msg = summary.get("message")
    return f"status {status}" + (f" ({msg})" if msg else "")


if __name__ == "__main__":
    sys.exit(main())
