"""The cheaper pieces of a collocation continuation step against independent computations.

The sparse mesh-point solver (:class:`SparseMeshSystem`) against a dense numpy solve and
``slogdet`` of the assembled matrix; the bordered matrix against ``scipy.sparse.bmat``; the
permutation parity against the inversion count; the small-block condensation's det against
``numpy.linalg.det`` of the dense Newton matrix; the shared interval kernels (a second problem
of the same System builds nothing and gives the same residual bit for bit).
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from casfsi.continuation import PeriodicProblem
from casfsi.continuation.bordered import bordered_matrix, factorize, perm_parity
from casfsi.continuation.collocation import newton
from casfsi.continuation.condensation import MeshSystem, SparseMeshSystem
from problems import mesh_system_case
from studies.benchmarks._common import chain, oscillator


@pytest.mark.parametrize("N,n,ne,growth", [(13, 4, 2, 0.5), (16, 3, 1, 3.0), (20, 18, 1, 1.0)])
def test_sparse_mesh_system_against_dense_solve(N, n, ne, growth):
    """Solution, det sign and log|det| of the sparse LU of the mesh-point system equal a
    dense numpy solve and slogdet of the assembled matrix (also with transfer matrices
    growing like 3^j), and agree with the pairwise elimination."""
    blocks, S, rng = mesh_system_case(N, n, ne, growth, N + n)
    k = 3
    b = rng.standard_normal((S.shape[0], k))
    ref = np.linalg.solve(S, b)
    sign, logdet = np.linalg.slogdet(S)
    for cls in (SparseMeshSystem, MeshSystem):
        ms = cls(*blocks)
        x, e = ms.solve(b[:n], b[n:(N + 1) * n].reshape(N, n, k), b[-ne:])
        sol = np.concatenate([x.reshape(-1, k), e])
        np.testing.assert_allclose(sol, ref, atol=1e-10 * np.max(np.abs(ref)))
        assert ms.sign == sign
        assert ms.logdet == pytest.approx(logdet, rel=1e-12)


def _inversion_parity(p):
    inv = sum(1 for i, j in itertools.combinations(range(len(p)), 2) if p[i] > p[j])
    return -1 if inv % 2 else 1


def test_perm_parity_against_inversion_count():
    rng = np.random.default_rng(3)
    for size in [1, 2, 3, 7, 64, 150]:
        for _ in range(5):
            p = rng.permutation(size)
            assert perm_parity(p) == _inversion_parity(list(p))
    assert perm_parity(np.arange(10)) == 1
    assert perm_parity([1, 0, 2]) == -1


def test_bordered_matrix_equals_bmat():
    """The same csc arrays as scipy.sparse.bmat (explicit zeros of F_u kept, zeros of F_λ and
    of the row dropped), so SuperLU sees the same matrix."""
    rng = np.random.default_rng(5)
    for trial in range(20):
        n = int(rng.integers(1, 40))
        F = sp.random(n, n, density=0.2, format="csc", random_state=trial)
        F.data[rng.random(F.nnz) < 0.2] = 0.0
        fl = rng.standard_normal(n) * (rng.random(n) < 0.5)
        row = rng.standard_normal(n + 1) * (rng.random(n + 1) < 0.7)
        ref = sp.bmat([[F, sp.csc_matrix(fl.reshape(n, 1))],
                       [sp.csc_matrix(row[None, :n]), sp.csc_matrix(row[None, n:])]],
                      format="csc")
        got = bordered_matrix(F, fl, row)
        assert np.array_equal(got.indptr, ref.indptr)
        assert np.array_equal(got.indices, ref.indices)
        assert np.array_equal(got.data, ref.data)


@pytest.mark.parametrize("linear_solver,ncol", [("condensed", 3), ("condensed", 4),
                                                ("sparse", 4)])
def test_bordered_det_sign_against_dense_det(linear_solver, ncol):
    """det sign and log|det| of the bordered Newton matrix of a 9-mass chain (18 states;
    condensed: blocks of 54 rows by the full small-block LU at ncol 3, of 72 rows by the
    second-order elimination at ncol 4, the mesh-point system by one sparse LU) equal
    numpy's dense slogdet, and its solve numpy's dense solve."""
    s = chain(9, Omega=0.8)
    prob = PeriodicProblem(s, "Omega", ntst=6, ncol=ncol, linear_solver=linear_solver)
    u, ok, _ = newton(prob, np.zeros(prob.n), 0.8)
    assert ok
    F_u, F_lam = prob.jacobian(u, 0.8)
    row = np.random.default_rng(0).standard_normal(prob.n + 1)
    fac = factorize(F_u, F_lam, row)
    if linear_solver == "condensed":
        assert type(fac.lu).__name__ == "CondensedLU"
        assert fac.lu.cond.second_order == (ncol == 4)
        assert isinstance(fac.lu.mesh, SparseMeshSystem)
    dense = bordered_matrix(F_u, F_lam, row).toarray()
    sign, logdet = np.linalg.slogdet(dense)
    assert fac.sign == sign
    assert fac.logdet == pytest.approx(logdet, rel=1e-11)
    b = np.random.default_rng(1).standard_normal(prob.n + 1)
    ref = np.linalg.solve(dense, b)
    np.testing.assert_allclose(fac.solve(b), ref, atol=1e-9 * np.max(np.abs(ref)))


def test_problems_of_one_system_share_the_kernels():
    s = oscillator("duffing", zeta=0.05, alpha=1.0, F=0.2, Omega=1.3)
    a = PeriodicProblem(s, "Omega", ntst=10, ncol=4)
    b = PeriodicProblem(s, "F", ntst=7, ncol=4)
    c = PeriodicProblem(s, "Omega", ntst=10, ncol=3)
    assert b._jac_fun is a._jac_fun and b.build_s == 0.0
    assert c._jac_fun is not a._jac_fun
    u = a.harmonic_guess(1.3, {"x": 0.5})
    fresh = PeriodicProblem(oscillator("duffing", zeta=0.05, alpha=1.0, F=0.2, Omega=1.3),
                            "Omega", ntst=10, ncol=4)
    assert np.array_equal(a.residual(u, 1.3), fresh.residual(u, 1.3))
