"""Interior potential flow in a circular cylindrical shell (docs/physics.md §4.1, §4.3).

Φ = Σ_k (1/λ_m) Ĩ_k(r) Θ_k(θ) [ẇ_k sin λ_m x + U w_k λ_m cos λ_m x], Ĩ_k(r) = I_n(λ_m r)/I_n'(λ_m R),
so that on the wall Φ|_R = ψ̇ + U ψ,x with the *fluid-weighted* field
ψ(x, θ) = Σ_k (Ĩ_k/λ_k) w_k Θ_k sin λ_k x, and

E_F = ½ ρ_F ∫₀^{2π}∫₀^L (ψ̇ + U ψ,x)(ẇ + U w,x) dx R dθ = T_F + E_G − V_F,

integrated over one span [0, L]. Two equivalent forms are provided:

- :class:`InteriorPotentialFlow`, a density of field values ("psi_dot", "psi_x", "w_dot", "w_x")
  for a generic integration path (not yet in the model's field grammar: the form for U(x, t)
  of the pulse-wave issue); ψ is a linear field of q with weights :func:`fluid_weights`. U is read pointwise from ``fields["U"]`` when present (the hook for
  U(x, t) of the pulse-wave model, §7.2), else from ``p["U"]`` (instantaneous U(t)), else
  ``p["flow.U"]``.
- closed forms for uniform U (:func:`added_mass`, :func:`flow_stiffness`,
  :func:`gyroscopic_matrix`, :func:`fluid_energies`): M_F, K_F = U² K1, A = U A1, and the
  modal terms :class:`FluidKinetic`, :class:`FluidGyroscopic`, :class:`FluidFlowStiffness`
  (``modal(basis, p)``) returned by :func:`shell_fluid_terms`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import casadi as ca
import numpy as np
from scipy.special import ive

from ..model.energy import Role

#: keys of the instantaneous flow speed and its time derivative in ``p`` (set by the model)
U_KEY, U_DOT_KEY = "U", "U_dot"


def c_n(n: int) -> float:
    """c_n = ∫₀^{2π} Θ_n² dθ: 2π for n = 0, π for n >= 1 (docs/physics.md §0)."""
    return 2.0 * np.pi if n == 0 else np.pi


def bessel_ratio(n: int, lam: float, R: float, r=None):
    """Ĩ(r) = I_n(λ r) / I_n'(λ R), dimensionless (docs/physics.md §4.1; I_0' = I_1).

    Computed with exponentially scaled Bessel functions, so it is finite for large λR
    (m = 372 on a 14 cm graft gives λR ≈ 121).

    Parameters
    ----------
    n : int — circumferential wave number.
    lam : float — axial wave number λ_m = mπ/L, 1/m.
    R : float — mean radius, m.
    r : float or array, optional — radius, m (default R).

    >>> round(float(bessel_ratio(0, 1.0, 1.0)), 6)   # I_0(1)/I_1(1)
    2.240194
    """
    n = abs(int(n))
    r = R if r is None else np.asarray(r, dtype=float)
    z = lam * R
    dI = ive(1, z) if n == 0 else 0.5 * (ive(n - 1, z) + ive(n + 1, z))
    return ive(n, lam * r) / dI * np.exp(lam * (r - R))


def _is_w(c) -> bool:
    return c.field == "w"


def _lam(c, L: float) -> float:
    return c.m * np.pi / L


def fluid_weights(coords, L: float, R: float) -> np.ndarray:
    """Weights Ĩ_k/λ_k (m) of the fluid-weighted field ψ = Σ weight_k w_k φ_k (0 for u, v)."""
    return np.array([bessel_ratio(c.n, _lam(c, L), R) / _lam(c, L) if _is_w(c) else 0.0
                     for c in coords])


def added_mass(coords, rho_F: float, L: float, R: float) -> np.ndarray:
    """Fluid added mass M_F (diagonal, kg): ½ ρ_F L R c_n Ĩ_k/λ_j on w coordinates (physics §4.1)"""
    d = [0.5 * rho_F * L * R * c_n(c.n) * bessel_ratio(c.n, _lam(c, L), R) / _lam(c, L)
         if _is_w(c) else 0.0 for c in coords]
    return np.diag(d)


def flow_stiffness(coords, rho_F: float, L: float, R: float) -> np.ndarray:
    """K1 with K_F = U² K1 (diagonal, kg/m = (N/m)/(m/s)²): -½ ρ_F L R c_n λ_j Ĩ_k, physics §4.1"""
    d = [-0.5 * rho_F * L * R * c_n(c.n) * _lam(c, L) * bessel_ratio(c.n, _lam(c, L), R)
         if _is_w(c) else 0.0 for c in coords]
    return np.diag(d)


def _same_mode_shape_theta(a, b) -> bool:
    """Same n and (for n >= 1) the same family, so ∫ Θ_a Θ_b dθ = c_n."""
    return a.n == b.n and (a.n == 0 or a.family == b.family)


def gyroscopic_matrix(coords, rho_F: float, L: float, R: float) -> np.ndarray:
    """A1 with E_G = U Σ_kl A1_kl ẇ_k w_l (antisymmetric, kg/s per m/s) (docs/physics.md §4.1).

    A_kl = (ρ_F U R L c_n/π)(p Ĩ_k + j Ĩ_l)/(j² - p²) for j + p odd, same n and family;
    0 otherwise (k = (j, n, f), l = (p, n, f)).
    """
    N = len(coords)
    A = np.zeros((N, N))
    for k, a in enumerate(coords):
        if not _is_w(a):
            continue
        for l, b in enumerate(coords):
            if not _is_w(b) or not _same_mode_shape_theta(a, b) or (a.m + b.m) % 2 == 0:
                continue
            j, p = a.m, b.m
            Ik = bessel_ratio(a.n, _lam(a, L), R)
            Il = bessel_ratio(b.n, _lam(b, L), R)
            A[k, l] = rho_F * R * L * c_n(a.n) / np.pi * (p * Ik + j * Il) / (j**2 - p**2)
    return A


def fluid_energies(coords, q, qd, U, rho_F: float, L: float, R: float):
    """(T_F, E_G, V_F) for uniform U (closed forms of docs/physics.md §4.1), J.

    Parameters
    ----------
    coords : coordinates (``field``, ``m``, ``n``, ``family``) in the order of q.
    q, qd : ca.SX (N x 1) — coordinates (m) and velocities (m/s).
    U : float or ca.SX — flow speed, may be U(t), m/s.

    >>> from collections import namedtuple
    >>> C = namedtuple("C", "field m n family")
    >>> T, G, V = fluid_energies([C("w", 1, 0, None)], ca.DM([0.0]), ca.DM([1.0]), 0.0,
    ...                          1000.0, 1.0, 0.1)
    >>> float(T) > 0
    True
    """
    MF = ca.DM(added_mass(coords, rho_F, L, R))
    K1 = ca.DM(flow_stiffness(coords, rho_F, L, R))
    A1 = ca.DM(gyroscopic_matrix(coords, rho_F, L, R))
    T_F = 0.5 * ca.dot(qd, ca.mtimes(MF, qd))
    E_G = U * ca.dot(qd, ca.mtimes(A1, q))
    V_F = 0.5 * U**2 * ca.dot(q, ca.mtimes(K1, q))
    return T_F, E_G, V_F


def _flow_speed(fields: Mapping, p: Mapping | None, default: float):
    from .shell_loads import pointwise
    val = pointwise(fields, "U")
    if val is not None:
        return val
    if p is not None:
        if U_KEY in p:
            return p[U_KEY]
        if "flow.U" in p:
            return p["flow.U"]
    return default


def fluid_lagrangian_density(fields: Mapping, rho_F: float, U):
    """E_F density per unit wall area: ½ ρ_F (ψ̇ + U ψ,x)(ẇ + U w,x), J/m² (docs/physics.md §4.1).

    = T_F + E_G − V_F densities: ½ρ ψ̇ ẇ + ½ρU(ψ̇ w,x + ψ,x ẇ) + ½ρU² ψ,x w,x.
    """
    g = fields.get
    return 0.5 * rho_F * (g("psi_dot", 0.0) + U * g("psi_x", 0.0)) * \
        (g("w_dot", 0.0) + U * g("w_x", 0.0))


@dataclass(frozen=True)
class InteriorPotentialFlow:
    """E_F integrand per dx dθ: R ½ ρ_F (ψ̇ + U ψ,x)(ẇ + U w,x) (docs/physics.md §4.1), role "E".

    ψ = Σ_k (Ĩ_k/λ_k) w_k φ_k (weights :func:`fluid_weights`). U: ``fields["U"]`` (pointwise,
    U(x, t)), else ``p["U"]`` (U(t)), else ``p["flow.U"]``, else ``U_default``.

    Attributes
    ----------
    R : float, m.  rho_F : float, kg/m³.  L : float, m.  U_default : float, m/s.
    """
    R: float
    L: float
    rho_F: float
    U_default: float = 0.0
    role: ClassVar[Role] = Role.GYROSCOPIC   # a Lagrangian density, sign +1
    domain: ClassVar[str] = "surface"
    fields: ClassVar[tuple] = ("psi_dot", "psi_x", "w_dot", "w_x")

    def weights(self, coords) -> np.ndarray:
        """Ĩ_k/λ_k per coordinate (0 for u, v): the ψ field weights, m."""
        return fluid_weights(coords, self.L, self.R)

    def expr(self, fields, p=None):
        U = _flow_speed(fields, p, self.U_default)
        return self.R * fluid_lagrangian_density(fields, self.rho_F, U)


def _diag_table(d, offset: int) -> dict:
    return {(k + offset, k + offset): 0.5 * v for k, v in enumerate(d) if v != 0.0}


@dataclass(frozen=True)
class _ModalFluid:
    """Common data of the closed-form fluid terms (uniform U, docs/physics.md §4.1).

    Attributes
    ----------
    coords : tuple of coordinates (``field``, ``m``, ``n``, ``family``), the basis order.
    R, L : float, m.  rho_F : float, kg/m³.  U_default : float, m/s.
    """
    coords: tuple
    R: float
    L: float
    rho_F: float
    U_default: float = 0.0

    def _check(self, basis):
        if basis.n != len(self.coords):
            raise ValueError(f"{type(self).__name__}: {len(self.coords)} coordinates for a "
                             f"basis of {basis.n}")


@dataclass(frozen=True)
class FluidKinetic(_ModalFluid):
    """T_F = ½ q̇ᵀ M_F q̇ (physics §4.1), role KINETIC; ``modal(basis, p)`` tables over (q, q̇)."""
    role: ClassVar[Role] = Role.KINETIC

    def modal(self, basis, p=None):
        self._check(basis)
        MF = np.diag(added_mass(self.coords, self.rho_F, self.L, self.R))
        return [(ca.SX(1.0), _diag_table(MF, basis.n))]


@dataclass(frozen=True)
class FluidGyroscopic(_ModalFluid):
    """E_G = U Σ A1_kl ẇ_k w_l (docs/physics.md §4.1), role GYROSCOPIC; U = ``p["U"]`` (U(t)) or
    ``p["flow.U"]``, so AD yields 2A(U)q̇ + A(U̇)q (§4.3)."""
    role: ClassVar[Role] = Role.GYROSCOPIC

    def modal(self, basis, p=None):
        self._check(basis)
        A1 = gyroscopic_matrix(self.coords, self.rho_F, self.L, self.R)
        N = basis.n
        table = {(l, k + N): A1[k, l] for k, l in zip(*np.nonzero(A1))}
        return [(ca.SX(_flow_speed({}, p, self.U_default)), table)]


@dataclass(frozen=True)
class FluidFlowStiffness(_ModalFluid):
    """V_F = ½ U² qᵀ K1 q (≤ 0, physics §4.1), role POTENTIAL; U as in :class:`FluidGyroscopic`."""
    role: ClassVar[Role] = Role.POTENTIAL

    def modal(self, basis, p=None):
        self._check(basis)
        K1 = np.diag(flow_stiffness(self.coords, self.rho_F, self.L, self.R))
        return [(ca.SX(_flow_speed({}, p, self.U_default))**2, _diag_table(K1, 0))]


def shell_fluid_terms(case) -> list:
    """Fluid terms of a shell case: [] for fluid.kind "none", else the closed-form
    :class:`FluidKinetic`, :class:`FluidGyroscopic`, :class:`FluidFlowStiffness`."""
    kind = getattr(case.fluid, "kind", "none")
    if kind in (None, "none"):
        return []
    if kind != "internal":
        raise ValueError(f"fluid.kind: a shell needs 'internal' or 'none', got {kind!r}")
    s = case.structure
    U0 = float(getattr(case.flow, "U", 0.0) or 0.0) if getattr(case, "flow", None) else 0.0
    args = (tuple(case.basis.coordinates), float(s.R), float(s.L), float(case.fluid.rho), U0)
    return [FluidKinetic(*args), FluidGyroscopic(*args), FluidFlowStiffness(*args)]


def shell_fluid_parameters(case) -> list:
    """Build-time numbers of the internal fluid (see :mod:`casfsi.physics.parameters`)."""
    from .declare import Parameter
    if case.fluid.kind == "none":
        return []
    return [Parameter("fluid.rho", "kg/m^3", "build-time", case.fluid.rho,
                      reason="the fluid density enters the added-mass matrix, which the "
                             "builder keeps numeric")]
