"""Winkler elastic foundation under a plate: V_f = ½ k_f ∫∫ w² dA (k_f in Pa/m = N/m³).

A bed of independent springs of stiffness k_f per unit area pushing back on the deflection w
(Winkler's model; e.g. Timoshenko & Woinowsky-Krieger, *Theory of Plates and Shells*, 2nd ed.,
ch. 8). For a simply supported bay with the modes sin(mπx/a) sin(nπy/b) the linear
frequencies shift exactly: ω² = ω0² + k_f/(ρ_s h) for every w mode (the foundation adds
k_f ∫ φ² dA to the modal stiffness, the mass is ρ_s h ∫ φ² dA).

Case key ``structure.k_f`` (plates; absent: no foundation). A runtime parameter of the System
(``--set structure.k_f=VALUE`` without rebuilding) and so also a design variable. This file
is a complete extension term of :mod:`casfsi.physics.parameters`: the term, its declaration
and its registration; the case schema (:mod:`casfsi.case.structure`) holds the key.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..model.energy import Role
from .declare import Parameter, read, register_term

KEY = "structure.k_f"


@register_term
@dataclass(frozen=True)
class WinklerFoundation:
    """Potential-energy density ½ k_f w², J/m²; k_f read from ``p["structure.k_f"]``
    (Pa/m), default ``k_f`` (the case's value)."""
    k_f: float
    role: ClassVar[Role] = Role.POTENTIAL
    kinds: ClassVar[tuple] = ("plate",)

    def expr(self, f, p):
        k = read(p, KEY, self.k_f)
        return 0.5 * k * f["w"] ** 2

    @classmethod
    def from_case(cls, case):
        k = getattr(case.structure, "k_f", None)
        return None if k is None else cls(float(k))

    @staticmethod
    def parameters(case) -> list:
        k = getattr(case.structure, "k_f", None)
        return [] if k is None else [Parameter(KEY, "Pa/m", "runtime", k)]
