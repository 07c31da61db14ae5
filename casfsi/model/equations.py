"""Lagrange's equations of a :class:`~casfsi.model.assembly.Model` (docs/physics.md §0, §4.3, §9).

L = T + E_G − V + W (terms by :class:`~casfsi.model.energy.Role`), all polynomials in
z = (q, q̇[, a(q)]) built once by the exact engine of :mod:`casfsi.model.energy`.
By AD, with t an explicit symbol in the signals U(t), U̇(t), p(t)::

    g = ∂L/∂q̇,   M = ∂g/∂q̇ (constant, checked),
    M q̈ = ∂L/∂q − (∂g/∂q) q̇ − ∂g/∂t − C q̇,     C = M diag(2 ζ_j ω_j)   (docs/physics.md §9)

so the U̇ terms of docs/physics.md §4.3 come out of the differentiation. The first-order system is
x = (q, q̇), ẋ = (q̇, M⁻¹[...]) with M⁻¹ precomputed numerically.

**Scaling.** The quadratic terms (T, E_G, modal expressions) are differentiated by AD as above.
The large quartic potential Π = V − W (and the auxiliary û amplitudes a(q)) goes through
:func:`potential_derivatives`: ∇Π and ∇²Π are built once (AD of the polynomial with a free,
then the chain rule written out), and the System receives the Jacobian ∂f/∂x assembled from
them (``System.from_expr(jac_x=...)``), instead of AD of the whole right-hand side, which
replicates the graph once per direction through a(q).

Two backends (``equations(backend=...)``, :mod:`casfsi.model.mx_backend`, same numbers): ``"sx"`` unrolls the polynomial
into scalar SX operations (fastest code, but one C statement per operation: the 51-dof shell
would need 2.2 M statements, which gcc cannot compile in reasonable memory); ``"mx"`` keeps the
coefficient tables as data and evaluates Π, ∇Π, ∇²Π by gathers, elementwise products and
constant sparse scatter matrices (C loops over stored indices, compiles in seconds).
``"auto"`` picks MX above :data:`MX_ABOVE_TERMS` polynomial terms.

**Generalized forces.** Terms with ``domain = "force"`` and ``force(coords, q, qd, P)`` give
right-hand-side forces that derive from no energy (the open-volume flux terms of physics.md §7.5);
they are added to M q̈ = F before the Jacobian is taken.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .assembly import Model
from .energy import Role
from .inplane import Condensation, condensed_potential
from .mx_backend import direct_terms_mx, potential_derivatives_mx, rest_stiffness_mx
from .potential import full_mass_matrix, potential_derivatives, rest_stiffness


@dataclass
class Equations:
    """Symbols and expressions of M q̈ = F (see the module docstring).

    Attributes: q, qd, t, p (SX), M (numpy, constant), Minv, F (SX), qdd (SX, damping
    included), omegas (ω_j of the damping, rad/s), K0 (Hessian of V at rest), J (SX,
    ∂(q̇, q̈)/∂(q, q̇), assembled explicitly). With a condensation (``equations(condense=)``):
    q are the kept coordinates, K0 is the full model's, ``ystar``, ``ystar_dot`` the
    quasi-static in-plane coordinates and velocities, ``Pi_red`` the reduced potential
    Π(w, y*) (V − W, J), as expressions of (x, p, t).
    """
    q: ca.SX
    qd: ca.SX
    t: ca.SX
    p: ca.SX
    M: np.ndarray
    Minv: np.ndarray
    F: ca.SX
    qdd: ca.SX
    omegas: np.ndarray
    K0: np.ndarray
    J: ca.SX = None
    x: ca.SX = None
    ystar: ca.SX = None
    ystar_dot: ca.SX = None
    Pi_red: ca.SX = None


def equations(model: Model, signals_fn, damping=None, backend: str = "sx",
              condense: "Condensation | None" = None) -> Equations:
    """Lagrange's equations of ``model`` and their Jacobian.

    The small terms (T, E_G, modal expressions: quadratic) go through AD of the Lagrangian,
    t explicit (docs/physics.md §0, §4.3); the large polynomial potential Π = V − W through
    :func:`potential_derivatives` (gradient and Hessian assembled explicitly, chain rule
    through the auxiliary coordinates a(q)), so the Jacobian does not replicate the graph.

    Parameters
    ----------
    signals_fn : callable (t, P) -> dict of signal expressions (U, U_dot, p_s, p_m), where
        P maps parameter names to entries of the parameter vector
    damping : None, or (omega_ref, zeta(j, P, omega_j) -> SX or float) for modal damping
        (docs/physics.md §9; omega_j the reference ω of coordinate j, rad/s, for ζ(ω) such as "qlv")
    backend : "sx" (scalar graph, unrolled C: small models) or "mx" (the potential evaluated
        from its coefficient tables by gathers, products and sparse scatters: C loops over
        data arrays, compact for large models such as the 51-dof shell)
    condense : None, or a :class:`Condensation` (from :func:`inplane_condensation`): the
        equations of the coordinates ``condense.W`` only, the others at their quasi-static
        values y*(w) (inertia and damping of y dropped; see :func:`condensed_potential`).
        Damping keeps the ω_j of the full model.
    """
    from ..physics.damping import damping_acceleration, reference_omegas
    if backend not in ("sx", "mx"):
        raise ValueError(f"backend must be 'sx' or 'mx', got {backend!r}")
    Nf = model.n
    keep = list(range(Nf)) if condense is None else list(condense.W)
    N = len(keep)
    # ---- small terms (SX, AD of the Lagrangian)
    q, qd, t = ca.SX.sym("q", N), ca.SX.sym("qd", N), ca.SX.sym("t")
    p = ca.vertcat(*[ca.SX.sym(nm) for nm in model.param_names]) \
        if model.param_names else ca.SX.zeros(0, 1)
    P = {nm: p[i] for i, nm in enumerate(model.param_names)}
    sig = signals_fn(t, P)
    if backend == "mx":
        # the signals (U(t), U̇(t), p_m(t), ...) enter the small terms as placeholders s with
        # time derivatives ṡ, evaluated by their own Function of (t, p): ∂F/∂p is then
        # ∂F/∂s ∂s/∂p (a few columns) instead of AD through every harmonic of U(t) in each
        # entry of F (51-dof shell: an 11k-instruction SX Jacobian, 12 s of gcc -O2)
        sig_names = list(sig)
        S, Sd = ca.SX.sym("s", len(sig_names)), ca.SX.sym("s_dot", len(sig_names))
        sig_exprs = ca.vertcat(*[ca.SX(sig[k]) for k in sig_names]) if sig_names \
            else ca.SX.zeros(0, 1)
        sig_fun = ca.Function("signals", [t, p], [sig_exprs, ca.jacobian(sig_exprs, t)],
                              {"jac_penalty": 0})      # its Jacobian: a few rows, compact
        sig_small = {k: S[i] for i, k in enumerate(sig_names)}
    else:
        sig_small = sig
    direct_mx = backend == "mx" and bool(model.direct or model.forces)
    if direct_mx and condense is not None:
        raise NotImplementedError("expression or force terms with inplane='quasi-static'")
    if condense is None:       # MX backend: the expression terms are differentiated in MX below
        e = model.energies(q, qd, p, sig_small, roles=(Role.KINETIC, Role.GYROSCOPIC),
                           direct=not direct_mx)
    else:       # T without u̇, v̇; T and E_G do not involve y (checked by inplane_condensation)
        e = model.energies(condense.embed(q), condense.embed(qd), p, sig_small,
                           roles=(Role.KINETIC, Role.GYROSCOPIC))
    L = sum((r.sign * v for r, v in e.items()), ca.SX(0))
    g = ca.gradient(L, qd)
    Mx = ca.jacobian(g, qd)
    if ca.symvar(Mx):
        raise ValueError("the mass matrix ∂²L/∂q̇² depends on the state or parameters; "
                         "kinetic energies must be quadratic in q̇ with constant coefficients")
    M = np.array(ca.evalf(Mx).full())
    Minv = np.linalg.inv(M)
    F_small = ca.gradient(L, q) - ca.mtimes(ca.jacobian(g, q), qd) - ca.jacobian(g, t)
    if backend == "mx" and sig_names:           # ∂g/∂t through the signals: (∂g/∂s) ṡ
        F_small = F_small - ca.mtimes(ca.jacobian(g, S), Sd)
    if model.forces and not direct_mx:
        if condense is not None:
            raise NotImplementedError("generalized-force terms with inplane='quasi-static'")
        F_small = F_small + model.generalized_forces(q, qd, p, sig_small)
    dF_small = (ca.jacobian(F_small, q), ca.jacobian(F_small, qd))
    if backend == "mx":
        # two Functions, not one with three outputs: a call node evaluates (and AD of it
        # differentiates) every output, so f would compute ∂F/∂(q, q̇) too and ∂f/∂p would
        # carry the p-derivatives of those N × N blocks (51-dof shell: 64k lines of C in
        # jac_p, 30 s of gcc). jac_penalty 0: directional derivatives of F by its (sparse)
        # SX Jacobian times the seeds; the default forward sweep seeds q and q̇ densely too
        # (38 directions × the whole graph for ∂f/∂p: 53k lines of C)
        small = ca.Function("small", [q, qd, t, p, S, Sd], [F_small], {"jac_penalty": 0})
        small_d = ca.Function("small_d", [q, qd, t, p, S, Sd], list(dF_small))
        xs, t = ca.MX.sym("x", 2 * N), ca.MX.sym("t")       # MX inputs must be one symbol
        q, qd = xs[:N], xs[N:]
        p = ca.MX.sym("p", len(model.param_names))
        P = {nm: p[i] for i, nm in enumerate(model.param_names)}
        s_val, s_dot = sig_fun(t, p)
        F_small = small(q, qd, t, p, s_val, s_dot)
        dFq, dFqd = small_d(q, qd, t, p, s_val, s_dot)
        dF_small = (dFq, dFqd)
        if direct_mx:
            Fd, dFdq, dFdqd = direct_terms_mx(model, xs, t, p, signals_fn(t, P))
            F_small, dF_small = F_small + Fd, (dFq + dFdq, dFqd + dFdqd)
        if condense is None:
            _, grad, hess = potential_derivatives_mx(model, q, p, signals_fn(t, P), x=xs)
            K0 = np.array(ca.Function("K0", [xs, p, t], [hess])(
                np.zeros(2 * N), model.rest_parameters(), 0.0).full())
        else:
            Pi_red, grad, hess, ystar = condensed_potential(model, condense, q, p,
                                                            signals_fn(t, P), backend="mx")
            K0 = rest_stiffness_mx(model, signals_fn)
    else:
        if condense is None:
            _, grad, hess = potential_derivatives(model, q, p, sig)
        else:
            Pi_red, grad, hess, ystar = condensed_potential(model, condense, q, p, sig)
        K0 = rest_stiffness(model)
    X = ca.MX if backend == "mx" else ca.SX
    F = F_small - grad
    dF_dq = dF_small[0] - hess
    dF_dqd = dF_small[1]
    omegas = np.zeros(N)
    Mi = ca.sparsify(ca.DM(Minv))   # M is often diagonal: skip exact zeros
    qdd = ca.mtimes(Mi, F)
    dqdd_dqd = ca.mtimes(Mi, dF_dqd)
    if damping is not None:
        omega_ref, zetas = damping
        Mfull = M if condense is None else full_mass_matrix(model)
        omegas_full = reference_omegas(Mfull, K0, omega_ref)
        omegas = omegas_full[keep]
        zs = [zetas(j, P, float(omegas_full[j])) for j in keep]
        qdd = qdd + damping_acceleration(qd, omegas, zs)
        dqdd_dqd = dqdd_dqd + ca.diag(ca.vertcat(*[-2.0 * zs[j] * float(omegas[j])
                                                   for j in range(N)]))
    J = ca.vertcat(ca.horzcat(X(N, N), X.eye(N)),          # X(N, N): structurally empty
                   ca.horzcat(ca.mtimes(Mi, dF_dq), dqdd_dqd))
    x = xs if backend == "mx" else ca.vertcat(q, qd)
    eqs = Equations(q, qd, t, p, M, Minv, F, qdd, omegas, K0, J, x)
    if condense is not None:
        # ẏ* = (∂y*/∂w) ẇ + ∂y*/∂t (the quasi-static in-plane velocities, for lifting)
        yd = ca.mtimes(ca.jacobian(ystar, x)[:, :N], qd) + ca.jacobian(ystar, t)
        eqs.ystar, eqs.ystar_dot, eqs.Pi_red = ystar, yd, Pi_red
    return eqs
