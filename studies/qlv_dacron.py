"""Study: quasi-linear viscoelasticity of woven Dacron and its direction-dependent damping (docs/physics.md §11, §9).

The QLV model of the thesis' chapter 6 with the published parameters (physics §11.6), in this order:

1. **Reduced relaxation functions** G(t) of the circumferential (θ) and axial (x) strips
   (Table 6.3): G(0) = 1, the long-time limits G(∞) = 1/(1 + a ln(τ2/τ1)) and how much of the
   relaxation has happened at the times of a pulse (1 s) and of the hold (1000 s).
2. **Loss tangent and storage modulus** tan δ(ω), G'(ω) (reduced), at 10 rad/s and over the
   physiological band 6.28–18.8 rad/s; the frequency of the largest tan δ.
3. **The two-step fit on synthetic data**: extension curves from Table 6.1 and ramp-and-hold
   histories (published t0 and rates, 1000 s hold) from Table 6.1 × k (k = 1.082, the
   reference's factor) and Table 6.3, 1 % Gaussian noise (of each test's peak stress);
   step 1 recovers C, c1, c12, c4, step 2 k, a, τ1, τ2 per direction and with one k, with 95 %
   intervals and the identifiability report (:mod:`casfsi.viscoelastic.fit`), and the joint
   intervals of all parameters (step-1 uncertainty propagated). The full run
   repeats the fit over many noise seeds to check that the intervals cover the truth at the
   nominal rate, and checks whether Table 6.2 is a k-multiple of Table 6.1.
4. **Direction-dependent modal damping**: case ``dacron-modal`` (22 axisymmetric dof) with
   ``damping.zeta = "qlv"`` (ζ_j = ½ tan δ(ω_j), θ parameters for w, x for u; ω_j of the
   unloaded linear modes, ``omega_ref = "eigen"``); the damped linearization at the loaded
   static state (100 mmHg, axial pre-load) gives the modes' frequencies and damping ratios,
   compared with the measured 0.92–4.79 % (docs/physics.md §9, the case file's modal-test table).

Run: ``python -m studies.qlv_dacron [--quick] [--json PATH] [--out-dir DIR] [--formats
png,svg,pdf]`` or ``casfsi study qlv_dacron --quick``. ``quick=True`` fits one noise sample;
the full run adds the coverage over ``n_seeds`` samples and the Table 6.2 check. Figures and
the synthetic CSVs go to ``out_dir`` as soon as they are computed, each section's numbers to
``out_dir/<section>.json``.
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

from studies._common import (StudyStages, add_resume_argument, parse_formats, save_json,
                             study_parser, write_summary)
from casfsi.viscoelastic import fit as F
from casfsi.viscoelastic import plots
from casfsi.viscoelastic.histories import uniaxial_stress_history
from casfsi.viscoelastic.hyperelastic import TABLE_6_1, TABLE_6_2, ExponentialLaw
from casfsi.viscoelastic.relaxation import PUBLISHED_TABLE_6_3, ReducedRelaxation

DEFAULT_OUT_DIR = Path("out/studies/qlv_dacron")
CASE = "dacron-modal"
DIRS = ("theta", "x")
K_REFERENCE = 1.082
OMEGA_REPORT = 10.0                      # rad/s
BAND = (6.28, 18.8)                      # rad/s, docs/physics.md §11.5
MEASURED = (((1, 0), 36.48, 0.0479), ((2, 0), 69.74, 0.0324), ((3, 0), 94.35, 0.0382),
            ((1, 2), 101.22, 0.0092), ((2, 2), 115.79, 0.0182))
"""Modal test of the graft (case dacron-modal): (m, n), frequency Hz, damping ratio."""
START_LAW = ExponentialLaw(0.1e6, {"0,2": 400.0, "1,1": -20.0, "3,0": 8.0})
START_REL = ReducedRelaxation(a=0.02, tau1=0.05, tau2=100.0)


@dataclass(frozen=True)
class StudySettings:
    """Settings (variants by ``dataclasses.replace``).

    noise : Gaussian noise, fraction of each test's peak stress; seed : noise seed of the
    fit shown; hold : hold duration of the synthetic ramp-and-hold tests, s; n_seeds : noise
    samples of the coverage check (0: skipped); table_6_2_check : fit step 2 to noise-free
    relaxation data made with Table 6.2; formats : figure file types.
    """
    noise: float = 0.01
    seed: int = 1
    hold: float = 1000.0
    n_seeds: int = 20
    table_6_2_check: bool = True
    formats: tuple = ("png",)

    def __post_init__(self):
        if not 0 <= self.noise < 0.5:
            raise ValueError(f"noise: must be in [0, 0.5), got {self.noise}")
        if not self.hold > 0:
            raise ValueError(f"hold: must be > 0 s, got {self.hold}")
        bad = set(self.formats) - {"png", "svg", "pdf"}
        if bad:
            raise ValueError(f"formats: must be png, svg or pdf, got {sorted(bad)}")


QUICK = StudySettings(n_seeds=0, table_6_2_check=False)


def log(msg: str) -> None:
    print(f"[qlv_dacron] {msg}", flush=True)


def published_relaxations() -> dict:
    return {d: ReducedRelaxation.published(d) for d in DIRS}


def _figure(draw, out_dir: Path, name: str, files: list, st: StudySettings, *args):
    """Draw the figure once per requested format; record the files."""
    for fmt in st.formats:
        path = draw(*args, out_dir / f"{name}.{fmt}")
        files.append(str(path))
        log(f"figure {path}")


def _save_section(out_dir: Path, name: str, data: dict, files: list) -> dict:
    """Write one section's numbers to ``out_dir/<name>.json`` as soon as computed."""
    save_json(data, out_dir / f"{name}.json", files, log)
    return data


# ====================================================================== 1, 2
def relaxation_section(st, out_dir, files) -> dict:
    """G(∞), G at pulse and hold times, per direction (Table 6.3); figure relaxation."""
    rels = published_relaxations()
    times = [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0]
    out = {d: {"a": G.a, "tau1": G.tau1, "tau2": G.tau2, "G_inf": G.G_inf,
               "G_at": {f"{t:g}": float(G.G(t)) for t in times},
               "fraction_relaxed_at_1s": float((1 - G.G(1.0)) / (1 - G.G_inf))}
           for d, G in rels.items()}
    _figure(plots.plot_relaxation, out_dir, "relaxation", files, st, rels)
    return _save_section(out_dir, "relaxation", out, files)


def moduli_section(st, out_dir, files) -> dict:
    """tan δ, G', G'' at 10 rad/s and the band edges; the ω of the largest tan δ."""
    import scipy.optimize
    rels = published_relaxations()
    out = {}
    for d, G in rels.items():
        peak = scipy.optimize.minimize_scalar(lambda lw: -G.tan_delta(math.exp(lw)),
                                              bounds=(math.log(1e-5), math.log(1e4)),
                                              method="bounded", options={"xatol": 1e-10})
        row = {"omega": OMEGA_REPORT, "tan_delta": float(G.tan_delta(OMEGA_REPORT)),
               "storage": float(G.storage(OMEGA_REPORT)), "loss": float(G.loss(OMEGA_REPORT)),
               "zeta_half_tan_delta": float(G.modal_damping_ratio(OMEGA_REPORT)),
               "band": {f"{w:g}": {"tan_delta": float(G.tan_delta(w)),
                                   "storage": float(G.storage(w))} for w in BAND},
               "tan_delta_peak": {"omega": math.exp(peak.x), "tan_delta": -float(peak.fun)},
               "G_inf": G.G_inf}
        out[d] = row
        log(f"{d}: tan δ(10 rad/s) = {row['tan_delta']:.5f}, G'(10) = {row['storage']:.5f}, "
            f"G(∞) = {G.G_inf:.5f}; tan δ peaks at {row['tan_delta_peak']['tan_delta']:.4f} "
            f"(ω = {row['tan_delta_peak']['omega']:.3g} rad/s)")
    _figure(plots.plot_dynamic_moduli, out_dir, "dynamic_moduli", files, st, rels)
    return _save_section(out_dir, "dynamic_moduli", out, files)


# ====================================================================== 3
def synthetic_data(st: StudySettings, seed: int, k: float = K_REFERENCE, law_rel=None):
    """Extension (Table 6.1) and ramp-and-hold (Table 6.1 × k or ``law_rel``, Table 6.3) data."""
    law = ExponentialLaw.from_mapping(TABLE_6_1)
    rng = np.random.default_rng(seed)
    ext = [F.synthetic_extension(law, d, F.PUBLISHED_RAMPS[d].max_strain(math.inf),
                                 noise=st.noise, rng=rng) for d in ("x", "theta")]
    rel_law = law_rel or law.scaled(k)
    tests = {d: (F.synthetic_relaxation(rel_law, d, ReducedRelaxation.published(d),
                                        F.PUBLISHED_RAMPS[d], noise=st.noise, hold=st.hold,
                                        rng=rng), F.PUBLISHED_RAMPS[d]) for d in ("x", "theta")}
    return ext, tests


def truth() -> dict:
    t = {"C": TABLE_6_1["C"], **TABLE_6_1["c"], "k": K_REFERENCE}
    for d, (tau1, tau2, a) in PUBLISHED_TABLE_6_3.items():
        t.update({f"{d}.a": a, f"{d}.tau1": tau1, f"{d}.tau2": tau2})
    return t


def _table(res, true: dict) -> dict:
    rows = {}
    for n, v, se, (lo, hi) in zip(res.names, res.values, res.stderr, res.ci95):
        rows[n] = {"value": float(v), "stderr": float(se), "ci95": [float(lo), float(hi)],
                   "true": true.get(n), "covered": (None if n not in true
                                                    else bool(lo <= true[n] <= hi)),
                   "identifiable": bool(res.identifiable[n])}
    return rows


def fit_section(st, out_dir, files) -> dict:
    """The two-step fit on one synthetic sample; figures of the fits over the data."""
    ext, tests = synthetic_data(st, st.seed)
    data_dir = out_dir / "synthetic_data"
    data_dir.mkdir(parents=True, exist_ok=True)
    for d in ext:
        files.append(str(d.to_csv(data_dir / f"extension_{d.direction}.csv")))
    for d, (data, _) in tests.items():
        files.append(str(data.to_csv(data_dir / f"relaxation_{d}.csv")))
    t0 = time.perf_counter()
    res = F.two_step_fit(ext, tests, START_LAW, {d: START_REL for d in tests})
    fit_s = time.perf_counter() - t0
    true = truth()
    k, rels, common = res["common"]
    out = {"noise": st.noise, "seed": st.seed, "hold_s": st.hold, "fit_s": fit_s,
           "k_true": K_REFERENCE, "k_common": k,
           "k_per_direction": {d: float(v[0]) for d, v in res["per_direction"].items()},
           "k_agree": bool(res["k_agree"]),
           "step1": _table(res["step1"], true) | {"notes": res["step1"].notes},
           "step2_per_direction": {d: _table(v[2], true) for d, v in res["per_direction"].items()},
           "common_k": _table(common, true) | {"notes": common.notes,
                                               "rms_by_direction_Pa": common.rms_by_direction},
           "joint": _table(res["joint"], true) | {"notes": res["joint"].notes},
           "fitted_moduli_10rad_s": {d: {"tan_delta": float(r.tan_delta(OMEGA_REPORT)),
                                         "storage": float(r.storage(OMEGA_REPORT)),
                                         "G_inf": r.G_inf} for d, r in rels.items()}}
    log(f"two-step fit in {fit_s:.1f} s: k = {k:.4f} (per direction "
        f"{out['k_per_direction']}), true {K_REFERENCE}")
    from casfsi.viscoelastic.plots import fit_figures
    for fmt in st.formats:
        for p in fit_figures(out_dir / f"fit.{fmt}", ext, tests, res["law"], k, rels):
            files.append(str(p))
            log(f"figure {p}")
    return _save_section(out_dir, "fit", out, files)


def coverage_section(st, out_dir, files) -> dict:
    """Fraction of noise samples whose 95 % intervals (common-k fit) contain the truth."""
    true = truth()
    hits, joint_hits, ks = {}, {}, []
    for i, seed in enumerate(range(100, 100 + st.n_seeds)):
        ext, tests = synthetic_data(st, seed)
        res = F.two_step_fit(ext, tests, START_LAW, {d: START_REL for d in tests})
        rows = _table(res["step1"], true) | _table(res["common"][2], true)
        for table, rows in ((hits, rows), (joint_hits, _table(res["joint"], true))):
            for n, r in rows.items():
                if r["covered"] is not None:
                    table.setdefault(n, []).append(r["covered"])
        ks.append(res["common"][0])
        log(f"coverage sample {i + 1}/{st.n_seeds}: k = {ks[-1]:.4f}")
    out = {"n_seeds": st.n_seeds,
           "coverage": {n: float(np.mean(v)) for n, v in hits.items()},
           "coverage_joint": {n: float(np.mean(v)) for n, v in joint_hits.items()},
           "k_mean": float(np.mean(ks)), "k_std": float(np.std(ks, ddof=1)) if len(ks) > 1
           else None}
    return _save_section(out_dir, "coverage", out, files)


def table_6_2_section(st, out_dir, files) -> dict:
    """Is Table 6.2 a k-multiple of Table 6.1? Fit k (and a, τ1, τ2) with the Table 6.1 law to
    noise-free ramp-and-hold data made with the Table 6.2 law."""
    l61, l62 = (ExponentialLaw.from_mapping(t) for t in (TABLE_6_1, TABLE_6_2))
    ratios = {key: l62.c[key] / l61.c[key] for key in l61.c}
    tests = {}
    for d in DIRS:
        ramp = F.PUBLISHED_RAMPS[d]
        t = F.ramp_hold_times(ramp, st.hold)
        s = uniaxial_stress_history(l62, d, ReducedRelaxation.published(d), ramp, t)
        tests[d] = (F.UniaxialData(d, t, ramp.strain(t), s, source="table 6.2"), ramp)
    per = {}
    for d in DIRS:
        k, rels, res = F.fit_relaxation(tests[d][0], tests[d][1], l61, START_REL, k0=1.2)
        peak = float(np.max(tests[d][0].stress))
        per[d] = {"k": k, "rms_over_peak": res.rms / peak,
                  "relaxation": {"a": rels[d].a, "tau1": rels[d].tau1, "tau2": rels[d].tau2}}
        log(f"Table 6.2 data fitted with k × Table 6.1 ({d}): k = {k:.4f}, rms/peak = "
            f"{res.rms / peak:.2%}")
    out = {"coefficient_ratios_6_2_over_6_1": ratios, "per_direction": per}
    return _save_section(out_dir, "table_6_2_check", out, files)


# ====================================================================== 4
def qlv_case(omega_ref: str = "eigen"):
    """dacron-modal with damping.zeta = "qlv" and the published [qlv] section."""
    from casfsi.case import Case, load_case
    raw = copy.deepcopy(load_case(CASE).raw)
    raw["damping"] = {"zeta": "qlv", "omega_ref": omega_ref}
    raw["qlv"] = {"C": TABLE_6_2["C"], "c": dict(TABLE_6_2["c"])}
    for d, (tau1, tau2, a) in PUBLISHED_TABLE_6_3.items():
        raw["qlv"][d] = {"tau1": tau1, "tau2": tau2, "a": a,
                         "t0": F.PUBLISHED_RAMPS[d].t0, "rate": F.PUBLISHED_RAMPS[d].rate}
    return Case.from_dict(raw)


def damped_modes(system, q, p=None):
    """Eigenvalues of the linearization at (q, q̇ = 0): f (Hz), ζ = −Re λ/|λ|, dominant label."""
    from casfsi.analysis.modes import dominant
    n = system.n_states // 2
    pv = system.params(None, base=p)
    J = np.asarray(system.dfdx(0.0, np.concatenate([q, np.zeros(n)]), pv))
    vals, vecs = np.linalg.eig(J)
    M = np.asarray(system.equations.M)
    rows = []
    for i in np.argsort(np.abs(vals)):
        lam = vals[i]
        if lam.imag <= 0:
            continue
        lab, part = dominant(np.abs(vecs[:n, i]), M, tuple(system.labels[:n]))
        rows.append({"label": lab, "f_hz": float(abs(lam) / (2 * math.pi)),
                     "omega": float(abs(lam)), "zeta": float(-lam.real / abs(lam)),
                     "participation": part})
    return rows


def damping_section(st, out_dir, files) -> dict:
    """ζ of the dacron-modal modes with damping.zeta = 'qlv' against the modal test."""
    from casfsi.analysis.modes import static_state
    from casfsi.system import System
    t0 = time.perf_counter()
    case = qlv_case("eigen")
    system = System.from_case(case, compile=False)
    build_s = time.perf_counter() - t0
    log(f"{CASE} with damping.zeta = 'qlv': {system.n_states // 2} dof, built in {build_s:.1f} s")
    stat = static_state(system)
    if stat.status != "converged":
        out = {"status": stat.status, "message": stat.message}
        return _save_section(out_dir, "damping", out, files)
    loaded = damped_modes(system, stat.q)
    n = system.n_states // 2
    unloaded = damped_modes(system, np.zeros(n), system.params(
        {"pressure.p_mean": 0.0, "structure.preload_Nx": 0.0}))
    coord = [{"label": lab, "omega_ref": float(w), "zeta": float(system.meta["qlv_zeta"][lab])}
             for lab, w in zip(system.labels[:n], system.equations.omegas)]
    rel = published_relaxations()
    comparison = []
    for (m, nn), f_meas, z_meas in MEASURED:
        lab = f"w{m},{nn}"
        model = next((r for r in loaded if r["label"] == lab), None)
        comparison.append({
            "mode": f"({m},{nn})", "f_measured_hz": f_meas, "zeta_measured": z_meas,
            "zeta_qlv_at_measured_f": float(rel["theta"].modal_damping_ratio(2 * math.pi * f_meas)),
            "zeta_qlv_axial_at_measured_f": float(rel["x"].modal_damping_ratio(2 * math.pi * f_meas)),
            "model_f_hz": model["f_hz"] if model else None,
            "model_zeta": model["zeta"] if model else None,
            "in_model": model is not None})
    for c in comparison:
        log(f"mode {c['mode']}: measured {c['f_measured_hz']:.2f} Hz, ζ = "
            f"{100 * c['zeta_measured']:.2f} %; QLV ½ tan δ_θ there = "
            f"{100 * c['zeta_qlv_at_measured_f']:.2f} %"
            + (f"; model {c['model_f_hz']:.2f} Hz, ζ = {100 * c['model_zeta']:.2f} %"
               if c["in_model"] else "; not in the axisymmetric model"))
    model_rows = [r for r in loaded if r["f_hz"] < 400]
    measured_rows = [{"label": c["mode"], "f_hz": c["f_measured_hz"], "zeta": c["zeta_measured"]}
                     for c in comparison]
    _figure(lambda path: plots.plot_modal_damping(model_rows, measured_rows, path, rel),
            out_dir, "modal_damping", files, st)
    out = {"case": CASE, "n_states": system.n_states, "build_s": build_s,
           "omega_ref": case.damping.omega_ref, "static": {"status": stat.status,
                                                           "load_factor": stat.load_factor},
           "coordinates": coord, "modes_loaded": loaded[:12], "modes_unloaded": unloaded[:12],
           "comparison": comparison,
           "zeta_range_model_below_400Hz": [min(r["zeta"] for r in model_rows),
                                            max(r["zeta"] for r in model_rows)],
           "zeta_range_measured": [min(z for *_, z in MEASURED), max(z for *_, z in MEASURED)]}
    return _save_section(out_dir, "damping", out, files)


# ====================================================================== findings, run
def findings(summary: dict) -> dict:
    """Which findings of the reference analysis are confirmed here, which not, and why."""
    fit = summary["fit"]
    conf, notc = [], []
    k = fit["k_common"]
    lo, hi = fit["common_k"]["k"]["ci95"]
    covered = lo <= K_REFERENCE <= hi
    (conf if covered and fit["k_agree"] else notc).append(
        f"the two-step procedure recovers a common k = {k:.3f} (95 % CI [{lo:.3f}, {hi:.3f}]"
        + ("" if covered else ", which misses the truth") + f") from data made with "
        f"k = {K_REFERENCE}; " + ("both directions give the same k within their intervals"
                                  if fit["k_agree"] else "the two directions' k disagree "
                                  "beyond their intervals"))
    notc.append("τ1 (5–7 ms) is not identifiable from ramps of 1.8–5.7 s: for t ≫ τ1 it acts "
                "almost only through the normalisation 1 + a ln(τ2/τ1), a uniform scale that k "
                "compensates; the reference reports it without an interval")
    cov = summary.get("coverage")
    if cov:
        low = {n: v for n, v in cov["coverage"].items() if v < 0.85}
        (conf if not low else notc).append(
            f"linearized 95 % intervals over {cov['n_seeds']} noise samples cover the truth at "
            f"rates {min(cov['coverage'].values()):.0%}–{max(cov['coverage'].values()):.0%}"
            + (f"; below 85 % for {sorted(low)} (binomial s.e. of a rate over "
               f"{cov['n_seeds']} samples ≈ {math.sqrt(0.95 * 0.05 / cov['n_seeds']):.0%}): "
               f"the step-2 intervals are conditional on the step-1 law (its uncertainty is "
               f"not propagated), k trades with the nearly unidentified τ1 (through the "
               f"normalisation 1 + a ln(τ2/τ1)) and C, c1 enter through the exponential, where "
               f"a linearized interval is optimistic"
               if low else "") + f"; k = {cov['k_mean']:.4f} ± {cov['k_std']:.4f} (true "
            f"{K_REFERENCE})")
        if "coverage_joint" in cov:
            cj = cov["coverage_joint"]
            (conf if min(cj.values()) >= 0.85 else notc).append(
                f"with the joint linearization over all data (step-1 uncertainty included) the "
                f"intervals cover at rates {min(cj.values()):.0%}–{max(cj.values()):.0%} "
                f"(k: {cj['k']:.0%}, C: {cj['C']:.0%})")
    t62 = summary.get("table_6_2_check")
    if t62:
        r = t62["coefficient_ratios_6_2_over_6_1"]
        per = t62["per_direction"]
        scaled = all(abs(v / K_REFERENCE - 1) < 0.01 for v in r.values())
        (conf if scaled else notc).append(
            f"Table 6.2 is {'' if scaled else 'not '}Table 6.1 × {K_REFERENCE}: the "
            f"coefficient ratios are " + ", ".join(f"{v:.3f} ({k})" for k, v in r.items())
            + "; fitting k × Table 6.1 to Table 6.2 ramp-and-hold histories gives "
            + ", ".join(f"k = {v['k']:.3f} ({d}, rms {v['rms_over_peak']:.1%} of peak)"
                        for d, v in per.items()))
    d = summary["damping"]
    if d.get("comparison"):
        ratios = [c["zeta_measured"] / c["zeta_qlv_at_measured_f"] for c in d["comparison"]]
        if min(ratios) > 1:
            notc.append(f"material (QLV) damping alone, ζ = ½ tan δ, is {min(ratios):.1f}–"
                        f"{max(ratios):.1f} times smaller than the measured modal damping "
                        f"(0.92–4.79 %): the measured damping includes the fluid (blood "
                        f"analog), the clamps and radiation, which the QLV option does not "
                        f"represent")
        else:
            conf.append(f"material (QLV) damping alone, ζ = ½ tan δ, reaches the measured modal "
                        f"damping for some modes (measured/QLV {min(ratios):.1f}–"
                        f"{max(ratios):.1f})")
        dm = summary["dynamic_moduli"]
        band = [dm["x"]["band"][w]["tan_delta"] / dm["theta"]["band"][w]["tan_delta"]
                for w in dm["x"]["band"]]
        zq = [c["zeta_qlv_at_measured_f"] for c in d["comparison"]]
        zm = [c["zeta_measured"] for c in d["comparison"]]
        (conf if max(band) < 1 else notc).append(
            f"damping is direction dependent: axial tan δ is {min(band):.0%}–{max(band):.0%} "
            f"of the circumferential one over the physiological band")
        falls = zq[-1] < zq[0] and zm[-1] < zm[0]
        (conf if falls else notc).append(
            f"the QLV ζ {'falls' if zq[-1] < zq[0] else 'does not fall'} with frequency over "
            f"the measured modes ({100 * zq[0]:.2f} → {100 * zq[-1]:.2f} %), the measured "
            f"values {'do' if zm[-1] < zm[0] else 'do not'} overall ({100 * zm[0]:.2f} → "
            f"{100 * zm[-1]:.2f} %, not monotonically)")
    return {"confirmed": conf, "not_confirmed": notc}


def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, settings: StudySettings | None = None,
        resume: bool = False) -> dict:
    """Run the study; returns the JSON summary. Each section is stored in ``out_dir/stages``;
    ``resume`` reuses those of the same settings (:class:`studies._common.StudyStages`)."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    summary = {"case": CASE, "study": "qlv_dacron", "quick": bool(quick),
               "parameters": {"table_6_1": TABLE_6_1, "table_6_2": TABLE_6_2,
                              "table_6_3": {d: dict(zip(("tau1", "tau2", "a"), v))
                                            for d, v in PUBLISHED_TABLE_6_3.items()},
                              "ramps": {d: dataclasses.asdict(r)
                                        for d, r in F.PUBLISHED_RAMPS.items()}},
               "settings": dataclasses.asdict(st)}
    stages = StudyStages(out_dir, {"study": "qlv_dacron", "settings": st}, resume, log)
    sections = [("relaxation", relaxation_section), ("dynamic_moduli", moduli_section),
                ("fit", fit_section)] + ([("coverage", coverage_section)] if st.n_seeds else []) \
        + ([("table_6_2_check", table_6_2_section)] if st.table_6_2_check else []) \
        + [("damping", damping_section)]
    for key, section in sections:
        summary[key] = stages.run(key, lambda: section(st, out_dir, files), files)
    summary["n_states"] = summary["damping"].get("n_states")
    summary["findings"] = findings(summary)
    cpu = time.process_time() - cpu0
    summary["timing"] = {"build_s": summary["damping"].get("build_s"),
                         "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                         "steps": None, "cpu_per_step_s": None}
    summary["files"] = files
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="one noise sample, no coverage check", out_dir=DEFAULT_OUT_DIR,
                      outputs="figures, data and section summaries")
    ap.add_argument("--formats", default="png", help="figure types, comma separated "
                    "(png, svg, pdf)")
    ap.add_argument("--n-seeds", type=int, default=None, help="noise samples of the coverage "
                    "check (full run)")
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    st = QUICK if args.quick else StudySettings()
    changes = {"formats": parse_formats(args.formats)}
    if args.n_seeds is not None:
        changes["n_seeds"] = args.n_seeds
    st = dataclasses.replace(st, **changes)
    out = run(quick=args.quick, out_dir=args.out_dir, settings=st, resume=args.resume)
    write_summary(out, args.json, args.out_dir, "qlv_dacron", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
