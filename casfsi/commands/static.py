"""Equilibrium branch in one runtime parameter, with LP/BP/HB points.

``casfsi static CASE --param NAME [--from A] --to VALUE [--ds DS] [--max-steps K]``: starts from the
loaded static state of docs/physics.md §8.1 at the case's parameter values (continuation in the load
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
``--plot PATH`` draws the branch(es) (|w| of the first coordinate, m, over NAME; stable solid,
unstable dashed, special points labelled) with :func:`casfsi.plotting.save_plot`, after the
JSON summary is written. ``--ds`` and ``--max-steps`` default to the case's ``[continuation]``
values.

``--checkpoint PATH`` saves the branch (atomically) every ``--checkpoint-every`` steps; after
Ctrl-C or a kill, the same command with ``--resume PATH`` continues it and gives the branch of
the uninterrupted run (see :func:`casfsi.continuation.checkpoint.continue_checkpointed`).

The branch warnings (rejected candidates, changes of the unstable count the located events do
not explain) are printed as ``WARNING:`` lines and stored under ``"warnings"``, as by ``frc``.
"""
from __future__ import annotations

import os
import sys

import numpy as np

from ..verbosity import summary_line
from .common import (CommandError, CommandFailed, Stopwatch, add_corrector_arguments,
                     continuation_settings, corrector_settings,
                     draw_figure, finite_float, positive_float, positive_int, show_progress,
                     system_from_args, timing)
from .common import check_parameter
from ..continuation.checkpoint import continue_checkpointed


def add_arguments(parser):
    parser.add_argument("--param", required=True, help="continuation parameter (dotted name)")
    parser.add_argument("--from", dest="lam_from", type=finite_float, default=None,
                        metavar="VALUE", help="start value of --param (default: its case "
                             "value; the same as --set PARAM=VALUE)")
    parser.add_argument("--to", type=finite_float, required=True, help="target value")
    parser.add_argument("--ds", type=positive_float, default=None,
                        help="initial step, in [1e-9, 0.1] × the range (default: the case's "
                             "[continuation] ds, else 1%% of the range)")
    parser.add_argument("--ds-max", type=positive_float, default=None,
                        help="largest step (default 0.1 × the range)")
    parser.add_argument("--max-steps", type=positive_int, default=None,
                        help="continuation steps (default: the case's [continuation] "
                             "max_steps, else 300)")
    add_corrector_arguments(parser)  # --ds-min, --newton-max-iter, --max-angle, --newton-tol
    parser.add_argument("--switch", choices=["BP"], default=None,
                        help="also follow the branch bifurcating at a branch point")
    parser.add_argument("--switch-index", type=positive_int, default=1,
                        help="which BP of the branch to switch at (1-based, default 1)")
    add_checkpoint_arguments(parser)


def add_checkpoint_arguments(parser):
    """``--checkpoint PATH``, ``--checkpoint-every K``, ``--resume PATH`` (static and frc)."""
    parser.add_argument("--checkpoint", metavar="PATH",
                        help="save the branch to PATH (.npz, atomically) every "
                             "--checkpoint-every steps and at the end; the runs derived "
                             "from it (amplitude ramp, --switch, --curve, --torus) go to "
                             "PATH.ramp.npz, PATH.switched.npz, PATH.curve.npz, "
                             "PATH.torus-N.npz")
    parser.add_argument("--checkpoint-every", type=int, default=10, metavar="K",
                        help="steps between checkpoints (default 10; each costs one extra "
                             "point evaluation at the restart)")
    parser.add_argument("--resume", metavar="PATH",
                        help="continue the branch saved by --checkpoint in PATH and the "
                             "derived runs saved beside it (finished ones are reused, missing "
                             "ones computed; same options as the interrupted run); with "
                             "--checkpoint the resumed run goes on saving")


def run(args) -> dict:
    from ..continuation.core import continue_branch
    from ..continuation.equilibria import EquilibriumProblem
    from ..analysis.modes import static_state
    from ..plotting import save_plot
    with Stopwatch() as sw_build:
        case, system, p = system_from_args(args)
    check_parameter(system, args.param)
    p = system.params({k: 0.0 for k in system.param_names if _pulsation(k)}, base=p)
    i = system.param_index(args.param)
    if getattr(args, "lam_from", None) is not None:
        p = system.params({args.param: args.lam_from}, base=p)
    lam0 = float(p[i])
    span = args.to - lam0
    if span == 0.0:
        raise CommandError(f"--to {args.to}: equals the current value of {args.param}")
    settings = _settings(args, case, lam0, span)
    check_checkpoint_every(args)
    with Stopwatch() as sw:
        st = static_state(system, p)
        if st.status != "converged":
            raise CommandFailed(f"static state not reached: {st.message}",
                                {"case": case.name, "status": "no_static_state",
                                 "static": {"status": st.status, "message": st.message}})
        x0 = np.concatenate([st.q, np.zeros(system.n_states // 2)])
        weights = state_weights(case, system.n_states)
        problem = EquilibriumProblem(system, args.param, p=p, weights=weights)
        if args.checkpoint or args.resume:
            branch = continue_checkpointed(
                problem, x0, lam0, settings, checkpoint=args.checkpoint,
                every=args.checkpoint_every,
                resume=check_resumable(read_checkpoint_branch(args.resume), problem,
                                       args.resume) if args.resume else None)
        else:
            branch = continue_branch(problem, x0, lam0, settings)
        switched, no_point = None, None
        if args.switch is not None:
            bps = branch.of_kind(args.switch)
            if not 1 <= args.switch_index <= len(bps):  # known only now: keep the branch
                no_point = (f"--switch-index {args.switch_index}: the branch has {len(bps)} "
                            f"{args.switch} point(s) in [{settings.lam_min:g}, "
                            f"{settings.lam_max:g}]; the branch is kept in the summary")
            else:
                bp = bps[args.switch_index - 1]
                switched = (bp, _switched(args, branch, bp, settings, problem))
    summ = branch.summary()
    summary_line(f"{args.param}: {lam0:g} -> {args.to:g}: {len(branch.points)} points, status "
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
        summary_line(f"switched at {bp.kind.value} {args.switch_index} ({args.param}="
                     f"{bp.lam:.8g}): {len(new.points)} points, status {new.status}")
    for w in out["warnings"] + out.get("switched", {}).get("warnings", []):
        print(f"WARNING: {w}")
    out["timing"] = timing(build_s=system.meta.get("build_s", sw_build.wall_s),
                           wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=steps)
    from ..units import units_of
    draw_figure(args, out, lambda path: save_plot(
        [branch] + ([switched[1]] if switched is not None else []), path, y=system.labels[0],
        names=["branch"] + ([f"switched at {args.switch}"] if switched is not None else []),
        title=f"{case.name}: equilibria over {args.param}", units=units_of(system)))
    if no_point is not None:
        out["switched"] = {"status": "no_point", "message": no_point}
        raise CommandError(no_point, out)  # bad input (exit 2), the branch written all the same
    if switched is not None and switched[1].status == "no_convergence":
        raise CommandFailed(f"switching at {args.switch} {args.switch_index} failed: "
                            f"{switched[1].message}", out)
    return out


def _settings(args, case, lam0, span):
    """ContinuationSettings of the branch from lam0 over span (checked before any work):
    ds within [--ds-min, --ds-max] (default [1e-9, 0.1] × |span|); --ds and --max-steps
    default to the case's ``[continuation]`` values; the corrector options as given."""
    hints = case.continuation
    ds = args.ds if args.ds is not None else hints.get("ds", 0.01 * abs(span))
    corr = corrector_settings(args)
    lo = corr.pop("ds_min", 1e-9 * abs(span))
    hi = getattr(args, "ds_max", None) or abs(span) / 10
    if not lo <= ds <= hi:
        raise CommandError(f"--ds {ds:g}: must be within [{lo:g}, {hi:g}] (--ds-min, --ds-max; "
                           f"defaults 1e-9 and 0.1 times the range |--to - {args.param}| = "
                           f"{abs(span):g})")
    return continuation_settings(
        ds=ds, ds_max=hi, ds_min=lo, **corr,
        max_steps=args.max_steps if args.max_steps is not None else hints.get("max_steps", 300),
        direction=1 if span > 0 else -1, lam_min=min(lam0, args.to), lam_max=max(lam0, args.to),
        progress=show_progress(args, default=False))


def checkpointing(args):
    """The :class:`casfsi.continuation.checkpoint.Checkpointing` of ``--checkpoint``,
    ``--checkpoint-every`` and ``--resume`` (None when neither path is given)."""
    from ..continuation.checkpoint import Checkpointing
    if not (args.checkpoint or args.resume):
        return None
    return Checkpointing(args.checkpoint, args.checkpoint_every, args.resume)


def derived(args, tag: str, run):
    """``run(ck)`` with ``ck`` the checkpointing of the run derived from the main branch
    (``tag``: ``switched``, ``curve``, ``torus-1``, ...: files ``PATH.TAG.npz`` beside
    ``--checkpoint``/``--resume`` PATH); a checkpoint of another run is a CommandError."""
    ck = checkpointing(args)
    try:
        return run(None if ck is None else ck.sibling(tag))
    except ValueError as err:
        if ck is None or "checkpoint" not in str(err):
            raise
        raise CommandError(f"--resume {args.resume or args.checkpoint}: {err}") from None


def _switched(args, branch, bp, settings, problem):
    """The branch switched at ``bp``, checkpointed in ``PATH.switched.npz`` with the main
    branch's ``--checkpoint``/``--resume`` PATH."""
    from ..continuation import switch
    return derived(args, "switched", lambda ck: switch(branch, bp, settings=settings,
                                                       problem=problem, checkpoint=ck))


def check_checkpoint_every(args) -> None:
    if args.checkpoint_every < 1:
        raise CommandError(f"--checkpoint-every {args.checkpoint_every}: must be >= 1")


def read_checkpoint_branch(path):
    """The Branch saved by ``--checkpoint`` in ``path``; :class:`CommandError` naming
    ``--resume`` when there is none or it cannot be read."""
    from ..continuation.branch import Branch
    if not os.path.exists(path):
        raise CommandError(f"--resume {path}: no such checkpoint (a run interrupted before its "
                           f"first checkpoint: rerun without --resume)")
    try:
        return Branch.load(path)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise CommandError(f"--resume {path}: not a readable checkpoint ({err})") from None


def check_resumable(branch, problem, path):
    """``branch`` (read from ``path``), checked to be a branch of ``problem`` (same
    continuation parameter, System hash, number of unknowns), with ``problem`` attached;
    else :class:`CommandError` naming ``--resume``."""
    system = problem.system
    if branch.param != problem.param or branch.system_hash != str(system.hash) \
            or not branch.points or branch.points[0].u.size != problem.n:
        raise CommandError(f"--resume {path}: a checkpoint of another run (parameter "
                           f"{branch.param}, System hash {branch.system_hash}, expected "
                           f"{problem.param}, {system.hash}): give the options of the "
                           f"interrupted run")
    branch.problem = problem
    print(f"--resume {path}: {len(branch.points)} points, {branch.timing.get('steps')} steps, "
          f"status {branch.status}", file=sys.stderr)
    return branch


def state_weights(case, n_states) -> np.ndarray:
    """Arclength weights 1/h² of the states (h = ``case.structure.h``, m), plates and shells:
    deflections count in wall thicknesses against the parameter in its own units (the
    coordinates, in m, are ~1e-3 beside a flow speed ~10 m/s)."""
    return np.full(int(n_states), 1.0 / float(case.structure.h) ** 2)


def _pulsation(name):
    return name == "flow.ratio" or name.startswith(("flow.a_v[", "flow.b_v[", "pressure.a_p[",
                                                    "pressure.b_p["))
