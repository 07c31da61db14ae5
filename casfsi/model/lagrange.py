"""Lagrange's equations from the energies, and the System of a case (docs/physics.md §0, §4.3, §9).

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

Two backends (``system_from_case(backend=...)``, same numbers): ``"sx"`` unrolls the polynomial
into scalar SX operations (fastest code, but one C statement per operation: the 51-dof shell
would need 2.2 M statements, which gcc cannot compile in reasonable memory); ``"mx"`` keeps the
coefficient tables as data and evaluates Π, ∇Π, ∇²Π by gathers, elementwise products and
constant sparse scatter matrices (C loops over stored indices, compiles in seconds).
``"auto"`` picks MX above :data:`MX_ABOVE_TERMS` polynomial terms.

>>> from casfsi.model.lagrange import system_from_case       # doctest: +SKIP
>>> s = system_from_case("plate-pulsatile")                   # doctest: +SKIP
>>> s.labels[:2], s.forcing_parameter                         # doctest: +SKIP
(('w1,1', 'w2,1'), 'flow.Omega')

**System conventions.** State labels: the coordinate labels for q (``"w1,1"``) and
``"<label>_dot"`` for q̇. Parameters: the case's runtime parameters (dotted names,
``case.runtime_parameters()``) with the case values as defaults. Forcing parameter
``"flow.Omega"`` when the flow or the pressure pulsates. Observables ``"w/h@x=..,y=.."``
(plates) or ``"w/h@x=..,th=.."`` (shells), see :func:`w_observables`.

**In-plane inertia** (``system_from_case(inplane="quasi-static")``, plates): u, v are condensed
exactly to their minimiser y*(w, t) of the potential (:class:`Condensation`,
:func:`condensed_potential`); the System is then on (w, ẇ), labelled by the w coordinates,
and ``system.inplane.lift(t, x, p)`` gives back the full state.

**Signals** (keys of the mapping ``p`` seen by the terms, besides the dotted parameters):
``"U"`` U(t) (m/s), ``"U_dot"`` U̇(t) (m/s²), ``"p_s"`` plate pressure p_s(t) (Pa),
``"p_m"`` shell transmural pressure p_m(t) (Pa), ``"t"`` the time itself (s: the pulse-wave
terms of :mod:`casfsi.physics.pulse_wave` build U(x, t) from it). With a finite wave speed U(t),
p_m(t) are the inlet values U(0, t), p_m(0, t), and the pulse-wave terms add the rest (physics §7).

**Generalized forces.** Terms with ``domain = "force"`` and ``force(coords, q, qd, P)`` give
right-hand-side forces that derive from no energy (the open-volume flux terms of physics.md §7.5);
they are added to M q̈ = F before the Jacobian is taken.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .energy import MonomialCache, Polynomial, Role, integrate

SIGNALS = ("U", "U_dot", "p_s", "p_m", "t")
_ROLE_CODES = {"T": Role.KINETIC, "V": Role.POTENTIAL, "W": Role.WORK, "E": Role.GYROSCOPIC}


def term_role(term) -> Role:
    """Role of a term: a :class:`Role`, or the codes "T", "V", "W", "E" (E: a Lagrangian
    density such as T_F + E_G − V_F, entering L with sign +)."""
    r = getattr(term, "role", None)
    if isinstance(r, Role):
        return r
    if r in _ROLE_CODES:
        return _ROLE_CODES[r]
    raise ValueError(f"{type(term).__name__}: role must be a Role or one of "
                     f"{list(_ROLE_CODES)}, got {r!r}")


@dataclass
class Model:
    """A basis and its energy terms, integrated once (see the module docstring).

    Attributes
    ----------
    name : str
    basis : ModalBasis
    param_names : tuple of str, runtime parameters (dotted names)
    defaults : np.ndarray, their default values
    params : dict name -> SX symbol (``P`` seen by the terms; signals are placeholders)
    polys : dict Role -> Polynomial
    direct : list of (Role, term) for terms given as expressions (``modal_expr``)
    aux : callable q -> SX (K,) amplitudes of the auxiliary coordinates, or None
    coords : the case coordinates (passed to ``modal_expr`` terms)
    build_s : seconds spent integrating
    design : names of the build-time numbers kept symbolic as design variables
        (:mod:`casfsi.optimize.variables`): the rest stiffness of modal damping takes them at
        their defaults, every other parameter (loads, pre-load) at 0
    forces : list of terms with ``force(coords, q, qd, P)`` (generalized forces, N)
    """
    name: str
    basis: object
    param_names: tuple
    defaults: np.ndarray
    params: dict
    polys: dict
    direct: list = field(default_factory=list)
    aux: object = None
    coords: tuple = ()
    build_s: float = 0.0
    cache: dict = field(default_factory=dict, repr=False)
    design: tuple = ()

    def rest_parameters(self) -> np.ndarray:
        """Parameter vector of the rest state (physics §9): 0, design variables at defaults."""
        return np.array([v if nm in self.design else 0.0
                         for nm, v in zip(self.param_names, self.defaults)], float)
    forces: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.basis.n

    def n_terms(self) -> dict:
        """Nonzero polynomial entries per role."""
        return {r.value: p.n_terms for r, p in self.polys.items()}

    # -------------------------------------------------------------- expressions
    def energies(self, q, qd, p, signals: dict, roles=None, direct=True) -> dict:
        """{Role: SX} at symbols q, qd, parameter vector p (SX, order of param_names) and
        signal expressions ``signals`` (missing signals are 0); ``roles`` selects the
        polynomial terms, ``direct`` includes the expression terms (``modal_expr``, any role)."""
        z = ca.vertcat(q, qd) if self.aux is None else ca.vertcat(q, qd, self.aux(q))
        cache = MonomialCache(z)
        out = {r: poly.expr(z, cache) for r, poly in self.polys.items()
               if roles is None or r in roles}
        pmap = dict(self.params)
        for role, term in (self.direct if direct else ()):
            out[role] = out.get(role, ca.SX(0)) + term.modal_expr(self.coords, q, qd, pmap)
        keys = list(out)
        return dict(zip(keys, self._substitute([out[k] for k in keys], p, signals)))

    def _substitute(self, exprs, p, signals):
        """Parameter placeholders -> entries of p; signal placeholders -> expressions."""
        if not exprs:
            return []
        old = [self.params[k] for k in self.param_names] + [self.params[s] for s in SIGNALS]
        new = [p[i] for i in range(len(self.param_names))] + \
              [ca.densify(ca.SX(signals.get(s, 0.0))) for s in SIGNALS]
        return ca.substitute(list(exprs), old, new)

    def generalized_forces(self, q, qd, p, signals) -> ca.SX:
        """Σ of the ``force`` terms (right-hand-side sign, N) at q, qd, p and ``signals``."""
        if not self.forces:
            return ca.SX.zeros(self.n, 1)
        pmap = dict(self.params)
        total = sum((term.force(self.coords, q, qd, pmap) for term in self.forces),
                    ca.SX.zeros(self.n, 1))
        return self._substitute([total], p, signals)[0]

    def lagrangian(self, q, qd, p, signals) -> ca.SX:
        e = self.energies(q, qd, p, signals)
        return sum((r.sign * v for r, v in e.items()), ca.SX(0))


def build_model(basis, terms, param_names, defaults, name="model", aux=None, coords=(),
                max_degree=8, memory_limit=None) -> Model:
    """Integrate ``terms`` over ``basis`` once (exact) into a :class:`Model`.

    Before integrating, the build's memory is estimated from the basis and the terms and the
    build is refused (:class:`~casfsi.model.resources.ResourceLimitError`) above
    ``memory_limit`` (bytes or "32G"; default ``CASFSI_MEMORY_LIMIT`` or the available
    memory), see :mod:`casfsi.model.resources`.
    """
    t0 = time.perf_counter()
    clash = sorted(set(param_names) & set(SIGNALS))
    if clash:
        raise ValueError(f"parameter names {clash} collide with the signal names {SIGNALS}")
    params = {nm: ca.SX.sym(nm) for nm in param_names}
    for s in SIGNALS:
        params[s] = ca.SX.sym(f"signal_{s}")
    from .resources import check_build
    check_build(basis, [t for t in terms if not _is_direct(t)], params, memory_limit,
                what=f"model {name!r}", max_degree=max_degree)
    polys, direct, forces = {}, [], []
    for term in terms:
        if getattr(term, "domain", "surface") == "force":
            forces.append(term)
            continue
        role = term_role(term)
        if getattr(term, "domain", "surface") == "modal" and hasattr(term, "modal_expr"):
            direct.append((role, term))
            continue
        poly = _integrate_term(term, basis, params, max_degree)
        polys.setdefault(role, Polynomial()).add(poly)
    return Model(name, basis, tuple(param_names), np.asarray(defaults, float), params, polys,
                 direct, aux, tuple(coords), time.perf_counter() - t0, forces=forces)


def _is_direct(term) -> bool:
    """Force terms and modal expression terms: not integrated (see :func:`build_model`)."""
    dom = getattr(term, "domain", "surface")
    return dom == "force" or (dom == "modal" and hasattr(term, "modal_expr"))


def term_basis(term, basis):
    """The basis a term is integrated over (a ψ-weighted fluid term adds its field "psi")."""
    if hasattr(term, "weights") and hasattr(term, "expr"):
        return basis.with_weighted_field("psi", "w", term.weights(_coord_objects(basis)))
    return basis


def _integrate_term(term, basis, params, max_degree):
    from .energy import integrate_density
    dom = getattr(term, "domain", "surface")
    basis = term_basis(term, basis)
    if dom == "end":
        return integrate_density(term.expr, basis, params, max_degree, type(term).__name__,
                                 x_end=float(term.x_end))
    if dom not in ("surface", "modal"):
        raise ValueError(f"{type(term).__name__}: unknown domain {dom!r}")
    return integrate(term, basis, params, max_degree)


def _coord_objects(basis):
    from types import SimpleNamespace
    return [SimpleNamespace(field=f, m=m, n=n, family=fam) for f, m, n, fam in basis.waves]


# ------------------------------------------------------------------ equations of motion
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
    direct_mx = backend == "mx" and bool(model.direct or model.forces)
    if direct_mx and condense is not None:
        raise NotImplementedError("expression or force terms with inplane='quasi-static'")
    if condense is None:       # MX backend: the expression terms are differentiated in MX below
        e = model.energies(q, qd, p, sig, roles=(Role.KINETIC, Role.GYROSCOPIC),
                           direct=not direct_mx)
    else:       # T without u̇, v̇; T and E_G do not involve y (checked by inplane_condensation)
        e = model.energies(condense.embed(q), condense.embed(qd), p, sig,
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
    if model.forces and not direct_mx:
        if condense is not None:
            raise NotImplementedError("generalized-force terms with inplane='quasi-static'")
        F_small = F_small + model.generalized_forces(q, qd, p, sig)
    dF_small = (ca.jacobian(F_small, q), ca.jacobian(F_small, qd))
    if backend == "mx":
        small = ca.Function("small", [q, qd, t, p], [F_small, *dF_small])
        xs, t = ca.MX.sym("x", 2 * N), ca.MX.sym("t")       # MX inputs must be one symbol
        q, qd = xs[:N], xs[N:]
        p = ca.MX.sym("p", len(model.param_names))
        P = {nm: p[i] for i, nm in enumerate(model.param_names)}
        F_small, dFq, dFqd = small(q, qd, t, p)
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
            K0 = _rest_stiffness_mx(model, signals_fn)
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


def direct_terms_mx(model: Model, x, t, p, signals):
    """(F, ∂F/∂q, ∂F/∂q̇) in MX of the expression terms (``modal_expr``, any role) and the
    force terms, at the state symbol x = (q, q̇), time t and parameters p (MX).

    Terms with ``mx_parts(coords, P)`` give their Lagrangian as time-dependent matrices and
    loads, assembled here explicitly (their tables stay DM × MX products: C loops over data,
    and df/dp is a product again instead of a replicated graph):
    ``("B", rows, cols, b)``: E_G = Σ b_r q̇_rows q_cols; ``("K", rows, cols, k)``:
    V = ½ Σ k_r q_rows q_cols; ``("Q", rows, Q)``: W = Σ Q_r y_rows, y = (q, a(q)) with the
    auxiliary amplitudes a(q). Then, with Ḃ = ∂B/∂t,
    F = −(B − Bᵀ) q̇ − Ḃ q − K q + Q_q + J_aᵀ Q_a,
    ∂F/∂q = −Ḃ − K + Σ_k Q_a,k ∇²a_k,  ∂F/∂q̇ = −(B − Bᵀ).
    Other expression terms and the force terms go through MX AD of the same Lagrange
    expression as :func:`equations`.
    """
    N, K = model.n, len(model.basis.aux)
    q, qd = x[:N], x[N:]
    P = {nm: p[i] for i, nm in enumerate(model.param_names)}
    P.update({s: _as_type(ca.MX, signals.get(s, 0.0)) for s in SIGNALS})
    B, Bd, Km = ca.MX(N, N), ca.MX(N, N), ca.MX(N, N)
    Qy = ca.MX.zeros(N + K)
    Ld = ca.MX(0)
    for role, term in model.direct:
        if not hasattr(term, "mx_parts"):
            Ld = Ld + role.sign * term.modal_expr(model.coords, q, qd, P)
            continue
        for part in term.mx_parts(model.coords, P):
            if part[0] == "Q":
                _, rows, vals = part
                Qy = Qy + _sparse_mx(N + K, 1, rows, [0] * len(rows), vals)
                continue
            kind, rows, cols, vals = part
            if kind == "B":
                B = B + _sparse_mx(N, N, rows, cols, vals)
                Bd = Bd + _sparse_mx(N, N, rows, cols, ca.jacobian(vals, t))
            else:
                Km = Km + _sparse_mx(N, N, rows, cols, vals)
    F = -ca.mtimes(B - B.T, qd) - ca.mtimes(Bd + Km, q) + Qy[:N]
    Jq, Jqd = -(Bd + Km), -(B - B.T)
    if K:
        qs = ca.SX.sym("q", N)
        a_sx = model.aux(qs)
        Ja = ca.Function("Ja", [qs], [ca.jacobian(a_sx, qs)])(q)
        F = F + ca.mtimes(Ja.T, Qy[N:])
        for k in range(K):
            Hk = ca.sparsify(ca.DM(ca.evalf(ca.hessian(a_sx[k], qs)[0])))
            if Hk.nnz():
                Jq = Jq + Qy[N + k] * Hk
    if ca.depends_on(Ld, x) or model.forces:
        dL = ca.jacobian(Ld, x).T
        g = dL[N:]
        Fa = dL[:N] - ca.mtimes(ca.jacobian(g, x)[:, :N], qd) - ca.jacobian(g, t)
        for term in model.forces:
            Fa = Fa + term.force(model.coords, q, qd, P)
        J = ca.jacobian(Fa, x)
        F, Jq, Jqd = F + Fa, Jq + J[:, :N], Jqd + J[:, N:]
    return F, Jq, Jqd


def _sparse_mx(nrow, ncol, rows, cols, vals):
    """MX matrix with entries vals[r] at (rows[r], cols[r]) (distinct positions; the values
    are reordered into the column-major nonzero order of the sparsity)."""
    order = sorted(range(len(rows)), key=lambda r: (cols[r], rows[r]))
    sp = ca.Sparsity.triplet(nrow, ncol, [rows[r] for r in order], [cols[r] for r in order])
    return ca.MX(sp, vals[order])


def potential_derivatives_mx(model: Model, q, p, signals, roles=(Role.POTENTIAL, Role.WORK),
                             x=None):
    """MX version of :func:`potential_derivatives` for large models (same formulas).

    Each group's table of degree d is an index array I (n_d × d) and coefficients c:
    Π = Σ c ∘ Π_t z[I_t]; ∇Π = Σ_r S_r (c ∘ Π_{t≠r} z[I_t]); ∇²Π = Σ_{r<s} S_rs (c ∘
    Π_{t∉{r,s}} z[I_t]) with S_r, S_rs constant sparse scatter matrices (their C is a loop over
    stored indices, not unrolled code). Group coefficients (SX in the placeholders) are
    evaluated through a small SX Function called on the MX parameters and signals.
    ``x``: the MX symbol q is a slice of (needed for J_a = ∂a/∂q; default q itself).
    """
    N, K = model.n, len(model.basis.aux)
    aq = model.aux(q) if K else ca.MX.zeros(0, 1)
    y = ca.vertcat(q, aq)
    ny = N + K
    groups = [(r, g) for r in roles if r in model.polys for g in model.polys[r].groups]
    ph = [model.params[k] for k in model.param_names] + [model.params[s] for s in SIGNALS]
    coef_fun = ca.Function("coefs", [ca.vertcat(*ph)],
                           [ca.vertcat(*[ca.densify(ca.SX(g.coef)) for _, g in groups])])
    vals = [p[i] for i in range(len(model.param_names))] + \
        [_as_type(ca.MX, signals.get(s, 0.0)) for s in SIGNALS]
    coefs = coef_fun(ca.vertcat(*vals))
    tables = []
    for k, (r, g) in enumerate(groups):
        by_deg: dict = {}
        for mono, v in g.table.items():
            if v == 0.0:
                continue
            if any(N <= i < 2 * N for i in mono):
                raise ValueError("potential/work terms must not depend on velocities")
            by_deg.setdefault(len(mono), []).append(([i if i < N else i - N for i in mono],
                                                     -r.sign * v))
        tables.append((coefs[k], by_deg))
    if max((d for _, bd in tables for d in bd), default=0) <= 4:
        Pi, grad, Hy = _pair_form(tables, y, ny)
    else:
        Pi, grad, Hy = _gather_form(tables, y, ny)
    if K == 0:
        return Pi, grad, Hy
    Ja = ca.jacobian(aq, q) if x is None else ca.jacobian(aq, x)[:, :N]
    gq, ga = grad[:N], grad[N:]
    Hqq, Hqa, Haa = Hy[:N, :N], Hy[:N, N:], Hy[N:, N:]
    hess = Hqq + ca.mtimes(Hqa, Ja) + ca.mtimes(Hqa, Ja).T + ca.mtimes([Ja.T, Haa, Ja])
    qs = ca.SX.sym("q", N)
    a_sx = model.aux(qs)
    for k in range(K):
        Hk = ca.sparsify(ca.DM(ca.evalf(ca.hessian(a_sx[k], qs)[0])))
        hess = hess + ga[k] * Hk
    return Pi, gq + ca.mtimes(Ja.T, ga), hess


def _pair_form(tables, y, ny):
    """Π, ∇Π, ∇²Π of polynomials of degree ≤ 4 in y through pair products w_p = y_i y_j:
    Π = c0 + lᵀy + bᵀw + wᵀCy + ½wᵀQ̃w (Q̃ symmetric), so ∂Π/∂w = b + Cy + Q̃w =: g_w,
    ∇Π = l + Cᵀw + J_wᵀ g_w and ∇²Π = J_wᵀQ̃J_w + J_wᵀC + CᵀJ_w + Σ_p g_w,p ∇²w_p, with
    J_w = ∂w/∂y (two entries per row). Costs ~ the number of polynomial terms."""
    pair_id: dict = {}

    def pid(i, j):
        key = (i, j) if i <= j else (j, i)
        if key not in pair_id:
            pair_id[key] = len(pair_id)
        return pair_id[key]

    data = []
    for cg, by_deg in tables:
        c0, lin, bw, C, Q = 0.0, {}, {}, {}, {}
        for d, items in by_deg.items():
            for idx, v in items:
                if d == 0:
                    c0 += v
                elif d == 1:
                    lin[idx[0]] = lin.get(idx[0], 0.0) + v
                elif d == 2:
                    k = pid(idx[0], idx[1])
                    bw[k] = bw.get(k, 0.0) + v
                elif d == 3:
                    k = (pid(idx[0], idx[1]), idx[2])
                    C[k] = C.get(k, 0.0) + v
                else:
                    k = (pid(idx[0], idx[1]), pid(idx[2], idx[3]))
                    Q[k] = Q.get(k, 0.0) + v
        data.append((cg, c0, lin, bw, C, Q))
    npair = len(pair_id)
    pairs = sorted(pair_id, key=pair_id.get)
    if npair:
        w = y[[i for i, _ in pairs]] * y[[j for _, j in pairs]]
        ent = []                       # (row p, col, source index, factor) of J_w
        for p_, (i, j) in enumerate(pairs):
            ent += [(p_, i, i, 2.0)] if i == j else [(p_, i, j, 1.0), (p_, j, i, 1.0)]
        ent.sort(key=lambda e: (e[1], e[0]))                 # column-major nonzero order
        spJ = ca.Sparsity.triplet(npair, ny, [e[0] for e in ent], [e[1] for e in ent])
        Jw = ca.MX(spJ, y[[e[2] for e in ent]] * ca.DM([e[3] for e in ent]))
        eE = {}                        # Σ_p g_w,p ∇²w_p as a scatter of g_w
        for p_, (i, j) in enumerate(pairs):
            if i == j:
                eE[((i, i), p_)] = 2.0          # ∂²(y_i²)/∂y_i² = 2
            else:
                eE[((i, j), p_)] = eE[((j, i), p_)] = 1.0
        hE_keys = sorted({rc for rc, _ in eE}, key=lambda rc: (rc[1], rc[0]))
        spE = ca.Sparsity.triplet(ny, ny, [r for r, _ in hE_keys], [c for _, c in hE_keys])
        posE = {rc: k for k, rc in enumerate(hE_keys)}
        SE = _summed(len(hE_keys), npair, [posE[rc] for rc, _ in eE], [p_ for _, p_ in eE],
                     list(eE.values()))
    Pi, grad, H = ca.MX(0), ca.MX.zeros(ny), ca.MX(ny, ny)
    for cg, c0, lin, bw, C, Q in data:
        gPi = ca.MX(c0)
        gy = ca.MX.zeros(ny)
        if lin:
            lv = _summed(ny, 1, list(lin), [0] * len(lin), list(lin.values()))
            gPi += ca.dot(lv, y)
            gy += lv
        gH = ca.MX(ny, ny)
        if npair and (bw or C or Q):
            gw = ca.MX.zeros(npair)
            if bw:
                bv = _summed(npair, 1, list(bw), [0] * len(bw), list(bw.values()))
                gPi += ca.dot(bv, w)
                gw += bv
            if C:
                Cm = _summed(npair, ny, [k[0] for k in C], [k[1] for k in C], list(C.values()))
                Cy = ca.mtimes(Cm, y)
                gPi += ca.dot(w, Cy)
                gw += Cy
                gy += ca.mtimes(Cm.T, w)
                CJ = ca.mtimes(Cm.T, Jw)
                gH += CJ + CJ.T
            if Q:
                keys = list(Q)
                Qt = _summed(npair, npair, [k[0] for k in keys] + [k[1] for k in keys],
                             [k[1] for k in keys] + [k[0] for k in keys],
                             list(Q.values()) * 2)
                Qw = ca.mtimes(Qt, w)
                gPi += 0.5 * ca.dot(w, Qw)
                gw += Qw
                gH += ca.mtimes([Jw.T, Qt, Jw])
            gy += ca.mtimes(Jw.T, gw)
            gH += ca.MX(spE, ca.mtimes(SE, gw))
        Pi, grad, H = Pi + cg * gPi, grad + cg * gy, H + cg * gH
    return Pi, grad, H


def _gather_form(tables, y, ny):
    """Π, ∇Π, ∇²Π by gathers and scatters per monomial position (any degree)."""
    pairs = {}
    for _, by_deg in tables:
        for d, items in by_deg.items():
            for idx, _ in items:
                for a_ in range(d):
                    for b_ in range(a_ + 1, d):
                        i, j = idx[a_], idx[b_]
                        pairs[(i, j)] = pairs[(j, i)] = None
    keys = sorted(pairs, key=lambda ij: (ij[1], ij[0]))          # column-major
    hsp = ca.Sparsity.triplet(ny, ny, [i for i, _ in keys], [j for _, j in keys])
    pos = {}
    rows_, cols_ = hsp.get_triplet()
    for kk, (i, j) in enumerate(zip(rows_, cols_)):
        pos[(i, j)] = kk
    Pi, grad, hnz = ca.MX(0), ca.MX.zeros(ny), ca.MX.zeros(hsp.nnz())
    for cg, by_deg in tables:
        gpi, ggr, ghz = ca.MX(0), ca.MX.zeros(ny), ca.MX.zeros(hsp.nnz())
        for d, items in sorted(by_deg.items()):
            I = np.array([idx for idx, _ in items], dtype=np.int64).reshape(-1, d)
            c = ca.DM(np.array([v for _, v in items]))
            n_d = I.shape[0]
            if d == 0:
                gpi += ca.sum1(c)
                continue
            cv = np.array([v for _, v in items])
            zI = [y[I[:, t].tolist()] for t in range(d)]
            pre = [None] * (d + 1)           # pre[t] = z_I0 ... z_I(t-1), suf[t] = z_It ... z_I(d-1)
            suf = [None] * (d + 1)
            for t in range(d):
                pre[t + 1] = zI[t] if pre[t] is None else pre[t] * zI[t]
            for t in range(d - 1, -1, -1):
                suf[t] = zI[t] if suf[t + 1] is None else zI[t] * suf[t + 1]
            gpi += ca.dot(c, pre[d])
            # gradient: the coefficients sit in the scatter matrices (one pass less)
            cols = list(range(n_d))
            for r_ in range(d):
                parts = [v for v in (pre[r_], suf[r_ + 1]) if v is not None]
                ex = _prod(parts) if parts else ca.MX.ones(n_d)
                S = ca.DM(ca.Sparsity.triplet(ny, n_d, I[:, r_].tolist(), cols), cv)
                ggr += ca.mtimes(S, ex)
            for r_ in range(d):
                for s_ in range(r_ + 1, d):
                    rr = np.empty(2 * n_d, dtype=np.int64)
                    rr[0::2] = [pos[(int(a_), int(b_))] for a_, b_ in zip(I[:, r_], I[:, s_])]
                    rr[1::2] = [pos[(int(b_), int(a_))] for a_, b_ in zip(I[:, r_], I[:, s_])]
                    cc = np.repeat(np.arange(n_d), 2)
                    S = _summed(hsp.nnz(), n_d, rr.tolist(), cc.tolist(), np.repeat(cv, 2).tolist())
                    others = [zI[t] for t in range(d) if t not in (r_, s_)]
                    ghz += ca.mtimes(S, _prod(others) if others else ca.MX.ones(n_d))
        Pi, grad, hnz = Pi + cg * gpi, grad + cg * ggr, hnz + cg * ghz
    return Pi, grad, ca.MX(hsp, hnz)


def _prod(vs):
    out = vs[0] if vs else ca.MX(1)
    for v in vs[1:]:
        out = out * v
    return out


def _summed(nrow, ncol, rows, cols, vals) -> ca.DM:
    """Sparse DM with duplicate (row, col) entries summed."""
    acc: dict = {}
    for r, c, v in zip(rows, cols, vals):
        acc[(r, c)] = acc.get((r, c), 0.0) + v
    keys = sorted(acc, key=lambda rc: (rc[1], rc[0]))
    return ca.DM(ca.Sparsity.triplet(nrow, ncol, [r for r, _ in keys], [c for _, c in keys]),
                 [acc[k] for k in keys])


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
    out = model._substitute([ca.substitute(e, qs, q) for e in exprs], p, signals)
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


# ------------------------------------------------------------------ quasi-static in-plane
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
        poly = _integrate_term(term, model.basis, model.params, 8)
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


def full_mass_matrix(model: Model) -> np.ndarray:
    """M = ∂²T/∂q̇² of the full model (all coordinates), numeric."""
    N = model.n
    q, qd = ca.SX.sym("q", N), ca.SX.sym("qd", N)
    p = ca.SX.zeros(len(model.param_names))
    T = model.energies(q, qd, p, {}, roles=(Role.KINETIC,)).get(Role.KINETIC, ca.SX(0))
    H = ca.hessian(T, qd)[0]
    return np.array(ca.evalf(ca.substitute(H, ca.vertcat(q, qd), ca.DM.zeros(2 * N))).full())


def _rest_stiffness_mx(model: Model, signals_fn) -> np.ndarray:
    """:func:`rest_stiffness` through the MX backend (all parameters and t 0)."""
    N = model.n
    xz, pz, tz = ca.MX.sym("x", N), ca.MX.sym("p", len(model.param_names)), ca.MX.sym("t")
    P = {nm: pz[i] for i, nm in enumerate(model.param_names)}
    _, _, H = potential_derivatives_mx(model, xz, pz, signals_fn(tz, P), x=xz)
    return np.array(ca.Function("K0", [xz, pz, tz], [H])(
        np.zeros(N), model.rest_parameters(), 0.0).full())


# ------------------------------------------------------------------ the System of a case
#: above this many potential terms, ``backend="auto"`` chooses the MX tensor backend
MX_ABOVE_TERMS = 20000


def system_from_case(case, *, compile: bool = True, observables=None, name=None,
                     backend: str = "auto", inplane: str = "dynamic", design=None,
                     memory_limit=None, **kw):
    """The :class:`~casfsi.System` of a plate or shell case (path, name or Case).

    Parameters
    ----------
    case : Case, case name or path (``casfsi.case.load_case``)
    compile : False keeps CasADi's in-memory evaluation
    observables : list of (x, y) points for ``w/h`` observables (default: the bay or span
        centre, and x = a/4 or L/4); see :func:`w_observables`
    name : system name (default: the case name)
    backend : "sx", "mx" or "auto" (MX above :data:`MX_ABOVE_TERMS` potential terms or with
        expression/force terms, e.g. the pulse-wave terms), see
        :func:`equations`; both give the same numbers
    inplane : "dynamic" (default: u, v with their inertia) or "quasi-static" (plates only:
        the in-plane inertia neglected, u, v condensed exactly to y*(w, t), see
        :class:`Condensation`; the System is on (w, ẇ), its labels those of w, and
        ``system.inplane`` is the :class:`Condensation` with ``lift(t, x, p)`` back to the full
        state; ``meta["inplane"]``, ``meta["condensed"]`` record the choice)
    overrides : dict of case overrides (``load_case(case, overrides)``)
    design : design variables kept symbolic (appended to the parameters, defaults the case
        values): None for the case's ``[design]`` table, or names / a mapping name -> bounds
        (:func:`casfsi.optimize.variables.design_variables`; ``system.design`` lists them).
        Modal damping keeps the reference ω_j of the nominal design (docs/physics.md §9): a design
        change moves the stiffness, not the damping coefficients.
    memory_limit : bytes (or a size string, "32G") the model build may take; default the
        environment variable ``CASFSI_MEMORY_LIMIT``, else the available memory. A build
        whose estimate exceeds it is refused before it starts
        (:class:`~casfsi.model.resources.ResourceLimitError`, see :mod:`casfsi.model.resources`).

    The model (:class:`Model`), the equations (:class:`Equations`) and the basis are attached
    as ``system.model``, ``system.equations``, ``system.basis`` (model and basis are the full
    case's also when condensed).

    **Why quasi-static.** The plate's u, v modes have ω ≈ 3e4–4e5 rad/s against ω₁ ≈ 10 rad/s
    for w: they make the equations stiff, and collocation cannot resolve them (Gauss
    collocation is not L-stable: their Floquet multipliers come out near the unit circle
    instead of ≈ 0). Shells are refused: in Novozhilov's strains (docs/physics.md §1.1) u, v enter
    nonlinearly (v², v w,θ, u,x², ...), so the potential is not quadratic in (u, v) and has
    no closed-form minimiser.
    """
    from ..system import System
    t0 = time.perf_counter()
    case = _load(case, kw.pop("overrides", None))
    if kw:
        raise TypeError(f"system_from_case: unknown arguments {sorted(kw)}")
    if inplane not in INPLANE_OPTIONS:
        raise ValueError(f"inplane: must be one of {list(INPLANE_OPTIONS)}, got {inplane!r}")
    if inplane == "quasi-static" and case.structure.kind != "plate":
        raise NotImplementedError(
            f"inplane='quasi-static' is implemented for plates only, not for "
            f"structure.kind = {case.structure.kind!r}: in the Novozhilov shell strains (physics "
            f"§1.1) u, v enter nonlinearly (v², v w,θ, u,x², and the û correction), so the "
            f"potential is not quadratic in (u, v) and y*(w) has no closed form")
    notes = unimplemented_physics(case)
    for note in notes:
        warnings.warn(note, UserWarning, stacklevel=2)
    from ..optimize.variables import design_variables
    dvars = design_variables(case, design)
    model = model_from_case(case, dvars, memory_limit=memory_limit)
    cond = None
    if inplane == "quasi-static":
        from ..physics.plate import plate_terms
        cond = inplane_condensation(model, terms=plate_terms(case))
    t1 = time.perf_counter()
    if backend == "auto":
        nt = sum(p.n_terms for r, p in model.polys.items() if r in (Role.POTENTIAL, Role.WORK))
        # expression/force terms (pulse waves, docs/physics.md §7): their node tables unroll in SX
        # (11-dof graft: 7 MB of C); MX keeps them as matrix products
        backend = "mx" if nt > MX_ABOVE_TERMS or model.direct or model.forces else "sx"
    eqs = equations(model, lambda t, P: case_signals(case, t, P), _case_damping(case, model),
                    backend=backend, condense=cond)
    t2 = time.perf_counter()
    x = eqs.x
    f = ca.vertcat(eqs.qd, eqs.qdd)
    qlabels = list(model.basis.labels) if cond is None else list(cond.labels_w)
    labels = qlabels + [f"{lab}_dot" for lab in qlabels]
    h = case.structure.h
    obs = w_observables(model.basis, h, x, _default_points(case) if observables is None
                        else observables, coords=None if cond is None else cond.W)
    forced = case.flow.pulsates or bool(case.pressure.a_p)
    meta = {"case": case.name, "kind": case.structure.kind, "basis": qlabels,
            "n_coordinates": len(qlabels), "polynomial_terms": model.n_terms(),
            "integration_s": round(model.build_s, 3), "equations_s": round(t2 - t1, 3),
            "backend": backend, "inplane": inplane, "warnings": notes}
    if case.damping.qlv:        # ζ_j = ½ tan δ(ω_j), constants of the System (docs/physics.md §9)
        zeta = _case_damping(case, model)[1]
        keep = range(model.n) if cond is None else cond.W
        meta["qlv_zeta"] = {model.basis.labels[k]: float(zeta(k, None, eqs.omegas[i]))
                            for i, k in enumerate(keep)}
    if getattr(model, "pulse_wave", None):
        meta["pulse_wave"] = model.pulse_wave
    if cond is not None:
        meta["condensed"] = list(cond.labels_y)
        cond.y_fun = ca.Function("inplane", [eqs.t, x, eqs.p],
                                 [eqs.ystar, eqs.ystar_dot, eqs.Pi_red],
                                 ["t", "x", "p"], ["y", "y_dot", "Pi"])
    sys_ = System.from_expr(f, x, eqs.p, eqs.t, param_names=model.param_names,
                            defaults=model.defaults, labels=labels,
                            forcing_parameter="flow.Omega" if forced else None,
                            name=name or (case.name if cond is None else f"{case.name}_quasistatic"),
                            observables=obs, compile=compile,
                            meta=meta, jac_x=eqs.J)
    sys_.meta["build_s"] = round(time.perf_counter() - t0, 3)
    sys_.model, sys_.equations, sys_.basis, sys_.case = model, eqs, model.basis, case
    sys_.inplane = cond
    sys_.design = dvars
    if dvars:
        sys_.meta["design"] = [dv.name for dv in dvars]
    return sys_


def unimplemented_physics(case) -> list[str]:
    """Messages for case inputs the model builder does not represent (no silent omission).

    Empty for every input the schema accepts today: a finite ``flow.wave_speed`` is modelled
    by :mod:`casfsi.physics.pulse_wave` (docs/physics.md §7; its unsupported combinations raise
    NotImplementedError there). Kept as the one place such notes are collected; they are
    warned about and recorded in ``system.meta["warnings"]``.
    """
    return []


def _load(case, overrides=None):
    if isinstance(case, str) or hasattr(case, "__fspath__"):
        from ..case import load_case
        return load_case(str(case), overrides)
    return case.with_overrides(overrides) if overrides else case


def model_from_case(case, design=(), memory_limit=None) -> Model:
    """Integrate the energies of a plate or shell case into a :class:`Model`.

    ``design``: :class:`~casfsi.optimize.variables.DesignVariable` s; those that are not
    runtime parameters are appended to the parameters (the physics reads them from ``p``).
    ``memory_limit``: see :func:`build_model`.
    """
    params = case.runtime_parameters()
    runtime = set(params)
    for dv in design:
        params.setdefault(dv.name, dv.value)
    names, defaults = tuple(params), [params[k] for k in params]
    kind = case.structure.kind
    if kind == "plate":
        from ..physics.plate import plate_basis_of_case, plate_terms
        model = build_model(plate_basis_of_case(case), plate_terms(case), names, defaults,
                            name=case.name, coords=case.basis.coordinates,
                            memory_limit=memory_limit)
    elif kind == "shell":
        from ..physics import shell_model  # noqa: F401  (provided by the shell physics)
        from ..physics import pulse_wave
        basis, terms, aux = shell_model.shell_model_parts(case)
        model = build_model(basis, terms, names, defaults, name=case.name, aux=aux,
                            coords=case.basis.coordinates, memory_limit=memory_limit)
        model.pulse_wave = pulse_wave.describe(case)
    else:
        raise ValueError(f"structure.kind: must be 'plate' or 'shell', got {kind!r}")
    model.design = tuple(dv.name for dv in design if dv.name not in runtime)
    return model


def case_signals(case, t, P, mean: bool = False) -> dict:
    """Signals U(t), U̇(t), p_s(t) / p_m(t) of a case as expressions of t and parameters P.

    ``mean=True`` gives the mean loads (U = Ū, U̇ = 0, p = p̄; docs/physics.md §8.1).
    Harmonic flow: U = Ū (1 + χ sin Ωt); Fourier: U = Ū + Σ a_k cos kΩt + b_k sin kΩt (§10).
    With a finite wave speed these are the inlet values U(0, t), p_m(0, t) (physics.md §7.1); the
    signal ``"t"`` (0 for the mean loads) lets the pulse-wave terms build U(x, t).
    """
    fl, pr = case.flow, case.pressure
    U_bar, Om = P["flow.U"], P["flow.Omega"]
    if mean or fl.waveform == "steady":
        U = U_bar
    elif fl.waveform == "harmonic":
        U = U_bar * (1.0 + P["flow.ratio"] * ca.sin(Om * t))
    else:
        U = U_bar
        for k in range(1, len(fl.a_v) + 1):
            U = U + P[f"flow.a_v[{k}]"] * ca.cos(k * Om * t) + \
                P[f"flow.b_v[{k}]"] * ca.sin(k * Om * t)
    pm = P["pressure.p_mean"]
    if not mean:
        for k in range(1, len(pr.a_p) + 1):
            pm = pm + P[f"pressure.a_p[{k}]"] * ca.cos(k * Om * t) + \
                P[f"pressure.b_p[{k}]"] * ca.sin(k * Om * t)
    if "flow.velocity_scale" in P:          # runtime factor on the whole U (case.Flow)
        U = P["flow.velocity_scale"] * U
    X = ca.MX if isinstance(t, ca.MX) or isinstance(U_bar, ca.MX) else ca.SX
    U = _as_type(X, U)
    U_dot = ca.jacobian(U, t) if not mean and X is type(t) else X(0)
    return {"U": U, "U_dot": U_dot, "p_s": _as_type(X, pm), "p_m": _as_type(X, pm),
            "t": _as_type(X, 0.0 if mean else t)}


def _as_type(X, v):
    """v as an SX or MX expression (numbers and constant expressions converted)."""
    if isinstance(v, X):
        return v
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return X(float(ca.evalf(v)))
    return X(float(v))


def _case_damping(case, model):
    """(omega_ref, zeta(j, P, ω_j)) of the case; "qlv": ζ_j = ½ tan δ(ω_j) (physics §9, §11.5)."""
    d = case.damping
    labels = model.basis.labels
    if d.qlv:
        from ..case import parse_label
        from ..viscoelastic.parameters import QLVParameters
        qlv = QLVParameters.from_section(case.qlv, need_directions=True)
        fields = [parse_label(lab).field for lab in labels]
        return d.omega_ref, (lambda j, P, omega: qlv.modal_zeta(fields[j], omega))
    names = [d.parameter_name(lab) for lab in labels]
    return d.omega_ref, (lambda j, P, omega: P[names[j]])


def _default_points(case):
    s = case.structure
    if s.kind == "plate":
        return [(0.5 * s.a, 0.5 * s.b), (0.25 * s.a, 0.5 * s.b)]
    return [(0.5 * s.L, 0.0), (0.25 * s.L, 0.0)]


def w_observables(basis, h, x, points, coords=None) -> dict:
    """Observables w/h at points, linear in q: {"w/h@x=0.5,y=0.5": SX}.

    Parameters
    ----------
    basis : ModalBasis;  h : thickness, m;  x : state SX (q first)
    points : iterable of (x, y) (plates, m) or (x, θ) (shells, m and rad)
    coords : positions in the basis of the coordinates q of x (default all)
    """
    out = {}
    ax = basis.axis2
    idx = list(range(basis.n)) if coords is None else list(coords)
    for px, py in points:
        row = basis.shape_matrix("w", px, py)[0][idx] / h
        out[f"w/h@x={px:g},{ax}={py:g}"] = ca.mtimes(ca.DM(row).T, x[:len(idx)])
    return out
