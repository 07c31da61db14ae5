"""The term protocol of the model builder: what an energy term declares and how one is integrated.

An energy term is an object with a ``role`` (a :class:`~casfsi.model.energy.Role` or the codes
"T", "V", "W", "E"), a ``domain`` ("surface" default, "end", "modal", "force") and, by domain,
``expr(fields, P)`` (a density), ``modal_expr(coords, q, qd, P)`` (a Lagrangian expression in
the coordinates) or ``force(coords, q, qd, P)`` (generalized forces, N). ``P`` maps the
parameter names (dotted case keys) and the signals :data:`SIGNALS` to symbols.

Parameters a term reads are those the physics declares for the case
(:func:`casfsi.physics.parameters.case_parameters`): in a case's System ``P`` holds every
declared runtime parameter and every design variable, so a term reads a runtime parameter
as ``P[name]`` and a designable one as ``P.get(name, value)``, ``value`` the declared one
(the case's number: the parameter stays numeric unless it is a design variable). A fallback
for any other name would hide an undeclared (or misspelt) parameter, frozen at the term's
number; ``tests/test_term_parameters.py`` checks the packaged cases: every name asked is
declared, every fallback is the declared value, every designable parameter reaches the terms.

This module sits below :mod:`casfsi.model.assembly` and :mod:`casfsi.model.resources`, which
both read these declarations.
"""
from __future__ import annotations

from types import SimpleNamespace

from .energy import Role, integrate, integrate_density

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


def is_direct(term) -> bool:
    """Force terms and modal expression terms: not integrated (see :func:`build_model`)."""
    dom = getattr(term, "domain", "surface")
    return dom == "force" or (dom == "modal" and hasattr(term, "modal_expr"))


def term_basis(term, basis):
    """The basis a term is integrated over (a ψ-weighted fluid term adds its field "psi")."""
    if hasattr(term, "weights") and hasattr(term, "expr"):
        return basis.with_weighted_field("psi", "w", term.weights(coord_objects(basis)))
    return basis


def integrate_term(term, basis, params, max_degree):
    dom = getattr(term, "domain", "surface")
    basis = term_basis(term, basis)
    if dom == "end":
        return integrate_density(term.expr, basis, params, max_degree, type(term).__name__,
                                 x_end=float(term.x_end))
    if dom not in ("surface", "modal"):
        raise ValueError(f"{type(term).__name__}: unknown domain {dom!r}")
    return integrate(term, basis, params, max_degree)


def coord_objects(basis):
    return [SimpleNamespace(field=f, m=m, n=n, family=fam) for f, m, n, fam in basis.waves]
