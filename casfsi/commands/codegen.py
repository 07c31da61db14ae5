"""Write standalone C for a case's System (and, with --auto, the AUTO-07p files).

``casfsi codegen CASE --out DIR [--auto] [--name NAME] [--inplane dynamic|quasi-static]
[--case-set KEY=VALUE] [--set NAME=VALUE] [--ntst N] [--ncol M]``: ``DIR/NAME.c``, ``NAME.h``
(CasADi generated f and ∂f/∂x, no CasADi needed to build), ``NAME_model.h`` (states, parameters
and defaults, calling convention); with ``--auto``: ``NAME_auto.c`` (autonomous form + a plain
wrapper), ``NAME.f90`` (AUTO-07p FUNC/STPNT/BCND/ICND/FOPT/PVLS, FUNC calling the C through
ISO_C_BINDING), ``c.NAME`` and, for a forced system, ``NAME.dat``: the forced periodic orbit at
the ``--set`` parameters (Ω > 0) by collocation on the ``--ntst`` × ``--ncol`` mesh, the start
from which ``c.NAME`` continues the orbit in Ω (``ICP = [PAR index of Ω, 11]``). The model is
built as by ``casfsi frc`` (``--inplane quasi-static``: plates without in-plane inertia;
``--case-set`` for build-time keys). Running AUTO-07p on the result: ``docs/auto07p.md`` and
:mod:`casfsi.analysis.export`.
"""
from __future__ import annotations

import argparse
import re

from .common import (CommandError, Stopwatch, add_model_arguments, int_range, output_dir,
                     timing)

FIGURE = False  # no --plot option


def add_arguments(parser):
    parser.add_argument("--out", required=True, type=output_dir,
                        help="output directory (created if missing)")
    parser.add_argument("--auto", action="store_true",
                        help="also write the AUTO-07p files (forced systems: with the start "
                             "orbit at the --set parameters, flow.Omega > 0)")
    parser.add_argument("--name", default=None, type=c_identifier,
                        help="base name of the files and C functions (default: the case's)")
    add_model_arguments(parser)  # --case-set, --inplane (as in casfsi frc)
    parser.add_argument("--ntst", type=int_range(2), default=40,
                        help="collocation mesh intervals of the AUTO start orbit and NTST (40)")
    parser.add_argument("--ncol", type=int_range(2, 7), default=4,
                        help="collocation points per interval, and NCOL (4)")
    parser.add_argument("--amplitude-param", default=None,
                        help="forcing amplitude ramped from 0 to its value to reach the start "
                             "orbit (default flow.ratio, or F; as casfsi frc)")


def c_identifier(text) -> str:
    """argparse type: a C identifier (the files' base name and the generated C symbols)."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", text):
        raise argparse.ArgumentTypeError(f"must be a C identifier (letters, digits, _; not "
                                         f"starting with a digit), got {text!r}")
    return text


def run(args) -> dict:
    from ..analysis.export import export_auto, export_c
    from .frc import amplitude_param, rest_state, response_system
    with Stopwatch() as sw_build:
        case, system, p = response_system(args)
    with Stopwatch() as sw:
        files = export_c(system, args.out, args.name)
        if args.auto:
            amp = None
            if system.is_forced:
                try:
                    amp = amplitude_param(args, system)
                except CommandError:
                    if args.amplitude_param is not None:
                        raise
            x_rest = rest_state(system, p, amp) if system.is_forced else None
            try:
                files.update(export_auto(system, args.out, args.name, p, ntst=args.ntst,
                                         ncol=args.ncol, x_rest=x_rest, amplitude_param=amp))
            except ValueError as err:
                raise CommandError(f"codegen --auto: {err}") from None
    for k, v in files.items():
        print(f"  {k:12s} {v}")
    return {"case": case.name if case is not None else args.case, "parameters": dict(zip(system.param_names, map(float, p))),
            "n_states": system.n_states, "files": {k: str(v) for k, v in files.items()},
            "inplane": system.meta.get("inplane", args.inplane),
            "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                             wall_s=sw.wall_s, cpu_s=sw.cpu_s),
            "special_points": []}
