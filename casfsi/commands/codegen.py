"""Write standalone C for a case's System (and, with --auto, an AUTO-07p equations file).

``casfsi codegen CASE --out DIR [--auto] [--name NAME]``: ``DIR/NAME.c``, ``NAME.h`` (CasADi
generated f and ∂f/∂x, no CasADi needed to build), ``NAME_model.h`` (states, parameters and
defaults, calling convention); with ``--auto``: ``NAME_auto.c`` (autonomous form + a plain
wrapper), ``NAME.f90`` (AUTO-07p FUNC/STPNT/BCND/ICND/FOPT/PVLS, FUNC calling the C through
ISO_C_BINDING) and ``c.NAME``. See :mod:`casfsi.model.export`.
"""
from __future__ import annotations

import argparse
import re

from .common import Stopwatch, output_dir, system_from_args, timing

FIGURE = False  # no --plot option


def add_arguments(parser):
    parser.add_argument("--out", required=True, type=output_dir,
                        help="output directory (created if missing)")
    parser.add_argument("--auto", action="store_true", help="also write the AUTO-07p files")
    parser.add_argument("--name", default=None, type=c_identifier,
                        help="base name of the files and C functions (default: the case's)")


def c_identifier(text) -> str:
    """argparse type: a C identifier (the files' base name and the generated C symbols)."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", text):
        raise argparse.ArgumentTypeError(f"must be a C identifier (letters, digits, _; not "
                                         f"starting with a digit), got {text!r}")
    return text


def run(args) -> dict:
    from ..model.export import export_auto, export_c
    with Stopwatch() as sw_build:
        case, system, p = system_from_args(args)
    with Stopwatch() as sw:
        files = export_c(system, args.out, args.name)
        if args.auto:
            files.update(export_auto(system, args.out, args.name))
    for k, v in files.items():
        print(f"  {k:10s} {v}")
    return {"case": case.name, "parameters": dict(zip(system.param_names, map(float, p))),
            "n_states": system.n_states, "files": {k: str(v) for k, v in files.items()},
            "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                             wall_s=sw.wall_s, cpu_s=sw.cpu_s),
            "special_points": []}
