"""Condensed collocation linear algebra (interval blocks eliminated, mesh-point system solved).

Independent references: a dense numpy solve and slogdet of the full bordered Jacobian; the
global sparse LU route (``linear_solver="sparse"``); the dense per-interval Floquet route
(:func:`floquet.multipliers` on the dense blocks); CVODES variational equations
(:func:`floquet.monodromy_by_integration`); the closed-form radial multiplier exp(−2μT) of the
Hopf normal form.
"""
import casadi as ca
import numpy as np
import pytest

from casfsi import System
from casfsi.continuation import bordered, floquet
from casfsi.continuation.collocation import PeriodicProblem, newton
from problems import mesh_system_case
from studies.benchmarks._common import chain, oscillator


@pytest.fixture(scope="module")
def chain3():
    """Three coupled Duffing oscillators, forced (6 states, ∂f/∂x dense enough to condense)."""
    return chain(3, F=0.3, alpha=1.0)


@pytest.fixture(scope="module")
def hopf():
    """Hopf normal form (x, y) with a damped linear mode z: r' = μr − r³, z' = −z + x y²."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 1)
    r2 = x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(p[0] * x[0] - x[1] - x[0] * r2, x[0] + p[0] * x[1] - x[1] * r2,
                   -x[2] + x[0] * x[1] ** 2)
    return System.from_expr(f, x, p, param_names=["mu"], defaults=[0.25],
                            labels=["x", "y", "z"], name="hopf_nf_z")


def hopf_orbit(prob, mu=0.25):
    """Newton-converged orbit of the Hopf normal form (r = √μ, T = 2π) on ``prob``."""
    tau = prob.node_times()
    r = np.sqrt(mu)
    X = np.column_stack([r * np.cos(2 * np.pi * tau), r * np.sin(2 * np.pi * tau),
                         np.zeros_like(tau)])
    u = np.append(X.ravel(), 2 * np.pi)
    prob.set_reference(u)
    u, ok, _ = newton(prob, u, mu)
    assert ok
    return u


def check_bordered(prob, u, lam, seed=0):
    """The condensed factor solves the bordered system as a dense solve does, with its det."""
    Fu, Fl = prob.jacobian(u, lam)
    assert hasattr(Fu, "factor_bordered")
    rng = np.random.default_rng(seed)
    row = rng.standard_normal(prob.n + 1)
    fac = bordered.factorize(Fu, Fl, row)
    assert isinstance(fac.lu, type(fac.lu)) and type(fac.lu).__name__ == "CondensedLU"
    A = bordered.bordered_matrix(Fu, Fl, row).toarray()
    b = rng.standard_normal(prob.n + 1)
    scale = np.linalg.norm(A, np.inf) * np.linalg.norm(np.linalg.solve(A, b), np.inf)
    np.testing.assert_allclose(fac.solve(b), np.linalg.solve(A, b), atol=1e-11 * scale)
    B = rng.standard_normal((prob.n + 1, 3))
    np.testing.assert_allclose(A @ fac.solve(B), B, atol=1e-11 * scale)
    np.testing.assert_allclose(A.T @ fac.lu.solve(b, trans="T"), b, atol=1e-11 * scale)
    sign, logdet = np.linalg.slogdet(A)
    assert fac.sign == sign
    assert fac.logdet == pytest.approx(logdet, rel=1e-12, abs=1e-9)


def test_condensed_bordered_solve_and_determinant_forced(chain3):
    prob = PeriodicProblem(chain3, "Omega", ntst=12, ncol=4, linear_solver="condensed")
    u, ok, _ = newton(prob, np.zeros(prob.n), 1.1)
    assert ok
    check_bordered(prob, u, 1.1)
    check_bordered(prob, 0.1 * np.ones(prob.n), 1.1, seed=1)  # off the orbit too


def test_condensed_bordered_solve_and_determinant_autonomous(hopf):
    prob = PeriodicProblem(hopf, "mu", ntst=10, ncol=3, linear_solver="condensed")
    u = hopf_orbit(prob)
    check_bordered(prob, u, 0.25)


def test_condensed_newton_equals_sparse_newton(chain3):
    out = []
    for solver in ("sparse", "condensed"):
        prob = PeriodicProblem(chain3, "Omega", ntst=12, ncol=4, linear_solver=solver)
        u, ok, it = newton(prob, np.zeros(prob.n), 1.1)
        assert ok
        out.append((u, it))
    assert out[0][1] == out[1][1]
    np.testing.assert_allclose(out[1][0], out[0][0], atol=1e-12)


def test_condensed_multipliers_match_dense_route_and_cvodes():
    """Forced Duffing on its resonant orbit: multipliers from the condensation equal the dense
    per-interval route (same LU arithmetic) and the CVODES monodromy."""
    s = oscillator("duffing", zeta=0.05, alpha=1.0, F=0.2, Omega=1.3)
    prob = PeriodicProblem(s, "Omega", ntst=40, ncol=4, linear_solver="condensed")
    u, ok, _ = newton(prob, prob.harmonic_guess(1.3, {"x": 0.5}), 1.3)
    assert ok
    mu, info = prob.multipliers(u, 1.3)
    mu_dense, _ = floquet.multipliers(prob.blocks(u, 1.3), prob.nx)
    np.testing.assert_allclose(mu, mu_dense, rtol=0, atol=1e-12)
    Phi, xT = floquet.monodromy_by_integration(s, prob.states(u)[0], prob.params(1.3),
                                               2 * np.pi / 1.3)
    mu_cv = np.linalg.eigvals(Phi)
    assert max(np.min(np.abs(mu_cv - m)) for m in mu) < 1e-8
    assert "error_bound" in info


def test_condensed_multipliers_autonomous_closed_form(hopf):
    """Radial multiplier exp(−2μT) = e^{−π}, trivial 1, the z mode e^{−T} (orbit has z ≠ 0 but
    its linearisation in z is −z): against the closed forms and CVODES."""
    prob = PeriodicProblem(hopf, "mu", ntst=20, ncol=4, linear_solver="condensed")
    u = hopf_orbit(prob)
    mu, _ = prob.multipliers(u, 0.25)
    exact = np.sort([1.0, np.exp(-np.pi), np.exp(-2 * np.pi)])
    np.testing.assert_allclose(np.sort(mu.real), exact, atol=1e-9)
    Phi, _ = floquet.monodromy_by_integration(hopf, prob.states(u)[0], prob.params(0.25),
                                              float(u[-1]))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(Phi).real), exact, atol=1e-9)


def test_condensed_continuation_reproduces_the_sparse_branch():
    """Duffing frequency response across both folds: the same points, folds and multipliers
    from the condensed and the global sparse linear algebra (rounding-level differences)."""
    from casfsi.continuation import ContinuationSettings, PointKind, continue_branch
    s = oscillator("duffing", zeta=0.05, alpha=1.0, F=0.1, Omega=1.0)
    sett = ContinuationSettings(ds=0.02, ds_max=0.05, lam_min=1.1, lam_max=1.3,
                                detect={"LP", "PD"}, progress=False, locate_tol=1e-10)
    res = {}
    for solver in ("sparse", "condensed"):
        prob = PeriodicProblem(s, "Omega", ntst=12, ncol=4, linear_solver=solver)
        u0, ok, _ = newton(prob, prob.harmonic_guess(1.1, {"x": 0.2}), 1.1)
        assert ok
        res[solver] = continue_branch(prob, u0, 1.1, sett)
    a, b = res["sparse"], res["condensed"]
    assert a.status == b.status == "left_range"
    assert len(a.points) == len(b.points)
    np.testing.assert_allclose([p.lam for p in b.points], [p.lam for p in a.points],
                               rtol=1e-9)
    fa = [sp.point.lam for sp in a.special if sp.kind is PointKind.LP]
    fb = [sp.point.lam for sp in b.special if sp.kind is PointKind.LP]
    assert len(fa) == 2
    np.testing.assert_allclose(fb, fa, rtol=1e-9)
    for pa, pb in zip(a.points, b.points):
        np.testing.assert_allclose(pb.stability.values, pa.stability.values, atol=1e-9)


def test_multipliers_from_the_corrector_condensation(chain3):
    """floquet_from="corrector" reads the multipliers of the last Newton iterate (AUTO-07p's
    choice): off from the converged point's by the last Newton step only."""
    from casfsi.continuation import ContinuationSettings, continue_branch
    sett = ContinuationSettings(ds=0.01, ds_max=0.02, max_steps=4, progress=False)
    mus = {}
    for where in ("point", "corrector"):
        prob = PeriodicProblem(chain3, "Omega", ntst=12, ncol=4, linear_solver="condensed",
                               floquet_from=where)
        u0, ok, _ = newton(prob, np.zeros(prob.n), 1.1)
        br = continue_branch(prob, u0, 1.1, sett)
        mus[where] = np.array([p.stability.values for p in br.points])
    np.testing.assert_allclose(mus["corrector"], mus["point"], atol=1e-8)


def test_bad_linear_solver_raises(chain3):
    with pytest.raises(ValueError, match="linear_solver"):
        PeriodicProblem(chain3, "Omega", ntst=4, linear_solver="dense")
    with pytest.raises(ValueError, match="floquet_from"):
        PeriodicProblem(chain3, "Omega", ntst=4, floquet_from="end")


@pytest.mark.parametrize("N,growth", [(13, 0.5), (16, 3.0)])
def test_mesh_system_against_dense_solve(N, growth):
    """Pairwise elimination of the mesh-point system: solution and det equal a dense numpy
    solve, also with transfer matrices growing like 3^j (where single shooting, the product,
    loses all accuracy)."""
    from casfsi.continuation.collocation import MeshSystem
    n, ne, k = 4, 2, 3
    blocks, S, rng = mesh_system_case(N, n, ne, growth, N)
    b = rng.standard_normal((S.shape[0], k))
    ms = MeshSystem(*blocks)
    x, e = ms.solve(b[:n], b[n:(N + 1) * n].reshape(N, n, k), b[-ne:])
    sol = np.concatenate([x.reshape(-1, k), e])
    ref = np.linalg.solve(S, b)
    np.testing.assert_allclose(sol, ref, atol=1e-10 * np.max(np.abs(ref)))
    sign, logdet = np.linalg.slogdet(S)
    assert ms.sign == sign
    assert ms.logdet == pytest.approx(logdet, rel=1e-12)


@pytest.mark.parametrize("ntst", [16, 20])
def test_halved_mesh_estimate_bounds_the_multiplier_error(ntst):
    """refine_multipliers="halved": the estimate from the orbit re-solved on every other mesh
    point is above the true error (against CVODES) and within a factor 100 of it."""
    from casfsi.continuation.branch import BranchPoint, PointKind
    s = oscillator("duffing", zeta=0.05, alpha=1.0, F=0.2, Omega=1.3)
    prob = PeriodicProblem(s, "Omega", ntst=ntst, ncol=4, refine_multipliers="halved")
    u, ok, _ = newton(prob, prob.harmonic_guess(1.3, {"x": 0.5}), 1.3)
    assert ok
    pt = BranchPoint(u=u, lam=1.3, tangent=np.append(np.zeros(prob.n), 1.0),
                     stability=prob.stability(u, 1.3))
    data = prob.special_data(PointKind.LP, pt)
    assert data["multiplier_error_mesh"] == "halved" and "multipliers_refined" not in data
    Phi, _ = floquet.monodromy_by_integration(s, prob.states(u)[0], prob.params(1.3),
                                              2 * np.pi / 1.3)
    true = max(np.min(np.abs(np.linalg.eigvals(Phi) - m)) for m in data["multipliers"])
    assert true <= data["multiplier_error"] <= 100 * true


def test_threaded_interval_kernels_equal_serial(chain3):
    probs = [PeriodicProblem(chain3, "Omega", ntst=8, ncol=4, threads=t) for t in (1, 2)]
    u = 0.1 * np.sin(np.arange(probs[0].n))
    (J1, l1), (J2, l2) = (p.jacobian(u, 1.1) for p in probs)
    np.testing.assert_array_equal(probs[1].residual(u, 1.1), probs[0].residual(u, 1.1))
    np.testing.assert_array_equal(J2.toarray(), J1.toarray())
    np.testing.assert_array_equal(l2, l1)


def test_pd_eigenfunction_from_the_condensation(chain3):
    """The PD eigenfunction from the condensation's interval solves equals the one from the
    dense per-interval solves (same propagation, independent solve of the blocks)."""
    prob = PeriodicProblem(chain3, "Omega", ntst=12, ncol=4, linear_solver="condensed")
    u, ok, _ = newton(prob, np.zeros(prob.n), 1.1)
    cond = prob._condensation(prob._evaluate(u, 1.1))
    phi, m = floquet.eigenfunction(None, prob.nx, -1.0, Y=-cond.V)
    phi_d, m_d = floquet.eigenfunction(prob.blocks(u, 1.1), prob.nx, -1.0)
    assert m == pytest.approx(m_d, abs=1e-12)
    # an eigenvector is defined up to sign (and, for a complex μ, a phase): compare |·|
    np.testing.assert_allclose(np.abs(phi), np.abs(phi_d), atol=1e-9)


def test_second_order_elimination_equals_the_full_block_lu():
    """A 20-mass chain (40 states, blocks of 160 rows): the kinematic rows q' = v are
    detected and eliminated first; V, the solves and det equal the full-block LU's."""
    from casfsi.continuation.collocation import Condensation
    s = chain(20, F=0.3, compile=False)
    prob = PeriodicProblem(s, "Omega", ntst=6, ncol=4, linear_solver="condensed", compile=False)
    u = 0.05 * np.cos(np.arange(prob.n))
    blocks = prob.blocks(u, 1.1)
    so, full = Condensation(blocks, prob.nx, prob.basis), Condensation(blocks, prob.nx)
    assert so.second_order and not full.second_order
    np.testing.assert_allclose(so.V, full.V, atol=1e-11 * np.max(np.abs(full.V)))
    b = np.random.default_rng(0).standard_normal((prob.ntst, blocks.shape[1], 2))
    np.testing.assert_allclose(so.solve_intervals(b), full.solve_intervals(b), rtol=1e-10,
                               atol=1e-11)
    assert so.sign == full.sign
    assert so.logdet == pytest.approx(full.logdet, rel=1e-12)
    # not a second-order pattern (velocities scaled): the full LU is used
    blocks2 = blocks.copy()
    blocks2[:, 0, :] *= 1.5
    assert not Condensation(blocks2, prob.nx, prob.basis).second_order
