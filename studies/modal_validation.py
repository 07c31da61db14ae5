"""Modal validation: the pressurized, pre-loaded, crimped Dacron graft against its modal test
(case ``dacron-modal``, docs/physics.md §8.4, thesis ch. 7).

The 22-dof axisymmetric model of the reference (u, w with m = 1–7, 9, 11, 124, 372, n = 0;
immovable ends without springs, u free at the ends; crimp w0 = A0 sin(124πx/L), A0 = 0.2515 mm;
pre-load N_x^s = 59.6 N/m; 100 mmHg; blood analog inside, quiescent). For each variant the
nonlinear static state under the mean loads is reached by continuation from the unloaded state
and the frequencies follow from K_T φ = ω² M φ with the fluid added mass
(:func:`casfsi.analysis.modes.run_modes`, docs/physics.md §8.1–8.2). In this order:

1. **Modal table** against the measured frequencies of (1,0), (2,0), (3,0) and, with an
   extension basis carrying n = 2 (u, v, w, driven family), (1,2), (2,2); errors in %.
2. **Decomposition**: the unloaded perfect tube (checked against the closed 2×2 form of each m),
   then + crimp, + pre-load, + pressure (= the case): what each ingredient does to each mode.
3. **Sensitivities**: frequency vs pressure (0 → 1.5 × 100 mmHg), vs pre-load (0 → 2 × case),
   vs crimp amplitude (0 → case), vs basis size (m-lists refined ×2, ×3; crimp harmonics and
   side bands), and the n = 2 modes vs the shear modulus G (``material.G`` = Huber, Open point
   2); normalized sensitivities (x/f) ∂f/∂x at the case values by central differences.
4. **Model variants** (what the reference model leaves open): ends axially held
   (``structure.axial_end`` = penalty, docs/physics.md §1.5) instead of free, the û correction on
   (Open point 1), the pre-load acting on w only (``structure.preload_form``, Open point 11).

Run: ``python -m studies.modal_validation [--quick] --json PATH --out-dir DIR`` or
``casfsi study modal_validation --quick``. Quick: fewer sweep points, basis refined ×2 only, the
n = 2 extension with m = 1–3; full: dense sweeps, ×2 and ×3, crimp side bands, n = 2 with
m = 1–5. Every sweep (JSON) and figure (PNG) goes to ``out_dir`` as soon as it is computed.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import casfsi
from studies._common import (StudyStages, add_resume_argument, pyplot, save_figure, save_json,
                             study_parser, write_summary)

DEFAULT_OUT_DIR = Path("out/studies/modal_validation")
CASE = "dacron-modal"
MMHG = 133.322387415          # Pa per mmHg

MEASURED_FILE = Path(casfsi.__file__).parent / "data" / "dacron_modal_measured.toml"


def measured_modes(path=MEASURED_FILE) -> dict:
    """The modal test of the graft (physics.md §8.4, ``casfsi/data/dacron_modal_measured.toml``):
    {model label: (frequency Hz, damping ratio %)}; n ≥ 1 labels get the driven family "c"
    of the model (the test cannot tell the families apart)."""
    import tomllib
    data = tomllib.loads(Path(path).read_text())
    out = {}
    for mode in data["mode"]:
        lab = mode["label"]
        if not lab.endswith(",0") and lab.count(",") == 1:
            lab += ",c"
        out[lab] = (float(mode["f_hz"]), round(100.0 * float(mode["zeta"]), 10))
    return out


#: label of the model coordinate that dominates the mode -> (frequency Hz, damping ratio %)
MEASURED = measured_modes()
#: Axisymmetric modes followed through the sweeps (u1,0: the axial mode of the free ends).
TRACKED = ("w1,0", "w2,0", "u1,0", "w3,0")
N2_TRACKED = ("w1,2,c", "w2,2,c")


@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    pressure_mmhg : transmural pressures of the pressure sweep, mmHg
    preload_factors : pre-load sweep, multiples of the case ``structure.preload_Nx``
    crimp_factors : crimp sweep, multiples of the case imperfection amplitude
    basis_factors : refinement factors of the m-lists (1 = the case; ``refine_case``)
    crimp_sidebands : also add the crimp harmonic m = 248 and the side bands m = 124 ± 1, 3, …
    n2_m : m-list of the n = 2 extension groups (u, v, w, family c)
    G_factors : shear modulus sweep (n = 2 extension), multiples of the Huber value
    fd_rel : relative step of the central differences of the normalized sensitivities
    penalties : ``structure.k_penalty`` values of the axially held variant, N/m²
    """
    pressure_mmhg: tuple = tuple(np.linspace(0.0, 150.0, 16))
    preload_factors: tuple = tuple(np.linspace(0.0, 2.0, 11))
    crimp_factors: tuple = tuple(np.linspace(0.0, 1.0, 11))
    basis_factors: tuple = (1, 2, 3)
    crimp_sidebands: bool = True
    n2_m: tuple = (1, 2, 3, 4, 5)
    G_factors: tuple = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0)
    fd_rel: float = 0.01
    penalties: tuple = (1e5, 1e6, 1e7)

    def __post_init__(self):
        if 1 not in self.basis_factors:
            raise ValueError(f"basis_factors must contain 1 (the case), got {self.basis_factors}")
        if not 0 < self.fd_rel < 0.5:
            raise ValueError(f"fd_rel must be in (0, 0.5), got {self.fd_rel}")


QUICK = StudySettings(pressure_mmhg=(0.0, 50.0, 90.0, 100.0, 110.0, 150.0),
                      preload_factors=(0.0, 0.5, 1.0, 2.0), crimp_factors=(0.0, 0.5, 1.0),
                      basis_factors=(1, 2), crimp_sidebands=False, n2_m=(1, 2, 3),
                      G_factors=(0.5, 1.0, 2.0), penalties=(1e6,))


def log(msg: str) -> None:
    print(f"[modal_validation] {msg}", flush=True)


# ====================================================================== building blocks
def build(overrides: dict | None = None, model: str | None = None):
    """(case, System) of ``model`` (default the case) with ``overrides``; the System is not
    compiled (these 22–50-dof models evaluate in memory in well under a second)."""
    from casfsi.model.lagrange import system_from_case
    case = casfsi.load_case(model or CASE, overrides or None)
    if case.structure.kind != "shell":
        raise ValueError(f"{case.name}: this study needs a shell case")
    return case, system_from_case(case, compile=False)


def frequencies(system, p: dict | None = None) -> dict:
    """Static state and modes of ``system`` at the parameters ``p`` (names -> values).

    Returns ``{"f_hz": {label: f}, "modes": [...], "static": {...}}`` with the frequency of
    the lowest mode of each dominant label (Hz); ``f_hz`` is empty when the static state was
    not reached (a fold or branch point before the full load is then in ``static``).
    """
    from casfsi.analysis.modes import run_modes
    pv = system.params(p) if p else None
    res = run_modes(system, pv, "quiescent", None)
    f = {}
    for m in res["modes"]:
        f.setdefault(m["dominant"], m["f_hz"])
    return {"f_hz": f, "modes": res["modes"], "static": res["static"]}


def error_percent(f_model: float | None, f_measured: float) -> float | None:
    """100 (f_model − f_measured)/f_measured, %."""
    return None if f_model is None else 100.0 * (f_model - f_measured) / f_measured


def n2_overrides(case, ms) -> dict:
    """Basis overrides adding the n = 2 driven family (u, w cos 2θ, v sin 2θ) with m in ``ms``
    to the axisymmetric groups of ``case``."""
    raw = case.raw["basis"]
    group = {"m": [int(m) for m in ms], "n": [2], "family": "c"}
    return {"basis.w": list(raw.get("w", [])) + [dict(group)],
            "basis.u": list(raw.get("u", [])) + [dict(group)],
            "basis.v": list(raw.get("v", [])) + [dict(group)]}


def sideband_overrides(case) -> dict:
    """Basis overrides adding the crimp harmonic m = 2·124 and the side bands 124 ± 1, 3, 5
    (the static state under the crimp carries m = 124 and its harmonics; a mode m couples to
    124 ± m) to every axisymmetric group of ``case``."""
    mc = case.imperfection.w0[0].m
    extra = [2 * mc] + [mc + d for d in (-5, -3, -1, 1, 3, 5)]
    out = {}
    for fld in ("u", "w"):
        groups = [dict(g) for g in case.raw["basis"].get(fld, [])]
        for g in groups:
            g["m"] = sorted(set(g["m"]) | set(extra))
        out[f"basis.{fld}"] = groups
    return out


def crimp_overrides(case, factor: float) -> dict:
    """The imperfection of ``case`` with every amplitude × ``factor``."""
    terms = [dict(t) for t in case.raw["imperfection"]["w0"]]
    for t in terms:
        t["amplitude"] = float(t["amplitude"]) * factor
    return {"imperfection.w0": terms}



# ====================================================================== step 1
def modal_table(case, system, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Frequencies of the case and of the n = 2 extension against the measured ones."""
    log(f"step 1: modal table ({system.n_states // 2} dof, static state then eigenproblem)")
    base = frequencies(system)
    c2, s2 = build(n2_overrides(case, st.n2_m))
    ext = frequencies(s2)
    rows = []
    for lab, (fm, zm) in MEASURED.items():
        src, n_dof = (base, system.n_states // 2) if lab.endswith(",0") else \
            (ext, s2.n_states // 2)
        f = src["f_hz"].get(lab)
        rows.append({"label": lab, "mode": _mode_name(lab), "f_measured_hz": fm,
                     "zeta_measured_percent": zm, "f_model_hz": f,
                     "error_percent": error_percent(f, fm), "n_dof": n_dof,
                     "basis": "case" if lab.endswith(",0") else "case + n = 2 extension"})
    unmeasured = [{"label": lab, "f_model_hz": f} for lab, f in base["f_hz"].items()
                  if lab not in MEASURED and f < max(r[0] for r in MEASURED.values())]
    order = [m["dominant"] for m in base["modes"][:4]]
    log(f"  static state: {base['static']['status']}, max |w|/h = "
        f"{base['static']['max_w_over_h']:.4f}")
    log(f"  {'mode':8s} {'measured':>9s} {'casfsi':>9s} {'error':>8s}   (Hz)")
    for r in rows:
        log(f"  {r['mode']:8s} {r['f_measured_hz']:9.2f} {r['f_model_hz']:9.2f} "
            f"{r['error_percent']:+7.2f}%  ({r['label']}, {r['n_dof']} dof)")
    for u in unmeasured:
        log(f"  {u['label']:8s} {'—':>9s} {u['f_model_hz']:9.2f}   (not measured)")
    out = {"rows": rows, "unmeasured": unmeasured, "order": order,
           "static": base["static"], "modes": base["modes"], "n_dof": system.n_states // 2,
           "extension": {"n_dof": s2.n_states // 2, "n2_m": list(st.n2_m),
                         "f_hz": ext["f_hz"], "static_status": ext["static"]["status"]}}
    save_json(out, out_dir / "modal_table.json", files, log)
    _table_figure(rows, unmeasured, out_dir / "modal_table.png", files)
    _bar_figure(rows, unmeasured, out_dir / "modal_bars.png", files)
    return out


def _mode_name(label: str) -> str:
    from casfsi.case import parse_label
    c = parse_label(label)
    return f"({c.m},{c.n})"


# ====================================================================== step 2
def decomposition(case, st: StudySettings, out_dir: Path, files: list) -> dict:
    """Frequencies of the perfect unloaded tube, then + crimp, + pre-load, + pressure."""
    log("step 2: decomposition, perfect unloaded tube -> + crimp -> + pre-load -> + pressure")
    _, perfect = build(crimp_overrides(case, 0.0))
    _, crimped = build()
    zero = {"pressure.p_mean": 0.0, "structure.preload_Nx": 0.0}
    stages = [("perfect, unloaded", perfect, zero),
              ("+ crimp", crimped, zero),
              ("+ pre-load", crimped, {"pressure.p_mean": 0.0}),
              ("+ 100 mmHg (case)", crimped, None)]
    rows = []
    for name, s, p in stages:
        r = frequencies(s, p)
        rows.append({"stage": name, "f_hz": {k: r["f_hz"].get(k) for k in TRACKED},
                     "max_w_over_h": r["static"]["max_w_over_h"],
                     "static_status": r["static"]["status"]})
        log(f"  {name:20s} " + "  ".join(f"{k} {rows[-1]['f_hz'][k]:7.2f}" for k in TRACKED))
    out = {"stages": rows}
    save_json(out, out_dir / "decomposition.json", files, log)
    _decomposition_figure(rows, out_dir / "decomposition.png", files)
    return out


# ====================================================================== step 3
def sweep(system, name: str, values, to_params, labels=TRACKED) -> dict:
    """Frequencies of ``labels`` at each value (``to_params(v)`` -> parameter dict)."""
    rows = []
    for v in values:
        r = frequencies(system, to_params(v))
        rows.append({"value": float(v), "static_status": r["static"]["status"],
                     "max_w_over_h": r["static"]["max_w_over_h"],
                     "f_hz": {k: r["f_hz"].get(k) for k in labels},
                     "order": [m["dominant"] for m in r["modes"][:4]]})
    log(f"  {name}: {len(rows)} points, " + ", ".join(
        f"{k} {_fmt(rows[0]['f_hz'][k])} -> {_fmt(rows[-1]['f_hz'][k])} Hz" for k in labels))
    return {"parameter": name, "rows": rows}


def _fmt(v):
    return "—" if v is None else f"{v:.2f}"


def crossing(rows, label, target):
    """First value of the sweep ``rows`` where f(label) = target (linear interpolation
    between sweep points), None if it is not bracketed."""
    pts = [(r["value"], r["f_hz"][label]) for r in rows if r["f_hz"].get(label) is not None]
    for (x0, f0), (x1, f1) in zip(pts, pts[1:]):
        if (f0 - target) * (f1 - target) <= 0 and f1 != f0:
            return x0 + (target - f0) * (x1 - x0) / (f1 - f0)
    return None


def pressure_sweep(case, system, st, out_dir, files) -> dict:
    log("step 3a: pressure sweep (runtime parameter pressure.p_mean)")
    out = sweep(system, "pressure.p_mean (mmHg)", st.pressure_mmhg,
                lambda v: {"pressure.p_mean": v * MMHG})
    band = [r for r in out["rows"] if 90.0 - 1e-9 <= r["value"] <= 110.0 + 1e-9]
    out["order_unchanged_90_110"] = bool(band) and all(
        [lab for lab in r["order"] if lab.startswith("w")][:3] ==
        [lab for lab in band[0]["order"] if lab.startswith("w")][:3] for r in band)
    out["p_match_mmhg"] = {lab: crossing(out["rows"], lab, MEASURED[lab][0])
                           for lab in TRACKED if lab in MEASURED}
    log("  pressure at which each mode meets its measured frequency: " + ", ".join(
        f"{k} {_fmt(v)} mmHg" for k, v in out["p_match_mmhg"].items()))
    save_json(out, out_dir / "sweep_pressure.json", files, log)
    _sweep_figure(out, case.pressure.p_mean / MMHG, "transmural pressure p (mmHg)",
                  "pressure", out_dir / "sensitivity_pressure.png", files, band=(90, 110))
    return out


def preload_sweep(case, system, st, out_dir, files) -> dict:
    log("step 3b: pre-load sweep (runtime parameter structure.preload_Nx)")
    nx = case.structure.preload_Nx
    out = sweep(system, "structure.preload_Nx (N/m)", [f * nx for f in st.preload_factors],
                lambda v: {"structure.preload_Nx": v})
    save_json(out, out_dir / "sweep_preload.json", files, log)
    _sweep_figure(out, nx, "axial pre-load N_x^s (N/m)", "pre-load",
                  out_dir / "sensitivity_preload.png", files)
    return out


def crimp_sweep(case, st, out_dir, files) -> dict:
    """Crimp amplitude sweep: a build-time input, one System per amplitude."""
    A0 = case.imperfection.w0[0].amplitude
    log(f"step 3c: crimp amplitude sweep (build-time; A0 = {A0 * 1e3:.4g} mm, one build each)")
    rows = []
    for fac in st.crimp_factors:
        _, s = build(crimp_overrides(case, fac))
        r = frequencies(s)
        rows.append({"value": fac * A0 * 1e3, "factor": float(fac),
                     "static_status": r["static"]["status"],
                     "max_w_over_h": r["static"]["max_w_over_h"],
                     "f_hz": {k: r["f_hz"].get(k) for k in TRACKED},
                     "order": [m["dominant"] for m in r["modes"][:4]]})
    out = {"parameter": "crimp amplitude A0 (mm)", "rows": rows}
    log("  crimp: " + ", ".join(f"{k} {_fmt(rows[0]['f_hz'][k])} -> {_fmt(rows[-1]['f_hz'][k])}"
                                f" Hz" for k in TRACKED))
    save_json(out, out_dir / "sweep_crimp.json", files, log)
    _sweep_figure(out, A0 * 1e3, "crimp amplitude A0 (mm)", "crimp",
                  out_dir / "sensitivity_crimp.png", files)
    return out


def basis_sweep(case, st, out_dir, files) -> dict:
    """Frequencies as the m-lists are refined (``refine_case``) and, in full runs, with the
    crimp harmonic and side bands added; relative changes to the case basis."""
    from casfsi.analysis.convergence import refine_case
    from casfsi.model.lagrange import system_from_case
    log("step 3d: basis size (m-lists refined; crimp harmonic and side bands)")
    variants = [(f"m-lists × {fac}" if fac != 1 else "case", refine_case(case, fac))
                for fac in st.basis_factors]
    if st.crimp_sidebands:
        variants.append(("+ crimp harmonic, side bands", case.with_overrides(
            sideband_overrides(case))))
    rows = []
    for name, c in variants:
        t0 = time.perf_counter()
        s = system_from_case(c, compile=False)
        r = frequencies(s)
        rows.append({"basis": name, "n_dof": s.n_states // 2,
                     "build_and_solve_s": time.perf_counter() - t0,
                     "f_hz": {k: r["f_hz"].get(k) for k in TRACKED},
                     "max_w_over_h": r["static"]["max_w_over_h"]})
    ref = rows[0]["f_hz"]
    for r in rows:
        r["change_percent"] = {k: error_percent(r["f_hz"][k], ref[k]) if ref[k] else None
                               for k in TRACKED}
        log(f"  {r['basis']:30s} {r['n_dof']:3d} dof: " + ", ".join(
            f"{k} {r['change_percent'][k]:+.1e}%" for k in TRACKED
            if r["change_percent"][k] is not None))
    out = {"rows": rows}
    save_json(out, out_dir / "sweep_basis.json", files, log)
    _basis_figure(rows, out_dir / "sensitivity_basis.png", files)
    return out


def shear_modulus_sweep(case, st, out_dir, files) -> dict:
    """n = 0 and n = 2 frequencies vs G (Open point 2) on the n = 2 extension basis;
    G_Huber = √(E_x E_θ)/(2(1 + √(ν_xθ ν_θx))) is the case's Q66."""
    G_h = case.material.Q[3]
    log(f"step 3e: shear modulus sweep, n = 2 extension (G_Huber = {G_h / 1e6:.4g} MPa)")
    rows = []
    labels = TRACKED + N2_TRACKED
    ov = n2_overrides(case, st.n2_m)
    for fac in st.G_factors:
        _, s = build(dict(ov, **{"material.G": float(fac * G_h)}))
        r = frequencies(s)
        rows.append({"value": float(fac), "G_Pa": float(fac * G_h),
                     "f_hz": {k: r["f_hz"].get(k) for k in labels}})
    out = {"parameter": "G / G_Huber", "G_huber_Pa": G_h, "rows": rows,
           "n_dof": s.n_states // 2}
    for lab in labels:
        fs = [r["f_hz"][lab] for r in rows if r["f_hz"][lab]]
        out.setdefault("spread_percent", {})[lab] = 100 * (max(fs) - min(fs)) / min(fs)
    log("  spread over the G range: " + ", ".join(
        f"{k} {v:.3g}%" for k, v in out["spread_percent"].items()))
    save_json(out, out_dir / "sweep_shear_modulus.json", files, log)
    _G_figure(out, out_dir / "sensitivity_G.png", files)
    return out


def model_variants(case, st, out_dir, files) -> dict:
    """Errors against the measured (1,0)–(3,0) for choices the reference model leaves open."""
    log("step 4: model variants (end condition on u, û correction, pre-load form)")
    variants = [("case (u free at the ends)", {})]
    variants += [(f"u held at the ends (penalty {k:.0e} N/m²)",
                  {"structure.axial_end": "penalty", "structure.k_penalty": float(k)})
                 for k in st.penalties]
    variants += [("û correction on (Open point 1)", {"structure.axial_correction": True}),
                 ("pre-load on w only (preload_form w-only)", {"structure.preload_form": "w-only"})]
    rows = []
    for name, ov in variants:
        _, s = build(ov)
        r = frequencies(s)
        f = {k: r["f_hz"].get(k) for k in TRACKED}
        rows.append({"variant": name, "overrides": ov, "f_hz": f,
                     "error_percent": {k: error_percent(f[k], MEASURED[k][0])
                                       for k in TRACKED if k in MEASURED},
                     "lowest": [(m["dominant"], m["f_hz"]) for m in r["modes"][:5]]})
        log(f"  {name:45s} " + "  ".join(f"{k} {_fmt(f[k])}" for k in TRACKED))
    out = {"rows": rows}
    save_json(out, out_dir / "model_variants.json", files, log)
    _variants_figure(rows, out_dir / "model_variants.png", files)
    return out


def normalized_sensitivities(case, system, st, out_dir, files) -> dict:
    """(x/f) ∂f/∂x at the case values by central differences of relative step ``fd_rel`` for
    x = p, N_x^s (runtime) and the crimp amplitude A0 (two rebuilds)."""
    log(f"step 3f: normalized sensitivities (x/f) df/dx at the case values (±{st.fd_rel:g})")
    d = st.fd_rel
    out = {}
    pm, nx = case.pressure.p_mean, case.structure.preload_Nx
    for name, plus, minus in (
            ("pressure", lambda: frequencies(system, {"pressure.p_mean": pm * (1 + d)}),
             lambda: frequencies(system, {"pressure.p_mean": pm * (1 - d)})),
            ("preload", lambda: frequencies(system, {"structure.preload_Nx": nx * (1 + d)}),
             lambda: frequencies(system, {"structure.preload_Nx": nx * (1 - d)})),
            ("crimp", lambda: frequencies(build(crimp_overrides(case, 1 + d))[1]),
             lambda: frequencies(build(crimp_overrides(case, 1 - d))[1]))):
        fp, fmn = plus()["f_hz"], minus()["f_hz"]
        out[name] = {k: (fp[k] - fmn[k]) / (fp[k] + fmn[k]) / d for k in TRACKED
                     if fp.get(k) and fmn.get(k)}
        log(f"  {name:9s} " + "  ".join(f"{k} {v:+.4f}" for k, v in out[name].items()))
    save_json(out, out_dir / "normalized_sensitivities.json", files, log)
    return out


# ====================================================================== figures


COLORS = {"w1,0": "tab:blue", "w2,0": "tab:orange", "w3,0": "tab:green", "u1,0": "tab:gray",
          "w1,2,c": "tab:purple", "w2,2,c": "tab:brown"}


def _table_figure(rows, unmeasured, path, files):
    plt = pyplot()
    cells = [[r["mode"], r["label"], f"{r['f_measured_hz']:.2f}", f"{r['zeta_measured_percent']:.2f}",
              _fmt(r["f_model_hz"]), "—" if r["error_percent"] is None
              else f"{r['error_percent']:+.1f}", str(r["n_dof"])] for r in rows]
    cells += [["—", u["label"], "—", "—", f"{u['f_model_hz']:.2f}", "not measured", str(rows[0]["n_dof"])]
              for u in unmeasured]
    fig, ax = plt.subplots(figsize=(7.6, 0.32 * len(cells) + 0.9))
    ax.axis("off")
    tab = ax.table(cellText=cells, colLabels=["mode (m,n)", "model label", "measured f (Hz)",
                                              "measured ζ (%)", "casfsi f (Hz)", "error (%)",
                                              "dof"], loc="center", cellLoc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(9)
    tab.scale(1.0, 1.35)
    ax.set_title("dacron-modal: natural frequencies at 100 mmHg, pre-load 59.6 N/m, crimped",
                 fontsize=10)
    save_figure(fig, path, files, log)


def _bar_figure(rows, unmeasured, path, files):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 4.2))
    x = np.arange(len(rows))
    fm = [r["f_measured_hz"] for r in rows]
    fc = [r["f_model_hz"] or 0.0 for r in rows]
    ax.bar(x - 0.2, fm, 0.4, color="0.6", label="measured (laser vibrometry)")
    ax.bar(x + 0.2, fc, 0.4, color="tab:blue", label="casfsi (nonlinear static state + modes)")
    for xi, r in zip(x, rows):
        if r["error_percent"] is not None:
            ax.text(xi + 0.2, (r["f_model_hz"] or 0) + 2, f"{r['error_percent']:+.1f}%",
                    ha="center", fontsize=9)
    for k, u in enumerate(unmeasured):
        ax.axhline(u["f_model_hz"], color="tab:gray", ls=":", lw=1)
        ax.text(-0.55, u["f_model_hz"] + 1.5, f"casfsi {u['label']} "
                f"({'axial, ' if u['label'].startswith('u') else ''}not measured) "
                f"{u['f_model_hz']:.1f} Hz", ha="left", fontsize=8, color="tab:gray")
    ax.set_xticks(x, [f"{r['mode']}\n{r['label']}\n{r['n_dof']} dof" for r in rows])
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title("dacron-modal: measured vs casfsi (error in % of measured)")
    ax.set_ylim(0, 1.15 * max(fm + fc))
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.9))
    save_figure(fig, path, files, log)


def _decomposition_figure(rows, path, files):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 4.2))
    x = np.arange(len(TRACKED))
    wdt = 0.8 / len(rows)
    for k, r in enumerate(rows):
        f = [r["f_hz"][lab] or 0.0 for lab in TRACKED]
        ax.bar(x - 0.4 + wdt * (k + 0.5), f, wdt, label=r["stage"])
    for j, lab in enumerate(TRACKED):
        if lab in MEASURED:
            ax.plot([j - 0.42, j + 0.42], [MEASURED[lab][0]] * 2, "k--", lw=1.2,
                    label="measured" if j == 0 else None)
    ax.set_xticks(x, TRACKED)
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title("what each ingredient does: perfect unloaded tube → case")
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, path, files, log)


def _sweep_figure(out, case_value, xlabel, what, path, files, band=None):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.2))
    xs = [r["value"] for r in out["rows"]]
    for lab in TRACKED:
        ys = [r["f_hz"][lab] if r["f_hz"][lab] is not None else np.nan for r in out["rows"]]
        ax.plot(xs, ys, "o-", ms=3, color=COLORS[lab], label=f"casfsi {lab}")
        if lab in MEASURED:
            ax.axhline(MEASURED[lab][0], color=COLORS[lab], ls="--", lw=1,
                       label=f"measured {_mode_name(lab)}")
    ax.axvline(case_value, color="k", ls=":", lw=1, label="case value")
    if band:
        ax.axvspan(*band, color="0.85", zorder=0, label="90–110 mmHg")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title(f"dacron-modal: frequencies vs {what}\n(other inputs at the case values)",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save_figure(fig, path, files, log)


def _basis_figure(rows, path, files):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.6, 4.0))
    x = np.arange(1, len(rows))
    wdt = 0.8 / len(TRACKED)
    for j, lab in enumerate(TRACKED):
        ch = [abs(r["change_percent"][lab] or 0.0) for r in rows[1:]]
        ax.bar(x - 0.4 + wdt * (j + 0.5), np.maximum(ch, 1e-12), wdt, color=COLORS[lab],
               label=lab)
    ax.set_yscale("log")
    ax.set_xticks(x, [f"{r['basis']}\n{r['n_dof']} dof" for r in rows[1:]], fontsize=8)
    ax.set_ylabel("|f − f(case basis)| / f(case basis)  (%)")
    ax.set_title(f"dacron-modal: frequency change against the {rows[0]['n_dof']}-dof case "
                 "basis", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, files, log)


def _G_figure(out, path, files):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    xs = [r["value"] for r in out["rows"]]
    for lab in TRACKED + N2_TRACKED:
        ys = [r["f_hz"][lab] or np.nan for r in out["rows"]]
        ax.plot(xs, ys, "o-", ms=3, color=COLORS[lab], label=f"casfsi {lab}")
        if lab in MEASURED:
            ax.axhline(MEASURED[lab][0], color=COLORS[lab], ls="--", lw=1)
    ax.axvline(1.0, color="k", ls=":", lw=1, label="Huber (case)")
    ax.set_xscale("log")
    ax.set_xticks(xs, [f"{v:g}" for v in xs])
    ax.minorticks_off()
    ax.set_xlabel("G / G_Huber")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title(f"shear modulus: n = 0 modes unchanged, n = 2 weakly ({out['n_dof']} dof; "
                 "measured dashed)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save_figure(fig, path, files, log)


def _variants_figure(rows, path, files):
    plt = pyplot()
    labs = [k for k in TRACKED if k in MEASURED]
    fig, ax = plt.subplots(figsize=(7.4, 4.4))
    y = np.arange(len(rows))
    hgt = 0.8 / len(labs)
    for j, lab in enumerate(labs):
        e = [r["error_percent"][lab] if r["error_percent"][lab] is not None else np.nan
             for r in rows]
        ax.barh(y - 0.4 + hgt * (j + 0.5), e, hgt, color=COLORS[lab],
                label=f"{_mode_name(lab)} ({lab})")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, [r["variant"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("error against the measured frequency (%)")
    ax.set_title("model choices left open by the reference: errors of (1,0)–(3,0)", fontsize=10)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, files, log)


# ====================================================================== run
def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, model: str | None = None,
        settings: StudySettings | None = None, resume: bool = False) -> dict:
    """Run the study; returns the JSON summary (docs/architecture.md schema plus study keys).
    Each section is stored in ``out_dir/stages``; ``resume`` reuses those of the same
    settings and model (:class:`studies._common.StudyStages`)."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    t0 = time.perf_counter()
    case, system = build(model=model)
    build_s = time.perf_counter() - t0
    log(f"case {case.name}: {system.n_states // 2} dof, built in {build_s:.1f} s "
        f"({'quick' if quick else 'full'} run)")
    stages = StudyStages(out_dir, {"study": "modal_validation", "settings": st,
                                   "system": str(system.hash)}, resume, log)

    def stage(name, fun, *inputs):
        return stages.run(name, lambda: fun(*inputs, st, out_dir, files), files)
    table = stage("modal_table", modal_table, case, system)
    deco = stage("decomposition", decomposition, case)
    pres = stage("pressure_sweep", pressure_sweep, case, system)
    pre = stage("preload_sweep", preload_sweep, case, system)
    crimp = stage("crimp_sweep", crimp_sweep, case)
    basis = stage("basis_sweep", basis_sweep, case)
    shear = stage("shear_modulus_sweep", shear_modulus_sweep, case)
    sens = stage("normalized_sensitivities", normalized_sensitivities, case, system)
    variants = stage("model_variants", model_variants, case)
    cpu = time.process_time() - cpu0
    steps = table["static"]["steps"]
    summary = {
        "case": case.name, "study": "modal_validation", "quick": bool(quick),
        "parameters": dict(zip(system.param_names, map(float, system.defaults))),
        "n_states": system.n_states,
        "timing": {"build_s": build_s, "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                   "steps": steps, "cpu_per_step_s": cpu / steps if steps else None},
        "special_points": [],
        "branch": {"params": {"pressure.p_mean": [r["value"] * MMHG for r in pres["rows"]]},
                   "amplitude": {"max_w_over_h": [r["max_w_over_h"] for r in pres["rows"]]},
                   "stable": [r["static_status"] == "converged" for r in pres["rows"]]},
        "settings": dataclasses.asdict(st),
        "table": table["rows"], "unmeasured": table["unmeasured"], "static": table["static"],
        "modes": table["modes"], "extension": table["extension"],
        "decomposition": deco["stages"],
        "sensitivity": {"pressure": pres, "preload": pre, "crimp": crimp, "basis": basis["rows"],
                        "shear_modulus": shear, "normalized": sens},
        "variants": variants["rows"],
        "files": files,
    }
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="fewer sweep points, smaller bases", out_dir=DEFAULT_OUT_DIR,
                      outputs="sweeps and figures", model_default=CASE)
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    out = run(quick=args.quick, out_dir=args.out_dir, model=args.model, resume=args.resume)
    write_summary(out, args.json, args.out_dir, "modal_validation", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
