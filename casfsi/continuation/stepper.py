"""One point of a continuation run: corrector, tangent, stability and test functions.

:class:`Stepper` holds a problem and its settings and does, for the run (:mod:`.core`) and
the event location (:mod:`.events`): the corrector (Newton on the augmented system with the
bordered LU of :mod:`.bordered`, or IPOPT), the tangent from the same factorisation, the
evaluation of a converged point (:class:`State`) and one predictor-corrector step; plus the
step-size control (:func:`next_ds`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .bordered import Factor, factorize, wnorm
from .newton import newton_solve
from .problem import ContinuationProblem
from .settings import ContinuationSettings, Corrector, PointKind
from .branch import BranchPoint, Stability

__all__ = ["State", "Stepper", "initial_state", "tangent_angle", "next_ds"]


@dataclass
class State:
    """A converged point with its factorisation (bordered by ``row``) and test data."""
    z: np.ndarray
    tangent: np.ndarray
    factor: Factor
    iterations: int
    stability: Stability | None = None
    tests: dict = dataclasses.field(default_factory=dict)
    bp_from_problem: bool = False
    #: the problem's own test-function kinds; ``partial``: stability and the problem's tests
    #: not computed yet (a trial point of a location that needs only LP/BP or its position)
    problem_kinds: frozenset = frozenset()
    partial: bool = False


class Stepper:
    """Corrector, tangent and evaluation of one point, shared by the run and the locators."""

    def __init__(self, problem: ContinuationProblem, settings: ContinuationSettings):
        self.problem, self.settings = problem, settings
        self.n = int(problem.n)
        self.w = self._weights()
        self._ipopt = None
        self.warnings: list[str] = []

    def problem_changed(self) -> None:
        """After ``problem.adapt`` changed the problem (e.g. its mesh): rebuild the IPOPT
        corrector and re-read the arclength weights."""
        self._ipopt = None
        self.w = self._weights()

    def _weights(self) -> np.ndarray:
        w = self.problem.weights()
        n = self.n
        if w is None:
            w = np.ones(n + 1)
        w = np.array(w, float).reshape(-1)
        if w.size == n:
            w = np.append(w, 1.0)
        if w.size != n + 1 or np.any(w <= 0) or not np.all(np.isfinite(w)):
            raise ValueError(f"problem.weights() must give {n} or {n + 1} positive finite "
                             f"values, got shape {w.shape}")
        w[n] *= self.settings.lam_weight
        return w

    # ------------------------------------------------------------------ corrector
    def correct(self, z_pred, row, rhs_value, z_base):
        """Solve F(z) = 0, rowᵀ(z − z_base) = rhs_value from z_pred.

        Returns (z, factor, iterations) or (None, None, iterations, message) on failure.
        """
        if self.settings.corrector is Corrector.IPOPT:
            return self._correct_ipopt(z_pred, row, rhs_value, z_base)
        return self._correct_newton(z_pred, row, rhs_value, z_base)

    def _augmented(self, z, row, rhs_value, z_base):
        n = self.n
        F = np.asarray(self.problem.residual(z[:n], z[n]), float).reshape(-1)
        g = float(row @ (z - z_base) - rhs_value)
        return np.append(F, g)

    def _correct_newton(self, z, row, rhs_value, z_base):
        n = self.n
        # a problem whose Jacobian evaluation gives the residual too (``residual_from_jacobian``,
        # e.g. the collocation kernels) is linearised at each iterate before its residual is
        # read: one kernel call per Newton iteration instead of two (Newton factorises at every
        # iterate whose residual it evaluates)
        linearise = bool(getattr(self.problem, "residual_from_jacobian", False))
        lin = {}

        def residual(zz):
            if linearise:
                lin["z"], lin["J"] = zz.copy(), self.problem.jacobian(zz[:n], zz[n])
            return self._augmented(zz, row, rhs_value, z_base)

        def bordered_factor(zz):
            if "z" in lin and np.array_equal(lin["z"], zz):
                F_u, F_lam = lin["J"]
            else:
                F_u, F_lam = self.problem.jacobian(zz[:n], zz[n])
            lin.clear()
            return factorize(F_u, F_lam, row)

        res = newton_solve(residual, bordered_factor, z, tol=self.settings.newton_tol,
                           max_iter=self.settings.newton_max_iter,
                           jacobian_name="augmented Jacobian")
        if not res.converged:
            return None, None, res.iterations, res.message
        return res.z, res.factor, res.iterations, ""

    def _build_ipopt(self):
        n = self.n
        fun = self.problem.casadi_residual()
        z = ca.MX.sym("z", n + 1)
        prm = ca.MX.sym("prm", 2 * (n + 1) + 1)  # row, z_base, rhs_value
        row, z_base, rhs = prm[:n + 1], prm[n + 1:2 * n + 2], prm[2 * n + 2]
        F = fun(z[:n], z[n])
        g = ca.vertcat(F, ca.dot(row, z - z_base) - rhs)
        s = self.settings
        from .. import verbosity   # IPOPT's log only at the verbose level (--verbose)
        opts = {**verbosity.ipopt_options(),
                "ipopt.tol": s.newton_tol * 1e-2, "ipopt.constr_viol_tol": s.newton_tol,
                "ipopt.max_iter": max(50, 5 * s.newton_max_iter),
                "ipopt.hessian_approximation": "limited-memory",
                "error_on_fail": False}
        # a square feasibility problem: objective 0, the augmented system as equality
        # constraints; IPOPT's step is then the Newton step of the constraints
        return ca.nlpsol("corrector", "ipopt", {"x": z, "p": prm, "f": ca.MX(0), "g": g}, opts)

    def _correct_ipopt(self, z_pred, row, rhs_value, z_base):
        if self._ipopt is None:
            self._ipopt = self._build_ipopt()
        n = self.n
        prm = np.concatenate([row, z_base, [rhs_value]])
        sol = self._ipopt(x0=z_pred, p=prm, lbg=0, ubg=0)
        stats = self._ipopt.stats()
        it = int(stats.get("iter_count", 0))
        z = np.asarray(sol["x"]).reshape(-1)
        G = self._augmented(z, row, rhs_value, z_base)
        if not np.all(np.isfinite(G)) or np.max(np.abs(G)) > self.settings.newton_tol:
            return None, None, it, f"IPOPT: {stats.get('return_status')} (‖G‖∞=" \
                                   f"{np.max(np.abs(G)) if np.all(np.isfinite(G)) else np.inf:.2e})"
        F_u, F_lam = self.problem.jacobian(z[:n], z[n])
        try:
            fac = factorize(F_u, F_lam, row)
        except np.linalg.LinAlgError:
            return None, None, it, "singular augmented Jacobian at the IPOPT solution"
        return z, fac, it, ""

    # ------------------------------------------------------------------ tangent, tests
    def tangent(self, fac: Factor, orient) -> np.ndarray:
        """Null vector of [F_u F_λ] from the bordered factorisation, ‖τ‖_W = 1, τ·W·orient > 0."""
        rhs = np.zeros(self.n + 1)
        rhs[-1] = 1.0
        t = fac.solve(rhs)
        t = t / wnorm(t, self.w)
        if orient is not None and float(np.sum(self.w * t * orient)) < 0:
            t = -t
        return t

    def evaluate(self, z, tangent, fac, iterations, partial: bool = False) -> State:
        """Stability and test functions of a converged point; with ``partial``, only the
        core's LP and BP tests (no eigenvalue or Floquet solve), completed by
        :meth:`complete` where the point is kept."""
        n = self.n
        tests = {PointKind.LP: float(tangent[n]), PointKind.BP: float(fac.sign)}
        st = State(z, tangent, fac, iterations, None, tests, partial=True)
        return st if partial else self.complete(st)

    def complete(self, st: State) -> State:
        """``st`` with stability and the problem's test functions (itself when complete)."""
        if not st.partial:
            return st
        n = self.n
        u, lam = st.z[:n], float(st.z[n])
        stab = self.problem.stability(u, lam, st.factor.F_u)
        extra = self.problem.test_functions(u, lam, st.factor.F_u, stab) or {}
        extra = {PointKind(k): float(v) for k, v in extra.items()}
        tests = {**st.tests, **extra}
        return State(st.z, st.tangent, st.factor, st.iterations, stab, tests,
                      PointKind.BP in extra, frozenset(extra))

    def point(self, st: State) -> BranchPoint:
        n = self.n
        u, lam = st.z[:n].copy(), float(st.z[n])
        names = self.problem.system.param_names
        prm = np.asarray(self.problem.params(lam), float)
        return BranchPoint(u=u, lam=lam, tangent=st.tangent.copy(),
                           params={k: float(v) for k, v in zip(names, prm)},
                           record=self.problem.record(u, lam), stability=st.stability,
                           tests=dict(st.tests), iterations=int(st.iterations))

    def step(self, a: State, ds):
        """One predictor-corrector step of arclength ds from state a: State or (None, msg)."""
        row = self.w * a.tangent
        z_pred = a.z + ds * a.tangent
        z, fac, it, msg = self.correct(z_pred, row, ds, a.z)
        if z is None:
            return None, msg
        jump = wnorm(z - z_pred, self.w)
        if jump > ds:  # the corrector moved further than the step: jumping to another branch?
            return None, f"the corrector moved {jump / ds:.3g}·ds from the predictor"
        t = self.tangent(fac, a.tangent)
        return self.evaluate(z, t, fac, it), ""


def initial_state(stepper: Stepper, u0, lam0, tangent, orientation):
    """Correct (u0, λ0) onto the branch and compute its tangent: (State, msg)."""
    n = stepper.n
    z0 = np.append(np.asarray(u0, float).reshape(-1), float(lam0))
    if z0.size != n + 1:
        raise ValueError(f"u0 has {z0.size - 1} entries, the problem has n={n} unknowns")
    if tangent is not None:
        t0 = np.asarray(tangent, float).reshape(-1)
        if t0.size != n + 1:
            raise ValueError(f"tangent must have n+1={n + 1} entries, got {t0.size}")
        t0 = t0 / wnorm(t0, stepper.w)
        row = stepper.w * t0
    else:
        t0 = None
        row = np.zeros(n + 1)
        row[n] = 1.0  # fixed λ
    z, fac, it, msg = stepper.correct(z0, row, 0.0, z0)
    if z is None:
        return None, (f"the starting point did not converge ({msg}); give a better u0, or a "
                      f"tangent when starting at a fold")
    if t0 is None:
        t = stepper.tangent(fac, None)
        sign_ref = t[n] if abs(t[n]) > 1e-14 else t[np.argmax(np.abs(t))]
        t = t if orientation * sign_ref > 0 else -t
    else:
        t = stepper.tangent(fac, t0 * orientation)
    # refactor bordered by the oriented tangent itself: the BP test (sign of det) of the
    # branch starts here, consistent with the next step, which is bordered by t
    try:
        fac = factorize(fac.F_u, fac.F_lam, stepper.w * t)
    except np.linalg.LinAlgError:
        return None, "the starting point is singular in its own tangent direction"
    return stepper.evaluate(z, t, fac, it), ""

def tangent_angle(t1, t2, w) -> float:
    c = float(np.sum(w * t1 * t2)) / (wnorm(t1, w) * wnorm(t2, w))
    return math.acos(max(-1.0, min(1.0, c)))


def next_ds(ds, iterations, angle, s: ContinuationSettings) -> float:
    """Grow after easy steps, shrink after hard ones or strong turning."""
    if iterations <= 2:
        factor = 1.5
    elif iterations <= 3:
        factor = 1.2
    elif iterations <= 5:
        factor = 1.0
    else:
        factor = 0.6
    if angle > 0.5 * s.max_angle:
        factor = min(factor, 0.7)
    return min(max(ds * factor, s.ds_min), s.ds_max)

