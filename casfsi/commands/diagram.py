r"""Automatic bifurcation diagram of a case: a branch and every branch switched from it.

``casfsi diagram CASE --param NAME --from A --to B --depth K [--kinds BP,PD[,TR,HB]]
[--amplitude-param P] [--ntst N] [--ncol M] [--ds-max DS] [--max-steps S] [--tol TOL]
[--max-branches N] [--save PATH] [--inplane ...] [--case-set KEY=VALUE]``: a forced
(pulsatile) case is followed as in ``casfsi frc`` (the pulsation amplitude ramped from 0 at
NAME = A, then NAME from A to B, periodic orbits by collocation); an unforced case as in
``casfsi static`` (equilibria from the static state). At every special point of the kinds
``--kinds`` (default BP,PD; TR adds the quasi-periodic tori, slow; HB the periodic orbits of
Hopf points of equilibria) the emanating branch is followed, recursively, up to K switchings
(``casfsi.continuation.diagram.diagram``). The JSON summary lists every branch (parent, depth,
the point it started from, status) and every special point once; ``--save`` writes the tree
(all branches, lossless) to one ``.npz`` file, read back with
``BifurcationDiagram.load``; ``--plot`` draws one figure (a colour per depth)::

    casfsi diagram plate-pulsatile --inplane quasi-static \
        --case-set pressure.gradient_load=false --set flow.U=6.806 --set flow.ratio=0.03 \
        --param flow.Omega --from 8.3 --to 5.2 --ntst 80 --depth 1 --json diagram.json

(79 s CPU here, 143 steps: the PD points at Ω = 7.3092 and 6.3334 rad/s of ``casfsi frc``
and the two period-2 branches started there, both ending with status ``min_step`` near
Ω = 8.285 rad/s; the message of each branch says which option to change.)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..verbosity import summary_line
from .common import (CommandError, CommandFailed, Stopwatch, add_model_arguments,
                     draw_figure, int_range, positive_float, positive_int,
                     show_progress, timing)
from .common import check_parameter
from .frc import (add_response_arguments, add_step_arguments, amplitude_param, branch_settings,
                  mesh_defaults, rest_state, response_system)


def add_arguments(parser):
    add_response_arguments(parser)
    parser.add_argument("--depth", type=int_range(0), default=2,
                        help="switchings from the first branch, >= 0 (default 2)")
    parser.add_argument("--kinds", default="BP,PD",
                        help="comma-separated kinds switched at: BP, PD, TR (tori, slow), HB "
                             "(default BP,PD)")
    parser.add_argument("--ntst", type=int_range(2), default=None,
                        help="collocation mesh intervals, >= 2 (default: the case's "
                             "[continuation] ntst, else 40)")
    parser.add_argument("--ncol", type=int_range(2, 7), default=None,
                        help="collocation points per interval, 2..7 (default 4)")
    add_step_arguments(parser)
    parser.add_argument("--max-steps", type=positive_int, default=None,
                        help="continuation steps per branch (default 1000)")
    parser.add_argument("--tol", type=positive_float, default=1e-6,
                        help="parameter tolerance identifying a re-detected special point "
                             "(units of --param, relative above 1; default 1e-6)")
    parser.add_argument("--max-branches", type=positive_int, default=50,
                        help="stop switching beyond this many branches (default 50)")
    parser.add_argument("--save", type=Path, default=None, metavar="PATH",
                        help="write the whole tree of branches to this .npz file")
    parser.add_argument("--progress", action="store_true",
                        help="print progress lines (also with --verbose; never with --quiet)")
    add_model_arguments(parser)  # --case-set, --inplane (as in casfsi frc)


def _kinds(text: str) -> tuple:
    from ..continuation.diagram import SWITCHABLE
    kinds = tuple(k.strip().upper() for k in str(text).split(",") if k.strip())
    bad = [k for k in kinds if k not in SWITCHABLE]
    if not kinds or bad:
        raise CommandError(f"--kinds {text}: expected a comma-separated list of "
                           f"{sorted(SWITCHABLE)}")
    return kinds


def _unit(name: str, system) -> str:
    """Unit of the continuation parameter for labels: rad/s for a forcing frequency of a case,
    m/s for a flow speed, else the case's declared unit or "-"."""
    units = (getattr(system, "meta", None) or {}).get("units", {}) or {}
    if name in units:
        return str(units[name])
    if system.case is not None:
        if name == system.forcing_parameter:
            return "rad/s"
        if name == "flow.U":
            return "m/s"
    return "-"


def run(args) -> dict:
    from ..continuation.diagram import diagram
    with Stopwatch() as sw_build:
        case, system, p = response_system(args)
    check_parameter(system, args.param)
    if args.lam_from == args.lam_to:
        raise CommandError("--from and --to are equal")
    kinds = _kinds(args.kinds)
    mesh_defaults(args, getattr(case, "continuation", None) or {})
    settings = branch_settings(args, show_progress(args, default=False))
    kw = {}
    if system.is_forced:
        if args.param == system.forcing_parameter and min(args.lam_from, args.lam_to) <= 0.0:
            raise CommandError(f"--from {args.lam_from:g} --to {args.lam_to:g}: the forcing "
                               f"frequency {args.param} must stay > 0 (rad/s)")
        amp = amplitude_param(args, system)
        kw = dict(amplitude_param=amp, x_rest=rest_state(system, p, amp), ntst=args.ntst,
                  ncol=args.ncol)
    else:
        from ..analysis.modes import static_state
        p0 = p.copy()
        p0[system.param_index(args.param)] = args.lam_from
        st = static_state(system, p0) if system.case is not None else None
        x0 = np.zeros(system.n_states) if st is None else \
            np.concatenate([st.q, np.zeros(system.n_states - st.q.size)])
        kw = dict(x0=x0)
    with Stopwatch() as sw:
        try:
            d = diagram(system, args.param, (args.lam_from, args.lam_to), depth=args.depth,
                        kinds=kinds, settings=settings, params=p, tol=args.tol,
                        max_branches=args.max_branches, units=_unit(args.param, system), **kw)
        except RuntimeError as err:
            raise CommandFailed(str(err), {"case": getattr(case, "name", system.name),
                                           "status": "no_start", "message": str(err)}) from err
    steps = sum(n.branch.timing.get("steps", 0) for n in d.nodes)
    out = {"case": getattr(case, "name", system.name),
           "parameters": dict(zip(system.param_names, map(float, p))),
           "n_states": system.n_states,
           "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                            wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=steps),
           **d.summary()}
    out["status"] = d.nodes[0].branch.status
    if args.save:
        out["saved"] = str(d.save(args.save))
    draw_figure(args, out, lambda path: _save_figure(d, path))
    kinds_found = [(sp["kind"], round(sp["value"], 8)) for sp in out["special_points"]]
    summary_line(f"{args.param}: {args.lam_from:g} -> {args.lam_to:g}, depth {args.depth}: "
          f"{len(d.nodes)} branches; special points {kinds_found}"
          + (f"; {len(d.failures)} switch(es) failed" if d.failures else ""))
    return out


def _save_figure(d, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..plotting import save_figure
    ax = d.plot()
    save_figure(ax.figure, path)
    plt.close(ax.figure)
