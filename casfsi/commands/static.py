"""Equilibrium branch in one runtime parameter, with LP/BP/HB points.

``casfsi static CASE --param NAME --to VALUE [--ds DS] [--max-steps K]``: starts from the
loaded static state of spec §8.1 at the case's parameter values (continuation in the load
factor from q = 0), then follows the equilibria of the full first-order System in NAME from
its current value to VALUE with :class:`casfsi.continuation.equilibria.EquilibriumProblem`
and :func:`casfsi.continuation.core.continue_branch` (pseudo-arclength, LP/BP/HB detection).
Time is frozen at t = 0 with the pulsation switched off (``flow.ratio``, Fourier coefficients
and pressure harmonics set to 0), so the branch is that of the mean system.

The arclength weights of the states are 1/h² (h the wall thickness, ``structure.h``): the
coordinates (m) count in thicknesses, of the order of the parameter's own units, so a step ds
is a fraction of a thickness or of a unit of the parameter alike. ``--switch BP`` then follows
the branch bifurcating at the ``--switch-index``-th BP (default the first) over the same range
with :func:`casfsi.continuation.core.switch_branch`; its summary is under ``"switched"``.
The branch warnings (rejected candidates, changes of the unstable count the located events do
not explain) are printed as ``WARNING:`` lines and stored under ``"warnings"``, as by ``frc``.
"""
from __future__ import annotations

import numpy as np

from .common import (CommandError, CommandFailed, Stopwatch, system_from_args,
                     timing)


def add_arguments(parser):
    parser.add_argument("--param", required=True, help="continuation parameter (dotted name)")
    parser.add_argument("--to", type=float, required=True, help="target value")
    parser.add_argument("--ds", type=float, default=None, help="initial step (default 1%% of "
                                                             "the range)")
    parser.add_argument("--max-steps", type=int, default=300)
    parser.add_argument("--switch", choices=["BP"], default=None,
                        help="also follow the branch bifurcating at a branch point")
    parser.add_argument("--switch-index", type=int, default=1,
                        help="which BP of the branch to switch at (1-based, default 1)")


def run(args) -> dict:
    from ..continuation.core import ContinuationSettings, continue_branch, switch_branch
    from ..continuation.equilibria import EquilibriumProblem
    from ..model.modes import static_state
    with Stopwatch() as sw_build:
        case, system, p = system_from_args(args)
    if args.param not in system.param_names:
        raise CommandError(f"--param {args.param}: not a parameter; valid: "
                           f"{list(system.param_names)}")
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)}, base=p)
    with Stopwatch() as sw:
        st = static_state(system, p)
        if st.status != "converged":
            raise CommandError(f"static state not reached: {st.message}")
        i = system.param_index(args.param)
        lam0 = float(p[i])
        span = args.to - lam0
        if span == 0.0:
            raise CommandError(f"--to {args.to}: equals the current value of {args.param}")
        ds = args.ds if args.ds is not None else 0.01 * span
        settings = ContinuationSettings(ds=abs(ds), ds_max=abs(span) / 10, ds_min=1e-9 * abs(span),
                                        max_steps=args.max_steps,
                                        direction=1 if span > 0 else -1,
                                        lam_min=min(lam0, args.to), lam_max=max(lam0, args.to))
        x0 = np.concatenate([st.q, np.zeros(system.n_states // 2)])
        weights = state_weights(case, system.n_states)
        problem = EquilibriumProblem(system, args.param, p=p, weights=weights)
        branch = continue_branch(problem, x0, lam0, settings)
        switched = None
        if args.switch is not None:
            bps = branch.of_kind(args.switch)
            if not 1 <= args.switch_index <= len(bps):
                raise CommandError(f"--switch-index {args.switch_index}: the branch has "
                                   f"{len(bps)} {args.switch} point(s) in [{settings.lam_min:g}, "
                                   f"{settings.lam_max:g}]")
            bp = bps[args.switch_index - 1]
            switched = (bp, switch_branch(branch, bp, settings))
    summ = branch.summary()
    print(f"{args.param}: {lam0:g} -> {args.to:g}: {len(branch.points)} points, status "
          f"{branch.status}; special points: "
          f"{[(sp['kind'], sp.get('params', {}).get(args.param)) for sp in summ['special_points']]}")
    steps = len(branch.points)
    out = {"case": case.name, "parameters": dict(zip(system.param_names, map(float, p))),
           "n_states": system.n_states,
           "method": "static start: pseudo-arclength in the load factor; branch: "
                     "casfsi.continuation.equilibria.EquilibriumProblem + core.continue_branch"
                     + (" + core.switch_branch" if switched else ""),
           "weights": {"states": "1/h^2", "h_m": float(case.structure.h)},
           "special_points": summ["special_points"], "branch": summ["branch"],
           "status": branch.status, "message": branch.message,
           "warnings": list(summ.get("warnings", []))}
    if switched is not None:
        bp, new = switched
        s_summ = new.summary()
        steps += len(new.points)
        out["switched"] = {"from": {"kind": bp.kind.value, "index": args.switch_index,
                                    args.param: float(bp.lam)},
                           "status": new.status, "message": new.message,
                           "special_points": s_summ["special_points"], "branch": s_summ["branch"],
                           "warnings": list(s_summ.get("warnings", []))}
        print(f"switched at {bp.kind.value} {args.switch_index} ({args.param}={bp.lam:.8g}): "
              f"{len(new.points)} points, status {new.status}")
    for w in out["warnings"] + out.get("switched", {}).get("warnings", []):
        print(f"WARNING: {w}")
    out["timing"] = timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                           wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=steps)
    if switched is not None and switched[1].status == "no_convergence":
        raise CommandFailed(f"switching at {args.switch} {args.switch_index} failed: "
                            f"{switched[1].message}", out)
    return out


def state_weights(case, n_states) -> np.ndarray:
    """Arclength weights 1/h² of the states (h = ``case.structure.h``, m), plates and shells:
    deflections count in wall thicknesses against the parameter in its own units (the
    coordinates, in m, are ~1e-3 beside a flow speed ~10 m/s)."""
    return np.full(int(n_states), 1.0 / float(case.structure.h) ** 2)


def _pulsation(name):
    return name == "flow.ratio" or name.startswith(("flow.a_v[", "flow.b_v[", "pressure.a_p[",
                                                    "pressure.b_p["))
