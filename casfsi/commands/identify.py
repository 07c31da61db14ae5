"""Identify design variables from measured natural frequencies (IPOPT, exact derivatives).

``casfsi identify CASE --data FILE [--design NAME[=LO:HI[:START]] ...] [--case-set KEY=VALUE]``:
one NLP with the design variables, the loaded static state and the mode shapes and
frequencies of the measured modes as unknowns (:mod:`casfsi.optimize.identify`); modes are
matched by their dominant coordinate (``label`` in the data file, e.g. ``"w2,0"``; modes whose
coordinate is not in the basis are skipped and listed). The summary adds
``"identification"``: fitted values, start values, measured / start / fitted frequencies,
95 % confidence intervals, identifiability (rank, singular values, unidentified parameters
and null directions), the independent check (continuation + eigensolver at the fit) and the
IPOPT history. ``--plot`` draws measured vs fitted frequencies and the design history.

Example (the modal-test graft, docs/physics.md §8.4, measured data packaged with casfsi)::

    casfsi identify dacron-modal --data dacron_modal_measured \\
        --design material.E_x=1e5:5e6 --design material.E_theta=1e6:3e7 \\
        --design material.G=5e4:1e7 --design structure.preload_Nx=0:200 --json id.json
"""
from __future__ import annotations

from ..verbosity import summary_line
from .common import Stopwatch, plot_after_json


def add_arguments(parser):
    from ._design_args import add_design_arguments
    parser.add_argument("--data", required=True, metavar="FILE",
                        help="measured modes (TOML or JSON: [[mode]] label, f_hz, zeta, sigma_hz;"
                             " sigma_rel), a file or packaged data by name "
                             "(dacron_modal_measured)")
    parser.add_argument("--regularization", type=float, default=1e-10,
                        help="weight of the pull towards the start design (1e-10)")
    add_design_arguments(parser)


def run(args) -> dict:
    from ._design_args import command_summary, parse_design, plot_identification
    from .common import system_from_args
    from ..data import data_path
    from ..optimize.identify import Identification, load_modal_data
    data = load_modal_data(data_path(args.data))
    with Stopwatch() as sw_build:
        case, system, p = system_from_args(args, design=parse_design(args.design))
    with Stopwatch() as sw:
        idf = Identification(system, data, p=p, regularization=args.regularization)
        idf.start()
        kw = {"tol": args.tol} if args.tol else {}
        res = idf.solve(max_iter=args.max_iter, **kw)
    _print(res)
    return command_summary(case, system, p, sw_build, sw, res, "identification",
                           {"data": str(args.data)}, plot_after_json(args, plot_identification),
                           args.plot,
                           "identification")


def _print(res):
    summary_line(f"IPOPT: {res.status} after {res.iterations} iterations ({res.wall_s:.2f} s)")
    for name, c in res.confidence.items():
        flag = "" if c["identified"] else "   (not identified by the data)"
        print(f"  {name:24s} {c['value']:.6g}  (start {res.design_start[name]:.6g}; "
              f"95% CI [{c['ci95'][0]:.4g}, {c['ci95'][1]:.4g}]){flag}")
    for f in res.frequencies:
        print(f"  {f['label']:8s} measured {f['measured_hz']:9.4f} Hz  start "
              f"{f['start_hz']:9.4f}  fitted {f['fitted_hz']:9.4f}  ({100 * f['relative_error']:+.3f} %)")
    for s in res.skipped:
        print(f"  skipped {s['label']} ({s['f_hz']} Hz): {s['reason']}")
    if res.sigma_assumed:
        print("  (uncertainty not stated in the data: 1 % of each frequency assumed)")
    print(f"  {res.identifiability['note']}")
    if res.message:
        print(res.message)
