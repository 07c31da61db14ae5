"""Shared pieces of ``casfsi identify`` and ``casfsi design``: arguments (the System with the
design variables of ``--design`` is :func:`casfsi.commands.common.system_from_args` with
``design=``), the design specification file, figures."""
from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np

from ..case import CaseError

BPM = 2.0 * math.pi / 60.0          # rad/s per beat per minute


# ---------------------------------------------------------------------------- arguments
def add_design_arguments(parser):
    """--design, --case-set, --max-iter, --tol (both commands)."""
    parser.add_argument("--design", action="append", default=None,
                        metavar="NAME[=LO:HI[:START]]",
                        help="declare a design variable (repeatable; bounds and start optional), "
                             "e.g. material.E_x=1e5:5e6; default: the case's [design] table")
    from .common import add_model_arguments
    add_model_arguments(parser)  # --case-set, --inplane
    parser.add_argument("--max-iter", type=int, default=200, help="IPOPT iterations (200)")
    parser.add_argument("--tol", type=float, default=None, help="IPOPT tolerance")


def parse_design(items) -> dict | None:
    """``--design`` items as {name: {lower, upper[, value]}} (None when none given).

    >>> parse_design(["material.E_x=1e5:5e6", "structure.preload_Nx"])
    {'material.E_x': {'lower': 100000.0, 'upper': 5000000.0}, 'structure.preload_Nx': {}}
    """
    from .common import CommandError
    if not items:
        return None
    out = {}
    for item in items:
        name, sep, rest = str(item).partition("=")
        name = name.strip()
        entry = {}
        if sep:
            parts = rest.split(":")
            if len(parts) not in (2, 3):
                raise CommandError(f"--design {item!r}: expected NAME=LO:HI or NAME=LO:HI:START")
            try:
                vals = [float(v) for v in parts]
            except ValueError:
                raise CommandError(f"--design {item!r}: bounds must be numbers") from None
            entry = {"lower": vals[0], "upper": vals[1]}
            if len(vals) == 3:
                entry["value"] = vals[2]
        out[name] = entry
    return out


def command_summary(case, system, p, build, sw, res, key: str, extra: dict, plot=None,
                    plot_path=None, title: str = ""):
    """The JSON summary of an optimization command (``key``: the result block), its figure;
    raises CommandFailed (summary still written) when IPOPT did not converge."""
    from .common import CommandFailed, timing
    out = {"case": case.name, "parameters": dict(zip(system.param_names, map(float, p))),
           "n_states": system.n_states,
           "timing": timing(build_s=system.meta.get("build_s", build.wall_s),
                            wall_s=sw.wall_s, cpu_s=sw.cpu_s, steps=res.iterations),
           "special_points": [], **extra, key: res.summary()}
    if plot_path:
        plot(out, plot_path, f"{case.name}: {title}")
    if not res.success:
        raise CommandFailed(res.message, out)
    return out


# ---------------------------------------------------------------------------- design spec
_SPEC_KEYS = ("amplitude", "objective", "omegas", "omegas_bpm", "peak", "peak_bpm",
              "max_amplitude", "ntst", "ncol", "amplitude_param", "design", "compliance",
              "min_frequency", "expand", "description", "measure", "band_response")


def load_design_spec(path) -> dict:
    """A design specification (TOML or JSON), validated, Ω in rad/s::

        amplitude = "w/h@x=0.09,th=0"     # state label or linear observable
        objective = "amplitude"           # or "minimize:NAME" / "maximize:NAME"
        measure = "max"                   # or "half-range": (max − min)/2, band orbits
        omegas_bpm = [130, 165, 200]      # band orbits (or omegas = [...] in rad/s)
        peak_bpm = [130, 200]             # optional free-Ω peak orbit range (or peak, rad/s)
        max_amplitude = 1.0               # optional bound on every orbit's amplitude
        ntst = 60                         # collocation mesh (ncol = 4)
        band_response = true              # continuation over the band before/after
        amplitude_param = "F"             # optional: warm start by a frequency response
        [compliance]                      # optional (shells), % per 100 mmHg, at x (m)
        lower = 2.0
        [min_frequency]                   # optional: mode dominated by label above f_hz
        label = "w1,0"
        f_hz = 30.0
        [design]                          # optional: like the case's [design] table

    Raises CaseError naming ``spec.<key>``.
    """
    p = Path(path)
    if not p.is_file():
        raise CaseError(f"spec: file not found: {str(path)!r}")
    try:
        raw = json.loads(p.read_text()) if p.suffix == ".json" else tomllib.loads(p.read_text())
    except (ValueError, tomllib.TOMLDecodeError) as err:
        raise CaseError(f"spec: {path}: cannot parse: {err}") from None
    bad = sorted(set(raw) - set(_SPEC_KEYS))
    if bad:
        raise CaseError(f"spec: unknown keys {bad}; valid: {list(_SPEC_KEYS)}")
    spec = {"amplitude": raw.get("amplitude"), "ntst": int(raw.get("ntst", 40)),
            "ncol": int(raw.get("ncol", 4)), "max_amplitude": raw.get("max_amplitude"),
            "amplitude_param": raw.get("amplitude_param"), "design": raw.get("design"),
            "compliance": raw.get("compliance"), "min_frequency": raw.get("min_frequency"),
            "expand": bool(raw.get("expand", False)), "measure": raw.get("measure", "max"),
            "band_response": bool(raw.get("band_response", True))}
    if spec["measure"] not in ("max", "half-range"):
        raise CaseError(f"spec.measure: 'max' or 'half-range', got {spec['measure']!r}")
    if not isinstance(spec["amplitude"], str):
        raise CaseError("spec.amplitude: missing (a state label or observable name)")
    spec["omegas"] = _frequencies(raw, "omegas")
    pk = _frequencies(raw, "peak")
    if pk is not None and len(pk) != 2:
        raise CaseError("spec.peak: give [lo, hi]")
    spec["peak"] = pk
    if not spec["omegas"] and pk is None:
        raise CaseError("spec.omegas: give band frequencies (omegas or omegas_bpm) or a peak")
    obj = raw.get("objective", "amplitude")
    if obj != "amplitude":
        kind, sep, name = str(obj).partition(":")
        if not sep or kind not in ("minimize", "maximize"):
            raise CaseError(f"spec.objective: 'amplitude', 'minimize:NAME' or 'maximize:NAME', "
                            f"got {obj!r}")
        obj = (kind, name)
    spec["objective"] = obj
    if spec["max_amplitude"] is not None and not spec["max_amplitude"] > 0:
        raise CaseError("spec.max_amplitude: must be > 0")
    for key, allowed in (("compliance", {"lower", "upper", "x"}),
                         ("min_frequency", {"label", "f_hz"})):
        v = spec[key]
        if v is not None and (not isinstance(v, dict) or set(v) - allowed):
            raise CaseError(f"spec.{key}: a table with keys {sorted(allowed)}")
    return spec


def _frequencies(raw, key):
    if key in raw and f"{key}_bpm" in raw:
        raise CaseError(f"spec.{key}: give {key} (rad/s) or {key}_bpm, not both")
    if f"{key}_bpm" in raw:
        vals, scale = raw[f"{key}_bpm"], BPM
    elif key in raw:
        vals, scale = raw[key], 1.0
    else:
        return [] if key == "omegas" else None
    if not isinstance(vals, list) or not all(isinstance(v, (int, float)) and v > 0 for v in vals):
        raise CaseError(f"spec.{key}: a list of positive frequencies")
    return [float(v) * scale for v in vals]


# ---------------------------------------------------------------------------- figures
def plot_identification(summary: dict, path, title: str):
    """Write :func:`identification_figure` to ``path`` (300 dpi PNG, or vector by suffix)."""
    import matplotlib.pyplot as plt

    from ..plotting import save_figure
    fig = identification_figure(summary, title)
    save_figure(fig, path)
    plt.close(fig)


def identification_figure(summary: dict, title: str):
    """Measured vs start vs fitted frequencies, their relative error to the measurement (%)
    with the 95 % band of the measurement, and the design-variable history (a Figure)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = summary["identification"]
    fr = res["frequencies"]
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 3.8))
    x = np.arange(len(fr))
    labels = [f["label"] for f in fr]
    for k, (key, lab) in enumerate((("measured_hz", "measured"), ("start_hz", "start"),
                                    ("fitted_hz", "fitted"))):
        a1.bar(x + (k - 1) * 0.27, [f[key] for f in fr], 0.27, label=lab)
    a1.errorbar(x - 0.27, [f["measured_hz"] for f in fr], [1.96 * f["sigma_hz"] for f in fr],
                fmt="none", ecolor="k", capsize=3)
    a1.set_xticks(x, labels)
    a1.set_xlabel("mode")
    a1.set_ylabel("f (Hz)")
    a1.legend(fontsize=8)
    a1.set_title("natural frequencies")
    _relative_errors(a2, fr, x, labels)
    _history(a3, res["history"], res["design_start"])
    fig.suptitle(title)
    return fig


def relative_errors(fr) -> tuple:
    """(start, fitted, band) in % of the measured frequency per mode: (f − f_measured) /
    f_measured × 100 and the half-width 1.96 σ / f_measured × 100 of the 95 % band."""
    meas = np.array([f["measured_hz"] for f in fr], float)
    start = (np.array([f["start_hz"] for f in fr], float) - meas) / meas * 100.0
    fitted = (np.array([f["fitted_hz"] for f in fr], float) - meas) / meas * 100.0
    band = 1.96 * np.array([f["sigma_hz"] for f in fr], float) / meas * 100.0
    return start, fitted, band


def _relative_errors(ax, fr, x, labels):
    """Bars of the relative error (%) of the start and fitted frequencies, the fitted values
    written on their bars, the measurement's 95 % band as error bars around zero."""
    start, fitted, band = relative_errors(fr)
    ax.bar(x - 0.2, start, 0.4, color="C1", label="start")
    bars = ax.bar(x + 0.2, fitted, 0.4, color="C2", label="fitted")
    ax.errorbar(x, np.zeros_like(x, dtype=float), band, fmt="none", ecolor="k", capsize=4,
                lw=0.8, label="95 % band of the measurement")
    for bar, value in zip(bars, fitted):
        ax.annotate(f"{value:+.2f} %", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    textcoords="offset points", xytext=(0, 3 if value >= 0 else -10),
                    ha="center", fontsize=7)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(x, labels)
    ax.set_xlabel("mode")
    ax.set_ylabel("relative error of f (%)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("error against the measurement")


def plot_design(summary: dict, path, title: str):
    """Amplitudes over the band before/after, and the design-variable history."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    res = summary["design"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    amps = res["amplitudes"]
    om = [a["omega"] for a in amps]
    order = np.argsort(om)
    band = summary.get("band_response") or {}
    for key, style, lab in (("start", "C0--", "start design"), ("optimum", "C1-",
                                                                 "optimized design")):
        if band.get(key):
            a1.plot(band[key]["omega"], band[key]["amplitude"], style, label=f"{lab} (continuation)")
    a1.plot(np.array(om)[order], np.array(res["amplitudes_start"])[order], "C0o",
            label="start design (NLP orbits)")
    a1.plot(np.array(om)[order], np.array([a["amplitude"] for a in amps])[order], "C1s",
            label="optimized design (NLP orbits)")
    a1.set_xlabel("Ω (rad/s)")
    from ..units import display_name, unit_of, units_of
    units = units_of(summary.get("units"))
    a1.set_ylabel(f"max |{display_name(summary['amplitude'], units)}| over a period "
                  f"({unit_of(summary['amplitude'], units)})")
    a1.legend()
    a1.set_title("response over the band")
    _history(a2, res["history"], res["design_start"])
    fig.suptitle(title)
    from ..plotting import save_figure
    save_figure(fig, path)
    plt.close(fig)


def _history(ax, history, start):
    from ..units import display_name
    for name, vals in history.items():
        if name == "objective" or not vals:
            continue
        ax.plot(np.arange(len(vals)), np.array(vals) / (start[name] or 1.0),
                label=display_name(name))
    ax.set_xlabel("IPOPT iteration")
    ax.set_ylabel("value / start value (–)")
    ax.set_title("design variables")
    ax.legend(fontsize=8)
