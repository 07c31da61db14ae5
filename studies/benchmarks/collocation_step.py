"""Benchmark: CPU time of one periodic-orbit continuation step with Floquet multipliers.

Cases at the same mesh (default NTST 40, NCOL 4):

* ``shell``: the case ``shell-isotropic-quiescent`` (48 dof, 96 states, 8-harmonic
  transmural pressure, MX System), the orbit at the case's heart rate Ω, continued in Ω;
* ``chain``: the free-free chain of ``--chain-N`` Duffing oscillators (default 50 masses,
  100 states, sparse ∂f/∂x), the orbit at Ω = 0.5, continued in Ω;
* ``plate`` (on request): the 18-state plate of :mod:`.auto_compare` at Ω = 5 rad/s.

For each case the starting orbit is converged (not timed), the first continuation state is
formed, then ``--steps`` pseudo-arclength steps of the continuation core are timed one by one
(corrector, tangent, Floquet multipliers and test functions, the point's record). The CPU time
of each step (``time.process_time``, this process; the kernels are compiled before the clock
starts, so no compiler runs inside it) is split by instrumenting the collocation problem:
``jacobian_s`` (interval Jacobian kernels), ``factor_s`` (factorisations of the bordered
Newton matrix), ``solve_s`` (solves with them), ``floquet_s`` (multipliers), ``other_s``.
The median over the steps is reported, with the machine load (``os.getloadavg``). BLAS runs
on one thread (set by :mod:`studies.benchmarks`), as AUTO-07p does.

``--linear-solver sparse`` is the global SuperLU route (the only one before the condensation),
``--floquet-from corrector`` reads the multipliers from the last Newton iterate's condensation
(one Jacobian and condensation less per step; the default ``auto`` does so when the last Newton
update is negligible, ``point`` always evaluates the Jacobian at the converged point). Run from a checkout of an older casfsi, the
script times that version (the options are passed only when not at their defaults).

    python -m studies.benchmarks.collocation_step                    # both cases
    python -m studies.benchmarks.collocation_step --cases chain --chain-N 25
    python -m studies.benchmarks.collocation_step --shell-basis quick  # 12-dof shell basis

``--shell-basis quick`` replaces the case basis by the quick basis of
:mod:`studies.shell_pulsatile` (12 dof) when the 48-dof build is too slow for the machine.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from ._common import chain, write_json

#: the timed parts of a step: name -> (owner, attribute) wrapped by the stopwatch
PARTS = ("jacobian_s", "factor_s", "solve_s", "floquet_s")


def parser():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--cases", default="shell,chain",
                    help="comma-separated: shell, chain, plate")
    ap.add_argument("--ntst", type=int, default=40, help="collocation mesh intervals")
    ap.add_argument("--ncol", type=int, default=4, help="collocation points per interval")
    ap.add_argument("--steps", type=int, default=3, help="timed continuation steps per case")
    ap.add_argument("--chain-N", type=int, default=50, help="masses of the chain")
    ap.add_argument("--shell-basis", choices=("case", "quick"), default="case",
                    help="the case's 48-dof basis or the 12-dof quick basis")
    ap.add_argument("--ds", type=float, default=None,
                    help="arclength step (default: 1e-2 of the starting Ω)")
    ap.add_argument("--linear-solver", choices=("auto", "sparse", "condensed"), default="auto",
                    help="PeriodicProblem linear_solver (sparse: the global SuperLU route)")
    ap.add_argument("--floquet-from", choices=("auto", "point", "corrector"), default="auto",
                    help="PeriodicProblem floquet_from (corrector: the last Newton "
                         "iterate's condensation, as AUTO-07p; auto: that one when the last "
                         "Newton update is negligible)")
    ap.add_argument("--json", type=Path, default=None, help="write the JSON summary here")
    return ap


class _Meter:
    """Accumulates the CPU time spent inside wrapped callables, by part name."""

    def __init__(self):
        self.cpu = dict.fromkeys(PARTS, 0.0)
        self.calls = dict.fromkeys(PARTS, 0)
        self._depth = 0
        self._undo = []

    def wrap(self, owner, attr, part):
        orig = getattr(owner, attr)
        meter = self

        def timed(*a, **kw):
            if meter._depth:  # nested inside another timed part: counted there
                return orig(*a, **kw)
            meter._depth += 1
            t0 = time.process_time()
            try:
                return orig(*a, **kw)
            finally:
                meter.cpu[part] += time.process_time() - t0
                meter.calls[part] += 1
                meter._depth -= 1

        setattr(owner, attr, timed)
        self._undo.append((owner, attr, orig))

    def reset(self):
        self.cpu = dict.fromkeys(PARTS, 0.0)
        self.calls = dict.fromkeys(PARTS, 0)

    def restore(self):
        for owner, attr, orig in reversed(self._undo):
            setattr(owner, attr, orig)
        self._undo.clear()


def _instrument(prob):
    """A meter over the problem's kernels, the core's factorisation and the multipliers."""
    from casfsi.continuation import bordered, events, stepper
    m = _Meter()
    m.wrap(prob._kernels, "jacobian", "jacobian_s")
    m.wrap(stepper, "factorize", "factor_s")
    m.wrap(events, "factorize", "factor_s")
    m.wrap(bordered.Factor, "solve", "solve_s")
    m.wrap(prob, "multipliers", "floquet_s")
    return m


def time_steps(prob, u0, lam0, ds, steps: int) -> dict:
    """Median CPU breakdown of ``steps`` continuation steps from the converged (u0, λ0)."""
    from casfsi.continuation import core, stepper as stepper_mod
    stepper = stepper_mod.Stepper(prob, core.ContinuationSettings(ds=ds, ds_max=ds,
                                                                  progress=False))
    st, msg = stepper_mod.initial_state(stepper, u0, lam0, None, 1)
    if st is None:
        raise RuntimeError(f"starting point: {msg}")
    meter = _instrument(prob)
    rows = []
    try:
        for _ in range(steps):
            meter.reset()
            t0 = time.process_time()
            nxt, msg = stepper.step(st, ds)
            if nxt is None:
                raise RuntimeError(f"step failed: {msg}")
            stepper.point(nxt)
            total = time.process_time() - t0
            row = {"cpu_s": total, **meter.cpu, "iterations": int(nxt.iterations),
                   "calls": dict(meter.calls)}
            row["other_s"] = total - sum(meter.cpu.values())
            rows.append(row)
            st = nxt
    finally:
        meter.restore()
    med = {k: statistics.median(r[k] for r in rows) for k in ("cpu_s", *PARTS, "other_s")}
    return {"median": med, "steps": rows,
            "multipliers_max_abs": float(np.max(np.abs(st.stability.values))),
            "lam_end": float(st.z[-1])}


def _options(args) -> dict:
    """PeriodicProblem options that differ from the defaults (none: any casfsi version runs)."""
    out = {"linear_solver": args.linear_solver, "floquet_from": args.floquet_from}
    return {k: v for k, v in out.items() if v != "auto"}


def shell_case(args):
    """(problem, u0, Ω0): the quiescent shell at its heart rate, Newton-converged orbit."""
    from studies.shell_pulsatile import build, static_rest
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    from casfsi.continuation.periodic import orbit_from_rest
    t0 = time.process_time()
    case, system = build("quiescent", quick=args.shell_basis == "quick")
    build_s = time.process_time() - t0
    p = np.array(system.defaults, float)
    om = float(p[system.param_index("flow.Omega")])
    _, x_rest = static_rest(system, p)
    t0 = time.process_time()
    prob = PeriodicProblem(system, "flow.Omega", args.ntst, args.ncol, params=p,
                           **_options(args))
    kernel_s = time.process_time() - t0
    u, ok, _ = newton(prob, orbit_from_rest(prob, x_rest), om, max_iter=30)
    if not ok:
        raise RuntimeError("shell: the starting orbit did not converge")
    return prob, u, om, {"build_system_cpu_s": build_s, "build_kernels_cpu_s": kernel_s,
                         "n_states": system.n_states, "case": case.name,
                         "basis": args.shell_basis}


def chain_case(args):
    """(problem, u0, Ω0): the N-mass chain at Ω = 0.5, Newton-converged orbit."""
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    t0 = time.process_time()
    system = chain(args.chain_N, Omega=0.5)
    build_s = time.process_time() - t0
    t0 = time.process_time()
    prob = PeriodicProblem(system, "Omega", args.ntst, args.ncol, **_options(args))
    kernel_s = time.process_time() - t0
    u, ok, _ = newton(prob, np.zeros(prob.n), 0.5)
    if not ok:
        raise RuntimeError("chain: the starting orbit did not converge")
    return prob, u, 0.5, {"build_system_cpu_s": build_s, "build_kernels_cpu_s": kernel_s,
                          "n_states": system.n_states, "case": f"chain{args.chain_N}"}


def plate_case(args):
    """(problem, u0, Ω0): the plate of :mod:`.auto_compare` (``plate-pulsatile``, in-plane
    quasi-static, 9 w modes, 18 states, U = 3 m/s) at Ω = 5 rad/s, continued in Ω."""
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    from .auto_compare import make_case
    t0 = time.process_time()
    system, p, _, om, _ = make_case("plate")
    build_s = time.process_time() - t0
    t0 = time.process_time()
    prob = PeriodicProblem(system, system.forcing_parameter, args.ntst, args.ncol, params=p,
                           **_options(args))
    kernel_s = time.process_time() - t0
    u, ok, _ = newton(prob, np.zeros(prob.n), om)
    if not ok:
        raise RuntimeError("plate: the starting orbit did not converge")
    return prob, u, om, {"build_system_cpu_s": build_s, "build_kernels_cpu_s": kernel_s,
                         "n_states": system.n_states, "case": "plate"}


def run(args) -> dict:
    out = {"ntst": args.ntst, "ncol": args.ncol, "load_before": list(os.getloadavg()),
           "cases": {}}
    makers = {"shell": shell_case, "chain": chain_case, "plate": plate_case}
    for name in [c.strip() for c in args.cases.split(",") if c.strip()]:
        if name not in makers:
            raise SystemExit(f"--cases: unknown case {name!r}; valid: shell, chain, plate")
        prob, u, lam, info = makers[name](args)
        ds = args.ds if args.ds is not None else 1e-2 * lam
        res = time_steps(prob, u, lam, ds, args.steps)
        res.update(info, load=list(os.getloadavg()), ds=ds,
                   condensed=bool(getattr(prob, "condensed", False)),
                   linear_solver=args.linear_solver, floquet_from=args.floquet_from,
                   openblas_threads=os.environ.get("OPENBLAS_NUM_THREADS"))
        out["cases"][name] = res
        med = res["median"]
        print(f"{name} ({info['n_states']} states, NTST {args.ntst}, NCOL {args.ncol}, "
              f"{'condensed' if res['condensed'] else 'sparse LU'}, Floquet from the "
              f"{args.floquet_from}): "
              f"{med['cpu_s']:.3f} s CPU/step (median of {args.steps}): jacobian "
              f"{med['jacobian_s']:.3f}, factor {med['factor_s']:.3f}, solve "
              f"{med['solve_s']:.3f}, floquet {med['floquet_s']:.3f}, other "
              f"{med['other_s']:.3f}; iterations {[r['iterations'] for r in res['steps']]}; "
              f"load {res['load'][0]:.2f}", flush=True)
    return out


def main(argv=None):
    args = parser().parse_args(argv)
    out = run(args)
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
