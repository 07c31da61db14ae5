"""Study: isotropic shell (Dacron-graft properties) conveying physiological pulsatile flow.

Reference analysis: Tubaldi, Amabili & Païdoussis, J. Sound Vib. 2016 (physics §1, §3.3, §4.1, §5.2,
§6, §8, §9, §10), cases ``shell-isotropic`` (51 dof, flowing blood, 8-harmonic waveform,
``wave_speed = "infinite"``) and ``shell-isotropic-quiescent`` (48 dof, both families, quiescent
blood, pulsatile transmural pressure only). In this order:

1. **Static state and natural frequencies** (physics.md §8, :func:`casfsi.analysis.modes.run_modes`) of
   both models, against the reference numbers (:data:`REFERENCE`): the loaded static state
   under p̄ (and Ū for the flowing model), max w/h and w/h at x = L/4, L/2, 3L/4.
2. **Time responses at the physiological heart rate** (Ω = ``flow.Omega`` of the case, 8
   harmonics): CVODES from the static state, w/h at x = L/4, L/2, 3L/4 (θ = 0) over the last
   period; **second method**: the periodic orbit by Gauss collocation, Newton-converged from
   the static state (a constant guess, no simulation data), at the same points.
3. **Frequency response** over a wide pulsation-frequency range covering the first
   axisymmetric resonances (w1,0, w2,0, their super- and subharmonic regions) on the flowing
   model with a **one-harmonic excitation**: the case's first-harmonic coefficients of U(t) and
   p(t) (``flow.a_v[1]``, ``flow.b_v[1]``, ``pressure.a_p[1]``, ``pressure.b_p[1]``), the
   harmonics 2–8 set to 0 at run time (same compiled System), optionally scaled
   (``excitation_scale``). Periodic orbits are continued in Ω (start: CVODES at the lowest Ω),
   LP/BP/PD/TR detected from the Floquet multipliers, the n = 2 (asymmetric) branches started at
   every BP (:func:`casfsi.continuation.switch_branch`) and PD (:func:`casfsi.continuation.
   periodic.switch_period_doubling`). **Second method**: at every special point the Floquet
   multipliers are recomputed from the CVODES monodromy matrix
   (:func:`casfsi.dynamics.lyapunov.monodromy`).

**Families and branch points.** The frequency response runs on a model with the driven family
only (u, w ∝ cos 2θ, v ∝ sin 2θ), like the reference 51-dof model. The θ-rotation symmetry of
the axisymmetric state then acts on w1,2,c as the reflection w → −w (θ → θ + π/2), so the loss
of stability of the axisymmetric orbit to n = 2 is a simple pitchfork (BP, multiplier +1) or
period doubling (PD, −1) with a one-dimensional kernel. With both families (the 48-dof model)
every such multiplier is double (cos 2θ and sin 2θ) and the bifurcated orbits form a circle
(O(2) group orbit): a sign test of a double crossing sees no change and the bifurcated branch is
singular, so BP/PD detection and switching need the reduced symmetry (or a symmetry-breaking
imperfection). This follows from the symmetry; the study does not run that case.

**Stiff in-plane modes.** The fastest modes of the shell (v, u with m ≥ 2) are 10²–10³ times
faster than Ω. Gauss collocation is A-stable but not L-stable: a strongly damped fast mode maps
to |R(hTλ)| < 1 but close to 1 when |hTλ| ≫ 1. The study records the
:meth:`~casfsi.continuation.PeriodicProblem.stiffness_ratio` at the branch ends and checks the
multipliers at every special point against CVODES (BDF); the summary keeps each difference
(``multiplier_checks``). With the modal damping on every coordinate the exact fast multipliers
are ≈ 0; on the quick meshes the collocation ones stay well inside the unit circle (the largest
modulus is the w1,0 one), so PD/TR detection is not polluted there.

``--claim 1|2 [--quick] --json PATH`` checks the thesis's claims 1 and 2 of issue 15 instead
(:mod:`studies._shell_claim`: the frequency response under all eight harmonics at ζ = 0.12, in
Ω/ω*(1,2); ``--omega-range`` then in units of ω*(1,2)) and writes its
:func:`studies.claims.claim_record`.

Run: ``python -m studies.shell_pulsatile [--quick] --json PATH --out-dir DIR`` or ``casfsi study
shell_pulsatile --quick``. ``quick=True`` uses reduced bases (:data:`QUICK_BASIS`: w1,0 w2,0 w3,0
w1,2,c/s with their u, v; the frequency response on the driven family of it, at ζ = 0.02 across
its first branch point) and coarse settings; the full run uses the case models at the case
damping. Branches (.npz), trajectories and figures go to ``out_dir``
as soon as they are computed; each finished section is stored in ``out_dir/stages``, and
``--resume`` reruns an interrupted run from the first unfinished one (same summary).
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
from studies._common import (StudyStages, add_resume_argument, leading, make_logger,
                             save_branch, save_figure, special_summary, study_parser,
                             write_summary)
from studies.claims import add_claim_arguments

DEFAULT_OUT_DIR = Path("out/studies/shell_pulsatile")
MODELS = {"flowing": "shell-isotropic", "quiescent": "shell-isotropic-quiescent"}
#: reference natural frequencies (Hz, mean-flow / quiescent static state) and static max w/h
#: of the case models (the numbers the reference analysis reports)
REFERENCE = {"flowing": {"f_hz": [44.02, 69.90, 79.45, 87.51, 101.39, 124.11],
                         "labels": ["w1,0", "w1,2,c", "w2,2,c", "w2,0", None, None]},
             "quiescent": {"f_hz": [44.02, 69.90, 69.90, 101.39, 101.39, 124.11]},
             "static_max_w_over_h": 2.573}
COEFFS = ("flow.a_v", "flow.b_v", "pressure.a_p", "pressure.b_p")

#: quick basis: w1,0 w2,0 w3,0, the pair w1,2,c / w1,2,s, their u and v (12 dof)
QUICK_BASIS = {
    "basis.w": [{"m": [1, 2, 3], "n": [0]}, {"m": [1], "n": [2], "family": "c"},
                {"m": [1], "n": [2], "family": "s"}],
    "basis.u": [{"m": [1, 2, 3], "n": [0]}, {"m": [1], "n": [2], "family": "c"},
                {"m": [1], "n": [2], "family": "s"}],
    "basis.v": [{"m": [1], "n": [2], "family": "c"}, {"m": [1], "n": [2], "family": "s"}]}
#: the driven family of the quick basis (9 dof), for the frequency response
QUICK_BASIS_DRIVEN = {k: [g for g in v if g.get("family") != "s"] for k, v in QUICK_BASIS.items()}

log = make_logger("shell_pulsatile")


@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    time_periods : int, forcing periods integrated from the static state (the last is kept)
    time_samples : int, samples per period of the kept period
    time_ntst : int, collocation intervals of the heart-rate orbit (8 harmonics)
    sim_rtol : float, CVODES relative tolerance
    omega_from, omega_to : float, Ω range of the frequency response in units of ω1,0 (the
        w1,0 natural frequency at the mean-flow static state), continued upwards
    ntst, ncol : int, collocation mesh of the frequency response
    ds_max : float, largest arclength step, in units of ω1,0
    max_steps : int, step limit of the period-1 branch
    branch_steps : int, step limit of each switched (n = 2) branch
    excitation_scale : float, factor on the first-harmonic coefficients (1: physiological)
    zeta : float or None, modal damping ratio of the frequency response (None: the case's)
    start_periods : int, CVODES periods for the starting orbit at omega_from
    """
    time_periods: int = 3
    time_samples: int = 256
    time_ntst: int = 80
    sim_rtol: float = 1e-9
    omega_from: float = 0.3
    omega_to: float = 4.0
    ntst: int = 40
    ncol: int = 4
    ds_max: float = 0.05
    max_steps: int = 600
    branch_steps: int = 150
    excitation_scale: float = 1.0
    zeta: float | None = None
    start_periods: int = 30

    def __post_init__(self):
        if not self.omega_to > self.omega_from > 0:
            raise ValueError(f"need omega_to > omega_from > 0, got {self.omega_from}, "
                             f"{self.omega_to}")
        if not self.excitation_scale >= 0:
            raise ValueError(f"excitation_scale must be >= 0, got {self.excitation_scale}")


#: quick: the reduced bases, and a frequency response only across the first branch point of the
#: w1,0 primary resonance at ζ = 0.02 (see the module docstring; the full range is the full run's)
QUICK = StudySettings(time_periods=2, time_samples=128, time_ntst=48, sim_rtol=1e-8,
                      omega_from=0.85, omega_to=0.93, zeta=0.02, ntst=30, ds_max=0.02,
                      max_steps=40, branch_steps=15, start_periods=120)


# ====================================================================== models
def build(model: str, quick: bool = False, driven_only: bool = False):
    """(case, System) of ``model`` ("flowing", "quiescent", or a case name/path): the case
    basis, or the quick basis (its driven family with ``driven_only``). The MX backend (the
    default of the case models) also for the quick bases: the collocation kernels then call
    the System's compiled rhs and Jacobian instead of inlining ~10⁶ SX instructions."""
    ov = {}
    if quick:
        ov = dict(QUICK_BASIS_DRIVEN if driven_only else QUICK_BASIS)
    case = casfsi.load_case(MODELS.get(model, model), ov)
    if case.structure.kind != "shell":
        raise ValueError(f"{case.name}: this study needs a shell case")
    return case, casfsi.System.from_case(case, backend="mx")


def span_points(case) -> dict:
    """The observation points x = L/4, L/2, 3L/4 at θ = 0 (m, rad), by name."""
    L = case.structure.L
    return {"L/4": (0.25 * L, 0.0), "L/2": (0.5 * L, 0.0), "3L/4": (0.75 * L, 0.0)}


def w_rows(system, case) -> dict:
    """Row vectors over the coordinates q giving w/h at the span points (linear in q)."""
    h = case.structure.h
    return {name: system.basis.shape_matrix("w", [x], [th])[0] / h
            for name, (x, th) in span_points(case).items()}


def excitation_params(system, base, scale: float = 1.0, harmonics: int = 1):
    """Parameters with the Fourier coefficients above ``harmonics`` set to 0 and the others
    multiplied by ``scale`` (U(t), p(t) of the case truncated; the same compiled System)."""
    p = np.array(base, float)
    for name in system.param_names:
        for c in COEFFS:
            if name.startswith(c + "["):
                k = int(name[len(c) + 1:-1])
                i = system.param_index(name)
                p[i] = p[i] * scale if k <= harmonics else 0.0
    return p


def pulsation_off(system, base):
    """Parameters with every Fourier coefficient 0 (the mean loads of the static state)."""
    return excitation_params(system, base, 0.0, 0)


def mean_flow(case) -> str:
    """``"mean"`` (static state and modes with the steady flow Ū) for a flowing case, else
    ``"quiescent"``."""
    return "mean" if case.flow.U > 0 else "quiescent"


def static_rest(system, p):
    """(StaticState, x_rest): the loaded static state under the mean loads of p (physics.md §8.1;
    with the mean flow Ū when the case flows; the mean viscous loads depend on the waveform
    coefficients in p) and the state vector with zero velocities."""
    from casfsi.analysis import modes as md
    st = md.static_state(system, p, flow=mean_flow(system.case))
    if st.status != "converged":
        raise RuntimeError(f"{system.name}: static state not reached: {st.message}")
    return st, np.concatenate([st.q, np.zeros(system.n_states - st.q.size)])


# ====================================================================== step 1
def frequencies(name, case, system, n_modes: int = 8) -> dict:
    """Static state and the first natural modes (mean flow for the flowing model)."""
    from casfsi.analysis import modes as md
    flow = mean_flow(case)
    res = md.run_modes(system, flow=flow)
    rows = [{"label": m["dominant"], "f_hz": m["f_hz"], "omega": m["omega"]}
            for m in res["modes"][:n_modes]]
    stat = res["static"]
    out = {"flow": flow, "modes": rows, "static_max_w_over_h": stat["max_w_over_h"],
           "static_w_over_h_at": stat["w_over_h_at"]}
    omega10 = [r["omega"] for r in rows if r["label"] == "w1,0"]
    out["omega10"] = omega10[0] if omega10 else rows[0]["omega"]
    ref = REFERENCE.get(name)
    if ref is not None:
        fr = ref["f_hz"]
        out["reference_f_hz"] = fr
        out["rel_diff_to_reference"] = [r["f_hz"] / f - 1 for r, f in zip(rows, fr)]
    log(f"step 1 [{name}, {system.n_states // 2} dof]: static max w/h = "
        f"{out['static_max_w_over_h']:.4f} (reference 51/48 dof: "
        f"{REFERENCE['static_max_w_over_h']}); modes ({flow}):")
    for k, r in enumerate(rows):
        refs = f"  ref {ref['f_hz'][k]:8.2f}" if ref and k < len(ref["f_hz"]) else ""
        log(f"    {r['label']:8s} {r['f_hz']:9.3f} Hz{refs}")
    return out


# ====================================================================== step 2
def time_response(name, case, system, st: StudySettings, out_dir: Path, files: list) -> dict:
    """CVODES from the static state at the case's heart rate (8 harmonics); w/h at L/4, L/2,
    3L/4 over the last period, against the collocation orbit at the same points."""
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    from casfsi.continuation.periodic import orbit_from_rest
    from casfsi.dynamics import IntegratorSettings, simulate
    p = np.array(system.defaults, float)
    Om = float(p[system.param_index("flow.Omega")])
    stat, x_rest = static_rest(system, p)
    rows = w_rows(system, case)
    N = system.n_states // 2
    ist = IntegratorSettings(rtol=st.sim_rtol, atol=1e-12 * case.structure.h / 1e-3)
    t0 = time.perf_counter()
    tr = simulate(system, x_rest, p, periods=1, samples_per_period=st.time_samples,
                  transient=st.time_periods - 1, settings=ist)
    sim_s = time.perf_counter() - t0
    T = 2 * math.pi / Om
    tau = (tr.t - tr.t[0]) / T
    sim = {k: tr.x[:, :N] @ r for k, r in rows.items()}
    # second method: collocation orbit from the constant static state
    t0 = time.perf_counter()
    prob = PeriodicProblem(system, "flow.Omega", st.time_ntst, 4, params=p)
    u, ok, iters = newton(prob, orbit_from_rest(prob, x_rest), Om, max_iter=30)
    col_s = time.perf_counter() - t0
    Xc = prob.evaluate_orbit(u, np.mod(tau, 1.0))
    col = {k: Xc[:, :N] @ r for k, r in rows.items()}
    out = {"model": name, "case": case.name, "n_dof": N, "Omega": Om, "period_s": T,
           "heart_rate_bpm": 60 * Om / (2 * math.pi), "status": tr.status,
           "periods_integrated": st.time_periods, "integration_wall_s": sim_s,
           "collocation": {"converged": bool(ok), "iterations": int(iters),
                           "ntst": st.time_ntst, "wall_s": col_s,
                           "stiffness_ratio": float(prob.stiffness_ratio(u, Om))},
           "points": {}}
    worst = 0.0
    for k in rows:
        a, c = sim[k], col[k]
        diff = float(np.max(np.abs(a - c)))
        worst = max(worst, diff)
        out["points"][k] = {"x_over_L": span_points(case)[k][0] / case.structure.L,
                            "static": float(rows[k] @ stat.q), "mean": float(np.mean(a[:-1])),
                            "max": float(np.max(a)), "min": float(np.min(a)),
                            "half_range": float(0.5 * (np.max(a) - np.min(a))),
                            "max_collocation": float(np.max(c)),
                            "min_collocation": float(np.min(c)),
                            "max_abs_difference": diff}
    out["max_abs_difference_over_h"] = worst
    asym = [lab for lab in system.labels[:N] if ",2," in lab or ",4," in lab]
    out["max_asymmetric_over_h"] = float(np.max(np.abs(tr.x[:, [system.state_index(a)
                                                                  for a in asym]]))) \
        / case.structure.h if asym else 0.0
    log(f"step 2 [{name}]: heart rate {out['heart_rate_bpm']:.1f} bpm (Ω = {Om:g} rad/s), "
        f"{st.time_periods} periods by CVODES ({sim_s:.1f} s), collocation ntst = "
        f"{st.time_ntst} ({'converged' if ok else 'NOT converged'}, {iters} it, {col_s:.1f} s)")
    for k, d in out["points"].items():
        log(f"    w/h at {k:5s}: static {d['static']:.4f}, min {d['min']:.4f}, max "
            f"{d['max']:.4f} (collocation {d['min_collocation']:.4f} .. "
            f"{d['max_collocation']:.4f})")
    log(f"    max |CVODES − collocation| = {worst:.2e} h; n = 2, 4 coordinates stay "
        f"≤ {out['max_asymmetric_over_h']:.1e} h")
    tr.save(out_dir / f"time_response_{name}.npz")
    files.append(str(out_dir / f"time_response_{name}.npz"))
    _time_figure(name, case, tau, sim, col, stat, rows, _pressure(system, p, tr.t), out,
                 out_dir, files)
    return out


def _pressure(system, p, t):
    """Transmural pressure p(t) of the case's Fourier series, Pa."""
    out = np.full_like(t, p[system.param_index("pressure.p_mean")])
    Om = p[system.param_index("flow.Omega")]
    k = 1
    while f"pressure.a_p[{k}]" in system.param_names:
        out += p[system.param_index(f"pressure.a_p[{k}]")] * np.cos(k * Om * t) + \
            p[system.param_index(f"pressure.b_p[{k}]")] * np.sin(k * Om * t)
        k += 1
    return out


def _time_figure(name, case, tau, sim, col, stat, rows, pressure, out, out_dir, files):
    """w/h at the span points over one period (CVODES lines, collocation circles, static
    dotted) above the transmural pressure p(t)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, axp) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    colors = {"L/4": "tab:blue", "L/2": "tab:red", "3L/4": "tab:green"}
    styles = {"L/4": "-", "L/2": "-", "3L/4": "--"}      # L/4 and 3L/4 coincide when quiescent
    for k, c in colors.items():
        ax.plot(tau, sim[k], styles[k], color=c, lw=1.6, label=f"x = {k} (CVODES)")
        ax.plot(tau[::8], col[k][::8], "o", color=c, ms=3, mfc="none",
                label="collocation (circles)" if k == "L/2" else None)
        ax.axhline(rows[k] @ stat.q, color=c, ls=":", lw=1)
    ax.set_ylabel("w / h  (θ = 0)")
    ax.set_title(f"{case.name} ({out['n_dof']} dof): {out['heart_rate_bpm']:.0f} bpm, "
                 f"dotted: static state under p̄")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    axp.plot(tau, pressure / 1e3, "k-", lw=1.2)
    axp.set_ylabel("p (kPa)")
    axp.set_xlabel("t / T  (T = 2π/Ω, last integrated period)")
    axp.grid(True, alpha=0.3)
    save_figure(fig, out_dir / f"time_response_{name}.png", files, log)


# ====================================================================== step 3
def _derived(pt, system, h, omega10, n2_label):
    """Non-dimensional records of a periodic point: Ω/ω1,0, the half-range of w1,0 over the
    period (its static offset removed), max |w1,2,c| (the n = 2 coordinate), all over h."""
    r = pt.record
    half = 0.5 * (r["max"]["w1,0"] - r["min"]["w1,0"]) / h
    d = {"Omega/omega10": pt.lam / omega10, "w1,0 half-range/h": half,
         "w1,0 mean/h": 0.5 * (r["max"]["w1,0"] + r["min"]["w1,0"]) / h}
    if "w2,0" in r["max"]:
        d["w2,0 half-range/h"] = 0.5 * (r["max"]["w2,0"] - r["min"]["w2,0"]) / h
    if n2_label:
        d[f"|{n2_label}|/h"] = r["amplitude"][n2_label] / h
    pt.record["derived"] = d


def cvodes_multipliers(prob, u, lam) -> np.ndarray:
    """Floquet multipliers of the orbit u from the CVODES monodromy matrix of the System's
    variational equations over its period (second method; :func:`casfsi.dynamics.lyapunov.
    monodromy`, whose MX path factorises one ∂f/∂x per Newton step instead of a Jacobian of
    the n + n² augmented system)."""
    from casfsi.dynamics import IntegratorSettings
    from casfsi.dynamics.lyapunov import monodromy
    x0 = prob.states(u)[0]
    _, Phi = monodromy(prob.system, x0, prob.params(lam), T=prob.period(u, lam),
                       settings=IntegratorSettings(rtol=1e-11, atol=1e-14))
    return np.linalg.eigvals(Phi)


def multiplier_check(prob, pt, n_lead: int = 4) -> dict:
    """The leading collocation multipliers of a point against CVODES: for each of the ``n_lead``
    largest in modulus, the distance to the nearest CVODES multiplier; and the largest CVODES
    modulus among the modes collocation puts near the unit circle."""
    t0 = time.perf_counter()
    mu_c = np.asarray(pt.stability.values)
    mu_i = cvodes_multipliers(prob, pt.u, pt.lam)
    lead = mu_c[np.argsort(-np.abs(mu_c))[:n_lead]]
    dist = [float(np.min(np.abs(mu_i - m))) for m in lead]
    return {"collocation": leading(mu_c, n_lead), "cvodes": leading(mu_i, n_lead),
            "max_distance": max(dist), "max_abs_collocation": float(np.max(np.abs(mu_c))),
            "max_abs_cvodes": float(np.max(np.abs(mu_i))),
            "wall_s": time.perf_counter() - t0}


def frequency_response(case, system, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Periodic orbits continued in Ω under the one-harmonic excitation; n = 2 branches from
    every BP and PD; multipliers of every special point checked by CVODES."""
    from casfsi.continuation import ContinuationSettings, PeriodicProblem, continue_branch
    from casfsi.continuation.periodic import (orbit_from_simulation, switch,
                                              switch_period_doubling)
    from casfsi.analysis import modes as md
    h = case.structure.h
    p = excitation_params(system, system.defaults, st.excitation_scale, 1)
    if st.zeta is not None:
        p[system.param_index("damping.zeta")] = st.zeta
    zeta = float(p[system.param_index("damping.zeta")])
    stat, x_rest = static_rest(system, p)
    modes = md.natural_modes(system, stat.q, p, flow=mean_flow(case))
    N = system.n_states // 2
    dom = [md.dominant(modes.vectors[:, j], modes.M, system.labels[:N])[0]
           for j in range(modes.vectors.shape[1])]
    omega = {}
    for j, lab in enumerate(dom):
        omega.setdefault(lab, float(modes.omega[j]))
    w10 = omega["w1,0"]
    n2 = "w1,2,c" if "w1,2,c" in system.labels else None
    om_lo, om_hi = st.omega_from * w10, st.omega_to * w10
    p1 = math.hypot(p[system.param_index("pressure.a_p[1]")],
                    p[system.param_index("pressure.b_p[1]")])
    log(f"step 3: frequency response, one-harmonic excitation × {st.excitation_scale:g} "
        f"(|p1| = {p1:.0f} Pa), "
        f"ζ = {zeta:g}; ω1,0 = {w10:.3f} rad/s ({w10 / 2 / math.pi:.3f} Hz); Ω/ω1,0 from "
        f"{st.omega_from:g} to {st.omega_to:g}")
    p[system.param_index("flow.Omega")] = om_lo
    t0 = time.perf_counter()
    prob = PeriodicProblem(system, "flow.Omega", st.ntst, st.ncol, params=p)
    u0 = orbit_from_simulation(prob, om_lo, x_rest, periods=st.start_periods)
    start_s = time.perf_counter() - t0
    sett = ContinuationSettings(ds=0.25 * st.ds_max, ds_max=st.ds_max, ds_min=1e-7,
                                max_steps=st.max_steps, lam_min=om_lo, lam_max=om_hi,
                                lam_weight=1.0 / w10 ** 2, detect={"LP", "BP", "PD", "TR"},
                                progress=True, progress_every=10, direction=1,
                                checkpoint=str(out_dir / "frc_period1.npz"), checkpoint_every=10)
    t0 = time.perf_counter()
    br1 = continue_branch(prob, u0, om_lo, sett)
    cont_s = time.perf_counter() - t0
    for pt in br1.points:
        _derived(pt, system, h, w10, n2)
    save_branch(br1, out_dir, "frc_period1", files, log)
    log(f"  period-1 branch: {br1.status} ({len(br1)} points, {cont_s:.0f} s); special: "
        + (", ".join(f"{s.kind.value} Ω/ω1,0={s.point.lam / w10:.4f}" for s in br1.special)
           or "none"))
    branches = [("frc_period1", br1, prob, None)]
    s2 = dataclasses.replace(sett, max_steps=st.branch_steps, ds=0.1 * st.ds_max,
                             checkpoint=None)
    for k, sp in enumerate(sp for sp in br1.special if sp.kind.value in ("BP", "PD")):
        name = f"frc_{sp.kind.value.lower()}{k + 1}_branch"
        t0 = time.perf_counter()
        try:
            if sp.kind.value == "PD":
                br = switch_period_doubling(br1, sp, s2, problem=prob)
            else:
                br = switch(br1, sp, s2, problem=prob)
        except Exception as err:  # noqa: BLE001  (a failed switch is reported, not fatal)
            log(f"  switching at {sp.kind.value} Ω/ω1,0={sp.point.lam / w10:.4f} failed: {err}")
            continue
        live = getattr(br, "_problem", None) or getattr(br, "problem", None) or prob
        for pt in br.points:
            _derived(pt, system, h, w10, n2)
        save_branch(br, out_dir, name, files, log)
        branches.append((name, br, live, sp))
        amp = max((pt.record["derived"].get(f"|{n2}|/h", 0.0) for pt in br.points), default=0)
        log(f"  {name} from {sp.kind.value} at Ω/ω1,0 = {sp.point.lam / w10:.4f}: {br.status} "
            f"({len(br)} points, {int(np.sum(br.stable))} stable, max |{n2}|/h = {amp:.3f}, "
            f"{time.perf_counter() - t0:.0f} s); special: "
            + (", ".join(f"{s.kind.value} Ω/ω1,0={s.point.lam / w10:.4f}" for s in br.special)
               or "none"))
    # second method at every special point: CVODES monodromy
    checks = []
    for name, br, live, _ in branches:
        for sp in br.special:
            c = multiplier_check(live, sp.point)
            c.update(branch=name, kind=sp.kind.value, Omega_over_omega10=sp.point.lam / w10)
            checks.append(c)
            log(f"  {name} {sp.kind.value} Ω/ω1,0={sp.point.lam / w10:.4f}: leading "
                f"multipliers collocation vs CVODES differ by ≤ {c['max_distance']:.1e} "
                f"(max |μ| {c['max_abs_collocation']:.4f} vs {c['max_abs_cvodes']:.4f})")
    stiff = [float(prob.stiffness_ratio(pt.u, pt.lam)) for pt in (br1.points[0],
                                                                   br1.points[-1])]
    out = {"omega10": w10, "omegas": omega, "zeta": zeta,
           "excitation_scale": st.excitation_scale,
           "first_harmonic": {c + "[1]": float(p[system.param_index(c + "[1]")])
                              for c in COEFFS if c + "[1]" in system.param_names},
           "omega_range": [om_lo, om_hi], "start_s": start_s, "period1_s": cont_s,
           "stiffness_ratio_ends": stiff, "multiplier_checks": checks,
           "branches": {name: br.summary() for name, br, _, _ in branches},
           "secondary": [{"name": name, "from": sp.kind.value,
                          "from_Omega_over_omega10": sp.point.lam / w10,
                          "status": br.status, "n_points": len(br),
                          "n_stable": int(np.sum(br.stable)),
                          "max_n2_over_h": max((pt.record["derived"].get(f"|{n2}|/h", 0.0)
                                                for pt in br.points), default=None),
                          "special": [(s.kind.value, s.point.lam / w10) for s in br.special]}
                         for name, br, _, sp in branches[1:]],
           "_branches": branches}
    log(f"  stiffness ratio max|eig|·h·T at the ends: {stiff[0]:.1f}, {stiff[1]:.1f}")
    _frc_figure(case, branches, omega, w10, n2, zeta, st, out_dir, files)
    return out


def _merged_labels(marks, tol: float):
    """[(x, text)]: labels of marks closer than ``tol`` joined into one text at their mean x
    (2ω(w1,0) and ω(w2,0) nearly coincide: drawn apart they overwrite each other)."""
    groups = []                                # [(xs, texts)], xs ascending
    for x, _, text in sorted(marks):
        if groups and x - groups[-1][0][-1] < tol:
            groups[-1][0].append(x)
            groups[-1][1].append(text)
        else:
            groups.append(([x], [text]))
    return [(float(np.mean(xs)), ", ".join(texts)) for xs, texts in groups]


def _frc_figure(case, branches, omega, w10, n2, zeta, st, out_dir, files):
    """Top: half-range of w1,0 over h; bottom: max |w1,2,c|/h, against Ω/ω1,0 (stable solid,
    unstable dashed, special points labelled); natural frequencies marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from casfsi.plotting import plot_branch
    brs = [b for _, b, _, _ in branches]
    names = ["w1,0, period 1 (axisymmetric)"] + [f"from {sp.kind.value} at {sp.point.lam / w10:.3f}"
                                           for _, _, _, sp in branches[1:]]
    rows = 2 if n2 else 1
    fig, axes = plt.subplots(rows, 1, figsize=(7.0, 3.4 * rows + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    plot_branch(brs, y=lambda pt: pt.record["derived"]["w1,0 half-range/h"], ax=axes[0],
                x_scale=1.0 / w10, names=names,
                title=f"{case.name} ({case.basis and len(case.basis.coordinates)} dof), "
                      f"one harmonic × {st.excitation_scale:g}, ζ = {zeta:g}",
                y_label="w1,0 half-range / h")
    key20 = "w2,0 half-range/h"
    if all(key20 in pt.record["derived"] for pt in branches[0][1].points):
        plot_branch(branches[0][1], y=lambda pt: pt.record["derived"][key20], ax=axes[0],
                    x_scale=1.0 / w10, names=["w2,0 (period 1)"], colors=["tab:orange"],
                    y_label="half-range / h  (w1,0, w2,0)")
    if n2:
        plot_branch(brs, y=lambda pt: pt.record["derived"][f"|{n2}|/h"], ax=axes[1],
                    x_scale=1.0 / w10, names=names, y_label=f"max |{n2}| / h")
        top = max(pt.record["derived"][f"|{n2}|/h"] for br in brs for pt in br.points)
        if top < 1e-10:                        # rounding only: show it as the zero it is
            axes[1].set_ylim(-0.05, 1.0)
            axes[1].text(0.5, 0.5, f"{n2} ≡ 0 (< 1e-10 h): axisymmetric response stable",
                         transform=axes[1].transAxes, ha="center", fontsize=9)
    marks = []                                 # (Ω/ω1,0, line style, label) of ω and 2ω
    for lab, ls in (("w1,0", ":"), ("w2,0", "--"), ("w1,2,c", "-.")):
        if lab in omega:
            for mult, tag in ((1, ""), (2, "2")):
                x = mult * omega[lab] / w10
                if st.omega_from <= x <= st.omega_to:
                    marks.append((x, ls, f"{tag}ω({lab})"))
    for ax in axes:
        for x, ls, _ in marks:
            ax.axvline(x, color="0.5", ls=ls, lw=0.8)
        ax.grid(True, alpha=0.3)
    for x, text in _merged_labels(marks, tol=0.02 * (st.omega_to - st.omega_from)):
        axes[0].text(x, 1.0, text, rotation=90, fontsize=7, va="top", ha="right",
                     transform=axes[0].get_xaxis_transform())
    for ax in axes[:-1]:
        ax.set_xlabel("")
    if n2 and axes[1].get_legend() is not None:
        axes[1].get_legend().remove()          # the same entries as above
    axes[-1].set_xlabel("Ω / ω1,0  (ω1,0 at the mean-flow static state)")
    save_figure(fig, out_dir / "frequency_response.png", files, log)


# ====================================================================== run
def frc_record(fr: dict) -> dict:
    """What the summary keeps of a :func:`frequency_response` result, as plain data (the
    stored form of the ``frequency_response`` stage): its JSON keys (``data``), the special
    points of every branch (``specials``), the number of points (``steps``) and the
    period-1 branch's ``summary()["branch"]`` (``branch``). The branches themselves are in
    ``out_dir`` (``frc_*.npz``, :meth:`casfsi.continuation.branch.Branch.save`)."""
    specials, steps = [], 0
    for name, br, _, _ in fr["_branches"]:
        steps += len(br.points)
        for sp in br.special:
            specials.append(special_summary(sp, name, {
                "Omega_over_omega10": sp.point.lam / fr["omega10"],
                "derived": dict(sp.point.record.get("derived", {}))}))
    return {"data": {k: v for k, v in fr.items() if not k.startswith("_")},
            "specials": specials, "steps": steps,
            "branch": fr["_branches"][0][1].summary()["branch"]}


def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, settings: StudySettings | None = None,
        models=("quiescent", "flowing"), frc: bool = True, resume: bool = False) -> dict:
    """Run the study; returns the JSON summary (docs/architecture.md schema plus study keys).

    Each section (``frequencies_MODEL``, ``time_response_MODEL``, ``frequency_response``,
    ``model_MODEL``: the summary's case data) is stored in ``out_dir/stages`` as soon as it
    is finished (:class:`studies._common.StudyStages`, keyed by ``quick`` and the settings);
    ``resume`` reuses those stored, so an interrupted run resumed recomputes only the
    unfinished sections, and builds a model only if one of them needs it."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    stages = StudyStages(out_dir, {"study": "shell_pulsatile", "quick": bool(quick),
                                   "settings": st}, resume, log)
    built, build_s = {}, [0.0]

    def model(name, driven_only=False):
        """(case, System) of ``name``, built once, when a section first needs it."""
        if (name, driven_only) not in built:
            t0 = time.perf_counter()
            case, system = built[name, driven_only] = build(name, quick, driven_only)
            build_s[0] += time.perf_counter() - t0
            log(f"model {name}: case {case.name}, {system.n_states // 2} dof "
                f"({'quick basis' if quick else 'case basis'}"
                f"{', driven family' if driven_only else ''}), built in "
                f"{time.perf_counter() - t0:.1f} s")
        return built[name, driven_only]

    def describe(name, driven_only=False):
        case, system = model(name, driven_only)
        return {"case": case.name, "n_states": system.n_states,
                "parameters": dict(zip(system.param_names, map(float, system.defaults)))}

    freq, resp = {}, {}
    for name in models:
        freq[name] = stages.run(f"frequencies_{name}",
                                lambda: frequencies(name, *model(name)), files)
        resp[name] = stages.run(f"time_response_{name}",
                                lambda: time_response(name, *model(name), st, out_dir, files),
                                files)
    fr = None
    if frc:         # the quick run: the driven family of the quick basis; else the case
        fr = stages.run("frequency_response", lambda: frc_record(frequency_response(
            *model("flowing", quick), st, out_dir, files)), files)
    # ---------------------------------------------------------------- summary
    if models:
        name0 = "flowing" if "flowing" in models else models[0]
        meta = stages.run(f"model_{name0}", lambda: describe(name0), files)
    else:
        meta = stages.run("model_flowing_driven" if quick else "model_flowing",
                          lambda: describe("flowing", quick), files)
    steps = fr["steps"] if fr is not None else 0
    cpu = time.process_time() - cpu0
    summary = {
        "case": meta["case"], "study": "shell_pulsatile", "quick": bool(quick),
        "parameters": dict(meta["parameters"]),
        "n_states": int(meta["n_states"]),
        "timing": {"build_s": build_s[0], "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                   "steps": steps, "cpu_per_step_s": cpu / steps if steps else None},
        "special_points": [] if fr is None else list(fr["specials"]),
        "branch": None if fr is None else fr["branch"],
        "settings": dataclasses.asdict(st),
        "frequencies": freq,
        "time_response": resp,
        "frequency_response": None if fr is None else fr["data"],
        "files": files,
    }
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="reduced bases, coarse settings", out_dir=DEFAULT_OUT_DIR,
                      outputs="branches, trajectories and figures")
    ap.add_argument("--zeta", type=float, default=None,
                    help="modal damping ratio of the frequency response (default: the case's)")
    ap.add_argument("--excitation-scale", type=float, default=None,
                    help="factor on the first-harmonic coefficients of the frequency response")
    ap.add_argument("--omega-range", type=float, nargs=2, default=None, metavar=("FROM", "TO"),
                    help="Ω range of the frequency response in units of ω1,0")
    ap.add_argument("--no-frc", action="store_true", help="time responses only")
    add_resume_argument(ap)
    add_claim_arguments(ap, (1, 2))
    ap.add_argument("--branch-steps", type=int, default=None, metavar="N",
                    help="--claim only: steps of each branch switched at a BP/PD (0: none)")
    ap.add_argument("--converged", action="store_true",
                    help="--claim 1 only: on the refined (converged) basis instead of the "
                         "reference one; fills the casfsi_converged column")
    args = ap.parse_args(argv)
    if args.claim:
        from studies import _shell_claim as sc
        cs = sc.QUICK if args.quick else sc.FULL
        if args.zeta is not None:
            cs = dataclasses.replace(cs, zeta=args.zeta)
        if args.omega_range:
            cs = dataclasses.replace(cs, ratio_from=args.omega_range[0],
                                     ratio_to=args.omega_range[1])
        if args.branch_steps is not None:
            cs = dataclasses.replace(cs, branch_steps=args.branch_steps)
        out = sc.run_claim(args.claim, quick=args.quick, out_dir=args.out_dir, settings=cs,
                           resume=args.resume, converged=args.converged)
        write_summary(out, args.json, args.out_dir, f"shell_pulsatile_claim{args.claim}", log)
        return out
    st = QUICK if args.quick else StudySettings()
    changes = {k: v for k, v in (("zeta", args.zeta), ("excitation_scale",
                                                        args.excitation_scale)) if v is not None}
    if args.omega_range:
        changes.update(omega_from=args.omega_range[0], omega_to=args.omega_range[1])
    st = dataclasses.replace(st, **changes)
    out = run(quick=args.quick, out_dir=args.out_dir, settings=st, frc=not args.no_frc,
              resume=args.resume)
    write_summary(out, args.json, args.out_dir, "shell_pulsatile", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
