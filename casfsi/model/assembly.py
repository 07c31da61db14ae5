"""Model assembly: a basis and its energy terms integrated once into a :class:`Model`.

The terms (protocol in :mod:`casfsi.model.terms`) are integrated exactly by
:mod:`casfsi.model.energy` into polynomials in z = (q, q̇[, a(q)]) per role; expression terms
(``modal_expr``) and force terms are kept as they are. The equations of motion are built from
a Model by :mod:`casfsi.model.equations`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .energy import MonomialCache, Polynomial
from .resources import check_build
from .terms import SIGNALS, integrate_term, is_direct, term_role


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
        (:mod:`casfsi.model.variables`): the rest stiffness of modal damping takes them at
        their defaults, every other parameter (loads, pre-load) at 0
    forces : list of terms with ``force(coords, q, qd, P)`` (generalized forces, N)
    pulse_wave : dict describing the pulse-wave terms of a shell case
        (:func:`casfsi.physics.pulse_wave.describe`), or None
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
    forces: list = field(default_factory=list)
    pulse_wave: dict = None

    def rest_parameters(self) -> np.ndarray:
        """Parameter vector of the rest state (physics §9): 0, design variables at defaults."""
        return np.array([v if nm in self.design else 0.0
                         for nm, v in zip(self.param_names, self.defaults)], float)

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
        return dict(zip(keys, self.substitute([out[k] for k in keys], p, signals)))

    def substitute(self, exprs, p, signals):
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
        return self.substitute([total], p, signals)[0]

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
    check_build(basis, [t for t in terms if not is_direct(t)], params, memory_limit,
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
        poly = integrate_term(term, basis, params, max_degree)
        polys.setdefault(role, Polynomial()).add(poly)
    return Model(name, basis, tuple(param_names), np.asarray(defaults, float), params, polys,
                 direct, aux, tuple(coords), time.perf_counter() - t0, forces=forces)


def as_type(X, v):
    """v as an SX or MX expression (numbers and constant expressions converted)."""
    if isinstance(v, X):
        return v
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return X(float(ca.evalf(v)))
    return X(float(v))
