"""Convergence: how the key results move as the bases of the reference cases are refined
(docs/physics.md §3.4, "the reference results belong to their truncations").

1. **Plate frequencies** (case ``plate-pulsatile``, quiescent water) for w bases m = 1..M,
   n = 1..N_n, against the closed form ω_mn/√(1 + ρ_f g_mn/(ρh)) (physics.md §4.2): the quiescent w
   modes are uncoupled, so every truncation gives them exactly.
2. **Plate divergence speed** in steady flow vs the number M of w half-waves along the flow
   (n = 1), for both ``fluid.potential`` options: U_div² = the smallest positive root of
   det(K0 − U² K1), K(U) from the System's Jacobian at q = 0. ``exact``: V_F is diagonal, U_div
   is the single-mode value for every M. ``galerkin`` (reference): the one-bay projection is
   truncated at M_Φ = M, there is no divergence for M = 1 (β_11 = 0), and U_div decreases with M
   to a limit (Richardson from M, 2M, 4M) that stays far above the exact value (physics.md §4.2).
3. **Shell frequencies** of the pressurized shell cases as the m-lists grow (``refine_case``
   ×1, 2, 3, 4, parity kept), on the axisymmetric + n = 2 driven-family part of each case (at
   the axisymmetric static state the linearized n = 2 modes couple with n = 2 only, so the case's
   n = 2 frequencies are those of this part), with the rotational end springs k_r of the case
   (10² N/rad), k_r → 0 and k_r large: the sine series reaches a clamped slope slowly.
4. **A fold of a frequency response** vs basis: the plate in quiescent water under a uniform
   harmonic pressure p(t) = a_p cos Ωt (case overrides ``pressure.a_p = [0]``, ``b_p = [0]``;
   in-plane coordinates condensed quasi-statically): the hardening principal resonance of w1,1
   and its upper fold (LP, the jump-down Ω), for the 13-, 29-, 37-dof sets of physics §3.2 and the
   case's in-plane sets refined ×2.

Run: ``python -m studies.convergence [--quick] --json PATH --out-dir DIR`` or
``casfsi study convergence --quick``; ``--case NAME --factors 1,2,3`` refines any case's whole
basis (frequency step only). Quick: M ≤ 8, one shell case with ×1, ×2 and k_r = 10⁴, the fold
for 13 and 29 dof (ntst = 20); full: M ≤ 24 (Richardson on 6, 12, 24), both shell cases ×1–4
(shell-isotropic ×1–2), k_r ∈ {10⁻², 10⁴} ×1–3, the fold for 13, 29, 37 dof (ntst = 30).
Every table (JSON), branch (.npz) and figure (PNG) goes to ``out_dir`` as soon as it is computed.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

import casfsi
from studies._common import (StudyStages, add_resume_argument, pyplot, save_figure, save_json,
                             study_parser, write_summary)
from studies._plate_closed_forms import divergence_single_mode, omega_water

DEFAULT_OUT_DIR = Path("out/studies/convergence")
PLATE = "plate-pulsatile"

#: The plate sets of physics §3.2 as case overrides: 13 dof (w11 w21 w31; u21 u41 u61 u81; v12 v14
#: v16 v18 v22 v34), the case (29 dof), 37 dof (the 29 plus u62 u63 u64 u83, v26 v28 v36 v46).
PLATE_SETS = {
    "13": {"basis.w": [{"m": [1, 2, 3], "n": [1]}],
           "basis.u": [{"m": [2, 4, 6, 8], "n": [1]}],
           "basis.v": [{"m": [1], "n": [2, 4, 6, 8]}, {"m": [2], "n": [2]},
                       {"m": [3], "n": [4]}]},
    "29": {},
    "37": {"basis.u": [{"m": [2, 4], "n": [1, 2, 3, 4]}, {"m": [6], "n": [1, 2, 3, 4]},
                       {"m": [8], "n": [1, 3]}],
           "basis.v": [{"m": [1], "n": [2, 4, 6, 8]}, {"m": [2, 3, 4], "n": [2, 4]},
                       {"m": [2], "n": [6, 8]}, {"m": [3, 4], "n": [6]}]},
}


@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    plate_freq_bases : (M, N_n) w bases m = 1..M, n = 1..N_n of step 1
    plate_M : numbers of w half-waves along the flow (n = 1) of step 2
    richardson : three M in ratio 1:2:4 for the galerkin limit (all in ``plate_M``)
    shell_cases : {case name: refinement factors} of step 3
    kr_values : k_rot (N/rad) of the k_r trend on the first shell case, with ``kr_factors``
    fold_sets : plate sets of step 4 (keys of ``PLATE_SETS``, or "29x2": in-plane ×2)
    fold_amplitude : a_p of the uniform harmonic pressure, Pa (≈ 1 h at the fold)
    fold_omega : Ω range of the frequency response, units of ω11 (from, to; upward)
    ntst, ncol : collocation mesh of step 4
    shell_part : refine the axisymmetric + n = 2 driven part of each shell case (exact for
        the n = 2 frequencies of the reference shells); False refines the whole case (any case)
    """
    plate_freq_bases: tuple = ((1, 1), (3, 1), (3, 3), (6, 3), (9, 5))
    plate_M: tuple = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24)
    richardson: tuple = (6, 12, 24)
    shell_cases: tuple = (("shell-isotropic-quiescent", (1, 2, 3, 4)),
                          ("shell-isotropic", (1, 2)))
    kr_values: tuple = (1e-2, 1e4)
    kr_factors: tuple = (1, 2, 3)
    fold_sets: tuple = ("13", "29", "37")
    fold_amplitude: float = 10.0
    fold_omega: tuple = (0.7, 1.6)
    ntst: int = 30
    ncol: int = 4
    max_steps: int = 600
    shell_part: bool = True

    def __post_init__(self):
        r = self.richardson
        if r and (len(r) != 3 or r[1] != 2 * r[0] or r[2] != 2 * r[1]
                  or not set(r) <= set(self.plate_M)):
            raise ValueError(f"richardson must be M, 2M, 4M within plate_M, got {r}")
        if not self.fold_omega[1] > self.fold_omega[0] > 0:
            raise ValueError(f"fold_omega must be (from, to) with to > from > 0, got "
                             f"{self.fold_omega}")


QUICK = StudySettings(plate_freq_bases=((1, 1), (3, 3)), plate_M=(1, 2, 3, 4, 6, 8),
                      richardson=(2, 4, 8), ntst=20,
                      shell_cases=(("shell-isotropic-quiescent", (1, 2)),),
                      kr_values=(1e4,), kr_factors=(1, 2), fold_sets=("13", "29"))


def log(msg: str) -> None:
    print(f"[convergence] {msg}", flush=True)



def _rel(a, b):
    return None if a is None or b is None or b == 0 else (a - b) / abs(b)


# ====================================================================== plate: steps 1, 2
def plate_w_case(M: int, n_max: int = 1, potential: str | None = None):
    """The plate case with w m = 1..M, n = 1..n_max and one u and one v coordinate (at q = 0
    the in-plane coordinates decouple from w: they do not enter frequencies or divergence)."""
    ov = {"basis.w": [{"m": list(range(1, M + 1)), "n": list(range(1, n_max + 1))}],
          "basis.u": [{"m": [2], "n": [1]}], "basis.v": [{"m": [1], "n": [2]}]}
    if potential:
        ov["fluid.potential"] = potential
    return casfsi.load_case(PLATE, ov)


def linear_stiffness(system, U: float) -> np.ndarray:
    """K(U) = −M ∂q̈/∂q at q = 0, steady flow U (N/m), from the System's Jacobian."""
    N = system.n_states // 2
    J = system.dfdx(0.0, np.zeros(2 * N), system.params({"flow.U": U, "flow.ratio": 0.0}))
    return -system.equations.M @ J[N:, :N]


def divergence_speed(system) -> float | None:
    """Smallest U > 0 with det(K0 − U² K1) = 0, K0 = K(0), K1 = K(0) − K(1) (V_F ∝ U²); None
    when no real positive root exists (no divergence)."""
    K0 = linear_stiffness(system, 0.0)
    K1 = K0 - linear_stiffness(system, 1.0)
    lam = scipy.linalg.eigvals(K0, K1)
    lam = lam[np.isfinite(lam)]
    ok = lam.real[(lam.real > 0) & (np.abs(lam.imag) < 1e-9 * np.abs(lam.real))]
    return float(math.sqrt(ok.min())) if ok.size else None


def plate_frequencies(st: StudySettings, out_dir: Path, files: list) -> dict:
    from casfsi.model.lagrange import system_from_case
    from casfsi.analysis.convergence import frequencies_by_label
    from casfsi.analysis.modes import run_modes
    log("step 1: plate frequencies in quiescent water vs the w basis (closed form exact)")
    rows = []
    for M, nn in st.plate_freq_bases:
        case = plate_w_case(M, nn)
        s = system_from_case(case, compile=False)
        om = frequencies_by_label(run_modes(s, None, "quiescent", None)["modes"])
        f = {lab: om[lab] / (2 * math.pi) for lab in ("w1,1", "w2,1", "w1,2") if lab in om}
        err = max(abs(om[lab] / omega_water(case, int(lab[1]), int(lab[3])) - 1)
                  for lab in om if lab.startswith("w"))
        rows.append({"M": M, "n_max": nn, "n_w": M * nn, "f_hz": f,
                     "max_rel_error_closed_form": err})
        log(f"  w m ≤ {M}, n ≤ {nn} ({M * nn} w): " + ", ".join(
            f"{k} {v:.5f} Hz" for k, v in f.items()) + f"; max |rel. error| {err:.1e}")
    out = {"rows": rows}
    save_json(out, out_dir / "plate_frequencies.json", files, log)
    return out


def richardson(Ms, Us) -> dict:
    """Limit of U(M) = U∞ + c M^−p from three values at M, 2M, 4M."""
    u1, u2, u4 = Us
    d1, d2 = u1 - u2, u2 - u4
    if d1 == 0 or d2 == 0 or d1 * d2 < 0:
        return {"M": list(Ms), "order": None, "limit": u4}
    p = math.log2(d1 / d2)
    return {"M": list(Ms), "order": p, "limit": u4 - d2 / (2 ** p - 1)}


def plate_divergence(st: StudySettings, out_dir: Path, files: list) -> dict:
    from casfsi.model.lagrange import system_from_case
    log("step 2: plate divergence speed vs the number M of w half-waves, both potentials")
    out = {}
    for pot in ("galerkin", "exact"):
        rows = []
        for M in st.plate_M:
            case = plate_w_case(M, 1, pot)
            s = system_from_case(case, compile=False)
            U = divergence_speed(s)
            single = divergence_single_mode(case)
            rows.append({"M": M, "U_div": U, "single_mode_w11": single["U"],
                         "single_mode_other": single["U_exact" if pot == "galerkin"
                                                     else "U_galerkin"]})
            log(f"  {pot:8s} M = {M:2d}: U_div = " + ("none (no divergence)" if U is None
                                                      else f"{U:.6f} m/s"))
        out[pot] = {"rows": rows}
    gal = {r["M"]: r["U_div"] for r in out["galerkin"]["rows"]}
    if st.richardson:
        out["galerkin"]["richardson"] = richardson(st.richardson, [gal[m] for m in st.richardson])
    ex = out["exact"]["rows"][-1]["U_div"]
    lim = out["galerkin"].get("richardson", {}).get("limit")
    out["galerkin_limit_over_exact"] = lim / ex if lim and ex else None
    out["case_M3_over_exact"] = gal.get(3) / ex if gal.get(3) and ex else None
    out["case_M3_over_galerkin_limit"] = gal.get(3) / lim if gal.get(3) and lim else None
    log(f"  galerkin limit (Richardson on M = {st.richardson}): "
        f"{_f(lim)} m/s = {_f(out['galerkin_limit_over_exact'])} × exact {ex:.6f} m/s; "
        f"the reference M = 3: {_f(out['case_M3_over_galerkin_limit'])} × its limit")
    save_json(out, out_dir / "plate_divergence.json", files, log)
    _divergence_figure(out, out_dir / "plate_divergence.png", files)
    return out


def _f(v, fmt=".5g"):
    return "—" if v is None else format(v, fmt)


# ====================================================================== shells: step 3
def n2_part(case):
    """``case`` restricted to its axisymmetric and n = 2 driven-family groups."""
    raw = copy.deepcopy(case.raw["basis"])
    ov = {f"basis.{fld}": [g for g in raw.get(fld, [])
                           if list(g["n"]) == [0] or (list(g["n"]) == [2]
                                                      and g.get("family") == "c")]
          for fld in ("u", "v", "w")}
    return case.with_overrides(ov)


def shell_levels(case, factors, label: str) -> dict:
    """:func:`casfsi.analysis.convergence.convergence_study` with timing and progress output;
    frequencies in Hz by label, relative changes to the previous and the finest level."""
    from casfsi.analysis.convergence import convergence_study
    t0 = time.perf_counter()
    res = convergence_study(case, factors=factors, n_modes=8, compile=False)
    res["wall_s"] = time.perf_counter() - t0
    res["label"] = label
    res["f_hz"] = {lab: [None if w is None else w / (2 * math.pi) for w in vals]
                   for lab, vals in res["table"].items()}
    dofs = [lv["n_coordinates"] for lv in res["levels"]]
    log(f"  {label}: dof {dofs} ({res['wall_s']:.0f} s)")
    for lab, vals in res["f_hz"].items():
        ch = res["relative_change"][lab]["to_finest"]
        log(f"    {lab:8s} " + "  ".join(_f(v, "9.3f") for v in vals) + "   Hz; to finest "
            + " ".join(_f(100 * c if c is not None else None, "+.2f") + "%" for c in ch))
    return res


def shell_frequencies(st: StudySettings, out_dir: Path, files: list) -> dict:
    log("step 3: frequencies vs the m-lists" + (" (axisymmetric + n = 2 part of each case)"
                                                 if st.shell_part else " (whole case)"))
    out = {"cases": {}, "kr": []}
    for name, factors in st.shell_cases:
        case = casfsi.load_case(name)
        case = n2_part(case) if st.shell_part else case
        out["cases"][name] = shell_levels(case, factors, f"{name}, k_r = {case.structure.k_rot:g}")
        save_json(out, out_dir / "shell_frequencies.json", files, log)
    if st.kr_values and st.shell_cases:
        name = st.shell_cases[0][0]
        for kr in st.kr_values:
            case = casfsi.load_case(name, {"structure.k_rot": float(kr)})
            case = n2_part(case) if st.shell_part else case
            res = shell_levels(case, st.kr_factors, f"{name}, k_r = {kr:g}")
            res["k_rot"] = kr
            out["kr"].append(res)
            save_json(out, out_dir / "shell_frequencies.json", files, log)
    _shell_figure(out, out_dir / "shell_frequencies.png", files)
    return out


# ====================================================================== fold: step 4
def fold_case(key: str):
    """Plate case of step 4: set ``key`` of ``PLATE_SETS`` ("29x2": the case with the u, v
    m-lists refined ×2), uniform harmonic pressure, no gradient load, U = 0."""
    from casfsi.analysis.convergence import refine_case
    ov = {"pressure.a_p": [0.0], "pressure.b_p": [0.0], "pressure.gradient_load": False}
    if key == "29x2":
        return refine_case(casfsi.load_case(PLATE, ov), 2, fields=("u", "v"))
    return casfsi.load_case(PLATE, dict(PLATE_SETS[key], **ov))


def response_fold(key: str, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Frequency response of w1,1 to p(t) = a_p cos Ωt from Ω = fold_omega[0] ω11 upward,
    stopped at the first fold (the upper one of a hardening resonance)."""
    from casfsi.continuation import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    t0 = time.perf_counter()
    case = fold_case(key)
    red = casfsi.System.from_case(case, inplane="quasi-static")
    n_dof = len(case.basis.coordinates)
    w11 = omega_water(case, 1, 1)
    om0, om1 = (f * w11 for f in st.fold_omega)
    sett = ContinuationSettings(ds=0.02, ds_max=0.1, max_steps=st.max_steps, detect={"LP"},
                                stop_at={"LP"}, progress=True, progress_every=100)
    a = st.fold_amplitude
    ramp = ContinuationSettings(ds=a / 20, ds_max=a / 5, max_steps=200, detect=frozenset(),
                                lam_min=-a, lam_max=a)
    p = red.params({"flow.Omega": om0, "flow.U": 0.0})
    fr = frequency_response(red, om0, om1, amplitude_param="pressure.a_p[1]", amplitude=a,
                            ntst=st.ntst, ncol=st.ncol, settings=sett, ramp_settings=ramp,
                            params=p)
    h = case.structure.h
    out = {"set": key, "n_dof": n_dof, "n_w": red.n_states // 2, "omega11": w11,
           "wall_s": None, "status": None, "fold": None}
    br = fr.branch
    if br is None:
        out["status"] = f"ramp failed: {fr.ramp.status}"
        return out
    path = br.save(out_dir / f"fold_{key}.npz")
    files.append(str(path))
    out["status"] = br.status
    lps = br.of_kind("LP")
    if lps:
        pt = lps[0].point
        out["fold"] = {"Omega": float(pt.lam), "Omega_over_omega11": float(pt.lam / w11),
                       "w11_over_h": float(pt.record["amplitude"]["w1,1"] / h)}
    out["curve"] = {"Omega_over_omega11": [float(q.lam / w11) for q in br.points],
                    "w11_over_h": [float(q.record["amplitude"]["w1,1"] / h)
                                   for q in br.points]}
    out["wall_s"] = time.perf_counter() - t0
    fo = out["fold"]
    log(f"  {key:5s} ({n_dof} dof, {out['n_w']} w): " + (
        f"fold at Ω/ω11 = {fo['Omega_over_omega11']:.6f}, w1,1/h = {fo['w11_over_h']:.5f}"
        if fo else f"no fold ({br.status})") + f" ({out['wall_s']:.0f} s)")
    return out


def response_folds(st: StudySettings, out_dir: Path, files: list) -> dict:
    log(f"step 4: fold of the plate's principal resonance under a_p = {st.fold_amplitude:g} Pa "
        f"vs the basis")
    rows = []
    for key in st.fold_sets:
        rows.append(response_fold(key, st, out_dir, files))
        save_json({"rows": rows}, out_dir / "folds.json", files, log)
    ref = next((r["fold"] for r in rows if r["set"] == "29" and r["fold"]), None)
    for r in rows:
        if r["fold"] and ref:
            r["fold"]["change_to_case"] = _rel(r["fold"]["Omega"], ref["Omega"])
    out = {"rows": rows, "amplitude_Pa": st.fold_amplitude}
    save_json(out, out_dir / "folds.json", files, log)
    _fold_figure(out, out_dir / "fold_vs_basis.png", files)
    return out


# ====================================================================== figures


def _divergence_figure(out, path, files):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    for pot, mk in (("galerkin", "o-"), ("exact", "s-")):
        rows = [r for r in out[pot]["rows"] if r["U_div"] is not None]
        ax.plot([r["M"] for r in rows], [r["U_div"] for r in rows], mk, ms=4,
                label=f"{pot} potential" + (" (reference)" if pot == "galerkin" else ""))
    rich = out["galerkin"].get("richardson")
    if rich and rich.get("limit"):
        ax.axhline(rich["limit"], color="tab:blue", ls=":", lw=1,
                   label=f"galerkin limit (Richardson) {rich['limit']:.4f} m/s")
    none = [r["M"] for r in out["galerkin"]["rows"] if r["U_div"] is None]
    if none:
        ax.annotate(f"galerkin M = {none[0]}: no divergence (β11 = 0)", xy=(0.35, 0.9),
                    xycoords="axes fraction", fontsize=8)
    ax.axvline(3, color="k", ls="--", lw=0.8, label="reference truncation (M = 3)")
    ax.set_xlabel("M: w half-waves along the flow (n = 1)")
    ax.set_ylabel("divergence speed U_div (m/s)")
    ax.set_title("plate-pulsatile: divergence vs basis; galerkin does not converge to exact",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    save_figure(fig, path, files, log)


def _shell_figure(out, path, files):
    plt = pyplot()
    series = list(out["cases"].values()) + out["kr"]
    ncol = min(2, len(series))
    nrow = -(-len(series) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, 4.0 * nrow), squeeze=False)
    labels = sorted({lab for res in series for lab in res["f_hz"]})
    colors = {lab: plt.cm.tab10(k % 10) for k, lab in enumerate(labels)}
    for ax, res in zip(axes.ravel(), series):
        dofs = [lv["n_coordinates"] for lv in res["levels"]]
        for lab, vals in res["f_hz"].items():
            if vals[0]:
                ax.plot(dofs, [100 * (v / vals[0] - 1) if v else np.nan for v in vals], "o-",
                        ms=3, color=colors[lab], label=f"{lab} ({vals[0]:.1f} Hz)")
        ax.set_xlabel("coordinates (first point: the case's m-lists)")
        ax.set_ylabel("f / f(case m-lists) − 1  (%)")
        ax.set_title(res["label"], fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    for ax in axes.ravel()[len(series):]:
        ax.axis("off")
    fig.suptitle("shell frequencies as the m-lists are refined (×1, ×2, ...; parity kept)",
                 fontsize=10)
    save_figure(fig, path, files, log)


def _fold_figure(out, path, files):
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.2))
    for r in out["rows"]:
        if r.get("curve"):
            ax.plot(r["curve"]["Omega_over_omega11"], r["curve"]["w11_over_h"], "-", lw=1.2,
                    label=f"{r['set']} ({r['n_dof']} dof)")
        if r["fold"]:
            ax.plot(r["fold"]["Omega_over_omega11"], r["fold"]["w11_over_h"], "k^", ms=5)
    ax.set_xlabel("Ω / ω11")
    ax.set_ylabel("max |w1,1| / h over the period")
    ax.set_title(f"principal resonance of w1,1, a_p = {out['amplitude_Pa']:g} Pa, followed "
                 "upward to its fold ▲", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    rows = [r for r in out["rows"] if r["fold"]]
    bx.plot(range(len(rows)), [r["fold"]["Omega_over_omega11"] for r in rows], "o-",
            color="tab:blue")
    lo = min(r["fold"]["Omega_over_omega11"] for r in rows) if rows else 1.0
    hi = max(r["fold"]["Omega_over_omega11"] for r in rows) if rows else 1.0
    bx.set_ylim(lo - 0.3 * (hi - lo + 1e-3), hi + 0.3 * (hi - lo + 1e-3))
    for k, r in enumerate(rows):
        ch = r["fold"].get("change_to_case")
        bx.annotate(f"{r['fold']['Omega_over_omega11']:.6f}"
                    + ("" if ch is None else f"\n{100 * ch:+.2g} %"),
                    (k, r["fold"]["Omega_over_omega11"]), textcoords="offset points",
                    xytext=(0, 8), ha="center", fontsize=8)
    bx.margins(x=0.2)
    bx.set_xticks(range(len(rows)), [f"{r['set']}\n{r['n_dof']} dof" for r in rows])
    bx.set_ylabel("fold Ω / ω11")
    bx.set_title("fold vs basis (change to the 29-dof case)", fontsize=10)
    save_figure(fig, path, files, log)


# ====================================================================== run
def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, settings: StudySettings | None = None,
        steps=("plate_frequencies", "plate_divergence", "shell_frequencies", "folds"),
        resume: bool = False) -> dict:
    """Run the study (the named ``steps``); returns the JSON summary (docs/architecture.md schema plus
    study keys). Each step is stored in ``out_dir/stages``; ``resume`` reuses those of the
    same settings (:class:`studies._common.StudyStages`)."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    t0 = time.perf_counter()
    case = casfsi.load_case(PLATE)
    system = casfsi.System.from_case(case)
    build_s = time.perf_counter() - t0
    log(f"{'quick' if quick else 'full'} run; steps {', '.join(steps)}")
    res, timing = {}, {}
    funcs = {"plate_frequencies": plate_frequencies, "plate_divergence": plate_divergence,
             "shell_frequencies": shell_frequencies, "folds": response_folds}
    stages = StudyStages(out_dir, {"study": "convergence", "settings": st}, resume, log)
    for name in steps:
        t1 = time.perf_counter()
        res[name] = stages.run(name, lambda: funcs[name](st, out_dir, files), files)
        timing[name] = time.perf_counter() - t1
        log(f"  {name}: {timing[name]:.1f} s")
    folds = res.get("folds", {}).get("rows", [])
    main = next((r for r in folds if r["set"] == "29" and r.get("curve")), None)
    specials = [{"kind": "LP", "index": len(r["curve"]["Omega_over_omega11"]) - 1,
                 "branch": f"fold_{r['set']}", "params": {"flow.Omega": r["fold"]["Omega"]},
                 "amplitude": {"w1,1": r["fold"]["w11_over_h"] * case.structure.h}}
                for r in folds if r["fold"]]
    cpu = time.process_time() - cpu0
    summary = {
        "case": case.name, "study": "convergence", "quick": bool(quick),
        "parameters": dict(zip(system.param_names, map(float, system.defaults))),
        "n_states": system.n_states,
        "timing": {"build_s": build_s, "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                   "steps": sum(len(r["curve"]["Omega_over_omega11"]) for r in folds
                                if r.get("curve")) or None,
                   "cpu_per_step_s": None, "per_step_of_study_s": timing},
        "special_points": specials,
        "branch": None if main is None else {
            "params": {"flow.Omega": [x * main["omega11"]
                                      for x in main["curve"]["Omega_over_omega11"]]},
            "amplitude": {"w1,1": [a * case.structure.h for a in main["curve"]["w11_over_h"]]},
            "stable": []},
        "settings": dataclasses.asdict(st),
        **res,
        "files": files,
    }
    if summary["timing"]["steps"]:
        summary["timing"]["cpu_per_step_s"] = cpu / summary["timing"]["steps"]
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="small bases, fewer levels", out_dir=DEFAULT_OUT_DIR,
                      outputs="tables, branches and figures")
    ap.add_argument("--steps", default=None,
                    help="comma-separated subset of plate_frequencies, plate_divergence, "
                         "shell_frequencies, folds")
    ap.add_argument("--case", default=None, metavar="NAME_OR_PATH",
                    help="refine this case's m-lists (whole basis) instead of the reference "
                         "shells; runs the frequency step only (docs/physics.md §3.4: any case)")
    ap.add_argument("--factors", default="1,2", help="refinement factors with --case (1,2)")
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    kw = {"steps": tuple(args.steps.split(","))} if args.steps else {}
    if args.case:
        factors = tuple(float(f) if "." in f else int(f) for f in args.factors.split(","))
        kw = {"steps": ("shell_frequencies",), "settings": dataclasses.replace(
            QUICK if args.quick else StudySettings(), shell_cases=((args.case, factors),),
            kr_values=(), shell_part=False)}
    out = run(quick=args.quick, out_dir=args.out_dir, resume=args.resume, **kw)
    write_summary(out, args.json, args.out_dir, "convergence", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
