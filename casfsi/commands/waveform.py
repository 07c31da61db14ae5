"""Fit Fourier series to sampled waveforms; print the packaged stand-in waveforms (physics.md §10).

``casfsi waveform fit FILE|NAME [--harmonics N | --tol T] [--period T] [--radius R]
[--windkessel R1,R2,C] [--json PATH] [--plot PATH]``: FILE has two columns, time (s) and the
quantity (``#`` comments allowed), or packaged data by name
(``uta_inlet_flow``: the aortic inflow record of docs/physics.md §10, flow rate in m³/s). N harmonics by periodic least squares, N given or the
smallest whose relative L2 truncation error is ≤ T (default: --tol 0.01). The period defaults
to the record's span t_last − t_first (a closed record, whose last sample repeats the first
phase, as the openBF files); give --period for an open record. With --radius R the second
column is a flow rate Q (m³/s), fitted as the mean velocity U = Q/(πR²) in m/s; with
--windkessel also the pressure of a 3-element Windkessel, harmonic by harmonic.

``casfsi waveform stand-in [--variant stand-in|rest|exercise]``: the packaged coefficients
(rest: JSV 2016 style, Ū = 0.07387 m/s, peak 0.61 m/s; exercise: the stand-in × 2.31 m/s /
its maximum).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..data import data_path
from ..physics import waveforms as wf
from ..verbosity import summary_line
from .common import CommandError, draw_figure, positive_float, positive_int

CASE_ARGUMENT = "none"
VARIANTS = ("stand-in", "rest", "exercise")


def SET_PARAMETERS(args) -> dict:
    """``--set NAME=VALUE`` names (each the same as its option): fit: period (s), radius (m);
    stand-in has none."""
    return {"period": "period", "radius": "radius"} if args.action == "fit" else {}


#: units of the second column of the packaged records (casfsi/data/README.md)
PACKAGED_UNITS = {"uta_inlet_flow": "m^3/s"}


def add_arguments(parser):
    parser.add_argument("action", choices=("fit", "stand-in"),
                        help="fit: fit a sampled record; stand-in: print packaged coefficients")
    parser.add_argument("file", metavar="FILE", nargs="?",
                        help="two-column record (time in s, quantity) for 'fit': a file, or "
                             "packaged data by name (uta_inlet_flow: aortic flow rate, m³/s)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--harmonics", type=positive_int, metavar="N",
                       help="number of harmonics")
    group.add_argument("--tol", type=positive_float, metavar="T",
                       help="relative L2 truncation error that chooses N (default 0.01)")
    parser.add_argument("--period", type=positive_float, metavar="T",
                        help="period in s (default: the record's span, a closed record)")
    parser.add_argument("--unit", default=None, metavar="TEXT",
                        help="unit of the record's second column (default: m^3/s for the "
                             "packaged uta_inlet_flow, else unstated); with --radius the fit "
                             "is of the velocity in m/s")
    parser.add_argument("--radius", type=float, metavar="R",
                        help="tube radius in m: the record is a flow rate Q, fitted as Q/(πR²)")
    parser.add_argument("--windkessel", metavar="R1,R2,C",
                        help="also the 3-element Windkessel pressure (Pa·s/m³, Pa·s/m³, "
                             "m³/Pa); needs --radius (a flow-rate record)")
    parser.add_argument("--variant", choices=VARIANTS, default="stand-in",
                        help="for 'stand-in': which variant (default stand-in)")


def run(args) -> dict:
    if args.action == "stand-in":
        return _stand_in(args)
    return _fit(args)


def _stand_in(args) -> dict:
    wave = wf.stand_in()
    if args.variant == "rest":
        wave = wf.rest_waveform(wave)
    elif args.variant == "exercise":
        wave = wf.exercise_waveform(wave)
    peak = wave["U_mean"] + wf.series_max(wave["a_v"], wave["b_v"], wave["Omega"])
    summary_line(f"{args.variant}: U_mean = {wave['U_mean']:.5g} m/s, peak {peak:.4g} m/s, "
          f"p_mean = {wave['p_mean']:.5g} Pa, period {wave['period']} s")
    _print_table(wave["a_v"], wave["b_v"], "a_v (m/s)", "b_v (m/s)",
                 wave["a_p"], wave["b_p"], "a_p (Pa)", "b_p (Pa)")
    wave["variant"] = args.variant
    wave["U_peak"] = peak
    return wave


def _fit(args) -> dict:
    if not args.file:
        raise CommandError("waveform fit: give the FILE to fit")
    t, y = _read_record(data_path(args.file))
    period = args.period if args.period is not None else float(t[-1] - t[0])
    if args.period is None:
        _warn_if_open(t, y)
    quantity, unit = "y", args.unit or PACKAGED_UNITS.get(Path(str(args.file)).stem, "")
    if args.radius is not None:
        if not args.radius > 0.0:
            raise CommandError(f"--radius: must be > 0, got {args.radius}")
        Q, y = y, y / (math.pi * args.radius ** 2)
        quantity, unit = "U", "m/s"
    elif args.windkessel:
        raise CommandError("--windkessel needs --radius (the record must be a flow rate)")
    tol = args.tol if args.tol is not None else (None if args.harmonics is not None else 0.01)
    try:
        fit = wf.fit_waveform(t, y, period, n_harmonics=args.harmonics, tol=tol)
    except ValueError as err:
        raise CommandError(str(err)) from None
    how = f"chosen by tol {fit.tol:g}" if fit.tol is not None else "given"
    summary_line(f"{Path(args.file).name}: {fit.n_samples} samples, period {period:g} s, "
          f"N = {fit.n_harmonics} ({how}), mean {fit.mean:.6g} {unit or '(record units)'}, "
          f"relative L2 error {100 * fit.rel_error:.3f} %")
    summary = {"file": str(args.file), "quantity": quantity, "unit": unit, **fit.summary()}
    if args.windkessel:
        summary["pressure"] = _windkessel(args.windkessel, args.radius, fit)
        p = summary["pressure"]
        _print_table(fit.a, fit.b, "a (m/s)", "b (m/s)", p["a_p"], p["b_p"], "a_p (Pa)",
                     "b_p (Pa)")
        print(f"p_mean = {p['p_mean']:.6g} Pa")
    else:
        _print_table(fit.a, fit.b, f"a ({unit})" if unit else "a", f"b ({unit})" if unit else "b")
    def draw(path):
        from ..physics.waveform_plots import save_fit_plot
        path = save_fit_plot(path, t, y, fit, quantity=quantity, unit=unit,
                             title=f"{Path(args.file).name}: Fourier fit, "
                                   f"{fit.n_harmonics} harmonics")
        print(f"figure written to {path}")
    draw_figure(args, summary, draw)
    return summary


def _read_record(path):
    try:
        data = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as err:
        raise CommandError(f"waveform fit: cannot read {path}: {err}") from None
    if data.shape[1] != 2:
        raise CommandError(f"waveform fit: {path} must have two columns (t, value), "
                           f"got {data.shape[1]}")
    t, y = data[:, 0], data[:, 1]
    if np.any(np.diff(t) <= 0.0):
        raise CommandError(f"waveform fit: the times in {path} must increase")
    return t, y


def _warn_if_open(t, y):
    """A closed record ends with the value it starts with; say so when it does not."""
    span = np.ptp(y)
    if span > 0.0 and abs(y[-1] - y[0]) > 0.05 * span:
        print(f"warning: the last sample differs from the first by "
              f"{100 * abs(y[-1] - y[0]) / span:.1f} % of the range: if the record is open "
              f"(does not end at t_first + T), give --period")


def _windkessel(text, radius, fit) -> dict:
    try:
        R1, R2, C = (float(v) for v in text.split(","))
    except ValueError:
        raise CommandError(f"--windkessel: expected R1,R2,C (three numbers), got {text!r}") \
            from None
    area = math.pi * radius ** 2
    p_mean, a_p, b_p = wf.windkessel_pressure(fit.mean * area, np.array(fit.a) * area,
                                              np.array(fit.b) * area, fit.Omega, R1, R2, C)
    return {"p_mean": p_mean, "a_p": a_p.tolist(), "b_p": b_p.tolist(),
            "windkessel": {"R1": R1, "R2": R2, "C": C}}


def _print_table(a, b, ha, hb, c=None, d=None, hc="", hd=""):
    cols = [("n", None), (ha, a), (hb, b)] + ([(hc, c), (hd, d)] if c is not None else [])
    print("  ".join(f"{h:>12}" for h, _ in cols))
    for n in range(len(a)):
        print("  ".join([f"{n + 1:>12d}"] + [f"{v[n]:>12.6g}" for _, v in cols[1:]]))
