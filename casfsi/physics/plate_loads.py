"""Pressure loads on the plate (docs/physics.md §5.1): uniform p_s(t) and the pulsatile gradient p̃.

W = −∫₀^a∫₀^b p(x, y, t) w dx dy, p = p_s(t) + p̃(x, t) (positive p pushes toward −z),
p̃ = −ρ_f U̇ (x − x_ref), x_ref = 0 ("inlet", reference) or a/2 ("mid"). Closed forms
(x_ref = 0) used only by the tests: W_I = −(4ab p_s/π²) Σ_{m,n odd} w_mn/(mn),
W_II = −(2a²b ρ_f U̇/π²) Σ_m Σ_{n odd} (−1)^m w_mn/(mn).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..model.energy import Role


@dataclass(frozen=True)
class UniformPressureWork:
    """W_I density −p_s(t) w, J/m²; p_s from ``p["p_s"]`` (Pa).

    ``follower=True``: the displacement-dependent work −p_s w (1 + u,x + v,y) (physics.md §5.3).
    """
    follower: bool = False
    role: ClassVar[Role] = Role.WORK

    def expr(self, f, p):
        if self.follower:
            return -p["p_s"] * f["w"] * (1.0 + f["u_x"] + f["v_y"])
        return -p["p_s"] * f["w"]


@dataclass(frozen=True)
class PressureGradientWork:
    """W_II density −p̃ w = ρ_f U̇ (x − x_ref) w, J/m² (physics.md §5.1); U̇ from ``p["U_dot"]``.

    Attributes
    ----------
    rho : fluid density, kg/m³;  x_ref : reference point of p̃, m
    """
    rho: float
    x_ref: float = 0.0
    role: ClassVar[Role] = Role.WORK

    def expr(self, f, p):
        return self.rho * p["U_dot"] * (f["x"] - self.x_ref) * f["w"]


def plate_load_terms(case) -> list:
    """W_I always (p_mean stays a runtime parameter) and W_II with ``pressure.gradient_load``."""
    pr = case.pressure
    terms = [UniformPressureWork(bool(pr.follower))]
    if pr.gradient_load and case.fluid.kind != "none":
        x_ref = 0.0 if pr.gradient_reference == "inlet" else 0.5 * case.structure.a
        terms.append(PressureGradientWork(case.fluid.rho, x_ref))
    return terms
