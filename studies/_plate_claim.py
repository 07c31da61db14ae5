"""Claim 5 of the thesis's bifurcation findings (plate, ch. 2): the two open points of the plate
study page, settled by running every reading of the ambiguous inputs.

``python -m studies.plate_pulsatile --claim 5 [--quick] --json PATH`` writes the record of
:mod:`studies.claims` built by :func:`claim5`.

The two open points:

1. **Softening at p_s = 915 Pa** (the reference: the first-mode response about the pre-deformed
   plate bends to lower Ω, at its pulsation ratios χ = 0.01 and 0.03) was seen only for
   χ ≤ 0.001 with the load of the pulsation's pressure gradient p̃ = −ρ_f U̇ (x − x_ref) referred
   to the inlet (x_ref = 0, the published form): at χ ≥ 0.01 the plate swings through the flat
   state. The other reading of the load reference point is the mid-bay (x_ref = a/2,
   ``pressure.gradient_reference = "mid"``), which unloads the odd-m modes: w1,1 is then forced
   only through the pulsating fluid stiffness acting on its pre-deformation. Both are run, with
   the reference's damping of the pressurized plate (ζ = 0.01) and the study's ζ = 0.05.
2. **The sub-harmonic internal resonance** at Ω/ω11 ≈ 1.27 and 3.82 (U = 5 m/s, χ = 0.03) was
   not found with ω11 = the first frequency in quiescent water. The other readings of ω11 — in
   vacuo, pre-stressed at 915 Pa, and about the steady flow at Ū — give other Ω; each is run:
   the period-1 response continued in Ω over ±10 % about Ω = r·ω11, with period doubling (a
   Floquet multiplier through −1: the onset of a response at Ω/2, a sub-harmonic) and
   Neimark–Sacker points detected, and the resonance condition each Ω meets (Ω against 2ω_k,
   3ω_k and ω_k of the lowest modes about the state of the run) reported.

Conventions: Ω and ω in rad/s; A/h = (max − min) w1,1/(2h) about the static state; Ω/ω1 with ω1
the lowest gyroscopic frequency about the state of the run (U, p_s).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import casfsi
from studies import _plate_parts as parts
from studies._plate_closed_forms import QUICK_BASIS, omega_vacuo
from studies.claims import claim_record, claim_row, special_point

CASE = "plate-pulsatile"
P_S = 915.0            # Pa, the reference's mean transmural pressure
U_SOFT = 3.0           # m/s, mean flow of the softening runs (the study's step 3b)
U_IR = 5.0             # m/s, mean flow of the internal-resonance runs (the reference's)
CHI_IR = 0.03          # pulsation ratio of the internal-resonance runs (the reference's)
RATIOS_IR = (1.27, 3.82)
CHIS_SOFT = (0.01, 0.03)
ZETA_PRESSURIZED = 0.01  # the reference's modal damping of the pressurized plate
ZETA = 0.05              # the reference's (and the study's) damping otherwise
REFERENCES = ("inlet", "mid")
SOFT_MAX_STEPS = 150     # step limit of each softening FRC (≈ 100 s CPU each on 13 dof)
SUBHARMONIC_LINE = 0.01  # h: an Ω/2 or Ω/3 line of w1,1 above this is a sub-harmonic response


def _case(quick: bool, **ov):
    base = dict(QUICK_BASIS) if quick else {}
    base.update({"pressure.gradient_load": True})
    base.update(ov)
    return casfsi.load_case(CASE, base)


def spectrum(system, U: float, p_s: float, h: float, n: int = 6) -> dict:
    """Static state at (U m/s, p_s Pa) and its lowest ``n`` gyroscopic natural frequencies
    (rad/s); h: plate thickness (m), the unit of ``w11_static_over_h``."""
    from casfsi.analysis import modes as md
    N = system.n_states // 2
    x = parts.pressure_state(system, p_s, U, h)
    p = system.params({"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0,
                       "pressure.p_mean": p_s})
    mm = md.natural_modes(system, x[:N], p, flow="mean")
    om = [float(w) for w in mm.omega[:n]]
    return {"U": U, "p_s": p_s, "omega": om, "w11_static_over_h": float(
        x[system.state_index("w1,1")] / h)}


def omega11_readings(quick: bool) -> dict:
    """ω11 (rad/s) under each reading, and the state (U, p_s) of the internal-resonance runs
    that goes with it: in vacuo (closed form), fluid-loaded (first frequency in quiescent water,
    the study's convention), pre-stressed at 915 Pa (quiescent, U = 0) and about the steady flow
    at Ū = 5 m/s (p_s = 0). The pre-stressed reading runs the plate at 915 Pa, the others at 0."""
    case = _case(quick)
    system = casfsi.System.from_case(case)
    quiet = spectrum(system, 0.0, 0.0, case.structure.h)
    pre = spectrum(system, 0.0, P_S, case.structure.h)
    flow = spectrum(system, U_IR, 0.0, case.structure.h)
    flow_pre = spectrum(system, U_IR, P_S, case.structure.h)
    return {"readings": {
        "in vacuo": {"omega11": omega_vacuo(case, 1, 1), "p_s": 0.0},
        "fluid-loaded": {"omega11": quiet["omega"][0], "p_s": 0.0},
        "pre-stressed at 915 Pa": {"omega11": pre["omega"][0], "p_s": P_S},
        "at U = 5 m/s": {"omega11": flow["omega"][0], "p_s": 0.0}},
        "spectra": {"quiescent": quiet, "915 Pa": pre, "U = 5 m/s": flow,
                    "U = 5 m/s, 915 Pa": flow_pre}}


def resonance_condition(Omega: float, omegas) -> dict:
    """The resonance condition Ω comes closest to among Ω = k ω_j (k = 1: primary, 2: principal
    parametric / sub-harmonic of order 1/2, 3: sub-harmonic 1/3) and Ω = ω_j/k (super-harmonic),
    for the modes ω_j (rad/s): {"kind", "mode", "k", "detuning"} (detuning Ω/(k ω_j) − 1 or
    kΩ/ω_j − 1)."""
    best = None
    for j, w in enumerate(omegas):
        for k, kind in ((1, "primary"), (2, "sub-harmonic 1/2"), (3, "sub-harmonic 1/3")):
            d = Omega / (k * w) - 1.0
            if best is None or abs(d) < abs(best["detuning"]):
                best = {"kind": kind, "mode": j + 1, "k": k, "detuning": d}
        for k in (2, 3):
            d = k * Omega / w - 1.0
            if abs(d) < abs(best["detuning"]):
                best = {"kind": f"super-harmonic {k}", "mode": j + 1, "k": k, "detuning": d}
    return best


def frc(case, U: float, chi: float, p_s: float, span, *, ds_frac: float = 0.01,
        max_steps: int = 250) -> dict:
    """:func:`studies._plate_parts.first_mode_frc` on ``case`` (full and u, v-condensed
    Systems) over Ω ∈ span (rad/s); arclength steps ≤ ds_frac·span[1]. Adds CPU time and the
    special points with Ω in rad/s (``_special``: the SpecialPoint objects)."""
    full = casfsi.System.from_case(case)
    red = casfsi.System.from_case(case, inplane="quasi-static")
    h = case.structure.h
    c0 = time.process_time()
    xs = parts.pressure_state(full, p_s, U, h)
    w1 = parts.first_frequency(full, xs, full.params({"flow.U": U, "flow.ratio": 0.0,
                                                      "flow.Omega": 0.0, "pressure.p_mean": p_s}))
    res = parts.first_mode_frc(full, red, U, chi, p_s, h, omega_span=(span[0] / w1, span[1] / w1),
                               ntst=30, ds_max=ds_frac * span[1] / w1, max_steps=max_steps)
    res["cpu_s"] = time.process_time() - c0
    br = res.get("_branch")
    res["_special"] = list(br.special) if br is not None else []
    return res


def softening(quick: bool) -> list:
    """First-mode responses at U = 3 m/s about the 915 Pa state, Ω from 0.6 to 1.6 ω1, for
    both load reference points, χ = 0.01, 0.03 and ζ = 0.01 (the reference's damping of the
    pressurized plate): peak Ω/ω1 and A/h against the pre-deformation, backbone coefficient."""
    runs = []
    for ref in REFERENCES:
        case = _case(quick, **{"pressure.gradient_reference": ref,
                               "damping.zeta": ZETA_PRESSURIZED})
        for chi in CHIS_SOFT:
            red = casfsi.System.from_case(case, inplane="quasi-static")
            xs = parts.pressure_state(red, P_S, U_SOFT, case.structure.h)
            w1 = parts.first_frequency(red, xs, red.params({"flow.U": U_SOFT,
                                                            "pressure.p_mean": P_S}))
            res = frc(case, U_SOFT, chi, P_S, (0.6 * w1, 1.6 * w1), max_steps=SOFT_MAX_STEPS)
            res["gradient_reference"] = ref
            res["zeta"] = ZETA_PRESSURIZED
            pk = res.get("peak") or {}
            folds = [s["Omega_over_omega1"] for s in res.get("special", []) if s["kind"] == "LP"]
            # the curve bends to lower Ω: its first fold (Ω continued upward) lies below ω1;
            # the reference's softening also keeps the plate on its side (A below the
            # pre-deformation): both are needed for the finding
            res["first_fold_over_omega1"] = folds[0] if folds else None
            res["bends_left"] = bool(folds and folds[0] < 1.0)
            res["within_predeformation"] = bool(pk and pk["A_over_h"]
                                                < abs(res["w11_static_over_h"]))
            res["softening"] = res["bends_left"] and res["within_predeformation"]
            runs.append(res)
    return runs


def response_period(red, U: float, Omega: float, chi: float, p_s: float, h: float, *,
                    transient: int = 300, periods: int = 24, samples: int = 64) -> dict:
    """Steady response by brute force (CVODES BDF, rtol 1e-9, on the u, v-condensed System)
    at (U, p_s, χ, Ω): from the static state plus 0.01 h on every w, ``transient`` forcing
    periods discarded, ``periods`` recorded. The period of the stroboscopic section t = kT
    (1: period 1; 2, 3: a sub-harmonic response at Ω/2, Ω/3; None: not periodic within
    ``periods``) and the amplitude of w1,1 and of its Ω/2 and Ω/3 lines (Hann spectrum)."""
    from casfsi.dynamics import IntegratorSettings, simulate
    from casfsi.dynamics.poincare import detect_period
    from casfsi.dynamics.spectra import amplitude_spectrum
    x0 = parts.pressure_state(red, p_s, U, h)
    for i in parts.w_indices(red):
        x0[i] += 0.01 * h
    p = red.params({"flow.U": U, "flow.ratio": chi, "flow.Omega": Omega, "pressure.p_mean": p_s})
    c0 = time.process_time()
    tr = simulate(red, x0, p, periods=periods, samples_per_period=samples, transient=transient,
                  settings=IntegratorSettings(rtol=1e-9, atol=1e-12 * h))
    out = {"Omega": Omega, "status": tr.status, "cpu_s": time.process_time() - c0}
    if not tr.ok:
        out.update(period=None, message=tr.message)
        return out
    W = [red.state_index(lab) for lab in red.labels[:red.n_states // 2] if lab.startswith("w")]
    out["period"] = detect_period(tr.x[::samples, W], tol=1e-5)
    y = tr["w1,1"][:-1] / h
    sp = amplitude_spectrum(tr.t[:-1], y, window="hann", name="w1,1/h")
    lines = {s: float(a) for s, w, a in sp.harmonics(Omega, max_order=6, max_den=3,
                                                     rel_threshold=1e-6)}
    out["A_over_h"] = float(0.5 * (y.max() - y.min()))
    out["line_half_over_h"] = max((a for s, a in lines.items() if s.endswith("/2")), default=0.0)
    out["line_third_over_h"] = max((a for s, a in lines.items() if s.endswith("/3")), default=0.0)
    return out


def subharmonic(quick: bool, readings: dict) -> list:
    """For each ω11 reading, r in RATIOS_IR and both load reference points: the steady
    response at U = 5 m/s, χ = 0.03, Ω = r ω11 (p_s of the reading; ζ = 0.01 when pressurized,
    else 0.05) by brute-force integration (:func:`response_period`); a section of period 2 or
    3 is a sub-harmonic response."""
    runs = []
    for ref in REFERENCES:
        for name, rd in readings["readings"].items():
            zeta = ZETA_PRESSURIZED if rd["p_s"] else ZETA
            case = _case(quick, **{"pressure.gradient_reference": ref, "damping.zeta": zeta})
            red = casfsi.System.from_case(case, inplane="quasi-static")
            spec = readings["spectra"]["U = 5 m/s, 915 Pa" if rd["p_s"] else "U = 5 m/s"]
            for r in RATIOS_IR:
                Om = r * rd["omega11"]
                res = response_period(red, U_IR, Om, CHI_IR, rd["p_s"], case.structure.h)
                res.update({"reading": name, "ratio": r, "omega11": rd["omega11"],
                            "p_s": rd["p_s"], "gradient_reference": ref, "zeta": zeta,
                            "condition": resonance_condition(Om, spec["omega"][:3])})
                # a sub-harmonic response: a line at Ω/2 or Ω/3 above 1 % of h (the section
                # period alone is not enough: slow transients leave it undecided, None)
                res["subharmonic"] = max(res.get("line_half_over_h", 0.0),
                                         res.get("line_third_over_h", 0.0)) > SUBHARMONIC_LINE
                parts.log(f"  ω11 {name}, Ω/ω11 = {r:g} (Ω = {Om:.3f} rad/s), x_ref {ref}: "
                          f"section period {res.get('period')}, A/h = "
                          f"{res.get('A_over_h', float('nan')):.3f}, Ω/2 line "
                          f"{res.get('line_half_over_h', 0):.1e} h, Ω/3 line "
                          f"{res.get('line_third_over_h', 0):.1e} h; nearest condition "
                          f"{res['condition']['kind']} of mode {res['condition']['mode']} "
                          f"({res['condition']['detuning']:+.3f}) ({res['cpu_s']:.1f} s CPU)")
                runs.append(res)
    return runs


def _fmt_special(res, omega11: float) -> str:
    sps = [(s.kind.value, s.point.lam / omega11) for s in res["_special"]]
    return ", ".join(f"{k} {r:.4f}" for k, r in sps) or "none"


def spectrum_915(readings) -> list:
    """The lowest five frequencies about the 915 Pa state (U = 0) of the readings' basis."""
    return readings["spectra"]["915 Pa"]["omega"][:5]


def _stored_softening(runs: list) -> list:
    """The softening runs as a stage stores them: without the live problem and the special
    points (those are the branch's, restored by :func:`_with_specials`)."""
    return [{k: v for k, v in r.items() if k not in ("_problem", "_special")} for r in runs]


def _with_specials(runs: list) -> list:
    for r in runs:
        br = r.get("_branch")
        r["_special"] = list(br.special) if br is not None else []
    return runs


def claim5(quick: bool = False, out_dir=None, resume: bool = False) -> dict:
    """Run both open points in every reading and build the claim-5 record (studies.claims).

    The "casfsi" column is the basis of the run (``quick``: the 13-dof set, else the case's
    29 dof, the reference's); the "casfsi_converged" column holds the lowest five natural
    frequencies about the 915 Pa state on the refined basis where they converge (the
    responses themselves are not rerun there: see each row's note).

    With ``out_dir`` the sections (``readings``, ``softening``, ``subharmonic``,
    ``convergence``) are stored in ``out_dir/claim5/stages`` as they finish
    (:class:`studies._common.StudyStages`) and ``resume`` reuses them (the same record)."""
    from studies._common import StudyStages
    wall0, cpu0 = time.perf_counter(), time.process_time()
    stages, files = None, []
    if out_dir is not None:
        stages = StudyStages(Path(out_dir) / "claim5", {"claim": 5, "quick": bool(quick)},
                             resume, parts.log)

    def staged(name, compute):
        return compute() if stages is None else stages.run(name, compute, files)
    basis = "13-dof set (w11 w21 w31 + 10 in-plane)" if quick else "case basis (29 dof)"
    parts.log(f"claim 5 on the {basis}: ω11 readings")
    readings = staged("readings", lambda: omega11_readings(quick))
    for name, rd in readings["readings"].items():
        parts.log(f"  ω11 {name}: {rd['omega11']:.4f} rad/s (runs at p_s = {rd['p_s']:g} Pa)")
    w11_ref = readings["readings"]["fluid-loaded"]["omega11"]
    parts.log("softening at 915 Pa: both load reference points, ζ = 0.01")
    soft = _with_specials(staged("softening", lambda: _stored_softening(softening(quick))))
    parts.log("sub-harmonic resonance search at U = 5 m/s, χ = 0.03, every ω11 reading")
    sub = staged("subharmonic", lambda: subharmonic(quick, readings))
    conv = staged("convergence", lambda: frequency_convergence(quick)) if not quick else {
        "levels": [], "labels": [f"mode {k + 1}" for k in range(5)],
        "reference": spectrum_915(readings), "converged": [None] * 5,
        "note": "--quick: the refinement (29, 37, 43, 53 dof; minutes of build each) is run "
                "only without --quick; 13-dof values in the casfsi column"}
    rows, sps = [], []
    for name, rd in readings["readings"].items():
        rows.append(claim_row(f"ω11, {name} (rad/s)", None, rd["omega11"], None,
                              f"runs at p_s = {rd['p_s']:g} Pa; the reference normalizes by ω11 "
                              "without stating which (the study's convention: fluid-loaded)"))
    for res in soft:
        pk = res.get("peak") or {}
        rows.append(claim_row(
            f"softening at 915 Pa, χ = {res['chi']:g}, x_ref = "
            f"{'0 (inlet)' if res['gradient_reference'] == 'inlet' else 'a/2 (mid-bay)'}: "
            "peak Ω/ω1",
            "softening (peak below ω1)", pk.get("Omega_over_omega1"), None,
            f"U = {U_SOFT:g} m/s, ζ = {res['zeta']:g}, ω1 = {res['omega1']:.3f} rad/s about the "
            f"state w1,1 = {res['w11_static_over_h']:.3f} h; peak A/h = "
            f"{pk.get('A_over_h', float('nan')):.3f}; "
            + (f"first fold at {res['first_fold_over_omega1']:.4f} ω1 (bends to lower Ω)"
               if res["bends_left"] else "no fold below ω1")
            + (", within the pre-deformation" if res["within_predeformation"] else
               ", beyond the pre-deformation (swings through the flat plate)")
            + f"; {len(res['special'])} special points (LP, PD, TR) between "
            + (f"{min(x['Omega_over_omega1'] for x in res['special']):.3f} and "
               f"{max(x['Omega_over_omega1'] for x in res['special']):.3f} ω1"
               if res["special"] else "none") + f"; FRC status {res.get('status')}; "
            f"{res['cpu_s']:.0f} s CPU; converged basis not run (too slow)"))
        for s in res["_special"]:
            sps.append(special_point(s.kind.value, s.point.params, w11_ref))
    for res in sub:
        c = res["condition"]
        rows.append(claim_row(
            f"sub-harmonic near Ω/ω11 = {res['ratio']:g}, ω11 {res['reading']}, x_ref = "
            f"{'0' if res['gradient_reference'] == 'inlet' else 'a/2'}: section period",
            "sub-harmonic internal resonance (period > 1)", res.get("period"), None,
            f"Ω = {res['Omega']:.3f} rad/s, U = {U_IR:g} m/s, χ = {CHI_IR:g}, p_s = "
            f"{res['p_s']:g} Pa, ζ = {res['zeta']:g}; A/h = "
            f"{res.get('A_over_h', float('nan')):.3f}, Ω/2 line "
            f"{res.get('line_half_over_h', 0):.1e} h, Ω/3 line "
            f"{res.get('line_third_over_h', 0):.1e} h; nearest condition {c['kind']} of mode "
            f"{c['mode']} (detuning {c['detuning']:+.3f}); CVODES, {res['cpu_s']:.1f} s CPU; "
            "converged basis not run"))
    for k, (lab, a, b) in enumerate(zip(conv["labels"], conv["reference"], conv["converged"])):
        rows.append(claim_row(f"ω{k + 1} about the 915 Pa state (rad/s), {lab}", None, a, b,
                              conv["note"]))
    verdict, explanation = verdict_of(soft, sub, quick)
    return claim_record(5, verdict, explanation, rows, sps, basis=basis, quick=bool(quick),
                        omega11_readings=readings["readings"], spectra=readings["spectra"],
                        convergence=conv,
                        timing={"wall_s": time.perf_counter() - wall0,
                                "cpu_s": time.process_time() - cpu0,
                                "softening_cpu_s": [r["cpu_s"] for r in soft],
                                "subharmonic_cpu_s": [r["cpu_s"] for r in sub]})


#: bases of the convergence check of the frequencies about the 915 Pa state (case overrides,
#: in order of refinement): the case (29 dof), its 37-dof in-plane refinement, then more w modes
def _convergence_sets():
    from studies.convergence import PLATE_SETS
    w5 = {"basis.w": [{"m": [1, 2, 3, 4, 5], "n": [1, 2, 3]}]}
    return [("case basis (29 dof)", {}), ("37 dof (in-plane refined)", PLATE_SETS["37"]),
            ("w m ≤ 5, n ≤ 3 + 37-dof in-plane", dict(PLATE_SETS["37"], **w5))]


def frequency_convergence(quick: bool, tol: float = 0.005, n: int = 5) -> dict:
    """The lowest ``n`` natural frequencies about the 915 Pa state (U = 0, quiescent; rad/s)
    on the bases of :func:`_convergence_sets`, refined until they move less than ``tol``
    (relative) from one basis to the next. ``reference``: the case basis; ``converged``: the
    last basis reached (None when the criterion was not met)."""
    levels = []
    for name, ov in _convergence_sets():
        c0 = time.process_time()
        case = casfsi.load_case(CASE, dict(ov, **{"pressure.gradient_load": True}))
        sp = spectrum(casfsi.System.from_case(case), 0.0, P_S, case.structure.h, n)
        levels.append({"basis": name, "n_dof": len(case.basis.coordinates), "omega": sp["omega"],
                       "w11_static_over_h": sp["w11_static_over_h"],
                       "cpu_s": time.process_time() - c0})
        parts.log(f"  915 Pa frequencies, {name}: "
                  + " ".join(f"{w:.3f}" for w in sp["omega"]) + " rad/s")
        if len(levels) > 1:
            a, b = np.array(levels[-2]["omega"]), np.array(levels[-1]["omega"])
            levels[-1]["max_change"] = float(np.max(np.abs(b / a - 1)))
            if levels[-1]["max_change"] < tol:
                break
    done = len(levels) > 1 and levels[-1].get("max_change", 1.0) < tol
    return {"levels": levels, "labels": [f"mode {k + 1}" for k in range(n)],
            "reference": levels[0]["omega"],
            "converged": levels[-1]["omega"] if done else [None] * n,
            "note": (f"converged: {levels[-1]['basis']} ({levels[-1]['n_dof']} dof), lowest "
                     f"{n} moved {100 * levels[-1]['max_change']:.2f} % from the previous basis"
                     if done else f"not converged to {100 * tol:g} % on the bases tried")}


def verdict_of(soft: list, sub: list, quick: bool = False) -> tuple:
    """(verdict, explanation) from the runs: which load reference point gives softening at
    every χ of the reference, which ω11 reading gives a sub-harmonic (PD) near the reference's
    Ω/ω11, and what is computed instead. "contradicted" needs the reference's basis (not
    ``quick``): on the 13-dof set a miss is "not confirmed"."""
    soft_by = {}
    for r in soft:
        soft_by.setdefault(r["gradient_reference"], []).append(r)
    softening_refs = [ref for ref, rs in soft_by.items()
                      if rs and all(r["softening"] for r in rs)]
    sub_found = [(r["reading"], r["ratio"], r["gradient_reference"]) for r in sub
                 if r["subharmonic"]]
    failed = [(r["reading"], r["ratio"], r["gradient_reference"]) for r in sub
              if r.get("status") not in (None, "ok") and r.get("period") is None
              and "message" in r]

    def peak(r):
        pk = r.get("peak") or {}
        ff = r.get("first_fold_over_omega1")
        return (f"χ = {r['chi']:g}: first fold at "
                + (f"{ff:.3f} ω1" if ff is not None else "none")
                + f", largest A/h = {pk.get('A_over_h', float('nan')):.2f} at Ω/ω1 = "
                f"{pk.get('Omega_over_omega1', float('nan')):.3f} against the pre-deformation "
                f"{abs(r['w11_static_over_h']):.2f} h")

    parts_ = []
    for ref, rs in soft_by.items():
        what = "x_ref = 0 (inlet, published)" if ref == "inlet" else "x_ref = a/2 (mid-bay)"
        parts_.append(f"softening at 915 Pa (bent to lower Ω, plate kept on its side) with "
                      f"{what}, ζ = {rs[0]['zeta']:g}: "
                      + ("yes" if ref in softening_refs else "no") + " ("
                      + "; ".join(peak(r) for r in rs) + ")")
    if sub_found:
        parts_.append("sub-harmonic response (a line of w1,1 at Ω/2 or Ω/3 above "
                      f"{SUBHARMONIC_LINE:g} h) found for "
                      + "; ".join(f"ω11 {a}, Ω/ω11 = {b:g}, x_ref {c}" for a, b, c in sub_found))
    else:
        parts_.append("no sub-harmonic response at Ω/ω11 = "
                      + ", ".join(f"{r:g}" for r in RATIOS_IR) + " for any ω11 reading "
                      "(in vacuo, fluid-loaded, pre-stressed at 915 Pa, at Ū) or load "
                      "reference point: the responses are period 1")
    if failed:
        parts_.append("integrations that failed: "
                      + "; ".join(f"ω11 {a}, {b:g}, {c}" for a, b, c in failed))
    every = sorted({a for a, _, c in sub_found
                    if all((a, r, c) in sub_found for r in RATIOS_IR)})
    if every:
        parts_.append("the reading that shows a sub-harmonic at every Ω/ω11 of the reference "
                      "(" + ", ".join(f"{r:g}" for r in RATIOS_IR) + "): ω11 " + ", ".join(every))
    if softening_refs and sub_found:
        verdict = "confirmed"
    elif not softening_refs and not sub_found and not quick:
        verdict = "contradicted"
    else:
        verdict = "not confirmed"
    return verdict, ". ".join(parts_) + "."
