"""Figures of fitted waveforms: samples against the Fourier fit (docs/physics.md §10).

Kept apart from :mod:`casfsi.physics.waveforms` so that the physics imports no plotting
library. Functions draw on a fresh matplotlib ``Figure`` (Agg, no pyplot state).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .waveforms import FourierFit


def plot_fit(t, y, fit: FourierFit, quantity: str = "y", unit: str = "",
             title: str | None = None) -> Figure:
    """Samples (dots) and the fitted series (line) over one period, with the residual below.

    Time axis t/T (T = ``fit.period``; samples folded into one period); the fit is drawn on
    a dense grid, so an under-resolved fit shows between the samples. The legend gives N and
    the relative L2 truncation error.

    Parameters
    ----------
    t, y : the samples (s, units of y); fit : the fit to them
    quantity, unit : axis label pieces, e.g. "U", "m/s"
    title : figure title (default: "Fourier fit, N harmonics")
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    T = fit.period
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    phase = ((t - t[0]) / T) % 1.0
    tt = np.linspace(0.0, 1.0, 801)
    label = f"{quantity} ({unit})" if unit else quantity
    top.plot(phase, y, "o", ms=3, color="0.25", label="samples")
    top.plot(tt, fit(t[0] + tt * T), color="C0", lw=1.4,
             label=f"fit, N = {fit.n_harmonics} (rel. L2 error {100 * fit.rel_error:.2f} %)")
    top.axhline(fit.mean, color="C0", lw=0.7, ls=":", label=f"mean {fit.mean:.5g}")
    top.set_ylabel(label)
    top.legend(loc="upper right", fontsize="small")
    top.set_title(title or f"Fourier fit, {fit.n_harmonics} harmonics")
    bottom.plot(phase, y - fit(t), "o", ms=2.5, color="C3")
    bottom.axhline(0.0, color="0.5", lw=0.7)
    bottom.set_ylabel(f"residual ({unit})" if unit else "residual")
    bottom.set_xlabel("t / T (–)")
    bottom.set_xlim(0.0, 1.0)
    return fig


def save_fit_plot(path, t, y, fit: FourierFit, **kwargs) -> Path:
    """Write :func:`plot_fit` to ``path`` (PNG, SVG, PDF by suffix); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    plot_fit(t, y, fit, **kwargs).savefig(path, dpi=300)
    return path
