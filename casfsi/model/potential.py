"""The polynomial potential Π = V − W of a model: Π, ∇Π, ∇²Π (SX backend), the rest stiffness
and the mass matrix (docs/physics.md §9).

∇Π and ∇²Π are built once per model and role set (AD of the polynomial with the auxiliary
amplitudes a free, then the chain rule through a(q) written out) and cached on the model; see
:func:`potential_derivatives`. The MX version of the same formulas is in
:mod:`casfsi.model.mx_backend`.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .assembly import Model
from .energy import MonomialCache, Polynomial, Role


def potential_derivatives(model: Model, q, p, signals, roles=(Role.POTENTIAL, Role.WORK)):
    """Π = −Σ_roles sign·E (default V − W), ∇_q Π and ∇²_q Π as SX in q, p, t.

    With auxiliary coordinates a(q) (quadratic in q, physics.md §1.7): Π(q, a) is differentiated
    with a free (g = ∂Π/∂(q, a), H = ∂g/∂(q, a), cheap: each monomial has ≤ 4 variables),
    then ``∇Π = g_q + J_aᵀ g_a`` and
    ``∇²Π = H_qq + H_qa J_a + J_aᵀ H_aq + J_aᵀ H_aa J_a + Σ_k g_a,k ∇²a_k`` with a = a(q).
    The derivatives are built once per model and role set, in the parameter and signal
    placeholders, then substituted (so equations, static states and damping share them).
    """
    qs, exprs = _potential_tables(model, tuple(roles))
    out = model.substitute([ca.substitute(e, qs, q) for e in exprs], p, signals)
    return out[0], out[1], out[2]


def _potential_tables(model, roles):
    key = ("potential", roles)
    if key in model.cache:
        return model.cache[key]
    N, K = model.n, len(model.basis.aux)
    q = ca.SX.sym("q", N)
    a = ca.SX.sym("a", K)
    qd0 = ca.SX.sym("qd_unused", N)
    z = ca.vertcat(q, qd0, a)
    cache = MonomialCache(z)
    Pi = ca.SX(0)
    for r in roles:
        if r in model.polys:
            Pi = Pi - r.sign * model.polys[r].expr(z, cache)   # Π = −L: +V, −W
    if ca.depends_on(Pi, qd0):
        raise ValueError("potential/work terms must not depend on velocities")
    y = ca.vertcat(q, a)
    gy = ca.gradient(Pi, y)
    Hy = ca.jacobian(gy, y)
    if K == 0:
        model.cache[key] = (q, (Pi, gy, Hy))
        return model.cache[key]
    aq = model.aux(q)
    Ja = ca.jacobian(aq, q)
    gq, ga = gy[:N], gy[N:]
    Hqq, Hqa, Haa = Hy[:N, :N], Hy[:N, N:], Hy[N:, N:]
    grad = gq + ca.mtimes(Ja.T, ga)
    HqaJ = ca.mtimes(Hqa, Ja)
    hess = Hqq + HqaJ + HqaJ.T + ca.mtimes([Ja.T, Haa, Ja])
    for k in range(K):
        Hk = ca.hessian(aq[k], q)[0]
        if ca.symvar(Hk):
            raise ValueError("auxiliary amplitudes a(q) must be at most quadratic in q")
        hess = hess + ga[k] * ca.sparsify(ca.DM(ca.evalf(Hk)))
    model.cache[key] = (q, tuple(ca.substitute(v, a, aq) for v in (Pi, grad, hess)))
    return model.cache[key]


def rest_stiffness(model: Model) -> np.ndarray:
    """K = ∂²V/∂q² at q = 0 with every parameter and signal 0 (U = 0, no pressure, no
    pre-load; design variables at their defaults): the reference stiffness of modal damping
    (docs/physics.md §9)."""
    N = model.n
    q = ca.SX.sym("q", N)
    p0 = ca.DM(model.rest_parameters())
    work = model.polys.get(Role.WORK, Polynomial())
    # loads vanish with all parameters and signals 0: reuse the V − W tables when they do
    roles = (Role.POTENTIAL, Role.WORK) if all(ca.symvar(g.coef) for g in work.groups) \
        else (Role.POTENTIAL,)
    _, _, H = potential_derivatives(model, q, p0, {}, roles=roles)
    return np.array(ca.Function("H", [q], [H])(np.zeros(N)).full())


def full_mass_matrix(model: Model) -> np.ndarray:
    """M = ∂²T/∂q̇² of the full model (all coordinates), numeric."""
    N = model.n
    q, qd = ca.SX.sym("q", N), ca.SX.sym("qd", N)
    p = ca.SX.zeros(len(model.param_names))
    T = model.energies(q, qd, p, {}, roles=(Role.KINETIC,)).get(Role.KINETIC, ca.SX(0))
    H = ca.hessian(T, qd)[0]
    return np.array(ca.evalf(ca.substitute(H, ca.vertcat(q, qd), ca.DM.zeros(2 * N))).full())
