"""Events along a continuation step: location, accounting, branch-point data.

A sign change of a test function between two accepted points is located by Brent's method in
the arclength of the step (:func:`locate_zero`, every trial point corrected onto the branch);
:func:`locate_events` does it for every detected kind, :func:`accepted_events` keeps those the
problem accepts; the ``*_count`` functions check that the events explain the change of the
number of unstable eigenvalues/multipliers; at a BP :func:`null_vectors` and
:func:`bp_tangent` give the null space of [F_u F_λ] and the known branch's tangent.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp

from .bordered import factorize, wnorm
from .branch import BranchPoint
from .settings import PointKind
from .stepper import State, Stepper

__all__ = ["test_value", "locate_event", "locate_zero", "event_count", "sign_change_count",
           "explained_count", "unexplained", "accepted_events", "locate_events", "bp_tangent",
           "arc", "state_from_point", "null_vectors", "bp_data", "DENSE_NULL_MAX"]


def test_value(kind, st: State, ref: State) -> float:
    """Test value of ``kind`` at st; the BP determinant is scaled by the reference's |det|."""
    if kind is PointKind.BP and not st.bp_from_problem:
        return st.factor.sign * math.exp(min(max(st.factor.logdet - ref.factor.logdet, -700.0),
                                             700.0))
    return st.tests.get(kind, math.nan)


class _LocateFailure(Exception):
    """A trial point of an event location did not converge (internal)."""


def locate_event(stepper: Stepper, kind, a: State, b: State, ds):
    """Zero of the test function of ``kind`` between a and b: (state, status, data)."""
    row = stepper.w * a.tangent
    # a re-factorised with the bordering row of b (a's tangent): det signs are comparable
    a0 = State(a.z, a.tangent, factorize(a.factor.F_u, a.factor.F_lam, row), a.iterations,
                a.stability, a.tests, a.bp_from_problem, a.problem_kinds)
    # the core's LP and BP tests need no stability at the trial points (unless the problem
    # gives its own LP/BP test): only the located point is completed
    core_test = kind in (PointKind.LP, PointKind.BP) and kind not in a.problem_kinds
    return locate_zero(stepper, a0, b, ds, lambda st: test_value(kind, st, a0),
                        partial=core_test)


def locate_zero(stepper: Stepper, a: State, b: State, ds, value, partial: bool = False):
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


EVENT_COUNT = {PointKind.HB: 2, PointKind.TR: 2}  #: unstable values gained/lost per event


def event_count(kind) -> int:
    """Unstable values an event of ``kind`` changes: a complex pair (HB, TR) 2, others 1."""
    return EVENT_COUNT.get(kind, 1)


def sign_change_count(a: State, b: State) -> int:
    """Unstable values the sign changes of the test functions between a and b could account
    for, were each of them an event: an upper bound of :func:`explained_count`."""
    return sum(event_count(k) for k, g in b.tests.items()
               if a.tests.get(k) is not None and a.tests[k] * g < 0)


def explained_count(stepper: Stepper, a: State, b: State, events) -> int:
    """Unstable values the events between a and b account for: each located event accepted
    by the problem (a rejected candidate, e.g. the HB test through a neutral saddle, explains
    nothing), plus the sign changes of kinds not in ``settings.detect`` (not located by
    choice)."""
    detect = stepper.settings.detect
    located = sum(event_count(ev[2]) for ev in events)
    skipped = sum(event_count(k) for k, g in b.tests.items()
                  if k not in detect and a.tests.get(k) is not None and a.tests[k] * g < 0)
    return located + skipped


def unexplained(a: State, b: State, explained: int) -> int:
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


def accepted_events(stepper: Stepper, a: State, b: State, ds) -> list:
    """The events located between a and b that the problem accepts (``special_data`` not
    None), in arclength order: [(BranchPoint, State, kind, status, data)]."""
    problem = stepper.problem
    out = []
    for st, kind, sstatus, data in locate_events(stepper, a, b, ds):
        pt = stepper.point(st)
        extra = problem.special_data(kind, pt, st.factor.F_u)
        if extra is None:  # the problem rejects the event (e.g. a neutral saddle)
            stepper.warnings.append(f"{kind.value} candidate near {problem.param}="
                                    f"{pt.lam:.6g} rejected by the problem")
            continue
        if kind is PointKind.BP:
            extra = {**bp_data(stepper, st), **extra}
        out.append((pt, st, kind, sstatus, {**data, **extra}))
    return out


def locate_events(stepper: Stepper, a: State, b: State, ds) -> list:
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
                st = state_from_point(stepper, custom, a)
            except np.linalg.LinAlgError:  # exactly singular there: use the core's location
                custom = None
        if custom is not None:
            out.append((st, kind, "located", {"located_by": "problem"}, arc(stepper, a, st)))
            continue
        st, status, data = locate_event(stepper, kind, a, b, ds)
        if st is None:
            st, status = b, "approximate"
        if status == "located" and kind is not PointKind.BP:
            g_end = max(abs(ga), abs(gb))
            if abs(st.tests.get(kind, 0.0)) > 1e-6 * g_end:
                status = "approximate"
                data["message"] = ("the test function jumps here (no smooth zero): "
                                   "probably not a genuine crossing")
        if kind is PointKind.BP:
            st = dataclasses.replace(st, tangent=bp_tangent(stepper, st, a, b))
        if status != "located":
            stepper.warnings.append(f"{kind.value} near {stepper.problem.param}="
                                    f"{st.z[-1]:.6g}: {data.get('message', '')}")
        out.append((st, kind, status, data, arc(stepper, a, st)))
    out.sort(key=lambda item: item[-1])
    return [item[:4] for item in out]


def bp_tangent(stepper: Stepper, st: State, a: State, b: State) -> np.ndarray:
    """Tangent of the known branch at a located BP.

    The bordered solve that gives tangents elsewhere is singular at a BP (every bordered
    matrix is: all cofactors of J vanish), so its result is dominated by the second null
    direction. Instead: the tangents of a and b, interpolated in arclength, projected onto
    the numerical null space of J (dense SVD), or W-orthogonalised against the second null
    vector from inverse iteration (large n).
    """
    w, n = stepper.w, stepper.n
    s_ab = arc(stepper, a, b)
    theta = min(1.0, max(0.0, arc(stepper, a, st) / s_ab)) if s_ab else 0.0
    t = a.tangent + theta * (b.tangent - a.tangent)
    if n + 1 <= DENSE_NULL_MAX:
        J = np.column_stack([sp.csc_matrix(st.factor.F_u).toarray(), st.factor.F_lam])
        basis = scipy.linalg.svd(J)[2][-2:]
        t_null = basis.T @ (basis @ t)
    else:
        phi2, _ = null_vectors(stepper, dataclasses.replace(st, tangent=t / wnorm(t, w)))
        t_null = t - np.sum(w * t * phi2) * phi2
    t_null = t_null / wnorm(t_null, w)
    return t_null if np.sum(w * t_null * a.tangent) > 0 else -t_null


def arc(stepper, a: State, st: State) -> float:
    return float(np.sum(stepper.w * a.tangent * (st.z - a.z)))


def state_from_point(stepper: Stepper, pt: BranchPoint, a: State) -> State:
    z = pt.z
    F_u, F_lam = stepper.problem.jacobian(z[:-1], z[-1])
    fac = factorize(F_u, F_lam, stepper.w * a.tangent)
    t = np.asarray(pt.tangent, float) if pt.tangent is not None else stepper.tangent(fac, a.tangent)
    return State(z, t, fac, pt.iterations, pt.stability, dict(pt.tests))  # BP from sign


# ====================================================================== branch points
DENSE_NULL_MAX = 400  #: null vectors at a BP by dense SVD up to this n + 1


def null_vectors(stepper: Stepper, st: State):
    """Second right null vector φ2 (W-orthogonal to the tangent τ, ‖φ2‖_W = 1) and the left
    null vector ψ (‖ψ‖ = 1) of J = [F_u F_λ] at a BP.

    Dense SVD of J for n + 1 <= 400 (φ2 is the combination of the two smallest right singular
    vectors W-orthogonal to τ); otherwise two steps of inverse iteration with the (nearly
    singular) bordered matrix [J; (Wτ)ᵀ], whose null vector is exactly φ2.
    """
    n, w, t = stepper.n, stepper.w, st.tangent
    F_u, F_lam = st.factor.F_u, st.factor.F_lam
    if n + 1 <= DENSE_NULL_MAX:
        J = np.column_stack([sp.csc_matrix(F_u).toarray(), F_lam])
        U, _, Vt = scipy.linalg.svd(J)
        p1, p2 = Vt[-1], Vt[-2]
        v = np.sum(w * p2 * t) * p1 - np.sum(w * p1 * t) * p2
        v = v - np.sum(w * v * t) * t
        return v / wnorm(v, w), U[:, -1]
    rng = np.random.default_rng(12345)
    v = rng.standard_normal(n + 1)
    y = rng.standard_normal(n + 1)
    fac = st.factor
    for _ in range(2):
        v = fac.solve(v)
        v = v - np.sum(w * v * t) * t
        v /= wnorm(v, w)
        y = fac.lu.solve(y, trans="T")
        y /= np.linalg.norm(y)
    psi = y[:n] / np.linalg.norm(y[:n])
    return v, psi


def bp_data(stepper: Stepper, st: State) -> dict:
    try:
        phi2, psi = null_vectors(stepper, st)
    except (np.linalg.LinAlgError, RuntimeError, ValueError) as err:  # reported, not hidden
        return {"null_vector_error": str(err)}
    return {"null_vectors": np.column_stack([st.tangent, phi2]), "left_null_vector": psi}
