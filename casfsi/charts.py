"""Stability charts: continued codimension-one curves in a parameter plane, filled where the
orbit family is unstable.

A chart is drawn from ``"curves"`` entries (the JSON of ``casfsi frc --curve`` and of the
benchmarks ``studies.benchmarks.*  --curve``, or two-parameter :class:`~casfsi.continuation.
Branch` objects of :func:`casfsi.continuation.continue_curve`): each curve is a line labelled
by its kind (LP fold, PD flip, TR Neimark–Sacker), its codimension-two points are markers
labelled by theirs (CPC, LPPD, R2, ...).

**Which side is unstable.** The curves cut the plotted rectangle (the extent of the curves) into
regions; inside one region the stability of the orbit family does not change (the curves are
where a multiplier crosses the unit circle). Each region is classified by the stability of the
one-parameter branch points that fall in it (``samples``: (α, β, stable) triples, e.g. the
Floquet stability of the ``frc`` branch that the curve started from, at its fixed β): a
region is unstable when most of its samples are. Regions are found on a raster of the
rectangle (``grid`` × ``grid`` cells; the curves are barriers, connected components by
:func:`scipy.ndimage.label`), so a region narrower than one cell is not resolved and regions
without samples stay unfilled (neither side is claimed). Between two fold (LP) curves the
family is multivalued (three coexisting orbits, two stable, one unstable): the vote there shows
what most branch points are (stable, for a hysteresis loop), so the fill marks loss of
stability of a single-valued family (PD tongues, TR boundaries), not coexistence. Axis
labels: :func:`casfsi.units.axis_label` (Ω in rad/s, U in m/s, ...; ``units`` overrides the
table; names it does not know are shown as non-dimensional, "–").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["curve_record", "curve_info", "no_start_record", "samples_from_summary",
           "samples_from_branch", "UnstableRegion", "unstable_region", "stability_chart",
           "StabilityChart", "axis_label", "UNITS"]

from .units import UNITS  # noqa: F401  (kept importable from here)
from .units import axis_label as _axis_label


# ------------------------------------------------------------------ JSON of a curve
def curve_record(curve) -> dict:
    """The ``"curves"`` JSON entry of a two-parameter Branch (``continue_curve``'s result).

    ``{"kind", "start": {α: .., β: ..}, "params": {α: [...], β: [...]}, "special_points":
    [{"kind", "params": {α, β}}], "status", "message"}`` with α the one-parameter branch's
    parameter (e.g. the forcing frequency "Omega", rad/s) and β the second parameter.
    """
    info = curve_info(curve)
    if info is None:
        raise ValueError(f"not a two-parameter curve: branch in {curve.param!r} without "
                         f"curve information (a continue_curve result or its saved file)")
    a, b = info["params"]
    return {"kind": info["kind"], "start": {k: float(v) for k, v in info["start"].items()},
            "params": {a: [float(p.params[a]) for p in curve.points],
                       b: [float(p.params[b]) for p in curve.points]},
            "special_points": [{"kind": sp.kind.value,
                                "params": {a: float(sp.point.params[a]),
                                           b: float(sp.point.params[b])}}
                               for sp in curve.special],
            "status": curve.status, "message": curve.message}


def curve_info(branch) -> dict | None:
    """``{"kind", "params": (α, β), "start"}`` of a curve Branch: its ``curve`` attribute, or
    for a Branch loaded from disk (where that attribute is not saved) its saved problem
    description (``curve``, ``param1``, ``param``) and first point; None for a
    one-parameter branch."""
    info = getattr(branch, "curve", None)
    if info:
        return info
    desc = getattr(branch, "problem_description", None) or {}
    if "curve" not in desc or "param1" not in desc or not branch.points:
        return None
    a, b = desc["param1"], desc.get("param", branch.param)
    first = branch.points[0].params
    return {"kind": desc["curve"], "params": (a, b),
            "start": {a: float(first[a]), b: float(first[b])}}


def no_start_record(kind: str, param: str, param2: str) -> dict:
    """The ``"curves"`` entry when the branch has no point of ``kind``: status ``no_start``."""
    return {"kind": kind, "start": None, "params": {param: [], param2: []},
            "special_points": [], "status": "no_start",
            "message": f"no {kind} point on the {param} branch"}


def _as_record(curve) -> dict:
    return curve if isinstance(curve, dict) else curve_record(curve)


def samples_from_summary(summary: dict, x: str, y: str) -> list:
    """(x, y, stable) triples of the one-parameter branch of an frc/benchmark JSON summary.

    The branch table ``summary["branch"]`` gives x per point (``params[x]``) and ``stable``;
    y is per point when tabulated, else the run's fixed ``summary["parameters"][y]``.
    Points without stability (None) are skipped; an empty list when x or y is missing.
    """
    br = summary.get("branch") or {}
    params, stable = br.get("params") or {}, br.get("stable") or []
    xs = params.get(x)
    ys = params.get(y)
    if ys is None and y in (summary.get("parameters") or {}):
        ys = [summary["parameters"][y]] * len(xs or [])
    if xs is None or ys is None:
        return []
    return [(float(a), float(b), bool(s)) for a, b, s in zip(xs, ys, stable) if s is not None]


def samples_from_branch(branch, x: str, y: str) -> list:
    """(x, y, stable) triples of a one-parameter Branch (points with a stability verdict),
    read from ``point.params`` (which holds the full parameter vector)."""
    return [(float(p.params[x]), float(p.params[y]), bool(p.stability.stable))
            for p in branch.points
            if p.stability is not None and x in p.params and y in p.params]


# ------------------------------------------------------------------ regions
@dataclass
class UnstableRegion:
    """The raster classification of :func:`unstable_region`.

    ``x``, ``y``: cell-centre coordinates (1-D, parameter units); ``unstable``: bool array
    (len(y), len(x)), True in regions classified unstable (curve cells next to them included);
    ``labels``: region index per cell (0 on the curves).
    """
    x: np.ndarray
    y: np.ndarray
    unstable: np.ndarray
    labels: np.ndarray

    def _cell(self, px, py):
        return int(np.argmin(np.abs(self.y - py))), int(np.argmin(np.abs(self.x - px)))

    def contains(self, px: float, py: float) -> bool:
        """True when the point (px, py) (parameter units) lies in a region drawn unstable."""
        if not (self.x[0] <= px <= self.x[-1] and self.y[0] <= py <= self.y[-1]):
            return False
        return bool(self.unstable[self._cell(px, py)])


def _extent(records, x, y):
    xs = np.concatenate([np.asarray(r["params"][x], float) for r in records])
    ys = np.concatenate([np.asarray(r["params"][y], float) for r in records])
    return xs.min(), xs.max(), ys.min(), ys.max()


def unstable_region(curves, samples, x: str, y: str, *, grid: int = 300,
                    extent=None) -> UnstableRegion:
    """Classify the regions cut by ``curves`` in the (x, y) rectangle by ``samples``.

    ``curves``: records (or curve Branches) with ``params[x]``, ``params[y]``; ``samples``:
    (x, y, stable) triples; ``extent``: (x0, x1, y0, y1), default the curves' extent. A region
    is unstable when more than half of the samples in it are unstable.
    """
    from scipy import ndimage
    recs = [r for r in map(_as_record, curves) if len(r["params"].get(x, [])) > 1]
    if not recs:
        raise ValueError(f"stability chart: no curve with points in ({x}, {y})")
    x0, x1, y0, y1 = extent if extent is not None else _extent(recs, x, y)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"stability chart: degenerate extent {x}=[{x0}, {x1}], "
                         f"{y}=[{y0}, {y1}]")
    xc = np.linspace(x0, x1, grid)
    yc = np.linspace(y0, y1, grid)
    free = np.ones((grid, grid), bool)
    for r in recs:
        px = (np.asarray(r["params"][x], float) - x0) / (x1 - x0) * (grid - 1)
        py = (np.asarray(r["params"][y], float) - y0) / (y1 - y0) * (grid - 1)
        for k in range(px.size - 1):  # dense sampling: an 8-connected barrier per segment
            n = int(np.ceil(2 * max(abs(px[k + 1] - px[k]), abs(py[k + 1] - py[k])))) + 1
            s = np.linspace(0.0, 1.0, n)
            jj = np.rint(px[k] + s * (px[k + 1] - px[k])).astype(int)
            ii = np.rint(py[k] + s * (py[k + 1] - py[k])).astype(int)
            ok = (ii >= 0) & (ii < grid) & (jj >= 0) & (jj < grid)
            free[ii[ok], jj[ok]] = False
    labels, n_regions = ndimage.label(free)  # 4-connected: an 8-connected line blocks it
    votes = np.zeros((n_regions + 1, 2))
    for sx, sy, stable in samples or ():
        if not (x0 <= sx <= x1 and y0 <= sy <= y1):
            continue
        j = int(np.rint((sx - x0) / (x1 - x0) * (grid - 1)))
        i = int(np.rint((sy - y0) / (y1 - y0) * (grid - 1)))
        votes[labels[i, j], 0 if stable else 1] += 1
    bad = votes[:, 1] > votes[:, 0]
    bad[0] = False
    unstable = bad[labels]
    # the curve cells adjacent to an unstable region belong to it (no white seams)
    unstable |= ~free & ndimage.binary_dilation(unstable)
    return UnstableRegion(xc, yc, unstable, labels)


# ------------------------------------------------------------------ drawing
def axis_label(name: str, units: dict | None = None) -> str:
    """``"Ω (rad/s)"``-style label: :func:`casfsi.units.axis_label` (kept here as an alias)."""
    return _axis_label(name, units)


@dataclass
class StabilityChart:
    """What :func:`stability_chart` drew: the axes, the parameters and the filled region."""
    ax: object
    x: str
    y: str
    region: UnstableRegion | None


_COLORS = {"PD": "tab:red", "LP": "tab:blue", "TR": "tab:green", "HB": "tab:purple",
           "BP": "tab:orange"}


def stability_chart(curves, ax=None, *, samples=None, x: str | None = None,
                    y: str | None = None, units: dict | None = None, grid: int = 300,
                    fill_color: str = "0.8", title: str | None = None) -> StabilityChart:
    """Draw the curves in the (x, y) plane and fill the unstable regions.

    Parameters
    ----------
    curves : "curves" records or two-parameter Branches (entries of status ``no_start`` and
        curves without points are skipped)
    ax : matplotlib Axes (default: a new figure)
    samples : (x, y, stable) triples deciding which regions are unstable (see the module
        docstring; e.g. :func:`samples_from_summary` of the frc run); none: nothing filled
    x, y : parameter names (default: the first curve's two parameters, in its order)
    units : {name: unit} for the axis labels (default Ω in rad/s, others dimensionless)
    grid : raster cells per axis for the regions

    Returns
    -------
    StabilityChart (``.ax``, ``.region``: None when nothing was sampled).
    """
    import matplotlib.pyplot as plt

    from .plotting import place_labels, special_label
    recs = [r for r in map(_as_record, curves)
            if r.get("status") != "no_start" and r["params"]
            and len(next(iter(r["params"].values()))) > 0]
    if not recs:
        raise ValueError("stability chart: no curve with points to draw")
    names = list(recs[0]["params"])
    x = x or names[0]
    y = y or names[1]
    recs = [r for r in recs if x in r["params"] and y in r["params"]]
    if ax is None:
        ax = plt.figure(figsize=(6.4, 4.8)).add_subplot(111)
    region = None
    if samples:
        region = unstable_region(recs, samples, x, y, grid=grid)
        if region.unstable.any():
            ax.contourf(region.x, region.y, region.unstable.astype(float), levels=[0.5, 1.5],
                        colors=[fill_color], alpha=0.8, zorder=0)
            ax.fill([], [], color=fill_color, label="unstable")  # legend entry
    shown = set()
    for r in recs:
        kind = r["kind"]
        ax.plot(r["params"][x], r["params"][y], "-", color=_COLORS.get(kind, "k"), lw=1.5,
                label=None if kind in shown else f"{kind} curve", zorder=2)
        shown.add(kind)
        for sp in r.get("special_points", ()):
            px, py = sp["params"][x], sp["params"][y]
            ax.plot([px], [py], "k*", ms=9, zorder=3)
            special_label(ax, sp["kind"], (px, py))
    ax.set_xlabel(axis_label(x, units))
    ax.set_ylabel(axis_label(y, units))
    if title:
        ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    place_labels(ax)
    return StabilityChart(ax, x, y, region)
