"""Potential flow in a channel above a plate: closed-form modal energies (physics.md §4.2, §4.3).

μ_mn = π√((m/a)² + (n/b)²), g_mn = coth(μ_mn H)/μ_mn, α_m = mπ/a,
β_pr = r[1 − (−1)^{p+r}]/(π(r² − p²)) (β_rr = 0). Per bay:

* T_f = ½ Σ M_f,mn ẇ_mn²,  M_f,mn = ρ_f (ab/4) g_mn;
* V_f = −½ ρ_f U² (ab/4) Σ_mn g_mn α_m² w_mn²  ("exact"), or
  V_f = −½ ρ_f U² (ab/4) Σ_n Σ_{r≤M_Φ} g_rn (2 Σ_p α_p β_pr w_pn)²  ("galerkin", M_Φ the
  largest m of w);
* E_g = Σ_n Σ_{j,p} A_jp ẇ_jn w_pn,  A_jp = (ρ_f b U/4)(g_jn + g_pn) j p [1 − (−1)^{j+p}]/(j² − p²)
  (antisymmetric, "two-sum" form), or the "projected" form of the Galerkin energy (see
  :class:`ChannelGyroscopic`).

U is the instantaneous speed U(t) (``p["U"]``), so Lagrange's equations by AD give
2A(U) q̇ + A(U̇) q (physics.md §4.3). These are modal terms (``modal(basis, p)``), integrated by no
quadrature at all.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..model.energy import Role


def mu(m: int, n: int, a: float, b: float) -> float:
    """μ_mn = π √((m/a)² + (n/b)²), 1/m."""
    return math.pi * math.hypot(m / a, n / b)


def g_factor(m: int, n: int, a: float, b: float, H: float) -> float:
    """g_mn = coth(μ_mn H)/μ_mn, m (the added-mass length of mode (m, n))."""
    k = mu(m, n, a, b)
    return 1.0 / (math.tanh(k * H) * k)


def beta(p: int, r: int) -> float:
    """β_pr = (1/a)∫₀^a cos(α_p x) sin(α_r x) dx = r[1 − (−1)^{p+r}]/(π(r² − p²))."""
    if p == r:
        return 0.0
    return r * (1.0 - (-1.0) ** (p + r)) / (math.pi * (r * r - p * p))


def _check_potential(potential: str) -> None:
    if potential not in ("galerkin", "exact"):
        raise ValueError(f"fluid.potential: must be 'galerkin' or 'exact', got {potential!r}")


def _w_coords(basis):
    return [(k, m, n) for k, (fld, m, n, _) in enumerate(basis.waves) if fld == "w"]


@dataclass(frozen=True)
class ChannelAddedMass:
    """T_f = ½ Σ M_f,mn ẇ_mn², M_f,mn = ρ_f (ab/4) g_mn (docs/physics.md §4.2), J.

    Attributes
    ----------
    rho : fluid density, kg/m³;  H : channel height, m
    """
    rho: float
    H: float
    role: ClassVar[Role] = Role.KINETIC

    def modal(self, basis, p):
        a, b, N = basis.lx, basis.ly, basis.n
        table = {(N + k, N + k): 0.5 * self.rho * a * b / 4.0 * g_factor(m, n, a, b, self.H)
                 for k, m, n in _w_coords(basis)}
        return [(1.0, table)]


@dataclass(frozen=True)
class ChannelFlowStiffness:
    """V_f (≤ 0) of docs/physics.md §4.2 with U(t)² symbolic, J; ``potential`` "galerkin" | "exact".

    Attributes
    ----------
    rho : kg/m³;  H : m;  potential : "galerkin" (reference) or "exact"
    """
    rho: float
    H: float
    potential: str = "galerkin"
    role: ClassVar[Role] = Role.POTENTIAL

    def __post_init__(self):
        _check_potential(self.potential)

    def stiffness_matrix(self, basis) -> np.ndarray:
        """K1 with V_f = ½ U² qᵀ K1 q (N × N, N/m³ · s²... per unit U²)."""
        a, b, N = basis.lx, basis.ly, basis.n
        K = np.zeros((N, N))
        ws = _w_coords(basis)
        c = -self.rho * a * b / 4.0
        if self.potential == "exact":
            for k, m, n in ws:
                K[k, k] += c * g_factor(m, n, a, b, self.H) * (m * math.pi / a) ** 2
            return K
        m_phi = max((m for _, m, _ in ws), default=0)
        for n in sorted({n for _, _, n in ws}):
            group = [(k, m) for k, m, nn in ws if nn == n]
            for r in range(1, m_phi + 1):
                v = np.zeros(N)
                for k, m in group:
                    v[k] = 2.0 * (m * math.pi / a) * beta(m, r)
                K += c * g_factor(r, n, a, b, self.H) * np.outer(v, v)
        return K

    def modal(self, basis, p):
        K = self.stiffness_matrix(basis)
        table = {}
        for i, j in zip(*np.nonzero(K)):
            if i <= j:
                table[(i, j)] = (0.5 if i == j else 1.0) * K[i, j]
        return [(p["U"] ** 2, table)]


@dataclass(frozen=True)
class ChannelGyroscopic:
    """E_g = U(t) Σ_n Σ_{j,p} A1_jp ẇ_jn w_pn (physics §4.2), J; ``form`` "two-sum" | "projected".

    * ``"two-sum"`` (published, Eq. 2.21b): A_jp = (ρ_f b U/4)(g_jn + g_pn) j p [1−(−1)^{j+p}]/(j² − p²),
      antisymmetric. It is the energy cross term of the exact potential.
    * ``"projected"`` (docs/physics.md, open point 13): the cross term of the Galerkin energy
      E_f = ½ ρ_f (ab/4) Σ_n Σ_{r≤M_Φ} g_rn k_rn², k_rn = ẇ_rn + 2U Σ_p α_p β_pr w_pn, i.e.
      P_rp = ρ_f (ab/2) g_rn α_p β_pr. Its antisymmetric part equals A; the symmetric part
      (ρ_f b U/4)(g_rn − g_pn) r p [1−(−1)^{r+p}]/(r² − p²) acts only through U̇ (d/dt of U P q).
      With the exact potential the energy cross term is the two-sum form, so "projected" equals
      "two-sum" there.

    Attributes
    ----------
    rho : kg/m³;  H : m;  form : "two-sum" | "projected";  potential : "galerkin" | "exact"
    """
    rho: float
    H: float
    form: str = "two-sum"
    potential: str = "galerkin"
    role: ClassVar[Role] = Role.GYROSCOPIC

    def __post_init__(self):
        if self.form not in ("two-sum", "projected"):
            raise ValueError(f"fluid.gyroscopic_form: must be 'two-sum' or 'projected', got "
                             f"{self.form!r}")
        _check_potential(self.potential)

    def matrix(self, basis) -> np.ndarray:
        """A1 (N × N) with E_g = U q̇ᵀ A1 q (antisymmetric for the two-sum form)."""
        if self.form == "projected" and self.potential == "galerkin":
            return self._projected(basis)
        a, b, N = basis.lx, basis.ly, basis.n
        A = np.zeros((N, N))
        ws = _w_coords(basis)
        for kj, j, n in ws:
            for kp, pp, nn in ws:
                if nn != n or (j + pp) % 2 == 0:
                    continue
                A[kj, kp] = (self.rho * b / 4.0 * (g_factor(j, n, a, b, self.H)
                             + g_factor(pp, n, a, b, self.H)) * j * pp * 2.0 / (j * j - pp * pp))
        return A

    def _projected(self, basis) -> np.ndarray:
        """P1 with P_rp = ρ_f (ab/2) g_rn α_p β_pr (per unit U), same n only."""
        a, b, N = basis.lx, basis.ly, basis.n
        P = np.zeros((N, N))
        ws = _w_coords(basis)
        for kr, r, n in ws:
            for kp, pp, nn in ws:
                if nn == n:
                    P[kr, kp] = (self.rho * a * b / 2.0 * g_factor(r, n, a, b, self.H)
                                 * (pp * math.pi / a) * beta(pp, r))
        return P

    def modal(self, basis, p):
        A, N = self.matrix(basis), basis.n
        table = {}
        for i, j in zip(*np.nonzero(A)):
            key = tuple(sorted((N + i, j)))
            table[key] = table.get(key, 0.0) + A[i, j]
        return [(p["U"], table)]


def channel_terms(case) -> list:
    """Fluid terms of a plate case (empty for ``fluid.kind = "none"``)."""
    fl = case.fluid
    if fl.kind == "none":
        return []
    if fl.kind != "channel":
        raise ValueError(f"fluid.kind: a plate takes 'channel' or 'none', got {fl.kind!r}")
    return [ChannelAddedMass(fl.rho, fl.H), ChannelFlowStiffness(fl.rho, fl.H, fl.potential),
            ChannelGyroscopic(fl.rho, fl.H, fl.gyroscopic_form, fl.potential)]


def channel_parameters(case) -> list:
    """Build-time numbers of the channel fluid (see :mod:`casfsi.physics.parameters`)."""
    from .declare import Parameter
    fl = case.fluid
    if fl.kind == "none":
        return []
    return [Parameter("fluid.rho", "kg/m^3", "build-time", fl.rho,
                      reason="the fluid density enters the added-mass matrix, which the "
                             "builder keeps numeric"),
            Parameter("fluid.H", "m", "build-time", fl.H,
                      reason="the channel height enters the fluid's closed forms and added "
                             "mass")]
