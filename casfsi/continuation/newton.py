"""The one Newton solver of the continuation package, with one convergence test.

:func:`newton_solve` iterates z ← z + δz with δz = −J(z)⁻¹F(z), J given as a factorisation
(anything with ``solve(b)``: the bordered LU of :mod:`.bordered`, a condensed collocation
factor, a sparse LU). It is used by the pseudo-arclength corrector (:mod:`.stepper`), the
collocation starters :func:`casfsi.continuation.collocation.newton` / ``newton_bordered`` and
the equilibrium solvers of :mod:`.equilibria` (:func:`find_equilibrium`, the Hopf system),
the static state of :mod:`casfsi.analysis.modes`, the re-solves of
:mod:`casfsi.optimize.resonance`, the single shooting of :mod:`casfsi.dynamics.lyapunov` and
the fixed points of the stroboscopic and return maps that start a torus (:mod:`.torus_maps`).

Convergence (:func:`converged`), tested on the iterate z_k before its update:
‖δz_k‖∞ ≤ tol·(1 + ‖z_k‖∞) and (‖F(z_k)‖∞ ≤ ftol, or ‖δz_k‖∞ ≤ 10⁻³·tol·(1 + ‖z_k‖∞): then the
residual is the rounding error of a badly scaled F); the solution is z_k + δz_k. A converged
residual whose update grows (‖δz_k‖ > ‖δz_{k−1}‖, at a nearly singular point such as a
branch point, where further steps only amplify rounding) stops at z_k (with a finite ftol). At most ``max_iter``
updates (``max_iter + 1`` factorisations). Numerical failure is a status of the result
(:class:`NewtonResult`), never an exception.

Residual test (``residual_norm`` given, for a residual with a scale of its own: a force, a
shooting defect relative to the state): z_k is the solution once residual_norm(F(z_k), z_k) ≤
ftol, tested before J(z_k) is factorised; the step test and the stop on a growing update are
then off. :func:`joint_evaluation` serves a residual and Jacobian that come from one evaluation
(an integration with its variational equations, one CasADi function); :func:`dense_solver`
and :func:`sparse_lu` are the factorisations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import splu

__all__ = ["NewtonResult", "newton_solve", "converged", "sparse_lu", "dense_solver",
           "joint_evaluation"]


@dataclass
class NewtonResult:
    """Outcome of :func:`newton_solve`.

    Attributes
    ----------
    z : ndarray, the solution (converged) or the last iterate
    converged : bool
    iterations : int, Newton updates before the convergence test passed (0: the initial
        guess converged with its first step), ``max_iter`` when not converged
    message : str, empty when converged, else what failed
    residual : float, ‖F‖∞ at the last iterate whose residual was evaluated (at convergence
        the one before the final step, an upper bound of the solution's; inf if not finite)
    factor : the factorisation at that iterate (None when it failed, and when the residual
        test accepted the iterate before its factorisation)
    """
    z: np.ndarray
    converged: bool
    iterations: int
    message: str = ""
    residual: float = math.inf
    factor: object = None


def converged(f_norm: float, step: float, z_norm: float, tol: float, ftol: float) -> bool:
    """The convergence test: relative step ≤ tol and (residual ≤ ftol or step ≤ 10⁻³·tol)."""
    rel = step / (1.0 + z_norm)
    return rel <= tol and (f_norm <= ftol or rel <= 1e-3 * tol)


def newton_solve(residual, factorize, z0, *, tol: float, max_iter: int,
                 ftol: float | None = None, backtrack: bool = False,
                 jacobian_name: str = "Jacobian", residual_norm=None) -> NewtonResult:
    """Solve F(z) = 0 by Newton's method from ``z0``.

    Parameters
    ----------
    residual : callable z -> F(z) (ndarray, same length as z)
    factorize : callable z -> object with ``solve(b)`` solving J(z) x = b; raising
        np.linalg.LinAlgError (from it or from ``solve``) marks J singular (see
        :func:`sparse_lu`); other exceptions propagate
    z0 : array, initial guess (not modified)
    tol : float, tolerance of the relative step (and of the residual, unless ``ftol``)
    max_iter : int, maximum number of updates
    ftol : float or None, tolerance of ‖F‖∞ (default ``tol``); ``math.inf``: the step alone
        decides (for a residual known to be O(tol²) once the step is below tol), and the
        stop on a growing update is off
    backtrack : bool, halve the step until ‖F‖∞ decreases (down to 1e-4 of δz)
    jacobian_name : str, the matrix named in the "singular ..." message
    residual_norm : callable (F, z) -> float, or None (default: the step test). Given: the
        residual test of the module docstring, residual_norm(F(z_k), z_k) ≤ ftol
    """
    ftol = tol if ftol is None else ftol
    z = np.array(z0, float)
    F = np.asarray(residual(z), float).reshape(-1)
    dz_prev = math.inf
    f_norm = math.inf
    fac = None
    for it in range(max_iter + 1):
        if not np.all(np.isfinite(F)):
            return NewtonResult(z, False, it, "residual is not finite")
        f_norm = float(np.max(np.abs(F))) if F.size else 0.0
        if residual_norm is not None and residual_norm(F, z) <= ftol:
            return NewtonResult(z, True, it, "", f_norm)
        try:
            fac = factorize(z)
            dz = fac.solve(-F)
        except np.linalg.LinAlgError:
            return NewtonResult(z, False, it, f"singular {jacobian_name}", f_norm)
        d_norm = float(np.max(np.abs(dz))) if dz.size else 0.0
        if residual_norm is None:                     # the step test
            if it > 0 and f_norm <= ftol < math.inf and d_norm > dz_prev:
                return NewtonResult(z, True, it, "", f_norm, fac)
            dz_prev = d_norm
            z_norm = float(np.max(np.abs(z))) if z.size else 0.0
            if converged(f_norm, d_norm, z_norm, tol, ftol):
                return NewtonResult(z + dz, True, it, "", f_norm, fac)
        if it == max_iter:
            break
        if backtrack:
            z, F = _backtracked(residual, z, dz, f_norm)
        else:
            z = z + dz
            F = np.asarray(residual(z), float).reshape(-1)
    return NewtonResult(z, False, max_iter, f"Newton did not converge in {max_iter} iterations "
                                            f"(‖F‖∞={f_norm:.2e})", f_norm, fac)


def _backtracked(residual, z, dz, f_norm):
    """The first of z + δz, z + δz/2, ... whose residual is finite and smaller than
    ``f_norm`` (the step at 1e-4·δz when none is)."""
    step = 1.0
    while True:
        z_new = z + step * dz
        F_new = np.asarray(residual(z_new), float).reshape(-1)
        if np.all(np.isfinite(F_new)) and np.max(np.abs(F_new)) < f_norm or step < 1e-4:
            return z_new, F_new
        step *= 0.5


def sparse_lu(A):
    """``scipy.sparse.linalg.splu`` of A (csc), an exactly singular A raising
    np.linalg.LinAlgError (splu raises RuntimeError) for :func:`newton_solve`."""
    try:
        return splu(A)
    except RuntimeError as err:
        raise np.linalg.LinAlgError(str(err)) from None


class _DenseSolve:
    """J x = b by ``np.linalg.solve`` (LAPACK gesv) for a dense J."""

    def __init__(self, A):
        self.A = np.asarray(A, float)

    def solve(self, b):
        return np.linalg.solve(self.A, b)


def dense_solver(A):
    """A dense J for :func:`newton_solve`: ``solve(b)`` is ``np.linalg.solve(A, b)``, an exactly
    singular A raising np.linalg.LinAlgError."""
    return _DenseSolve(A)


def joint_evaluation(evaluate, factor):
    """(residual, factorize) for :func:`newton_solve` from one ``evaluate(z) -> (F, J)`` per
    iterate: ``factorize(z)`` is ``factor(J)`` of the J evaluated with F at the same z (z
    evaluated anew only when it is another point)."""
    last = {}

    def residual(z):
        F, J = evaluate(z)
        last["z"], last["J"] = np.array(z, float), J
        return F

    def factorize(z):
        if "z" not in last or not np.array_equal(last["z"], z):
            residual(z)
        return factor(last["J"])

    return residual, factorize
