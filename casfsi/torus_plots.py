"""Figures of invariant tori (:class:`casfsi.continuation.torus.TorusBranch`), matplotlib.

``plot_torus`` draws invariant circles in a projection onto two state coordinates — of the
stroboscopic map for forced systems, with brute-force stroboscopic points (CVODES) overlaid;
of the Poincaré return map for autonomous ones, with brute-force section crossings (CVODES,
refined by :func:`casfsi.dynamics.poincare.section_crossings`) overlaid: stable circles
solid, unstable dashed. ``plot_torus_branch`` draws amplitude and rotation number against the
continuation parameter.

>>> import matplotlib; matplotlib.use("Agg")
>>> # ax = plot_torus(tb, "x1", "v1", system=system); ax.figure.savefig("torus.png")
"""
from __future__ import annotations

import numpy as np

from .units import axis_label, display_name, unit_of, units_of

__all__ = ["plot_torus", "plot_torus_branch", "stroboscopic_points", "section_points"]


def stroboscopic_points(system, torus, periods: int = 300, transient: float = 100.0,
                        settings=None) -> np.ndarray:
    """Brute-force stroboscopic points (periods, n) of ``system`` at the torus' parameters,
    started on the circle (:func:`casfsi.dynamics.poincare.stroboscopic`)."""
    from .dynamics.poincare import stroboscopic
    x0 = torus.points(4)[0]
    tr = stroboscopic(system, x0, torus.params, periods=int(periods), transient=transient,
                      settings=settings)
    return np.asarray(tr.x)


def section_points(system, torus, section: dict, returns: int = 300,
                   transient: float = 100.0, settings=None, samples_per_return: int = 40
                   ) -> np.ndarray:
    """Brute-force crossings (m, n) of the Poincaré section of an autonomous torus.

    ``section``: {"x0", "normal"} of the torus branch (``TorusBranch.start["section"]``), the
    hyperplane ⟨ν, x − x0⟩ = 0, crossed in the direction of the flow at the circle. The flow
    is integrated by CVODES from a point of the circle for ``transient`` returns (discarded),
    then ``returns`` mean return times ``torus.return_time`` sampled ``samples_per_return``
    times per return; each crossing is refined to ~1e-13 in time
    (:func:`casfsi.dynamics.poincare.hyperplane_section`). ``settings``: IntegratorSettings
    (default rtol 1e-11, atol 1e-13, those of the return map).
    """
    from .dynamics.integrate import IntegratorSettings, param_vector
    from .dynamics.poincare import HyperplaneSection, hyperplane_section
    normal = np.asarray(section["normal"], float)
    x0 = np.asarray(section["x0"], float)
    start = torus.points(4)[0]
    T = float(torus.return_time)
    if not np.isfinite(T) or T <= 0:
        raise ValueError(f"section_points: the torus has no return time ({T}): not an "
                         f"autonomous torus")
    p = param_vector(system, torus.params)
    rate = float(normal @ np.asarray(system.f(0.0, start, p), float).ravel())
    sec = HyperplaneSection(normal, float(normal @ x0), 1 if rate > 0 else -1)
    settings = settings or IntegratorSettings(rtol=1e-11, atol=1e-13)
    tr = hyperplane_section(system, start, sec, torus.params, duration=int(returns) * T,
                            dt=T / int(samples_per_return), transient=float(transient) * T,
                            settings=settings)
    return np.asarray(tr.x)


def _axis_label(label: str, units, system=None) -> str:
    """Label with unit: ``units`` one unit for all (str) or {label: unit} over the System's
    declared units and the table of :mod:`casfsi.units`."""
    if isinstance(units, str):
        return f"{display_name(label)} ({units})"
    return axis_label(label, {**units_of(system), **(units or {})})


def plot_torus(torus_branch, x: str, y: str, *, indices=None, system=None, points=None,
               periods: int = 300, transient: float = 100.0, units=None, ax=None):
    """Invariant circles in the (x, y) projection, stroboscopic points overlaid.

    Parameters
    ----------
    torus_branch : TorusBranch
    x, y : state labels of the projection
    indices : circles to draw (default first, middle and last)
    system : System; with it, brute-force stroboscopic points are simulated at each drawn
        circle (``periods`` after ``transient`` forcing periods, started on the circle);
        autonomous tori (a branch with ``start["section"]``): the crossings of the Poincaré
        section instead (``periods`` returns after ``transient`` returns,
        :func:`section_points`)
    points : dict index -> array (m, n) of stroboscopic points (section crossings) instead of
        simulating
    units : unit of the coordinates (str, or dict label -> unit over the System's declared
        units and the table of :mod:`casfsi.units`) for the axis labels, e.g. "m"
    ax : matplotlib Axes (default a new figure)
    """
    import matplotlib.pyplot as plt
    tb = torus_branch
    labels = list(tb.labels)
    for lab in (x, y):
        if lab not in labels:
            raise ValueError(f"unknown state {lab!r}; valid: {labels}")
    ix, iy = labels.index(x), labels.index(y)
    if not tb.tori:
        raise ValueError("plot_torus: the torus branch has no circles")
    if indices is None:
        indices = sorted({0, len(tb) // 2, len(tb) - 1})
    if ax is None:
        ax = plt.subplots(figsize=(6.0, 5.0))[1]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    section = (tb.start or {}).get("section")
    for c, i in enumerate(indices):
        t = tb.tori[i]
        U = t.points(400)
        U = np.vstack([U, U[:1]])
        col = colors[c % len(colors)]
        ax.plot(U[:, ix], U[:, iy], "-" if t.stable else "--", color=col, lw=1.4,
                label=f"{display_name(tb.param)} = {t.lam:.6g}, ρ = {t.rotation_number:.5f}"
                      f" ({'stable' if t.stable else 'unstable'})")
        P = None
        if points is not None and i in points:
            P = np.asarray(points[i])
        elif system is not None and section is not None:
            P = section_points(system, t, section, periods, transient)
        elif system is not None:
            P = stroboscopic_points(system, t, periods, transient)
        if P is not None:
            ax.plot(P[:, ix], P[:, iy], ".", ms=3, color=col, alpha=0.8)
    x0 = tb.start.get("x0")
    if x0 is not None:
        ax.plot([x0[ix]], [x0[iy]], "v", color="tab:brown", label="TR orbit x*(0)")
    ax.set_xlabel(_axis_label(x, units, system))
    ax.set_ylabel(_axis_label(y, units, system))
    if section is not None:
        ax.set_title("invariant circles on the Poincaré section (lines), CVODES section "
                     "crossings (dots)", fontsize=9)
    else:
        ax.set_title("invariant circles at t = 0 mod T (lines), CVODES stroboscopic points "
                     "(dots)", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return ax


def plot_torus_branch(torus_branch, *, units=None, axes=None, system=None):
    """Amplitude (top) and rotation number (bottom) against the continuation parameter;
    stable solid, unstable dashed. Returns the two Axes."""
    import matplotlib.pyplot as plt
    tb = torus_branch
    if axes is None:
        axes = plt.subplots(2, 1, sharex=True, figsize=(6.0, 5.5))[1]
    lam, amp, rho, st = tb.lam, tb.amplitude, tb.rotation_number, tb.stable
    for k in range(len(tb) - 1):
        solid = bool(st[k] and st[k + 1])
        style, z = ("-", 3) if solid else ("--", 2)     # a stable stretch drawn on top
        axes[0].plot(lam[k:k + 2], amp[k:k + 2], style, color="tab:blue", zorder=z)
        axes[1].plot(lam[k:k + 2], rho[k:k + 2], style, color="tab:blue", zorder=z)
    axes[0].plot([tb.start["lam"]], [0.0], "v", color="tab:brown", label="TR")
    table = {**units_of(system), **(units if isinstance(units, dict) else {})}
    unit = units if isinstance(units, str) else unit_of(tb.amplitude_label, table)
    axes[0].set_ylabel(f"torus amplitude max|{display_name(tb.amplitude_label, table)} − c0| "
                       f"({unit})")
    axes[1].set_ylabel("rotation number ρ (turns per forcing period)")
    axes[1].set_xlabel(axis_label(tb.param, table))
    axes[0].legend(fontsize=8)
    return axes
