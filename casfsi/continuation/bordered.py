"""The bordered linear algebra of pseudo-arclength continuation.

One sparse LU of the bordered Jacobian [[F_u, F_λ], [rowᵀ]] per converged point gives the
Newton steps, the tangent and the branch-point test (sign of det, with log|det| from the LU
diagonal and the parities of the row/column permutations). A problem with structured linear
algebra (the condensed collocation matrix) attaches its own ``factor_bordered`` hook to F_u.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

__all__ = ["Factor", "bordered_matrix", "perm_parity", "factorize", "wnorm"]


@dataclass
class Factor:
    """LU of the bordered Jacobian [[F_u, F_λ], [cᵀ]] at one point, with det sign/log."""
    lu: object
    F_u: sp.csc_matrix
    F_lam: np.ndarray
    sign: float
    logdet: float

    def solve(self, rhs):
        return self.lu.solve(rhs)


def bordered_matrix(F_u, F_lam, row) -> sp.csc_matrix:
    n = F_u.shape[0]
    col = sp.csc_matrix(np.asarray(F_lam, float).reshape(n, 1))
    row = np.asarray(row, float).reshape(1, n + 1)
    return sp.bmat([[F_u, col], [sp.csc_matrix(row[:, :n]), sp.csc_matrix(row[:, n:])]],
                   format="csc")


def perm_parity(perm) -> int:
    """Sign (+1/-1) of a permutation given as an index array: (-1)^(n - number of cycles).

    The cycles are the connected components of the graph i -> perm[i] (counted in C by scipy).
    """
    perm = np.asarray(perm)
    n = perm.size
    graph = sp.csr_matrix((np.ones(n, dtype=np.int8), (np.arange(n), perm)), shape=(n, n))
    n_cycles = connected_components(graph, directed=True, connection="weak")[0]
    return -1 if (n - n_cycles) % 2 else 1


def factorize(F_u, F_lam, row) -> Factor:
    """Sparse LU of the bordered matrix; raises np.linalg.LinAlgError when singular.

    A problem with structured linear algebra attaches ``F_u.factor_bordered(F_lam, row)``
    (returning a :class:`Factor`) to its Jacobian, e.g. the condensed collocation matrix."""
    hook = getattr(F_u, "factor_bordered", None)
    if hook is not None:
        return hook(F_lam, row)
    A = bordered_matrix(sp.csc_matrix(F_u), F_lam, row)
    try:
        # column ordering on A + Aᵀ and a diagonal-preferring threshold: the bordered collocation
        # matrices are nearly block diagonal, for which this is 15-25 % faster than COLAMD
        lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
    except RuntimeError as err:  # "Factor is exactly singular"
        raise np.linalg.LinAlgError(str(err)) from None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise np.linalg.LinAlgError("singular bordered Jacobian")
    sign = float(np.prod(np.sign(d))) * perm_parity(lu.perm_r) * perm_parity(lu.perm_c)
    return Factor(lu, sp.csc_matrix(F_u), np.asarray(F_lam, float), sign,
                   float(np.sum(np.log(np.abs(d)))))


def wnorm(v, w) -> float:
    return float(np.sqrt(np.sum(w * v * v)))

