"""Bordered linear algebra shared by the two-parameter curve problems (minimally augmented
systems, Govaerts, *Numerical methods for bifurcations of dynamical equilibria*, SIAM 2000,
ch. 3–4): the k-column bordered solve, the starting null vectors, smooth re-bordering, and the
choice of two test-function entries of a 2×2 bordered system.

Used by :mod:`.curves_periodic` (LP/PD of orbits), :mod:`.curves_ns` (TR of orbits) and
:mod:`.curves_equilibria` (LP, HB, BP of equilibria).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

__all__ = ["bordered_solve", "null_vectors", "orthonormal_like", "best_pair",
           "check_second_parameter"]


def check_second_parameter(problem, param2: str, where: str | None = None) -> None:
    """One-line ValueError unless ``param2`` is a parameter of ``problem.system`` other than
    the branch's own ``problem.param`` (the second parameter of a two-parameter curve);
    ``where`` names the starting point in the message ("LP point at F=0.2")."""
    names = problem.system.param_names
    if param2 not in names:
        at = f" for the curve from the {where}" if where else ""
        raise ValueError(f"param2: unknown parameter {param2!r}{at}; valid: {list(names)}")
    if param2 == problem.param:
        raise ValueError(f"param2={param2!r} is the branch's own parameter; choose another")


def bordered_solve(A, B, C):
    """(G, V, W) of [[A, B], [Cᵀ, 0]] [V; G] = [0; I_k] and of its transpose.

    Parameters
    ----------
    A : sparse (n, n), the matrix whose singularity is tested
    B, C : arrays (n, k), the left and right bordering vectors (the null vectors of the
        previous point)

    Returns
    -------
    G : (k, k), zero exactly when A has a k-dimensional null space near span(C), span(B)
    V : (n, k), the right vectors (A V = −B G); W : (n, k), the left ones (Aᵀ W = −C Gᵀ)

    One sparse LU with the ordering and pivoting of the continuation core's bordered LU
    (faster on collocation matrices).
    """
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    C = np.asarray(C, float).reshape(A.shape[0], -1)
    n, k = A.shape[0], B.shape[1]
    M = sp.bmat([[sp.csc_matrix(A), sp.csc_matrix(B)], [sp.csc_matrix(C.T), None]],
                format="csc")
    lu = splu(M, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
    E = np.zeros((n + k, k))
    E[n:, :] = np.eye(k)
    VG = lu.solve(E)
    WH = lu.solve(E, trans="T")
    return VG[n:, :], VG[:n, :], WH[:n, :]


def null_vectors(A, k: int = 1, seed: int = 7, iterations: int = 4):
    """(V, W), orthonormal (n, k) bases of the near null spaces of A and Aᵀ by inverse
    iteration from random vectors (seeded: reproducible), A shifted by 1e-10·max(1, max|A|)
    so that an exactly singular A still factorises."""
    A = sp.csc_matrix(A)
    n = A.shape[0]
    shift = 1e-10 * max(1.0, float(abs(A).max()))
    lu = splu(sp.csc_matrix(A + shift * sp.identity(n, format="csc")))
    rng = np.random.default_rng(seed)
    V, W = rng.standard_normal((n, k)), rng.standard_normal((n, k))
    for _ in range(iterations):
        V = np.linalg.qr(lu.solve(V))[0]
        W = np.linalg.qr(lu.solve(W, trans="T"))[0]
    return V, W


def orthonormal_like(V, ref):
    """Orthonormal basis of span(V) (one column: V/‖V‖), column signs as in ``ref``: the
    bordering changes smoothly, so the signs of the test functions do not jump."""
    V = np.asarray(V, float)
    Q = V / np.linalg.norm(V) if V.shape[1] == 1 else np.linalg.qr(V)[0]
    signs = np.sign(np.sum(Q * ref, axis=0))
    signs[signs == 0] = 1.0
    return Q * signs


def best_pair(grads):
    """The two entries of a 2×2 G whose derivatives in the two extra unknowns are best
    conditioned. ``grads``: {(i, j): (g_u, g_1, g_β, g_2)} with g_1, g_2 the derivatives in
    the extra unknowns (α and κ); returns ((i, j), (k, l))."""
    keys = list(grads)
    best, best_val = None, -1.0
    for a in range(len(keys)):
        for b in range(a + 1, len(keys)):
            ga, gb = grads[keys[a]], grads[keys[b]]
            m = np.array([[ga[1], ga[3]], [gb[1], gb[3]]])
            sv = np.linalg.svd(m, compute_uv=False)
            val = sv[-1] / max(sv[0], 1e-300)
            if val > best_val:
                best, best_val = (keys[a], keys[b]), val
    return best
