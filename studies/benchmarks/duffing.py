"""Benchmark: frequency response of the Duffing oscillator x'' + 2ζx' + x + αx³ = F cos Ωt.

Started at Ω = --omega-from from rest (x = 0), F ramped from 0 by continuation, then Ω
continued to --omega-to with LP/BP/PD/TR detection. Defaults ζ = 0.05, α = 1, F = 0.1,
Ω from 0.5 to 2 (hardening: two folds near Ω ≈ 1.16 and 1.23).

    python -m studies.benchmarks.duffing --json out/duffing.json
    python -m studies.benchmarks.duffing --curve LP --param2 F --to2 0.0   # fold curve, CPC
"""
from __future__ import annotations

import time

from ._common import CurveOptionError, add_curve_options, base_parser, check_curve_options, \
    oscillator, report, report_curves, run_curves, run_frequency_response, steps_of, summary, write_json


def parser():
    return add_curve_options(base_parser(__doc__.splitlines()[0], zeta=0.05, F=0.1, alpha=1.0,
                                         omega_from=0.5, omega_to=2.0, ntst=40, ncol=4,
                                         ds_max=0.05))


def run(args) -> dict:
    """Run with parsed ``args``; returns the JSON summary."""
    t0 = time.perf_counter()
    system = oscillator("duffing", zeta=args.zeta, alpha=args.alpha, F=args.F,
                        Omega=args.omega_from)
    build = time.perf_counter() - t0
    check_curve_options(args, system)
    fr, timer = run_frequency_response(system, args)
    out = summary("duffing", system, args, {"main": fr.branch, "ramp": fr.ramp},
                  build + timer.build.wall_s, timer, steps_of(fr.branch, fr.ramp))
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
    report("duffing", out)
    report_curves(out["curves"], out["timing"].get("curve", {}))
    return out


if __name__ == "__main__":
    main()
