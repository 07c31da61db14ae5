r"""Periodic-orbit branch of a forced case (frequency response when NAME is Ω).

``casfsi frc CASE --param NAME --from A --to B [--amplitude-param P] [--switch KIND]
[--ntst N] [--ncol M] [--nodes equispaced|lobatto|radau] [--ds DS] [--ds-max DS] [--max-steps K] [--ds-min, --newton-max-iter,
--max-angle, --newton-tol, --locate-tol, --locate-max-iter] [--inplane dynamic|quasi-static]
[--case-set KEY=VALUE] [--checkpoint PATH [--checkpoint-every K]] [--resume PATH]``:
the static state of the mean system
(pulsation amplitudes set to 0, as in ``casfsi static``) is a constant periodic orbit at
NAME = A; the pulsation amplitude P (default ``flow.ratio``) is ramped from 0 to its case
value by continuation, then NAME is continued from A to B with
:class:`casfsi.continuation.collocation.PeriodicProblem` (orthogonal collocation, Floquet
multipliers by condensation), locating LP/BP/PD/TR points. ``--switch PD|BP`` then follows
the branch emanating from the first point of that kind.

**Checkpoints.** ``--checkpoint PATH`` saves every continuation of the run in chunks of
``--checkpoint-every`` steps, atomically: the main branch in PATH, the amplitude ramp in
``PATH.ramp.npz``, the ``--switch`` branch in ``PATH.switched.npz``, the ``--curve`` in
``PATH.curve.npz`` and the torus of the N-th TR point in ``PATH.torus-N.npz`` (``PATH.npz``
stem). After Ctrl-C or a kill, the same command with ``--resume PATH`` reuses the finished
runs, continues the interrupted one and computes those not begun: the result is that of the
uninterrupted ``--checkpoint`` run, bit for bit (see
:mod:`casfsi.continuation.checkpoint`).

**Two-parameter curves and tori.** ``--curve LP|PD|TR --param2 NAME --to2 VALUE`` continues
the curve of the first point of that kind on the main branch in (NAME of ``--param``, NAME)
until NAME reaches VALUE (either direction): JSON ``"curves": [{"kind", "start", "params":
{PARAM: [...], NAME: [...]}, "special_points": [{"kind", "params"}], "status", "message"}]``
(status ``no_start`` when the branch has no such point); draw them with ``casfsi chart``.
``--curve BP --symmetry LABELS`` (comma-separated labels of the states that change sign under
a Z2 symmetry of the equations, required with BP) continues the symmetry-breaking pitchfork
curve of a symmetric orbit (:func:`casfsi.continuation.continue_curve` with ``symmetry=``);
its entry gains ``"symmetry": [labels]``::

    casfsi frc example:z2_parametric --param Omega --from 0.85 --to 1.1 --ntst 30 \
        --ds-max 0.02 --curve BP --param2 F --to2 1.0 --symmetry y,w --json bp.json
``--torus`` continues the invariant torus born at each TR point (``--torus-max-steps``,
``--torus-harmonics``), within ``--from``/``--to``: JSON ``"tori"`` (rotation number in turns
per forcing period, amplitude, stability, invariant circles at t = 0 mod T). CASE may be a
reference system ``example:NAME`` (e.g. ``example:duffing``, ``example:van_der_pol``)::

    casfsi frc example:duffing --param Omega --from 0.5 --to 2 --ntst 20 \
        --curve LP --param2 F --to2 0.05 --json lp.json      # through the cusp of cycles
    casfsi frc example:van_der_pol --set F=0.5 --param Omega --from 1.0 --to 1.3 --ntst 20 \
        --torus --json torus.json

**Resolution of fast modes.** Gauss collocation is not L-stable: a mode of eigenvalue λ with
|λ|·h·T ≫ 1 (h·T the longest mesh step, s) gets a discrete multiplier near the unit circle
instead of ≈ 0, so stability and PD/TR detection of such a run are not to be trusted. The
in-plane modes of the plate (ω ~ 3e4 rad/s, against Ω ~ 10 rad/s) are far beyond any mesh
(ratio ~1e3 at ntst = 40). The command measures max|eig(∂f/∂x)|·h·T at the start and end of
the branch and counts the points whose stability carries the under-resolution warning; when
any is flagged it prints a ``WARNING`` block and the JSON summary gets ``"resolution":
{"under_resolved": true, ...}`` and the message in ``"warnings"``. ``--nodes radau`` (Radau IIA,
L-stable) gives such damped fast modes multipliers near 0 instead (on 30 modes 50–500× Ω
beside a two-mass chain the multipliers equal CVODES' to 1e-6, tests/test_stiff_tr.py); the
warning stays, since an instability of those modes would then be missed. The remedy for plates is
``--inplane quasi-static`` (``System.from_case(case, inplane="quasi-static")``: u, v condensed
exactly to their quasi-static values, leaving the 9 w coordinates, 18 states; error of order
(Ω/ω_u)² ≈ 1e-7). Shells without pulse-wave terms take the same option (u, v at the Newton root
of ∂Π/∂y = 0, docs/physics.md §1.8; the 51-dof shell: 17 w coordinates, 34 states). A meaningful plate run (parametric resonance near Ω = 2ω₁(Ū), Ū = 0.95
U_div = 6.81 m/s, ω₁(Ū) = 3.449 rad/s, χ = 0.03, Ω from 2.4 ω₁ down to 1.5 ω₁, as in
``studies/plate_pulsatile.py``)::

    casfsi frc plate-pulsatile --inplane quasi-static \
        --case-set pressure.gradient_load=false --set flow.U=6.806 --set flow.ratio=0.03 \
        --param flow.Omega --from 8.3 --to 5.2 --ntst 80 --json frc.json

(about 5 s once compiled: PD at Ω = 7.3092 and 6.3334 rad/s, bracketing 2ω₁ = 6.90). The
flow pulsation χ = ``flow.ratio`` is ramped from 0 at Ω = 8.3 rad/s first. Without the
pressure-gradient load (on by default for a pulsating plate case; it forces w directly) the
flat state is an exact period-1 orbit and the PD points bound the principal parametric
instability region around 2ω₁. The fastest remaining mode has |λ| = 238 s⁻¹, so ``--ntst 80``
keeps the ratio below the threshold down to Ω = 5.2 rad/s (3.6), ``--ntst 40`` does not
(4.5 at 8.3, 7.2 at 5.2: flagged, same PD points here since they concern the slow mode).
With the in-plane inertia kept (the default ``--inplane dynamic``: 58 states, ratio ~1e3) the
run is both slow (n = 9338 unknowns at ntst = 40: the χ ramp alone took 13 min for ~20 steps
here) and unreliable.
"""
from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from .common import (CommandError, CommandFailed, Stopwatch, add_corrector_arguments,
                     add_model_arguments, continuation_settings, corrector_settings, draw_figure,
                     example_name, finite_float, int_range, parse_case_set, positive_float,
                     positive_int, show_progress, system_from_args, timing)
from .common import check_parameter
from ..continuation.checkpoint import continue_checkpointed
from ..verbosity import summary_line
from .static import (check_checkpoint_every, check_resumable, checkpointing, derived,
                     read_checkpoint_branch)

_SWITCHABLE = ("PD", "BP")


def add_response_arguments(parser):
    """``--param NAME --from A --to B [--amplitude-param NAME]``: the run of a forced response
    (``frc`` and ``diagram``)."""
    parser.add_argument("--param", required=True,
                        help="continuation parameter (dotted name; the forcing frequency for "
                             "a frequency response)")
    parser.add_argument("--from", dest="lam_from", type=finite_float, required=True,
                        help="start value of --param")
    parser.add_argument("--to", dest="lam_to", type=finite_float, required=True,
                        help="end value of --param")
    parser.add_argument("--amplitude-param", default=None,
                        help="forcing amplitude ramped from 0 first (default flow.ratio, or F)")


def add_step_arguments(parser):
    """``--ds``, ``--ds-max`` and the corrector controls (``--ds-min``,
    ``--newton-max-iter``, ``--max-angle``, ``--newton-tol``) of ``frc`` and ``diagram``."""
    parser.add_argument("--ds", type=positive_float, default=None,
                        help="initial arclength step (default: min(0.01, --ds-max))")
    parser.add_argument("--ds-max", type=positive_float, default=None,
                        help="largest arclength step (default: [continuation] ds_max, else "
                             "0.05)")
    add_corrector_arguments(parser)


def branch_settings(args, progress: bool):
    """ContinuationSettings of frc/diagram from --ds, --ds-max, --max-steps and the
    corrector options (checked: a CommandError names the offending option)."""
    from ..continuation.core import ContinuationSettings
    ds_min = getattr(args, "ds_min", None) or ContinuationSettings.ds_min
    if args.ds_max < ds_min:
        raise CommandError(f"--ds-max {args.ds_max:g}: must be >= the smallest step "
                           f"ds_min = {ds_min:g} (--ds-min)")
    ds = getattr(args, "ds", None)
    if ds is not None and not ds_min <= ds <= args.ds_max:
        raise CommandError(f"--ds {ds:g}: must be within [--ds-min, --ds-max] = "
                           f"[{ds_min:g}, {args.ds_max:g}]")
    return continuation_settings(ds=ds if ds is not None else min(0.01, args.ds_max),
                                 ds_max=args.ds_max, max_steps=args.max_steps,
                                 progress=progress, **corrector_settings(args))


def add_arguments(parser):
    add_response_arguments(parser)
    parser.add_argument("--switch", choices=_SWITCHABLE, default=None,
                        help="follow the branch from the first point of this kind")
    parser.add_argument("--ntst", type=int_range(2), default=None,
                        help="collocation mesh intervals, >= 2 (default: the case's "
                             "[continuation] ntst, else 40)")
    parser.add_argument("--ncol", type=int_range(2, 7), default=None,
                        help="collocation points per interval, 2..7 (default: [continuation] "
                             "ncol, else 4)")
    parser.add_argument("--nodes", choices=("equispaced", "lobatto", "radau"),
                        default="equispaced",
                        help="collocation nodes per interval: equispaced (AUTO-07p, Gauss "
                             "points; default), lobatto, or radau (Radau IIA, L-stable: "
                             "strongly damped fast modes get multipliers near 0, not near the "
                             "unit circle)")
    add_step_arguments(parser)
    parser.add_argument("--max-steps", type=positive_int, default=None,
                        help="continuation steps (default: [continuation] max_steps, else "
                             "1000)")
    parser.add_argument("--progress", action="store_true",
                        help="print progress lines (also with --verbose; never with --quiet)")
    add_model_arguments(parser)  # --case-set, --inplane (also added by cli for every model)
    from .static import add_checkpoint_arguments
    add_checkpoint_arguments(parser)
    add_curve_arguments(parser)


# --------------------------------------------------- two-parameter curves and tori (issue 13)
_CURVE_KINDS = ("LP", "PD", "TR", "BP")


def add_curve_arguments(parser):
    """``--curve KIND --param2 NAME --to2 VALUE`` and ``--torus [--torus-max-steps K]
    [--torus-harmonics H]``."""
    parser.add_argument("--curve", choices=_CURVE_KINDS, default=None,
                        help="continue the two-parameter curve of the first point of this kind "
                             "on the main branch, in (--param, --param2) (needs --param2, --to2)")
    parser.add_argument("--param2", default=None, metavar="NAME",
                        help="second parameter of the --curve (dotted name, e.g. F, eps)")
    parser.add_argument("--to2", type=finite_float, default=None, metavar="VALUE",
                        help="continue the curve until --param2 reaches VALUE (either "
                             "direction)")
    add_symmetry_argument(parser)
    parser.add_argument("--torus", action="store_true",
                        help="continue the invariant torus (circle of the stroboscopic map) "
                             "born at each TR point of the main branch, within --from/--to")
    parser.add_argument("--torus-max-steps", "--torus-steps", dest="torus_steps",
                        type=positive_int, default=40, metavar="K",
                        help="continuation steps per torus branch (default 40; --torus-steps "
                             "is the same option, as --max-steps of the main branch)")
    parser.add_argument("--torus-harmonics", type=int_range(1), default=8,
                        help="Fourier harmonics K of the invariant circle (default 8)")


def add_symmetry_argument(parser):
    """``--symmetry LABELS``: the states odd under the Z2 symmetry a ``--curve BP`` breaks."""
    parser.add_argument("--symmetry", default=None, metavar="LABELS",
                        help="--curve BP: comma-separated labels of the states that change "
                             "sign under the Z2 symmetry x -> Sx of the equations which the "
                             "pitchfork breaks (e.g. y,w); required with --curve BP")


def symmetry_labels(args, system) -> list[str] | None:
    """The ``--symmetry`` labels (None when not given), checked: required with ``--curve
    BP``, only with it, each one a state label of ``system`` (a one-line CommandError naming
    the valid ones otherwise)."""
    text = getattr(args, "symmetry", None)
    kind = getattr(args, "curve", None)
    if text is None:
        if kind == "BP":
            raise CommandError("--curve BP needs --symmetry LABELS: the states that change "
                               f"sign under the Z2 symmetry (valid labels: "
                               f"{list(system.labels)})")
        return None
    if kind != "BP":
        raise CommandError(f"--symmetry {text}: applies to --curve BP only")
    labels = [s.strip() for s in text.split(",") if s.strip()]
    if not labels:
        raise CommandError(f"--symmetry {text!r}: no state label given; valid: "
                           f"{list(system.labels)}")
    bad = [s for s in labels if s not in system.labels]
    if bad:
        raise CommandError(f"--symmetry {text}: unknown state{'s' if len(bad) > 1 else ''} "
                           f"{', '.join(bad)}; valid: {list(system.labels)}")
    if len(set(labels)) == len(system.labels):
        raise CommandError(f"--symmetry {text}: every state declared odd (the symmetric "
                           f"subspace is then the origin); give only the odd states")
    return labels


def check_curve_arguments(args, system) -> None:
    """One-line CommandError for incomplete --curve options, an unknown --param2 or a
    --symmetry that does not fit (:func:`symmetry_labels`)."""
    given = [getattr(args, k, None) is not None for k in ("curve", "param2", "to2")]
    if any(given) and not all(given):
        raise CommandError("--curve, --param2 and --to2 go together (e.g. --curve LP "
                           "--param2 F --to2 0.2)")
    if args.param2 is not None:
        check_parameter(system, args.param2, "--param2")
    if args.param2 is not None and args.param2 == args.param:
        raise CommandError(f"--param2 {args.param2}: must differ from --param")
    args.symmetry_labels = symmetry_labels(args, system)


def curves_and_tori(args, branch, problem, settings) -> dict:
    """``{"curves": [...], "tori": [...]}`` of ``--curve`` / ``--torus`` (keys only when asked).

    The curve starts at the first ``--curve`` point of ``branch`` (an entry of status
    ``"no_start"`` when there is none) and is continued by
    :func:`casfsi.continuation.continue_curve` (the command's step settings, the second
    parameter bounded by its start value and ``--to2``); the entry is
    :func:`casfsi.charts.curve_record`; with ``--curve BP`` the pitchfork curve breaking the
    ``--symmetry`` Z2 symmetry (``continue_curve(..., symmetry=labels)``) and the entry gains
    ``"symmetry": labels``. Each TR point gives a torus branch
    (:func:`casfsi.continuation.continue_torus`, Ω within ``--from``/``--to``), summarized by
    :func:`casfsi.continuation.torus_summary`. A point the library refuses (e.g. a TR point
    without a complex pair) is a one-line CommandError naming it.
    """
    from ..charts import curve_record, no_start_record
    out = {}
    if args.curve is not None:
        pts = [sp for sp in branch.special if sp.kind.value == args.curve]
        sym = getattr(args, "symmetry_labels", None)
        extra = {} if sym is None else {"symmetry": list(sym)}
        if not pts:
            out["curves"] = [{**no_start_record(args.curve, branch.param, args.param2),
                              **extra}]
        else:
            from ..continuation import continue_curve
            st = dataclasses.replace(settings, lam_min=-np.inf, lam_max=np.inf)
            try:
                cv = derived(args, "curve", lambda ck: continue_curve(
                    branch, pts[0], args.param2, to=args.to2, settings=st, problem=problem,
                    checkpoint=ck, **({} if sym is None else {"symmetry": sym})))
            except ValueError as err:
                raise CommandError(f"--curve {args.curve}: {err}") from None
            out["curves"] = [{**curve_record(cv), **extra}]
            print(f"{args.curve} curve in ({branch.param}, {args.param2}): {cv.status}, "
                  f"{len(cv.points)} points, codim-2 {[s.kind.value for s in cv.special]}")
    if args.torus:
        from ..continuation import continue_torus, torus_summary
        lo, hi = sorted([args.lam_from, args.lam_to])
        out["tori"] = []
        for k, sp in enumerate(branch.of_kind("TR"), start=1):
            eps = 1e-3 * max(max(sp.point.record.get("amplitude", {}).values(), default=0.0),
                             1e-3)
            corr = corrector_settings(args)  # --newton-max-iter etc. reach the torus too
            ts = dataclasses.replace(settings, ds=eps, ds_min=corr.get("ds_min", 1e-4 * eps),
                                     ds_max=settings.ds_max, max_steps=args.torus_steps,
                                     newton_tol=corr.get("newton_tol", 1e-8),
                                     newton_max_iter=corr.get("newton_max_iter", 12),
                                     lam_min=lo, lam_max=hi)
            try:
                tb = derived(args, f"torus-{k}", lambda ck: continue_torus(
                    branch, sp, ts, harmonics=args.torus_harmonics, amplitude0=eps,
                    checkpoint=ck))
            except ValueError as err:
                raise CommandError(f"--torus: {err}") from None
            out["tori"].append(torus_summary(tb))
            print(f"torus from TR at {branch.param}={sp.lam:.6g}: {len(tb)} circles, "
                  f"{tb.status}: {tb.message}")
    return out


def _pulsation(name: str) -> bool:
    return name == "flow.ratio" or name.startswith(("flow.a_v[", "flow.b_v[", "pressure.a_p[",
                                                    "pressure.b_p["))


def amplitude_param(args, system) -> str:
    """The forcing amplitude parameter: ``--amplitude-param``, else "flow.ratio" or "F"."""
    if args.amplitude_param is not None:
        if args.amplitude_param not in system.param_names:
            raise CommandError(f"--amplitude-param {args.amplitude_param}: not a parameter; "
                               f"valid: {list(system.param_names)}")
        return args.amplitude_param
    for name in ("flow.ratio", "F"):
        if name in system.param_names:
            return name
    raise CommandError("no forcing amplitude parameter found: give --amplitude-param")


def rest_state(system, p, amp_name):
    """State of the unforced system: the loaded static state for cases, else zeros."""
    if system.case is None:
        return np.zeros(system.n_states)
    from ..analysis.modes import static_state
    p0 = system.params({k: 0.0 for k in system.param_names if _pulsation(k) or k == amp_name},
                       base=p)
    st = static_state(system, p0)
    if st.status != "converged":  # a failed computation (exit 1), not bad input
        raise CommandFailed(f"static state not reached: {st.message}",
                            {"case": system.name, "status": "no_static_state",
                             "static": {"status": st.status, "message": st.message}})
    return np.concatenate([st.q, np.zeros(system.n_states - st.q.size)])


def response_system(args):
    """``(case, system, p)`` of :func:`~casfsi.commands.common.system_from_args`
    (``--case-set``, ``--inplane``); ``(None, system, p)`` for a reference system
    ``example:NAME``. A case goes through this module's name ``system_from_args`` (the one
    a test replaces by a hand-made System)."""
    if example_name(args) is not None:
        return system_from_args(args, examples=True)
    return system_from_args(args)


def _ramp_failed(args, case, system, fr, amp, sw_build):
    """The amplitude ramp stopped before its target: a failure of the computation
    (CommandFailed, exit 1) whose summary keeps the ramp's points for --json."""
    res = resolution_report(fr.problem, [fr.ramp], system.meta.get("inplane") == "quasi-static")
    summ = fr.ramp.summary()
    out = {"case": getattr(case, "name", system.name),
           "parameters": dict(zip(system.param_names, map(float, fr.problem.base_params))),
           "n_states": system.n_states, "status": "ramp_failed",
           "message": f"the ramp of {amp} stopped at {fr.ramp.status}: {fr.ramp.message}",
           "ramp": {"param": amp, "status": fr.ramp.status, "message": fr.ramp.message,
                    "special_points": summ["special_points"], "branch": summ["branch"]},
           "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s) + fr.build_s,
                            steps=fr.ramp.timing.get("steps", 0)),
           "resolution": res, "warnings": [res["message"]] if res["under_resolved"] else []}
    kept = args.json if getattr(args, "json", None) else "the summary (give --json PATH)"
    warn = f"\nWARNING: {res['message']}" if res["under_resolved"] else ""
    raise CommandFailed(f"the amplitude ramp of {amp} failed ({fr.ramp.status}): "
                        f"{fr.ramp.message}; its {len(fr.ramp.points)} points are kept in "
                        f"{kept}{warn}", out)


def _ramp_settings(settings, target):
    """The amplitude ramp's settings, as :func:`frequency_response` derives them from the
    command's settings (given explicitly when the main branch runs in checkpoint chunks)."""
    return dataclasses.replace(
        settings, detect=frozenset(), lam_min=-abs(target) - 1.0, lam_max=target,
        direction=1 if target >= 0 else -1, ds=min(abs(settings.ds), abs(target) / 4 or 0.01),
        stop_at=frozenset(), max_steps=max(200, settings.max_steps))


def _main_settings(args, settings):
    """Settings of the main branch, as :func:`frequency_response` derives them."""
    lo, hi = sorted([args.lam_from, args.lam_to])
    return dataclasses.replace(settings, direction=1 if args.lam_to >= args.lam_from else -1,
                               lam_min=lo, lam_max=hi)


def _resumed(args, system, p, settings):
    """``--resume``: the main branch continued from its checkpoint, as a FrequencyResponse
    (the problem is rebuilt from the checkpoint's mesh and parameters; the finished ramp is
    read from ``PATH.ramp.npz`` when it is there). A run interrupted before the main branch's
    first checkpoint resumes through :func:`frequency_response` instead (its ramp resumed)."""
    from ..continuation.branch import Branch
    from ..continuation.checkpoint import sibling_path
    from ..continuation.collocation import PeriodicProblem
    from ..continuation.periodic import FrequencyResponse
    saved = read_checkpoint_branch(args.resume)
    param = args.param
    desc = saved.problem_description or {}
    try:
        if desc.get("nodes", "equispaced") != args.nodes:
            raise ValueError(f"its nodes are {desc.get('nodes')!r}, not --nodes {args.nodes}")
        problem = PeriodicProblem(system, param, args.ntst, args.ncol,
                                  params=np.asarray(desc["base_params"], float),
                                  mesh=np.asarray(desc["mesh"], float), nodes=args.nodes)
    except (KeyError, ValueError) as err:
        raise CommandError(f"--resume {args.resume}: not a checkpoint of this frc run "
                           f"({err}); give the options of the interrupted run") from None
    t0 = time.perf_counter()
    branch = continue_checkpointed(problem, None, None, _main_settings(args, settings),
                                   checkpoint=args.checkpoint, every=args.checkpoint_every,
                                   resume=check_resumable(saved, problem, args.resume))
    ramp_path, ramp = sibling_path(args.resume, "ramp"), None
    if os.path.exists(ramp_path):
        try:
            ramp = Branch.load(ramp_path)
        except (OSError, KeyError, TypeError, ValueError) as err:
            raise CommandError(f"--resume {args.resume}: {ramp_path} not readable "
                               f"({err})") from None
        ramp.problem_description.pop("restart_state", None)
    return FrequencyResponse(ramp, branch, problem, time.perf_counter() - t0)


def _fresh(args, system, p, settings, amp):
    """The ramp and the main branch from the rest state (:func:`frequency_response`); with
    checkpoints the ramp is checkpointed in ``PATH.ramp.npz`` (and resumed from there) and
    the main branch runs in chunks saved to PATH."""
    from ..continuation.periodic import frequency_response
    ck = checkpointing(args)
    x_rest = rest_state(system, p, amp)
    first, ramp = settings, None
    if ck is not None:
        first = dataclasses.replace(settings, max_steps=min(args.checkpoint_every,
                                                            settings.max_steps))
        ramp = _ramp_settings(settings, float(p[system.param_index(amp)]))
    fr = derived(args, "ramp", lambda ramp_ck: frequency_response(
        system, args.lam_from, args.lam_to, amplitude_param=amp, x_rest=x_rest,
        ntst=args.ntst, ncol=args.ncol, nodes=args.nodes, settings=first, ramp_settings=ramp,
        params=p,
        param=None if args.param == system.forcing_parameter else args.param,
        ramp_checkpoint=ramp_ck))
    if ck is not None and fr.branch is not None:
        fr.branch = continue_checkpointed(
            fr.problem, None, None, _main_settings(args, settings), first=fr.branch,
            checkpoint=args.checkpoint, every=args.checkpoint_every)
    return fr


def resolution_report(problem, branches, condensed: bool = False) -> dict:
    """How well the mesh resolves the fastest modes of ``problem`` over ``branches``.

    Returns ``{"under_resolved", "stiffness_ratio": [start, end], "threshold",
    "flagged_points", "points", "message"}``: the ratio max|eig(∂f/∂x)|·h·T of
    :meth:`PeriodicProblem.stiffness_ratio` at the first and last point of the last branch,
    and the number of points (over all ``branches``) whose stability carries the
    under-resolution warning. ``condensed``: the in-plane coordinates are already
    quasi-static (the message then only advises a finer mesh).
    """
    from ..continuation.collocation import STIFF_RATIO_WARN
    pts = [pt for b in branches if b is not None for pt in b.points]
    flagged = [pt for pt in pts if pt.stability is not None
               and any("under-resolves" in w for w in pt.stability.warnings)]
    last = next((b for b in reversed(branches) if b is not None and b.points), None)
    ratios = []
    if last is not None:
        for pt in (last.points[0], last.points[-1]):
            ratios.append(float(problem.stiffness_ratio(pt.u, pt.lam)))
    under = bool(flagged) or any(r > STIFF_RATIO_WARN for r in ratios)
    msg = None
    if under and getattr(problem, "nodes", None) == "radau":
        msg = (f"the collocation mesh under-resolves the fastest modes (max|eig(df/dx)|·h·T ="
               f" {max(ratios, default=float('nan')):.3g} > {STIFF_RATIO_WARN:g}; "
               f"{len(flagged)} of {len(pts)} points flagged): with --nodes radau (L-stable) "
               f"their multipliers come out near 0, right for damped modes, but an instability "
               f"of those modes would be missed. Refine --ntst until the ratio is below "
               f"{STIFF_RATIO_WARN:g} (it scales as 1/ntst) to resolve them.")
    elif under:
        msg = (f"the collocation mesh under-resolves the fastest modes (max|eig(df/dx)|·h·T ="
               f" {max(ratios, default=float('nan')):.3g} > {STIFF_RATIO_WARN:g}; "
               f"{len(flagged)} of {len(pts)} points flagged): Floquet multipliers of those "
               f"modes come out near the unit circle, so stability and the LP/PD/TR/BP points "
               f"are doubtful. "
               + ("" if condensed else "For plates and shells use --inplane quasi-static "
                                       "(in-plane coordinates condensed); otherwise use "
                                       "--nodes radau "
                                       "(L-stable: damped fast modes get multipliers near 0) "
                                       "or r")
               + ("R" if condensed else "")
               + f"efine --ntst until the ratio is below {STIFF_RATIO_WARN:g} (it scales "
                 f"as 1/ntst).")
    return {"under_resolved": under, "stiffness_ratio": ratios, "threshold": STIFF_RATIO_WARN,
            "flagged_points": len(flagged), "points": len(pts), "message": msg}


def switched_text(kind, branch) -> str:
    """The summary line's account of ``--switch KIND``: ``"; switched at PD (Omega=1.2):
    41 points, status min_step"`` (the switched branch's status, e.g. a stop on min_step,
    shown beside the main one's), ``"; switched at PD: no PD point"``, or ``""``."""
    if not kind:
        return ""
    if branch is None:
        return f"; switched at {kind}: no {kind} point on the branch"
    start = f" ({branch.param}={branch.points[0].lam:.6g})" if branch.points else ""
    return (f"; switched at {kind}{start}: {len(branch.points)} points, status "
            f"{branch.status}")


def mesh_defaults(args, hints: dict):
    """Fill --ntst, --ncol, --ds-max, --max-steps not given from the case's
    ``[continuation]`` table, else the built-in defaults."""
    for name, default in (("ntst", 40), ("ncol", 4), ("ds_max", 0.05), ("max_steps", 1000)):
        if getattr(args, name, None) is None:
            setattr(args, name, hints.get(name, default))


def run(args) -> dict:
    from ..continuation import switch
    with Stopwatch() as sw_build:
        case, system, p = response_system(args)
    if not system.is_forced:
        raise CommandError(f"system {system.name!r} has no forcing parameter: frc needs a "
                           f"forced (pulsatile) case")
    check_parameter(system, args.param)
    if args.lam_from == args.lam_to:
        raise CommandError("--from and --to are equal")
    if args.param == system.forcing_parameter and min(args.lam_from, args.lam_to) <= 0.0:
        raise CommandError(f"--from {args.lam_from:g} --to {args.lam_to:g}: the forcing "
                           f"frequency {args.param} must stay > 0 (rad/s; 0 is an infinite "
                           f"period)")
    amp = amplitude_param(args, system)
    check_curve_arguments(args, system)
    mesh_defaults(args, getattr(case, "continuation", None) or {})
    settings = branch_settings(args, show_progress(args, default=False))
    check_checkpoint_every(args)
    with Stopwatch() as sw:
        from ..continuation.checkpoint import sibling_path
        if args.resume and (os.path.exists(args.resume)
                            or not os.path.exists(sibling_path(args.resume, "ramp"))):
            fr = _resumed(args, system, p, settings)
        else:
            fr = _fresh(args, system, p, settings, amp)
        branches = {"ramp": fr.ramp, "main": fr.branch}
        if fr.branch is None:
            _ramp_failed(args, case, system, fr, amp, sw_build)
        switched = None
        if args.switch:
            sps = [sp for sp in fr.branch.special if sp.kind.value == args.switch]
            if sps:
                lo, hi = sorted([args.lam_from, args.lam_to])
                st = dataclasses.replace(settings, lam_min=lo, lam_max=hi)
                switched = derived(args, "switched", lambda ck: switch(
                    fr.branch, sps[0], settings=st, problem=fr.problem, checkpoint=ck))
                branches["switched"] = switched
    steps = sum(b.timing.get("steps", 0) for b in branches.values() if b is not None)
    condensed = system.meta.get("inplane") == "quasi-static"
    resolution = resolution_report(fr.problem, [fr.ramp, fr.branch], condensed)
    summ = fr.branch.summary()
    for rec, sp in zip(summ["special_points"], fr.branch.special):
        rec["x0"] = [float(v) for v in sp.point.u[:system.n_states]]  # state at t = 0
    out = {"case": getattr(case, "name", system.name),
           "parameters": dict(zip(system.param_names, map(float, fr.problem.base_params))),
           "n_states": system.n_states,
           "method": f"orthogonal collocation (ntst={args.ntst}, ncol={args.ncol}, "
                     f"nodes={args.nodes}), Floquet "
                     f"multipliers by condensation; ramp of {amp} from 0, then {args.param}",
           "timing": timing(build_s=system.meta.get("build_s", sw_build.wall_s) + fr.build_s,
                            wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=steps),
           "inplane": system.meta.get("inplane", getattr(args, "inplane", "dynamic")),
           "special_points": summ["special_points"], "branch": summ["branch"],
           "status": fr.branch.status, "message": fr.branch.message,
           "resolution": resolution,
           "warnings": ([resolution["message"]] if resolution["under_resolved"] else [])
           + list(summ.get("warnings", []))}
    out.update(curves_and_tori(args, fr.branch, fr.problem, settings))
    if switched is not None:
        out["switched"] = switched.summary()
    elif args.switch:
        out["switched"] = {"status": "no_point", "message": f"no {args.switch} point found"}
    from ..plotting import save_plot
    from ..units import units_of
    drawn = [(b, n) for b, n in ((fr.branch, "frequency response"),
                                 (switched, f"switched at {args.switch}"))
             if b is not None and b.points]
    # amplitude max |x_0| over a period, its unit from the System (casfsi.units)
    draw_figure(args, out, lambda path: save_plot(
        [b for b, _ in drawn], path, y=system.labels[0], units=units_of(system),
        names=[n for _, n in drawn] if len(drawn) > 1 else None))
    found = [(sp["kind"], sp.get("params", {}).get(args.param))
             for sp in summ["special_points"]]
    summary_line(f"{args.param}: {args.lam_from:g} -> {args.lam_to:g}: "
                 f"{len(fr.branch.points)} points, status {fr.branch.status}; special points: "
                 f"{found}" + switched_text(args.switch, switched))
    if resolution["under_resolved"]:
        bar = "!" * 78
        print(f"{bar}\nWARNING: {resolution['message']}\n{bar}")
    return out
