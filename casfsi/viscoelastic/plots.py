"""Figures of the QLV model (physics.md §11): relaxation functions, fits over data, dynamic moduli.

Functions draw on a fresh matplotlib ``Figure`` (no pyplot state), save it to ``path`` (PNG,
SVG or PDF by suffix) and return the path. Directions are labelled "circumferential (θ)" and
"axial (x)"; stresses in MPa, time in s, frequency ω in rad/s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..dynamics import plots as _dplots

PHYSIOLOGICAL_BAND = (6.28, 18.8)          # rad/s, docs/physics.md §11.5
DIRECTION_LABEL = {"theta": "circumferential (θ)", "x": "axial (x)"}
DIRECTION_COLOR = {"theta": "tab:red", "x": "tab:blue"}


def save(fig, path) -> Path:
    """Write ``fig`` to ``path`` (folders created; PNG, SVG, PDF by suffix)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return _dplots.save(fig, path)


def _label(key):
    return DIRECTION_LABEL.get(key, str(key))


def _color(key, i):
    return DIRECTION_COLOR.get(key, f"C{i + 2}")


def plot_relaxation(relaxations: dict, path, t_range=(1e-4, 1e4)) -> Path:
    """G(t) on a log time axis with its long-time limits G(∞) (dotted) and τ1, τ2 marked."""
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.subplots()
    t = np.geomspace(*t_range, 600)
    for i, (key, G) in enumerate(relaxations.items()):
        c = _color(key, i)
        ax.semilogx(t, G.G(t), color=c, label=f"{_label(key)}: a = {G.a:.4g}, "
                                                f"τ1 = {G.tau1:.3g} s, τ2 = {G.tau2:.3g} s")
        ax.axhline(G.G_inf, color=c, ls=":", lw=1)
        ax.plot([G.tau1, G.tau2], G.G(np.array([G.tau1, G.tau2])), "o", color=c, ms=4)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("reduced relaxation function G(t)")
    ax.set_title("Fung reduced relaxation (dots: τ1, τ2; dotted: G(∞))")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return save(fig, path)


def plot_dynamic_moduli(relaxations: dict, path, omega_range=(1e-3, 1e4),
                        marks=(10.0,)) -> Path:
    """tan δ(ω) and the reduced storage modulus G'(ω), physiological band shaded."""
    fig = Figure(figsize=(6.4, 6.4), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    w = np.geomspace(*omega_range, 600)
    for i, (key, G) in enumerate(relaxations.items()):
        c = _color(key, i)
        ax1.semilogx(w, G.tan_delta(w), color=c, label=f"{_label(key)}: a = {G.a:.4g}, "
                                                      f"τ1 = {G.tau1:.3g} s, τ2 = {G.tau2:.3g} s")
        ax2.semilogx(w, G.storage(w), color=c, label=_label(key))
        for wm in marks:
            ax1.plot(wm, G.tan_delta(wm), "o", color=c, ms=4)
            ax2.plot(wm, G.storage(wm), "o", color=c, ms=4)
    for ax in (ax1, ax2):
        ax.axvspan(*PHYSIOLOGICAL_BAND, color="0.85", zorder=0)
        ax.grid(True, which="both", alpha=0.3)
    ax1.set_ylabel("loss tangent tan δ")
    ax1.set_title("Loss tangent and storage modulus (reduced)")
    ax1.plot([], [], "o", color="0.3", ms=4, label="ω = " + ", ".join(f"{m:g}" for m in marks)
             + " rad/s")
    ax1.fill_between([], [], color="0.85", label="physiological band 6.28–18.8 rad/s")
    ax2.legend(*ax1.get_legend_handles_labels(), fontsize=8, loc="lower right")
    ax2.set_ylabel("reduced storage modulus G'(ω)")
    ax2.set_xlabel("angular frequency ω (rad/s)")
    return save(fig, path)


def plot_relaxation_fit(curves: dict, path) -> Path:
    """Ramp-and-hold stress: data (dots) and fitted model (line) per direction.

    curves : {direction: {"t": data times, "stress": data (Pa), "t_model", "model" (Pa),
    "t0": end of ramp}}. Left: the whole history on a log axis in t − t0 + ... (time since the
    start, log); right: the ramp and the first seconds of the hold on a linear axis.
    """
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for i, (key, c) in enumerate(curves.items()):
        col = _color(key, i)
        for ax in (ax1, ax2):
            ax.plot(c["t"], np.asarray(c["stress"]) / 1e6, ".", color=col, ms=3,
                    label=f"{_label(key)}: data")
            ax.plot(c["t_model"], np.asarray(c["model"]) / 1e6, "-", color=col, lw=1.2,
                    label=f"{_label(key)}: fit")
        ax2.axvline(c["t0"], color=col, ls=":", lw=1)
    ax1.set_xscale("log")
    ax1.set_xlabel("time since start of ramp (s)")
    ax2.set_xlim(0, 4 * max(c["t0"] for c in curves.values()))
    ax2.set_xlabel("time (s) (dotted: end of ramp t0)")
    for ax in (ax1, ax2):
        ax.set_ylabel("2nd Piola–Kirchhoff stress (MPa)")
        ax.grid(True, which="both", alpha=0.3)
    ax1.set_title("Ramp-and-hold relaxation: whole test")
    ax2.set_title("ramp and early hold")
    ax1.legend(fontsize=7)
    return save(fig, path)


def plot_extension_fit(curves: dict, path) -> Path:
    """Extension test σ̃(ε): data (dots) and fitted hyperelastic law (line), per direction.

    curves : {direction: {"strain", "stress" (Pa), "strain_model", "model" (Pa)}}; two panels
    (the circumferential strains are ten times smaller).
    """
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    for i, (ax, (key, c)) in enumerate(zip(axes, curves.items())):
        col = _color(key, i)
        ax.plot(c["strain"], np.asarray(c["stress"]) / 1e6, ".", color=col, ms=3, label="data")
        ax.plot(c["strain_model"], np.asarray(c["model"]) / 1e6, "-", color=col, label="fit")
        ax.set_xlabel(f"Green strain ε ({_label(key)} test)")
        ax.set_ylabel("2nd Piola–Kirchhoff stress (MPa)")
        ax.set_title(f"Extension, {_label(key)}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return save(fig, path)


def plot_modal_damping(model: list, measured: list, path, relaxations: dict | None = None,
                       label_below_hz: float = 120.0) -> Path:
    """ζ of modes vs frequency: QLV model modes and ½ tan δ(ω) curves against measured values.

    model : [{"label", "f_hz", "zeta"}] (modes of the System with damping.zeta = "qlv");
    measured : [{"label", "f_hz", "zeta"}]; relaxations : curves ½ tan δ(2πf) per direction.
    Model modes below ``label_below_hz`` are labelled.
    """
    fig = Figure(figsize=(6.6, 4.4), layout="constrained")
    ax = fig.subplots()
    fmax = max([r["f_hz"] for r in model + measured] + [100.0])
    if relaxations:
        f = np.geomspace(10, 1.2 * fmax, 300)
        for i, (key, G) in enumerate(relaxations.items()):
            ax.semilogx(f, 100 * G.modal_damping_ratio(2 * np.pi * f), color=_color(key, i),
                        lw=1, label=f"½ tan δ(2πf), {_label(key)}")
    for r in model:
        ax.plot(r["f_hz"], 100 * r["zeta"], "o", color="k", ms=4)
        if r["f_hz"] < label_below_hz:
            ax.annotate(r["label"], (r["f_hz"], 100 * r["zeta"]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
    for r in measured:
        ax.plot(r["f_hz"], 100 * r["zeta"], "s", color="tab:green", ms=6, mfc="none")
        ax.annotate(r["label"], (r["f_hz"], 100 * r["zeta"]), fontsize=7, color="tab:green",
                    xytext=(4, -9), textcoords="offset points")
    ax.plot([], [], "o", color="k", ms=4, label="model modes, damping.zeta = 'qlv'")
    ax.plot([], [], "s", color="tab:green", mfc="none", label="measured (modal test)")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("damping ratio ζ (%)")
    ax.set_title("Modal damping from QLV material loss vs measurement")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def fit_figures(prefix, ext, tests, law, k, rels) -> list:
    """Extension and relaxation fits over the data: PREFIX_extension.png, PREFIX_relaxation.png
    (the figures of ``casfsi qlv --plot`` and of the QLV study); returns their paths."""
    from pathlib import Path

    import numpy as np

    from .histories import uniaxial_stress_history
    prefix = Path(prefix)
    stem = prefix.with_suffix("") if prefix.suffix else prefix
    suffix = prefix.suffix or ".png"
    ecurves = {}
    for d in ext:
        e = np.linspace(0, d.strain.max(), 200)
        ecurves[d.direction] = {"strain": d.strain, "stress": d.stress, "strain_model": e,
                                "model": law.uniaxial(d.direction, e)["stress"]}
    rcurves = {}
    for d, (data, hist) in tests.items():
        tm = np.unique(np.concatenate([np.linspace(1e-3, hist.t0, 100),
                                       hist.t0 + np.geomspace(1e-4, data.time.max() - hist.t0
                                                              if data.time.max() > hist.t0
                                                              else 1.0, 200)]))
        rcurves[d] = {"t": data.time, "stress": data.stress, "t_model": tm, "t0": hist.t0,
                      "model": uniaxial_stress_history(law.scaled(k), d, rels[d], hist, tm)}
    return [plot_extension_fit(ecurves, f"{stem}_extension{suffix}"),
            plot_relaxation_fit(rcurves, f"{stem}_relaxation{suffix}")]
