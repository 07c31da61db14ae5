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

The pieces live by job in sibling modules, re-exported here: the settings and point kinds
(:mod:`.settings`), the problem contract (:mod:`.problem`), the bordered LU (:mod:`.bordered`),
the corrector/tangent/evaluation of one point (:mod:`.stepper`) and the event location and
accounting (:mod:`.events`); this module is the run itself, branch switching and restarts.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
import scipy.sparse as sp

from .bordered import Factor, factorize, wnorm
from .branch import Branch, BranchPoint, SpecialPoint, Stability
from .events import (DENSE_NULL_MAX, accepted_events, explained_count, locate_zero,
                     null_vectors, sign_change_count, unexplained)
from .problem import ContinuationProblem
from .settings import ContinuationSettings, Corrector, PointKind
from .stepper import State, Stepper, initial_state, next_ds, tangent_angle

__all__ = ["Corrector", "ContinuationSettings", "ContinuationProblem", "continue_branch",
           "switch_branch", "resume_branch", "next_step_size", "PointKind", "Stability", "Branch",
           "BranchPoint", "SpecialPoint"]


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
    stepper = Stepper(problem, settings)
    clock = _Clock()
    # with a tangent (a restart), sign(ds) alone orients: the branch's own settings continue
    # forwards whatever their ``direction``; without one, direction·sign(ds) orients in λ
    orientation = (1 if settings.ds > 0 else -1) * (settings.direction if tangent is None else 1)
    first, msg = initial_state(stepper, u0, lam0, tangent, orientation)
    if first is None:
        return _finish(stepper, [], [], "no_convergence", msg, clock, 0)
    return _run(stepper, first, clock)


def _run(stepper: Stepper, first: State, clock) -> Branch:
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
        angle = tangent_angle(a.tangent, b.tangent, stepper.w) if b is not None else 0.0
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
        if refinable and unexplained(a, b, sign_change_count(a, b)) >= 2:
            # even if every sign change were an event the count changed more (e.g. two BPs
            # in one step, invisible to a sign test): halve ds before locating anything
            ds = max(0.5 * ds, s.ds_min)
            continue
        step_ds = ds
        lam_b = float(b.z[n])
        left = not s.lam_min <= lam_b <= s.lam_max
        if left:  # end exactly on the bound that was crossed
            bound = s.lam_max if lam_b > s.lam_max else s.lam_min
            end, estatus, _ = locate_zero(stepper, a, b, ds, lambda st: st.z[n] - bound,
                                           partial=True)
            step_ds = float(np.sum(stepper.w * a.tangent * (end.z - a.z)))
            b = end
        mark = len(stepper.warnings)
        events = accepted_events(stepper, a, b, step_ds)
        excess = unexplained(a, b, explained_count(stepper, a, b, events))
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
        if steps >= 5 and wnorm(b.z - first.z, stepper.w) < 0.75 * ds \
                and float(np.sum(stepper.w * b.tangent * first.tangent)) > 0.5:
            status = "done"
            message = f"closed loop: back at the first point after {steps} steps"
            break
        ds = next_ds(ds, b.iterations, angle, s)
        a = b
    if bar is not None:
        bar.close(f"{status} after {steps} steps")
    return _finish(stepper, points, special, status, message, clock, steps)




def _append_once(stepper: Stepper, points, b: State) -> None:
    """Append b, unless an event was located exactly at b (then it is the last point)."""
    if not (points and np.array_equal(points[-1].z, b.z)):
        points.append(stepper.point(b))


def _record_events(stepper: Stepper, points, special, a: State, b: State, events):
    """Append the accepted events between a and b (from :func:`accepted_events`) to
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


def _adapt(stepper: Stepper, b: State):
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
    stepper.problem_changed()
    z_new = np.append(new, b.z[n])
    row = stepper.w * b.tangent
    z, fac, it, msg = stepper.correct(z_new, row, 0.0, z_new)
    if z is None:
        return b, False, f"correction after adapt failed ({msg}); disable or relax adaptation"
    t = stepper.tangent(fac, b.tangent)
    return stepper.evaluate(z, t, fac, it), True, ""


# ====================================================================== branch switching
def _bif_direction(stepper: Stepper, z, t1, phi2, psi):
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
        nd = wnorm(d, w)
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
    stepper = Stepper(problem, settings)
    clock = _Clock()
    n, w = stepper.n, stepper.w
    pt = special_point.point
    z = pt.z
    F_u, F_lam = problem.jacobian(z[:n], z[n])
    t1 = np.asarray(pt.tangent, float) / wnorm(np.asarray(pt.tangent, float), w)
    dummy = Factor(None, sp.csc_matrix(F_u), np.asarray(F_lam, float), 0.0, 0.0)
    try:
        fac = factorize(F_u, F_lam, w * t1) if n + 1 > DENSE_NULL_MAX else dummy
    except np.linalg.LinAlgError:
        return _finish(stepper, [], [], "no_convergence", "the bordered Jacobian is exactly "
                       "singular at the BP: relocate it with a slightly different ds", clock, 0)
    phi2, psi = null_vectors(stepper, State(z, t1, fac, 0))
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
    start = stepper.point(State(z, d, fac, 0, pt.stability, {}))
    head = [start] + ([stepper.point(mid)] if mid is not None else [])
    new.points[:0] = head
    new.special = [dataclasses.replace(sp_, index=sp_.index + len(head)) for sp_ in new.special]
    if settings.checkpoint is not None:
        new.save(settings.checkpoint)  # with the BP as point 0
    return new


def _first_switch_point(stepper: Stepper, z, d, h):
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
            jump = wnorm(dev, w)
            if jump <= 0.5 * h:
                return stepper.evaluate(z1, stepper.tangent(fac1, d), fac1, it), None, ""
            why = f"the corrector moved {jump / h:.3g}·ds from the predictor"
            z2, fac2, it2, _ = corrected(0.5 * h)
            if z2 is not None:
                dev2 = z2 - z - 0.5 * h * d
                # quadratic to 25 %: |δ(h/2) − δ(h)/4| ≤ ¼·|δ(h)/4| (a cubic term b·h³ of the
                # curve gives |b·h/(2a)|; an O(h) deviation gives ≥ 1)
                if wnorm(dev2 - 0.25 * dev, w) <= 0.0625 * jump:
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


def _save_checkpoint(stepper: Stepper, points, special, clock, steps) -> None:
    br = _branch(stepper, list(points), list(special), "checkpoint",
                 f"checkpoint after {steps} steps (run in progress)", clock, steps)
    br.save(stepper.settings.checkpoint)


def _finish(stepper: Stepper, points, special, status, message, clock, steps) -> Branch:
    br = _branch(stepper, points, special, status, message, clock, steps)
    if stepper.settings.checkpoint is not None:
        br.save(stepper.settings.checkpoint)
    if stepper.settings.progress:
        print(f"[casfsi] {stepper.problem.param}: {status}: {message} ({len(points)} points, "
              f"{len(special)} special)", file=sys.stderr, flush=True)
    return br


def _branch(stepper: Stepper, points, special, status, message, clock, steps) -> Branch:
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
    w = Stepper(problem, settings).w
    ds_used = float(np.sum(w * a.tangent * (b.z - a.z)))
    if not ds_used > 0:
        return abs(settings.ds)
    ds = next_ds(ds_used, b.iterations, tangent_angle(a.tangent, b.tangent, w), settings)
    return min(max(ds, settings.ds_min), settings.ds_max)


def _progress_header(problem, s: ContinuationSettings):
    """The run's :class:`casfsi.progress.Progress` (steps of max_steps), after a header."""
    from ..progress import Progress
    print(f"[casfsi] continuation in {problem.param} ({type(problem).__name__}, n={problem.n})",
          file=sys.stderr, flush=True)
    # plain lines every progress_every steps (the setting) and every 30 s of a slow run
    return Progress("continuation", s.max_steps, unit="steps", every_fraction=None,
                    every_s=30.0)


def _progress_line(bar, steps, pt: BranchPoint, ds, st: State, param, s, lam0):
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