"""Bifurcation diagrams of continuation branches (matplotlib).

Stable parts are drawn solid, unstable parts dashed, special points (LP, BP, HB, PD, TR)
marked and labelled. Only the Branch contract is used: ``branch.points`` (each with ``lam``,
``params``, ``record``, ``stability``) and ``branch.special`` (each with ``kind``, ``index``,
``point``).

>>> import matplotlib; matplotlib.use("Agg")
>>> # ax = plot_branch([branch], y="norm"); ax.figure.savefig("diagram.png")
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .units import axis_label, display_name, unit_of, units_of

__all__ = ["plot_branch", "save_plot", "save_figure", "place_labels", "special_label", "label_box",
           "branch_xy", "MARKERS", "DPI"]

#: Marker style per special-point kind (value of PointKind).
MARKERS = {"LP": ("o", "tab:red"), "BP": ("s", "tab:green"), "HB": ("D", "tab:purple"),
           "PD": ("^", "tab:orange"), "TR": ("v", "tab:brown")}


def _param_name(branch) -> str | None:
    name = getattr(branch, "param", None)
    if not name:
        problem = getattr(branch, "problem", None)
        name = problem.get("param") if isinstance(problem, dict) else getattr(problem, "param", None)
    return name or None


def _y_of(point, y) -> float:
    if callable(y):
        return float(y(point))
    rec = point.record
    if y == "norm":
        return float(rec["norm"])
    table, label = ("amplitude", y)
    if ":" in y:
        table, label = y.split(":", 1)
    values = rec.get(table, {})
    if label not in values:
        raise ValueError(f"unknown y {y!r}; valid: 'norm', {sorted(rec.get('amplitude', {}))} "
                         f"(amplitudes), or 'max:<label>', 'min:<label>'")
    return float(values[label])


def _x_of(point, x: str | None) -> float:
    if x is None:
        return float(point.lam)
    if x not in point.params:
        raise ValueError(f"unknown x {x!r}; valid: {sorted(point.params)}")
    return float(point.params[x])


def branch_xy(branch, y: str = "norm", x: str | None = None):
    """Arrays (x, y, stable) of a branch: x a parameter (default the continuation one),
    y ``"norm"``, an amplitude label (``"w1,1"``), ``"max:<label>"``/``"min:<label>"`` or a
    callable point -> float."""
    pts = branch.points
    xs = np.array([_x_of(p, x) for p in pts], dtype=float)
    ys = np.array([_y_of(p, y) for p in pts], dtype=float)
    stable = np.array([p.stability is not None and bool(p.stability.stable) for p in pts])
    return xs, ys, stable


def _runs(stable):
    """Polylines (start, stop, stable) over the point indices start..stop-1: a segment between
    two points is solid only when both ends are stable (a special point at a loss of
    stability, stable by its eigenvalues, starts the dashed part); consecutive polylines share
    an end point so the curve stays connected."""
    stable = np.asarray(stable, dtype=bool)
    if stable.size < 2:
        return [(0, stable.size, bool(stable.all()))] if stable.size else []
    seg = stable[:-1] & stable[1:]
    runs, start = [], 0
    for i in range(1, seg.size + 1):
        if i == seg.size or seg[i] != seg[start]:
            runs.append((start, i + 1, bool(seg[start])))
            start = i
    return runs


def _branch_units(branch) -> dict:
    """The {name: unit} declared by the System behind a branch (``System.units``), or {}."""
    problem = getattr(branch, "problem", None)
    return units_of(getattr(problem, "system", None)) or units_of(branch)


def _y_label(y, branches, units) -> str:
    """Vertical label of :func:`plot_branch`: the quantity with its unit."""
    if callable(y):
        return axis_label(getattr(y, "__name__", "y"), units)
    if y == "norm" or ":" in y:
        return axis_label(y, units)
    first = next((b for b in branches if b.points), None)
    periodic = first is not None and "period" in first.points[0].record
    shown, unit = display_name(y, units), unit_of(y, units)
    return f"max |{shown}| ({unit})" if periodic else f"|{shown}| ({unit})"


def _stable_dots(stable):
    """Indices of stable points that no solid segment covers (an isolated stable point
    between unstable ones), drawn as dots so that a short stable stretch stays visible."""
    stable = np.asarray(stable, dtype=bool)
    covered = np.zeros(stable.size, dtype=bool)
    for i0, i1, st in _runs(stable):
        if st:
            covered[i0:i1] = True
    return np.flatnonzero(stable & ~covered)


def plot_branch(branches, y: str = "norm", x: str | None = None, ax=None,
                x_scale: float | str | Callable | None = None, *, names: Sequence[str] | None = None,
                colors: Sequence[str] | None = None, annotate: bool = True, title: str | None = None,
                y_label: str | None = None, x_label: str | None = None,
                units: dict | None = None):
    """Draw a bifurcation diagram.

    Parameters
    ----------
    branches : Branch or sequence of Branch
    y : ``"norm"``, an amplitude label (max over the period of that coordinate, or |x_i| for
        equilibria), ``"max:<label>"`` / ``"min:<label>"``, or a callable point -> float
        (e.g. ``lambda pt: pt.record["amplitude"]["w1,1"] / h``)
    x : parameter name on the horizontal axis (default: the continuation parameter)
    ax : matplotlib Axes or None (a new figure)
    x_scale : None; a number multiplying x (e.g. ``1/(2*np.pi)`` for rad/s → Hz); a callable
        mapping the x array; or ``"log"``/``"linear"`` for the axis scale
    names : legend entries, one per branch (default "branch 1", "branch 2", ... when several
        branches are drawn; None entries are left out of the legend)
    colors : line colours, one per branch
    annotate : write the kind (LP, BP, HB, PD, TR) beside each special point (labels of nearby
        points are moved apart, :func:`place_labels`)
    title : axes title
    y_label, x_label : axis labels (default from ``y``, ``x`` with their units,
        :func:`casfsi.units.axis_label`)
    units : {name: unit} overriding the unit table (default: the System's ``units`` when the
        branch carries its live problem)

    Returns
    -------
    matplotlib Axes (stable parts solid and on top, unstable dashed, special points marked)
    """
    import matplotlib.pyplot as plt

    if not isinstance(branches, (list, tuple)):
        branches = [branches]
    if names is not None and len(names) != len(branches):
        raise ValueError(f"{len(names)} names for {len(branches)} branches")
    if isinstance(x_scale, str) and x_scale not in ("log", "linear"):
        raise ValueError(f"x_scale must be a number, a callable, 'log' or 'linear'; got {x_scale!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.4))
    units = {**(_branch_units(branches[0]) if branches else {}), **(units or {})}
    legend_names = names
    if names is None and sum(1 for b in branches if b.points) > 1:
        legend_names = [f"branch {k + 1}" for k in range(len(branches))]
    scale = _x_transform(x_scale)
    cycle = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["k"])
    seen_kinds = set()
    color_of = [colors[k] if colors is not None else cycle[k % len(cycle)]
                for k in range(len(branches))]
    for k, br in enumerate(branches):  # legend: one solid entry per branch, branches first
        if br.points and legend_names is not None and legend_names[k] is not None:
            ax.plot([], [], "-", color=color_of[k], lw=1.8, label=legend_names[k])
    for k, br in enumerate(branches):
        if not br.points:
            continue
        color = color_of[k]
        xs, ys, stable = branch_xy(br, y, x)
        xs = scale(xs)
        for i0, i1, st in _runs(stable):
            style = ("-" if st else "--") if i1 - i0 > 1 else "."
            ax.plot(xs[i0:i1], ys[i0:i1], style, color=color, lw=1.8 if st else 1.3,
                    zorder=3 if st else 2)
        dots = _stable_dots(stable)
        if dots.size:
            ax.plot(xs[dots], ys[dots], "o", color=color, ms=3.5, zorder=3)
        for spt in getattr(br, "special", []):
            kind = getattr(spt.kind, "value", str(spt.kind))
            marker, mcolor = MARKERS.get(kind, ("x", "k"))
            px = scale(np.array([_x_of(spt.point, x)]))[0]
            py = _y_of(spt.point, y)
            ax.plot([px], [py], marker, color=mcolor, ms=7, mec="k", zorder=5,
                    label=(kind if kind not in seen_kinds else None) if names is None else None)
            seen_kinds.add(kind)
            if annotate:
                special_label(ax, kind, (px, py), color=mcolor)
    first = branches[0]
    xname = x or _param_name(first) or "λ"
    if isinstance(x_scale, str):
        ax.set_xscale(x_scale)
    if x_label is None:
        x_label = axis_label(xname, units)
        if x_scale is not None and not isinstance(x_scale, str) and not callable(x_scale) \
                and float(x_scale) != 1.0:
            x_label = f"{display_name(xname, units)} × {x_scale:g} ({unit_of(xname, units)})"
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label or _y_label(y, branches, units))
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    stability_legend(ax)
    place_labels(ax)
    return ax


def stability_legend(ax) -> None:
    """The axes' legend with two entries appended: solid = stable, dashed = unstable."""
    from matplotlib.lines import Line2D
    handles, labels = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="k", ls="-"), Line2D([], [], color="k", ls="--")]
    labels += ["stable", "unstable"]
    ax.legend(handles, labels, fontsize=8, loc="best")


# ---------------------------------------------------------------------- labels of points
#: gid of the annotations that :func:`place_labels` moves apart
LABEL_GID = "casfsi-point-label"
#: candidate offsets (points) of a label from its point, tried in this order
_OFFSETS = [(5, 5), (5, -13), (-5, 5), (-5, -13)] + \
    [(dx, sgn * (5 + 11 * k)) for k in range(1, 8) for sgn in (1, -1) for dx in (5, -5)]


def special_label(ax, text: str, xy, *, color="k", fontsize: float = 9):
    """Label a special point at ``xy`` (data coordinates): an annotation that
    :func:`place_labels` moves away from the others when their boxes would collide; a thin
    leader joins a moved label to its point."""
    ann = ax.annotate(text, xy, textcoords="offset points", xytext=_OFFSETS[0],
                      fontsize=fontsize, color=color, ha="left", va="bottom", zorder=6,
                      arrowprops=dict(arrowstyle="-", lw=0.5, color=color, shrinkA=0,
                                      shrinkB=4, alpha=0.0))
    ann.set_gid(LABEL_GID)
    if not any(isinstance(a, _LabelPlacer) for a in ax.artists):
        ax.add_artist(_LabelPlacer())
    return ann


def _placer_class():
    from matplotlib.artist import Artist

    class LabelPlacer(Artist):
        """Invisible artist drawn first in its Axes: re-places the labels with the renderer of
        each draw, so any savefig (any size, layout or dpi) keeps them apart."""
        zorder = -1e9

        def __init__(self):
            super().__init__()
            self.set_in_layout(False)

        def draw(self, renderer):
            if self.axes is not None:
                place_labels(self.axes, renderer=renderer)

    return LabelPlacer


_LabelPlacer = _placer_class()


def _renderer(fig):
    canvas = fig.canvas
    if not hasattr(canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        canvas = FigureCanvasAgg(fig)
    return canvas.get_renderer()


def place_labels(ax, pad: float = 1.0, renderer=None) -> list:
    """Move the special-point labels of ``ax`` (made by :func:`special_label`) so that no two
    boxes overlap, in display coordinates: labels taken in order of their point (left to
    right, then bottom to top), each given the first offset of a fixed list (up-right,
    down-right, up-left, down-left, then further up/down) whose box meets no box already
    placed, inside the axes when one is; deterministic (the same figure gives the same
    placement). Runs again at every draw (an invisible helper artist that
    :func:`special_label` adds), so the placement follows the layout, size and dpi of each
    savefig. Returns the labels' boxes (display units)."""
    renderer = renderer or _renderer(ax.figure)
    ax.get_xlim(), ax.get_ylim()          # apply pending autoscaling: transData up to date
    anns = [t for t in ax.texts if t.get_gid() == LABEL_GID]
    anchor = {id(a): ax.transData.transform(a.xy) for a in anns}
    anns.sort(key=lambda a: (round(float(anchor[id(a)][0]), 3), float(anchor[id(a)][1])))
    frame = ax.get_window_extent(renderer)
    placed = []
    for ann in anns:
        free = []                         # (inside the axes, offset, box) of free offsets
        for dx, dy in _OFFSETS:
            box = _try_offset(ann, dx, dy, renderer, pad)
            if not any(box.overlaps(b) for b in placed):
                inside = frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1)
                free.append((inside, (dx, dy), box))
                if inside:
                    break
        # the first free offset inside the axes, else the first free one, else the last tried
        inside = [f for f in free if f[0]]
        choice = inside[0] if inside else (free[0] if free else (False, (dx, dy), box))
        offset, box = choice[1], _try_offset(ann, *choice[1], renderer, pad)
        placed.append(box)
        if ann.arrow_patch is not None:   # the leader shows only for a moved label
            ann.arrow_patch.set_alpha(0.0 if offset == _OFFSETS[0] else 0.8)
    return placed


def _try_offset(ann, dx, dy, renderer, pad):
    """Put ``ann`` at offset (dx, dy) points from its point; its box (display units)."""
    ann.xyann = (dx, dy)
    ann.set_horizontalalignment("left" if dx > 0 else "right")
    ann.set_verticalalignment("bottom" if dy > 0 else "top")
    ann.update_positions(renderer)
    return label_box(ann, renderer).padded(pad)


def label_box(ann, renderer):
    """The box of a label's text (display units), without its leader line."""
    from matplotlib.text import Text
    return Text.get_window_extent(ann, renderer)


# ---------------------------------------------------------------------- saving
#: resolution of raster figures (PNG, ...): print quality
DPI = 300
VECTOR = (".pdf", ".svg", ".eps", ".ps")


def save_figure(fig, path, *, dpi: int = DPI, formats: Sequence[str] = (), tight: bool = True):
    """Save ``fig`` (a Figure or Axes) to ``path``: PNG and other raster formats at ``dpi``
    (300 by default), PDF/SVG/EPS as vector graphics (format from the suffix), plus one file
    per extra format in ``formats`` (e.g. ("pdf", "svg")) beside it. The layout is tightened
    (unless the figure has a layout engine) before writing; special-point labels are placed
    at draw time (:func:`place_labels`). Returns the list of paths written (``path`` first)."""
    from pathlib import Path
    fig = getattr(fig, "figure", fig) if not hasattr(fig, "savefig") else fig
    path = Path(path)
    if tight and not fig.get_layout_engine():
        fig.tight_layout()
    written = [path]
    fig.savefig(path, dpi=dpi)
    for ext in formats:
        ext = "." + str(ext).strip().lstrip(".")
        if ext != "." and ext != path.suffix:
            other = path.with_suffix(ext)
            fig.savefig(other, dpi=dpi)
            written.append(other)
    return written


def save_plot(branches, path, y: str = "norm", x: str | None = None, *, dpi: int = DPI,
              formats: Sequence[str] = (), **kwargs):
    """Draw :func:`plot_branch` on a new figure with the Agg backend, save it to ``path``
    (format from the suffix: ``.png`` at ``dpi``, 300 by default; ``.pdf``/``.svg`` vector;
    extra ``formats`` beside it), close it and return the path.

    >>> # save_plot(branch, "static.png", y="w1,1")
    """
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = plot_branch(branches, y=y, x=x, **kwargs)
    save_figure(ax.figure, path, dpi=dpi, formats=formats)
    plt.close(ax.figure)
    return Path(path)


def _x_transform(x_scale):
    if x_scale is None or isinstance(x_scale, str):
        return lambda v: v
    if callable(x_scale):
        return lambda v: np.asarray(x_scale(np.asarray(v, float)), float)
    factor = float(x_scale)
    if not np.isfinite(factor) or factor == 0:
        raise ValueError(f"x_scale must be a finite nonzero number, got {x_scale!r}")
    return lambda v: np.asarray(v, float) * factor
