"""Fung's reduced relaxation function with a continuous spectrum and its dynamic moduli (docs/physics.md §11.3, §11.5).

G(t) = [1 + a (E1(t/τ2) − E1(t/τ1))] / [1 + a ln(τ2/τ1)],  E1(s) = ∫_s^∞ e^{−x}/x dx,
G(0) = 1, G(∞) = 1/(1 + a ln(τ2/τ1)); t and τ in s, G dimensionless (reduced: G(0) = 1).

Dynamic moduli (reduced, same normalisation as G; ω in rad/s), spec Eqs. 6.24–6.25:
tan δ(ω) = a [atan ωτ2 − atan ωτ1] / [1 + (a/2) ln((1 + ω²τ2²)/(1 + ω²τ1²))],
G'(ω) = [1 + (a/2) ln((1 + ω²τ2²)/(1 + ω²τ1²))] / [1 + a ln(τ2/τ1)],
G''(ω) = a [atan ωτ2 − atan ωτ1] / [1 + a ln(τ2/τ1)],
with G*(ω) = G' + iG'' = G(∞) + iω ∫₀^∞ (G(t) − G(∞)) e^{−iωt} dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import exp1

# Table 6.3 of the reference (docs/physics.md §11.6): (tau1 s, tau2 s, a) per direction
PUBLISHED_TABLE_6_3 = {"theta": (0.005, 300.0, 0.0437), "x": (0.007, 400.0, 0.0301)}


@dataclass(frozen=True)
class ReducedRelaxation:
    """Fung's reduced relaxation function of one direction (docs/physics.md §11.3).

    a : spectrum amplitude (≥ 0, dimensionless); tau1 < tau2 : spectrum bounds, s.
    """

    a: float
    tau1: float
    tau2: float

    def __post_init__(self):
        for name in ("a", "tau1", "tau2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v)):
                raise ValueError(f"{name}: must be a finite number, got {v!r}")
        if self.a < 0.0:
            raise ValueError(f"a: must be >= 0, got {self.a!r}")
        if not 0.0 < self.tau1 < self.tau2:
            raise ValueError(f"tau1, tau2: need 0 < tau1 < tau2, got tau1={self.tau1!r}, "
                             f"tau2={self.tau2!r}")

    @classmethod
    def published(cls, direction: str) -> "ReducedRelaxation":
        """Table 6.3 parameters for ``direction`` "theta" (circumferential) or "x" (axial)."""
        if direction not in PUBLISHED_TABLE_6_3:
            raise ValueError(f"direction: must be 'theta' or 'x', got {direction!r}")
        tau1, tau2, a = PUBLISHED_TABLE_6_3[direction]
        return cls(a=a, tau1=tau1, tau2=tau2)

    @property
    def norm(self) -> float:
        """1 + a ln(τ2/τ1), the normalisation making G(0) = 1."""
        return 1.0 + self.a * math.log(self.tau2 / self.tau1)

    @property
    def G_inf(self) -> float:
        """Long-time limit G(∞) = 1/(1 + a ln(τ2/τ1))."""
        return 1.0 / self.norm

    def spectrum_difference(self, t):
        """E1(t/τ2) − E1(t/τ1) (→ ln(τ2/τ1) at t = 0); t in s, ≥ 0."""
        t = _nonnegative_times(t)
        out = np.full(t.shape, math.log(self.tau2 / self.tau1))
        pos = t > 0.0
        out[pos] = exp1(t[pos] / self.tau2) - exp1(t[pos] / self.tau1)
        return out

    def G(self, t):
        """G(t), dimensionless, for t ≥ 0 in s (array or scalar)."""
        g = (1.0 + self.a * self.spectrum_difference(t)) / self.norm
        return g if np.ndim(t) else float(g[0])

    def dG(self, t):
        """dG/dt = a (e^{−t/τ1} − e^{−t/τ2}) / (t [1 + a ln(τ2/τ1)]), 1/s (≤ 0; finite at 0)."""
        t = _nonnegative_times(t)
        out = np.full(t.shape, 1.0 / self.tau2 - 1.0 / self.tau1)
        pos = t > 0.0
        tp = t[pos]
        # e^{−t/τ1} − e^{−t/τ2} without cancellation at small t
        out[pos] = (np.expm1(-tp / self.tau1) - np.expm1(-tp / self.tau2)) / tp
        out *= self.a / self.norm
        return out if np.ndim(t) else float(out[0])

    def _log_ratio(self, omega):
        w = np.asarray(omega, float)
        return np.log1p((w * self.tau2) ** 2) - np.log1p((w * self.tau1) ** 2)

    def _atan_difference(self, omega):
        w = np.asarray(omega, float)
        return np.arctan(w * self.tau2) - np.arctan(w * self.tau1)

    def storage(self, omega):
        """Reduced storage modulus G'(ω) (G(∞) at ω = 0, → 1 for ω → ∞); ω in rad/s."""
        _check_omega(omega)
        return (1.0 + 0.5 * self.a * self._log_ratio(omega)) / self.norm

    def loss(self, omega):
        """Reduced loss modulus G''(ω); ω in rad/s."""
        _check_omega(omega)
        return self.a * self._atan_difference(omega) / self.norm

    def tan_delta(self, omega):
        """Loss tangent tan δ(ω) = G''/G'; ω in rad/s."""
        _check_omega(omega)
        return self.a * self._atan_difference(omega) / (1.0 + 0.5 * self.a *
                                                        self._log_ratio(omega))

    def dynamic_modulus(self, omega):
        """Complex reduced modulus G*(ω) = G' + iG''."""
        return self.storage(omega) + 1j * self.loss(omega)

    def modal_damping_ratio(self, omega):
        """ζ = ½ tan δ(ω) (docs/physics.md §9: at resonance 2ζ_j = tan δ(ω_j))."""
        return 0.5 * self.tan_delta(omega)


def _nonnegative_times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, float))
    if np.any(~np.isfinite(t)) or np.any(t < 0.0):
        raise ValueError(f"t: relaxation times must be finite and >= 0, got {t[(t < 0) | ~np.isfinite(t)][:3]}")
    return t


def _check_omega(omega):
    w = np.asarray(omega, float)
    if np.any(~np.isfinite(w)) or np.any(w < 0.0):
        raise ValueError(f"omega: must be finite and >= 0 rad/s, got {omega!r}")
