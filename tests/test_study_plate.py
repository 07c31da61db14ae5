"""studies/plate_pulsatile: the flagship plate study against closed forms and second methods.

One quick run (13-dof basis of physics.md §3.2) is shared by the module; every number it reports is
checked against something computed here without the study's code path: hand-written closed
forms, eigenvalues of the System's own linear matrices by numpy/scipy, Floquet multipliers by
scipy integration of the linearized equations, and a CVODES integration of the full System.
"""
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import casfsi
from studies import plate_pulsatile as study

# case plate-pulsatile, written here independently of the case file reader
A, B, H, E, NU, RHO = 1.0, 1.0, 0.002, 206e9, 0.3, 7850.0
RHO_F, HC = 1000.0, 0.5
D = E * H ** 3 / (12 * (1 - NU ** 2))


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("plate_pulsatile")
    summary = study.run(quick=True, out_dir=d)
    summary["_dir"] = d
    return summary


@pytest.fixture(scope="module")
def system():
    case, s = study.build(quick=True)
    return s


def g(m, n):
    mu = math.pi * math.sqrt((m / A) ** 2 + (n / B) ** 2)
    return math.cosh(mu * HC) / math.sinh(mu * HC) / mu


def test_summary_schema(out):
    for key in ("case", "parameters", "n_states", "timing", "special_points", "branch"):
        assert key in out
    assert set(out["timing"]) >= {"build_s", "wall_s", "cpu_s", "steps", "cpu_per_step_s"}
    assert set(out["branch"]) >= {"params", "amplitude", "stable"}
    assert out["case"] == "plate-pulsatile" and out["n_states"] == 26
    for sp in out["special_points"]:
        assert set(sp) >= {"kind", "index", "params", "amplitude"}
        assert ("multipliers" in sp) or ("eigenvalues" in sp)
    json.dumps({k: v for k, v in out.items() if k != "_dir"})
    # every branch and figure was written
    files = [Path(f) for f in out["files"]]
    assert all(f.exists() for f in files)
    assert {f.name for f in files} >= {"static_trivial.npz", "static_buckled.npz",
                                       "pulsatile_period1.npz", "static_divergence.png",
                                       "pulsatile_frequency_response.png"}


def test_quiescent_frequencies_closed_form(out):
    rows = out["frequencies"]["modes"]
    assert [r["label"] for r in rows[:3]] == ["w1,1", "w2,1", "w3,1"]
    for r in rows:
        m, n = r["m"], r["n"]
        w_vac = math.pi ** 2 * ((m / A) ** 2 + (n / B) ** 2) * math.sqrt(D / (RHO * H))
        # added mass ρ_f (ab/4) g_mn on the modal mass ρh ab/4; the quiescent w modes are
        # uncoupled (diagonal M and K), so the single-mode form is exact
        w_wat = w_vac / math.sqrt(1 + RHO_F * g(m, n) / (RHO * H))
        assert r["omega_vacuo_closed"] == pytest.approx(w_vac, rel=1e-13)
        # eigh of exact matrices: rounding, 1e-12 relative
        assert r["omega"] == pytest.approx(w_wat, rel=1e-12)
    assert out["frequencies"]["f11_hz"] == pytest.approx(rows[0]["omega"] / (2 * math.pi))


def test_divergence_speed_is_lowest_root_of_det_K(out, system):
    """K(U) = K0 − U² K1 at q = 0 (V_F ∝ U², docs/physics.md §4.2): U_div² = smallest positive
    eigenvalue of the pencil (K0, K1), from the System's Jacobian by numpy/scipy."""
    s = system
    N = s.n_states // 2
    M = s.equations.M

    def K(U):
        J = s.dfdx(0.0, np.zeros(2 * N), s.params({"flow.U": U, "flow.ratio": 0.0}))
        return -M @ J[N:, :N]

    K0 = K(0.0)
    K1 = K0 - K(1.0)
    lam = scipy.linalg.eigvals(K0, K1)
    lam = lam[np.isfinite(lam)]
    U2 = np.min(lam.real[(lam.real > 0) & (np.abs(lam.imag) < 1e-9 * np.abs(lam.real))])
    # BP located to locate_tol = 1e-10 in arclength (λ to ~1e-10 m/s); assert 1e-8
    assert out["divergence"]["U_div"] == pytest.approx(math.sqrt(U2), rel=1e-8)
    # single-mode Galerkin estimate of w1,1 (M_Φ = 3: only r = 2 projects, β_12 = 4/(3π))
    Kp = A * B / 4 * D * (math.pi ** 2 * 2) ** 2
    kf = RHO_F * A * B / 4 * g(2, 1) * (2 * math.pi * 4 / (3 * math.pi)) ** 2
    assert out["divergence"]["single_mode"]["U"] == pytest.approx(math.sqrt(Kp / kf), rel=1e-12)
    # ... and it is the root of the System's own diagonal entry K_11(U) (a second route)
    K11 = K(out["divergence"]["single_mode"]["U"])[0, 0]
    assert abs(K11) < 1e-10 * K0[0, 0]
    # the coupled modes diverge earlier than the lone w1,1
    assert out["divergence"]["U_div"] < out["divergence"]["single_mode"]["U"]


def test_exact_potential_divergence_single_mode_closed_form(out):
    """physics.md §4.2: with the exact potential V_F is diagonal (each term keeps its own decay), so
    U_div is the single-mode root for w1,1, U² = D μ⁴ / (ρ_f g_11 α_1²); galerkin is higher."""
    other = out["divergence"]["other_potential"]
    assert other["potential"] == "exact"
    mu2 = 2 * math.pi ** 2
    U = math.sqrt(D * mu2 ** 2 / (RHO_F * g(1, 1) * math.pi ** 2))
    assert other["U_div"] == pytest.approx(U, rel=1e-8)      # BP location, as above
    assert out["divergence"]["U_div"] > other["U_div"]


def test_buckled_branch_supercritical_and_condensation_exact(out, system):
    """The buckled branch starts at U_div with stable equilibria; the quasi-static
    condensation of u, v reproduces its in-plane coordinates (exact for equilibria)."""
    br = casfsi.continuation.Branch.load(out["_dir"] / "static_buckled.npz")
    assert br.points[0].lam == pytest.approx(out["divergence"]["U_div"], rel=1e-9)
    assert all(br.stable[1:])
    assert out["divergence"]["buckled_end"]["max_w_over_h"] > 0.5
    # the saved branch carries the derived amplitude (lossless save/load)
    assert br.points[-1].record["derived"]["max|w|/h"] == \
        out["divergence"]["buckled_end"]["max_w_over_h"]
    cond = study.condensed_system(system.case).inplane
    N = system.n_states // 2
    pt = br.points[-1]
    xr = np.concatenate([pt.u[list(cond.W)], np.zeros(len(cond.W))])
    qI, _ = cond.inplane(0.0, xr, system.params({"flow.U": pt.lam}))
    # Newton-converged equilibrium (tolerance 1e-10 relative): 1e-7 of the largest |q_I|
    np.testing.assert_allclose(qI, pt.u[:N][list(cond.Y)], atol=1e-7 * np.max(np.abs(qI)))


def _monodromy_w(s, p, Om):
    """Monodromy over 2π/Ω of the linearized equations at q = 0, w block of the full System's
    Jacobian (u, v decouple linearly at q = 0), by scipy DOP853."""
    N = s.n_states // 2
    W = [i for i, lab in enumerate(s.labels[:N]) if lab.startswith("w")]
    idx = W + [N + i for i in W]
    m = len(idx)

    def rhs(t, y):
        J = s.dfdx(t, np.zeros(2 * N), p)[np.ix_(idx, idx)]
        return (J @ y.reshape(m, m)).ravel()

    sol = scipy.integrate.solve_ivp(rhs, (0, 2 * math.pi / Om), np.eye(m).ravel(),
                                    method="DOP853", rtol=1e-11, atol=1e-13)
    return np.linalg.eigvals(sol.y[:, -1].reshape(m, m))


def test_pd_points_are_floquet_minus_one_of_linearized_equations(out, system):
    """At the PD Ω, the linearized equations at q = 0 have a Floquet multiplier −1."""
    pul = out["pulsatile"]
    assert len(pul["pd_omegas"]) == 2
    s = system
    for Om in pul["pd_omegas"]:
        p = s.params({"flow.U": pul["U_mean"], "flow.ratio": pul["chi"], "flow.Omega": Om})
        mu = _monodromy_w(s, p, Om)
        # PD located to 1e-10 in arclength; |μ + 1| then carries the collocation error of the
        # multiplier (ntst = 30, measured ~1e-7) and the integration tolerance: assert 1e-4
        assert np.min(np.abs(mu + 1)) < 1e-4
    # the instability interval brackets Ω = 2ω1(Ū), the principal parametric resonance
    lo, hi = sorted(pul["pd_over_omega1"])
    assert lo < 2.0 < hi


def test_stability_chart_boundaries_are_the_pd_points(out):
    """The resonance region found by Brent on the trivial orbit's multipliers (no
    continuation) at the study's χ is bounded by the PD points of the continuation."""
    pul = out["pulsatile"]
    row = [r for r in pul["stability_chart"] if r["chi"] == pul["chi"]][0]
    # both located to ~1e-10 rad/s on the same multipliers: assert 1e-7 relative
    np.testing.assert_allclose([row["lower"], row["upper"]], sorted(pul["pd_omegas"]),
                               rtol=1e-7)
    wide = [r for r in pul["stability_chart"] if r["chi"] > pul["chi"] and r["lower"]]
    assert all(r["lower"] < row["lower"] and r["upper"] > row["upper"] for r in wide)


def test_chart_from_pd_curves_meets_the_pointwise_chart(out):
    """The chart drawn from the continued PD curves passes through the Brent (pointwise)
    boundaries at every χ level where both exist, and its tip lies below every level."""
    pc = out["pulsatile"]["pd_curve_chart"]
    both = [c for c in pc["comparison"] if c["difference_over_omega11"] is not None]
    assert len(both) >= 4 and pc["max_difference_over_omega11"] < 1e-8
    assert pc["tip"]["chi"] < min(c["chi"] for c in pc["comparison"])
    assert "pulsatile_stability_chart.png" in {Path(f).name for f in out["files"]}


def test_mean_flow_frequency_and_resonance_scan(out, system):
    """ω1(Ū): smallest positive imaginary part of the undamped state matrix of the System at
    q = 0 (numpy); the scan's largest multiplier at Ω = 2ω1 equals the scipy monodromy."""
    s = system
    N = s.n_states // 2
    pul = out["pulsatile"]
    J = s.dfdx(0.0, np.zeros(2 * N), s.params({"flow.U": pul["U_mean"], "flow.ratio": 0.0,
                                               "damping.zeta": 0.0}))
    lam = np.linalg.eigvals(J)
    w1 = np.min(lam.imag[lam.imag > 1e-6])
    assert pul["omega1_mean_flow"] == pytest.approx(w1, rel=1e-9)   # eig rounding
    row = [r for r in pul["resonance_scan"] if r["U_ratio"] == 0.95 and r["chi"] == 0.03][0]
    p = s.params({"flow.U": 0.95 * out["divergence"]["U_div"], "flow.ratio": 0.03,
                  "flow.Omega": 2 * row["omega1"]})
    mu = _monodromy_w(s, p, 2 * row["omega1"])
    # collocation multipliers (ntst = 30, ncol = 4) vs DOP853 at 1e-11: assert 1e-5
    assert row["max_abs_multiplier"] == pytest.approx(np.max(np.abs(mu)), rel=1e-5)
    assert row["max_abs_multiplier"] > 1.0        # inside the resonance region
    low = [r for r in pul["resonance_scan"] if r["chi"] == 0.01]
    assert all(r["max_abs_multiplier"] < 1.0 for r in low)   # ζ = 0.05 suppresses χ = 0.01


def test_integration_amplitude_equals_continuation(out, system):
    """Step 4: CVODES on the full System (u, v dynamic) after the transient reproduces the
    stable period-2 orbit of the collocation continuation (u, v condensed). The comparison
    is redone here from the saved trajectory, and by scipy Radau over two periods from its
    last state (the full System's f and ∂f/∂x, another integrator)."""
    from casfsi.dynamics import Trajectory
    cc = out["cross_check"]
    assert cc["status"] == "ok" and cc["continuation_stable"]
    lo, hi = sorted(out["pulsatile"]["pd_omegas"])
    Om = cc["Omega"]
    assert lo < Om < hi
    tr = Trajectory.load(out["_dir"] / "crosscheck_trajectory.npz")
    i = system.state_index("w1,1")
    w = tr.x[:, i] / H
    half = w.size // 2
    # the motion repeats after 2 periods (period 2 reached; tolerance of the integration)
    assert np.max(np.abs(w[half:] - w[:w.size - half])) < 1e-4
    A_cont = cc["amplitude_w11_over_h_continuation"]
    # max sampled at 128 points per forcing period (256 per cycle of the Ω/2 response):
    # relative sampling error ≤ (π/256)²/2 ≈ 8e-5; collocation (ntst=30) and rtol 1e-8 below;
    # in-plane inertia (neglected by the condensation) ≈ (Ω/ω_u)² ≈ 1e-7: assert 5e-4
    assert np.max(np.abs(w)) == pytest.approx(A_cont, rel=5e-4)
    assert np.max(np.abs(w)) > 0.01
    pul = out["pulsatile"]
    p = system.params({"flow.U": pul["U_mean"], "flow.ratio": pul["chi"], "flow.Omega": Om})
    T = 2 * math.pi / Om
    t0 = tr.t[-1]
    sol = scipy.integrate.solve_ivp(
        lambda t, x: np.asarray(system.f(t, x, p)).ravel(), (t0, t0 + 2 * T), tr.x[-1],
        method="Radau", jac=lambda t, x: np.asarray(system.dfdx(t, x, p)), rtol=1e-9,
        atol=1e-12, dense_output=True)
    assert sol.success
    w_sp = sol.sol(np.linspace(t0, t0 + 2 * T, 1025))[i] / H
    # the period-2 orbit again (the CVODES end state lies on it to the 1e-4 h above)
    assert abs(w_sp[-1] - w_sp[0]) < 1e-4
    # 1024 dense samples per two periods, Radau at 1e-9: the same 5e-4 budget
    assert np.max(np.abs(w_sp)) == pytest.approx(A_cont, rel=5e-4)


@pytest.mark.slow
def test_cli_quick(tmp_path):
    js = tmp_path / "s.json"
    r = subprocess.run([sys.executable, "-m", "casfsi.cli", "study", "plate_pulsatile",
                        "--quick", "--out-dir", str(tmp_path), "--json", str(js)],
                       capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert r.returncode == 0, r.stderr
    data = json.loads(js.read_text())
    assert data["case"] == "plate-pulsatile" and data["divergence"]["U_div"] > 0


@pytest.mark.slow
def test_full_29dof(tmp_path, out):
    """The case basis: n = 1 family linearly identical to the 13-dof set (same U_div and PD
    points), the 29-dof period-2 orbit confirmed by integrating the full 58-state System."""
    # the parts of issue 7 (steps 3b, 6, 7) are off here: the complete full run takes
    # about an hour (the study page lists its numbers and timings)
    st = dataclasses.replace(study.StudySettings(), frc_U=(), ir_ratios=(), slow_chis=())
    full = study.run(quick=False, out_dir=tmp_path, settings=st)
    assert full["n_states"] == 58
    assert full["divergence"]["U_div"] == pytest.approx(out["divergence"]["U_div"], rel=1e-9)
    np.testing.assert_allclose(sorted(full["pulsatile"]["pd_omegas"]),
                               sorted(out["pulsatile"]["pd_omegas"]), rtol=1e-7)
    assert abs(full["cross_check"]["relative_difference"]) < 5e-4


def test_poincare_sweeps_hysteresis_and_sections(out):
    """Step 5, brute-force stroboscopic diagrams of the full System: sweeping up, the response
    takes the period-2 orbit at the lower PD and keeps it above the upper PD (the stable branch
    bends to higher Ω, hardening); sweeping down it stays trivial until the upper PD. Where
    both exist, the section points equal the continued orbit at t = 0 and T."""
    pc = out["poincare"]
    lo, hi = sorted(o / out["frequencies"]["omega11"] for o in out["pulsatile"]["pd_omegas"])
    margin = 0.01    # near a PD the approach (|μ| → 1) is slower than the transient
    for name, rows in pc["sweeps"].items():
        for r in rows:
            x = r["Omega_over_omega11"]
            if x < lo - margin:
                assert r["period"] == 1 and r["trivial"]
            elif lo + margin < x < hi - margin:
                assert r["period"] == 2
            elif x > hi + margin:
                assert r["period"] == (2 if name == "up" else 1)
            if "mismatch_over_h" in r:
                # CVODES rtol 1e-8 and 200 transient periods against ntst = 30 collocation
                # (measured ≤ 1e-6 h on sections of ~0.04 h): assert 1e-4 h
                assert r["mismatch_over_h"] < 1e-4
    assert pc["n_compared"] >= 4


def _static_solve(s, U, p_s, steps=10):
    """Equilibrium of the System at steady U and mean pressure p_s by plain Newton (numpy
    solve on the System's Jacobian), p_mean stepped 0 → p_s in ``steps`` increments from the
    flat plate: a route independent of the continuation code."""
    N = s.n_states // 2
    x = np.zeros(s.n_states)
    for pk in np.linspace(0.0, p_s, steps + 1)[1:]:
        p = s.params({"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0,
                      "pressure.p_mean": pk})
        for _ in range(30):
            F = s.f(0.0, x, p)[N:]
            x[:N] -= np.linalg.solve(s.dfdx(0.0, x, p)[N:, :N], F)
    # generalized forces M q'' (N) converged to rounding against ~1e4 N/m × h
    assert np.max(np.abs(s.equations.M @ s.f(0.0, x, p)[N:])) < 1e-8
    return x[:N]


def test_imperfect_primary_branch_equals_scipy_root(out, system):
    """p_s > 0 (step 2b): the primary static branch at U = 0 and U ≈ U_div/2 equals a scipy
    root of the System's equations started from the flat plate (unique there); it carries
    no BP (the pressure breaks the w → −w symmetry: imperfect bifurcation) and stays stable."""
    i = system.state_index("w1,1")
    for p_s in (20.0, 915.0):
        br = casfsi.continuation.Branch.load(out["_dir"] / f"static_p{p_s:g}_primary.npz")
        assert not br.of_kind("BP") and all(br.stable)
        for U in (0.0, 0.5 * out["divergence"]["U_div"]):
            pt = min(br.points, key=lambda q: abs(q.lam - U))
            q = _static_solve(system, pt.lam, p_s)
            # Newton-converged branch (1e-10) vs hybr (1e-14): 1e-8 of w1,1
            assert pt.u[i] == pytest.approx(q[i], rel=1e-8)
        # a positive pressure pushes the plate toward −z
        assert br.points[0].u[i] < 0
    res = out["imperfect_bifurcation"]["galerkin"]
    assert res["p_s=915"]["w11_over_h_at_U0"] < res["p_s=20"]["w11_over_h_at_U0"] < 0


def test_imperfect_remote_branch_folds_where_the_stiffness_is_singular(out, system):
    """The remote branch (w1,1 > 0, against the pressure) of the imperfect pitchfork at
    p_s = 20 Pa ends at a limit point above U_div; there the tangent stiffness K = −M ∂q̈/∂q
    (numpy on the System's Jacobian) is singular, away from it it is not."""
    N = system.n_states // 2
    M = system.equations.M
    br = casfsi.continuation.Branch.load(out["_dir"] / "static_p20_remote.npz")
    lp = br.of_kind("LP")
    assert len(lp) == 1
    U_lp = lp[0].point.lam
    assert out["divergence"]["U_div"] < U_lp < br.points[0].lam
    assert lp[0].point.u[system.state_index("w1,1")] > 0

    def min_eig(pt):
        p = system.params({"flow.U": pt.lam, "flow.ratio": 0.0, "pressure.p_mean": 20.0})
        K = -M @ system.dfdx(0.0, pt.u, p)[N:, :N]
        return np.min(np.abs(np.linalg.eigvals(K)))

    # LP located to 1e-10 in arclength; K's w block ~1e4 N/m: 1e-5 of its value at the start
    assert min_eig(lp[0].point) < 1e-5 * min_eig(br.points[0])
    d = out["imperfect_bifurcation"]["galerkin"]["p_s=20"]["remote_lp"][0]
    assert d["U"] == pytest.approx(U_lp)


def test_exact_potential_pitchfork_and_imperfect_branches(out):
    """Step 2/2b with fluid.potential = "exact" (side-by-side figure): its buckled branch
    starts at the exact-potential U_div (closed form in the test above), below galerkin's,
    and its p_s = 20 Pa remote branch folds at lower U than galerkin's."""
    other = out["divergence"]["other_potential"]
    br = casfsi.continuation.Branch.load(out["_dir"] / "exact_static_buckled.npz")
    assert br.points[0].lam == pytest.approx(other["U_div"], rel=1e-9)
    assert all(br.stable[1:])
    imp = out["imperfect_bifurcation"]
    U_ex = imp["exact"]["p_s=20"]["remote_lp"][0]["U"]
    U_ga = imp["galerkin"]["p_s=20"]["remote_lp"][0]["U"]
    assert other["U_div"] < U_ex < U_ga
    assert "static_imperfect.png" in {Path(f).name for f in out["files"]}


def _condensed_w11_force(s, x_eq, p, y):
    """Generalized force on w1,1 (N) with w1,1 displaced by y from x_eq, the other w fixed
    and u, v relaxed (plain Newton on their static equations): the single-mode reduction,
    computed on the full System independently of the library's condensation."""
    N = s.n_states // 2
    iw = s.state_index("w1,1")
    W = [i for i, lab in enumerate(s.labels[:N]) if lab.startswith("w")]
    I = [i for i in range(N) if i not in W]
    x = np.array(x_eq, float)
    x[N:] = 0.0
    x[iw] += y
    for _ in range(20):
        F = s.f(0.0, x, p)[N:]
        J = s.dfdx(0.0, x, p)[N:, :N]
        x[I] -= np.linalg.solve(J[np.ix_(I, I)], F[I])
    return float((s.equations.M @ s.f(0.0, x, p)[N:])[iw])


@pytest.fixture(scope="module")
def system_gl():
    case, s = study.build(quick=True, gradient_load=True)
    return s


@pytest.mark.parametrize("p_s", [0.0, 915.0])
def test_first_mode_hardening_softening_vs_backbone(out, system_gl, p_s):
    """Step 3b, weakly forced (χ = 0.001) responses near the first mode at U = 3 m/s: the
    peak bends to Ω > ω1 at p_s = 0 (hardening) and to Ω < ω1 about the pre-deformed state
    at p_s = 915 Pa (softening), as the sign of the backbone coefficient
    κ = (9 a3 k − 10 a2²)/(24 k²) of the single-mode reduction predicts; κ recomputed here from
    the full System with u, v relaxed by Newton (the quadratic a2 of the pre-deformation
    beats the cubic a3 at 915 Pa)."""
    s = system_gl
    U = 3.0
    x_eq = np.zeros(s.n_states)
    x_eq[:s.n_states // 2] = _static_solve(s, U, p_s)
    p = s.params({"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0, "pressure.p_mean": p_s})
    ys = np.linspace(-1e-3, 1e-3, 21)      # the study fits on ±1e-3 m, 21 points
    R = [-_condensed_w11_force(s, x_eq, p, y) for y in ys]
    a3, a2, k, _ = np.polyfit(ys, R, 3)
    kappa = (9 * a3 * k - 10 * a2 ** 2) / (24 * k ** 2)
    bb = out["first_mode"]["backbone"][f"galerkin, U = 3, p_s = {p_s:g}"]
    # same grid, same fit: the two condensations agree to the Newton tolerances
    assert bb["kappa"] == pytest.approx(kappa, rel=1e-6)
    run = [r for r in out["first_mode"]["runs"] if r["potential"] == "galerkin"
           and r["p_s"] == p_s and r["chi"] == 0.001][0]
    shift = run["peak"]["Omega_over_omega1"] - 1.0
    assert np.sign(shift) == np.sign(kappa) and abs(shift) > 0.05
    # a jump (fold) on the bent side
    lps = [sp["Omega_over_omega1"] for sp in run["special"] if sp["kind"] == "LP"]
    assert lps and all(np.sign(x - 1.0) == np.sign(kappa) for x in lps)
    if p_s == 0.0:
        assert kappa > 0 and run["w11_static_over_h"] == 0.0
    else:
        assert kappa < 0 and run["w11_static_over_h"] < -1.5


def test_internal_resonance_spectral_lines(out):
    """Step 6 at U = 5 m/s, Ω/ω11 = 1.27 and 3.82: the responses are period 1 (section
    period 1), so their lines sit at integer multiples of Ω; the windowed-FFT line amplitudes
    equal the direct Fourier projection of the saved trajectory; no Ω/2 or Ω/3 lines; the
    odd harmonics dominate (the equations are odd in w up to the O(χ) flow modulation)."""
    from casfsi.dynamics import Trajectory
    ir = out["internal_resonance"]
    assert set(ir) == {"galerkin, 1.27", "galerkin, 3.82", "exact, 1.27", "exact, 3.82"}
    for key, res in ir.items():
        assert res["status"] == "ok" and res["strobe_period"] == 1, key
        tr = Trajectory.load(out["_dir"] / f"internal_resonance_{key.replace(', ', '_')}.npz")
        Om = res["Omega"]
        t = tr.t[:-1]
        for lab, d in res["modes"].items():
            y = tr[lab][:-1] / H
            for line in d["lines"]:
                r = line["omega_over_Omega"]
                assert abs(r - round(r)) < 1e-12, (key, lab, line)
                c = 2.0 * abs(np.mean(y * np.exp(-1j * round(r) * Om * t)))
                assert line["amplitude_over_h"] == pytest.approx(c, rel=1e-3, abs=1e-6)
            for frac in (0.5, 1.0 / 3.0):
                c = 2.0 * abs(np.mean(y * np.exp(-1j * frac * Om * t)))
                assert c < 1e-4 * d["max_abs_over_h"]
        c1, c2 = (2.0 * abs(np.mean(tr["w1,1"][:-1] / H * np.exp(-1j * k * Om * t)))
                  for k in (1, 2))
        assert c2 < 0.1 * c1


def test_slow_pulsation_quasi_static_response(out, system):
    """Step 7 (Ω = 0.01 ω11, gradient load on): below divergence the response is the
    quasi-static deflection under the gradient load W_II of physics.md §5.1, written here from its
    closed form Q_mn = (2a²bρ_f ŪχΩ/π²)(−1)^m/(mn) (n odd) × cos Ωt: at the lowest Ū, max |w1,1|
    over the period equals the static equilibrium of the System at U = Ū under the constant
    generalized force Q (plain Newton from the linear solution K⁻¹Q); and it grows with χ."""
    s = system
    N = s.n_states // 2
    M = s.equations.M
    W = [i for i, lab in enumerate(s.labels[:N]) if lab.startswith("w")]
    sl = out["slow_pulsation"]["galerkin"]
    Om = 0.01 * out["frequencies"]["omega11"]
    for sw in sl["sweeps"]:
        row = sw["rows"][0]
        U, chi = row["U"], sw["chi"]
        p = s.params({"flow.U": U, "flow.ratio": 0.0, "flow.Omega": 0.0})
        Q = np.zeros(N)
        for i in W:
            m, n = (int(v) for v in s.labels[i][1:].split(","))
            if n % 2 == 1:
                Q[i] = 2 * A ** 2 * B * RHO_F * U * chi * Om / math.pi ** 2 * (-1) ** m / (m * n)
        x = np.zeros(s.n_states)
        K = -M @ s.dfdx(0.0, x, p)[N:, :N]
        x[:N] = np.linalg.solve(K, Q)
        lin = abs(x[s.state_index("w1,1")]) / H
        for _ in range(30):
            F = M @ s.f(0.0, x, p)[N:] + Q
            x[:N] -= np.linalg.solve(M @ s.dfdx(0.0, x, p)[N:, :N], F)
        assert np.max(np.abs(M @ s.f(0.0, x, p)[N:] + Q)) < 1e-8
        w11 = abs(x[s.state_index("w1,1")]) / H
        # neglected: inertia (Ω/ω1)² ≈ 4e-4 (× the dynamic amplification), the damping lag
        # 2ζΩ/ω1 ≈ 2e-3 (second order at the peak), the U(t) modulation (U = Ū where |U̇|
        # is largest): assert 1 %; the cubic stiffening is visible (linear solution larger)
        assert row["max_abs_over_h"] == pytest.approx(w11, rel=1e-2)
        assert lin > 1.02 * w11
    lo, hi = sl["sweeps"][0]["rows"], sl["sweeps"][1]["rows"]
    assert sl["sweeps"][0]["chi"] < sl["sweeps"][1]["chi"]
    assert all(b["max_abs_over_h"] > a["max_abs_over_h"] for a, b in zip(lo, hi))
