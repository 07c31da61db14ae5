"""Bifurcation diagram of Poincaré sections over a parameter sweep (brute force).

``casfsi poincare CASE --param NAME --from A --to B --steps K`` steps NAME from A to B; each
step restarts from the previous final state plus a small seeded perturbation, discards
``--transient`` forcing periods and records ``--record`` stroboscopic points (forced systems)
or the crossings of ``--section LABEL=VALUE`` (autonomous systems). ``--both`` adds the
reverse sweep B -> A (hysteresis); the two sweeps are independent and run in parallel
(``--scheduler process|dask|serial``, ``--workers``, ``--address``), checkpointed with
``--checkpoint DIR``. The summary lists the detected period (k <= 16) at each value; the
figure shows the section coordinate ``--coordinate LABEL`` as dots over the parameter.
"""
from __future__ import annotations

import numpy as np

from .common import (CommandError, CommandFailed, Stopwatch, check_scheduler, draw_figure,
                     finite_state,
                     finite_float, int_range, nonneg_float, positive_float,
                     positive_int, show_progress, system_from_args)


def add_arguments(parser):
    from ._dynamics_args import add_sweep_arguments
    parser.add_argument("--param", required=True, help="swept parameter (System name)")
    parser.add_argument("--from", dest="start", type=finite_float, required=True,
                        help="first value")
    parser.add_argument("--to", dest="stop", type=finite_float, required=True,
                        help="last value")
    parser.add_argument("--steps", type=int_range(2), required=True,
                        help="number of values of --param in the sweep, >= 2 (a sweep's size, "
                             "not continuation steps: those are --max-steps of static, frc, "
                             "diagram)")
    parser.add_argument("--both", action="store_true", help="also sweep back from B to A")
    parser.add_argument("--transient", type=nonneg_float, default=200.0,
                        help="periods (or s) discarded at each step (default 200)")
    parser.add_argument("--record", type=positive_int, default=64,
                        help="section points recorded per step (default 64)")
    parser.add_argument("--adaptive", action="store_true",
                        help="forced systems: stop each transient as soon as the section is "
                             "periodic (blocks of --record >= 33 periods, at most --transient)")
    parser.add_argument("--section", metavar="LABEL=VALUE",
                        help="hyperplane section of an autonomous system, e.g. z=27")
    parser.add_argument("--maxima", metavar="NAME",
                        help="forced systems: record the maxima of a state or observable "
                             "(e.g. w/h) instead of the stroboscopic section")
    parser.add_argument("--record-time", type=positive_float, default=100.0,
                        help="recorded time per step of an autonomous system, s")
    parser.add_argument("--coordinate", help="state plotted (default: the first)")
    add_sweep_arguments(parser)


def run(args) -> dict:
    from ._dynamics_args import case_label, initial_state, integrator_from_args, spec_from_args
    from ..dynamics.poincare import DiagramSettings, HyperplaneSection
    from ..dynamics.sweep import DiagramJob, SweepSettings, run_sweep
    check_scheduler(args)
    case, system, p = system_from_args(args, examples=True)
    name, spec = case_label(args, case), spec_from_args(args)
    if args.steps < 2:
        raise CommandError(f"--steps {args.steps}: need at least 2 values")
    if args.start == args.stop:
        raise CommandError(f"--from {args.start:g} --to {args.stop:g}: the same value; the "
                           f"sweep needs two different ends")
    if args.section and (args.maxima or system.is_forced):
        raise CommandError(f"--section {args.section}: "
                           + ("--maxima defines the section" if args.maxima else
                              f"{name} is forced: its section is stroboscopic (once per "
                              f"forcing period); --section is for autonomous systems"))
    if args.coordinate and args.coordinate not in system.labels \
            and args.coordinate not in getattr(system, "observables", {}):
        raise CommandError(f"--coordinate {args.coordinate}: not a state or observable; "
                           f"valid: {list(system.labels) + list(getattr(system, 'observables', {}))}")
    try:
        system.param_index(args.param)
    except ValueError as err:
        raise CommandError(f"--param: {err}") from None
    section = None
    if args.maxima:
        from ..dynamics.poincare import maxima_section
        try:
            section = maxima_section(system, args.maxima)
        except ValueError as err:
            raise CommandError(f"--maxima: {err}") from None
    elif not system.is_forced:
        if not args.section:
            raise CommandError("poincare: autonomous system, give --section LABEL=VALUE")
        lab, _, val = args.section.partition("=")
        try:
            section = HyperplaneSection.coordinate(system.labels, lab.strip(), float(val))
        except ValueError as err:
            raise CommandError(f"--section: {err}") from None
    try:
        dset = DiagramSettings(transient=args.transient, record=args.record, section=section,
                               record_time=args.record_time,
                               adaptive=bool(args.adaptive and system.is_forced))
        ist = integrator_from_args(args)
        sweep = SweepSettings(scheduler=args.scheduler, workers=args.workers,
                              address=args.address, checkpoint_dir=args.checkpoint,
                              progress=show_progress(args))
    except ValueError as err:
        raise CommandError(str(err)) from None
    values = np.linspace(args.start, args.stop, args.steps)
    x0 = finite_state(initial_state(system, args.x0))
    # the fixed parameters travel with each item: the job rebuilds the System from `spec`
    base = {k: float(v) for k, v in zip(system.param_names, p)}
    items = [{"values": values, "params": base}]
    if args.both:
        items.append({"values": values[::-1], "params": base})
    job = DiagramJob(spec, args.param, tuple(x0), dset, rtol=ist.rtol, atol=ist.atol,
                     checkpoint_dir=args.checkpoint)
    if args.scheduler == "serial" or len(items) == 1:
        sweep = SweepSettings(scheduler="serial", checkpoint_dir=args.checkpoint,
                              progress=show_progress(args))
    with Stopwatch() as sw:
        res = run_sweep(job, items, sweep)
    diagrams = [d for d in res.results if d is not None]
    summary = {"case": name, "parameters": base, "n_states": system.n_states,
               "timing": {"build_s": float(system.build_s), "wall_s": sw.wall_s,
                          "cpu_s": float(sum(d.timing.get("cpu_s", 0.0) for d in diagrams)),
                          "steps": None, "cpu_per_step_s": None},
               "param": args.param, "sweeps": [d.summary() for d in diagrams],
               "failed": res.failed, "scheduler": args.scheduler}
    for d in diagrams:
        print(f"poincare {name}: {d.direction} sweep of {args.param}")
        for v, k, st in zip(d.values, d.periods, d.status):
            print(f"  {args.param} = {v:.6g}: "
                  f"{'period ' + str(k) if k else 'no period <= 16'}"
                  f"{'' if st == 'ok' else ' (' + st + ')'}")
    if diagrams:
        draw_figure(args, summary, lambda path: _plot(diagrams, args, name, system, path))
    if res.failed:
        raise CommandFailed(f"{len(res.failed)} sweep(s) failed: {res.failed}", summary)
    return summary


def _plot(diagrams, args, name, system, path):
    from ..dynamics import plots
    coord = args.coordinate or args.maxima or system.labels[0]
    ax = plots.diagram_plot(diagrams, coord, system=system)
    ax.set_title(f"{name}: Poincaré sections over {args.param}")
    plots.save(ax, path)
