"""The MX table forms of Π, ∇Π, ∇²Π (casfsi.model.mx_backend) against the SX path and against
finite differences, on a random polynomial of degree ≤ 4 with every kind of repeated index,
auxiliary coordinates a(q) and a parameter-dependent coefficient group."""
from __future__ import annotations

import itertools
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from casfsi.model.assembly import Model
from casfsi.model.energy import Polynomial, Role
from casfsi.model.mx_backend import potential_derivatives_mx
from casfsi.model.potential import potential_derivatives

N, K = 4, 2


def _aux(q):
    """Two auxiliary amplitudes, quadratic in q (as the shell's û amplitudes)."""
    return ca.vertcat(q[0] * q[1] + 0.5 * q[2] ** 2, -q[3] ** 2 + 0.2 * q[0] * q[3])


def _random_model(seed=3):
    rng = np.random.default_rng(seed)
    idx = list(range(N)) + [2 * N + k for k in range(K)]      # z indices of q and of a
    params = {"k": ca.SX.sym("k")}
    for s in ("U", "U_dot", "p_s", "p_m", "t"):
        params[s] = ca.SX.sym(f"signal_{s}")
    pot, work = Polynomial(), Polynomial()
    for d in range(5):             # every monomial of degree d: all multiplicity patterns
        for mono in itertools.combinations_with_replacement(idx, d):
            if rng.random() < 0.7:
                pot.add_table(1.0, {mono: float(rng.normal())})
            if d and rng.random() < 0.4:
                work.add_table(params["k"], {mono: float(rng.normal())})
    basis = SimpleNamespace(n=N, aux=[None] * K, labels=[f"q{i}" for i in range(N)])
    return Model("random", basis, ("k",), np.array([0.7]), params,
                 {Role.POTENTIAL: pot, Role.WORK: work}, aux=_aux)


def _functions(model):
    qs, ps = ca.SX.sym("q", N), ca.SX.sym("p", 1)
    sx = ca.Function("sx", [qs, ps], list(potential_derivatives(model, qs, ps, {})))
    qm, pm = ca.MX.sym("q", N), ca.MX.sym("p", 1)
    mx = ca.Function("mx", [qm, pm], list(potential_derivatives_mx(model, qm, pm, {})))
    return sx, mx


def test_mx_potential_gradient_hessian_equal_the_sx_path():
    model = _random_model()
    sx, mx = _functions(model)
    rng = np.random.default_rng(0)
    for _ in range(4):
        q, p = rng.normal(size=N), rng.normal(size=1)
        a, b = sx(q, p), mx(q, p)
        for u, v in zip(a, b):
            u, v = np.array(u.full()), np.array(v.full())
            assert np.abs(u - v).max() <= 1e-12 * np.abs(u).max()


def test_mx_hessian_equals_central_differences_of_the_mx_gradient():
    model = _random_model(seed=8)
    _, mx = _functions(model)
    rng = np.random.default_rng(1)
    q, p = 0.5 * rng.normal(size=N), np.array([1.3])
    H = np.array(mx(q, p)[2].full())
    h = 1e-5
    fd = np.column_stack([(np.array(mx(q + h * e, p)[1].full()).ravel()
                           - np.array(mx(q - h * e, p)[1].full()).ravel()) / (2 * h)
                          for e in np.eye(N)])
    # the gradient is a quartic: central differences are exact up to h² ∂⁴Π terms
    np.testing.assert_allclose(H, fd, rtol=0, atol=1e-8 * np.abs(H).max())
    np.testing.assert_allclose(H, H.T, rtol=0, atol=1e-13 * np.abs(H).max())
    # and the gradient is the derivative of Π
    g = np.array(mx(q, p)[1].full()).ravel()
    fdg = [(float(mx(q + h * e, p)[0]) - float(mx(q - h * e, p)[0])) / (2 * h)
           for e in np.eye(N)]
    np.testing.assert_allclose(g, fdg, rtol=0, atol=1e-8 * np.abs(g).max())


@pytest.mark.parametrize("seed", [11, 12])
def test_mx_forms_without_auxiliary_coordinates(seed):
    """K = 0: the Hessian of the polynomial itself (no chain rule)."""
    rng = np.random.default_rng(seed)
    pot = Polynomial()
    for d in range(5):
        for mono in itertools.combinations_with_replacement(range(3), d):
            pot.add_table(1.0, {mono: float(rng.normal())})
    params = {s: ca.SX.sym(f"signal_{s}") for s in ("U", "U_dot", "p_s", "p_m", "t")}
    basis = SimpleNamespace(n=3, aux=[], labels=["a", "b", "c"])
    model = Model("poly3", basis, (), np.zeros(0), params, {Role.POTENTIAL: pot})
    qm = ca.MX.sym("q", 3)
    fn = ca.Function("mx", [qm], list(potential_derivatives_mx(model, qm, ca.MX.zeros(0, 1),
                                                               {})))
    q = rng.normal(size=3)
    Pi, g, H = (np.array(v.full()) for v in fn(q))
    # closed form: Σ_mono c Π q[mono], its gradient and Hessian written out monomial by monomial
    Pi_ref, g_ref, H_ref = 0.0, np.zeros(3), np.zeros((3, 3))
    for mono, c in pot.groups[0].table.items():
        cnt = np.bincount(np.array(mono, dtype=int), minlength=3)
        Pi_ref += c * np.prod(q ** cnt)
        for i in range(3):
            if cnt[i]:
                ci = cnt.copy()
                ci[i] -= 1
                g_ref[i] += c * cnt[i] * np.prod(q ** ci)
                for j in range(3):
                    if ci[j]:
                        cij = ci.copy()
                        cij[j] -= 1
                        H_ref[i, j] += c * cnt[i] * ci[j] * np.prod(q ** cij)
    assert Pi.item() == pytest.approx(Pi_ref, rel=1e-13)
    np.testing.assert_allclose(g.ravel(), g_ref, rtol=0, atol=1e-13 * np.abs(g_ref).max())
    np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-13 * np.abs(H_ref).max())
