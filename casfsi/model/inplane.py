"""Quasi-static in-plane coordinates: the condensation of u, v of a plate or shell model.

See :class:`Condensation`; used by ``system_from_case(inplane="quasi-static")``. Plates (von
Kármán): Π quadratic in y = (u, v), y*(w, t) in closed form. Shells (Novozhilov): Π is a quartic
in y as well, y*(w, t) is the root of ∂Π/∂y = 0 found by Newton's method inside the CasADi graph
(:data:`SHELL_NEWTON_STEPS` steps, derivatives by the implicit-function theorem).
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

#: Newton steps from y = 0 for the shells' y*(w, t) (:func:`condensed_potential`). Measured on
#: the 51-dof ``shell-isotropic`` (relative residual ‖∂Π/∂y‖/‖K_yy y*‖ after 1, 2, 3, 4, 5
#: steps): at its loaded static state (p̄ = 11.9 kPa: w up to 2.6 h, y up to 1.9 h) 3.2e-2,
#: 2.3e-5, 8.7e-12, 1.8e-16; with every w of that state moved by a random ±1 h 6.8e-2, 7.0e-4,
#: 2.3e-7, 2.8e-14, 1.8e-16 (quadratic convergence); 5 leaves rounding with a margin.
SHELL_NEWTON_STEPS = 5


@dataclass
class Condensation:
    """Quasi-static in-plane coordinates y = (u, v) of a plate or shell (``inplane="quasi-static"``).

    For the von Kármán plate (docs/physics.md §1.8) Π = V − W is quadratic in y for given w,
    Π = ½ yᵀ K_yy y + yᵀ g(w, t) + Π_w(w, t) with K_yy constant, so ∂Π/∂y = 0 gives
    y*(w, t) = −K_yy⁻¹ g(w, t) exactly; the reduced Lagrangian is L(w, ẇ, y*(w, t)) with T
    without u̇, v̇ (their inertia and damping are neglected: relative error of order
    (Ω/ω_y)², ω_y the lowest in-plane frequency).

    **Shells** (``newton_steps > 0``). In Novozhilov's strains (docs/physics.md §1.1) u, v enter
    nonlinearly — ε_x0 ∋ ½(u,x² + v,x²), ε_θ0 ∋ ½[(u,θ/R)² + ((v,θ + w)/R)² + ((w,θ − v)/R)²],
    γ_xθ0 ∋ u,x u,θ/R + v,x (v,θ + w)/R, and the axial correction û (§1.7) is quadratic in v,x
    — so Π has terms of degree 3 and 4 in y (51-dof ``shell-isotropic``: 27 % of its 98 k
    potential terms) and ∂Π/∂y = 0 is a cubic system with w-dependent stiffness ∂²Π/∂y²(w, y).
    y*(w, t) is then its root, computed in the graph by ``newton_steps`` Newton steps from
    y = 0 with the exact ∂²Π/∂y² (the first step is the linearised elimination); the last step
    is differentiated with the earlier iterate held fixed, so ∂y*/∂(w, p) is the
    implicit-function derivative −(∂²Π/∂y²)⁻¹ ∂²Π/∂y∂(w, p) and ∂f/∂x the Schur complement at
    y*. Exact to the Newton residual (``Condensation.residual``, reported by ``y_fun``), i.e.
    to rounding once converged; the neglected in-plane inertia is the same (Ω/ω_y)² as for
    plates, ω_y ≈ 10–100× the w frequencies of a shell.

    Attributes
    ----------
    N : int, coordinates of the full model
    W : tuple of int, kept coordinates (w), positions in the case basis
    Y : tuple of int, condensed coordinates (u, v)
    labels_w, labels_y : tuple of str, their labels
    K_yy : (len(Y), len(Y)) array, the constant ∂²Π/∂y² (shells: at rest, w = 0, no loads), N/m
    newton_steps : 0 (plates: closed form) or the Newton steps of the shells' y*
    y_fun : ca.Function (t, x, p) -> (y*, ẏ*, Π_red, ∂Π/∂y at y*) on the reduced state
        x = (w, ẇ), set by :func:`system_from_case`
    """
    N: int
    W: tuple
    Y: tuple
    labels_w: tuple
    labels_y: tuple
    K_yy: np.ndarray
    y_fun: object = None
    newton_steps: int = 0
    gy_star: object = None      # ∂Π/∂y at (w, y*) as an expression (set by condensed_potential)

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
            out = self.y_fun(t, x, p)
            return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()
        t = np.broadcast_to(np.asarray(t, float), (x.shape[0],))
        rows = [self.inplane(ti, xi, p) for ti, xi in zip(t, x)]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    def potential(self, t, x, p) -> float:
        """Reduced potential Π_red = (V − W)(w, y*(w, t)) at a reduced state x, J."""
        return float(self.y_fun(t, np.asarray(x, float), p)[2])

    def residual(self, t, x, p) -> float:
        """Relative stationarity residual ‖∂Π/∂y(w, y*)‖ / ‖K_yy y*‖ at a reduced state x
        (0 up to rounding for plates; the Newton residual for shells)."""
        out = self.y_fun(t, np.asarray(x, float), p)
        y, gy = np.asarray(out[0]).ravel(), np.asarray(out[3]).ravel()
        scale = np.linalg.norm(self.K_yy @ y)
        return float(np.linalg.norm(gy) / scale) if scale > 0 else float(np.linalg.norm(gy))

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


def inplane_condensation(model: Model, terms=None, nonlinear: bool = False) -> Condensation:
    """Check that the in-plane coordinates (fields u, v) of a model can be condensed and
    return the :class:`Condensation`.

    Conditions (ValueError naming the offending term otherwise, when ``terms`` — the energy
    terms the model was built from — are given): T and E_G do not involve u, v, and u̇, v̇
    only through Σ c_ij u̇_i u̇_j (dropped); V − W is at most quadratic in y = (u, v), its
    yy-part with constant coefficients (so loads linear in y, e.g. the follower pressure of
    docs/physics.md §5.3, ``−p_s w (u,x + v,y)``, are allowed: y* then depends on t).

    ``nonlinear=True`` (shells, Novozhilov strains and the û amplitudes a(q)): V − W may be
    any polynomial in y (and a(q)); y* is then found by Newton's method in the graph
    (``newton_steps`` = :data:`SHELL_NEWTON_STEPS`, see :class:`Condensation`). The kinetic
    conditions stay; expression and force terms (the pulse-wave terms of docs/physics.md §7)
    are refused (NotImplementedError): their forces on u, v would enter the in-plane
    equilibrium, which the condensation does not include.
    """
    N = model.n
    labels = tuple(model.basis.labels)
    if not nonlinear and (model.aux is not None or len(getattr(model.basis, "aux", ())) > 0):
        raise NotImplementedError("inplane='quasi-static': models with auxiliary coordinates "
                                  "(shells) are not supported")
    Y = tuple(i for i in range(N) if model.basis.field_of(i) in ("u", "v"))
    W = tuple(i for i in range(N) if i not in set(Y))
    if nonlinear and (model.direct or model.forces):
        names = sorted({type(t).__name__ for _, t in model.direct} |
                       {type(t).__name__ for t in model.forces})
        raise NotImplementedError(
            "inplane='quasi-static' is implemented for plates and for shells without pulse-wave "
            f"terms; this model has expression/force terms (physics §7: {', '.join(names)}), "
            "not carried into the condensed equations (their generalized forces on u, v would "
            "enter the in-plane equilibrium ∂Π/∂y = Q_y; the condensation takes the root of "
            "∂Π/∂y = 0)")
    bad = _inplane_violations(model.polys, model.direct, model, Y)
    if nonlinear:       # Π may be any polynomial in y: only the kinetic conditions remain
        bad = [b for b in bad if b.startswith((Role.KINETIC.value, Role.GYROSCOPIC.value))]
    if bad:
        where = ""
        if terms is not None:
            named = _offending_terms(model, terms, Y)
            where = f" (terms: {', '.join(named)})" if named else ""
        raise ValueError("inplane='quasi-static' needs energies in which u, v enter only "
                         "through a potential quadratic in (u, v) with constant (u, v) "
                         "stiffness and a kinetic energy ½ c u̇², ½ c v̇²; violated by "
                         f"{'; '.join(bad)}{where}")
    if nonlinear:
        K = _rest_yy_stiffness(model, Y)
        if Y and np.min(np.linalg.eigvalsh(K)) <= 0.0:
            raise ValueError("inplane='quasi-static': the in-plane stiffness K_yy at rest is "
                             "not positive definite (no unique minimiser y*(w))")
        return Condensation(N, W, Y, tuple(labels[i] for i in W), tuple(labels[i] for i in Y),
                            K, newton_steps=SHELL_NEWTON_STEPS)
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


def _rest_yy_stiffness(model, Y) -> np.ndarray:
    """∂²Π/∂y² at q = 0 with every parameter and signal 0 (MX tables), N/m."""
    q = ca.MX.sym("q", model.n)
    p0 = ca.DM(model.rest_parameters())
    _, _, H = potential_derivatives_mx(model, q, p0, {})
    K = np.array(ca.Function("K0", [q], [H])(np.zeros(model.n)).full())
    return K[np.ix_(list(Y), list(Y))]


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

    Plates: y* = −K_yy⁻¹ g(w), g = ∂Π/∂y at y = 0 (Π quadratic in y). Shells
    (``cond.newton_steps`` > 0): y* the Newton root of ∂Π/∂y(w, y) = 0 (:class:`Condensation`).
    Since ∂Π/∂y = 0 at y*, ∇Π_red = ∂Π/∂w at (w, y*) and ∇²Π_red = Π_ww − Π_wy Π_yy⁻¹ Π_yw at
    (w, y*) (Schur complement; Π_yy = K_yy for plates). Sets ``cond.gy_star`` = ∂Π/∂y at
    (w, y*) (the residual, ≈ 0).
    """
    derivs = potential_derivatives_mx if backend == "mx" else potential_derivatives
    W, Y = list(cond.W), list(cond.Y)
    if not Y:
        Pi, grad, hess = derivs(model, cond.embed(q), p, signals)
        cond.gy_star = (ca.MX if backend == "mx" else ca.SX).zeros(0, 1)
        return Pi, grad, hess, (ca.MX if backend == "mx" else ca.SX).zeros(0, 1)
    if cond.newton_steps:
        return _newton_condensed(model, cond, q, p, signals, backend)
    _, g0, _ = derivs(model, cond.embed(q), p, signals)
    Kinv = ca.DM(np.linalg.solve(cond.K_yy, np.eye(len(Y))))
    ystar = -ca.mtimes(Kinv, g0[Y])
    Pi, grad, hess = derivs(model, cond.embed(q, ystar), p, signals)
    hred = hess[W, W] - ca.mtimes([hess[W, Y], Kinv, hess[Y, W]])
    cond.gy_star = grad[Y]
    return Pi, grad[W], hred, ystar


def _newton_condensed(model, cond, q, p, signals, backend):
    """:func:`condensed_potential` of a shell: y* by ``cond.newton_steps`` Newton steps on
    ∂Π/∂y = 0 from y = 0, each with the exact Hessian block (one Function per step kind, so
    the coefficient tables appear once in the generated code). The iterate before the last step
    is held fixed for AD (``stop_diff``): the last step's derivative is then the
    implicit-function one, −Π_yy⁻¹ ∂(∂Π/∂y)/∂(w, p)."""
    X = ca.MX if backend == "mx" else ca.SX
    derivs = potential_derivatives_mx if backend == "mx" else potential_derivatives
    W, Y, N = list(cond.W), list(cond.Y), cond.N
    nW, nY = len(W), len(Y)
    vals = [X(v) if not isinstance(v, (ca.SX, ca.MX)) else v for v in signals.values()]
    outer = ca.symvar(ca.vertcat(p, *vals)) if (p.numel() or vals) else []
    qf = X.sym("q", N)
    Pi, g, H = derivs(model, qf, p, signals)
    pi_f = ca.Function("inplane_Pi", [qf, *outer], [Pi])
    g_f = ca.Function("inplane_grad", [qf, *outer], [g])
    H_f = ca.Function("inplane_hess", [qf, *outer], [H])
    # q_full = E_W w + E_Y y (constant selection matrices)
    EW = ca.DM.zeros(N, nW)
    EY = ca.DM.zeros(N, nY)
    for k, i in enumerate(W):
        EW[i, k] = 1.0
    for k, i in enumerate(Y):
        EY[i, k] = 1.0
    EW, EY = ca.sparsify(EW), ca.sparsify(EY)
    ws, ys = X.sym("w", nW), X.sym("y", nY)
    qs = ca.mtimes(EW, ws) + ca.mtimes(EY, ys)
    gs, Hs = g_f(qs, *outer), H_f(qs, *outer)
    step = ca.Function("inplane_newton_step", [ws, ys, *outer],
                       [ys - ca.solve(Hs[Y, Y], gs[Y])])
    y = X.zeros(nY, 1)
    for _ in range(cond.newton_steps - 1):
        y = step(q, y, *outer)
    if backend == "mx":
        y = ca.stop_diff(y, 1)
        qy = ca.mtimes(EW, q) + ca.mtimes(EY, y)
        Hy = ca.stop_diff(H_f(qy, *outer), 1)
    else:       # SX: no stop_diff; the last step is differentiated through (same at the root)
        qy = ca.mtimes(EW, q) + ca.mtimes(EY, y)
        Hy = H_f(qy, *outer)
    ystar = y - ca.solve(Hy[Y, Y], g_f(qy, *outer)[Y])
    qstar = ca.mtimes(EW, q) + ca.mtimes(EY, ystar)
    grad, hess = g_f(qstar, *outer), H_f(qstar, *outer)
    hred = hess[W, W] - ca.mtimes(hess[W, Y], ca.solve(hess[Y, Y], hess[Y, W]))
    cond.gy_star = grad[Y]
    return pi_f(qstar, *outer), grad[W], hred, ystar
