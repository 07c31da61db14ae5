"""Claims 1 and 2 of the thesis's bifurcation findings (isotropic shell, ch. 3.3.2 and 3.3.3):
the frequency response of the axisymmetric orbit under the **full physiological waveform**
(all eight harmonics of p(t), and of U(t) for claim 2) at the case damping ζ = 0.12.

``python -m studies.shell_pulsatile --claim 1|2 [--quick] --json PATH`` writes the record of
:mod:`studies.claims` built by :func:`run_claim`.

1. ``shell-isotropic-quiescent`` (quiescent blood, pulsatile transmural pressure): Ω from
   0.1 to 2.5 ω*(1,2); the reference reports a PD near Ω/ω*(1,2) ≈ 1.8 activating the n = 2
   modes (w1,2, w3,2, both families), BP branches with only companion modes, TR points and a
   3:1 interaction of w1,0 and w3,0 (w3,0 peak near 1.8, w1,0 peak near 0.6 = ω*(1,0)).
2. ``shell-isotropic`` (flowing blood, pulsatile flow and pressure): BP near 0.3 (n = 2, LP on
   the bifurcated branch), PD near 0.2, ≈ 1.78 and ≈ 2.28.

**Families.** On the axisymmetric orbit the n = 2 coordinates vanish and the variational
equations split into the n = 0 block and one block per family; the cos 2θ and sin 2θ blocks are
the same (θ-rotation), so every n = 2 multiplier is double in the both-family model and a sign
test cannot see it cross. The runs therefore use the **driven family** (u, w ∝ cos 2θ,
v ∝ sin 2θ): the axisymmetric orbit, its multipliers and the places where it loses stability
are those of the both-family model (each n = 2 multiplier counted once), the crossings are
simple. Claim 1's reference basis (48 dof) then has 30 dof; claim 2's (51 dof) is driven only.
A bifurcated branch with "only companion modes" is, by the same rotation, the driven-family
branch rotated by π/4 (n = 2): the standing-wave circle of a pitchfork of revolution.

**Normalization.** ``ratio`` = Ω/ω*(1,2) with ω*(1,2) = the pressurized (1,2) frequency of the
*reference basis* (:data:`OMEGA12_REFERENCE_HZ`, casfsi's 48/51-dof value, = the published
69.90 Hz; the unpressurized one is ≈ 5 times lower and basis-dependent, see the convergence
page). Quick runs also give the ratio to their own basis's ω*(1,2) (``ratio_basis``).

**n = 2 activation.** At every special point the monodromy matrix is recomputed by CVODES
(:func:`studies.shell_pulsatile.cvodes_multipliers` method); the eigenvector of the critical
multiplier (nearest −1 at PD, +1 at BP/LP, the unit-circle pair at TR) gives the share of its
displacement part in the n = 2 coordinates (1: an n = 2 instability, 0: axisymmetric).
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import casfsi
from casfsi.atomic import atomic_write
from studies._common import StudyStages, leading, make_logger
from studies.claims import claim_record, special_point
from studies.claims import claim_row as _claim_row

log = make_logger("shell_pulsatile:claim")

CASES = {1: "shell-isotropic-quiescent", 2: "shell-isotropic"}
#: ω*(1,2) of the reference bases (Hz): casfsi's pressurized w1,2,c frequency of the 48-dof
#: (quiescent, static state under p̄) and 51-dof (mean flow) models; thesis 69.90 Hz
OMEGA12_REFERENCE_HZ = {1: 69.899, 2: 69.897}
#: the thesis's numbers (ratios Ω/ω*(1,2))
REFERENCE = {1: {"PD": 1.8, "w1,0 peak": 0.63, "w3,0 peak": 1.8},
             2: {"BP": (0.3,), "PD": (0.2, 1.78, 2.28)}}


def _groups(w0, u0, n2, n4=(), n4v=(), n2uv=None):
    """Driven-family basis overrides: n = 0 w (m in w0) and u (u0); n = 2 w (m in n2) and
    u, v (m in n2uv, default n2); n = 4 u, v (m in n4)."""
    uv = list(n2 if n2uv is None else n2uv)
    b = {"basis.w": [{"m": list(w0), "n": [0]}, {"m": list(n2), "n": [2], "family": "c"}],
         "basis.u": [{"m": list(u0), "n": [0]}, {"m": uv, "n": [2], "family": "c"}],
         "basis.v": [{"m": uv, "n": [2], "family": "c"}]}
    if n4:
        b["basis.u"].append({"m": list(n4), "n": [4], "family": "c"})
        b["basis.v"].append({"m": list(n4v or n4), "n": [4], "family": "c"})
    return b


#: the quick bases (driven family). Claim 1: n = 0 u, w with m = 1, 3, 5 and n = 2 u, v, w with
#: m = 1, 3, 5 (15 dof): ω*(1,0), ω*(1,2), ω*(3,2), ω*(3,0) = 44.48, 70.74, 106.8, 130.6 Hz
#: against 44.02, 69.90, 101.39, 124.11 of the 48-dof basis (the study's 9-dof quick basis has
#: ω*(1,2) = 101.2 Hz and no w3,2: it misses the physics). Claim 2: the same plus the even
#: axisymmetric m = 2 (w2,0, driven by the flow; 17 dof): w2,0 at 103.1 Hz against 87.51, and
#: no even-m n = 2 mode (w2,2,c, 79.45 Hz on the 51-dof basis, needs m = 1–4 in n = 2 and
#: m = 1–5 in n = 0, 22+ dof: the reference-basis run has it).
QUICK_BASES = {1: _groups([1, 3, 5], [1, 3, 5], [1, 3, 5]),
               2: _groups([1, 2, 3, 5], [1, 2, 3, 5], [1, 3, 5])}
#: the reference bases, driven family: claim 1 = the 48-dof case basis without the companion
#: family (30 dof); claim 2 = the 51-dof case basis (already driven only)
FULL_BASES = {1: _groups([1, 3, 5, 7, 9, 11], [1, 3, 5, 7, 9, 11], [1, 3, 5, 7], [1, 3, 5]),
              2: None}


@dataclass(frozen=True)
class ClaimSettings:
    """Settings of a claim-1/2 frequency response.

    ratio_from, ratio_to : Ω range in units of ω*(1,2) of the reference basis
    ntst, ncol : collocation mesh (8 harmonics: ≥ 16 nodes per wavelength of the 8th)
    ds_max : largest arclength step (λ weighted by 1/ω*(1,2)²: a step in Ω/ω*(1,2) ≤ ds_max)
    max_steps : step limit of the axisymmetric (period-1) branch
    branch_steps : step limit of each switched branch (0: no switching)
    start_periods : CVODES periods of the starting orbit at ratio_from (0: Newton from the
        constant static state instead, no simulation: the 51-dof CVODES transient costs
        minutes)
    zeta : modal damping ratio (None: the case's, 0.12)
    harmonics : Fourier harmonics of U(t), p(t) kept (8: all, the thesis's input)
    max_checks : special points checked by CVODES monodromy (the first ones in Ω)
    """
    ratio_from: float = 0.1
    ratio_to: float = 2.5
    ntst: int = 40
    ncol: int = 4
    ds_max: float = 0.04
    max_steps: int = 400
    branch_steps: int = 40
    start_periods: int = 12
    zeta: float | None = None
    harmonics: int = 8
    max_checks: int = 6


QUICK = ClaimSettings(ntst=32, ds_max=0.04, max_steps=300, branch_steps=30, max_checks=12)
FULL = ClaimSettings(ntst=32, ds_max=0.05, max_steps=250, branch_steps=20, max_checks=3,
                     start_periods=0)


def _odd(M: int) -> list:
    return list(range(1, M + 1, 2))


#: refined bases of claim 1 (driven family, no n = 4: on the axisymmetric orbit the n = 4
#: in-plane block is decoupled from n = 0 and n = 2 in the variational equations, so it cannot
#: move an n = 2 loss of stability). Keys: (odd m ≤ of n = 0 u and w, of n = 2 w, of n = 2 u and
#: v), dof 24, 40, 49, 62, 60. The dynamics run on CONVERGED_LEVEL (49 dof, what fits in the
#: time); the level before it is its "previous refinement" of issue 15's criterion (lowest five
#: pressurized frequencies move < 0.5 %), the last level the finest one computed. Measured
#: (docs/studies/shell_pulsatile.md): 49 vs 40 dof moves w1,2 by 0.51 %, w3,2 2.2 %, w5,2 2.5 %;
#: 49 vs 60 dof: w1,0, w1,2, w3,0 within 0.26 %, w3,2 1.2 %, w5,2 1.7 %; 60 vs 62 dof: all
#: five within 0.53 % (w5,2), four within 0.5 %.
REFINEMENTS = {1: [(11, 7, 7), (15, 15, 15), (15, 21, 21), (19, 27, 27), (19, 39, 19)]}
CONVERGED_LEVEL = {1: (15, 21, 21)}


def refined_groups(claim: int, level) -> dict:
    """Basis overrides of a refinement level (n0, n2w, n2uv) of :data:`REFINEMENTS`."""
    n0, n2w, n2uv = level
    return _groups(_odd(n0), _odd(n0), _odd(n2w), n2uv=_odd(n2uv))


def build_claim(claim: int, quick: bool, converged: bool = False, level=None):
    """(case, System) of the claim: the quick basis, the reference basis or (``converged``) the
    refined basis :data:`CONVERGED_LEVEL` (or any ``level`` of :data:`REFINEMENTS`), driven
    family."""
    if converged or level is not None:
        if claim not in CONVERGED_LEVEL:
            raise NotImplementedError(f"no refined basis for claim {claim}")
        ov = refined_groups(claim, level or CONVERGED_LEVEL[claim])
    else:
        ov = QUICK_BASES[claim] if quick else FULL_BASES[claim]
    case = casfsi.load_case(CASES[claim], dict(ov) if ov else {})
    return case, casfsi.System.from_case(case, backend="mx")


def _n2_positions(system) -> list:
    """Position indices of the n = 2 coordinates."""
    from casfsi.case import parse_label
    N = system.n_states // 2
    return [i for i, lab in enumerate(system.labels[:N]) if parse_label(lab).n == 2]


def natural_frequencies(system, p) -> dict:
    """{label: ω (rad/s)} of the lowest mode dominated by each label, about the static state
    under the mean loads of ``p`` (the mean flow for a flowing case)."""
    from casfsi.analysis import modes as md
    from studies.shell_pulsatile import static_rest, mean_flow
    stat, _ = static_rest(system, p)
    mm = md.natural_modes(system, stat.q, p, flow=mean_flow(system.case))
    N = system.n_states // 2
    out = {}
    for j in range(mm.vectors.shape[1]):
        lab = md.dominant(mm.vectors[:, j], mm.M, system.labels[:N])[0]
        out.setdefault(lab, float(mm.omega[j]))
    return out


def critical_mode(prob, pt, kind: str, n2_idx) -> dict:
    """CVODES monodromy at the point: its multipliers, the critical one (nearest −1 for PD,
    +1 for BP/LP, the pair nearest the unit circle for TR), its distance to the nearest
    collocation multiplier, and the n = 2 share of its eigenvector's displacement part
    (‖q_n=2‖/‖q‖)."""
    from casfsi.dynamics import IntegratorSettings
    from casfsi.dynamics.lyapunov import monodromy
    c0, t0 = time.process_time(), time.perf_counter()
    x0 = prob.states(pt.u)[0]
    _, Phi = monodromy(prob.system, x0, prob.params(pt.lam), T=prob.period(pt.u, pt.lam),
                       settings=IntegratorSettings(rtol=1e-10, atol=1e-13))
    mu, V = np.linalg.eig(Phi)
    if kind == "PD":
        j = int(np.argmin(np.abs(mu + 1)))
    elif kind in ("BP", "LP"):
        j = int(np.argmin(np.abs(mu - 1)))
    else:
        cpx = np.where(np.abs(mu.imag) > 1e-8)[0]
        pool = cpx if cpx.size else np.arange(mu.size)
        j = int(pool[np.argmin(np.abs(np.abs(mu[pool]) - 1))])
    N = prob.system.n_states // 2
    q = V[:N, j]
    share = float(np.linalg.norm(q[n2_idx]) / max(np.linalg.norm(q), 1e-300))
    mu_c = np.asarray(pt.stability.values) if pt.stability is not None else np.array([])
    dist = float(np.min(np.abs(mu_c - mu[j]))) if mu_c.size else None
    return {"critical_cvodes": [float(mu[j].real), float(mu[j].imag)],
            "distance_to_collocation": dist, "n2_share": share,
            "cvodes_leading": leading(mu, 4),
            "collocation_leading": leading(mu_c, 4) if mu_c.size else [],
            "cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0}


def _half(rec, lab):
    return 0.5 * (rec["max"][lab] - rec["min"][lab]) if lab in rec["max"] else None


def branch_rows(br, h, w12, n2_labels) -> list:
    """Per point: Ω, Ω/ω*(1,2), half-ranges of w1,0 and w3,0 over h, max |q_n=2|/h, stable."""
    rows = []
    for pt in br.points:
        r = pt.record
        rows.append({"Omega": float(pt.lam), "ratio": float(pt.lam / w12),
                     "w10_half_over_h": (_half(r, "w1,0") or 0.0) / h,
                     "w30_half_over_h": (_half(r, "w3,0") or 0.0) / h,
                     "n2_over_h": max((r["amplitude"][lab] for lab in n2_labels),
                                      default=0.0) / h,
                     "max_abs_multiplier": (float(np.max(np.abs(pt.stability.values)))
                                            if pt.stability is not None else None),
                     "stable": bool(pt.stability.stable) if pt.stability is not None else None})
    return rows


def _peaks(rows, key) -> list:
    """Interior local maxima of rows[key] (ordered along the branch): [(ratio, value)]."""
    out = []
    for a, b, c in zip(rows, rows[1:], rows[2:]):
        if b[key] > a[key] and b[key] >= c[key]:
            out.append((b["ratio"], b[key]))
    return out


def _load_or(path: Path, system, compute):
    """A finished branch saved at ``path`` (Branch.load with the System), else ``compute()``
    saved there."""
    from casfsi.continuation.branch import Branch
    if path.exists():
        br = Branch.load(path, system)
        if br.status != "checkpoint":
            log(f"  reused {path} ({len(br)} points, {br.status})")
            return br
    br = compute()
    br.save(path)
    return br


def frequency_response(claim: int, quick: bool, st: ClaimSettings, out_dir: Path,
                       resume: bool, converged: bool = False) -> dict:
    """The claim's axisymmetric frequency response, the switched branches, the CVODES checks;
    plain data (the branches are in ``out_dir``)."""
    from casfsi.continuation import ContinuationSettings, PeriodicProblem
    from casfsi.continuation.checkpoint import Checkpointing, run_checkpointed
    from casfsi.continuation.periodic import orbit_from_rest, orbit_from_simulation, switch
    from studies.shell_pulsatile import excitation_params, static_rest
    c0, t0 = time.process_time(), time.perf_counter()
    load0 = os.getloadavg()[0]
    case, system = build_claim(claim, quick, converged)
    build_cpu = time.process_time() - c0
    kind = "converged" if converged else ("quick" if quick else "reference")
    N = system.n_states // 2
    h = case.structure.h
    p = excitation_params(system, system.defaults, 1.0, st.harmonics)
    if st.zeta is not None:
        p[system.param_index("damping.zeta")] = st.zeta
    zeta = float(p[system.param_index("damping.zeta")])
    omegas = natural_frequencies(system, p)
    w12_ref = 2 * math.pi * OMEGA12_REFERENCE_HZ[claim]
    w12_basis = omegas.get("w1,2,c", float("nan"))
    log(f"claim {claim}: {case.name}, {N} dof ({kind} basis,"
        f" driven family), {st.harmonics} harmonics, ζ = {zeta:g}; built in {build_cpu:.0f} s "
        f"CPU; ω*(1,2) = {w12_basis:.2f} rad/s on this basis, {w12_ref:.2f} on the reference; "
        + ", ".join(f"{k} {v / w12_ref:.3f}" for k, v in sorted(omegas.items(),
                                                               key=lambda kv: kv[1])[:6])
        + " (ω/ω*(1,2))")
    n2_idx = _n2_positions(system)
    n2_labels = [system.labels[i] for i in n2_idx]
    lo, hi = st.ratio_from * w12_ref, st.ratio_to * w12_ref
    p[system.param_index("flow.Omega")] = lo
    prob = PeriodicProblem(system, "flow.Omega", st.ntst, st.ncol, params=p)
    ck_path = out_dir / f"claim{claim}{'_converged' if converged else ''}_period1.npz"
    ck = Checkpointing(str(ck_path), every=20, resume=str(ck_path) if resume else None)
    # arclength in λ/ω*(1,2) (λ weighted by 1/ω*(1,2)²): steps ≤ ds_max in Ω/ω*(1,2)
    sett = ContinuationSettings(ds=0.25 * st.ds_max, ds_max=st.ds_max, ds_min=1e-7,
                                max_steps=st.max_steps, lam_min=0.99 * lo,
                                lam_max=hi, lam_weight=1.0 / w12_ref ** 2,
                                detect={"LP", "BP", "PD", "TR"}, progress=True,
                                progress_every=10, direction=1)
    if resume and ck_path.exists():
        u0 = np.zeros(prob.n)
    else:
        _, x_rest = static_rest(system, p)
        u0 = (orbit_from_simulation(prob, lo, x_rest, periods=st.start_periods)
              if st.start_periods > 0 else orbit_from_rest(prob, x_rest))
    c1 = time.process_time()
    br1 = run_checkpointed(ck, prob, u0, lo, sett)
    p1_cpu = time.process_time() - c1
    rows1 = branch_rows(br1, h, w12_ref, n2_labels)
    log(f"  period-1 branch: {br1.status}, {len(br1)} points, {p1_cpu:.0f} s CPU; special: "
        + (", ".join(f"{s.kind.value} {s.lam / w12_ref:.4f}" for s in br1.special) or "none"))
    branches = [("period1", br1, prob, None)]
    s2 = dataclasses.replace(sett, max_steps=max(st.branch_steps, 1), ds=0.1 * sett.ds_max)
    for k, sp in enumerate(sp for sp in br1.special if sp.kind.value in ("BP", "PD")
                           and st.branch_steps > 0):
        name = f"claim{claim}{'_converged' if converged else ''}_{sp.kind.value.lower()}{k + 1}"
        c1 = time.process_time()
        try:
            br = _load_or(out_dir / f"{name}.npz", system,
                          lambda sp=sp: switch(br1, sp, s2, problem=prob))
        except Exception as err:  # noqa: BLE001 — a failed switch is reported, not fatal
            log(f"  switching at {sp.kind.value} {sp.lam / w12_ref:.4f} failed: {err}")
            branches.append((name, None, None, sp))
            continue
        live = getattr(br, "problem", None) or prob
        branches.append((name, br, live, sp))
        rr = branch_rows(br, h, w12_ref, n2_labels)
        log(f"  {name}: {br.status}, {len(br)} points, max |n=2|/h "
            f"{max(r['n2_over_h'] for r in rr):.3g}, {time.process_time() - c1:.0f} s CPU; "
            "special: " + (", ".join(f"{s.kind.value} {s.lam / w12_ref:.4f}"
                                     for s in br.special) or "none"))
    # CVODES at the special points (the first max_checks in Ω on the period-1 branch, then
    # those of the switched branches)
    specials, checks = [], []
    for name, br, live, _ in branches:
        if br is None:
            continue
        for sp in br.special:
            d = {"branch": name, "kind": sp.kind.value, "Omega": float(sp.lam),
                 "ratio": float(sp.lam / w12_ref), "ratio_basis": float(sp.lam / w12_basis),
                 "status": sp.status,
                 "n2_over_h": max((sp.point.record["amplitude"][lab] for lab in n2_labels),
                                  default=0.0) / h,
                 "period_multiple": int(getattr(live, "k", 1))}
            if len(checks) < st.max_checks and sp.kind.value in ("PD", "BP", "TR", "LP"):
                try:
                    d["cvodes"] = critical_mode(live, sp.point, sp.kind.value,
                                                _n2_positions(live.system))
                    checks.append(d)
                    log(f"  {name} {sp.kind.value} {d['ratio']:.4f}: CVODES critical "
                        f"μ = {d['cvodes']['critical_cvodes'][0]:+.5f}"
                        f"{d['cvodes']['critical_cvodes'][1]:+.5f}i (collocation within "
                        f"{d['cvodes']['distance_to_collocation']:.1e}), n = 2 share "
                        f"{d['cvodes']['n2_share']:.3f} ({d['cvodes']['cpu_s']:.0f} s CPU)")
                except Exception as err:  # noqa: BLE001 — reported
                    d["cvodes"] = {"error": str(err)}
            specials.append(d)
    out = {"claim": claim, "case": case.name, "n_dof": N, "quick": bool(quick),
           "converged": bool(converged),
           "basis": f"{N} dof ({kind} basis, driven family)",
           "zeta": zeta, "harmonics": st.harmonics,
           "ratio_range": [st.ratio_from, st.ratio_to],
           "omega12_reference": w12_ref, "omega12_basis": w12_basis,
           "omegas": omegas, "period1": {"status": br1.status, "points": rows1,
                                          "cpu_s": p1_cpu},
           "switched": [{"name": name, "from": sp.kind.value, "from_ratio": sp.lam / w12_ref,
                         "status": None if br is None else br.status,
                         "points": [] if br is None else branch_rows(br, h, w12_ref,
                                                                     n2_labels),
                         "special": [] if br is None else [(s.kind.value, s.lam / w12_ref)
                                                           for s in br.special]}
                        for name, br, _, sp in branches[1:]],
           "specials": specials,
           "files": {"period1": str(ck_path), **{name: str(out_dir / f"{name}.npz")
                                                 for name, br, _, _ in branches[1:]
                                                 if br is not None}},
           "peaks": {"w1,0": _peaks(rows1, "w10_half_over_h"),
                     "w3,0": _peaks(rows1, "w30_half_over_h")},
           "timing": {"build_cpu_s": build_cpu, "cpu_s": time.process_time() - c0,
                      "wall_s": time.perf_counter() - t0, "load_start": load0,
                      "load_end": os.getloadavg()[0], "steps": sum(
                          len(b.points) for _, b, _, _ in branches if b is not None)}}
    return out


def parametric_estimate(claim: int, quick: bool, zeta: float, converged: bool = False) -> dict:
    """The principal parametric resonance of w1,2 by the pulsating pressure, as a Mathieu
    estimate: ω(1,2)² taken linear in the mean pressure between p = 0 and p̄ (both computed on
    the basis), the first pressure harmonic modulates it by ε₁ = (1 − ω0²/ω*²)·|p₁|/p̄
    (quasi-static); x'' + 2ζωx' + ω²(1 + ε cos Ωt)x is unstable at Ω = 2ω only for ε > 4ζ."""
    from studies.shell_pulsatile import excitation_params
    _, system = build_claim(claim, quick, converged)
    p = excitation_params(system, system.defaults, 1.0, 8)
    ws = natural_frequencies(system, p)["w1,2,c"]
    p0 = np.array(p)
    pm = float(p[system.param_index("pressure.p_mean")])
    p0[system.param_index("pressure.p_mean")] = 0.0
    w0 = natural_frequencies(system, p0)["w1,2,c"]
    p1 = math.hypot(p[system.param_index("pressure.a_p[1]")],
                    p[system.param_index("pressure.b_p[1]")])
    eps = (1 - (w0 / ws) ** 2) * p1 / pm
    return {"omega12_unpressurized": w0, "omega12_pressurized": ws, "p1_Pa": p1,
            "p_mean_Pa": pm, "epsilon1": eps, "threshold_4zeta": 4 * zeta}


def basis_convergence(claim: int, levels=None) -> dict:
    """The lowest five pressurized natural frequencies (Hz, static state under p̄) of each
    refinement level (default: :data:`CONVERGED_LEVEL`'s previous level, itself, and the
    finest of :data:`REFINEMENTS`), the relative move of the last two levels' frequencies
    (``moves``, issue 15's criterion: < 0.5 %) and of each level's from the finest one
    (``moves_to_last``)."""
    from studies.shell_pulsatile import excitation_params
    if levels is None:
        seq = REFINEMENTS[claim]
        k = seq.index(CONVERGED_LEVEL[claim])
        levels = [seq[k - 1], seq[k], seq[-1]]
    out = {"levels": []}
    for lev in levels:
        c0, t0 = time.process_time(), time.perf_counter()
        _, system = build_claim(claim, False, level=tuple(lev))
        p = excitation_params(system, system.defaults, 1.0, 8)
        om = sorted(natural_frequencies(system, p).items(), key=lambda kv: kv[1])[:5]
        out["levels"].append({"level": list(lev), "n_dof": system.n_states // 2,
                              "f_Hz": {k: v / (2 * math.pi) for k, v in om},
                              "cpu_s": time.process_time() - c0,
                              "wall_s": time.perf_counter() - t0})
    a, b = out["levels"][-2]["f_Hz"], out["levels"][-1]["f_Hz"]
    out["moves"] = {k: (b[k] - a[k]) / a[k] for k in b if k in a}
    out["max_move"] = max((abs(v) for v in out["moves"].values()), default=float("nan"))
    fl = out["levels"][-1]["f_Hz"]
    for lv in out["levels"]:
        lv["moves_to_last"] = {k: (v - fl[k]) / fl[k] for k, v in lv["f_Hz"].items() if k in fl}
    return out


def _fmt(xs, digits=3) -> str:
    return ", ".join(f"{x:.{digits}f}" for x in xs) or "none"


def _near(ratios, target, tol):
    """The ratio in ``ratios`` nearest ``target`` within ``tol``, else None."""
    best = min(ratios, key=lambda r: abs(r - target), default=None)
    return best if best is not None and abs(best - target) <= tol else None


def _mu_text(rows, lo=None, hi=None) -> str:
    """'max |μ| = X at Ω/ω*(1,2) = R' over the rows with ratio in [lo, hi]."""
    sel = [r for r in rows if r.get("max_abs_multiplier") is not None
           and (lo is None or r["ratio"] >= lo) and (hi is None or r["ratio"] <= hi)]
    if not sel:
        return "not recorded"
    r = max(sel, key=lambda r: r["max_abs_multiplier"])
    return f"{r['max_abs_multiplier']:.3f} at {r['ratio']:.3f}"


def _stable_text(rows) -> str:
    """'|μ| < 1 everywhere: stable', else the Ω/ω*(1,2) intervals where the orbit is unstable."""
    iv, start, last = [], None, None
    for r in rows:
        if r.get("stable") is False and start is None:
            start = r["ratio"]
        elif r.get("stable") is not False and start is not None:
            iv.append((start, last))
            start = None
        last = r["ratio"]
    if start is not None:
        iv.append((start, last))
    if not iv:
        return "|μ| < 1 at every point: the axisymmetric orbit is stable"
    return "unstable (|μ| > 1) on " + ", ".join(f"{a:.3f}–{b:.3f}" for a, b in iv)


def _record(claim: int, fr: dict, quick: bool, par: dict | None = None,
            bconv: dict | None = None) -> dict:
    """Rows, special points and verdict of a claim from its frequency response (on the
    converged basis, ``fr["converged"]``: its values go to ``casfsi_converged``, and ``bconv``
    of :func:`basis_convergence` adds the frequency row)."""
    on_conv = bool(fr.get("converged"))

    def claim_row(quantity, reference, value, _conv, note):
        return (_claim_row(quantity, reference, None, value, note) if on_conv
                else _claim_row(quantity, reference, value, None, note))
    w12 = fr["omega12_reference"]
    ref = REFERENCE[claim]
    sp_all = fr["specials"]
    p1 = [s for s in sp_all if s["branch"] == "period1"]
    by = {k: [s["ratio"] for s in p1 if s["kind"] == k] for k in ("LP", "BP", "PD", "TR")}
    n2_active = [s for s in p1 if s.get("cvodes", {}).get("n2_share", 0) > 0.5]
    basis = fr["basis"]
    conv = None          # filled by claim_row above when run on the converged basis
    rng = fr.get("ratio_range", [0.1, 2.5])
    basis = f"{basis}, Ω/ω*(1,2) from {rng[0]:g} to {rng[1]:g}"
    note_b = (f"{basis}; ratio Ω/ω*(1,2), ω*(1,2) = {w12:.2f} rad/s (reference basis, "
              f"pressurized); this basis's ω*(1,2) = {fr['omega12_basis']:.2f} rad/s")
    rows, tol = [], 0.1
    sps = [special_point(s["kind"], {"flow.Omega": s["Omega"], "damping.zeta": fr["zeta"]},
                         w12) for s in sp_all]
    share = {round(s["ratio"], 4): s["cvodes"]["n2_share"] for s in sp_all
             if "n2_share" in s.get("cvodes", {})}

    def share_text(ratios):
        return "; n = 2 share of the critical Floquet vector (CVODES): " + (", ".join(
            f"{r:.3f}: {share[round(r, 4)]:.2f}" for r in ratios if round(r, 4) in share)
            or "not computed")
    if claim == 1:
        pd = _near(by["PD"], ref["PD"], tol)
        rows.append(claim_row("PD on the axisymmetric orbit, Ω/ω*(1,2)", ref["PD"],
                              pd if pd is not None else _fmt(by["PD"]) , conv,
                              note_b + share_text(by["PD"])))
        rows.append(claim_row("BP on the axisymmetric orbit, Ω/ω*(1,2)",
                              "BP branches with only companion modes", _fmt(by["BP"]), conv,
                              share_text(by["BP"])))
        rows.append(claim_row("TR on the axisymmetric orbit, Ω/ω*(1,2)", "TR points",
                              _fmt(by["TR"]), conv, share_text(by["TR"])))
        rows.append(claim_row("LP on the axisymmetric orbit, Ω/ω*(1,2)", "n/a",
                              _fmt(by["LP"]), conv, ""))
        pts = fr["period1"]["points"]
        rows.append(claim_row("largest Floquet multiplier modulus near the PD region "
                              "(Ω/ω*(1,2) 1.6–2.1; whole range)", "> 1 (PD near 1.8)",
                              _mu_text(pts, 1.6, 2.1), conv,
                              f"whole range: {_mu_text(pts)}; " + _stable_text(pts)))
        pk10 = max(fr["peaks"]["w1,0"], key=lambda t: t[1], default=(None, 0))
        pk30 = max(fr["peaks"]["w3,0"], key=lambda t: t[1], default=(None, 0))
        rows.append(claim_row("w1,0 largest peak, Ω/ω*(1,2)", ref["w1,0 peak"], pk10[0], conv,
                              f"half-range {pk10[1]:.3g} h; ω*(1,0)/ω*(1,2) on this basis "
                              f"{fr['omegas'].get('w1,0', float('nan')) / w12:.3f}; all local "
                              f"maxima: {_fmt([r for r, _ in fr['peaks']['w1,0']])}"))
        rows.append(claim_row("w3,0 largest peak, Ω/ω*(1,2)", ref["w3,0 peak"], pk30[0], conv,
                              f"half-range {pk30[1]:.3g} h; ω*(3,0)/ω*(1,2) on this basis "
                              f"{fr['omegas'].get('w3,0', float('nan')) / w12:.3f}; all local "
                              f"maxima: {_fmt([r for r, _ in fr['peaks']['w3,0']])}; 3:1 means "
                              "ω*(3,0) ≈ 3 ω*(1,0)"))
        ok = pd is not None and any(abs(s["ratio"] - pd) < 1e-9 for s in n2_active)
        found = "period-1 specials: " + "; ".join(f"{k} {_fmt(v)}" for k, v in by.items())
        if ok:
            verdict = "confirmed"
            why = (f"A PD of the axisymmetric orbit at Ω/ω*(1,2) = {pd:.3f} on the {basis} "
                   f"(reference ≈ 1.8) whose critical Floquet vector is n = 2 "
                   f"(share {share[round(pd, 4)]:.2f}). {found}.")
        else:
            verdict = "not confirmed"
            why = (f"On the {basis} with all eight pressure harmonics and ζ = {fr['zeta']:g}, no "
                   f"PD with an n = 2 critical vector near Ω/ω*(1,2) = 1.8 was found ({found}); "
                   f"the largest multiplier modulus in 1.6–2.1 is "
                   f"{_mu_text(fr['period1']['points'], 1.6, 2.1)}.")
    else:
        rows.append(claim_row("BP on the axisymmetric orbit, Ω/ω*(1,2)", _fmt(ref["BP"], 2),
                              _fmt(by["BP"]), conv, note_b + share_text(by["BP"])))
        rows.append(claim_row("PD on the axisymmetric orbit, Ω/ω*(1,2)", _fmt(ref["PD"], 2),
                              _fmt(by["PD"]), conv, share_text(by["PD"])))
        rows.append(claim_row("TR / LP on the axisymmetric orbit, Ω/ω*(1,2)", "n/a",
                              f"TR {_fmt(by['TR'])}; LP {_fmt(by['LP'])}", conv, ""))
        lp_sw = [(b["from_ratio"], [r for k, r in b["special"] if k == "LP"])
                 for b in fr["switched"] if b["from"] == "BP"]
        rows.append(claim_row("LP on the branch bifurcated at the BP, Ω/ω*(1,2)",
                              "LP on the bifurcated branch", "; ".join(
                                  f"from {a:.3f}: {_fmt(v)}" for a, v in lp_sw) or "no branch",
                              conv, ""))
        pts = fr["period1"]["points"]
        rows.append(claim_row("largest Floquet multiplier modulus near the reference points "
                              "(Ω/ω*(1,2) 0.15–0.35; 1.6–2.4)", "> 1 beyond each BP/PD",
                              f"{_mu_text(pts, 0.15, 0.35)}; {_mu_text(pts, 1.6, 2.4)}", conv,
                              f"whole range: {_mu_text(pts)}; " + _stable_text(pts)))
        hits = {"BP": [_near(by["BP"], r, 0.05) for r in ref["BP"]],
                "PD": [_near(by["PD"], r, 0.05) for r in ref["PD"]]}
        n_hit = sum(x is not None for v in hits.values() for x in v)
        found = "period-1 specials: " + "; ".join(f"{k} {_fmt(v)}" for k, v in by.items())
        if n_hit == 4 and all(any(abs(s["ratio"] - x) < 1e-9 for s in n2_active)
                              for v in hits.values() for x in v):
            verdict = "confirmed"
            why = f"All four points found within 0.05 with n = 2 critical vectors ({found})."
        else:
            verdict = "not confirmed"
            why = (f"On the {basis}, all eight harmonics of U(t) and p(t), ζ = {fr['zeta']:g}: "
                   f"{n_hit} of the reference's 4 points (BP 0.3; PD 0.2, 1.78, 2.28) found "
                   f"within 0.05 ({found}).")
    if par:
        why += (f" Mathieu estimate of the principal parametric resonance of w1,2 (Ω = 2ω*(1,2)) "
                f"by the first pressure harmonic: ω(1,2) = {par['omega12_unpressurized']:.1f} "
                f"rad/s at p = 0 and {par['omega12_pressurized']:.1f} at p̄, so |p₁|/p̄ = "
                f"{par['p1_Pa'] / par['p_mean_Pa']:.3f} modulates ω(1,2)² by ε₁ ≈ "
                f"{par['epsilon1']:.2f} (quasi-static: an indication, not a bound), below 4ζ = "
                f"{par['threshold_4zeta']:.2f} at this damping" if par["epsilon1"]
                < par["threshold_4zeta"] else f" Mathieu estimate: ε₁ ≈ {par['epsilon1']:.2f} "
                f"exceeds 4ζ = {par['threshold_4zeta']:.2f}")
        why += "."
    if bconv:
        lv = bconv["levels"]

        def rel(f, g):
            return ", ".join(f"{k} {100 * (v / g[k] - 1):+.2f} %" for k, v in f.items() if k in g)

        def name(x):
            return (f"{x['n_dof']} dof (odd m ≤ {x['level'][0]} n = 0 u, w; ≤ {x['level'][1]} "
                    f"n = 2 w; ≤ {x['level'][2]} n = 2 u, v)")
        k = next((i for i, x in enumerate(lv) if x["n_dof"] == fr["n_dof"]), len(lv) - 1)
        me = lv[k]
        note = name(me) + (f"; against the previous refinement {name(lv[k - 1])}: "
                           + rel(me["f_Hz"], lv[k - 1]["f_Hz"]) if k > 0 else "")
        if k < len(lv) - 1:
            note += f"; against the finest computed, {name(lv[-1])}: " + rel(me["f_Hz"],
                                                                          lv[-1]["f_Hz"])
        rows.append(claim_row(
            "lowest five pressurized natural frequencies (Hz) of the basis run; relative moves",
            "< 0.5 % from the previous refinement (issue 15's criterion)",
            ", ".join(f"{k_} {v:.3f}" for k_, v in me["f_Hz"].items()), None, note))
        why += f" Refined basis {name(me)}; its frequencies against the refinements: see the rows."
    if quick:
        why += (" Computed on the quick basis only (ratios to the reference basis's ω*(1,2); "
                "this basis's own frequencies differ by a few %: see the note); the reference "
                "and converged bases were not run by this command.")
    return claim_record(claim, verdict, why, rows, sps)


def run_claim(claim: int, quick: bool = False, out_dir="out/studies/shell_pulsatile",
              settings: ClaimSettings | None = None, resume: bool = False,
              converged: bool = False) -> dict:
    """Issue 15, claim 1 or 2; returns the :func:`studies.claims.claim_record` with the
    frequency response's data (``frequency_response``), settings and timing. ``converged``:
    on the refined basis :data:`CONVERGED_LEVEL` (claim 1 only; the reference basis's settings),
    its values in the rows' ``casfsi_converged`` column and the lowest five frequencies
    against the previous refinement (:func:`basis_convergence`)."""
    st = settings or (QUICK if quick else FULL)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stages = StudyStages(out_dir, {"study": "shell_pulsatile", "claim": claim,
                                   "quick": bool(quick), "settings": st,
                                   **({"converged": list(CONVERGED_LEVEL[claim])}
                                      if converged else {})}, resume, log)
    files: list = []
    fr = stages.run(f"claim{claim}_frequency_response",
                    lambda: frequency_response(claim, quick, st, out_dir, resume, converged),
                    files)
    par = stages.run(f"claim{claim}_parametric_estimate",
                     lambda: parametric_estimate(claim, quick, fr["zeta"], converged), files)
    conv = (stages.run(f"claim{claim}_basis_convergence", lambda: basis_convergence(claim),
                       files) if converged else None)
    rec = _record(claim, fr, quick, par, conv)
    rec.update(case=fr["case"], basis=fr["basis"], n_dof=fr["n_dof"],
               omega_ref_rad_s=fr["omega12_reference"],
               omega_ref_name="omega*(1,2), pressurized w1,2 of the reference basis",
               settings=dataclasses.asdict(st), frequency_response=fr, timing=fr["timing"],
               parametric_estimate=par, basis_convergence=conv)
    log(f"claim {claim}: {rec['verdict']}; {fr['timing']['cpu_s']:.0f} s CPU, "
        f"{fr['timing']['wall_s']:.0f} s wall, load {fr['timing']['load_start']:.1f} -> "
        f"{fr['timing']['load_end']:.1f}")
    return rec


def _orbit_record(prob, u, Om, h, N, n2, n_leading):
    """Collocation stability of the orbit ``u`` at Ω (rad/s): the Stability and the record's
    entries max |μ|, the ``n_leading`` largest multipliers and the largest |n = 2| coordinate
    over the period over the wall thickness ``h`` (0 when the basis has no n = 2 mode)."""
    st = prob.stability(u, Om)
    mu = np.asarray(st.values)
    X = prob.states(u)
    return st, {"max_abs_multiplier": float(np.max(np.abs(mu))),
                "collocation_leading": leading(mu, n_leading),
                "n2_over_h": float(np.max(np.abs(X[:, :N][:, n2]))) / h if n2 else 0.0}


def point_checks(claim: int, ratios, quick: bool = False, ntst: int = 32, ncol: int = 4,
                 zeta: float | None = None, cvodes: bool = False) -> list:
    """The axisymmetric orbit at fixed Ω = ratio·ω*(1,2) (reference basis value), each by
    Newton from the constant static state (no simulation, no continuation): its collocation
    Floquet multipliers (the four largest in modulus), the n = 2 content and, with ``cvodes``,
    the CVODES monodromy multipliers. The thesis's special points checked one by one when a
    sweep of the reference basis does not fit in the time (a 51-dof step costs minutes).
    Returns one dict per ratio (Ω in rad/s, CPU and wall seconds)."""
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    from casfsi.continuation.periodic import orbit_from_rest
    from studies.shell_pulsatile import cvodes_multipliers, excitation_params, static_rest
    case, system = build_claim(claim, quick)
    p = excitation_params(system, system.defaults, 1.0, 8)
    if zeta is not None:
        p[system.param_index("damping.zeta")] = zeta
    _, x_rest = static_rest(system, p)
    w12 = 2 * math.pi * OMEGA12_REFERENCE_HZ[claim]
    N = system.n_states // 2
    n2 = _n2_positions(system)
    out = []
    for r in ratios:
        c0, t0 = time.process_time(), time.perf_counter()
        Om = float(r) * w12
        p[system.param_index("flow.Omega")] = Om
        prob = PeriodicProblem(system, "flow.Omega", ntst, ncol, params=p)
        u, ok, it = newton(prob, orbit_from_rest(prob, x_rest), Om, max_iter=30)
        d = {"ratio": float(r), "Omega": Om, "converged": bool(ok), "iterations": int(it),
             "n_dof": N, "ntst": ntst, "ncol": ncol}
        if ok:
            d.update(_orbit_record(prob, u, Om, case.structure.h, N, n2, 4)[1])
            if cvodes:
                mc = cvodes_multipliers(prob, u, Om)
                d.update(cvodes_leading=leading(mc, 4),
                         cvodes_max_abs=float(np.max(np.abs(mc))))
        d.update(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0,
                 load=os.getloadavg()[0])
        log(f"claim {claim} point {r:g} (Ω = {Om:.2f} rad/s, {N} dof): converged {ok} in {it}, "
            f"max |μ| {d.get('max_abs_multiplier', float('nan')):.4f}, "
            f"{d['cpu_s']:.0f} s CPU, {d['wall_s']:.0f} s wall, load {d['load']:.1f}")
        out.append(d)
    return out


def _real_largest(mu, sign: float):
    """The real multiplier (|Im| < 1e-8) of the sign of ``sign`` with the largest modulus
    (the one that crosses −1 at a PD, +1 at a BP), else None."""
    re = _reals(mu, sign)
    return re[0] if re else None


def _reals(mu, sign: float) -> list:
    """The real multipliers (|Im| < 1e-8) of the sign of ``sign``, largest modulus first."""
    return sorted((m.real for m in np.asarray(mu) if abs(m.imag) < 1e-8 and m.real * sign > 0),
                  key=abs, reverse=True)


def crossings(rows) -> list:
    """PD/BP of a fixed-Ω sweep (:func:`fixed_sweep`): where the largest negative (PD) or
    positive (BP) real multiplier crosses −1 or +1 between two neighbouring points, by linear
    interpolation of |μ| − 1 in Ω/ω*(1,2) (a point without such a multiplier counts as
    |μ| − 1 = −1). Returns [{"kind", "ratio", "between"}]; the error is of the order of
    the curvature of μ over the spacing (check it by a point at the interpolated Ω)."""
    out = []
    for a, b in zip(rows, rows[1:]):
        for kind, key, sign in (("PD", "mu_neg", -1.0), ("BP", "mu_pos", 1.0)):
            if key not in a or key not in b:
                continue
            if "collocation_leading" in a and "collocation_leading" in b:
                # every real multiplier of that sign among the stored ones: the k-th largest
                # crosses when the number outside the unit circle changes from k
                ra, rb = (_reals([complex(*z) for z in x["collocation_leading"]], sign)
                          for x in (a, b))
                na, nb = (sum(abs(m) > 1 for m in x) for x in (ra, rb))
                pairs = [((ra[k] if k < len(ra) else 0.0), (rb[k] if k < len(rb) else 0.0))
                         for k in range(min(na, nb), max(na, nb))]
            else:
                pairs = [(a[key] or 0.0, b[key] or 0.0)]
            for fa, fb in pairs:
                ga, gb = abs(fa) - 1.0, abs(fb) - 1.0
                if ga * gb < 0:
                    r = a["ratio"] + (b["ratio"] - a["ratio"]) * ga / (ga - gb)
                    out.append({"kind": kind, "ratio": float(r),
                                "between": [a["ratio"], b["ratio"]]})
    return out


def fixed_sweep(claim: int, ratios, quick: bool = False, converged: bool = False,
                zeta: float | None = None, ntst: int = 32, ncol: int = 4, path=None,
                cvodes_at=(), n_leading: int = 8) -> dict:
    """The axisymmetric orbit at each fixed Ω = ratio·ω*(1,2) (reference-basis value, rad/s)
    in the order given, by Newton from the previous orbit (the first from the constant static
    state): natural-parameter continuation, used on bases where a pseudo-arclength sweep is too
    slow (its steps in Ω shrink where the orbit changes fast). Per point: the ``n_leading``
    largest collocation multipliers, the largest negative (``mu_neg``) and positive
    (``mu_pos``) real ones, the n = 2 content (/h), CPU and wall seconds; :func:`crossings`
    locates PD/BP between points.
    ``n_leading`` multipliers of largest modulus are stored (``collocation_leading``), and
    :func:`crossings` sees every real one among them that crosses. ``path`` (``.npz``): resumable, each finished point saved with the last orbit.
    ``cvodes_at``: ratios (of the list) whose multipliers and critical n = 2 share are
    recomputed by CVODES monodromy (:func:`critical_mode`, PD criterion)."""
    from types import SimpleNamespace
    from casfsi.continuation import PeriodicProblem
    from casfsi.continuation.collocation import newton
    from casfsi.continuation.periodic import orbit_from_rest
    from studies.shell_pulsatile import excitation_params, static_rest
    import json
    case, system = build_claim(claim, quick, converged)
    p = excitation_params(system, system.defaults, 1.0, 8)
    if zeta is not None:
        p[system.param_index("damping.zeta")] = zeta
    w12 = 2 * math.pi * OMEGA12_REFERENCE_HZ[claim]
    N = system.n_states // 2
    n2 = _n2_positions(system)
    rows, u = [], None
    path = Path(path) if path else None
    if path and path.exists():
        z = np.load(path, allow_pickle=False)
        rows, u = json.loads(str(z["rows"])), np.asarray(z["u"])
    done = {round(r["ratio"], 9) for r in rows}
    p[system.param_index("flow.Omega")] = float(ratios[0]) * w12
    prob = PeriodicProblem(system, "flow.Omega", ntst, ncol, params=p)
    for r in ratios:
        if round(float(r), 9) in done:
            continue
        c0, t0 = time.process_time(), time.perf_counter()
        Om = float(r) * w12
        if u is None:
            _, x_rest = static_rest(system, p)
            u = orbit_from_rest(prob, x_rest)
        u1, ok, it = newton(prob, u, Om, max_iter=30)
        d = {"ratio": float(r), "Omega": Om, "converged": bool(ok), "iterations": int(it),
             "n_dof": N}
        if ok:
            u = u1
            st, rec = _orbit_record(prob, u, Om, case.structure.h, N, n2, n_leading)
            mu = np.asarray(st.values)
            d.update(rec, mu_neg=_real_largest(mu, -1.0), mu_pos=_real_largest(mu, 1.0),
                     stable=bool(st.stable))
            if any(abs(float(r) - c) < 1e-9 for c in cvodes_at):
                pt = SimpleNamespace(u=u, lam=Om, stability=st)
                d["cvodes"] = critical_mode(prob, pt, "PD" if d["mu_neg"] is not None
                                            and abs(d["mu_neg"] + 1) < abs((d["mu_pos"] or 0)
                                                                           - 1) else "BP", n2)
        d.update(cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - t0,
                 load=os.getloadavg()[0])
        log(f"sweep {r:.4f}: ok {ok} ({it} it), max |μ| {d.get('max_abs_multiplier', 0):.4f}, "
            f"μ_neg {d.get('mu_neg')}, μ_pos {d.get('mu_pos')}, {d['cpu_s']:.0f} s CPU, "
            f"{d['wall_s']:.0f} s wall, load {d['load']:.1f}")
        rows.append(d)
        if path:            # atomic: a kill while saving keeps the previous checkpoint
            atomic_write(path, lambda tmp: np.savez(tmp, rows=json.dumps(rows), u=u),
                         suffix=".tmp.npz")
        if not ok:
            break
    return {"claim": claim, "n_dof": N, "zeta": float(p[system.param_index("damping.zeta")]),
            "omega12_reference": w12, "rows": rows, "crossings": crossings(rows)}


if __name__ == "__main__":      # python -m studies._shell_claim CLAIM R1 R2 ... [--quick]
    import json
    import sys
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    res = point_checks(int(args[0]), [float(a) for a in args[1:]], quick="--quick" in sys.argv,
                       cvodes="--cvodes" in sys.argv)
    print(json.dumps(res, indent=1))
