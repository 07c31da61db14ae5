"""Claim 3 (thesis ch. 4), the BP part: the damping threshold ζ_BP of the n = 2
symmetry-breaking pitchforks (BP) of the axisymmetric orbit of the Dacron graft, with and
without pulse-wave propagation, on the 16-dof claim basis of :mod:`studies.dacron_pulsewave`
(:data:`~studies.dacron_pulsewave.CLAIM_BASIS`).

The reference: with c0 = 3.6 m/s BPs appear only for ζ ≤ 0.05; without propagation (c0 = ∞)
two BPs near Ω/ω*(1,0) ≈ 1 and ≈ 2 exist at ζ = 0.1. The claim runner of
:mod:`studies.dacron_pulsewave` follows only the PD curves (ζc = 0.0839 at c0 = ∞, 0.0238 at
3.6 m/s); this module follows the BP curves with the declared Z2 symmetry.

**Symmetry.** The axisymmetric orbit lies in Fix(S) of the involution S that flips the sign of
every non-axisymmetric coordinate (labels not ending in ",0": the n = 2 w, u, v and their
``_dot`` velocities); the equations are equivariant under S
(:func:`casfsi.continuation.curves_symmetric.check_equivariant`, checked at the starting orbit).
A BP of the axisymmetric orbit is a Floquet multiplier +1 of the odd (n = 2) block.

**Method, per c0.** (1) One Ω run (collocation, ntst = 30, ncol = 4) over a narrow window
around a BP known from the claim runs at a damping ζ_start where the BP exists (c0 = ∞:
ζ = 0.07, BP at Ω/ω1,0 = 1.001; 3.6 m/s: ζ = 0.02, BP at 0.979), started from a CVODES orbit
from the exact static state (n = 2 coordinates exactly 0, so the orbit stays in Fix(S)); the
BP is located by the continuation core (the full Jacobian is singular there). (2) The BP curve
in (Ω, ζ), ``switch(br, bp, "damping.zeta", to=zeta_high, symmetry=odd_labels)``, continued up
in ζ until it turns back below ζ_start: ζ_BP = its largest ζ (the tip of the BP tongue, a fold
of the curve in ζ; refined by the vertex of the parabola ζ(Ω) through the three points around
the maximum). (3) Independent check: CVODES monodromy (variational equations,
:func:`casfsi.continuation.floquet.monodromy_by_integration`, tol 1e-12) of the collocation
orbit at the located one-parameter BP and at the computed curve point of largest ζ: the odd
block's multiplier nearest +1 and the n ≠ 0 share of its eigenvector; the same with the orbit
computed by CVODES alone (no collocation) at the curve points on both sides of the tip at ζ
halfway between ζ_start and ζ_BP (:func:`cvodes_orbit_check`). (4) One-parameter bracket:
symmetric Ω runs at ζ_BP ∓ (ζ_BP − ζ_start)/2 around the tip: two n = 2 BPs with a real
multiplier above +1 between them below, none above (:func:`bracket_runs`).

Ω is reported over the model's own mean-flow ω1,0 (= the reference's ω*(1,0)).

Run: ``python -m studies._dacron_bp --quick --json PATH [--out-dir DIR] [--c0 inf|3.6]``
(``--quick``: the claim basis; without it the 51-dof case basis, hours on a 2-core machine).
Ω runs and curves are saved in ``out_dir/bp_runs`` and reused by a rerun.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studies.dacron_pulsewave import (CLAIM_BASIS, INFINITE, ClaimSettings, Models, _claim_frs,
                                      _run_path, asymmetric_labels, c0_key, c0_label, n2_share,
                                      static_and_frequencies, static_start)

DEFAULT_OUT_DIR = Path("out/studies/dacron_bp")


def log(msg: str) -> None:
    print(f"[dacron_bp] {msg}", flush=True)


@dataclass(frozen=True)
class BPCase:
    """One wave speed: ``c0`` (m/s or "infinite"), the damping ratio ``zeta_start`` of the
    Ω run (BP present there) and its Ω/ω1,0 ``window`` (lo, hi)."""
    c0: object
    zeta_start: float
    window: tuple


@dataclass(frozen=True)
class BPSettings:
    """Settings of the BP threshold runs.

    cases : the BPCase per wave speed (windows around the BPs of the claim runs: c0 = ∞,
        ζ = 0.07: BP 1.001; 3.6 m/s, ζ = 0.02: BP 0.979)
    basis : "claim" (16 dof) or "case" (51 dof)
    ntst, ncol, ds_max, max_steps : mesh, largest Ω step (rad/s) and step limit of the Ω runs
    zeta_high : upper end of the ζ continuation of the BP curves
    curve_ds, curve_ds_max, curve_max_steps : arclength steps (Ω-dominated units, rad/s) and
        step limit of the curves
    n2_share : smallest n ≠ 0 share of the critical Floquet vector for an asymmetric BP
    cvodes_tol : tolerance of the CVODES monodromy
    sim_rtol : CVODES tolerance of the starting orbit and of the CVODES-alone orbits
    bracket : offset of the one-parameter cross-check runs, ζ_BP ∓ bracket·(ζ_BP − ζ_start)
        (the curve covers only ζ ≥ ζ_start)
    bracket_points : about this many Ω steps across the BP pair of the run below ζ_BP
    """
    cases: tuple = (BPCase(INFINITE, 0.07, (0.985, 1.02)), BPCase(3.6, 0.02, (0.965, 0.995)))
    basis: str = "claim"
    ntst: int = 30
    ncol: int = 4
    ds_max: float = 2.0
    max_steps: int = 60
    zeta_high: float = 0.3
    curve_ds: float = 0.5
    curve_ds_max: float = 1.0
    curve_max_steps: int = 120
    n2_share: float = 0.5
    cvodes_tol: float = 1e-12
    sim_rtol: float = 1e-8
    bracket: float = 0.5
    bracket_points: int = 20


def odd_state_labels(system) -> list:
    """Labels of the states flipped by the Z2 symmetry: the n ≠ 0 coordinates and velocities."""
    return [lab for lab, odd in zip(system.labels, asymmetric_labels(system)) if odd]


def symmetric_omega_run(system, frs, zeta: float, lo: float, hi: float, w10: float,
                        cache_dir: Path | None):
    """Ω run over [lo, hi]·ω1,0 at ζ (Ω in rad/s = ratio × ``w10``) of the symmetric orbit:
    CVODES from the static state with the odd states 0, the simulated orbit projected onto
    Fix(S) (odd states set to 0: inside a BP tongue the symmetric orbit is unstable to them and
    round-off grows over the transient), then collocation, which stays in Fix(S) by
    equivariance; (Branch, PeriodicProblem, reused). Saved / reused as in the claim."""
    from casfsi.continuation import Branch
    p = system.params({"damping.zeta": zeta})
    path = _run_path(cache_dir, system, frs, zeta, lo, hi)
    if path is not None:
        path = path.with_name("sym_" + path.name)
    if path is not None and path.exists():
        br = Branch.load(path)
        prob = frs.problem(system, p)
        br.problem = prob
        log(f"  reusing {path.name}")
        return br, prob, True
    from casfsi.continuation import ContinuationSettings, continue_branch
    from studies.dacron_pulsewave import simulated_orbit
    odd = asymmetric_labels(system)
    x0 = static_start(system, p)
    x0[odd] = 0.0
    prob = frs.problem(system, p)
    # inside a BP tongue the symmetric orbit is unstable to the odd modes and round-off grows
    # over the transient: project the simulated orbit onto Fix(S); Newton stays in Fix(S)
    X = simulated_orbit(prob, system, p, lo * w10, x0, frs.st.sim_rtol).reshape(-1, odd.size)
    X[:, odd] = 0.0
    sett = ContinuationSettings(ds=min(1.0, frs.st.ds_max), ds_max=frs.st.ds_max, max_steps=frs.st.max_steps,
                                lam_min=lo * w10, lam_max=hi * w10, direction=1,
                                detect={"LP", "BP", "PD", "TR"})
    br = continue_branch(prob, X.ravel(), lo * w10, sett)
    if path is not None:
        br.save(path)
    return br, prob, False


def _tip(om: np.ndarray, ze: np.ndarray) -> tuple:
    """(ζ_max, Ω at it, index): the largest ζ on the curve, refined by the vertex of the
    parabola ζ(Ω) through the largest point and its neighbours (the point itself at an end)."""
    k = int(np.argmax(ze))
    if 0 < k < len(ze) - 1:
        x, y = om[k - 1:k + 2], ze[k - 1:k + 2]
        a, b, c = np.polyfit(x - x[1], y, 2)
        if a < 0:
            xv = -b / (2 * a)
            if abs(xv) <= max(abs(x[0] - x[1]), abs(x[2] - x[1])):
                return float(np.polyval([a, b, c], xv)), float(xv + x[1]), k
    return float(ze[k]), float(om[k]), k


def cvodes_check(system, odd: np.ndarray, x0, params, T: float, tol: float) -> dict:
    """CVODES monodromy at one orbit (state x0 at t = 0, period T): the odd block's multiplier
    nearest +1, the periodicity defect, the largest coupling between the blocks and the n ≠ 0
    share of the eigenvector of the full monodromy for the multiplier nearest +1."""
    from casfsi.continuation.floquet import monodromy_by_integration
    c0 = time.process_time()
    Phi, xT = monodromy_by_integration(system, np.asarray(x0, float), np.asarray(params, float),
                                       T, 0.0, tol)
    mu_odd = np.linalg.eigvals(Phi[np.ix_(odd, odd)])
    mu_even = np.linalg.eigvals(Phi[np.ix_(~odd, ~odd)])
    mu, V = np.linalg.eig(Phi)
    k = int(np.argmin(np.abs(mu - 1.0)))
    v = V[:, k]
    j = int(np.argmin(np.abs(mu_odd - 1.0)))
    scale = max(1.0, float(np.max(np.abs(x0))))
    return {"odd_multiplier_nearest_1": [float(mu_odd[j].real), float(mu_odd[j].imag)],
            "odd_distance_to_1": float(abs(mu_odd[j] - 1.0)),
            "even_distance_to_1": float(np.min(np.abs(mu_even - 1.0))),
            "full_multiplier_nearest_1": [float(mu[k].real), float(mu[k].imag)],
            "eigenvector_n2_share": float(np.linalg.norm(v[odd]) / np.linalg.norm(v)),
            "largest_odd_modulus": float(np.max(np.abs(mu_odd))),
            "block_coupling": float(max(np.max(np.abs(Phi[np.ix_(odd, ~odd)])),
                                        np.max(np.abs(Phi[np.ix_(~odd, odd)])))),
            "periodicity_defect": float(np.max(np.abs(xT - x0)) / scale),
            "tol": tol, "cpu_s": time.process_time() - c0}


def cvodes_orbit_check(system, odd: np.ndarray, zeta: float, Omega: float, tol: float,
                       sim_rtol: float, chunk: int = 5) -> dict:
    """:func:`cvodes_check` of the symmetric orbit at (Ω rad/s, ζ) computed by CVODES alone (no
    collocation): the transient of :func:`studies.dacron_pulsewave.simulated_orbit` (18/(ζ·200
    s⁻¹) s) from the static state with the odd states 0 (set back to 0 every ``chunk``
    periods: round-off in them grows where the orbit is unstable to n = 2; the orbit is stable
    inside Fix(S) here), then the monodromy over one period."""
    from casfsi.dynamics import IntegratorSettings, simulate
    from studies.dacron_pulsewave import static_start
    p = system.params({"damping.zeta": zeta, "flow.Omega": Omega})
    x0 = static_start(system, p)
    x0[odd] = 0.0
    T = 2 * math.pi / Omega
    periods = max(20, int(math.ceil(18.0 / (zeta * 200.0) / T)))
    ist = IntegratorSettings(rtol=sim_rtol, atol=1e-12)
    x, grown = x0, 0.0
    for done in range(0, periods, chunk):
        # the compiled right-hand side leaves ~1e-17 in the odd rates at odd states 0; inside
        # an n = 2 PD tongue (|μ| ≈ 3.5 per period) that grows to O(1) over the transient:
        # set the odd states back to 0 after every ``chunk`` periods (their largest value then
        # is recorded)
        tr = simulate(system, x, p, periods=1, samples_per_period=1,
                      transient=min(chunk, periods - done) - 1, t0=done * T, settings=ist)
        if not tr.ok:
            raise RuntimeError(f"cvodes_orbit_check: CVODES stopped ({tr.message})")
        x = np.array(tr.x[-1], float)
        grown = max(grown, float(np.max(np.abs(x[odd]))))
        x[odd] = 0.0
    chk = cvodes_check(system, odd, x, p, T, tol)
    chk.update(Omega=float(Omega), zeta=float(zeta), transient_periods=periods,
               orbit="CVODES alone", odd_grown_per_chunk=grown, chunk_periods=chunk)
    return chk


def _crossings(om: np.ndarray, ze: np.ndarray, k: int, z: float) -> tuple:
    """Ω of the curve at ζ = z on each side of the tip index k (linear interpolation; None
    where that side of the curve does not reach down to z)."""
    def side(idx):
        for a, b in zip(idx[:-1], idx[1:]):
            if (ze[a] - z) * (ze[b] - z) <= 0 and ze[a] != ze[b]:
                return float(om[a] + (z - ze[a]) * (om[b] - om[a]) / (ze[b] - ze[a]))
        return None
    return side(list(range(k, -1, -1))), side(list(range(k, len(ze))))


def _real_above_one(mu, tol: float = 1e-7) -> bool:
    """Whether a multiplier set has a real member above +1 (the instability a BP starts; a
    PD's multiplier is below −1)."""
    mu = np.asarray(mu, complex)
    return bool(np.any((np.abs(mu.imag) < 1e-8) & (mu.real > 1 + tol)))


def bracket_runs(system, frs_for, cur: dict, w10: float, bs: BPSettings, odd: np.ndarray,
                 cache_dir) -> dict:
    """One-parameter cross-check of ζ_BP: symmetric Ω runs at ζ_BP ∓ bracket·(ζ_BP − ζ_start)
    over a window around the two Ω where the BP curve crosses the lower ζ
    (margin: the pair's separation, at least 0.01 ω1,0), with about ``bracket_points`` steps
    across the pair: located n = 2 BPs, and points with a real multiplier above +1 (the
    symmetric orbit unstable to the pitchfork's direction; n = 2 PDs, multiplier below −1,
    are not counted) below; none of either above."""
    om = np.asarray(cur["params"]["Omega_over_omega10"]) * w10
    ze = np.asarray(cur["params"]["damping.zeta"])
    k = cur["max_point"]["index"]
    dz = bs.bracket * (cur["zeta_bp"] - ze[0])     # the curve starts at ζ_start = ze[0]
    zb, za = cur["zeta_bp"] - dz, cur["zeta_bp"] + dz
    left, right = _crossings(om, ze, k, zb)
    out = {"zeta_below": zb, "zeta_above": za, "curve_Omega_over_omega10_at_below":
           [None if left is None else left / w10, None if right is None else right / w10]}
    if left is None or right is None:
        out["status"] = "the curve does not reach the lower ζ on both sides of its tip"
        return out
    a, b = sorted((left, right))
    sep = b - a
    margin = max(sep, 0.01 * w10)
    lo, hi = (a - margin) / w10, (b + margin) / w10
    frs = frs_for(max(0.05, sep / bs.bracket_points))
    out["window"] = [lo, hi]
    for name, z in (("below", zb), ("above", za)):
        br, prob, reused = symmetric_omega_run(system, frs, z, lo, hi, w10, cache_dir)
        bps = []
        for sp in br.special:
            if sp.kind.value == "BP":
                share, mu = n2_share(prob, sp)
                bps.append({"Omega_over_omega10": float(sp.point.lam / w10), "n2_share": share,
                            "status": sp.status})
        unst = [float(pt.lam / w10) for pt in br.points     # a real multiplier above +1
                if pt.stability is not None and _real_above_one(pt.stability.values)]
        out[name] = {"zeta": z, "status": br.status, "n_points": len(br.points),
                     "bps": bps, "n2_bps": [d for d in bps if d["n2_share"] >= bs.n2_share],
                     "mu_above_1_Omega_over_omega10": unst,
                     "special_points": [{"kind": sp.kind.value,
                                         "Omega_over_omega10": float(sp.point.lam / w10)}
                                        for sp in br.special],
                     "cpu_s": br.timing.get("cpu_s"), "wall_s": br.timing.get("wall_s")}
        log(f"  bracket ζ = {z:.5f} ({name}), Ω/ω1,0 {lo:.4f}-{hi:.4f}: {br.status}, "
            f"{len(br.points)} pts, BPs " + (", ".join(f"{d['Omega_over_omega10']:.4f} (n2 "
                                                     f"{d['n2_share']:.2f})" for d in bps)
                                           or "none") + f", {len(unst)} points with a real μ > 1")
    out["confirmed"] = bool(len(out["below"]["n2_bps"]) >= 2 and out["below"]
                            ["mu_above_1_Omega_over_omega10"] and not out["above"]["n2_bps"]
                            and not out["above"]["mu_above_1_Omega_over_omega10"])
    return out


def bp_threshold(models: Models, case: BPCase, bs: BPSettings, cache_dir: Path | None) -> dict:
    """Steps (1)-(3) of the module for one wave speed: the record (numbers, times)."""
    from casfsi.continuation import ContinuationSettings, switch
    from casfsi.continuation.curves_symmetric import check_equivariant
    from casfsi.atomic import write_json
    cpu0, wall0 = time.process_time(), time.perf_counter()
    basis = CLAIM_BASIS if bs.basis == "claim" else None
    s = models.system(case.c0, basis)
    w10 = static_and_frequencies(s)["omega_10"]
    cs = dataclasses.replace(ClaimSettings(), ntst=bs.ntst, ncol=bs.ncol, max_steps=bs.max_steps,
                             sim_rtol=bs.sim_rtol)
    frs = _claim_frs(cs, bs.ds_max, cache_dir)
    lo, hi = case.window
    out = {"c0": c0_label(case.c0), "zeta_start": case.zeta_start, "window": [lo, hi],
           "omega_10": w10, "n_states": s.n_states, "basis": bs.basis}
    # ---- (1) Ω run of the symmetric orbit, its BP
    br, prob, reused = symmetric_omega_run(s, frs, case.zeta_start, lo, hi, w10, cache_dir)
    odd_labels = odd_state_labels(s)
    odd = asymmetric_labels(s)
    X0 = prob.states(br.points[0].u)
    out["start_orbit_odd_max"] = float(np.max(np.abs(X0[:, odd])))
    p_start = s.params({"damping.zeta": case.zeta_start, "flow.Omega": br.points[0].lam})
    check_equivariant(s, odd, X0[0], p_start, t=[0.0, 0.3 * 2 * math.pi / br.points[0].lam])
    out["equivariant"] = True
    bps = []
    for sp in br.special:
        if sp.kind.value != "BP":
            continue
        share, mu = n2_share(prob, sp)
        bps.append({"Omega_over_omega10": float(sp.point.lam / w10), "Omega": float(sp.point.lam),
                    "status": sp.status, "n2_share": share, "mu": [mu.real, mu.imag], "_sp": sp})
    out["omega_run"] = {"status": br.status, "n_points": len(br.points), "reused": reused,
                        "special_points": [{"kind": sp.kind.value,
                                            "Omega_over_omega10": float(sp.point.lam / w10)}
                                           for sp in br.special],
                        "cpu_s": br.timing.get("cpu_s"), "wall_s": br.timing.get("wall_s")}
    out["bps"] = [{k: v for k, v in d.items() if k != "_sp"} for d in bps]
    log(f"  c0 = {c0_label(case.c0)}, ζ = {case.zeta_start:g}: {br.status}, {len(br.points)} pts;"
        f" special: " + ", ".join(f"{d['kind']} {d['Omega_over_omega10']:.4f}"
                                  for d in out["omega_run"]["special_points"]))
    asym = [d for d in bps if d["n2_share"] >= bs.n2_share and d["status"] == "located"]
    if not asym:
        out.update(status="no_bp", message="no located n = 2 BP in the window: widen "
                   "BPCase.window or lower BPCase.zeta_start")
        return _timed(out, cpu0, wall0)
    bp = asym[0]
    out["bp"] = {k: v for k, v in bp.items() if k != "_sp"}
    sp = bp["_sp"]
    pp = s.params({"damping.zeta": case.zeta_start, "flow.Omega": sp.point.lam})
    # the core locates the BP with the full Jacobian singular: the located orbit is off Fix(S)
    # by a small odd part (recorded); the check runs on its projection onto Fix(S)
    Xb = prob.states(sp.point.u)
    out["bp"]["located_odd_max"] = float(np.max(np.abs(Xb[:, odd])))
    out["bp"]["located_even_max"] = float(np.max(np.abs(Xb[:, ~odd])))
    x0 = np.array(Xb[0], float)
    x0[odd] = 0.0
    chk = cvodes_check(s, odd, x0, pp, 2 * math.pi / sp.point.lam, bs.cvodes_tol)
    out["bp"]["cvodes_check"] = chk
    log(f"  CVODES at the located BP Ω/ω1,0 = {bp['Omega_over_omega10']:.5f}: odd |μ − 1| = "
        f"{chk['odd_distance_to_1']:.2e} (collocation {abs(complex(*bp['mu']) - 1):.2e}; n2 "
        f"share {chk['eigenvector_n2_share']:.3f}; {chk['cpu_s']:.0f} s CPU)")
    # ---- (2) BP curve in (Ω, ζ) under the declared symmetry
    cache = None
    if cache_dir is not None:
        cache = Path(cache_dir) / (f"bpcurve_{c0_key(case.c0)}_{str(s.hash)[:12]}_z"
                                   f"{case.zeta_start:g}_O{bp['Omega']:.6f}_ds{bs.curve_ds_max:g}"
                                   .replace(".", "p") + ".json")
    if cache is not None and cache.exists():
        log(f"  reusing {cache.name}")
        cur = json.loads(cache.read_text())
    else:
        c1, w1 = time.process_time(), time.perf_counter()
        sett = ContinuationSettings(ds=bs.curve_ds, ds_max=bs.curve_ds_max,
                                    max_steps=bs.curve_max_steps, detect=frozenset())
        curve = switch(br, bp["_sp"], "damping.zeta", to=bs.zeta_high, settings=sett,
                       problem=prob, symmetry=odd_labels)
        cp = curve._problem
        om = np.array([pt.params["flow.Omega"] for pt in curve.points])
        ze = np.array([pt.params["damping.zeta"] for pt in curve.points])
        zc, omc, k = _tip(om, ze)
        pk = curve.points[k]
        orbit = cp.orbit_u(pk)
        Xk = cp.orbit.states(orbit)
        mu_odd = cp.odd_multipliers(pk.u, pk.lam)
        cur = {"status": curve.status, "message": curve.message, "n_points": len(curve.points),
               "zeta_bp": zc, "Omega_tip": omc, "Omega_tip_over_omega10": omc / w10,
               "turned": bool(k < len(ze) - 1 and ze[-1] < ze[k]),
               "max_point": {"index": k, "Omega": float(om[k]), "zeta": float(ze[k]),
                             "x0": Xk[0].tolist(), "odd_max": float(np.max(np.abs(Xk[:, odd]))),
                             "collocation_odd_distance_to_1":
                                 float(np.min(np.abs(mu_odd - 1.0)))},
               "params": {"Omega_over_omega10": (om / w10).tolist(), "damping.zeta": ze.tolist()},
               "codim2": [{"kind": sp.kind.value, "params": dict(sp.point.params)}
                          for sp in curve.special],
               "symmetry": odd_labels,
               "cpu_s": time.process_time() - c1, "wall_s": time.perf_counter() - w1}
        if cache is not None:
            write_json(cache, cur)
    out["curve"] = cur
    log(f"  BP curve from Ω/ω1,0 = {bp['Omega_over_omega10']:.4f}: {cur['status']} "
        f"({cur['n_points']} pts, {cur['cpu_s']:.0f} s CPU); ζ_BP = {cur['zeta_bp']:.5f} at "
        f"Ω/ω1,0 = {cur['Omega_tip_over_omega10']:.4f}"
        f"{'' if cur['turned'] else ' (did not turn: a lower bound)'}")
    # ---- (3) CVODES monodromy at the curve point of largest ζ
    mp = cur["max_point"]
    pp = s.params({"damping.zeta": mp["zeta"], "flow.Omega": mp["Omega"]})
    chk = cvodes_check(s, odd, np.array(mp["x0"]), pp, 2 * math.pi / mp["Omega"], bs.cvodes_tol)
    chk.update(Omega_over_omega10=mp["Omega"] / w10, zeta=mp["zeta"])
    out["cvodes_check"] = chk
    log(f"  CVODES at Ω/ω1,0 = {chk['Omega_over_omega10']:.5f}, ζ = {mp['zeta']:.5f}: odd μ "
        f"nearest 1 = {chk['odd_multiplier_nearest_1'][0]:.8f}{chk['odd_multiplier_nearest_1'][1]:+.1e}i"
        f" (|μ − 1| = {chk['odd_distance_to_1']:.2e}; n2 share of its vector "
        f"{chk['eigenvector_n2_share']:.3f}; {chk['cpu_s']:.0f} s CPU)")
    # ---- (4) CVODES alone (orbit and monodromy) at curve points on both sides of the tip,
    # at ζ halfway between ζ_start and ζ_BP, then the one-parameter bracket of ζ_BP
    om = np.asarray(cur["params"]["Omega_over_omega10"]) * w10
    ze = np.asarray(cur["params"]["damping.zeta"])
    zmid = 0.5 * (case.zeta_start + cur["zeta_bp"])
    checks = []
    for side, Om in zip(("left", "right"), _crossings(om, ze, mp["index"], zmid)):
        if Om is None:
            continue
        # the curve point nearest (Om, zmid) on that side: a point of the curve itself
        idx = range(0, mp["index"] + 1) if side == "left" else range(mp["index"], len(ze))
        j = min(idx, key=lambda i: abs(om[i] - Om) / w10 + abs(ze[i] - zmid))
        c = cvodes_orbit_check(s, odd, float(ze[j]), float(om[j]), bs.cvodes_tol, bs.sim_rtol)
        c.update(curve_index=int(j), Omega_over_omega10=float(om[j] / w10), side=side)
        checks.append(c)
        log(f"  CVODES alone at curve point {j} (Ω/ω1,0 = {om[j] / w10:.5f}, ζ = {ze[j]:.5f}):"
            f" odd |μ − 1| = {c['odd_distance_to_1']:.2e}, n2 share {c['eigenvector_n2_share']:.3f},"
            f" defect {c['periodicity_defect']:.1e} ({c['cpu_s']:.0f} s CPU)")
    out["cvodes_alone_checks"] = checks
    if bs.bracket:
        try:
            out["bracket"] = bracket_runs(
                s, lambda d: _claim_frs(dataclasses.replace(cs, max_steps=4 * bs.bracket_points
                                                            + 20), d, cache_dir),
                cur, w10, bs, odd, cache_dir)
        except Exception as err:      # a failed cross-check is a status, not a lost record
            log(f"  bracket failed: {err}")
            out["bracket"] = {"status": "failed", "message": str(err)}
    out["status"] = "ok" if cur["turned"] else "not_turned"
    return _timed(out, cpu0, wall0)


def _timed(out: dict, cpu0: float, wall0: float) -> dict:
    out["cpu_s"] = time.process_time() - cpu0
    out["wall_s"] = time.perf_counter() - wall0
    out["load_avg"] = list(os.getloadavg())
    return out


def run(quick: bool = True, out_dir=DEFAULT_OUT_DIR, settings: BPSettings | None = None,
        wave_speeds=None, models: Models | None = None) -> dict:
    """ζ_BP and the Ω of the tongue tip for each c0 of ``settings.cases`` (or those named in
    ``wave_speeds``), against the reference. ``models``: share the Systems of a caller."""
    bs = settings or BPSettings(basis="claim" if quick else "case")
    out_dir = Path(out_dir)
    cache = out_dir / "bp_runs"
    cache.mkdir(parents=True, exist_ok=True)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    models = models or Models(False)
    res = {}
    for case in bs.cases:
        if wave_speeds is not None and c0_label(case.c0) not in wave_speeds:
            continue
        try:
            res[c0_label(case.c0)] = bp_threshold(models, case, bs, cache)
        except Exception as err:        # a failed wave speed is a status, not a crash
            log(f"  c0 = {c0_label(case.c0)} failed: {err}")
            res[c0_label(case.c0)] = {"status": "failed", "message": str(err)}
    return {"study": "dacron_bp", "claim": 3, "quick": bool(quick), "basis": bs.basis,
            "reference": {"zeta_bp_3p6_at_most": 0.05,
                          "bp_ratios_no_wave_at_zeta_0p1": [1.0, 2.0]},
            "results": res, "settings": dataclasses.asdict(bs),
            "timing": {"cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - wall0,
                       "build_s": models.build_s, "load_avg": list(os.getloadavg())}}


def claim_rows(rec: dict) -> tuple:
    """(rows, special points) of the BP thresholds for the claim-3 record of
    :func:`studies.dacron_pulsewave.run_claim3` (:func:`studies.claims.claim_row`), and a
    sentence for its explanation."""
    from studies.claims import claim_row, special_point
    rows, sps, words = [], [], []
    ref = {"3.6 m/s": ("BPs only for ζ ≤ 0.05", 0.05), "infinite":
           ("> 0.1 (BPs at ζ = 0.1 near Ω/ω*(1,0) ≈ 1 and ≈ 2)", None)}
    for label, r in rec["results"].items():
        reference = ref.get(label, ("-", None))[0]
        q = f"c0 = {'∞' if label == 'infinite' else label}: ζ_BP, largest ζ with an n = 2 BP "             "(tip of the BP tongue near ω1,0)"
        if r.get("status") not in ("ok", "not_turned"):
            rows.append(claim_row(q, reference, None, note=f"BP curve: {r.get('status')}: "
                                  f"{r.get('message', '')}"))
            words.append(f"c0 = {label}: BP curve {r.get('status')}")
            continue
        cur, chk = r["curve"], r["cvodes_check"]
        alone = r.get("cvodes_alone_checks", [])
        br = r.get("bracket", {})
        note = (f"Z2-symmetric BP curve in (Ω, ζ) from the BP at Ω/ω1,0 = "
                f"{r['bp']['Omega_over_omega10']:.4f}, ζ = {r['zeta_start']:g} "
                f"({cur['n_points']} points, {cur['status']}"
                f"{'' if cur['turned'] else ', did not turn: a lower bound'}); tip at Ω/ω1,0 = "
                f"{cur['Omega_tip_over_omega10']:.4f}; CVODES monodromy there: odd multiplier "
                f"{chk['odd_multiplier_nearest_1'][0]:.7f} (|μ − 1| = "
                f"{chk['odd_distance_to_1']:.1e}), n ≠ 0 share of its vector "
                f"{chk['eigenvector_n2_share']:.3f}")
        if alone:
            note += ("; CVODES-alone orbits at " + ", ".join(
                f"(Ω/ω1,0 {c['Omega_over_omega10']:.4f}, ζ {c['zeta']:.4f}): |μ − 1| "
                f"{c['odd_distance_to_1']:.1e}" for c in alone))
        if "below" in br:
            note += (f"; one-parameter runs: ζ = {br['zeta_below']:.4f}: n = 2 BPs "
                     + (", ".join(f"{d['Omega_over_omega10']:.4f}" for d in br["below"]["n2_bps"])
                        or "none")
                     + f", ζ = {br['zeta_above']:.4f}: "
                     + (", ".join(f"{d['Omega_over_omega10']:.4f}" for d in br["above"]["n2_bps"])
                        or "none"))
        rows.append(claim_row(q, reference, cur["zeta_bp"], note=note))
        c0 = 3.6 if label == "3.6 m/s" else math.inf
        w10 = r["omega_10"]
        sps.append(special_point("BP", {"flow.Omega": cur["Omega_tip_over_omega10"] * w10,
                                        "damping.zeta": cur["zeta_bp"],
                                        "flow.wave_speed": c0}, w10))
        words.append(f"c0 = {'∞' if label == 'infinite' else label}: n = 2 BPs below "
                     f"ζ_BP = {cur['zeta_bp']:.4f} (tip Ω/ω1,0 = "
                     f"{cur['Omega_tip_over_omega10']:.4f})")
    text = ("BP thresholds (Z2-symmetric BP curves, studies._dacron_bp): " + "; ".join(words)
            + ".") if words else ""
    return rows, sps, text


def main(argv=None) -> dict:
    from studies._common import write_summary
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the 16-dof claim basis")
    ap.add_argument("--json", default=None, help="summary JSON path")
    ap.add_argument("--out-dir", default=str(DEFAULT_OUT_DIR), help="runs cache and summary")
    ap.add_argument("--c0", action="append", choices=("inf", "3.6"), default=None,
                    help="run only this wave speed (repeatable; default both)")
    ap.add_argument("--zeta", type=float, default=None, help="ζ_start of every case")
    ap.add_argument("--window", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="Ω/ω1,0 window of every case's Ω run")
    ap.add_argument("--ds-max", type=float, default=None, help="largest Ω step (rad/s)")
    args = ap.parse_args(argv)
    names = None if not args.c0 else [c0_label(INFINITE if c == "inf" else 3.6)
                                      for c in args.c0]
    bs = BPSettings(basis="claim" if args.quick else "case")
    cases = tuple(dataclasses.replace(c, **({"zeta_start": args.zeta} if args.zeta else {}),
                                      **({"window": tuple(args.window)} if args.window else {}))
                  for c in bs.cases)
    bs = dataclasses.replace(bs, cases=cases,
                             **({"ds_max": args.ds_max} if args.ds_max else {}))
    rec = run(quick=args.quick, out_dir=args.out_dir, settings=bs, wave_speeds=names)
    write_summary(rec, args.json, args.out_dir, "dacron_bp", log)
    return rec


if __name__ == "__main__":
    main(sys.argv[1:])
