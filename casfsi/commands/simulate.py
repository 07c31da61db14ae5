"""Integrate a case over N forcing periods (CVODES): time histories, spectrum, section.

``casfsi simulate CASE --periods N`` integrates the model of CASE (or ``example:ueda``,
``example:lorenz``, ...) from rest (or ``--x0 LABEL=VALUE``), discards ``--transient``
periods and records N periods with ``--samples`` outputs per period. The summary holds the
amplitudes, the stroboscopic period detected (k <= 16), the leading harmonics of the first
signal and the solver statistics; ``--out FILE.npz`` saves the Trajectory; ``--plot`` draws
time history, phase portrait, amplitude spectrum (log scale) and stroboscopic section.
Autonomous systems take ``--duration`` (s) instead of periods.
"""
from __future__ import annotations

import os

import numpy as np

from ..verbosity import summary_line
from .common import (CommandFailed, Stopwatch, draw_figure, nonneg_float, output_file,
                     positive_float, positive_int, show_progress, system_from_args)


def add_arguments(parser):
    from ._dynamics_args import add_integrator_arguments
    parser.add_argument("--periods", type=positive_float, default=None,
                        help="recorded forcing periods (forced systems)")
    parser.add_argument("--duration", type=positive_float, default=None,
                        help="recorded time, s (autonomous systems)")
    parser.add_argument("--transient", type=nonneg_float, default=0.0,
                        help="discarded first: periods (forced) or s (default 0)")
    parser.add_argument("--samples", type=positive_int, default=64,
                        help="output samples per period (default 64)")
    parser.add_argument("--signal", action="append", default=[],
                        help="state label or observable to analyse (repeatable; default: "
                             "the observables, else the first state)")
    parser.add_argument("--out", metavar="FILE.npz", type=output_file((".npz",)),
                        help="save the Trajectory")
    add_integrator_arguments(parser)


def run(args) -> dict:
    from ._dynamics_args import case_label, initial_state, integrator_from_args
    from ..dynamics.integrate import simulate
    from ..dynamics.poincare import detect_period
    from ..dynamics.spectra import amplitude_spectrum, signal
    from .common import CommandError
    case, system, p = system_from_args(args, examples=True)
    name = case_label(args, case)
    settings = integrator_from_args(args)
    x0 = initial_state(system, args.x0)
    with Stopwatch() as sw:
        try:
            if system.is_forced:
                if args.periods is None:
                    raise CommandError("simulate: give --periods N for a forced system")
                tr = simulate(system, x0, p, periods=args.periods, samples_per_period=args.samples,
                              transient=args.transient, settings=settings,
                              progress=show_progress(args))
            else:
                if args.duration is None:
                    raise CommandError("simulate: give --duration S for an autonomous system")
                tr = simulate(system, x0, p, duration=args.duration, transient=args.transient,
                              settings=settings, dt=args.duration / max(1, args.samples * 50),
                              progress=show_progress(args))
        except ValueError as err:
            raise CommandError(f"simulate: {err}") from None
    names = args.signal or list(system.observables)[:2] or [system.labels[0]]
    summary = tr.summary()
    summary["case"] = name
    summary["timing"].update(wall_s=sw.wall_s, cpu_s=sw.cpu_s)
    signals = {}
    for nm in names:
        try:
            y = signal(tr, nm, system)
        except ValueError as err:
            raise CommandError(str(err)) from None
        entry = {"max": float(np.max(y)), "min": float(np.min(y)),
                 "amplitude": float(0.5 * (np.max(y) - np.min(y)))}
        if system.is_forced and tr.t.size > 8:
            Om = 2 * np.pi / tr.meta["period"]
            spec = amplitude_spectrum(tr.t[:-1], y[:-1], name=nm)
            entry["harmonics"] = [{"label": lab, "omega": w, "amplitude": a}
                                  for lab, w, a in spec.harmonics(Om, rel_threshold=1e-3,
                                                                  prominence=10.0)[:12]]
        signals[nm] = entry
    summary["signals"] = signals
    if system.is_forced:
        strobe = tr.x[::args.samples]
        summary["stroboscopic"] = {"points": int(strobe.shape[0]),
                                   "period": detect_period(strobe, 1e-5)
                                   if strobe.shape[0] > 2 else None, "tolerance": 1e-5}
    if args.out:
        # the checked target: a symlink's file is written, the link kept
        summary["trajectory_file"] = str(tr.save(os.path.realpath(args.out)))
    draw_figure(args, summary, lambda path: _plot(tr, system, names, path, args.samples,
                                                          args.transient))
    summary_line(f"simulate {name}: {tr.t.size} samples, t in [{tr.t[0]:.6g}, {tr.t[-1]:.6g}] s, "
          f"{tr.stats.get('steps', 0)} steps, {sw.wall_s:.2f} s wall, status {tr.status}")
    for nm, e in signals.items():
        print(f"  {nm}: min {e['min']:.6g}, max {e['max']:.6g}")
    if not tr.ok:
        raise CommandFailed(f"integration failed: {tr.message}", summary)
    return summary


def _plot(tr, system, names, path, samples, transient=0.0):
    """Time history (t in s), phase portrait, spectrum and stroboscopic section; when no
    ``--transient`` was discarded, the first half of the recorded periods is left out of the
    section and phase-portrait dots (it is the transient from the start state). Returns the
    Figure."""
    from ..dynamics import plots
    from ..dynamics.spectra import amplitude_spectrum, signal
    fig, axs = plots.new_axes(2, 2)
    plots.time_history(tr, names, system, ax=axs[0])
    lab = list(tr.labels)
    n = len(lab) // 2
    xl, yl = (lab[0], lab[n]) if len(lab) % 2 == 0 and n else (lab[0], lab[min(1, len(lab) - 1)])
    strobe, skip = None, 0
    if system.is_forced:
        strobe = tr.after(tr.t[0])
        strobe.t, strobe.x = tr.t[::samples], tr.x[::samples]
        skip = strobe.t.size // 2 if not transient and strobe.t.size >= 4 else 0
    settled = None
    if strobe is not None:
        settled = strobe.after(strobe.t[skip]) if skip else strobe
    plots.phase_portrait(tr, xl, yl, ax=axs[1], section=settled, system=system)
    y = signal(tr, names[0], system)
    spec = amplitude_spectrum(tr.t[:-1], y[:-1], name=names[0])
    plots.spectrum_plot(spec, 2 * np.pi / tr.meta["period"] if system.is_forced else None,
                        ax=axs[2], system=system)
    if strobe is not None:
        plots.section_plot(strobe, xl, yl, ax=axs[3], system=system, skip=skip)
    else:
        plots.time_history(tr, [yl], system, ax=axs[3])
    plots.save(fig, path)
    return fig
