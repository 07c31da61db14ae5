"""Benchmark: period-doubling cascade of the twin-well oscillator x'' + 2ζx' − x + x³ = F cos Ωt.

Started at Ω = --omega-from in the right well at rest (x = +1), F ramped from 0, then Ω
continued towards --omega-to; at the first PD point of each branch the period-doubled branch
(period 2^level · 2π/Ω, on a doubled mesh) is followed up to its own first PD, --levels
times. Defaults ζ = 0.05,
F = 0.1, Ω from 1.6 down to 0.4.

    python -m studies.benchmarks.twin_well --levels 3 --json out/twin_well.json
"""
from __future__ import annotations

import dataclasses
import time

from casfsi.continuation.branch import PointKind
from casfsi.continuation.periodic import live_problem, switch_period_doubling

from ._common import CurveOptionError, Stopwatch, add_curve_options, base_parser, \
    check_curve_options, oscillator, report, report_curves, run_curves, run_frequency_response, settings_from_args, \
    steps_of, summary, write_json


def parser():
    ap = base_parser(__doc__.splitlines()[0], zeta=0.05, F=0.1, alpha=1.0, omega_from=1.6,
                     omega_to=0.4, ntst=40, ncol=4, ds_max=0.05)
    ap.add_argument("--levels", type=int, default=3, help="period doublings to follow")
    return add_curve_options(ap)


def run(args) -> dict:
    """Run with parsed ``args``; returns the JSON summary."""
    if args.levels < 0:
        raise ValueError(f"--levels must be >= 0, got {args.levels}")
    t0 = time.perf_counter()
    system = oscillator("twin_well", zeta=args.zeta, alpha=args.alpha, F=args.F,
                        Omega=args.omega_from)
    build = time.perf_counter() - t0
    check_curve_options(args, system)
    fr, t_main = run_frequency_response(system, args, x_rest=[1.0, 0.0])
    branches = {"ramp": fr.ramp, "main": fr.branch}
    lo, hi = sorted([args.omega_from, args.omega_to])
    # each period-doubled branch is followed up to its own first PD (the next level)
    st = dataclasses.replace(settings_from_args(args), lam_min=lo, lam_max=hi,
                             stop_at=frozenset({PointKind.PD}))
    current, problem = fr.branch, fr.problem
    cascade = []
    with Stopwatch() as t_sw:
        for level in range(1, args.levels + 1):
            pds = [sp for sp in current.special if sp.kind is PointKind.PD] if current else []
            if not pds:
                cascade.append({"level": level, "status": "no PD point on the previous branch"})
                break
            new = switch_period_doubling(current, pds[0], st, problem=problem)
            branches[f"period{2 ** level}"] = new
            cascade.append({"level": level, "from_Omega": pds[0].point.lam,
                            "status": new.status, "points": len(new.points)})
            current, problem = new, live_problem(new)
    timer = Stopwatch()
    timer.wall_s, timer.cpu_s = t_main.wall_s + t_sw.wall_s, t_main.cpu_s + t_sw.cpu_s
    timer.steps_wall_s, timer.build = t_main.steps_wall_s + t_sw.wall_s, t_main.build
    out = summary("twin_well", system, args, branches, build + t_main.build.wall_s, timer,
                  steps_of(*branches.values()))
    out["cascade"] = cascade
    pd = sorted({round(sp["Omega"], 12) for sp in out["special_points"] if sp["kind"] == "PD"},
                reverse=args.omega_from > args.omega_to)
    out["pd_Omega"] = pd
    out["curves"], curve_timing = run_curves(fr.branch, fr.problem, args)
    if curve_timing:
        out["timing"]["curve"] = curve_timing
    return out


def main(argv=None):
    ap = parser()
    args = ap.parse_args(argv)
    try:
        out = run(args)
    except CurveOptionError as err:
        ap.error(str(err))
    write_json(args.json, out)
    report("twin_well", out)
    report_curves(out["curves"], out["timing"].get("curve", {}))
    print("PD at Omega =", ", ".join(f"{v:.8f}" for v in out["pd_Omega"]))
    return out


if __name__ == "__main__":
    main()
