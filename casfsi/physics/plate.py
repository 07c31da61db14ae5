"""Von Kármán plate: strain and kinetic energy densities, and the plate model of a case.

physics.md §1.8 (strains, energy), §1.4 (kinetic energy), §3.2 (basis). Densities are plain CasADi
expressions of field values (vocabulary :data:`casfsi.model.basis.PLATE_FIELDS`); the exact
integration over the bay [0, a] × [0, b] is done by :mod:`casfsi.model.energy`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..model.energy import Role
from .declare import DIMENSIONLESS, IMPERFECTION, Parameter, extension_terms, read


def membrane_strains(f):
    """(ε_x0, ε_y0, γ0) of docs/physics.md §1.8, with the stress-free imperfection w0.

    ε_x0 = u,x + ½ w,x² + w,x w0,x;  ε_y0 = v,y + ½ w,y² + w,y w0,y;
    γ0 = u,y + v,x + w,x w,y + w,x w0,y + w0,x w,y  (dimensionless).
    """
    ex = f["u_x"] + 0.5 * f["w_x"] ** 2 + f["w_x"] * f["w0_x"]
    ey = f["v_y"] + 0.5 * f["w_y"] ** 2 + f["w_y"] * f["w0_y"]
    g = f["u_y"] + f["v_x"] + f["w_x"] * f["w_y"] + f["w_x"] * f["w0_y"] + f["w0_x"] * f["w_y"]
    return ex, ey, g


def curvatures(f):
    """(k_x, k_y, k_xy) = (−w,xx, −w,yy, −2 w,xy), 1/m (docs/physics.md §1.8)."""
    return -f["w_xx"], -f["w_yy"], -2.0 * f["w_xy"]


@dataclass(frozen=True)
class VonKarmanStrainEnergy:
    """U_p density, J/m² (docs/physics.md §1.8)::

        Eh/(2(1−ν²)) [ε_x0² + ε_y0² + 2ν ε_x0 ε_y0 + ½(1−ν) γ0²]
        + D/2 [k_x² + k_y² + 2ν k_x k_y + ½(1−ν) k_xy²],   D = Eh³/(12(1−ν²))

    Attributes
    ----------
    E : float, Young's modulus, Pa
    nu : float, Poisson's ratio
    h : float, thickness, m

    ``p["material.E"]``, ``p["material.nu"]`` (design variables, when declared) replace E, ν.

    >>> from casfsi.model.energy import FieldSymbols
    >>> VonKarmanStrainEnergy(1.0, 0.0, 1.0).expr(FieldSymbols(), {}).is_symbolic()
    False
    """
    E: float
    nu: float
    h: float
    role: ClassVar[Role] = Role.POTENTIAL

    @staticmethod
    def parameters(case) -> list:
        """``material.E`` (Pa), ``material.nu`` (-): designable; ``structure.h`` (m)
        build-time (see :mod:`casfsi.physics.parameters`)."""
        m = case.material
        return [Parameter("material.E", "Pa", "designable", m.E),
                Parameter("material.nu", DIMENSIONLESS, "designable", m.nu),
                Parameter("structure.h", "m", "build-time", case.structure.h,
                          reason="the thickness enters the mass matrix (ρ_S h), which the "
                                 "builder keeps numeric")]

    @property
    def D(self) -> float:
        """Bending stiffness Eh³/(12(1−ν²)), N m."""
        return self.E * self.h ** 3 / (12.0 * (1.0 - self.nu ** 2))

    def expr(self, f, p):
        E, nu = read(p, "material.E", self.E), read(p, "material.nu", self.nu)  # designable
        ex, ey, g = membrane_strains(f)
        kx, ky, kxy = curvatures(f)
        membrane = E * self.h / (2.0 * (1.0 - nu ** 2)) * (
            ex ** 2 + ey ** 2 + 2.0 * nu * ex * ey + 0.5 * (1.0 - nu) * g ** 2)
        D = E * self.h ** 3 / (12.0 * (1.0 - nu ** 2))
        bending = 0.5 * D * (kx ** 2 + ky ** 2 + 2.0 * nu * kx * ky
                             + 0.5 * (1.0 - nu) * kxy ** 2)
        return membrane + bending


@dataclass(frozen=True)
class PlateKineticEnergy:
    """T_p density ½ ρ_s h (u̇² + v̇² + ẇ²), J/m² (docs/physics.md §1.4).

    Attributes
    ----------
    rho : float, plate density, kg/m³
    h : float, thickness, m
    """
    rho: float
    h: float
    role: ClassVar[Role] = Role.KINETIC

    @staticmethod
    def parameters(case) -> list:
        """``material.rho`` (kg/m³): build-time (see :mod:`casfsi.physics.parameters`)."""
        return [Parameter("material.rho", "kg/m^3", "build-time", case.material.rho,
                          reason="the wall density enters the mass matrix, which the builder "
                                 "keeps numeric")]

    def expr(self, f, p):
        return 0.5 * self.rho * self.h * (f["u_dot"] ** 2 + f["v_dot"] ** 2 + f["w_dot"] ** 2)


def plate_basis_of_case(case):
    """The :class:`~casfsi.model.basis.ModalBasis` of a plate case (docs/physics.md §3.2)."""
    from ..model.basis import plate_basis
    s = case.structure
    return plate_basis(s.a, s.b, case.basis.coordinates, case.imperfection.w0)


def plate_terms(case) -> list:
    """All energy terms of a plate case: structure, channel fluid, loads (physics §1.8, §4.2, §5.1).

    Damping (docs/physics.md §9) is not an energy term; it is added by ``casfsi.model.equations``.
    """
    from . import channel_flow, plate_loads
    s, mat = case.structure, case.material
    if mat.kind != "isotropic":
        raise ValueError(f"material.kind: the plate model is isotropic, got {mat.kind!r}")
    terms = [VonKarmanStrainEnergy(mat.E, mat.nu, s.h), PlateKineticEnergy(mat.rho, s.h)]
    terms += channel_flow.channel_terms(case)
    terms += plate_loads.plate_load_terms(case)
    return terms + extension_terms(case)


def plate_parameters(case) -> list:
    """The parameters the plate terms declare (:mod:`casfsi.physics.parameters`): the strain
    and kinetic energies' and the basis' (bay a, b and imperfection amplitudes, build-time)."""
    s = case.structure
    basis = [Parameter(f"structure.{k}", "m", "build-time", getattr(s, k),
                       reason=f"the bay {'length' if k == 'a' else 'width'} enters the modal "
                              f"basis") for k in ("a", "b")]
    return VonKarmanStrainEnergy.parameters(case) + PlateKineticEnergy.parameters(case) \
        + basis + [IMPERFECTION]
