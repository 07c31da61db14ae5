"""Darcy friction factor rules of the hybrid viscous model (docs/physics.md §6).

Every rule is written once and works on numbers, numpy arrays and CasADi expressions (so a
model may keep f a differentiable expression of the runtime parameters); only
:func:`friction_factor` (numbers) checks the range of validity and warns.

Re = 2 R |U| / ν (diameter-based, ν kinematic viscosity).
"""
from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np

RULES = ("laminar", "blasius", "colebrook", "mean-peak-average")
LAMINAR_RE_MAX = 2300.0          # docs/physics.md §6: f = 64/Re for Re < 2300
BLASIUS_RE_RANGE = (4.0e3, 1.0e5)  # docs/physics.md §6: smooth turbulent, ~4e3 - 1e5
COLEBROOK_RE_MIN = 4.0e3         # turbulent formula
COLEBROOK_ITERATIONS = 12        # docs/physics.md §6: 12 fixed-point iterations from Blasius


class FrictionWarning(UserWarning):
    """A friction-factor rule was used outside its range of validity."""


def _is_casadi(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _log10(x):
    if _is_casadi(x):
        return ca.log(x) / math.log(10.0)
    return np.log10(x)


def _sqrt(x):
    return ca.sqrt(x) if _is_casadi(x) else np.sqrt(x)


def reynolds(U, R, nu):
    """Reynolds number Re = 2 R |U| / ν (dimensionless).

    Parameters
    ----------
    U : flow speed, m/s
    R : pipe radius, m
    nu : kinematic viscosity, m²/s

    >>> round(float(reynolds(0.07387, 0.01575, 3.6e-6)), 1)
    646.4
    """
    absU = ca.fabs(U) if _is_casadi(U) else np.abs(U)
    return 2.0 * R * absU / nu


def laminar(Re):
    """Laminar (Hagen–Poiseuille) Darcy factor f = 64/Re.

    >>> round(laminar(646.4), 4)
    0.099
    """
    return 64.0 / Re


def blasius(Re):
    """Blasius smooth-turbulent Darcy factor f = 0.3164 Re^(−1/4).

    >>> round(blasius(5338.0), 5)
    0.03702
    """
    return 0.3164 * Re ** (-0.25)


def colebrook(Re, rel_roughness=0.0, iterations: int = COLEBROOK_ITERATIONS):
    """Colebrook–White Darcy factor by fixed-point iteration on x = 1/√f.

    x ← −2 log10(ε_r/3.7 + 2.51 x / Re), started from the Blasius value, ``iterations`` times
    (docs/physics.md §6). Works on numbers, arrays and CasADi expressions (then the result is a
    differentiable expression of Re and ε_r).

    Parameters
    ----------
    Re : Reynolds number (> 0)
    rel_roughness : ε_r = δ/(2R), roughness height over diameter (dimensionless)
    iterations : number of fixed-point iterations

    >>> round(float(colebrook(1.0e5)), 4)
    0.018
    """
    x = 1.0 / _sqrt(blasius(Re))
    for _ in range(int(iterations)):
        x = -2.0 * _log10(rel_roughness / 3.7 + 2.51 * x / Re)
    return 1.0 / (x * x)


def mean_peak_average(Re_mean, Re_peak):
    """½ [laminar at Re(Ū) + Blasius at Re(U_peak)] (docs/physics.md §6, the reference's f = 0.068).

    >>> round(mean_peak_average(646.4, 5338.0), 3)
    0.068
    """
    return 0.5 * (laminar(Re_mean) + blasius(Re_peak))


def friction_factor(rule: str, U_mean: float, U_peak: float, R: float, nu: float,
                    roughness: float = 0.0, warn: bool = True) -> float:
    """Resolve a friction-factor rule to a number, warning outside its range (docs/physics.md §6).

    Parameters
    ----------
    rule : {"laminar", "blasius", "colebrook", "mean-peak-average"}
    U_mean : mean flow speed Ū, m/s (laminar, blasius, colebrook, mean part of the average)
    U_peak : maximum of the U(t) series, m/s (peak part of mean-peak-average)
    R : pipe radius, m
    nu : kinematic viscosity, m²/s
    roughness : wall roughness height δ, m (colebrook; ε_r = δ/(2R))
    warn : emit :class:`FrictionWarning` outside the rule's range

    Returns
    -------
    f : float, Darcy friction factor (dimensionless)

    >>> round(friction_factor("mean-peak-average", 0.07387, 0.61, 0.01575, 3.6e-6), 3)
    0.068
    """
    if rule not in RULES:
        raise ValueError(f"friction rule must be one of {list(RULES)}, got {rule!r}")
    Re = float(reynolds(U_mean, R, nu))
    if Re <= 0.0:
        raise ValueError(f"friction rule {rule!r} needs a nonzero flow speed (Re = 0)")
    if rule == "laminar":
        _check(warn, rule, Re, 0.0, LAMINAR_RE_MAX)
        return float(laminar(Re))
    if rule == "blasius":
        _check(warn, rule, Re, *BLASIUS_RE_RANGE)
        return float(blasius(Re))
    if rule == "colebrook":
        _check(warn, rule, Re, COLEBROOK_RE_MIN, math.inf)
        return float(colebrook(Re, roughness / (2.0 * R)))
    Re_peak = float(reynolds(U_peak, R, nu))
    if Re_peak <= 0.0:
        raise ValueError("friction rule 'mean-peak-average' needs a nonzero peak speed")
    _check(warn, "laminar part of mean-peak-average", Re, 0.0, LAMINAR_RE_MAX)
    _check(warn, "Blasius part of mean-peak-average", Re_peak, *BLASIUS_RE_RANGE)
    return float(mean_peak_average(Re, Re_peak))


def friction_factor_expr(rule: str, U_mean, U_peak, R, nu, roughness=0.0):
    """The rule of :func:`friction_factor` as an expression (CasADi or numpy), no warnings.

    Use it to keep f a differentiable function of runtime parameters (e.g. ``flow.U``); the
    caller is responsible for Re > 0 and for the range of validity.

    >>> U = ca.SX.sym("U")
    >>> f = friction_factor_expr("laminar", U, U, 0.01575, 3.6e-6)
    >>> round(float(ca.Function("f", [U], [f])(0.07387)), 4)
    0.099
    """
    if rule not in RULES:
        raise ValueError(f"friction rule must be one of {list(RULES)}, got {rule!r}")
    Re = reynolds(U_mean, R, nu)
    if rule == "laminar":
        return laminar(Re)
    if rule == "blasius":
        return blasius(Re)
    if rule == "colebrook":
        return colebrook(Re, roughness / (2.0 * R))
    return mean_peak_average(Re, reynolds(U_peak, R, nu))


def _check(warn, what, Re, lo, hi):
    if warn and not (lo <= Re <= hi):
        warnings.warn(f"{what}: Re = {Re:.4g} outside its range [{lo:g}, {hi:g}]",
                      FrictionWarning, stacklevel=3)


def friction_parameters(case) -> list:
    """``viscous.friction_factor`` (Darcy f, dimensionless, runtime; the resolved number when
    the file gave a rule) of a case with a ``[viscous]`` section (see
    :mod:`casfsi.physics.parameters`)."""
    from .declare import DIMENSIONLESS, Parameter
    if case.viscous is None:
        return []
    return [Parameter("viscous.friction_factor", DIMENSIONLESS, "runtime",
                      case.viscous.friction_factor)]
