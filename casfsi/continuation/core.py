"""Pseudo-arclength continuation: the one predictor-corrector every continuation problem uses.

A problem (equilibria, periodic orbits, ...) implements :class:`ContinuationProblem`: residual
F(u, λ) and its sparse Jacobian, stability, test functions and a record of each point. This
module follows the solution curve of F(u, λ) = 0 in the extended space z = (u, λ):

* tangent τ: null vector of [F_u F_λ], from the bordered system
  ``[[F_u, F_λ], [(Wτ_prev)ᵀ]] τ = [0, 1]`` (W the arclength weights), normalised ``τᵀWτ = 1``;
* predictor z_pred = z + ds·τ; corrector on the augmented system
  ``F(z) = 0, (Wτ)ᵀ(z − z_a) − ds = 0`` by Newton with a sparse LU (``scipy.sparse.linalg.splu``)
  or by IPOPT (``casadi.nlpsol``) on the same square system with its exact sparse Jacobian;
* the factorisation at the converged point gives, at no extra cost, the new tangent and the
  branch-point test: the sign of det of the bordered Jacobian (log|det| from the LU diagonal);
* step control from the corrector iteration count and the tangent angle, halving on failure
  down to ``ds_min``; so is a step whose corrector moves further than ds from the predictor
  (branch jumping), and a step across which the number of unstable eigenvalues/multipliers
  changes by 2 or more and by more than the sign changes of the test functions explain (two
  events in one step, e.g. two BPs, which a sign test cannot see);
* events: test functions at every accepted point (LP: the λ-component of τ; BP: sign det;
  problem-specific HB, PD, TR); a sign change is located by Brent's method in the arclength
  s of the step, every trial point corrected onto the branch on the hyperplane
  (Wτ_a)ᵀ(z − z_a) = s from the chord predictor, to ``locate_tol`` in s (so λ to
  |τ_λ|·locate_tol, and to O(locate_tol²) at a fold), unless ``problem.locate`` does it;
  ``problem.special_data`` adds data (Hopf ω, eigenvectors) or rejects a false event;
* leaving [lam_min, lam_max], the last point is located exactly on the bound (same method);
* a branch that returns to its first point is a closed loop (status "done");
* branch switching at a BP (:func:`switch_branch`) from the 2-dimensional null space of
  [F_u F_λ] and the algebraic bifurcation equation (second derivatives by central
  differences of the Jacobian), falling back to the orthogonal-tangent rule; the first point
  is corrected off the BP, where the bordered matrix is singular, and accepted next to its
  predictor or on a curve leaving the BP along d (deviation quadratic in the step), so badly
  scaled units (coordinates in m ~1e-3, λ ~10) need no tiny ds_min.

Results (:class:`Branch`) keep every computed point; numerical failures are reported in
``Branch.status`` and ``Branch.message`` (naming the remedy), never raised.

>>> from casfsi.continuation import ContinuationSettings  # doctest: +SKIP
>>> branch = continue_branch(problem, u0, 0.0, ContinuationSettings(ds=0.01))  # doctest: +SKIP

See :func:`continue_branch` for a runnable example.
"""
from __future__ import annotations

import abc
import dataclasses
import enum
import math
import os
import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

from .branch import Branch, BranchPoint, PointKind, SpecialPoint, Stability

__all__ = ["Corrector", "ContinuationSettings", "ContinuationProblem", "continue_branch",
           "switch_branch", "resume_branch", "next_step_size", "PointKind", "Stability", "Branch",
           "BranchPoint", "SpecialPoint"]


class Corrector(enum.Enum):
    """Corrector of the pseudo-arclength step."""
    NEWTON = "newton"
    IPOPT = "ipopt"


ALL_KINDS = frozenset(PointKind)


@dataclass(frozen=True)
class ContinuationSettings:
    """Settings of one continuation run; variants by ``dataclasses.replace``.

    Parameters
    ----------
    ds : float, initial arclength step (units of the weighted (u, λ) norm); its sign times
        ``direction`` gives the initial orientation
    ds_min, ds_max : float, bounds of |ds|; the run stops with ``"min_step"`` below ds_min
    max_steps : int, maximum number of continuation steps
    newton_tol : float, corrector tolerance on ‖F‖∞ and on the last Newton step ‖δz‖∞
        (relative to 1 + ‖z‖∞)
    newton_max_iter : int, corrector iterations before the step is declared failed
    corrector : Corrector (or ``"newton"``/``"ipopt"``)
    max_angle : float, largest accepted angle between consecutive tangents, rad
    direction : +1 (λ increasing at the start) or -1; ignored when a start tangent is given
        (then the sign of ds alone orients)
    lam_min, lam_max : float, the run stops with ``"left_range"`` on leaving [lam_min, lam_max]
        (the last point is located exactly on the bound)
    detect : frozenset of PointKind (or their names) to detect and locate
    locate_tol : float, arclength tolerance of event location
    locate_max_iter : int, iterations of the event location before status ``"approximate"``
    progress : bool, progress on stderr (:mod:`casfsi.progress`: a tqdm bar on a terminal
        with tqdm installed, else one line every ``progress_every`` steps and every 30 s):
        steps, λ as % of [lam_min, lam_max] when finite, ETA
    progress_every : int
    stop_at : frozenset of PointKind, stop the run (status ``"stopped_at"``) at the first
        located point of these kinds
    checkpoint : str or None, path of a ``.npz`` file to which the branch is saved every
        ``checkpoint_every`` steps (status ``"checkpoint"``) and at the end (final status);
        an interrupted run continues with ``resume_branch(Branch.load(path), problem=...)``
    checkpoint_every : int, steps between checkpoints
    lam_weight : float > 0, extra arclength weight of λ (AUTO-07p's THL), multiplying the
        problem's weight of λ: with λ in physical units, (1/Δλ)² makes the steps fractions of
        a parameter range Δλ

    >>> s = ContinuationSettings(ds=0.01, ds_max=0.1, detect={"LP", "HB"})
    >>> sorted(k.value for k in s.detect)
    ['HB', 'LP']
    """
    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.1
    max_steps: int = 200
    newton_tol: float = 1e-10
    newton_max_iter: int = 10
    corrector: Corrector = Corrector.NEWTON
    max_angle: float = 0.5
    direction: int = 1
    lam_min: float = -math.inf
    lam_max: float = math.inf
    detect: frozenset = ALL_KINDS
    locate_tol: float = 1e-10
    locate_max_iter: int = 60
    progress: bool = False
    progress_every: int = 10
    stop_at: frozenset = frozenset()
    checkpoint: str | None = None
    checkpoint_every: int = 50
    lam_weight: float = 1.0

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if self.checkpoint is not None:
            set_("checkpoint", os.fspath(self.checkpoint))
        set_("corrector", _as_corrector(self.corrector))
        set_("detect", _as_kinds(self.detect, "detect"))
        set_("stop_at", _as_kinds(self.stop_at, "stop_at"))
        for name in ("ds", "ds_min", "ds_max", "newton_tol", "max_angle", "locate_tol",
                     "lam_min", "lam_max", "lam_weight"):
            set_(name, float(getattr(self, name)))
        if not (self.lam_weight > 0 and math.isfinite(self.lam_weight)):
            raise ValueError(f"lam_weight must be finite and > 0, got {self.lam_weight}")
        if self.ds == 0 or not math.isfinite(self.ds):
            raise ValueError(f"ds must be finite and nonzero, got {self.ds}")
        if not self.ds_min > 0:
            raise ValueError(f"ds_min must be > 0, got {self.ds_min}")
        if self.ds_max < abs(self.ds):
            raise ValueError(f"ds_max={self.ds_max:g} < |ds|={abs(self.ds):g}")
        if abs(self.ds) < self.ds_min:
            raise ValueError(f"|ds|={abs(self.ds):g} < ds_min={self.ds_min:g}")
        for name in ("max_steps", "newton_max_iter", "locate_max_iter", "progress_every",
                     "checkpoint_every"):
            val = getattr(self, name)
            if isinstance(val, bool) or int(val) != val or val < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {val!r}")
            set_(name, int(val))
        if not self.newton_tol > 0:
            raise ValueError(f"newton_tol must be > 0, got {self.newton_tol}")
        if not self.locate_tol > 0:
            raise ValueError(f"locate_tol must be > 0, got {self.locate_tol}")
        if not 0 < self.max_angle <= math.pi:
            raise ValueError(f"max_angle must be in (0, pi] rad, got {self.max_angle}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")
        if not self.lam_min < self.lam_max:
            raise ValueError(f"lam_min={self.lam_min:g} must be < lam_max={self.lam_max:g}")

    @classmethod
    def from_mapping(cls, mapping, ignore=(), **overrides) -> "ContinuationSettings":
        """Settings from a mapping (e.g. a case's ``[continuation]`` table) plus keyword
        overrides; keys that are neither settings nor in ``ignore`` (e.g. ``("ntst", "ncol")``,
        read elsewhere) raise ValueError listing the valid names.

        >>> ContinuationSettings.from_mapping({"ds": 0.02, "ntst": 40}, ignore=("ntst",)).ds
        0.02
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(mapping) - set(names) - set(ignore))
        if unknown:
            raise ValueError(f"unknown continuation settings {unknown}; valid: {names}")
        kw = {k: v for k, v in mapping.items() if k in names}
        kw.update(overrides)
        return cls(**kw)


def _as_corrector(value) -> Corrector:
    if isinstance(value, Corrector):
        return value
    try:
        return Corrector(str(value).lower())
    except ValueError:
        raise ValueError(f"corrector must be one of {[c.value for c in Corrector]}, "
                         f"got {value!r}") from None


def _as_kinds(values, name) -> frozenset:
    if isinstance(values, (str, PointKind)):
        values = [values]
    out = set()
    for v in values:
        try:
            out.add(v if isinstance(v, PointKind) else PointKind(str(v).upper()))
        except ValueError:
            raise ValueError(f"{name}: unknown point kind {v!r}; valid: "
                             f"{[k.value for k in PointKind]}") from None
    return frozenset(out)


class ContinuationProblem(abc.ABC):
    """What a continuation problem provides to :func:`continue_branch`.

    Attributes
    ----------
    system : System
    param : str, name of the continuation parameter λ
    n : int, number of unknowns u (λ excluded)

    Subclasses implement the abstract methods; ``adapt``, ``locate``, ``weights``,
    ``special_data`` and ``describe`` have defaults.

    The contract, as the core uses it:

    * ``residual``/``jacobian`` are called at every Newton iteration; ``stability`` and
      ``test_functions`` once per accepted, located or rejected-step point and per trial
      point of the location of the problem's own events (HB, PD, TR, or an LP/BP test it
      overrides), not at the trial points of the core's LP/BP and range-end locations;
      ``record`` once per stored point.
    * Test functions: the core computes LP (λ-component of the tangent) and BP (sign of
      det [F_u F_λ; (Wτ)ᵀ]) itself; a problem adds its own kinds (HB, PD, TR) and may
      override LP or BP by returning those keys. A sign change between two accepted points
      is an event. Every change of ``n_unstable`` between accepted points must be explained
      by the events located there and accepted by the problem (HB and TR count 2, other
      kinds 1; a rejected candidate counts 0, a sign change of a kind not in ``detect`` its
      count): the step is halved while the excess is 2 or more (an excess of 1 is a value on
      the stability threshold), down to max(4·ds_min, 1e-3·|ds|), and a remaining excess is
      a branch warning. Keep n_unstable consistent with the test functions (e.g. exclude
      the trivial Floquet multiplier).
    * ``locate(kind, a, b, settings)`` may return a BranchPoint at the event (between the
      BranchPoints a and b), None for the core's Brent location in arclength, or False when
      the sign change is not an event of that kind (e.g. an HB test changing sign at a
      neutral saddle): it is then neither located nor reported, a warning is kept.
    * ``special_data(kind, point, F_u)`` returns extra data for the located point (dict) or
      None to reject the event (it is then not reported; a warning is kept on the branch).
    * ``adapt(u, lam)`` runs after each accepted point; it returns a replacement u of the
      same size n (the problem's own state, e.g. its mesh, may change) or None. The core then
      re-corrects the point, rebuilds the IPOPT corrector and re-reads ``weights()``.
      Raising ValueError/RuntimeError/ArithmeticError ends the run with "adapt_failed".
    * ``weights()`` are positive arclength weights W of (u, λ), length n + 1 (or n, λ then
      weighted 1); tangents are unit in the W-norm and the steps ds are W-norm lengths.
    """
    system = None
    param: str = ""
    n: int = 0

    @abc.abstractmethod
    def residual(self, u, lam) -> np.ndarray:
        """F(u, λ), shape (n,)."""

    @abc.abstractmethod
    def jacobian(self, u, lam):
        """(F_u as scipy.sparse.csc_matrix (n, n), F_λ as ndarray (n,))."""

    @abc.abstractmethod
    def stability(self, u, lam, F_u) -> Stability:
        """Stability of the point (eigenvalues of F_u, or Floquet multipliers)."""

    @abc.abstractmethod
    def test_functions(self, u, lam, F_u, stab) -> dict:
        """Problem-specific test functions {PointKind: float}; a sign change between two
        accepted points marks an event. LP and BP are computed by the core (a value given
        here overrides the core's)."""

    @abc.abstractmethod
    def record(self, u, lam) -> dict:
        """{'amplitude': {label: ..}, 'max': {..}, 'min': {..}, 'norm': float, ...}."""

    @abc.abstractmethod
    def params(self, lam) -> np.ndarray:
        """Full parameter vector of the System at λ."""

    @abc.abstractmethod
    def casadi_residual(self) -> ca.Function:
        """Symbolic F as a ca.Function (u, lam) -> F, for the IPOPT corrector."""

    def adapt(self, u, lam):
        """Hook after each accepted point (e.g. mesh adaptation): new u, or None."""
        return None

    def locate(self, kind, a, b, settings):
        """Specialised location of an event of ``kind`` between BranchPoints a and b;
        None lets the core locate it on the test function, False rejects the sign change
        (not an event of this kind) without location."""
        return None

    def weights(self):
        """Arclength weights, shape (n+1,) (or (n,), λ then weighted 1); None: all ones."""
        return None

    def special_data(self, kind, point, F_u) -> dict | None:
        """Extra data stored with a located special point (e.g. Hopf ω, eigenvector);
        None rejects the event (a false detection, e.g. a neutral saddle for HB)."""
        return {}

    def describe(self) -> dict:
        """A JSON-ready description stored with the branch."""
        return {"class": type(self).__name__, "param": self.param, "n": int(self.n)}


# ====================================================================== linear algebra
@dataclass
class _Factor:
    """LU of the bordered Jacobian [[F_u, F_λ], [cᵀ]] at one point, with det sign/log."""
    lu: object
    F_u: sp.csc_matrix
    F_lam: np.ndarray
    sign: float
    logdet: float

    def solve(self, rhs):
        return self.lu.solve(rhs)


def _bordered(F_u, F_lam, row) -> sp.csc_matrix:
    n = F_u.shape[0]
    col = sp.csc_matrix(np.asarray(F_lam, float).reshape(n, 1))
    row = np.asarray(row, float).reshape(1, n + 1)
    return sp.bmat([[F_u, col], [sp.csc_matrix(row[:, :n]), sp.csc_matrix(row[:, n:])]],
                   format="csc")


def _perm_parity(perm) -> int:
    """Sign (+1/-1) of a permutation given as an index array: (-1)^(n - number of cycles).

    The cycles are the connected components of the graph i -> perm[i] (counted in C by scipy).
    """
    perm = np.asarray(perm)
    n = perm.size
    graph = sp.csr_matrix((np.ones(n, dtype=np.int8), (np.arange(n), perm)), shape=(n, n))
    n_cycles = connected_components(graph, directed=True, connection="weak")[0]
    return -1 if (n - n_cycles) % 2 else 1


def _factor(F_u, F_lam, row) -> _Factor:
    """Sparse LU of the bordered matrix; raises np.linalg.LinAlgError when singular.

    A problem with structured linear algebra attaches ``F_u.factor_bordered(F_lam, row)``
    (returning a :class:`_Factor`) to its Jacobian, e.g. the condensed collocation matrix."""
    hook = getattr(F_u, "factor_bordered", None)
    if hook is not None:
        return hook(F_lam, row)
    A = _bordered(sp.csc_matrix(F_u), F_lam, row)
    try:
        # column ordering on A + Aᵀ and a diagonal-preferring threshold: the bordered collocation
        # matrices are nearly block diagonal, for which this is 15-25 % faster than COLAMD
        lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
    except RuntimeError as err:  # "Factor is exactly singular"
        raise np.linalg.LinAlgError(str(err)) from None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise np.linalg.LinAlgError("singular bordered Jacobian")
    sign = float(np.prod(np.sign(d))) * _perm_parity(lu.perm_r) * _perm_parity(lu.perm_c)
    return _Factor(lu, sp.csc_matrix(F_u), np.asarray(F_lam, float), sign,
                   float(np.sum(np.log(np.abs(d)))))


def _wnorm(v, w) -> float:
    return float(np.sqrt(np.sum(w * v * v)))


# ====================================================================== the stepper
@dataclass
class _State:
    """A converged point with its factorisation (bordered by ``row``) and test data."""
    z: np.ndarray
    tangent: np.ndarray
    factor: _Factor
    iterations: int
    stability: Stability | None = None
    tests: dict = dataclasses.field(default_factory=dict)
    bp_from_problem: bool = False
    #: the problem's own test-function kinds; ``partial``: stability and the problem's tests
    #: not computed yet (a trial point of a location that needs only LP/BP or its position)
    problem_kinds: frozenset = frozenset()
    partial: bool = False


class _Stepper:
    """Corrector, tangent and evaluation of one point, shared by the run and the locators."""

    def __init__(self, problem: ContinuationProblem, settings: ContinuationSettings):
        self.problem, self.settings = problem, settings
        self.n = int(problem.n)
        self.w = self._weights()
        self._ipopt = None
        self.warnings: list[str] = []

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
        s = self.settings
        n = self.n
        z = np.array(z, float)
        dz_prev = math.inf
        for it in range(s.newton_max_iter + 1):
            G = self._augmented(z, row, rhs_value, z_base)
            if not np.all(np.isfinite(G)):
                return None, None, it, "residual is not finite"
            F_u, F_lam = self.problem.jacobian(z[:n], z[n])
            try:
                fac = _factor(F_u, F_lam, row)
            except np.linalg.LinAlgError:
                return None, None, it, "singular augmented Jacobian"
            dz = fac.solve(-G)
            if it > 0 and np.max(np.abs(G)) <= s.newton_tol \
                    and np.max(np.abs(dz)) > dz_prev:
                # converged residual and a non-contracting update: at a (nearly) singular
                # point, e.g. a BP, further steps only amplify rounding errors
                return z, fac, it, ""
            dz_prev = np.max(np.abs(dz))
            step = np.max(np.abs(dz)) / (1.0 + np.max(np.abs(z)))
            # converged: a small step and a small residual, or a step far below the tolerance
            # (then the residual is the rounding error of a badly scaled F)
            if step <= s.newton_tol and (np.max(np.abs(G)) <= s.newton_tol
                                         or step <= 1e-3 * s.newton_tol):
                return z + dz, fac, it, ""
            if it == s.newton_max_iter:
                break
            z = z + dz
        return None, None, s.newton_max_iter, (
            f"Newton did not converge in {s.newton_max_iter} iterations "
            f"(‖G‖∞={np.max(np.abs(G)):.2e})")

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
        opts = {**verbosity.ipopt_options(), "ipopt.tol": s.newton_tol * 1e-2, "ipopt.constr_viol_tol": s.newton_tol,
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
            fac = _factor(F_u, F_lam, row)
        except np.linalg.LinAlgError:
            return None, None, it, "singular augmented Jacobian at the IPOPT solution"
        return z, fac, it, ""

    # ------------------------------------------------------------------ tangent, tests
    def tangent(self, fac: _Factor, orient) -> np.ndarray:
        """Null vector of [F_u F_λ] from the bordered factorisation, ‖τ‖_W = 1, τ·W·orient > 0."""
        rhs = np.zeros(self.n + 1)
        rhs[-1] = 1.0
        t = fac.solve(rhs)
        t = t / _wnorm(t, self.w)
        if orient is not None and float(np.sum(self.w * t * orient)) < 0:
            t = -t
        return t

    def evaluate(self, z, tangent, fac, iterations, partial: bool = False) -> _State:
        """Stability and test functions of a converged point; with ``partial``, only the
        core's LP and BP tests (no eigenvalue or Floquet solve), completed by
        :meth:`complete` where the point is kept."""
        n = self.n
        tests = {PointKind.LP: float(tangent[n]), PointKind.BP: float(fac.sign)}
        st = _State(z, tangent, fac, iterations, None, tests, partial=True)
        return st if partial else self.complete(st)

    def complete(self, st: _State) -> _State:
        """``st`` with stability and the problem's test functions (itself when complete)."""
        if not st.partial:
            return st
        n = self.n
        u, lam = st.z[:n], float(st.z[n])
        stab = self.problem.stability(u, lam, st.factor.F_u)
        extra = self.problem.test_functions(u, lam, st.factor.F_u, stab) or {}
        extra = {PointKind(k): float(v) for k, v in extra.items()}
        tests = {**st.tests, **extra}
        return _State(st.z, st.tangent, st.factor, st.iterations, stab, tests,
                      PointKind.BP in extra, frozenset(extra))

    def point(self, st: _State) -> BranchPoint:
        n = self.n
        u, lam = st.z[:n].copy(), float(st.z[n])
        names = self.problem.system.param_names
        prm = np.asarray(self.problem.params(lam), float)
        return BranchPoint(u=u, lam=lam, tangent=st.tangent.copy(),
                           params={k: float(v) for k, v in zip(names, prm)},
                           record=self.problem.record(u, lam), stability=st.stability,
                           tests=dict(st.tests), iterations=int(st.iterations))

    def step(self, a: _State, ds):
        """One predictor-corrector step of arclength ds from state a: _State or (None, msg)."""
        row = self.w * a.tangent
        z_pred = a.z + ds * a.tangent
        z, fac, it, msg = self.correct(z_pred, row, ds, a.z)
        if z is None:
            return None, msg
        jump = _wnorm(z - z_pred, self.w)
        if jump > ds:  # the corrector moved further than the step: jumping to another branch?
            return None, f"the corrector moved {jump / ds:.3g}·ds from the predictor"
        t = self.tangent(fac, a.tangent)
        return self.evaluate(z, t, fac, it), ""


# ====================================================================== event location
def _test_value(kind, st: _State, ref: _State) -> float:
    """Test value of ``kind`` at st; the BP determinant is scaled by the reference's |det|."""
    if kind is PointKind.BP and not st.bp_from_problem:
        return st.factor.sign * math.exp(min(max(st.factor.logdet - ref.factor.logdet, -700.0),
                                             700.0))
    return st.tests.get(kind, math.nan)


class _LocateFailure(Exception):
    """A trial point of an event location did not converge (internal)."""


def _locate(stepper: _Stepper, kind, a: _State, b: _State, ds):
    """Zero of the test function of ``kind`` between a and b: (state, status, data)."""
    row = stepper.w * a.tangent
    # a re-factorised with the bordering row of b (a's tangent): det signs are comparable
    a0 = _State(a.z, a.tangent, _factor(a.factor.F_u, a.factor.F_lam, row), a.iterations,
                a.stability, a.tests, a.bp_from_problem, a.problem_kinds)
    # the core's LP and BP tests need no stability at the trial points (unless the problem
    # gives its own LP/BP test): only the located point is completed
    core_test = kind in (PointKind.LP, PointKind.BP) and kind not in a.problem_kinds
    return _locate_zero(stepper, a0, b, ds, lambda st: _test_value(kind, st, a0),
                        partial=core_test)


def _locate_zero(stepper: _Stepper, a: _State, b: _State, ds, value, partial: bool = False):
    """Zero of ``value(state)`` along the step a -> b by Brent's method in arclength.

    Trial points are corrected onto the branch on the hyperplane (Wτ_a)ᵀ(z − z_a) = s, the
    parametrisation by which b was computed (s = ds at b), from the chord predictor. ``b``
    must be factorised with the bordering row Wτ_a. With ``partial`` (``value`` needs only
    z, the tangent and the factorisation), trial points skip the stability and the problem's
    test functions; the returned state is always complete. Returns (state, status, data) with
    status "located" (bracket below ``locate_tol`` in s) or "approximate" (``data["message"]``).
    """
    s_set = stepper.settings
    row = stepper.w * a.tangent
    ds = float(ds)
    cache = {0.0: a, ds: b}

    def state_at(s):
        s = float(s)
        if s not in cache:
            # an exactly singular bordered matrix (the BP itself, hit by the secant) fails
            # the corrector: retry a quarter tolerance away, well inside the requested accuracy
            for shift in (0.0, 0.25, -0.25):
                sv = s + shift * s_set.locate_tol
                z, fac, nit, msg = stepper.correct(a.z + (sv / ds) * (b.z - a.z), row, sv, a.z)
                if z is not None:
                    break
            if z is None:
                raise _LocateFailure(msg)
            cache[s] = stepper.evaluate(z, stepper.tangent(fac, a.tangent), fac, nit,
                                        partial=partial)
        return cache[s]

    def best():
        return stepper.complete(min(cache.values(), key=lambda st: abs(value(st))
                                    if math.isfinite(value(st)) else math.inf))

    def g(s):
        v = float(value(state_at(s)))
        if not math.isfinite(v):
            raise _LocateFailure(f"the test function is undefined at s={s:.3g}")
        return v

    g0, g1 = value(a), value(b)
    if g0 == 0.0:
        return a, "located", {"iterations": 0, "s": 0.0, "test": 0.0}
    if g1 == 0.0:
        return b, "located", {"iterations": 0, "s": ds, "test": 0.0}
    if not g0 * g1 < 0:  # same sign (or undefined) after re-evaluation
        return best(), "approximate", {"message": "the test function has no sign change "
                                                  "between the bracket ends on re-evaluation"}
    try:
        root, res = scipy.optimize.brentq(g, 0.0, ds,
                                          xtol=s_set.locate_tol, rtol=4 * np.finfo(float).eps,
                                          maxiter=s_set.locate_max_iter, full_output=True,
                                          disp=False)
    except _LocateFailure as err:
        return best(), "approximate", {"message": f"location failed ({err}); lower ds_max "
                                                  f"or check the problem near this point"}
    st = stepper.complete(state_at(root))
    data = {"iterations": int(res.iterations), "s": float(root), "test": float(value(st))}
    if not res.converged:
        data["message"] = (f"no convergence in locate_max_iter={s_set.locate_max_iter} "
                           f"iterations; raise locate_max_iter or locate_tol")
        return st, "approximate", data
    return st, "located", data


# ====================================================================== the run
def _initial_state(stepper: _Stepper, u0, lam0, tangent, orientation):
    """Correct (u0, λ0) onto the branch and compute its tangent: (_State, msg)."""
    n = stepper.n
    z0 = np.append(np.asarray(u0, float).reshape(-1), float(lam0))
    if z0.size != n + 1:
        raise ValueError(f"u0 has {z0.size - 1} entries, the problem has n={n} unknowns")
    if tangent is not None:
        t0 = np.asarray(tangent, float).reshape(-1)
        if t0.size != n + 1:
            raise ValueError(f"tangent must have n+1={n + 1} entries, got {t0.size}")
        t0 = t0 / _wnorm(t0, stepper.w)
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
        fac = _factor(fac.F_u, fac.F_lam, stepper.w * t)
    except np.linalg.LinAlgError:
        return None, "the starting point is singular in its own tangent direction"
    return stepper.evaluate(z, t, fac, it), ""


def continue_branch(problem: ContinuationProblem, u0, lam0,
                    settings: ContinuationSettings | None = None, tangent=None) -> Branch:
    """Follow the branch of F(u, λ) = 0 through (u0, λ0) by pseudo-arclength continuation.

    Parameters
    ----------
    problem : ContinuationProblem
    u0 : array (n,), initial guess, corrected at fixed λ0 (or, with ``tangent``, on the
        hyperplane through (u0, λ0) normal to it)
    lam0 : float, initial λ
    settings : ContinuationSettings (None: the defaults)
    tangent : array (n+1,) or None, initial direction (e.g. ``point.tangent`` to restart);
        the first step goes along it for ds > 0, against it for ds < 0 (``direction`` is
        ignored, so a restart with the branch's own settings continues forwards)

    Returns
    -------
    Branch, with status ``"done"`` (closed loop: back at the first point), ``"max_steps"``,
    ``"left_range"`` (the last point lies exactly on the bound), ``"min_step"``,
    ``"no_convergence"``, ``"adapt_failed"`` or ``"stopped_at"`` and all computed points.

    >>> import casadi as ca
    >>> from casfsi import System
    >>> from casfsi.continuation import EquilibriumProblem
    >>> x, p = ca.SX.sym("x"), ca.SX.sym("lam")
    >>> s = System.from_expr(p + x**2, x, p, param_names=["lam"], defaults=[-1.0],
    ...                      compile=False)
    >>> br = continue_branch(EquilibriumProblem(s, "lam"), [-1.0], -1.0,
    ...                      ContinuationSettings(ds=0.05, lam_min=-1.0, lam_max=1.0))
    >>> br.status, abs(br.of_kind("LP")[0].point.lam) < 1e-10, round(float(br.points[-1].u[0]), 9)
    ('left_range', True, 1.0)
    """
    settings = ContinuationSettings() if settings is None else settings
    if not isinstance(settings, ContinuationSettings):
        raise ValueError(f"settings must be a ContinuationSettings, got {type(settings).__name__}")
    if not settings.lam_min <= float(lam0) <= settings.lam_max:
        raise ValueError(f"lam0={float(lam0):g} is outside [lam_min, lam_max] = "
                         f"[{settings.lam_min:g}, {settings.lam_max:g}]")
    stepper = _Stepper(problem, settings)
    clock = _Clock()
    # with a tangent (a restart), sign(ds) alone orients: the branch's own settings continue
    # forwards whatever their ``direction``; without one, direction·sign(ds) orients in λ
    orientation = (1 if settings.ds > 0 else -1) * (settings.direction if tangent is None else 1)
    first, msg = _initial_state(stepper, u0, lam0, tangent, orientation)
    if first is None:
        return _finish(stepper, [], [], "no_convergence", msg, clock, 0)
    return _run(stepper, first, clock)


def _run(stepper: _Stepper, first: _State, clock) -> Branch:
    s = stepper.settings
    problem = stepper.problem
    n = stepper.n
    points = [stepper.point(first)]
    special: list[SpecialPoint] = []
    a = first
    ds = abs(s.ds)
    status, message, steps = "max_steps", f"reached max_steps={s.max_steps}", 0
    bar = _progress_header(problem, s) if s.progress else None
    while steps < s.max_steps:
        b, msg = stepper.step(a, ds)
        angle = _angle(a.tangent, b.tangent, stepper.w) if b is not None else 0.0
        if b is None or angle > s.max_angle:
            why = msg if b is None else f"tangent turned {angle:.3f} rad > max_angle"
            if ds <= s.ds_min * (1 + 1e-12):
                status = "min_step"
                message = (f"step {steps + 1}: corrector failed at |ds| = ds_min={s.ds_min:g} "
                           f"({why}) near {problem.param}={a.z[n]:.6g}; lower ds_min, raise "
                           f"newton_max_iter or max_angle, or check the problem")
                break
            ds = max(0.5 * ds, s.ds_min)
            continue
        refinable = ds > max(4 * s.ds_min, 1e-3 * abs(s.ds))
        if refinable and _unexplained(a, b, _sign_change_count(a, b)) >= 2:
            # even if every sign change were an event the count changed more (e.g. two BPs
            # in one step, invisible to a sign test): halve ds before locating anything
            ds = max(0.5 * ds, s.ds_min)
            continue
        step_ds = ds
        lam_b = float(b.z[n])
        left = not s.lam_min <= lam_b <= s.lam_max
        if left:  # end exactly on the bound that was crossed
            bound = s.lam_max if lam_b > s.lam_max else s.lam_min
            end, estatus, _ = _locate_zero(stepper, a, b, ds, lambda st: st.z[n] - bound,
                                           partial=True)
            step_ds = float(np.sum(stepper.w * a.tangent * (end.z - a.z)))
            b = end
        mark = len(stepper.warnings)
        events = _accepted_events(stepper, a, b, step_ds)
        excess = _unexplained(a, b, _explained_count(stepper, a, b, events))
        if excess >= 2 and refinable:
            # the located and accepted events do not account for the change of the unstable
            # count (e.g. a rejected Hopf candidate beside two real crossings): refine the step
            del stepper.warnings[mark:]  # the discarded location's warnings
            ds = max(0.5 * ds, s.ds_min)
            continue
        if excess >= 2:
            stepper.warnings.append(
                f"between {problem.param}={a.z[n]:.6g} and {b.z[n]:.6g} the number of "
                f"unstable values changed from {a.stability.n_unstable} to "
                f"{b.stability.n_unstable}, {excess} more than the detected events explain "
                f"(step refined to |ds| = {ds:.3g}); lower ds and ds_min to resolve them")
        steps += 1
        stop = _record_events(stepper, points, special, a, b, events)
        if stop is not None:
            status = "stopped_at"
            message = f"stopped at the first {stop.value} (settings.stop_at)"
            break
        if left:
            _append_once(stepper, points, b)
            status = "left_range"
            message = f"{problem.param} reached the bound {bound:.10g} of [{s.lam_min:g}, " \
                      f"{s.lam_max:g}]"
            break
        b, ok, msg = _adapt(stepper, b)
        _append_once(stepper, points, b)
        if not ok:
            status, message = "adapt_failed", f"step {steps}: {msg}"
            break
        if bar is not None:
            _progress_line(bar, steps, points[-1], ds, b, problem.param, s, points[0].lam)
        if s.checkpoint is not None and steps % s.checkpoint_every == 0:
            _save_checkpoint(stepper, points, special, clock, steps)
        if steps >= 5 and _wnorm(b.z - first.z, stepper.w) < 0.75 * ds \
                and float(np.sum(stepper.w * b.tangent * first.tangent)) > 0.5:
            status = "done"
            message = f"closed loop: back at the first point after {steps} steps"
            break
        ds = _next_ds(ds, b.iterations, angle, s)
        a = b
    if bar is not None:
        bar.close(f"{status} after {steps} steps")
    return _finish(stepper, points, special, status, message, clock, steps)


_EVENT_COUNT = {PointKind.HB: 2, PointKind.TR: 2}  #: unstable values gained/lost per event


def _event_count(kind) -> int:
    """Unstable values an event of ``kind`` changes: a complex pair (HB, TR) 2, others 1."""
    return _EVENT_COUNT.get(kind, 1)


def _sign_change_count(a: _State, b: _State) -> int:
    """Unstable values the sign changes of the test functions between a and b could account
    for, were each of them an event: an upper bound of :func:`_explained_count`."""
    return sum(_event_count(k) for k, g in b.tests.items()
               if a.tests.get(k) is not None and a.tests[k] * g < 0)


def _explained_count(stepper: _Stepper, a: _State, b: _State, events) -> int:
    """Unstable values the events between a and b account for: each located event accepted
    by the problem (a rejected candidate, e.g. the HB test through a neutral saddle, explains
    nothing), plus the sign changes of kinds not in ``settings.detect`` (not located by
    choice)."""
    detect = stepper.settings.detect
    located = sum(_event_count(ev[2]) for ev in events)
    skipped = sum(_event_count(k) for k, g in b.tests.items()
                  if k not in detect and a.tests.get(k) is not None and a.tests[k] * g < 0)
    return located + skipped


def _unexplained(a: _State, b: _State, explained: int) -> int:
    """How much more n_unstable changes between a and b than ``explained`` accounts for (0
    when the change is explained or a stability is missing).

    Each event changes n_unstable by its count, so |Δn| <= the sum of the counts. An excess
    of 1 is left alone by the callers: an odd number of real crossings flips the sign of
    the BP (or LP) determinant and is located, so a lone extra unit is an eigenvalue
    sitting on the stability threshold (e.g. at the start of a switched branch, at the BP
    itself). An excess of 2 or more is a missed event: two real crossings in one step (the
    determinant sign unchanged), or a pair crossing whose test sign change was rejected.
    """
    if a.stability is None or b.stability is None:
        return 0
    return max(0, abs(b.stability.n_unstable - a.stability.n_unstable) - int(explained))


def _append_once(stepper: _Stepper, points, b: _State) -> None:
    """Append b, unless an event was located exactly at b (then it is the last point)."""
    if not (points and np.array_equal(points[-1].z, b.z)):
        points.append(stepper.point(b))


def _accepted_events(stepper: _Stepper, a: _State, b: _State, ds) -> list:
    """The events located between a and b that the problem accepts (``special_data`` not
    None), in arclength order: [(BranchPoint, _State, kind, status, data)]."""
    problem = stepper.problem
    out = []
    for st, kind, sstatus, data in _events(stepper, a, b, ds):
        pt = stepper.point(st)
        extra = problem.special_data(kind, pt, st.factor.F_u)
        if extra is None:  # the problem rejects the event (e.g. a neutral saddle)
            stepper.warnings.append(f"{kind.value} candidate near {problem.param}="
                                    f"{pt.lam:.6g} rejected by the problem")
            continue
        if kind is PointKind.BP:
            extra = {**_bp_data(stepper, st), **extra}
        out.append((pt, st, kind, sstatus, {**data, **extra}))
    return out


def _record_events(stepper: _Stepper, points, special, a: _State, b: _State, events):
    """Append the accepted events between a and b (from :func:`_accepted_events`) to
    points/special; the first kind of ``settings.stop_at`` found (or None)."""
    problem, s, n = stepper.problem, stepper.settings, stepper.n
    for pt, st, kind, sstatus, data in events:
        points.append(pt)
        special.append(SpecialPoint(kind, len(points) - 1, pt, (float(a.z[n]), float(b.z[n])),
                                    sstatus, data))
        if s.progress:
            print(f"[casfsi] {kind.value} ({sstatus}) at {problem.param}={pt.lam:.12g}",
                  file=sys.stderr, flush=True)
        if kind in s.stop_at:
            return kind
    return None


def _adapt(stepper: _Stepper, b: _State):
    """Apply ``problem.adapt``; re-correct and re-evaluate on change: (state, ok, msg)."""
    n = stepper.n
    try:
        new = stepper.problem.adapt(b.z[:n], float(b.z[n]))
    except (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
        return b, False, f"problem.adapt raised {type(err).__name__}: {err}"
    if new is None:
        return b, True, ""
    new = np.asarray(new, float).reshape(-1)
    if new.size != n:
        return b, False, (f"adapt returned {new.size} unknowns, expected n={n}: the core "
                          f"needs a fixed size")
    stepper._ipopt = None  # the problem (e.g. its mesh) changed: rebuild the IPOPT corrector
    stepper.w = stepper._weights()  # and its arclength weights may have changed with it
    z_new = np.append(new, b.z[n])
    row = stepper.w * b.tangent
    z, fac, it, msg = stepper.correct(z_new, row, 0.0, z_new)
    if z is None:
        return b, False, f"correction after adapt failed ({msg}); disable or relax adaptation"
    t = stepper.tangent(fac, b.tangent)
    return stepper.evaluate(z, t, fac, it), True, ""


def _events(stepper: _Stepper, a: _State, b: _State, ds) -> list:
    """Locate the events between a and b, in arclength order: [(state, kind, status, data)]."""
    s = stepper.settings
    out = []
    for kind in sorted(s.detect, key=lambda k: k.value):
        ga, gb = a.tests.get(kind), b.tests.get(kind)
        if ga is None or gb is None or not (ga * gb < 0 or (gb == 0.0 and ga != 0.0)):
            continue
        pa, pb = stepper.point(a), stepper.point(b)
        custom = stepper.problem.locate(kind, pa, pb, s)
        if custom is False:  # not an event of this kind: rejected before any location
            stepper.warnings.append(f"{kind.value} candidate between {stepper.problem.param}="
                                    f"{pa.lam:.6g} and {pb.lam:.6g} rejected by the problem "
                                    f"(not located)")
            continue
        if custom is not None:
            try:
                st = _state_from_point(stepper, custom, a)
            except np.linalg.LinAlgError:  # exactly singular there: use the core's location
                custom = None
        if custom is not None:
            out.append((st, kind, "located", {"located_by": "problem"}, _arc(stepper, a, st)))
            continue
        st, status, data = _locate(stepper, kind, a, b, ds)
        if st is None:
            st, status = b, "approximate"
        if status == "located" and kind is not PointKind.BP:
            g_end = max(abs(ga), abs(gb))
            if abs(st.tests.get(kind, 0.0)) > 1e-6 * g_end:
                status = "approximate"
                data["message"] = ("the test function jumps here (no smooth zero): "
                                   "probably not a genuine crossing")
        if kind is PointKind.BP:
            st = dataclasses.replace(st, tangent=_bp_tangent(stepper, st, a, b))
        if status != "located":
            stepper.warnings.append(f"{kind.value} near {stepper.problem.param}="
                                    f"{st.z[-1]:.6g}: {data.get('message', '')}")
        out.append((st, kind, status, data, _arc(stepper, a, st)))
    out.sort(key=lambda item: item[-1])
    return [item[:4] for item in out]


def _bp_tangent(stepper: _Stepper, st: _State, a: _State, b: _State) -> np.ndarray:
    """Tangent of the known branch at a located BP.

    The bordered solve that gives tangents elsewhere is singular at a BP (every bordered
    matrix is: all cofactors of J vanish), so its result is dominated by the second null
    direction. Instead: the tangents of a and b, interpolated in arclength, projected onto
    the numerical null space of J (dense SVD), or W-orthogonalised against the second null
    vector from inverse iteration (large n).
    """
    w, n = stepper.w, stepper.n
    s_ab = _arc(stepper, a, b)
    theta = min(1.0, max(0.0, _arc(stepper, a, st) / s_ab)) if s_ab else 0.0
    t = a.tangent + theta * (b.tangent - a.tangent)
    if n + 1 <= _DENSE_NULL_MAX:
        J = np.column_stack([sp.csc_matrix(st.factor.F_u).toarray(), st.factor.F_lam])
        basis = scipy.linalg.svd(J)[2][-2:]
        t_null = basis.T @ (basis @ t)
    else:
        phi2, _ = _null_vectors(stepper, dataclasses.replace(st, tangent=t / _wnorm(t, w)))
        t_null = t - np.sum(w * t * phi2) * phi2
    t_null = t_null / _wnorm(t_null, w)
    return t_null if np.sum(w * t_null * a.tangent) > 0 else -t_null


def _arc(stepper, a: _State, st: _State) -> float:
    return float(np.sum(stepper.w * a.tangent * (st.z - a.z)))


def _state_from_point(stepper: _Stepper, pt: BranchPoint, a: _State) -> _State:
    z = pt.z
    F_u, F_lam = stepper.problem.jacobian(z[:-1], z[-1])
    fac = _factor(F_u, F_lam, stepper.w * a.tangent)
    t = np.asarray(pt.tangent, float) if pt.tangent is not None else stepper.tangent(fac, a.tangent)
    return _State(z, t, fac, pt.iterations, pt.stability, dict(pt.tests))  # BP from sign


def _angle(t1, t2, w) -> float:
    c = float(np.sum(w * t1 * t2)) / (_wnorm(t1, w) * _wnorm(t2, w))
    return math.acos(max(-1.0, min(1.0, c)))


def _next_ds(ds, iterations, angle, s: ContinuationSettings) -> float:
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


# ====================================================================== branch points
_DENSE_NULL_MAX = 400  #: null vectors at a BP by dense SVD up to this n + 1


def _null_vectors(stepper: _Stepper, st: _State):
    """Second right null vector φ2 (W-orthogonal to the tangent τ, ‖φ2‖_W = 1) and the left
    null vector ψ (‖ψ‖ = 1) of J = [F_u F_λ] at a BP.

    Dense SVD of J for n + 1 <= 400 (φ2 is the combination of the two smallest right singular
    vectors W-orthogonal to τ); otherwise two steps of inverse iteration with the (nearly
    singular) bordered matrix [J; (Wτ)ᵀ], whose null vector is exactly φ2.
    """
    n, w, t = stepper.n, stepper.w, st.tangent
    F_u, F_lam = st.factor.F_u, st.factor.F_lam
    if n + 1 <= _DENSE_NULL_MAX:
        J = np.column_stack([sp.csc_matrix(F_u).toarray(), F_lam])
        U, _, Vt = scipy.linalg.svd(J)
        p1, p2 = Vt[-1], Vt[-2]
        v = np.sum(w * p2 * t) * p1 - np.sum(w * p1 * t) * p2
        v = v - np.sum(w * v * t) * t
        return v / _wnorm(v, w), U[:, -1]
    rng = np.random.default_rng(12345)
    v = rng.standard_normal(n + 1)
    y = rng.standard_normal(n + 1)
    fac = st.factor
    for _ in range(2):
        v = fac.solve(v)
        v = v - np.sum(w * v * t) * t
        v /= _wnorm(v, w)
        y = fac.lu.solve(y, trans="T")
        y /= np.linalg.norm(y)
    psi = y[:n] / np.linalg.norm(y[:n])
    return v, psi


def _bp_data(stepper: _Stepper, st: _State) -> dict:
    try:
        phi2, psi = _null_vectors(stepper, st)
    except (np.linalg.LinAlgError, RuntimeError, ValueError) as err:  # reported, not hidden
        return {"null_vector_error": str(err)}
    return {"null_vectors": np.column_stack([st.tangent, phi2]), "left_null_vector": psi}


def _bif_direction(stepper: _Stepper, z, t1, phi2, psi):
    """Tangent of the other branch at a simple BP from the algebraic bifurcation equation.

    With φ1 = τ (this branch) and φ2 spanning the null space of J = [F_u F_λ], the branch
    directions α φ1 + β φ2 solve ψᵀ D²F[αφ1+βφ2, αφ1+βφ2] = 0 (ψ the left null vector);
    D²F by central differences of J. Returns (direction, message).
    """
    n = stepper.n
    h = 1e-5 * (1.0 + np.max(np.abs(z)))

    def J_times(zz, v):
        F_u, F_lam = stepper.problem.jacobian(zz[:n], zz[n])
        return sp.csc_matrix(F_u) @ v[:n] + np.asarray(F_lam, float) * v[n]

    def d2(vi, vj):
        return float(psi @ (J_times(z + h * vj, vi) - J_times(z - h * vj, vi)) / (2 * h))

    a11 = d2(t1, t1)
    a12 = 0.5 * (d2(t1, phi2) + d2(phi2, t1))
    a22 = d2(phi2, phi2)
    # roots of a11 α² + 2 a12 α β + a22 β² = 0, as directions (α, β)
    roots = []
    disc = a12 * a12 - a11 * a22
    scale = max(abs(a11), abs(a12), abs(a22))
    if scale == 0 or disc < -1e-12 * scale * scale:
        return phi2, "ABE has no real root: switching along the second null vector"
    disc = math.sqrt(max(disc, 0.0))
    if abs(a22) > 1e-12 * scale:
        roots = [(1.0, (-a12 + disc) / a22), (1.0, (-a12 - disc) / a22)]
    else:  # a22 = 0: β = 0 is a root direction? no: α(a11 α + 2 a12 β) = 0
        roots = [(0.0, 1.0), (-2 * a12, a11) if abs(a11) > 0 else (1.0, 0.0)]
    best, best_cross = None, -1.0
    w = stepper.w
    for alpha, beta in roots:
        d = alpha * t1 + beta * phi2
        nd = _wnorm(d, w)
        if nd == 0:
            continue
        d = d / nd
        cross = 1.0 - abs(float(np.sum(w * d * t1)))  # furthest from this branch
        if cross > best_cross:
            best, best_cross = d, cross
    if best is None or best_cross < 1e-8:
        return phi2, "ABE roots coincide with this branch: switching along the second null vector"
    return best, ""


def switch_branch(branch: Branch, special_point: SpecialPoint,
                  settings: ContinuationSettings | None = None,
                  problem: ContinuationProblem | None = None) -> Branch:
    """Follow the other branch through a located branch point.

    The direction d comes from the algebraic bifurcation equation (ABE) on the 2-dimensional
    null space {τ, φ2} of J = [F_u F_λ] at the BP, ψᵀD²F[d, d] = 0 with ψ the left null
    vector (D²F by central differences of the Jacobian), taking the root furthest from the
    known tangent τ; when the ABE is degenerate, d = φ2 (the orthogonal-tangent rule). The
    first point is corrected on the hyperplane (Wd)ᵀ(z − z_BP) = h (the bordered matrix is
    singular at the BP itself, so the run starts there), h halved from |ds| until the point
    lies within h/2 of its predictor or deviates from it quadratically in h (checked at h/2;
    this keeps switching independent of the units, see :func:`_first_switch_point`).
    ``sign(ds) * direction`` chooses the half-branch: +1 is the half on which the λ-component
    of d (or its largest component when that vanishes, as at a pitchfork) is positive.

    Parameters
    ----------
    branch : Branch containing ``special_point``
    special_point : SpecialPoint of kind BP
    settings : ContinuationSettings of the new run (default: the branch's)
    problem : ContinuationProblem, default ``branch.problem`` (required after ``Branch.load``)

    Returns
    -------
    Branch whose point 0 is the BP (tests cleared, tangent along d); the next points follow
    the new branch. Status "no_convergence" when no point of the new branch was found.
    """
    if special_point.kind is not PointKind.BP:
        raise ValueError(f"switch_branch needs a BP, got {special_point.kind.value}")
    problem = problem if problem is not None else branch.problem
    if problem is None:
        raise ValueError("switch_branch: this branch was loaded from disk; pass problem=")
    settings = branch.settings if settings is None else settings
    stepper = _Stepper(problem, settings)
    clock = _Clock()
    n, w = stepper.n, stepper.w
    pt = special_point.point
    z = pt.z
    F_u, F_lam = problem.jacobian(z[:n], z[n])
    t1 = np.asarray(pt.tangent, float) / _wnorm(np.asarray(pt.tangent, float), w)
    dummy = _Factor(None, sp.csc_matrix(F_u), np.asarray(F_lam, float), 0.0, 0.0)
    try:
        fac = _factor(F_u, F_lam, w * t1) if n + 1 > _DENSE_NULL_MAX else dummy
    except np.linalg.LinAlgError:
        return _finish(stepper, [], [], "no_convergence", "the bordered Jacobian is exactly "
                       "singular at the BP: relocate it with a slightly different ds", clock, 0)
    phi2, psi = _null_vectors(stepper, _State(z, t1, fac, 0))
    d, msg = _bif_direction(stepper, z, t1, phi2, psi)
    if msg:
        stepper.warnings.append(msg)
    orientation = settings.direction * (1 if settings.ds > 0 else -1)
    ref = d[n] if abs(d[n]) > 1e-8 else d[np.argmax(np.abs(d))]
    d = d if orientation * ref > 0 else -d
    first, mid, why = _first_switch_point(stepper, z, d, abs(settings.ds))
    if first is None:
        return _finish(stepper, [], [], "no_convergence",
                       f"no point of the new branch found near the BP down to ds_min="
                       f"{settings.ds_min:g} ({why}); lower ds_min, or scale the problem "
                       f"(weights, lam_weight)", clock, 0)
    new = _run(stepper, first, clock)
    start = stepper.point(_State(z, d, fac, 0, pt.stability, {}))
    head = [start] + ([stepper.point(mid)] if mid is not None else [])
    new.points[:0] = head
    new.special = [dataclasses.replace(sp_, index=sp_.index + len(head)) for sp_ in new.special]
    if settings.checkpoint is not None:
        new.save(settings.checkpoint)  # with the BP as point 0
    return new


def _first_switch_point(stepper: _Stepper, z, d, h):
    """First point of the new branch from the BP z along its direction d: (state, mid, why).

    Corrected on the hyperplane (Wd)ᵀ(z1 − z) = h, halving h from |ds| down to ds_min. A point
    is accepted when it lies next to its predictor (deviation ≤ h/2 in the W-norm), or when its
    deviation is that of the smooth curve leaving the BP along d, whatever the scaling: the
    deviation δ(h) = z1 − z − h·d of a curve tangent to d grows as h² (δ(h/2) ≈ δ(h)/4), while a
    point of another branch (or of the known one) has an O(h) or O(1) deviation. The second test
    keeps switching independent of the units: with coordinates in m (~1e-3) and λ in m/s (~10)
    and unit weights, a pitchfork's new branch λ − λ_BP ≈ 1e6·x² deviates from its predictor by
    more than h/2 for every h > 5e-7, below a usual ds_min, but its deviation is exactly
    quadratic. The verified h/2 point is then returned as ``mid`` (a point between the BP and
    the first one, evaluated; None otherwise).
    """
    s, n, w = stepper.settings, stepper.n, stepper.w
    why = ""

    cache = {}

    def corrected(hh):
        if hh in cache:  # the h/2 check point of the previous (rejected) h
            return cache[hh]
        cache.clear()
        cache[hh] = _corrected(hh)
        return cache[hh]

    def _corrected(hh):
        z1, fac1, it, msg = stepper.correct(z + hh * d, w * d, hh, z)
        if z1 is None:
            return None, None, it, msg
        if not s.lam_min <= z1[n] <= s.lam_max:
            return None, None, it, f"{stepper.problem.param}={z1[n]:.6g} outside [lam_min, " \
                                   f"lam_max]"
        return z1, fac1, it, ""

    while h >= s.ds_min:
        z1, fac1, it, why = corrected(h)
        if z1 is not None:
            dev = z1 - z - h * d
            jump = _wnorm(dev, w)
            if jump <= 0.5 * h:
                return stepper.evaluate(z1, stepper.tangent(fac1, d), fac1, it), None, ""
            why = f"the corrector moved {jump / h:.3g}·ds from the predictor"
            z2, fac2, it2, _ = corrected(0.5 * h)
            if z2 is not None:
                dev2 = z2 - z - 0.5 * h * d
                # quadratic to 25 %: |δ(h/2) − δ(h)/4| ≤ ¼·|δ(h)/4| (a cubic term b·h³ of the
                # curve gives |b·h/(2a)|; an O(h) deviation gives ≥ 1)
                if _wnorm(dev2 - 0.25 * dev, w) <= 0.0625 * jump:
                    t2 = stepper.tangent(fac2, d)
                    mid = stepper.evaluate(z2, t2, fac2, it2)
                    return stepper.evaluate(z1, stepper.tangent(fac1, t2), fac1, it), mid, ""
        h = 0.5 * h
    return None, None, why


# ====================================================================== bookkeeping
class _Clock:
    def __init__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def timing(self, steps, build_s):
        wall, cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu
        return {"build_s": float(build_s), "wall_s": wall, "cpu_s": cpu, "steps": int(steps),
                "cpu_per_step_s": cpu / steps if steps else None}


def _save_checkpoint(stepper: _Stepper, points, special, clock, steps) -> None:
    br = _branch(stepper, list(points), list(special), "checkpoint",
                 f"checkpoint after {steps} steps (run in progress)", clock, steps)
    br.save(stepper.settings.checkpoint)


def _finish(stepper: _Stepper, points, special, status, message, clock, steps) -> Branch:
    br = _branch(stepper, points, special, status, message, clock, steps)
    if stepper.settings.checkpoint is not None:
        br.save(stepper.settings.checkpoint)
    if stepper.settings.progress:
        print(f"[casfsi] {stepper.problem.param}: {status}: {message} ({len(points)} points, "
              f"{len(special)} special)", file=sys.stderr, flush=True)
    return br


def _branch(stepper: _Stepper, points, special, status, message, clock, steps) -> Branch:
    problem = stepper.problem
    system = problem.system
    br = Branch(points=points, special=special, settings=stepper.settings,
                problem_description=problem.describe(),
                system_hash=str(getattr(system, "hash", "")),
                status=status, message=message, param=problem.param,
                param_names=tuple(system.param_names), labels=tuple(system.labels),
                timing=clock.timing(steps, getattr(system, "build_s", 0.0)),
                warnings=list(stepper.warnings))
    br.problem = problem  # in-session reference for restarts and switch_branch (not saved)
    return br


def resume_branch(branch: Branch, index: int = -1, settings: ContinuationSettings | None = None,
                  problem: ContinuationProblem | None = None, max_steps: int | None = None
                  ) -> Branch:
    """Continue ``branch`` from its point ``index`` along that point's tangent.

    Parameters
    ----------
    branch : Branch (e.g. a checkpoint read by ``Branch.load``)
    index : point to restart from (default the last)
    settings : default the branch's; a negative ds goes backwards along the tangent
    problem : default ``branch.problem`` (required after ``Branch.load``)
    max_steps : steps of the new run (default: what is left of ``settings.max_steps`` after the
        steps already in ``branch``, at least 1)

    Returns
    -------
    Branch: the points of ``branch`` up to ``index`` followed by the new ones (the restart
    point once), special points of both, the status and message of the new run.
    """
    problem = problem if problem is not None else branch.problem
    if problem is None:
        raise ValueError("resume_branch: this branch was loaded from disk; pass problem=")
    if not branch.points:
        raise ValueError("resume_branch: the branch has no points")
    settings = branch.settings if settings is None else settings
    k = index % len(branch.points)
    if max_steps is None:
        max_steps = max(1, settings.max_steps - int(branch.timing.get("steps", 0) or 0))
    settings = dataclasses.replace(settings, max_steps=int(max_steps))
    p = branch.points[k]
    new = continue_branch(problem, p.u, p.lam, settings, tangent=p.tangent)
    head = branch.points[:k]
    new.points = head + new.points
    new.special = [sp_ for sp_ in branch.special if sp_.index < k] + \
        [dataclasses.replace(sp_, index=sp_.index + k) for sp_ in new.special]
    new.warnings = list(branch.warnings) + new.warnings
    if new.settings.checkpoint is not None:
        new.save(new.settings.checkpoint)
    return new


def next_step_size(branch: Branch, problem: ContinuationProblem,
                   settings: ContinuationSettings) -> float:
    """Arclength step the run that computed ``branch`` would take next.

    The step that reached the last point (the pseudo-arclength constraint w·t_a·(z_b − z_a)
    from the last regular point a before it, w the arclength weights of ``problem`` and
    ``settings``), adapted by the step control of :func:`continue_branch` (iterations of the
    last point, turning angle of the tangent) and clipped to [ds_min, ds_max];
    ``|settings.ds|`` for a branch of one point or a non-positive step.
    """
    special = {sp_.index for sp_ in branch.special}
    b = branch.points[-1]
    before = [pt for i, pt in enumerate(branch.points[:-1]) if i not in special]
    if not before:
        return abs(settings.ds)
    a = before[-1]
    w = _Stepper(problem, settings).w
    ds_used = float(np.sum(w * a.tangent * (b.z - a.z)))
    if not ds_used > 0:
        return abs(settings.ds)
    ds = _next_ds(ds_used, b.iterations, _angle(a.tangent, b.tangent, w), settings)
    return min(max(ds, settings.ds_min), settings.ds_max)


def _progress_header(problem, s: ContinuationSettings):
    """The run's :class:`casfsi.progress.Progress` (steps of max_steps), after a header."""
    from ..progress import Progress
    print(f"[casfsi] continuation in {problem.param} ({type(problem).__name__}, n={problem.n})",
          file=sys.stderr, flush=True)
    # plain lines every progress_every steps (the setting) and every 30 s of a slow run
    return Progress("continuation", s.max_steps, unit="steps", every_fraction=None,
                    every_s=30.0)


def _progress_line(bar, steps, pt: BranchPoint, ds, st: _State, param, s, lam0):
    """Progress after an accepted step (a plain line every ``progress_every`` steps): λ as % of
    [lam_min, lam_max] when finite; the fraction done, for the ETA, is the larger of
    steps/max_steps and the way from the first λ to the bound it heads for."""
    stab = pt.stability
    unstable = stab.n_unstable if stab is not None else "?"
    norm = pt.record.get("norm", float("nan"))
    where = f"{param}={pt.lam:.8g}"
    frac = steps / s.max_steps
    if math.isfinite(s.lam_min) and math.isfinite(s.lam_max) and s.lam_max > s.lam_min:
        where += f" ({100 * (pt.lam - s.lam_min) / (s.lam_max - s.lam_min):.0f} % of " \
                 f"[{s.lam_min:g}, {s.lam_max:g}])"
    bound = s.lam_max if pt.lam >= lam0 else s.lam_min
    if math.isfinite(bound) and bound != lam0:
        frac = max(frac, min(1.0, (pt.lam - lam0) / (bound - lam0)))
    bar.update(steps, fraction=frac, force=steps % s.progress_every == 0,
               info=f"{where} | norm={norm:.6g} ds={ds:.3g} it={st.iterations} "
                    f"unstable={unstable}")
