"""Study: woven-Dacron graft conveying pulsatile flow with pulse-wave propagation (case
``dacron-pulsewave``; after Tubaldi, Amabili & Païdoussis, J. Sound Vib. 2017 and J. Biomech. Eng.
2018; docs/physics.md §2, §4.1, §4.3, §5.2, §6, §7, §8, §9).

The graft (L = 180 mm, R = 15 mm, h = 0.361 mm, orthotropic, end springs) carries the first
harmonic of the pulse: U(x, t) = Ū + a_v cos Ω(t − x/c0) + b_v sin Ω(t − x/c0) and the same form
for the transmural pressure about p̄ = 12253 Pa. The runtime parameter ``flow.Omega`` (rad/s) is the
excitation frequency: the study continues it around the first axisymmetric natural frequency
ω1,0 (≈ 225 rad/s) and around 2ω1,0 (where w2,0 resonates, ω2,0 ≈ 2ω1,0). In this order:

1. **Static state and natural frequencies** at the mean loads with the mean flow (physics.md §8,
   :mod:`casfsi.analysis.modes`), beside the reference values (35.76, 71.82, ... Hz; max w/h 1.838).
2. **Time responses with and without wave propagation** (c0 = 3.6 m/s, Moens–Korteweg, ∞) at the
   physiological Ω of the case (6.58 rad/s) and at Ω = ω1,0: CVODES after the transient.
3. **Frequency responses** of w1,0 and w2,0 (half peak-to-peak amplitude over the period, /h) for
   the three c0, near ω1,0 and near 2ω1,0: periodic orbits by collocation, started from a
   simulated orbit at the low end of each window and continued in Ω
   (:class:`~casfsi.continuation.PeriodicProblem`), LP/BP/PD/TR located, Floquet stability.
4. **Poincaré bifurcation diagrams** (stroboscopic, t = kT) in Ω near ω1,0 and near 2ω1,0
   (:func:`casfsi.dynamics.bifurcation_diagram`), each step classified from its section points
   and its Lyapunov exponents (:func:`casfsi.dynamics.lyapunov_spectrum`,
   :func:`casfsi.dynamics.classify`: periodic(k), quasi-periodic, chaotic, hyperchaotic).
5. **Effect of the damping ratio**: the frequency responses for several ζ.
6. **Ablation** (physics.md §7.5): static state, frequencies, response peaks and special points with
   ``pulse_wave.flux_terms`` off and on — only when the pulse-wave physics is in the model.

**Which model.** A finite ``flow.wave_speed`` needs the pulse-wave terms of physics.md §7. A System
built without them warns and falls back to uniform U(t), p(t) (``system.meta["warnings"]``); the
study records, for every c0, which model produced its numbers (``"models"`` in the summary:
``"pulse-wave"`` or ``"fallback-uniform"``; ``"no-wave"`` for c0 = ∞), and skips the ablation
on the fallback.

Run: ``python -m studies.dacron_pulsewave [--quick] --json PATH --out-dir DIR [--resume]``;
``--claim 3 [--quick]`` checks the reference's claim 3 instead (:func:`run_claim3`: n = 2
bifurcations with and without pulse waves at ζ = 0.1, the damping threshold ζc per wave speed
from the (Ω, ζ) curves of the n = 2 PD points, the equivalent-damping factor) and writes the
record of :mod:`studies.claims` (``--quick``: the 16-dof :data:`CLAIM_BASIS`).
``quick=True`` uses a 6-coordinate axisymmetric basis (w1,0 w2,0 w3,0 and u1,0 u2,0 u3,0) and
coarse settings; the full run uses the 51-dof case (its Poincaré diagrams the 12-dof
:data:`POINCARE_BASIS`, see there; ``--poincare-basis study`` for the case basis). Branches (``Branch.save``), diagrams (``Diagram.save``), trajectories and a partial JSON
summary go to ``out_dir`` as they are computed; figures are PNG (``--formats png,svg,pdf``).
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import casfsi
from casfsi.continuation import ContinuationSettings, PeriodicProblem, continue_branch
from studies._common import (StudyStages, add_resume_argument, parse_formats, pyplot,
                             study_parser, write_summary)
from studies.claims import add_claim_arguments

DEFAULT_OUT_DIR = Path("out/studies/dacron_pulsewave")
CASE = "dacron-pulsewave"
MOENS_KORTEWEG = "moens-korteweg"
INFINITE = "infinite"

#: Reduced basis of the quick mode: the axisymmetric w1,0 w2,0 w3,0 with u1,0 u2,0 u3,0 (the
#: n = 2 pair w1,2,c/s with its u, v doubles the states and makes each collocation step with
#: the pulse-wave terms ~20x dearer; it stays at rest at ζ = 0.1 in any case: full mode).
QUICK_BASIS = {"basis.u": [{"m": [1, 2, 3], "n": [0]}], "basis.v": None,
               "basis.w": [{"m": [1, 2, 3], "n": [0]}]}

#: Basis of the full run's Poincaré diagrams (12 dof): axisymmetric w m = 1..4, u m = 1..3 and the
#: lowest n = 2 group (w m = 1, 2; u m = 1; v m = 1, 2; cos family), whose w1,2,c (73.4 Hz) is
#: the asymmetric mode nearest 2ω1,0. The 51-dof case costs ≈ 0.7 s of CVODES per forcing period
#: near ω1,0 (stiff in-plane modes), so one classified diagram step (transient + record +
#: Lyapunov periods) would take ≈ 30 min there; the frequency responses (with Floquet
#: multipliers of all 102 states) stay on the case basis.
POINCARE_BASIS = {"basis.w": [{"m": [1, 2, 3, 4], "n": [0]},
                              {"m": [1, 2], "n": [2], "family": "c"}],
                  "basis.u": [{"m": [1, 2, 3], "n": [0]}, {"m": [1], "n": [2], "family": "c"}],
                  "basis.v": [{"m": [1, 2], "n": [2], "family": "c"}]}

#: Mean-flow natural frequencies of the reference (Hz) and its static max w/h (51 dof).
REFERENCE_HZ = {"w1,0": 35.76, "w2,0": 71.82, "w1,2,c": 73.45, "w2,2,c": 75.44, "u1,0": 76.11}
REFERENCE_STATIC_W_OVER_H = 1.838
FALLBACK_MARK = "pulse-wave propagation (docs/physics.md §7) is not implemented"


@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    wave_speeds : c0 values, m/s, or "moens-korteweg" / "infinite"
    window_1, window_2 : (lo, hi) Ω ranges of the frequency responses in units of ω1,0 (the
        model's own mean-flow frequency), near ω1,0 and near 2ω1,0
    ntst, ncol : collocation mesh
    floquet_method : multipliers of the collocation orbits ("product": the monodromy product of
        the condensed transfer matrices; "auto" switches to the dense block-cyclic QZ pencil
        near the unit circle, ~10 s per point at 24 states, ntst = 30)
    ds_max : largest arclength step of the Ω continuation (rad/s-like units)
    max_steps : step limit of each continuation
    zetas : damping ratios of step 5 (the first is the case's, reused from step 3)
    damping_wave_speed : c0 of step 5 and of the Poincaré diagrams
    poincare_windows : Ω/ω1,0 ranges of the Poincaré diagrams
    poincare_points : Ω values per diagram
    poincare_zeta : damping ratio of the diagrams (None: the case's)
    poincare_basis : "reduced" (:data:`POINCARE_BASIS`, the full run's default) or "study" (the
        basis of the frequency responses; the quick basis in quick mode either way)
    poincare_transient, poincare_record : forcing periods discarded / recorded per step
    lyap_exponents, lyap_periods : number of Lyapunov exponents and averaging periods per step
    crosscheck_periods : transient periods of the integration cross-check of step 3
    sim_rtol : CVODES relative tolerance of the integrations
    ablation : run step 6 (needs the pulse-wave physics)
    ablation_windows : frequency-response windows of step 6 ("near_w10", "near_2w10")
    formats : figure file formats
    """
    wave_speeds: tuple = (3.6, MOENS_KORTEWEG, INFINITE)
    window_1: tuple = (0.75, 1.25)
    window_2: tuple = (1.75, 2.35)
    ntst: int = 30
    ncol: int = 4
    ds_max: float = 6.0
    floquet_method: str = "product"
    max_steps: int = 400
    zetas: tuple = (0.1, 0.05)
    damping_wave_speed: object = MOENS_KORTEWEG
    poincare_windows: tuple = ((0.85, 1.15), (1.8, 2.4))
    poincare_points: int = 13
    poincare_zeta: float | None = 0.05
    poincare_basis: str = "reduced"
    poincare_transient: int = 200
    poincare_record: int = 48
    lyap_exponents: int = 3
    lyap_periods: int = 200
    crosscheck_periods: int = 80
    sim_rtol: float = 1e-9
    ablation: bool = True
    ablation_windows: tuple = ("near_w10", "near_2w10")
    formats: tuple = ("png",)

    def __post_init__(self):
        for name in ("window_1", "window_2"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi:
                raise ValueError(f"{name}: need 0 < lo < hi, got {lo}, {hi}")
        if not self.zetas or any(z <= 0 for z in self.zetas):
            raise ValueError(f"zetas must be positive, got {self.zetas}")
        if self.poincare_points < 0:
            raise ValueError(f"poincare_points must be >= 0, got {self.poincare_points}")
        if self.poincare_basis not in ("reduced", "study"):
            raise ValueError(f"poincare_basis must be 'reduced' or 'study', got "
                             f"{self.poincare_basis!r}")


QUICK = StudySettings(window_1=(0.8, 1.2), window_2=(1.8, 2.3), ntst=30, ds_max=12.0,
                      max_steps=120, zetas=(0.1, 0.05), poincare_windows=((1.8, 2.2),),
                      poincare_zeta=0.05, poincare_points=3, poincare_transient=80, poincare_record=24,
                      lyap_exponents=2, lyap_periods=100, crosscheck_periods=80, sim_rtol=1e-8,
                      ablation_windows=("near_w10",))


def log(msg: str) -> None:
    print(f"[dacron_pulsewave] {msg}", flush=True)


# ====================================================================== model
def c0_label(c0) -> str:
    """Readable name of a wave speed: "3.6 m/s", "Moens-Korteweg", "infinite"."""
    if c0 == MOENS_KORTEWEG:
        return "Moens-Korteweg"
    if c0 == INFINITE:
        return "infinite"
    return f"{float(c0):g} m/s"


def _tag(x: float) -> str:
    """A number for file names, without a dot: 3.6 -> "3p6"."""
    return f"{float(x):g}".replace(".", "p")


def c0_key(c0) -> str:
    """File-name key of a wave speed: "c3p6", "cMK", "cinf"."""
    names = {MOENS_KORTEWEG: "cMK", INFINITE: "cinf"}
    return names[c0] if c0 in names else f"c{_tag(c0)}"


def moens_korteweg(case) -> float:
    """c0 = √(E_θ h / (2 ρ_F R)) (docs/physics.md §7.1, Eq. 4.13), m/s."""
    return math.sqrt(case.material.E_theta * case.structure.h
                     / (2 * case.fluid.rho * case.structure.R))


def build_case(quick: bool, c0=MOENS_KORTEWEG, extra: dict | None = None):
    """The case with wave speed ``c0`` (and the quick basis, and any ``extra`` overrides)."""
    ov = dict(QUICK_BASIS) if quick else {}
    ov["flow.wave_speed"] = c0
    ov.update(extra or {})
    return casfsi.load_case(CASE, ov)


def model_kind(system) -> str:
    """"pulse-wave" (physics.md §7 terms in the equations), "fallback-uniform" (finite c0 requested
    but uniform U(t), p(t) used: ``meta["warnings"]``), or "no-wave" (c0 = ∞)."""
    c0 = getattr(system.case.flow, "wave_speed", math.inf)
    if c0 is None or (isinstance(c0, float) and math.isinf(c0)) or c0 == INFINITE:
        return "no-wave"
    if any(FALLBACK_MARK in w for w in system.meta.get("warnings", [])):
        return "fallback-uniform"
    return "pulse-wave"


class Models:
    """One System per (c0, extra overrides), built on demand and kept (builds are cached by
    content hash, so a repeated model costs only its symbolic construction). MX backend: the
    collocation kernels and CVODES call the compiled right-hand side and Jacobian instead of
    inlining the shell polynomial (24 states: 0.03 s instead of 0.8 s per collocation
    Jacobian)."""

    def __init__(self, quick: bool):
        self.quick = quick
        self._systems: dict = {}
        self.build_s = 0.0

    def system(self, c0, extra: dict | None = None):
        key = (c0_key(c0), json.dumps(extra or {}, sort_keys=True))
        if key not in self._systems:
            import warnings
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")      # recorded in meta["warnings"]
                s = casfsi.System.from_case(build_case(self.quick, c0, extra), backend="mx")
            dt = time.perf_counter() - t0
            self.build_s += dt
            log(f"  model c0 = {c0_label(c0)}{' ' + key[1] if extra else ''}: {s.n_states} states,"
                f" {model_kind(s)}, built in {dt:.1f} s")
            self._systems[key] = s
        return self._systems[key]


def static_start(system, p) -> np.ndarray:
    """State (q*, 0) of the static equilibrium under the mean loads with the mean flow."""
    from casfsi.analysis import modes as md
    st = md.static_state(system, mean_params(system, p), "mean")
    if st.status != "converged":
        raise RuntimeError(f"static state not reached: {st.message}")
    return np.concatenate([st.q, np.zeros(system.n_states - st.q.size)])


def half_range(record: dict, label: str) -> float:
    """(max − min)/2 over the period of coordinate ``label`` (vibration amplitude, m)."""
    return 0.5 * (record["max"][label] - record["min"][label])


# ====================================================================== step 1
def mean_params(system, p=None) -> np.ndarray:
    """Parameters with every pulsation harmonic set to 0 (the mean loads and the mean flow):
    U(x, t) = Ū, p_m(x, t) = p̄ (no wave left to propagate)."""
    harm = [k for k in system.param_names
            if k.startswith(("flow.a_v[", "flow.b_v[", "pressure.a_p[", "pressure.b_p["))]
    base = system.params(p) if p is None or isinstance(p, dict) else np.asarray(p, float)
    return system.params({k: 0.0 for k in harm}, base=base)


def static_and_frequencies(system, n_modes: int = 8) -> dict:
    """Static state and mean-flow natural frequencies (physics §8) under the mean loads (harmonics
    off: :func:`mean_params`), against the reference."""
    from casfsi.analysis import modes as md
    res = md.run_modes(system, p=mean_params(system), flow="mean")
    rows = []
    for m in res["modes"][:n_modes]:
        lab = m["dominant"]
        rows.append({"label": lab, "omega": m["omega"], "f_hz": m["f_hz"],
                     "reference_hz": REFERENCE_HZ.get(lab)})
    w10 = next(r["omega"] for r in rows if r["label"] == "w1,0")
    st = res["static"]
    log(f"step 1: static max w/h = {st['max_w_over_h']:.4f} (reference "
        f"{REFERENCE_STATIC_W_OVER_H}); mean-flow frequencies (Hz):")
    for r in rows:
        ref = f"{r['reference_hz']:.2f}" if r["reference_hz"] else "-"
        log(f"  {r['label']:8s} {r['f_hz']:9.3f}   reference {ref}")
    return {"modes": rows, "omega_10": w10, "f_10_hz": w10 / (2 * math.pi),
            "omega_20": next((r["omega"] for r in rows if r["label"] == "w2,0"), None),
            "static": {k: st[k] for k in ("status", "max_w_over_h", "coordinates_over_h",
                                          "w_over_h_at")},
            "wall_s": res["wall_s"]}


# ====================================================================== step 2
def time_response(system, p, x0, Omega, st: StudySettings, periods: float = 3.0,
                  samples: int = 200):
    """CVODES response at Ω after a transient of 18/(ζ ω) s (decay to ~1e-8): Trajectory."""
    from casfsi.dynamics import IntegratorSettings, simulate
    pp = system.params({"flow.Omega": Omega}, base=p)
    zeta = pp[system.param_index("damping.zeta")]
    T = 2 * math.pi / Omega
    transient = max(2.0, math.ceil(18.0 / (zeta * 200.0) / T))
    ist = IntegratorSettings(rtol=st.sim_rtol, atol=1e-12)
    return simulate(system, x0, pp, periods=periods, samples_per_period=samples,
                    transient=transient, settings=ist)


def time_responses(models: Models, freq: dict, st: StudySettings, out_dir: Path,
                   files: list) -> dict:
    """w1,0/h and w2,0/h over three periods at the case Ω and at Ω = ω1,0, for each c0."""
    out = {}
    trajs = {}
    for c0 in st.wave_speeds:
        s = models.system(c0)
        p = s.params(None)
        x0 = static_start(s, p)
        h = s.case.structure.h
        for name, Om in (("physiological", float(p[s.param_index("flow.Omega")])),
                         ("resonance", freq["omega_10"])):
            t0 = time.perf_counter()
            tr = time_response(s, p, x0, Om, st)
            key = f"{name}_{c0_key(c0)}"
            trajs[key] = (tr, c0, Om)
            path = tr.save(out_dir / f"time_{key}.npz")
            files.append(str(path))
            row = {"c0": c0_label(c0), "Omega": Om, "model": model_kind(s),
                   "status": tr.status, "wall_s": time.perf_counter() - t0}
            for lab in ("w1,0", "w2,0"):
                x = tr[lab] / h
                row[lab] = {"mean_over_h": float(np.mean(x)),
                            "half_range_over_h": float(0.5 * (x.max() - x.min()))}
            out[key] = row
            log(f"step 2: {name} Ω = {Om:.3f} rad/s, c0 = {c0_label(c0)}: w1,0/h "
                f"{row['w1,0']['mean_over_h']:.4f} ± {row['w1,0']['half_range_over_h']:.4f}, "
                f"w2,0/h {row['w2,0']['mean_over_h']:.4f} ± "
                f"{row['w2,0']['half_range_over_h']:.4f} ({row['wall_s']:.1f} s)")
    _time_figure(trajs, freq, models, out_dir, files, st)
    return out


# ====================================================================== step 3
class FrequencyResponses:
    """Frequency-response runs sharing one compiled PeriodicProblem per System."""

    def __init__(self, st: StudySettings):
        self.st = st
        self._problems: dict = {}

    def problem(self, system, p) -> PeriodicProblem:
        key = id(system)
        if key not in self._problems:
            self._problems[key] = PeriodicProblem(system, "flow.Omega", self.st.ntst,
                                                  self.st.ncol, params=p,
                                                  floquet_method=self.st.floquet_method)
            return self._problems[key]
        return self._problems[key].with_mesh(params=p)

    def run(self, system, p, lo: float, hi: float, x_static):
        """Periodic orbits from Ω = lo up to hi: (Branch, PeriodicProblem), started from a
        simulated orbit at lo."""
        prob = self.problem(system, p)
        u0 = simulated_orbit(prob, system, p, lo, x_static, self.st.sim_rtol)
        sett = ContinuationSettings(ds=1.0, ds_max=self.st.ds_max, max_steps=self.st.max_steps,
                                    lam_min=lo, lam_max=hi, direction=1,
                                    detect={"LP", "BP", "PD", "TR"})
        return continue_branch(prob, u0, lo, sett), prob


def simulated_orbit(prob: PeriodicProblem, system, p, Omega: float, x0, rtol: float):
    """Collocation unknowns u of the steady orbit at Ω from a compiled CVODES run
    (:func:`casfsi.dynamics.simulate`, transient 18/(ζ·200 s⁻¹) s: decayed to ~1e-8), then one
    more period recorded at the problem's node times (:meth:`PeriodicProblem.node_times`, any
    mesh and any nodes: equispaced, Lobatto or Radau)."""
    from casfsi.dynamics import IntegratorSettings, integrate, simulate
    tau = np.asarray(prob.node_times(), float)
    pp = system.params({"flow.Omega": Omega}, base=p)
    zeta = pp[system.param_index("damping.zeta")]
    periods = max(20, int(math.ceil(18.0 / (zeta * 200.0) * Omega / (2 * math.pi))))
    ist = IntegratorSettings(rtol=rtol, atol=1e-12)
    T = 2 * math.pi / Omega
    tr = simulate(system, x0, pp, periods=1, samples_per_period=1, transient=periods,
                  settings=ist)
    t_start = float(tr.t[0])
    orbit = integrate(system, np.asarray(tr.x[0], float), t_start + T * tau, pp, ist)
    if not (tr.ok and orbit.ok):
        raise RuntimeError(f"simulated_orbit: CVODES stopped at Ω = {Omega:g} rad/s "
                           f"({tr.message if not tr.ok else orbit.message}); change "
                           f"StudySettings.sim_rtol")
    X = np.array(orbit.x, float)
    X[-1] = X[0]
    return X.ravel()


def branch_summary(branch, h: float, w10: float) -> dict:
    """Peaks of w1,0 and w2,0 (half range / h, at Ω/ω1,0) and the special points."""
    lam = np.array([pt.lam for pt in branch.points])
    out = {"status": branch.status, "n_points": len(branch.points)}
    for lab in ("w1,0", "w2,0"):
        A = np.array([half_range(pt.record, lab) for pt in branch.points]) / h
        k = int(np.argmax(A))
        out[f"peak_{lab}"] = {"amplitude_over_h": float(A[k]), "Omega": float(lam[k]),
                              "Omega_over_omega10": float(lam[k] / w10),
                              "stable": bool(branch.points[k].stability.stable)
                              if branch.points[k].stability is not None else None}
    out["special_points"] = [_special(sp, h, w10) for sp in branch.special]
    out["n_unstable"] = int(sum(1 for pt in branch.points
                                if pt.stability is not None and not pt.stability.stable))
    return out


def _special(sp, h: float, w10: float) -> dict:
    pt = sp.point
    d = {"kind": sp.kind.value, "index": int(sp.index), "status": sp.status,
         "params": dict(pt.params), "Omega": float(pt.lam),
         "Omega_over_omega10": float(pt.lam / w10),
         "amplitude": dict(pt.record.get("amplitude", {})),
         "w1,0_over_h": half_range(pt.record, "w1,0") / h,
         "w2,0_over_h": half_range(pt.record, "w2,0") / h}
    if pt.stability is not None:
        vals = np.asarray(pt.stability.values)
        order = np.argsort(-np.abs(vals))[:6]
        d["multipliers"] = [[float(v.real), float(v.imag)] for v in vals[order]]
    return d


def frequency_responses(models: Models, frs: FrequencyResponses, freq: dict,
                        st: StudySettings, out_dir: Path, files: list, zeta=None,
                        wave_speeds=None, tag: str = "frc", extra: dict | None = None,
                        windows=("near_w10", "near_2w10")) -> dict:
    """Both windows for every c0 (at ``zeta``, default the case's); branches saved as run."""
    w10 = freq["omega_10"]
    out = {}
    for c0 in (wave_speeds or st.wave_speeds):
        s = models.system(c0, extra)
        h = s.case.structure.h
        p = s.params(None if zeta is None else {"damping.zeta": zeta})
        x0 = static_start(s, p)
        for wname, (a, b) in (("near_w10", st.window_1), ("near_2w10", st.window_2)):
            if wname not in windows:
                continue
            t0 = time.perf_counter()
            br, prob = frs.run(s, p, a * w10, b * w10, x0)
            key = f"{tag}_{wname}_{c0_key(c0)}"
            path = br.save(out_dir / f"{key}.npz")
            files.append(str(path))
            row = branch_summary(br, h, w10)
            row.update(c0=c0_label(c0), model=model_kind(s),
                       zeta=float(p[s.param_index("damping.zeta")]),
                       wall_s=time.perf_counter() - t0)
            row["_branch"], row["_problem"] = br, prob
            # what the figures need of the System (kept when the live problem is not stored)
            row["_h"], row["_dof"] = h, s.n_states // 2
            row["_j10"] = s.state_index("w1,0")
            out[key] = row
            sps = ", ".join(f"{d['kind']} {d['Omega_over_omega10']:.4f}"
                            for d in row["special_points"]) or "none"
            log(f"  {key}: {br.status} ({len(br.points)} pts, {row['wall_s']:.1f} s); peak "
                f"w1,0/h {row['peak_w1,0']['amplitude_over_h']:.3f} at Ω/ω1,0 = "
                f"{row['peak_w1,0']['Omega_over_omega10']:.4f}, w2,0/h "
                f"{row['peak_w2,0']['amplitude_over_h']:.3f} at "
                f"{row['peak_w2,0']['Omega_over_omega10']:.4f}; special: {sps}")
    return out


def crosscheck(models: Models, frc: dict, freq: dict, st: StudySettings) -> list:
    """Integration vs continuation: at the w1,0 peak of each c0's near-ω1,0 branch (stable
    there), CVODES from the static state for ``crosscheck_periods``, then the half range of
    w1,0 over one period against the collocation orbit's."""
    from casfsi.dynamics import IntegratorSettings, simulate
    rows = []
    for key, row in frc.items():
        if "near_w10" not in key or not row["peak_w1,0"]["stable"]:
            continue
        c0 = next(c for c in st.wave_speeds if c0_key(c) in key)
        s = models.system(c0)
        h = s.case.structure.h
        Om = row["peak_w1,0"]["Omega"]
        p = s.params({"flow.Omega": Om, "damping.zeta": row["zeta"]})
        x0 = static_start(s, p)
        t0 = time.perf_counter()
        tr = simulate(s, x0, p, periods=1, samples_per_period=256,
                      transient=st.crosscheck_periods,
                      settings=IntegratorSettings(rtol=st.sim_rtol, atol=1e-12))
        x = tr["w1,0"]
        A_sim = 0.5 * (x.max() - x.min()) / h
        A_cont = row["peak_w1,0"]["amplitude_over_h"]
        rows.append({"key": key, "c0": row["c0"], "Omega": Om, "amplitude_integration": A_sim,
                     "amplitude_continuation": A_cont,
                     "relative_difference": A_sim / A_cont - 1.0,
                     "wall_s": time.perf_counter() - t0})
        log(f"  cross-check {key}: integration {A_sim:.5f} h, continuation {A_cont:.5f} h "
            f"(relative difference {A_sim / A_cont - 1.0:.1e})")
    return rows


# ====================================================================== step 4
def classified_diagram(system, p, values, x0, st: StudySettings, out_dir: Path, name: str,
                       files: list) -> dict:
    """Stroboscopic diagram in Ω (up sweep), then at each step the ``lyap_exponents`` largest
    Lyapunov exponents from the step's final state and the classification."""
    from casfsi.dynamics import (ClassifySettings, DiagramSettings, IntegratorSettings,
                                 LyapunovSettings, bifurcation_diagram, classify,
                                 lyapunov_spectrum)
    ist = IntegratorSettings(rtol=st.sim_rtol, atol=1e-12)
    ds = DiagramSettings(transient=st.poincare_transient, record=st.poincare_record,
                         perturbation=1e-6, first_transient=2 * st.poincare_transient)
    t0 = time.perf_counter()
    d = bifurcation_diagram(system, "flow.Omega", values, x0, p, ds, ist, progress=False,
                            checkpoint_dir=out_dir / f"checkpoint_{name}")
    files.append(str(d.save(out_dir / f"{name}.npz")))
    ls = LyapunovSettings(n_exponents=st.lyap_exponents, transient=0.0,
                          duration=st.lyap_periods,
                          integrator=IntegratorSettings(rtol=st.sim_rtol, atol=1e-12))
    h = system.case.structure.h
    i10 = system.state_index("w1,0")
    rows = []
    for k, (v, P, xf) in enumerate(zip(d.values, d.points, d.finals)):
        pk = system.params({"flow.Omega": float(v)}, base=p)
        lyap = lyapunov_spectrum(system, xf, pk, ls)
        ok = lyap.status == "ok"
        c = classify(P, lyap.exponents if ok else None, forced=True,
                     spread=lyap.spread if ok else None,
                     settings=ClassifySettings(period_tol=1e-5))
        rows.append({"Omega": float(v), "Omega_over_omega10": None, "kind": c.kind.value,
                     "label": c.label, "period": c.period,
                     "exponents": [float(e) for e in lyap.exponents],
                     "spread": [float(e) for e in lyap.spread],
                     "section_w10_over_h": [float(x) for x in np.asarray(P)[-8:, i10] / h]})
        log(f"    {name} Ω = {v:.3f}: {c.label}, λ = "
            f"{np.array2string(lyap.exponents, precision=3)} 1/s")
        _write_partial(out_dir / f"{name}_classification.json", rows)
    return {"diagram": d, "rows": rows, "wall_s": time.perf_counter() - t0}


def intervals(rows: list) -> list:
    """Consecutive Ω steps of equal classification label merged: [{label, from, to, n,
    max_lambda1}] (Ω/ω1,0 bounds of the swept values, largest leading exponent, 1/s)."""
    out = []
    for r in rows:
        if out and out[-1]["label"] == r["label"]:
            iv = out[-1]
            iv["to"] = r["Omega_over_omega10"]
            iv["n"] += 1
            iv["max_lambda1"] = max(iv["max_lambda1"], r["exponents"][0])
        else:
            out.append({"label": r["label"], "kind": r["kind"], "from": r["Omega_over_omega10"],
                        "to": r["Omega_over_omega10"], "n": 1,
                        "max_lambda1": r["exponents"][0]})
    return out


def poincare_diagrams(models: Models, freq: dict, st: StudySettings, out_dir: Path,
                      files: list) -> dict:
    """Classified diagrams in each ``poincare_windows`` range (c0 = damping_wave_speed)."""
    extra = POINCARE_BASIS if (st.poincare_basis == "reduced" and not models.quick) else None
    s = models.system(st.damping_wave_speed, extra)
    w10 = freq["omega_10"]
    p = s.params(None if st.poincare_zeta is None else {"damping.zeta": st.poincare_zeta})
    basis = f"{s.n_states // 2} dof ({'reduced' if extra else 'study'} basis)"
    out = {}
    for lo, hi in st.poincare_windows:
        name = f"poincare_{_tag(lo)}_{_tag(hi)}_{c0_key(st.damping_wave_speed)}"
        values = np.linspace(lo, hi, st.poincare_points) * w10
        log(f"step 4: Poincaré diagram {name}: Ω/ω1,0 from {lo} to {hi} "
            f"({len(values)} values), ζ = {p[s.param_index('damping.zeta')]:g}, {basis}")
        # start: the static state plus a small asymmetric kick (n = 2 modes may grow)
        x0 = static_start(s, p)
        for lab in s.labels[:s.n_states // 2]:
            if lab.startswith("w") and not lab.endswith(",0"):
                x0[s.state_index(lab)] += 1e-3 * s.case.structure.h
        res = classified_diagram(s, p, values, x0, st, out_dir, name, files)
        for r in res["rows"]:
            r["Omega_over_omega10"] = r["Omega"] / w10
        res["intervals"] = intervals(res["rows"])
        res["zeta"] = float(p[s.param_index("damping.zeta")])
        res["c0"] = c0_label(st.damping_wave_speed)
        res["model"] = model_kind(s)
        res["basis"] = basis
        out[name] = res
        log("  intervals: " + "; ".join(
            f"{iv['label']} [{iv['from']:.4f}, {iv['to']:.4f}] λ1max {iv['max_lambda1']:.3g}"
            for iv in res["intervals"]))
    return out


# ====================================================================== step 6
def ablation(models: Models, frs: FrequencyResponses, freq: dict, st: StudySettings,
             out_dir: Path, files: list, frc: dict | None = None) -> dict:
    """docs/physics.md §7.5: static state, frequencies, response peaks and special points with
    ``pulse_wave.flux_terms`` off and on (c0 = Moens–Korteweg, near ω1,0 and 2ω1,0). When the
    case has the flux terms off and the step-3 branches ``frc`` at the same ζ cover a window,
    those branches are the flux-off side (no second continuation of the same System)."""
    c0 = MOENS_KORTEWEG
    base = models.system(c0)
    if model_kind(base) != "pulse-wave":
        msg = ("skipped: the model has no pulse-wave terms yet (fallback to uniform U(t), "
               "p(t)); the flux-term ablation is meaningless on it")
        log("step 6: " + msg)
        return {"status": "skipped", "message": msg}
    out = {"status": "ok", "c0": c0_label(c0)}
    for name, extra in (("flux_off", {"pulse_wave.flux_terms": False}),
                        ("flux_on", {"pulse_wave.flux_terms": True})):
        s = models.system(c0, extra)
        fq = static_and_frequencies(s)
        fr, todo = {}, tuple(st.ablation_windows)
        if name == "flux_off" and frc and not base.case.pulse_wave.flux_terms:
            fr = {k: v for k, v in frc.items() if k.endswith(f"_{c0_key(c0)}")
                  and any(f"_{w}_" in k for w in todo)}
            todo = tuple(w for w in todo if not any(f"_{w}_" in k for k in fr))
            if fr:
                log(f"  ablation flux_off: step-3 branches reused ({', '.join(fr)})")
        if todo:
            fr.update(frequency_responses(models, frs, freq, st, out_dir, files,
                                          wave_speeds=[c0], tag=f"ablation_{name}",
                                          extra=extra, windows=todo))
        out[name] = {"static_max_w_over_h": fq["static"]["max_w_over_h"],
                     "frequencies_hz": {r["label"]: r["f_hz"] for r in fq["modes"]},
                     "frc": {k: _public(v) for k, v in fr.items()}}
    out["differences"] = _ablation_differences(out["flux_off"], out["flux_on"])
    return out


def _ablation_differences(off: dict, on: dict) -> dict:
    """on − off: static max w/h, frequencies (Hz), and per window the peaks (/h) and the
    special points [(kind, Ω/ω1,0)] of both."""
    d = {"static_max_w_over_h": on["static_max_w_over_h"] - off["static_max_w_over_h"],
         "frequencies_hz": {k: on["frequencies_hz"][k] - v
                            for k, v in off["frequencies_hz"].items() if k in on["frequencies_hz"]}}
    for wname in ("near_w10", "near_2w10"):
        a = next((v for k, v in off["frc"].items() if f"_{wname}_" in k), None)
        b = next((v for k, v in on["frc"].items() if f"_{wname}_" in k), None)
        if a is None or b is None:
            continue
        d[wname] = {f"peak_{lab}_over_h": b[f"peak_{lab}"]["amplitude_over_h"]
                    - a[f"peak_{lab}"]["amplitude_over_h"] for lab in ("w1,0", "w2,0")}
        d[wname]["special_off"] = [(x["kind"], x["Omega_over_omega10"])
                                   for x in a["special_points"]]
        d[wname]["special_on"] = [(x["kind"], x["Omega_over_omega10"])
                                  for x in b["special_points"]]
    return d


# ====================================================================== figures
def _save_figure(fig, path: Path, files: list, formats=("png",)) -> Path:
    """Lay out, save (120 dpi) in each format, close and record a figure."""
    fig.tight_layout()
    for fmt in formats:
        q = path.with_suffix("." + fmt)
        fig.savefig(q, dpi=120)
        files.append(str(q))
    pyplot().close(fig)
    log(f"  figure {path.with_suffix('.' + formats[0])}")
    return path


def _time_figure(trajs, freq, models, out_dir, files, st):
    plt = pyplot()
    for name in ("physiological", "resonance"):
        fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
        for key, (tr, c0, Om) in trajs.items():
            if not key.startswith(name):
                continue
            h = models.system(c0).case.structure.h
            T = 2 * math.pi / Om
            tt = (tr.t - tr.t[0]) / T
            for ax, lab in zip(axes, ("w1,0", "w2,0")):
                ax.plot(tt, tr[lab] / h, label=f"c0 = {c0_label(c0)} "
                                              f"({model_kind(models.system(c0))})")
                ax.set_ylabel(f"{lab} / h")
                ax.grid(True, alpha=0.3)
        axes[0].set_title(f"steady response at Ω = {Om:.2f} rad/s = {Om / freq['omega_10']:.3f}"
                          f" ω1,0")
        axes[1].set_xlabel("(t − t0) / T,  T = 2π/Ω")
        axes[0].legend(fontsize=7)
        _save_figure(fig, out_dir / f"time_response_{name}", files, st.formats)


def _frc_figure(frc: dict, freq: dict, out_dir: Path, files: list, st: StudySettings,
                name: str, title: str, label_of):
    """Two panels (w1,0, w2,0) of half range / h vs Ω/ω1,0: stable solid, unstable dashed,
    special points labelled; one colour per run (``label_of(row)`` its legend)."""
    from casfsi.plotting import plot_branch
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    w10 = freq["omega_10"]
    runs = {}
    for key, row in frc.items():
        runs.setdefault(label_of(row), []).append(row)
    colors = [f"C{k}" for k in range(len(runs))]
    for ax, lab in zip(axes, ("w1,0", "w2,0")):
        for (lname, rows), col in zip(runs.items(), colors):
            h = rows[0]["_h"]
            brs = [r["_branch"] for r in rows]
            plot_branch(brs, y=lambda pt, lab=lab, h=h: half_range(pt.record, lab) / h, ax=ax,
                        x_scale=1.0 / w10, names=[lname] + [None] * (len(brs) - 1),
                        colors=[col] * len(brs))
        ax.set_xlabel("Ω / ω1,0")
        ax.set_ylabel(f"{lab}: (max − min)/2 over the period / h")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title, fontsize=9)
    _dedupe_legend(axes[0])
    axes[1].get_legend() and axes[1].get_legend().remove()
    _save_figure(fig, out_dir / name, files, st.formats)


def _dedupe_legend(ax):
    handles, labels = ax.get_legend_handles_labels()
    seen, h2, l2 = set(), [], []
    for h, l in zip(handles, labels):
        if l and l not in seen and not l.startswith("_"):
            seen.add(l)
            h2.append(h)
            l2.append(l)
    ax.legend(h2, l2, fontsize=7)


def _poincare_figure(res: dict, freq: dict, out_dir: Path, name: str, files: list,
                     st: StudySettings, frc_rows=()):
    """Section points of w1,0/h vs Ω/ω1,0 coloured by classification, λ1 below."""
    plt = pyplot()
    d = res["diagram"]
    h_ = None
    w10 = freq["omega_10"]
    i10 = list(d.labels).index("w1,0")
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1.3]})
    colors = {"periodic": "k", "quasi-periodic": "tab:blue", "chaotic": "tab:red",
              "hyperchaotic": "tab:purple", "unknown": "tab:gray"}
    seen = set()
    for v, P, r in zip(d.values, d.points, res["rows"]):
        h_ = h_ or res.get("h")
        y = np.asarray(P)[:, i10] / res["h"]
        lab = r["kind"] if r["kind"] != "periodic" else "periodic"
        ax.plot(np.full(y.size, v / w10), y, ".", ms=3, color=colors.get(lab, "k"),
                label=None if lab in seen else lab)
        seen.add(lab)
    for row in frc_rows:
        br = row["_branch"]
        j10 = row["_j10"]              # of the branch's own System (basis may differ)
        cont_label = f"continuation ({row['_dof']} dof), x(0)"
        xs = np.array([pt.lam / w10 for pt in br.points])
        ys = np.array([pt.u[j10] for pt in br.points]) / res["h"]
        stab = np.array([pt.stability is None or pt.stability.stable for pt in br.points])
        for j in range(len(xs) - 1):
            ax.plot(xs[j:j + 2], ys[j:j + 2], "-" if stab[j] and stab[j + 1] else "--",
                    color="tab:green", lw=1, label=cont_label if j == 0 else None)
        for sp in br.special:
            ax.annotate(sp.kind.value, (sp.point.lam / w10, sp.point.u[j10] / res["h"]),
                        fontsize=7, color="tab:green")
    ax.set_ylabel("w1,0 / h at t = kT")
    ax.set_title(f"Poincaré (stroboscopic) diagram, c0 = {res['c0']} ({res['model']}), "
                 f"ζ = {res['zeta']:g}\nsections: {res.get('basis', '')}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    lam = np.array([r["exponents"] for r in res["rows"]])
    om = np.array([r["Omega_over_omega10"] for r in res["rows"]])
    for j in range(lam.shape[1]):
        bx.plot(om, lam[:, j], "o-", ms=3, lw=0.8, label=f"λ{j + 1}")
    bx.axhline(0.0, color="k", lw=0.8)
    bx.set_xlabel("Ω / ω1,0")
    bx.set_ylabel("Lyapunov exp. (1/s)")
    bx.legend(fontsize=6, ncol=4)
    bx.grid(True, alpha=0.3)
    _save_figure(fig, out_dir / name, files, st.formats)


# ====================================================================== run
def _public(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("_")}


def _write_partial(path: Path, data) -> None:
    from casfsi.atomic import write_json
    write_json(path, data)


def _stored(rows: dict) -> dict:
    """Frequency-response rows as stored in a stage: without the live ``_problem``."""
    return {k: {kk: vv for kk, vv in v.items() if kk != "_problem"} for k, v in rows.items()}


def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR,
        settings: StudySettings | None = None, resume: bool = False) -> dict:
    """Run the study; returns the JSON summary (docs/architecture.md schema plus study keys).

    Each section (``models``: the summary's model data; ``frequencies``,
    ``time_responses``, ``frequency_responses`` (branches and the figures),
    ``crosscheck``, ``damping``, ``poincare``, ``ablation``) is stored in
    ``out_dir/stages`` when finished (:class:`studies._common.StudyStages`, keyed by quick
    and the settings; branches as ``.branch.npz``, without their live problems, which no
    later section needs); ``resume`` reuses those stored, so a resumed run recomputes only
    the unfinished sections and builds only the Systems they need; its summary equals the
    uninterrupted run's."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    timings = {}
    models = Models(quick)
    stages = StudyStages(out_dir, {"study": "dacron_pulsewave", "quick": bool(quick),
                                   "settings": st}, resume, log)
    warned: set = set()          # model warnings of the Systems built by the stored sections

    def stage(name, compute):
        """``compute()`` stored as stage ``name`` with the warnings of the Systems built so
        far (a resumed run that builds fewer Systems reports the same warnings)."""
        def section():
            result = compute()
            return {"result": result,
                    "warnings": sorted({w for sy in models._systems.values()
                                        for w in sy.meta.get("warnings", [])})}
        out = stages.run(name, section, files)
        warned.update(out["warnings"])
        return out["result"]

    log(f"case {CASE} ({'quick, reduced basis' if quick else 'case basis'})")
    c0_mk = moens_korteweg(build_case(quick, MOENS_KORTEWEG))

    def describe():
        s_mk = models.system(MOENS_KORTEWEG)
        return {"parameters": dict(zip(s_mk.param_names, map(float, s_mk.defaults))),
                "n_states": s_mk.n_states,
                "models": {c0_label(c0): model_kind(models.system(c0)) for c0 in st.wave_speeds}}
    meta = stage("models", describe)
    t0 = time.perf_counter()
    freq = stage("frequencies", lambda: static_and_frequencies(models.system(MOENS_KORTEWEG)))
    timings["frequencies_s"] = time.perf_counter() - t0
    partial = {"case": CASE, "quick": quick, "frequencies": freq}
    _write_partial(out_dir / "partial.json", partial)

    t0 = time.perf_counter()
    tresp = stage("time_responses", lambda: time_responses(models, freq, st, out_dir, files))
    timings["time_responses_s"] = time.perf_counter() - t0
    partial["time_responses"] = tresp
    _write_partial(out_dir / "partial.json", partial)

    log("step 3: frequency responses near ω1,0 and 2ω1,0 for each c0")
    t0 = time.perf_counter()
    frs = FrequencyResponses(st)

    def responses():
        frc = frequency_responses(models, frs, freq, st, out_dir, files)
        for wname, title in (("near_w10", "near ω1,0"), ("near_2w10", "near 2ω1,0")):
            rows = {k: v for k, v in frc.items() if wname + "_" in k}
            _frc_figure(rows, freq, out_dir, files, st, f"frequency_response_{wname}",
                        f"frequency responses {title}, ζ = {st.zetas[0]:g}: c0 = 3.6 m/s, "
                        f"Moens–Korteweg ({c0_mk:.2f} m/s), ∞",
                        lambda r: f"c0 = {r['c0']} ({r['model']})")
        return _stored(frc)
    frc = stage("frequency_responses", responses)
    timings["frequency_responses_s"] = time.perf_counter() - t0
    cc = stage("crosscheck", lambda: crosscheck(models, frc, freq, st))
    partial["frequency_responses"] = {k: _public(v) for k, v in frc.items()}
    partial["crosscheck"] = cc
    _write_partial(out_dir / "partial.json", partial)

    log("step 5: effect of the damping ratio (c0 = "
        f"{c0_label(st.damping_wave_speed)})")
    t0 = time.perf_counter()

    def damping_runs():
        damping = {f"zeta{_tag(st.zetas[0])}_{k}": v for k, v in frc.items()
                   if c0_key(st.damping_wave_speed) in k}
        for z in st.zetas[1:]:
            damping.update(frequency_responses(models, frs, freq, st, out_dir, files, zeta=z,
                                               wave_speeds=[st.damping_wave_speed],
                                               tag=f"zeta{_tag(z)}_frc"))
        for wname, title in (("near_w10", "near ω1,0"), ("near_2w10", "near 2ω1,0")):
            rows = {k: v for k, v in damping.items() if wname + "_" in k}
            _frc_figure(rows, freq, out_dir, files, st, f"damping_{wname}",
                        f"effect of ζ {title}, c0 = {c0_label(st.damping_wave_speed)}",
                        lambda r: f"ζ = {r['zeta']:g}")
        return _stored(damping)
    damping = stage("damping", damping_runs)
    timings["damping_s"] = time.perf_counter() - t0
    partial["damping"] = {k: _public(v) for k, v in damping.items()}
    _write_partial(out_dir / "partial.json", partial)

    pc = {}
    if st.poincare_points > 0:
        t0 = time.perf_counter()

        def diagrams():
            pc = poincare_diagrams(models, freq, st, out_dir, files)
            for name, res in pc.items():
                res["h"] = models.system(st.damping_wave_speed).case.structure.h
                zp = res["zeta"]
                over = [r for r in damping.values() if abs(r["zeta"] - zp) < 1e-12]
                lo, hi = res["rows"][0]["Omega"], res["rows"][-1]["Omega"]
                over = [r for r in over if any(lo <= pt.lam <= hi for pt in r["_branch"].points)]
                _poincare_figure(res, freq, out_dir, f"{name}_diagram", files, st, over)
            return pc
        pc = stage("poincare", diagrams)
        timings["poincare_s"] = time.perf_counter() - t0
        partial["poincare"] = {k: {kk: vv for kk, vv in v.items() if kk != "diagram"}
                               for k, v in pc.items()}
        _write_partial(out_dir / "partial.json", partial)

    abl = {"status": "skipped", "message": "disabled (settings.ablation = False)"}
    if st.ablation:
        t0 = time.perf_counter()
        abl = stage("ablation", lambda: ablation(models, frs, freq, st, out_dir, files, frc))
        timings["ablation_s"] = time.perf_counter() - t0

    # ---------------------------------------------------------------- summary
    main_key = f"frc_near_w10_{c0_key(MOENS_KORTEWEG)}"
    main = frc[main_key]["_branch"] if main_key in frc else next(iter(frc.values()))["_branch"]
    specials = []
    for key, row in list(frc.items()) + list(damping.items()):
        for sp in row["special_points"]:
            specials.append(dict(sp, branch=key, c0=row["c0"], zeta=row["zeta"],
                                 model=row["model"]))
    steps = sum(len(r["_branch"].points) for r in list(frc.values()) + list(damping.values()))
    cpu = time.process_time() - cpu0
    summary = {
        "case": CASE, "study": "dacron_pulsewave", "quick": bool(quick),
        "parameters": dict(meta["parameters"]), "n_states": int(meta["n_states"]),
        "timing": {"build_s": models.build_s, "wall_s": time.perf_counter() - wall0,
                   "cpu_s": cpu, "steps": steps, "cpu_per_step_s": cpu / steps if steps else None,
                   **timings},
        "special_points": specials,
        "branch": main.summary()["branch"],
        "settings": dataclasses.asdict(st),
        "moens_korteweg_c0": c0_mk,
        "models": dict(meta["models"]),
        "warnings": sorted(warned | {w for s in models._systems.values()
                                     for w in s.meta.get("warnings", [])}),
        "frequencies": freq,
        "time_responses": tresp,
        "frequency_responses": {k: _public(v) for k, v in frc.items()},
        "crosscheck": cc,
        "damping": {k: _public(v) for k, v in damping.items()},
        "poincare": {k: {kk: vv for kk, vv in v.items() if kk not in ("diagram",)}
                     for k, v in pc.items()},
        "ablation": abl,
        "files": files,
    }
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


# ====================================================================== claim 3 (thesis ch. 4)
#: Basis of ``--claim 3 --quick`` (16 dof, 32 states): the quick axisymmetric basis (w and u,
#: m = 1, 2, 3, n = 0) plus the lowest n = 2 cos group (w m = 1..4, v m = 1..4, u m = 1, 2).
#: The n = 2 coordinates enter the stability of an axisymmetric orbit linearly through the
#: n = 0 × n = 2 products of the shell energy, so this is the smallest basis in which the n = 2
#: modes can be destabilized by the axisymmetric vibration; n = 4 modes (n = 2 × n = 2 products)
#: matter only on the bifurcated branches. Mean-flow frequencies on it: w1,0 36.08, w2,0 74.19,
#: w1,2,c 75.03, w2,2,c 81.46 Hz (case basis: 35.76, 71.81, 73.39, 75.41 Hz).
CLAIM_BASIS = {"basis.w": [{"m": [1, 2, 3], "n": [0]}, {"m": [1, 2, 3, 4], "n": [2], "family": "c"}],
               "basis.u": [{"m": [1, 2, 3], "n": [0]}, {"m": [1, 2], "n": [2], "family": "c"}],
               "basis.v": [{"m": [1, 2, 3, 4], "n": [2], "family": "c"}]}

#: the reference's statements of claim 3 (thesis ch. 4, Figs. 4.5, 4.6, 4.11)
CLAIM3_REFERENCE = {"zeta": 0.1, "bp_ratios_no_wave": (1.0, 2.0), "zeta_threshold_3p6": 0.05,
                    "equivalent_damping_factor": 10.0}


@dataclass(frozen=True)
class ClaimSettings:
    """Settings of ``--claim 3``.

    Parameters
    ----------
    basis : "claim" (:data:`CLAIM_BASIS`, 16 dof) or "case" (the 51-dof case basis)
    zeta : damping ratio of the claim (the reference's 0.1)
    windows : Ω/ω1,0 windows of the one-parameter runs (near ω1,0 and near 2ω1,0)
    ntst, ncol, ds_max, max_steps : collocation mesh, largest Ω step (rad/s), step limit
    zeta_low : ζ of the Ω runs whose n = 2 BP/PD/TR points start the (Ω, ζ) curves, per c0
        (3.6 m/s, ∞), below the thresholds
    threshold_windows : windows of the ζ_low runs (near ω1,0 only by default: at ζ = 0.1
        neither c0 has a special point near 2ω1,0 on the claim basis)
    zeta_high : upper end of the ζ continuation of the curves
    curve_ds_max : largest arclength step of the curves (Ω-dominated units, rad/s)
    bracket : relative offset of the two cross-check runs at ζc (1 − bracket), ζc (1 + bracket)
    bracket_window : their Ω/ω1,0 window
    bracket_zetas : (c0, (ζ_below, ζ_above)) to cross-check at given ζ instead (the record
        says whether they straddle ζc); None: ζc (1 ∓ bracket) at the first c0 with a curve
    peak_window : Ω/ω1,0 window of the peak search of the equivalent-damping root find
    peak_ds_max : largest Ω step of the peak runs (rad/s)
    zeta_eq_max : upper end of the equivalent-damping search
    n2_share : smallest share of the critical Floquet vector in the n ≠ 0 coordinates for a
        special point to count as asymmetric
    sim_rtol : CVODES relative tolerance of the starting orbits
    extra_zetas : more (c0, ζ) Ω runs near ω1,0 for the one-parameter bracket of ζc
    cached_curves_only : continue no new (Ω, ζ) curve, use only those saved in the run cache
        (ζc then from the one-parameter bracket where no curve is saved)
    """
    basis: str = "claim"
    zeta: float = 0.1
    windows: tuple = (("near_w10", 0.8, 1.2), ("near_2w10", 1.8, 2.3))
    ntst: int = 30
    ncol: int = 4
    ds_max: float = 6.0
    max_steps: int = 200
    zeta_low: tuple = ((3.6, 0.02), (INFINITE, 0.05))
    threshold_windows: tuple = ("near_w10",)
    zeta_high: float = 0.3
    curve_ds_max: float = 2.0
    bracket: float = 0.1
    bracket_window: tuple = (0.85, 1.15)
    bracket_zetas: tuple | None = None
    peak_window: tuple = (0.85, 1.15)
    peak_ds_max: float = 3.0
    zeta_eq_max: float = 3.0
    n2_share: float = 0.5
    sim_rtol: float = 1e-8
    extra_zetas: tuple = ()
    cached_curves_only: bool = False

    def __post_init__(self):
        if self.basis not in ("claim", "case"):
            raise ValueError(f"ClaimSettings.basis must be 'claim' or 'case', got {self.basis!r}")
        if not 0 < self.bracket < 1:
            raise ValueError(f"ClaimSettings.bracket must be in (0, 1), got {self.bracket}")


#: ``--claim 3 --quick``: the claim basis; the cross-check at c0 = ∞ by runs at ζ = 0.07 and
#: 0.085 (chosen to straddle this session's ζc(∞) of the PD curve; the record checks it)
CLAIM_QUICK = ClaimSettings(basis="claim", bracket_zetas=((INFINITE, (0.07, 0.085)),),
                            extra_zetas=((3.6, 0.05),))


def asymmetric_labels(system) -> np.ndarray:
    """Mask (n_states,) of the states (displacements and their "_dot" velocities) of the
    non-axisymmetric coordinates (the coordinate's label does not end in ",0")."""
    return np.array([not lab.split("_")[0].endswith(",0") for lab in system.labels])


def n2_share(prob: PeriodicProblem, sp) -> tuple:
    """(share, μ): the fraction (L2 over the orbit) of the critical Floquet eigenfunction of a
    special point in the n ≠ 0 states, and its multiplier (target +1 for LP/BP, −1 for PD,
    the pair e^{iθ} for TR; :func:`casfsi.continuation.floquet.eigenfunction`)."""
    from casfsi.continuation import floquet
    theta = (sp.data or {}).get("theta")
    target = {"PD": -1.0}.get(sp.kind.value, 1.0)
    if sp.kind.value == "TR" and theta is not None:
        target = complex(math.cos(theta), abs(math.sin(theta)))
    v, mu = floquet.eigenfunction(prob.blocks(sp.point.u, sp.point.lam), prob.nx, target)
    V = np.asarray(v).reshape(-1, prob.nx)
    mask = asymmetric_labels(prob.system)
    return float(np.linalg.norm(V[:, mask]) / np.linalg.norm(V)), complex(mu)


def seeded_static_start(system, p) -> np.ndarray:
    """:func:`static_start` plus 10⁻³ h in every non-axisymmetric w (so that a simulated
    starting orbit is not exactly symmetric by construction)."""
    x0 = static_start(system, p)
    for lab in system.labels[:system.n_states // 2]:
        if lab.startswith("w") and not lab.endswith(",0"):
            x0[system.state_index(lab)] += 1e-3 * system.case.structure.h
    return x0


def _run_path(cache_dir, system, frs: FrequencyResponses, zeta, lo, hi) -> Path | None:
    """File of a saved claim run: System hash, ζ, window, Ω step and mesh in the name."""
    if cache_dir is None:
        return None
    st = frs.st
    name = (f"claim3_{str(system.hash)[:12]}_z{zeta:.8g}_{lo:g}_{hi:g}_ds{st.ds_max:g}"
            f"_n{st.ntst}x{st.ncol}").replace(".", "p")
    return Path(cache_dir) / f"{name}.npz"


def omega_run(system, frs: FrequencyResponses, zeta: float, lo: float, hi: float,
              w10: float, cs: ClaimSettings, cache_dir=None) -> dict:
    """One Ω run over [lo, hi]·ω1,0 at ζ: branch, problem, peaks (half range and total max of
    w1,0, /h) and the special points, each with its n ≠ 0 share. With ``cache_dir`` the
    branch is saved there and a run saved before (same System hash, ζ, window, step, mesh) is
    loaded instead of recomputed (its live problem rebuilt: curves can start from it)."""
    from casfsi.continuation import Branch
    t0, c0 = time.perf_counter(), time.process_time()
    p = system.params({"damping.zeta": zeta})
    path = _run_path(cache_dir or getattr(frs, "cache_dir", None), system, frs, zeta, lo, hi)
    reused = path is not None and path.exists()
    if reused:
        br = Branch.load(path)
        prob = frs.problem(system, p)
        br.problem = prob
        log(f"  reusing {path.name}")
    else:
        br, prob = frs.run(system, p, lo * w10, hi * w10, seeded_static_start(system, p))
        if path is not None:
            br.save(path)
    h = system.case.structure.h
    pts = []
    for sp in br.special:
        share, mu = n2_share(prob, sp)
        pts.append({"kind": sp.kind.value, "Omega": float(sp.point.lam),
                    "Omega_over_omega10": float(sp.point.lam / w10),
                    "zeta": float(zeta), "n2_share": share, "mu": [mu.real, mu.imag],
                    "asymmetric": share >= cs.n2_share, "_sp": sp})
    peak = response_peak(br, h)
    out = {"zeta": float(zeta), "window": [lo, hi], "status": br.status,
           "n_points": len(br.points), "special_points": pts, "peak": peak,
           "peak_Omega_over_omega10": peak["Omega"] / w10,
           "asymmetric": [d for d in pts if d["asymmetric"]],
           "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
           "_branch": br, "_problem": prob, "_path": path}
    if reused:      # the times of the run that computed the branch
        out.update(reused=True, wall_s=br.timing.get("wall_s"), cpu_s=br.timing.get("cpu_s"))
    sps = ", ".join(f"{d['kind']} {d['Omega_over_omega10']:.4f} (n2 {d['n2_share']:.2f})"
                    for d in pts) or "none"
    log(f"  ζ = {zeta:g}, Ω/ω1,0 {lo}-{hi}: {br.status}, {len(br.points)} pts, "
        f"{out['wall_s'] or 0:.0f} s wall, {out['cpu_s'] or 0:.0f} s CPU; peak w1,0 half range "
        f"{peak['half_range_over_h']:.4f} h, max {peak['max_over_h']:.4f} h at "
        f"{out['peak_Omega_over_omega10']:.4f}; special: {sps}")
    return out


def _parabola_peak(x: np.ndarray, y: np.ndarray) -> tuple:
    """(x, y) of the maximum of the parabola through the largest sample and its neighbours
    (the sample itself at an end of the range)."""
    k = int(np.argmax(y))
    if k == 0 or k == len(y) - 1:
        return float(x[k]), float(y[k])
    a, b, c = np.polyfit(x[k - 1:k + 2], y[k - 1:k + 2], 2)
    if a >= 0:
        return float(x[k]), float(y[k])
    xm = -b / (2 * a)
    return float(xm), float(np.polyval([a, b, c], xm))


def response_peak(branch, h: float, label: str = "w1,0") -> dict:
    """Peak of coordinate ``label`` on a branch: the half range (vibration amplitude) and the
    total maximum over the period (static deflection included), both /h, refined by a
    parabola through the largest point and its neighbours; Ω (rad/s) of each."""
    lam = np.array([pt.lam for pt in branch.points])
    order = np.argsort(lam)
    lam = lam[order]
    hr = np.array([half_range(branch.points[i].record, label) for i in order]) / h
    mx = np.array([branch.points[i].record["max"][label] for i in order]) / h
    om, a = _parabola_peak(lam, hr)
    om2, m = _parabola_peak(lam, mx)
    return {"label": label, "half_range_over_h": a, "Omega": om, "max_over_h": m,
            "Omega_max": om2}


def damping_curve(run: dict, point: dict, cs: ClaimSettings, w10: float) -> dict:
    """The (Ω, ζ) curve of an n = 2 PD or TR point of an Ω run, continued upward in ζ
    (:func:`casfsi.continuation.switch` with ``param2="damping.zeta"``) until it turns back
    and leaves [ζ_low, zeta_high]: ζc = the largest ζ on it, the damping below which that
    instability exists."""
    from casfsi.continuation import switch
    from casfsi.atomic import write_json
    t0, c0 = time.perf_counter(), time.process_time()
    br = run["_branch"]
    cache = run.get("_path")
    if cache is not None:
        cache = cache.with_name(cache.stem + f"_{point['kind']}{point['Omega']:.6f}_to"
                                f"{cs.zeta_high:g}_ds{cs.curve_ds_max:g}".replace(".", "p")
                                + ".json")
        if cache.exists():
            log(f"  reusing {cache.name}")
            return json.loads(cache.read_text())
    if cs.cached_curves_only:
        raise RuntimeError("not in the run cache and ClaimSettings.cached_curves_only is set")
    sett = dataclasses.replace(br.settings, ds=0.5, ds_max=cs.curve_ds_max, max_steps=80,
                               lam_min=run["zeta"], lam_max=cs.zeta_high, checkpoint=None)
    curve = switch(br, point["_sp"], param2="damping.zeta", to=cs.zeta_high, settings=sett,
                   problem=run["_problem"])
    om = np.array([pt.params["flow.Omega"] for pt in curve.points])
    ze = np.array([pt.params["damping.zeta"] for pt in curve.points])
    k = int(np.argmax(ze))
    zc = float(ze[k])
    if 0 < k < len(ze) - 1:        # refine the fold in ζ by a parabola in the arclength index
        idx = np.arange(k - 1, k + 2)
        a, b, c = np.polyfit(idx, ze[idx], 2)
        if a < 0:
            zc = float(np.polyval([a, b, c], -b / (2 * a)))
    out = {"kind": point["kind"], "start": {"Omega_over_omega10": point["Omega_over_omega10"],
                                            "zeta": run["zeta"]},
           "status": curve.status, "message": curve.message, "n_points": len(curve.points),
           "zeta_c": zc, "Omega_c_over_omega10": float(om[k] / w10),
           "turned": bool(k < len(ze) - 1 and ze[-1] < zc),
           "params": {"Omega_over_omega10": (om / w10).tolist(), "damping.zeta": ze.tolist()},
           "codim2": [{"kind": sp.kind.value, "params": dict(sp.point.params)}
                      for sp in curve.special],
           "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    if cache is not None:
        write_json(cache, out)
    log(f"  {point['kind']} curve from Ω/ω1,0 = {point['Omega_over_omega10']:.4f}, ζ = "
        f"{run['zeta']:g}: {curve.status} ({len(curve.points)} pts, {out['wall_s']:.0f} s); "
        f"max ζ = {zc:.5f} at Ω/ω1,0 = {out['Omega_c_over_omega10']:.4f}"
        f"{'' if out['turned'] else ' (did not turn: ζc ≥ this)'}")
    return out


def equivalent_damping(system, frs: FrequencyResponses, target: float, measure: str,
                       w10: float, cs: ClaimSettings, zeta0: float, window=None,
                       label: str = "w1,0") -> dict:
    """ζ_eq at which the ``label`` peak of ``system`` (no propagation) equals ``target`` (/h;
    ``measure`` "half_range_over_h" or "max_over_h"): scipy brentq on
    log ζ ↦ log peak(ζ) − log target (nearly linear: the peak falls like 1/ζ in the linear
    range), bracketed from ζ0 and the linear guess ζ0·peak(ζ0)/target; each peak from an Ω
    run over ``window`` (Ω/ω1,0; default ``cs.peak_window``)."""
    from scipy.optimize import brentq
    lo, hi = window or cs.peak_window
    cache = {}
    t0 = time.perf_counter()

    def g(x):
        z = float(np.exp(x))
        if z not in cache:
            r = omega_run(system, frs, z, lo, hi, w10, cs)
            cache[z] = response_peak(r["_branch"], system.case.structure.h, label)[measure]
        return math.log(cache[z] / target)

    a = math.log(zeta0)
    ga = g(a)
    if ga <= 0:
        return {"zeta_eq": None, "factor": None, "status": "no_bracket", "message":
                f"the no-propagation peak at ζ = {zeta0:g} is already below the target"}
    b = a + max(ga, 0.05)                     # linear guess: ζ0 · peak(ζ0)/target
    gb = g(b)
    while gb > 0 and math.exp(b) < cs.zeta_eq_max:
        a, ga = b, gb
        b = b + 0.5
        gb = g(b)
    if gb > 0:
        return {"zeta_eq": None, "factor": None, "status": "no_bracket", "message":
                f"peak still above the target at ζ = {math.exp(b):g}: raise "
                f"ClaimSettings.zeta_eq_max"}
    x = brentq(g, a, b, xtol=1e-4, rtol=1e-6)
    z = float(np.exp(x))
    return {"zeta_eq": z, "factor": z / zeta0, "measure": measure, "label": label,
            "window": [lo, hi], "target": target, "status": "converged",
            "evaluations": len(cache), "peaks": {f"{k:.6g}": v for k, v in sorted(cache.items())},
            "wall_s": time.perf_counter() - t0}


#: the axisymmetric (n = 0) part of the case basis: the peaks of axisymmetric orbits are the
#: same on it as on the full basis (the n ≠ 0 coordinates stay at 0 on such an orbit)
CASE_AXISYMMETRIC = {"basis.u": [{"m": [1, 3, 5, 7, 9, 11], "n": [0]}, {"m": [2, 4, 6], "n": [0]}],
                     "basis.v": None,
                     "basis.w": [{"m": [1, 3, 5, 7, 9, 11], "n": [0]}, {"m": [2, 4, 6], "n": [0]}]}


def _claim_frs(cs: ClaimSettings, ds_max: float, cache_dir=None) -> FrequencyResponses:
    """Frequency-response runner of the claim (its Ω runs saved to / reused from
    ``cache_dir``)."""
    st = dataclasses.replace(StudySettings(), ntst=cs.ntst, ncol=cs.ncol, ds_max=ds_max,
                             max_steps=cs.max_steps, sim_rtol=cs.sim_rtol)
    frs = FrequencyResponses(st)
    frs.cache_dir = cache_dir
    return frs


def claim3_thresholds(models, frs, basis, cs: ClaimSettings, w10s: dict, runs: dict) -> dict:
    """Per c0: the Ω runs at ζ_low, the (Ω, ζ) curves of their asymmetric PD/TR points
    (the first of each kind per window) and ζc = the largest ζ on them."""
    out = {}
    for c0, zlow in cs.zeta_low:
        s = models.system(c0, basis)
        w10 = w10s[c0_label(c0)]
        res = {"zeta_low": zlow, "runs": {}, "curves": [], "zeta_c": None}
        for wname, lo, hi in cs.windows:
            if wname not in cs.threshold_windows:
                continue
            r = omega_run(s, frs, zlow, lo, hi, w10, cs)
            runs[f"{c0_key(c0)}_zeta{_tag(zlow)}_{wname}"] = r
            res["runs"][wname] = r
            seen = set()
            for d in r["asymmetric"]:
                if d["kind"] not in ("PD", "TR") or d["kind"] in seen:
                    continue
                seen.add(d["kind"])
                try:
                    cur = damping_curve(r, d, cs, w10)
                except Exception as err:     # a failed curve is a status, not a crash
                    cur = {"kind": d["kind"], "status": "failed", "message": str(err),
                           "zeta_c": None, "start": {"Omega_over_omega10":
                                                     d["Omega_over_omega10"], "zeta": zlow}}
                    log(f"  curve from {d['kind']} {d['Omega_over_omega10']:.4f} failed: {err}")
                cur["window"] = wname
                res["curves"].append(cur)
        zcs = [c for c in res["curves"] if c.get("zeta_c") is not None]
        if zcs:
            best = max(zcs, key=lambda c: c["zeta_c"])
            res.update(zeta_c=best["zeta_c"], critical=best)
        res["asymmetric_at_zeta_low"] = [d for r in res["runs"].values()
                                         for d in r["asymmetric"]]
        for z in [z for c, z in cs.extra_zetas if c == c0]:
            lo, hi = next((a, b) for w, a, b in cs.windows if w == "near_w10")
            runs[f"{c0_key(c0)}_zeta{_tag(z)}_near_w10"] = omega_run(s, frs, z, lo, hi, w10, cs)
        out[c0_label(c0)] = res
    return out


def claim3_bracket(models, frs, basis, cs: ClaimSettings, w10: float, c0, crit: dict,
                   runs: dict, zetas=None) -> dict:
    """One-parameter cross-check of ζc at one c0: Ω runs over ``bracket_window`` at
    ζc (1 − bracket) and ζc (1 + bracket): asymmetric special points present / absent."""
    s = models.system(c0, basis)
    lo, hi = cs.bracket_window
    zc = crit["zeta_c"] if crit else None
    out = {"c0": c0_label(c0), "zeta_c": zc, "window": [lo, hi]}
    zb, za = zetas or (zc * (1 - cs.bracket), zc * (1 + cs.bracket))
    out["straddles"] = None if zc is None else bool(zb < zc < za)
    for name, z in (("below", zb), ("above", za)):
        r = omega_run(s, frs, z, lo, hi, w10, cs)
        runs[f"{c0_key(c0)}_bracket_{name}"] = r
        out[name] = {"zeta": z, "asymmetric": [_public_sp(d) for d in r["asymmetric"]],
                     "wall_s": r["wall_s"]}
    out["confirmed"] = (out["straddles"] is not False and bool(out["below"]["asymmetric"])
                        and not out["above"]["asymmetric"])
    return out


def one_parameter_bracket(runs: dict, c0, cs: ClaimSettings) -> dict:
    """ζc bounds from every Ω run of ``c0`` near ω1,0: the largest ζ with an asymmetric
    special point and the smallest ζ above it without one (windows within 0.8–1.2 ω1,0)."""
    zs = {}
    for key, r in runs.items():
        if key.startswith(c0_key(c0) + "_") and r["window"][0] < 1.0 < r["window"][1]:
            zs[r["zeta"]] = zs.get(r["zeta"], False) or bool(r["asymmetric"])
    present = [z for z, a in zs.items() if a]
    zmax = max(present) if present else None
    absent = [z for z, a in zs.items() if not a and (zmax is None or z > zmax)]
    return {"zeta_with_n2": zmax, "zeta_without_n2": min(absent) if absent else None,
            "runs": {f"{z:g}": a for z, a in sorted(zs.items())}}


def _public_sp(d: dict) -> dict:
    return {k: v for k, v in d.items() if not k.startswith("_")}


def _sp_text(points: list) -> str:
    return ", ".join(f"{d['kind']} {d['Omega_over_omega10']:.3f}" for d in points) or "none"


def run_claim3(quick: bool = False, out_dir=DEFAULT_OUT_DIR,
               settings: ClaimSettings | None = None) -> dict:
    """Claim 3 of the reference (thesis ch. 4): the :func:`studies.claims.claim_record`."""
    from studies.claims import claim_record, claim_row, special_point
    wall0, cpu0 = time.perf_counter(), time.process_time()
    cs = settings or (CLAIM_QUICK if quick else ClaimSettings(basis="case"))
    basis = CLAIM_BASIS if cs.basis == "claim" else None
    axi = QUICK_BASIS if basis else CASE_AXISYMMETRIC
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    models = Models(False)
    runs_dir = out_dir / "claim3_runs"
    runs_dir.mkdir(exist_ok=True)
    frs = _claim_frs(cs, cs.ds_max, runs_dir)
    frs_peak = _claim_frs(cs, cs.peak_ds_max, runs_dir)
    wave_speeds = (3.6, INFINITE)
    timings, runs, w10s, nstates = {}, {}, {}, {}
    log(f"claim 3 on the {cs.basis} basis")
    # ---- 1. the reference's ζ: Ω runs near ω1,0 and 2ω1,0 for c0 = 3.6 m/s and ∞
    t0 = time.perf_counter()
    at_zeta = {}
    for c0 in wave_speeds:
        s = models.system(c0, basis)
        nstates[c0_label(c0)] = s.n_states
        w10 = static_and_frequencies(s)["omega_10"]
        w10s[c0_label(c0)] = w10
        for wname, lo, hi in cs.windows:
            r = omega_run(s, frs, cs.zeta, lo, hi, w10, cs)
            runs[f"{c0_key(c0)}_zeta{_tag(cs.zeta)}_{wname}"] = r
            at_zeta[(c0_label(c0), wname)] = r
    timings["runs_at_zeta_s"] = time.perf_counter() - t0
    # ---- 2. damping thresholds: (Ω, ζ) curves from the n = 2 points at ζ_low
    t0 = time.perf_counter()
    thr = claim3_thresholds(models, frs, basis, cs, w10s, runs)
    timings["thresholds_s"] = time.perf_counter() - t0
    # ---- 3. cross-check of ζc at c0 = 3.6 m/s (else ∞) by two one-parameter runs
    t0 = time.perf_counter()
    bracket = None
    given = dict(cs.bracket_zetas or ())
    for c0 in ([c for c in wave_speeds if c in given] or wave_speeds):
        crit = thr[c0_label(c0)].get("critical")
        if crit is not None or c0 in given:
            bracket = claim3_bracket(models, frs, basis, cs, w10s[c0_label(c0)], c0, crit, runs,
                                     given.get(c0))
            break
    timings["bracket_s"] = time.perf_counter() - t0
    for c0 in wave_speeds:
        thr[c0_label(c0)]["one_parameter"] = one_parameter_bracket(runs, c0, cs)
    # ---- 4. equivalent damping: peaks of w1,0 at ζ, then the ζ without propagation that
    # gives the peak of c0 = 3.6 m/s; the root find runs on the n = 0 part of the basis (the
    # orbits are axisymmetric: same numbers, a third of the states)
    t0 = time.perf_counter()
    s36, sinf = models.system(3.6, basis), models.system(INFINITE, axi)
    lo, hi = cs.peak_window
    p36 = omega_run(s36, frs_peak, cs.zeta, lo, hi, w10s["3.6 m/s"], cs)["peak"]
    pinf = omega_run(sinf, frs_peak, cs.zeta, lo, hi, w10s["infinite"], cs)["peak"]
    eq = {m: equivalent_damping(sinf, frs_peak, p36[m], m, w10s["infinite"], cs, cs.zeta)
          for m in ("half_range_over_h", "max_over_h")}
    for m in eq:
        eq[m]["ratio"] = pinf[m] / p36[m]
    # the same for the w2,0 resonance near 2ω1,0 (target from the claim-basis run at ζ)
    lo2, hi2 = next((a, b) for w, a, b in cs.windows if w == "near_2w10")
    h36 = s36.case.structure.h
    p36_2 = response_peak(at_zeta[("3.6 m/s", "near_2w10")]["_branch"], h36, "w2,0")
    pinf_2 = response_peak(at_zeta[("infinite", "near_2w10")]["_branch"], h36, "w2,0")
    eq["w2,0_near_2w10"] = equivalent_damping(sinf, frs, p36_2["half_range_over_h"],
                                              "half_range_over_h", w10s["infinite"], cs,
                                              cs.zeta, window=(lo2, hi2), label="w2,0")
    timings["equivalent_damping_s"] = time.perf_counter() - t0
    # ---- record
    ref = CLAIM3_REFERENCE
    sps = []
    for key, r in runs.items():
        c0 = "3.6 m/s" if key.startswith("c3p6") else "infinite"
        for d in r["special_points"]:
            sp = special_point(d["kind"], {"flow.Omega": d["Omega"], "damping.zeta": d["zeta"],
                                           "flow.wave_speed": 3.6 if c0 == "3.6 m/s"
                                           else math.inf}, w10s[c0])
            sps.append(sp)
    a36 = [d for w, _, _ in cs.windows for d in at_zeta[("3.6 m/s", w)]["special_points"]]
    ainf = {w: at_zeta[("infinite", w)]["asymmetric"] for w, _, _ in cs.windows}
    basis_note = (f"{cs.basis} basis ({nstates['3.6 m/s'] // 2} dof"
                  + (", reduced: CLAIM_BASIS" if basis else "") + ")")
    ratio_note = "Ω over the model's own mean-flow ω1,0 (= ω*(1,0) of the reference)"
    zc36 = thr["3.6 m/s"]["zeta_c"]
    rows = [
        claim_row("c0 = 3.6 m/s, ζ = 0.1: special points (Ω/ω1,0 in "
                  + ", ".join(f"{a}-{b}" for _, a, b in cs.windows) + ")",
                  "none: periodic, axisymmetric", _sp_text(a36),
                  note=f"{basis_note}; {ratio_note}"),
        claim_row("c0 = ∞, ζ = 0.1: n = 2 BP near Ω/ω1,0 ≈ 1", 1.0,
                  _sp_text(ainf["near_w10"]), note="asymmetric special points (n ≠ 0 share of "
                  f"the critical Floquet vector ≥ {cs.n2_share})"),
        claim_row("c0 = ∞, ζ = 0.1: n = 2 BP near Ω/ω1,0 ≈ 2", 2.0,
                  _sp_text(ainf["near_2w10"]), note="same"),
        claim_row("c0 = 3.6 m/s: largest ζ with n = 2 bifurcations (damping threshold)",
                  ref["zeta_threshold_3p6"], _threshold_value(thr["3.6 m/s"]),
                  note=_threshold_note(thr["3.6 m/s"])),
        claim_row("c0 = ∞: largest ζ with n = 2 bifurcations (damping threshold)",
                  "> 0.1 (BPs at ζ = 0.1)", _threshold_value(thr["infinite"]),
                  note=_threshold_note(thr["infinite"])),
        claim_row("peak w1,0 half range / h, ζ = 0.1: c0 = ∞ over c0 = 3.6 m/s", None,
                  pinf["half_range_over_h"] / p36["half_range_over_h"],
                  note=f"{pinf['half_range_over_h']:.4f} / {p36['half_range_over_h']:.4f} "
                       f"(vibration amplitude)"),
        claim_row("peak w1,0 max / h, ζ = 0.1: c0 = ∞ over c0 = 3.6 m/s", None,
                  pinf["max_over_h"] / p36["max_over_h"],
                  note=f"{pinf['max_over_h']:.4f} / {p36['max_over_h']:.4f} (static "
                       f"deflection included: the ≈ 1.7 of issue 15)"),
        claim_row("equivalent-damping factor ζ_eq(c0 = ∞)/0.1, vibration amplitude",
                  ref["equivalent_damping_factor"], eq["half_range_over_h"].get("factor"),
                  note="ζ without propagation whose w1,0 half-range peak equals that of "
                       "c0 = 3.6 m/s at ζ = 0.1 (brentq)"),
        claim_row("equivalent-damping factor ζ_eq(c0 = ∞)/0.1, total maximum",
                  ref["equivalent_damping_factor"], eq["max_over_h"].get("factor"),
                  note="same with the peak of max w1,0 over the period (static part "
                       "included)"),
        claim_row("peak w2,0 half range / h near 2ω1,0, ζ = 0.1: c0 = ∞ over c0 = 3.6 m/s",
                  None, pinf_2["half_range_over_h"] / p36_2["half_range_over_h"],
                  note=f"{pinf_2['half_range_over_h']:.4f} / {p36_2['half_range_over_h']:.4f}"
                       f" at Ω/ω1,0 = {pinf_2['Omega'] / w10s['infinite']:.3f} / "
                       f"{p36_2['Omega'] / w10s['3.6 m/s']:.3f} (window {lo2}-{hi2}"
                       + (": the c0 = 3.6 m/s value is at the window edge, no resonance peak"
                          if _at_edge(p36_2["Omega"] / w10s["3.6 m/s"], lo2, hi2) else "")
                       + ")"),
        claim_row("equivalent-damping factor ζ_eq(c0 = ∞)/0.1, w2,0 near 2ω1,0",
                  ref["equivalent_damping_factor"], eq["w2,0_near_2w10"].get("factor"),
                  note="the same root find on the w2,0 half-range peak over Ω/ω1,0 = 1.8-2.3"),
    ]
    verdict, explanation = _claim3_verdict(a36, ainf, zc36, eq, bracket, basis_note)
    rec = claim_record(
        3, verdict, explanation, rows, sps, quick=bool(quick),
        basis=cs.basis, n_states=nstates, omega_10=w10s, settings=dataclasses.asdict(cs),
        runs={k: {kk: ([_public_sp(d) for d in vv] if kk in ("special_points", "asymmetric")
                       else vv) for kk, vv in r.items() if not kk.startswith("_")}
              for k, r in runs.items()},
        thresholds={k: {kk: vv for kk, vv in v.items() if kk not in ("runs",
                                                                    "asymmetric_at_zeta_low")}
                    | {"asymmetric_at_zeta_low": [_public_sp(d)
                                                  for d in v["asymmetric_at_zeta_low"]]}
                    for k, v in thr.items()},
        bracket=bracket, peaks={"3.6 m/s": p36, "infinite": pinf, "3.6 m/s w2,0": p36_2,
                                "infinite w2,0": pinf_2}, equivalent_damping=eq,
        timing={"build_s": models.build_s, "wall_s": time.perf_counter() - wall0,
                "cpu_s": time.process_time() - cpu0, **timings})
    log(f"claim 3: {verdict} ({rec['timing']['wall_s']:.0f} s wall, "
        f"{rec['timing']['cpu_s']:.0f} s CPU)")
    return rec


def _at_edge(x: float, lo: float, hi: float, tol: float = 0.01) -> bool:
    """Whether x (Ω/ω1,0) lies within ``tol`` of an end of the window [lo, hi]."""
    return min(abs(x - lo), abs(x - hi)) < tol


def _threshold_value(t: dict):
    """ζc of the curve, else the one-parameter bracket as a text."""
    if t.get("zeta_c") is not None:
        return t["zeta_c"]
    ob = t.get("one_parameter", {})
    return f"between {ob.get('zeta_with_n2')} and {ob.get('zeta_without_n2')}"


def _threshold_note(t: dict) -> str:
    ob = t.get("one_parameter", {})
    one = (f"; one-parameter runs near ω1,0: n = 2 points at ζ = {ob.get('zeta_with_n2')}, "
           f"none at {ob.get('zeta_without_n2')} (runs: {ob.get('runs')})")
    return _threshold_curve_note(t) + one


def _threshold_curve_note(t: dict) -> str:
    c = t.get("critical")
    if c is None:
        return (f"no n = 2 PD/TR curve: asymmetric points at ζ = {t['zeta_low']:g}: "
                f"{_sp_text(t['asymmetric_at_zeta_low'])}")
    return (f"{c['kind']} curve in (Ω, ζ) from ζ = {t['zeta_low']:g}: max ζ at Ω/ω1,0 = "
            f"{c['Omega_c_over_omega10']:.4f} ({c['window']}, {c['status']}"
            f"{'' if c['turned'] else ', did not turn: a lower bound'})")


def _claim3_verdict(a36, ainf, zc36, eq, bracket, basis_note) -> tuple:
    """Verdict and explanation of claim 3 from its computed parts."""
    parts = []
    ok_36 = not a36
    parts.append(f"c0 = 3.6 m/s, ζ = 0.1: {'no special point' if ok_36 else _sp_text(a36)}"
                 f" ({'as' if ok_36 else 'unlike'} the reference)")
    ok_bp = bool(ainf["near_w10"]) and bool(ainf["near_2w10"])
    parts.append(f"c0 = ∞, ζ = 0.1: n = 2 points near ω1,0: {_sp_text(ainf['near_w10'])}, "
                 f"near 2ω1,0: {_sp_text(ainf['near_2w10'])} (reference: BPs near 1 and 2)")
    parts.append(f"c0 = 3.6 m/s damping threshold ζc = "
                 f"{'not found' if zc36 is None else f'{zc36:.4f}'} (reference 0.05)"
                 + ("" if bracket is None else
                    f"; one-parameter cross-check at ζ = {bracket['below']['zeta']:.4f} / "
                    f"{bracket['above']['zeta']:.4f}: asymmetric points "
                    f"{_sp_text(bracket['below']['asymmetric'])} / "
                    f"{_sp_text(bracket['above']['asymmetric'])}"))
    f1 = eq["half_range_over_h"].get("factor")
    f2 = eq["max_over_h"].get("factor")
    parts.append("equivalent-damping factor "
                 + (f"{f1:.2f} (vibration amplitude)" if f1 else "not found")
                 + ", " + (f"{f2:.2f} (total maximum)" if f2 else "not found")
                 + " against the reference's ≈ 10")
    ok_thr = zc36 is not None and 0.025 <= zc36 <= 0.075
    ok_eq = f1 is not None and 5.0 <= f1 <= 20.0
    if ok_36 and ok_bp and ok_thr and ok_eq:
        verdict = "confirmed"
    elif not ok_bp or not ok_eq:
        verdict = "contradicted"
    else:
        verdict = "not confirmed"
    why = []
    if not ok_bp:
        why.append("without propagation the axisymmetric orbit at ζ = 0.1 is stable to the "
                   "n = 2 modes here: its n = 2 BP/PD appear only at lower damping (see the "
                   "threshold rows), i.e. this model needs a larger resonant amplitude than "
                   "the reference's for the same instability")
    if not ok_eq:
        why.append("the travelling wave (wavelength 2πc0/Ω ≈ 0.10 m < L near ω1,0) spreads the "
                   "pulsating load over the span with changing sign and so lowers the "
                   "resonant w1,0 amplitude, but by a factor that about five times the "
                   "damping reproduces, not ten; the peaks are of axisymmetric orbits, so the "
                   "n = 2 truncation is not the cause (the 51-dof case basis gives a similar "
                   "vibration-amplitude ratio at ζ = 0.1, 2.83/0.78 = 3.6, against "
                   f"{eq['half_range_over_h'].get('ratio', float('nan')):.2f} here): the "
                   "difference lies in the inputs (the case's first pulse harmonic only) or "
                   "in the quantity the reference's Fig. 4.11 compares (the w2,0 response near "
                   "2ω1,0 gives a factor above ten, but c0 = 3.6 m/s has no w2,0 resonance "
                   "peak in that window to compare)")
    why = ("; ".join(why) + ".") if why else ""
    return verdict, f"{basis_note}. " + "; ".join(parts) + ". " + why


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="reduced basis, coarse settings", out_dir=DEFAULT_OUT_DIR,
                      outputs="branches, diagrams and figures")
    ap.add_argument("--formats", default="png", help="figure formats, e.g. png,svg,pdf")
    ap.add_argument("--poincare-points", type=int, default=None,
                    help="Ω values per Poincaré diagram (0: skip step 4)")
    ap.add_argument("--no-ablation", action="store_true", help="skip step 6")
    ap.add_argument("--poincare-basis", choices=("reduced", "study"), default=None,
                    help="basis of the Poincaré diagrams of the full run (default reduced: "
                         "the 12-dof POINCARE_BASIS; study: the 51-dof case, ~30 min per step)")
    add_claim_arguments(ap, (3,))
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    if args.claim:
        rec = run_claim3(quick=args.quick, out_dir=args.out_dir)
        write_summary(rec, args.json, args.out_dir, "dacron_pulsewave_claim3", log)
        return rec
    st = QUICK if args.quick else StudySettings()
    changes = {"formats": parse_formats(args.formats)}
    if args.poincare_points is not None:
        changes["poincare_points"] = args.poincare_points
    if args.no_ablation:
        changes["ablation"] = False
    if args.poincare_basis is not None:
        changes["poincare_basis"] = args.poincare_basis
    st = dataclasses.replace(st, **changes)
    out = run(quick=args.quick, out_dir=args.out_dir, settings=st, resume=args.resume)
    write_summary(out, args.json, args.out_dir, "dacron_pulsewave", log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
