"""The chain rule through the auxiliary amplitudes a(q) of the MX Hessian (constant tables:
J_a(q) = J_a(0) + [∇²a_k q]ᵀ, Σ_k ∂Π/∂a_k ∇²a_k as one product) against the SX path (AD of
Π(q, a(q)) with the chain rule written out) and against central differences of the MX
gradient, with amplitudes that have constant, linear and quadratic parts (the shell's û
amplitudes have a linear part from the imperfection w0)."""
from __future__ import annotations

import itertools
from types import SimpleNamespace

import casadi as ca
import numpy as np

from casfsi.model.assembly import Model
from casfsi.model.energy import Polynomial, Role
from casfsi.model.mx_backend import potential_derivatives_mx
from casfsi.model.potential import potential_derivatives

N, K = 5, 3


def _aux(q):
    return ca.vertcat(0.3 + q[0] * q[1] + 0.5 * q[2] ** 2 - 0.7 * q[4],
                      -q[3] ** 2 + 0.2 * q[0] * q[3] + 1.1 * q[1],
                      0.4 * q[4] * q[2])


def _model(seed=5):
    rng = np.random.default_rng(seed)
    idx = list(range(N)) + [2 * N + k for k in range(K)]
    params = {s: ca.SX.sym(f"signal_{s}") for s in ("U", "U_dot", "p_s", "p_m", "t")}
    pot = Polynomial()
    for d in range(5):
        for mono in itertools.combinations_with_replacement(idx, d):
            if rng.random() < 0.5:
                pot.add_table(1.0, {mono: float(rng.normal())})
    basis = SimpleNamespace(n=N, aux=[None] * K, labels=[f"q{i}" for i in range(N)])
    return Model("aux", basis, (), np.zeros(0), params, {Role.POTENTIAL: pot}, aux=_aux)


def test_mx_aux_chain_rule_equals_sx_and_differences():
    model = _model()
    qs = ca.SX.sym("q", N)
    sx = ca.Function("sx", [qs], list(potential_derivatives(model, qs, ca.SX.zeros(0, 1), {})))
    xm = ca.MX.sym("x", 2 * N)                  # q as a slice of the state, as equations() does
    mx = ca.Function("mx", [xm], list(potential_derivatives_mx(model, xm[:N], ca.MX.zeros(0, 1),
                                                               {}, x=xm)))
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = 0.6 * rng.normal(size=N)
        x = np.concatenate([q, rng.normal(size=N)])
        Hs = np.array(sx(q)[2].full())
        gm, Hm = (np.array(v.full()) for v in mx(x)[1:])
        assert np.abs(Hm - Hs).max() <= 1e-12 * np.abs(Hs).max()
        h = 1e-5
        fd = np.column_stack([(np.array(mx(x + h * e)[1].full()).ravel()
                               - np.array(mx(x - h * e)[1].full()).ravel()) / (2 * h)
                              for e in np.eye(2 * N)[:N]])
        # Π(q, a(q)) is a polynomial of degree 8 in q: the difference error is O(h²)
        np.testing.assert_allclose(Hm, fd, rtol=0, atol=1e-7 * np.abs(Hm).max())
        np.testing.assert_allclose(Hm, Hm.T, rtol=0, atol=1e-13 * np.abs(Hm).max())
