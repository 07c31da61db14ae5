"""Parts of the plate study (:mod:`studies.plate_pulsatile`) for the analyses of issue 7.

Each function computes one analysis on a given System, saves its branches/trajectories and figure
into ``out_dir`` as soon as they are computed (appending the paths to ``files``) and returns a
JSON-ready dict (plus live objects under keys starting with ``_``, dropped from the summary):

- :func:`imperfect_bifurcation`: static w1,1 vs U at p_s > 0 (the imperfect pitchfork), the
  primary branch from the pre-deformed state at U = 0 and the remote branch (opposite sign of
  w1,1, ending at a limit point), next to the p_s = 0 pitchfork;
- :func:`first_mode_frc`: frequency responses near the first mode (direct forcing by the
  pressure-gradient load W_II, docs/physics.md §5.1) around the p_s equilibrium;
- :func:`backbone_coefficient`: the cubic backbone coefficient of the single-mode reduction
  (hardening > 0, softening < 0) about an equilibrium;
- :func:`internal_resonance`: time histories, phase planes and spectra of the w modes;
- :func:`slow_pulsation_sweep`: the response vs Ū at a slow pulsation for several χ.

Conventions: SI units; w1,1/h signed (a positive p_s pushes the plate toward −z, w1,1 < 0);
Ω/ω11 with ω11 the first natural frequency in quiescent water (as in the whole study).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from casfsi.continuation import (ContinuationSettings, EquilibriumProblem, continue_branch)

from studies._common import save_figure


#: extra figure formats written beside every PNG (``--formats svg,pdf``)
FIGURE_FORMATS: tuple = ()


def log(msg: str) -> None:
    print(f"[plate_pulsatile] {msg}", flush=True)


def _save(branch, path: Path, files: list) -> Path:
    """Save a Branch (.npz), record and log its path."""
    path = branch.save(path)
    files.append(str(path))
    log(f"  saved {path}")
    return path


def _save_figure(fig, path: Path, files: list, formats=()) -> Path:
    """:func:`studies._common.save_figure` with the study's extra formats (``formats`` or
    FIGURE_FORMATS, e.g. ("svg", "pdf")) and its log."""
    return save_figure(fig, path, files, log, formats or FIGURE_FORMATS)


def w_indices(system) -> list:
    """Indices of the w coordinates among the first N states."""
    N = system.n_states // 2
    return [i for i, lab in enumerate(system.labels[:N]) if lab.startswith("w")]


def mirror_w(system, x) -> np.ndarray:
    """The state with every w coordinate (and velocity) negated: the w → −w symmetry of the
    p_s = 0, no-gradient-load equations (u, v unchanged; von Kármán energy even in w)."""
    N = system.n_states // 2
    y = np.array(x, float)
    for i in w_indices(system):
        y[i] *= -1.0
        y[N + i] *= -1.0
    return y


# ====================================================================== equilibria
def equilibria(system, param: str, p, x0, lam0: float, lam_end: float, h: float, *,
               lam_other: float | None = None, ds: float, ds_max: float,
               max_steps: int = 300):
    """Equilibria continued in ``param`` from (x0, lam0) towards lam_end (state weights 1/h²;
    LP, BP detected). ``lam_other`` bounds the range on the other side (default lam0 ∓ ds)."""
    prob = EquilibriumProblem(system, param, p=p, weights=np.full(system.n_states, 1.0 / h ** 2))
    up = lam_end >= lam0
    other = (lam0 - 4 * ds if up else lam0 + 4 * ds) if lam_other is None else lam_other
    lo, hi = sorted([lam_end, other])
    sett = ContinuationSettings(ds=ds, ds_max=ds_max, max_steps=max_steps, lam_min=lo,
                                lam_max=hi, detect={"LP", "BP"},
                                direction=1 if up else -1)
    return continue_branch(prob, np.asarray(x0, float), lam0, sett)


def point_at(branch, lam: float):
    """The state of ``branch`` at parameter ``lam`` (Newton from the nearest point)."""
    from casfsi.continuation import find_equilibrium
    near = min(branch.points, key=lambda pt: abs(pt.lam - lam))
    if abs(near.lam - lam) < 1e-12 * max(1.0, abs(lam)):
        return near.u
    prob = branch.problem
    p = prob.params(lam)
    eq = find_equilibrium(prob.system, near.u, p)
    if not eq.success:
        raise RuntimeError(f"no equilibrium at {prob.param} = {lam}: {eq.message}")
    return eq.x


def pressure_state(system, p_s: float, U: float, h: float, base: dict | None = None):
    """Equilibrium at mean pressure p_s and steady U (χ = 0): p_mean ramped 0 → p_s at U = 0
    from q = 0, then U continued 0 → U. Returns the state (n_states,)."""
    p0 = system.params(dict(base or {}, **{"flow.ratio": 0.0, "flow.Omega": 0.0,
                                           "flow.U": 0.0}))
    x = np.zeros(system.n_states)
    if p_s != 0.0:
        br = equilibria(system, "pressure.p_mean", p0, x, 0.0, p_s, h, ds=abs(p_s) / 20,
                        ds_max=abs(p_s) / 5)
        x = point_at(br, p_s)
    if U != 0.0:
        p1 = system.params({"pressure.p_mean": p_s}, base=p0)
        br = equilibria(system, "flow.U", p1, x, 0.0, U, h, ds=0.25, ds_max=0.5)
        x = point_at(br, U)
    return x


# ====================================================================== (a) imperfect
def imperfect_bifurcation(system, stat: dict, p_s: float, U_max: float, h: float, out_dir: Path,
                          files: list, prefix: str = "static") -> dict:
    """Static branches at mean pressure p_s > 0 (the imperfect pitchfork).

    primary: from the pre-deformed state at U = 0 (p_mean ramped 0 → p_s), continued in U to
    U_max. remote: the p_s = 0 buckled branch's last point, taken on the half with w1,1 of the
    sign opposite to the primary (mirrored if needed), p_mean ramped 0 → p_s at that U, then U
    continued downwards: it turns at a limit point (LP, the fold of the imperfect pitchfork)
    and returns unstable towards U_max.
    """
    i = system.state_index("w1,1")
    p0 = system.params({"flow.ratio": 0.0, "flow.Omega": 0.0, "flow.U": 0.0})
    pp = system.params({"pressure.p_mean": p_s}, base=p0)
    log(f"  p_s = {p_s:g} Pa: pre-deformed state at U = 0, then continued in U")
    x0 = pressure_state(system, p_s, 0.0, h)
    primary = equilibria(system, "flow.U", pp, x0, 0.0, U_max, h, ds=0.25, ds_max=0.5)
    _save(primary, out_dir / f"{prefix}_primary.npz", files)
    out = {"p_s": p_s, "w11_over_h_at_U0": float(x0[i] / h),
           "primary": _branch_table(primary, i, h), "_primary": primary, "_remote": None}
    buckled = stat.get("buckled")
    if buckled is None or not buckled.points:
        out["remote_message"] = "no buckled branch at p_s = 0 to start the remote branch from"
        return out
    last = buckled.points[-1]
    xb = np.array(last.u, float)
    if np.sign(xb[i]) == np.sign(x0[i]):
        xb = mirror_w(system, xb)
    U_end = float(last.lam)
    pb = system.params({"flow.U": U_end}, base=p0)
    ramp = equilibria(system, "pressure.p_mean", pb, xb, 0.0, p_s, h, ds=abs(p_s) / 20,
                      ds_max=abs(p_s) / 5)
    if ramp.of_kind("LP"):
        p_fold = float(ramp.of_kind("LP")[0].point.lam)
        out["remote_message"] = (f"no remote branch for U ≤ {U_end:.4g} m/s: from the "
                                 f"(mirrored) buckled state at U = {U_end:.4g} m/s the p_mean "
                                 f"ramp folds at p = {p_fold:.4g} Pa < p_s")
        out["remote_fold_pressure_at_U_max"] = p_fold
        log("  " + out["remote_message"])
        return out
    xr = point_at(ramp, p_s)
    remote = equilibria(system, "flow.U", pp, xr, U_end, 0.0, h, lam_other=U_end + 1e-6,
                        ds=0.1, ds_max=0.25)
    _save(remote, out_dir / f"{prefix}_remote.npz", files)
    out["_remote"] = remote
    out["remote"] = _branch_table(remote, i, h)
    lps = remote.of_kind("LP")
    out["remote_lp"] = [{"U": float(sp.point.lam), "w11_over_h": float(sp.point.u[i] / h)}
                        for sp in lps]
    log(f"  primary: w1,1/h = {x0[i] / h:.4f} at U = 0, {primary.points[-1].u[i] / h:.4f} at "
        f"U = {primary.points[-1].lam:.3f} m/s ({primary.status}; "
        f"{'all stable' if all(primary.stable) else 'NOT all stable'}, "
        f"{len(primary.of_kind('BP'))} BP); remote: "
        + (", ".join(f"LP at U = {d['U']:.5f} m/s, w1,1/h = {d['w11_over_h']:.4f}"
                     for d in out["remote_lp"]) or f"no LP ({remote.status})"))
    return out


def _branch_table(br, i: int, h: float, every: int = 1) -> dict:
    """U, w1,1/h and stability of a static branch (JSON)."""
    pts = br.points[::every]
    return {"U": [float(p.lam) for p in pts], "w11_over_h": [float(p.u[i] / h) for p in pts],
            "stable": [bool(p.stability.stable) if p.stability else None for p in pts],
            "status": br.status, "special": [{"kind": s.kind.value, "U": float(s.point.lam)}
                                             for s in br.special]}


def static_panels_figure(panels: list, U_ref: float, h: float, path: Path, files: list,
                         formats=()) -> Path:
    """Side by side, one panel per potential: w1,1/h vs U/U_ref of the p_s = 0 pitchfork
    (trivial, buckled and its mirror) and the p_s > 0 primary and remote branches.

    panels : list of dicts with keys ``title``, ``system``, ``trivial``, ``buckled``,
        ``U_div`` and ``pressure``: a list of (p_s, primary, remote) (Branch objects or None)
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.plotting import plot_branch
    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.6), sharey=True,
                             squeeze=False)
    for ax, pn in zip(axes[0], panels):
        i = pn["system"].state_index("w1,1")
        curves = [(pn["trivial"], 1.0, "p_s = 0: trivial", "k"),
                  (pn["buckled"], 1.0, "p_s = 0: buckled", "tab:blue"),
                  (pn["buckled"], -1.0, "_nolegend_", "tab:blue")]
        for (p_s, primary, remote), cols in zip(pn["pressure"], (("tab:red", "tab:orange"),
                                                                 ("tab:purple", "tab:green"))):
            curves += [(primary, 1.0, f"p_s = {p_s:g} Pa: primary", cols[0]),
                       (remote, 1.0, f"p_s = {p_s:g} Pa: remote", cols[1])]
        for br, sgn, name, col in curves:
            if br is None or not br.points:
                continue
            plot_branch([br], y=(lambda pt, s=sgn: s * pt.u[i] / h), ax=ax,
                        x_scale=1.0 / U_ref, names=[name], colors=[col],
                        annotate=sgn > 0)
        if pn.get("U_div"):
            ax.axvline(pn["U_div"] / U_ref, color="0.5", ls=":", lw=1)
        ax.set_title(pn["title"], fontsize=10)
        ax.set_ylabel("w1,1 / h  (static)")
        ax.set_xlabel(f"U / U_div,galerkin  (U_div,galerkin = {U_ref:.4f} m/s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    return _save_figure(fig, path, files, formats)


def public(d):
    """A copy of a result dict without its live objects (keys starting with "_"), recursively."""
    if isinstance(d, dict):
        return {k: public(v) for k, v in d.items() if not str(k).startswith("_")}
    if isinstance(d, (list, tuple)):
        return [public(v) for v in d]
    return d


# ====================================================================== (c) first-mode FRC
def first_frequency(system, x, p) -> float:
    """Lowest gyroscopic natural frequency (rad/s) about the equilibrium state x (physics §8.2)."""
    from casfsi.analysis import modes as md
    N = system.n_states // 2
    return float(md.natural_modes(system, np.asarray(x)[:N], p, flow="mean").omega[0])


def first_mode_frc(system, red, U: float, chi: float, p_s: float, h: float, *,
                   omega_span=(0.6, 1.6), ntst: int = 30, ncol: int = 4, ds_max: float = 0.01,
                   max_steps: int = 400) -> dict:
    """Frequency response near the first mode about the equilibrium at (U, p_s).

    ``system`` (full) and ``red`` (u, v condensed) both carry the pressure-gradient load W_II,
    the direct forcing ∝ ŪχΩ cos Ωt of docs/physics.md §5.1. The equilibrium at (U, p_s) is the rest
    state; χ is ramped from 0 at Ω = omega_span[0]·ω1 and Ω continued up to omega_span[1]·ω1,
    ω1 the lowest gyroscopic frequency about that equilibrium. The amplitude is half the
    peak-to-peak excursion of w1,1 over the period, A = (max − min)/2 (about the static state).
    ``ds_max`` is the largest arclength step in units of ω1.
    Returns the table of the curve, its peak and special points (``_branch``, ``_problem``).
    """
    from casfsi.continuation.periodic import frequency_response
    base = {"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0, "pressure.p_mean": p_s}
    xs = pressure_state(system, p_s, U, h)
    w1 = first_frequency(system, xs, system.params(base))
    Nr = red.n_states // 2
    x_rest = np.zeros(red.n_states)
    for k, lab in enumerate(red.labels[:Nr]):
        x_rest[k] = xs[system.state_index(lab)]
    om_from, om_to = omega_span[0] * w1, omega_span[1] * w1
    # arclength steps scaled with ω1 (ω1 ranges over 3–65 rad/s between the cases)
    sett = ContinuationSettings(ds=0.002 * w1, ds_max=ds_max * w1, max_steps=max_steps,
                                detect={"LP", "BP", "PD", "TR"})
    p = red.params(dict(base, **{"flow.Omega": om_from}))
    t0 = time.perf_counter()
    fr = frequency_response(red, om_from, om_to, amplitude_param="flow.ratio", amplitude=chi,
                            x_rest=x_rest, ntst=ntst, ncol=ncol, settings=sett, params=p)
    wall = time.perf_counter() - t0
    out = {"U": U, "chi": chi, "p_s": p_s, "omega1": w1, "w11_static_over_h":
           float(xs[system.state_index("w1,1")] / h), "wall_s": wall, "_branch": fr.branch,
           "_problem": fr.problem}
    if fr.branch is None:
        out["message"] = f"ramp of χ failed: {fr.ramp.status}: {fr.ramp.message}"
        log("  " + out["message"])
        return out
    br = fr.branch
    for pt in br.points:
        mx, mn = pt.record["max"]["w1,1"], pt.record["min"]["w1,1"]
        pt.record["derived"] = {"A/h": 0.5 * (mx - mn) / h, "Omega/omega1": pt.lam / w1}
    A = np.array([pt.record["derived"]["A/h"] for pt in br.points])
    k = int(np.argmax(A))
    out.update({"status": br.status, "n_points": len(br),
                "peak": {"Omega_over_omega1": float(br.points[k].lam / w1),
                         "A_over_h": float(A[k]),
                         "stable": bool(br.points[k].stability.stable)
                         if br.points[k].stability else None},
                "special": [{"kind": s.kind.value, "Omega_over_omega1": float(s.point.lam / w1),
                             "A_over_h": float(s.point.record["derived"]["A/h"])
                             if "derived" in s.point.record else None}
                            for s in br.special],
                "curve": {"Omega_over_omega1": [float(pt.lam / w1) for pt in br.points],
                          "A_over_h": [float(a) for a in A],
                          "stable": [bool(s) for s in br.stable]}})
    log(f"  FRC U = {U:g} m/s, χ = {chi:g}, p_s = {p_s:g} Pa (ω1 = {w1:.4f} rad/s, static "
        f"w1,1/h = {out['w11_static_over_h']:.3f}): peak A/h = {A[k]:.4f} at Ω/ω1 = "
        f"{out['peak']['Omega_over_omega1']:.4f}; "
        + (", ".join(f"{s['kind']} {s['Omega_over_omega1']:.4f}" for s in out["special"])
           or "no special point") + f" ({br.status}, {len(br)} points, {wall:.1f} s)")
    return out


def backbone_coefficient(red, x_eq, p, label: str = "w1,1", scale: float = 1e-3) -> dict:
    """Single-mode reduction of ``red`` (u, v condensed) along ``label`` about the equilibrium
    x_eq: the restoring force per unit modal mass f(y) = −q̈ of y (other coordinates at their
    equilibrium values, velocities 0) fitted as k y + a2 y² + a3 y³ (least squares on ±scale),
    and the backbone ω_NL = ω(1 + κ A²), κ = (9 a3 k − 10 a2²)/(24 k²) (Lindstedt–Poincaré,
    quadratic plus cubic), A the amplitude in m. κ > 0: hardening; κ < 0: softening.
    """
    N = red.n_states // 2
    i = red.state_index(label)
    ys = np.linspace(-scale, scale, 21)
    f = []
    for y in ys:
        x = np.array(x_eq, float)
        x[N:] = 0.0
        x[i] += y
        f.append(-float(red.f(0.0, x, p)[N + i]))
    c = np.polyfit(ys, f, 3)          # a3, a2, k, f0
    a3, a2, k = float(c[0]), float(c[1]), float(c[2])
    kappa = (9 * a3 * k - 10 * a2 ** 2) / (24 * k ** 2)
    return {"k": k, "a2": a2, "a3": a3, "kappa": kappa, "omega": math.sqrt(max(k, 0.0))}


def frc_figure(panels: list, h: float, path: Path, files: list, formats=()) -> Path:
    """Frequency responses near the first mode, A/h vs Ω/ω1 (ω1 about each static state),
    one panel per (potential, p_s), one curve per (U, χ), with the single-mode backbone
    Ω/ω1 = 1 + κA² dotted. panels: dicts ``title``, ``curves`` (results of
    :func:`first_mode_frc`), ``backbones`` ({U: κ h²})."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.plotting import plot_branch
    n = len(panels)
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.2 * cols, 4.4 * rows), squeeze=False)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for ax, pn in zip(axes.ravel(), panels):
        top = 0.0
        for c, res in zip(colors, pn["curves"]):
            br = res.get("_branch")
            if br is None or not br.points:
                continue
            plot_branch([br], y=lambda pt: pt.record["derived"]["A/h"], ax=ax,
                        x_scale=1.0 / res["omega1"], colors=[c],
                        names=[f"U = {res['U']:g} m/s, χ = {res['chi']:g}"])
            top = max(top, res["peak"]["A_over_h"])
        A = np.linspace(0.0, max(top, 0.1) * 1.05, 80)
        for (U, kh2), ls in zip(pn["backbones"].items(), (":", "-.")):
            x = 1.0 + kh2 * A ** 2
            ok = (x > 0.3) & (x < 3.0)
            ax.plot(x[ok], A[ok], ls, color="0.3", lw=1,
                    label=f"backbone, single-mode reduction (U = {U:g} m/s)")
        ax.axvline(1.0, color="0.6", lw=0.8)
        ax.set_title(pn["title"], fontsize=10)
        ax.set_xlabel("Ω / ω1  (ω1: first frequency about the static state at U, p_s)")
        ax.set_ylabel("A / h = (max − min) w1,1 / 2h")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return _save_figure(fig, path, files, formats)


# ====================================================================== (d) internal resonance
def internal_resonance(system, U: float, Omega: float, chi: float, h: float, *,
                       transient: int = 400, periods: int = 96, samples: int = 32,
                       labels=("w1,1", "w2,1", "w3,1", "w2,3"), rtol: float = 1e-9) -> dict:
    """Forced response of the full System (u, v dynamic; gradient load as built) at steady
    mean speed U, pulsation χ, frequency Ω (rad/s), p_s = 0: CVODES from a small perturbation
    of every w (0.01 h), ``transient`` periods discarded, then ``periods`` periods recorded
    with ``samples`` per period (``periods`` a multiple of 6: Ω/2 and Ω/3 fall on bins).
    Per label (those in the basis): amplitude spectrum of w/h (Hann), its lines at rational
    multiples (n/m)Ω, m ≤ 3, and the period of the stroboscopic section t = kT.
    Returns a JSON-ready dict plus ``_traj`` (the Trajectory)."""
    from casfsi.dynamics import IntegratorSettings, simulate
    from casfsi.dynamics.poincare import detect_period
    from casfsi.dynamics.spectra import amplitude_spectrum
    labels = [lab for lab in labels if lab in system.labels]
    p = system.params({"flow.U": U, "flow.ratio": chi, "flow.Omega": Omega,
                       "pressure.p_mean": 0.0})
    x0 = np.zeros(system.n_states)
    for i in w_indices(system):
        x0[i] = 0.01 * h
    ist = IntegratorSettings(rtol=rtol, atol=1e-12 * h)
    t0 = time.perf_counter()
    tr = simulate(system, x0, p, periods=periods, samples_per_period=samples,
                  transient=transient, settings=ist)
    wall = time.perf_counter() - t0
    out = {"U": U, "Omega": Omega, "chi": chi, "status": tr.status, "wall_s": wall,
           "transient_periods": transient, "recorded_periods": periods, "modes": {},
           "_traj": tr}
    if not tr.ok:
        out["message"] = tr.message
        log(f"  integration failed at Ω = {Omega:.4f}: {tr.message}")
        return out
    t = tr.t[:-1]
    strobe = tr.x[::samples, [system.state_index(lab) for lab in labels]]
    out["strobe_period"] = detect_period(strobe, tol=1e-5)
    for lab in labels:
        y = tr[lab][:-1] / h
        sp = amplitude_spectrum(t, y, window="hann", name=f"{lab}/h")
        lines = sp.harmonics(Omega, max_order=6, max_den=3, rel_threshold=1e-3)
        lines = sorted(lines, key=lambda e: -e[2])[:5]
        out["modes"][lab] = {
            "max_abs_over_h": float(np.max(np.abs(y))), "mean_over_h": float(np.mean(y)),
            "lines": [{"label": s, "omega_over_Omega": float(w / Omega), "amplitude_over_h":
                       float(a)} for s, w, a in lines],
            "dominant": lines[0][0] if lines else None}
    log(f"  Ω = {Omega:.4f} rad/s, U = {U:g} m/s, χ = {chi:g}: section period "
        f"{out['strobe_period']}; " + "; ".join(
            f"{lab}: max {d['max_abs_over_h']:.3g} h, lines " + ", ".join(
                f"{e['label']} {e['amplitude_over_h']:.2g}" for e in d["lines"][:3])
            for lab, d in out["modes"].items()) + f" ({wall:.1f} s)")
    return out


def internal_resonance_figure(res: dict, system, h: float, omega11: float, title: str,
                              path: Path, files: list, formats=(), show_periods: int = 12):
    """Rows: the w modes; columns: time history (last ``show_periods`` periods, w/h vs t/T),
    phase plane (w/h vs ẇ/(h ω11)), amplitude spectrum (log, ω/Ω, lines labelled)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.dynamics.plots import spectrum_plot
    from casfsi.dynamics.spectra import amplitude_spectrum
    tr, Om = res["_traj"], res["Omega"]
    labels = list(res["modes"])
    N = system.n_states // 2
    T = 2 * math.pi / Om
    fig, axes = plt.subplots(len(labels), 3, figsize=(13, 2.6 * len(labels)), squeeze=False)
    n_show = show_periods * (tr.t.size - 1) // res["recorded_periods"]
    for row, lab in zip(axes, labels):
        i = system.state_index(lab)
        y, v = tr.x[:, i] / h, tr.x[:, N + i] / (h * omega11)
        tt = (tr.t - tr.t[0]) / T
        row[0].plot(tt[-n_show:], y[-n_show:], lw=1)
        row[0].set_xlabel("t / T")
        row[0].set_ylabel(f"{lab} / h")
        row[1].plot(y, v, lw=0.6)
        row[1].plot(y[::(tr.t.size - 1) // res["recorded_periods"]],
                    v[::(tr.t.size - 1) // res["recorded_periods"]], "o", ms=3, color="C3",
                    label="t = kT")
        row[1].set_xlabel(f"{lab} / h")
        row[1].set_ylabel(f"d{lab}/dt / (h ω11)")
        row[1].legend(fontsize=7, loc="upper right")
        sp = amplitude_spectrum(tr.t[:-1], y[:-1], name=f"{lab}/h")
        spectrum_plot(sp, Omega=Om, ax=row[2], floor=1e-8)
        row[2].set_xlim(0, 6.5)
        row[2].set_title("")
        for ax in row:
            ax.grid(True, alpha=0.3)
    axes[0][0].set_title(title, fontsize=10, loc="left")
    return _save_figure(fig, path, files, formats)


# ====================================================================== (b) slow pulsation
def slow_pulsation_sweep(red, U_values, chi: float, Omega: float, h: float, *,
                         transient: int = 2, samples: int = 200, rtol: float = 1e-9) -> dict:
    """Response vs the mean speed Ū at a slow pulsation U = Ū(1 + χ sin Ωt) (Ω ≪ ω1, the
    reference's "stability study", Ω/ω11 = 0.01), p_s = 0, by time integration of ``red``
    (gradient load as built): Ū swept up, each run started from the last state of the
    previous one (the first from 0.01 h in w1,1), ``transient`` periods discarded, one period
    recorded. Per Ū: max and min of w1,1/h over the period and max |w1,1|/h."""
    from casfsi.dynamics import IntegratorSettings, simulate
    i = red.state_index("w1,1")
    x = np.zeros(red.n_states)
    x[i] = 0.01 * h
    ist = IntegratorSettings(rtol=rtol, atol=1e-12 * h, max_order=5)
    rows = []
    t0 = time.perf_counter()
    for U in U_values:
        p = red.params({"flow.U": float(U), "flow.ratio": chi, "flow.Omega": Omega,
                        "pressure.p_mean": 0.0})
        tr = simulate(red, x, p, periods=1, samples_per_period=samples, transient=transient,
                      settings=ist)
        if not tr.ok:
            rows.append({"U": float(U), "status": tr.status, "message": tr.message})
            break
        y = tr[("w1,1")] / h
        rows.append({"U": float(U), "status": "ok", "max_over_h": float(np.max(y)),
                     "min_over_h": float(np.min(y)), "max_abs_over_h": float(np.max(np.abs(y))),
                     "w11_at_max_U_over_h": float(y[int(round(samples / 4))])})
        x = tr.final
    wall = time.perf_counter() - t0
    log(f"  χ = {chi:g}: max |w1,1|/h over the period at Ū = " + ", ".join(
        f"{r['U']:.3g}: {r.get('max_abs_over_h', float('nan')):.3f}" for r in rows[::2])
        + f" ({wall:.1f} s)")
    return {"chi": chi, "Omega": Omega, "rows": rows, "wall_s": wall}


def slow_pulsation_figure(sweeps: list, buckled, system, U_div: float, h: float, path: Path,
                          files: list, title: str, formats=()) -> Path:
    """max |w1,1|/h over the slow pulsation period vs Ū/U_div per χ (markers: integration),
    with the static pitchfork (χ = 0: trivial and buckled, stable solid)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.plotting import plot_branch
    fig, ax = plt.subplots(figsize=(6.6, 4.6))
    i = system.state_index("w1,1")
    if buckled is not None:
        plot_branch([buckled], y=lambda pt: abs(pt.u[i]) / h, ax=ax, x_scale=1.0 / U_div,
                    names=["χ = 0: static buckled branch"], colors=["k"])
    ax.plot([0.0, 1.0], [0.0, 0.0], "-", color="k", lw=1.5)
    for sw, mk, col in zip(sweeps, ("o", "s", "^"), ("tab:blue", "tab:red", "tab:green")):
        rows = [r for r in sw["rows"] if r["status"] == "ok"]
        ax.plot([r["U"] / U_div for r in rows], [r["max_abs_over_h"] for r in rows], mk + "-",
                ms=4, lw=0.8, color=col,
                label=f"χ = {sw['chi']:g}: max over the period (integration)")
        ax.axvline(1.0 / (1.0 + sw["chi"]), color=col, ls=":", lw=0.8)
    ax.set_xlim(min(r["U"] for r in sweeps[0]["rows"]) / U_div - 0.02,
                max(r["U"] for r in sweeps[0]["rows"]) / U_div + 0.02)
    ax.set_xlabel("Ū / U_div")
    ax.set_ylabel("max |w1,1| / h")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    return _save_figure(fig, path, files, formats)


# ====================================================================== (f) PD-curve chart
def pd_curves(branch, problem, pds, chi: float, chi_top: float, *, ds: float = 0.002,
              ds_max: float = 0.005, max_steps: int = 400) -> dict:
    """The flip (PD) curve of the trivial orbit in (Ω, χ) through the PD points of a
    one-parameter frequency response at χ (:func:`casfsi.continuation.switch` with
    ``param2="flow.ratio"``): from the lower PD down through the tip of the tongue back up to
    the upper PD (``"bottom"``), and from each PD up to χ = ``chi_top`` (``"top_lower"``,
    ``"top_upper"``). Returns the three Branches (None when not run) and ``"tongue"``: the whole
    boundary as one (Ω in rad/s, χ) polyline ordered from the top of the lower boundary through
    the tip to the top of the upper one. ``ds``, ``ds_max``: arclength steps of the curve runs
    (weighted norm of the collocation unknowns); ``max_steps``: step limit of each run."""
    from casfsi.continuation import switch
    ordered = sorted(pds, key=lambda s: s.point.lam)
    lo, hi = ordered[0], ordered[-1]
    sett = dataclasses.replace(branch.settings, ds=ds, ds_max=ds_max, max_steps=max_steps,
                               progress=False, lam_min=-math.inf, lam_max=math.inf)
    out = {"bottom": switch(branch, lo, param2="flow.ratio", to=0.0, problem=problem,
                            settings=sett),
           "top_lower": None, "top_upper": None}
    if chi_top > chi:
        out["top_lower"] = switch(branch, lo, param2="flow.ratio", to=chi_top, problem=problem,
                                  settings=sett)
        out["top_upper"] = switch(branch, hi, param2="flow.ratio", to=chi_top, problem=problem,
                                  settings=sett)
    pieces = []
    if out["top_lower"] is not None:
        pieces.append([(p.params["flow.Omega"], p.params["flow.ratio"])
                       for p in out["top_lower"].points][::-1])
    pieces.append([(p.params["flow.Omega"], p.params["flow.ratio"]) for p in out["bottom"].points])
    if out["top_upper"] is not None:
        pieces.append([(p.params["flow.Omega"], p.params["flow.ratio"])
                       for p in out["top_upper"].points])
    out["tongue"] = np.array([xy for piece in pieces for xy in piece], float)
    return out


def tongue_tip(curve) -> dict:
    """The tip of the tongue (least χ on the PD curve): the vertex of the parabola χ(Ω) through
    the curve point of least χ and its two neighbours. {"Omega" (rad/s), "chi"}."""
    om = np.array([p.params["flow.Omega"] for p in curve.points])
    ch = np.array([p.params["flow.ratio"] for p in curve.points])
    k = int(np.clip(np.argmin(ch), 1, len(ch) - 2))
    c2, c1, c0 = np.polyfit(om[k - 1:k + 2], ch[k - 1:k + 2], 2)
    om_t = -c1 / (2 * c2)
    return {"Omega": float(om_t), "chi": float(c0 + c1 * om_t + c2 * om_t ** 2)}


def pd_curve_at(curves: dict, chi: float, side: str) -> float | None:
    """Ω (rad/s) of the PD curve at the pulsation ratio ``chi`` on the ``side`` ("lower" or
    "upper") boundary: the curve point nearest that level, Newton-corrected at fixed χ on the
    curve's own defining system (minimally augmented PD conditions; tolerance 1e-10), so the
    value is the curve's, not an interpolation. None when the curve does not reach ``chi``."""
    from casfsi.continuation.collocation import newton
    cands = []
    for name in ("bottom", f"top_{side}"):
        br = curves.get(name)
        if br is None or not br.points:
            continue
        ch = np.array([p.params["flow.ratio"] for p in br.points])
        om = np.array([p.params["flow.Omega"] for p in br.points])
        k_tip = int(np.argmin(ch)) if name == "bottom" else None
        for k in range(len(ch) - 1):
            near_end = min(abs(ch[k] - chi), abs(ch[k + 1] - chi)) < 1e-9  # a run's bound
            if (ch[k] - chi) * (ch[k + 1] - chi) > 0 and not near_end:
                continue
            if k_tip is not None and ((side == "lower") != (k < k_tip)):
                continue
            j = k if abs(ch[k] - chi) <= abs(ch[k + 1] - chi) else k + 1
            cands.append((br, j, om[j]))
    if not cands:
        return None
    br, j, _ = cands[0]
    cp = br._problem
    z, ok, _ = newton(cp, br.points[j].u, float(chi))
    return float(z[cp.n_orbit]) if ok else None


def pd_chart_figure(curves: dict, samples, pointwise: list, pd_omegas, chi: float, w1: float,
                    w11: float, path: Path, files: list, title: str, formats=()) -> Path:
    """The stability chart in (Ω/ω11, χ) from the continued PD curves (:func:`casfsi.charts.
    stability_chart`: the tongue filled where the trivial orbit is unstable, decided by the
    Floquet stability of the one-parameter branch ``samples`` (Ω/ω11, χ, stable)), with each
    boundary labelled, the tongue tip marked, and today's pointwise chart (Brent on |μ| = 1 at a
    few χ levels) and the PD points of the frequency response overlaid for comparison."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.charts import stability_chart
    tongue = curves["tongue"]
    rec = {"kind": "PD", "status": "ok", "special_points": [],
           "params": {"Omega/omega11": list(tongue[:, 0] / w11), "flow.ratio": list(tongue[:, 1])}}
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    stability_chart([rec], ax, samples=samples, x="Omega/omega11", y="flow.ratio",
                    fill_color="tab:orange")
    tip = curves["tip"]
    ax.plot([tip["Omega"] / w11], [tip["chi"]], "kv", ms=7,
            label=f"tongue tip: χ = {tip['chi']:.5f}, Ω/ω11 = {tip['Omega'] / w11:.4f}")
    # each boundary labelled at 3/4 of its height, the text on the stable side
    ks = int(np.argmin(tongue[:, 1]))
    level = tip["chi"] + 0.75 * (tongue[:, 1].max() - tip["chi"])
    for side, part, dx, ha in (("lower", tongue[:ks + 1], -8, "right"),
                               ("upper", tongue[ks:], 8, "left")):
        k = int(np.argmin(np.abs(part[:, 1] - level)))
        ax.annotate(f"PD curve,\n{side} boundary", (part[k, 0] / w11, part[k, 1]),
                    textcoords="offset points", xytext=(dx, 0), ha=ha, va="center",
                    fontsize=8, color="tab:red")
    rows = [r for r in pointwise if r["lower"] and r["upper"]]
    if rows:
        c = [r["chi"] for r in rows]
        ax.plot([r["lower"] / w11 for r in rows], c, "o--", color="k", ms=5, mfc="none", lw=0.8,
                label="pointwise chart (Brent on |μ| = 1 per χ)")
        ax.plot([r["upper"] / w11 for r in rows], c, "o--", color="k", ms=5, mfc="none", lw=0.8)
    none = [r["chi"] for r in pointwise if not (r["lower"] and r["upper"])]
    if none:
        ax.plot([2 * w1 / w11] * len(none), none, "x", color="k", ms=7,
                label="pointwise chart: no region found (tested at Ω = 2ω1)")
    if pd_omegas:
        ax.plot([o / w11 for o in pd_omegas], [chi] * len(pd_omegas), "^", color="tab:red",
                mec="k", ms=8, label=f"PD points of the frequency response (χ = {chi:g})")
    ax.axvline(2 * w1 / w11, color="k", ls=":", lw=1, label="Ω = 2ω1(Ū)")
    x0, x1 = tongue[:, 0].min() / w11, tongue[:, 0].max() / w11
    ax.set_xlim(x0 - 0.15 * (x1 - x0), x1 + 0.15 * (x1 - x0))
    ax.set_ylim(tip["chi"] - 0.1 * (tongue[:, 1].max() - tip["chi"]), tongue[:, 1].max())
    ax.set_xlabel("Ω / ω11 (–)")
    ax.set_ylabel("pulsation ratio χ (–)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    return _save_figure(fig, path, files, formats)
