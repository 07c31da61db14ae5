"""Benchmark: frequency response of a free-free chain of N Duffing oscillators.

x_i'' + 2ζ x_i' + x_i + α x_i³ + k Σ_{j=i±1, 1≤j≤N} (x_i − x_j) = F cos(Ωt) δ_{i1}

Started at Ω = --omega-from from rest, F ramped from 0 by continuation, then Ω continued to
--omega-to with LP/BP/PD/TR detection (N = 2 has torus points for F ≳ 0.3, e.g. --N 2
--F 0.5 between Ω = 1.2 and 1.8; at F = 0.1 the response has no folds). The timing block reports the
one-time build (system + collocation kernels, C compiled and cached) and the CPU time per
continuation step.

    python -m studies.benchmarks.chain --N 10 --ntst 20 --json out/chain10.json
"""
from __future__ import annotations

import time

from ._common import CurveOptionError, run_frequency_response, Stopwatch, add_curve_options, base_parser, chain, \
    check_curve_options, report, report_curves, run_curves, settings_from_args, steps_of, \
    summary, write_json


def parser():
    ap = base_parser(__doc__.splitlines()[0], zeta=0.05, F=0.1, alpha=1.0, omega_from=0.5,
                     omega_to=2.5, ntst=20, ncol=4, ds_max=0.05)
    ap.add_argument("--N", type=int, default=2, help="number of masses")
    ap.add_argument("--k", type=float, default=0.5, help="coupling stiffness k")
    # --- invariant tori (casfsi.continuation.torus) ---
    ap.add_argument("--torus", action="store_true",
                    help="continue the quasi-periodic torus from each TR point of the Ω branch")
    ap.add_argument("--torus-harmonics", type=int, default=12,
                    help="Fourier harmonics K of the invariant circle (with --torus)")
    ap.add_argument("--torus-steps", type=int, default=100,
                    help="continuation steps per torus branch (with --torus)")
    return add_curve_options(ap)


def run(args) -> dict:
    """Run the benchmark described by parsed ``args``; returns the JSON summary."""
    t0 = time.perf_counter()
    system = chain(args.N, zeta=args.zeta, alpha=args.alpha, F=args.F,
                   Omega=args.omega_from, k=args.k)
    build_sys = time.perf_counter() - t0
    check_curve_options(args, system)
    fr, timer = run_frequency_response(system, args)
    out = summary(f"chain{args.N}", system, args, {"main": fr.branch, "ramp": fr.ramp},
                  build_sys + timer.build.wall_s, timer, steps_of(fr.branch, fr.ramp))
    out["timing"]["build_system_s"] = build_sys
    out["timing"]["build_collocation_s"] = timer.build.wall_s
    if args.torus:
        out["tori"] = tori_from_tr_points(fr.branch, args)
    out["curves"], curve_timing = run_curves(fr.branch, fr.problem, args)
    if curve_timing:
        out["timing"]["curve"] = curve_timing
    return out


def tori_from_tr_points(branch, args) -> list:
    """The benchmark ``"tori"`` list: one torus branch per TR point of ``branch``
    (:func:`casfsi.continuation.torus.continue_torus`, the branch's Ω bounds)."""
    from casfsi.continuation.torus import continue_torus, torus_summary
    entries = []
    lo, hi = sorted((args.omega_from, args.omega_to))
    for sp in branch.of_kind("TR"):
        eps = 1e-3 * max(max(sp.point.record.get("amplitude", {}).values(), default=0.0), 1e-3)
        settings = settings_from_args(args, ds=eps, ds_min=1e-4 * eps, ds_max=args.ds_max,
                                      max_steps=args.torus_steps,
                                      newton_tol=max(args.tol, 1e-8), newton_max_iter=12,
                                      progress=False, lam_min=lo, lam_max=hi)
        with Stopwatch() as timer:
            tb = continue_torus(branch, sp, settings, harmonics=args.torus_harmonics,
                                amplitude0=eps)
        entry = torus_summary(tb)
        entry["timing"].update(wall_s=timer.wall_s, cpu_s=timer.cpu_s)
        entries.append(entry)
        if not args.quiet:
            print(f"torus from TR at Omega={sp.lam:.6g}: {len(tb)} circles, {tb.status}: "
                  f"{tb.message}", flush=True)
    return entries


def main(argv=None):
    ap = parser()
    args = ap.parse_args(argv)
    try:
        out = run(args)
    except CurveOptionError as err:
        ap.error(str(err))
    write_json(args.json, out)
    report(f"chain N={args.N}", out)
    report_curves(out["curves"], out["timing"].get("curve", {}))
    return out


if __name__ == "__main__":
    main()
