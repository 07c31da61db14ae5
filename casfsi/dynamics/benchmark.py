"""Integration benchmark: casfsi (CVODES through CasADi, compiled) vs scipy ``solve_ivp``.

The 50-mass Duffing chain x_i'' + 2ζx_i' + x_i + x_i³ + k Σ_{j=i±1}(x_i − x_j) = F cos(Ωt) δ_{i1}
(ζ = 0.05, F = 0.1, k = 0.5, Ω = 1) over 200 forcing periods from rest, both with BDF, the same
tolerances and the exact sparse Jacobian of the same System (scipy gets ``System.f`` and the
compiled ``jac_x`` as a ``scipy.sparse.csc_matrix``). Accuracy is measured against a casfsi
run at 1e-12. ``--case NAME`` runs a plate or shell case instead of the chain (from rest,
its default parameters), e.g. the 51-dof shell ``shell-isotropic``.

    python -m casfsi.dynamics.benchmark --json out/chain_integration.json [--periods 200]
    python -m casfsi.dynamics.benchmark --case shell-isotropic --periods 20 --repeats 1
    python -m casfsi.dynamics.benchmark --case shell-isotropic --transient 1 --periods 2

The last form measures the steady cost per period (both solvers start from the state after
one period; the start from rest costs the shell ~3 steady periods). Measured (51-dof shell,
rtol 1e-8, atol 1e-10, CVODES BDF ≤ 3, medians of 3, load ≈ 15 on 2 cores): 2 steady periods
casfsi 0.68 s CPU (2038 steps, 2252 f, 130 ∂f/∂x and factorizations; f 0.54 s, ∂f/∂x 0.13 s
inside CVODES) against scipy BDF 9.5 s (5007 steps, 12935 f, 489 ∂f/∂x, 1600 factorizations;
f 5.7 s, ∂f/∂x 0.86 s from Python): 14×; 6 steady periods (one run each) 2.05 s against
25.1 s (12.2×; scipy 15927 steps, 40946 f, 1563 ∂f/∂x, 5110 factorizations); the first period
from rest 2.0 s against 13.0 s (6.4×). 200 periods from rest, casfsi run: 77 s CPU (213k steps,
234k f, 12.7k ∂f/∂x; f 59 s, ∂f/∂x 13 s); scipy extrapolated (first period + 199 steady ones):
≈ 845 s, i.e. ≈ 11×.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from .examples import chain
from .integrate import IntegratorSettings, simulate


def _median_run(fn, repeats: int):
    """Run ``fn()`` ``repeats`` times; (last result, median wall s, median CPU s, all CPU s)."""
    walls, cpus, out = [], [], None
    for _ in range(max(1, int(repeats))):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return out, float(np.median(walls)), float(np.median(cpus)), cpus


def per_call_overhead(system, calls: int | None = None) -> dict:
    """CPU cost of one call of the compiled f and ∂f/∂x from Python (µs), at a small state.

    This is what scipy pays per evaluation (argument conversion, the CasADi call of the
    compiled code, the result array; ∂f/∂x as a scipy sparse matrix); CVODES calls the same
    compiled code from C without the conversions. ``calls`` default: about 0.5 s of CPU each."""
    x = np.zeros(system.n_states) + 1e-3 * float(getattr(system, "state_scale", 1.0))
    p = system.defaults
    jac = system.functions["jac_x"]

    def per_call(fn, n):
        fn()
        if n is None:           # calibrate: ~0.5 s CPU
            c0 = time.process_time()
            fn()
            n = int(np.clip(0.5 / max(time.process_time() - c0, 1e-6), 20, 20000))
        c0 = time.process_time()
        for _ in range(n):
            fn()
        return 1e6 * (time.process_time() - c0) / n, n

    f_us, nf = per_call(lambda: system.f(0.0, x, p), calls)
    j_us, nj = per_call(lambda: jac(0.0, x, p).sparse(), calls)
    return {"f_us": f_us, "dfdx_sparse_us": j_us, "calls": nf, "jac_calls": nj,
            "jac_nnz": int(jac.sparsity_out(0).nnz())}


def run(n_masses: int = 50, periods: float = 200.0, rtol: float = 1e-8, atol: float = 1e-10,
        samples_per_period: int = 16, scipy: bool = True, reference: bool = True,
        repeats: int = 3, case: str | None = None, max_order: int | None = None,
        transient: float = 0.0, options: dict | None = None) -> dict:
    """Time both integrators on the chain (or on ``case``, a plate or shell case name or
    path: :meth:`casfsi.System.from_case`, from rest); returns a JSON-ready summary.
    ``max_order``: CVODES' maximum BDF order (default: the system's, 3 for the shells, else 5;
    scipy's BDF has no such option: its order stays ≤ 5). ``transient``: forcing periods integrated first from rest (casfsi,
    rtol 1e-11, not timed); both solvers then start from that state at that time, so the
    timed horizon measures the steady cost per period rather than the start from rest (the
    51-dof shell spends 5.8k of its first 2 periods' 6.9k CVODES steps in the first one).
    ``options``: further :class:`IntegratorSettings` fields for casfsi (e.g.
    ``{"nonlin_conv_coeff": 0.3}``).

    Bookkeeping: both solvers are timed only after every build (the System's C code and the
    CVODES integrator are built before the clock starts; scipy needs no build); each run is
    repeated ``repeats`` times and the median wall and CPU times are reported (all CPU times
    listed under ``cpu_runs_s``). ``steps`` are integrator steps (CVODES ``nsteps``; scipy:
    the accepted steps of the dense solution, not the output samples); ``rhs_evals`` and
    ``lin_setups`` (Newton-matrix factorizations: CVODES ``nlinsetups``, scipy ``nlu``) are
    counted for both. Both get the same sparse Jacobian of the same System (scipy as a
    ``scipy.sparse.csc_matrix``, so its BDF factorizes with SuperLU like CVODES' sparse
    solver does). The per-call Python overhead scipy pays is reported in ``per_call``.
    """
    from scipy.integrate import solve_ivp
    t0 = time.perf_counter()
    if case is None:
        s = chain(n_masses)
    else:
        from .. import System
        import casfsi.model.from_case  # noqa: F401  (registers System.from_case)
        s = System.from_case(case)
    build_sys = time.perf_counter() - t0
    st = IntegratorSettings(method="bdf", rtol=rtol, atol=atol, max_order=max_order,
                            **(options or {}))
    x0, t0 = np.zeros(s.n_states), 0.0
    if transient > 0:
        pre = simulate(s, x0, periods=transient, samples_per_period=1,
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-13, max_order=3))
        x0, t0 = pre.final, float(pre.t[-1])
    first = simulate(s, x0, t0=t0, periods=min(periods, 1), samples_per_period=1,
                     settings=st)  # builds the integrator
    build_int = first.timing["build_s"] - s.build_s
    tr, wall, cpu, cpus = _median_run(
        lambda: simulate(s, x0, t0=t0, periods=periods, samples_per_period=samples_per_period,
                         settings=st), repeats)
    ours = {"wall_s": wall, "cpu_s": cpu, "cpu_runs_s": cpus, "steps": tr.stats["steps"],
            "rhs_evals": tr.stats["rhs_evals"], "lin_setups": tr.stats["jac_evals"],
            "jac_evals": tr.stats.get("jac_calls", tr.stats["jac_evals"]),
            "newton_iters": tr.stats["newton_iters"],
            "error_test_fails": tr.stats["error_test_fails"],
            "f_cpu_s": tr.stats.get("f_cpu_s"), "jac_cpu_s": tr.stats.get("jac_cpu_s"),
            "status": tr.status}
    out = {"case": f"chain{n_masses}" if case is None else str(case),
           "parameters": dict(tr.params), "n_states": s.n_states,
           "periods": periods, "tolerances": {"rtol": rtol, "atol": atol}, "repeats": repeats,
           "max_order": tr.settings.get("max_order"), "transient_periods": transient, "options": options or {},
           "timing": {"build_s": build_sys + build_int, "build_system_s": build_sys,
                      "build_integrator_s": build_int, "wall_s": ours["wall_s"],
                      "cpu_s": ours["cpu_s"], "steps": ours["steps"],
                      "cpu_per_step_s": ours["cpu_s"] / max(1, ours["steps"])},
           "casfsi": ours, "per_call": per_call_overhead(s)}
    # what CVODES spends in the model (estimate: its counts times the per-call cost from
    # Python, an upper bound of the compiled code's own cost)
    pc = out["per_call"]
    ours["f_cpu_est_s"] = ours["rhs_evals"] * pc["f_us"] * 1e-6
    ours["jac_cpu_est_s"] = ours["jac_evals"] * pc["dfdx_sparse_us"] * 1e-6
    ref = None
    if reference:
        # Adams (non-stiff) for the chain; BDF ≤ 3 for the cases: Adams is stability-bound
        # by the shells' fast modes
        ref_st = IntegratorSettings(method="adams", rtol=1e-12, atol=1e-14) if case is None \
            else IntegratorSettings(rtol=1e-12, atol=1e-14, max_order=3)
        ref = simulate(s, x0, t0=t0, periods=periods, samples_per_period=samples_per_period,
                       settings=ref_st)
        ours["max_error"] = float(np.max(np.abs(tr.x - ref.x)))
    if scipy:
        p = s.defaults
        jac_fn = s.functions["jac_x"]
        counts = {"f": 0, "jac": 0, "f_cpu": 0.0, "jac_cpu": 0.0}

        def fun(t, x):
            c0 = time.process_time()
            out = s.f(t, x, p)
            counts["f"] += 1
            counts["f_cpu"] += time.process_time() - c0
            return out

        def jac(t, x):
            c0 = time.process_time()
            out = jac_fn(t, x, p).sparse()
            counts["jac"] += 1
            counts["jac_cpu"] += time.process_time() - c0
            return out

        def solve():
            return solve_ivp(fun, (tr.t[0], tr.t[-1]), x0, method="BDF", rtol=rtol,
                             atol=atol, jac=jac, dense_output=True)

        sol, wall, cpu, cpus = _median_run(solve, repeats)
        runs = max(1, int(repeats))
        sc = {"f_cpu_s": counts["f_cpu"] / runs, "jac_cpu_s": counts["jac_cpu"] / runs,
              "wall_s": wall, "cpu_s": cpu, "cpu_runs_s": cpus, "steps": int(sol.t.size - 1),
              "rhs_evals": int(sol.nfev), "jac_evals": int(sol.njev), "lin_setups": int(sol.nlu),
              "status": "ok" if sol.success else sol.message}
        if ref is not None and sol.success:
            sc["max_error"] = float(np.max(np.abs(sol.sol(tr.t).T - ref.x)))
        out["scipy_bdf"] = sc
        out["speedup_wall"] = sc["wall_s"] / ours["wall_s"]
        out["speedup_cpu"] = sc["cpu_s"] / max(ours["cpu_s"], 1e-9)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--masses", type=int, default=50)
    ap.add_argument("--case", default=None,
                    help="a plate or shell case instead of the chain (e.g. shell-isotropic)")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the 1e-12 reference run (no max_error)")
    ap.add_argument("--periods", type=float, default=200.0)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--no-scipy", action="store_true")
    ap.add_argument("--max-order", type=int, default=None,
                    help="CVODES' maximum BDF order (default: 3 for shells, else 5)")
    ap.add_argument("--transient", type=float, default=0.0,
                    help="periods from rest integrated first, untimed; both solvers start there")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="an IntegratorSettings field for casfsi (repeatable), e.g. "
                         "nonlin_conv_coeff=0.3")
    ap.add_argument("--repeats", type=int, default=3, help="runs per solver (median reported)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    options = {}
    for item in args.option:
        name, _, value = item.partition("=")
        try:
            options[name] = json.loads(value)
        except json.JSONDecodeError:
            options[name] = value
    out = run(args.masses, args.periods, args.rtol, args.atol, scipy=not args.no_scipy,
              repeats=args.repeats, case=args.case, reference=not args.no_reference,
              max_order=args.max_order, transient=args.transient, options=options)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    o = out["casfsi"]
    print(f"{out['case']}, {args.periods:g} periods after {args.transient:g}, rtol "
          f"{args.rtol:g}: casfsi {o['cpu_s']:.3f} s CPU median ({o['steps']} steps, "
          f"{o['rhs_evals']} f, {o['jac_evals']} df/dx, {o['lin_setups']} factorizations, "
          f"error {o.get('max_error', 0):.2e}; inside CVODES f {o['f_cpu_s']:.3f} s, "
          f"df/dx {o['jac_cpu_s']:.3f} s)")
    pc = out["per_call"]
    print(f"  per call from Python: f {pc['f_us']:.1f} us, df/dx (sparse, {pc['jac_nnz']} nnz) "
          f"{pc['dfdx_sparse_us']:.1f} us")
    if "scipy_bdf" in out:
        sc = out["scipy_bdf"]
        print(f"  scipy BDF {sc['cpu_s']:.3f} s CPU median ({sc['steps']} steps, "
              f"{sc['rhs_evals']} f, {sc['jac_evals']} jac, {sc['lin_setups']} "
              f"factorizations, error {sc.get('max_error', 0):.2e}; f {sc['f_cpu_s']:.3f} s, "
              f"df/dx {sc['jac_cpu_s']:.3f} s); speed-up {out['speedup_wall']:.1f}x "
              f"wall, {out['speedup_cpu']:.1f}x CPU")
    return out


if __name__ == "__main__":
    main()
