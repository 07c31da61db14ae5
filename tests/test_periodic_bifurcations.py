"""Bifurcations of periodic orbits: folds, branch points, period doubling, Hopf starts.

Each located point is compared with something sharing no code with the collocation: a
harmonic-balance solution, Floquet theory by scipy's solve_ivp, a closed-form normal form,
or the same computation on a finer mesh.
"""
import dataclasses

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from casfsi import System
from casfsi.continuation.branch import PointKind
from casfsi.continuation.collocation import PeriodicProblem
from casfsi.continuation.core import ContinuationSettings, continue_branch
from casfsi.continuation.floquet import monodromy_by_integration
from casfsi.continuation.periodic import (frequency_response, live_problem, start_from_hopf,
                                          switch, switch_period_doubling)
from studies.benchmarks._common import oscillator

SETTINGS = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=600, newton_tol=1e-10,
                                locate_tol=1e-11)


def duffing_folds(zeta, alpha, F, ntst, om=(0.5, 2.0)):
    s = oscillator("duffing", zeta=zeta, alpha=alpha, F=F)
    fr = frequency_response(s, om[0], om[1], ntst=ntst, ncol=4, settings=SETTINGS)
    assert fr.branch.status == "left_range", fr.branch.message
    return sorted(sp.point.lam for sp in fr.branch.special if sp.kind is PointKind.LP), fr


def test_duffing_fold_self_convergence():
    f20, _ = duffing_folds(0.05, 1.0, 0.1, 20)
    f40, fr = duffing_folds(0.05, 1.0, 0.1, 40)
    assert len(f20) == len(f40) == 2
    # collocation error ~ h^8: ntst 20 -> 40 changes the fold Ω by < 1e-8 relative
    np.testing.assert_allclose(f20, f40, rtol=1e-8)
    # at a fold of a forced orbit one multiplier is +1 (to location and mesh accuracy)
    for sp in fr.branch.special:
        if sp.kind is PointKind.LP:
            mu = np.asarray(sp.data["multipliers"])
            assert np.min(np.abs(mu - 1.0)) < 1e-6
            assert sp.data["multiplier_error"] < 1e-8  # ntst 40 vs 80


def harmonic_balance_fold(zeta, alpha, F, guess):
    """First-order harmonic balance x = a cos(Ωt − φ): fold (a, Ω) of
    G(a, Ω) = a²[(1 − Ω² + ¾αa²)² + (2ζΩ)²] − F² = 0 with ∂G/∂a = 0."""
    def G(a, om):
        return a ** 2 * ((1 - om ** 2 + 0.75 * alpha * a ** 2) ** 2 + (2 * zeta * om) ** 2) - F ** 2

    def dG_da(a, om):
        d = 1 - om ** 2 + 0.75 * alpha * a ** 2
        return 2 * a * (d ** 2 + (2 * zeta * om) ** 2) + a ** 2 * 2 * d * 1.5 * alpha * a

    def eqs(z):
        a, om = z
        return [G(a, om) / F ** 2, dG_da(a, om) * a / F ** 2]
    sol, info, ok, msg = fsolve(eqs, guess, full_output=True, xtol=1e-12)
    assert np.max(np.abs(eqs(sol))) < 1e-9, msg
    return sol


def test_duffing_folds_against_harmonic_balance_weak_limit():
    """Weakly nonlinear limit: the first-order harmonic balance neglects the third harmonic,
    which shifts the fold frequency by O((αa²)²); the collocation folds must approach the
    HB folds with exactly that rate."""
    errors, amps = [], []
    for zeta, F in [(0.001, 2e-4), (0.0005, 8e-5)]:
        folds, fr = duffing_folds(zeta, 1.0, F, 40, om=(0.98, 1.02))
        assert len(folds) == 2
        lp = [sp for sp in fr.branch.special if sp.kind is PointKind.LP]
        a_up = max(sp.point.record["amplitude"]["x"] for sp in lp)
        a_lo = min(sp.point.record["amplitude"]["x"] for sp in lp)
        up = harmonic_balance_fold(zeta, 1.0, F, [F / (2 * zeta), 1.0 + 0.375 * a_up ** 2])
        lo = harmonic_balance_fold(zeta, 1.0, F, [a_lo, folds[0]])
        # αa² ≤ 0.01: HB error in Ω ≲ 0.1 (αa²)² = 1e-5 relative; assert 3e-6 (measured 1e-6)
        np.testing.assert_allclose(folds, [lo[1], up[1]], rtol=3e-6)
        assert up[0] == pytest.approx(a_up, rel=1e-3)  # HB amplitude: O(αa²/32) ≈ 3e-4
        errors.append(abs(folds[1] / up[1] - 1))
        amps.append(a_up)
    # the discrepancy is the HB truncation, not noise: it scales as a⁴ (within 20 %)
    assert errors[0] / errors[1] == pytest.approx((amps[0] / amps[1]) ** 4, rel=0.2)


def mathieu_multipliers(om, eps, zeta):
    T = 2 * np.pi / om

    def rhs(t, y):
        X = y.reshape(2, 2)
        A = np.array([[0.0, 1.0], [-(1 + eps * np.cos(om * t)), -2 * zeta]])
        return (A @ X).ravel()
    sol = solve_ivp(rhs, (0, T), np.eye(2).ravel(), rtol=1e-12, atol=1e-13, method="DOP853")
    return np.linalg.eigvals(sol.y[:, -1].reshape(2, 2))


def crossing(value, om_lo, om_hi, eps, zeta):
    """Ω in [om_lo, om_hi] where a real multiplier equals ``value`` (independent Floquet)."""
    def g(om):
        mu = mathieu_multipliers(om, eps, zeta)
        real = mu[np.abs(mu.imag) < 1e-9].real
        return np.prod(real - value) if real.size == 2 else 1.0
    return brentq(g, om_lo, om_hi, xtol=1e-13)


@pytest.fixture(scope="module")
def mathieu_branch():
    s = oscillator("mathieu_duffing", zeta=0.05, alpha=1.0, F=0.0, eps=0.8)
    prob = PeriodicProblem(s, "Omega", 40, 4)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=400, lam_min=0.7, lam_max=2.6,
                              locate_tol=1e-11)
    br = continue_branch(prob, np.zeros(prob.n), 0.7, st)
    return s, prob, br


def test_mathieu_trivial_orbit_pd_and_bp_against_floquet_theory(mathieu_branch):
    s, prob, br = mathieu_branch
    assert br.status == "left_range", br.message
    pd = sorted(sp.point.lam for sp in br.special if sp.kind is PointKind.PD)
    bp = sorted(sp.point.lam for sp in br.special if sp.kind is PointKind.BP)
    ref_pd = [crossing(-1.0, 1.5, 1.65, 0.8, 0.05), crossing(-1.0, 2.3, 2.5, 0.8, 0.05)]
    ref_bp = [crossing(1.0, 0.8, 0.92, 0.8, 0.05), crossing(1.0, 0.98, 1.1, 0.8, 0.05)]
    # multipliers accurate to ~1e-10 (ntst 40) and dμ/dΩ = O(1): Ω to ~1e-9; assert 1e-7
    np.testing.assert_allclose(pd, ref_pd, atol=1e-7)
    np.testing.assert_allclose(bp, ref_bp, atol=1e-7)


def test_pd_switching_gives_period_two_orbit(mathieu_branch):
    s, prob, br = mathieu_branch
    pd = [sp for sp in br.special if sp.kind is PointKind.PD][0]
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=15, newton_tol=1e-10)
    new = switch_period_doubling(br, pd, st, problem=prob)
    assert new.status in ("max_steps", "left_range"), new.message
    prob2 = live_problem(new)  # the live doubled problem
    assert prob2.k == 2 and prob2.ntst == 2 * prob.ntst
    last = new.points[-1]
    X = prob2.states(last.u)
    assert np.max(np.abs(X)) > 1e-2  # left the trivial orbit
    # independent check: integrating the orbit over 2T returns to x(0) (period two) but
    # not after T; CVODES at 1e-12 and collocation at h^8: assert 1e-7
    T = 2 * np.pi / last.lam
    _, x2T = monodromy_by_integration(s, X[0], prob2.params(last.lam), 2 * T)
    _, xT = monodromy_by_integration(s, X[0], prob2.params(last.lam), T)
    np.testing.assert_allclose(x2T, X[0], atol=1e-7)
    assert np.max(np.abs(xT - X[0])) > 1e-3
    assert new.points[0].lam == pytest.approx(pd.point.lam, abs=1e-3)


def two_mode_system():
    """Two identical Duffing modes with cubic coupling β x1 x2², forcing on mode 1.
    x2 = 0 is invariant (x2 → −x2 symmetry); the single-mode orbit loses stability to a
    coupled one at a symmetry-breaking branch point."""
    x, t, p = ca.SX.sym("x", 4), ca.SX.sym("t"), ca.SX.sym("p", 4)
    z, b, F, om = p[0], p[1], p[2], p[3]
    x1, x2, v1, v2 = x[0], x[1], x[2], x[3]
    f = ca.vertcat(v1, v2,
                   -2 * z * v1 - x1 - x1 ** 3 - b * x1 * x2 ** 2 + F * ca.cos(om * t),
                   -2 * z * v2 - x2 - x2 ** 3 - b * x2 * x1 ** 2)
    return System.from_expr(f, x, p, t, param_names=["zeta", "beta", "F", "Omega"],
                            defaults=[0.05, 3.0, 0.1, 0.6],
                            labels=["x1", "x2", "v1", "v2"], forcing_parameter="Omega",
                            name="two_mode")


def test_symmetry_breaking_bp_and_switching():
    s = two_mode_system()
    fr = frequency_response(s, 0.6, 1.6, ntst=30, ncol=4,
                            settings=ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=800,
                                                          newton_tol=1e-10))
    br = fr.branch
    bps = [sp for sp in br.special if sp.kind is PointKind.BP]
    assert bps, [sp.kind for sp in br.special]
    bp = bps[0]
    # at the BP a multiplier is +1 (the x2 mode's) while the branch keeps x2 = 0
    mu = np.asarray(bp.data["multipliers"])
    assert np.min(np.abs(mu - 1.0)) < 1e-6
    assert bp.point.record["amplitude"]["x2"] < 1e-10
    st = ContinuationSettings(ds=0.02, ds_max=0.05, max_steps=20, newton_tol=1e-10)
    new = switch(br, bp, st, problem=fr.problem)
    assert len(new.points) > 5, new.message
    amp2 = [p.record["amplitude"]["x2"] for p in new.points[1:]]
    assert max(amp2) > 1e-2  # the coupled branch: x2 ≠ 0
    # independent check of a coupled orbit: periodic under CVODES integration
    last = new.points[-1]
    X = fr.problem.states(last.u)
    _, xT = monodromy_by_integration(s, X[0], fr.problem.params(last.lam), 2 * np.pi / last.lam)
    np.testing.assert_allclose(xT, X[0], atol=1e-7)


def test_hopf_normal_form_orbits_from_hb_start():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(mu * x[0] - x[1] - x[0] * r2, x[0] + mu * x[1] - x[1] * r2)
    s = System.from_expr(f, x, p, param_names=["mu"], defaults=[0.0], labels=["x", "y"],
                         name="hopf_nf")
    # HB at μ = 0: ω = 1, eigenvector (1, −i) of [[0, −1], [1, 0]]
    prob, u0, lam0, tangent = start_from_hopf(s, "mu", 0.0, [0.0, 0.0], 1.0, [1.0, -1j],
                                              amplitude=1e-3, ntst=20, ncol=4)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=200, lam_max=0.5,
                              newton_tol=1e-10)
    br = continue_branch(prob, u0, lam0, st, tangent=tangent)
    assert br.status == "left_range", br.message
    checked = 0
    for pt in br.points[1:]:
        if pt.lam <= 1e-4:
            continue
        # closed form: circle of radius √μ, period 2π; collocation of a pure harmonic at
        # ntst 20, ncol 4: ~1e-10; assert 1e-8
        assert pt.record["amplitude"]["x"] == pytest.approx(np.sqrt(pt.lam), rel=1e-8)
        assert pt.u[-1] == pytest.approx(2 * np.pi, rel=1e-8)
        # trivial multiplier 1 self-check and the other one exp(−2μT) (radial decay −2μ)
        mu_ = np.sort(np.abs(pt.stability.values))
        assert mu_[0] == pytest.approx(np.exp(-2 * pt.lam * 2 * np.pi), rel=1e-6)
        assert not pt.stability.warnings
        checked += 1
    assert checked > 5


def test_periodic_branch_from_equilibrium_hb_point():
    """Equilibrium branch → HB special point (equilibria.py) → periodic branch: the start
    uses only the HB point's data (ω, eigenvector); the orbits are the normal form's circles."""
    from casfsi.continuation.equilibria import EquilibriumProblem
    from casfsi.continuation.periodic import hopf_start_from_point
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    mu, r2 = p[0], x[0] ** 2 + x[1] ** 2
    # ω = 2 and a rotated frame, so that the eigenvector is not trivial
    f = ca.vertcat(mu * x[0] - 2 * x[1] - x[0] * r2, 2 * x[0] + mu * x[1] - x[1] * r2)
    s = System.from_expr(f, x, p, param_names=["mu"], defaults=[-0.2], labels=["x", "y"],
                         name="hopf_nf2")
    eq = continue_branch(EquilibriumProblem(s, "mu"), [0.0, 0.0], -0.2,
                         ContinuationSettings(ds=0.05, ds_max=0.1, max_steps=50, lam_max=0.2))
    hbs = [sp for sp in eq.special if sp.kind is PointKind.HB]
    assert len(hbs) == 1 and abs(hbs[0].point.lam) < 1e-9
    prob, u0, lam0, tangent = hopf_start_from_point(s, hbs[0], param="mu", ntst=20)
    br = continue_branch(prob, u0, lam0, ContinuationSettings(ds=0.01, ds_max=0.05,
                                                              max_steps=100, lam_max=0.3),
                         tangent=tangent)
    assert br.status == "left_range", br.message
    last = br.points[-2]
    # closed form: radius √μ, period 2π/ω = π (collocation of a harmonic: ~1e-10; 1e-8)
    assert last.record["amplitude"]["x"] == pytest.approx(np.sqrt(last.lam), rel=1e-8)
    assert last.u[-1] == pytest.approx(np.pi, rel=1e-8)


def test_autonomous_orbits_reproduce_forced_pd_point():
    """The forced twin-well oscillator made autonomous by an appended attracting oscillator
    (u, w) → (cos Ωt, −sin Ωt): free period, phase condition, trivial multiplier. Its PD point
    must equal the forced computation's (a different discretised problem, same orbits)."""
    z = 0.05
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 2)
    F, om = p[0], p[1]
    q, v, c, w = x[0], x[1], x[2], x[3]
    r2 = c ** 2 + w ** 2
    f = ca.vertcat(v, -2 * z * v + q - q ** 3 + F * c,
                   c + om * w - c * r2, -om * c + w - w * r2)
    s_aut = System.from_expr(f, x, p, param_names=["F", "Omega"], defaults=[0.1, 1.6],
                             labels=["x", "v", "c", "s"], name="twin_well_aut")
    s_for = oscillator("twin_well", zeta=z, F=0.1)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=300, lam_min=1.0, lam_max=1.6,
                              direction=-1, locate_tol=1e-11)
    fr = frequency_response(s_for, 1.6, 1.0, x_rest=[1.0, 0.0], ntst=30, settings=st)
    pd_forced = [sp.point.lam for sp in fr.branch.special if sp.kind is PointKind.PD]
    # autonomous start: the forced orbit at Ω = 1.6 plus the oscillator's exact circle
    u_for = fr.branch.points[0].u
    prob = PeriodicProblem(s_aut, "Omega", 30, 4)
    tau = prob.node_times()
    X = np.column_stack([fr.problem.states(u_for), np.cos(2 * np.pi * tau),
                         -np.sin(2 * np.pi * tau)])
    u0 = np.append(X.ravel(), 2 * np.pi / 1.6)
    prob.set_reference(u0)
    br = continue_branch(prob, u0, 1.6, st)
    pd_aut = [sp.point.lam for sp in br.special if sp.kind is PointKind.PD]
    assert len(pd_forced) == 1 and len(pd_aut) == 1, (pd_forced, pd_aut)
    # same orbits, both resolved to ~h^8 with ntst 30: PD Ω to 1e-8 relative
    assert pd_aut[0] == pytest.approx(pd_forced[0], rel=1e-8)
    for pt in br.points[1:]:
        assert pt.u[-1] == pytest.approx(2 * np.pi / pt.lam, rel=1e-9)   # T = 2π/Ω
        # trivial μ = 1 (a neutral-multiplier note at the PD point itself is not a doubt)
        assert not [w for w in pt.stability.warnings if "neutral" not in w]
    # switching at the autonomous PD: the free period doubles, the orbit is not T/2-periodic
    pd = [sp for sp in br.special if sp.kind is PointKind.PD][0]
    new = switch_period_doubling(br, pd, dataclasses.replace(st, max_steps=8), problem=prob)
    prob2 = live_problem(new)
    last = new.points[-1]
    assert last.u[-1] == pytest.approx(2 * 2 * np.pi / last.lam, rel=1e-9)
    X2 = prob2.states(last.u)
    half = prob2.evaluate_orbit(last.u, np.mod(prob2.node_times() + 0.5, 1.0))
    assert np.max(np.abs(half[:, 0] - X2[:, 0])) > 1e-3


def scaled_mathieu_duffing(s_x):
    """The Mathieu–Duffing oscillator of the fixture in state units s_x times smaller
    (x = s_x y): x'' + 2ζx' + (1 + ε cos Ωt) x + (α/s_x²) x³ = 0, meta state_scale = s_x, as
    a plate's displacements in metres against its thickness."""
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 4)
    z, a, e, om = p[0], p[1], p[2], p[3]
    acc = -2 * z * x[1] - (1 + e * ca.cos(om * t)) * x[0] - a / s_x ** 2 * x[0] ** 3
    return System.from_expr(ca.vertcat(x[1], acc), x, p, t,
                            param_names=["zeta", "alpha", "eps", "Omega"],
                            defaults=[0.05, 1.0, 0.8, 1.4], labels=["x", "v"],
                            forcing_parameter="Omega", name="mathieu_scaled",
                            meta={"state_scale": s_x}, compile=False)


def test_pd_start_is_relative_to_the_orbit_and_state_scale(mathieu_branch):
    from casfsi.continuation.periodic import period_doubled_start, state_scale
    s, prob, br = mathieu_branch
    pd = [sp for sp in br.special if sp.kind is PointKind.PD][0]
    # trivial orbit: δ = 0.01 · max(0, state scale 1) exactly
    _, u0, _ = period_doubled_start(prob, pd.point.u, pd.point.lam)
    assert np.max(np.abs(u0)) == pytest.approx(0.01, rel=1e-14)
    # a non-trivial orbit (the Duffing response): δ = 0.01 · max|x| of its nodes
    duff = oscillator("duffing", F=0.3, Omega=1.2, compile=False)
    p2 = PeriodicProblem(duff, "Omega", 10, 4, compile=False)
    from casfsi.continuation.collocation import newton
    u, ok, _ = newton(p2, p2.harmonic_guess(1.2, {"x": 0.5}), 1.2)
    X = p2.states(u)
    _, u0, _ = period_doubled_start(p2, u, 1.2, eigenvector=np.ones(p2.nX))
    dX = u0.reshape(-1, 2) - np.vstack([X[:-1], X])
    assert ok and np.max(np.abs(X)) > 1.0
    assert np.max(np.abs(dX)) == pytest.approx(0.01 * np.max(np.abs(X)), rel=1e-12)
    assert state_scale(scaled_mathieu_duffing(2e-3)) == 2e-3
    with pytest.raises(ValueError, match="amplitude must be > 0"):
        period_doubled_start(prob, pd.point.u, pd.point.lam, amplitude=0.0)


def test_pd_switching_in_small_state_units():
    """The fixture's PD switch in units 500x smaller (state scale 2e-3, a plate thickness in
    m): the default start (0.01 state scales) reaches the period-2 branch; it is the
    unscaled one times s_x, and CVODES confirms period two."""
    s_x = 2e-3
    sys_ = scaled_mathieu_duffing(s_x)
    prob = PeriodicProblem(sys_, "Omega", 40, 4, compile=False)
    st = ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=100, lam_min=1.4, lam_max=1.7,
                              locate_tol=1e-11)
    br = continue_branch(prob, np.zeros(prob.n), 1.4, st)
    pd = [sp for sp in br.special if sp.kind is PointKind.PD][0]
    new = switch_period_doubling(br, pd, dataclasses.replace(st, max_steps=15,
                                                             newton_tol=1e-10), problem=prob)
    assert new.status in ("max_steps", "left_range"), new.message
    prob2, last = live_problem(new), new.points[-1]
    X = prob2.states(last.u)
    assert np.max(np.abs(X[:, 0])) > 0.05 * s_x   # left the trivial orbit (start: 0.01 s_x)
    # independent check: x(2T) = x(0) but x(T) ≠ x(0) (CVODES 1e-10 relative, state ~1e-3:
    # absolute 1e-10 on a 2e-3 scale; assert 1e-9)
    T = 2 * np.pi / last.lam
    _, x2T = monodromy_by_integration(sys_, X[0], prob2.params(last.lam), 2 * T, tol=1e-12)
    _, xT = monodromy_by_integration(sys_, X[0], prob2.params(last.lam), T, tol=1e-12)
    np.testing.assert_allclose(x2T, X[0], atol=1e-9)
    assert np.max(np.abs(xT - X[0])) > 1e-3 * s_x
