"""Shared pieces of the periodic-orbit benchmarks: model factories, CLI options, JSON output.

Every benchmark system is a :class:`casfsi.System` built from a CasADi expression, forced by
``Omega`` (rad/s, period 2π/Ω), with states ``x`` (displacements) then ``v`` (velocities).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import casadi as ca
import numpy as np

from casfsi import System
from casfsi.atomic import write_json as _write_json
from casfsi.timing import Stopwatch


def oscillator(kind: str, *, zeta=0.05, alpha=1.0, F=0.1, Omega=1.0, eps=0.0,
               compile=True) -> System:
    """Single-degree-of-freedom forced oscillators.

    ``kind``: "duffing"  x'' + 2ζx' + x + αx³ = F cos Ωt;
    "twin_well"          x'' + 2ζx' − x + x³ = F cos Ωt (α multiplies x³);
    "mathieu_duffing"    x'' + 2ζx' + (1 + ε cos Ωt) x + αx³ = F cos Ωt.
    Parameters (all dimensionless, time in units of the linear period/2π): zeta, alpha, F,
    Omega (rad per unit time), eps.
    """
    lin = {"duffing": 1.0, "twin_well": -1.0, "mathieu_duffing": 1.0}
    if kind not in lin:
        raise ValueError(f"unknown oscillator {kind!r}; valid: {sorted(lin)}")
    x, v = ca.SX.sym("x"), ca.SX.sym("v")
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 5)
    z, a, F_, Om, e = (p[i] for i in range(5))
    stiff = lin[kind] + (e * ca.cos(Om * t) if kind == "mathieu_duffing" else 0)
    acc = -2 * z * v - stiff * x - a * x ** 3 + F_ * ca.cos(Om * t)
    return System.from_expr(ca.vertcat(v, acc), ca.vertcat(x, v), p, t,
                            param_names=["zeta", "alpha", "F", "Omega", "eps"],
                            defaults=[zeta, alpha, F, Omega, eps], labels=["x", "v"],
                            forcing_parameter="Omega", name=kind, compile=compile)


def chain(N: int = 2, *, zeta=0.05, alpha=1.0, F=0.1, Omega=1.0, k=0.5,
          compile=True) -> System:
    """Free-free chain of N Duffing oscillators, forcing on mass 1.

    x_i'' + 2ζ x_i' + x_i + α x_i³ + k Σ_{j=i±1, 1≤j≤N} (x_i − x_j) = F cos(Ωt) δ_{i1}.
    States ``x1..xN`` then ``v1..vN``; parameters zeta, alpha, F, Omega, k.
    """
    if int(N) < 1:
        raise ValueError(f"N must be >= 1, got {N}")
    N = int(N)
    x, v = ca.SX.sym("x", N), ca.SX.sym("v", N)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 5)
    z, a, F_, Om, kc = (p[i] for i in range(5))
    acc = []
    for i in range(N):
        cpl = sum((x[i] - x[j] for j in (i - 1, i + 1) if 0 <= j < N), ca.SX(0))
        force = F_ * ca.cos(Om * t) if i == 0 else 0
        acc.append(-2 * z * v[i] - x[i] - a * x[i] ** 3 - kc * cpl + force)
    labels = [f"x{i + 1}" for i in range(N)] + [f"v{i + 1}" for i in range(N)]
    return System.from_expr(ca.vertcat(v, *acc), ca.vertcat(x, v), p, t,
                            param_names=["zeta", "alpha", "F", "Omega", "k"],
                            defaults=[zeta, alpha, F, Omega, k], labels=labels,
                            forcing_parameter="Omega", name=f"chain{N}", compile=compile)


def base_parser(description: str, *, zeta=0.05, F=0.1, alpha=1.0, omega_from=0.5,
                omega_to=2.0, ntst=40, ncol=4, ds_max=0.05) -> argparse.ArgumentParser:
    """Parser with the options every benchmark shares (defaults shown in --help)."""
    ap = argparse.ArgumentParser(description=description,
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--zeta", type=float, default=zeta, help="damping ratio ζ")
    ap.add_argument("--F", type=float, default=F, help="forcing amplitude F")
    ap.add_argument("--alpha", type=float, default=alpha, help="cubic stiffness α")
    ap.add_argument("--omega-from", type=float, default=omega_from, help="start frequency Ω")
    ap.add_argument("--omega-to", type=float, default=omega_to, help="end frequency Ω")
    ap.add_argument("--ntst", type=int, default=ntst, help="collocation mesh intervals")
    ap.add_argument("--ncol", type=int, default=ncol, help="collocation points per interval")
    ap.add_argument("--ds-max", type=float, default=ds_max, help="largest arclength step")
    ap.add_argument("--tol", type=float, default=1e-10, help="Newton tolerance")
    ap.add_argument("--max-steps", type=int, default=2000, help="steps per branch")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    ap.add_argument("--json", type=Path, default=None, help="write the JSON summary here")
    return ap


def add_curve_options(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--curve KIND --param2 NAME --to2 VALUE``: a two-parameter curve from the first KIND
    point of the Ω branch (see :func:`run_curves`)."""
    ap.add_argument("--curve", choices=["LP", "PD", "TR"], default=None,
                    help="continue the two-parameter curve of the first special point of this "
                         "kind on the Omega branch (needs --param2 and --to2)")
    ap.add_argument("--param2", default=None, metavar="NAME",
                    help="second parameter of the curve (e.g. F, eps, zeta)")
    ap.add_argument("--to2", type=float, default=None, metavar="VALUE",
                    help="continue the curve until the second parameter reaches VALUE "
                         "(either direction)")
    return ap


class CurveOptionError(ValueError):
    """Bad --curve/--param2/--to2 options (a usage error of the benchmark CLI)."""


def check_curve_options(args, system) -> None:
    """One-line CurveOptionError for incomplete --curve options or an unknown --param2."""
    given = [args.curve is not None, args.param2 is not None, args.to2 is not None]
    if any(given) and not all(given):
        raise CurveOptionError("--curve, --param2 and --to2 go together (e.g. --curve LP "
                               "--param2 F --to2 0.2)")
    if args.param2 is not None and args.param2 not in system.param_names:
        raise CurveOptionError(f"--param2: unknown parameter {args.param2!r}; valid: "
                               f"{list(system.param_names)}")


def run_curves(branch, problem, args) -> tuple[list, dict]:
    """The ``"curves"`` JSON list (empty without --curve) and the curves' timing.

    Each entry: ``{"kind", "start": {Ω: .., NAME: ..}, "params": {Ω: [...], NAME: [...]},
    "special_points": [{"kind", "params"}], "status", "message"}``; a branch without a point
    of the kind gives status ``"no_start"``.
    """
    from casfsi.charts import curve_record, no_start_record
    from casfsi.continuation.curves import continue_curve
    if getattr(args, "curve", None) is None:
        return [], {}
    om = branch.param if branch is not None else "Omega"
    pts = [sp for sp in (branch.special if branch is not None else [])
           if sp.kind.value == args.curve]
    if not pts:
        return [no_start_record(args.curve, om, args.param2)], {}
    with Stopwatch() as timer:
        cv = continue_curve(branch, pts[0], args.param2, to=args.to2,
                            settings=settings_from_args(args), problem=problem)
    steps = int(cv.timing.get("steps", 0))
    entry = curve_record(cv)
    timing = {"cpu_s": timer.cpu_s, "wall_s": timer.wall_s, "steps": steps,
              "cpu_per_step_s": timer.cpu_s / steps if steps else None}
    return [entry], timing


def report_curves(curves: list, timing: dict) -> None:
    """One line per curve: kind, status, codimension-two points, CPU per step."""
    for c in curves:
        kinds = [sp["kind"] for sp in c["special_points"]]
        per = timing.get("cpu_per_step_s")
        print(f"  {c['kind']} curve: {c['status']} ({len(next(iter(c['params'].values())))} "
              f"points), codim-2 {kinds}" + (f", {1e3 * per:.1f} ms CPU/step" if per else ""),
              flush=True)


def write_json(path, summary: dict) -> None:
    """Write ``summary`` with :func:`casfsi.atomic.write_json` (atomic, numpy-safe; folder
    created); nothing when ``path`` is None."""
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        _write_json(path, summary)


def settings_from_args(args, **over):
    """ContinuationSettings of a benchmark run from its CLI options."""
    from casfsi.continuation.core import ContinuationSettings
    kw = dict(ds=min(0.01, args.ds_max), ds_max=args.ds_max, max_steps=args.max_steps,
              newton_tol=args.tol, progress=not args.quiet, progress_every=25)
    kw.update(over)
    return ContinuationSettings(**kw)


def special_summary(sp, index_offset: int = 0, branch_name: str = "main") -> dict:
    """JSON record of one special point: kind, parameters (flat and nested), amplitudes."""
    pt = sp.point
    out = {"kind": sp.kind.value, "index": int(sp.index) + index_offset, "branch": branch_name,
           "status": sp.status, "params": dict(pt.params),
           "amplitude": dict(pt.record.get("amplitude", {})),
           "period": pt.record.get("period")}
    out.update(pt.params)
    nx = len(pt.record.get("amplitude", {}))
    if nx:
        out["x0"] = [float(v) for v in np.asarray(pt.u)[:nx]]  # state at t = 0 (restart)
    mu = sp.data.get("multipliers")
    if mu is None and pt.stability is not None:
        mu = pt.stability.values
    if mu is not None:
        out["multipliers"] = [[float(np.real(m)), float(np.imag(m))] for m in np.asarray(mu)]
    for key in ("multiplier_error", "theta", "neutral_saddle"):
        if key in sp.data:
            out[key] = sp.data[key]
    if sp.data.get("warnings"):
        out["warnings"] = list(sp.data["warnings"])
    return out


def branch_summary(branch, labels) -> dict:
    """Compact table of a branch: parameter values, amplitudes per label, stability."""
    pts = branch.points
    return {"status": branch.status, "message": branch.message,
            "params": {branch.param if hasattr(branch, "param") else "lam":
                       [p.lam for p in pts]},
            "amplitude": {lab: [p.record["amplitude"][lab] for p in pts] for lab in labels},
            "stable": [None if p.stability is None else bool(p.stability.stable) for p in pts]}


def summary(name: str, system, args, branches: dict, build_s: float, timer: Stopwatch,
            steps: int) -> dict:
    """The benchmark JSON summary (the casfsi schema plus per-branch tables)."""
    labels = [lab for lab in system.labels if not lab.startswith("v")]
    special = []
    for bname, br in branches.items():
        if br is None:
            continue
        special += [special_summary(sp, 0, bname) for sp in br.special]
    return {"case": name, "parameters": {k: float(v) for k, v in
                                         zip(system.param_names, system.defaults)},
            "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "n_states": system.n_states,
            "timing": _timing(build_s, timer, steps),
            "special_points": special,
            "branches": {k: branch_summary(b, labels) for k, b in branches.items()
                         if b is not None},
            "branch": branch_summary(branches["main"], labels) if branches.get("main") else {}}


def _timing(build_s: float, timer: Stopwatch, steps: int) -> dict:
    """The benchmark's ``timing`` block. ``build_s`` (wall) and, when the kernels were built
    apart (:func:`run_frequency_response`), ``build_cpu_s`` with the compiler's CPU
    (``build_compiler_cpu_s``); ``wall_s``/``cpu_s`` are of the continuation steps only (the
    build is not counted twice); ``cpu_per_step_s`` = cpu_s / steps."""
    out = {"build_s": build_s, "wall_s": getattr(timer, "steps_wall_s", timer.wall_s),
           "cpu_s": timer.cpu_s, "steps": int(steps),
           "cpu_per_step_s": timer.cpu_s / steps if steps else None}
    build = getattr(timer, "build", None)
    if build is not None:
        out.update(build_kernels_s=build.wall_s, build_cpu_s=build.total_cpu_s,
                   build_compiler_cpu_s=build.child_cpu_s)
    return out


def steps_of(*branches) -> int:
    """Total continuation steps of the given branches (None skipped)."""
    return int(sum(b.timing.get("steps", 0) for b in branches if b is not None))


def build_kernels(system, args, **kw) -> Stopwatch:
    """Build (compile, or load from the cache) the collocation kernels of ``system`` at the
    benchmark's mesh before any clock of the steps starts; returns the build's Stopwatch
    (``total_cpu_s`` includes the C compiler, a child process)."""
    from casfsi.continuation.periodic import PeriodicProblem
    with Stopwatch() as sw:
        PeriodicProblem(system, "F", args.ntst, args.ncol, **kw)
    return sw


def run_frequency_response(system, args, x_rest=None, **kw):
    """Frequency response from the CLI options: (FrequencyResponse, Stopwatch of the steps).

    The kernels are built first (:func:`build_kernels`, timed apart: ``timer.build``); the
    returned timer covers the continuation (ramp and Ω run), whose own kernel set-up is then
    a cache hit, measured as ``fr.build_s`` (wall) and subtracted from the steps' wall time
    (``timer.steps_wall_s``)."""
    from casfsi.continuation.periodic import frequency_response
    build = build_kernels(system, args, **kw)
    with Stopwatch() as timer:
        fr = frequency_response(system, args.omega_from, args.omega_to, amplitude=args.F,
                                x_rest=x_rest, ntst=args.ntst, ncol=args.ncol,
                                settings=settings_from_args(args), **kw)
    timer.build = build
    timer.steps_wall_s = timer.wall_s - fr.build_s
    return fr, timer


def report(name: str, out: dict) -> None:
    """One progress line after a benchmark run."""
    t = out["timing"]
    kinds = {}
    for sp in out["special_points"]:
        kinds[sp["kind"]] = kinds.get(sp["kind"], 0) + 1
    print(f"{name}: {t['steps']} steps, build {t['build_s']:.2f} s, "
          f"{1e3 * (t['cpu_per_step_s'] or 0):.1f} ms CPU/step, special points {kinds}",
          flush=True)
