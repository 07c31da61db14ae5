"""Lyapunov spectrum of the response of a case, and its classification.

``casfsi lyapunov CASE`` integrates the variational equations (compiled with CasADi) with
CVODES and re-orthonormalises the tangent vectors by QR every ``--interval`` s (default: the
forcing period); the exponents are averaged over ``--duration`` periods (s for autonomous
systems) after ``--transient``. The response is classified (periodic of period k <= 16,
quasi-periodic, chaotic, hyperchaotic) from the stroboscopic points and the exponents
together, with the evidence in the summary. ``--plot`` draws the convergence of the
exponents and the Poincaré section.

With ``--param NAME --from A --to B --steps K`` (forced systems) the spectrum and class are
computed at K values, as independent runs from the same start, in parallel
(``--scheduler process|dask|serial``, ``--workers``, ``--address``, ``--checkpoint DIR``);
the figure is the largest exponent over NAME, coloured by class.
"""
from __future__ import annotations

import numpy as np

from ..verbosity import summary_line
from .common import (CommandError, CommandFailed, Stopwatch, check_scheduler, draw_figure,
                     finite_state,
                     finite_float, nonneg_float, positive_float, positive_int,
                     show_progress, system_from_args)


def add_arguments(parser):
    from ._dynamics_args import add_sweep_arguments
    parser.add_argument("--exponents", type=positive_int, default=None,
                        help="number of largest exponents (default: all)")
    parser.add_argument("--transient", type=nonneg_float, default=200.0,
                        help="discarded first: periods (forced) or s (default 200)")
    parser.add_argument("--duration", type=positive_float, default=1000.0,
                        help="averaging length: periods (forced) or s (default 1000)")
    parser.add_argument("--interval", type=positive_float, default=None,
                        help="re-orthonormalisation interval, s (default: T, or 0.5 s)")
    parser.add_argument("--section-points", type=positive_int, default=128,
                        help="stroboscopic points used for the classification (forced)")
    parser.add_argument("--param", help="sweep this parameter (forced systems)")
    parser.add_argument("--from", dest="start", type=finite_float, help="first value of --param")
    parser.add_argument("--to", dest="stop", type=finite_float, help="last value of --param")
    parser.add_argument("--steps", type=positive_int, default=11,
                        help="number of values of --param in the sweep (default 11; a sweep's "
                             "size, not continuation steps: those are --max-steps of static, "
                             "frc, diagram)")
    add_sweep_arguments(parser)


def run(args) -> dict:
    from ..dynamics.classify import classify
    from ._dynamics_args import case_label, initial_state, integrator_from_args, spec_from_args
    from ..dynamics.lyapunov import LyapunovSettings, lyapunov_spectrum
    from ..dynamics.poincare import stroboscopic
    check_scheduler(args)
    case, system, p = system_from_args(args, examples=True)
    name, spec = case_label(args, case), spec_from_args(args)
    if args.param:
        return _sweep(args, name, system, p, spec)
    for option, value in (("--checkpoint", args.checkpoint), ("--workers", args.workers),
                          ("--address", args.address)):
        if value is not None:   # accepted and ignored before: say so
            raise CommandError(f"{option} {value}: a single Lyapunov run (no --param) is one "
                               f"integration, neither distributed nor checkpointed; {option} "
                               f"applies to sweeps (--param NAME --from A --to B)")
    ist = integrator_from_args(args)
    if args.exponents is not None and args.exponents > system.n_states:
        raise CommandError(f"--exponents {args.exponents}: the system has {system.n_states} "
                           f"states (at most {system.n_states} exponents)")
    try:
        ls = LyapunovSettings(n_exponents=args.exponents, transient=args.transient,
                              duration=args.duration, interval=args.interval, integrator=ist,
                              progress_every=max(1, int(args.duration) // 10))
    except ValueError as err:
        raise CommandError(str(err)) from None
    x0 = finite_state(initial_state(system, args.x0))
    with Stopwatch() as sw:
        res = lyapunov_spectrum(system, x0, p, ls, progress=show_progress(args))
        sec = None
        if system.is_forced and res.status == "ok":
            sec = stroboscopic(system, res.final, p, periods=args.section_points, transient=0,
                               settings=ist)
    points = sec.x if sec is not None else np.zeros((0, system.n_states))
    if sec is None and system.is_forced:
        cls = None
    else:
        cls = classify(points, res.exponents, forced=system.is_forced, spread=res.spread)
        if not system.is_forced:
            cls.evidence["note"] = ("autonomous: the class rests on the exponents only (no "
                                    "section was computed)")
    summary = res.summary()
    summary["case"] = name
    summary["timing"].update(wall_s=sw.wall_s, cpu_s=sw.cpu_s)
    summary["classification"] = cls.summary() if cls is not None else None
    lam = ", ".join(f"{v:.5g}" for v in res.exponents)
    span = res.times[-1] if res.times.size else 0
    summary_line(f"lyapunov {name}: exponents [{lam}] 1/s over {span:.6g} s"
                 f"; Kaplan-Yorke dimension {res.kaplan_yorke:.4g}"
                 f"; {cls.label if cls else 'unclassified'}")
    def draw(path):
        from ..dynamics import plots
        fig, axs = plots.new_axes(1, 2 if sec is not None else 1)
        axs = np.atleast_1d(axs)
        plots.lyapunov_plot(res, ax=axs[0])
        if sec is not None:
            lab = system.labels
            plots.section_plot(sec, lab[0], lab[len(lab) // 2] if len(lab) > 1 else lab[0],
                               ax=axs[1], title=f"{name}: section ({cls.label})",
                               system=system)
        plots.save(fig, path)
    draw_figure(args, summary, draw)
    if res.status != "ok":
        raise CommandFailed(f"Lyapunov run failed: {res.message}", summary)
    return summary


def _sweep(args, name, system, p, spec) -> dict:
    from ._dynamics_args import initial_state
    from ..dynamics.sweep import LyapunovJob, SweepSettings, run_sweep
    if not system.is_forced:
        raise CommandError("lyapunov --param: forced systems only")
    if args.start is None or args.stop is None or args.steps < 1:
        raise CommandError("lyapunov --param NAME needs --from A --to B [--steps K >= 1]")
    try:
        system.param_index(args.param)
        sweep = SweepSettings(scheduler=args.scheduler, workers=args.workers,
                              address=args.address, checkpoint_dir=args.checkpoint,
                              progress=show_progress(args))
    except ValueError as err:
        raise CommandError(str(err)) from None
    base = {k: float(v) for k, v in zip(system.param_names, p)}
    job = LyapunovJob(spec, args.param, tuple(finite_state(initial_state(system, args.x0))),
                      periods=args.section_points, transient=args.transient,
                      duration=args.duration, params=tuple(sorted(base.items())),
                      rtol=args.rtol, atol=args.atol)
    values = np.linspace(args.start, args.stop, args.steps)
    with Stopwatch() as sw:
        res = run_sweep(job, list(values), sweep)
    rows = []
    for r in res.results:
        if r is None:
            continue
        rows.append({"value": r["value"], "label": r["label"], "kind": r["kind"],
                     "period": r["period"], "exponents": np.asarray(r["exponents"]).tolist(),
                     "spread": np.asarray(r["spread"]).tolist(),
                     "kaplan_yorke": r["kaplan_yorke"]})
        lam = ", ".join(f"{v:.4g}" for v in r["exponents"])
        print(f"  {args.param} = {r['value']:.6g}: [{lam}] {r['label']}")
    summary = {"case": name, "parameters": base, "n_states": system.n_states,
               "timing": {"build_s": float(system.build_s), "wall_s": sw.wall_s,
                          "cpu_s": sw.cpu_s, "steps": None, "cpu_per_step_s": None},
               "param": args.param, "sweep": rows, "failed": res.failed,
               "scheduler": args.scheduler}
    def draw(path):
        from ..dynamics import plots
        from ..units import units_of
        ax = plots.exponent_diagram(res.results, args.param, units=units_of(system))
        ax.set_title(f"{name}: Lyapunov exponent over {args.param}")
        plots.save(ax, path)
    if rows:
        draw_figure(args, summary, draw)
    if res.failed:
        raise CommandFailed(f"{len(res.failed)} value(s) failed: {res.failed}", summary)
    return summary
