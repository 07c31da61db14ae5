"""Figures of dynamics results, in the style of the field.

Poincaré sections and brute-force diagrams as dots, spectra on a log scale with the
harmonics of Ω labelled, continuation branches overlaid (stable solid, unstable dashed).
Functions draw on a given matplotlib ``Axes`` (or a new ``Figure``, no pyplot state) and
return the Axes; :func:`save` writes the figure.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..units import axis_label, display_name, unit_of, units_of
from .spectra import Spectrum, signal

DOT = {"marker": ",", "linestyle": "none"}


def new_axes(nrows: int = 1, ncols: int = 1, size=(6.4, 4.2)):
    """A fresh Figure (Agg) and its Axes."""
    fig = Figure(figsize=(size[0] * ncols, size[1] * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes.ravel() if axes.size > 1 else axes[0, 0]


def save(ax_or_fig, path, dpi: int = 300, formats=()) -> Path:
    """Write the figure holding ``ax_or_fig`` to ``path`` (PNG at ``dpi``, 300 by default;
    PDF, SVG vector, by suffix; extra ``formats`` beside it) through
    :func:`casfsi.plotting.save_figure` (labels of nearby points kept apart)."""
    from ..plotting import save_figure
    fig = ax_or_fig if isinstance(ax_or_fig, Figure) else ax_or_fig.figure
    path = Path(path)
    save_figure(fig, path, dpi=dpi, formats=formats)
    return path


#: above this many samples a curve is rasterized inside vector files (PDF/SVG stay small;
#: axes, labels and text remain vector)
DENSE = 20000


def _dense(values) -> bool:
    return int(np.size(values)) > DENSE


def _ax(ax):
    return new_axes()[1] if ax is None else ax


def _units(system, units):
    return {**units_of(system), **(units or {})}


def _values_label(names, units) -> str:
    """Vertical label of several signals: their names and the common unit, or a pointer to
    the legend (which carries each unit) when the units differ."""
    found = {unit_of(n, units) for n in names}
    if len(names) == 1:
        return axis_label(names[0], units)
    if len(found) == 1:
        return f"{', '.join(display_name(n, units) for n in names)} ({found.pop()})"
    return "value (units in the legend)"


def time_history(traj, names=None, system=None, ax=None, in_periods: bool = False,
                 units=None):
    """Time histories of states or observables (``system`` needed for observables); time in
    s (``in_periods``: in forcing periods t/T); ``units`` {name: unit} over the table."""
    ax = _ax(ax)
    units = _units(system, units)
    names = list(names or traj.labels[: min(2, len(traj.labels))])
    T = traj.meta.get("period") if in_periods else None
    t = traj.t / T if T else traj.t
    for name in names:
        ax.plot(t, signal(traj, name, system), lw=0.8, label=axis_label(name, units),
                rasterized=_dense(t))
    ax.set_xlabel("t / T (–)" if T else "t (s)")
    ax.set_ylabel(_values_label(names, units))
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(f"{traj.case}: time history")
    return ax


def phase_portrait(traj, x: str, y: str, ax=None, section=None, units=None, system=None):
    """Trajectory in the (x, y) plane; optional section points (Trajectory) as dots."""
    ax = _ax(ax)
    units = _units(system, units)
    ax.plot(traj[x], traj[y], lw=0.5, color="0.4", rasterized=_dense(traj.t))
    if section is not None:
        ax.plot(section[x], section[y], "o", ms=3, color="C3", label="Poincaré section")
        ax.legend(loc="upper right", fontsize="small")
    ax.set_xlabel(axis_label(x, units))
    ax.set_ylabel(axis_label(y, units))
    ax.set_title(f"{traj.case}: phase portrait")
    return ax


def section_plot(section, x: str, y: str, ax=None, title: str | None = None, units=None,
                 system=None, skip: int = 0):
    """Poincaré section points as dots (a strange attractor shows its folds); the first
    ``skip`` points (a transient) are left out and the title says so."""
    ax = _ax(ax)
    units = _units(system, units)
    skip = max(0, min(int(skip), section.t.size - 1))
    xs, ys = np.asarray(section[x])[skip:], np.asarray(section[y])[skip:]
    ax.plot(xs, ys, ".", ms=1.5 if xs.size > 1000 else 3.0, color="k")
    ax.set_xlabel(axis_label(x, units))
    ax.set_ylabel(axis_label(y, units))
    dropped = f", first {skip} dropped as transient" if skip else ""
    ax.set_title(title or f"{section.case}: Poincaré section ({xs.size} points{dropped})")
    return ax


def spectrum_plot(spec: Spectrum, Omega: float | None = None, ax=None, floor: float = 1e-10,
                  max_labels: int = 6, units=None, system=None):
    """Amplitude spectrum on a log scale, ω in units of Ω when given, harmonics labelled
    (labels of nearby peaks moved apart, :func:`casfsi.plotting.place_labels`)."""
    from ..plotting import place_labels, special_label
    ax = _ax(ax)
    units = _units(system, units)
    w = spec.omega / Omega if Omega else spec.omega
    ax.semilogy(w, np.maximum(spec.amplitude, floor), lw=0.8)
    top = float(np.max(spec.amplitude)) if spec.amplitude.size else 1.0
    ax.set_ylim(max(floor, top * 1e-12), top * 3)
    if Omega:
        peaks = sorted(spec.harmonics(Omega, rel_threshold=1e-2, prominence=10.0),
                       key=lambda e: -e[2])[:max_labels]
        for label, om, a in peaks:
            special_label(ax, label, (om / Omega, a), color="C3", fontsize=8)
        ax.set_xlabel("ω / Ω (–)")
        place_labels(ax)
    else:
        ax.set_xlabel("ω (rad/s)")
    if spec.name:
        ax.set_ylabel(f"amplitude of {display_name(spec.name, units)} "
                      f"({unit_of(spec.name, units)})")
    else:
        ax.set_ylabel("amplitude (signal units)")
    ax.set_title(f"amplitude spectrum ({spec.window} window)")
    return ax


def diagram_plot(diagrams, label: str, ax=None, branches=(), branch_key: str = "u0",
                 system=None, units=None):
    """Brute-force bifurcation diagram(s) as dots, with continuation branches overlaid.

    Parameters
    ----------
    diagrams : Diagram or list of Diagram (up and down sweeps get different colours)
    label : state label (or, with ``system``, observable name) on the vertical axis
    branches : continuation branches to overlay (see :func:`overlay_branches`)
    """
    ax = _ax(ax)
    units = _units(system, units)
    diagrams = [diagrams] if not isinstance(diagrams, (list, tuple)) else list(diagrams)
    for k, d in enumerate(diagrams):
        pv, xv = d.coordinate(label) if label in d.labels or system is None \
            else d.observable(system, label)
        color = "C0" if d.direction == "up" else "C1"
        ax.plot(pv, xv, ".", ms=1.5, color=color, label=f"{d.direction} sweep",
                rasterized=_dense(pv))
    if branches:
        overlay_branches(ax, branches, label, param=diagrams[0].param if diagrams else None,
                         key=branch_key)
    if diagrams:
        ax.set_xlabel(axis_label(diagrams[0].param, units))
    ax.set_ylabel(f"{display_name(label, units)} on the Poincaré section "
                  f"({unit_of(label, units)})")
    ax.legend(loc="best", fontsize="small", markerscale=6)
    return ax


def overlay_branches(ax, branches, label: str, param: str | None = None, key: str = "u0"):
    """Overlay continuation branches: stable solid, unstable dashed.

    Tolerant of the branch type: any object with ``.points``, each point with ``.params``
    (dict) or ``.lam`` and ``.record`` (dict) and optionally ``.stability.stable``.

    key : "u0" plots the state at τ = 0 of the point (``point.u[i]`` of the state index of
        ``label``, the stroboscopic section of a forced orbit); "max", "min", "amplitude"
        plot ``record[key][label]``.
    """
    for n, br in enumerate(branches if isinstance(branches, (list, tuple)) else [branches]):
        pts = list(getattr(br, "points", []))
        labels = list(getattr(br, "labels", ()) or ())
        xs, ys, st = [], [], []
        for pt in pts:
            params = getattr(pt, "params", {}) or {}
            xv = params.get(param, getattr(pt, "lam", np.nan)) if param else getattr(pt, "lam", np.nan)
            yv = _branch_value(pt, label, key, labels)
            stab = getattr(pt, "stability", None)
            xs.append(float(xv))
            ys.append(yv)
            st.append(True if stab is None else bool(getattr(stab, "stable", True)))
        xs, ys, st = np.asarray(xs), np.asarray(ys, float), np.asarray(st)
        color = f"C{(n + 2) % 10}"
        for i in range(len(xs) - 1):
            solid = st[i] and st[i + 1]
            ax.plot(xs[i:i + 2], ys[i:i + 2], "-" if solid else "--", color=color,
                    lw=1.6 if solid else 1.1, zorder=3 if solid else 2,
                    label=f"branch {n + 1}" if i == 0 else None)
    return ax


def _branch_value(pt, label, key, labels):
    if key == "u0":
        u = np.asarray(getattr(pt, "u", []), float).reshape(-1)
        if labels and label in labels and u.size >= len(labels):
            return float(u[labels.index(label)])
        key = "max"
    rec = getattr(pt, "record", {}) or {}
    val = rec.get(key, {})
    if isinstance(val, dict):
        return float(val.get(label, np.nan))
    return float(val) if val is not None else np.nan


def lyapunov_plot(result, ax=None):
    """Convergence of the running Lyapunov exponent estimates."""
    ax = _ax(ax)
    for i in range(result.history.shape[1]):
        ax.plot(result.times, result.history[:, i], lw=0.8,
                label=f"λ{i + 1} = {result.exponents[i]:.4g}")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xscale("log")
    ax.set_xlabel("averaging time (s)")
    ax.set_ylabel("exponent (1/s)")
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{result.case}: Lyapunov spectrum")
    return ax


def exponent_diagram(results, param: str, ax=None, units=None):
    """Largest Lyapunov exponents over a parameter sweep (results of ``LyapunovJob``),
    marker colour by response class."""
    ax = _ax(ax)
    results = [r for r in results if r is not None]
    colors = {"periodic": "C0", "quasi-periodic": "C2", "chaotic": "C3", "hyperchaotic": "C4",
              "equilibrium": "C7", "unknown": "0.5"}
    v = np.array([r["value"] for r in results])
    lam = np.array([np.asarray(r["exponents"])[0] for r in results])
    ax.plot(v, lam, "-", color="0.6", lw=0.8)
    for kind, col in colors.items():
        sel = [r["kind"] == kind for r in results]
        if any(sel):
            ax.plot(v[sel], lam[sel], "o", ms=4, color=col, label=kind)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(axis_label(param, units))
    ax.set_ylabel("largest Lyapunov exponent λ₁ (1/s)")
    ax.legend(loc="best", fontsize="small")
    return ax
