"""Plane-stress stiffness of the wall materials and the Moens–Korteweg wave speed.

docs/physics.md §2 (isotropic and orthotropic laws, Huber shear modulus) and §7.1 (c0). Pure input
processing: numbers in, numbers out; no CasADi, no solver.

Notation: ν_ij is the contraction along j under stress along i, so ν_ij/E_i = ν_ji/E_j; the
stated Poisson ratio of the Dacron grafts is ν_θx, and ν_xθ = ν_θx E_x/E_θ.
"""
from __future__ import annotations

import math

LAWS = ("reciprocal", "symmetric-nu")


def isotropic_Q(E: float, nu: float) -> tuple[float, float, float, float]:
    """Plane-stress stiffness of an isotropic layer (docs/physics.md §2).

    Parameters
    ----------
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson ratio, dimensionless, in (−1, 0.5).

    Returns
    -------
    (Q11, Q12, Q22, Q66) : tuple of float, Pa

    >>> [round(q / 1e9, 3) for q in isotropic_Q(206e9, 0.3)]
    [226.374, 67.912, 226.374, 79.231]
    """
    d = 1.0 - nu * nu
    return E / d, nu * E / d, E / d, E / (2.0 * (1.0 + nu))


def nu_x_theta(E_x: float, E_theta: float, nu_theta_x: float) -> float:
    """The other Poisson ratio from reciprocity, ν_xθ = ν_θx E_x / E_θ (dimensionless).

    >>> round(nu_x_theta(0.87e6, 12.0e6, 0.3), 6)
    0.02175
    """
    return nu_theta_x * E_x / E_theta


def huber_G(E_x: float, E_theta: float, nu_theta_x: float) -> float:
    """Huber's shear modulus G = √(E_x E_θ) / (2 (1 + √(ν_xθ ν_θx))), Pa (docs/physics.md §2).

    ν_xθ follows from reciprocity whatever the law, so that switching the law changes only
    Q11, Q22, Q12. Equals E/(2(1 + ν)) when E_x = E_θ. Symbolic (CasADi) inputs give the
    same formula as an expression (design variables).

    >>> round(huber_G(10e6, 10e6, 0.27) / 1e6, 6)
    3.937008
    """
    nxt = nu_x_theta(E_x, E_theta, nu_theta_x)
    prod = nxt * nu_theta_x
    if isinstance(prod, float):
        if prod < 0.0:
            raise ValueError(f"huber: ν_xθ ν_θx = {prod:g} < 0 has no square root")
        return math.sqrt(E_x * E_theta) / (2.0 * (1.0 + math.sqrt(prod)))
    # symbolic inputs (design variables, casfsi.optimize): the same formula as an expression
    return (E_x * E_theta) ** 0.5 / (2.0 * (1.0 + prod ** 0.5))


def orthotropic_Q(E_x: float, E_theta: float, nu_theta_x: float, G: float,
                  law: str = "reciprocal") -> tuple[float, float, float, float]:
    """Plane-stress stiffness of an orthotropic layer with axes (x, θ) (docs/physics.md §2).

    Parameters
    ----------
    E_x, E_theta : float
        Young's moduli along x and θ, Pa.
    nu_theta_x : float
        Contraction along x under stress along θ, dimensionless.
    G : float
        In-plane shear modulus, Pa (see :func:`huber_G`).
    law : {"reciprocal", "symmetric-nu"}
        ``"reciprocal"``: Q11 = E_x/Δ, Q22 = E_θ/Δ, Q12 = ν_θx E_x/Δ, Δ = 1 − ν_xθ ν_θx;
        ``"symmetric-nu"``: the same with Δ replaced by 1 − ν_θx².

    Returns
    -------
    (Q11, Q12, Q22, Q66) : tuple of float, Pa

    >>> Q = orthotropic_Q(0.87e6, 12.0e6, 0.3, 3.5e6, "reciprocal")
    >>> round(Q[0] / 1e6, 5), round(Q[1] / 1e6, 5)
    (0.87571, 0.26271)
    """
    if law == "reciprocal":
        d = 1.0 - nu_x_theta(E_x, E_theta, nu_theta_x) * nu_theta_x
    elif law == "symmetric-nu":
        d = 1.0 - nu_theta_x * nu_theta_x
    else:
        raise ValueError(f"law: must be one of {list(LAWS)}, got {law!r}")
    return E_x / d, nu_theta_x * E_x / d, E_theta / d, G


def check_positive_definite(Q) -> None:
    """Raise ValueError unless [[Q11, Q12, 0], [Q12, Q22, 0], [0, 0, Q66]] is positive definite.

    Parameters
    ----------
    Q : (Q11, Q12, Q22, Q66), Pa

    >>> check_positive_definite(isotropic_Q(1e6, 0.3))
    """
    Q11, Q12, Q22, Q66 = (float(q) for q in Q)
    if not (Q11 > 0.0 and Q22 > 0.0 and Q66 > 0.0 and Q11 * Q22 - Q12 * Q12 > 0.0):
        raise ValueError("stiffness not positive definite: "
                         f"Q11={Q11:g}, Q12={Q12:g}, Q22={Q22:g}, Q66={Q66:g} Pa "
                         "(need Q11, Q22, Q66 > 0 and Q11 Q22 > Q12²)")


def moens_korteweg(E_theta: float, h: float, rho_F: float, R: float) -> float:
    """Moens–Korteweg pulse-wave speed c0 = √(E_θ h / (2 ρ_F R)), m/s (docs/physics.md §7.1).

    Parameters
    ----------
    E_theta : float
        Circumferential Young's modulus (E for isotropic walls), Pa.
    h : float
        Wall thickness, m.
    rho_F : float
        Fluid density, kg/m³.
    R : float
        Mean radius, m.

    >>> round(moens_korteweg(12.0e6, 0.361e-3, 1050.0, 0.015), 2)
    11.73
    """
    return math.sqrt(E_theta * h / (2.0 * rho_F * R))
