"""Quasi-static in-plane coordinates: the exact condensation of u, v of a plate model.

See :class:`Condensation`; used by ``system_from_case(inplane="quasi-static")``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .assembly import Model
from .energy import Polynomial, Role
from .mx_backend import potential_derivatives_mx
from .potential import potential_derivatives
from .terms import integrate_term, term_role


#: values of ``system_from_case(inplane=...)``
INPLANE_OPTIONS = ("dynamic", "quasi-static")


@dataclass
class Condensation:
    """Quasi-static in-plane coordinates y = (u, v) of a plate (``inplane="quasi-static"``).

    For the von Kármán plate (docs/physics.md §1.8) Π = V − W is quadratic in y for given w,
    Π = ½ yᵀ K_yy y + yᵀ g(w, t) + Π_w(w, t) with K_yy constant, so ∂Π/∂y = 0 gives
    y*(w, t) = −K_yy⁻¹ g(w, t) exactly; the reduced Lagrangian is L(w, ẇ, y*(w, t)) with T
    without u̇, v̇ (their inertia and damping are neglected: relative error of order
    (Ω/ω_y)², ω_y the lowest in-plane frequency).

    Attributes
    ----------
    N : int, coordinates of the full model
    W : tuple of int, kept coordinates (w), positions in the case basis
    Y : tuple of int, condensed coordinates (u, v)
    labels_w, labels_y : tuple of str, their labels
    K_yy : (len(Y), len(Y)) array, the constant ∂²Π/∂y², N/m
    y_fun : ca.Function (t, x, p) -> (y*, ẏ*, Π_red) on the reduced state x = (w, ẇ), set
        by :func:`system_from_case`
    """
    N: int
    W: tuple
    Y: tuple
    labels_w: tuple
    labels_y: tuple
    K_yy: np.ndarray
    y_fun: object = None

    def embed(self, qw, qy=None):
        """Full coordinate vector from kept ones (SX/MX), y = ``qy`` (default 0)."""
        X = ca.MX if isinstance(qw, ca.MX) else ca.SX
        out = [X(0)] * self.N
        for k, i in enumerate(self.W):
            out[i] = qw[k]
        if qy is not None:
            for k, i in enumerate(self.Y):
                out[i] = qy[k]
        return ca.vertcat(*out)

    def inplane(self, t, x, p):
        """(y*, ẏ*) at reduced state(s) x = (w, ẇ): arrays (len(Y),) or (n, len(Y))."""
        x = np.asarray(x, float)
        if x.ndim == 1:
            y, yd, _ = self.y_fun(t, x, p)
            return np.asarray(y).ravel(), np.asarray(yd).ravel()
        t = np.broadcast_to(np.asarray(t, float), (x.shape[0],))
        rows = [self.inplane(ti, xi, p) for ti, xi in zip(t, x)]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    def potential(self, t, x, p) -> float:
        """Reduced potential Π_red = (V − W)(w, y*(w, t)) at a reduced state x, J."""
        return float(self.y_fun(t, np.asarray(x, float), p)[2])

    def lift(self, t, x, p):
        """Full state (q, q̇) of the case System from reduced state(s) x = (w, ẇ), with
        q_y = y*(w, t), q̇_y = ẏ* = (∂y*/∂w) ẇ + ∂y*/∂t."""
        x = np.asarray(x, float)
        one = x.ndim == 1
        xs = np.atleast_2d(x)
        y, yd = self.inplane(t, x, p)
        y, yd = np.atleast_2d(y), np.atleast_2d(yd)
        n, N = len(self.W), self.N
        out = np.zeros((xs.shape[0], 2 * N))
        out[:, list(self.W)] = xs[:, :n]
        out[:, [N + i for i in self.W]] = xs[:, n:]
        out[:, list(self.Y)] = y
        out[:, [N + i for i in self.Y]] = yd
        return out[0] if one else out


def inplane_condensation(model: Model, terms=None) -> Condensation:
    """Check that the in-plane coordinates (fields u, v) of a plate model can be condensed
    exactly and return the :class:`Condensation`.

    Conditions (ValueError naming the offending term otherwise, when ``terms`` — the energy
    terms the model was built from — are given): T and E_G do not involve u, v, and u̇, v̇
    only through Σ c_ij u̇_i u̇_j (dropped); V − W is at most quadratic in y = (u, v), its
    yy-part with constant coefficients (so loads linear in y, e.g. the follower pressure of
    docs/physics.md §5.3, ``−p_s w (u,x + v,y)``, are allowed: y* then depends on t).
    """
    N = model.n
    labels = tuple(model.basis.labels)
    if model.aux is not None or len(getattr(model.basis, "aux", ())) > 0:
        raise NotImplementedError("inplane='quasi-static': models with auxiliary coordinates "
                                  "(shells) are not supported")
    Y = tuple(i for i in range(N) if model.basis.field_of(i) in ("u", "v"))
    W = tuple(i for i in range(N) if i not in set(Y))
    bad = _inplane_violations(model.polys, model.direct, model, Y)
    if bad:
        where = ""
        if terms is not None:
            named = _offending_terms(model, terms, Y)
            where = f" (terms: {', '.join(named)})" if named else ""
        raise ValueError("inplane='quasi-static' needs energies in which u, v enter only "
                         "through a potential quadratic in (u, v) with constant (u, v) "
                         "stiffness and a kinetic energy ½ c u̇², ½ c v̇²; violated by "
                         f"{'; '.join(bad)}{where}")
    pos = {i: k for k, i in enumerate(Y)}
    K = np.zeros((len(Y), len(Y)))
    for role in (Role.POTENTIAL, Role.WORK):
        for g in model.polys.get(role, Polynomial()).groups:
            c = -role.sign * float(ca.evalf(ca.SX(g.coef))) if _is_const(g.coef) else None
            for mono, v in g.table.items():
                if len(mono) == 2 and mono[0] in pos and mono[1] in pos and v != 0.0:
                    i, j = pos[mono[0]], pos[mono[1]]
                    if i == j:
                        K[i, i] += 2.0 * c * v
                    else:
                        K[i, j] += c * v
                        K[j, i] += c * v
    if Y and np.min(np.linalg.eigvalsh(K)) <= 0.0:
        raise ValueError("inplane='quasi-static': the in-plane stiffness K_yy is not positive "
                         "definite (no unique minimiser y*(w))")
    return Condensation(N, W, Y, tuple(labels[i] for i in W), tuple(labels[i] for i in Y), K)


def _is_const(coef) -> bool:
    return not ca.symvar(ca.SX(coef))


def _inplane_violations(polys, direct, model, Y) -> list:
    """Descriptions of the ways the energies involve y = (u, v) beyond what the quasi-static
    condensation allows (see :func:`inplane_condensation`)."""
    N = model.n
    ys, yds = set(Y), {N + i for i in Y}
    out = []
    for role, poly in polys.items():
        for g in poly.groups:
            const = _is_const(g.coef)
            for mono, v in g.table.items():
                if v == 0.0:
                    continue
                ny = sum(i in ys for i in mono)
                nyd = sum(i in yds for i in mono)
                if role in (Role.KINETIC, Role.GYROSCOPIC):
                    if ny:
                        msg = f"{role.value} energy depends on u, v"
                    elif nyd and (role is Role.GYROSCOPIC or nyd != len(mono) or not const):
                        msg = f"{role.value} energy couples u̇, v̇ with other coordinates"
                    else:
                        continue
                elif ny > 2 or (ny == 2 and len(mono) > 2):
                    msg = f"{role.value} term not quadratic in u, v (u, v times w)"
                elif ny == 2 and not const:
                    msg = f"{role.value} term with parameter-dependent (u, v) stiffness"
                else:
                    continue
                if msg not in out:
                    out.append(msg)
    if Y and direct:
        q, qd = ca.SX.sym("q", N), ca.SX.sym("qd", N)
        yv = ca.vertcat(*[q[i] for i in Y], *[qd[i] for i in Y])
        for role, term in direct:
            e = term.modal_expr(model.coords, q, qd, dict(model.params))
            if ca.depends_on(e, yv):
                out.append(f"{role.value} term {type(term).__name__} depends on u, v or u̇, v̇")
    return out


def _offending_terms(model, terms, Y) -> list:
    """Names of the terms that violate the conditions (integrated again, one by one: only on
    the error path)."""
    names = []
    for term in terms:
        role = term_role(term)
        if getattr(term, "domain", "surface") == "modal" and hasattr(term, "modal_expr"):
            if _inplane_violations({}, [(role, term)], model, Y):
                names.append(type(term).__name__)
            continue
        poly = integrate_term(term, model.basis, model.params, 8)
        if _inplane_violations({role: poly}, [], model, Y):
            names.append(type(term).__name__)
    return names


def condensed_potential(model: Model, cond: Condensation, q, p, signals, backend="sx"):
    """The reduced potential Π_red(w) = Π(w, y*(w)), its gradient and Hessian, and y*(w), at
    kept coordinates q (SX for ``backend="sx"``, MX for ``"mx"``): (Π, ∇Π, ∇²Π, y*).

    y* = −K_yy⁻¹ g(w), g = ∂Π/∂y at y = 0 (Π quadratic in y); since ∂Π/∂y = 0 at y*,
    ∇Π_red = ∂Π/∂w at (w, y*) and ∇²Π_red = Π_ww − Π_wy K_yy⁻¹ Π_yw at (w, y*) (Schur
    complement; Π_yy = K_yy).
    """
    derivs = potential_derivatives_mx if backend == "mx" else potential_derivatives
    W, Y = list(cond.W), list(cond.Y)
    if not Y:
        Pi, grad, hess = derivs(model, cond.embed(q), p, signals)
        return Pi, grad, hess, (ca.MX if backend == "mx" else ca.SX).zeros(0, 1)
    _, g0, _ = derivs(model, cond.embed(q), p, signals)
    Kinv = ca.DM(np.linalg.solve(cond.K_yy, np.eye(len(Y))))
    ystar = -ca.mtimes(Kinv, g0[Y])
    Pi, grad, hess = derivs(model, cond.embed(q, ystar), p, signals)
    hred = hess[W, W] - ca.mtimes([hess[W, Y], Kinv, hess[Y, W]])
    return Pi, grad[W], hred, ystar
