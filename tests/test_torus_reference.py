"""TorusProblem.set_reference and the cached evaluation (casfsi.continuation.torus).

The phase condition g·(c − c_ref) is the last residual entry; after the reference moves, the
residual and Jacobian at an already evaluated point must be those of the new reference (a
problem built with that reference from the start; the phase entry in closed form g·(c − c_ref)),
not the stale cached ones.
"""
import casadi as ca
import numpy as np

from casfsi import System
from casfsi.continuation.torus import AutonomousTorusProblem, TorusProblem
from casfsi.continuation.torus_maps import ReturnMap, StroboscopicMap


def _forced():
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 1)
    f = ca.vertcat(x[1], -0.2 * x[1] - x[0] - x[0] ** 3 + 0.3 * ca.cos(p[0] * t))
    return System.from_expr(f, x, p, t, param_names=["Omega"], defaults=[1.2],
                            labels=["x", "v"], forcing_parameter="Omega", name="ref_duffing",
                            compile=False)


def _autonomous():
    s, p = ca.SX.sym("s", 3), ca.SX.sym("p", 1)
    g = p[0] - s[0] ** 2 - s[1] ** 2
    f = ca.vertcat(g * s[0] - s[1], s[0] + g * s[1], -s[2] + s[0] * s[2])
    return System.from_expr(f, s, p, param_names=["mu"], defaults=[0.3],
                            labels=["x", "y", "z"], name="ref_hopf", compile=False)


def _check(make, u1, u2, lam):
    prob = make()
    r1 = prob.residual(u1, lam)                  # the reference becomes u1 here
    assert r1[-1] == 0.0
    J1 = prob.jacobian(u1, lam)[0].toarray()
    prob.set_reference(u2)
    fresh = make()
    fresh.set_reference(u2)
    r, r_new = prob.residual(u1, lam), fresh.residual(u1, lam)
    k = fresh.nx * fresh.N
    phase = float(fresh._g @ (u1[:k] - u2[:k]))  # g·(c − c_ref), by hand
    assert abs(phase) > 1e-3
    assert abs(r[-1] - phase) < 1e-14
    np.testing.assert_array_equal(r, r_new)
    J, J_new = prob.jacobian(u1, lam)[0].toarray(), fresh.jacobian(u1, lam)[0].toarray()
    np.testing.assert_array_equal(J, J_new)
    assert np.max(np.abs(J[-1] - J1[-1])) > 1e-3   # the phase row did change


def test_forced_torus_problem_set_reference_refreshes_the_cache():
    system = _forced()
    smap = StroboscopicMap(system, "Omega", system.defaults)
    rng = np.random.default_rng(0)
    n = 2 * 5 + 1
    u1 = np.append(0.3 * rng.standard_normal(n - 1), 0.2)
    u2 = np.append(0.3 * rng.standard_normal(n - 1), 0.2)
    _check(lambda: TorusProblem(smap, 2), u1, u2, 1.2)


def test_autonomous_torus_problem_set_reference_refreshes_the_cache():
    system = _autonomous()
    rmap = ReturnMap(system, "mu", system.defaults, x0=[np.sqrt(0.3), 0.0, 0.0],
                     normal=[0.0, 1.0, 0.0])
    rng = np.random.default_rng(1)
    K = 2
    N = 2 * K + 1
    C1 = np.zeros((3, N))
    C1[0, 0], C1[2, 1], C1[2, 2] = np.sqrt(0.3), 0.05, 0.03
    C2 = C1 + 0.02 * rng.standard_normal(C1.shape)
    C2[1] = 0.0                                    # both circles on the section y = 0
    mk = lambda: AutonomousTorusProblem(rmap, K)   # noqa: E731
    p = mk()
    u1, u2 = p.pack(C1, 2 * np.pi, 0.1), p.pack(C2, 2 * np.pi, 0.1)
    _check(mk, u1, u2, 0.3)
