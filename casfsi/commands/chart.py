r"""Stability chart in a parameter plane from continued two-parameter curves.

``casfsi chart FILE [FILE ...] --plot PATH [--x NAME] [--y NAME] [--units NAME=UNIT ...]
[--title TEXT]``: reads the ``"curves"`` entries of one or more JSON summaries (of
``casfsi frc CASE --curve KIND --param2 NAME --to2 VALUE`` or of the benchmarks
``python -m studies.benchmarks.NAME --curve ...``) and saved branches (``.npz`` of
``Branch.save``: a two-parameter curve of ``continue_curve``, or a one-parameter branch whose
stability decides the fill), draws every curve in the (x, y) plane
labelled by its kind (LP, PD, TR), marks its codimension-two points (CPC, LPPD, R2, ...), and
fills the regions where the orbit family is unstable, decided by the stability of the
one-parameter branch points stored in the same files (``"branch"``: a region is filled when
most of the branch points inside it are unstable; see :mod:`casfsi.charts`). x, y default to
the first curve's two parameters; axis labels carry units (Ω in rad/s, ``--units`` for the
others, default dimensionless). Example (the principal parametric-resonance tongue of the
Mathieu–Duffing oscillator)::

    python -m studies.benchmarks.mathieu_duffing --curve PD --param2 eps --to2 0.1 \
        --json md.json
    casfsi chart md.json --plot tongue.png --units Omega=1/time --units eps=1

The summary lists the files read, the curves drawn (kind, status, points), whether a region
was filled, and the plot path.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..verbosity import summary_line
from .common import CommandError, draw_figure

CASE_ARGUMENT = "none"


def add_arguments(parser):
    parser.add_argument("files", nargs="+", metavar="BRANCH_OR_JSON",
                        help="frc/benchmark JSON summaries with a \"curves\" list, or saved "
                             "branches (.npz)")
    parser.add_argument("--x", default=None, metavar="NAME",
                        help="horizontal parameter (default: the first curve's first)")
    parser.add_argument("--y", default=None, metavar="NAME",
                        help="vertical parameter (default: the first curve's second)")
    parser.add_argument("--units", action="append", default=None, metavar="NAME=UNIT",
                        help="unit of a parameter on the axis labels, e.g. eps=1 "
                             "(repeatable; default Omega in rad/s, others dimensionless)")
    parser.add_argument("--title", default=None, help="figure title")


def _units(items) -> dict:
    out = {}
    for item in items or ():
        name, sep, unit = str(item).partition("=")
        if not sep or not name.strip() or not unit.strip():
            raise CommandError(f"--units {item!r}: expected NAME=UNIT, e.g. eps=1")
        out[name.strip()] = unit.strip()
    return out


def _read(path) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CommandError(f"{path}: no such file") from None
    except (OSError, json.JSONDecodeError) as err:
        raise CommandError(f"{path}: not a readable JSON file ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("curves"), list):
        raise CommandError(f"{path}: no \"curves\" list (run frc or a benchmark with --curve "
                           f"KIND --param2 NAME --to2 VALUE)")
    return data


def _read_branch(path) -> dict:
    """A saved Branch (``.npz``): a two-parameter curve becomes a ``"curves"`` entry, a
    one-parameter branch supplies stability samples (``"branch_object"``)."""
    from ..charts import curve_info, curve_record
    from ..continuation import Branch
    try:
        branch = Branch.load(path)
    except FileNotFoundError:
        raise CommandError(f"{path}: no such file") from None
    except (OSError, ValueError) as err:
        raise CommandError(f"{path}: not a saved Branch ({err})") from None
    if curve_info(branch) is not None:
        return {"curves": [curve_record(branch)]}
    return {"curves": [], "branch_object": branch}


def run(args) -> dict:
    from ..charts import samples_from_branch, samples_from_summary, stability_chart
    if not args.plot:
        raise CommandError("--plot PATH is required (the chart is a figure)")
    data = [_read_branch(f) if str(f).endswith(".npz") else _read(f) for f in args.files]
    # units the summaries declare ({name: unit}), then --units over them
    from ..units import units_of
    units = {}
    for d in data:
        units.update(units_of(d.get("units")))
    units.update(_units(args.units))
    curves = [c for d in data for c in d["curves"]
              if c.get("status") != "no_start" and c.get("params")
              and len(next(iter(c["params"].values()), [])) > 1]
    if not curves:
        raise CommandError(f"{', '.join(map(str, args.files))}: no curve with points "
                           f"(every entry is empty or no_start)")
    names = list(curves[0]["params"])
    x, y = args.x or names[0], args.y or names[1]
    for name, opt in ((x, "--x"), (y, "--y")):
        if not any(name in c["params"] for c in curves):
            raise CommandError(f"{opt} {name}: no curve has this parameter; valid: "
                               f"{sorted({k for c in curves for k in c['params']})}")
    samples = [s for d in data for s in (samples_from_branch(d["branch_object"], x, y)
                                         if "branch_object" in d
                                         else samples_from_summary(d, x, y))]
    out = {"files": [str(f) for f in args.files], "x": x, "y": y,
           "curves": [{"kind": c["kind"], "status": c["status"],
                       "points": len(c["params"].get(x, []))} for c in curves
                      if x in c["params"] and y in c["params"]],
           "samples": len(samples)}

    def draw(path):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        chart = stability_chart(curves, samples=samples, x=x, y=y, units=units,
                                title=args.title)
        out["filled"] = bool(chart.region is not None and chart.region.unstable.any())
        out["xlabel"], out["ylabel"] = chart.ax.get_xlabel(), chart.ax.get_ylabel()
        from ..plotting import save_figure
        save_figure(chart.ax.figure, path)
        plt.close(chart.ax.figure)

    draw_figure(args, out, draw)
    summary_line(f"chart ({x}, {y}): {len(out['curves'])} curves, {len(samples)} branch samples, "
          f"unstable region {'filled' if out.get('filled') else 'not filled'} -> {args.plot}")
    return out
