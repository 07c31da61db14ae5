"""Newton corrections of one collocation orbit: at fixed λ (:func:`newton`, for starting points
and tests) and on a hyperplane through (u, λ) (:func:`newton_bordered`), with the problem's
own linear algebra (:meth:`~casfsi.continuation.collocation.PeriodicProblem.factor_bordered`,
the interval condensation) or a sparse LU of F_u.

Both are :func:`casfsi.continuation.newton.newton_solve` (one convergence test, one result
type); :mod:`casfsi.continuation.collocation` re-exports them.
"""
from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .bordered import bordered_matrix
from .newton import newton_solve

__all__ = ["newton", "newton_bordered"]


def _solver(problem, F_u, F_lam, row):
    """``solve(b)`` of [[F_u, F_λ], [rowᵀ]]: the problem's condensation when F_u offers one
    (:meth:`PeriodicProblem.factor_bordered`), else a sparse LU of F_u (row = e_λ) or of the
    bordered matrix."""
    hook = getattr(F_u, "factor_bordered", None)
    if hook is not None:
        return hook(F_lam, row).lu
    row = np.asarray(row, float)
    if not np.any(row[:-1]) and row[-1] == 1.0:  # λ fixed: F_u alone (as before)
        lu = splu(sp.csc_matrix(F_u))
        return _FixedLambda(lu)
    return splu(bordered_matrix(F_u, F_lam, row))


class _FixedLambda:
    """``solve`` of [[F_u, ·], [e_λᵀ]] from the LU of F_u alone (δλ = 0)."""

    def __init__(self, lu):
        self.lu = lu

    def solve(self, b):
        return np.append(self.lu.solve(np.asarray(b, float)[:-1]), 0.0)


def newton(problem, u, lam, tol: float = 1e-10, max_iter: int = 20):
    """Newton at fixed λ (for starting points and tests): returns (u, converged, iterations),
    iterations the Newton steps taken (the final one included).

    :func:`casfsi.continuation.newton.newton_solve` with the problem's linear algebra (the
    condensation, or a sparse LU of F_u) and its convergence test at ``tol`` (relative step and
    max|F|); a RuntimeWarning when it does not converge in ``max_iter`` iterations.
    """
    fixed = np.zeros(problem.n + 1)
    fixed[-1] = 1.0  # the bordered matrix [[F_u, 0], [0ᵀ, 1]]: the solve of F_u alone
    zeros = np.zeros(problem.n)

    def lu(v):
        return _OnlyU(_solver(problem, problem.jacobian(v, lam)[0], zeros, fixed))

    res = newton_solve(lambda v: problem.residual(v, lam), lu, u, tol=tol, max_iter=max_iter)
    if not res.converged:
        warnings.warn(f"newton: no convergence in {max_iter} iterations ({res.message})",
                      RuntimeWarning)
    return res.z, res.converged, res.iterations + 1 if res.converged else max_iter


class _OnlyU:
    """``solve`` of F_u from a solver of [[F_u, ·], [e_λᵀ]] (δλ = 0)."""

    def __init__(self, bordered):
        self.bordered = bordered

    def solve(self, b):
        return self.bordered.solve(np.append(b, 0.0))[:-1]


def newton_bordered(problem, u, lam, tangent, tol: float = 1e-11, max_iter: int = 20):
    """Newton on F(u, λ) = 0 and tangentᵀ((u, λ) − (u0, λ0)) = 0: returns (u, λ, converged).

    :func:`casfsi.continuation.newton.newton_solve` at step tolerance ``tol`` and residual
    tolerance 10·tol."""
    y0 = np.append(np.asarray(u, float), float(lam))
    t = np.asarray(tangent, float)
    n = problem.n

    def residual(y):
        return np.append(problem.residual(y[:n], y[n]), t @ (y - y0))

    def lu(y):
        Fu, Fl = problem.jacobian(y[:n], y[n])
        return _solver(problem, Fu, Fl, t)

    res = newton_solve(residual, lu, y0, tol=tol, ftol=10 * tol, max_iter=max_iter)
    return res.z[:n], float(res.z[n]), res.converged
