"""Two-parameter continuation of codimension-one bifurcations of periodic orbits.

A fold (LP, a Floquet multiplier +1), a flip (PD, multiplier −1) or a Neimark–Sacker point
(TR, multipliers e^{±iθ}; see :mod:`.curves_ns`) of a forced or autonomous periodic orbit
found on a one-parameter branch (parameter α, e.g. Ω) is continued in two parameters (α, β)
by the same pseudo-arclength predictor–corrector (:func:`casfsi.continuation.core.
continue_branch`), with β as the continuation parameter λ and α as one more unknown.

Minimally augmented system (Govaerts, *Numerical methods for bifurcations of dynamical
equilibria*, SIAM 2000, ch. 4; the form used by MatCont for cycles). The unknowns are the
collocation vector u of the orbit and α; the equations are the collocation equations
F(u, α, β) = 0 of :class:`~casfsi.continuation.collocation.PeriodicProblem` and one scalar
test function g(u, α, β) = 0 from the bordered solve

    [[A, b], [cᵀ, 0]] [v; g] = [0; 1],       [[A, b], [cᵀ, 0]]ᵀ [w; g'] = [0; 1],

where A is the collocation Jacobian F_u with the periodicity condition x(T) − x(0) = 0 (LP)
or the anti-periodic condition x(T) + x(0) = 0 (PD); A is singular exactly when a multiplier
is +1 (resp. −1). b, c are the left/right null vectors at the previous point. The gradient of
g is exact, g_z = −wᵀ A_z v, from a compiled CasADi Function per mesh interval: the gradient
of the scalar wᵀ(∂r/∂x_b) v (a Jacobian-vector product of the interval residual r, itself AD
of the same interval graph as :class:`PeriodicProblem`'s kernel) with respect to the interval
nodes and the full parameter vector (the period T = k·2π/Ω depends on Ω inside the graph, so
derivatives in Ω include dT/dΩ). No finite differences.

Autonomous orbits (the period T an unknown, the integral phase condition of
:class:`PeriodicProblem`): for LP, A is the orbit's full Jacobian with the T column and the
phase row — regular on a branch, singular exactly at a cyclic fold (the trivial multiplier is
taken care of by T and the phase row; Govaerts 2000 and the MatCont LPC system); for PD and TR
only the node block (periodic/anti-periodic and collocation rows, node columns): −1 and
e^{±iθ} are not the trivial multiplier. The kernel then also differentiates in T, and the
phase reference is refreshed at every accepted point. The tests drop the trivial multiplier;
a non-critical multiplier through +1 (LPPD on PD curves, LPNS on TR curves) is tested by the
sum of the two multipliers nearest +1 (they form a Jordan block with the trivial one at the
crossing, where each alone is accurate to √eps only); LP curves of autonomous orbits have no
R1 test (+1 is double along the whole curve).

Codimension-two test functions on the curves (sign changes located by the core):

* LP curve: CPC (cusp of cycles) c = wᵀ F_uu[v, v] / (‖w‖ ‖v‖²), the quadratic normal-form
  coefficient of the fold; LPPD (another multiplier at −1) and LPNS (a complex pair on the unit
  circle) from the multipliers without the one at +1; R1 (1:1, a second multiplier +1) from
  the sum of the two multipliers nearest +1.
* PD curve: LPPD (a multiplier at +1), PDNS (a complex pair on the unit circle) from the
  multipliers without the one at −1; R2 (1:2) from the sum of the two nearest −1.
* TR curve (:mod:`.curves_ns`, unknown κ = cos θ, doubled real system): R1–R4 where
  κ = 1, −1, −1/2, 0 (θ = 0, π, 2π/3, π/2); LPNS, PDNS (a real multiplier at ±1). R1 and R2 end
  the run (status "stopped_at": beyond them the curve is a neutral-saddle curve).

The curve's own fold in β (the core's LP test) and the core's BP test are switched off: they
are not bifurcations of the orbit. Points of the curve carry both parameters in
``point.params``; ``point.u`` is (u, α) and ``point.lam`` is β.

Layout: this module is the driver (:func:`curve_start`, :func:`continue_curve`,
:func:`run_curve`, also used by :mod:`.curves_equilibria`); the LP/PD problem is
:mod:`.curves_periodic`, the TR problem :mod:`.curves_ns` (a subclass of it), the BP curve
of a pitchfork breaking a declared Z2 symmetry (``symmetry=``) :mod:`.curves_symmetric`
(another subclass), the bordered linear algebra they share :mod:`.bordering`. None of those
imports this module.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .bordering import check_second_parameter
from .branch import Branch, PointKind
from .collocation import PeriodicProblem
from .core import ContinuationSettings
from .curves_ns import NeimarkSackerCurveProblem
from .curves_periodic import CODIM2, CURVE_KINDS, PeriodicCurveProblem

__all__ = ["PeriodicCurveProblem", "NeimarkSackerCurveProblem", "continue_curve", "curve_start",
           "CURVE_KINDS"]


# ---------------------------------------------------------------------------- driver
def curve_start(branch, special_point, param2: str, problem: PeriodicProblem | None = None,
                symmetry=None):
    """(PeriodicCurveProblem, z0 = (u, α[, θ]), β0) at a located LP, PD or TR point, or at
    a BP point with ``symmetry`` (the states that change sign under a declared Z2 symmetry:
    the pitchfork breaking it, :class:`~.curves_symmetric.SymmetricPeriodicCurveProblem`,
    z0 = (u_even, α)).

    Raises ValueError (one line, naming the point) for a point of another kind, a BP without
    ``symmetry`` or one that does not break it, an unknown ``param2`` or a branch without a
    live PeriodicProblem.
    """
    from .periodic import live_problem
    sp_ = special_point
    where = f"{sp_.kind.value} point at {getattr(branch, 'param', 'λ')}={sp_.lam:.10g}"
    if sp_.kind is PointKind.BP and symmetry is None:
        raise ValueError(f"no two-parameter curve from the {where} without symmetry=: give "
                         f"the states that change sign under the Z2 symmetry the pitchfork of "
                         f"orbits breaks")
    if sp_.kind not in CURVE_KINDS and sp_.kind is not PointKind.BP:
        raise ValueError(f"no two-parameter curve from the {where}: curves of orbits start at "
                         f"{'/'.join(k.value for k in CURVE_KINDS)} points (BP with symmetry=)")
    if symmetry is not None and sp_.kind is not PointKind.BP:
        raise ValueError(f"symmetry= applies to BP curves only, not to the {where}")
    prob = problem if problem is not None else live_problem(branch)
    if prob is None:
        raise ValueError(f"the branch of the {where} has no live PeriodicProblem (loaded from "
                         f"file?): pass problem=")
    check_second_parameter(prob, param2, where)
    pt = sp_.point
    params = prob.system.params(pt.params) if pt.params else prob.params(pt.lam)
    if sp_.kind is PointKind.BP:
        from .curves_symmetric import (SymmetricPeriodicCurveProblem,
                                       check_orbit_symmetry_breaking, odd_states)
        check_orbit_symmetry_breaking(prob, pt.u, params, odd_states(prob.system, symmetry),
                                      where)
        cp = SymmetricPeriodicCurveProblem(prob, param2, pt.u, pt.lam, symmetry,
                                           params=params)
        return cp, np.append(cp._reduce(pt.u), pt.lam), \
            float(params[cp.ib])
    theta = None
    if sp_.kind is PointKind.TR:
        theta = sp_.data.get("theta")
        if theta is None:
            raise ValueError(f"the {where} has no complex multiplier pair on the unit circle "
                             f"(no 'theta' in its data): no Neimark-Sacker curve from it")
    if theta is not None:
        cp = NeimarkSackerCurveProblem(prob, param2, pt.u, pt.lam, params=params,
                                       theta0=abs(float(theta)))
        return cp, cp.z0, float(params[cp.ib])
    cp = PeriodicCurveProblem(prob, sp_.kind, param2, pt.u, pt.lam, params=params)
    return cp, np.append(pt.u, pt.lam), float(params[cp.ib])


def continue_curve(branch, special_point, param2: str, to: float | None = None,
                   settings: ContinuationSettings | None = None,
                   problem: PeriodicProblem | None = None, checkpoint=None,
                   symmetry=None) -> Branch:
    """Continue the LP, PD or TR curve through ``special_point`` in (branch.param, param2),
    or with ``symmetry`` the BP curve of a pitchfork breaking that Z2 symmetry.

    Parameters
    ----------
    branch : Branch of periodic orbits (one parameter α) holding ``special_point``
    special_point : located SpecialPoint of kind LP, PD or TR (or BP with ``symmetry``)
    param2 : str, the second parameter β (the curve's continuation parameter)
    to : float or None, run until β reaches ``to`` (either direction: β then stays in
        [min(β0, to), max(β0, to)], the last point exactly on the bound); None: β unbounded
        unless ``settings`` bounds it
    settings : ContinuationSettings (default: the branch's, with its λ bounds dropped — they
        bounded α, not β — and ``detect`` extended by the codimension-two kinds)
    problem : the branch's PeriodicProblem (default: the live one)
    checkpoint : :class:`casfsi.continuation.checkpoint.Checkpointing` or None: save the
        curve in chunks, resume it (the curve problem is rebuilt from the special point)
    symmetry : BP points only (required there): the states that change sign under the Z2
        symmetry x ↦ Sx of the equations (labels or indices, e.g. ``["y", "w"]``); the orbit
        at the BP must lie in Fix(S) (those states 0) with an odd Floquet multiplier +1. The
        curve's points carry (u_even, α) (``curve._problem.orbit_u(point)``: the full orbit),
        R1 where a second odd multiplier reaches +1

    Returns
    -------
    Branch in β with points (u, α) (TR: (u, α, κ = cos θ)) and both parameters in
    ``point.params``; special points of kinds CPC, LPPD, LPNS, R1 (LP curve), LPPD, PDNS, R2
    (PD curve), LPNS, PDNS, R1-R4 (TR curve, where θ = 0, π, 2π/3, π/2; it stops at R1, R2, status
    "stopped_at": there the multiplier pair becomes real and the curve continues as a
    neutral-saddle curve, not a torus bifurcation). Its ``curve`` attribute is
    ``{"kind", "params": (α, β), "start": {α: .., β: ..}}``.
    """
    cp, z0, beta0 = curve_start(branch, special_point, param2, problem, symmetry)
    stop = {PointKind.R1, PointKind.R2} if cp.kind is PointKind.TR else set()
    return run_curve(cp, z0, beta0, branch, settings, to, CODIM2[cp.kind], stop, checkpoint)


def run_curve(cp, z0, beta0, branch, settings, to, codim2, stop=(), checkpoint=None) -> Branch:
    """Run a curve problem ``cp`` (unknowns z0, λ = β0) with the settings rules of
    :func:`continue_curve`; point params get α = z0-component ``cp.n_orbit``."""
    param2 = cp.param
    s = settings if settings is not None else branch.settings
    detect = frozenset(s.detect) | frozenset(codim2)
    kw = dict(detect=detect, corrector="newton")
    if settings is None:
        kw.update(lam_min=-math.inf, lam_max=math.inf, stop_at=frozenset(), checkpoint=None)
    if stop:
        kw["stop_at"] = frozenset(kw.get("stop_at", s.stop_at)) | frozenset(stop)
    if to is not None:
        to = float(to)
        if to == beta0:
            raise ValueError(f"--to2/to={to:g} equals the starting {param2}={beta0:g}")
        kw.update(lam_min=min(beta0, to), lam_max=max(beta0, to), direction=1 if to > beta0
                  else -1, ds=abs(s.ds))
    s = dataclasses.replace(s, **kw)
    from .checkpoint import run_checkpointed
    curve = run_checkpointed(checkpoint, cp, z0, beta0, s)
    for pt in curve.points:
        pt.params[cp.alpha_name] = float(pt.u[cp.n_orbit])
        pt.params[cp.param] = float(pt.lam)
    curve.curve = {"kind": cp.kind.value, "params": (cp.alpha_name, cp.param),
                   "start": {cp.alpha_name: float(z0[cp.n_orbit]), cp.param: beta0}}
    curve._problem = cp
    return curve
