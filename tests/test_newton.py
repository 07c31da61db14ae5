"""The package's one Newton (casfsi.continuation.newton) in its residual-test form, and the
callers moved onto it (issue 18): the static state of casfsi.analysis.modes and the single
shooting of casfsi.dynamics.lyapunov, each against an independent result (scipy.optimize.root,
MINPACK's hybrid method; the closed-form steady state and Floquet multipliers of a linear
oscillator)."""
import math

import numpy as np
import pytest
from scipy.optimize import root

from casfsi.continuation.newton import (dense_solver, joint_evaluation, newton_solve,
                                        sparse_lu)


def _F(z):
    """A circle and an exponential: x² + y² = 4, eˣ + y = 1 (two roots)."""
    x, y = z
    return np.array([x * x + y * y - 4.0, math.exp(x) + y - 1.0])


def _J(z):
    x, y = z
    return np.array([[2 * x, 2 * y], [math.exp(x), 1.0]])


def test_residual_test_finds_the_root_of_scipy_root():
    ref = root(_F, [-1.5, 0.5], jac=_J, tol=1e-14)
    assert ref.success
    res = newton_solve(_F, lambda z: dense_solver(_J(z)), [-1.5, 0.5], tol=1e-12,
                       max_iter=30, residual_norm=lambda F, z: float(np.linalg.norm(F)))
    assert res.converged and res.message == ""
    np.testing.assert_allclose(res.z, ref.x, rtol=1e-12)
    # the returned iterate is the one whose residual passed (no step after the test)
    assert np.linalg.norm(_F(res.z)) <= 1e-12
    assert res.factor is None


def test_residual_test_counts_updates_and_reports_failures():
    # the residual test reports the residual of the returned iterate itself
    resid = newton_solve(_F, lambda z: dense_solver(_J(z)), [-1.5, 0.5], tol=1e-13,
                         max_iter=30, residual_norm=lambda F, z: float(np.max(np.abs(F))))
    assert resid.converged and resid.residual <= 1e-13
    assert resid.residual == float(np.max(np.abs(_F(resid.z))))
    # from the same start the step test reaches the same root
    step = newton_solve(_F, lambda z: dense_solver(_J(z)), [-1.5, 0.5], tol=1e-13,
                        max_iter=30)
    np.testing.assert_allclose(resid.z, step.z, rtol=1e-13)
    # too few updates: not converged, the last iterate kept, the message names the count
    few = newton_solve(_F, lambda z: dense_solver(_J(z)), [-1.5, 0.5], tol=1e-13,
                       max_iter=1, residual_norm=lambda F, z: float(np.max(np.abs(F))))
    assert not few.converged and "in 1 iterations" in few.message
    # a singular Jacobian is a status naming the matrix, not an exception
    sing = newton_solve(_F, lambda z: dense_solver(np.zeros((2, 2))), [-1.5, 0.5], tol=1e-12,
                        max_iter=5, residual_norm=lambda F, z: float(np.max(np.abs(F))),
                        jacobian_name="M - I")
    assert not sing.converged and sing.message == "singular M - I"


def test_joint_evaluation_evaluates_once_per_iterate():
    import scipy.sparse as sp
    calls = []

    def evaluate(z):
        calls.append(np.array(z))
        return _F(z), sp.csc_matrix(_J(z))

    residual, factorize = joint_evaluation(evaluate, sparse_lu)
    res = newton_solve(residual, factorize, [-1.5, 0.5], tol=1e-12, ftol=math.inf, max_iter=30)
    assert res.converged
    np.testing.assert_allclose(res.z, root(_F, [-1.5, 0.5], jac=_J, tol=1e-14).x, rtol=1e-12)
    # one evaluation per factorised iterate: iterations + 1 of them, at distinct points
    assert len(calls) == res.iterations + 1
    assert all(not np.array_equal(a, b) for a, b in zip(calls, calls[1:]))


def test_shooting_finds_the_closed_form_orbit_and_multipliers_of_a_linear_oscillator():
    """x'' + 2ζω₀x' + ω₀²x = F cos Ωt: x = A cos(Ωt − φ), A = F/√((ω₀²−Ω²)² + (2ζω₀Ω)²),
    tan φ = 2ζω₀Ω/(ω₀²−Ω²); Floquet multipliers exp(λT), λ = −ζω₀ ± iω₀√(1−ζ²)."""
    from casfsi.dynamics import periodic_orbit_shooting
    from casfsi.dynamics.examples import linear_oscillator
    z, w0, F, Om = 0.1, 2.0, 0.5, 1.3
    s = linear_oscillator(zeta=z, omega0=w0, F=F, Omega=Om)
    A = F / math.hypot(w0 ** 2 - Om ** 2, 2 * z * w0 * Om)
    phi = math.atan2(2 * z * w0 * Om, w0 ** 2 - Om ** 2)
    x_ref = np.array([A * math.cos(phi), A * Om * math.sin(phi)])
    T = 2 * math.pi / Om
    lam = complex(-z * w0, w0 * math.sqrt(1 - z * z))
    mu_ref = np.exp(np.array([lam, lam.conjugate()]) * T)
    for k in (1, 2):
        orb = periodic_orbit_shooting(s, [0.0, 0.0], s.params(None), periods=k)
        assert orb.converged and orb.message == ""
        # linear map: one Newton update is exact up to the integration error, so the second
        # defect passes (two defects computed)
        assert orb.iterations == 2 and orb.residual <= 1e-8
        np.testing.assert_allclose(orb.x0, x_ref, rtol=1e-8, atol=1e-10)
        mu = orb.multipliers[np.argsort(orb.multipliers.imag)[::-1]]
        ref = mu_ref ** k
        np.testing.assert_allclose(mu, ref[np.argsort(ref.imag)[::-1]], rtol=1e-7, atol=1e-10)


def test_shooting_failure_keeps_the_last_tested_iterate():
    from casfsi.dynamics import periodic_orbit_shooting
    from casfsi.dynamics.examples import duffing
    s = duffing(zeta=0.05, F=0.1)
    bad = periodic_orbit_shooting(s, [0.1, 0.0], s.params(None), max_iter=2)
    assert not bad.converged and bad.iterations == 2
    assert bad.message == "no convergence in 2 iterations"
    # the reported defect is the one of the returned state (one more shot reproduces it)
    again = periodic_orbit_shooting(s, bad.x0, s.params(None), max_iter=1)
    assert again.residual == pytest.approx(bad.residual, rel=1e-9)
    np.testing.assert_allclose(again.multipliers, bad.multipliers, rtol=1e-9)


def test_static_state_is_the_root_of_scipy_root():
    """The pressurized plate's static state (continuation, then the shared Newton at s = 1):
    ∇Π(q) = 0 solved independently by MINPACK (hybrj) from a perturbed start."""
    from casfsi.analysis.modes import static_state, static_system
    from casfsi.model.from_case import system_from_case
    plate = system_from_case("plate-pulsatile", compile=False)
    st = static_system(plate)
    p = plate.params({"pressure.p_mean": 1500.0})
    a = static_state(plate, p, static=st)
    assert a.status == "converged"
    pv = np.concatenate([p, [1.0, 0.0]])
    ref = root(lambda q: st.f(0.0, q, pv), 0.98 * a.q, jac=lambda q: st.dfdx(0.0, q, pv),
               tol=1e-11)
    assert ref.success, ref.message
    assert np.linalg.norm(st.f(0.0, ref.x, pv)) <= 1e-9 * 1500.0
    np.testing.assert_allclose(a.q, ref.x, rtol=1e-7, atol=1e-10 * np.abs(a.q).max())
    assert np.abs(a.q).max() > 1e-3                     # a nonlinear state (|w| ~ h = 2 mm)
