"""Flagship study: steel plate over a water channel, steady and pulsatile flow (case ``plate-pulsatile``).

The infinite plate, periodically simply supported (bay a × b = 1 m × 1 m, h = 2 mm, steel), with
water in a channel of height H = 0.5 m above it (physics.md §1.8, §3.2, §4.2, §4.3, §5.1, §9; after
Tubaldi, Amabili & Alijani, J. Fluids Struct. 2015). In this order:

1. **Natural frequencies in quiescent water** (physics §8, :mod:`casfsi.analysis.modes`), compared with
   the closed forms ω_mn = π²((m/a)² + (n/b)²)√(D/(ρh)) in vacuo and ω_mn/√(1 + ρ_f g_mn/(ρh)),
   g_mn = coth(μ_mn H)/μ_mn, with the added mass (exact for this diagonal model).
2. **Static stability in steady flow** (flow.ratio = 0): the trivial equilibrium continued in
   ``flow.U`` (:class:`~casfsi.continuation.EquilibriumProblem`), divergence located as its first
   branch point (an eigenvalue through 0; a pitchfork, w → −w symmetry), compared with the
   single-mode estimate of the same (Galerkin) potential, and the buckled branch followed by BP
   switching. Figure: max |w|/h over the bay vs U.
3. **Pulsatile flow** U = Ū(1 + χ sin Ωt) at Ū = ``U_ratio``·U_div: frequency response of the
   periodic orbits in Ω around the principal parametric resonance Ω ≈ 2ω₁(Ū) of the lowest mode
   (χ ramped from 0 at the starting Ω, then Ω continued; :func:`casfsi.continuation.periodic.
   frequency_response`); the trivial orbit (exact without the gradient load, see below) loses
   stability at two PD points bounding the resonance region; the period-doubled branch is
   followed from each. A Floquet scan of the trivial orbit at Ω = 2ω₁ over Ū/U_div and χ shows
   where the region exists at the case damping. Figure: max w₁₁/h vs Ω/ω₁₁. The stability chart
   in (Ω/ω11, χ) is drawn from the PD curves continued in (Ω, χ) from those points
   (:func:`pd_curve_chart`) and compared with the pointwise chart (Brent per χ level).
4. **Cross-check by time integration** (:mod:`casfsi.dynamics`) at one Ω inside the instability
   region: the amplitude after the transient equals the continuation amplitude of the stable
   period-2 branch. Figure: time history with the collocation orbit and the stroboscopic points.
5. **Stroboscopic (Poincaré) diagrams** of the full System, Ω swept up and down across the
   region (:func:`casfsi.dynamics.bifurcation_diagram`), against the section values of the
   continued period-2 orbits: the hysteresis above the upper PD (hardening) is reproduced.

**Pressure-gradient load.** By default the study switches off ``pressure.gradient_load`` (the
load W_II of the gradient driving the pulsation, physics §5.1), so that q = 0 is an exact period-1
orbit and the study is one of pure parametric resonance; ``--gradient-load`` keeps it (the
reference formulation, x_ref = 0): it forces w directly, strongly (a response of ≈ 2–3 h at
χ = 0.03 near Ω ≈ 2ω₁), and the response curve then carries many LP/PD/TR points.

**In-plane condensation for the periodic orbits.** The in-plane coordinates (u, v) are stiffer than
w by three to four orders of magnitude (ω ≈ 1e4–1e5 rad/s against ω₁ ≈ 3–15 rad/s). Collocation on
any practical mesh cannot resolve them and their Floquet multipliers come out near the unit circle
(|μ| ≈ 0.97–0.99 instead of ≈ 0), which makes the stability and PD/TR detection of the full system
meaningless. The periodic orbits (step 3 and the continuation side of steps 4, 5) therefore
use the **quasi-static condensation** of u, v: the potential is
quadratic in (u, v) for given w (von Kármán strains), so their equations with the in-plane inertia
and damping neglected, F_I(q_W, q_I) = 0, are linear in q_I and solved exactly,
q_I = −A⁻¹ b(q_W); the reduced :class:`~casfsi.System` carries only w (the library option
``System.from_case(case, inplane="quasi-static")``, :class:`casfsi.model.lagrange.
Condensation`: the energies with u, v at their minimiser, no physics rewritten). The
condensation is exact for equilibria and for the linearization at q = 0 (tested: the in-plane
coordinates of the buckled branch, and the Floquet multipliers at q = 0 against the full model's);
it neglects the in-plane inertia, of relative size (Ω/ω_in-plane)² ≈ 1e-7. The time integrations
(steps 4, 5) run on the **full** case System (CVODES BDF of order ≤ 2, A-stable for the stiff
in-plane modes), so they also check the condensation.

Run: ``python -m studies.plate_pulsatile [--quick] [--model NAME_OR_PATH] --json PATH --out-dir DIR
[--formats svg,pdf] [--resume]``
or ``casfsi study plate_pulsatile --quick``; ``--claim 5 [--quick] --json PATH``: the thesis's claim 5
(:mod:`studies._plate_claim`: the ω11 convention and load reference point of the plate page's
two open points, every reading run) instead of the study. ``quick=True``: the 13-dof basis of physics §3.2 (w11
w21 w31; u21 u41 u61 u81; v12 v14 v16 v18 v22 v34) and coarser settings; full runs the 29-dof case.
Every branch (``Branch.save``, .npz) and figure (.png) goes to ``out_dir`` as soon as it is
computed; each finished section is stored in ``out_dir/stages`` and ``--resume`` reruns an
interrupted run from the first unfinished one (:func:`run`).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import casfsi
from studies import _plate_parts as parts
from studies._plate_closed_forms import QUICK_BASIS, divergence_single_mode, omega_vacuo, omega_water
from studies._common import (StudyStages, add_resume_argument, parse_formats,
                             study_parser, write_summary)
from studies.claims import add_claim_arguments
from casfsi.continuation import (ContinuationSettings, EquilibriumProblem, continue_branch,
                                 switch_branch)

DEFAULT_OUT_DIR = Path("out/studies/plate_pulsatile")
CASE = "plate-pulsatile"

@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    U_max_factor : float, the steady-flow continuation runs to this multiple of the single-mode
        divergence estimate
    U_ratio : float, Ū/U_div of the pulsatile study
    chi : float, pulsation ratio χ (``flow.ratio``)
    zeta : float or None, modal damping ratio (None: the case's ``damping.zeta``)
    omega_from, omega_to : float, Ω range of the frequency response, in units of ω₁(Ū) (the
        lowest gyroscopic natural frequency at the mean flow), continued from omega_from down
    ntst, ncol : int, collocation mesh
    ds_max : float, largest arclength step of the Ω continuation
    max_steps : int, step limit of each periodic continuation
    sim_periods : int, forcing periods integrated before the amplitude is measured (step 4)
    sim_rtol : float, CVODES relative tolerance of step 4
    p_s : float, mean transmural pressure of the imperfect-bifurcation and softening parts, Pa
        (``pressure.p_mean``; the reference's 915 Pa)
    p_s_small : float, a small p_s for the imperfect pitchfork whose remote branch (and its
        fold) lies inside the U range (at 915 Pa it lies far beyond), Pa
    frc_U, frc_chis : mean speeds (m/s) and pulsation ratios of the first-mode frequency
        responses (step 3b, pressure-gradient load on) at p_s = 0, and at frc_U[0] for the
        nonzero p_s in ``frc_large_pressures``;
        frc_chi_weak: a small χ (weakly nonlinear response) run at p_s = 0 and ``p_s`` at
        frc_U[0], for both potentials (0: none; frc_U empty: no step 3b); frc_span: Ω range in units of ω1; frc_max_steps,
        frc_ntst: step limit and collocation mesh of each
    slow_omega_ratio, slow_chis, slow_U_ratios : Ω/ω11, pulsation ratios and Ū/U_div of the
        slow-pulsation sweeps (step 7: the effect of χ on the response vs Ū; empty slow_chis:
        no step 7; empty ir_ratios: no step 6)
    ir_U, ir_ratios, ir_chi : mean speed (m/s), Ω/ω11 values and χ of the internal-resonance
        time histories (step 6, gradient load on, p_s = 0); ir_transient, ir_periods,
        ir_samples: periods discarded, recorded (a multiple of 6), samples per period
    gradient_load : bool, keep the load W_II of the pressure gradient that drives the pulsation
        (docs/physics.md §5.1, x_ref = 0). Off by default: it forces w directly (generalized force
        ≈ 0.2 ρ_f Ū χ Ω a²b, about 340 N on w1,1 at χ = 0.03, Ω ≈ 8 rad/s, against a
        near-divergence stiffness: a response of tens of h), so the period-1 orbit is no
        longer near-trivial and the study is no longer one of parametric resonance. Without
        it q = 0 is an exact period-1 orbit and the PD points bound the instability tongue.
    """
    U_max_factor: float = 1.45
    U_ratio: float = 0.95
    chi: float = 0.03
    zeta: float | None = None
    omega_from: float = 2.4
    omega_to: float = 1.5
    ntst: int = 40
    ncol: int = 4
    ds_max: float = 0.1
    max_steps: int = 400
    sim_periods: int = 300
    sim_rtol: float = 1e-9
    poincare_points: int = 13
    poincare_transient: int = 250
    gradient_load: bool = False
    p_s: float = 915.0
    p_s_small: float = 20.0
    frc_U: tuple = (3.0, 5.0)
    frc_chis: tuple = (0.01, 0.03)
    frc_chi_weak: float = 0.001
    frc_large_pressures: tuple = (0.0, 915.0)
    frc_span: tuple = (0.6, 1.6)
    frc_max_steps: int = 250
    frc_ntst: int = 30
    slow_omega_ratio: float = 0.01
    slow_chis: tuple = (0.01, 0.03)
    slow_U_ratios: tuple = tuple(float(r) for r in np.linspace(0.8, 1.3, 26))
    ir_U: float = 5.0
    ir_ratios: tuple = (1.27, 3.82)
    ir_chi: float = 0.03
    ir_transient: int = 300
    ir_periods: int = 96
    ir_samples: int = 128
    scan_U_ratios: tuple = (0.8, 0.9, 0.95)
    scan_chis: tuple = (0.01, 0.03)
    chart_chis: tuple = (0.02, 0.025, 0.03, 0.04, 0.05, 0.06)

    def __post_init__(self):
        if not 0 < self.U_ratio < 1:
            raise ValueError(f"U_ratio must be in (0, 1), got {self.U_ratio}")
        if not self.chi > 0:
            raise ValueError(f"chi must be > 0, got {self.chi}")
        if not self.omega_from > self.omega_to > 0:
            raise ValueError(f"need omega_from > omega_to > 0, got {self.omega_from}, "
                             f"{self.omega_to}")


QUICK = StudySettings(ntst=30, max_steps=250, sim_periods=200, sim_rtol=1e-8,
                      poincare_points=9, poincare_transient=200, chart_chis=(0.025, 0.03, 0.05),
                      frc_U=(3.0,), frc_chis=(0.01,), frc_large_pressures=(0.0,),
                      frc_max_steps=250,
                      slow_U_ratios=tuple(float(r) for r in np.linspace(0.8, 1.3, 11)))


log = parts.log


# ====================================================================== helpers
def load(model: str | None = None, quick: bool = False, gradient_load: bool = False):
    """The case of the study: the case (or ``model``), the 13-dof basis when quick,
    ``pressure.gradient_load`` as given (no System built)."""
    ov = dict(QUICK_BASIS) if quick else {}
    ov["pressure.gradient_load"] = bool(gradient_load)
    case = casfsi.load_case(model or CASE, ov)
    if case.structure.kind != "plate" or case.fluid.kind != "channel":
        raise ValueError(f"{case.name}: this study needs a plate over a channel flow")
    return case


def build(model: str | None = None, quick: bool = False, gradient_load: bool = False):
    """(case, System) of the study (:func:`load`, then the System)."""
    case = load(model, quick, gradient_load)
    return case, casfsi.System.from_case(case)


def w_rows(system, nx=41, ny=41):
    """Shape matrix of w on a grid of the bay over the coordinates q (n_points, N)."""
    b = system.basis
    xs, ys = np.linspace(0, b.lx, nx), np.linspace(0, b.ly, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return b.shape_matrix("w", X.ravel(), Y.ravel())


def condensed_system(case):
    """The case System with the in-plane coordinates quasi-static (module docstring): the
    library option ``System.from_case(case, inplane="quasi-static")``; ``red.inplane`` gives
    y*(w) and lifts reduced states back to the full one."""
    return casfsi.System.from_case(case, inplane="quasi-static")


def _figure(branches, path: Path, files: list, *, y, names, title, xlabel, ylabel,
            x_scale=None):
    """plot_branch on a new Agg figure with physical axis labels; saved, closed, logged."""
    import matplotlib
    matplotlib.use("Agg")
    from casfsi.plotting import plot_branch
    ax = plot_branch(branches, y=y, x_scale=x_scale, names=names, title=title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    return _save_figure(ax.figure, path, files)


def _live(branch):
    """The live (doubled) PeriodicProblem of a switched periodic branch."""
    from casfsi.continuation import PeriodicProblem
    for live in (getattr(branch, "problem", None), getattr(branch, "_problem", None)):
        if isinstance(live, PeriodicProblem):
            return live
    raise ValueError("switched branch without its live PeriodicProblem")


def _special(sp, branch_name, extra=None) -> dict:
    pt = sp.point
    d = {"kind": sp.kind.value, "index": int(sp.index), "branch": branch_name,
         "status": sp.status, "params": dict(pt.params),
         "amplitude": dict(pt.record.get("amplitude", {}))}
    if pt.stability is not None:
        key = "multipliers" if pt.stability.kind == "multipliers" else "eigenvalues"
        vals = np.asarray(pt.stability.values)
        order = np.argsort(-np.abs(vals) if key == "multipliers" else -vals.real)[:8]
        d[key] = [[float(v.real), float(v.imag)] for v in vals[order]]
    if extra:
        d.update(extra)
    return d


_save_figure = parts._save_figure


def _save(branch, out_dir: Path, name: str, files: list):
    return parts._save(branch, out_dir / f"{name}.npz", files)


# ====================================================================== step 1
def quiescent_frequencies(case, system, n_modes: int = 6) -> dict:
    from casfsi.analysis import modes as md
    res = md.run_modes(system, flow="quiescent")
    rows = []
    for mode in res["modes"]:
        lab = mode["dominant"]
        if not lab.startswith("w"):
            continue
        m, n = (int(v) for v in lab[1:].split(","))
        rows.append({"label": lab, "m": m, "n": n, "omega": mode["omega"], "f_hz": mode["f_hz"],
                     "omega_vacuo_closed": omega_vacuo(case, m, n),
                     "f_hz_vacuo_closed": omega_vacuo(case, m, n) / (2 * math.pi),
                     "omega_water_closed": omega_water(case, m, n),
                     "f_hz_water_closed": omega_water(case, m, n) / (2 * math.pi),
                     "rel_error": mode["omega"] / omega_water(case, m, n) - 1.0})
        if len(rows) == n_modes:
            break
    w11 = rows[0]["omega"]
    for r in rows:
        r["omega_over_w11"] = r["omega"] / w11
    log("step 1: natural frequencies in quiescent water")
    log(f"  {'mode':6s} {'f vacuo':>10s} {'f water':>10s} {'casfsi':>10s} {'rel.err':>9s} "
        f"{'ω/ω11':>7s}   (Hz)")
    for r in rows:
        log(f"  {r['label']:6s} {r['f_hz_vacuo_closed']:10.4f} {r['f_hz_water_closed']:10.4f} "
            f"{r['f_hz']:10.4f} {r['rel_error']:9.1e} {r['omega_over_w11']:7.3f}")
    return {"modes": rows, "omega11": w11, "f11_hz": w11 / (2 * math.pi),
            "all_modes": res["modes"], "static": res["static"]}


# ====================================================================== step 2
def static_stability(case, system, st: StudySettings, out_dir: Path, files: list, *,
                     prefix: str = "static", U_max: float | None = None,
                     figure: bool = True) -> dict:
    """Trivial equilibrium continued in flow.U (steady flow) to U_max (default
    ``U_max_factor`` × the single-mode estimate), divergence = its first BP, the buckled branch
    by BP switching; branches saved as ``<prefix>_trivial``, ``<prefix>_buckled``."""
    h = case.structure.h
    est = divergence_single_mode(case)
    U_max = st.U_max_factor * est["U"] if U_max is None else U_max
    log(f"step 2: steady flow, trivial equilibrium continued in flow.U to {U_max:.3g} m/s "
        f"(single-mode estimate {est['U']:.4f} m/s, w1,1, {case.fluid.potential} potential)")
    p = system.params({"flow.ratio": 0.0, "flow.Omega": 0.0})
    if st.zeta is not None:
        p = system.params({"damping.zeta": st.zeta}, base=p)
    weights = np.full(system.n_states, 1.0 / h ** 2)      # q/h ~ 1 against U in m/s
    prob = EquilibriumProblem(system, "flow.U", p=p, weights=weights)
    sett = ContinuationSettings(ds=0.25, ds_max=0.5, max_steps=200, lam_min=-0.1, lam_max=U_max,
                                detect={"LP", "BP", "HB"})
    trivial = continue_branch(prob, np.zeros(system.n_states), 0.0, sett)
    _save(trivial, out_dir, f"{prefix}_trivial", files)
    bps = trivial.of_kind("BP")
    log(f"  trivial branch: {trivial.status} ({len(trivial)} points); special: "
        + ", ".join(f"{s.kind.value} U={s.point.lam:.6g}" for s in trivial.special))
    out = {"single_mode_estimate": est, "trivial": trivial, "buckled": None, "U_div": None}
    if not bps:
        out["message"] = "no branch point (divergence) found on the trivial branch"
        return out
    bp = bps[0]
    U_div = float(bp.point.lam)
    out["U_div"] = U_div
    ev = np.asarray(bp.point.stability.values) if bp.point.stability is not None else np.array([])
    if ev.size:
        e0 = ev[np.argmin(np.abs(ev))]
        out["eigenvalue_at_bp"] = [float(e0.real), float(e0.imag)]
    out["secondary_bps"] = [float(b.point.lam) for b in bps[1:]]
    log(f"  divergence U_div = {U_div:.6f} m/s (single-mode {est['U']:.4f}, "
        f"ratio {U_div / est['U']:.4f}); lowest eigenvalue through 0")
    sw = dataclasses.replace(sett, ds=0.02, ds_max=0.25, max_steps=300)
    buckled = switch_branch(trivial, bp, sw)
    _save(buckled, out_dir, f"{prefix}_buckled", files)
    out["buckled"] = buckled
    log(f"  buckled branch: {buckled.status} ({len(buckled)} points), "
        + ", ".join(f"{s.kind.value} U={s.point.lam:.6g}" for s in buckled.special))
    rows = w_rows(system)
    N = system.n_states // 2
    for name, br in ((f"{prefix}_trivial", trivial), (f"{prefix}_buckled", buckled)):
        for pt in br.points:
            pt.record["derived"] = {"max|w|/h": float(np.max(np.abs(rows @ pt.u[:N])) / h)}
        br.save(out_dir / f"{name}.npz")          # again, with the derived amplitudes
    last = buckled.points[-1]
    half = "w1,1 > 0" if last.u[system.state_index("w1,1")] > 0 else "w1,1 < 0"
    out["buckled_end"] = {"U": float(last.lam), "max_w_over_h": last.record["derived"]["max|w|/h"],
                          "stable": bool(last.stability.stable) if last.stability else None}
    if not figure:
        return out
    _figure([trivial, buckled], out_dir / "static_divergence.png", files,
            y="derived:max|w|/h", names=["trivial", f"buckled ({half} half; the other mirrors it)"],
            title=f"{case.name}: steady flow, divergence at U = {U_div:.4f} m/s",
            xlabel="mean flow speed U (m/s)", ylabel="max |w| / h over the bay")
    return out


def divergence_other_potential(case, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Static stability of the same basis with the other ``fluid.potential`` (physics.md §4.2: the
    options give different speeds, galerkin higher): trivial branch to the same U_max, its first
    BP, the buckled branch (``<other>_static_*`` files). Live objects under ``_stat``,
    ``_system``, ``_case``."""
    other = "exact" if case.fluid.potential == "galerkin" else "galerkin"
    c2 = case.with_overrides({"fluid.potential": other})
    s2 = casfsi.System.from_case(c2)
    est = divergence_single_mode(c2)
    log(f"  the same with the {other} potential:")
    stat = static_stability(c2, s2, st, out_dir, files, prefix=f"{other}_static",
                            U_max=st.U_max_factor * max(est["U_galerkin"], est["U_exact"]),
                            figure=False)
    out = {"potential": other, "U_div": stat["U_div"], "single_mode": est["U"],
           "status": stat["trivial"].status, "buckled_end": stat.get("buckled_end"),
           "_stat": stat, "_system": s2, "_case": c2}
    log(f"  with the {other} potential: U_div = {out['U_div']:.6f} m/s (single-mode "
        f"{est['U']:.4f} m/s)" if out["U_div"] else f"  with the {other} potential: no BP")
    return out


def imperfect_step(case, system, stat: dict, st: StudySettings, out_dir: Path,
                   files: list) -> dict:
    """Step 2b: the imperfect bifurcation at p_s = ``st.p_s`` for both potentials, next to the
    p_s = 0 pitchfork (figure ``static_imperfect.png``, galerkin | exact side by side)."""
    h = case.structure.h
    other = stat["other_potential"]
    U_max = float(stat["trivial"].points[-1].lam)
    log(f"step 2b: imperfect bifurcation, mean pressure p_s = {st.p_s:g} Pa")
    out, panels = {}, []
    if other.get("_system") is None:        # a stored stage: the System is rebuilt
        other["_system"] = casfsi.System.from_case(
            case.with_overrides({"fluid.potential": other["potential"]}))
    for pot, sys_, st_ in ((case.fluid.potential, system, stat),
                           (other["potential"], other["_system"], other["_stat"])):
        log(f"  {pot} potential:")
        prefix = "static" if pot == case.fluid.potential else f"{pot}_static"
        out[pot] = {}
        for p_s in (st.p_s_small, st.p_s):
            res = parts.imperfect_bifurcation(sys_, st_, p_s, U_max, h, out_dir, files,
                                              prefix=f"{prefix}_p{p_s:g}")
            out[pot][f"p_s={p_s:g}"] = res
        panels.append({"title": f"{pot} potential: divergence at U = "
                                f"{st_['U_div']:.4f} m/s" if st_["U_div"] else pot,
                       "system": sys_, "trivial": st_["trivial"], "buckled": st_["buckled"],
                       "U_div": st_["U_div"],
                       "pressure": [(r["p_s"], r["_primary"], r["_remote"])
                                    for r in out[pot].values()]})
    U_ref = stat["U_div"] or divergence_single_mode(case)["U"]
    parts.static_panels_figure(panels, U_ref, h, out_dir / "static_imperfect.png", files)
    return out


# ====================================================================== step 3b
def first_mode_step(case, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Step 3b: frequency responses near the first mode, Ω ≈ ω1(U), directly forced by the
    pressure-gradient load W_II (the reference formulation), about the static state at p_s:
    for U in frc_U, χ in frc_chis at p_s in frc_large_pressures, and the weakly nonlinear
    χ = frc_chi_weak at p_s = 0 and ``p_s``, for both potentials; each with the single-mode
    backbone coefficient κ (hardening > 0, softening < 0). Figure
    ``first_mode_frequency_response.png``."""
    h = case.structure.h
    if not st.frc_U:
        return {"runs": [], "backbone": {}}
    U0 = st.frc_U[0]
    log(f"step 3b: frequency responses near the first mode (pressure-gradient load on), "
        f"U = {st.frc_U} m/s, χ = {st.frc_chis} and {st.frc_chi_weak}")
    potentials = (case.fluid.potential, "exact" if case.fluid.potential == "galerkin"
                  else "galerkin")
    out, panels = {"runs": [], "backbone": {}}, {}
    for pot in potentials:
        c = case.with_overrides({"fluid.potential": pot, "pressure.gradient_load": True})
        full, red = casfsi.System.from_case(c), condensed_system(c)
        jobs = [(U0, st.frc_chi_weak, 0.0), (U0, st.frc_chi_weak, st.p_s)] \
            if st.frc_chi_weak > 0 else []
        if pot == potentials[0]:
            jobs += [(U, chi, 0.0) for U in st.frc_U for chi in st.frc_chis]
            jobs += [(U0, chi, p_s) for p_s in st.frc_large_pressures if p_s != 0.0
                     for chi in st.frc_chis]
        for U, chi, p_s in jobs:
            key = f"{pot}, p_s = {p_s:g} Pa" + (", weak" if chi == st.frc_chi_weak else "")
            res = parts.first_mode_frc(full, red, U, chi, p_s, h, omega_span=st.frc_span,
                                       ntst=st.frc_ntst, max_steps=st.frc_max_steps)
            res["potential"] = pot
            if res.get("_branch") is not None:
                name = f"frc_{pot}_U{U:g}_chi{chi:g}_p{p_s:g}"
                parts._save(res["_branch"], out_dir / f"{name}.npz", files)
            out["runs"].append(res)
            bkey = f"{pot}, U = {U:g}, p_s = {p_s:g}"
            if bkey not in out["backbone"]:
                base = {"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0,
                        "pressure.p_mean": p_s}
                xr = parts.pressure_state(red, p_s, U, h)
                bb = parts.backbone_coefficient(red, xr, red.params(base))
                bb["kappa_h2"] = bb["kappa"] * h * h
                out["backbone"][bkey] = bb
                log(f"  backbone {bkey}: κh² = {bb['kappa_h2']:+.4f} "
                    f"({'hardening' if bb['kappa'] > 0 else 'softening'})")
            pn = panels.setdefault(key, {"title": key, "curves": [], "backbones": {}})
            pn["curves"].append(res)
            pn["backbones"][U] = out["backbone"][bkey]["kappa_h2"]
    if panels:
        parts.frc_figure(list(panels.values()), h,
                         out_dir / "first_mode_frequency_response.png", files)
    return out


# ====================================================================== step 6
def internal_resonance_step(case, omega11: float, st: StudySettings, out_dir: Path,
                            files: list) -> dict:
    """Step 6: time histories, phase planes and spectra of the w modes at U = ir_U,
    Ω/ω11 in ir_ratios (pressure-gradient load on, p_s = 0), for both potentials. Integrated
    (CVODES) on the u, v-condensed System: the in-plane inertia it drops is of relative size
    (Ω/ω_in-plane)² < 1e-5 (checked against the full System in the study page); figures
    ``internal_resonance_<potential>_<ratio>.png``."""
    h = case.structure.h
    log(f"step 6: internal resonances at U = {st.ir_U:g} m/s, χ = {st.ir_chi:g}, Ω/ω11 = "
        f"{st.ir_ratios} (condensed System, gradient load on)")
    out = {}
    potentials = (case.fluid.potential, "exact" if case.fluid.potential == "galerkin"
                  else "galerkin")
    for pot in potentials:
        c = case.with_overrides({"fluid.potential": pot, "pressure.gradient_load": True})
        red = condensed_system(c)
        for r in st.ir_ratios:
            res = parts.internal_resonance(red, st.ir_U, r * omega11, st.ir_chi, h,
                                           transient=st.ir_transient, periods=st.ir_periods,
                                           samples=st.ir_samples)
            res["Omega_over_omega11"] = r
            res["potential"] = pot
            name = f"internal_resonance_{pot}_{r:g}"
            if res["status"] == "ok":
                res["_traj"].save(out_dir / f"{name}.npz")
                files.append(str(out_dir / f"{name}.npz"))
                parts.internal_resonance_figure(
                    res, red, h, omega11, f"{pot} potential: U = {st.ir_U:g} m/s, χ = "
                    f"{st.ir_chi:g}, Ω/ω11 = {r:g}", out_dir / f"{name}.png", files)
            out[f"{pot}, {r:g}"] = res
    return out


# ====================================================================== step 7
def slow_pulsation_step(case, omega11: float, statics: dict, st: StudySettings, out_dir: Path,
                        files: list) -> dict:
    """Step 7: the effect of the pulsation amplitude on the response vs Ū: Ω = slow_omega_ratio
    ω11 (quasi-static pulsation), χ in slow_chis, Ū/U_div in slow_U_ratios swept up, p_s = 0,
    gradient load on (the reference formulation), u, v condensed; against the static
    pitchfork (χ = 0), for both potentials (``statics``: {potential: static_stability result})
    side by side in ``slow_pulsation_response.png``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h = case.structure.h
    if not st.slow_chis:
        return {}
    Om = st.slow_omega_ratio * omega11
    log(f"step 7: response vs Ū at a slow pulsation Ω = {st.slow_omega_ratio:g} ω11, χ = "
        f"{st.slow_chis} (gradient load on, u, v condensed)")
    out = {}
    for pot, stat in statics.items():
        if not stat.get("U_div"):
            continue
        c = case.with_overrides({"fluid.potential": pot, "pressure.gradient_load": True})
        red = condensed_system(c)
        Us = [r * stat["U_div"] for r in st.slow_U_ratios]
        log(f"  {pot} potential (U_div = {stat['U_div']:.4f} m/s):")
        out[pot] = {"U_div": stat["U_div"],
                    "sweeps": [parts.slow_pulsation_sweep(red, Us, chi, Om, h)
                               for chi in st.slow_chis]}
        parts.slow_pulsation_figure(
            out[pot]["sweeps"], stat["buckled"], red, stat["U_div"], h,
            out_dir / f"slow_pulsation_response_{pot}.png", files,
            f"{pot} potential: Ω = {st.slow_omega_ratio:g} ω11, U_div = "
            f"{stat['U_div']:.4f} m/s (dotted: Ū = U_div/(1 + χ))")
    plt.close("all")
    return out


# ====================================================================== step 3
def resonance_scan(system, red, U_div, base, st: StudySettings) -> list:
    """Largest Floquet multiplier of the trivial orbit q = 0 at Ω = 2ω₁(Ū) (the centre of the
    principal parametric resonance) for Ū/U_div in ``scan_U_ratios`` and χ in ``scan_chis``:
    > 1 where the resonance region exists at the study's damping (collocation on the
    condensed system, no continuation)."""
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.periodic import orbit_from_rest
    from casfsi.analysis import modes as md
    N = system.n_states // 2
    rows = []
    prob = None
    for r in st.scan_U_ratios:
        U = r * U_div
        w1 = float(md.natural_modes(system, np.zeros(N), system.params(dict(base, **{
            "flow.U": U})), flow="mean").omega[0])
        for chi in st.scan_chis:
            p = red.params(dict(base, **{"flow.U": U, "flow.ratio": chi,
                                         "flow.Omega": 2 * w1}))
            if prob is None:
                prob = PeriodicProblem(red, "flow.Omega", st.ntst, st.ncol, params=p)
            else:
                prob = prob.with_mesh(params=p)
            mu, _ = prob.multipliers(orbit_from_rest(prob), 2 * w1)
            rows.append({"U_ratio": r, "chi": chi, "omega1": w1,
                         "max_abs_multiplier": float(np.max(np.abs(mu)))})
    log("  trivial orbit at Ω = 2ω1(Ū), largest |Floquet multiplier| (> 1: parametric "
        "resonance region exists):")
    for row in rows:
        log(f"    Ū/U_div = {row['U_ratio']:<5g} χ = {row['chi']:<5g} ω1 = "
            f"{row['omega1']:.4f} rad/s: |μ|max = {row['max_abs_multiplier']:.4f}")
    return rows


def stability_chart(red, p_base, w1, chis, ntst, ncol, tol=1e-10) -> list:
    """Boundaries of the principal parametric resonance region of the trivial orbit in the
    (Ω, χ) plane at fixed Ū: for each χ, the Ω below and above 2ω₁ where the largest
    |Floquet multiplier| of q = 0 equals 1 (Brent on Ω, collocation multipliers, no
    continuation). An independent location of the PD points of step 3."""
    import scipy.optimize
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.periodic import orbit_from_rest
    prob0 = PeriodicProblem(red, "flow.Omega", ntst, ncol, params=p_base)
    u0 = orbit_from_rest(prob0)
    ich = red.param_index("flow.ratio")

    def excess(Om, chi):
        p = p_base.copy()
        p[ich] = chi
        prob = prob0.with_mesh(params=p)
        mu, _ = prob.multipliers(u0, Om)
        return float(np.max(np.abs(mu))) - 1.0

    rows = []
    for chi in chis:
        row = {"chi": float(chi), "lower": None, "upper": None}
        centre = 2.0 * w1
        if excess(centre, chi) > 0:
            lo, hi = 1.2 * w1, 2.8 * w1
            if excess(lo, chi) < 0:
                row["lower"] = scipy.optimize.brentq(excess, lo, centre, args=(chi,), xtol=tol)
            if excess(hi, chi) < 0:
                row["upper"] = scipy.optimize.brentq(excess, centre, hi, args=(chi,), xtol=tol)
        rows.append(row)
        log(f"    χ = {chi:<6g} resonance region Ω/ω1 ∈ "
            + (f"[{row['lower'] / w1:.5f}, {row['upper'] / w1:.5f}]"
               if row["lower"] and row["upper"] else "(none)"))
    return rows


def _chart_figure(chart, pd_omegas, chi, w1, w11, path, files, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in chart if r["lower"] and r["upper"]]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    if rows:
        c = [r["chi"] for r in rows]
        ax.fill_betweenx(c, [r["lower"] / w11 for r in rows], [r["upper"] / w11 for r in rows],
                         color="tab:orange", alpha=0.3, label="trivial orbit unstable (|μ| > 1)")
        ax.plot([r["lower"] / w11 for r in rows], c, "o-", color="tab:orange", ms=4)
        ax.plot([r["upper"] / w11 for r in rows], c, "o-", color="tab:orange", ms=4)
    none = [r["chi"] for r in chart if not (r["lower"] and r["upper"])]
    if none:
        ax.plot([2 * w1 / w11] * len(none), none, "x", color="k",
                label="no instability at Ω = 2ω1")
    if pd_omegas:
        ax.plot([o / w11 for o in pd_omegas], [chi] * len(pd_omegas), "^", color="tab:red",
                mec="k", ms=8, label="PD points of the frequency response")
    ax.axvline(2 * w1 / w11, color="k", ls=":", lw=1, label="Ω = 2ω1(Ū)")
    ax.set_xlabel("Ω / ω11")
    ax.set_ylabel("pulsation ratio χ")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _save_figure(fig, path, files)


def pd_curve_chart(fr, pds, pointwise: list, w1: float, w11: float, st: StudySettings,
                   out_dir: Path, files: list) -> dict:
    """The stability chart from the continued PD curves of the trivial orbit in (Ω, χ)
    (:func:`studies._plate_parts.pd_curves`: from the PD points of the frequency response at
    χ = ``st.chi`` through the tongue tip and up to the largest χ of ``st.chart_chis``),
    compared with the pointwise chart (:func:`stability_chart`, Brent per χ level): the curve's
    Ω at each level (Newton-corrected on the curve system) minus the pointwise boundary, in
    units of ω11. Figure ``pulsatile_stability_chart.png``; curves saved as
    ``pulsatile_pd_curve_{bottom,top_lower,top_upper}.npz``."""
    t0, c0 = time.perf_counter(), time.process_time()
    chi_top = max(max(st.chart_chis), st.chi)
    log(f"  PD curves in (Ω, flow.ratio) from the {len(pds)} PD points at χ = {st.chi:g}, "
        f"through the tongue tip and up to χ = {chi_top:g}:")
    curves = parts.pd_curves(fr.branch, fr.problem, pds, st.chi, chi_top)
    out = {"curves": {}, "comparison": []}
    for name in ("bottom", "top_lower", "top_upper"):
        br = curves[name]
        if br is None:
            continue
        _save(br, out_dir, f"pulsatile_pd_curve_{name}", files)
        out["curves"][name] = {"status": br.status, "message": br.message, "n_points": len(br),
                               "special": [s.kind.value for s in br.special]}
        log(f"    {name}: {br.status} ({len(br)} points)")
    curves["tip"] = tip = parts.tongue_tip(curves["bottom"])
    out["tip"] = {"Omega": tip["Omega"], "Omega_over_omega11": tip["Omega"] / w11,
                  "Omega_over_omega1": tip["Omega"] / w1, "chi": tip["chi"]}
    worst, missed = 0.0, []
    for row in pointwise:
        for side in ("lower", "upper"):
            om = parts.pd_curve_at(curves, row["chi"], side)
            ref = row[side]
            d = None if om is None or ref is None else (om - ref) / w11
            out["comparison"].append({"chi": row["chi"], "side": side,
                                      "pointwise_over_omega11": None if ref is None else ref / w11,
                                      "curve_over_omega11": None if om is None else om / w11,
                                      "difference_over_omega11": d})
            if d is not None:
                worst = max(worst, abs(d))
            elif om is not None and row["chi"] not in missed:
                missed.append(row["chi"])
    out["max_difference_over_omega11"] = worst
    # levels where the curve has a tongue and the pointwise chart none: the pointwise search
    # tests only Ω = 2ω1, outside the tongue just above its tip (at Ω/ω1 < 2)
    out["pointwise_missed_chi"] = missed
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    log(f"    tongue tip χ = {tip['chi']:.6f} at Ω/ω11 = {tip['Omega'] / w11:.5f}; PD curve vs "
        f"pointwise chart at χ = {[r['chi'] for r in pointwise]}: max |ΔΩ|/ω11 = {worst:.2e} "
        f"({out['wall_s']:.1f} s wall, {out['cpu_s']:.1f} s CPU)")
    samples = [(p.lam / w11, st.chi, bool(p.stability.stable)) for p in fr.branch.points
               if p.stability is not None]
    parts.pd_chart_figure(curves, samples, pointwise, [s.point.lam for s in pds], st.chi, w1,
                          w11, out_dir / "pulsatile_stability_chart.png", files,
                          f"Ū = {st.U_ratio:g} U_div: PD tongue of the trivial orbit "
                          f"(filled: unstable)")
    return out


def pulsatile(case, system, U_div, w11, st: StudySettings, out_dir: Path, files: list) -> dict:
    from casfsi.continuation.periodic import frequency_response, switch_period_doubling
    from casfsi.analysis import modes as md
    h = case.structure.h
    U = st.U_ratio * U_div
    base = {"flow.U": U, "flow.ratio": st.chi}
    if st.zeta is not None:
        base["damping.zeta"] = st.zeta
    N = system.n_states // 2
    mm = md.natural_modes(system, np.zeros(N), system.params(base), flow="mean")
    w1 = float(mm.omega[0])
    log(f"step 3: pulsatile flow Ū = {st.U_ratio:g} U_div = {U:.4f} m/s, χ = {st.chi:g}; "
        f"ω1(Ū) = {w1:.4f} rad/s (gyroscopic) = {w1 / w11:.4f} ω11; principal parametric "
        f"resonance near Ω = 2ω1 = {2 * w1:.4f} rad/s")
    t0 = time.perf_counter()
    red = condensed_system(case)
    log(f"  in-plane coordinates condensed: {red.n_states} states ({time.perf_counter() - t0:.1f} s)")
    tongue = resonance_scan(system, red, U_div, base, st)
    chart = []
    if st.chart_chis:
        log("  stability chart of the trivial orbit at Ū (Floquet |μ| = 1, Brent in Ω):")
        chart = stability_chart(red, red.params(dict(base, **{"flow.Omega": 2 * w1})), w1,
                                st.chart_chis, st.ntst, st.ncol)
    om_from, om_to = st.omega_from * w1, st.omega_to * w1
    sett = ContinuationSettings(ds=0.02, ds_max=st.ds_max, max_steps=st.max_steps,
                                detect={"LP", "BP", "PD", "TR"}, progress=True,
                                progress_every=20)
    p = red.params(dict(base, **{"flow.Omega": om_from}))
    fr = frequency_response(red, om_from, om_to, amplitude_param="flow.ratio", amplitude=st.chi,
                            ntst=st.ntst, ncol=st.ncol, settings=sett, params=p)
    out = {"U_mean": U, "U_ratio": st.U_ratio, "chi": st.chi, "omega1_mean_flow": w1,
           "omega_range": [om_from, om_to], "reduced_states": red.n_states,
           "ramp": fr.ramp, "period1": fr.branch, "period2": None, "build_s": fr.build_s,
           "problem1": fr.problem, "resonance_scan": tongue, "stability_chart": chart}
    if fr.ramp is not None:
        _save(fr.ramp, out_dir, "pulsatile_ramp_chi", files)
    if fr.branch is None:
        out["message"] = f"ramp of flow.ratio failed: {fr.ramp.status}: {fr.ramp.message}"
        log("  " + out["message"])
        return out
    br1 = fr.branch
    _save(br1, out_dir, "pulsatile_period1", files)
    log(f"  period-1 branch: {br1.status} ({len(br1)} points); special: "
        + ", ".join(f"{s.kind.value} Ω/ω11={s.point.lam / w11:.5f}" for s in br1.special))
    pds = br1.of_kind("PD")
    out["pd_omegas"] = [float(s.point.lam) for s in pds]
    out["period2"] = []
    if not pds:
        out["message"] = "no period doubling on the period-1 branch in the Ω range"
        log("  " + out["message"])
    # the period-doubled branches from every PD (hardening: both bend to higher Ω; the one
    # from the lower PD is the stable one, the one from the upper PD unstable)
    s2 = dataclasses.replace(sett, ds=0.01, lam_min=om_to, lam_max=om_from)
    for k, pd in enumerate(pds):
        br2 = switch_period_doubling(br1, pd, s2, amplitude=0.05 * h, problem=fr.problem)
        name = f"pulsatile_period2_pd{k + 1}"
        if not br2.points:
            log(f"  period-2 branch from PD at Ω/ω11 = {pd.point.lam / w11:.5f}: failed "
                f"({br2.status}: {br2.message})")
            continue
        _save(br2, out_dir, name, files)
        out["period2"].append((name, br2, _live(br2), float(pd.point.lam)))
        n_st = int(np.sum(br2.stable))
        log(f"  period-2 branch from PD at Ω/ω11 = {pd.point.lam / w11:.5f}: {br2.status} "
            f"({len(br2)} points, {n_st} stable); special: "
            + ", ".join(f"{s.kind.value} Ω/ω11={s.point.lam / w11:.5f}" for s in br2.special))
    brs = [br1] + [b for _, b, _, _ in out["period2"]]
    names = ["pulsatile_period1"] + [nm for nm, _, _, _ in out["period2"]]
    for name, br in zip(names, brs):
        for pt in br.points:
            pt.record["derived"] = {"w1,1/h": pt.record["amplitude"]["w1,1"] / h,
                                    "Omega/omega11": pt.lam / w11}
        br.save(out_dir / f"{name}.npz")          # again, with the derived amplitudes
    _figure(brs, out_dir / "pulsatile_frequency_response.png", files, y="derived:w1,1/h",
            x_scale=1.0 / w11,
            names=["period 1"] + [f"period 2 (from PD {k + 1})" for k in range(len(brs) - 1)],
            title=f"Ū = {st.U_ratio:g} U_div, χ = {st.chi:g}, ζ = "
                  f"{red.params(base)[red.param_index('damping.zeta')]:g}",
            xlabel="Ω / ω11", ylabel="max over the period of |w1,1| / h")
    if chart and len(pds) >= 2:
        out["pd_curve_chart"] = pd_curve_chart(fr, pds, chart, w1, w11, st, out_dir, files)
    elif chart:
        _chart_figure(chart, out["pd_omegas"], st.chi, w1, w11,
                      out_dir / "pulsatile_stability_chart.png", files,
                      f"Ū = {st.U_ratio:g} U_div: resonance region of the trivial orbit")
    out["period2_summary"] = [
        {"name": name, "from_pd_omega": om, "status": b.status, "n_points": len(b),
         "n_stable": int(np.sum(b.stable)),
         "end": {"Omega_over_omega11": b.points[-1].lam / w11,
                 "w11_over_h": b.points[-1].record["derived"]["w1,1/h"]}}
        for name, b, _, om in out["period2"]]
    out["red"] = red
    return out


# ====================================================================== step 4
def cross_check(case, system, pul: dict, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Integrate the full System at Ω between the two PD points; compare the amplitude of w1,1
    after the transient with the stable period-2 orbit of the continuation at the same Ω."""
    from casfsi.continuation.collocation import newton
    from casfsi.dynamics import IntegratorSettings, simulate
    pds = sorted(pul.get("pd_omegas", []))
    if len(pds) < 2 or not pul.get("period2"):
        return {"status": "skipped", "message": "no instability interval (two PD points) with a "
                                                "period-2 branch to compare with"}
    h = case.structure.h
    lo, hi = pds[0], pds[-1]
    target = 0.5 * (lo + hi)
    cands = [(pt, prob) for _, br, prob, _ in pul["period2"] for pt in br.points
             if pt.stability is not None and pt.stability.stable and lo < pt.lam < hi]
    if not cands:
        return {"status": "skipped", "message": "no stable period-2 orbit between the PD points"}
    cand, prob2 = min(cands, key=lambda c: abs(c[0].lam - target))
    Om = float(cand.lam)
    u, ok, _ = newton(prob2, cand.u, Om)
    if not ok:
        u = cand.u
    stab = prob2.stability(u, Om)
    amp_cont = prob2.record(u, Om)["amplitude"]["w1,1"]
    red = pul["red"]
    log(f"step 4: time integration of the full {system.n_states}-state System at Ω = {Om:.5f} "
        f"rad/s (Ω/ω1 = {Om / pul['omega1_mean_flow']:.4f}); continuation (period 2, "
        f"{'stable' if stab.stable else 'UNSTABLE'}): max w1,1/h = {amp_cont / h:.6f}")
    # start: the period-1 orbit's state at t = 0 (unstable there) plus a small w1,1 perturbation
    pr = red.params({"flow.Omega": Om}, base=pul["problem1"].base_params)
    p_full = system.params(dict(zip(red.param_names, pr)))
    x0 = np.zeros(system.n_states)
    x0[system.state_index("w1,1")] = 0.05 * h
    ist = IntegratorSettings(rtol=st.sim_rtol, atol=1e-12)
    t0 = time.perf_counter()
    tr = simulate(system, x0, p_full, periods=4, samples_per_period=128,
                  transient=st.sim_periods, settings=ist)
    wall = time.perf_counter() - t0
    i = system.state_index("w1,1")
    amp_sim = float(np.max(np.abs(tr.x[:, i])))
    # the simulated response must repeat after 2 periods (period-2 orbit reached)
    half = tr.x.shape[0] // 2
    rep = float(np.max(np.abs(tr.x[half:, i] - tr.x[:tr.x.shape[0] - half, i]))) / h
    out = {"status": tr.status, "Omega": Om, "Omega_over_omega11": Om / pul["omega11"],
           "amplitude_w11_over_h_continuation": amp_cont / h,
           "amplitude_w11_over_h_integration": amp_sim / h,
           "relative_difference": amp_sim / amp_cont - 1.0,
           "period2_repeat_error_over_h": rep, "transient_periods": st.sim_periods,
           "continuation_stable": bool(stab.stable), "integration_wall_s": wall,
           "integration_steps": tr.stats.get("steps")}
    log(f"  integration: max w1,1/h = {amp_sim / h:.6f} after {st.sim_periods} periods "
        f"(relative difference {out['relative_difference']:.2e}; period-2 repeat error "
        f"{rep:.1e} h; {wall:.1f} s)")
    # stroboscopic section (t = kT): a period-2 orbit alternates between two points
    strobe = tr.x[::128, i] / h
    out["stroboscopic_w11_over_h"] = [float(v) for v in strobe]
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        T = 2 * math.pi / Om
        tau, X = prob2.fine_orbit(u, per_interval=8)
        ic = prob2.system.state_index("w1,1")
        fig, ax = plt.subplots(figsize=(6.4, 3.8))
        ax.plot((tr.t - tr.t[0]) / T, tr.x[:, i] / h, "-", lw=1.4,
                label=f"CVODES, full {system.n_states}-state System (after "
                      f"{st.sim_periods} periods)")
        for k in range(2):
            ax.plot(2 * np.append(tau, 1.0) + 2 * k, np.append(X[:, ic], X[0, ic]) / h, "--",
                    color="tab:orange", lw=1.2,
                    label="collocation, period-2 orbit (u, v condensed)" if k == 0 else None)
        ax.plot(np.arange(len(strobe)), strobe, "o", color="k", ms=5,
                label="stroboscopic section t = kT")
        ax.set_xlabel("(t − t0) / T,  T = 2π/Ω")
        ax.set_ylabel("w1,1 / h")
        ax.set_title(f"Ω/ω11 = {Om / pul['omega11']:.4f}: amplitude difference "
                     f"{out['relative_difference']:.1e}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        _save_figure(fig, out_dir / "crosscheck_time_history.png", files)
    except Exception as err:  # noqa: BLE001  (a figure failure is reported, not fatal)
        out["figure_error"] = str(err)
    try:
        tr.save(out_dir / "crosscheck_trajectory.npz")
        files.append(str(out_dir / "crosscheck_trajectory.npz"))
    except Exception as err:  # noqa: BLE001  (saving is a convenience; reported)
        out["save_error"] = str(err)
    return out


# ====================================================================== step 5
def _section_values(prob, u, ic):
    """w1,1 of a period-2 orbit at t = 0 and t = T (τ = 0 and 0.5 of its doubled period)."""
    X = prob.evaluate_orbit(u, [0.0, 0.5])
    return float(X[0, ic]), float(X[1, ic])


def poincare_sweeps(case, system, pul: dict, st: StudySettings, out_dir: Path,
                    files: list) -> dict:
    """Brute-force stroboscopic diagrams of the full System (casfsi.dynamics), Ω swept up and
    down across the resonance region, against the stroboscopic values of the continued
    period-2 orbits (u, v condensed), Newton-corrected to each swept Ω where they are stable."""
    from casfsi.continuation.collocation import newton
    from casfsi.dynamics import DiagramSettings, IntegratorSettings, bifurcation_diagram
    h = case.structure.h
    w1, w11 = pul["omega1_mean_flow"], pul["omega11"]
    values = np.linspace(st.omega_to * w1 + 0.1 * w1, st.omega_from * w1 - 0.1 * w1,
                         st.poincare_points)
    pr = pul["problem1"].base_params
    red = pul["red"]
    p_full = system.params(dict(zip(red.param_names, pr)))
    i = system.state_index("w1,1")
    x0 = np.zeros(system.n_states)
    x0[i] = 0.05 * h
    ds = DiagramSettings(transient=st.poincare_transient, record=8, perturbation=1e-6)
    ist = IntegratorSettings(rtol=st.sim_rtol, atol=1e-12)
    log(f"step 5: stroboscopic diagrams of the full System, Ω/ω11 from {values[0] / w11:.4f} "
        f"to {values[-1] / w11:.4f} ({len(values)} values, up and down)")
    t0 = time.perf_counter()
    diags = {"up": bifurcation_diagram(system, "flow.Omega", values, x0, p_full, ds, ist,
                                       progress=False)}
    diags["down"] = bifurcation_diagram(system, "flow.Omega", values[::-1], x0, p_full, ds, ist,
                                        progress=False)
    out = {"wall_s": None, "sweeps": {}}
    # continuation: stable period-2 orbits at each swept Ω (Newton from the nearest point)
    cont = {}
    for _, br, prob, _ in pul["period2"]:
        ic = prob.system.state_index("w1,1")
        for v in values:
            pts = [pt for pt in br.points if pt.stability is not None and pt.stability.stable]
            if not pts or not (min(pt.lam for pt in pts) <= v <= max(pt.lam for pt in pts)):
                continue
            near = min(pts, key=lambda pt: abs(pt.lam - v))
            u, ok, _ = newton(prob, near.u, float(v))
            if ok and prob.stability(u, float(v)).stable:
                cont[float(v)] = sorted(x / h for x in _section_values(prob, u, ic))
    worst = 0.0
    for name, d in diags.items():
        d.save(out_dir / f"poincare_{name}.npz")
        files.append(str(out_dir / f"poincare_{name}.npz"))
        rows = []
        for v, P, per in zip(d.values, d.points, d.periods):
            sec = np.asarray(P)[:, i] / h
            # decaying onto the trivial orbit q = 0 (where the relative period test is undefined)
            big = float(np.max(np.abs(sec))) if sec.size else np.inf
            trivial = bool(big < 1e-8 or (big < 1e-3 and abs(sec[-1]) <= abs(sec[0])))
            if per is None and trivial:
                per = 1
            row = {"Omega": float(v), "Omega_over_omega11": float(v / w11),
                   "period": None if per is None else int(per), "trivial": trivial,
                   "section_w11_over_h": sorted({round(float(x), 6) for x in sec[-2:]})}
            if per == 2 and float(v) in cont:
                mis = float(np.max(np.abs(np.sort(sec[-2:]) - np.array(cont[float(v)]))))
                row["mismatch_over_h"] = mis
                worst = max(worst, mis)
            rows.append(row)
        out["sweeps"][name] = rows
        log(f"  sweep {name}: periods " + " ".join(str(r["period"]) for r in rows))
    out["max_mismatch_over_h"] = worst
    out["n_compared"] = sum(1 for rs in out["sweeps"].values() for r in rs
                            if "mismatch_over_h" in r)
    out["wall_s"] = time.perf_counter() - t0
    log(f"  {out['n_compared']} period-2 sections compared with the continuation: max mismatch "
        f"{worst:.2e} h ({out['wall_s']:.1f} s)")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        labelled = set()
        for _, br, prob, _ in pul["period2"]:
            ic = prob.system.state_index("w1,1")
            xs = np.array([pt.lam / w11 for pt in br.points])
            ys = np.array([_section_values(prob, pt.u, ic) for pt in br.points]) / h
            stab = np.array([pt.stability is not None and pt.stability.stable
                             for pt in br.points])
            for j in range(2):
                for a, b_ in _runs_of(stab):
                    lab = "continuation, period 2, " + ("stable" if stab[a] else "unstable")
                    ax.plot(xs[a:b_], ys[a:b_, j], "-" if stab[a] else "--", color="tab:blue",
                            lw=1.2, label=None if lab in labelled else lab)
                    labelled.add(lab)
        ax.axhline(0.0, color="tab:blue", lw=1.0)
        for (name, d), mk in zip(diags.items(), ("o", "x")):
            pv, yv = d.coordinate("w1,1")
            ax.plot(pv / w11, yv / h, mk, ms=5, color="k" if name == "up" else "tab:red",
                    label=f"CVODES, full System, sweep {name} (t = kT)")
        for om in pul["pd_omegas"]:
            ax.axvline(om / w11, color="tab:orange", ls=":", lw=1)
        ax.set_xlabel("Ω / ω11")
        ax.set_ylabel("w1,1 / h at t = kT")
        ax.set_title("stroboscopic sections: integration vs continuation (PD dotted)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        _save_figure(fig, out_dir / "poincare_stroboscopic.png", files)
    except Exception as err:  # noqa: BLE001  (a figure failure is reported, not fatal)
        out["figure_error"] = str(err)
    return out


def _runs_of(flags):
    """(start, stop) index ranges of equal consecutive flags, sharing end points."""
    flags = np.asarray(flags, bool)
    runs, a = [], 0
    for j in range(1, flags.size + 1):
        if j == flags.size or flags[j] != flags[a]:
            runs.append((a, min(j + 1, flags.size)))
            a = j
    return runs


# ====================================================================== run
def _pulsatile_record(pul: dict | None) -> dict | None:
    """Step 3 as a stage stores it: the branches and numbers, the base parameters of the
    period-1 problem; the live problems and the condensed System dropped
    (:func:`_live_pulsatile` rebuilds them)."""
    if pul is None:
        return None
    out = {k: v for k, v in pul.items() if k not in ("red", "problem1")}
    out["period2"] = [(name, br, None, om) for name, br, _, om in (pul.get("period2") or [])]
    if pul.get("problem1") is not None:
        out["base_params"] = np.asarray(pul["problem1"].base_params, float)
    return out


def _live_pulsatile(case, pul: dict) -> dict:
    """A stored step 3 with what steps 4 and 5 use: the condensed System (``red``), the
    period-2 problems rebuilt from their branches' descriptions (the same discretisation,
    mesh and parameters: :meth:`Branch.load` with ``system=`` does the same) and the period-1
    problem's base parameters (``problem1.base_params``)."""
    import types
    from casfsi.continuation.problem import rebuild_problem
    red = condensed_system(case)
    out = dict(pul, red=red,
               problem1=types.SimpleNamespace(base_params=np.asarray(pul["base_params"])))
    out["period2"] = [(name, br, rebuild_problem(red, br.problem_description,
                                                 where=f"{name}: "), om)
                      for name, br, _, om in pul.get("period2") or []]
    return out


def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, model: str | None = None,
        settings: StudySettings | None = None, resume: bool = False) -> dict:
    """Run the study; returns the JSON summary (docs/architecture.md schema plus study keys).

    Each section is stored in ``out_dir/stages`` when finished
    (:class:`studies._common.StudyStages`, keyed by quick, the model and the settings):
    ``model`` (the summary's case data), ``frequencies`` (step 1), ``static_stability``
    (step 2, its branches), ``other_potential``, ``imperfect_bifurcation`` (2b),
    ``pulsatile`` (step 3: its branches; a resumed run rebuilds the live problems steps 4 and
    5 need from them, :func:`_live_pulsatile`), ``cross_check`` (4), ``poincare`` (5),
    ``first_mode`` (3b), ``internal_resonance`` (6),
    ``slow_pulsation`` (7). ``resume`` reuses those stored, so a resumed run recomputes only
    the unfinished sections and builds the Systems only if one of them needs them; its
    summary equals the uninterrupted run's."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    stages = StudyStages(out_dir, {"study": "plate_pulsatile", "quick": bool(quick),
                                   "model": model, "settings": st}, resume, log)
    case = load(model, quick, st.gradient_load)
    built, build_s = [], [0.0]

    def system_():
        """The case System, built once, when a section first needs it."""
        if not built:
            t0 = time.perf_counter()
            built.append(casfsi.System.from_case(case))
            build_s[0] = time.perf_counter() - t0
            log(f"case {case.name}: {built[0].n_states // 2} coordinates "
                f"({'quick, 13-dof set' if quick else 'case basis'}), built in "
                f"{build_s[0]:.1f} s")
        return built[0]

    def describe():
        system = system_()
        return {"case": case.name, "n_states": system.n_states,
                "parameters": dict(zip(system.param_names, map(float, system.defaults))),
                "zeta": float(system.params(None)[system.param_index("damping.zeta")])}

    meta = stages.run("model", describe, files)
    messages = []
    freq = stages.run("frequencies", lambda: quiescent_frequencies(case, system_()), files)
    stat = stages.run("static_stability",
                      lambda: static_stability(case, system_(), st, out_dir, files), files)
    pul, cc, pc = None, {"status": "skipped"}, None
    live_other = {}

    def other_potential():
        other = divergence_other_potential(case, st, out_dir, files)
        live_other["_system"] = other["_system"]
        return {k: v for k, v in other.items() if k not in ("_system", "_case")}
    stat["other_potential"] = dict(stages.run("other_potential", other_potential, files),
                                   **live_other)
    imperfect = stages.run("imperfect_bifurcation", lambda: parts.public(imperfect_step(
        case, system_(), stat, st, out_dir, files)), files)
    if stat["U_div"] is None:
        messages.append(stat.get("message", "no divergence"))
    else:
        live = {}

        def pulsatile_step():
            live["pul"] = pulsatile(case, system_(), stat["U_div"], freq["omega11"], st,
                                    out_dir, files)
            live["pul"]["omega11"] = freq["omega11"]
            return _pulsatile_record(live["pul"])
        pul = stages.run("pulsatile", pulsatile_step, files)

        def live_pul():
            """Step 3 with its live problems: as computed, or rebuilt from the stage."""
            if "pul" not in live:
                live["pul"] = _live_pulsatile(case, pul)
            return live["pul"]
        cc = stages.run("cross_check", lambda: cross_check(case, system_(), live_pul(), st,
                                                           out_dir, files), files)
        if st.poincare_points > 0 and pul.get("period2"):
            pc = stages.run("poincare", lambda: poincare_sweeps(case, system_(), live_pul(),
                                                                st, out_dir, files), files)
        if pul.get("message"):
            messages.append(pul["message"])
        if cc.get("message"):
            messages.append(cc["message"])
    first_mode = stages.run("first_mode", lambda: parts.public(
        first_mode_step(case, st, out_dir, files)), files)
    internal = stages.run("internal_resonance", lambda: parts.public(internal_resonance_step(
        case, freq["omega11"], st, out_dir, files)), files)
    slow = stages.run("slow_pulsation", lambda: parts.public(slow_pulsation_step(
        case, freq["omega11"], {
            case.fluid.potential: stat,
            stat["other_potential"]["potential"]: stat["other_potential"]["_stat"]},
        st, out_dir, files)), files)
    # ---------------------------------------------------------------- summary
    branches = {"static_trivial": stat["trivial"], "static_buckled": stat["buckled"]}
    if pul is not None:
        branches.update(pulsatile_ramp_chi=pul["ramp"], pulsatile_period1=pul["period1"])
        branches.update({name: b for name, b, _, _ in (pul.get("period2") or [])})
    specials = []
    for name, br in branches.items():
        if br is None:
            continue
        for sp in br.special:
            extra = {}
            if name.startswith("pulsatile_p"):
                extra["Omega_over_omega11"] = sp.point.lam / freq["omega11"]
            if name.startswith("static"):
                extra["U_over_U_div"] = sp.point.lam / stat["U_div"] if stat["U_div"] else None
            specials.append(_special(sp, name, extra))
    main = (pul or {}).get("period1") or stat["trivial"]
    steps = sum(len(b.points) for b in branches.values() if b is not None)
    cpu = time.process_time() - cpu0
    summary = {
        "case": meta["case"], "study": "plate_pulsatile", "quick": bool(quick),
        "parameters": dict(meta["parameters"]), "n_states": int(meta["n_states"]),
        "timing": {"build_s": build_s[0], "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                   "steps": steps, "cpu_per_step_s": cpu / steps if steps else None},
        "special_points": specials,
        "branch": main.summary()["branch"],
        "settings": dataclasses.asdict(st),
        "frequencies": {k: freq[k] for k in ("modes", "omega11", "f11_hz")},
        "divergence": {"U_div": stat["U_div"], "single_mode": stat["single_mode_estimate"],
                       "ratio_to_single_mode": (stat["U_div"] / stat["single_mode_estimate"]["U"]
                                                if stat["U_div"] else None),
                       "buckled_end": stat.get("buckled_end"),
                       "eigenvalue_at_bp": stat.get("eigenvalue_at_bp"),
                       "secondary_bps": stat.get("secondary_bps", []),
                       "other_potential": parts.public(stat.get("other_potential"))},
        "imperfect_bifurcation": parts.public(imperfect),
        "first_mode": parts.public(first_mode),
        "internal_resonance": parts.public(internal),
        "slow_pulsation": parts.public(slow),
        "choices": {"potential": case.fluid.potential,
                    "gyroscopic_form": case.fluid.gyroscopic_form,
                    "gradient_load": case.pressure.gradient_load,
                    "gradient_reference": case.pressure.gradient_reference,
                    "damping_omega_ref": case.damping.omega_ref,
                    "zeta": float(meta["zeta"] if st.zeta is None else st.zeta),
                    "periodic_orbits_on": "w only, u and v condensed quasi-statically "
                                          "(exact for equilibria; in-plane inertia dropped)",
                    "cross_check_on": "full case System (u, v dynamic)"},
        "pulsatile": None if pul is None else {
            k: pul[k] for k in ("U_mean", "U_ratio", "chi", "omega1_mean_flow", "omega_range",
                                "reduced_states") if k in pul} | {
            "pd_omegas": pul.get("pd_omegas", []),
            "pd_over_omega11": [w / freq["omega11"] for w in pul.get("pd_omegas", [])],
            "pd_over_omega1": [w / pul["omega1_mean_flow"] for w in pul.get("pd_omegas", [])],
            "period2_branches": pul.get("period2_summary", []),
            "resonance_scan": pul.get("resonance_scan", []),
            "stability_chart": pul.get("stability_chart", []),
            "pd_curve_chart": pul.get("pd_curve_chart"),
            "message": pul.get("message")},
        "cross_check": cc,
        "poincare": pc,
        "branches": {k: (b.summary() if b is not None else None) for k, b in branches.items()},
        "files": files, "messages": messages,
    }
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="13-dof basis, coarse settings", out_dir=DEFAULT_OUT_DIR,
                      outputs="branches and figures", model_default=CASE)
    ap.add_argument("--gradient-load", action="store_true",
                    help="keep the pressure-gradient load W_II (physics §5.1; off by default, see "
                         "StudySettings.gradient_load)")
    ap.add_argument("--chi", type=float, default=None, help="pulsation ratio χ (flow.ratio)")
    ap.add_argument("--U-ratio", type=float, default=None, help="Ū/U_div of step 3")
    ap.add_argument("--zeta", type=float, default=None, help="modal damping ratio ζ")
    ap.add_argument("--formats", default="", metavar="LIST",
                    help="also write every figure in these formats, e.g. svg,pdf")
    add_claim_arguments(ap, (5,))
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    if args.claim:
        from studies._plate_claim import claim5
        out = claim5(quick=args.quick, out_dir=args.out_dir, resume=args.resume)
        write_summary(out, args.json, args.out_dir, "plate_pulsatile_claim5", log)
        return out
    parts.FIGURE_FORMATS = parse_formats(args.formats)
    st = QUICK if args.quick else StudySettings()
    changes = {k: v for k, v in (("gradient_load", args.gradient_load or None),
                                  ("chi", args.chi), ("U_ratio", args.U_ratio),
                                  ("zeta", args.zeta)) if v is not None}
    st = dataclasses.replace(st, **changes)
    out = run(quick=args.quick, out_dir=args.out_dir, model=args.model, settings=st,
              resume=args.resume)
    write_summary(out, args.json, args.out_dir, "plate_pulsatile", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
