"""Integration benchmark: casfsi (CVODES through CasADi, compiled) vs scipy ``solve_ivp``.

The 50-mass Duffing chain x_i'' + 2ζx_i' + x_i + x_i³ + k Σ_{j=i±1}(x_i − x_j) = F cos(Ωt) δ_{i1}
(ζ = 0.05, F = 0.1, k = 0.5, Ω = 1) over 200 forcing periods from rest, both with BDF, the same
tolerances and the exact sparse Jacobian of the same System (scipy gets ``System.f`` and the
compiled ``jac_x`` as a ``scipy.sparse.csc_matrix``). Accuracy is measured against a casfsi
run at 1e-12. ``--case NAME`` runs a plate or shell case instead of the chain (from rest,
its default parameters), e.g. the 51-dof shell ``shell-isotropic``.

    python -m casfsi.dynamics.benchmark --json out/chain_integration.json [--periods 200]
    python -m casfsi.dynamics.benchmark --case shell-isotropic --periods 20 --repeats 1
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
        repeats: int = 3, case: str | None = None, max_order: int | None = None) -> dict:
    """Time both integrators on the chain (or on ``case``, a plate or shell case name or
    path: :meth:`casfsi.System.from_case`, from rest); returns a JSON-ready summary.
    ``max_order``: CVODES' maximum BDF order (default 5; scipy's BDF has no such option:
    its order stays ≤ 5).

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
    st = IntegratorSettings(method="bdf", rtol=rtol, atol=atol, max_order=max_order)
    x0 = np.zeros(s.n_states)
    first = simulate(s, x0, periods=1, samples_per_period=1, settings=st)  # builds the integrator
    build_int = first.timing["build_s"] - s.build_s
    tr, wall, cpu, cpus = _median_run(
        lambda: simulate(s, x0, periods=periods, samples_per_period=samples_per_period,
                         settings=st), repeats)
    ours = {"wall_s": wall, "cpu_s": cpu, "cpu_runs_s": cpus, "steps": tr.stats["steps"],
            "rhs_evals": tr.stats["rhs_evals"], "lin_setups": tr.stats["jac_evals"],
            "jac_evals": tr.stats["jac_evals"], "status": tr.status}
    out = {"case": f"chain{n_masses}" if case is None else str(case),
           "parameters": dict(tr.params), "n_states": s.n_states,
           "periods": periods, "tolerances": {"rtol": rtol, "atol": atol}, "repeats": repeats,
           "max_order": max_order,
           "timing": {"build_s": build_sys + build_int, "build_system_s": build_sys,
                      "build_integrator_s": build_int, "wall_s": ours["wall_s"],
                      "cpu_s": ours["cpu_s"], "steps": ours["steps"],
                      "cpu_per_step_s": ours["cpu_s"] / max(1, ours["steps"])},
           "casfsi": ours, "per_call": per_call_overhead(s)}
    # what CVODES spends in the model (estimate: its counts times the per-call cost from
    # Python, an upper bound of the compiled code's own cost)
    pc = out["per_call"]
    ours["f_cpu_est_s"] = ours["rhs_evals"] * pc["f_us"] * 1e-6
    ours["jac_cpu_est_s"] = ours["lin_setups"] * pc["dfdx_sparse_us"] * 1e-6
    ref = None
    if reference:
        ref = simulate(s, x0, periods=periods, samples_per_period=samples_per_period,
                       settings=IntegratorSettings(method="adams", rtol=1e-12, atol=1e-14))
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
                    help="CVODES' maximum BDF order (default 5; 3 halves the shells' cost)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per solver (median reported)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    out = run(args.masses, args.periods, args.rtol, args.atol, scipy=not args.no_scipy,
              repeats=args.repeats, case=args.case, reference=not args.no_reference,
              max_order=args.max_order)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    o = out["casfsi"]
    print(f"{out['case']}, {args.periods:g} periods, rtol {args.rtol:g}: casfsi "
          f"{o['cpu_s']:.3f} s CPU median ({o['steps']} steps, {o['rhs_evals']} f, "
          f"{o['lin_setups']} factorizations, error {o.get('max_error', 0):.2e}; model "
          f"f ~{o['f_cpu_est_s']:.3f} s, df/dx ~{o['jac_cpu_est_s']:.3f} s)")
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
