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
    """The bordered matrix [[F_u, F_λ], [rowᵀ]] (csc, (n+1)²): F_u's structure (explicit zeros
    kept), the nonzeros of F_λ and of row. Built from F_u's csc arrays by one insertion per
    array (``scipy.sparse.bmat`` gives the same arrays, at 10× the cost for small models)."""
    F_u = sp.csc_matrix(F_u)
    if not F_u.has_sorted_indices:
        F_u = F_u.sorted_indices()
    n = F_u.shape[0]
    F_lam = np.asarray(F_lam, float).reshape(n)
    row = np.asarray(row, float).reshape(n + 1)
    indptr = F_u.indptr
    nz_r = row[:n] != 0.0
    at = indptr[1:][nz_r]                       # the end of each column with a row entry
    data = np.insert(F_u.data, at, row[:n][nz_r])
    indices = np.insert(F_u.indices, at, n)
    rl = np.flatnonzero(F_lam)
    last_rows = np.append(rl, n) if row[n] != 0.0 else rl
    last_vals = np.append(F_lam[rl], row[n]) if row[n] != 0.0 else F_lam[rl]
    new_ptr = np.empty(n + 2, dtype=np.int64)
    new_ptr[0] = 0
    new_ptr[1:n + 1] = indptr[1:] + np.cumsum(nz_r)
    new_ptr[n + 1] = new_ptr[n] + last_rows.size
    out = sp.csc_matrix((np.concatenate([data, last_vals]),
                         np.concatenate([indices, last_rows]), new_ptr), shape=(n + 1, n + 1))
    out.has_sorted_indices = True
    return out


def perm_parity(perm) -> int:
    """Sign (+1/-1) of a permutation given as an index array: (-1)^(n - number of cycles).

    The cycles are counted by pointer doubling: after k rounds of ``lab = min(lab, lab[q]);
    q = q[q]`` every index carries the smallest index of the first 2^k of its cycle, so after
    ⌈log2 n⌉ rounds each cycle is labelled by its smallest member, counted once.
    """
    perm = np.asarray(perm, dtype=np.int64)
    n = perm.size
    lab = np.arange(n)
    q = perm
    span = 1
    while span < n:
        lab = np.minimum(lab, lab[q])
        q = q[q]
        span *= 2
    n_cycles = int(np.count_nonzero(lab == np.arange(n)))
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

