"""Loads on a shell: transmural pressure (physics.md §5.2, §5.3) and the hybrid viscous model (§6).

Work densities, plain CasADi expressions of field values (as in :mod:`casfsi.physics.shell`);
terms return the integrand per dx dθ (R included), role WORK (L = T + E_G − V + W).

Instantaneous quantities are read, in order, from ``fields`` (pointwise, the hook for the
travelling forms p_m(x, t), U(x, t) of §7.1), from ``p`` under the model-supplied keys "p_m",
"U", "U_dot" (time series as CasADi expressions of t), then from the case parameters
"pressure.p_mean", "flow.U" (U̇ = 0).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import casadi as ca

from ..model.energy import Role

#: key of the instantaneous transmural pressure p_m(t) in ``p`` (set by the model), Pa
P_M_KEY = "p_m"


def pointwise(fields: Mapping, name: str):
    """``fields[name]`` when the field mapping provides it (a plain dict, or a field grammar
    that knows the name), else None: the hook for quantities varying along x (§7.1)."""
    if isinstance(fields, dict):
        return fields.get(name)
    try:
        return fields[name]
    except (KeyError, ValueError):
        return None


def _lookup(fields: Mapping, p: Mapping | None, names, default):
    val = pointwise(fields, names[0])
    if val is not None:
        return val
    for name in names:
        if p is not None and name in p:
            return p[name]
    return default


def _absval(x):
    return ca.fabs(x) if isinstance(x, (ca.SX, ca.MX, ca.DM)) else abs(x)


# ---------------------------------------------------------------------------- pressure
def pressure_work_density(fields: Mapping, p_m, R: float, follower: bool = False):
    """Work of the transmural pressure per unit wall area (docs/physics.md §5.2, §5.3), J/m².

    p_m w (lateral wall only), or with ``follower``
    p_m [w + (w² + v² − 2 v w,θ)/(2R) + w u,x].

    Parameters
    ----------
    p_m : float or ca.SX — internal minus external pressure, positive outward, Pa.
    R : float — mean radius, m.
    """
    w = fields.get("w", 0.0)
    if not follower:
        return p_m * w
    v, w_th, u_x = fields.get("v", 0.0), fields.get("w_th", 0.0), fields.get("u_x", 0.0)
    return p_m * (w + (w**2 + v**2 - 2.0 * v * w_th) / (2.0 * R) + w * u_x)


@dataclass(frozen=True)
class TransmuralPressure:
    """W_p integrand per dx dθ: R p_m w (or the follower form) (docs/physics.md §5.2, §5.3).

    p_m: ``fields["p_m"]`` (p_m(x, t)), else ``p["p_m"]`` (p_m(t)), else
    ``p["pressure.p_mean"]``, else ``p_mean``.

    Attributes
    ----------
    R : float, m.  p_mean : float, Pa.  follower : bool.
    """
    R: float
    p_mean: float
    follower: bool = False
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = ("w", "v", "w_th", "u_x")

    def expr(self, fields, p=None):
        p_m = _lookup(fields, p, (P_M_KEY, "pressure.p_mean"), self.p_mean)
        return self.R * pressure_work_density(fields, p_m, self.R, self.follower)


# ---------------------------------------------------------------------------- viscous
def pressure_gradient_factor(U, U_dot, f, R: float, rho_F: float):
    """ρ_F [f U|U|/(4R) + U̇], the (negative) axial pressure gradient, Pa/m (docs/physics.md §6).

    Parameters
    ----------
    U : flow speed, m/s.  U_dot : dU/dt, m/s².  f : Darcy friction factor.
    R : radius, m.  rho_F : fluid density, kg/m³.
    """
    return rho_F * (f * U * _absval(U) / (4.0 * R) + U_dot)


def viscous_pressure(x, U, U_dot, f, R: float, L: float, rho_F: float):
    """P(x, t) = ρ_F [f U|U|/(4R) + U̇] (L/2 − x), Pa (physics.md §6; P(L/2) = 0, added to p_m)."""
    return pressure_gradient_factor(U, U_dot, f, R, rho_F) * (0.5 * L - x)


def wall_traction(U, U_dot, f, R: float, rho_F: float, acceleration: bool = True):
    """τ_x = ρ_F [f U|U|/8 + (R/2) U̇], force of the fluid on the wall per area, +x, Pa (§6).

    ``acceleration`` False drops the (R/2) U̇ term (``viscous.traction_acceleration``).
    """
    tau = rho_F * f * U * _absval(U) / 8.0
    if acceleration:
        tau = tau + rho_F * 0.5 * R * U_dot
    return tau


def viscous_work_density(fields: Mapping, P, tau_x):
    """P w + τ_x u per unit wall area, J/m² (docs/physics.md §6; u includes û)."""
    return P * fields.get("w", 0.0) + tau_x * fields.get("u", 0.0)


@dataclass(frozen=True)
class ViscousLoads:
    """W_v integrand per dx dθ: R [P(x, t) w + τ_x u] (docs/physics.md §6).

    Reads the axial position ``fields["x"]`` (m), U and U̇ (see module docstring) and f from
    ``p["viscous.friction_factor"]`` (else ``f``).

    Attributes
    ----------
    R, L : float, m.  rho_F : float, kg/m³.  f : float — Darcy factor (a rule resolved by
    :func:`resolve_friction_factor`).  pressure_drop, wall_traction : bool — include P, τ_x.
    traction_acceleration : bool — the (R/2)U̇ term of τ_x.  U_default : float, m/s.
    """
    R: float
    L: float
    rho_F: float
    f: float
    pressure_drop: bool = True
    wall_traction: bool = True
    traction_acceleration: bool = True
    U_default: float = 0.0
    role: ClassVar[Role] = Role.WORK
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = ("x", "w", "u")

    def expr(self, fields, p=None):
        U = _lookup(fields, p, ("U", "flow.U"), self.U_default)
        U_dot = _lookup(fields, p, ("U_dot",), 0.0)
        f = _lookup({}, p, ("viscous.friction_factor",), self.f)
        P = viscous_pressure(fields.get("x", 0.0), U, U_dot, f, self.R, self.L, self.rho_F) \
            if self.pressure_drop else 0.0
        tau = wall_traction(U, U_dot, f, self.R, self.rho_F, self.traction_acceleration) \
            if self.wall_traction else 0.0
        return self.R * viscous_work_density(fields, P, tau)


def resolve_friction_factor(case) -> float:
    """The Darcy factor of the case: ``case.viscous.friction_factor``, already resolved to a
    number by casfsi.case (rules of docs/physics.md §6 in casfsi.physics.friction)."""
    return float(case.viscous.friction_factor)


def shell_load_terms(case) -> list:
    """Load terms of a shell case: transmural pressure (always, so "pressure.p_mean" stays a
    runtime parameter) and, with ``[viscous]`` present, the viscous loads (physics.md §5.2, §6)."""
    s = case.structure
    R, L = float(s.R), float(s.L)
    pr = getattr(case, "pressure", None)
    terms = [TransmuralPressure(R, float(getattr(pr, "p_mean", 0.0) or 0.0),
                                bool(getattr(pr, "follower", False)))]
    v = getattr(case, "viscous", None)
    if v is not None and getattr(v, "friction_factor", None) is not None:
        terms.append(ViscousLoads(
            R, L, float(case.fluid.rho), resolve_friction_factor(case),
            bool(getattr(v, "pressure_drop", True)), bool(getattr(v, "wall_traction", True)),
            bool(getattr(v, "traction_acceleration", True)),
            float(getattr(case.flow, "U", 0.0) or 0.0)))
    return terms
