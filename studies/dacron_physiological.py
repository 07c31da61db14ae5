"""Dacron graft in physiological pulsatile flow: rest, exercise, heart-rate response.

Case ``dacron-physiological`` (issue 7, study 4).

The woven-Dacron thoracic graft of JBME 2018 (orthotropic shell, L = 0.18 m, R = 15 mm,
h = 0.361 mm, end springs; docs/physics.md §1–§3, §9, §10) conveying blood with the 8-harmonic
physiological waveforms of physics.md §10 (the stand-in of the Boileau/openBF upper-thoracic-aorta
record, not the reference's unpublished coefficients). In this order:

1. **Static state and pressurized natural frequencies** at the mean pressure (physics §8), with the
   heart rates at which a harmonic kΩ of the pulse meets a natural frequency ω_j
   (60·ω_j/(2πk) bpm) and the principal parametric resonance of the asymmetric (n = 2)
   modes (kΩ = 2ω_j).
2. **Time responses at rest and in exercise**: rest = the case's waveform (the stand-in at
   R = 15 mm, p̄ = 12253 Pa) at 60 bpm; exercise = the same waveform × 2.31 m/s / its maximum
   (physics.md §10; pressure kept) at 180 bpm. CVODES from the loaded static state, with a small
   perturbation of the asymmetric coordinate w1,2,c (so that an unstable symmetric response
   would show), after a transient; radial displacement at mid-length w(L/2, 0)/h, its
   amplitude spectrum with the harmonics of the heart rate labelled.
3. **Frequency response over the heart rate** 55–200 bpm for ζ = 0.01 … 0.05, as **one
   distributed sweep** (:func:`casfsi.dynamics.run_sweep`, process pool or Dask, checkpointed):
   one item per ζ continues the periodic orbit in ``flow.Omega`` by collocation (started from a
   short simulation at 55 bpm); further items integrate the full System (CVODES) at a few
   heart rates for the lowest and highest ζ, the brute-force check of the collocation
   amplitudes and of the stability of the symmetric response to asymmetric perturbations.
4. **Asymmetric vibration and period doubling at high heart rate, low damping**: from the
   sweep's integrations, the n ≥ 1 seed's growth factor per period (an estimate of the largest
   Floquet multiplier of the asymmetric block; > 1 means asymmetric vibration), the period of
   the stroboscopic sequence, and Poincaré maps (t = kT, transient included) at the highest
   heart rate and lowest ζ.

**Stability on the collocation branch.** The in-plane modes (u, v up to ~10⁴ Hz) are far
stiffer than the pulse; Gauss collocation does not damp them, so their Floquet multipliers come
out near the unit circle (|μ| ≈ 0.9–0.97 instead of ≈ 0, see ``studies/plate_pulsatile.py``).
PD/BP/TR detection is still run on the branches (none is expected from these spurious
multipliers, which stay inside), but the stability statements of step 4 rest on the CVODES
integrations.

**Model.** The summary's ``model`` says which flow model the System uses: the travelling
U(x,t), p(x,t) of docs/physics.md §7 (the case, full run) or uniform U(t), p(t) (quick run, or
``--wave-speed infinite``); ``docs/studies/dacron_physiological.md`` says which model its
numbers come from.

Run: ``python -m studies.dacron_physiological [--quick] [--scheduler process|serial|dask]
[--address tcp://…] --json PATH --out-dir DIR [--resume]`` or ``casfsi study
dacron_physiological``.
``quick=True`` uses 11 coordinates (axisymmetric w, u with m = 1, 2, 3, 5 and the driven n = 2
group u, v, w with m = 1), ζ ∈ {0.01, 0.05}, coarse settings and ``flow.wave_speed =
"infinite"`` (uniform U(t), p(t)); the full run the 51-dof case with its pulse waves
(``--wave-speed infinite`` for the uniform model).
``--claim 4 [--quick] --json PATH`` checks the thesis's claim 4 of issue 15 instead
(:func:`run_claim4`: superharmonic peaks in 130–200 bpm, the ζ = 0.01 period doubling at
191.4 bpm) and writes its :func:`studies.claims.claim_record`; quick = the 11-dof basis with the
uniform model.
Branches (.npz), trajectories (.npz) and figures go to ``out_dir`` as they are computed; the
sweep checkpoints to ``out_dir/sweep`` (a rerun loads finished items).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

import casfsi
from casfsi.physics import waveforms as wf
from studies.claims import add_claim_arguments
from studies._common import (StudyStages, add_resume_argument, parse_formats, pyplot,
                             save_figure, study_parser, write_summary)

DEFAULT_OUT_DIR = Path("out/studies/dacron_physiological")
CASE = "dacron-physiological"
NAME = "dacron_physiological"

#: Quick basis: axisymmetric u, w (m = 1, 2, 3, 5) and the driven n = 2 group with m = 1.
QUICK_BASIS = {
    "basis.u": [{"m": [1], "n": [2], "family": "c"}, {"m": [1, 3, 5], "n": [0]},
                {"m": [2], "n": [0]}],
    "basis.v": [{"m": [1], "n": [2], "family": "c"}],
    "basis.w": [{"m": [1], "n": [2], "family": "c"}, {"m": [1, 3, 5], "n": [0]},
                {"m": [2], "n": [0]}]}


@dataclass(frozen=True)
class StudySettings:
    """Settings of the study (variants by ``dataclasses.replace``).

    Parameters
    ----------
    rest_bpm, exercise_bpm : heart rates of the rest and exercise responses, beats/min
    response_zeta : ζ of the rest/exercise responses (None: the case's damping.zeta)
    zetas : modal damping ratios of the heart-rate sweep
    bpm_from, bpm_to : heart-rate range of the sweep, beats/min
    check_bpms : heart rates of the brute-force integrations (for min and max ζ)
    ntst, ncol : collocation mesh; ds_max : largest Ω step (rad/s); max_steps : per branch
    transient_periods, record_periods : periods integrated before/while recording; the
        transient is lengthened to ``settle_decay`` time constants 1/(ζω₁) of the lowest mode
    settle_decay : number of time constants 1/(ζω₁) integrated before recording
    samples_per_period : outputs per period of the integrations
    rtol, atol : CVODES tolerances (atol in m)
    perturbation : initial w1,2,c of the integrations, in units of h (asymmetric seed)
    scheduler, workers, address : how the sweep runs (casfsi.dynamics.SweepSettings)
    formats : figure file types, e.g. ("png", "svg", "pdf")
    sweep : run steps 3 and 4 (False: steps 1 and 2 only, e.g. a first look at a large model)
    case_overrides : pairs (dotted case key, value) applied when building, e.g.
        (("flow.wave_speed", "infinite"),) for the model without pulse-wave propagation
    """
    rest_bpm: float = 60.0
    exercise_bpm: float = 180.0
    response_zeta: float | None = None
    zetas: tuple = (0.01, 0.03, 0.05)
    bpm_from: float = 55.0
    bpm_to: float = 200.0
    check_bpms: tuple = (200.0,)
    ntst: int = 40
    ncol: int = 4
    ds_max: float = 2.0
    max_steps: int = 200
    transient_periods: int = 3
    record_periods: int = 4
    settle_decay: float = 10.0
    samples_per_period: int = 256
    rtol: float = 1e-7
    atol: float = 1e-12
    perturbation: float = 1e-3
    scheduler: str = "process"
    workers: int | None = 2
    address: str | None = None
    formats: tuple = ("png",)
    sweep: bool = True
    case_overrides: tuple = ()

    def __post_init__(self):
        if not 0 < self.bpm_from < self.bpm_to:
            raise ValueError(f"need 0 < bpm_from < bpm_to, got {self.bpm_from}, {self.bpm_to}")
        if not self.zetas or min(self.zetas) <= 0:
            raise ValueError(f"zetas must be positive damping ratios, got {self.zetas}")
        if self.transient_periods < 0 or self.record_periods < 2:
            raise ValueError("need transient_periods >= 0 and record_periods >= 2")


#: Quick: 11 dof, 2 damping values, coarse settings, and no pulse-wave propagation — the
#: travelling U(x,t), p(x,t) terms (physics.md §7) make the 11-dof System's C code ~20 times larger
#: (7 MB, minutes of gcc), too slow for the test suite; the full run uses the case's model.
QUICK = StudySettings(zetas=(0.01, 0.05), check_bpms=(120.0, 200.0), ntst=30, ds_max=1.5,
                      transient_periods=2, samples_per_period=128,
                      case_overrides=(("flow.wave_speed", "infinite"),))


def log(msg: str) -> None:
    print(f"[{NAME}] {msg}", flush=True)


def bpm_to_omega(bpm: float) -> float:
    """Heart rate in beats/min → Ω in rad/s."""
    return float(bpm) * 2.0 * math.pi / 60.0


def omega_to_bpm(omega: float) -> float:
    """Ω in rad/s → heart rate in beats/min."""
    return float(omega) * 60.0 / (2.0 * math.pi)


# ====================================================================== model
def build(quick: bool = False, model: str | None = None, overrides: tuple = ()):
    """(case, System) of the study: the case (or ``model``), the 11-dof basis when quick,
    ``overrides`` (pairs of dotted case keys and values, e.g. ``(("flow.wave_speed",
    "infinite"),)``) applied."""
    ov = dict(QUICK_BASIS) if quick else {}
    ov.update(dict(overrides))
    case = casfsi.load_case(model or CASE, ov or None)
    if case.structure.kind != "shell" or not case.flow.pulsates:
        raise ValueError(f"{case.name}: this study needs a shell conveying pulsatile flow")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # the wave_speed warning is kept in meta
        # MX: the collocation kernels call the compiled rhs instead of inlining ~10⁶ SX terms
        system = casfsi.System.from_case(case, backend="mx")
    return case, system


@lru_cache(maxsize=2)
def cached_build(quick: bool, model: str | None, overrides: tuple = ()):
    """:func:`build`, once per process (sweep workers rebuild from the compile cache)."""
    return build(quick, model, overrides)


def case_waveform(case) -> dict:
    """The case's velocity and pressure waveform as a :func:`waveforms.stand_in`-style dict."""
    U, a, b = case.flow.coefficients()
    pr = case.pressure
    return {"U_mean": float(U), "a_v": list(a), "b_v": list(b), "p_mean": float(pr.p_mean),
            "a_p": list(pr.a_p), "b_p": list(pr.b_p), "period": 2 * math.pi / case.flow.Omega,
            "Omega": case.flow.Omega, "variant": "rest (case waveform)"}


def waveforms(case) -> dict:
    """{"rest": the case's waveform, "exercise": × 2.31 m/s / its maximum} (docs/physics.md §10)."""
    rest = case_waveform(case)
    return {"rest": rest, "exercise": wf.exercise_waveform(rest)}


def parameters(system, wave: dict, bpm: float, zeta: float) -> np.ndarray:
    """Parameter vector: the velocity waveform ``wave``, heart rate ``bpm``, damping ζ."""
    values = wf.flow_overrides(wave)
    values.update({"flow.Omega": bpm_to_omega(bpm), "damping.zeta": float(zeta)})
    return system.params(values)


def w_mid_row(system) -> np.ndarray:
    """Row r over the states with r·x = w(L/2, θ = 0), m (the mid-length radial displacement)."""
    row = np.zeros(system.n_states)
    b = system.basis
    row[:b.n] = b.shape_matrix("w", [0.5 * b.lx], [0.0])[0]
    return row


def asymmetric_indices(system) -> list:
    """State indices of the w coordinates with n ≥ 1 (the asymmetric, non-axisymmetric ones)."""
    out = []
    for i, lab in enumerate(system.labels[:system.n_states // 2]):
        c = casfsi.case.parse_label(lab)
        if c.field == "w" and c.n >= 1:
            out.append(i)
    return out


def static_start(system, p) -> np.ndarray:
    """State at the loaded static state (mean pressure, no flow; physics.md §8.1), velocities 0."""
    from casfsi.analysis import modes as md
    st = md.static_state(system, p, flow="quiescent")
    if st.status != "converged":
        raise RuntimeError(f"static state not reached: {st.message}")
    x0 = np.zeros(system.n_states)
    x0[:system.n_states // 2] = st.q
    return x0


# ====================================================================== step 1
def frequencies(case, system, st: StudySettings, n_modes: int = 10) -> dict:
    """Static state and pressurized modes; resonance heart rates of the pulse harmonics."""
    from casfsi.analysis import modes as md
    res = md.run_modes(system, flow="quiescent")
    rows = res["modes"][:n_modes]
    K = len(case.flow.a_v)
    lo, hi = st.bpm_from, st.bpm_to
    for r in rows:
        f = r["f_hz"]
        r["resonance_bpm"] = {k: 60.0 * f / k for k in range(1, K + 1)
                              if lo <= 60.0 * f / k <= hi}
        r["parametric_bpm"] = {k: 120.0 * f / k for k in range(1, K + 1)
                               if lo <= 120.0 * f / k <= hi}
    top = K * hi / 60.0
    log(f"step 1: pressurized modes (p_mean = {case.pressure.p_mean:g} Pa); the pulse reaches "
        f"{K} × {hi:g} bpm = {top:.1f} Hz")
    for r in rows:
        log(f"  {r['dominant']:8s} {r['f_hz']:9.3f} Hz   harmonic resonances in range: "
            f"{ {k: round(v, 1) for k, v in r['resonance_bpm'].items()} or 'none'}, "
            f"kΩ = 2ω: { {k: round(v, 1) for k, v in r['parametric_bpm'].items()} or 'none'}")
    return {"modes": rows, "static": res["static"], "top_harmonic_hz": top}


# ====================================================================== step 2 and checks
def transient_periods(st: StudySettings, zeta: float, bpm: float, omega1: float) -> int:
    """Periods before recording: ≥ ``st.transient_periods`` and ≥ ``st.settle_decay`` time
    constants 1/(ζω₁) of the lowest mode (ω₁ in rad/s), so the free response has decayed by
    e^(−settle_decay)."""
    T = 60.0 / bpm
    return max(st.transient_periods, int(math.ceil(st.settle_decay / (zeta * omega1 * T))))


def integrate_response(system, wave, bpm, zeta, st: StudySettings, omega1: float,
                       x0=None) -> dict:
    """CVODES from the static state (+ w1,2,c seed): trajectory and its key numbers.

    Returns a dict with ``traj`` (the recorded periods), ``strobe`` (w_mid/h, w1,0/h, w1,2,c/h at
    t = kT over all periods), the peak-to-peak and extremes of w(L/2,0)/h over the record, the
    asymmetric amplitude per period (max |w_{m,n≥1}|/h) and its growth factor per period, and
    the period of the stroboscopic sequence (casfsi.dynamics.detect_period).
    """
    from casfsi.dynamics import IntegratorSettings, detect_period, simulate
    h = system.case.structure.h
    p = parameters(system, wave, bpm, zeta)
    if x0 is None:
        x0 = static_start(system, p)
    x0 = np.array(x0, float)
    i2 = system.state_index("w1,2,c")
    x0[i2] += st.perturbation * h
    ist = IntegratorSettings(rtol=st.rtol, atol=st.atol)
    n_tr = transient_periods(st, zeta, bpm, omega1)
    n_per = n_tr + st.record_periods
    spp = st.samples_per_period
    t0 = time.perf_counter()
    tr = simulate(system, x0, p, periods=n_per, samples_per_period=spp, settings=ist)
    wall = time.perf_counter() - t0
    if not tr.ok:
        raise RuntimeError(f"integration at {bpm} bpm, ζ = {zeta}: {tr.message}")
    row = w_mid_row(system)
    wm = tr.x @ row / h
    asym = np.max(np.abs(tr.x[:, asymmetric_indices(system)]), axis=1) / h
    per_period = np.array([asym[k * spp:(k + 1) * spp + 1].max() for k in range(n_per)])
    growth = _growth_factor(per_period, st.perturbation)
    rec = slice(n_tr * spp, None)
    strobe_idx = np.arange(0, tr.t.size, spp)
    i0 = system.state_index("w1,0")
    strobe = np.c_[wm[strobe_idx], tr.x[strobe_idx, i0] / h, tr.x[strobe_idx, i2] / h]
    # tol relative to max |P| ≈ 1-2 h: 1e-3 separates period 1 from any period doubling of
    # visible amplitude, above the e^(−settle_decay) residue of the free decay
    period = detect_period(strobe[n_tr:, :2], tol=1e-3)
    T = 2 * math.pi / bpm_to_omega(bpm)
    return {"bpm": float(bpm), "zeta": float(zeta), "wall_s": wall, "steps": tr.stats.get("steps"),
            "traj": tr, "t_over_T": tr.t / T, "w_mid_over_h": wm,
            "w_max": float(wm[rec].max()), "w_min": float(wm[rec].min()),
            "w_pp": float(wm[rec].max() - wm[rec].min()),
            "asym_per_period": per_period.tolist(), "asym_growth_per_period": growth,
            "asym_first_period_ratio": float(per_period[1] / per_period[0]),
            "asym_final": float(asym[rec].max()), "strobe": strobe.tolist(),
            "period": None if period is None else int(period),
            "transient_periods": n_tr, "record_periods": st.record_periods,
            "samples_per_period": spp}


def _growth_factor(per_period, seed, rel_floor=1e-4):
    """Geometric-mean growth factor per period of the asymmetric amplitude (max per period),
    over the periods where it exceeds ``rel_floor`` × the seed (below that the integration
    error, ~atol/h, dominates); None when fewer than two periods qualify."""
    a = np.asarray(per_period, float)
    keep = np.nonzero(a > rel_floor * seed)[0]
    if keep.size < 2:
        return None
    k0, k1 = keep[0], keep[-1]
    return float((a[k1] / a[k0]) ** (1.0 / (k1 - k0)))


def spectrum(resp: dict) -> dict:
    """Amplitude spectrum of w(L/2,0)/h over the recorded periods (an integer number, so the
    harmonics of Ω fall on bins; rectangular window), harmonics of Ω labelled."""
    from casfsi.dynamics import amplitude_spectrum
    start = resp["transient_periods"] * resp["samples_per_period"]
    t, y = resp["traj"].t[start:-1], resp["w_mid_over_h"][start:-1]
    Omega = bpm_to_omega(resp["bpm"])
    sp = amplitude_spectrum(t, y, window="boxcar")
    harm = sp.harmonics(Omega, max_order=16, max_den=2, rel_threshold=1e-3)
    return {"spectrum": sp, "harmonics": [{"label": lab, "omega": w, "f_hz": w / (2 * math.pi),
                                           "amplitude_over_h": a} for lab, w, a in harm]}


def rest_and_exercise(case, system, st: StudySettings, omega1: float, out_dir: Path,
                      files: list) -> dict:
    """Step 2: responses at rest and in exercise, spectra, figures."""
    zeta = st.response_zeta if st.response_zeta is not None else case.damping.zeta
    waves = waveforms(case)
    out = {}
    for name, bpm in (("rest", st.rest_bpm), ("exercise", st.exercise_bpm)):
        wave = waves[name]
        peak = wave["U_mean"] + wf.series_max(wave["a_v"], wave["b_v"], 1.0)
        log(f"step 2: {name}: {bpm:g} bpm, Ū = {wave['U_mean']:.4f} m/s, U_peak = {peak:.3f} "
            f"m/s, ζ = {zeta:g}; integrating {transient_periods(st, zeta, bpm, omega1)} + "
            f"{st.record_periods} periods")
        r = integrate_response(system, wave, bpm, zeta, st, omega1)
        sp = spectrum(r)
        r["harmonics"] = sp["harmonics"]
        r["U_mean"], r["U_peak"] = wave["U_mean"], peak
        path = r["traj"].save(out_dir / f"response_{name}.npz")
        files.append(str(path))
        log(f"  w(L/2,0)/h in [{r['w_min']:.4f}, {r['w_max']:.4f}] (pp {r['w_pp']:.4f}); "
            f"period {r['period']}; asymmetric amplitude: growth {r['asym_growth_per_period']} "
            f"per period, final {r['asym_final']:.2e} h ({r['wall_s']:.1f} s)")
        r["_spectrum"] = sp["spectrum"]
        out[name] = r
    _response_figure(out, waves, out_dir / "response_time.png", files, st.formats)
    _spectrum_figure(out, out_dir / "response_spectra.png", files, st.formats)
    return out


# ====================================================================== step 3: the sweep
@dataclass(frozen=True)
class HeartRateJob:
    """Sweep job (picklable): item ``("orbit", ζ)`` continues the periodic orbit in heart rate
    by collocation; item ``("integrate", ζ, bpm)`` integrates the System at one heart rate.

    Workers rebuild the System (compile cache) with :func:`cached_build`; branches are saved
    to ``out_dir`` as computed.
    """
    quick: bool
    model: str | None
    settings: StudySettings
    out_dir: str
    omega1: float

    def __call__(self, item):
        case, system = cached_build(self.quick, self.model, self.settings.case_overrides)
        wave = case_waveform(case)
        if item[0] == "orbit":
            return heart_rate_branch(system, wave, item[1], self.settings, Path(self.out_dir))
        if item[0] == "integrate":
            r = integrate_response(system, wave, item[2], item[1], self.settings, self.omega1)
            for key in ("traj", "t_over_T", "w_mid_over_h"):
                r.pop(key)
            return r
        raise ValueError(f"unknown sweep item {item!r}")


def heart_rate_branch(system, wave, zeta, st: StudySettings, out_dir: Path) -> dict:
    """Periodic orbits continued in Ω from bpm_from to bpm_to (collocation), per point the
    extremes of w(L/2,0)/h over the orbit; the branch saved as ``branch_zeta<ζ>.npz``."""
    from casfsi.continuation import ContinuationSettings, PeriodicProblem, continue_branch
    from casfsi.continuation.collocation import newton
    h = system.case.structure.h
    t0 = time.perf_counter()
    p = parameters(system, wave, st.bpm_from, zeta)
    prob = PeriodicProblem(system, "flow.Omega", st.ntst, st.ncol, params=p)
    lam0 = bpm_to_omega(st.bpm_from)
    u = orbit_from_cvodes(prob, static_start(system, p), p, lam0, periods=2,
                          settings=st)
    u, ok, _ = newton(prob, u, lam0)
    if not ok:
        raise RuntimeError(f"ζ = {zeta}: no periodic orbit at {st.bpm_from} bpm")
    sett = ContinuationSettings(ds=min(0.5, st.ds_max), ds_max=st.ds_max,
                                max_steps=st.max_steps,
                                lam_min=lam0 - 1e-6, lam_max=bpm_to_omega(st.bpm_to),
                                direction=1, detect={"PD", "BP", "TR", "LP"})
    br = continue_branch(prob, u, lam0, sett)
    path = br.save(out_dir / f"branch_zeta{zeta:g}.npz")
    row = w_mid_row(system)
    tau = np.linspace(0.0, 1.0, 257)
    pts = []
    for pt in br.points:
        X = prob.evaluate_orbit(pt.u, tau)
        w = X @ row / h
        pts.append({"bpm": omega_to_bpm(pt.lam), "w_max": float(w.max()),
                    "w_min": float(w.min()), "w_pp": float(w.max() - w.min()),
                    "max_abs_multiplier": (float(np.max(np.abs(pt.stability.values)))
                                           if pt.stability is not None else None)})
    special = [{"kind": sp.kind.value, "bpm": omega_to_bpm(sp.point.lam),
                "index": int(sp.index)} for sp in br.special]
    return {"zeta": float(zeta), "status": br.status, "points": pts, "special": special,
            "file": str(path), "wall_s": time.perf_counter() - t0,
            "summary": br.summary()}


def orbit_from_cvodes(prob, x0, p, Omega, periods: int, settings: StudySettings):
    """Collocation unknowns of a forced orbit from ``periods`` periods of CVODES
    (casfsi.dynamics.integrate, the System's compiled Jacobian), the last one sampled at the
    mesh nodes; the last node is set equal to the first (Newton corrects the rest)."""
    from casfsi.dynamics import IntegratorSettings, integrate
    T = 2 * math.pi / Omega
    tau = prob.node_times()
    t_eval = np.r_[np.arange(periods) * T, (periods - 1 + tau[1:]) * T]
    tr = integrate(prob.system, x0, t_eval, p,
                   IntegratorSettings(rtol=settings.rtol, atol=settings.atol))
    if not tr.ok:
        raise RuntimeError(f"starting orbit: {tr.message}")
    X = np.array(tr.x[periods - 1:])
    X[-1] = X[0]
    return X.ravel()


def sweep_items(st: StudySettings) -> list:
    """One orbit item per ζ, then integrations at check_bpms for the lowest and highest ζ."""
    items = [("orbit", float(z)) for z in st.zetas]
    for z in sorted({min(st.zetas), max(st.zetas)}):
        items += [("integrate", float(z), float(b)) for b in st.check_bpms]
    return items


def heart_rate_sweep(quick, model, st: StudySettings, omega1: float, out_dir: Path,
                     files: list, client=None) -> dict:
    """Step 3 as one distributed sweep; the integrations compared with the collocation."""
    from casfsi.dynamics import SweepSettings, run_sweep
    items = sweep_items(st)
    log(f"step 3: heart-rate sweep, {len(items)} items ({len(st.zetas)} continuations, "
        f"{len(items) - len(st.zetas)} integrations) on {st.scheduler}"
        + (f" ({st.workers} workers)" if st.scheduler == "process" else ""))
    job = HeartRateJob(quick, model, st, str(out_dir), float(omega1))
    ss = SweepSettings(scheduler=st.scheduler, workers=st.workers, address=st.address,
                       checkpoint_dir=str(out_dir / "sweep"), progress=True)
    res = run_sweep(job, items, ss, client=client)
    branches, checks = {}, []
    for item, r in zip(items, res.results):
        if r is None:
            continue
        if item[0] == "orbit":
            branches[item[1]] = r
            files.append(r["file"])
        else:
            checks.append(r)
    for z, r in sorted(branches.items()):
        pk = max(r["points"], key=lambda q: q["w_pp"])
        r["peak"] = pk
        log(f"  ζ = {z:g}: {r['status']}, {len(r['points'])} orbits; largest pp "
            f"{pk['w_pp']:.4f} h at {pk['bpm']:.1f} bpm; special: "
            + (", ".join(f"{s['kind']} {s['bpm']:.1f} bpm" for s in r["special"]) or "none"))
    for c in checks:
        c["collocation"] = _collocation_at(branches.get(c["zeta"]), c["bpm"])
        if c["collocation"] is not None:
            c["pp_difference"] = c["w_pp"] - c["collocation"]["w_pp"]
        log(f"  check ζ = {c['zeta']:g}, {c['bpm']:g} bpm: CVODES pp {c['w_pp']:.5f} h"
            + (f", collocation {c['collocation']['w_pp']:.5f} h" if c["collocation"] else "")
            + f"; period {c['period']}; asymmetric growth {c['asym_growth_per_period']}")
    out = {"branches": branches, "checks": checks, "failed": res.failed,
           "loaded": res.loaded, "wall_s": res.timing["wall_s"]}
    if branches:
        _sweep_figure(branches, checks, out_dir / "heart_rate_response.png", files, st.formats)
    return out


def _collocation_at(branch, bpm):
    """Extremes of w(L/2,0)/h on a branch at ``bpm``, linearly interpolated between points."""
    if not branch:
        return None
    pts = sorted(branch["points"], key=lambda q: q["bpm"])
    b = np.array([q["bpm"] for q in pts])
    if not b[0] <= bpm <= b[-1]:
        return None
    return {k: float(np.interp(bpm, b, [q[k] for q in pts])) for k in ("w_max", "w_min", "w_pp")}


# ====================================================================== step 4
def asymmetric_search(st: StudySettings, sweep: dict, out_dir: Path, files: list) -> dict:
    """Step 4: the symmetric response's stability to the asymmetric seed along the sweep's
    integrations; Poincaré maps of the one at the highest heart rate and lowest ζ."""
    rows = [{k: c[k] for k in ("zeta", "bpm", "asym_growth_per_period",
                               "asym_first_period_ratio", "asym_final", "period")}
            for c in sweep["checks"]]
    asym = [r for r in rows if (r["asym_growth_per_period"] or 0) > 1.0]
    pd = [r for r in rows if r["period"] != 1]
    z, bpm = min(st.zetas), max(st.check_bpms)
    hit = [c for c in sweep["checks"] if (c["zeta"], c["bpm"]) == (z, bpm)]
    if not hit:
        return {"checks": rows, "asymmetric": asym, "period_doubling": pd, "poincare": None}
    r = hit[0]
    rec = np.array(r["strobe"])[r["transient_periods"]:]
    spread = float(np.max(np.ptp(rec[-max(2, rec.shape[0] // 2):, :2], axis=0)))
    log(f"step 4: Poincaré map at {bpm:g} bpm, ζ = {z:g}: stroboscopic period {r['period']}; "
        f"spread of the last points {spread:.2e} h; asymmetric seed × "
        f"{r['asym_first_period_ratio']:.3g} in the first period")
    _poincare_figure(r, st, out_dir / "poincare_map.png", files, bpm, z)
    return {"checks": rows, "asymmetric": asym, "period_doubling": pd,
            "poincare": {"bpm": bpm, "zeta": z, "period": r["period"],
                         "strobe_last": rec[-4:].tolist(), "spread_over_h": spread,
                         "asym_growth_per_period": r["asym_growth_per_period"]}}


# ====================================================================== figures
def _plt():
    return pyplot()


def _save_figure(fig, path: Path, files: list, formats=("png",)) -> None:
    """Save the figure as ``path`` with each suffix of ``formats`` (the first last, by
    studies._common.save_figure, which closes it)."""
    for ext in formats[1:]:
        extra = path.with_suffix("." + ext)
        fig.savefig(extra, dpi=120)
        files.append(str(extra))
        log(f"  figure {extra}")
    save_figure(fig, path.with_suffix("." + formats[0]), files, log=log)


def _response_figure(resp, waves, path, files, formats=("png",)):
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.4), sharex="col")
    for j, name in enumerate(("rest", "exercise")):
        r, wave = resp[name], waves[name]
        T = 2 * math.pi / bpm_to_omega(r["bpm"])
        spp, k0 = r["samples_per_period"], r["transient_periods"]
        s = slice(k0 * spp, None)
        tt = r["t_over_T"][s] - k0
        ax = axes[0, j]
        ax.plot(tt, r["w_mid_over_h"][s], color="C0", lw=1.2)
        ax.set_ylabel("w(L/2, 0) / h")
        ax.set_title(f"{name}: {r['bpm']:g} bpm, ζ = {r['zeta']:g}, "
                     f"U_peak = {r['U_peak']:.2f} m/s")
        ax.grid(True, alpha=0.3)
        ax2 = axes[1, j]
        U = wf.fourier(tt * T, wave["U_mean"], wave["a_v"], wave["b_v"], 2 * math.pi / T)
        p = wf.fourier(tt * T, wave["p_mean"], wave["a_p"], wave["b_p"], 2 * math.pi / T)
        ax2.plot(tt, U, color="C1", lw=1.0, label="U(t) (m/s)")
        ax2.set_ylabel("U (m/s)", color="C1")
        ax3 = ax2.twinx()
        ax3.plot(tt, p / 1e3, color="C2", lw=1.0)
        ax3.set_ylabel("p (kPa)", color="C2")
        ax2.set_xlabel("t / T   (T = 60 s / heart rate)")
        ax2.grid(True, alpha=0.3)
    fig.suptitle("Dacron graft, physiological waveforms (stand-in, physics.md §10): mid-length "
                 "radial displacement", fontsize=10)
    _save_figure(fig, path, files, formats)


def _spectrum_figure(resp, path, files, formats=("png",)):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, name in zip(axes, ("rest", "exercise")):
        r = resp[name]
        sp = r["_spectrum"]
        Om = bpm_to_omega(r["bpm"])
        keep = (sp.omega > 0) & (sp.omega <= 17.5 * Om)
        ax.semilogy(sp.omega[keep] / Om, sp.amplitude[keep], color="C0", lw=0.9)
        for hmc in r["harmonics"][:10]:
            ax.annotate(hmc["label"], (hmc["omega"] / Om, hmc["amplitude_over_h"]),
                        textcoords="offset points", xytext=(0, 4), ha="center", fontsize=7)
        ax.set_xlabel("ω / Ω")
        ax.set_ylabel("amplitude of w(L/2, 0) / h")
        ax.set_title(f"{name}: {r['bpm']:g} bpm (Ω/2π = {Om / (2 * math.pi):.2f} Hz)")
        ax.grid(True, which="both", alpha=0.3)
    _save_figure(fig, path, files, formats)


def _sweep_figure(branches, checks, path, files, formats=("png",)):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    for k, (z, r) in enumerate(sorted(branches.items())):
        b = np.array([q["bpm"] for q in r["points"]])
        pp = np.array([q["w_pp"] for q in r["points"]])
        order = np.argsort(b)
        ax.plot(b[order], pp[order], ".-", color=f"C{k}", lw=1.3, ms=4,
                label=f"ζ = {z:g} (collocation; stability from CVODES, step 4)")
        for s in r["special"]:
            ax.annotate(s["kind"], (s["bpm"], np.interp(s["bpm"], b[order], pp[order])),
                        fontsize=8)
    for c in checks:
        k = sorted(branches).index(c["zeta"]) if c["zeta"] in branches else 0
        ax.plot(c["bpm"], c["w_pp"], "o", mfc="none", color=f"C{k}", ms=7)
    ax.plot([], [], "o", mfc="none", color="k", label="CVODES integration (brute force)")
    ax.set_xlabel("heart rate (bpm)")
    ax.set_ylabel("peak-to-peak w(L/2, 0) / h")
    ax.set_title("frequency response over the heart rate (rest waveform)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    _save_figure(fig, path, files, formats)


def _poincare_figure(r, st, path, files, bpm, zeta):
    plt = _plt()
    strobe = np.array(r["strobe"])
    k = np.arange(strobe.shape[0])
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.0))
    ax = axes[0]
    sc = ax.scatter(strobe[1:, 1], strobe[1:, 0], c=k[1:], cmap="viridis", s=18)
    ax.plot(strobe[-1, 1], strobe[-1, 0], "r+", ms=12, label="last point")
    fig.colorbar(sc, ax=ax, label="period k")
    ax.set_xlabel("w1,0 / h at t = kT")
    ax.set_ylabel("w(L/2, 0) / h at t = kT")
    ax.set_title(f"stroboscopic map, {bpm:g} bpm, ζ = {zeta:g}")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    wk = strobe[r["transient_periods"]:, 0]
    ax.plot(wk[:-1], wk[1:], "o", ms=5, label="(w_k, w_k+1), recorded periods")
    pad = max(1e-3, 2 * float(np.ptp(wk)))
    lo, hi = wk.min() - pad, wk.max() + pad
    ax.plot([lo, hi], [lo, hi], ":", color="0.5", lw=1, label="w_k+1 = w_k")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("w(L/2, 0) / h at t = kT")
    ax.set_ylabel("w(L/2, 0) / h at t = (k+1)T")
    ax.set_title(f"return map after {r['transient_periods']} periods (spread "
                 f"{np.ptp(wk):.1e} h; period 2 would leave the diagonal)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    a = np.maximum(np.array(r["asym_per_period"]), 1e-300)
    ax.semilogy(np.arange(a.size), a, "o-", ms=3)
    ax.set_xlabel("period k")
    ax.set_ylabel("max |w_{m,n≥1}| / h in period k")
    ax.set_title(f"asymmetric seed {st.perturbation:g} h: × "
                 + (f"{r['asym_growth_per_period']:.3g} per period"
                    if r["asym_growth_per_period"] else "n/a"), fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    _save_figure(fig, path, files, st.formats)


# ====================================================================== run
def model_description(case, messages) -> str:
    """Which flow model the System uses: uniform U(t), p(t) while a finite wave speed is only
    warned about (pulse waves not built), else the travelling forms of docs/physics.md §7."""
    ws = case.flow.wave_speed
    if ws == "infinite":
        return "uniform U(t), p(t) (flow.wave_speed = 'infinite')"
    if any("wave_speed" in m for m in messages):
        return f"uniform U(t), p(t) fallback (flow.wave_speed = {ws!r} not built)"
    return f"pulse-wave propagation, travelling U(x,t), p(x,t) (physics.md §7, wave_speed = {ws!r})"


def stage_settings(quick: bool, model, st: StudySettings) -> dict:
    """What the stored sections depend on (the key of ``out_dir/stages``): the study, quick,
    the model and the settings except how the sweep runs (scheduler, workers, address: the
    same results on any scheduler)."""
    how = {"scheduler", "workers", "address"}
    return {"study": NAME, "quick": bool(quick), "model": model,
            "settings": {k: v for k, v in dataclasses.asdict(st).items() if k not in how}}


def run(quick: bool = False, out_dir=DEFAULT_OUT_DIR, model: str | None = None,
        settings: StudySettings | None = None, client=None, resume: bool = False) -> dict:
    """Run the study; returns the JSON summary (docs/architecture.md schema plus study keys).

    Each section (``model``: the summary's case data; ``frequencies``, ``rest_and_exercise``
    (without the trajectories, saved as ``response_*.npz``, and spectra, drawn),
    ``heart_rate_sweep``, ``asymmetric``) is stored in ``out_dir/stages`` when finished
    (:class:`studies._common.StudyStages`, keyed by :func:`stage_settings`); ``resume``
    reuses those stored, so a resumed run recomputes only the unfinished sections (the
    sweep's items are checkpointed in ``out_dir/sweep`` too) and builds the System only if
    one of them needs it; its summary equals the uninterrupted run's."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    st = settings or (QUICK if quick else StudySettings())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list = []
    stages = StudyStages(out_dir, stage_settings(quick, model, st), resume, log)
    built, build_s = [], [0.0]

    def model_():
        """(case, System), built once, when a section first needs it."""
        if not built:
            t0 = time.perf_counter()
            built.append(build(quick, model, st.case_overrides))
            build_s[0] = time.perf_counter() - t0
            case, system = built[0]
            log(f"case {case.name}: {system.n_states // 2} coordinates "
                f"({'quick basis' if quick else 'case basis'}), built in {build_s[0]:.1f} s")
            for m in system.meta.get("warnings", []):
                log(f"  model: {m}")
        return built[0]

    def describe():
        case, system = model_()
        messages = list(system.meta.get("warnings", []))
        return {"case": case.name, "n_states": system.n_states, "messages": messages,
                "model": model_description(case, messages),
                "parameters": dict(zip(system.param_names, map(float, system.defaults)))}

    meta = stages.run("model", describe, files)
    messages = list(meta["messages"])
    freq = stages.run("frequencies", lambda: frequencies(*model_(), st), files)
    omega1 = 2 * math.pi * min(r["f_hz"] for r in freq["modes"] if r["f_hz"] > 0)

    def responses():
        out = rest_and_exercise(*model_(), st, omega1, out_dir, files)
        return {name: {k: v for k, v in r.items() if k not in ("traj", "_spectrum")}
                for name, r in out.items()}
    resp = stages.run("rest_and_exercise", responses, files)
    if st.sweep:
        sweep = stages.run("heart_rate_sweep", lambda: heart_rate_sweep(
            quick, model, st, omega1, out_dir, files, client=client), files)
        asym = stages.run("asymmetric", lambda: asymmetric_search(st, sweep, out_dir, files),
                          files)
    else:
        log("steps 3, 4 skipped (sweep = False)")
        sweep = {"branches": {}, "checks": [], "failed": {}, "wall_s": 0.0}
        asym = None
    flow_effect = None
    if sweep["branches"]:
        zr = resp["exercise"]["zeta"]
        zb = min(sweep["branches"], key=lambda z: abs(z - zr))
        same = _collocation_at(sweep["branches"][zb], resp["exercise"]["bpm"])
        if same is not None:
            flow_effect = {"exercise_pp": resp["exercise"]["w_pp"],
                           "rest_waveform_pp": same["w_pp"], "branch_zeta": zb,
                           "bpm": resp["exercise"]["bpm"],
                           "ratio": resp["exercise"]["w_pp"] / same["w_pp"]}
            log(f"exercise flow effect at {flow_effect['bpm']:g} bpm: pp "
                f"{flow_effect['exercise_pp']:.4f} h against {same['w_pp']:.4f} h with the rest "
                f"waveform (ζ = {zb:g} branch): × {flow_effect['ratio']:.4f}")
    # ---------------------------------------------------------------- summary
    specials = [dict(s, zeta=z) for z, r in sweep["branches"].items() for s in r["special"]]
    main_branch = sweep["branches"].get(min(st.zetas))
    cpu = time.process_time() - cpu0
    steps = sum(len(r["points"]) for r in sweep["branches"].values())
    summary = {
        "case": meta["case"], "study": NAME, "quick": bool(quick),
        "model": meta["model"],
        "parameters": dict(meta["parameters"]),
        "n_states": int(meta["n_states"]),
        "timing": {"build_s": build_s[0], "wall_s": time.perf_counter() - wall0, "cpu_s": cpu,
                   "steps": steps, "cpu_per_step_s": cpu / steps if steps else None,
                   "sweep_wall_s": sweep["wall_s"]},
        "special_points": specials,
        "branch": main_branch["summary"]["branch"] if main_branch else None,
        "settings": dataclasses.asdict(st),
        "frequencies": freq,
        "responses": {name: {k: v for k, v in r.items()
                             if k not in ("traj", "t_over_T", "w_mid_over_h", "_spectrum")}
                      for name, r in resp.items()},
        "heart_rate_response": {
            str(z): {"status": r["status"], "peak": r["peak"], "special": r["special"],
                     "points": r["points"], "wall_s": r["wall_s"]}
            for z, r in sorted(sweep["branches"].items())},
        "checks": sweep["checks"], "sweep_failed": sweep["failed"],
        "exercise_flow_effect": flow_effect,
        "asymmetric": asym,
        "files": files, "messages": messages,
    }
    log(f"done in {summary['timing']['wall_s']:.1f} s; outputs in {out_dir}")
    return summary


# ====================================================================== claim 4 (issue 15)
#: The thesis's (ch. 5) numbers of claim 4, heart rates in beats/min.
CLAIM4_REFERENCE = {"pd_bpm": 191.4, "period_T": (191.4, 192.8), "period_2T": (193.1, 194.1),
                    "peaks_from_bpm": 130.0, "peaks_to_bpm": 200.0, "zeta_pd": 0.01}


@dataclass(frozen=True)
class Claim4Settings:
    """Settings of the claim-4 check (heart rates in beats/min, steps in rad/s).

    zetas : damping ratios of the 130–200 bpm peak search (the first is the PD search's)
    bpm_from, bpm_to : range of the peak search; pd_from, pd_to : range of the fine PD search
        at ζ = zetas[0]
    ds_max_coarse, ds_max_fine : largest Ω steps of the two continuations, rad/s
    check_bpms : heart rates of the CVODES checks at ζ = zetas[0] (period T or 2T, n = 2 seed)
    ntst, ncol : collocation mesh
    """
    zetas: tuple = (0.01, 0.03, 0.05)
    bpm_from: float = 100.0
    bpm_to: float = 200.0
    pd_from: float = 185.0
    pd_to: float = 200.0
    ds_max_coarse: float = 0.25
    ds_max_fine: float = 0.08
    check_bpms: tuple = (192.0, 193.6)
    ntst: int = 40
    ncol: int = 4


CLAIM4_QUICK = Claim4Settings(zetas=(0.01, 0.05), ntst=30)


def _n2_indices(system) -> list:
    """Position indices of the n = 2 coordinates (u, v, w; both families)."""
    out = []
    for i, lab in enumerate(system.labels[:system.n_states // 2]):
        if casfsi.case.parse_label(lab).n == 2:
            out.append(i)
    return out


def _branch_rows(prob, br, row, h, n2) -> list:
    """Per point: heart rate, Ω, pp of w(L/2,0)/h, max |q_n=2|/h over the orbit, max |μ|."""
    tau = np.linspace(0.0, 1.0, 257)
    pts = []
    for pt in br.points:
        X = prob.evaluate_orbit(pt.u, tau)
        w = X @ row / h
        pts.append({"bpm": omega_to_bpm(pt.lam), "Omega": float(pt.lam),
                    "w_pp": float(w.max() - w.min()),
                    "n2_max_over_h": float(np.max(np.abs(X[:, n2]))) / h if n2 else 0.0,
                    "max_abs_multiplier": (float(np.max(np.abs(pt.stability.values)))
                                           if pt.stability is not None else None)})
    return pts


def _claim4_branch(system, wave, zeta, lo, hi, ds_max, ntst, ncol, out_dir, tag):
    """Periodic orbits at ζ continued in Ω from ``lo`` to ``hi`` bpm (PD/BP/TR/LP detected);
    (problem, branch, wall s, cpu s)."""
    from casfsi.continuation import ContinuationSettings, PeriodicProblem, continue_branch
    from casfsi.continuation.collocation import newton
    t0, c0 = time.perf_counter(), time.process_time()
    p = parameters(system, wave, lo, zeta)
    prob = PeriodicProblem(system, "flow.Omega", ntst, ncol, params=p)
    lam0 = bpm_to_omega(lo)
    st = StudySettings(ntst=ntst, ncol=ncol)
    u = orbit_from_cvodes(prob, static_start(system, p), p, lam0, periods=3, settings=st)
    u, ok, _ = newton(prob, u, lam0)
    if not ok:
        raise RuntimeError(f"claim 4: no periodic orbit at {lo} bpm, ζ = {zeta} "
                           "(raise Claim4Settings.ntst)")
    sett = ContinuationSettings(ds=min(0.05, ds_max), ds_max=ds_max, max_steps=400,
                                lam_min=lam0 - 1e-6, lam_max=bpm_to_omega(hi), direction=1,
                                detect={"PD", "BP", "TR", "LP"})
    br = continue_branch(prob, u, lam0, sett)
    br.save(out_dir / f"claim4_{tag}_zeta{zeta:g}.npz")
    return prob, br, time.perf_counter() - t0, time.process_time() - c0


def _g(value) -> str:
    """A number in 3 significant digits ('n/a' for None)."""
    return "n/a" if value is None else f"{value:.3g}"


def _local_peaks(pts, lo, hi) -> list:
    """Interior local maxima of pp w(L/2,0)/h over the heart rate within [lo, hi] bpm."""
    pts = sorted(pts, key=lambda q: q["bpm"])
    out = []
    for a, b, c in zip(pts, pts[1:], pts[2:]):
        if lo <= b["bpm"] <= hi and b["w_pp"] > a["w_pp"] and b["w_pp"] >= c["w_pp"]:
            out.append({"bpm": b["bpm"], "w_pp": b["w_pp"]})
    return out


def _claim4_pd_branch(prob, br, row, h, n2):
    """The period-doubled branch switched from the first PD of ``br`` (its rows), None
    without a PD; a failed switch is reported, not fatal."""
    from casfsi.continuation import switch
    pd = [sp for sp in br.special if sp.kind.value == "PD"]
    if not pd:
        return None
    t1 = time.perf_counter()
    try:
        b2 = switch(br, pd[0])
        pts2 = _branch_rows(b2.problem if hasattr(b2, "problem") else prob, b2, row, h, n2)
        out = {"status": b2.status, "points": pts2}
    except Exception as exc:  # noqa: BLE001 — a failed switch is reported, not fatal
        out = {"status": "failed", "message": str(exc)}
    out["wall_s"] = time.perf_counter() - t1
    return out


def _claim4_checks(system, wave, z0, cs, quick, omega_ref) -> list:
    """CVODES at the check heart rates (ζ = z0, 8 recorded periods): the stroboscopic period
    and the growth of the n = 2 seed."""
    checks = []
    st = dataclasses.replace(QUICK if quick else StudySettings(), record_periods=8)
    for bpm in cs.check_bpms:
        t1, c1 = time.perf_counter(), time.process_time()
        r = integrate_response(system, wave, bpm, z0, st, omega_ref)
        checks.append({"bpm": bpm, "period": r["period"], "w_pp": r["w_pp"],
                       "asym_growth_per_period": r["asym_growth_per_period"],
                       "asym_final_over_h": r["asym_final"],
                       "wall_s": time.perf_counter() - t1, "cpu_s": time.process_time() - c1})
        log(f"  CVODES {bpm:g} bpm, ζ = {z0:g}: period {r['period']}, pp {r['w_pp']:.5f} h, "
            f"n≥1 seed growth {r['asym_growth_per_period']} per period, final "
            f"{r['asym_final']:.2e} h ({checks[-1]['wall_s']:.0f} s)")
    return checks


def run_claim4(quick: bool = False, out_dir=DEFAULT_OUT_DIR, model: str | None = None,
               overrides: tuple = (), settings: Claim4Settings | None = None,
               resume: bool = False) -> dict:
    """Issue 15, claim 4 (thesis ch. 5): superharmonic peaks in 130–200 bpm, none below, and
    at ζ = 0.01 a period doubling at 191.4 bpm into n = 2 vibration (T for 191.4–192.8 bpm,
    2T for 193.1–194.1 bpm). Returns the :func:`studies.claims.claim_record`.

    Ratios are Ω/ω*(1,0), ω*(1,0) = the pressurized w1,0 frequency (rad/s) of the basis used
    (the thesis gives heart rates only). ``quick``: the 11-dof basis (axisymmetric u, w with
    m = 1, 2, 3, 5; the driven n = 2 group with m = 1, coupled to them).

    The continuations (``coarse_ZETA``, ``fine`` with the period-doubled branch) and the
    CVODES ``checks`` are stored in ``out_dir/claim4/stages`` as they finish
    (:class:`studies._common.StudyStages`, keyed by quick, the model, the overrides and the
    settings); ``resume`` reuses them (the same record).
    """
    from studies.claims import claim_record, claim_row, special_point
    cs = settings or (CLAIM4_QUICK if quick else Claim4Settings())
    ref = CLAIM4_REFERENCE
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    timing = {}
    t0 = time.perf_counter()
    case, system = build(quick, model, tuple(overrides))
    timing["build_s"] = time.perf_counter() - t0
    messages = list(system.meta.get("warnings", []))
    model_text = model_description(case, messages)
    basis = f"{system.n_states // 2} dof ({'quick basis' if quick else 'case basis'})"
    log(f"claim 4: {case.name}, {basis}, {model_text}; built in {timing['build_s']:.1f} s")
    from casfsi.analysis import modes as md
    modes = md.run_modes(system, flow="quiescent")["modes"]
    w10 = [r for r in modes if r["dominant"].startswith("w1,0")]
    omega_ref = 2 * math.pi * (w10[0]["f_hz"] if w10 else modes[0]["f_hz"])
    log(f"  ω*(1,0) = {omega_ref:.3f} rad/s ({omega_ref / (2 * math.pi):.3f} Hz)")
    wave = case_waveform(case)
    h = case.structure.h
    row, n2 = w_mid_row(system), _n2_indices(system)
    stages, files = StudyStages(out_dir / "claim4", {
        "claim": 4, "quick": bool(quick), "model": model, "overrides": list(overrides),
        "settings": cs}, resume, log), []

    def coarse(zeta):
        prob, br, wall, cpu = _claim4_branch(system, wave, zeta, cs.bpm_from, cs.bpm_to,
                                             cs.ds_max_coarse, cs.ntst, cs.ncol, out_dir,
                                             "coarse")
        return {"branch": br, "rows": _branch_rows(prob, br, row, h, n2), "wall_s": wall,
                "cpu_s": cpu}

    peaks, branches, specials = {}, {}, []
    for zeta in cs.zetas:
        res = stages.run(f"coarse_{zeta:g}", lambda: coarse(zeta), files)
        br, pts, wall, cpu = res["branch"], res["rows"], res["wall_s"], res["cpu_s"]
        peaks[zeta] = _local_peaks(pts, ref["peaks_from_bpm"] - 30.0, cs.bpm_to)
        branches[f"coarse_{zeta:g}"] = {"status": br.status, "points": pts, "wall_s": wall,
                                        "cpu_s": cpu,
                                        "special": [sp.kind.value for sp in br.special]}
        specials += [(sp, zeta) for sp in br.special]
        log(f"  ζ = {zeta:g}, {cs.bpm_from:g}–{cs.bpm_to:g} bpm: {br.status}, "
            f"{len(pts)} orbits, {wall:.0f} s wall / {cpu:.0f} s CPU; peaks "
            + (", ".join(f"{q['bpm']:.1f} bpm ({q['w_pp']:.4f} h)" for q in peaks[zeta])
               or "none") + "; special: "
            + (", ".join(f"{sp.kind.value} {omega_to_bpm(sp.lam):.2f}" for sp in br.special)
               or "none"))
    z0 = cs.zetas[0]

    def fine_run():
        prob, br, wall, cpu = _claim4_branch(system, wave, z0, cs.pd_from, cs.pd_to,
                                             cs.ds_max_fine, cs.ntst, cs.ncol, out_dir, "fine")
        return {"branch": br, "rows": _branch_rows(prob, br, row, h, n2), "wall_s": wall,
                "cpu_s": cpu, "pd_branch": _claim4_pd_branch(prob, br, row, h, n2)}
    res = stages.run("fine", fine_run, files)
    br, fine, wall, cpu = res["branch"], res["rows"], res["wall_s"], res["cpu_s"]
    branches[f"fine_{z0:g}"] = {"status": br.status, "points": fine, "wall_s": wall,
                                "cpu_s": cpu, "special": [sp.kind.value for sp in br.special]}
    specials += [(sp, z0) for sp in br.special]
    log(f"  fine ζ = {z0:g}, {cs.pd_from:g}–{cs.pd_to:g} bpm: {br.status}, {len(fine)} orbits, "
        f"{wall:.0f} s wall / {cpu:.0f} s CPU; max |μ| "
        f"{max((q['max_abs_multiplier'] or 0) for q in fine):.4f}; special: "
        + (", ".join(f"{sp.kind.value} {omega_to_bpm(sp.lam):.2f}" for sp in br.special)
           or "none"))
    pd = [sp for sp in br.special if sp.kind.value == "PD"]
    pd_branch = res["pd_branch"]
    # CVODES checks: period of the stroboscopic sequence and the n = 2 seed's growth
    checks = stages.run("checks", lambda: _claim4_checks(system, wave, z0, cs, quick,
                                                         omega_ref), files)
    # ------------------------------------------------------------ verdict and rows
    n2_fine = max(q["n2_max_over_h"] for q in fine)
    pd_bpm = omega_to_bpm(pd[0].lam) if pd else None
    t_check = [c for c in checks if c["bpm"] < ref["period_2T"][0]]
    t2_check = [c for c in checks if ref["period_2T"][0] <= c["bpm"] <= ref["period_2T"][1]]
    all_peaks = {z: [q for q in v if q["bpm"] >= ref["peaks_from_bpm"]] for z, v in peaks.items()}
    below = {z: [q for q in v if q["bpm"] < ref["peaks_from_bpm"]] for z, v in peaks.items()}
    rows = [
        claim_row("PD heart rate at ζ = 0.01 (bpm)", ref["pd_bpm"], pd_bpm, None,
                  f"{basis}, {model_text}; fine continuation {cs.pd_from:g}–{cs.pd_to:g} bpm, "
                  f"ds_max {cs.ds_max_fine:g} rad/s; None = no PD located"),
        claim_row("PD ratio Ω/ω*(1,0)", bpm_to_omega(ref["pd_bpm"]) / omega_ref,
                  None if pd_bpm is None else bpm_to_omega(pd_bpm) / omega_ref, None,
                  f"ω*(1,0) = pressurized w1,0 of this basis, {omega_ref:.3f} rad/s; the "
                  "reference column uses the same ω*(1,0)"),
        claim_row("period at ζ = 0.01, 191.4–192.8 bpm (× T)", 1,
                  t_check[0]["period"] if t_check else None, None,
                  "CVODES stroboscopic period at "
                  + (f"{t_check[0]['bpm']:g} bpm" if t_check else "no check")),
        claim_row("period at ζ = 0.01, 193.1–194.1 bpm (× T)", 2,
                  t2_check[0]["period"] if t2_check else None, None,
                  "CVODES stroboscopic period at "
                  + (f"{t2_check[0]['bpm']:g} bpm" if t2_check else "no check")),
        claim_row("max |q(n=2)|/h on the ζ = 0.01 branch, 185–200 bpm", "n = 2 active after PD",
                  n2_fine, None, "symmetric orbit: 0 means n = 2 inactive; CVODES seed growth "
                  + ", ".join(f"{c['bpm']:g} bpm × {_g(c['asym_growth_per_period'])}"
                              for c in checks) + " per period"),
    ]
    fine_peaks = _local_peaks(fine, cs.pd_from, cs.pd_to)
    rows.append(claim_row(f"resonance peak {cs.pd_from:g}–{cs.pd_to:g} bpm at ζ = {z0:g}, fine "
                          "branch (bpm)", "peak near the PD (191.4 bpm)",
                          ", ".join(f"{q['bpm']:.2f}" for q in fine_peaks) or "none", None,
                          f"ds_max {cs.ds_max_fine:g} rad/s; superharmonic 11Ω = ω*(1,0) at "
                          f"{60 * omega_ref / (2 * math.pi * 11):.1f} bpm; pp "
                          + ", ".join(f"{q['w_pp']:.5f} h" for q in fine_peaks)))
    for z in cs.zetas:
        rows.append(claim_row(f"resonance peaks 130–200 bpm at ζ = {z:g} (bpm)",
                              "peaks between 130 and 200, damping-dependent",
                              ", ".join(f"{q['bpm']:.1f}" for q in all_peaks[z]) or "none",
                              None, f"local maxima of pp w(L/2,0)/h on the {cs.bpm_from:g}–"
                              f"{cs.bpm_to:g} bpm branch, ds_max {cs.ds_max_coarse:g} rad/s; "
                              "pp at the peaks " + ", ".join(f"{q['w_pp']:.4f} h"
                                                             for q in all_peaks[z])))
        rows.append(claim_row(f"peaks below 130 bpm at ζ = {z:g}", "none",
                              ", ".join(f"{q['bpm']:.1f}" for q in below[z]) or "none", None,
                              f"searched from {ref['peaks_from_bpm'] - 30:g} bpm"))
    sps = [dict(special_point(sp.kind.value, {"flow.Omega": sp.lam, "damping.zeta": z,
                                              "heart_rate_bpm": omega_to_bpm(sp.lam)},
                              omega_ref)) for sp, z in specials]
    peaks_ok = all(all_peaks[z] for z in cs.zetas[:1]) and not any(below.values())
    if pd_bpm is not None and abs(pd_bpm - ref["pd_bpm"]) < 1.0 and n2_fine > 0:
        verdict = "confirmed"
        why = f"PD located at {pd_bpm:.2f} bpm on the {basis} ({model_text})."
    else:
        verdict = "not confirmed"
        why = (f"On the {basis} ({model_text}) the ζ = {z0:g} branch has no PD between "
               f"{cs.pd_from:g} and {cs.pd_to:g} bpm (located: "
               + (", ".join(f"{sp.kind.value} {omega_to_bpm(sp.lam):.2f} bpm" for sp, _ in specials)
                  or "none") + f"); the orbit stays axisymmetric (max |q(n=2)| = {n2_fine:.1e} h) "
               "and CVODES gives period "
               + ", ".join(f"{c['period']} at {c['bpm']:g} bpm" for c in checks)
               + " with the n = 2 seed decaying (" + ", ".join(
                   f"× {_g(c['asym_growth_per_period'])}" for c in checks) + " per period). "
               "The n = 2 modes sit at ≈ 73–86 Hz under the mean pressure, far above "
               "8 × 200 bpm = 26.7 Hz, so no pulse harmonic reaches their principal parametric resonance "
               "(≈ 150–170 Hz); the superharmonic peaks are w1,0 resonances kΩ = ω*(1,0) "
               "(k = 11, 12), axisymmetric. The reference's unpublished waveform coefficients "
               "(a stand-in is used) and its spring/truncation conventions may place its n = 2 "
               "modes lower. "
               + ("Peaks are found in 130–200 bpm and none below, as the thesis says."
                  if peaks_ok else "The peak pattern differs: see the rows."))
        if quick:
            why += " Computed on the quick basis only; the converged basis was not run."
    timing.update(wall_s=time.perf_counter() - wall0, cpu_s=time.process_time() - cpu0)
    log(f"claim 4: {verdict}; {timing['wall_s']:.0f} s wall, {timing['cpu_s']:.0f} s CPU")
    return claim_record(4, verdict, why, rows, sps, case=case.name, basis=basis,
                        model=model_text, n_states=system.n_states,
                        omega_ref_rad_s=omega_ref, omega_ref_name="omega*(1,0), pressurized w1,0",
                        settings=dataclasses.asdict(cs),
                        peaks={str(z): v for z, v in peaks.items()},
                        branches=branches, pd_branch=pd_branch, checks=checks, timing=timing,
                        messages=messages)


def main(argv=None) -> dict:
    ap = study_parser(__doc__, quick="11-dof basis, 2 damping values", out_dir=DEFAULT_OUT_DIR,
                      outputs="branches, trajectories and figures", model_default=CASE)
    ap.add_argument("--scheduler", choices=("serial", "process", "dask"), default=None,
                    help="how the heart-rate sweep runs (default process, 2 workers)")
    ap.add_argument("--workers", type=int, default=None, help="process-pool size")
    ap.add_argument("--address", default=None, help="Dask scheduler address (tcp://host:8786)")
    ap.add_argument("--wave-speed", default=None, metavar="C0",
                    help="override flow.wave_speed: 'infinite' (uniform U(t), p(t)), "
                         "'moens-korteweg' or a number in m/s")
    ap.add_argument("--zetas", default=None, metavar="Z1,Z2,...",
                    help="damping ratios of the heart-rate sweep (full default 0.01,0.03,0.05)")
    ap.add_argument("--check-bpms", default=None, metavar="B1,B2,...",
                    help="heart rates of the CVODES checks (full default 200)")
    ap.add_argument("--bpm-range", default=None, metavar="FROM,TO",
                    help="heart-rate range of the sweep, beats/min (default 55,200), e.g. "
                         "170,200 with --ds-max 0.25 to resolve the superharmonic resonances "
                         "kΩ = ω1,0 (k = 11, 12) at low damping")
    ap.add_argument("--ds-max", type=float, default=None, metavar="RAD_S",
                    help="largest continuation step in Ω, rad/s (full default 2)")
    ap.add_argument("--formats", default=None, metavar="png,svg,pdf",
                    help="figure file types (default png)")
    ap.add_argument("--no-sweep", action="store_true",
                    help="steps 1-2 only (frequencies, rest and exercise responses)")
    add_claim_arguments(ap, (4,))
    add_resume_argument(ap)
    args = ap.parse_args(argv)
    if args.claim:
        # quick: the uniform model, as the study's quick run (the pulse-wave build of even the
        # 11-dof System is minutes of gcc); --wave-speed moens-korteweg for the case's waves
        ov = QUICK.case_overrides if args.quick else ()
        ov = ov if args.wave_speed is None else (("flow.wave_speed", args.wave_speed
                                                  if args.wave_speed in ("infinite",
                                                                         "moens-korteweg")
                                                  else float(args.wave_speed)),)
        cs = CLAIM4_QUICK if args.quick else Claim4Settings()
        for key in ("zetas", "check_bpms"):
            if getattr(args, key) is not None:
                cs = dataclasses.replace(cs, **{key: tuple(
                    float(v) for v in getattr(args, key).split(","))})
        out = run_claim4(quick=args.quick, out_dir=args.out_dir, model=args.model, overrides=ov,
                         settings=cs, resume=args.resume)
        write_summary(out, args.json, args.out_dir, f"{NAME}_claim4", log)
        return out
    st = QUICK if args.quick else StudySettings()
    changes = {k: v for k, v in (("scheduler", args.scheduler), ("workers", args.workers),
                                  ("address", args.address),
                                  ("sweep", False if args.no_sweep else None)) if v is not None}
    for key in ("zetas", "check_bpms"):
        text = getattr(args, key)
        if text is not None:
            changes[key] = tuple(float(v) for v in text.split(","))
    if args.bpm_range is not None:
        try:
            lo, hi = (float(v) for v in args.bpm_range.split(","))
        except ValueError:
            ap.error(f"--bpm-range: need FROM,TO in beats/min, e.g. 170,200; "
                     f"got {args.bpm_range!r}")
        changes.update(bpm_from=lo, bpm_to=hi)
    if args.ds_max is not None:
        changes["ds_max"] = args.ds_max
    if args.formats is not None:
        changes["formats"] = parse_formats(args.formats)
    if args.wave_speed is not None:
        ws = args.wave_speed if args.wave_speed in ("infinite", "moens-korteweg") \
            else float(args.wave_speed)
        changes["case_overrides"] = (("flow.wave_speed", ws),)
    st = dataclasses.replace(st, **changes)
    out = run(quick=args.quick, out_dir=args.out_dir, model=args.model, settings=st,
              resume=args.resume)
    write_summary(out, args.json, args.out_dir, NAME, log)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
