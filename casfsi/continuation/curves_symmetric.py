"""Symmetry-breaking pitchforks (BP) of periodic orbits under a declared Z2 symmetry, and the
symmetry declaration shared with the BP curves of equilibria (:mod:`.curves_equilibria`).

A Z2 symmetry x ↦ Sx, S = diag(±1), is declared by naming the states that change sign (the
"odd" states); :func:`check_equivariant` verifies f(t, Sx) = S f(t, x) on the equations. An
orbit in the fixed subspace Fix(S) = {x_odd ≡ 0} has a block-diagonal variational equation
(∂f_even/∂x_odd = ∂f_odd/∂x_even = 0 there), so its collocation Jacobian — after ordering the
unknowns by state — is block diagonal with an even block (the orbit inside Fix(S)) and an odd
block, the collocation of the antisymmetric variational equation y' = f_x[odd, odd](t, x(t)) y
with y(T) − y(0) = 0. A symmetry-breaking pitchfork of cycles is a Floquet multiplier +1 of the
odd block; generically (without the symmetry) that is not a codimension-one event, which is
why the full system's curve solver cannot follow it: its Jacobian has a null vector at every
point of the curve.

:class:`SymmetricPeriodicCurveProblem` (a :class:`~.curves_periodic.PeriodicCurveProblem`)
continues it in two parameters (α, β) with the minimally augmented system restricted to
Fix(S) (Govaerts 2000, ch. 4; the equilibrium analogue is AUTO's "ISW = −1"):

* unknowns (u_even, α): the node values of the even states (autonomous orbits: and T), λ = β;
* equations: the even rows of the collocation system (periodicity, collocation; autonomous:
  the phase row) — the odd rows vanish identically on Fix(S) — and one test function g from
  the LP bordering [[A, b], [cᵀ, 0]] [v; g] = [0; 1] of the odd block A (node rows and columns
  of the odd states: no T column or phase row, the odd block has no trivial multiplier);
* the gradient g_z = −wᵀ A_z v by the compiled second-derivative kernel of
  :mod:`.curves_periodic` with v, w embedded in the odd positions (exact, no finite
  differences); its even-node, α, β (and T) entries are the Jacobian row.

Codimension two on the curve: R1, a second odd multiplier at +1 (the sum of the two odd
multipliers nearest +1 minus 2, the Z2-symmetric analogue of a Bogdanov–Takens point; the odd
multipliers come from the odd blocks of the interval Jacobians). On one-parameter branches of
symmetric orbits the pitchfork needs no declaration: the full Jacobian becomes singular and
the continuation core locates it as a BP by its determinant test; :func:`curves.
continue_curve` with ``symmetry=`` then starts the BP curve from it.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from . import floquet
from .bordering import null_vectors
from .branch import PointKind
from .curves_periodic import PeriodicCurveProblem, cached_evaluation, cluster_test

__all__ = ["odd_states", "check_equivariant", "SymmetricPeriodicCurveProblem",
           "check_orbit_symmetry_breaking"]


def odd_states(system, symmetry) -> np.ndarray:
    """Boolean mask of the states that change sign under the declared Z2 symmetry.

    ``symmetry``: state labels or indices (a sequence, or one label), e.g. ``["w2", "v2"]``:
    the involution x ↦ Sx flips these and keeps the others. ValueError (one line, naming the
    entry) for an unknown label, an index out of range, or an empty declaration.
    """
    items = [symmetry] if isinstance(symmetry, (str, int, np.integer)) else list(symmetry)
    if not items:
        raise ValueError("symmetry: no state declared odd (give the labels or indices of the "
                         "states that change sign under the symmetry)")
    labels, n = list(system.labels), system.n_states
    odd = np.zeros(n, bool)
    for it in items:
        if isinstance(it, (int, np.integer)) and not isinstance(it, bool):
            if not -n <= int(it) < n:
                raise ValueError(f"symmetry: state index {it} out of range (n_states = {n})")
            odd[int(it)] = True
        elif it in labels:
            odd[labels.index(it)] = True
        else:
            raise ValueError(f"symmetry: unknown state {it!r}; valid: {labels}")
    if odd.all():
        raise ValueError("symmetry: every state declared odd (then Fix(S) is the origin "
                         "alone); name only the states that change sign")
    return odd


def check_equivariant(system, odd, x0, params, t=0.0, tol: float = 1e-9) -> None:
    """ValueError (one line) unless f(t, Sx) = S f(t, x) at a few points around ``x0`` and
    at each time of ``t`` (a float or a sequence, s; S flips the ``odd`` states): the declared
    symmetry must be one of the equations."""
    rhs = system.symbolic_functions["rhs"]
    S = np.where(odd, -1.0, 1.0)
    rng = np.random.default_rng(3)
    x0 = np.asarray(x0, float)
    for tk in np.atleast_1d(np.asarray(t, float)):
        for _ in range(3):
            x = x0 + rng.standard_normal(x0.size) * (0.1 + 0.1 * np.abs(x0))
            fx = np.asarray(ca.DM(rhs(tk, x, params))).ravel()
            fs = np.asarray(ca.DM(rhs(tk, S * x, params))).ravel()
            err = float(np.max(np.abs(fs - S * fx)))
            if err > tol * (1.0 + float(np.max(np.abs(fx)))):
                names = [lab for lab, o in zip(system.labels, odd) if o]
                raise ValueError(f"symmetry: the equations are not equivariant under the sign "
                                 f"change of {names} (|f(Sx) - S f(x)| = {err:.3g} at a test "
                                 f"point, t = {tk:.4g} s)")


def _masks(problem, odd):
    """(keep, crit): indices of the curve's orbit unknowns in the full orbit vector (even-state
    node values, then T if autonomous) and of the odd block (odd-state node values; the same
    indices number the equation rows: periodicity and collocation rows carry their state at
    index % n_states, the phase row is last)."""
    nx, nX = problem.nx, problem.nX
    state = np.arange(nX) % nx
    keep = np.flatnonzero(~odd[state])
    if not problem.forced:
        keep = np.append(keep, nX)
    return keep, np.flatnonzero(odd[state])


class SymmetricPeriodicCurveProblem(PeriodicCurveProblem):
    """BP curve of periodic orbits breaking a declared Z2 symmetry, in two parameters (α, β).

    Parameters
    ----------
    problem : PeriodicProblem of the one-parameter branch (its ``param`` is α)
    param2 : str, the second parameter β (the continuation parameter λ of the curve)
    u0 : array (problem.n,), the symmetric orbit at the starting BP (odd states ≈ 0)
    alpha0 : float, α there
    symmetry : the states that change sign (labels or indices, see :func:`odd_states`)
    params : full parameter vector there (default ``problem.base_params`` with α = alpha0)

    Points of the curve: ``point.u`` is (u_even, α); :meth:`orbit_u` gives the full orbit
    vector (odd states exactly 0) and :meth:`odd_multipliers` the multipliers of the odd block
    (one of them +1 on the curve).
    """

    kinds = (PointKind.BP,)

    def __init__(self, problem, param2: str, u0, alpha0: float, symmetry, params=None):
        self.odd = odd_states(problem.system, symmetry)
        self.symmetry = [lab for lab, o in zip(problem.system.labels, self.odd) if o]
        self.keep, self.crit = _masks(problem, self.odd)
        self._n_full = problem.n
        super().__init__(problem, PointKind.BP, param2, u0, alpha0, params=params)

    # ------------------------------------------------------------------ layout
    def _reduce(self, u_full) -> np.ndarray:
        return np.asarray(u_full, float)[self.keep]

    def _full(self, u_even) -> np.ndarray:
        u = np.zeros(self._n_full)
        u[self.keep] = u_even
        return u

    def split(self, z_u):
        """(full orbit vector with odd states 0, α, None) of the curve's unknowns."""
        z_u = np.asarray(z_u, float)
        n0 = self.n_orbit
        return self._full(z_u[:n0]), float(z_u[n0]), None

    def _matrix(self, F_u, extra=None):
        """The odd block of the collocation Jacobian (singular exactly at the pitchfork)."""
        F_u = sp.csr_matrix(F_u)[self.crit]
        return sp.csc_matrix(F_u[:, self.crit])

    # ------------------------------------------------------------------ evaluation
    @cached_evaluation
    def _evaluate(self, z_u, beta):
        u, alpha, prob, F, F_u, F_a = self._orbit_linearisation(z_u, beta)
        F_u = sp.csr_matrix(F_u)
        g, v, w = self._bordered(self._matrix(F_u))
        nX = self.nX
        v_full, w_full = np.zeros(nX), np.zeros(nX)
        v_full[self.crit], w_full[self.crit] = v, w
        rp, gu, gp = self._d2_eval(u[:nX], alpha, beta, [(v_full, w_full)],
                                   prob.period(u, alpha))
        F_b = np.zeros(self.orbit.n)
        F_b[self.nx:nX] = rp[:, :, self.ib].ravel()
        keep = self.keep
        c = {"z": z_u.copy(), "beta": float(beta), "alpha": alpha, "F": F[keep],
             "F_u": sp.csc_matrix(F_u[keep][:, keep]),
             "F_a": np.asarray(F_a, float)[keep], "g": g, "v": v, "w": w,
             "g_u": -gu[keep], "g_a": -float(gp[self.ia]), "g_b": -float(gp[self.ib]),
             "F_b": F_b[keep]}
        self._cache = c
        return c

    def weights(self):
        """The orbit's arclength weights on the even unknowns, then 1 for α and β."""
        return np.concatenate([self.orbit.weights()[:-1][self.keep], np.ones(2)])

    # ------------------------------------------------------------------ tests
    def odd_multipliers(self, u, lam) -> np.ndarray:
        """Floquet multipliers of the odd block (antisymmetric perturbations) at a curve point,
        from the odd rows and columns of the interval Jacobians, by modulus descending."""
        orbit, alpha, _ = self.split(u)
        blocks = self._orbit_at(lam).blocks(orbit, alpha)
        nx, m = self.nx, self.orbit.ncol
        rows = np.flatnonzero(self.odd[np.arange(m * nx) % nx])
        cols = np.flatnonzero(self.odd[np.arange((m + 1) * nx) % nx])
        sub = np.ascontiguousarray(blocks[:, rows][:, :, cols])
        mu = np.asarray(floquet.multipliers(sub, int(self.odd.sum()))[0], complex)
        return mu[np.argsort(-np.abs(mu), kind="stable")]

    def test_functions(self, u, lam, F_u=None, stab=None) -> dict:
        """R1 (a second odd multiplier at +1); the core's LP and BP tests switched off."""
        return {PointKind.LP: 1.0, PointKind.BP: 1.0,
                PointKind.R1: cluster_test(self.odd_multipliers(u, lam), 1.0)}

    def special_data(self, kind, point, F_u=None) -> dict | None:
        """As :meth:`PeriodicCurveProblem.special_data`, with the odd multipliers (an R1 test
        zero where the two odd multipliers nearest +1 are not both near it is rejected)."""
        mu_odd = self.odd_multipliers(point.u, point.lam)
        if kind is PointKind.R1:
            d = np.sort(np.abs(mu_odd - 1.0))[:2]
            if d.size < 2 or d[1] > 1e-3:
                return None
            stab = point.stability if point.stability is not None else \
                self.stability(point.u, point.lam)
            orbit, alpha, _ = self.split(point.u)
            return {"multipliers": np.asarray(stab.values), "odd_multipliers": mu_odd,
                    "double_multiplier_error": float(d[1]),
                    "params": {self.alpha_name: alpha, self.param: float(point.lam)}}
        data = super().special_data(kind, point, F_u)
        if data is not None:
            data["odd_multipliers"] = mu_odd
        return data

    def record(self, u, lam) -> dict:
        rec = super().record(u, lam)
        rec["curve"]["symmetry"] = list(self.symmetry)
        return rec

    def describe(self) -> dict:
        d = super().describe()
        d.update({"class": "SymmetricPeriodicCurveProblem", "symmetry": list(self.symmetry)})
        return d


def check_orbit_symmetry_breaking(prob, u, params, odd, where, tol: float = 1e-6) -> None:
    """ValueError (one line, naming the point) unless the equations are equivariant (at the
    orbit's states at several times), the orbit ``u`` of ``prob`` lies on Fix(S) and the odd
    block of its collocation Jacobian is singular there (‖A v‖ / max|A| below ``tol`` for the
    near-null vector v of the odd block A by inverse iteration: an odd Floquet multiplier
    +1)."""
    X = prob.states(u)
    T = prob.period(u, params[prob.iparam])
    idx = np.linspace(0, X.shape[0] - 1, 4).astype(int)[:3]
    tau = prob.node_times()
    for i in idx:
        check_equivariant(prob.system, odd, X[i], params, t=tau[i] * T)
    off = float(np.max(np.abs(X[:, odd])))
    if off > tol * (1.0 + float(np.max(np.abs(X)))):
        raise ValueError(f"the {where} is off the symmetric subspace of the declared symmetry "
                         f"(max |odd state| = {off:.3g}): not a symmetry-breaking pitchfork")
    F_u, _ = prob.jacobian(u, float(params[prob.iparam]))
    _, crit = _masks(prob, odd)
    A = sp.csc_matrix(sp.csr_matrix(F_u)[crit][:, crit])
    V, _ = null_vectors(A, 1, seed=5)
    scale = float(abs(A).max())
    rel = float(np.linalg.norm(A @ V[:, 0])) / max(scale, 1e-300)
    if rel > tol:
        raise ValueError(f"the {where} does not break the declared symmetry: the odd block of "
                         f"the orbit's Jacobian is regular there (relative residual of its "
                         f"near-null vector {rel:.3g}; a pitchfork of orbits is an odd Floquet "
                         f"multiplier +1)")
