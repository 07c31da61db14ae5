"""Benchmark: parametrically excited Duffing x'' + 2ζx' + (1 + ε cos Ωt) x + αx³ = F cos Ωt.

With F = 0 (default) the trivial orbit x = 0 is followed in Ω from --omega-from (at rest) to
--omega-to; its PD points (a multiplier through −1: the principal parametric resonance
tongue near Ω ≈ 2) and BP points (+1: the tongue near Ω ≈ 1) are located, then the
period-doubled branch from the first PD and the bifurcating branch from the first BP are
followed. Defaults ζ = 0.05, ε = 0.8, α = 1, Ω from 0.7 to 2.6.

    python -m studies.benchmarks.mathieu_duffing --json out/mathieu_duffing.json
    python -m studies.benchmarks.mathieu_duffing --curve PD --param2 eps --to2 0.1  # tongue
"""
from __future__ import annotations

import dataclasses
import time

from casfsi.continuation.branch import PointKind
from casfsi.continuation.periodic import switch

from ._common import CurveOptionError, Stopwatch, add_curve_options, base_parser, \
    check_curve_options, oscillator, report, report_curves, run_curves, run_frequency_response, settings_from_args, \
    steps_of, summary, write_json


def parser():
    ap = base_parser(__doc__.splitlines()[0], zeta=0.05, F=0.0, alpha=1.0, omega_from=0.7,
                     omega_to=2.6, ntst=40, ncol=4, ds_max=0.05)
    ap.add_argument("--eps", type=float, default=0.8, help="parametric excitation ε")
    ap.add_argument("--switch-steps", type=int, default=200,
                    help="steps on each switched branch")
    return add_curve_options(ap)


def run(args) -> dict:
    """Run with parsed ``args``; returns the JSON summary."""
    t0 = time.perf_counter()
    system = oscillator("mathieu_duffing", zeta=args.zeta, alpha=args.alpha, F=args.F,
                        Omega=args.omega_from, eps=args.eps)
    build = time.perf_counter() - t0
    check_curve_options(args, system)
    fr, t_main = run_frequency_response(system, args)
    branches = {"ramp": fr.ramp, "main": fr.branch}
    lo, hi = sorted([args.omega_from, args.omega_to])
    st = dataclasses.replace(settings_from_args(args), lam_min=lo, lam_max=hi,
                             max_steps=args.switch_steps)
    switched = []
    with Stopwatch() as t_sw:
        for kind in (PointKind.PD, PointKind.BP):
            sps = [sp for sp in (fr.branch.special if fr.branch else []) if sp.kind is kind]
            if not sps:
                switched.append({"from": kind.value, "status": "no such point"})
                continue
            new = switch(fr.branch, sps[0], st, problem=fr.problem)
            branches[f"from_{kind.value}"] = new
            switched.append({"from": kind.value, "Omega": sps[0].point.lam,
                             "status": new.status, "points": len(new.points)})
    timer = Stopwatch()
    timer.wall_s, timer.cpu_s = t_main.wall_s + t_sw.wall_s, t_main.cpu_s + t_sw.cpu_s
    timer.steps_wall_s, timer.build = t_main.steps_wall_s + t_sw.wall_s, t_main.build
    out = summary("mathieu_duffing", system, args, branches, build + t_main.build.wall_s, timer,
                  steps_of(*branches.values()))
    out["switched"] = switched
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
    report("mathieu_duffing", out)
    report_curves(out["curves"], out["timing"].get("curve", {}))
    return out


if __name__ == "__main__":
    main()
