"""Compatibility name of the model builder: re-exports the modules it was split into.

The builder is split by job: :mod:`casfsi.model.terms` (the term protocol),
:mod:`casfsi.model.assembly` (:class:`Model`, :func:`build_model`),
:mod:`casfsi.model.equations` (Lagrange's equations), :mod:`casfsi.model.potential` and
:mod:`casfsi.model.mx_backend` (Π, ∇Π, ∇²Π in SX and MX), :mod:`casfsi.model.inplane`
(quasi-static in-plane condensation) and :mod:`casfsi.model.from_case` (case → System).
New code imports from those modules; ``from casfsi.model.lagrange import ...`` keeps working.
"""
from .assembly import Model, as_type, build_model
from .equations import Equations, equations
from .from_case import (MX_ABOVE_TERMS, as_case, case_damping, case_signals, default_points,
                        model_from_case, system_from_case, w_observables)
from .inplane import INPLANE_OPTIONS, Condensation, condensed_potential, inplane_condensation
from .mx_backend import direct_terms_mx, potential_derivatives_mx, rest_stiffness_mx
from .potential import full_mass_matrix, potential_derivatives, rest_stiffness
from .terms import SIGNALS, coord_objects, integrate_term, is_direct, term_basis, term_role

__all__ = ["Model", "as_type", "build_model", "Equations", "equations", "MX_ABOVE_TERMS",
           "as_case", "case_damping", "case_signals", "default_points", "model_from_case",
           "system_from_case", "w_observables", "INPLANE_OPTIONS",
           "Condensation", "condensed_potential", "inplane_condensation", "direct_terms_mx",
           "potential_derivatives_mx", "rest_stiffness_mx", "full_mass_matrix",
           "potential_derivatives", "rest_stiffness", "SIGNALS", "coord_objects",
           "integrate_term", "is_direct", "term_basis", "term_role"]
