"""Hereditary (QLV) stress of uniaxial test histories (docs/physics.md §11.4, §11.5).

Direction-wise law (no summation), Green strain ε(τ), elastic stress σ̃ along the uniaxial path:

    σ(t) = σ̃[ε(t)] + ∫₀^t σ̃[ε(t − s)] dG/ds ds                       (physics.md §11.4, 2nd form)

which equals γ ∫₀^{min(t,t0)} G(t − τ) σ̃'(γτ) dτ for the ramp-and-hold history
ε(τ) = γ min(τ, t0) (the 1st form, integrated by parts) but needs σ̃ only, not σ̃' (which is
infinite at ε = 0 in the circumferential test: ε_xx ∝ √ε_θθ). t, τ, s in s; γ in 1/s; σ in Pa.

Quadrature: composite Gauss–Legendre on panels in s graded geometrically away from s = 0 (G
varies from τ1 to τ2), toward s = t (ε → 0, √-type σ̃) and split at the kink s = t − t0 (end
of the ramp), so stresses are accurate just after the end of the ramp too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from .hyperelastic import ExponentialLaw
from .relaxation import ReducedRelaxation

GAUSS_POINTS = 8
GRADING = 2.0          # ratio of successive panel lengths
DEPTH = 30             # geometric levels toward s = t (shortest panel 2^-30 of the ramp)


@dataclass(frozen=True)
class RampHold:
    """Strain history ε(τ) = γ min(τ, t0) (linear in Green strain, spec Open point 14).

    rate : γ > 0, 1/s; t0 : end of the ramp, s (math.inf: a constant-rate extension test).
    """

    rate: float
    t0: float = math.inf

    def __post_init__(self):
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate: must be a finite number > 0 (1/s), got {self.rate!r}")
        if not self.t0 > 0:
            raise ValueError(f"t0: must be > 0 s (math.inf for constant-rate extension), "
                             f"got {self.t0!r}")

    def strain(self, t):
        """ε(t) (dimensionless); t in s, ≥ 0."""
        return self.rate * np.minimum(np.asarray(t, float), self.t0)

    def max_strain(self, t_end: float) -> float:
        return float(self.rate * min(t_end, self.t0))


def elastic_path(law: ExponentialLaw, direction: str, max_strain: float, n: int = 400):
    """σ̃_dir(ε) of the uniaxial test (free stress 0) as a cubic spline in √ε, Pa.

    The spline in u = √ε is smooth for both tests (σ̃ is smooth in √ε where the free strain is
    ∝ √ε); n nodes uniform in u. Returns a vectorized callable ε → σ̃.
    """
    if not (math.isfinite(max_strain) and max_strain > 0):
        raise ValueError(f"max_strain: must be a finite number > 0, got {max_strain!r}")
    u = np.linspace(0.0, math.sqrt(max_strain), n)
    stress = law.uniaxial(direction, u ** 2)["stress"]
    spline = CubicSpline(u, stress)

    def sigma(eps):
        return spline(np.sqrt(np.clip(eps, 0.0, max_strain)))
    return sigma


def _panels(t: float, t0: float, tau1: float) -> np.ndarray:
    """Breakpoints in s ∈ [0, t] for the hereditary integral at time t."""
    pts = [0.0, t]
    s = tau1 / 16.0
    while s < t:
        pts.append(s)
        s *= GRADING
    ramp = min(t, t0)
    pts += list(t - ramp * GRADING ** -np.arange(1, DEPTH + 1))   # toward s = t (ε → 0)
    if t0 < t:
        knee = t - t0
        pts += [knee] + list(knee * (1 - GRADING ** -np.arange(1, 12)))
    b = np.unique(np.clip(pts, 0.0, t))
    return b


def hereditary_stress(times, history: RampHold, elastic, relaxation: ReducedRelaxation):
    """QLV stress σ(t) of a uniaxial history (docs/physics.md §11.4), Pa.

    times : t ≥ 0, s; history : :class:`RampHold`; elastic : callable ε → σ̃(ε) along the
    uniaxial path (e.g. :func:`elastic_path`); relaxation : G of the loaded direction.
    """
    t_arr = np.atleast_1d(np.asarray(times, float))
    if np.any(~np.isfinite(t_arr)) or np.any(t_arr < 0):
        raise ValueError("times: must be finite and >= 0 s")
    xg, wg = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    out = np.empty(t_arr.size)
    for i, t in enumerate(t_arr):
        inst = float(elastic(history.strain(t)))
        if t == 0.0 or relaxation.a == 0.0:
            out[i] = inst
            continue
        b = _panels(t, history.t0, relaxation.tau1)
        lo, hi = b[:-1, None], b[1:, None]
        s = 0.5 * (hi - lo) * xg[None, :] + 0.5 * (hi + lo)
        w = 0.5 * (hi - lo) * wg[None, :]
        integrand = elastic(history.strain(t - s)) * relaxation.dG(s.ravel()).reshape(s.shape)
        out[i] = inst + float(np.sum(w * integrand))
    return out


def uniaxial_stress_history(law: ExponentialLaw, direction: str, relaxation: ReducedRelaxation,
                            history: RampHold, times):
    """QLV stress (Pa) of a uniaxial test in ``direction`` ("x" or "theta") at ``times`` (s)."""
    t_arr = np.atleast_1d(np.asarray(times, float))
    emax = history.max_strain(float(np.max(t_arr)) if t_arr.size else 0.0)
    if emax <= 0.0:
        return np.zeros(t_arr.size)
    return hereditary_stress(t_arr, history, elastic_path(law, direction, emax), relaxation)
