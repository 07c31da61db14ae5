"""The contract between a continuation problem and the predictor-corrector.

:class:`ContinuationProblem` is what equilibria (:mod:`.equilibria`), periodic orbits
(:mod:`.collocation`), two-parameter curves and tori implement; :func:`rebuild_problem` makes
the live problem of a branch read from disk from its ``problem_description``.
"""
from __future__ import annotations

import abc
import importlib
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # annotations only: the results module imports this one
    from .branch import Stability

__all__ = ["ContinuationProblem", "rebuild_problem", "REBUILDABLE"]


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




#: Problem classes a saved branch can be rebuilt as (class name -> module), each with a
#: ``from_description(system, description, **kwargs)`` classmethod. Looked up by name when a
#: branch is loaded, so that the results module needs no import of the problems.
REBUILDABLE = {"PeriodicProblem": "casfsi.continuation.collocation",
               "EquilibriumProblem": "casfsi.continuation.equilibria"}


def rebuild_problem(system, description: dict, where: str = "", **kwargs) -> ContinuationProblem:
    """The problem of class ``description["class"]`` for ``system`` (see :data:`REBUILDABLE`);
    ValueError (prefixed by ``where``, e.g. the file) naming the classes that can be rebuilt
    otherwise."""
    kind = (description or {}).get("class")
    if kind not in REBUILDABLE:
        raise ValueError(f"{where}Branch.load(system=) rebuilds PeriodicProblem and "
                         f"EquilibriumProblem branches, not {kind!r}: set branch.problem "
                         f"yourself")
    cls = getattr(importlib.import_module(REBUILDABLE[kind]), kind)
    return cls.from_description(system, description, **kwargs)
