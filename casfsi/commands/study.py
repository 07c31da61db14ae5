"""Run a reference study from studies/ (``python -m studies.<name>`` does the same).

``casfsi study NAME [--full] [--out-dir DIR]`` imports ``studies.<NAME>``, calls its
``run(quick=..., out_dir=...)`` and writes the returned summary to ``--json PATH`` or, by
default, ``DIR/<NAME>.json``. ``casfsi study --list`` lists the available studies.

The default is the study's quick run (reduced bases, coarse settings: minutes; what the test
suite checks); ``--full`` runs the complete reproduction (the reference bases and settings:
tens of minutes to hours, the page of each study in ``docs/studies/`` gives its timing).
``--quick`` is accepted and is the default. ``python -m studies.<NAME>`` keeps its own
convention (complete run unless ``--quick``).
"""
from __future__ import annotations

import importlib
import pkgutil

import inspect

from ..verbosity import summary_line
from .common import (CommandError, check_output_dir, check_set_names, parse_case_set,
                     parse_set, write_json)

CASE_ARGUMENT = "none"
FIGURE = False  # a study writes its own figures into --out-dir
SET_PARAMETERS = "run"  # --set/--case-set: overrides of the study's case, applied in run()


def add_arguments(parser):
    parser.add_argument("name", metavar="NAME", nargs="?", help="study module in studies/")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true",
                      help="small, fast version of the study (the default)")
    size.add_argument("--full", action="store_true",
                      help="complete reproduction: reference bases and settings (slow; the "
                           "study's page in docs/studies/ gives its timing)")
    parser.add_argument("--out-dir", default="out/studies", metavar="DIR",
                        help="folder for the study's outputs (default: out/studies)")
    parser.add_argument("--list", action="store_true", help="list the available studies")
    parser.add_argument("--resume", action="store_true",
                        help="reuse the sections an interrupted run of the same study and "
                             "settings stored in OUT_DIR/stages (studies with a stage cache)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a runtime parameter of the study's case (its CASE, "
                             "e.g. flow.U=0.2 for plate_pulsatile; repeatable); studies whose "
                             "run() takes a case (model=) only")
    parser.add_argument("--case-set", action="append", default=None, metavar="KEY=VALUE",
                        help="override any dotted key of the study's case file before its "
                             "model is built (TOML literal); repeatable")


def available_studies() -> list[str]:
    """Names of the modules of the ``studies`` package (empty if it is not importable)."""
    try:
        pkg = importlib.import_module("studies")
    except ImportError:
        return []
    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


def _resumable() -> list[str]:
    """The studies whose run() takes ``resume`` (a stage cache in OUT_DIR/stages)."""
    import inspect
    out = []
    for name in available_studies():
        try:
            fun = getattr(importlib.import_module(f"studies.{name}"), "run", None)
        except Exception:   # noqa: BLE001 - a study that does not import is not listed
            continue
        if callable(fun) and "resume" in inspect.signature(fun).parameters:
            out.append(name)
    return out


def run(args) -> dict:
    if args.list or not args.name:
        names = available_studies()
        print("\n".join(names) if names else "no studies available")
        if not args.list:
            raise CommandError("study: give a study NAME; available: " + ", ".join(names))
        return {"studies": names}
    name = args.name.replace("-", "_")
    try:
        module = importlib.import_module(f"studies.{name}")
    except ModuleNotFoundError as err:
        if err.name not in ("studies", f"studies.{name}"):
            raise
        raise CommandError(f"study {args.name!r}: not found; available: "
                           f"{available_studies()}") from None
    if not callable(getattr(module, "run", None)):
        raise CommandError(f"study {args.name!r}: studies.{name} has no run(quick, out_dir)")
    out_dir = check_output_dir(args.out_dir, "--out-dir")
    if args.json is None:  # the default summary path, checked before the run
        from .common import check_output_file
        check_output_file(out_dir / f"{name}.json", "--out-dir")
    kwargs = _case_overrides(args, module, name)
    quick = not args.full
    print(f"study {name}: " + ("quick run (reduced bases, coarse settings; --full for the "
                               "complete reproduction)" if quick else "complete reproduction"))
    if getattr(args, "resume", False):
        import inspect
        if "resume" not in inspect.signature(module.run).parameters:
            raise CommandError(f"--resume: study {name} has no stage cache (studies with one: "
                               f"{', '.join(_resumable())})")
        kwargs["resume"] = True
    summary = module.run(quick=quick, out_dir=out_dir, **kwargs)
    if args.json is None:
        path = write_json(out_dir / f"{name}.json", summary)
        summary_line(f"study {name}: summary written to {path}")
    return summary


def _case_overrides(args, module, name) -> dict:
    """``{"model": case}``: the study's case (``studies.<NAME>.CASE``) with ``--case-set``
    and ``--set`` applied, for a study whose ``run()`` takes ``model=``; ``{}`` without
    overrides; a CommandError naming the study when it takes no case."""
    values, case_set = parse_set(args.set), parse_case_set(args.case_set)
    if not values and not case_set:
        return {}
    takes = "model" in inspect.signature(module.run).parameters
    if not (takes and isinstance(getattr(module, "CASE", None), str)):
        raise CommandError(f"study {name}: --set/--case-set: this study fixes its own cases "
                           f"(its run() takes no model=); studies that take them: "
                           f"{', '.join(_studies_with_case()) or 'none'}")
    from ..case import load_case
    case = load_case(module.CASE)
    if case_set:
        case = case.with_overrides(case_set)
    check_set_names(case, values)
    return {"model": case.with_overrides(values)}


def _studies_with_case() -> list[str]:
    out = []
    for n in available_studies():
        try:
            mod = importlib.import_module(f"studies.{n}")
        except Exception:   # a broken study is reported when it is run
            continue
        if callable(getattr(mod, "run", None)) and isinstance(getattr(mod, "CASE", None), str) \
                and "model" in inspect.signature(mod.run).parameters:
            out.append(n)
    return out
